"""The D435's two imagers rendered in a PyBullet client of their own.

:class:`CameraRenderer` holds a DIRECT client with pybullet_data's Panda (the same URDF as the
simulated robot, :func:`hardware.panda_bullet.urdf_path`) and, optionally, the scene's objects
(:func:`hardware.scene.build_scene`).  It never steps physics: the caller poses the arm
(:meth:`set_joint_positions`) and the objects (:meth:`set_object_pose`) as the simulator
reports them, then renders.  It lives in the camera node's process, so the simulator's 1 kHz
loop never waits for a frame.

Rendering is PyBullet's CPU TinyRenderer (no display, no GPU needed).  The colour imager's
z-buffer gives the depth aligned to colour for free; the depth imager (wider field of view,
``depth_to_color`` away) is a second render.  :class:`DepthProcessor` turns a rendered depth
into what the camera reports (holes, noise, range).

What a render costs (640x480, the default scene): TinyRenderer runs its vertex shader over every
triangle of every body it draws, whether or not the triangle lands in the image (~15 ms for the
Panda's ~100k triangles of visual meshes), then ~120 ns per covered pixel (at the start pose the
table fills the picture: ~37 ms), and ~8 ms to clear and copy out the buffers.  So before each
render the arm's links whose mesh bounds lie wholly outside that imager's view are hidden
(TinyRenderer skips bodies of zero alpha): the picture is the same, the vertex work goes.  The
pixels stay; one render cannot serve both imagers (different fields of view, 15 mm apart).

A scene that has not moved is not rendered again: each imager keeps its last picture with the state
it showed (every body's pose and joint positions, read back from the client), and while nothing has
moved by more than :data:`REUSE_TOLERANCE` since, the same picture is handed out.  An arm at rest
under the impedance controller then costs only the depth processing per frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Optional

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from ..hardware import panda_bullet
from ..panda.kinematics import matrix_to_quaternion, pose_from_position_quaternion
from . import camera_model as cm
from .camera_config import CameraConfig, mount_transforms
from .depth_noise import DepthNoise, stereo_holes

#: Clipping planes of the renders (m).  Near enough to draw the fingers in colour (depth keeps
#: only depth_range); the z-buffer's resolution at 3 m is then still ~0.05 mm.
NEAR, FAR = 0.01, 10.0
#: TinyRenderer rasterises at integer framebuffer coordinates (see camera_model.projection_matrix);
#: test_camera_render checks that a cube's image lands where the pinhole model puts it.
TINY_RENDERER_SAMPLE_OFFSET = 0.0
#: A link is hidden from a render only if its bounds lie this many pixels outside the image.
CULL_MARGIN_PX = 4.0
#: A render is reused while no joint has turned by more than this (rad) and no body has moved by more
#: than this (m; its quaternion's components by more than this): 1e-4 rad over the arm's 1.2 m reach is
#: 0.12 mm, a fifth of a pixel at the depth range's near end.  (Objects resting on the table creep by
#: ~3e-5 m/s in the simulation: with 1e-5 the picture was rendered again every few frames.)
REUSE_TOLERANCE = 1e-4


def mesh_bounds(path: str, scale=(1.0, 1.0, 1.0)) -> Optional[np.ndarray]:
    """(2, 3) min and max corner of an OBJ mesh's vertices times ``scale``, or None if the file
    cannot be read or has no vertices."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            rows = [line.split()[1:4] for line in fh if line.startswith("v ")]
        v = np.array(rows, dtype=float) * np.asarray(scale, dtype=float)
    except (OSError, ValueError):
        return None
    if v.ndim != 2 or v.shape[0] == 0 or v.shape[1] != 3:
        return None
    return np.stack((v.min(axis=0), v.max(axis=0)))


def box_corners(bounds: np.ndarray) -> np.ndarray:
    """The 8 corners (8 x 3) of the axis-aligned box with (2, 3) ``bounds``."""
    lo, hi = bounds
    return np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def frustum_planes(intr: cm.Intrinsics, near: float, far: float, margin_px: float = CULL_MARGIN_PX) -> np.ndarray:
    """(6, 4) half-spaces ``n . p + d >= 0`` (optical frame) of what ``intr`` images between
    ``near`` and ``far``, the sides widened by ``margin_px``."""
    left = (-0.5 - margin_px - intr.cx) / intr.fx   # x / z at the image's left edge
    right = (intr.width - 0.5 + margin_px - intr.cx) / intr.fx
    top = (-0.5 - margin_px - intr.cy) / intr.fy
    bottom = (intr.height - 0.5 + margin_px - intr.cy) / intr.fy
    return np.array([
        [1.0, 0.0, -left, 0.0],     # x >= left * z
        [-1.0, 0.0, right, 0.0],    # x <= right * z
        [0.0, 1.0, -top, 0.0],
        [0.0, -1.0, bottom, 0.0],
        [0.0, 0.0, 1.0, -near],     # z >= near
        [0.0, 0.0, -1.0, far],      # z <= far
    ])


def outside_frustum(planes: np.ndarray, points_optical: np.ndarray) -> bool:
    """True if every point lies outside one and the same plane (then nothing between them can be
    seen: the frustum is convex).  Conservative: a box beside a corner may count as inside."""
    s = points_optical @ planes[:, :3].T + planes[:, 3]
    return bool(np.any(np.all(s < 0.0, axis=0)))


@dataclass(frozen=True)
class Render:
    """One imager's picture: ``rgb`` (H x W x 3 uint8) and optical-frame depth ``depth`` (H x W
    float32, m; FAR where nothing was drawn), seen from ``world_T_optical``."""

    rgb: np.ndarray
    depth: np.ndarray
    world_T_optical: np.ndarray


class CameraRenderer:
    def __init__(self, cfg: CameraConfig, scene=None):
        self.cfg = cfg
        self.color_intr = cfg.color.intrinsics()
        self.depth_intr = cfg.depth.intrinsics()
        self._p = BulletClient(connection_mode=pybullet.DIRECT)
        p = self._p
        self.robot = p.loadURDF(panda_bullet.urdf_path(), basePosition=[0, 0, 0], useFixedBase=True)
        self._joint = {}
        self._link = {"panda_link0": -1}
        for j in range(p.getNumJoints(self.robot)):
            info = p.getJointInfo(self.robot, j)
            if info[2] != pybullet.JOINT_FIXED:
                self._joint[info[1].decode()] = j
            self._link[info[12].decode()] = j
        if cfg.mount_parent not in self._link:
            raise ValueError(f"camera mount parent {cfg.mount_parent!r} is not a link of the Panda; "
                             f"expected one of {', '.join(sorted(self._link))}")
        self._parent_link = self._link[cfg.mount_parent]
        self.parent_T_color, self.parent_T_depth = mount_transforms(cfg)
        self.objects: dict = {}
        if scene is not None:
            from ..hardware.scene import build_scene

            self.objects = dict(build_scene(scene, p))
        self.set_joint_positions(dict(zip(panda_bullet.ARM_JOINT_NAMES, panda_bullet.limits.START_POSE)))
        self.set_joint_positions({n: panda_bullet.FINGER_OPENING for n in panda_bullet.FINGER_JOINT_NAMES})
        self._proj_color = cm.projection_matrix(self.color_intr, NEAR, FAR, TINY_RENDERER_SAMPLE_OFFSET)
        self._proj_depth = cm.projection_matrix(self.depth_intr, NEAR, FAR, TINY_RENDERER_SAMPLE_OFFSET)
        self._planes_color = frustum_planes(self.color_intr, NEAR, FAR)
        self._planes_depth = frustum_planes(self.depth_intr, NEAR, FAR)
        #: Hide the arm's links that an imager cannot see from its render (False: draw every link).
        self.cull = True
        #: Hand out an imager's last picture again while the scene has not moved (False: always render).
        self.reuse = True
        self._last: dict = {}  # imager -> (cull, scene state, Render)
        #: Renders actually made (not reused), per imager.
        self.renders = {"color": 0, "depth": 0}
        self._init_culling()

    def _init_culling(self) -> None:
        """Per link of the arm with a mesh visual: its bounds' corners in the link (URDF) frame and
        its colours.  The base (fixed at the origin, a 200-triangle mesh) and links whose meshes
        cannot be read are always drawn."""
        p = self._p
        shapes: dict = {}
        for vs in p.getVisualShapeData(self.robot):
            shapes.setdefault(vs[1], []).append(vs)
        self._cull_links: list = []
        self._cull_corners: list = []
        self._rgba: dict = {}
        for link, visuals in sorted(shapes.items()):
            if link < 0:
                continue
            corners = []
            for vs in visuals:
                bounds = mesh_bounds(vs[4].decode(errors="replace"), vs[3]) if vs[2] == pybullet.GEOM_MESH else None
                if bounds is None:
                    corners = None
                    break
                local = pose_from_position_quaternion(vs[5], vs[6])
                corners.append(box_corners(bounds) @ local[:3, :3].T + local[:3, 3])
            if corners is None:
                continue
            self._cull_links.append(link)
            self._cull_corners.append(np.vstack(corners))
            self._rgba[link] = [list(vs[7]) for vs in visuals]
        self._shown = {link: True for link in self._cull_links}

    def _show_links(self, visible: Mapping[int, bool]) -> None:
        for link, want in visible.items():
            if want == self._shown[link]:
                continue
            for i, rgba in enumerate(self._rgba[link]):
                self._p.changeVisualShape(self.robot, link, shapeIndex=i,
                                          rgbaColor=rgba if want else rgba[:3] + [0.0])
            self._shown[link] = want

    def visible_links(self, world_T_optical: np.ndarray, planes: np.ndarray) -> dict:
        """{link index: whether its bounds reach into the view} for the arm's cullable links."""
        if not self._cull_links:
            return {}
        states = self._p.getLinkStates(self.robot, self._cull_links, computeForwardKinematics=1)
        inv = np.linalg.inv(world_T_optical)
        out = {}
        for link, corners, st in zip(self._cull_links, self._cull_corners, states):
            T = inv @ pose_from_position_quaternion(st[4], st[5])
            out[link] = not outside_frustum(planes, corners @ T[:3, :3].T + T[:3, 3])
        return out

    @property
    def client(self) -> BulletClient:
        return self._p

    @property
    def joint_names(self) -> tuple:
        return tuple(self._joint)

    def set_joint_positions(self, positions: Mapping[str, float]) -> int:
        """Pose the mirrored Panda; names it does not have are ignored.  Returns how many were set."""
        n = 0
        reset = self._p.resetJointState
        for name, value in positions.items():
            j = self._joint.get(name)
            if j is not None:
                v = float(value)
                if not np.isfinite(v):
                    raise ValueError(f"joint {name}: position must be finite, got {value!r}")
                reset(self.robot, j, v)
                n += 1
        return n

    def set_object_pose(self, name: str, world_T_object: np.ndarray) -> None:
        """Place a scene object (KeyError naming the known ones if there is no such object)."""
        try:
            body = self.objects[name]
        except KeyError:
            raise KeyError(f"no scene object {name!r}; known: {', '.join(sorted(self.objects)) or 'none'}") from None
        T = np.asarray(world_T_object, dtype=float)
        self._p.resetBasePositionAndOrientation(body, T[:3, 3].tolist(), matrix_to_quaternion(T[:3, :3]).tolist())

    def parent_pose(self) -> np.ndarray:
        """World (panda_link0) pose of the mount's parent link at the current joint positions."""
        if self._parent_link < 0:
            return np.eye(4)
        st = self._p.getLinkState(self.robot, self._parent_link, computeForwardKinematics=1)
        return pose_from_position_quaternion(st[4], st[5])

    def scene_state(self) -> np.ndarray:
        """Every body's base position and quaternion and every joint's position, as the client has
        them now (whoever moved them: this class or a caller using :attr:`client`)."""
        p = self._p
        out = []
        for i in range(p.getNumBodies()):
            body = p.getBodyUniqueId(i)
            pos, orn = p.getBasePositionAndOrientation(body)
            out.append(body)
            out.extend(pos)
            out.extend(orn)
            n = p.getNumJoints(body)
            if n:
                out.extend(st[0] for st in p.getJointStates(body, list(range(n))))
        return np.array(out, dtype=float)

    def _render(self, imager: str, intr: cm.Intrinsics, proj: list, planes: np.ndarray) -> Render:
        state = self.scene_state() if self.reuse else None
        last = self._last.get(imager)
        if (state is not None and last is not None and last[0] == self.cull and last[1].shape == state.shape
                and float(np.max(np.abs(last[1] - state), initial=0.0)) <= REUSE_TOLERANCE):
            return last[2]
        mount = self.parent_T_color if imager == "color" else self.parent_T_depth
        world_T_optical = self.parent_pose() @ mount
        if self.cull:
            self._show_links(self.visible_links(world_T_optical, planes))
        else:
            self._show_links(dict.fromkeys(self._cull_links, True))
        _, _, rgba, zbuf, _ = self._p.getCameraImage(
            intr.width, intr.height, cm.view_matrix(world_T_optical), proj,
            renderer=pybullet.ER_TINY_RENDERER, flags=pybullet.ER_NO_SEGMENTATION_MASK)
        rgb = np.ascontiguousarray(np.reshape(rgba, (intr.height, intr.width, 4))[:, :, :3], dtype=np.uint8)
        depth = cm.linearize_depth(np.reshape(zbuf, (intr.height, intr.width)), NEAR, FAR)
        for a in (rgb, depth, world_T_optical):
            a.setflags(write=False)  # a reused picture must stay what was rendered
        self.renders[imager] += 1
        out = Render(rgb, depth, world_T_optical)
        if state is not None:
            self._last[imager] = (self.cull, state, out)
        return out

    def render_color(self) -> Render:
        """The colour imager: its image and the depth aligned to it (read-only arrays)."""
        return self._render("color", self.color_intr, self._proj_color, self._planes_color)

    def render_depth(self) -> Render:
        """The depth (left) imager (read-only arrays)."""
        return self._render("depth", self.depth_intr, self._proj_depth, self._planes_depth)

    def close(self) -> None:
        if self._p is not None:
            try:
                self._p.disconnect()
            except pybullet.error:
                pass
            self._p = None

    def __enter__(self) -> CameraRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class DepthProcessor:
    """Rendered depth -> what the D435 reports: stereo holes (option), noise (option), nothing
    outside ``depth_range``; 16UC1 millimetres.  ``holes`` (default: the config's) can turn the
    stereo holes off for an image that is not the left imager's (the aligned depth)."""

    def __init__(self, cfg: CameraConfig, intr: cm.Intrinsics, noise_seed_offset: int = 0,
                 holes: Optional[bool] = None):
        self.cfg = cfg
        self.intr = intr
        self.holes = cfg.holes if holes is None else bool(holes)
        self.noise: Optional[DepthNoise] = (
            DepthNoise(intr.fx, cfg.baseline, cfg.subpixel, cfg.seed + noise_seed_offset) if cfg.noise else None)

    def metres(self, depth_m) -> np.ndarray:
        """Processed depth in metres (float32, 0 = no reading) from a rendered depth (FAR where
        nothing was drawn).  Holes are found before the range cut: a finger nearer than the
        minimum range still hides the background from the right imager."""
        lo, hi = self.cfg.depth_range
        z = np.array(depth_m, dtype=np.float32)
        z[~(np.isfinite(z) & (z < 0.999 * FAR))] = 0.0
        if self.holes:
            z[stereo_holes(z, self.intr.fx, self.cfg.baseline)] = 0.0
        if self.noise is not None:
            z = self.noise.apply(z)
        z[(z < lo) | (z > hi)] = 0.0
        return z

    def millimetres(self, depth_m) -> np.ndarray:
        """16UC1 millimetres of :meth:`metres`."""
        lo, hi = self.cfg.depth_range
        return cm.depth_to_millimetres(self.metres(depth_m), lo, hi)
