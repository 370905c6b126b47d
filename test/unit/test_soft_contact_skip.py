"""SoftContact's far-away skip: steps that cannot reach a soft object skip the tip query, and
nothing the physics sees changes (issue 13's speed work; the contact itself is issue 17's)."""

import math

import numpy as np
import pytest

from franka_robot_controller_pi.hardware import soft_contact
from franka_robot_controller_pi.hardware.franka_sim_hw import FrankaSimHW, load_sim_config
from franka_robot_controller_pi.hardware.scene import parse_scene
from franka_robot_controller_pi.panda.limits import FCI_LIMITS, START_POSE_DEG

MATERIAL = {"youngs_modulus": 5e4, "poisson_ratio": 0.45, "damping": 5.0}


def sphere_scene(*centres, radius=0.05):
    return parse_scene({"objects": [{"name": f"s{k}", "shape": "soft_sphere", "size": [radius], "position": list(c),
                                     "material": MATERIAL} for k, c in enumerate(centres)]})


def counted(sc):
    """Count the tip queries of a SoftContact (the broad phase's link-state call)."""
    calls = [0]
    query = sc._tip_position

    def tip_position():
        calls[0] += 1
        return query()

    sc._tip_position = tip_position
    return calls


def test_the_speed_bound_is_above_what_the_joint_limits_allow():
    # all joints at dq_max, each 1.3 m from the tip: the bound keeps a factor of 2 over that
    assert soft_contact.TIP_SPEED_BOUND >= 2.0 * float(np.sum(FCI_LIMITS.dq_max)) * 1.3 - 0.1


def test_a_falling_arm_hits_the_ball_exactly_as_without_the_skip():
    # the unpowered arm falls through (0.32, -0.01, 0.2) about 0.2 s in, at ~1.5 m/s: the twin that
    # looks every step and the one that skips must see the same contact and move identically
    scene = sphere_scene((0.32, -0.01, 0.20))
    hws = [FrankaSimHW(load_sim_config(), scene=scene) for _ in range(2)]
    try:
        looker, skipper = (hw.soft_contact for hw in hws)
        looker.skip_far = False
        calls = [counted(looker), counted(skipper)]
        q = [np.zeros(7), np.zeros(7)]
        dq = [np.zeros(7), np.zeros(7)]
        forces = []
        for _ in range(400):
            for k, hw in enumerate(hws):
                hw.sim.apply_torques(np.zeros(7))
                hw.sim.step()
                hw.sim.read_into(q[k], dq[k])
            a, b = looker.last, skipper.last
            assert a.depth == b.depth and a.name == b.name
            np.testing.assert_array_equal(a.force, b.force)
            np.testing.assert_array_equal(q[0], q[1])
            np.testing.assert_array_equal(dq[0], dq[1])
            forces.append(float(np.linalg.norm(a.force)))
        assert max(forces) > 1.0, "the arm never touched the ball: the test shows nothing"
        assert calls[0][0] == 400 and calls[1][0] < 400, "the skipping twin looked every step"
    finally:
        for hw in hws:
            hw.close()


def test_far_from_everything_the_tip_is_looked_at_every_max_skip_plus_one_steps():
    scene = sphere_scene((-0.6, 0.0, 0.3))  # ~0.9 m from the start pose's tip
    hw = FrankaSimHW(load_sim_config(), scene=scene)
    try:
        sc = hw.soft_contact
        calls = counted(sc)
        hold = hw.sim.model.gravity(np.radians(START_POSE_DEG))
        steps = 10 * (sc.MAX_SKIP + 1)
        for _ in range(steps):
            hw.sim.apply_torques(hold)
            hw.sim.step()
        assert calls[0] == 10
        # the centre asked for after skipped steps is the tip's now, not the last look's
        np.testing.assert_allclose(sc.last_center, sc.tip_center(), atol=1e-12)
    finally:
        hw.close()


def test_a_teleport_into_a_soft_object_ends_the_skip_at_once():
    q_start = np.radians(START_POSE_DEG)
    q_there = q_start.copy()
    q_there[0] += math.pi / 2  # the tip 0.43 m away, at (0, 0.31, 0.46)
    probe = FrankaSimHW(load_sim_config(), scene=sphere_scene((-0.6, 0.0, 0.3)))
    try:
        probe.sim.set_state(q_there)
        there = probe.soft_contact.tip_center()
    finally:
        probe.close()
    hw = FrankaSimHW(load_sim_config(), scene=sphere_scene(there + np.array([0.0, 0.0, 0.05])))
    try:
        sc = hw.soft_contact
        hold = hw.sim.model.gravity(q_start)
        hw.sim.apply_torques(hold)
        hw.sim.step()
        assert sc._skip > 0, "no skip pending: the test shows nothing"
        hw.sim.set_state(q_there)
        hw.sim.apply_torques(hw.sim.model.gravity(q_there))
        hw.sim.step()
        assert sc.last.name == "s0" and sc.last.depth == pytest.approx(0.02, abs=2e-3)
        assert np.linalg.norm(sc.last.force) > 0.0
    finally:
        hw.close()


@pytest.mark.parametrize("distance", [0.12, 0.2, 0.35, 0.6])
def test_the_skip_is_the_most_steps_the_tip_cannot_cross_the_gap_in(distance):
    start_tip = np.array([0.307, 0.0, 0.457])  # the start pose's tip (checked below)
    centre = start_tip + np.array([0.0, -distance, 0.0])
    hw = FrankaSimHW(load_sim_config(), scene=sphere_scene(centre))
    try:
        sc = hw.soft_contact
        np.testing.assert_allclose(sc.tip_center(), start_tip, atol=2e-3)
        hw.sim.apply_torques(hw.sim.model.gravity(np.radians(START_POSE_DEG)))
        hw.sim.step()
        gap = float(np.linalg.norm(np.array(sc._center) - centre)) - (0.05 + sc.tip_radius)
        travel = soft_contact.TIP_SPEED_BOUND * hw.sim.dt
        assert sc._skip == max(0, min(sc.MAX_SKIP, math.floor(gap / travel) - 1))
        # safe: the tip at the bound speed is still outside after the skipped steps and the next
        assert (sc._skip + 1) * travel <= gap
    finally:
        hw.close()


def test_the_visual_bodies_show_where_the_objects_and_the_tip_are_and_touch_nothing():
    centre = (0.307, -0.3, 0.457)
    hw = FrankaSimHW(load_sim_config(), scene=sphere_scene(centre))
    try:
        sc, c = hw.soft_contact, hw.sim.client
        body = sc.bodies["s0"]
        np.testing.assert_allclose(c.getBasePositionAndOrientation(body)[0], centre, atol=1e-9)
        assert c.getVisualShapeData(body) and c.getVisualShapeData(sc._tip_visual)
        hold = hw.sim.model.gravity(np.radians(START_POSE_DEG))
        for _ in range(3 * sc.VISUAL_EVERY):
            hw.sim.apply_torques(hold)
            hw.sim.step()
        tip = np.array(c.getBasePositionAndOrientation(sc._tip_visual)[0])
        assert np.linalg.norm(tip - sc.tip_center()) < 1e-3  # it follows the tip (every few steps)
        for b in (body, sc._tip_visual):
            assert c.getContactPoints(bodyA=b) == ()
    finally:
        hw.close()
