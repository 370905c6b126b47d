#!/usr/bin/env python3
"""rostest: controller_manager services, the spawner, and conflict refusal on the real node."""

import os
import signal
import subprocess
import unittest

import rospy
import rostest
from controller_manager_msgs.srv import (
    ListControllers,
    LoadController,
    ReloadControllerLibraries,
    SwitchController,
    UnloadController,
)

from rostest_util import cm_proxy, controller_states, wait_until

TRAP = "joint_position_controller_pi"


class ControllerManagerNodeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.lister = cm_proxy("list_controllers", ListControllers)
        cls.load = cm_proxy("load_controller", LoadController)
        cls.unload = cm_proxy("unload_controller", UnloadController)
        cls.switch = cm_proxy("switch_controller", SwitchController)
        cls.reload = cm_proxy("reload_controller_libraries", ReloadControllerLibraries)
        ok = wait_until(lambda: getattr(controller_states(cls.lister).get(TRAP), "state", "") == "running", 60.0)
        assert ok, f"the launch file's spawner did not start {TRAP}"

    def states(self):
        return controller_states(self.lister)

    def test_launch_spawner_started_controller_with_claims(self):
        c = self.states()[TRAP]
        self.assertEqual(c.type, "franka_robot_controllers/JointPositionController")
        claims = {r.hardware_interface: sorted(r.resources) for r in c.claimed_resources}
        self.assertEqual(claims["hardware_interface::PositionJointInterface"],
                         [f"panda_joint{i}" for i in range(1, 8)])

    def test_unknown_controller_fails_to_load(self):
        self.assertFalse(self.load("no_such_controller").ok)
        self.assertNotIn("no_such_controller", self.states())

    def test_conflicting_switch_refused_under_both_strictness(self):
        self.assertTrue(self.load("joint_position_constant_velocity_controller_pi").ok)
        try:
            for strictness in (1, 2):
                res = self.switch(start_controllers=["joint_position_constant_velocity_controller_pi"],
                                  stop_controllers=[], strictness=strictness, start_asap=False, timeout=5.0)
                self.assertFalse(res.ok)
            st = self.states()
            self.assertEqual(st["joint_position_constant_velocity_controller_pi"].state, "initialized")
            self.assertEqual(st[TRAP].state, "running")
        finally:
            self.assertTrue(self.unload("joint_position_constant_velocity_controller_pi").ok)

    def test_unload_running_fails_and_strict_rules(self):
        self.assertFalse(self.unload(TRAP).ok)
        res = self.switch(start_controllers=[TRAP], stop_controllers=[], strictness=2, start_asap=False, timeout=5.0)
        self.assertFalse(res.ok, "STRICT start of a running controller must fail")
        res = self.switch(start_controllers=[TRAP], stop_controllers=[], strictness=1, start_asap=False, timeout=5.0)
        self.assertTrue(res.ok, "BEST_EFFORT skips what it cannot do")
        res = self.switch(start_controllers=[TRAP], stop_controllers=[TRAP], strictness=1, start_asap=False,
                          timeout=5.0)
        self.assertFalse(res.ok, "a name in both lists always fails")
        self.assertFalse(self.reload(force_kill=False).ok, "reload with loaded controllers needs force_kill")

    def test_spawner_cleans_up_on_shutdown(self):
        name = "joint_position_example_controller_pi"
        env = dict(os.environ)
        proc = subprocess.Popen(["rosrun", "franka_robot_controller_pi", "spawner", "--stopped", name], env=env)
        try:
            self.assertTrue(wait_until(lambda: name in self.states(), timeout=30.0), "spawner did not load")
            self.assertEqual(self.states()[name].state, "initialized")
            proc.send_signal(signal.SIGINT)
            self.assertEqual(proc.wait(timeout=20.0), 0)
            self.assertNotIn(name, self.states(), "spawner did not unload on shutdown")
            self.assertEqual(self.states()[TRAP].state, "running", "spawner touched a controller it did not start")
        finally:
            if proc.poll() is None:
                proc.kill()


    def test_in_simulated_time_every_thread_of_the_node_is_on_one_cpu(self):
        # cpu_affinity auto (the launch file's default): simulated time, so one CPU for the node
        import xmlrpc.client

        import rosgraph

        uri = rosgraph.Master("/cm_test").lookupNode("/franka_control")
        _, _, pid = xmlrpc.client.ServerProxy(uri).getPid("/cm_test")
        with open(f"/proc/{pid}/stat") as fh:
            launcher = int(fh.read().rsplit(")", 1)[1].split()[1])  # roslaunch: the CPUs it allowed
        allowed = os.sched_getaffinity(launcher)
        masks = {}
        for t in os.listdir(f"/proc/{pid}/task"):
            try:
                masks[int(t)] = os.sched_getaffinity(int(t))
            except ProcessLookupError:  # a thread that ended meanwhile (one per XML-RPC request)
                pass
        self.assertGreater(len(masks), 10)
        want = {max(allowed)} if len(allowed) > 1 else allowed
        self.assertTrue(all(m == want for m in masks.values()), f"threads' CPUs: {masks}")

if __name__ == "__main__":
    rospy.init_node("test_controller_manager_node")
    rostest.rosrun("franka_robot_controller_pi", "controller_manager", ControllerManagerNodeTest)
