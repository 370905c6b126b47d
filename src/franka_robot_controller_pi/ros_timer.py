"""A periodic timer in ROS time that survives ROS time moving backwards (a ``/clock`` restarting).

rospy's own timers do not: ``rospy.Timer`` without ``reset`` dies of
ROSTimeMovedBackwardsException, and with ``reset=True`` it still dies, of ``TypeError: time values
must be positive``, when time jumps back to near zero while the timer is overdue (rospy's
``Rate.sleep`` adds its negative remaining time to the new, small ``rospy.Time``).  actionlib's
status timer is the first kind: after such a jump an action server stops publishing its status,
and clients think it is gone.

:class:`JumpProofTimer` works on float seconds (``rospy.get_time()``), so nothing it computes can
be an invalid ``rospy.Time``; when the time is behind the last firing it starts its period again
from the new time.  A callback that raises is logged (once a minute) and the timer goes on.
:func:`survive_time_jumps` puts one in place of an actionlib server's status timer.
"""

from __future__ import annotations

import logging
import math
import threading
import time as _time
from collections.abc import Callable
from typing import Optional

log = logging.getLogger("rosout")

#: Longest wait between two looks at the clock (wall seconds): how soon a shutdown is seen.
MAX_WAIT_S = 0.1
#: A failing callback is logged at most once per this many wall seconds.
ERROR_LOG_PERIOD_S = 60.0
#: A firing due less than this (s) from now is fired now: ROS time read from /clock is on a
#: nanosecond grid, the due times are float sums, and a wait for the last fraction of a
#: nanosecond would wait for the next /clock message instead.
DUE_SLACK_S = 1e-6


class TimerEvent:
    """What the callback gets (rospy.timer.TimerEvent's fields, as float seconds of ROS time;
    ``last_*`` are None at the first firing and after a jump back)."""

    __slots__ = ("last_expected", "last_real", "current_expected", "current_real", "last_duration")

    def __init__(self, last_expected, last_real, current_expected, current_real, last_duration):
        self.last_expected = last_expected
        self.last_real = last_real
        self.current_expected = current_expected
        self.current_real = current_real
        self.last_duration = last_duration


def _rospy_clock(rostime=None):
    """(now, wait, is_shutdown) of rospy.  ``wait(s)``: ``s`` seconds of ROS time still to go.  On
    the wall clock that is a sleep of ``s``; in simulated time ``s`` says nothing about wall time,
    so it waits for the next /clock message (rospy notifies its time condition on each), at most
    MAX_WAIT_S wall seconds, whatever ``s`` is.  (Using ``s`` as the wall timeout made a timer spin
    through near-zero waits until the next /clock, or for good when /clock stopped.)"""
    if rostime is None:
        from rospy import rostime
    import rospy

    cond = rostime.get_rostime_cond()

    def wait(s: float) -> None:
        if rostime.is_wallclock():
            _time.sleep(max(s, 0.0))
            return
        with cond:
            cond.wait(MAX_WAIT_S)

    return rospy.get_time, wait, rospy.is_shutdown


class JumpProofTimer:
    """Calls ``callback(event)`` every ``period`` seconds of ROS time.

    ``clock`` is ``(now, wait, is_shutdown)`` (tests give a fake one): the timer then runs in a
    daemon thread of its own.  Without it (rospy's clock), every such timer of the process is
    fired by one shared thread (:class:`SharedTimers`; ``shared`` gives another one): in
    simulated time a timer wakes at each /clock message, and franka_control's seven status
    timers, each in its own thread, cost seven thread switches per message for one firing among
    them every few.  A callback must therefore
    return promptly (a status publish does); a slow one delays the others, never drops them."""

    def __init__(self, period: float, callback: Callable, name: str = "ros_timer", clock=None, start: bool = True,
                 shared: Optional[SharedTimers] = None):
        period = float(period)
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"timer period must be a finite number of seconds > 0, got {period!r}")
        if not callable(callback):
            raise TypeError(f"timer callback must be callable, got {callback!r}")
        self.period = period
        self.name = name
        self._callback = callback
        if shared is not None and clock is not None:
            raise ValueError("a timer takes a clock (its own thread) or a shared scheduler (its clock), not both")
        if shared is None and clock is None:
            shared = SharedTimers.rospy()
        self._shared = shared
        self._now, self._wait, self._is_shutdown = shared.clock if shared is not None else clock
        self._stop = threading.Event()
        self._ended = threading.Event()
        self._started = False
        self.fired = 0
        self.jumps = 0
        self.errors = 0
        self._last_error_log = -math.inf
        self._errors_logged = 0
        # the state of the period (set when the timer starts)
        self._since = self._due = 0.0  # ROS time the current period began (start, firing, jump); next due
        self._last_fired: Optional[float] = None  # ROS time of the last firing
        self._last_expected: Optional[float] = None
        self._last_duration: Optional[float] = None
        self._thread = None if shared is not None else threading.Thread(target=self._run, name=name, daemon=True)
        if start:
            self.start()

    def start(self) -> None:
        if self._started:
            raise RuntimeError(f"timer {self.name!r} already started")
        self._started = True
        self._since = self._now()
        self._due = self._since + self.period
        if self._shared is not None:
            self._shared.add(self)
        else:
            self._thread.start()

    def shutdown(self) -> None:
        """Stop firing (rospy.Timer's name for it); returns at once."""
        self._stop.set()

    def join(self, timeout: Optional[float] = None) -> None:
        """Wait until the timer has stopped (after :meth:`shutdown` or rospy's).  Not from a timer
        callback of the same shared thread (it would wait for itself): RuntimeError."""
        if self._shared is not None and self._shared.in_thread():
            raise RuntimeError(f"cannot join timer {self.name!r} from a timer callback: the timers share its thread")
        if self._thread is not None:
            self._thread.join(timeout)
        elif self._started:
            self._ended.wait(timeout)

    def is_alive(self) -> bool:
        if self._thread is not None:
            return self._thread.is_alive()
        return self._started and not self._ended.is_set()

    def _stopped(self) -> bool:
        return self._stop.is_set() or self._is_shutdown()

    def _run(self) -> None:
        while not self._stopped():
            left = self._poll(self._now())
            if left is None:
                break
            if left > 0.0:
                self._wait(min(MAX_WAIT_S, left))
        self._ended.set()

    def _poll(self, now: float) -> Optional[float]:
        """At ROS time ``now``: restart the period after a jump back, or fire if due; the ROS time
        left to the next firing, 0 to look at the clock again at once (after a jump or a firing),
        None once stopped."""
        if now < self._since:
            # time moved backwards: start the period again from the new time
            self.jumps += 1
            self._since, self._due = now, now + self.period
            self._last_fired = self._last_expected = self._last_duration = None
            return 0.0
        if now < self._due - DUE_SLACK_S:
            return self._due - now
        if self._stopped():
            return None
        event = TimerEvent(self._last_expected, self._last_fired, self._due, now, self._last_duration)
        started = _time.monotonic()
        try:
            self._callback(event)
        except Exception as exc:  # noqa: BLE001 - a timer that dies silently is the fault fixed here
            self.errors += 1
            if started - self._last_error_log >= ERROR_LOG_PERIOD_S:
                more = self.errors - self._errors_logged - 1
                self._last_error_log, self._errors_logged = started, self.errors
                log.error("%s: callback failed (%s: %s)%s; the timer goes on", self.name,
                          type(exc).__name__, exc, f" ({more} more since the last report)" if more else "",
                          exc_info=self.errors == 1)
        self.fired += 1
        self._last_duration = _time.monotonic() - started
        self._last_expected, self._last_fired, self._since = self._due, now, now
        self._due += self.period
        if self._due <= now:  # late by more than a period (a jump forwards, a slow callback): no catching up
            self._due = now + self.period
        return 0.0  # the callback took time (or moved it): look at the clock again


class SharedTimers:
    """One thread that fires many :class:`JumpProofTimer`, in turn.

    Each look at the clock polls every live timer (:meth:`JumpProofTimer._poll`), then waits as
    one timer would: ``wait`` (for the next /clock message in simulated time), or on the wall
    clock (``is_wallclock()``) until the earliest due time, at most MAX_WAIT_S, cut short when a
    timer is added (``wake`` is called then: rospy's wakes the waiters of its time condition).
    The thread ends when no live timer is left (each timer ends when shut down or when
    ``is_shutdown()``), and starts again with the next timer."""

    _rospy: Optional[SharedTimers] = None
    _rospy_lock = threading.Lock()

    @classmethod
    def rospy(cls) -> SharedTimers:
        """The process's scheduler on rospy's clock."""
        with cls._rospy_lock:
            if cls._rospy is None:
                from rospy import rostime

                def wake() -> None:
                    if not rostime.is_wallclock():
                        cond = rostime.get_rostime_cond()
                        with cond:
                            cond.notify_all()

                cls._rospy = cls(_rospy_clock(rostime), rostime.is_wallclock, wake)
            return cls._rospy

    def __init__(self, clock, is_wallclock: Callable, wake: Callable = lambda: None, name: str = "ros_timers"):
        self.clock = clock
        self._now, self._wait, _ = clock
        self._is_wallclock = is_wallclock
        self._wake = wake
        self.name = name
        self._timers: list = []
        self._lock = threading.Lock()
        self._added = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self.threads_started = 0

    def add(self, timer: JumpProofTimer) -> None:
        with self._lock:
            self._timers.append(timer)
            self._added.set()
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
                self.threads_started += 1
                self._thread.start()
        self._wake()

    def timers(self) -> list:
        """The live timers."""
        with self._lock:
            return list(self._timers)

    def is_running(self) -> bool:
        with self._lock:
            return self._thread is not None

    def _run(self) -> None:
        try:
            self._rounds()
        except BaseException:  # noqa: BLE001 - the clock itself failed: end every timer, visibly
            log.exception("%s: the shared timer thread failed; its timers are stopped", self.name)
            with self._lock:
                for t in self._timers:
                    t._stop.set()
                    t._ended.set()
                self._timers = []
        finally:
            with self._lock:
                if self._thread is threading.current_thread():
                    self._thread = None  # (after a failure) the next add starts a new thread

    def _rounds(self) -> None:
        while True:
            with self._lock:
                self._added.clear()
                live = []
                for t in self._timers:
                    if t._stopped():
                        t._ended.set()
                    else:
                        live.append(t)
                self._timers = live
                if not live:
                    self._thread = None  # under the lock: an add() from now on starts a new thread
                    return
                live = list(live)  # a timer added during the round waits for the next one (a fresh now)
            now = self._now()
            left = MAX_WAIT_S
            for t in live:
                try:
                    more = t._poll(now)
                except BaseException as exc:  # noqa: BLE001 - SystemExit in a callback: that timer ends, not all
                    log.error("%s: callback raised %s: %s; this timer is stopped", t.name, type(exc).__name__, exc)
                    t.shutdown()
                    more = None
                left = min(left, 0.0 if more is None else more)  # None: stopped, dropped next round
            if left <= 0.0 or self._added.is_set():
                continue
            if self._is_wallclock():
                self._added.wait(left)
            else:
                self._wait(left)

    def in_thread(self) -> bool:
        """True when called from this scheduler's thread (a timer callback)."""
        with self._lock:
            return self._thread is threading.current_thread()


def survive_time_jumps(action_server, name: str = "action_status") -> None:
    """Replace an actionlib ``ActionServer``'s status timer (a rospy.Timer, which dies when ROS
    time moves backwards) by a :class:`JumpProofTimer` of the same period.  Call after
    ``start()``, which creates the timer (none when ``actionlib_status_frequency`` is 0 or less:
    then nothing is done); ``stop()`` still shuts it down."""
    old = getattr(action_server, "status_timer", None)
    if old is None:
        # not started yet, or status publishing is off (actionlib_status_frequency <= 0): no timer
        return
    old.shutdown()
    period = old._period.to_sec() if hasattr(old, "_period") else float(old.period)
    action_server.status_timer = JumpProofTimer(period, action_server.publish_status_async, name=name)
