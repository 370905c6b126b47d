"""The flood benchmark's bookkeeping (evaluation/flood.py): a phase after a reflex restarts the
motion or is reported as not measured, and the report says which controllers ran in each phase
(docs/FLOOD.md once showed 0 rejections of 180,000 NaN goals: the controller was not running)."""

from franka_robot_controller_pi.evaluation.flood import MOTION, MotionKeeper, _table, phase_controllers

STATE = "franka_state_controller"


class FakeNode:
    """franka_control as the keeper sees it: running controllers, a reflex that stopped the motion."""

    def __init__(self, running, in_reflex=False, recovery_restarts=True, start_works=True):
        self.running_now = set(running)
        self.in_reflex = in_reflex
        self.recovery_restarts = recovery_restarts
        self.start_works = start_works
        self.calls = []

    def running(self):
        self.calls.append("running")
        return sorted(self.running_now)

    def recover(self):
        self.calls.append("recover")
        if not self.in_reflex:
            return True, "no error to recover from"
        self.in_reflex = False
        if self.recovery_restarts:
            self.running_now.add(MOTION)
            return True, f"errors cleared; restarted {MOTION}"
        return True, "errors cleared"

    def start(self):
        self.calls.append("start")
        if self.start_works and not self.in_reflex:
            self.running_now.add(MOTION)
            return True
        return False

    def send_goal(self):
        self.calls.append("goal")

    def wait(self, seconds):
        self.calls.append(("wait", seconds))

    def keeper(self):
        return MotionKeeper(self.running, self.recover, self.start, self.send_goal, self.wait, settle=3.0)


def test_a_running_motion_is_left_alone():
    node = FakeNode([STATE, MOTION])
    assert node.keeper().ensure() == (True, "running")
    assert node.calls == ["running"]  # no recovery, no new goal: the cruise goes on


def test_after_a_reflex_recovery_restarts_the_motion_and_the_goal_is_sent_again():
    node = FakeNode([STATE], in_reflex=True)
    ok, note = node.keeper().ensure()
    assert ok and "restarted" in note and "errors cleared" in note
    assert node.calls.index("recover") < node.calls.index("goal") < node.calls.index(("wait", 3.0))
    assert "start" not in node.calls  # error recovery restarted it


def test_a_stopped_motion_without_reflex_is_started():
    node = FakeNode([STATE])
    ok, note = node.keeper().ensure()
    assert ok and f"started {MOTION}" in note
    assert "goal" in node.calls


def test_a_motion_that_cannot_be_restarted_is_reported():
    node = FakeNode([STATE], start_works=False)
    ok, note = node.keeper().ensure()
    assert not ok and f"{MOTION} not running" in note and f"starting {MOTION} failed" in note


def _summary(t, running, reflexes=0):
    return {"time": t, "running": running, "reflexes": reflexes}


def test_phase_controllers_whole_phase_partial_and_missing():
    whole = phase_controllers([_summary(t, [STATE, MOTION]) for t in range(5)])
    assert whole["motion_ran"] and whole["motion_stopped_after"] is None
    assert whole["always"] == [STATE, MOTION] and whole["sometimes"] == []
    assert whole["text"] == f"{STATE}, {MOTION}"

    partial = phase_controllers([_summary(10, [STATE, MOTION]), _summary(11, [STATE, MOTION]),
                                 _summary(12, [STATE], 1), _summary(13, [STATE], 1)])
    assert partial["motion_ran"] and partial["motion_stopped_after"] == 2
    assert partial["always"] == [STATE] and partial["sometimes"] == [MOTION]
    assert "stopped about 2 s into the phase" in partial["text"]

    missing = phase_controllers([_summary(t, [STATE]) for t in range(3)])
    assert not missing["motion_ran"] and "NOT running: phase not measured" in missing["text"]
    assert not phase_controllers([])["motion_ran"]


def _figures(running_summaries, rejected):
    f = {"cycles": 1000, "p50": 1.0, "p99": 2.0, "max": 5.0, "late": 1, "lost": 2, "reflexes": 0,
         "reflexes_total": 0, "rejected": rejected, "running": running_summaries[-1]["running"], "log_lines": 0,
         "reject_log_lines": 0, "reflex_lines": [], "rss_mb": 250.0, "cpu": 0.5}
    f["controllers"] = phase_controllers(running_summaries)
    return f


def test_the_table_marks_a_phase_without_the_motion_and_names_the_controllers():
    res = {
        "phases": {
            "no flood": _figures([_summary(t, [STATE, MOTION]) for t in range(3)], 0),
            "3 x 1000 Hz invalid": _figures([_summary(t, [STATE]) for t in range(3)], 0),
            "3 x 1000 Hz valid": {"skipped": f"{MOTION} not running after error recovery failed: x"},
        },
        "sent": {"3 x 1000 Hz invalid": ["sent 60000 in 60 s"] * 3},
        "prepared": {"no flood": "running", "3 x 1000 Hz invalid": "running", "3 x 1000 Hz valid": "failed"},
    }
    text = "\n".join(_table(res))
    rows = {line.split(" | ")[0].lstrip("| "): line for line in text.splitlines() if line.startswith("| ")}
    assert "not measured" not in rows["no flood"]
    assert "not measured" in rows["3 x 1000 Hz invalid"] and "| 0 |" not in rows["3 x 1000 Hz invalid"]
    assert "not measured" in rows["3 x 1000 Hz valid"]
    assert f"- no flood: {STATE}, {MOTION}; before it: running." in text
    assert f"- 3 x 1000 Hz invalid: {STATE}; {MOTION} NOT running" in text
