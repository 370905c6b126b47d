"""Forward kinematics against PyBullet, Jacobians against finite differences, IK round trips.

PyBullet runs in DIRECT mode (no GUI, no ROS).  Configurations are drawn uniformly within the
FCI limits with fixed numpy seeds, so every run sees the same poses.
"""

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from franka_robot_controller_pi.panda import kinematics as K
from franka_robot_controller_pi.panda.limits import FCI_LIMITS, START_POSE

LO, HI = FCI_LIMITS.q_min, FCI_LIMITS.q_max


def random_configs(n, seed, lo=LO, hi=HI):
    rng = np.random.default_rng(seed)
    return [rng.uniform(lo, hi) for _ in range(n)]


def exp_so3(v):
    v = np.asarray(v, dtype=float)
    th = np.linalg.norm(v)
    if th < 1e-15:
        return np.eye(3)
    a = v / th
    S = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(th) * S + (1 - math.cos(th)) * S @ S


def pose_errors(T, Tref):
    return np.linalg.norm(T[:3, 3] - Tref[:3, 3]), K.rotation_angle(T[:3, :3] @ Tref[:3, :3].T)


# --------------------------------------------------------------------------- FK vs PyBullet


@pytest.fixture(scope="module")
def bullet():
    pybullet = pytest.importorskip("pybullet")
    pybullet_data = pytest.importorskip("pybullet_data")
    from pybullet_utils.bullet_client import BulletClient

    bc = BulletClient(connection_mode=pybullet.DIRECT)
    bc.setAdditionalSearchPath(pybullet_data.getDataPath())
    robot = bc.loadURDF("franka_panda/panda.urdf", useFixedBase=True)
    links = {bc.getJointInfo(robot, j)[12].decode(): j for j in range(bc.getNumJoints(robot))}
    yield bc, robot, links
    bc.disconnect()


def test_fk_matches_pybullet_links(bullet):
    bc, robot, links = bullet
    compared = [name for name in K.FRAMES if name in links]
    # every URDF frame we model, including the flange, hand and pybullet's grasp target
    assert set(compared) == {f"panda_link{i}" for i in range(1, 9)} | {"panda_hand", "panda_grasptarget"}
    # getBasePositionAndOrientation gives the base's inertial frame: take its local offset off
    base_p, base_q = bc.getBasePositionAndOrientation(robot)
    inertial_p, inertial_q = bc.getDynamicsInfo(robot, -1)[3:5]
    link0_p, link0_q = bc.multiplyTransforms(base_p, base_q, *bc.invertTransform(inertial_p, inertial_q))
    assert np.allclose(link0_p, 0.0, atol=1e-12) and np.allclose(link0_q, (0, 0, 0, 1), atol=1e-12)
    max_p = max_r = 0.0
    for q in random_configs(200, seed=1):
        for i in range(7):
            bc.resetJointState(robot, i, q[i])
        poses = K.PANDA.poses(q)
        assert np.array_equal(poses["panda_link0"], np.eye(4))
        for name in compared:
            state = bc.getLinkState(robot, links[name], computeForwardKinematics=True)
            # index 4, 5: the link's URDF frame (0, 1 would be the inertial frame)
            T_pb = K.transform(np.array(bc.getMatrixFromQuaternion(state[5])).reshape(3, 3), state[4])
            ep, er = pose_errors(poses[name], T_pb)
            max_p, max_r = max(max_p, ep), max(max_r, er)
    assert max_p <= 1e-6, max_p
    assert max_r <= 1e-6, max_r


def test_fk_known_values_at_zero():
    P = K.PANDA.poses(np.zeros(7))
    # zero configuration: arm straight up, flange pointing down, 0.088 m forward
    assert np.allclose(P["panda_link8"][:3, 3], [0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107], atol=1e-12)
    assert np.allclose(P["panda_link8"][:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    assert np.allclose(P["panda_hand"][:3, 3], P["panda_link8"][:3, 3], atol=1e-12)
    assert np.allclose(P["panda_hand"][:3, :3], P["panda_link8"][:3, :3] @ K.rot_z(-math.pi / 4), atol=1e-12)
    assert np.allclose(P["panda_EE"][:3, 3], [0.088, 0.0, 0.926 - 0.1034], atol=1e-12)
    assert np.allclose(P["panda_hand_tcp"], P["panda_EE"], atol=1e-12)
    assert np.allclose(P["panda_grasptarget"][:3, 3], [0.088, 0.0, 0.926 - 0.105], atol=1e-12)


def test_start_pose_ee():
    T = K.pose("panda_EE", START_POSE)
    # the familiar Panda "ready" pose: about 0.307 m in front of the base, 0.487 m high, pointing down
    assert np.allclose(T[:3, 3], [0.3069, 0.0, 0.4869], atol=1e-3)
    assert np.allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)


def test_frame_names_and_aliases():
    q = START_POSE
    for i in range(1, 8):
        assert np.array_equal(K.pose(f"joint{i}", q), K.pose(f"panda_link{i}", q))
    assert np.array_equal(K.pose("flange", q), K.pose("panda_link8", q))
    assert np.array_equal(K.pose("end_effector", q), K.pose("panda_EE", q))
    with pytest.raises(ValueError, match="frame"):
        K.pose("panda_link9", q)
    with pytest.raises(ValueError, match="q"):
        K.pose("panda_hand", [0.0] * 6)
    with pytest.raises(ValueError, match="NaN"):
        K.pose("panda_hand", [math.nan] * 7)


def test_custom_f_t_ee():
    f_t_ee = K.transform(K.rot_z(0.3), (0.01, 0.02, 0.2))
    kin = K.PandaKinematics(f_t_ee=f_t_ee)
    q = START_POSE
    assert np.allclose(kin.pose("panda_EE", q), kin.pose("panda_link8", q) @ f_t_ee, atol=1e-12)
    assert np.allclose(kin.pose("panda_hand_tcp", q), K.pose("panda_hand_tcp", q))
    with pytest.raises(ValueError):
        K.PandaKinematics(f_t_ee=np.eye(3))


# --------------------------------------------------------------------------- Jacobians

JAC_FRAMES = ["panda_link3", "panda_link5", "panda_link7", "panda_link8", "panda_hand", "panda_EE"]


@pytest.mark.parametrize("frame", JAC_FRAMES)
def test_zero_jacobian_matches_finite_differences(frame):
    h = 1e-6
    for q in random_configs(30, seed=2):
        J = K.zero_jacobian(frame, q)
        J_fd = np.empty((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Tp, Tm = K.pose(frame, q + dq), K.pose(frame, q - dq)
            J_fd[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            J_fd[3:, i] = K.rotation_log(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)  # base-frame omega
        assert np.allclose(J, J_fd, atol=1e-7), np.abs(J - J_fd).max()


def test_jacobian_columns_of_distal_joints_are_zero():
    J = K.zero_jacobian("panda_link4", START_POSE)
    assert np.all(J[:, 4:] == 0.0)
    assert np.all(K.zero_jacobian("panda_link0", START_POSE) == 0.0)


@pytest.mark.parametrize("frame", ["panda_link8", "panda_hand", "panda_EE"])
def test_body_jacobian_matches_finite_differences(frame):
    h = 1e-6
    for q in random_configs(20, seed=3):
        T = K.pose(frame, q)
        Jb = K.body_jacobian(frame, q)
        Jb_fd = np.empty((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Tp, Tm = K.pose(frame, q + dq), K.pose(frame, q - dq)
            Jb_fd[:3, i] = T[:3, :3].T @ (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            Jb_fd[3:, i] = K.rotation_log(Tm[:3, :3].T @ Tp[:3, :3]) / (2 * h)  # body omega
        assert np.allclose(Jb, Jb_fd, atol=1e-7)
        T2, J0 = K.PANDA.pose_and_jacobian(frame, q)
        assert np.allclose(T2, T) and np.allclose(J0, K.zero_jacobian(frame, q))


def test_model_handle_protocol():
    # PandaKinematics provides the kinematic part of hardware_interface.RobotModel
    from franka_robot_controller_pi.hardware.hardware_interface import RobotModel

    for method in ("pose", "zero_jacobian", "body_jacobian"):
        assert callable(getattr(K.PANDA, method)) and hasattr(RobotModel, method)
    assert np.allclose(
        RobotModel.body_jacobian(K.PANDA, "panda_EE", START_POSE), K.body_jacobian("panda_EE", START_POSE)
    )


# --------------------------------------------------------------------------- rotations


@settings(max_examples=300, deadline=None)
@given(
    axis=st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(lambda a: np.linalg.norm(a) > 1e-3),
    angle=st.one_of(
        st.floats(0.0, math.pi),
        st.sampled_from([0.0, 1e-12, 1e-7, 1e-5, math.pi - 1e-3, math.pi - 1e-6, math.pi]),
    ),
)
def test_rotation_log_inverts_exp(axis, angle):
    a = np.array(axis) / np.linalg.norm(axis)
    v = K.rotation_log(exp_so3(angle * a))
    if angle > math.pi - 1e-5:  # the sign of the axis is ambiguous at pi
        assert min(np.linalg.norm(v - angle * a), np.linalg.norm(v + angle * a)) < 1e-6
    else:
        assert np.linalg.norm(v - angle * a) < 1e-9


@settings(max_examples=200, deadline=None)
@given(st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(lambda x: np.linalg.norm(x) > 1e-2))
def test_quaternion_round_trip(quat):
    quat = np.array(quat) / np.linalg.norm(quat)
    R = K.quaternion_to_matrix(*quat)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0
    q2 = K.matrix_to_quaternion(R)
    assert np.allclose(q2, quat if quat[3] >= 0 else -quat, atol=1e-9) or abs(quat[3]) < 1e-9


# --------------------------------------------------------------------------- IK


def _check_solution(r, target, frame="panda_hand", lo=LO, hi=HI):
    if not r.success:
        return False
    ep, er = pose_errors(K.pose(frame, r.q), target)
    assert abs(ep - r.position_error) < 1e-9 and abs(er - r.orientation_error) < 1e-9
    assert np.all(r.q >= lo) and np.all(r.q <= hi)
    return ep <= 1e-4 and er <= math.radians(0.1)


def test_ik_round_trip_from_perturbed_seed():
    """1000 random configurations; seed = truth + uniform noise of +-0.2 rad per joint, clipped."""
    rng = np.random.default_rng(4)
    ok, times = 0, []
    for q in random_configs(1000, seed=5):
        target = K.pose("panda_hand", q)
        seed = np.clip(q + rng.uniform(-0.2, 0.2, 7), LO, HI)
        t = time.perf_counter()
        r = K.solve_ik(target, seed, timeout=None)
        times.append(time.perf_counter() - t)
        ok += _check_solution(r, target)
    assert ok >= 995, ok
    assert np.median(times) <= 2e-3, np.median(times)


def test_ik_round_trip_from_start_pose():
    """1000 random configurations; seed = the start pose (0,-45,0,-135,0,90,45 deg): needs restarts."""
    ok = 0
    for q in random_configs(1000, seed=6):
        target = K.pose("panda_hand", q)
        r = K.solve_ik(target, START_POSE, timeout=None)
        ok += _check_solution(r, target)
    assert ok >= 995, ok


@pytest.mark.parametrize("frame", ["panda_link8", "panda_EE", "panda_hand_tcp", "panda_grasptarget"])
def test_ik_other_frames(frame):
    rng = np.random.default_rng(7)
    ok = 0
    for q in random_configs(100, seed=8):
        target = K.pose(frame, q)
        r = K.solve_ik(target, np.clip(q + rng.uniform(-0.3, 0.3, 7), LO, HI), frame=frame, timeout=None)
        ok += _check_solution(r, target, frame)
    assert ok >= 99


def test_ik_respects_margin():
    margin = 0.1
    lo, hi = LO + margin, HI - margin
    ok = 0
    for q in random_configs(200, seed=9, lo=lo, hi=hi):
        target = K.pose("panda_hand", q)
        r = K.solve_ik(target, START_POSE, timeout=None, avoid_limits_margin=margin)
        ok += _check_solution(r, target, lo=lo, hi=hi)
    assert ok >= 199


def test_ik_seed_outside_limits_is_clamped():
    q = START_POSE.copy()
    target = K.pose("panda_hand", q)
    seed = q.copy()
    seed[3] = 0.3  # joint 4 above its -0.0698 limit
    r = K.solve_ik(target, seed, timeout=None)
    assert _check_solution(r, target)


def test_ik_target_at_seed_returns_seed():
    r = K.solve_ik(K.pose("panda_hand", START_POSE), START_POSE, timeout=None)
    assert r.success and r.code == K.IKCode.SUCCESS and r.iterations == 0
    assert np.array_equal(r.q, START_POSE)


def test_ik_is_deterministic_given_random_seed():
    # a seed far from the solution so that random restarts are needed
    for q in random_configs(30, seed=10):
        target = K.pose("panda_hand", q)
        a = K.solve_ik(target, START_POSE, timeout=None, random_seed=3)
        b = K.solve_ik(target, START_POSE, timeout=None, random_seed=3)
        assert a.code == b.code and a.attempts == b.attempts and np.array_equal(a.q, b.q)


def test_ik_returns_the_solution_nearest_the_seed():
    # targets far from uniformly drawn seeds; keep the cases where the descent from the seed fails
    checked = 0
    seeds = random_configs(40, seed=12)
    for q, seed in zip(random_configs(40, seed=13), seeds):
        target = K.pose("panda_hand", q)
        r = K.solve_ik(target, seed, timeout=None, max_solutions=4)
        assert r.success
        if r.attempts == 1:
            assert len(r.solutions) == 1  # reached from the seed: returned at once
            continue
        checked += 1
        assert len(r.solutions) == 4
        dists = [np.linalg.norm(s - seed) for s in r.solutions]
        assert np.linalg.norm(r.q - seed) == pytest.approx(min(dists))
    assert checked >= 3


def test_ik_unreachable_is_no_solution():
    target = np.eye(4)
    target[:3, 3] = (2.0, 0.0, 0.5)
    r = K.solve_ik(target, START_POSE, timeout=1.0)
    assert r.attempts == 0 and r.iterations == 0  # decided by the reach check, not by the budget
    assert not r.success and r.code == K.IKCode.NO_SOLUTION and "reach" in r.message


def test_ik_restarts_exhausted_is_no_solution():
    # within the reach bound but not reachable inside the joint limits (inside the robot's base)
    target = np.eye(4)
    target[:3, 3] = (0.0, 0.0, 0.25)
    r = K.solve_ik(target, START_POSE, timeout=None, max_restarts=5)
    assert not r.success and r.code == K.IKCode.NO_SOLUTION
    assert r.attempts == 6 and np.all(r.q >= LO) and np.all(r.q <= HI)


def test_ik_zero_budget_times_out():
    q = random_configs(1, seed=11)[0]
    r = K.solve_ik(K.pose("panda_hand", q), START_POSE, timeout=0.0)
    assert not r.success and r.code == K.IKCode.TIMED_OUT and r.iterations == 0


def test_ik_budget_is_honoured(monkeypatch):
    # never converges: a million restarts would take minutes; the budget of 20 ms ends it. The clock is
    # a fake advancing 1 ms per reading (no wall clock): the search reads it once per attempt and
    # once per iteration, so it ends within the 20 readings of the budget.
    clock = {"now": 0.0}

    def perf_counter():
        clock["now"] += 1e-3
        return clock["now"]

    monkeypatch.setattr(K.time, "perf_counter", perf_counter)
    target = np.eye(4)
    target[:3, 3] = (0.0, 0.0, 0.25)
    r = K.solve_ik(target, START_POSE, timeout=0.02, max_restarts=10**6)
    assert r.code == K.IKCode.TIMED_OUT and 1 <= r.attempts <= 20 and r.iterations < 20


def _bad(target=None, **kw):
    args = dict(seed=START_POSE)
    args.update(kw)
    return K.solve_ik(K.pose("panda_hand", START_POSE) if target is None else target, **args)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(seed=[0.0] * 6), "seed"),
        (dict(seed=[math.nan] * 7), "seed"),
        (dict(timeout=-1.0), "timeout"),
        (dict(timeout=math.nan), "timeout"),
        (dict(avoid_limits_margin=-0.1), "avoid_limits_margin"),
        (dict(avoid_limits_margin=2.0), "avoid_limits_margin"),
        (dict(avoid_limits_margin=math.inf), "avoid_limits_margin"),
        (dict(frame="panda_leftfinger"), "frame"),
        (dict(position_tolerance=0.0), "position_tolerance"),
    ],
)
def test_ik_invalid_arguments_raise(kwargs, field):
    with pytest.raises(ValueError, match=field):
        _bad(**kwargs)


def test_ik_invalid_target_raises():
    T = K.pose("panda_hand", START_POSE)
    for bad in (math.nan, math.inf):
        Tb = T.copy()
        Tb[0, 3] = bad
        with pytest.raises(ValueError, match="target"):
            _bad(Tb)
    Tb = T.copy()
    Tb[:3, :3] *= 1.1
    with pytest.raises(ValueError, match="target"):
        _bad(Tb)
    Tb = T.copy()
    Tb[:3, 0] *= -1.0  # reflection
    with pytest.raises(ValueError, match="target"):
        _bad(Tb)
    with pytest.raises(ValueError, match="target"):
        _bad(np.eye(3))


# --------------------------------------------------------------------------- reach pre-check

SHOULDER = np.array([0.0, 0.0, 0.333])  # joint 2's origin: fixed whatever q


def _farthest(frame, seed=0, samples=1500, pose=K.pose):
    """The configuration putting ``frame`` farthest from the shoulder: random search, then
    coordinate ascent inside the limits (``pose``: of the default model, or another's)."""
    rng = np.random.default_rng(seed)

    def dist(q):
        return float(np.linalg.norm(pose(frame, q)[:3, 3] - SHOULDER))

    q = max((rng.uniform(LO, HI) for _ in range(samples)), key=dist)
    d, step = dist(q), 0.2
    while step > 1e-4:
        improved = False
        for j in range(7):
            for s in (step, -step):
                c = q.copy()
                c[j] = np.clip(c[j] + s, LO[j], HI[j])
                dc = dist(c)
                if dc > d + 1e-12:
                    q, d, improved = c, dc, True
        if not improved:
            step /= 2
    return q, d


REACH_FRAMES = ["panda_link4", "panda_link5", "panda_link7", "panda_link8", "panda_hand", "panda_hand_tcp",
                "panda_EE", "panda_grasptarget"]


@pytest.mark.parametrize("frame", REACH_FRAMES)
def test_reach_bound_is_sound_and_tight(frame):
    """The pre-check's bound is never below a reachable distance, and at most 1 mm above the
    farthest one found: so a target a few mm beyond it is refused at once, and the farthest
    reachable target is still tried (and solved)."""
    kin = K.PandaKinematics()  # built here, not at import (so the bound's computation is what is tested)
    bound = kin._reach[kin.frame_index(frame)]
    q_far, d_far = _farthest(frame)
    assert d_far <= bound + 1e-9
    assert d_far >= bound - 1e-3
    for q in random_configs(300, seed=5):
        assert np.linalg.norm(K.pose(frame, q)[:3, 3] - SHOULDER) <= bound + 1e-9
    r = kin.solve_ik(K.pose(frame, q_far), q_far, frame=frame, timeout=None)
    assert r.success and r.attempts >= 1


@pytest.mark.parametrize("frame", REACH_FRAMES)
@pytest.mark.parametrize("beyond", [0.005, 0.02, 0.05])
def test_target_just_beyond_the_reach_is_no_solution_at_once(frame, beyond):
    """5 mm to 5 cm beyond the reach: NO_SOLUTION from the pre-check, no attempt made (not
    TIMED_OUT after the budget, not NO_SOLUTION after every restart)."""
    kin = K.PandaKinematics()
    bound = kin._reach[kin.frame_index(frame)]
    q_far, d_far = _farthest(frame, samples=300)
    T = K.pose(frame, q_far)
    u = (T[:3, 3] - SHOULDER) / d_far
    T[:3, 3] = SHOULDER + u * (bound + beyond)
    r = kin.solve_ik(T, START_POSE, frame=frame, timeout=1.0)
    assert not r.success and r.code == K.IKCode.NO_SOLUTION
    assert r.attempts == 0 and r.iterations == 0
    assert "reach" in r.message and f"{bound:.3f} m reach of {frame}" in r.message
    assert np.array_equal(r.q, START_POSE)
    # the errors reported are those of the seed's pose
    T_seed = K.pose(frame, START_POSE)
    assert r.position_error == pytest.approx(np.linalg.norm(T_seed[:3, 3] - T[:3, 3]), rel=1e-12)
    assert r.orientation_error == pytest.approx(K.rotation_angle(T[:3, :3] @ T_seed[:3, :3].T), abs=1e-12)


# --------------------------------------------------------------------------- rotation helpers

ROT_CASES = [(axis, angle) for axis in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, -2, 0.5], [-0.3, 0.2, -1.0])
             for angle in (0.0, 1e-7, 3e-6, 0.4, 2.0, math.pi - 2e-3, math.pi - 1e-4, math.pi)]


@pytest.mark.parametrize("axis, angle", ROT_CASES)
def test_rotation_log_inverts_exp_everywhere(axis, angle):
    a = np.array(axis, dtype=float) / np.linalg.norm(axis)
    R = exp_so3(a * angle)
    w = K.rotation_log(R)
    assert K.rotation_angle(R) == pytest.approx(angle, abs=1e-9)
    if angle == 0.0:
        assert np.all(w == 0.0)
    elif angle < math.pi:
        np.testing.assert_allclose(w, a * angle, atol=1e-9)
    else:  # at pi the axis is defined up to its sign
        assert min(np.linalg.norm(w - a * angle), np.linalg.norm(w + a * angle)) < 1e-6


@pytest.mark.parametrize("axis, angle", ROT_CASES)
def test_quaternion_round_trip_and_sign(axis, angle):
    a = np.array(axis, dtype=float) / np.linalg.norm(axis)
    R = exp_so3(a * angle)
    q = K.matrix_to_quaternion(R)
    assert np.linalg.norm(q) == pytest.approx(1.0) and q[3] >= 0.0
    if angle < math.pi:  # (at pi, q and -q are the same rotation with w = 0)
        np.testing.assert_allclose(q, np.r_[a * math.sin(angle / 2), math.cos(angle / 2)], atol=1e-9)
    np.testing.assert_allclose(K.quaternion_to_matrix(*q), R, atol=1e-12)


def test_quaternion_and_pose_known_values():
    s = math.sqrt(0.5)
    np.testing.assert_allclose(K.quaternion_to_matrix(0.0, 0.0, s, s), K.rot_z(math.pi / 2), atol=1e-15)
    np.testing.assert_allclose(K.quaternion_to_matrix(s, 0.0, 0.0, s), K.rot_x(math.pi / 2), atol=1e-15)
    np.testing.assert_allclose(K.quaternion_to_matrix(0.0, s, 0.0, s), exp_so3([0, math.pi / 2, 0]), atol=1e-15)
    T = K.pose_from_position_quaternion([0.1, -0.2, 0.3], [0, 0, s, s])
    np.testing.assert_allclose(T[:3, :3], K.rot_z(math.pi / 2), atol=1e-15)
    assert T[:3, 3].tolist() == [0.1, -0.2, 0.3] and T[3].tolist() == [0, 0, 0, 1]
    # each branch of Shepperd's method: trace > 0, then R00, R11, R22 the largest
    for R in (np.eye(3), K.rot_x(math.pi), exp_so3([0, math.pi, 0]), K.rot_z(math.pi),
              exp_so3(np.array([0.2, 0.1, 3.0]))):
        q = K.matrix_to_quaternion(R)
        np.testing.assert_allclose(K.quaternion_to_matrix(*q), R, atol=1e-12)
        assert q[3] >= 0.0
    assert K.matrix_to_quaternion(np.eye(4)).tolist() == [0.0, 0.0, 0.0, 1.0]  # a 4x4 is read as its rotation


def test_a_fresh_default_model_is_the_module_model():
    """The module's PANDA is built at import; a model built now with the defaults is the same
    (the default F_T_EE is the Franka Hand's TCP: -45 deg about z, 0.1034 m along z)."""
    fresh = K.PandaKinematics()
    np.testing.assert_allclose(fresh.f_t_ee, K.transform(K.rot_z(-math.pi / 4), (0.0, 0.0, 0.1034)), atol=1e-15)
    assert fresh.limits is FCI_LIMITS
    for q in random_configs(5, seed=21):
        for frame in K.FRAMES:
            np.testing.assert_array_equal(fresh.pose(frame, q), K.PANDA.pose(frame, q))
    assert fresh._reach == K.PANDA._reach
    custom = K.PandaKinematics(f_t_ee=np.eye(4, dtype=int).tolist())  # a nested list of ints: stored as floats
    assert custom.f_t_ee.dtype == float
    np.testing.assert_allclose(custom.pose("panda_EE", START_POSE), custom.pose("panda_link8", START_POSE))


@pytest.mark.parametrize("f_t_ee", [np.eye(3), np.eye(4)[:3], np.full((4, 4), np.nan), np.diag([1, 1, 1, np.inf])])
def test_bad_f_t_ee_is_refused(f_t_ee):
    with pytest.raises(ValueError, match=r"^f_t_ee must be a finite 4x4 transform$"):
        K.PandaKinematics(f_t_ee=f_t_ee)


def test_reach_bound_of_a_tool_offset_sideways_is_sound_and_tight():
    """An end effector offset sideways from the flange axis (x 6 cm, y 3 cm, z 10 cm): the offset
    turns with joint 7 into line with the wrist's 0.088 m, so the bound adds its full length."""
    kin = K.PandaKinematics(f_t_ee=K.transform(None, (0.06, 0.03, 0.1)))
    bound = kin._reach[kin.frame_index("panda_EE")]
    _q_far, d_far = _farthest("panda_EE", samples=600, pose=kin.pose)
    assert d_far <= bound + 1e-9
    assert d_far >= bound - 1e-3


def test_bounded_step_keeps_every_joint_inside_its_bounds():
    """The damped step fixes each joint that would leave [lo, hi] at its bound and solves the
    rest of the system for the free joints."""
    rng = np.random.default_rng(3)
    J = rng.normal(size=(6, 7))
    H = J.T @ J
    A = H + 0.1 * np.eye(7)
    g = rng.normal(size=7) * 0.3
    q = np.linspace(-0.2, 0.2, 7)
    lo, hi = np.full(7, -0.5), np.full(7, 0.5)
    free_step = np.linalg.solve(A, g)
    assert np.any(q + free_step < lo) and np.any(q + free_step > hi)  # the plain step leaves on both sides
    dq = K.PandaKinematics._bounded_step(A, g, H, q, lo, hi)
    assert np.all(q + dq >= lo - 1e-12) and np.all(q + dq <= hi + 1e-12)
    fixed = np.isclose(q + dq, lo, atol=1e-12) | np.isclose(q + dq, hi, atol=1e-12)
    free = ~fixed
    assert fixed.any() and free.any()
    np.testing.assert_allclose(A[np.ix_(free, free)] @ dq[free], g[free] - H[np.ix_(free, fixed)] @ dq[fixed],
                               atol=1e-9)
    inside = K.PandaKinematics._bounded_step(A, g, H, q, np.full(7, -1e3), np.full(7, 1e3))
    np.testing.assert_allclose(inside, free_step, atol=1e-12)  # nothing near a bound: the plain step


def _inside_the_base():
    target = np.eye(4)
    target[:3, 3] = (0.0, 0.0, 0.25)  # within the reach bound, not reachable inside the limits
    return target


def test_ik_counts_every_iteration_up_to_max_iterations():
    r = K.solve_ik(_inside_the_base(), START_POSE, timeout=None, max_restarts=0, max_iterations=3)
    assert not r.success and r.code == K.IKCode.NO_SOLUTION
    assert r.attempts == 1 and r.iterations == 3 and "1 attempt(s), 3 iterations" in r.message


def _record_starts(monkeypatch, **kwargs):
    """solve_ik with a descent that always fails at once: the start of each attempt and the
    iteration limit it was given, as recorded."""
    starts, limits = [], []

    def failing(self, idx, Tt, q0, lo, hi, w, deadline, max_iter, tol_p, tol_r):
        starts.append(np.array(q0))
        limits.append(max_iter)
        return False, np.array(q0), 1.0, 1.0, 1.0, 1, False

    monkeypatch.setattr(K.PandaKinematics, "_lm", failing)
    target = K.pose("panda_hand", START_POSE)
    r = K.solve_ik(target, kwargs.pop("seed", START_POSE), timeout=None, **kwargs)
    assert r.code == K.IKCode.NO_SOLUTION and r.attempts == len(starts)
    return np.array(starts), limits


def test_ik_gives_each_attempt_60_iterations_by_default(monkeypatch):
    _, limits = _record_starts(monkeypatch, max_restarts=3)
    assert limits == [60] * 4
    _, limits = _record_starts(monkeypatch, max_restarts=1, max_iterations=7)
    assert limits == [7, 7]


def test_ik_restarts_alternate_near_the_seed_and_uniformly_in_the_limits(monkeypatch):
    # 801 attempts: the seed, then 400 near it (attempts 2, 4, ...) and 400 uniform (3, 5, ...)
    seed = np.array(START_POSE)
    starts, _ = _record_starts(monkeypatch, max_restarts=800, random_seed=5)
    np.testing.assert_array_equal(starts[0], seed)
    near, uniform = starts[1::2] - seed, starts[2::2]
    lo, hi = np.asarray(FCI_LIMITS.q_min), np.asarray(FCI_LIMITS.q_max)
    room = np.minimum(seed - lo, hi - seed)  # joints with 1.5 rad on both sides: unclipped mostly
    wide = room > 1.5
    assert wide.sum() >= 3
    np.testing.assert_allclose(near.mean(axis=0)[wide], 0.0, atol=0.1)
    np.testing.assert_allclose(near.std(axis=0)[wide], 0.6, rtol=0.12)
    assert np.all(np.abs(uniform.mean(axis=0) - (lo + hi) / 2) < 0.05 * (hi - lo))
    np.testing.assert_allclose(uniform.std(axis=0), (hi - lo) / math.sqrt(12.0), rtol=0.12)
    # the uniform draws fill the whole range of every joint, from near lo to near hi
    assert np.all(uniform.min(axis=0) < lo + 0.05 * (hi - lo)) and np.all(uniform.max(axis=0) > hi - 0.05 * (hi - lo))
    assert np.all(starts >= lo) and np.all(starts <= hi)


def test_ik_restarts_near_a_seed_at_a_limit_stay_inside_the_limits(monkeypatch):
    lo, hi = np.asarray(FCI_LIMITS.q_min), np.asarray(FCI_LIMITS.q_max)
    for seed in (lo + 1e-3, hi - 1e-3):
        starts, _ = _record_starts(monkeypatch, seed=seed, max_restarts=40, random_seed=1)
        near = starts[1::2]
        assert np.all(near >= lo) and np.all(near <= hi)
        # half the normal steps would leave: they are clamped onto the limit itself
        on_limit = np.isclose(near, lo) | np.isclose(near, hi)
        assert on_limit.mean() > 0.3


class _Clock:
    """perf_counter advancing by exactly 1 s per reading: the budget is met at a known reading."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        value = self.now
        self.now += 1.0
        return value


def test_ik_budget_reached_inside_a_descent_is_timed_out(monkeypatch):
    """Deterministic clock (no wall clock): the readings are t0 = 0, the check before the first
    attempt 1, then one before each iteration 2, 3, 4, 5: the budget of 5 s is used up at the
    reading 5 (>=), after 3 iterations, inside the first descent."""
    monkeypatch.setattr(K.time, "perf_counter", _Clock())
    r = K.solve_ik(_inside_the_base(), START_POSE, timeout=5.0, max_restarts=10, max_iterations=50)
    assert not r.success and r.code == K.IKCode.TIMED_OUT
    assert r.attempts == 1 and r.iterations == 3 and "within the 5 s budget" in r.message


def test_the_jacobian_of_link1_is_joint1_turning_about_z():
    q = random_configs(1, seed=2)[0]
    J = K.zero_jacobian("panda_link1", q)
    expected = np.zeros((6, 7))
    expected[5, 0] = 1.0  # its origin is on joint 1's axis: no linear part
    np.testing.assert_allclose(J, expected, atol=1e-12)
    assert not K.zero_jacobian("panda_link0", q).any()


# -- the descent's rules (module docstring): damping, active set, when an attempt ends ------------

W_ORIENTATION = 0.5  # solve_ik's default orientation_weight


def _weighted_error(target, q):
    """E = 1/2 e^T W e of the hand at q, W = diag(1, 1, 1, w^2, w^2, w^2)."""
    T = K.pose("panda_hand", q)
    e = np.r_[target[:3, 3] - T[:3, 3], K.rotation_log(target[:3, :3] @ T[:3, :3].T)]
    return 0.5 * float(e[:3] @ e[:3] + W_ORIENTATION**2 * e[3:] @ e[3:]), e


def _first_step(target, seed):
    """The documented first iteration: (J^T W J + (E + 1e-6) I) dq = J^T W e; joints that would leave
    their limits are fixed on them and the others solved again (again for those the new step takes out,
    up to three rounds). Returns q after the step and the joints fixed in each round."""
    E, e = _weighted_error(target, seed)
    W = np.r_[1.0, 1.0, 1.0, [W_ORIENTATION**2] * 3]
    J = K.zero_jacobian("panda_hand", seed)
    H = J.T @ (W[:, None] * J)
    g = J.T @ (W * e)
    A = H + (E + 1e-6) * np.eye(7)
    dq = np.linalg.solve(A, g)
    target_q = seed + dq
    out = (target_q < LO) | (target_q > HI)
    fixed = np.zeros(7, dtype=bool)
    rounds = []
    for _ in range(3):
        if not out.any():
            break
        rounds.append(int(out.sum()))
        fixed |= out
        free = ~fixed
        dq = np.where(target_q < LO, LO - seed, np.where(target_q > HI, HI - seed, dq))
        dq[free] = np.linalg.solve(A[np.ix_(free, free)], g[free] - H[np.ix_(free, fixed)] @ dq[fixed])
        target_q = seed + dq
        out = ((target_q < LO) | (target_q > HI)) & free
    assert not out.any()  # three rounds are enough for these cases
    return np.clip(seed + dq, LO, HI), rounds


_DELTA = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])
_J4_NEAR_ITS_MAX = np.r_[START_POSE[:3], HI[3] - 0.01, START_POSE[4:]]
FIRST_STEPS = {
    # name: (seed, configuration of the target, joints fixed in each round of the first step)
    "near, E ~ 1e-6": (START_POSE, START_POSE + 0.002 * _DELTA, []),
    "0.2 rad away": (START_POSE, START_POSE + 0.2 * _DELTA, []),
    "joint 4 held on q_max": (_J4_NEAR_ITS_MAX, _J4_NEAR_ITS_MAX + 0.05 * _DELTA, [1]),
    # joints 0.02 rad inside their limits: a held joint takes another one out, held in a second round
    "held, then one more": ([2.6347, -1.7428, -1.103, -3.0518, 2.8773, 0.0025, -0.1838],
                            [2.2301, -1.9025, -0.7988, -2.721, 3.1973, 0.0154, -0.2474], None),
    "held, then more": ([2.8773, -1.7428, -1.8216, -3.0518, -1.6169, 1.4681, -2.8773],
                        [3.1973, -1.6444, -1.6116, -3.2841, -1.4456, 1.2163, -2.9249], None),
}


@pytest.mark.parametrize("case", list(FIRST_STEPS))
def test_the_first_iteration_is_the_damped_gauss_newton_step(case):
    """From the seed, one iteration is the Levenberg-Marquardt step damped by lambda = E + 1e-6 on the
    weighted error (near the target, E ~ 1e-6: the 1e-6 floor counts as much as E), with joints that
    would leave their limits fixed on their bounds and the step solved again for the others."""
    seed, q_target, fixed = FIRST_STEPS[case]
    seed = np.array(seed, dtype=float)
    target = K.pose("panda_hand", np.array(q_target, dtype=float))
    expected, rounds = _first_step(target, seed)
    if fixed is None:
        assert len(rounds) >= 2  # a cascade: the re-solved step took another joint out
    else:
        assert rounds == fixed
    r = K.solve_ik(target, seed, timeout=None, max_restarts=0, max_iterations=1)
    assert r.iterations == 1 and _weighted_error(target, r.q)[0] < _weighted_error(target, seed)[0]
    np.testing.assert_allclose(r.q, expected, rtol=0, atol=1e-12)
    assert np.all(r.q >= LO) and np.all(r.q <= HI)
    if rounds:
        assert np.sum((r.q == LO) | (r.q == HI)) >= sum(rounds)  # the held joints sit on their bounds


def _descent(target, seed, n):
    """E and q after 0 .. n iterations of the descent from seed (each a descent stopped by
    max_iterations: the first k iterations of the full one)."""
    E, qs = [_weighted_error(target, seed)[0]], [np.asarray(seed, dtype=float)]
    for k in range(1, n + 1):
        r = K.solve_ik(target, seed, timeout=None, max_restarts=0, max_iterations=k)
        assert r.iterations == k and not r.success
        E.append(0.5 * (r.position_error**2 + W_ORIENTATION**2 * r.orientation_error**2))
        qs.append(r.q)
    return E, qs


#: Seeds on a corner of the joint box (True: q_min, False: q_max) and the configuration of the
#: target: from there a step can be all joints held on their bounds, lowering nothing.
CORNERS = [
    ([1, 0, 1, 0, 0, 0, 0], [1.2961, 1.0889, -2.0115, -0.9317, 2.0143, 1.4951, 0.3086]),
    ([0, 0, 1, 1, 1, 1, 0], [-2.6606, 0.1782, 0.3594, -2.5904, -2.6225, 2.0556, -0.4037]),
    ([0, 1, 1, 1, 0, 0, 0], [-1.6242, 0.6875, -0.3111, -2.7889, -0.6735, 0.7848, 1.2328]),
]


@pytest.mark.parametrize("case", [0, 7, 12, None, "corner0", "corner1", "corner2"])
def test_an_attempt_ends_when_it_stops_improving(case):
    """An attempt that does not converge ends at the first iteration that cannot lower the weighted error
    E (no step taken: q unchanged), or that completes 8 successive iterations each lowering it by less
    than 0.1 %, well before max_iterations (60); E never grows. The target inside the base is within the
    reach bound but not reachable: from the start pose the descent improves, then crawls; seeded where it
    already crawls (after 7 or 12 iterations) every iteration counts from the first; seeded at its end
    (None) it ends where no step lowers E. From a corner of the joint box: held steps."""
    if isinstance(case, str):
        mask, q = CORNERS[int(case[-1])]
        seed, target = np.where(mask, LO, HI), K.pose("panda_hand", q)
    else:
        target = _inside_the_base()
        seed = START_POSE
        if case is None:
            seed = K.solve_ik(target, START_POSE, timeout=None, max_restarts=0).q
        elif case:
            seed = K.solve_ik(target, START_POSE, timeout=None, max_restarts=0, max_iterations=case).q
    full = K.solve_ik(target, seed, timeout=None, max_restarts=0)
    assert not full.success and full.code == K.IKCode.NO_SOLUTION and full.iterations < 60
    E, qs = _descent(target, seed, full.iterations)
    n = len(E) - 1
    slow = [E[k] > 0.999 * E[k - 1] for k in range(1, n + 1)]
    stuck = [np.array_equal(qs[k], qs[k - 1]) for k in range(1, n + 1)]
    ends = [k for k in range(1, n + 1) if stuck[k - 1] or (k >= 8 and all(slow[k - 8 : k]))]
    assert ends and ends[0] == full.iterations, (slow, stuck)
    assert all(E[k] <= E[k - 1] * (1 + 1e-12) for k in range(1, n + 1))


def test_a_stopped_descent_returns_a_configuration_inside_the_limits_exactly():
    """IKResult.q is inside [q_min, q_max] to the last bit also for a descent cut short by
    max_iterations just after a joint moved onto its bound from far away (q + (bound - q) rounds
    to a bit beyond the bound for some q: these 170 targets include such steps, both sides)."""
    rng = np.random.default_rng(2)
    for _ in range(60):
        target = K.pose("panda_hand", rng.uniform(LO, HI))
        r = K.solve_ik(target, START_POSE, timeout=None, max_restarts=0, max_iterations=3)
        assert np.all(r.q >= LO) and np.all(r.q <= HI), r.q
    rng = np.random.default_rng(3)
    for _ in range(110):
        target = K.pose("panda_hand", rng.uniform(LO, HI))
        seed = rng.uniform(LO, HI)
        for k in (3, 4):
            r = K.solve_ik(target, seed, timeout=None, max_restarts=0, max_iterations=k)
            assert np.all(r.q >= LO) and np.all(r.q <= HI), r.q


# ---------------------------------------------------------------------------------------------
# Mutation survivors of 2026-12-25 (docs/MUTATION.md, kinematics): each test below fails on the
# bug it names.
# ---------------------------------------------------------------------------------------------


def _axis_angle(axis, angle):
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    Kx = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * Kx + (1.0 - math.cos(angle)) * (Kx @ Kx), a


def test_rotation_log_of_a_tiny_rotation_is_exact():
    # theta = 9e-6 (the small-angle branch): sin(theta) (1 + theta^2/6) is theta to ~1e-22; a wrong
    # series term is off by ~theta^2/3 = 3e-11 relative.
    for theta in (9e-6, 3e-6):
        c, s = math.cos(theta), math.sin(theta)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        w = K.rotation_log(R)
        assert w[2] == pytest.approx(theta, rel=1e-14, abs=0.0) and w[0] == 0.0 and w[1] == 0.0


@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, -1, 0), (-1, 0, 0), (0, 0, -1),
                                  (0.6, 0.8, 0.0), (0.2, -0.3, 0.93), (-0.7, 0.1, -0.4)])
@pytest.mark.parametrize("gap", [1e-4, 5e-4])
def test_rotation_log_near_pi_gives_axis_times_angle_also_from_a_4x4(axis, gap):
    theta = math.pi - gap  # the near-pi branch
    R3, a = _axis_angle(axis, theta)
    np.testing.assert_allclose(K.rotation_log(R3), theta * a, atol=1e-9)
    T = K.transform(R3, (0.1, -0.2, 0.3))  # a 4x4 transform: its rotation part
    w = K.rotation_log(T)
    assert w.shape == (3,)
    np.testing.assert_allclose(w, theta * a, atol=1e-9)


def test_matrix_to_quaternion_round_trips_in_every_branch():
    rng = np.random.default_rng(3)
    axes = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0.9, 0.3, 0.3), (0.3, 0.9, -0.3), (0.2, -0.3, 0.9)]
    for axis in axes + [tuple(rng.normal(size=3)) for _ in range(200)]:
        for angle in (0.3, 2.0, 2.9, math.pi):  # trace > 0, and <= 0 with each diagonal entry largest
            R, _ = _axis_angle(axis, angle)
            q = K.matrix_to_quaternion(R)
            assert q[3] >= 0.0 and abs(np.linalg.norm(q) - 1.0) < 1e-12
            np.testing.assert_allclose(K.quaternion_to_matrix(*q), R, atol=1e-12)


def test_joint_positions_as_a_column_are_read_and_bad_ones_named():
    q = np.asarray(START_POSE, dtype=float)
    np.testing.assert_array_equal(K.pose("panda_hand", q.reshape(7, 1)), K.pose("panda_hand", q))
    with pytest.raises(ValueError, match=r"^q: expected 7 joint positions, got 6$"):
        K.pose("panda_hand", q[:6])
    with pytest.raises(ValueError, match=r"^q: contains NaN or inf$"):
        K.pose("panda_hand", [math.nan] * 7)
    with pytest.raises(ValueError):
        K.pose("panda_hand", ["left"] * 7)
    with pytest.raises(ValueError, match=r"^seed: expected 7 joint positions, got 6$"):
        K.solve_ik(K.pose("panda_hand", q), seed=q[:6])


def test_ik_errors_name_what_was_wrong_word_for_word():
    T = K.pose("panda_hand", START_POSE)
    bad = T.copy()
    bad[0, 3] = math.nan
    with pytest.raises(ValueError, match=r"^target: contains NaN or inf$"):
        K.solve_ik(bad)
    bad = T.copy()
    bad[:3, :3] *= 1.1
    with pytest.raises(ValueError, match=r"^target: rotation part is not a proper orthonormal matrix$"):
        K.solve_ik(bad)
    mirror = T.copy()
    mirror[:3, 0] *= -1.0  # orthonormal, determinant -1
    with pytest.raises(ValueError, match=r"^target: rotation part is not a proper orthonormal matrix$"):
        K.solve_ik(mirror)
    with pytest.raises(ValueError, match=r"^orientation_tolerance: must be > 0, got 0\.0$"):
        K.solve_ik(T, orientation_tolerance=0.0)
    with pytest.raises(ValueError, match=r"^position_tolerance: must be > 0, got -1\.0$"):
        K.solve_ik(T, position_tolerance=-1.0)
    text = r"^max_solutions, max_iterations must be >= 1 and max_restarts >= 0$"
    for kw in (dict(max_solutions=0), dict(max_restarts=-1), dict(max_iterations=0)):
        with pytest.raises(ValueError, match=text):
            K.solve_ik(T, **kw)
    with pytest.raises(ValueError, match=r"^frame: unknown frame 'panda_nose'; known: panda_link0, "):
        K.solve_ik(T, frame="panda_nose")


def test_ik_defaults_solve_for_the_hand_from_the_start_pose_and_report_time():
    q_goal = np.asarray(START_POSE) + np.array([0.2, -0.1, 0.1, 0.15, -0.1, 0.1, 0.2])
    T = K.pose("panda_hand", q_goal)
    t0 = time.perf_counter()
    r = K.solve_ik(T, timeout=None)
    elapsed = time.perf_counter() - t0
    assert r.success
    np.testing.assert_allclose(K.pose("panda_hand", r.q), T, atol=1e-4)
    assert r.q.dtype == np.float64 and 0.0 < r.solve_time <= elapsed  # its own time, within the call's
    # the default seed is the start pose: an unreachable target comes back there
    far = K.transform(None, (2.0, 0.0, 0.5))
    r = K.solve_ik(far)
    assert not r.success
    np.testing.assert_array_equal(r.q, np.asarray(START_POSE))


def test_a_single_descent_from_the_start_pose_solves_most_of_the_workspace_quickly():
    # 60 targets anywhere in the limits (seeded), one Levenberg-Marquardt descent each from the start
    # pose: 50 solved in 703 iterations here.  Damping that never decreases solves 22; a damping floor
    # of 1 needs 1001 iterations.
    rng = np.random.default_rng(5)
    lo, hi = np.asarray(FCI_LIMITS.q_min) + 0.2, np.asarray(FCI_LIMITS.q_max) - 0.2
    solved = iterations = 0
    for _ in range(60):
        r = K.solve_ik(K.pose("panda_hand", rng.uniform(lo, hi)), timeout=None, max_restarts=0)
        solved += r.success
        iterations += r.iterations
    assert solved >= 45 and iterations <= 800, (solved, iterations)


def test_ik_seed_outside_the_limits_is_clamped_and_a_zero_budget_returns_it():
    seed = np.asarray(START_POSE, dtype=float).copy()
    seed[0] = FCI_LIMITS.q_max[0] + 0.5
    seed[3] = FCI_LIMITS.q_min[3] - 0.5
    clamped = np.clip(seed, FCI_LIMITS.q_min, FCI_LIMITS.q_max)
    r = K.solve_ik(K.pose("panda_hand", START_POSE), seed=seed, timeout=0.0)
    assert r.code == K.IKCode.TIMED_OUT and r.attempts == 0
    np.testing.assert_array_equal(r.q, clamped)
    far = K.transform(None, (2.0, 0.0, 0.5))
    np.testing.assert_array_equal(K.solve_ik(far, seed=seed).q, clamped)


def test_ik_with_restarts_counts_every_attempts_iterations_and_stops_at_one_solution():
    # Ten iterations per attempt are too few from the start pose to this target: restarts follow
    # (5 attempts, 46 iterations here).
    q_goal = np.array([-1.953, 0.9, 0.919, -1.539, 1.709, 2.033, 2.594])
    r = K.solve_ik(K.pose("panda_hand", q_goal), timeout=None, max_iterations=10)
    assert r.success and r.attempts > 2
    assert r.attempts - 1 <= r.iterations <= 10 * r.attempts  # failed attempts iterate at least once
    assert r.iterations > 10  # more than the last attempt's
    assert len(r.solutions) == 1  # max_solutions defaults to 1
    assert r.message.startswith(f"solved after {r.attempts} attempt(s), {r.iterations} iterations")


def test_ik_method_defaults_the_hand_a_50_ms_budget_and_200_restarts():
    # The method's own defaults (the module function passes its frame explicitly).  Tolerances no
    # float can meet: never solved, so the search runs until its budget or its restarts end.
    q_goal = np.asarray(START_POSE) + np.array([0.2, -0.1, 0.1, 0.15, -0.1, 0.1, 0.2])
    T = K.pose("panda_hand", q_goal)
    r = K.PANDA.solve_ik(T)
    assert r.success
    np.testing.assert_allclose(K.pose("panda_hand", r.q), T, atol=1e-4)
    never = dict(position_tolerance=1e-300, orientation_tolerance=1e-300)
    r = K.PANDA.solve_ik(T, **never)
    assert r.code == K.IKCode.TIMED_OUT and r.message.startswith("no solution within the 0.05 s budget")
    r = K.PANDA.solve_ik(T, timeout=None, max_iterations=2, **never)
    assert r.code == K.IKCode.NO_SOLUTION and r.attempts == 201  # the seed's descent and 200 restarts
