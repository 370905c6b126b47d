"""Unit tests of fci_cartesian.py: libfranka's Cartesian filter, rate limiter and checks (pure numpy)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from franka_robot_controller_pi.hardware import fci
from franka_robot_controller_pi.hardware import fci_cartesian as fc
from franka_robot_controller_pi.panda.kinematics import rotation_log

LIM = fc.PANDA_CARTESIAN_LIMITS
EFF = LIM.effective()
DT = fci.DT


def random_pose(rng):
    T = np.eye(4)
    T[:3, :3] = fc.rotation_exp(rng.normal(size=3))
    T[:3, 3] = rng.normal(size=3) * 0.3
    return T


def test_panda_limits_and_libfranka_margins():
    assert LIM.translation == (2.0, 13.0, 6500.0)
    assert LIM.rotation == (2.5, 25.0, 12500.0)
    assert LIM.elbow == (2.175, 10.0, 5000.0)
    v, a, j = EFF.translation
    assert a == pytest.approx(13.0 - 1e-3) and j == pytest.approx(6500.0 - 1e-3)
    assert v == pytest.approx(2.0 - 1e-3 - 3 * 1e-3 * (13.0 - 1e-3))


def test_rotation_exp_and_log_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(50):
        w = rng.normal(size=3)
        w *= rng.uniform(0, 3.0) / np.linalg.norm(w)
        R = fc.rotation_exp(w)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(rotation_log(R), w, atol=1e-9)
    np.testing.assert_allclose(fc.rotation_exp([0, 0, 0]), np.eye(3))


def test_pose_error_and_twist():
    rng = np.random.default_rng(2)
    T = random_pose(rng)
    w = np.array([0.01, -0.02, 0.005])
    T2 = T.copy()
    T2[:3, :3] = fc.rotation_exp(w) @ T[:3, :3]
    T2[:3, 3] += [0.001, 0.0, -0.002]
    np.testing.assert_allclose(fc.pose_error(T2, T), [0.001, 0, -0.002, *w], atol=1e-12)
    np.testing.assert_allclose(fc.integrate_pose(T, fc.pose_twist(T2, T, DT), DT), T2, atol=1e-12)


def test_lowpass_pose_translation_first_order_rotation_slerp():
    rng = np.random.default_rng(3)
    T0 = random_pose(rng)
    T1 = T0.copy()
    T1[:3, 3] += [0.1, 0.0, 0.0]
    w = np.array([0.0, 0.3, 0.0])
    T1[:3, :3] = fc.rotation_exp(w) @ T0[:3, :3]
    k = fci.filter_gain(DT, 100.0)
    out = fc.lowpass_pose(T1, T0, k)
    np.testing.assert_allclose(out[:3, 3], T0[:3, 3] + [0.1 * k, 0, 0], atol=1e-12)
    np.testing.assert_allclose(fc.pose_error(out, T0)[3:], k * w, atol=1e-12)
    np.testing.assert_allclose(fc.lowpass_pose(T1, T0, 1.0), T1)


def derivatives(vs):
    v = np.array(vs)
    a = np.diff(v, axis=0) / DT
    j = np.diff(a, axis=0) / DT
    return v, a, j


def norms(x, part):
    sl = slice(0, 3) if part == "translation" else slice(3, 6)
    return np.linalg.norm(x[:, sl], axis=1)


def limited_sequence(seed, scale, inside):
    rng = np.random.default_rng(seed)
    v, a = np.zeros(6), np.zeros(6)
    out = [v]
    for k in range(300):
        if k % 40 == 0:
            target = rng.normal(size=6) * scale
            if inside:  # on the velocity spheres' inside
                target[:3] *= 0.95 * EFF.translation[0] * min(1.0, 1.0 / np.linalg.norm(target[:3]))
                target[3:] *= 0.95 * EFF.rotation[0] * min(1.0, 1.0 / np.linalg.norm(target[3:]))
        v_new = fc.limit_rate_cartesian_velocity(target, v, a, EFF)
        a = (v_new - v) / DT
        v = v_new
        out.append(v)
    return derivatives(out)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10000), scale=st.floats(0.1, 10.0))
def test_limited_twist_velocity_and_acceleration_stay_inside_the_effective_limits(seed, scale):
    vv, aa, _ = limited_sequence(seed, scale, inside=False)
    for part, lim in (("translation", EFF.translation), ("rotation", EFF.rotation)):
        assert norms(vv, part).max() <= lim[0] + 1e-9
        assert norms(aa, part).max() <= lim[1] + 1e-6


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10000), scale=st.floats(0.1, 10.0))
def test_limited_twist_towards_targets_inside_the_sphere_keeps_the_jerk_limit(seed, scale):
    # libfranka's vector scheme clips the jerk by its norm before it shortens the acceleration to
    # what the velocity sphere allows; towards targets outside the sphere that shortening may
    # itself exceed the jerk limit (the robot's check then reports it), inside it does not.
    vv, aa, jj = limited_sequence(seed, scale, inside=True)
    for part, lim in (("translation", EFF.translation), ("rotation", EFF.rotation)):
        assert norms(vv, part).max() <= lim[0] + 1e-9
        assert norms(aa, part).max() <= lim[1] + 1e-6
        assert norms(jj, part).max() <= lim[2] + 1e-3


def test_twist_inside_the_limits_is_reached_unchanged():
    v, a = np.zeros(6), np.zeros(6)
    target = np.array([0.1, 0.0, -0.1, 0.0, 0.2, 0.0])
    for _ in range(500):
        v_new = fc.limit_rate_cartesian_velocity(target, v, a, EFF)
        a = (v_new - v) / DT
        v = v_new
    np.testing.assert_allclose(v, target, atol=1e-9)


def test_twist_over_the_limit_is_held_at_the_velocity_sphere():
    v, a = np.zeros(6), np.zeros(6)
    target = np.array([5.0, 0.0, 0.0, 0.0, 0.0, 9.0])
    for _ in range(2000):
        v_new = fc.limit_rate_cartesian_velocity(target, v, a, EFF)
        a = (v_new - v) / DT
        v = v_new
    assert np.linalg.norm(v[:3]) == pytest.approx(EFF.translation[0], abs=1e-6)
    assert np.linalg.norm(v[3:]) == pytest.approx(EFF.rotation[0], abs=1e-6)


def test_pose_limiter_scales_rotation_and_integrates():
    T_far = np.eye(4)
    T_far[:3, :3] = fc.rotation_exp([0.0, 0.0, 3.0])
    v, a = np.zeros(6), np.zeros(6)
    T = np.eye(4)
    top = 0.0
    for _ in range(5000):
        T_new, v_new = fc.limit_rate_cartesian_pose(T_far, T, v, a, EFF)
        np.testing.assert_allclose(T_new, fc.integrate_pose(T, v_new, DT), atol=1e-15)
        a = (v_new - v) / DT
        v, T = v_new, T_new
        top = max(top, np.linalg.norm(v[3:]))
        assert np.linalg.norm(v[3:]) <= 0.99 * EFF.rotation[0] + 1e-9
    assert top == pytest.approx(0.99 * EFF.rotation[0])  # the pose interface's 0.99 factor
    np.testing.assert_allclose(T, T_far, atol=1e-3)  # arrived (a step: libfranka plans no stop)


def test_check_cartesian_command_flags():
    z = np.zeros(6)
    assert fc.check_cartesian_command(z, z, z, LIM) == []
    v = np.array([2.1, 0, 0, 0, 0, 0])
    assert [x.flag for x in fc.check_cartesian_command(v, z, z, LIM)] == [fc.FLAG_VELOCITY]
    a = np.array([0, 0, 0, 0, 26.0, 0])
    out = fc.check_cartesian_command(z, a, z, LIM)
    assert [(x.part, x.flag) for x in out] == [("rotation", fc.FLAG_ACCELERATION)]
    assert "commanded rotational acceleration 26 rad/s^2 exceeds limit 25 rad/s^2" in out[0].message()
    j = np.array([0, 7000.0, 0, 0, 0, 0])
    assert [x.flag for x in fc.check_cartesian_command(z, z, j, LIM)] == [fc.FLAG_JERK]
    nan = np.array([math.nan, 0, 0, 0, 0, 0])
    assert {x.flag for x in fc.check_cartesian_command(nan, z, z, LIM)} == {fc.FLAG_VELOCITY}


def test_check_frame():
    assert fc.check_frame(np.eye(4)) == []
    bad = np.eye(4)
    bad[3, 0] = 1.0
    assert "last row" in fc.check_frame(bad)[0].message()
    assert "orthonormal" in fc.check_frame(np.diag([1.0, 2.0, 1.0, 1.0]))[0].message()
    assert "not finite" in fc.check_frame(np.full((4, 4), np.inf))[0].message()
    assert fc.check_frame(np.diag([1.0, 1.0, -1.0, 1.0]))[0].flag == fc.FLAG_INVALID_FRAME


def processor(**kw):
    p = fc.CartesianCommandProcessor(**kw)
    T = np.eye(4)
    T[:3, 3] = [0.3, 0.0, 0.5]
    p.reset(T, (0.0, -1.0))
    return p, T


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10000))
def test_rate_limited_processor_never_violates(seed):
    rng = np.random.default_rng(seed)
    p, T = processor()
    for k in range(200):
        if k % 25 == 0:
            target = T.copy()
            target[:3, 3] += rng.normal(size=3) * 0.2
            target[:3, :3] = fc.rotation_exp(rng.normal(size=3) * 0.5) @ T[:3, :3]
        p.process_pose(target)
        assert p.last_violations == [], p.last_violations[0].message()


def test_unlimited_step_violates_and_is_not_committed():
    p, T = processor(rate_limiting=False)
    p.process_velocity([0.5, 0, 0, 0, 0, 0])
    assert {v.flag for v in p.last_violations} >= {fc.FLAG_ACCELERATION}
    np.testing.assert_array_equal(p.pose, T)
    np.testing.assert_array_equal(p.twist, 0.0)


def test_start_pose_must_be_reachable_in_one_cycle():
    p, T = processor(rate_limiting=False, cutoff_frequency=1000.0)
    far = T.copy()
    far[0, 3] += 0.01
    p.process_pose(far)
    assert [v.flag for v in p.last_violations] == [fc.FLAG_START_POSE]
    assert "first commanded pose is 10 mm" in p.last_violations[0].message()
    p.process_pose(T)  # the start pose itself is fine
    assert p.last_violations == []


def test_velocity_processor_integrates_the_pose():
    p, T = processor(cutoff_frequency=1000.0)
    for _ in range(1000):
        p.process_velocity([0.05, 0, 0, 0, 0, 0])
    assert p.last_violations == []
    np.testing.assert_allclose(p.twist, [0.05, 0, 0, 0, 0, 0], atol=1e-9)
    assert p.pose[0, 3] - T[0, 3] == pytest.approx(0.05 * 1.0, abs=2e-3)  # less the ramp-up


def test_extrapolation_and_communication_violation():
    p, T = processor(cutoff_frequency=1000.0)
    for _ in range(300):
        p.process_velocity([0.05, 0, 0, 0, 0, 0])
    x0 = p.pose[0, 3]
    for _ in range(fci.MAX_CONSECUTIVE_LOST - 1):
        p.extrapolate()
        assert p.last_violations == []
    assert p.pose[0, 3] > x0
    p.extrapolate()
    assert [v.flag for v in p.last_violations] == [fci.FLAG_COMMUNICATION]


def test_elbow_processing():
    p, T = processor(cutoff_frequency=1000.0)
    for k in range(1200):
        e = 0.3 * (1.0 - math.cos(math.pi * min(1.0, k * DT))) / 2.0
        p.process_pose(T, (e, -1.0))
        assert p.last_violations == []
    assert p.elbow[0] == pytest.approx(0.3, abs=1e-9) and p.elbow[1] == -1.0
    assert abs(p.delbow[0]) < 1e-6
    for _ in range(300):  # a step of the elbow is rate limited (it overshoots: no stop is planned)
        p.process_pose(T, (0.5, -1.0))
        assert p.last_violations == []
        assert abs(p.delbow[0]) <= EFF.elbow[0] + 1e-9
    p.process_pose(T, (0.3, 1.0))
    assert [v.flag for v in p.last_violations] == [fc.FLAG_ELBOW_SIGN]
    q, _ = processor(rate_limiting=False)
    q.process_pose(_, (0.0, 1.0))
    assert [v.flag for v in q.last_violations] == [fc.FLAG_START_ELBOW]
    r, T = processor(rate_limiting=False, cutoff_frequency=1000.0)
    r.process_pose(T, (0.5, -1.0))  # a jump of the elbow
    assert {v.flag for v in r.last_violations} == {fc.FLAG_ELBOW_LIMIT}
    r.process_pose(T, (math.nan, -1.0))
    assert "not 2 finite values" in r.last_violations[0].message()


def test_pose_command_as_16_column_major_values():
    p, T = processor(cutoff_frequency=1000.0)
    p.process_pose(T.flatten(order="F"))
    assert p.last_violations == []
    np.testing.assert_allclose(p.pose, T, atol=1e-12)


@pytest.mark.parametrize("seed", [424, 880, 1629])
def test_rate_limiter_never_turns_the_acceleration_into_a_jerk_over_the_limit(seed):
    """The seeds of the property test above that once failed: clamping the acceleration's norm (to
    its limit or the braking bound) turned it as well, and the jerk that implied reached 13541 >
    12500 rad/s^3 (cartesian_motion_generator_acceleration_discontinuity) with rate limiting on."""
    test_rate_limited_processor_never_violates.hypothesis.inner_test(seed)


# ---------------------------------------------------------------------------------------------
# Mutation survivors of 2026-12-25 (docs/MUTATION.md, fci_cartesian): the elbow's processing
# ---------------------------------------------------------------------------------------------


def _elbow_run(step, start=0.0, **kw):
    """One pose cycle (the pose held) commanding the elbow ``step`` from ``start`` at rest."""
    p = fc.CartesianCommandProcessor(**kw)
    T = np.eye(4)
    T[:3, 3] = [0.3, 0.0, 0.5]
    p.reset(T, (start, -1.0))
    p.process_pose(T, (start + step, -1.0))
    return p


def _quantities(p):
    return [(v.part, v.quantity, v.value, v.limit, v.flag) for v in p.last_violations]


@pytest.mark.parametrize("step, expected", [
    (8e-6, [("jerk", 8000.0)]),                                   # v 8e-3, a 8: only the jerk
    (5e-5, [("acceleration", 50.0), ("jerk", 50000.0)]),          # v 0.05
    (5e-3, [("velocity", 5.0), ("acceleration", 5000.0), ("jerk", 5e6)]),
    (-5e-3, [("velocity", 5.0), ("acceleration", 5000.0), ("jerk", 5e6)]),
])
def test_elbow_steps_report_each_violated_derivative_with_its_value_and_limit(step, expected):
    p = _elbow_run(step, rate_limiting=False, cutoff_frequency=1000.0)
    limits = dict(zip(("velocity", "acceleration", "jerk"), LIM.elbow))
    got = _quantities(p)
    assert [(q, pytest.approx(v, rel=1e-6)) for _, q, v, _, _ in got] == expected
    assert all(part == "elbow" and flag == fc.FLAG_ELBOW_LIMIT and lim == limits[q] for part, q, _, lim, flag in got)
    assert p.elbow[0] == 0.0 and p.delbow[0] == 0.0  # not committed
    if step == 8e-6:
        assert p.last_violations[0].message() == (
            f"commanded elbow jerk 8000 rad/s^3 exceeds limit {LIM.elbow[2]:.6g} rad/s^3 ({fc.FLAG_ELBOW_LIMIT})")


def test_an_elbow_step_within_every_limit_is_committed_with_its_derivatives():
    p = _elbow_run(4e-6, rate_limiting=False, cutoff_frequency=1000.0)  # v 4e-3, a 4, jerk 4000
    assert p.last_violations == []
    assert p.elbow[0] == 4e-6 and p.elbow[1] == -1.0
    assert p.delbow[0] == pytest.approx(4e-3, rel=1e-9) and p.ddelbow[0] == pytest.approx(4.0, rel=1e-9)


@pytest.mark.parametrize("start, step, bound", [(2.8973 - 2e-6, 4e-6, 2.8973), (-2.8973 + 2e-6, -4e-6, -2.8973)])
def test_an_elbow_beyond_joint_3s_range_is_refused_naming_the_bound(start, step, bound):
    p = _elbow_run(step, start=start, rate_limiting=False, cutoff_frequency=1000.0)
    (v,) = p.last_violations
    assert (v.part, v.quantity, v.limit, v.flag) == ("elbow", "position", bound, fc.FLAG_ELBOW_LIMIT)
    assert v.value == pytest.approx(start + step, abs=1e-12)
    text = f"commanded elbow {start + step:.6g} rad outside joint 3's range [-2.8973, 2.8973] rad"
    assert v.message().startswith(text)
    assert p.elbow[0] == start


def test_the_elbow_is_filtered_like_the_joints():
    k = fci.filter_gain(DT, fci.DEFAULT_CUTOFF_FREQUENCY)
    assert k < 1.0
    p = _elbow_run(4e-6, rate_limiting=False)
    assert p.last_violations == []
    assert p.elbow[0] == pytest.approx(k * 4e-6, rel=1e-12)


def test_a_rate_limited_elbow_step_keeps_acceleration_and_jerk_in_the_effective_limits():
    p, T = processor(cutoff_frequency=1000.0)
    prev_acc = 0.0
    for _ in range(400):
        p.process_pose(T, (0.5, -1.0))
        assert p.last_violations == []
        assert abs(p.delbow[0]) <= EFF.elbow[0] * (1 + 1e-9)
        assert abs(p.ddelbow[0]) <= EFF.elbow[1] * (1 + 1e-9)
        assert abs(p.ddelbow[0] - prev_acc) / DT <= EFF.elbow[2] * (1 + 1e-6)
        prev_acc = p.ddelbow[0]
    assert p.elbow[0] > 0.1  # it moves toward the command


@pytest.mark.parametrize("first", [True, False])
def test_an_elbow_sign_that_is_not_joint_4s_is_refused_at_the_start_and_during_the_motion(first):
    p, T = processor(rate_limiting=False, cutoff_frequency=1000.0)
    if not first:
        p.process_pose(T, (0.0, -1.0))
        assert p.last_violations == []
    for sign in (0.5, 1.0):
        p.process_pose(T, (0.0, sign))
        (v,) = p.last_violations
        assert v.flag == (fc.FLAG_START_ELBOW if first else fc.FLAG_ELBOW_SIGN)
        assert v.message() == (f"commanded elbow sign {sign:g} differs from joint 4's sign -1 "
                               f"{'at the start' if first else 'during the motion'} ({v.flag})")
    assert p.elbow[1] == -1.0


def test_a_malformed_elbow_is_refused_whole():
    p, T = processor(rate_limiting=False, cutoff_frequency=1000.0)
    for bad in ((0.1,), (0.1, -1.0, 0.0), (math.inf, -1.0)):
        p.process_pose(T, bad)
        (v,) = p.last_violations
        assert (v.part, v.quantity, v.flag) == ("elbow", "non-finite", fc.FLAG_ELBOW_LIMIT)
        assert v.message().startswith("commanded elbow [") and "is not 2 finite values" in v.message()
    assert p.elbow[0] == 0.0


def test_invalid_frames_are_reported_field_by_field():
    def only(T):
        (v,) = fc.check_frame(T)
        assert (v.part, v.quantity, v.flag) == ("frame", "invalid", fc.FLAG_INVALID_FRAME)
        return v

    T = np.eye(4)
    T[:3, 3] = [0.3, 0.0, 0.5]
    assert fc.check_frame(T) == [] and fc.check_frame(T.tolist()) == []
    bad = T.copy()
    bad[1, 3] = math.nan
    v = only(bad)
    assert math.isnan(v.value) and v.limit == 0.0
    assert v.message() == f"commanded pose is not finite ({fc.FLAG_INVALID_FRAME})"
    v = only(np.eye(3))
    assert v.message() == f"commanded pose is not finite ({fc.FLAG_INVALID_FRAME})"  # not 4x4 either
    bad = T.copy()
    bad[3, 0] = 1e-6
    v = only(bad)
    assert (v.value, v.limit) == (0.0, 0.0)
    assert v.message() == (f"commanded pose's last row is [1e-06, 0.0, 0.0, 1.0], must be [0, 0, 0, 1] "
                           f"({fc.FLAG_INVALID_FRAME})")
    bad = T.copy()
    bad[:3, :3] *= 1.001
    v = only(bad)
    assert v.value == pytest.approx(1.001**2 - 1.0, rel=1e-9) and v.limit == 1e-6
    assert v.message() == (f"commanded pose's rotation is not orthonormal (max |R^T R - I| = 0.002) "
                           f"({fc.FLAG_INVALID_FRAME})")
    mirror = T.copy()
    mirror[:3, 0] *= -1.0
    v = only(mirror)
    assert v.value == pytest.approx(-1.0) and v.limit == 1.0
    assert v.message() == (f"commanded pose's rotation is a reflection (det = -1), not a rotation "
                           f"({fc.FLAG_INVALID_FRAME})")


def test_no_elbow_keeps_it_and_a_positive_elbow_sign_is_accepted():
    p = fc.CartesianCommandProcessor(rate_limiting=False, cutoff_frequency=1000.0)
    T = np.eye(4)
    T[:3, 3] = [0.3, 0.0, 0.5]
    p.reset(T, (0.3, 1.0))
    p.process_pose(T)  # no elbow given: it stays
    assert p.last_violations == [] and p.elbow.tolist() == [0.3, 1.0]
    p.process_pose(T, (0.3 + 4e-6, 1.0))
    assert p.last_violations == [] and p.elbow[0] == 0.3 + 4e-6 and p.elbow[1] == 1.0


def test_the_elbow_filter_works_from_where_the_elbow_is():
    k = fci.filter_gain(DT, fci.DEFAULT_CUTOFF_FREQUENCY)
    p = _elbow_run(4e-6, start=0.3, rate_limiting=False)
    assert p.last_violations == []
    assert p.elbow[0] == pytest.approx(0.3 + k * 4e-6, rel=1e-12)


def test_elbow_sign_and_malformed_violations_field_by_field():
    p, T = processor(rate_limiting=False, cutoff_frequency=1000.0)
    p.process_pose(T, (0.0, 1.0))
    (v,) = p.last_violations
    assert (v.part, v.quantity, v.value, v.limit) == ("elbow", "sign", 1.0, -1.0)
    p.process_pose(T, (math.nan, -1.0))
    (v,) = p.last_violations
    assert (v.part, v.quantity, v.limit) == ("elbow", "non-finite", 0.0) and math.isnan(v.value)


def _fields(violations):
    return [(v.part, v.quantity, v.flag) for v in violations]


def test_a_new_processor_is_at_rest_at_the_identity_with_no_violations():
    p = fc.CartesianCommandProcessor()
    assert p.last_violations == [] and p.consecutive_lost == 0
    np.testing.assert_array_equal(p.pose, np.eye(4))
    assert p.elbow.tolist() == [0.0, 1.0] and p.twist.tolist() == [0.0] * 6
    p.reset(p.pose, (0.2, -1.0))
    assert p.last_violations == [] and p.consecutive_lost == 0 and p.elbow.tolist() == [0.2, -1.0]


@pytest.mark.parametrize("v, a, expected", [
    ((0, 0, 0, 3.0, 0, 0), (0,) * 6, [("rotation", "velocity", fc.FLAG_VELOCITY)]),
    ((0,) * 6, (20.0, 0, 0, 0, 0, 0), [("translation", "acceleration", fc.FLAG_ACCELERATION)]),
    ((0,) * 6, (0, 0, 0, 0, 30.0, 0), [("rotation", "acceleration", fc.FLAG_ACCELERATION)]),
    ((2.5, 0, 0, 0, 0, 0), (0,) * 6, [("translation", "velocity", fc.FLAG_VELOCITY)]),
])
def test_each_cartesian_limit_is_checked_on_its_own(v, a, expected):
    got = fc.check_cartesian_command(np.array(v, float), np.array(a, float), np.zeros(6), LIM)
    assert _fields(got) == expected
    (x,) = got
    assert x.limit == dict(translation=LIM.translation, rotation=LIM.rotation)[x.part][
        ("velocity", "acceleration", "jerk").index(x.quantity)]


def test_cartesian_jerk_is_the_change_of_acceleration_per_second():
    # rate limiting off: a twist step from rest of 8e-3 m/s is v 8e-3, a 8 m/s^2 (within 13), jerk 8000 (> 6500)
    p, T = processor(rate_limiting=False, cutoff_frequency=1000.0)
    p.process_velocity([8e-3, 0, 0, 0, 0, 0])
    (x,) = p.last_violations
    assert (x.part, x.quantity, x.flag) == ("translation", "jerk", fc.FLAG_JERK)
    assert x.value == pytest.approx(8000.0, rel=1e-9) and x.limit == 6500.0
    assert x.message() == f"commanded translational jerk 8000 m/s^3 exceeds limit 6500 m/s^3 ({fc.FLAG_JERK})"
    p.process_velocity([4e-3, 0, 0, 0, 0, 0])  # jerk 4000: accepted
    assert p.last_violations == [] and p.twist[0] == 4e-3


def test_a_malformed_twist_is_refused_field_by_field():
    p, T = processor()
    for bad in ([0.1] * 5, [0.0] * 5 + [math.nan]):
        p.process_velocity(bad)
        (x,) = p.last_violations
        assert (x.part, x.quantity, x.limit, x.flag) == ("translation", "non-finite", 0.0, fc.FLAG_VELOCITY)
        assert math.isnan(x.value)
        assert x.message() == f"commanded twist {list(bad)} is not 6 finite values ({fc.FLAG_VELOCITY})"
    np.testing.assert_array_equal(p.pose, T)


def test_a_twist_is_filtered_from_the_current_twist():
    k = fci.filter_gain(DT, fci.DEFAULT_CUTOFF_FREQUENCY)
    p, T = processor(rate_limiting=False, cutoff_frequency=1000.0)
    p.process_velocity([4e-3, 0, 0, 0, 0, 0])
    q = fc.CartesianCommandProcessor(rate_limiting=False)
    q.reset(T, (0.0, -1.0))
    q.twist = p.twist.copy()
    q.acceleration = p.acceleration.copy()
    q._first = False  # noqa: SLF001 - continue the motion
    q.process_velocity([4e-3 + 4e-6, 0, 0, 0, 0, 0])
    assert q.last_violations == []
    assert q.twist[0] == pytest.approx(4e-3 + k * 4e-6, rel=1e-12)


@pytest.mark.parametrize("jump, part", [((0.003, 0.0), "translation"), ((0.0, 0.004), "rotation")])
def test_a_first_pose_too_far_from_the_start_is_refused_with_the_distances(jump, part):
    # one cycle allows 2 mm (2 m/s) and 2.5 mrad (2.5 rad/s)
    p, T = processor(rate_limiting=False, cutoff_frequency=1000.0)
    T2 = T.copy()
    T2[0, 3] += jump[0]
    T2[:3, :3] = fc.rotation_exp(np.array([0.0, 0.0, jump[1]])) @ T[:3, :3]
    p.process_pose(T2)
    (x,) = p.last_violations
    assert (x.part, x.quantity, x.flag) == ("start", "position", fc.FLAG_START_POSE)
    assert x.value == pytest.approx(jump[0], abs=1e-12) and x.limit == pytest.approx(2e-3, rel=1e-12)
    assert x.message() == (f"first commanded pose is {jump[0] * 1e3:.4g} mm and {math.degrees(jump[1]):.4g} deg from "
                           f"the start pose; at most 2 mm and {math.degrees(2.5e-3):.4g} deg in one cycle "
                           f"({fc.FLAG_START_POSE})")
    np.testing.assert_array_equal(p.pose, T)  # not committed


# -- edges found by mutation testing (2026-12-25) ----------------------------------------------------

def test_the_jerk_is_clipped_by_its_norm_keeping_its_direction():
    # far from the velocity sphere and the acceleration bound: only the jerk clip acts, so the new
    # acceleration is a_last + J dt along the commanded jerk, each component on its own
    V, A, J = 2.0, 13.0, 6500.0
    v_last = np.array([0.1, 0.2, -0.1])
    a_last = np.array([1.0, -2.0, 0.5])
    v_cmd = v_last + np.array([5.0, 3.0, -4.0]) * DT
    jerk = ((v_cmd - v_last) / DT - a_last) / DT
    assert np.linalg.norm(jerk) > J
    a_new = a_last + jerk / np.linalg.norm(jerk) * J * DT
    got = fc._limit_vector(v_cmd, v_last, a_last, V, A, J, DT)
    np.testing.assert_allclose(got, v_last + a_new * DT, rtol=0, atol=1e-15)
    # under the jerk limit the command is reached exactly
    v_cmd = v_last + (a_last + np.array([0.5, -0.3, 0.2])) * DT
    np.testing.assert_allclose(fc._limit_vector(v_cmd, v_last, a_last, V, A, J, DT), v_cmd, rtol=0, atol=1e-15)


@pytest.mark.parametrize("angle, refused", [(2.2e-3, False), (3.0e-3, True)])
def test_a_first_pose_rotated_about_x_is_judged_by_the_rotation_limit(angle, refused):
    # 2.2 mrad about x: over the 2 mm of translation but inside the 2.5 mrad of rotation per cycle
    # (unfiltered and unlimited, a step from rest breaks the acceleration limit: that is checked
    # only once the start pose is accepted)
    p, T = processor(rate_limiting=False, cutoff_frequency=1000.0)
    T2 = T.copy()
    T2[:3, :3] = fc.rotation_exp(np.array([angle, 0.0, 0.0])) @ T[:3, :3]
    T2[1, 3] += 1e-3
    p.process_pose(T2)
    flags = [x.flag for x in p.last_violations]
    if not refused:
        assert fc.FLAG_START_POSE not in flags and fc.FLAG_ACCELERATION in flags
        return
    (x,) = p.last_violations
    assert x.flag == fc.FLAG_START_POSE and x.value == pytest.approx(1e-3, abs=1e-12)
    assert x.message().startswith(f"first commanded pose is 1 mm and {math.degrees(angle):.4g} deg from the start")


def test_velocity_violation_messages_name_the_part_and_units():
    assert fc.CartesianViolation("translation", "velocity", 2.5, 2.0, fc.FLAG_VELOCITY).message() == (
        f"commanded translational velocity 2.5 m/s exceeds limit 2 m/s ({fc.FLAG_VELOCITY})")
    assert fc.CartesianViolation("elbow", "velocity", 3.0, 2.175, fc.FLAG_ELBOW_LIMIT).message() == (
        f"commanded elbow velocity 3 rad/s exceeds limit 2.175 rad/s ({fc.FLAG_ELBOW_LIMIT})")


def test_the_elbow_may_be_commanded_onto_joint_3s_bounds():
    for bound in (-2.8973, 2.8973):
        p, _ = processor(rate_limiting=False, cutoff_frequency=1000.0)
        p.reset(p.pose, (bound - math.copysign(1e-9, bound), -1.0))
        p.process_velocity(np.zeros(6), elbow=(bound, -1.0))
        assert p.last_violations == [] and p.elbow[0] == bound


def test_a_velocity_command_moves_the_elbow_it_gives():
    p, _ = processor(rate_limiting=False, cutoff_frequency=1000.0)
    p.process_velocity(np.zeros(6), elbow=(1e-8, -1.0))
    assert p.last_violations == [] and p.elbow[0] == 1e-8
    assert p.delbow[0] == pytest.approx(1e-5, rel=1e-9)


def test_a_lost_packet_keeps_the_acceleration_and_a_command_resets_the_count():
    p, T = processor()
    for _ in range(5):
        p.process_velocity([0.5, 0, 0, 0, 0, 0.5])
    twist, acc = p.twist.copy(), p.acceleration.copy()
    assert abs(acc[0]) > 1.0
    p.extrapolate()
    np.testing.assert_allclose(p.twist, twist + acc * DT, rtol=0, atol=1e-15)
    p.extrapolate()
    assert p.consecutive_lost == 2
    p.process_pose(p.pose)
    assert p.consecutive_lost == 0
    p.extrapolate()
    assert p.consecutive_lost == 1
    p.reset(T, (0.0, -1.0))
    assert p.consecutive_lost == 0
    p.extrapolate()
    assert p.consecutive_lost == 1
    assert fc.CartesianCommandProcessor().consecutive_lost == 0


def test_an_invalid_frame_is_reported_as_such_and_not_committed_with_rate_limiting_on():
    p, T = processor()
    bad = T.copy()
    bad[:3, :3] = np.diag([1.0, 1.0, -1.0])  # a reflection: orthonormal, det -1
    p.process_pose(bad)
    (x,) = p.last_violations
    assert x.flag == fc.FLAG_INVALID_FRAME and "reflection" in x.message()
    np.testing.assert_array_equal(p.pose, T)
    p.process_pose(T)
    assert p.last_violations == []


def test_the_processor_limits_at_its_own_period():
    # at 2 ms per cycle the first step of a rate-limited velocity command from rest is J dt^2
    p2, _ = processor(dt=2e-3)
    p1, _ = processor(dt=1e-3)
    for p in (p1, p2):
        p.process_velocity([1.0, 0, 0, 0, 0, 0])
        assert p.last_violations == []
    (_, A1, J1), (_, A2, J2) = LIM.effective(1e-3).translation, LIM.effective(2e-3).translation
    first1, first2 = min(J1 * 1e-3, A1) * 1e-3, min(J2 * 2e-3, A2) * 2e-3
    assert first2 > 3 * first1
    assert p1.twist[0] == pytest.approx(first1, rel=1e-9)
    assert p2.twist[0] == pytest.approx(first2, rel=1e-9)
    # and a pose command the same way
    q2, T = processor(dt=2e-3)
    T2 = T.copy()
    T2[0, 3] += 1e-4
    q2.process_pose(T2)
    assert q2.last_violations == [] and q2.twist[0] == pytest.approx(first2, rel=1e-9)


def test_lowpass_pose_returns_a_homogeneous_4x4():
    rng = np.random.default_rng(11)
    T0, T1 = random_pose(rng), random_pose(rng)
    out = fc.lowpass_pose(T1, T0, 0.3)
    assert out.shape == (4, 4)
    np.testing.assert_array_equal(out[3], [0.0, 0.0, 0.0, 1.0])
