"""The CPU-hog run's plain parts (evaluation/hogs.py): goals, arrival, pace, report."""

import math
import types

from franka_robot_controller_pi.evaluation import hogs
from franka_robot_controller_pi.panda.limits import FCI_LIMITS


def test_goals_alternate_between_two_poses_inside_the_limits():
    goals = hogs.goal_sequence(5)
    assert goals == [hogs.POSE_A, hogs.POSE_B, hogs.POSE_A, hogs.POSE_B, hogs.POSE_A]
    for pose in (hogs.POSE_A, hogs.POSE_B):
        assert len(pose) == 7
        assert all(lo + 0.1 < q < hi - 0.1 for q, lo, hi in zip(pose, FCI_LIMITS.q_min, FCI_LIMITS.q_max))
    assert max(abs(a - b) for a, b in zip(hogs.POSE_A, hogs.POSE_B)) > 0.3  # they do move the arm


def test_a_goal_is_reached_only_when_every_joint_is_close():
    goal = hogs.POSE_A
    assert hogs.reached(list(goal), goal)
    near = [q + 0.009 for q in goal]
    assert hogs.reached(near, goal)
    off = list(goal)
    off[6] += 0.02
    assert not hogs.reached(off, goal)
    assert not hogs.reached(list(goal)[:6], goal)  # a state without every joint


def test_pace_is_robot_seconds_per_wall_second_inside_the_phase():
    pace = hogs.Pace.__new__(hogs.Pace)
    pace.samples = [(0.0, 0), (10.0, 9000), (20.0, 19000), (30.0, 28000), (40.0, 40000)]
    assert math.isclose(pace.ratio(5.0, 35.0), (28000 - 9000) / 1000.0 / 20.0)
    assert math.isnan(pace.ratio(11.0, 19.0))  # fewer than two summaries


def test_report_lists_each_phase_and_the_reflexes():
    phase = {"cycles": 600000, "wall": 600.0, "pace": 0.998, "p50": 1.0, "p99": 1.01, "max": 1.2, "late": 0,
             "lost": 0, "reflexes": 0, "cpu": 0.35, "reflex_lines": []}
    moving = dict(phase, reflexes=1, reflex_lines=["reflex: panda_robot: something"])
    res = {"phases": {"idle": phase, "moving": moving}, "hogs": 2, "goals": {"sent": 100, "reached": 99},
           "hogs_alive": 2}
    args = types.SimpleNamespace(idle_minutes=10.0, moving_minutes=10.0, goal_period=6.0, launch_arg=[])
    text = hogs.report(res, args, "0.1 0.2 0.3")
    assert "| idle | 600 | 600000 | 0.9980 |" in text
    assert "| moving |" in text and "| 1 | 0 | 0.35 |" in text
    assert "Goals sent / reached before the next: 100 / 99" in text
    assert "flooding" not in text
    assert "- reflex: `reflex: panda_robot: something`" in text
    assert "2 CPU-bound processes" in text


def test_launch_arguments_are_named_in_the_report_and_checked():
    import pytest

    phase = {"cycles": 1000, "wall": 1.0, "pace": 1.0, "p50": 1.0, "p99": 1.0, "max": 1.0, "late": 3, "lost": 3,
             "reflexes": 0, "cpu": 0.3, "reflex_lines": []}
    args = types.SimpleNamespace(idle_minutes=1.0, moving_minutes=1.0, goal_period=6.0, launch_arg=["realtime:=strict"])
    text = hogs.report({"phases": {"idle": phase}, "hogs": 2}, args, "0 0 0")
    assert "with `realtime:=strict`, otherwise its defaults" in text
    with pytest.raises(SystemExit):
        hogs.main(["--launch-arg", "strict"])
    with pytest.raises(SystemExit):
        hogs.main(["--idle-minutes", "0"])


def test_flooders_are_named_in_the_report():
    phase = {"cycles": 1000, "wall": 1.0, "pace": 1.0, "p50": 1.0, "p99": 1.0, "max": 1.0, "late": 0, "lost": 0,
             "reflexes": 0, "rejected": 51234, "cpu": 0.3, "reflex_lines": []}
    args = types.SimpleNamespace(idle_minutes=1.0, moving_minutes=1.0, goal_period=6.0, launch_arg=[])
    text = hogs.report({"phases": {"idle": phase}, "hogs": 2, "flood": 3}, args, "0 0 0")
    assert "and 3 publishers flooding `/franka_robot/teleop_cmd` with invalid (NaN) goals at 1 kHz each" in text
    assert "| 0 | 51234 | 0.30 |" in text
