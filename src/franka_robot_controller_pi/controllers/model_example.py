"""ModelExampleController (instance model_example_controller), as franka_example_controllers: once
a second it logs what the model interface gives at the current state -- mass matrix, Coriolis
and gravity vectors, the pose of joint 4, the body Jacobian of joint 4 and the zero Jacobian of
the end effector -- each as one line ``name :[a,b,...]`` (matrices column-major, as franka's
arrays, 6 significant digits as franka_ros prints them).  It claims nothing, so it runs beside
any other controller.

The same values in full double precision, with the state they belong to (q, dq) and the pose,
zero and body Jacobian of every franka::Frame, go to ``~model``
(franka_robot_controller_pi/FrankaModel, latched) at ``publish_rate``: what a client compares
with its own model.

Interfaces: FrankaModelInterface and FrankaStateInterface (``<arm_id>_model``, ``<arm_id>_robot``).
The values are computed in the loop when a trigger fires; the log lines and messages are written
by background threads.  Parameters: ``arm_id`` (panda), ``rate`` (log lines, Hz, 1),
``publish_rate`` (``~model``, Hz, 1; 0: not published).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..control.controller_interface import ControllerBase
from ..hardware.franka_model import Frame, body_jacobian
from ..hardware.hardware_interface import FrankaModelInterface, FrankaStateInterface
from .base import (
    BackgroundLogger,
    BackgroundPublisher,
    franka_handle,
    load_message,
    param_float,
    param_str,
    ros_time,
    rospy_connections,
)

LOGGER = logging.getLogger("franka_robot_controller_pi.controllers")
JOINT4 = "panda_joint4"  # franka::Frame::kJoint4
END_EFFECTOR = "panda_EE"
#: The frames of ``~model``: franka::Frame's order.
FRAMES = Frame.ALL


@dataclass(frozen=True)
class ModelSnapshot:
    time: float
    mass: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray
    joint_pose: np.ndarray
    joint4_body_jacobian: np.ndarray
    joint_zero_jacobian: np.ndarray


@dataclass(frozen=True)
class ModelSample:
    """One ``~model`` message's values: the state and the model at it, every frame."""

    time: float
    q: np.ndarray
    dq: np.ndarray
    mass: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray
    poses: tuple
    zero_jacobians: tuple


def _array(a: np.ndarray) -> str:
    flat = np.asarray(a, dtype=float).flatten(order="F")
    return "[" + ",".join(f"{x:.6g}" for x in flat) + "]"


def format_snapshot(s: ModelSnapshot) -> str:
    return "\n".join([
        "-------------------------------------------------------------------------------------------",
        f"mass :{_array(s.mass)}",
        f"coriolis: {_array(s.coriolis)}",
        f"gravity :{_array(s.gravity)}",
        f"joint_pose :{_array(s.joint_pose)}",
        f"joint4_body_jacobian :{_array(s.joint4_body_jacobian)}",
        f"joint_zero_jacobian :{_array(s.joint_zero_jacobian)}",
        "-------------------------------------------------------------------------------------------",
    ])


def _column_major(matrices) -> list:
    return np.concatenate([np.asarray(m, dtype=float).flatten(order="F") for m in matrices]).tolist()


def model_message(msg_cls, s: ModelSample):
    """The FrankaModel message of a sample (built in the publisher's thread; the body Jacobians
    are the zero Jacobians in each frame's axes, as FrankaModel.body_jacobian computes them)."""
    msg = msg_cls()
    msg.header.stamp = ros_time(s.time)
    msg.header.frame_id = "panda_link0"
    msg.q, msg.dq = s.q.tolist(), s.dq.tolist()
    msg.mass = s.mass.flatten(order="F").tolist()
    msg.coriolis, msg.gravity = s.coriolis.tolist(), s.gravity.tolist()
    msg.frames = list(FRAMES)
    msg.poses = _column_major(s.poses)
    msg.zero_jacobians = _column_major(s.zero_jacobians)
    msg.body_jacobians = _column_major(body_jacobian(J, T[:3, :3]) for J, T in zip(s.zero_jacobians, s.poses))
    return msg


class _Trigger:
    """Fires at ``rate`` Hz of the controller's time (never more than once per cycle).  A cycle
    within EPSILON of the due time counts as due: the loop's time and the due times are sums of
    floats, and without it a sample would now and then come one cycle late (11 ms, then 9 ms)."""

    EPSILON = 1e-6  # s, far below a cycle

    def __init__(self, rate: float):
        self.rate = rate
        self.next = 0.0

    def start(self, time: float) -> None:
        self.next = time

    def fire(self, time: float) -> bool:
        if self.rate <= 0.0 or time < self.next - self.EPSILON:
            return False
        self.next += 1.0 / self.rate
        if self.next <= time:
            self.next = time + 1.0 / self.rate
        return True


class ModelExampleController(ControllerBase):
    interfaces = (FrankaModelInterface, FrankaStateInterface)

    def __init__(self):
        super().__init__()
        self.last: ModelSnapshot = None
        self.last_sample: ModelSample = None
        self._log_trigger = _Trigger(1.0)
        self._pub_trigger = _Trigger(0.0)
        self._pub = None

    def init(self, robot_hw, root_nh, controller_nh) -> None:
        arm_id = param_str(controller_nh, "arm_id", "panda")
        self.rate = param_float(controller_nh, "rate", 1.0, 0.0, 1000.0)
        self.publish_rate = param_float(controller_nh, "publish_rate", 1.0, 0.0, 1000.0, lo_open=False)
        self.model_handle = franka_handle(robot_hw, controller_nh, FrankaModelInterface, "model", arm_id)
        self.state_handle = franka_handle(robot_hw, controller_nh, FrankaStateInterface, "robot", arm_id)
        self.logger = BackgroundLogger(LOGGER, format_snapshot, f"{self.name or 'model_example'}_log")
        self._log_trigger = _Trigger(self.rate)
        # Simulated time: every sample at publish_rate reaches the subscribers (the loop waits for
        # the publisher, as franka_state_controller does); real time: never wait.
        sim_time = bool(root_nh.get_param("/use_sim_time", False)) if root_nh.has_param("/use_sim_time") else False
        self._msg_cls = load_message("franka_robot_controller_pi/FrankaModel")
        if self._msg_cls is not None and self.publish_rate > 0.0:
            self._pub = controller_nh.advertise("model", self._msg_cls, queue_size=100 if sim_time else 1, latch=True)
        self._pub_trigger = _Trigger(self.publish_rate)
        self.publisher = BackgroundPublisher(self._publish, f"{self.name or 'model_example'}_model",
                                             lossless=8 if sim_time else 0,
                                             backlog=lambda: rospy_connections(self._pub))

    def _publish(self, sample: ModelSample) -> None:
        if self._pub is not None:
            self._pub.publish(model_message(self._msg_cls, sample))

    def starting(self, time: float) -> None:
        self._log_trigger.start(time)
        self._pub_trigger.start(time)
        self.logger.start()
        self.publisher.start()

    def update(self, time: float, period: float) -> None:
        log = self._log_trigger.fire(time)
        sample = self._pub_trigger.fire(time)
        if not (log or sample):
            return
        m = self.model_handle
        mass, coriolis, gravity = m.get_mass(), m.get_coriolis(), m.get_gravity()
        if log:
            self.last = ModelSnapshot(float(time), mass, coriolis, gravity, m.get_pose(JOINT4),
                                      m.get_body_jacobian(JOINT4), m.get_zero_jacobian(END_EFFECTOR))
            self.logger.submit(self.last)
        if sample:
            rs = self.state_handle.get_robot_state()
            self.last_sample = ModelSample(
                float(time), np.array(rs.q, dtype=float), np.array(rs.dq, dtype=float), mass, coriolis, gravity,
                tuple(m.get_pose(f) for f in FRAMES), tuple(m.get_zero_jacobian(f) for f in FRAMES))
            self.publisher.submit(self.last_sample)

    def stopping(self, time: float) -> None:
        self.logger.stop()
        self.publisher.stop()

    def aborting(self, time: float) -> None:
        self.stopping(time)
