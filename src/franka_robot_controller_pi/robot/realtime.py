"""``realtime_config``: the loop thread on real-time scheduling, as libfranka does.

libfranka (``franka::Robot(ip, RealtimeConfig::kEnforce)``, franka_control's ``realtime_config``)
runs its control thread with SCHED_FIFO at the highest priority and fails if it may not.  Here the
1 kHz loop shares the Python interpreter lock with the node's other threads (ROS callbacks,
publishers), so a thread holding that lock while the scheduler keeps it off the CPU delays the
loop just as much: every other thread of the process gets the lowest real-time priority, above
ordinary processes and below the loop.  Linux only; needs CAP_SYS_NICE (root) or an rtprio limit.

``enforce`` refuses to run without it (libfranka's kEnforce); ``ignore`` never asks for it;
``auto`` (the default) asks for it in real time (not in simulated time, where the loop never
sleeps and a real-time thread that never sleeps would be throttled by the kernel and starve the
machine) and falls back to ordinary scheduling with one warning where it is not permitted.  With
real-time scheduling the memory mapped so far is locked too (:func:`lock_memory`), so no page of
the loop's is swapped out.
"""

from __future__ import annotations

import os
import threading

REALTIME_CONFIGS = ("auto", "enforce", "ignore")


def wants_realtime(realtime_config: str, sim_time: bool) -> bool:
    """Whether the loop asks for real-time scheduling (see the module docstring)."""
    if realtime_config not in REALTIME_CONFIGS:
        raise ValueError(f"realtime_config must be one of {', '.join(REALTIME_CONFIGS)}, got {realtime_config!r}")
    return realtime_config == "enforce" or (realtime_config == "auto" and not sim_time)


def lock_memory() -> None:
    """mlockall(MCL_CURRENT): keep every page mapped now in RAM.  Raises OSError if refused.
    (MCL_FUTURE is left out: it would lock each new thread's whole 8 MB stack as well.)"""
    import ctypes
    import ctypes.util

    MCL_CURRENT = 1
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    if libc.mlockall(MCL_CURRENT) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"mlockall: {os.strerror(err)}")


def _threads() -> list:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return []


def set_realtime(loop_tid: int | None = None) -> None:
    """SCHED_FIFO for the whole process: ``loop_tid`` (default: the calling thread) at the
    highest priority, every other thread at the lowest.  Raises OSError if not permitted."""
    if not hasattr(os, "sched_setscheduler"):
        raise OSError("real-time scheduling is not available on this system")
    hi = os.sched_get_priority_max(os.SCHED_FIFO)
    lo = os.sched_get_priority_min(os.SCHED_FIFO)
    loop_tid = threading.get_native_id() if loop_tid is None else loop_tid
    os.sched_setscheduler(loop_tid, os.SCHED_FIFO, os.sched_param(hi))
    demote_others(loop_tid, lo)


def demote_others(loop_tid: int, priority: int | None = None) -> None:
    """Every thread but the loop's to the lowest real-time priority (threads the loop thread
    started since inherited its priority)."""
    lo = os.sched_get_priority_min(os.SCHED_FIFO) if priority is None else priority
    for tid in _threads():
        if tid == loop_tid:
            continue
        try:
            if os.sched_getscheduler(tid) != os.SCHED_FIFO or os.sched_getparam(tid).sched_priority != lo:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(lo))
        except OSError:  # the thread ended meanwhile
            pass


def scheduling(tid: int | None = None) -> tuple:
    """(policy name, priority) of a thread of this process."""
    tid = threading.get_native_id() if tid is None else tid
    policy = os.sched_getscheduler(tid)
    names = {os.SCHED_OTHER: "SCHED_OTHER", os.SCHED_FIFO: "SCHED_FIFO", os.SCHED_RR: "SCHED_RR"}
    return names.get(policy, str(policy)), os.sched_getparam(tid).sched_priority
