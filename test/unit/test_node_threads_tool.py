"""tools/node_threads.py (where franka_control's CPU goes, per thread): its /proc and py-spy readers."""

import os
import sys
import threading

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "tools"))
import node_threads  # noqa: E402


def test_thread_cpu_lists_every_thread_with_its_time_and_switches():
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            sum(range(1000))

    worker = threading.Thread(target=spin)
    worker.start()
    try:
        before = node_threads.thread_cpu(os.getpid())
        for _ in range(200):
            sum(range(10000))
        after = node_threads.thread_cpu(os.getpid())
    finally:
        stop.set()
        worker.join()
    main = threading.get_native_id()
    assert main in before and main in after and worker.native_id in after
    assert after[main][0] >= before[main][0] >= 0.0
    assert after[main][1] >= before[main][1] >= 0


def test_busy_cores_counts_busy_and_total_jiffies():
    busy, total = node_threads.busy_cores()
    assert 0 <= busy <= total and total > 0


def test_loop_functions_reads_one_threads_stacks_of_a_py_spy_raw_record(tmp_path):
    raw = tmp_path / "rec.txt"
    raw.write_text(
        "thread (11): MainThread;main (a.py:1);cycle (a.py:5);step (b.py:9) 6\n"
        "thread (11): MainThread;main (a.py:1);cycle (a.py:6);read (b.py:3) 2\n"
        "thread (12): clock_relay;_run (c.py:4) 50\n"
        "thread (11): MainThread;main (a.py:2) 2\n"
    )
    n, selfs, totals = node_threads.loop_functions(str(raw), "MainThread", 10)
    assert n == 10
    assert selfs[0] == ("step (b.py:9)", 6)
    assert dict(selfs)["read (b.py:3)"] == 2 and dict(selfs)["main (a.py:2)"] == 2
    # total time by function, line numbers dropped: cycle appears at two lines
    assert dict(totals) == {"main (a.py)": 10, "cycle (a.py)": 8, "step (b.py)": 6, "read (b.py)": 2}
    assert node_threads.loop_functions(str(raw), "clock_relay", 10)[0] == 50
