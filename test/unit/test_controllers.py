"""The controllers on the ideal FakeRobotHW with FakeNodeHandle topics (no roscore, no pybullet)."""

from __future__ import annotations

import logging
import math
import os
import threading
import time as wall

import numpy as np
import pytest
import yaml
from sensor_msgs.msg import JointState

from franka_robot_controller_pi.control.controller_interface import ControllerError, ControllerState
from franka_robot_controller_pi.control.controller_manager import STRICT, ControllerManager
from franka_robot_controller_pi.control.node_handle import FakeNodeHandle
from franka_robot_controller_pi.control.plugins import PluginRegistry
from franka_robot_controller_pi.controllers import base
from franka_robot_controller_pi.controllers.constant_velocity import JointPositionConstantVelocityController
from franka_robot_controller_pi.controllers.example import JointPositionExampleController
from franka_robot_controller_pi.controllers.forward import (
    JointGroupEffortController,
    JointGroupPositionController,
    JointGroupVelocityController,
)
from franka_robot_controller_pi.controllers.jerk_limited import JointPositionJerkLimitedController
from franka_robot_controller_pi.controllers.motion import rest_to_rest_duration
from franka_robot_controller_pi.controllers.state import FrankaStateController
from franka_robot_controller_pi.controllers.trapezoid import JointPositionController
from franka_robot_controller_pi.controllers.velocity import JointVelocityController
from franka_robot_controller_pi.hardware.fake_hw import FakeRobotHW
from franka_robot_controller_pi.hardware.hardware_interface import (
    ControllerInfo,
    FrankaCartesianPoseHandle,
    FrankaCartesianVelocityHandle,
    FrankaPoseCartesianInterface,
    FrankaVelocityCartesianInterface,
)
from franka_robot_controller_pi.panda.limits import FCI_LIMITS, JOINT_NAMES, START_POSE

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TOPIC = "/franka_robot/teleop_cmd"
VEL_TOPIC = "/franka_robot/teleop_cmd_vel"  # the velocity controller's own topic (issue 15)
DT = 1e-3
J = JOINT_NAMES
LOGGER = "franka_robot_controller_pi.controllers"
ACC = np.array(FCI_LIMITS.ddq_max) / 15.0


def generated_messages() -> dict:
    """The messages the controllers publish, built by genpy from their .msg files as catkin would
    (no devel space): franka_msgs from standard_packages/, JointGoalStatus from msg/."""
    import genpy.dynamic

    header = open("/usr/share/std_msgs/msg/Header.msg").read()

    def build(type_name, path, deps):
        text = open(path).read()
        for dep, dep_text in deps:
            text += "\n" + "=" * 80 + f"\nMSG: {dep}\n" + dep_text
        return genpy.dynamic.generate_dynamic(type_name, text)

    franka_dir = os.path.join(REPO, "standard_packages", "franka_msgs", "msg")
    errors = open(os.path.join(franka_dir, "Errors.msg")).read()
    franka = build("franka_msgs/FrankaState", os.path.join(franka_dir, "FrankaState.msg"),
                   [("franka_msgs/Errors", errors), ("std_msgs/Header", header)])
    status_type = "franka_robot_controller_pi/JointGoalStatus"
    status = build(status_type, os.path.join(REPO, "msg", "JointGoalStatus.msg"), [("std_msgs/Header", header)])
    return {
        "franka_msgs/FrankaState": franka["franka_msgs/FrankaState"],
        "franka_msgs/Errors": franka["franka_msgs/Errors"],
        status_type: status[status_type],
    }


def serialized(msg) -> bytes:
    import io

    buf = io.BytesIO()
    msg.serialize(buf)  # checks field types and fixed array lengths
    return buf.getvalue()


class Rig:
    """One controller on FakeRobotHW, stepped read -> update -> write as the control loop does."""

    def __init__(self, cls, name, params=None, q0=START_POSE, start=True):
        self.hw = FakeRobotHW(q0=q0)
        p = {"joint_names": list(J)}
        p.update(params or {})
        self.root = FakeNodeHandle("/", {f"/{name}": p})
        self.nh = self.root.child(name)
        self.ctrl = cls()
        self.ctrl.name = name
        self.ctrl.type_name = cls.__name__
        claims = self.ctrl._do_init(self.hw, self.root, self.nh)
        self.info = ControllerInfo(name, cls.__name__, claims)
        self.t = 0.0
        self.positions = []  # commanded positions, per cycle
        if start:
            self.start()

    def start(self):
        self.hw.do_switch([self.info], [])
        self.hw.read(self.t, DT)
        self.ctrl._do_start(self.t)

    def stop(self):
        self.ctrl._do_stop(self.t)
        self.hw.do_switch([], [self.info])

    def send(self, names, position, velocity=(), frame_id=""):
        msg = JointState(name=list(names), position=list(position), velocity=list(velocity))
        msg.header.frame_id = frame_id
        self.root.publish(self.ctrl.command_topic, msg)

    def send_on(self, topic, names, position, velocity=()):
        self.root.publish(topic, JointState(name=list(names), position=list(position), velocity=list(velocity)))

    def step(self, n=1, until=None):
        for i in range(n):
            self.t += DT
            self.hw.read(self.t, DT)
            self.ctrl.update(self.t, DT)
            self.hw.write(self.t, DT)
            self.positions.append(self.hw.position_command.copy())
            if until is not None and until():
                return i + 1
        return n

    @property
    def q(self):
        return self.hw._q_true.copy()


def reached(rig):
    return lambda: rig.ctrl.status is not None and rig.ctrl.status.goal_reached


# -- trapezoid position controller ------------------------------------------------------------------


def test_trapezoid_reaches_goal_in_closed_form_time():
    rig = Rig(JointPositionController, "joint_position_controller_pi")
    assert rig.ctrl.claimed[0].resources == frozenset(J)
    goal1 = START_POSE[0] + math.radians(15)
    goal4 = START_POSE[3] + math.radians(15)
    v = math.radians(10)
    rig.send([J[3], J[0]], [goal4, goal1], [v, v])  # any order, a subset
    n = rig.step(10_000, until=reached(rig))
    expected = max(rest_to_rest_duration(math.radians(15), v, ACC[j]) for j in (0, 3))
    assert expected <= n * DT <= expected + 2 * DT
    q = rig.q
    assert q[0] == goal1 and q[3] == goal4  # exactly on the goal
    others = [1, 2, 4, 5, 6]
    assert np.all(q[others] == START_POSE[others])
    st = rig.ctrl.status
    assert st.goal_reached and not st.active and st.goal_seq == 1
    assert st.goal[0] == goal1 and st.commanded[0] == goal1


def test_trapezoid_empty_velocity_is_one_degree_per_second():
    rig = Rig(JointPositionController, "joint_position_controller_pi")
    rig.send([J[6]], [START_POSE[6] + math.radians(2)])
    n = rig.step(10_000, until=reached(rig))
    expected = rest_to_rest_duration(math.radians(2), math.radians(1), ACC[6])
    assert expected <= n * DT <= expected + 2 * DT


def test_malformed_message_changes_nothing(caplog):
    rig = Rig(JointPositionController, "joint_position_controller_pi")
    goal = START_POSE[1] + 0.2
    rig.send([J[1]], [goal], [0.3])
    rig.step(300)
    q_mid = rig.q
    bad = [
        JointState(name=[J[1]], position=[float("nan")], velocity=[0.3]),
        JointState(name=[J[1], J[1]], position=[0.0, 0.0]),
        JointState(name=["panda_joint9"], position=[0.0]),
        JointState(name=[J[0], J[2]], position=[0.1], velocity=[0.1, 0.1]),
        JointState(name=[J[3]], position=[0.5]),  # J4 must be negative
        JointState(name=[J[0]], position=[0.1], velocity=[5.0]),
    ]
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        for msg in bad:
            rig.root.publish(TOPIC, msg)
    assert rig.ctrl.rejected == len(bad)
    lines = [r for r in caplog.records if r.name == LOGGER]
    assert len(lines) == len(bad)  # one clear line per rejected message
    assert "panda_joint2 goal is nan" in lines[0].getMessage()
    assert "named twice" in lines[1].getMessage()
    # the motion goes on to the first goal, untouched
    rig.step(1)
    assert rig.q[1] > q_mid[1]
    rig.step(10_000, until=reached(rig))
    assert rig.q[1] == goal
    assert np.all(np.delete(rig.q, 1) == np.delete(START_POSE, 1))
    assert rig.ctrl.status.goal_seq == 1


def test_two_messages_between_cycles_are_both_applied():
    rig = Rig(JointPositionController, "joint_position_controller_pi")
    rig.send([J[0]], [0.1], [0.5])
    rig.send([J[2]], [-0.1], [0.5])  # before the loop took the first one
    rig.step(10_000, until=reached(rig))
    assert rig.q[0] == 0.1 and rig.q[2] == -0.1
    assert rig.ctrl.status.goal_seq == 2


def test_other_joints_keep_their_goals_and_new_goal_mid_motion():
    rig = Rig(JointPositionController, "joint_position_controller_pi")
    rig.send([J[0]], [0.3], [0.5])
    rig.step(200)
    rig.send([J[4]], [-0.2], [0.5])  # joint 1 keeps going
    rig.step(100)
    rig.send([J[0]], [-0.1], [0.5])  # behind joint 1: it brakes and reverses
    rig.step(20_000, until=reached(rig))
    assert rig.q[0] == -0.1 and rig.q[4] == -0.2
    cmd = np.array(rig.positions)
    v = np.diff(cmd, axis=0) / DT
    a = np.diff(v, axis=0) / DT
    assert np.all(np.abs(a) <= ACC * (1 + 1e-6) + 1e-6)  # smooth through both goal changes


def test_synchronized_joints_arrive_together():
    rig = Rig(JointPositionController, "joint_position_controller_pi", {"synchronize": True})
    goal = START_POSE + np.deg2rad([20, -10, 5, 30, -15, 10, 40])
    goal = np.clip(goal, FCI_LIMITS.q_min, FCI_LIMITS.q_max)
    rig.send(J, goal, [0.4] * 7)
    rig.step(20_000, until=reached(rig))
    cmd = np.array(rig.positions)
    last_move = [np.flatnonzero(cmd[:, j] != goal[j])[-1] for j in range(7)]
    assert max(last_move) - min(last_move) <= 1
    assert np.all(rig.q == goal)


def test_goals_sent_while_stopped_are_ignored():
    rig = Rig(JointPositionController, "joint_position_controller_pi", start=False)
    rig.send([J[0]], [0.5], [1.0])
    rig.start()
    rig.step(500)
    assert np.all(rig.q == START_POSE)
    assert rig.ctrl.status.goal_seq == 0


def test_status_topic_published_on_change_and_at_rate(monkeypatch):
    msgs_cls = generated_messages()
    monkeypatch.setattr(base, "load_message", lambda name: msgs_cls.get(name))
    rig = Rig(JointPositionController, "joint_position_controller_pi")
    pub = rig.ctrl.status_publisher
    for _ in range(1000):  # 1 s idle
        rig.step(1)
        assert pub.flush(2.0)
    msgs = rig.root.published("/joint_position_controller_pi/status")
    assert 10 <= len(msgs) <= 11
    assert msgs[0].controller == "joint_position_controller_pi" and list(msgs[0].name) == list(J)
    assert msgs[0].header.stamp.to_sec() == pytest.approx(DT)
    assert msgs[-1].goal_reached and not msgs[-1].active
    assert serialized(msgs[-1])
    before = len(msgs)
    rig.send([J[0]], [0.05], [0.5])
    rig.step(1)
    assert pub.flush(2.0)
    msgs = rig.root.published("/joint_position_controller_pi/status")
    assert len(msgs) == before + 1 and msgs[-1].active and msgs[-1].goal_seq == 1  # on change, at once
    rig.stop()
    deadline = wall.monotonic() + 2.0
    while pub.running and wall.monotonic() < deadline:
        wall.sleep(0.01)
    assert not pub.running  # the publisher thread ends with stopping()


@pytest.mark.parametrize(
    "params,needle",
    [
        ({"acceleration_divider": 0.0}, "acceleration_divider = 0.0"),
        ({"acceleration_divider": 1.0}, "must be in [4.0"),
        ({"acceleration_divider": "15"}, "must be a number"),
        ({"synchronize": "yes"}, "synchronize = 'yes'"),
        ({"goal_tolerance": -1.0}, "goal_tolerance"),
        ({"joint_names": list(J[:6])}, "joint_names"),
        ({"joint_names": list(J[:6]) + ["panda_joint8"]}, "exactly the 7 arm joints"),
        ({"command_topic": ""}, "command_topic"),
    ],
)
def test_bad_parameters_refuse_init(params, needle):
    with pytest.raises(ControllerError) as exc:
        Rig(JointPositionController, "joint_position_controller_pi", params, start=False)
    assert needle in str(exc.value)


def test_custom_command_topic():
    rig = Rig(JointPositionController, "joint_position_controller_pi", {"command_topic": "/other/cmd"})
    rig.send_on(TOPIC, [J[0]], [0.1], [0.5])  # the default topic: not subscribed
    rig.root.publish("/other/cmd", JointState(name=[J[2]], position=[0.1], velocity=[0.5]))
    rig.step(5000, until=reached(rig))
    assert rig.q[0] == START_POSE[0] and rig.q[2] == 0.1


# -- constant velocity ------------------------------------------------------------------------------


def test_constant_velocity_controller_steps_and_arrives():
    rig = Rig(JointPositionConstantVelocityController, "joint_position_constant_velocity_controller_pi")
    goal = START_POSE[0] + math.radians(15)
    v = math.radians(10)
    rig.send([J[0]], [goal], [v])
    rig.step(2)
    cmd = np.array(rig.positions)
    assert cmd[1, 0] - cmd[0, 0] == pytest.approx(v * DT)  # direction * v * period
    n = rig.step(5000, until=reached(rig))
    assert abs(rig.q[0] - goal) < 0.001
    assert (n + 2) * DT == pytest.approx(math.radians(15) / v, abs=0.001 / v + 2 * DT)
    rig.send([J[0]], [float("inf")], [v])
    assert rig.ctrl.rejected == 1


# -- velocity -------------------------------------------------------------------------------------


def test_velocity_controller_runs_for_duration_and_stops_exactly():
    rig = Rig(JointVelocityController, "joint_velocity_controller_pi")
    assert rig.ctrl.claimed[0].hardware_interface == "hardware_interface::VelocityJointInterface"
    v, duration = 0.2, 1.0
    rig.root.publish(VEL_TOPIC, JointState(name=[J[0]], position=[duration], velocity=[v]))
    rig.step(int((duration + v / ACC[0]) / DT) + 200)
    cmds = []
    # travel v * duration, command exactly 0 at the end
    assert rig.q[0] - START_POSE[0] == pytest.approx(v * duration, abs=3 * v * DT)
    assert rig.hw.velocity_command[0] == 0.0
    assert np.all(rig.hw.velocity_command == 0.0)
    del cmds


def test_velocity_controller_brakes_before_the_limit():
    rig = Rig(JointVelocityController, "joint_velocity_controller_pi")
    v = 1.0
    rig.root.publish(VEL_TOPIC, JointState(name=[J[1]], position=[30.0], velocity=[v]))
    seen = []
    for _ in range(6000):
        rig.step(1)
        seen.append(rig.q[1])
    assert max(seen) <= FCI_LIMITS.q_max[1] - 0.03 + 1e-9
    assert max(seen) >= FCI_LIMITS.q_max[1] - 0.031
    assert rig.hw.velocity_command[1] == 0.0


def test_velocity_controller_rejects_position_goals():
    rig = Rig(JointVelocityController, "joint_velocity_controller_pi")
    rig.send([J[3]], [-1.5], [0.1])  # a position goal sent to the velocity controller: duration < 0
    rig.step(100)
    assert rig.ctrl.rejected == 1 and "duration -1.5 s" in rig.ctrl.last_rejection
    assert np.all(rig.q == START_POSE)


def test_velocity_controller_has_a_topic_of_its_own_by_default():
    """Issue 15: on the shared topic a position goal of teleop_cmd ran as a velocity command."""
    rig = Rig(JointVelocityController, "joint_velocity_controller_pi")
    assert rig.ctrl.command_topic == VEL_TOPIC
    rig.send_on(TOPIC, [J[0]], [0.26], [0.17])  # teleop_cmd --joint 1 --position 15 --velocity 10
    rig.step(500)
    assert np.all(rig.q == START_POSE) and rig.ctrl.rejected == 0
    shared = Rig(JointVelocityController, "joint_velocity_controller_pi", {"command_topic": TOPIC})
    assert shared.ctrl.command_topic == TOPIC  # the paper's shared topic, as an explicit option


@pytest.mark.parametrize("cls,name,tag", [
    (JointVelocityController, "joint_velocity_controller_pi", "position_goal"),
    (JointPositionController, "joint_position_controller_pi", "velocity_command"),
    (JointPositionJerkLimitedController, "joint_position_jerk_limited_controller_pi", "velocity_command"),
    (JointPositionConstantVelocityController, "joint_position_constant_velocity_controller_pi", "velocity_command"),
])
def test_controllers_refuse_a_message_marked_as_the_other_kind(cls, name, tag):
    rig = Rig(cls, name)
    rig.send([J[1]], [1.0], [0.0872665], frame_id=tag)  # valid values for either reading
    rig.step(300)
    assert rig.ctrl.rejected == 1 and "does not take it" in rig.ctrl.last_rejection
    assert np.all(rig.q == START_POSE)


def test_velocity_controller_logs_once_when_it_brakes_for_a_limit(caplog):
    rig = Rig(JointVelocityController, "joint_velocity_controller_pi")
    rig.send([J[1]], [30.0], [1.0])
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        for _ in range(3000):
            rig.step(1)
        assert rig.ctrl.brake_log.flush(5.0)
    lines = [r.getMessage() for r in caplog.records if "braking" in r.getMessage()]
    assert len(lines) == 1, lines
    assert "braking panda_joint2 before its upper limit 1.7628 rad: it stops at 1.7328 rad" in lines[0]
    rig.send([J[1]], [-0.5], [0.5])  # away from the limit: no new line
    rig.step(500)
    assert rig.ctrl.brake_log.flush(5.0)
    assert len([r for r in caplog.records if "braking" in r.getMessage()]) == 1


# -- jerk limited ------------------------------------------------------------------------------------


def test_jerk_limited_controller_reaches_goal_within_limits():
    rig = Rig(JointPositionJerkLimitedController, "joint_position_jerk_limited_controller_pi")
    goal = START_POSE.copy()
    goal[0] = math.radians(45)
    rig.send([J[0]], [goal[0]], [FCI_LIMITS.dq_max[0]])
    n = rig.step(5000, until=reached(rig))
    assert 0.508 <= n * DT <= 0.508 * 1.03  # REFERENCE §7: 0.508 s under the FCI limits
    assert np.all(rig.q == goal)
    cmd = np.vstack([START_POSE] * 3 + rig.positions)
    v = np.diff(cmd, axis=0) / DT
    a = np.diff(v, axis=0) / DT
    j = np.diff(a, axis=0) / DT
    assert np.all(np.abs(v) <= FCI_LIMITS.dq_max)
    assert np.all(np.abs(a) <= FCI_LIMITS.ddq_max)
    assert np.all(np.abs(j) <= FCI_LIMITS.dddq_max)


def _peak_speeds(rig, q0):
    cmd = np.vstack([q0] + rig.positions)
    return np.abs(np.diff(cmd, axis=0) / DT).max(axis=0)


@pytest.mark.parametrize("speed", [0.1, None])  # None: empty velocity, 1 deg/s
def test_jerk_limited_controller_honours_the_speed_of_the_command(speed):
    rig = Rig(JointPositionJerkLimitedController, "joint_position_jerk_limited_controller_pi")
    v = math.radians(1.0) if speed is None else speed
    goal = START_POSE[2] + 20 * v  # about 20 s of cruise
    rig.send([J[2]], [goal], [] if speed is None else [speed])
    n = rig.step(60_000, until=reached(rig))
    assert rig.q[2] == goal
    peak = _peak_speeds(rig, START_POSE)
    assert v * 0.999 <= peak[2] <= v * (1 + 1e-6)  # cruises at the speed, never above it
    assert 20.0 <= n * DT <= 20.5  # d / v plus the jerk-limited ramps of a slow motion
    assert np.all(peak[[0, 1, 3, 4, 5, 6]] == 0.0)


def test_jerk_limited_controller_caps_each_joint_at_its_own_speed():
    rig = Rig(JointPositionJerkLimitedController, "joint_position_jerk_limited_controller_pi")
    goal = START_POSE.copy()
    goal[[0, 4]] += 0.5
    rig.send([J[0], J[4]], goal[[0, 4]], [0.2, 0.1])
    rig.step(60_000, until=reached(rig))
    assert np.all(rig.q == goal)
    peak = _peak_speeds(rig, START_POSE)
    assert peak[0] <= 0.2 * (1 + 1e-6) and peak[4] <= 0.1 * (1 + 1e-6)
    assert peak[4] >= 0.1 * 0.999  # the slower joint sets the (synchronised) duration


def test_jerk_limited_bad_speed_factor():
    with pytest.raises(ControllerError, match="speed_factor = 1.5"):
        Rig(JointPositionJerkLimitedController, "jl", {"speed_factor": 1.5}, start=False)


# -- forward command controllers ---------------------------------------------------------------------

FORWARD = [
    (JointGroupPositionController, "position_joint_group"),
    (JointGroupVelocityController, "velocity_joint_group"),
    (JointGroupEffortController, "effort_joint_group"),
]


def _forward_command(rig):
    if isinstance(rig.ctrl, JointGroupEffortController):
        return rig.hw.effort_command.copy()
    return (rig.hw.position_command if isinstance(rig.ctrl, JointGroupPositionController)
            else rig.hw.velocity_command).copy()


@pytest.mark.parametrize("cls,name", FORWARD)
def test_forward_controller_passes_a_7_vector_through(cls, name):
    from std_msgs.msg import Float64MultiArray

    rig = Rig(cls, name)
    rig.step(1)
    held = START_POSE if cls is JointGroupPositionController else np.zeros(7)
    assert np.all(_forward_command(rig) == held)  # starts holding: measured position, or zero velocity
    data = held + np.linspace(0.001, 0.007, 7)
    rig.root.publish(f"/{name}/command", Float64MultiArray(data=list(data)))
    rig.step(1)
    assert np.all(_forward_command(rig) == data) and rig.ctrl.rejected == 0
    # a restart holds again (the last command of the previous run is not replayed)
    rig.step(5)
    rig.stop()
    rig.start()
    rig.step(1)
    held = rig.q if cls is JointGroupPositionController else np.zeros(7)
    assert np.allclose(_forward_command(rig), held, atol=1e-12)


@pytest.mark.parametrize("cls,name", FORWARD)
@pytest.mark.parametrize(
    "data,needle",
    [
        ([0.0] * 6, "6 values, expected 7"),
        ([0.0] * 8, "8 values, expected 7"),
        ([], "0 values, expected 7"),
        ([0.0, 0.0, float("nan"), 0.0, 0.0, 0.0, 0.0], "non-finite"),
        ([float("inf")] + [0.0] * 6, "non-finite"),
        ([0.0] * 6 + [float("-inf")], "non-finite"),
    ],
)
def test_forward_controller_rejects_a_malformed_command_and_keeps_the_last(cls, name, data, needle, caplog):
    from std_msgs.msg import Float64MultiArray

    rig = Rig(cls, name)
    good = (START_POSE if cls is JointGroupPositionController else np.zeros(7)) + 0.001
    rig.root.publish(f"/{name}/command", Float64MultiArray(data=list(good)))
    rig.step(1)
    with caplog.at_level(logging.ERROR, logger=LOGGER):
        rig.root.publish(f"/{name}/command", Float64MultiArray(data=data))
    rig.step(3)
    assert rig.ctrl.rejected == 1
    assert np.all(_forward_command(rig) == good) and np.all(np.isfinite(rig.q))
    lines = [r.getMessage() for r in caplog.records if r.name == LOGGER]
    assert len(lines) == 1 and needle in lines[0] and f"/{name}/command" in lines[0]


# -- example ----------------------------------------------------------------------------------------


def test_example_refuses_to_start_away_from_start_pose():
    q0 = START_POSE.copy()
    q0[1] += 0.15  # 8.6 deg away
    rig = Rig(JointPositionExampleController, "joint_position_example_controller_pi", q0=q0, start=False)
    with pytest.raises(ControllerError) as exc:
        rig.start()
    text = str(exc.value)
    assert "panda_joint2 +8.59 deg (too far)" in text and "panda_joint1 +0.00 deg," in text


@pytest.mark.parametrize("offset,ok", [(0.099, True), (-0.099, True), (0.101, False), (-0.101, False)])
def test_example_start_pose_tolerance_either_sign(offset, ok):
    q0 = START_POSE.copy()
    q0[5] += offset
    rig = Rig(JointPositionExampleController, "ex", q0=q0, start=False)
    if ok:
        rig.start()
    else:
        with pytest.raises(ControllerError):
            rig.start()


def test_example_moves_joints_4_5_7_about_the_start_pose():
    rig = Rig(JointPositionExampleController, "ex")
    rig.step(5000)  # half a period: the peak offset pi/8
    q = rig.q
    assert q[3] == pytest.approx(START_POSE[3] - math.pi / 8, abs=1e-6)
    assert q[4] == pytest.approx(START_POSE[4] + math.pi / 8, abs=1e-6)
    assert q[6] == pytest.approx(START_POSE[6] + math.pi / 8, abs=1e-6)
    assert np.all(q[[0, 1, 2, 5]] == START_POSE[[0, 1, 2, 5]])


def test_example_safety_check_can_be_disabled():
    q0 = START_POSE.copy()
    q0[0] = 1.0
    rig = Rig(JointPositionExampleController, "ex", {"safety_check": False}, q0=q0)
    rig.step(10)
    assert rig.ctrl.is_running()


# -- state -----------------------------------------------------------------------------------------


def test_state_controller_publishes_at_its_rate_and_claims_nothing():
    rig = Rig(FrankaStateController, "franka_state_controller", {"publish_rate": 30.0})
    assert all(not c.resources for c in rig.ctrl.claimed)
    for _ in range(1000):
        rig.step(1)
        assert rig.ctrl.publisher.flush(2.0)
    msgs = rig.root.published("/joint_states")
    assert 30 <= len(msgs) <= 31
    stamps = np.array([m.header.stamp.to_sec() for m in msgs])
    assert np.allclose(np.diff(stamps), 1 / 30, atol=DT + 1e-9)
    assert list(msgs[0].name) == list(J)
    assert np.allclose(msgs[-1].position, START_POSE)
    rig.stop()


def test_state_controller_rate_never_slips_a_cycle_on_float_sums():
    # the loop's time is a running float sum of 1 ms periods: at 100 Hz every message must come
    # exactly 10 cycles after the previous one (a strict comparison made some come at 11)
    rig = Rig(FrankaStateController, "franka_state_controller", {"publish_rate": 100.0})
    ctrl = rig.ctrl
    t, last, gaps = 0.0, None, set()
    ctrl.publisher.submit = lambda snap: None  # the cycle counts, not the publishing
    ctrl.starting(t)
    for i in range(20000):
        before = ctrl.published_count
        ctrl.update(t, DT)
        if ctrl.published_count != before:
            if last is not None:
                gaps.add(i - last)
            last = i
        t += DT
    assert gaps == {10}
    rig.stop()


def test_state_controller_franka_states_message(monkeypatch):
    from franka_robot_controller_pi.controllers import state as state_module
    from franka_robot_controller_pi.panda.errors import Errors

    msgs_cls = generated_messages()
    monkeypatch.setattr(state_module, "load_message", lambda name: msgs_cls.get(name))
    rig = Rig(FrankaStateController, "franka_state_controller", {"publish_rate": 30.0})
    pose = np.arange(16.0).reshape(4, 4)
    rig.hw.read(0.0, DT)
    rs = rig.hw.robot_state
    rs.O_T_EE = pose
    rs.current_errors = Errors({"joint_reflex"})
    rig.hw.get_robot_state = lambda: rs
    rig.hw.state_interface.get_handle("panda_robot")._getter = lambda: rs
    rig.hw.read = lambda t, p: None  # keep the state above
    rig.step(1)
    assert rig.ctrl.publisher.flush(2.0)
    out = rig.root.published("/franka_state_controller/franka_states")
    assert len(out) == 1
    m = out[0]
    assert list(m.O_T_EE) == pose.flatten(order="F").tolist()  # column-major
    assert m.current_errors.joint_reflex and not m.current_errors.joint_velocity_violation
    assert not m.last_motion_errors.joint_reflex
    assert np.allclose(m.q, START_POSE) and m.header.stamp.to_sec() == pytest.approx(DT)
    assert serialized(m)
    assert serialized(rig.root.published("/joint_states")[0])
    rig.stop()


def test_state_controller_publishes_every_field_and_f_ext(monkeypatch):
    from franka_robot_controller_pi.controllers import state as state_module
    from franka_robot_controller_pi.hardware.hardware_interface import ROBOT_STATE_ARRAYS

    msgs_cls = generated_messages()
    monkeypatch.setattr(state_module, "load_message", lambda name: msgs_cls.get(name))
    rig = Rig(FrankaStateController, "franka_state_controller", {"publish_rate": 30.0})
    rig.hw.read(0.0, DT)
    rs = rig.hw.robot_state
    rng = np.random.default_rng(0)
    values = {}
    for name, _ in ROBOT_STATE_ARRAYS:
        shape = np.shape(getattr(rs, name))
        values[name] = rng.normal(size=shape)
        setattr(rs, name, values[name])
    rs.m_ee, rs.m_load, rs.m_total = 0.73, 0.5, 1.23
    rig.hw.get_robot_state = lambda: rs
    rig.hw.state_interface.get_handle("panda_robot")._getter = lambda: rs
    rig.hw.read = lambda t, p: None
    rig.step(1)
    assert rig.ctrl.publisher.flush(2.0)
    m = rig.root.published("/franka_state_controller/franka_states")[0]
    for name, n in ROBOT_STATE_ARRAYS:
        got = list(getattr(m, name))
        assert len(got) == n, name
        assert got == np.asarray(values[name]).flatten(order="F").tolist(), name  # matrices column-major
    assert (m.m_ee, m.m_load, m.m_total) == (0.73, 0.5, 1.23)
    assert serialized(m)
    w = rig.root.published("/franka_state_controller/F_ext")[0]
    assert w.header.frame_id == "panda_K"
    f = values["K_F_ext_hat_K"]
    assert [w.wrench.force.x, w.wrench.force.y, w.wrench.force.z, w.wrench.torque.x, w.wrench.torque.y,
            w.wrench.torque.z] == f.tolist()
    rig.stop()


def test_state_controller_update_never_blocks_on_a_slow_publisher():
    rig = Rig(FrankaStateController, "franka_state_controller", {"publish_rate": 1000.0})
    gate = threading.Event()
    published = []
    in_loop = []

    class SlowPublisher:
        def publish(self, msg):
            if threading.current_thread() is threading.main_thread():
                in_loop.append(msg)  # publishing from update(): that would block the loop
                return
            gate.wait(5.0)  # a stuck subscriber
            published.append(msg)

    rig.ctrl._pub_joints = SlowPublisher()
    t0 = wall.perf_counter()
    rig.step(500)
    elapsed = wall.perf_counter() - t0
    gate.set()
    assert not in_loop
    assert elapsed < 4.0  # 500 updates while the publisher is stuck for 5 s: none of them waited
    assert rig.ctrl.published_count == 500
    assert rig.ctrl.publisher.flush(5.0)
    # the bounded queue keeps the newest 256 while the publisher is stuck; the oldest are dropped
    assert 1 <= len(published) < 500 and rig.ctrl.publisher.dropped > 0
    rig.stop()


def test_state_controller_adds_the_extra_joints_the_hardware_has():
    """The fingers (extra_joint_names) follow the arm's joints in /joint_states; names the hardware
    lacks (a bare flange) are left out; a malformed list refuses the load."""
    from franka_robot_controller_pi.hardware.hardware_interface import JointStateHandle

    fingers = ["panda_finger_joint1", "panda_finger_joint2"]
    bare = Rig(FrankaStateController, "franka_state_controller", {"extra_joint_names": fingers}, start=False)
    assert bare.ctrl.published_names == list(J)  # FakeRobotHW has no fingers
    hw = FakeRobotHW(q0=START_POSE)
    finger_q = np.array([0.01, 0.01])
    for i, n in enumerate(fingers):
        hw.joint_state_interface.register_handle(JointStateHandle(n, i, finger_q, np.zeros(2), np.zeros(2)))
    params = {"joint_names": list(J), "publish_rate": 1000.0, "extra_joint_names": fingers + ["no_such_joint"]}
    root = FakeNodeHandle("/", {"/franka_state_controller": params})
    ctrl = FrankaStateController()
    ctrl.name = "franka_state_controller"
    ctrl._do_init(hw, root, root.child("franka_state_controller"))
    hw.read(0.0, DT)
    ctrl._do_start(0.0)
    ctrl.update(DT, DT)
    assert ctrl.publisher.flush(2.0)
    msg = root.published("/joint_states")[-1]
    assert list(msg.name) == list(J) + fingers
    assert list(msg.position[7:]) == [0.01, 0.01] and len(msg.velocity) == len(msg.effort) == 9
    ctrl._do_stop(DT)
    with pytest.raises(ControllerError, match="extra_joint_names"):
        Rig(FrankaStateController, "franka_state_controller", {"extra_joint_names": "panda_finger_joint1"},
            start=False)


def test_state_controller_bad_rate():
    with pytest.raises(ControllerError, match="publish_rate = 0"):
        Rig(FrankaStateController, "franka_state_controller", {"publish_rate": 0}, start=False)


# -- the whole stack: config/franka_controllers.yaml + plugin XML + controller manager ----------------


def test_config_loads_every_controller_through_the_manager():
    with open(os.path.join(REPO, "config", "franka_controllers.yaml")) as f:
        config = yaml.safe_load(f)
    root = FakeNodeHandle("/", {f"/{k}": v for k, v in config.items()})
    hw = FakeRobotHW(model=True)  # franka_hw has a model interface (the torque examples need it)
    # ... and the Cartesian command interfaces (the Cartesian examples need them; the fake only stores commands)
    pose = FrankaPoseCartesianInterface()
    pose.register_handle(FrankaCartesianPoseHandle("panda_robot", hw.get_robot_state, np.eye(4), np.zeros(2)))
    twist = FrankaVelocityCartesianInterface()
    twist.register_handle(FrankaCartesianVelocityHandle("panda_robot", hw.get_robot_state, np.zeros(6), np.zeros(2)))
    hw.register_interface(pose)
    hw.register_interface(twist)
    registry = PluginRegistry([os.path.join(REPO, "franka_robot_controllers_plugin.xml")], discover=False)
    cm = ControllerManager(hw, root, registry)
    for name in config:
        assert cm.load_controller(name).ok, name
    t = 0.0

    def loop(n):
        nonlocal t
        for _ in range(n):
            t += DT
            hw.read(t, DT)
            cm.update(t, DT)
            hw.write(t, DT)

    def switch(start, stop=()):
        done = {}
        th = threading.Thread(target=lambda: done.setdefault("r", cm.switch_controller(start, list(stop), STRICT)))
        th.start()
        while th.is_alive():
            loop(1)
        return done["r"]

    assert switch(["franka_state_controller", "joint_position_controller_pi"]).ok
    root.publish(TOPIC, JointState(name=[J[0]], position=[0.2], velocity=[0.5]))
    ctrl = cm.get_controller("joint_position_controller_pi")
    for _ in range(5000):
        loop(1)
        if ctrl.status.goal_reached and ctrl.status.goal_seq == 1:
            break
    loop(1)  # hw.q is what read() saw: one cycle behind the command
    assert hw.q[0] == 0.2
    assert switch(["joint_velocity_controller_pi"], ["joint_position_controller_pi"]).ok
    root.publish(TOPIC, JointState(name=[J[0]], position=[0.5], velocity=[0.2]))  # not its topic (issue 15)
    loop(1000)
    assert hw.q[0] == 0.2
    root.publish(VEL_TOPIC, JointState(name=[J[0]], position=[0.5], velocity=[0.2]))
    loop(1000)
    assert hw.q[0] == pytest.approx(0.3, abs=1e-3)
    # the example refuses away from the start pose: the manager aborts it
    assert not switch(["joint_position_example_controller_pi"], ["joint_velocity_controller_pi"]).ok
    assert cm.get_controller("joint_position_example_controller_pi").state == ControllerState.ABORTED
    assert cm.get_controller("franka_state_controller").is_running()
    assert switch([], ["franka_state_controller"]).ok


def test_within_tolerance_is_every_joint_inclusive_and_never_for_nan():
    from types import SimpleNamespace as NS

    from franka_robot_controller_pi.controllers.base import PositionGoalController

    c = NS(goal_tolerance=1e-3)
    within = PositionGoalController.within_tolerance
    goal = np.zeros(7)
    assert within(c, goal, np.full(7, 1e-3))  # on the tolerance: within
    assert not within(c, goal, np.array([0, 0, 0, 0, 0, 0, 1.1e-3]))
    assert not within(c, goal, np.array([0, 0, -1.1e-3, 0, 0, 0, 0]))
    assert not within(c, goal, np.array([0, 0, np.nan, 0, 0, 0, 0]))
    assert within(c, goal, goal)
