"""Trajectory math of the joint trajectory controllers: segments, splicing, validation, tolerances."""

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from franka_robot_controller_pi.controllers import trajectory as tr
from franka_robot_controller_pi.panda.limits import FCI_LIMITS, JOINT_NAMES, START_POSE

J = list(JOINT_NAMES)
QMIN, QMAX = np.array(FCI_LIMITS.q_min), np.array(FCI_LIMITS.q_max)
PROPS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def dur(s):
    return NS(to_sec=lambda: float(s))


def point(t, pos, vel=(), acc=()):
    return NS(time_from_start=dur(t), positions=list(pos), velocities=list(vel), accelerations=list(acc))


def msg(points, names=J, stamp=0.0):
    return NS(header=NS(stamp=dur(stamp)), joint_names=list(names), points=points)


def hold(t=0.0, q=START_POSE):
    return tr.hold_trajectory(t, q)


def build(points, base=None, now=0.0, names=J, stamp=0.0):
    wp = tr.parse_trajectory(msg(points, names, stamp), J)
    return tr.build_trajectory(wp, base or hold(now), now, J)


def offset(d, joint=None):
    q = np.array(START_POSE)
    if joint is None:
        q += d
    else:
        q[joint] += d
    return q


# -- segments ---------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", [tr.LINEAR, tr.CUBIC, tr.QUINTIC])
def test_segment_meets_its_end_states(kind):
    rng = np.random.default_rng(1)
    p0, v0, a0, p1, v1, a1 = (rng.normal(size=7) for _ in range(6))
    seg = tr.make_segment(2.0, (p0, v0, a0), 3.5, (p1, v1, a1), kind)
    s0, s1 = seg.sample(2.0), seg.sample(3.5)
    np.testing.assert_allclose(s0[0], p0, atol=1e-12)
    np.testing.assert_allclose(s1[0], p1, atol=1e-12)
    if kind == tr.LINEAR:
        np.testing.assert_allclose(s0[1], (p1 - p0) / 1.5, atol=1e-12)
        np.testing.assert_allclose(s0[2], 0.0, atol=1e-12)
    else:
        np.testing.assert_allclose(s0[1], v0, atol=1e-12)
        np.testing.assert_allclose(s1[1], v1, atol=1e-10)
    if kind == tr.QUINTIC:
        np.testing.assert_allclose(s0[2], a0, atol=1e-12)
        np.testing.assert_allclose(s1[2], a1, atol=1e-9)
    # outside [t0, t1] the segment is clamped
    np.testing.assert_allclose(seg.sample(1.0)[0], p0, atol=1e-12)
    np.testing.assert_allclose(seg.sample(9.0)[0], p1, atol=1e-12)


def test_segment_derivatives_match_finite_differences():
    rng = np.random.default_rng(2)
    seg = tr.make_segment(0.0, tuple(rng.normal(size=(3, 7))), 2.0, tuple(rng.normal(size=(3, 7))), tr.QUINTIC)
    h = 1e-6
    for t in (0.3, 1.1, 1.9):
        p_m, v_m, _ = seg.sample(t - h)
        p_p, v_p, _ = seg.sample(t + h)
        _, v, a = seg.sample(t)
        np.testing.assert_allclose((p_p - p_m) / (2 * h), v, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose((v_p - v_m) / (2 * h), a, rtol=1e-6, atol=1e-5)


def test_sample_into_equals_sample_many():
    rng = np.random.default_rng(3)
    seg = tr.make_segment(1.0, tuple(rng.normal(size=(3, 7))), 2.0, tuple(rng.normal(size=(3, 7))), tr.QUINTIC)
    taus = np.linspace(0, 1, 11)
    P, V, A = seg.sample_many(taus)
    p, v, a = np.empty(7), np.empty(7), np.empty(7)
    for k, tau in enumerate(taus):
        seg.sample_into(1.0 + tau, p, v, a)
        np.testing.assert_allclose(p, P[k], atol=1e-12)
        np.testing.assert_allclose(v, V[k], atol=1e-12)
        np.testing.assert_allclose(a, A[k], atol=1e-12)


# -- interpolation by the fields given ------------------------------------------------------------

def test_kind_follows_the_fields_given():
    z = [0.0] * 7
    q1, q2 = offset(0.1), offset(0.2)
    lin = build([point(1, q1), point(2, q2)]).trajectory
    cub = build([point(1, q1, z), point(2, q2, z)]).trajectory
    qui = build([point(1, q1, z, z), point(2, q2, z, z)]).trajectory
    assert [s.kind for s in lin.segments[1:3]] == [tr.LINEAR, tr.LINEAR]
    assert [s.kind for s in cub.segments[1:3]] == [tr.CUBIC, tr.CUBIC]
    assert [s.kind for s in qui.segments[1:3]] == [tr.QUINTIC, tr.QUINTIC]
    # a segment between a point with velocities and one without is linear
    mixed = build([point(1, q1, z), point(2, q2)]).trajectory
    assert [s.kind for s in mixed.segments[1:3]] == [tr.CUBIC, tr.LINEAR]


def test_trajectory_passes_every_waypoint_and_holds_the_last():
    z = [0.0] * 7
    qs = [offset(0.05 * k, 0) for k in range(1, 6)]
    traj = build([point(k + 1, q, z, z) for k, q in enumerate(qs)], now=10.0).trajectory
    for k, q in enumerate(qs):
        p, v, a = traj.state_at(10.0 + k + 1)
        np.testing.assert_allclose(p, q, atol=1e-12)
        np.testing.assert_allclose(v, 0.0, atol=1e-12)
    p, v, a = traj.state_at(100.0)
    np.testing.assert_allclose(p, qs[-1], atol=1e-12)
    assert not v.any() and not a.any()
    assert traj.goal_end == pytest.approx(15.0)
    np.testing.assert_array_equal(traj.final, qs[-1])


def test_loop_sampling_matches_state_at_forward_and_backward():
    z = [0.0] * 7
    traj = build([point(k + 1, offset(0.05 * k, 1), z, z) for k in range(4)]).trajectory
    p, v, a = np.empty(7), np.empty(7), np.empty(7)
    for t in list(np.linspace(-0.5, 6, 300)) + [2.5, 0.1, 3.7]:
        traj.sample_into(t, p, v, a)
        ref = traj.state_at(t)
        np.testing.assert_allclose(p, ref[0], atol=1e-12)
        np.testing.assert_allclose(v, ref[1], atol=1e-12)


# -- time ---------------------------------------------------------------------------------------

def test_stamp_zero_starts_now_and_past_points_are_dropped():
    z = [0.0] * 7
    # stamp in the past: the first two points are already over
    built = build([point(1, offset(0.01), z), point(2, offset(0.02), z), point(4, offset(0.04), z)],
                  now=12.5, stamp=10.0)
    assert len(built.warnings) == 1
    assert built.warnings[0].startswith("Dropping first 2 trajectory point(s) out of 3")
    p, _, _ = built.trajectory.state_at(14.0)
    np.testing.assert_allclose(p, offset(0.04), atol=1e-12)
    # a point at time_from_start 0 with stamp 0 is "now": dropped
    built = build([point(0, START_POSE, z), point(1, offset(0.01), z)], now=3.0)
    assert "Dropping first 1" in built.warnings[0]


def test_all_points_in_the_past_is_old_header_timestamp():
    with pytest.raises(tr.TrajectoryError) as e:
        build([point(1, offset(0.01)), point(2, offset(0.02))], now=20.0, stamp=10.0)
    assert e.value.code == tr.OLD_HEADER_TIMESTAMP
    assert str(e.value).startswith("Dropping all 2 trajectory point(s), as they occur before the current time.")


def test_future_stamp_keeps_the_running_trajectory_until_it_starts():
    z = [0.0] * 7
    first = build([point(2, offset(0.2, 0), z, z)], now=0.0).trajectory
    second = build([point(1, offset(-0.1, 0), z, z)], base=first, now=0.5, stamp=1.5).trajectory
    for t in (0.5, 1.0, 1.49):
        np.testing.assert_allclose(second.state_at(t)[0], first.state_at(t)[0], atol=1e-12)
    # the bridge starts at 1.5 from the first trajectory's state there, continuously
    for k in range(3):
        np.testing.assert_allclose(second.state_at(1.5)[k], first.state_at(1.5)[k], atol=1e-9)
    np.testing.assert_allclose(second.state_at(2.5)[0], offset(-0.1, 0), atol=1e-12)
    assert second.goal_start == pytest.approx(1.5)


def test_splice_is_continuous_in_position_velocity_and_acceleration():
    z = [0.0] * 7
    first = build([point(2, offset(0.3, 3), z, z)], now=0.0).trajectory
    second = build([point(1.5, offset(-0.1, 3), z, z)], base=first, now=0.8).trajectory
    before, after = first.state_at(0.8), second.state_at(0.8 + 1e-9)
    for k in range(3):
        np.testing.assert_allclose(after[k], before[k], atol=1e-6)


def test_rebridge_from_a_later_cycle_is_continuous():
    z = [0.0] * 7
    first = build([point(2, offset(0.3, 3), z, z)], now=0.0).trajectory
    late = build([point(1.5, offset(-0.1, 3), z, z)], base=hold(0.0), now=0.8).trajectory
    moved = tr.rebridge(late, first, 0.9, J)
    for k in range(3):
        np.testing.assert_allclose(moved.state_at(0.9)[k], first.state_at(0.9)[k], atol=1e-9)
    np.testing.assert_allclose(moved.state_at(2.3)[0], offset(-0.1, 3), atol=1e-12)
    with pytest.raises(tr.TrajectoryError) as e:
        tr.rebridge(late, first, 2.5, J)
    assert e.value.code == tr.OLD_HEADER_TIMESTAMP


def test_moving_last_point_brakes_to_rest_within_the_limits():
    v = np.zeros(7)
    v[0] = 0.5
    traj = build([point(1, offset(0.2, 0), v, np.zeros(7))]).trajectory
    p, vel, a = traj.state_at(1.0)
    assert vel[0] == pytest.approx(0.5)
    end = traj.end_time
    assert end > 1.0
    p_end, v_end, _ = traj.state_at(end + 1.0)
    assert not v_end.any()
    assert p_end[0] > offset(0.2, 0)[0]  # it keeps going a little while braking
    taus = np.linspace(1.0, end, 500)
    acc = np.array([traj.state_at(t)[2] for t in taus])
    assert np.all(np.abs(acc) <= np.array(FCI_LIMITS.ddq_max) + 1e-9)


def test_stop_trajectory_brakes_within_ddq_max_and_holds():
    v = np.array(FCI_LIMITS.dq_max) * 0.9
    stop = tr.stop_trajectory(5.0, (START_POSE, v, np.zeros(7)))
    t_end = stop.end_time
    taus = np.linspace(5.0, t_end, 2000)
    states = [stop.state_at(t) for t in taus]
    acc = np.array([s[2] for s in states])
    assert np.all(np.abs(acc) <= np.array(FCI_LIMITS.ddq_max) * (1 + 1e-9))
    np.testing.assert_allclose(stop.state_at(5.0)[1], v, atol=1e-12)
    assert not stop.state_at(t_end + 1)[1].any()
    at_rest = tr.stop_trajectory(1.0, (START_POSE, np.zeros(7), np.zeros(7)))
    assert at_rest.is_hold()


# -- validation ------------------------------------------------------------------------------------

def refused(points, code=tr.INVALID_GOAL, names=J, **kw):
    with pytest.raises(tr.TrajectoryError) as e:
        build(points, names=names, **kw)
    assert e.value.code == code, str(e.value)
    return str(e.value)


def test_joint_names_any_order_are_permuted():
    perm = list(reversed(J))
    q = offset(0.1, 0)
    traj = build([point(1, q[::-1])], names=perm).trajectory
    np.testing.assert_allclose(traj.state_at(5)[0], q, atol=1e-12)


@pytest.mark.parametrize("names, word", [
    (J[:6], "missing ['panda_joint7']"),
    (J[:6] + ["panda_finger_joint1"], "unknown ['panda_finger_joint1']"),
    (J[:6] + ["panda_joint1"], "repeated ['panda_joint1']"),
])
def test_wrong_joint_names_are_invalid_joints(names, word):
    text = refused([point(1, offset(0.1)[: len(names)])], tr.INVALID_JOINTS, names=names)
    assert text.startswith("Joints on incoming goal don't match the controller joints")
    assert word in text


def test_bad_points_are_refused_with_what_was_wrong():
    q = offset(0.05)
    nan = q.copy()
    nan[2] = math.nan
    assert "positions of panda_joint3 is nan" in refused([point(1, nan)])
    assert "6 positions for 7 joints" in refused([point(1, q[:6])])
    assert "3 velocities for 7 joints" in refused([point(1, q, [0, 0, 0])])
    assert "accelerations given without velocities" in refused([point(1, q, [], [0.0] * 7)])
    assert "not strictly increasing in time" in refused([point(1, q), point(1, q)])
    assert "point 1 at 0.5 s is not after point 0 at 1 s" in refused([point(1, q), point(0.5, q)])
    assert "time_from_start must be >= 0" in refused([point(-1, q)])
    inf_v = [0.0] * 7
    inf_v[4] = math.inf
    assert "velocities of panda_joint5 is inf" in refused([point(1, q, inf_v)])


def test_points_beyond_the_fci_limits_are_refused():
    q = np.array(START_POSE)
    q[3] = FCI_LIMITS.q_max[3] + 0.01
    text = refused([point(2, q)])
    assert "point 0: panda_joint4 position" in text and "outside the FCI limits" in text
    v = [0.0] * 7
    v[1] = 2.5
    assert "panda_joint2 velocity 2.5 rad/s is beyond dq_max 2.175" in refused([point(2, offset(0.1), v)])
    a = [0.0] * 7
    a[6] = 25.0
    assert "panda_joint7 acceleration 25 rad/s^2 is beyond ddq_max 20" in refused([point(2, offset(0.1), [0.0] * 7, a)])


def test_motion_that_needs_more_than_dq_max_or_ddq_max_is_refused():
    # 1 rad in 0.2 s, linear: 5 rad/s
    text = refused([point(0.2, offset(1.0, 0))])
    assert "panda_joint1 would need 5 rad/s" in text and "more than dq_max 2.175" in text
    assert "(from the current state to point 0)" in text
    # rest to rest in 0.5 s over 0.8 rad (cubic): peak velocity 2.4 rad/s
    z = [0.0] * 7
    text = refused([point(0.5, offset(0.8, 0), z)])
    assert "more than dq_max" in text
    # 0.3 rad in 0.4 s, quintic: peak acceleration 5.77 * 0.3 / 0.16 = 10.8 > 7.5 on joint 2
    text = refused([point(0.4, offset(0.3, 1), z, z)])
    assert "panda_joint2 would need" in text and "ddq_max 7.5" in text
    # between two points that are each fine
    text = refused([point(1, offset(0.05, 0), z, z), point(1.1, offset(0.5, 0), z, z)])
    assert "(from point 0 to point 1)" in text


def test_overshoot_between_waypoints_beyond_a_limit_is_refused():
    # a cubic through a point near q_max of joint 4 with a large velocity overshoots it
    q = np.array(START_POSE)
    q[3] = FCI_LIMITS.q_max[3] - 0.01
    v = [0.0] * 7
    v[3] = 0.8
    text = refused([point(3, q, v)])
    assert "panda_joint4 would reach" in text and "outside the FCI limits" in text


@PROPS
@given(st.lists(st.tuples(st.floats(0.2, 2.0), st.lists(st.floats(-0.4, 0.4), min_size=7, max_size=7),
                          st.sampled_from(["p", "pv", "pva"])), min_size=1, max_size=5))
def test_accepted_trajectories_stay_within_the_limits_everywhere(spec):
    """Whatever is accepted is inside q limits, dq_max and ddq_max at every control period."""
    t, points = 0.0, []
    for dt, d, fields in spec:
        t += dt
        q = np.clip(np.array(START_POSE) + np.array(d), QMIN, QMAX)
        z = [0.0] * 7
        points.append(point(t, q, z if "v" in fields else [], z if "a" in fields else []))
    try:
        traj = build(points).trajectory
    except tr.TrajectoryError as e:
        assert e.code == tr.INVALID_GOAL
        return
    ts = np.arange(0.0, traj.end_time + 0.5, 1e-3)
    states = [traj.state_at(x) for x in ts]
    P = np.array([s[0] for s in states])
    V = np.array([s[1] for s in states])
    assert np.all(P >= QMIN - 1e-9) and np.all(P <= QMAX + 1e-9)
    assert np.all(np.abs(V) <= np.array(FCI_LIMITS.dq_max) * (1 + 1e-9))
    quintic_or_cubic = [s for s in traj.segments if s.kind in (tr.CUBIC, tr.QUINTIC)]
    for seg in quintic_or_cubic:
        taus = np.linspace(0, seg.duration, 200)
        _, _, A = seg.sample_many(taus)
        assert np.all(np.abs(A) <= np.array(FCI_LIMITS.ddq_max) * (1 + 1e-6))


# -- tolerances ---------------------------------------------------------------------------------------

def test_goal_tolerances_follow_control_msgs_rules():
    base = tr.Tolerances.default(7, goal_time=0.5)
    base = tr.goal_tolerances(base, [], [NS(name=j, position=0.05, velocity=0.0, acceleration=0.0) for j in J],
                              None, J)
    tol = tr.goal_tolerances(
        base,
        [NS(name="panda_joint2", position=0.1, velocity=0.0, acceleration=0.0)],
        [NS(name="panda_joint1", position=0.01, velocity=-1.0, acceleration=0.0),
         NS(name="panda_joint3", position=-1.0, velocity=0.2, acceleration=0.0)],
        dur(2.0), J)
    assert tol.path_position[1] == 0.1 and tol.path_position[0] == 0.0
    assert tol.goal_position[0] == 0.01  # > 0 replaces
    assert tol.goal_velocity[0] == 0.0  # < 0: not checked
    assert tol.goal_position[2] == 0.0 and tol.goal_velocity[2] == 0.2
    assert tol.goal_position[3] == 0.05  # 0 keeps the default
    assert tol.goal_velocity[3] == 0.01  # stopped_velocity_tolerance
    assert tol.goal_time == 2.0
    assert tr.goal_tolerances(base, [], [], dur(0.0), J).goal_time == 0.5
    assert tr.goal_tolerances(base, [], [], dur(-1.0), J).goal_time == 0.0
    with pytest.raises(tr.TrajectoryError) as e:
        tr.goal_tolerances(base, [NS(name="elbow", position=1.0, velocity=0.0, acceleration=0.0)], [], None, J)
    assert e.value.code == tr.INVALID_GOAL and "'elbow'" in str(e.value)


def test_path_and_goal_violations_name_joint_and_error():
    path = np.array([0.0, 0.1, 0, 0, 0, 0, 0])
    tol = tr.Tolerances(path, path, path, np.full(7, 0.05), np.full(7, 0.01), np.zeros(7), 0.5)
    q = np.zeros(7)
    assert tr.path_violation(tol, q, q, q, q) is None
    q_d = q.copy()
    q_d[1] = 0.2
    k, what, err, lim = tr.path_violation(tol, q_d, q, q, q)
    assert (k, what, err, lim) == (1, "position", 0.2, 0.1)
    q_d[1] = 0.0
    q_d[0] = 5.0  # joint 1 has no path tolerance
    assert tr.path_violation(tol, q_d, q, q, q) is None
    final = np.full(7, 0.04)
    assert tr.goal_violation(tol, final, q, q) is None
    dq = np.zeros(7)
    dq[6] = 0.02
    assert tr.goal_violation(tol, final, q, dq)[:2] == (6, "velocity")
    assert tr.goal_violation(tol, np.full(7, 0.06), q, q)[:2] == (0, "position")


def test_pid_integral_is_clamped_and_off_with_zero_clamp():
    pid = tr.JointPid([1.0] * 7, [10.0] * 7, [2.0] * 7, [0.5] * 7)
    e = np.ones(7)
    de = np.full(7, 0.1)
    for _ in range(1000):
        out = pid.compute(e, de, 1e-3)
    np.testing.assert_allclose(out, 1.0 + 0.5 + 0.2)
    pid.reset()
    np.testing.assert_allclose(pid.compute(e, de, 1e-3), 1.0 + 0.01 + 0.2)
    no_clamp = tr.JointPid([1.0] * 7, [10.0] * 7, [0.0] * 7, [0.0] * 7)
    for _ in range(100):
        out = no_clamp.compute(e, de, 1e-3)
    np.testing.assert_allclose(out, 1.0)


# -- stops from any state (mutation survivors of 2026-12-25: the search of the stop's duration) ------

def _stop_profile(stop, t0):
    taus = np.arange(t0, stop.end_time + 1e-3, 1e-3)  # what the joints are sent, every millisecond
    states = [stop.state_at(t) for t in taus]
    vel, acc = np.array([s[1] for s in states]), np.array([s[2] for s in states])
    return vel, acc, np.diff(acc, axis=0) / 1e-3


@pytest.mark.parametrize("v_scale, a_scale", [(0.9, 0.0), (0.5, 0.8), (0.5, -0.8), (0.9, 0.3), (0.0, 0.5), (0.0, 0.9),
                                              (0.2, 0.9)])
def test_a_stop_from_any_state_keeps_the_limits_and_rests_soon(v_scale, a_scale):
    # Accelerating the way it moves (0.5 dq_max, +0.8 ddq_max) the stop used to search only durations
    # above 2|v|/ddq_max, all too long (the acceleration runs on): it returned a 13458 s "stop" 4474
    # times over dq_max.
    amax, vmax, jmax = (np.array(x) for x in (FCI_LIMITS.ddq_max, FCI_LIMITS.dq_max, FCI_LIMITS.dddq_max))
    signs = np.array([1, -1, 1, -1, 1, -1, 1])
    v, a = vmax * v_scale * signs, amax * a_scale * signs
    stop = tr.stop_trajectory(3.0, (START_POSE, v, a))
    T = stop.end_time - 3.0
    # no longer than braking at ddq_max / 2, or than 2 sqrt(|a| / ddq_max) for the acceleration
    assert 0.0 < T <= max(2.0 * float(np.max(np.abs(v) / amax)), 2.0 * float(np.max(np.sqrt(np.abs(a) / amax))), 0.05)
    vel, acc, jerk = _stop_profile(stop, 3.0)
    assert np.all(np.abs(acc) <= amax * (1 + 1e-6))
    assert np.all(np.abs(vel) <= np.maximum(vmax, np.abs(v)) * (1 + 1e-6))
    assert np.all(np.abs(jerk) <= jmax * 1.05)  # per sampling period, as the FCI differentiates
    rest = stop.state_at(stop.end_time + 0.5)
    assert not rest[1].any() and not rest[2].any()
    np.testing.assert_allclose(rest[0], stop.final, atol=0)


def test_a_stop_takes_at_least_its_minimum_duration_and_a_stop_at_rest_holds_where_it_is():
    v = np.full(7, 0.2)
    stop = tr.stop_trajectory(1.0, (START_POSE, v, np.zeros(7)), min_duration=0.8)
    assert stop.end_time - 1.0 >= 0.8
    at_rest = tr.stop_trajectory(1.0, (START_POSE, np.zeros(7), np.zeros(7)))
    assert at_rest.is_hold()
    np.testing.assert_array_equal(at_rest.final, np.asarray(START_POSE, dtype=float))


# -- parsing, word for word (mutation survivors of 2026-12-25) ----------------------------------------

def _refusal(m):
    with pytest.raises(tr.TrajectoryError) as e:
        tr.parse_trajectory(m, J)
    return e.value.code, str(e.value)


def test_an_empty_trajectory_parses_to_empty_arrays_of_the_controllers_shape():
    for m in (msg([], names=["whatever"], stamp=2.5), NS(header=None, joint_names=[], points=[]), NS()):
        wp = tr.parse_trajectory(m, J)
        assert wp.empty and wp.times.shape == (0,)
        assert wp.positions.shape == wp.velocities.shape == wp.accelerations.shape == (0, 7)
        assert wp.has_vel.shape == wp.has_acc.shape == (0,) and wp.has_vel.dtype == wp.has_acc.dtype == bool
    assert tr.parse_trajectory(msg([], stamp=2.5), J).stamp == 2.5
    assert tr.parse_trajectory(NS(points=[]), J).stamp == 0.0


@pytest.mark.parametrize("stamp", [-1.0, math.nan, math.inf])
def test_a_bad_header_stamp_is_an_invalid_goal_naming_it(stamp):
    code, text = _refusal(msg([point(1.0, START_POSE)], stamp=stamp))
    assert code == tr.INVALID_GOAL and text == f"header.stamp must be >= 0 and finite, got {stamp!r}"


def test_points_without_joint_names_name_the_missing_joints():
    code, text = _refusal(NS(header=None, points=[point(1.0, START_POSE)]))
    assert code == tr.INVALID_JOINTS and text.startswith(f"Joints on incoming goal don't match the controller "
                                                         f"joints: missing {J}")


@pytest.mark.parametrize("field, text", [
    ("positions", "point 0: 6 positions for 7 joints"),
    ("velocities", "point 0: 6 velocities for 7 joints (give one per joint, or none)"),
    ("accelerations", "point 0: 6 accelerations for 7 joints (give one per joint, or none)"),
])
def test_a_wrong_number_of_values_is_named_word_for_word(field, text):
    values = dict(positions=list(START_POSE), velocities=[0.0] * 7, accelerations=[0.0] * 7)
    values[field] = values[field][:6]
    pt = NS(time_from_start=dur(1.0), **values)
    assert _refusal(msg([pt])) == (tr.INVALID_GOAL, text)


def test_velocities_and_accelerations_given_are_flagged_per_point():
    wp = tr.parse_trajectory(msg([point(1.0, START_POSE, [0.0] * 7, [0.0] * 7), point(2.0, offset(0.1))]), J)
    assert wp.has_vel.dtype == bool and wp.has_vel.tolist() == [True, False]
    assert wp.has_acc.dtype == bool and wp.has_acc.tolist() == [True, False]


def test_times_not_strictly_increasing_are_named_word_for_word():
    code, text = _refusal(msg([point(1.0, START_POSE), point(1.0, offset(0.1))]))
    assert code == tr.INVALID_GOAL and text == ("Trajectory message contains waypoints that are not strictly "
                                                "increasing in time: point 1 at 1 s is not after point 0 at 1 s")


def test_a_stop_that_no_duration_makes_feasible_takes_its_minimum_after_a_few_tries(monkeypatch):
    # A long minimum (2 s) from 0.9 dq_max at +0.3 ddq_max: every duration from 2 s on lets the
    # acceleration run on past dq_max, more the longer.  The least violating, 2 s, is found in four
    # tries (the search runs in the control loop: it took minutes when it tried all 120).
    amax, vmax = np.array(FCI_LIMITS.ddq_max), np.array(FCI_LIMITS.dq_max)
    calls = []
    real = tr.make_segment
    monkeypatch.setattr(tr, "make_segment", lambda *a: calls.append(a[2]) or real(*a))
    stop = tr.stop_trajectory(0.0, (START_POSE, vmax * 0.9, amax * 0.3), min_duration=2.0)
    assert stop.end_time == 2.0 and len(calls) == 4


# -- build_trajectory: its edges, word for word ------------------------------------------------------

def test_an_empty_trajectory_is_not_built_but_named_a_stop():
    wp = tr.parse_trajectory(msg([]), J)
    with pytest.raises(ValueError) as e:
        tr.build_trajectory(wp, hold(), 0.0, J)
    assert str(e.value) == "an empty trajectory is a stop: use stop_trajectory"


def test_a_stamp_under_one_second_is_a_stamp_not_now():
    z = [0.0] * 7
    built = build([point(1.0, offset(0.01), z)], now=0.2, stamp=0.5)
    assert built.trajectory.goal_start == pytest.approx(0.5, abs=1e-12)
    assert built.trajectory.goal_end == pytest.approx(1.5, abs=1e-12)
    assert built.warnings == ()  # no point dropped, nothing to say


def test_the_longest_trajectory_is_counted_from_now_and_named_with_its_length():
    z = [0.0] * 7
    now = 5000.0
    # ends exactly MAX_DURATION from now: accepted (only "more than" is refused), however late now is
    built = build([point(1.0, offset(0.01), z), point(tr.MAX_DURATION, offset(0.02), z)], now=now)
    assert built.trajectory.goal_end == pytest.approx(now + tr.MAX_DURATION)
    with pytest.raises(tr.TrajectoryError) as e:
        build([point(1.0, offset(0.01), z), point(2.0, offset(0.015), z),
               point(tr.MAX_DURATION + 2.5, offset(0.02), z)], now=now)
    assert e.value.code == tr.INVALID_GOAL
    assert str(e.value) == (f"the trajectory ends {tr.MAX_DURATION + 2.5:.1f} s from now; "
                            f"at most {tr.MAX_DURATION:g} s are accepted")


def test_a_point_within_a_nanosecond_of_now_is_dropped_as_now():
    z = [0.0] * 7
    built = build([point(1e-9, START_POSE, z), point(1.0, offset(0.01), z)], now=0.0)
    assert built.warnings[0].startswith("Dropping first 1 trajectory point(s) out of 2")


def test_drop_messages_give_the_times_from_now():
    z = [0.0] * 7
    built = build([point(1, offset(0.01), z), point(4, offset(0.04), z)], now=12.5, stamp=10.0)
    assert built.warnings == ("Dropping first 1 trajectory point(s) out of 2, as they occur before the current time. "
                              "First valid point will be reached in 1.500s.",)
    with pytest.raises(tr.TrajectoryError) as e:
        build([point(1, offset(0.01)), point(2, offset(0.02))], now=20.0, stamp=10.0)
    assert str(e.value) == ("Dropping all 2 trajectory point(s), as they occur before the current time. "
                            "Last point is 8.000s in the past.")


def test_the_running_trajectory_runs_through_its_segments_until_the_new_one_starts():
    z = [0.0] * 7
    # a running trajectory of three waypoints (0.5 s apart), the new one stamped after two of them
    running = build([point(0.5 * (k + 1), offset(0.05 * (k + 1), 2), z, z) for k in range(3)], now=0.0).trajectory
    spliced = build([point(1.0, offset(-0.05, 2), z, z)], base=running, now=0.1, stamp=1.2)
    traj = spliced.trajectory
    for t in (0.1, 0.3, 0.6, 0.9, 1.1, 1.19):
        for k in range(3):
            np.testing.assert_allclose(traj.state_at(t)[k], running.state_at(t)[k], atol=1e-12)
    kept = traj.segments[:traj.bridge[0]]
    assert len(kept) == 3 and all(s.t0 < 1.2 for s in kept)


def test_a_running_segment_that_starts_when_the_new_one_does_is_not_kept():
    z = [0.0] * 7
    running = build([point(0.5 * (k + 1), offset(0.05 * (k + 1), 2), z, z) for k in range(3)], now=0.0).trajectory
    starts = [s.t0 for s in running.segments]
    assert 1.0 in starts
    traj = build([point(1.0, offset(-0.05, 2), z, z)], base=running, now=0.1, stamp=1.0).trajectory
    assert [s.t0 for s in traj.segments[:traj.bridge[0]]] == [0.0, 0.5]
    assert traj.segment_at(1.0) == traj.bridge[0]  # at 1.0 the bridge is in force, nothing of the old one


def test_the_bridge_kind_comes_from_the_first_point_alone():
    # the first point has velocities, the last none: the bridge from the running state is cubic
    # (it ends at the first point's velocity), whatever the last point carries
    v = np.zeros(7)
    v[1] = 0.1
    traj = build([point(1.0, offset(0.05, 1), v), point(2.0, offset(0.1, 1))], now=0.0).trajectory
    assert traj.bridge[1] == tr.CUBIC
    moved = tr.rebridge(traj, hold(0.0), 0.3, J)
    # the bridge (0.3 to 1.0) ends at the first point's velocity; the next segment is linear
    np.testing.assert_allclose(moved.state_at(1.0 - 1e-9)[1], v, atol=1e-6)
    np.testing.assert_allclose(moved.state_at(1.0)[0], offset(0.05, 1), atol=1e-12)


def _one_joint(value, joint=0):
    """A 7-vector, zero but for one joint."""
    out = np.zeros(7)
    out[joint] = value
    return out


def _ends_moving(traj, goal_end):
    """True when the trajectory goes on moving after its last waypoint (a braking tail)."""
    return traj.end_time > goal_end + 1e-9 and bool(np.any(traj.state_at(goal_end + 1e-3)[1] != 0.0))


def test_which_last_points_need_a_braking_tail():
    z, v, a = np.zeros(7), _one_joint(0.2), _one_joint(0.5)
    # cubic, moving at the end: tail
    traj = build([point(1.0, offset(0.1, 0), v)]).trajectory
    assert _ends_moving(traj, 1.0)
    # quintic at rest but accelerating at the end: tail, starting with that acceleration
    traj = build([point(1.0, offset(0.1, 0), z, a)]).trajectory
    assert traj.end_time > 1.0 + 1e-9
    np.testing.assert_allclose(traj.state_at(1.0 + 1e-9)[2], a, atol=1e-5)
    # quintic at rest: hold at once
    traj = build([point(1.0, offset(0.1, 0), z, z)]).trajectory
    assert traj.end_time == pytest.approx(1.0) and traj.segments[-1].kind == tr.HOLD
    # positions only: linear, hold at once (a linear segment has no end velocity to brake from)
    traj = build([point(1.0, offset(0.1, 0))]).trajectory
    assert traj.segments[-1].kind == tr.HOLD and traj.end_time == pytest.approx(1.0)
    # the point before the last moving, the last at rest: hold at the last
    traj = build([point(1.0, offset(0.1, 0), v, a), point(2.0, offset(0.3, 0), z, z)]).trajectory
    assert traj.segments[-1].kind == tr.HOLD and traj.end_time == pytest.approx(2.0)
    # a cubic end at rest whose point before had velocities: hold
    traj = build([point(1.0, offset(0.1, 0), v), point(2.0, offset(0.3, 0), z)]).trajectory
    assert traj.segments[-1].kind == tr.HOLD and traj.end_time == pytest.approx(2.0)


def test_a_cubic_end_brakes_from_zero_acceleration_even_with_accelerations_given_at_the_end():
    # the last point has accelerations but the one before has none: the last segment is cubic, and
    # its end acceleration (and the tail's start) is 0, not the acceleration given
    v, a = _one_joint(0.2), _one_joint(1.0)
    traj = build([point(1.0, offset(0.1, 0), v), point(2.0, offset(0.35, 0), v, a)]).trajectory
    assert traj.segments[traj.bridge[0] + 1].kind == tr.CUBIC
    np.testing.assert_allclose(traj.state_at(2.0 + 1e-9)[1], v, atol=1e-6)
    np.testing.assert_allclose(traj.state_at(2.0 + 1e-9)[2], 0.0, atol=1e-5)


def test_the_braking_tail_starts_from_the_last_point_not_the_one_before():
    z = np.zeros(7)
    v1, v2, a1, a2 = _one_joint(0.1), _one_joint(0.3), _one_joint(-0.5), _one_joint(0.8)
    # quintic to the end: the tail starts at the last point's velocity and acceleration
    traj = build([point(1.0, offset(0.1, 0), v1, a1), point(2.0, offset(0.35, 0), v2, a2)]).trajectory
    after = traj.state_at(2.0 + 1e-9)
    np.testing.assert_allclose(after[1], v2, atol=1e-6)
    np.testing.assert_allclose(after[2], a2, atol=1e-5)
    assert traj.end_time > 2.0 and not traj.state_at(traj.end_time + 1.0)[1].any()
    # the point before at rest, the last moving: a tail
    traj = build([point(1.0, offset(0.1, 0), z, z), point(2.0, offset(0.3, 0), v2, z)]).trajectory
    assert traj.end_time > 2.0 and traj.state_at(2.0 + 1e-3)[1][0] > 0.0
    # the point before at rest, the last at rest but accelerating: a tail
    traj = build([point(1.0, offset(0.1, 0), z, z), point(2.0, offset(0.3, 0), z, a2)]).trajectory
    assert traj.end_time > 2.0
    np.testing.assert_allclose(traj.state_at(2.0 + 1e-9)[2], a2, atol=1e-5)


def test_every_joint_moving_at_the_end_brakes_too():
    # velocities that are all nonzero (no joint at rest), and all 1 rad/s: a tail
    for vel in (np.full(7, 0.05), np.ones(7)):
        traj = build([point(2.0, np.array(START_POSE) + vel * 0.5, vel)]).trajectory
        assert traj.end_time > 2.0
        np.testing.assert_allclose(traj.state_at(2.0)[1], vel, atol=1e-9)
    acc = np.full(7, 0.4)
    traj = build([point(2.0, offset(0.1), np.zeros(7), acc)]).trajectory
    assert traj.end_time > 2.0
    traj = build([point(2.0, offset(0.1), np.zeros(7), np.ones(7))]).trajectory
    assert traj.end_time > 2.0


def test_velocities_at_a_linear_end_do_not_brake():
    # the point before has no velocities: the last segment is linear whatever the last point gives,
    # and a linear segment is held at its end (no braking tail)
    v = np.zeros(7)
    v[0] = 0.2
    traj = build([point(1.0, offset(0.1, 0)), point(2.0, offset(0.3, 0), v)]).trajectory
    assert traj.segments[-2].kind == tr.LINEAR and traj.segments[-1].kind == tr.HOLD
    assert traj.end_time == pytest.approx(2.0)


def test_the_braking_tail_keeps_the_limits_it_was_built_with():
    slow = FCI_LIMITS.scaled(0.2)
    v = np.zeros(7)
    v[3] = 0.9 * slow.dq_max[3]
    wp = tr.parse_trajectory(msg([point(3.0, offset(0.4, 3), v)]), J)
    traj = tr.build_trajectory(wp, hold(0.0), 0.0, J, slow).trajectory
    taus = np.linspace(3.0, traj.end_time, 800)
    acc = np.array([traj.state_at(t)[2] for t in taus])
    assert np.all(np.abs(acc) <= np.array(slow.ddq_max) * (1 + 1e-9))
    assert not traj.state_at(traj.end_time + 1.0)[1].any()


# -- Trajectory and the motion check, at their edges ------------------------------------------------

def test_a_trajectory_refuses_no_segments_and_unsorted_ones_word_for_word():
    with pytest.raises(ValueError) as e:
        tr.Trajectory([])
    assert str(e.value) == "a trajectory needs at least one segment"
    q = np.array(START_POSE)
    segs = [tr.hold_segment(t, q) for t in (0.0, 2.0, 1.0)]  # only the last pair is out of order
    with pytest.raises(ValueError) as e:
        tr.Trajectory(segs)
    assert str(e.value) == "segments must be sorted by start time"


def test_a_trajectory_ends_where_its_last_moving_segment_does_and_has_no_final_unless_given():
    q = np.array(START_POSE)
    seg = tr.make_segment(1.0, (q, np.zeros(7), np.zeros(7)), 3.0, (offset(0.1), np.zeros(7), np.zeros(7)), tr.CUBIC)
    traj = tr.Trajectory([seg])
    assert traj.end_time == 3.0 and traj.final is None
    assert tr.Trajectory([tr.hold_segment(4.0, q)]).end_time == 4.0


def _linear(T, dq, joint=3, t0=0.0):
    q0 = np.array(START_POSE)
    q1 = q0.copy()
    q1[joint] += dq * T
    return tr.make_segment(t0, (q0, np.zeros(7), np.zeros(7)), t0 + T, (q1, np.zeros(7), np.zeros(7)), tr.LINEAR)


def check(segments, t_b=0.0, limits=FCI_LIMITS):
    tr._check_motion(segments, J, limits, t_b, lambda k: tr._where(k, 0, len(segments)))


def test_the_motion_check_allows_the_limit_itself_up_to_rounding_and_no_more():
    vmax = FCI_LIMITS.dq_max[3]
    check([_linear(1.0, vmax)])  # exactly dq_max: allowed
    check([_linear(1.0, vmax * (1 + 0.5e-9))])  # rounding above it: allowed
    with pytest.raises(tr.TrajectoryError, match="panda_joint4 would need"):
        check([_linear(1.0, vmax * (1 + 5e-9))])
    # the same for the acceleration of a cubic segment: at rest to at rest over T, a(0) = 6 d / T^2
    amax, T = FCI_LIMITS.ddq_max[1], 1.0
    q0 = np.array(START_POSE)

    def cubic(a0):
        q1 = q0.copy()
        q1[1] += a0 * T * T / 6.0
        return tr.make_segment(0.0, (q0, np.zeros(7), np.zeros(7)), T, (q1, np.zeros(7), np.zeros(7)), tr.CUBIC)

    check([cubic(amax * (1 - 1e-12))])
    check([cubic(amax * (1 + 0.5e-9))])
    with pytest.raises(tr.TrajectoryError, match="rad/s\\^2"):
        check([cubic(amax * (1 + 5e-9))])


def test_the_position_check_allows_rounding_at_the_limit_only():
    hi = FCI_LIMITS.q_max[0]
    q0 = np.array(START_POSE)
    q0[0] = hi - 0.01

    def to(p):
        q1 = q0.copy()
        q1[0] = p
        return tr.make_segment(0.0, (q0, np.zeros(7), np.zeros(7)), 1.0, (q1, np.zeros(7), np.zeros(7)), tr.LINEAR)

    check([to(hi)])
    check([to(hi + 0.9e-9 * (1.0 + abs(hi)))])
    with pytest.raises(tr.TrajectoryError, match="outside the FCI"):
        check([to(hi + (1.5 + abs(hi)) * 1e-9)])  # past the slack of 1e-9 (1 + |q|), under 1e-9 (2 + |q|)
    lo = FCI_LIMITS.q_min[0]
    q0[0] = lo + 0.01
    check([to(lo)])
    check([to(lo - 0.9e-9 * (1.0 + abs(lo)))])
    with pytest.raises(tr.TrajectoryError, match="outside the FCI"):
        check([to(lo - (1.5 + abs(lo)) * 1e-9)])


def test_the_motion_check_looks_past_a_hold():
    q = np.array(START_POSE)
    with pytest.raises(tr.TrajectoryError, match="would need"):
        check([tr.hold_segment(0.0, q), _linear(0.1, 10.0, joint=0, t0=0.0)])


def test_a_short_segment_is_checked_in_its_middle_too():
    # 2 ms, at rest to at rest: the velocity peaks at the middle sample (1.5 d / T), the ends are 0;
    # the velocity is refused (its check comes before the acceleration's)
    T = 2 * tr.CHECK_PERIOD
    q0 = np.array(START_POSE)
    q1 = q0.copy()
    q1[5] += 1.2 * FCI_LIMITS.dq_max[5] * T / 1.5
    seg = tr.make_segment(0.0, (q0, np.zeros(7), np.zeros(7)), T, (q1, np.zeros(7), np.zeros(7)), tr.CUBIC)
    with pytest.raises(tr.TrajectoryError) as e:
        check([seg])
    assert "rad/s at 0.001 s" in str(e.value) and "panda_joint6" in str(e.value)


def test_a_segment_shorter_than_a_control_period_is_checked_inside():
    # 0.3 rad in 0.5 ms or 1 ms, at rest at both points (quintic: zero velocity and acceleration at
    # the ends): the ends alone show nothing; the velocity peaks at 1.875 d / T in the middle
    z = [0.0] * 7
    for T in (0.0005, 0.001):
        text = refused([point(1.0, offset(0.0), z, z), point(1.0 + T, offset(0.3, 0), z, z)])
        assert text.startswith(f"panda_joint1 would need {1.875 * 0.3 / T:.4g} rad/s at {1.0 + T / 2:.3f} s "
                               "(from point 0 to point 1)"), text


def test_a_peak_between_control_periods_is_found():
    # rest to rest, quintic, over 0.5005 s: a 1 ms grid over it (502 samples) misses the velocity's
    # peak at T / 2 by half a sample, 8e-6 of its value; a peak 5e-6 above dq_max is refused
    vmax, T = FCI_LIMITS.dq_max[6], 0.5005
    q0 = np.array(START_POSE)
    q1 = q0.copy()
    q1[6] += (1 + 5e-6) * vmax * T / 1.875
    seg = tr.make_segment(0.0, (q0, np.zeros(7), np.zeros(7)), T, (q1, np.zeros(7), np.zeros(7)), tr.QUINTIC)
    grid = np.linspace(0.0, T, int(math.ceil(T / tr.CHECK_PERIOD)) + 1)
    assert np.max(np.abs(seg.sample_many(grid)[1][:, 6])) < vmax  # what a sampled check sees
    with pytest.raises(tr.TrajectoryError) as e:
        check([seg])
    assert str(e.value).startswith(f"panda_joint7 would need {(1 + 5e-6) * vmax:.4g} rad/s at {T / 2:.3f} s")
    q1[6] = q0[6] + (1 - 5e-6) * vmax * T / 1.875  # just under: accepted
    check([tr.make_segment(0.0, (q0, np.zeros(7), np.zeros(7)), T, (q1, np.zeros(7), np.zeros(7)), tr.QUINTIC)])


def _peak_inside(quantity, sign, excess):
    """A segment of joint 1 whose position, velocity or acceleration peaks inside it (its ends are
    well within the limits) at (1 + excess) times the limit, on the side ``sign``."""
    q0, z = np.array(START_POSE), np.zeros(7)
    q1, v0, v1 = q0.copy(), z.copy(), z.copy()
    if quantity == "position":  # a parabola (cubic, v1 = -v0): its peak v0 T / 4 past the start
        T, v = 0.1, 0.4
        bound = FCI_LIMITS.q_max[0] if sign > 0 else FCI_LIMITS.q_min[0]
        span = 1e-9 * (1.0 + max(abs(FCI_LIMITS.q_min[0]), abs(FCI_LIMITS.q_max[0])))
        q0[0] = bound + sign * (excess * span - v * T / 4)
        q1[0] = q0[0]
        v0[0], v1[0] = sign * v, -sign * v
        return tr.make_segment(0.0, (q0, v0, z), T, (q1, v1, z), tr.CUBIC), T / 2
    if quantity == "velocity":  # rest to rest, quintic: 1.875 d / T at T / 2
        T = 0.5
        q1[0] += sign * (1 + excess) * FCI_LIMITS.dq_max[0] * T / 1.875
        return tr.make_segment(0.0, (q0, z, z), T, (q1, z, z), tr.QUINTIC), T / 2
    # rest to rest, quintic: 10 sqrt(3) / 3 d / T^2 at (1/2 - sqrt(3)/6) T
    T = 0.3
    q1[0] += sign * (1 + excess) * FCI_LIMITS.ddq_max[0] * T * T / (10 * math.sqrt(3) / 3)
    return tr.make_segment(0.0, (q0, z, z), T, (q1, z, z), tr.QUINTIC), (0.5 - math.sqrt(3) / 6) * T


@pytest.mark.parametrize("quantity", ["position", "velocity", "acceleration"])
@pytest.mark.parametrize("sign", [1, -1])
def test_a_limit_passed_only_inside_a_segment_is_refused_at_its_peak(quantity, sign):
    seg, when = _peak_inside(quantity, sign, 1e-5 if quantity != "position" else 2.0)
    ends = seg.sample_many(np.array([0.0, seg.duration]))
    assert np.all(np.abs(ends[1][:, 0]) < FCI_LIMITS.dq_max[0])
    assert np.all(np.abs(ends[2][:, 0]) < FCI_LIMITS.ddq_max[0])
    with pytest.raises(tr.TrajectoryError) as e:
        check([seg])
    word = {"position": "would reach", "velocity": "rad/s at", "acceleration": "rad/s^2 at"}[quantity]
    # the acceleration of a quintic from rest to rest peaks twice, equally high, at when and T - when
    times = {f"at {when:.3f} s"}
    if quantity == "acceleration":
        times.add(f"at {seg.duration - when:.3f} s")
    assert str(e.value).startswith("panda_joint1 ") and word in str(e.value)
    assert any(t in str(e.value) for t in times), (str(e.value), times)
    seg, _ = _peak_inside(quantity, sign, -1e-5 if quantity != "position" else -0.5)
    check([seg])  # just within: accepted


def test_an_acceleration_past_its_limit_on_one_side_only_inside_a_segment_is_refused():
    # from rest to 1.8 d / T at the end (quintic, a = 0 at both ends): the acceleration is >= 0 all
    # along and peaks inside; scaled to 1 + 1e-5 times ddq_max of joint 1
    T, z = 0.2, np.zeros(7)

    def seg(scale):
        d = scale * 0.208
        q0 = np.array(START_POSE)
        q1, v1 = q0.copy(), z.copy()
        q1[0] += d
        v1[0] = 1.8 * d / T
        return tr.make_segment(0.0, (q0, z, z), T, (q1, v1, z), tr.QUINTIC)

    taus = np.linspace(0.0, T, 20001)
    a = seg(1.0).sample_many(taus)[2][:, 0]
    assert a.min() > -1e-9 and a[0] == pytest.approx(0.0, abs=1e-9) and a[-1] == pytest.approx(0.0, abs=1e-9)
    scale = (1 + 1e-5) * FCI_LIMITS.ddq_max[0] / a.max()
    with pytest.raises(tr.TrajectoryError) as e:
        check([seg(scale)])
    assert str(e.value).startswith(f"panda_joint1 would need {FCI_LIMITS.ddq_max[0] * (1 + 1e-5):.4g} rad/s^2 at "
                                   f"{taus[np.argmax(a)]:.3f} s")
    check([seg(scale * (1 - 2e-5))])


def test_the_hull_bounds_a_polynomial():
    rng = np.random.default_rng(7)
    for _ in range(50):
        T = float(rng.uniform(1e-4, 3.0))
        P = rng.normal(size=(6, 7)) / T ** np.arange(6)[:, None]
        lo, hi = tr._hull(P, T)
        taus = np.linspace(0.0, T, 2001)
        values = (taus[:, None] ** np.arange(6)[None, :]) @ P
        assert np.all(values >= lo - 1e-12) and np.all(values <= hi + 1e-12)
        ends = values[[0, -1]]
        assert np.all(lo <= ends.min(axis=0) + 1e-12) and np.all(hi >= ends.max(axis=0) - 1e-12)
    # a line's hull is its two ends
    lo, hi = tr._hull(np.array([[1.0], [-2.0], [0.0], [0.0]]), 0.5)
    assert lo[0] == 0.0 and hi[0] == 1.0


def test_the_bernstein_matrix_converts_power_coefficients():
    np.testing.assert_allclose(tr._bernstein_matrix(3), [[1, 0, 0], [1, 0.5, 0], [1, 1, 1]], atol=0)
    np.testing.assert_allclose(tr._bernstein_matrix(4), [[1, 0, 0, 0], [1, 1 / 3, 0, 0], [1, 2 / 3, 1 / 3, 0],
                                                          [1, 1, 1, 1]], rtol=1e-15)
    rng = np.random.default_rng(3)
    for k in range(2, 7):
        n = k - 1
        q = rng.normal(size=k)
        b = tr._bernstein_matrix(k) @ q
        for s in rng.uniform(0.0, 1.0, 5):  # the Bernstein form is the same polynomial
            bern = sum(b[i] * math.comb(n, i) * s ** i * (1 - s) ** (n - i) for i in range(k))
            assert bern == pytest.approx(sum(q[j] * s ** j for j in range(k)), abs=1e-12)


def test_the_roots_inside_a_segment_are_the_real_ones_strictly_inside():
    # (tau - 0.2)(tau - 0.7)(tau - 1.5) and tau^2 + 1 (no real root) and 3 (none) and (tau - 0.4)
    cubic = np.polynomial.polynomial.polyfromroots([0.2, 0.7, 1.5])
    P = np.zeros((4, 4))
    P[:, 0] = cubic
    P[[0, 2], 1] = 1.0
    P[0, 2] = 3.0
    P[:2, 3] = [-0.4, 1.0]
    roots = tr._roots_inside([P], 1.0)
    np.testing.assert_allclose(roots, [0.2, 0.4, 0.7], atol=1e-12)
    # over (0, 0.2) only the end 0.2 is near: it is left out, or found within rounding of the end
    near_end = tr._roots_inside([P], 0.2)
    assert near_end.size <= 1 and np.all(np.abs(near_end - 0.2) < 1e-12)
    np.testing.assert_allclose(tr._roots_inside([P[:, :1], P[:, 3:]], 2.0), [0.2, 0.4, 0.7, 1.5], atol=1e-12)
    # a leading coefficient negligible against the rest: the degree drops (no root near 1e13)
    tiny = np.array([[-0.5], [1.0], [1e-14]])
    np.testing.assert_allclose(tr._roots_inside([tiny], 1.0), [0.5], atol=1e-12)
    assert tr._roots_inside([np.zeros((3, 2))], 1.0).size == 0
    assert tr._roots_inside([np.zeros((3, 0))], 1.0).size == 0
    # complex roots are not roots, even with their real part inside: (s - 0.5)^2 + 0.25
    assert tr._roots_inside([np.array([[0.5], [-1.0], [1.0]])], 1.0).size == 0
    # roots exactly at the ends are not inside: s and s - 1
    assert tr._roots_inside([np.array([[0.0, -1.0], [1.0, 1.0]])], 1.0).size == 0
    # a linear and a quartic one together (the linear one raised by (s - 2) twice, three times)
    quartic = np.polynomial.polynomial.polyfromroots([0.1, 0.3, 0.6, 0.9])
    both = [np.array([[-0.45], [1.0]]), quartic[:, None]]
    np.testing.assert_allclose(tr._roots_inside(both, 1.0), [0.1, 0.3, 0.45, 0.6, 0.9], atol=1e-9)


def test_polishing_moves_each_start_onto_its_own_polynomials_root():
    # rows (s - 0.3)(s - 0.5)(s - 0.9) and (s - 0.2)(s - 0.7)(s + 1), started 1e-3 off: three Newton steps
    # land within 1e-12 (on its own row's polynomial, not the other's)
    rows = np.array([np.polynomial.polynomial.polyfromroots(r) for r in ([0.3, 0.5, 0.9], [0.2, 0.7, -1.0])])
    C = rows[[0, 0, 0, 1, 1]]
    start = np.array([0.301, 0.499, 0.901, 0.199, 0.701])
    np.testing.assert_allclose(tr._polish(C, start), [0.3, 0.5, 0.9, 0.2, 0.7], atol=1e-12)
    # no step where the slope is 0 (the stationary point of (s - 0.5)^2 + 1), and none that raises |p|
    bowl = np.array([[1.25, -1.0, 1.0]])
    assert tr._polish(bowl, np.array([0.5]))[0] == 0.5
    np.testing.assert_array_equal(tr._polish(rows[:1], np.array([0.5])), [0.5])  # a root already: stays


def test_roots_of_several_degrees_and_empty_rows_together():
    # a zero row (a joint that does not move), a quadratic with two roots inside and a quartic
    quadratic = np.polynomial.polynomial.polyfromroots([0.2, 0.8])
    quartic = np.polynomial.polynomial.polyfromroots([0.1, 0.35, 0.6, 1.7])
    P = np.zeros((5, 3))
    P[:3, 1] = quadratic
    P[:, 2] = quartic
    np.testing.assert_allclose(tr._roots_inside([P], 1.0), [0.1, 0.2, 0.35, 0.6, 0.8], atol=1e-12)


def test_a_root_next_to_a_negligible_leading_coefficient_is_found_accurately():
    # (s - 0.49)(1 + 1e-11 s): the companion matrix alone put the root at 0.48999 (off by 1e-5)
    P = np.polynomial.polynomial.polymul([-0.49, 1.0], [1.0, 1e-11])[:, None]
    np.testing.assert_allclose(tr._roots_inside([P], 1.0), [0.49], atol=1e-13)


def test_an_almost_parabolic_overshoot_a_little_past_a_limit_is_refused():
    # 10 s from q (v = 1) back to q (v = -(1 + 1.4e-12)), cubic: its peak, 3.11e-8 rad past q_max (8 times the
    # slack), was missed when the companion matrix misplaced the root of the velocity by 0.6 ms
    hi = FCI_LIMITS.q_max[0]
    q = np.array(START_POSE)
    q[0] = hi - 2.5 + 3.11e-8
    v0, v1 = np.zeros(7), np.zeros(7)
    v0[0], v1[0] = 1.0, -(1 + 1.4e-12)
    seg = tr.make_segment(1.0, (q, v0, np.zeros(7)), 11.0, (q, v1, np.zeros(7)), tr.CUBIC)
    with pytest.raises(tr.TrajectoryError) as e:
        check([seg])
    assert str(e.value).startswith("panda_joint1 would reach 2.8973 rad at 6.000 s")


def test_refusals_name_the_worst_value_of_the_segment_and_when_relative_to_the_goal_start():
    # joint 4 too fast all along (the first instant of the worst: the start), in a segment starting 0.25 s after t_b
    vmax = FCI_LIMITS.dq_max[3]
    seg = _linear(0.2, 2 * vmax, t0=10.25)
    with pytest.raises(tr.TrajectoryError) as e:
        tr._check_motion([seg], J, FCI_LIMITS, 10.0, lambda k: tr._where(k, 0, 1))
    assert str(e.value) == (f"panda_joint4 would need {2 * vmax:.4g} rad/s at 0.250 s (from the current state to "
                            f"point 0), more than dq_max {vmax:g} rad/s")
    hi = FCI_LIMITS.q_max[6]
    q0 = np.array(START_POSE)
    q0[6] = hi - 0.05
    q1 = q0.copy()
    q1[6] = hi + 0.05
    seg = tr.make_segment(10.5, (q0, np.zeros(7), np.zeros(7)), 11.5, (q1, np.zeros(7), np.zeros(7)), tr.LINEAR)
    with pytest.raises(tr.TrajectoryError) as e:
        tr._check_motion([seg], J, FCI_LIMITS, 10.0, lambda k: tr._where(k, 0, 1))
    # the farthest beyond the limit: the end, 1.5 s after t_b (p passes hi at 1.0 s)
    text = str(e.value)
    assert text.startswith(f"panda_joint7 would reach {hi + 0.05:.6g} rad at 1.500 s "
                           "(from the current state to point 0)")
    assert text.endswith(f"outside the FCI limits [{FCI_LIMITS.q_min[6]:.4f}, {hi:.4f}] rad")
    amax = FCI_LIMITS.ddq_max[2]
    q0 = np.array(START_POSE)
    q1 = q0.copy()
    q1[2] += 3 * amax * 0.2 ** 2 / 6.0  # at rest to at rest over 0.2 s: a(0) = 6 d / T^2 = 3 amax
    seg = tr.make_segment(10.75, (q0, np.zeros(7), np.zeros(7)), 10.95, (q1, np.zeros(7), np.zeros(7)), tr.CUBIC)
    with pytest.raises(tr.TrajectoryError) as e:
        tr._check_motion([seg], J, FCI_LIMITS, 10.0, lambda k: tr._where(k, 0, 1))
    assert str(e.value).startswith(f"panda_joint3 would need {3 * amax:.4g} rad/s^2 at 0.750 s (from the current state")


# -- rebridge and goal tolerances, word for word -----------------------------------------------------

def test_a_late_rebridge_names_how_late_and_breaks_no_limit_silently():
    z = [0.0] * 7
    late = build([point(1.5, offset(-0.1, 3), z, z)], base=hold(0.0), now=0.5).trajectory
    with pytest.raises(tr.TrajectoryError) as e:
        tr.rebridge(late, hold(0.0), 2.25, J)
    assert e.value.code == tr.OLD_HEADER_TIMESTAMP
    assert str(e.value) == ("the trajectory reached the controller too late: its first point was due 0.250s ago "
                            "or is less than one cycle ahead")
    # the running trajectory is fast the other way: the new bridge would need more than ddq_max;
    # the refusal names the first point kept (point 1: point 0 was dropped as past)
    v = np.zeros(7)
    v[3] = 2.0
    running = tr.stop_trajectory(0.0, (offset(0.0), v, np.zeros(7)))
    spliced = build([point(0.0, offset(0.0), z, z), point(1.0, offset(-0.1, 3), z, z)], base=hold(0.0), now=0.0)
    assert spliced.trajectory.bridge[4] == 1
    with pytest.raises(tr.TrajectoryError) as e:
        tr.rebridge(spliced.trajectory, running, 0.9, J)
    assert e.value.code == tr.INVALID_GOAL
    assert str(e.value).startswith("panda_joint4 would need ")
    assert " s (from the current state to point 1), more than " in str(e.value)


def test_a_rebridged_trajectory_keeps_all_its_waypoints_and_can_be_rebridged_again():
    z = [0.0] * 7
    qs = [offset(0.05, 2), offset(0.1, 2), offset(0.12, 2)]
    late = build([point(1.0 + k, q, z, z) for k, q in enumerate(qs)], base=hold(0.0), now=0.0).trajectory
    moved = tr.rebridge(late, hold(0.0), 0.2, J)
    assert moved.bridge[0] == 0
    again = tr.rebridge(moved, moved, 0.5, J)
    for traj in (moved, again):
        for k, q in enumerate(qs):
            np.testing.assert_allclose(traj.state_at(1.0 + k)[0], q, atol=1e-12)
        np.testing.assert_allclose(traj.state_at(1.5)[0], late.state_at(1.5)[0], atol=1e-12)
    for k in range(3):
        np.testing.assert_allclose(again.state_at(0.5)[k], moved.state_at(0.5)[k], atol=1e-9)


def test_bad_tolerances_are_invalid_goals_word_for_word():
    base = tr.Tolerances.default(7)
    with pytest.raises(tr.TrajectoryError) as e:
        tr.goal_tolerances(base, [], [NS(name="panda_joint2", position=float("nan"), velocity=0.0, acceleration=0.0)],
                           None, J)
    assert e.value.code == tr.INVALID_GOAL and str(e.value) == "goal_tolerance of panda_joint2: position is nan"
    with pytest.raises(tr.TrajectoryError) as e:
        tr.goal_tolerances(base, [], [], dur(float("inf")), J)
    assert e.value.code == tr.INVALID_GOAL and str(e.value) == "goal_time_tolerance is inf"
    with pytest.raises(tr.TrajectoryError) as e:
        tr.goal_tolerances(base, [NS(position=0.1, velocity=0.0, acceleration=0.0)], [], None, J)
    assert e.value.code == tr.INVALID_GOAL and str(e.value).startswith("path_tolerance names joint None, not one of")


# -- the small pieces, at their edges -------------------------------------------------------------

def test_values_that_are_not_numbers_are_invalid_goals_naming_the_point_and_field():
    for bad in (["0.1"] * 7, [None] * 7, [True] * 7):
        with pytest.raises(tr.TrajectoryError) as e:
            build([point(1.0, bad)])
        assert e.value.code == tr.INVALID_GOAL
        assert str(e.value).startswith("point 0: positions must be numbers, got ")
    with pytest.raises(tr.TrajectoryError, match="point 1: velocities must be numbers"):
        build([point(1.0, offset(0.01)), point(2.0, offset(0.02), ["fast"] * 7)])
    # numpy's numbers are numbers
    build([point(1.0, [np.float64(x) for x in offset(0.01)], [np.int64(0)] * 7)])


def test_the_pid_integral_is_clamped_below_too():
    pid = tr.JointPid([1.0] * 7, [10.0] * 7, [2.0] * 7, [0.5] * 7)
    e, de = -np.ones(7), np.full(7, -0.1)
    for _ in range(1000):
        out = pid.compute(e, de, 1e-3)
    np.testing.assert_allclose(out, -1.0 - 0.5 - 0.2)


def test_sampling_past_the_end_of_a_late_segment_holds_its_end_state():
    z = np.zeros(7)
    seg = tr.make_segment(5.0, (offset(0.0), z, z), 6.0, (offset(0.1), z, z), tr.CUBIC)
    p, v, a = np.empty(7), np.empty(7), np.empty(7)
    for t in (6.5, 8.0, 11.0, 11.5):  # past t1, some of it before t1 + t0
        seg.sample_into(t, p, v, a)
        np.testing.assert_allclose(p, offset(0.1), atol=1e-12)
        np.testing.assert_allclose(v, 0.0, atol=1e-12)


def test_loop_sampling_reaches_the_last_segment_and_writes_the_acceleration():
    z = np.zeros(7)
    v = z.copy()
    v[4] = 0.1
    # cubic segments: the acceleration jumps at t = 1 (each side its own), so the sample at exactly
    # 1.0 must come from the second segment, as state_at's does
    first = tr.make_segment(0.0, (offset(0.0), z, z), 1.0, (offset(0.05, 4), v, z), tr.CUBIC)
    second = tr.make_segment(1.0, (offset(0.05, 4), v, z), 2.0, (offset(0.08, 4), z, z), tr.CUBIC)
    assert not np.allclose(first.sample(1.0)[2], second.sample(1.0)[2])
    traj = tr.Trajectory([first, second])  # the last segment moves (no hold after it)
    assert not traj.is_hold()
    p, vel, acc = np.empty(7), np.empty(7), np.full(7, np.nan)
    for t in np.linspace(0.0, 2.0, 41):
        traj.sample_into(float(t), p, vel, acc)
        ref = traj.state_at(float(t))
        for got, want in zip((p, vel, acc), ref):
            np.testing.assert_allclose(got, want, atol=1e-12)


def test_default_tolerances_have_no_goal_time_and_a_lone_moving_segment_is_no_hold():
    assert tr.Tolerances.default(7).goal_time == 0.0
    z = np.zeros(7)
    seg = tr.make_segment(0.0, (offset(0.0), z, z), 1.0, (offset(0.1), z, z), tr.LINEAR)
    assert not tr.Trajectory([seg]).is_hold()
    assert tr.hold_trajectory(0.0, START_POSE).is_hold()


def test_segment_kinds_follow_the_point_before_too():
    v = [0.0] * 7
    v[2] = 0.05
    a = [0.0] * 7
    a[2] = 0.01
    # point 0 positions only, points 1 and 2 with velocities (and 2 with accelerations, 1 without)
    traj = build([point(1.0, offset(0.01, 2)), point(2.0, offset(0.05, 2), v), point(3.0, offset(0.1, 2), v, a)],
                 now=0.0).trajectory
    kinds = [s.kind for s in traj.segments[traj.bridge[0]:]]
    assert kinds[:3] == [tr.LINEAR, tr.LINEAR, tr.CUBIC]
    # all three with velocities, 1 and 2 with accelerations too: quintic from 1 to 2
    traj = build([point(1.0, offset(0.01, 2), v), point(2.0, offset(0.05, 2), v, a), point(3.0, offset(0.1, 2), v, a)],
                 now=0.0).trajectory
    kinds = [s.kind for s in traj.segments[traj.bridge[0]:]]
    assert kinds[:3] == [tr.CUBIC, tr.CUBIC, tr.QUINTIC]


def test_waypoints_on_the_limits_are_allowed_and_beyond_by_more_than_rounding_refused():
    hi, lo = np.array(FCI_LIMITS.q_max), np.array(FCI_LIMITS.q_min)
    near_hi = np.array(START_POSE)
    near_hi[0] = hi[0]
    wp = tr.parse_trajectory(msg([point(10.0, near_hi)]), J)
    tr._check_waypoints(wp, J, FCI_LIMITS)
    near_lo = np.array(START_POSE)
    near_lo[0] = lo[0]
    tr._check_waypoints(tr.parse_trajectory(msg([point(10.0, near_lo)]), J), J, FCI_LIMITS)
    for scale, ok in ((1.0, True), (1 + 0.5e-9, True), (1 + 5e-9, False)):
        v = np.zeros(7)
        v[1] = FCI_LIMITS.dq_max[1] * scale
        acc = np.zeros(7)
        acc[2] = FCI_LIMITS.ddq_max[2] * scale
        for pt in (point(10.0, START_POSE, v), point(10.0, START_POSE, np.zeros(7), acc)):
            if ok:
                tr._check_waypoints(tr.parse_trajectory(msg([pt]), J), J, FCI_LIMITS)
            else:
                with pytest.raises(tr.TrajectoryError, match="is beyond"):
                    tr.parse_trajectory(msg([pt]), J)  # parsing checks the waypoints


def test_seconds_of_numbers_and_of_durations():
    assert tr._seconds(2.5) == 2.5 and tr._seconds(3) == 3.0
    assert tr._seconds(dur(1.5)) == 1.5


def test_where_names_the_braking_tail():
    assert tr._where(0, 2, 5) == "(from the current state to point 2)"
    assert tr._where(2, 2, 5) == "(from point 3 to point 4)"
    assert tr._where(3, 2, 5) == "(braking to rest after the last point)"


def test_violations_report_desired_minus_actual_and_skip_zero_tolerances():
    tol = tr.Tolerances.default(7)
    tol = tr.goal_tolerances(tol, [NS(name="panda_joint3", position=0.1, velocity=0.2, acceleration=0.0)],
                             [NS(name="panda_joint5", position=0.01, velocity=0.05, acceleration=0.0)], None, J)
    q_d, dq_d = np.full(7, 1.0), np.zeros(7)
    q, dq = q_d.copy(), dq_d.copy()
    q[2] = 1.3
    assert tr.path_violation(tol, q_d, dq_d, q, dq) == (2, "position", pytest.approx(-0.3), 0.1)
    q[2] = 1.0
    dq[2] = 0.5
    assert tr.path_violation(tol, q_d, dq_d, q, dq) == (2, "velocity", pytest.approx(-0.5), 0.2)
    # at the goal: velocity against rest (error = -dq); a joint with tolerance 0 is not checked
    dq = np.zeros(7)
    dq[4] = 0.2
    dq[0] = 5.0  # panda_joint1 far from rest, but its goal_velocity tolerance is 0: not checked
    tol0 = tr.Tolerances(**{k: getattr(tol, k) for k in ("path_position", "path_velocity", "path_acceleration",
                                                          "goal_position", "goal_acceleration")},
                         goal_velocity=np.array([0.0, 0, 0, 0, 0.05, 0, 0]), goal_time=0.0)
    assert tr.goal_violation(tol0, q_d, q_d, dq) == (4, "velocity", pytest.approx(-0.2), 0.05)


def test_segment_and_joint_name_errors_word_for_word():
    z = np.zeros(7)
    with pytest.raises(ValueError) as e:
        tr.make_segment(1.0, (offset(0.0), z, z), 1.0, (offset(0.1), z, z), tr.CUBIC)
    assert str(e.value) == "segment duration must be > 0, got 0.0"
    with pytest.raises(ValueError) as e:
        tr.make_segment(0.0, (offset(0.0), z, z), 1.0, (offset(0.1), z, z), "spline")
    assert str(e.value) == "unknown segment kind 'spline'"
    with pytest.raises(tr.TrajectoryError) as e:
        tr.match_joints(J[:6] + [7], J)
    assert e.value.code == tr.INVALID_JOINTS
    assert str(e.value) == f"joint_names must be strings, got {J[:6] + [7]!r}"
    with pytest.raises(tr.TrajectoryError) as e:
        tr.match_joints(J + [J[0]], J)  # repeated only: nothing missing, nothing unknown
    assert e.value.code == tr.INVALID_JOINTS and "repeated ['panda_joint1']" in str(e.value)
    with pytest.raises(tr.TrajectoryError) as e:
        tr.match_joints(J[:6] + ["elbow"], J)
    assert str(e.value) == ("Joints on incoming goal don't match the controller joints: missing ['panda_joint7'], "
                            f"unknown ['elbow'] (the controller's joints: {J})")


def test_an_acceleration_refusal_names_the_largest_acceleration_needed():
    # cubic from rest with p1 - p0 = v1 T / 3: a(0) = 0, a(T) = 2 v1 / T = 20 rad/s^2, linear in
    # between: past ddq_max (10 rad/s^2 for joint 3) from the middle on, the most at the end
    T, v1 = 0.2, 2.0
    q0 = np.array(START_POSE)
    q1 = q0.copy()
    q1[2] += v1 * T / 3
    vel = np.zeros(7)
    vel[2] = v1
    seg = tr.make_segment(10.75, (q0, np.zeros(7), np.zeros(7)), 10.75 + T, (q1, vel, np.zeros(7)), tr.CUBIC)
    with pytest.raises(tr.TrajectoryError) as e:
        tr._check_motion([seg], J, FCI_LIMITS, 10.0, lambda k: tr._where(k, 0, 1))
    assert str(e.value).startswith("panda_joint3 would need 20 rad/s^2 at 0.950 s (from the current state")


def test_a_stop_at_rest_holds_the_position_it_was_given():
    p = offset(0.2, 5)
    stop = tr.stop_trajectory(3.0, (p, np.zeros(7), np.zeros(7)))
    assert stop.is_hold()
    np.testing.assert_array_equal(stop.state_at(3.0)[0], p)
    np.testing.assert_array_equal(stop.state_at(9.0)[0], p)


def test_a_stop_keeps_its_limits_everywhere_not_only_at_samples():
    # 300 random states (speeds and accelerations up to the limits): densely sampled, every stop's
    # |a|, |v| (to max(dq_max, |v0|)) and instantaneous jerk keep their limits
    rng = np.random.default_rng(0)
    vm, am, jm = (np.asarray(x) for x in (FCI_LIMITS.dq_max, FCI_LIMITS.ddq_max, FCI_LIMITS.dddq_max))
    random = [(rng.uniform(-1, 1, 7) * vm * rng.uniform(0, 1), rng.uniform(-1, 1, 7) * am * rng.uniform(0, 1))
              for _ in range(300)]
    # slow and already braking: the jerk at the stop's end decides (T^2 |j(T)| = |6 v - 3 a T|)
    braking = [(np.full(7, v), -am * x) for v, x in ((0.01, 0.2), (0.03, 0.2), (0.03, 0.5))]
    for v, a in braking + random:
        seg = tr.stop_trajectory(0.0, (START_POSE, v, a)).segments[0]
        taus = np.linspace(0.0, seg.duration, 4001)
        _, vs, acc = seg.sample_many(taus)
        jerk = (taus[:, None] ** np.arange(3)[None, :]) @ (seg.ddc[1:] * np.array([1.0, 2.0, 3.0])[:, None])
        assert np.all(np.abs(acc) <= am * (1 + 1e-9))
        assert np.all(np.abs(vs) <= np.maximum(vm, np.abs(v)) * (1 + 1e-9))
        assert np.all(np.abs(jerk) <= jm * (1 + 1e-9)), (v, a, np.max(np.abs(jerk) / jm))


def test_a_stop_is_the_first_duration_of_its_search_that_keeps_the_limits():
    # the duration before it on the grid (10 % shorter) breaks a limit somewhere: densely sampled
    rng = np.random.default_rng(1)
    vm, am, jm = (np.asarray(x) for x in (FCI_LIMITS.dq_max, FCI_LIMITS.ddq_max, FCI_LIMITS.dddq_max))
    shorter_ones = 0
    # also states where the jerk at the ends decides: slow, not accelerating (where 6 |v| / T^2 is that jerk
    # exactly), and at rest accelerating
    slow = [(np.full(7, x), np.zeros(7)) for x in (1e-3, 3e-3, 0.01, 0.02, 0.05)]
    accelerating = [(np.zeros(7), am * x) for x in (0.1, 0.5, 1.0)]
    # v = -a T / 2 at T = 6 |a| / jmax: both ends' jerk exactly dddq_max there (the bound is tight)
    accelerating += [(-3.0 * am * x * np.abs(am * x) / jm, am * x) for x in (0.3, 0.6, 1.0)]
    random = [(rng.uniform(-1, 1, 7) * vm * rng.uniform(0, 1), rng.uniform(-1, 1, 7) * am * rng.uniform(0, 1))
              for _ in range(200)]
    for v, a in slow + accelerating + random:
        T = tr.stop_trajectory(0.0, (START_POSE, v, a)).segments[0].duration
        T0 = max(float(np.max(np.abs(v) / am)), 1e-3)
        if T < T0 * 1.05:
            continue  # the first duration tried: nothing shorter was
        shorter_ones += 1
        Ts = T / 1.1
        p = np.asarray(START_POSE)
        seg = tr.make_segment(0.0, (p, v, a), Ts, (p + v * 0.5 * Ts, np.zeros(7), np.zeros(7)), tr.QUINTIC)
        taus = np.linspace(0.0, Ts, 8001)
        _, vs, acc = seg.sample_many(taus)
        jerk = (taus[:, None] ** np.arange(3)[None, :]) @ (seg.ddc[1:] * np.array([1.0, 2.0, 3.0])[:, None])
        worst = max(np.max(np.abs(acc) / am), np.max(np.abs(vs) / np.maximum(vm, np.abs(v))),
                    np.max(np.abs(jerk) / jm))
        assert worst > 1.0, (v, a, T, worst)
    assert shorter_ones > 100


def test_no_stop_shorter_than_the_jerk_bound_keeps_the_jerk_at_its_ends():
    # what lets the search skip durations unbuilt: under max(6 |a| / jmax, sqrt(6 |v| / jmax)) the jerk at
    # one end of the stop is above dddq_max (for a = 0 the bound is the jerk at both ends exactly)
    rng = np.random.default_rng(4)
    jm = np.asarray(FCI_LIMITS.dddq_max)
    for _ in range(300):
        v = rng.uniform(-1, 1, 7) * np.asarray(FCI_LIMITS.dq_max) * rng.uniform(0, 1) ** 3
        a = rng.uniform(-1, 1, 7) * np.asarray(FCI_LIMITS.ddq_max) * rng.uniform(0, 1) ** 3 * (rng.uniform() < 0.7)
        T_j = max(np.max(6 * np.abs(a) / jm), math.sqrt(np.max(6 * np.abs(v) / jm)))
        T = T_j * 0.999
        p = np.asarray(START_POSE)
        seg = tr.make_segment(0.0, (p, v, a), T, (p + v * 0.5 * T, np.zeros(7), np.zeros(7)), tr.QUINTIC)
        ends = np.array([0.0, T])[:, None] ** np.arange(3)[None, :]
        jerk = ends @ (seg.ddc[1:] * np.array([1.0, 2.0, 3.0])[:, None])
        assert np.max(np.abs(jerk) / jm) > 1.0


@pytest.mark.parametrize("v_scale", [0.3, 0.9])
def test_a_stops_duration_is_on_the_documented_grid(v_scale):
    # searched upward from max |v| / ddq_max in steps of 10 %: the duration is that times 1.1^k
    v = np.array(FCI_LIMITS.dq_max) * v_scale
    stop = tr.stop_trajectory(0.0, (START_POSE, v, np.zeros(7)))
    T0 = float(np.max(np.abs(v) / np.array(FCI_LIMITS.ddq_max)))
    k = math.log(stop.segments[0].duration / T0) / math.log(1.1)
    assert abs(k - round(k)) < 1e-9 and round(k) >= 0
