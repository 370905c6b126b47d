"""The camera node's parts without a roscore: config/camera.yaml, the frame tree, the frame scheduler
and the realsense2_camera-style messages."""

import math

import numpy as np
import pytest
import yaml

from franka_robot_controller_pi.panda.kinematics import quaternion_to_matrix
from franka_robot_controller_pi.sensors.camera_config import (
    CameraConfig,
    frame_transforms,
    load_camera_config,
    mount_transforms,
)
from franka_robot_controller_pi.sensors.camera_model import intrinsics_from_fov
from franka_robot_controller_pi.sensors.camera_node import (
    FrameScheduler,
    camera_info_msg,
    image_array,
    image_msg,
    point_cloud_arrays,
    point_cloud_msg,
    static_transform_msgs,
)

# -- config ------------------------------------------------------------------------------------


def test_the_shipped_config_is_the_default_d435():
    cfg = load_camera_config()  # config/camera.yaml
    assert cfg == CameraConfig()
    assert (cfg.color.width, cfg.color.height, cfg.fps) == (640, 480, 15.0)
    assert cfg.color.fov == (69.0, 42.0) and cfg.depth.fov == (87.0, 58.0)
    assert cfg.depth_range == (0.3, 3.0)
    assert not cfg.noise and not cfg.holes


def test_config_values_are_read():
    cfg = load_camera_config({"fps": 30, "color": {"width": 1280, "height": 720}, "noise": {"enabled": True},
                              "holes": True, "mount": {"xyz": [0.0, 0.0, 0.1]}})
    assert cfg.fps == 30.0 and cfg.color.width == 1280 and cfg.color.fov == (69.0, 42.0)
    assert cfg.noise and cfg.holes and cfg.mount_xyz == (0.0, 0.0, 0.1) and cfg.mount_parent == "panda_hand"


@pytest.mark.parametrize("data,words", [
    ({"fsp": 15}, ["unknown", "fsp"]),
    ({"fps": "fast"}, ["fps", "'fast'"]),
    ({"fps": 0}, ["fps", "0"]),
    ({"color": {"width": 640.5}}, ["color.width", "640.5"]),
    ({"depth": {"fov": [87.0]}}, ["depth.fov", "2 numbers"]),
    ({"depth": {"fov": [87.0, 200.0]}}, ["depth.fov[1]", "200"]),
    ({"depth": {"resolution": 3}}, ["unknown", "resolution"]),
    ({"depth_range": [3.0, 0.3]}, ["depth_range", "min < max"]),
    ({"mount": {"parent": ""}}, ["mount.parent"]),
    ({"mount": {"xyz": [0, 0, float("nan")]}}, ["mount.xyz[2]", "nan"]),
    ({"noise": {"enabled": "yes"}}, ["noise.enabled", "'yes'"]),
    ({"noise": {"seed": -1}}, ["noise.seed", "-1"]),
    ({"holes": 1}, ["holes", "1"]),
])
def test_bad_config_is_refused_naming_key_and_value(data, words):
    with pytest.raises(ValueError) as err:
        load_camera_config(data)
    for w in words:
        assert w in str(err.value)


def test_bad_config_file_names_the_file(tmp_path):
    p = tmp_path / "cam.yaml"
    p.write_text("fps: [15\n")
    with pytest.raises(ValueError, match="cam.yaml"):
        load_camera_config(str(p))
    p.write_text(yaml.safe_dump({"holes": "no"}))
    with pytest.raises(ValueError, match=r"cam\.yaml: holes"):
        load_camera_config(str(p))
    p.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match=r"cam\.yaml: must be a mapping"):
        load_camera_config(str(p))
    with pytest.raises(OSError):
        load_camera_config(str(tmp_path / "missing.yaml"))


# -- frames ------------------------------------------------------------------------------------


def test_frame_tree_is_realsense2_cameras_under_the_mount():
    cfg = CameraConfig()
    tree = {child: (parent, T) for parent, child, T in frame_transforms(cfg)}
    assert tree["camera_link"][0] == "panda_hand"
    for f in ("camera_depth_optical_frame", "camera_color_optical_frame", "camera_aligned_depth_to_color_frame"):
        assert f in tree
    # optical frames: z along camera_link's x (forward), x along -y (right), y along -z (down)
    R = tree["camera_depth_optical_frame"][1][:3, :3]
    np.testing.assert_allclose(R[:, 2], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(R[:, 0], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-12)
    hand_T_color, hand_T_depth = mount_transforms(cfg)
    # Both look along the hand's z axis (Figure 6), the colour imager 15 mm along camera_link's y.
    np.testing.assert_allclose(hand_T_depth[:3, 2], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(hand_T_color[:3, 2], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(hand_T_depth[:3, 3], [0.05, 0.0, 0.06], atol=1e-12)
    np.testing.assert_allclose(hand_T_color[:3, 3] - hand_T_depth[:3, 3], [0.0, 0.015, 0.0], atol=1e-12)


def test_static_transform_messages_carry_the_tree():
    cfg = CameraConfig()
    msgs = static_transform_msgs(cfg, stamp=None)
    tree = frame_transforms(cfg)
    assert [(m.header.frame_id, m.child_frame_id) for m in msgs] == [(p, c) for p, c, _ in tree]
    for m, (_, _, T) in zip(msgs, tree):
        r = m.transform.rotation
        np.testing.assert_allclose(quaternion_to_matrix(r.x, r.y, r.z, r.w), T[:3, :3], atol=1e-9)
        t = m.transform.translation
        np.testing.assert_allclose([t.x, t.y, t.z], T[:3, 3], atol=1e-12)


# -- scheduler ---------------------------------------------------------------------------------


def test_scheduler_takes_every_other_state_at_15_of_30_hz():
    s = FrameScheduler(15.0)
    stamps = [k * 0.001 * round(1000 / 30) + 0.001 * (k % 3 == 0) for k in range(60)]  # ms-granular 30 Hz
    taken = [t for t in stamps if s.due(t)]
    assert len(taken) == pytest.approx(30, abs=1)
    assert all(d >= 1 / 15 - 0.002 for d in np.diff(taken))


def test_scheduler_after_a_late_frame_waits_a_period_from_it():
    s = FrameScheduler(10.0)
    assert s.due(1.0)
    assert s.due(1.17)  # the renderer was busy: this state came 70 ms after the frame's due time
    assert not s.due(1.2), "a frame 30 ms after the last one"
    assert s.due(1.27)


def test_no_two_frames_closer_than_a_period_whatever_the_states_timing():
    rng = np.random.default_rng(7)
    for fps in (10.0, 15.0, 30.0):
        s = FrameScheduler(fps)
        stamps = np.cumsum(rng.choice([0.001, 0.0333, 0.0334, 0.05, 0.1, 0.3], size=3000))
        taken = [t for t in stamps if s.due(float(t))]
        assert len(taken) > 100
        assert np.diff(taken).min() >= 1.0 / fps - 2 * s.tolerance - 1e-12


def test_scheduler_skips_when_behind_and_restarts_when_time_goes_back():
    s = FrameScheduler(10.0)
    assert s.due(1.0)
    assert not s.due(1.05)
    assert s.due(1.1)
    assert s.due(2.0)  # a gap (slow renderer): the next frame is a period after this one
    assert not s.due(2.05) and s.due(2.1)
    assert s.due(0.5)  # a restarted simulation
    assert not s.due(0.55)
    with pytest.raises(ValueError, match="fps"):
        FrameScheduler(0.0)


# -- messages ----------------------------------------------------------------------------------


def test_image_messages_round_trip_with_realsense_encodings():
    rgb = np.random.default_rng(0).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    msg = image_msg(rgb, "rgb8", None, "camera_color_optical_frame")
    assert (msg.encoding, msg.height, msg.width, msg.step, msg.is_bigendian) == ("rgb8", 48, 64, 192, 0)
    assert msg.header.frame_id == "camera_color_optical_frame" and len(msg.data) == 48 * 64 * 3
    np.testing.assert_array_equal(image_array(msg), rgb)
    depth = np.array([[0, 300, 480], [3000, 65535, 1]], dtype=np.uint16)
    msg = image_msg(depth, "16UC1", None, "camera_depth_optical_frame")
    assert (msg.encoding, msg.step) == ("16UC1", 6)
    assert msg.data[2:4] == (300).to_bytes(2, "little")
    np.testing.assert_array_equal(image_array(msg), depth)
    with pytest.raises(ValueError, match="rgb8"):
        image_msg(depth, "rgb8", None, "x")
    with pytest.raises(ValueError, match="16UC1"):
        image_msg(depth.astype(float), "16UC1", None, "x")
    with pytest.raises(ValueError, match="bgr8"):
        image_msg(rgb, "bgr8", None, "x")


def test_camera_info_k_and_p_from_the_fields_of_view():
    intr = intrinsics_from_fov(640, 480, 87.0, 58.0)
    msg = camera_info_msg(intr, None, "camera_depth_optical_frame")
    fx, fy = msg.K[0], msg.K[4]
    assert math.degrees(2 * math.atan(320 / fx)) == pytest.approx(87.0)
    assert math.degrees(2 * math.atan(240 / fy)) == pytest.approx(58.0)
    assert (msg.K[2], msg.K[5], msg.K[8]) == (319.5, 239.5, 1.0)
    assert list(msg.P) == [fx, 0, 319.5, 0, 0, fy, 239.5, 0, 0, 0, 1, 0]
    assert (msg.width, msg.height, msg.distortion_model, list(msg.D)) == (640, 480, "plumb_bob", [0.0] * 5)


def test_point_cloud_round_trip_and_fields():
    pts = np.array([[0.1, -0.2, 0.5], [0.0, 0.0, 2.9]], dtype=np.float32)
    col = np.array([[255, 0, 10], [1, 2, 3]], dtype=np.uint8)
    msg = point_cloud_msg(pts, col, None, "camera_depth_optical_frame")
    assert [f.name for f in msg.fields] == ["x", "y", "z", "rgb"]
    assert [f.offset for f in msg.fields] == [0, 4, 8, 12]
    assert (msg.height, msg.width, msg.point_step, msg.row_step, msg.is_dense) == (1, 2, 16, 32, True)
    p2, c2 = point_cloud_arrays(msg)
    np.testing.assert_array_equal(p2, pts)
    np.testing.assert_array_equal(c2, col)
    # PCL's packed rgb: 0x00RRGGBB in the bytes of the float field
    assert int.from_bytes(msg.data[12:16], "little") == 0xFF000A
    with pytest.raises(ValueError, match="colours"):
        point_cloud_msg(pts, col[:1], None, "x")


# -- the node's state hand-over and priority ------------------------------------------------------


def test_latest_state_merges_the_fingers_and_wakes_on_arm_states_only():
    from sensor_msgs.msg import JointState

    from franka_robot_controller_pi.sensors.camera_node import _LatestState

    s = _LatestState()
    s.on_finger_states(JointState(name=["panda_finger_joint1", "panda_finger_joint2"], position=[0.01, 0.01]))
    assert s.wait_newer(0, 0.01) is None  # fingers alone are no frame
    s.on_joint_states(JointState(name=["panda_joint1", "panda_joint2"], position=[0.1]))  # malformed: ignored
    assert s.wait_newer(0, 0.01) is None
    arm = JointState(name=[f"panda_joint{i}" for i in range(1, 8)], position=[0.1 * i for i in range(7)])
    arm.header.stamp.secs = 3
    s.on_joint_states(arm)
    seq, stamp, pos = s.wait_newer(0, 0.01)
    assert seq == 1 and stamp.secs == 3
    assert pos["panda_joint2"] == pytest.approx(0.1) and pos["panda_finger_joint1"] == 0.01
    assert s.wait_newer(seq, 0.01) is None


def test_latest_state_notices_joint_states_carrying_the_fingers():
    """The node drops its franka_gripper/joint_states subscription once /joint_states has both fingers."""
    from sensor_msgs.msg import JointState

    from franka_robot_controller_pi.sensors.camera_node import _LatestState

    arm_names = [f"panda_joint{i}" for i in range(1, 8)]
    s = _LatestState()
    s.on_joint_states(JointState(name=arm_names, position=[0.0] * 7))
    s.on_joint_states(JointState(name=arm_names + ["panda_finger_joint1"], position=[0.0] * 8))
    assert not s.fingers_in_joint_states  # no arm, or one finger only: the gripper's topic is still needed
    s.on_joint_states(JointState(name=["panda_finger_joint1", "panda_finger_joint2"], position=[0.02, 0.02]))
    assert not s.fingers_in_joint_states  # fingers without the arm are not the simulator's /joint_states
    s.on_joint_states(JointState(name=arm_names + ["panda_finger_joint1", "panda_finger_joint2"],
                                 position=[0.0] * 7 + [0.03, 0.03]))
    assert s.fingers_in_joint_states
    _, _, pos = s.wait_newer(0, 0.01)
    assert pos["panda_finger_joint2"] == 0.03


def test_lower_priority_reaches_every_thread(tmp_path):
    import subprocess
    import sys

    script = (
        "import os, threading, time\n"
        "from franka_robot_controller_pi.sensors.camera_node import lower_priority\n"
        "tid = []\n"
        "ev = threading.Event()\n"
        "t = threading.Thread(target=lambda: (tid.append(threading.get_native_id()), ev.wait()))\n"
        "t.start()\n"
        "time.sleep(0.1)\n"
        "base = os.getpriority(os.PRIO_PROCESS, 0)\n"
        "new = lower_priority(3)\n"
        "print(base, new, os.getpriority(os.PRIO_PROCESS, 0), os.getpriority(os.PRIO_PROCESS, tid[0]),\n"
        "      int(os.sched_getscheduler(tid[0]) == os.SCHED_IDLE), int(os.sched_getscheduler(0) == os.SCHED_IDLE))\n"
        "ev.set()\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    base, new, main_thread, other_thread, idle_other, idle_main = map(int, out.stdout.split())
    assert new == min(19, base + 3) == main_thread == other_thread
    assert idle_other == idle_main == 1  # SCHED_IDLE: only CPU time nothing else wants
