"""The compiled 1 kHz kernels (hardware/compiled.py) against what they replace: the recursive
Newton-Euler inverse dynamics against PyBullet's own, the FCI sample against the numpy command
processor, the joint-tracking cycle against FrankaSimHW's numpy path, and a whole motion with and
without them.  Each comparison is exact where the kernel repeats the numpy arithmetic, and to
rounding (1e-9) where it replaces PyBullet's."""

import math
import os

import numpy as np
import pybullet
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pybullet_utils.bullet_client import BulletClient

from franka_robot_controller_pi.hardware import compiled, fci, franka_sim_hw, rigid_body
from franka_robot_controller_pi.hardware.franka_model import RigidLoad
from franka_robot_controller_pi.hardware.franka_sim_hw import FrankaSimHW, SimConfig
from franka_robot_controller_pi.hardware.hardware_interface import (
    POSITION_JOINT_INTERFACE,
    ControllerInfo,
    InterfaceResources,
)
from franka_robot_controller_pi.hardware.panda_bullet import GRAVITY, PandaModel
from franka_robot_controller_pi.panda.limits import FCI_LIMITS, JOINT_NAMES, START_POSE

DT = 1e-3


def test_the_kernels_are_compiled_here():
    """numba is a requirement: without it every comparison below would test Python against Python."""
    if os.environ.get("FRANKA_PI_JIT") == "0":
        assert not compiled.ENABLED
    else:
        assert compiled.ENABLED, "numba is missing (requirements.txt): the 1 kHz kernels run as Python"


# -- inverse dynamics ------------------------------------------------------------------------------

def _bullet_id(model, q, dq, ddq):
    """PyBullet's calculateInverseDynamics on the model's client, the arm's 7 torques."""
    b = model._b
    tau = model._p.calculateInverseDynamics(model._id, b.full(q), b.full(dq, 0.0), b.full(ddq, 0.0))
    return np.asarray(tau)[b.arm_dof]


def _bullet_mass(model, q):
    b = model._b
    M = np.asarray(model._p.calculateMassMatrix(model._id, b.full(q)))
    return M[np.ix_(b.arm_dof, b.arm_dof)]


@pytest.fixture(scope="module")
def model():
    m = PandaModel()
    yield m
    m.close()


def _states(seed, n):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (rng.uniform(FCI_LIMITS.q_min, FCI_LIMITS.q_max), rng.uniform(-2.5, 2.5, 7),
               rng.uniform(-15.0, 15.0, 7))


def test_rnea_is_pybullets_inverse_dynamics(model):
    chain = rigid_body.chain_from_bullet(model._p, model._id, model._b.arm, (0.0, 0.0, GRAVITY))
    chain.set_fingers(model._b.finger_q)  # finger_joints are in the hand's order
    for q, dq, ddq in _states(1, 200):
        ref = _bullet_id(model, q, dq, ddq)
        np.testing.assert_allclose(chain.inverse_dynamics(q, dq, ddq), ref, rtol=0, atol=1e-9)
        # each term alone: gravity, velocity product, inertia
        z = np.zeros(7)
        np.testing.assert_allclose(chain.inverse_dynamics(q, z, z), _bullet_id(model, q, z, z), rtol=0, atol=1e-9)
        np.testing.assert_allclose(chain.mass_matrix(q), _bullet_mass(model, q), rtol=0, atol=1e-9)


def test_the_python_kernel_is_the_same_function(model):
    """The undecorated function (what runs without numba, and under mutation testing) gives the same."""
    chain = rigid_body.chain_from_bullet(model._p, model._id, model._b.arm, (0.0, 0.0, GRAVITY))
    chain.set_fingers(model._b.finger_q)  # finger_joints are in the hand's order
    c = chain
    for q, dq, ddq in _states(2, 20):
        out = np.empty(7)
        rigid_body._rnea(q, dq, ddq, c.X_R, c.X_p, c.axis, c.body_link, c.mass, c.com, c.inertia, c.gravity, out)
        np.testing.assert_allclose(out, _bullet_id(model, q, dq, ddq), rtol=0, atol=1e-9)
        M = np.empty((7, 7))
        rigid_body._mass_matrix(q, c.X_R, c.X_p, c.axis, c.body_link, c.mass, c.com, c.inertia, M)
        np.testing.assert_allclose(M, _bullet_mass(model, q), rtol=0, atol=1e-9)
        assert np.array_equal(M, M.T)


def test_fingers_move_the_model_as_in_pybullet():
    m = PandaModel()
    try:
        for width in (0.0, 0.013, 0.04):
            m.set_fingers(width, width)
            for q, dq, ddq in _states(3, 10):
                np.testing.assert_allclose(m.inverse_dynamics(q, dq, ddq), _bullet_id(m, q, dq, ddq), rtol=0, atol=1e-9)
        # the fingers do change the torques (the test would pass on a kernel ignoring them otherwise)
        q, dq, ddq = next(_states(4, 1))
        m.set_fingers(0.0, 0.0)
        closed = m.inverse_dynamics(q, dq, ddq)
        m.set_fingers(0.04, 0.04)
        assert np.abs(m.inverse_dynamics(q, dq, ddq) - closed).max() > 1e-4
    finally:
        m.close()


def test_bare_flange_and_payload_match_pybullet():
    bare = PandaModel(load_gripper=False)
    try:
        for q, dq, ddq in _states(5, 20):
            np.testing.assert_allclose(bare.inverse_dynamics(q, dq, ddq), _bullet_id(bare, q, dq, ddq),
                                       rtol=0, atol=1e-9)
            np.testing.assert_allclose(bare.mass(q), _bullet_mass(bare, q), rtol=0, atol=1e-9)
    finally:
        bare.close()
    m = PandaModel()
    try:
        load = RigidLoad(1.2, np.array([0.02, -0.01, 0.08]), np.diag([0.002, 0.003, 0.001]))
        m.set_payload(load)
        assert m.chain is None  # the payload's gravity-moment correction is not in the kernel
        for q, dq, ddq in _states(6, 20):
            ref = _bullet_id(m, q, dq, ddq) - m._payload_torque(q)
            np.testing.assert_allclose(m.inverse_dynamics(q, dq, ddq), ref, rtol=0, atol=1e-9)
            np.testing.assert_allclose(m.mass(q), _bullet_mass(m, q), rtol=0, atol=1e-9)
    finally:
        m.close()


def test_gravity_earth_scales_exactly(model):
    q = next(_states(7, 1))[0]
    g = model.gravity(q)
    np.testing.assert_array_equal(model.gravity(q, gravity_earth=[0.0, 0.0, 2 * GRAVITY]), 2 * g)
    np.testing.assert_array_equal(model.gravity(q, gravity_earth=[0.0, 0.0, 0.0]), np.zeros(7))
    sideways = model.gravity(q, gravity_earth=[GRAVITY, 0.0, 0.0])
    model._p.setGravity(GRAVITY, 0.0, 0.0)
    try:
        z = np.zeros(7)
        np.testing.assert_allclose(sideways, _bullet_id(model, q, z, z), rtol=0, atol=1e-9)
    finally:
        model._p.setGravity(0.0, 0.0, GRAVITY)


def test_chain_refuses_what_is_not_an_arm(model):
    with pytest.raises(ValueError, match="7 arm joints"):
        rigid_body.chain_from_bullet(model._p, model._id, model._b.arm[:6], (0.0, 0.0, GRAVITY))
    with pytest.raises(ValueError, match=r"^arm joint panda_joint5 does not follow panda_joint3$"):
        arm = list(model._b.arm)
        arm[3], arm[4] = arm[4], arm[3]
        rigid_body.chain_from_bullet(model._p, model._id, arm, (0.0, 0.0, GRAVITY))
    with pytest.raises(ValueError, match="not revolute"):
        arm = list(model._b.arm)
        arm[6] = model._b.fingers[0]
        rigid_body.chain_from_bullet(model._p, model._id, arm, (0.0, 0.0, GRAVITY))


# -- the FCI sample --------------------------------------------------------------------------------

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
small = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
any_float = st.one_of(finite, st.sampled_from([np.nan, np.inf, -np.inf, 1e308, -1e308]))


def _processors(rate_limiting, cutoff, q0, dq0):
    a = fci.CommandProcessor(FCI_LIMITS, rate_limiting, cutoff)
    b = fci.CommandProcessor(FCI_LIMITS, rate_limiting, cutoff)
    for p in (a, b):
        p.reset(q0, dq0)
    return a, b


def _sample(proc, velocity, cmd, enabled, monkeypatch):
    monkeypatch.setattr(compiled, "ENABLED", enabled)
    return (proc.process_velocity if velocity else proc.process_position)(cmd)


@settings(max_examples=300, deadline=None)
@given(velocity=st.booleans(), rate_limiting=st.booleans(), cutoff=st.sampled_from([100.0, 1000.0]),
       q0=st.lists(st.floats(-2.5, 2.5), min_size=7, max_size=7),
       dq0=st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
       steps=st.lists(st.lists(st.one_of(small, any_float), min_size=7, max_size=7), min_size=1, max_size=6),
       scale=st.sampled_from([1e-4, 1e-2, 1.0]), near_limit=st.booleans())
def test_compiled_sample_equals_the_numpy_processor(velocity, rate_limiting, cutoff, q0, dq0, steps, scale,
                                                    near_limit):
    """Same committed state to the bit, the same violations, over a few cycles of arbitrary commands; with
    ``near_limit`` the velocity starts within 0.02 rad/s of the rate limiter's velocity bound (where it
    bounds the acceleration)."""
    if near_limit:
        vmax = fci.CommandProcessor(FCI_LIMITS, True, cutoff)._vmax
        dq0 = [math.copysign(m - 0.02 * abs(f), f) for m, f in zip(vmax, dq0)]
    # np.errstate: the numpy path warns of overflows (1e308 commands)
    with np.errstate(all="ignore"), pytest.MonkeyPatch.context() as mp:
        fast, ref = _processors(rate_limiting, cutoff, q0, dq0 if velocity else None)
        for step in steps:
            base = ref.dq_d if velocity else ref.q_d
            cmd = np.asarray(base) + scale * np.asarray(step, dtype=float)
            out_f = _sample(fast, velocity, cmd, True, mp)
            out_r = _sample(ref, velocity, cmd, False, mp)
            for a, b in zip(out_f, out_r):
                np.testing.assert_array_equal(a, b)
            np.testing.assert_array_equal(fast.dddq_d, ref.dddq_d)
            assert [str(v) for v in fast.last_violations] == [str(v) for v in ref.last_violations]
            assert not out_f[0].flags.writeable and not fast.dddq_d.flags.writeable
            if ref.last_violations:
                for p in (fast, ref):
                    p.reset(q0)


@pytest.mark.parametrize("velocity", [False, True])
@pytest.mark.parametrize("cutoff", [100.0, 1000.0])
def test_compiled_sample_at_the_rate_limiters_velocity_bound_is_the_numpy_one(velocity, cutoff):
    """Moving within a few mrad/s of the rate limiter's velocity bound, either way, commanded further out:
    the bound limits the acceleration, the sample stays inside the FCI limits, and the kernel accepts it
    with the numpy processor's committed state to the bit (a sample the kernel declined would be redone in
    numpy: the property test above cannot see a wrong kernel result there)."""
    for sign in (1.0, -1.0):
        for margin in (0.001, 0.005, 0.01):
            for push in (0.002, 0.01, 0.05):
                ref, fast = (fci.CommandProcessor(FCI_LIMITS, True, cutoff) for _ in range(2))
                dq0 = sign * (ref._vmax - margin)
                for p in (ref, fast):
                    p.reset(START_POSE, dq0)
                v_cmd = dq0 + sign * push
                cmd = v_cmd if velocity else START_POSE + v_cmd * DT
                out = np.empty((4, 7))
                ok = fci.joint_sample(np.array(cmd), ref.q_d, ref.dq_d, ref.ddq_d, velocity, ref._k, True, DT,
                                      ref._consts, out)
                with pytest.MonkeyPatch.context() as mp:
                    mp.setattr(compiled, "ENABLED", False)
                    q_d, dq_d, ddq_d = (ref.process_velocity if velocity else ref.process_position)(cmd)
                    mp.setattr(compiled, "ENABLED", True)  # the processor's own call of the kernel
                    got = (fast.process_velocity if velocity else fast.process_position)(cmd)
                assert ref.last_violations == [] and ok, (sign, margin, push)
                for row, want in zip(out, (q_d, dq_d, ddq_d, ref.dddq_d)):
                    np.testing.assert_array_equal(row, want)
                for row, want in zip((*got, fast.dddq_d), (q_d, dq_d, ddq_d, ref.dddq_d)):
                    np.testing.assert_array_equal(row, want)
                assert np.all(np.abs(dq_d) <= ref._vmax + 1e-12)  # the bound held


def test_compiled_sample_without_filter_or_limiter_commits_the_command_itself():
    """No low pass (cutoff 1 kHz) and no rate limiter: the committed position (position interface) or
    velocity (velocity interface) is the command, bit for bit, as libfranka passes it on; not the command
    recomputed from the previous sample (last + (cmd - last), last + dt (cmd - last) / dt), which differs in
    the last bits now and then."""
    rng = np.random.default_rng(21)
    proc = fci.CommandProcessor(FCI_LIMITS, False, 1000.0)
    assert proc._k == 1.0
    c = proc._consts
    out = np.empty((4, 7))
    z = np.zeros(7)
    for _ in range(300):
        cmd = START_POSE + rng.uniform(-1e-4, 1e-4, 7)
        v_last = (cmd - START_POSE) / DT + rng.uniform(-1e-3, 1e-3, 7)  # within the acceleration and jerk limits
        assert fci.joint_sample(cmd, START_POSE, v_last, z, False, 1.0, False, DT, c, out)
        np.testing.assert_array_equal(out[0], cmd)
        v_cmd = v_last + rng.uniform(-2e-3, 2e-3, 7)  # jerk at most 2000 rad/s^3
        assert fci.joint_sample(v_cmd, START_POSE, v_last, z, True, 1.0, False, DT, c, out)
        np.testing.assert_array_equal(out[1], v_cmd)


def test_compiled_sample_declines_what_the_checks_refuse():
    """The kernel's answer alone (no numpy after it): False for non-finite commands and for a
    sample past any limit, True (with the committed rows) for a fine one."""
    proc = fci.CommandProcessor(FCI_LIMITS, False, 1000.0)
    proc.reset(START_POSE)
    c = proc._consts
    out = np.empty((4, 7))
    z = np.zeros(7)
    ok = START_POSE + 1e-6
    assert fci.joint_sample(ok, proc.q_d, z, z, False, 1.0, False, DT, c, out)
    np.testing.assert_array_equal(out[0], ok)
    np.testing.assert_array_equal(out[1], (ok - START_POSE) / DT)
    for j in range(7):
        for bad in (np.nan, np.inf):
            cmd = ok.copy()
            cmd[j] = bad
            assert not fci.joint_sample(cmd, proc.q_d, z, z, False, 1.0, False, DT, c, out)
        above = START_POSE.copy()
        above[j] = FCI_LIMITS.q_max[j] + 1e-9
        prev = above.copy()  # no motion, only the position beyond the limit
        assert not fci.joint_sample(above, prev, z, z, False, 1.0, False, DT, c, out)
        below = START_POSE.copy()
        below[j] = FCI_LIMITS.q_min[j] - 1e-9
        assert not fci.joint_sample(below, below.copy(), z, z, False, 1.0, False, DT, c, out)
        for row, limit in ((1, FCI_LIMITS.dq_max), (2, FCI_LIMITS.ddq_max), (3, FCI_LIMITS.dddq_max)):
            # velocity commands with one difference at 1.001 x its limit (the others 0), then at 0.99 x
            for factor, expect in ((1.001, False), (0.99, True)):
                x = limit[j] * factor
                cmd, v_last, a_last = np.zeros(7), np.zeros(7), np.zeros(7)
                if row == 1:  # a constant velocity
                    cmd[j] = v_last[j] = x
                elif row == 2:  # a constant acceleration
                    cmd[j], a_last[j] = x * DT, x
                else:  # a jerk from rest
                    cmd[j] = x * DT * DT
                got = fci.joint_sample(cmd, START_POSE, v_last, a_last, True, 1.0, False, DT, c, out)
                assert got is expect, (j, row, factor)
                if expect:
                    assert abs(out[row, j] - x) <= 1e-9 * abs(x)


# -- the joint-tracking cycle ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def hw():
    h = FrankaSimHW(SimConfig())
    # its own chain (hw._chain is None where the kernels are switched off, FRANKA_PI_JIT=0)
    m = h.model
    h.test_chain = rigid_body.chain_from_bullet(m._p, m._id, m._b.arm, (0.0, 0.0, GRAVITY))
    h.test_chain.set_fingers(m._b.finger_q)
    yield h
    h.close()


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), feedforward=st.booleans(),
       edge=st.sampled_from(["none", "q", "q_lo", "dq", "stop", "at_hi", "at_lo"]))
def test_compiled_tracking_equals_the_numpy_path(hw, seed, feedforward, edge):
    """track_joint's verdict and torque against _check_stopping, fci.check_measured_state, _impedance and
    the clamp, at random states near and beyond the limits, and on them (a sample at rest on a limit
    passes)."""
    rng = np.random.default_rng(seed)
    lim = hw.limits
    q = rng.uniform(lim.q_min, lim.q_max)
    dq = rng.uniform(-1.0, 1.0, 7)
    q_d = q + rng.normal(0, 0.01, 7)
    dq_d = dq + rng.normal(0, 0.05, 7)
    q_n = q_d + rng.normal(0, 1e-3, 7)
    dq_n = dq_d + rng.normal(0, 0.05, 7)
    ddq_n = rng.normal(0, 5.0, 7)
    j = int(rng.integers(7))
    if edge == "q":
        q[j] = lim.q_max[j] + rng.choice([-1e-9, 0.0, 1e-9])
    elif edge == "q_lo":
        q[j] = lim.q_min[j] + rng.choice([-1e-9, 0.0, 1e-9])
    elif edge == "dq":
        dq[j] = -lim.dq_max[j] + rng.choice([-1e-9, 0.0, 1e-9])
    elif edge in ("at_hi", "at_lo"):  # the next sample on the limit, at rest: its stopping bound is the limit
        q_n[j] = lim.q_max[j] if edge == "at_hi" else lim.q_min[j]
        dq_n[j] = 0.0
    elif edge == "stop":
        q_n[j] = lim.q_max[j] - 0.05
        dq_n[j] = 1.5 + rng.uniform(-0.5, 1.0)
    measured_ok = not fci.check_measured_state(q, dq, lim)
    ref_ok = not hw._check_stopping(q_n, dq_n) and measured_ok
    # the kernel tests _check_stopping's upper bound of the braking distance only (a sample past it goes
    # to the exact test in numpy)
    ub = q_n + dq_n * np.abs(dq_n) * hw._half_inv_a
    fast_ok = bool(((ub <= hw._q_hi) & (ub >= hw._q_lo)).all()) and measured_ok
    assert ref_ok or not fast_ok  # the bound is sound
    # numpy path: the impedance as FrankaSimHW computes it (state saved and restored around it)
    saved = [a.copy() for a in (hw._q, hw._dq, hw._q_d, hw._dq_d, hw._ddq_d)]
    ff = hw._feedforward
    try:
        hw._q[:], hw._dq[:], hw._q_d[:], hw._dq_d[:] = q, dq, q_d, dq_d
        hw._feedforward = feedforward
        tau_ref, _ = hw._impedance(q_n, dq_n, ddq_n)
        tau_ref = np.clip(tau_ref, -hw._tau_max, hw._tau_max)
    finally:
        hw._feedforward = ff
        for a, s in zip((hw._q, hw._dq, hw._q_d, hw._dq_d, hw._ddq_d), saved):
            a[:] = s
    c = hw.test_chain
    acc, tau = np.zeros(7), np.zeros(7)
    ok = franka_sim_hw.track_joint(q, dq, q_d, dq_d, q_n, dq_n, ddq_n, feedforward, hw._K, hw._D, hw._K_acc,
                                   hw._D_acc, hw._track_consts, c.X_R, c.X_p, c.axis, c.body_link, c.mass, c.com,
                                   c.inertia, c.gravity, acc, tau)
    assert ok == fast_ok
    if ok:  # the same sample with a torque that is not finite: declined (numpy reports it)
        bad = ddq_n.copy()
        bad[j] = np.nan
        assert not franka_sim_hw.track_joint(q, dq, q_d, dq_d, q_n, dq_n, bad, True, hw._K, hw._D, hw._K_acc,
                                             hw._D_acc, hw._track_consts, c.X_R, c.X_p, c.axis, c.body_link,
                                             c.mass, c.com, c.inertia, c.gravity, np.zeros(7), np.zeros(7))
    if edge in ("at_hi", "at_lo"):  # the bound is exactly the limit there: inside
        assert hw._q_lo[j] <= ub[j] <= hw._q_hi[j]
    if ok:
        if compiled.ENABLED:  # the same kernel inside _impedance: the same bits
            np.testing.assert_array_equal(tau, tau_ref)
        else:  # _impedance on PyBullet's inverse dynamics
            np.testing.assert_allclose(tau, tau_ref, rtol=0, atol=1e-9)


def _run_motion(jit, monkeypatch, cycles=1500):
    """A joint position motion (all joints, 0.3 rad over ~1 s) on a fresh arm; q per cycle."""
    monkeypatch.setattr(compiled, "ENABLED", jit)
    hw = FrankaSimHW(SimConfig())
    try:
        if not jit:
            hw.model._chain = None  # the model as without numba: PyBullet's inverse dynamics
        handles = [hw.get(POSITION_JOINT_INTERFACE).get_handle(n) for n in JOINT_NAMES]
        hw.read(0.0, DT)
        hw.do_switch([ControllerInfo("c", "test/c", [InterfaceResources(POSITION_JOINT_INTERFACE,
                                                                         frozenset(JOINT_NAMES))])], [])
        q0 = np.array([h.get_position() for h in handles])
        out = []
        for k in range(cycles):
            hw.read(k * DT, DT)
            s = min(1.0, k / 1000.0)
            s = s * s * (3 - 2 * s)  # smooth step
            for h, v in zip(handles, q0 + 0.3 * s):
                h.set_command(v)
            assert hw.write(k * DT, DT) == []
            hw.step()
            out.append(hw.robot_state.q.copy())
        return np.array(out), hw.robot_state.tau_ext_hat_filtered.copy()
    finally:
        hw.close()


def test_a_motion_is_the_same_with_and_without_the_kernels(monkeypatch):
    q_fast, ext_fast = _run_motion(True, monkeypatch)
    q_ref, ext_ref = _run_motion(False, monkeypatch)
    assert np.abs(q_fast[-1] - q_fast[0]).min() > 0.25  # it moved
    np.testing.assert_allclose(q_fast, q_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ext_fast, ext_ref, rtol=0, atol=1e-6)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_compiled_estimate_equals_the_numpy_path(hw, seed):
    """estimate_residual against _estimate_external's numpy lines: ddq by difference, the residual
    against the inverse dynamics at the step's start, the low pass."""
    rng = np.random.default_rng(seed)
    q_prev = rng.uniform(FCI_LIMITS.q_min, FCI_LIMITS.q_max)
    dq_prev, dq = rng.uniform(-2, 2, 7), rng.uniform(-2, 2, 7)
    tau = rng.uniform(-80, 80, 7)
    value0 = rng.uniform(-5, 5, 7)
    gain = float(rng.uniform(0.01, 1.0))
    c = hw.test_chain
    ddq, residual, value = np.empty(7), np.empty(7), value0.copy()
    franka_sim_hw.estimate_residual(q_prev, dq_prev, dq, tau, DT, gain, c.X_R, c.X_p, c.axis, c.body_link, c.mass,
                                    c.com, c.inertia, c.gravity, ddq, residual, value)
    ddq_ref = (dq - dq_prev) / DT
    residual_ref = tau - c.inverse_dynamics(q_prev, dq_prev, ddq_ref)
    value_ref = value0 + gain * (residual_ref - value0)
    np.testing.assert_array_equal(ddq, ddq_ref)
    np.testing.assert_array_equal(residual, residual_ref)
    np.testing.assert_array_equal(value, value_ref)
    np.testing.assert_allclose(residual, tau - _bullet_id(hw.model, q_prev, dq_prev, ddq_ref), rtol=0, atol=1e-9)


_ONE_SIGNATURE = r"""
import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from franka_robot_controller_pi.hardware import compiled, fci, franka_sim_hw, rigid_body
from franka_robot_controller_pi.hardware.franka_sim_hw import FrankaSimHW, SimConfig
from franka_robot_controller_pi.hardware.hardware_interface import (
    POSITION_JOINT_INTERFACE, VELOCITY_JOINT_INTERFACE, ControllerInfo, InterfaceResources)
from franka_robot_controller_pi.panda.limits import JOINT_NAMES
assert compiled.ENABLED
KERNELS = (fci.joint_sample, franka_sim_hw.track_joint, franka_sim_hw.estimate_residual, rigid_body.rnea,
           rigid_body.mass_matrix)
hw = FrankaSimHW(SimConfig())
for kern in KERNELS:  # loaded (or compiled) by the construction, before any cycle
    print("init" + kern.py_func.__name__, len(kern.signatures))
k = 0
def run(iface, cycles, value):
    global k
    handles = [hw.get(iface).get_handle(n) for n in JOINT_NAMES]
    hw.read(k * 1e-3, 1e-3)
    info = ControllerInfo("c", "t/c", [InterfaceResources(iface, frozenset(JOINT_NAMES))])
    hw.do_switch([info], [])
    q0 = [h.get_position() for h in handles]
    for i in range(cycles):
        hw.read(k * 1e-3, 1e-3)
        for h, q in zip(handles, q0):
            h.set_command(value(q, i))
        assert hw.write(k * 1e-3, 1e-3) == []
        hw.step()
        k += 1
    hw.do_switch([], [info])
    for _ in range(300):  # come to rest
        hw.read(k * 1e-3, 1e-3); hw.write(k * 1e-3, 1e-3); hw.step(); k += 1
run(POSITION_JOINT_INTERFACE, 300, lambda q, i: q + 1e-4 * i)
hw.set_joint_impedance([500.0] * 7)
run(POSITION_JOINT_INTERFACE, 300, lambda q, i: q - 1e-4 * i)
run(VELOCITY_JOINT_INTERFACE, 300, lambda q, i: 0.05)
rs = hw.robot_state
ro = np.array(rs.q)
ro.setflags(write=False)
for q in (rs.q, list(rs.q), ro, np.asfortranarray(np.array([rs.q]))[0]):
    hw.model.inverse_dynamics(q, rs.dq, rs.dq)
    hw.model.mass(q)
    hw.model.gravity(q)
    hw.model.coriolis(q, rs.dq)
for kern in KERNELS:
    print(kern.py_func.__name__, len(kern.signatures))
"""


def test_each_kernel_is_compiled_for_one_argument_type_only():
    """In a process of its own, as the node: motions in position and velocity mode, new joint gains,
    the model called with read-only arrays and lists: each kernel saw one argument type, the one the
    hardware's construction already loaded it for (FrankaSimHW.warm_kernels), so numba never loads or
    compiles in the loop (loading is 5-15 ms, a compilation a second's stall: lost packets in strict real
    time)."""
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-c", _ONE_SIGNATURE], capture_output=True, text=True, timeout=300,
                         env=dict(os.environ, FRANKA_PI_JIT="1"))
    assert res.returncode == 0, res.stdout + res.stderr
    counts = dict(line.split() for line in res.stdout.splitlines() if line.strip())
    names = ("_joint_sample", "_track_joint", "_estimate_residual", "_rnea", "_mass_matrix")
    assert counts == {**{n: "1" for n in names}, **{"init" + n: "1" for n in names}}, counts


def test_chain_parameters_are_checked_and_copied(model):
    c = rigid_body.chain_from_bullet(model._p, model._id, model._b.arm, (0.0, 0.0, GRAVITY))
    good = dict(X_R=c.X_R, X_p=c.X_p, axis=c.axis, body_link=c.body_link, mass=c.mass, com=c.com, inertia=c.inertia,
                gravity=c.gravity)
    copy = rigid_body.ArmChain(**good)
    assert copy.X_R is not c.X_R and np.array_equal(copy.X_R, c.X_R) and copy.body_link.dtype == np.int64
    q = np.full(7, 0.3)
    np.testing.assert_array_equal(copy.inverse_dynamics(q, q, q), c.inverse_dynamics(q, q, q))
    n = len(c.mass)
    bad = {
        "X_R": c.X_R[:6], "X_p": np.zeros((7, 2)), "axis": np.zeros((6, 3)), "mass": c.mass[:-1],
        "com": np.zeros((n, 2)), "inertia": np.zeros((n, 3)), "gravity": [0.0, -9.81],
    }
    for name, value in bad.items():
        # a shorter mass list means fewer bodies: the first parameter that no longer fits is named
        with pytest.raises(ValueError, match=f"ArmChain: {name}" if name != "mass" else "ArmChain: com"):
            rigid_body.ArmChain(**(good | {name: value}))
    nan = c.X_p.copy()
    nan[2, 1] = np.nan
    with pytest.raises(ValueError, match="X_p must be .* got non-finite values"):
        rigid_body.ArmChain(**(good | {"X_p": nan}))
    for links in (np.full(n, 7), np.full(n, -1), np.zeros(n - 1, dtype=int), np.zeros(n)):
        with pytest.raises(ValueError, match="body_link"):
            rigid_body.ArmChain(**(good | {"body_link": links}))
    with pytest.raises(ValueError, match="finger_body"):
        rigid_body.ArmChain(**good, finger_body=[n], finger_com0=[np.zeros(3)], finger_axis=[np.zeros(3)])
    with pytest.raises(ValueError, match="finger_body"):
        rigid_body.ArmChain(**good, finger_body=[0, 1], finger_com0=[np.zeros(3)], finger_axis=[np.zeros(3)])
    with pytest.raises(ValueError, match="need 7 values"):
        c.inverse_dynamics(np.zeros(6), q, q)
    with pytest.raises(ValueError, match="need 7 values"):
        c.mass_matrix(np.zeros(8))


def _random_arm(client, rng, extra=()):
    """A fixed-base (base mass 0) multibody unlike the Panda: 7 revolute joints with random axes, frames, masses and
    inertias (inertial frames rotated), the base off the origin; then a fixed link, a prismatic one with
    a random axis and a fixed link on it (as the hand and its finger); ``extra`` more (parent, joint type).
    Parents as createMultiBody numbers them: 0 the base, i + 1 link i."""
    def quat():
        v = rng.normal(size=4)
        return (v / np.linalg.norm(v)).tolist()

    def unit():
        v = rng.normal(size=3)
        return (v / np.linalg.norm(v)).tolist()

    links = [(k, pybullet.JOINT_REVOLUTE) for k in range(7)]
    links += [(7, pybullet.JOINT_FIXED), (8, pybullet.JOINT_PRISMATIC), (9, pybullet.JOINT_FIXED), *extra]
    n = len(links)
    body = client.createMultiBody(
        baseMass=0.0, basePosition=rng.uniform(-0.5, 0.5, 3).tolist(), baseOrientation=quat(),
        linkMasses=rng.uniform(0.2, 3.0, n).tolist(), linkCollisionShapeIndices=[-1] * n,
        linkVisualShapeIndices=[-1] * n, linkPositions=[rng.uniform(-0.2, 0.2, 3).tolist() for _ in range(n)],
        linkOrientations=[quat() for _ in range(n)],
        linkInertialFramePositions=[rng.uniform(-0.1, 0.1, 3).tolist() for _ in range(n)],
        linkInertialFrameOrientations=[quat() for _ in range(n)],
        linkParentIndices=[p for p, _ in links], linkJointTypes=[t for _, t in links],
        linkJointAxis=[unit() for _ in range(n)])
    for j in range(n):  # principal moments of a random box (a physical inertia: each below the sum of the others)
        m = client.getDynamicsInfo(body, j)[0]
        a, b, c = rng.uniform(0.02, 0.3, 3)
        moments = [m / 12 * (b * b + c * c), m / 12 * (a * a + c * c), m / 12 * (a * a + b * b)]
        client.changeDynamics(body, j, localInertiaDiagonal=moments, linearDamping=0, angularDamping=0, jointDamping=0)
    return body


def test_rnea_is_pybullets_on_an_arm_unlike_the_panda():
    """Arbitrary joint axes, rotated joint and inertial frames, a base off the origin, a prismatic link
    carrying a fixed one: what the Panda's axes (all z) and frames would let a wrong formula pass."""
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        rng = np.random.default_rng(11)
        for _ in range(3):
            client.resetSimulation()
            g = rng.normal(size=3) * 5.0
            client.setGravity(*g.tolist())
            body = _random_arm(client, rng)
            # PyBullet's inverse dynamics applies the gravity vector in the base's frame (it ignores the base's
            # orientation; the Panda's base is not rotated): the chain gets that gravity in the world
            R_base = np.asarray(client.getMatrixFromQuaternion(client.getBasePositionAndOrientation(body)[1]))
            chain = rigid_body.chain_from_bullet(client, body, list(range(7)), R_base.reshape(3, 3) @ g)
            for x in (0.0, 0.03, -0.02):
                client.resetJointState(body, 8, x)
                chain.set_fingers([x])
                for _ in range(5):
                    q, dq, ddq = rng.uniform(-3, 3, 7), rng.uniform(-2, 2, 7), rng.uniform(-10, 10, 7)
                    ref = client.calculateInverseDynamics(body, q.tolist() + [x], dq.tolist() + [0.0],
                                                          ddq.tolist() + [0.0])
                    np.testing.assert_allclose(chain.inverse_dynamics(q, dq, ddq), ref[:7], rtol=0, atol=1e-9)
                    M = np.asarray(client.calculateMassMatrix(body, q.tolist() + [x]))[:7, :7]
                    np.testing.assert_allclose(chain.mass_matrix(q), M, rtol=0, atol=1e-9)
    finally:
        client.disconnect()


def test_chain_refuses_bodies_that_do_not_ride_on_the_arm():
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        rng = np.random.default_rng(12)
        body = _random_arm(client, rng, extra=[(0, pybullet.JOINT_FIXED)])  # a link on the base, beside the arm
        with pytest.raises(ValueError, match=r"^link .* does not ride on the arm$"):
            rigid_body.chain_from_bullet(client, body, list(range(7)), (0, 0, -9.81))
        client.resetSimulation()
        body = _random_arm(client, rng, extra=[(10, pybullet.JOINT_SPHERICAL)])  # on the finger's link
        with pytest.raises(ValueError, match=r"^joint .*: only fixed and prismatic joints may hang from the arm$"):
            rigid_body.chain_from_bullet(client, body, list(range(7)), (0, 0, -9.81))
        client.resetSimulation()
        body = _random_arm(client, rng, extra=[(7, pybullet.JOINT_REVOLUTE)])  # an 8th revolute joint on link 6
        with pytest.raises(ValueError, match=r"^the first arm joint must hang from the base$"):
            rigid_body.chain_from_bullet(client, body, [1, 2, 3, 4, 5, 6, 10], (0, 0, -9.81))
    finally:
        client.disconnect()


def test_chain_takes_any_7_vector_and_leaves_it_alone(model):
    c = rigid_body.chain_from_bullet(model._p, model._id, model._b.arm, (0.0, 0.0, GRAVITY))
    q = np.linspace(-1.0, 1.0, 7)
    ref = c.inverse_dynamics(q, q, q)
    ro = q.copy()
    ro.setflags(write=False)
    for v in (q.tolist(), ro, np.asfortranarray(q[None, :])[0], np.repeat(q, 2)[::2], q[::-1][::-1],
              np.array([q]), np.round(q * 0).astype(int) + q):
        np.testing.assert_array_equal(c.inverse_dynamics(v, v, v), ref)
        np.testing.assert_array_equal(c.mass_matrix(v), c.mass_matrix(q))
    whole = np.arange(7)  # integers: taken as the floats they are
    np.testing.assert_array_equal(c.inverse_dynamics(whole, whole, whole), c.inverse_dynamics(*([whole * 1.0] * 3)))
    np.testing.assert_array_equal(q, np.linspace(-1.0, 1.0, 7))  # the inputs are not written
    for bad, shape in ((np.zeros(6), r"\(6,\)"), (np.zeros((2, 7)), r"\(2, 7\)"), (1.0, r"\(\)")):
        with pytest.raises(ValueError, match=rf"^need 7 values, got shape {shape}$"):
            c.inverse_dynamics(bad, q, q)
    # what the kernels get: the array itself when it already is what they take, else a float64 copy
    assert rigid_body._arg(q) is q
    for v in (whole, whole.astype(np.float32), ro, q.tolist()):
        arg = rigid_body._arg(v)
        assert arg is not v and arg.dtype == np.float64 and arg.flags.writeable and arg.flags.c_contiguous


def test_chain_parameters_of_integers_become_floats_and_misfits_are_named(model):
    c = rigid_body.chain_from_bullet(model._p, model._id, model._b.arm, (0.0, 0.0, GRAVITY))
    n = len(c.mass)
    good = dict(X_R=c.X_R, X_p=c.X_p, axis=c.axis, body_link=c.body_link, mass=c.mass, com=c.com, inertia=c.inertia,
                gravity=c.gravity)
    ints = rigid_body.ArmChain(**(good | {"mass": np.ones(n, dtype=int), "gravity": [0, 0, -10]}))
    assert ints.mass.dtype == np.float64 and ints.gravity.dtype == np.float64
    with pytest.raises(ValueError, match=rf"^ArmChain: mass must be \({n},\) finite values, got shape \({n}, 1\)$"):
        rigid_body.ArmChain(**(good | {"mass": c.mass[:, None]}))
    with pytest.raises(ValueError, match=r"^ArmChain: finger_com0 must be \(3,\) finite values, got shape \(2,\)$"):
        rigid_body.ArmChain(**good, finger_body=[0], finger_com0=[np.zeros(2)], finger_axis=[np.zeros(3)])
    with pytest.raises(ValueError, match=r"^ArmChain: finger_axis must be \(3,\) finite values, got non-finite"):
        rigid_body.ArmChain(**good, finger_body=[0], finger_com0=[np.zeros(3)], finger_axis=[[np.inf, 0, 0]])
    with pytest.raises(ValueError, match=r"^ArmChain: finger_body, finger_com0, finger_axis and finger_slot must "
                                         r"name the same bodies$"):
        rigid_body.ArmChain(**good, finger_body=[0], finger_com0=[np.zeros(3)], finger_axis=[np.zeros(3)],
                            finger_slot=[-1])
    with pytest.raises(ValueError, match=rf"^ArmChain: body_link must give each of the {n} bodies"):
        rigid_body.ArmChain(**(good | {"body_link": c.body_link.astype(float)}))
    # body 0 may be a finger; a finger body moves along its axis by its slot's position
    f = rigid_body.ArmChain(**good, finger_body=[0], finger_com0=[c.com[0]], finger_axis=[[0.0, 0.0, 1.0]],
                            finger_slot=[1])
    f.set_fingers([5.0, 0.25])
    np.testing.assert_array_equal(f.com[0], c.com[0] + [0.0, 0.0, 0.25])
    with pytest.raises(ValueError, match=r"^ArmChain: 2 finger positions needed, got 1$"):
        f.set_fingers([0.1])


def test_chain_from_bullet_puts_the_joints_back_and_names_the_finger_joints():
    """Reading the chain moves every joint (q = 0, each alone): afterwards each is where it was, at the
    velocity it had; the fingers' prismatic joints are named by their link index, in order."""
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        rng = np.random.default_rng(13)
        body = _random_arm(client, rng, extra=[(7, pybullet.JOINT_PRISMATIC)])  # a second finger on link 6
        movable = [j for j in range(client.getNumJoints(body))
                   if client.getJointInfo(body, j)[2] != pybullet.JOINT_FIXED]
        assert movable == [0, 1, 2, 3, 4, 5, 6, 8, 10]
        state = {j: (rng.uniform(-1, 1), rng.uniform(-2, 2)) for j in movable}
        for j, (x, v) in state.items():
            client.resetJointState(body, j, x, v)
        chain = rigid_body.chain_from_bullet(client, body, list(range(7)), (0.0, 0.0, -9.81))
        for j, (x, v) in state.items():
            assert client.getJointState(body, j)[:2] == (x, v), client.getJointInfo(body, j)[1]
        assert chain.finger_joints == [8, 10]
        # link 9 rides on finger joint 8, link 10 is finger joint 10's own: slots 0 and 1
        assert chain.finger_body == [8, 9, 10] and chain.finger_slot == [0, 0, 1]
    finally:
        client.disconnect()
    m = PandaModel()
    try:
        chain = rigid_body.chain_from_bullet(m._p, m._id, m._b.arm, (0.0, 0.0, GRAVITY))
        assert chain.finger_joints == list(m._b.fingers) and len(chain.finger_joints) == 2
    finally:
        m.close()


@pytest.mark.parametrize("mass_feedforward", [True, False])
def test_the_compiled_cycle_runs_where_there_is_a_chain_and_changes_nothing_where_not(monkeypatch, mass_feedforward):
    """_track_compiled applies the kernel's torque and advances the desired state when the model has a compiled
    chain; without one (no numba, FRANKA_PI_JIT=0, a payload), or for a sample the kernel declines, it returns
    False and leaves everything as it was.  With and without the mass feedforward (the plain impedance uses
    the joint gains K and D)."""
    h = FrankaSimHW(SimConfig(mass_feedforward=mass_feedforward))
    try:
        h.read(0.0, 1e-3)
        m = h.model
        chain = rigid_body.chain_from_bullet(m._p, m._id, m._b.arm, (0.0, 0.0, GRAVITY))
        chain.set_fingers(m._b.finger_q)
        q_n = h._q_d + 1e-4
        dq_n, ddq_n = np.full(7, 0.1), np.full(7, 0.02)
        state = (h._q_d, h._dq_d, h._ddq_d, h._tau_cmd_applied, h._g_q)
        before = [a.copy() for a in state]
        monkeypatch.setattr(FrankaSimHW, "_chain", property(lambda self: None))
        assert h._track_compiled(q_n, dq_n, ddq_n) is False
        monkeypatch.setattr(FrankaSimHW, "_chain", property(lambda self: chain))
        beyond = q_n.copy()
        beyond[3] = FCI_LIMITS.q_max[3] + 1e-3  # declined by the kernel: past the limit
        assert h._track_compiled(beyond, dq_n, ddq_n) is False
        for a, b in zip(state, before):
            np.testing.assert_array_equal(a, b)
        q, dq, q_d, dq_d = (a.copy() for a in (h._q, h._dq, h._q_d, h._dq_d))
        assert h._track_compiled(q_n, dq_n, ddq_n) is True
        np.testing.assert_array_equal(h._q_d, q_n)
        np.testing.assert_array_equal(h._dq_d, dq_n)
        np.testing.assert_array_equal(h._ddq_d, ddq_n)
        tau = np.zeros(7)
        assert franka_sim_hw.track_joint(q, dq, q_d, dq_d, q_n, dq_n, ddq_n, h._feedforward, h._K, h._D, h._K_acc,
                                         h._D_acc, h._track_consts, chain.X_R, chain.X_p, chain.axis, chain.body_link,
                                         chain.mass, chain.com, chain.inertia, chain.gravity, np.zeros(7), tau)
        np.testing.assert_array_equal(h._tau_cmd_applied, tau)
        assert np.abs(tau).max() > 1.0  # the arm's gravity: a torque, not the zeros it started from
        # tau_J_d: the applied torque without the gravity at the configuration it was computed for
        np.testing.assert_allclose(h.robot_state.tau_J_d, tau - h.model.gravity(q), rtol=0, atol=1e-9)
    finally:
        h.close()


def test_the_compiled_sample_commits_read_only_state(monkeypatch):
    """The committed q_d, dq_d, ddq_d are handed out (robot_state, the tracking): nobody may write them.
    (With FRANKA_PI_JIT=0 the kernel runs as Python through the same call.)"""
    from franka_robot_controller_pi.hardware.fci import CommandProcessor

    monkeypatch.setattr(compiled, "ENABLED", True)
    proc = CommandProcessor(FCI_LIMITS)
    proc.reset(np.array(START_POSE))
    for out in (proc.process_position(np.array(START_POSE) + 1e-6), proc.process_velocity(np.zeros(7))):
        assert proc.last_violations == []
        for a in out:
            assert not a.flags.writeable
            with pytest.raises(ValueError):
                a[0] = 1.0
