"""Shared plumbing of the controllers: parameters, the command subscriber, the status topic
and a background publisher, so that ``update()`` never blocks, logs or reads parameters.

* Parameters are read once in ``init`` and validated; a bad value raises ControllerError
  naming the parameter and the value.
* Commands (sensor_msgs/JointState) are parsed in the subscriber thread
  (:mod:`..joint_command`); a rejected message changes nothing and is logged once per cause,
  then at most every 5 s per cause with a count (:class:`..rejections.RejectionLog`: a flood of
  bad input is not a flood of log lines).  Accepted commands are merged into a
  :class:`CommandTable` and the snapshot goes to the loop through a :class:`RealtimeBuffer`.
  The subscription asks for TCP_NODELAY (each command on the wire at once).
* Publishing: ``update()`` hands a snapshot to a :class:`BackgroundPublisher`, whose thread
  builds and publishes the message; the thread starts in ``starting`` and stops in
  ``stopping``/``aborting``.
"""

from __future__ import annotations

import importlib
import logging
import math
import re
import threading
import time as _time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..control.controller_interface import ControllerBase, ControllerError
from ..control.realtime_buffer import RealtimeBuffer
from ..hardware import fci
from ..panda.limits import FCI_LIMITS, JOINT_NAMES, NUM_JOINTS
from .joint_command import CommandError, CommandTable
from .rejections import RejectionLog

LOGGER = logging.getLogger("franka_robot_controller_pi.controllers")

#: Where the position controllers take goals (the paper's topic) and where the velocity
#: controller takes its commands by default: a topic of its own, so that a goal of one kind
#: never reaches a controller of the other (``command_topic`` may still name the shared one).
DEFAULT_COMMAND_TOPIC = "/franka_robot/teleop_cmd"
VELOCITY_COMMAND_TOPIC = "/franka_robot/teleop_cmd_vel"
#: Shortest interval (s) between two status messages that only report a new goal_seq: a flood of
#: goals (one per cycle) would otherwise publish the status at 1 kHz.
SEQ_STATUS_INTERVAL = 0.01
#: Longest period the motion generators integrate in one cycle (s); a longer gap (a paused
#: simulation) is not turned into a jump of the command.  The longest period of a motion the
#: robot goes on with: 19 lost packets and the received one (the 20th lost in a row is a
#: communication reflex).  A shorter clamp would leave the command behind the robot's
#: extrapolation of the lost packets after a late cycle: a step backwards (docs/FLOOD.md).
MAX_PERIOD = fci.MAX_CONSECUTIVE_LOST * fci.DT
_MISSING = object()


# ---------------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------------


def _bad(nh, name: str, value, why: str) -> ControllerError:
    return ControllerError(f"parameter {nh.resolve(name)} = {value!r}: {why}")


def param_float(nh, name: str, default: float, lo: float, hi: float, lo_open: bool = True) -> float:
    """A finite number in (lo, hi] (or [lo, hi] with ``lo_open=False``)."""
    value = nh.get_param(name, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _bad(nh, name, value, "must be a number")
    x = float(value)
    low_ok = x > lo if lo_open else x >= lo
    if not (math.isfinite(x) and low_ok and x <= hi):
        raise _bad(nh, name, value, f"must be in {'(' if lo_open else '['}{lo}, {hi}]")
    return x


def param_bool(nh, name: str, default: bool) -> bool:
    value = nh.get_param(name, default)
    if not isinstance(value, bool):
        raise _bad(nh, name, value, "must be true or false")
    return value


def param_str(nh, name: str, default: str) -> str:
    value = nh.get_param(name, default)
    if not isinstance(value, str) or not value.strip() or any(c.isspace() for c in value):
        raise _bad(nh, name, value, "must be a non-empty name without spaces")
    return value


#: Topics of the ROS graph and of this stack that no controller may take commands from.
RESERVED_TOPICS = frozenset({"/rosout", "/rosout_agg", "/clock", "/tf", "/tf_static", "/joint_states",
                             "/franka_state_controller/franka_states", "/franka_robot/target_pose"})
_TOPIC_NAME = re.compile(r"^[/A-Za-z][A-Za-z0-9_/]*$")  # ROS 1's legal names, without ~ (private)


def param_command_topic(controller_nh, root_nh, default: str) -> str:
    """``command_topic``: a legal ROS topic name, not a system or state topic (/rosout, /clock,
    /tf, /joint_states, ...) nor a controller's status topic; returned resolved."""
    value = param_str(controller_nh, "command_topic", default)
    if not _TOPIC_NAME.match(value) or "//" in value or value.endswith("/"):
        raise _bad(controller_nh, "command_topic", value,
                   "must be a ROS topic name (letters, digits, _ and /, starting with a letter or /)")
    resolved = root_nh.resolve(value)
    if resolved in RESERVED_TOPICS or resolved.endswith("/status") or resolved.startswith("/controller_manager/"):
        raise _bad(controller_nh, "command_topic", value,
                   f"{resolved} carries other messages of the ROS graph or of this stack; choose a topic of its own "
                   f"(default {default})")
    return resolved


def param_joint_names(nh) -> list:
    """``joint_names``: exactly panda_joint1..7 (any order); returned in canonical order."""
    value = nh.get_param("joint_names", _MISSING)
    if value is _MISSING:
        raise ControllerError(f"parameter {nh.resolve('joint_names')} is not set; expected {list(JOINT_NAMES)}")
    if not isinstance(value, (list, tuple)) or not all(isinstance(n, str) for n in value):
        raise _bad(nh, "joint_names", value, "must be a list of joint names")
    if len(value) != NUM_JOINTS or set(value) != set(JOINT_NAMES):
        raise _bad(nh, "joint_names", value, f"must be exactly the {NUM_JOINTS} arm joints {list(JOINT_NAMES)}")
    return list(JOINT_NAMES)


def reconfigure_nonnegative(ctrl, config: dict, keys: tuple, sink: RealtimeBuffer) -> dict:
    """A dynamic_reconfigure callback's work for parameters that must be finite numbers >= 0.

    Accepted: ``ctrl.config`` becomes the new values (floats) and their tuple, in ``keys``
    order, is written to ``sink`` for the loop; ``config`` is returned.  Refused (one log line
    naming each bad value): nothing changes, and the returned config carries the values kept."""
    values = [config.get(k) for k in keys]
    bad = [k for k, v in zip(keys, values)
           if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0.0]
    if bad:
        LOGGER.error("%s: reconfigure rejected: %s must be finite numbers >= 0; kept %s", ctrl.name,
                     ", ".join(f"{k}={config.get(k)!r}" for k in bad), ctrl.config)
        out = dict(config)
        out.update(ctrl.config)
        return out
    ctrl.config = {k: float(v) for k, v in zip(keys, values)}
    sink.write(tuple(ctrl.config[k] for k in keys))
    return config


def sanitize_period(period: float) -> float:
    """period in [0, MAX_PERIOD]; NaN/inf/negative -> 0."""
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0.0):
        return 0.0
    return min(float(period), MAX_PERIOD)


def load_message(type_name: str):
    """The generated message class of ``type_name`` (``package/Name``, e.g.
    ``franka_msgs/FrankaState``), or None when the catkin devel space is not on the path (unit
    tests); then the topic is not advertised."""
    package, _, name = type_name.partition("/")
    try:
        module = importlib.import_module(f"{package}.msg")
        return getattr(module, name)
    except (ImportError, AttributeError):
        return None


def ros_time(seconds: float):
    """A genpy/rospy Time for ``seconds`` (clamped at 0)."""
    import genpy

    return genpy.Time.from_sec(max(float(seconds), 0.0))


# ---------------------------------------------------------------------------------------------
# Background publishing
# ---------------------------------------------------------------------------------------------


class BackgroundPublisher:
    """Publishes snapshots from a worker thread; ``submit`` never waits for the publisher.

    ``submit`` appends the snapshot to a bounded queue (``collections.deque``: appends and
    pops are atomic, no lock) and sets an event; the thread publishes everything queued, in
    order, then waits again.  A publisher that falls more than ``capacity`` snapshots behind
    loses the oldest ones (counted in :attr:`dropped`); in simulated time at full speed the
    loop can produce snapshots faster than the thread gets the interpreter, and a one-slot
    buffer would keep only the newest of them.

    ``lossless`` (simulated time): when ``lossless`` snapshots are queued, ``submit`` waits for
    the thread to catch up (at most ``LOSSLESS_WAIT_S`` each time) instead of letting the queue
    overflow: in simulated time nothing is real time, and a subscriber should see every state
    the robot went through at the configured rate, however busy the machine is.  In real time
    ``submit`` never waits.

    ``backlog`` (lossless only): a callable listing the ROS publishers' subscriber connections
    as ``(connection, queued, sent)``: messages waiting in rospy's queue for it, messages written
    to it so far (:func:`rospy_connections`).  rospy drops the oldest message of a connection
    whose queue is full, so before each publish the thread waits while a connection has
    ``backlog_limit`` or more queued: a subscriber slower than the simulation slows the
    simulation (through ``submit``) instead of losing messages.  A connection that takes no
    message for ``STALL_S`` while it has a backlog (a subscriber that stopped reading) is not
    waited for again until its backlog has drained: rospy's queue drops its oldest messages
    meanwhile; the other connections are waited for as before.
    """

    LOSSLESS_WAIT_S = 1.0
    STALL_S = 2.0
    POLL_S = 0.002

    def __init__(self, publish: Callable, name: str, capacity: int = 256, lossless: int = 0,
                 backlog: Optional[Callable[[], list]] = None, backlog_limit: int = 50):
        if lossless and not 0 < lossless < capacity:
            raise ValueError(f"lossless must be in (0, capacity={capacity}), got {lossless}")
        if backlog_limit < 1:
            raise ValueError(f"backlog_limit must be at least 1, got {backlog_limit}")
        self._publish = publish
        self._backlog = backlog if lossless else None
        self._backlog_limit = backlog_limit
        self._stalled: set = set()    # connections not waited for until their backlog drains
        self._progress: dict = {}     # connection -> (messages sent, when that count was first seen)
        self._stalls = 0
        self._name = name
        self._queue: deque = deque(maxlen=capacity)
        self._lossless = lossless
        self._drained = threading.Condition()
        self._event = threading.Event()
        self._stop: Optional[threading.Event] = None
        self._thread: Optional[threading.Thread] = None
        self._submitted = 0
        self._done = 0
        self._failures = 0
        self._dropped = 0

    @property
    def dropped(self) -> int:
        """Snapshots lost because the queue was full."""
        return self._dropped

    @property
    def stalls(self) -> int:
        """How often a connection with a backlog took nothing for STALL_S (a subscriber not reading)."""
        return self._stalls

    def start(self) -> None:
        if self._thread is not None and self._thread.is_alive() and self._stop is not None and not self._stop.is_set():
            return
        self._queue.clear()
        self._stalled.clear()
        self._progress.clear()
        self._stop = threading.Event()
        self._done = self._submitted
        self._thread = threading.Thread(target=self._run, args=(self._stop,), name=self._name, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Ask the thread to exit (does not wait: stopping() runs in the control loop)."""
        if self._stop is not None:
            self._stop.set()
        self._event.set()

    def submit(self, snapshot) -> None:
        if self._lossless and len(self._queue) >= self._lossless and self.running:
            with self._drained:
                self._event.set()
                self._drained.wait_for(lambda: len(self._queue) < self._lossless or not self.running,
                                       self.LOSSLESS_WAIT_S)
        self._submitted += 1
        if len(self._queue) == self._queue.maxlen:
            self._dropped += 1  # the append below pushes the oldest out
        self._queue.append((self._submitted, snapshot))
        self._event.set()

    def _run(self, stop: threading.Event) -> None:
        while not stop.is_set():
            self._event.wait(0.2)
            self._event.clear()
            while not stop.is_set():
                try:
                    seq, snapshot = self._queue.popleft()
                except IndexError:
                    break
                if self._lossless:
                    with self._drained:
                        self._drained.notify_all()
                if self._backlog is not None:
                    self._wait_for_subscribers(stop)
                    if stop.is_set():
                        break
                try:
                    self._publish(snapshot)
                except Exception as exc:  # noqa: BLE001 - the loop must survive a bad publish
                    self._failures += 1
                    if self._failures == 1 or self._failures % 1000 == 0:
                        LOGGER.error("%s: publishing failed (%d times): %s", self._name, self._failures, exc)
                self._done = seq

    def _wait_for_subscribers(self, stop: threading.Event) -> None:
        """Until every connection not stalled has fewer than ``backlog_limit`` messages queued."""
        try:
            while not stop.is_set():
                now = _time.monotonic()
                conns = self._backlog()
                present = {conn for conn, _, _ in conns}
                self._progress = {c: v for c, v in self._progress.items() if c in present}
                self._stalled &= present
                waiting = False
                for conn, queued, sent in conns:
                    if queued < self._backlog_limit:
                        self._progress.pop(conn, None)
                        if conn in self._stalled:
                            self._stalled.discard(conn)
                            LOGGER.info("%s: a subscriber that had stopped reading has caught up", self._name)
                        continue
                    if conn in self._stalled:
                        continue
                    seen = self._progress.get(conn)
                    if seen is None or seen[0] != sent:
                        self._progress[conn] = (sent, now)  # it reads: wait for it
                        waiting = True
                    elif now - seen[1] >= self.STALL_S:
                        self._stalled.add(conn)
                        self._stalls += 1
                        if self._stalls == 1 or self._stalls % 100 == 0:
                            LOGGER.warning("%s: a subscriber has taken no message for %.1f s with %d queued (stall "
                                           "%d): not waiting for it until it catches up; rospy drops its oldest "
                                           "messages meanwhile", self._name, self.STALL_S, queued, self._stalls)
                    else:
                        waiting = True
                if not waiting:
                    return
                _time.sleep(self.POLL_S)
        except Exception as exc:  # noqa: BLE001 - a failing probe must not stop the publishing
            self._backlog = None
            LOGGER.error("%s: cannot read the publishers' queues (%s); not waiting for subscribers", self._name, exc)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def flush(self, timeout: float = 2.0) -> bool:
        """Wait until every submitted snapshot was published or superseded (tests, shutdown)."""
        deadline = _time.monotonic() + timeout
        while self._done < self._submitted:
            if not self.running or _time.monotonic() > deadline:
                return False
            _time.sleep(0.0005)
        return True


def rospy_connections(*publishers) -> list:
    """``(connection, queued, sent)`` for every subscriber connection of these rospy publishers
    that has a queue (publishers made with a ``queue_size``); objects that are not rospy
    publishers, and closed ones, have none.

    rospy keeps a queue per connection (``QueuedConnection``) whose writer thread takes the whole
    queue at once: ``queued`` counts the messages not yet handed to that thread, ``sent`` the
    messages written to the socket so far (the transport's ``stat_num_msg``), which stops
    growing when the subscriber stops reading and its socket is full.
    """
    out = []
    for pub in publishers:
        impl = getattr(pub, "impl", None)
        for conn in list(getattr(impl, "connections", None) or ()):
            queue = getattr(conn, "_queue", None)
            if isinstance(queue, list):
                out.append((conn, len(queue), int(getattr(conn, "stat_num_msg", 0))))
    return out


# ---------------------------------------------------------------------------------------------
# Status of the position controllers
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GoalStatus:
    """What ``<controller>/status`` reports (JointGoalStatus), also kept as ``controller.status``."""

    stamp: float
    goal: np.ndarray
    commanded: np.ndarray
    measured: np.ndarray
    active: bool
    goal_reached: bool
    goal_seq: int


def _status_message_builder(msg_cls, controller: str) -> Callable:
    names = list(JOINT_NAMES)

    def build(st: GoalStatus):
        msg = msg_cls()
        msg.header.stamp = ros_time(st.stamp)
        msg.controller = controller
        msg.name = names
        msg.goal = [float(x) for x in st.goal]
        msg.commanded = [float(x) for x in st.commanded]
        msg.measured = [float(x) for x in st.measured]
        msg.active = bool(st.active)
        msg.goal_reached = bool(st.goal_reached)
        msg.goal_seq = int(st.goal_seq) % (1 << 32)
        return msg

    return build


# ---------------------------------------------------------------------------------------------
# Controllers driven by a JointState command topic
# ---------------------------------------------------------------------------------------------


class TopicCommandController(ControllerBase):
    """Base of the controllers commanded on ``command_topic``.

    Subclasses set ``command_interface``, ``parse`` (a function msg, limits -> goal) and, if
    not the position topic, ``default_command_topic``,
    implement ``_init_motion(controller_nh)``, ``_start_motion(q)``, ``_apply(snapshot,
    joints)`` and ``_command(q, period)``, and call ``_init_topic_controller`` from ``init``.
    """

    command_interface: type = None
    parse: Callable = None
    default_command_topic = DEFAULT_COMMAND_TOPIC
    limits = FCI_LIMITS

    def __init__(self):
        super().__init__()
        self.handles: list = []
        self.command_topic = self.default_command_topic
        self._running = False
        self._table = CommandTable()
        self._commands = RealtimeBuffer()
        self._callback_lock = threading.Lock()
        self._applied = np.zeros(NUM_JOINTS, dtype=np.int64)
        self.goal_seq = 0
        self.rejected = 0  # messages rejected so far (tests, diagnostics)
        self.last_rejection: Optional[str] = None
        self.rejections = RejectionLog(self._log_rejection)
        self._q = np.zeros(NUM_JOINTS)
        self._subscriber = None

    # -- init ---------------------------------------------------------------------------------
    def _init_topic_controller(self, robot_hw, root_nh, controller_nh) -> None:
        iface = self.require(robot_hw, self.command_interface)
        names = param_joint_names(controller_nh)
        self.handles = [iface.get_handle(n) for n in names]
        self.command_topic = param_command_topic(controller_nh, root_nh, self.default_command_topic)
        self._init_motion(controller_nh)
        from sensor_msgs.msg import JointState

        self._subscriber = root_nh.subscribe(self.command_topic, JointState, self._on_command, queue_size=10,
                                             tcp_nodelay=True)

    # -- subscriber thread --------------------------------------------------------------------
    def _log_rejection(self, line: str) -> None:
        LOGGER.warning("%s: rejected command on %s: %s", self.name or type(self).__name__, self.command_topic, line)

    def _on_command(self, msg) -> None:
        if not self._running:
            return
        try:
            goal = type(self).parse(msg, self.limits)
        except CommandError as exc:
            text = str(exc)
            with self._callback_lock:
                self.rejected += 1
                self.last_rejection = text
            self.rejections.reject(exc.cause, text)
            return
        # rospy runs one callback thread per publisher connection: merge and hand over under
        # one lock, so snapshots reach the loop in the order of their sequence numbers.
        with self._callback_lock:
            self._commands.write(self._merge(goal))

    def _merge(self, goal):
        return self._table.merge(goal.joints, *self._goal_values(goal))

    def _goal_values(self, goal) -> tuple:  # pragma: no cover - overridden
        raise NotImplementedError

    # -- loop ---------------------------------------------------------------------------------
    def _read_positions(self) -> np.ndarray:
        q = self._q
        for i, h in enumerate(self.handles):
            q[i] = h.get_position()
        return q

    def _take_commands(self) -> None:
        snap = self._commands.take()
        if snap is None:
            return
        joints = snap.changed(self._applied)
        self._applied = np.array(snap.joint_seq)
        self.goal_seq = snap.seq
        if joints.size:
            self._apply(snap, joints)

    def _begin(self) -> None:
        """Forget commands that arrived before this start; accept new ones."""
        pending = self._commands.peek()
        self._commands.clear()
        if pending is not None:
            self._applied = np.array(pending.joint_seq)
            self.goal_seq = pending.seq
        self._running = True

    def _end(self) -> None:
        self._running = False


class PositionGoalController(TopicCommandController):
    """A position controller with goals from the topic and status on ``<name>/status``."""

    def __init__(self):
        super().__init__()
        self.goal_tolerance = 0.0
        self.status_rate = 10.0
        self.status: Optional[GoalStatus] = None
        self.status_publisher: Optional[BackgroundPublisher] = None
        self._status_pub = None
        self._status_build = None
        self._next_status = 0.0
        self._last_flags = None
        self._last_seq = -1
        self._last_submit = -math.inf

    def _goal_values(self, goal) -> tuple:
        return goal.positions, goal.speeds

    def _init_status(self, controller_nh, default_tolerance: float) -> None:
        self.goal_tolerance = param_float(controller_nh, "goal_tolerance", default_tolerance, 0.0, 0.1)
        self.status_rate = param_float(controller_nh, "status_rate", 10.0, 0.0, 1000.0)
        msg_cls = load_message("franka_robot_controller_pi/JointGoalStatus")
        if msg_cls is not None:
            self._status_pub = controller_nh.advertise("status", msg_cls, queue_size=10)
            self._status_build = _status_message_builder(msg_cls, self.name)
        self.status_publisher = BackgroundPublisher(self._publish_status, f"{self.name or 'controller'}_status")

    def _publish_status(self, st: GoalStatus) -> None:
        if self._status_pub is not None:
            self._status_pub.publish(self._status_build(st))

    def _start_status(self, time: float) -> None:
        self._next_status = time
        self._last_flags = None
        self._last_seq = -1
        self._last_submit = -math.inf
        self.status_publisher.start()

    def _report(self, time: float, goal, commanded, measured, active: bool, reached: bool) -> None:
        st = GoalStatus(float(time), goal.copy(), commanded.copy(), measured.copy(), active, reached, self.goal_seq)
        self.status = st
        flags = (active, reached)
        # A change of active / goal_reached goes out at once; a new goal that changes neither (a
        # stream of goals, up to one per cycle) at most every SEQ_STATUS_INTERVAL; else status_rate.
        if (flags != self._last_flags or time >= self._next_status
                or (self.goal_seq != self._last_seq and time >= self._last_submit + SEQ_STATUS_INTERVAL)):
            self._last_flags = flags
            self._last_seq = self.goal_seq
            self._last_submit = time
            self._next_status = time + 1.0 / self.status_rate
            self.status_publisher.submit(st)

    def within_tolerance(self, goal, measured) -> bool:
        """Every joint within goal_tolerance of its goal (a NaN is not).  A loop over the 7 values:
        4x quicker than numpy's subtract, abs and all, in the 1 kHz update."""
        tol = self.goal_tolerance
        for g, m in zip(np.asarray(goal).tolist(), np.asarray(measured).tolist()):
            if not abs(g - m) <= tol:
                return False
        return True

    def stopping(self, time: float) -> None:
        self._end()
        if self.status_publisher is not None:
            self.status_publisher.stop()

    def aborting(self, time: float) -> None:
        self.stopping(time)


# ---------------------------------------------------------------------------------------------
# Handles of the franka_example_controllers-style controllers
# ---------------------------------------------------------------------------------------------


def franka_handle(robot_hw, controller_nh, iface_type, suffix: str, arm_id: str):
    """The ``<arm_id>_<suffix>`` handle of a franka_hw interface; ControllerError naming arm_id."""
    from ..hardware.hardware_interface import HardwareInterfaceError

    iface = robot_hw.get(iface_type)
    if iface is None:
        raise ControllerError(f"robot hardware has no {iface_type.type_name}")
    try:
        return iface.get_handle(f"{arm_id}_{suffix}")
    except HardwareInterfaceError as exc:
        raise ControllerError(f"parameter {controller_nh.resolve('arm_id')} = {arm_id!r}: {exc}") from None


def joint_handles(robot_hw, controller_nh, iface_type) -> list:
    """Handles of ``joint_names`` (the 7 arm joints, canonical order) on ``iface_type``."""
    iface = robot_hw.get(iface_type)
    if iface is None:
        raise ControllerError(f"robot hardware has no {iface_type.type_name}")
    return [iface.get_handle(n) for n in param_joint_names(controller_nh)]


class BackgroundLogger(BackgroundPublisher):
    """Log lines built from snapshots in a thread (no logging in update())."""

    def __init__(self, logger: logging.Logger, format_fn: Callable, name: str):
        super().__init__(lambda snap: logger.info("%s", format_fn(snap)), name)
