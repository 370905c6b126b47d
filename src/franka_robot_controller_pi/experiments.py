"""``make experiments``: the paper's experiments on the simulated robot, beside its results.

Every run is in-process, in simulated time (exact 1 ms steps, as fast as possible), through
the real path: a fresh :class:`FrankaSimHW` per run (the PyBullet Panda at the start pose, at
rest; libfranka's rate limiter and 100 Hz low-pass on, as config/franka_sim.yaml), the
controller manager loads the controllers through the plugin XML with their parameters from
config/franka_controllers.yaml (:func:`.bench.build`) and switches them, and
:class:`FrankaControlLoop` runs read -> cm.update -> write -> step.  Goals are
sensor_msgs/JointState messages (name, position rad, velocity rad/s, as teleop_cmd builds
them) delivered on /franka_robot/teleop_cmd through the node handle's topic, i.e. through the
controllers' subscriber callback and RealtimeBuffer exactly as over ROS; direct steps and the
MotionGenerator samples are std_msgs/Float64MultiArray on
/joint_group_position_controller/command.  The ROS transport itself is not in the loop.

Experiments (``--only`` takes an experiment name or a run-name prefix):

``table8``     joint 1, 0->45 and 0->90 deg: direct step (setCommand), constant velocity at
               120 deg/s, trapezoid at 120 deg/s, jerk-limited at full limits, libfranka's
               MotionGenerator at speed factor 1 and 0.5.
``per_joint``  the paper's per-joint ranges at 3, 5, 10 deg/s, constant velocity and trapezoid.
``speed_sweep`` (beyond the paper) joint 1, 0->15 deg, constant velocity at 3..120 deg/s,
               with the default impedance and with the mass feedforward off.
Time optimality (Ruckig bounds beside the achieved durations) is computed for every run.

Output in ``--out``: REPORT.md, results.json, one CSV and one PNG per run, table8.png.
The measures are defined in :mod:`.measures`.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import gzip
import io
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import measures as M
from .bench import ROOT, build, commit, machine
from .limits import FCI_LIMITS, JOINT_NAMES, NUM_JOINTS, START_POSE_DEG

DT = 1e-3
TELEOP_TOPIC = "/franka_robot/teleop_cmd"
GROUP_CONTROLLER = "joint_group_position_controller"
GROUP_TOPIC = f"/{GROUP_CONTROLLER}/command"
CONTROLLERS = {
    "step": GROUP_CONTROLLER,
    "mg": GROUP_CONTROLLER,
    "cv": "joint_position_constant_velocity_controller_pi",
    "trapezoid": "joint_position_controller_pi",
    "jerk": "joint_position_jerk_limited_controller_pi",
}
METHOD_LABELS = {
    "step": "direct step (setCommand), rate limiter on",
    "cv": "constant velocity model",
    "trapezoid": "trapezoid model",
    "jerk": "jerk-limited (Ruckig)",
    "mg": "libfranka MotionGenerator",
}
#: Moves the arm to a run's start position when it differs from the start pose (joint 4).
PRE_MOVE_CONTROLLER = CONTROLLERS["jerk"]
PRE_MOVE_SPEED = 1.0  # rad/s
#: Cycles run after a (re)start before anything is sent (the switch is applied in the first).
START_CYCLES = 20
#: A run ends once the controller is done and the joint has not moved for this long ...
STATIONARY_S = 0.3
STATIONARY_PTP_DEG = 1e-4
#: ... or at 2 T + CAP_EXTRA_S, T the run's expected time.
CAP_EXTRA_S = 3.0
#: t_c needs the record to go on this long inside the band (less than STATIONARY_S, so a run that
#: ended at rest always has it).
COMPLETION_HOLD_S = 0.2
#: Direct steps ring for long through the rate limiter: record them this long (s) at most.
STEP_CAP_S = 10.0
#: Jerk-limited runs: speed in the message (rad/s), above the controller's limit so it does not cap.
JERK_SPEED = 2.175

PER_JOINT_RANGES = {1: (0.0, 15.0), 2: (-45.0, -60.0), 3: (0.0, 15.0), 4: (-60.0, -45.0),
                    5: (0.0, 15.0), 6: (90.0, 75.0), 7: (45.0, 30.0)}
PER_JOINT_SPEEDS = (3.0, 5.0, 10.0)
SWEEP_SPEEDS = (3.0, 10.0, 30.0, 60.0, 120.0)

#: The paper's Table 8 (REFERENCE §8): seconds for 0->45, 0->90, oscillation.
PAPER_TABLE8 = {
    "Desk (100 % speed and acceleration)": (1.22, 1.87, "no"),
    "setCommand()": (0.6, 0.9, "yes"),
    "novel model (constant velocity, 120 deg/s)": (0.6, 1.0, "yes"),
}
#: The paper's figure captions for the per-joint runs (§13.2 constant velocity, §27 trapezoid).
PAPER_PER_JOINT = {
    ("cv", 1, 3): "<5 s", ("cv", 1, 5): "<3 s, none", ("cv", 1, 10): "1.5 s, visible",
    ("cv", 2, 3): "~5 s, slight", ("cv", 2, 5): "large waves", ("cv", 2, 10): "~3 s, large waves",
    ("cv", 3, 3): "<5 s, small wave", ("cv", 3, 5): "<3 s, a wave", ("cv", 3, 10): "~1 s, large wave",
    ("cv", 4, 3): "~5 s, none", ("cv", 4, 5): "~3 s, none", ("cv", 4, 10): "~1.5 s, large wave",
    ("cv", 5, 3): "<5 s, small wave", ("cv", 5, 5): "~1.5 s, small wave", ("cv", 5, 10): "large wave",
    ("cv", 6, 3): "<5 s, none", ("cv", 6, 5): "<3 s, none", ("cv", 6, 10): "~1.5 s, none/small",
    ("cv", 7, 3): "<5 s, none", ("cv", 7, 5): "<3 s, none", ("cv", 7, 10): "1.5 s, none/small",
    ("trapezoid", 1, 3): "5.2 s, none", ("trapezoid", 1, 5): "3 s, small wave",
    ("trapezoid", 1, 10): "~3 s, none",
    ("trapezoid", 2, 3): "~5 s, small wave", ("trapezoid", 2, 5): "~3 s, small wave",
    ("trapezoid", 2, 10): "1.65 s, negligible",
    ("trapezoid", 3, 3): "~5 s, none", ("trapezoid", 3, 5): "~5 s, none", ("trapezoid", 3, 10): "~1.75 s, none",
    ("trapezoid", 4, 3): "~5 s, one wave", ("trapezoid", 4, 5): "~3 s, one wave",
    ("trapezoid", 4, 10): "~1.75 s, none",
    ("trapezoid", 5, 3): "~5 s, negligible", ("trapezoid", 5, 5): "~3 s, none",
    ("trapezoid", 5, 10): "~1.75 s, none",
    ("trapezoid", 6, 3): "~5 s, none", ("trapezoid", 6, 5): "~3 s, negligible",
    ("trapezoid", 6, 10): "~1.5 s, none",
    ("trapezoid", 7, 3): "~5 s, none", ("trapezoid", 7, 5): "~3 s, none", ("trapezoid", 7, 10): "~1.5 s, none",
}


# ---------------------------------------------------------------------------------------------
# Reference generators
# ---------------------------------------------------------------------------------------------


class MotionGenerator:
    """libfranka examples' MotionGenerator, from its published description (REFERENCE §7).

    Per joint: dq_max 2.0 (J1-4) / 2.5 (J5-7) rad/s and ddq_max 5 rad/s^2, both times the speed
    factor.  The velocity rises and falls along the cubic ``v(s) = V (3 s^2 - 2 s^3)`` over a
    ramp of ``t_r = 1.5 V / a`` (its peak acceleration is ``1.5 V / t_r = a``; the acceleration
    is 0 at both ends of each ramp), with a cruise at V between.  Rest to rest over d it lasts
    ``d / V + t_r``; a joint that cannot reach dq_max (``d < 1.5 dq_max^2 / a``) peaks at
    ``V = sqrt(a d / 1.5)``.  Every joint is synchronised to the slowest: its V is the smaller
    root of ``d / V + 1.5 V / a = T``.  Joints moving less than 1e-6 rad stay.
    """

    DQ_MAX = (2.0, 2.0, 2.0, 2.0, 2.5, 2.5, 2.5)
    DDQ_MAX = 5.0
    MIN_DISTANCE = 1e-6

    def __init__(self, q_start, q_goal, speed_factor: float = 0.5):
        if not (math.isfinite(speed_factor) and 0.0 < speed_factor <= 1.0):
            raise ValueError(f"speed_factor must be in (0, 1], got {speed_factor!r}")
        self.q_start = np.array(q_start, dtype=float).reshape(NUM_JOINTS)
        self.q_goal = np.array(q_goal, dtype=float).reshape(NUM_JOINTS)
        self.speed_factor = float(speed_factor)
        self.dq_max = np.array(self.DQ_MAX) * speed_factor
        self.ddq_max = np.full(NUM_JOINTS, self.DDQ_MAX * speed_factor)
        delta = self.q_goal - self.q_start
        self.sign = np.sign(delta)
        self.distance = np.abs(delta)
        self.moving = self.distance >= self.MIN_DISTANCE
        a = self.ddq_max
        v_reach = np.minimum(self.dq_max, np.sqrt(a * self.distance / 1.5))
        with np.errstate(divide="ignore", invalid="ignore"):
            own = np.where(self.moving, self.distance / v_reach + 1.5 * v_reach / a, 0.0)
        self.duration = float(own.max()) if self.moving.any() else 0.0
        T = self.duration
        self.V = np.zeros(NUM_JOINTS)
        for i in np.flatnonzero(self.moving):
            disc = max(T * T - 6.0 * self.distance[i] / a[i], 0.0)
            self.V[i] = a[i] * (T - math.sqrt(disc)) / 3.0
        self.t_ramp = 1.5 * self.V / a

    def _offset(self, t: float) -> np.ndarray:
        """Distance covered by each joint at time t (>= 0, <= distance)."""
        T, V, tr, d = self.duration, self.V, self.t_ramp, self.distance
        out = np.zeros(NUM_JOINTS)
        for i in np.flatnonzero(self.moving):
            if t <= 0.0:
                continue
            if t >= T:
                out[i] = d[i]
            elif t < tr[i]:
                x = t / tr[i]
                out[i] = V[i] * tr[i] * (x ** 3 - 0.5 * x ** 4)
            elif t > T - tr[i]:
                y = (T - t) / tr[i]
                out[i] = d[i] - V[i] * tr[i] * (y ** 3 - 0.5 * y ** 4)
            else:
                out[i] = 0.5 * V[i] * tr[i] + V[i] * (t - tr[i])
        return out

    def position(self, t: float) -> np.ndarray:
        return self.q_start + self.sign * self._offset(t)

    def velocity(self, t: float) -> np.ndarray:
        T, V, tr = self.duration, self.V, self.t_ramp
        out = np.zeros(NUM_JOINTS)
        for i in np.flatnonzero(self.moving):
            if t <= 0.0 or t >= T:
                continue
            if t < tr[i]:
                x = t / tr[i]
                out[i] = V[i] * (3 * x * x - 2 * x ** 3)
            elif t > T - tr[i]:
                y = (T - t) / tr[i]
                out[i] = V[i] * (3 * y * y - 2 * y ** 3)
            else:
                out[i] = V[i]
        return self.sign * out

    def acceleration(self, t: float) -> np.ndarray:
        T, V, tr = self.duration, self.V, self.t_ramp
        out = np.zeros(NUM_JOINTS)
        for i in np.flatnonzero(self.moving):
            if t <= 0.0 or t >= T:
                continue
            if t < tr[i]:
                x = t / tr[i]
                out[i] = V[i] / tr[i] * 6 * (x - x * x)
            elif t > T - tr[i]:
                y = (T - t) / tr[i]
                out[i] = -V[i] / tr[i] * 6 * (y - y * y)
        return self.sign * out


def ruckig_trajectory(distance: float, vmax: float, amax: float, jmax: float):
    """Offline single-DOF Ruckig trajectory from rest at 0 to rest at ``distance`` (>= 0)."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    otg, inp, traj = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.current_position = [0.0]
    inp.target_position = [float(abs(distance))]
    inp.max_velocity = [float(vmax)]
    inp.max_acceleration = [float(amax)]
    inp.max_jerk = [float(jmax)]
    res = otg.calculate(inp, traj)
    if res not in (Result.Working, Result.Finished):
        raise RuntimeError(f"ruckig could not plan d={distance} v={vmax} a={amax} j={jmax}: {res}")
    return traj


def ruckig_duration(distance: float, vmax: float, amax: float, jmax: float = math.inf) -> float:
    """Ruckig's time-optimal rest-to-rest duration (jmax = inf: acceleration-limited)."""
    return float(ruckig_trajectory(distance, vmax, amax, jmax).duration)


def band_entry(position, duration: float, distance: float, band: float) -> float:
    """First time a monotone rest-to-rest profile ``position(t)`` (0 -> distance) is within
    ``band`` of its end, by bisection."""
    d = abs(distance)
    if band >= d:
        return 0.0
    lo, hi = 0.0, duration
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if d - position(mid) <= band:
            hi = mid
        else:
            lo = mid
    return hi


# ---------------------------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunSpec:
    name: str
    experiment: str
    method: str
    joint: int  # 1..7
    start_deg: float
    goal_deg: float
    speed_deg_s: Optional[float] = None  # cv / trapezoid; jerk: JERK_SPEED
    factor: Optional[float] = None  # MotionGenerator speed factor
    sim_overrides: tuple = ()  # (key, value) pairs for load_sim_config
    label: str = ""

    @property
    def distance_deg(self) -> float:
        return abs(self.goal_deg - self.start_deg)

    @property
    def pre_move(self) -> bool:
        return self.start_deg != START_POSE_DEG[self.joint - 1]


def table8_specs() -> list:
    out = []
    for dist in (45, 90):
        base = dict(experiment="table8", joint=1, start_deg=0.0, goal_deg=float(dist))
        out += [
            RunSpec(f"table8-{dist}-step", method="step", **base),
            RunSpec(f"table8-{dist}-cv120", method="cv", speed_deg_s=120.0, **base),
            RunSpec(f"table8-{dist}-trapezoid120", method="trapezoid", speed_deg_s=120.0, **base),
            RunSpec(f"table8-{dist}-jerk", method="jerk", speed_deg_s=math.degrees(JERK_SPEED), **base),
            RunSpec(f"table8-{dist}-mg1.0", method="mg", factor=1.0, **base),
            RunSpec(f"table8-{dist}-mg0.5", method="mg", factor=0.5, **base),
        ]
    return out


def per_joint_specs() -> list:
    out = []
    for method in ("cv", "trapezoid"):
        for j, (a, b) in PER_JOINT_RANGES.items():
            for v in PER_JOINT_SPEEDS:
                out.append(RunSpec(f"joint{j}-{method}-{v:g}", "per_joint", method, j, a, b, speed_deg_s=v))
    return out


#: Variants of the speed sweep: (name suffix, sim overrides, label).
SWEEP_VARIANTS = (
    ("", (), "default: feedforward on, rate limiter on, 100 Hz filter"),
    ("-noff", (("mass_feedforward", False),), "mass feedforward off (PD + c + g)"),
    ("-nofilter", (("cutoff_frequency", 1000.0),), "low-pass filter off"),
    ("-nolimiter", (("rate_limiting", False),), "rate limiter off"),
)


def sweep_specs() -> list:
    out = []
    for tag, over, label in SWEEP_VARIANTS:
        for v in SWEEP_SPEEDS:
            out.append(RunSpec(f"sweep-cv{v:g}{tag}", "speed_sweep", "cv", 1, 0.0, 15.0, speed_deg_s=v,
                               sim_overrides=over, label=label))
    return out


EXPERIMENTS = ("table8", "per_joint", "speed_sweep")
QUICK = ("joint1-trapezoid-10", "table8-45-trapezoid120", "table8-90-trapezoid120", "table8-45-step",
         "table8-45-mg0.5")


def all_specs() -> list:
    return table8_specs() + per_joint_specs() + sweep_specs()


def select(specs: list, only: Optional[str], quick: bool) -> list:
    if quick:
        specs = [s for s in specs if s.name in QUICK]
    if only:
        key = only.replace("-", "_")
        if key in EXPERIMENTS:
            specs = [s for s in specs if s.experiment == key]
        elif key == "optimality":
            pass  # computed from every run
        else:
            specs = [s for s in specs if s.name.startswith(only)]
    return specs


@dataclass
class RunResult:
    spec: RunSpec
    t: np.ndarray
    q: np.ndarray  # deg, measured
    dq: np.ndarray  # deg/s, measured
    q_cmd: np.ndarray  # deg, the controller's position command for this instant
    q_d: np.ndarray  # deg, FCI output (RobotState q_d)
    dq_d: np.ndarray  # deg/s, FCI output (RobotState dq_d)
    q0: float  # deg
    goal: float  # deg
    expect: dict
    measures: M.MotionMeasures
    fci_peaks: tuple  # rad/s, rad/s^2, rad/s^3 of q_d
    reflex: dict
    goal_reached_time: Optional[float]
    wall_s: float
    extra: dict = field(default_factory=dict)

    @property
    def dq_cmd(self) -> np.ndarray:
        """Backward difference of the commanded position (deg/s; 0 at the first sample)."""
        out = np.zeros_like(self.q_cmd)
        out[1:] = np.diff(self.q_cmd) / DT
        return out

    def errors(self) -> dict:
        m, e = self.measures, self.expect
        return {
            "err_pct": M.error_percent(m.completion_time, e.get("T")),
            "err_band_pct": M.error_percent(m.completion_time, e.get("T_band")),
            "err_final_pct": M.error_percent(m.final_time, e.get("T")),
        }


@contextlib.contextmanager
def _quiet_stdout():
    """Silence C-level writes to stdout (file descriptor 1) for the duration."""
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


def _goal_message(joint: int, position: float, speed: float):
    """sensor_msgs/JointState as teleop_cmd builds it: the commanded joint, rad, rad/s."""
    from sensor_msgs.msg import JointState

    return JointState(name=[JOINT_NAMES[joint - 1]], position=[float(position)], velocity=[float(speed)])


def _expectations(spec: RunSpec, controller, q0: float, goal: float) -> dict:
    """Closed-form / reference times (s) of the run and the Ruckig bounds, from the loaded
    controller's own parameters."""
    j = spec.joint - 1
    d = abs(goal - q0)  # rad
    band = math.radians(M.COMPLETION_BAND_DEG)
    lim = FCI_LIMITS
    e = {"distance_rad": d,
         "ruckig_fci": ruckig_duration(d, lim.dq_max[j], lim.ddq_max[j], lim.dddq_max[j])}
    if spec.method == "cv":
        v = math.radians(spec.speed_deg_s)
        e.update(T=M.constant_velocity_time(d, v), T_band=M.constant_velocity_band_entry(d, v, band),
                 own_limits=f"v {v:.4g} rad/s, a = inf", ruckig_own=M.constant_velocity_time(d, v))
    elif spec.method == "trapezoid":
        v, a = math.radians(spec.speed_deg_s), float(controller.acceleration[j])
        e.update(T=M.trapezoid_time(d, v, a), T_band=M.trapezoid_band_entry(d, v, a, band),
                 own_limits=f"v {v:.4g} rad/s, a {a:.4g} rad/s², j = inf", ruckig_own=ruckig_duration(d, v, a),
                 acceleration=a)
    elif spec.method == "jerk":
        gl = controller.generator.limits
        v = min(JERK_SPEED, float(gl.dq_max[j]))
        a, jj = float(gl.ddq_max[j]), float(gl.dddq_max[j])
        traj = ruckig_trajectory(d, v, a, jj)
        T = float(traj.duration)
        e.update(T=T, T_band=band_entry(lambda t: traj.at_time(t)[0][0], T, d, band),
                 own_limits=f"fci_safe_limits(speed_factor {controller.speed_factor:g}): v {v:.4g}, a {a:.4g}, "
                            f"j {jj:.5g}", ruckig_own=T)
    elif spec.method == "mg":
        e["own_limits"] = (f"v {MotionGenerator.DQ_MAX[j] * spec.factor:g} rad/s, "
                           f"a {MotionGenerator.DDQ_MAX * spec.factor:g} rad/s², j = inf")
        e["ruckig_own"] = ruckig_duration(d, MotionGenerator.DQ_MAX[j] * spec.factor,
                                          MotionGenerator.DDQ_MAX * spec.factor)
    else:  # step: the rate limiter works at the FCI limits
        e.update(T=None, T_band=None, own_limits="FCI limits (rate limiter)", ruckig_own=e["ruckig_fci"])
    return e


def execute(spec: RunSpec) -> RunResult:
    """One run on a fresh simulated robot (see the module docstring)."""
    from std_msgs.msg import Float64MultiArray

    from .clocks import SimTimeClock
    from .franka_sim_hw import FrankaSimHW, load_sim_config
    from .sim_node import FrankaControlLoop

    wall0 = time.perf_counter()
    with _quiet_stdout():  # pybullet prints "argv[0]=" on every connect
        hw = FrankaSimHW(load_sim_config(None, dict(spec.sim_overrides) or None))
    cm = None
    clock = SimTimeClock(DT, 0.0)
    try:
        ctrl_name = CONTROLLERS[spec.method]
        names = [ctrl_name]
        if spec.pre_move and ctrl_name != PRE_MOVE_CONTROLLER:
            names.append(PRE_MOVE_CONTROLLER)
        first = PRE_MOVE_CONTROLLER if spec.pre_move else ctrl_name
        cm, nh = build(hw, names, [first])
        loop = FrankaControlLoop(hw, cm)

        def cycle() -> None:
            loop.cycle(*clock.next())

        for _ in range(START_CYCLES):
            cycle()
        j = spec.joint - 1
        rs = hw.robot_state
        if spec.pre_move:
            pre = cm.get_controller(PRE_MOVE_CONTROLLER)
            nh.publish(TELEOP_TOPIC, _goal_message(spec.joint, math.radians(spec.start_deg), PRE_MOVE_SPEED))
            hist = []
            for _ in range(10000):
                cycle()
                hist.append(rs.q[j])
                n = int(STATIONARY_S / DT)
                if (pre.status is not None and not pre.status.active and len(hist) > n
                        and np.ptp(hist[-n:]) < math.radians(STATIONARY_PTP_DEG)):
                    break
            if ctrl_name != PRE_MOVE_CONTROLLER:
                res = cm.switch_controller([ctrl_name], [PRE_MOVE_CONTROLLER], 2, True, 5.0)
                if not res.ok:
                    raise RuntimeError(f"{spec.name}: switch to {ctrl_name} failed: {res.message}")
                for _ in range(START_CYCLES):
                    cycle()
        controller = cm.get_controller(ctrl_name)
        handles = [hw.get("hardware_interface::PositionJointInterface").get_handle(n) for n in JOINT_NAMES]
        q0 = float(rs.q[j])
        goal = math.radians(spec.goal_deg)
        expect = _expectations(spec, controller, q0, goal)
        T_ref = expect.get("T") or expect["ruckig_fci"]
        mg = None
        if spec.method == "mg":
            start = np.array([h.get_command() for h in handles])
            target = start.copy()
            target[j] = goal
            mg = MotionGenerator(start, target, spec.factor)
            expect["T"] = mg.duration
            expect["T_band"] = band_entry(lambda t: abs(mg.position(t)[j] - start[j]), mg.duration,
                                          abs(goal - start[j]), math.radians(M.COMPLETION_BAND_DEG))
            expect["mg_peak_velocity"] = float(mg.V[j])
            T_ref = mg.duration
        cap = STEP_CAP_S if spec.method == "step" else 2.0 * T_ref + CAP_EXTRA_S
        n_max = int(round(cap / DT)) + 1
        cols = {k: np.zeros(n_max) for k in ("q", "dq", "q_cmd", "q_d", "dq_d")}
        prev_cmd = handles[j].get_command()

        # Deliver the goal; the next cycle is t = 0.
        if spec.method in ("cv", "trapezoid", "jerk"):
            speed = JERK_SPEED if spec.method == "jerk" else math.radians(spec.speed_deg_s)
            nh.publish(TELEOP_TOPIC, _goal_message(spec.joint, goal, speed))
        elif spec.method == "step":
            cmd = [h.get_command() for h in handles]
            cmd[j] = goal
            nh.publish(GROUP_TOPIC, Float64MultiArray(data=cmd))
        n_stat = int(STATIONARY_S / DT)
        t_min = T_ref + 0.1
        goal_reached_time = None
        k = 0
        while k < n_max:
            if mg is not None and k * DT <= mg.duration + DT:
                # libfranka's callback: the sample for the coming 1 ms period.
                nh.publish(GROUP_TOPIC, Float64MultiArray(data=list(mg.position((k + 1) * DT))))
            cycle()
            cols["q"][k] = rs.q[j]
            cols["dq"][k] = rs.dq[j]
            cols["q_d"][k] = rs.q_d[j]
            cols["dq_d"][k] = rs.dq_d[j]
            cols["q_cmd"][k] = prev_cmd
            prev_cmd = handles[j].get_command()
            st = getattr(controller, "status", None)
            if st is not None and goal_reached_time is None and st.goal_reached and abs(st.goal[j] - goal) < 1e-12:
                goal_reached_time = k * DT
            k += 1
            if k % 20 == 0 and k * DT >= t_min and k > n_stat:
                if spec.method == "mg":
                    done = k * DT > mg.duration
                elif st is not None:
                    done = not st.active
                else:
                    done = True
                if done and np.ptp(cols["q"][k - n_stat:k]) < math.radians(STATIONARY_PTP_DEG):
                    break
        cm.stop_all(clock.time)
        reflex = {
            "count": loop.reflex_count,
            "current_errors": sorted(hw.current_errors.active),
            "last_motion_errors": sorted(hw.last_motion_errors.active),
            "messages": [v.message() for v in hw.last_violations],
        }
    finally:
        if cm is not None:
            try:
                cm.stop_all(clock.time)
            except Exception:  # noqa: BLE001 - teardown
                pass
        hw.close()
    deg = {key: np.degrees(v[:k]) for key, v in cols.items()}
    t = np.arange(k) * DT
    q0d, goald = math.degrees(q0), spec.goal_deg
    meas = M.measure(t, deg["q"], deg["q_cmd"], q0d, goald, DT, min_hold=COMPLETION_HOLD_S)
    fci_peaks = tuple(math.radians(x) for x in M.peak_derivatives(deg["q_d"], DT))
    return RunResult(spec, t, deg["q"], deg["dq"], deg["q_cmd"], deg["q_d"], deg["dq_d"], q0d, goald, expect, meas,
                     fci_peaks, reflex, goal_reached_time, time.perf_counter() - wall0)


# ---------------------------------------------------------------------------------------------
# Output: CSV, PNG, JSON, REPORT.md
# ---------------------------------------------------------------------------------------------

CSV_HEADER = "t_s,q_deg,dq_deg_s,q_cmd_deg,dq_cmd_deg_s,q_d_deg,dq_d_deg_s"


def write_csv(r: RunResult, path: str) -> None:
    """The run's samples as gzip-compressed CSV (deterministic bytes: no time stamp, no name)."""
    data = np.column_stack([r.t, r.q, r.dq, r.q_cmd, r.dq_cmd, r.q_d, r.dq_d])
    with open(path, "wb") as raw, gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0) as gz, \
            io.TextIOWrapper(gz, encoding="ascii", newline="\n") as fh:
        np.savetxt(fh, data, delimiter=",", header=CSV_HEADER, comments="",
                   fmt=["%.3f", "%.7f", "%.5f", "%.7f", "%.5f", "%.7f", "%.5f"])


def read_csv(path: str) -> np.ndarray:
    """A run's CSV back as an array (columns as CSV_HEADER)."""
    return np.loadtxt(path, delimiter=",", skiprows=1)


def _f(x, fmt="{:.3f}", none="—") -> str:
    return none if x is None else fmt.format(x)


def plot_run(r: RunResult, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = r.measures
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, sharex=True, figsize=(6.0, 5.4),
                                        gridspec_kw={"height_ratios": [2, 2, 1.4]})
    ax1.plot(r.t, r.q, lw=1.2, label="measured q")
    ax1.plot(r.t, r.q_cmd, "--", lw=0.9, label="commanded q")
    ax1.axhline(r.goal, color="k", ls=":", lw=0.8, label="goal")
    if m.completion_time is not None:
        for ax in (ax1, ax2, ax3):
            ax.axvline(m.completion_time, color="g", ls=":", lw=0.8)
    ax1.set_ylabel(f"joint {r.spec.joint} (°)")
    ax1.legend(loc="best", fontsize=7)
    ax2.plot(r.t, r.dq, lw=1.2, label="measured dq")
    ax2.plot(r.t, r.dq_d, "--", lw=0.9, label="FCI dq_d")
    ax2.set_ylabel("velocity (°/s)")
    ax2.legend(loc="best", fontsize=7)
    e = r.q - r.goal
    ax3.plot(r.t, e, lw=1.0, color="C3")
    for b in (M.COMPLETION_BAND_DEG, M.OSCILLATION_BAND_DEG):
        ax3.axhline(b, color="0.6", lw=0.6, ls=":")
        ax3.axhline(-b, color="0.6", lw=0.6, ls=":")
    lim = max(0.1, min(1.5 * max(m.overshoot, abs(m.final_error)), 20.0))
    ax3.set_ylim(-lim, lim)
    ax3.set_ylabel("q − goal (°)")
    ax3.set_xlabel("time since the command (s)")
    title = (f"{r.spec.name}: t_c {_f(m.completion_time)} s, overshoot {m.overshoot:.4f}°, "
             f"{m.half_waves} half-waves")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_table8(results: list, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in results if r.spec.experiment == "table8"]
    if not rows:
        return
    fig, axes = plt.subplots(2, 2, sharex="col", figsize=(8.0, 5.4))
    for c, dist in enumerate((45, 90)):
        for r in rows:
            if r.spec.goal_deg != dist:
                continue
            lbl = r.spec.name.split("-", 2)[2]
            axes[0][c].plot(r.t, r.q, lw=1.0, label=lbl)
            axes[1][c].plot(r.t, r.dq, lw=1.0, label=lbl)
        axes[0][c].axhline(dist, color="k", ls=":", lw=0.8)
        axes[0][c].set_title(f"joint 1, 0 → {dist}°", fontsize=9)
        axes[1][c].set_xlabel("time since the command (s)")
        axes[0][c].set_xlim(0, 3.0)
    axes[0][0].set_ylabel("position (°)")
    axes[1][0].set_ylabel("velocity (°/s)")
    axes[0][1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def result_record(r: RunResult) -> dict:
    s = r.spec
    return {
        "name": s.name, "experiment": s.experiment, "method": s.method, "joint": s.joint,
        "start_deg": s.start_deg, "goal_deg": s.goal_deg, "measured_start_deg": r.q0,
        "speed_deg_s": s.speed_deg_s, "speed_factor": s.factor, "sim_overrides": dict(s.sim_overrides),
        "pre_move": s.pre_move, "expect": r.expect, "measures": r.measures.as_dict(), **r.errors(),
        "peak_velocity_rad_s": math.radians(r.measures.peak_velocity),
        "peak_acceleration_rad_s2": math.radians(r.measures.peak_acceleration),
        "peak_jerk_rad_s3": math.radians(r.measures.peak_jerk),
        "fci_peaks_rad": r.fci_peaks, "reflex": r.reflex, "goal_reached_time": r.goal_reached_time,
        "samples": int(r.t.size), "wall_s": r.wall_s,
    }


def _reflex_text(r: RunResult) -> str:
    if not r.reflex["count"] and not r.reflex["last_motion_errors"]:
        return "none"
    return f"{r.reflex['count']}: " + ", ".join(r.reflex["last_motion_errors"])


def _pk(r: RunResult) -> str:
    m = r.measures
    return (f"{math.radians(m.peak_velocity):.3g} | {math.radians(m.peak_acceleration):.3g} | "
            f"{math.radians(m.peak_jerk):.3g}")


DETAIL_HEAD = ("| run | v | T (s) | t_c (s) | err % | err_band % | t_f (s) | err_f % | overshoot (°) | half-waves | "
               "settling (s) | final error (°) | v_pk (rad/s) | a_pk (rad/s²) | j_pk (rad/s³) | track_pk (°) | "
               "reflex |")
DETAIL_SEP = "|" + "---|" * 17


def _link(r: RunResult) -> str:
    return f"[{r.spec.name}]({r.spec.name}.png) ([csv]({r.spec.name}.csv.gz))"


def _speed(r: RunResult) -> str:
    s = r.spec
    if s.method == "mg":
        return f"×{s.factor:g}"
    if s.method == "jerk":
        return f"{JERK_SPEED:g} rad/s"
    if s.method == "step":
        return "step"
    return f"{s.speed_deg_s:g}°/s"


def detail_row(r: RunResult, extra: str = "") -> str:
    m, e, err = r.measures, r.expect, r.errors()
    p = "{:+.2f}"
    row = (f"| {_link(r)} | {_speed(r)} | {_f(e.get('T'))} | {_f(m.completion_time)} | {_f(err['err_pct'], p)} | "
           f"{_f(err['err_band_pct'], p)} | {_f(m.final_time)} | {_f(err['err_final_pct'], p)} | {m.overshoot:.4f} | "
           f"{m.half_waves} | {_f(m.settling_time)} | {m.final_error:+.4f} | {_pk(r)} | {m.peak_tracking_error:.2g} | "
           f"{_reflex_text(r)} |")
    return row + (f" {extra} |" if extra else "")


def _max_abs(values) -> Optional[float]:
    vals = [abs(v) for v in values if v is not None]
    return max(vals) if vals else None


def _verdict(ok: bool) -> str:
    return "**PASS**" if ok else "**FAIL**"


def must_show(results: list) -> list:
    """The brief's criteria, computed; returns Markdown lines."""
    lines = []
    trap = [r for r in results if r.spec.method == "trapezoid" and r.spec.experiment in ("per_joint", "table8")]
    if trap:
        errs = [r.errors() for r in trap]
        e_lit = _max_abs(e["err_pct"] for e in errs)
        e_band = _max_abs(e["err_band_pct"] for e in errs)
        e_fin = _max_abs(e["err_final_pct"] for e in errs)
        missing = sum(1 for r in trap if r.measures.completion_time is None or r.measures.final_time is None)
        ov = max(r.measures.overshoot for r in trap)
        hw_ = max(r.measures.half_waves for r in trap)
        refl = sum(r.reflex["count"] for r in trap)
        n_pj = sum(1 for r in trap if r.spec.experiment == "per_joint")
        n_t8 = len(trap) - n_pj
        worst = max(trap, key=lambda r: abs(r.errors()["err_pct"] or 0.0))
        gap = worst.expect["T"] - worst.expect["T_band"]
        ok_band = e_band is not None and e_band <= 1.0
        lines += [
            f"**Trapezoid** ({n_pj} per-joint runs, {n_t8} at 120°/s):",
            "",
            f"- completion time t_c (0.05° band) against the closed form T = d/v + v/a: max |error| "
            f"{_f(e_lit, '{:.2f}')} % — {_verdict(e_lit is not None and e_lit <= 1.0 and not missing)} as literally "
            f"stated (≤ 1 %). The gap is the band itself, not the controller: the ideal trapezoid enters a band b "
            f"around its goal sqrt(2b/a) before it ends (a = ddq_max/15); for the worst run, {worst.spec.name}, "
            f"that is {1e3 * gap:.1f} ms of T = {worst.expect['T']:.3f} s.",
            f"- t_c against the closed-form time at which the ideal profile enters the same 0.05° band "
            f"(T − sqrt(2b/a)): max |error| {_f(e_band, '{:.2f}')} % — {_verdict(ok_band)}.",
            f"- final time t_f (0.001° band: the motion has ended) against T: max |error| {_f(e_fin, '{:.2f}')} % — "
            f"{_verdict(e_fin is not None and e_fin <= 1.0)}.",
            f"- overshoot max {ov:.5f}° (≤ 0.01°: {_verdict(ov <= 0.01)}); oscillation half-waves max {hw_} "
            f"(none: {_verdict(hw_ == 0)}); reflexes {refl}.",
            "",
        ]
    jerk = [r for r in results if r.spec.method == "jerk"]
    if jerk:
        lines.append("**Jerk-limited controller** (speed_factor from the yaml; its limits are "
                     "fci_safe_limits(FCI, speed_factor)):")
        lines.append("")
        for r in jerk:
            e, m = r.expect, r.measures
            own, fci = e["ruckig_own"], e["ruckig_fci"]
            rc = None if m.command_end is None else m.command_end / own
            rf = None if m.final_time is None else m.final_time / own
            rcfci = None if m.command_end is None else m.command_end / fci
            ok = rc is not None and rc <= 1.005 and r.reflex["count"] == 0
            lines.append(
                f"- {r.spec.name}: Ruckig bound under the same limits {own:.4f} s, under the raw FCI limits "
                f"{fci:.4f} s; command reaches the goal at {_f(m.command_end, '{:.4f}')} s (ratio {_f(rc, '{:.4f}')} "
                f"to the same-limits bound, {_f(rcfci, '{:.4f}')} to the raw-FCI bound); measured joint within "
                f"0.001° at {_f(m.final_time, '{:.4f}')} s (ratio {_f(rf, '{:.4f}')}), within 0.05° at "
                f"{_f(m.completion_time, '{:.4f}')} s; overshoot {m.overshoot:.5f}°; reflexes {r.reflex['count']} — "
                f"{_verdict(ok)} (command duration within 0.5 % of the bound, no reflex)."
            )
        lines.append("")
    lines += qualitative(results)
    return lines


def qualitative(results: list) -> list:
    lines = []
    cv = [r for r in results if r.spec.method == "cv"]
    if not cv:
        return lines
    lines.append("**Constant velocity model and direct step** (the paper: overshoot and oscillation grow with "
                 "speed):")
    lines.append("")
    groups = {}
    for r in cv:
        groups.setdefault((r.spec.experiment, r.spec.label), []).append(r)
    for (exp, label), rs in groups.items():
        by_speed = {}
        for r in rs:
            by_speed.setdefault(r.spec.speed_deg_s, []).append(r)
        parts = []
        for v in sorted(by_speed):
            g = by_speed[v]
            parts.append(f"{v:g}°/s: overshoot max {max(x.measures.overshoot for x in g):.3f}°, half-waves max "
                         f"{max(x.measures.half_waves for x in g)}")
        tag = f" ({label})" if label else ""
        refl = sum(1 for x in rs if x.reflex["count"])
        lines.append(f"- {exp}{tag}: " + "; ".join(parts) + (f"; {refl} run(s) with a reflex" if refl else "") + ".")
    steps = [r for r in results if r.spec.method == "step"]
    for r in steps:
        lines.append(f"- {r.spec.name}: overshoot {r.measures.overshoot:.3f}°, {r.measures.half_waves} half-waves, "
                     f"t_c {_f(r.measures.completion_time)} s.")
    lines.append("")
    return lines


def report(results: list, args, wall_s: float, argv_text: str) -> str:
    now = datetime.datetime.now(datetime.UTC)
    L = [
        "# Experiments: the paper's measurements on the simulated Panda",
        "",
        f"Written by `make experiments` (`{argv_text}`) on {now:%Y-%m-%d %H:%M} UTC, commit `{commit()}`.",
        f"Machine: {machine()}. Wall time of the whole command: **{wall_s:.1f} s** for {len(results)} runs.",
        "",
        "## How the runs are made",
        "",
        "Everything runs on the simulated robot in simulated time (exact 1 ms steps, as fast as possible), "
        "in-process, through the real path: a fresh `FrankaSimHW` per run (the PyBullet Panda at the start pose "
        "(0, −45, 0, −135, 0, 90, 45)°, at rest; libfranka's rate limiter on and its 100 Hz low-pass filter, as "
        "config/franka_sim.yaml), the controller manager loads the controllers through the plugin XML with their "
        "parameters from config/franka_controllers.yaml and switches them, and `FrankaControlLoop` runs "
        "read → cm.update → write → step. Goals are sensor_msgs/JointState messages (name, position in rad, "
        "velocity in rad/s, as teleop_cmd builds them) delivered on /franka_robot/teleop_cmd through the node "
        "handle's topic: the same subscriber callback and RealtimeBuffer path as over ROS. The direct steps and "
        "the MotionGenerator samples are std_msgs/Float64MultiArray 7-vectors on "
        "/joint_group_position_controller/command (the forward JointGroupPositionController, as setCommand on "
        "franka_ros). **The ROS transport is not in the loop.** The moved joint's other six stay at the start "
        "pose (their command is held).",
        "",
        "- Joint 4's per-joint range starts at −60°, the start pose has −135°: those runs first move joint 4 to "
        "−60° with the jerk-limited controller (1 rad/s), wait until it has been still for 0.3 s, then switch "
        "(STRICT) to the controller under test, which starts from the measured position; timing starts with "
        "the −60 → −45° goal. Joint 2 (−45 → −60°), 6 and 7 start at the start pose as in the paper.",
        "- The libfranka MotionGenerator is implemented in experiments.py from its published description "
        "(dq_max 2.0 / 2.5 rad/s, ddq_max 5 rad/s², × the speed factor, cubic velocity ramps with zero "
        "acceleration at both ends, all joints synchronised) and evaluated online: each cycle the sample for "
        "the coming 1 ms is published to the JointGroupPositionController, as libfranka's callback would return "
        "it. It stands in for Desk, whose generator is not public.",
        "- A run ends when the controller is done and the joint has been still (peak-to-peak < 1e-4°) for "
        f"{STATIONARY_S:g} s, or at 2 T + {CAP_EXTRA_S:g} s (direct steps: {STEP_CAP_S:g} s); t_c is missing (—) "
        "when the joint is outside the band at the end of the record.",
        "- t = 0 is the cycle whose controller update first sees the goal. Each sample is the instant of one "
        "cycle's read: measured q, dq; the FCI output q_d, dq_d (RobotState, the processed sample the robot "
        "tracks at that instant); the commanded q is the position the controller set in the previous cycle "
        "(the command for that instant).",
        "- One gzip-compressed CSV per run (`<run>.csv.gz`, every 1 ms sample; `numpy.loadtxt` and pandas read "
        "it as is), columns `t_s, q_deg, dq_deg_s, q_cmd_deg, dq_cmd_deg_s, q_d_deg, dq_d_deg_s`; `dq_cmd` is the "
        "backward difference of the commanded position at 1 ms, `q_d` / `dq_d` the FCI output "
        "(after the low-pass filter and the rate limiter). Plots: position (measured, commanded, goal), velocity "
        "(measured, FCI dq_d) and q − goal near the goal (dotted: ±0.05° and ±0.005°); the green line is t_c.",
        "",
        "## Measures (src/franka_robot_controller_pi/measures.py)",
        "",
        "- **t_c, completion time**: from the command start until the joint enters and stays within 0.05° of "
        f"the goal (for the rest of the record, which must go on at least {COMPLETION_HOLD_S:g} s after it). "
        "**t_f, final time**: the same with 0.001° (the motion has ended). "
        "**Settling**: t_c minus the first entry into the 0.05° band.",
        "- **T, closed-form / reference time**: trapezoid d/v + v/a (triangle 2·sqrt(d/a)) with the "
        "controller's own a = ddq_max / acceleration_divider; constant velocity d/v; jerk-limited: Ruckig's "
        "duration under the controller's limits; MotionGenerator: its own duration d/V + 1.5 V/a. "
        "**err %** = 100 (t_c − T)/T; **err_band %** = t_c against the time the ideal profile enters the "
        "0.05° band (trapezoid T − sqrt(2b/a), constant velocity (d − b)/v, others by bisection on the "
        "profile); **err_f %** = t_f against T.",
        "- **Overshoot**: the largest excursion beyond the goal in the direction of motion (0 if it never "
        "passes). **Half-waves**: sign changes of (q − goal) beyond ±0.005°, samples inside the band ignored; "
        "the approach side counts as the first sign, so a clean arrival has 0, an overshoot that returns 1, "
        "each further swing one more. **Oscillation** = at least one half-wave. **Final error**: q − goal at the "
        "last sample.",
        "- **v_pk, a_pk, j_pk**: peak |1st, 2nd, 3rd backward difference| of the *commanded* position at 1 ms "
        "(rad units, to compare with the FCI limits 2.175–2.61 rad/s, 7.5–20 rad/s², 3750–10000 rad/s³; a "
        "step's command has none, hence its huge values; Table 8 also lists the FCI output's peaks). "
        "**track_pk**: max |commanded − measured| at the same instant (°).",
        "- **Reflex**: loop.reflex_count and hw.last_motion_errors (hw.current_errors too in results.json).",
        "",
        "## Must-show criteria",
        "",
    ]
    L += must_show(results)
    L += table8_section(results)
    L += per_joint_section(results)
    L += sweep_section(results)
    L += optimality_section(results)
    L += notes_section(results)
    return "\n".join(L) + "\n"


def _tc_arrival(r: RunResult) -> str:
    m = r.measures
    return f"{_f(m.completion_time)} ({_f(m.first_arrival)})"


def table8_section(results: list) -> list:
    rows = {r.spec.name: r for r in results if r.spec.experiment == "table8"}
    if not rows:
        return []
    L = ["## Table 8: joint 1, 0 → 45° and 0 → 90°", "", "![table 8](table8.png)", "",
         "| method | ours 0→45 t_c (first arrival) (s) | ours 0→90 t_c (first arrival) (s) | "
         "overshoot 45 / 90 (°) | half-waves 45 / 90 | oscillation | paper | paper 0→45 (s) | paper 0→90 (s) | "
         "paper oscillation |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    paper_for = {"step": "setCommand()", "cv120": "novel model (constant velocity, 120 deg/s)",
                 "mg1.0": "Desk (100 % speed and acceleration)"}
    labels = {"step": METHOD_LABELS["step"], "cv120": "constant velocity 120°/s",
              "trapezoid120": "trapezoid 120°/s", "jerk": "jerk-limited, full limits",
              "mg1.0": "MotionGenerator ×1 (for Desk)", "mg0.5": "MotionGenerator ×0.5"}
    for key, label in labels.items():
        a, b = rows.get(f"table8-45-{key}"), rows.get(f"table8-90-{key}")
        if a is None and b is None:
            continue

        def g(r, fn):
            return "—" if r is None else fn(r)

        osc = [r.measures.half_waves > 0 for r in (a, b) if r is not None]
        p = paper_for.get(key)
        pv = PAPER_TABLE8.get(p) if p else None
        L.append(
            f"| {label} | {g(a, _tc_arrival)} | {g(b, _tc_arrival)} | "
            f"{g(a, lambda r: f'{r.measures.overshoot:.3f}')} / {g(b, lambda r: f'{r.measures.overshoot:.3f}')} | "
            f"{g(a, lambda r: str(r.measures.half_waves))} / {g(b, lambda r: str(r.measures.half_waves))} | "
            f"{'yes' if any(osc) else 'no'} | {p or '—'} | {pv[0] if pv else '—'} | {pv[1] if pv else '—'} | "
            f"{pv[2] if pv else '—'} |")
    L += ["", "The paper's text gives setCommand 0.6 / 1.0 s and the novel model 0.6 / 0.9 s, its Table 8 the "
          "reverse; the table's values are shown. Desk's generator is not public: the MotionGenerator at speed "
          "factor 1 is the nearest published libfranka generator, not Desk.", "",
          "All measures:", "", DETAIL_HEAD + " FCI q_d v / a / j peak |", DETAIL_SEP + "---|"]
    for r in rows.values():
        L.append(detail_row(r, " / ".join(f"{x:.3g}" for x in r.fci_peaks)))
    L.append("")
    return L


def per_joint_section(results: list) -> list:
    rs = [r for r in results if r.spec.experiment == "per_joint"]
    if not rs:
        return []
    L = ["## Per joint (§13.2 constant velocity, §27 trapezoid)", "",
         "Ranges: J1 0→15°, J2 −45→−60°, J3 0→15°, J4 −60→−45°, J5 0→15°, J6 90→75°, J7 45→30°, at 3, 5 and "
         "10°/s. The trapezoid's acceleration is the controller's ddq_max/15 (J2 0.5, J4 0.833 rad/s²; the "
         "paper's source used 1 rad/s² for J2 and J4). The paper column quotes its figure captions "
         "(time, oscillation).", ""]
    for method in ("trapezoid", "cv"):
        sub = [r for r in rs if r.spec.method == method]
        if not sub:
            continue
        L += [f"### {METHOD_LABELS[method]}", "", DETAIL_HEAD + " paper |", DETAIL_SEP + "---|"]
        for r in sub:
            L.append(detail_row(r, PAPER_PER_JOINT.get((method, r.spec.joint, int(r.spec.speed_deg_s)), "—")))
        L.append("")
    return L


def sweep_section(results: list) -> list:
    rs = [r for r in results if r.spec.experiment == "speed_sweep"]
    if not rs:
        return []
    L = ["## Speed sweep (beyond the paper): constant velocity model, joint 1, 0 → 15°", "",
         "The same controller at rising speeds, with the default simulated robot and with one part of it "
         "changed at a time: the mass feedforward off (franka_gazebo's PD + Coriolis + gravity, a joint that "
         "lags its command), libfranka's low-pass filter off, the rate limiter off. It shows where the "
         "oscillation comes from (see the notes below).", "", DETAIL_HEAD + " variant |", DETAIL_SEP + "---|"]
    for r in rs:
        L.append(detail_row(r, r.spec.label))
    L.append("")
    return L


def optimality_section(results: list) -> list:
    results = [r for r in results if r.spec.experiment in ("table8", "per_joint")]
    if not results:
        return []
    L = ["## Time optimality", "",
         "Ruckig's time-optimal rest-to-rest duration (offline, single DOF: only one joint moves) under the full "
         "FCI limits of the joint (v, a, jerk of the FCI table) and under the run's own limits (trapezoid: v = "
         "requested speed, a = ddq_max/15, jerk = inf; jerk-limited: fci_safe_limits; MotionGenerator: its "
         "dq_max and ddq_max with jerk = inf; constant velocity: d/v), beside the achieved durations: "
         "t_cmd (the command reaches the goal and stays), t_c (0.05°), t_f (0.001°). The paper's moves only "
         "(Table 8 and per joint).", "",
         "| run | d (°) | Ruckig, FCI limits (s) | own limits | Ruckig, own limits (s) | t_cmd (s) | t_c (s) | "
         "t_f (s) | t_f / own | t_f / FCI |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        e, m = r.expect, r.measures
        own, fci = e.get("ruckig_own"), e["ruckig_fci"]
        ro = None if m.final_time is None or not own else m.final_time / own
        rf = None if m.final_time is None else m.final_time / fci
        L.append(f"| {r.spec.name} | {r.spec.distance_deg:g} | {fci:.4f} | {e.get('own_limits', '—')} | "
                 f"{_f(own, '{:.4f}')} | {_f(m.command_end, '{:.4f}')} | {_f(m.completion_time, '{:.4f}')} | "
                 f"{_f(m.final_time, '{:.4f}')} | {_f(ro, '{:.4f}')} | {_f(rf, '{:.3f}')} |")
    L.append("")
    return L


def notes_section(results: list) -> list:
    return [
        "## Where the simulation differs from the paper, and why",
        "",
        "- **The simulated joint tracks its command almost perfectly.** The impedance adds the inverse-dynamics "
        "feedforward M(q)·ddq_d + c + g to K(q_d − q) + D(dq_d − dq), so the arm follows the FCI's processed "
        "command q_d to ~1e-6°; track_pk (commanded − measured) is the 100 Hz low-pass filter's lag (~1.6 ms, "
        "0.016° at 10°/s) plus the one-cycle command delay. The real robot's joints lag, flex and ring under "
        "load; none of that is simulated.",
        "- **The oscillation reproduced here comes from the command side, through libfranka's rate limiter.** "
        "The constant-velocity model starts, stops and reverses with velocity steps (10°/s in 1 ms is "
        "175 rad/s², the limit is 15); without the rate limiter every such run is a "
        "joint_motion_generator_velocity_discontinuity reflex at its first cycle (sweep, \"rate limiter off\"). "
        "The rate limiter in position mode differentiates the (filtered) command, clamps jerk and acceleration "
        "and integrates back, with no notion of the goal: when the command stops, the limited signal cannot "
        "decelerate in time, passes the command and swings back, a bang-bang motion that hardly decays "
        "(the direct step rings for ~9.5 s). When the overshoot exceeds the controller's goal_tolerance "
        "(0.057°), the model reverses its steps and feeds the swing: at 10°/s joints 1–5 end in a sustained "
        "limit cycle, joints 6 and 7 (ddq_max 20 rad/s², they brake within the tolerance) do not — the paper "
        "reports the same split. At 5°/s only joint 2 (ddq_max 7.5) swings a little; at 3°/s no joint does. "
        "So the qualitative finding (oscillation grows with speed; J6/J7 clean at 10°/s) is reproduced, "
        "through the FCI command processing rather than through the arm's dynamics, and the amplitudes "
        "are larger than the paper's (a real arm's lag and friction damp the swing; the sweep with the mass "
        "feedforward off shows smaller swings at high speed and velocity-limit reflexes instead). franka_ros "
        "maintainers name the same mechanism (\"when ... a small jump occur[s] the rate limiters try to keep "
        "the signals into the limits of the interface and that's what's making the robot unstable\", "
        "franka_ros#22) and users report end-of-move oscillations lasting ~10 s on joint 1 (franka_ros#318).",
        "- Without the low-pass filter even 3°/s oscillates (sweep, \"low-pass filter off\"): the filter "
        "spreads the velocity step over a few cycles, which keeps the limiter's overshoot under the tolerance.",
        "- The constant-velocity command itself breaks the FCI's acceleration limit even at 3°/s: its a_pk is "
        "v / 1 ms (52 rad/s² at 3°/s, 175 at 10°/s, against 7.5–20); only the rate limiter makes it executable.",
        "- The constant-velocity controller stops stepping as soon as the measured joint is within its "
        "goal_tolerance (0.001 rad = 0.057°, the paper's value): at 3°/s the joint stops ~0.051° short, just "
        "outside the 0.05° completion band, so t_c is missing (—) although the controller reports "
        "goal_reached (results.json: goal_reached_time). A limit-cycling run never completes (—).",
        "- The constant-velocity model at 120°/s never settles: the limiter needs ~0.28 s to reverse 2.1 rad/s, "
        "during which the joint travels ~17° past the point where the model reversed, a ±25° limit cycle. The "
        "paper's \"completed in 0.6 s\" matches our first arrival (0.44 s for 45°) better than a completion.",
        "- Completion inside a fixed band is reached before a smoothly braking profile ends (its last part "
        "is slow): t_c < T for the trapezoid, the jerk-limited controller and the MotionGenerator. err_band and "
        "t_f compare like with like; the filter and the one-cycle command delay add ~2.6 ms to every "
        "measured time.",
        "- Not reproduced: Desk itself (its generator is unpublished; the MotionGenerator stands in), the paper's "
        "chronometer timing, the real robot's friction, elasticity and load; rosbag recording (`--bag`) is not "
        "implemented.",
        "",
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="experiments", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "experiments"), help="output directory")
    ap.add_argument("--only", default=None,
                    help=f"an experiment ({', '.join(EXPERIMENTS)}, optimality) or a run-name prefix")
    ap.add_argument("--quick", action="store_true", help="a reduced set (tests): " + ", ".join(QUICK))
    args = ap.parse_args(argv)
    wall0 = time.perf_counter()
    specs = select(all_specs(), args.only, args.quick)
    if not specs:
        print(f"experiments: no run matches --only {args.only!r}", file=sys.stderr)
        return 2
    logging_quiet()
    os.makedirs(args.out, exist_ok=True)
    results = []
    n = len(specs)
    for i, spec in enumerate(specs, 1):
        r = execute(spec)
        write_csv(r, os.path.join(args.out, f"{spec.name}.csv.gz"))
        plot_run(r, os.path.join(args.out, f"{spec.name}.png"))
        results.append(r)
        m, err = r.measures, r.errors()
        print(f"[{i:2d}/{n}] {spec.name:<26} t_c {_f(m.completion_time):>6} s  T {_f(r.expect.get('T')):>6} s  "
              f"err {_f(err['err_pct'], '{:+.2f}'):>6} %  t_f {_f(m.final_time):>6} s  "
              f"overshoot {m.overshoot:8.4f}°  half-waves {m.half_waves:3d}  reflex {r.reflex['count']}  "
              f"({r.wall_s:.1f} s)", flush=True)
    plot_table8(results, os.path.join(args.out, "table8.png"))
    with open(os.path.join(args.out, "results.json"), "w") as fh:
        json.dump([result_record(r) for r in results], fh, indent=1, default=_json_default)
    argv_text = "python -m franka_robot_controller_pi.experiments " + " ".join(
        sys.argv[1:] if argv is None else list(argv))
    wall = time.perf_counter() - wall0
    with open(os.path.join(args.out, "REPORT.md"), "w") as fh:
        fh.write(report(results, args, wall, argv_text.strip()))
    print(f"experiments: {n} runs, wall time {wall:.1f} s; wrote {os.path.join(args.out, 'REPORT.md')}")
    return 0


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def logging_quiet() -> None:
    """Keep the per-run log lines (reflexes are reported in the tables) off the progress output."""
    import logging

    logging.getLogger("franka_robot_controller_pi").setLevel(logging.CRITICAL)


if __name__ == "__main__":
    sys.exit(main())
