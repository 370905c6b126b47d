"""The camera's renderer (its own PyBullet client, no ROS): a cube of known size and pose on a table
is measured by the depth image and seen in the colour image where the pinhole model puts it."""

import numpy as np
import pybullet
import pytest
from matplotlib.path import Path

from franka_robot_controller_pi.panda import kinematics
from franka_robot_controller_pi.panda.limits import START_POSE
from franka_robot_controller_pi.sensors import camera_model as cm
from franka_robot_controller_pi.sensors.camera_config import load_camera_config, mount_transforms
from franka_robot_controller_pi.sensors.renderer import CameraRenderer, DepthProcessor

CUBE = 0.05  # m, edge
RED = (0.9, 0.1, 0.1, 1.0)


@pytest.fixture(scope="module")
def rig():
    """The default camera on the start pose, a grey table top at z = 0 and a red cube below the lens."""
    r = CameraRenderer(load_camera_config({}))
    p = r.client
    table = p.createVisualShape(pybullet.GEOM_BOX, halfExtents=[0.6, 0.6, 0.01], rgbaColor=[0.55, 0.55, 0.55, 1])
    p.createMultiBody(0, -1, table, basePosition=[0.4, 0.0, -0.01])
    vis = p.createVisualShape(pybullet.GEOM_BOX, halfExtents=[CUBE / 2] * 3, rgbaColor=RED)
    cube = p.createMultiBody(0, -1, vis, basePosition=[0.0, 0.0, CUBE / 2])
    yield r, cube
    r.close()


def place(r, cube, x, y, yaw=0.0):
    q = pybullet.getQuaternionFromEuler([0.0, 0.0, yaw])
    r.client.resetBasePositionAndOrientation(cube, [x, y, CUBE / 2], q)
    T = kinematics.transform(kinematics.rot_z(yaw), [x, y, CUBE / 2])
    return T


def corners(T_cube):
    h = CUBE / 2
    c = np.array([[sx * h, sy * h, sz * h, 1.0] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return (T_cube @ c.T).T[:, :3]


def hull(points):
    """Convex hull (counter-clockwise) of 2-D points, Andrew's monotone chain."""
    pts = sorted(map(tuple, points))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and cross(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def red_mask(rgb):
    c = rgb.astype(int)
    return (c[..., 0] > 2 * c[..., 1]) & (c[..., 0] > 2 * c[..., 2]) & (c[..., 0] > 40)


def in_optical(world_T_optical, pts):
    inv = np.linalg.inv(world_T_optical)
    return pts @ inv[:3, :3].T + inv[:3, 3]


def test_mirror_puts_the_camera_where_the_kinematics_and_the_mount_say():
    cfg = load_camera_config({})
    q = np.array([0.3, -0.5, 0.2, -2.1, 0.1, 1.9, 0.4])
    with CameraRenderer(cfg) as r:
        from franka_robot_controller_pi.panda.limits import JOINT_NAMES

        assert r.set_joint_positions(dict(zip(JOINT_NAMES, q)) | {"not_a_joint": 1.0}) == 7
        hand = kinematics.pose("panda_hand", q)
        np.testing.assert_allclose(r.parent_pose(), hand, atol=1e-6)
        c = r.render_color()
        T_color, _ = mount_transforms(cfg)
        np.testing.assert_allclose(c.world_T_optical, hand @ T_color, atol=1e-6)
        with pytest.raises(ValueError, match="panda_joint2"):
            r.set_joint_positions({"panda_joint2": float("nan")})


def test_start_pose_looks_straight_down_from_the_mount(rig):
    r, _ = rig
    T = r.parent_pose() @ r.parent_T_depth
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)  # optical z: down
    hand = kinematics.pose("panda_hand", START_POSE)
    # 0.05 m beside the hand's axis along its x, 0.06 m down along its z
    np.testing.assert_allclose(T[:3, 3], hand[:3, 3] + 0.05 * hand[:3, 0] + 0.06 * hand[:3, 2], atol=1e-9)


def test_depth_measures_the_cube_top_within_one_percent(rig):
    r, cube = rig
    T_depth = r.parent_pose() @ r.parent_T_depth
    x, y = T_depth[0, 3] + 0.02, T_depth[1, 3] - 0.03
    place(r, cube, x, y, yaw=0.3)
    depth = r.render_depth()
    z_mm = DepthProcessor(r.cfg, r.depth_intr).millimetres(depth.depth)
    # every pixel whose ray meets the top face, inset by a pixel from its edges
    top = corners(place(r, cube, x, y, yaw=0.3))[1::2]  # z = +h corners
    uv_top = cm.project_points(in_optical(T_depth, top), r.depth_intr)
    poly = Path(hull(uv_top))
    u, v = np.meshgrid(np.arange(r.depth_intr.width), np.arange(r.depth_intr.height))
    inside = poly.contains_points(np.column_stack((u.ravel(), v.ravel())), radius=-2.0).reshape(u.shape)
    assert inside.sum() > 500
    # expected: where the pixel's ray meets the plane z = CUBE (world), in optical depth
    rx, ry = cm.pixel_rays(r.depth_intr)
    rays = np.stack((rx, ry, np.ones_like(rx)), axis=-1) @ T_depth[:3, :3].T  # world direction per unit depth
    expected = (CUBE - T_depth[2, 3]) / rays[..., 2]
    measured = z_mm[inside] * 1e-3
    rel = np.abs(measured - expected[inside]) / expected[inside]
    assert rel.max() < 0.01
    assert np.median(rel) < 0.002  # rounding to millimetres at ~0.47 m
    assert 0.4 < np.median(measured) < 0.55


@pytest.mark.parametrize("dx,dy,yaw", [(0.0, 0.0, 0.0), (0.07, -0.1, 0.5), (-0.12, 0.08, -0.9)])
def test_colour_image_shows_the_cube_where_the_model_projects_it(rig, dx, dy, yaw):
    r, cube = rig
    T_color = r.parent_pose() @ r.parent_T_color
    T_cube = place(r, cube, T_color[0, 3] + dx, T_color[1, 3] + dy, yaw)
    c = r.render_color()
    mask = red_mask(c.rgb)
    uv = cm.project_points(in_optical(c.world_T_optical, corners(T_cube)), r.color_intr)
    u, v = np.meshgrid(np.arange(r.color_intr.width), np.arange(r.color_intr.height))
    model = Path(hull(uv)).contains_points(np.column_stack((u.ravel(), v.ravel()))).reshape(u.shape)
    assert mask.sum() > 1000
    assert abs(mask.sum() - model.sum()) / model.sum() < 0.03
    seen = np.array([u[mask].mean(), v[mask].mean()])
    predicted = np.array([u[model].mean(), v[model].mean()])
    assert np.linalg.norm(seen - predicted) < 3.0, (seen, predicted)


def test_an_off_axis_point_lands_on_its_pixel_in_both_imagers(rig):
    """A small marker near the corner of each image: checks fx, fy (the fields of view) in the render."""
    r, cube = rig
    place(r, cube, 5.0, 5.0)  # out of sight
    p = r.client
    vis = p.createVisualShape(pybullet.GEOM_SPHERE, radius=0.004, rgbaColor=RED)
    marker = p.createMultiBody(0, -1, vis, basePosition=[0, 0, -5])
    try:
        for render, intr, T_mount in ((r.render_color, r.color_intr, r.parent_T_color),
                                      (r.render_depth, r.depth_intr, r.parent_T_depth)):
            T = r.parent_pose() @ T_mount
            target_uv = np.array([0.9 * intr.width, 0.12 * intr.height])
            z = 0.4
            p_opt = np.array([(target_uv[0] - intr.cx) / intr.fx * z, (target_uv[1] - intr.cy) / intr.fy * z, z])
            p.resetBasePositionAndOrientation(marker, (T[:3, :3] @ p_opt + T[:3, 3]).tolist(), [0, 0, 0, 1])
            mask = red_mask(render().rgb)
            vv, uu = np.nonzero(mask)
            assert len(uu) > 10
            assert np.hypot(uu.mean() - target_uv[0], vv.mean() - target_uv[1]) < 1.0
    finally:
        p.removeBody(marker)


def test_depth_processing_range_noise_and_holes(rig):
    r, cube = rig
    T_depth = r.parent_pose() @ r.parent_T_depth
    place(r, cube, T_depth[0, 3], T_depth[1, 3])
    raw = r.render_depth().depth
    clean = DepthProcessor(r.cfg, r.depth_intr).metres(raw)
    # the table (about 0.53 m) and the cube top (0.48 m) are in range; nothing is negative
    assert (clean > 0).mean() > 0.95 and clean.min() >= 0.0
    near_range = load_camera_config({"depth_range": [0.5, 3.0]})
    assert np.all(DepthProcessor(near_range, r.depth_intr).metres(raw)[clean < 0.5] == 0.0)
    holes_cfg = load_camera_config({"holes": True})
    holed = DepthProcessor(holes_cfg, r.depth_intr).metres(raw)
    lost = (clean > 0) & (holed == 0)
    # the cube's left edge: a band of about fx * B * (1/0.48 - 1/0.53) ~ 3 px per row it spans
    rows = np.nonzero(lost[:, 100:].any(axis=1))[0]
    assert 40 < len(rows) < 200
    assert 2 <= lost[rows + 0, 100:].sum(axis=1).mean() <= 6
    assert lost[:, :30].all(axis=1).mean() > 0.9  # the left invalid band, ~ fx * B / 0.5 = 34 px
    noisy_cfg = load_camera_config({"noise": {"enabled": True, "seed": 4}})
    noisy = DepthProcessor(noisy_cfg, r.depth_intr).metres(raw)
    diff = (noisy - clean)[clean > 0]
    assert 0.5e-3 < np.std(diff) < 5e-3


# -- hiding the links an imager cannot see ------------------------------------------------------

#: Arm poses whose views hold parts of the arm itself (found by sampling the joint ranges), and the start pose.
SELF_VIEW_POSES = [
    [2.06, 1.27, 2.18, -1.66, -1.31, 0.01, 0.84],
    [-2.03, -0.06, 2.29, -1.8, 0.52, 0.07, 1.01],
    [-0.74, -0.08, -2.16, -2.4, 0.36, 1.44, 1.69],
    [0.61, 1.08, 0.76, -1.98, 1.51, 0.08, -0.31],
    list(START_POSE),
]


def test_hiding_unseen_links_leaves_both_pictures_unchanged():
    """Each render hides the arm's links whose mesh bounds lie outside that imager's view; the colour,
    depth and aligned depth must be exactly what drawing every link gives, in poses where the camera
    sees the arm and where it does not."""
    from franka_robot_controller_pi.hardware.scene import default_scene_path, load_scene
    from franka_robot_controller_pi.panda.limits import JOINT_NAMES

    with CameraRenderer(load_camera_config({}), load_scene(default_scene_path())) as r:
        seen_arm = hidden = 0
        for q in SELF_VIEW_POSES:
            r.set_joint_positions(dict(zip(JOINT_NAMES, q)))
            pictures = {}
            for cull in (False, True, False):  # the last: every link shown again after hiding
                r.cull = cull
                pictures.setdefault(cull, []).append((r.render_color(), r.render_depth()))
            for a, b in zip(pictures[False][0], pictures[True][0]):
                np.testing.assert_array_equal(a.rgb, b.rgb)
                np.testing.assert_array_equal(a.depth, b.depth)
            for a, b in zip(pictures[False][0], pictures[False][1]):
                np.testing.assert_array_equal(a.rgb, b.rgb)
            for T_mount, planes in ((r.parent_T_color, r._planes_color), (r.parent_T_depth, r._planes_depth)):
                vis = r.visible_links(r.parent_pose() @ T_mount, planes)
                hidden += sum(not v for v in vis.values())
                seen_arm += any(v for link, v in vis.items() if link <= 6)  # panda_link1..7
        assert seen_arm >= 4  # the test poses do show the arm
        assert hidden >= 40  # and most links are hidden from most renders


def test_the_start_pose_hides_every_link_from_both_imagers():
    with CameraRenderer(load_camera_config({})) as r:
        for T_mount, planes in ((r.parent_T_color, r._planes_color), (r.parent_T_depth, r._planes_depth)):
            vis = r.visible_links(r.parent_pose() @ T_mount, planes)
            assert len(vis) == 10 and not any(vis.values())  # links 1-7, hand, two fingers; the base stays


def test_frustum_test_and_mesh_bounds(tmp_path):
    from franka_robot_controller_pi.sensors.renderer import box_corners, frustum_planes, mesh_bounds, outside_frustum

    intr = cm.intrinsics_from_fov(640, 480, 90.0, 60.0)  # x / z within +-1, y / z within +-tan(30 deg)
    planes = frustum_planes(intr, 0.01, 10.0, margin_px=0.0)
    cube = box_corners(np.array([[-0.05, -0.05, -0.05], [0.05, 0.05, 0.05]]))
    assert not outside_frustum(planes, cube + [0.0, 0.0, 1.0])  # straight ahead
    assert outside_frustum(planes, cube + [0.0, 0.0, -1.0])  # behind
    assert outside_frustum(planes, cube + [0.0, 0.0, 20.0])  # beyond the far plane
    assert outside_frustum(planes, cube + [1.2, 0.0, 1.0])  # right of the 45 deg edge
    assert not outside_frustum(planes, cube + [1.04, 0.0, 1.0])  # straddles it
    assert outside_frustum(planes, cube + [0.0, -0.7, 1.0])  # above the 30 deg edge
    assert not outside_frustum(planes, cube + [0.0, 0.0, 0.03])  # around the near plane
    obj = tmp_path / "m.obj"
    obj.write_text("# a mesh\nv 0 0 0\nv 1 -2 0.5\nvn 0 0 1\nv 0.5 1 -1\nf 1 2 3\n")
    np.testing.assert_allclose(mesh_bounds(str(obj), (2.0, 1.0, 1.0)), [[0, -2, -1], [2, 1, 0.5]])
    assert mesh_bounds(str(tmp_path / "missing.obj")) is None
    (tmp_path / "empty.obj").write_text("o nothing\n")
    assert mesh_bounds(str(tmp_path / "empty.obj")) is None


def test_a_scene_that_has_not_moved_is_not_rendered_again():
    """Each imager hands out its last picture while nothing moved by more than REUSE_TOLERANCE (joint
    angles, body poses, whoever moved them); any larger motion renders anew."""
    from franka_robot_controller_pi.panda.limits import JOINT_NAMES
    from franka_robot_controller_pi.sensors.renderer import REUSE_TOLERANCE

    with CameraRenderer(load_camera_config({})) as r:
        p = r.client
        vis = p.createVisualShape(pybullet.GEOM_BOX, halfExtents=[CUBE / 2] * 3, rgbaColor=RED)
        lens = (r.parent_pose() @ r.parent_T_color)[:3, 3]
        cube = p.createMultiBody(0, -1, vis, basePosition=[lens[0] + 0.03, lens[1], CUBE / 2])
        q = np.array(START_POSE, dtype=float)
        c0, d0 = r.render_color(), r.render_depth()
        assert r.renders == {"color": 1, "depth": 1}
        assert r.render_color() is c0 and r.render_depth() is d0
        # below the tolerance: the same pictures, and they are what a fresh render gives within a rounding
        r.set_joint_positions(dict(zip(JOINT_NAMES, q + 0.5 * REUSE_TOLERANCE)))
        assert r.render_color() is c0 and r.render_depth() is d0
        r.reuse = False
        fresh = r.render_color()
        r.reuse = True
        r.set_joint_positions(dict(zip(JOINT_NAMES, q)))
        assert r.render_color() is c0  # back where it was rendered
        assert fresh is not c0
        assert np.mean(np.abs(fresh.depth.astype(float) - c0.depth) > 1e-4) < 1e-3  # edge pixels at most
        assert np.mean(np.any(fresh.rgb != c0.rgb, axis=2)) < 1e-3
        with pytest.raises(ValueError):
            c0.rgb[0, 0, 0] = 1  # read-only: a reused picture cannot be changed by its user
        # a joint turned by more than the tolerance: rendered anew, and the picture changes
        r.set_joint_positions({"panda_joint1": q[0] + 0.02})
        c1 = r.render_color()
        assert c1 is not c0 and c1 is not fresh and np.any(c1.rgb != c0.rgb)
        assert r.render_color() is c1
        # a body moved through the client directly (not through set_object_pose) is seen too
        r.set_joint_positions({"panda_joint1": q[0]})
        d0 = r.render_depth()
        p.resetBasePositionAndOrientation(cube, [lens[0] + 0.03, lens[1], CUBE / 2 + 0.01], [0, 0, 0, 1])
        d1 = r.render_depth()
        assert d1 is not d0 and np.any(d1.depth != d0.depth)
        p.resetBasePositionAndOrientation(cube, [lens[0] + 0.03, lens[1], CUBE / 2 + 0.01], [0, 0, 0, 1])
        assert r.render_depth() is d1
        # reuse off: every call renders
        r.reuse = False
        n = dict(r.renders)
        r.render_color()
        r.render_color()
        assert r.renders["color"] == n["color"] + 2
