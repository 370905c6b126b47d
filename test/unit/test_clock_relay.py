"""ClockRelay: /clock published from its own thread, at most ``rate`` per wall second, newest time."""

import threading
import time

import pytest

from franka_robot_controller_pi.robot.sim_node import ClockRelay


class Sink:
    def __init__(self, fail_first=False):
        self.times = []
        self.threads = set()
        self.fail_first = fail_first
        self.got = threading.Event()

    def __call__(self, msg):
        self.threads.add(threading.get_ident())
        if self.fail_first:
            self.fail_first = False
            raise RuntimeError("publisher closed")
        self.times.append(msg)
        self.got.set()


def _wait_for(pred, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.001)
    return pred()


def test_the_rate_bounds_what_goes_out_and_the_newest_time_is_published():
    sink = Sink()
    relay = ClockRelay(sink, 100.0, lambda t: t)
    relay.start()
    try:
        # 1000 loop cycles within 0.01 s of wall time: only the first goes out (period 10 ms)
        sent = [relay.offer(k * 1e-3, 5.0 + k * 1e-5) for k in range(1000)]
        assert sent[0] and not any(sent[1:])
        assert _wait_for(lambda: sink.times == [0.0])
        # one wall period later the newest time goes out
        assert relay.offer(1.5, 5.0 + 0.0101)
        assert _wait_for(lambda: sink.times == [0.0, 1.5])
        assert not relay.offer(1.6, 5.0 + 0.019)
    finally:
        relay.stop()
    assert threading.get_ident() not in sink.threads  # published by the relay's thread, never the caller's
    assert relay.published == 2


def test_times_are_never_published_twice_nor_out_of_order():
    sink = Sink()
    relay = ClockRelay(sink, 1000.0, lambda t: t)
    relay.start()
    try:
        wall = 0.0
        for k in range(2000):
            wall += 0.0011
            relay.offer(k * 1e-3, wall)
            if k % 100 == 0:
                time.sleep(0.002)
        assert _wait_for(lambda: sink.times and sink.times[-1] == 1.999)
    finally:
        relay.stop()
    assert sink.times == sorted(set(sink.times))


def test_a_failing_publish_does_not_end_the_relay_and_stop_ends_it():
    sink = Sink(fail_first=True)
    relay = ClockRelay(sink, 100.0, lambda t: t)
    relay.start()
    relay.offer(0.0, 0.0)
    time.sleep(0.05)
    relay.offer(0.5, 1.0)
    assert _wait_for(lambda: sink.times == [0.5])
    relay.stop()
    assert not relay._thread.is_alive()


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), float("inf")])
def test_a_rate_that_is_not_a_positive_number_is_refused(rate):
    with pytest.raises(ValueError, match="clock rate"):
        ClockRelay(lambda m: None, rate, lambda t: t)
