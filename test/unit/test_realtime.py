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


# -- cpu_affinity ---------------------------------------------------------------------------------


def test_cpu_affinity_auto_pins_in_simulated_time_only_and_where_there_is_a_choice():
    from franka_robot_controller_pi.robot.realtime import cpu_affinity_target

    assert cpu_affinity_target("auto", True, {0, 1}) == 1
    assert cpu_affinity_target("auto", True, {0, 2, 5}) == 5
    assert cpu_affinity_target("auto", False, {0, 1}) is None  # real time: the kernel's choice
    assert cpu_affinity_target("auto", True, {3}) is None  # one CPU: nothing to choose
    assert cpu_affinity_target("none", True, {0, 1}) is None
    assert cpu_affinity_target("0", True, {0, 1}) == 0
    assert cpu_affinity_target("1", False, {0, 1}) == 1  # a number holds in real time too
    with pytest.raises(ValueError, match="CPU 7 is not one this process may run on \\(0, 1\\)"):
        cpu_affinity_target("7", True, {0, 1})
    with pytest.raises(ValueError, match="auto, none or a CPU number"):
        cpu_affinity_target("fast", True, {0, 1})


PIN_CHILD = r"""
import json, os, threading
from franka_robot_controller_pi.robot.realtime import pin_threads
stop = threading.Event()
before = threading.Thread(target=stop.wait)
before.start()
# a thread that keeps starting threads while the pinning runs (rospy's servers start one per
# connection): none of them may escape
spawned = []
def spawner():
    while not stop.is_set() and len(spawned) < 300:
        t = threading.Thread(target=stop.wait); t.start(); spawned.append(t)
starter = threading.Thread(target=spawner); starter.start()
cpu = max(os.sched_getaffinity(0))
n = pin_threads(cpu)
after_masks = []
def later():
    after_masks.append(sorted(os.sched_getaffinity(0)))
    child = threading.Thread(target=lambda: after_masks.append(sorted(os.sched_getaffinity(0))))
    child.start(); child.join()
t = threading.Thread(target=later); t.start(); t.join()
masks = {tid: sorted(os.sched_getaffinity(int(tid))) for tid in os.listdir("/proc/self/task")}
stop.set(); before.join(); starter.join()
for t in spawned: t.join()
print(json.dumps({"cpu": cpu, "n": n, "masks": masks, "later": after_masks}))
"""


def test_pin_threads_puts_every_thread_and_later_ones_on_the_cpu():
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", PIN_CHILD], capture_output=True, text=True, timeout=120, check=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    cpu = got["cpu"]
    assert got["n"] >= 2  # this thread and the one started before
    assert all(mask == [cpu] for mask in got["masks"].values()), got["masks"]
    assert got["later"] == [[cpu], [cpu]]
