"""The controllers' publisher thread: bursts are delivered in order, overflow drops the oldest."""

import threading
import time

import pytest

from franka_robot_controller_pi.controllers.base import BackgroundPublisher, rospy_connections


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


class _Conn:
    """A stand-in for one subscriber connection of a ROS publisher: ``queued`` messages waiting,
    ``sent`` written so far; ``reading`` makes ``sent`` grow at every look (a live subscriber)."""

    def __init__(self, queued=0, sent=0, reading=False):
        self.queued, self.sent, self.reading = queued, sent, reading


class _Backlog:
    def __init__(self, *conns):
        self.conns = list(conns)
        self.calls = 0

    def __call__(self):
        self.calls += 1
        out = []
        for c in self.conns:
            if c.reading:
                c.sent += 1
            out.append((c, c.queued, c.sent))
        return out


def test_lossless_waits_for_a_reading_subscriber_however_long_it_takes(monkeypatch):
    monkeypatch.setattr(BackgroundPublisher, "STALL_S", 0.05)
    conn = _Conn(queued=60, reading=True)  # behind, but taking messages
    seen = []
    pub = BackgroundPublisher(seen.append, "test_pub", capacity=10, lossless=4, backlog=_Backlog(conn),
                              backlog_limit=50)
    pub.start()
    pub.submit(1)
    time.sleep(0.3)  # six times STALL_S: a subscriber that reads is never given up on
    assert seen == [] and pub.stalls == 0
    conn.queued = 49
    assert pub.flush(2.0)
    pub.stop()
    assert seen == [1] and pub.stalls == 0


def test_a_subscriber_that_takes_nothing_is_given_up_alone_until_it_drains(monkeypatch):
    monkeypatch.setattr(BackgroundPublisher, "STALL_S", 0.2)
    stuck = _Conn(queued=100, sent=7)  # full queue, nothing written any more
    live = _Conn(queued=0, reading=True)
    backlog = _Backlog(stuck, live)
    seen = []
    pub = BackgroundPublisher(seen.append, "test_pub", capacity=100, lossless=4, backlog=backlog, backlog_limit=50)
    pub.start()
    t0 = time.monotonic()
    pub.submit(1)
    assert pub.flush(5.0)
    assert time.monotonic() - t0 >= 0.2 and pub.stalls == 1  # waited STALL_S, then published
    calls = backlog.calls
    for i in range(2, 12):
        pub.submit(i)
    assert pub.flush(5.0)
    # the stalled subscriber is not waited for again: one look at the connections per publish
    assert backlog.calls - calls == 10 and pub.stalls == 1
    live.queued = 60  # the live one falls behind: it is still waited for
    pub.submit(12)
    time.sleep(0.3)
    assert seen == list(range(1, 12))
    live.queued = 0
    assert pub.flush(5.0)
    stuck.queued = 0  # drained: it counts again
    pub.submit(13)
    assert pub.flush(5.0)
    stuck.queued = 100
    pub.submit(14)
    assert pub.flush(5.0)
    pub.stop()
    assert pub.stalls == 2 and seen == list(range(1, 15))


def test_nothing_is_published_once_stopped_while_waiting():
    conn = _Conn(queued=100, reading=True)
    seen = []
    pub = BackgroundPublisher(seen.append, "test_pub", capacity=10, lossless=4, backlog=_Backlog(conn))
    pub.start()
    pub.submit(1)
    time.sleep(0.05)
    pub.stop()
    pub._thread.join(2.0)  # noqa: SLF001
    assert not pub.running and seen == []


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
    backlog = _Backlog(_Conn(queued=1000))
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


def test_rospy_connections_lists_the_queued_connections():
    class Conn:
        def __init__(self, n, sent):
            self._queue = [b"x"] * n
            self.stat_num_msg = sent

    class Impl:
        def __init__(self, *conns):
            self.connections = list(conns)

    class Pub:
        def __init__(self, *conns):
            self.impl = Impl(*conns)

    a, b, c = Conn(3, 10), Conn(7, 0), Conn(5, 2)
    assert rospy_connections(Pub(a, b), Pub(c)) == [(a, 3, 10), (b, 7, 0), (c, 5, 2)]
    assert rospy_connections(Pub()) == []
    assert rospy_connections(None, object(), Pub(object())) == []  # not rospy publishers, unqueued connections
    closed = Pub()
    closed.impl.connections = None  # rospy sets it to None when the publisher is closed
    assert rospy_connections(closed) == []


def test_rospy_connections_sees_a_real_rospy_publishers_queue():
    rospy = pytest.importorskip("rospy")
    from rospy.impl.tcpros_pubsub import QueuedConnection
    from std_msgs.msg import String

    class Stuck:
        """A transport whose writes block: the connection's thread holds one batch, the rest queue."""

        done = False
        endpoint_id = "stuck"
        stat_num_msg = 0

        def __init__(self):
            self.release = threading.Event()

        def set_cleanup_callback(self, cb):
            pass

        def write_data(self, data):
            self.release.wait(5.0)
            self.stat_num_msg += 1

    pub = rospy.Publisher("/test_rospy_connections", String, queue_size=100)
    transport = Stuck()
    conn = QueuedConnection(transport, 100)
    pub.impl.connections = [conn]
    try:
        def until(pred):
            end = time.monotonic() + 5.0
            while not pred() and time.monotonic() < end:
                time.sleep(0.001)
            return rospy_connections(pub)

        conn.write_data(b"m")
        until(lambda: not conn._queue)  # noqa: SLF001 - the writer thread holds it, blocked in the transport
        for _ in range(29):
            conn.write_data(b"m")
        [(c, queued, sent)] = rospy_connections(pub)
        assert c is conn and queued == 29 and sent == 0
        transport.release.set()
        [(c, queued, sent)] = until(lambda: transport.stat_num_msg == 30)
        assert queued == 0 and sent == 30  # the transport's count, read through the connection
    finally:
        transport.release.set()
        transport.done = True
        pub.impl.connections = []
        with conn._lock:  # noqa: SLF001 - wake its thread so that it sees done
            conn._cond_data_available.notify()  # noqa: SLF001
        conn._thread.join(5.0)  # noqa: SLF001
        pub.unregister()
