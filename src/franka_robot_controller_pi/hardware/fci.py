"""libfranka's command processing for joint position / velocity commands, in numpy.

The simulated hardware calls this once per 1 ms cycle on the commanded joint signal, the
way libfranka processes a motion generator's output before it goes to the robot:

1. first-order low-pass filter of the command against the previous *commanded* value;
2. the rate limiter (optional), which keeps velocity, acceleration and jerk of the
   commanded signal inside libfranka's slightly reduced limits (:func:`effective_limits`);
3. the FCI "necessary condition" checks of the commanded signal (:func:`check_joint_command`),
   its derivatives taken by backward differences at ``dt`` and compared with the *raw* FCI
   limits, so a rate-limited signal always passes.

It also holds the robot-side checks of the measured state (:func:`check_measured_state`) and
of commanded torques (:func:`check_torque`), and the packet-loss behaviour: a lost command
packet is replaced by constant-acceleration extrapolation of the last commanded state, and
:data:`MAX_CONSECUTIVE_LOST` lost packets in a row abort the motion
(``communication_constraints_violation``).

Written from libfranka's documented behaviour.  Pure numpy: imports no rospy and no pybullet.
All quantities are SI (rad, rad/s, rad/s^2, rad/s^3, Nm, Nm/s).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from ..panda.limits import JOINT_NAMES, NUM_JOINTS, ROBOT_RESOURCE, JointLimits, read_only
from . import compiled

#: Control period of the FCI (s).
DT = 1e-3
#: Every limit is shrunk by this much before rate limiting (libfranka's ``kLimitEps``).
LIMIT_EPS = 1e-3
#: The velocity limit also leaves room for this many lost packets at full acceleration.
TOL_NUMBER_PACKETS_LOST = 3
#: Default low-pass cutoff (Hz), as in franka_control_node.yaml.
DEFAULT_CUTOFF_FREQUENCY = 100.0
#: A cutoff at or above this (Hz) turns the low-pass filter off.
MAX_CUTOFF_FREQUENCY = 1000.0
#: This many command packets lost in a row abort the motion.
MAX_CONSECUTIVE_LOST = 20

POSITION_MODE = "position"
VELOCITY_MODE = "velocity"
_MODES = (POSITION_MODE, VELOCITY_MODE)

# libfranka error flags (franka_msgs/Errors field names).
FLAG_CMD_POSITION = "joint_motion_generator_position_limits_violation"
FLAG_CMD_VELOCITY = "joint_motion_generator_velocity_limits_violation"
FLAG_CMD_ACCELERATION = "joint_motion_generator_velocity_discontinuity"
FLAG_CMD_JERK = "joint_motion_generator_acceleration_discontinuity"
FLAG_MEASURED_POSITION = "joint_position_limits_violation"
FLAG_MEASURED_VELOCITY = "joint_velocity_violation"
FLAG_TORQUE_RATE = "controller_torque_discontinuity"
FLAG_TORQUE = "tau_j_range_violation"
FLAG_COMMUNICATION = "communication_constraints_violation"
#: Flag for a NaN / inf in a joint command.  libfranka itself rejects such a command on the
#: client side (ControlException "commanded values are not finite") and no robot error flag
#: is set, but the simulated robot has to report *something* in last_motion_errors.  A
#: non-finite sample is a discontinuity of the commanded signal, and
#: ``joint_motion_generator_velocity_discontinuity`` (the acceleration check) is the flag
#: that fires for any jump of the command in both position and velocity mode, so it is the
#: one users already associate with "the command jumped".  The Violation's quantity is
#: "non-finite", so the cause stays distinguishable from a plain acceleration violation.
FLAG_NON_FINITE = FLAG_CMD_ACCELERATION
#: For a non-finite commanded torque.
FLAG_NON_FINITE_TORQUE = FLAG_TORQUE_RATE

_UNITS = {
    "position": "rad",
    "velocity": "rad/s",
    "acceleration": "rad/s^2",
    "jerk": "rad/s^3",
    "torque": "Nm",
    "torque rate": "Nm/s",
    "communication": "packets",
}

#: Joint index used by a Violation that concerns the whole robot (communication).
ROBOT_JOINT_INDEX = -1


@dataclass(frozen=True)
class Violation:
    """One broken condition.

    ``joint`` is 0..6 (``ROBOT_JOINT_INDEX`` = -1 with joint_name "panda_robot" for the
    robot-wide communication violation).  ``quantity`` is one of "position", "velocity",
    "acceleration", "jerk", "non-finite", "torque", "torque rate", "communication".
    ``value`` is the offending value; ``limit`` the bound it broke (for "position" the
    violated q_min or q_max, for the others the magnitude limit, for "non-finite" inf,
    for "communication" the number of consecutive lost packets that aborts).  ``flag`` is the
    libfranka error name.  ``source`` is "commanded" or "measured"; for "non-finite" the
    quantity that was not finite is given in ``of`` ("position", "velocity", "torque", ...).
    """

    joint: int
    joint_name: str
    quantity: str
    value: float
    limit: float
    flag: str
    source: str = "commanded"
    of: str = ""

    def message(self) -> str:
        """One line naming joint, quantity, value and limit with units, and the flag."""
        if self.quantity == "communication":
            return (
                f"{self.joint_name}: {int(self.value)} consecutive command packets lost, "
                f"limit {int(self.limit)} {_UNITS['communication']} ({self.flag})"
            )
        if self.quantity == "non-finite":
            unit = _UNITS.get(self.of, "")
            return (
                f"{self.joint_name}: {self.source} {self.of or 'value'} is not finite "
                f"({self.value} {unit}, must be finite) ({self.flag})"
            )
        unit = _UNITS[self.quantity]
        if self.quantity == "position":
            side = "above q_max" if self.value > self.limit else "below q_min"
            return (
                f"{self.joint_name}: {self.source} position {self.value:.6g} {unit} {side} "
                f"{self.limit:.6g} {unit} ({self.flag})"
            )
        return (
            f"{self.joint_name}: {self.source} {self.quantity} {self.value:.6g} {unit} exceeds "
            f"limit +/-{self.limit:.6g} {unit} ({self.flag})"
        )


# --------------------------------------------------------------------------------------
# Low-pass filter


def _check_filter_args(sample_time: float, cutoff_frequency: float) -> None:
    if not (isinstance(sample_time, numbers.Real) and math.isfinite(sample_time) and sample_time > 0.0):
        raise ValueError(f"low-pass filter: sample_time must be a finite number > 0, got {sample_time!r}")
    if not (isinstance(cutoff_frequency, numbers.Real) and math.isfinite(cutoff_frequency) and cutoff_frequency > 0.0):
        raise ValueError(f"low-pass filter: cutoff_frequency must be a finite number > 0, got {cutoff_frequency!r}")


def filter_gain(sample_time: float, cutoff_frequency: float) -> float:
    """Gain k = dt / (dt + 1/(2 pi fc)) of the first-order filter; 1.0 when fc >= 1000 Hz (off)."""
    _check_filter_args(sample_time, cutoff_frequency)
    if cutoff_frequency >= MAX_CUTOFF_FREQUENCY:
        return 1.0
    return sample_time / (sample_time + 1.0 / (2.0 * math.pi * cutoff_frequency))


def low_pass_filter(sample_time: float, y, y_prev, cutoff_frequency: float) -> np.ndarray:
    """Elementwise first-order low pass: ``y_prev + k (y - y_prev)``.

    ``y`` is the new input sample, ``y_prev`` the previous output (in libfranka: the previous
    commanded value).  A cutoff >= 1000 Hz returns ``y`` unchanged (as a new float array).
    Raises ValueError for a sample_time or cutoff that is not finite and > 0.  Non-finite
    samples propagate (the command checks report them).
    """
    k = filter_gain(sample_time, cutoff_frequency)
    y = np.array(y, dtype=float)
    if k == 1.0:
        return y
    y_prev = np.asarray(y_prev, dtype=float)
    return y_prev + k * (y - y_prev)


# --------------------------------------------------------------------------------------
# Rate limiter



def effective_limits(limits: JointLimits, dt: float = DT) -> JointLimits:
    """The limits libfranka's rate limiter actually enforces.

    Each of dq_max, ddq_max, dddq_max is reduced by ``LIMIT_EPS`` (1e-3); the velocity limit
    is further reduced by ``TOL_NUMBER_PACKETS_LOST`` (3) lost packets x dt x the (reduced)
    acceleration limit, the velocity a constant-acceleration extrapolation may add before the
    next received packet.  (libfranka uses the already reduced acceleration limit here; the
    difference from using the raw one is 3e-6 rad/s.)  Positions and torques are unchanged.
    Raises ValueError if a reduced limit would not be positive.
    """
    amax = np.asarray(limits.ddq_max, dtype=float) - LIMIT_EPS
    jmax = np.asarray(limits.dddq_max, dtype=float) - LIMIT_EPS
    vmax = np.asarray(limits.dq_max, dtype=float) - LIMIT_EPS - TOL_NUMBER_PACKETS_LOST * dt * amax
    for label, arr in (("dq_max", vmax), ("ddq_max", amax), ("dddq_max", jmax)):
        bad = np.flatnonzero(~(arr > 0.0))
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"effective {label} of {JOINT_NAMES[i]} is {arr[i]!r} (not > 0): the limit is too small "
                f"for libfranka's margins"
            )
    return JointLimits(
        q_min=limits.q_min,
        q_max=limits.q_max,
        dq_max=read_only(vmax),
        ddq_max=read_only(amax),
        dddq_max=read_only(jmax),
        tau_max=limits.tau_max,
        dtau_max=limits.dtau_max,
    )


def _limit_velocity(dq_cmd, dq_last, ddq_last, vmax, amax, ratio, jmax_dt, dt):
    """Core of the velocity rate limiter on arrays (limits already effective).

    ``ratio`` = jmax/amax, ``jmax_dt`` = jmax*dt.  Clipping the requested acceleration to
    ``ddq_last +/- jmax*dt`` is the same as clipping the jerk
    ``((dq_cmd - dq_last)/dt - ddq_last)/dt`` to +/-jmax, with less rounding.
    """
    acc = (dq_cmd - dq_last) / dt
    acc = np.minimum(np.maximum(acc, ddq_last - jmax_dt), ddq_last + jmax_dt)
    # Safe acceleration bounds.  Moving towards +vmax the acceleration may be at most
    # (jmax/amax)*(vmax - dq_last): it shrinks linearly as the velocity approaches the limit,
    # so the velocity converges to vmax geometrically (factor 1 - (jmax/amax)*dt per cycle)
    # and the acceleration falls off without exceeding the jerk limit.  Mirror for -vmax.
    # The bounds lie inside [-amax, amax], so they also enforce the acceleration limit.
    upper = np.minimum(ratio * (vmax - dq_last), amax)
    lower = np.maximum(ratio * (-vmax - dq_last), -amax)
    acc = np.maximum(np.minimum(acc, upper), lower)
    return dq_last + acc * dt


# Rows of CommandProcessor's constants for the compiled sample (_joint_sample).
_C_VMAX, _C_AMAX, _C_RATIO, _C_JMAX_DT, _C_Q_MIN, _C_Q_MAX, _C_DQ_MAX, _C_DDQ_MAX, _C_DDDQ_MAX = range(9)


def _joint_sample(cmd, q_last, dq_last, ddq_last, velocity, k, limit, dt, c, out):
    """One received joint command sample, compiled (:mod:`.compiled`): filter, rate limiter and the
    differences, into ``out`` (rows q, dq, ddq, dddq); True when the command is finite and the sample
    meets every condition of :func:`check_joint_command` (the 1 kHz case), False otherwise (then the
    caller redoes the sample in numpy, which reports what is wrong; ``out`` is then meaningless).

    The same arithmetic as ``process_position`` / ``process_velocity`` with ``_limit_velocity`` (same
    operations in the same order: the results are equal to the bit); ``velocity`` selects the
    interface, ``c`` holds the constants (rows ``_C_*``)."""
    for i in range(7):
        if not math.isfinite(cmd[i]):
            return False
    ok = True
    for i in range(7):
        ql, vl, al = q_last[i], dq_last[i], ddq_last[i]
        x = cmd[i]
        if velocity:
            if k != 1.0:
                x = vl + k * (x - vl)
            v_cmd = x
        else:
            if k != 1.0:
                x = ql + k * (x - ql)
            v_cmd = (x - ql) / dt
        if limit:
            acc = (v_cmd - vl) / dt
            acc = min(max(acc, al - c[_C_JMAX_DT, i]), al + c[_C_JMAX_DT, i])
            upper = min(c[_C_RATIO, i] * (c[_C_VMAX, i] - vl), c[_C_AMAX, i])
            lower = max(c[_C_RATIO, i] * (-c[_C_VMAX, i] - vl), -c[_C_AMAX, i])
            acc = max(min(acc, upper), lower)
            v = vl + acc * dt
        else:
            v = v_cmd
        if velocity:
            q = ql + v * dt
            dq = v
        else:
            q = ql + v * dt if limit else x
            dq = (q - ql) / dt
        ddq = (dq - vl) / dt
        dddq = (ddq - al) / dt
        out[0, i] = q
        out[1, i] = dq
        out[2, i] = ddq
        out[3, i] = dddq
        if not (abs(dq) <= c[_C_DQ_MAX, i] and abs(ddq) <= c[_C_DDQ_MAX, i] and abs(dddq) <= c[_C_DDDQ_MAX, i]
                and q <= c[_C_Q_MAX, i] and q >= c[_C_Q_MIN, i]):
            ok = False
    return ok


joint_sample = compiled.kernel(_joint_sample)


def _as7(name: str, values) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (NUM_JOINTS,):
        raise ValueError(f"{name} must have {NUM_JOINTS} elements, got shape {arr.shape}")
    return arr


def limit_rate_velocity(dq_cmd, dq_last, ddq_last, limits: JointLimits, dt: float = DT) -> np.ndarray:
    """Rate-limit a joint velocity command (libfranka's limiter), returning the new velocity.

    ``dq_last`` / ``ddq_last`` are the previously commanded velocity and acceleration.  The
    limits enforced are ``effective_limits(limits, dt)``.  From a state inside the effective
    limits, the result keeps |dq| <= vmax, |ddq| <= amax and |dddq| <= jmax (effective).
    """
    eff = effective_limits(limits, dt)
    amax = eff.ddq_max
    return _limit_velocity(
        _as7("dq_cmd", dq_cmd),
        _as7("dq_last", dq_last),
        _as7("ddq_last", ddq_last),
        eff.dq_max,
        amax,
        eff.dddq_max / amax,
        eff.dddq_max * dt,
        dt,
    )


def limit_rate_position(q_cmd, q_last, dq_last, ddq_last, limits: JointLimits, dt: float = DT) -> np.ndarray:
    """Rate-limit a joint position command: differentiate, limit the velocity, integrate back."""
    q_last = _as7("q_last", q_last)
    dq_cmd = (_as7("q_cmd", q_cmd) - q_last) / dt
    return q_last + limit_rate_velocity(dq_cmd, dq_last, ddq_last, limits, dt) * dt


# --------------------------------------------------------------------------------------
# Checks


def check_joint_command(q_d, dq_d, ddq_d, dddq_d, limits: JointLimits, mode: str) -> list[Violation]:
    """FCI necessary conditions on one sample of the commanded joint signal.

    ``dq_d``, ``ddq_d``, ``dddq_d`` are backward differences of the commanded signal; compare
    against the raw ``limits`` (not the effective ones).  ``mode`` ("position" or "velocity")
    names the interface: it is the quantity reported first when the sample is not finite (in
    velocity mode the commanded position is the integral of the command; the position limit
    check applies to it in both modes, as the FCI lists the same conditions for both joint
    interfaces).

    Returns a list (empty when fine), ordered by joint, then position, velocity,
    acceleration, jerk.  A joint with a NaN/inf anywhere gets one "non-finite" Violation
    (flag ``FLAG_NON_FINITE``) instead of the others.
    """
    if mode not in _MODES:
        raise ValueError(f"mode must be 'position' or 'velocity', got {mode!r}")
    q_d = np.asarray(q_d, dtype=float)
    dq_d = np.asarray(dq_d, dtype=float)
    ddq_d = np.asarray(ddq_d, dtype=float)
    dddq_d = np.asarray(dddq_d, dtype=float)
    # The 1 kHz fast path in a few array operations: every comparison with a NaN is False, so
    # a non-finite sample never passes here and is sorted out below.
    if (
        (np.abs(dq_d) <= limits.dq_max).all()
        and (np.abs(ddq_d) <= limits.ddq_max).all()
        and (np.abs(dddq_d) <= limits.dddq_max).all()
        and (q_d <= limits.q_max).all()
        and (q_d >= limits.q_min).all()
    ):
        return []
    finite = np.isfinite(q_d) & np.isfinite(dq_d) & np.isfinite(ddq_d) & np.isfinite(dddq_d)
    above = q_d > limits.q_max
    below = q_d < limits.q_min
    vel = np.abs(dq_d) > limits.dq_max
    acc = np.abs(ddq_d) > limits.ddq_max
    jerk = np.abs(dddq_d) > limits.dddq_max
    if finite.all() and not (above | below | vel | acc | jerk).any():
        return []  # the 1 kHz fast path

    out: list[Violation] = []
    if mode == POSITION_MODE:
        order = (("position", q_d), ("velocity", dq_d), ("acceleration", ddq_d), ("jerk", dddq_d))
    else:
        order = (("velocity", dq_d), ("position", q_d), ("acceleration", ddq_d), ("jerk", dddq_d))
    for i in range(NUM_JOINTS):
        name = JOINT_NAMES[i]
        if not finite[i]:
            of, value = next((label, float(arr[i])) for label, arr in order if not math.isfinite(arr[i]))
            out.append(Violation(i, name, "non-finite", value, math.inf, FLAG_NON_FINITE, "commanded", of))
            continue
        if above[i]:
            out.append(Violation(i, name, "position", float(q_d[i]), float(limits.q_max[i]), FLAG_CMD_POSITION))
        elif below[i]:
            out.append(Violation(i, name, "position", float(q_d[i]), float(limits.q_min[i]), FLAG_CMD_POSITION))
        if vel[i]:
            out.append(Violation(i, name, "velocity", float(dq_d[i]), float(limits.dq_max[i]), FLAG_CMD_VELOCITY))
        if acc[i]:
            out.append(
                Violation(i, name, "acceleration", float(ddq_d[i]), float(limits.ddq_max[i]), FLAG_CMD_ACCELERATION)
            )
        if jerk[i]:
            out.append(Violation(i, name, "jerk", float(dddq_d[i]), float(limits.dddq_max[i]), FLAG_CMD_JERK))
    return out


def check_measured_state(q, dq, limits: JointLimits) -> list[Violation]:
    """Robot-side checks of the measured state: joint_position_limits_violation and
    joint_velocity_violation.  A NaN counts as out of limits (reported with its value)."""
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    above = q > limits.q_max
    pos_bad = ~(q >= limits.q_min) | above
    vel_bad = ~(np.abs(dq) <= limits.dq_max)
    if not (pos_bad | vel_bad).any():
        return []
    out: list[Violation] = []
    for i in range(NUM_JOINTS):
        if pos_bad[i]:
            bound = limits.q_max[i] if above[i] else limits.q_min[i]
            out.append(
                Violation(i, JOINT_NAMES[i], "position", float(q[i]), float(bound), FLAG_MEASURED_POSITION, "measured")
            )
        if vel_bad[i]:
            out.append(
                Violation(
                    i,
                    JOINT_NAMES[i],
                    "velocity",
                    float(dq[i]),
                    float(limits.dq_max[i]),
                    FLAG_MEASURED_VELOCITY,
                    "measured",
                )
            )
    return out


def check_torque(tau_d, tau_d_last, limits: JointLimits, dt: float = DT) -> list[Violation]:
    """Checks of a commanded torque sample: |tau| > tau_max -> tau_j_range_violation,
    |(tau - tau_last)/dt| > dtau_max -> controller_torque_discontinuity.  A NaN/inf torque is
    a "non-finite" Violation flagged controller_torque_discontinuity."""
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
    tau_d = np.asarray(tau_d, dtype=float)
    dtau = (tau_d - np.asarray(tau_d_last, dtype=float)) / dt
    finite = np.isfinite(tau_d) & np.isfinite(dtau)
    rate_bad = np.abs(dtau) > limits.dtau_max
    range_bad = np.abs(tau_d) > limits.tau_max
    if finite.all() and not (rate_bad | range_bad).any():
        return []
    out: list[Violation] = []
    for i in range(NUM_JOINTS):
        name = JOINT_NAMES[i]
        if not finite[i]:
            of, value = ("torque", float(tau_d[i])) if not math.isfinite(tau_d[i]) else ("torque rate", float(dtau[i]))
            out.append(Violation(i, name, "non-finite", value, math.inf, FLAG_NON_FINITE_TORQUE, "commanded", of))
            continue
        if rate_bad[i]:
            out.append(Violation(i, name, "torque rate", float(dtau[i]), float(limits.dtau_max[i]), FLAG_TORQUE_RATE))
        if range_bad[i]:
            out.append(Violation(i, name, "torque", float(tau_d[i]), float(limits.tau_max[i]), FLAG_TORQUE))
    return out


def communication_violation(consecutive_lost: int) -> Violation:
    """The robot-wide Violation for ``consecutive_lost`` command packets lost in a row."""
    return Violation(
        ROBOT_JOINT_INDEX,
        ROBOT_RESOURCE,
        "communication",
        float(consecutive_lost),
        float(MAX_CONSECUTIVE_LOST),
        FLAG_COMMUNICATION,
    )


# --------------------------------------------------------------------------------------
# Packet loss

_MASK64 = (1 << 64) - 1


def _splitmix64(x: int) -> int:
    x = (x + 0x9E3779B97F4A7C15) & _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x ^ (x >> 31)


class PacketLossModel:
    """Decides per control cycle whether the command packet is lost.

    Lost when ``burst_start <= cycle_index < burst_start + burst_length``, or else at random
    with probability ``rate``.  The random decision is a pure function of (seed, cycle_index),
    so asking twice about a cycle gives the same answer, in any order.
    """

    __slots__ = ("rate", "burst_start", "burst_length", "seed", "_seed_hash")

    def __init__(self, rate: float = 0.0, burst_start: int | None = None, burst_length: int = 0, seed: int = 0):
        if not (isinstance(rate, numbers.Real) and 0.0 <= rate <= 1.0):
            raise ValueError(f"packet loss rate must be in [0, 1], got {rate!r}")
        if burst_start is not None and (not isinstance(burst_start, int) or burst_start < 0):
            raise ValueError(f"burst_start must be None or an int >= 0, got {burst_start!r}")
        if not isinstance(burst_length, int) or burst_length < 0:
            raise ValueError(f"burst_length must be an int >= 0, got {burst_length!r}")
        if not isinstance(seed, int):
            raise ValueError(f"seed must be an int, got {seed!r}")
        self.rate = float(rate)
        self.burst_start = burst_start
        self.burst_length = burst_length
        self.seed = seed
        self._seed_hash = _splitmix64(seed & _MASK64)

    def lost(self, cycle_index: int) -> bool:
        """True if the command packet of cycle ``cycle_index`` is lost."""
        if self.burst_start is not None and self.burst_start <= cycle_index < self.burst_start + self.burst_length:
            return True
        if self.rate <= 0.0:
            return False
        if self.rate >= 1.0:
            return True
        u = (_splitmix64(self._seed_hash ^ (cycle_index & _MASK64)) >> 11) * (1.0 / (1 << 53))
        return u < self.rate


# --------------------------------------------------------------------------------------
# Per-robot command processor


class CommandProcessor:
    """libfranka's per-cycle processing of a joint position or velocity command.

    Holds the last *commanded* state ``q_d``, ``dq_d``, ``ddq_d``, ``dddq_d`` (the latter
    three backward differences of the commanded signal at ``dt``); the low-pass filter's
    memory is that commanded state.  Each ``process_*`` call: low-pass filter (against the
    previous commanded value), rate limiter if enabled (against the effective limits), then
    :func:`check_joint_command` against the raw limits.  A NaN/inf in the command itself is
    rejected before the filter ("non-finite" Violations), since the limiter's clamps would
    otherwise turn an inf into a finite value.

    Violations: ``process_position``, ``process_velocity`` and ``extrapolate`` return the
    triple ``(q_d, dq_d, ddq_d)`` and store the violations of that cycle in
    :attr:`last_violations` (a list, empty when fine; replaced every call).  A violating
    sample is *not* committed: the returned triple is then the last committed state (still
    a safe setpoint), the rejected values appear in the Violations, and the caller is
    expected to stop the motion and :meth:`reset`.  Returned arrays are fresh read-only
    arrays, safe to keep.
    """

    def __init__(
        self,
        limits: JointLimits,
        rate_limiting: bool = True,
        cutoff_frequency: float = DEFAULT_CUTOFF_FREQUENCY,
        dt: float = DT,
    ):
        if not (isinstance(dt, numbers.Real) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        self._k = filter_gain(dt, cutoff_frequency)  # validates the cutoff
        self.limits = limits
        self.effective = effective_limits(limits, dt)
        self.rate_limiting = bool(rate_limiting)
        self.cutoff_frequency = float(cutoff_frequency)
        self.dt = float(dt)
        # Per-cycle constants of the limiter.
        self._vmax = self.effective.dq_max
        self._amax = self.effective.ddq_max
        self._ratio = read_only(self.effective.dddq_max / self._amax)
        self._jmax_dt = read_only(self.effective.dddq_max * dt)
        self._consts = read_only(np.array([
            self._vmax, self._amax, self._ratio, self._jmax_dt, limits.q_min, limits.q_max, limits.dq_max,
            limits.ddq_max, limits.dddq_max], dtype=float))
        self.last_violations: list[Violation] = []
        self.consecutive_lost = 0
        self._mode = POSITION_MODE
        zero = read_only(np.zeros(NUM_JOINTS))
        self.q_d = zero
        self.dq_d = zero
        self.ddq_d = zero
        self.dddq_d = zero

    def reset(self, q, dq=None) -> None:
        """Start a motion from the measured state: q_d = q, dq_d = dq (default 0), ddq_d = 0.

        Clears the loss counter and the violations.  Raises ValueError for a wrong shape or a
        non-finite value.
        """
        q = _as7("q", q)
        dq = np.zeros(NUM_JOINTS) if dq is None else _as7("dq", dq)
        if not (np.isfinite(q).all() and np.isfinite(dq).all()):
            raise ValueError(f"reset needs a finite state, got q={q!r}, dq={dq!r}")
        zero = read_only(np.zeros(NUM_JOINTS))
        self.q_d = read_only(q)
        self.dq_d = read_only(dq)
        self.ddq_d = zero
        self.dddq_d = zero
        self.consecutive_lost = 0
        self.last_violations = []

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The last committed (q_d, dq_d, ddq_d)."""
        return self.q_d, self.dq_d, self.ddq_d

    def _limit(self, dq_cmd: np.ndarray) -> np.ndarray:
        return _limit_velocity(
            dq_cmd, self.dq_d, self.ddq_d, self._vmax, self._amax, self._ratio, self._jmax_dt, self.dt
        )

    def warm_kernel(self) -> None:
        """Call the compiled sample once with this processor's argument types into a scratch output (no
        state changes), so that numba loads it now rather than at the first command (see
        ``FrankaSimHW.warm_kernels``).  Nothing to do where the kernels are off."""
        if compiled.ENABLED:
            joint_sample(np.array(self.q_d), self.q_d, self.dq_d, self.ddq_d, False, self._k, self.rate_limiting,
                         self.dt, self._consts, np.empty((4, NUM_JOINTS)))

    def _compiled(self, cmd, velocity: bool) -> bool:
        """The sample through the compiled kernel; True when it was committed (fine and finite)."""
        out = np.empty((4, NUM_JOINTS))
        if not joint_sample(cmd, self.q_d, self.dq_d, self.ddq_d, velocity, self._k, self.rate_limiting, self.dt,
                            self._consts, out):
            return False
        out.setflags(write=False)
        self.q_d, self.dq_d, self.ddq_d, self.dddq_d = out
        self.last_violations = []
        return True

    def process_position(self, q_cmd):
        """One cycle of a joint position command; returns (q_d, dq_d, ddq_d)."""
        q_cmd = np.array(_as7("q_cmd", q_cmd))  # a copy: it may become the committed state
        self.consecutive_lost = 0
        self._mode = POSITION_MODE
        if compiled.ENABLED and self._compiled(q_cmd, False):
            return self.q_d, self.dq_d, self.ddq_d
        if not np.isfinite(q_cmd).all():
            return self._reject_non_finite(POSITION_MODE, q_cmd)
        dt = self.dt
        q_last = self.q_d
        if self._k != 1.0:
            q_cmd = q_last + self._k * (q_cmd - q_last)
        if self.rate_limiting:
            q = q_last + self._limit((q_cmd - q_last) / dt) * dt
        else:
            q = q_cmd
        dq = (q - q_last) / dt
        return self._commit(POSITION_MODE, q, dq, [])

    def process_velocity(self, dq_cmd):
        """One cycle of a joint velocity command; returns (q_d, dq_d, ddq_d)."""
        dq_cmd = np.array(_as7("dq_cmd", dq_cmd))  # a copy: it may become the committed state
        self.consecutive_lost = 0
        self._mode = VELOCITY_MODE
        if compiled.ENABLED and self._compiled(dq_cmd, True):
            return self.q_d, self.dq_d, self.ddq_d
        if not np.isfinite(dq_cmd).all():
            return self._reject_non_finite(VELOCITY_MODE, dq_cmd)
        dq_last = self.dq_d
        if self._k != 1.0:
            dq_cmd = dq_last + self._k * (dq_cmd - dq_last)
        dq = self._limit(dq_cmd) if self.rate_limiting else dq_cmd
        q = self.q_d + dq * self.dt
        return self._commit(VELOCITY_MODE, q, dq, [])

    def extrapolate(self, mode: str | None = None):
        """The sample used when the command packet is lost; returns (q_d, dq_d, ddq_d).

        Constant-acceleration extrapolation of the last commanded state, written so that the
        backward differences stay consistent: ddq stays, dq += ddq*dt, q += dq_new*dt (exact
        for a sampled parabola; the jerk of the extrapolated sample is 0).  Counts consecutive
        losses; the ``MAX_CONSECUTIVE_LOST``-th in a row adds a communication Violation.  A
        received packet (``process_*``) resets the counter.  ``mode`` (default: that of the
        last received command) only labels non-finite reports.
        """
        self.consecutive_lost += 1
        dq = self.dq_d + self.ddq_d * self.dt
        q = self.q_d + dq * self.dt
        extra = []
        if self.consecutive_lost >= MAX_CONSECUTIVE_LOST:
            extra.append(communication_violation(self.consecutive_lost))
        return self._commit(mode or self._mode, q, dq, extra)

    def _reject_non_finite(self, mode, cmd):
        # Checked on the raw command, before filter and limiter: the limiter's clamps would
        # turn an inf into a finite (limit) value and hide it.
        self.last_violations = [
            Violation(int(i), JOINT_NAMES[i], "non-finite", float(cmd[i]), math.inf, FLAG_NON_FINITE, "commanded", mode)
            for i in np.flatnonzero(~np.isfinite(cmd))
        ]
        return self.q_d, self.dq_d, self.ddq_d

    def _commit(self, mode, q, dq, extra):
        ddq = (dq - self.dq_d) / self.dt
        dddq = (ddq - self.ddq_d) / self.dt
        violations = check_joint_command(q, dq, ddq, dddq, self.limits, mode)
        if extra:
            violations.extend(extra)
        self.last_violations = violations
        if not violations:
            q.setflags(write=False)
            dq.setflags(write=False)
            ddq.setflags(write=False)
            dddq.setflags(write=False)
            self.q_d, self.dq_d, self.ddq_d, self.dddq_d = q, dq, ddq, dddq
        return self.q_d, self.dq_d, self.ddq_d
