"""Motion math of the controllers: plain classes, state in, command out (no ROS, no pybullet).

Each class keeps the *commanded* state and is advanced by ``step(period)``; tests drive them
directly on an ideal plant.  Units: rad, rad/s, rad/s^2, s.

* :class:`CosineMotion` - franka_example_controllers' joint position example (§19).
* :class:`ConstantVelocityStepper` - the paper's constant velocity model (§11-12), faithful.
* :class:`TrapezoidProfile` - the trapezoid velocity model (§25-26), corrected: exact,
  analytic, per joint or synchronised.
* :class:`VelocityRamp` - velocity for a duration (§32), ramped, braked before the limits.
* :class:`JerkLimitedGenerator` - time-optimal, jerk-limited, synchronised (Ruckig).
"""

from __future__ import annotations

import atexit
import math
import weakref
from collections.abc import Sequence
from typing import Optional

import numpy as np

from ..panda.limits import FCI_LIMITS, NUM_JOINTS, JointLimits, read_only

#: The FCI's control period (s).
NOMINAL_PERIOD = 1e-3


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _joint_indices(joints, n: int) -> list:
    if joints is None:
        return list(range(n))
    idx = [int(j) for j in joints]
    if len(set(idx)) != len(idx) or any(not 0 <= j < n for j in idx):
        raise ValueError(f"joint indices must be distinct and in 0..{n - 1}, got {list(joints)}")
    return idx


def _per_joint(values, count: int, label: str) -> np.ndarray:
    arr = np.array(values, dtype=float).reshape(-1)
    if arr.size == 1 and count != 1:
        arr = np.full(count, float(arr[0]))
    if arr.size != count:
        raise ValueError(f"{label}: expected {count} values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{label} must be finite, got {arr.tolist()}")
    return arr


# ----------------------------------------------------------------------------------------
# §19: the example controller's cosine motion
# ----------------------------------------------------------------------------------------


class CosineMotion:
    """q = q_start + sign * pi/16 * (1 - cos(pi/5 * t)) on joints 4, 5 and 7.

    The paper (§19.2.3) subtracts the offset on joint 4 because its range is all negative
    ([-3.0718, -0.0698]); each moving joint takes its preferred sign (joint 4: -, joints 5, 7:
    +) unless that would leave the limits from ``q_start``, then the other one.  If neither
    fits, ValueError.  Peak offset pi/8 (22.5 deg), period 10 s, peak speed pi^2/80 rad/s.
    """

    JOINTS = (3, 4, 6)
    PREFERRED_SIGNS = (-1.0, 1.0, 1.0)
    AMPLITUDE = math.pi / 16.0
    OMEGA = math.pi / 5.0

    def __init__(self, q_start, limits: JointLimits = FCI_LIMITS):
        self.q_start = _per_joint(q_start, NUM_JOINTS, "start pose")
        self.signs = np.zeros(NUM_JOINTS)
        peak = 2.0 * self.AMPLITUDE
        for j, pref in zip(self.JOINTS, self.PREFERRED_SIGNS):
            for s in (pref, -pref):
                end = self.q_start[j] + s * peak
                if limits.q_min[j] <= end <= limits.q_max[j] and limits.q_min[j] <= self.q_start[j] <= limits.q_max[j]:
                    self.signs[j] = s
                    break
            else:
                raise ValueError(
                    f"panda_joint{j + 1} at {self.q_start[j]:.4f} rad cannot move {peak:.4f} rad either way "
                    f"inside its limits [{limits.q_min[j]}, {limits.q_max[j]}]"
                )
        self.t = 0.0

    @classmethod
    def delta(cls, t: float) -> float:
        return cls.AMPLITUDE * (1.0 - math.cos(cls.OMEGA * t))

    def step(self, period: float) -> np.ndarray:
        self.t += period
        return self.q_start + self.signs * self.delta(self.t)


# ----------------------------------------------------------------------------------------
# §11-12: constant velocity model (faithful)
# ----------------------------------------------------------------------------------------


class ConstantVelocityStepper:
    """The paper's model: each period, every joint whose *measured* distance to its goal is
    at least ``tolerance`` steps its command by ``sign(goal - measured) * speed * period``.

    Faithful on purpose (the step ignores acceleration, so the joint oscillates: §25.1), but
    safe: it starts from the measured position, goals and speeds are checked, a non-finite
    measurement or period never moves the command, and the command is clamped to
    ``[q_min, q_max]``.  If ``speed * period >= 2 * tolerance`` a joint can step over the
    arrival window and limit-cycle around the goal, as the original did.
    """

    def __init__(self, tolerance: float, limits: JointLimits = FCI_LIMITS):
        if not (math.isfinite(tolerance) and tolerance > 0.0):
            raise ValueError(f"tolerance must be > 0, got {tolerance!r}")
        self.tolerance = float(tolerance)
        self.limits = limits
        n = NUM_JOINTS
        self.q_cmd = np.zeros(n)
        self.goal = np.zeros(n)
        self.speed = np.zeros(n)
        self.stepping = np.zeros(n, dtype=bool)

    def reset(self, q_measured) -> None:
        q = _per_joint(q_measured, NUM_JOINTS, "measured position")
        q = np.clip(q, self.limits.q_min, self.limits.q_max)
        self.q_cmd[:] = q
        self.goal[:] = q
        self.speed[:] = 0.0
        self.stepping[:] = False

    def set_goal(self, goal, speed, joints: Optional[Sequence[int]] = None) -> None:
        idx = _joint_indices(joints, NUM_JOINTS)
        g = _per_joint(goal, len(idx), "goal")
        s = _per_joint(speed, len(idx), "speed")
        lo, hi = self.limits.q_min[idx], self.limits.q_max[idx]
        if np.any(g < lo) or np.any(g > hi):
            raise ValueError(f"goal {g.tolist()} outside the limits")
        if np.any(s <= 0.0) or np.any(s > self.limits.dq_max[idx]):
            raise ValueError(f"speed {s.tolist()} not in (0, dq_max]")
        self.goal[idx] = g
        self.speed[idx] = s

    def step(self, q_measured, period: float) -> np.ndarray:
        q = np.asarray(q_measured, dtype=float)
        if not (math.isfinite(period) and period > 0.0):
            self.stepping[:] = False
            return self.q_cmd.copy()
        err = self.goal - q
        ok = np.isfinite(err)
        self.stepping = ok & (np.abs(np.where(ok, err, 0.0)) >= self.tolerance)
        direction = np.sign(np.where(self.stepping, err, 0.0))
        self.q_cmd += direction * self.speed * period
        np.clip(self.q_cmd, self.limits.q_min, self.limits.q_max, out=self.q_cmd)
        return self.q_cmd.copy()

    def arrived(self, q_measured) -> bool:
        """No joint stepping and every measured joint within tolerance of its goal."""
        err = np.abs(self.goal - np.asarray(q_measured, dtype=float))
        return bool(np.all(err < self.tolerance))


# ----------------------------------------------------------------------------------------
# §25-26: trapezoid velocity model, corrected
# ----------------------------------------------------------------------------------------


class Plan1D:
    """Motion of one joint from (q0, v0) to rest at ``goal``: piecewise constant acceleration.

    Segments are stored by start time, position, velocity and acceleration; the last one
    (braking to rest) is evaluated backward from (goal, t_end), so the goal is met exactly and
    never passed.  ``sample(t)`` gives (q, v) at t seconds after the plan's start.
    """

    __slots__ = ("goal", "t_end", "_t", "_q", "_v", "_a", "_t_final", "_a_final", "_s_final")

    def __init__(self, q0: float, v0: float, goal: float, segments: list):
        """``segments``: list of (duration, acceleration), the last one the final brake."""
        self.goal = float(goal)
        self._t, self._q, self._v, self._a = [], [], [], []
        t, q, v = 0.0, float(q0), float(v0)
        for dur, acc in segments[:-1]:
            self._t.append(t)
            self._q.append(q)
            self._v.append(v)
            self._a.append(acc)
            q += v * dur + 0.5 * acc * dur * dur
            v += acc * dur
            t += dur
        # Final brake: from (q, v) to (goal, 0), consistent with the forward state.
        self._t_final = t
        dist = (self.goal - q) * _sign(v)
        if segments and v != 0.0 and dist > 0.0:
            dur = 2.0 * dist / abs(v)
            self._a_final = abs(v) / dur
            self._s_final = _sign(v)
            self.t_end = t + dur
        else:
            self._a_final, self._s_final = 0.0, 0.0
            self.t_end = t

    @property
    def duration(self) -> float:
        return self.t_end

    def max_abs_acceleration(self) -> float:
        return max([abs(a) for a in self._a] + [self._a_final])

    def sample(self, t: float) -> tuple:
        if t >= self.t_end:
            return self.goal, 0.0
        if t >= self._t_final:
            r = self.t_end - t
            return self.goal - self._s_final * 0.5 * self._a_final * r * r, self._s_final * self._a_final * r
        k = len(self._t) - 1
        while k > 0 and self._t[k] > t:
            k -= 1
        dt = t - self._t[k]
        a = self._a[k]
        return self._q[k] + self._v[k] * dt + 0.5 * a * dt * dt, self._v[k] + a * dt


#: Relative slack when deciding whether a joint can still stop before its goal.
_STOP_SLACK = 1e-9


def plan_trapezoid(q0: float, v0: float, goal: float, vmax: float, amax: float) -> Plan1D:
    """Time-optimal plan under |v| <= vmax (after an initial slow-down if |v0| > vmax) and
    |a| <= amax, from (q0, v0) to rest at ``goal``.

    Moving away from the goal, or too fast to stop before it: brake at amax to rest, then a
    rest-to-rest trapezoid back.  Otherwise: speed up (or slow down) to the cruise speed,
    cruise, brake so as to arrive at rest.  Rest to rest over d the duration is
    d/vmax + vmax/amax, or 2*sqrt(d/amax) when d < vmax^2/amax (triangle).
    """
    if not (vmax > 0.0 and amax > 0.0):
        raise ValueError(f"vmax and amax must be > 0, got {vmax!r}, {amax!r}")
    segments = []
    q, v = float(q0), float(v0)
    r = goal - q
    if v != 0.0 and (r * v <= 0.0 or v * v / (2.0 * amax) > abs(r) * (1.0 + _STOP_SLACK)):
        # Brake to rest (past the goal, or away from it), then come back from rest.
        dur = abs(v) / amax
        acc = -_sign(v) * amax
        segments.append((dur, acc))
        q += 0.5 * v * dur
        v = 0.0
        r = goal - q
    if r == 0.0:
        if not segments:
            return Plan1D(q0, v0, goal, [])
        # Braked exactly onto the goal: that brake is the final segment.
        return Plan1D(q0, v0, goal, segments)
    s = _sign(r)
    d = abs(r)
    w = s * v  # >= 0 here: speed toward the goal
    if w > vmax:
        segments.append(((w - vmax) / amax, -s * amax))
        cruise = max(d - w * w / (2.0 * amax), 0.0)
        if cruise > 0.0:
            segments.append((cruise / vmax, 0.0))
    else:
        vp = math.sqrt(amax * d + 0.5 * w * w)
        if vp > vmax:
            segments.append(((vmax - w) / amax, s * amax))
            cruise = max(d - (2.0 * vmax * vmax - w * w) / (2.0 * amax), 0.0)
            if cruise > 0.0:
                segments.append((cruise / vmax, 0.0))
        elif vp > w:
            segments.append(((vp - w) / amax, s * amax))
    segments.append((0.0, -s * amax))  # final brake, solved by Plan1D
    return Plan1D(q0, v0, goal, segments)


def rest_to_rest_duration(distance: float, vmax: float, amax: float) -> float:
    """Closed form: d/v + v/a (trapezoid) or 2*sqrt(d/a) (triangle)."""
    d = abs(distance)
    if d >= vmax * vmax / amax:
        return d / vmax + vmax / amax
    return 2.0 * math.sqrt(d / amax)


def _rest_scale(d: float, vmax: float, amax: float, T: float) -> float:
    """lambda in (0, 1] so that the rest-to-rest duration with (lambda*vmax, lambda*amax) is T."""
    if d <= 0.0 or T <= 0.0:
        return 1.0
    if T > vmax / amax:
        lam = d / (vmax * (T - vmax / amax))
        if d >= lam * vmax * vmax / amax:
            return min(lam, 1.0)
    return min(4.0 * d / (amax * T * T), 1.0)


def _cruise_for_duration(q0: float, v0: float, goal: float, vmax: float, amax: float, T: float) -> float:
    """Cruise speed <= vmax (acceleration kept at amax) so a moving joint's plan lasts T."""
    r = goal - q0
    if r * v0 <= 0.0 or v0 * v0 / (2.0 * amax) > abs(r) * (1.0 + _STOP_SLACK):
        tb = abs(v0) / amax
        q1 = q0 + 0.5 * v0 * tb
        d1, T1 = abs(goal - q1), T - tb
        disc = T1 * T1 - 4.0 * d1 / amax
        vc = 0.5 * amax * (T1 - math.sqrt(max(disc, 0.0)))
    else:
        d, w = abs(r), abs(v0)
        stop = w * w / (2.0 * amax)
        t_at_w = w / amax + (d - stop) / w
        if T >= t_at_w:
            vc = (d - stop) / (T - w / amax) if d > stop and T > w / amax else w
        else:
            b = T + w / amax
            disc = b * b - 4.0 * (d + stop) / amax
            vc = 0.5 * amax * (b - math.sqrt(max(disc, 0.0)))
    return min(max(vc, 1e-12), vmax)


class TrapezoidProfile:
    """Trapezoid velocity profiles for ``n`` joints, driven by the *commanded* state.

    ``set_goal(goal, speed, joints)`` plans each named joint from its current commanded
    (q, v) - a goal mid-motion continues smoothly, a goal behind the joint brakes at a and
    reverses.  ``step(period)`` advances every joint's plan by ``period`` and returns the
    commanded (q, v).  The profile is analytic: the velocity never exceeds the desired speed
    (a joint faster than a new, lower speed slows down at ``a``), the acceleration never
    exceeds ``a``, cruise and stop have no velocity steps, and the last sample lands exactly
    on the goal at rest (the final partial period is part of the analytic brake).

    ``synchronize=True``: the joints of one ``set_goal`` arrive together; each joint at rest
    scales its speed and acceleration by the same factor so its duration matches the slowest;
    a joint already moving keeps its acceleration and lowers its cruise speed.
    """

    def __init__(self, acceleration, synchronize: bool = False, n: int = NUM_JOINTS):
        self.n = n
        self.a = _per_joint(acceleration, n, "acceleration")
        if np.any(self.a <= 0.0):
            raise ValueError(f"acceleration must be > 0, got {self.a.tolist()}")
        self.synchronize = bool(synchronize)
        self.q = np.zeros(n)
        self.v = np.zeros(n)
        self.goal = np.zeros(n)
        self.speed = np.zeros(n)
        self._plans: list = [None] * n
        self._tau = np.zeros(n)

    def reset(self, q) -> None:
        """At rest at ``q`` (goal = q)."""
        self.q[:] = _per_joint(q, self.n, "position")
        self.v[:] = 0.0
        self.goal[:] = self.q
        self._plans = [None] * self.n
        self._tau[:] = 0.0

    def set_goal(self, goal, speed, joints: Optional[Sequence[int]] = None) -> None:
        idx = _joint_indices(joints, self.n)
        g = _per_joint(goal, len(idx), "goal")
        s = _per_joint(speed, len(idx), "speed")
        if np.any(s <= 0.0):
            raise ValueError(f"speed must be > 0, got {s.tolist()}")
        if all(self.goal[j] == gj and self.speed[j] == sj and (self._plans[j] is not None or self.q[j] == gj)
               for j, gj, sj in zip(idx, g, s)):
            return  # the goals being followed, again (a stream of the same goal): the plans stay
        plans = {}
        for j, gj, sj in zip(idx, g, s):
            plans[j] = plan_trapezoid(self.q[j], self.v[j], gj, sj, self.a[j])
        if self.synchronize and len(idx) > 1:
            T = max(p.t_end for p in plans.values())
            for j, gj, sj in zip(idx, g, s):
                p = plans[j]
                if p.t_end <= 0.0 or p.t_end >= T * (1.0 - 1e-12):
                    continue
                q0, v0 = self.q[j], self.v[j]
                if v0 == 0.0:
                    lam = _rest_scale(abs(gj - q0), sj, self.a[j], T)
                    if not lam > 1e-12:  # a negligible distance (underflow): keep its own plan
                        continue
                    cand = plan_trapezoid(q0, 0.0, gj, lam * sj, lam * self.a[j])
                else:
                    vc = _cruise_for_duration(q0, v0, gj, sj, self.a[j], T)
                    cand = plan_trapezoid(q0, v0, gj, vc, self.a[j])
                if abs(cand.t_end - T) < abs(p.t_end - T):
                    plans[j] = cand
        for j, gj, sj in zip(idx, g, s):
            self.goal[j] = gj
            self.speed[j] = sj
            p = plans[j]
            self._plans[j] = p if p.t_end > 0.0 else None
            self._tau[j] = 0.0
            if self._plans[j] is None:
                self.q[j], self.v[j] = gj, 0.0

    def step(self, period: float) -> tuple:
        """Advance by ``period`` (s); returns copies of the commanded (q, v)."""
        dt = period if (math.isfinite(period) and period > 0.0) else 0.0
        for j, p in enumerate(self._plans):
            if p is None:
                continue
            self._tau[j] += dt
            self.q[j], self.v[j] = p.sample(self._tau[j])
            if self._tau[j] >= p.t_end:
                self._plans[j] = None
        return self.q.copy(), self.v.copy()

    @property
    def moving(self) -> np.ndarray:
        return np.array([p is not None for p in self._plans])

    @property
    def done(self) -> bool:
        """Every joint's command is at its goal, at rest."""
        return self._plans.count(None) == len(self._plans)

    def remaining(self) -> np.ndarray:
        """Time (s) each joint's plan still needs."""
        return np.array([0.0 if p is None else max(p.t_end - t, 0.0) for p, t in zip(self._plans, self._tau)])

    def durations(self) -> np.ndarray:
        """Total duration (s) of each joint's current plan (0 when at rest)."""
        return np.array([0.0 if p is None else p.t_end for p in self._plans])


# ----------------------------------------------------------------------------------------
# §32: velocity for a duration, ramped, braked before the position limits
# ----------------------------------------------------------------------------------------


class VelocityRamp:
    """Joint velocity commands with ramps and position-limit braking.

    ``set_command(velocity, duration, joints)`` replaces the running command of the named
    joints: each ramps toward its velocity at ``acceleration`` from the cycle the command
    arrives, holds it, and ramps down to exactly 0 once ``duration`` has elapsed since
    arrival.  So the joint moves for about ``duration + |v|/a`` seconds and travels about
    ``v * duration`` (the ramp-up loss equals the ramp-down gain).

    Limit braking: moving toward a limit, the speed is capped so that after this period the
    joint can still stop, braking at ``acceleration``, before ``limit -/+ margin``:
    v^2/(2a) + v*T <= distance.  The joint stops inside the limits (and parks, velocity
    exactly 0, just before the margin while the command still points at the limit).  If the
    measured position ever needs a harder brake than ``acceleration`` (plant lag), up to
    ``emergency_acceleration`` is used.
    """

    def __init__(
        self,
        acceleration,
        limits: JointLimits = FCI_LIMITS,
        margin: float = 0.03,
        emergency_acceleration=None,
    ):
        n = NUM_JOINTS
        self.a = _per_joint(acceleration, n, "acceleration")
        if np.any(self.a <= 0.0):
            raise ValueError(f"acceleration must be > 0, got {self.a.tolist()}")
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ValueError(f"margin must be >= 0, got {margin!r}")
        self.limits = limits
        self.margin = float(margin)
        emerg = limits.ddq_max * 0.9 if emergency_acceleration is None else emergency_acceleration
        self.a_emergency = np.maximum(_per_joint(emerg, n, "emergency acceleration"), self.a)
        self.t = 0.0
        self.v = np.zeros(n)
        self.target = np.zeros(n)
        self.t_end = np.zeros(n)
        self.limited = np.zeros(n, dtype=bool)
        #: Counts the first limit braking of each joint per command; ``last_brake`` is
        #: (joint, +1 upper / -1 lower) of the latest one (for a log line outside the loop).
        self.brake_notices = 0
        self.last_brake = (0, 0)
        self._announced = np.zeros(n, dtype=bool)

    def reset(self, v0=None) -> None:
        """No command running; the commanded velocity starts at ``v0`` (e.g. the measured
        velocity, so a start during motion ramps down instead of stepping to 0) or 0."""
        self.t = 0.0
        self.v[:] = 0.0
        if v0 is not None:
            v = np.asarray(v0, dtype=float)
            self.v[:] = np.clip(np.where(np.isfinite(v), v, 0.0), -self.limits.dq_max, self.limits.dq_max)
        self.target[:] = 0.0
        self.t_end[:] = 0.0
        self.limited[:] = False
        self._announced[:] = False

    def set_command(self, velocity, duration, joints: Optional[Sequence[int]] = None) -> None:
        idx = _joint_indices(joints, NUM_JOINTS)
        v = _per_joint(velocity, len(idx), "velocity")
        d = _per_joint(duration, len(idx), "duration")
        if np.any(np.abs(v) > self.limits.dq_max[idx]):
            raise ValueError(f"velocity {v.tolist()} exceeds dq_max")
        if np.any(d <= 0.0):
            raise ValueError(f"duration must be > 0, got {d.tolist()}")
        self.target[idx] = v
        self.t_end[idx] = self.t + d
        self._announced[idx] = False

    def allowed_speed(self, distance: float, a: float, period: float) -> float:
        """Largest speed toward a limit ``distance`` away that can still stop in time."""
        if distance <= 0.0:
            return 0.0
        aT = a * period
        return math.sqrt(aT * aT + 2.0 * a * distance) - aT

    def step(self, q_measured, period: float) -> np.ndarray:
        """Velocity command (rad/s) for the coming period."""
        dt = period if (math.isfinite(period) and period > 0.0) else 0.0
        q = np.asarray(q_measured, dtype=float)
        hi_stop = self.limits.q_max - self.margin
        lo_stop = self.limits.q_min + self.margin
        for j in range(NUM_JOINTS):
            want = self.target[j] if self.t < self.t_end[j] else 0.0
            v = self.v[j]
            a, aT = self.a[j], self.a[j] * dt
            if not math.isfinite(q[j]):
                want = 0.0
            # ramp toward the wanted velocity
            if abs(want - v) <= aT:
                new = want
            else:
                new = v + math.copysign(aT, want - v)
            # limit braking
            limited = False
            if math.isfinite(q[j]) and dt > 0.0:
                up = self.allowed_speed(hi_stop[j] - q[j], a, dt)
                down = self.allowed_speed(q[j] - lo_stop[j], a, dt)
                if up < aT and v <= aT:
                    up = 0.0  # park: stoppable within one period
                if down < aT and -v <= aT:
                    down = 0.0
                if new > up:
                    new, limited = up, True
                elif new < -down:
                    new, limited = -down, True
                # never brake harder than the emergency acceleration
                aeT = self.a_emergency[j] * dt
                new = min(max(new, v - aeT), v + aeT)
            self.limited[j] = limited
            if limited and not self._announced[j] and want != 0.0:
                self._announced[j] = True
                self.last_brake = (j, 1 if want > 0.0 else -1)
                self.brake_notices += 1
            self.v[j] = new
        self.t += dt
        return self.v.copy()

    @property
    def stopped(self) -> bool:
        return bool(np.all(self.v == 0.0))


# ----------------------------------------------------------------------------------------
# Beyond the paper: time-optimal, jerk-limited, synchronised (Ruckig)
# ----------------------------------------------------------------------------------------


def fci_safe_limits(limits: JointLimits = FCI_LIMITS, speed_factor: float = 1.0, margin: float = 0.99) -> JointLimits:
    """Limits a generator may use so that the FCI checks never trip.

    libfranka shrinks each limit by 1e-3 and the velocity limit also by 3 lost packets x 1 ms x
    ddq_max; the result is multiplied by ``margin`` (0.99) and by ``speed_factor``.
    """
    if not (math.isfinite(speed_factor) and 0.0 < speed_factor <= 1.0):
        raise ValueError(f"speed_factor must be in (0, 1], got {speed_factor!r}")
    k = margin * speed_factor
    ro = read_only
    return JointLimits(
        q_min=limits.q_min,
        q_max=limits.q_max,
        dq_max=ro((limits.dq_max - 3.0 * NOMINAL_PERIOD * limits.ddq_max - 1e-3) * k),
        ddq_max=ro((limits.ddq_max - 1e-3) * k),
        dddq_max=ro((limits.dddq_max - 1e-3) * k),
        tau_max=limits.tau_max,
        dtau_max=limits.dtau_max,
    )



_LIVE_GENERATORS: weakref.WeakSet = weakref.WeakSet()


@atexit.register
def _release_ruckig() -> None:
    """Free the Ruckig objects of generators still alive at exit (e.g. held by a daemon
    publisher thread), so nanobind does not report them as leaked."""
    for gen in list(_LIVE_GENERATORS):
        gen._otg = gen._inp = gen._out = None


class JerkLimitedGenerator:
    """Online Ruckig: every ``step()`` advances the trajectory by the fixed ``dt``.

    Ruckig's time step is fixed at construction (1 ms, the FCI's packet period); the
    controller calls ``advance(n)`` with the robot's period in whole milliseconds (1 per
    cycle, more after lost packets), so the trajectory is integrated at the 1 ms the FCI sees.
    ``set_goal`` can be called at any moment: Ruckig replans from the current commanded (q, v, a).  All joints are time
    synchronised.  Per joint the velocity limit is min(speed from the goal, limits.dq_max).
    """

    def __init__(self, limits: JointLimits, dt: float = NOMINAL_PERIOD):
        from ruckig import InputParameter, OutputParameter, Result, Ruckig, RuckigError, Synchronization

        self._Result = Result
        self._RuckigError = RuckigError
        self._Sync = Synchronization
        n = NUM_JOINTS
        self.n, self.dt = n, float(dt)
        self.limits = limits
        self._otg = Ruckig(n, self.dt)
        self._inp = InputParameter(n)
        self._out = OutputParameter(n)
        inp = self._inp
        inp.max_velocity = list(limits.dq_max)
        inp.max_acceleration = list(limits.ddq_max)
        inp.max_jerk = list(limits.dddq_max)
        self.q = np.zeros(n)
        self.v = np.zeros(n)
        self.acc = np.zeros(n)
        self.goal = np.zeros(n)
        self.done = True
        self.error: Optional[str] = None
        self.reset(np.zeros(n))
        _LIVE_GENERATORS.add(self)

    def reset(self, q) -> None:
        q = _per_joint(q, self.n, "position")
        self.q[:] = q
        self.v[:] = 0.0
        self.acc[:] = 0.0
        self.goal[:] = q
        inp = self._inp
        inp.current_position = list(q)
        inp.current_velocity = [0.0] * self.n
        inp.current_acceleration = [0.0] * self.n
        inp.target_position = list(q)
        inp.target_velocity = [0.0] * self.n
        inp.target_acceleration = [0.0] * self.n
        inp.max_velocity = list(self.limits.dq_max)
        inp.synchronization = self._Sync.Time
        self.done = True
        self.error = None

    def set_goal(self, goal, speed=None, joints: Optional[Sequence[int]] = None) -> None:
        idx = _joint_indices(joints, self.n)
        g = _per_joint(goal, len(idx), "goal")
        if np.any(g < self.limits.q_min[idx]) or np.any(g > self.limits.q_max[idx]):
            raise ValueError(f"goal {g.tolist()} outside the limits")
        target = list(self._inp.target_position)
        vmax = list(self._inp.max_velocity)
        self._inp.synchronization = self._Sync.Time  # see _update
        s = None if speed is None else _per_joint(speed, len(idx), "speed")
        for k, j in enumerate(idx):
            target[j] = float(g[k])
            self.goal[j] = float(g[k])
            lim = float(self.limits.dq_max[j])
            vmax[j] = lim if s is None else min(max(float(s[k]), 1e-6), lim)
        self._inp.target_position = target
        self._inp.max_velocity = vmax
        self.done = False
        self.error = None

    def step(self) -> tuple:
        """One dt further; returns copies of the commanded (q, v, a)."""
        if self.done:
            return self.q.copy(), self.v.copy(), self.acc.copy()
        res = self._update()
        if res == self._Result.Working or res == self._Result.Finished:
            out = self._out
            self.q[:] = out.new_position
            self.v[:] = out.new_velocity
            self.acc[:] = out.new_acceleration
            out.pass_to_input(self._inp)
            if res == self._Result.Finished:
                self.done = True
                self.q[:] = self.goal  # Ruckig's last sample is the target; make it exact
                self.v[:] = 0.0
                self.acc[:] = 0.0
                self._inp.current_position = list(self.goal)
                self._inp.current_velocity = [0.0] * self.n
                self._inp.current_acceleration = [0.0] * self.n
        else:
            # Should not happen with validated goals: brake to rest in place, jerk-limited.
            self.error = str(res)
            self._brake()
        return self.q.copy(), self.v.copy(), self.acc.copy()

    def _update(self):
        """Ruckig's update, its failures as a string instead of an exception.  Ruckig's time
        synchronisation fails numerically for very long motions with a faster joint beside a slow
        long one (0.001 rad/s over 5.8 rad with a joint at 0.5 rad/s beside it: "error in step 2
        ... t sync 5794 s"); that plan is then tried once more with phase synchronisation (every
        joint on the slowest one's profile, scaled: the same arrival time, a straight line in
        joint space), which has no such step.  The next goal plans with time synchronisation again."""
        try:
            return self._otg.update(self._inp, self._out)
        except ValueError as exc:  # a result code this binding's enum does not know (e.g. -101)
            return f"Ruckig error: {exc}"
        except self._RuckigError as exc:
            if self._inp.synchronization == self._Sync.Phase:
                return f"Ruckig error: {exc}"
        self._inp.synchronization = self._Sync.Phase
        try:
            return self._otg.update(self._inp, self._out)
        except (ValueError, self._RuckigError) as exc:
            return f"Ruckig error: {exc}"

    def advance(self, steps: int) -> tuple:
        """``steps`` dt further (0: stay); returns copies of the commanded (q, v, a)."""
        for _ in range(steps - 1):
            self.step()
        if steps >= 1:
            return self.step()
        return self.q.copy(), self.v.copy(), self.acc.copy()

    @property
    def duration(self) -> float:
        """Duration (s) of the trajectory being followed, from its last (re)plan; 0 at rest."""
        return 0.0 if self.done else float(self._out.trajectory.duration)

    def end_position(self) -> np.ndarray:
        """Where the trajectory being followed ends (the goal, when planning succeeded)."""
        if self.done:
            return self.q.copy()
        pos, _vel, _acc = self._out.trajectory.at_time(self._out.trajectory.duration)
        return np.array(pos, dtype=float)

    def _brake(self) -> None:
        from ruckig import ControlInterface

        inp = self._inp
        inp.control_interface = ControlInterface.Velocity
        inp.target_velocity = [0.0] * self.n
        inp.target_acceleration = [0.0] * self.n
        try:
            res = self._otg.update(inp, self._out)
        except (ValueError, self._RuckigError):
            res = None
        if res == self._Result.Working or res == self._Result.Finished:
            self.q[:] = self._out.new_position
            self.v[:] = self._out.new_velocity
            self.acc[:] = self._out.new_acceleration
            self._out.pass_to_input(inp)
        inp.control_interface = ControlInterface.Position
        if res == self._Result.Finished:
            # At rest: hold here.
            self.goal[:] = self.q
            inp.target_position = list(self.q)
            self.done = True
