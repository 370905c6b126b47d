#!/usr/bin/env python3
"""rostest: franka_gripper's actions and joint states on the simulated Franka Hand."""

import subprocess
import time
import unittest

import actionlib
import numpy as np
import rospy
import rostest
import tf2_ros
from actionlib_msgs.msg import GoalStatus
from control_msgs.msg import GripperCommandAction, GripperCommandGoal
from franka_gripper.msg import (
    GraspAction,
    GraspEpsilon,
    GraspGoal,
    HomingAction,
    HomingGoal,
    MoveAction,
    MoveGoal,
    StopAction,
    StopGoal,
)
from sensor_msgs.msg import JointState

from rostest_util import Latest, wait_until

NS = "/franka_gripper"
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


class GripperActionsTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.clients = {}
        for name, action in (("homing", HomingAction), ("move", MoveAction), ("grasp", GraspAction),
                             ("stop", StopAction), ("gripper_action", GripperCommandAction)):
            c = actionlib.SimpleActionClient(f"{NS}/{name}", action)
            assert c.wait_for_server(rospy.Duration(60.0)), f"no {NS}/{name} action server"
            cls.clients[name] = c
        cls.gjs = Latest(f"{NS}/joint_states", JointState)
        cls.js = Latest("/joint_states", JointState)
        assert cls.gjs.wait_for(timeout=30.0) is not None

    def send(self, name, goal, timeout=60.0):
        c = self.clients[name]
        c.send_goal(goal)
        self.assertTrue(c.wait_for_result(rospy.Duration(timeout)), f"{name}: no result")
        return c.get_state(), c.get_result()

    def width(self):
        """The width of a /franka_gripper/joint_states message from after this call: stamped 50 ms
        of ROS time after it, as this process's clock (its /clock) can lag the node's loop by a few
        ms of simulated time, and a message stamped at "now" can be from before a result."""
        after = rospy.Time.now() + rospy.Duration(0.05)
        msg = self.gjs.wait_for(lambda m: m.header.stamp >= after, timeout=10.0)
        self.assertIsNotNone(msg, "no fresh /franka_gripper/joint_states")
        return msg.position[0] + msg.position[1]

    def move(self, width, speed=0.1):
        state, res = self.send("move", MoveGoal(width=width, speed=speed))
        self.assertEqual(state, GoalStatus.SUCCEEDED)
        self.assertTrue(res.success, res.error)
        return res

    def test_1_refused_goals_name_the_value(self):
        w0 = self.width()
        cases = [
            ("grasp", GraspGoal(width=0.03, epsilon=GraspEpsilon(0.005, 0.005), speed=0.1, force=150.0), "force"),
            ("move", MoveGoal(width=0.09, speed=0.1), "width"),
            ("grasp", GraspGoal(width=0.085, epsilon=GraspEpsilon(0.005, 0.005), speed=0.1, force=20.0), "width"),
            ("move", MoveGoal(width=0.04, speed=0.5), "speed"),
            ("move", MoveGoal(width=float("nan"), speed=0.1), "width"),
        ]
        for name, goal, key in cases:
            state, res = self.send(name, goal)
            self.assertEqual(state, GoalStatus.ABORTED, f"{name} {goal}")
            self.assertFalse(res.success)
            self.assertIn(key, res.error)
            self.assertRegex(res.error, r"out of range|finite")
        self.assertIn("140", self.send("grasp", cases[0][1])[1].error)
        self.assertIn("0.08", self.send("move", cases[1][1])[1].error)
        state, res = self.send("gripper_action", GripperCommandGoal())  # position 0: fine; now too wide:
        goal = GripperCommandGoal()
        goal.command.position = 0.05  # width 0.1 m
        state, res = self.send("gripper_action", goal)
        self.assertEqual(state, GoalStatus.ABORTED)
        self.assertFalse(res.reached_goal)
        # the refused goals moved nothing (the gripper_action with position 0 closed the hand)
        self.move(w0)
        self.assertAlmostEqual(self.width(), w0, delta=1e-3)

    def test_2_move_at_full_speed_takes_width_over_speed(self):
        self.move(0.08)
        samples = []

        def on_js(msg):
            samples.append((msg.header.stamp.to_sec(), msg.position[0] + msg.position[1]))

        sub = rospy.Subscriber(f"{NS}/joint_states", JointState, on_js, queue_size=200)
        try:
            res = self.move(0.0, 0.1)
            self.width()
            # this subscription has its own connection and thread: under load its last messages can
            # arrive after self.width()'s, so wait for the closed hand in it too
            deadline = time.monotonic() + 10.0
            while not any(w < 1e-4 for _, w in list(samples)) and time.monotonic() < deadline:
                time.sleep(0.02)
        finally:
            sub.unregister()
        self.assertTrue(res.success)
        self.assertLess(self.width(), 2e-4)
        # Stamps are the simulated cycles the widths are from (100 Hz): the speed from a line
        # through the moving samples, the start where that line leaves 0.08 m, the end at the
        # first sample within 0.1 mm of 0.
        moving = [(t, w) for t, w in samples if 0.005 < w < 0.075]
        self.assertGreater(len(moving), 40, samples)
        t, w = np.array(moving).T
        slope, intercept = np.polyfit(t, w, 1)
        self.assertAlmostEqual(-slope, 0.1, delta=0.005, msg=f"width rate {slope:.4f} m/s")
        start = (0.08 - intercept) / slope
        end = next((tt for tt, ww in samples if tt > start and ww < 1e-4), None)
        self.assertIsNotNone(end, f"no width below 0.1 mm after the start; last samples {samples[-5:]}")
        self.assertAlmostEqual(end - start, 0.08 / 0.1, delta=0.05 * 0.8,
                               msg=f"0.08 m at 0.1 m/s took {end - start:.3f} s")

    def test_3_grasp_on_nothing_reports_failure(self):
        self.move(0.08)
        state, res = self.send("grasp", GraspGoal(width=0.03, epsilon=GraspEpsilon(0.005, 0.005), speed=0.1,
                                                  force=20.0))
        self.assertEqual(state, GoalStatus.SUCCEEDED)  # as franka_gripper_node: the result says it
        self.assertFalse(res.success)
        self.assertIn("grasp failed", res.error)
        self.assertLess(self.width(), 1e-3)  # the fingers closed fully: nothing was there

    def test_4_a_new_goal_preempts_the_running_one(self):
        self.move(0.0)
        move = self.clients["move"]
        move.send_goal(MoveGoal(width=0.08, speed=0.02))  # 4 s
        self.assertTrue(wait_until(lambda: self.width() > 0.005, timeout=30.0))
        state, res = self.send("move", MoveGoal(width=0.02, speed=0.1))  # same server
        self.assertTrue(res.success, res.error)
        self.assertEqual(move.get_state(), GoalStatus.SUCCEEDED)  # the client now tracks the new goal
        self.assertAlmostEqual(self.width(), 0.02, delta=5e-4)
        # across servers: a stop ends a running move, which ends PREEMPTED
        move.send_goal(MoveGoal(width=0.08, speed=0.02))
        self.assertTrue(wait_until(lambda: self.width() > 0.025, timeout=30.0))
        state, res = self.send("stop", StopGoal())
        self.assertTrue(res.success)
        self.assertTrue(move.wait_for_result(rospy.Duration(30.0)))
        self.assertEqual(move.get_state(), GoalStatus.PREEMPTED)
        w = self.width()
        self.assertLess(w, 0.079)
        rospy.sleep(0.3)
        self.assertAlmostEqual(self.width(), w, delta=1e-4)  # stopped: the fingers stay

    def test_5_gripper_action_as_moveit_uses_it(self):
        self.move(0.0)
        goal = GripperCommandGoal()
        goal.command.position = 0.03  # one finger: width 0.06 -> a move
        state, res = self.send("gripper_action", goal)
        self.assertEqual(state, GoalStatus.SUCCEEDED)
        self.assertTrue(res.reached_goal)
        self.assertAlmostEqual(res.position, 0.06, delta=2e-4)  # the full width, as franka_gripper_node
        state, res = self.send("gripper_action", goal)  # already there
        self.assertEqual(state, GoalStatus.SUCCEEDED)
        goal.command.position = 0.0
        goal.command.max_effort = 10.0  # narrower: a grasp, on nothing, at width 0 -> inside epsilon
        state, res = self.send("gripper_action", goal)
        self.assertEqual(state, GoalStatus.SUCCEEDED)
        goal.command.max_effort = 200.0
        goal.command.position = 0.0
        self.move(0.04)
        state, res = self.send("gripper_action", goal)
        self.assertEqual(state, GoalStatus.ABORTED)  # 200 N: refused
        self.assertAlmostEqual(self.width(), 0.04, delta=5e-4)

    def test_6_homing_and_finger_joints_everywhere(self):
        state, res = self.send("homing", HomingGoal())
        self.assertEqual(state, GoalStatus.SUCCEEDED)
        self.assertTrue(res.success, res.error)
        self.move(0.05)
        msg = self.gjs.wait_for(lambda m: abs(m.position[0] - 0.025) < 2e-4, timeout=30.0)
        self.assertIsNotNone(msg)
        self.assertEqual(list(msg.name), FINGERS)
        self.assertEqual(list(msg.velocity), [0.0, 0.0])
        js = self.js.wait_for(lambda m: list(m.name[7:]) == FINGERS and abs(m.position[7] - 0.025) < 2e-4, 30.0)
        self.assertIsNotNone(js, "fingers not in /joint_states")
        buf = tf2_ros.Buffer()
        tf2_ros.TransformListener(buf)
        self.assertTrue(wait_until(lambda: buf.can_transform("panda_hand", "panda_leftfinger", rospy.Time(0)), 30.0))

        def separation():
            left = buf.lookup_transform("panda_hand", "panda_leftfinger", rospy.Time(0)).transform.translation
            right = buf.lookup_transform("panda_hand", "panda_rightfinger", rospy.Time(0)).transform.translation
            return left.y - right.y

        self.assertTrue(wait_until(lambda: abs(separation() - 0.05) < 5e-4, 30.0), f"TF fingers {separation()}")

    def test_7_teleop_cmd_drives_the_hand_with_its_exit_codes(self):
        def teleop(*args):
            return subprocess.run(["rosrun", "franka_robot_controller_pi", "teleop_cmd", "--gripper", *args],
                                  capture_output=True, text=True, timeout=120)

        res = teleop("open")
        self.assertEqual(res.returncode, 0, res.stdout + res.stderr)
        self.assertAlmostEqual(self.width(), 0.08, delta=2e-4)
        res = teleop("grasp", "--width", "30", "--force", "20")  # nothing there: the grasp misses
        self.assertEqual(res.returncode, 1, res.stdout + res.stderr)
        self.assertIn("grasp failed", res.stderr)
        res = teleop("grasp", "--width", "50", "--force", "150")
        self.assertEqual(res.returncode, 2, res.stdout + res.stderr)
        self.assertIn("150 N is outside [0, 140] N", res.stderr)
        res = teleop("move", "--width", "42")
        self.assertEqual(res.returncode, 0, res.stdout + res.stderr)
        self.assertAlmostEqual(self.width(), 0.042, delta=2e-4)


if __name__ == "__main__":
    rospy.init_node("test_gripper_actions")
    rostest.rosrun("franka_robot_controller_pi", "gripper_actions", GripperActionsTest)
