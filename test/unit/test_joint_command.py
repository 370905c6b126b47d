"""Validation of JointState commands: table-driven cases and a fuzz test."""

import math

import numpy as np
import pytest
from hypothesis import find, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import JointState

from franka_robot_controller_pi.controllers.joint_command import (
    DEFAULT_SPEED,
    GOAL_LIMIT_MARGIN,
    MAX_DURATION,
    POSITION_GOAL_TAG,
    VELOCITY_COMMAND_TAG,
    CommandError,
    CommandTable,
    parse_position_command,
    parse_velocity_command,
)
from franka_robot_controller_pi.panda.limits import FCI_LIMITS, JOINT_NAMES

J = JOINT_NAMES


def js(name=(), position=(), velocity=(), effort=()):
    return JointState(name=list(name), position=list(position), velocity=list(velocity), effort=list(effort))


# -- position commands ------------------------------------------------------------------------

VALID_POSITION = [
    ("all joints", js(J, [0, -0.5, 0, -2, 0, 1.5, 0.7], [0.1] * 7)),
    ("subset any order", js([J[3], J[0]], [-1.0, 0.5], [0.2, 0.3])),
    ("empty velocity: 1 deg/s", js([J[1]], [0.2])),
    ("at the limits less the margin", js([J[3], J[5]], [FCI_LIMITS.q_min[3] + GOAL_LIMIT_MARGIN,
                                                       FCI_LIMITS.q_max[5] - GOAL_LIMIT_MARGIN], [2.175, 2.61])),
    ("effort ignored", js([J[0]], [0.1], [0.1], [1, 2, 3])),
    ("tuples and numpy numbers", JointState(name=(J[2],), position=(np.float32(0.25),), velocity=(np.int64(1),))),
]


@pytest.mark.parametrize("label,msg", VALID_POSITION, ids=[c[0] for c in VALID_POSITION])
def test_valid_position_commands(label, msg):
    goal = parse_position_command(msg)
    assert goal.names == tuple(msg.name)
    assert goal.joints == tuple(J.index(n) for n in msg.name)
    assert np.allclose(goal.positions, msg.position)
    if msg.velocity:
        assert np.allclose(goal.speeds, msg.velocity)
        assert goal.speed_given
    else:
        assert np.all(goal.speeds == DEFAULT_SPEED) and DEFAULT_SPEED == pytest.approx(math.pi / 180)
        assert not goal.speed_given
    assert not goal.positions.flags.writeable


INVALID_POSITION = [
    ("empty names", js([], [], []), "name is empty"),
    ("unknown joint", js(["panda_joint8"], [0.0]), "unknown joint 'panda_joint8'"),
    ("unknown finger", js(["panda_finger_joint1"], [0.0]), "unknown joint"),
    ("duplicate", js([J[0], J[0]], [0.0, 0.1]), "named twice"),
    ("empty name string", js([""], [0.0]), "name[0] is empty"),
    ("non-string name", JointState(name=[3], position=[0.0]), "not a string"),
    ("position missing", js([J[0]], []), "position has 0 entries but name has 1"),
    ("position too long", js([J[0]], [0.0, 0.1]), "position has 2 entries"),
    ("velocity length", js([J[0], J[1]], [0.0, 0.1], [0.1]), "velocity has 1 entries but name has 2"),
    ("NaN goal", js([J[0]], [float("nan")]), "panda_joint1 goal is nan"),
    ("inf goal", js([J[0]], [float("inf")]), "panda_joint1 goal is inf"),
    ("goal above limit", js([J[0]], [2.9]), "is outside [-2.8972, 2.8972] (its FCI limits less 0.0001 rad)"),
    ("goal exactly at the limit", js([J[0]], [FCI_LIMITS.q_max[0]]), "panda_joint1 goal 2.8973 rad is outside"),
    ("J4 goal 0 (outside)", js([J[3]], [0.0]), "panda_joint4 goal 0 rad is outside"),
    ("J4 just below q_min", js([J[3]], [-3.0719]), "panda_joint4 goal -3.0719 rad is outside"),
    ("J2 just below q_min", js([J[1]], [-1.7629]), "outside [-1.7627, 1.7627]"),
    ("J6 just below q_min", js([J[5]], [-0.02]), "outside [-0.0174, 3.7524]"),
    ("J4 paper typo limit", js([J[3]], [-3.05]), None),  # inside FCI [-3.0718, ...]: valid
    ("degrees by mistake", js([J[0]], [45.0]), "FCI limits less"),
    ("zero speed", js([J[0]], [0.0], [0.0]), "speed 0 rad/s is not in [0.001, 2.175]"),
    ("negative speed", js([J[0]], [0.0], [-0.1]), "is not in [0.001"),
    ("speed above dq_max", js([J[4]], [0.0], [2.7]), "is not in [0.001, 2.61]"),
    ("NaN speed", js([J[0]], [0.0], [float("nan")]), "speed is nan"),
    ("string position", JointState(name=[J[0]], position=["0.1"]), "position[0] is not a number"),
    ("bool position", JointState(name=[J[0]], position=[True]), "not a number"),
    ("name not a list", JointState(name="panda_joint1", position=[0.0]), "name must be an array"),
]


@pytest.mark.parametrize("label,msg,needle", INVALID_POSITION, ids=[c[0] for c in INVALID_POSITION])
def test_invalid_position_commands(label, msg, needle):
    if needle is None:
        parse_position_command(msg)
        return
    with pytest.raises(CommandError) as exc:
        parse_position_command(msg)
    assert needle in str(exc.value)
    assert isinstance(exc.value, ValueError)


def test_all_problems_named_in_one_message():
    msg = js([J[0], J[1]], [9.0, float("nan")], [0.1, 5.0])
    with pytest.raises(CommandError) as exc:
        parse_position_command(msg)
    text = str(exc.value)
    assert "panda_joint1 goal 9" in text and "panda_joint2 goal is nan" in text and "panda_joint2 speed 5" in text


def test_message_without_fields():
    with pytest.raises(CommandError, match="no 'name' field"):
        parse_position_command(object())


# -- velocity commands ----------------------------------------------------------------------------

VALID_VELOCITY = [
    ("one joint", js([J[0]], [2.0], [0.1])),
    ("negative velocity", js([J[6]], [0.5], [-2.61])),
    ("zero velocity stops", js([J[2]], [1.0], [0.0])),
    ("max duration", js([J[1]], [MAX_DURATION], [0.1])),
    ("subset any order", js([J[5], J[1]], [1.0, 3.0], [0.2, -0.2])),
]


@pytest.mark.parametrize("label,msg", VALID_VELOCITY, ids=[c[0] for c in VALID_VELOCITY])
def test_valid_velocity_commands(label, msg):
    goal = parse_velocity_command(msg)
    assert goal.joints == tuple(J.index(n) for n in msg.name)
    assert np.allclose(goal.velocities, msg.velocity)
    assert np.allclose(goal.durations, msg.position)


INVALID_VELOCITY = [
    ("no velocity", js([J[0]], [1.0]), "velocity is empty"),
    ("no duration", js([J[0]], [], [0.1]), "position (the durations) has 0 entries"),
    ("zero duration", js([J[0]], [0.0], [0.1]), "duration 0 s is not in [0.001, 300"),
    ("negative duration", js([J[0]], [-1.0], [0.1]), "duration -1 s"),
    ("too long", js([J[0]], [MAX_DURATION + 1], [0.1]), "is not in [0.001, 300"),
    ("inf duration", js([J[0]], [float("inf")], [0.1]), "duration is inf"),
    ("too fast", js([J[0]], [1.0], [2.2]), "exceeds its limit 2.175"),
    ("too fast negative", js([J[5]], [1.0], [-2.7]), "exceeds its limit 2.61"),
    ("NaN velocity", js([J[0]], [1.0], [float("nan")]), "velocity is nan"),
    ("unknown", js(["joint1"], [1.0], [0.1]), "unknown joint"),
    ("duplicate", js([J[1], J[1]], [1.0, 1.0], [0.1, 0.1]), "named twice"),
    ("length", js([J[1], J[2]], [1.0], [0.1, 0.1]), "has 1 entries but name has 2"),
]


@pytest.mark.parametrize("label,msg,needle", INVALID_VELOCITY, ids=[c[0] for c in INVALID_VELOCITY])
def test_invalid_velocity_commands(label, msg, needle):
    with pytest.raises(CommandError) as exc:
        parse_velocity_command(msg)
    assert needle in str(exc.value)


# -- command table ------------------------------------------------------------------------------


def test_command_table_merges_subsets():
    table = CommandTable()
    s1 = table.merge_position(parse_position_command(js([J[0], J[1]], [0.1, 0.2], [0.3, 0.4])))
    s2 = table.merge_position(parse_position_command(js([J[1], J[2]], [0.5, 0.6])))
    assert s1.seq == 1 and s2.seq == 2
    assert s2.first[:3].tolist() == [0.1, 0.5, 0.6]
    assert s2.second[0] == 0.3 and s2.second[1] == DEFAULT_SPEED
    applied = np.zeros(7, dtype=int)
    assert s2.changed(applied).tolist() == [0, 1, 2]
    assert s2.changed(np.array(s1.joint_seq)).tolist() == [1, 2]
    assert s1.joint_seq.tolist() == [1, 1, 0, 0, 0, 0, 0]  # snapshots are immutable copies
    with pytest.raises(ValueError):
        s2.first[0] = 1.0


# -- fuzz ---------------------------------------------------------------------------------------

names_st = st.one_of(
    st.lists(st.sampled_from(J), unique=True, min_size=1, max_size=7),
    st.lists(
        st.one_of(st.sampled_from(J), st.text(max_size=12), st.sampled_from(["", "panda_joint0", "panda_joint8"])),
        max_size=9,
    ),
)
number_st = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-4, 4),
    st.floats(0, 3),
    st.integers(-10, 10),
)
value_st = st.one_of(number_st, number_st, number_st, st.text(max_size=3), st.none(), st.booleans())
array_st = st.lists(value_st, max_size=9)


@st.composite
def messages(draw):
    names = draw(names_st)
    # often make the lengths agree, so the value checks are reached
    n = len(names)
    same = st.lists(number_st, min_size=n, max_size=n)
    position = draw(st.one_of(same, array_st))
    velocity = draw(st.one_of(same, st.just([]), array_st))
    return JointState(name=names, position=position, velocity=velocity)


@settings(max_examples=500, deadline=None)
@given(messages())
def test_fuzz_position_commands(msg):
    try:
        goal = parse_position_command(msg)
    except CommandError:
        return
    idx = list(goal.joints)
    assert len(set(idx)) == len(idx) == len(msg.name) > 0
    assert np.all(np.isfinite(goal.positions)) and np.all(np.isfinite(goal.speeds))
    assert np.all(goal.positions >= FCI_LIMITS.q_min[idx]) and np.all(goal.positions <= FCI_LIMITS.q_max[idx])
    assert np.all(goal.speeds > 0) and np.all(goal.speeds <= FCI_LIMITS.dq_max[idx])


@settings(max_examples=500, deadline=None)
@given(messages())
def test_fuzz_velocity_commands(msg):
    try:
        goal = parse_velocity_command(msg)
    except CommandError:
        return
    idx = list(goal.joints)
    assert len(set(idx)) == len(idx) == len(msg.name) > 0
    assert np.all(np.abs(goal.velocities) <= FCI_LIMITS.dq_max[idx])
    assert np.all(goal.durations > 0) and np.all(goal.durations <= MAX_DURATION)


def _accepted(parse, msg) -> bool:
    try:
        parse(msg)
    except CommandError:
        return False
    return True


@pytest.mark.parametrize("parse", [parse_position_command, parse_velocity_command])
def test_fuzz_generator_reaches_acceptance(parse):
    """The fuzz strategy does produce accepted multi-joint messages, so the fuzz tests also
    check accepted goals, not only rejections."""
    found = find(messages(), lambda m: len(m.name) >= 2 and _accepted(parse, m),
                 settings=settings(max_examples=5000, deadline=None))  # no wall-clock limit on a loaded machine
    assert len(found.name) >= 2


# -- the two kinds of command are never confused (issue 15 item 1) -----------------------------


def tagged(tag, name, position, velocity):
    msg = js(name, position, velocity)
    msg.header.frame_id = tag
    return msg


def test_a_velocity_command_is_refused_by_a_position_controller_even_when_its_values_would_pass():
    # teleop_cmd_vel --joint 2 --velocity 5 --duration 1.0: read as a goal, 1.0 rad at 5 deg/s is valid.
    msg = tagged(VELOCITY_COMMAND_TAG, [J[1]], [1.0], [math.radians(5)])
    with pytest.raises(CommandError, match="this is a velocity command .* a position controller does not take it"):
        parse_position_command(msg)
    assert parse_velocity_command(msg).durations[0] == 1.0


def test_a_position_goal_is_refused_by_the_velocity_controller_even_when_its_values_would_pass():
    # teleop_cmd --joint 1 --position 15: read as a velocity command, 0.26 s at 10 deg/s is valid.
    msg = tagged(POSITION_GOAL_TAG, [J[0]], [math.radians(15)], [math.radians(10)])
    with pytest.raises(CommandError, match="this is a position goal .* the velocity controller does not take it"):
        parse_velocity_command(msg)
    assert parse_position_command(msg).positions[0] == pytest.approx(math.radians(15))


@pytest.mark.parametrize("tag", ["", "panda_link0", "some frame"])
def test_unmarked_messages_are_judged_by_their_values(tag):
    msg = tagged(tag, [J[0]], [0.5], [0.2])
    assert parse_position_command(msg).positions[0] == 0.5
    assert parse_velocity_command(msg).durations[0] == 0.5


def test_values_that_show_the_other_kind_name_it():
    with pytest.raises(CommandError, match="negative speed: is this a velocity command"):
        parse_position_command(js([J[0]], [1.0], [-0.1]))
    with pytest.raises(CommandError, match="position carries the duration here: is this a position goal"):
        parse_velocity_command(js([J[3]], [-1.5], [0.1]))


# -- issue 18: whole messages and the command table's other half ---------------------------------------


@pytest.mark.parametrize(
    "parse, msg, expected",
    [
        (parse_position_command, js(), "name is empty: a command must name the joints it moves"),
        (parse_position_command, js(["panda_joint0"], [0.0]),
         "unknown joint 'panda_joint0' (name[0]); expected " + ", ".join(J)),
        (parse_position_command, js([J[0]], [0.1], ["fast"]), "velocity[0] is not a number: 'fast'"),
        (parse_position_command, js([J[0], J[1]], [0.1, 0.1], [0.1]), "velocity has 1 entries but name has 2"),
        (parse_position_command, js([J[0], J[1]], [9.0, 0.1], [0.1, 9.0]),
         "panda_joint1 goal 9 rad is outside [-2.8972, 2.8972] (its FCI limits less 0.0001 rad); "
         "panda_joint2 speed 9 rad/s is not in [0.001, 2.175]"),
        (parse_velocity_command, js([J[0]], [1.0]),
         "velocity is empty: a velocity command needs a velocity per named joint"),
        (parse_velocity_command, js([J[0], J[1]], [1.0, 1.0], [0.1]), "velocity has 1 entries but name has 2"),
        (parse_velocity_command, js([J[0]], [1.0], [None]), "velocity[0] is not a number: None"),
        (parse_velocity_command, js([J[0]], ["1 s"], [0.1]), "position[0] is not a number: '1 s'"),
        (parse_velocity_command, js([J[0], J[2]], [0.0, 1.0], [0.1, 3.0]),
         "panda_joint1 duration 0 s is not in [0.001, 300.0]; panda_joint3 velocity 3 rad/s exceeds its limit 2.175"),
        (parse_position_command, js([J[0]], [0.1] * 65), "position has 65 entries; a Panda has 7 joints"),
        (parse_position_command, js([J[0]], [0.1] * 64), "position has 64 entries but name has 1"),
    ],
)
def test_rejections_say_exactly_what_was_wrong(parse, msg, expected):
    with pytest.raises(CommandError) as info:
        parse(msg)
    assert str(info.value) == expected


def test_a_field_that_is_not_an_array_is_named():
    class Msg:
        name = [J[0]]
        position = (x for x in [0.1])  # iterable without a length
        velocity = []

    with pytest.raises(CommandError, match="^position must be an array, got generator$"):
        parse_position_command(Msg())
    Msg.position = 0.1
    with pytest.raises(CommandError, match="^position must be an array, got float$"):
        parse_position_command(Msg())


def test_velocity_goal_keeps_the_names():
    goal = parse_velocity_command(js([J[4], J[1]], [2.0, 3.0], [-0.1, 0.2]))
    assert goal.names == (J[4], J[1]) and goal.joints == (4, 1)
    assert goal.velocities.tolist() == [-0.1, 0.2] and goal.durations.tolist() == [2.0, 3.0]


def test_command_table_merges_velocity_goals_and_hands_out_read_only_snapshots():
    table = CommandTable()
    snap = table.merge_velocity(parse_velocity_command(js([J[2]], [4.0], [0.3])))
    assert snap.seq == 1 and snap.joint_seq.tolist() == [0, 0, 1, 0, 0, 0, 0]
    assert snap.first[2] == 0.3 and snap.second[2] == 4.0
    snap = table.merge_velocity(parse_velocity_command(js([J[0], J[2]], [1.0, 2.0], [-0.2, 0.1])))
    assert snap.joint_seq.tolist() == [2, 0, 2, 0, 0, 0, 0]
    assert snap.first[[0, 2]].tolist() == [-0.2, 0.1] and snap.second[[0, 2]].tolist() == [1.0, 2.0]
    assert snap.changed(np.array([2, 0, 1, 0, 0, 0, 0])).tolist() == [2]
    for arr in (snap.joint_seq, snap.first, snap.second):
        assert not arr.flags.writeable
    empty = table.merge((), [], [])  # nothing named: nothing changes but the count
    assert empty.seq == 3 and empty.joint_seq.tolist() == [2, 0, 2, 0, 0, 0, 0]


def test_a_number_too_large_for_a_float_is_named():
    with pytest.raises(CommandError) as info:
        parse_position_command(js([J[0]], [10**400], [0.1]))
    assert str(info.value) == f"position[0] is not a number: {10**400!r}"


# -- causes and texts word for word (mutation survivors of 2026-12-25: the rejection log groups by cause) --

J1 = ["panda_joint1"]


@pytest.mark.parametrize("parse, fields, cause, text", [
    (parse_position_command, dict(name=[], position=[]), "name empty",
     "name is empty: a command must name the joints it moves"),
    (parse_position_command, dict(name=[3], position=[0.0]), "name not a string", "name[0] is not a string: 3"),
    (parse_position_command, dict(name=[""], position=[0.0]), "name empty", "name[0] is empty"),
    (parse_position_command, dict(name=J1 * 2, position=[0.0, 0.0]), "joint named twice",
     "joint 'panda_joint1' is named twice"),
    (parse_position_command, dict(name=["elbow"], position=[0.0]), "unknown joint",
     "unknown joint 'elbow' (name[0]); expected " + ", ".join(JOINT_NAMES)),
    (parse_velocity_command, dict(name=J1, position=[1.0], velocity=[]), "velocity empty",
     "velocity is empty: a velocity command needs a velocity per named joint"),
    (parse_velocity_command, dict(name=J1, position=[1.0], velocity=[math.nan]), "velocity not finite",
     "panda_joint1 velocity is nan"),
    (parse_velocity_command, dict(name=["panda_joint2"], position=[1.0], velocity=[-5.0]), "velocity over its limit",
     "panda_joint2 velocity -5 rad/s exceeds its limit 2.175"),
    (parse_velocity_command, dict(name=J1, position=[1.0], velocity=[2.175 + 1e-7]), "velocity over its limit",
     "panda_joint1 velocity 2.1750000999999997 rad/s exceeds its limit 2.175"),
    (parse_velocity_command, dict(name=J1, position=[1.0], velocity=[-(2.175 + 1e-7)]), "velocity over its limit",
     "panda_joint1 velocity -2.1750000999999997 rad/s exceeds its limit 2.175"),
    (parse_velocity_command, dict(name=J1, position=[1.0], velocity=[1e-4]),
     "velocity below the smallest useful speed",
     "panda_joint1 velocity 0.0001 rad/s is below the smallest useful speed 0.001 rad/s (0 stops the joint)"),
    (parse_velocity_command, dict(name=J1, position=[1.0], velocity=[-(0.001 - 1e-9)]),
     "velocity below the smallest useful speed",
     "panda_joint1 velocity -0.000999999 rad/s is below the smallest useful speed 0.001 rad/s (0 stops the joint)"),
    (parse_velocity_command, dict(name=J1, position=[math.inf], velocity=[0.1]), "duration not finite",
     "panda_joint1 duration is inf"),
    (parse_velocity_command, dict(name=J1, position=[0.001 - 1e-10], velocity=[0.1]), "duration out of range",
     "panda_joint1 duration 0.0009999999 s is not in [0.001, 300.0]"),
    (parse_velocity_command, dict(name=J1, position=[300.0 + 1e-9], velocity=[0.1]), "duration out of range",
     "panda_joint1 duration 300.000000001 s is not in [0.001, 300.0]"),
    (parse_velocity_command, dict(name=J1 + ["panda_joint2"], position=[-1.0, 1.0], velocity=[0.1, 0.1]),
     "duration out of range; negative duration: a position goal?",
     "panda_joint1 duration -1 s is not in [0.001, 300.0]; position carries the duration here: is this a "
     "position goal (for a position controller)?"),
])
def test_each_rejection_has_its_cause_and_text_word_for_word(parse, fields, cause, text):
    with pytest.raises(CommandError) as e:
        parse(JointState(**fields))
    assert (e.value.cause, str(e.value)) == (cause, text)


def test_velocity_commands_exactly_on_their_bounds_are_accepted():
    for v, d in ((0.001, 0.001), (-0.001, 300.0), (2.175, 1.0), (-2.175, 300.0), (0.0, 0.001)):
        goal = parse_velocity_command(JointState(name=J1, position=[d], velocity=[v]))
        assert goal.velocities.tolist() == [v] and goal.durations.tolist() == [d]


# -- the rest of the causes and texts (mutation survivors of joint_command, second pass) -------------

HI1 = float(FCI_LIMITS.q_max[0]) - GOAL_LIMIT_MARGIN
LO1 = float(FCI_LIMITS.q_min[0]) + GOAL_LIMIT_MARGIN


MORE_REJECTIONS = [
    (parse_position_command, dict(name="panda_joint1", position=[0.0]), "name not an array",
     "name must be an array, got str"),
    (parse_position_command, dict(name=J1 * 65, position=[0.0] * 65), "name too long",
     "name has 65 entries; a Panda has 7 joints"),
    (parse_position_command, dict(name=J1, position=["0.5"]), "position not a number",
     "position[0] is not a number: '0.5'"),
    (parse_position_command, dict(name=J1, position=[10 ** 400]), "position not a number",
     f"position[0] is not a number: {10 ** 400!r}"),
    (parse_position_command, dict(name=J1, position=[0.0, 0.1]), "position length differs from name",
     "position has 2 entries but name has 1"),
    (parse_velocity_command, dict(name=J1, position=[1.0, 2.0], velocity=[0.1]), "position length differs from name",
     "position (the durations) has 2 entries but name has 1"),
    (parse_position_command, dict(name=J1, position=[0.1], velocity=[1e-4]), "speed below the smallest useful speed",
     "panda_joint1 speed 0.0001 rad/s is below the smallest useful speed 0.001 rad/s"),
    (parse_position_command, dict(name=J1, position=[0.1], velocity=[0.001 - 1e-10]),
     "speed below the smallest useful speed",
     "panda_joint1 speed 0.0009999999 rad/s is below the smallest useful speed 0.001 rad/s"),
    (parse_position_command, dict(name=J1, position=[0.1], velocity=[0.0]), "speed out of range",
     "panda_joint1 speed 0 rad/s is not in [0.001, 2.175]"),
    (parse_position_command, dict(name=J1, position=[0.1], velocity=[2.175 + 1e-7]), "speed out of range",
     "panda_joint1 speed 2.1750000999999997 rad/s is not in [0.001, 2.175]"),
    (parse_position_command, dict(name=J1, position=[0.1], velocity=[-0.5]),
     "negative speed: a velocity command?; speed out of range",
     "panda_joint1 speed -0.5 rad/s is not in [0.001, 2.175]; a negative speed: is this a velocity command (for "
     "the velocity controller)?"),
    (parse_position_command, dict(name=J1, position=[math.nan], velocity=[0.1]), "goal not finite",
     "panda_joint1 goal is nan"),
    (parse_position_command, dict(name=J1, position=[HI1 + 1e-12], velocity=[0.1]), "goal outside the limits",
     f"panda_joint1 goal {HI1 + 1e-12!r} rad is outside [{LO1:.6g}, {HI1:.6g}] (its FCI limits less 0.0001 rad)"),
    (parse_position_command, dict(name=J1, position=[LO1 - 1e-12], velocity=[0.1]), "goal outside the limits",
     f"panda_joint1 goal {LO1 - 1e-12!r} rad is outside [{LO1:.6g}, {HI1:.6g}] (its FCI limits less 0.0001 rad)"),
    (parse_velocity_command, dict(name=J1, position=[1.0], velocity=[0.001 - 1e-10]),
     "velocity below the smallest useful speed",
     "panda_joint1 velocity 0.0009999999 rad/s is below the smallest useful speed 0.001 rad/s (0 stops the joint)"),
    (parse_velocity_command, dict(name=J1, position=[1.0], velocity=[-(0.001 - 1e-10)]),
     "velocity below the smallest useful speed",
     "panda_joint1 velocity -0.0009999999 rad/s is below the smallest useful speed 0.001 rad/s (0 stops the joint)"),
]


@pytest.mark.parametrize("parse, fields, cause, text", MORE_REJECTIONS)
def test_each_remaining_rejection_has_its_cause_and_text_word_for_word(parse, fields, cause, text):
    test_each_rejection_has_its_cause_and_text_word_for_word(parse, fields, cause, text)


def test_a_message_without_the_fields_is_not_a_joint_state():
    with pytest.raises(CommandError) as e:
        parse_position_command(object())
    assert e.value.cause == "not a JointState"
    assert str(e.value) == "message has no 'name' field (expected a sensor_msgs/JointState)"


def test_a_refusal_without_its_own_cause_is_grouped_by_its_message():
    with pytest.raises(CommandError) as e:
        parse_position_command(tagged(VELOCITY_COMMAND_TAG, J1, [1.0], [0.1]))
    assert e.value.cause == str(e.value) and str(e.value).startswith("this is a velocity command")
    assert CommandError("plain").cause == "plain"


def test_the_smallest_useful_speed_itself_is_a_speed():
    goal = parse_position_command(JointState(name=J1, position=[0.1], velocity=[0.001]))
    assert goal.speeds.tolist() == [0.001]


def test_command_tag_is_the_frame_id_string_or_nothing():
    from types import SimpleNamespace as NS

    from franka_robot_controller_pi.controllers.joint_command import command_tag

    assert command_tag(tagged(POSITION_GOAL_TAG, J1, [0.1], [0.1])) == POSITION_GOAL_TAG
    assert command_tag(NS(name=J1)) == ""  # no header
    assert command_tag(NS(header=NS())) == ""  # a header without frame_id
    assert command_tag(NS(header=NS(frame_id=5))) == ""  # not a string


def test_every_value_is_checked_after_a_float():
    # the fast path for floats must go on to the next value, not stop checking
    with pytest.raises(CommandError) as e:
        parse_position_command(JointState(name=J1 + ["panda_joint2"], position=[0.1, "x"]))
    assert (e.value.cause, str(e.value)) == ("position not a number", "position[1] is not a number: 'x'")
    goal = parse_position_command(JointState(name=J1 + ["panda_joint2"], position=[0.1, 0], velocity=[0.5, 1]))
    assert [type(x) for x in goal.positions.tolist()] == [float, float]
    assert goal.positions.tolist() == [0.1, 0.0] and goal.speeds.tolist() == [0.5, 1.0]
