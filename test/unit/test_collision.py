"""collision: thresholds (setCollisionBehavior), contact and collision flags, the reflex flags."""

import numpy as np
import pytest

from franka_robot_controller_pi.hardware.collision import (
    DEFAULT_FORCE_THRESHOLDS,
    DEFAULT_TORQUE_THRESHOLDS,
    CollisionBehavior,
    CollisionDetector,
)


def test_defaults_are_franka_control_node_yaml():
    b = CollisionBehavior()
    for name, value in b.as_dict().items():
        expected = DEFAULT_TORQUE_THRESHOLDS if "torque" in name else DEFAULT_FORCE_THRESHOLDS
        assert value == list(expected), name
    assert DEFAULT_TORQUE_THRESHOLDS == (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0)
    assert DEFAULT_FORCE_THRESHOLDS == (20.0, 20.0, 20.0, 25.0, 25.0, 25.0)


def test_from_nominal_uses_the_values_for_both_phases():
    b = CollisionBehavior.from_nominal([1] * 7, [2] * 7, [3] * 6, [4] * 6)
    assert b.lower_torque_thresholds_acceleration.tolist() == [1] * 7
    assert b.upper_torque_thresholds_nominal.tolist() == [2] * 7
    assert b.lower_force_thresholds_acceleration.tolist() == [3] * 6
    assert b.upper_force_thresholds_nominal.tolist() == [4] * 6


@pytest.mark.parametrize("kw, match", [
    ({"lower_torque_thresholds_nominal": [30.0] * 7}, r"lower_torque_thresholds_nominal\[0\] = 30 exceeds upper"),
    ({"upper_force_thresholds_acceleration": [20.0] * 5}, "must have 6 elements"),
    ({"lower_torque_thresholds_acceleration": [1.0] * 6 + [float("nan")]}, r"\[6\] is nan"),
    ({"lower_force_thresholds_nominal": [-1.0] * 6}, "must be >= 0"),
    ({"upper_torque_thresholds_nominal": "high"}, "must be 7 numbers"),
])
def test_bad_thresholds_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        CollisionBehavior(**kw)


def test_thresholds_are_read_only():
    b = CollisionBehavior()
    with pytest.raises(ValueError):
        b.upper_torque_thresholds_nominal[0] = 100.0


def behavior(lo_t=5.0, hi_t=10.0, lo_f=5.0, hi_f=10.0, acc_scale=2.0):
    return CollisionBehavior(
        [lo_t * acc_scale] * 7, [hi_t * acc_scale] * 7, [lo_t] * 7, [hi_t] * 7,
        [lo_f * acc_scale] * 6, [hi_f * acc_scale] * 6, [lo_f] * 6, [hi_f] * 6)


def test_contact_between_lower_and_upper_no_collision():
    d = CollisionDetector(behavior())
    tau = np.zeros(7)
    tau[3] = -7.0
    assert d.update_joint(tau, accelerating=False, in_motion=True) == []
    assert d.joint_contact.tolist() == [0, 0, 0, 1, 0, 0, 0]
    assert not d.joint_collision.any()
    d.update_joint(np.zeros(7), False, True)  # contact gone: flag back to 0
    assert not d.joint_contact.any()


def test_collision_above_upper_in_motion_is_latched_and_flagged():
    d = CollisionDetector(behavior())
    w = np.zeros(6)
    w[2] = 12.0
    found = d.update_cartesian(w, accelerating=False, in_motion=True)
    assert [(c.kind, c.name, c.flag) for c in found] == [("cartesian", "z", "cartesian_reflex")]
    assert "external force along z 12 N exceeds the collision threshold 10 N" in found[0].message()
    d.update_cartesian(np.zeros(6), False, True)
    assert d.cartesian_collision.tolist() == [0, 0, 1, 0, 0, 0]  # latched
    assert not d.cartesian_contact.any()
    d.reset()
    assert not d.cartesian_collision.any()


def test_joint_collision_flag_is_joint_reflex():
    d = CollisionDetector(behavior())
    tau = np.zeros(7)
    tau[0] = 11.0
    found = d.update_joint(tau, False, True)
    assert [(c.name, c.flag) for c in found] == [("panda_joint1", "joint_reflex")]
    assert "panda_joint1: external torque 11 Nm" in found[0].message()
    assert d.joint_collision[0] == 1.0


def test_no_collision_without_motion():
    d = CollisionDetector(behavior())
    tau = np.full(7, 50.0)
    assert d.update_joint(tau, False, in_motion=False) == []
    assert d.joint_contact.all() and not d.joint_collision.any()


def test_acceleration_phase_uses_its_thresholds():
    d = CollisionDetector(behavior(acc_scale=2.0))  # acceleration: lower 10, upper 20
    tau = np.zeros(7)
    tau[2] = 15.0
    assert d.update_joint(tau, accelerating=True, in_motion=True) == []  # contact only
    assert d.joint_contact[2] == 1.0
    found = d.update_joint(tau, accelerating=False, in_motion=True)  # nominal upper 10
    assert [c.phase for c in found] == ["nominal"]


def test_clear_contacts():
    d = CollisionDetector(behavior())
    d.update_joint(np.full(7, 6.0), False, False)
    d.update_cartesian(np.full(6, 6.0), False, False)
    assert d.joint_contact.all() and d.cartesian_contact.all()
    d.clear_contacts()
    assert not d.joint_contact.any() and not d.cartesian_contact.any()


def test_set_behavior_type_checked():
    d = CollisionDetector()
    with pytest.raises(TypeError):
        d.set_behavior({"upper": 1})


# ---------------------------------------------------------------------------------------------
# Mutation survivors of 2026-12-25 (docs/MUTATION.md, collision): each test below fails on the
# bug it names.
# ---------------------------------------------------------------------------------------------


def test_bad_threshold_messages_name_the_field_word_for_word():
    with pytest.raises(ValueError, match=r"^upper_force_thresholds_nominal must have 6 elements, got shape \(5,\)$"):
        CollisionBehavior(upper_force_thresholds_nominal=[30.0] * 5)
    with pytest.raises(ValueError, match=r"^lower_torque_thresholds_nominal must be 7 numbers, got \['a', 'a'"):
        CollisionBehavior(lower_torque_thresholds_nominal=["a"] * 7)


def test_thresholds_of_zero_and_below_one_are_valid():
    b = CollisionBehavior.from_nominal([0.0] * 7, [0.5] * 7, [0.0] * 6, [0.25] * 6)
    assert b.lower_torque_thresholds_nominal.tolist() == [0.0] * 7
    assert b.upper_force_thresholds_acceleration.tolist() == [0.25] * 6


def test_a_detector_without_behavior_uses_the_defaults():
    d = CollisionDetector()
    tau = np.zeros(7)
    tau[0] = 19.0  # below the default 20 Nm of joint 1
    assert d.update_joint(tau, accelerating=False, in_motion=True) == []
    tau[0] = 21.0
    (c,) = d.update_joint(tau, accelerating=False, in_motion=True)
    assert c.threshold == 20.0


def test_exactly_the_upper_threshold_is_contact_not_collision():
    d = CollisionDetector(behavior())
    tau = np.zeros(7)
    tau[2] = 10.0  # the nominal upper threshold, not beyond it
    assert d.update_joint(tau, accelerating=False, in_motion=True) == []
    assert d.joint_contact[2] == 1.0 and d.joint_collision[2] == 0.0
    w = np.zeros(6)
    w[5] = -10.0
    assert d.update_cartesian(w, accelerating=False, in_motion=True) == []
    assert d.cartesian_contact[5] == 1.0 and d.cartesian_collision[5] == 0.0


def test_cartesian_collisions_in_both_phases_and_their_messages():
    d = CollisionDetector(behavior())  # nominal upper 10, acceleration upper 20
    w = np.zeros(6)
    w[1], w[4] = 15.0, -12.0
    assert d.update_cartesian(w, accelerating=True, in_motion=True) == []  # below 20: contact only
    force, torque = d.update_cartesian(w, accelerating=False, in_motion=True)
    assert (force.kind, force.index, force.name, force.phase) == ("cartesian", 1, "y", "nominal")
    assert force.message() == ("external force along y 15 N exceeds the collision threshold 10 N (nominal phase) "
                               "(cartesian_reflex)")
    assert torque.message() == ("external torque along P -12 Nm exceeds the collision threshold 10 Nm (nominal "
                                "phase) (cartesian_reflex)")
    w[1] = 25.0
    (c,) = d.update_cartesian(w, accelerating=True, in_motion=True)
    assert c.phase == "acceleration" and c.threshold == 20.0 and "(acceleration phase)" in c.message()
    tau = np.zeros(7)
    tau[6] = 25.0
    (j,) = d.update_joint(tau, accelerating=True, in_motion=True)
    assert j.phase == "acceleration" and j.message().startswith("panda_joint7: external torque 25 Nm exceeds")


def test_no_cartesian_collision_without_motion():
    d = CollisionDetector(behavior())
    w = np.full(6, 50.0)
    assert d.update_cartesian(w, accelerating=False, in_motion=False) == []
    assert d.cartesian_contact.tolist() == [1.0] * 6 and d.cartesian_collision.tolist() == [0.0] * 6


def test_clear_contacts_after_a_joint_contact_alone():
    d = CollisionDetector(behavior())
    tau = np.zeros(7)
    tau[1] = 7.0
    d.update_joint(tau, accelerating=False, in_motion=True)
    assert d.joint_contact[1] == 1.0
    d.clear_contacts()
    assert d.joint_contact.tolist() == [0.0] * 7


def test_reset_clears_the_latched_collisions_to_zero():
    d = CollisionDetector(behavior())
    tau = np.zeros(7)
    tau[4] = 30.0
    w = np.zeros(6)
    w[0] = 30.0
    assert d.update_joint(tau, False, True) and d.update_cartesian(w, False, True)
    d.reset()
    assert d.joint_collision.tolist() == [0.0] * 7 and d.cartesian_collision.tolist() == [0.0] * 6


def test_set_behavior_takes_effect_and_refuses_others_by_name():
    d = CollisionDetector(behavior())
    d.set_behavior(CollisionBehavior.from_nominal([1.0] * 7, [2.0] * 7, [1.0] * 6, [2.0] * 6))
    tau = np.zeros(7)
    tau[0] = 3.0
    (c,) = d.update_joint(tau, accelerating=False, in_motion=True)
    assert c.threshold == 2.0
    with pytest.raises(TypeError, match=r"^need a CollisionBehavior, got dict$"):
        d.set_behavior({})


def test_thresholds_given_as_text_are_refused_even_inside_a_list():
    with pytest.raises(ValueError, match=r"^upper_torque_thresholds_nominal must be 7 numbers, got \['20', "):
        CollisionBehavior(upper_torque_thresholds_nominal=["20"] * 7)


def test_the_first_torque_axis_is_named_a_torque_and_only_axes_beyond_the_threshold_collide():
    d = CollisionDetector(behavior())
    w = np.zeros(6)
    w[3], w[2] = 12.0, 10.0  # R beyond the nominal 10; z exactly on it
    (c,) = d.update_cartesian(w, accelerating=False, in_motion=True)
    assert c.name == "R"
    assert c.message().startswith("external torque along R 12 Nm exceeds the collision threshold 10 Nm")
    assert d.cartesian_collision.tolist() == [0, 0, 0, 1, 0, 0]
    tau = np.zeros(7)
    tau[0], tau[1] = 10.0, 11.0
    (j,) = d.update_joint(tau, accelerating=False, in_motion=True)
    assert j.index == 1 and d.joint_collision.tolist() == [0, 1, 0, 0, 0, 0, 0]


def test_thresholds_that_are_not_numbers_are_named():
    with pytest.raises(ValueError, match=r"^lower_force_thresholds_acceleration must be 6 numbers, got \[\{\}"):
        CollisionBehavior(lower_force_thresholds_acceleration=[{}] * 6)
