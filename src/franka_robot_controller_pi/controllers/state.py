"""FrankaStateController: publishes the robot state, as franka_state_controller.

* ``/joint_states`` (sensor_msgs/JointState): name, position, velocity, effort of the 7 arm
  joints, from the JointStateInterface, followed by those of ``extra_joint_names`` the hardware
  has (the Franka Hand's fingers; on the real robot joint_state_publisher merges them in).
* ``/franka_state_controller/franka_states`` (franka_msgs/FrankaState, when the
  generated message is available): every field of the FrankaStateInterface's robot state;
  4x4 transforms and 3x3 inertias column-major; current_errors / last_motion_errors as Errors
  messages.
* ``/franka_state_controller/F_ext`` (geometry_msgs/WrenchStamped, frame ``<arm_id>_K``): the
  estimated external wrench K_F_ext_hat_K, as franka_ros' state controller publishes it.

Claims nothing.  Publishes at ``publish_rate`` (Hz, default 30) of the controller's time:
update() copies a snapshot every 1/publish_rate s and hands it to a background thread (through
a RealtimeBuffer) that builds and publishes the messages, so update() never blocks.  The
thread starts in starting() and stops in stopping().  Header stamps are the ``time`` passed to
update().

Parameters: joint_names (the 7 arm joints), arm_id (panda: state resource <arm_id>_robot),
publish_rate (Hz, (0, 1000]), extra_joint_names (optional list; names the JointStateInterface
lacks, e.g. the fingers without the hand, are left out).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..control.controller_interface import ControllerBase, ControllerError
from ..hardware.hardware_interface import (
    ROBOT_STATE_ARRAYS,
    ROBOT_STATE_SCALARS,
    FrankaStateInterface,
    HardwareInterfaceError,
    JointStateInterface,
)
from ..panda.errors import ERROR_NAMES
from .base import (
    BackgroundPublisher,
    load_message,
    param_float,
    param_joint_names,
    param_str,
    ros_time,
    rospy_connections,
)

JOINT_STATES_TOPIC = "/joint_states"
FRANKA_STATES_TOPIC = "franka_states"  # relative to the controller's namespace
F_EXT_TOPIC = "F_ext"

_STATE_ARRAYS = tuple(name for name, _ in ROBOT_STATE_ARRAYS)


@dataclass(frozen=True)
class StateSnapshot:
    stamp: float
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    robot: Optional[dict]  # copied RobotState fields, or None without a FrankaStateInterface


def _copy_robot_state(rs) -> dict:
    # Matrices flattened column-major, as franka_msgs has them.
    out = {name: np.asarray(getattr(rs, name), dtype=float).flatten(order="F") for name in _STATE_ARRAYS}
    for name in ROBOT_STATE_SCALARS:
        out[name] = float(getattr(rs, name))
    out["robot_mode"] = int(rs.robot_mode)
    out["current_errors"] = rs.current_errors
    out["last_motion_errors"] = rs.last_motion_errors
    return out


class FrankaStateController(ControllerBase):
    interfaces = (JointStateInterface, FrankaStateInterface)
    optional_interfaces = (FrankaStateInterface,)

    def __init__(self):
        super().__init__()
        self.joint_names: list = []
        self.handles: list = []
        self.published_names: list = []
        self.state_handle = None
        self.publish_rate = 30.0
        self.publisher: Optional[BackgroundPublisher] = None
        self.published_count = 0  # snapshots handed to the publisher (tests, diagnostics)
        self._next = 0.0
        self._pub_joints = None
        self._pub_franka = None
        self._pub_wrench = None
        self._wrench_cls = None
        self._k_frame = "panda_K"
        self._franka_cls = None
        self._errors_cls = None

    def init(self, robot_hw, root_nh, controller_nh) -> None:
        self.joint_names = param_joint_names(controller_nh)
        arm_id = param_str(controller_nh, "arm_id", "panda")
        self.publish_rate = param_float(controller_nh, "publish_rate", 30.0, 0.0, 1000.0)
        js = self.require(robot_hw, JointStateInterface)
        self.handles = [js.get_handle(n) for n in self.joint_names]
        extra = controller_nh.get_param("extra_joint_names", [])
        if not isinstance(extra, (list, tuple)) or not all(isinstance(n, str) for n in extra):
            raise ControllerError(f"parameter {controller_nh.resolve('extra_joint_names')} must be a list of "
                                  f"joint names, got {extra!r}")
        have = set(js.get_names())
        self.published_names = list(self.joint_names) + [n for n in extra if n in have and n not in self.joint_names]
        self.handles += [js.get_handle(n) for n in self.published_names[len(self.joint_names):]]
        fs = robot_hw.get(FrankaStateInterface)
        if fs is not None:
            try:
                self.state_handle = fs.get_handle(f"{arm_id}_robot")
            except HardwareInterfaceError as exc:
                raise ControllerError(f"parameter {controller_nh.resolve('arm_id')} = {arm_id!r}: {exc}") from None
        from sensor_msgs.msg import JointState

        # Simulated time: every state at the configured rate reaches the subscribers (the loop
        # waits for the publisher; rospy's queue has room for bursts).  Real time: never wait.
        sim_time = bool(root_nh.get_param("/use_sim_time", False)) if root_nh.has_param("/use_sim_time") else False
        queue = 100 if sim_time else 1
        self._pub_joints = root_nh.advertise(JOINT_STATES_TOPIC, JointState, queue_size=queue)
        self._joint_state_cls = JointState
        self._franka_cls = load_message("franka_msgs/FrankaState")
        self._errors_cls = load_message("franka_msgs/Errors")
        if self._franka_cls is not None and self.state_handle is not None:
            self._pub_franka = controller_nh.advertise(FRANKA_STATES_TOPIC, self._franka_cls, queue_size=queue)
        if self.state_handle is not None:
            from geometry_msgs.msg import WrenchStamped

            self._wrench_cls = WrenchStamped
            self._k_frame = f"{arm_id}_K"
            self._pub_wrench = controller_nh.advertise(F_EXT_TOPIC, WrenchStamped, queue_size=queue)
        pubs = [p for p in (self._pub_joints, self._pub_franka, self._pub_wrench) if p is not None]
        self.publisher = BackgroundPublisher(self._publish, f"{self.name or 'franka_state_controller'}_publisher",
                                             lossless=8 if sim_time else 0, backlog=lambda: rospy_connections(*pubs))

    def starting(self, time: float) -> None:
        self._next = time
        self.publisher.start()

    #: A cycle within this of the due time counts as due (s): the loop's time and the due times
    #: are float sums, and a strict comparison sent a message one cycle late now and then.
    DUE_EPSILON = 1e-6

    def update(self, time: float, period: float) -> None:
        if time < self._next - self.DUE_EPSILON:
            return
        step = 1.0 / self.publish_rate
        self._next += step
        if self._next <= time:  # fell behind (or first cycle): no burst, keep the rate
            self._next = time + step
        pos = np.array([h.get_position() for h in self.handles])
        vel = np.array([h.get_velocity() for h in self.handles])
        eff = np.array([h.get_effort() for h in self.handles])
        robot = None if self.state_handle is None else _copy_robot_state(self.state_handle.get_robot_state())
        self.published_count += 1
        self.publisher.submit(StateSnapshot(float(time), pos, vel, eff, robot))

    def stopping(self, time: float) -> None:
        if self.publisher is not None:
            self.publisher.stop()

    def aborting(self, time: float) -> None:
        self.stopping(time)

    # -- publisher thread -------------------------------------------------------------------------
    def _publish(self, snap: StateSnapshot) -> None:
        stamp = ros_time(snap.stamp)
        js = self._joint_state_cls()
        js.header.stamp = stamp
        js.name = list(self.published_names)
        js.position = snap.position.tolist()
        js.velocity = snap.velocity.tolist()
        js.effort = snap.effort.tolist()
        self._pub_joints.publish(js)
        if self._pub_franka is not None and snap.robot is not None:
            self._pub_franka.publish(self._franka_message(snap.robot, stamp))
        if self._pub_wrench is not None and snap.robot is not None:
            w = self._wrench_cls()
            w.header.stamp = stamp
            w.header.frame_id = self._k_frame
            f = snap.robot["K_F_ext_hat_K"]
            w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = (float(v) for v in f[:3])
            w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = (float(v) for v in f[3:])
            self._pub_wrench.publish(w)

    def _errors_message(self, errors):
        msg = self._errors_cls()
        active = errors.active if errors is not None else frozenset()
        for name in ERROR_NAMES:
            setattr(msg, name, name in active)
        return msg

    def _franka_message(self, rs: dict, stamp):
        msg = self._franka_cls()
        msg.header.stamp = stamp
        for name in _STATE_ARRAYS:
            setattr(msg, name, rs[name].tolist())
        for name in ROBOT_STATE_SCALARS:
            setattr(msg, name, rs[name])
        msg.robot_mode = rs["robot_mode"]
        msg.current_errors = self._errors_message(rs["current_errors"])
        msg.last_motion_errors = self._errors_message(rs["last_motion_errors"])
        return msg
