"""``make bench``: loop speed, cycle cost, controller-manager cost and teleop latency.

Everything runs in-process on the real classes (PyBullet Panda, simulated franka_hw,
controller manager, controllers from the plugin XML with their parameters from
config/franka_controllers.yaml), without a ROS master, so the figures are the cost of the
loop itself.  Results go to ``--out`` (docs/BENCHMARKS.md) as Markdown with the commit and
the machine, and are printed.  They are goals to watch, not test assertions: this machine
is noisy.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import math
import os
import platform
import subprocess
import sys
import time

import numpy as np
import yaml

from ..panda.limits import JOINT_NAMES
from ..paths import SOURCE_ROOT
from ..robot.clocks import RealTimeClock, SimTimeClock

ROOT = SOURCE_ROOT


def _controller_params() -> dict:
    with open(os.path.join(ROOT, "config", "franka_controllers.yaml")) as fh:
        data = yaml.safe_load(fh)
    return {f"/{k}": v for k, v in data.items()}


def _joint_state(names, positions, velocities):
    from sensor_msgs.msg import JointState

    return JointState(name=list(names), position=list(positions), velocity=list(velocities))


def build(hw, controllers: list, running: list):
    """A controller manager on ``hw`` with ``controllers`` loaded and ``running`` started."""
    from ..control.controller_manager import ControllerManager
    from ..control.node_handle import FakeNodeHandle
    from ..control.plugins import PluginRegistry

    params = _controller_params()
    for name in controllers:
        if f"/{name}" not in params:  # extra instances of a type, e.g. state_controller_2
            base = name.rsplit("_", 1)[0]
            params[f"/{name}"] = dict(params[f"/{base}"])
    nh = FakeNodeHandle("/", params)
    cm = ControllerManager(hw, nh, PluginRegistry())
    for name in controllers:
        res = cm.load_controller(name)
        if not res.ok:
            raise RuntimeError(f"bench: cannot load {name}: {res.message}")
    res = cm.switch_controller(running, [], 2, True, 5.0)
    if not res.ok:
        raise RuntimeError(f"bench: cannot start {running}: {res.message}")
    return cm, nh


def percentiles(samples) -> dict:
    a = np.asarray(samples, dtype=float)
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


STATE_AND_TRAPEZOID = ["franka_state_controller", "joint_position_controller_pi"]


@contextlib.contextmanager
def sim_rig(clock):
    """The simulated robot with the state controller and the trapezoid running, warmed up on
    ``clock``: yields (hw, cm, nh, loop); closes the physics afterwards."""
    from ..hardware.franka_sim_hw import FrankaSimHW, load_sim_config
    from ..robot.sim_node import FrankaControlLoop

    hw = FrankaSimHW(load_sim_config())
    try:
        cm, nh = build(hw, STATE_AND_TRAPEZOID, STATE_AND_TRAPEZOID)
        loop = FrankaControlLoop(hw, cm)
        for _ in range(5):
            loop.cycle(*clock.next())  # applies the queued start
        yield hw, cm, nh, loop
    finally:
        hw.close()


BLOCK = 500  # cycles per block when the cycle and the bare engine alternate


def bench_cycle(cycles: int) -> tuple:
    """Cycle cost split into read / update / write / step, trapezoid controller moving, and the bare
    engine's step (:func:`bare_engine`) on a second arm, in alternating blocks of :data:`BLOCK` cycles:
    both see the same machine load (measured one after the other, a mutation run starting or
    stopping between them moved the ratio by 2x).  Returns (cycle figures, bare engine figures)."""
    clock = SimTimeClock(1e-3, 0.0)
    with sim_rig(clock) as (hw, cm, nh, loop), bare_engine() as bare_step:
        goal = [0.5, -0.6, 0.3, -2.0, 0.4, 1.8, 0.5]
        nh.publish("/franka_robot/teleop_cmd", _joint_state(JOINT_NAMES, goal, [0.5] * 7))
        parts = {"read": [], "update": [], "write": [], "step": [], "cycle": []}
        bare = []
        pc = time.perf_counter
        wall = 0.0
        done = 0
        while done < cycles:
            n = min(BLOCK, cycles - done)
            w0 = pc()
            for _ in range(n):
                t, period = clock.next()
                loop.time = t
                a = pc()
                hw.read(t, period)
                b = pc()
                cm.update(t, period)
                c = pc()
                hw.write(t, period)
                d = pc()
                hw.step()
                e = pc()
                parts["read"].append(b - a)
                parts["update"].append(c - b)
                parts["write"].append(d - c)
                parts["step"].append(e - d)
                parts["cycle"].append(e - a)
            wall += pc() - w0
            for _ in range(n):
                a = pc()
                bare_step()
                bare.append(pc() - a)
            done += n
        out = {k: percentiles(np.array(v) * 1e6) for k, v in parts.items()}
        out["speed"] = (cycles * 1e-3) / wall
        out["reflexes"] = loop.reflex_count
        return out, percentiles(np.array(bare) * 1e6)


@contextlib.contextmanager
def bare_engine():
    """The engine's own limit: PyBullet stepping the Panda (hand on, no scene) under a constant torque
    control (gravity at the start pose) and reading its joints, nothing else; yields the step function."""
    from ..hardware.franka_sim_hw import FrankaSimHW, load_sim_config

    hw = FrankaSimHW(load_sim_config())
    try:
        sim = hw.sim
        q, dq = np.zeros(7), np.zeros(7)
        tau = sim.model.gravity(np.array(hw.robot_state.q)) if hasattr(sim, "model") else np.zeros(7)

        def step():
            sim.read_into(q, dq)
            sim.apply_torques(tau)
            sim.step()

        yield step
    finally:
        hw.close()


def bench_bare_engine(cycles: int) -> dict:
    """The bare engine alone, µs per step (see :func:`bare_engine`)."""
    with bare_engine() as step:
        pc = time.perf_counter
        samples = []
        for _ in range(cycles):
            a = pc()
            step()
            samples.append(pc() - a)
        return percentiles(np.array(samples) * 1e6)


def bench_hand(cycles: int) -> dict:
    """The Franka Hand's share of the cycle: hw read + write + step without a hand, with the hand
    at rest and with it moving (back and forth at 0.1 m/s), and the hand's own update alone."""
    from ..hardware import gripper as hand
    from ..hardware.franka_sim_hw import FrankaSimHW, load_sim_config

    out = {}
    pc = time.perf_counter
    for case in ("bare flange", "hand at rest", "hand moving"):
        hw = FrankaSimHW(load_sim_config(), load_gripper=case != "bare flange")
        try:
            cyc, upd = [], []
            target = 0.0
            for k in range(cycles):
                if case == "hand moving" and (k == 0 or hw.gripper.state().active is None):
                    hw.gripper.submit(hand.move_command(target, hand.MAX_SPEED))
                    target = hand.MAX_WIDTH - target
                t = k * 1e-3
                a = pc()
                hw.read(t, 1e-3)
                hw.write(t, 1e-3)
                b = pc()
                if hw.gripper is not None:
                    hw.gripper.update(t)
                c = pc()
                hw.sim.step()
                d = pc()
                cyc.append(d - a)
                upd.append(c - b)
            out[case] = {"cycle": percentiles(np.array(cyc) * 1e6), "hand": percentiles(np.array(upd) * 1e6)}
        finally:
            hw.close()
    return out


def vcpu_idle_polling() -> str:
    """The guest's idle polling, where the kernel has cpuidle_haltpoll: how long an idle vCPU polls
    before it halts (a halted vCPU wakes up when the hypervisor schedules it again)."""
    try:
        with open("/sys/module/haltpoll/parameters/guest_halt_poll_ns", encoding="ascii") as fh:
            return f"haltpoll guest_halt_poll_ns={fh.read().strip()}"
    except OSError:
        return "no haltpoll (not a KVM guest with cpuidle_haltpoll)"


def _run_as_the_node_would(fn):
    """Run ``fn`` in a thread scheduled as franka_control schedules its loop in real time
    (realtime_config auto: SCHED_FIFO and memory locked where permitted), then put every thread
    of this process back on ordinary scheduling.  Returns (fn's result, scheduling used)."""
    import ctypes
    import ctypes.util
    import threading

    from ..robot.realtime import lock_memory, set_realtime

    box = {}

    def body():
        try:
            set_realtime()
            try:
                lock_memory()
                box["sched"] = "SCHED_FIFO, memory locked"
            except OSError as exc:
                box["sched"] = f"SCHED_FIFO, memory not locked ({exc})"
        except OSError as exc:
            box["sched"] = f"ordinary scheduling (SCHED_FIFO not permitted: {exc})"
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller
            box["error"] = exc

    t = threading.Thread(target=body, name="realtime_bench")
    t.start()
    t.join()
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass
    try:
        ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").munlockall()
    except OSError:
        pass
    if "error" in box:
        raise box["error"]
    return box["value"], box["sched"]


def bench_realtime(seconds: float) -> dict:
    """The real-time loop: achieved rate and period statistics, trapezoid controller moving, the
    loop scheduled as the node's (SCHED_FIFO where permitted)."""
    res, sched = _run_as_the_node_would(lambda: _realtime_loop(seconds))
    return res | {"scheduling": sched, "idle_polling": vcpu_idle_polling()}


def _realtime_loop(seconds: float) -> dict:
    import gc

    clock = RealTimeClock(1e-3)
    with sim_rig(clock) as (hw, cm, nh, loop):
        nh.publish("/franka_robot/teleop_cmd", _joint_state(["panda_joint1"], [0.8], [0.3]))
        periods = []
        n = int(seconds * 1000)
        # as franka_control does before its loop: what exists now is moved out of the collector's
        # reach (a full collection over this process's heap took 58 ms a second into the run: one
        # communication reflex of the bench, not of the node)
        gc.collect()
        gc.freeze()
        clock.next()  # the collection's time is no robot period: the clock starts again from here
        t_start = time.perf_counter()
        missed_total = 0
        sent = nh.bus.published
        for k in range(n):
            t, period = clock.next()
            missed = min(50, max(0, int(round(period / 1e-3)) - 1))  # as the node: late = lost packets
            missed_total += missed
            loop.cycle(t, period, missed)
            periods.append(period)
            if k % 100 == 99:
                # the fake bus keeps what the controllers publish, the node sends it away: kept for
                # a minute, 30 Hz state messages made a 40 ms full collection 56 s into the run
                for msgs in sent.values():
                    msgs.clear()
        wall = time.perf_counter() - t_start
        gc.unfreeze()
        p = np.array(periods[1:]) * 1e3
        dev = np.abs(p - 1.0)
        return {
            "rate": n / wall,
            "period_ms": percentiles(p),
            "deviation_ms": percentiles(dev),
            "overruns": int(np.sum(p > 2.0)),
            "missed": missed_total,
            "reflexes": loop.reflex_count,
        }


def bench_manager(cycles: int) -> dict:
    """Controller manager + controller cost per cycle on ideal fake hardware (no physics)."""
    from ..hardware.fake_hw import FakeRobotHW

    out = {}
    sets = {
        "1 controller (trapezoid)": (["joint_position_controller_pi"], ["joint_position_controller_pi"]),
        "4 controllers (trapezoid + 3 state controllers)": (
            ["joint_position_controller_pi", "franka_state_controller", "franka_state_controller_2",
             "franka_state_controller_3"],
            ["joint_position_controller_pi", "franka_state_controller", "franka_state_controller_2",
             "franka_state_controller_3"],
        ),
    }
    for label, (load, run) in sets.items():
        hw = FakeRobotHW()
        cm, nh = build(hw, load, run)
        t = 0.0
        for _ in range(5):
            t += 1e-3
            cm.update(t, 1e-3)
        nh.publish("/franka_robot/teleop_cmd", _joint_state(JOINT_NAMES, [0.5, -0.6, 0.3, -2.0, 0.4, 1.8, 0.5],
                                                            [0.5] * 7))
        samples = []
        pc = time.perf_counter
        for _ in range(cycles):
            t += 1e-3
            hw.read(t, 1e-3)
            a = pc()
            cm.update(t, 1e-3)
            samples.append(pc() - a)
            hw.write(t, 1e-3)
        out[label] = percentiles(np.array(samples) * 1e6)
        for name in run:
            cm.get_controller(name)._do_stop(t)
    return out


def bench_teleop_latency(trials: int) -> dict:
    """From a teleop message reaching the controller's subscriber callback to the first cycle
    whose command differs, in real-time pacing (the ROS transport is not included)."""
    clock = RealTimeClock(1e-3)
    with sim_rig(clock) as (hw, cm, nh, loop):
        handle = hw.get("hardware_interface::PositionJointInterface").get_handle("panda_joint7")
        rng = np.random.default_rng(1)
        lat = []
        base = handle.get_command()
        for k in range(trials):
            # wait a random fraction of a cycle so the message lands anywhere in the cycle
            for _ in range(int(rng.integers(1, 20))):
                loop.cycle(*clock.next())
            goal = base + (0.02 if k % 2 == 0 else 0.0)
            before = handle.get_command()
            t_pub = time.perf_counter()
            nh.publish("/franka_robot/teleop_cmd", _joint_state(["panda_joint7"], [goal], [0.5]))
            for _ in range(100):
                loop.cycle(*clock.next())
                if handle.get_command() != before:
                    lat.append(time.perf_counter() - t_pub)
                    break
            for _ in range(300):  # let the short move finish
                loop.cycle(*clock.next())
        return percentiles(np.array(lat) * 1e3) | {"n": len(lat)}


def bench_ik(n: int) -> dict:
    """IK solve time and success on ``n`` random reachable poses of panda_hand, ours beside
    PyBullet's calculateInverseKinematics on the same poses and seeds.  Success: position
    error <= 0.1 mm, orientation error <= 0.1 deg, and the solution inside the FCI limits."""
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

    from ..panda.kinematics import PandaKinematics, matrix_to_quaternion, rotation_log
    from ..panda.limits import FCI_LIMITS, START_POSE
    from ..robot.description import panda_urdf_path

    kin = PandaKinematics()
    rng = np.random.default_rng(7)
    lo, hi = FCI_LIMITS.q_min, FCI_LIMITS.q_max
    qs = rng.uniform(lo, hi, size=(n, 7))

    def ok(q, target):
        q = np.asarray(q, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)):
            return False
        T = kin.pose("panda_hand", q)
        pos = np.linalg.norm(T[:3, 3] - target[:3, 3])
        ang = np.linalg.norm(rotation_log(T[:3, :3].T @ target[:3, :3]))
        return pos <= 1e-4 and math.degrees(ang) <= 0.1

    client = BulletClient(connection_mode=pybullet.DIRECT)
    robot = client.loadURDF(panda_urdf_path(), useFixedBase=True)
    index = {client.getJointInfo(robot, i)[12].decode(): i for i in range(client.getNumJoints(robot))}
    hand = index["panda_hand"]
    arm = [index[f"panda_link{i}"] for i in range(1, 8)]
    movable = [i for i in range(client.getNumJoints(robot)) if client.getJointInfo(robot, i)[2] != pybullet.JOINT_FIXED]
    out = {}
    try:
        for seed_name in ("seed = solution + U(-0.2, 0.2) rad", "seed = start pose"):
            ours_t, ours_ok, pb_t, pb_ok = [], 0, [], 0
            for q in qs:
                target = kin.pose("panda_hand", q)
                seed = (np.clip(q + rng.uniform(-0.2, 0.2, 7), lo, hi) if seed_name.startswith("seed = solution")
                        else START_POSE.copy())
                t0 = time.perf_counter()
                res = kin.solve_ik(target, seed, "panda_hand", timeout=0.05)
                ours_t.append(time.perf_counter() - t0)
                ours_ok += bool(res.success) and ok(res.q, target)
                for i, j in enumerate(arm):
                    client.resetJointState(robot, j, seed[i])
                quat = matrix_to_quaternion(target[:3, :3])  # (x, y, z, w)
                t0 = time.perf_counter()
                sol = client.calculateInverseKinematics(robot, hand, target[:3, 3].tolist(), list(quat),
                                                        maxNumIterations=100, residualThreshold=1e-6)
                pb_t.append(time.perf_counter() - t0)
                q_pb = [sol[movable.index(j)] for j in arm]
                pb_ok += ok(q_pb, target)
            out[seed_name] = {
                "ours": percentiles(np.array(ours_t) * 1e3) | {"success": ours_ok / n},
                "pybullet": percentiles(np.array(pb_t) * 1e3) | {"success": pb_ok / n},
            }
    finally:
        client.disconnect()
    return out


def bench_node(seconds: float, launch_args=(), camera_topics=(), speed: float = 0.0, move: bool = True) -> dict:
    """The real franka_control node in simulated time (``speed`` 0: as fast as possible, /clock
    published) with the trapezoid controller moving (``move``; else the arm rests at the start
    pose): simulated seconds per wall second, read from /clock.  With ``camera_topics``, also the
    frames arriving on each (subscribed as RViz would)."""
    import rospy
    from rosgraph_msgs.msg import Clock

    from .demo import RosSession

    log = os.path.join(ROOT, ".ws", "bench_node_roslaunch.log")
    args = ["sim_time:=true", f"speed:={speed:g}", *launch_args]
    with RosSession("joint_position_controller.launch", args, log) as session:
        problem = session.bring_up("franka_bench")
        if problem:
            raise RuntimeError(f"bench: {problem}; see {log}")
        frames = {t: [] for t in camera_topics}
        subs = []
        if camera_topics:
            import rostopic

            for topic in camera_topics:
                cls = rostopic.get_topic_class(topic, blocking=True)[0]
                subs.append(rospy.Subscriber(topic, cls, lambda m, t=topic: frames[t].append(m.header.stamp.to_sec()),
                                             queue_size=2))
            for topic in camera_topics:  # the renderer is up
                rospy.wait_for_message(topic, rospy.AnyMsg, timeout=120.0)
        pub = rospy.Publisher("/franka_robot/teleop_cmd", _joint_state([], [], []).__class__, queue_size=1,
                              latch=True)
        if move:
            pub.publish(_joint_state(JOINT_NAMES, [1.5, 0.5, 1.5, -0.5, 1.5, 3.0, 1.5], [0.1] * 7))
        pid = _node_pid("/franka_control")
        c0 = rospy.wait_for_message("/clock", Clock, timeout=30.0).clock.to_sec()
        cpu0 = _cpu_seconds(pid)
        n0 = {t: len(v) for t, v in frames.items()}
        w0 = time.perf_counter()
        time.sleep(seconds)
        c1 = rospy.wait_for_message("/clock", Clock, timeout=30.0).clock.to_sec()
        cpu1 = _cpu_seconds(pid)
        w1 = time.perf_counter()
        counts = {t: len(v) - n0[t] for t, v in frames.items()}
        rospy.signal_shutdown("bench done")
    out = {"speed": (c1 - c0) / (w1 - w0), "wall": w1 - w0, "sim": c1 - c0,
           "cpu_per_sim_s": (cpu1 - cpu0) / max(c1 - c0, 1e-9)}
    out["frames"] = {t: {"wall_hz": n / (w1 - w0), "sim_hz": n / max(c1 - c0, 1e-9)} for t, n in counts.items()}
    return out


def _node_pid(name: str) -> int:
    """Process id of a ROS node, from its XML-RPC API."""
    import xmlrpc.client

    import rosgraph

    uri = rosgraph.Master("/franka_bench").lookupNode(name)
    _, _, pid = xmlrpc.client.ServerProxy(uri).getPid("/franka_bench")
    return int(pid)


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process, all its threads (s)."""
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


CAMERA_TOPICS = ("/camera/color/image_raw", "/camera/depth/image_rect_raw", "/camera/depth/color/points")


def bench_render(frames: int) -> dict:
    """In-process cost of one camera frame (default config and scene, the arm at the start pose,
    where the table fills both pictures): the two renders, and the depth processing plus the
    coloured point cloud, CPU ms; the colour render also with every link of the arm drawn (what
    hiding the links the imager cannot see saves), and a whole frame of a scene that has not moved
    (the renders reused, what the arm at rest costs)."""
    from ..hardware.scene import default_scene_path, load_scene
    from ..sensors import camera_model as cm
    from ..sensors.camera_config import load_camera_config
    from ..sensors.renderer import CameraRenderer, DepthProcessor

    cfg = load_camera_config()
    parts = {"colour render": [], "depth render": [], "depth processing + point cloud": [],
             "colour render, every link drawn": [], "a frame of a still scene (both renders reused)": []}
    with CameraRenderer(cfg, load_scene(default_scene_path())) as r:
        proc = DepthProcessor(cfg, r.depth_intr)
        color_T_depth = np.linalg.inv(r.parent_T_color) @ r.parent_T_depth
        pc = time.process_time  # this process's CPU: what the frame costs, whatever else the machine runs
        for _ in range(frames):
            r.reuse = False  # every render made: what a frame costs while the scene moves
            r.cull = True
            a = pc()
            color = r.render_color()
            b = pc()
            depth = r.render_depth()
            c = pc()
            z = proc.millimetres(depth.depth) * 1e-3
            cm.colored_point_cloud(z, r.depth_intr, color.rgb, r.color_intr, color_T_depth)
            d = pc()
            r.cull = False
            r.render_color()
            e = pc()
            parts["colour render"].append(b - a)
            parts["depth render"].append(c - b)
            parts["depth processing + point cloud"].append(d - c)
            parts["colour render, every link drawn"].append(e - d)
            r.reuse, r.cull = True, True
            r.render_color()
            r.render_depth()  # the pictures to reuse
            f = pc()
            color = r.render_color()
            depth = r.render_depth()
            z = proc.millimetres(depth.depth) * 1e-3
            cm.colored_point_cloud(z, r.depth_intr, color.rgb, r.color_intr, color_T_depth)
            parts["a frame of a still scene (both renders reused)"].append(pc() - f)
    out = {k: percentiles(np.array(v) * 1e3) for k, v in parts.items()}
    frame = sum(out[k]["median"] for k in ("colour render", "depth render", "depth processing + point cloud"))
    out["frame_ms"] = frame
    return out


def bench_camera(seconds: float, pairs: int) -> dict:
    """The node's simulated-time speed with the wrist camera off and on (camera:=true, every
    stream subscribed), ``pairs`` alternating runs of each, then the camera's frame rate in real
    time with the arm at rest at the start pose (the table fills both pictures: the costly view).
    rospy joins one master per process, so each run is a child process (``--child``)."""
    import json

    runs = {"off": [], "on": [], "rest": []}
    load = " / ".join(f"{x:.1f}" for x in os.getloadavg())
    for mode in ("off", "on") * pairs + ("rest",):
        cmd = [sys.executable, "-m", "franka_robot_controller_pi.evaluation.bench", "--child", mode,
               "--node-seconds", str(seconds)]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 300)
        line = next((ln for ln in done.stdout.splitlines()[::-1] if ln.startswith("{")), None)
        if done.returncode != 0 or line is None:
            raise RuntimeError(f"bench: camera {mode} run failed: {done.stderr[-2000:]}")
        runs[mode].append(json.loads(line))
    rest = runs.pop("rest")[0]
    off = float(np.mean([r["speed"] for r in runs["off"]]))
    on = float(np.mean([r["speed"] for r in runs["on"]]))
    cpu = {m: float(np.mean([r["cpu_per_sim_s"] for r in runs[m]])) for m in runs}
    # Each pair ran back to back: the median of the pairs' ratios is less exposed to the load
    # other processes put on the machine over minutes than the ratio of the means.
    pair_ratio = float(np.median([b["speed"] / a["speed"] for a, b in zip(runs["off"], runs["on"])]))
    frames = {t: {k: float(np.mean([r["frames"][t][k] for r in runs["on"]])) for k in ("wall_hz", "sim_hz")}
              for t in CAMERA_TOPICS}
    load_end = " / ".join(f"{x:.1f}" for x in os.getloadavg())
    cpu_ratio = float(np.median([b["cpu_per_sim_s"] / a["cpu_per_sim_s"] for a, b in zip(runs["off"], runs["on"])]))
    return {"off": off, "on": on, "ratio": on / off, "pair_ratio": pair_ratio, "cpu": cpu, "cpu_pair_ratio": cpu_ratio,
            "runs": runs, "load": load, "load_end": load_end, "frames": frames, "seconds": seconds, "pairs": pairs,
            "rest": {"speed": rest["speed"], "frames": rest["frames"]}, "render": bench_render(20)}


CAMERA_SECTION_TITLE = "## Wrist camera"


def camera_section(cam: dict) -> str:
    """The BENCHMARKS.md section of :func:`bench_camera`'s results."""
    fmt = lambda d: f"{d['median']:.1f} | {d['p99']:.1f} | {d['max']:.1f}"  # noqa: E731
    lines = [
        CAMERA_SECTION_TITLE,
        "",
        f"The franka_control node in simulated time as fast as possible (trapezoid moving 7 joints, default scene) "
        f"with `camera:=false` and `camera:=true` (colour, depth and point cloud subscribed, as RViz does), "
        f"{cam['pairs']} alternating pairs of runs of {cam['seconds']:g} s each. The camera renders in its own "
        f"process (nice 10, SCHED_IDLE); the loop's speed with it should stay within 10 % of the speed without it. "
        f"Load average (1 / 5 / 15 min) at the start: {cam['load']}, at the end: {cam.get('load_end', '?')} "
        f"(other engineers' work included). Regenerate this section alone with "
        f"`./env.sh python -m franka_robot_controller_pi.evaluation.bench --only camera`.",
        "",
        "| measure | value | goal |",
        "|---|---|---|",
        f"| node speed, camera off | {cam['off']:.2f}x | |",
        f"| node speed, camera on | {cam['on']:.2f}x | |",
        f"| on / off, means | {cam['ratio']:.3f} | ≥ 0.90 |",
        f"| on / off, median of the back-to-back pairs | {cam['pair_ratio']:.3f} | ≥ 0.90 |",
        f"| runs off / on | {_speeds(cam['runs']['off'])} / {_speeds(cam['runs']['on'])} | |",
        f"| franka_control's CPU time per simulated second, camera off / on, means (less sensitive to the machine's "
        f"other load than the speed) | {cam['cpu']['off']:.3f} / {cam['cpu']['on']:.3f} s | on ≤ 1.1 x off |",
    ]
    if "cpu_pair_ratio" in cam:
        lines.append(f"| franka_control's CPU time per simulated second, on / off, median of the pairs | "
                     f"{cam['cpu_pair_ratio']:.3f} | ≤ 1.1 |")
    for topic, f in cam["frames"].items():
        lines.append(f"| `{topic}` frames per wall second / per simulated second | {f['wall_hz']:.2f} / "
                     f"{f['sim_hz']:.2f} | 15 per simulated second when rendering keeps up |")
    if "rest" in cam:
        for topic, f in cam["rest"]["frames"].items():
            lines.append(f"| `{topic}` frames per second in real time (speed 1, {cam['rest']['speed']:.2f}x achieved), "
                         f"the arm at rest at the start pose, the table filling the pictures | {f['wall_hz']:.2f} "
                         f"| 15 |")
    render = cam["render"]
    lines += [
        "",
        "Cost of one frame in-process, CPU ms (640x480 colour and depth, PyBullet's TinyRenderer, default scene, the "
        "arm at the start pose, where the table fills both pictures; the frames per wall second above depend on what "
        "the camera sees as the arm moves):",
        "",
        "| part | median | p99 | max |",
        "|---|---|---|---|",
    ]
    for part, d in render.items():
        if isinstance(d, dict):
            lines.append(f"| {part} | {fmt(d)} |")
    if "frame_ms" in render:
        lines += ["", f"One frame (both renders and the processing) is {render['frame_ms']:.0f} ms of CPU at the start "
                  f"pose: at most {1000.0 / render['frame_ms']:.1f} frames per second with a whole core to itself."]
    lines.append("")
    return "\n".join(lines)


def replace_section(text: str, title: str, new_section: str) -> str:
    """``text`` (BENCHMARKS.md) with the section headed ``title`` replaced by ``new_section`` (up to the next
    ``## `` heading), or ``new_section`` appended."""
    start = text.find(title + "\n")
    if start < 0:
        return text.rstrip("\n") + "\n\n" + new_section
    end = text.find("\n## ", start + len(title))
    rest = "" if end < 0 else text[end + 1:]
    return text[:start] + new_section.rstrip("\n") + "\n" + ("\n" + rest if rest else "")


def machine() -> str:
    try:
        cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")), "")
    except OSError:
        cpu = platform.processor()
    return f"{platform.node()}: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def report_header(title: str, make_target: str, module: str, load: str) -> list:
    """The first lines of a measurement report: title, who wrote it when at which commit, the
    machine and its load average when the run started."""
    return [
        f"# {title}",
        "",
        f"Written by `make {make_target}` (`python -m franka_robot_controller_pi.evaluation.{module}`) on "
        f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, commit `{commit()}`.",
        f"Machine: {machine()}; load average when it started: {load}.",
        "",
    ]


def commit() -> str:
    try:
        rev = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True).stdout.strip()
        return rev + ("+local changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _speeds(runs) -> str:
    return " ".join(f"{r['speed']:.2f}x" for r in runs)


#: Issue 13's machine: its bare engine made 47x real time (21 µs a step); its goals there, 20x in-process and
#: 15x through the node, are these costs per simulated millisecond in bare engine steps.
ISSUE_BARE_SPEED = 47.0
GOAL_INPROCESS, GOAL_NODE = 20.0, 15.0


def engine_steps(speed: float, bare_us: float) -> float:
    """Wall time per simulated millisecond at ``speed`` (x real time), in bare engine steps of ``bare_us``."""
    return 1000.0 / (speed * bare_us)


def ratio_rows(inprocess_speed: float, node: dict, bare_us: float) -> list:
    """The speed goals as the issue's ratio: the cost of a simulated millisecond in bare engine steps
    of the same run, beside what 20x and 15x were on issue 13's machine."""
    inproc_goal, node_goal = ISSUE_BARE_SPEED / GOAL_INPROCESS, ISSUE_BARE_SPEED / GOAL_NODE
    rows = [
        f"| wall time per simulated ms in bare engine steps, in-process loop (20x on issue 13's machine, whose bare "
        f"engine made {ISSUE_BARE_SPEED:g}x) | {engine_steps(inprocess_speed, bare_us):.2f} | ≤ {inproc_goal:.2f} |",
        f"| wall time per simulated ms in bare engine steps, the node (15x there) | "
        f"{engine_steps(node['speed'], bare_us):.2f} | ≤ {node_goal:.2f} |"]
    if node.get("cpu_per_sim_s"):
        rows.append(f"| the node's CPU time per simulated ms (all its threads) in bare engine steps | "
                    f"{node['cpu_per_sim_s'] * 1e3 / bare_us:.2f} | ≤ {node_goal:.2f} |")
    return rows


def report(res: dict, args) -> str:
    c, r, m, lat = res["cycle"], res["realtime"], res["manager"], res["latency"]
    fmt = lambda d: f"{d['median']:.1f} | {d['p99']:.1f} | {d['max']:.1f}"  # noqa: E731
    lines = [
        "# Benchmarks",
        "",
        f"Written by `make bench` (`python -m franka_robot_controller_pi.evaluation.bench`) on "
        f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, commit `{commit()}`.",
        f"Machine: {machine()}.",
        "These are measurements on a shared, noisy machine; goals are stated beside them and are not test assertions.",
        "",
        "## Loop speed and cycle cost",
        "",
        f"Simulated time, as fast as possible, trapezoid controller moving all 7 joints and the state controller "
        f"running, {args.cycles} cycles:",
        "",
        "| measure | value | goal |",
        "|---|---|---|",
        f"| speed relative to real time, in-process loop | {c['speed']:.2f}x | ≥ 20x |",
        f"| speed relative to real time, the franka_control node (speed:=0, /clock published, "
        f"state controller and trapezoid moving 7 joints; {res['node']['wall']:.0f} s) | "
        f"{res['node']['speed']:.2f}x | ≥ 15x |",
        *([f"| bare engine (PyBullet step + joint read under torque control, in blocks alternating with the "
           f"cycle's), median µs | "
           f"{res['bare']['median']:.1f} | |",
           f"| cycle median / bare engine median | {c['cycle']['median'] / res['bare']['median']:.2f}x | ≤ 2.5x |",
           *ratio_rows(c["speed"], res["node"], res["bare"]["median"])]
          if "bare" in res else []),
        f"| real-time loop: scheduling; the vCPU's idle polling | {r.get('scheduling', '?')}; "
        f"{r.get('idle_polling', '?')} | as the node in real time |",
        f"| real-time loop achieved rate ({args.seconds:g} s) | {r['rate']:.1f} Hz | mean 1000 Hz |",
        f"| real-time period p50 / p99 / max | {r['period_ms']['median']:.3f} / {r['period_ms']['p99']:.3f} / "
        f"{r['period_ms']['max']:.3f} ms | |",
        f"| real-time period deviation from 1 ms p50 / p99 / max | {r['deviation_ms']['median']:.3f} / "
        f"{r['deviation_ms']['p99']:.3f} / {r['deviation_ms']['max']:.3f} ms | p99 ≤ 0.3 ms |",
        f"| real-time cycles longer than 2 ms | {r['overruns']} | |",
        f"| robot milliseconds without a command (late cycles, stepped as lost packets) | {r['missed']} | |",
        f"| reflexes during the real-time run | {r['reflexes']} | 0 |",
        "",
        "Cost of one cycle, µs:",
        "",
        "| part | median | p99 | max |",
        "|---|---|---|---|",
    ]
    for part in ("read", "update", "write", "step", "cycle"):
        lines.append(f"| {part} | {fmt(c[part])} |")
    if "hand" in res:
        lines += [
            "",
            f"The Franka Hand's share (hardware read + write + step, no controller, {args.cycles} cycles each; "
            "`hand` is `FrankaHand.update` alone, inside the step), µs:",
            "",
            "| case | cycle median | cycle p99 | hand median | hand p99 | hand max |",
            "|---|---|---|---|---|---|",
        ]
        for case, d in res["hand"].items():
            lines.append(f"| {case} | {d['cycle']['median']:.1f} | {d['cycle']['p99']:.1f} | {d['hand']['median']:.2f} "
                         f"| {d['hand']['p99']:.2f} | {d['hand']['max']:.1f} |")
    lines += ["", *camera_section(res["camera"]).rstrip("\n").split("\n")]
    lines += [
        "",
        "## Controller manager",
        "",
        "`ControllerManager.update` (manager plus controllers) per cycle on the ideal fake hardware, µs "
        "(goal ≤ 100 µs):",
        "",
        "| running | median | p99 | max |",
        "|---|---|---|---|",
    ]
    for label, d in m.items():
        lines.append(f"| {label} | {fmt(d)} |")
    lines += [
        "",
        "## Teleop latency",
        "",
        f"From a teleop JointState reaching the controller's subscriber callback to the first cycle whose "
        f"position command changed, real-time pacing, {lat['n']} trials, ms (the ROS transport is not included; "
        f"rospy adds its own delivery time on top):",
        "",
        "| median | p99 | max |",
        "|---|---|---|",
        f"| {lat['median']:.3f} | {lat['p99']:.3f} | {lat['max']:.3f} |",
        "",
        "## Inverse kinematics",
        "",
        f"{args.ik} random configurations inside the FCI limits; target = FK of panda_hand; success = position "
        "error ≤ 0.1 mm, orientation error ≤ 0.1°, solution inside the FCI limits. Ours: "
        "`PandaKinematics.solve_ik` (50 ms budget, restarts). PyBullet: `calculateInverseKinematics` "
        "(100 iterations, started from the same seed). Solve time in ms (goal: our median ≤ 2 ms).",
        "",
        "| seed | solver | success | median | p99 | max |",
        "|---|---|---|---|---|---|",
    ]
    for seed_name, by in res["ik"].items():
        for solver, d in by.items():
            lines.append(f"| {seed_name} | {solver} | {100 * d['success']:.1f} % | {d['median']:.3f} | "
                         f"{d['p99']:.3f} | {d['max']:.3f} |")
    lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "BENCHMARKS.md"))
    ap.add_argument("--cycles", type=int, default=10000, help="cycles for the cycle-cost and manager figures")
    ap.add_argument("--seconds", type=float, default=60.0, help="duration of the real-time loop run (the issue: 60 s)")
    ap.add_argument("--trials", type=int, default=200, help="teleop latency trials")
    ap.add_argument("--ik", type=int, default=1000, help="IK poses")
    ap.add_argument("--node-seconds", type=float, default=10.0, help="wall seconds of the node speed run")
    ap.add_argument("--only", choices=["controllers", "camera"],
                    help="measure one section and replace it in the existing --out file")
    ap.add_argument("--camera-pairs", type=int, default=4, help="camera off/on run pairs")
    ap.add_argument("--child", choices=("off", "on", "rest"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.only == "controllers":
        from . import controller_runs

        print("bench: trajectory and example controllers ...", flush=True)
        new = controller_runs.section(controller_runs.measure_all())
        old = open(args.out).read() if os.path.isfile(args.out) else "# Benchmarks\n"
        with open(args.out, "w") as fh:
            fh.write(controller_runs.replace_section(old, new))
        print(new)
        print(f"bench: updated {args.out}")
        return 0
    if (args.cycles < 100 or not (0.5 <= args.seconds <= 600) or args.trials < 1 or args.ik < 1
            or args.camera_pairs < 1):
        print("bench: need --cycles >= 100, 0.5 <= --seconds <= 600, --trials >= 1, --ik >= 1, --camera-pairs >= 1",
              file=sys.stderr)
        return 2
    if args.only == "camera" and not args.child:
        print(f"bench: the node with the wrist camera off and on ({args.camera_pairs} pairs) ...", flush=True)
        new = camera_section(bench_camera(args.node_seconds, args.camera_pairs))
        old = open(args.out).read() if os.path.isfile(args.out) else "# Benchmarks\n"
        with open(args.out, "w") as fh:
            fh.write(replace_section(old, CAMERA_SECTION_TITLE, new))
        print(new)
        print(f"bench: updated {args.out}")
        return 0
    if args.child:
        import json

        if args.child == "rest":  # real time, the arm at rest at the start pose: the table fills the pictures
            out = bench_node(args.node_seconds, ["camera:=true"], CAMERA_TOPICS, speed=1.0, move=False)
        else:
            on = args.child == "on"
            out = bench_node(args.node_seconds, [f"camera:={'true' if on else 'false'}"], CAMERA_TOPICS if on else ())
        print(json.dumps(out))
        return 0
    res = {}
    print("bench: cycle cost and simulated-time speed ...", flush=True)
    res["cycle"], res["bare"] = bench_cycle(args.cycles)
    print("bench: the Franka Hand's share of the cycle ...", flush=True)
    res["hand"] = bench_hand(args.cycles)
    print("bench: the franka_control node in simulated time ...", flush=True)
    res["node"] = bench_node(args.node_seconds)
    print("bench: the node with the wrist camera off and on ...", flush=True)
    res["camera"] = bench_camera(args.node_seconds, args.camera_pairs)
    print("bench: real-time loop ...", flush=True)
    res["realtime"] = bench_realtime(args.seconds)
    print("bench: controller manager ...", flush=True)
    res["manager"] = bench_manager(args.cycles)
    print("bench: teleop latency ...", flush=True)
    res["latency"] = bench_teleop_latency(args.trials)
    print("bench: inverse kinematics ...", flush=True)
    res["ik"] = bench_ik(args.ik)
    print("bench: trajectory and example controllers ...", flush=True)
    from . import controller_runs

    text = report(res, args) + "\n" + controller_runs.section(controller_runs.measure_all())
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as fh:
        fh.write(text)
    print(text)
    print(f"bench: wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
