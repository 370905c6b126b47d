#!/usr/bin/env python
"""Where the franka_control node's CPU goes, per thread, per simulated millisecond.

Starts ``joint_position_controller.launch`` in simulated time as fast as possible (as
``make bench`` does: speed:=0, /clock, the state controller at 30 Hz, the trapezoid moving 7
joints), then reads each thread's CPU time (utime + stime from /proc/<pid>/task/<tid>/stat)
twice, ``--seconds`` apart, and divides by the simulated time that passed (from /clock).
Thread names come from ``py-spy dump`` (``pip install py-spy`` into the venv; without it the
threads are listed by id only).  With ``--record FILE``, py-spy also samples the node's Python
stacks for the same window (``--format raw``: one line per stack, with its count), and
``--top N`` prints the functions where the loop thread (or ``--thread NAME``) spends its time.

    ./env.sh python tools/node_threads.py [--seconds 10] [--args scene:= cpu_affinity:=none ...] [--record out.txt]

This VM's speed swings by more than many changes are worth: compare A and B in pairs run
back to back, not against figures of another hour.
"""
from __future__ import annotations

import argparse
import collections
import os
import re
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))

from franka_robot_controller_pi.evaluation.bench import JOINT_NAMES, _joint_state, _node_pid  # noqa: E402
from franka_robot_controller_pi.evaluation.demo import RosSession  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")


def thread_cpu(pid: int) -> dict:
    """CPU seconds and context switches (voluntary + involuntary) of every thread of ``pid``:
    {tid: (seconds, switches)}."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{pid}/task/{tid}/status") as fh:
                switches = sum(int(line.split()[1]) for line in fh if "ctxt_switches:" in line)
        except OSError:
            continue  # the thread ended
        out[int(tid)] = ((int(fields[11]) + int(fields[12])) / TICK, switches)
    return out


def busy_cores() -> tuple:
    """(busy, total) jiffies of all CPUs from /proc/stat (busy: not idle nor iowait)."""
    with open("/proc/stat") as fh:
        v = [int(x) for x in fh.readline().split()[1:]]
    return sum(v) - v[3] - v[4], sum(v)


def process_cpu() -> dict:
    """{(pid, name): CPU seconds} of every process."""
    out = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/stat") as fh:
                text = fh.read()
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                cmd = fh.read().split(b"\0")
        except OSError:
            continue
        fields = text.rsplit(")", 1)[1].split()
        name = (" ".join(os.path.basename(c.decode(errors="replace")) for c in cmd[:3] if c)
                or text.split("(")[1].split(")")[0])
        out[(int(pid), name[:70])] = (int(fields[11]) + int(fields[12])) / TICK
    return out


def bare_step_us() -> float:
    """Median wall time of a bare engine step (PyBullet stepping the Panda under torque control and
    reading its joints), in a child process as ``make bench`` measures it."""
    code = ("import json; from franka_robot_controller_pi.evaluation.bench import bench_bare_engine as b; "
            "print(json.dumps(b(5000)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True,
                         env=dict(os.environ, PYTHONPATH=os.path.join(ROOT, "src") + os.pathsep
                                  + os.environ.get("PYTHONPATH", "")))
    import json

    return float(json.loads(out.stdout.strip().splitlines()[-1])["median"])


def thread_names(pid: int) -> dict:
    """{tid: Python thread name} from py-spy dump; {} without py-spy."""
    spy = shutil.which("py-spy")
    if spy is None:
        return {}
    text = subprocess.run([spy, "dump", "--pid", str(pid)], capture_output=True, text=True, timeout=60).stdout
    names = {}
    for m in re.finditer(r'^Thread (0x[0-9A-Fa-f]+|\d+) \([^)]*\): "([^"]*)"', text, re.M):
        names[m.group(1)] = m.group(2)
    # py-spy prints the native id with --native only on some builds; map by order of python ids
    return names


def loop_functions(raw_file: str, thread: str, top: int) -> tuple:
    """One thread's functions in a py-spy raw record (``--threads``): the number of samples, the
    most frequent innermost lines (self time) and functions on the stack (total time)."""
    self_t, total = collections.Counter(), collections.Counter()
    n = 0
    with open(raw_file) as fh:
        for line in fh:
            stack, _, count = line.rstrip("\n").rpartition(" ")
            frames = stack.split(";")
            if not frames[0].startswith("thread (") or frames[0].split(": ", 1)[-1] != thread or len(frames) < 2:
                continue
            c = int(count)
            n += c
            self_t[frames[-1]] += c
            for f in {re.sub(r":\d+\)$", ")", f) for f in frames[1:]}:
                total[f] += c
    return n, self_t.most_common(top), total.most_common(top)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--args", nargs="*", default=[], help="extra launch arguments (name:=value)")
    ap.add_argument("--rest", action="store_true", help="leave the arm at rest (no trapezoid goal)")
    ap.add_argument("--record", help="py-spy raw stacks of the window into this file")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--thread", default="MainThread", help="the thread whose functions --record prints")
    args = ap.parse_args(argv)

    import rospy
    from rosgraph_msgs.msg import Clock

    log = os.path.join(ROOT, ".ws", "node_threads_roslaunch.log")
    os.makedirs(os.path.dirname(log), exist_ok=True)
    with RosSession("joint_position_controller.launch", ["sim_time:=true", "speed:=0", *args.args], log) as session:
        problem = session.bring_up("node_threads")
        if problem:
            print(f"node_threads: {problem}; see {log}", file=sys.stderr)
            return 1
        pub = rospy.Publisher("/franka_robot/teleop_cmd", _joint_state([], [], []).__class__, queue_size=1, latch=True)
        if not args.rest:
            pub.publish(_joint_state(JOINT_NAMES, [1.5, 0.5, 1.5, -0.5, 1.5, 3.0, 1.5], [0.1] * 7))
        pid = _node_pid("/franka_control")
        time.sleep(2.0)
        names = thread_names(pid)
        spy = None
        if args.record and shutil.which("py-spy"):
            spy = subprocess.Popen(["py-spy", "record", "--pid", str(pid), "--format", "raw", "--threads", "--idle",
                                    "--nonblocking", "--rate", "250", "-d", str(int(args.seconds)), "-o", args.record],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        c0 = rospy.wait_for_message("/clock", Clock, timeout=30.0).clock.to_sec()
        cpu0, procs0, busy0, w0 = thread_cpu(pid), process_cpu(), busy_cores(), time.perf_counter()
        time.sleep(args.seconds)
        c1 = rospy.wait_for_message("/clock", Clock, timeout=30.0).clock.to_sec()
        cpu1, procs1, busy1, w1 = thread_cpu(pid), process_cpu(), busy_cores(), time.perf_counter()
        if spy is not None:
            spy.wait(timeout=120)
        rospy.signal_shutdown("done")
    bare = bare_step_us()
    sim_ms = (c1 - c0) * 1e3
    print(f"speed {(c1 - c0) / (w1 - w0):.2f}x  ({c1 - c0:.2f} s simulated in {w1 - w0:.2f} s wall); bare engine step "
          f"{bare:.1f} us (median, after the run): wall per simulated ms {(w1 - w0) / sim_ms * 1e6 / bare:.2f} steps, "
          f"the node's CPU {sum(cpu1[t][0] - cpu0.get(t, (0.0, 0))[0] for t in cpu1) / sim_ms * 1e6 / bare:.2f} steps")
    rows = sorted(((cpu1[t][0] - cpu0.get(t, (0.0, 0))[0], cpu1[t][1] - cpu0.get(t, (0.0, 0))[1], t) for t in cpu1),
                  reverse=True)
    total = sum(d for d, _, _ in rows)
    switches = sum(n for _, n, _ in rows)
    print(f"CPU per simulated ms, all threads: {total / sim_ms * 1e6:.1f} us; context switches per simulated ms: "
          f"{switches / sim_ms:.2f}")
    for d, n, tid in rows:
        if d <= 0 and n <= 0:
            continue
        print(f"  {d / sim_ms * 1e6:7.1f} us  {n / sim_ms:6.2f} switches  tid {tid}  {names.get(str(tid), '')}")
    ncpu = os.cpu_count() or 1
    print(f"machine: {ncpu * (busy1[0] - busy0[0]) / max(busy1[1] - busy0[1], 1):.2f} of {ncpu} cores busy; "
          f"processes over 1 % of a core:")
    for key, c in sorted(procs1.items(), key=lambda kv: -(kv[1] - procs0.get(kv[0], kv[1]))):
        d = (c - procs0.get(key, c)) / (w1 - w0)
        if d > 0.01:
            print(f"  {100 * d:5.1f} %  {key[0]}  {key[1]}")
    if names:
        print("threads (py-spy):", ", ".join(f"{k}={v}" for k, v in names.items()))
    if args.record and os.path.exists(args.record):
        n, selfs, totals = loop_functions(args.record, args.thread, args.top)
        print(f"\nthread {args.thread}: {n} samples; self time:")
        for f, c in selfs:
            print(f"  {100 * c / max(n, 1):5.1f} %  {f}")
        print("total time:")
        for f, c in totals:
            print(f"  {100 * c / max(n, 1):5.1f} %  {f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
