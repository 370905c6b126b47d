#!/usr/bin/env python3
"""rostest: in simulated time, a subscriber slower than the publisher still gets every message.

Three subscribers take 10 ms per message (a callback that sleeps), while the node at full speed
produces /joint_states (30 Hz), franka_states (30 Hz) and model_example_controller's ~model
(100 Hz, ~8 kB each) several times faster than real time.  rospy drops the oldest message of a
connection whose queue is full; the node's sim-time publishers wait for their subscribers
instead.  Checked on each topic: the stamps of what arrived follow each other at the configured
period of simulated time, none missing, none repeated.

A subscriber that stops reading altogether (a process stopped with SIGSTOP) is waited for a
while, then not any more: the simulation goes on and the other subscribers keep receiving
every message (a slow one among them is still waited for).
"""

import os
import signal
import subprocess
import sys
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from controller_manager_msgs.srv import ListControllers
from franka_msgs.msg import FrankaState
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from franka_robot_controller_pi.msg import FrankaModel

MODEL = "model_example_controller"
#: Seconds each callback takes: the subscriber handles at most 100 messages a (wall) second.
CALLBACK_S = 0.010
#: Wall seconds of collection: long enough for rospy's 100-message queues to overflow many times
#: over if the publishers did not wait (the node makes 3-10 x 100 model messages a wall second).
COLLECT_S = 8.0
TOPICS = {"/joint_states": (JointState, 30.0),
          "/franka_state_controller/franka_states": (FrankaState, 30.0),
          f"/{MODEL}/model": (FrankaModel, 100.0)}


class Slow:
    def __init__(self, topic, msg_type, delay=CALLBACK_S):
        self.delay = delay
        self.lock = threading.Lock()
        self.stamps = []
        self.collecting = False
        rospy.Subscriber(topic, msg_type, self.on_msg, queue_size=10000)

    def on_msg(self, msg):
        if self.collecting:
            with self.lock:
                self.stamps.append(msg.header.stamp.to_sec())
            time.sleep(self.delay)


#: A subscriber process of the three topics that says "ready" once it has a message of each.
STUCK_CHILD = f"""
import rospy, sys
from franka_msgs.msg import FrankaState
from sensor_msgs.msg import JointState
from franka_robot_controller_pi.msg import FrankaModel
rospy.init_node("stuck_subscriber", anonymous=True, disable_signals=True)
seen = set()
def cb(topic):
    def f(msg):
        if topic not in seen:
            seen.add(topic)
            if len(seen) == 3:
                print("ready", flush=True)
    return f
for topic, cls in (("/joint_states", JointState), ("/franka_state_controller/franka_states", FrankaState),
                   ("/{MODEL}/model", FrankaModel)):
    rospy.Subscriber(topic, cls, cb(topic), queue_size=10)
rospy.spin()
"""


class Clock_:
    def __init__(self):
        self.now = None
        self._sub = rospy.Subscriber("/clock", Clock, self.on_clock, queue_size=1)

    def on_clock(self, msg):
        self.now = msg.clock.to_sec()

    def close(self):
        self._sub.unregister()


def wait_model_running():
    rospy.wait_for_service("/controller_manager/list_controllers", timeout=60.0)
    lister = rospy.ServiceProxy("/controller_manager/list_controllers", ListControllers)
    end = time.monotonic() + 90.0
    while time.monotonic() < end:
        if {c.name: c.state for c in lister().controller}.get(MODEL) == "running":
            return True
        time.sleep(0.1)
    return False


class SlowSubscribersTest(unittest.TestCase):
    def test_1_every_message_arrives_at_its_period(self):
        self.assertTrue(wait_model_running(), f"{MODEL} not running")
        subs = {topic: Slow(topic, cls) for topic, (cls, _) in TOPICS.items()}
        clock_ = Clock_()
        end = time.monotonic() + 30.0
        while clock_.now is None and time.monotonic() < end:
            time.sleep(0.1)
        self.assertIsNotNone(clock_.now, "no /clock")
        time.sleep(1.0)
        for s in subs.values():
            s.collecting = True
        wall0, sim0 = time.monotonic(), clock_.now
        time.sleep(COLLECT_S)
        for s in subs.values():
            s.collecting = False
        wall, sim = time.monotonic() - wall0, clock_.now - sim0
        clock_.close()
        rospy.loginfo(f"simulated {sim:.2f} s in {wall:.2f} s wall ({sim / wall:.2f}x) with slow subscribers")
        for topic, (_, rate) in TOPICS.items():
            with subs[topic].lock:
                stamps = np.asarray(subs[topic].stamps)
            self.assertGreater(len(stamps), 20, f"{topic}: only {len(stamps)} messages")
            gaps = np.diff(stamps)
            period = 1.0 / rate
            rospy.loginfo(f"{topic}: {len(stamps)} messages, gaps {gaps.min():.4f} .. {gaps.max():.4f} s")
            missing = int(np.sum(gaps > 1.5 * period))
            self.assertEqual(missing, 0, f"{topic}: {missing} gaps over 1.5 periods (largest {gaps.max():.4f} s, "
                                         f"period {period:.4f} s) in {len(stamps)} messages: messages were dropped")
            self.assertGreater(float(gaps.min()), 0.5 * period, f"{topic}: repeated or bunched stamps")

    def test_2_a_subscriber_that_stops_reading_does_not_stop_the_simulation(self):
        self.assertTrue(wait_model_running(), f"{MODEL} not running")
        child = subprocess.Popen([sys.executable, "-c", STUCK_CHILD], stdout=subprocess.PIPE, text=True)
        try:
            ready = []
            reader = threading.Thread(target=lambda: ready.append(child.stdout.readline().strip()), daemon=True)
            reader.start()
            reader.join(60.0)
            self.assertEqual(ready, ["ready"], "the subscriber process did not start")
            os.kill(child.pid, signal.SIGSTOP)  # connected, and reading nothing from now on
            clock_ = Clock_()
            # Live subscribers beside it: one of ~model slower than the simulation (at most 250
            # messages a wall second; the node makes 100 per simulated second at several times real
            # time), so it is waited for, and one of /joint_states.  The stopped one is given up on
            # once its sockets and rospy's queue for it are full (~model's 8 kB messages fill them
            # in seconds) and it has taken nothing for 2 s; then the simulation runs at the slow
            # live subscriber's pace, and both live ones get every message.
            live = {f"/{MODEL}/model": Slow(f"/{MODEL}/model", FrankaModel, delay=0.004),
                    "/joint_states": Slow("/joint_states", JointState, delay=0.0)}
            for sub in live.values():
                sub.collecting = True
            end = time.monotonic() + 30.0
            rate = 0.0
            while time.monotonic() < end:
                wall0, sim0 = time.monotonic(), clock_.now
                time.sleep(1.0)
                if sim0 is not None and clock_.now is not None:
                    rate = (clock_.now - sim0) / (time.monotonic() - wall0)
                    if rate > 0.2:
                        break
            self.assertGreater(rate, 0.2, "the simulation stays held up by the stopped subscriber")
            n0 = {topic: len(sub.stamps) for topic, sub in live.items()}
            wall0, sim0 = time.monotonic(), clock_.now
            time.sleep(4.0)
            wall, sim = time.monotonic() - wall0, clock_.now - sim0
            clock_.close()
            rospy.loginfo(f"with a stopped subscriber: simulated {sim:.2f} s in {wall:.2f} s wall")
            # Waiting for the stopped subscriber makes ~0.01x (a second per message).
            self.assertGreater(sim / wall, 0.2, "the simulation is held up by the stopped subscriber")
            for topic, period in ((f"/{MODEL}/model", 0.01), ("/joint_states", 1.0 / 30.0)):
                with live[topic].lock:
                    stamps = np.asarray(live[topic].stamps[n0[topic]:])
                rospy.loginfo(f"{topic}: {len(stamps)} messages to a live subscriber")
                self.assertGreater(len(stamps), 10, f"{topic}: the live subscriber hardly receives")
                self.assertLess(float(np.max(np.diff(stamps))), 1.5 * period,
                                f"{topic}: the live subscriber lost messages: given up on with the stopped one?")
        finally:
            os.kill(child.pid, signal.SIGCONT)
            child.kill()
            child.wait(10.0)


if __name__ == "__main__":
    rospy.init_node("test_slow_subscribers")
    rostest.rosrun("franka_robot_controller_pi", "slow_subscribers", SlowSubscribersTest)
