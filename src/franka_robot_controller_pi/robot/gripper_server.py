"""franka_gripper_node's interface on the simulated hand, served from the franka_control node.

Names as franka_gripper_node has them (namespace ``/franka_gripper``):

* actions ``homing`` (franka_gripper/Homing), ``move`` (Move), ``grasp`` (Grasp), ``stop`` (Stop),
  ``gripper_action`` (control_msgs/GripperCommand, as MoveIt uses it);
* ``joint_states`` (sensor_msgs/JointState) at ``publish_rate`` of the loop's time (simulated or
  wall): position = width / 2 for each finger joint, velocity and effort 0, as franka_gripper_node
  publishes them.  The loop samples the hand (:meth:`FrankaGripperServers.maybe_sample` after each
  cycle) and a thread publishes, so the rate holds however fast simulated time runs.

Parameters (``/franka_gripper/...``, config/franka_gripper_node.yaml): ``publish_rate`` (30 Hz),
``default_speed`` (0.1 m/s), ``default_grasp_epsilon/inner`` and ``outer`` (0.005 m),
``joint_names`` (exactly 2), ``stop_at_shutdown`` (false).

Results as franka_gripper_node: homing/move/grasp/stop end SUCCEEDED with ``result.success``
telling whether the hand did it (a grasp that missed: success false, ``error`` says why); a goal
the hand refuses (out of range) ends ABORTED with ``error`` naming the value and the range.
``gripper_action``: target width = 2 x ``command.position``; out of range -> aborted; within
0.1 mm of the current width -> succeeded at once; wider -> move at default_speed; narrower ->
grasp at default_speed with ``max_effort`` and the default epsilons; the result's ``position`` is
the full width; a move or grasp that fails -> aborted.

A new goal preempts the running one, on the same action server or another (the hand executes
the newest command); the preempted goal ends PREEMPTED.  Each server runs in its own thread and
only exchanges commands and state with the loop through :class:`hardware.gripper.FrankaHand`.
The pure parts (:class:`GripperParams`, :func:`gripper_action_command`) need no ROS.
"""

from __future__ import annotations

import logging
import math
import numbers
import threading
from dataclasses import dataclass
from typing import Optional

from ..hardware import gripper as hand_mod
from ..hardware.gripper import GripperCommand, GripperError
from ..panda.limits import FINGER_JOINT_NAMES
from ..ros_timer import survive_time_jumps
from .scene_tf import LoopSampler

log = logging.getLogger("franka_robot_controller_pi.franka_gripper")

NAMESPACE = "/franka_gripper"
#: gripper_action: a target this close to the current width is reached already (franka_gripper_node).
GRIPPER_ACTION_TOLERANCE = 1e-4
#: How often a waiting action thread looks for preemption and shutdown (wall s).
POLL_S = 0.005


@dataclass(frozen=True)
class GripperParams:
    publish_rate: float = 30.0
    default_speed: float = hand_mod.DEFAULT_SPEED
    epsilon_inner: float = hand_mod.DEFAULT_EPSILON
    epsilon_outer: float = hand_mod.DEFAULT_EPSILON
    joint_names: tuple = FINGER_JOINT_NAMES
    stop_at_shutdown: bool = False

    @staticmethod
    def from_params(get, ns: str = NAMESPACE) -> GripperParams:
        """Validated, from ``get(name, default)`` on names relative to ``ns``; ValueError names the parameter."""
        def number(name, default, lo, hi, lo_open=False):
            value = get(name, default)
            ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
            if not ok or (value <= lo if lo_open else value < lo) or value > hi:
                left = "(" if lo_open else "["
                raise ValueError(f"parameter {ns}/{name} must be a number in {left}{lo:g}, {hi:g}], got {value!r}")
            return float(value)

        eps = get("default_grasp_epsilon", {}) or {}
        if not isinstance(eps, dict):
            raise ValueError(f"parameter {ns}/default_grasp_epsilon must be a mapping of inner, outer, got {eps!r}")
        names = get("joint_names", list(FINGER_JOINT_NAMES))
        if (not isinstance(names, (list, tuple)) or len(names) != 2
                or not all(isinstance(n, str) and n for n in names)):
            raise ValueError(f"parameter {ns}/joint_names must be exactly 2 joint names, got {names!r}")
        stop = get("stop_at_shutdown", False)
        if not isinstance(stop, bool):
            raise ValueError(f"parameter {ns}/stop_at_shutdown must be true or false, got {stop!r}")
        return GripperParams(
            publish_rate=number("publish_rate", 30.0, 0.0, 1000.0, lo_open=True),
            default_speed=number("default_speed", hand_mod.DEFAULT_SPEED, 0.0, hand_mod.MAX_SPEED, lo_open=True),
            epsilon_inner=_eps(ns, eps, "inner"),
            epsilon_outer=_eps(ns, eps, "outer"),
            joint_names=tuple(names),
            stop_at_shutdown=stop,
        )


def _eps(ns, eps, key):
    value = eps.get(key, hand_mod.DEFAULT_EPSILON)
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value < 0:
        raise ValueError(f"parameter {ns}/default_grasp_epsilon/{key} must be a number >= 0, got {value!r}")
    return float(value)


def gripper_action_command(position, max_effort, width: float, max_width: float,
                           params: GripperParams) -> Optional[GripperCommand]:
    """The hand command for a control_msgs/GripperCommand goal, or None if already there.

    Raises GripperError for an out-of-range width or effort (the message names the value)."""
    if isinstance(position, bool) or not isinstance(position, numbers.Real) or not math.isfinite(position):
        raise GripperError(f"GripperServer: command.position must be a finite number, got {position!r}")
    target = 2.0 * float(position)
    if target < 0.0 or target > max_width:
        raise GripperError(f"GripperServer: Commanding out of range width! max_width = {max_width:g} m, "
                           f"command = {target:g} m (2 x command.position {position:g} m)")
    if abs(target - width) < GRIPPER_ACTION_TOLERANCE:
        return None
    if target >= width:
        return hand_mod.move_command(target, params.default_speed)
    try:
        return hand_mod.grasp_command(target, params.default_speed, max_effort, params.epsilon_inner,
                                      params.epsilon_outer)
    except GripperError as exc:
        raise GripperError(f"GripperServer: command.max_effort: {exc}") from None


def describe_force(force: float) -> Optional[str]:
    """A warning for a grasp force the real hand holds only briefly, else None."""
    if force > hand_mod.CONTINUOUS_FORCE:
        return (f"grasp force {force:g} N is above the hand's continuous {hand_mod.CONTINUOUS_FORCE:g} N "
                f"(at most {hand_mod.MAX_FORCE:g} N for short times)")
    return None


class FrankaGripperServers:
    """The five action servers and the joint_states publisher (ROS; see the module docstring)."""

    def __init__(self, hand, params: GripperParams, ns: str = NAMESPACE):
        import actionlib
        import rospy
        from control_msgs.msg import GripperCommandAction
        from franka_gripper.msg import GraspAction, HomingAction, MoveAction, StopAction
        from sensor_msgs.msg import JointState

        self._rospy = rospy
        self.hand = hand
        self.params = params
        self._ns = ns.rstrip("/")
        self._stopped = threading.Event()
        # queue_size 10: the sampler's thread may publish a few at once after waiting for the GIL
        self._js_pub = rospy.Publisher(f"{self._ns}/joint_states", JointState, queue_size=10)
        self._js_cls = JointState
        self._servers = {}
        for name, action, cb in (("homing", HomingAction, self._homing), ("move", MoveAction, self._move),
                                 ("grasp", GraspAction, self._grasp), ("stop", StopAction, self._stop),
                                 ("gripper_action", GripperCommandAction, self._gripper_action)):
            server = actionlib.SimpleActionServer(f"{self._ns}/{name}", action, execute_cb=cb, auto_start=False)
            self._servers[name] = server
        for name, server in self._servers.items():
            server.start()
            survive_time_jumps(server.action_server, name=f"franka_gripper_{name}_status")
        self._names = list(self.params.joint_names)
        self._sampler = LoopSampler(self.hand.state, self._publish_joint_states, self.params.publish_rate,
                                    name="franka_gripper_joint_states")
        self._sampler.start()

    # -- joint states ---------------------------------------------------------------------------
    def maybe_sample(self, time: float) -> bool:
        """Called by the loop after each cycle: the hand's state at ``publish_rate``."""
        return self._sampler.maybe_sample(time)

    def _publish_joint_states(self, _stamp, st) -> None:
        """franka_gripper/joint_states, stamped with the loop cycle the hand's state is from."""
        msg = self._js_cls()
        msg.header.stamp = self._rospy.Time.from_sec(st.time)
        msg.name = self._names
        msg.position = [st.width / 2.0, st.width / 2.0]
        msg.velocity = [0.0, 0.0]
        msg.effort = [0.0, 0.0]
        self._js_pub.publish(msg)

    # -- running a command ----------------------------------------------------------------------
    def _run(self, server, command: GripperCommand):
        """Submit and wait; returns the finished Ticket, or None if the goal was preempted here
        (a new goal on this server, a cancel) or ROS shuts down."""
        ticket = self.hand.submit(command)
        while not ticket.wait(POLL_S):
            if server.is_preempt_requested():
                if not server.is_new_goal_available():  # a cancel: stop the hand
                    self.hand.submit(hand_mod.stop_command())
                return None
            if self._rospy.is_shutdown() or self._stopped.is_set():
                return None
        return ticket

    def _franka_action(self, name: str, result_cls, make_command) -> None:
        server = self._servers[name]
        try:
            command = make_command()
        except GripperError as exc:
            log.error("%s/%s: refused: %s", self._ns, name, exc)
            server.set_aborted(result_cls(success=False, error=str(exc)), str(exc))
            return
        if command.kind == hand_mod.GRASP:
            warning = describe_force(command.force)
            if warning:
                log.warning("%s/grasp: %s", self._ns, warning)
        ticket = self._run(server, command)
        if ticket is None or ticket.preempted:
            why = "preempted" if ticket is None else ticket.message
            server.set_preempted(result_cls(success=False, error=why), why)
            return
        if not ticket.success:
            log.info("%s/%s: %s", self._ns, name, ticket.message)
        server.set_succeeded(result_cls(success=ticket.success, error="" if ticket.success else ticket.message),
                             ticket.message)

    def _homing(self, goal) -> None:
        from franka_gripper.msg import HomingResult

        self._franka_action("homing", HomingResult, hand_mod.homing_command)

    def _move(self, goal) -> None:
        from franka_gripper.msg import MoveResult

        self._franka_action("move", MoveResult, lambda: hand_mod.move_command(goal.width, goal.speed))

    def _grasp(self, goal) -> None:
        from franka_gripper.msg import GraspResult

        self._franka_action("grasp", GraspResult, lambda: hand_mod.grasp_command(
            goal.width, goal.speed, goal.force, goal.epsilon.inner, goal.epsilon.outer))

    def _stop(self, goal) -> None:
        from franka_gripper.msg import StopResult

        self._franka_action("stop", StopResult, hand_mod.stop_command)

    def _gripper_action(self, goal) -> None:
        from control_msgs.msg import GripperCommandResult

        server = self._servers["gripper_action"]
        st = self.hand.state()

        def result(reached: bool):
            now = self.hand.state()
            return GripperCommandResult(position=now.width, effort=0.0, stalled=False, reached_goal=reached)

        try:
            command = gripper_action_command(goal.command.position, goal.command.max_effort, st.width,
                                             st.max_width, self.params)
        except GripperError as exc:
            log.error("%s", exc)
            server.set_aborted(result(False), str(exc))
            return
        if command is None:
            server.set_succeeded(result(True), "already at the commanded width")
            return
        ticket = self._run(server, command)
        if ticket is None or ticket.preempted:
            server.set_preempted(result(False), "preempted" if ticket is None else ticket.message)
        elif ticket.success:
            server.set_succeeded(result(True), ticket.message)
        else:
            log.info("%s/gripper_action: %s", self._ns, ticket.message)
            server.set_aborted(result(False), ticket.message)

    def shutdown(self) -> None:
        self._stopped.set()
        self._sampler.stop()
        if self.params.stop_at_shutdown:
            self.hand.submit(hand_mod.stop_command())
