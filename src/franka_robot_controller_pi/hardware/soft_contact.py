"""Soft objects in the simulation: a compliant contact whose stiffness and damping are the material's.

Why not PyBullet's FEM deformable bodies: measured in docs/probing/README.md ("The contact
model"): their force is monotonic and roughly proportional to the modulus, but a 125-node block
costs 6-18 ms per 1 ms step (with the robot), a stiff material needs heavy nodes to stay finite,
and a tool fixed to the hand by a PyBullet constraint stretches 0.57 mm per newton, so the
indentation the robot sees in O_T_EE is not the tool's.  Instead the probe tip is a rigid sphere of
radius ``R`` fixed to the hand (``tip_length`` beyond panda_EE along the hand's z axis), and a soft
object presses back on it with the Hunt-Crossley force of a Hertz contact::

    F = k_H d^(3/2) (1 + 3/2 alpha d_dot),    k_H = 4/3 E* sqrt(R_eff),    E* = E / (1 - nu^2)

d the depth of the tip inside the object's volume (R minus the distance of the sphere's centre
from the object's surface; > 0 in contact), d_dot its rate, alpha the material's Hunt-Crossley
damping (s/m), R_eff the effective radius (R for a flat face, R R_o / (R + R_o) on a soft sphere of
radius R_o), F >= 0 along the surface normal (the material pushes, never pulls).  The force is
applied to the ``panda_hand`` link at the contact point before each physics step
(``PandaBullet.pre_step_hooks``), so the arm feels it through its joints exactly like a contact
force; nothing else of the robot touches soft objects (they have no PyBullet collision shape, only
a visual one).  :attr:`SoftContact.last` is the ground truth of the last step.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Optional

import numpy as np

#: Soft shape kinds and their ``size``: box [x, y, z] full lengths, cylinder [radius, height],
#: sphere [radius] (as the rigid kinds of the scene).
SOFT_SHAPES = {"soft_box": 3, "soft_cylinder": 2, "soft_sphere": 1}
#: A bound on the probe tip's speed (m/s), for the steps skipped far from every soft object:
#: twice the speed all seven joints at their velocity limits (16.5 rad/s summed) could give a
#: point 1.3 m from each joint's axis (the Panda's reach from joint 1 to a tip beyond the hand
#: is ~1.2 m).  The arm cannot move faster without the velocity reflex, and its ~18 kg would
#: need seconds under any force the simulation applies to get there.
TIP_SPEED_BOUND = 43.0


def _bad(source: str, key: str, value, why: str) -> ValueError:
    return ValueError(f"{source}: key {key!r}: {why}, got {value!r}")


def _finite(v, key: str, source: str, lo: float = 0.0, allow_equal: bool = False, hi: float = math.inf) -> float:
    if not isinstance(v, numbers.Real) or isinstance(v, bool) or not math.isfinite(v):
        raise _bad(source, key, v, "must be a finite number")
    if v < lo or (v == lo and not allow_equal) or v >= hi:
        rng = f"{'>=' if allow_equal else '>'} {lo:g}" + ("" if hi == math.inf else f" and < {hi:g}")
        raise _bad(source, key, v, f"must be {rng}")
    return float(v)


@dataclass(frozen=True)
class SoftMaterial:
    """E (Pa), Poisson's ratio nu, Hunt-Crossley damping alpha (s/m)."""

    youngs_modulus: float
    poisson_ratio: float = 0.45
    damping: float = 0.5

    def __post_init__(self):
        _finite(self.youngs_modulus, "youngs_modulus", "SoftMaterial")
        _finite(self.poisson_ratio, "poisson_ratio", "SoftMaterial", 0.0, True, 0.5)
        _finite(self.damping, "damping", "SoftMaterial", 0.0, True)

    @property
    def reduced_modulus(self) -> float:
        """E* = E / (1 - nu^2) (the tip is rigid)."""
        return self.youngs_modulus / (1.0 - self.poisson_ratio ** 2)

    KEYS = ("youngs_modulus", "poisson_ratio", "damping")

    @classmethod
    def from_dict(cls, d, source: str = "material") -> SoftMaterial:
        if not isinstance(d, dict):
            raise ValueError(f"{source}: must be a mapping with youngs_modulus (Pa) and optionally poisson_ratio, "
                             f"damping (s/m), got {d!r}")
        unknown = sorted(set(d) - set(cls.KEYS))
        if unknown:
            raise _bad(source, unknown[0], d[unknown[0]], f"unknown key (expected {', '.join(cls.KEYS)})")
        if "youngs_modulus" not in d:
            raise ValueError(f"{source}: key 'youngs_modulus' (Pa) is missing")
        _finite(d["youngs_modulus"], "youngs_modulus", source)
        if "poisson_ratio" in d:
            _finite(d["poisson_ratio"], "poisson_ratio", source, 0.0, True, 0.5)
        if "damping" in d:
            _finite(d["damping"], "damping", source, 0.0, True)
        return cls(**{k: float(v) for k, v in d.items()})


def hertz_stiffness(material: SoftMaterial, radius: float) -> float:
    """k_H = 4/3 E* sqrt(R) (N/m^1.5) of a rigid sphere of (effective) radius R."""
    return 4.0 / 3.0 * material.reduced_modulus * math.sqrt(radius)


def hunt_crossley(k_h: float, alpha: float, depth: float, rate: float) -> float:
    """Normal force (N, >= 0) at ``depth`` (m) growing at ``rate`` (m/s)."""
    if depth <= 0.0:
        return 0.0
    return max(0.0, k_h * depth ** 1.5 * (1.0 + 1.5 * alpha * rate))


def _rotation_rpy(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


@dataclass(frozen=True)
class SoftObject:
    """A soft object: name, shape (a :data:`SOFT_SHAPES` key), size, centre position and
    orientation (roll, pitch, yaw) in the base frame, material, colour."""

    name: str
    shape: str
    size: tuple
    position: tuple
    material: SoftMaterial
    orientation_rpy: tuple = (0.0, 0.0, 0.0)
    color: tuple = (0.95, 0.6, 0.3, 0.9)

    def __post_init__(self):
        where = f"soft object {self.name!r}"
        if self.shape not in SOFT_SHAPES:
            raise _bad(where, "shape", self.shape, f"must be one of {', '.join(SOFT_SHAPES)}")
        n = SOFT_SHAPES[self.shape]
        if len(self.size) != n:
            raise _bad(where, "size", self.size, f"{self.shape} needs {n} values")
        for v in self.size:
            _finite(v, "size", where)
        if len(self.position) != 3 or len(self.orientation_rpy) != 3:
            raise _bad(where, "position/orientation_rpy", (self.position, self.orientation_rpy), "need 3 values each")
        for v in tuple(self.position) + tuple(self.orientation_rpy):
            _finite(v, "position/orientation_rpy", where, -math.inf)
        if not isinstance(self.material, SoftMaterial):
            raise _bad(where, "material", self.material, "must be a SoftMaterial")

        R = _rotation_rpy(self.orientation_rpy)
        object.__setattr__(self, "_R", R.tolist())
        object.__setattr__(self, "_Rt", R.T.tolist())
        object.__setattr__(self, "_p", tuple(float(v) for v in self.position))

    @property
    def rotation(self) -> np.ndarray:
        return np.array(self._R)

    @property
    def top_height(self) -> float:
        """z of the top of the object (m), upright."""
        half = self.size[2] / 2 if self.shape == "soft_box" else (self.size[1] / 2 if self.shape == "soft_cylinder"
                                                                    else self.size[0])
        return float(self.position[2] + half)

    def effective_radius(self, tip_radius: float) -> float:
        if self.shape == "soft_sphere":
            r = self.size[0]
            return tip_radius * r / (tip_radius + r)
        return tip_radius

    def signed_distance(self, point) -> tuple:
        """(distance of ``point`` from the surface, < 0 inside; outward unit normal there), base frame.

        Plain floats (this runs every physics step)."""
        R = self._Rt  # rows of R^T = columns of R
        dx, dy, dz = point[0] - self._p[0], point[1] - self._p[1], point[2] - self._p[2]
        p = [R[i][0] * dx + R[i][1] * dy + R[i][2] * dz for i in range(3)]
        if self.shape == "soft_sphere":
            n = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
            local = [v / n for v in p] if n > 0 else [0.0, 0.0, 1.0]
            dist = n - self.size[0]
        elif self.shape == "soft_box":
            q = [abs(p[i]) - self.size[i] / 2.0 for i in range(3)]
            out = [max(v, 0.0) for v in q]
            no = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2)
            if no > 0.0:
                g = [v / no for v in out]
                dist = no
            else:
                i = max(range(3), key=lambda j: q[j])
                g = [0.0, 0.0, 0.0]
                g[i] = 1.0
                dist = q[i]
            local = [g[i] * (1.0 if p[i] >= 0.0 else -1.0) for i in range(3)]
        else:
            r, h = self.size
            rho = math.hypot(p[0], p[1])
            q = (rho - r, abs(p[2]) - h / 2.0)
            out = (max(q[0], 0.0), max(q[1], 0.0))
            no = math.hypot(*out)
            if no > 0.0:
                g = (out[0] / no, out[1] / no)
                dist = no
            else:
                g = (1.0, 0.0) if q[0] >= q[1] else (0.0, 1.0)
                dist = max(q)
            radial = (p[0] / rho, p[1] / rho) if rho > 0 else (0.0, 0.0)
            local = [g[0] * radial[0], g[0] * radial[1], g[1] * (1.0 if p[2] >= 0 else -1.0)]
        Rc = self._R
        normal = np.array([Rc[i][0] * local[0] + Rc[i][1] * local[1] + Rc[i][2] * local[2] for i in range(3)])
        return float(dist), normal


def soft_object_from_dict(d, source: str) -> SoftObject:
    """A soft scene entry: name, shape, size, position, material, optional orientation_rpy, color."""
    if not isinstance(d, dict):
        raise ValueError(f"{source}: a soft object must be a mapping, got {d!r}")
    known = {"name", "shape", "size", "position", "material", "orientation_rpy", "color", "mass", "friction"}
    unknown = sorted(set(d) - known)
    if unknown:
        raise _bad(source, unknown[0], d[unknown[0]],
                   f"unknown key for a soft object (expected {', '.join(sorted(known))})")
    for key in ("name", "shape", "size", "position", "material"):
        if key not in d:
            raise ValueError(f"{source}: key {key!r} is missing")
    name = d["name"]
    if not isinstance(name, str) or not name:
        raise _bad(source, "name", name, "must be a non-empty string")
    where = f"{source}: object {name!r}"
    for key in ("size", "position", "orientation_rpy", "color"):
        if key in d and (not isinstance(d[key], (list, tuple)) or
                         not all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in d[key])):
            raise _bad(where, key, d[key], "must be a list of numbers")
    if d.get("mass", 0.0) not in (0, 0.0):
        raise _bad(where, "mass", d["mass"], "a soft object is glued to the table: mass must be 0")
    material = SoftMaterial.from_dict(d["material"], f"{where}: material")
    try:
        return SoftObject(name, d["shape"], tuple(float(v) for v in d["size"]), tuple(float(v) for v in d["position"]),
                          material, tuple(float(v) for v in d.get("orientation_rpy", (0.0, 0.0, 0.0))),
                          tuple(float(v) for v in d.get("color", (0.95, 0.6, 0.3, 0.9))))
    except ValueError as e:
        raise ValueError(f"{source}: {e}") from None


@dataclass
class ContactSample:
    """Ground truth of one step: depth (m), rate (m/s), force on the tip (N, base frame), object."""

    depth: float = 0.0
    rate: float = 0.0
    force: np.ndarray = None
    name: Optional[str] = None


class SoftContact:
    """The probe tip and the soft objects it can press into, in one :class:`PandaBullet`.

    Installs itself as a pre-step hook of ``sim``.  ``tip_radius`` (m), ``tip_length`` (m, tip
    centre beyond panda_EE along the hand's z axis).  The soft objects get a visual body each.
    The tip is carried by panda_hand, or on a bare flange (``load_gripper`` false) by panda_link8,
    panda_EE's carrier link either way.
    """

    def __init__(self, sim, objects: Sequence[SoftObject], tip_radius: float = 0.02, tip_length: float = 0.03,
                 visual: bool = True):
        import pybullet

        from .panda_bullet import ee_offset

        _finite(tip_radius, "tip_radius", "SoftContact")
        _finite(tip_length, "tip_length", "SoftContact", 0.0, True)
        names = [o.name for o in objects]
        if len(set(names)) != len(names):
            raise ValueError(f"SoftContact: soft object names must be unique, got {names}")
        self.sim = sim
        self.objects = list(objects)
        self.tip_radius, self.tip_length = float(tip_radius), float(tip_length)
        c = self._c = sim.client
        self._arm = sim.body
        has_hand = bool(getattr(sim, "has_hand", True))
        carrier = "panda_hand" if has_hand else "panda_link8"
        self._hand = None
        for j in range(c.getNumJoints(self._arm)):
            if c.getJointInfo(self._arm, j)[12].decode() == carrier:
                self._hand = j
        if self._hand is None:
            raise RuntimeError(f"SoftContact: the robot has no {carrier} link to carry the probe tip")
        dyn = c.getDynamicsInfo(self._arm, self._hand)
        # tip centre in the hand link's centre-of-mass frame (getLinkState's first pose)
        T_com = np.eye(4)
        qx, qy, qz, qw = dyn[4]
        T_com[:3, :3] = _quat_matrix(qx, qy, qz, qw)
        T_com[:3, 3] = dyn[3]
        #: tip centre in the panda_EE frame (EE has the hand's axes)
        self.ee_offset = np.array([0.0, 0.0, self.tip_length])
        p_hand = np.r_[ee_offset(has_hand) + self.ee_offset, 1.0]
        self._tip_in_com = (np.linalg.inv(T_com) @ p_hand)[:3]
        self._k = [hertz_stiffness(o.material, o.effective_radius(self.tip_radius)) for o in self.objects]
        # Broad phase in plain floats: each object's bounding sphere (centre, (radius + tip)^2,
        # radius + tip).
        self._bounds = [(float(o.position[0]), float(o.position[1]), float(o.position[2]),
                         (_bounding_radius(o) + self.tip_radius) ** 2, _bounding_radius(o) + self.tip_radius)
                        for o in self.objects]
        #: Skip the far-away steps (see :meth:`apply`); False: look at the tip every step.
        self.skip_far = True
        self._step_travel = TIP_SPEED_BOUND * float(sim.dt)
        self._skip = 0
        self._teleports = getattr(sim, "teleports", 0)
        self._center_stale = False
        self._no_contact = ContactSample(force=np.zeros(3))
        self._visual_countdown = 0
        self.last = self._no_contact
        self._center = None
        self._world = pybullet.WORLD_FRAME
        self.bodies = {}
        # The visual bodies (the objects and the tip) collide with nothing; made as rigid bodies
        # (maximal coordinates) they cost the step nothing, as multibodies ~2.6 us of its ~30.
        if visual:
            for o in self.objects:
                self.bodies[o.name] = _visual_body(c, o)
            vis = c.createVisualShape(pybullet.GEOM_SPHERE, radius=self.tip_radius, rgbaColor=[0.2, 0.2, 0.25, 1.0])
            self._tip_visual = c.createMultiBody(0, -1, vis, self.tip_center().tolist(), useMaximalCoordinates=True)
        else:
            self._tip_visual = None
        sim.pre_step_hooks.append(self.apply)

    def tip_state(self) -> tuple:
        """(centre, velocity) of the tip sphere in the base frame, from PyBullet's link state."""
        st = self._c.getLinkState(self._arm, self._hand, computeLinkVelocity=1, computeForwardKinematics=1)
        # plain floats: this runs every physics step
        x, y, z, w = st[1]
        a, b, c = self._tip_in_com
        rx = (1 - 2 * (y * y + z * z)) * a + 2 * (x * y - z * w) * b + 2 * (x * z + y * w) * c
        ry = 2 * (x * y + z * w) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z - x * w) * c
        rz = 2 * (x * z - y * w) * a + 2 * (y * z + x * w) * b + (1 - 2 * (x * x + y * y)) * c
        p, v, om = st[0], st[6], st[7]
        center = (p[0] + rx, p[1] + ry, p[2] + rz)
        vel = (v[0] + om[1] * rz - om[2] * ry, v[1] + om[2] * rx - om[0] * rz, v[2] + om[0] * ry - om[1] * rx)
        return np.array(center), np.array(vel)

    def tip_center(self) -> np.ndarray:
        """The tip's centre at the last step (PyBullet's link state)."""
        return self.tip_state()[0]

    def _tip_position(self) -> tuple:
        """The tip's centre (x, y, z) without its velocity (the broad phase's question)."""
        st = self._c.getLinkState(self._arm, self._hand, computeForwardKinematics=1)
        x, y, z, w = st[1]
        a, b, c = self._tip_in_com
        p = st[0]
        return (p[0] + (1 - 2 * (y * y + z * z)) * a + 2 * (x * y - z * w) * b + 2 * (x * z + y * w) * c,
                p[1] + 2 * (x * y + z * w) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z - x * w) * c,
                p[2] + 2 * (x * z - y * w) * a + 2 * (y * z + x * w) * b + (1 - 2 * (x * x + y * y)) * c)

    def apply(self) -> None:
        """Contact force of the step (called by PandaBullet.step before stepping).

        Most steps the tip is nowhere near a soft object: the bounding spheres say so from its
        position alone, and the step costs one link-state query.  Far from all of them, the
        steps that the tip cannot cross the gap in (at :data:`TIP_SPEED_BOUND`) skip even that
        query (``skip_far``; at most :data:`MAX_SKIP` in a row, none after a teleport).  Near
        one, the exact distance and the tip's velocity (for the damping) are computed."""
        if self._skip:
            if self.sim.teleports == self._teleports:
                self._skip -= 1
                self._center_stale = True
                return
            self._skip = 0  # the arm was set to another state: look again now
        px, py, pz = self._tip_position()
        near = False
        gap = math.inf
        for cx, cy, cz, r2, r in self._bounds:
            dx, dy, dz = px - cx, py - cy, pz - cz
            d2 = dx * dx + dy * dy + dz * dz
            if d2 <= r2:
                near = True
                break
            gap = min(gap, math.sqrt(d2) - r)
        if not near:
            skipped = self._center_stale
            self._center = (px, py, pz)
            self._center_stale = False
            self.last = self._no_contact
            self._move_visual(self._center, skipped)
            if self.skip_far:
                # the tip moves at most _step_travel per step: after this look, it is outside every
                # sphere at the starts of the next n steps if (n + 1) steps cannot cross the gap
                self._skip = max(0, int(min(gap / self._step_travel, self.MAX_SKIP + 1.0)) - 1)
                self._teleports = self.sim.teleports
            return
        center, vel = self.tip_state()
        self._center = center
        self._center_stale = False
        sample = self._no_contact
        for o, k in zip(self.objects, self._k):
            dist, n = o.signed_distance(center)
            depth = self.tip_radius - dist
            if depth > 0.0:
                rate = -float(n @ vel)
                f = hunt_crossley(k, o.material.damping, depth, rate)
                force = f * n
                if f > 0.0:
                    point = center - self.tip_radius * n
                    self._c.applyExternalForce(self._arm, self._hand, force.tolist(), point.tolist(), self._world)
                sample = ContactSample(depth, rate, sample.force + force, o.name)
        self.last = sample
        self._move_visual(center, True)

    #: Steps between two updates of the tip's visual body away from contact (it only shows).
    VISUAL_EVERY = 16
    #: Most steps skipped in a row far from the soft objects (ms at 1 kHz).
    MAX_SKIP = 16

    @property
    def last_center(self) -> Optional[np.ndarray]:
        """The tip's centre at the last step (None before the first).  After steps that skipped
        the query (far from every soft object), the centre now: a step later than the last
        step's start (use ``skip_far = False`` where every step's own centre is recorded)."""
        if self._center is None:
            return None
        if self._center_stale:
            return np.array(self._tip_position(), dtype=float)
        return np.array(self._center, dtype=float)

    def _move_visual(self, center, now: bool) -> None:
        if self._tip_visual is None:
            return
        self._visual_countdown -= 1
        if now or self._visual_countdown <= 0:
            self._visual_countdown = self.VISUAL_EVERY
            self._c.resetBasePositionAndOrientation(self._tip_visual, [float(v) for v in center], [0, 0, 0, 1])


def _bounding_radius(o: SoftObject) -> float:
    """Radius of a sphere about the object's position that holds all of it (any orientation)."""
    if o.shape == "soft_sphere":
        return float(o.size[0])
    if o.shape == "soft_box":
        return 0.5 * math.sqrt(sum(float(v) ** 2 for v in o.size))
    r, h = o.size
    return math.hypot(float(r), 0.5 * float(h))


def _quat_matrix(x, y, z, w) -> np.ndarray:
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _visual_body(client, o: SoftObject) -> int:
    import pybullet

    color = list(o.color)
    if o.shape == "soft_box":
        vis = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=[s / 2 for s in o.size], rgbaColor=color)
    elif o.shape == "soft_cylinder":
        vis = client.createVisualShape(pybullet.GEOM_CYLINDER, radius=o.size[0], length=o.size[1], rgbaColor=color)
    else:
        vis = client.createVisualShape(pybullet.GEOM_SPHERE, radius=o.size[0], rgbaColor=color)
    orn = client.getQuaternionFromEuler(list(o.orientation_rpy))
    return client.createMultiBody(0, -1, vis, list(o.position), orn, useMaximalCoordinates=True)
