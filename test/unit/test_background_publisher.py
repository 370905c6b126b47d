"""The controllers' publisher thread: bursts are delivered in order, overflow drops the oldest."""

import threading

from franka_robot_controller_pi.controllers.base import BackgroundPublisher


def test_a_burst_is_published_completely_and_in_order():
    gate = threading.Event()
    seen = []

    def publish(x):
        gate.wait(5.0)
        seen.append(x)

    pub = BackgroundPublisher(publish, "test_pub", capacity=1000)
    pub.start()
    for i in range(200):  # the loop submits faster than the thread publishes
        pub.submit(i)
    gate.set()
    assert pub.flush(5.0)
    pub.stop()
    assert seen == list(range(200)) and pub.dropped == 0


def test_overflow_drops_the_oldest_and_counts_them():
    gate = threading.Event()
    seen = []

    def publish(x):
        gate.wait(5.0)
        seen.append(x)

    pub = BackgroundPublisher(publish, "test_pub", capacity=10)
    pub.start()
    pub.submit(-1)  # taken by the thread, which then blocks on the gate
    while pub._queue:  # noqa: SLF001 - wait until the thread holds it
        pass
    for i in range(50):
        pub.submit(i)
    assert pub.dropped == 40
    gate.set()
    assert pub.flush(5.0)
    pub.stop()
    assert seen == [-1] + list(range(40, 50))
