"""robot.rospy_patches: rospy's queued publishing without its per-subscriber yield."""

import logging
import threading
import time

import pytest

from franka_robot_controller_pi.robot import rospy_patches


class FakeTransport:
    """What QueuedConnection wraps: records what its writer thread relays."""

    def __init__(self, fail=None):
        self.done = False
        self.written = []
        self.fail = fail
        self.got = threading.Event()

    def set_cleanup_callback(self, cb):
        self.cleanup = cb

    def write_data(self, data):
        if self.fail is not None:
            raise self.fail
        self.written.append(data)
        self.got.set()

    def close(self):
        self.done = True
        self.cleanup(self)


@pytest.fixture
def queued_connection(monkeypatch):
    """rospy's QueuedConnection class, patched for the test only (restored afterwards)."""
    from rospy.impl import tcpros_pubsub

    cls = tcpros_pubsub.QueuedConnection
    monkeypatch.setattr(cls, "write_data", cls.write_data)  # restored by monkeypatch
    return cls


def test_the_installed_rospy_is_the_code_the_patch_replaces(queued_connection):
    # if rospy's write_data ever changes, this fails and the patch must be looked at again
    assert rospy_patches._source_as_expected(queued_connection.write_data)
    assert rospy_patches.publish_without_yield(queued_connection) is True
    assert queued_connection.write_data is rospy_patches._write_data
    assert rospy_patches.publish_without_yield(queued_connection) is True  # a second call changes nothing
    assert queued_connection.write_data is rospy_patches._write_data


def test_patched_publishing_relays_in_order_without_yielding(queued_connection, monkeypatch):
    rospy_patches.publish_without_yield(queued_connection)
    from rospy.impl import tcpros_pubsub

    slept = []

    class Time:
        """tcpros_pubsub's view of the time module: its sleep recorded, nothing else changed."""

        def __getattr__(self, name):
            return getattr(time, name)

        @staticmethod
        def sleep(s):
            slept.append(s)

    monkeypatch.setattr(tcpros_pubsub, "time", Time())
    transport = FakeTransport()
    conn = queued_connection(transport, 0)
    try:
        for k in range(50):
            assert conn.write_data(b"msg%d" % k) is True
        deadline = threading.Event()
        for _ in range(300):
            if len(transport.written) == 50:
                break
            deadline.wait(0.1)
        assert transport.written == [b"msg%d" % k for k in range(50)]
        assert slept == [], "write_data still yields the interpreter"
    finally:
        transport.close()


def test_a_full_queue_drops_its_oldest_message_as_rospy_does(queued_connection):
    rospy_patches.publish_without_yield(queued_connection)
    conn = queued_connection.__new__(queued_connection)  # no writer thread: the queue stays as written
    conn._lock = threading.Lock()
    conn._cond_data_available = threading.Condition(conn._lock)
    conn._queue, conn._queue_size, conn._error = [], 3, None
    for k in range(5):
        conn.write_data(k)
    assert conn._queue == [2, 3, 4]


def test_an_error_of_the_writer_thread_is_raised_once_by_the_next_write(queued_connection):
    rospy_patches.publish_without_yield(queued_connection)
    conn = queued_connection.__new__(queued_connection)
    conn._lock = threading.Lock()
    conn._cond_data_available = threading.Condition(conn._lock)
    conn._queue, conn._queue_size, conn._error = [], 0, BrokenPipeError("subscriber gone")
    with pytest.raises(BrokenPipeError, match="subscriber gone"):
        conn.write_data(b"a")
    assert conn.write_data(b"b") is True and conn._queue == [b"b"]


def test_the_same_lines_at_another_nesting_are_not_taken_for_rospy_1_15():
    class Nested:
        def write_data(self, data):
            with self._lock:
                if self._error:
                    error = self._error
                    self._error = None
                    raise error
                if self._queue_size > 0 and len(self._queue) == self._queue_size:
                    del self._queue[0]
                    self._queue.append(data)
                    self._cond_data_available.notify()
            time.sleep(0)
            return True

    assert not rospy_patches._source_as_expected(Nested.write_data)
    assert rospy_patches.publish_without_yield(Nested) is False


def test_another_rospy_is_left_alone_with_a_warning(caplog):
    class OtherRospy:
        def write_data(self, data):
            self._queue.append(data)  # not rospy 1.15's code
            return True

    original = OtherRospy.write_data
    with caplog.at_level(logging.WARNING, logger="rosout"):
        assert rospy_patches.publish_without_yield(OtherRospy) is False
    assert OtherRospy.write_data is original
    assert any("not the code of rospy 1.15" in r.getMessage() for r in caplog.records)
