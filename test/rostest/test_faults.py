#!/usr/bin/env python3
"""rostest, the fault suite (issue 14): what the stack does when a second franka_control starts,
ROS time moves backwards, franka_control is stopped (SIGSTOP) and continued, a spawner is killed,
and the ROS master is killed.  The README's "Faults" section lists these outcomes."""

import os
import signal
import subprocess
import time
import unittest

import actionlib
import rospy
import rostest
from actionlib_msgs.msg import GoalStatusArray
from controller_manager_msgs.srv import ListControllers, UnloadController
from franka_msgs.msg import ErrorRecoveryAction, ErrorRecoveryGoal, FrankaState
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import InteractiveMarkerUpdate

from franka_robot_controller_pi.msg import JointGoalStatus
from franka_robot_controller_pi.panda.kinematics import PandaKinematics, matrix_to_quaternion
from franka_robot_controller_pi.robot.loop_stats import decode

from rostest_util import Latest, PrivateStack, cm_proxy, controller_states, node_pid, node_uri, wait_until

TRAP = "joint_position_controller_pi"
VEL = "joint_velocity_controller_pi"


def rosrun(*args, timeout=120.0):
    return subprocess.run(["rosrun", "franka_robot_controller_pi", *args], capture_output=True, text=True,
                          timeout=timeout)


class Stats:
    """The newest /franka_control/loop_stats, decoded."""

    def __init__(self):
        self._latest = Latest("/franka_control/loop_stats", String)

    def wait_for(self, pred=lambda s: True, timeout=60.0):
        msg = self._latest.wait_for(lambda m: pred(decode(m.data)), timeout)
        return None if msg is None else decode(msg.data)


class FaultsTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.lister = cm_proxy("list_controllers", ListControllers)
        cls.unload = cm_proxy("unload_controller", UnloadController)
        cls.stats = Stats()
        cls.fs = Latest("/franka_state_controller/franka_states", FrankaState)
        cls.js = Latest("/joint_states", JointState)
        cls.status = Latest(f"/{TRAP}/status", JointGoalStatus)
        ok = wait_until(lambda: getattr(controller_states(cls.lister).get(TRAP), "state", "") == "running", 60.0)
        assert ok, "trapezoid controller not running"
        assert cls.stats.wait_for(timeout=60.0) is not None, "no loop_stats"
        cls.goal_pub = rospy.Publisher("/franka_robot/teleop_cmd", JointState, queue_size=10)
        assert wait_until(lambda: cls.goal_pub.get_num_connections() > 0, 30.0)

    def franka_pid(self):
        uri = node_uri("/franka_control")
        self.assertTrue(uri)
        pid = node_pid(uri)
        self.assertTrue(pid)
        return pid

    def assert_stack_works(self, joint=0, delta=0.05):
        """The controller manager answers, the loop runs, no reflex, and a goal is reached."""
        s0 = self.stats.wait_for(timeout=30.0)
        self.assertIsNotNone(self.stats.wait_for(lambda s: s["cycles"] > s0["cycles"] + 100, timeout=60.0),
                             "the loop does not run")
        self.assertEqual(controller_states(self.lister)[TRAP].state, "running")
        q = list(self.js.wait_for(timeout=30.0).position)
        goal = q[joint] + delta
        self.goal_pub.publish(JointState(name=[f"panda_joint{joint + 1}"], position=[goal], velocity=[0.3]))
        reached = self.status.wait_for(lambda m: m.goal_reached and abs(m.goal[joint] - goal) < 1e-9, timeout=60.0)
        self.assertIsNotNone(reached, "goal not reached")
        self.assertNotEqual(self.fs.wait_for(timeout=10.0).robot_mode, FrankaState.ROBOT_MODE_REFLEX)
        self.assertEqual(self.stats.wait_for(timeout=30.0)["reflexes"], 0)

    # -- a second franka_control -----------------------------------------------------------------
    def test_1_second_instance_is_refused_and_the_first_runs_on(self):
        other = rosrun("franka_sim_node", "__name:=franka_control_2", "_sim_time:=true")
        self.assertEqual(other.returncode, 3, other.stderr)
        self.assertIn("refusing to start: node /franka_control already provides the controller manager",
                      other.stderr)
        self.assertIn("node /franka_control already publishes /clock", other.stderr)
        same = rosrun("franka_sim_node", "__name:=franka_control", "_sim_time:=true")
        self.assertEqual(same.returncode, 3, same.stderr)
        self.assertIn("a node named /franka_control is running", same.stderr)
        self.assertIsNone(node_uri("/franka_control_2"))
        self.assert_stack_works(joint=0)

    def test_1b_a_second_launch_of_the_stack_leaves_the_first_whole(self):
        """Its franka_control refuses (and, required, ends that launch); its spawners and
        state_publisher refuse too rather than make the master shut down this launch's."""
        pids = {n: node_pid(node_uri(n)) for n in ("/state_publisher", "/state_controller_spawner",
                                                    "/controller_spawner")}
        self.assertTrue(all(pids.values()), pids)
        second = subprocess.run(["roslaunch", "franka_robot_controller_pi", "joint_position_controller.launch",
                                 "sim_time:=true", "speed:=0"], capture_output=True, text=True, timeout=180)
        out = second.stdout + second.stderr
        self.assertIn("franka_control: refusing to start: a node named /franka_control is running", out)
        self.assertIn("REQUIRED process [franka_control-", out)
        for node, pid in pids.items():
            self.assertEqual(node_pid(node_uri(node)), pid, f"{node} was replaced")
        states = controller_states(self.lister)
        self.assertEqual(states["franka_state_controller"].state, "running")
        self.assertEqual(states[TRAP].state, "running")
        self.assert_stack_works(joint=2)

    # -- ROS time moves backwards -------------------------------------------------------------
    def test_2_time_moving_backwards_kills_no_timer(self):
        # rospy.Timer dies of a jump back (actionlib's status timers: this is certain), and even with
        # reset=True of one back to near zero while it is overdue ("time values must be positive":
        # a race the bursts make likely, not certain; test_ros_timer reproduces it deterministically).
        # The marker's updates count both keep-alives (its server's own and the follower's).
        watched = {name: Latest(topic, msg_type) for name, topic, msg_type in (
            ("franka_control's error_recovery status", "/franka_control/error_recovery/status", GoalStatusArray),
            ("franka_gripper's move status", "/franka_gripper/move/status", GoalStatusArray),
            ("franka_gripper's grasp status", "/franka_gripper/grasp/status", GoalStatusArray),
            ("franka_gripper/joint_states", "/franka_gripper/joint_states", JointState),
            ("/tf", "/tf", TFMessage),
            ("the follower's marker keep-alive", "/franka_follow_marker/update", InteractiveMarkerUpdate))}
        for name, latest in watched.items():
            self.assertIsNotNone(latest.wait_for(timeout=60.0), f"no {name} before the jumps")
        clock = rospy.Publisher("/clock", Clock, queue_size=100)
        self.assertTrue(wait_until(lambda: clock.get_num_connections() >= 3, 30.0))
        for back in (max(rospy.get_time() - 30.0, 0.001), 0.001):
            stamp = Clock(clock=rospy.Time.from_sec(back))
            for _ in range(200):  # a burst: every sleeping timer sees time behind its start
                clock.publish(stamp)
                time.sleep(0.001)
            time.sleep(0.5)  # the simulation's own /clock takes time forwards again
        clock.unregister()
        counts = {name: latest.count for name, latest in watched.items()}
        for name, latest in watched.items():
            self.assertTrue(wait_until(lambda latest=latest, n=counts[name]: latest.count >= n + 10, timeout=60.0),
                            f"{name} stopped: its timer died of the time jump")
        # error_recovery answers (its action server is whole)
        client = actionlib.SimpleActionClient("/franka_control/error_recovery", ErrorRecoveryAction)
        self.assertTrue(client.wait_for_server(rospy.Duration(30.0)))
        client.send_goal(ErrorRecoveryGoal())
        self.assertTrue(client.wait_for_result(rospy.Duration(30.0)))
        self.assertEqual(client.get_state(), actionlib.GoalStatus.SUCCEEDED)
        # the interactive-marker follower's timer still turns a target into a goal
        commands = Latest("/franka_robot/teleop_cmd", JointState)
        q = list(self.js.wait_for(timeout=30.0).position)[:7]
        T = PandaKinematics().pose("panda_hand", q)
        target = PoseStamped()
        target.header.frame_id = "panda_link0"
        target.pose.position.x, target.pose.position.y, target.pose.position.z = T[0, 3] + 0.02, T[1, 3], T[2, 3]
        qx, qy, qz, qw = matrix_to_quaternion(T[:3, :3])
        target.pose.orientation.x, target.pose.orientation.y = qx, qy
        target.pose.orientation.z, target.pose.orientation.w = qz, qw
        pub = rospy.Publisher("/franka_robot/target_pose", PoseStamped, queue_size=1, latch=True)
        self.assertTrue(wait_until(lambda: pub.get_num_connections() > 0, 30.0))
        pub.publish(target)
        self.assertIsNotNone(commands.wait_for(lambda m: len(m.name) == 7, timeout=60.0),
                             "follow_interactive_marker sent nothing after the time jump")
        for node in ("/franka_control", "/state_publisher", "/follow_interactive_marker", "/franka_ik"):
            self.assertTrue(node_pid(node_uri(node)), f"{node} is gone")
        self.assertIsNotNone(self.status.wait_for(lambda m: m.goal_reached, timeout=60.0))
        self.assert_stack_works(joint=6)

    # -- franka_control stopped and continued ------------------------------------------------------
    def test_3_stopped_and_continued_in_simulated_time(self):
        pid = self.franka_pid()
        before = self.stats.wait_for(timeout=30.0)
        os.kill(pid, signal.SIGSTOP)
        try:
            time.sleep(2.0)  # the fault: 2 s stopped
            stopped = self.stats.wait_for(timeout=0.1)
        finally:
            os.kill(pid, signal.SIGCONT)
        # stopped, the simulated clock stood still (at most the summary in flight arrived)
        self.assertLess(stopped["cycles"] - before["cycles"], 20_000)
        self.assert_stack_works(joint=1, delta=-0.05)

    # -- a spawner killed -------------------------------------------------------------------------
    def test_4_spawner_killed_leaves_its_controller_loaded(self):
        def spawn():
            return subprocess.Popen(["rosrun", "franka_robot_controller_pi", "spawner", VEL, "--stopped"],
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

        spawner = spawn()
        self.assertTrue(wait_until(lambda: VEL in controller_states(self.lister), timeout=60.0))
        spawner.send_signal(signal.SIGKILL)
        spawner.wait(timeout=30.0)
        # nobody unloaded it: it stays loaded (never started); the stack runs on
        self.assertEqual(controller_states(self.lister)[VEL].state, "initialized")
        again = rosrun("spawner", VEL, "--stopped", timeout=60.0)
        self.assertEqual(again.returncode, 1, again.stdout + again.stderr)
        self.assertIn(f"failed to load controller {VEL}", again.stdout + again.stderr)
        self.assertTrue(self.unload(VEL).ok)
        # a spawner stopped with SIGTERM (or SIGINT) takes its controller down
        spawner = spawn()
        self.assertTrue(wait_until(lambda: VEL in controller_states(self.lister), timeout=60.0))
        spawner.send_signal(signal.SIGTERM)
        out, _ = spawner.communicate(timeout=30.0)
        self.assertTrue(wait_until(lambda: VEL not in controller_states(self.lister), timeout=30.0),
                        f"the spawner stopped with SIGTERM left {VEL} loaded; it said:\n{out}")
        self.assert_stack_works(joint=0, delta=-0.05)

    # -- the ROS master killed ----------------------------------------------------------------------
    def test_5_master_started_by_roslaunch_killed_ends_the_launch(self):
        stack = PrivateStack("franka_sim.launch", ["sim_time:=true", "speed:=0"])
        try:
            self.assertTrue(stack.wait_for_node("/franka_control"), stack.log()[-2000:])
            self.assertTrue(stack.wait_for_log("started controllers: franka_state_controller"))
            franka = node_pid(node_uri("/franka_control", stack.master_uri))
            os.kill(node_pid(stack.master_uri), signal.SIGKILL)
            stack.proc.wait(timeout=60.0)
            self.assertIn("REQUIRED process [master] has died", stack.log())
            self.assertTrue(wait_until(lambda: not os.path.exists(f"/proc/{franka}"), timeout=30.0),
                            "franka_control still runs")
        finally:
            stack.stop()

    def test_6_separate_master_killed_and_restarted(self):
        master = None
        stack = None
        try:
            from rostest_util import free_port

            port = free_port()
            env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}")
            master = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            stack = PrivateStack("joint_position_controller.launch", ["sim_time:=true", "speed:=0"], port=port)
            self.assertTrue(stack.wait_for_log(f"started controllers: {TRAP}", timeout=90.0), stack.log()[-2000:])
            franka = node_pid(node_uri("/franka_control", stack.master_uri))
            master.kill()
            master.wait(timeout=30.0)
            self.assertTrue(stack.wait_for_log("does not answer: /franka_control keeps running", timeout=60.0),
                            stack.log()[-2000:])
            self.assertIsNone(stack.proc.poll(), "roslaunch ended with a master it did not start")
            self.assertTrue(os.path.exists(f"/proc/{franka}"))
            master = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            self.assertTrue(stack.wait_for_log("does not know /franka_control (restarted?)", timeout=60.0),
                            stack.log()[-2000:])
            lookup = stack.run("rosservice", "list")
            self.assertNotIn("/controller_manager/list_controllers", lookup.stdout)
        finally:
            if stack is not None:
                stack.stop()
            if master is not None and master.poll() is None:
                master.kill()
                master.wait()


if __name__ == "__main__":
    rospy.init_node("test_faults")
    rostest.rosrun("franka_robot_controller_pi", "faults", FaultsTest)
