"""JointPositionJerkLimitedController: time-optimal, jerk-limited, synchronised motion
(beyond the paper), with Ruckig.

Limits: FCI limits x speed_factor, made safe for the FCI checks (libfranka's 1e-3 shrink and
3-lost-packet velocity margin, then x 0.99: :func:`..motion.fci_safe_limits`).  Per joint the
velocity limit is also capped at the speed given in the command (empty velocity: 1 deg/s, as
for the other position controllers).  A new goal is accepted at any moment and Ruckig replans
from the current commanded position, velocity and acceleration; all joints arrive together.

Timing: Ruckig's time step is fixed at construction (1 ms).  Each update() advances the
trajectory by the robot's period in whole milliseconds (as libfranka's franka::Duration; the
loop passes (lost packets + 1) ms, never a jittery measured period): one step per cycle
normally, and after a late cycle as many as the robot extrapolated, so the command does not
fall behind the extrapolated one (a step backwards the rate limiter chases).  In a simulation
running slower than real time the motion simply takes more wall-clock time.

Parameters: joint_names, command_topic, speed_factor ([MIN_SPEED_FACTOR, 1] = [0.01, 1], 1.0;
slower than 1 % of the FCI limits is not a useful motion), goal_tolerance (rad), status_rate
(Hz, 10).  With the smallest useful speed (joint_command.MIN_SPEED) the longest motion takes
about 97 minutes, inside the 7600 s Ruckig plans.
"""

from __future__ import annotations

from ..hardware.hardware_interface import PositionJointInterface
from .base import PositionGoalController, param_float, sanitize_period
from .joint_command import parse_position_command
from .motion import NOMINAL_PERIOD, JerkLimitedGenerator, fci_safe_limits

#: Smallest accepted speed_factor.
MIN_SPEED_FACTOR = 0.01


class JointPositionJerkLimitedController(PositionGoalController):
    interfaces = (PositionJointInterface,)
    command_interface = PositionJointInterface
    parse = staticmethod(parse_position_command)

    def __init__(self):
        super().__init__()
        self.generator: JerkLimitedGenerator = None
        self.speed_factor = 1.0

    def init(self, robot_hw, root_nh, controller_nh) -> None:
        self._init_topic_controller(robot_hw, root_nh, controller_nh)

    def _init_motion(self, controller_nh) -> None:
        self.speed_factor = param_float(controller_nh, "speed_factor", 1.0, MIN_SPEED_FACTOR, 1.0, lo_open=False)
        self._init_status(controller_nh, default_tolerance=0.000872665)
        self.generator = JerkLimitedGenerator(fci_safe_limits(self.limits, self.speed_factor), NOMINAL_PERIOD)

    def starting(self, time: float) -> None:
        self.generator.reset(self._read_positions())
        self._begin()
        self._start_status(time)

    def _apply(self, snap, joints) -> None:
        self.generator.set_goal(snap.first[joints], snap.second[joints], joints)

    def update(self, time: float, period: float) -> None:
        q = self._read_positions()
        self._take_commands()
        q_cmd, _, _ = self.generator.advance(round(sanitize_period(period) / NOMINAL_PERIOD))
        for h, c in zip(self.handles, q_cmd):
            h.set_command(c)
        done = self.generator.done
        reached = done and self.within_tolerance(self.generator.goal, q)
        self._report(time, self.generator.goal, q_cmd, q, not done, reached)
