"""Every shell command block of README.md resolves as written (issue 15 item 2: the README's
``teleop_cmd ...`` lines gave "exec: teleop_cmd: not found").

Running every block would take minutes and a robot; instead each command is checked as far as
it can be without running it: the executable exists on the PATH the built environment gives
(``source ./env.sh``), ``make`` targets exist, launch files exist, declare the arguments given
and load (``roslaunch --nodes``), this package's tools accept their arguments (parsed and
planned as the tool would), message types and their YAML exist and fill.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
README = os.path.join(ROOT, "README.md")
PKG = "franka_robot_controller_pi"
#: The README's own catkin workspace (``~/catkin_ws``) is checked against the one make builds.
WORKSPACE = os.path.join(ROOT, ".ws")


def shell_blocks() -> list[str]:
    text = open(README, encoding="utf-8").read()
    return re.findall(r"^```sh\n(.*?)^```", text, re.S | re.M)


def commands(block: str) -> list[list[str]]:
    """Each simple command of a block as argv (comments dropped, split at && ; |)."""
    out = []
    for line in block.splitlines():
        line = re.sub(r"\$\([^)]*\)", "SUBSTITUTED", line)  # $(which python3): a word
        words = shlex.split(line, comments=True)
        current: list[str] = []
        for w in words + ["&&"]:
            if w in ("&&", ";", "|", "||"):
                if current:
                    out.append(current)
                current = []
            else:
                current.append(w)
    return out


@pytest.fixture(scope="module")
def env_path() -> str:
    """PATH in a shell that ran ``source ./env.sh``."""
    res = subprocess.run(["bash", "-c", 'source ./env.sh >/dev/null && printf %s "$PATH"'], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    return res.stdout


def _make_targets() -> set:
    text = open(os.path.join(ROOT, "Makefile"), encoding="utf-8").read()
    return set(re.findall(r"^([A-Za-z][\w-]*):", text, re.M))


def _launch_args(path: str) -> set:
    return {a.get("name") for a in ET.parse(path).getroot().findall("arg")}


def _check_tool(name: str, args: list[str], cwd: str) -> None:
    """This package's tools: the arguments parse and make a plan, as the tool itself would."""
    from franka_robot_controller_pi.cli import cm_cli, spawner
    from franka_robot_controller_pi.teleop import cli as teleop

    old = os.getcwd()
    os.chdir(cwd)
    try:
        if name in ("teleop_cmd", "teleop_cmd_vel"):
            build, plan = ((teleop.build_position_parser, teleop.plan_position) if name == "teleop_cmd"
                           else (teleop.build_velocity_parser, teleop.plan_velocity))
            ours, _ros = teleop.split_ros_args(args)
            assert plan(build().parse_args(ours)) is not None, f"{name} {' '.join(args)}: starts the menu"
        elif name == "controller_manager":
            cm_cli.build_parser().parse_args(args)
        elif name == "spawner":
            spawner.build_parser().parse_args(args)
        else:
            raise AssertionError(f"the README runs {name}, which this test does not know how to check")
    except SystemExit as exc:
        raise AssertionError(f"{name} {' '.join(args)}: refused by its argument parser ({exc})") from None
    except (ValueError, OSError) as exc:  # TeleopInputError, CommandFileError, a missing file
        raise AssertionError(f"{name} {' '.join(args)}: refused: {exc}") from None
    finally:
        os.chdir(old)


def _vpath(path: str, cwd: str) -> str:
    # The README's workspace route: the clone in ~/src, the workspace in ~/catkin_ws; here, the
    # repository itself and the workspace make setup built.
    path = path.replace("~/catkin_ws", WORKSPACE).replace("~/src", _clone_parent())
    return os.path.normpath(os.path.join(cwd, os.path.expanduser(path)))


def _clone_parent() -> str:
    """A folder standing for the README's ~/src: it holds the clone, franka_robot_controller_pi."""
    parent = os.path.join(WORKSPACE, "readme-src")
    os.makedirs(parent, exist_ok=True)
    link = os.path.join(parent, PKG)
    if not os.path.islink(link):
        os.symlink(ROOT, link)
    return parent


def _package_file(pkg: str, name: str, path: str):
    """``name`` below package ``pkg`` of the built environment, as roslaunch finds it."""
    res = subprocess.run(["rospack", "find", pkg], capture_output=True, text=True, env=dict(os.environ, PATH=path))
    assert res.returncode == 0, f"no package {pkg}: {res.stderr}"
    for folder, _, files in os.walk(res.stdout.strip(), followlinks=True):
        if name in files:
            return os.path.join(folder, name)
    return None


class Checker:
    def __init__(self, path: str):
        self.path = path
        self.cwd = ROOT

    def check(self, argv: list[str]) -> None:
        head, *rest = argv
        if head == "sudo":
            return self.check(rest)
        if head == "cd":
            target = _vpath(rest[0], self.cwd)
            assert os.path.isdir(target), f"cd {rest[0]}: no such directory"
            self.cwd = target
            return
        if head in ("source", "."):
            assert os.path.isfile(_vpath(rest[0], self.cwd)), f"source {rest[0]}: no such file"
            return
        if head.startswith("./") or "/" in head:
            exe = _vpath(head, self.cwd)
            assert os.path.isfile(exe) and os.access(exe, os.X_OK), f"{head}: not an executable file"
            if os.path.basename(exe) == "env.sh" and rest:
                return self.check(rest)
            return
        found = shutil.which(head, path=self.path)
        assert found, f"{head}: not found on the PATH of the built environment"
        getattr(self, "_" + head.replace("-", "_"), lambda args, found: self._tool(head, args, found))(rest, found)

    def _tool(self, name, args, found):
        if os.path.realpath(found).startswith(os.path.join(ROOT, "scripts") + os.sep):
            _check_tool(name, args, self.cwd)
        elif name not in ("catkin_make", "git"):
            raise AssertionError(f"the README runs {name}, which this test does not know how to check")

    def _git(self, args, found):
        assert args[0] == "clone" and args[-1] == PKG, "clone into a directory named as the package"

    def _make(self, args, found):
        missing = set(args) - _make_targets()
        assert not missing, f"make: no target {sorted(missing)}"

    def _python3(self, args, found):
        if args and args[0].endswith(".py"):  # one of the repository's scripts: it runs here
            path = _vpath(args[0], self.cwd)
            assert os.path.isfile(path), f"python3 {args[0]}: no such file"
            res = subprocess.run([sys.executable, path, *args[1:]], capture_output=True, text=True, timeout=300,
                                 env=dict(os.environ, PATH=self.path))
            assert res.returncode == 0, f"python3 {args[0]}: exit {res.returncode}: {res.stdout}{res.stderr}"
            return
        assert args[:4] == ["-m", "pip", "install", "-r"], args
        assert os.path.isfile(_vpath(args[4], self.cwd)), f"pip install -r {args[4]}: no such file"

    def _roslaunch(self, args, found):
        pkg, launch, *launch_args = args
        path = os.path.join(ROOT, "launch", launch) if pkg == PKG else _package_file(pkg, launch, self.path)
        assert path and os.path.isfile(path), f"no launch file {launch} in {pkg}"
        given = {a.split(":=", 1)[0] for a in launch_args}
        assert given <= _launch_args(path), f"{launch} does not declare {sorted(given - _launch_args(path))}"
        res = subprocess.run(["roslaunch", "--nodes", pkg, launch, *launch_args], capture_output=True, text=True,
                             timeout=120, env=dict(os.environ, PATH=self.path))
        assert res.returncode == 0 and "/franka_control" in res.stdout, res.stdout + res.stderr

    def _rosrun(self, args, found):
        pkg, script, *tool_args = args
        if pkg != PKG:  # another package's executable (controller_manager's): found as rosrun finds it
            import roslib.packages

            nodes = roslib.packages.find_node(pkg, script)
            assert len(nodes) == 1, f"rosrun {pkg} {script}: found {nodes}"
            return
        path = os.path.join(ROOT, "scripts", script)
        assert os.path.isfile(path) and os.access(path, os.X_OK), f"rosrun: no executable scripts/{script}"
        _check_tool(script, tool_args, self.cwd)

    def _rosservice(self, args, found):
        """rosservice call /franka_control/<name> "<request as YAML>": the request fills the type."""
        import genpy.message
        import roslib.message
        import yaml

        from franka_robot_controller_pi.robot import franka_services

        assert args[0] == "call", args
        service, data = args[1], args[2]
        ns, _, name = service.rpartition("/")
        assert ns == franka_services.DEFAULT_NAMESPACE, service
        if name == franka_services.ApplyWrenchService.NAME:  # the simulator's own service
            type_name = "franka_robot_controller_pi/ApplyWrench"
        else:
            assert name in franka_services.SERVICE_NAMES, service
            type_name = "franka_msgs/" + franka_services._commands(None)[name][0]
        cls = roslib.message.get_service_class(type_name)._request_class
        genpy.message.fill_message_args(cls(), [yaml.safe_load(data)])

    def _rostopic(self, args, found):
        import genpy.message
        import roslib.message
        import yaml

        assert args[0] == "pub", args
        words = [a for a in args[1:] if not a.startswith("-")]
        topic, type_name, data = words
        assert topic.startswith("/"), topic
        cls = roslib.message.get_message_class(type_name)
        assert cls is not None, f"no message type {type_name}"
        genpy.message.fill_message_args(cls(), [yaml.safe_load(data)])


BLOCKS = shell_blocks()


def test_the_readme_has_its_first_two_commands():
    assert commands(BLOCKS[0])[:2] == [["make", "demo"], ["make", "test"]]


@pytest.mark.parametrize("index", range(len(BLOCKS)), ids=lambda i: f"block{i + 1}")
def test_every_command_of_the_block_resolves(index, env_path):
    checker = Checker(env_path)
    for argv in commands(BLOCKS[index]):
        checker.check(argv)


def test_the_checker_catches_what_does_not_run(env_path):
    checker = Checker(env_path)
    for bad in (["teleop_command", "--joint", "1"], ["./env.sh", "rosrun", PKG, "teleop_cmd", "--frobnicate"],
                ["make", "nothing"], ["rosrun", PKG, "teleop_cmd", "--joint", "1"],
                ["roslaunch", PKG, "joint_position_controller.launch", "no_such_arg:=1"],
                ["rostopic", "pub", "-1", "/x", "std_msgs/NoSuchType", "{}"]):
        with pytest.raises(AssertionError):
            checker.check(bad)


def test_menus_in_the_readme_are_the_tools_menus():
    """Issue 15 item 6: the README offered teleop_cmd's menu for teleop_cmd_vel."""
    from franka_robot_controller_pi.teleop.menu import POSITION_MENU, VELOCITY_MENU

    text = open(README, encoding="utf-8").read()
    for tool, menu in (("teleop_cmd", POSITION_MENU), ("teleop_cmd_vel", VELOCITY_MENU)):
        line = re.search(rf"^- `{tool}`'s menu[^:]*: (.*)$", text, re.M)
        assert line, f"the README does not describe {tool}'s menu"
        documented = re.findall(r"(?:^|, )(\w) ", line.group(1))
        offered = re.findall(r"^\s+(\w) (?:for|to)", menu, re.M)
        assert documented == offered, f"{tool}: README {documented}, menu {offered}"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__]))
