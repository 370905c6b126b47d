"""The default launch beside CPU hogs (issue 13: "the default launch never stops by itself").

Starts the paper's command, ``joint_position_controller.launch`` with its defaults (real time,
``realtime:=paced``, ``realtime_config:=auto``), on a private ROS master, starts ``--hogs``
CPU-bound processes beside it (busy loops at the ordinary priority, as a user's compile or
training job), then leaves the robot idle for ``--idle-minutes`` and moves it for
``--moving-minutes`` (teleop goals for all seven joints alternating between two poses at 0.3
rad/s, one every ``--goal-period`` s).  Reports, per phase, the loop's cycles, how far robot
time fell behind the wall clock (paced mode stretches time instead of losing packets), the
period percentiles, late cycles, lost packets and reflexes (goal: zero), and how many goals
reached their pose.  Written to ``--out`` (docs/HOGS.md).  A measurement, not a test.

``--hog`` runs one busy loop (the benchmark starts them as child processes).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time

from ..paths import SOURCE_ROOT

#: Two poses inside the limits that the moving phase alternates between (rad).
POSE_A = (0.4, -0.6, 0.2, -2.0, 0.2, 1.8, 1.0)
POSE_B = (-0.4, -1.0, -0.2, -2.6, -0.2, 1.3, 0.4)
SPEED = 0.3  # rad/s
REACHED = 0.01  # rad: a goal counts as reached when every joint is this close
JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))


def hog(seconds: float) -> int:
    """A CPU-bound process: spins for ``seconds`` (or until killed)."""
    end = time.monotonic() + seconds
    n = 0
    while time.monotonic() < end:
        for _ in range(10000):
            n += 1
    return 0


def goal_sequence(count: int) -> list:
    """The moving phase's goals: A, B, A, ..."""
    return [POSE_A if k % 2 == 0 else POSE_B for k in range(count)]


def reached(position, goal, tol: float = REACHED) -> bool:
    return len(position) >= len(goal) and all(abs(p - g) <= tol for p, g in zip(position, goal))


class Pace:
    """(wall time, robot cycles) of every loop_stats summary, for the robot-time / wall-time ratio."""

    def __init__(self):
        import rospy
        from std_msgs.msg import String

        from ..robot.loop_stats import decode

        self._decode = decode
        self.samples: list = []
        rospy.Subscriber("/franka_control/loop_stats", String, self._on, queue_size=10)

    def _on(self, msg) -> None:
        self.samples.append((time.monotonic(), int(self._decode(msg.data).get("cycles", 0))))

    def ratio(self, t0: float, t1: float) -> float:
        """Robot seconds per wall second between the first and last summary in [t0, t1]."""
        inside = [s for s in self.samples if t0 <= s[0] <= t1]
        if len(inside) < 2 or inside[-1][0] <= inside[0][0]:
            return float("nan")
        return (inside[-1][1] - inside[0][1]) / 1000.0 / (inside[-1][0] - inside[0][0])


class Mover:
    """Sends the goals, one every ``period`` s, and counts those the arm reached before the next."""

    def __init__(self, period: float):
        import rospy
        from sensor_msgs.msg import JointState

        self._JointState = JointState
        self.period = period
        self.sent = 0
        self.reached = 0
        self._goal = None
        self._hit = False
        self._lock = threading.Lock()
        self._pub = rospy.Publisher("/franka_robot/teleop_cmd", JointState, queue_size=1, latch=True)
        rospy.Subscriber("/joint_states", JointState, self._on_state, queue_size=1)

    def _on_state(self, msg) -> None:
        pos = dict(zip(msg.name, msg.position))
        with self._lock:
            if self._goal is not None and not self._hit and all(n in pos for n in JOINTS):
                self._hit = reached([pos[n] for n in JOINTS], self._goal)

    def run(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        goals = goal_sequence(int(seconds // self.period) + 1)
        for goal in goals:
            if time.monotonic() >= end:
                break
            with self._lock:
                if self._goal is not None and self._hit:
                    self.reached += 1
                self._goal, self._hit = goal, False
            self._pub.publish(self._JointState(name=list(JOINTS), position=list(goal), velocity=[SPEED] * 7))
            self.sent += 1
            time.sleep(max(0.0, min(self.period, end - time.monotonic())))
        with self._lock:
            if self._goal is not None and self._hit:
                self.reached += 1


def measure(args) -> dict:

    from .demo import RosSession
    from .flood import Collector

    log = os.path.join(SOURCE_ROOT, ".ws", "hogs_roslaunch.log")
    res: dict = {"phases": {}, "hogs": args.hogs, "flood": args.flood}
    hogs = []
    with RosSession("joint_position_controller.launch", list(args.launch_arg), log) as session:
        problem = session.bring_up("franka_hogs_bench")
        if problem:
            raise RuntimeError(f"hogs: {problem}; see {log}")
        col = Collector()
        pace = Pace()
        mover = Mover(args.goal_period)
        total = 60.0 * (args.idle_minutes + args.moving_minutes) + 60.0
        cmd = [sys.executable, "-m", "franka_robot_controller_pi.evaluation.hogs", "--hog", str(total)]
        hogs = [subprocess.Popen(cmd, env=session.env) for _ in range(args.hogs)]
        flood = [sys.executable, "-m", "franka_robot_controller_pi.evaluation.flood", "--publish", "invalid",
                 "--rate", "1000", "--seconds", str(total)]
        hogs += [subprocess.Popen(flood, env=session.env, stdout=subprocess.DEVNULL) for _ in range(args.flood)]
        try:
            time.sleep(3.0)
            def move():
                mover.run(60.0 * args.moving_minutes)

            for name, minutes, during in (("idle", args.idle_minutes, None), ("moving", args.moving_minutes, move)):
                t0 = time.monotonic()
                col.run_phase(name, 60.0 * minutes, during)
                t1 = time.monotonic()
                res["phases"][name] = col.figures(name) | {"wall": t1 - t0, "pace": pace.ratio(t0, t1)}
            res["goals"] = {"sent": mover.sent, "reached": mover.reached}
            res["hogs_alive"] = sum(p.poll() is None for p in hogs)
        finally:
            for p in hogs:
                p.kill()
                p.wait()
    return res


def report(res: dict, args, load: str) -> str:
    from .bench import report_header

    lines = [
        *report_header("The default launch beside CPU hogs", "hogs", "hogs", load),
        "The paper's command, `roslaunch franka_robot_controller_pi joint_position_controller.launch` "
        + (f"with `{' '.join(args.launch_arg)}`, otherwise its defaults" if args.launch_arg else "with its defaults")
        + " (real time, `realtime:=paced`, `realtime_config:=auto`), with "
        f"{res['hogs']} CPU-bound processes (busy loops at the ordinary priority) "
        + (f"and {res['flood']} publishers flooding `/franka_robot/teleop_cmd` with invalid (NaN) goals at 1 kHz "
           "each " if res.get("flood") else "")
        + "beside it on this "
        f"{os.cpu_count()}-core machine: {args.idle_minutes:g} min idle, then {args.moving_minutes:g} min moving "
        f"(teleop goals for all seven joints alternating between two poses at {SPEED} rad/s, one every "
        f"{args.goal_period:g} s). Goal: zero reflexes. Figures from `/franka_control/loop_stats`.",
        "",
        "| phase | wall time (s) | cycles (robot ms) | robot time / wall time | period p50 / p99 / max (ms) | "
        "late cycles | lost packets | reflexes | rejected commands | franka_control CPU (cores) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, f in res["phases"].items():
        lines.append(f"| {name} | {f['wall']:.0f} | {f['cycles']} | {f['pace']:.4f} | {f['p50']:.2f} / "
                     f"{f['p99']:.2f} / {f['max']:.2f} | {f['late']} | {f['lost']} | {f['reflexes']} | "
                     f"{f.get('rejected', 0)} | {f['cpu']:.2f} |")
    g = res.get("goals", {})
    lines += ["", f"Goals sent / reached before the next: {g.get('sent', 0)} / {g.get('reached', 0)}. "
              f"Hogs and flooders still running at the end: {res.get('hogs_alive', 0)} of "
              f"{res['hogs'] + res.get('flood', 0)}."]
    for f in res["phases"].values():
        for line in f["reflex_lines"]:
            lines.append(f"- reflex: `{line}`")
    lines += ["", "Robot time / wall time below 1 is paced mode at work: a cycle the host ran late delays the "
              "robot instead of being a lost packet (`realtime:=strict` would count it as one).", "",
              "Rerun: `make hogs` or `./env.sh python -m franka_robot_controller_pi.evaluation.hogs "
              "--out docs/HOGS.md` (options: `--hogs`, `--flood`, `--idle-minutes`, `--moving-minutes`, "
              "`--goal-period`, `--launch-arg`)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="hogs", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(SOURCE_ROOT, "docs", "HOGS.md"))
    ap.add_argument("--hogs", type=int, default=2, help="CPU-bound processes beside the launch")
    ap.add_argument("--idle-minutes", type=float, default=10.0)
    ap.add_argument("--moving-minutes", type=float, default=10.0)
    ap.add_argument("--goal-period", type=float, default=6.0, help="seconds between two goals")
    ap.add_argument("--flood", type=int, default=0,
                    help="publishers flooding the teleop topic with invalid goals at 1 kHz each, besides the hogs")
    ap.add_argument("--launch-arg", action="append", default=[], metavar="NAME:=VALUE",
                    help="an argument for the launch file (repeatable), e.g. realtime:=strict; default: none")
    ap.add_argument("--hog", type=float, metavar="SECONDS", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.hog is not None:
        return hog(args.hog)
    for name in ("idle_minutes", "moving_minutes", "goal_period"):
        if not getattr(args, name) > 0:
            ap.error(f"--{name.replace('_', '-')} must be positive, got {getattr(args, name)!r}")
    if args.hogs < 0 or args.flood < 0:
        ap.error(f"--hogs and --flood must be >= 0, got {args.hogs} and {args.flood}")
    for a in args.launch_arg:
        if ":=" not in a or not a.split(":=", 1)[0]:
            ap.error(f"--launch-arg must be NAME:=VALUE, got {a!r}")
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    res = measure(args)
    text = report(res, args, load)
    with open(args.out, "w", encoding="utf-8") as fh:
        fh.write(text)
    print(text)
    reflexes = sum(f["reflexes"] for f in res["phases"].values())
    print(f"hogs: wrote {args.out}; reflexes: {reflexes}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
