"""The loop's own statistics (published on /franka_control/loop_stats): periods per window and
merged, late cycles, lost packets, memory."""

import math

import numpy as np
import pytest

from franka_robot_controller_pi.robot.loop_stats import (
    LoopStats,
    decode,
    encode,
    hist_percentile,
    merge_hist,
    process_summary,
    rss_kb,
)


def test_window_figures_and_reset_between_summaries():
    s = LoopStats(window=1000)
    for k in range(100):
        s.record(k * 1e-3, 1e-3 if k % 10 else 3e-3, missed=2 if k % 10 == 0 else 0)
    a = s.summary()
    assert a["cycles"] == a["window_cycles"] == 100
    assert a["late_cycles"] == 10 and a["lost_packets"] == 20
    assert a["window_period_ms"]["p50"] == pytest.approx(1.0)
    assert a["window_period_ms"]["max"] == pytest.approx(3.0)
    for k in range(50):
        s.record(0.1 + k * 1e-3, 2e-3)
    b = s.summary({"reflexes": 0})
    assert b["window_cycles"] == 50 and b["window_late_cycles"] == 0 and b["cycles"] == 150
    assert b["window_period_ms"]["p99"] == pytest.approx(2.0) and b["max_period_ms"] == pytest.approx(3.0)
    assert b["reflexes"] == 0
    assert s.summary()["window_cycles"] == 0


def test_window_wraps_and_keeps_the_newest():
    s = LoopStats(window=10)
    for k in range(25):
        s.record(k, float(k))
    out = s.summary()
    assert out["window_cycles"] == 10 and out["window_period_ms"]["max"] == pytest.approx(24e3)


def test_histograms_merge_into_percentiles():
    s = LoopStats()
    summaries = []
    for _ in range(3):
        for k in range(1000):
            s.record(0.0, 1e-3 if k < 985 else 1.5e-3)
        summaries.append(decode(encode(s.summary())))
    hist = merge_hist(summaries)
    assert hist.sum() == 3000
    assert hist_percentile(hist, 50) == pytest.approx(1.01)
    assert hist_percentile(hist, 99) == pytest.approx(1.51)
    assert math.isnan(hist_percentile(np.zeros(5, dtype=int), 99))


def test_long_periods_land_in_the_last_bin():
    s = LoopStats()
    s.record(0.0, 0.2)
    hist = merge_hist([s.summary()])
    assert hist[-1] == 1


def test_decode_refuses_other_text():
    with pytest.raises(ValueError):
        decode("[1, 2]")


def test_process_summary_has_memory():
    out = process_summary()
    assert out["rss_kb"] > 1000 and out["rss_kb"] == pytest.approx(rss_kb(), rel=0.5) and out["cpu_s"] > 0
    assert rss_kb(999_999_999) == 0


def test_the_control_loop_reports_itself():
    from sensor_msgs.msg import JointState

    from franka_robot_controller_pi.evaluation.bench import build
    from franka_robot_controller_pi.hardware.fake_hw import FakeRobotHW
    from franka_robot_controller_pi.robot.sim_node import FrankaControlLoop

    class HW(FakeRobotHW):  # the ideal plant, with the simulated robot's lost-packet write and step
        def write(self, time, period, lost=False):
            super().write(time, period)

        def step(self):
            pass

    hw = HW()
    cm, nh = build(hw, ["joint_position_controller_pi"], [])
    loop = FrankaControlLoop(hw, cm)
    assert cm.switch_controller(["joint_position_controller_pi"], [], 2, True, 5.0).ok
    for k in range(1, 11):
        loop.cycle(k * 1e-3, 1e-3, missed=1 if k == 5 else 0)
    nh.publish("/franka_robot/teleop_cmd", JointState(name=["panda_joint1"], position=[math.nan], velocity=[0.1]))
    out = loop.summary()
    assert out["cycles"] == 10 and out["late_cycles"] == 1 and out["lost_packets"] == 1
    assert out["time"] == pytest.approx(0.01) and out["reflexes"] == 0
    assert out["running"] == ["joint_position_controller_pi"] and out["rejected_commands"] == 1
    assert out["threads"] >= 1 and out["rss_kb"] > 0


def test_gc_watch_counts_and_times_the_collections_of_each_window():
    import gc

    from franka_robot_controller_pi.robot.loop_stats import GcWatch

    clock = iter([0.0, 0.004, 1.0, 1.030])  # two collections: 4 ms, then 30 ms
    w = GcWatch(now=lambda: next(clock))
    w._callback("start", {"generation": 0})
    w._callback("stop", {"generation": 0})
    w._callback("start", {"generation": 2})
    w._callback("stop", {"generation": 2})
    win = w.window()
    assert win["gc_collections"] == 2 and win["gc_gen2"] == 1
    assert abs(win["gc_max_ms"] - 30.0) < 1e-6
    assert w.window() == {"gc_collections": 0, "gc_gen2": 0, "gc_max_ms": 0.0}  # a new window
    real = GcWatch().install()
    try:
        assert real._callback in gc.callbacks
        gc.collect()
        win = real.window()
        assert win["gc_collections"] >= 1 and win["gc_gen2"] >= 1 and win["gc_max_ms"] > 0.0
    finally:
        real.uninstall()
    assert real._callback not in gc.callbacks
