"""One probing cycle: the arm presses its probe tip into a soft object and lets go, in simulated time.

The rig is the real path, in-process (as evaluation/runs.py): :class:`FrankaSimHW` with the soft
object in its scene, the controller manager with the ``joint_group_position_controller`` running,
:class:`FrankaControlLoop` cycling on a :class:`SimTimeClock`.  The probing routine is what a user
would write: every millisecond it moves a Cartesian set point of the tip straight down (or up) at
``speed``, turns it into joint positions with the IK of panda/kinematics.py (:class:`LineIK`) and
sends them to the controller's command topic.  The robot's internal joint
impedance tracks them, so under load the tip lags its set point; the routine only ever reads
what the real robot reports:

- tip position: O_T_EE times the tool offset (the tip's centre ``length`` beyond panda_EE), its
  lowest point ``radius`` below;
- force: O_F_ext_hat_K, the external wrench estimated from tau_ext_hat_filtered.  libfranka's
  sign: the force the robot exerts on its environment; the force the object pushes back with is
  its negative.  It is tared (the mean over the settle phase is subtracted), as one zeroes a
  force reading before a measurement.

Phases: ``settle`` (hold, tare), ``approach`` (down until the force exceeds ``contact_force``),
``press`` (down until ``max_depth`` beyond the contact point or ``force_target``), ``hold``,
``retract`` (up to the start height).  Safety: a force above ``force_limit`` at any time (a
harder object than expected) retracts at once; the set point never goes lower than
``max_travel`` below the nominal surface; the robot's collision behaviour is set before the probe
(setCollisionBehavior: contact flag at ``force_target`` (at most ``collision_force``), collision
reflex at ``collision_force`` along every Cartesian axis, franka_ros' joint torque thresholds), the
last line: a reflex stops the arm and ends the probe.  Ground truth (PyBullet, never
used by the routine): the contact force and depth of :class:`soft_contact.SoftContact`.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np

DT = 1e-3
CONTROLLER = "joint_group_position_controller"
TOPIC = f"/{CONTROLLER}/command"
PHASES = ("settle", "approach", "press", "hold", "retract", "done")


@dataclass(frozen=True)
class ProbeSettings:
    """How the arm probes (SI units)."""

    speed: float = 0.005  # m/s, tip set point down and up
    approach_gap: float = 0.006  # m, start height of the tip's lowest point above the nominal surface
    max_depth: float = 0.006  # m, deepest press beyond the detected contact
    force_target: float = 10.0  # N, stop pressing once the force reaches this
    force_limit: float = 15.0  # N, retract at once above this (safety)
    contact_force: float = 0.2  # N, contact detected above this (tared)
    max_travel: float = 0.02  # m, the set point never goes further than this below the nominal surface
    collision_force: float = 20.0  # N, the robot's Cartesian collision threshold (a reflex) during the probe
    settle: float = 0.3  # s
    hold: float = 0.1  # s
    record_every: int = 5  # cycles between recorded samples

    def __post_init__(self):
        for k, v in asdict(self).items():
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"ProbeSettings: {k} must be a finite number > 0, got {v!r}")
        if self.force_limit <= self.force_target or self.force_target <= self.contact_force:
            raise ValueError(f"ProbeSettings: need contact_force < force_target < force_limit, got "
                             f"{self.contact_force}, {self.force_target}, {self.force_limit}")
        if self.collision_force <= self.contact_force:
            raise ValueError(f"ProbeSettings: collision_force must exceed contact_force, got {self.collision_force}")
        if self.speed > 0.05:
            raise ValueError(f"ProbeSettings: speed {self.speed} m/s is not a slow approach (at most 0.05 m/s)")


@dataclass(frozen=True)
class ProbeSpec:
    """One probe: the object (a soft_contact.SoftObject) and the settings."""

    name: str
    obj: object
    settings: ProbeSettings = ProbeSettings()
    tip_radius: float = 0.02
    tip_length: float = 0.03


@dataclass
class ProbeRecord:
    """What one probe recorded (every ``record_every`` cycles)."""

    spec: ProbeSpec
    t: np.ndarray  # s
    tip_z: np.ndarray  # m, lowest point of the tip from O_T_EE (the robot's view)
    force: np.ndarray  # N, -O_F_ext_hat_K z, tared (the robot's view)
    phase: np.ndarray  # index into PHASES
    true_force: np.ndarray  # N, PyBullet ground truth, z of the force on the tip
    true_depth: np.ndarray  # m, ground truth depth of the tip in the object
    true_tip_z: np.ndarray  # m, lowest point of the tip, PyBullet
    contact_z: float  # m, tip height where the routine detected contact (nan: none)
    force_limited: bool
    reflexes: int
    errors: list
    q_margin: float  # rad, smallest distance of a joint from its position limit over the probe
    dq_ratio: float  # largest |dq| / dq_max over the probe
    tare: float
    force_lag: float  # s, time constant of the robot's external-torque filter (its documented cutoff)
    wall_s: float
    extra: dict = field(default_factory=dict)


@contextlib.contextmanager
def _quiet_stdout():
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _controller_params() -> dict:
    import yaml

    from ..paths import SOURCE_ROOT

    with open(os.path.join(SOURCE_ROOT, "config", "franka_controllers.yaml")) as fh:
        data = yaml.safe_load(fh)
    return {f"/{k}": v for k, v in data.items()}


def _manager(hw):
    from ..control.controller_manager import ControllerManager
    from ..control.node_handle import FakeNodeHandle
    from ..control.plugins import PluginRegistry

    nh = FakeNodeHandle("/", _controller_params())
    cm = ControllerManager(hw, nh, PluginRegistry())
    res = cm.load_controller(CONTROLLER)
    if not res.ok:
        raise RuntimeError(f"probe: cannot load {CONTROLLER}: {res.message}")
    res = cm.switch_controller([CONTROLLER], [], 2, True, 5.0)
    if not res.ok:
        raise RuntimeError(f"probe: cannot start {CONTROLLER}: {res.message}")
    return cm, nh


def tool_kinematics(tip_length: float):
    """PandaKinematics whose panda_EE frame is the tip's centre."""
    from ..panda import kinematics as K

    return K.PandaKinematics(f_t_ee=K._default_f_t_ee() @ K.transform(None, (0.0, 0.0, tip_length)))


def start_configuration(obj, spec: ProbeSpec):
    """Joint positions placing the tip ``approach_gap`` above the object's top, pointing down."""
    from ..panda.limits import START_POSE

    kin = tool_kinematics(spec.tip_length)
    T = kin.pose("panda_EE", START_POSE)  # the start pose's orientation: tool straight down
    T[:3, 3] = [obj.position[0], obj.position[1], obj.top_height + spec.settings.approach_gap + spec.tip_radius]
    ik = kin.solve_ik(T, seed=START_POSE, frame="panda_EE", timeout=None, avoid_limits_margin=0.1)
    if not ik.success:
        raise RuntimeError(f"probe {spec.name}: no IK solution above {obj.name}: {ik.message}")
    return kin, T, ik.q


#: Spacing (m) of the IK solutions along the probing line; joint positions in between are
#: interpolated linearly (the joint path is straight to ~1e-9 rad over this distance).
IK_SPACING = 0.0005


class LineIK:
    """Joint positions along the vertical line of the tip set point, from panda/kinematics IK
    solved every :data:`IK_SPACING` (each seeded with the previous solution) and interpolated."""

    def __init__(self, kin, T_top, q_top, z_low: float):
        z_top = float(T_top[2, 3])
        n = max(2, int(math.ceil((z_top - z_low) / IK_SPACING)) + 1)
        self.z = np.linspace(z_low, z_top, n)
        self.q = np.zeros((n, len(q_top)))
        self.q[-1] = q_top
        T = np.array(T_top, dtype=float)
        for i in range(n - 2, -1, -1):
            T[2, 3] = self.z[i]
            ik = kin.solve_ik(T, seed=self.q[i + 1], frame="panda_EE", timeout=None)
            if not ik.success:
                raise RuntimeError(f"IK failed for the tip at z {self.z[i]:.4f} m: {ik.message}")
            self.q[i] = ik.q

    def __call__(self, z: float) -> np.ndarray:
        i = int(np.clip(np.searchsorted(self.z, z) - 1, 0, len(self.z) - 2))
        w = (z - self.z[i]) / (self.z[i + 1] - self.z[i])
        return self.q[i] + w * (self.q[i + 1] - self.q[i])


def run_probe(spec: ProbeSpec) -> ProbeRecord:
    """One probing cycle on a fresh simulated robot (see the module docstring)."""
    from std_msgs.msg import Float64MultiArray

    from ..hardware.collision import DEFAULT_TORQUE_THRESHOLDS, CollisionBehavior
    from ..hardware.franka_sim_hw import FrankaSimHW, load_sim_config
    from ..hardware.scene import Scene
    from ..panda.limits import FCI_LIMITS
    from ..robot.clocks import SimTimeClock
    from ..robot.sim_node import FrankaControlLoop

    wall0 = time.perf_counter()
    s, obj = spec.settings, spec.obj
    kin, T_start, q0 = start_configuration(obj, spec)
    scene = Scene((), f"probe {spec.name}", (obj,), (spec.tip_radius, spec.tip_length))
    with _quiet_stdout():
        hw = FrankaSimHW(load_sim_config(), start_q=q0, scene=scene)
    try:
        hw.set_collision_behavior(CollisionBehavior.from_nominal(
            DEFAULT_TORQUE_THRESHOLDS, DEFAULT_TORQUE_THRESHOLDS, [min(s.force_target, s.collision_force)] * 6,
            [s.collision_force] * 6))
        cm, nh = _manager(hw)
        loop = FrankaControlLoop(hw, cm)
        clock = SimTimeClock(DT, 0.0)
        contact = hw.soft_contact
        contact.skip_far = False  # every recorded row takes the tip centre of its own step
        tool = np.array([0.0, 0.0, spec.tip_length, 1.0])
        q_lo, q_hi = np.asarray(FCI_LIMITS.q_min), np.asarray(FCI_LIMITS.q_max)
        dq_max = np.asarray(FCI_LIMITS.dq_max)
        z_start = float(T_start[2, 3])  # tip centre set point
        z_floor = obj.top_height + spec.tip_radius - s.max_travel
        settle_n, hold_n = int(round(s.settle / DT)), int(round(s.hold / DT))
        # Worst case: down approach_gap + max_travel and back, plus settle and hold, plus margin.
        n_max = settle_n + hold_n + int(2 * (s.approach_gap + s.max_travel) / (s.speed * DT)) + 2000
        n_rec = n_max // s.record_every + 1
        cols = {k: np.full(n_rec, np.nan) for k in ("t", "tip_z", "force", "phase", "true_force", "true_depth",
                                                    "true_tip_z")}
        msg = Float64MultiArray(data=list(q0))
        line = LineIK(kin, T_start, q0, z_floor)
        z_sent = z_start
        phase, k_phase = 0, 0
        z_set, z_contact, tare, tare_sum = z_start, math.nan, 0.0, 0.0
        force_limited = False
        q_margin, dq_ratio = math.inf, 0.0
        step = s.speed * DT
        r = 0
        for k in range(n_max):
            # -- sense (what the robot reports; the state handle's getter, as a controller reads it)
            rs = hw.get_robot_state()
            tip_z = float((rs.O_T_EE @ tool)[2]) - spec.tip_radius
            f = -float(rs.O_F_ext_hat_K[2]) - tare
            # -- decide
            if phase == 0:  # settle: hold still, tare
                tare_sum += -float(rs.O_F_ext_hat_K[2])
                if k_phase + 1 >= settle_n:
                    tare = tare_sum / settle_n
                    phase, k_phase = 1, -1
            elif f > s.force_limit and phase in (1, 2, 3):
                force_limited = True
                phase, k_phase = 4, -1
            elif phase == 1:
                z_set -= step
                if f > s.contact_force:
                    z_contact = tip_z
                    phase, k_phase = 2, -1
            elif phase == 2:
                z_set -= step
                if f >= s.force_target or z_contact - tip_z >= s.max_depth:
                    phase, k_phase = 3, -1
            elif phase == 3:
                if k_phase + 1 >= hold_n:
                    phase, k_phase = 4, -1
            elif phase == 4:
                z_set = min(z_set + step, z_start)
                if z_set >= z_start and k_phase > 0:
                    phase, k_phase = 5, -1
            if phase == 5:
                break
            if phase in (1, 2) and z_set < z_floor:  # bounded: nothing found within max_travel
                z_set = z_floor
                phase, k_phase = 4, -1
            k_phase += 1
            # -- act: IK of the set point, to the position controller
            if z_sent != z_set:
                z_sent = z_set
                msg.data = line(z_set).tolist()
            nh.publish(TOPIC, msg)
            loop.cycle(*clock.next())
            if loop.reflex_count:  # the robot stopped itself: the probe is over
                break
            q, dq = hw.robot_state.q, hw.robot_state.dq
            q_margin = min(q_margin, float(np.min(np.minimum(q - q_lo, q_hi - q))))
            dq_ratio = max(dq_ratio, float(np.max(np.abs(dq) / dq_max)))
            if k % s.record_every == 0:
                cols["t"][r] = k * DT
                cols["tip_z"][r] = tip_z
                cols["force"][r] = f
                cols["phase"][r] = phase
                cols["true_force"][r] = contact.last.force[2]
                cols["true_depth"][r] = contact.last.depth
                cols["true_tip_z"][r] = contact.last_center[2] - spec.tip_radius
                r += 1
        else:
            raise RuntimeError(f"probe {spec.name}: did not finish in {n_max} cycles (phase {PHASES[phase]})")
        errors = sorted(hw.last_motion_errors.active) if hw.last_motion_errors is not None else []
        cutoff = float(getattr(hw.config, "external_torque_cutoff", math.inf))
        force_lag = 1.0 / (2.0 * math.pi * cutoff) if math.isfinite(cutoff) and cutoff > 0 else 0.0
        reflexes = loop.reflex_count
        cm.stop_all(clock.time)
    finally:
        hw.close()
    out = {k: v[:r] for k, v in cols.items()}
    return ProbeRecord(spec, out["t"], out["tip_z"], out["force"], out["phase"].astype(int), out["true_force"],
                       out["true_depth"], out["true_tip_z"], z_contact, force_limited, reflexes, errors, q_margin,
                       dq_ratio, tare, force_lag, time.perf_counter() - wall0)
