"""Joint trajectories as ros_controllers' joint_trajectory_controller builds and checks them, in
plain numpy (no ROS): parsing and validating a trajectory_msgs/JointTrajectory, splicing it onto
the running trajectory, sampling it every cycle, and the path / goal tolerances.

Segments
    Between two waypoints the interpolation is chosen by the fields the waypoints give, as
    ros_controllers' QuinticSplineSegment does: positions only -> linear; positions and
    velocities -> cubic; positions, velocities and accelerations -> quintic (a segment uses the
    richest form both of its ends support).  A segment is a polynomial of degree <= 5 per joint
    in ``tau = t - t0``.

Time
    Absolute times are the controller's time (the ``time`` of ``update``: ROS time, simulated
    or wall).  ``header.stamp == 0`` means "start now" (the next cycle).  Waypoints at or
    before the trajectory's start (the later of now and the header stamp) are dropped with a
    warning; if all are, the trajectory is refused (OLD_HEADER_TIMESTAMP).

Splicing
    The running trajectory keeps running until the new one starts; from then a bridge segment
    leads from the running trajectory's state at that instant (position, velocity,
    acceleration) to the first new waypoint, so the desired state is continuous.

End
    After the last waypoint the trajectory holds its position at rest.  A last waypoint given
    with a non-zero velocity or acceleration is followed by a braking segment (quintic, to
    rest, within ddq_max) so that the desired state never jumps.

Validation (every trajectory, before anything reaches the joints)
    joint names (exactly the controller's joints, any order), sizes, finite values, strictly
    increasing times, and the motion itself from the start of the new part to its end,
    everywhere and not only at samples (each segment at its ends and where a joint's position,
    velocity or acceleration is stationary): every position inside the FCI joint limits, every
    velocity within dq_max and every acceleration within ddq_max, segments shorter than a
    control period included.  A refusal is a :class:`TrajectoryError` with control_msgs' error
    code and one message naming the point, the joint, the worst value and when it would be needed.
    Linear segments have a velocity step at each waypoint (infinite acceleration, as in
    ros_controllers); the robot's rate limiter smooths it; their acceleration is not checked.
"""

from __future__ import annotations

import bisect
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..panda.limits import FCI_LIMITS, JointLimits, read_only

# control_msgs/FollowJointTrajectoryResult error codes.
SUCCESSFUL = 0
INVALID_GOAL = -1
INVALID_JOINTS = -2
OLD_HEADER_TIMESTAMP = -3
PATH_TOLERANCE_VIOLATED = -4
GOAL_TOLERANCE_VIOLATED = -5
ERROR_CODE_NAMES = {
    SUCCESSFUL: "SUCCESSFUL",
    INVALID_GOAL: "INVALID_GOAL",
    INVALID_JOINTS: "INVALID_JOINTS",
    OLD_HEADER_TIMESTAMP: "OLD_HEADER_TIMESTAMP",
    PATH_TOLERANCE_VIOLATED: "PATH_TOLERANCE_VIOLATED",
    GOAL_TOLERANCE_VIOLATED: "GOAL_TOLERANCE_VIOLATED",
}

LINEAR, CUBIC, QUINTIC, HOLD = "linear", "cubic", "quintic", "hold"
#: The control period (s): a bridge must start at least one ahead.
CHECK_PERIOD = 1e-3
#: Durations a stop tries, each 10 % longer: from the first that can keep the jerk (at least
#: |v|/ddq_max) to ~1.1^120 = 9e4 times that.
STOP_SEARCH_STEPS = 120
#: Relative slack of the limit checks (floating point only).
_REL_EPS = 1e-9
#: Longest trajectory accepted (s from now); a bound on the validation's work.
MAX_DURATION = 3600.0


class TrajectoryError(ValueError):
    """A trajectory refused; ``code`` is control_msgs' FollowJointTrajectoryResult error code."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


# ---------------------------------------------------------------------------------------------
# Segments
# ---------------------------------------------------------------------------------------------

_K1 = np.arange(1, 6, dtype=float)  # derivative factors
_K2 = np.array([2.0, 6.0, 12.0, 20.0])


class Segment:
    """One polynomial piece: ``p(t) = sum_k c[k] (t - t0)^k`` per joint for t in [t0, t1].

    ``coeffs`` is (6, n); t outside [t0, t1] is clamped (a hold has t1 = inf).
    """

    __slots__ = ("t0", "t1", "kind", "c", "dc", "ddc", "_pw")

    def __init__(self, t0: float, t1: float, coeffs: np.ndarray, kind: str):
        self.t0 = float(t0)
        self.t1 = float(t1)
        self.kind = kind
        self.c = read_only(coeffs)
        self.dc = read_only(coeffs[1:] * _K1[:, None])
        self.ddc = read_only(coeffs[2:] * _K2[:, None])
        self._pw = np.ones(6)

    @property
    def duration(self) -> float:
        return self.t1 - self.t0

    def sample_into(self, t: float, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        """Position, velocity, acceleration at ``t`` into preallocated arrays (the 1 kHz path)."""
        tau = t - self.t0
        if tau < 0.0:
            tau = 0.0
        elif tau > self.t1 - self.t0:
            tau = self.t1 - self.t0
        pw = self._pw
        pw[1] = tau
        pw[2] = tau * tau
        pw[3] = pw[2] * tau
        pw[4] = pw[3] * tau
        pw[5] = pw[4] * tau
        np.dot(pw, self.c, out=p)
        np.dot(pw[:5], self.dc, out=v)
        np.dot(pw[:4], self.ddc, out=a)

    def sample(self, t: float) -> tuple:
        n = self.c.shape[1]
        p, v, a = np.empty(n), np.empty(n), np.empty(n)
        self.sample_into(t, p, v, a)
        return p, v, a

    def sample_many(self, taus: np.ndarray) -> tuple:
        """(p, v, a), each (len(taus), n), at offsets ``taus`` from t0 (not clamped)."""
        pw = taus[:, None] ** np.arange(6)[None, :]
        return pw @ self.c, pw[:, :5] @ self.dc, pw[:, :4] @ self.ddc


def _bernstein_matrix(k: int) -> np.ndarray:
    """B with ``b = B @ q``: the Bernstein coefficients on [0, 1] of the polynomial of degree
    k - 1 whose power coefficients are q (b_i = sum_(j <= i) C(i, j) / C(k - 1, j) q_j)."""
    n = k - 1
    return np.array([[math.comb(i, j) / math.comb(n, j) if j <= i else 0.0 for j in range(k)] for i in range(k)])


#: By number of coefficients: a segment's positions (6), velocities (5) and accelerations (4).
_BERNSTEIN = {k: _bernstein_matrix(k) for k in (4, 5, 6)}


def _stationary_taus(seg: Segment, bounds: tuple) -> np.ndarray:
    """The segment's ends and the offsets inside it where each quantity may reach past its bounds.

    ``bounds``: ``(lo, hi)`` pairs for the position, velocity and acceleration in that order (as
    many as are checked; None skips one).  A quantity is stationary where its derivative has a
    root; only the joints whose Bernstein hull reaches past the bounds are solved for (for the
    others the hull proves them inside), so the quantities sampled at these offsets reach their
    maximum past the bounds wherever they have one."""
    T = seg.duration
    derivatives = (seg.dc, seg.ddc, seg.ddc[1:] * _K1[:3, None])
    polys = []
    for P, dP, b in zip((seg.c, seg.dc, seg.ddc), derivatives, bounds):
        if b is not None:
            h_lo, h_hi = _hull(P, T)
            polys.append(dP[:, (h_lo < b[0]) | (h_hi > b[1])])
    return np.concatenate(([0.0, T], _roots_inside(polys, T)))


def _hull(P: np.ndarray, T: float) -> tuple:
    """(lower, upper), per column, bounds of the polynomial ``sum_k P[k] tau^k`` over [0, T] (P
    has 4 to 6 rows): its Bernstein coefficients on the interval, whose hull holds the curve
    (equal at the ends)."""
    k = P.shape[0]
    b = _BERNSTEIN[k] @ (P * (T ** np.arange(k))[:, None])
    return b.min(axis=0), b.max(axis=0)


def _roots_inside(polys, T: float) -> np.ndarray:
    """The real roots in (0, T) of the polynomials ``sum_k P[k] tau^k`` given as the columns of
    each (k+1, n) array in ``polys``, all together, sorted.

    Each is solved in ``s = tau / T`` (coefficients P[k] T^k): a leading coefficient below 1e-12
    of the polynomial's largest counts as zero (the degree drops); each is raised to the largest
    degree by factors (s - 2), whose root is outside (0, 1), so that one batch of companion
    matrices' eigenvalues solves them all.  Eigenvalues within 1e-6 of the real axis and near
    [0, 1] are taken (an extra candidate is only one more point of the curve to look at) and polished by Newton
    steps on the polynomial itself: a leading coefficient just above the cut puts the companion
    matrix's small root off by up to eps / lead (1e-5 for 1e-11).
    """
    width = max(P.shape[0] for P in polys)
    Q = np.zeros((sum(P.shape[1] for P in polys), width))
    i = 0
    for P in polys:
        k, n = P.shape
        Q[i:i + n, :k] = (P * (T ** np.arange(k))[:, None]).T
        i += n
    if i == 0:
        return np.empty(0)
    significant = np.abs(Q) > 1e-12 * np.max(np.abs(Q), axis=1)[:, None]
    degree = width - 1 - np.argmax(significant[:, ::-1], axis=1)
    keep = significant.any(axis=1) & (degree > 0)
    Q, degree = Q[keep], degree[keep]
    if Q.shape[0] == 0:
        return np.empty(0)
    Q[np.arange(width)[None, :] > degree[:, None]] = 0.0  # the negligible leading coefficients dropped
    own = Q
    D = int(degree.max())
    Q = Q[:, :D + 1] / Q[np.arange(Q.shape[0]), degree][:, None]  # monic
    for d in range(int(degree.min()), D):
        low = degree == d
        Q[low, 1:d + 2] = Q[low, :d + 1] - 2.0 * Q[low, 1:d + 2]  # times (s - 2): degree d + 1
        Q[low, 0] *= -2.0
        degree[low] = d + 1
    companion = np.zeros((Q.shape[0], D, D))
    companion[:, 1:, :-1] = np.eye(D - 1)
    companion[:, :, -1] = -Q[:, :D]
    z = np.linalg.eigvals(companion)
    real = (np.abs(z.imag) <= 1e-6) & (z.real > -0.25) & (z.real < 1.25)  # the (s - 2) factors' roots left out
    s = _polish(own[np.nonzero(real)[0]], z.real[real])  # each candidate on its own polynomial
    return np.sort(s[(s > 0.0) & (s < 1.0)]) * T


def _polish(C: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Three Newton steps on row r's polynomial ``sum_k C[r, k] s^k`` from s[r], each kept only where
    it lowers |p| (where p' is 0 no step is taken).  From an eigenvalue within 1e-5 of its root three
    are plenty: Newton squares the error."""
    dC = C[:, 1:] * np.arange(1, C.shape[1])
    f = _polyval_rows(C, s)
    for _ in range(3):
        slope = _polyval_rows(dC, s)
        step = np.divide(f, slope, out=np.zeros_like(f), where=slope != 0.0)
        s_new = s - step
        f_new = _polyval_rows(C, s_new)
        better = np.abs(f_new) < np.abs(f)
        s, f = np.where(better, s_new, s), np.where(better, f_new, f)
    return s


def _polyval_rows(C: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Row r's polynomial ``sum_k C[r, k] s^k`` at s[r] (Horner)."""
    out = np.zeros_like(s)
    for k in range(C.shape[1] - 1, -1, -1):
        out = out * s + C[:, k]
    return out


def make_segment(t0: float, start: tuple, t1: float, end: tuple, kind: str) -> Segment:
    """The segment from ``start = (p, v, a)`` at t0 to ``end`` at t1 (t1 > t0), of ``kind``
    (LINEAR ignores velocities and accelerations, CUBIC ignores accelerations)."""
    T = t1 - t0
    if not T > 0.0:
        raise ValueError(f"segment duration must be > 0, got {T!r}")
    p0, v0, a0 = (np.asarray(x, dtype=float) for x in start)
    p1, v1, a1 = (np.asarray(x, dtype=float) for x in end)
    c = np.zeros((6, p0.size))
    c[0] = p0
    dp = p1 - p0
    if kind == LINEAR:
        c[1] = dp / T
    elif kind == CUBIC:
        c[1] = v0
        c[2] = (3.0 * dp - (2.0 * v0 + v1) * T) / T**2
        c[3] = (-2.0 * dp + (v0 + v1) * T) / T**3
    elif kind == QUINTIC:
        c[1] = v0
        c[2] = 0.5 * a0
        c[3] = (20.0 * dp - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T**2) / (2.0 * T**3)
        c[4] = (-30.0 * dp + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T**2) / (2.0 * T**4)
        c[5] = (12.0 * dp - 6.0 * (v1 + v0) * T + (a1 - a0) * T**2) / (2.0 * T**5)
    else:
        raise ValueError(f"unknown segment kind {kind!r}")
    return Segment(t0, t1, c, kind)


def hold_segment(t0: float, position) -> Segment:
    """Stay at ``position``, at rest, from t0 on."""
    p = np.asarray(position, dtype=float)
    c = np.zeros((6, p.size))
    c[0] = p
    return Segment(t0, math.inf, c, HOLD)


# ---------------------------------------------------------------------------------------------
# Trajectories
# ---------------------------------------------------------------------------------------------


class Trajectory:
    """Segments sorted by start time; segment i is in force on [t0_i, t0_(i+1)).  Before the
    first segment the first one's start state holds.  Immutable once built (the loop keeps a
    private cursor for its monotonic sampling).

    ``goal_start`` / ``goal_end``: the part that belongs to the goal (bridge start, last
    waypoint), for the path and goal checks; ``final``: the last waypoint's position.
    """

    def __init__(self, segments: Sequence[Segment], goal_start: Optional[float] = None,
                 goal_end: Optional[float] = None, final: Optional[np.ndarray] = None, bridge: Optional[tuple] = None):
        if not segments:
            raise ValueError("a trajectory needs at least one segment")
        self.segments = tuple(segments)
        self._starts = [s.t0 for s in self.segments]
        if any(b < a for a, b in zip(self._starts, self._starts[1:])):
            raise ValueError("segments must be sorted by start time")
        self.goal_start = goal_start
        self.goal_end = goal_end
        last = self.segments[-1]
        self.end_time = last.t0 if last.kind == HOLD else last.t1
        self.final = read_only(final) if final is not None else None
        #: (index of the bridge segment, its kind, the first waypoint's (p, v, a), its time, its number)
        self.bridge = bridge
        self._cursor = 0

    @property
    def n(self) -> int:
        return self.segments[0].c.shape[1]

    def segment_at(self, t: float) -> int:
        return max(0, bisect.bisect_right(self._starts, t) - 1)

    def state_at(self, t: float) -> tuple:
        """(p, v, a) copies at ``t``; any thread."""
        return self.segments[self.segment_at(t)].sample(t)

    def sample_into(self, t: float, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        """The loop's sampling: advances a cursor (times mostly increase), no allocation."""
        segs, starts, i = self.segments, self._starts, self._cursor
        if t < starts[i]:
            i = self.segment_at(t)
        else:
            last = len(segs) - 1
            while i < last and t >= starts[i + 1]:
                i += 1
        self._cursor = i
        segs[i].sample_into(t, p, v, a)

    def is_hold(self) -> bool:
        return len(self.segments) == 1 and self.segments[0].kind == HOLD


def hold_trajectory(t: float, position) -> Trajectory:
    return Trajectory([hold_segment(t, position)])


def stop_trajectory(t: float, state: tuple, limits: JointLimits = FCI_LIMITS, min_duration: float = 0.0) -> Trajectory:
    """From ``state = (p, v, a)`` at t to rest, smoothly (quintic to p + v T / 2), within ddq_max,
    dddq_max and dq_max (or |v| where it is faster) all along, taking at least ``min_duration``
    (stop_trajectory_duration); then hold.

    The duration is the shortest that keeps those limits, searched upward from |v|/ddq_max (no
    stop is shorter) in steps of 10 %, the steps shorter than the jerk at the ends allows skipped
    unbuilt: the feasible durations form a window (too short brakes too
    hard; too long lets the initial acceleration run on, as the end is p + v T / 2), which starts
    below 2|v|/ddq_max when the joint is accelerating.  Where no duration from ``min_duration``
    on keeps the limits (a long minimum with a hard initial acceleration), the least violating
    one of the search is taken; the search ends once the violation has grown three steps in a
    row (it runs in the control loop when a goal is cancelled).  At rest already (|v|, |a| tiny): hold at p at once.
    """
    p, v, a = (np.asarray(x, dtype=float) for x in state)
    if np.max(np.abs(v)) < 1e-9 and np.max(np.abs(a)) < 1e-9:
        return Trajectory([hold_segment(t, p)], final=p)
    amax = np.asarray(limits.ddq_max, dtype=float)
    vcap = np.maximum(np.asarray(limits.dq_max, dtype=float), np.abs(v))
    jmax = np.asarray(limits.dddq_max, dtype=float)
    T = max(min_duration, float(np.max(np.abs(v) / amax)), 1e-3)
    # No duration under T_j keeps the jerk at the ends (see _stop_worst: T^2 |j| at the ends is at
    # least 6 |a| T and 6 |v|): those steps of the search are skipped without building them.
    # T_j <= max(6 ddq_max, sqrt(6 dq_max dddq_max)) / dddq_max = 47 ms: at most 41 steps from 1 ms
    # (a faster v starts T higher); bounded all the same (a non-finite state is no reason to hang).
    T_j = max(float(np.max(6.0 * np.abs(a) / jmax)), math.sqrt(float(np.max(6.0 * np.abs(v) / jmax))))
    for _ in range(STOP_SEARCH_STEPS):
        if T >= T_j:
            break
        T *= 1.1
    zero = np.zeros_like(p)
    best = None  # (worst ratio to its limit, T, seg, end)
    last, rising = math.inf, 0
    for _ in range(STOP_SEARCH_STEPS):
        end = p + v * (0.5 * T)
        seg = make_segment(t, (p, v, a), t + T, (end, zero, zero), QUINTIC)
        worst = _stop_worst(seg, vcap, amax, jmax)
        if best is None or worst < best[0]:
            best = (worst, T, seg, end)
        if worst <= 1.0:
            break
        # Past the feasible window (or above it from the start) the violation only grows with T:
        # three rises in a row end the search (it runs in the control loop: a cancel's stop).
        rising = rising + 1 if worst > last else 0
        if rising >= 3:
            break
        last = worst
        T *= 1.1
    _, T, seg, end = best
    return Trajectory([seg, hold_segment(t + T, end)], final=end)


def _stop_worst(seg: Segment, vcap: np.ndarray, amax: np.ndarray, jmax: np.ndarray) -> float:
    """The largest of |v| / vcap, |a| / amax and |jerk| / jmax over the whole stop segment,
    exactly where it is above 1 (at most 1 otherwise): |v| and |a| at the ends and where each is
    stationary (for the joints whose hull passes the limit), the jerk at the ends.

    The jerk of a stop (from v0, a0 to rest at p + v0 T / 2) is, per joint, in s = tau / T and with
    A = a0 T: T^2 j(s) = -6 v0 - 9 A + (12 v0 + 36 A) s - 30 A s^2.  Its vertex is inside (0, 1)
    only for x = v0 / A in (-3, 2), where its value over A, 1.2 x^2 + 1.2 x + 1.8, is below
    max(|6 x + 9|, |6 x - 3|), the ends': the ends bound the jerk.  A jerk bound everywhere bounds
    every third difference of positions sampled at any period (what the robot checks)."""
    taus = _stationary_taus(seg, (None, (-vcap, vcap), (-amax, amax)))  # exact wherever above 1
    _, vs, acc = seg.sample_many(taus)
    js = (taus[:, None] ** np.arange(3)[None, :]) @ (seg.ddc[1:] * _K1[:3, None])
    return max(float(np.max(np.abs(acc) / amax)), float(np.max(np.abs(vs) / vcap)), float(np.max(np.abs(js) / jmax)))


# ---------------------------------------------------------------------------------------------
# Parsing and validation
# ---------------------------------------------------------------------------------------------


def _seconds(duration_or_time) -> float:
    """A genpy Time / Duration (or a number) in seconds."""
    to_sec = getattr(duration_or_time, "to_sec", None)
    return float(to_sec()) if callable(to_sec) else float(duration_or_time)


@dataclass(frozen=True)
class Waypoints:
    """A parsed JointTrajectory in the controller's joint order.

    ``stamp``: header stamp in s (0: start now).  ``times``: time_from_start (m,).
    ``positions``/``velocities``/``accelerations``: (m, n); absent values are zeros and
    ``has_vel``/``has_acc`` (m,) say which points gave them.
    """

    stamp: float
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    has_vel: np.ndarray
    has_acc: np.ndarray

    @property
    def empty(self) -> bool:
        return self.times.size == 0

    def kind_to(self, i: int, start_full: bool = False) -> str:
        """Interpolation of the segment ending at point i (from point i-1, or from the running
        trajectory's full state when ``start_full``)."""
        vel = bool(self.has_vel[i]) and (start_full or bool(self.has_vel[i - 1]))
        acc = vel and bool(self.has_acc[i]) and (start_full or bool(self.has_acc[i - 1]))
        return QUINTIC if acc else (CUBIC if vel else LINEAR)


def match_joints(names, joints: Sequence[str]) -> list:
    """Permutation ``perm`` with ``names[perm[k]] == joints[k]``; INVALID_JOINTS unless the
    names are exactly the controller's joints (any order, each once)."""
    names = list(names)
    if not all(isinstance(x, str) for x in names):
        raise TrajectoryError(INVALID_JOINTS, f"joint_names must be strings, got {names!r}")
    dup = sorted({x for x in names if names.count(x) > 1})
    unknown = [x for x in names if x not in joints]
    missing = [j for j in joints if j not in names]
    if dup or unknown or missing:
        parts = []
        if missing:
            parts.append(f"missing {missing}")
        if unknown:
            parts.append(f"unknown {unknown}")
        if dup:
            parts.append(f"repeated {dup}")
        raise TrajectoryError(
            INVALID_JOINTS,
            f"Joints on incoming goal don't match the controller joints: {', '.join(parts)} "
            f"(the controller's joints: {list(joints)})")
    return [names.index(j) for j in joints]


def parse_trajectory(msg, joints: Sequence[str], limits: JointLimits = FCI_LIMITS) -> Waypoints:
    """A trajectory_msgs/JointTrajectory (or anything with the same fields) -> :class:`Waypoints`.

    Checks joint names, sizes, finiteness, times (>= 0, strictly increasing), and each waypoint
    against the FCI limits (q in [q_min, q_max], |dq| <= dq_max, |ddq| <= ddq_max).  An empty
    ``points`` list is valid (it means: stop and hold) whatever the joint names.
    """
    n = len(joints)
    points = list(getattr(msg, "points", None) or [])
    stamp = _seconds(msg.header.stamp) if getattr(msg, "header", None) is not None else 0.0
    if not math.isfinite(stamp) or stamp < 0.0:
        raise TrajectoryError(INVALID_GOAL, f"header.stamp must be >= 0 and finite, got {stamp!r}")
    if not points:
        z = np.zeros((0, n))
        return Waypoints(stamp, np.zeros(0), z, z, z, np.zeros(0, bool), np.zeros(0, bool))
    perm = match_joints(getattr(msg, "joint_names", []), joints)
    m = len(points)
    times = np.empty(m)
    pos, vel, acc = np.zeros((m, n)), np.zeros((m, n)), np.zeros((m, n))
    has_vel, has_acc = np.zeros(m, bool), np.zeros(m, bool)
    for i, pt in enumerate(points):
        times[i] = t = _seconds(pt.time_from_start)
        if not math.isfinite(t) or t < 0.0:
            raise TrajectoryError(INVALID_GOAL, f"point {i}: time_from_start must be >= 0, got {t!r} s")
        for label, values, out, flag in (("positions", pt.positions, pos, None),
                                          ("velocities", pt.velocities, vel, has_vel),
                                          ("accelerations", pt.accelerations, acc, has_acc)):
            values = list(values or ())
            if not values and flag is not None:
                continue
            if len(values) != n:
                raise TrajectoryError(
                    INVALID_GOAL,
                    f"point {i}: {len(values)} {label} for {n} joints"
                    + ("" if flag is None else " (give one per joint, or none)"))
            if not all(isinstance(x, numbers.Real) and not isinstance(x, bool) for x in values):
                raise TrajectoryError(INVALID_GOAL, f"point {i}: {label} must be numbers, got {values!r}")
            arr = np.asarray(values, dtype=float)[perm]
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                k = int(bad[0])
                raise TrajectoryError(
                    INVALID_GOAL, f"point {i}: {label} of {joints[k]} is {float(arr[k])!r}, not a finite number")
            out[i] = arr
            if flag is not None:
                flag[i] = True
        if has_acc[i] and not has_vel[i]:
            raise TrajectoryError(INVALID_GOAL, f"point {i}: accelerations given without velocities")
    if m > 1:
        d = np.diff(times)
        bad = np.flatnonzero(d <= 0.0)
        if bad.size:
            k = int(bad[0]) + 1
            raise TrajectoryError(
                INVALID_GOAL,
                "Trajectory message contains waypoints that are not strictly increasing in time: "
                f"point {k} at {times[k]:g} s is not after point {k - 1} at {times[k - 1]:g} s")
    wp = Waypoints(stamp, read_only(times), read_only(pos), read_only(vel), read_only(acc),
                   has_vel, has_acc)
    _check_waypoints(wp, joints, limits)
    return wp


def _check_waypoints(wp: Waypoints, joints, limits: JointLimits) -> None:
    lo, hi = np.asarray(limits.q_min), np.asarray(limits.q_max)
    for i in range(wp.times.size):
        q = wp.positions[i]
        out = np.flatnonzero((q < lo) | (q > hi))
        if out.size:
            k = int(out[0])
            raise TrajectoryError(
                INVALID_GOAL,
                f"point {i}: {joints[k]} position {q[k]:.6g} rad is outside the FCI limits "
                f"[{lo[k]:.4f}, {hi[k]:.4f}] rad")
        if wp.has_vel[i]:
            v = np.abs(wp.velocities[i])
            out = np.flatnonzero(v > np.asarray(limits.dq_max) * (1 + _REL_EPS))
            if out.size:
                k = int(out[0])
                raise TrajectoryError(
                    INVALID_GOAL,
                    f"point {i}: {joints[k]} velocity {wp.velocities[i][k]:.6g} rad/s is beyond dq_max "
                    f"{limits.dq_max[k]:g} rad/s")
        if wp.has_acc[i]:
            a = np.abs(wp.accelerations[i])
            out = np.flatnonzero(a > np.asarray(limits.ddq_max) * (1 + _REL_EPS))
            if out.size:
                k = int(out[0])
                raise TrajectoryError(
                    INVALID_GOAL,
                    f"point {i}: {joints[k]} acceleration {wp.accelerations[i][k]:.6g} rad/s^2 is beyond ddq_max "
                    f"{limits.ddq_max[k]:g} rad/s^2")


@dataclass(frozen=True)
class Built:
    """The result of :func:`build_trajectory`: the trajectory and the warnings to log."""

    trajectory: Trajectory
    warnings: tuple


def build_trajectory(wp: Waypoints, base: Trajectory, now: float, joints: Sequence[str],
                     limits: JointLimits = FCI_LIMITS) -> Built:
    """Splice the waypoints onto ``base`` (the running trajectory) and validate the result.

    ``now``: the time of the next control cycle.  Raises :class:`TrajectoryError`.
    """
    if wp.empty:
        raise ValueError("an empty trajectory is a stop: use stop_trajectory")
    start = wp.stamp if wp.stamp > 0.0 else now
    t_b = max(start, now)
    abs_times = start + np.asarray(wp.times)
    if abs_times[-1] - now > MAX_DURATION:
        raise TrajectoryError(INVALID_GOAL, f"the trajectory ends {abs_times[-1] - now:.1f} s from now; "
                                            f"at most {MAX_DURATION:g} s are accepted")
    keep = np.flatnonzero(abs_times > t_b + 1e-9)
    m = abs_times.size
    warnings = []
    if keep.size == 0:
        raise TrajectoryError(
            OLD_HEADER_TIMESTAMP,
            f"Dropping all {m} trajectory point(s), as they occur before the current time. "
            f"Last point is {t_b - abs_times[-1]:.3f}s in the past.")
    first = int(keep[0])
    if first > 0:
        warnings.append(
            f"Dropping first {first} trajectory point(s) out of {m}, as they occur before the current time. "
            f"First valid point will be reached in {abs_times[first] - now:.3f}s.")
    # The running trajectory, from now until the new one takes over.
    segs = [s for s in base.segments[base.segment_at(now):] if s.t0 < t_b]
    if not segs:
        segs = [base.segments[base.segment_at(now)]]
    state_b = base.state_at(t_b)
    new = []
    prev_t, prev = t_b, state_b
    first_end = (wp.positions[first], wp.velocities[first], wp.accelerations[first])
    bridge = (len(segs), wp.kind_to(first, start_full=True), first_end, float(abs_times[first]), first)
    for i in range(first, m):
        end = (wp.positions[i], wp.velocities[i], wp.accelerations[i])
        kind = wp.kind_to(i, start_full=(i == first))
        new.append(make_segment(prev_t, prev, float(abs_times[i]), end, kind))
        prev_t, prev = float(abs_times[i]), end
    final = wp.positions[m - 1]
    goal_end = float(abs_times[-1])
    last_kind = new[-1].kind
    moving_end = last_kind != LINEAR and (np.any(wp.velocities[m - 1] != 0.0) or
                                          (last_kind == QUINTIC and np.any(wp.accelerations[m - 1] != 0.0)))
    if moving_end:
        a_end = wp.accelerations[m - 1] if last_kind == QUINTIC else np.zeros(len(joints))
        tail = stop_trajectory(goal_end, (final, wp.velocities[m - 1], a_end), limits)
        new.extend(tail.segments)
    else:
        new.append(hold_segment(goal_end, final))
    _check_motion(new, joints, limits, t_b, lambda k: _where(k, first, m))
    traj = Trajectory(segs + new, goal_start=t_b, goal_end=goal_end, final=final, bridge=bridge)
    return Built(traj, tuple(warnings))


def rebridge(traj: Trajectory, current: Trajectory, t: float, joints: Sequence[str],
             limits: JointLimits = FCI_LIMITS) -> Trajectory:
    """``traj`` (from :func:`build_trajectory`) started from ``current``'s state at ``t`` instead.

    The loop takes a new trajectory some time after it was built: when the trajectory it was
    spliced onto is no longer the running one, or its bridge should already have started, the
    bridge is rebuilt from the running trajectory at the cycle that takes it, and checked, so the
    desired state stays continuous.  TrajectoryError if the first waypoint is no longer ahead
    or the new bridge breaks a limit.
    """
    index, kind, end, t_end, first = traj.bridge
    if t_end - t < CHECK_PERIOD:
        raise TrajectoryError(
            OLD_HEADER_TIMESTAMP,
            f"the trajectory reached the controller too late: its first point was due {t - t_end:.3f}s ago "
            f"or is less than one cycle ahead")
    seg = make_segment(t, current.state_at(t), t_end, end, kind)
    _check_motion([seg], joints, limits, t, lambda k: _where(k, first, first + 1))
    rest = traj.segments[index + 1:]
    return Trajectory([seg, *rest], goal_start=t, goal_end=traj.goal_end, final=traj.final,
                      bridge=(0, kind, end, t_end, first))


def _check_motion(segments, joints, limits: JointLimits, t_b: float, where) -> None:
    """The new part, everywhere: inside the q limits, |v| <= dq_max, |a| <= ddq_max.

    Exact for the polynomials: each quantity is checked at the segment's ends and wherever it is
    stationary inside (the real roots of its derivative), for the joints whose Bernstein hull
    over the segment reaches past the limit (the others cannot).  So a segment shorter than a
    control period is checked as well as a long one.  A refusal names the worst value of the
    first segment (in time) that breaks a limit, and when it would be needed.
    """
    lo, hi = np.asarray(limits.q_min), np.asarray(limits.q_max)
    vmax = np.asarray(limits.dq_max) * (1 + _REL_EPS)
    amax = np.asarray(limits.ddq_max) * (1 + _REL_EPS)
    span = 1e-9 * (1.0 + np.maximum(np.abs(lo), np.abs(hi)))
    for k, seg in enumerate(segments):
        if seg.kind == HOLD:
            continue
        label = where(k)
        bounds = [(lo - span, hi + span), (-vmax, vmax)]
        if seg.kind != LINEAR:
            bounds.append((-amax, amax))
        taus = _stationary_taus(seg, tuple(bounds))
        p, v, a = seg.sample_many(taus)
        beyond = np.maximum(lo - span - p, p - hi - span)
        if np.max(beyond) > 0.0:
            r, j = np.unravel_index(np.argmax(beyond), beyond.shape)
            raise TrajectoryError(
                INVALID_GOAL,
                f"{joints[j]} would reach {p[r, j]:.6g} rad at {seg.t0 + taus[r] - t_b:.3f} s {label}, outside the FCI "
                f"limits [{lo[j]:.4f}, {hi[j]:.4f}] rad")
        ratio = np.abs(v) / vmax
        if np.max(ratio) > 1.0:
            r, j = np.unravel_index(np.argmax(ratio), ratio.shape)
            raise TrajectoryError(
                INVALID_GOAL,
                f"{joints[j]} would need {abs(v[r, j]):.4g} rad/s at {seg.t0 + taus[r] - t_b:.3f} s {label}, more than "
                f"dq_max {limits.dq_max[j]:g} rad/s")
        if seg.kind != LINEAR:
            ratio = np.abs(a) / amax
            if np.max(ratio) > 1.0:
                r, j = np.unravel_index(np.argmax(ratio), ratio.shape)
                raise TrajectoryError(
                    INVALID_GOAL,
                    f"{joints[j]} would need {abs(a[r, j]):.4g} rad/s^2 at {seg.t0 + taus[r] - t_b:.3f} s "
                    f"{label}, more than ddq_max {limits.ddq_max[j]:g} rad/s^2")


def _where(k: int, first: int, m: int) -> str:
    """Which part of the trajectory segment k of the new part is (points as numbered in the message)."""
    if k == 0:
        return f"(from the current state to point {first})"
    i = first + k
    if i < m:
        return f"(from point {i - 1} to point {i})"
    return "(braking to rest after the last point)"


# ---------------------------------------------------------------------------------------------
# Tolerances
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Tolerances:
    """Per-joint tolerances (0: not checked), as joint_trajectory_controller keeps them.

    Path (during the goal): position, velocity, acceleration; goal (at its end): position,
    velocity (default: stopped_velocity_tolerance), acceleration; ``goal_time``: how long
    after the last waypoint's time the goal tolerances may still be met.
    """

    path_position: np.ndarray
    path_velocity: np.ndarray
    path_acceleration: np.ndarray
    goal_position: np.ndarray
    goal_velocity: np.ndarray
    goal_acceleration: np.ndarray
    goal_time: float

    @staticmethod
    def default(n: int, goal_time: float = 0.0, stopped_velocity: float = 0.01) -> Tolerances:
        z = read_only(np.zeros(n))
        return Tolerances(z, z, z, z, read_only(np.full(n, stopped_velocity)), z, float(goal_time))


def _override(old: float, new: float) -> float:
    """control_msgs' rule: > 0 replaces, < 0 switches the check off, 0 keeps the default."""
    if new > 0.0:
        return new
    if new < 0.0:
        return 0.0
    return old


def goal_tolerances(default: Tolerances, path_tolerance, goal_tolerance, goal_time_tolerance,
                    joints: Sequence[str]) -> Tolerances:
    """The goal's tolerances: ``default`` with the message's JointTolerance lists and
    goal_time_tolerance applied; INVALID_GOAL for an unknown joint or a non-finite value."""
    arrays = {name: np.array(getattr(default, name), dtype=float) for name in (
        "path_position", "path_velocity", "path_acceleration", "goal_position", "goal_velocity", "goal_acceleration")}
    for kind, items in (("path", path_tolerance), ("goal", goal_tolerance)):
        for tol in items or ():
            name = getattr(tol, "name", None)
            if name not in joints:
                raise TrajectoryError(INVALID_GOAL, f"{kind}_tolerance names joint {name!r}, not one of {list(joints)}")
            k = list(joints).index(name)
            for field in ("position", "velocity", "acceleration"):
                x = float(getattr(tol, field))
                if not math.isfinite(x):
                    raise TrajectoryError(INVALID_GOAL, f"{kind}_tolerance of {name}: {field} is {x!r}")
                arr = arrays[f"{kind}_{field}"]
                arr[k] = _override(arr[k], x)
    gt = _seconds(goal_time_tolerance) if goal_time_tolerance is not None else 0.0
    if not math.isfinite(gt):
        raise TrajectoryError(INVALID_GOAL, f"goal_time_tolerance is {gt!r}")
    return Tolerances(**{k: read_only(v) for k, v in arrays.items()}, goal_time=_override(default.goal_time, gt))


def path_violation(tol: Tolerances, q_d, dq_d, q, dq) -> Optional[tuple]:
    """(joint index, "position"/"velocity", error, tolerance) of the first path tolerance
    broken, or None.  Acceleration tolerances are not checked (no measured acceleration)."""
    for what, err, lim in (("position", q_d - q, tol.path_position), ("velocity", dq_d - dq, tol.path_velocity)):
        bad = (lim > 0.0) & (np.abs(err) > lim)
        if bad.any():
            k = int(np.argmax(bad))
            return k, what, float(err[k]), float(lim[k])
    return None


def goal_violation(tol: Tolerances, final, q, dq) -> Optional[tuple]:
    """(joint index, what, error, tolerance) of the first goal tolerance not met at the end
    (position against the last waypoint, velocity against rest), or None when all are met."""
    for what, err, lim in (("position", final - q, tol.goal_position), ("velocity", -dq, tol.goal_velocity)):
        bad = (lim > 0.0) & (np.abs(err) > lim)
        if bad.any():
            k = int(np.argmax(bad))
            return k, what, float(err[k]), float(lim[k])
    return None


# ---------------------------------------------------------------------------------------------
# PID (control_toolbox::Pid as the effort trajectory controller uses it)
# ---------------------------------------------------------------------------------------------


class JointPid:
    """Per-joint PID: ``p e + clamp(i * integral(e), -i_clamp, i_clamp) + d de``.

    ``de`` is given (the velocity error), as joint_trajectory_controller passes it.  As in
    control_toolbox, the integral term is clamped to [-i_clamp, i_clamp], so with i_clamp = 0
    (the default) there is no integral action whatever i is.
    """

    def __init__(self, p, i, d, i_clamp):
        self.p = read_only(p)
        self.i = read_only(i)
        self.d = read_only(d)
        self.i_clamp = read_only(i_clamp)
        self._integral = np.zeros(self.p.size)
        self._out = np.zeros(self.p.size)

    def reset(self) -> None:
        self._integral[:] = 0.0

    def compute(self, e: np.ndarray, de: np.ndarray, dt: float) -> np.ndarray:
        """The command (a view into a buffer reused every call)."""
        if dt > 0.0:
            self._integral += e * dt
        i_term = np.clip(self.i * self._integral, -self.i_clamp, self.i_clamp)
        np.multiply(self.p, e, out=self._out)
        self._out += i_term
        self._out += self.d * de
        return self._out
