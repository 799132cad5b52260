"""The outer loop (paper section "Motion controller"): pose -> desired velocity every h.

``t`` is trajectory time (:mod:`.trajectories`). Each :meth:`MotionController.step` at
``t = k h``:

1. samples the reference at ``k-1, ..., k+N_p`` and forms the error q~ = q_r - q;
2. asks the solution condition (:mod:`.trigger`) whether the stored plan still holds;
3. if not, solves the QP of the predictive controller (LMPC or the MPC baseline) for a new
   plan of increments; otherwise it keeps the stored one (eq. 30: the feedback correction uses
   the stored increments, ``eta~(k+ell) = eta~(k+ell-1) + Delta eta~*(k+ell|k)``);
4. returns the command ``eta_c = eta_r(k) - eta~(k)``.

``controller: lmpc`` and ``mpc`` solve every step; ``lmpc-triggered`` applies the condition.
For these three, an error beyond what the linearised model takes (``approach.*``: a start far
off, a restart or an outage the robot drifted through) is driven instead by the approach law
of :mod:`.approach` (reason ``approach``, counted in ``approaches``), within the same velocity
and increment bounds, until the error is small; the predictive controller then plans afresh
from the command the law left.
The baselines of docs/baselines.md: ``nmpc``, the nonlinear MPC of :mod:`.nmpc`, solves every
step through the same steps (its plan takes the place of the QP's); ``kanayama``, the tracking
law of :mod:`.kanayama`, has no plan: each step's command is the law's on this step's error,
clipped to the velocity bounds, and is the only row handed on. Kanayama's law is meant for the
inner-loop rate: :func:`check_period` refuses a ``timing.outer_period`` other than
``kanayama.period`` (0: the inner period) rather than run it at the LMPC's 5 Hz.
When a solve fails (infeasible problem or backend error) the stored plan is shifted on if one
is left, else the previous command is held, brought within the velocity bounds by at most one
increment (``fallback``, counted in ``failures``); with ``lmpc.infeasible: relax`` an
infeasible problem is solved again with its bounds relaxed and its plan projected onto them
(:mod:`.lmpc`; counted in ``relaxed``). A solve that
takes longer than ``solve_budget`` is too late for its period: the stored plan covers the
step and the new one takes over from the next (``overrun``, counted). How long it took is
its wall time when the outer loop runs in real time (``budget_clock: wall``, the node's
realtime mode), and the solving thread's CPU time in simulated time (``cpu``: headless,
lockstep), where a process the scheduler stalls mid-solve would otherwise change the run.

Only the rows of a plan that carry the constraints are ever used or handed on: the first
``min(N_c, constrained_steps)`` (:attr:`MotionController.usable_rows`), within the velocity
bounds and, row to row, within the increment bounds (the rest of the N_p rows are the
prediction's, unconstrained). The trigger re-solves once they are used up.

Without a pose to act on (no odometry: ``stale``; an inner loop that stopped answering:
``inner_silent``), before the trajectory starts (``waiting``), after it has ended (``done``)
or with no trajectory at all, :meth:`MotionController.rest` brings the command to rest within
the increment bounds and drops the stored plan, so the next step after such a gap plans afresh
from the command it left.
"""

import dataclasses
import time
from typing import NamedTuple, Optional

import numpy as np

from .approach import Approach, ApproachConfig
from .errors import ConfigError, SolverError
from .kanayama import KanayamaConfig, KanayamaLaw
from .lmpc import LmpcConfig, LmpcController, Plan, ReferenceWindow, onto_bounds
from .mpc import MpcController
from .nmpc import NmpcConfig, NmpcController
from .pose_feedback import predict_poses
from .trajectories import pose_error
from .trigger import PERIODIC, START, SolutionCondition, TriggerConfig
from .validation import Validated, check_live_change, spec

CONTROLLERS = ('lmpc-triggered', 'lmpc', 'mpc', 'kanayama', 'nmpc')
PLAN_POSES = ('unicycle', 'reference', 'predicted', 'feasible')
BUDGET_CLOCKS = ('wall', 'cpu')
STORED = 'stored'
FALLBACK = 'fallback'
OVERRUN = 'overrun'
STALE = 'stale'
WAITING = 'waiting'
DONE = 'done'
INNER_SILENT = 'inner_silent'
APPROACH = 'approach'
# Every reason an outer step can give, in the order of their numeric codes (status topics).
REASONS = (STORED, START, PERIODIC, 'exhausted', 'deviation', FALLBACK, OVERRUN, STALE,
           WAITING, DONE, INNER_SILENT, APPROACH)
# The controllers whose model is linearised about the reference, which the approach serves.
LINEARISED = ('lmpc-triggered', 'lmpc', 'mpc')
# The reasons of steps that rest instead of tracking (no error measured).
RESTING = (STALE, WAITING, DONE, INNER_SILENT)


@dataclasses.dataclass(frozen=True)
class MotionConfig(Validated):
    """Which outer-loop controller runs, with its QP, trigger and baseline settings."""

    controller: str = spec('outer-loop controller: the paper\'s LMPC (triggered or every '
                           'step), or a baseline: MPC, Kanayama\'s law, nonlinear MPC',
                           'lmpc-triggered', choices=CONTROLLERS)
    plan_poses: str = spec('poses the plan carries for the inner loop\'s pose feedback: the '
                           'unicycle under the planned commands, the reference at each row, '
                           'the reference less the predicted error, or feasible: the '
                           'reference\'s where its velocities are within the bounds over the '
                           'plan, else the predicted', 'unicycle', choices=PLAN_POSES)
    solve_budget: float = spec('longest useful solve; a slower solution is adopted one step '
                               'late [s] (wall time in realtime mode, the solve\'s CPU time '
                               'in lockstep and headless); 0 means the period h', 0.0, lo=0.0,
                               hi=60.0, live=True)
    lmpc: LmpcConfig = dataclasses.field(default_factory=LmpcConfig)
    trigger: TriggerConfig = dataclasses.field(default_factory=TriggerConfig)
    kanayama: KanayamaConfig = dataclasses.field(default_factory=KanayamaConfig)
    nmpc: NmpcConfig = dataclasses.field(default_factory=NmpcConfig)
    approach: ApproachConfig = dataclasses.field(default_factory=ApproachConfig)


def check_period(config: MotionConfig, outer_period, inner_period):
    """Raise ConfigError when ``controller: kanayama`` would run at another period than
    ``kanayama.period`` (0: ``inner_period``), saying what to set."""
    if config.controller != 'kanayama':
        return
    given = config.kanayama.period
    period = given or inner_period
    if abs(outer_period - period) > 1e-9 * period:
        meant = f'kanayama.period={given!r}' + (' (the inner period)' if not given else '')
        raise ConfigError(
            f'controller=kanayama runs every {period:g} s ({meant}) but '
            f'timing.outer_period={outer_period!r}: set timing.outer_period: {period:g} and '
            f'timing.command_ramp <= {period:g} (e.g. {period:g}), or kanayama.period: '
            f'{outer_period:g} to run it at the outer period')


def _predictor(config: MotionConfig, period, command_ramp):
    """The predictive controller of ``config.controller``; None for Kanayama's law."""
    if config.controller == 'kanayama':
        return None
    if config.controller == 'nmpc':
        return NmpcController(config.lmpc, config.nmpc, period, command_ramp)
    predictor = MpcController if config.controller == 'mpc' else LmpcController
    return predictor(config.lmpc, period, command_ramp)


class MotionOutput(NamedTuple):
    """What one outer step decided and why."""

    command: np.ndarray          # (2,) [v_c, omega_c]
    error: np.ndarray            # (3,) q~(k) = [e_x, e_y, e_theta]
    reference: np.ndarray        # (5,) [x_r, y_r, theta_r, v_r, omega_r] at t
    solved: bool                 # a QP was solved this step
    reason: str                  # one of REASONS
    steps_since_solve: int       # ell after this step's decision
    deviation: float             # ||q~(k) - q~*(k|k-ell)||, nan right after a solve
    threshold: float             # kappa c(ell) varpi, nan when not applicable
    step_time: float             # wall time of the whole step [s]
    plan: Optional[Plan]         # the plan in use
    solve_time: float = float('nan')   # wall time of this step's solve [s], nan if none


class MotionController:
    """LMPC (optionally triggered) or a baseline, stepping every ``period`` = h.

    ``trajectory`` may be None (a path that has not arrived): every step then rests.
    ``budget_clock`` is what a solve's time is measured in against ``solve_budget``: ``wall``
    in real time, ``cpu`` in simulated time (module docstring).
    """

    def __init__(self, config: MotionConfig, trajectory, half_track, period,
                 command_ramp=0.0, budget_clock='wall'):
        if budget_clock not in BUDGET_CLOCKS:
            raise ValueError(f'budget_clock={budget_clock!r}: one of {", ".join(BUDGET_CLOCKS)}')
        self._solve_clock = time.thread_time if budget_clock == 'cpu' else time.perf_counter
        self.trajectory = trajectory
        self.period = period
        self._half_track = half_track
        self._command_ramp = command_ramp
        self.approach = None
        self._configure(config)
        self._window = config.lmpc.prediction_horizon + 2
        self._grid = None
        self.reset()

    def _configure(self, config):
        self.config = config
        lmpc = config.lmpc
        self.predictor = _predictor(config, self.period, self._command_ramp)
        self.law = KanayamaLaw(config.kanayama) if self.predictor is None else None
        if config.controller not in LINEARISED:
            self.approach = None
        elif self.approach is None:
            self.approach = Approach(config.approach, self.period)
        else:
            self.approach.reconfigure(config.approach)
        self._budget = config.solve_budget or self.period
        self.usable_rows = min(lmpc.control_horizon, lmpc.constrained_steps)
        self.condition = SolutionCondition(config.trigger, self.period, self.usable_rows,
                                           lmpc.v_max, lmpc.omega_max, self._half_track)

    def planned_sequence(self, output: MotionOutput):
        """``(commands (m, 2), offsets (m,), poses (m, 3) or None)``: this step's command,
        then the rest of the plan in use, valid from the step's time + offsets (what the
        inner loop follows when messages are late or lost, for at most its
        ``schedule.max_open_loop``), and the poses predicted for those times
        (:mod:`.pose_feedback`); a step without a plan hands on its command alone."""
        if output.plan is None:
            return output.command[None], np.zeros(1), None
        ell = output.steps_since_solve
        commands = np.vstack([output.command, output.plan.sequence[ell + 1:]])
        return commands, self.period * np.arange(len(commands)), output.plan.poses[ell:]

    def _handed_on(self, plan, pose, window):
        """``plan`` with what :meth:`planned_sequence` hands on from it, for a solve from
        ``pose`` after the command :attr:`previous_command`, ``window`` the reference.

        The usable rows are handed on as they are; the prediction's rows after them, which
        no constraint bounds, are projected row by row onto the velocity bounds and, from the
        row before, the increment bounds: over a lossy link the inner loop keeps driving
        along the prediction within the bounds instead of stopping when the constrained rows
        run out (with 50 % loss, 6 rows stopped the robot every few seconds).

        The poses (``plan_poses``): ``unicycle``, the robot's pose under the rows
        (:func:`.pose_feedback.predict_poses`), so the pose feedback holds the robot to the
        plan; ``reference``, the reference's pose at each row, so it holds the robot to the
        reference, the rows its feed-forward; ``predicted``, the reference's pose less the
        plan's predicted error, ``q_r(k+j) - q~*(k+j|k)``, so it holds the robot to the
        LMPC's own prediction (the nominal of tube MPC), the one the solution condition
        judges; ``feasible``, the reference's poses while the reference's velocities stay
        within the velocity bounds over the plan's rows, the predicted ones in a plan that
        meets a stretch beyond them (a corner tighter than ``v_r / omega_max``), where
        holding the robot to the reference would fight the plan's way round."""
        usable = self.usable_rows
        commands, lmpc = plan.commands, self.config.lmpc
        tail = len(commands) - usable
        bounds, step = lmpc.velocity_bounds, lmpc.increment_bounds
        sequence = np.vstack([commands[:usable], onto_bounds(
            commands[usable:], commands[usable - 1], [-bounds] * tail, [bounds] * tail,
            [-step] * tail, [step] * tail)])
        kind = self.config.plan_poses
        if kind != 'unicycle':
            count = len(sequence)
            poses = np.column_stack([window.position[1:count + 1], window.theta[1:count + 1]])
            beyond = bool(np.any(np.abs(window.velocity[1:count + 1]) > bounds))
            if kind == 'predicted' or (kind == 'feasible' and beyond):
                # q_r - q~*: where the plan says the robot will be (world-frame errors).
                poses = poses - plan.predicted_errors[:count]
        else:
            poses = predict_poses(np.asarray(pose, float), sequence, self.previous_command,
                                  self.period, self._command_ramp)
        return plan._replace(sequence=sequence, poses=poses)

    def set_trajectory(self, trajectory):
        """Follow ``trajectory`` from the next step on: the stored plan is dropped and the
        next step plans afresh from the current command, so the command does not jump."""
        self.trajectory = trajectory
        self._grid = None
        if self.approach is not None:
            self.approach.reset()
        self.restart(self.previous_command)

    def finished(self, t):
        """Whether trajectory time ``t`` is past the end of the trajectory's motion."""
        end = None if self.trajectory is None else self.trajectory.end_time
        return end is not None and t >= end - 1e-9

    def reconfigure(self, config: MotionConfig):
        """Swap in ``config``, which may differ from the current one in live fields only
        (weights, bounds, trigger, budget); the stored plan, its age and the previous command
        are kept, so the next step decides on them with the new settings."""
        check_live_change(self.config, config)
        self._configure(config)

    def reset(self, previous_command=(0.0, 0.0)):
        """:meth:`restart`, leave the approach phase and zero the counts of solves,
        failures, overruns and approach steps."""
        self.restart(previous_command)
        if self.approach is not None:
            self.approach.reset()
        self.approaches = 0  # outer steps driven by the approach law
        self.solves = 0
        self.failures = 0
        self.overruns = 0
        self.relaxed = 0     # solves whose plan relaxed the bounds (lmpc.infeasible: relax)

    def restart(self, previous_command):
        """Forget the stored plan; ``previous_command`` is eta_c(k-1) (the robot at rest:
        zero; after a gap in the odometry: the measured velocity); the nonlinear MPC's warm
        start goes with the plan."""
        if isinstance(self.predictor, NmpcController):
            self.predictor.reset()
        self.plan = None
        self.steps_since_solve = 0
        self.previous_command = np.array(previous_command, dtype=float)

    def _reference_window(self, t):
        """``[x, y, theta, v, omega]`` (5, N_p + 2) of the reference at ``t + h (-1 .. N_p)``.

        Steps usually fall on the grid ``k h``, where consecutive windows share all but one
        sample: those are sampled in blocks of 256 steps, one vectorised call per block.
        Off-grid times are sampled directly.
        """
        h = self.period
        k = round(t / h)
        if abs(t - k * h) > 1e-9:
            ref = self.trajectory.sample(t + h * np.arange(-1, self._window - 1))
            return np.array([ref.x, ref.y, ref.theta, ref.v, ref.omega])
        first = k - 1
        start, block = (self._grid if self._grid is not None else (None, None))
        if start is None or first < start or first + self._window > start + block.shape[1]:
            start = first
            ref = self.trajectory.sample(h * np.arange(start, start + 256 + self._window))
            block = np.array([ref.x, ref.y, ref.theta, ref.v, ref.omega])
            self._grid = (start, block)
        return block[:, first - start:first - start + self._window]

    def step(self, t, pose):
        """Return the :class:`MotionOutput` for ``pose = [x, y, theta]`` measured at
        trajectory time ``t``; once the trajectory has ended, or without one, a rest step
        (``done`` / ``waiting``)."""
        if self.trajectory is None:
            return self.rest(t, WAITING)
        if self.finished(t):
            return self.rest(t, DONE, pose)
        start = time.perf_counter()
        ref = self._reference_window(t)
        now = ref[:, 1].copy()
        error = pose_error(now[:3], np.asarray(pose, float))
        if self.law is not None:
            command = np.clip(self.law.step(error, now), -self._bounds(), self._bounds())
            self.previous_command = command
            nan = float('nan')
            return MotionOutput(command, error, now, False, PERIODIC, 0, nan, nan,
                                time.perf_counter() - start, None)
        if self.approach is not None and self.approach.update(error):
            return self._approach_step(t, pose, error, now, start)
        window = ReferenceWindow(ref[2], ref[3:].T, ref[:2].T)
        reference_velocity = now[3:]
        steps = self.steps_since_solve + 1
        deviation = threshold = float('nan')
        if self.plan is None:
            reason = START
        elif self.config.controller != 'lmpc-triggered':
            reason = PERIODIC
        else:
            deviation = float(np.linalg.norm(error - self.plan.predicted_errors[steps]))
            threshold = self.condition.threshold(steps)
            reason = self.condition.reason(steps, deviation)
        solved, late = False, None
        if reason is not None:
            previous_feedback = ref[3:, 0] - self.previous_command
            started = self._solve_clock()
            try:
                plan = self.predictor.solve(error, previous_feedback, window)
            except SolverError:
                self.failures += 1
                reason = FALLBACK
            else:
                self.solves += 1
                self.relaxed += plan.method == 'relaxed'
                solved = True
                plan = self._handed_on(plan, pose, window)
                stored_left = self.plan is not None and steps < self.usable_rows
                if self._solve_clock() - started > self._budget and stored_left:
                    # Too late for this period: the stored sequence covers it, and the new
                    # plan takes over from the next step, as an asynchronous solver's would.
                    self.overruns += 1
                    reason, late = OVERRUN, plan
                else:
                    self.plan, steps = plan, 0
        else:
            reason = STORED
        if self.plan is not None and steps < self.usable_rows:
            self.steps_since_solve = steps
            command = reference_velocity - self.plan.feedback[steps]
        else:
            command = self._toward(np.clip(self.previous_command, -self._bounds(), self._bounds()))
            self.plan = None
        self.previous_command = command
        output = MotionOutput(command, error, now, solved, reason, self.steps_since_solve,
                              deviation, threshold, time.perf_counter() - start, self.plan,
                              plan.solve_time if solved else float('nan'))
        if late is not None:
            self.plan, self.steps_since_solve = late, 0
        return output

    def _approach_step(self, t, pose, error, reference, start):
        """The :class:`MotionOutput` of a step of the approach phase (:mod:`.approach`): the
        law's command, reached from the previous one within the increment bounds and kept
        within the velocity bounds; the stored plan dropped, so the predictive controller
        plans afresh from that command when the phase ends."""
        bounds = self._bounds()
        command = np.clip(self._toward(self.approach.step(t, pose, self.trajectory, bounds)),
                          -bounds, bounds)
        self.restart(command)
        self.approaches += 1
        nan = float('nan')
        return MotionOutput(command, error, reference, False, APPROACH, 0, nan, nan,
                            time.perf_counter() - start, None)

    def _bounds(self):
        return self.config.lmpc.velocity_bounds

    def _toward(self, target):
        """The previous command moved toward ``target`` by at most the increment bounds."""
        step = self.config.lmpc.increment_bounds
        return self.previous_command + np.clip(target - self.previous_command, -step, step)

    def rest(self, t, reason, pose=None):
        """The :class:`MotionOutput` of a step at trajectory time ``t`` that does not track
        (a reason of :data:`RESTING`): the previous command brought toward rest, and into the
        velocity bounds, by at most the increment bounds; the stored plan dropped. The error
        is the pose's against the reference when ``pose`` is given, else nan."""
        start = time.perf_counter()
        command = self._toward(np.zeros(2))
        command = np.clip(command, -self._bounds(), self._bounds())
        self.restart(command)
        nan = float('nan')
        if self.trajectory is None:
            reference = np.full(5, nan)
        else:
            ref = self.trajectory.sample(t)
            reference = np.array([ref.x, ref.y, ref.theta, ref.v, ref.omega], dtype=float)
        error = np.full(3, nan) if pose is None or self.trajectory is None else \
            pose_error(reference[:3], np.asarray(pose, float))
        return MotionOutput(command, error, reference, False, reason, 0, nan, nan,
                            time.perf_counter() - start, None)
