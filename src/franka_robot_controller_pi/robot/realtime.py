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

#: ``~cpu_affinity``: auto (one CPU in simulated time), none, or a CPU number.
CPU_AFFINITY_AUTO, CPU_AFFINITY_NONE = "auto", "none"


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


# -- one CPU for the whole node (simulated time) ---------------------------------------------------
#
# In simulated time as fast as possible the loop never sleeps: the node is one core's Python,
# and every other thread (publishers, timers, rospy's connection writers, /clock) takes the
# interpreter lock from it now and then.  Spread over two CPUs each hand-over wakes a thread on
# the other CPU, which on a VM whose idle vCPUs halt is an inter-processor interrupt and a wake-up
# of tens of microseconds, both ways.  On one CPU a hand-over is an ordinary context switch.
# Measured with tools/node_threads.py (2026-12-25, 2-core VM, speed 0, cpu_affinity auto against
# none, alternating, 3 pairs): 11.77 / 9.51 / 11.74x against 6.30 / 6.63 / 8.79x (mean +52 %),
# CPU per simulated ms 84-104 against 120-164 us.  In real time the loop sleeps most of each
# millisecond and runs on SCHED_FIFO: the node is left to the kernel there (a CPU number puts it
# on one CPU anyway, every thread then real-time on it: see the warning in sim_node).  With the
# GUI, PyBullet's own threads are not measured on one CPU: auto leaves them alone too.  Every
# node on a host picks the same CPU (the highest): give others a number.


def choose_cpu(allowed=None) -> int:
    """The CPU for ``cpu_affinity`` auto: the highest-numbered one this process may run on (CPU 0
    tends to take more of the machine's interrupts)."""
    allowed = sorted(os.sched_getaffinity(0) if allowed is None else allowed)
    if not allowed:
        raise OSError("no CPU allowed for this process")
    return allowed[-1]


def cpu_affinity_target(setting: str, sim_time: bool, allowed=None):
    """The CPU to pin the node to for ``~cpu_affinity`` = ``setting`` (None: leave it to the kernel);
    ``sim_time``: whether auto pins (the node passes simulated time without the GUI).  Raises
    ValueError for a setting that is not auto, none or a CPU this process may use."""
    allowed = set(os.sched_getaffinity(0) if allowed is None else allowed)
    text = str(setting).strip().lower()
    if text == CPU_AFFINITY_NONE:
        return None
    if text == CPU_AFFINITY_AUTO:
        return choose_cpu(allowed) if sim_time and len(allowed) > 1 else None
    try:
        cpu = int(text)
    except ValueError:
        raise ValueError(f"parameter ~cpu_affinity must be auto, none or a CPU number, got {setting!r}") from None
    if cpu not in allowed:
        raise ValueError(f"parameter ~cpu_affinity: CPU {cpu} is not one this process may run on "
                         f"({', '.join(str(c) for c in sorted(allowed))})")
    return cpu


def pin_threads(cpu: int, rounds: int = 10) -> int:
    """Every thread of this process on ``cpu`` (threads started later inherit it from the thread
    that starts them); returns how many threads are on it.  A thread that was not pinned yet may
    start one meanwhile (rospy's servers start a thread per connection), so the threads are
    listed again until one pass finds them all on ``cpu`` (at most ``rounds`` passes).  Raises
    OSError if the calling thread may not be pinned."""
    os.sched_setaffinity(0, {cpu})
    want = {cpu}
    for _ in range(rounds):
        moved = 0
        tids = _threads()
        for tid in tids:
            try:
                if os.sched_getaffinity(tid) != want:
                    os.sched_setaffinity(tid, want)
                    moved += 1
            except ProcessLookupError:  # the thread ended meanwhile
                pass
        if moved == 0:
            return len(tids)
    return len(_threads())
