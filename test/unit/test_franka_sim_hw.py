"""FrankaSimHW through the RobotHW API, with minimal in-test controllers driving the handles
directly (no controller manager, no roscore).  Each cycle is read -> (switch) -> set_command ->
write -> step, as in the node."""

import logging
import math
import warnings

import numpy as np
import pytest

from franka_robot_controller_pi.hardware import fci
from franka_robot_controller_pi.hardware.franka_sim_hw import (
    HOLD_LIMIT_MARGIN,
    MOVING_VELOCITY,
    FrankaSimHW,
    SimConfig,
    StoppingViolation,
    braking_distance,
    load_sim_config,
)
from franka_robot_controller_pi.hardware.hardware_interface import (
    EFFORT_JOINT_INTERFACE,
    FRANKA_MODEL_INTERFACE,
    FRANKA_STATE_INTERFACE,
    JOINT_STATE_INTERFACE,
    POSITION_JOINT_INTERFACE,
    VELOCITY_JOINT_INTERFACE,
    ControllerInfo,
    InterfaceResources,
)
from franka_robot_controller_pi.panda.errors import Errors, RobotMode
from franka_robot_controller_pi.panda.limits import FCI_LIMITS, JOINT_NAMES, START_POSE

DT = 1e-3
TOL_DEG = 0.05  # the tracking requirement
LOGGER = "franka_robot_controller_pi.franka_hw"


def info(name, *ifaces, joints=JOINT_NAMES):
    return ControllerInfo(name, "test/" + name, [InterfaceResources(i, frozenset(joints)) for i in ifaces])


class Driver:
    """A minimal controller: takes the handles of one command interface, starts via do_switch."""

    def __init__(self, hw, iface=POSITION_JOINT_INTERFACE, name="ctrl", extra=()):
        self.hw = hw
        self.handles = [hw.get(iface).get_handle(n) for n in JOINT_NAMES]
        self.extra = [[hw.get(i).get_handle(n) for n in JOINT_NAMES] for i in extra]
        self.info = info(name, iface, *extra)
        self.k = 0

    def start(self):
        """read, then the switch (as the manager applies it between read and update)."""
        self.hw.read(self.k * DT, DT)
        self.hw.do_switch([self.info], [])
        return np.array([h.get_position() for h in self.handles])

    def stop(self):
        self.hw.do_switch([], [self.info])

    def finish_cycle(self, cmd, extra_cmds=()):
        for h, c in zip(self.handles, cmd):
            h.set_command(c)
        for hs, cmds in zip(self.extra, extra_cmds):
            for h, c in zip(hs, cmds):
                h.set_command(c)
        out = self.hw.write(self.k * DT, DT)
        self.hw.step()
        self.k += 1
        return out

    def cycle(self, cmd, extra_cmds=()):
        self.hw.read(self.k * DT, DT)
        return self.finish_cycle(cmd, extra_cmds)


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


def trapezoid(distance, v, a):
    """s(t) from 0 to |distance| (acceleration-limited, v may be lowered), and its duration."""
    d = abs(distance)
    ta = v / a
    if a * ta * ta > d:
        ta = math.sqrt(d / a)
        v = a * ta
    tc = (d - a * ta * ta) / v
    T = 2 * ta + tc

    def s(t):
        if t <= 0:
            return 0.0
        if t < ta:
            return 0.5 * a * t * t
        if t < ta + tc:
            return 0.5 * a * ta * ta + v * (t - ta)
        if t < T:
            return d - 0.5 * a * (T - t) ** 2
        return d

    return s, T


def track(hw, joint, q0, q1, v, a, settle=0.3):
    """Move one joint q0 -> q1 (rad) on a trapezoid; returns the max internal error |q_d - q|,
    the max error against the controller's command (command of cycle k vs q measured at k+1),
    and the final error, all in degrees."""
    start = START_POSE.copy()
    start[joint] = q0
    hw.sim.set_state(start)
    drv = Driver(hw)
    base = drv.start()
    s, T = trapezoid(q1 - q0, v, a)
    sign = math.copysign(1.0, q1 - q0)
    e_int = e_cmd = 0.0
    prev = None
    for k in range(int((T + settle) / DT)):
        hw.read(k * DT, DT)
        rs = hw.robot_state
        if prev is not None:
            e_int = max(e_int, np.max(np.abs(rs.q_d - rs.q)))
            e_cmd = max(e_cmd, np.max(np.abs(prev - rs.q)))
        cmd = base.copy()
        cmd[joint] += sign * s(k * DT)
        assert drv.finish_cycle(cmd) == []
        prev = cmd
    hw.read(0, DT)
    final = abs(hw.robot_state.q[joint] - q1)
    return np.rad2deg(e_int), np.rad2deg(e_cmd), np.rad2deg(final)


# -- interfaces and state -------------------------------------------------------------------------

def test_interfaces_and_resources(make_hw):
    hw = make_hw()
    for iface in (POSITION_JOINT_INTERFACE, VELOCITY_JOINT_INTERFACE, EFFORT_JOINT_INTERFACE):
        assert hw.get(iface).get_names() == list(JOINT_NAMES)
    # the Franka Hand's finger joints have a state (load_gripper is the default), no command
    assert hw.get(JOINT_STATE_INTERFACE).get_names() == list(JOINT_NAMES) + ["panda_finger_joint1",
                                                                              "panda_finger_joint2"]
    assert hw.get(FRANKA_STATE_INTERFACE).get_names() == ["panda_robot"]
    assert hw.get(FRANKA_MODEL_INTERFACE).get_names() == ["panda_model"]
    rs = hw.get(FRANKA_STATE_INTERFACE).get_handle("panda_robot").get_robot_state()
    assert rs is hw.robot_state
    model = hw.get(FRANKA_MODEL_INTERFACE).get_handle("panda_model")
    hw.read(0.0, DT)
    np.testing.assert_allclose(rs.q, START_POSE, atol=1e-9)
    np.testing.assert_allclose(rs.O_T_EE, model.get_pose("panda_EE"), atol=1e-9)
    assert rs.O_T_EE.shape == (4, 4)
    assert rs.robot_mode == RobotMode.IDLE
    assert not rs.current_errors and not rs.last_motion_errors
    assert rs.control_command_success_rate == 1.0
    np.testing.assert_allclose(model.get_gravity(), hw.model.gravity(START_POSE))


@pytest.mark.parametrize("mass_feedforward", [True, False])
def test_idle_arm_is_held_for_2_s(make_hw, mass_feedforward):
    """Held at rest, with or without the mass feedforward (franka_gazebo's PD + Coriolis + gravity):
    the gravity compensation holds the arm where it is."""
    hw = make_hw(mass_feedforward=mass_feedforward)
    for k in range(2000):
        hw.read(k * DT, DT)
        assert hw.write(k * DT, DT) == []
        hw.step()
    hw.read(2.0, DT)
    rs = hw.robot_state
    assert np.max(np.abs(rs.q - START_POSE)) < 1e-4
    # tau_J is the applied torque: gravity compensation; tau_J_d excludes gravity.
    np.testing.assert_allclose(rs.tau_J, hw.model.gravity(rs.q), atol=1e-3)
    np.testing.assert_allclose(rs.tau_J_d, 0.0, atol=1e-3)
    assert rs.time == pytest.approx(2.0)


# -- tracking -------------------------------------------------------------------------------------

# The paper's per-joint ranges (REFERENCE §8), degrees.
PAPER_RANGES = [(0, 15), (-45, -60), (0, 15), (-60, -45), (0, 15), (90, 75), (45, 30)]


@pytest.mark.parametrize("joint", range(7))
def test_trapezoid_10_deg_s_is_tracked_within_0_05_deg(make_hw, joint):
    hw = make_hw()  # default: rate limiting on, 100 Hz low-pass
    q0, q1 = np.deg2rad(PAPER_RANGES[joint])
    e_int, e_cmd, final = track(hw, joint, q0, q1, np.deg2rad(10.0), 1.0)
    print(f"J{joint + 1} 10 deg/s: |q_d - q| {e_int:.2e} deg, |cmd - q| {e_cmd:.4f} deg, final {final:.2e} deg")
    assert e_int < TOL_DEG
    assert e_cmd < TOL_DEG  # includes the 100 Hz filter's lag (0.016 deg at 10 deg/s)
    assert final < TOL_DEG


@pytest.mark.parametrize("joint, q0, q1", [(0, 0.0, 90.0), (3, -135.0, -60.0), (6, 45.0, -45.0)])
def test_move_at_120_deg_s_is_tracked_within_0_05_deg(make_hw, joint, q0, q1):
    v, a = np.deg2rad(120.0), 5.0
    hw = make_hw()
    e_int, e_cmd, final = track(hw, joint, np.deg2rad(q0), np.deg2rad(q1), v, a)
    print(f"J{joint + 1} 120 deg/s, 100 Hz filter: |q_d - q| {e_int:.2e} deg, |cmd - q| {e_cmd:.4f} deg")
    assert e_int < TOL_DEG  # the robot tracks the processed command
    assert final < TOL_DEG
    # Against the raw command the 100 Hz filter lags a ramp by dt (1 - k) / k (libfranka does the same).
    k = fci.filter_gain(DT, 100.0)
    assert e_cmd == pytest.approx(np.rad2deg(v * DT * (1 - k) / k), rel=0.1)
    # With the filter off the command itself is tracked within the requirement.
    hw2 = make_hw(cutoff_frequency=1000.0)
    e_int2, e_cmd2, final2 = track(hw2, joint, np.deg2rad(q0), np.deg2rad(q1), v, a)
    print(f"J{joint + 1} 120 deg/s, no filter: |cmd - q| {e_cmd2:.2e} deg")
    assert e_cmd2 < TOL_DEG and e_int2 < TOL_DEG and final2 < TOL_DEG


def test_without_feedforward_the_gazebo_gains_lag(make_hw):
    """Documents why the mass feedforward is on: PD + gravity + Coriolis alone misses 0.05 deg."""
    hw = make_hw(mass_feedforward=False, cutoff_frequency=1000.0)
    e_int, _, _ = track(hw, 3, np.deg2rad(-60), np.deg2rad(-45), np.deg2rad(10.0), 1.0)
    assert e_int > TOL_DEG


def test_velocity_interface_tracks(make_hw):
    hw = make_hw()
    drv = Driver(hw, VELOCITY_JOINT_INTERFACE)
    drv.start()
    s, T = trapezoid(0.5, 1.0, 2.0)  # velocity profile = derivative of s, by differences
    worst = 0.0
    for k in range(int((T + 0.3) / DT)):
        hw.read(k * DT, DT)
        worst = max(worst, np.max(np.abs(hw.robot_state.q_d - hw.robot_state.q)))
        v = np.zeros(7)
        v[0] = (s((k + 1) * DT) - s(k * DT)) / DT
        assert drv.finish_cycle(v) == []
    assert np.rad2deg(worst) < TOL_DEG
    assert hw.robot_state.q[0] == pytest.approx(START_POSE[0] + 0.5, abs=2e-3)  # filter lag on velocity


# -- limits and reflexes ------------------------------------------------------------------------------

def _within_limits(q):
    return np.all(q >= FCI_LIMITS.q_min) and np.all(q <= FCI_LIMITS.q_max)


def _drive_joint4_to(hw, target, cycles=1500, ramp=None):
    drv = Driver(hw)
    base = drv.start()
    reflexes, worst = [], 0.0
    for k in range(cycles):
        hw.read(k * DT, DT)
        q = hw.robot_state.q.copy()
        assert _within_limits(q), q
        worst = min(worst, q[3])
        cmd = base.copy()
        cmd[3] = target if ramp is None else max(target, base[3] - ramp * k * DT)
        out = drv.finish_cycle(cmd)
        if out:
            reflexes.append((k, out))
    return reflexes, worst


def test_command_beyond_joint_limit_is_a_reflex_with_rate_limiting(make_hw, caplog):
    hw = make_hw()
    calls = []
    hw.on_reflex = calls.append
    with caplog.at_level(logging.ERROR, logger=LOGGER):
        reflexes, lowest = _drive_joint4_to(hw, -3.2)
    assert len(reflexes) == 1 and len(calls) == 1
    violations = reflexes[0][1]
    assert calls[0] == violations
    flags = {v.flag for v in violations}
    assert flags == {"joint_motion_generator_position_limits_violation"}
    assert violations[0].joint == 3 and violations[0].limit == pytest.approx(-3.0718)
    assert isinstance(violations[0], StoppingViolation)  # refused once it could no longer stop in time
    assert lowest >= FCI_LIMITS.q_min[3]
    rs = hw.robot_state
    assert rs.robot_mode == RobotMode.REFLEX
    assert "joint_motion_generator_position_limits_violation" in rs.current_errors
    assert "joint_motion_generator_position_limits_violation" in rs.last_motion_errors
    records = [r for r in caplog.records if r.name == LOGGER]
    assert len(records) == 1  # logged once, not every cycle
    msg = records[0].getMessage()
    for word in ("panda_joint4", "position", "q_min", "-3.0718"):
        assert word in msg
    # The arm is held at rest, inside the limits.
    assert abs(rs.dq[3]) < 1e-3 and _within_limits(rs.q)


def test_step_beyond_joint_limit_without_rate_limiting_is_a_velocity_reflex(make_hw):
    hw = make_hw(rate_limiting=False, cutoff_frequency=1000.0)
    reflexes, lowest = _drive_joint4_to(hw, -3.2, cycles=500)
    assert len(reflexes) == 1 and reflexes[0][0] == 0
    flags = {v.flag for v in reflexes[0][1]}
    assert "joint_motion_generator_velocity_limits_violation" in flags
    assert "joint_motion_generator_velocity_discontinuity" in flags  # the acceleration check
    hw.read(0, DT)
    assert np.max(np.abs(hw.robot_state.q - START_POSE)) < 1e-4  # nothing applied, the arm held


def test_ramp_beyond_joint_limit_without_rate_limiting_stops_inside(make_hw):
    hw = make_hw(rate_limiting=False, cutoff_frequency=1000.0)
    # A command ramping up (5 rad/s^2) to 1.5 rad/s towards -3.2 rad: valid until it cannot stop.
    v_max = 1.5
    drv = Driver(hw)
    base = drv.start()
    reflexes = []
    pos, vel = base[3], 0.0
    for k in range(1500):
        hw.read(k * DT, DT)
        assert _within_limits(hw.robot_state.q)
        vel = max(vel - 5.0 * DT, -v_max)
        pos = max(pos + vel * DT, -3.2)
        cmd = base.copy()
        cmd[3] = pos
        out = drv.finish_cycle(cmd)
        if out:
            reflexes.append(out)
    assert len(reflexes) == 1
    assert {v.flag for v in reflexes[0]} == {"joint_motion_generator_position_limits_violation"}
    assert hw.robot_state.q[3] > FCI_LIMITS.q_min[3]


def test_braking_distance_matches_the_hold_brake():
    v = np.array([2.1, -1.0, 0.004, 0.0, 2.6, -2.6, 0.3])
    a = np.asarray(FCI_LIMITS.ddq_max)
    d = braking_distance(v, a, DT)
    # Simulate the brake: the velocity drops by a*dt per cycle.
    q, vv = np.zeros(7), v.copy()
    while np.any(vv != 0):
        vv = vv - np.sign(vv) * np.minimum(np.abs(vv), a * DT)
        q += vv * DT
    np.testing.assert_allclose(np.abs(q), d, atol=1e-12)
    assert np.all(d <= v * v / (2 * a) + 1e-15)


def test_nan_command_is_a_reflex_nothing_applied(make_hw, caplog):
    hw = make_hw()
    drv = Driver(hw)
    base = drv.start()
    for _ in range(50):
        assert drv.cycle(base) == []
    bad = base.copy()
    bad[2] = np.nan
    with caplog.at_level(logging.ERROR, logger=LOGGER):
        out = drv.cycle(bad)
    assert out and out[0].quantity == "non-finite" and out[0].joint == 2
    assert fci.FLAG_NON_FINITE in hw.current_errors
    assert np.all(np.isfinite(hw.sim.applied_torque))
    hw.read(0, DT)
    held = hw.robot_state.q.copy()
    assert hw.robot_state.robot_mode == RobotMode.REFLEX
    # The controller keeps sending (valid, then NaN) commands: ignored, the arm stays held.
    moved = base.copy()
    moved[0] += 0.3
    for k in range(500):
        assert drv.cycle(moved if k % 2 else bad) == []
    hw.read(0, DT)
    assert np.max(np.abs(hw.robot_state.q - held)) < 1e-4
    assert len([r for r in caplog.records if r.name == LOGGER]) == 1


def test_clear_errors_recovers_and_motion_works_again(make_hw):
    hw = make_hw()
    drv = Driver(hw)
    hw.on_reflex = lambda violations: hw.do_switch([], [drv.info])  # as the node's stop_all does
    base = drv.start()
    bad = base.copy()
    bad[0] = np.inf
    assert drv.cycle(bad)
    assert hw.active_mode is None and hw.has_errors()
    why = hw.prepare_switch([drv.info], [])
    assert why and "reflex" in why and "error recovery" in why
    flag = fci.FLAG_NON_FINITE
    hw.clear_errors()
    assert not hw.has_errors() and not hw.current_errors
    assert flag in hw.last_motion_errors  # kept for diagnosis
    hw.read(0, DT)
    assert hw.robot_state.robot_mode == RobotMode.IDLE
    assert not hw.robot_state.current_errors
    assert hw.prepare_switch([drv.info], []) is None
    e_int, e_cmd, final = track(hw, 0, hw.robot_state.q[0], hw.robot_state.q[0] + np.deg2rad(10.0),
                                np.deg2rad(10.0), 1.0)
    assert e_int < TOL_DEG and e_cmd < TOL_DEG and final < TOL_DEG
    assert hw.robot_state.robot_mode == RobotMode.MOVE


def test_a_raising_on_reflex_callback_is_logged_and_the_arm_still_held(make_hw, caplog):
    hw = make_hw()
    drv = Driver(hw)
    base = drv.start()

    def boom(violations):
        raise RuntimeError("callback exploded")

    hw.on_reflex = boom
    bad = base.copy()
    bad[1] = np.nan
    with caplog.at_level(logging.ERROR, logger=LOGGER):
        out = drv.cycle(bad)
    assert [v.joint for v in out] == [1] and hw.in_reflex and hw.reflex_count == 1
    msgs = [r.getMessage() for r in caplog.records if r.name == LOGGER]
    assert len(msgs) == 2 and msgs[1] == "on_reflex callback raised RuntimeError: callback exploded"
    for _ in range(300):
        assert drv.cycle(base + 0.2) == []  # still ignored: the reflex holds
    hw.read(0, DT)
    assert np.max(np.abs(hw.robot_state.q - base)) < 1e-4


def test_in_reflex_only_commanding_controllers_are_refused(make_hw):
    hw = make_hw()
    drv = Driver(hw)
    base = drv.start()
    bad = base.copy()
    bad[0] = np.inf
    assert drv.cycle(bad)
    why = hw.prepare_switch([info("next", VELOCITY_JOINT_INTERFACE)], [])
    assert why == ("the robot is in reflex (joint_motion_generator_velocity_discontinuity); run error recovery "
                   "before starting 'next'")
    assert hw.prepare_switch([info("reader", JOINT_STATE_INTERFACE, FRANKA_STATE_INTERFACE)], []) is None
    assert hw.prepare_switch([], [drv.info]) is None  # stopping is always allowed


def test_the_applied_torque_never_exceeds_tau_max(make_hw):
    """A hold target far from the arm (it was pushed away, one joint each way): K (q_d - q) would be
    300 Nm; the joints get at most tau_max, in the direction of the target."""
    hw = make_hw()
    hw.read(0, DT)
    q = hw.robot_state.q.copy()
    q[0] += 0.5
    q[6] -= 0.5
    hw.sim.set_state(q)
    hw.read(0, DT)
    hw.write(0, DT)
    applied = hw.sim.applied_torque
    assert applied[0] == pytest.approx(-FCI_LIMITS.tau_max[0]) and applied[6] == pytest.approx(
        FCI_LIMITS.tau_max[6])
    assert np.all(np.abs(applied) <= np.asarray(FCI_LIMITS.tau_max) + 1e-12)


def test_measured_state_outside_limits_is_a_reflex(make_hw):
    hw = make_hw()
    q = START_POSE.copy()
    q[5] = -0.05  # below joint 6's q_min (-0.0175)
    hw.sim.set_state(q)
    hw.read(0, DT)
    out = hw.write(0, DT)
    assert out and out[0].flag == "joint_position_limits_violation" and out[0].source == "measured"
    for _ in range(300):
        hw.step()
        hw.read(0, DT)
        hw.write(0, DT)
    assert hw.robot_state.q[5] >= FCI_LIMITS.q_min[5] - 1e-6  # pushed back inside (stop + hold target)


def _drive_joint1_fast(drv, base) -> None:
    """200 cycles of a trapezoid on joint 1 (1 rad at 1.5 rad/s), no violation; the state read after."""
    s, _ = trapezoid(1.0, 1.5, 10.0)
    for k in range(200):
        cmd = base.copy()
        cmd[0] += s(k * DT)
        assert drv.cycle(cmd) == []
    drv.hw.read(0, DT)


def test_stopping_a_moving_controller_brakes_and_holds(make_hw):
    hw = make_hw()
    drv = Driver(hw)
    base = drv.start()
    _drive_joint1_fast(drv, base)
    assert abs(hw.robot_state.dq[0]) > 1.0
    drv.stop()
    assert hw.active_mode is None
    for _ in range(500):
        hw.read(0, DT)
        assert hw.write(0, DT) == []
        hw.step()
    hw.read(0, DT)
    rs = hw.robot_state
    assert abs(rs.dq[0]) < 1e-6 and rs.robot_mode == RobotMode.IDLE
    # Braked at ddq_max (15 rad/s^2 for joint 1): stopped within v^2 / (2 a) of where it was.
    assert rs.q[0] < base[0] + 1.0


def test_hold_position_after_abort(make_hw):
    hw = make_hw()
    drv = Driver(hw)
    drv.start()
    assert hw.active_mode == "position" and hw.robot_mode == RobotMode.MOVE
    hw.hold_position(drv.info.claimed_resources)
    assert hw.active_mode is None and hw.robot_mode == RobotMode.IDLE
    q0 = hw.robot_state.q.copy()
    for _ in range(500):
        assert drv.cycle(q0 + 0.2) == []  # the aborted controller's leftovers are ignored
    hw.read(0, DT)
    assert np.max(np.abs(hw.robot_state.q - q0)) < 1e-4


# -- packet loss ---------------------------------------------------------------------------------

def _run_with_loss(hw, cycles):
    drv = Driver(hw)
    base = drv.start()
    out = []
    for k in range(cycles):
        cmd = base.copy()
        cmd[0] += 0.2 * k * DT  # slow ramp: extrapolation keeps it going
        r = drv.cycle(cmd)
        if r:
            out.append((k, r))
    return out


def test_20_lost_packets_in_a_row_is_a_communication_reflex(make_hw):
    hw = make_hw(packet_loss_burst_start=100, packet_loss_burst_length=20)
    out = _run_with_loss(hw, 300)
    assert len(out) == 1
    k, violations = out[0]
    assert k == 119
    assert [v.flag for v in violations] == ["communication_constraints_violation"]
    assert "communication_constraints_violation" in hw.current_errors


def test_19_lost_packets_are_bridged_by_extrapolation(make_hw):
    hw = make_hw(packet_loss_burst_start=100, packet_loss_burst_length=19)
    assert _run_with_loss(hw, 150) == []
    hw.read(0, DT)
    assert hw.robot_state.control_command_success_rate == pytest.approx(0.81)
    assert np.rad2deg(np.max(np.abs(hw.robot_state.q_d - hw.robot_state.q))) < TOL_DEG


def test_random_packet_loss_rate(make_hw):
    hw = make_hw(packet_loss_rate=0.2, packet_loss_seed=3)
    assert _run_with_loss(hw, 400) == []
    hw.read(0, DT)
    assert 0.6 < hw.robot_state.control_command_success_rate < 0.95


def _effort_cycle(hw, drv, tau, lost=False):
    for h, c in zip(drv.handles, tau):
        h.set_command(c)
    hw.read(drv.k * DT, DT)
    out = hw.write(drv.k * DT, DT, lost=lost)
    hw.step()
    drv.k += 1
    return out


def test_effort_mode_19_lost_packets_hold_the_last_torque_and_20_are_a_reflex(make_hw):
    """Effort-only control has no motion generator to extrapolate: a lost packet keeps the last
    torque command; 19 in a row are bridged (a received packet resets the count), the 20th in a
    row is a communication_constraints_violation, as in position mode."""
    hw = make_hw()
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    drv.start()
    tau = np.zeros(7)
    tau[6] = 0.05
    for _ in range(20):
        assert _effort_cycle(hw, drv, tau) == []
    other = np.zeros(7)
    other[6] = -0.5  # never arrives: every packet carrying it is lost
    for _burst in range(2):
        for _ in range(19):
            assert _effort_cycle(hw, drv, other, lost=True) == []
            hw.read(0, DT)
            assert hw.robot_state.tau_J_d[6] == pytest.approx(0.05, abs=1e-9)
        assert _effort_cycle(hw, drv, tau) == []  # one received packet: the count starts again
    hw.read(0, DT)
    assert hw.robot_state.control_command_success_rate == pytest.approx(0.62)
    for _ in range(19):
        assert _effort_cycle(hw, drv, other, lost=True) == []
    out = _effort_cycle(hw, drv, other, lost=True)
    assert [v.flag for v in out] == ["communication_constraints_violation"]
    assert hw.in_reflex and "communication_constraints_violation" in hw.current_errors


def test_effort_mode_burst_of_20_lost_packets_is_a_reflex(make_hw):
    hw = make_hw(packet_loss_burst_start=50, packet_loss_burst_length=20)
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    drv.start()
    reflexes = [(k, out) for k in range(150) if (out := drv.cycle(np.zeros(7)))]
    assert len(reflexes) == 1 and reflexes[0][0] == 69
    assert [v.flag for v in reflexes[0][1]] == ["communication_constraints_violation"]


def test_effort_mode_burst_of_19_lost_packets_is_bridged(make_hw):
    hw = make_hw(packet_loss_burst_start=50, packet_loss_burst_length=19)
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    drv.start()
    assert all(drv.cycle(np.zeros(7)) == [] for _ in range(150))
    hw.read(0, DT)
    assert hw.robot_state.control_command_success_rate == pytest.approx(0.81)
    assert np.max(np.abs(hw.robot_state.q - START_POSE)) < 1e-4


# -- effort ------------------------------------------------------------------------------------------

def test_effort_interface_adds_torque_on_gravity_compensation(make_hw):
    hw = make_hw()
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    drv.start()
    assert hw.active_mode == "effort"
    for _ in range(1000):
        assert drv.cycle(np.zeros(7)) == []
    hw.read(0, DT)
    assert np.max(np.abs(hw.robot_state.q - START_POSE)) < 1e-4
    np.testing.assert_allclose(hw.robot_state.tau_J_d, 0.0, atol=1e-9)
    tau = np.zeros(7)
    tau[6] = 0.05
    for _ in range(100):
        assert drv.cycle(tau) == []
    hw.read(0, DT)
    assert hw.robot_state.dq[6] > 0.1  # joint 7 accelerates under the effort command


def test_effort_step_without_rate_limiting_is_a_torque_discontinuity(make_hw):
    hw = make_hw(rate_limiting=False)
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    drv.start()
    tau = np.zeros(7)
    tau[0] = 5.0  # 5 Nm in 1 ms = 5000 Nm/s > 1000 Nm/s
    out = drv.cycle(tau)
    assert [v.flag for v in out] == ["controller_torque_discontinuity"]


def test_effort_step_with_rate_limiting_is_ramped(make_hw):
    hw = make_hw()
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    drv.start()
    tau = np.zeros(7)
    tau[0] = 2.0
    assert drv.cycle(tau) == []
    hw.read(0, DT)
    assert hw.robot_state.tau_J_d[0] == pytest.approx(1.0 - 1e-6, abs=1e-9)  # 999.999 Nm/s * 1 ms


def test_position_plus_effort_in_one_controller(make_hw):
    hw = make_hw()
    drv = Driver(hw, POSITION_JOINT_INTERFACE, extra=(EFFORT_JOINT_INTERFACE,))
    base = drv.start()
    assert hw.active_mode == "position" and hw.effort_combined
    assert hw.check_for_conflict([drv.info]) is None
    for _ in range(300):
        assert drv.cycle(base, extra_cmds=[np.zeros(7)]) == []
    hw.read(0, DT)
    assert np.max(np.abs(hw.robot_state.q - base)) < 1e-6


# -- switching -------------------------------------------------------------------------------------

def test_check_for_conflict_uses_franka_rules(make_hw):
    hw = make_hw()
    assert hw.check_for_conflict([info("a", POSITION_JOINT_INTERFACE)]) is None
    partial = info("p", POSITION_JOINT_INTERFACE, joints=JOINT_NAMES[:3])
    why = hw.check_for_conflict([partial])
    assert why and "'p'" in why
    two = hw.check_for_conflict([info("a", POSITION_JOINT_INTERFACE), info("b", VELOCITY_JOINT_INTERFACE)])
    assert two and "'a'" in two and "'b'" in two


def _moving_negative(hw):
    """Joint 1 cruising at -0.5 rad/s on a position ramp; returns the driver."""
    drv = Driver(hw)
    base = drv.start()
    s, _ = trapezoid(1.0, 0.5, 5.0)
    for k in range(400):
        cmd = base.copy()
        cmd[0] -= s(k * DT)
        assert drv.cycle(cmd) == []
    hw.read(0, DT)
    assert hw.robot_state.dq[0] == pytest.approx(-0.5, abs=0.01)
    assert hw.robot_state.dq_d[0] == pytest.approx(-0.5, abs=0.01)
    return drv


def test_an_arm_moving_in_the_negative_direction_is_moving(make_hw):
    """is_moving() and the refusal to start a motion look at |dq| and |dq_d|: a motion may not
    start while a joint moves at -0.5 rad/s any more than at +0.5 rad/s."""
    hw = make_hw()
    _moving_negative(hw)
    assert hw.is_moving()
    why = hw.prepare_switch([info("new", VELOCITY_JOINT_INTERFACE)], [])
    assert why and "panda_joint1 is moving at -0.5" in why and "'new'" in why


def test_only_the_desired_state_moving_negative_is_moving(make_hw):
    hw = make_hw()
    _moving_negative(hw)
    hw.sim.set_state(hw.robot_state.q)  # the measured arm at rest, the desired state still moving
    hw.read(0, DT)
    assert np.all(hw.robot_state.dq == 0.0) and hw.robot_state.dq_d[0] < -0.4
    assert hw.is_moving()
    assert "is moving" in hw.prepare_switch([info("new", POSITION_JOINT_INTERFACE)], [])


def test_only_the_measured_state_moving_negative_is_moving(make_hw):
    hw = make_hw()
    assert not hw.is_moving()
    dq = np.zeros(7)
    dq[5] = -0.3
    hw.sim.set_state(START_POSE, dq)  # desired at rest (held), measured moving
    hw.read(0, DT)
    assert np.all(hw.robot_state.dq_d == 0.0) and hw.robot_state.dq[5] < -0.2
    assert hw.is_moving()
    why = hw.prepare_switch([info("new", EFFORT_JOINT_INTERFACE)], [])
    assert why and "panda_joint6 is moving" in why
    assert hw.prepare_switch([info("state", JOINT_STATE_INTERFACE)], []) is None  # reads only


def test_starting_a_position_controller_starts_from_the_measured_state(make_hw):
    hw = make_hw()
    q = START_POSE.copy()
    q[1] += 0.1
    hw.sim.set_state(q)
    drv = Driver(hw)
    start = drv.start()
    np.testing.assert_allclose(start, q, atol=1e-9)  # handle position = measured
    np.testing.assert_allclose(hw.processor.q_d, q, atol=1e-9)
    assert drv.finish_cycle(start) == []  # commanding the handle position is no jump


# -- configuration -----------------------------------------------------------------------------------

def test_repository_config_loads():
    cfg = load_sim_config()
    assert cfg.rate_limiting is True and cfg.cutoff_frequency == 100.0
    assert cfg.mass_feedforward is True
    assert len(cfg.stiffness) == 7 and len(cfg.damping) == 7
    assert not cfg.packet_loss_enabled
    over = load_sim_config(None, overrides={"rate_limiting": False, "cutoff_frequency": 1000.0})
    assert over.rate_limiting is False and over.cutoff_frequency == 1000.0


def test_config_from_dict():
    cfg = load_sim_config({"packet_loss": {"rate": 0.1, "burst_start": 5, "burst_length": 3, "seed": 2}})
    assert cfg.packet_loss_enabled and cfg.packet_loss_burst_start == 5
    assert load_sim_config({}) == SimConfig()


G7 = "[600, 600, 600, 600, 250, 150, 50]"


@pytest.mark.parametrize(
    "text, key, value",
    [
        (f"stiffnes: {G7}\n", "stiffnes", "600"),  # unknown key
        ("stiffness: 600\n", "stiffness", "600"),  # wrong type
        ("damping: [30, 30, 30]\n", "damping", "[30, 30, 30]"),  # wrong length
        ("damping: [30, 30, .nan, 30, 10, 10, 5]\n", "damping[2]", "nan"),  # non-finite
        ("stiffness: [600, -1, 600, 600, 250, 150, 50]\n", "stiffness[1]", "-1"),  # negative gain
        ("stiffness: [600, '600', 600, 600, 250, 150, 50]\n", "stiffness[1]", "'600'"),
        ("rate_limiting: 'true'\n", "rate_limiting", "'true'"),
        ("mass_feedforward: 1\n", "mass_feedforward", "1"),
        ("cutoff_frequency: -5\n", "cutoff_frequency", "-5"),
        ("cutoff_frequency: .inf\n", "cutoff_frequency", "inf"),
        ("packet_loss: {rate: 2}\n", "packet_loss.rate", "2"),
        ("packet_loss: {burst: 3}\n", "packet_loss.burst", "3"),
        ("packet_loss: {burst_length: 2.5}\n", "packet_loss.burst_length", "2.5"),
        ("packet_loss: 0.1\n", "packet_loss", "0.1"),
    ],
)
def test_bad_config_names_file_key_and_value(tmp_path, text, key, value):
    path = tmp_path / "franka_sim.yaml"
    path.write_text(text)
    with pytest.raises(ValueError) as exc:
        load_sim_config(str(path))
    msg = str(exc.value)
    assert str(path) in msg
    assert repr(key) in msg
    assert value in msg


def test_bad_config_top_level_and_syntax(tmp_path):
    p = tmp_path / "list.yaml"
    p.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="list.yaml"):
        load_sim_config(str(p))
    p = tmp_path / "broken.yaml"
    p.write_text("stiffness: [1, 2\n")
    with pytest.raises(ValueError, match="broken.yaml"):
        load_sim_config(str(p))
    with pytest.raises(OSError):
        load_sim_config(str(tmp_path / "missing.yaml"))
    with pytest.raises(ValueError, match="overrides.*cutoff_frequency"):
        load_sim_config({}, overrides={"cutoff_frequency": "fast"})
    with pytest.raises(ValueError, match="damping"):
        SimConfig(damping=(1.0,) * 6)


def test_internal_controller_config():
    assert load_sim_config({"internal_controller": "cartesian_impedance"}).internal_controller == "cartesian_impedance"
    with pytest.raises(ValueError, match="internal_controller.*joint_impedance, cartesian_impedance"):
        load_sim_config({"internal_controller": "admittance"})


def test_effort_command_is_on_top_of_gravity_with_the_load(make_hw):
    hw = make_hw()
    hw.set_load(1.5, [0.0, 0.0, 0.1], np.diag([0.003, 0.003, 0.003]))
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    q0 = drv.start()
    for _ in range(500):
        assert drv.cycle(np.zeros(7)) == []  # zero torque: the robot's gravity (load included) holds it
    hw.read(0, DT)
    assert np.max(np.abs(hw.robot_state.q - q0)) < 1e-6
    np.testing.assert_allclose(hw.robot_state.tau_J, hw.model.gravity(hw.robot_state.q), atol=1e-9)


def test_torque_rate_limit_on_a_combined_command(make_hw):
    hw = make_hw(rate_limiting=False)
    drv = Driver(hw, POSITION_JOINT_INTERFACE, extra=(EFFORT_JOINT_INTERFACE,))
    base = drv.start()
    tau = np.zeros(7)
    tau[1] = 3.0  # 3000 Nm/s
    out = drv.cycle(base, extra_cmds=[tau])
    assert [v.flag for v in out] == ["controller_torque_discontinuity"]
    assert "torque rate 3000 Nm/s exceeds limit +/-1000 Nm/s" in out[0].message()


def test_combined_effort_replaces_the_internal_controller(make_hw):
    hw = make_hw()
    drv = Driver(hw, POSITION_JOINT_INTERFACE, extra=(EFFORT_JOINT_INTERFACE,))
    base = drv.start()
    cmd = base.copy()
    for k in range(300):
        cmd[0] = base[0] + 0.1 * (1 - math.cos(math.pi * k / 300)) / 2
        assert drv.cycle(cmd, extra_cmds=[np.zeros(7)]) == []
    hw.read(0, DT)
    rs = hw.robot_state
    assert rs.q_d[0] == pytest.approx(base[0] + 0.1, abs=1e-3)  # the motion generator ran
    assert abs(rs.q[0] - base[0]) < 1e-6  # but only the (zero) torque moved the arm


def test_a_low_inertia_mode_is_damped_not_excited(make_hw):
    """Issue 14 soak: with panda_joint2 near 0 the axes of joints 1 and 3 nearly align, and joint 1
    turning against joint 3 moves only links 1-2 (about 0.01 kg m^2).  A joint-space D of 30 + 30
    Nm s/rad on that mode diverged with 1 ms steps into a joint_velocity_violation during random
    trapezoid goals; the impedance acts through M(q), so the mode decays like any other."""
    hw = make_hw()
    q = np.array([1.1, 0.22, -0.23, -0.558, 0.79, 0.9, 1.36])
    dq = np.zeros(7)
    dq[0], dq[2] = 0.05, -0.05  # a small kick into the mode
    hw.sim.set_state(q, dq)
    drv = Driver(hw)
    cmd = drv.start()
    peak = []
    for _ in range(500):
        drv.cycle(cmd)
        peak.append(np.max(np.abs(hw.robot_state.dq)))
    assert not hw.has_errors(), hw.last_violations
    assert max(peak[-100:]) < 1e-3 < max(peak[:10])


# -- issue 18, the mutation run of the safety paths ---------------------------------------------------


def test_recovery_state_is_consistent_at_once_and_an_idle_arm_ignores_stale_commands(make_hw):
    """Right after clear_errors (before the next read) the state says so: not in reflex, no
    current errors, no violations, IDLE; with no controller the arm is held, whatever a stopped
    controller's handles still say."""
    hw = make_hw()
    drv = Driver(hw)
    hw.on_reflex = lambda violations: hw.do_switch([], [drv.info])
    base = drv.start()
    bad = base.copy()
    bad[0] = np.nan
    assert drv.cycle(bad) and hw.in_reflex is True and hw.last_violations
    hw.clear_errors()
    assert hw.in_reflex is False and hw.current_errors == Errors() and hw.last_violations == []
    rs = hw.get_robot_state()
    assert rs.robot_mode == RobotMode.IDLE and rs.current_errors == Errors()
    hw.read(0, DT)
    held = hw.robot_state.q.copy()
    vel = [hw.get(VELOCITY_JOINT_INTERFACE).get_handle(n) for n in JOINT_NAMES]
    for _ in range(300):  # the stopped controllers' leftovers: a position offset, a velocity
        for h in vel:
            h.set_command(0.5)
        assert drv.cycle(held + 0.2) == []
    hw.read(0, DT)
    assert np.max(np.abs(hw.robot_state.q - held)) < 1e-4 and not hw.is_moving()


def test_recovery_with_the_controller_still_running_follows_its_commands_again(make_hw):
    hw = make_hw()
    drv = Driver(hw)
    base = drv.start()
    bad = base.copy()
    bad[1] = np.inf
    assert drv.cycle(bad)  # no on_reflex: the controller stays loaded and running
    assert hw.active_mode == "position" and hw.robot_mode == RobotMode.REFLEX
    hw.clear_errors()
    assert hw.get_robot_state().robot_mode == RobotMode.MOVE
    hw.read(0, DT)
    start = hw.robot_state.q.copy()
    s, T = trapezoid(0.1, 0.5, 5.0)
    for k in range(int(T / DT) + 200):
        cmd = start.copy()
        cmd[0] += s(k * DT)
        assert drv.cycle(cmd) == []
    hw.read(0, DT)
    assert hw.robot_state.q[0] == pytest.approx(start[0] + 0.1, abs=1e-3)


def test_a_joint_at_exactly_the_moving_threshold_is_at_rest(make_hw):
    hw = make_hw()
    for sign in (1.0, -1.0):
        dq = np.zeros(7)
        dq[5] = sign * MOVING_VELOCITY
        hw.sim.set_state(START_POSE, dq)
        hw.read(0, DT)
        assert abs(hw.robot_state.dq[5]) == MOVING_VELOCITY
        assert not hw.is_moving() and hw.prepare_switch([info("new", POSITION_JOINT_INTERFACE)], []) is None
        hw.sim.set_state(START_POSE, dq * 1.01)
        hw.read(0, DT)
        assert hw.is_moving()
    hw.sim.set_state(START_POSE)
    hw.read(0, DT)
    hw._dq_d[2] = -MOVING_VELOCITY  # the desired state exactly at the threshold (white box)
    assert not hw.is_moving()
    hw._dq_d[2] = -MOVING_VELOCITY * 1.01
    assert hw.is_moving()


def test_aborting_one_controller_keeps_the_others_and_their_motion(make_hw):
    """hold_position forgets only the aborted controller's claims: a position controller with
    an effort controller beside it goes on in position mode alone; aborting a controller that
    only reads changes nothing, not even the desired state of a motion going on."""
    hw = make_hw()
    pos = Driver(hw, name="pos")
    eff = Driver(hw, EFFORT_JOINT_INTERFACE, name="eff")
    reader = info("reader", JOINT_STATE_INTERFACE)
    hw.read(0, DT)
    hw.do_switch([pos.info, eff.info, reader], [])
    assert hw.active_mode == "position" and hw.effort_combined
    hw.hold_position(eff.info.claimed_resources)
    assert hw.active_mode == "position" and not hw.effort_combined
    hw.read(0, DT)
    base = hw.robot_state.q.copy()
    s, _ = trapezoid(1.0, 0.5, 5.0)
    for k in range(300):
        cmd = base.copy()
        cmd[0] -= s(k * DT)
        assert pos.cycle(cmd) == []
    hw.read(0, DT)
    dq_d = hw.robot_state.dq_d[0]
    assert dq_d == pytest.approx(-0.5, abs=0.01)
    hw.hold_position(reader.claimed_resources)
    assert hw.active_mode == "position"
    for k in range(300, 310):  # the motion goes on as if nothing happened
        cmd = base.copy()
        cmd[0] -= s(k * DT)
        assert pos.cycle(cmd) == []
        assert hw.robot_state.dq_d[0] == pytest.approx(-0.5, abs=0.01)


def test_a_reflex_of_several_errors_names_each_in_the_refusal(make_hw):
    hw = make_hw(rate_limiting=False, cutoff_frequency=1000.0)
    reflexes, _ = _drive_joint4_to(hw, -3.2, cycles=5)
    assert len(reflexes) == 1
    why = hw.prepare_switch([info("new", POSITION_JOINT_INTERFACE)], [])
    flags = sorted({v.flag for v in reflexes[0][1]})
    assert len(flags) >= 2 and f"the robot is in reflex ({', '.join(flags)}); run error recovery" in why


def test_effort_step_down_with_rate_limiting_is_ramped_too(make_hw):
    hw = make_hw()
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    drv.start()
    tau = np.zeros(7)
    tau[0] = -2.0
    assert drv.cycle(tau) == []
    hw.read(0, DT)
    assert hw.robot_state.tau_J_d[0] == pytest.approx(-1.0 + 1e-6, abs=1e-9)  # -999.999 Nm/s * 1 ms


def test_the_reflex_state_is_complete_when_on_reflex_is_called_and_reflexes_are_counted(make_hw):
    """on_reflex sees the reflex in the robot state already (REFLEX, the errors, the last motion
    errors, the violations); every reflex counts."""
    hw = make_hw()
    drv = Driver(hw)
    seen = []

    def on_reflex(violations):
        rs = hw.get_robot_state()
        seen.append((rs.robot_mode, rs.current_errors, rs.last_motion_errors, list(hw.last_violations)))

    hw.on_reflex = on_reflex
    base = drv.start()
    for n in (1, 2):
        bad = base.copy()
        bad[2] = np.nan
        out = drv.cycle(bad)
        assert out and hw.reflex_count == n
        mode, current, last, violations = seen[-1]
        assert mode == RobotMode.REFLEX and violations == out
        assert fci.FLAG_NON_FINITE in current and fci.FLAG_NON_FINITE in last
        hw.clear_errors()
        drv.start()


def test_a_reflex_in_motion_brakes_from_the_desired_state_it_tracked(make_hw):
    """The hold after a reflex mid-motion continues the desired trajectory (braking at most at
    ddq_max), it does not restart from the measured state (which lags it: without the mass
    feedforward it lags by far more than rounding)."""
    hw = make_hw(mass_feedforward=False)
    drv = Driver(hw)
    base = drv.start()
    _drive_joint1_fast(drv, base)
    q_d, dq_d = hw.robot_state.q_d.copy(), hw.robot_state.dq_d.copy()
    lag = np.abs(hw.robot_state.q - q_d).max()
    assert dq_d[0] > 1.0 and lag > 1e-4  # moving, the measured state behind the desired one
    bad = q_d.copy()
    bad[0] = np.nan
    assert drv.finish_cycle(bad)
    hw.read(0, DT)
    after_q, after_dq = hw.robot_state.q_d, hw.robot_state.dq_d
    step = np.array(FCI_LIMITS.ddq_max) * DT
    assert np.all(np.abs(after_dq - dq_d) <= step * (1 + 1e-9))
    assert 0.0 < after_dq[0] < dq_d[0]
    np.testing.assert_allclose(after_q, q_d + after_dq * DT, rtol=0, atol=1e-12)


def test_a_reflex_in_effort_mode_brakes_from_the_measured_state(make_hw):
    """Torque control has no desired motion: the hold after its reflex starts from the state
    measured in that cycle (not from the previous cycle's)."""
    hw = make_hw()
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    drv.start()
    tau = np.zeros(7)
    tau[0] = 2.0
    for _ in range(60):
        assert drv.cycle(tau) == []
    hw.read(0, DT)
    q, dq = hw.robot_state.q.copy(), hw.robot_state.dq.copy()
    assert dq[0] > 0.1
    bad = tau.copy()
    bad[0] = np.nan
    assert drv.finish_cycle(bad)
    hw.read(0, DT)
    step = np.array(FCI_LIMITS.ddq_max) * DT
    expected_dq = dq - np.sign(dq) * np.minimum(np.abs(dq), step)
    np.testing.assert_allclose(hw.robot_state.dq_d, expected_dq, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hw.robot_state.q_d, q + expected_dq * DT, rtol=0, atol=1e-12)


def test_a_hold_from_the_measured_state_starts_inside_the_hold_band(make_hw):
    """Stopping a torque controller holds from the measured state: a joint beyond the hold band
    (HOLD_LIMIT_MARGIN inside the limits) starts its hold at the band's edge, at rest; a joint
    exactly on the edge keeps its velocity; no desired acceleration; the arm is then held there
    (not pulled back to where the controller started)."""
    hw = make_hw()
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    drv.start()
    lo, hi = np.array(FCI_LIMITS.q_min), np.array(FCI_LIMITS.q_max)
    band_lo, band_hi = lo + HOLD_LIMIT_MARGIN, hi - HOLD_LIMIT_MARGIN
    q, dq = START_POSE.copy(), np.zeros(7)
    q[0], dq[0] = hi[0] - 0.5 * HOLD_LIMIT_MARGIN, -0.01  # beyond the band, moving inward
    q[6], dq[6] = lo[6] + 0.5 * HOLD_LIMIT_MARGIN, 0.01
    q[2], dq[2] = band_lo[2], 0.01  # exactly on the edge
    q[4], dq[4] = band_hi[4], -0.01
    hw.sim.set_state(q, dq)
    hw.read(0, DT)
    assert np.array_equal(hw.robot_state.q, q) and np.array_equal(hw.robot_state.dq, dq)
    drv.stop()
    hw.read(0, DT)
    rs = hw.robot_state
    expected_q = np.clip(q, band_lo, band_hi)
    assert np.array_equal(rs.q_d, expected_q)
    assert rs.dq_d[0] == 0.0 and rs.dq_d[6] == 0.0 and rs.dq_d[2] == 0.01 and rs.dq_d[4] == -0.01
    assert np.all(rs.ddq_d == 0.0)
    for _ in range(300):
        hw.read(0, DT)
        assert hw.write(0, DT) == []
        hw.step()
    hw.read(0, DT)
    assert hw.robot_state.robot_mode == RobotMode.IDLE and not hw.is_moving()
    assert np.max(np.abs(hw.robot_state.q - expected_q)) < 2e-3


def test_command_beyond_the_upper_joint_limit_is_a_reflex_that_stops_inside(make_hw):
    """The mirror of the q_min case: toward q_max the hold brakes in the room left before the
    upper limit, the arm never leaves the limits (checked every cycle) and is held at rest."""
    hw = make_hw()
    reflexes, _ = _drive_joint4_to(hw, 0.2)
    assert len(reflexes) == 1
    assert {v.flag for v in reflexes[0][1]} == {"joint_motion_generator_position_limits_violation"}
    assert reflexes[0][1][0].limit == pytest.approx(FCI_LIMITS.q_max[3])
    hw.read(0, DT)
    rs = hw.robot_state
    assert abs(rs.dq[3]) < 1e-3 and rs.q[3] <= FCI_LIMITS.q_max[3] and rs.robot_mode == RobotMode.REFLEX


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_the_hold_brakes_harder_than_ddq_max_when_the_room_left_needs_it(make_hw, direction):
    """The hold generator on a desired state moving at 1 rad/s 1 cm from the limit ahead (it
    needs 50 rad/s^2, ddq_max is 15): it brakes at the rate the room needs, smoothly, and comes
    to rest at the hold band's edge, never past it (white box: the generator alone)."""
    hw = make_hw()
    band_lo, band_hi = np.array(FCI_LIMITS.q_min) + HOLD_LIMIT_MARGIN, np.array(FCI_LIMITS.q_max) - HOLD_LIMIT_MARGIN
    edge = band_hi[0] if direction > 0 else band_lo[0]
    hw._q_d[:] = START_POSE
    hw._q_d[0] = edge - direction * 0.01
    hw._dq_d[:] = 0.0
    hw._dq_d[0] = direction * 1.0
    hw._holding = True
    vs, qs = [1.0], []
    for _ in range(40):
        hw._hold_cycle()
        vs.append(direction * hw._dq_d[0])
        qs.append(direction * (edge - hw._q_d[0]))
    dv = -np.diff(vs)
    assert np.all(np.array(qs) >= -1e-12)  # never past the edge
    assert vs[-1] == 0.0 and qs[-1] < 1e-4  # at rest at the edge (within the last period's travel)
    assert dv.max() <= 1.0 / (2 * 0.01) * DT * 1.2  # about 50 rad/s^2, no stop in one cycle
    assert dv[0] > FCI_LIMITS.ddq_max[0] * DT * 2  # harder than ddq_max from the start


def test_the_hold_warns_of_nothing_for_a_joint_at_the_band_edge(make_hw):
    """A joint held exactly at the hold band's edge (no room left), at rest or still moving
    toward it, while another joint brakes: no division warning (the 1 kHz loop stays quiet),
    the joint at the edge stops there."""
    hw = make_hw()
    band_hi = np.array(FCI_LIMITS.q_max) - HOLD_LIMIT_MARGIN
    band_lo = np.array(FCI_LIMITS.q_min) + HOLD_LIMIT_MARGIN
    hw._q_d[:] = START_POSE
    hw._q_d[0], hw._q_d[6] = band_hi[0], band_hi[6]
    hw._q_d[1] = band_lo[1]  # at rest on the lower edge: no room either (0 / 0)
    hw._dq_d[:] = 0.0
    hw._dq_d[6] = 0.2  # toward the edge it is on: no room
    hw._dq_d[2] = 0.5  # another joint braking
    hw._holding = True
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hw._hold_cycle()
    assert hw._q_d[0] == band_hi[0] and hw._q_d[6] == band_hi[6] and hw._dq_d[6] == 0.0
    assert hw._q_d[1] == band_lo[1] and hw._dq_d[1] == 0.0
    assert 0.0 < hw._dq_d[2] < 0.5


def test_a_fast_approach_to_a_limit_is_refused_where_it_can_still_stop(make_hw):
    """At 2 rad/s toward q_max (a braking distance of about 0.13 rad at ddq_max, more than the
    1/2a a per-unit-speed bound would give) the stopping check refuses the motion while the
    arm is still about its braking distance away, and the arm stops inside the limits."""
    hw = make_hw()
    drv = Driver(hw, VELOCITY_JOINT_INTERFACE)
    drv.start()
    cmd = np.zeros(7)
    cmd[0] = 2.0
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and the cycle computes no NaN on the way (joints at rest)
        for _ in range(4000):
            out = drv.cycle(cmd)
            if out:
                break
    assert out and isinstance(out[0], StoppingViolation) and out[0].joint == 0
    v = out[0]
    assert v.velocity > 1.9 and v.stop_position > FCI_LIMITS.q_max[0]
    # a position-limit violation of the motion generator, against q_max, braking at ddq_max
    assert v.quantity == "position" and v.flag == fci.FLAG_CMD_POSITION and v.limit == FCI_LIMITS.q_max[0]
    assert v.ddq_max == FCI_LIMITS.ddq_max[0]
    assert f"cannot stop before q_max {FCI_LIMITS.q_max[0]:.6g} rad (braking at ddq_max 15 rad/s^2" in v.message()
    assert v.value < FCI_LIMITS.q_max[0] - 0.1  # refused about a braking distance before the limit
    for _ in range(500):
        drv.cycle(cmd)
        assert hw.robot_state.q[0] <= FCI_LIMITS.q_max[0]


def test_the_desired_acceleration_is_that_of_the_desired_velocity(make_hw):
    """ddq_d in the robot state is the acceleration of the sample being tracked: the change of dq_d
    per millisecond, finite, up to the trapezoid's 10 rad/s^2 (smoothed by the 100 Hz filter)."""
    hw = make_hw()
    drv = Driver(hw)
    base = drv.start()
    s, _ = trapezoid(1.0, 1.5, 10.0)
    prev = None
    peak = 0.0
    for k in range(150):
        hw.read(k * DT, DT)
        rs = hw.robot_state
        assert np.all(np.isfinite(rs.ddq_d))
        if prev is not None:
            np.testing.assert_allclose(rs.ddq_d, (rs.dq_d - prev) / DT, rtol=1e-6, atol=1e-6)
        prev = rs.dq_d.copy()
        peak = max(peak, abs(rs.ddq_d[0]))
        cmd = base.copy()
        cmd[0] += s(k * DT)
        assert drv.finish_cycle(cmd) == []
    assert 5.0 < peak <= 10.0 * (1 + 1e-6)


def test_a_motion_started_beyond_the_hold_band_starts_at_its_edge_at_rest(make_hw):
    """A controller starting a motion restarts the desired state from the measured one, kept inside
    the hold band (HOLD_LIMIT_MARGIN inside the limits, on either side), at rest, with no desired
    acceleration; commanded there, the arm is held without a reflex."""
    hw = make_hw()
    lo, hi = np.array(FCI_LIMITS.q_min), np.array(FCI_LIMITS.q_max)
    band_lo, band_hi = lo + HOLD_LIMIT_MARGIN, hi - HOLD_LIMIT_MARGIN
    q = START_POSE.copy()
    q[0] = hi[0] - 0.5 * HOLD_LIMIT_MARGIN
    q[6] = lo[6] + 0.5 * HOLD_LIMIT_MARGIN
    hw.sim.set_state(q, np.zeros(7))
    drv = Driver(hw)
    drv.start()
    hw.read(0, DT)
    rs = hw.robot_state
    assert np.array_equal(rs.q, q)
    expected = np.clip(q, band_lo, band_hi)
    assert rs.q_d[0] == band_hi[0] and rs.q_d[6] == band_lo[6] and np.array_equal(rs.q_d, expected)
    assert np.all(rs.dq_d == 0.0) and np.all(rs.ddq_d == 0.0)
    for _ in range(100):
        assert drv.cycle(expected) == []


@pytest.mark.parametrize("iface", [POSITION_JOINT_INTERFACE, VELOCITY_JOINT_INTERFACE, EFFORT_JOINT_INTERFACE])
def test_a_controller_that_has_not_commanded_yet_holds_the_arm(make_hw, iface):
    """A controller starting a motion begins from commands reset at the switch (position := the measured
    q, velocity := 0, effort := 0), not from what the one before it left there: the arm stays put and
    nothing is a reflex while the new one writes no command."""
    hw = make_hw()
    first = Driver(hw, iface, name="first")
    base = first.start()
    for k in range(100):  # the first controller moves joint 1 (0.05 rad, 0.5 rad/s or 0.5 Nm)
        cmd = {POSITION_JOINT_INTERFACE: base + np.r_[0.05 * min(k / 99.0, 1.0), np.zeros(6)],
               VELOCITY_JOINT_INTERFACE: np.r_[0.5, np.zeros(6)],
               EFFORT_JOINT_INTERFACE: np.r_[0.5, np.zeros(6)]}[iface]
        assert first.cycle(cmd) == []
    first.stop()
    for _ in range(500):  # braked to rest and held
        hw.read(0, DT)
        assert hw.write(0, DT) == []
        hw.step()
    second = Driver(hw, iface, name="second")
    q0 = second.start()
    for _ in range(300):
        hw.read(0, DT)
        assert hw.write(0, DT) == []  # no command written by the second controller
        hw.step()
    hw.read(0, DT)
    assert not hw.in_reflex
    assert np.max(np.abs(hw.robot_state.q - q0)) < 1e-3 and np.max(np.abs(hw.robot_state.dq)) < 1e-2


def test_19_lost_packets_right_after_an_effort_controller_starts_are_bridged(make_hw):
    """The lost-packet count of torque control starts at 0 with the controller: its first 19 packets
    lost in a row hold the (zero) torque, the 20th lost is the reflex."""
    hw = make_hw()
    first = Driver(hw, EFFORT_JOINT_INTERFACE, name="first")
    first.start()
    for _ in range(5):
        assert _effort_cycle(hw, first, np.zeros(7), lost=True) == []
    first.stop()
    for _ in range(300):
        hw.read(0, DT)
        assert hw.write(0, DT) == []
        hw.step()
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    drv.start()
    for _ in range(19):
        assert _effort_cycle(hw, drv, np.zeros(7), lost=True) == []
    out = _effort_cycle(hw, drv, np.zeros(7), lost=True)
    assert [v.flag for v in out] == ["communication_constraints_violation"]


def test_stopping_a_controller_already_aborted_is_harmless(make_hw):
    """The manager stops a controller that hold_position has already dropped (it was aborted): nothing
    changes, the arm stays held."""
    hw = make_hw()
    drv = Driver(hw)
    drv.start()
    hw.hold_position(drv.info.claimed_resources)
    assert hw.active_mode is None
    drv.stop()
    assert hw.active_mode is None
    for _ in range(100):
        hw.read(0, DT)
        assert hw.write(0, DT) == []
        hw.step()


def test_starting_a_reader_mid_motion_leaves_the_motion_alone(make_hw):
    """Starting a controller that only reads (joint states, robot state) while a position controller moves
    the arm does not restart the motion: the desired state goes on without a step."""
    hw = make_hw()
    pos = Driver(hw, name="pos")
    base = pos.start()
    s, _ = trapezoid(1.0, 0.5, 5.0)
    for k in range(300):
        assert pos.cycle(base - np.r_[s(k * DT), np.zeros(6)]) == []
    hw.read(0, DT)
    q_d = hw.robot_state.q_d[0]
    hw.do_switch([info("reader", JOINT_STATE_INTERFACE), info("state", FRANKA_STATE_INTERFACE, joints=["panda_robot"])],
                 [])
    for k in range(300, 310):
        assert pos.cycle(base - np.r_[s(k * DT), np.zeros(6)]) == []
        assert hw.robot_state.dq_d[0] == pytest.approx(-0.5, abs=0.01)
        assert abs(hw.robot_state.q_d[0] - q_d) <= 0.5 * DT * 1.05
        q_d = hw.robot_state.q_d[0]


def test_a_controller_replacing_another_in_one_switch_starts_from_the_measured_state(make_hw):
    """Stop A and start B (the same interface) in one switch: B's motion starts from the measured state at
    rest, not from A's desired state (here the arm was moved away from it, as a push would: the state
    set in the simulation)."""
    hw = make_hw()
    a = Driver(hw, name="a")
    base = a.start()
    for _ in range(50):
        assert a.cycle(base) == []
    q = base.copy()
    q[0] += 0.01
    hw.sim.set_state(q, np.zeros(7))
    b = Driver(hw, name="b")
    hw.read(0, DT)
    hw.do_switch([b.info], [a.info])
    hw.read(0, DT)
    rs = hw.robot_state
    assert np.array_equal(rs.q_d, q) and np.all(rs.dq_d == 0.0)
    for _ in range(100):  # B holds it there
        assert b.cycle(q) == []
    assert abs(hw.robot_state.q[0] - q[0]) < 1e-4


def test_ending_the_torque_part_of_a_combined_control_restarts_at_the_measured_state(make_hw):
    """Position + effort controllers: the torque moves the arm, the motion generator only its desired state.
    When the effort controller stops, position control goes on from where the arm is, at rest (not from
    the motion generator's sample, 0.1 rad away)."""
    hw = make_hw()
    pos = Driver(hw, name="pos")
    eff = Driver(hw, EFFORT_JOINT_INTERFACE, name="eff")
    hw.read(0, DT)
    hw.do_switch([pos.info, eff.info], [])
    base = hw.robot_state.q.copy()
    cmd = base.copy()
    for k in range(300):
        cmd[0] = base[0] + 0.1 * (1 - math.cos(math.pi * k / 300)) / 2
        for h in eff.handles:
            h.set_command(0.0)
        assert pos.cycle(cmd) == []
    hw.read(0, DT)
    assert hw.robot_state.q_d[0] == pytest.approx(base[0] + 0.1, abs=1e-3)
    hw.do_switch([], [eff.info])
    assert hw.active_mode == "position" and not hw.effort_combined
    hw.read(0, DT)
    rs = hw.robot_state
    assert np.array_equal(rs.q_d, rs.q) and np.all(rs.dq_d == 0.0)
    assert abs(rs.q_d[0] - base[0]) < 1e-5


def test_stopping_a_moving_controller_brakes_from_the_desired_state_it_tracked(make_hw):
    """As a reflex does: the stop's hold continues the desired trajectory (braking at most at ddq_max),
    not the measured state (which lags it without the mass feedforward)."""
    hw = make_hw(mass_feedforward=False)
    drv = Driver(hw)
    base = drv.start()
    _drive_joint1_fast(drv, base)
    q_d, dq_d = hw.robot_state.q_d.copy(), hw.robot_state.dq_d.copy()
    assert dq_d[0] > 1.0 and np.abs(hw.robot_state.q - q_d).max() > 1e-4
    drv.stop()
    assert hw.write(0, DT) == []
    hw.step()
    hw.read(0, DT)
    after_q, after_dq = hw.robot_state.q_d, hw.robot_state.dq_d
    step = np.array(FCI_LIMITS.ddq_max) * DT
    assert np.all(np.abs(after_dq - dq_d) <= step * (1 + 1e-9)) and 0.0 < after_dq[0] < dq_d[0]
    np.testing.assert_allclose(after_q, q_d + after_dq * DT, rtol=0, atol=1e-12)


def test_torque_control_reports_the_measured_state_as_the_desired_one(make_hw):
    """Torque control has no motion generator: the desired state of a cycle is the state measured in it
    (q_d = q, dq_d = dq, ddq_d = 0), read back in the next cycle."""
    hw = make_hw()
    drv = Driver(hw, EFFORT_JOINT_INTERFACE)
    drv.start()
    tau = np.r_[np.zeros(6), 0.02]
    for _ in range(50):
        hw.read(0, DT)
        q, dq = hw.robot_state.q.copy(), hw.robot_state.dq.copy()
        assert drv.finish_cycle(tau) == []
        hw.read(0, DT)
        rs = hw.robot_state
        assert np.array_equal(rs.q_d, q) and np.array_equal(rs.dq_d, dq) and np.all(rs.ddq_d == 0.0)
    assert hw.robot_state.dq[6] > 0.05  # and the torque moved the joint


def test_combined_control_adds_the_torque_to_gravity_and_reports_the_generators_sample(make_hw):
    """Position + effort (libfranka's control(torque, motion generator)): the torque, on top of gravity,
    moves the arm (joint 7 turns the way it pushes); the desired state reported is the motion generator's
    sample (its velocity and acceleration consistent)."""
    hw = make_hw()
    drv = Driver(hw, POSITION_JOINT_INTERFACE, extra=(EFFORT_JOINT_INTERFACE,))
    base = drv.start()
    tau = np.r_[np.zeros(6), 0.02]
    prev = None
    for k in range(150):
        cmd = base.copy()
        cmd[0] = base[0] + 0.1 * (1 - math.cos(math.pi * k / 150)) / 2
        hw.read(k * DT, DT)
        rs = hw.robot_state
        assert np.all(np.isfinite(rs.q_d)) and np.all(np.isfinite(rs.dq_d)) and np.all(np.isfinite(rs.ddq_d))
        if prev is not None:
            np.testing.assert_allclose(rs.ddq_d, (rs.dq_d - prev) / DT, rtol=1e-6, atol=1e-6)
        prev = rs.dq_d.copy()
        assert drv.finish_cycle(cmd, extra_cmds=[tau]) == []
    hw.read(0, DT)
    rs = hw.robot_state
    assert rs.dq_d[0] > 0.0 and rs.q_d[0] > base[0] + 0.05  # the generator's sample
    assert rs.q[6] > base[6] + 0.01 and rs.dq[6] > 0.05  # the torque turned joint 7 forward


def test_all_below_is_strict_or_inclusive_and_false_for_nan():
    from franka_robot_controller_pi.hardware.franka_sim_hw import _all_below

    assert _all_below([0.1, -0.2, 0.0], 0.3)
    assert not _all_below([0.1, -0.3, 0.0], 0.3)  # strict: on the bound is not below, either side
    assert not _all_below([0.3], 0.3)
    assert _all_below([0.1, -0.3, 0.3], 0.3, inclusive=True)
    assert not _all_below([0.1, 0.30000001], 0.3, inclusive=True)
    assert not _all_below([0.1, -0.4], 0.3, inclusive=True)
    for inclusive in (False, True):
        assert not _all_below([0.0, float("nan")], 0.3, inclusive=inclusive)
        assert _all_below([], 0.3, inclusive=inclusive)


def _test_chain(hw):
    """The arm's compiled chain, built from its PyBullet body (what the model has with numba)."""
    from franka_robot_controller_pi.hardware import rigid_body
    from franka_robot_controller_pi.hardware.panda_bullet import GRAVITY

    m = hw.model
    chain = rigid_body.chain_from_bullet(m._p, m._id, m._b.arm, (0.0, 0.0, GRAVITY))
    chain.set_fingers(m._b.finger_q)
    return chain


def test_combined_control_never_takes_the_compiled_tracking_path(make_hw, monkeypatch):
    """The compiled cycle tracks with the joint impedance: position + effort (the torque replaces the
    internal controller) must not take it.  The chain is given here, so that the compiled path is there
    also where the kernels run as Python (FRANKA_PI_JIT=0); position alone does take it."""
    hw = make_hw()
    chain = _test_chain(hw)
    monkeypatch.setattr(FrankaSimHW, "_chain", property(lambda self: chain))
    taken = []
    track = FrankaSimHW._track_compiled
    monkeypatch.setattr(FrankaSimHW, "_track_compiled", lambda self, *a: taken.append(track(self, *a)) or taken[-1])
    drv = Driver(hw, POSITION_JOINT_INTERFACE)
    base = drv.start()
    for _ in range(3):
        assert drv.cycle(base) == []
    assert taken == [True] * 3  # the compiled path is there and taken for motion alone
    drv.stop()
    taken.clear()
    drv = Driver(hw, POSITION_JOINT_INTERFACE, name="combined", extra=(EFFORT_JOINT_INTERFACE,))
    drv.k = 3
    base = drv.start()
    tau = np.r_[np.zeros(6), 0.02]
    for _ in range(5):
        hw.read(drv.k * DT, DT)
        q = hw._q.copy()
        assert drv.finish_cycle(base, extra_cmds=[tau]) == []
        np.testing.assert_allclose(hw._tau_cmd_applied, hw.model.gravity(q) + tau, rtol=0, atol=1e-9)
    assert True not in taken


def test_the_torque_rate_is_checked_with_the_robots_own_period(make_hw):
    """A robot stepped at 2 ms (a sim given to FrankaSimHW): the rate limiter moves the torque by
    dtau_max * 2 ms a cycle, which the rate check, over the same 2 ms, accepts."""
    from franka_robot_controller_pi.hardware.panda_bullet import PandaBullet

    sim = PandaBullet(dt=2e-3)
    hw = FrankaSimHW(SimConfig(), sim=sim)
    try:
        assert hw.dt == 2e-3
        drv = Driver(hw, EFFORT_JOINT_INTERFACE)
        drv.start()
        tau = np.zeros(7)
        tau[1] = 50.0  # far above one cycle's step: limited to just under 1000 Nm/s * 2 ms
        for _ in range(3):
            assert _effort_cycle(hw, drv, tau) == []
        assert hw._tau_cmd_last[1] == pytest.approx(3 * 2e-3 * FCI_LIMITS.dtau_max[1], rel=1e-6)
    finally:
        hw.close()
