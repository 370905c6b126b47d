#!/usr/bin/env python3
"""rostest: Figure 65's launch file brings up the robot and spawns the trapezoid controller, which
then moves joint 1 on a teleop goal (standard types only)."""

import math
import threading
import time
import unittest

import rospy
import rostest
from controller_manager_msgs.srv import ListControllers
from franka_msgs.msg import FrankaState
from sensor_msgs.msg import JointState


class PaperLaunchTest(unittest.TestCase):
    def test_controller_spawned_and_moving(self):
        rospy.wait_for_service("/controller_manager/list_controllers", timeout=60.0)
        lister = rospy.ServiceProxy("/controller_manager/list_controllers", ListControllers)
        end = time.monotonic() + 60.0
        running = {}
        while time.monotonic() < end:
            running = {c.name: c.state for c in lister().controller}
            # two spawners start them, in either order: wait for both
            if (running.get("joint_position_controller_pi") == "running"
                    and running.get("franka_state_controller") == "running"):
                break
            time.sleep(0.1)
        self.assertEqual(running.get("joint_position_controller_pi"), "running", running)
        self.assertEqual(running.get("franka_state_controller"), "running", running)

        cond = threading.Condition()
        latest = {}

        def cb(msg):
            with cond:
                latest["msg"] = msg
                cond.notify_all()

        rospy.Subscriber("/franka_state_controller/franka_states", FrankaState, cb, queue_size=1)
        with cond:
            self.assertTrue(cond.wait_for(lambda: "msg" in latest, timeout=30.0), "no FrankaState")
            q0 = latest["msg"].q[0]
        pub = rospy.Publisher("/franka_robot/teleop_cmd", JointState, queue_size=1, latch=True)
        goal = q0 + math.radians(5.0)
        pub.publish(JointState(name=["panda_joint1"], position=[goal], velocity=[math.radians(10.0)]))
        with cond:
            reached = cond.wait_for(lambda: abs(latest["msg"].q[0] - goal) < math.radians(0.05), timeout=60.0)
        at = math.degrees(latest["msg"].q[0])
        self.assertTrue(reached, f"joint 1 at {at:.3f} deg, goal {math.degrees(goal):.3f}")
        self.assertNotEqual(latest["msg"].robot_mode, FrankaState.ROBOT_MODE_REFLEX)


if __name__ == "__main__":
    rospy.init_node("test_paper_launch")
    rostest.rosrun("franka_robot_controller_pi", "paper_launch", PaperLaunchTest)
