"""The ``franka_control`` node: simulated Panda + controller manager in one 1 kHz loop.

Each cycle: ``hw.read`` -> ``cm.update`` -> ``hw.write`` -> ``hw.step``.  Serves
ros_control's controller_manager services under ``/controller_manager``, the
ErrorRecovery action at ``/franka_control/error_recovery`` and franka_control's set_*
services (:mod:`franka_services`); in simulated time it publishes ``/clock``.  Parameters
(private, set by launch/franka_sim.launch):

* ``~gui`` (false): PyBullet GUI window instead of DIRECT; without an X display the node
  refuses to start, saying so (PyBullet would end the process with "cannot connect to X server").
* ``~sim_time`` (false): run on simulated time and publish /clock (use_sim_time must be set).
* ``~realtime`` (paced): without sim_time, how the loop keeps to the wall clock.  ``paced``: exact
  1 ms robot cycles paced to the wall clock; a host stall (another process, a swapped-out page)
  only delays the robot, which then runs on (robot time falls behind the wall clock by the stall;
  nothing is lost).  ``strict``: the real robot's view: a cycle the loop is late for is a lost
  command packet (the robot extrapolates it), 20 in a row are a communication_constraints_violation
  reflex, and controllers get the robot's period (lost packets + 1 ms, as libfranka's).  A
  simulator's host stalls are not the robot's fault, so paced is the default; strict is for
  studying what lateness does to a real Panda.
* ``~speed`` (1.0): simulated-time pace, x real time; 0 = as fast as possible.
* ``~rate_limiting`` (true), ``~cutoff_frequency`` (100): libfranka's command processing.
* ``~internal_controller`` (franka_sim.yaml's, joint_impedance): what tracks Cartesian commands,
  joint_impedance or cartesian_impedance (franka_control_node.yaml's parameter).
* ``~sim_config``: path of franka_sim.yaml (gains, packet-loss injection).
* ``~clock_rate`` (100): in simulated time, /clock messages per wall second at most (the
  simulated clock still advances 1 ms per cycle; other nodes see it in these steps).
* ``~scene`` (""): path of a scene file (config/scene.yaml: table and objects, hardware/scene.py);
  empty: no objects.  Each object's pose is on TF as frame ``<name>`` (parent panda_link0).
* ``~scene_publish_rate`` (30): Hz of the simulated time at which the objects' poses are read
  and published (the launch file passes the state publish rate).
* ``~load_gripper`` (true): the Franka Hand: simulated fingers stepped with the arm and
  franka_gripper_node's actions and joint states under ``/franka_gripper``
  (:mod:`.gripper_server`, parameters from ``/franka_gripper/*``); false: a bare flange.
* ``~robot_ip``: accepted for compatibility with franka_control, unused.
* ``~arm_id`` (panda): franka_control's arm id; only ``panda`` (the simulated arm's joint prefix).
* ``~collision_config/{lower,upper}_{torque,force}_thresholds_{acceleration,nominal}``:
  franka_control_node.yaml's collision thresholds (config/franka_control_node.yaml).
* ``~stats_period`` (1.0): wall seconds between two loop statistics messages on
  ``~loop_stats`` (std_msgs/String, JSON: periods, late cycles, reflexes, memory; 0 = none).
* ``~realtime_config`` (auto): ``enforce`` runs the loop on SCHED_FIFO (see :mod:`.realtime`)
  and refuses to start if that is not permitted, as libfranka does; ``auto``: SCHED_FIFO in real
  time where permitted, else one warning and ordinary scheduling (simulated time: ordinary);
  ``ignore``: ordinary scheduling.  With SCHED_FIFO the memory mapped at start is locked.
* ``~cpu_affinity`` (auto): ``auto`` puts every thread of the node on one CPU in simulated time
  without the GUI (the highest-numbered it may use; the interpreter lock's hand-overs between its
  threads then stay on that CPU, see :mod:`.realtime`) and leaves real time to the kernel;
  ``none``: never; a CPU number: that CPU, in either mode (in real time with a warning).
"""

from __future__ import annotations

import collections
import gc
import logging
import math
import sys
import threading
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Optional

from ..ros_timer import survive_time_jumps
from .clocks import RealTimeClock, SimTimeClock
from .loop_stats import GcWatch, LoopStats, encode, process_summary
from .realtime import (
    REALTIME_CONFIGS,
    cpu_affinity_target,
    demote_others,
    lock_memory,
    pin_threads,
    set_realtime,
    wants_realtime,
)

log = logging.getLogger("franka_robot_controller_pi.franka_control")

DT = 1e-3
#: At most this many robot milliseconds are stepped for one late cycle (20 lost packets in a row
#: already end the motion with communication_constraints_violation).
MAX_MISSED = 50
#: ``~realtime`` values (see the module docstring).
REALTIME_MODES = ("paced", "strict")
#: Stack size of every thread the node starts (bytes).
THREAD_STACK_SIZE = 2 * 1024 * 1024
#: Python thread switch interval for the node (s); see main().
SWITCH_INTERVAL = 2e-4


@dataclass(frozen=True)
class NodeConfig:
    gui: bool = False
    sim_time: bool = False
    realtime: str = "paced"
    speed: float = 1.0
    rate_limiting: bool = True
    cutoff_frequency: float = 100.0
    internal_controller: str = ""
    sim_config: str = ""
    clock_rate: float = 100.0
    stats_period: float = 1.0
    realtime_config: str = "auto"
    robot_ip: str = ""
    load_gripper: bool = True
    arm_id: str = "panda"
    scene: str = ""
    scene_publish_rate: float = 30.0
    cpu_affinity: str = "auto"

    @staticmethod
    def from_params(get) -> NodeConfig:
        """Build from a ``get(name, default)`` function (rospy.get_param on ~names); validated."""
        def as_bool(name, default):
            value = get(name, default)
            if isinstance(value, bool):
                return value
            if isinstance(value, str) and value.lower() in ("true", "false"):
                return value.lower() == "true"
            raise ValueError(f"parameter ~{name} must be true or false, got {value!r}")

        def as_float(name, default, lo, hi=math.inf):
            value = get(name, default)
            try:
                f = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"parameter ~{name} must be a number, got {value!r}") from None
            if not (math.isfinite(f) and lo <= f <= hi):
                raise ValueError(f"parameter ~{name} must be in [{lo}, {hi}], got {value!r}")
            return f

        def as_controller(value):
            if value in ("", None):
                return ""
            if value not in ("joint_impedance", "cartesian_impedance"):
                raise ValueError(f"parameter ~internal_controller must be joint_impedance or cartesian_impedance, "
                                 f"got {value!r}")
            return value

        def as_arm_id(value):
            if value != "panda":
                raise ValueError(f"parameter ~arm_id must be 'panda' (the simulated arm's joints are panda_joint1..7), "
                                 f"got {value!r}")
            return value

        def as_cpu_affinity(value):
            text = "auto" if value is None else str(value).strip().lower()
            if text in ("auto", "none") or text.isdigit():
                return text
            raise ValueError(f"parameter ~cpu_affinity must be auto, none or a CPU number, got {value!r}")

        realtime = get("realtime", "paced")
        if realtime not in REALTIME_MODES:
            raise ValueError(f"parameter ~realtime must be one of {', '.join(REALTIME_MODES)}, got {realtime!r}")

        realtime_config = str(get("realtime_config", "auto"))
        if realtime_config not in REALTIME_CONFIGS:
            raise ValueError(f"parameter ~realtime_config must be one of {', '.join(REALTIME_CONFIGS)}, "
                             f"got {realtime_config!r}")
        return NodeConfig(
            gui=as_bool("gui", False),
            sim_time=as_bool("sim_time", False),
            realtime=realtime,
            speed=as_float("speed", 1.0, 0.0, 1000.0),
            rate_limiting=as_bool("rate_limiting", True),
            cutoff_frequency=as_float("cutoff_frequency", 100.0, 1e-3),
            internal_controller=as_controller(get("internal_controller", "")),
            sim_config=str(get("sim_config", "") or ""),
            clock_rate=as_float("clock_rate", 100.0, 1.0, 1000.0),
            stats_period=as_float("stats_period", 1.0, 0.0, 3600.0),
            realtime_config=realtime_config,
            robot_ip=str(get("robot_ip", "") or ""),
            load_gripper=as_bool("load_gripper", True),
            arm_id=as_arm_id(get("arm_id", "panda")),
            scene=str(get("scene", "") or ""),
            scene_publish_rate=as_float("scene_publish_rate", 30.0, 1e-3, 1000.0),
            cpu_affinity=as_cpu_affinity(get("cpu_affinity", "auto")),
        )


class FrankaControlLoop:
    """The control loop without ROS: hardware, controller manager, reflex handling and
    error recovery.  The node and the benchmarks both drive it."""

    def __init__(self, hw, cm):
        self.hw = hw
        self.cm = cm
        self.time = 0.0
        self._recover = threading.Event()
        self._recovered = threading.Event()
        self.stopped = threading.Event()  # set when the loop has ended: waits on it give up
        self.stopped_by_reflex: list = []
        self.reflex_count = 0
        self._calls: collections.deque = collections.deque()  # (fn, result dict, Event) run between cycles
        self.stats = LoopStats()
        self.gc_watch = None  # a loop_stats.GcWatch: the collections of each window in summary()
        hw.on_reflex = self._on_reflex

    def _on_reflex(self, violations) -> None:
        # Called by hw.write inside the loop: stop every running controller (franka_control does
        # the same when libfranka throws), remember them for error recovery.
        self.reflex_count += 1
        stopped = self.cm.stop_all(self.time, commanding_only=True)
        if stopped:
            self.stopped_by_reflex = list(stopped)

    def cycle(self, time: float, period: float, missed: int = 0) -> None:
        """One control cycle.  ``missed``: robot milliseconds that passed without a command
        because the loop was late (real-time mode); the robot steps through them on its own,
        extrapolating the last command as libfranka does for lost packets, so the physics stays
        on the wall clock.  ``period`` (measured) goes to the statistics; the controllers get
        the robot's period, (missed + 1) ms, as libfranka's franka::Duration (ms resolution):
        a controller that advanced by the measured period instead would send a command ahead
        of or behind the extrapolated one, a step the rate limiter chases with full jerk."""
        self.time = time
        if self._recover.is_set():
            self._recover.clear()
            self.hw.clear_errors()
            self._recovered.set()
        while self._calls:
            self._run_call(*self._calls.popleft())
        for k in range(missed):
            t_k = time - (missed - k) * DT
            self.hw.read(t_k, DT)
            self.hw.write(t_k, DT, lost=True)
            self.hw.step()
        robot_period = (missed + 1) * DT
        self.hw.read(time, robot_period)
        self.cm.update(time, robot_period)
        self.hw.write(time, robot_period)
        self.hw.step()
        self.stats.record(time, period, missed)

    def rejected_commands(self) -> int:
        """Commands rejected so far by the loaded controllers (from another thread)."""
        total = 0
        for name in self.cm.loaded_names():
            total += int(getattr(self.cm.get_controller(name), "rejected", 0) or 0)
        return total

    def summary(self) -> dict:
        """The loop statistics since the previous call (another thread): LoopStats.summary with
        reflexes, running controllers, rejected commands, memory and threads."""
        extra = process_summary()
        if self.gc_watch is not None:
            extra.update(self.gc_watch.window())
        extra.update(reflexes=self.reflex_count, running=self.cm.running_names(),
                     rejected_commands=self.rejected_commands(), threads=threading.active_count())
        return self.stats.summary(extra)

    @staticmethod
    def _run_call(fn, result: dict, done: threading.Event) -> None:
        try:
            result["value"] = fn()
        except Exception as exc:  # noqa: BLE001 - handed to the caller; the loop goes on
            result["error"] = exc
        done.set()

    def call_in_loop(self, fn, timeout: float = 5.0):
        """From another thread: run ``fn()`` in the loop thread between two cycles (so it never
        sees half a cycle) and return its value; its exception is raised here.  TimeoutError if
        the loop did not run it within ``timeout`` s (it is then not run at all)."""
        result: dict = {}
        done = threading.Event()
        entry = (fn, result, done)
        self._calls.append(entry)
        end = _time.monotonic() + timeout
        while not done.wait(0.05):
            if self.stopped.is_set() or _time.monotonic() > end:
                try:
                    self._calls.remove(entry)
                except ValueError:  # taken by the loop just now: wait for it
                    done.wait()
                    break
                raise TimeoutError(f"the control loop did not run within {timeout:g} s")
        if "error" in result:
            raise result["error"]
        return result.get("value")

    def wait_for_rest(self, timeout: float) -> bool:
        """From another thread: wait (wall clock) until the arm is at rest; False on timeout or
        when the loop stops."""
        is_moving = getattr(self.hw, "is_moving", None)
        end = _time.monotonic() + timeout
        while callable(is_moving) and is_moving():
            if _time.monotonic() > end or self.stopped.is_set():
                return False
            _time.sleep(0.005)
        return True

    def recover(self, timeout: float = 5.0) -> tuple:
        """franka_control's error recovery, from another thread; returns (ok, one-line message).

        No error: succeed at once (franka_ros#316).  In a reflex: wait for the arm to come to
        rest, clear the errors between two cycles, then restart the controllers the reflex
        stopped with a STRICT switch; fail, saying why, if any step does not happen in time.
        """
        if not self.hw.has_errors():
            return True, "no error to recover from"
        # The reflex brakes the arm to rest first; clearing while it still moves could meet a
        # measured-state violation of that braking and fall straight back into a reflex.
        if not self.wait_for_rest(timeout):
            if self.stopped.is_set():
                return False, "the control loop did not run (it has stopped); errors not cleared"
            return False, f"the arm did not come to rest within {timeout:g} s; errors not cleared"
        if not self.request_recovery(timeout):
            if self.stopped.is_set():
                return False, "the control loop did not run (it has stopped); errors not cleared"
            return False, f"the control loop did not run within {timeout:g} s; errors not cleared"
        restart = [n for n in self.stopped_by_reflex if n in self.cm.loaded_names()]
        self.stopped_by_reflex = []
        if restart:
            res = self.cm.switch_controller(restart, [], 2, False, timeout)
            if not res.ok:
                return False, f"errors cleared, but restarting {', '.join(restart)} failed: {res.message}"
        return True, "errors cleared" + (f"; restarted {', '.join(restart)}" if restart else "")

    def request_recovery(self, timeout: float = 5.0) -> bool:
        """From another thread: clear the errors between two cycles; False if the loop did not run."""
        self._recovered.clear()
        self._recover.set()
        end = _time.monotonic() + timeout
        while not self._recovered.wait(0.05):
            if self.stopped.is_set() or _time.monotonic() > end:
                self._recover.clear()
                return False
        return True


class ErrorRecoveryServer:
    """``/franka_control/error_recovery``: franka_control's ErrorRecovery action."""

    def __init__(self, loop: FrankaControlLoop, ns: str = "/franka_control/error_recovery", timeout: float = 5.0):
        import actionlib
        from franka_msgs.msg import ErrorRecoveryAction

        self._loop = loop
        self._timeout = timeout
        self._server = actionlib.SimpleActionServer(ns, ErrorRecoveryAction, execute_cb=self._execute, auto_start=False)
        self._server.start()  # creates the status timer
        survive_time_jumps(self._server.action_server, name="error_recovery_status")

    def _execute(self, goal) -> None:
        from franka_msgs.msg import ErrorRecoveryResult

        ok, message = self._loop.recover(self._timeout)
        (log.info if ok else log.error)("error_recovery: %s", message)
        if ok:
            self._server.set_succeeded(ErrorRecoveryResult(), message)
        else:
            self._server.set_aborted(ErrorRecoveryResult(), message)


def make_clock(cfg: NodeConfig):
    """The loop's clock: simulated time (at ``speed``), paced real time (exact 1 ms cycles paced
    to the wall clock, robot time starting at the wall time), or strict real time (measured)."""
    if cfg.sim_time:
        return SimTimeClock(DT, cfg.speed)
    if cfg.realtime == "paced":
        return SimTimeClock(DT, 1.0, start=_time.time())
    return RealTimeClock(DT)


def missed_cycles(cfg: NodeConfig, period: float) -> int:
    """Robot milliseconds that passed without a command: only in strict real time, where a late
    cycle is lost command packets (the robot extrapolates them, 20 in a row are a reflex)."""
    if cfg.sim_time or cfg.realtime != "strict":
        return 0
    return min(MAX_MISSED, max(0, int(round(period / DT)) - 1))


def _watch(loop: FrankaControlLoop, publish, period: float, master_watch, realtime_tid=None) -> None:
    """Thread: the loop statistics every ``period`` wall seconds (when ``publish``), the master's
    state (MasterWatch) and, with real-time scheduling, the other threads' priority, until the
    loop stops."""
    while not loop.stopped.wait(period):
        try:
            if publish is not None:
                publish(encode(loop.summary()))
            master_watch.check()
            if realtime_tid is not None:
                demote_others(realtime_tid)
        except Exception as exc:  # noqa: BLE001 - statistics must never take the node down
            log.warning("franka_control: loop_stats not published: %s", exc)


def rosgraph_master_uri() -> str:
    import rosgraph

    return rosgraph.get_master_uri()


def refuse_second_instance(argv) -> list:
    """Problems found on the master that forbid this start (see :mod:`.single_instance`)."""
    import os

    from .single_instance import check_master, resolved_node_name

    return check_master(resolved_node_name("franka_control", list(argv), dict(os.environ))) or []


class ClockRelay:
    """Publishes the simulated time from a thread of its own, at most ``rate`` messages per wall second.

    The loop hands it the newest time (:meth:`offer`, a few attribute writes, and an Event set at most
    ``rate`` times a second); the thread publishes the newest time offered.  rospy's
    ``Publisher.publish`` yields the interpreter on every call (``time.sleep(0)`` in its queued
    connection): called in the loop's thread, it let every other thread of the node run in the
    middle of the loop, 100 times a wall second."""

    def __init__(self, publish: Callable, rate: float, make_message: Callable):
        if not (math.isfinite(rate) and rate > 0.0):
            raise ValueError(f"clock rate must be a finite number > 0, got {rate!r}")
        self._publish = publish
        self._make = make_message
        self._period = 1.0 / rate
        self._last_wall = -math.inf
        self._t: Optional[float] = None
        self._event = threading.Event()
        self._stopping = False
        self.published = 0
        self._thread = threading.Thread(target=self._run, name="clock_relay", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def offer(self, t: float, wall_now: float) -> bool:
        """The loop's time ``t`` at wall time ``wall_now``; True when it goes out (the rate allows it)."""
        if wall_now - self._last_wall < self._period:
            return False
        self._last_wall = wall_now
        self._t = t
        self._event.set()
        return True

    def _run(self) -> None:
        last = None
        while True:
            self._event.wait()
            self._event.clear()
            t = self._t
            if t is not None and t != last:
                last = t
                try:
                    self._publish(self._make(t))
                    self.published += 1
                except Exception as exc:  # noqa: BLE001 - a closed publisher at shutdown
                    if not self._stopping:
                        log.warning("franka_control: /clock not published: %s", exc)
            if self._stopping:
                return

    def stop(self, timeout: float = 1.0) -> None:
        """Publish what was offered last, then end the thread."""
        self._stopping = True
        self._event.set()
        if self._thread.is_alive():
            self._thread.join(timeout)


def main(argv=None) -> int:
    import rospy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from ..control.cm_ros import ControllerManagerServices
    from ..control.controller_manager import ControllerManager
    from ..control.node_handle import RosNodeHandle
    from ..control.plugins import PluginRegistry
    from ..hardware.franka_sim_hw import FrankaSimHW, load_sim_config
    from .description import robot_description
    from .franka_services import ApplyWrenchService, FrankaServices, collision_behavior_from_params
    from .gripper_server import NAMESPACE as GRIPPER_NS
    from .gripper_server import FrankaGripperServers, GripperParams
    from .ros_logging import bridge_to_rosout
    from .rospy_patches import publish_without_yield
    from .scene_tf import RosSceneTf
    from .single_instance import MasterWatch

    # The loop never blocks in simulated time at speed 0; with the default 5 ms switch interval
    # the node's publisher and service threads would wait that long for the interpreter and
    # drop most of what they publish.  0.2 ms lets them in promptly.
    sys.setswitchinterval(SWITCH_INTERVAL)
    # Threads get 2 MiB stacks instead of glibc's 8 MiB: in real time the memory is locked, and
    # mlockall makes every stack wholly resident (24 threads x 8 MiB was 176 MiB of locked RAM).
    # CPython itself builds with 1 MiB thread stacks on musl.
    threading.stack_size(THREAD_STACK_SIZE)
    # Before registering anything: the master would shut down a live node of the same name.
    problems = refuse_second_instance(sys.argv if argv is None else argv)
    if problems:
        for p in problems:
            print(f"franka_control: refusing to start: {p}", file=sys.stderr, flush=True)
        print("franka_control: one franka_control per ROS master; stop the other one or use another "
              "ROS_MASTER_URI", file=sys.stderr, flush=True)
        return 3
    rospy.init_node("franka_control", argv=argv, disable_signals=False)
    bridge_to_rosout()
    # before any publisher: each publish would hand the interpreter to the loop once per subscriber
    publish_without_yield()
    rospy.loginfo("franka_control: this is a SIMULATED Panda (franka_robot_controller_pi on PyBullet), no real robot")
    try:
        cfg = NodeConfig.from_params(lambda n, d: rospy.get_param("~" + n, d))
    except ValueError as exc:
        rospy.logfatal(f"franka_control: {exc}")
        return 2
    if cfg.robot_ip:
        rospy.loginfo(f"franka_control: robot_ip {cfg.robot_ip!r} is unused: this is the simulated robot")
    try:
        cpu = cpu_affinity_target(cfg.cpu_affinity, cfg.sim_time and not cfg.gui)
    except ValueError as exc:
        rospy.logfatal(f"franka_control: {exc}")
        return 2
    if cpu is not None:
        try:
            n = pin_threads(cpu)
        except OSError as exc:
            rospy.logwarn(f"franka_control: could not put the node on CPU {cpu} ({exc}): its threads stay spread "
                          f"(cpu_affinity {cfg.cpu_affinity})")
        else:
            rospy.loginfo(f"franka_control: every thread of the node on CPU {cpu} (cpu_affinity {cfg.cpu_affinity}; "
                          f"{n} threads now, the others inherit it): the interpreter lock's hand-overs stay on one CPU")
            if not cfg.sim_time and wants_realtime(cfg.realtime_config, cfg.sim_time):
                rospy.logwarn(f"franka_control: cpu_affinity {cpu} in real time: every thread of the node will be "
                              f"real-time (SCHED_FIFO) on that one CPU; a flood that keeps it busy can run into the "
                              f"kernel's real-time throttling (the loop stopped ~50 ms a second: lost packets)")
    gripper_params = None
    if cfg.load_gripper:
        try:
            gripper_params = GripperParams.from_params(lambda n, d: rospy.get_param(f"{GRIPPER_NS}/{n}", d))
        except ValueError as exc:
            rospy.logfatal(f"franka_control: {exc}")
            return 2
    if cfg.sim_time and not rospy.get_param("/use_sim_time", False):
        rospy.logwarn("franka_control: sim_time is set but /use_sim_time is not; other nodes will use wall time")

    try:
        overrides = {"rate_limiting": cfg.rate_limiting, "cutoff_frequency": cfg.cutoff_frequency}
        if cfg.internal_controller:
            overrides["internal_controller"] = cfg.internal_controller
        sim_cfg = load_sim_config(cfg.sim_config or None, overrides=overrides)
        behavior, notes = collision_behavior_from_params(lambda n, d: rospy.get_param("~" + n, d))
        hw = FrankaSimHW(sim_cfg, gui=cfg.gui, scene=cfg.scene or None, load_gripper=cfg.load_gripper)
        hw.set_collision_behavior(behavior)
    except (OSError, ValueError) as exc:
        rospy.logfatal(f"franka_control: {exc}")
        return 2
    for note in notes:
        rospy.loginfo(f"franka_control: {note}")
    if not rospy.has_param("/robot_description"):
        rospy.set_param("/robot_description", robot_description(load_gripper=cfg.load_gripper))

    root_nh = RosNodeHandle("/")
    cm = ControllerManager(hw, root_nh, PluginRegistry())
    loop = FrankaControlLoop(hw, cm)
    loop.gc_watch = GcWatch().install()
    services = ControllerManagerServices(cm, "/controller_manager")
    ErrorRecoveryServer(loop)
    robot_services = FrankaServices(loop)
    wrench_service = ApplyWrenchService(loop)
    scene_tf = RosSceneTf(hw, cfg.scene_publish_rate) if len(hw.scene) else None
    gripper = FrankaGripperServers(hw.gripper, gripper_params) if hw.gripper is not None else None
    rospy.loginfo("franka_control: " + ("Franka Hand loaded: actions and joint_states under /franka_gripper"
                                        if gripper is not None else "no hand (load_gripper false): a bare flange"))
    if scene_tf is not None:
        rospy.loginfo(f"franka_control: scene {cfg.scene}: {', '.join(hw.scene.names)} (on TF, parent panda_link0)")

    clock_pub = rospy.Publisher("/clock", Clock, queue_size=1) if cfg.sim_time else None
    clock = make_clock(cfg)
    mode = (f"simulated time at {cfg.speed:g}x" if cfg.sim_time else
            "real time, paced (host stalls delay the robot, no lost packets)" if cfg.realtime == "paced" else
            "real time, strict (a late cycle is a lost packet, 20 in a row a reflex)")
    rospy.loginfo(f"franka_control: simulated Panda running at 1 kHz in {mode}")

    stats_pub = rospy.Publisher("~loop_stats", String, queue_size=2) if cfg.stats_period > 0 else None
    master_watch = MasterWatch(rospy.get_name(), rosgraph_master_uri(),
                               lambda level, text: getattr(log, level)("franka_control: %s", text))
    realtime_tid = None
    if wants_realtime(cfg.realtime_config, cfg.sim_time):
        try:
            set_realtime()
        except OSError as exc:
            if cfg.realtime_config == "enforce":
                rospy.logfatal(f"franka_control: realtime_config is enforce, but real-time scheduling (SCHED_FIFO) "
                               f"is not permitted: {exc}; run as root, raise the rtprio limit, or set "
                               f"realtime_config:=ignore")
                services.shutdown()
                hw.close()
                return 2
            rospy.logwarn(f"franka_control: real-time scheduling (SCHED_FIFO) is not permitted ({exc}): the loop runs "
                          f"on ordinary scheduling and its periods will vary more (realtime_config auto; run as root "
                          f"or raise the rtprio limit, or set realtime_config:=ignore to silence this)")
        else:
            realtime_tid = threading.get_native_id()
            try:
                lock_memory()
                locked = ", memory locked"
            except OSError as exc:
                locked = f", memory not locked ({exc})"
            rospy.loginfo(f"franka_control: the loop runs on SCHED_FIFO (realtime_config: {cfg.realtime_config}"
                          f"{locked})")
    threading.Thread(target=_watch, args=(loop, stats_pub.publish if stats_pub else None,
                                          cfg.stats_period or 1.0, master_watch, realtime_tid),
                     name="loop_stats", daemon=True).start()

    relay = None
    if clock_pub is not None:
        relay = ClockRelay(clock_pub.publish, cfg.clock_rate, lambda t: Clock(clock=rospy.Time.from_sec(t)))
        relay.start()
    offer = relay.offer if relay is not None else None
    # Everything built so far lives as long as the node: move it out of the garbage collector's
    # reach.  A full collection over it takes 30-50 ms, and a flood of messages (whose
    # deserialisation allocates) triggers one every few seconds: in real time that is 30-50 lost
    # command packets, a communication_constraints_violation.
    # What the loop samples after each cycle at a rate of its own time (published by their threads).
    samplers = tuple(s.maybe_sample for s in (scene_tf, gripper) if s is not None)
    gc.collect()
    gc.freeze()
    try:
        while not rospy.is_shutdown():
            t, period = clock.next()
            missed = missed_cycles(cfg, period)
            loop.cycle(t, period, missed)
            for sample in samplers:
                sample(t)
            if offer is not None:
                # /clock at most clock_rate times per wall second: every subscriber (each node on
                # sim time) wakes up for each message, and at 1 kHz that costs more CPU than the
                # simulation itself.  Published by the relay's thread, not this one.
                offer(t, _time.perf_counter())
    finally:
        loop.stopped.set()
        if relay is not None:
            relay.stop()
        if scene_tf is not None:
            scene_tf.shutdown()
        if gripper is not None:
            gripper.shutdown()
        services.shutdown()
        robot_services.shutdown()
        wrench_service.shutdown()
        cm.stop_all(loop.time)
        hw.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
