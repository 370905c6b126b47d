"""Settle detection and the target -> IK -> command logic of follow_marker, without ROS."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped

from franka_robot_controller_pi.cartesian import follow_marker as F
from franka_robot_controller_pi.panda import kinematics as K
from franka_robot_controller_pi.panda.limits import FCI_LIMITS, JOINT_NAMES, START_POSE

Q_GOAL = np.radians([20.0, -30.0, 10.0, -120.0, 15.0, 100.0, 30.0])


def shifted(T, dx):
    T = T.copy()
    T[0, 3] += dx
    return T


# --------------------------------------------------------------------------- SettleDetector


def test_nothing_before_a_target():
    s = F.SettleDetector(0.5)
    assert s.poll(0.0) is None and s.poll(100.0) is None and not s.pending


def test_reports_once_after_settle_time():
    s = F.SettleDetector(0.5)
    T = K.pose("panda_hand", Q_GOAL)
    s.update(T, 1.0)
    assert s.poll(1.0) is None and s.poll(1.49) is None
    out = s.poll(1.5)
    assert np.array_equal(out, T)
    assert s.poll(2.0) is None and s.poll(10.0) is None


def test_moving_target_is_not_reported_until_it_stops():
    s = F.SettleDetector(0.5)
    T = K.pose("panda_hand", Q_GOAL)
    for i in range(20):  # dragged for 2 s at 10 Hz
        s.update(shifted(T, 0.01 * i), 0.1 * i)
        assert s.poll(0.1 * i) is None
    last = 1.9
    assert s.poll(last + 0.49) is None
    assert np.allclose(s.poll(last + 0.5), shifted(T, 0.19))


def test_republishing_the_same_pose_settles_and_is_not_resent():
    s = F.SettleDetector(0.5)
    T = K.pose("panda_hand", Q_GOAL)
    sent = 0
    for i in range(50):  # a script republishing at 10 Hz, with tiny noise below tolerance
        s.update(shifted(T, 1e-6 * (i % 2)), 0.1 * i)
        sent += s.poll(0.1 * i) is not None
    assert sent == 1


def test_new_target_after_dispatch_is_reported_again():
    s = F.SettleDetector(0.2)
    T = K.pose("panda_hand", Q_GOAL)
    s.update(T, 0.0)
    assert s.poll(0.3) is not None
    s.update(shifted(T, 0.05), 1.0)
    assert s.poll(1.1) is None
    assert np.allclose(s.poll(1.2), shifted(T, 0.05))


def test_rotation_only_change_counts():
    s = F.SettleDetector(0.1)
    T = K.pose("panda_hand", Q_GOAL)
    s.update(T, 0.0)
    assert s.poll(0.2) is not None
    T2 = T.copy()
    T2[:3, :3] = T[:3, :3] @ K.rot_z(0.01)
    s.update(T2, 1.0)
    assert s.pending


def test_clock_jumping_back_restarts_the_wait():
    s = F.SettleDetector(0.5)
    s.update(K.pose("panda_hand", Q_GOAL), 10.0)
    assert s.poll(0.2) is None  # sim time reset to 0.2: wait again from there
    assert s.poll(0.6) is None
    assert s.poll(0.7) is not None


def test_invalid_settle_time():
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError):
            F.SettleDetector(bad)


# --------------------------------------------------------------------------- FollowLogic


def test_velocity_is_converted_once_and_capped():
    assert F.joint_velocities(10.0) == pytest.approx((math.radians(10.0),) * 7)
    v = F.joint_velocities(1000.0)
    assert v == pytest.approx(tuple(FCI_LIMITS.dq_max))
    for bad in (0.0, -5.0, math.nan):
        with pytest.raises(ValueError):
            F.joint_velocities(bad)


def test_logic_sends_nothing_without_target():
    logic = F.FollowLogic()
    logic.on_joint_positions(START_POSE)
    for t in np.arange(0.0, 5.0, 0.05):
        assert logic.step(t) == (None, None)


def test_logic_solves_after_settle_and_sends_once():
    # A generous IK budget: the behaviour under test is the settling, not the solver's speed on a busy machine.
    logic = F.FollowLogic(settle_time=0.5, velocity_deg_s=10.0, ik_timeout=2.0)
    logic.on_joint_positions(START_POSE)
    T = K.pose("panda_hand", Q_GOAL)
    logic.on_target(T, 1.0)
    assert logic.step(1.2) == (None, None)
    cmd, log = logic.step(1.5)
    assert cmd is not None and "sending" in log
    Ta = K.pose("panda_hand", cmd.positions)
    assert np.linalg.norm(Ta[:3, 3] - T[:3, 3]) < 1e-4
    assert K.rotation_angle(Ta[:3, :3] @ T[:3, :3].T) < math.radians(0.1)
    assert cmd.velocities == pytest.approx((math.radians(10.0),) * 7)
    assert np.all(FCI_LIMITS.within_position(cmd.positions))
    assert logic.step(2.0) == (None, None)


def test_logic_failed_ik_sends_nothing_and_says_why():
    logic = F.FollowLogic(settle_time=0.0)
    logic.on_joint_positions(START_POSE)
    T = np.eye(4)
    T[:3, 3] = (1.5, 0.0, 0.5)
    logic.on_target(T, 0.0)
    cmd, log = logic.step(0.0)
    assert cmd is None and "IK failed" in log and "reach" in log
    assert not logic.last_result.success


def test_logic_without_joint_states_sends_nothing_and_keeps_the_target_for_them():
    """A target (a latched one, published at start-up) that comes before the first joint state
    waits for it instead of being dropped (cartesian_pose.test lost its target that way once)."""
    logic = F.FollowLogic(settle_time=0.0, ik_timeout=2.0)
    T = K.pose("panda_hand", Q_GOAL)
    logic.on_target(T, 0.0)
    for t in (0.1, 0.2, 0.5):
        assert logic.step(t) == (None, None)
    logic.on_joint_positions(START_POSE)
    cmd, log = logic.step(0.6)
    assert cmd is not None and "sending" in log
    assert np.linalg.norm(K.pose("panda_hand", cmd.positions)[:3, 3] - T[:3, 3]) < 1e-4
    assert logic.step(0.7) == (None, None)  # sent once


def test_logic_other_link():
    logic = F.FollowLogic(settle_time=0.0, link="panda_EE")
    logic.on_joint_positions(START_POSE)
    T = K.pose("panda_EE", Q_GOAL)
    logic.on_target(T, 0.0)
    cmd, _ = logic.step(0.0)
    assert np.linalg.norm(K.pose("panda_EE", cmd.positions)[:3, 3] - T[:3, 3]) < 1e-4
    with pytest.raises(ValueError):
        F.FollowLogic(link="world")


# --------------------------------------------------------------------------- message helpers


def _pose_stamped(T, frame="panda_link0"):
    ps = PoseStamped()
    ps.header.frame_id = frame
    ps.pose = F.pose_msg_from_matrix(T)
    return ps


def test_target_from_pose_stamped():
    T = K.pose("panda_hand", Q_GOAL)
    assert np.allclose(F.target_from_pose_stamped(_pose_stamped(T)), T, atol=1e-12)
    assert np.allclose(F.target_from_pose_stamped(_pose_stamped(T, "")), T, atol=1e-12)
    with pytest.raises(ValueError, match="frame"):
        F.target_from_pose_stamped(_pose_stamped(T, "world"))
    with pytest.raises(ValueError, match="quaternion"):
        F.target_from_pose_stamped(PoseStamped())  # zero quaternion
    bad = _pose_stamped(T)
    bad.pose.position.y = math.nan
    with pytest.raises(ValueError, match="finite"):
        F.target_from_pose_stamped(bad)


def test_command_message():
    js = F.command_to_joint_state(F.JointCommand(tuple(Q_GOAL), F.joint_velocities(10.0)))
    assert list(js.name) == list(JOINT_NAMES)
    assert np.allclose(js.position, Q_GOAL) and np.allclose(js.velocity, math.radians(10.0))


def test_interactive_marker_message():
    T = K.pose("panda_hand", START_POSE)
    im = F.make_interactive_marker(T)
    assert im.header.frame_id == "panda_link0" and im.name == F.MARKER_NAME
    assert len(im.controls) == 7
    for c in im.controls:
        o = c.orientation
        assert abs(math.sqrt(o.x**2 + o.y**2 + o.z**2 + o.w**2) - 1.0) < 1e-12, c.name
    assert np.allclose(F.target_from_pose_stamped(_pose_stamped(T)), T, atol=1e-12)
