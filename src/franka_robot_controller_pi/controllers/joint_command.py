"""Validation of joint commands received as sensor_msgs/JointState (pure: no rospy).

Units: radians and rad/s on every topic.  A message names the joints it commands (any
order, a subset of panda_joint1..7); the other joints keep their goals.

* Position controllers: ``position[i]`` is the goal (rad) of ``name[i]``, ``velocity[i]``
  its speed (rad/s, > 0, <= dq_max).  An empty ``velocity`` means 1 deg/s for every named
  joint (the paper's teleop default, §23).
* Velocity controller (§32-33): ``velocity[i]`` is the joint velocity (rad/s, signed,
  |v| <= dq_max) and ``position[i]`` carries the duration (s, > 0, <= MAX_DURATION).

``effort`` is ignored.  A malformed message is rejected whole with :class:`CommandError`,
whose message says what was wrong; nothing of it is applied.

The two meanings of one message type must never be confused (a duration read as a goal moves
the arm somewhere nobody asked for).  The teleop tools mark what they send in
``header.frame_id`` (:data:`POSITION_GOAL_TAG` / :data:`VELOCITY_COMMAND_TAG`); a controller
refuses a message marked as the other kind, and names the other kind as the likely mistake
where the values show it (a negative speed, a negative duration).  Unmarked messages
(``rostopic pub``) are judged by their values alone.

:class:`CommandTable` merges accepted commands (each a subset of joints) into one table,
so that two messages arriving between two control cycles are both applied even though the
:class:`RealtimeBuffer` keeps only the newest value.
"""

from __future__ import annotations

import math
import numbers
import threading
from dataclasses import dataclass

import numpy as np

from ..panda.limits import FCI_LIMITS, JOINT_NAMES, NUM_JOINTS, JointLimits, read_only

#: Speed used when a position command carries no velocity: 1 deg/s (§23).
DEFAULT_SPEED = math.radians(1.0)
#: Longest accepted velocity-command duration (s).  At the slowest useful speed a joint
#: crosses its whole range in a few minutes; anything longer is a unit mistake.
MAX_DURATION = 300.0
#: More entries than this is not a joint command (guards against absurd arrays).
_MAX_ENTRIES = 64
#: ``header.frame_id`` of a position goal (teleop_cmd) and of a velocity command (teleop_cmd_vel).
POSITION_GOAL_TAG = "position_goal"
VELOCITY_COMMAND_TAG = "velocity_command"


class CommandError(ValueError):
    """A joint command that is rejected; the message names what was wrong.  ``cause`` is a short
    key without values ("goal not finite"), for logging once per cause."""

    def __init__(self, message: str, cause: str = ""):
        super().__init__(message)
        self.cause = cause or message


def _reject(problems: list) -> CommandError:
    """One CommandError for a list of (cause, text) problems."""
    return CommandError("; ".join(text for _c, text in problems),
                        "; ".join(sorted({c for c, _t in problems})))


@dataclass(frozen=True)
class PositionGoal:
    """An accepted position command: goals (rad) and speeds (rad/s) for ``joints``."""

    joints: tuple  # joint indices 0..6, in message order
    names: tuple
    positions: np.ndarray
    speeds: np.ndarray
    speed_given: bool  # False: the message had no velocity, DEFAULT_SPEED was used


@dataclass(frozen=True)
class VelocityGoal:
    """An accepted velocity command: velocities (rad/s) for durations (s)."""

    joints: tuple
    names: tuple
    velocities: np.ndarray
    durations: np.ndarray



def _field(msg, name: str) -> list:
    try:
        value = getattr(msg, name)
    except AttributeError:
        raise CommandError(f"message has no {name!r} field (expected a sensor_msgs/JointState)",
                           "not a JointState") from None
    if value is None:
        return []
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or not hasattr(value, "__iter__"):
        raise CommandError(f"{name} must be an array, got {type(value).__name__}", f"{name} not an array")
    if len(value) > _MAX_ENTRIES:
        raise CommandError(f"{name} has {len(value)} entries; a Panda has {NUM_JOINTS} joints",
                           f"{name} too long")
    return list(value)


def _names(msg) -> tuple[tuple, tuple]:
    names = _field(msg, "name")
    if not names:
        raise CommandError("name is empty: a command must name the joints it moves", "name empty")
    joints, seen = [], set()
    for i, name in enumerate(names):
        if not isinstance(name, str):
            raise CommandError(f"name[{i}] is not a string: {name!r}", "name not a string")
        if not name:
            raise CommandError(f"name[{i}] is empty", "name empty")
        if name in seen:
            raise CommandError(f"joint {name!r} is named twice", "joint named twice")
        j = _JOINT_INDEX.get(name)
        if j is None:
            raise CommandError(f"unknown joint {name!r} (name[{i}]); expected {', '.join(JOINT_NAMES)}",
                               "unknown joint")
        seen.add(name)
        joints.append(j)
    return tuple(joints), tuple(names)


def command_tag(msg) -> str:
    """The kind mark in ``header.frame_id`` ('' when there is none)."""
    tag = getattr(getattr(msg, "header", None), "frame_id", "")
    return tag if isinstance(tag, str) else ""


def _refuse_other_kind(msg, own_tag: str) -> None:
    tag = command_tag(msg)
    if tag == VELOCITY_COMMAND_TAG and own_tag == POSITION_GOAL_TAG:
        raise CommandError("this is a velocity command (header.frame_id 'velocity_command', from teleop_cmd_vel): "
                           "a position controller does not take it; use teleop_cmd, or run the velocity controller")
    if tag == POSITION_GOAL_TAG and own_tag == VELOCITY_COMMAND_TAG:
        raise CommandError("this is a position goal (header.frame_id 'position_goal', from teleop_cmd): "
                           "the velocity controller does not take it; use teleop_cmd_vel, or run a position controller")


def _numbers(values: list, label: str) -> list:
    """The values as Python floats (a deserialised message holds floats already: the fast path)."""
    out = list(values)
    for i, x in enumerate(out):
        if type(x) is float:
            continue
        if isinstance(x, bool) or not isinstance(x, numbers.Real):
            raise CommandError(f"{label}[{i}] is not a number: {x!r}", f"{label} not a number")
        try:
            out[i] = float(x)
        except (TypeError, ValueError, OverflowError):
            raise CommandError(f"{label}[{i}] is not a number: {x!r}", f"{label} not a number") from None
    return out


def _same_length(label: str, values: list, names: tuple) -> None:
    if len(values) != len(names):
        raise CommandError(f"{label} has {len(values)} entries but name has {len(names)}",
                           f"{label.split()[0]} length differs from name")


def _fmt(x: float, *bounds: float) -> str:
    """``x`` with 6 significant digits, or every digit needed when 6 would make it look equal to
    one of ``bounds`` as it is or as a message shows it, with 6 digits (300.0001 is not shown as
    300 next to a bound of 300, nor 2.8972000001 as 2.8972 next to a bound of 2.8971999999999998)."""
    text = f"{x:.6g}"
    shown = float(text)
    if x not in bounds and any(shown == b or shown == float(f"{b:.6g}") for b in bounds):
        text = repr(float(x))
    return text


#: Goals must stay this far (rad) inside the FCI position limits: a goal exactly at a limit
#: would be reached with a rounding error beyond it, which the robot answers with a reflex.
GOAL_LIMIT_MARGIN = 1e-4
#: The smallest useful joint speed (rad/s, about 0.057 deg/s).  Slower, a command step is below a
#: micro-radian per millisecond and the widest joint range (5.8 rad) takes over 97 minutes; the
#: planners are total (no NaN, always arriving) from here up to dq_max.  A position command's
#: speed and a velocity command's nonzero velocity must be at least this.
MIN_SPEED = 1e-3
#: The shortest useful velocity-command duration (s): one control period.
MIN_DURATION = 1e-3
_JOINT_INDEX = {n: i for i, n in enumerate(JOINT_NAMES)}


def _speed_problem(name: str, x: float, vmax: float, what: str = "speed") -> tuple | None:
    if not math.isfinite(x):
        return (f"{what} not finite", f"{name} {what} is {x}")
    if not MIN_SPEED <= x <= vmax:
        if 0.0 < x < MIN_SPEED:
            return (f"{what} below the smallest useful speed",
                    f"{name} {what} {_fmt(x, MIN_SPEED)} rad/s is below the smallest useful speed {MIN_SPEED} rad/s")
        return (f"{what} out of range", f"{name} {what} {_fmt(x, MIN_SPEED, vmax)} rad/s is not in "
                                        f"[{MIN_SPEED}, {vmax}]")
    return None


def parse_position_command(msg, limits: JointLimits = FCI_LIMITS) -> PositionGoal:
    """Validate a JointState position command; raise CommandError naming every problem."""
    _refuse_other_kind(msg, POSITION_GOAL_TAG)
    joints, names = _names(msg)
    positions = _field(msg, "position")
    velocities = _field(msg, "velocity")
    _same_length("position", positions, names)
    speed_given = len(velocities) > 0
    if speed_given:
        _same_length("velocity", velocities, names)
    q = _numbers(positions, "position")
    v = _numbers(velocities, "velocity") if speed_given else [DEFAULT_SPEED] * len(names)
    problems = []
    for k, (j, name) in enumerate(zip(joints, names)):
        lo, hi = float(limits.q_min[j]) + GOAL_LIMIT_MARGIN, float(limits.q_max[j]) - GOAL_LIMIT_MARGIN
        if not math.isfinite(q[k]):
            problems.append(("goal not finite", f"{name} goal is {q[k]}"))
        elif not lo <= q[k] <= hi:
            problems.append(("goal outside the limits", f"{name} goal {_fmt(q[k], lo, hi)} rad is outside "
                             f"[{_fmt(lo)}, {_fmt(hi)}] (its FCI limits less {GOAL_LIMIT_MARGIN} rad)"))
        problem = _speed_problem(name, v[k], float(limits.dq_max[j]))
        if problem:
            problems.append(problem)
    if problems:
        if any(x < 0.0 for x in v):
            problems.append(("negative speed: a velocity command?",
                             "a negative speed: is this a velocity command (for the velocity controller)?"))
        raise _reject(problems)
    return PositionGoal(joints, names, read_only(q), read_only(v), speed_given)


def parse_velocity_command(msg, limits: JointLimits = FCI_LIMITS, max_duration: float = MAX_DURATION) -> VelocityGoal:
    """Validate a JointState velocity command (velocity = rad/s, position = duration in s).

    A velocity is 0 (stop) or of magnitude in [MIN_SPEED, dq_max]; a duration is in
    [MIN_DURATION, max_duration]."""
    _refuse_other_kind(msg, VELOCITY_COMMAND_TAG)
    joints, names = _names(msg)
    durations = _field(msg, "position")
    velocities = _field(msg, "velocity")
    if not velocities:
        raise CommandError("velocity is empty: a velocity command needs a velocity per named joint", "velocity empty")
    _same_length("velocity", velocities, names)
    _same_length("position (the durations)", durations, names)
    v = _numbers(velocities, "velocity")
    d = _numbers(durations, "position")
    problems = []
    for k, (j, name) in enumerate(zip(joints, names)):
        vmax = float(limits.dq_max[j])
        if not math.isfinite(v[k]):
            problems.append(("velocity not finite", f"{name} velocity is {v[k]}"))
        elif abs(v[k]) > vmax:
            problems.append(("velocity over its limit",
                             f"{name} velocity {_fmt(v[k], vmax, -vmax)} rad/s exceeds its limit {vmax}"))
        elif 0.0 < abs(v[k]) < MIN_SPEED:
            problems.append(("velocity below the smallest useful speed",
                             f"{name} velocity {_fmt(v[k], MIN_SPEED, -MIN_SPEED)} rad/s is below the smallest "
                             f"useful speed {MIN_SPEED} rad/s (0 stops the joint)"))
        if not math.isfinite(d[k]):
            problems.append(("duration not finite", f"{name} duration is {d[k]}"))
        elif not MIN_DURATION <= d[k] <= max_duration:
            problems.append(("duration out of range", f"{name} duration {_fmt(d[k], MIN_DURATION, max_duration)} s "
                             f"is not in [{MIN_DURATION}, {max_duration}]"))
    if problems:
        if any(x < 0.0 for x in d):
            problems.append(("negative duration: a position goal?",
                             "position carries the duration here: is this a position goal "
                             "(for a position controller)?"))
        raise _reject(problems)
    return VelocityGoal(joints, names, read_only(v), read_only(d))


@dataclass(frozen=True)
class CommandSnapshot:
    """Everything accepted so far: per joint the last values and which command set them."""

    seq: int  # number of commands merged (0: none)
    joint_seq: np.ndarray  # int, per joint: seq of the command that last set it (0: never)
    first: np.ndarray  # goal positions, or velocities
    second: np.ndarray  # speeds, or durations

    def changed(self, applied: np.ndarray) -> np.ndarray:
        """Indices of joints set by a command newer than ``applied`` (per-joint seq)."""
        return np.flatnonzero(self.joint_seq > applied)


class CommandTable:
    """Merges accepted commands into one immutable :class:`CommandSnapshot`.

    Used by the subscriber thread only (a lock covers concurrent callbacks); the snapshot
    goes to the control loop through a RealtimeBuffer, and the loop applies the joints
    whose ``joint_seq`` is newer than what it applied last.
    """

    def __init__(self, n: int = NUM_JOINTS):
        self._lock = threading.Lock()
        self._seq = 0
        self._joint_seq = np.zeros(n, dtype=np.int64)
        self._first = np.zeros(n)
        self._second = np.zeros(n)

    def merge(self, joints, first, second) -> CommandSnapshot:
        with self._lock:
            self._seq += 1
            idx = np.asarray(joints, dtype=int)
            self._first[idx] = first
            self._second[idx] = second
            self._joint_seq[idx] = self._seq
            return CommandSnapshot(self._seq, _ro_int(self._joint_seq), read_only(self._first), read_only(self._second))

    def merge_position(self, goal: PositionGoal) -> CommandSnapshot:
        return self.merge(goal.joints, goal.positions, goal.speeds)

    def merge_velocity(self, goal: VelocityGoal) -> CommandSnapshot:
        return self.merge(goal.joints, goal.velocities, goal.durations)


def _ro_int(values) -> np.ndarray:
    arr = np.array(values, dtype=np.int64)
    arr.setflags(write=False)
    return arr
