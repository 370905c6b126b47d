"""Inverse dynamics of the arm as a compiled kernel: the recursive Newton-Euler algorithm over the
7 revolute joints, with the parameters PyBullet's model of the arm holds.

PyBullet's ``calculateInverseDynamics`` costs ~10 us a call from Python (list conversions, the
tree walk, the call itself); the loop needs two a cycle (the impedance's torque and the external
torque estimate), the state publication more.  The same computation compiled (:mod:`.compiled`)
costs ~1 us.  The parameters are *read from the PyBullet body* (:func:`chain_from_bullet`), not
from the URDF, so the kernel computes what PyBullet's own inverse dynamics computes (the tests
compare both to ~1e-10 Nm): link masses, inertias and centres of mass as PyBullet holds them
(including what ``changeDynamics`` changed: the hand's mass, a payload), joint frames and axes.

The chain: arm joint ``k`` (0..6) turns link ``k``'s frame L_k about ``axis[k]`` (in L_k) relative
to the fixed frame ``X[k]`` in L_{k-1} (L_{-1} is the world).  Rigid bodies: every PyBullet link,
attached to the arm link it moves with: links behind fixed joints (flange, hand) with constant
offsets, the fingers behind their prismatic joints at positions set by :meth:`ArmChain.set_fingers`
(rigid at those positions, as PyBullet's inverse dynamics with zero finger velocity and acceleration
treats them).
"""

from __future__ import annotations

import math

import numpy as np

from .compiled import kernel

NUM_JOINTS = 7


def _rotation(quat):
    x, y, z, w = quat
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _transform(pos, quat):
    T = np.eye(4)
    T[:3, :3] = _rotation(quat)
    T[:3, 3] = pos
    return T


class ArmChain:
    """The arm's parameters as the kernel takes them (arrays, float64, C order).

    ``X_R`` (7, 3, 3), ``X_p`` (7, 3): joint k's fixed frame in L_{k-1}; ``axis`` (7, 3) in L_k;
    ``body_link`` (n,) int64: the arm link body b rides on; ``mass`` (n,); ``com`` (n, 3) and
    ``inertia`` (n, 3, 3): centre of mass and inertia about it, in that arm link's frame;
    ``gravity`` (3,).  Finger bodies: ``finger_body`` (indices into the bodies), ``finger_com0`` and
    ``finger_axis`` (their centre of mass at finger position 0 and their joint's axis, in their arm
    link's frame), ``finger_slot`` (which of :meth:`set_fingers`' positions moves them: the index of
    their prismatic joint in :attr:`finger_joints`, the joints' link indices when read from PyBullet).
    """

    def __init__(self, X_R, X_p, axis, body_link, mass, com, inertia, gravity,
                 finger_body=(), finger_com0=(), finger_axis=(), finger_slot=None, finger_joints=()):
        n = len(mass)
        self.X_R = _param("X_R", X_R, (NUM_JOINTS, 3, 3))
        self.X_p = _param("X_p", X_p, (NUM_JOINTS, 3))
        self.axis = _param("axis", axis, (NUM_JOINTS, 3))
        self.mass = _param("mass", mass, (n,))
        self.com = _param("com", com, (n, 3))
        self.inertia = _param("inertia", inertia, (n, 3, 3))
        self.gravity = _param("gravity", gravity, (3,))
        links = np.array(body_link)
        if (links.shape != (n,) or not np.issubdtype(links.dtype, np.integer)
                or not np.all((links >= 0) & (links < NUM_JOINTS))):
            raise ValueError(f"ArmChain: body_link must give each of the {n} bodies an arm link 0..6: {body_link!r}")
        self.body_link = links.astype(np.int64)
        self.finger_body = [int(b) for b in finger_body]
        self.finger_com0 = [_param("finger_com0", c, (3,)) for c in finger_com0]
        self.finger_axis = [_param("finger_axis", a, (3,)) for a in finger_axis]
        # by default each finger body has a position of its own
        self.finger_slot = list(range(len(self.finger_body))) if finger_slot is None else [int(i) for i in finger_slot]
        self.finger_joints = [int(j) for j in finger_joints]
        if not (len(self.finger_body) == len(self.finger_com0) == len(self.finger_axis) == len(self.finger_slot)
                and all(0 <= b < n for b in self.finger_body) and all(i >= 0 for i in self.finger_slot)):
            raise ValueError("ArmChain: finger_body, finger_com0, finger_axis and finger_slot must name the same "
                             "bodies")

    def set_fingers(self, positions) -> None:
        """The finger joints' positions (m) the fingers' bodies are rigidly held at (one per joint,
        in the order of :attr:`finger_joints`)."""
        x = [float(v) for v in positions]
        if self.finger_slot and len(x) <= max(self.finger_slot):
            raise ValueError(f"ArmChain: {max(self.finger_slot) + 1} finger positions needed, got {len(x)}")
        for b, c0, a, i in zip(self.finger_body, self.finger_com0, self.finger_axis, self.finger_slot):
            self.com[b] = c0 + a * x[i]

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        """M(q) ddq + C(q, dq) dq + g(q) for three 7-vectors (a new array)."""
        out = np.empty(NUM_JOINTS)
        rnea(_arg(q), _arg(dq), _arg(ddq), self.X_R, self.X_p, self.axis, self.body_link, self.mass, self.com,
             self.inertia, self.gravity, out)
        return out

    def mass_matrix(self, q) -> np.ndarray:
        M = np.empty((NUM_JOINTS, NUM_JOINTS))
        mass_matrix(_arg(q), self.X_R, self.X_p, self.axis, self.body_link, self.mass, self.com, self.inertia, M)
        return M


def _param(name: str, value, shape: tuple) -> np.ndarray:
    """A parameter array: a fresh contiguous float64 copy of ``shape``, every value finite."""
    arr = np.array(value, dtype=float)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        what = "non-finite values" if arr.shape == shape else f"shape {arr.shape}"
        raise ValueError(f"ArmChain: {name} must be {shape} finite values, got {what}")
    return arr


def _arg(value) -> np.ndarray:
    """A 7-vector as the kernels take it: a writable, contiguous float64 array (as is if it is one).

    Always the same array type: numba compiles a kernel again for each new argument type (a read-only
    array is one), and a compilation takes a second, which must not happen in the 1 kHz loop."""
    if (type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (NUM_JOINTS,)
            and value.flags.c_contiguous and value.flags.writeable):
        return value
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.shape != (NUM_JOINTS,):
        raise ValueError(f"need {NUM_JOINTS} values, got shape {np.shape(value)}")
    return arr


def chain_from_bullet(client, body: int, arm_joints, gravity) -> ArmChain:
    """The :class:`ArmChain` of a fixed-base PyBullet body whose joints ``arm_joints`` (7 indices,
    revolute, each the child of the one before) are the arm; every other link rides rigidly on the
    nearest arm link it hangs from (fixed joints, and prismatic joints at positions set by
    :meth:`ArmChain.set_fingers`: the fingers).

    Read from PyBullet's own kinematics, not from getJointInfo's frames (whose conventions differ
    between URDF-loaded and created bodies): the body is posed at q = 0 and each joint moved alone
    (the joints are put back afterwards); every pose is a centre-of-mass frame, which getLinkState
    returns in double precision.  Link k's frame L_k: its centre-of-mass orientation, its origin on
    the joint axis."""
    arm = [int(j) for j in arm_joints]
    if len(arm) != NUM_JOINTS:
        raise ValueError(f"need {NUM_JOINTS} arm joints, got {arm}")
    n_links = client.getNumJoints(body)
    info = [client.getJointInfo(body, j) for j in range(n_links)]
    dyn = [client.getDynamicsInfo(body, j) for j in range(n_links)]

    def parent(j):
        return int(info[j][16])

    def name(j):
        return info[j][1].decode()

    for k, j in enumerate(arm):
        if info[j][2] != 0:  # pybullet.JOINT_REVOLUTE
            raise ValueError(f"arm joint {name(j)} is not revolute")
        if k == 0 and parent(j) != -1:
            raise ValueError("the first arm joint must hang from the base")
        if k and parent(j) != arm[k - 1]:
            raise ValueError(f"arm joint {name(j)} does not follow {name(arm[k - 1])}")
    carrier = {j: k for k, j in enumerate(arm)}
    slider = {}  # link -> the prismatic joint it moves with
    for j in range(n_links):  # PyBullet orders links parents first
        if j in carrier:
            continue
        p = parent(j)
        if p not in carrier:
            raise ValueError(f"link {info[j][12].decode()} does not ride on the arm")
        if info[j][2] not in (1, 4):  # prismatic, fixed
            raise ValueError(f"joint {name(j)}: only fixed and prismatic joints may hang from the arm")
        carrier[j] = carrier[p]
        if info[j][2] == 1:
            slider[j] = j
        elif p in slider:
            slider[j] = slider[p]
    movable = [j for j in range(n_links) if info[j][2] != 4]
    saved = [client.getJointState(body, j)[:2] for j in movable]

    def pose(q_of=None):
        for j in movable:
            client.resetJointState(body, j, 0.0 if q_of is None else q_of.get(j, 0.0))
        return [_transform(*client.getLinkState(body, j, computeForwardKinematics=1)[:2]) for j in range(n_links)]

    try:
        W_C = pose()  # every link's centre-of-mass frame at q = 0
        W_L = []
        axes = []
        for j in arm:
            turned = pose({j: 0.5})[j]
            R0, c0 = W_C[j][:3, :3], W_C[j][:3, 3]
            Rw = turned[:3, :3] @ R0.T  # the joint's rotation, in the world
            # the axis from the rotation's skew part (2 sin(angle) times the unit axis)
            a = np.array([Rw[2, 1] - Rw[1, 2], Rw[0, 2] - Rw[2, 0], Rw[1, 0] - Rw[0, 1]])
            a /= np.linalg.norm(a)
            # a point of the axis: turned c = Rw (c0 - p) + p  =>  (I - Rw) p = turned c - Rw c0
            pivot = np.linalg.lstsq(np.eye(3) - Rw, turned[:3, 3] - Rw @ c0, rcond=None)[0]
            L = np.eye(4)
            L[:3, :3], L[:3, 3] = R0, pivot
            W_L.append(L)
            axes.append(R0.T @ a)
        finger_axis = {}
        for j in set(slider.values()):
            moved = pose({j: 0.01})
            L = W_L[carrier[j]]
            finger_axis[j] = L[:3, :3].T @ (moved[j][:3, 3] - W_C[j][:3, 3]) / 0.01
    finally:
        for j, (x, v) in zip(movable, saved):
            client.resetJointState(body, j, x, v)
    X = [W_L[0]] + [np.linalg.inv(W_L[k - 1]) @ W_L[k] for k in range(1, NUM_JOINTS)]
    body_link, mass, com, inertia = [], [], [], []
    finger_body, finger_com0, finger_axes, finger_slot = [], [], [], []
    finger_joints = sorted(set(slider.values()))
    for j in range(n_links):  # every link (a massless one adds nothing)
        k = carrier[j]
        T = np.linalg.inv(W_L[k]) @ W_C[j]
        R = T[:3, :3]
        body_link.append(k)
        mass.append(float(dyn[j][0]))
        com.append(T[:3, 3].copy())
        inertia.append(R @ np.diag(np.asarray(dyn[j][2], dtype=float)) @ R.T)
        if j in slider:
            finger_body.append(j)
            finger_com0.append(T[:3, 3].copy())
            finger_axes.append(finger_axis[slider[j]])
            finger_slot.append(finger_joints.index(slider[j]))
    return ArmChain([T[:3, :3] for T in X], [T[:3, 3] for T in X], axes, body_link, mass, com, inertia,
                    gravity, finger_body, finger_com0, finger_axes, finger_slot, finger_joints)


# -- kernels ---------------------------------------------------------------------------------------

def _rnea(q, dq, ddq, X_R, X_p, axis, body_link, mass, com, inertia, gravity, out):
    """Recursive Newton-Euler in world coordinates: ``out`` gets M(q) ddq + C(q, dq) dq + g(q)
    (``gravity`` the world's gravity vector; zeros: no gravity term)."""
    n = 7
    R = np.zeros((n, 3, 3))   # link k's orientation
    o = np.zeros((n, 3))      # its origin (on the joint axis)
    z = np.zeros((n, 3))      # its joint axis
    W = np.zeros((n, 3))      # angular velocity
    WD = np.zeros((n, 3))     # angular acceleration
    AO = np.zeros((n, 3))     # acceleration of its origin, gravity as an upward acceleration of the base
    Rp = np.eye(3)
    op = np.zeros(3)
    w = np.zeros(3)
    wd = np.zeros(3)
    a = np.zeros(3)
    for i in range(3):
        a[i] = -gravity[i]
    A = np.zeros((3, 3))
    for k in range(n):
        for i in range(3):  # A = Rp X_R[k]: the joint frame before its rotation
            for j in range(3):
                A[i, j] = Rp[i, 0] * X_R[k, 0, j] + Rp[i, 1] * X_R[k, 1, j] + Rp[i, 2] * X_R[k, 2, j]
        ax, ay, az = axis[k, 0], axis[k, 1], axis[k, 2]
        c, s = math.cos(q[k]), math.sin(q[k])
        t = 1.0 - c
        r00, r01, r02 = c + t * ax * ax, t * ax * ay - s * az, t * ax * az + s * ay
        r10, r11, r12 = t * ax * ay + s * az, c + t * ay * ay, t * ay * az - s * ax
        r20, r21, r22 = t * ax * az - s * ay, t * ay * az + s * ax, c + t * az * az
        for i in range(3):
            R[k, i, 0] = A[i, 0] * r00 + A[i, 1] * r10 + A[i, 2] * r20
            R[k, i, 1] = A[i, 0] * r01 + A[i, 1] * r11 + A[i, 2] * r21
            R[k, i, 2] = A[i, 0] * r02 + A[i, 1] * r12 + A[i, 2] * r22
            o[k, i] = op[i] + Rp[i, 0] * X_p[k, 0] + Rp[i, 1] * X_p[k, 1] + Rp[i, 2] * X_p[k, 2]
            z[k, i] = A[i, 0] * ax + A[i, 1] * ay + A[i, 2] * az  # an axis is fixed under its own rotation
        # the origin's acceleration: a + wd x d + w x (w x d), d = o_k - o_{k-1} (parent's w, wd)
        d0, d1, d2 = o[k, 0] - op[0], o[k, 1] - op[1], o[k, 2] - op[2]
        u0 = w[1] * d2 - w[2] * d1
        u1 = w[2] * d0 - w[0] * d2
        u2 = w[0] * d1 - w[1] * d0
        a0 = a[0] + (wd[1] * d2 - wd[2] * d1) + (w[1] * u2 - w[2] * u1)
        a1 = a[1] + (wd[2] * d0 - wd[0] * d2) + (w[2] * u0 - w[0] * u2)
        a2 = a[2] + (wd[0] * d1 - wd[1] * d0) + (w[0] * u1 - w[1] * u0)
        # w_k = w + z dq_k; wd_k = wd + z ddq_k + w x (z dq_k)
        zq0, zq1, zq2 = z[k, 0] * dq[k], z[k, 1] * dq[k], z[k, 2] * dq[k]
        wd0 = wd[0] + z[k, 0] * ddq[k] + (w[1] * zq2 - w[2] * zq1)
        wd1 = wd[1] + z[k, 1] * ddq[k] + (w[2] * zq0 - w[0] * zq2)
        wd2 = wd[2] + z[k, 2] * ddq[k] + (w[0] * zq1 - w[1] * zq0)
        w[0] += zq0
        w[1] += zq1
        w[2] += zq2
        wd[0], wd[1], wd[2] = wd0, wd1, wd2
        a[0], a[1], a[2] = a0, a1, a2
        for i in range(3):
            W[k, i] = w[i]
            WD[k, i] = wd[i]
            AO[k, i] = a[i]
            op[i] = o[k, i]
            for j in range(3):
                Rp[i, j] = R[k, i, j]
    # every body's inertial force and moment, gathered on its arm link (moment about the link's origin)
    F = np.zeros((n, 3))
    N = np.zeros((n, 3))
    Iw = np.zeros((3, 3))
    B = np.zeros((3, 3))
    for b in range(mass.shape[0]):
        k = body_link[b]
        r0 = R[k, 0, 0] * com[b, 0] + R[k, 0, 1] * com[b, 1] + R[k, 0, 2] * com[b, 2]
        r1 = R[k, 1, 0] * com[b, 0] + R[k, 1, 1] * com[b, 1] + R[k, 1, 2] * com[b, 2]
        r2 = R[k, 2, 0] * com[b, 0] + R[k, 2, 1] * com[b, 1] + R[k, 2, 2] * com[b, 2]
        w0, w1, w2 = W[k, 0], W[k, 1], W[k, 2]
        e0, e1, e2 = WD[k, 0], WD[k, 1], WD[k, 2]
        # centre-of-mass acceleration: a_o + wd x r + w x (w x r)
        u0 = w1 * r2 - w2 * r1
        u1 = w2 * r0 - w0 * r2
        u2 = w0 * r1 - w1 * r0
        c0 = AO[k, 0] + (e1 * r2 - e2 * r1) + (w1 * u2 - w2 * u1)
        c1 = AO[k, 1] + (e2 * r0 - e0 * r2) + (w2 * u0 - w0 * u2)
        c2 = AO[k, 2] + (e0 * r1 - e1 * r0) + (w0 * u1 - w1 * u0)
        m = mass[b]
        f0, f1, f2 = m * c0, m * c1, m * c2
        # inertia in the world: R I R^T
        for i in range(3):
            for j in range(3):
                B[i, j] = R[k, i, 0] * inertia[b, 0, j] + R[k, i, 1] * inertia[b, 1, j] + R[k, i, 2] * inertia[b, 2, j]
        for i in range(3):
            for j in range(3):
                Iw[i, j] = B[i, 0] * R[k, j, 0] + B[i, 1] * R[k, j, 1] + B[i, 2] * R[k, j, 2]
        h0 = Iw[0, 0] * w0 + Iw[0, 1] * w1 + Iw[0, 2] * w2
        h1 = Iw[1, 0] * w0 + Iw[1, 1] * w1 + Iw[1, 2] * w2
        h2 = Iw[2, 0] * w0 + Iw[2, 1] * w1 + Iw[2, 2] * w2
        # moment about the centre of mass: I wd + w x (I w); about o_k: + r x f
        n0 = Iw[0, 0] * e0 + Iw[0, 1] * e1 + Iw[0, 2] * e2 + (w1 * h2 - w2 * h1) + (r1 * f2 - r2 * f1)
        n1 = Iw[1, 0] * e0 + Iw[1, 1] * e1 + Iw[1, 2] * e2 + (w2 * h0 - w0 * h2) + (r2 * f0 - r0 * f2)
        n2 = Iw[2, 0] * e0 + Iw[2, 1] * e1 + Iw[2, 2] * e2 + (w0 * h1 - w1 * h0) + (r0 * f1 - r1 * f0)
        F[k, 0] += f0
        F[k, 1] += f1
        F[k, 2] += f2
        N[k, 0] += n0
        N[k, 1] += n1
        N[k, 2] += n2
    # backward: what link k transmits to its parent (force g, moment t about o_k); link 7 none
    g0 = g1 = g2 = 0.0
    t0 = t1 = t2 = 0.0
    for k in range(n - 1, -1, -1):
        # the child's force and moment (about o_{k+1}) moved to o_k: t + d x g, d = o_{k+1} - o_k
        d0 = d1 = d2 = 0.0
        if k < n - 1:
            d0, d1, d2 = o[k + 1, 0] - o[k, 0], o[k + 1, 1] - o[k, 1], o[k + 1, 2] - o[k, 2]
        t0, t1, t2 = (N[k, 0] + t0 + (d1 * g2 - d2 * g1), N[k, 1] + t1 + (d2 * g0 - d0 * g2),
                      N[k, 2] + t2 + (d0 * g1 - d1 * g0))
        g0, g1, g2 = F[k, 0] + g0, F[k, 1] + g1, F[k, 2] + g2
        out[k] = z[k, 0] * t0 + z[k, 1] * t1 + z[k, 2] * t2
    return out


def _mass_matrix(q, X_R, X_p, axis, body_link, mass, com, inertia, M):
    """M(q), column by column: the inverse dynamics of a unit acceleration, no velocity, no gravity."""
    zero = np.zeros(7)
    e = np.zeros(7)
    g = np.zeros(3)
    col = np.zeros(7)
    for j in range(7):
        e[j] = 1.0
        _rnea_k(q, zero, e, X_R, X_p, axis, body_link, mass, com, inertia, g, col)
        for i in range(7):
            M[i, j] = col[i]
        e[j] = 0.0
    # symmetric by construction up to rounding: make it exactly so
    for i in range(7):
        for j in range(i + 1, 7):
            v = 0.5 * (M[i, j] + M[j, i])
            M[i, j] = v
            M[j, i] = v
    return M


_rnea_k = kernel(_rnea)
rnea = _rnea_k
mass_matrix = kernel(_mass_matrix)

