"""franka_control's parameters are validated once, with the parameter named."""

import pytest

from franka_robot_controller_pi.robot.sim_node import NodeConfig


def getter(values):
    return lambda name, default: values.get(name, default)


def test_defaults():
    cfg = NodeConfig.from_params(getter({}))
    got = (cfg.gui, cfg.sim_time, cfg.speed, cfg.rate_limiting, cfg.cutoff_frequency)
    assert got == (False, False, 1.0, True, 100.0)


def test_string_booleans_from_launch_args():
    cfg = NodeConfig.from_params(getter({"sim_time": "true", "gui": "False", "speed": "0"}))
    assert cfg.sim_time is True and cfg.gui is False and cfg.speed == 0.0


@pytest.mark.parametrize(
    "values, name",
    [({"speed": -1}, "~speed"), ({"speed": "fast"}, "~speed"), ({"gui": "maybe"}, "~gui"),
     ({"cutoff_frequency": 0}, "~cutoff_frequency"), ({"cutoff_frequency": float("nan")}, "~cutoff_frequency"),
     ({"arm_id": "fr3"}, "~arm_id"), ({"internal_controller": "force"}, "~internal_controller")],
)
def test_bad_parameters_name_the_parameter(values, name):
    with pytest.raises(ValueError, match=name.replace("~", "~")):
        NodeConfig.from_params(getter(values))


def test_arm_id_panda_is_accepted():
    assert NodeConfig.from_params(getter({"arm_id": "panda"})).arm_id == "panda"


def test_scene_parameters():
    cfg = NodeConfig.from_params(getter({}))
    assert cfg.scene == "" and cfg.scene_publish_rate == 30.0
    cfg = NodeConfig.from_params(getter({"scene": "/tmp/s.yaml", "scene_publish_rate": "50"}))
    assert cfg.scene == "/tmp/s.yaml" and cfg.scene_publish_rate == 50.0
    with pytest.raises(ValueError, match="~scene_publish_rate"):
        NodeConfig.from_params(getter({"scene_publish_rate": 0}))


def test_realtime_default_is_paced_and_validated():
    assert NodeConfig.from_params(getter({})).realtime == "paced"
    assert NodeConfig.from_params(getter({"realtime": "strict"})).realtime == "strict"
    with pytest.raises(ValueError, match="~realtime"):
        NodeConfig.from_params(getter({"realtime": "fast"}))


def test_a_host_stall_is_lost_packets_only_in_strict_real_time():
    from franka_robot_controller_pi.robot.sim_node import missed_cycles

    stall = 0.030  # a 30 ms stall of the host
    assert missed_cycles(NodeConfig.from_params(getter({})), stall) == 0
    assert missed_cycles(NodeConfig.from_params(getter({"sim_time": True})), stall) == 0
    assert missed_cycles(NodeConfig.from_params(getter({"realtime": "strict"})), stall) == 29


def test_paced_clock_gives_exact_cycles_from_the_wall_time():
    import time

    from franka_robot_controller_pi.robot.clocks import RealTimeClock, SimTimeClock
    from franka_robot_controller_pi.robot.sim_node import make_clock

    paced = make_clock(NodeConfig.from_params(getter({})))
    assert isinstance(paced, SimTimeClock) and paced.speed == 1.0
    assert abs(paced.time - time.time()) < 5.0  # ROS time stays near the wall time
    t1, p1 = paced.next()
    t2, p2 = paced.next()
    assert p1 == p2 == 1e-3 and abs((t2 - t1) - 1e-3) < 1e-6  # float resolution of an epoch time
    assert isinstance(make_clock(NodeConfig.from_params(getter({"realtime": "strict"}))), RealTimeClock)
def test_internal_controller_parameter():
    assert NodeConfig.from_params(getter({})).internal_controller == ""  # franka_sim.yaml's
    cfg = NodeConfig.from_params(getter({"internal_controller": "cartesian_impedance"}))
    assert cfg.internal_controller == "cartesian_impedance"


def test_stats_period():
    assert NodeConfig.from_params(getter({})).stats_period == 1.0
    assert NodeConfig.from_params(getter({"stats_period": 0})).stats_period == 0.0
    with pytest.raises(ValueError, match="~stats_period"):
        NodeConfig.from_params(getter({"stats_period": -1}))


def test_realtime_config():
    assert NodeConfig.from_params(getter({})).realtime_config == "auto"
    assert NodeConfig.from_params(getter({"realtime_config": "enforce"})).realtime_config == "enforce"
    assert NodeConfig.from_params(getter({"realtime_config": "ignore"})).realtime_config == "ignore"
    with pytest.raises(ValueError, match="~realtime_config must be one of auto, enforce, ignore"):
        NodeConfig.from_params(getter({"realtime_config": "yes"}))


def test_cpu_affinity():
    assert NodeConfig.from_params(getter({})).cpu_affinity == "auto"
    for value, want in (("none", "none"), ("NONE", "none"), (" auto ", "auto"), ("1", "1"), (0, "0"), (3, "3"),
                        (None, "auto")):
        assert NodeConfig.from_params(getter({"cpu_affinity": value})).cpu_affinity == want
    for bad in ("fast", -1, 1.5, True, "", "0,1"):
        with pytest.raises(ValueError, match="~cpu_affinity must be auto, none or a CPU number"):
            NodeConfig.from_params(getter({"cpu_affinity": bad}))
