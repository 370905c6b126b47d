"""The scene of objects: config/scene.yaml, its validation, the PyBullet bodies, the TF sampler."""

import math
import threading

import numpy as np
import pybullet
import pytest
import yaml
from pybullet_utils.bullet_client import BulletClient

from franka_robot_controller_pi.hardware import scene as sc
from franka_robot_controller_pi.hardware.franka_sim_hw import FrankaSimHW
from franka_robot_controller_pi.panda import kinematics
from franka_robot_controller_pi.robot.scene_tf import SceneTfSampler

CUBE = {"name": "cube", "shape": "box", "size": [0.05, 0.05, 0.05], "mass": 0.1, "position": [0.45, 0.0, 0.025]}


@pytest.fixture
def client():
    c = BulletClient(connection_mode=pybullet.DIRECT)
    c.setGravity(0.0, 0.0, -9.81)
    c.setTimeStep(1e-3)
    yield c
    c.disconnect()


def write(tmp_path, data):
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_default_scene_has_table_cube_and_cylinder():
    scene = sc.load_scene(sc.default_scene_path())
    assert set(scene.names) >= {"table", "cube", "cylinder"}
    table, cube, cyl = scene.get("table"), scene.get("cube"), scene.get("cylinder")
    assert table.shape == "box" and table.static
    assert cube.shape == "box" and cube.size == (0.05, 0.05, 0.05) and cube.mass > 0
    assert cyl.shape == "cylinder" and cyl.mass > 0
    top = table.position[2] + table.size[2] / 2
    # the objects stand on the table top, inside its outline
    assert cube.position[2] == pytest.approx(top + cube.size[2] / 2)
    assert cyl.position[2] == pytest.approx(top + cyl.size[1] / 2)
    for o in (cube, cyl):
        assert abs(o.position[0] - table.position[0]) < table.size[0] / 2
        assert abs(o.position[1] - table.position[1]) < table.size[1] / 2


@pytest.mark.parametrize("name", ["cube", "cylinder"])
def test_default_objects_are_within_reach_from_the_start_pose(name):
    """The hand pointing down at the object's centre, the fingers across it: IK finds it."""
    o = sc.load_scene(sc.default_scene_path()).get(name)
    target = kinematics.pose("panda_EE", kinematics.START_POSE)
    target[:3, 3] = o.position
    res = kinematics.solve_ik(target, seed=kinematics.START_POSE, frame="panda_EE", timeout=None)
    assert res.success, res.message
    assert np.allclose(kinematics.pose("panda_EE", res.q)[:3, 3], o.position, atol=1e-4)


def test_optional_keys_get_defaults(tmp_path):
    scene = sc.load_scene(write(tmp_path, {"objects": [CUBE]}))
    cube = scene.get("cube")
    assert cube.orientation_rpy == (0.0, 0.0, 0.0)
    assert cube.friction == sc.DEFAULT_FRICTION and cube.color == sc.DEFAULT_COLOR
    assert scene.source.endswith("scene.yaml")


def test_empty_file_and_empty_list_are_empty_scenes(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("")
    assert len(sc.load_scene(str(path))) == 0
    assert len(sc.load_scene(write(tmp_path, {"objects": []}))) == 0
    assert len(sc.as_scene(None)) == 0 and len(sc.as_scene("")) == 0


def _with(**changes):
    obj = dict(CUBE)
    for k, v in changes.items():
        if v is KeyError:
            obj.pop(k)
        else:
            obj[k] = v
    return obj


@pytest.mark.parametrize(
    "obj, key, value",
    [
        (_with(shape="cone"), "shape", "cone"),
        (_with(size=[0.05, 0.05]), "size", "[0.05, 0.05]"),
        (_with(size=[0.05, -0.05, 0.05]), "size[1]", "-0.05"),
        (_with(size=[0.05, "big", 0.05]), "size[1]", "big"),
        (_with(size=0.05), "size", "0.05"),
        (_with(mass=-1.0), "mass", "-1.0"),
        (_with(mass=True), "mass", "True"),
        (_with(mass=float("nan")), "mass", "nan"),
        (_with(position=[0.4, 0.0]), "position", "[0.4, 0.0]"),
        (_with(position=[0.4, 0.0, float("inf")]), "position[2]", "inf"),
        (_with(position=[400.0, 0.0, 0.0]), "position[0]", "400.0"),
        (_with(orientation_rpy=[0.0, 0.0]), "orientation_rpy", "[0.0, 0.0]"),
        (_with(friction=-0.1), "friction", "-0.1"),
        (_with(color=[1.0, 0.0, 0.0, 2.0]), "color[3]", "2.0"),
        (_with(name="my cube"), "name", "my cube"),
        (_with(name="panda_link0"), "name", "panda_link0"),
        (_with(name=3), "name", "3"),
        (_with(colour=[1, 0, 0, 1]), "colour", "[1, 0, 0, 1]"),
        (_with(mass=KeyError), "mass", "missing"),
    ],
)
def test_bad_object_names_file_object_key_and_value(tmp_path, obj, key, value):
    path = write(tmp_path, {"objects": [obj]})
    with pytest.raises(sc.SceneError) as err:
        sc.load_scene(path)
    msg = str(err.value)
    assert path in msg and "objects[0]" in msg and repr(key) in msg and value in msg, msg


def test_a_cylinder_takes_radius_and_height_a_sphere_its_radius(tmp_path):
    cyl = {"name": "can", "shape": "cylinder", "size": [0.03, 0.1], "mass": 0.2, "position": [0.4, 0.2, 0.05]}
    ball = {"name": "ball", "shape": "sphere", "size": [0.03], "mass": 0.05, "position": [0.4, -0.2, 0.03]}
    scene = sc.load_scene(write(tmp_path, {"objects": [cyl, ball]}))
    assert scene.get("can").size == (0.03, 0.1) and scene.get("ball").size == (0.03,)
    with pytest.raises(sc.SceneError, match=r"size.*\[radius, height\]"):
        sc.load_scene(write(tmp_path, {"objects": [dict(cyl, size=[0.03, 0.1, 0.1])]}))


def test_duplicate_names_and_bad_top_level_are_refused(tmp_path):
    with pytest.raises(sc.SceneError, match=r"objects\[1\].*'name'.*used twice"):
        sc.load_scene(write(tmp_path, {"objects": [CUBE, dict(CUBE)]}))
    with pytest.raises(sc.SceneError, match=r"key 'things': unknown key"):
        sc.load_scene(write(tmp_path, {"things": []}))
    with pytest.raises(sc.SceneError, match=r"key 'objects': must be a list"):
        sc.load_scene(write(tmp_path, {"objects": {"cube": CUBE}}))
    path = tmp_path / "bad.yaml"
    path.write_text("objects: [\n")
    with pytest.raises(sc.SceneError, match="not valid YAML"):
        sc.load_scene(str(path))
    with pytest.raises(OSError):
        sc.load_scene(str(tmp_path / "missing.yaml"))


def test_programmatic_objects_are_validated_too():
    with pytest.raises(sc.SceneError, match="'mass'"):
        sc.SceneObject("cube", "box", (0.05, 0.05, 0.05), -1.0, (0.4, 0.0, 0.025))
    obj = sc.SceneObject("cube", "box", [0.05, 0.05, 0.05], 1, [0.4, 0, 0.025])
    assert obj.size == (0.05, 0.05, 0.05) and obj.mass == 1.0  # normalised to float tuples
    with pytest.raises(sc.SceneError, match="used twice"):
        sc.Scene((obj, obj))


def test_build_scene_creates_bodies_with_mass_friction_and_pose(client):
    scene = sc.load_scene(sc.default_scene_path())
    bodies = sc.build_scene(scene, client)
    assert set(bodies) == set(scene.names)
    for o in scene.objects:
        dyn = client.getDynamicsInfo(bodies[o.name], -1)
        assert dyn[0] == pytest.approx(o.mass) and dyn[1] == pytest.approx(o.friction)
        pos, quat = client.getBasePositionAndOrientation(bodies[o.name])
        assert np.allclose(pos, o.position)
    # a box's collision shape has the configured size
    aabb_lo, aabb_hi = client.getAABB(bodies["cube"])
    assert np.allclose(np.subtract(aabb_hi, aabb_lo), 0.05, atol=2e-3)


def test_objects_rest_on_the_table_and_fall_without_it(client):
    scene = sc.load_scene(sc.default_scene_path())
    bodies = sc.build_scene(scene, client)
    for _ in range(1000):
        client.stepSimulation()
    poses = sc.object_poses(client, bodies)
    for name in ("cube", "cylinder"):
        assert np.allclose(poses[name][0], scene.get(name).position, atol=1e-3), name
    assert poses["table"][0] == pytest.approx(scene.get("table").position)
    # without the table the cube falls
    lone = sc.Scene((scene.get("cube"),))
    other = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        other.setGravity(0.0, 0.0, -9.81)
        b = sc.build_scene(lone, other)
        for _ in range(240):
            other.stepSimulation()
        assert sc.object_poses(other, b)["cube"][0][2] < -0.1
    finally:
        other.disconnect()


def test_objects_at_rest_sleep_and_a_contact_wakes_them(client):
    """A resting object leaves the physics step after ~2 s at rest (its pose then stays exactly put,
    where it crept ~3e-5 m/s before) and a body hitting it wakes it: it moves again."""
    scene = sc.load_scene(sc.default_scene_path())
    bodies = sc.build_scene(scene, client)
    for _ in range(3000):
        client.stepSimulation()
    before = sc.object_poses(client, bodies)
    for _ in range(500):
        client.stepSimulation()
    after = sc.object_poses(client, bodies)
    for name in ("cube", "cylinder"):
        assert after[name] == before[name], name  # to the bit: not simulated while asleep
    # a 1 kg ball dropped onto the cube wakes it: the cube is simulated again (pressed into the table,
    # it moves), and the ball comes to lie on it instead of falling through
    ball = client.createMultiBody(baseMass=1.0,
                                  baseCollisionShapeIndex=client.createCollisionShape(pybullet.GEOM_SPHERE,
                                                                                       radius=0.02),
                                  basePosition=[0.47, 0.02, 0.2])
    for _ in range(600):
        client.stepSimulation()
    moved = sc.object_poses(client, bodies)
    assert moved["cube"] != after["cube"]
    assert client.getBasePositionAndOrientation(ball)[0][2] == pytest.approx(0.05 + 0.02, abs=2e-3)
    assert moved["cylinder"] == after["cylinder"]  # untouched: still asleep
    client.removeBody(ball)


def test_rotated_object_keeps_its_orientation(client):
    yaw = 0.5
    o = sc.SceneObject("block", "box", (0.1, 0.05, 0.05), 0.0, (0.4, 0.0, 0.1), (0.0, 0.0, yaw))
    bodies = sc.build_scene(sc.Scene((o,)), client)
    _, quat = sc.object_poses(client, bodies)["block"]
    assert quat[3] == pytest.approx(math.cos(yaw / 2)) and quat[2] == pytest.approx(math.sin(yaw / 2))


def test_franka_sim_hw_loads_the_scene_into_its_world():
    hw = FrankaSimHW(scene=sc.default_scene_path())
    try:
        assert set(hw.scene_bodies) == {"table", "cube", "cylinder"}
        assert set(hw.object_poses(dynamic_only=True)) == {"cube", "cylinder"}
        for k in range(300):
            hw.read(k * 1e-3, 1e-3)
            hw.write(k * 1e-3, 1e-3)
            hw.step()
        assert np.allclose(hw.object_poses()["cube"][0], (0.45, 0.0, 0.025), atol=1e-3)
    finally:
        hw.close()
    empty = FrankaSimHW()
    try:
        assert empty.scene_bodies == {} and empty.object_poses() == {}
    finally:
        empty.close()


def test_franka_sim_hw_refuses_a_bad_scene(tmp_path):
    path = write(tmp_path, {"objects": [_with(mass=-2)]})
    with pytest.raises(ValueError, match="mass"):
        FrankaSimHW(scene=path)


def test_sampler_reads_at_its_rate_and_publishes_in_its_thread():
    reads = []
    published = []
    done = threading.Event()

    def read():
        reads.append(1)
        return {"cube": ((0.0, 0.0, len(reads)), (0.0, 0.0, 0.0, 1.0))}

    def publish(stamp, poses):
        published.append((stamp, threading.current_thread().name, poses["cube"][0][2]))
        if len(published) == 3:
            done.set()

    s = SceneTfSampler(read, publish, rate=30.0)
    s.start()
    try:
        sampled = [s.maybe_sample(k * 1e-3) for k in range(100)]  # 0.1 s of 1 kHz cycles
        assert done.wait(5.0)
    finally:
        s.stop()
    # 30 Hz over 0.1 s: at 0, 1/30, 2/30 (and 3/30 = 0.1 not reached) -> 3 reads, not 100
    assert sum(sampled) == 3 and len(reads) == 3
    assert [p[0] for p in published] == pytest.approx([0.0, 0.034, 0.067], abs=1e-3)
    assert all(p[1] == "scene_tf" for p in published)
    with pytest.raises(ValueError, match="rate"):
        SceneTfSampler(read, publish, rate=0.0)


def test_the_loop_sampler_keeps_its_rate_falls_back_into_step_and_restarts_when_time_goes_back():
    from franka_robot_controller_pi.robot.scene_tf import LoopSampler

    s = LoopSampler(lambda: None, lambda stamp, data: None, rate=100.0, name="hand")
    times = [k * 1e-3 for k in range(50)]
    assert [t for t in times if s.maybe_sample(t)] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])
    # late cycles: a gap of 35 ms is one sample, then the 10 ms grid from there (no burst)
    assert s.maybe_sample(0.085) and not s.maybe_sample(0.090) and s.maybe_sample(0.095)
    # the loop's time set back (a new run, a reset): sampled at once, the schedule from there
    assert s.maybe_sample(0.001) and not s.maybe_sample(0.005) and s.maybe_sample(0.011)
    assert s.samples == 9
    with pytest.raises(ValueError, match="hand rate"):
        LoopSampler(lambda: None, lambda stamp, data: None, rate=-1.0, name="hand")
