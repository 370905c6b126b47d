"""``make soak``: the stack for an hour of simulated time under random valid and invalid input.

Starts ``franka_sim.launch`` in simulated time (as fast as possible) on a private ROS master,
loads the commanding controllers (trapezoid, jerk-limited, constant-velocity, velocity) and
drives them at random: valid goals and velocity commands, invalid messages of every kind,
controller switches (refused while the arm moves), bad service requests.  It watches
``/franka_control/loop_stats`` and ``/joint_states`` and reports franka_control's memory growth
after warm-up (goal < 1 %), reflexes (goal: 0; none is provoked), the loop's pace (simulated
seconds per wall second), threads, and what was sent, accepted and refused.  Written to
``--out`` (docs/SOAK.md).  ``test/rostest/soak.test`` runs a few minutes of the same as a test.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import random
import sys
import threading
import time

import numpy as np

from ..panda.limits import FCI_LIMITS, JOINT_NAMES
from ..paths import SOURCE_ROOT

TOPIC = "/franka_robot/teleop_cmd"
VELOCITY_TOPIC = "/franka_robot/teleop_cmd_vel"
POSITION_CONTROLLERS = ["joint_position_controller_pi", "joint_position_jerk_limited_controller_pi",
                        "joint_position_constant_velocity_controller_pi"]
VELOCITY_CONTROLLER = "joint_velocity_controller_pi"
FORWARD = "joint_group_position_controller"
COMMANDING = POSITION_CONTROLLERS + [VELOCITY_CONTROLLER]
#: The paper's constant-velocity model oscillates on purpose (§25.1): a reflex while it runs is its
#: documented behaviour, reported apart from the unintended ones.
OSCILLATING = "joint_position_constant_velocity_controller_pi"
QMIN, QMAX = np.array(FCI_LIMITS.q_min), np.array(FCI_LIMITS.q_max)
#: Goals this far inside the limits (rad).
MARGIN = 0.1


def valid_position(rng: random.Random, slow: bool):
    """A random goal; ``slow`` for the constant-velocity model, whose faithful oscillation (through
    the rate limiter) grows with speed: at most 0.1 rad/s and 0.4 rad inside the limits."""
    joints = rng.sample(range(7), rng.randint(1, 7))
    top, margin = (0.1, 0.4) if slow else (1.0, MARGIN)
    return ([JOINT_NAMES[j] for j in joints], [rng.uniform(QMIN[j] + margin, QMAX[j] - margin) for j in joints],
            [rng.uniform(0.02 if slow else 0.05, top) for _ in joints])


def valid_velocity(rng: random.Random):
    joints = rng.sample(range(7), rng.randint(1, 3))
    return ([JOINT_NAMES[j] for j in joints], [rng.uniform(0.2, 2.0) for _ in joints],
            [rng.choice([-1.0, 1.0]) * rng.uniform(0.02, 0.3) for _ in joints])


def invalid(rng: random.Random):
    """(names, position, velocity) that every commanding controller rejects."""
    j = rng.randrange(7)
    name = JOINT_NAMES[j]
    kind = rng.randrange(9)
    if kind == 0:
        return [name], [math.nan], [0.1]
    if kind == 1:
        return ["panda_joint9"], [0.0], [0.1]
    if kind == 2:
        return [name, name], [0.0, 0.0], [0.1, 0.1]
    if kind == 3:
        return [name], [0.0, 0.1], [0.1]
    if kind == 4:
        return [name], [math.inf], [-math.inf]
    if kind == 5:
        return [name], [float(QMAX[j]) + 1.0], [1e3]
    if kind == 6:
        return [], [], []
    if kind == 7:
        return [name], [5e-324 if rng.random() < 0.5 else 1e308], [5e-324]
    return [name] * 65, [0.0] * 65, [0.1] * 65


class SoakDriver:
    """Random input for ``sim_seconds`` of simulated time, against the node this process's
    rospy talks to (init_node done by the caller).  ``run()`` returns the figures."""

    def __init__(self, sim_seconds: float, seed: int = 14, warmup_fraction: float = 0.2, log=print):
        import rospy
        from controller_manager_msgs.srv import ListControllers, LoadController, SwitchController
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray, String

        self.rospy = rospy
        self.JointState = JointState
        self.Float64MultiArray = Float64MultiArray
        self.sim_seconds = float(sim_seconds)
        self.warmup = max(30.0, warmup_fraction * self.sim_seconds)
        self.rng = random.Random(seed)
        self.log = log
        self._lock = threading.Lock()
        self.samples: list = []  # (sim time, wall time, stats summary)
        self.q_min_seen = np.full(7, np.inf)
        self.q_max_seen = np.full(7, -np.inf)
        self.joint_states = 0
        self.speed = 0.0  # largest |dq| of the newest /joint_states
        self.events: list = []  # (simulated time, what the driver did), the last 200
        self.current = ""  # the commanding controller running at the last step
        self.reflex_lines: list = []  # franka_control's reflex log lines
        self.counts = {k: 0 for k in ("valid", "invalid", "velocity", "forward_invalid", "switch_ok",
                                      "switch_refused", "bad_requests", "bad_requests_refused")}
        ns = "/controller_manager/"
        rospy.wait_for_service(ns + "switch_controller", timeout=60.0)
        self.lister = rospy.ServiceProxy(ns + "list_controllers", ListControllers)
        self.loader = rospy.ServiceProxy(ns + "load_controller", LoadController)
        self.switcher = rospy.ServiceProxy(ns + "switch_controller", SwitchController)
        self.pub = rospy.Publisher(TOPIC, JointState, queue_size=100)
        # The velocity controller listens on a topic of its own (issue 15): its commands go there.
        self.pub_vel = rospy.Publisher(VELOCITY_TOPIC, JointState, queue_size=100)
        self.fwd = rospy.Publisher(f"/{FORWARD}/command", Float64MultiArray, queue_size=100)
        rospy.Subscriber("/franka_control/loop_stats", String, self._on_stats, queue_size=10)
        rospy.Subscriber("/joint_states", JointState, self._on_joint_states, queue_size=10)
        from rosgraph_msgs.msg import Log

        rospy.Subscriber("/rosout", Log, self._on_log, queue_size=100)

    # -- observations --------------------------------------------------------------------------
    def _on_stats(self, msg) -> None:
        from ..robot.loop_stats import decode

        data = decode(msg.data)
        with self._lock:
            self.samples.append((data.get("time", 0.0), time.monotonic(), data))

    def _on_joint_states(self, msg) -> None:
        q = np.array(msg.position[:7])
        if q.size == 7 and np.all(np.isfinite(q)):
            with self._lock:
                self.speed = float(np.max(np.abs(msg.velocity[:7]))) if len(msg.velocity) >= 7 else self.speed
                self.q_min_seen = np.minimum(self.q_min_seen, q)
                self.q_max_seen = np.maximum(self.q_max_seen, q)
                self.joint_states += 1

    def _on_log(self, msg) -> None:
        if msg.name == "/franka_control" and "reflex:" in msg.msg:
            with self._lock:
                self.reflex_lines.append((msg.header.stamp.to_sec(), msg.msg, list(self.events[-6:]),
                                          self.current))

    def event(self, *what) -> None:
        with self._lock:
            self.events.append((round(self.sim_now(), 3),) + what)
            del self.events[:-200]

    def latest(self) -> dict:
        with self._lock:
            return self.samples[-1][2] if self.samples else {}

    def sim_now(self) -> float:
        return self.rospy.get_time()

    # -- actions --------------------------------------------------------------------------------
    def running(self) -> str:
        states = {c.name: c.state for c in self.lister().controller}
        return next((n for n in COMMANDING if states.get(n) == "running"), "")

    def setup(self) -> None:
        states = {c.name for c in self.lister().controller}
        for name in COMMANDING + [FORWARD]:
            if name not in states and not self.loader(name).ok:
                raise RuntimeError(f"soak: cannot load {name}")
        res = self.switcher(start_controllers=[POSITION_CONTROLLERS[0]], stop_controllers=[], strictness=2,
                            start_asap=False, timeout=10.0)
        if not res.ok:
            raise RuntimeError("soak: cannot start the trapezoid controller")
        end = time.monotonic() + 30.0
        while self.pub.get_num_connections() == 0 and time.monotonic() < end:
            time.sleep(0.05)

    def send(self, names, position, velocity) -> None:
        pub = self.pub_vel if getattr(self, "current", None) == VELOCITY_CONTROLLER else self.pub
        pub.publish(self.JointState(name=list(names), position=list(position), velocity=list(velocity)))
        self.event("send", list(names), [round(float(x), 4) for x in position], [round(float(x), 4) for x in velocity])

    def switch_to_another(self, current: str) -> None:
        """Half the time straight to another controller (refused while the arm moves), else as a
        user would: stop the running one, let the arm come to rest, start the other."""
        target = self.rng.choice([c for c in COMMANDING if c != current])
        stop = [current] if current else []
        if stop and self.rng.random() < 0.5:
            res = self.switcher(start_controllers=[], stop_controllers=stop, strictness=2, start_asap=False,
                                timeout=5.0)
            self.event("stop", current, res.ok)
            if res.ok:
                self.wait_sim(30.0, until=lambda: self.speed < 1e-3)
                stop = []
        res = self.switcher(start_controllers=[target], stop_controllers=stop, strictness=2, start_asap=False,
                            timeout=5.0)
        self.event("switch", target, stop, res.ok)
        self.counts["switch_ok" if res.ok else "switch_refused"] += 1

    def bad_request(self) -> None:
        kind = self.rng.randrange(4)
        if kind == 0:
            res = self.switcher(start_controllers=["no_such_controller"], stop_controllers=[], strictness=2,
                                start_asap=False, timeout=1.0)
        elif kind == 1:
            res = self.switcher(start_controllers=[VELOCITY_CONTROLLER], stop_controllers=[], strictness=2,
                                start_asap=False, timeout=1e308)
        elif kind == 2:
            res = self.switcher(start_controllers=[VELOCITY_CONTROLLER, VELOCITY_CONTROLLER], stop_controllers=[],
                                strictness=1, start_asap=False, timeout=1.0)
        else:
            res = self.loader("no such controller")
        self.counts["bad_requests"] += 1
        self.counts["bad_requests_refused"] += int(not res.ok)

    def wait_sim(self, seconds: float, wall_limit: float = 60.0, until=None) -> None:
        end, deadline = self.sim_now() + seconds, time.monotonic() + wall_limit
        while self.sim_now() < end and time.monotonic() < deadline and not self.rospy.is_shutdown():
            if until is not None and until():
                return
            time.sleep(0.002)

    def step(self) -> None:
        current = self.current = self.running()
        r = self.rng.random()
        if r < 0.45:
            if current == VELOCITY_CONTROLLER:
                self.send(*valid_velocity(self.rng))
                self.counts["velocity"] += 1
            elif current:
                slow = current == "joint_position_constant_velocity_controller_pi"
                self.send(*valid_position(self.rng, slow))
                self.counts["valid"] += 1
        elif r < 0.80:
            if current:
                self.send(*invalid(self.rng))
                self.counts["invalid"] += 1
        elif r < 0.85:
            self.fwd.publish(self.Float64MultiArray(data=[math.nan] * 7 if self.rng.random() < 0.5 else [0.0] * 3))
            self.counts["forward_invalid"] += 1
        elif r < 0.95:
            self.switch_to_another(current)
        else:
            self.bad_request()
        self.wait_sim(self.rng.uniform(0.05, 2.0))

    # -- the run ---------------------------------------------------------------------------------
    def _sample_at_least(self, t: float, wall_limit: float = 30.0):
        """The simulated time of the newest loop_stats message once one at ``t`` or later has come
        (None if none has come at all within ``wall_limit`` wall seconds)."""
        deadline = time.monotonic() + wall_limit
        while True:
            with self._lock:
                newest = self.samples[-1][0] if self.samples else None
            if (newest is not None and newest >= t) or time.monotonic() >= deadline or self.rospy.is_shutdown():
                return newest
            time.sleep(0.01)

    def run(self, progress_every: float = 300.0) -> dict:
        self.setup()
        # The figures come from loop_stats messages, one per wall second: at speed 0 that is a
        # simulated time of ~10 s between two.  The run is measured from the newest message at
        # its start to the first one after its end (else it came up to 2 x 10 s short).
        t0 = self._sample_at_least(-math.inf)
        t0 = self.sim_now() if t0 is None else t0
        w0 = time.monotonic()
        next_progress = t0 + progress_every
        while self.sim_now() - t0 < self.sim_seconds and not self.rospy.is_shutdown():
            self.step()
            if self.sim_now() >= next_progress:
                s = self.latest()
                self.log(f"soak: {self.sim_now() - t0:.0f} s simulated, {time.monotonic() - w0:.0f} s wall, "
                         f"RSS {s.get('rss_kb', 0) / 1024:.1f} MB, reflexes {s.get('reflexes', '?')}")
                next_progress += progress_every
        self._sample_at_least(t0 + self.sim_seconds)  # a statistics message from after the end
        return self.figures(t0, w0)

    def figures(self, t0: float, w0: float) -> dict:
        with self._lock:
            samples = [s for s in self.samples if s[0] >= t0]
            qmin, qmax = self.q_min_seen.copy(), self.q_max_seen.copy()
        if len(samples) < 3:
            raise RuntimeError("soak: too few loop_stats messages")
        warm = next((s for s in samples if s[0] >= t0 + self.warmup), samples[len(samples) // 2])
        first, last = samples[0][2], samples[-1][2]
        rss = np.array([s[2].get("rss_kb", 0) for s in samples], dtype=float)
        after = [s[2].get("rss_kb", 0) for s in samples if s[0] >= warm[0]]
        paces = []
        for (ta, wa, _), (tb, wb, _) in zip(samples, samples[1:]):
            if wb > wa:
                paces.append((tb - ta) / (wb - wa))
        sim, wall = last.get("time", 0.0) - first.get("time", 0.0), samples[-1][1] - samples[0][1]
        return {
            "sim_seconds": sim,
            "wall_seconds": wall,
            "pace": sim / wall if wall > 0 else float("nan"),
            "pace_min": float(np.min(paces)) if paces else float("nan"),
            "warmup_s": warm[0] - t0,
            "rss_start_mb": rss[0] / 1024.0,
            "rss_warm_mb": warm[2].get("rss_kb", 0) / 1024.0,
            "rss_end_mb": rss[-1] / 1024.0,
            "rss_max_after_warm_mb": max(after) / 1024.0,
            "growth_after_warmup": (rss[-1] - warm[2].get("rss_kb", 0)) / max(warm[2].get("rss_kb", 1), 1),
            "reflexes": last.get("reflexes", -1) - first.get("reflexes", 0),
            "reflexes_oscillating": sum(1 for r in self.reflex_lines if r[3] == OSCILLATING),
            "late_cycles": last.get("late_cycles", 0) - first.get("late_cycles", 0),
            "lost_packets": last.get("lost_packets", 0) - first.get("lost_packets", 0),
            "threads_start": first.get("threads", 0),
            "threads_end": last.get("threads", 0),
            "rejected": last.get("rejected_commands", 0) - first.get("rejected_commands", 0),
            "cycles": last.get("cycles", 0) - first.get("cycles", 0),
            "within_limits": bool(np.all(qmin >= QMIN) and np.all(qmax <= QMAX)),
            "q_margin_min": float(np.min(np.minimum(qmin - QMIN, QMAX - qmax))),
            "joint_states": self.joint_states,
            "rss_series_mb": [(round(s[0] - t0, 1), round(s[2].get("rss_kb", 0) / 1024.0, 2))
                              for s in samples[:: max(1, len(samples) // 20)]],
            "counts": dict(self.counts),
            "reflex_lines": list(self.reflex_lines),
            "events": list(self.events),
        }


def wait_for_sim_time(master_uri: str, timeout: float = 60.0) -> bool:
    """Until the launch has set /use_sim_time: rospy reads it once, in init_node, and a driver
    started before it would run on wall time."""
    import rosgraph

    master = rosgraph.Master("/franka_soak_wait", master_uri=master_uri)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if master.getParam("/use_sim_time") is True:
                return True
        except Exception:  # noqa: BLE001 - not set yet
            pass
        time.sleep(0.1)
    return False


def report(res: dict, args) -> str:
    from .bench import commit, machine

    c = res["counts"]
    lines = [
        "# Soak",
        "",
        f"Written by `make soak` (`python -m franka_robot_controller_pi.evaluation.soak --minutes {args.minutes:g}`) "
        f"on {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, commit `{commit()}`.",
        f"Machine: {machine()}.",
        "",
        "franka_control in simulated time (as fast as possible) with the trapezoid, jerk-limited, "
        "constant-velocity and velocity controllers loaded and driven at random: valid goals and velocity "
        "commands, invalid messages of nine kinds, invalid forward commands, controller switches (refused "
        "while the arm moves), bad service requests; one action every 0.05-2 s of simulated time. "
        "test/rostest/soak.test runs a few minutes of the same as part of `make test`.",
        "",
        "| measure | value | goal |",
        "|---|---|---|",
        f"| simulated time / wall time | {res['sim_seconds']:.0f} s / {res['wall_seconds']:.0f} s | 1 h simulated |",
        f"| loop pace (simulated s per wall s), mean / slowest 1 s window | {res['pace']:.2f} / {res['pace_min']:.2f} "
        f"| |",
        f"| loop cycles | {res['cycles']} | 1000 per simulated s |",
        f"| franka_control RSS at start / after warm-up ({res['warmup_s']:.0f} s) / end | "
        f"{res['rss_start_mb']:.1f} / {res['rss_warm_mb']:.1f} / {res['rss_end_mb']:.1f} MB | |",
        f"| memory growth after warm-up | {100 * res['growth_after_warmup']:+.2f} % (max "
        f"{res['rss_max_after_warm_mb']:.1f} MB) | < 1 % |",
        f"| reflexes, unintended / while the constant-velocity model oscillates (its documented behaviour) | "
        f"{res['reflexes'] - res['reflexes_oscillating']} / {res['reflexes_oscillating']} | 0 / - |",
        f"| late cycles / lost packets | {res['late_cycles']} / {res['lost_packets']} | 0 in simulated time |",
        f"| threads of franka_control at start / end | {res['threads_start']} / {res['threads_end']} | no growth |",
        f"| joints inside the FCI limits throughout (/joint_states, {res['joint_states']} messages) | "
        f"{'yes' if res['within_limits'] else 'NO'} (closest {res['q_margin_min']:.3f} rad) | yes |",
        f"| valid goals / velocity commands sent | {c['valid']} / {c['velocity']} | |",
        f"| invalid commands sent (teleop topic + forward controller) / rejected | {c['invalid']} + "
        f"{c['forward_invalid']} / {res['rejected']} | all |",
        f"| controller switches done / refused (arm moving) | {c['switch_ok']} / {c['switch_refused']} | |",
        f"| bad service requests / refused | {c['bad_requests']} / {c['bad_requests_refused']} | all |",
        "",
        "RSS over the run (simulated s, MB): " + ", ".join(f"{t:.0f}: {m:.1f}" for t, m in res["rss_series_mb"]),
        "",
    ]
    for stamp, line, events, running in res["reflex_lines"]:
        lines += [f"- reflex at {stamp:.3f} s under {running or 'no controller'}: `{line}`; the driver's last "
                  "actions before it:"]
        lines += [f"    - {e}" for e in events]
    lines += [
        "",
        "Rerun: `make soak` (1 h) or `./env.sh python -m franka_robot_controller_pi.evaluation.soak --minutes M "
        "--out docs/SOAK.md`.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="soak", description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="simulated minutes")
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--out", default=os.path.join(SOURCE_ROOT, "docs", "SOAK.md"))
    args = ap.parse_args(argv)
    if not 1.0 <= args.minutes <= 24 * 60:
        print("soak: --minutes must be in [1, 1440]", file=sys.stderr)
        return 2
    import rospy

    from .demo import RosSession

    log = os.path.join(SOURCE_ROOT, ".ws", "soak_roslaunch.log")
    with RosSession("franka_sim.launch", ["sim_time:=true", "speed:=0"], log) as session:
        if not session.wait_for_master() or not wait_for_sim_time(session.env["ROS_MASTER_URI"]):
            print(f"soak: roslaunch did not come up; see {log}", file=sys.stderr)
            return 1
        rospy.init_node("franka_soak", anonymous=True, disable_signals=True)
        driver = SoakDriver(args.minutes * 60.0, seed=args.seed, log=lambda m: print(m, flush=True))
        res = driver.run()
        rospy.signal_shutdown("soak done")
    text = report(res, args)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as fh:
        fh.write(text)
    print(text)
    print(f"soak: wrote {args.out}")
    bad = (res["reflexes"] != res["reflexes_oscillating"] or not res["within_limits"]
           or res["growth_after_warmup"] >= 0.01)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
