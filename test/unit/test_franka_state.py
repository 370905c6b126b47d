"""The simulated robot's FrankaState fields, the external torque / wrench estimate, contact and
collision reflexes, and the robot commands behind franka_control's set_* services (no roscore).

Pushes are PyBullet external forces on the hand (applyExternalForce, world frame) applied before
every step; the arm is held by the idle hold or by a minimal position controller."""

import math

import numpy as np
import pybullet
import pytest

from franka_robot_controller_pi.hardware.collision import CollisionBehavior
from franka_robot_controller_pi.hardware.franka_model import (
    FRANKA_HAND,
    FRANKA_HAND_F_T_NE,
    Frame,
    column_major,
    estimate_wrench,
    make_transform,
    rot_z,
)
from franka_robot_controller_pi.hardware.franka_sim_hw import CommandRejected, FrankaSimHW, SimConfig
from franka_robot_controller_pi.hardware.hardware_interface import (
    POSITION_JOINT_INTERFACE,
    ControllerInfo,
    InterfaceResources,
)
from franka_robot_controller_pi.panda.errors import RobotMode
from franka_robot_controller_pi.panda.limits import JOINT_NAMES, START_POSE

DT = 1e-3
REJECTED = "command rejected: command not possible in the current mode!"


class Rig:
    """The hardware cycle with an optional position command and an optional push on the hand."""

    def __init__(self, hw):
        self.hw = hw
        self.sim = hw.sim
        self.k = 0
        self.force = None  # world-frame force on the hand
        self.point = None  # world point it acts at (None: K's origin)
        self.handles = [hw.get(POSITION_JOINT_INTERFACE).get_handle(n) for n in JOINT_NAMES]
        self.info = ControllerInfo("pos", "test/pos",
                                   [InterfaceResources(POSITION_JOINT_INTERFACE, frozenset(JOINT_NAMES))])
        self.hold_q = None

    def start_position_controller(self):
        self.hw.read(self.k * DT, DT)
        self.hw.do_switch([self.info], [])
        self.hold_q = np.array([h.get_position() for h in self.handles])

    def stop_position_controller(self):
        self.hw.do_switch([], [self.info])
        self.hold_q = None

    def push_point(self):
        if self.point is not None:
            return self.point
        return (self.sim.link_pose(Frame.FLANGE) @ self.hw.frames.F_T_K)[:3, 3]

    def cycle(self, n=1, cmd=None):
        out = []
        for _ in range(n):
            hw = self.hw
            hw.read(self.k * DT, DT)
            if self.hold_q is not None:
                for h, c in zip(self.handles, self.hold_q if cmd is None else cmd):
                    h.set_command(c)
            out += hw.write(self.k * DT, DT)
            if self.force is not None:
                self.sim.client.applyExternalForce(self.sim.body, self.sim._b.hand, list(self.force),
                                                   list(self.push_point()), pybullet.WORLD_FRAME)
            hw.step()
            self.k += 1
        hw.read(self.k * DT, DT)
        return out


@pytest.fixture
def rig():
    made = []

    def make(**cfg):
        hw = FrankaSimHW(SimConfig(**cfg))
        made.append(hw)
        return Rig(hw)

    yield make
    for hw in made:
        hw.close()


# -- the state fields ------------------------------------------------------------------------------

def test_o_t_ee_equals_pybullets_pose_of_the_same_frame(rig):
    r = rig()
    hw, sim = r.hw, r.sim
    p = sim.client
    target = sim._b.link["panda_grasptarget"]  # the URDF's own TCP: hand + 0.105 m along z
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = START_POSE + rng.uniform(-0.4, 0.4, 7)
        sim.set_state(q)
        hw.read(0.0, DT)
        # default EE: the hand frame moved 0.1034 m along its z axis
        st = p.getLinkState(sim.body, sim._b.hand, computeForwardKinematics=1)
        R = np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)
        hand_pos = np.array(st[4])
        T = hw.robot_state.O_T_EE
        assert np.linalg.norm(T[:3, 3] - (hand_pos + R @ [0, 0, 0.1034])) < 1e-6
        np.testing.assert_allclose(T[:3, :3], R, atol=1e-6)
    # with NE_T_EE = 1.6 mm along z the end effector is PyBullet's panda_grasptarget link
    hw.set_EE_frame(make_transform(None, [0.0, 0.0, 0.105 - 0.1034]))
    for _ in range(5):
        sim.set_state(START_POSE + rng.uniform(-0.4, 0.4, 7))
        hw.read(0.0, DT)
        st = p.getLinkState(sim.body, target, computeForwardKinematics=1)
        assert np.linalg.norm(hw.robot_state.O_T_EE[:3, 3] - np.array(st[4])) < 1e-6


def test_state_fields_at_rest(rig):
    r = rig()
    r.cycle(10)
    rs = r.hw.robot_state
    np.testing.assert_array_equal(rs.theta, rs.q)
    np.testing.assert_array_equal(rs.dtheta, rs.dq)
    assert rs.elbow.tolist() == [rs.q[2], -1.0]  # joint 3, sign of joint 4 (negative on the Panda)
    assert rs.elbow_d.tolist() == [rs.q_d[2], -1.0]
    np.testing.assert_array_equal(rs.O_T_EE_c, np.zeros((4, 4)))  # no Cartesian command
    assert not rs.O_dP_EE_c.any() and not rs.O_ddP_EE_c.any() and not rs.elbow_c.any()
    np.testing.assert_array_equal(rs.O_ddP_O, [0.0, 0.0, -9.81])
    np.testing.assert_allclose(rs.F_T_NE, FRANKA_HAND_F_T_NE)
    np.testing.assert_allclose(rs.NE_T_EE, np.eye(4))
    np.testing.assert_allclose(rs.EE_T_K, np.eye(4))
    np.testing.assert_allclose(rs.F_T_EE, FRANKA_HAND_F_T_NE)
    assert rs.m_ee == 0.73 and rs.m_load == 0.0 and rs.m_total == 0.73
    np.testing.assert_allclose(rs.F_x_Cee, [-0.01, 0.0, 0.03])
    np.testing.assert_allclose(rs.F_x_Ctotal, rs.F_x_Cee)
    np.testing.assert_allclose(rs.I_ee, np.diag([0.001, 0.0025, 0.0017]))
    np.testing.assert_allclose(rs.I_total, rs.I_ee, atol=1e-15)
    np.testing.assert_allclose(rs.O_T_EE_d, rs.O_T_EE, atol=1e-9)  # held where it is
    np.testing.assert_allclose(rs.tau_ext_hat_filtered, 0.0, atol=1e-6)
    assert not rs.joint_contact.any() and not rs.cartesian_contact.any()
    assert rs.robot_mode == RobotMode.IDLE


def test_desired_pose_and_twist_in_motion(rig):
    r = rig()
    r.start_position_controller()
    q0 = r.hold_q.copy()
    for k in range(400):
        cmd = q0.copy()
        cmd[0] += 0.3 * (1 - math.cos(math.pi * k / 400))  # smooth
        r.cycle(1, cmd)
    hw = r.hw
    rs = hw.robot_state
    T_d, J_d = hw.franka_model.pose_and_zero_jacobian(Frame.END_EFFECTOR, rs.q_d)
    np.testing.assert_allclose(rs.O_T_EE_d, T_d, atol=1e-12)
    np.testing.assert_allclose(rs.O_dP_EE_d, J_d @ rs.dq_d, atol=1e-12)
    assert np.linalg.norm(rs.O_dP_EE_d[:3]) > 0.05  # it is moving
    assert rs.robot_mode == RobotMode.MOVE
    # the model needs exactly what the joints apply: no external torque while moving freely
    np.testing.assert_allclose(rs.tau_ext_hat_filtered, 0.0, atol=1e-3)


# -- external torque and wrench ----------------------------------------------------------------------

def test_10_n_push_is_the_negative_wrench_at_k_within_10_percent(rig):
    r = rig()
    f = np.array([0.0, 0.0, -10.0])  # pushing the hand down
    r.force = f
    r.cycle(1500)
    hw = r.hw
    rs = hw.robot_state
    F = rs.O_F_ext_hat_K
    # libfranka's sign: the force the robot exerts on the environment, i.e. -(force applied)
    assert np.linalg.norm(F[:3] + f) <= 0.1 * np.linalg.norm(f)
    assert np.linalg.norm(F[3:]) < 0.1  # pushed at K's origin: no moment about it
    J = hw.franka_model.zero_jacobian(Frame.STIFFNESS, rs.q)
    np.testing.assert_allclose(rs.tau_ext_hat_filtered, -J[:3].T @ f, atol=0.05)
    R_K = rs.O_T_EE[:3, :3] @ rs.EE_T_K[:3, :3]
    np.testing.assert_allclose(rs.K_F_ext_hat_K[:3], R_K.T @ F[:3], atol=1e-9)
    assert rs.K_F_ext_hat_K[2] < -9.0  # K's z axis points down at the start pose: counterforce along -z_K
    assert rs.robot_mode == RobotMode.IDLE and not rs.current_errors  # idle: no reflex


def test_push_off_k_gives_the_moment_about_k(rig):
    r = rig()
    r.hw.set_K_frame(make_transform(None, [0.0, 0.0, -0.05]))  # K 5 cm above the EE, towards the flange
    f = np.array([8.0, 0.0, 0.0])
    r.force = f
    hw = r.hw
    r.point = (r.sim.link_pose(Frame.FLANGE) @ hw.frames.F_T_EE)[:3, 3]  # at the end effector, not at K
    r.cycle(1500)
    rs = hw.robot_state
    K_origin = (rs.O_T_EE @ rs.EE_T_K)[:3, 3]
    expected = -np.concatenate([f, np.cross(r.point - K_origin, f)])
    np.testing.assert_allclose(rs.O_F_ext_hat_K, expected, atol=0.1)


def test_contact_flag_between_the_thresholds_no_reflex(rig):
    r = rig()
    r.hw.set_collision_behavior(CollisionBehavior.from_nominal([100] * 7, [100] * 7, [5] * 6, [50] * 6))
    r.start_position_controller()
    r.force = np.array([0.0, 10.0, 0.0])
    assert r.cycle(800) == []
    rs = r.hw.robot_state
    assert rs.cartesian_contact[1] == 1.0 and not rs.cartesian_collision.any()
    r.force = None
    r.cycle(300)
    assert not r.hw.robot_state.cartesian_contact.any()


@pytest.mark.parametrize("thresholds, flag, field", [
    ((100.0, 10.0), "cartesian_reflex", "cartesian_collision"),  # (torque, force): the force threshold crossed
    ((2.0, 100.0), "joint_reflex", "joint_collision"),  # the torque threshold crossed
])
def test_push_over_a_collision_threshold_is_a_reflex_with_its_flag(rig, thresholds, flag, field):
    t, f = thresholds
    r = rig()
    hw = r.hw
    hw.set_collision_behavior(CollisionBehavior.from_nominal([t / 2] * 7, [t] * 7, [f / 2] * 6, [f] * 6))
    stopped = []
    hw.on_reflex = stopped.append
    r.start_position_controller()
    assert r.cycle(100) == []
    r.force = np.array([0.0, 0.0, -15.0])
    out = r.cycle(300)
    assert out and {v.flag for v in out} == {flag}
    assert len(stopped) == 1
    rs = hw.robot_state
    assert rs.robot_mode == RobotMode.REFLEX
    assert flag in rs.current_errors and flag in rs.last_motion_errors
    assert getattr(rs, field).any()
    r.force = None
    r.stop_position_controller()
    r.cycle(1000)
    assert np.max(np.abs(hw.robot_state.dq)) < 1e-3  # braked and held
    assert getattr(hw.robot_state, field).any()  # latched
    hw.clear_errors()
    r.cycle(1)
    rs = hw.robot_state
    assert not rs.current_errors and not getattr(rs, field).any()
    assert flag in rs.last_motion_errors


@pytest.mark.parametrize("kind", ["force", "torque"])
def test_while_the_motion_accelerates_the_acceleration_thresholds_apply(rig, kind):
    """libfranka's two threshold sets: a push over the nominal upper threshold is no collision while the
    commanded motion accelerates (its desired acceleration above ACCELERATION_PHASE: the acceleration
    thresholds, set high here, apply) and a reflex once it moves on at a constant velocity."""
    r = rig()
    hw = r.hw
    high, n = 100.0, 7 if kind == "torque" else 6
    low = (1.0, 2.0) if kind == "torque" else (5.0, 10.0)
    other = {f"{b}_{o}_thresholds_{p}": [high] * (6 if o == "force" else 7) for b in ("lower", "upper")
             for p in ("acceleration", "nominal") for o in ("torque", "force") if o != kind}
    hw.set_collision_behavior(CollisionBehavior(**other, **{
        f"lower_{kind}_thresholds_acceleration": [high / 2] * n, f"upper_{kind}_thresholds_acceleration": [high] * n,
        f"lower_{kind}_thresholds_nominal": [low[0]] * n, f"upper_{kind}_thresholds_nominal": [low[1]] * n}))
    r.start_position_controller()
    q0 = r.hold_q.copy()
    r.force = np.array([0.0, 0.0, -15.0])
    for i in range(400):  # joint 1 accelerating at 0.5 rad/s^2
        t = (i + 1) * DT
        cmd = q0.copy()
        cmd[0] += 0.25 * t * t
        assert r.cycle(1, cmd) == [], i
    assert hw._ddq_d[0] == pytest.approx(0.5, rel=1e-3) and hw.robot_state.robot_mode == RobotMode.MOVE
    v = 0.5 * 0.4
    out = []
    for i in range(400):  # on at the velocity reached: no acceleration, the nominal thresholds
        cmd = q0.copy()
        cmd[0] += 0.25 * 0.4 * 0.4 + v * (i + 1) * DT
        out = r.cycle(1, cmd)
        if out:
            break
    flag = "joint_reflex" if kind == "torque" else "cartesian_reflex"
    assert {x.flag for x in out} == {flag}


def test_the_wrench_read_after_a_push_is_that_of_the_current_torque(rig):
    """Once the external torque has decayed below the level where the cycle skips the wrench estimate,
    O_F_ext_hat_K read from the state is computed from the current tau_ext, not the last wrench of the push."""
    r = rig()
    hw = r.hw
    r.start_position_controller()
    r.force = np.array([0.0, 8.0, -10.0])
    r.cycle(300)
    pushed = hw.robot_state.O_F_ext_hat_K.copy()
    assert np.linalg.norm(pushed[:3]) > 5.0
    r.force = None
    r.cycle(2000)
    assert np.abs(hw.tau_ext).max() < hw._quiet_torque  # the quiet branch: no estimate in the cycle
    J = hw.franka_model.zero_jacobian(Frame.STIFFNESS, hw.robot_state.q)
    np.testing.assert_allclose(hw.robot_state.O_F_ext_hat_K, estimate_wrench(J, hw.tau_ext), rtol=0, atol=1e-12)


def test_idle_push_over_the_threshold_is_no_reflex(rig):
    r = rig()
    r.force = np.array([0.0, 0.0, -30.0])
    assert r.cycle(500) == []
    rs = r.hw.robot_state
    assert rs.cartesian_contact[2] == 1.0
    assert not rs.current_errors and not rs.cartesian_collision.any()


# -- robot commands (the set_* services) ----------------------------------------------------------------

SETTERS = [
    ("set_joint_impedance", ([1000.0] * 7,), "Set Joint Impedance"),
    ("set_cartesian_impedance", ([1000.0] * 3 + [100.0] * 3,), "Set Cartesian Impedance"),
    ("set_EE_frame", (column_major(np.eye(4)),), "Set NE to EE"),
    ("set_K_frame", (column_major(np.eye(4)),), "Set EE to K"),
    ("set_collision_behavior", (CollisionBehavior(),), "Set Collision Behavior"),
    ("set_load", (0.5, [0, 0, 0.05], np.zeros(9)), "Set Load"),
]


@pytest.mark.parametrize("name, args, command", SETTERS)
def test_every_setter_is_refused_while_a_controller_commands(rig, name, args, command):
    r = rig()
    r.start_position_controller()
    r.cycle(5)
    with pytest.raises(CommandRejected) as exc:
        getattr(r.hw, name)(*args)
    assert str(exc.value) == f"libfranka: {command} {REJECTED}"
    r.stop_position_controller()
    r.cycle(5)
    getattr(r.hw, name)(*args)  # idle: accepted


def settled_deflection(r, f, cycles=1000):
    r.force = f
    q0 = r.hw.robot_state.q.copy()
    r.cycle(cycles)
    r.force = None
    dq = r.hw.robot_state.q - q0
    r.cycle(cycles)
    return dq


def test_set_joint_impedance_changes_the_hold_stiffness(rig):
    r = rig()
    hw = r.hw
    f = np.array([0.0, 6.0, 0.0])
    stiff = settled_deflection(r, f)
    K_before = hw.joint_stiffness
    hw.set_joint_impedance(K_before / 4)
    np.testing.assert_allclose(hw.joint_stiffness, K_before / 4)
    np.testing.assert_allclose(hw.joint_damping, SimConfig().damping / np.sqrt(4.0))  # damping ratio kept
    soft = settled_deflection(r, f)
    # a quarter of the stiffness: four times the (small) deflection, joint by joint
    big = np.abs(stiff) > 1e-4
    np.testing.assert_allclose(soft[big] / stiff[big], 4.0, rtol=0.05)


def test_set_joint_impedance_validation(rig):
    hw = rig().hw
    for bad, match in (([1.0] * 6, "must have 7"), ([-1.0] + [1.0] * 6, ">= 0"),
                       ([float("nan")] * 7, "must be finite"), ([1e7] * 7, "too stiff")):
        with pytest.raises(ValueError, match=match):
            hw.set_joint_impedance(bad)
    np.testing.assert_allclose(hw.joint_stiffness, SimConfig().stiffness)  # unchanged


def test_set_ee_and_k_frame_move_the_frames(rig):
    r = rig()
    hw = r.hw
    r.cycle(5)
    before = hw.robot_state.O_T_EE.copy()
    ne_t_ee = make_transform(rot_z(0.5), [0.0, 0.02, 0.05])
    hw.set_EE_frame(column_major(ne_t_ee))
    rs = hw.robot_state
    np.testing.assert_allclose(rs.NE_T_EE, ne_t_ee, atol=1e-12)
    np.testing.assert_allclose(rs.F_T_EE, FRANKA_HAND_F_T_NE @ ne_t_ee, atol=1e-12)
    np.testing.assert_allclose(rs.O_T_EE, before @ ne_t_ee, atol=1e-9)
    np.testing.assert_allclose(hw.model_interface.get_handle("panda_model").get_pose("panda_EE"), rs.O_T_EE, atol=1e-9)
    ee_t_k = make_transform(None, [0.0, 0.0, 0.1])
    hw.set_K_frame(ee_t_k)
    np.testing.assert_allclose(hw.robot_state.EE_T_K, ee_t_k)
    np.testing.assert_allclose(hw.franka_model.pose("panda_K", hw.robot_state.q), rs.O_T_EE @ ee_t_k, atol=1e-9)
    for bad in (np.diag([2.0, 1, 1, 1]), [0.0] * 16, [1.0] * 15):
        with pytest.raises(ValueError):
            hw.set_EE_frame(bad)
    np.testing.assert_allclose(hw.robot_state.NE_T_EE, ne_t_ee, atol=1e-12)


def test_set_collision_behavior_takes_effect(rig):
    r = rig()
    hw = r.hw
    r.force = np.array([0.0, 0.0, -15.0])
    r.cycle(500)
    assert not hw.robot_state.cartesian_contact.any()  # default lower force threshold 20 N
    hw.set_collision_behavior(CollisionBehavior.from_nominal([20] * 7, [20] * 7, [10] * 6, [20] * 6))
    r.cycle(2)
    assert hw.robot_state.cartesian_contact[2] == 1.0
    with pytest.raises(TypeError):
        hw.set_collision_behavior([1.0] * 7)


def test_set_load_is_carried_by_the_simulation_and_the_model(rig):
    r = rig()
    hw = r.hw
    r.cycle(10)
    tau0 = hw.robot_state.tau_J.copy()
    q0 = hw.robot_state.q.copy()
    mass, com = 1.5, np.array([0.02, -0.01, 0.12])
    inertia = np.diag([0.004, 0.005, 0.003])
    hw.set_load(mass, com, column_major(inertia))
    r.cycle(1000)
    rs = hw.robot_state
    # the arm holds still: the model's gravity is what the simulated payload needs
    assert np.max(np.abs(rs.q - q0)) < 1e-5
    np.testing.assert_allclose(rs.tau_ext_hat_filtered, 0.0, atol=1e-3)
    # and the extra torque is the payload's weight at its centre of mass
    T_F = r.sim.link_pose(Frame.FLANGE)
    c = T_F[:3, :3] @ com + T_F[:3, 3]
    J = hw.franka_model.zero_jacobian(Frame.FLANGE, rs.q)
    J_c = J[:3] + np.cross(J[3:].T, c - T_F[:3, 3]).T  # v_c = v_F + w x r
    np.testing.assert_allclose(rs.tau_J - tau0, J_c.T @ [0.0, 0.0, 9.81 * mass], atol=2e-3)
    # the state
    assert rs.m_load == 1.5 and rs.m_total == pytest.approx(0.73 + 1.5)
    np.testing.assert_allclose(rs.F_x_Cload, com)
    np.testing.assert_allclose(rs.I_load, inertia)
    np.testing.assert_allclose(rs.F_x_Ctotal, (0.73 * FRANKA_HAND.com + 1.5 * com) / 2.23)
    # removed again
    hw.set_load(0.0, [0, 0, 0], np.zeros(9))
    r.cycle(1000)
    np.testing.assert_allclose(hw.robot_state.tau_J, tau0, atol=2e-3)
    assert hw.robot_state.m_total == 0.73


@pytest.mark.parametrize("mass, com, inertia, match", [
    (-1.0, [0, 0, 0], np.zeros(9), "mass must be >= 0"),
    (5.0, [0, 0, 0], np.zeros(9), "payload"),
    (1.0, [0, float("nan"), 0], np.zeros(9), "center of mass"),
    (1.0, [0, 0, 0], [1, 2, 3, 4, 5, 6, 7, 8, 9], "symmetric"),
])
def test_set_load_validation(rig, mass, com, inertia, match):
    hw = rig().hw
    with pytest.raises(ValueError, match=match):
        hw.set_load(mass, com, inertia)
    assert hw.robot_state.m_load == 0.0


def test_a_push_with_a_payload_is_still_measured(rig):
    r = rig()
    r.hw.set_load(1.0, [0.0, 0.0, 0.1], np.diag([0.002] * 3))
    f = np.array([5.0, 0.0, 0.0])
    r.force = f
    r.cycle(1000)
    np.testing.assert_allclose(r.hw.robot_state.O_F_ext_hat_K[:3], -f, atol=0.5)


def test_a_collision_found_in_the_cycle_its_controller_stops_is_no_reflex(rig):
    """The manager applies a stop between read and write: a collision that read found in that very cycle
    is no reflex (the stop's hold brakes the arm already, as a hold after a reflex would)."""
    r = rig()
    hw = r.hw
    hw.set_collision_behavior(CollisionBehavior.from_nominal([100] * 7, [100] * 7, [5] * 6, [10] * 6))
    r.start_position_controller()
    assert r.cycle(100) == []
    r.force = np.array([0.0, 0.0, -15.0])
    for _ in range(300):
        assert r.cycle(1) == []
        if hw.robot_state.cartesian_collision.any():  # read found it: write would be the reflex
            break
    else:
        pytest.fail("the push was never a collision")
    r.stop_position_controller()
    assert hw.write(r.k * DT, DT) == []
    assert not hw.in_reflex and hw.robot_state.robot_mode != RobotMode.REFLEX
