"""The simulated franka_hw: a :class:`RobotHW` driving :class:`PandaBullet` the way the FCI drives a Panda.

Interfaces (REFERENCE §4): JointStateInterface, PositionJointInterface, VelocityJointInterface and
EffortJointInterface on ``panda_joint1`` .. ``panda_joint7``; FrankaStateInterface
(``panda_robot``, a :class:`RobotState`), FrankaModelInterface (``panda_model``: a
:class:`franka_model.FrankaModel` over the PyBullet model of :mod:`panda_bullet`, the very
dynamics the simulation integrates), FrankaPoseCartesianInterface and
FrankaVelocityCartesianInterface (``panda_robot``).

The node's cycle is ``read -> controller_manager.update -> write -> step``:

``read``
    measured q, dq and tau_J (the torque applied during the last step) into the joint handles and
    the RobotState, with O_T_EE (flange * F_T_EE), q_d / dq_d / ddq_d (the desired state the
    robot is tracking now: the sample committed by the previous ``write``), tau_J_d, dtau_J,
    robot_mode, errors, time (simulated seconds) and control_command_success_rate (received command
    packets over the last 100 cycles); every other franka_msgs/FrankaState field (README, "The
    robot state").  The external torque: the residual of the step just taken,
    ``tau_J - (M ddq + c + g)`` at the step's start with ddq = (dq_now - dq_before) / dt, exactly
    the joint torques of the external forces (-J^T f: libfranka's counterforce sign) since the
    model is the simulated body; low-pass filtered (``external_torque_cutoff``) into
    tau_ext_hat_filtered, mapped to O_F_ext_hat_K / K_F_ext_hat_K at K
    (:mod:`franka_model`), checked against the collision thresholds (:mod:`collision`): a
    collision during a motion is a reflex (joint_reflex / cartesian_reflex) in the next
    ``write``.  Fields that need the model (O_T_EE, O_T_EE_d, O_dP_EE_d, tau_J_d, the wrench)
    are computed when first read in a cycle.
``write``
    the command of the active interface goes through :class:`fci.CommandProcessor` (low-pass
    filter, rate limiter, necessary-condition checks); effort commands are torque-rate limited
    (when rate limiting is on) and checked with :func:`fci.check_torque`; the measured state is
    checked with :func:`fci.check_measured_state`.  Without a violation the internal joint
    impedance computes::

        tau = K (q_d - q) + D (dq_d - dq) + M(q) ddq_d' + c(q, dq) + g(q)  [+ tau_effort]

    where (q_d, dq_d) is the desired state *for the current instant* (the sample committed last
    cycle, the one RobotState reports next to the measured q) and ddq_d' the acceleration of the
    new sample, so the feedforward carries the arm onto the new q_d at the next tick and K, D
    only correct deviations.  With the feedforward the feedback acts through M(q) as well:
    ``tau = M(q) (ddq_d' + K/I0 (q_d - q) + D/I0 (dq_d - dq)) + c + g`` (I0: the joint inertias
    at the start pose), one inverse-dynamics call; a joint-space D diverges at 1 ms on modes of
    low inertia (joints 1 and 3 with their axes aligned).  The mass feedforward can be switched
    off (``mass_feedforward: false``), leaving franka_gazebo's PD + Coriolis + gravity.  Effort
    only: ``tau = g(q) + tau_effort``; effort combined with a motion interface: the same (the torque
  replaces the internal controller, as libfranka's ``control(torque, motion)``), the motion sample
  still checked and reported as q_d.  |tau| is clamped to tau_max.

    Cartesian pose / velocity commands go through :class:`fci_cartesian.CartesianCommandProcessor`,
    then the robot's inverse kinematics (:meth:`FrankaSimHW._cartesian_ik`: one Newton step from
    q_d onto the commanded O_T_EE with joint 3 at the elbow, the other six joints solving the pose)
    whose joint sample is checked with the ``cartesian_motion_generator_joint_*`` flags and then
    tracked as a joint sample.
``step``
    one 1 ms physics step.

No command interface active (no controller running, after a stop, an abort or a reflex): the arm
is held by the same impedance with Coriolis and gravity compensation.  At rest (the usual case)
the hold target is simply where the arm is (q_d = q, dq_d = 0).  If the motion was still under
way, the target first brakes from the desired state the arm was tracking, each joint at its FCI
ddq_max, and then stays (an instantaneous q_d = q, dq_d = 0 would be a step the arm cannot
follow; the real robot brakes too).  After an effort-only motion the brake starts from the
measured state.

A violation is a reflex: robot_mode REFLEX, its flags in current_errors and last_motion_errors,
the arm braked and held as above, one log line (logger ``franka_robot_controller_pi.franka_hw``)
with every violation's message, and ``on_reflex(violations)`` called (the node passes a function
that stops the running controllers).  Commands are ignored, and :meth:`FrankaSimHW.prepare_switch`
refuses to start a commanding controller, until :meth:`FrankaSimHW.clear_errors`.

Robot commands (franka_control's set_* services, :mod:`robot.franka_services`):
:meth:`FrankaSimHW.set_joint_impedance`, ``set_cartesian_impedance``, ``set_EE_frame``,
``set_K_frame``, ``set_collision_behavior``, ``set_load``.  Each validates its values
(ValueError naming the bad one) and is refused with :class:`CommandRejected` (libfranka's text)
while a controller commands the arm; call them between cycles.

Position limits (the FCI table, not the URDF) -- how no command makes the simulated arm leave them:

1. the impedance target never leaves the table.  The command processor commits a sample only
   inside [q_min, q_max] (outside: joint_motion_generator_position_limits_violation, sample
   unused).  Besides, a sample that can no longer brake to rest inside the table at ddq_max
   (``q_d + sign(dq_d) * braking_distance(dq_d) beyond a limit``) is refused the same way
   (a :class:`StoppingViolation`, same flag): such a command must break the position or the
   acceleration condition within the next cycles anyway, libfranka would only report it later,
   when the arm could no longer stop in time.  Every sample the arm tracks therefore has a
   braking path inside the table, and the hold brakes along exactly that path; hold targets are
   also clipped into the table;
2. with the mass feedforward the arm follows its target to numerical precision, so it stays
   where the target is;
3. the simulated joints have hard stops exactly at the table's limits (PyBullet joint limits,
   replacing the URDF's wider ones): the last resort for effort (torque) control, which has no
   motion generator to check (a joint driven into its stop at speed penetrates it by about
   v * dt / 2, at most ~1e-3 rad, for a cycle);
4. the measured state is checked every cycle (joint_position_limits_violation,
   joint_velocity_violation).

Packet loss (fault injection, off by default): a lost cycle uses the processor's extrapolated
command (the last effort command for torques); 20 lost in a row are a
communication_constraints_violation reflex.  The loss model's cycle index counts ``write`` calls
while a command interface is active.
"""

from __future__ import annotations

import logging
import math
import numbers
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, fields
from typing import Optional, Union

import numpy as np

from ..panda.errors import Errors, RobotMode
from ..panda.limits import (
    FCI_LIMITS,
    FINGER_JOINT_NAMES,
    JOINT_NAMES,
    MODEL_RESOURCE,
    NUM_JOINTS,
    ROBOT_RESOURCE,
    START_POSE,
    JointLimits,
)
from ..paths import SOURCE_ROOT
from . import compiled, fci, fci_cartesian, rigid_body
from .collision import ACCELERATION_PHASE, CollisionBehavior, CollisionDetector
from .franka_model import (
    DEFAULT_CARTESIAN_IMPEDANCE,
    DEFAULT_EXTERNAL_TORQUE_CUTOFF,
    FRANKA_HAND,
    NO_LOAD,
    ExternalTorqueFilter,
    Frame,
    FrameConfig,
    FrankaModel,
    RigidLoad,
    check_gains,
    check_load,
    check_transform,
    combine,
    estimate_wrench,
    joint_damping,
    stable_joint_gains,
    wrench_in_frame,
)
from .gripper import FrankaHand
from .hardware_interface import (
    EFFORT_JOINT_INTERFACE,
    FRANKA_POSE_CARTESIAN_INTERFACE,
    FRANKA_VELOCITY_CARTESIAN_INTERFACE,
    POSITION_JOINT_INTERFACE,
    VELOCITY_JOINT_INTERFACE,
    ControllerInfo,
    EffortJointInterface,
    FrankaCartesianPoseHandle,
    FrankaCartesianVelocityHandle,
    FrankaModelHandle,
    FrankaModelInterface,
    FrankaPoseCartesianInterface,
    FrankaStateHandle,
    FrankaStateInterface,
    FrankaVelocityCartesianInterface,
    JointHandle,
    JointStateHandle,
    JointStateInterface,
    PositionJointInterface,
    RobotHW,
    RobotState,
    VelocityJointInterface,
)
from .scene import as_scene, build_scene, object_poses

log = logging.getLogger("franka_robot_controller_pi.franka_hw")

#: Default gains: franka_gazebo's position-interface gains (REFERENCE §4).
DEFAULT_STIFFNESS = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
DEFAULT_DAMPING = (30.0, 30.0, 30.0, 30.0, 10.0, 10.0, 5.0)
#: Window of control_command_success_rate (cycles).
SUCCESS_WINDOW = 100
#: libfranka's torque-rate limit margin (kMaxTorqueRate = 1000 - kLimitEps).
_TORQUE_RATE_EPS = fci.LIMIT_EPS

MODE_POSITION = "position"
MODE_VELOCITY = "velocity"
MODE_EFFORT = "effort"
MODE_CARTESIAN_POSE = "cartesian_pose"
MODE_CARTESIAN_VELOCITY = "cartesian_velocity"
_MOTION_MODES = (MODE_POSITION, MODE_VELOCITY, MODE_CARTESIAN_POSE, MODE_CARTESIAN_VELOCITY)
_CARTESIAN_MODES = (MODE_CARTESIAN_POSE, MODE_CARTESIAN_VELOCITY)
#: Joints solved by the inverse kinematics of a Cartesian command (joint 3 is the elbow).
_IK_JOINTS = np.array([0, 1, 3, 4, 5, 6])


def _default_config_path() -> Optional[str]:
    """config/franka_sim.yaml of the source tree, else of the package as rospack finds it."""
    source = os.path.join(SOURCE_ROOT, "config", "franka_sim.yaml")
    if os.path.isfile(source):
        return source
    try:  # an installed / devel-space package
        import rospkg

        path = os.path.join(rospkg.RosPack().get_path("franka_robot_controller_pi"), "config", "franka_sim.yaml")
    except Exception:  # noqa: BLE001 - rospkg missing or package not on ROS_PACKAGE_PATH
        return None
    return path if os.path.isfile(path) else None


@dataclass(frozen=True)
class SimConfig:
    """Configuration of the simulated robot (see config/franka_sim.yaml).

    ``stiffness`` / ``damping``: joint impedance K (Nm/rad), D (Nm s/rad), used for the position
    and the velocity interface alike (the real robot tracks both with its internal joint
    impedance) and for holding; set_joint_impedance replaces K (and D, keeping these gains'
    damping ratios).  ``external_torque_cutoff``: low-pass cutoff (Hz) of tau_ext_hat_filtered.
    ``internal_controller``: what tracks a Cartesian command, ``joint_impedance`` (its IK
    through K, D) or ``cartesian_impedance`` (set_cartesian_impedance's stiffness at the end
    effector, the joint impedance in the null space); joint commands always use the joint one.
    ``mass_feedforward``: add M(q) ddq_d.  ``rate_limiting``,
    ``cutoff_frequency``: libfranka's command processing.  ``packet_loss_*``: fault injection
    (:class:`fci.PacketLossModel`).  ``limits``: the limits enforced (the FCI table; not read
    from YAML).
    """

    stiffness: tuple = DEFAULT_STIFFNESS
    damping: tuple = DEFAULT_DAMPING
    mass_feedforward: bool = True
    rate_limiting: bool = True
    cutoff_frequency: float = fci.DEFAULT_CUTOFF_FREQUENCY
    packet_loss_rate: float = 0.0
    packet_loss_burst_start: Optional[int] = None
    packet_loss_burst_length: int = 0
    packet_loss_seed: int = 0
    external_torque_cutoff: float = DEFAULT_EXTERNAL_TORQUE_CUTOFF
    internal_controller: str = "joint_impedance"
    limits: JointLimits = field(default=FCI_LIMITS, compare=False)

    def __post_init__(self):
        # Validate programmatic construction too (the loader reports file and key first).
        for name in ("stiffness", "damping"):
            object.__setattr__(self, name, _gain_vector(getattr(self, name), name, "SimConfig"))
        _check_bool(self.mass_feedforward, "mass_feedforward", "SimConfig")
        _check_bool(self.rate_limiting, "rate_limiting", "SimConfig")
        _check_cutoff(self.cutoff_frequency, "cutoff_frequency", "SimConfig")
        _check_cutoff(self.external_torque_cutoff, "external_torque_cutoff", "SimConfig")
        _check_controller(self.internal_controller, "internal_controller", "SimConfig")
        _check_rate(self.packet_loss_rate, "packet_loss.rate", "SimConfig")
        if self.packet_loss_burst_start is not None:
            _check_int(self.packet_loss_burst_start, "packet_loss.burst_start", "SimConfig", 0)
        _check_int(self.packet_loss_burst_length, "packet_loss.burst_length", "SimConfig", 0)
        _check_int(self.packet_loss_seed, "packet_loss.seed", "SimConfig", None)
        if not isinstance(self.limits, JointLimits):
            raise ValueError(f"SimConfig: limits must be a JointLimits, got {self.limits!r}")

    @property
    def packet_loss_enabled(self) -> bool:
        return self.packet_loss_rate > 0.0 or (self.packet_loss_burst_start is not None
                                              and self.packet_loss_burst_length > 0)

    def packet_loss_model(self) -> fci.PacketLossModel:
        return fci.PacketLossModel(self.packet_loss_rate, self.packet_loss_burst_start,
                                   self.packet_loss_burst_length, self.packet_loss_seed)


# -- validation helpers (messages name the source, the key and the value) ------------------------

def _bad(source: str, key: str, value, why: str) -> ValueError:
    return ValueError(f"{source}: key {key!r}: {why}, got {value!r}")


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _check_bool(v, key, source):
    if not isinstance(v, bool):
        raise _bad(source, key, v, "must be true or false")
    return v


def _check_cutoff(v, key, source):
    if not _is_number(v) or not math.isfinite(v) or v <= 0.0:
        raise _bad(source, key, v, "must be a finite number > 0 (Hz; >= 1000 turns the filter off)")
    return float(v)


INTERNAL_CONTROLLERS = ("joint_impedance", "cartesian_impedance")


def _check_controller(v, key, source):
    if v not in INTERNAL_CONTROLLERS:
        raise _bad(source, key, v, f"must be one of {', '.join(INTERNAL_CONTROLLERS)}")
    return v


def _check_rate(v, key, source):
    if not _is_number(v) or not (0.0 <= v <= 1.0):
        raise _bad(source, key, v, "must be a number in [0, 1]")
    return float(v)


def _check_int(v, key, source, minimum):
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise _bad(source, key, v, "must be an integer")
    if minimum is not None and v < minimum:
        raise _bad(source, key, v, f"must be >= {minimum}")
    return int(v)


def _gain_vector(v, key, source) -> tuple:
    if isinstance(v, (str, bytes)) or not hasattr(v, "__len__"):
        raise _bad(source, key, v, f"must be a list of {NUM_JOINTS} numbers")
    items = list(v)
    if len(items) != NUM_JOINTS:
        raise _bad(source, key, v, f"must have {NUM_JOINTS} elements (one per joint), has {len(items)}")
    out = []
    for i, x in enumerate(items):
        if not _is_number(x):
            raise _bad(source, f"{key}[{i}]", x, "must be a number")
        if not math.isfinite(x):
            raise _bad(source, f"{key}[{i}]", x, "must be finite")
        if x < 0.0:
            raise _bad(source, f"{key}[{i}]", x, "must be >= 0 (a negative gain destabilises the joint)")
        out.append(float(x))
    return tuple(out)


_TOP_KEYS = ("stiffness", "damping", "mass_feedforward", "rate_limiting", "cutoff_frequency", "packet_loss",
             "external_torque_cutoff", "internal_controller")
_LOSS_KEYS = ("rate", "burst_start", "burst_length", "seed")


def _parse(data: Mapping, source: str, base: dict) -> dict:
    if not isinstance(data, Mapping):
        raise ValueError(f"{source}: must be a mapping of keys {', '.join(_TOP_KEYS)}, got {data!r}")
    out = dict(base)
    for key, value in data.items():
        if key not in _TOP_KEYS:
            raise _bad(source, str(key), value, f"unknown key (known: {', '.join(_TOP_KEYS)})")
        if key in ("stiffness", "damping"):
            out[key] = _gain_vector(value, key, source)
        elif key in ("mass_feedforward", "rate_limiting"):
            out[key] = _check_bool(value, key, source)
        elif key in ("cutoff_frequency", "external_torque_cutoff"):
            out[key] = _check_cutoff(value, key, source)
        elif key == "internal_controller":
            out[key] = _check_controller(value, key, source)
        else:  # packet_loss
            if value is None:
                continue
            if not isinstance(value, Mapping):
                raise _bad(source, key, value, f"must be a mapping of {', '.join(_LOSS_KEYS)}")
            for k, v in value.items():
                full = f"packet_loss.{k}"
                if k not in _LOSS_KEYS:
                    raise _bad(source, full, v, f"unknown key (known: {', '.join(_LOSS_KEYS)})")
                if k == "rate":
                    out["packet_loss_rate"] = _check_rate(v, full, source)
                elif k == "burst_start":
                    out["packet_loss_burst_start"] = None if v is None else _check_int(v, full, source, 0)
                elif k == "burst_length":
                    out["packet_loss_burst_length"] = _check_int(v, full, source, 0)
                else:
                    out["packet_loss_seed"] = _check_int(v, full, source, None)
    return out


def load_sim_config(
    path_or_dict: Union[str, os.PathLike, Mapping, None] = None,
    overrides: Optional[Mapping] = None,
) -> SimConfig:
    """A validated :class:`SimConfig` from a YAML file, a dict, or (None) config/franka_sim.yaml.

    Missing keys keep the SimConfig defaults; ``overrides`` (same keys, e.g. the node's
    ``rate_limiting`` / ``cutoff_frequency`` parameters) are applied on top.  Any unknown key,
    wrong type, wrong length, non-finite value or negative gain raises ValueError naming the
    file (or "config"/"overrides"), the key and the value.  OSError if the file cannot be read.
    None with no config file found gives the defaults.
    """
    base = {f.name: getattr(SimConfig(), f.name) for f in fields(SimConfig) if f.name != "limits"}
    if path_or_dict is None:
        path_or_dict = _default_config_path()
        if path_or_dict is None:
            log.info("config/franka_sim.yaml not found; using the built-in simulation defaults")
            path_or_dict = {}
    if isinstance(path_or_dict, Mapping):
        values = _parse(path_or_dict, "config", base)
    else:
        import yaml

        path = os.fspath(path_or_dict)
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"{path}: not valid YAML: {exc}") from None
        values = _parse({} if data is None else data, path, base)
    if overrides:
        values = _parse(overrides, "overrides", values)
    return SimConfig(**values)


# -- the hardware --------------------------------------------------------------------------------

#: Above this joint speed (rad/s, measured or desired) the arm counts as moving: no motion may
#: start (about 0.06 deg/s; the simulated arm at rest is below 1e-6).
MOVING_VELOCITY = 1e-3
#: Hold targets are kept this far (rad) inside the FCI position limits.
HOLD_LIMIT_MARGIN = 1e-5


@dataclass(frozen=True)
class StoppingViolation(fci.Violation):
    """joint_motion_generator_position_limits_violation raised early: the commanded signal is still
    inside the limits but can no longer stop before ``limit`` without exceeding ddq_max."""

    velocity: float = 0.0
    stop_position: float = 0.0
    ddq_max: float = 0.0

    def message(self) -> str:
        side = "q_max" if self.stop_position > self.limit else "q_min"
        return (
            f"{self.joint_name}: commanded position {self.value:.6g} rad at velocity {self.velocity:.6g} rad/s "
            f"cannot stop before {side} {self.limit:.6g} rad (braking at ddq_max {self.ddq_max:.6g} rad/s^2 "
            f"it stops at {self.stop_position:.6g} rad) ({self.flag})"
        )


def braking_distance(v: np.ndarray, a: np.ndarray, dt: float) -> np.ndarray:
    """Distance (>= 0) a sampled signal at velocity ``v`` travels while braking at ``a`` to rest,
    as :meth:`FrankaSimHW` brakes a held joint (velocity reduced by a*dt per cycle)."""
    u = np.abs(v)
    h = a * dt
    m = np.floor(u / h)
    return dt * (m * u - h * m * (m + 1.0) / 2.0)


class CommandRejected(Exception):
    """A robot command refused in the current mode (libfranka's CommandException)."""


def rejected(command: str) -> CommandRejected:
    return CommandRejected(f"libfranka: {command} command rejected: command not possible in the current mode!")


#: RobotState fields computed on first access in a cycle (they need the model), by group.
_LAZY_FIELDS = {"O_T_EE": "pose", "tau_J_d": "torque", "O_T_EE_d": "desired", "O_dP_EE_d": "desired",
                "O_F_ext_hat_K": "wrench", "K_F_ext_hat_K": "wrench"}
#: Below this external torque on every joint (Nm) the cycle skips the wrench estimate (the
#: Cartesian contact flags are 0): the wrench is then at most a fraction of a newton away from
#: singular configurations.  The state's O_F_ext_hat_K is still computed when read.
WRENCH_TORQUE_FLOOR = 0.01


class _LazyRobotState(RobotState):
    """A RobotState whose model-derived fields (:data:`_LAZY_FIELDS`) are computed when first read
    after a ``read()``: most cycles nobody asks for them.  ``compute(group)`` fills a group."""

    def __init__(self, compute, **kw):
        object.__setattr__(self, "_lazy", {})
        object.__setattr__(self, "_stale", set())
        object.__setattr__(self, "_compute", compute)
        super().__init__(**kw)

    def invalidate(self) -> None:
        self._stale.update(("pose", "torque", "desired", "wrench"))


def _lazy_property(name: str, group: str) -> property:
    def get(self):
        stale = self._stale
        if group in stale:
            stale.discard(group)
            self._compute(group)
        return self._lazy[name]

    def set(self, value):
        self._lazy[name] = value

    return property(get, set, doc=f"RobotState.{name}, computed when first read in a cycle")


for _name, _group in _LAZY_FIELDS.items():
    setattr(_LazyRobotState, _name, _lazy_property(_name, _group))


# Rows of FrankaSimHW's constants for the compiled joint-tracking cycle (_track_joint).
_T_Q_LO, _T_Q_HI, _T_HALF_INV_A, _T_DQ_MAX, _T_TAU_MAX = range(5)


def _track_joint(q, dq, q_d, dq_d, q_n, dq_n, ddq_n, feedforward, K, D, K_acc, D_acc, c,
                 X_R, X_p, axis, body_link, mass, com, inertia, gravity, acc, tau):
    """The rest of a joint position / velocity cycle after a fine sample, compiled (:mod:`.compiled`):
    the stopping bound (``_check_stopping``'s fast test), the measured-state check
    (``fci.check_measured_state``), the internal impedance (``_impedance``, its inverse dynamics
    :func:`.rigid_body.rnea`) and the clamp to tau_max, with the same operations in the same order.
    Returns True when every check passed and the torque is finite: ``tau`` then holds the torque to
    apply.  False: the caller redoes the cycle in numpy, which reports what is wrong (nothing here
    has changed any state but the scratch arrays ``acc`` and ``tau``)."""
    for i in range(7):
        ub = q_n[i] + dq_n[i] * abs(dq_n[i]) * c[_T_HALF_INV_A, i]
        if not (ub <= c[_T_Q_HI, i] and ub >= c[_T_Q_LO, i]):
            return False
        if not (q[i] >= c[_T_Q_LO, i] and q[i] <= c[_T_Q_HI, i] and abs(dq[i]) <= c[_T_DQ_MAX, i]):
            return False
    if feedforward:
        for i in range(7):
            acc[i] = ddq_n[i] + (K_acc[i] * (q_d[i] - q[i]) + D_acc[i] * (dq_d[i] - dq[i]))
        rigid_body.rnea(q, dq, acc, X_R, X_p, axis, body_link, mass, com, inertia, gravity, tau)
    else:
        for i in range(7):
            acc[i] = 0.0
        rigid_body.rnea(q, dq, acc, X_R, X_p, axis, body_link, mass, com, inertia, gravity, tau)
        for i in range(7):
            tau[i] = K[i] * (q_d[i] - q[i]) + D[i] * (dq_d[i] - dq[i]) + tau[i]
    for i in range(7):
        t = tau[i]
        if not math.isfinite(t):
            return False
        tau[i] = min(max(t, -c[_T_TAU_MAX, i]), c[_T_TAU_MAX, i])
    return True


track_joint = compiled.kernel(_track_joint)


def _estimate_residual(q_prev, dq_prev, dq, tau, dt, gain, X_R, X_p, axis, body_link, mass, com, inertia, gravity,
                       ddq, residual, value):
    """The external torque estimate's step, compiled: ddq = (dq - dq_prev) / dt, residual = tau minus the
    inverse dynamics at the step's start (:func:`.rigid_body.rnea`), the low pass value += gain (residual -
    value); the same operations in the same order as ``_estimate_external``'s numpy path."""
    for i in range(7):
        ddq[i] = (dq[i] - dq_prev[i]) / dt
    rigid_body.rnea(q_prev, dq_prev, ddq, X_R, X_p, axis, body_link, mass, com, inertia, gravity, residual)
    for i in range(7):
        residual[i] = tau[i] - residual[i]
        value[i] += gain * (residual[i] - value[i])


estimate_residual = compiled.kernel(_estimate_residual)


def _all_below(values: list, bound: float, inclusive: bool = False) -> bool:
    """|v| < bound for every value (|v| <= bound with ``inclusive``); False for a NaN.  For the
    7 values of a joint vector, a Python loop over ``tolist()`` is 4x quicker than numpy's
    abs-and-max (it runs twice per 1 kHz cycle)."""
    if inclusive:
        for v in values:
            if not -bound <= v <= bound:
                return False
        return True
    for v in values:
        if not -bound < v < bound:
            return False
    return True


class FrankaSimHW(RobotHW):
    """The simulated Panda behind franka_hw's interfaces.  See the module docstring.

    ``FrankaSimHW(config=None, gui=False, start_q=START_POSE, sim=None, scene=None)``: ``config`` a
    :class:`SimConfig` (default: :func:`load_sim_config` of config/franka_sim.yaml); ``sim`` an
    existing :class:`PandaBullet` (default: a new one, its joint stops at the FCI limits);
    ``scene`` the objects around the robot (:mod:`scene`: a Scene, a path of a scene YAML file,
    or None for an empty world), created in the same PyBullet world (:attr:`scene_bodies`,
    :meth:`object_poses`); ``load_gripper`` the Franka Hand (:attr:`gripper`, a
    :class:`gripper.FrankaHand`, its finger joints in the JointStateInterface) or a bare flange
    (``gripper`` None).

    For the node: :meth:`read`, :meth:`write`, :meth:`step`, :attr:`on_reflex`
    (callable(list of fci.Violation) or None), :meth:`clear_errors`, :meth:`has_errors`,
    :attr:`robot_state`, :attr:`current_errors`, :attr:`last_motion_errors`,
    :attr:`last_violations`, :meth:`close`.
    """

    def __init__(self, config: Optional[SimConfig] = None, gui: bool = False, start_q=START_POSE, sim=None,
                 scene=None, load_gripper: bool = True):
        super().__init__()
        self.config = cfg = load_sim_config() if config is None else config
        if not isinstance(cfg, SimConfig):
            raise TypeError(f"config must be a SimConfig, got {type(cfg).__name__}")
        self.limits = cfg.limits
        if sim is None:
            from .panda_bullet import PandaBullet

            sim = PandaBullet(gui=gui, dt=fci.DT, start_q=start_q, hard_limits=cfg.limits, load_gripper=load_gripper)
        self.sim = sim
        # The Franka Hand (None with a bare flange): stepped with the arm in step().
        self.gripper = FrankaHand(sim) if sim.has_hand else None
        self._cycle_time = 0.0  # the time of the cycle read() was called for (the hand's clock)
        self.model = sim.model  # the dynamics backend (PyBullet), payload included
        #: The configurable frames (set_EE_frame / set_K_frame) and the model on them.
        # With a bare flange (load_gripper false) the nominal end effector is the flange itself.
        self.frames = FrameConfig() if sim.has_hand else FrameConfig(F_T_NE=np.eye(4))
        self.franka_model = FrankaModel(sim.model, self.frames)
        # m_ee, F_x_Cee, I_ee: the Franka Hand, or nothing on a bare flange.
        self.end_effector: RigidLoad = FRANKA_HAND if sim.has_hand else NO_LOAD
        self.load: RigidLoad = sim.payload  # set_load
        self.total: RigidLoad = combine(self.end_effector, self.load)
        # The objects around the robot (config/scene.yaml): bodies in the same PyBullet world.
        self.scene = as_scene(scene)
        self.scene_bodies = build_scene(self.scene, sim.client)
        self._dynamic_bodies = {o.name: self.scene_bodies[o.name] for o in self.scene.objects if not o.static}
        # Soft objects: the probe tip's compliant contact (soft_contact.py), a hook before each step;
        # their (visual, static) bodies are soft_contact.bodies, not in scene_bodies.
        self.soft_contact = None
        if self.scene.soft_objects:
            from .soft_contact import SoftContact

            radius, length = self.scene.probe_tip
            self.soft_contact = SoftContact(sim, self.scene.soft_objects, radius, length)
        self.dt = dt = sim.dt
        n = NUM_JOINTS
        # Joint data shared with the handles.
        self._q = np.zeros(n)
        self._dq = np.zeros(n)
        self._tau = np.zeros(n)  # measured tau_J (= the torque applied during the last step)
        self._pos_cmd = np.zeros(n)
        self._vel_cmd = np.zeros(n)
        self._eff_cmd = np.zeros(n)
        self.sim.read_into(self._q, self._dq)

        self.joint_state_interface = JointStateInterface()
        self.position_interface = PositionJointInterface()
        self.velocity_interface = VelocityJointInterface()
        self.effort_interface = EffortJointInterface()
        for i, name in enumerate(JOINT_NAMES):
            st = JointStateHandle(name, i, self._q, self._dq, self._tau)
            self.joint_state_interface.register_handle(st)
            self.position_interface.register_handle(JointHandle(st, self._pos_cmd))
            self.velocity_interface.register_handle(JointHandle(st, self._vel_cmd))
            self.effort_interface.register_handle(JointHandle(st, self._eff_cmd))
        if self.gripper is not None:
            # The finger joints' state (franka_state_controller publishes them with the arm's);
            # the handles read the simulation's own arrays, updated by sim.read_into.
            self._finger_eff = np.zeros(2)
            for i, name in enumerate(FINGER_JOINT_NAMES):
                self.joint_state_interface.register_handle(
                    JointStateHandle(name, i, sim.finger_q, sim.finger_dq, self._finger_eff))
        self.state_interface = FrankaStateInterface()
        self.state_interface.register_handle(FrankaStateHandle(ROBOT_RESOURCE, self.get_robot_state))
        # Cartesian commands: O_T_EE (4x4) or O_dP_EE (6), each with its elbow (zeros: none).
        self._pose_cmd = np.eye(4)
        self._pose_elbow_cmd = np.zeros(2)
        self._twist_cmd = np.zeros(6)
        self._twist_elbow_cmd = np.zeros(2)
        self.pose_cartesian_interface = FrankaPoseCartesianInterface()
        self.pose_cartesian_interface.register_handle(
            FrankaCartesianPoseHandle(ROBOT_RESOURCE, self.get_robot_state, self._pose_cmd, self._pose_elbow_cmd))
        self.velocity_cartesian_interface = FrankaVelocityCartesianInterface()
        self.velocity_cartesian_interface.register_handle(FrankaCartesianVelocityHandle(
            ROBOT_RESOURCE, self.get_robot_state, self._twist_cmd, self._twist_elbow_cmd))
        self.model_interface = FrankaModelInterface()
        self.model_interface.register_handle(FrankaModelHandle(MODEL_RESOURCE, self.franka_model,
                                                               self.get_robot_state))
        for iface in (self.joint_state_interface, self.position_interface, self.velocity_interface,
                      self.effort_interface, self.state_interface, self.model_interface,
                      self.pose_cartesian_interface, self.velocity_cartesian_interface):
            self.register_interface(iface)

        # Control constants.
        lim = self.limits
        self._K_ref = np.array(cfg.stiffness)
        self._D_ref = np.array(cfg.damping)
        self._K = self._K_ref.copy()  # set_joint_impedance replaces K and D
        self._D = self._D_ref.copy()
        self.cartesian_stiffness = np.array(DEFAULT_CARTESIAN_IMPEDANCE)  # set_cartesian_impedance
        self._cartesian_impedance_on = cfg.internal_controller == "cartesian_impedance"
        self._ik_T, self._ik_J = np.eye(4), np.zeros((6, n))
        self._tau_max = np.asarray(lim.tau_max, dtype=float)
        self._q_lo = np.asarray(lim.q_min, dtype=float)
        self._q_hi = np.asarray(lim.q_max, dtype=float)
        # Hold and resync targets stay a hair inside the limits (the measured check has no slack).
        self._hold_lo = self._q_lo + HOLD_LIMIT_MARGIN
        self._hold_hi = self._q_hi - HOLD_LIMIT_MARGIN
        self._a_brake = np.asarray(lim.ddq_max, dtype=float)
        self._brake_step = self._a_brake * dt
        self._half_inv_a = 0.5 / self._a_brake
        self._dtau_step = (np.asarray(lim.dtau_max, dtype=float) - _TORQUE_RATE_EPS) * dt
        self._feedforward = cfg.mass_feedforward
        # With the mass feedforward, the feedback goes through M(q) as well (computed torque):
        # K and D are scaled to accelerations by the joint inertias at the start pose, so at that
        # pose the feedback is the plain joint impedance.  A joint-space D on a mode of low inertia
        # is unstable with explicit 1 ms integration (joints 1 and 3 with their axes nearly
        # aligned, panda_joint2 near 0, had 60 Nm s/rad on ~0.02 kg m^2: it diverged into a
        # joint_velocity_violation); through M(q) every mode gets the same, stable, dynamics.
        self._inertia0 = np.diag(self.model.mass(START_POSE)).copy()
        self._K_acc = self._K / self._inertia0
        self._D_acc = self._D / self._inertia0
        self.processor = fci.CommandProcessor(lim, cfg.rate_limiting, cfg.cutoff_frequency, dt)
        self._track_consts = np.array([self._q_lo, self._q_hi, self._half_inv_a, np.asarray(lim.dq_max, dtype=float),
                                       self._tau_max])
        self._track_acc = np.zeros(n)
        self._track_tau = np.zeros(n)
        self.cartesian_processor = fci_cartesian.CartesianCommandProcessor(
            cfg.rate_limiting, cfg.cutoff_frequency, q3_limits=(lim.q_min[2], lim.q_max[2]), dt=dt)
        self._loss = cfg.packet_loss_model() if cfg.packet_loss_enabled else None
        self._loss_cycle = 0
        self._eff_lost = 0  # consecutive lost packets in effort-only mode
        # Command mode, from the claims of the running controllers.
        self._running: dict = {}  # controller name -> list of InterfaceResources
        self._active_mode: Optional[str] = None  # None, "position", "velocity", "effort"
        self._effort_combined = False  # an effort command added on top of position / velocity
        # The desired state the impedance tracks *now* (RobotState q_d, dq_d, ddq_d).
        self._q_d = np.clip(self._q, self._q_lo, self._q_hi)
        self._dq_d = np.zeros(n)
        self._ddq_d = np.zeros(n)
        self._holding = True  # the target is the hold / brake generator, not a command
        self._zero = np.zeros(n)
        self._tau_cmd_last = np.zeros(n)  # last effort command (after rate limiting)
        self._tau_J_d = np.zeros(n)
        self._tau_cmd_applied = np.zeros(n)  # last torque sent to the joints (tau_J_d = this - gravity)
        self._tau_prev = np.zeros(n)
        self._dtau = np.zeros(n)
        # Errors.
        self._in_reflex = False
        self.current_errors = Errors()
        self.last_motion_errors = Errors()
        self.last_violations: list = []
        self.reflex_count = 0
        self.on_reflex: Optional[Callable[[list], None]] = None
        # control_command_success_rate: received packets over the last SUCCESS_WINDOW cycles.
        self._received = np.ones(SUCCESS_WINDOW, dtype=bool)
        self._received_sum = SUCCESS_WINDOW
        self._received_i = 0
        self._pos_cmd[:] = self._q_d
        self.processor.reset(self._q_d)
        # External torque estimate and collision detection.
        self._tau_filter = ExternalTorqueFilter(cfg.external_torque_cutoff, dt)
        self.tau_ext = self._tau_filter.value  # tau_ext_hat_filtered (updated in place)
        self._residual = np.zeros(n)
        self._ddq_meas = np.zeros(n)
        self._q_prev = self._q.copy()
        self._dq_prev = self._dq.copy()
        self._prev_steps: Optional[int] = None  # sim.steps at the previous read (None: no previous state)
        self._prev_teleports = sim.teleports
        self.wrench = np.zeros(6)  # O_F_ext_hat_K (valid when _wrench_fresh)
        self._wrench_fresh = True
        self._cartesian_state = False  # the state's Cartesian command fields are set
        self.detector = CollisionDetector(CollisionBehavior())
        self._quiet_torque = self._quiet_level()
        self._collisions: list = []  # collisions found by read(), a reflex in write()
        self._robot_state = _LazyRobotState(self._compute_state, current_errors=self.current_errors,
                                            last_motion_errors=self.last_motion_errors)
        self._g_q = self._q.copy()  # configuration of the last applied torque (for tau_J_d)
        # Measured fields share the arrays read() updates in place (nothing else writes them).
        rs = self._robot_state
        rs.q = rs.theta = self._q  # motor side = link side: the simulated joints are rigid
        rs.dq = rs.dtheta = self._dq
        rs.tau_J, rs.dtau_J, rs.tau_ext_hat_filtered = self._tau, self._dtau, self.tau_ext
        d = self.detector
        rs.joint_contact, rs.joint_collision = d.joint_contact, d.joint_collision
        rs.cartesian_contact, rs.cartesian_collision = d.cartesian_contact, d.cartesian_collision
        self._fill_frames()
        self._fill_state()
        self.warm_kernels()

    def warm_kernels(self) -> None:
        """Call each compiled kernel once, with the argument types of the 1 kHz cycle and scratch outputs
        (no state changes): numba loads a kernel from its on-disk cache (or compiles it, without one) at
        its first call, 5-15 ms each, and that must not happen in the loop (strict real time: 20 ms late
        is a reflex).  Nothing to do where the kernels are off (:data:`.compiled.ENABLED`)."""
        chain = self._chain
        if chain is None:
            return
        self.processor.warm_kernel()
        chain.inverse_dynamics(self._q, self._dq, self._dq)
        chain.mass_matrix(self._q)
        p = self.processor
        track_joint(self._q, self._dq, self._q_d, self._dq_d, p.q_d, p.dq_d, p.ddq_d, self._feedforward,
                    self._K, self._D, self._K_acc, self._D_acc, self._track_consts, chain.X_R, chain.X_p,
                    chain.axis, chain.body_link, chain.mass, chain.com, chain.inertia, chain.gravity,
                    np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS))
        f = self._tau_filter
        estimate_residual(self._q_prev, self._dq_prev, self._dq, self.sim.applied_torque, self.dt, f.gain,
                          chain.X_R, chain.X_p, chain.axis, chain.body_link, chain.mass, chain.com, chain.inertia,
                          chain.gravity, np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS), f.value.copy())

    # -- state --------------------------------------------------------------------------------
    def get_robot_state(self) -> RobotState:
        """The robot state of this cycle.  Fields that need the model (O_T_EE, O_T_EE_d,
        O_dP_EE_d, tau_J_d, K_F_ext_hat_K) are computed when first read in a cycle."""
        return self._robot_state

    def object_poses(self, dynamic_only: bool = False) -> dict:
        """{name: ((x, y, z), (qx, qy, qz, qw))} of the scene's objects in panda_link0 (the
        world frame).  A few PyBullet calls: read it at a low rate, between cycles."""
        return object_poses(self.sim.client, self._dynamic_bodies if dynamic_only else self.scene_bodies)

    @property
    def robot_state(self) -> RobotState:
        return self._robot_state

    def _compute_state(self, group: str) -> None:
        rs = self._robot_state
        lazy = rs._lazy
        if group == "pose":
            lazy["O_T_EE"] = self.sim.link_pose(Frame.FLANGE) @ self.frames.F_T_EE
        elif group == "wrench":
            if not self._wrench_fresh:
                self._update_wrench()
            lazy["O_F_ext_hat_K"] = self.wrench.copy()
            R_K = rs.O_T_EE[:3, :3] @ self.frames.EE_T_K[:3, :3]
            lazy["K_F_ext_hat_K"] = wrench_in_frame(self.wrench, R_K)
        elif group == "torque":
            lazy["tau_J_d"] = self._tau_cmd_applied - self.model.gravity(self._g_q)
        else:  # desired: the pose and twist of the desired joint state
            q_d = self._robot_state.q_d
            T, J = self.franka_model.pose_and_zero_jacobian(Frame.END_EFFECTOR, q_d)
            lazy["O_T_EE_d"] = T
            lazy["O_dP_EE_d"] = J @ self._robot_state.dq_d

    def _fill_frames(self) -> None:
        """The frame and inertia fields (they change only through the set_* commands)."""
        rs = self._robot_state
        f = self.frames
        rs.F_T_EE, rs.F_T_NE, rs.NE_T_EE, rs.EE_T_K = (np.array(a) for a in (f.F_T_EE, f.F_T_NE, f.NE_T_EE, f.EE_T_K))
        for prefix, part in (("ee", self.end_effector), ("load", self.load), ("total", self.total)):
            setattr(rs, f"m_{prefix}", part.mass)
            setattr(rs, f"F_x_C{prefix}", np.array(part.com))
            setattr(rs, f"I_{prefix}", np.array(part.inertia))

    @property
    def active_mode(self) -> Optional[str]:
        """None, "position", "velocity" or "effort" (see also :attr:`effort_combined`)."""
        return self._active_mode

    @property
    def effort_combined(self) -> bool:
        return self._effort_combined

    @property
    def in_reflex(self) -> bool:
        return self._in_reflex

    @property
    def robot_mode(self) -> int:
        if self._in_reflex:
            return RobotMode.REFLEX
        return RobotMode.MOVE if self._active_mode is not None else RobotMode.IDLE

    def has_errors(self) -> bool:
        return bool(self.current_errors)

    def _fill_state(self) -> None:
        rs = self._robot_state
        rs.invalidate()
        rs.q_d[:] = self._q_d
        rs.dq_d[:] = self._dq_d
        rs.ddq_d[:] = self._ddq_d
        rs.elbow[0] = self._q[2]
        rs.elbow[1] = -1.0 if self._q[3] < 0.0 else 1.0
        rs.elbow_d[0] = self._q_d[2]
        rs.elbow_d[1] = -1.0 if self._q_d[3] < 0.0 else 1.0
        if self._active_mode in _CARTESIAN_MODES and not self._holding:
            cp = self.cartesian_processor
            rs.O_T_EE_c[:] = cp.pose
            rs.O_dP_EE_c[:] = cp.twist
            rs.O_ddP_EE_c[:] = cp.acceleration
            rs.elbow_c[:] = cp.elbow
            rs.delbow_c[:] = cp.delbow
            rs.ddelbow_c[:] = cp.ddelbow
            self._cartesian_state = True
        elif self._cartesian_state:  # no Cartesian motion: zeros, as libfranka reports them
            for a in (rs.O_T_EE_c, rs.O_dP_EE_c, rs.O_ddP_EE_c, rs.elbow_c, rs.delbow_c, rs.ddelbow_c):
                a[:] = 0.0
            self._cartesian_state = False
        rs.time = self.sim.time
        rs.control_command_success_rate = self._received_sum / SUCCESS_WINDOW
        rs.robot_mode = self.robot_mode
        rs.current_errors = self.current_errors
        rs.last_motion_errors = self.last_motion_errors

    # -- cycle --------------------------------------------------------------------------------
    def read(self, time: float, period: float) -> None:
        """Measured state into the joint handles and :attr:`robot_state`; the external torque
        and wrench estimate and the contact / collision flags of the step just taken."""
        self._cycle_time = time
        self.sim.read_into(self._q, self._dq)
        tau = self.sim.applied_torque
        np.subtract(tau, self._tau_prev, out=self._dtau)
        self._dtau /= self.dt
        self._tau_prev[:] = tau
        self._tau[:] = tau
        self._estimate_external(tau)
        self._fill_state()

    def _estimate_external(self, tau: np.ndarray) -> None:
        """tau_ext: the torque the joints applied during the last step minus what the model needs
        for the motion it produced (M ddq + c + g at the step's start, ddq by difference),
        low-pass filtered; the wrench at K from it; contact and collision flags."""
        sim = self.sim
        steps, prev = sim.steps, self._prev_steps
        if steps == prev:
            return  # read twice without a step: nothing new
        if prev is not None and steps == prev + 1 and sim.teleports == self._prev_teleports:
            c = self._chain
            if c is not None:
                f = self._tau_filter
                estimate_residual(self._q_prev, self._dq_prev, self._dq, tau, self.dt, f.gain, c.X_R, c.X_p, c.axis,
                                  c.body_link, c.mass, c.com, c.inertia, c.gravity, self._ddq_meas, self._residual,
                                  f.value)
            else:
                np.subtract(self._dq, self._dq_prev, out=self._ddq_meas)
                self._ddq_meas /= self.dt
                np.subtract(tau, self.model.inverse_dynamics(self._q_prev, self._dq_prev, self._ddq_meas),
                            out=self._residual)
                self._tau_filter.update(self._residual)
        self._prev_steps = steps
        self._prev_teleports = sim.teleports
        self._q_prev[:] = self._q
        self._dq_prev[:] = self._dq
        det = self.detector
        self._wrench_fresh = False
        if _all_below(self.tau_ext.tolist(), self._quiet_torque):
            det.clear_contacts()  # below every lower threshold and the wrench floor
            self._collisions = []
            return
        self._update_wrench()
        armed = self._active_mode is not None and not (self._in_reflex or self._holding)
        accelerating = not _all_below(self._ddq_d.tolist(), ACCELERATION_PHASE, inclusive=True)
        found = det.update_joint(self.tau_ext, accelerating, armed)
        found += det.update_cartesian(self.wrench, accelerating, armed)
        self._collisions = found

    def _update_wrench(self) -> None:
        """O_F_ext_hat_K from tau_ext through the pseudo-inverse of K's transposed Jacobian."""
        J = self.franka_model.zero_jacobian(Frame.STIFFNESS, self._q)
        self.wrench[:] = estimate_wrench(J, self.tau_ext)
        self._wrench_fresh = True

    def write(self, time: float, period: float, lost: bool = False) -> list:
        """One FCI cycle; returns the violations that caused a reflex in this cycle (usually []).

        ``lost=True``: no command packet arrived this millisecond (the control loop was late);
        the robot extrapolates the last commanded state, as it does for injected packet loss.
        """
        q, dq = self._q, self._dq
        if self._collisions:
            found, self._collisions = self._collisions, []
            if not (self._in_reflex or self._holding):
                return self._reflex(found)
        if self._in_reflex or self._holding:
            if not self._in_reflex:
                violations = fci.check_measured_state(q, dq, self.limits)
                if violations:
                    return self._reflex(violations)
            self._hold_cycle()
            return []

        mode = self._active_mode
        cartesian_impedance = False
        lost = lost or (self._loss is not None and self._loss.lost(self._loss_cycle))
        self._loss_cycle += 1
        self._count_received(not lost)
        tau_eff = None
        if mode == MODE_EFFORT:
            violations = []
            if lost:
                self._eff_lost += 1
                if self._eff_lost >= fci.MAX_CONSECUTIVE_LOST:
                    violations.append(fci.communication_violation(self._eff_lost))
            else:
                self._eff_lost = 0
        elif mode in _CARTESIAN_MODES:
            cp = self.cartesian_processor
            if lost:
                cp.extrapolate()
            elif mode == MODE_CARTESIAN_POSE:
                cp.process_pose(self._pose_cmd, self._pose_elbow_cmd if self._pose_elbow_cmd.any() else None)
            else:
                cp.process_velocity(self._twist_cmd, self._twist_elbow_cmd if self._twist_elbow_cmd.any() else None)
            violations = list(cp.last_violations)
            if not violations:
                q_n, dq_n, ddq_n, violations = self._cartesian_ik(cp.pose, cp.elbow[0])
                cartesian_impedance = self._cartesian_impedance_on
        else:
            proc = self.processor
            if lost:
                q_n, dq_n, ddq_n = proc.extrapolate()
            elif mode == MODE_POSITION:
                q_n, dq_n, ddq_n = proc.process_position(self._pos_cmd)
            else:
                q_n, dq_n, ddq_n = proc.process_velocity(self._vel_cmd)
            violations = list(proc.last_violations)
            if not violations:
                if not (lost or self._effort_combined) and self._track_compiled(q_n, dq_n, ddq_n):
                    return []
                violations = self._check_stopping(q_n, dq_n)
        if mode == MODE_EFFORT or self._effort_combined:
            if lost:
                tau_eff = self._tau_cmd_last
            else:
                tau_eff = self._limit_torque_rate(self._eff_cmd)
                violations.extend(fci.check_torque(tau_eff, self._tau_cmd_last, self.limits, self.dt))
        violations.extend(fci.check_measured_state(q, dq, self.limits))
        if violations:
            return self._reflex(violations)

        if mode == MODE_EFFORT:
            g = self.model.gravity(q)
            tau = g + tau_eff
            # Torque control has no motion generator: the desired state is the measured one.
            self._q_d[:] = q
            self._dq_d[:] = dq
            self._ddq_d[:] = 0.0
        elif self._effort_combined:
            # libfranka's control(torque, motion generator): the torque replaces the internal
            # controller; the motion generator's (checked) sample is the desired state reported.
            g = self.model.gravity(q)
            tau = g + tau_eff
            self._q_d[:] = q_n
            self._dq_d[:] = dq_n
            self._ddq_d[:] = ddq_n
        elif cartesian_impedance:
            tau, g = self._cartesian_impedance(q_n, dq_n, ddq_n)
        else:
            tau, g = self._impedance(q_n, dq_n, ddq_n)
        if tau_eff is not None:
            self._tau_cmd_last = np.array(tau_eff)
        self._apply(tau, g)
        return []

    def step(self) -> None:
        """One 1 ms physics step under the torque computed by :meth:`write` (the hand's command
        advanced first, a few float operations unless a phase changes)."""
        if self.gripper is not None:
            self.gripper.update(self._cycle_time)
        self.sim.step()

    # -- internals ------------------------------------------------------------------------------
    def _cartesian_ik(self, T_c: np.ndarray, elbow: float):
        """The robot's inverse kinematics of a Cartesian sample: from the desired joint state
        q_d, one Newton step onto the commanded end-effector pose with joint 3 at the elbow
        (the remaining 6 joints solve the 6-D pose exactly: no redundancy left).  Returns
        (q_n, dq_n, ddq_n, violations); the joint signal is checked as a joint command would be,
        flagged cartesian_motion_generator_joint_*."""
        q_d = self._q_d
        T, J = self.franka_model.pose_and_zero_jacobian(Frame.END_EFFECTOR, q_d)
        self._ik_T, self._ik_J = T, J  # the desired pose and Jacobian now (the Cartesian impedance's)
        e = fci_cartesian.pose_error(T_c, T)
        d3 = elbow - q_d[2]
        e -= J[:, 2] * d3
        q_n = q_d.copy()
        try:
            q_n[_IK_JOINTS] += np.linalg.solve(J[:, _IK_JOINTS], e)
        except np.linalg.LinAlgError:
            v = fci_cartesian.CartesianViolation(
                "frame", "invalid", 0.0, 0.0, fci_cartesian.FLAG_JOINT[fci.FLAG_CMD_VELOCITY],
                "the commanded pose needs infinite joint velocity: the arm is at a singular configuration")
            return q_d, self._dq_d, self._ddq_d, [v]
        q_n[2] += d3
        dt = self.dt
        dq_n = (q_n - q_d) / dt
        ddq_n = (dq_n - self._dq_d) / dt
        dddq_n = (ddq_n - self._ddq_d) / dt
        bad = fci.check_joint_command(q_n, dq_n, ddq_n, dddq_n, self.limits, fci.POSITION_MODE)
        if not bad:
            bad = self._check_stopping(q_n, dq_n)
        if bad:
            flags = fci_cartesian.FLAG_JOINT
            bad = [_reflag(v, flags.get(v.flag, flags[fci.FLAG_CMD_VELOCITY])) for v in bad]
        return q_n, dq_n, ddq_n, bad

    def _cartesian_impedance(self, q_n, dq_n, ddq_n):
        """The Cartesian internal controller: a spring-damper at the end effector towards the
        desired pose now, the joint impedance in the null space, the IK motion's feedforward:

            tau = J^T (K_x e + D_x (J_d dq_d - J dq)) + (I - J^T J^+T) (K (q_d - q) + D (dq_d - dq))
                  + M(q) ddq_n + c(q, dq) + g(q)

        e the pose error of the desired pose (FK of q_d) against the measured one, K_x
        set_cartesian_impedance's stiffness, D_x = 2 sqrt(K_x Lambda_ii) (critical damping on the
        diagonal of the Cartesian inertia Lambda = (J M^-1 J^T)^-1)."""
        q, dq = self._q, self._dq
        T = self.sim.link_pose(Frame.FLANGE) @ self.frames.F_T_EE  # measured, no model reset needed
        J = self.franka_model.zero_jacobian(Frame.END_EFFECTOR, q)
        e = fci_cartesian.pose_error(self._ik_T, T)
        lam = np.linalg.inv(J @ np.linalg.solve(self.model.mass(q), J.T))
        Kx = self.cartesian_stiffness
        Dx = 2.0 * np.sqrt(Kx * np.maximum(np.diag(lam), 0.0))
        F = Kx * e + Dx * (self._ik_J @ self._dq_d - J @ dq)
        tau_joint = self._K * (self._q_d - q) + self._D * (self._dq_d - dq)
        # null-space projection: tau_joint - J^T (J J^T)^-1 J tau_joint (J^+T of a full-rank J)
        tau = J.T @ (F - estimate_wrench(J, tau_joint)) + tau_joint
        tau += self.model.inverse_dynamics(q, dq, ddq_n if self._feedforward else self._zero)
        self._q_d[:] = q_n
        self._dq_d[:] = dq_n
        self._ddq_d[:] = ddq_n
        return tau, None

    def _track_compiled(self, q_n, dq_n, ddq_n) -> bool:
        """A fine joint sample's stopping and measured checks, impedance and clamp in the compiled kernel
        (:func:`track_joint`), the torque applied; False (nothing changed) where numba is absent, the
        model has no compiled chain (a payload's correction) or a check fails: then the numpy path runs."""
        chain = self._chain
        if chain is None:
            return False
        tau = self._track_tau
        if not track_joint(self._q, self._dq, self._q_d, self._dq_d, q_n, dq_n, ddq_n, self._feedforward,
                           self._K, self._D, self._K_acc, self._D_acc, self._track_consts, chain.X_R, chain.X_p,
                           chain.axis, chain.body_link, chain.mass, chain.com, chain.inertia, chain.gravity,
                           self._track_acc, tau):
            return False
        self._q_d[:] = q_n
        self._dq_d[:] = dq_n
        self._ddq_d[:] = ddq_n
        self.sim.hold_torques(tau)
        self._tau_cmd_applied[:] = tau
        self._g_q[:] = self._q
        self._robot_state.invalidate()
        return True

    @property
    def _chain(self):
        """The model's compiled chain when the compiled cycle may run (numba present, no payload)."""
        return getattr(self.model, "chain", None) if compiled.ENABLED else None

    def _impedance(self, q_n, dq_n, ddq_n):
        """Torque tracking the current desired state; the target then advances to (q_n, dq_n, ddq_n).

        tau = K (q_d - q) + D (dq_d - dq) + M(q) ddq_n + c(q, dq) + g(q), with (q_d, dq_d) the
        desired state for now and ddq_n the acceleration that takes it to the next sample.
        """
        q, dq = self._q, self._dq
        g = None  # gravity for tau_J_d is computed only when the robot state is read
        if self._feedforward:
            a_fb = self._K_acc * (self._q_d - q) + self._D_acc * (self._dq_d - dq)
            tau = self.model.inverse_dynamics(q, dq, ddq_n + a_fb)
        else:
            tau = self._K * (self._q_d - q) + self._D * (self._dq_d - dq) + self.model.inverse_dynamics(
                q, dq, self._zero)
        self._q_d[:] = q_n
        self._dq_d[:] = dq_n
        self._ddq_d[:] = ddq_n
        return tau, g

    def _hold_cycle(self) -> None:
        """Hold: brake the target at ddq_max to rest (already at rest: stay), inside the limits."""
        v = self._dq_d
        if v.any():
            # Brake at ddq_max, harder where that would no longer stop inside the limits (a
            # reflex raised because the motion could not stop in time arrives here).
            room = np.where(v > 0, self._hold_hi - self._q_d, self._q_d - self._hold_lo)
            with np.errstate(divide="ignore", invalid="ignore"):
                need = np.where(room > 1e-12, v * v / (2.0 * room), np.inf) * self.dt
            step = np.maximum(self._brake_step, need)
            v_n = v - np.sign(v) * np.minimum(np.abs(v), step)
            q_n = self._q_d + v_n * self.dt
            clipped = (q_n < self._hold_lo) | (q_n > self._hold_hi)
            if clipped.any():
                np.clip(q_n, self._hold_lo, self._hold_hi, out=q_n)
                v_n[clipped] = 0.0
            ddq_n = (v_n - v) / self.dt
        else:
            q_n, v_n, ddq_n = self._q_d.copy(), self._zero, self._zero
        tau, g = self._impedance(q_n, v_n, ddq_n)
        self._apply(tau, g)

    def _check_stopping(self, q_n, dq_n) -> list:
        """Early position-limit reflex: the new sample cannot brake to rest inside the limits."""
        # Fast path: v^2 / (2 a) bounds the sampled braking distance from above.
        ub = q_n + dq_n * np.abs(dq_n) * self._half_inv_a
        if ((ub <= self._q_hi) & (ub >= self._q_lo)).all():
            return []
        stop = q_n + np.sign(dq_n) * braking_distance(dq_n, self._a_brake, self.dt)
        bad = (stop > self._q_hi) | (stop < self._q_lo)
        if not bad.any():
            return []
        out = []
        for i in np.flatnonzero(bad):
            i = int(i)
            limit = self._q_hi[i] if stop[i] > self._q_hi[i] else self._q_lo[i]
            out.append(StoppingViolation(
                i, JOINT_NAMES[i], "position", float(q_n[i]), float(limit), fci.FLAG_CMD_POSITION,
                velocity=float(dq_n[i]), stop_position=float(stop[i]), ddq_max=float(self._a_brake[i])))
        return out

    def _count_received(self, ok: bool) -> None:
        i = self._received_i
        self._received_sum += int(ok) - int(self._received[i])
        self._received[i] = ok
        self._received_i = (i + 1) % SUCCESS_WINDOW

    def _limit_torque_rate(self, tau_cmd: np.ndarray) -> np.ndarray:
        tau_cmd = np.array(tau_cmd, dtype=float)
        if not self.config.rate_limiting:
            return tau_cmd
        last = self._tau_cmd_last
        # NaN passes through (np.clip keeps it), so the torque check reports it.
        return last + np.clip(tau_cmd - last, -self._dtau_step, self._dtau_step)

    def _apply(self, tau: np.ndarray, g) -> None:
        """Clamp to tau_max and apply.  ``g`` is unused here: tau_J_d (desired torque without
        gravity) is derived from the applied torque when the robot state is read."""
        np.clip(tau, -self._tau_max, self._tau_max, out=tau)
        self.sim.apply_torques(tau)
        self._tau_cmd_applied[:] = tau
        self._g_q[:] = self._q
        self._robot_state.invalidate()

    def _start_hold(self, from_command: bool) -> None:
        """Switch the target to the hold generator: brake from the desired state the arm tracks
        (``from_command``) or from the measured state, then stay."""
        if not from_command:
            self._q_d[:] = self._q
            self._dq_d[:] = self._dq
        clipped = (self._q_d < self._hold_lo) | (self._q_d > self._hold_hi)
        if clipped.any():
            np.clip(self._q_d, self._hold_lo, self._hold_hi, out=self._q_d)
            self._dq_d[clipped] = 0.0
        self._ddq_d[:] = 0.0
        self._holding = True

    def _reflex(self, violations: list) -> list:
        self._in_reflex = True
        self.reflex_count += 1
        flags = Errors(v.flag for v in violations)
        self.current_errors = self.current_errors | flags
        self.last_motion_errors = flags
        self.last_violations = list(violations)
        was_motion = not self._holding and self._active_mode in _MOTION_MODES
        self._start_hold(from_command=was_motion)
        self._hold_cycle()
        rs = self.robot_state
        rs.robot_mode = RobotMode.REFLEX
        rs.current_errors = self.current_errors
        rs.last_motion_errors = self.last_motion_errors
        log.error("reflex: %s", "; ".join(v.message() for v in violations))
        cb = self.on_reflex
        if cb is not None:
            try:
                cb(list(violations))
            except Exception as exc:  # noqa: BLE001 - the loop must keep holding the arm
                log.error("on_reflex callback raised %s: %s", type(exc).__name__, exc, exc_info=exc)
        return list(violations)

    def clear_errors(self) -> None:
        """Error recovery: clear current_errors (last_motion_errors keeps the last), leave REFLEX
        and re-sync the command processor and the hold target to the measured state."""
        self._in_reflex = False
        self.current_errors = Errors()
        self.last_violations = []
        self.detector.reset()
        self._collisions = []
        self._resync()
        self._holding = self._active_mode is None
        rs = self.robot_state
        rs.current_errors = self.current_errors
        rs.robot_mode = self.robot_mode

    # -- robot commands (franka_control's set_* services) -------------------------------------
    # Accepted while no controller commands the arm, else CommandRejected with libfranka's text;
    # a bad value is a ValueError naming it.  Call them between cycles (the node runs them in
    # its loop thread).

    def _require_idle(self, command: str) -> None:
        if self._active_mode is not None:
            raise rejected(command)

    @property
    def joint_stiffness(self) -> np.ndarray:
        return self._K.copy()

    @property
    def joint_damping(self) -> np.ndarray:
        return self._D.copy()

    def set_joint_impedance(self, stiffness) -> None:
        """setJointImpedance: the internal joint impedance's K; D follows (damping ratios of the
        configured gains kept, capped where the 1 ms integration needs it)."""
        K = check_gains(stiffness, NUM_JOINTS, "joint_stiffness", "Nm/rad")
        self._require_idle("Set Joint Impedance")
        D = joint_damping(K, self._K_ref, self._D_ref)
        m_eff = 1.0 / np.diag(np.linalg.inv(self.model.mass(self._q)))
        K, D = stable_joint_gains(K, D, m_eff, self.dt, JOINT_NAMES)
        # fresh writable float arrays: the compiled cycle takes them, and one array type only (a new
        # type would make numba compile the kernel again, a second's stall in the loop)
        K, D = np.array(K, dtype=float), np.array(D, dtype=float)
        self._K, self._D = K, D
        self._K_acc, self._D_acc = K / self._inertia0, D / self._inertia0  # the computed-torque feedback

    def set_cartesian_impedance(self, stiffness) -> None:
        """setCartesianImpedance: the stiffness of the Cartesian internal controller (used for
        Cartesian commands with ``internal_controller: cartesian_impedance``)."""
        K = check_gains(stiffness, 6, "cartesian_stiffness", "N/m or Nm/rad")
        self._require_idle("Set Cartesian Impedance")
        self.cartesian_stiffness = K

    def set_EE_frame(self, NE_T_EE) -> None:
        """setEE: the end effector in the nominal end-effector frame (moves O_T_EE, F_T_EE, K)."""
        T = check_transform(NE_T_EE, "NE_T_EE")
        self._require_idle("Set NE to EE")
        self._set_frames(self.frames.replace(NE_T_EE=T))

    def set_K_frame(self, EE_T_K) -> None:
        """setK: the stiffness frame in the end-effector frame (where the wrench is estimated)."""
        T = check_transform(EE_T_K, "EE_T_K")
        self._require_idle("Set EE to K")
        self._set_frames(self.frames.replace(EE_T_K=T))

    def _set_frames(self, frames: FrameConfig) -> None:
        self.frames = frames
        self.franka_model.frames = frames
        self._fill_frames()
        self._wrench_fresh = False
        self._fill_state()

    @property
    def collision_behavior(self) -> CollisionBehavior:
        return self.detector.behavior

    def set_collision_behavior(self, behavior: CollisionBehavior) -> None:
        """setCollisionBehavior: contact (lower) and collision (upper) thresholds."""
        if not isinstance(behavior, CollisionBehavior):
            raise TypeError(f"set_collision_behavior needs a CollisionBehavior, got {type(behavior).__name__}")
        self._require_idle("Set Collision Behavior")
        self.detector.set_behavior(behavior)
        self._quiet_torque = self._quiet_level()

    def _quiet_level(self) -> float:
        b = self.detector.behavior
        return min(WRENCH_TORQUE_FLOOR, float(np.min(b.lower_torque_thresholds_acceleration)),
                   float(np.min(b.lower_torque_thresholds_nominal)))

    def set_load(self, mass, F_x_Cload=(0.0, 0.0, 0.0), load_inertia=(0.0,) * 9) -> None:
        """setLoad: a payload on the flange (mass kg, centre of mass in F m, inertia about it
        kg m^2, 3x3 or 9 column-major).  The simulation carries it and the model includes it."""
        load = check_load(mass, F_x_Cload, load_inertia)
        self._require_idle("Set Load")
        self.sim.set_payload(load)
        self.load = load
        self.total = combine(self.end_effector, load)
        self._prev_steps = None  # the last step ran without the load: no residual from it
        self._fill_frames()
        self._robot_state.invalidate()

    def _resync(self) -> None:
        """A new motion starts here: processor and target at the measured q, at rest; position
        command := measured q, velocity and effort commands := 0."""
        np.clip(self._q, self._hold_lo, self._hold_hi, out=self._q_d)
        self._dq_d[:] = 0.0
        self._ddq_d[:] = 0.0
        self.processor.reset(self._q_d)
        self._pos_cmd[:] = self._q_d
        self._vel_cmd[:] = 0.0
        self._eff_cmd[:] = 0.0
        self._tau_cmd_last = np.zeros(NUM_JOINTS)
        self._eff_lost = 0
        # A Cartesian motion starts at the pose and elbow of the desired state.
        T = self.franka_model.pose(Frame.END_EFFECTOR, self._q_d)
        elbow = (float(self._q_d[2]), -1.0 if self._q_d[3] < 0.0 else 1.0)
        self.cartesian_processor.reset(T, elbow)
        self._pose_cmd[:] = T
        self._twist_cmd[:] = 0.0
        self._pose_elbow_cmd[:] = 0.0
        self._twist_elbow_cmd[:] = 0.0

    # -- switching ------------------------------------------------------------------------------
    def check_for_conflict(self, infos: Iterable[ControllerInfo]) -> Optional[str]:
        """franka_hw's claim rules (:func:`claim_policy.franka_conflict`)."""
        from .claim_policy import franka_conflict

        return franka_conflict(infos, JOINT_NAMES)

    @staticmethod
    def _arm_interfaces(claims) -> set:
        arm = set(JOINT_NAMES) | {ROBOT_RESOURCE}
        return {ir.hardware_interface for ir in claims if set(ir.resources) & arm}

    def is_moving(self) -> bool:
        """Whether the arm or its desired state is moving (a stop still braking counts)."""
        return self._moving_message() is not None

    def _moving_message(self) -> Optional[str]:
        dq, dq_d = np.abs(self._dq), np.abs(self._dq_d)
        if dq.max() <= MOVING_VELOCITY and dq_d.max() <= MOVING_VELOCITY:
            return None
        i = int(np.argmax(np.maximum(dq, dq_d)))
        return (f"{JOINT_NAMES[i]} is moving at {self._dq[i]:.4f} rad/s (desired {self._dq_d[i]:.4f} rad/s); "
                f"a motion starts at rest: stop the running controller and let the arm come to rest first")

    def prepare_switch(self, start: list, stop: list) -> Optional[str]:
        """Refuse to start a commanding controller while the robot is in reflex, or while the
        arm is moving: a new motion starts from the current state at rest (dq = ddq = 0), so
        starting one mid-motion would be a velocity step the arm cannot follow."""
        commanding = [i for i in start if self._arm_interfaces(i.claimed_resources) & _COMMAND_INTERFACES]
        if not commanding:
            return None
        if self._in_reflex:
            return (f"the robot is in reflex ({', '.join(sorted(self.current_errors.active))}); "
                    f"run error recovery before starting {commanding[0].name!r}")
        moving = self._moving_message()
        if moving is not None:
            return f"cannot start {commanding[0].name!r}: {moving}"
        return None

    def do_switch(self, start: list, stop: list) -> None:
        """Track the running controllers' claims; a controller starting a motion restarts the
        command processor from the measured state."""
        for info in stop:
            self._running.pop(getattr(info, "name", info), None)
        for info in start:
            self._running[info.name] = list(info.claimed_resources)
        restart = any(self._arm_interfaces(i.claimed_resources) & _COMMAND_INTERFACES for i in start)
        self._update_mode(restart)

    def hold_position(self, claimed_resources: list) -> None:
        """A controller was aborted: forget its claims and hold the joints it commanded."""
        aborted = {(ir.hardware_interface, r) for ir in claimed_resources for r in ir.resources}
        for name, claims in list(self._running.items()):
            if {(ir.hardware_interface, r) for ir in claims for r in ir.resources} & aborted:
                del self._running[name]
        self._update_mode(restart=False)

    def _update_mode(self, restart: bool) -> None:
        ifaces: set = set()
        for claims in self._running.values():
            ifaces |= self._arm_interfaces(claims)
        if POSITION_JOINT_INTERFACE in ifaces:
            mode = MODE_POSITION
        elif VELOCITY_JOINT_INTERFACE in ifaces:
            mode = MODE_VELOCITY
        elif FRANKA_POSE_CARTESIAN_INTERFACE in ifaces:
            mode = MODE_CARTESIAN_POSE
        elif FRANKA_VELOCITY_CARTESIAN_INTERFACE in ifaces:
            mode = MODE_CARTESIAN_VELOCITY
        elif EFFORT_JOINT_INTERFACE in ifaces:
            mode = MODE_EFFORT
        else:
            mode = None
        combined = mode in _MOTION_MODES and EFFORT_JOINT_INTERFACE in ifaces
        old_mode = self._active_mode
        changed = (mode, combined) != (old_mode, self._effort_combined)
        self._active_mode, self._effort_combined = mode, combined
        if mode is None:
            if not self._holding:  # stop: brake the motion to rest and hold (a reflex already does)
                self._start_hold(from_command=old_mode in _MOTION_MODES)
        elif (changed or restart) and not self._in_reflex:
            self._resync()
            self._holding = False
        self.robot_state.robot_mode = self.robot_mode

    # -- teardown -------------------------------------------------------------------------------
    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None


_COMMAND_INTERFACES = frozenset({POSITION_JOINT_INTERFACE, VELOCITY_JOINT_INTERFACE, EFFORT_JOINT_INTERFACE,
                                 FRANKA_POSE_CARTESIAN_INTERFACE, FRANKA_VELOCITY_CARTESIAN_INTERFACE})


def _reflag(v, flag: str):
    """A joint Violation of the robot's IK joint motion under its Cartesian flag."""
    import dataclasses

    return dataclasses.replace(v, flag=flag)
