"""``make demo``: the trapezoid controller on the simulated Panda, driven by commands.txt.

Starts ``joint_position_controller.launch`` in simulated time on a private ROS master,
sends every block of ``config/commands.txt`` with ``teleop_cmd --all --wait`` (each block
after the previous one is reached), prints the teleop's table (joint, requested, reached,
speed, time: the motion's duration, from the controller taking the goal to its arrival),
records ``/joint_states`` and writes a CSV and a PNG plot of the joint positions and
velocities over time (from just before the first motion) to ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time

from ..paths import SOURCE_ROOT

PKG = "franka_robot_controller_pi"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RosSession:
    """A roslaunch of this package on a private master; stops it (SIGINT, then kill) on exit."""

    def __init__(self, launch_file: str, args: list, log_path: str):
        self.port = free_port()
        self.env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{self.port}", ROS_IP="127.0.0.1")
        self.env.pop("ROS_HOSTNAME", None)
        self._log = open(log_path, "w")  # noqa: SIM115 - closed in __exit__
        # The file by its path: the package's name alone is ambiguous (examples/franka_paper_launch has
        # launch files of the same names inside this package's directory).
        path = launch_file if os.path.isabs(launch_file) else os.path.join(SOURCE_ROOT, "launch", launch_file)
        self._cmd = ["roslaunch", "-p", str(self.port), path, *args]

    def __enter__(self) -> RosSession:
        os.environ.update({k: self.env[k] for k in ("ROS_MASTER_URI", "ROS_IP")})
        os.environ.pop("ROS_HOSTNAME", None)
        self.proc = subprocess.Popen(self._cmd, env=self.env, stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        return self

    def wait_for_master(self, timeout: float = 30.0) -> bool:
        import rosgraph

        master = rosgraph.Master("/franka_demo", master_uri=self.env["ROS_MASTER_URI"])
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                return False
            if master.is_online():
                return True
            time.sleep(0.1)
        return False

    def bring_up(self, node_name: str, controller: str = "joint_position_controller_pi"):
        """Wait for the launch's master, make this process the ROS node ``node_name`` (anonymous)
        and wait until ``controller`` runs: None when all is up, else what did not come up."""
        import rospy

        if not self.wait_for_master():
            return "roslaunch did not come up"
        rospy.init_node(node_name, anonymous=True, disable_signals=True)
        if not wait_for_controller(controller):
            return f"{controller} did not start within 60 s"
        return None

    def run(self, *cmd, timeout=600.0) -> subprocess.CompletedProcess:
        return subprocess.run(list(cmd), env=self.env, capture_output=True, text=True, timeout=timeout)

    def __exit__(self, *exc) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                # roslaunch starts each node in a session of its own and escalates itself (SIGINT, 15 s,
                # SIGTERM, 2 s, SIGKILL): killing roslaunch before then leaves a slow node running orphaned.
                self.proc.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._log.close()


def wait_for_controller(name: str, timeout: float = 60.0) -> bool:
    import rospy
    from controller_manager_msgs.srv import ListControllers

    end = time.monotonic() + timeout
    srv = "/controller_manager/list_controllers"
    while time.monotonic() < end:
        try:
            rospy.wait_for_service(srv, timeout=max(0.1, end - time.monotonic()))
            states = {c.name: c.state for c in rospy.ServiceProxy(srv, ListControllers)().controller}
            if states.get(name) == "running":
                return True
        except (rospy.ROSException, rospy.ServiceException):
            pass
        time.sleep(0.1)
    return False


class JointRecorder:
    def __init__(self):
        import rospy
        from sensor_msgs.msg import JointState

        self.rows: list = []
        self._lock = threading.Lock()
        self._sub = rospy.Subscriber("/joint_states", JointState, self._cb, queue_size=100)

    def _cb(self, msg) -> None:
        if len(msg.position) >= 7 and len(msg.velocity) >= 7:
            with self._lock:
                self.rows.append((msg.header.stamp.to_sec(), list(msg.position[:7]), list(msg.velocity[:7])))

    def snapshot(self) -> list:
        with self._lock:
            return list(self.rows)


def write_csv(path: str, rows: list) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s"] + [f"q{i}_deg" for i in range(1, 8)] + [f"dq{i}_deg_s" for i in range(1, 8)])
        for t, q, dq in rows:
            w.writerow([f"{t:.4f}"] + [f"{math.degrees(v):.4f}" for v in q] + [f"{math.degrees(v):.4f}" for v in dq])


#: Joint speed (rad/s) above which the arm counts as moving, and the time shown before that.
MOVING_SPEED = 1e-3
LEAD_IN_S = 0.5


def motion_window(rows: list, lead_s: float = LEAD_IN_S, moving: float = MOVING_SPEED) -> list:
    """The rows from ``lead_s`` before the first motion to ``lead_s`` after the last (all rows
    when nothing moves).

    The recording runs while teleop_cmd starts and exits: in simulated time at full speed that
    is many seconds of a resting arm (issue 15: 16 s of flat lead-in in the plot)."""
    moving_times = [t for t, _q, dq in rows if any(abs(v) > moving for v in dq)]
    if not moving_times:
        return list(rows)
    first, last = moving_times[0] - lead_s, moving_times[-1] + lead_s
    return [r for r in rows if first <= r[0] <= last]


def plot(path: str, rows: list, title: str) -> None:
    import matplotlib.pyplot as plt

    fig = figure(rows, title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure(rows: list, title: str):
    """Positions and velocities from just before the first motion; the legend beside the
    axes, so it hides no curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = motion_window(rows)
    t0 = rows[0][0]
    t = [r[0] - t0 for r in rows]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(12, 7), sharex=True)
    for j in range(7):
        ax1.plot(t, [math.degrees(r[1][j]) for r in rows], label=f"panda_joint{j + 1}")
        ax2.plot(t, [math.degrees(r[2][j]) for r in rows], label=f"panda_joint{j + 1}")
    ax1.set_ylabel("position (deg)")
    ax2.set_ylabel("velocity (deg/s)")
    ax2.set_xlabel(f"simulated time (s), from {LEAD_IN_S:g} s before the first motion")
    ax1.set_title(title)
    handles, labels = ax1.get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=9, frameon=False)
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.set_xlim(t[0], t[-1])
    fig.tight_layout(rect=(0.0, 0.0, 0.86, 1.0))
    return fig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="demo", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out/demo", help="directory for demo.csv, demo.png, roslaunch.log")
    ap.add_argument("--file", default=None, help="command file (default: the package's config/commands.txt)")
    ap.add_argument("--speed", type=float, default=0.0, help="simulated-time pace (x real time; 0 = fastest)")
    args = ap.parse_args(argv)
    if not (args.speed >= 0 and math.isfinite(args.speed)):
        print(f"demo: --speed must be >= 0, got {args.speed}", file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    log_path = os.path.join(args.out, "roslaunch.log")
    launch_args = ["sim_time:=true", f"speed:={args.speed}", "publish_rate:=100"]
    print(f"demo: starting the simulated Panda (simulated time, speed {args.speed:g}); log: {log_path}", flush=True)
    with RosSession("joint_position_controller.launch", launch_args, log_path) as session:
        import rospy

        problem = session.bring_up("franka_demo")
        if problem:
            print(f"demo: {problem}; see {log_path}", file=sys.stderr)
            return 1
        recorder = JointRecorder()
        teleop = ["rosrun", PKG, "teleop_cmd", "--file"]
        if args.file:
            teleop.append(args.file)
        teleop += ["--all", "--wait"]
        print("demo: sending every block of commands.txt with teleop_cmd --all --wait", flush=True)
        res = session.run(*teleop)
        rows = recorder.snapshot()
        rospy.signal_shutdown("demo done")
    sys.stdout.write(res.stdout)
    if res.returncode != 0:
        sys.stderr.write(res.stderr)
        print(f"demo: teleop_cmd failed with exit code {res.returncode}", file=sys.stderr)
        return 1
    if len(rows) < 2:
        print("demo: no joint states were recorded", file=sys.stderr)
        return 1
    csv_path = os.path.join(args.out, "demo.csv")
    png_path = os.path.join(args.out, "demo.png")
    write_csv(csv_path, rows)
    plot(png_path, rows, "Trapezoid controller (joint_position_controller_pi), config/commands.txt")
    print(f"demo: wrote {csv_path} and {png_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
