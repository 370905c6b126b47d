"""The scene of objects around the simulated Panda: a table, cubes, cylinders, spheres.

``config/scene.yaml`` lists the objects; :func:`load_scene` reads and validates it into a frozen
:class:`Scene`, :func:`build_scene` creates the bodies in a PyBullet client and
:func:`object_poses` reads their poses back.  Format::

    objects:
      - name: cube            # unique; the object's TF frame (parent panda_link0)
        shape: box            # box | cylinder | sphere
        size: [0.05, 0.05, 0.05]  # box: full lengths x, y, z; cylinder: [radius, height]; sphere: [radius]
        mass: 0.1             # kg; 0 = static (does not move, e.g. the table)
        position: [0.45, 0.0, 0.025]  # m, in the robot base frame panda_link0
        orientation_rpy: [0, 0, 0]    # rad, optional (default 0 0 0)
        friction: 0.8         # lateral friction coefficient >= 0, optional (default 0.5)
        color: [0.8, 0.2, 0.2, 1.0]   # rgba in [0, 1], optional (default grey)

Soft objects (:mod:`soft_contact`) are entries of the same list with the shapes ``soft_box``,
``soft_cylinder`` or ``soft_sphere`` (sizes as the rigid kinds), a ``material`` mapping
(``youngs_modulus`` Pa, ``poisson_ratio``, ``damping`` the Hunt-Crossley alpha in s/m) and no mass
(they are glued to the table); they go to :attr:`Scene.soft_objects`, not :attr:`Scene.objects`.
The optional top-level ``probe_tip: {radius, length}`` is the spherical tool on the hand that
touches them (default radius 0.02 m, centre 0.03 m beyond panda_EE).

The table is an ordinary static box named ``table``.  Every error names the file, the object
(index and name), the key and the value.  Pure Python apart from :func:`build_scene` /
:func:`object_poses`, which take the PyBullet client they work in.
"""

from __future__ import annotations

import math
import numbers
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Union

from .soft_contact import SOFT_SHAPES, SoftObject, soft_object_from_dict

#: Number of ``size`` values per shape and what they mean.
SHAPES: dict = {
    "box": (3, "[x, y, z] full lengths"),
    "cylinder": (2, "[radius, height]"),
    "sphere": (1, "[radius]"),
}
DEFAULT_FRICTION = 0.5
DEFAULT_COLOR = (0.7, 0.7, 0.7, 1.0)
#: Object names are TF frame ids: a letter, then letters, digits or underscores.
NAME_PATTERN = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
#: Names the robot's own frames use (an object may not shadow them on TF).
RESERVED_PREFIXES = ("panda_",)
RESERVED_NAMES = frozenset({"world", "map", "base_link"})
_REQUIRED = ("name", "shape", "size", "mass", "position")
_OPTIONAL = ("orientation_rpy", "friction", "color")
_KEYS = _REQUIRED + _OPTIONAL
#: Largest distance (m) of an object from the robot base: a typo guard (1 km instead of 1 m).
MAX_DISTANCE = 10.0


class SceneError(ValueError):
    """A scene file or mapping that cannot be used; the message names file, key and value."""


@dataclass(frozen=True)
class SceneObject:
    name: str
    shape: str
    size: tuple
    mass: float
    position: tuple
    orientation_rpy: tuple = (0.0, 0.0, 0.0)
    friction: float = DEFAULT_FRICTION
    color: tuple = DEFAULT_COLOR

    def __post_init__(self):
        # Programmatic construction is validated too (the loader reports file and index first).
        checked = _check_object(
            {f: getattr(self, f) for f in _KEYS}, f"SceneObject {self.name!r}")
        for key, value in checked.items():
            object.__setattr__(self, key, value)

    @property
    def static(self) -> bool:
        return self.mass == 0.0


#: The probe tip's default (radius, length beyond panda_EE), m.
DEFAULT_PROBE_TIP = (0.02, 0.03)


@dataclass(frozen=True)
class Scene:
    objects: tuple = ()
    source: str = "scene"
    soft_objects: tuple = ()
    probe_tip: tuple = DEFAULT_PROBE_TIP

    def __post_init__(self):
        objs = tuple(self.objects)
        for o in objs:
            if not isinstance(o, SceneObject):
                raise SceneError(f"{self.source}: objects must be SceneObjects, got {o!r}")
        soft = tuple(self.soft_objects)
        for o in soft:
            if not isinstance(o, SoftObject):
                raise SceneError(f"{self.source}: soft_objects must be SoftObjects, got {o!r}")
        seen = set()
        for o in objs + soft:
            if o.name in seen:
                raise SceneError(f"{self.source}: object name {o.name!r} is used twice (names are TF frames)")
            seen.add(o.name)
        tip = tuple(self.probe_tip)
        if len(tip) != 2 or not all(_number(v) and math.isfinite(v) for v in tip) or tip[0] <= 0 or tip[1] < 0:
            raise SceneError(f"{self.source}: probe_tip must be radius > 0 and length >= 0 (m), got {self.probe_tip!r}")
        object.__setattr__(self, "objects", objs)
        object.__setattr__(self, "soft_objects", soft)
        object.__setattr__(self, "probe_tip", tuple(float(v) for v in tip))

    @property
    def names(self) -> tuple:
        return tuple(o.name for o in self.objects)

    def get(self, name: str) -> SceneObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(f"{self.source}: no object named {name!r} (objects: {', '.join(self.names) or 'none'})")

    def __len__(self) -> int:
        return len(self.objects)


# -- validation -----------------------------------------------------------------------------------

def _bad(where: str, key: str, value, why: str) -> SceneError:
    return SceneError(f"{where}: key {key!r}: {why}, got {value!r}")


def _number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _vector(where, key, value, n, what, check=None) -> tuple:
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__"):
        raise _bad(where, key, value, f"must be a list of {n} numbers ({what})")
    items = list(value)
    if len(items) != n:
        raise _bad(where, key, value, f"must have {n} elements ({what}), has {len(items)}")
    out = []
    for i, x in enumerate(items):
        if not _number(x) or not math.isfinite(x):
            raise _bad(where, f"{key}[{i}]", x, "must be a finite number")
        if check is not None:
            why = check(float(x))
            if why:
                raise _bad(where, f"{key}[{i}]", x, why)
        out.append(float(x))
    return tuple(out)


def _check_name(where, value) -> str:
    if not isinstance(value, str) or not NAME_PATTERN.match(value):
        raise _bad(where, "name", value, "must be a TF frame name: a letter, then letters, digits or '_'")
    if value in RESERVED_NAMES or value.startswith(RESERVED_PREFIXES):
        raise _bad(where, "name", value, "is one of the robot's frame names (panda_*, world, map, base_link)")
    return value


def _check_object(data: Mapping, where: str) -> dict:
    out = {"name": _check_name(where, data.get("name"))}
    shape = data.get("shape")
    if shape not in SHAPES:
        raise _bad(where, "shape", shape, f"must be one of {', '.join(SHAPES)} (soft: {', '.join(SOFT_SHAPES)})")
    out["shape"] = shape
    n, what = SHAPES[shape]
    out["size"] = _vector(where, "size", data.get("size"), n, f"{shape}: {what}, m",
                          lambda x: None if x > 0.0 else "must be > 0")
    mass = data.get("mass")
    if not _number(mass) or not math.isfinite(mass) or mass < 0.0:
        raise _bad(where, "mass", mass, "must be a finite number >= 0 (kg; 0 = static)")
    out["mass"] = float(mass)
    out["position"] = _vector(where, "position", data.get("position"), 3, "x, y, z in panda_link0, m",
                              lambda x: None if abs(x) <= MAX_DISTANCE else f"must be within {MAX_DISTANCE:g} m")
    out["orientation_rpy"] = _vector(where, "orientation_rpy", data.get("orientation_rpy", (0.0, 0.0, 0.0)), 3,
                                     "roll, pitch, yaw, rad")
    friction = data.get("friction", DEFAULT_FRICTION)
    if not _number(friction) or not math.isfinite(friction) or friction < 0.0:
        raise _bad(where, "friction", friction, "must be a finite number >= 0")
    out["friction"] = float(friction)
    out["color"] = _vector(where, "color", data.get("color", DEFAULT_COLOR), 4, "r, g, b, a in [0, 1]",
                           lambda x: None if 0.0 <= x <= 1.0 else "must be in [0, 1]")
    return out


def parse_scene(data, source: str = "scene") -> Scene:
    """A :class:`Scene` from the parsed YAML (a mapping with ``objects``); None or {} is empty."""
    if data is None:
        return Scene((), source)
    if not isinstance(data, Mapping):
        raise SceneError(f"{source}: must be a mapping with the key 'objects', got {data!r}")
    for key in data:
        if key not in ("objects", "probe_tip"):
            raise _bad(source, str(key), data[key], "unknown key (known: objects, probe_tip)")
    tip = data.get("probe_tip", {"radius": DEFAULT_PROBE_TIP[0], "length": DEFAULT_PROBE_TIP[1]})
    if not isinstance(tip, Mapping) or set(tip) - {"radius", "length"}:
        raise _bad(source, "probe_tip", tip, "must be a mapping of radius and length (m)")
    tip = (tip.get("radius", DEFAULT_PROBE_TIP[0]), tip.get("length", DEFAULT_PROBE_TIP[1]))
    for v, key in zip(tip, ("radius", "length")):
        if not _number(v) or not math.isfinite(v) or v < 0 or (key == "radius" and v == 0):
            raise _bad(source, f"probe_tip.{key}", v, "must be a finite number > 0 (radius) / >= 0 (length), m")
    items = data.get("objects")
    if items is None:
        items = []
    if isinstance(items, (str, bytes, Mapping)) or not isinstance(items, (list, tuple)):
        raise _bad(source, "objects", items, "must be a list of objects")
    objects, soft = [], []
    seen: dict = {}
    for i, item in enumerate(items):
        where = f"{source}: objects[{i}]"
        if not isinstance(item, Mapping):
            raise SceneError(f"{where}: must be a mapping of {', '.join(_KEYS)}, got {item!r}")
        if isinstance(item.get("name"), str):
            where += f" ({item['name']})"
        if item.get("shape") in SOFT_SHAPES:
            _check_name(where, item.get("name"))
            try:
                obj = soft_object_from_dict(dict(item), where)
            except ValueError as exc:
                raise SceneError(str(exc)) from None
            if obj.name in seen:
                raise _bad(where, "name", obj.name, f"is used twice (also objects[{seen[obj.name]}]; "
                           "names are TF frames)")
            seen[obj.name] = i
            soft.append(obj)
            continue
        for key in item:
            if key not in _KEYS:
                raise _bad(where, str(key), item[key], f"unknown key (known: {', '.join(_KEYS)})")
        for key in _REQUIRED:
            if key not in item:
                raise SceneError(f"{where}: key {key!r} is missing (required: {', '.join(_REQUIRED)})")
        fields = _check_object(item, where)
        if fields["name"] in seen:
            raise _bad(where, "name", fields["name"], f"is used twice (also objects[{seen[fields['name']]}]; "
                       "names are TF frames)")
        seen[fields["name"]] = i
        objects.append(SceneObject(**fields))
    return Scene(tuple(objects), source, tuple(soft), tip)


def load_scene(path: Union[str, os.PathLike]) -> Scene:
    """Read and validate a scene file.  SceneError (a ValueError) names the file, the object,
    the key and the value; OSError if the file cannot be read."""
    import yaml

    path = os.fspath(path)
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SceneError(f"{path}: not valid YAML: {exc}") from None
    return parse_scene(data, path)


def default_scene_path() -> str:
    """config/scene.yaml of the source tree."""
    from ..paths import SOURCE_ROOT

    return os.path.join(SOURCE_ROOT, "config", "scene.yaml")


def as_scene(scene) -> Scene:
    """``scene`` as a Scene: a Scene, a path, a mapping or None/"" (no objects)."""
    if scene is None or (isinstance(scene, str) and not scene):
        return Scene(())
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, Mapping):
        return parse_scene(scene)
    if isinstance(scene, (str, os.PathLike)):
        return load_scene(scene)
    raise TypeError(f"scene must be a Scene, a path, a mapping or None, got {type(scene).__name__}")


# -- PyBullet ------------------------------------------------------------------------------------

def build_scene(scene: Scene, client) -> dict:
    """Create the scene's bodies in a PyBullet client; returns {name: body id}."""
    import pybullet

    bodies = {}
    for o in scene.objects:
        if o.shape == "box":
            half = [s / 2.0 for s in o.size]
            col = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
            vis = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=list(o.color))
        elif o.shape == "cylinder":
            r, h = o.size
            col = client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=r, height=h)
            vis = client.createVisualShape(pybullet.GEOM_CYLINDER, radius=r, length=h, rgbaColor=list(o.color))
        else:  # sphere
            col = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=o.size[0])
            vis = client.createVisualShape(pybullet.GEOM_SPHERE, radius=o.size[0], rgbaColor=list(o.color))
        body = client.createMultiBody(
            baseMass=o.mass,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=list(o.position),
            baseOrientation=client.getQuaternionFromEuler(list(o.orientation_rpy)),
        )
        client.changeDynamics(body, -1, lateralFriction=o.friction, restitution=0.0)
        if o.mass > 0.0:
            # An object at rest for a while (Bullet: ~2 s below its sleeping thresholds) is left out of
            # the physics step until something touches it (a contact wakes it): objects resting on the
            # table cost the 1 ms step ~12 us each otherwise, and crept ~3e-5 m/s.
            client.changeDynamics(body, -1, activationState=pybullet.ACTIVATION_STATE_ENABLE_SLEEPING)
        bodies[o.name] = body
    return bodies


def object_poses(client, bodies: Mapping) -> dict:
    """{name: ((x, y, z), (qx, qy, qz, qw))} of the bodies, in the world (= panda_link0) frame."""
    get = client.getBasePositionAndOrientation
    return {name: get(body) for name, body in bodies.items()}
