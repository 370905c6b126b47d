"""Motion math on an ideal plant: closed-form durations, property tests, Ruckig bounds."""

import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from franka_robot_controller_pi.controllers.motion import (
    ConstantVelocityStepper,
    CosineMotion,
    JerkLimitedGenerator,
    TrapezoidProfile,
    VelocityRamp,
    fci_safe_limits,
    plan_trapezoid,
    rest_to_rest_duration,
)
from franka_robot_controller_pi.panda.limits import FCI_LIMITS, START_POSE

DT = 1e-3
ACC = np.array(FCI_LIMITS.ddq_max) / 15.0
QMIN, QMAX = np.array(FCI_LIMITS.q_min), np.array(FCI_LIMITS.q_max)
DQMAX = np.array(FCI_LIMITS.dq_max)
PROPS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
REL = 1e-9  # relative slack for float rounding in the bounds


def run_profile(profile, max_steps=200_000, dt=DT):
    qs, vs = [], []
    for _ in range(max_steps):
        q, v = profile.step(dt)
        qs.append(q)
        vs.append(v)
        if profile.done:
            break
    return np.array(qs), np.array(vs)


def finish_steps(qs, goal):
    """Per joint: the 1-based step from which the command stays exactly at the goal."""
    out = []
    for j in range(qs.shape[1]):
        off = np.flatnonzero(qs[:, j] != goal[j])
        out.append(0 if off.size == 0 else off[-1] + 2)
    return np.array(out)


# -- trapezoid: closed form ------------------------------------------------------------------

CASES = [
    # joint, distance (rad), speed (rad/s): trapezoid and triangle cases
    (0, math.radians(15), math.radians(10)),
    (1, math.radians(-15), math.radians(10)),
    (3, math.radians(15), math.radians(5)),
    (5, math.radians(-15), math.radians(3)),
    (0, math.radians(90), 2.0),  # triangle: 1.571 < 2^2/1
    (2, 0.01, 0.5),  # triangle
    (6, 1.0, 2.61),  # triangle
    (4, 2.0, 0.3),
    (1, 1e-4, 1.0),  # tiny triangle, shorter than a few periods
]


@pytest.mark.parametrize("joint,dist,speed", CASES)
def test_trapezoid_duration_matches_closed_form(joint, dist, speed):
    p = TrapezoidProfile(ACC)
    q0 = np.clip(START_POSE, QMIN, QMAX)
    p.reset(q0)
    goal = q0.copy()
    goal[joint] += dist
    p.set_goal([goal[joint]], [speed], [joint])
    T = rest_to_rest_duration(dist, speed, ACC[joint])
    a, v = ACC[joint], speed
    expected = abs(dist) / v + v / a if abs(dist) >= v * v / a else 2 * math.sqrt(abs(dist) / a)
    assert T == pytest.approx(expected, rel=1e-12)
    assert p.durations()[joint] == pytest.approx(T, rel=1e-9, abs=1e-12)
    qs, vs = run_profile(p)
    steps = finish_steps(qs, goal)[joint]
    assert T - 1e-9 <= steps * DT <= T + DT + 1e-9
    assert qs[-1, joint] == goal[joint] and vs[-1, joint] == 0.0
    # other joints never move
    others = [j for j in range(7) if j != joint]
    assert np.all(qs[:, others] == q0[others])


def test_trapezoid_several_joints_independent():
    p = TrapezoidProfile(ACC)
    q0 = np.deg2rad([0, -45, 0, -60, 0, 90, 45])
    p.reset(q0)
    d = np.deg2rad([15, -15, 15, 15, 15, -15, -15])
    v = np.deg2rad([10, 10, 5, 3, 10, 5, 3])
    p.set_goal(q0 + d, v)
    qs, _ = run_profile(p)
    steps = finish_steps(qs, q0 + d)
    for j in range(7):
        T = rest_to_rest_duration(d[j], v[j], ACC[j])
        assert T - 1e-9 <= steps[j] * DT <= T + DT + 1e-9, j


def test_trapezoid_variable_period_lands_on_goal():
    rng = np.random.default_rng(3)
    p = TrapezoidProfile(ACC)
    p.reset(np.zeros(7))
    p.set_goal(np.full(7, 0.3), np.full(7, 0.4))
    t, n = 0.0, 0
    while not p.done and n < 100000:
        dt = rng.uniform(0.5e-3, 1.5e-3)
        q, v = p.step(dt)
        t += dt
        n += 1
    assert np.all(q == 0.3) and np.all(v == 0.0)
    T = max(rest_to_rest_duration(0.3, 0.4, a) for a in ACC)
    assert T <= t <= T + 1.5e-3


def test_trapezoid_jerk_seen_at_1ms_is_bounded():
    """Sampled at 1 ms, a switch +a -> -a inside a period shows as a jerk of at most
    1.5 a / 1 ms (the triangular kernel of the second difference moves 3/4 of its mass)."""
    p = TrapezoidProfile(ACC)
    p.reset(np.zeros(7))
    p.set_goal(np.full(7, 0.05), np.full(7, 2.0))  # triangles
    qs, _ = run_profile(p)
    qs = np.vstack([np.zeros((3, 7)), qs, np.repeat(qs[-1:], 3, axis=0)])
    jerk = np.diff(qs, 3, axis=0) / DT**3
    assert np.all(np.abs(jerk) <= 1.5 * ACC / DT * (1 + 1e-6) + 1e-6)
    assert np.abs(jerk).max(axis=0).min() > 1.2 * ACC.min() / DT  # the bound is nearly tight


# -- trapezoid: properties ----------------------------------------------------------------------

joint_st = st.integers(0, 6)


@st.composite
def motions(draw):
    j = draw(joint_st)
    q0 = draw(st.floats(QMIN[j], QMAX[j]))
    changes = draw(
        st.lists(
            st.tuples(
                st.floats(QMIN[j], QMAX[j]),  # goal
                st.floats(0.05, float(DQMAX[j])),  # speed
                st.integers(0, 500),  # periods before the next change
            ),
            min_size=1,
            max_size=4,
        )
    )
    return j, q0, changes


def check_goal_segment(j, a, speed, goal, q_start, v_start, qs, vs, complete, dt=DT):
    """Properties of one goal's segment of samples (qs, vs start after the goal change)."""
    tol_q = 1e-12 + 1e-12 * abs(goal)
    # speed: never above max(desired, initial), and never increasing while above desired
    vmag = np.abs(vs)
    assert np.all(vmag <= max(speed, abs(v_start)) * (1 + REL) + 1e-12)
    above = vmag[:-1] > speed * (1 + REL)
    assert np.all(np.diff(vmag)[above] <= 1e-12)
    # acceleration from the commanded velocity and from the commanded positions
    v_all = np.concatenate([[v_start], vs])
    assert np.all(np.abs(np.diff(v_all)) <= a * dt * (1 + 1e-6) + 1e-12)
    # no overshoot: if the goal could be reached without passing it, it is never passed;
    # in any case, once the final approach begins the approach is monotone and does not pass.
    r0 = goal - q_start
    s = np.sign(r0)
    feasible = v_start == 0.0 or (r0 * v_start > 0 and v_start**2 / (2 * a) <= abs(r0) * (1 - 1e-6))
    if feasible and s != 0:
        assert np.all(s * (goal - qs) >= -tol_q)
        assert np.all(s * np.diff(np.concatenate([[q_start], qs])) >= -tol_q)
    sign_v = np.sign(vs)
    nz = np.flatnonzero(sign_v != 0)
    if complete and nz.size:
        s_final = sign_v[nz[-1]]
        flips = np.flatnonzero(sign_v[nz] != s_final)
        start = nz[flips[-1]] + 1 if flips.size else 0
        tail = qs[start:]
        assert np.all(s_final * (goal - tail) >= -tol_q)
        assert np.all(s_final * np.diff(tail) >= -tol_q)


@PROPS
@given(motions(), st.sampled_from([1e-3, 4e-3]))
def test_trapezoid_properties_with_goal_changes(m, dt):
    """Random goals, speeds and goal changes mid-motion (periods of 1 ms and, to keep the
    long motions fast, 4 ms: the properties hold for any period)."""
    j, q0, changes = m
    p = TrapezoidProfile(ACC)
    start = np.clip(START_POSE, QMIN, QMAX)
    start[j] = q0
    p.reset(start)
    a = ACC[j]
    for i, (goal, speed, hold) in enumerate(changes):
        q_start, v_start = p.q[j], p.v[j]
        p.set_goal([goal], [speed], [j])
        last = i == len(changes) - 1
        qs, vs = [], []
        for _ in range(200_000 if last else hold):
            q, v = p.step(dt)
            qs.append(q[j])
            vs.append(v[j])
            if p.done:
                break
        if not qs:
            continue
        qs, vs = np.array(qs), np.array(vs)
        check_goal_segment(j, a, speed, goal, q_start, v_start, qs, vs, complete=last, dt=dt)
        # positions stay inside the limits except by an unavoidable braking overshoot
        assert np.all(qs >= QMIN[j] - v_start**2 / (2 * a) - 1e-9)
        assert np.all(qs <= QMAX[j] + v_start**2 / (2 * a) + 1e-9)
    assert p.done
    assert p.q[j] == changes[-1][0] and p.v[j] == 0.0
    # the last goal's remaining duration is that of a fresh plan from the change state
    # (checked implicitly by termination); the untouched joints never moved
    others = [k for k in range(7) if k != j]
    assert np.all(p.q[others] == start[others])


@PROPS
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
    st.lists(st.floats(0.05, 2.0), min_size=7, max_size=7),
)
def test_trapezoid_fd_acceleration_and_speed_from_rest(d, speeds):
    """What the FCI differentiates: backward differences of the commanded position."""
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    goal = np.clip(q0 + np.array(d), QMIN, QMAX)
    p = TrapezoidProfile(ACC)
    p.reset(q0)
    p.set_goal(goal, speeds)
    qs, _ = run_profile(p)
    qs = np.vstack([q0, qs, qs[-1]])
    v_fd = np.diff(qs, axis=0) / DT
    a_fd = np.diff(v_fd, axis=0) / DT
    assert np.all(np.abs(v_fd) <= np.array(speeds) * (1 + 1e-6) + 1e-9)
    assert np.all(np.abs(a_fd) <= ACC * (1 + 1e-6) + 1e-6)
    assert np.all(qs[-1] == goal)


def test_goal_behind_the_joint_brakes_and_reverses():
    p = TrapezoidProfile(ACC)
    p.reset(np.zeros(7))
    p.set_goal([1.0], [0.5], [0])
    for _ in range(1500):  # cruising at 0.5 rad/s
        p.step(DT)
    assert p.v[0] == pytest.approx(0.5)
    q_change = p.q[0]
    p.set_goal([0.2], [0.5], [0])  # behind the joint
    qs, vs = run_profile(p)
    a = ACC[0]
    assert qs[:, 0].max() <= q_change + 0.5**2 / (2 * a) + 1e-9  # braked at a
    assert np.all(np.abs(np.diff(np.concatenate([[0.5], vs[:, 0]]))) <= a * DT * (1 + 1e-9))
    assert qs[-1, 0] == 0.2 and vs[-1, 0] == 0.0


def test_lower_speed_mid_motion_slows_down_at_a():
    p = TrapezoidProfile(ACC)
    p.reset(np.zeros(7))
    p.set_goal([2.5], [1.0], [0])
    for _ in range(2000):
        p.step(DT)
    assert p.v[0] == pytest.approx(1.0)
    p.set_goal([2.5], [0.2], [0])
    _, vs = run_profile(p)
    dv = np.diff(np.concatenate([[1.0], vs[:, 0]]))
    assert np.all(np.abs(dv) <= ACC[0] * DT * (1 + 1e-9))
    assert np.all(np.diff(vs[:, 0]) <= 1e-12)  # never speeds up again
    assert np.sum(np.isclose(vs[:, 0], 0.2)) > 100  # cruises at the new speed


def test_plan_trapezoid_rejects_bad_limits():
    with pytest.raises(ValueError):
        plan_trapezoid(0.0, 0.0, 1.0, 0.0, 1.0)
    with pytest.raises(ValueError):
        TrapezoidProfile(np.zeros(7))


# -- synchronize ----------------------------------------------------------------------------------


@PROPS
@given(
    st.lists(st.floats(-1.2, 1.2), min_size=7, max_size=7),
    st.lists(st.floats(0.05, 2.0), min_size=7, max_size=7),
)
def test_synchronized_joints_finish_together(d, speeds):
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    goal = np.clip(q0 + np.array(d), QMIN, QMAX)
    p = TrapezoidProfile(ACC, synchronize=True)
    p.reset(q0)
    p.set_goal(goal, speeds)
    qs, vs = run_profile(p)
    moving = np.abs(goal - q0) > 1e-6
    steps = finish_steps(qs, goal)
    if moving.sum() > 1:
        assert steps[moving].max() - steps[moving].min() <= 1
    slowest = max(rest_to_rest_duration(goal[j] - q0[j], speeds[j], ACC[j]) for j in range(7))
    assert steps.max() * DT <= slowest + DT + 1e-9
    assert np.all(np.abs(vs) <= np.array(speeds) * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(np.diff(vs, axis=0)) <= ACC * DT * (1 + 1e-9) + 1e-12)
    assert np.all(qs[-1] == goal)


@PROPS
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
    st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
    st.integers(1, 800),
)
def test_synchronized_goal_change_mid_motion(d1, d2, hold):
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    p = TrapezoidProfile(ACC, synchronize=True)
    p.reset(q0)
    p.set_goal(np.clip(q0 + np.array(d1), QMIN, QMAX), np.full(7, 0.8))
    for _ in range(hold):
        p.step(DT)
    goal = np.clip(q0 + np.array(d2), QMIN, QMAX)
    v_before = p.v.copy()
    p.set_goal(goal, np.full(7, 0.8))
    qs, vs = run_profile(p)
    assert np.all(qs[-1] == goal)
    assert np.all(np.abs(np.diff(np.vstack([v_before, vs]), axis=0)) <= ACC * DT * (1 + 1e-6) + 1e-12)
    steps = finish_steps(qs, goal)
    moving = (np.abs(goal - q0) > 1e-3) | (v_before != 0)
    # a moving joint that must brake exactly onto its goal cannot be stretched; otherwise together
    if moving.sum() > 1:
        spread = steps[moving].max() - steps[moving].min()
        exact_stop = np.isclose(v_before**2 / (2 * ACC), np.abs(goal - (qs[0] - vs[0] * DT)), rtol=1e-3)
        assert spread <= 1 or np.any(exact_stop)


# -- velocity ramp --------------------------------------------------------------------------------


def run_ramp(ramp, q0, steps, dt=DT):
    q = np.array(q0, dtype=float)
    qs, vs = [], []
    for _ in range(steps):
        v = ramp.step(q, dt)
        q = q + v * dt  # ideal velocity-controlled plant
        qs.append(q.copy())
        vs.append(v)
    return np.array(qs), np.array(vs)


@PROPS
@given(st.integers(0, 6), st.floats(0.01, 1.0), st.floats(0.01, 2.0), st.booleans())
def test_velocity_duration_within_one_period_plus_ramp(j, speed, duration, negative):
    v_cmd = -speed if negative else speed
    ramp = VelocityRamp(ACC)
    q0 = (QMIN + QMAX) / 2  # room for the motion: no limit braking here
    room = (QMAX[j] - QMIN[j]) / 2 - 0.1
    speed = min(speed, math.sqrt(ACC[j] * room / 2))
    v_cmd = -speed if negative else speed
    duration = min(duration, (room - speed**2 / ACC[j]) / speed)
    ramp.set_command([v_cmd], [duration], [j])
    qs, vs = run_ramp(ramp, q0, int((duration + speed / ACC[j]) / DT) + 500)
    v = vs[:, j]
    nonzero = np.flatnonzero(v != 0.0)
    t_motion = (nonzero[-1] + 1) * DT
    reached = min(speed, ACC[j] * duration)  # short commands end before the ramp-up does
    assert duration + reached / ACC[j] - DT - 1e-9 <= t_motion <= duration + speed / ACC[j] + DT + 1e-9
    assert np.all(v[nonzero[-1] + 1 :] == 0.0)  # exactly zero, no 1e-6 hack
    assert np.all(np.abs(np.diff(np.concatenate([[0.0], v]))) <= ACC[j] * DT * (1 + 1e-9))
    assert np.all(np.abs(v) <= speed + 1e-12)
    assert not ramp.limited.any()
    if duration >= speed / ACC[j]:  # ramp-up loss = ramp-down gain: travel = v * duration
        assert qs[-1, j] - q0[j] == pytest.approx(v_cmd * duration, abs=2 * speed * DT)
    others = [k for k in range(7) if k != j]
    assert np.all(vs[:, others] == 0.0)


def test_velocity_new_message_replaces_running_command():
    ramp = VelocityRamp(ACC)
    q0 = np.deg2rad([0, 0, 0, -90, 0, 90, 0])
    ramp.set_command([0.5, 0.3], [5.0, 5.0], [0, 1])
    _, vs1 = run_ramp(ramp, q0, 1000)
    assert vs1[-1, 0] == pytest.approx(0.5) and vs1[-1, 1] == pytest.approx(0.3)
    ramp.set_command([-0.5], [2.0], [0])  # joint 1 reverses; joint 2 keeps its command
    _, vs2 = run_ramp(ramp, q0, 3000)
    v = np.concatenate([vs1[:, 0], vs2[:, 0]])
    assert np.all(np.abs(np.diff(v)) <= ACC[0] * DT * (1 + 1e-9))
    assert vs2[:, 0].min() == pytest.approx(-0.5)
    assert vs2[-1, 0] == 0.0
    assert vs2[-1, 1] == pytest.approx(0.3)


@PROPS
@given(st.integers(0, 6), st.floats(0.05, 2.0), st.floats(0.0, 1.0), st.booleans())
def test_velocity_limit_braking_stops_inside_the_limits(j, speed, gap0, up):
    margin = 0.03
    ramp = VelocityRamp(ACC, margin=margin)
    q0 = np.clip(np.deg2rad([0, 0, 0, -90, 0, 90, 0]), QMIN + 0.1, QMAX - 0.1)
    q0[j] = (QMAX[j] - margin - gap0) if up else (QMIN[j] + margin + gap0)
    speed = min(speed, DQMAX[j])
    ramp.set_command([speed if up else -speed], [60.0], [j])
    steps = int((gap0 / speed + 2 * speed / ACC[j]) / DT) + 1000
    qs, vs = run_ramp(ramp, q0, steps)
    assert np.all(qs[:, j] <= QMAX[j] - margin + 1e-9)
    assert np.all(qs[:, j] >= QMIN[j] + margin - 1e-9)
    assert vs[-1, j] == 0.0
    assert np.all(np.abs(np.diff(np.concatenate([[0.0], vs[:, j]]))) <= ACC[j] * DT * (1 + 1e-9))
    # braked in time but not early: it parks next to the stop line
    final = qs[-1, j]
    gap = (QMAX[j] - margin - final) if up else (final - QMIN[j] - margin)
    assert gap <= 3 * ACC[j] * DT * DT + 1e-9
    # and stays parked while the command still points at the limit
    more_q, more_v = run_ramp(ramp, qs[-1], 200)
    assert np.all(more_v[:, j] == 0.0)


def test_velocity_ramp_outside_margin_moves_only_inward():
    ramp = VelocityRamp(ACC, margin=0.03)
    q0 = np.deg2rad([0, 0, 0, -90, 0, 90, 0])
    q0[0] = QMAX[0] - 0.01  # inside the margin band already
    ramp.set_command([0.5], [1.0], [0])
    _, vs = run_ramp(ramp, q0, 500)
    assert np.all(vs[:, 0] == 0.0)
    ramp.set_command([-0.5], [1.0], [0])
    _, vs = run_ramp(ramp, q0, 500)
    assert vs[-1, 0] == pytest.approx(-0.5)


def test_velocity_ramp_started_during_motion_ramps_down():
    ramp = VelocityRamp(ACC)
    ramp.reset([0.5, 0, 0, 0, 0, 0, float("nan")])
    q = np.deg2rad([0, 0, 0, -90, 0, 90, 0])
    _, vs = run_ramp(ramp, q, 1000)
    v = np.concatenate([[0.5], vs[:, 0]])
    assert np.all(np.abs(np.diff(v)) <= ACC[0] * DT * (1 + 1e-9))
    assert vs[-1, 0] == 0.0 and np.all(vs[:, 6] == 0.0)


def test_velocity_ramp_nan_measurement_ramps_to_zero():
    ramp = VelocityRamp(ACC)
    q = np.deg2rad([0, 0, 0, -90, 0, 90, 0])
    ramp.set_command([0.5], [10.0], [0])
    for _ in range(1000):
        ramp.step(q, DT)
    q_nan = q.copy()
    q_nan[0] = np.nan
    vs = [ramp.step(q_nan, DT)[0] for _ in range(1000)]
    assert vs[-1] == 0.0 and not np.any(np.isnan(vs))


# -- constant velocity (faithful) -------------------------------------------------------------------


def test_constant_velocity_steps_and_stops_in_tolerance():
    s = ConstantVelocityStepper(0.001)
    q = np.deg2rad([0, -45, 0, -60, 0, 90, 45])
    s.reset(q)
    goal = q.copy()
    goal[0] += math.radians(15)
    v = math.radians(10)
    s.set_goal([goal[0]], [v], [0])
    q_meas = q.copy()
    n = 0
    while n < 5000:
        cmd = s.step(q_meas, DT)
        q_meas = cmd.copy()  # ideal plant
        n += 1
        if not s.stepping.any():
            break
    assert abs(q_meas[0] - goal[0]) < 0.001
    # d/v, less the arrival window crossed at the end
    assert math.radians(15) / v - 0.001 / v - DT <= (n - 1) * DT <= math.radians(15) / v + DT
    assert np.all(q_meas[1:] == q[1:])
    assert s.arrived(q_meas)


def test_constant_velocity_step_is_direction_speed_period():
    s = ConstantVelocityStepper(0.001)
    q = np.deg2rad([0, -45, 0, -60, 0, 90, 45])
    s.reset(q)
    s.set_goal([q[1] - 0.5], [0.2], [1])
    cmd = s.step(q, 0.002)
    assert cmd[1] == pytest.approx(q[1] - 0.2 * 0.002)


def test_constant_velocity_is_safe():
    s = ConstantVelocityStepper(0.001)
    q = np.deg2rad([0, -45, 0, -60, 0, 90, 45])
    s.reset(q)
    s.set_goal([QMAX[0]], [2.0], [0])
    # a lagging measurement never lets the command leave the limits
    for _ in range(5000):
        cmd = s.step(q, DT)
    assert cmd[0] == QMAX[0]
    bad = q.copy()
    bad[0] = np.nan
    assert np.all(np.isfinite(s.step(bad, DT)))
    assert np.all(np.isfinite(s.step(q, float("nan"))))
    with pytest.raises(ValueError):
        s.set_goal([QMAX[0] + 0.1], [0.1], [0])
    with pytest.raises(ValueError):
        s.set_goal([0.0], [0.0], [0])


# -- cosine example -----------------------------------------------------------------------------


def test_cosine_motion_joints_signs_and_limits():
    m = CosineMotion(START_POSE)
    assert m.signs.tolist() == [0, 0, 0, -1, 1, 0, 1]
    qs = np.array([m.step(DT) for _ in range(10000)])
    assert np.all(qs >= QMIN) and np.all(qs <= QMAX)
    assert np.all(qs[:, [0, 1, 2, 5]] == START_POSE[[0, 1, 2, 5]])
    t = 2.5
    assert CosineMotion.delta(t) == pytest.approx(math.pi / 16 * (1 - math.cos(math.pi / 5 * t)))
    assert qs[:, 3].min() == pytest.approx(START_POSE[3] - math.pi / 8, abs=1e-6)
    # joint 4 near its lower limit: the sign flips to stay inside
    q = START_POSE.copy()
    q[3] = QMIN[3] + 0.1
    assert CosineMotion(q).signs[3] == 1.0
    q[6] = QMAX[6] - 0.1
    assert CosineMotion(q).signs[6] == -1.0


# -- jerk limited (Ruckig) ------------------------------------------------------------------------


def offline_duration(limits, q0, goal, v0=None, a0=None):
    from ruckig import InputParameter, Ruckig, Trajectory

    inp = InputParameter(7)
    inp.current_position = list(q0)
    inp.current_velocity = list(np.zeros(7) if v0 is None else v0)
    inp.current_acceleration = list(np.zeros(7) if a0 is None else a0)
    inp.target_position = list(goal)
    inp.max_velocity = list(limits.dq_max)
    inp.max_acceleration = list(limits.ddq_max)
    inp.max_jerk = list(limits.dddq_max)
    traj = Trajectory(7)
    Ruckig(7).calculate(inp, traj)
    return traj.duration


def run_generator(gen, max_steps=100_000):
    qs = []
    for _ in range(max_steps):
        q, _, _ = gen.step()
        qs.append(q)
        if gen.done:
            break
    return np.array(qs)


def check_fd_limits(qs, q0, limits):
    qs = np.vstack([q0, q0, q0, qs, qs[-1], qs[-1], qs[-1]])
    v = np.diff(qs, axis=0) / DT
    a = np.diff(v, axis=0) / DT
    j = np.diff(a, axis=0) / DT
    assert np.all(np.abs(v) <= np.array(limits.dq_max) * (1 + 1e-6))
    assert np.all(np.abs(a) <= np.array(limits.ddq_max) * (1 + 1e-6) + 1e-6)
    assert np.all(np.abs(j) <= np.array(limits.dddq_max) * (1 + 1e-6) + 1e-3)
    return v, a, j


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-1.5, 1.5), min_size=7, max_size=7), st.floats(0.1, 1.0))
def test_jerk_limited_time_optimal_and_within_limits(d, factor):
    limits = fci_safe_limits(FCI_LIMITS, factor)
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    goal = np.clip(q0 + np.array(d), QMIN, QMAX)
    gen = JerkLimitedGenerator(limits)
    gen.reset(q0)
    gen.set_goal(goal)
    qs = run_generator(gen)
    bound = offline_duration(limits, q0, goal)
    online = len(qs) * DT
    assert bound - 1e-9 <= online <= bound * 1.005 + DT
    assert np.all(qs[-1] == goal)
    check_fd_limits(qs, q0, limits)
    # the FCI limits themselves are never reached
    v, a, _ = check_fd_limits(qs, q0, FCI_LIMITS)
    assert np.all(np.abs(v) < np.array(FCI_LIMITS.dq_max) - 3e-3 * np.array(FCI_LIMITS.ddq_max))


@settings(max_examples=25, deadline=None)
@given(
    st.lists(st.floats(-1.5, 1.5), min_size=7, max_size=7),
    st.lists(st.floats(-1.5, 1.5), min_size=7, max_size=7),
    st.integers(1, 600),
)
def test_jerk_limited_goal_change_any_moment(d1, d2, hold):
    limits = fci_safe_limits(FCI_LIMITS, 1.0)
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    gen = JerkLimitedGenerator(limits)
    gen.reset(q0)
    gen.set_goal(np.clip(q0 + np.array(d1), QMIN, QMAX))
    first = np.array([gen.step()[0] for _ in range(hold)])
    state = (gen.q.copy(), gen.v.copy(), gen.acc.copy())
    goal = np.clip(q0 + np.array(d2), QMIN, QMAX)
    gen.set_goal(goal)
    second = run_generator(gen)
    check_fd_limits(np.vstack([first, second]), q0, limits)
    assert np.all(second[-1] == goal)
    bound = offline_duration(limits, goal * 0 + state[0], goal, state[1], state[2])
    assert len(second) * DT <= bound * 1.005 + DT


def test_jerk_limited_reference_times_joint1():
    """REFERENCE §7: joint 1 under the FCI limits, 0->45 deg 0.508 s, 0->90 deg 0.869 s."""
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    for deg, ref in ((45, 0.508), (90, 0.869)):
        goal = q0.copy()
        goal[0] = math.radians(deg)
        assert offline_duration(FCI_LIMITS, q0, goal) == pytest.approx(ref, abs=1e-3)
        gen = JerkLimitedGenerator(fci_safe_limits(FCI_LIMITS, 1.0))
        gen.reset(q0)
        gen.set_goal(goal)
        t = len(run_generator(gen)) * DT
        assert ref <= t <= ref * 1.03  # the safety margins cost under 3 %


def test_fci_safe_limits():
    lim = fci_safe_limits(FCI_LIMITS, 0.5)
    assert np.all(np.array(lim.dq_max) < 0.5 * np.array(FCI_LIMITS.dq_max))
    assert np.all(np.array(lim.dddq_max) < 0.5 * np.array(FCI_LIMITS.dddq_max))
    with pytest.raises(ValueError):
        fci_safe_limits(FCI_LIMITS, 0.0)
    with pytest.raises(ValueError):
        fci_safe_limits(FCI_LIMITS, 1.5)


def test_the_same_goal_again_keeps_the_plan():
    """A stream of the same goal (a teleop republishing, a flood) does not replan every cycle:
    the motion is exactly the one of a single goal."""
    once, again = TrapezoidProfile(ACC), TrapezoidProfile(ACC)
    for p in (once, again):
        p.reset(START_POSE)
        p.set_goal([1.0, -0.2], [0.5, 0.3], [0, 1])
    qs_once, _ = run_profile(once)
    qs_again = []
    for _ in range(len(qs_once)):
        plans = list(again._plans)
        again.set_goal([1.0, -0.2], [0.5, 0.3], [0, 1])
        assert again._plans == plans
        qs_again.append(again.step(DT)[0])
    assert np.array_equal(np.array(qs_again), qs_once) and again.done
    moving = TrapezoidProfile(ACC)
    moving.reset(START_POSE)
    moving.set_goal([1.0], [0.5], [0])
    moving.step(DT)
    plan = moving._plans[0]
    moving.set_goal([1.0], [0.4], [0])  # a new speed is a new goal
    assert moving._plans[0] is not plan


# -- issue 18: behaviour the mutation run found untested -----------------------------------------


@pytest.mark.parametrize("speeds", [[0.1], [0.1, 0.3, 0.05]])
def test_jerk_limited_honours_the_commanded_speed(speeds):
    """A speed below dq_max caps the joint's velocity (asked for 0.1 rad/s it must not peak at
    2.1) and is reached on a long move; the duration is that of Ruckig with the capped limit."""
    limits = fci_safe_limits(FCI_LIMITS, 1.0)
    joints = [0, 2, 4][: len(speeds)]
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    goal = q0.copy()
    goal[joints] += 0.6
    gen = JerkLimitedGenerator(limits)
    gen.reset(q0)
    gen.set_goal(goal[joints], speeds, joints)
    qs = run_generator(gen)
    assert np.all(qs[-1] == goal)
    v = np.diff(np.vstack([q0, qs]), axis=0) / DT
    peak = np.abs(v[:, joints]).max(axis=0)
    assert np.all(peak <= np.array(speeds) * (1 + 1e-6))
    slowest = int(np.argmin(np.array(speeds)))
    assert peak[slowest] >= speeds[slowest] * 0.999  # the slowest joint cruises at its speed
    capped = np.array(limits.dq_max, dtype=float)
    capped[joints] = speeds
    expected = offline_duration(dataclasses.replace(limits, dq_max=capped), q0, goal)
    assert expected - 1e-9 <= len(qs) * DT <= expected * 1.005 + DT


def test_jerk_limited_speed_is_capped_at_dq_max_and_none_means_dq_max():
    limits = fci_safe_limits(FCI_LIMITS, 1.0)
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    goal = q0.copy()
    goal[0] += 2.0
    durations = []
    for speed in (None, [10.0]):  # None and a speed above the limit: both at the limit
        gen = JerkLimitedGenerator(limits)
        gen.reset(q0)
        gen.set_goal([goal[0]], speed, [0])
        qs = run_generator(gen)
        v = np.diff(np.vstack([q0, qs]), axis=0)[:, 0] / DT
        assert np.abs(v).max() <= limits.dq_max[0] * (1 + 1e-6)
        assert np.abs(v).max() >= limits.dq_max[0] * 0.999
        durations.append(len(qs))
    assert durations[0] == durations[1]


@pytest.mark.parametrize(
    "distance",
    [0.2, 0.13, 1.0],  # between v^2/2a and v^2/a (0.125 .. 0.25 here), just above v^2/2a, far
)
def test_trapezoid_goal_change_ahead_keeps_going_in_closed_form_time(distance):
    """Cruising at v toward a new goal ``distance`` ahead (>= v^2/2a): no stop on the way, and
    the rest of the motion takes the closed-form (d - v^2/2a)/v + v/a = d/v + v/2a."""
    a, v = ACC[0], 0.5
    p = TrapezoidProfile(ACC)
    p.reset(np.zeros(7))
    p.set_goal([2.5], [v], [0])
    for _ in range(1500):
        p.step(DT)
    assert p.v[0] == pytest.approx(v)
    q_change = p.q[0]
    goal = q_change + distance
    p.set_goal([goal], [v], [0])
    expected = distance / v + v / (2 * a)
    assert p.remaining()[0] == pytest.approx(expected, rel=1e-9)
    assert p.durations()[0] == pytest.approx(expected, rel=1e-9)
    qs, vs = run_profile(p)
    assert expected / DT - 1e-6 <= len(qs) <= expected / DT + 1
    assert np.all(vs[:-1, 0] > 0.0)  # never stops (nor reverses) before the goal
    assert np.all(qs[:, 0] <= goal) and qs[-1, 0] == goal and vs[-1, 0] == 0.0


def test_trapezoid_goal_too_close_to_stop_brakes_and_comes_back():
    """The other side of v^2/2a: a goal nearer than the stopping distance is passed by exactly
    the braking overshoot, then reached from behind."""
    a, v = ACC[0], 0.5
    p = TrapezoidProfile(ACC)
    p.reset(np.zeros(7))
    p.set_goal([2.5], [v], [0])
    for _ in range(1500):
        p.step(DT)
    q_change = p.q[0]
    goal = q_change + 0.1  # < v^2 / 2a = 0.125
    p.set_goal([goal], [v], [0])
    qs, vs = run_profile(p)
    assert qs[:, 0].max() == pytest.approx(q_change + v * v / (2 * a), abs=1e-9)
    assert vs[:, 0].min() < 0.0 and qs[-1, 0] == goal
    expected = v / a + rest_to_rest_duration(v * v / (2 * a) - 0.1, v, a)
    assert expected / DT - 1e-6 <= len(qs) <= expected / DT + 1


def test_synchronized_goal_change_while_moving_arrives_together_in_the_slowest_time():
    """A joint already moving toward its new goal lowers its cruise speed so it arrives with the
    slowest joint of the new goal (which starts at rest)."""
    a = ACC
    p = TrapezoidProfile(ACC, synchronize=True)
    p.reset(np.zeros(7))
    p.set_goal([2.0], [0.5], [0])
    for _ in range(1500):
        p.step(DT)
    assert p.v[0] == pytest.approx(0.5)
    far = rest_to_rest_duration(1.5, 0.5, a[2])
    p.set_goal([p.q[0] + 0.4, 1.5], [0.5, 0.5], [0, 2])
    durations = p.durations()
    assert durations[2] == pytest.approx(far, rel=1e-9)
    assert durations[0] == pytest.approx(far, rel=1e-6)  # joint 1 slowed down to match
    qs, vs = run_profile(p)
    last = finish_steps(qs, p.goal)
    assert abs(int(last[0]) - int(last[2])) <= 1
    assert np.all(np.abs(vs[:, 0]) <= 0.5 * (1 + 1e-9))


def test_constant_velocity_speed_above_dq_max_is_refused():
    s = ConstantVelocityStepper(0.001)
    q = np.deg2rad([0, -45, 0, -60, 0, 90, 45])
    s.reset(q)
    for j in (0, 4):
        with pytest.raises(ValueError, match=r"not in \(0, dq_max\]"):
            s.set_goal([q[j] + 0.1], [DQMAX[j] * 1.001], [j])
        s.set_goal([q[j] + 0.1], [DQMAX[j]], [j])  # the limit itself is accepted
        assert s.speed[j] == DQMAX[j]
    with pytest.raises(ValueError, match="speed"):
        s.set_goal([q[0] + 0.1], [-0.1], [0])
    with pytest.raises(ValueError, match="outside the limits"):
        s.set_goal([QMIN[1] - 1e-6], [0.1], [1])
    s.set_goal([QMIN[1], QMAX[2]], [0.1, 0.1], [1, 2])  # the limits themselves are goals
    assert s.goal[1] == QMIN[1] and s.goal[2] == QMAX[2]


# -- issue 18: argument checks and the small accessors ------------------------------------------------


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match=r"joint indices must be distinct and in 0\.\.6, got \[1, 1\]"):
        TrapezoidProfile(ACC).set_goal([0.1, 0.2], [0.1, 0.1], [1, 1])
    with pytest.raises(ValueError, match=r"joint indices must be distinct and in 0\.\.6, got \[7\]"):
        TrapezoidProfile(ACC).set_goal([0.1], [0.1], [7])
    with pytest.raises(ValueError, match=r"in 0\.\.6, got \[-1\]"):
        ConstantVelocityStepper(0.001).set_goal([0.1], [0.1], [-1])
    with pytest.raises(ValueError, match=r"^goal: expected 2 values, got 3$"):
        TrapezoidProfile(ACC).set_goal([0.1, 0.2, 0.3], [0.1], [0, 1])
    with pytest.raises(ValueError, match=r"^speed must be finite, got \[nan\]$"):
        TrapezoidProfile(ACC).set_goal([0.1], [math.nan], [0])
    with pytest.raises(ValueError, match=r"^speed must be > 0, got \[0\.0\]$"):
        TrapezoidProfile(ACC).set_goal([0.1], [0.0], [0])
    with pytest.raises(ValueError, match=r"^acceleration must be > 0"):
        TrapezoidProfile(np.r_[ACC[:6], 0.0])
    with pytest.raises(ValueError, match=r"^tolerance must be > 0, got 0\.0$"):
        ConstantVelocityStepper(0.0)
    with pytest.raises(ValueError, match=r"^tolerance must be > 0"):
        ConstantVelocityStepper(math.nan)
    with pytest.raises(ValueError, match=r"^acceleration must be > 0"):
        VelocityRamp(np.r_[-1.0, ACC[1:]])
    for margin in (-0.01, math.nan):
        with pytest.raises(ValueError, match=r"^margin must be >= 0"):
            VelocityRamp(ACC, margin=margin)
    ramp = VelocityRamp(ACC)
    with pytest.raises(ValueError, match=r"exceeds dq_max"):
        ramp.set_command([DQMAX[4] * 1.001], [1.0], [4])
    with pytest.raises(ValueError, match=r"^duration must be > 0, got \[0\.0\]$"):
        ramp.set_command([0.1], [0.0], [4])
    ramp.set_command([-DQMAX[4]], [1.0], [4])  # the limit itself is accepted
    gen = JerkLimitedGenerator(fci_safe_limits(FCI_LIMITS))
    with pytest.raises(ValueError, match="outside the limits"):
        gen.set_goal([QMAX[1] + 0.01], None, [1])
    with pytest.raises(ValueError, match="outside the limits"):
        gen.set_goal([QMIN[3] - 0.01], None, [3])
    with pytest.raises(ValueError, match=r"speed_factor must be in \(0, 1\], got 0"):
        fci_safe_limits(FCI_LIMITS, 0.0)


def test_a_scalar_is_broadcast_to_every_joint():
    p = TrapezoidProfile(0.5)
    assert np.all(p.a == 0.5)
    p.reset(np.zeros(7))
    p.set_goal(0.1, 0.2)  # one value for every joint
    assert np.all(p.goal == 0.1) and np.all(p.speed == 0.2)


def test_cosine_motion_refuses_a_start_where_no_sign_fits():
    q = START_POSE.copy()
    q[3] = 0.5  # outside joint 4's range: neither sign keeps it inside
    with pytest.raises(ValueError, match=r"^panda_joint4 at 0\.5000 rad cannot move 0\.3927 rad either way"):
        CosineMotion(q)
    q = START_POSE.copy()
    q[4] = QMAX[4] - 0.2  # 0.2 from the top and 5.6 from the bottom: only the minus sign fits
    assert CosineMotion(q).signs[4] == -1.0


def test_plan_accessors_and_moving_flags():
    plan = plan_trapezoid(0.0, 0.0, 1.0, 0.5, 1.0)
    assert plan.duration == plan.t_end == pytest.approx(1.0 / 0.5 + 0.5 / 1.0)
    assert plan.max_abs_acceleration() == 1.0
    assert plan.sample(plan.duration + 1.0) == (1.0, 0.0)
    p = TrapezoidProfile(ACC)
    p.reset(np.zeros(7))
    assert p.moving.tolist() == [False] * 7
    p.set_goal([0.1, -0.2], [0.5, 0.5], [2, 5])
    assert p.moving.tolist() == [False, False, True, False, False, True, False]
    rem = p.remaining()
    assert rem[2] > 0 and rem[5] > rem[2] and rem[0] == 0.0
    run_profile(p)
    assert p.moving.tolist() == [False] * 7 and np.all(p.remaining() == 0.0)


def test_velocity_ramp_stopped_only_at_exactly_zero():
    ramp = VelocityRamp(ACC)
    ramp.reset()
    assert ramp.stopped
    q = np.zeros(7)
    q[3] = -1.5
    ramp.set_command([0.2], [0.1], [0])
    v = ramp.step(q, DT)
    assert not ramp.stopped and v[0] > 0
    for _ in range(2000):
        ramp.step(q, DT)
    assert ramp.stopped and np.all(ramp.v == 0.0)


def test_jerk_limited_step_when_done_holds_the_last_state():
    gen = JerkLimitedGenerator(fci_safe_limits(FCI_LIMITS))
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    gen.reset(q0)
    q, v, a = gen.step()
    assert gen.done and np.array_equal(q, q0) and not v.any() and not a.any()
    q[0] = 5.0  # a copy: the generator's state is untouched
    assert gen.q[0] == q0[0]


def test_jerk_limited_advance_is_that_many_steps_and_zero_stays():
    """advance(n) after lost packets lands where n single steps land (the robot's time)."""
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    a, b = JerkLimitedGenerator(fci_safe_limits(FCI_LIMITS)), JerkLimitedGenerator(fci_safe_limits(FCI_LIMITS))
    for gen in (a, b):
        gen.reset(q0)
        gen.set_goal([0.3], [0.5], [0])
    for n in (1, 7, 0, 20, 3):
        ref = None
        for _ in range(n):
            ref = b.step()
        got = a.advance(n)
        if ref is None:  # zero steps: the commanded state stays
            ref = (b.q, b.v, b.acc)
        for x, y in zip(got, ref):
            np.testing.assert_array_equal(x, y)
    assert a.q[0] > q0[0]


def test_fci_safe_limits_values():
    k = 0.99 * 0.5
    lim = fci_safe_limits(FCI_LIMITS, 0.5)
    np.testing.assert_allclose(lim.dq_max, (DQMAX - 3e-3 * np.array(FCI_LIMITS.ddq_max) - 1e-3) * k, rtol=1e-12)
    np.testing.assert_allclose(lim.ddq_max, (np.array(FCI_LIMITS.ddq_max) - 1e-3) * k, rtol=1e-12)
    np.testing.assert_allclose(lim.dddq_max, (np.array(FCI_LIMITS.dddq_max) - 1e-3) * k, rtol=1e-12)
    for name in ("q_min", "q_max", "tau_max", "dtau_max"):
        assert np.array_equal(getattr(lim, name), getattr(FCI_LIMITS, name))
    assert np.all(fci_safe_limits(FCI_LIMITS, 1.0).dq_max > lim.dq_max)


def test_velocity_ramp_allowed_speed_is_the_stoppable_speed():
    ramp = VelocityRamp(ACC)
    a, T = 2.0, 1e-3
    for d in (1e-6, 0.01, 0.5, 3.0):
        s = ramp.allowed_speed(d, a, T)
        assert s > 0.0 and s * s / (2 * a) + s * T == pytest.approx(d, rel=1e-9)  # v^2/2a + vT = d
    assert ramp.allowed_speed(0.0, a, T) == 0.0 and ramp.allowed_speed(-0.1, a, T) == 0.0


def test_velocity_ramp_reset_clips_the_start_velocity():
    ramp = VelocityRamp(ACC)
    ramp.reset([5.0, -5.0, math.nan, 0.1, 0, 0, 0])
    assert ramp.v.tolist()[:4] == [DQMAX[0], -DQMAX[1], 0.0, 0.1]
    ramp.set_command([0.2], [1.0], [3])
    ramp.reset()
    assert np.all(ramp.v == 0.0) and np.all(ramp.target == 0.0) and np.all(ramp.t_end == 0.0) and ramp.t == 0.0


def test_velocity_ramp_emergency_brake_for_a_lagging_plant():
    """Measured position suddenly near the stop line at full speed: the command brakes harder
    than ``acceleration`` but never harder than the emergency acceleration, and stops."""
    a_em = np.array(FCI_LIMITS.ddq_max) * 0.9
    ramp = VelocityRamp(ACC, margin=0.03)
    q = np.deg2rad([0, 0, 0, -90, 0, 90, 0])
    ramp.set_command([1.0], [30.0], [0])
    for _ in range(3000):
        ramp.step(q, DT)
    assert ramp.v[0] == pytest.approx(1.0)
    q_lag = q.copy()
    q_lag[0] = QMAX[0] - 0.03 - 0.05  # 5 cm before the stop line at 1 rad/s: needs 10 rad/s^2
    vs = [1.0]
    for _ in range(400):
        vs.append(ramp.step(q_lag, DT)[0])
        q_lag[0] += vs[-1] * DT
    dv = np.diff(vs)
    assert dv.min() < -ACC[0] * DT * 1.5  # harder than the normal ramp
    assert dv.min() >= -a_em[0] * DT * (1 + 1e-9)  # within the emergency limit
    assert vs[-1] == 0.0 and q_lag[0] <= QMAX[0] - 0.03 + 1e-9  # stopped before the stop line
    weak = VelocityRamp(ACC, emergency_acceleration=0.01)  # below acceleration: acceleration wins
    assert np.all(weak.a_emergency == ACC)
    custom = VelocityRamp(ACC, emergency_acceleration=5.0)
    assert np.all(custom.a_emergency == np.maximum(5.0, ACC))


def test_constant_velocity_tolerance_edge_and_remaining_time_mid_motion():
    s = ConstantVelocityStepper(0.25)
    q = np.zeros(7)
    q[3] = -1.0
    s.reset(q)
    s.set_goal([1.0], [0.5], [0])
    at_edge = q.copy()
    at_edge[0] = 0.75  # exactly one tolerance from the goal: still stepping, not arrived
    s.step(at_edge, DT)
    assert s.stepping[0] and not s.arrived(at_edge)
    inside = at_edge.copy()
    inside[0] = 0.875
    s.step(inside, DT)
    assert not s.stepping[0] and s.arrived(inside)
    p = TrapezoidProfile(ACC)
    p.reset(np.zeros(7))
    p.set_goal([0.5], [0.4], [0])
    total = p.durations()[0]
    for _ in range(250):
        p.step(DT)
    assert p.remaining()[0] == pytest.approx(total - 0.25, abs=1e-9)
    assert p.durations()[0] == total


@pytest.mark.parametrize("period", [0.0, -1e-3, math.inf, math.nan])
def test_constant_velocity_bad_period_never_moves_the_command(period):
    s = ConstantVelocityStepper(0.001)
    q = np.deg2rad([0, -45, 0, -60, 0, 90, 45])
    s.reset(q)
    s.set_goal([q[0] + 0.5], [0.5], [0])
    before = s.step(q, DT)
    assert s.stepping[0]
    assert np.array_equal(s.step(q, period), before) and not s.stepping.any()


@pytest.mark.parametrize(
    "call, label",
    [
        (lambda: CosineMotion(np.zeros(6)), "start pose"),
        (lambda: ConstantVelocityStepper(0.001).reset(np.zeros(6)), "measured position"),
        (lambda: ConstantVelocityStepper(0.001).set_goal([0.1, 0.2], [0.1], [0]), "goal"),
        (lambda: ConstantVelocityStepper(0.001).set_goal([0.1], [0.1, 0.2], [0]), "speed"),
        (lambda: TrapezoidProfile(ACC).reset(np.zeros(8)), "position"),
        (lambda: TrapezoidProfile(ACC).set_goal([0.1], [0.1, 0.2], [0]), "speed"),
        (lambda: TrapezoidProfile(np.ones(3)), "acceleration"),
        (lambda: VelocityRamp(np.ones(3)), "acceleration"),
        (lambda: VelocityRamp(ACC, emergency_acceleration=np.ones(3)), "emergency acceleration"),
        (lambda: VelocityRamp(ACC).set_command([0.1, 0.1], [1.0], [0]), "velocity"),
        (lambda: VelocityRamp(ACC).set_command([0.1], [1.0, 2.0], [0]), "duration"),
        (lambda: JerkLimitedGenerator(fci_safe_limits(FCI_LIMITS)).reset(np.zeros(6)), "position"),
        (lambda: JerkLimitedGenerator(fci_safe_limits(FCI_LIMITS)).set_goal([0.1, 0.2], None, [0]), "goal"),
        (lambda: JerkLimitedGenerator(fci_safe_limits(FCI_LIMITS)).set_goal([0.1], [0.1, 0.2], [0]), "speed"),
    ],
)
def test_size_errors_name_the_argument(call, label):
    with pytest.raises(ValueError, match=rf"^{label}: expected \d+ values, got \d+$"):
        call()


def test_cosine_motion_limits_are_inclusive_and_time_counts_up():
    peak = 2 * CosineMotion.AMPLITUDE
    lim = dataclasses.replace(FCI_LIMITS, q_min=np.full(7, -1.0), q_max=np.full(7, 1.0))
    q = np.zeros(7)
    q[3] = -1.0 + peak  # joint 4 prefers minus: ends exactly at q_min
    q[4] = 1.0 - peak  # joint 5 prefers plus: ends exactly at q_max
    q[6] = 1.0  # joint 7 starts exactly at q_max: plus does not fit, minus does
    m = CosineMotion(q, lim)
    assert m.signs.tolist() == [0, 0, 0, -1, 1, 0, -1]
    q[6] = -1.0  # at q_min: plus fits
    assert CosineMotion(q, lim).signs[6] == 1.0
    for _ in range(3):
        m.step(0.25)
    assert m.t == 0.75


def test_constant_velocity_joints_without_a_goal_never_move():
    s = ConstantVelocityStepper(0.001)
    assert s.stepping.dtype == bool
    q = np.deg2rad([0, -45, 0, -60, 0, 90, 45])
    q_far = q.copy()
    q_far[0], q_far[1] = QMAX[0] + 0.2, QMIN[1] - 0.2
    s.reset(q_far)  # a measurement outside the limits starts the command at the limit
    assert s.q_cmd[0] == QMAX[0] and s.q_cmd[1] == QMIN[1]
    s.reset(q)
    assert not s.stepping.any()
    drifted = q.copy()
    drifted[2] += 0.05  # the arm drifts: no goal was given to joint 3, so it has no speed
    assert np.array_equal(s.step(drifted, DT), q)
    s.set_goal([q[0] + 0.01], [0.5], [0])
    meas = q.copy()
    for _ in range(100):  # arrive, then keep stepping: an arrived joint stays
        meas = s.step(meas, DT)
    assert abs(meas[0] - (q[0] + 0.01)) < 0.001 and np.array_equal(s.step(meas, DT), meas)
    s.set_goal([QMIN[4]], [2.0], [4])
    for _ in range(3000):  # the measurement lags: the command stops at q_min, never below
        cmd = s.step(q, DT)
    assert cmd[4] == QMIN[4]


def test_idle_joints_have_zero_duration_and_a_reset_ramp_is_not_limited():
    p = TrapezoidProfile(ACC)
    p.reset(np.zeros(7))
    p.set_goal([0.2], [0.3], [1])
    d = p.durations()
    assert d[1] > 0 and np.all(np.delete(d, 1) == 0.0)
    ramp = VelocityRamp(ACC)
    q = np.deg2rad([0, 0, 0, -90, 0, 90, 0])
    q[0] = QMAX[0] - 0.031
    ramp.set_command([1.0], [1.0], [0])
    for _ in range(50):
        ramp.step(q, DT)
    assert ramp.limited[0]
    ramp.reset()
    assert not ramp.limited.any()


@pytest.mark.parametrize("start_j3, start_j1, speeds", [
    (-2.8972, -2.5, (0.001, 0.5)), (-2.8972, 0.0, (0.001, 1.0)), (-2.8972, 2.8972, (0.001, 2.0)),
    (-2.5, 2.8972, (0.001, 1.0)),
])
def test_jerk_limited_plans_a_very_long_motion_beside_a_fast_joint(start_j3, start_j1, speeds):
    """Ruckig's time synchronisation raised RuckigError ("error in step 2 ... t sync 5794 s") for
    joint 3 over 5.8 rad at the smallest speed with joint 1 at 0.5-2 rad/s beside it (hypothesis
    found it in test_planning_total).  The plan now succeeds (phase synchronisation): no error,
    the duration the slow joint needs, both joints arriving, every sample within the limits and
    the asked speeds; and the next goal plans with time synchronisation again."""
    lim = fci_safe_limits(FCI_LIMITS, 1.0)
    gen = JerkLimitedGenerator(lim)
    q0 = np.array(START_POSE, dtype=float)
    q0[2], q0[0] = start_j3, start_j1
    gen.reset(q0)
    gen.set_goal([2.8972, -2.8972], list(speeds), [2, 0])
    q, v, a = gen.step()
    assert gen.error is None, gen.error
    slowest = abs(2.8972 - start_j3) / 0.001
    assert slowest <= gen.duration <= slowest + 10.0
    np.testing.assert_allclose(gen.end_position()[[2, 0]], [2.8972, -2.8972], atol=1e-9)
    for _ in range(2000):
        q, v, a = gen.step()
        assert abs(v[2]) <= 0.001 + 1e-9 and abs(v[0]) <= speeds[1] + 1e-9
        assert np.all(np.abs(a) <= lim.ddq_max + 1e-9)
    import ruckig

    assert gen._inp.synchronization == ruckig.Synchronization.Phase
    gen.set_goal([start_j1 + 0.1 if start_j1 < 2.0 else start_j1 - 0.1], [speeds[1]], [0])
    assert gen._inp.synchronization == ruckig.Synchronization.Time


# -- issue 18, the full mutation run of motion.py ------------------------------------------------


def test_jerk_limited_state_flags_through_a_motion():
    """done is a bool (True at rest, False while moving), error None unless Ruckig failed; the
    last sample is at rest (velocity and acceleration exactly 0); a goal exactly on a limit is
    accepted and reached; end_position is where the trajectory ends, duration 0 at rest."""
    limits = fci_safe_limits(FCI_LIMITS)
    gen = JerkLimitedGenerator(limits)
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    gen.reset(q0)
    assert gen.done is True and gen.error is None and gen.duration == 0.0
    assert np.array_equal(gen.end_position(), q0)
    goal = q0.copy()
    goal[0], goal[1] = QMAX[0], QMIN[1]  # exactly on the limits
    gen.set_goal(goal[:2], None, [0, 1])
    assert gen.done is False and gen.error is None
    for _ in range(50):
        q, v, a = gen.step()
    assert np.abs(v).max() > 0.0 and np.abs(a).max() > 0.0
    assert gen.duration > 0.05 and np.allclose(gen.end_position(), goal, atol=1e-9)
    assert isinstance(gen.end_position(), np.ndarray) and gen.end_position().dtype == float
    while not gen.done:
        q, v, a = gen.step()
    assert gen.done is True and gen.error is None
    assert np.array_equal(q, goal) and not v.any() and not a.any()
    assert np.array_equal(gen.end_position(), goal) and gen.duration == 0.0
    # a reset during a motion is at rest at once: no trajectory left over
    gen.set_goal([q0[0]], None, [0])
    for _ in range(50):
        gen.step()
    gen.reset(q0)
    assert gen.done is True and gen.error is None and gen.duration == 0.0
    assert np.array_equal(gen.end_position(), q0)
    q, v, a = gen.step()
    assert np.array_equal(q, q0) and not v.any() and not a.any()


class _UnknownResultCode:
    """Ruckig whose position updates end in a result code the binding cannot name (it raises
    ValueError then, e.g. for -101); velocity updates (the brake) work, unless ``brake_fails``."""

    def __init__(self, otg, brake_fails=False):
        self.otg, self.brake_fails, self.calls = otg, brake_fails, 0

    def update(self, inp, out):
        from ruckig import ControlInterface

        self.calls += 1
        if inp.control_interface == ControlInterface.Position or self.brake_fails:
            raise ValueError("-101 is not a valid Result")
        return self.otg.update(inp, out)


def _moving_generator(steps=150):
    limits = fci_safe_limits(FCI_LIMITS)
    gen = JerkLimitedGenerator(limits)
    q0 = np.deg2rad([0, -45, 0, -100, 0, 90, 45])
    gen.reset(q0)
    goal = q0.copy()
    goal[0] += 1.0
    goal[2] -= 0.8
    gen.set_goal(goal)
    qs = [gen.step()[0] for _ in range(steps)]
    return gen, limits, q0, goal, qs


def test_jerk_limited_unknown_ruckig_result_brakes_to_rest_within_the_limits():
    """A result code the binding cannot name: the error is kept with its text, and the generator
    brakes to rest jerk-limited from where it is (no jump), then holds there: done, goal = the
    stop, velocity and acceleration 0; a later goal moves from there again, other joints stay."""
    gen, limits, q0, goal, qs = _moving_generator()
    v_before = gen.v.copy()
    assert abs(v_before[0]) > 0.1
    real = gen._otg
    gen._otg = _UnknownResultCode(real)
    for _ in range(5000):
        q, v, a = gen.step()
        qs.append(q)
        if gen.done:
            break
    assert gen.done is True
    assert gen.error is not None and gen.error.startswith("Ruckig error: ") and "-101" in gen.error
    check_fd_limits(np.array(qs), q0, limits)  # braked within velocity, acceleration and jerk limits
    stop = qs[-1]
    assert q0[0] < stop[0] < goal[0] and goal[2] < stop[2] < q0[2]  # stopped on the way, not at the goal
    assert stop[0] > qs[150][0] + 1e-3  # it kept moving while braking
    assert np.array_equal(gen.goal, stop)
    assert np.allclose(gen.v, 0.0, atol=1e-12) and np.allclose(gen.acc, 0.0, atol=1e-9)
    for _ in range(3):  # holds where it stopped
        q, v, a = gen.step()
        assert np.array_equal(q, stop)
    assert np.array_equal(gen.end_position(), stop) and gen.duration == 0.0
    gen._otg = real
    gen.set_goal([stop[0] - 0.1], None, [0])  # position control again, from the stop
    assert gen.error is None
    after = run_generator(gen)
    check_fd_limits(after, stop, limits)
    assert after[-1][0] == stop[0] - 0.1 and np.array_equal(np.delete(after[-1], 0), np.delete(stop, 0))


def test_jerk_limited_unknown_ruckig_result_and_failing_brake_hold_the_command():
    gen, _limits, _q0, _goal, qs = _moving_generator()
    gen._otg = _UnknownResultCode(gen._otg, brake_fails=True)
    for _ in range(3):
        q, _v, _a = gen.step()
        assert np.array_equal(q, qs[-1]) and np.all(np.isfinite(q))
    assert gen.error.startswith("Ruckig error: ") and gen.done is False


def test_velocity_ramp_reset_announces_the_next_limit_braking_again():
    ramp = VelocityRamp(ACC)
    q = np.deg2rad([0, 0, 0, -90, 0, 90, 0])
    q[0] = QMAX[0] - 0.031
    for expected in (1, 2):
        ramp.set_command([1.0], [1.0], [0])
        for _ in range(50):
            ramp.step(q, DT)
        assert ramp.brake_notices == expected and ramp.last_brake == (0, 1)
        ramp.reset()


def _cruising(a: float, v: float, synchronize: bool = True) -> TrapezoidProfile:
    """A trapezoid (acceleration a on every joint) with joint 1 cruising at v toward 3 rad, 0.5 s
    after it reached v."""
    p = TrapezoidProfile(np.full(7, a), synchronize=synchronize)
    p.reset(np.zeros(7))
    p.set_goal([3.0], [v], [0])
    for _ in range(int((v / a + 0.5) / DT)):
        p.step(DT)
    return p


@pytest.mark.parametrize("a", [0.5, 2.0])
def test_synchronized_goal_change_too_close_to_stop_brakes_comes_back_and_arrives_with_the_slowest(a):
    """Cruising at v toward a new goal nearer than its stopping distance v^2/2a (0.8 of it; a != 1
    so v^2/2a is not v^2*a/2): the joint brakes past the goal at a, comes back slowly enough to
    arrive with the slowest joint of the new goal, and never passes v."""
    v = 0.5
    p = _cruising(a, v)
    assert p.v[0] == pytest.approx(v)
    stop = v * v / (2 * a)
    q_change = p.q[0]
    far = rest_to_rest_duration(3.0, v, a)
    p.set_goal([q_change + 0.8 * stop, 3.0], [v, v], [0, 2])
    durations = p.durations()
    assert durations[2] == pytest.approx(far, rel=1e-9)
    assert durations[0] == pytest.approx(far, rel=1e-6)
    qs, vs = run_profile(p)
    assert qs[:, 0].max() == pytest.approx(q_change + stop, abs=1e-9)  # braked at a, past the goal
    last = finish_steps(qs, p.goal)
    assert abs(int(last[0]) - int(last[2])) <= 1
    assert np.all(np.abs(vs[:, 0]) <= v * (1 + 1e-9))


@pytest.mark.parametrize("a, ahead", [(0.5, 1.6), (2.0, 1.6), (0.5, 1 + 5e-10), (0.8, 1 + 5e-10)])
def test_synchronized_goal_change_ahead_slows_down_to_arrive_with_the_slowest(a, ahead):
    """The other side of v^2/2a, with a != 1: a goal 1.6 stopping distances ahead, or just beyond
    the stopping distance (by 5e-10 of it, inside the rounding slack), is reached without a stop,
    at a lower cruise speed, together with the slowest joint."""
    v = 0.5
    p = _cruising(a, v)
    stop = v * v / (2 * a)
    far = rest_to_rest_duration(3.0, v, a)
    p.set_goal([p.q[0] + ahead * stop, 3.0], [v, v], [0, 2])
    assert p.durations()[0] == pytest.approx(far, rel=1e-6)
    qs, vs = run_profile(p)
    assert np.all(vs[:-1, 0] > 0.0)  # no stop on the way
    last = finish_steps(qs, p.goal)
    assert abs(int(last[0]) - int(last[2])) <= 1


@pytest.mark.parametrize("slow_distance", [0.3, 0.1])  # T = 0.85 s and 0.45 s: short, with a = 2
def test_synchronized_goal_change_ahead_in_a_short_time_arrives_with_the_slowest(slow_distance):
    """Moving at v = 0.5 toward a goal 1.6 stopping distances ahead, the slowest joint of the new
    goal needing under a second: the moving joint slows down to arrive with it (a = 2, so the
    time at the current speed, w/a + (d - w^2/2a)/w, is not w*a + ...)."""
    a, v = 2.0, 0.5
    p = _cruising(a, v)
    assert p.v[0] == pytest.approx(v)
    stop = v * v / (2 * a)
    T = rest_to_rest_duration(slow_distance, v, a)
    assert stop / v + v / (2 * a) < T < 1.0
    p.set_goal([p.q[0] + 1.6 * stop, slow_distance], [v, v], [0, 2])
    assert p.durations()[0] == pytest.approx(T, rel=1e-6)
    qs, vs = run_profile(p)
    last = finish_steps(qs, p.goal)
    assert abs(int(last[0]) - int(last[2])) <= 1
    assert np.all(vs[:-1, 0] > 0.0)


def test_synchronized_short_moves_from_rest_arrive_together():
    """Under a second, too: the shorter move is scaled to the longer one's duration."""
    p = TrapezoidProfile(ACC, synchronize=True)
    p.reset(np.zeros(7))
    p.set_goal([0.02, 0.1], [0.5, 0.5], [0, 1])
    d = p.durations()
    assert d[1] < 1.0 and d[0] == pytest.approx(d[1], rel=1e-9)
    qs, _ = run_profile(p)
    last = finish_steps(qs, p.goal)
    assert abs(int(last[0]) - int(last[1])) <= 1


def test_synchronized_duration_exactly_v_over_a_scales_without_dividing_by_zero():
    """The slowest joint's duration T exactly equal to another joint's v/a (the boundary between
    a scaled trapezoid and a scaled triangle): that joint is scaled, as a triangle, with no
    division by zero on the way (not even numpy's inf and its warning)."""
    p = TrapezoidProfile(ACC, synchronize=True)  # ACC[0] == 1.0
    assert ACC[0] == 1.0
    p.reset(np.zeros(7))
    T = plan_trapezoid(0.0, 0.0, 0.3, 0.5, ACC[2]).t_end
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p.set_goal([0.01, 0.3], [T, 0.5], [0, 2])  # joint 1: v / a == T exactly
    d = p.durations()
    assert d[2] == T and d[0] == pytest.approx(T, rel=1e-9)


def test_plan_at_exactly_1_rad_s():
    """Speed exactly 1.0 (a value a mutated comparison against 1 would pick out): from rest the
    plan cruises and brakes in the closed-form time; moving at exactly 1.0 away from a goal it
    brakes first, then comes back."""
    plan = plan_trapezoid(0.0, 0.0, 2.0, 1.0, 0.5)
    assert plan.t_end == pytest.approx(rest_to_rest_duration(2.0, 1.0, 0.5), rel=1e-12)
    assert plan.sample(plan.t_end - 0.5) == pytest.approx((2.0 - 0.5 * 0.5 * 0.25, 0.25), rel=1e-9)
    back = plan_trapezoid(0.0, 1.0, -1.0, 1.0, 0.5)  # at 1 rad/s, the goal behind
    stop = 1.0 / (2 * 0.5)
    q_max = max(back.sample(t)[0] for t in np.arange(0.0, back.t_end, 1e-3))
    assert q_max == pytest.approx(stop, abs=1e-6)
    assert back.t_end == pytest.approx(1.0 / 0.5 + rest_to_rest_duration(1.0 + stop, 1.0, 0.5), rel=1e-12)
    close = plan_trapezoid(0.0, 1.0, 0.5, 1.0, 0.5)  # at 1 rad/s toward a goal nearer than the stop
    assert close.max_abs_acceleration() <= 0.5 * (1 + 1e-12)  # it passes the goal rather than brake harder
    assert max(close.sample(t)[0] for t in np.arange(0.0, close.t_end, 1e-3)) == pytest.approx(stop, abs=1e-6)


def test_a_plan_already_at_its_goal_is_empty_and_bad_limits_are_named():
    plan = plan_trapezoid(0.3, 0.0, 0.3, 1.0, 1.0)
    assert plan.t_end == 0.0 and plan.max_abs_acceleration() == 0.0 and plan.sample(0.0) == (0.3, 0.0)
    for vmax, amax in ((1.0, 0.0), (0.0, 1.0), (-1.0, 1.0), (1.0, -2.0)):
        with pytest.raises(ValueError, match=r"^vmax and amax must be > 0, got "):
            plan_trapezoid(0.0, 0.0, 1.0, vmax, amax)


@pytest.mark.parametrize("a", [0.5, 2.0])
def test_a_goal_just_beyond_the_stopping_distance_is_reached_without_a_stop(a):
    """Cruising at v toward a goal 5e-10 of the stopping distance beyond it (inside the rounding
    slack): the joint brakes onto it, never stopping short and starting again."""
    v = 0.5
    p = _cruising(a, v, synchronize=False)
    stop = v * v / (2 * a)
    goal = p.q[0] + stop * (1 + 5e-10)
    p.set_goal([goal], [v], [0])
    qs, vs = run_profile(p)
    assert np.all(vs[:-1, 0] > 0.0) and qs[-1, 0] == goal
    assert len(qs) * DT == pytest.approx(v / a, abs=2 * DT)


@pytest.mark.parametrize("q0", [0.3, 1.0, -1.7, 2.5, -0.0698])
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_a_goal_one_rounding_step_away_is_planned_and_reached(q0, direction):
    """A goal that differs from the position by one float step (a goal recomputed from a pose, say):
    the plan is tiny, lands exactly on that goal at rest, and a trapezoid profile gets there at once."""
    goal = float(np.nextafter(q0, direction * math.inf))
    plan = plan_trapezoid(q0, 0.0, goal, 0.5, 1.0)
    assert 0.0 < plan.t_end < 1e-6
    assert plan.sample(plan.t_end) == (goal, 0.0)
    for t in np.linspace(0.0, plan.t_end, 7):
        q, v = plan.sample(t)
        assert min(q0, goal) <= q <= max(q0, goal) and abs(v) <= 0.5
    p = TrapezoidProfile(np.full(7, 1.0))
    p.reset(np.full(7, q0))
    p.set_goal([goal], [0.5], [0])
    q, v = p.step(DT)
    assert q[0] == goal and v[0] == 0.0 and p.done


def test_velocity_ramp_moves_for_exactly_the_commanded_duration():
    """On an exact clock (period 2^-10 s: its sums are exact) the command is held until exactly
    ``duration`` after its arrival: at 0.25 rad/s for 0.5 s with a = 1 rad/s^2 (one 2^-8 rad/s step a
    cycle) the speed is commanded for the 512 cycles of 0.5 s, the ramp down starts in cycle 513, the
    joint moves for 767 cycles (0.5 + 0.25 s less the last, zero one) and travels exactly 0.25 * 0.5 rad
    (the ramp-up loss is the ramp-down gain)."""
    period = 2.0**-10
    ramp = VelocityRamp(np.full(7, 1.0))
    q0 = (QMIN + QMAX) / 2
    ramp.set_command([0.25], [0.5], [0])
    vs = []
    for _ in range(1000):
        vs.append(ramp.step(q0, period)[0])
    vs = np.array(vs)
    moving = np.flatnonzero(vs != 0.0)
    assert moving[0] == 0 and len(moving) == 767 and moving[-1] == 766  # no gap
    assert np.count_nonzero(vs == 0.25) == 257 and vs[511] == 0.25 and vs[512] < 0.25  # cycles 256 .. 512
    assert vs.sum() * period == pytest.approx(0.25 * 0.5, abs=1e-12)


@pytest.mark.parametrize("period", [0.0, -1e-3, math.inf, math.nan])
def test_velocity_ramp_bad_period_is_a_cycle_that_never_happened(period):
    """A cycle with a bad period (0, negative, infinite, NaN) changes nothing: the velocity is the one
    before, no joint is braking for a limit (even one too fast to stop before it), nothing is announced,
    and the command's clock does not advance: afterwards the ramp runs as a twin that never saw it."""
    q = np.deg2rad([0.0, 0, 0, -90, 0, 90, 0])
    q[0] = QMAX[0] - 0.03 - 0.02  # 2 cm before the stop line of joint 1 ...

    def moving_toward_the_limit():
        ramp = VelocityRamp(ACC)
        ramp.reset([0.3, 0, 0, 0, 0, 0, 0])  # ... at 0.3 rad/s: too fast to stop there at ACC
        ramp.set_command([0.5], [0.05], [0])
        return ramp

    ramp, twin = moving_toward_the_limit(), moving_toward_the_limit()
    v = ramp.step(q, period)
    assert np.array_equal(v, [0.3, 0, 0, 0, 0, 0, 0])
    assert not ramp.limited.any() and ramp.brake_notices == 0
    _, vs = run_ramp(ramp, q, 300)
    _, vs_twin = run_ramp(twin, q, 300)
    assert np.array_equal(vs, vs_twin)
    assert ramp.brake_notices == twin.brake_notices == 1 and vs[-1, 0] == 0.0


# ---------------------------------------------------------------------------------------------
# Mutation survivors of 2026-12-25 (docs/MUTATION.md, motion): each test below fails on the bug
# it names.
# ---------------------------------------------------------------------------------------------


def test_a_velocity_so_small_that_braking_moves_nothing_is_a_plan_at_the_goal():
    # At the goal with a velocity whose braking distance underflows (0.5 * 1e-200 * 1e-200 = 0):
    # the brake ends exactly on the goal, the plan is that brake alone.
    p = plan_trapezoid(0.3, 1e-200, 0.3, 1.0, 1.0)
    assert p.duration == 0.0 and p.goal == 0.3
    assert p.sample(0.0) == (0.3, 0.0) and p.sample(1.0) == (0.3, 0.0)


def test_a_new_trapezoid_profile_is_at_rest_before_any_reset():
    p = TrapezoidProfile(ACC)
    assert p.done and not p.moving.any()
    q, v = p.step(DT)
    assert np.all(q == 0.0) and np.all(v == 0.0)
    assert np.all(p.remaining() == 0.0)


def test_a_goal_at_the_current_position_with_a_new_speed_is_done_at_once():
    p = TrapezoidProfile(ACC)
    p.reset(START_POSE)
    p.set_goal(START_POSE[:2], [0.2, 0.3], joints=[0, 1])  # where it is, a speed it has not had
    assert p.done and np.all(p.durations() == 0.0)
    assert np.all(p.q == np.asarray(START_POSE)) and np.all(p.v == 0.0)


def test_set_goal_does_not_move_the_command_before_the_next_step():
    p = TrapezoidProfile(ACC)
    p.reset(START_POSE)
    p.set_goal([START_POSE[0] + 0.5], [0.5], joints=[0])
    assert p.q[0] == START_POSE[0] and p.v[0] == 0.0  # the plan starts from here at the next step
    p.set_goal([START_POSE[0] - 0.5], [0.5], joints=[0])  # replaced in the same cycle: planned from here
    assert p.durations()[0] == pytest.approx(rest_to_rest_duration(0.5, 0.5, ACC[0]), rel=1e-12)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -1e-3, 0.0])
def test_a_bad_period_does_not_advance_the_profile(bad):
    p = TrapezoidProfile(ACC)
    p.reset(START_POSE)
    p.set_goal([START_POSE[0] + 0.5], [0.5], joints=[0])
    p.step(DT)
    before = p.q.copy(), p.v.copy(), p.remaining().copy()
    q, v = p.step(bad)
    assert np.all(q == before[0]) and np.all(v == before[1]) and np.all(p.remaining() == before[2])


def test_the_profile_is_done_at_the_step_that_reaches_the_end_of_its_plan():
    # d = 1, v = 1, a = 1: a triangle of exactly 2 s; four steps of 0.5 s (all exact in binary).
    p = TrapezoidProfile([1.0] * 7)
    p.reset([0.0] * 7)
    p.set_goal([1.0], [1.0], joints=[0])
    assert p.durations()[0] == 2.0
    for _ in range(3):
        p.step(0.5)
        assert not p.done
    q, v = p.step(0.5)
    assert p.done and q[0] == 1.0 and v[0] == 0.0


def test_synchronised_joints_at_rest_scale_speed_and_acceleration_together():
    # joint 0 over 1.0 rad (2.5 s at 0.5 rad/s, 1 rad/s^2) sets T; joint 1 over 0.25 rad scales
    # its speed and acceleration by lambda = 0.25: peak 0.125 rad/s at 0.25 rad/s^2 (not the
    # full acceleration with a lower cruise speed).
    p = TrapezoidProfile([1.0] * 7, synchronize=True)
    p.reset([0.0] * 7)
    p.set_goal([1.0, 0.25], [0.5, 0.5], joints=[0, 1])
    assert p.durations()[1] == pytest.approx(2.5, rel=1e-9)
    _, vs = run_profile(p)
    acc = np.abs(np.diff(np.concatenate([np.zeros((1, 7)), vs]), axis=0)) / DT
    assert vs[:, 1].max() == pytest.approx(0.125, rel=1e-6)
    assert acc[:, 1].max() == pytest.approx(0.25, rel=1e-3)


def test_a_scalar_goal_and_speed_apply_to_every_named_joint():
    p = TrapezoidProfile(ACC)
    p.reset(START_POSE)
    p.set_goal(0.25, 0.5, joints=[2, 4])
    assert p.goal[2] == 0.25 and p.goal[4] == 0.25 and p.speed[2] == 0.5 and p.speed[4] == 0.5


def test_goals_that_are_not_numbers_are_a_value_error():
    p = TrapezoidProfile(ACC)
    p.reset(START_POSE)
    with pytest.raises(ValueError):
        p.set_goal(["left"] * 7, 0.5)
    with pytest.raises(ValueError):
        VelocityRamp(["fast"] * 7)


def test_velocity_ramp_refuses_a_zero_acceleration_and_takes_a_zero_margin():
    with pytest.raises(ValueError, match="acceleration"):
        VelocityRamp([1.0] * 6 + [0.0])
    assert VelocityRamp(ACC, margin=0.0).margin == 0.0


def _nice_limits(q_max=2.0):
    n = 7
    return FCI_LIMITS.__class__(q_min=np.full(n, -q_max), q_max=np.full(n, q_max), dq_max=np.full(n, 2.0),
                                ddq_max=np.full(n, 10.0), dddq_max=np.full(n, 1000.0), tau_max=np.full(n, 87.0),
                                dtau_max=np.full(n, 1000.0))


def test_velocity_ramp_limit_braking_boundaries_exactly():
    # a = 1, T = 0.5: aT = 0.5.  A stop line 0.375 away allows exactly sqrt(0.25 + 0.75) - 0.5 = 0.5.
    lim = _nice_limits()
    ramp = VelocityRamp([1.0] * 7, limits=lim, margin=0.0, emergency_acceleration=[100.0] * 7)
    ramp.set_command([1.0], [10.0], joints=[0])
    q = np.zeros(7)
    q[0] = 2.0 - 0.375
    v = ramp.step(q, 0.5)
    # new = 0 + aT = 0.5 = allowed: not limited (new > up is false), and no parking (up < aT false)
    assert v[0] == 0.5 and not ramp.limited[0]
    # moving at exactly aT with less room than that: parks
    q[0] = 2.0 - 0.25
    v = ramp.step(q, 0.5)
    assert v[0] == 0.0 and ramp.limited[0]


def test_velocity_ramp_lower_limit_braking_is_reported_as_lower():
    lim = _nice_limits()
    ramp = VelocityRamp([1.0] * 7, limits=lim, margin=0.0, emergency_acceleration=[100.0] * 7)
    ramp.set_command([-1.0], [10.0], joints=[3])
    q = np.zeros(7)
    q[3] = -2.0 + 0.375
    v = ramp.step(q, 0.5)
    assert v[3] == -0.5 and not ramp.limited[3]  # exactly the allowed speed: not braking yet
    q[3] = -2.0 + 0.1  # moving at -aT with less room than that: parks
    v = ramp.step(q, 0.5)
    assert v[3] == 0.0 and ramp.limited[3] and ramp.brake_notices == 1 and ramp.last_brake == (3, -1)


def test_synchronised_replans_of_moving_joints_all_last_the_slowest_joints_time():
    # Joints 0 and 1 moving (a first synchronised goal, interrupted), then a new goal for 0, 1 and
    # 2 (at rest): every joint's new plan lasts T, the slowest one's, in 300 seeded scenarios of
    # short motions (where the cruise-speed formulas' discriminants are small).
    rng = np.random.default_rng(7)
    for _ in range(300):
        p = TrapezoidProfile([1.0] * 7, synchronize=True)
        p.reset([0.0] * 7)
        p.set_goal(rng.uniform(-1, 1, 2), rng.uniform(0.1, 1.0, 2), joints=[0, 1])
        for _ in range(int(rng.integers(10, 800))):
            p.step(DT)
        goal, speed = rng.uniform(-1, 1, 3), rng.uniform(0.1, 1.0, 3)
        p.set_goal(goal, speed, joints=[0, 1, 2])
        d = p.durations()[:3]
        moving = d > 0.0
        assert np.all(np.abs(d[moving] - d.max()) <= 1e-9 * d.max() + 1e-12), (goal, speed, d)
