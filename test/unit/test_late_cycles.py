"""Strict real time: late cycles during a slow motion (the flood benchmark's finding).

The node measures each cycle's period; a cycle k ms late is k lost command packets, which the
robot extrapolates (constant acceleration, as the FCI does) before the late command arrives.
For the command the robot sees to stay the slow motion the controller plans, the controller
must advance by exactly the time the robot advanced: (lost + 1) ms, like libfranka's
franka::Duration.  Before the fix the trapezoid advanced by the measured period clamped to
10 ms: after a burst of 10-19 lost packets its command lay *behind* the extrapolated one, a
step backwards that the rate limiter chased with full jerk; the next burst extrapolated that
chase's acceleration for up to 19 ms, and within seconds a 0.005 rad/s motion was commanded at
-2.18 rad/s (joint_motion_generator_velocity_limits_violation)."""

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from franka_robot_controller_pi.evaluation.bench import build
from franka_robot_controller_pi.hardware import fci
from franka_robot_controller_pi.hardware.franka_sim_hw import FrankaSimHW, load_sim_config
from franka_robot_controller_pi.robot.sim_node import FrankaControlLoop, NodeConfig, missed_cycles

TOPIC = "/franka_robot/teleop_cmd"
TRAP, JERK = "joint_position_controller_pi", "joint_position_jerk_limited_controller_pi"
SPEED = 0.005  # rad/s, the flood benchmark's motion
STRICT = NodeConfig(realtime="strict")


def _burst(rng, max_burst: int) -> int:
    """Lost packets of one late cycle, shaped like the flood benchmark's (about 2 lost per late
    cycle, a long tail): mostly short, one in four uniform over 1..max_burst."""
    if rng.random() < 0.25:
        return int(rng.integers(1, max_burst + 1))
    return min(int(rng.geometric(0.5)), max_burst)


def _late_cycles(controller: str, seed: int, max_burst: int, seconds: float, late_probability: float = 0.07):
    """Drive the loop as the strict real-time node does: measured periods with sub-millisecond
    jitter, and with ``late_probability`` (the flood's 7 %) a cycle 1..``max_burst`` ms late.  After a reflex
    (only communication_constraints_violation is acceptable) let the arm come to rest, recover
    and restart the motion.  Returns (reflex messages, largest |commanded velocity| of joint 1,
    robot seconds stepped)."""
    rng = np.random.default_rng(seed)
    hw = FrankaSimHW(load_sim_config())
    try:
        cm, nh = build(hw, [controller], [controller])
        loop = FrankaControlLoop(hw, cm)
        t = 0.0

        def nominal(n):
            nonlocal t
            for _ in range(n):
                t += fci.DT
                loop.cycle(t, fci.DT)

        def start_motion():
            nh.publish(TOPIC, JointState(name=["panda_joint1"], position=[1.2], velocity=[SPEED]))
            nominal(200)  # through the acceleration phase: cruising from here on

        nominal(5)
        start_motion()
        reflexes, worst, stepped = [], 0.0, 0.0
        while stepped < seconds:
            late = _burst(rng, max_burst) if rng.random() < late_probability else 0
            period = (late + 1) * fci.DT + rng.uniform(-0.45, 0.45) * fci.DT
            missed = missed_cycles(STRICT, period)
            t += period
            stepped += (missed + 1) * fci.DT
            before = loop.reflex_count
            loop.cycle(t, period, missed)
            worst = max(worst, abs(float(hw.robot_state.dq_d[0])))
            if loop.reflex_count != before:
                reflexes.append("; ".join(v.message() for v in hw.last_violations))
                nominal(500)  # the reflex brakes the arm to rest
                assert not hw.is_moving()
                hw.clear_errors()
                assert cm.switch_controller([controller], [], 2, True, 2.0).ok
                start_motion()
        return reflexes, worst, stepped
    finally:
        hw.close()


@pytest.mark.parametrize("controller", [TRAP, JERK])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_bursts_below_the_loss_limit_never_distort_a_slow_motion(controller, seed):
    """Bursts of 1-19 lost packets (the robot tolerates 19 in a row): no reflex, and the
    commanded velocity stays the motion's 0.005 rad/s (within 0.005 for the low-pass filter
    and limiter settling after a burst)."""
    reflexes, worst, _ = _late_cycles(controller, seed, fci.MAX_CONSECUTIVE_LOST - 1, 12.0)
    assert reflexes == []
    assert worst <= 2 * SPEED, f"a {SPEED} rad/s motion was commanded at {worst:.4g} rad/s"


@pytest.mark.parametrize("seed", [4, 5])
def test_bursts_up_to_60_lost_packets_only_ever_end_in_a_communication_reflex(seed):
    """As the flood benchmark's late cycles (up to ~60 ms): a burst of 20 or more is a
    communication_constraints_violation, nothing else, and the motion is never commanded
    faster than it was planned."""
    reflexes, worst, _ = _late_cycles(TRAP, seed, 60, 12.0)
    assert reflexes, "no burst of 20 lost packets: the test did not test the reflex"
    assert all("communication_constraints_violation" in r and ";" not in r for r in reflexes), reflexes
    assert worst <= 2 * SPEED, f"a {SPEED} rad/s motion was commanded at {worst:.4g} rad/s"
