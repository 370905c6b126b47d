"""Panda forward kinematics, Jacobians and inverse kinematics in pure numpy.

Geometry: the modified (Craig) Denavit-Hartenberg table of the paper's §4.2, i.e. the
transform from frame i-1 to frame i is ``RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i)
TransZ(d_i)``.  The paper's table prints theta_2 for joint 5 and theta_7 for joint 6; they are
theta_5 and theta_6.  Joint i turns about the z axis of frame ``panda_link{i}``.

Frames (names as in pybullet_data's ``franka_panda/panda.urdf`` and franka_description):

============================  ==============================================================
``panda_link0`` .. ``_link7``  the DH frames (link0 = base)
``panda_link8``                flange: link7 + 0.107 m along z7 (URDF ``panda_joint8``)
``panda_hand``                 flange rotated -45 deg about z, same origin (``panda_hand_joint``)
``panda_hand_tcp``             hand + 0.1034 m along z (franka_description's TCP)
``panda_EE``                   libfranka's end effector: flange * F_T_EE; the default F_T_EE
                               equals ``panda_hand_tcp`` (configurable per instance)
``panda_grasptarget``          hand + 0.105 m along z (pybullet_data only)
============================  ==============================================================

Differences to pybullet_data's panda.urdf: the URDF has no ``panda_EE`` / ``panda_hand_tcp``;
its only TCP-like frame is ``panda_grasptarget`` at 0.105 m (franka_ros uses 0.1034 m).  Its
joint limits are wider than the FCI ones; this module enforces :data:`limits.FCI_LIMITS`.
The link frames themselves agree with the URDF to machine precision (see the unit tests).

libfranka frame names are accepted as aliases: ``joint1`` .. ``joint7``, ``flange``,
``end_effector``, ``stiffness`` (EE_T_K is the identity here).

Jacobians are geometric, 6x7, rows (v; omega): ``zero_jacobian`` in the base frame,
``body_jacobian`` with both parts expressed in the frame itself.

IK (:meth:`PandaKinematics.solve_ik`): Levenberg-Marquardt with adaptive damping
(damping ~ residual energy, Sugihara 2011) on a weighted 6D error, with the joint limits
enforced by an active-set projection (joints that would leave their bounds are fixed at the
bound and the step is re-solved for the others, again for those the new step takes out, up to three
rounds).  Each iteration solves
(J^T W J + lambda I) dq = J^T W e, W = diag(1, 1, 1, w^2, w^2, w^2) (w: orientation_weight), with
lambda = s E + 1e-6 on the weighted error E = e^T W e / 2; s starts at 1 and is multiplied by 0.3
(down to 1e-3) after a step that lowers E, by 8 after one that does not (the step is then tried
again).  An attempt ends when the tolerances are met, after max_iterations, when no step lowers E
(s beyond 1e8), or when 8 successive iterations each lowered E by less than 0.1 %.  The first
attempt starts at the seed; on failure it restarts from random configurations (deterministic given ``random_seed``)
until it finds ``max_solutions`` solutions, runs out of restarts (NO_SOLUTION) or out of
wall-clock time (TIMED_OUT), and returns the solution nearest the seed.  With
``timeout=None`` the result is a pure function of the arguments.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .limits import FCI_LIMITS, NUM_JOINTS, START_POSE, JointLimits

# Modified DH parameters (a_{i-1}, d_i, alpha_{i-1}) of joints 1..7 (paper §4.2, Table 1).
DH_PARAMS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
)
FLANGE_D = 0.107
HAND_YAW = -math.pi / 4
HAND_TCP_OFFSET = 0.1034
GRASPTARGET_OFFSET = 0.105

LINK_FRAMES: tuple[str, ...] = tuple(f"panda_link{i}" for i in range(9))
TOOL_FRAMES: tuple[str, ...] = ("panda_hand", "panda_hand_tcp", "panda_EE", "panda_grasptarget")
FRAMES: tuple[str, ...] = LINK_FRAMES + TOOL_FRAMES
FRAME_ALIASES: dict[str, str] = {
    **{f"joint{i}": f"panda_link{i}" for i in range(1, 8)},
    "flange": "panda_link8",
    "end_effector": "panda_EE",
    "stiffness": "panda_EE",
}
_FRAME_INDEX = {name: i for i, name in enumerate(FRAMES)}
_FRAME_INDEX.update({alias: _FRAME_INDEX[name] for alias, name in FRAME_ALIASES.items()})


class IKCode(enum.IntEnum):
    """Result codes; the values equal the ComputeIK.srv constants."""

    SUCCESS = 1
    NO_SOLUTION = -31
    TIMED_OUT = -6


@dataclass
class IKResult:
    success: bool
    q: np.ndarray
    position_error: float  # m
    orientation_error: float  # rad
    iterations: int  # total over every attempt
    code: IKCode
    message: str
    attempts: int = 0
    solve_time: float = 0.0  # s, wall clock
    solutions: list = field(default_factory=list, repr=False)  # every solution found


# ----------------------------------------------------------------------------------------
# Small rotation helpers (pure functions)
# ----------------------------------------------------------------------------------------


def rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def transform(R=None, p=None) -> np.ndarray:
    """4x4 homogeneous transform from a rotation matrix and a translation."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def rotation_log(R) -> np.ndarray:
    """Rotation vector (axis * angle, angle in [0, pi]) of a rotation matrix; robust near 0 and pi."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = (R[0][:3], R[1][:3], R[2][:3])
    wx, wy, wz = r21 - r12, r02 - r20, r10 - r01  # 2 sin(theta) * axis
    s2 = math.sqrt(wx * wx + wy * wy + wz * wz)  # 2 sin(theta)
    c = 0.5 * (r00 + r11 + r22 - 1.0)
    theta = math.atan2(0.5 * s2, c)
    if theta < 1e-5:
        k = 0.5 * (1.0 + theta * theta / 6.0)
        return np.array([k * wx, k * wy, k * wz])
    if theta < math.pi - 1e-3:
        k = theta / s2
        return np.array([k * wx, k * wy, k * wz])
    # Near pi: axis from the symmetric part, B = c I + (1 - c) a a^T.
    one_c = 1.0 - c
    diag = ((r00 - c) / one_c, (r11 - c) / one_c, (r22 - c) / one_c)
    i = max(range(3), key=lambda j: diag[j])
    Rm = np.asarray(R, dtype=float)[:3, :3]
    col = 0.5 * (Rm[:, i] + Rm[i, :])  # column i of B
    col[i] -= c
    axis = col / np.linalg.norm(col)  # = +-a
    if axis[0] * wx + axis[1] * wy + axis[2] * wz < 0.0:
        axis = -axis
    return theta * axis


def rotation_angle(R) -> float:
    """Angle in [0, pi] of a rotation matrix."""
    return float(np.linalg.norm(rotation_log(R)))


def quaternion_to_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """3x3 rotation of a unit quaternion (x, y, z, w), ROS / PyBullet order."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quaternion(R) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a 3x3 rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)[:3, :3]
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = np.array([(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s])
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array([0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s])
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array([(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s])
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array([(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s])
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


def pose_from_position_quaternion(position, quaternion_xyzw) -> np.ndarray:
    """4x4 transform from a position and a unit quaternion (x, y, z, w)."""
    return transform(quaternion_to_matrix(*[float(v) for v in quaternion_xyzw]), position)


# ----------------------------------------------------------------------------------------
# The model
# ----------------------------------------------------------------------------------------


def _default_f_t_ee() -> np.ndarray:
    return transform(rot_z(HAND_YAW), (0.0, 0.0, HAND_TCP_OFFSET))


class PandaKinematics:
    """Kinematic part of franka_hw's FrankaModelInterface, plus IK.

    ``f_t_ee``: flange-to-end-effector transform used by the ``panda_EE`` frame (libfranka's
    F_T_EE; default: the Franka Hand TCP, rotated -45 deg about z and 0.1034 m along z).
    Instances are immutable after construction and safe to share between threads.
    """

    #: IK defaults: converged when both errors are below these
    POSITION_TOLERANCE = 1e-5  # m
    ORIENTATION_TOLERANCE = 1e-4  # rad

    def __init__(self, f_t_ee=None, limits: JointLimits = FCI_LIMITS):
        self.limits = limits
        f_t_ee = _default_f_t_ee() if f_t_ee is None else np.array(f_t_ee, dtype=float)
        if f_t_ee.shape != (4, 4) or not np.all(np.isfinite(f_t_ee)):
            raise ValueError("f_t_ee must be a finite 4x4 transform")
        self.f_t_ee = f_t_ee
        # A_i = RotX(alpha) TransX(a) TransZ(d): frame i = frame i-1 * A_i * RotZ(q_i).
        A = np.zeros((NUM_JOINTS, 4, 4))
        for i, (a, d, alpha) in enumerate(DH_PARAMS):
            ca, sa = math.cos(alpha), math.sin(alpha)
            # exact zeros / ones for the +-pi/2 twists keep FK free of 1e-17 noise
            ca, sa = round(ca, 15), round(sa, 15)
            A[i, :3, :3] = [[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]]
            A[i, :3, 3] = [a, -sa * d, ca * d]
            A[i, 3, 3] = 1.0
        self._A0 = np.ascontiguousarray(A[:, :3, 0])
        self._A1 = np.ascontiguousarray(A[:, :3, 1])
        self._A23 = np.ascontiguousarray(A[:, :3, 2:])
        flange = transform(None, (0.0, 0.0, FLANGE_D))
        hand = flange @ transform(rot_z(HAND_YAW))
        self._tool = {
            8: flange,
            9: hand,
            10: hand @ transform(None, (0.0, 0.0, HAND_TCP_OFFSET)),
            11: flange @ self.f_t_ee,
            12: hand @ transform(None, (0.0, 0.0, GRASPTARGET_OFFSET)),
        }
        # Upper bound of the distance from the shoulder (joint 2 origin, fixed) to each frame
        # origin, for the reachability pre-check.  Shoulder -> link4 and link4 -> link5 are
        # rigid; link5 -> link7 is 0.088 m along x6, which lies in the x-y plane of frame 7.
        self._shoulder = np.array([0.0, 0.0, 0.333])
        upper_arm = math.hypot(0.316, 0.0825)
        elbow_wrist = upper_arm + math.hypot(0.384, 0.0825)
        reach = [0.333, 0.0, 0.0, 0.316, upper_arm, elbow_wrist, elbow_wrist, elbow_wrist + 0.088]
        for i in range(8, len(FRAMES)):
            t = self._tool[i][:3, 3]
            reach.append(elbow_wrist + math.hypot(0.088 + math.hypot(t[0], t[1]), t[2]))
        self._reach = tuple(reach)

    # ------------------------------------------------------------------ frames
    @staticmethod
    def frame_index(frame: str) -> int:
        try:
            return _FRAME_INDEX[frame]
        except KeyError:
            raise ValueError(f"frame: unknown frame {frame!r}; known: {', '.join(FRAMES)}") from None

    def _chain(self, q) -> np.ndarray:
        """Frames link0..link7 as an (8, 4, 4) array, in one pass."""
        c = np.cos(q)[:, None]
        s = np.sin(q)[:, None]
        M = np.empty((NUM_JOINTS, 4, 4))
        M[:, :3, 0] = self._A0 * c + self._A1 * s
        M[:, :3, 1] = self._A1 * c - self._A0 * s
        M[:, :3, 2:] = self._A23
        M[:, 3] = (0.0, 0.0, 0.0, 1.0)
        F = np.empty((8, 4, 4))
        F[0] = np.eye(4)
        F[1] = M[0]
        for i in range(1, NUM_JOINTS):
            np.matmul(F[i], M[i], out=F[i + 1])
        return F

    def _frame_from_chain(self, F, idx: int) -> np.ndarray:
        if idx <= 7:
            return F[idx]
        return F[7] @ self._tool[idx]

    @staticmethod
    def _check_q(q, name: str = "q") -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (NUM_JOINTS,):
            raise ValueError(f"{name}: expected {NUM_JOINTS} joint positions, got {q.size}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"{name}: contains NaN or inf")
        return q

    def pose(self, frame: str, q) -> np.ndarray:
        """4x4 transform of ``frame`` in panda_link0."""
        idx = self.frame_index(frame)
        return self._frame_from_chain(self._chain(self._check_q(q)), idx).copy()

    def poses(self, q) -> dict:
        """Every frame of :data:`FRAMES`, name -> 4x4, from one FK pass."""
        F = self._chain(self._check_q(q))
        return {name: self._frame_from_chain(F, i).copy() for i, name in enumerate(FRAMES)}

    forward_kinematics = poses

    # ------------------------------------------------------------------ Jacobians
    @staticmethod
    def _jacobian_from_chain(F, T, idx: int) -> np.ndarray:
        n = min(idx, NUM_JOINTS)  # joints that move this frame
        J = np.zeros((6, NUM_JOINTS))
        if n == 0:
            return J
        Z = F[1 : n + 1, :3, 2]  # joint axes (n, 3)
        D = T[:3, 3] - F[1 : n + 1, :3, 3]  # joint origin -> frame origin
        J[0, :n] = Z[:, 1] * D[:, 2] - Z[:, 2] * D[:, 1]
        J[1, :n] = Z[:, 2] * D[:, 0] - Z[:, 0] * D[:, 2]
        J[2, :n] = Z[:, 0] * D[:, 1] - Z[:, 1] * D[:, 0]
        J[3:, :n] = Z.T
        return J

    def zero_jacobian(self, frame: str, q) -> np.ndarray:
        """6x7 geometric Jacobian (linear; angular) of ``frame``'s origin, in the base frame."""
        idx = self.frame_index(frame)
        F = self._chain(self._check_q(q))
        return self._jacobian_from_chain(F, self._frame_from_chain(F, idx), idx)

    def body_jacobian(self, frame: str, q) -> np.ndarray:
        """6x7 Jacobian with the linear and angular parts expressed in ``frame`` itself."""
        idx = self.frame_index(frame)
        F = self._chain(self._check_q(q))
        T = self._frame_from_chain(F, idx)
        J = self._jacobian_from_chain(F, T, idx)
        Rt = T[:3, :3].T
        return np.vstack((Rt @ J[:3], Rt @ J[3:]))

    def pose_and_jacobian(self, frame: str, q) -> tuple[np.ndarray, np.ndarray]:
        idx = self.frame_index(frame)
        F = self._chain(self._check_q(q))
        T = self._frame_from_chain(F, idx)
        return T.copy(), self._jacobian_from_chain(F, T, idx)

    # ------------------------------------------------------------------ IK
    def solve_ik(
        self,
        target,
        seed=None,
        frame: str = "panda_hand",
        timeout: float | None = 0.05,
        avoid_limits_margin: float = 0.0,
        random_seed: int = 0,
        max_restarts: int = 200,
        max_solutions: int = 1,
        position_tolerance: float = POSITION_TOLERANCE,
        orientation_tolerance: float = ORIENTATION_TOLERANCE,
        max_iterations: int = 60,
        orientation_weight: float = 0.5,
    ) -> IKResult:
        """Joint positions placing ``frame`` at ``target`` (4x4 in panda_link0).

        ``seed``: start configuration (default: the start pose), clamped into the limits.
        ``timeout``: wall-clock budget in s (None: unlimited; 0: returns TIMED_OUT at once).
        ``avoid_limits_margin``: stay this far (rad) inside the FCI position limits.
        ``max_iterations``: per attempt (60).  Restarts alternate between the seed moved by a
        normal step (sigma 0.6 rad per joint) and a uniform draw inside the limits.
        ``max_solutions``: when the descent from the seed fails, keep restarting until this many
        solutions are found (or the budget or the restarts run out) and return the one nearest
        the seed; a solution reached from the seed itself is returned at once.  Raises ValueError
        naming a malformed argument.
        """
        t0 = time.perf_counter()
        idx = self.frame_index(frame)
        Tt = np.asarray(target, dtype=float)
        if Tt.shape != (4, 4):
            raise ValueError(f"target: expected a 4x4 transform, got shape {Tt.shape}")
        if not np.all(np.isfinite(Tt)):
            raise ValueError("target: contains NaN or inf")
        Rt = Tt[:3, :3]
        if np.max(np.abs(Rt.T @ Rt - np.eye(3))) > 1e-6 or np.linalg.det(Rt) < 0.0:
            raise ValueError("target: rotation part is not a proper orthonormal matrix")
        seed = START_POSE.copy() if seed is None else self._check_q(seed, "seed")
        if timeout is not None and (not math.isfinite(timeout) or timeout < 0.0):
            raise ValueError(f"timeout: must be >= 0 or None, got {timeout!r}")
        if not math.isfinite(avoid_limits_margin) or avoid_limits_margin < 0.0:
            raise ValueError(f"avoid_limits_margin: must be finite and >= 0, got {avoid_limits_margin!r}")
        lo = self.limits.q_min + avoid_limits_margin
        hi = self.limits.q_max - avoid_limits_margin
        if np.any(lo >= hi):
            raise ValueError(f"avoid_limits_margin: {avoid_limits_margin} leaves no room inside the joint limits")
        for name, v in (("position_tolerance", position_tolerance), ("orientation_tolerance", orientation_tolerance)):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name}: must be > 0, got {v!r}")
        if max_solutions < 1 or max_restarts < 0 or max_iterations < 1:
            raise ValueError("max_solutions, max_iterations must be >= 1 and max_restarts >= 0")
        deadline = math.inf if timeout is None else t0 + timeout

        def result(code, q, ep, er, iters, attempts, msg, sols=()):
            return IKResult(
                success=code == IKCode.SUCCESS,
                q=np.array(q, dtype=float),
                position_error=float(ep),
                orientation_error=float(er),
                iterations=iters,
                code=code,
                message=msg,
                attempts=attempts,
                solve_time=time.perf_counter() - t0,
                solutions=list(sols),
            )

        q_seed = np.clip(seed, lo, hi)
        dist = float(np.linalg.norm(Tt[:3, 3] - self._shoulder))
        if dist > self._reach[idx] + 1e-3:
            ep, er = self._pose_error(idx, Tt, q_seed)
            return result(
                IKCode.NO_SOLUTION,
                q_seed,
                ep,
                er,
                0,
                0,
                f"target is {dist:.3f} m from the shoulder, beyond the {self._reach[idx]:.3f} m reach of {frame}",
            )

        rng = np.random.default_rng(random_seed)
        w = np.array([1.0, 1.0, 1.0, orientation_weight, orientation_weight, orientation_weight]) ** 2
        solutions: list[tuple[np.ndarray, float, float]] = []
        best = None  # (E, q, ep, er) of the best failed attempt
        iters_total = 0
        attempts = 0
        timed_out = False
        q0 = q_seed
        while attempts <= max_restarts:
            if time.perf_counter() >= deadline:
                timed_out = True
                break
            attempts += 1
            ok, q, ep, er, E, it, timed_out = self._lm(
                idx, Tt, q0, lo, hi, w, deadline, max_iterations, position_tolerance, orientation_tolerance
            )
            iters_total += it
            if ok:
                solutions.append((q, ep, er))
                if attempts == 1 or len(solutions) >= max_solutions:
                    break  # a descent from the seed itself is taken as the nearest
            elif best is None or E < best[0]:
                best = (E, q, ep, er)
            if timed_out:
                break
            # restart: alternate near the seed and uniformly in the limits
            if attempts % 2 == 1:
                q0 = np.clip(q_seed + rng.normal(0.0, 0.6, NUM_JOINTS), lo, hi)
            else:
                q0 = rng.uniform(lo, hi)
        if solutions:
            q, ep, er = min(solutions, key=lambda s: float(np.sum((s[0] - seed) ** 2)))
            return result(
                IKCode.SUCCESS,
                q,
                ep,
                er,
                iters_total,
                attempts,
                f"solved after {attempts} attempt(s), {iters_total} iterations"
                f" ({len(solutions)} solution(s) found, nearest to the seed returned)",
                [s[0] for s in solutions],
            )
        if best is not None:
            _, q, ep, er = best
        else:  # no attempt ran (zero budget): report the clamped seed
            q = q_seed
            ep, er = self._pose_error(idx, Tt, q_seed)
        if timed_out:
            code = IKCode.TIMED_OUT
            msg = f"no solution within the {timeout:g} s budget ({attempts} attempt(s), {iters_total} iterations)"
        else:
            code = IKCode.NO_SOLUTION
            msg = f"no solution after {attempts} attempt(s), {iters_total} iterations"
        return result(code, q, ep, er, iters_total, attempts, f"{msg}; best error {ep:.4g} m, {er:.4g} rad")

    def _pose_error(self, idx, Tt, q) -> tuple[float, float]:
        e = self._error(idx, Tt, q)[2]
        return float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))

    def _error(self, idx, Tt, q):
        F = self._chain(q)
        T = self._frame_from_chain(F, idx)
        e = np.empty(6)
        e[:3] = Tt[:3, 3] - T[:3, 3]
        e[3:] = rotation_log(Tt[:3, :3] @ T[:3, :3].T)
        return F, T, e

    def _lm(self, idx, Tt, q, lo, hi, w, deadline, max_iter, tol_p, tol_r):
        """One Levenberg-Marquardt descent from ``q``; returns (ok, q, ep, er, E, iterations, timed_out)."""
        F, T, e = self._error(idx, Tt, q)
        E = 0.5 * float(e @ (w * e))
        eye = np.eye(NUM_JOINTS)
        lam_scale = 1.0
        lam_min = 1e-6
        stall = 0
        it = 0
        timed_out = False
        while True:
            ep = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            er = math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])
            if ep <= tol_p and er <= tol_r:
                return True, q, ep, er, E, it, False
            if it >= max_iter or stall >= 8:
                break
            if time.perf_counter() >= deadline:
                timed_out = True
                break
            it += 1
            J = self._jacobian_from_chain(F, T, idx)
            JtW = J.T * w
            H = JtW @ J
            g = JtW @ e
            while True:
                lam = lam_scale * E + lam_min
                dq = self._bounded_step(H + lam * eye, g, H, q, lo, hi)
                q_new = np.clip(q + dq, lo, hi)
                F_new, T_new, e_new = self._error(idx, Tt, q_new)
                E_new = 0.5 * float(e_new @ (w * e_new))
                if E_new < E:
                    stall = stall + 1 if E_new > 0.999 * E else 0
                    q, F, T, e, E = q_new, F_new, T_new, e_new, E_new
                    lam_scale = max(lam_scale * 0.3, 1e-3)
                    break
                lam_scale *= 8.0
                if lam_scale > 1e8:
                    stall = 99
                    break
            if stall >= 99:
                break
        ep = math.sqrt(float(e[:3] @ e[:3]))
        er = math.sqrt(float(e[3:] @ e[3:]))
        return False, q, ep, er, E, it, timed_out

    @staticmethod
    def _bounded_step(A, g, H, q, lo, hi):
        """Solve A dq = g with joints that would leave [lo, hi] fixed at their bound."""
        dq = np.linalg.solve(A, g)
        target = q + dq
        out = (target < lo) | (target > hi)
        if not out.any():
            return dq
        fixed = np.zeros(NUM_JOINTS, dtype=bool)
        for _ in range(NUM_JOINTS):  # a round that goes on fixes one joint more: this ends with none out
            fixed |= out
            free = ~fixed
            dq = np.where(target < lo, lo - q, np.where(target > hi, hi - q, dq))
            dq[free] = 0.0
            dq_fixed = dq.copy()
            if free.any():
                rhs = g[free] - H[np.ix_(free, fixed)] @ dq_fixed[fixed]
                dq[free] = np.linalg.solve(A[np.ix_(free, free)], rhs)
            target = q + dq
            out = ((target < lo) | (target > hi)) & free
            if not out.any():
                break
        return dq


#: Shared default instance (default F_T_EE, FCI limits).
PANDA = PandaKinematics()


def pose(frame: str, q) -> np.ndarray:
    return PANDA.pose(frame, q)


def zero_jacobian(frame: str, q) -> np.ndarray:
    return PANDA.zero_jacobian(frame, q)


def body_jacobian(frame: str, q) -> np.ndarray:
    return PANDA.body_jacobian(frame, q)


def solve_ik(target, seed=None, frame: str = "panda_hand", **kwargs) -> IKResult:
    return PANDA.solve_ik(target, seed, frame, **kwargs)
