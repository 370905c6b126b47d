"""Flood benchmark (part of ``make bench``): command topic floods against the real-time loop.

Starts ``joint_position_controller.launch`` in strict real time (``sim_time:=false realtime:=strict``) on a private ROS
master, starts a slow motion of panda_joint1 with the trapezoid controller, and measures the
loop's periods (from ``/franka_control/loop_stats``) with no flood, then with ``--publishers``
processes each publishing sensor_msgs/JointState at ``--rate`` Hz on
``/franka_robot/teleop_cmd`` for ``--seconds``: first invalid goals (NaN, all rejected), then
valid ones (the motion's own goal again, each accepted and replanned).  Reports the period
percentiles of each phase, late cycles, lost packets, reflexes, how many messages were sent and
rejected, and how many log lines the rejections cost.  Before each phase the motion must be
running (:class:`MotionKeeper`): after a reflex the benchmark runs error recovery and sends the
goal again, and a phase whose motion cannot be restarted is reported as not measured; the
report lists the controllers that ran during each phase.  Written to ``--out``
(docs/FLOOD.md).  A measurement on a shared machine, not a test.

``--publish KIND`` runs one flooding publisher (the benchmark starts them as child processes).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time

from ..paths import SOURCE_ROOT
from ..robot.loop_stats import decode, hist_percentile, merge_hist

TOPIC = "/franka_robot/teleop_cmd"
STATS = "/franka_control/loop_stats"
GOAL, SPEED = 1.2, 0.005  # panda_joint1: 240 s of cruise, longer than every phase together
#: The controller whose motion the floods run against; a phase without it measures nothing.
MOTION = "joint_position_controller_pi"
#: Seconds after (re)starting the motion before measuring: through the acceleration phase.
SETTLE = 3.0


class MotionKeeper:
    """Before each phase: the motion must be running, or the phase measures nothing (a reflex
    in the previous phase stops the controller, and its NaN goals are then not even rejected).

    ``running()`` lists the running controllers (a loop_stats summary taken now),
    ``recover()`` runs franka_control's error recovery (which clears a reflex and restarts the
    controllers it stopped) and returns (ok, message), ``start()`` starts :data:`MOTION`
    (returns ok), ``send_goal()`` sends the motion's goal, ``wait(s)`` lets ``s`` s pass.
    :meth:`ensure` returns (running, what was done) for the report."""

    def __init__(self, running, recover, start, send_goal, wait, motion: str = MOTION, settle: float = SETTLE):
        self.running, self.recover, self.start = running, recover, start
        self.send_goal, self.wait = send_goal, wait
        self.motion, self.settle = motion, settle

    def ensure(self) -> tuple:
        if self.motion in self.running():
            return True, "running"
        ok, message = self.recover()
        done = [f"error recovery: {message}" if ok else f"error recovery failed: {message}"]
        if self.motion not in self.running():
            started = self.start()
            done.append(f"started {self.motion}" if started else f"starting {self.motion} failed")
        self.send_goal()
        self.wait(self.settle)
        if self.motion in self.running():
            return True, "restarted (" + "; ".join(done) + ")"
        return False, f"{self.motion} not running after " + "; ".join(done)


def phase_controllers(summaries: list, motion: str = MOTION) -> dict:
    """Which controllers ran during a phase, from its loop_stats summaries (each lists those
    running when it was taken): ``always`` (in every summary), ``sometimes`` (in some),
    ``motion_ran`` (the motion was running when the phase began: the phase measured something),
    ``motion_stopped_after`` (s into the phase when a summary first missed it, or None) and a
    one-line ``text`` for the report."""
    sets = [set(s.get("running", [])) for s in summaries]
    if not sets:
        return {"always": [], "sometimes": [], "motion_ran": False, "motion_stopped_after": None,
                "text": "unknown (no loop statistics)"}
    always = set.intersection(*sets)
    sometimes = set.union(*sets) - always
    t0 = summaries[0].get("time", 0.0)
    stopped = next((s.get("time", 0.0) - t0 for s, r in zip(summaries, sets) if motion not in r), None)
    ran = motion in sets[0]
    parts = sorted(always) + [f"{name} (part of the phase)" for name in sorted(sometimes)]
    text = ", ".join(parts) or "none"
    if not ran:
        text += f"; {motion} NOT running: phase not measured"
    elif stopped is not None:
        text += f"; {motion} stopped about {stopped:.0f} s into the phase"
    return {"always": sorted(always), "sometimes": sorted(sometimes), "motion_ran": ran,
            "motion_stopped_after": stopped, "text": text}


def publish(kind: str, rate: float, seconds: float, goal: float = GOAL, speed: float = SPEED) -> int:
    """One flooding publisher (valid: ``goal`` at ``speed`` for panda_joint1); prints how many
    messages it sent."""
    import rospy
    from sensor_msgs.msg import JointState

    rospy.init_node("flood", anonymous=True, disable_signals=True)
    pub = rospy.Publisher(TOPIC, JointState, queue_size=1000)
    end = time.monotonic() + 20.0
    while pub.get_num_connections() == 0 and time.monotonic() < end:
        time.sleep(0.05)
    position = math.nan if kind == "invalid" else goal
    msg = JointState(name=["panda_joint1"], position=[position], velocity=[speed])
    n, t0 = 0, time.perf_counter()
    nxt = t0
    while time.perf_counter() - t0 < seconds:
        pub.publish(msg)
        n += 1
        nxt += 1.0 / rate
        remaining = nxt - time.perf_counter()
        if remaining > 0:
            time.sleep(remaining)
    print(f"sent {n} in {time.perf_counter() - t0:.2f} s", flush=True)
    return 0


class Collector:
    """loop_stats summaries and franka_control's rosout lines, by phase."""

    def __init__(self):
        import rospy
        from rosgraph_msgs.msg import Log
        from std_msgs.msg import String

        self._lock = threading.Lock()
        self.phase = None
        self.stats: dict = {}
        self.logs: dict = {}
        self.last = None
        rospy.Subscriber(STATS, String, self._on_stats, queue_size=10)
        rospy.Subscriber("/rosout_agg", Log, self._on_log, queue_size=1000)

    def _on_stats(self, msg) -> None:
        data = decode(msg.data)
        with self._lock:
            self.last = data
            if self.phase is not None:
                self.stats.setdefault(self.phase, []).append(data)

    def _on_log(self, msg) -> None:
        if msg.name != "/franka_control":
            return
        with self._lock:
            if self.phase is not None:
                self.logs.setdefault(self.phase, []).append(msg.msg)

    def fresh(self, timeout: float = 5.0) -> dict:
        """The first summary that arrives from now on ({} on timeout)."""
        with self._lock:
            before = self.last
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if self.last is not before and self.last is not None:
                    return self.last
            time.sleep(0.05)
        return {}

    def run_phase(self, name: str, seconds: float, during=None) -> None:
        with self._lock:
            self.phase = name
        if during is not None:
            during()
        else:
            time.sleep(seconds)
        with self._lock:
            self.phase = None

    def figures(self, name: str) -> dict:
        with self._lock:
            summaries = list(self.stats.get(name, []))
            logs = list(self.logs.get(name, []))
        # the first summary of a phase covers cycles from before it
        used = summaries[1:] if len(summaries) > 2 else summaries
        hist = merge_hist(used)
        first, last = (used[0], used[-1]) if used else ({}, {})
        return {
            "cycles": int(hist.sum()),
            "p50": hist_percentile(hist, 50),
            "p99": hist_percentile(hist, 99),
            "max": max((s.get("window_period_ms", {}).get("max", 0.0) for s in used), default=float("nan")),
            "late": sum(s.get("window_late_cycles", 0) for s in used),
            "lost": sum(s.get("window_lost_packets", 0) for s in used),
            "reflexes": last.get("reflexes", 0) - first.get("reflexes", 0),
            "reflexes_total": last.get("reflexes", 0),
            "rejected": last.get("rejected_commands", 0) - first.get("rejected_commands", 0),
            "running": last.get("running", []),
            "controllers": phase_controllers(summaries),
            "log_lines": len(logs),
            "reject_log_lines": sum("rejected" in m for m in logs),
            "reflex_lines": [m for m in logs if "reflex" in m][:3],
            "rss_mb": last.get("rss_kb", 0) / 1024.0,
            "cpu": ((last.get("cpu_s", 0.0) - first.get("cpu_s", 0.0)) / max(last.get("time", 0) - first.get("time", 0),
                                                                            1e-9)) if used else float("nan"),
        }


def flood(kind: str, publishers: int, rate: float, seconds: float, env: dict) -> list:
    cmd = [sys.executable, "-m", "franka_robot_controller_pi.evaluation.flood", "--publish", kind,
           "--rate", str(rate), "--seconds", str(seconds)]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for _ in range(publishers)]
    out = []
    for p in procs:
        text, _ = p.communicate(timeout=seconds + 120)
        out.append(next((ln for ln in text.splitlines() if ln.startswith("sent ")), f"exit {p.returncode}"))
    return out


def measure(args, realtime_config: str = "ignore") -> dict:
    import rospy
    from sensor_msgs.msg import JointState

    from .demo import RosSession, wait_for_controller

    log = os.path.join(SOURCE_ROOT, ".ws", "flood_roslaunch.log")
    res: dict = {"phases": {}, "sent": {}}
    # strict real time: the loop's periods are the wall clock's and a late cycle is a lost packet,
    # as on the robot (the paced default stretches time instead, and its periods say nothing)
    launch_args = ["sim_time:=false", "realtime:=strict", f"realtime_config:={realtime_config}"]
    with RosSession("joint_position_controller.launch", launch_args, log) as session:
        if not session.wait_for_master():
            raise RuntimeError(f"flood: roslaunch did not come up; see {log}")
        if not rospy.core.is_initialized():
            rospy.init_node("franka_flood_bench", anonymous=True, disable_signals=True)
        # Not fatal: a reflex right after the spawner started it (a loaded machine, ignore) stops it
        # again; the keeper below recovers and restarts it, or marks the phases not measured.
        wait_for_controller(MOTION)
        col = Collector()
        pub = rospy.Publisher(TOPIC, JointState, queue_size=1, latch=True)
        end = time.monotonic() + 20.0
        while pub.get_num_connections() == 0 and time.monotonic() < end:
            time.sleep(0.05)

        def send_goal():
            pub.publish(JointState(name=["panda_joint1"], position=[GOAL], velocity=[SPEED]))

        send_goal()
        time.sleep(SETTLE)  # through the acceleration phase: cruising from here on
        keeper = MotionKeeper(lambda: col.fresh().get("running", []), _ros_recover, _ros_start_motion, send_goal,
                              time.sleep)
        phases = [("no flood", None)] + [(f"{args.publishers} x {args.rate:g} Hz {k}", k) for k in args.kinds]
        for name, kind in phases:
            # a reflex in the previous phase stopped the motion: recover and restart it, or say so
            ok, note = keeper.ensure()
            res.setdefault("prepared", {})[name] = note
            if not ok:
                res["phases"][name] = {"skipped": note}
                continue
            if kind is None:
                col.run_phase(name, args.baseline)
            else:
                col.run_phase(name, args.seconds, lambda k=kind, n=name: res["sent"].__setitem__(
                    n, flood(k, args.publishers, args.rate, args.seconds, session.env)))
                time.sleep(2.0)
            res["phases"][name] = col.figures(name)
    return res


def _ros_recover() -> tuple:
    """franka_control's error recovery action: (ok, its message)."""
    import actionlib
    import rospy
    from franka_msgs.msg import ErrorRecoveryAction, ErrorRecoveryGoal

    client = actionlib.SimpleActionClient("/franka_control/error_recovery", ErrorRecoveryAction)
    if not client.wait_for_server(rospy.Duration(10.0)):
        return False, "no /franka_control/error_recovery server"
    client.send_goal(ErrorRecoveryGoal())
    if not client.wait_for_result(rospy.Duration(30.0)):
        return False, "no result within 30 s"
    return client.get_state() == actionlib.GoalStatus.SUCCEEDED, client.get_goal_status_text() or "done"


def _ros_start_motion() -> bool:
    import rospy
    from controller_manager_msgs.srv import SwitchController

    try:
        rospy.wait_for_service("/controller_manager/switch_controller", timeout=10.0)
        return bool(rospy.ServiceProxy("/controller_manager/switch_controller", SwitchController)(
            start_controllers=[MOTION], stop_controllers=[], strictness=2, start_asap=False, timeout=5.0).ok)
    except (rospy.ROSException, rospy.ServiceException):
        return False


def realtime_permitted() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except (OSError, AttributeError):
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


def _table(res: dict) -> list:
    base = res["phases"].get("no flood", {})
    lines = [
        "| phase | cycles | period p50 / p99 / max (ms) | p99 − no flood (ms) | late cycles | lost packets | "
        "reflexes | rejected | log lines (of them rejections) | franka_control CPU (cores) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, f in res["phases"].items():
        if "skipped" in f or not f.get("controllers", {}).get("motion_ran", True):
            why = f.get("skipped") or f["controllers"]["text"]
            lines.append(f"| {name} | not measured: {why} | | | | | | | | |")
            continue
        diff = f["p99"] - base["p99"] if "p99" in base else float("nan")
        lines.append(
            f"| {name} | {f['cycles']} | {f['p50']:.2f} / {f['p99']:.2f} / {f['max']:.2f} | "
            f"{'' if name == 'no flood' else f'{diff:+.2f}'} | {f['late']} | {f['lost']} | {f['reflexes']} | "
            f"{f['rejected']} | {f['log_lines']} ({f['reject_log_lines']}) | {f['cpu']:.2f} |")
    lines += ["", "Messages sent by each publisher: " + "; ".join(
        f"{name}: {', '.join(s.split()[1] for s in sent)}" for name, sent in res["sent"].items()) + "."]
    lines += ["", "Controllers running during each phase (from the loop statistics), and what was done before it "
                  f"(a reflex stops {MOTION}: error recovery and a new goal restart it):", ""]
    for name, f in res["phases"].items():
        during = f.get("controllers", {}).get("text", "not run")
        lines.append(f"- {name}: {during}; before it: {res.get('prepared', {}).get(name, '?')}.")
    measured = [f for f in res["phases"].values() if "skipped" not in f]
    if measured:
        last = measured[-1]
        lines += ["", f"Controllers running at the end: {', '.join(last['running']) or 'none'}; reflexes in the whole "
                      f"run: {last['reflexes_total']}; franka_control RSS {last['rss_mb']:.0f} MB."]
    for f in measured:
        for line in f["reflex_lines"]:
            lines.append(f"- reflex: `{line}`")
    return lines


def report(results: dict, args, load: str) -> str:
    from .bench import report_header

    lines = [
        *report_header("Flood benchmark", "bench", "flood", load),
        f"`franka_control` in real time, the trapezoid controller moving panda_joint1 at {SPEED} rad/s; "
        f"{args.publishers} publisher processes each sending sensor_msgs/JointState at {args.rate:g} Hz on "
        f"`{TOPIC}` for {args.seconds:g} s (invalid: a NaN goal, all rejected; valid: the motion's own goal, "
        f"each accepted and replanned). Periods from `{STATS}` (0.01 ms bins). Goal: no reflex, p99 period "
        "within 0.1 ms of the figure without flood, rejected input logged once per cause and throttled. "
        f"Before each phase {MOTION} must be running: after a reflex the benchmark runs error recovery and sends "
        "the goal again; a phase it could not restart, or that began without the motion, is marked not measured. "
        "A measurement on a shared machine, not a test (test/rostest/flood.test asserts the behaviour in "
        "simulated time).",
        "",
    ]
    for config, res in results.items():
        lines += [f"## realtime_config: {config}", ""]
        if "skipped" in res:
            lines += [res["skipped"], ""]
            continue
        lines += _table(res) + [""]
    lines += ["Rerun: `make flood` or `./env.sh python -m franka_robot_controller_pi.evaluation.flood --out "
              "docs/FLOOD.md` (options: `--publishers`, `--rate`, `--seconds`, `--baseline`, `--kinds`, "
              "`--realtime-config`).", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="flood", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(SOURCE_ROOT, "docs", "FLOOD.md"))
    ap.add_argument("--publishers", type=int, default=3)
    ap.add_argument("--rate", type=float, default=1000.0, help="messages per second per publisher")
    ap.add_argument("--seconds", type=float, default=60.0, help="duration of each flood")
    ap.add_argument("--baseline", type=float, default=20.0, help="seconds measured without a flood")
    ap.add_argument("--kinds", nargs="+", default=["invalid", "valid"], choices=["invalid", "valid"])
    ap.add_argument("--realtime-config", nargs="+", default=["ignore", "enforce"], choices=["ignore", "enforce"],
                    help="franka_control's realtime_config for each run (enforce is skipped where not permitted)")
    ap.add_argument("--json", help=argparse.SUPPRESS)  # one run, figures as JSON (the parent writes the report)
    ap.add_argument("--publish", choices=["invalid", "valid"], help=argparse.SUPPRESS)
    ap.add_argument("--goal", type=float, default=GOAL, help=argparse.SUPPRESS)
    ap.add_argument("--speed", type=float, default=SPEED, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if not (1 <= args.publishers <= 20 and 1 <= args.rate <= 10000 and 1 <= args.seconds <= 600
            and 3 <= args.baseline <= 600):
        print("flood: need 1..20 publishers, 1..10000 Hz, 1..600 s floods, 3..600 s baseline", file=sys.stderr)
        return 2
    if args.publish:
        return publish(args.publish, args.rate, args.seconds, args.goal, args.speed)
    if args.json:
        res = measure(args, args.realtime_config[0])
        with open(args.json, "w") as fh:
            json.dump(res, fh)
        return 0
    load = " ".join(open("/proc/loadavg").read().split()[:3]) if os.path.exists("/proc/loadavg") else "?"
    results = {}
    for config in args.realtime_config:
        if config == "enforce" and not realtime_permitted():
            results[config] = {"skipped": "Not run: SCHED_FIFO is not permitted here (needs root or an rtprio "
                                          "limit)."}
            continue
        print(f"flood: realtime_config {config} ...", flush=True)
        with tempfile.NamedTemporaryFile(suffix=".json") as tmp:
            cmd = [sys.executable, "-m", "franka_robot_controller_pi.evaluation.flood", "--json", tmp.name,
                   "--realtime-config", config, "--publishers", str(args.publishers), "--rate", str(args.rate),
                   "--seconds", str(args.seconds), "--baseline", str(args.baseline), "--kinds", *args.kinds]
            done = subprocess.run(cmd)
            if done.returncode != 0:
                print(f"flood: the {config} run failed (exit {done.returncode})", file=sys.stderr)
                return 1
            with open(tmp.name) as fh:
                results[config] = json.load(fh)
    text = report(results, args, load)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as fh:
        fh.write(text)
    print(text)
    print(f"flood: wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
