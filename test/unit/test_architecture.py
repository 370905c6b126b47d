"""The package's layers (docs/ARCHITECTURE.md): each subpackage imports only from the layers below it."""

import ast
import os

import pytest

from franka_robot_controller_pi.paths import SOURCE_ROOT

PKG_DIR = os.path.join(SOURCE_ROOT, "src", "franka_robot_controller_pi")
# What each folder may import from this package (besides itself, ``paths``, ``ros_timer``
# and the generated msg/srv/cfg).
ALLOWED = {
    "panda": set(),
    "hardware": {"panda"},
    "control": {"panda", "hardware"},
    "controllers": {"panda", "hardware", "control"},
    "robot": {"panda", "hardware", "control"},
    "cli": set(),
    "teleop": {"panda", "controllers"},
    "cartesian": {"panda"},
    "probing": {"panda", "hardware", "control", "controllers", "robot"},
    "sensors": {"panda", "hardware"},
    "evaluation": {"panda", "hardware", "control", "controllers", "robot", "cli", "teleop", "cartesian", "probing",
                   "sensors"},
}
COMMON = {"paths", "ros_timer", "msg", "srv", "cfg"}  # cfg: dynamic_reconfigure's generated <name>Config modules


def _imports(path, subpackage):
    """Top-level names of this package imported by one module (relative and absolute imports)."""
    tree = ast.parse(open(path).read(), path)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level == 0:
                parts = (node.module or "").split(".")
                if parts[0] == "franka_robot_controller_pi":
                    found.add(parts[1] if len(parts) > 1 else node.names[0].name)
            elif node.level == 1:
                found.add(subpackage)
            elif node.level == 2:
                if node.module:
                    found.add(node.module.split(".")[0])
                else:
                    found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "franka_robot_controller_pi" and len(parts) > 1:
                    found.add(parts[1])
    return found


def _modules():
    for sub in sorted(os.listdir(PKG_DIR)):
        folder = os.path.join(PKG_DIR, sub)
        if os.path.isdir(folder) and not sub.startswith("__"):
            for name in sorted(os.listdir(folder)):
                if name.endswith(".py"):
                    yield sub, os.path.join(folder, name)


def test_every_folder_has_a_layer():
    folders = {sub for sub, _ in _modules()}
    assert folders == set(ALLOWED), "a new folder needs its place in ALLOWED and docs/ARCHITECTURE.md"


def test_top_level_holds_no_code_but_the_path_helper_and_the_ros_timer():
    # ros_timer is shared by every layer that runs a timer in ROS time (robot, control, cartesian)
    top = {n for n in os.listdir(PKG_DIR) if n.endswith(".py")}
    assert top == {"__init__.py", "paths.py", "ros_timer.py"}


def _label(value):
    return os.path.relpath(value, PKG_DIR) if "/" in str(value) else value


@pytest.mark.parametrize("sub,path", list(_modules()), ids=_label)
def test_imports_point_down(sub, path):
    bad = _imports(path, sub) - ALLOWED[sub] - COMMON - {sub}
    assert not bad, f"{os.path.relpath(path, PKG_DIR)} imports {sorted(bad)}: not below the {sub} layer"


def test_the_check_sees_a_wrong_import(tmp_path):
    bad = tmp_path / "x.py"
    bad.write_text("from ..robot.sim_node import main\nfrom franka_robot_controller_pi.teleop import cli\n")
    assert _imports(str(bad), "panda") == {"robot", "teleop"}
