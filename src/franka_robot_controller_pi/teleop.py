"""``teleop_cmd`` and ``teleop_cmd_vel``: send joint goals to the controllers (paper §23, §33).

Units: people type and read degrees and deg/s; the topic carries radians and rad/s.  The
conversion happens once, in ``position_message_fields`` / ``velocity_message_fields``.

Messages are sensor_msgs/JointState on ``--topic`` (default /franka_robot/teleop_cmd):

* teleop_cmd: ``name`` = the commanded panda_jointN, ``position`` = goal (rad),
  ``velocity`` = positioning speed (rad/s).
* teleop_cmd_vel: ``name`` as above, ``position`` = duration (s, as in the paper §33),
  ``velocity`` = joint velocity (rad/s).

Only the joints being commanded are named; the controller keeps the other joints' goals.
Each goal is validated against the FCI limits before anything is published; a refusal prints
one error naming the bad value and the valid range and exits 2.  A goal is published exactly
once, after the controller's subscriber has connected (bounded by ``--connect-timeout``);
the tools never republish (republishing a velocity command would restart its duration).

Exit codes: 0 done, 1 runtime failure (no ROS master, no subscriber, timeout), 2 refused input.

Everything here except the ``_Ros*`` classes and ``main_*`` is pure and tested without a roscore.
"""

from __future__ import annotations

import argparse
import math
import random
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from .command_files import (
    MAX_DURATION_S,
    POSITION_FILE,
    VELOCITY_FILE,
    CommandBlock,
    CommandFile,
    CommandFileError,
    PositionCommand,
    VelocityCommand,
    duration_error,
    find_package_file,
    load_position_commands,
    load_velocity_commands,
    max_speed_deg_s,
    parse_number,
    position_error,
    position_range_deg,
    speed_error,
    velocity_error,
)
from .limits import FCI_LIMITS, JOINT_NAMES, NUM_JOINTS, START_POSE_DEG, JointLimits

POSITION_NODE = "franka_robot_teleop"
VELOCITY_NODE = "franka_robot_velocity_teleop"
DEFAULT_TOPIC = "/franka_robot/teleop_cmd"
DEFAULT_POSITION_CONTROLLER = "joint_position_controller_pi"
DEFAULT_VELOCITY_CONTROLLER = "joint_velocity_controller_pi"
DEFAULT_SPEED_DEG_S = 10.0
DEFAULT_CONNECT_TIMEOUT_S = 5.0
#: The controllers' ramp acceleration is ddq_max / acceleration_divider (franka_controllers.yaml).
DEFAULT_ACCELERATION_DIVIDER = 15.0
RANDOM_MAX_OFFSET_DEG = 30.0
RANDOM_MARGIN_DEG = 5.0
RANDOM_SPEED_RANGE_DEG_S = (5.0, 15.0)
#: A status goal equal to ours within this (rad) means the controller took our goal.
GOAL_MATCH_TOLERANCE_RAD = 1e-5
#: Extra time waited after a velocity command's duration and ramp.
VELOCITY_SETTLE_S = 0.2

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_REFUSED = 2


class TeleopInputError(ValueError):
    """A goal or an argument combination was refused (exit code 2)."""


class TeleopRuntimeError(RuntimeError):
    """Talking to ROS failed: no master, no subscriber, timeout (exit code 1)."""


# ---------------------------------------------------------------------------------------
# Goals (a goal is a CommandBlock of PositionCommand or VelocityCommand; joints are 0..6)


def _check_joint(joint: int) -> None:
    if not isinstance(joint, int) or not 0 <= joint < NUM_JOINTS:
        raise TeleopInputError(f"joint index {joint!r} is not 0..6 (panda_joint1..7)")


def _validated_block(commands, check, what: str, label: str) -> CommandBlock:
    """Commands checked one by one (``check(cmd)`` returns why one is refused, or None), each
    joint at most once; raises TeleopInputError naming the bad value and the valid range."""
    seen: set[int] = set()
    out = []
    for cmd in commands:
        _check_joint(cmd.joint)
        reason = check(cmd)
        if reason:
            raise TeleopInputError(reason)
        if cmd.joint in seen:
            raise TeleopInputError(f"{cmd.name} is given twice in one {what}")
        seen.add(cmd.joint)
        out.append(cmd)
    if not out:
        raise TeleopInputError(f"a {what} needs at least one joint")
    return CommandBlock(commands=tuple(out), line=0, label=label)


def position_goal(
    commands: Iterable[PositionCommand], limits: JointLimits = FCI_LIMITS, label: str = ""
) -> CommandBlock:
    """A validated position goal; raises TeleopInputError naming the bad value and the valid range."""
    return _validated_block(
        commands,
        lambda c: position_error(c.joint, c.position_deg, limits) or speed_error(c.joint, c.speed_deg_s, limits),
        "goal",
        label,
    )


def velocity_goal(
    commands: Iterable[VelocityCommand], limits: JointLimits = FCI_LIMITS, label: str = ""
) -> CommandBlock:
    """A validated velocity command; raises TeleopInputError naming the bad value and the valid range."""
    return _validated_block(
        commands,
        lambda c: velocity_error(c.joint, c.velocity_deg_s, limits)
        or duration_error(c.joint, c.velocity_deg_s, c.duration_s, limits),
        "velocity command",
        label,
    )


def all_joints_goal(
    positions_deg: Sequence[float], speed_deg_s: float, limits: JointLimits = FCI_LIMITS, label: str = ""
) -> CommandBlock:
    """Every arm joint to ``positions_deg`` (7 values) at one speed."""
    if len(positions_deg) != NUM_JOINTS:
        raise TeleopInputError(f"expected {NUM_JOINTS} positions, got {len(positions_deg)}")
    return position_goal(
        (PositionCommand(j, float(p), float(speed_deg_s)) for j, p in enumerate(positions_deg)), limits, label
    )


def start_pose_goal(speed_deg_s: float = DEFAULT_SPEED_DEG_S, limits: JointLimits = FCI_LIMITS) -> CommandBlock:
    """The paper's start pose 0,-45,0,-135,0,90,45 deg."""
    return all_joints_goal(START_POSE_DEG, speed_deg_s, limits, label="start pose")


def random_position_goal(
    rng: random.Random,
    max_offset_deg: float = RANDOM_MAX_OFFSET_DEG,
    margin_deg: float = RANDOM_MARGIN_DEG,
    speed_range_deg_s: tuple[float, float] = RANDOM_SPEED_RANGE_DEG_S,
    speed_deg_s: float | None = None,
    limits: JointLimits = FCI_LIMITS,
) -> CommandBlock:
    """Random offsets in [-max_offset, +max_offset] about the start pose, clipped to stay
    ``margin_deg`` inside the limits; speeds uniform in ``speed_range_deg_s`` unless given."""
    if not (math.isfinite(max_offset_deg) and 0.0 < max_offset_deg <= 180.0):
        raise TeleopInputError(f"--max-offset {max_offset_deg:g} deg is outside (0, 180] deg")
    lo_v, hi_v = speed_range_deg_s
    cmds = []
    for j in range(NUM_JOINTS):
        q_lo, q_hi = position_range_deg(j, limits)
        lo = max(START_POSE_DEG[j] - max_offset_deg, q_lo + margin_deg)
        hi = min(START_POSE_DEG[j] + max_offset_deg, q_hi - margin_deg)
        position = round(rng.uniform(lo, hi), 2)
        position = min(max(position, lo), hi)
        speed = speed_deg_s if speed_deg_s is not None else round(rng.uniform(lo_v, hi_v), 1)
        cmds.append(PositionCommand(j, position, speed))
    return position_goal(cmds, limits, label="random")


# ---------------------------------------------------------------------------------------
# The one unit conversion (degrees -> radians) and the messages


def _rad(deg: float) -> float:
    return math.radians(deg)


def position_message_fields(goal: CommandBlock) -> tuple[list[str], list[float], list[float]]:
    """(name, position rad, velocity rad/s) for a position goal."""
    cmds = goal.commands
    return [c.name for c in cmds], [_rad(c.position_deg) for c in cmds], [_rad(c.speed_deg_s) for c in cmds]


def velocity_message_fields(goal: CommandBlock) -> tuple[list[str], list[float], list[float]]:
    """(name, position = duration s, velocity rad/s) for a velocity command."""
    cmds = goal.commands
    return [c.name for c in cmds], [float(c.duration_s) for c in cmds], [_rad(c.velocity_deg_s) for c in cmds]


def _joint_state(fields, stamp=None):
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.name, msg.position, msg.velocity = fields
    if stamp is not None:
        msg.header.stamp = stamp
    return msg


def position_message(goal: CommandBlock, stamp=None):
    """sensor_msgs/JointState for a position goal."""
    return _joint_state(position_message_fields(goal), stamp)


def velocity_message(goal: CommandBlock, stamp=None):
    """sensor_msgs/JointState for a velocity command (position carries the duration)."""
    return _joint_state(velocity_message_fields(goal), stamp)


# ---------------------------------------------------------------------------------------
# Status (franka_robot_controller_pi/JointGoalStatus) and timing, pure


def _status_index(status) -> dict[str, int]:
    names = list(status.name) or (list(JOINT_NAMES) if len(status.goal) == NUM_JOINTS else [])
    return {n: i for i, n in enumerate(names)}


def status_reached_goal(status, goal: CommandBlock, tolerance_rad: float = GOAL_MATCH_TOLERANCE_RAD) -> bool:
    """True when ``status`` reports goal_reached for a goal equal to ``goal`` on its joints.

    Matching the goal values (not goal_seq) works whichever seq the controller counts; a
    goal equal to one already reached is reached at once, which is true of the robot too.
    """
    if not status.goal_reached:
        return False
    index = _status_index(status)
    for cmd in goal.commands:
        i = index.get(cmd.name)
        if i is None or i >= len(status.goal):
            return False
        if not abs(float(status.goal[i]) - _rad(cmd.position_deg)) <= tolerance_rad:
            return False
    return True


def status_measured_deg(status, name: str) -> float | None:
    """The measured position of joint ``name`` in a status message, in degrees."""
    if status is None:
        return None
    i = _status_index(status).get(name)
    if i is None or i >= len(status.measured):
        return None
    return math.degrees(float(status.measured[i]))


def ramp_acceleration_deg_s2(
    joint: int, limits: JointLimits = FCI_LIMITS, divider: float = DEFAULT_ACCELERATION_DIVIDER
) -> float:
    """The controllers' ramp acceleration for ``joint`` (ddq_max / divider), in deg/s^2."""
    return math.degrees(float(limits.ddq_max[joint]) / divider)


def estimate_position_time(
    goal: CommandBlock,
    start_deg: dict[str, float] | None = None,
    limits: JointLimits = FCI_LIMITS,
    divider: float = DEFAULT_ACCELERATION_DIVIDER,
) -> float:
    """Trapezoid time estimate (s) of the slowest joint; the whole joint range when the start is unknown."""
    worst = 0.0
    for c in goal.commands:
        start = (start_deg or {}).get(c.name)
        if start is None:
            lo, hi = position_range_deg(c.joint, limits)
            distance = hi - lo
        else:
            distance = abs(c.position_deg - start)
        worst = max(
            worst, distance / c.speed_deg_s + c.speed_deg_s / ramp_acceleration_deg_s2(c.joint, limits, divider)
        )
    return worst


def auto_timeout(estimate_s: float) -> float:
    """Default ``--timeout``: the estimate with 50 % slack plus 10 s."""
    return 1.5 * estimate_s + 10.0


def velocity_motion_time(
    goal: CommandBlock, limits: JointLimits = FCI_LIMITS, divider: float = DEFAULT_ACCELERATION_DIVIDER
) -> float:
    """Longest duration + stopping ramp |v|/a of a velocity command, in s."""
    return max(
        c.duration_s + abs(c.velocity_deg_s) / ramp_acceleration_deg_s2(c.joint, limits, divider) for c in goal.commands
    )


def velocity_displacement_bounds_deg(
    cmd: VelocityCommand, limits: JointLimits = FCI_LIMITS, divider: float = DEFAULT_ACCELERATION_DIVIDER
) -> tuple[float, float]:
    """Interval holding the displacement of ``cmd`` whether its ramps lie inside or outside the
    duration: v*duration -/+ |v|*t_ramp with t_ramp = |v|/a."""
    v = cmd.velocity_deg_s
    ramp = abs(v) * abs(v) / ramp_acceleration_deg_s2(cmd.joint, limits, divider)
    nominal = v * cmd.duration_s
    return nominal - ramp, nominal + ramp


def check_velocity_plan(
    start_deg: Sequence[float],
    blocks: Sequence[CommandBlock],
    limits: JointLimits = FCI_LIMITS,
    divider: float = DEFAULT_ACCELERATION_DIVIDER,
    numbers: Sequence[int] | None = None,
) -> list[tuple[float, float]]:
    """Run the blocks one after the other from ``start_deg`` (7 values, deg) and return each
    joint's final position interval; raises TeleopInputError if any joint may leave its limits."""
    lo = [float(s) for s in start_deg]
    hi = list(lo)
    numbers = list(numbers) if numbers is not None else list(range(1, len(blocks) + 1))
    for number, block in zip(numbers, blocks):
        for c in block.commands:
            d_lo, d_hi = velocity_displacement_bounds_deg(c, limits, divider)
            lo[c.joint] += d_lo
            hi[c.joint] += d_hi
            q_lo, q_hi = position_range_deg(c.joint, limits)
            if lo[c.joint] < q_lo or hi[c.joint] > q_hi:
                raise TeleopInputError(
                    f"block {number}: {c.velocity_deg_s:g} deg/s for {c.duration_s:g} s may take {c.name} to "
                    f"[{lo[c.joint]:.1f}, {hi[c.joint]:.1f}] deg (starting at {start_deg[c.joint]:.1f} deg), "
                    f"outside the FCI limits [{q_lo:.2f}, {q_hi:.2f}] deg"
                )
    return list(zip(lo, hi))


# ---------------------------------------------------------------------------------------
# Reporting (pure; the demo reuses format_results_table)


@dataclass(frozen=True)
class ResultRow:
    """One joint of a reached position goal."""

    joint: str
    requested_deg: float
    reached_deg: float | None
    speed_deg_s: float
    time_s: float | None
    block: int | None = None


@dataclass(frozen=True)
class VelocityResultRow:
    """One joint of a finished velocity command."""

    joint: str
    velocity_deg_s: float
    duration_s: float
    start_deg: float | None
    end_deg: float | None
    block: int | None = None


def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """Plain-text table; the ``joint`` column is left-aligned, every other column right-aligned."""
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(headers)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(c.ljust(w) if h == "joint" else c.rjust(w) for c, w, h in zip(cells, widths, headers)).rstrip()

    return "\n".join([line(headers), line(["-" * w for w in widths])] + [line(r) for r in rows])


def format_results_table(rows: Sequence[ResultRow]) -> str:
    """Table of joint, requested (deg), reached (deg), speed (deg/s), time (s); a block
    column first when any row has one.  Missing values print as '-'."""
    with_block = any(r.block is not None for r in rows)
    headers = (["block"] if with_block else []) + [
        "joint",
        "requested (deg)",
        "reached (deg)",
        "speed (deg/s)",
        "time (s)",
    ]
    body = []
    for r in rows:
        cells = [r.joint, _fmt(r.requested_deg), _fmt(r.reached_deg), _fmt(r.speed_deg_s), _fmt(r.time_s)]
        body.append(([str(r.block) if r.block is not None else "-"] if with_block else []) + cells)
    return _table(headers, body)


def format_velocity_table(rows: Sequence[VelocityResultRow]) -> str:
    """Table of joint, velocity (deg/s), duration (s), start/end/moved (deg)."""
    with_block = any(r.block is not None for r in rows)
    headers = (["block"] if with_block else []) + [
        "joint",
        "velocity (deg/s)",
        "duration (s)",
        "start (deg)",
        "end (deg)",
        "moved (deg)",
    ]
    body = []
    for r in rows:
        moved = None if r.start_deg is None or r.end_deg is None else r.end_deg - r.start_deg
        cells = [r.joint, _fmt(r.velocity_deg_s), _fmt(r.duration_s), _fmt(r.start_deg), _fmt(r.end_deg), _fmt(moved)]
        body.append(([str(r.block) if r.block is not None else "-"] if with_block else []) + cells)
    return _table(headers, body)


def result_rows(goal: CommandBlock, status, time_s: float | None, block: int | None = None) -> list[ResultRow]:
    """Rows for a reached position goal; ``reached`` is the status' measured position."""
    return [
        ResultRow(c.name, c.position_deg, status_measured_deg(status, c.name), c.speed_deg_s, time_s, block)
        for c in goal.commands
    ]


def describe_goal(goal: CommandBlock, number: int | None = None) -> str:
    """One line naming what a goal asks, in degrees."""
    head = "goal" if number is None else f"block {number}"
    if goal.label:
        head += f" ({goal.label})"
    parts = []
    for c in goal.commands:
        if isinstance(c, PositionCommand):
            parts.append(f"{c.name} -> {c.position_deg:.2f} deg at {c.speed_deg_s:.2f} deg/s")
        else:
            parts.append(f"{c.name} at {c.velocity_deg_s:.2f} deg/s for {c.duration_s:g} s")
    return f"{head}: " + "; ".join(parts)


# ---------------------------------------------------------------------------------------
# Menus (input and output injected; EOF or 'q' ends cleanly)


class MenuQuit(Exception):
    """EOF or 'q' at the main menu."""


class _MenuBack(Exception):
    """'q' at a sub-prompt: back to the main menu."""


class Prompter:
    """Reads answers with ``read(prompt)`` (EOFError at end of input), writes with ``write(text)``.

    Every question re-asks, showing the valid range, until the answer is valid.
    """

    def __init__(self, read: Callable[[str], str], write: Callable[[str], None]):
        self._read = read
        self.write = write

    def line(self, prompt: str) -> str:
        try:
            answer = self._read(prompt)
        except EOFError:
            raise MenuQuit() from None
        if answer is None:
            raise MenuQuit()
        answer = str(answer).strip()
        if answer.lower() in ("q", "quit", "exit"):
            raise _MenuBack()
        return answer

    def ask_int(self, prompt: str, lo: int, hi: int) -> int:
        while True:
            answer = self.line(f"{prompt} [{lo}-{hi}, q = back]: ")
            try:
                value = int(answer)
            except ValueError:
                value = None
            if value is not None and lo <= value <= hi:
                return value
            self.write(f"  {answer!r} is not valid: enter a whole number from {lo} to {hi}.")

    def ask_float(
        self,
        prompt: str,
        lo: float,
        hi: float,
        unit: str,
        *,
        lo_open: bool = False,
        default: float | None = None,
        check: Callable[[float], str | None] | None = None,
    ) -> float:
        left = "(" if lo_open else "["
        shown = f"{left}{lo:.2f}, {hi:.2f}] {unit}"
        hint = f"{shown}" + (f", Enter = {default:g}" if default is not None else "")
        while True:
            answer = self.line(f"{prompt} {hint}: ")
            if not answer and default is not None:
                return default
            try:
                value = parse_number(answer, "value")
            except ValueError as exc:
                self.write(f"  {exc}: enter a number in {shown}.")
                continue
            if value < lo or value > hi or (lo_open and value == lo):
                self.write(f"  {value:g} is outside {shown}.")
                continue
            reason = check(value) if check else None
            if reason:
                self.write(f"  {reason}")
                continue
            return value

    def yes_no(self, prompt: str) -> bool:
        while True:
            answer = self.line(f"{prompt} [y/n]: ").lower()
            if answer in ("y", "yes"):
                return True
            if answer in ("n", "no", ""):
                return False
            self.write(f"  {answer!r} is not valid: enter y or n.")

    def choose_block(self, cmd_file: CommandFile) -> tuple[list[CommandBlock], list[int]]:
        for number, block in enumerate(cmd_file.blocks, start=1):
            self.write("  " + describe_goal(block, number))
        count = len(cmd_file.blocks)
        while True:
            answer = self.line(f"block [1-{count}] or a = all in order (q = back): ").lower()
            if answer in ("a", "all"):
                return list(cmd_file.blocks), list(range(1, count + 1))
            try:
                k = int(answer)
            except ValueError:
                k = 0
            if 1 <= k <= count:
                return [cmd_file.blocks[k - 1]], [k]
            self.write(f"  {answer!r} is not valid: enter a block number from 1 to {count}, or a.")


#: execute(goals, block numbers or None, wait) -> bool: send goals (wait between them if asked).
Executor = Callable[[Sequence[CommandBlock], Sequence[int] | None, bool], bool]

POSITION_MENU = (
    "Enter\n"
    "  0 for the start pose\n"
    "  1 for a random pose\n"
    "  2 to move one joint\n"
    "  3 to run commands from a file\n"
    "  q to quit"
)
VELOCITY_MENU = "Enter\n  1 to run one joint at a velocity\n  2 to run commands from a file\n  q to quit"


def _menu_loop(p: Prompter, text: str, choices: dict[str, Callable[[], None]]) -> int:
    keys = ", ".join(choices)
    while True:
        p.write(text)
        try:
            try:
                answer = p.line("choice: ")
            except _MenuBack:
                return EXIT_OK
            action = choices.get(answer)
            if action is None:
                p.write(f"  {answer!r} is not a choice: enter one of {keys} or q.")
                continue
            action()
        except _MenuBack:
            continue
        except MenuQuit:
            p.write("")
            return EXIT_OK


def _menu_file(p: Prompter, default_path: Callable[[], str], loader: Callable[[str], CommandFile]):
    while True:
        try:
            path = default_path()
        except FileNotFoundError as exc:
            path = ""
            p.write(f"  {exc}")
        answer = p.line(f"file (Enter = {path or 'none'}, q = back): ")
        try:
            return loader(answer or path)
        except CommandFileError as exc:
            p.write(f"  refused: {exc}")


def run_position_menu(
    read: Callable[[str], str],
    write: Callable[[str], None],
    execute: Executor,
    *,
    rng: random.Random,
    wait: bool = False,
    default_file: Callable[[], str] = lambda: find_package_file(POSITION_FILE),
    loader: Callable[[str], CommandFile] = load_position_commands,
    limits: JointLimits = FCI_LIMITS,
) -> int:
    """The paper's teleop_cmd menu (0 start pose, 1 random, 2 one joint, 3 file, q quit)."""
    p = Prompter(read, write)
    vmax_all = min(max_speed_deg_s(j, limits) for j in range(NUM_JOINTS))

    def ask_speed(joint: int | None = None) -> float:
        vmax = vmax_all if joint is None else max_speed_deg_s(joint, limits)
        return p.ask_float("speed", 0.0, vmax, "deg/s", lo_open=True, default=DEFAULT_SPEED_DEG_S)

    def start_pose() -> None:
        execute([start_pose_goal(ask_speed(), limits)], None, wait)

    def random_pose() -> None:
        goal = random_position_goal(rng, limits=limits)
        p.write("  " + describe_goal(goal))
        if p.yes_no("send this random goal?"):
            execute([goal], None, wait)

    def one_joint() -> None:
        number = p.ask_int("joint (panda_jointN)", 1, NUM_JOINTS)
        j = number - 1
        lo, hi = position_range_deg(j, limits)
        position = p.ask_float(f"{JOINT_NAMES[j]} position", lo, hi, "deg")
        goal = position_goal([PositionCommand(j, position, ask_speed(j))], limits)
        execute([goal], None, wait)

    def from_file() -> None:
        blocks, numbers = p.choose_block(_menu_file(p, default_file, loader))
        execute(blocks, numbers, wait or len(blocks) > 1)

    return _menu_loop(p, POSITION_MENU, {"0": start_pose, "1": random_pose, "2": one_joint, "3": from_file})


def run_velocity_menu(
    read: Callable[[str], str],
    write: Callable[[str], None],
    execute: Executor,
    *,
    wait: bool = False,
    default_file: Callable[[], str] = lambda: find_package_file(VELOCITY_FILE),
    loader: Callable[[str], CommandFile] = load_velocity_commands,
    limits: JointLimits = FCI_LIMITS,
) -> int:
    """teleop_cmd_vel's menu (1 one joint, 2 file, q quit)."""
    p = Prompter(read, write)

    def one_joint() -> None:
        number = p.ask_int("joint (panda_jointN)", 1, NUM_JOINTS)
        j = number - 1
        vmax = max_speed_deg_s(j, limits)
        velocity = p.ask_float(f"{JOINT_NAMES[j]} velocity", -vmax, vmax, "deg/s")
        duration = p.ask_float(
            "duration", 0.0, MAX_DURATION_S, "s", lo_open=True, check=lambda d: duration_error(j, velocity, d, limits)
        )
        execute([velocity_goal([VelocityCommand(j, velocity, duration)], limits)], None, wait)

    def from_file() -> None:
        blocks, numbers = p.choose_block(_menu_file(p, default_file, loader))
        execute(blocks, numbers, wait or len(blocks) > 1)

    return _menu_loop(p, VELOCITY_MENU, {"1": one_joint, "2": from_file})


# ---------------------------------------------------------------------------------------
# Command lines


@dataclass(frozen=True)
class Plan:
    """What a command line asks: goals in order, their block numbers, and whether to wait."""

    goals: tuple[CommandBlock, ...]
    numbers: tuple[int, ...] | None
    wait: bool


def split_ros_args(argv: Sequence[str] | None) -> tuple[list[str], list[str]]:
    """(our arguments, argv for rospy.init_node holding the ROS remappings ``a:=b``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    prog = sys.argv[0] if sys.argv and sys.argv[0] else "teleop"
    return [a for a in argv if ":=" not in a], [prog] + [a for a in argv if ":=" in a]


def _number(text: str) -> float:
    try:
        return parse_number(text, "value")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive(text: str) -> float:
    value = _number(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"{value:g} must be > 0")
    return value


def _joint_number(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= NUM_JOINTS:
        raise argparse.ArgumentTypeError(f"joint {text!r} is not 1..7 (panda_joint1..7)")
    return n


def _block_number(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"block {text!r} is not a block number (1, 2, ...)")
    return n


def _common_arguments(parser: argparse.ArgumentParser, controller: str, file_name: str) -> None:
    parser.add_argument("--block", type=_block_number, metavar="K", help="with --file: send only block K (1-based)")
    parser.add_argument(
        "--all",
        action="store_true",
        help="with --file: every block in order (the default); each block is sent once the previous one is done",
    )
    parser.add_argument("--wait", action="store_true", help="block until the motion is done and print a table")
    parser.add_argument(
        "--timeout",
        type=_positive,
        metavar="S",
        help="with --wait: give up after S s of wall time (default: estimated time x 1.5 + 10 s)",
    )
    parser.add_argument(
        "--connect-timeout",
        type=_positive,
        metavar="S",
        default=DEFAULT_CONNECT_TIMEOUT_S,
        help="how long to wait for the controller to subscribe (default %(default)g s)",
    )
    parser.add_argument("--topic", default=DEFAULT_TOPIC, help="command topic (default %(default)s)")
    parser.add_argument(
        "--controller",
        default=controller,
        metavar="NAME",
        help="controller whose status/parameters are used (default %(default)s)",
    )
    parser.epilog = (
        f"Without an action the interactive menu starts.  Joints on the command line are 1..7 "
        f"(panda_joint1..7); {file_name} keeps the paper's ids 0..6.  Degrees and deg/s here; "
        "the topic carries rad and rad/s.  Exit codes: 0 done, 1 ROS failure or timeout, 2 refused input."
    )


def build_position_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="teleop_cmd", description="Send joint position goals (deg, deg/s) to a position controller."
    )
    act = parser.add_mutually_exclusive_group()
    act.add_argument("--start-pose", action="store_true", help="all joints to 0,-45,0,-135,0,90,45 deg")
    act.add_argument(
        "--joint", type=_joint_number, metavar="N", help="one joint, N = 1..7 (panda_jointN); needs --position"
    )
    act.add_argument(
        "--positions",
        type=_number,
        nargs=NUM_JOINTS,
        metavar=tuple(f"D{i}" for i in range(1, NUM_JOINTS + 1)),
        help="all 7 joints, panda_joint1..7 in deg (optional --velocity)",
    )
    act.add_argument(
        "--random",
        action="store_true",
        help=f"random offsets up to +-{RANDOM_MAX_OFFSET_DEG:g} deg both ways about the start pose, "
        f"{RANDOM_MARGIN_DEG:g} deg inside the limits; speeds {RANDOM_SPEED_RANGE_DEG_S[0]:g}.."
        f"{RANDOM_SPEED_RANGE_DEG_S[1]:g} deg/s unless --velocity",
    )
    act.add_argument(
        "--file",
        nargs="?",
        const="",
        metavar="PATH",
        help="blocks of joint_id,position_deg,speed_deg_s (default: the package's config/commands.txt)",
    )
    parser.add_argument("--position", type=_number, metavar="DEG", help="with --joint: goal in deg")
    parser.add_argument(
        "--velocity",
        type=_number,
        metavar="DEG_S",
        help=f"positioning speed in deg/s (default {DEFAULT_SPEED_DEG_S:g}; not with --file)",
    )
    parser.add_argument("--seed", type=int, metavar="S", help="with --random: seed for a repeatable goal")
    parser.add_argument("--max-offset", type=_positive, metavar="DEG", help="with --random: largest offset (deg)")
    _common_arguments(parser, DEFAULT_POSITION_CONTROLLER, "commands.txt")
    return parser


def build_velocity_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="teleop_cmd_vel", description="Run joints at velocities (deg/s) for durations (s)."
    )
    act = parser.add_mutually_exclusive_group()
    act.add_argument(
        "--joint",
        type=_joint_number,
        metavar="N",
        help="one joint, N = 1..7 (panda_jointN); needs --velocity and --duration",
    )
    act.add_argument(
        "--file",
        nargs="?",
        const="",
        metavar="PATH",
        help="blocks of joint_id,velocity_deg_s,duration_s (default: the package's config/vel_commands.txt)",
    )
    parser.add_argument("--velocity", type=_number, metavar="DEG_S", help="with --joint: velocity in deg/s")
    parser.add_argument(
        "--duration", type=_number, metavar="S", help=f"with --joint: duration in s (0, {MAX_DURATION_S:g}]"
    )
    _common_arguments(parser, DEFAULT_VELOCITY_CONTROLLER, "vel_commands.txt")
    return parser


def _refuse_unless(condition: bool, message: str) -> None:
    if not condition:
        raise TeleopInputError(message)


def _file_plan(args, default_name: str, loader, wait: bool) -> Plan:
    path = args.file or find_package_file(default_name)
    cmd_file = loader(path)
    if args.block is not None:
        count = len(cmd_file.blocks)
        _refuse_unless(args.block <= count, f"--block {args.block}: {path} has blocks 1..{count}")
        return Plan((cmd_file.blocks[args.block - 1],), (args.block,), wait)
    blocks = cmd_file.blocks
    return Plan(tuple(blocks), tuple(range(1, len(blocks) + 1)), wait or len(blocks) > 1)


def _common_checks(args) -> None:
    has_file = args.file is not None
    _refuse_unless(args.block is None or has_file, "--block needs --file")
    _refuse_unless(not args.all or has_file, "--all needs --file")
    _refuse_unless(not (args.all and args.block is not None), "give either --block or --all")
    _refuse_unless(args.timeout is None or args.wait or has_file, "--timeout needs --wait")


def plan_position(args, limits: JointLimits = FCI_LIMITS, loader=load_position_commands) -> Plan | None:
    """Turn parsed teleop_cmd arguments into validated goals; None means the interactive menu."""
    _common_checks(args)
    _refuse_unless(args.position is None or args.joint is not None, "--position needs --joint N")
    _refuse_unless(args.seed is None or args.random, "--seed needs --random")
    _refuse_unless(args.max_offset is None or args.random, "--max-offset needs --random")
    _refuse_unless(
        args.velocity is None or args.file is None, "--velocity cannot be used with --file (speeds come from the file)"
    )
    speed = DEFAULT_SPEED_DEG_S if args.velocity is None else args.velocity
    if args.start_pose:
        return Plan((start_pose_goal(speed, limits),), None, args.wait)
    if args.joint is not None:
        _refuse_unless(args.position is not None, f"--joint {args.joint} needs --position DEG")
        return Plan((position_goal([PositionCommand(args.joint - 1, args.position, speed)], limits),), None, args.wait)
    if args.positions is not None:
        return Plan((all_joints_goal(args.positions, speed, limits),), None, args.wait)
    if args.random:
        rng = random.Random(args.seed)
        max_offset = RANDOM_MAX_OFFSET_DEG if args.max_offset is None else args.max_offset
        goal = random_position_goal(rng, max_offset, speed_deg_s=args.velocity, limits=limits)
        return Plan((goal,), None, args.wait)
    if args.file is not None:
        return _file_plan(args, POSITION_FILE, lambda p: loader(p, limits), args.wait)
    return None


def plan_velocity(args, limits: JointLimits = FCI_LIMITS, loader=load_velocity_commands) -> Plan | None:
    """Turn parsed teleop_cmd_vel arguments into validated commands; None means the interactive menu."""
    _common_checks(args)
    if args.joint is None:
        _refuse_unless(args.velocity is None and args.duration is None, "--velocity and --duration need --joint N")
    if args.joint is not None:
        _refuse_unless(
            args.velocity is not None and args.duration is not None,
            f"--joint {args.joint} needs --velocity DEG_S and --duration S",
        )
        cmd = VelocityCommand(args.joint - 1, args.velocity, args.duration)
        return Plan((velocity_goal([cmd], limits),), None, args.wait)
    if args.file is not None:
        return _file_plan(args, VELOCITY_FILE, lambda p: loader(p, limits), args.wait)
    return None


# ---------------------------------------------------------------------------------------
# ROS (thin): node, publisher, subscribers.  Nothing below is used by the unit tests.


def _status_topic(controller: str) -> str:
    return "/" + controller.strip("/") + "/status"


class _RosSession:
    """One node with the command publisher and the subscribers a tool needs."""

    def __init__(
        self,
        node_name: str,
        topic: str,
        ros_argv: list[str],
        *,
        status_topic: str | None = None,
        joint_states: bool = False,
    ):
        import rosgraph
        import rospy
        from sensor_msgs.msg import JointState

        if not rosgraph.is_master_online():
            raise TeleopRuntimeError(f"no ROS master at {rosgraph.get_master_uri()}: start roscore or the simulation")
        self._rospy = rospy
        rospy.init_node(node_name, argv=ros_argv)
        with warnings.catch_warnings():
            # queue_size=None publishes synchronously: the goal is on the wire when publish() returns.
            warnings.simplefilter("ignore", SyntaxWarning)
            self._pub = rospy.Publisher(topic, JointState, queue_size=None)
        self.topic = self._pub.resolved_name
        self._cond = threading.Condition()
        self._status = None
        self._status_time = 0.0
        self._status_count = 0
        self._joints: dict[str, float] | None = None
        self._status_sub = None
        self._status_problem = "no status topic"
        self.status_topic = status_topic
        if status_topic:
            # Subscribed from the start so no status is missed; only --wait needs it.
            try:
                from franka_robot_controller_pi.msg import JointGoalStatus
            except ImportError as exc:
                self._status_problem = f"cannot wait on {status_topic}: messages not built ({exc}); run make setup"
            else:
                self._status_sub = rospy.Subscriber(status_topic, JointGoalStatus, self._on_status, queue_size=10)
        if joint_states:
            rospy.Subscriber("joint_states", JointState, self._on_joint_states, queue_size=1)

    def _on_status(self, msg) -> None:
        with self._cond:
            self._status = msg
            self._status_time = self._rospy.get_time()
            self._status_count += 1
            self._cond.notify_all()

    def _on_joint_states(self, msg) -> None:
        with self._cond:
            self._joints = {n: math.degrees(p) for n, p in zip(msg.name, msg.position)}
            self._cond.notify_all()

    def _wait(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        with self._cond:
            while not predicate():
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self._rospy.is_shutdown():
                    return False
                self._cond.wait(min(remaining, 0.05))
        return True

    def wait_connected(self, timeout: float, need_status: bool = False) -> None:
        """Wait for the controller's subscriber (and, if ``need_status``, its status publisher)."""
        if not self._wait(lambda: self._pub.get_num_connections() > 0, timeout):
            raise TeleopRuntimeError(
                f"nothing subscribed to {self.topic} within {timeout:g} s: is the controller running?"
            )
        if not need_status:
            return
        if self._status_sub is None:
            raise TeleopRuntimeError(self._status_problem)
        if not self._wait(lambda: self._status_sub.get_num_connections() > 0, timeout):
            raise TeleopRuntimeError(
                f"no publisher on {self.status_topic} within {timeout:g} s: is that controller running?"
            )

    def now(self) -> float:
        return self._rospy.get_time()

    def publish(self, msg) -> None:
        msg.header.stamp = self._rospy.Time.now()
        self._pub.publish(msg)

    def status_snapshot(self):
        with self._cond:
            return self._status, self._status_count

    def wait_status(self, predicate, after_count: int, timeout: float):
        """(status, ROS receive time) of the first status after ``after_count`` satisfying predicate."""
        found = []

        def check() -> bool:
            if self._status_count > after_count and self._status is not None and predicate(self._status):
                found.append((self._status, self._status_time))
                return True
            return False

        return found[0] if self._wait(check, timeout) else None

    def joint_positions_deg(self, timeout: float) -> dict[str, float] | None:
        self._wait(lambda: self._joints is not None, timeout)
        with self._cond:
            return dict(self._joints) if self._joints is not None else None

    def sleep_ros(self, duration: float, wall_timeout: float) -> bool:
        """Sleep ``duration`` of ROS time (sim time if used), bounded by wall time."""
        end = self.now() + duration
        deadline = time.monotonic() + wall_timeout
        while self.now() < end:
            if time.monotonic() > deadline or self._rospy.is_shutdown():
                return False
            time.sleep(0.01)
        return True

    def get_param(self, name: str, default):
        try:
            return self._rospy.get_param(name, default)
        except Exception:
            return default

    def close(self, reason: str = "done") -> None:
        self._rospy.signal_shutdown(reason)


def _divider(session: _RosSession, controller: str) -> float:
    value = session.get_param("/" + controller.strip("/") + "/acceleration_divider", DEFAULT_ACCELERATION_DIVIDER)
    try:
        value = float(value)
    except (TypeError, ValueError):
        return DEFAULT_ACCELERATION_DIVIDER
    return value if math.isfinite(value) and value > 0 else DEFAULT_ACCELERATION_DIVIDER


class _PositionRunner:
    def __init__(self, args, ros_argv, out=print):
        self.args = args
        self.ros_argv = ros_argv
        self.out = out
        self.session: _RosSession | None = None

    def _session(self) -> _RosSession:
        if self.session is None:
            status = _status_topic(self.args.controller)
            self.session = _RosSession(POSITION_NODE, self.args.topic, self.ros_argv, status_topic=status)
        return self.session

    def execute(self, goals: Sequence[CommandBlock], numbers: Sequence[int] | None, wait: bool) -> bool:
        s = self._session()
        s.wait_connected(self.args.connect_timeout, need_status=wait)
        divider = _divider(s, self.args.controller)
        rows: list[ResultRow] = []
        for i, goal in enumerate(goals):
            number = numbers[i] if numbers else None
            baseline, count = s.status_snapshot()
            t0 = s.now()
            s.publish(position_message(goal))
            self.out("sent " + describe_goal(goal, number))
            if not wait:
                continue
            start = {c.name: status_measured_deg(baseline, c.name) for c in goal.commands} if baseline else None
            if start and any(v is None for v in start.values()):
                start = None
            timeout = self.args.timeout or auto_timeout(estimate_position_time(goal, start, divider=divider))
            got = s.wait_status(lambda st, g=goal: status_reached_goal(st, g), count, timeout)
            if got is None:
                if rows:
                    self.out(format_results_table(rows))
                latest, _ = s.status_snapshot()
                detail = "no status received" if latest is None else f"goal_reached={latest.goal_reached}"
                what = "goal" if number is None else f"block {number}"
                raise TeleopRuntimeError(f"{what} not reached within {timeout:.1f} s ({detail} on {s.status_topic})")
            status, t_reached = got
            rows.extend(result_rows(goal, status, t_reached - t0, number))
            self.out(f"reached in {t_reached - t0:.2f} s")
        if wait and rows:
            self.out(format_results_table(rows))
        return True

    def close(self) -> None:
        if self.session is not None:
            self.session.close()


class _VelocityRunner:
    def __init__(self, args, ros_argv, out=print):
        self.args = args
        self.ros_argv = ros_argv
        self.out = out
        self.session: _RosSession | None = None

    def _session(self) -> _RosSession:
        if self.session is None:
            self.session = _RosSession(VELOCITY_NODE, self.args.topic, self.ros_argv, joint_states=True)
        return self.session

    def execute(self, goals: Sequence[CommandBlock], numbers: Sequence[int] | None, wait: bool) -> bool:
        s = self._session()
        s.wait_connected(self.args.connect_timeout)
        divider = _divider(s, self.args.controller)
        joints = s.joint_positions_deg(self.args.connect_timeout)
        if joints is not None and all(n in joints for n in JOINT_NAMES):
            check_velocity_plan([joints[n] for n in JOINT_NAMES], goals, divider=divider, numbers=numbers)
        else:
            self.out("warning: no joint_states received; displacement not checked against the limits here")
        rows: list[VelocityResultRow] = []
        for i, goal in enumerate(goals):
            number = numbers[i] if numbers else None
            before = s.joint_positions_deg(0.0)
            s.publish(velocity_message(goal))
            self.out("sent " + describe_goal(goal, number))
            if not wait:
                continue
            duration = velocity_motion_time(goal, divider=divider) + VELOCITY_SETTLE_S
            wall = self.args.timeout or auto_timeout(duration)
            if not s.sleep_ros(duration, wall):
                raise TeleopRuntimeError(f"ROS time did not advance {duration:.2f} s within {wall:.1f} s of wall time")
            after = s.joint_positions_deg(0.0)
            for c in goal.commands:
                rows.append(
                    VelocityResultRow(
                        c.name,
                        c.velocity_deg_s,
                        c.duration_s,
                        before.get(c.name) if before else None,
                        after.get(c.name) if after else None,
                        number,
                    )
                )
            self.out(f"done after {duration:.2f} s")
        if wait and rows:
            self.out(format_velocity_table(rows))
        return True

    def close(self) -> None:
        if self.session is not None:
            self.session.close()


def _error(prog: str, exc: BaseException) -> None:
    print(f"{prog}: error: {exc}", file=sys.stderr)


def _exit_code(exc: SystemExit) -> int:
    return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_REFUSED)


def _input(prompt: str) -> str:
    return input(prompt)


def _main(prog, argv, build_parser, plan_fn, runner_cls, run_menu) -> int:
    args_list, ros_argv = split_ros_args(argv)
    try:
        args = build_parser().parse_args(args_list)
    except SystemExit as exc:
        return _exit_code(exc)
    try:
        plan = plan_fn(args)
    except (TeleopInputError, CommandFileError, FileNotFoundError) as exc:
        _error(prog, exc)
        return EXIT_REFUSED
    runner = runner_cls(args, ros_argv)

    def execute(goals, numbers, wait) -> bool:
        try:
            return runner.execute(goals, numbers, wait)
        except (TeleopInputError, TeleopRuntimeError) as exc:
            _error(prog, exc)
            return False

    try:
        if plan is None:
            return run_menu(_input, print, execute, args)
        runner.execute(plan.goals, plan.numbers, plan.wait)
        return EXIT_OK
    except TeleopInputError as exc:
        _error(prog, exc)
        return EXIT_REFUSED
    except TeleopRuntimeError as exc:
        _error(prog, exc)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print(file=sys.stderr)
        return 130
    finally:
        runner.close()


def main_position(argv: Sequence[str] | None = None) -> int:
    """Entry point of scripts/teleop_cmd (node franka_robot_teleop)."""
    return _main(
        "teleop_cmd",
        argv,
        build_position_parser,
        plan_position,
        _PositionRunner,
        lambda read, write, execute, args: run_position_menu(read, write, execute, rng=random.Random(), wait=args.wait),
    )


def main_velocity(argv: Sequence[str] | None = None) -> int:
    """Entry point of scripts/teleop_cmd_vel (node franka_robot_velocity_teleop)."""
    return _main(
        "teleop_cmd_vel",
        argv,
        build_velocity_parser,
        plan_velocity,
        _VelocityRunner,
        lambda read, write, execute, args: run_velocity_menu(read, write, execute, wait=args.wait),
    )
