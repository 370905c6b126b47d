#!/usr/bin/env python3
"""rostest: command-topic floods (issue 14 item 1) in simulated time.  Three publishers at 1 kHz
send NaN goals (all rejected), then the motion's own goal (all accepted), while the trapezoid
moves panda_joint1: no reflex, the motion goes on and arrives, and the rejections cost a few log
lines, each cause once and then at most every 5 s with a count."""

import subprocess
import sys
import threading
import unittest

import rospy
import rostest
from controller_manager_msgs.srv import ListControllers
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from franka_robot_controller_pi.msg import JointGoalStatus
from franka_robot_controller_pi.robot.loop_stats import decode

from rostest_util import Latest, cm_proxy, controller_states, wait_until

TRAP = "joint_position_controller_pi"
SECONDS = 8.0


def flood(kind, n=3, rate=1000.0, seconds=SECONDS, goal=0.0, speed=0.1):
    cmd = [sys.executable, "-m", "franka_robot_controller_pi.evaluation.flood", "--publish", kind, "--rate",
           str(rate), "--seconds", str(seconds), "--goal", str(goal), "--speed", str(speed)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for _ in range(n)]
    sent = 0
    for p in procs:
        out, _ = p.communicate(timeout=seconds + 120)
        line = next((ln for ln in out.splitlines() if ln.startswith("sent ")), None)
        assert line, out[-500:]
        sent += int(line.split()[1])
    return sent


class FloodTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.lister = cm_proxy("list_controllers", ListControllers)
        assert wait_until(lambda: getattr(controller_states(cls.lister).get(TRAP), "state", "") == "running", 60.0)
        cls.stats = Latest("/franka_control/loop_stats", String)
        cls.status = Latest(f"/{TRAP}/status", JointGoalStatus)
        cls.lines = []
        cls._lock = threading.Lock()
        rospy.Subscriber("/rosout", Log, cls._on_log, queue_size=1000)
        assert cls.stats.wait_for(timeout=60.0) is not None

    @classmethod
    def _on_log(cls, msg):
        if msg.name == "/franka_control":
            with cls._lock:
                cls.lines.append(msg.msg)

    def summary(self):
        return decode(self.stats.wait_for(timeout=30.0).data)

    def test_floods_during_a_motion(self):
        pub = rospy.Publisher("/franka_robot/teleop_cmd", JointState, queue_size=1, latch=True)
        self.assertTrue(wait_until(lambda: pub.get_num_connections() > 0, 30.0))
        # from 0 at 0.001 rad/s: 10 min of simulated time, under way during the flood (the flood's
        # ~11 s of wall time were more than the 60 s of a 0.01 rad/s motion once the node ran at 11x)
        goal = 0.6
        pub.publish(JointState(name=["panda_joint1"], position=[goal], velocity=[0.001]))
        self.assertIsNotNone(self.status.wait_for(lambda m: m.active and m.goal[0] == goal, timeout=30.0))
        before = self.summary()
        with self._lock:
            del self.lines[:]
        sent = flood("invalid")
        after = self.summary()
        rejected = after["rejected_commands"] - before["rejected_commands"]
        self.assertGreater(rejected, sent * 0.5, f"{rejected} of {sent} rejected")
        self.assertEqual(after["reflexes"], 0)
        self.assertGreater(after["time"], before["time"], "the simulated clock stood still")
        self.assertEqual(controller_states(self.lister)[TRAP].state, "running")
        st = self.status.wait_for(timeout=30.0)
        self.assertTrue(st.active and 0.0 < st.commanded[0] < goal, "the motion did not go on")
        wait_until(lambda: False, timeout=1.0)  # let the last lines arrive
        with self._lock:
            rejections = [ln for ln in self.lines if "rejected command" in ln]
        self.assertGreaterEqual(len(rejections), 1)
        self.assertLessEqual(len(rejections), 1 + int(SECONDS / 5.0) + 2, rejections)
        self.assertIn("panda_joint1 goal is nan", rejections[0])
        if len(rejections) > 1:
            self.assertIn("rejected for this cause in the last", rejections[-1])

        # valid goals at 3 kHz (a new goal, faster): each accepted and replanned, the motion arrives
        seq = self.status.wait_for(timeout=30.0).goal_seq
        flood("valid", seconds=3.0, goal=0.7, speed=0.2)
        done = self.status.wait_for(lambda m: m.goal_reached and m.goal[0] == 0.7, timeout=120.0)
        self.assertIsNotNone(done, "the flooded goal was not reached")
        self.assertGreater(done.goal_seq - seq, 1000, "the valid goals were not accepted")
        final = self.summary()
        self.assertEqual(final["reflexes"], 0)
        self.assertEqual(controller_states(self.lister)[TRAP].state, "running")


if __name__ == "__main__":
    rospy.init_node("test_flood")
    rostest.rosrun("franka_robot_controller_pi", "flood", FloodTest)
