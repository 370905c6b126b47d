"""realtime_config: enforce puts the loop thread on SCHED_FIFO at the top priority and every other
thread of the process at the lowest real-time priority (the interpreter lock is shared)."""

import os
import threading

import pytest

from franka_robot_controller_pi.robot.realtime import demote_others, scheduling, set_realtime


def permitted() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except (OSError, AttributeError):
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


def run_in_thread(fn):
    """Run ``fn`` in a fresh thread (so the test process keeps ordinary scheduling)."""
    box = {}

    def body():
        try:
            box["value"] = fn()
        except Exception as exc:  # noqa: BLE001 - handed to the test
            box["error"] = exc

    t = threading.Thread(target=body)
    t.start()
    t.join(30.0)
    if "error" in box:
        raise box["error"]
    return box.get("value")


def test_not_permitted_is_an_error():
    """Without the privilege (needs root or an rtprio limit) set_realtime raises: the node then
    refuses to start with realtime_config: enforce, as libfranka does."""
    if permitted():
        return test_loop_thread_on_top_others_lowest()
    with pytest.raises(OSError):
        run_in_thread(set_realtime)


def test_loop_thread_on_top_others_lowest():
    if not permitted():
        return test_not_permitted_is_an_error()
    stop = threading.Event()
    helper = threading.Thread(target=stop.wait, daemon=True)
    helper.start()
    main_tid = threading.get_native_id()
    try:
        def body():
            set_realtime()
            started = {}
            t = threading.Thread(target=lambda: started.setdefault("sched", scheduling()))
            t.start()  # inherits the loop's priority...
            t.join()
            loop = scheduling()
            demote_others(threading.get_native_id())  # ...until the watch thread demotes it
            return loop, started["sched"], scheduling(helper.native_id), scheduling(main_tid)

        loop, inherited, other, main = run_in_thread(body)
        top = os.sched_get_priority_max(os.SCHED_FIFO)
        low = os.sched_get_priority_min(os.SCHED_FIFO)
        assert loop == ("SCHED_FIFO", top) and inherited == ("SCHED_FIFO", top)
        assert other == ("SCHED_FIFO", low) and main == ("SCHED_FIFO", low)
    finally:
        stop.set()
        for tid in [int(t) for t in os.listdir("/proc/self/task")]:
            try:
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass
    assert scheduling() == ("SCHED_OTHER", 0)


def test_who_asks_for_real_time_scheduling():
    """enforce always; auto in real time only (a simulated-time loop never sleeps: on SCHED_FIFO the
    kernel would throttle it and it would starve the machine); ignore never."""
    from franka_robot_controller_pi.robot.realtime import wants_realtime

    assert wants_realtime("enforce", sim_time=False) and wants_realtime("enforce", sim_time=True)
    assert wants_realtime("auto", sim_time=False) and not wants_realtime("auto", sim_time=True)
    assert not wants_realtime("ignore", sim_time=False) and not wants_realtime("ignore", sim_time=True)
    with pytest.raises(ValueError, match="auto, enforce, ignore"):
        wants_realtime("always", sim_time=False)


def test_lock_memory_locks_or_says_why():
    """mlockall(MCL_CURRENT): as root the process's pages are then locked (VmLck in /proc); without
    the privilege or the memlock limit it raises OSError naming mlockall."""
    from franka_robot_controller_pi.robot.realtime import lock_memory

    def locked_kb() -> int:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmLck:"):
                    return int(line.split()[1])
        return 0

    import ctypes
    import ctypes.util

    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    try:
        lock_memory()
    except OSError as exc:
        assert "mlockall" in str(exc)
        assert os.geteuid() != 0  # root (CAP_IPC_LOCK) may always lock: only an unprivileged run gets here
        return
    try:
        assert locked_kb() > 10_000  # the interpreter, numpy, pybullet: tens of MB
    finally:
        libc.munlockall()
    assert locked_kb() == 0
