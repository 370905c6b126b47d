"""The controller manager core (ros_control's cm_test cases and this project's additions)."""

from __future__ import annotations

import logging
import threading
import time

import numpy as np
import pytest

from franka_robot_controller_pi.control.controller_interface import ControllerState
from franka_robot_controller_pi.control.controller_manager import (
    BEST_EFFORT,
    STRICT,
    ClaimedResources,
    ControllerLoadError,
    ControllerManager,
    ControllerStateInfo,
    ControllerSwitchError,
    ControllerUnloadError,
    ReloadLibrariesError,
    ResourceConflictError,
    Result,
)
from franka_robot_controller_pi.control.node_handle import FakeNodeHandle
from franka_robot_controller_pi.control.plugins import PluginRegistry
from franka_robot_controller_pi.hardware.fake_hw import FakeRobotHW
from franka_robot_controller_pi.hardware.hardware_interface import (
    EFFORT_JOINT_INTERFACE,
    POSITION_JOINT_INTERFACE,
    VELOCITY_JOINT_INTERFACE,
)
from franka_robot_controller_pi.panda.limits import JOINT_NAMES, START_POSE

from cm_test_controllers import PLUGIN_XML, LoopThread

LOGGER = "franka_robot_controller_pi.control.controller_manager"
DT = 0.001

TYPES = {
    "pos": "PositionController",
    "pos2": "PositionController",
    "vel": "VelocityController",
    "eff": "EffortController",
    "pos_eff": "PositionEffortController",
    "pos_vel": "PositionVelocityController",
    "state": "StateController",
    "state2": "StateController",
    "multi": "MultiInterfaceController",
    "optional": "OptionalModelController",
    "no_iface": "MissingInterfaceController",
    "no_res": "MissingResourceController",
    "init_fault": "InitFaultController",
    "init_refuse": "InitRefuseController",
    "start_fault": "StartFaultController",
    "stop_fault": "StopFaultController",
    "update_fault": "UpdateFaultController",
    "not_ctrl": "NotAController",
    "bad_import": "BadImport",
    "partial": "PositionController",
}


def make_params():
    params = {f"/{n}/type": f"cm_test/{t}" for n, t in TYPES.items()}
    params["/unknown_type/type"] = "cm_test/NoSuchType"
    params["/update_fault/fail_after"] = 3
    params["/partial/joints"] = list(JOINT_NAMES[:3])
    params["/pos/offset"] = 0.05
    params["/vel/velocity"] = 0.1
    return params


class Rig:
    """A manager on ideal hardware, with a manual clock for pumping cycles."""

    def __init__(self, model=None, default_switch_timeout=2.0):
        self.hw = FakeRobotHW(model=model)
        self.nh = FakeNodeHandle("/", make_params())
        self.registry = PluginRegistry([PLUGIN_XML], discover=False)
        self.cm = ControllerManager(self.hw, self.nh, self.registry, default_switch_timeout=default_switch_timeout)
        self.t = 0.0

    def cycle(self, n=1):
        for _ in range(n):
            self.hw.read(self.t, DT)
            self.cm.update(self.t, DT)
            self.hw.write(self.t, DT)
            self.t += DT

    def load(self, *names):
        for n in names:
            r = self.cm.load_controller(n)
            assert r.ok, r.message

    def switch(self, start=(), stop=(), strictness=STRICT, start_asap=False, timeout=0.0, limit=10.0) -> Result:
        """switch_controller from a service thread while this thread pumps the loop."""
        box = {}
        t = threading.Thread(
            target=lambda: box.setdefault("r", self.cm.switch_controller(list(start), list(stop), strictness,
                                                                           start_asap, timeout)))
        t.start()
        end = time.monotonic() + limit
        while t.is_alive():
            assert time.monotonic() < end, "switch_controller did not return"
            self.cycle()
            t.join(0.0005)
        return box["r"]

    def ctrl(self, name):
        return self.cm.get_controller(name)

    def state(self, name):
        return self.ctrl(name).state


@pytest.fixture
def rig():
    return Rig()


def cm_errors(caplog):
    return [r for r in caplog.records if r.name == LOGGER and r.levelno >= logging.ERROR]


# -- loading ----------
def test_load_reports_state_type_and_claims(rig):
    r = rig.cm.load_controller("pos")
    assert r == Result(True, "loaded controller 'pos'") and r
    [info] = rig.cm.list_controllers()
    assert info == ControllerStateInfo(
        name="pos", state="initialized", type="cm_test/PositionController",
        claimed_resources=(ClaimedResources(POSITION_JOINT_INTERFACE, tuple(JOINT_NAMES)),),
    )
    hw_iface, resources = info.claimed_resources[0]  # unpacks as (hardware_interface, resources)
    assert hw_iface == POSITION_JOINT_INTERFACE and resources[0] == "panda_joint1"


def test_read_only_controller_lists_its_interfaces_and_claims_no_resource(rig):
    # As ros_control: every interface a controller uses is listed, a state interface with no
    # resources (issue 15: `controller_manager list` showed nothing for franka_state_controller).
    rig.load("state")
    assert rig.cm.list_controllers()[0].claimed_resources == (
        ClaimedResources("hardware_interface::JointStateInterface", ()),
        ClaimedResources("franka_hw::FrankaStateInterface", ()),
    )


def test_list_keeps_load_order(rig):
    rig.load("vel", "state", "pos")
    assert [c.name for c in rig.cm.list_controllers()] == ["vel", "state", "pos"]


@pytest.mark.parametrize(
    "name,words",
    [
        ("unknown_type", ["unknown controller type 'cm_test/NoSuchType'"]),
        ("no_type_param", ["parameter /no_type_param/type is not set"]),
        ("no_iface", ["test::FooInterface"]),
        ("no_res", ["panda_joint8"]),
        ("multi", ["franka_hw::FrankaModelInterface"]),
        ("init_fault", ["init failed", "RuntimeError: init exploded on purpose"]),
        ("init_refuse", ["init failed", "parameter gains is missing"]),
        ("not_ctrl", ["not a ControllerBase subclass", "cm_test_plugins.xml"]),
        ("bad_import", ["cannot import module 'cm_test_no_such_module'", "cm_test_plugins.xml"]),
        ("", ["invalid controller name"]),
        ("a b", ["invalid controller name"]),
    ],
)
def test_load_failures_say_why_in_one_line(rig, caplog, name, words):
    with caplog.at_level(logging.DEBUG, logger=LOGGER):
        r = rig.cm.load_controller(name)
    assert not r.ok
    for w in words:
        assert w in r.message, r.message
    errors = cm_errors(caplog)
    assert len(errors) == 1 and "\n" not in errors[0].getMessage() and r.message in errors[0].getMessage()
    assert rig.cm.list_controllers() == []  # the controller is not kept
    for iface in (rig.hw.position_interface, rig.hw.velocity_interface, rig.hw.effort_interface):
        assert iface.get_claims() == set()  # claims of a failed init do not leak into the next


def test_load_twice_fails(rig):
    rig.load("pos")
    r = rig.cm.load_controller("pos")
    assert not r.ok and "already loaded" in r.message
    assert len(rig.cm.list_controllers()) == 1


def test_multi_interface_controller_with_every_interface(rig):
    rig = Rig(model=True)
    rig.load("multi")
    # Every interface is listed (as ros_control); state and model interfaces claim no resource.
    assert rig.cm.list_controllers()[0].claimed_resources == (
        ClaimedResources(POSITION_JOINT_INTERFACE, tuple(JOINT_NAMES)),
        ClaimedResources("franka_hw::FrankaStateInterface", ()),
        ClaimedResources("franka_hw::FrankaModelInterface", ()),
    )


def test_optional_interface_may_be_missing(rig):
    rig.load("optional")
    assert rig.state("optional") == ControllerState.INITIALIZED


def test_raising_variant_raises_typed_errors(rig):
    with pytest.raises(ControllerLoadError, match="not set"):
        rig.cm.load("no_type_param")
    with pytest.raises(ControllerUnloadError):
        rig.cm.unload("pos")
    with pytest.raises(ControllerSwitchError):
        rig.cm.switch(["pos"], [], STRICT)
    rig.load("pos", "pos2")
    with pytest.raises(ResourceConflictError):
        rig.cm.switch(["pos", "pos2"], [], STRICT)


# -- unloading ----------
def test_unload_unloaded_fails(rig, caplog):
    r = rig.cm.unload_controller("pos")
    assert not r.ok and "not loaded" in r.message and len(cm_errors(caplog)) == 1


def test_unload_running_fails_then_works_once_stopped(rig):
    rig.load("pos")
    assert rig.switch(["pos"]).ok
    r = rig.cm.unload_controller("pos")
    assert not r.ok and "running" in r.message and rig.state("pos") == "running"
    assert rig.switch(stop=["pos"]).ok
    assert rig.cm.unload_controller("pos").ok
    assert rig.cm.list_controllers() == [] and rig.cm.unload_controller("pos").ok is False


def test_unload_shuts_down_the_controller_node_handle(rig):
    rig.load("pos")
    nh = rig.cm._controllers["pos"].nh
    called = threading.Event()
    nh.shutdown = called.set
    assert rig.cm.unload_controller("pos").ok and called.is_set()


# -- switching ----------
def test_strict_start_and_stop(rig):
    rig.load("pos", "state")
    r = rig.switch(["pos", "state"])
    assert r.ok, r.message
    assert rig.cm.running_names() == ["pos", "state"]
    assert rig.hw.switch_calls == [(["pos", "state"], [])]
    pos = rig.ctrl("pos")
    assert pos.calls[0][0] == "starting"
    rig.cycle(10)
    assert pos.updates >= 10 and pos.last_period == DT
    assert rig.switch(stop=["pos"]).ok
    assert rig.state("pos") == "stopped" and rig.cm.running_names() == ["state"]
    assert [c[0] for c in pos.calls] == ["starting", "stopping"]
    assert rig.hw.switch_calls[-1] == ([], ["pos"])


def test_switch_is_applied_between_updates_starting_before_first_update(rig):
    rig.load("pos")
    assert rig.switch(["pos"]).ok
    pos = rig.ctrl("pos")
    starting_time = pos.calls[0][1]
    n_before = pos.updates
    rig.cycle()
    assert pos.updates == n_before + 1 and starting_time <= rig.t


@pytest.mark.parametrize(
    "start,stop,words",
    [
        (["nope"], [], "cannot start 'nope': it is not loaded"),
        ([], ["nope"], "cannot stop 'nope': it is not loaded"),
        ([], ["state"], "cannot stop 'state': it is initialized, not running"),
        (["pos"], [], "cannot start 'pos': it is already running"),
        (["state", "nope"], [], "'nope'"),
    ],
)
def test_strict_failures_change_nothing(rig, caplog, start, stop, words):
    rig.load("pos", "state")
    assert rig.switch(["pos"]).ok
    calls = list(rig.hw.switch_calls)
    r = rig.switch(start, stop, STRICT)
    assert not r.ok and words in r.message and "STRICT" in r.message
    assert rig.cm.running_names() == ["pos"] and rig.hw.switch_calls == calls and not rig.cm.has_pending_switch
    assert len(cm_errors(caplog)) == 1


def test_best_effort_does_what_it_can(rig, caplog):
    rig.load("pos", "state", "vel")
    assert rig.switch(["pos"]).ok
    with caplog.at_level(logging.INFO, logger=LOGGER):
        r = rig.switch(["state", "nope", "pos"], ["vel", "ghost"], BEST_EFFORT)
    assert r.ok, r.message
    assert "skipped" in r.message and "'nope'" in r.message and "'ghost'" in r.message
    assert r.message.endswith("(skipped: cannot stop 'vel': it is initialized, not running; cannot stop 'ghost': "
                              "it is not loaded; cannot start 'nope': it is not loaded; cannot start 'pos': it is "
                              "already running)"), r.message
    assert rig.cm.running_names() == ["pos", "state"]
    assert rig.hw.switch_calls[-1] == (["state"], [])
    assert cm_errors(caplog) == []
    skips = [r for r in caplog.records if r.name == LOGGER and "skipping" in r.getMessage()]
    assert len(skips) == 4


def test_best_effort_with_nothing_left_is_ok_and_does_nothing(rig):
    rig.load("pos")
    r = rig.switch(["nope"], [], BEST_EFFORT)
    assert r.ok and "nothing to switch" in r.message and rig.hw.switch_calls == []


def test_strictness_zero_warns_and_means_best_effort(rig, caplog):
    rig.load("pos")
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        r = rig.switch(["pos", "nope"], [], 0)
    assert r.ok and rig.cm.running_names() == ["pos"]
    warnings = [r for r in caplog.records if r.name == LOGGER and r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "strictness 0" in warnings[0].getMessage()


@pytest.mark.parametrize("strictness", [3, -1, 1.5, "2", True])
def test_invalid_strictness_is_refused(rig, strictness):
    rig.load("pos")
    r = rig.switch(["pos"], [], strictness)
    assert not r.ok and "strictness" in r.message and rig.cm.running_names() == []


@pytest.mark.parametrize("strictness", [STRICT, BEST_EFFORT])
def test_name_in_both_lists_always_fails(rig, strictness):
    rig.load("pos", "state")
    assert rig.switch(["pos"]).ok
    r = rig.switch(["pos", "state"], ["pos"], strictness)
    assert not r.ok and "both the start and the stop list" in r.message
    assert rig.cm.running_names() == ["pos"]


def test_numpy_integer_strictness_is_accepted(rig):
    rig.load("pos")
    assert rig.switch(["pos"], [], np.int32(STRICT)).ok


def test_names_must_be_lists(rig):
    rig.load("pos")
    r = rig.cm.switch_controller("pos", [], STRICT)
    assert not r.ok and "not a single string" in r.message


@pytest.mark.parametrize("timeout", [-1.0, float("nan"), float("inf"), "soon"])
def test_invalid_timeout_is_refused(rig, timeout):
    rig.load("pos")
    r = rig.cm.switch_controller(["pos"], [], STRICT, False, timeout)
    assert not r.ok and "timeout" in r.message and not rig.cm.has_pending_switch



@pytest.mark.parametrize("timeout", [1e308, 1e10, 600.001])
def test_huge_timeout_is_refused_before_anything_is_queued(rig, timeout):
    """Issue 14 item 5: timeout 1e308 passed validation, overflowed the wait after the request was
    queued, and the answer said ok false although the switch then happened."""
    rig.load("pos")
    r = rig.switch(["pos"], [], STRICT, False, timeout)
    assert not r.ok and "timeout" in r.message and "[0, 600]" in r.message
    rig.cycle(5)
    assert rig.state("pos") != "running" and not rig.cm.has_pending_switch


def test_longest_timeout_is_accepted(rig):
    rig.load("pos")
    r = rig.switch(["pos"], [], STRICT, False, 600.0)
    assert r.ok and rig.state("pos") == "running"


def test_an_interrupted_wait_never_leaves_the_switch_queued(rig, monkeypatch):
    """Whatever ends the wait (here an exception), the request is withdrawn before the call
    returns: it is not applied later behind the caller's back."""
    rig.load("pos")

    def broken_wait(self, timeout=None):
        raise OverflowError("timeout value is too large")

    monkeypatch.setattr(threading.Event, "wait", broken_wait)
    with pytest.raises(OverflowError):
        rig.cm.switch(["pos"], [], STRICT, False, 1.0)
    monkeypatch.undo()
    rig.cycle(5)
    assert rig.state("pos") != "running" and not rig.cm.has_pending_switch


@pytest.mark.parametrize("lists", [(["pos", "pos"], []), ([], ["pos", "pos"])])
@pytest.mark.parametrize("strictness", [STRICT, BEST_EFFORT])
def test_a_name_given_twice_is_refused(rig, lists, strictness):
    """Issue 14 item 6: a duplicate in start_controllers was accepted silently."""
    rig.load("pos")
    start, stop = lists
    if stop:
        assert rig.switch(["pos"], []).ok
    r = rig.switch(start, stop, strictness)
    assert not r.ok and "'pos' twice" in r.message


# -- conflicts ----------
@pytest.mark.parametrize("strictness", [STRICT, BEST_EFFORT])
def test_conflict_between_two_controllers(rig, caplog, strictness):
    rig.load("pos", "pos2")  # conflicting controllers may be loaded together...
    r = rig.switch(["pos", "pos2"], [], strictness)  # ...never run together
    assert not r.ok and "resource conflict" in r.message and "'pos'" in r.message and "'pos2'" in r.message
    assert "panda_joint1" in r.message
    assert rig.cm.running_names() == [] and rig.hw.switch_calls == []
    assert rig.switch(["pos"]).ok
    r = rig.switch(["pos2"], [], strictness)
    assert not r.ok and rig.cm.running_names() == ["pos"]
    assert len(cm_errors(caplog)) == 2


def test_replacing_a_controller_in_one_switch_is_checked_on_the_result(rig):
    rig.load("pos", "vel")
    assert rig.switch(["pos"]).ok
    r = rig.switch(["vel"], ["pos"])
    assert r.ok, r.message
    assert rig.cm.running_names() == ["vel"]
    assert rig.hw.switch_calls[-1] == (["vel"], ["pos"])
    assert rig.hw.joint_modes() == [VELOCITY_JOINT_INTERFACE] * 7


def test_position_and_effort_in_two_controllers_conflict(rig):
    rig.load("pos", "eff")
    r = rig.switch(["pos", "eff"])
    assert not r.ok and "two controllers" in r.message


@pytest.mark.parametrize(
    "name,ok,words",
    [
        ("pos_vel", False, "PositionJointInterface and VelocityJointInterface"),
        ("partial", False, "3 of the 7"),
        ("pos_eff", True, ""),
    ],
)
def test_conflicts_inside_one_controller(rig, name, ok, words):
    rig.load(name)  # loading is fine; the conflict is refused at start
    r = rig.switch([name])
    assert r.ok is ok and words in r.message, r.message
    assert rig.cm.running_names() == ([name] if ok else [])


def test_prepare_switch_refusal(rig, caplog):
    rig.load("pos")
    rig.hw.prepare_result = "the arm is in reflex mode"
    r = rig.switch(["pos"])
    assert not r.ok and "the arm is in reflex mode" in r.message
    assert not rig.cm.has_pending_switch and rig.hw.switch_calls == [] and len(cm_errors(caplog)) == 1


def test_do_switch_raising_starts_nothing(rig):
    rig.load("pos")

    def boom(start, stop):
        raise RuntimeError("mode change failed")

    rig.hw.do_switch = boom
    r = rig.switch(["pos"])
    assert not r.ok and "mode change failed" in r.message and rig.state("pos") == "initialized"


# -- start_asap and timeouts ----------
def test_start_asap_returns_at_once_and_applies_at_next_update(rig):
    rig.load("pos")
    r = rig.cm.switch_controller(["pos"], [], STRICT, True, 0.0)  # no loop running
    assert r.ok and "queued" in r.message
    assert rig.cm.has_pending_switch and rig.state("pos") == "initialized"
    rig.cycle()
    assert rig.state("pos") == "running" and not rig.cm.has_pending_switch
    assert rig.ctrl("pos").updates == 1


def test_start_asap_not_applied_in_time_is_withdrawn_by_the_next_call(caplog):
    rig = Rig(default_switch_timeout=0.2)
    rig.load("pos", "state")
    assert rig.cm.switch_controller(["pos"], [], STRICT, True, 0.0).ok
    t0 = time.monotonic()
    r = rig.cm.load_controller("vel")  # waits for the queued switch, bounded by its deadline
    assert r.ok and time.monotonic() - t0 < 10.0  # bounded by the 0.2 s deadline, not a hang
    assert not rig.cm.has_pending_switch
    rig.cycle(5)
    assert rig.state("pos") == "initialized" and rig.hw.switch_calls == []
    assert any("withdrawn" in e.getMessage() for e in cm_errors(caplog))


def test_start_asap_expired_in_the_loop_is_not_applied(caplog):
    rig = Rig()
    rig.load("pos")
    assert rig.cm.switch_controller(["pos"], [], STRICT, True, 0.05).ok
    rig.cm._pending.deadline = time.monotonic() - 1.0  # as if the loop were paused past the deadline
    rig.cycle(3)
    assert rig.state("pos") == "initialized" and rig.hw.switch_calls == []
    assert len([e for e in cm_errors(caplog) if "withdrawn" in e.getMessage()]) == 1


def test_switch_timeout_without_a_loop_fails_in_bound_and_is_never_applied(rig, caplog):
    rig.load("pos")
    t0 = time.monotonic()
    r = rig.cm.switch_controller(["pos"], [], STRICT, False, 0.2)
    elapsed = time.monotonic() - t0
    assert not r.ok and 0.2 <= elapsed < 10.0, elapsed  # waited for the bound, and did not hang
    assert "not applied" in r.message and "withdrawn" in r.message and "0.2 s" in r.message
    assert len(cm_errors(caplog)) == 1
    rig.cycle(20)
    assert rig.state("pos") == "initialized" and rig.hw.switch_calls == [] and rig.ctrl("pos").calls == []


def test_timeout_zero_means_the_default_bound():
    rig = Rig(default_switch_timeout=0.3)
    rig.load("pos")
    t0 = time.monotonic()
    r = rig.cm.switch_controller(["pos"], [], STRICT, False, 0.0)
    assert not r.ok and 0.3 <= time.monotonic() - t0 < 10.0 and "0.3 s" in r.message


def test_switch_with_a_real_loop_thread(rig):
    rig.load("pos", "vel", "state")
    with LoopThread(rig.cm, rig.hw) as loop:
        for _ in range(5):
            assert rig.cm.switch_controller(["pos", "state"], [], STRICT, False, 2.0).ok
            assert rig.cm.switch_controller(["vel"], ["pos"], STRICT, False, 2.0).ok
            assert rig.cm.switch_controller([], ["vel", "state"], STRICT, False, 2.0).ok
        loop.wait_cycles(5)
    assert rig.cm.running_names() == []
    assert len(rig.hw.switch_calls) == 15


def test_default_timeout_must_be_positive():
    with pytest.raises(ValueError):
        ControllerManager(FakeRobotHW(), FakeNodeHandle(), PluginRegistry(discover=False), default_switch_timeout=0)


# -- faults ----------
def test_exception_in_starting_aborts_and_holds(rig, caplog):
    rig.load("state", "start_fault")
    r = rig.switch(["state", "start_fault"])
    assert not r.ok and "start_fault" in r.message and "starting exploded on purpose" in r.message
    assert rig.state("start_fault") == "aborted" and rig.state("state") == "running"
    assert [c[0] for c in rig.ctrl("start_fault").calls] == ["starting", "aborting"]
    assert len(rig.hw.hold_calls) == 1
    assert rig.hw.hold_calls[0][0].hardware_interface == POSITION_JOINT_INTERFACE
    tracebacks = [e for e in cm_errors(caplog) if e.exc_info]
    assert len(tracebacks) == 1 and "starting" in tracebacks[0].getMessage()


def test_exception_in_update_aborts_only_that_controller(rig, caplog):
    rig.load("state", "update_fault")
    assert rig.switch(["state", "update_fault"]).ok
    caplog.clear()
    rig.hw.position_command[:] = 99.0  # a wild command the hold must replace
    rig.cycle(200)
    bad, good = rig.ctrl("update_fault"), rig.ctrl("state")
    assert bad.state == "aborted" and bad.updates == 3
    assert [c[0] for c in bad.calls] == ["starting", "aborting"]  # stopping is not called
    assert good.state == "running" and good.updates >= 200
    assert rig.cm.running_names() == ["state"]
    assert len(rig.hw.hold_calls) == 1
    np.testing.assert_allclose(rig.hw.position_command, rig.hw.q)
    np.testing.assert_allclose(rig.hw.q, START_POSE)
    records = [r for r in caplog.records if r.name == LOGGER]
    assert len(records) == 1 and records[0].exc_info is not None  # the traceback, once in 200 cycles
    assert "update_fault" in records[0].getMessage() and "ZeroDivisionError" in records[0].getMessage()
    assert rig.cm.list_controllers()[1].state == "aborted"


def test_aborted_controller_can_be_restarted_or_unloaded(rig):
    rig.load("update_fault")
    assert rig.switch(["update_fault"]).ok
    rig.cycle(5)
    assert rig.state("update_fault") == "aborted"
    r = rig.switch(stop=["update_fault"])  # not running: STRICT refuses stopping it
    assert not r.ok and "aborted, not running" in r.message
    bad = rig.ctrl("update_fault")
    bad.fail_after = 10**9  # "fixed"
    assert rig.switch(["update_fault"]).ok  # restarted by a switch
    assert rig.state("update_fault") == "running"
    assert [c[0] for c in bad.calls] == ["starting", "aborting", "starting"]
    bad.fail_after = 0  # broken again
    rig.cycle(1)
    assert rig.state("update_fault") == "aborted"
    assert rig.cm.unload_controller("update_fault").ok


def test_exception_in_stopping_aborts(rig, caplog):
    rig.load("stop_fault")
    assert rig.switch(["stop_fault"]).ok
    r = rig.switch(stop=["stop_fault"])
    assert not r.ok and "stopping exploded on purpose" in r.message
    assert rig.state("stop_fault") == "aborted" and rig.cm.running_names() == []
    assert len(rig.hw.hold_calls) == 1


def test_fault_without_a_hold_callback(caplog):
    rig = Rig()
    rig.hw.hold_position = None  # hardware without the hook
    rig.load("update_fault")
    assert rig.switch(["update_fault"]).ok
    rig.cycle(10)
    assert rig.state("update_fault") == "aborted"


def test_update_logs_nothing_when_nothing_changes(rig, caplog):
    rig.load("pos", "state")
    assert rig.switch(["pos", "state"]).ok
    caplog.clear()
    with caplog.at_level(logging.DEBUG):
        rig.cycle(500)
    assert caplog.records == []


# -- stop_all ----------
def test_stop_all_stops_everything_and_returns_names(rig):
    rig.load("pos", "state", "vel")
    assert rig.switch(["state", "pos"]).ok
    names = rig.cm.stop_all(rig.t)
    assert names == ["pos", "state"] and rig.cm.running_names() == []
    assert rig.state("pos") == rig.state("state") == "stopped" and rig.state("vel") == "initialized"
    assert rig.hw.switch_calls[-1] == ([], ["pos", "state"])
    assert rig.cm.stop_all(rig.t) == []
    assert rig.switch(names).ok and rig.cm.running_names() == ["pos", "state"]  # recovery restarts them


def test_stop_all_commanding_only_keeps_state_controllers_running(rig):
    rig.load("pos", "state")
    assert rig.switch(["state", "pos"]).ok
    assert rig.cm.stop_all(rig.t, commanding_only=True) == ["pos"]
    assert rig.cm.running_names() == ["state"] and rig.state("pos") == "stopped"
    assert rig.hw.switch_calls[-1] == ([], ["pos"])
    rig.cycle(5)  # the state controller keeps being updated
    assert rig.state("state") == "running"


def test_stop_all_withdraws_a_pending_switch(rig):
    rig.load("pos")
    assert rig.cm.switch_controller(["pos"], [], STRICT, True, 0.0).ok
    assert rig.cm.stop_all(rig.t) == []
    rig.cycle(3)
    assert rig.state("pos") == "initialized" and not rig.cm.has_pending_switch


# -- types and libraries ----------
def test_list_controller_types(rig):
    types, bases = rig.cm.list_controller_types()
    assert "cm_test/PositionController" in types and len(types) == len(bases)
    assert set(bases) == {"controller_interface::ControllerBase"}


def test_reload_libraries_refuses_with_loaded_controllers(rig):
    rig.load("pos")
    r = rig.cm.reload_controller_libraries(False)
    assert not r.ok and "1 controller(s) loaded (pos)" in r.message and rig.cm.loaded_names() == ["pos"]


def test_reload_libraries_force_kill_stops_and_unloads_all(rig):
    rig.load("pos", "state", "vel")
    assert rig.switch(["pos", "state"]).ok
    with LoopThread(rig.cm, rig.hw):
        r = rig.cm.reload_controller_libraries(True)
    assert r.ok, r.message
    assert rig.cm.list_controllers() == [] and rig.hw.switch_calls[-1] == ([], ["pos", "state"])
    assert "cm_test/PositionController" in rig.cm.list_controller_types().types
    rig.load("pos")  # types resolve again after the reload


def test_reload_libraries_force_kill_without_a_loop_fails_in_bound():
    rig = Rig(default_switch_timeout=0.2)
    rig.load("pos")
    assert rig.switch(["pos"], timeout=10.0).ok  # with the loop pumped; a loaded machine can take > 0.2 s
    r = rig.cm.reload_controller_libraries(True)
    assert not r.ok and "could not stop" in r.message and rig.cm.loaded_names() == ["pos"]
    with pytest.raises(ReloadLibrariesError):
        rig.cm.reload_libraries(True)


def test_reload_libraries_without_controllers(rig):
    r = rig.cm.reload_controller_libraries(False)
    assert r.ok and "reloaded" in r.message


# -- the fake hardware ----------
def test_fake_hw_position_controller_moves_the_arm(rig):
    rig.load("pos")
    assert rig.switch(["pos"]).ok
    rig.cycle(3)
    np.testing.assert_allclose(rig.hw.q, START_POSE + 0.05)
    np.testing.assert_allclose(rig.hw.get_robot_state().q, START_POSE + 0.05)
    assert rig.hw.joint_modes() == [POSITION_JOINT_INTERFACE] * 7


def test_fake_hw_velocity_controller_integrates(rig):
    rig.load("vel")
    assert rig.switch(["vel"]).ok
    q0 = rig.hw.q.copy()
    rig.cycle(100)
    np.testing.assert_allclose(rig.hw.q - q0, 0.1 * 100 * DT, atol=2 * 0.1 * DT)
    np.testing.assert_allclose(rig.hw.dq, 0.1)


def test_fake_hw_effort_integrates_with_unit_inertia():
    hw = FakeRobotHW()
    from franka_robot_controller_pi.hardware.hardware_interface import ControllerInfo, InterfaceResources

    info = ControllerInfo("e", "t", [InterfaceResources(EFFORT_JOINT_INTERFACE, frozenset(JOINT_NAMES))])
    hw.do_switch([info], [])
    hw.effort_command[:] = 2.0
    for _ in range(10):
        hw.write(0.0, 0.01)
    hw.read(0.1, 0.01)
    np.testing.assert_allclose(hw.dq, 0.2)
    np.testing.assert_allclose(hw.tau, 2.0)
    hw.hold_position(info.claimed_resources)
    hw.write(0.0, 0.01)
    hw.read(0.0, 0.01)
    np.testing.assert_allclose(hw.dq, 0.0)
    assert (hw.effort_command == 0).all()


def test_fake_hw_state_and_model_handles():
    hw = FakeRobotHW(model=True)
    from franka_robot_controller_pi.hardware.hardware_interface import FRANKA_MODEL_INTERFACE, FRANKA_STATE_INTERFACE

    state = hw.get(FRANKA_STATE_INTERFACE).get_handle("panda_robot").get_robot_state()
    np.testing.assert_allclose(state.q, START_POSE)
    model = hw.get(FRANKA_MODEL_INTERFACE).get_handle("panda_model")
    assert model.get_mass().shape == (7, 7) and model.get_gravity().shape == (7,)
    assert FakeRobotHW().get(FRANKA_MODEL_INTERFACE) is None


# -- issue 18: what the faults and refusals say, the times passed on, the hooks' arguments ----------


def test_fault_reports_name_type_place_and_exception_and_passes_the_time(rig, caplog):
    rig.load("state", "start_fault", "stop_fault")
    r = rig.switch(["state", "start_fault"])
    assert r.message == (
        "switch (start [state, start_fault], stop []) applied with faults: controller 'start_fault' "
        "(cm_test/StartFaultController) aborted: exception in starting: ValueError: starting exploded on purpose")
    (what1, t1), (what2, t2) = rig.ctrl("start_fault").calls
    assert (what1, what2) == ("starting", "aborting") and t1 is not None and t2 == t1
    assert rig.switch(["stop_fault"]).ok
    r = rig.switch(stop=["stop_fault"])
    assert r.message.endswith("controller 'stop_fault' (cm_test/StopFaultController) aborted: exception in "
                              "stopping: ValueError: stopping exploded on purpose")
    calls = rig.ctrl("stop_fault").calls
    assert [c[0] for c in calls] == ["starting", "stopping", "aborting"] and calls[2][1] == calls[1][1] is not None


def test_update_fault_aborts_at_the_time_of_that_update(rig, caplog):
    rig.load("update_fault")
    assert rig.switch(["update_fault"]).ok
    caplog.clear()
    bad = rig.ctrl("update_fault")
    while bad.state == "running":
        t = rig.t
        rig.cycle()
    assert bad.calls[-1] == ("aborting", t)  # the time of the update that raised
    msg = [r.getMessage() for r in cm_errors(caplog)]
    assert msg == ["controller 'update_fault' (cm_test/UpdateFaultController) aborted: exception in update: "
                   "ZeroDivisionError: update exploded on purpose"]


def test_stop_all_passes_the_time_and_reports_a_stopping_fault(rig, caplog):
    rig.load("state", "stop_fault")
    assert rig.switch(["state", "stop_fault"]).ok
    caplog.clear()
    assert rig.cm.stop_all(1.5) == ["state", "stop_fault"]
    assert rig.ctrl("state").calls[-1] == ("stopping", 1.5)
    assert rig.ctrl("stop_fault").calls[-2:] == [("stopping", 1.5), ("aborting", 1.5)]
    assert rig.state("state") == "stopped" and rig.state("stop_fault") == "aborted"
    assert [r.getMessage() for r in cm_errors(caplog)] == [
        "controller 'stop_fault' (cm_test/StopFaultController) aborted: exception in stopping: "
        "ValueError: stopping exploded on purpose"]


def test_a_controller_aborted_after_validation_is_skipped_not_the_rest(rig):
    """A switch is validated in the service thread and applied in the loop: a controller that
    stopped running in between is skipped, and the others of the request are still applied."""
    rig.load("pos", "state", "state2")
    assert rig.switch(["pos", "state"]).ok
    assert rig.cm.switch_controller([], ["pos", "state"], STRICT, True).ok  # queued
    rig.ctrl("pos")._do_abort(rig.t)  # pos faults before the loop applies the request
    rig.cycle()
    assert rig.state("pos") == "aborted" and rig.state("state") == "stopped"
    assert rig.cm.switch_controller(["state", "state2"], [], STRICT, True).ok
    rig.ctrl("state")._do_start(rig.t)  # started meanwhile (by its own means)
    rig.cycle()
    assert rig.state("state2") == "running"
    # stop_all skips one that is no longer running and still stops the others
    rig.ctrl("state")._do_abort(rig.t)
    rig.cm.stop_all(rig.t)
    assert rig.state("state2") == "stopped"


def test_hooks_get_controller_infos_with_type_and_claims(rig):
    seen = []
    real = rig.hw.do_switch
    rig.hw.do_switch = lambda start, stop: (seen.append((start, stop)), real(start, stop))[1]
    rig.load("pos")
    assert rig.switch(["pos"]).ok
    (start, stop), = seen
    assert stop == [] and [(i.name, i.type) for i in start] == [("pos", "cm_test/PositionController")]
    assert start[0].claimed_resources[0].hardware_interface == POSITION_JOINT_INTERFACE


def test_hardware_without_a_hold_hook_at_all(caplog):
    class NoHold(FakeRobotHW):
        @property
        def hold_position(self):
            raise AttributeError("hold_position")

    rig = Rig()
    rig.hw.__class__ = NoHold
    rig.load("update_fault")
    assert rig.switch(["update_fault"]).ok
    rig.cycle(10)
    assert rig.state("update_fault") == "aborted"


def test_refusals_are_logged_with_the_service_name(rig, caplog):
    assert rig.cm.get_controller("nope") is None
    with caplog.at_level(logging.ERROR, logger=LOGGER):
        assert not rig.cm.unload_controller("nope").ok
        assert not rig.cm.switch_controller(["nope"]).ok
        rig.load("pos")
        assert not rig.cm.reload_controller_libraries().ok  # force_kill defaults to False
        assert not rig.cm.unload_controller(["not", "a", "name"]).ok
    assert [r.getMessage() for r in cm_errors(caplog)] == [
        "unload_controller refused: cannot unload controller 'nope': it is not loaded",
        "switch_controller refused: cannot start 'nope': it is not loaded (STRICT)",
        "reload_controller_libraries refused: cannot reload controller libraries: 1 controller(s) loaded (pos); "
        "unload them first or use force_kill",
        "unload_controller refused: cannot unload controller ['not', 'a', 'name']: it is not loaded",
    ]
    with pytest.raises(ReloadLibrariesError):
        rig.cm.reload_libraries()


def test_switch_timeout_defaults_to_the_managers_bound():
    rig = Rig(default_switch_timeout=0.2)
    rig.load("pos")
    r = rig.cm.switch_controller(["pos"])  # no loop running
    assert not r.ok and "not applied: it was not applied within 0.2 s" in r.message
    rig.cycle()
    assert rig.switch(["pos"], timeout=10.0).ok
    r = rig.cm.reload_controller_libraries(True)  # stopping needs the loop, which is not running
    assert not r.ok and r.message.startswith("force_kill: could not stop the running controllers: switch (start [], "
                                             "stop [pos]) not applied: it was not applied within 0.2 s")


def test_a_request_the_loop_finds_past_its_deadline_is_withdrawn_with_the_reason(monkeypatch):
    """The loop, not the waiting call, withdraws it: a clock that reads 0 in the calling thread
    (so the call would wait its 30 s) and 60 s in the loop's (past the deadline at the first update)."""
    from franka_robot_controller_pi.control import controller_manager as cm_module
    rig = Rig()
    rig.load("pos")
    caller = {}

    def clock():
        return 0.0 if threading.current_thread() is caller.get("thread") else 60.0

    monkeypatch.setattr(cm_module._time, "monotonic", clock)
    box = {}
    t = threading.Thread(target=lambda: box.setdefault("r", rig.cm.switch_controller(["pos"], [], STRICT, False, 30.0)))
    caller["thread"] = t
    t.start()
    end = time.perf_counter() + 5.0
    while rig.cm._pending is None:
        assert time.perf_counter() < end, "the request was not queued"
        time.sleep(0.001)
    rig.cycle()  # the loop's first look at it: past the deadline
    assert rig.cm._pending is None
    t.join(5.0)
    r = box["r"]
    assert not r.ok and "not applied: it was not applied within 30 s (wall clock" in r.message, r.message
    assert rig.state("pos") == "initialized"


def test_start_asap_message_names_the_controllers_and_the_bound(rig):
    rig.load("pos", "state")
    r = rig.cm.switch_controller(["pos", "state"], [], STRICT, True)
    assert r.message == ("switch queued (start_asap): start [pos, state], stop []; the loop applies it at its "
                         "next update within 2 s")
    rig.cycle()
    r = rig.cm.switch_controller(["pos"], ["state"], BEST_EFFORT, True, 0.5)
    assert r.message == ("switch queued (start_asap): start [], stop [state] (skipped: cannot start 'pos': it is "
                         "already running); the loop applies it at its next update within 0.5 s")


def test_reload_libraries_reports_what_it_did_and_what_failed(rig, monkeypatch):
    rig.load("pos", "state")
    assert rig.switch(["pos"]).ok
    with LoopThread(rig.cm, rig.hw):
        r = rig.cm.reload_controller_libraries(True)
    n = len(rig.cm.list_controller_types().types)
    assert r.message == f"controller libraries reloaded: {n} type(s); stopped and unloaded pos, state"
    monkeypatch.setattr(rig.registry, "errors", ["x.xml: broken"])
    monkeypatch.setattr(rig.registry, "reload", lambda: [])
    assert rig.cm.reload_libraries() == (f"controller libraries reloaded: {n} type(s) "
                                         "(1 plugin description problem(s), see the log)")
    monkeypatch.setattr(rig.registry, "reload", lambda: ["a.xml: bad", "b.xml: worse"])
    with pytest.raises(ReloadLibrariesError, match=r"^reloading controller libraries failed: a\.xml: bad; "
                                                   r"b\.xml: worse$"):
        rig.cm.reload_libraries()


def test_unload_shuts_down_the_controllers_own_root_handle(rig):
    made, shut = [], []
    real = rig.nh.scoped

    def scoped():
        h = real()
        made.append(h)
        orig = h.shutdown
        h.shutdown = lambda: (shut.append(h), orig())[1]
        return h

    rig.nh.scoped = scoped
    rig.load("pos")
    assert len(made) == 1 and shut == []
    assert rig.cm.unload_controller("pos").ok
    assert shut == made


def test_unload_with_handles_that_have_no_shutdown(rig):
    class Bare:
        """A root handle without shutdown (a plain namespace object)."""

        def __init__(self, inner):
            self._inner = inner

        def __getattr__(self, name):
            if name == "shutdown":
                raise AttributeError(name)
            return getattr(self._inner, name)

    real = rig.nh.scoped
    rig.nh.scoped = lambda: Bare(real())
    rig.load("pos")
    assert rig.cm.unload_controller("pos").ok and rig.cm.loaded_names() == []


def test_bad_name_lists_are_named(rig, caplog):
    rig.load("pos", "state")
    cases = [
        ((["pos"], "state"), "stop_controllers must be a list of controller names, not a single string 'state'"),
        (("pos", []), "start_controllers must be a list of controller names, not a single string 'pos'"),
        (([5], []), "start_controllers contains 5, which is not a controller name"),
        (([], ["pos", ""]), "stop_controllers contains '', which is not a controller name"),
        ((["pos", "state"], ["state", "pos"]),
         "controller(s) 'pos', 'state' in both the start and the stop list; a name may appear in only one"),
    ]
    for (start, stop), expected in cases:
        r = rig.cm.switch_controller(start, stop)
        assert not r.ok and r.message == expected


def test_raising_switch_defaults_wait_for_the_loop_within_the_default_bound():
    rig = Rig(default_switch_timeout=0.2)
    rig.load("pos")
    with pytest.raises(ControllerSwitchError, match=r"not applied: it was not applied within 0\.2 s"):
        rig.cm.switch(["pos"])  # waits (start_asap defaults to False) for a loop that is not running
    with LoopThread(rig.cm, rig.hw):  # start_asap still defaults to False: it returns once applied
        assert rig.cm.switch(["pos"], timeout=10.0) == "switched: start [pos], stop []"


def test_switch_messages_nothing_to_do_conflict_and_prepare_hook(rig, monkeypatch):
    rig.load("pos", "pos2", "state")
    assert rig.cm.switch_controller([], []).message == "nothing to switch"
    r = rig.cm.switch_controller(["nope"], ["pos"], BEST_EFFORT)
    assert r.ok and r.message == ("nothing to switch (skipped: cannot stop 'pos': it is initialized, not running; "
                                  "cannot start 'nope': it is not loaded)")
    r = rig.cm.switch_controller(["pos", "pos2"], [])
    assert r.message.startswith("resource conflict among the controllers that would run [pos, pos2]: resource "
                                "'panda_joint1' is claimed by two controllers")
    seen = []
    monkeypatch.setattr(rig.hw, "prepare_switch", lambda start, stop: seen.append(
        ([i.name for i in start], [i.name for i in stop])))
    assert rig.switch(["pos", "state"]).ok
    assert seen == [(["pos", "state"], [])]

    def boom(start, stop):
        raise RuntimeError("not now")

    monkeypatch.setattr(rig.hw, "prepare_switch", boom)
    r = rig.cm.switch_controller(["pos2"], ["pos"])
    assert r.message == "robot_hw.prepare_switch raised RuntimeError: not now"


def test_manager_arguments_and_default_registry():
    with pytest.raises(ValueError, match=r"^default_switch_timeout must be a positive number of seconds, got 0$"):
        ControllerManager(FakeRobotHW(), FakeNodeHandle("/"), PluginRegistry([PLUGIN_XML], discover=False), 0)
    assert isinstance(ControllerManager(FakeRobotHW(), FakeNodeHandle("/")).registry, PluginRegistry)


def test_load_refusals_name_the_parameter_and_the_value(rig, caplog, monkeypatch):
    rig.nh.set_param("/five/type", 5)
    rig.nh.set_param("/empty/type", "")
    with caplog.at_level(logging.ERROR, logger=LOGGER):
        r = rig.cm.load_controller("~private")
    assert r.message == "invalid controller name '~private'"
    assert [m.getMessage() for m in cm_errors(caplog)] == [
        "load_controller refused: invalid controller name '~private'"]
    assert rig.cm.load_controller("five").message == (
        "cannot load controller 'five': parameter /five/type must be a type name, got 5")
    assert rig.cm.load_controller("empty").message == (
        "cannot load controller 'empty': parameter /empty/type must be a type name, got ''")
    real_child = rig.nh.child

    class Down:
        def __init__(self, inner):
            self._inner = inner

        def get_param(self, name, default=None):
            raise RuntimeError("master down")

        def __getattr__(self, name):
            return getattr(self._inner, name)

    monkeypatch.setattr(rig.nh, "child", lambda name: Down(real_child(name)))
    assert rig.cm.load_controller("pos").message == (
        "cannot load controller 'pos': reading /pos/type failed: RuntimeError: master down")


def _record_shutdowns(handle, log, label):
    orig = handle.shutdown
    handle.shutdown = lambda: (log.append(label), orig())[1]
    return handle


def test_failed_init_and_unload_shut_down_the_controllers_handles_not_the_shared_one(rig, monkeypatch):
    shut = []
    real_child, real_scoped = rig.nh.child, rig.nh.scoped
    monkeypatch.setattr(rig.nh, "child", lambda name: _record_shutdowns(real_child(name), shut, f"nh:{name}"))
    monkeypatch.setattr(rig.nh, "scoped", lambda: _record_shutdowns(real_scoped(), shut, "root"))
    _record_shutdowns(rig.nh, shut, "shared")
    assert not rig.cm.load_controller("init_fault").ok
    assert sorted(shut) == ["nh:init_fault", "root"]
    shut.clear()
    rig.load("pos")
    assert shut == []
    assert rig.cm.unload_controller("pos").ok
    assert sorted(shut) == ["nh:pos", "root"]


def test_a_root_handle_without_scoped_is_shared_and_never_shut_down(rig, monkeypatch):
    class Plain:
        """A root handle without scoped(): the controllers get it itself."""

        def __init__(self, inner):
            self._inner = inner
            self.shut = 0

        def shutdown(self):
            self.shut += 1

        def __getattr__(self, name):
            if name == "scoped":
                raise AttributeError(name)
            return getattr(self._inner, name)

    root = Plain(rig.nh)
    cm = ControllerManager(rig.hw, root, rig.registry)
    assert cm.load_controller("pos").ok and cm.load_controller("init_fault").ok is False
    assert cm.unload_controller("pos").ok
    assert root.shut == 0


def test_the_next_call_waits_for_a_queued_start_asap_switch(rig, caplog):
    """A queued start_asap request is waited for (until its deadline) before the next change;
    with no loop to apply it, it is withdrawn when the deadline has passed, not before."""
    rig.load("pos", "state")
    assert rig.cm.switch_controller(["pos"], [], STRICT, True, 0.8).ok  # queued, bound 0.8 s
    t0 = time.monotonic()
    with caplog.at_level(logging.ERROR, logger=LOGGER):
        assert rig.cm.load_controller("eff").ok
    assert time.monotonic() - t0 >= 0.75  # waited for the deadline (a lower bound: a slow machine only adds)
    assert rig.state("pos") == "initialized"
    assert [m.getMessage() for m in cm_errors(caplog)] == [
        "queued start_asap switch (start [pos], stop []) withdrawn: not applied within 0.8 s"]
    assert rig.cm.switch_controller(["pos"], [], STRICT, True, 0.8).ok
    with LoopThread(rig.cm, rig.hw):
        assert rig.cm.load_controller("vel").ok  # the loop applies it while the call waits
    assert rig.state("pos") == "running"


@pytest.mark.parametrize("answer, refused", [(None, None), (True, None), (False, "it returned false"),
                                             ("", "it returned false"), ("busy braking", "busy braking")])
def test_what_prepare_switch_answers(rig, monkeypatch, answer, refused):
    rig.load("pos")
    monkeypatch.setattr(rig.hw, "prepare_switch", lambda start, stop: answer)
    r = rig.switch(["pos"])
    if refused is None:
        assert r.ok and rig.state("pos") == "running"
    else:
        assert r.message == f"the robot hardware refused the switch: {refused}" and rig.state("pos") == "initialized"


def test_a_switch_not_applied_within_its_bound_is_refused_even_if_the_loop_comes_later(rig):
    """The bound is the bound: a loop that starts after it does not rescue the request."""
    rig.load("pos")
    loop = LoopThread(rig.cm, rig.hw)
    late = threading.Timer(0.6, loop.start)  # the loop comes 0.6 s late; the bound is 0.2 s
    late.start()
    try:
        r = rig.cm.switch_controller(["pos"], [], STRICT, False, 0.2)
    finally:
        late.join()
        loop.wait_cycles(5)
        loop.stop()
    assert not r.ok and "it was not applied within 0.2 s" in r.message
    assert rig.state("pos") == "initialized"


def test_several_faults_and_names_are_all_listed(rig):
    rig.load("stop_fault", "start_fault", "state")
    assert rig.switch(["stop_fault"]).ok
    r = rig.switch(["start_fault"], ["stop_fault"])
    assert r.message == (
        "switch (start [start_fault], stop [stop_fault]) applied with faults: "
        "controller 'stop_fault' (cm_test/StopFaultController) aborted: exception in stopping: ValueError: stopping "
        "exploded on purpose; controller 'start_fault' (cm_test/StartFaultController) aborted: exception in starting: "
        "ValueError: starting exploded on purpose")
    assert rig.cm.reload_controller_libraries().message == (
        "cannot reload controller libraries: 3 controller(s) loaded (stop_fault, start_fault, state); unload them "
        "first or use force_kill")
    assert rig.switch(["state"]).ok
    r = rig.cm.switch_controller([], ["state", "stop_fault"], BEST_EFFORT, True)
    assert r.message.startswith("switch queued (start_asap): start [], stop [state] (skipped: cannot stop "
                                "'stop_fault': it is aborted, not running)")


def test_a_switch_waiting_when_everything_is_stopped_says_so(rig):
    rig.load("pos", "state")
    box = {}
    waiter = threading.Thread(target=lambda: box.setdefault("r", rig.cm.switch_controller(["pos"], [], STRICT,
                                                                                           False, 5.0)))
    waiter.start()
    end = time.monotonic() + 5.0
    while not rig.cm.has_pending_switch:
        assert time.monotonic() < end, "the switch was never queued"
        time.sleep(0.001)
    rig.cm.stop_all(rig.t)
    waiter.join(10.0)
    assert box["r"].message == (
        "switch (start [pos], stop []) not applied: all controllers were stopped (stop_all) before it was applied "
        "(wall clock; is the control loop running update()?); the request was withdrawn and will not be applied")


def test_switch_summary_lists_every_name(rig):
    rig.load("state", "state2", "pos")
    assert rig.switch(["state", "state2"]).ok
    r = rig.switch(["pos"], ["state", "state2"])
    assert r.message == "switched: start [pos], stop [state, state2]"
