"""FrankaPoseCartesianInterface / FrankaVelocityCartesianInterface on the simulated robot (no roscore):
the robot's inverse kinematics follows smooth commands, limits and bad commands are reflexes
with libfranka's cartesian_motion_generator_* flags, the state's *_c fields, claim rules."""

import math

import numpy as np
import pytest

from franka_robot_controller_pi.hardware import fci_cartesian as fc
from franka_robot_controller_pi.hardware.franka_sim_hw import FrankaSimHW, SimConfig
from franka_robot_controller_pi.hardware.hardware_interface import (
    EFFORT_JOINT_INTERFACE,
    FRANKA_POSE_CARTESIAN_INTERFACE,
    FRANKA_VELOCITY_CARTESIAN_INTERFACE,
    POSITION_JOINT_INTERFACE,
    ControllerInfo,
    InterfaceResources,
)
from franka_robot_controller_pi.panda.errors import RobotMode
from franka_robot_controller_pi.panda.limits import JOINT_NAMES

DT = 1e-3
POSE, VEL = FRANKA_POSE_CARTESIAN_INTERFACE, FRANKA_VELOCITY_CARTESIAN_INTERFACE


class CartesianDriver:
    def __init__(self, hw, iface, effort=False):
        self.hw = hw
        self.handle = hw.get(iface).get_handle("panda_robot")
        claims = [InterfaceResources(iface, frozenset(["panda_robot"]))]
        if effort:
            claims.append(InterfaceResources(EFFORT_JOINT_INTERFACE, frozenset(JOINT_NAMES)))
            self.effort = [hw.get(EFFORT_JOINT_INTERFACE).get_handle(n) for n in JOINT_NAMES]
        self.info = ControllerInfo("cart", "test/cart", claims)
        self.k = 0
        hw.read(0.0, DT)
        assert hw.check_for_conflict([self.info]) is None
        hw.do_switch([self.info], [])
        self.T0 = hw.robot_state.O_T_EE_d.copy()

    def run(self, command, cycles, elbow=lambda t: None, tau=None):
        """command(t) -> pose or twist each cycle; stops at the first reflex and returns its violations."""
        hw = self.hw
        for _ in range(cycles):
            t = self.k * DT
            hw.read(t, DT)
            self.handle.set_command(command(t), elbow(t))
            if tau is not None:
                for h, v in zip(self.effort, tau(t)):
                    h.set_command(v)
            out = hw.write(t, DT)
            hw.step()
            self.k += 1
            if out:
                hw.read(self.k * DT, DT)
                return out
        hw.read(self.k * DT, DT)
        return []


@pytest.fixture
def make_hw():
    made = []

    def make(**cfg):
        hw = FrankaSimHW(SimConfig(**cfg))
        made.append(hw)
        return hw

    yield make
    for hw in made:
        hw.close()


def flags(violations):
    return {v.flag for v in violations}


def velocity_example(t):
    """franka_example_controllers' cartesian_velocity_example_controller: 45 deg down and forward."""
    cycle = math.floor(math.pow(-1.0, (t - math.fmod(t, 4.0)) / 4.0))
    v = cycle * 0.025 * (1.0 - math.cos(math.pi / 2.0 * t))
    return [v * math.cos(math.pi / 4), 0.0, -v * math.sin(math.pi / 4), 0.0, 0.0, 0.0]


def test_smooth_velocity_command_is_followed_without_reflex(make_hw):
    hw = make_hw()
    d = CartesianDriver(hw, VEL)
    assert hw.active_mode == "cartesian_velocity"
    assert d.run(velocity_example, 3000) == []
    rs = hw.robot_state
    assert rs.robot_mode == RobotMode.MOVE
    # the robot's IK makes O_T_EE follow the commanded pose O_T_EE_c
    np.testing.assert_allclose(rs.O_T_EE[:3, 3], rs.O_T_EE_c[:3, 3], atol=1e-6)
    np.testing.assert_allclose(rs.O_T_EE[:3, :3], rs.O_T_EE_c[:3, :3], atol=1e-6)
    np.testing.assert_allclose(rs.O_dP_EE_c, velocity_example(2.999), atol=2e-4)  # filtered: slight lag
    # the commanded pose is the integral of the commanded twist: 45 deg forward and down
    moved = rs.O_T_EE_c[:3, 3] - d.T0[:3, 3]
    assert moved[0] > 0.02 and moved[2] < -0.02 and abs(moved[1]) < 1e-9
    assert moved[0] == pytest.approx(-moved[2], rel=1e-6)
    np.testing.assert_allclose(rs.O_T_EE_c[:3, :3], d.T0[:3, :3], atol=1e-9)  # no rotation commanded
    assert rs.elbow_c[1] == -1.0 and rs.elbow_c[0] == pytest.approx(rs.q_d[2], abs=1e-12)  # no elbow: held


def test_smooth_pose_command_is_followed(make_hw):
    hw = make_hw()
    d = CartesianDriver(hw, POSE)

    def arc(t):  # cartesian_pose_example_controller's arc in the x-z plane
        angle = math.pi / 4 * (1.0 - math.cos(math.pi / 5.0 * t))
        T = d.T0.copy()
        T[0, 3] -= 0.3 * math.sin(angle)
        T[2, 3] -= 0.3 * (math.cos(angle) - 1.0)
        return T

    assert d.run(arc, 2500) == []
    rs = hw.robot_state
    np.testing.assert_allclose(rs.O_T_EE_c, arc((d.k - 1) * DT), atol=5e-4)  # the 100 Hz filter's lag only
    np.testing.assert_allclose(rs.O_T_EE, rs.O_T_EE_c, atol=1e-6)
    # 16 column-major values are accepted as well
    d.handle.set_command(np.asarray(arc(d.k * DT)).flatten(order="F"))
    np.testing.assert_allclose(d.handle.get_command(), arc(d.k * DT))


def rotation_about_ee_z(hw, rate):
    """A twist turning the end effector about its own -z axis (joint 7 alone at the start pose,
    towards its far limit)."""
    z = -hw.robot_state.O_T_EE[:3, 2].copy()
    return lambda t: [0.0, 0.0, 0.0, *(rate(t) * z)]


def ramp(top, duration):
    return lambda t: top * min(1.0, t / duration)


def test_velocity_over_the_limit_is_a_reflex(make_hw):
    hw = make_hw(rate_limiting=False)
    d = CartesianDriver(hw, VEL)
    out = d.run(rotation_about_ee_z(hw, ramp(2.7, 1.2)), 2000)  # smooth, but beyond 2.5 rad/s
    assert flags(out) == {"cartesian_motion_generator_velocity_limits_violation"}
    assert "commanded rotational velocity 2.5" in out[0].message()
    rs = hw.robot_state
    assert rs.robot_mode == RobotMode.REFLEX
    assert "cartesian_motion_generator_velocity_limits_violation" in rs.last_motion_errors
    assert max(abs(v) for v in rs.dq) < 2.61  # stopped before the joint limit


def test_smooth_velocity_under_the_limit_is_no_reflex(make_hw):
    hw = make_hw(rate_limiting=False)
    d = CartesianDriver(hw, VEL)
    assert d.run(rotation_about_ee_z(hw, ramp(2.3, 1.2)), 1400) == []
    assert abs(hw.robot_state.dq[6]) == pytest.approx(2.3, abs=0.01)


def test_with_rate_limiting_a_velocity_over_the_limit_is_limited(make_hw):
    hw = make_hw()
    d = CartesianDriver(hw, VEL)
    assert d.run(rotation_about_ee_z(hw, ramp(2.7, 1.2)), 1500) == []
    w = np.linalg.norm(hw.robot_state.O_dP_EE_c[3:])
    assert 2.4 < w <= fc.PANDA_CARTESIAN_LIMITS.effective().rotation[0] + 1e-9


def test_velocity_step_without_rate_limiting_is_a_discontinuity(make_hw):
    hw = make_hw(rate_limiting=False)
    d = CartesianDriver(hw, VEL)
    out = d.run(lambda t: [0.5, 0, 0, 0, 0, 0], 5)
    assert flags(out) >= {"cartesian_motion_generator_velocity_discontinuity"}
    assert hw.robot_state.robot_mode == RobotMode.REFLEX


def test_a_cartesian_step_too_fast_for_the_joints_is_a_joint_reflex(make_hw):
    # rate limited in Cartesian space, but the joints cannot follow 13 m/s^2 and 6500 m/s^3 here
    hw = make_hw()
    d = CartesianDriver(hw, VEL)
    out = d.run(lambda t: [0.5, 0, 0, 0, 0, 0], 5)
    assert flags(out) & {"cartesian_motion_generator_joint_velocity_discontinuity",
                         "cartesian_motion_generator_joint_acceleration_discontinuity"}
    assert all(f.startswith("cartesian_motion_generator_joint_") for f in flags(out))


@pytest.mark.parametrize("bad, flag", [
    (lambda T: T * 2.0, "cartesian_position_motion_generator_invalid_frame"),
    (lambda T: np.full((4, 4), np.nan), "cartesian_position_motion_generator_invalid_frame"),
    (lambda T: T + np.array([[0, 0, 0, 0.05], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]]),
     "cartesian_position_motion_generator_start_pose_invalid"),
])
def test_bad_pose_commands_are_reflexes(make_hw, bad, flag):
    hw = make_hw(rate_limiting=False, cutoff_frequency=1000.0)
    d = CartesianDriver(hw, POSE)
    out = d.run(lambda t: bad(d.T0.copy()), 3)
    assert flags(out) == {flag}
    assert hw.robot_state.robot_mode == RobotMode.REFLEX
    assert np.all(np.isfinite(hw.sim.applied_torque))


def test_nan_twist_is_a_reflex(make_hw):
    hw = make_hw()
    d = CartesianDriver(hw, VEL)
    out = d.run(lambda t: [0.0, math.nan, 0, 0, 0, 0], 3)
    assert flags(out) == {"cartesian_motion_generator_velocity_limits_violation"}
    assert np.all(np.isfinite(hw.sim.applied_torque))


@pytest.mark.parametrize("iface", [POSE, VEL])
def test_elbow_moves_joint_3_and_keeps_the_pose(make_hw, iface):
    """The elbow (joint 3's position, joint 4's sign) comes with a pose or a twist command alike."""
    hw = make_hw()
    d = CartesianDriver(hw, iface)
    q3 = hw.robot_state.q[2]
    elbow = lambda t: (q3 + 0.2 * (1.0 - math.cos(math.pi * min(t, 1.0))) / 2.0, -1.0)  # noqa: E731
    still = (lambda t: d.T0) if iface == POSE else (lambda t: [0.0] * 6)
    assert d.run(still, 1300, elbow=elbow) == []
    rs = hw.robot_state
    assert rs.q[2] == pytest.approx(q3 + 0.2, abs=1e-4)
    assert rs.elbow_c[0] == pytest.approx(q3 + 0.2, abs=1e-4)
    np.testing.assert_allclose(rs.O_T_EE, d.T0, atol=1e-5)  # the null-space motion leaves the pose


@pytest.mark.parametrize("elbow, flag", [
    (lambda q3: (q3, 1.0), "cartesian_motion_generator_start_elbow_invalid"),
    (lambda q3: (3.5, -1.0), "cartesian_motion_generator_elbow_limit_violation"),
])
def test_bad_elbow_is_a_reflex(make_hw, elbow, flag):
    hw = make_hw(rate_limiting=False)
    d = CartesianDriver(hw, POSE)
    q3 = hw.robot_state.q[2]
    out = d.run(lambda t: d.T0, 3, elbow=lambda t: elbow(q3))
    assert flag in flags(out)


def test_elbow_sign_change_during_the_motion_is_a_reflex(make_hw):
    hw = make_hw()
    d = CartesianDriver(hw, POSE)
    q3 = hw.robot_state.q[2]
    out = d.run(lambda t: d.T0, 20, elbow=lambda t: (q3, -1.0 if t < 0.01 else 1.0))
    assert flags(out) == {"cartesian_motion_generator_elbow_sign_inconsistent"}


def test_state_cartesian_fields_are_zero_outside_a_cartesian_motion(make_hw):
    hw = make_hw()
    d = CartesianDriver(hw, VEL)
    d.run(velocity_example, 200)
    assert hw.robot_state.O_T_EE_c[3, 3] == 1.0 and np.linalg.norm(hw.robot_state.O_dP_EE_c) > 0
    hw.do_switch([], [d.info])
    hw.read(0.0, DT)
    hw.write(0.0, DT)
    hw.step()
    hw.read(0.0, DT)
    rs = hw.robot_state
    assert not rs.O_T_EE_c.any() and not rs.O_dP_EE_c.any() and not rs.elbow_c.any()


def test_cartesian_pose_with_effort_the_torque_replaces_the_internal_controller(make_hw):
    hw = make_hw()
    d = CartesianDriver(hw, POSE, effort=True)
    assert hw.active_mode == "cartesian_pose" and hw.effort_combined
    # zero torque (gravity is added by the robot): the arm stays, whatever the pose command says
    target = d.T0.copy()

    def up(t):
        target[2, 3] = d.T0[2, 3] + 0.05 * (1.0 - math.cos(math.pi * min(t, 1.0))) / 2.0
        return target

    assert d.run(up, 1200, tau=lambda t: np.zeros(7)) == []
    rs = hw.robot_state
    np.testing.assert_allclose(rs.O_T_EE, d.T0, atol=1e-6)
    # but the motion generator ran: the desired joint state is the IK of the pose command
    np.testing.assert_allclose(rs.O_T_EE_d[:3, 3], d.T0[:3, 3] + [0, 0, 0.05], atol=1e-5)
    np.testing.assert_allclose(rs.tau_J_d, 0.0, atol=1e-9)


def test_joint_and_cartesian_claims_are_not_mixed(make_hw):
    hw = make_hw()
    joint = ControllerInfo("j", "t", [InterfaceResources(POSITION_JOINT_INTERFACE, frozenset(JOINT_NAMES))])
    cart = ControllerInfo("c", "t", [InterfaceResources(POSE, frozenset(["panda_robot"]))])
    vel = ControllerInfo("v", "t", [InterfaceResources(VEL, frozenset(["panda_robot"]))])
    assert "cannot run together" in hw.check_for_conflict([joint, cart])
    assert hw.check_for_conflict([cart, vel]) is not None  # one resource, two controllers
    both = ControllerInfo("b", "t", [InterfaceResources(POSE, frozenset(["panda_robot"])),
                                     InterfaceResources(VEL, frozenset(["panda_robot"]))])
    assert "effort plus one other" in hw.check_for_conflict([both])
    effort = ControllerInfo("e", "t", [InterfaceResources(POSE, frozenset(["panda_robot"])),
                                       InterfaceResources(EFFORT_JOINT_INTERFACE, frozenset(JOINT_NAMES))])
    assert hw.check_for_conflict([effort]) is None


def test_a_cartesian_controller_cannot_start_in_reflex_or_in_motion(make_hw):
    hw = make_hw(rate_limiting=False)
    d = CartesianDriver(hw, VEL)
    d.run(lambda t: [0.5, 0, 0, 0, 0, 0], 3)
    assert hw.in_reflex
    why = hw.prepare_switch([d.info], [])
    assert why and "reflex" in why


def test_handles_refuse_wrong_shapes(make_hw):
    from franka_robot_controller_pi.hardware.hardware_interface import HardwareInterfaceError

    hw = make_hw()
    pose = hw.get(POSE).get_handle("panda_robot")
    vel = hw.get(VEL).get_handle("panda_robot")
    with pytest.raises(HardwareInterfaceError, match="cartesian pose command must have 16"):
        pose.set_command(np.eye(3))
    with pytest.raises(HardwareInterfaceError, match="elbow must have 2"):
        pose.set_command(np.eye(4), (0.1,))
    with pytest.raises(HardwareInterfaceError, match="cartesian velocity command must be 6 numbers"):
        vel.set_command("fast")
    vel.set_command([0.1, 0, 0, 0, 0, 0], (0.2, -1.0))
    assert vel.get_command().tolist() == [0.1, 0, 0, 0, 0, 0] and vel.get_elbow().tolist() == [0.2, -1.0]
    vel.set_command(np.zeros(6))
    assert not vel.get_elbow().any()  # no elbow given: zeros, as franka_hw
    assert pose.get_robot_state() is hw.robot_state


def push_deflection(hw, f, cycles=1500):
    """Hold the start pose with a pose command and push the end effector with ``f`` (world)."""
    import pybullet

    d = CartesianDriver(hw, POSE)
    sim = hw.sim

    def pushed(t):
        p = (sim.link_pose("panda_link8") @ hw.frames.F_T_EE)[:3, 3]
        sim.client.applyExternalForce(sim.body, sim._b.hand, list(f), list(p), pybullet.WORLD_FRAME)
        return d.T0

    # applyExternalForce acts in the next step only: apply it each cycle, after the command
    out = []
    for _ in range(cycles):
        t = d.k * DT
        hw.read(t, DT)
        d.handle.set_command(d.T0)
        out += hw.write(t, DT)
        pushed(t)
        hw.step()
        d.k += 1
    hw.read(d.k * DT, DT)
    assert out == []
    return hw.robot_state.O_T_EE[:3, 3] - d.T0[:3, 3]


@pytest.mark.parametrize("k", [1000.0, 400.0])
def test_cartesian_impedance_internal_controller_deflects_by_f_over_k(make_hw, k):
    hw = make_hw(internal_controller="cartesian_impedance")
    hw.set_cartesian_impedance([k, k, k, 100.0, 100.0, 100.0])
    f = np.array([0.0, 8.0, 0.0])
    moved = push_deflection(hw, f)
    np.testing.assert_allclose(moved, f / k, atol=0.05 * np.linalg.norm(f) / k)


def test_joint_impedance_internal_controller_ignores_the_cartesian_stiffness(make_hw):
    moved = []
    for k in (1000.0, 400.0):
        hw = make_hw()
        hw.set_cartesian_impedance([k, k, k, 100.0, 100.0, 100.0])
        moved.append(push_deflection(hw, np.array([0.0, 8.0, 0.0]), cycles=1000))
    np.testing.assert_allclose(moved[0], moved[1], atol=1e-9)


def _idle(hw, cycles):
    """Cycles with no controller commanding (what a controller that has not set a command yet sends)."""
    out = []
    for _ in range(cycles):
        hw.read(0.0, DT)
        out += hw.write(0.0, DT)
        hw.step()
    hw.read(0.0, DT)
    return out


def test_a_new_cartesian_motion_starts_from_the_desired_state_not_the_last_command(make_hw):
    """After a Cartesian motion with a twist and an elbow, a controller started on either Cartesian
    interface that has not commanded yet holds the arm: its command is the pose of the desired state, no
    twist, no elbow (not what the last controller left), and the robot's mode is MOVE at once."""
    hw = make_hw()
    d = CartesianDriver(hw, VEL)
    q3 = hw.robot_state.q[2]
    assert d.run(velocity_example, 500, elbow=lambda t: (q3 + 0.05 * (1.0 - math.cos(math.pi * t)) / 2.0, -1.0)) == []
    assert np.abs(d.handle.get_command()).max() > 1e-3 and d.handle.get_elbow()[0] != 0.0
    hw.do_switch([], [d.info])
    assert hw.robot_state.robot_mode == RobotMode.IDLE  # at the switch, before any read
    assert _idle(hw, 800) == []
    for iface in (VEL, POSE):
        info = ControllerInfo("next", "test/next", [InterfaceResources(iface, frozenset(["panda_robot"]))])
        assert hw.check_for_conflict([info]) is None
        hw.do_switch([info], [])
        assert hw.robot_state.robot_mode == RobotMode.MOVE
        start = hw.robot_state.O_T_EE.copy()
        q_start = hw.robot_state.q.copy()
        assert _idle(hw, 200) == [], iface
        np.testing.assert_allclose(hw.robot_state.O_T_EE, start, atol=1e-5)
        np.testing.assert_allclose(hw.robot_state.q, q_start, atol=1e-4)
        assert not hw.robot_state.O_dP_EE_c.any() and hw.robot_state.elbow_c[0] == pytest.approx(q_start[2], abs=1e-4)
        hw.do_switch([], [info])
        assert _idle(hw, 300) == []
