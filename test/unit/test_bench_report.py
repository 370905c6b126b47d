"""make bench's report pieces that need no measurement: one section of BENCHMARKS.md replaced alone
(``--only camera``), and the camera section's figures."""

import pytest

from franka_robot_controller_pi.evaluation.bench import (
    CAMERA_SECTION_TITLE,
    camera_section,
    engine_steps,
    ratio_rows,
    replace_section,
)

DOC = "# Benchmarks\n\nintro\n\n## Loop speed\n\nfast\n\n## Wrist camera\n\nold camera\n\n## Controller manager\n\nok\n"


def test_replace_section_swaps_only_that_section():
    out = replace_section(DOC, CAMERA_SECTION_TITLE, "## Wrist camera\n\nnew camera\n")
    assert out == DOC.replace("old camera", "new camera")
    last = replace_section(DOC.replace("\n\n## Controller manager\n\nok\n", "\n"), CAMERA_SECTION_TITLE,
                           "## Wrist camera\n\nnew\n")
    assert last.endswith("## Wrist camera\n\nnew\n") and "old camera" not in last and "## Loop speed" in last
    appended = replace_section("# Benchmarks\n", CAMERA_SECTION_TITLE, "## Wrist camera\n\nx\n")
    assert appended == "# Benchmarks\n\n## Wrist camera\n\nx\n"
    # a heading that merely starts with the title is not the section
    other = "# B\n\n## Wrist camera rig\n\nkeep\n"
    assert replace_section(other, CAMERA_SECTION_TITLE, "## Wrist camera\n\ny\n").startswith(other.rstrip("\n"))


def test_camera_section_reports_the_pairs_cpu_and_frame_cost():
    d = {"median": 40.0, "p99": 50.0, "max": 60.0}
    run = lambda s, c: {"speed": s, "cpu_per_sim_s": c}  # noqa: E731
    cam = {"pairs": 2, "seconds": 10.0, "load": "0.5 / 0.6 / 0.7", "load_end": "0.9 / 0.7 / 0.7",
           "off": 3.0, "on": 2.85, "ratio": 0.95, "pair_ratio": 0.94, "cpu": {"off": 0.29, "on": 0.30},
           "cpu_pair_ratio": 1.03,
           "runs": {"off": [run(3.0, 0.29), run(3.0, 0.29)], "on": [run(2.8, 0.3), run(2.9, 0.3)]},
           "frames": {"/camera/color/image_raw": {"wall_hz": 12.0, "sim_hz": 4.1}},
           "render": {"colour render": d, "depth render": d, "depth processing + point cloud": d, "frame_ms": 100.0}}
    text = camera_section(cam)
    assert text.startswith(CAMERA_SECTION_TITLE + "\n")
    for piece in ("| on / off, median of the back-to-back pairs | 0.940 |", "0.5 / 0.6 / 0.7", "0.9 / 0.7 / 0.7",
                  "| 0.290 / 0.300 s |", "| 1.030 | ≤ 1.1 |", "2.80x 2.90x", "| 12.00 / 4.10 |",
                  "| depth render | 40.0 | 50.0 | 60.0 |", "at most 10.0 frames per second", "--only camera"):
        assert piece in text, piece


def test_speeds_are_also_given_in_bare_engine_steps_per_simulated_millisecond():
    # 8x with a 41.7 us engine step: 125 us a simulated ms, 3.00 steps; on issue 13's machine (47x) the
    # goals 20x and 15x are 2.35 and 3.13 steps
    assert engine_steps(8.0, 41.7) == pytest.approx(125.0 / 41.7)
    rows = ratio_rows(8.0, {"speed": 4.0, "cpu_per_sim_s": 0.125}, 41.7)
    assert rows[0].endswith("| 3.00 | ≤ 2.35 |") and "in-process loop" in rows[0]
    assert rows[1].endswith("| 6.00 | ≤ 3.13 |") and "the node" in rows[1]
    assert rows[2].endswith("| 3.00 | ≤ 3.13 |") and "CPU time" in rows[2]
    assert len(ratio_rows(8.0, {"speed": 4.0}, 41.7)) == 2
