"""The controllers' publisher thread: bursts are delivered in order, overflow drops the oldest."""

import threading
import time

import pytest

from franka_robot_controller_pi.controllers.base import BackgroundPublisher, rospy_backlog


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


def test_lossless_submit_waits_for_the_thread_instead_of_dropping():
    seen = []
    slow = threading.Event()

    def publish(x):
        slow.wait(0.002)  # a slow publisher: 2 ms per snapshot
        seen.append(x)

    pub = BackgroundPublisher(publish, "test_pub", capacity=10, lossless=4)
    pub.start()
    for i in range(100):  # far more than the capacity, as fast as the loop can
        pub.submit(i)
        assert len(pub._queue) <= 4  # noqa: SLF001
    assert pub.flush(5.0)
    pub.stop()
    assert seen == list(range(100)) and pub.dropped == 0


def test_lossless_never_waits_on_a_stopped_publisher():
    pub = BackgroundPublisher(lambda x: None, "test_pub", capacity=10, lossless=2)
    for i in range(20):  # not started: submit must not block the loop
        pub.submit(i)
    assert pub.dropped == 10


class _Backlog:
    """A stand-in for the ROS publishers' queues: ``level`` messages waiting."""

    def __init__(self, level=0):
        self.level = level
        self.calls = 0

    def __call__(self):
        self.calls += 1
        return self.level


def test_lossless_waits_for_the_subscribers_backlog_before_publishing():
    backlog = _Backlog(level=60)
    seen = []
    pub = BackgroundPublisher(seen.append, "test_pub", capacity=10, lossless=4, backlog=backlog, backlog_limit=50)
    pub.start()
    pub.submit(1)
    time.sleep(0.1)
    assert seen == []  # held back while 60 messages wait for a subscriber
    backlog.level = 49
    assert pub.flush(2.0)
    pub.stop()
    assert seen == [1] and pub.stalls == 0


def test_a_backlog_that_never_drains_is_waited_for_once_then_not_until_it_drains(monkeypatch):
    monkeypatch.setattr(BackgroundPublisher, "STALL_S", 0.05)
    backlog = _Backlog(level=100)
    seen = []
    pub = BackgroundPublisher(seen.append, "test_pub", capacity=100, lossless=4, backlog=backlog, backlog_limit=50)
    pub.start()
    t0 = time.monotonic()
    pub.submit(1)
    assert pub.flush(2.0)
    assert time.monotonic() - t0 >= 0.05 and pub.stalls == 1  # waited STALL_S, then published
    t1 = time.monotonic()
    for i in range(2, 12):
        pub.submit(i)
    assert pub.flush(2.0)
    assert time.monotonic() - t1 < 0.05 and pub.stalls == 1  # the stalled subscriber is not waited for again
    backlog.level = 0
    pub.submit(12)  # drained: it counts again
    assert pub.flush(2.0)
    backlog.level = 100
    pub.submit(13)
    assert pub.flush(2.0)
    pub.stop()
    assert pub.stalls == 2 and seen == list(range(1, 14))


def test_a_failing_backlog_probe_is_dropped_and_publishing_goes_on():
    def broken():
        raise RuntimeError("no such attribute")

    seen = []
    pub = BackgroundPublisher(seen.append, "test_pub", capacity=10, lossless=4, backlog=broken)
    pub.start()
    for i in range(5):
        pub.submit(i)
    assert pub.flush(2.0)
    pub.stop()
    assert seen == list(range(5))


def test_the_backlog_is_ignored_in_real_time():
    backlog = _Backlog(level=1000)
    seen = []
    pub = BackgroundPublisher(seen.append, "test_pub", capacity=10, lossless=0, backlog=backlog)
    pub.start()
    pub.submit(1)
    assert pub.flush(1.0)
    pub.stop()
    assert seen == [1] and backlog.calls == 0


def test_bad_backlog_limit_is_refused():
    with pytest.raises(ValueError, match="backlog_limit"):
        BackgroundPublisher(lambda x: None, "test_pub", lossless=4, backlog=_Backlog(), backlog_limit=0)


def test_rospy_backlog_reads_the_longest_connection_queue():
    class Conn:
        def __init__(self, n):
            self._queue = [b"x"] * n

    class Impl:
        def __init__(self, *conns):
            self.connections = list(conns)

    class Pub:
        def __init__(self, *conns):
            self.impl = Impl(*conns)

    assert rospy_backlog(Pub(Conn(3), Conn(7)), Pub(Conn(5))) == 7
    assert rospy_backlog(Pub()) == 0
    assert rospy_backlog(None, object(), Pub(object())) == 0  # not rospy publishers, unqueued connections
    closed = Pub()
    closed.impl.connections = None  # rospy sets it to None when the publisher is closed
    assert rospy_backlog(closed) == 0


def test_rospy_backlog_sees_a_real_rospy_publishers_queue():
    rospy = pytest.importorskip("rospy")
    from rospy.impl.tcpros_pubsub import QueuedConnection
    from std_msgs.msg import String

    class Stuck:
        """A transport whose writes block: the connection's thread holds one batch, the rest queue."""

        done = False
        endpoint_id = "stuck"

        def __init__(self):
            self.release = threading.Event()

        def set_cleanup_callback(self, cb):
            pass

        def write_data(self, data):
            self.release.wait(5.0)

    pub = rospy.Publisher("/test_rospy_backlog", String, queue_size=100)
    transport = Stuck()
    conn = QueuedConnection(transport, 100)
    pub.impl.connections = [conn]
    try:
        for _ in range(30):
            conn.write_data(b"m")
        time.sleep(0.05)
        assert 28 <= rospy_backlog(pub) <= 30  # the writer thread took at most the first message or two
    finally:
        transport.release.set()
        transport.done = True
        pub.impl.connections = []
        with conn._lock:  # noqa: SLF001 - wake its thread so that it sees done
            conn._cond_data_available.notify()  # noqa: SLF001
        conn._thread.join(5.0)  # noqa: SLF001
        pub.unregister()
