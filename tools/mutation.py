#!/usr/bin/env python3
"""Mutation testing of the core modules with mutmut (``make mutation``; not part of ``make test``).

Each module is mutated on its own, in a scratch copy of the package under ``.ws/mutation/<module>/``
(the repository is never modified), and its mutants run only against the unit tests listed for it
below; inside those, mutmut runs for each mutant only the tests that executed the mutated function.
The results of every module run are kept in ``docs/mutation-results.json``; ``docs/MUTATION.md`` is
written from it (score per module, run time, every surviving mutant: equivalent ones with the reason
from :data:`EQUIVALENT`, the others marked as untested behaviour).

    ./env.sh python tools/mutation.py                 # every module
    ./env.sh python tools/mutation.py fci motion      # some of them (the others keep their last results)
    ./env.sh python tools/mutation.py --report        # rewrite docs/MUTATION.md from the JSON only

mutmut itself is installed by ``make mutation`` from requirements-dev.txt into .ws/mutation-tools
(PYTHONPATH), not into the venv.
"""

from __future__ import annotations

import argparse
import ast
import datetime
import fnmatch
import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKG = "franka_robot_controller_pi"
SCRATCH = os.environ.get("MUTATION_SCRATCH") or os.path.join(ROOT, ".ws", "mutation")
RESULTS = os.path.join(ROOT, "docs", "mutation-results.json")
REPORT = os.path.join(ROOT, "docs", "MUTATION.md")
#: Top-level entries the tests read besides src/ and test/unit (config files, plugin XML, messages).
DATA = ("config", "launch", "msg", "srv", "action", "standard_packages", "package.xml",
        "franka_robot_controllers_plugin.xml")
#: Log calls are never mutated (their text is not behaviour the core is measured on): every line of a
#: call ``<LOGGERS>.<method>(...)`` gets mutmut's "no mutate" pragma in the scratch copy.
LOGGERS = ("log", "logger", "LOGGER", "rospy")
LOG_METHODS = ("debug", "info", "warning", "warn", "error", "exception", "critical", "logdebug", "loginfo",
               "logwarn", "logerr", "logfatal", "logerr_throttle", "logwarn_throttle", "loginfo_throttle")


@dataclass
class Module:
    path: str  # below src/franka_robot_controller_pi/
    tests: tuple  # below test/unit/
    functions: tuple = ()  # fnmatch patterns of mutmut function keys ("Class.method", "function"); () = all
    note: str = ""
    deselect: tuple = ()  # test ids left out: they time the wall clock, which mutmut's trampolines slow down


#: Compiles the kernels with numba in a process of its own: mutmut's trampolines do not compile.
_COMPILES = "test_compiled_kernels.py::test_each_kernel_is_compiled_for_one_argument_type_only"
_DECLINED = ("a stricter check declines a sample exactly on a limit: the caller then redoes it in numpy, which "
             "accepts it and commits the same state")
_HOLD_INVARIANT = ("_holding is True exactly when no controller commands or in a reflex (_update_mode, _reflex, "
                   "clear_errors): with a controller, holding == in_reflex; without one, the second term is False")
_Q4_NEGATIVE = ("q_d is clipped inside the joint limits and the Panda's joint 4 is always negative "
                "([-3.0718, -0.0698] rad): the elbow sign is -1 whatever the comparison, its else is never taken")

MODULES = {
    "fci": Module("hardware/fci.py", ("test_fci.py", "test_compiled_kernels.py"), deselect=(_COMPILES,)),
    # fci's compiled joint sample and its call, added after fci's complete run: a run of their own
    "fci_kernel": Module(
        "hardware/fci.py", ("test_compiled_kernels.py", "test_fci.py"),
        functions=("_joint_sample", "CommandProcessor._compiled"), deselect=(_COMPILES,),
        note="fci's compiled joint sample (run as Python, FRANKA_PI_JIT=0) and the call that commits its result, "
        "added to fci.py after fci's complete run; against test_compiled_kernels.py's comparisons with the numpy "
        "processor and test_fci.py"),
    "motion": Module("controllers/motion.py", ("test_motion.py", "test_controllers.py")),
    "controller_manager": Module(
        "control/controller_manager.py", ("test_controller_manager.py", "test_controllers.py")
    ),
    "claim_policy": Module("hardware/claim_policy.py", ("test_claim_policy.py",)),
    "joint_command": Module(
        "controllers/joint_command.py", ("test_joint_command.py", "test_controllers.py"),
        # a test of the fuzz strategy itself (hypothesis.find of an accepted message): with the run's cap of 10
        # examples per search it finds none
        deselect=("test_joint_command.py::test_fuzz_generator_reaches_acceptance",)),
    "kinematics": Module(
        "panda/kinematics.py", ("test_kinematics.py",),
        deselect=("test_kinematics.py::test_ik_budget_is_honoured",
                  "test_kinematics.py::test_ik_unreachable_is_no_solution"),
        note="all of it, against test_kinematics.py without its two wall-clock tests (the reach pre-check they "
        "time is tested by attempts == 0 instead); test_ik_service.py solves with a 50 ms wall-clock budget. "
        "Left untested (2026-12-25): the IK search's heuristics (where a restart starts: near the seed or anywhere, "
        "its spread; a fourth round of fixing joints at their bounds; 61 iterations per attempt by default): they "
        "change which valid solution a search finds, or how soon, never whether a result meets its tolerances, and "
        "no test could pin them without restating the random sequence",
    ),
    "franka_sim_hw": Module(
        "hardware/franka_sim_hw.py",
        ("test_franka_sim_hw.py", "test_cartesian_interfaces.py", "test_franka_state.py", "test_compiled_kernels.py"),
        functions=(
            "_track_joint", "_estimate_residual", "FrankaSimHW._track_compiled", "FrankaSimHW._estimate_external",
            "braking_distance", "FrankaSimHW.write", "FrankaSimHW._hold_cycle", "FrankaSimHW._check_stopping",
            "FrankaSimHW._limit_torque_rate", "FrankaSimHW._apply", "FrankaSimHW._start_hold",
            "FrankaSimHW._reflex", "FrankaSimHW.clear_errors", "FrankaSimHW._resync", "FrankaSimHW.is_moving",
            "FrankaSimHW._moving_message", "FrankaSimHW.prepare_switch", "FrankaSimHW.do_switch",
            "FrankaSimHW.hold_position", "FrankaSimHW._update_mode", "FrankaSimHW._impedance",
        ),
        deselect=(_COMPILES,),
        note="the safety paths only: writing a command, reflexes, holding and braking, the stopping check, "
        "torque-rate limiting and clamping, mode switching, the moving check, error recovery, collision reflexes "
        "(against the tests of its joint and Cartesian interfaces and of its state); and the compiled "
        "tracking cycle and external-torque step (run as Python, FRANKA_PI_JIT=0)",
    ),
    # franka_sim_hw's compiled tracking cycle and external-torque step, added after its full run: a run of their own
    "franka_sim_hw_kernel": Module(
        "hardware/franka_sim_hw.py",
        ("test_compiled_kernels.py", "test_franka_sim_hw.py", "test_cartesian_interfaces.py", "test_franka_state.py"),
        functions=("_track_joint", "_estimate_residual", "FrankaSimHW._track_compiled",
                   "FrankaSimHW._estimate_external", "_all_below", "FrankaSimHW.write"),
        deselect=(_COMPILES,),
        note="franka_sim_hw's compiled joint tracking cycle and external-torque step (run as Python, FRANKA_PI_JIT=0) "
        "and the methods that call them (write, whose call of the compiled path came after franka_sim_hw's run), "
        "added after franka_sim_hw's full run",
    ),
    # the new interfaces' and controllers' core (issues 4, 7, 8): Cartesian command processing, the collision
    # reflex and the joint trajectory's parsing, checks and tolerances
    "fci_cartesian": Module(
        "hardware/fci_cartesian.py", ("test_fci_cartesian.py",),
        note="libfranka's Cartesian rate limiter and checks as the simulated FCI applies them, against their own "
        "tests (test_cartesian_interfaces.py, which runs the PyBullet arm, made a run ~80 min at 2 jobs)"),
    "collision": Module(
        "hardware/collision.py", ("test_collision.py",),
        note="contact and collision thresholds and the collision reflex's decision"),
    "trajectory": Module(
        "controllers/trajectory.py", ("test_trajectory.py", "test_joint_trajectory.py"),
        note="the joint trajectory's parsing, limit checks, segments, bridging and tolerances, against its own "
        "tests and the joint trajectory controller's"),
    "rigid_body": Module(
        "hardware/rigid_body.py", ("test_compiled_kernels.py",),
        deselect=tuple(f"test_compiled_kernels.py::{t}" for t in (
            "test_a_motion_is_the_same_with_and_without_the_kernels", "test_compiled_tracking_equals_the_numpy_path",
            "test_compiled_estimate_equals_the_numpy_path")) + (_COMPILES,),
        note="the arm's inverse dynamics kernel and its parameters from PyBullet (run as Python, FRANKA_PI_JIT=0), "
        "against test_compiled_kernels.py's direct comparisons with PyBullet (they reach every line); left out: "
        "the motion, the tracking and the estimate comparisons, which run the Python kernel thousands of times "
        "and test the kernels that call it",
    ),
}

_SCRATCH = "a larger scratch array: only the entries the kernel reads and writes are used"
_SYMMETRIC = ("M is symmetric to the last bit either way: its two triangles from the inverse dynamics agree to "
              "rounding, and the mutated loop still makes each pair equal")
#: Surviving mutants that are equivalent (no test can tell them from the original), by module:
#: (function key pattern, fragment of the original line, fragment of the mutated line, why).  A
#: survivor matching none of them is reported as untested behaviour.
_FLOAT_ARGS = ("the arguments are float arrays or lists of numbers: np.asarray without dtype=float gives "
               "arrays that compare and compute the same (the results are floats either way)")
_FAST_PATH = ("the fast path only skips work: a sample it sends on to the full check gets the same answer "
              "there (at exactly the limit the full check passes it too)")
_FILTER_OFF = ("with the filter off (k = 1) the mutant computes last + 1 * (cmd - last), which is cmd exactly "
               "for every command close enough to the last one to pass the checks (Sterbenz); a far command "
               "is clipped by the rate limiter or refused, whatever its last bit")
_SHEPPERD = ("precision only: every branch of Shepperd's method is exact in real arithmetic, the choice only "
             "keeps s away from 0; a mutated choice moves the result by a few ulp (measured for three of them: "
             "worst round-trip error over 20000 rotations 4.5e-15, against 1.3e-15 unmutated)")
_NONE_IS_FALSE = "assigning None into a bool array stores False"
_REDONE_BY_RESET = "__init__ ends with reset(), which sets done = True and error = None again"
_STOP_BOUNDARY = ("precision only: differs only when v0^2/2a equals |r| * (1 + 1e-9) to the last bit; measured over "
                  "1452 goals within 3e-9 of the stopping distance (a 0.5 .. 2, v 0.3 .. 0.8), 6 differ, by at "
                  "most 4.8e-10 rad and never in the arrival step")
_SLOWDOWN_EDGE = ("precision only: differs only where the goal lies within the 1e-9 slack short of the stopping "
                  "distance (d <= v^2/2a), where the joint can only brake onto its goal and keeps its own plan "
                  "either way; measured over 876 goal changes (a 0.5 .. 2, v 0.3 .. 0.5, goals from 3e-9 short of "
                  "the stopping distance to twice it): 118 differ, by at most 2.5e-10 rad, never in the arrival step")
_SLOWDOWN_SAME = ("at its boundary both sides give the same cruise speed; measured over the same 876 goal changes "
                  "(see above): no difference at all")
_GUARD_UNREACHED = ("its caller scales only a joint at rest whose own plan has t_end > 0 (so d > 0) and is shorter "
                    "than T (so T > 0): the guard is never taken")
_CONTINUOUS = ("precision only: at the boundary both formulas give the same value (the profile is continuous "
               "there), up to rounding")
_PLAN_EDGE = ("precision only: moves the brake-or-not decision by at most 2e-9 of the distance; inside that window "
              "the brake-and-return plan stops short by under 1e-9 of d and covers the rest in microseconds, so "
              "the 1 ms samples are those of the single brake (test_a_goal_just_beyond_the_stopping_distance_is_"
              "reached_without_a_stop passes on these mutants: no stop sampled, the same duration)")
_ZERO_SEGMENT = ("at the boundary the extra segment lasts 0 s (up to rounding) and the cruise after it is the "
                 "same: no sample changes")
_ON_THE_BOUND = ("precision only: a target exactly on a bound is fixed there (dq = bound - q, the same value up "
                 "to rounding), and the full solution solves the reduced system of the others too (A and H differ "
                 "only on the diagonal)")
_CONTACT_HINT = ("_contact only lets clear_contacts skip zeroing flags that are zero already: a wrong True zeroes "
                 "zeros again, a None is false like False; update_* sets it True whenever it writes flags")
_SIGN_OF_ZERO = ("_sign(0) is never used: every caller has x != 0 (a moving joint's v, a distance r != 0) or "
                 "multiplies it into a product only tested together with v != 0")
_SAME_SIGN = ("v0 != 0 here (the caller plans a joint at rest otherwise), so r / v0 and r * v0 have the same sign "
              "and r * v0 == 0 means r == 0, where v0^2/2a > 0 = |r| takes the same branch; only where r * v0 or "
              "v0^2 underflows (|r|, |v0| < 1e-160) do they differ, and there both branches return the 1e-12 floor")
_HOLD_STAYS_INSIDE = ("unreachable: the hold starts with q_d inside the band (_start_hold clips it) and its braking "
                      "keeps it there: after one period at the deceleration v^2/2room the room left is "
                      "room * ((1 - x)^2 + 1) / 2 > room / 2 (x = v dt / room), a harder brake leaves more, and a "
                      "joint with room <= 1e-12 stops in place; so q_n never leaves the band and this clip never acts")
_EXACT_TOL = ("precision only: an error exactly equal to the tolerance (to the last bit) is accepted by one and "
              "given one more iteration by the other")
_EXACT_LIMIT = ("precision only: a value exactly equal to the limit (times 1 + 1e-9, or plus the position "
                "slack), to the last bit, is accepted by one and refused by the other")
_HULL_PICKS_MORE = ("the hull test only picks the joints whose stationary points are solved for; a looser or "
                    "inclusive test picks more, whose extra samples are points of the same segment (every joint "
                    "picked by the original is picked too, so each one's maximum is still sampled): the same "
                    "refusals and, but for a tie to the last bit, the same message")
_CANDIDATE_WINDOW = ("the window only decides which eigenvalues are polished and kept as candidates: a root inside "
                     "(0, 1) comes from an eigenvalue within 1e-5 of it, inside either window, and a candidate more "
                     "is one more point of the curve where the limits are checked (the (s - 2) factors' roots, at 2, "
                     "are outside every variant)")
_FLAT_START = ("where the slope is 0 no step is taken: without the where the step is +-inf or NaN there, and a "
               "step is kept only where |p| drops, which neither does")
_EXACT_TOL_JTC = ("precision only: an error exactly equal to the tolerance, to the last bit, is a violation for one "
                  "and not the other")
_TINY_ACCELERATION = ("precision only: the branch is taken when |a| is at most machine epsilon (2.2e-16), where "
                      "v + a dt, v - a dt and v + a / dt differ by under 3e-13")
_GAIN_ONE = ("the gain is 1 exactly (filter off) or below 1 (fci.filter_gain); at 1 the filter gives T_last + "
             "(T_cmd - T_last) and exp(log(R_cmd R_last^T)) R_last, the command to rounding")
_LOG_3X3 = "rotation_log reads the upper 3x3 block only (the extra row of a 4x3 product is never read)"
_TINY_ROTATION = ("precision only: below 1e-9 rad the coefficients change R by under 1e-9 * |w| (a = 1 and b = 1/2 "
                  "are the limits of sin(t)/t and (1 - cos t)/t^2)")
_NOT_POSE = "_commit only asks whether mode is POSE_MODE (the start-pose check): None is not, like VELOCITY_MODE"
_DEADLINE_AGAIN = ("the caller checks the deadline again before any further attempt, so a descent that ran out of "
                   "time ends the solve as TIMED_OUT whatever flag it returned")
_INFOS_HAVE_NAMES = ("the stop list holds ControllerInfo objects (RobotHW.do_switch; the manager passes its infos), "
                     "which always have a name: the getattr default is never used")
EQUIVALENT: dict = {
    "fci": [
        ("check_joint_command", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("check_joint_command", "dtype=float", ", )", _FLOAT_ARGS),
        ("check_measured_state", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("check_measured_state", "dtype=float", ", )", _FLOAT_ARGS),
        ("check_torque", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("check_torque", "dtype=float", ", )", _FLOAT_ARGS),
        ("effective_limits", "dtype=float", "dtype=None", "JointLimits hold float arrays; minus a float is float"),
        ("effective_limits", "dtype=float", ", )", "JointLimits hold float arrays; minus a float is float"),
        ("low_pass_filter", "y_prev = np.asarray(y_prev, dtype=float)", "np.asarray(y_prev, ",
         "y is already a float array, so y - y_prev and the result are floats"),
        ("check_joint_command", "(np.abs(dq_d) <= limits.dq_max)", "(np.abs(dq_d) < limits.dq_max)", _FAST_PATH),
        ("check_joint_command", "(np.abs(ddq_d) <= limits.ddq_max)", "(np.abs(ddq_d) < limits.ddq_max)", _FAST_PATH),
        ("check_joint_command", "(np.abs(dddq_d) <= limits.dddq_max)", "(np.abs(dddq_d) < limits.dddq_max)",
         _FAST_PATH),
        ("check_joint_command", "(q_d <= limits.q_max).all()", "(q_d < limits.q_max)", _FAST_PATH),
        ("check_joint_command", "(q_d >= limits.q_min).all()", "(q_d > limits.q_min)", _FAST_PATH),
        ("CommandProcessor.process_*", "if self._k != 1.0:", "if self._k != 2.0:", _FILTER_OFF),
        # the compiled joint sample's lines (fci_kernel's run covers them too, with the same reasons)
        ("_joint_sample", "abs(dq) <= c[_C_DQ_MAX, i]", "abs(dq) < c[_C_DQ_MAX, i]", _DECLINED),
        ("_joint_sample", "abs(ddq) <= c[_C_DDQ_MAX, i]", "abs(ddq) < c[_C_DDQ_MAX, i]", _DECLINED),
        ("_joint_sample", "abs(dddq) <= c[_C_DDDQ_MAX, i]", "abs(dddq) < c[_C_DDDQ_MAX, i]", _DECLINED),
        ("_joint_sample", "q <= c[_C_Q_MAX, i]", "q < c[_C_Q_MAX, i]", _DECLINED),
        ("_joint_sample", "q >= c[_C_Q_MIN, i]", "q > c[_C_Q_MIN, i]", _DECLINED),
        ("_joint_sample", "if k != 1.0:", "if k != 2.0:", "the filter step with k = 1, last + 1.0 (x - last), "
         "gives x back to the bit for the samples within the limits (see fci_kernel)"),
        ("CommandProcessor.__init__", "limits.dddq_max], dtype=float))", "dtype=None))", _FLOAT_ARGS),
        ("CommandProcessor.__init__", "limits.dddq_max], dtype=float))", "limits.dddq_max], ))", _FLOAT_ARGS),
        ("CommandProcessor.process_position", "self._compiled(q_cmd, False)", "self._compiled(q_cmd, None)",
         "None is false like False where the kernel tests velocity (as Python; compiled, see warm_kernel)"),
        ("CommandProcessor.warm_kernel", "joint_sample(np.array(self.q_d)", "", "warm_kernel only loads the "
         "kernel for the cycle's argument types (its call writes a scratch array): that it loads exactly "
         "those is test_each_kernel_is_compiled_for_one_argument_type_only, which mutation runs deselect (it "
         "compiles in a process of its own, JIT on)"),
        ("CommandProcessor.warm_kernel", "np.empty((4, NUM_JOINTS)))", "np.empty((5, NUM_JOINTS)))", _SCRATCH),
        ("CommandProcessor.process_*", "return self._commit(", "dq, None)", "_commit only tests extra for "
         "truth: [] and None are both empty"),
        ("PacketLossModel.lost", "if self.rate <= 0.0:", "if self.rate < 0.0:", "rate 0 then reaches u < 0, "
         "which is never true: not lost either way"),
        ("PacketLossModel.lost", "if self.rate >= 1.0:", "if self.rate > 1.0:", "rate 1 then reaches u < 1, "
         "always true (u is in [0, 1)): lost either way"),
        ("PacketLossModel.lost", "if self.rate >= 1.0:", "if self.rate >= 2.0:", "rate 1 then reaches u < 1, "
         "always true (u is in [0, 1)): lost either way"),
        ("Violation.message", "self.value > self.limit", "self.value >= self.limit", "a position Violation's "
         "value is beyond its limit (or NaN), never equal to it"),
    ],
    "motion": [
        ("ConstantVelocityStepper.*", "self.stepping[:] = False", "self.stepping[:] = None", _NONE_IS_FALSE),
        ("VelocityRamp.reset", "self.limited[:] = False", "self.limited[:] = None", _NONE_IS_FALSE),
        ("VelocityRamp.reset", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("VelocityRamp.reset", "dtype=float", ", )", _FLOAT_ARGS),
        ("ConstantVelocityStepper.step", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("ConstantVelocityStepper.step", "dtype=float", ", )", _FLOAT_ARGS),
        ("ConstantVelocityStepper.step", "np.where(ok, err, 0.0)", "np.where(ok, err, 1.0)", "the value where the "
         "error is not finite is masked by ok & ... anyway"),
        ("ConstantVelocityStepper.arrived", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("ConstantVelocityStepper.arrived", "dtype=float", ", ))", _FLOAT_ARGS),
        ("JerkLimitedGenerator._brake", "res = None", 'res = ""', "'' is neither Working nor Finished, like None"),
        ("JerkLimitedGenerator.end_position", "np.array(pos, dtype=float)", "np.array(pos, dtype=None)",
         "Ruckig gives the positions as a list of Python floats: np.array makes a float64 array of it anyway"),
        ("JerkLimitedGenerator.end_position", "np.array(pos, dtype=float)", "np.array(pos, )",
         "Ruckig gives the positions as a list of Python floats: np.array makes a float64 array of it anyway"),
        ("JerkLimitedGenerator.__init__", "self.done = True", "self.done = ", _REDONE_BY_RESET),
        ("JerkLimitedGenerator.__init__", "self.error: Optional[str] = None", '= ""', _REDONE_BY_RESET),
        ("VelocityRamp.reset", "self._announced[:] = False", "self._announced[:] = ", "only a joint with a "
         "command (want != 0) announces a braking, and set_command clears _announced for the joints it commands: "
         "what reset leaves there is never read"),
        ("_cruise_for_duration", "if T >= t_at_w:", "if T > t_at_w:", _SLOWDOWN_SAME),
        ("_cruise_for_duration", "if d > stop and T > w / amax else w", "or True else w", _SLOWDOWN_EDGE),
        ("_cruise_for_duration", "if d > stop and T > w / amax else w", "if d > stop or T > w / amax", _SLOWDOWN_EDGE),
        ("_cruise_for_duration", "if d > stop and T > w / amax else w", "if d >= stop and", _SLOWDOWN_SAME),
        ("_cruise_for_duration", "if d > stop and T > w / amax else w", "and T >= w / amax", "T == w/a with d > "
         "stop cannot happen: covering more than the stopping distance takes longer than braking (w/a); measured "
         "too (see above): no difference"),
        ("_rest_scale", "if d <= 0.0 or T <= 0.0:", "if d <= 0.0 and T <= 0.0:", _GUARD_UNREACHED),
        ("_rest_scale", "if d <= 0.0 or T <= 0.0:", "if d < 0.0 or T <= 0.0:", _GUARD_UNREACHED),
        ("_rest_scale", "if d <= 0.0 or T <= 0.0:", "if d <= 0.0 or T < 0.0:", _GUARD_UNREACHED),
        ("_rest_scale", "return 1.0", "return 2.0", _GUARD_UNREACHED),
        ("_rest_scale", "if d >= lam * vmax * vmax / amax:", "if d > lam * vmax * vmax / amax:", _CONTINUOUS),
        ("_rest_scale", "return min(lam, 1.0)", "return min(lam, 2.0)", "lam < 1 whenever this branch returns: "
         "T is longer than the joint's own duration d/v + v/a (so d / (v (T - v/a)) < 1), or the own plan is a "
         "triangle and d >= lam v^2/a then forces lam <= d a / v^2 < 1"),
        ("rest_to_rest_duration", "if d >= vmax * vmax / amax:", "if d > vmax * vmax / amax:", _CONTINUOUS),
        ("Plan1D.sample", "while k > 0 and self._t[k] > t:", "while k >= 0 and", "t >= 0 always (the profile's "
         "clock starts at 0 and only grows) and the first segment starts at 0, so the loop stops at k = 0 anyway"),
        ("Plan1D.sample", "while k > 0 and self._t[k] > t:", "self._t[k] >= t:", "precision only: at t exactly "
         "on a segment's start the segment before, evaluated at its end, gives the same (q, v) up to rounding "
         "(the segments are built continuous)"),
        ("_cruise_for_duration", "if r * v0 <= 0.0 or", "if r / v0 <= 0.0 or", _SAME_SIGN),
        ("plan_trapezoid", "(r * v <= 0.0 or", "(r / v <= 0.0 or", "v != 0 here (the condition's first part): "
         "r / v and r * v have the same sign; r * v == 0 means r == 0, where v^2/2a > 0 = |r| takes the same "
         "branch (only an underflow of r * v or v^2 below 1e-300 could tell them apart, and then both brake)"),
        ("_sign", "(-1.0 if x < 0.0 else 0.0)", "(-1.0 if x <= 0.0 else 0.0)", _SIGN_OF_ZERO),
        ("_sign", "(-1.0 if x < 0.0 else 0.0)", "(-1.0 if x < 1.0 else 0.0)", _SIGN_OF_ZERO),
        ("_sign", "(-1.0 if x < 0.0 else 0.0)", "(-1.0 if x < 0.0 else 1.0)", _SIGN_OF_ZERO),
        ("plan_trapezoid", "if not segments:", "if segments:", "unreachable with segments: r == 0 after a brake "
         "would need the brake to end exactly on the goal, but it is taken only when the stop lies more than "
         "1e-9 |r| beyond the goal or the joint moves away from it; without segments both return the same plan"),
        ("plan_trapezoid", "v * v / (2.0 * amax) > abs(r) * (1.0 + _STOP_SLACK)", ">= abs(r) * (1.0 + _STOP_SLACK)",
         _PLAN_EDGE),
        ("plan_trapezoid", "v * v / (2.0 * amax) > abs(r) * (1.0 + _STOP_SLACK)", "> abs(r) / (1.0 + _STOP_SLACK)",
         _PLAN_EDGE),
        ("plan_trapezoid", "v * v / (2.0 * amax) > abs(r) * (1.0 + _STOP_SLACK)", "> abs(r) * (1.0 - _STOP_SLACK)",
         _PLAN_EDGE),
        ("plan_trapezoid", "(r * v <= 0.0 or", "(r * v < 0.0 or", "v != 0 here: r * v == 0 means r == 0, where "
         "v^2/2a > 0 = |r| takes the same branch (only an underflow of r * v below 1e-300 could tell them apart)"),
        ("Plan1D.__init__", "self._a_final, self._s_final = 0.0, 0.0", "self._a_final, self._s_final = 0.0, 1.0",
         "the sign of a final brake that does not exist is never read: sample returns the goal for t >= t_end "
         "== the final brake's start"),
        ("Plan1D.__init__", "if segments and v != 0.0 and dist > 0.0:", "if segments and v != 0.0 or dist > 0.0:",
         "without segments v is v0 == 0 (a joint not at rest gets a brake segment), and v == 0 makes dist 0"),
        ("VelocityRamp.set_command", "self._announced[idx] = False", "self._announced[idx] = None", _NONE_IS_FALSE),
        ("VelocityRamp.step", "limited = False", "limited = None", "None is false where limited is tested, and "
         "stored into the bool array self.limited it is False"),
        ("VelocityRamp.step", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("VelocityRamp.step", "dtype=float", ", )", _FLOAT_ARGS),
        ("VelocityRamp.step", "(math.isfinite(period) and period > 0.0) else 0.0",
         "(math.isfinite(period) and period >= 0.0) else 0.0", "a period of 0.0 (or -0.0) gives dt = 0 either way: "
         "+0.0 and -0.0 compute the same (no ramp step, no limit braking as dt > 0 is false, the clock unchanged)"),
        ("VelocityRamp.step", "if abs(want - v) <= aT:", "if abs(want - v) < aT:", "precision only: at |want - v| "
         "== aT exactly the mutant steps v + copysign(aT, want - v), which is want up to the rounding of want - v "
         "(measured over 200000 random pairs: 37 % differ, by at most 1 ulp of max(|v|, |want|)), exactly want when "
         "want is 0; the next cycle lands on want exactly"),
        ("_cruise_for_duration", "if r * v0 <= 0.0 or", "if r * v0 < 0.0 or", _SAME_SIGN),
        ("_cruise_for_duration", "v0 * v0 / (2.0 * amax) > abs(r) * (1.0 + _STOP_SLACK)",
         "v0 * v0 / (2.0 * amax) >= abs(r) * (1.0 + _STOP_SLACK)", _STOP_BOUNDARY),
        # the run of 2026-12-25 at c22764e, its first complete one
        ("Plan1D.sample", "if t >= self.t_end:", "if t > self.t_end:", "at t == t_end the final brake's "
         "formula has r = 0: the goal and velocity 0 exactly (with no final brake, t_end is its start and a = 0)"),
        ("Plan1D.sample", "if t >= self._t_final:", "if t > self._t_final:", _CONTINUOUS),
        ("TrapezoidProfile.reset", "self._tau[:] = 0.0", "", "a joint's _tau is read only while it has a plan, "
         "and set_goal sets it to 0 when it plans the joint: what reset leaves there is never read"),
        ("TrapezoidProfile.set_goal", "if self.synchronize and len(idx) > 1:", "len(idx) >= 1", "with one joint T "
         "is its own duration: the loop skips it (t_end >= T)"),
        ("TrapezoidProfile.set_goal", "if p.t_end <= 0.0 or p.t_end >= T * (1.0 - 1e-12):", "", "the skip only "
         "saves work: a joint whose plan lasts T already (the slowest) keeps it, as no candidate is strictly "
         "closer to T than 0; a plan of length 0 is a joint at its goal at rest, which re-plans to length 0, not "
         "closer either (or one moving slower than 1e-154 rad/s, whose braking distance underflows)"),
        ("TrapezoidProfile.set_goal", "if not lam > 1e-12:", "if not lam >= 1e-12:", "precision only: differs only "
         "for lam exactly 1e-12"),
        ("TrapezoidProfile.set_goal", "if abs(cand.t_end - T) < abs(p.t_end - T):", "", "the candidate lasts T "
         "(closed forms, up to rounding) or is the joint's own plan again (lam = 1, a cruise clamped to the "
         "speed): it is never farther from T than the own plan, so how the two distances are compared matters "
         "only at rounding level; test_synchronised_replans_of_moving_joints_all_last_the_slowest_joints_time "
         "(300 seeded replans) and a search of 3000 random ones found no difference"),
        ("TrapezoidProfile.step", "(math.isfinite(period) and period > 0.0) else 0.0",
         "(math.isfinite(period) and period >= 0.0) else 0.0", "a period of 0.0 gives dt = 0 either way"),
        ("VelocityRamp.__init__", "self.t = 0.0", "self.t = 1.0", "the ramp's clock is only compared with the "
         "t_end values set from it (set_command: t + duration): a start at 1 shifts both"),
        ("VelocityRamp.__init__", "self.limited = np.zeros(n, dtype=bool)", "", "limited is only stored into and "
         "read as truth values: a float array of 0.0 / 1.0 gives the same"),
        ("VelocityRamp.__init__", "self._announced = np.zeros(n, dtype=bool)", "", "_announced is only stored "
         "into and read as truth values: a float array of 0.0 / 1.0 gives the same"),
        ("VelocityRamp.__init__", "self.last_brake = (0, 0)", "", "last_brake is read only after brake_notices "
         "counted a braking, which sets it first"),
        ("VelocityRamp.allowed_speed", "if distance <= 0.0:", "if distance < 0.0:", "at distance 0 the formula "
         "gives sqrt(aT^2) - aT = 0 too"),
        ("VelocityRamp.step", "self.last_brake = (j, 1 if want > 0.0 else -1)", "1 if want >= 0.0 else -1",
         "want != 0 where this runs (the condition before it)"),
        ("_per_joint", ".reshape(-1)", ".reshape(-2)", "numpy takes any negative size as the unknown one"),
        ("_rest_scale", "return min(4.0 * d / (amax * T * T), 1.0)", "return min(4.0 * d / (amax * T * T), 2.0)",
         "T is at least this joint's own duration (the slowest joint's), which is at least its triangle time "
         "2 sqrt(d/a): 4d/(aT^2) <= 1 up to rounding"),
        ("_sign", "return 1.0 if x > 0.0 else", "return 1.0 if x >= 0.0 else", _SIGN_OF_ZERO),
        ("_sign", "(-1.0 if x < 0.0 else 0.0)", "(-1.0 if (x < 0.0) or True else 0.0)", _SIGN_OF_ZERO),
        ("plan_trapezoid", "if w > vmax:", "if w >= vmax:", _ZERO_SEGMENT),
        ("plan_trapezoid", "if cruise > 0.0:", "if cruise >= 0.0:", _ZERO_SEGMENT),
        ("plan_trapezoid", "if vp > vmax:", "if vp >= vmax:", _ZERO_SEGMENT),
        ("plan_trapezoid", "elif vp > w:", "elif vp >= w:", _ZERO_SEGMENT),
        ("plan_trapezoid", "segments.append((0.0, -s * amax))", "", "the final brake's entry is a placeholder: "
         "Plan1D reads only that it is there (segments[:-1], `if segments`) and solves the brake from the state "
         "it reaches"),
    ],
    "fci_cartesian": [
        ("CartesianCommandProcessor.reset", "self._jerk = np.zeros(6)", "", "_jerk is only stored (the jerk is "
         "recomputed from the accelerations each cycle)"),
        ("CartesianCommandProcessor.reset", "np.zeros(2)", "np.zeros(3)", "only entry 0 of delbow / ddelbow is "
         "read and written"),
        ("CartesianCommandProcessor.*", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("CartesianCommandProcessor.*", "dtype=float", ", )", _FLOAT_ARGS),
        ("check_frame", "T = np.asarray(T, dtype=float)", "", _FLOAT_ARGS),
        ("CartesianCommandProcessor._commit", "self._first = False", "self._first = None", "None is false where "
         "_first is tested"),
        ("CartesianCommandProcessor._elbow_sample", "if self._k != 1.0:", "if self._k != 2.0:", "the filter with "
         "k = 1 gives last + 1 * (cmd - last), the command itself for any command the checks can pass (see fci)"),
        ("CartesianCommandProcessor.process_velocity", "if self._k != 1.0:", "if self._k != 2.0:", "the filter with "
         "k = 1 gives last + 1 * (cmd - last), the command itself for any command the checks can pass (see fci)"),
        ("check_cartesian_command", "nv[0] <= lt[0]", "nv[0] < lt[0]", _FAST_PATH),
        ("check_cartesian_command", "na[0] <= lt[1]", "na[0] < lt[1]", _FAST_PATH),
        ("check_cartesian_command", "nj[0] <= lt[2]", "nj[0] < lt[2]", _FAST_PATH),
        ("check_cartesian_command", "nv[1] <= lr[0]", "nv[1] < lr[0]", _FAST_PATH),
        ("check_cartesian_command", "na[1] <= lr[1]", "na[1] < lr[1]", _FAST_PATH),
        ("check_cartesian_command", "nj[1] <= lr[2]", "nj[1] < lr[2]", _FAST_PATH),
        ("check_cartesian_command", "if not n <= limit:", "if not n < limit:", _EXACT_LIMIT),
        ("check_frame", "> 1e-9:", ">= 1e-9:", _EXACT_LIMIT),
        ("check_frame", "if err > 1e-6:", "if err >= 1e-6:", _EXACT_LIMIT),
        ("check_frame", "if det <= 0.0:", "if det < 0.0:", "R passed the orthonormality check just before: its "
         "determinant is within 1e-5 of +1 or -1, never 0"),
        ("_limit_vector", "if jn > J:", "if jn >= J:", _EXACT_LIMIT),
        ("_limit_vector", "if en > J:", "if en >= J:", _EXACT_LIMIT),
        ("_limit_vector", "if an <= _EPS:", "if an < _EPS:", _TINY_ACCELERATION),
        ("_limit_vector", "return [v0 + a0 * dt, v1 + a1 * dt, v2 + a2 * dt]", "", _TINY_ACCELERATION),
        ("limit_rate_cartesian_velocity", "_limit_vector(v_cmd[:3], v_last[:3], a_last[:3]", "[:4]",
         "_limit_vector reads elements 0 to 2 only"),
        ("limit_rate_cartesian_velocity", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("limit_rate_cartesian_velocity", "dtype=float", ", )", _FLOAT_ARGS),
        ("lowpass_pose", "if gain >= 1.0:", "if gain > 1.0:", _GAIN_ONE),
        ("lowpass_pose", "if gain >= 1.0:", "if gain >= 2.0:", _GAIN_ONE),
        ("lowpass_pose", "dtype=float)", "dtype=None)", _FLOAT_ARGS),
        ("lowpass_pose", "dtype=float)", "T_cmd, )", _FLOAT_ARGS),
        ("lowpass_pose", "T_cmd[:3, :3] @ T_last[:3, :3].T", "[:4, :3]", _LOG_3X3),
        ("pose_error", "T_target[:3, :3] @ T[:3, :3].T", "[:4, :3]", _LOG_3X3),
        ("rotation_exp", "if th2 < 1e-18:", "if th2 <= 1e-18:", _TINY_ROTATION),
        ("rotation_exp", "a, b = 1.0, 0.5", "a, b = 2.0, 0.5", _TINY_ROTATION),
        ("rotation_exp", "a, b = 1.0, 0.5", "a, b = 1.0, 1.5", _TINY_ROTATION),
        ("CartesianCommandProcessor._commit", "_norm(d[:3]) > vt", "_norm(d[:3]) >= vt", _EXACT_LIMIT),
        ("CartesianCommandProcessor._commit", "_norm(d[3:]) > vr", "_norm(d[3:]) >= vr", _EXACT_LIMIT),
        ("CartesianCommandProcessor._elbow_sample", "hi if target > hi else lo", "hi if target >= hi else lo",
         "target == hi is inside the range, so never reported: only its side of the range matters"),
        ("CartesianCommandProcessor._elbow_sample", "if not abs(x) <= limit:", "if not abs(x) < limit:",
         _EXACT_LIMIT),
        ("CartesianCommandProcessor.extrapolate", "self._commit(VELOCITY_MODE,", "self._commit(None,", _NOT_POSE),
        ("CartesianCommandProcessor.process_velocity", "self._commit(VELOCITY_MODE,", "self._commit(None,",
         _NOT_POSE),
        ("CartesianCommandProcessor.process_pose", 'order="F")', 'order="f")', "numpy takes the order's letter "
         "in either case"),
        ("CartesianCommandProcessor.__init__", "self.last_violations: list = []", "", "reset(), called at the "
         "end of __init__, sets it again"),
        ("CartesianCommandProcessor.__init__", "self.consecutive_lost = 0", "", "reset(), called at the end of "
         "__init__, sets it again"),
    ],
    "collision": [
        ("CollisionDetector.__init__", "self._contact = False", "", _CONTACT_HINT),
        ("CollisionDetector.clear_contacts", "self._contact = False", "", _CONTACT_HINT),
        ("CollisionDetector.update_*", "if not in_motion or not (a > hi).any():", "not (a >= hi).any():", "the "
         "guard only skips work: _collisions reports only values beyond (>) the threshold, so a value exactly on "
         "it gives no collision either way"),
        ("CollisionDetector.update_*", 'casting="unsafe")', "", "numpy casts the comparison's booleans into the "
         "float flags under its default casting too (bool to float64 is safe)"),
        ("_thresholds", "arr = np.array(values, dtype=float)", "", "text is refused before (a string, or a list "
         "or tuple holding one), and numbers give the same float array either way"),
    ],
    "kinematics": [
        ("PandaKinematics._bounded_step", "dq[free] = 0.0", "", "dq[free] is replaced by the reduced solve "
         "right after (or free is empty); only dq[fixed] is read before that"),
        ("PandaKinematics._lm", "timed_out = False", "timed_out = None", "only tested for truth"),
        ("PandaKinematics._lm", "timed_out = True", "timed_out = ", _DEADLINE_AGAIN),
        ("PandaKinematics._lm", "if ep <= tol_p and er <= tol_r:", "if ep < tol_p and er <= tol_r:", _EXACT_TOL),
        ("PandaKinematics._lm", "if ep <= tol_p and er <= tol_r:", "if ep <= tol_p and er < tol_r:", _EXACT_TOL),
        ("PandaKinematics._lm", "stall = stall + 1 if E_new > 0.999 * E else 0", "if E_new >= 0.999 * E else 0",
         "precision only: differs only for an iteration that lowers E by exactly 0.1 % to the last bit"),
        ("matrix_to_quaternion", "if tr > 0.0:", "", _SHEPPERD),
        ("matrix_to_quaternion", "elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:", "", _SHEPPERD),
        ("matrix_to_quaternion", "elif R[1, 1] > R[2, 2]:", "", _SHEPPERD),
        # the run of 2026-12-25 at c22764e, its first complete one
        ("PandaKinematics._bounded_step", "(target < lo) | (target > hi)", "", _ON_THE_BOUND),
        ("PandaKinematics._bounded_step", "dq = np.where(target < lo, lo - q, np.where(target > hi, hi - q, dq))",
         "", _ON_THE_BOUND),
        ("PandaKinematics._chain", "F = np.empty((8, 4, 4))", "F = np.empty((9, 4, 4))", _SCRATCH),
        ("PandaKinematics._chain", "for i in range(1, NUM_JOINTS):", "for i in range(NUM_JOINTS):", "F[0] is the "
         "identity: the extra first product F[0] M[0] is M[0], which F[1] holds already"),
        ("PandaKinematics._check_q", ".reshape(-1)", ".reshape(-2)", "numpy takes any negative size as the "
         "unknown one"),
        ("PandaKinematics._error", "e[3:] = rotation_log(Tt[:3, :3] @ T[:3, :3].T)", "", "rotation_log reads "
         "rows 0-2 and columns 0-2 only: a 4x3 or 3x4 product has the same entries there"),
        ("PandaKinematics._lm", "lam_scale *= 8.0", "lam_scale *= 9.0", "convergence speed only: the damping's "
         "growth per refused step, 8 or 9, changes 60 seeded descents by under 1 % (703 vs 707 iterations, the "
         "same 50 solved); test_a_single_descent_from_the_start_pose_solves_most_of_the_workspace_quickly "
         "catches the damping that never falls and the high floor"),
        ("PandaKinematics._lm", "if lam_scale > 1e8:", "", "precision only: lam_scale is 8^k 0.3^m (floored at "
         "1e-3); it passes 1e8 in one step of x8, so the threshold's exact value or strictness changes nothing"),
        ("PandaKinematics._lm", "stall = 99", "stall = 100", "the loop ends for stall >= 99 right after, and the "
         "outer check stall >= 8 ends it too"),
        ("PandaKinematics._lm", "if stall >= 99:", "", "a descent whose step was refused has stall 99 and q, E "
         "unchanged: the outer loop's next check (stall >= 8) ends it with the same result"),
        ("PandaKinematics.solve_ik", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("PandaKinematics.solve_ik", "dtype=float", ", )", _FLOAT_ARGS),
        ("PandaKinematics.solve_ik", "> 1e-6 or np.linalg.det(Rt) < 0.0:", ">= 1e-6 or", "precision only: an "
         "orthonormality error of exactly 1e-6"),
        ("PandaKinematics.solve_ik", "> 1e-6 or np.linalg.det(Rt) < 0.0:", "np.linalg.det(Rt) <= 0.0:", "a matrix "
         "that passes the orthonormality check has determinant +-1, never 0"),
        ("PandaKinematics.solve_ik", "if np.any(lo >= hi):", "if np.any(lo > hi):", "precision only: lo == hi "
         "needs the margin to be half a joint's range to the last bit"),
        ("PandaKinematics.solve_ik", "if dist > self._reach[idx] + 1e-3:", "if dist >=", "precision only: a target "
         "exactly 1 mm beyond the reach bound (itself sound by 1 mm)"),
        ("PandaKinematics.solve_ik", "timed_out = False", "", "overwritten by the first attempt's result; without "
         "an attempt the deadline check has set it"),
        ("PandaKinematics.solve_ik", "if time.perf_counter() >= deadline:", "if time.perf_counter() > deadline:",
         "precision only: the clock reading exactly the deadline"),
        ("PandaKinematics.solve_ik", "elif best is None or E < best[0]:", "E <= best[0]", "precision only: two "
         "failed attempts with exactly the same error"),
        ("rotation_log", "if theta < 1e-5:", "if theta <= 1e-5:", _CONTINUOUS),
        ("rotation_log", "if theta < math.pi - 1e-3:", "", "precision only: both branches are exact in real "
         "arithmetic wherever 1 - c is not small (theta > 2.1 rad): the branch point moves, the result by rounding"),
        ("rotation_log", "one_c = 1.0 - c", "one_c = 2.0 - c", "one_c only scales the three diagonal entries "
         "alike (it is > 0 either way): the largest is the same"),
        ("rotation_log", "diag = ((r00 - c) / one_c, (r11 - c) / one_c, (r22 - c) / one_c)", "", "the choice of "
         "column only keeps its axis component away from 0: the mutated weights pick an entry at least half the "
         "largest (a weight (1 - c)^2 ~ 4), or the same one (r + c gives a^2 - 1 <= 0): the axis to rounding"),
        ("rotation_log", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("rotation_log", "dtype=float", ", )", _FLOAT_ARGS),
        ("rotation_log", "if axis[0] * wx + axis[1] * wy + axis[2] * wz < 0.0:", "<= 0.0:", "the dot product is "
         "2 sin(theta) > 0 for the right sign: 0 only at theta = pi, where both signs are the same rotation"),
        ("matrix_to_quaternion", "[:3, :3]", "[:4, :3]", "only R[0..2, 0..2] is read"),
        ("matrix_to_quaternion", "[:3, :3]", "[:3, :4]", "only R[0..2, 0..2] is read"),
        ("matrix_to_quaternion", "q /= np.linalg.norm(q)", "q *= np.linalg.norm(q)", "precision only: q is "
         "unit length to a few ulp before this normalisation, so multiplying or dividing by its norm differs by ulps"),
        ("matrix_to_quaternion", "return -q if q[3] < 0.0 else q", "q[3] <= 0.0", "at w = 0 (a half turn) q and "
         "-q are the same rotation and both have w >= 0"),
        ("PandaKinematics.__init__", "t = self._tool[i][:3, 3]", "[:4, 3]", "only t[0], t[1], t[2] are read"),
        ("matrix_to_quaternion", "dtype=float", "dtype=None", _FLOAT_ARGS),
        ("matrix_to_quaternion", "dtype=float", ", )", _FLOAT_ARGS),
        ("PandaKinematics.__init__", "round(ca, 15), round(sa, 15)", "round(", "the Panda's DH twists are 0 and "
         "+-pi/2: their cos and sin round to exactly 0 and +-1 at any of these precisions (integer, 15, 16 digits)"),
        ("PandaKinematics.__init__", "A = np.zeros((NUM_JOINTS, 4, 4))", "np.zeros((NUM_JOINTS, 5, 4))",
         "only A[:, :3, :] is read: an extra row is never used"),
        ("PandaKinematics.__init__", "A[i, 3, 3] = 1.0", "A[i, 3, 3] = ", "only A[:, :3, :] is read (the chain "
         "uses the 3x4 part): the last row is never used"),
    ],
    "franka_sim_hw": [
        ("FrankaSimHW._resync", "-1.0 if self._q_d[3] < 0.0 else 1.0", "or True else 1.0", _Q4_NEGATIVE),
        ("FrankaSimHW._resync", "-1.0 if self._q_d[3] < 0.0 else 1.0", "self._q_d[3] <= 0.0 else", _Q4_NEGATIVE),
        ("FrankaSimHW._resync", "-1.0 if self._q_d[3] < 0.0 else 1.0", "self._q_d[3] < 1.0 else", _Q4_NEGATIVE),
        ("FrankaSimHW._resync", "-1.0 if self._q_d[3] < 0.0 else 1.0", "< 0.0 else 2.0", _Q4_NEGATIVE),
        ("FrankaSimHW._limit_torque_rate", "dtype=float", "dtype=None", "its one caller passes the effort command "
         "buffer, a float array: np.array copies it as floats either way"),
        ("FrankaSimHW._limit_torque_rate", "dtype=float", ", )", "its one caller passes the effort command "
         "buffer, a float array: np.array copies it as floats either way"),
        ("FrankaSimHW.clear_errors", "self._collisions = []", "self._collisions = None", "_collisions is only "
         "tested for truth (write), and read() gives it a new list"),
        ("FrankaSimHW.hold_position", "self._update_mode(restart=False)", "restart=None", "restart is only "
         "tested for truth"),
        ("FrankaSimHW._hold_cycle", "clipped = (q_n < self._hold_lo) | (q_n > self._hold_hi)", "",
         _HOLD_STAYS_INSIDE),
        ("FrankaSimHW._hold_cycle", "np.clip(q_n, self._hold_lo, self._hold_hi, out=q_n)", "", _HOLD_STAYS_INSIDE),
        ("FrankaSimHW._hold_cycle", "v_n[clipped] = 0.0", "", _HOLD_STAYS_INSIDE),
        ("FrankaSimHW._hold_cycle", "np.where(room > 1e-12,", "np.where(room >= 1e-12,", "precision only: at "
         "a room of exactly 1e-12 rad the brake needed is v^2/2e-12 per second, which stops every |v| > 2e-9 rad/s "
         "in one period, as the infinite one does"),
        ("FrankaSimHW.*", "self._apply(tau, g)", "self._apply(tau, None)", "_apply does not use g"),
        ("FrankaSimHW._hold_cycle", "room = np.where(v > 0,", "room = np.where(v >= 0,", "only a joint at rest "
         "(v == 0) changes side, and its room enters only v^2/2room = 0 (or the inf of no room): it stays at rest"),
        ("FrankaSimHW._check_stopping", "ub = q_n + dq_n * np.abs(dq_n) * self._half_inv_a",
         "ub = q_n + dq_n * np.abs(dq_n) / self._half_inv_a", "the fast path only skips work: v|v| * 2a is a "
         "larger bound than v|v| / 2a (a = ddq_max >= 7.5 > 0.5), so it sends more samples to the full check, "
         "which gives the same answer"),
        ("FrankaSimHW._check_stopping", "(ub <= self._q_hi) & (ub >= self._q_lo)", "(ub < self._q_hi)", _FAST_PATH),
        ("FrankaSimHW._check_stopping", "(ub <= self._q_hi) & (ub >= self._q_lo)", "(ub > self._q_lo)", _FAST_PATH),
        ("FrankaSimHW._check_stopping", "if stop[i] > self._q_hi[i] else", "if stop[i] >= self._q_hi[i] else",
         "reached only for a joint in bad, whose stop is > q_hi or < q_lo (< q_hi), never exactly q_hi: >= picks the "
         "same limit"),
        ("FrankaSimHW.do_switch", 'getattr(info, "name", info)', 'getattr(info, "name", None)', _INFOS_HAVE_NAMES),
        ("FrankaSimHW.do_switch", 'getattr(info, "name", info)', 'getattr(info, "name", )', _INFOS_HAVE_NAMES),
        ("FrankaSimHW._update_mode", "self._holding = False", "self._holding = None", "_holding is only tested "
         "for truth"),
        ("FrankaSimHW.write", "cartesian_impedance = False", "cartesian_impedance = None", "only tested for truth"),
        ("FrankaSimHW.write", "tau_eff = None", 'tau_eff = ""', "in a mode without torque commands the mutant stores "
         "np.array('') as the last torque command, which only the torque modes read, and every way into one "
         "resets it first (_resync: a mode change outside a reflex, error recovery)"),
        ("FrankaSimHW._impedance", "g = None", 'g = ""', "its one use is _apply(tau, g), which does not use g "
         "(tau_J_d is derived from the applied torque when the state is read)"),
        ("FrankaSimHW._check_stopping", "bad = (stop > self._q_hi) | (stop < self._q_lo)", "(stop >= self._q_hi)",
         "precision only: differs for a stop exactly on the limit to the last bit"),
        ("FrankaSimHW._check_stopping", "bad = (stop > self._q_hi) | (stop < self._q_lo)", "(stop <= self._q_lo)",
         "precision only: differs for a stop exactly on the limit to the last bit"),
    ],
    "joint_command": [
        ("CommandTable.__init__", "dtype=np.int64", "np.zeros(n, ", "the snapshot's joint_seq is made int64 by "
         "_ro_int whatever this array's dtype, and a float count compares the same"),
        ("_ro_int", "dtype=np.int64", "np.array(values, ", "values is the table's int64 array: the copy is int64 "
         "without the dtype too"),
        ("_numbers", "if type(x) is float:", "if type(None) is float:", "the fast path only skips work: a float "
         "passes the full check too, and float(x) of a float is x"),
        ("_speed_problem", "if 0.0 < x < MIN_SPEED:", "if 0.0 < x <= MIN_SPEED:", "x == MIN_SPEED passes the "
         "range check before: this line is not reached with it"),
        ("_speed_problem", "{_fmt(x, MIN_SPEED, vmax)}", "{_fmt(x, vmax)}", "this text is for x <= 0 or x > "
         "vmax (0 < x < MIN_SPEED has its own): x never looks like MIN_SPEED there"),
        ("command_tag", '"frame_id", "")', '"frame_id", None)', "a missing frame_id becomes '' on the next line "
         "either way (None is not a str)"),
    ],
    "controller_manager": [
        ("_SwitchRequest.__init__", 'self.reason = ""', "self.reason = ", "reason is read only after _withdraw "
         "has set it"),
        ("_SwitchRequest.__init__", "self.problems: list = []", "None", "problems is only tested for truth, "
         "after _apply has set it (a withdrawn request keeps the empty default: [] and None are both false)"),
        ("ControllerManager._apply_pending", "req.status = _APPLIED", "req.status = None", "nothing reads "
         "_APPLIED: the waiters test only for _QUEUED and _WITHDRAWN"),
        ("ControllerManager._apply_pending", "if _time.monotonic() > req.deadline:", ">=", "a clock reading "
         "exactly equal to the deadline cannot be arranged; either way the request is late by then"),
        ("ControllerManager._await_pending", "if remaining > 0:", "if remaining >= 0:", "a remaining time of "
         "exactly 0.0 cannot be arranged; waiting 0 s is not waiting"),
        ("ControllerManager._await_pending", "self._withdraw(req,", "self._withdraw(req, None)", "the reason of a "
         "start_asap request withdrawn here is never read: its caller returned when it was queued"),
        ("ControllerManager._switch_locked", "req.done.wait(max(0.0,", "req.done.wait(max(1.0,", "waiting longer "
         "only delays the same answer: the loop itself withdraws a request past its deadline (_apply_pending), so "
         "it is never applied late"),
        ("ControllerManager.reload_libraries", "self._switch_locked([], running,", "self._switch_locked(None,",
         "None start names are the empty list (_names)"),
        ("ControllerManager.reload_libraries", "BEST_EFFORT, False, 0.0)", "BEST_EFFORT, None, 0.0)",
         "start_asap is only tested for truth"),
    ],
    "claim_policy": [
        ("_short", 'rsplit("::", 1)[-1]', 'rsplit("::", )[-1]', "the last part is the same without maxsplit"),
        ("_short", 'rsplit("::", 1)[-1]', 'rsplit("::", 2)[-1]', "the last part is the same with maxsplit 2"),
        ("franka_conflict", "i == EFFORT_JOINT_INTERFACE", "i != EFFORT_JOINT_INTERFACE", "only reached with "
         "exactly two interfaces on the resource: one is effort iff one is not"),
    ],
    "fci_kernel": [
        ("_joint_sample", "abs(dq) <= c[_C_DQ_MAX, i]", "abs(dq) < c[_C_DQ_MAX, i]", _DECLINED),
        ("_joint_sample", "abs(ddq) <= c[_C_DDQ_MAX, i]", "abs(ddq) < c[_C_DDQ_MAX, i]", _DECLINED),
        ("_joint_sample", "abs(dddq) <= c[_C_DDDQ_MAX, i]", "abs(dddq) < c[_C_DDDQ_MAX, i]", _DECLINED),
        ("_joint_sample", "q <= c[_C_Q_MAX, i]", "q < c[_C_Q_MAX, i]", _DECLINED),
        ("_joint_sample", "q >= c[_C_Q_MIN, i]", "q > c[_C_Q_MIN, i]", _DECLINED),
        ("_joint_sample", "if k != 1.0:", "if k != 2.0:", "the filter step with k = 1, last + 1.0 (x - last), "
         "gives x back to the bit for the samples within the limits (10^6 random pairs tried: none differed; "
         "test_compiled_sample_without_filter_or_limiter_commits_the_command_itself checks 600 more)"),
    ],
    "franka_sim_hw_kernel": [
        ("FrankaSimHW.write", "self._apply(tau, g)", "self._apply(tau, None)", "_apply does not use g"),
        ("FrankaSimHW.write", "cartesian_impedance = False", "cartesian_impedance = None", "only tested for truth"),
        ("FrankaSimHW.write", "tau_eff = None", 'tau_eff = ""', "in a mode without torque commands the mutant stores "
         "np.array('') as the last torque command, which only the torque modes read, and every way into one "
         "resets it first (_resync: a mode change outside a reflex, error recovery)"),
        ("_track_joint", "q[i] >= c[_T_Q_LO, i]", "q[i] > c[_T_Q_LO, i]", _DECLINED),
        ("_track_joint", "q[i] <= c[_T_Q_HI, i]", "q[i] < c[_T_Q_HI, i]", _DECLINED),
        ("_track_joint", "abs(dq[i]) <= c[_T_DQ_MAX, i]", "abs(dq[i]) < c[_T_DQ_MAX, i]", _DECLINED),
        ("FrankaSimHW._estimate_external", "ACCELERATION_PHASE, inclusive=True)", "ACCELERATION_PHASE, ",
         _EXACT_LIMIT + " (inclusive None or left out is the strict check: they differ only for a desired "
         "acceleration exactly at ACCELERATION_PHASE)"),
        ("FrankaSimHW._estimate_external", "c = self._chain", "c = None", "the numpy path is the kernel's fallback and "
         "computes the same estimate (to 1e-9 Nm: test_compiled_estimate_equals_the_numpy_path); under "
         "FRANKA_PI_JIT=0 _chain is None already"),
        ("FrankaSimHW._estimate_external", "self._wrench_fresh = False", "self._wrench_fresh = None",
         "_wrench_fresh is only tested for truth"),
        ("FrankaSimHW._estimate_external", "out=self._abs7)", "out=None)", "a scratch array (no allocation): "
         "nothing else reads it"),
        ("FrankaSimHW._estimate_external", "out=self._abs7)", "self.tau_ext, )", "a scratch array (no "
         "allocation): nothing else reads it"),
        ("FrankaSimHW._estimate_external", "self._collisions = []", "self._collisions = None", "_collisions is "
         "only tested for truth (write), and the next read gives it a new list"),
        ("FrankaSimHW._estimate_external", "and not (self._in_reflex or self._holding)",
         "or not (self._in_reflex or self._holding)", _HOLD_INVARIANT),
        ("FrankaSimHW._estimate_external", "and not (self._in_reflex or self._holding)",
         "(self._in_reflex and self._holding)", _HOLD_INVARIANT),
    ],
    "rigid_body": [
        # scratch arrays made larger: the kernel reads and writes only their first 3 (or 7) entries
        ("_rnea", "np.zeros((n, 3", "np.zeros((n, 4", _SCRATCH),
        ("_rnea", "np.zeros((n, 3, 3))", "np.zeros((n, 3, 4))", _SCRATCH),
        ("_rnea", "np.zeros((3, 3))", "np.zeros((4, 3))", _SCRATCH),
        ("_rnea", "np.zeros((3, 3))", "np.zeros((3, 4))", _SCRATCH),
        ("_rnea", "np.zeros(3)", "np.zeros(4)", _SCRATCH),
        ("_rnea", "np.eye(3)", "np.eye(4)", _SCRATCH),
        ("_mass_matrix", "np.zeros(7)", "np.zeros(8)", _SCRATCH),
        ("_mass_matrix", "np.zeros(3)", "np.zeros(4)", _SCRATCH),
        # the symmetrisation of M: the columns of the inverse dynamics are symmetric to rounding already,
        # and each mutated loop still averages every pair once or more (or the same pairs from the other side)
        ("_mass_matrix", "for i in range(7):", "for i in range(8):", _SYMMETRIC),
        ("_mass_matrix", "for j in range(i + 1, 7):", "for j in range(", _SYMMETRIC),
        ("chain_from_bullet", "dtype=float", "dtype=None", "PyBullet returns tuples of floats"),
        ("chain_from_bullet", "dtype=float", ", )", "PyBullet returns tuples of floats"),
        ("chain_from_bullet", "info[j][2] != 4]", "info[j][3] != 4]", "the fixed joints counted as movable "
         "too: PyBullet's resetJointState on a fixed joint is a no-op, and its saved state is put back as is"),
        ("chain_from_bullet", "info[j][2] != 4]", "info[j][2] != 5]", "the fixed joints counted as movable "
         "too: PyBullet's resetJointState on a fixed joint is a no-op, and its saved state is put back as is"),
        ("chain_from_bullet", "computeForwardKinematics=1)", "computeForwardKinematics=2)", "the flag is only "
         "tested for truth"),
        ("chain_from_bullet", "computeForwardKinematics=1)", "j, )", "PyBullet 3.2.7's resetJointState "
         "updates the links' world frames itself: the flag (kept: the documented way) changes nothing there"),
        ("chain_from_bullet", "pose({j: 0.5})", "pose({j: 1.5})", "any turn strictly between 0 and pi gives "
         "the same axis (normalised) and the same pivot"),
        ("chain_from_bullet", "rcond=None)", ", )", "numpy 2's default rcond is None's: both cut the zero "
         "singular value of I - Rw (a rotation's axis direction)"),
        ("_arg", ".reshape(-1)", ".reshape(-2)", "numpy (2.4) takes any negative size as the unknown one"),
        ("_rnea", "d0 = d1 = d2 = 0.0", "d0 = d1 = d2 = 1.0", "d is used only as d x g, and g (what the "
         "links beyond transmit) is zero for the last link, the only one that keeps the initial d"),
    ],
    "trajectory": [
        ("JointPid.compute", "if dt > 0.0:", "if dt >= 0.0:", "dt = 0 adds e * 0 = 0 to the integral (e is finite: "
         "desired minus measured, both finite)"),
        ("Segment.sample_into", "if tau < 0.0:", "if tau <= 0.0:", "at tau = 0 both leave tau at 0"),
        ("Segment.sample_into", "elif tau > self.t1 - self.t0:", "elif tau >= self.t1 - self.t0:",
         "at tau = T both leave tau at T"),
        ("Trajectory.sample_into", "if t < starts[i]:", "if t <= starts[i]:", "segments start strictly one after "
         "another (make_segment refuses T <= 0), so at t == starts[i] segment_at(t) finds i again"),
        ("Waypoints.kind_to", "start_full: bool = False", "start_full: bool = True", "every caller passes "
         "start_full"),
        ("parse_trajectory", "if m > 1:", "if m >= 1:", "with one point np.diff(times) is empty: nothing to check"),
        ("parse_trajectory", "dtype=float)[perm]", "dtype=None)[perm]", _FLOAT_ARGS + " (the values are checked "
         "to be real numbers just before)"),
        ("parse_trajectory", "dtype=float)[perm]", ", )[perm]", _FLOAT_ARGS + " (the values are checked to be "
         "real numbers just before)"),
        ("make_segment", "dtype=float)", "dtype=None)", _FLOAT_ARGS),
        ("make_segment", "dtype=float)", ", )", _FLOAT_ARGS),
        ("hold_segment", "dtype=float)", "dtype=None)", _FLOAT_ARGS),
        ("hold_segment", "dtype=float)", ", )", _FLOAT_ARGS),
        ("goal_tolerances", "dtype=float)", "dtype=None)", _FLOAT_ARGS + " (Tolerances holds float arrays)"),
        ("goal_tolerances", "dtype=float)", ", )", _FLOAT_ARGS + " (Tolerances holds float arrays)"),
        ("_check_waypoints", "(v > np.asarray(limits.dq_max)", "(v >= np.asarray(limits.dq_max)", _EXACT_LIMIT),
        ("_check_waypoints", "(a > np.asarray(limits.ddq_max)", "(a >= np.asarray(limits.ddq_max)", _EXACT_LIMIT),
        ("_stationary_taus", "(h_lo < b[0])", "(h_lo <= b[0])", _HULL_PICKS_MORE),
        ("_stationary_taus", "(h_hi > b[1])", "(h_hi >= b[1])", _HULL_PICKS_MORE),
        ("_stationary_taus", "(h_lo < b[0])", "(h_lo < b[1])", _HULL_PICKS_MORE + " (lo < hi: every joint below lo "
         "is below hi)"),
        ("_check_motion", "[(lo - span, hi + span), (-vmax, vmax)]", "(lo + span, hi + span)", _HULL_PICKS_MORE),
        ("_check_motion", "[(lo - span, hi + span), (-vmax, vmax)]", "(lo - span, hi - span)", _HULL_PICKS_MORE),
        ("_check_motion", "[(lo - span, hi + span), (-vmax, vmax)]", "(+vmax, vmax)", _HULL_PICKS_MORE),
        ("_check_motion", "bounds.append((-amax, amax))", "bounds.append((+amax, amax))", _HULL_PICKS_MORE),
        ("_stop_worst", "(None, (-vcap, vcap), (-amax, amax))", "(+vcap, vcap)", _HULL_PICKS_MORE),
        ("_stop_worst", "(None, (-vcap, vcap), (-amax, amax))", "(+amax, amax)", _HULL_PICKS_MORE),
        ("_check_motion", "if np.max(beyond) > 0.0:", "if np.max(beyond) >= 0.0:", _EXACT_LIMIT),
        ("_check_motion", "if np.max(ratio) > 1.0:", "if np.max(ratio) >= 1.0:", _EXACT_LIMIT),
        ("_polyval_rows", "out = out * s + C[:, k]", "out = out * s - C[:, k]", "subtracting every coefficient gives "
         "-p(s) exactly (for the derivative's rows too): Newton's step p / p' and the |p| comparisons are the same"),
        ("_roots_inside", "(np.abs(z.imag) <= 1e-6)", "(np.abs(z.imag) < 1e-6)", "precision only: an eigenvalue "
         "whose imaginary part is 1e-6 to the last bit"),
        ("_roots_inside", "(z.real > -0.25) & (z.real < 1.25)", "(z.real >= -0.25)", _CANDIDATE_WINDOW),
        ("_roots_inside", "(z.real > -0.25) & (z.real < 1.25)", "(z.real > -1.25)", _CANDIDATE_WINDOW),
        ("_roots_inside", "(z.real > -0.25) & (z.real < 1.25)", "(z.real <= 1.25)", _CANDIDATE_WINDOW),
        ("_polish", "out=np.zeros_like(f), where=slope != 0.0)", "out=np.zeros_like(f), )", _FLAT_START),
        ("_polish", "out=np.zeros_like(f), where=slope != 0.0)", "where=slope != 1.0)", _FLAT_START + "; a slope of "
         "exactly 1.0 to the last bit skips one step there"),
        ("_polish", "out=np.zeros_like(f), where=slope != 0.0)", "out=None, where=slope != 0.0)",
         _FLAT_START + " (out=None leaves those entries as whatever the new array held: a step there is kept only "
         "if it lowers |p|, which moves a candidate that is no root to another point of the curve)"),
        ("_polish", "out=np.zeros_like(f), where=slope != 0.0)", "np.divide(f, slope, where=slope != 0.0)",
         _FLAT_START + " (out=None leaves those entries as whatever the new array held: a step there is kept only "
         "if it lowers |p|, which moves a candidate that is no root to another point of the curve)"),
        ("_polish", "better = np.abs(f_new) < np.abs(f)", "better = np.abs(f_new) <= np.abs(f)", "precision only: "
         "a step that leaves |p| the same to the last bit"),
        ("_polish", "for _ in range(3):", "for _ in range(4):", "a fourth step starts from a root found to the last "
         "bits (an eigenvalue is within 1e-5 of its root and Newton squares the error: 1e-10, 1e-20) and is kept "
         "only where it lowers |p|"),
        ("stop_trajectory", "if T >= T_j:", "if T > T_j:", "precision only: a duration exactly on the jerk bound, to "
         "the last bit, is tried or skipped; the bound is only necessary, not sufficient"),
        ("_bernstein_matrix", "if j <= i else 0.0", "if (j <= i) or True else 0.0", "math.comb(i, j) is 0 for "
         "j > i: the formula gives the same 0.0 there"),
        ("_roots_inside", "> 1e-12 * np.max(np.abs(Q), axis=1)", "> 1e-12 / np.max(np.abs(Q), axis=1)",
         "precision only: the threshold decides whether a negligible leading coefficient is dropped; kept, it "
         "adds a root far outside (0, 1) and leaves the others as they are (LAPACK balances the companion matrix: "
         "-500 + 1000 s + 1e-10 s^2 gives 0.5 exactly either way)"),
        ("_roots_inside", "Q = Q[:, :D + 1]", "Q = Q[:, :D + 2]", "the extra column (where there is one) is above "
         "every row's degree, zero, and the companion matrix reads columns 0 to D - 1 only"),
        ("_roots_inside", "for d in range(int(degree.min()), D):", "for d in range(D):", "no row has a degree below "
         "the smallest: the extra rounds select no row and change nothing"),
        ("_roots_inside", "np.abs(z.imag) <= 1e-9", "np.abs(z.imag) < 1e-9", "precision only: a root whose "
         "imaginary part is 1e-9 to the last bit"),
        ("path_violation", "(np.abs(err) > lim)", "(np.abs(err) >= lim)", _EXACT_TOL_JTC),
        ("goal_violation", "(np.abs(err) > lim)", "(np.abs(err) >= lim)", _EXACT_TOL_JTC),
        ("rebridge", "if t_end - t < CHECK_PERIOD:", "if t_end - t <= CHECK_PERIOD:", "precision only: the first "
         "point exactly one cycle ahead, to the last bit (t_end - t is a difference of two times)"),
        ("rebridge", "lambda k: _where(k, first, first + 1))", "_where(k, first, ", "rebridge checks one "
         "segment, k = 0, whose label (from the current state) does not use m"),
        ("build_trajectory", "(last_kind == QUINTIC and np.any(wp.accelerations[m - 1] != 0.0))",
         "(last_kind == QUINTIC or np.any(", "differs only for a cubic end at rest with accelerations given: its "
         "tail starts from a = 0 (a_end) and v = 0, and a stop from rest is the hold itself"),
        ("stop_trajectory", "dtype=float)", "dtype=None)", _FLOAT_ARGS),
        ("stop_trajectory", "dtype=float)", ", )", _FLOAT_ARGS),
        ("stop_trajectory", "np.max(np.abs(v)) < 1e-9", "np.max(np.abs(v)) <= 1e-9", _EXACT_LIMIT),
        ("stop_trajectory", "np.max(np.abs(a)) < 1e-9", "np.max(np.abs(a)) <= 1e-9", _EXACT_LIMIT),
        ("stop_trajectory", "zero = np.zeros_like(p)", "np.zeros_like(None)", "np.zeros_like(None) is a 0-d zero, "
         "which make_segment broadcasts like the zero vector"),
        ("stop_trajectory", "last, rising = math.inf, 0", "last, rising = math.inf, 1", "the first step sets rising "
         "again (no violation is above math.inf), so its start value is never used"),
        ("stop_trajectory", "worst < best[0]:", "worst <= best[0]:", "precision only: two durations' violations "
         "equal to the last bit"),
        ("stop_trajectory", "if worst <= 1.0:", "if worst < 1.0:", _EXACT_LIMIT),
        ("stop_trajectory", "if worst > last else 0", "if worst >= last else 0", "precision only: two durations' "
         "violations equal to the last bit"),
    ],
}


# -- mutant names -------------------------------------------------------------------------------

def function_key(mutant: str) -> str:
    """'pkg.mod.xǁClassǁmethod__mutmut_3' -> 'Class.method'; 'pkg.mod.x_func__mutmut_3' -> 'func'."""
    tail = mutant.rsplit(".", 1)[-1] if "ǁ" not in mutant else mutant[mutant.index("xǁ"):]
    tail = re.sub(r"__mutmut_\d+$", "", tail)
    if tail.startswith("xǁ"):
        cls, meth = tail[2:].split("ǁ", 1)
        return f"{cls}.{meth}"
    return tail[2:] if tail.startswith("x_") else tail


def selected(mod: Module, key: str) -> bool:
    return not mod.functions or any(fnmatch.fnmatchcase(key, p) for p in mod.functions)


# -- running ------------------------------------------------------------------------------------

def _devel_package() -> str:
    for entry in os.environ.get("PYTHONPATH", "").split(os.pathsep):
        cand = os.path.join(entry, PKG, "msg")
        if entry and os.path.isdir(cand):
            return os.path.dirname(cand)
    raise SystemExit("mutation: the generated messages were not found on PYTHONPATH: run me inside ./env.sh")


def prepare(name: str, mod: Module, fast: bool = True, work: str = "") -> str:
    """A fresh scratch project for one module: its own copy of src/ (with the generated messages),
    test/unit, the data files, and a pyproject.toml configuring mutmut for that module."""
    work = work or os.path.join(SCRATCH, name)
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(os.path.join(work, "test"))
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(os.path.join(ROOT, "src"), os.path.join(work, "src"), ignore=ignore)
    devel = _devel_package()
    for sub in ("msg", "srv", "cfg"):
        if os.path.isdir(os.path.join(devel, sub)):
            shutil.copytree(os.path.join(devel, sub), os.path.join(work, "src", PKG, sub), ignore=ignore)
    shutil.copytree(os.path.join(ROOT, "test", "unit"), os.path.join(work, "test", "unit"), ignore=ignore)
    for entry in DATA:
        if os.path.exists(os.path.join(ROOT, entry)):
            os.symlink(os.path.join(ROOT, entry), os.path.join(work, entry))
    _no_mutate_log_calls(os.path.join(work, "src", PKG, mod.path))
    _patch_conftest(work, fast)
    _write_toml(work, mod)
    return work


#: Property tests get at most this many examples in a module's run (``make test`` keeps their own counts,
#: and a ``--recheck`` of the survivors runs them in full): fewer examples can only let a mutant survive,
#: never kill one, so the score of a run is a lower bound of the full-count score.
MUTATION_MAX_EXAMPLES = 10

#: A mutant is killed by timeout when its worker has used (estimated test time + 1 s) * 2 * this much CPU
#: time (mutmut's default 15, i.e. 30x the unmutated tests: a mutant that makes a test loop until its
#: bound then held a worker for minutes); 10x is still far beyond the slowdown of any surviving mutant.
MUTATION_TIMEOUT_MULTIPLIER = 5.0

_CONFTEST_RUN = f"""

# -- added by tools/mutation.py for a module's run (not in the repository) --
import hypothesis as _hypothesis

_MUTATION_MAX_EXAMPLES = {MUTATION_MAX_EXAMPLES}
_settings_init = _hypothesis.settings.__init__


def _capped_settings_init(self, parent=None, **kw):
    if isinstance(kw.get("max_examples"), int) and kw["max_examples"] > _MUTATION_MAX_EXAMPLES:
        kw["max_examples"] = _MUTATION_MAX_EXAMPLES
    _settings_init(self, parent, **kw)


_hypothesis.settings.__init__ = _capped_settings_init
_hypothesis.settings.register_profile("mutation", deadline=None, max_examples=_MUTATION_MAX_EXAMPLES)
_hypothesis.settings.load_profile("mutation")
"""

_CONFTEST_ALWAYS = """

# -- added by tools/mutation.py (not in the repository) --
from hypothesis import settings as _settings

if "mutation" not in _settings._profiles:
    _settings.register_profile("mutation", deadline=None)
    _settings.load_profile("mutation")


def pytest_collection_modifyitems(session, config, items):
    # Quickest tests first (mutmut's measured durations; mutmut stops at the first failure): a mutant
    # is killed by the same tests, sooner.
    import json as _json
    import os as _os

    if _os.path.exists("mutmut-stats.json"):
        with open("mutmut-stats.json", encoding="utf-8") as fh:
            duration = _json.load(fh).get("duration_by_test", {})
        items.sort(key=lambda item: duration.get(item.nodeid, 0.0))
"""


def _write_toml(work: str, mod: Module) -> None:
    """pyproject.toml configuring mutmut for the module (its tests as listed in MODULES now)."""
    toml = [
        "[tool.mutmut]",
        'source_paths = ["src"]',
        f'only_mutate = ["src/{PKG}/{mod.path}"]',
        "pytest_add_cli_args_test_selection = [" + ", ".join(f'"test/unit/{t}"' for t in mod.tests) + "]",
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "--hypothesis-seed=0", "-q"'
        + "".join(f', "--deselect", "test/unit/{d}"' for d in mod.deselect) + "]",
        "also_copy = [" + ", ".join(f'"{e}"' for e in DATA if os.path.exists(os.path.join(ROOT, e))) + "]",
        "use_git_change_detection = false",
        f"timeout_multiplier = {MUTATION_TIMEOUT_MULTIPLIER}",
        "",
        "[tool.pytest.ini_options]",
        'testpaths = ["test/unit"]',
        "timeout = 300",
        "",
    ]
    with open(os.path.join(work, "pyproject.toml"), "w", encoding="utf-8") as fh:
        fh.write("\n".join(toml))


def _patch_conftest(work: str, fast: bool = True) -> None:
    """Mutmut's trampolines make every call slower: no hypothesis deadline turns that into a failure.
    Every mutant runs its tests quickest first; ``fast`` (a module's run, not a recheck) caps the
    property tests' examples at MUTATION_MAX_EXAMPLES."""
    with open(os.path.join(work, "test", "unit", "conftest.py"), "a", encoding="utf-8") as fh:
        fh.write((_CONFTEST_RUN if fast else "") + _CONFTEST_ALWAYS)


def _no_mutate_log_calls(path: str) -> None:
    """Mark every line of every log call in ``path`` with mutmut's '# pragma: no mutate'."""
    with open(path, encoding="utf-8") as fh:
        source = fh.read()
    lines = source.split("\n")
    marked = set()
    for node in ast.walk(ast.parse(source)):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in LOG_METHODS
                and isinstance(node.func.value, ast.Name) and node.func.value.id in LOGGERS):
            marked.update(range(node.lineno, node.end_lineno + 1))
    for n in sorted(marked):
        if not lines[n - 1].rstrip().endswith("\\"):
            lines[n - 1] = lines[n - 1].rstrip() + "  # pragma: no mutate"
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))


def mutmut(work: str, *args: str, capture: bool = False) -> subprocess.CompletedProcess:
    # FRANKA_PI_JIT=0: the compiled kernels run as the Python functions they are, so that mutmut's
    # trampolines reach their mutants, and the numpy paths beside them run on every cycle as before.
    return subprocess.run([sys.executable, "-m", "mutmut", *args], cwd=work, text=True,
                          env=dict(os.environ, FRANKA_PI_JIT="0"),
                          stdout=subprocess.PIPE if capture else None, stderr=subprocess.STDOUT if capture else None)


def load_statuses(work: str, mod: Module) -> dict:
    meta = os.path.join(work, "mutants", "src", PKG, mod.path + ".meta")
    with open(meta, encoding="utf-8") as fh:
        data = json.load(fh)
    sys.path.insert(0, work)
    from mutmut.stats import status_by_exit_code  # noqa: E402 - mutmut is on PYTHONPATH only here

    return {k: status_by_exit_code[v] for k, v in data["exit_code_by_key"].items()}


def mutated_line(diff: str) -> tuple:
    """(original, mutated) lines of a mutmut diff, stripped."""
    minus = [ln[1:].strip() for ln in diff.splitlines() if ln.startswith("-") and not ln.startswith("---")]
    plus = [ln[1:].strip() for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    return " / ".join(minus), " / ".join(plus)


_DIFFS = """
import json, sys
from mutmut.mutation.diff_apply import get_diff_for_mutant
print(json.dumps({k: get_diff_for_mutant(k) for k in json.load(sys.stdin)}))
"""


def diffs(work: str, keys: list) -> dict:
    """mutmut's diff of each mutant, in one process."""
    proc = subprocess.run([sys.executable, "-c", _DIFFS], cwd=work, input=json.dumps(keys), text=True,
                          capture_output=True, check=True)
    return json.loads(proc.stdout)


def _line_of(source_lines: list, text: str, near: int) -> int:
    """1-based line of ``text`` in the source, the occurrence at or after line ``near``."""
    hits = [i + 1 for i, ln in enumerate(source_lines) if ln.strip() == text]
    after = [h for h in hits if h >= near]
    return (after or hits or [0])[0]


def _line_in_diff(diff: str, source_lines: list, text: str, function_line: int) -> int:
    """Source line of the mutation from mutmut's diff of the function (its hunk counts lines from the
    ``def``): tells apart equal lines of one function; 0 if it does not match the source."""
    m = re.search(r"^@@ -(\d+)", diff, re.M)
    if not m or not function_line:
        return 0
    ctx = 0
    for ln in diff[m.end():].splitlines()[1:]:
        if ln.startswith("-"):
            break
        ctx += 1
    line = function_line + int(m.group(1)) - 1 + ctx
    return line if 0 < line <= len(source_lines) and source_lines[line - 1].strip() == text else 0


def _function_line(source_lines: list, key: str) -> int:
    """Line of ``def name`` of a key 'Class.method' or 'function' (inside its class when it has one)."""
    cls, _, name = key.rpartition(".")
    start = 0
    if cls:
        start = next((i for i, ln in enumerate(source_lines) if re.match(rf"class {re.escape(cls)}\b", ln)), 0)
    for i in range(start, len(source_lines)):
        if re.match(rf"\s*def {re.escape(name)}\(", source_lines[i]):
            return i + 1
    return 0


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", ROOT, *args], capture_output=True, text=True)


def _tested_commit(work: str, mod: Module) -> str:
    """The newest commit whose module source and listed tests are those the run copied (the scratch
    copy is the record of what was tested); '?' if none of the last 30 matches."""
    files = [f"src/{PKG}/{mod.path}"] + [f"test/unit/{t}" for t in mod.tests]
    copied = {}
    for f in files:
        with open(os.path.join(work, f), encoding="utf-8") as fh:
            text = fh.read()
        copied[f] = text.replace("  # pragma: no mutate", "") if f.startswith("src/") else text
    for commit in _git("log", "-30", "--format=%h").stdout.split():
        if all(_git("show", f"{commit}:{f}").stdout == text for f, text in copied.items()):
            return commit
    return "?"


def _read(path: str) -> str:
    if not os.path.exists(path):
        return ""
    with open(path, encoding="utf-8") as fh:
        return fh.read().strip()


def _jobs(work: str, default: int) -> int:
    path = os.path.join(work, "jobs.txt")
    if not os.path.exists(path):
        return default
    with open(path, encoding="utf-8") as fh:
        return int(fh.read())


_GENERATE = """
import os
from mutmut.__main__ import create_mutants, store_lines_covered_by_tests
from mutmut.configuration import config, get_mutants_dir
from mutmut.mutation.trampoline import set_mutant_under_test
from mutmut.utils.file_utils import copy_also_copy_files, copy_src_dir, setup_source_paths
set_mutant_under_test("mutant_generation")
config()
os.makedirs(get_mutants_dir(), exist_ok=True)
copy_src_dir()
copy_also_copy_files()
setup_source_paths()
store_lines_covered_by_tests()
create_mutants(1)
"""


def _meta_path(work: str, mod: Module) -> str:
    return os.path.join(work, "mutants", "src", PKG, mod.path + ".meta")


def recheck_fresh(name: str, mod: Module, last: dict, only: tuple = (), jobs: int = 1) -> dict:
    """The survivors listed in the last result of ``name`` (not those listed as equivalent) run again against
    the current tests when that run's scratch copy is gone (another machine): a fresh scratch copy, its
    mutants generated, those whose (function, original line, mutated line) are a listed survivor's run, and
    the verdicts merged
    into the last result (what was killed stays killed: tests are only added). Returns the new result."""
    work = prepare(name, mod, fast=False, work=os.path.join(SCRATCH, name + "-recheck"))  # not a run's copy
    subprocess.run([sys.executable, "-c", _GENERATE], cwd=work, check=True, stdout=subprocess.DEVNULL)
    with open(_meta_path(work, mod), encoding="utf-8") as fh:
        all_keys = [k for k in json.load(fh)["exit_code_by_key"] if selected(mod, function_key(k))]
    # the survivors listed as equivalent survive whatever the tests: only the others are run
    wanted = [s for s in last["survivors"] if not equivalence(name, s)
              and (not only or any(fnmatch.fnmatchcase(s["function"], p) for p in only))]
    by_text: dict = {}
    for key, diff in diffs(work, all_keys).items():
        before, after = mutated_line(diff)
        by_text.setdefault((function_key(key), before, after), []).append(key)
    keys, lost = [], []
    for s in wanted:
        found = by_text.get((s["function"], s["before"], s["after"]), [])
        keys += found
        if not found:
            lost.append(s)
    keys = sorted(set(keys))
    print(f"== mutation: {name}: no scratch copy of the last run; rechecking {len(keys)} of its {len(wanted)} "
          f"survivors not listed as equivalent in a fresh one ({len(lost)} no longer generated: the source changed "
          "there)", flush=True)
    started = time.time()
    if keys:
        proc = mutmut(work, "run", "--max-children", str(jobs), *keys)
        if proc.returncode != 0:
            raise SystemExit(f"mutation: mutmut recheck failed for {name} (exit {proc.returncode})")
    statuses = load_statuses(work, mod)
    with open(os.path.join(ROOT, "src", PKG, mod.path), encoding="utf-8") as fh:
        source_lines = fh.read().splitlines()
    res = json.loads(json.dumps(last))
    counts = res["counts"]
    kept = []
    for s in res["survivors"]:
        ks = by_text.get((s["function"], s["before"], s["after"]), [])
        new = [statuses[k] for k in ks if k in keys]
        if new and all(v in ("killed", "timeout") for v in new):
            counts[s["status"]] -= 1
            counts[new[0]] = counts.get(new[0], 0) + 1
            continue
        if new:
            s["status"] = new[0] if new[0] != "killed" else s["status"]
        first = s["before"].split(" / ")[0]
        s["line"] = _line_of(source_lines, first, _function_line(source_lines, s["function"]))
        kept.append(s)
    res["survivors"] = kept
    res["counts"] = {k: v for k, v in counts.items() if v}
    res["recheck"] = _git("rev-parse", "--short", "HEAD").stdout.strip()
    res["recheck_seconds"] = round(time.time() - started, 1)
    res["recheck_jobs"] = jobs
    res["date"] = datetime.date.today().isoformat()
    return res


def recheck(name: str, mod: Module, only: tuple = (), jobs: int = 1) -> None:
    """Run the surviving mutants of the last run of ``name`` not listed as equivalent (and those no test
    reached) again, against the tests as they are now (tests are only ever added, so what was killed stays
    killed); the results are merged."""
    work = os.path.join(SCRATCH, name)
    statuses = load_statuses(work, mod)
    keys = [k for k, s in statuses.items() if s in ("survived", "no tests") and selected(mod, function_key(k))
            and (not only or any(fnmatch.fnmatchcase(function_key(k), p) for p in only))]
    # the survivors listed as equivalent survive whatever the tests: only the others are run
    keys = [k for k, d in diffs(work, keys).items()
            if not equivalence(name, dict(zip(("before", "after"), mutated_line(d)), function=function_key(k)))]
    print(f"== mutation: {name}: rechecking {len(keys)} survivors against the current tests", flush=True)
    if not keys:
        return
    shutil.copytree(os.path.join(ROOT, "test", "unit"), os.path.join(work, "test", "unit"), dirs_exist_ok=True,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    _patch_conftest(work, fast=False)
    _write_toml(work, mod)  # the module's tests as listed now (a test file may have been added)
    meta = os.path.join(work, "mutants", "src", PKG, mod.path + ".meta")
    with open(meta, encoding="utf-8") as fh:
        before = json.load(fh)["exit_code_by_key"]
    proc = mutmut(work, "run", "--max-children", str(jobs), *keys)
    if proc.returncode != 0:
        raise SystemExit(f"mutation: mutmut recheck failed for {name} (exit {proc.returncode})")
    # mutmut forgets every verdict when a test file changed; the others stand (tests were only added)
    with open(meta, encoding="utf-8") as fh:
        data = json.load(fh)
    for key, code in before.items():
        if key not in keys and data["exit_code_by_key"].get(key) is None:
            data["exit_code_by_key"][key] = code
    with open(meta, "w", encoding="utf-8") as fh:
        json.dump(data, fh)
    with open(os.path.join(work, "recheck.txt"), "w", encoding="utf-8") as fh:
        fh.write(_git("rev-parse", "--short", "HEAD").stdout.strip() + "\n")


def _segments(work: str) -> list:
    """[start, end] wall-clock times (epoch s) of the run's pieces: a stopped run resumed is several."""
    path = os.path.join(work, "segments.json")
    if not os.path.exists(path):
        return []
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def _last_verdict(work: str, mod: Module) -> float:
    """When mutmut last wrote a verdict (it saves the meta file after every mutant)."""
    meta = os.path.join(work, "mutants", "src", PKG, mod.path + ".meta")
    return os.path.getmtime(meta) if os.path.exists(meta) else time.time()


def _elapsed(work: str, mod: Module) -> float:
    """Wall-clock seconds the run has been running, its pieces summed (a piece still going, or
    stopped, ends at its last verdict)."""
    total = 0.0
    for start, end in _segments(work):
        total += (end if end is not None else _last_verdict(work, mod)) - start
    if not _segments(work):  # a run from before segments.json: from its setup to its last verdict
        total = _last_verdict(work, mod) - os.path.getmtime(os.path.join(work, "pyproject.toml"))
    return total


def run_module(name: str, mod: Module, jobs: int, collect_only: bool = False, resume: bool = False) -> dict:
    resuming = resume and os.path.exists(os.path.join(SCRATCH, name, "mutants"))
    work = os.path.join(SCRATCH, name) if collect_only or resuming else prepare(name, mod)
    print(f"== mutation: {name} ({mod.path}) against {', '.join(mod.tests)}"
          + (" (resumed: mutants with a verdict are not run again)" if resuming else ""), flush=True)
    timing = os.path.join(work, "seconds.txt")
    if not collect_only:
        segments = _segments(work)
        if segments and segments[-1][1] is None:  # the piece before was stopped
            segments[-1][1] = _last_verdict(work, mod)
        segments.append([time.time(), None])
        with open(os.path.join(work, "segments.json"), "w", encoding="utf-8") as fh:
            json.dump(segments, fh)
        globs = []
        if mod.functions:
            mod_name = f"{PKG}." + mod.path[:-3].replace("/", ".")
            for pat in mod.functions:
                if "." in pat:
                    cls, meth = pat.split(".", 1)
                    globs.append(f"{mod_name}.xǁ{cls}ǁ{meth}__mutmut_*")
                else:
                    globs.append(f"{mod_name}.x_{pat}__mutmut_*")
        if resuming and globs:
            # mutmut runs every mutant it is given by name, verdict or not: name only those without one
            meta = os.path.join(work, "mutants", "src", PKG, mod.path + ".meta")
            with open(meta, encoding="utf-8") as fh:
                codes = json.load(fh)["exit_code_by_key"]
            globs = [k for k, c in codes.items() if c is None and selected(mod, function_key(k))]
        with open(os.path.join(work, "jobs.txt"), "w", encoding="utf-8") as fh:
            fh.write(f"{jobs}\n")
        nothing_left = resuming and bool(mod.functions) and not globs
        proc = None if nothing_left else mutmut(work, "run", "--max-children", str(jobs), *globs)
        if proc is not None and proc.returncode != 0:
            raise SystemExit(f"mutation: mutmut run failed for {name} (exit {proc.returncode})")
        segments[-1][1] = time.time()
        with open(os.path.join(work, "segments.json"), "w", encoding="utf-8") as fh:
            json.dump(segments, fh)
        with open(timing, "w", encoding="utf-8") as fh:
            fh.write(f"{_elapsed(work, mod):.1f}\n")
    partial = not os.path.exists(timing)  # collected from a run that was stopped (or is still going)
    if partial:
        seconds = _elapsed(work, mod)
    else:
        with open(timing, encoding="utf-8") as fh:
            seconds = float(fh.read())
    statuses = {k: s for k, s in load_statuses(work, mod).items() if selected(mod, function_key(k))}
    counts: dict = {}
    for s in statuses.values():
        counts[s] = counts.get(s, 0) + 1
    with open(os.path.join(ROOT, "src", PKG, mod.path), encoding="utf-8") as fh:
        source_lines = fh.read().splitlines()
    keys = sorted((k for k, s in statuses.items() if s not in ("killed", "timeout", "caught by type check",
                                                               "not checked")),
                  key=lambda k: (function_key(k), int(k.rsplit("_", 1)[-1])))
    survivors = []
    for key, diff in diffs(work, keys).items():
        before, after = mutated_line(diff)
        first = before.split(" / ")[0]
        fline = _function_line(source_lines, function_key(key))
        survivors.append({
            "mutant": key.rsplit("__mutmut_", 1)[-1], "function": function_key(key), "status": statuses[key],
            "line": _line_in_diff(diff, source_lines, first, fline) or _line_of(source_lines, first, fline),
            "before": before, "after": after,
        })
    return {
        "commit": _tested_commit(work, mod), "recheck": _read(os.path.join(work, "recheck.txt")),
        "partial": partial, "module": mod.path, "tests": list(mod.tests),
        "functions": list(mod.functions),
        "note": mod.note,
        "date": datetime.date.today().isoformat(), "seconds": round(seconds, 1), "jobs": _jobs(work, jobs),
        "counts": counts, "survivors": survivors,
    }


# -- the report ---------------------------------------------------------------------------------

def equivalence(name: str, surv: dict):
    for pat, before, after, why in EQUIVALENT.get(name, ()):
        if fnmatch.fnmatchcase(surv["function"], pat) and before in surv["before"] and after in surv["after"]:
            return why
    return None


def score(res: dict, name: str) -> tuple:
    """(killed, equivalent, total, percent killed of the non-equivalent mutants)."""
    c = res["counts"]
    total = sum(v for k, v in c.items() if k != "not checked")
    killed = c.get("killed", 0) + c.get("timeout", 0) + c.get("caught by type check", 0)
    equiv = sum(1 for s in res["survivors"] if equivalence(name, s))
    denom = total - equiv
    return killed, equiv, total, (100.0 * killed / denom if denom else 100.0)


def _md(text: str) -> str:
    return text.replace("|", "\\|").replace("`", "'")


def write_report(results: dict) -> None:
    lines = [
        "# Mutation testing",
        "",
        "Written by `make mutation` (`tools/mutation.py`, mutmut from `requirements-dev.txt`); not part of",
        "`make test`. Each module below is mutated on its own, in a scratch copy of the package, and its mutants",
        "run against the unit tests listed for it (for each mutant mutmut runs only those that executed the",
        "mutated function). Log calls are not mutated. A mutant is *killed* when a test fails (or times out).",
        "**Score** = killed / (mutants - equivalent mutants). Goal: >= 90 % on every module, and every",
        "survivor either killed by a new test or listed here as equivalent with the reason.",
        "",
        "Run one module: `make mutation MODULE=fci` (names as in the table; several: `MODULE=\"fci motion\"`).",
        "Run times are wall-clock on the 2-core development machine, `nice -n 15`, shared with other work",
        "(several engineers' test runs at once: the same run on an idle machine is several times faster).",
        "A new equivalent survivor goes into `EQUIVALENT` in `tools/mutation.py` with the reason; anything",
        "else is a test to write. `make mutation MODULE=x` then rewrites this file from the new results",
        "(`docs/mutation-results.json` keeps every module's last run). A module *not run yet*, or a",
        "*partial run* (stopped, mutants not checked are left out of its score), did not finish in the time",
        "available: franka_sim_hw's tests run the PyBullet arm (test_franka_sim_hw.py takes 15 s unmutated on",
        "an idle machine), and every surviving mutant runs all the tests that reach its function. mutmut runs",
        "the mutants whose tests are quickest first, so a partial run's score is that of those (the mutants left",
        "are those of the functions the slow tests reach): it says nothing of the mutants not run. A stopped",
        "run goes on where it stopped with `make mutation MODULE=x MUTATION_ARGS=--resume`; the survivors of a",
        "run not listed as equivalent are run again against the current tests with `MUTATION_ARGS=--recheck`",
        "(`--only FUNCTION` for some); when the scratch copy of the last run is gone (another machine)",
        "`--recheck` makes a fresh one and runs those listed in `docs/mutation-results.json` (found again by",
        "function and mutated line).",
        "",
        "Run configuration (since 2026-12-25; the same tests, sooner): every mutant runs the tests that reach its",
        "function quickest first (mutmut's measured durations; it stops at the first failure), and property",
        f"tests get at most {MUTATION_MAX_EXAMPLES} examples (hypothesis seed 0) in a module's run; `make test` keeps "
        "their own counts",
        "(60 to 300). Fewer examples can only let a mutant survive, never kill one, so a run's score is a lower",
        "bound; `--recheck` runs the survivors with the full counts. A mutant is killed by timeout when its tests",
        f"use {2 * MUTATION_TIMEOUT_MULTIPLIER:g}x (+{2 * MUTATION_TIMEOUT_MULTIPLIER:g} s) the CPU time they take "
        "unmutated (mutmut's default: 30x).",
        "",
        "The bugs issue 18 named, each caught now by (planted by hand, the test failed, reverted):",
        "",
        "| bug | test |",
        "|---|---|",
        "| JerkLimitedGenerator ignores the commanded speed | "
        "`test_motion.py::test_jerk_limited_honours_the_commanded_speed`,"
        " `test_controllers.py::test_jerk_limited_controller_honours_the_speed_of_the_command` (also the 1 deg/s"
        " default) |",
        "| trapezoid stopping distance v^2/a instead of v^2/2a | `test_motion.py::"
        "test_trapezoid_goal_change_ahead_keeps_going_in_closed_form_time` |",
        "| ConstantVelocityStepper.set_goal accepts a speed above dq_max | `test_motion.py::"
        "test_constant_velocity_speed_above_dq_max_is_refused` |",
        "| IK reach pre-check too loose (5 mm - 5 cm beyond the reach tried) | `test_kinematics.py::"
        "test_target_just_beyond_the_reach_is_no_solution_at_once`, `test_reach_bound_is_sound_and_tight` |",
        "| forward controllers accept NaN / a wrong length | `test_controllers.py::"
        "test_forward_controller_rejects_a_malformed_command_and_keeps_the_last` |",
        "| is_moving() blind to negative velocities | `test_franka_sim_hw.py::"
        "test_an_arm_moving_in_the_negative_direction_is_moving` and the measured-only / desired-only variants |",
        "| lost packets in effort mode (19 bridged, 20 a reflex) | `test_franka_sim_hw.py::"
        "test_effort_mode_19_lost_packets_hold_the_last_torque_and_20_are_a_reflex`, the burst variants |",
        "| command-file property tests asserting nothing | `test_command_files.py::"
        "test_arbitrary_text_names_its_first_bad_line_or_gives_its_commands`, `"
        "test_arbitrary_bytes_are_read_as_utf8_text_or_refused_at_the_bad_line` |",
        "",
        "| module | file | tests | mutants | killed | equivalent | other survivors | score | run time | date |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in MODULES:
        res = results.get(name)
        if res is None:
            tests = ", ".join(t.replace("test_", "").replace(".py", "") for t in MODULES[name].tests)
            lines.append(f"| {name} | `{MODULES[name].path}` | {tests} | not run yet (see below) | | | | | | |")
            continue
        killed, equiv, total, pct = score(res, name)
        other = len(res["survivors"]) - equiv
        tests = ", ".join(t.replace("test_", "").replace(".py", "") for t in res["tests"])
        timeouts = res["counts"].get("timeout", 0)
        killed_text = f"{killed} ({timeouts} by timeout)" if timeouts else str(killed)
        unchecked = res["counts"].get("not checked", 0)
        mutants = f"{total} of {total + unchecked} (partial run)" if unchecked else str(total)
        jobs = f"{res['jobs']} job" + ("s" if res["jobs"] != 1 else "")
        lines.append(f"| {name} | `{res['module']}` | {tests} | {mutants} | {killed_text} | {equiv} | {other} | "
                     f"{pct:.1f} % | {res['seconds'] / 60:.1f} min ({jobs}) | {res['date']} |")
    lines.append("")
    for name in MODULES:
        res = results.get(name)
        if res is None:
            lines += [f"## {name}: `{MODULES[name].path}`", "",
                      f"Not run yet. Scope: {MODULES[name].note or 'the whole module'}. "
                      f"Run it with `make mutation MODULE={name}`.", ""]
            continue
        lines += [f"## {name}: `{res['module']}`", ""]
        if res.get("note"):
            funcs = f" ({', '.join(res['functions'])})" if res["functions"] else ""
            lines += [f"Scope: {res['note']}{funcs}.", ""]
        counts = ", ".join(f"{v} {k}" for k, v in sorted(res["counts"].items()))
        tests = ", ".join(f"`test/unit/{t}`" for t in res["tests"])
        at = f" at commit {res['commit']}" if res.get("commit") else ""
        took = (f" in {res['recheck_seconds'] / 60:.1f} min ({res.get('recheck_jobs', 1)} job)"
                if res.get("recheck_seconds") else "")
        again = (f" Its survivors were run again against the tests of commit {res['recheck']}{took} (tests are "
                 "only added, so what was killed stays killed); the counts include that." if res.get("recheck") else "")
        lines += [f"Run of {res['date']}{at} against {tests}: {counts}.{again}", ""]
        if not res["survivors"]:
            lines += ["No survivors.", ""]
            continue
        lines += ["| line | function | status | original | mutated | why it survives |", "|---|---|---|---|---|---|"]
        for s in res["survivors"]:
            why = equivalence(name, s)
            why = f"equivalent: {why}" if why else "**untested: a test to write**"
            lines.append(f"| {s['line']} | `{s['function']}` | {s['status']} | "
                         f"`{_md(s['before'])}` | `{_md(s['after'])}` | {_md(why)} |")
        lines.append("")
    with open(REPORT, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))


def _load_results() -> dict:
    if not os.path.exists(RESULTS):
        return {}
    with open(RESULTS, encoding="utf-8") as fh:
        return json.load(fh)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("modules", nargs="*", help=f"modules to run (default: all): {', '.join(MODULES)}")
    ap.add_argument("--jobs", type=int, default=2, help="mutants tested in parallel (default 2)")
    ap.add_argument("--report", action="store_true", help="only rewrite docs/MUTATION.md from the JSON")
    ap.add_argument("--collect", action="store_true", help="do not run: read the results of the last run of a module")
    ap.add_argument("--resume", action="store_true", help="go on with a stopped run of a module (its scratch copy, "
                    "as it was: mutants with a verdict are not run again); a fresh run if there is none")
    ap.add_argument("--only", action="append", default=[], metavar="FUNCTION",
                    help="with --recheck: only the survivors in functions matching this pattern (repeatable)")
    ap.add_argument("--recheck", action="store_true", help="run the last run's survivors again against the current "
                    "tests, then collect")
    args = ap.parse_args(argv)
    unknown = [m for m in args.modules if m not in MODULES]
    if unknown:
        ap.error(f"unknown module(s) {', '.join(unknown)}; known: {', '.join(MODULES)}")
    results = _load_results()
    if not args.report:
        for name in args.modules or list(MODULES):
            mod = MODULES[name]
            if args.recheck and not os.path.exists(_meta_path(os.path.join(SCRATCH, name), mod)):
                if name not in results:
                    raise SystemExit(f"mutation: {name} has no last run to recheck")
                res = recheck_fresh(name, mod, results[name], tuple(args.only), args.jobs)
            else:
                if args.recheck:
                    recheck(name, mod, tuple(args.only), args.jobs)
                res = run_module(name, mod, args.jobs, args.collect or args.recheck, args.resume)
            results = _load_results()  # another run may have finished a module meanwhile
            results[name] = res
            with open(RESULTS, "w", encoding="utf-8") as fh:
                json.dump(results, fh, indent=1, ensure_ascii=False, sort_keys=True)
            write_report(results)
            killed, equiv, total, pct = score(results[name], name)
            print(f"== mutation: {name}: {killed}/{total - equiv} killed ({pct:.1f} %), "
                  f"{equiv} equivalent, {results[name]['seconds']:.0f} s", flush=True)
    write_report(results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
