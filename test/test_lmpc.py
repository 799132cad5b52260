import dataclasses
import warnings

import numpy as np
import pytest
import yaml
from problems import frozen_error_model, literal_prediction, straight_window

from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.errors import ConfigError, SolverError
from wmr_dualloop.core.laguerre import laguerre_basis
from wmr_dualloop.core.lmpc import LmpcConfig, LmpcController, ReferenceWindow
from wmr_dualloop.core.mpc import MpcController
from wmr_dualloop.core.qp import available_solvers
from wmr_dualloop.core.simulation import ClosedLoop

PERIOD = 0.2   # h [s]
EULER = dict(linearisation='frozen', discretisation='euler')
LOOSE = dict(v_max=50.0, omega_max=50.0, dv_max=50.0, domega_max=50.0)
ERROR = np.array([-0.3, 0.4, 0.2])
PREVIOUS = np.array([0.05, -0.02])


def test_prediction_equals_eq_20_literally():
    config = LmpcConfig(**EULER)
    controller = LmpcController(config, PERIOD)
    window = straight_window(config.prediction_horizon)
    _, _, _, p, free = controller.cost_matrices(ERROR, PREVIOUS, window)
    a, b = frozen_error_model(window.theta[1], window.v[1], PERIOD)
    basis = laguerre_basis(config.laguerre_pole, config.laguerre_terms,
                           config.prediction_horizon)
    free_literal, gamma = literal_prediction(a, b, basis, config.prediction_horizon, ERROR,
                                             PREVIOUS)
    np.testing.assert_allclose(free, free_literal, atol=1e-12)
    np.testing.assert_allclose(p, gamma, atol=1e-12)


def test_along_horizon_model_matches_a_time_varying_recursion():
    config = LmpcConfig(discretisation='euler', linearisation='along_horizon')
    controller = LmpcController(config, PERIOD)
    window = straight_window(config.prediction_horizon, omega=0.4)
    mu = np.linspace(-0.1, 0.1, controller.variables)
    _, _, _, p, free = controller.cost_matrices(ERROR, PREVIOUS, window)
    feedback = PREVIOUS + controller._lc_basis @ mu
    q = ERROR.copy()
    for m in range(config.prediction_horizon):
        a, b = frozen_error_model(window.theta[m + 1], window.v[m + 1], PERIOD)
        q = a @ q + b @ feedback[m]
        np.testing.assert_allclose(free[m] + p[m] @ mu, q, atol=1e-12)


def test_zero_pole_lmpc_is_the_mpc_baseline():
    base = LmpcConfig(laguerre_pole=0.0, laguerre_terms=6, control_horizon=6,
                      solver='quadprog', **EULER)
    window = straight_window(base.prediction_horizon, omega=0.2)
    lmpc = LmpcController(base, PERIOD).solve(ERROR, PREVIOUS, window)
    mpc = MpcController(base, PERIOD).solve(ERROR, PREVIOUS, window)
    np.testing.assert_allclose(lmpc.feedback, mpc.feedback, atol=1e-9)
    assert lmpc.cost == pytest.approx(mpc.cost, rel=1e-9)


def test_many_laguerre_terms_approach_the_unconstrained_full_horizon_mpc():
    horizon = 40
    common = dict(prediction_horizon=horizon, control_horizon=horizon, solver='quadprog',
                  **EULER, **LOOSE)
    window = straight_window(horizon, omega=0.2)
    reference = MpcController(LmpcConfig(**common), PERIOD).solve(ERROR, PREVIOUS, window)
    gaps = []
    for terms in (2, 4, 8, 16):
        config = LmpcConfig(laguerre_terms=terms, laguerre_pole=0.7, **common)
        plan = LmpcController(config, PERIOD).solve(ERROR, PREVIOUS, window)
        gaps.append(plan.cost - reference.cost)
    assert all(g >= -1e-9 for g in gaps)   # the full MPC is the best a basis can reach
    assert gaps == sorted(gaps, reverse=True)
    assert gaps[-1] < 1e-3 * reference.cost
    first_lmpc = LmpcController(LmpcConfig(laguerre_terms=16, laguerre_pole=0.7, **common), PERIOD)
    plan = first_lmpc.solve(ERROR, PREVIOUS, window)
    np.testing.assert_allclose(plan.increments[0], reference.increments[0], atol=2e-3)


@pytest.mark.parametrize('constraint_on', ['command', 'feedback'])
def test_solution_respects_every_bound_over_the_constraint_horizon(constraint_on):
    config = LmpcConfig(constraint_on=constraint_on, omega_max=0.3, solver='quadprog')
    window = straight_window(config.prediction_horizon, speed=0.6, omega=0.25)
    plan = LmpcController(config, PERIOD).solve(np.array([-1.0, 1.5, 0.8]), PREVIOUS, window)
    assert plan.method == 'quadprog'   # the unconstrained optimum violated a bound
    steps = config.constrained_steps
    tol = 1e-7
    if constraint_on == 'command':
        values = plan.commands[:steps]
        previous_command = np.array([window.v[0], window.omega[0]]) - PREVIOUS
        increments = np.diff(np.vstack([previous_command, values]), axis=0)
    else:
        values, increments = plan.feedback[:steps], plan.increments[:steps]
    assert np.all(np.abs(values) <= config.velocity_bounds + tol)
    assert np.all(np.abs(increments) <= config.increment_bounds + tol)
    assert np.any(np.abs(increments) >= config.increment_bounds - 1e-6)   # active somewhere


def test_terminal_constraint_drives_the_augmented_state_to_zero():
    config = LmpcConfig(terminal_constraint=True, solver='quadprog', **EULER, **LOOSE)
    plan = LmpcController(config, PERIOD).solve(ERROR, PREVIOUS,
                                                straight_window(config.prediction_horizon))
    np.testing.assert_allclose(plan.predicted_errors[-1], 0.0, atol=1e-8)
    np.testing.assert_allclose(plan.feedback[-1], 0.0, atol=1e-8)


def test_lyapunov_function_decreases_along_a_nominal_run():
    """Theorem 1: with x(k+N_p) = 0 the optimal cost V = J* (eq. 34) decreases every step
    when the plant is the nominal model itself."""
    config = LmpcConfig(terminal_constraint=True, solver='quadprog', **EULER, **LOOSE)
    controller = LmpcController(config, PERIOD)
    window = straight_window(config.prediction_horizon)
    a, b = frozen_error_model(window.theta[1], window.v[1], PERIOD)
    error, previous, costs = ERROR.copy(), np.zeros(2), []
    for _ in range(30):
        plan = controller.solve(error, previous, window)
        costs.append(plan.cost)
        previous = plan.feedback[0]
        error = a @ error + b @ previous
    assert np.all(np.diff(costs) < 0)
    assert costs[-1] < 0.01 * costs[0]


def test_shortcut_returns_the_backend_optimum_when_unconstrained():
    window = straight_window(20)
    error = np.array([0.01, -0.01, 0.01])
    fast = LmpcController(LmpcConfig(solver='quadprog'), PERIOD).solve(error, np.zeros(2), window)
    slow = LmpcController(LmpcConfig(solver='quadprog', unconstrained_shortcut=False),
                          PERIOD).solve(error, np.zeros(2), window)
    assert fast.method == 'unconstrained' and slow.method == 'quadprog'
    np.testing.assert_allclose(fast.coefficients, slow.coefficients, atol=1e-8)


def test_every_installed_backend_agrees():
    window = straight_window(20, omega=0.3)
    error = np.array([-1.0, 1.5, 0.8])
    results = {}
    for name in available_solvers():
        config = LmpcConfig(solver=name, unconstrained_shortcut=False)
        results[name] = LmpcController(config, PERIOD).solve(error, PREVIOUS, window).cost
    best = min(results.values())
    assert all(cost == pytest.approx(best, rel=1e-3) for cost in results.values()), results


@pytest.mark.parametrize('field, value', [('prediction_horizon', -1), ('prediction_horizon', 0),
                                          ('laguerre_pole', 1.0), ('laguerre_pole', -0.2),
                                          ('laguerre_terms', 0), ('control_horizon', 30),
                                          ('v_max', 0.0), ('constraint_on', 'both'),
                                          ('solver', 'no-such-solver')])
def test_bad_values_name_the_parameter(field, value):
    with pytest.raises(ConfigError, match=field if field != 'solver' else 'solver'):
        LmpcController(dataclasses.replace(LmpcConfig(), **{field: value}), PERIOD)


def _robot_errors(window_times, reference, commands, previous_command, start_error, ramp,
                  substeps=400):
    """The unicycle driven by ``commands`` (one per period from ``window_times[1]``), each
    reached from the one before along the inner loop's smoothstep over ``ramp`` seconds,
    integrated in ``substeps`` RK2 steps per period against the reference ``reference(t)``
    (-> x, y, theta, v, omega); the error ``q_r - q`` at every period's end."""
    from wmr_dualloop.core.ramp import smoothstep
    from wmr_dualloop.core.trajectories import wrap_angle
    t0 = window_times[1]
    x_r, y_r, th_r, _, _ = reference(t0)
    pose = np.array([x_r, y_r, th_r]) - start_error
    errors, held = [], np.asarray(previous_command, float)
    for m, command in enumerate(commands):
        start, dt = window_times[1 + m], (window_times[2 + m] - window_times[1 + m]) / substeps

        def velocity(t):
            share = smoothstep((t - start) / ramp)[0] if ramp > 0 else 1.0
            return held + share * (command - held)

        for i in range(substeps):
            t = start + i * dt
            v, w = velocity(t)
            mid = pose + 0.5 * dt * np.array([v * np.cos(pose[2]), v * np.sin(pose[2]), w])
            v, w = velocity(t + 0.5 * dt)
            pose = pose + dt * np.array([v * np.cos(mid[2]), v * np.sin(mid[2]), w])
        held = np.asarray(command, float)
        x_r, y_r, th_r, _, _ = reference(window_times[2 + m])
        errors.append([x_r - pose[0], y_r - pose[1], wrap_angle(th_r - pose[2])])
    return np.array(errors)


def _accelerating_turn(t):
    """A reference whose speed and turn rate change: v_r = 0.5 + 0.1 t, omega_r = 0.3 + 0.2
    sin t, from the origin heading 0.2 (x, y by a fine quadrature)."""
    s = np.linspace(0.0, t, 4001)
    theta = 0.2 + 0.3 * s + 0.2 * (1.0 - np.cos(s))
    v = 0.5 + 0.1 * s
    integrand = np.column_stack([v * np.cos(theta), v * np.sin(theta)])
    x, y = np.trapezoid(integrand, s, axis=0) if t > 0 else (0.0, 0.0)
    return x, y, theta[-1], v[-1], 0.3 + 0.2 * np.sin(t)


def test_default_model_predicts_the_ramped_robot_step_by_step():
    """The default model (midpoint discretisation, the inner loop's command ramp) against
    the robot it stands for, simulated finely: the unicycle following the commands the
    plan's feedback makes, each reached along the smoothstep, over the first second (five
    steps, where the frozen linearisation holds on this turning reference). What is left is
    second order (linearisation and h^2); the Euler model without the ramp, eq. 10 as
    printed, misses the reference's change within each period and the ramp's shortfall."""
    ramp, k = 0.1, 3                       # timing.command_ramp; the window starts at t = kh
    horizon = 5
    times = PERIOD * (k + np.arange(-1, horizon + 1))
    samples = np.array([_accelerating_turn(t) for t in times])
    window = ReferenceWindow(samples[:, 2], samples[:, 3:5])
    error, previous = 0.05 * ERROR, 0.1 * PREVIOUS
    mu = np.linspace(-0.02, 0.03, 2 * LmpcConfig().laguerre_terms)
    deviations = {}
    for name, discretisation, command_ramp in (('default', 'midpoint', ramp),
                                               ('euler', 'euler', 0.0)):
        config = LmpcConfig(prediction_horizon=horizon, control_horizon=horizon,
                            discretisation=discretisation)
        assert (config.linearisation, LmpcConfig().discretisation) == ('frozen', 'midpoint')
        controller = LmpcController(config, PERIOD, command_ramp)
        _, _, _, p, free = controller.cost_matrices(error, previous, window)
        predicted = free + p @ mu
        feedback = previous + controller._lc_basis @ mu            # eta~(k+m)
        commands = window.velocity[1:-1] - feedback                # eta_c = eta_r - eta~
        simulated = _robot_errors(times, _accelerating_turn, commands,
                                  window.velocity[0] - previous, error, ramp)
        deviations[name] = np.abs(predicted - simulated).max(axis=1)   # per step
    # Measured: default 0.2 .. 2.6 mm (mrad), Euler 4.9 .. 15 mm over the five steps.
    assert np.all(deviations['default'] < 3e-3), deviations
    assert np.all(deviations['default'] < 0.25 * deviations['euler']), deviations


def _right_angle_run(infeasible):
    """25 s of pfr-h0.1 (config/campaigns/robustness.yaml) through a right-angled corner of
    0.26 m at 0.56 m/s (at 17.9 s): omega_r = 2.15 rad/s against the bound of 1."""
    with open('config/campaigns/robustness.yaml') as spec:
        controllers = {c['name']: c['overrides'] for c in yaml.safe_load(spec)['controllers']}
    overrides = {section: dict(values) for section, values in
                 controllers['lmpc-triggered-pfr-h0.1'].items()}
    overrides['shared'].update({'trajectory.name': 'right_angle',
                                'trajectory.right_angle.speed': 0.56,
                                'trajectory.right_angle.corner_radius': 0.26})
    overrides['lmpc']['lmpc.infeasible'] = infeasible
    loop = ClosedLoop(load_experiment_config('config/paper.yaml', overrides))
    return loop, loop.run(25.0)


def test_a_relaxed_solve_takes_a_corner_the_bounds_cannot_follow():
    """``lmpc.infeasible: relax``: where the plain problem is infeasible (the corner's omega_r
    steps past the bound) the relaxed one gives a plan, projected onto the bounds: no solve
    fails, every command stays within the velocity and increment bounds, and the excursion
    at the corner is smaller than with the fallback to the stored plan."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')     # clarabel warns of each infeasible problem
        failing, fallback = _right_angle_run('fail')
        relaxing, relaxed = _right_angle_run('relax')
    assert failing.motion.failures > 0 and failing.motion.relaxed == 0
    assert relaxing.motion.failures == 0 and relaxing.motion.relaxed > 0
    lmpc = relaxing.config.motion.lmpc
    commands = relaxed.outer_command
    assert np.all(np.abs(commands) <= np.asarray(lmpc.velocity_bounds) + 1e-9)
    assert np.all(np.abs(np.diff(commands, axis=0)) <= np.asarray(lmpc.increment_bounds) + 1e-9)

    def excursion(trace):
        return np.hypot(*(trace.state[:, :2] - trace.reference[:, :2]).T)[trace.time > 10].max()
    assert excursion(relaxed) < 0.75 * excursion(fallback)


def _corner_window(horizon, period, step_at, omega=0.69, speed=0.46):
    """The reference along a straight line into a circle: omega_r steps from 0 to ``omega``
    at row ``step_at`` of the window (rows k-1 .. k+N_p)."""
    n = horizon + 2
    w = np.where(np.arange(n) >= step_at, omega, 0.0)
    v = np.full(n, speed)
    theta = np.concatenate([[0.0], np.cumsum(w[:-1] * period)])
    step = np.column_stack([np.cos(theta[:-1]), np.sin(theta[:-1])]) * (v[:-1, None] * period)
    position = np.vstack([[0.0, 0.0], np.cumsum(step, axis=0)])
    return ReferenceWindow(theta, np.column_stack([v, w]), position)


H01 = dict(prediction_horizon=40, control_horizon=12, dv_max=0.1, domega_max=0.25,
           laguerre_pole=0.8944)


def test_command_increments_plan_a_corner_whose_step_the_papers_increments_cannot_follow():
    """On the robot's path into a corner (omega_r steps by 0.69 rad/s, 9 steps ahead, the
    bound 0.25 per step) the paper's problem is infeasible: the Laguerre functions of eta~
    make no such step while the command's other increments stay bounded, and its relaxed plan
    turns the wrong way. With the command's
    increments spanned, holding the command is always feasible, and the plan turns into the
    corner ahead of it, every row within the bounds."""
    window = _corner_window(40, 0.1, step_at=10)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        with pytest.raises(SolverError):
            LmpcController(LmpcConfig(**H01), 0.1, 0.05).solve(np.zeros(3), np.zeros(2), window)
        # The least violation turns right before the left corner (docs/dual-loop.md).
        relaxed = LmpcController(LmpcConfig(**H01, infeasible='relax'), 0.1, 0.05).solve(
            np.zeros(3), np.zeros(2), window)
    assert relaxed.method == 'relaxed' and relaxed.commands[:9, 1].max() < -0.2
    config = LmpcConfig(**H01, increments_of='command')
    plan = LmpcController(config, 0.1, 0.05).solve(np.zeros(3), np.zeros(2), window)
    rows = plan.commands[:config.constrained_steps]
    assert np.all(np.abs(rows) <= config.velocity_bounds + 1e-9)
    increments = np.diff(np.vstack([[0.46, 0.0], rows]), axis=0)
    assert np.all(np.abs(increments) <= config.increment_bounds + 1e-9)
    # Turning before omega_r does (row 8 is the step before the corner's), near it 3 rows on.
    assert 0.1 < rows[8, 1] < 0.69 and abs(rows[11, 1] - 0.69) < 0.1
    assert np.abs(plan.predicted_errors[:, :2]).max() < 0.01


@pytest.mark.parametrize('terminal', [False, True])
@pytest.mark.parametrize('bounds', ['loose', 'active'])
def test_command_increments_are_the_papers_problem_where_the_references_increments_lie_in_basis(
        terminal, bounds):
    """A reference whose increments are a combination of the Laguerre functions: the two
    parameterisations are the same problem under mu = mu_r + nu (module docstring), so they
    give the same plan, with the bounds inactive or active, with or without Theorem 1's
    terminal constraint."""
    horizon, period = 40, 0.1
    limits = LOOSE if bounds == 'loose' else dict(v_max=0.8, omega_max=0.5, dv_max=0.1,
                                                  domega_max=0.03)
    common = dict(H01, **limits, terminal_constraint=terminal)
    basis = laguerre_basis(0.8944, 8, horizon)
    rng = np.random.default_rng(3)
    increments = basis @ (0.02 * rng.standard_normal((8, 2)))       # Delta eta_r(k .. k+N_p-1)
    velocity = np.vstack([[0.4, 0.1], [0.4, 0.1] + np.cumsum(increments, axis=0)])
    velocity = np.vstack([velocity, velocity[-1]])
    theta = np.concatenate([[0.3], 0.3 + np.cumsum(velocity[:-1, 1] * period)])
    window = ReferenceWindow(theta, velocity, np.zeros((horizon + 2, 2)))
    error, previous = np.array([0.02, -0.01, 0.03]), np.array([0.01, -0.02])
    plans = [LmpcController(LmpcConfig(**common, increments_of=kind), period, 0.05).solve(
        error, previous, window) for kind in ('feedback', 'command')]
    if bounds == 'active':
        assert plans[0].method != 'unconstrained'
    tolerance = 1e-9 if bounds == 'loose' and not terminal else 1e-5   # the backend's
    np.testing.assert_allclose(plans[1].commands, plans[0].commands, atol=tolerance)
    np.testing.assert_allclose(plans[1].predicted_errors, plans[0].predicted_errors,
                               atol=tolerance)
    assert plans[1].cost == pytest.approx(plans[0].cost, rel=1e-6, abs=1e-9)
