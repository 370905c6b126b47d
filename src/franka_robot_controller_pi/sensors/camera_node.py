"""``camera`` node: the wrist RealSense D435, as realsense2_camera publishes it.

A process of its own (the simulator's 1 kHz loop never waits for a frame) with its own PyBullet
client (:class:`renderer.CameraRenderer`) that mirrors the robot from ``/joint_states`` (and
``/franka_gripper/joint_states`` for the fingers until ``/joint_states`` is seen to carry them,
as the simulator's does: then that subscription is dropped, one connection less for the
simulator to serve) and the scene's objects from TF (frame ``<name>`` under panda_link0; the
scene file's pose until TF has one).

Frames are rendered at ``fps`` of the joint states' clock: a state whose stamp is at least a
frame period after the last rendered one is rendered, and everything published for it carries
its stamp (in simulated time, the simulated time of the state the picture shows).  States that
arrive while a frame is being rendered are skipped; when the simulation runs faster than the
renderer the camera delivers fewer frames per simulated second, never stale ones.  Only what
someone subscribes to is rendered.

Topics (``/camera/...``, realsense2_camera's names): ``color/image_raw`` (rgb8),
``color/camera_info``, ``depth/image_rect_raw`` (16UC1 mm, 0 = no reading),
``depth/camera_info``, ``aligned_depth_to_color/image_raw`` + ``camera_info`` (in
camera_color_optical_frame), ``depth/color/points`` (PointCloud2 x y z rgb, depth optical
frame, when ``pointcloud`` is on).  Static TF: ``<mount parent> -> camera_link`` and
realsense2_camera's frames under it.

Parameters: ``~config`` (config/camera.yaml), ``~scene`` (the scene file, "" = none), ``~nice``
(10) and ``~sched_idle`` (true): the renderer yields the CPU to the simulator (and to everything
else), so on a busy machine it renders fewer frames rather than slow the loop.
"""

from __future__ import annotations

import math
import os
import sys
import threading
from typing import Optional

import numpy as np

from . import camera_model as cm
from .camera_config import CameraConfig, frame_transforms, load_camera_config

NS = "/camera"
COLOR_FRAME = "camera_color_optical_frame"
DEPTH_FRAME = "camera_depth_optical_frame"
WORLD_FRAME = "panda_link0"


class FrameScheduler:
    """Which joint-state stamps become frames: the first, then each one at least a period after
    the last frame's, less twice the tolerance (on the frame grid while keeping up; re-anchored
    after a gap or when time jumps back, e.g. a restarted simulation)."""

    def __init__(self, fps: float, tolerance: float = 1e-3):
        if not (math.isfinite(fps) and fps > 0.0):
            raise ValueError(f"fps must be > 0, got {fps!r}")
        self.period = 1.0 / fps
        self.tolerance = tolerance
        self.next: Optional[float] = None
        self.last: Optional[float] = None

    def due(self, stamp: float) -> bool:
        if self.last is not None and stamp < self.last:
            self.next = None  # time went back
        if self.next is not None and stamp < self.next - self.tolerance:
            return False
        if self.last is not None and self.next is not None and stamp < self.last + self.period - 2.0 * self.tolerance:
            # the last frame came late (the renderer was busy) but within a period, so the grid was
            # kept: the grid alone let the state after it through, 33 ms later at 15 fps of 30 Hz
            return False
        if self.next is None or stamp >= self.next + self.period:
            self.next = stamp + self.period
        else:
            self.next += self.period
        self.last = stamp
        return True


# -- messages (plain functions of arrays; no node needed) ---------------------------------------

def image_msg(array: np.ndarray, encoding: str, stamp, frame_id: str):
    """sensor_msgs/Image of an H x W x 3 uint8 (rgb8) or H x W uint16 (16UC1) array."""
    from sensor_msgs.msg import Image

    a = np.ascontiguousarray(array)
    if encoding == "rgb8":
        if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
            raise ValueError(f"rgb8 needs an H x W x 3 uint8 array, got {a.dtype} {a.shape}")
        step = 3 * a.shape[1]
    elif encoding == "16UC1":
        if a.dtype != np.uint16 or a.ndim != 2:
            raise ValueError(f"16UC1 needs an H x W uint16 array, got {a.dtype} {a.shape}")
        a = a.astype("<u2", copy=False)
        step = 2 * a.shape[1]
    else:
        raise ValueError(f"unsupported encoding {encoding!r} (rgb8 or 16UC1)")
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(a.shape[0]), int(a.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = step
    msg.data = a.tobytes()
    return msg


def image_array(msg) -> np.ndarray:
    """The array of an rgb8 or 16UC1 sensor_msgs/Image (the inverse of image_msg)."""
    if msg.encoding == "rgb8":
        return np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step // 3, 3)[:, :msg.width]
    if msg.encoding == "16UC1":
        dt = np.dtype(">u2" if msg.is_bigendian else "<u2")
        return np.frombuffer(msg.data, dt).reshape(msg.height, msg.step // 2)[:, :msg.width].astype(np.uint16)
    raise ValueError(f"unsupported encoding {msg.encoding!r}")


def camera_info_msg(intr: cm.Intrinsics, stamp, frame_id: str):
    """sensor_msgs/CameraInfo of an ideal pinhole (plumb_bob, zero distortion, R = I)."""
    from sensor_msgs.msg import CameraInfo

    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = intr.width, intr.height
    msg.distortion_model = "plumb_bob"
    msg.D = [0.0] * 5
    msg.K = [intr.fx, 0.0, intr.cx, 0.0, intr.fy, intr.cy, 0.0, 0.0, 1.0]
    msg.R = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.P = [intr.fx, 0.0, intr.cx, 0.0, 0.0, intr.fy, intr.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


_CLOUD_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<u4")])


def point_cloud_msg(points: np.ndarray, colors: np.ndarray, stamp, frame_id: str):
    """sensor_msgs/PointCloud2, unordered (height 1), fields x y z rgb as realsense2_camera's
    (rgb: a FLOAT32 field holding the packed bytes 0x00RRGGBB, PCL's convention)."""
    from sensor_msgs.msg import PointCloud2, PointField

    pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    col = np.asarray(colors, dtype=np.uint8).reshape(-1, 3)
    if len(pts) != len(col):
        raise ValueError(f"{len(pts)} points but {len(col)} colours")
    rec = np.empty(len(pts), dtype=_CLOUD_DTYPE)
    rec["x"], rec["y"], rec["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    c = col.astype(np.uint32)
    rec["rgb"] = (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]
    msg = PointCloud2()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, len(pts)
    msg.fields = [PointField(name, off, PointField.FLOAT32, 1) for name, off in
                  (("x", 0), ("y", 4), ("z", 8), ("rgb", 12))]
    msg.is_bigendian = False
    msg.point_step = _CLOUD_DTYPE.itemsize
    msg.row_step = msg.point_step * len(pts)
    msg.is_dense = True
    msg.data = rec.tobytes()
    return msg


def point_cloud_arrays(msg) -> tuple:
    """(N x 3 float32 points, N x 3 uint8 colours) of a point_cloud_msg message."""
    rec = np.frombuffer(msg.data, dtype=_CLOUD_DTYPE, count=msg.width * msg.height)
    pts = np.column_stack((rec["x"], rec["y"], rec["z"]))
    rgb = rec["rgb"]
    col = np.column_stack(((rgb >> 16) & 255, (rgb >> 8) & 255, rgb & 255)).astype(np.uint8)
    return pts, col


def static_transform_msgs(cfg: CameraConfig, stamp) -> list:
    from geometry_msgs.msg import TransformStamped

    from ..panda.kinematics import matrix_to_quaternion

    out = []
    for parent, child, T in frame_transforms(cfg):
        msg = TransformStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = parent
        msg.child_frame_id = child
        t = msg.transform.translation
        t.x, t.y, t.z = (float(v) for v in T[:3, 3])
        r = msg.transform.rotation
        r.x, r.y, r.z, r.w = (float(v) for v in matrix_to_quaternion(T[:3, :3]))
        out.append(msg)
    return out


# -- the node ---------------------------------------------------------------------------------

class _LatestState:
    """The newest /joint_states (stamp and positions) and the fingers' last positions, handed
    from rospy's callback threads to the render loop."""

    #: The Franka Hand's joints; /joint_states with both makes /franka_gripper/joint_states redundant.
    FINGERS = ("panda_finger_joint1", "panda_finger_joint2")

    def __init__(self):
        self._cond = threading.Condition()
        self._arm = None  # (stamp, {name: position})
        self._fingers: dict = {}
        self._seq = 0
        #: Set once a /joint_states message has carried the arm and both fingers.
        self.fingers_in_joint_states = False

    def on_joint_states(self, msg) -> None:
        if len(msg.name) != len(msg.position):
            return
        pos = dict(zip(msg.name, msg.position))
        with self._cond:
            if "panda_joint1" in pos:
                self._arm = (msg.header.stamp, pos)
                self._seq += 1
                if not self.fingers_in_joint_states and all(f in pos for f in self.FINGERS):
                    self.fingers_in_joint_states = True
                self._cond.notify_all()
            else:
                self._fingers.update(pos)

    def on_finger_states(self, msg) -> None:
        if len(msg.name) == len(msg.position):
            with self._cond:
                self._fingers.update(zip(msg.name, msg.position))

    def wait_newer(self, seq: int, timeout: float):
        """(seq, stamp, positions incl. fingers) of a state newer than ``seq``, or None."""
        with self._cond:
            if not self._cond.wait_for(lambda: self._seq > seq, timeout):
                return None
            stamp, pos = self._arm
            merged = dict(self._fingers)
            merged.update(pos)
            return self._seq, stamp, merged


def _object_poses(buffer, names, stamp):
    """{name: 4x4} of the objects TF knows, at ``stamp`` or else the latest."""
    import rospy
    import tf2_ros

    from ..panda.kinematics import pose_from_position_quaternion

    out = {}
    for name in names:
        for when in (stamp, rospy.Time(0)):
            try:
                tr = buffer.lookup_transform(WORLD_FRAME, name, when).transform
            except (tf2_ros.LookupException, tf2_ros.ExtrapolationException, tf2_ros.ConnectivityException):
                continue
            out[name] = pose_from_position_quaternion(
                (tr.translation.x, tr.translation.y, tr.translation.z),
                (tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w))
            break
    return out


def lower_priority(increment: int, idle: bool = True) -> int:
    """Give the CPU to everything else first: raise the nice value of every thread of this process
    by ``increment`` (at most to 19) and, with ``idle``, put them in the SCHED_IDLE class (run only
    on a CPU nothing else wants).  Linux keeps both per thread; threads started later inherit the
    caller's.  Returns the new nice value."""
    target = min(19, os.getpriority(os.PRIO_PROCESS, 0) + increment)
    tids = os.listdir("/proc/self/task") if os.path.isdir("/proc/self/task") else ["0"]
    for tid in tids:
        try:
            os.setpriority(os.PRIO_PROCESS, int(tid), target)
            if idle and hasattr(os, "SCHED_IDLE"):
                os.sched_setscheduler(int(tid), os.SCHED_IDLE, os.sched_param(0))
        except (OSError, ValueError):
            pass  # a thread that has just ended
    return target


def main(argv=None) -> int:
    import rospy

    # No /clock subscription: the camera takes its time from the joint states it renders, and
    # every /clock subscriber costs the simulator's process a connection served clock_rate
    # times a wall second.  rospy's own clock is then the wall clock, used only for log
    # throttling.
    rospy.init_node("camera", argv=argv, disable_rostime=True)
    nice = rospy.get_param("~nice", 10)
    if isinstance(nice, bool) or not isinstance(nice, int) or not 0 <= nice <= 19:
        rospy.logfatal(f"camera: parameter ~nice must be a whole number in [0, 19], got {nice!r}")
        return 2
    idle = rospy.get_param("~sched_idle", True)
    if not isinstance(idle, bool):
        rospy.logfatal(f"camera: parameter ~sched_idle must be true or false, got {idle!r}")
        return 2
    lower_priority(nice, idle)
    import tf2_ros
    from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2

    from .renderer import CameraRenderer, DepthProcessor

    config_path = rospy.get_param("~config", "") or None
    scene_path = rospy.get_param("~scene", "") or ""
    try:
        cfg = load_camera_config(config_path)
        scene = None
        if scene_path:
            from ..hardware.scene import load_scene

            scene = load_scene(scene_path)
        renderer = CameraRenderer(cfg, scene)
    except (OSError, ValueError, KeyError) as exc:
        rospy.logfatal(f"camera: {exc}")
        return 2

    depth_proc = DepthProcessor(cfg, renderer.depth_intr)
    aligned_proc = DepthProcessor(cfg, renderer.color_intr, noise_seed_offset=1, holes=False)
    color_T_depth = np.linalg.inv(renderer.parent_T_color) @ renderer.parent_T_depth
    lo, hi = cfg.depth_range

    static = tf2_ros.StaticTransformBroadcaster()
    static.sendTransform(static_transform_msgs(cfg, rospy.Time(0)))  # static: valid at any time
    pub = {
        "color": rospy.Publisher(f"{NS}/color/image_raw", Image, queue_size=1),
        "color_info": rospy.Publisher(f"{NS}/color/camera_info", CameraInfo, queue_size=1),
        "depth": rospy.Publisher(f"{NS}/depth/image_rect_raw", Image, queue_size=1),
        "depth_info": rospy.Publisher(f"{NS}/depth/camera_info", CameraInfo, queue_size=1),
        "aligned": rospy.Publisher(f"{NS}/aligned_depth_to_color/image_raw", Image, queue_size=1),
        "aligned_info": rospy.Publisher(f"{NS}/aligned_depth_to_color/camera_info", CameraInfo, queue_size=1),
    }
    if cfg.pointcloud:
        pub["points"] = rospy.Publisher(f"{NS}/depth/color/points", PointCloud2, queue_size=1)

    state = _LatestState()
    rospy.Subscriber("joint_states", JointState, state.on_joint_states, queue_size=1)
    finger_sub = rospy.Subscriber("franka_gripper/joint_states", JointState, state.on_finger_states, queue_size=1)
    tf_buffer = None
    if renderer.objects:
        tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
        tf2_ros.TransformListener(tf_buffer)
    scheduler = FrameScheduler(cfg.fps)
    rospy.loginfo(f"camera: D435 on {cfg.mount_parent}, colour {cfg.color.width}x{cfg.color.height} "
                  f"{cfg.color.fov[0]:g}x{cfg.color.fov[1]:g} deg, depth {cfg.depth.width}x{cfg.depth.height} "
                  f"{cfg.depth.fov[0]:g}x{cfg.depth.fov[1]:g} deg, {cfg.fps:g} Hz, range {lo:g}-{hi:g} m, "
                  f"noise {'on' if cfg.noise else 'off'}, holes {'on' if cfg.holes else 'off'}, "
                  f"{len(renderer.objects)} scene objects")

    def wanted(*names):
        return any(n in pub and pub[n].get_num_connections() > 0 for n in names)

    seq = 0
    try:
        while not rospy.is_shutdown():
            got = state.wait_newer(seq, 0.5)
            if got is None:
                continue
            seq, stamp, positions = got
            if finger_sub is not None and state.fingers_in_joint_states:
                finger_sub.unregister()
                finger_sub = None
                rospy.logdebug("camera: /joint_states carries the fingers; franka_gripper/joint_states dropped")
            if not scheduler.due(stamp.to_sec()):
                continue
            need_color = wanted("color", "color_info", "aligned", "aligned_info", "points")
            need_depth = wanted("depth", "depth_info", "points")
            if not (need_color or need_depth):
                continue
            try:
                renderer.set_joint_positions(positions)
            except ValueError as exc:
                rospy.logwarn_throttle(5.0, f"camera: /joint_states ignored: {exc}")
                continue
            if tf_buffer is not None:
                for name, T in _object_poses(tf_buffer, renderer.objects, stamp).items():
                    renderer.set_object_pose(name, T)
            color = renderer.render_color() if need_color else None
            depth = renderer.render_depth() if need_depth else None
            if color is not None:
                pub["color"].publish(image_msg(color.rgb, "rgb8", stamp, COLOR_FRAME))
                pub["color_info"].publish(camera_info_msg(renderer.color_intr, stamp, COLOR_FRAME))
                if wanted("aligned", "aligned_info"):
                    pub["aligned"].publish(image_msg(aligned_proc.millimetres(color.depth), "16UC1", stamp,
                                                     COLOR_FRAME))
                    pub["aligned_info"].publish(camera_info_msg(renderer.color_intr, stamp, COLOR_FRAME))
            if depth is not None:
                mm = depth_proc.millimetres(depth.depth)
                pub["depth"].publish(image_msg(mm, "16UC1", stamp, DEPTH_FRAME))
                pub["depth_info"].publish(camera_info_msg(renderer.depth_intr, stamp, DEPTH_FRAME))
                if color is not None and "points" in pub and wanted("points"):
                    # realsense2_camera's points are the millimetre depth, deprojected
                    pts, col = cm.colored_point_cloud(mm * 1e-3, renderer.depth_intr,
                                                      color.rgb, renderer.color_intr, color_T_depth)
                    pub["points"].publish(point_cloud_msg(pts, col, stamp, DEPTH_FRAME))
    except rospy.ROSInterruptException:
        pass
    finally:
        renderer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
