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
    """Calls ``callback(event)`` every ``period`` seconds of ROS time, from a daemon thread.

    ``clock`` is ``(now, wait, is_shutdown)`` (tests give a fake one); by default rospy's."""

    def __init__(self, period: float, callback: Callable, name: str = "ros_timer", clock=None, start: bool = True):
        period = float(period)
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"timer period must be a finite number of seconds > 0, got {period!r}")
        if not callable(callback):
            raise TypeError(f"timer callback must be callable, got {callback!r}")
        self.period = period
        self._callback = callback
        self._now, self._wait, self._is_shutdown = clock if clock is not None else _rospy_clock()
        self._stop = threading.Event()
        self.fired = 0
        self.jumps = 0
        self.errors = 0
        self._last_error_log = -math.inf
        self._errors_logged = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        if start:
            self._thread.start()

    def start(self) -> None:
        self._thread.start()

    def shutdown(self) -> None:
        """Stop firing (rospy.Timer's name for it); returns at once."""
        self._stop.set()

    def join(self, timeout: Optional[float] = None) -> None:
        self._thread.join(timeout)

    def is_alive(self) -> bool:
        return self._thread.is_alive()

    def _stopped(self) -> bool:
        return self._stop.is_set() or self._is_shutdown()

    def _run(self) -> None:
        since = self._now()  # ROS time seen when the current period began (start, firing, jump)
        due = since + self.period
        last_fired: Optional[float] = None  # ROS time of the last firing
        last_expected = last_duration = None
        while not self._stopped():
            now = self._now()
            if now < since:
                # time moved backwards: start the period again from the new time
                self.jumps += 1
                since, due = now, now + self.period
                last_fired = last_expected = last_duration = None
                continue
            if now < due - DUE_SLACK_S:
                self._wait(min(MAX_WAIT_S, due - now))
                continue
            if self._stopped():
                break
            event = TimerEvent(last_expected, last_fired, due, now, last_duration)
            started = _time.monotonic()
            try:
                self._callback(event)
            except Exception as exc:  # noqa: BLE001 - a timer that dies silently is the fault fixed here
                self.errors += 1
                if started - self._last_error_log >= ERROR_LOG_PERIOD_S:
                    more = self.errors - self._errors_logged - 1
                    self._last_error_log, self._errors_logged = started, self.errors
                    log.error("%s: callback failed (%s: %s)%s; the timer goes on", self._thread.name,
                              type(exc).__name__, exc, f" ({more} more since the last report)" if more else "",
                              exc_info=self.errors == 1)
            self.fired += 1
            last_duration = _time.monotonic() - started
            last_expected, last_fired, since = due, now, now
            due += self.period
            if due <= now:  # late by more than a period (a jump forwards, a slow callback): no catching up
                due = now + self.period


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
