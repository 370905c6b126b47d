"""Follow an end-effector target: the paper's follow_interactive_marker node (§40.2), corrected.

Targets come from an interactive marker (RViz, "Interactive Markers" display on
``/franka_follow_marker/update``) placed on the end effector, and from
``/franka_robot/target_pose`` (geometry_msgs/PoseStamped in panda_link0) for scripts.  When the
target has not changed for ``~settle_time`` (0.5 s) the node solves IK from the current
``/joint_states`` and publishes the joint goal on ``/franka_robot/teleop_cmd``
(sensor_msgs/JointState: panda_joint1..7, position in rad, velocity in rad/s from
``~velocity`` in deg/s, default 10).

Corrections of the original: nothing is sent before a target arrives (the marker appearing is
not a target), a failed IK sends nothing and logs why, units convert once (deg/s in the
parameter, rad/s on the topic), targets are validated, and each settled target is sent once.

:class:`SettleDetector` and :class:`FollowLogic` are pure and tested without ROS; the node
(:class:`FollowMarkerNode`) imports rospy and interactive_markers lazily.
"""

from __future__ import annotations

import math
import re
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..panda import kinematics
from ..panda.limits import FCI_LIMITS, JOINT_NAMES
from ..ros_timer import JumpProofTimer
from .ik_service import BASE_FRAME, IK_LINKS, RequestError, pose_to_matrix, seed_from_joint_states

DEFAULT_SETTLE_TIME = 0.5  # s
DEFAULT_VELOCITY_DEG_S = 10.0
TARGET_TOPIC = "/franka_robot/target_pose"
COMMAND_TOPIC = "/franka_robot/teleop_cmd"
MARKER_NAMESPACE = "franka_follow_marker"
MARKER_NAME = "end_effector_target"


class SettleDetector:
    """Reports a target once it has stopped changing for ``settle_time`` seconds.

    ``update`` with a pose within the tolerances of the previous one does not restart the
    clock (a script republishing the same pose settles); every settled target is reported
    once by ``poll``.  A clock that jumps backwards restarts the wait.
    """

    def __init__(
        self,
        settle_time: float = DEFAULT_SETTLE_TIME,
        position_tolerance: float = 1e-4,
        orientation_tolerance: float = 1e-3,
    ):
        if not (math.isfinite(settle_time) and settle_time >= 0.0):
            raise ValueError(f"settle_time must be finite and >= 0, got {settle_time!r}")
        self.settle_time = float(settle_time)
        self.position_tolerance = position_tolerance
        self.orientation_tolerance = orientation_tolerance
        self._target: np.ndarray | None = None
        self._changed_at = 0.0
        self._pending = False

    @property
    def pending(self) -> bool:
        return self._pending

    def _differs(self, T: np.ndarray) -> bool:
        if self._target is None:
            return True
        if np.linalg.norm(T[:3, 3] - self._target[:3, 3]) > self.position_tolerance:
            return True
        return kinematics.rotation_angle(T[:3, :3] @ self._target[:3, :3].T) > self.orientation_tolerance

    def update(self, target: np.ndarray, now: float) -> None:
        target = np.array(target, dtype=float)
        if self._differs(target):
            self._target = target
            self._changed_at = now
            self._pending = True

    def poll(self, now: float) -> np.ndarray | None:
        """The settled target (once), or None."""
        if not self._pending:
            return None
        if now < self._changed_at:  # clock jumped back (sim time reset)
            self._changed_at = now
        if now - self._changed_at < self.settle_time - 1e-9:  # 1 ns slack for float time sums
            return None
        self._pending = False
        return self._target.copy()


@dataclass(frozen=True)
class JointCommand:
    positions: tuple  # rad, panda_joint1..7
    velocities: tuple  # rad/s


def joint_velocities(velocity_deg_s: float) -> tuple:
    """Per-joint command velocity in rad/s from one speed in deg/s, capped at the FCI dq_max."""
    if not (math.isfinite(velocity_deg_s) and velocity_deg_s > 0.0):
        raise ValueError(f"velocity must be a positive number of deg/s, got {velocity_deg_s!r}")
    v = math.radians(velocity_deg_s)
    return tuple(float(min(v, vmax)) for vmax in FCI_LIMITS.dq_max)


class FollowLogic:
    """Target -> settle -> IK -> command, without ROS.  Not thread-safe (the node locks)."""

    def __init__(
        self,
        settle_time: float = DEFAULT_SETTLE_TIME,
        velocity_deg_s: float = DEFAULT_VELOCITY_DEG_S,
        link: str = "panda_hand",
        ik_timeout: float = 0.05,
        avoid_limits_margin: float = 0.001,
        model: kinematics.PandaKinematics | None = None,
    ):
        if link not in IK_LINKS:
            raise ValueError(f"link {link!r} is not one of {', '.join(IK_LINKS)}")
        if not (math.isfinite(ik_timeout) and ik_timeout > 0.0):
            raise ValueError(f"ik_timeout must be > 0, got {ik_timeout!r}")
        self.settle = SettleDetector(settle_time)
        self.velocities = joint_velocities(velocity_deg_s)
        self.link = link
        self.ik_timeout = float(ik_timeout)
        self.margin = float(avoid_limits_margin)
        self.model = kinematics.PANDA if model is None else model
        self.q: np.ndarray | None = None  # latest measured arm positions
        self.last_result: kinematics.IKResult | None = None

    def on_joint_positions(self, q) -> None:
        self.q = None if q is None else np.array(q, dtype=float)

    def on_target(self, target: np.ndarray, now: float) -> None:
        self.settle.update(target, now)

    def current_pose(self) -> np.ndarray | None:
        return None if self.q is None else self.model.pose(self.link, self.q)

    def step(self, now: float) -> tuple[JointCommand | None, str | None]:
        """(command to send or None, a log line or None).  A target that comes before the first
        joint state waits for it (a latched target published at start-up was dropped otherwise)."""
        if self.q is None:
            return None, None
        target = self.settle.poll(now)
        if target is None:
            return None, None
        try:
            result = self.model.solve_ik(
                target, self.q, frame=self.link, timeout=self.ik_timeout, avoid_limits_margin=self.margin
            )
        except ValueError as err:
            return None, f"target ignored: {err}"
        self.last_result = result
        if not result.success:
            return None, f"IK failed, nothing sent: {result.message}"
        cmd = JointCommand(tuple(float(v) for v in result.q), self.velocities)
        deg = ", ".join(f"{math.degrees(v):.1f}" for v in result.q)
        return cmd, f"sending joint goal [{deg}] deg ({result.message})"


def target_from_pose_stamped(msg) -> np.ndarray:
    """4x4 target from a PoseStamped in panda_link0 (or empty frame); ValueError otherwise."""
    frame = msg.header.frame_id
    if frame.lstrip("/") not in ("", BASE_FRAME):
        raise ValueError(f"target frame {frame!r} is not supported (no tf); use {BASE_FRAME!r}")
    try:
        return pose_to_matrix(msg.pose)
    except RequestError as err:
        raise ValueError(err.message) from None


def command_to_joint_state(cmd: JointCommand, stamp=None):
    from sensor_msgs.msg import JointState

    js = JointState()
    if stamp is not None:
        js.header.stamp = stamp
    js.name = list(JOINT_NAMES)
    js.position = list(cmd.positions)
    js.velocity = list(cmd.velocities)
    return js


def pose_msg_from_matrix(T):
    from geometry_msgs.msg import Pose

    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in T[:3, 3])
    o = pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in kinematics.matrix_to_quaternion(T[:3, :3]))
    return pose


def make_interactive_marker(T, frame: str = BASE_FRAME, scale: float = 0.2):
    """6-DOF interactive marker (move and rotate about x, y, z) with a small box, at ``T``."""
    from visualization_msgs.msg import InteractiveMarker, InteractiveMarkerControl, Marker

    im = InteractiveMarker()
    im.header.frame_id = frame
    im.name = MARKER_NAME
    im.description = "end-effector target"
    im.scale = scale
    im.pose = pose_msg_from_matrix(T)

    box = Marker()
    box.type = Marker.CUBE
    box.scale.x = box.scale.y = box.scale.z = scale * 0.25
    box.color.r, box.color.g, box.color.b, box.color.a = 0.2, 0.6, 1.0, 0.8
    visual = InteractiveMarkerControl()
    visual.always_visible = True
    visual.orientation.w = 1.0  # identity: a zero quaternion is invalid (RViz warns and guesses)
    visual.interaction_mode = InteractiveMarkerControl.MOVE_ROTATE_3D
    visual.markers.append(box)
    im.controls.append(visual)

    s = math.sqrt(0.5)
    for name, (x, y, z) in (("x", (1, 0, 0)), ("y", (0, 0, 1)), ("z", (0, 1, 0))):
        # the usual interactive-marker control quaternions: the control's axis is the named one
        for mode, prefix in (
            (InteractiveMarkerControl.MOVE_AXIS, "move_"),
            (InteractiveMarkerControl.ROTATE_AXIS, "rotate_"),
        ):
            c = InteractiveMarkerControl()
            c.name = prefix + name
            c.orientation.w, c.orientation.x, c.orientation.y, c.orientation.z = s, x * s, y * s, z * s
            c.orientation_mode = InteractiveMarkerControl.FIXED
            c.interaction_mode = mode
            im.controls.append(c)
    return im


_NUMBER = re.compile(r"[-+]?\d+(\.\d*)?([eE][-+]?\d+)?")


class RejectionThrottle:
    """Rejected targets: the first of each cause (the reason with its finite numbers left out, so
    nan and inf stay distinct) logged at once, then at most one line per ``period`` seconds per
    cause, saying how many there were.  (rospy's logwarn_throttle keys on the call site: a NaN
    target silenced the inf one that followed it.)"""

    def __init__(self, period: float = 1.0):
        self.period = period
        self._last: dict = {}  # cause -> [time of the last line, rejections since]

    def line(self, reason: str, now: float):
        """The text to log for this rejection, or None while its cause is throttled."""
        cause = _NUMBER.sub("#", reason)
        entry = self._last.get(cause)
        if entry is None:
            self._last[cause] = [now, 0]
            return reason
        entry[1] += 1
        if now - entry[0] < self.period:
            return None
        text = f"{reason} ({entry[1]} of this kind since the last line)"
        entry[0], entry[1] = now, 0
        return text


class FollowMarkerNode:
    """rospy wiring around :class:`FollowLogic`."""

    def __init__(self):
        import rospy
        from geometry_msgs.msg import PoseStamped
        from sensor_msgs.msg import JointState

        self._rospy = rospy
        self._lock = threading.Lock()
        self.logic = FollowLogic(
            settle_time=float(rospy.get_param("~settle_time", DEFAULT_SETTLE_TIME)),
            velocity_deg_s=float(rospy.get_param("~velocity", DEFAULT_VELOCITY_DEG_S)),
            link=str(rospy.get_param("~link", "panda_hand")),
            ik_timeout=float(rospy.get_param("~ik_timeout", 0.05)),
            avoid_limits_margin=float(rospy.get_param("~avoid_limits_margin", 0.001)),
        )
        self.rejections = RejectionThrottle()
        self._use_marker = bool(rospy.get_param("~interactive_marker", True))
        self._marker_scale = float(rospy.get_param("~marker_scale", 0.2))
        self._server = None
        self._marker_placed = False
        if self._use_marker:
            try:
                from interactive_markers.interactive_marker_server import InteractiveMarkerServer

                self._server = InteractiveMarkerServer(MARKER_NAMESPACE)
            except ImportError as err:
                rospy.logwarn("follow_marker: no interactive markers (%s); topic %s only", err, TARGET_TOPIC)
        self._pub = rospy.Publisher(COMMAND_TOPIC, JointState, queue_size=1)
        self._js_sub = rospy.Subscriber("joint_states", JointState, self._on_joint_states, queue_size=1)
        self._target_sub = rospy.Subscriber(TARGET_TOPIC, PoseStamped, self._on_target_pose, queue_size=10)
        rate = rospy.get_param("~rate", 20.0)
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"~rate must be a finite number of Hz > 0, got {rate!r}")
        # a timer in ROS time that survives ROS time moving backwards (a /clock restarting);
        # rospy.Timer does not, even with reset=True (ros_timer's docstring says why)
        self._timer = JumpProofTimer(1.0 / float(rate), self._on_timer, name="follow_marker")
        if self._server is not None:
            # the marker server's own keep-alive is such a rospy.Timer (not kept, so it cannot be
            # replaced): one that survives beside it, so RViz does not lose the marker after a jump.
            # Two keep-alives a period are empty updates; they make interactive_markers' own race
            # (keepAlive reads seq_num outside applyChanges' lock) twice as likely, which a client
            # answers by asking for the markers again.
            self._keep_alive = JumpProofTimer(0.5, self._server.keepAlive, name="follow_marker_keep_alive")
        rospy.loginfo(
            "follow_marker: targets from %s%s, commands on %s at %.1f deg/s after %.2f s settle",
            TARGET_TOPIC,
            f" and the marker {MARKER_NAMESPACE}" if self._server else "",
            COMMAND_TOPIC,
            math.degrees(self.logic.velocities[0]),
            self.logic.settle.settle_time,
        )

    def _on_joint_states(self, msg) -> None:
        q = seed_from_joint_states(msg)
        if q is None:
            return
        with self._lock:
            self.logic.on_joint_positions(q)
            place = self._server is not None and not self._marker_placed
            pose = self.logic.current_pose() if place else None
            self._marker_placed = self._marker_placed or place
        if place:  # put the marker on the end effector; this is not a target
            self._server.insert(make_interactive_marker(pose, scale=self._marker_scale), self._on_feedback)
            self._server.applyChanges()

    def _on_feedback(self, feedback) -> None:
        from visualization_msgs.msg import InteractiveMarkerFeedback

        if feedback.event_type not in (InteractiveMarkerFeedback.POSE_UPDATE, InteractiveMarkerFeedback.MOUSE_UP):
            return
        self._accept(feedback, "marker", update_marker=False)

    def _on_target_pose(self, msg) -> None:
        self._accept(msg, TARGET_TOPIC, update_marker=True)

    def _accept(self, msg, source: str, update_marker: bool) -> None:
        try:
            T = target_from_pose_stamped(msg)
        except ValueError as err:
            line = self.rejections.line(str(err), time.monotonic())
            if line:
                self._rospy.logwarn("follow_marker: %s target rejected: %s", source, line)
            return
        with self._lock:
            self.logic.on_target(T, self._rospy.get_time())
        if update_marker and self._server is not None and self._marker_placed:
            self._server.setPose(MARKER_NAME, pose_msg_from_matrix(T))
            self._server.applyChanges()

    def _on_timer(self, _event) -> None:
        with self._lock:
            cmd, log = self.logic.step(self._rospy.get_time())
        if cmd is not None:
            self._pub.publish(command_to_joint_state(cmd, self._rospy.Time.now()))
            self._rospy.loginfo("follow_marker: %s", log)
        elif log:
            self._rospy.logwarn("follow_marker: %s", log)


def main() -> None:
    import rospy

    rospy.init_node("follow_interactive_marker")
    try:
        FollowMarkerNode()
    except ValueError as err:
        rospy.logfatal("follow_marker: bad parameter: %s", err)
        raise SystemExit(2) from None
    rospy.spin()


if __name__ == "__main__":
    main()
