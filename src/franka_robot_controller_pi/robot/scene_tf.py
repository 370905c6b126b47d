"""The scene's objects on TF: frame ``<name>``, parent ``panda_link0``, from the franka_control node.

:class:`LoopSampler` is called by the loop after each cycle; at ``rate`` (the state publish
rate, default 30 Hz of the simulated time) it reads the moving objects' poses (one PyBullet call
per object) and hands them to a worker thread that builds and publishes the TF messages, so the
1 kHz loop only pays for the reads, 30 times a second.  Static objects (mass 0, e.g. the table)
go out once on /tf_static.  RViz gets a latched MarkerArray (``/franka_sim/scene_markers``), one
marker per object locked to its frame, so the objects show up where TF puts them.

The sampler itself is pure (no ROS): ``read_poses`` and ``publish`` are injected.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from typing import Optional

PARENT_FRAME = "panda_link0"
MARKER_TOPIC = "/franka_sim/scene_markers"


class LoopSampler:
    """Read at ``rate`` Hz of the loop's time (``maybe_sample`` after each cycle); publish what was
    read from a thread of its own, stamped with the cycle's time.  The rate holds in simulated time
    however fast the loop runs, which a ROS timer thread of the node does not (it waits for the GIL
    and for /clock).  Used for the scene's TF and the hand's joint states."""

    def __init__(self, read_poses: Callable[[], object], publish: Callable[[float, object], None], rate: float,
                 capacity: int = 64, name: str = "scene_tf"):
        if not (rate > 0.0):
            raise ValueError(f"{name} rate must be > 0 Hz, got {rate!r}")
        self._name = name
        self._read = read_poses
        self._publish = publish
        self._period = 1.0 / rate
        self._next: Optional[float] = None
        self._queue: deque = deque(maxlen=capacity)
        self._event = threading.Event()
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self.samples = 0
        self.published = 0
        self.failures = 0

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._event.set()

    def maybe_sample(self, time: float) -> bool:
        """Called by the loop after a cycle; True when it sampled."""
        if self._next is not None and self._next - 2.0 * self._period <= time < self._next:
            return False
        # first sample, fell behind, or the time went back (a reset): start the schedule again
        if self._next is None or not (self._next - 2.0 * self._period <= time < self._next + self._period):
            self._next = time + self._period  # no burst: keep the rate
        else:
            self._next += self._period
        self._queue.append((time, self._read()))
        self.samples += 1
        self._event.set()
        return True

    def _run(self) -> None:
        while not self._stop.is_set():
            self._event.wait(0.2)
            self._event.clear()
            while not self._stop.is_set():
                try:
                    stamp, poses = self._queue.popleft()
                except IndexError:
                    break
                try:
                    self._publish(stamp, poses)
                    self.published += 1
                except Exception:  # noqa: BLE001 - a shutting-down publisher must not kill the thread
                    self.failures += 1


#: The scene's TF sampler (the first user of the class).
SceneTfSampler = LoopSampler


def transform_msg(stamp, name: str, pose):
    from geometry_msgs.msg import TransformStamped

    (x, y, z), (qx, qy, qz, qw) = pose
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = PARENT_FRAME
    msg.child_frame_id = name
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = float(x), float(y), float(z)
    r.x, r.y, r.z, r.w = float(qx), float(qy), float(qz), float(qw)
    return msg


def marker_array(scene):
    """One marker per object, in the object's own frame (frame_locked: it moves with TF)."""
    from visualization_msgs.msg import Marker, MarkerArray

    out = MarkerArray()
    for i, o in enumerate(scene.objects):
        m = Marker()
        m.header.frame_id = o.name
        m.ns = "scene"
        m.id = i
        m.action = Marker.ADD
        m.frame_locked = True
        m.pose.orientation.w = 1.0
        if o.shape == "box":
            m.type = Marker.CUBE
            m.scale.x, m.scale.y, m.scale.z = o.size
        elif o.shape == "cylinder":
            m.type = Marker.CYLINDER
            m.scale.x = m.scale.y = 2.0 * o.size[0]
            m.scale.z = o.size[1]
        else:
            m.type = Marker.SPHERE
            m.scale.x = m.scale.y = m.scale.z = 2.0 * o.size[0]
        m.color.r, m.color.g, m.color.b, m.color.a = o.color
        out.markers.append(m)
    return out


class RosSceneTf:
    """The ROS side: static objects on /tf_static once, the sampler's poses on /tf, markers."""

    def __init__(self, hw, rate: float):
        import rospy
        import tf2_ros
        from visualization_msgs.msg import MarkerArray

        self._rospy = rospy
        scene = hw.scene
        static = [o.name for o in scene.objects if o.static]
        poses = hw.object_poses()
        self._static_broadcaster = tf2_ros.StaticTransformBroadcaster()
        if static:
            now = rospy.Time.now()
            self._static_broadcaster.sendTransform([transform_msg(now, n, poses[n]) for n in static])
        self._broadcaster = tf2_ros.TransformBroadcaster()
        self._markers = rospy.Publisher(MARKER_TOPIC, MarkerArray, queue_size=1, latch=True)
        self._markers.publish(marker_array(scene))
        self.sampler = SceneTfSampler(lambda: hw.object_poses(dynamic_only=True), self._publish, rate)
        self.sampler.start()

    def _publish(self, stamp: float, poses: dict) -> None:
        if not poses:
            return
        t = self._rospy.Time.from_sec(stamp)
        self._broadcaster.sendTransform([transform_msg(t, n, p) for n, p in poses.items()])

    def maybe_sample(self, time: float) -> bool:
        return self.sampler.maybe_sample(time)

    def shutdown(self) -> None:
        self.sampler.stop()
