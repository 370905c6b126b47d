"""libfranka's command processing for Cartesian pose and velocity commands (and the elbow), in numpy.

The Cartesian counterpart of :mod:`fci`: each 1 ms cycle the simulated hardware passes the
commanded end-effector pose O_T_EE (4x4) or twist O_dP_EE (vx, vy, vz, wx, wy, wz in the base
frame), with an optional elbow (elbow[0] = joint-3 position, elbow[1] = the sign of joint 4),
through

1. the low-pass filter (translation and twist first order, rotation by slerp with the same gain,
   elbow[0] first order), against the previous *commanded* value;
2. the rate limiter (optional): translation and rotation limited separately as 3-vectors (jerk
   clipped by its norm, then the acceleration along its direction kept inside what still lets
   the velocity stay on its sphere, libfranka's scheme); a pose is turned into a twist (position
   difference / dt, axis-angle of R_cmd R_last^T / dt), limited (rotational limits x 0.99), and
   integrated back; elbow[0] with the scalar joint limiter;
3. the necessary-condition checks of the commanded signal against the raw limits: the norms of
   the translational and rotational velocity, acceleration and jerk (backward differences), a
   valid frame, the elbow.

Limits (libfranka's rate_limiting.h, the Panda column; :data:`PANDA_CARTESIAN_LIMITS`):
translation 2.0 m/s, 13 m/s^2, 6500 m/s^3; rotation 2.5 rad/s, 25 rad/s^2, 12500 rad/s^3; elbow
2.175 rad/s, 10 rad/s^2, 5000 rad/s^3.  The limiter keeps libfranka's margins (1e-3 on each, the
velocity also 3 lost packets at full acceleration).

Flags (franka_msgs/Errors):

=====================================================  =============================================
velocity norm over its limit                            cartesian_motion_generator_velocity_limits_violation
acceleration over its limit                             cartesian_motion_generator_velocity_discontinuity
jerk over its limit                                     cartesian_motion_generator_acceleration_discontinuity
elbow[0] outside joint 3's range, or its velocity,      cartesian_motion_generator_elbow_limit_violation
acceleration, jerk over the elbow limits
elbow[1] not the sign of joint 4 at the start           cartesian_motion_generator_start_elbow_invalid
elbow[1] changed during the motion                      cartesian_motion_generator_elbow_sign_inconsistent
first pose sample farther than one cycle at the         cartesian_position_motion_generator_start_pose_invalid
velocity limits from the start pose
not a homogeneous transform, or NaN / inf               cartesian_position_motion_generator_invalid_frame
(a NaN twist or elbow: the velocity flag)
=====================================================  =============================================

A violating sample is not committed (the processor keeps the last good one, as fci's does).  The
joint motion the robot makes of the command (inverse kinematics) is checked in
:mod:`franka_sim_hw` with the ``cartesian_motion_generator_joint_*`` flags.

Pure numpy; no pybullet, no rospy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..panda.kinematics import rotation_log
from . import fci

FLAG_VELOCITY = "cartesian_motion_generator_velocity_limits_violation"
FLAG_ACCELERATION = "cartesian_motion_generator_velocity_discontinuity"
FLAG_JERK = "cartesian_motion_generator_acceleration_discontinuity"
FLAG_ELBOW_LIMIT = "cartesian_motion_generator_elbow_limit_violation"
FLAG_ELBOW_SIGN = "cartesian_motion_generator_elbow_sign_inconsistent"
FLAG_START_ELBOW = "cartesian_motion_generator_start_elbow_invalid"
FLAG_START_POSE = "cartesian_position_motion_generator_start_pose_invalid"
FLAG_INVALID_FRAME = "cartesian_position_motion_generator_invalid_frame"
#: The joint motion made of a Cartesian command (checked by the hardware after inverse kinematics).
FLAG_JOINT = {
    fci.FLAG_CMD_POSITION: "cartesian_motion_generator_joint_position_limits_violation",
    fci.FLAG_CMD_VELOCITY: "cartesian_motion_generator_joint_velocity_limits_violation",
    fci.FLAG_CMD_ACCELERATION: "cartesian_motion_generator_joint_velocity_discontinuity",
    fci.FLAG_CMD_JERK: "cartesian_motion_generator_joint_acceleration_discontinuity",
}
#: libfranka's kFactorCartesianRotationPoseInterface: rotational limits scaled in pose mode.
POSE_ROTATION_FACTOR = 0.99

POSE_MODE = "pose"
VELOCITY_MODE = "velocity"
_UNITS = {"translation": ("m/s", "m/s^2", "m/s^3"), "rotation": ("rad/s", "rad/s^2", "rad/s^3"),
          "elbow": ("rad/s", "rad/s^2", "rad/s^3")}


@dataclass(frozen=True)
class CartesianLimits:
    """Velocity, acceleration, jerk limits of translation, rotation and the elbow (each a triple)."""

    translation: tuple = (2.0, 13.0, 6500.0)
    rotation: tuple = (2.5, 25.0, 12500.0)
    elbow: tuple = (2.175, 10.0, 5000.0)

    def effective(self, dt: float = fci.DT) -> CartesianLimits:
        """The limits the rate limiter enforces: each minus kLimitEps, the velocity also minus
        3 lost packets at full (reduced) acceleration."""
        def eff(v, a, j):
            a_e = a - fci.LIMIT_EPS
            return (v - fci.LIMIT_EPS - fci.TOL_NUMBER_PACKETS_LOST * dt * a_e, a_e, j - fci.LIMIT_EPS)

        return CartesianLimits(eff(*self.translation), eff(*self.rotation), eff(*self.elbow))


PANDA_CARTESIAN_LIMITS = CartesianLimits()


@dataclass(frozen=True)
class CartesianViolation:
    """One broken Cartesian condition.  ``part``: "translation", "rotation", "elbow", "frame" or
    "start"; ``quantity``: "velocity", "acceleration", "jerk", "position", "sign", "invalid" or
    "non-finite".  Quacks like fci.Violation (``flag``, ``message()``)."""

    part: str
    quantity: str
    value: float
    limit: float
    flag: str
    detail: str = ""

    def message(self) -> str:
        if self.quantity in ("velocity", "acceleration", "jerk"):
            unit = _UNITS[self.part][("velocity", "acceleration", "jerk").index(self.quantity)]
            what = f"commanded {self.part}al {self.quantity}" if self.part != "elbow" else \
                f"commanded elbow {self.quantity}"
            return f"{what} {self.value:.6g} {unit} exceeds limit {self.limit:.6g} {unit} ({self.flag})"
        return f"{self.detail} ({self.flag})"


# -- rotations -----------------------------------------------------------------------------------


def rotation_exp(w) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues), in scalar arithmetic (the 1 kHz path)."""
    x, y, z = float(w[0]), float(w[1]), float(w[2])
    th2 = x * x + y * y + z * z
    if th2 < 1e-18:
        a, b = 1.0, 0.5
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    # R = I + a K + b K^2, K the cross-product matrix of w
    return np.array([
        [1.0 - b * (y * y + z * z), -a * z + b * x * y, a * y + b * x * z],
        [a * z + b * x * y, 1.0 - b * (x * x + z * z), -a * x + b * y * z],
        [-a * y + b * x * z, a * x + b * y * z, 1.0 - b * (x * x + y * y)],
    ])


def orthonormalize(R) -> np.ndarray:
    U, _, Vt = np.linalg.svd(R)
    return U @ Vt


def pose_error(T_target, T) -> np.ndarray:
    """6-vector (position difference; rotation vector of R_target R^T), in the base frame."""
    out = np.empty(6)
    out[:3] = T_target[:3, 3] - T[:3, 3]
    out[3:] = rotation_log(T_target[:3, :3] @ T[:3, :3].T)
    return out


# -- filter and limiter --------------------------------------------------------------------------


def lowpass_pose(T_cmd, T_last, gain: float) -> np.ndarray:
    """libfranka's cartesianLowpassFilter: translation first order, rotation slerped by ``gain``."""
    if gain >= 1.0:
        return np.array(T_cmd, dtype=float)
    out = np.eye(4)
    out[:3, 3] = T_last[:3, 3] + gain * (T_cmd[:3, 3] - T_last[:3, 3])
    w = rotation_log(T_cmd[:3, :3] @ T_last[:3, :3].T)
    out[:3, :3] = rotation_exp(gain * w) @ T_last[:3, :3]
    return out


_EPS = float(np.finfo(float).eps)


def _limit_vector(v_cmd, v_last, a_last, V: float, A: float, J: float, dt: float) -> list:
    """One 3-vector through libfranka's Cartesian velocity limiter; returns the new velocity.
    Scalar arithmetic: for 3 elements it is several times faster than numpy."""
    v0, v1, v2 = float(v_last[0]), float(v_last[1]), float(v_last[2])
    a0, a1, a2 = float(a_last[0]), float(a_last[1]), float(a_last[2])
    j0 = ((float(v_cmd[0]) - v0) / dt - a0) / dt
    j1 = ((float(v_cmd[1]) - v1) / dt - a1) / dt
    j2 = ((float(v_cmd[2]) - v2) / dt - a2) / dt
    jn = math.sqrt(j0 * j0 + j1 * j1 + j2 * j2)
    if jn > J:  # jerk clipped by its norm
        f = J / jn
        j0, j1, j2 = j0 * f, j1 * f, j2 * f
    a0, a1, a2 = a0 + j0 * dt, a1 + j1 * dt, a2 + j2 * dt
    an = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    if an <= _EPS:
        return [v0 + a0 * dt, v1 + a1 * dt, v2 + a2 * dt]
    u0, u1, u2 = a0 / an, a1 / an, a2 / an
    b = u0 * v0 + u1 * v1 + u2 * v2
    disc = b * b - (v0 * v0 + v1 * v1 + v2 * v2) + V * V
    d = -b + math.sqrt(max(disc, 0.0))  # distance along u to the velocity sphere |v| = V
    s = min(an, min(J / A * d, A))
    n0, n1, n2 = u0 * s, u1 * s, u2 * s
    # Clamping the acceleration's norm (to A, or to the braking bound) can turn it as well as shorten
    # it: the jerk it implies, (a_new - a_last) / dt, may then exceed J by up to J (a seed in 650 of
    # test_fci_cartesian's random pose targets gave 13541 > 12500 rad/s^3, a reflex).  Move the
    # acceleration back towards the last one until the jerk is J: a blend of two accelerations within
    # the limit stays within it, and one step's velocity error is below the 3-packet velocity margin.
    p0, p1, p2 = float(a_last[0]), float(a_last[1]), float(a_last[2])
    e0, e1, e2 = n0 - p0, n1 - p1, n2 - p2
    en = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) / dt
    if en > J:
        f = J / en
        n0, n1, n2 = p0 + e0 * f, p1 + e1 * f, p2 + e2 * f
    return [v0 + n0 * dt, v1 + n1 * dt, v2 + n2 * dt]


def limit_rate_cartesian_velocity(v_cmd, v_last, a_last, limits: CartesianLimits, dt: float = fci.DT,
                                  rotation_factor: float = 1.0) -> np.ndarray:
    """Rate-limit a twist (limits already effective); translation and rotation separately."""
    v_cmd, v_last, a_last = (np.asarray(x, dtype=float) for x in (v_cmd, v_last, a_last))
    out = np.empty(6)
    V, A, J = limits.translation
    out[:3] = _limit_vector(v_cmd[:3], v_last[:3], a_last[:3], V, A, J, dt)
    V, A, J = (x * rotation_factor for x in limits.rotation)
    out[3:] = _limit_vector(v_cmd[3:], v_last[3:], a_last[3:], V, A, J, dt)
    return out


def integrate_pose(T_last, twist, dt: float) -> np.ndarray:
    out = np.empty((4, 4))
    out[3] = (0.0, 0.0, 0.0, 1.0)
    out[:3, 3] = T_last[:3, 3] + twist[:3] * dt
    out[:3, :3] = rotation_exp(twist[3:] * dt) @ T_last[:3, :3]
    return out


def pose_twist(T_cmd, T_last, dt: float) -> np.ndarray:
    """The twist that takes T_last to T_cmd in dt."""
    return pose_error(T_cmd, T_last) / dt


def limit_rate_cartesian_pose(T_cmd, T_last, v_last, a_last, limits: CartesianLimits, dt: float = fci.DT):
    """Rate-limit a pose: to a twist, limited (rotation x 0.99), integrated back.  (pose, twist)."""
    v = limit_rate_cartesian_velocity(pose_twist(T_cmd, T_last, dt), v_last, a_last, limits, dt,
                                      POSE_ROTATION_FACTOR)
    return integrate_pose(T_last, v, dt), v


def _limit_scalar(v_cmd, v_last, a_last, V, A, J, dt) -> float:
    return float(fci._limit_velocity(np.array([v_cmd]), np.array([v_last]), np.array([a_last]),
                                     np.array([V]), np.array([A]), np.array([J / A]), np.array([J * dt]), dt)[0])


# -- checks ---------------------------------------------------------------------------------------


def _norm(x) -> float:
    return math.sqrt(float(x @ x))


def _norms(x) -> tuple:
    a, b, c, d, e, f = x.tolist()
    return math.sqrt(a * a + b * b + c * c), math.sqrt(d * d + e * e + f * f)


def check_cartesian_command(v, a, j, limits: CartesianLimits) -> list:
    """Norms of the translational and rotational velocity, acceleration, jerk against ``limits``."""
    nv, na, nj = _norms(v), _norms(a), _norms(j)
    lt, lr = limits.translation, limits.rotation
    if (nv[0] <= lt[0] and na[0] <= lt[1] and nj[0] <= lt[2]
            and nv[1] <= lr[0] and na[1] <= lr[1] and nj[1] <= lr[2]):
        return []  # the 1 kHz fast path (a NaN fails every comparison)
    out = []
    for k, (part, lim) in enumerate((("translation", lt), ("rotation", lr))):
        for quantity, n, limit, flag in (("velocity", nv[k], lim[0], FLAG_VELOCITY),
                                         ("acceleration", na[k], lim[1], FLAG_ACCELERATION),
                                         ("jerk", nj[k], lim[2], FLAG_JERK)):
            if not n <= limit:
                out.append(CartesianViolation(part, quantity, n, limit, flag))
    return out


def check_frame(T) -> list:
    """A commanded pose must be a finite homogeneous transform with an orthonormal rotation."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        return [CartesianViolation("frame", "invalid", math.nan, 0.0, FLAG_INVALID_FRAME,
                                   "commanded pose is not finite")]
    if np.max(np.abs(T[3] - (0.0, 0.0, 0.0, 1.0))) > 1e-9:
        return [CartesianViolation("frame", "invalid", 0.0, 0.0, FLAG_INVALID_FRAME,
                                   f"commanded pose's last row is {T[3].tolist()}, must be [0, 0, 0, 1]")]
    R = T[:3, :3]
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if err > 1e-6:
        return [CartesianViolation("frame", "invalid", err, 1e-6, FLAG_INVALID_FRAME,
                                   f"commanded pose's rotation is not orthonormal (max |R^T R - I| = {err:.3g})")]
    det = float(np.linalg.det(R))
    if det <= 0.0:
        return [CartesianViolation("frame", "invalid", det, 1.0, FLAG_INVALID_FRAME,
                                   f"commanded pose's rotation is a reflection (det = {det:.3g}), not a rotation")]
    return []


# -- the processor --------------------------------------------------------------------------------


class CartesianCommandProcessor:
    """libfranka's per-cycle processing of a Cartesian pose or velocity command and the elbow.

    Holds the last *commanded* state: :attr:`pose` (O_T_EE_c), :attr:`twist` (O_dP_EE_c),
    :attr:`acceleration` (O_ddP_EE_c), :attr:`elbow` (elbow_c), :attr:`delbow`,
    :attr:`ddelbow`.  :meth:`reset` starts a motion at the current pose and elbow, at rest.
    :meth:`process_pose` / :meth:`process_velocity` take one command (elbow None: "not given",
    the elbow stays where it is) and return the committed pose; the cycle's violations are in
    :attr:`last_violations` (a violating sample is not committed).  :meth:`extrapolate` is the
    lost-packet sample (constant acceleration), counting consecutive losses as fci does.
    ``q3_limits``: joint 3's (min, max), the elbow's range.
    """

    def __init__(self, rate_limiting: bool = True, cutoff_frequency: float = fci.DEFAULT_CUTOFF_FREQUENCY,
                 limits: CartesianLimits = PANDA_CARTESIAN_LIMITS, q3_limits=(-2.8973, 2.8973), dt: float = fci.DT):
        self._k = fci.filter_gain(dt, cutoff_frequency)
        self.rate_limiting = bool(rate_limiting)
        self.limits = limits
        self.effective = limits.effective(dt)
        self.q3_limits = (float(q3_limits[0]), float(q3_limits[1]))
        self.dt = float(dt)
        self.last_violations: list = []
        self.consecutive_lost = 0
        self.reset(np.eye(4), (0.0, 1.0))

    def reset(self, pose, elbow) -> None:
        self.pose = np.array(pose, dtype=float)
        self.twist = np.zeros(6)
        self.acceleration = np.zeros(6)
        self._jerk = np.zeros(6)
        self.elbow = np.array(elbow, dtype=float)
        self.delbow = np.zeros(2)
        self.ddelbow = np.zeros(2)
        self.start_pose = self.pose.copy()
        self._first = True
        self.consecutive_lost = 0
        self.last_violations = []

    def _elbow_sample(self, elbow):
        """(elbow[0] processed, sign, violations) of a commanded elbow (None: keep the current one)."""
        if elbow is None:
            return self.elbow[0], self.elbow[1], []
        e = np.asarray(elbow, dtype=float)
        if e.shape != (2,) or not np.isfinite(e).all():
            return None, None, [CartesianViolation("elbow", "non-finite", math.nan, 0.0, FLAG_ELBOW_LIMIT,
                                                   f"commanded elbow {e.tolist()} is not 2 finite values")]
        if e[1] not in (-1.0, 1.0) or e[1] != self.elbow[1]:
            flag = FLAG_START_ELBOW if self._first else FLAG_ELBOW_SIGN
            why = "at the start" if self._first else "during the motion"
            return None, None, [CartesianViolation("elbow", "sign", float(e[1]), self.elbow[1], flag,
                                                   f"commanded elbow sign {e[1]:g} differs from joint 4's sign "
                                                   f"{self.elbow[1]:g} {why}")]
        target = e[0]
        if self._k != 1.0:
            target = self.elbow[0] + self._k * (target - self.elbow[0])
        if self.rate_limiting:
            V, A, J = self.effective.elbow
            v = _limit_scalar((target - self.elbow[0]) / self.dt, self.delbow[0], self.ddelbow[0], V, A, J, self.dt)
            target = self.elbow[0] + v * self.dt
        out = []
        lo, hi = self.q3_limits
        if not lo <= target <= hi:
            out.append(CartesianViolation("elbow", "position", float(target), hi if target > hi else lo,
                                          FLAG_ELBOW_LIMIT, f"commanded elbow {target:.6g} rad outside joint 3's "
                                          f"range [{lo:g}, {hi:g}] rad"))
        v = (target - self.elbow[0]) / self.dt
        a = (v - self.delbow[0]) / self.dt
        jk = (a - self.ddelbow[0]) / self.dt
        for quantity, x, limit in zip(("velocity", "acceleration", "jerk"), (v, a, jk), self.limits.elbow):
            if not abs(x) <= limit:
                out.append(CartesianViolation("elbow", quantity, float(abs(x)), limit, FLAG_ELBOW_LIMIT))
        return target, e[1], out

    def process_pose(self, T_cmd, elbow=None) -> np.ndarray:
        """One cycle of a pose command (4x4, or 16 values column-major)."""
        self.consecutive_lost = 0
        T_cmd = np.asarray(T_cmd, dtype=float)
        if T_cmd.shape == (16,):
            T_cmd = T_cmd.reshape(4, 4, order="F")
        bad = check_frame(T_cmd)
        if bad:
            self.last_violations = bad
            return self.pose
        dt = self.dt
        T = lowpass_pose(T_cmd, self.pose, self._k)
        if self.rate_limiting:
            T, v = limit_rate_cartesian_pose(T, self.pose, self.twist, self.acceleration, self.effective, dt)
        else:
            v = pose_twist(T, self.pose, dt)
            T[:3, :3] = orthonormalize(T[:3, :3])
        return self._commit(POSE_MODE, T, v, elbow)

    def process_velocity(self, twist, elbow=None) -> np.ndarray:
        """One cycle of a velocity command (6 values: linear, angular, base frame)."""
        self.consecutive_lost = 0
        v = np.array(twist, dtype=float)
        if v.shape != (6,) or not np.isfinite(v).all():
            self.last_violations = [CartesianViolation("translation", "non-finite", math.nan, 0.0, FLAG_VELOCITY,
                                                       f"commanded twist {np.asarray(twist).tolist()} is not 6 "
                                                       f"finite values")]
            return self.pose
        if self._k != 1.0:
            v = self.twist + self._k * (v - self.twist)
        if self.rate_limiting:
            v = limit_rate_cartesian_velocity(v, self.twist, self.acceleration, self.effective, self.dt)
        return self._commit(VELOCITY_MODE, integrate_pose(self.pose, v, self.dt), v, elbow)

    def extrapolate(self) -> np.ndarray:
        """A lost packet: the twist keeps its acceleration, the pose integrates it."""
        self.consecutive_lost += 1
        v = self.twist + self.acceleration * self.dt
        out = self._commit(VELOCITY_MODE, integrate_pose(self.pose, v, self.dt), v, None)
        if self.consecutive_lost >= fci.MAX_CONSECUTIVE_LOST:
            self.last_violations = self.last_violations + [fci.communication_violation(self.consecutive_lost)]
        return out

    def _commit(self, mode, T, v, elbow) -> np.ndarray:
        dt = self.dt
        a = (v - self.twist) / dt
        j = (a - self.acceleration) / dt
        out = []
        if self._first and mode == POSE_MODE:
            d = pose_error(T, self.start_pose)
            vt, vr = self.limits.translation[0] * dt, self.limits.rotation[0] * dt
            if _norm(d[:3]) > vt or _norm(d[3:]) > vr:
                out.append(CartesianViolation(
                    "start", "position", _norm(d[:3]), vt, FLAG_START_POSE,
                    f"first commanded pose is {_norm(d[:3]) * 1e3:.4g} mm and {math.degrees(_norm(d[3:])):.4g} deg "
                    f"from the start pose; at most {vt * 1e3:.4g} mm and {math.degrees(vr):.4g} deg in one cycle"))
        if not out:
            out = check_cartesian_command(v, a, j, self.limits)
        e0, sign, elbow_bad = self._elbow_sample(elbow)
        out += elbow_bad
        self.last_violations = out
        if out:
            return self.pose
        de = (e0 - self.elbow[0]) / dt
        self.ddelbow[0] = (de - self.delbow[0]) / dt
        self.delbow[0] = de
        self.elbow = np.array([e0, sign])
        self.pose, self.twist, self.acceleration, self._jerk = T, v, a, j
        self._first = False
        return self.pose
