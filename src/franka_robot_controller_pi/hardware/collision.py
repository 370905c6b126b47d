"""libfranka's collision behaviour: contact and collision thresholds on the external torque and wrench.

:class:`CollisionBehavior` holds the eight threshold arrays of ``Robot::setCollisionBehavior``
(joint torques [Nm] for panda_joint1..7, Cartesian forces and torques [N, Nm] along x, y, z, R,
P, Y of the base frame), each for the acceleration phase and the nominal phase of a motion; the
defaults are franka_control_node.yaml's (20 20 18 18 16 14 12 Nm, 20 20 20 25 25 25 N/Nm, lower
= upper).  Validation: every value finite and >= 0, lower <= upper.

:class:`CollisionDetector` compares, every cycle, |tau_ext_hat_filtered| with the joint
thresholds and |O_F_ext_hat_K| with the Cartesian ones (those of the acceleration phase while
the commanded motion accelerates, see :data:`ACCELERATION_PHASE`, else the nominal ones):

- above a **lower** threshold: ``joint_contact`` / ``cartesian_contact`` is 1 for that joint or
  axis, and back to 0 when the value falls below it again;
- above an **upper** threshold while the robot executes a motion (a controller commands it):
  ``joint_collision`` / ``cartesian_collision`` is set and latched until :meth:`reset` (error
  recovery), and the detector returns a :class:`Collision` per crossing, flagged
  ``joint_reflex`` (a joint torque threshold) or ``cartesian_reflex`` (a Cartesian one): the
  robot stops with a reflex.  Without a motion no reflex is raised (the thresholds are a motion's
  behaviour), the contact flags still follow the estimate.

Pure numpy, no PyBullet, no ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..panda.limits import JOINT_NAMES, NUM_JOINTS

FLAG_JOINT = "joint_reflex"
FLAG_CARTESIAN = "cartesian_reflex"
CARTESIAN_AXES = ("x", "y", "z", "R", "P", "Y")
#: The commanded motion is in its acceleration phase while some |ddq_d| exceeds this (rad/s^2).
ACCELERATION_PHASE = 0.1

DEFAULT_TORQUE_THRESHOLDS = (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0)
DEFAULT_FORCE_THRESHOLDS = (20.0, 20.0, 20.0, 25.0, 25.0, 25.0)


def _thresholds(values, n: int, name: str) -> np.ndarray:
    if isinstance(values, (str, bytes)) or (isinstance(values, (list, tuple))
                                            and any(isinstance(v, (str, bytes)) for v in values)):
        raise ValueError(f"{name} must be {n} numbers, got {values!r}")
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} numbers, got {values!r}") from None
    if arr.shape != (n,):
        raise ValueError(f"{name} must have {n} elements, got shape {arr.shape}")
    for i, v in enumerate(arr):
        if not np.isfinite(v):
            raise ValueError(f"{name}[{i}] is {v} (must be finite)")
        if v < 0.0:
            raise ValueError(f"{name}[{i}] is {v:g}; a threshold must be >= 0")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class CollisionBehavior:
    """The thresholds of setCollisionBehavior (read-only arrays; see the module docstring)."""

    lower_torque_thresholds_acceleration: np.ndarray = DEFAULT_TORQUE_THRESHOLDS
    upper_torque_thresholds_acceleration: np.ndarray = DEFAULT_TORQUE_THRESHOLDS
    lower_torque_thresholds_nominal: np.ndarray = DEFAULT_TORQUE_THRESHOLDS
    upper_torque_thresholds_nominal: np.ndarray = DEFAULT_TORQUE_THRESHOLDS
    lower_force_thresholds_acceleration: np.ndarray = DEFAULT_FORCE_THRESHOLDS
    upper_force_thresholds_acceleration: np.ndarray = DEFAULT_FORCE_THRESHOLDS
    lower_force_thresholds_nominal: np.ndarray = DEFAULT_FORCE_THRESHOLDS
    upper_force_thresholds_nominal: np.ndarray = DEFAULT_FORCE_THRESHOLDS

    def __post_init__(self):
        for f in fields(self):
            n = NUM_JOINTS if "torque" in f.name else 6
            object.__setattr__(self, f.name, _thresholds(getattr(self, f.name), n, f.name))
        for kind in ("torque", "force"):
            for phase in ("nominal", "acceleration"):
                lo = getattr(self, f"lower_{kind}_thresholds_{phase}")
                hi = getattr(self, f"upper_{kind}_thresholds_{phase}")
                bad = np.flatnonzero(lo > hi)
                if bad.size:
                    i = int(bad[0])
                    raise ValueError(f"lower_{kind}_thresholds_{phase}[{i}] = {lo[i]:g} exceeds "
                                     f"upper_{kind}_thresholds_{phase}[{i}] = {hi[i]:g} (contact must come "
                                     f"before collision)")

    @classmethod
    def from_nominal(cls, lower_torque, upper_torque, lower_force, upper_force) -> CollisionBehavior:
        """The 4-argument setCollisionBehavior: the same values for both phases."""
        return cls(lower_torque, upper_torque, lower_torque, upper_torque,
                   lower_force, upper_force, lower_force, upper_force)

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name).tolist() for f in fields(self)}


@dataclass(frozen=True)
class Collision:
    """One upper threshold crossed during a motion (quacks like fci.Violation: ``flag``, ``message()``)."""

    kind: str  # "joint" or "cartesian"
    index: int
    name: str  # panda_jointN or the axis x, y, z, R, P, Y
    value: float
    threshold: float
    phase: str  # "acceleration" or "nominal"
    flag: str

    def message(self) -> str:
        if self.kind == "joint":
            what, unit = f"{self.name}: external torque", "Nm"
        else:
            what, unit = f"external {'force' if self.index < 3 else 'torque'} along {self.name}", \
                "N" if self.index < 3 else "Nm"
        return (f"{what} {self.value:.4g} {unit} exceeds the collision threshold {self.threshold:g} {unit} "
                f"({self.phase} phase) ({self.flag})")


class CollisionDetector:
    """Contact and collision flags (float arrays 0/1, as franka_msgs has them) from the estimate."""

    def __init__(self, behavior: CollisionBehavior = None):
        self.behavior = CollisionBehavior() if behavior is None else behavior
        self.joint_contact = np.zeros(NUM_JOINTS)
        self.joint_collision = np.zeros(NUM_JOINTS)
        self.cartesian_contact = np.zeros(6)
        self.cartesian_collision = np.zeros(6)
        self._contact = False  # some contact flag may be set

    def set_behavior(self, behavior: CollisionBehavior) -> None:
        if not isinstance(behavior, CollisionBehavior):
            raise TypeError(f"need a CollisionBehavior, got {type(behavior).__name__}")
        self.behavior = behavior

    def clear_contacts(self) -> None:
        """No external torque or wrench above any lower threshold: every contact flag 0."""
        if self._contact:
            self.joint_contact[:] = 0.0
            self.cartesian_contact[:] = 0.0
            self._contact = False

    def reset(self) -> None:
        """Error recovery: clear the latched collision flags."""
        self.joint_collision[:] = 0.0
        self.cartesian_collision[:] = 0.0

    def update_joint(self, tau_ext: np.ndarray, accelerating: bool, in_motion: bool) -> list:
        b = self.behavior
        if accelerating:
            lo, hi = b.lower_torque_thresholds_acceleration, b.upper_torque_thresholds_acceleration
        else:
            lo, hi = b.lower_torque_thresholds_nominal, b.upper_torque_thresholds_nominal
        a = np.abs(tau_ext)
        np.greater(a, lo, out=self.joint_contact, casting="unsafe")
        self._contact = True
        if not in_motion or not (a > hi).any():
            return []
        return self._collisions("joint", a, tau_ext, hi, accelerating, JOINT_NAMES, self.joint_collision, FLAG_JOINT)

    def update_cartesian(self, wrench: np.ndarray, accelerating: bool, in_motion: bool) -> list:
        b = self.behavior
        if accelerating:
            lo, hi = b.lower_force_thresholds_acceleration, b.upper_force_thresholds_acceleration
        else:
            lo, hi = b.lower_force_thresholds_nominal, b.upper_force_thresholds_nominal
        a = np.abs(wrench)
        np.greater(a, lo, out=self.cartesian_contact, casting="unsafe")
        self._contact = True
        if not in_motion or not (a > hi).any():
            return []
        return self._collisions("cartesian", a, wrench, hi, accelerating, CARTESIAN_AXES, self.cartesian_collision,
                                FLAG_CARTESIAN)

    @staticmethod
    def _collisions(kind, a, signed, hi, accelerating, names, latched, flag) -> list:
        phase = "acceleration" if accelerating else "nominal"
        out = []
        for i in np.flatnonzero(a > hi):
            i = int(i)
            latched[i] = 1.0
            out.append(Collision(kind, i, names[i], float(signed[i]), float(hi[i]), phase, flag))
        return out
