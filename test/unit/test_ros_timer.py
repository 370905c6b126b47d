"""ros_timer.JumpProofTimer: a ROS-time timer that survives ROS time moving backwards, and
survive_time_jumps, which puts one in place of an actionlib server's status timer."""

import threading

import pytest

from franka_robot_controller_pi import ros_timer
from franka_robot_controller_pi.ros_timer import JumpProofTimer, survive_time_jumps


class FakeClock:
    """ROS time that passes only while the timer waits: wait(s) advances it by s."""

    def __init__(self, t=0.0):
        self.t = t
        self.shutdown = False
        self.waits = []

    def now(self):
        return self.t

    def wait(self, s):
        self.waits.append(s)
        self.t += s

    def is_shutdown(self):
        return self.shutdown

    def clock(self):
        return self.now, self.wait, self.is_shutdown


def run(period, callback, clock, n_max=1000):
    """Start a timer whose callback is wrapped to stop it after n_max firings; wait for its end."""
    holder = {}

    def cb(event):
        callback(event)
        if holder["timer"].fired + 1 >= n_max:
            holder["timer"].shutdown()

    timer = JumpProofTimer(period, cb, clock=clock.clock(), start=False)
    holder["timer"] = timer
    timer.start()
    timer.join(30.0)
    assert not timer.is_alive(), "the timer thread did not end"
    return timer


def test_fires_once_per_period_with_rospy_timer_event_fields():
    clock = FakeClock(10.0)
    events = []
    timer = run(0.2, lambda e: events.append((e.current_expected, e.current_real, e.last_expected, e.last_real)),
                clock, n_max=5)
    assert timer.fired == 5
    assert [e[0] for e in events] == pytest.approx([10.2, 10.4, 10.6, 10.8, 11.0], abs=1e-9)
    assert [e[1] for e in events] == pytest.approx([10.2, 10.4, 10.6, 10.8, 11.0], abs=1e-9)
    assert events[0][2] is None and events[0][3] is None
    assert events[1][2] == pytest.approx(10.2, abs=1e-9) and events[1][3] == pytest.approx(10.2, abs=1e-9)
    # never waits longer than MAX_WAIT_S at a time (a shutdown is seen within it)
    assert max(clock.waits) <= ros_timer.MAX_WAIT_S + 1e-12


def test_time_jumping_back_to_near_zero_while_overdue_keeps_it_firing():
    # the case that kills rospy.Timer(reset=True) with "time values must be positive": time jumps
    # back to 0.001 s while the timer is late.  Here it fires on, a period after the new time.
    clock = FakeClock(30.0)
    fired_at = []

    def cb(event):
        fired_at.append(clock.t)
        if len(fired_at) == 2:
            clock.t = 0.001  # the jump, while the timer is overdue for nothing else
        if len(fired_at) == 3:
            clock.t = 0.0005  # and back again, before the next firing

    timer = run(0.2, cb, clock, n_max=6)
    assert timer.jumps == 2
    assert fired_at[:2] == pytest.approx([30.2, 30.4], abs=1e-9)
    assert fired_at[2] == pytest.approx(0.201, abs=1e-9)
    assert fired_at[3:] == pytest.approx([0.2005, 0.4005, 0.6005], abs=1e-9)


def test_after_a_jump_back_the_previous_firing_is_forgotten():
    clock = FakeClock(5.0)
    events = []

    def cb(event):
        events.append(event)
        if len(events) == 2:
            clock.t = 1.0

    run(0.5, cb, clock, n_max=4)
    assert events[2].last_expected is None and events[2].last_real is None and events[2].last_duration is None
    assert events[3].last_real == pytest.approx(1.5, abs=1e-9)


def test_a_jump_forwards_gives_one_firing_then_the_period_again():
    clock = FakeClock(0.0)
    fired_at = []

    def cb(event):
        fired_at.append(clock.t)
        if len(fired_at) == 1:
            clock.t = 100.0  # late by 500 periods: no burst of catch-up firings

    run(0.2, cb, clock, n_max=4)
    assert fired_at == pytest.approx([0.2, 100.0, 100.2, 100.4], abs=1e-9)


def test_a_failing_callback_is_logged_once_and_the_timer_goes_on(caplog):
    clock = FakeClock(0.0)
    calls = []
    holder = {}

    def cb(event):
        calls.append(clock.t)
        if len(calls) >= 4:
            holder["timer"].shutdown()
        raise ValueError("bad status")

    with caplog.at_level("ERROR", logger="rosout"):
        timer = JumpProofTimer(0.1, cb, clock=clock.clock(), start=False, name="status")
        holder["timer"] = timer
        timer.start()
        timer.join(30.0)
    assert not timer.is_alive()
    assert len(calls) == 4 and timer.errors == 4 and timer.fired == 4
    lines = [r.getMessage() for r in caplog.records]
    assert lines == ["status: callback failed (ValueError: bad status); the timer goes on"]


def test_shutdown_of_ros_ends_the_thread():
    clock = FakeClock(0.0)
    clock.shutdown = True
    timer = JumpProofTimer(0.1, lambda e: None, clock=clock.clock())
    timer.join(30.0)
    assert not timer.is_alive() and timer.fired == 0


def test_shutdown_before_the_first_firing_fires_nothing():
    clock = FakeClock(0.0)
    gate = threading.Event()

    def wait(s):
        gate.wait(30.0)
        clock.t += s

    timer = JumpProofTimer(0.1, lambda e: None, clock=(clock.now, wait, clock.is_shutdown))
    timer.shutdown()
    gate.set()
    timer.join(30.0)
    assert not timer.is_alive() and timer.fired == 0


@pytest.mark.parametrize("period", [0, -0.1, float("nan"), float("inf"), "fast"])
def test_bad_periods_are_refused(period):
    with pytest.raises((ValueError, TypeError), match="period|could not convert"):
        JumpProofTimer(period, lambda e: None, clock=FakeClock().clock(), start=False)


def test_a_callback_that_is_not_callable_is_refused():
    with pytest.raises(TypeError, match="callback must be callable"):
        JumpProofTimer(0.1, "publish", clock=FakeClock().clock(), start=False)


class _Duration:
    def __init__(self, s):
        self.s = s

    def to_sec(self):
        return self.s


class _OldTimer:
    def __init__(self, period):
        self._period = _Duration(period)
        self.stopped = False

    def shutdown(self):
        self.stopped = True


class _Server:
    def __init__(self, timer):
        self.status_timer = timer
        self.published = 0

    def publish_status_async(self, event):
        self.published += 1


def test_survive_time_jumps_replaces_the_status_timer(monkeypatch):
    made = {}

    class Recorder(JumpProofTimer):
        def __init__(self, period, callback, name="ros_timer", clock=None, start=True):
            made.update(period=period, callback=callback, name=name)
            super().__init__(period, callback, name=name, clock=FakeClock().clock(), start=False)

    monkeypatch.setattr(ros_timer, "JumpProofTimer", Recorder)
    old = _OldTimer(0.2)
    server = _Server(old)
    survive_time_jumps(server, name="error_recovery_status")
    assert old.stopped
    assert isinstance(server.status_timer, Recorder)
    assert made["period"] == 0.2 and made["name"] == "error_recovery_status"
    made["callback"](None)
    assert server.published == 1


def test_survive_time_jumps_leaves_a_server_without_status_timer_alone():
    # actionlib makes no status timer when actionlib_status_frequency <= 0 (or before start())
    server = _Server(None)
    survive_time_jumps(server)
    assert server.status_timer is None


def test_rounding_of_float_times_is_never_taken_for_a_jump():
    # 0.1 s periods summed over 1000 firings: the times do not add up exactly, and the timer must
    # neither see a jump in that nor spin without waiting
    clock = FakeClock(1234.5678)
    timer = run(0.1, lambda e: None, clock, n_max=1000)
    assert timer.fired == 1000 and timer.jumps == 0
    assert clock.t == pytest.approx(1234.5678 + 100.0, abs=1e-6)
    assert len(clock.waits) <= 2 * 1000


class GridClock:
    """/clock as rospy delivers it: time moves only when a message arrives (here: on each wait,
    one 10 ms message), and reads a hair below the grid (a float second from integer nanoseconds)."""

    def __init__(self):
        self.ticks = 0
        self.waits = 0

    def now(self):
        return self.ticks * 0.01 - 3e-10

    def wait(self, s):
        self.waits += 1
        self.ticks += 1

    def clock(self):
        return self.now, self.wait, lambda: False


def test_a_firing_a_hair_ahead_on_the_clock_grid_is_not_waited_for():
    # every 50 ms of simulated time is five /clock messages: five waits per firing, each firing on
    # its message (waiting for "the last 3e-10 s" would wait for the next message, 10 ms late)
    clock = GridClock()
    fired_at = []
    timer = run(0.05, lambda e: fired_at.append(clock.ticks), clock, n_max=20)
    assert timer.fired == 20
    assert fired_at == [5 * (k + 1) for k in range(20)]
    assert clock.waits == 100


class _Cond:
    def __init__(self):
        self.timeouts = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def wait(self, timeout):
        self.timeouts.append(timeout)


class _Rostime:
    def __init__(self, wallclock):
        self.wallclock = wallclock
        self.cond = _Cond()

    def is_wallclock(self):
        return self.wallclock

    def get_rostime_cond(self):
        return self.cond


def test_in_simulated_time_a_wait_is_for_the_next_clock_message_however_short(monkeypatch):
    # a wait of "1e-12 s of ROS time" used as a wall timeout returned at once: the timer spun
    # until the next /clock message, and for good once /clock stopped
    rostime = _Rostime(wallclock=False)
    _now, wait, _shutdown = ros_timer._rospy_clock(rostime)
    for s in (1e-12, 0.03, 5.0):
        wait(s)
    assert rostime.cond.timeouts == [ros_timer.MAX_WAIT_S] * 3


def test_on_the_wall_clock_a_wait_sleeps_the_time_left(monkeypatch):
    slept = []
    monkeypatch.setattr(ros_timer._time, "sleep", slept.append)
    rostime = _Rostime(wallclock=True)
    _now, wait, _shutdown = ros_timer._rospy_clock(rostime)
    wait(0.03)
    wait(-1e-9)
    assert slept == [0.03, 0.0] and rostime.cond.timeouts == []


def test_the_rospy_fault_this_module_works_around(monkeypatch):
    """rospy.Timer(reset=True)'s Rate.sleep dies of a jump back to near zero while overdue (if rospy
    is ever fixed, this fails: JumpProofTimer may then give way to rospy.Timer)."""
    import genpy
    import rospy
    from rospy import timer as rospy_timer

    times = iter([genpy.Time(30, 0), genpy.Time(30, 500_000_000), genpy.Time(0, 1_000_000)])
    last = [genpy.Time(30, 0)]

    def get_rostime():
        last[0] = next(times, last[0])
        return rospy.Time(last[0].secs, last[0].nsecs)

    monkeypatch.setattr(rospy.rostime, "get_rostime", get_rostime)
    monkeypatch.setattr(rospy.rostime, "is_wallclock", lambda: False)
    rate = rospy_timer.Rate(5.0, reset=True)  # last_time 30 s
    # 30.5 s: overdue by 0.3 s, so it sleeps -0.3 s from the time it reads next: 0.001 s
    with pytest.raises(TypeError, match="time values must be positive"):
        rate.sleep()


# -- the shared thread (every timer on rospy's clock) --------------------------------------------


def shared_on(clock, wallclock=False):
    return ros_timer.SharedTimers(clock.clock(), lambda: wallclock)


def test_timers_of_one_scheduler_fire_on_their_periods_from_one_thread():
    clock = FakeClock(100.0)
    shared = shared_on(clock)
    fired = {"a": [], "b": [], "c": []}
    threads = set()
    timers = {}

    def cb(name):
        def fire(event):
            threads.add(threading.current_thread().name)
            fired[name].append((round(clock.t, 9), round(event.current_expected, 9)))
            if len(fired["a"]) >= 10:  # the fake clock only moves while the scheduler waits
                for t in timers.values():
                    t.shutdown()
        return fire

    for name, period in (("a", 0.2), ("b", 0.5), ("c", 0.3)):
        timers[name] = JumpProofTimer(period, cb(name), name=name, shared=shared, start=False)
    for t in timers.values():
        t.start()
    for t in timers.values():
        t.join(30.0)
    assert not any(t.is_alive() for t in timers.values())
    assert threads == {"ros_timers"}, "the timers did not share one thread"
    assert shared.threads_started == 1 and not shared.is_running()
    assert [e for e, _ in fired["a"]] == pytest.approx([100.0 + 0.2 * k for k in range(1, 11)], abs=1e-9)
    # at 102.0 "a" fires first (added first) and shuts every timer down: "b" does not fire then
    assert [e for e, _ in fired["b"]] == pytest.approx([100.5, 101.0, 101.5], abs=1e-9)
    assert [e for e, _ in fired["c"]] == pytest.approx([100.0 + 0.3 * k for k in range(1, 7)], abs=1e-9)
    assert all(real == expected for name in fired for real, expected in fired[name])
    # one wait covers all timers: never longer than the earliest due time nor MAX_WAIT_S
    assert max(clock.waits) <= ros_timer.MAX_WAIT_S + 1e-12
    assert len(clock.waits) <= 2 * 20, "the scheduler woke more often than its timers needed"


def test_a_jump_back_restarts_every_shared_timer_and_a_failing_one_stops_none():
    clock = FakeClock(30.0)
    shared = shared_on(clock)
    got = {"ok": [], "bad": []}
    timers = {}

    def ok(event):
        got["ok"].append(round(clock.t, 9))
        if len(got["ok"]) == 2:
            clock.t = 0.001
        if len(got["ok"]) == 5:
            timers["ok"].shutdown()
            timers["bad"].shutdown()

    def bad(event):
        got["bad"].append(round(clock.t, 9))
        raise RuntimeError("status publisher closed")

    timers["ok"] = JumpProofTimer(0.2, ok, name="ok", shared=shared, start=False)
    timers["bad"] = JumpProofTimer(0.25, bad, name="bad", shared=shared, start=False)
    for t in timers.values():
        t.start()
    for t in timers.values():
        t.join(30.0)
    assert got["ok"] == pytest.approx([30.2, 30.4, 0.201, 0.401, 0.601], abs=1e-9)
    assert timers["ok"].jumps == 1 and timers["bad"].jumps == 1
    assert timers["bad"].errors == len(got["bad"]) >= 3
    # the failing timer kept its own period through the jump: 30.25, then 0.251, 0.501...
    assert got["bad"][0] == pytest.approx(30.25, abs=1e-9) and got["bad"][1] == pytest.approx(0.251, abs=1e-9)


def test_one_shut_down_timer_leaves_the_others_and_the_thread_ends_with_the_last():
    clock = FakeClock(0.0)
    shared = shared_on(clock)
    counts = {"short": 0, "long": 0}
    timers = {}

    def short(event):
        counts["short"] += 1
        if counts["short"] == 3:
            timers["short"].shutdown()

    def long(event):
        counts["long"] += 1
        if counts["long"] == 4:
            timers["long"].shutdown()

    timers["short"] = JumpProofTimer(0.1, short, shared=shared, start=False)
    timers["long"] = JumpProofTimer(0.5, long, shared=shared, start=False)
    timers["short"].start()
    timers["long"].start()
    timers["short"].join(30.0)
    assert not timers["short"].is_alive() and counts["short"] == 3
    timers["long"].join(30.0)
    assert counts == {"short": 3, "long": 4} and clock.t == pytest.approx(2.0, abs=1e-9)
    assert not shared.is_running() and shared.timers() == []
    # a timer added afterwards gets a new thread
    again = JumpProofTimer(0.1, lambda e: again.shutdown(), shared=shared)
    again.join(30.0)
    assert again.fired == 1 and shared.threads_started == 2


def test_rospy_shutting_down_ends_every_shared_timer():
    clock = FakeClock(0.0)
    shared = shared_on(clock)
    fired = []
    timers = []

    def cb(event):
        fired.append(clock.t)
        if len(fired) == 3:
            clock.shutdown = True

    timers = [JumpProofTimer(0.1, cb, shared=shared, start=False), JumpProofTimer(1.0, lambda e: None, shared=shared,
                                                                                   start=False)]
    for t in timers:
        t.start()
    for t in timers:
        t.join(30.0)
    assert not any(t.is_alive() for t in timers) and len(fired) == 3 and timers[1].fired == 0


def test_on_the_wall_clock_a_timer_added_is_not_kept_waiting_by_a_long_one(monkeypatch):
    # the scheduler sleeps until the earliest due time; a timer added during that sleep (due much
    # sooner) cuts it short instead of waiting for the long timer's firing
    import time

    monkeypatch.setattr(ros_timer, "MAX_WAIT_S", 1000.0)
    stop = threading.Event()
    shared = ros_timer.SharedTimers((time.monotonic, time.sleep, stop.is_set), lambda: True)
    slow = JumpProofTimer(600.0, lambda e: None, shared=shared)
    fast_fired = threading.Event()
    fast = JumpProofTimer(0.01, lambda e: fast_fired.set(), shared=shared)
    try:
        assert fast_fired.wait(60.0), "the new timer waited for the long one's firing"
    finally:
        slow.shutdown()
        fast.shutdown()
        stop.set()


def test_timers_without_a_clock_share_the_rospy_scheduler():
    a = JumpProofTimer(0.2, lambda e: None, start=False)
    b = JumpProofTimer(0.5, lambda e: None, start=False)
    assert a._shared is b._shared is ros_timer.SharedTimers.rospy()
    assert a._thread is None and b._thread is None


def test_a_timer_is_started_once():
    timer = JumpProofTimer(0.1, lambda e: None, clock=FakeClock().clock(), start=False)
    timer.shutdown()
    timer.start()
    timer.join(30.0)
    with pytest.raises(RuntimeError, match="already started"):
        timer.start()


def test_a_timer_made_by_a_callback_starts_from_the_time_it_was_made():
    # the callback moves the time on and makes a timer: polled in the same round with the round's
    # older time, the new timer took it for a jump back
    clock = FakeClock(0.0)
    shared = shared_on(clock)
    made = {}

    def first(event):
        clock.t += 0.05  # the callback took 50 ms
        made["b"] = JumpProofTimer(0.2, second, name="b", shared=shared)
        made["a"].shutdown()

    fired = []

    def second(event):
        fired.append(round(clock.t, 9))
        made["b"].shutdown()

    made["a"] = JumpProofTimer(0.1, first, name="a", shared=shared)
    made["a"].join(30.0)
    for _ in range(3000):
        if "b" in made and not made["b"].is_alive():
            break
        threading.Event().wait(0.01)
    assert made["b"].jumps == 0 and fired == pytest.approx([0.35], abs=1e-9)


def test_a_callback_raising_system_exit_stops_its_timer_only():
    clock = FakeClock(0.0)
    shared = shared_on(clock)
    count = {"ok": 0}
    timers = {}

    def ok(event):
        count["ok"] += 1
        if count["ok"] == 5:
            timers["ok"].shutdown()

    def leaves(event):
        raise SystemExit(3)

    timers["bad"] = JumpProofTimer(0.1, leaves, name="bad", shared=shared)
    timers["ok"] = JumpProofTimer(0.1, ok, name="ok", shared=shared)
    timers["ok"].join(30.0)
    timers["bad"].join(30.0)
    assert count["ok"] == 5 and timers["bad"].fired == 0
    assert not timers["bad"].is_alive() and not timers["ok"].is_alive()
    later = JumpProofTimer(0.1, lambda e: later.shutdown(), shared=shared)
    later.join(30.0)
    assert later.fired == 1


def test_a_failing_clock_ends_every_timer_visibly():
    clock = FakeClock(0.0)
    calls = [0]

    def now():
        calls[0] += 1
        if calls[0] > 3:
            raise RuntimeError("rospy time not initialised")
        return clock.t

    shared = ros_timer.SharedTimers((now, clock.wait, clock.is_shutdown), lambda: False)
    timers = [JumpProofTimer(0.1, lambda e: None, shared=shared) for _ in range(2)]
    for t in timers:
        t.join(30.0)
    assert not any(t.is_alive() for t in timers) and not shared.is_running()


def test_joining_from_a_timer_callback_is_refused():
    clock = FakeClock(0.0)
    shared = shared_on(clock)
    seen = []
    holder = {}

    def cb(event):
        try:
            holder["other"].join(1.0)
        except RuntimeError as exc:
            seen.append(str(exc))
        holder["me"].shutdown()
        holder["other"].shutdown()

    holder["other"] = JumpProofTimer(5.0, lambda e: None, name="other", shared=shared)
    holder["me"] = JumpProofTimer(0.1, cb, name="me", shared=shared)
    holder["me"].join(30.0)
    assert seen and "from a timer callback" in seen[0]


def test_a_clock_and_a_shared_scheduler_together_are_refused():
    with pytest.raises(ValueError, match="not both"):
        JumpProofTimer(0.1, lambda e: None, clock=FakeClock().clock(), shared=shared_on(FakeClock()), start=False)
