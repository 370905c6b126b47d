"""Helpers shared by the rostest nodes: service proxies, waiting on conditions with
timeouts (never fixed sleeps), and reading the latest message of a topic."""

import threading
import time

import rospy

CM = "/controller_manager"


def cm_proxy(name, srv_type, timeout=30.0):
    rospy.wait_for_service(f"{CM}/{name}", timeout=timeout)
    return rospy.ServiceProxy(f"{CM}/{name}", srv_type)


class Latest:
    """Keeps the newest message of a topic; wait_for(pred) blocks until pred(msg) holds."""

    def __init__(self, topic, msg_type):
        self._cond = threading.Condition()
        self.msg = None
        self.count = 0
        self._sub = rospy.Subscriber(topic, msg_type, self._cb, queue_size=10)

    def _cb(self, msg):
        with self._cond:
            self.msg = msg
            self.count += 1
            self._cond.notify_all()

    def wait_for(self, pred=lambda m: True, timeout=30.0):
        """The first newest message satisfying pred within ``timeout`` wall seconds, else None."""
        end = time.monotonic() + timeout
        with self._cond:
            while True:
                if self.msg is not None and pred(self.msg):
                    return self.msg
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)


def controller_states(list_srv):
    return {c.name: c for c in list_srv().controller}


def wait_until(pred, timeout=30.0, poll=0.02):
    """Poll a cheap predicate (a service call, a field) until true or timeout; returns its last value."""
    end = time.monotonic() + timeout
    value = pred()
    while not value and time.monotonic() < end:
        time.sleep(poll)
        value = pred()
    return value
