import math

import numpy as np
import pytest

from wmr_dualloop.core.lmpc import LmpcConfig
from wmr_dualloop.core.motion_controller import MotionConfig, MotionController
from wmr_dualloop.core.trajectories import Line, LineConfig
from wmr_dualloop.core.trigger import (DEVIATION, EXHAUSTED, PERIODIC, SolutionCondition,
                                       TriggerConfig)


def condition(kappa=2.0, rho=0.01):
    return SolutionCondition(TriggerConfig(kappa=kappa, mismatch_bound=rho), 0.2, 6, 0.8, 0.3,
                             0.4)


def test_speed_bound_is_the_papers_varpi():
    assert condition().speed_bound == pytest.approx(math.sqrt(2 * (0.8 ** 2 + 0.16 * 0.09)))


def test_threshold_is_the_gronwall_band_scaled_by_kappa():
    c = condition(kappa=2.0, rho=0.01)
    varpi = c.speed_bound
    for steps in (1, 3, 5):
        expected = 2.0 * 0.01 / varpi * (math.exp(varpi * 0.2 * steps) - 1)
        assert c.threshold(steps) == pytest.approx(expected)
    assert c.threshold(2) > c.threshold(1) > 0


def test_reasons():
    c = condition()
    assert c.reason(6, 0.0) == EXHAUSTED
    assert c.reason(2, 0.0) is None
    assert c.reason(2, c.threshold(2) * 1.01) == DEVIATION
    assert condition(kappa=0.0).reason(1, 0.0) == PERIODIC


def run_motion(kappa, pose_noise):
    """Outer loop alone on a line, the robot following each command exactly (kinematics)
    plus a pose perturbation every step: returns (solves, steps_since_solve history)."""
    trajectory = Line(LineConfig(speed=0.5))
    config = MotionConfig(lmpc=LmpcConfig(solver='quadprog'),
                          trigger=TriggerConfig(kappa=kappa))
    motion = MotionController(config, trajectory, half_track=0.4, period=0.2)
    pose = np.array([0.1, -0.2, 0.05])
    rng = np.random.default_rng(0)
    history = []
    for k in range(60):
        out = motion.step(0.2 * k, pose)
        v, w = out.command
        pose = pose + 0.2 * np.array([v * np.cos(pose[2] + 0.1 * w), v * np.sin(pose[2] + 0.1 * w),
                                      w]) + rng.normal(0, pose_noise, 3)
        history.append(out.steps_since_solve)
    return motion.solves, history


def test_kappa_zero_solves_every_step_and_kappa_two_skips():
    assert run_motion(0.0, 0.0)[0] == 60
    solves, history = run_motion(2.0, 0.0)
    assert solves < 20
    assert max(history) == 5          # the stored sequence is used up after N_c = 6 steps


def test_perturbations_make_the_condition_fire():
    quiet, _ = run_motion(2.0, 0.0)
    noisy, history = run_motion(2.0, 0.01)
    assert noisy > quiet
    assert 0 in history[1:]


def motion_on_line(budget_clock='wall', **config):
    trajectory = Line(LineConfig(speed=0.5))
    motion = MotionController(MotionConfig(lmpc=LmpcConfig(solver='quadprog'), **config),
                              trajectory, half_track=0.4, period=0.2, budget_clock=budget_clock)
    return motion, np.array([0.1, -0.2, 0.05])


@pytest.mark.parametrize('clock', ['wall', 'cpu'])
def test_a_solve_stalled_by_the_scheduler_is_late_in_real_time_only(clock):
    """A solve whose process sleeps 60 ms (as a descheduled one waits), against a 30 ms
    budget: late in real time (``budget_clock: wall``), on time in simulated time (``cpu``:
    the solving thread's CPU time, ~1 ms), where a stall must not change the run."""
    import time
    motion, pose = motion_on_line(budget_clock=clock, controller='lmpc', solve_budget=0.03)
    motion.step(0.0, pose)
    solve = motion.predictor.solve

    def stalled(*args):
        time.sleep(0.06)
        return solve(*args)
    motion.predictor.solve = stalled
    second = motion.step(0.2, pose + 0.01)
    # The stall is outside the solve: the step's time holds it, the solve's own time does not.
    assert second.step_time - second.solve_time >= 0.059
    assert (second.reason == 'overrun') == (clock == 'wall')
    assert motion.overruns == (clock == 'wall')


def test_an_unknown_budget_clock_is_refused():
    with pytest.raises(ValueError, match="budget_clock='sim'"):
        motion_on_line(budget_clock='sim')


def test_a_failed_solve_falls_back_on_the_stored_plan_then_holds():
    from wmr_dualloop.core.errors import SolverError
    motion, pose = motion_on_line(controller='lmpc')
    first = motion.step(0.0, pose)

    def fail(*_):
        raise SolverError('injected')
    motion.predictor.solve = fail
    second = motion.step(0.2, pose)
    assert second.reason == 'fallback' and motion.failures == 1
    np.testing.assert_allclose(second.command, first.plan.commands[1])
    for k in range(2, 40):
        out = motion.step(0.2 * k, pose)
    assert out.plan is None                       # the stored plan ran out
    assert np.all(np.abs(out.command) <= motion.config.lmpc.velocity_bounds)


def test_a_slow_solve_is_adopted_one_step_late():
    motion, pose = motion_on_line(controller='lmpc', solve_budget=1e-9)
    first = motion.step(0.0, pose)                 # no stored plan: used at once
    second = motion.step(0.2, pose + 0.01)
    assert second.reason == 'overrun' and motion.overruns == 1
    np.testing.assert_allclose(second.command, first.plan.commands[1])
    late_plan = motion.plan
    third = motion.step(0.4, pose)
    assert third.reason == 'overrun'
    np.testing.assert_allclose(third.command, late_plan.commands[1])
