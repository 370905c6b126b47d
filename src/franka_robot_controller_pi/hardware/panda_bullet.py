"""The simulated Panda: pybullet_data's ``franka_panda/panda.urdf`` in a PyBullet client of its own.

Everything goes through a :class:`pybullet_utils.bullet_client.BulletClient` (never the
module-global ``pybullet`` state), so several simulations -- one per test -- can live in
one process.

Simulation (:class:`PandaBullet`):

- fixed base, gravity -9.81 m/s^2 along -z, fixed 1 ms steps (``setTimeStep``), no real-time;
- the default velocity motors of the seven arm joints are switched off (VELOCITY_CONTROL with
  zero force), so the arm moves only under the torques given to :meth:`PandaBullet.apply_torques`;
- the Franka Hand (``load_gripper=True``, the default): its two finger joints are driven by
  :mod:`gripper` through :meth:`PandaBullet.drive_fingers` (position motors with a speed and a
  force limit, one target for both: the width is their sum) and held by :meth:`lock_fingers`
  when the hand is at rest: joint limits pinned at the current positions plus the motors, so
  the fingers are rigid, as the model assumes (zero finger velocity and acceleration; the
  forward and inverse dynamics agree to <= 1e-4 rad/s^2).  The hand weighs 0.73 kg in all
  (Franka's figure: the hand link scaled to 0.53 kg, each finger 0.1 kg), the finger pads'
  contact is stiff (3e5 N/m: 0.5 mm at 140 N).  ``load_gripper=False``: a bare flange, from a
  variant of the URDF without ``panda_hand``, the fingers and ``panda_grasptarget``; 7 DOF;
  ``panda_EE`` is then the flange ``panda_link8`` (F_T_EE = identity, as Desk sets it without
  a hand);
- joint damping and friction as the URDF (none); PyBullet's default *link* velocity damping
  (0.04) is set to 0 so the simulated dynamics are exactly those of the model's inverse
  dynamics and mass matrix;
- link inertias: PyBullet's default (recomputed from mass and collision shape); the URDF's
  placeholder 0.1 kg m^2 tensors are not used.  The model uses the same body, so model and
  simulation agree whatever the choice;
- optional hard joint stops (``hard_limits``): the URDF's joint limits are replaced by the
  given ones (franka_sim_hw passes the FCI table), PyBullet's joint-limit constraint then
  keeps the simulated joint inside them whatever torque is applied.

Model (:class:`PandaModel`, a :class:`hardware_interface.RobotModel`): pose, zero/body
Jacobians, mass matrix, Coriolis and gravity vectors at any given ``q`` (and ``dq``), for the
frames ``panda_link0`` .. ``panda_link8``, ``panda_hand`` and ``panda_EE`` (without the hand:
``panda_link0`` .. ``panda_link8`` and ``panda_EE`` = ``panda_link8``), with the fingers where
the simulation last reported them (:meth:`PandaModel.set_fingers`).  ``panda_EE`` is
franka_ros' default end-effector frame for the Franka Hand: ``panda_hand`` translated by
0.1034 m along its z axis (F_T_EE of libfranka).  PyBullet's ``panda_grasptarget`` link
(hand + 0.105 m) is *not* used.  The model owns a second DIRECT client with its own copy of
the arm, so evaluating it at some ``q`` never disturbs the simulation.

Payload (:meth:`PandaBullet.set_payload`, libfranka's setLoad): the load's mass is added to the
``panda_hand`` link (``changeDynamics``, in the simulation and in the model's client alike), at the
hand's centre of mass, with the load's inertia about that point (parallel-axis term included;
the principal-axis diagonal in the hand's inertial axes, PyBullet keeps no products of inertia).
Its weight then acts at the hand's centre of mass, not at the load's: every step the simulation
applies the difference, the pure moment d x (m g) (d from the hand's centre of mass to the
load's), to the hand (``applyExternalTorque``), and the model's inverse dynamics subtract the same
moment's joint torques.  Gravity and statics of the payload are therefore exact; its inertia is
exact in mass, approximate in rotation (no products of inertia, no coupling term of the offset).

PyBullet's dynamics functions want the full list of movable joints, 9 of them (7 arm joints
and 2 fingers; 7 without the hand); the 7 <-> 9 mapping is done here, the outside world sees
7-vectors only.
"""

from __future__ import annotations

import os
import re
import tempfile
from typing import Optional

import numpy as np
import pybullet_data

from ..panda import limits
from ..panda.kinematics import FLANGE_D
from . import compiled, rigid_body
from .franka_model import F_T_HAND, NO_LOAD, RigidLoad, make_transform
from .hardware_interface import RobotModel
from .native_output import quiet_native_output

with quiet_native_output():  # "pybullet build time: ..." on stderr
    import pybullet
    from pybullet_utils.bullet_client import BulletClient
from .panda_urdf import HAND_LINKS, URDF_RELATIVE_PATH, urdf_path, urdf_text  # noqa: F401 - re-exported

GRAVITY = -9.81
FINGER_OPENING = 0.04  # m, each finger joint (fully open)
FINGER_FORCE = 200.0  # N, position motor holding the fingers
#: The Franka Hand's mass (kg, with its fingers; Franka's datasheet, m_ee of FrankaState).
HAND_MASS = 0.73
#: franka_description's panda_link7 (inertial.yaml): kg, and the diagonal of its inertia, kg m^2.
LINK7_MASS = 0.735522
LINK7_INERTIA = (0.012516, 0.010027, 0.004815)
#: The gear constraint coupling the fingers (error reduction, N).
FINGER_GEAR_ERP = 0.2
FINGER_GEAR_FORCE = 1000.0
#: Finger pad contact (N/m, N s/m): stiff, so a 140 N grasp presses the pads in by ~0.5 mm.
FINGER_CONTACT_STIFFNESS = 3.0e5
FINGER_CONTACT_DAMPING = 1.0e4
#: franka_ros' F_T_EE for the Franka Hand: 0.1034 m along the hand's (flange-rotated) z axis.
EE_OFFSET = np.array([0.0, 0.0, 0.1034])

ARM_JOINT_NAMES = limits.JOINT_NAMES
FINGER_JOINT_NAMES = limits.FINGER_JOINT_NAMES
#: Frames the model knows (with the hand).  panda_link0 is the (fixed) base.
FRAMES: tuple[str, ...] = tuple(f"panda_link{i}" for i in range(9)) + ("panda_hand", "panda_EE")
#: Frames without the hand: panda_EE is the flange.
FRAMES_NO_HAND: tuple[str, ...] = tuple(f"panda_link{i}" for i in range(9)) + ("panda_EE",)


def frames(load_gripper: bool = True) -> tuple:
    return FRAMES if load_gripper else FRAMES_NO_HAND


def ee_offset(load_gripper: bool = True) -> np.ndarray:
    """panda_EE in its carrier link (panda_hand with the hand, else the flange panda_link8)."""
    return EE_OFFSET.copy() if load_gripper else np.zeros(3)


def _ee_link(load_gripper: bool) -> str:
    return "panda_hand" if load_gripper else "panda_link8"


def _vec7(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (limits.NUM_JOINTS,):
        raise ValueError(f"{name} must have {limits.NUM_JOINTS} elements, got shape {np.shape(value)}")
    return arr


def _rotation(quat) -> np.ndarray:
    """3x3 rotation matrix of an (x, y, z, w) quaternion."""
    x, y, z, w = quat
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    return np.array(
        [
            [1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)],
            [2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)],
            [2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)],
        ]
    )


def _transform(pos, quat) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _rotation(quat)
    T[:3, 3] = pos
    return T


#: The flange in link 7's frame (URDF panda_joint8): a payload on a bare flange rides on link 7.
LINK7_T_FLANGE = make_transform(np.eye(3), (0.0, 0.0, FLANGE_D))


class _Body:
    """Joint/link indices of one loaded panda.urdf (shared by the sim and the model)."""

    def __init__(self, client: BulletClient, body: int, load_gripper: bool = True):
        self.client, self.body = client, body
        self.has_hand = load_gripper
        joint_by_name, link_by_name = {}, {"panda_link0": -1}
        movable = []
        for j in range(client.getNumJoints(body)):
            info = client.getJointInfo(body, j)
            jname, jtype, lname = info[1].decode(), info[2], info[12].decode()
            joint_by_name[jname] = j
            link_by_name[lname] = j  # a link's index is the index of its parent joint
            if jtype != pybullet.JOINT_FIXED:
                movable.append(jname)
        finger_names = FINGER_JOINT_NAMES if load_gripper else ()
        missing = [n for n in ARM_JOINT_NAMES + finger_names if n not in joint_by_name]
        if missing:
            raise RuntimeError(f"{urdf_path()}: joints {missing} not found")
        self.arm = [joint_by_name[n] for n in ARM_JOINT_NAMES]
        self.fingers = [joint_by_name[n] for n in finger_names]
        # Order of the DOF vectors PyBullet's dynamics functions take: movable joints by index.
        self.dof_joints = sorted(joint_by_name[n] for n in movable)
        self.n_dof = 9 if load_gripper else 7
        if len(self.dof_joints) != self.n_dof:
            raise RuntimeError(f"{urdf_path()}: expected {self.n_dof} movable joints, found {len(self.dof_joints)}")
        self.arm_dof = [self.dof_joints.index(j) for j in self.arm]  # positions 0..6 in the 9-vector
        self.finger_dof = [self.dof_joints.index(j) for j in self.fingers]
        self._urdf_order = self.arm_dof == list(range(7)) and self.finger_dof == ([7, 8] if load_gripper else [])
        # Finger positions the DOF vectors carry (the simulation's, kept current by the model's owner).
        self.finger_q = [FINGER_OPENING] * len(self.fingers)
        self.link = link_by_name
        # Link frame in its centre-of-mass frame.  getLinkState's worldLinkFrame pose comes back
        # in single precision; the COM pose is double, so link frames are built from it.
        self.com_T_link = {}
        for idx in link_by_name.values():
            if idx >= 0:
                dyn = client.getDynamicsInfo(body, idx)
                self.com_T_link[idx] = np.linalg.inv(_transform(dyn[3], dyn[4]))
        self.flange = link_by_name["panda_link8"]
        # The link a payload (set_load) is attached to: the hand, or link 7 on a bare flange.
        self.hand = link_by_name["panda_hand"] if load_gripper else link_by_name["panda_link7"]
        dyn = client.getDynamicsInfo(body, self.hand)
        self.hand_mass = float(dyn[0])
        self.hand_inertia = np.asarray(dyn[2], dtype=float)  # principal moments, its inertial axes
        # That link's inertial frame in the flange frame.
        F_T_link = F_T_HAND if load_gripper else np.linalg.inv(LINK7_T_FLANGE)
        self.F_T_hand_com = F_T_link @ _transform(dyn[3], dyn[4])
        # Link i of the chain (0 = base, 8 = flange) as a PyBullet link index.
        self.chain = [link_by_name[f"panda_link{i}"] for i in range(9)]

    def link_transform(self, link_state, link: int) -> np.ndarray:
        """World pose of a link's frame from a getLinkState result (double precision)."""
        return _transform(link_state[0], link_state[1]) @ self.com_T_link[link]

    def full(self, q7: np.ndarray, fingers: Optional[float] = None) -> list:
        """A 7-vector as PyBullet's DOF list (fingers at ``fingers``, default :attr:`finger_q`)."""
        fq = self.finger_q if fingers is None else [fingers] * len(self.fingers)
        if self._urdf_order:
            # the Panda URDF's order: arm first, then the fingers (the 1 kHz path)
            out = np.asarray(q7, dtype=float).tolist()
            out.extend(fq)
            return out
        out = [0.0] * self.n_dof
        for k, i in enumerate(self.arm_dof):
            out[i] = float(q7[k])
        for k, i in enumerate(self.finger_dof):
            out[i] = fq[k]
        return out


def display_problem(env=None) -> Optional[str]:
    """Why a PyBullet GUI window cannot open here (no X display), or None.

    PyBullet's GUI needs an X server; without one it prints "cannot connect to X server" and
    ends the process, so this is checked before connecting."""
    env = os.environ if env is None else env
    display = env.get("DISPLAY", "")
    if not display:
        return "no display (DISPLAY is not set) for the PyBullet GUI: use gui:=false or set DISPLAY"
    local = re.fullmatch(r"(?:unix)?:(\d+)(?:\.\d+)?", display)
    if local and not os.path.exists(f"/tmp/.X11-unix/X{local.group(1)}"):
        return (f"no display: DISPLAY={display} but no X server listens there (/tmp/.X11-unix/X{local.group(1)} "
                "is missing): use gui:=false or set DISPLAY")
    return None


def _connect(gui: bool = False) -> BulletClient:
    """A PyBullet client; DIRECT ones quietly ("argv[0]=" otherwise on every connect)."""
    if gui:
        problem = display_problem()
        if problem:
            raise ValueError(problem)
        return BulletClient(connection_mode=pybullet.GUI)
    with quiet_native_output(fds=(1,)):
        return BulletClient(connection_mode=pybullet.DIRECT)


class _Payload:
    """What a payload changes in one client's hand link, and the gravity-moment correction."""

    def __init__(self, body: _Body, load: RigidLoad):
        self.load = load
        R = body.F_T_hand_com[:3, :3]  # hand inertial axes in F
        c_h = body.F_T_hand_com[:3, 3]
        d = load.com - c_h  # hand COM -> load COM, in F
        # The load's inertia about the hand's centre of mass, in the hand's inertial axes.
        I = load.inertia + load.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
        I_h = R.T @ I @ R
        self.mass = body.hand_mass + load.mass
        self.inertia_diagonal = (body.hand_inertia + np.diag(I_h)).tolist()
        self.d_flange = d  # in F
        self.weight = np.array([0.0, 0.0, GRAVITY * load.mass])
        self.active = load.mass > 0.0 and bool(np.any(d != 0.0))

    def moment(self, R_flange: np.ndarray, gravity_scale: float = 1.0) -> np.ndarray:
        """World moment that moves the load's weight from the hand's centre of mass to its own."""
        return np.cross(R_flange @ self.d_flange, gravity_scale * self.weight)


def _apply_payload(client: BulletClient, body_id: int, body: _Body, load: RigidLoad) -> _Payload:
    pay = _Payload(body, load)
    client.changeDynamics(body_id, body.hand, mass=pay.mass, localInertiaDiagonal=pay.inertia_diagonal)
    return pay


def _load(client: BulletClient, load_gripper: bool = True) -> int:
    client.setAdditionalSearchPath(pybullet_data.getDataPath())
    if load_gripper:
        body = client.loadURDF(URDF_RELATIVE_PATH, basePosition=[0, 0, 0], useFixedBase=True)
    else:
        # loadURDF wants a file: the variant without the hand, its meshes by absolute path.
        fd, path = tempfile.mkstemp(prefix="panda_no_hand_", suffix=".urdf")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(urdf_text(load_gripper=False))
            body = client.loadURDF(path, basePosition=[0, 0, 0], useFixedBase=True)
        finally:
            os.remove(path)
    if load_gripper:
        _set_hand_mass(client, body)
    else:
        # pybullet_data's link7 is a 0.2 kg placeholder (5.9e-4 kg m^2 about its axis); alone, without
        # the hand's inertia, the default joint-7 damping (5 Nm s/rad) is unstable at 1 kHz.  The bare
        # flange gets franka_description's link7 mass and principal inertia instead.
        link7 = next(j for j in range(client.getNumJoints(body)) if client.getJointInfo(body, j)[12] == b"panda_link7")
        client.changeDynamics(body, link7, mass=LINK7_MASS, localInertiaDiagonal=list(LINK7_INERTIA))
    return body


def _set_hand_mass(client: BulletClient, body: int) -> None:
    """The hand link scaled so that hand + fingers weigh :data:`HAND_MASS` (inertia scaled alike)."""
    links = {client.getJointInfo(body, j)[12].decode(): j for j in range(client.getNumJoints(body))}
    fingers = sum(client.getDynamicsInfo(body, links[n])[0] for n in ("panda_leftfinger", "panda_rightfinger"))
    hand = links["panda_hand"]
    mass, _, inertia = client.getDynamicsInfo(body, hand)[:3]
    new = HAND_MASS - fingers
    client.changeDynamics(body, hand, mass=new, localInertiaDiagonal=[v * new / mass for v in inertia])


class PandaModel(RobotModel):
    """Kinematics and dynamics of the arm at any state, in a DIRECT client of its own.

    Frames: ``panda_link0`` .. ``panda_link8``, ``panda_hand``, ``panda_EE`` (hand + 0.1034 m z).
    Jacobians are 6x7, rows (vx, vy, vz, wx, wy, wz), expressed in the base frame
    (zero Jacobian) or in the frame itself (body Jacobian, from :class:`RobotModel`).
    """

    def __init__(self, load_gripper: bool = True):
        self._p = _connect()
        self._p.setGravity(0.0, 0.0, GRAVITY)  # calculateInverseDynamics uses the client's gravity
        self._id = _load(self._p, load_gripper)
        self._b = _Body(self._p, self._id, load_gripper)
        self.frames = frames(load_gripper)
        self._zero9 = [0.0] * self._b.n_dof
        self._payload = _Payload(self._b, NO_LOAD)
        self._q_set: Optional[np.ndarray] = None
        self._reset = self._p.resetJointStatesMultiDof
        self._link_state = self._p.getLinkState
        self._id_fn = self._p.calculateInverseDynamics
        self._mass_fn = self._p.calculateMassMatrix
        self._jac_fn = self._p.calculateJacobian
        self._chain = self._make_chain()
        # Each frame as (link carrying it, offset of its origin in that link's frame).
        self._frame_link: dict = {}
        self._frame_offset: dict = {}
        for name in self.frames:
            link = self._b.link[_ee_link(load_gripper) if name == "panda_EE" else name]
            self._frame_link[name] = link
            self._frame_offset[name] = ee_offset(load_gripper) if name == "panda_EE" else np.zeros(3)

    def set_fingers(self, q1: float, q2: float) -> None:
        """Finger joint positions (m) the model evaluates the arm with (the simulation's)."""
        fq = self._b.finger_q
        if fq and (fq[0] != q1 or fq[1] != q2):
            fq[0], fq[1] = float(q1), float(q2)
            self._q_set = None
            if self._chain is not None:
                self._chain_fingers()

    def _make_chain(self) -> Optional[rigid_body.ArmChain]:
        """The compiled inverse dynamics' parameters, read from this client's arm (None without numba)."""
        if not compiled.ENABLED:
            return None
        chain = rigid_body.chain_from_bullet(self._p, self._id, self._b.arm, (0.0, 0.0, GRAVITY))
        self._q_set = None  # chain_from_bullet posed the body
        self._finger_order = [self._b.fingers.index(j) for j in chain.finger_joints]
        self._chain = chain
        self._chain_fingers()
        return chain

    def _chain_fingers(self) -> None:
        fq = self._b.finger_q
        self._chain.set_fingers([fq[i] for i in self._finger_order])

    @property
    def chain(self) -> Optional[rigid_body.ArmChain]:
        """The compiled inverse dynamics' parameters when they give the whole model (numba present,
        no payload correction needed), else None: then use :meth:`inverse_dynamics`."""
        return None if self._payload.active else self._chain

    # -- helpers ---------------------------------------------------------------
    def _frame(self, frame: str) -> int:
        try:
            return self._frame_link[frame]
        except KeyError:
            raise KeyError(f"unknown frame {frame!r}; expected one of {', '.join(self.frames)}") from None

    def _set_q(self, q: np.ndarray) -> None:
        if self._q_set is not None and np.array_equal(q, self._q_set):
            return
        full = self._b.full(q)
        self._reset(self._id, self._b.dof_joints, [[v] for v in full])
        self._q_set = q.copy()

    # -- chain primitives (frames: franka_model.FrankaModel) ------------------------
    def link_pose(self, link: int, q) -> np.ndarray:
        """4x4 pose of chain link ``link`` (0 = base .. 8 = flange) at ``q``."""
        if link == 0:
            return np.eye(4)
        idx = self._b.chain[link]
        self._set_q(_vec7("q", q))
        return self._b.link_transform(self._link_state(self._id, idx, computeForwardKinematics=1), idx)

    def link_jacobian(self, link: int, q, point=(0.0, 0.0, 0.0)) -> np.ndarray:
        """6x7 zero Jacobian of the point ``point`` (in chain link ``link``'s frame) at ``q``."""
        if link == 0:
            return np.zeros((6, limits.NUM_JOINTS))
        lin, ang = self._jac_fn(self._id, self._b.chain[link], [float(point[0]), float(point[1]), float(point[2])],
                                self._b.full(_vec7("q", q)), self._zero9, self._zero9)
        return np.array((lin, ang)).reshape(6, -1)[:, self._b.arm_dof]

    # -- payload ------------------------------------------------------------------
    @property
    def payload(self) -> RigidLoad:
        return self._payload.load

    def set_payload(self, load: RigidLoad) -> None:
        """The payload the model carries (see the module docstring).

        PyBullet builds its inverse-dynamics tree of a body once, at the first
        calculateInverseDynamics / calculateMassMatrix, and does not rebuild it after
        changeDynamics: the model's client is therefore reset and the arm loaded afresh."""
        p = self._p
        p.resetSimulation()
        p.setGravity(0.0, 0.0, GRAVITY)
        self._id = _load(p)
        self._b = _Body(p, self._id)
        self._q_set = None
        self._payload = _apply_payload(p, self._id, self._b, load)
        self._chain = self._make_chain()

    def _payload_torque(self, q: np.ndarray, gravity_scale: float = 1.0) -> np.ndarray:
        """Joint torques of the payload's gravity-moment correction, J_w^T m."""
        self._set_q(q)
        st = self._link_state(self._id, self._b.flange, computeForwardKinematics=1)
        R = self._b.link_transform(st, self._b.flange)[:3, :3]
        m = self._payload.moment(R, gravity_scale)
        _, ang = self._jac_fn(self._id, self._b.flange, [0.0, 0.0, 0.0], self._b.full(q), self._zero9, self._zero9)
        return (np.asarray(ang)[:, self._b.arm_dof]).T @ m

    # -- RobotModel ---------------------------------------------------------------
    def pose(self, frame: str, q) -> np.ndarray:
        link = self._frame(frame)
        if link < 0:
            return np.eye(4)
        q = _vec7("q", q)
        self._set_q(q)
        st = self._link_state(self._id, link, computeForwardKinematics=1)
        T = self._b.link_transform(st, link)
        off = self._frame_offset[frame]
        if off.any():
            T[:3, 3] += T[:3, :3] @ off
        return T

    def zero_jacobian(self, frame: str, q) -> np.ndarray:
        link = self._frame(frame)
        if link < 0:
            return np.zeros((6, limits.NUM_JOINTS))
        q = _vec7("q", q)
        # localPosition is in the link frame (checked against finite differences of the pose).
        local = self._frame_offset[frame].tolist()
        lin, ang = self._jac_fn(self._id, link, local, self._b.full(q), self._zero9, self._zero9)
        J = np.empty((6, limits.NUM_JOINTS))
        J[:3] = np.asarray(lin)[:, self._b.arm_dof]
        J[3:] = np.asarray(ang)[:, self._b.arm_dof]
        return J

    def mass(self, q) -> np.ndarray:
        q = _vec7("q", q)
        if self._chain is not None:
            return self._chain.mass_matrix(q)
        M = np.asarray(self._mass_fn(self._id, self._b.full(q)))
        return M[np.ix_(self._b.arm_dof, self._b.arm_dof)]

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        """M(q) ddq + C(q, dq) dq + g(q), fingers rigid (where :meth:`set_fingers` put them), payload included.

        Computed by the compiled kernel (:mod:`.rigid_body`, the same parameters as this client's
        PyBullet body) where numba is present, else by PyBullet's calculateInverseDynamics."""
        if self._chain is not None:
            out = self._chain.inverse_dynamics(q, dq, ddq)
            if self._payload.active:
                out -= self._payload_torque(np.asarray(q, dtype=float))
            return out
        tau = self._id_fn(self._id, self._b.full(q), self._b.full(dq, 0.0), self._b.full(ddq, 0.0))
        out = np.asarray(tau)[self._b.arm_dof]
        if self._payload.active:
            out -= self._payload_torque(np.asarray(q, dtype=float))
        return out

    def coriolis(self, q, dq) -> np.ndarray:
        """C(q, dq) dq (a torque vector, as franka::Model::coriolis)."""
        q, dq = _vec7("q", q), _vec7("dq", dq)
        zero = np.zeros(limits.NUM_JOINTS)
        return self.inverse_dynamics(q, dq, zero) - self.inverse_dynamics(q, zero, zero)

    def gravity(self, q, gravity_earth=None) -> np.ndarray:
        """g(q) for the earth's gravity (default (0, 0, -9.81); another vector: computed with it)."""
        q = _vec7("q", q)
        zero = np.zeros(limits.NUM_JOINTS)
        if gravity_earth is None:
            return self.inverse_dynamics(q, zero, zero)
        g = np.asarray(gravity_earth, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity_earth must be 3 finite values, got {gravity_earth!r}")
        if self._chain is not None:
            zero = np.zeros(limits.NUM_JOINTS)
            out = np.empty(limits.NUM_JOINTS)
            c = self._chain
            rigid_body.rnea(q.copy(), zero, zero, c.X_R, c.X_p, c.axis, c.body_link, c.mass, c.com, c.inertia, g, out)
        else:
            self._p.setGravity(*g.tolist())
            try:
                tau = self._id_fn(self._id, self._b.full(q), self._zero9, self._zero9)
            finally:
                self._p.setGravity(0.0, 0.0, GRAVITY)
            out = np.asarray(tau)[self._b.arm_dof]
        if self._payload.active and g[2] != 0.0:
            # The correction moment is linear in gravity: only its z part exists (a horizontal
            # gravity would need the full vector; libfranka's gravity_earth is along z in practice).
            out -= self._payload_torque(q, g[2] / GRAVITY)
        return out

    def close(self) -> None:
        if self._p is not None:
            try:
                self._p.disconnect()
            except pybullet.error:
                pass
            self._p = None


class PandaBullet:
    """The simulated arm: state in, torques out, one fixed 1 ms step at a time.

    ``hard_limits``: an optional :class:`limits.JointLimits` whose position limits replace
    the URDF's as PyBullet joint stops (a last line of defence; see franka_sim_hw).
    ``load_gripper``: with the Franka Hand (default) or a bare flange.

    Fingers (with the hand): :attr:`finger_q` / :attr:`finger_dq` (m, m/s per finger joint, read
    with the arm in :meth:`read_into`), :meth:`drive_fingers`, :meth:`lock_fingers`.

    ``deformable_world``: reset the client as a deformable world, so FEM soft bodies can be added.
    """

    def __init__(
        self,
        gui: bool = False,
        dt: float = 1e-3,
        start_q=limits.START_POSE,
        hard_limits: Optional[limits.JointLimits] = None,
        load_gripper: bool = True,
        deformable_world: bool = False,
    ):
        if not (np.isfinite(dt) and 0.0 < dt <= 0.01):
            raise ValueError(f"time step must be in (0, 0.01] s, got {dt!r}")
        self.dt = float(dt)
        self._p = _connect(gui)
        p = self._p
        # A deformable world (PyBullet's FEM soft bodies; only tools/measure_deformable.py uses it)
        # steps the arm the same way (forward vs inverse dynamics agree as in the rigid world).
        p.resetSimulation(pybullet.RESET_USE_DEFORMABLE_WORLD if deformable_world else 0)
        p.setGravity(0.0, 0.0, GRAVITY)
        p.setTimeStep(self.dt)
        p.setRealTimeSimulation(0)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0)
        self.has_hand = bool(load_gripper)
        self.frames = frames(self.has_hand)
        self._ee_link = _ee_link(self.has_hand)
        self._ee_offset = ee_offset(self.has_hand)
        self._id = _load(p, self.has_hand)
        self._b = b = _Body(p, self._id, self.has_hand)
        for link in range(-1, p.getNumJoints(self._id)):
            p.changeDynamics(self._id, link, linearDamping=0.0, angularDamping=0.0)
        if hard_limits is not None:
            for k, j in enumerate(b.arm):
                p.changeDynamics(
                    self._id,
                    j,
                    jointLowerLimit=float(hard_limits.q_min[k]),
                    jointUpperLimit=float(hard_limits.q_max[k]),
                )
        # Arm: default velocity motors off, pure torque control from now on.
        p.setJointMotorControlArray(
            self._id, b.arm, pybullet.VELOCITY_CONTROL, targetVelocities=[0.0] * 7, forces=[0.0] * 7
        )
        # Fingers: start open and locked (see lock_fingers).
        self.finger_q = np.zeros(len(b.fingers))
        self.finger_dq = np.zeros(len(b.fingers))
        self._finger_lock: Optional[list] = None  # the pinned finger positions while locked
        for j in b.fingers:
            p.changeDynamics(self._id, j, contactStiffness=FINGER_CONTACT_STIFFNESS,
                             contactDamping=FINGER_CONTACT_DAMPING)
        if b.fingers:
            p.resetJointState(self._id, b.fingers[0], FINGER_OPENING)
            p.resetJointState(self._id, b.fingers[1], FINGER_OPENING)
            # The real hand's fingers are coupled mechanically (one motor, both move alike): a gear
            # constraint keeps them symmetric, so a grasped object stays centred between them.
            # It exists only while the fingers move or press (pinned, they need no coupling, and a
            # disabled constraint still disturbs the solver).
            self._gear: Optional[int] = None
            self.lock_fingers()
        self.model = PandaModel(self.has_hand)
        self._payload = _Payload(b, NO_LOAD)
        #: Incremented by :meth:`set_state` (a teleport: the state's derivatives are meaningless once).
        self.teleports = 0
        #: Physics steps taken.
        self.steps = 0
        # Bound calls for the 1 kHz path (BulletClient's __getattr__ is slow).
        self._read_joints = list(b.arm) + list(b.fingers)
        self._get_states = p.getJointStates
        self._motor_array = p.setJointMotorControlArray
        self._step = p.stepSimulation
        self._link_state = p.getLinkState
        self._torque_mode = pybullet.TORQUE_CONTROL
        #: callables run right before every physics step (e.g. soft_contact's contact forces, which
        #: PyBullet clears after each step)
        self.pre_step_hooks: list = []
        self._tau = np.zeros(limits.NUM_JOINTS)
        self._q = np.zeros(limits.NUM_JOINTS)
        self._dq = np.zeros(limits.NUM_JOINTS)
        self.time = 0.0
        self.set_state(start_q, np.zeros(limits.NUM_JOINTS))
        self._read()  # finger_q / finger_dq valid from the start

    @property
    def client(self) -> BulletClient:
        return self._p

    @property
    def body(self) -> int:
        return self._id

    def set_state(self, q, dq=None) -> None:
        """Teleport the arm to ``q`` (and ``dq``, default 0); the fingers stay where they are, at rest."""
        q = _vec7("q", q)
        dq = np.zeros(limits.NUM_JOINTS) if dq is None else _vec7("dq", dq)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
            raise ValueError("set_state: q and dq must be finite")
        b = self._b
        if self._finger_lock is not None:
            b.finger_q[:] = self._finger_lock  # exactly at the pinned limits
        else:
            for k, st in enumerate(self._p.getJointStates(self._id, b.fingers) if b.fingers else ()):
                b.finger_q[k] = st[0]
        self._p.resetJointStatesMultiDof(
            self._id,
            b.dof_joints,
            [[v] for v in b.full(q)],
            targetVelocities=[[v] for v in b.full(dq, 0.0)],
        )
        self._tau[:] = 0.0
        self.teleports += 1

    @property
    def payload(self) -> RigidLoad:
        return self._payload.load

    def set_payload(self, load: RigidLoad) -> None:
        """Attach a payload (libfranka setLoad) to the simulated hand and to the model; NO_LOAD removes it."""
        if not isinstance(load, RigidLoad):
            raise TypeError(f"set_payload needs a RigidLoad, got {type(load).__name__}")
        self._payload = _apply_payload(self._p, self._id, self._b, load)
        self.model.set_payload(load)

    def state(self):
        """(q, dq, tau_applied): copies of the measured 7-vectors and the last applied torque."""
        self._read()
        return self._q.copy(), self._dq.copy(), self._tau.copy()

    def read_into(self, q_out: np.ndarray, dq_out: np.ndarray) -> None:
        """Measured q, dq written into preallocated arrays (the 1 kHz path); the fingers' into
        :attr:`finger_q` / :attr:`finger_dq` (same PyBullet call)."""
        states = self._get_states(self._id, self._read_joints)
        for k in range(limits.NUM_JOINTS):
            s = states[k]
            q_out[k] = s[0]
            dq_out[k] = s[1]
        if len(states) > limits.NUM_JOINTS:
            fq, fdq = self.finger_q, self.finger_dq
            s = states[7]
            fq[0] = s[0]
            fdq[0] = s[1]
            s = states[8]
            fq[1] = s[0]
            fdq[1] = s[1]

    # -- fingers (the hand) ------------------------------------------------------------------------
    def _need_hand(self) -> None:
        if not self.has_hand:
            raise RuntimeError("no Franka Hand loaded (load_gripper is false): no fingers to drive")

    def drive_fingers(self, target: float, max_velocity: float, force: float) -> None:
        """Both finger joints towards ``target`` (m each) at most ``max_velocity`` (m/s each),
        pushing with at most ``force`` (N each); unlocks them first."""
        self._need_hand()
        p, b = self._p, self._b
        if self._finger_lock is not None:
            for j in b.fingers:
                p.changeDynamics(self._id, j, jointLowerLimit=0.0, jointUpperLimit=FINGER_OPENING)
            self._gear = p.createConstraint(self._id, b.fingers[0], self._id, b.fingers[1], pybullet.JOINT_GEAR,
                                            [1, 0, 0], [0, 0, 0], [0, 0, 0])
            p.changeConstraint(self._gear, gearRatio=-1, erp=FINGER_GEAR_ERP, maxForce=FINGER_GEAR_FORCE)
            self._finger_lock = None
        for j in b.fingers:
            p.setJointMotorControl2(self._id, j, pybullet.POSITION_CONTROL, targetPosition=float(target),
                                    force=float(force), maxVelocity=float(max_velocity))

    @property
    def fingers_locked(self) -> bool:
        return self._finger_lock is not None

    def lock_fingers(self) -> None:
        """Hold the fingers rigidly where they are (the hand at rest; it is self-locking).

        A position motor alone lets a finger loaded along its axis creep (~1e-3 rad/s^2 of model
        error on the wrist); joint limits pinned at the current positions plus the motor make the
        fingers rigid, as the model assumes."""
        self._need_hand()
        p, b = self._p, self._b
        pos = [st[0] for st in p.getJointStates(self._id, b.fingers)]
        if self._gear is not None:
            p.removeConstraint(self._gear)
            self._gear = None
        for j, x in zip(b.fingers, pos):
            p.changeDynamics(self._id, j, jointLowerLimit=x, jointUpperLimit=x)
            p.setJointMotorControl2(self._id, j, pybullet.POSITION_CONTROL, targetPosition=x, force=FINGER_FORCE)
        self._finger_lock = pos
        model = getattr(self, "model", None)  # None while __init__ locks the fingers the first time
        if model is not None:
            model.set_fingers(pos[0], pos[1])
        b.finger_q[:] = pos

    def _read(self) -> None:
        self.read_into(self._q, self._dq)

    @property
    def applied_torque(self) -> np.ndarray:
        return self._tau

    def apply_torques(self, tau) -> None:
        """Joint torques held from the next step on, until changed (zero-order hold).

        PyBullet adds TORQUE_CONTROL torques up within a step and clears them after it, so the
        torque is handed to PyBullet exactly once per step, in :meth:`step`.
        """
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (limits.NUM_JOINTS,) or not np.all(np.isfinite(tau)):
            raise ValueError(f"apply_torques: need 7 finite torques, got {tau!r}")
        self._tau[:] = tau

    def hold_torques(self, tau: np.ndarray) -> None:
        """:meth:`apply_torques` for a torque already known to be 7 finite float64 values (the compiled
        cycle checks them): copied without checking again."""
        self._tau[:] = tau

    def step(self) -> None:
        """One fixed step of ``dt`` under the held torque (and the payload's moment, if any)."""
        self._motor_array(self._id, self._b.arm, self._torque_mode, forces=self._tau.tolist())
        if self._payload.active:
            b = self._b
            R = b.link_transform(self._link_state(self._id, b.flange, computeForwardKinematics=1), b.flange)[:3, :3]
            self._p.applyExternalTorque(self._id, b.hand, self._payload.moment(R).tolist(), pybullet.WORLD_FRAME)
        for hook in self.pre_step_hooks:
            hook()
        self._step()
        self.steps += 1
        self.time += self.dt

    def link_pose(self, name: str) -> np.ndarray:
        """4x4 pose of a frame (see :data:`FRAMES`) at the current simulated state."""
        if name == "panda_link0":
            return np.eye(4)
        link = self._b.link.get(self._ee_link if name == "panda_EE" else name)
        if link is None:
            raise KeyError(f"unknown frame {name!r}; expected one of {', '.join(self.frames)} or a link of the URDF")
        st = self._link_state(self._id, link, computeForwardKinematics=1)
        T = self._b.link_transform(st, link)
        if name == "panda_EE":
            T[:3, 3] += T[:3, :3] @ self._ee_offset
        return T

    def close(self) -> None:
        if self.model is not None:
            self.model.close()
            self.model = None
        if self._p is not None:
            try:
                self._p.disconnect()
            except pybullet.error:
                pass
            self._p = None

    def __enter__(self) -> PandaBullet:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
