"""The baselines of issue 12: Kanayama's law, the nonlinear MPC, the PI inner loop."""

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.errors import ConfigError, SolverError
from wmr_dualloop.core.force_controller import ForceConfig, ForceController
from wmr_dualloop.core.kanayama import KanayamaConfig, KanayamaLaw
from wmr_dualloop.core.lmpc import LmpcConfig, ReferenceWindow
from wmr_dualloop.core.metrics import compute_metrics
from wmr_dualloop.core.motion_controller import MotionConfig, check_period
from wmr_dualloop.core.plant import ModelConfig
from wmr_dualloop.core.simulation import run_experiment
from wmr_dualloop.core.trajectories import (TrajectoryConfig, make_trajectory, pose_error,
                                            wrap_angle)
from wmr_dualloop.core.velocity_pi import PiConfig, PiGains, VelocityPi

PAPER = os.path.join(os.path.dirname(__file__), '..', 'config', 'paper.yaml')
finite = dict(allow_nan=False, allow_infinity=False)


def reference_row(trajectory, t):
    ref = trajectory.sample(t)
    return np.array([ref.x, ref.y, ref.theta, ref.v, ref.omega], dtype=float)


def window_at(trajectory, t, period, horizon):
    """The :class:`ReferenceWindow` the motion controller hands on at ``t``."""
    ref = trajectory.sample(t + period * np.arange(-1, horizon + 1))
    return ReferenceWindow(np.asarray(ref.theta, float), np.column_stack([ref.v, ref.omega]),
                           np.column_stack([ref.x, ref.y]))


# -- Kanayama --------------------------------------------------------------------------------

def test_kanayama_law_matches_its_equations():
    law = KanayamaLaw(KanayamaConfig())
    # Heading 0: the robot frame is the odom frame.
    v, w = law.step([0.01, 0.02, 0.0], [0, 0, 0.0, 0.5, 0.1])
    assert v == pytest.approx(0.5 + 10 * 0.01)
    assert w == pytest.approx(0.1 + 0.5 * 64 * 0.02)
    # Heading pi/2 (theta_r = pi/2 + e_theta): x_e = e_y, y_e = -e_x.
    e = np.array([0.03, -0.01, 0.2])
    v, w = law.step(e, [0, 0, math.pi / 2 + 0.2, 0.4, -0.3])
    assert v == pytest.approx(0.4 * math.cos(0.2) + 10 * -0.01)
    assert w == pytest.approx(-0.3 + 0.4 * (64 * -0.03 + 16 * math.sin(0.2)))
    # Any heading: the rotation into the robot frame, and other gains.
    law = KanayamaLaw(KanayamaConfig(k_x=3.0, k_y=5.0, k_theta=7.0))
    theta = 2.5 - 0.2
    x_e, y_e = np.array([[math.cos(theta), math.sin(theta)],
                         [-math.sin(theta), math.cos(theta)]]) @ e[:2]
    v, w = law.step(e, [1, 2, 2.5, 0.4, -0.3])
    assert v == pytest.approx(0.4 * math.cos(0.2) + 3 * x_e)
    assert w == pytest.approx(-0.3 + 0.4 * (5 * y_e + 7 * math.sin(0.2)))


def test_kanayama_error_decays_on_a_nominal_run():
    # The unicycle following each command exactly over the 10 ms it is held, on a circle
    # (v_r = 0.5 m/s, omega_r = 0.25 rad/s), from q~(0) = (0.3, -0.2, 0.2).
    law = KanayamaLaw(KanayamaConfig())
    circle = make_trajectory(TrajectoryConfig(name='circle'))
    q = reference_row(circle, 0.0)[:3] - np.array([0.3, -0.2, 0.2])
    period, substeps = 0.01, 20
    lyapunov, norms = [], []
    for k in range(1001):
        ref = reference_row(circle, k * period)
        e = pose_error(ref[:3], q)
        c, s = math.cos(q[2]), math.sin(q[2])
        x_e, y_e = c * e[0] + s * e[1], -s * e[0] + c * e[1]
        lyapunov.append((x_e ** 2 + y_e ** 2) / 2 + (1 - math.cos(e[2])) / 64.0)
        norms.append(np.linalg.norm(e))
        v, w = law.step(e, ref)
        for _ in range(substeps):
            q = q + period / substeps * np.array([v * math.cos(q[2]), v * math.sin(q[2]), w])
    lyapunov, norms = np.array(lyapunov), np.array(norms)
    # V = (x_e^2 + y_e^2)/2 + (1 - cos e_theta)/K_y never increases (Kanayama's proof).
    assert np.diff(lyapunov).max() < 1e-9
    assert norms[0] == pytest.approx(math.sqrt(0.3 ** 2 + 0.2 ** 2 + 0.2 ** 2))
    assert norms[100] < 0.15         # 0.115 at 1 s
    assert norms[200] < 1e-3         # 0.78 mm at 2 s
    # What is left is the hold's: the command is constant over 10 ms while the circle turns.
    assert norms[500:].max() < 2e-4  # 0.128 mm


def test_kanayama_runs_at_its_own_rate_or_is_refused():
    kanayama = MotionConfig(controller='kanayama')
    with pytest.raises(ConfigError, match=r'timing.outer_period: 0.01 and timing.command_ramp'):
        check_period(kanayama, 0.2, 0.01)
    check_period(kanayama, 0.01, 0.01)                     # default: the inner period
    check_period(MotionConfig(controller='kanayama', kanayama=KanayamaConfig(period=0.2)),
                 0.2, 0.01)                                # its own rate, given
    with pytest.raises(ConfigError, match='kanayama.period=0.05'):
        check_period(MotionConfig(controller='kanayama', kanayama=KanayamaConfig(period=0.05)),
                     0.2, 0.01)
    check_period(MotionConfig(controller='lmpc'), 0.2, 0.01)
    with pytest.raises(ConfigError, match='controller=kanayama'):
        load_experiment_config(PAPER, {'lmpc': {'controller': 'kanayama'}})


# -- PI inner loop ---------------------------------------------------------------------------

def pi_step_response(gains, duration=0.5, dt=1e-4, disturbance=0.0, limit=None):
    """Velocity of the nominal channel ``v' = b0 tau + d`` under the PI, after a command
    step from 0 to 1 at t = 0 (no feedforward: the step has no rate)."""
    b0 = ModelConfig().input_gains
    loop = VelocityPi(PiConfig(linear=gains, angular=gains), b0)
    v = np.zeros(2)
    saturated = np.zeros(2, dtype=bool)
    out = []
    for _ in range(int(round(duration / dt))):
        out.append(v.copy())
        tau = loop.step(np.ones(2), np.zeros(2), v, np.full(2, np.nan), dt, saturated)
        if limit is not None:
            saturated = np.abs(tau) > limit
            tau = np.clip(tau, -limit, limit)
        v = v + dt * (np.asarray(b0) * tau + disturbance)
    return np.array(out), loop


def test_pi_loop_has_the_first_order_response_of_its_gains():
    t = 1e-4 * np.arange(5000)
    # Proportional only: exactly first order, time constant 1 / k_p.
    response, _ = pi_step_response(PiGains(proportional_gain=60.0, integral_gain=0.0))
    np.testing.assert_allclose(response[:, 0], 1 - np.exp(-60.0 * t), atol=3e-3)
    np.testing.assert_allclose(response[:, 1], response[:, 0])
    # The defaults: (k_p s + k_i) / (s^2 + k_p s + k_i), within 12 % of first order.
    from scipy import signal
    gains = PiGains()
    kp, ki = gains.proportional_gain, gains.integral_gain
    response, _ = pi_step_response(gains)
    _, expected = signal.step(signal.TransferFunction([kp, ki], [1, kp, ki]), T=t)
    np.testing.assert_allclose(response[:, 0], expected, atol=3e-3)
    first_order = 1 - np.exp(-kp * t)
    assert 0.09 < np.abs(response[:, 0] - first_order).max() < 0.12
    assert response[int(0.05 / 1e-4), 0] > 0.9           # 90 % within 50 ms


def test_pi_loop_removes_a_constant_disturbance_and_holds_its_integral_when_saturated():
    response, _ = pi_step_response(PiGains(), duration=2.0, disturbance=-3.0)
    assert abs(response[-1, 0] - 1.0) < 1e-4
    # Saturated all along, the integral does not wind up.
    _, loop = pi_step_response(PiGains(), duration=0.2, limit=1e-3)
    np.testing.assert_allclose(loop.integral, 1e-4)      # the first step's, then held


def test_the_force_controller_runs_the_pi_loop_with_the_eso_beside_it():
    from wmr_dualloop.core.plant import Plant, PlantConfig
    from wmr_dualloop.core.disturbances import Disturbance, DisturbanceConfig
    model = ModelConfig()
    plant = Plant(PlantConfig(), Disturbance(DisturbanceConfig(), model.mass, model.inertia))
    plant.reset(np.zeros(5))
    force = ForceController(ForceConfig(inner='pi'), model, 0.1, 0.01)
    for j in range(301):
        if j % 20 == 0:     # a command every 0.2 s, as the outer loop sends them
            force.offer(j * 0.01, [[0.5, 0.3]])
        out = force.step(j * 0.01, plant.state[3:])
        plant.step(out.torques, 0.01)
    # The paper's disturbance, |d| ~ 3.2 m/s^2 and 5.1 rad/s^2 at 0.5 rad/s, leaves about
    # |d| w / k_i = 2.7 mm/s and 4.3 mrad/s.
    np.testing.assert_allclose(plant.state[3:], [0.5, 0.3], atol=5e-3)
    # The ESO's estimate still follows the velocity and the true disturbance.
    np.testing.assert_allclose(out.estimate[0::2], plant.state[3:], atol=2e-3)
    np.testing.assert_allclose(out.estimate[1::2], plant.lumped_disturbance(model), atol=0.05)
    assert np.all(np.isnan(out.surface)) and np.all(np.isnan(out.gain))


def test_a_command_renewed_every_inner_period_rises_at_the_rate_limit():
    # Kanayama's law at 100 Hz asks for (0.8, 1.0) from rest every 10 ms. Each ramp is
    # stretched by the rate limits (4 m/s^2, 10 rad/s^2) and replaced before it ends: linear
    # at the limit of the binding channel (v here; omega is scaled with it), it gets there in
    # about 0.8 / 4 = 0.2 s. (Restarted smoothsteps crawled: 0.026 m/s at 0.1 s.)
    force = ForceController(ForceConfig(), ModelConfig(), 0.0, 0.01)
    tracked = []
    for j in range(31):
        force.offer(j * 0.01, [[0.8, 1.0]])
        out = force.step(j * 0.01, [0.0, 0.0])
        tracked.append(np.concatenate([out.command, out.command_rate]))
    tracked = np.array(tracked)
    limits = ForceConfig().limits
    assert np.all(np.abs(tracked[:, 2:]) <= limits.rates + 1e-9)
    np.testing.assert_allclose(tracked[10, 0], 0.3626, atol=1e-3)     # 4 m/s^2 since 0.01 s
    np.testing.assert_allclose(tracked[25, :2], [0.8, 1.0])
    assert tracked[19, 0] < 0.8


def test_a_command_published_at_t_is_tracked_at_t():
    # With no ramp (or one no longer than the 10 ms inner period) a command is a step taken at
    # the inner step it arrives at. The rate limits stretch a small change to a ramp of
    # microseconds; sampled at its start, it gave the command held before, one period late.
    for ramp in (0.0, 0.01):
        force = ForceController(ForceConfig(), ModelConfig(), ramp, 0.01)
        force.step(0.0, [0.3, 0.2])                     # holds the measured velocity
        for j, command in enumerate(([0.31, 0.2], [0.31, 0.25], [0.3, 0.24], [0.3, 0.24]), 1):
            force.offer(j * 0.01, [command])
            out = force.step(j * 0.01, [0.3, 0.2])
            assert out.command == pytest.approx(tuple(command), abs=0.0)
            assert out.command_rate == (0.0, 0.0)
    # A longer ramp still starts from the value held: the paper's 0.1 s smoothstep.
    force = ForceController(ForceConfig(), ModelConfig(), 0.1, 0.01)
    force.step(0.0, [0.3, 0.2])
    force.offer(0.01, [[0.31, 0.25]])
    assert force.step(0.01, [0.3, 0.2]).command == pytest.approx((0.3, 0.2), abs=0.0)
    assert force.step(0.06, [0.3, 0.2]).command == pytest.approx((0.305, 0.225))


def test_kanayama_at_the_inner_rate_is_tracked_at_the_step_of_its_command():
    # The closed loop of the paper scenario: once the start's rate-limited rise is over, the
    # command the inner loop tracks at step j is the one the law published at step j (before
    # 2 s, the convergence asks for more than the rate limits: 1.54-1.61 s are limited).
    from wmr_dualloop.tools.baselines import case_config
    trace = run_experiment(case_config(load_experiment_config(PAPER), 'kanayama-100Hz',
                                       'eso_aismc'), 5.0)
    np.testing.assert_array_equal(trace.outer_time, trace.time)
    after = trace.time >= 2.0
    np.testing.assert_array_equal(trace.command[after], trace.outer_command[after])
    assert np.abs(np.diff(trace.outer_command[after], axis=0)).max() > 1e-4   # it changes


# -- Nonlinear MPC ---------------------------------------------------------------------------

@pytest.fixture(scope='module')
def nmpc_controllers():
    pytest.importorskip('casadi', reason='the nonlinear MPC needs CasADi (extra [nmpc])')
    from wmr_dualloop.core.nmpc import NmpcConfig, NmpcController
    lmpc = LmpcConfig()
    return {method: NmpcController(lmpc, NmpcConfig(method=method), 0.2, 0.1)
            for method in ('ipopt', 'sqp')}


ROSE = make_trajectory(TrajectoryConfig())


def check_bounds(plan, previous, lmpc, window, error):
    commands = plan.commands
    assert commands.shape == (lmpc.prediction_horizon, 2)
    increments = np.diff(np.vstack([previous, commands]), axis=0)
    # Every row, not only the published ones; projected, so exactly.
    assert np.all(np.abs(commands) <= lmpc.velocity_bounds)
    assert np.all(np.abs(increments) <= lmpc.increment_bounds + 1e-12)
    np.testing.assert_allclose(commands, window.velocity[1:-1] - plan.feedback, atol=1e-12)
    start = plan.predicted_errors[0]
    np.testing.assert_allclose(start[:2], error[:2], atol=1e-12)
    assert abs(wrap_angle(start[2] - error[2])) < 1e-12    # -pi and pi are one heading


metres = st.tuples(st.floats(-3, 3, **finite), st.floats(-3, 3, **finite),
                   st.floats(-np.pi, np.pi, **finite))
moderate = st.tuples(*[st.floats(-0.5, 0.5, **finite)] * 3)
commands = st.tuples(st.floats(-0.8, 0.8, **finite), st.floats(-1.0, 1.0, **finite))


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(method=st.sampled_from(['ipopt', 'sqp']), t=st.floats(0.0, 60.0, **finite),
       error=metres, previous=commands)
def test_nmpc_respects_every_bound(nmpc_controllers, method, t, error, previous):
    controller = nmpc_controllers[method]
    controller.reset()
    window = window_at(ROSE, t, 0.2, controller.config.prediction_horizon)
    previous = np.array(previous)
    try:
        plan = controller.solve(np.array(error), window.velocity[0] - previous, window)
    except SolverError:
        # IPOPT solved every such problem we tried; the SQP method (Gauss-Newton, CasADi's
        # line search) misses about one in five with errors of metres (docs/baselines.md),
        # and the motion controller then falls back, within the bounds.
        assert method == 'sqp'
        return
    check_bounds(plan, previous, controller.config, window, error)


forward = st.tuples(st.floats(0.0, 0.8, **finite), st.floats(-1.0, 1.0, **finite))


@settings(max_examples=30, deadline=None)
@given(t=st.floats(0.0, 60.0, **finite), error=moderate, previous=forward)
def test_nmpc_sqp_solves_errors_up_to_half_a_metre(nmpc_controllers, t, error, previous):
    """From a robot driving forward. Reversing at 0.5-0.7 m/s against the rose, the SQP's
    line search can stall (Search_Direction_Becomes_Too_Small, found by this test): the motion
    controller then falls back within the bounds (the test above), and IPOPT solves them."""
    controller = nmpc_controllers['sqp']
    controller.reset()
    window = window_at(ROSE, t, 0.2, controller.config.prediction_horizon)
    previous = np.array(previous)
    plan = controller.solve(np.array(error), window.velocity[0] - previous, window)
    check_bounds(plan, previous, controller.config, window, error)


@pytest.mark.parametrize('where', ['rose', 'heading wraps'])
def test_nmpc_warm_start_is_the_shifted_solution(nmpc_controllers, where):
    # Two consecutive steps, the robot where the first plan put it: warm-started, the second
    # solve ends where a cold one does, in fewer SQP iterations (IPOPT's barrier starts afresh
    # from any point: no fewer, docs/baselines.md). On the circle theta_r wraps from +pi to
    # -pi between the steps, and the shifted poses must follow it.
    trajectory, t = (ROSE, 10.0) if where == 'rose' else (
        make_trajectory(TrajectoryConfig(name='circle')), 6.2)
    for controller in nmpc_controllers.values():
        horizon = controller.config.prediction_horizon
        first = window_at(trajectory, t, 0.2, horizon)
        controller.reset()
        plan = controller.solve(np.array([0.05, -0.03, 0.02]), np.zeros(2), first)
        second = window_at(trajectory, t + 0.2, 0.2, horizon)
        assert where == 'rose' or first.theta[1] - second.theta[1] > 6.0
        error, feedback = plan.predicted_errors[1], plan.feedback[0]
        warm = controller.solve(error, feedback, second)
        warm_iterations = controller.iterations
        controller.reset()
        cold = controller.solve(error, feedback, second)
        assert warm.cost == pytest.approx(cold.cost, rel=1e-6, abs=1e-12)
        if controller.nmpc.method == 'sqp':
            assert warm_iterations < controller.iterations
        else:
            assert warm_iterations <= controller.iterations


def line_window(horizon, heading=0.3, speed=0.5):
    from wmr_dualloop.core.trajectories import LineConfig
    line = make_trajectory(TrajectoryConfig(name='line',
                                            line=LineConfig(heading=heading, speed=speed)))
    return window_at(line, 5.0, 0.2, horizon)


def nmpc_cost(controller, error, previous, window, commands):
    """The NLP's cost of ``commands`` from the error ``error`` (module docstring of nmpc)."""
    lmpc = controller.config
    reference = np.column_stack([window.position, window.theta])[1:]
    poses = controller.predict_poses(reference[0] - error, previous, commands)
    miss = reference[1:] - poses
    feedback = window.velocity[1:-1] - commands
    change = np.diff(np.vstack([window.velocity[0] - previous, feedback]), axis=0)
    return float(np.sum(np.asarray(lmpc.state_weights) * miss ** 2)
                 + lmpc.input_weight * np.sum(change ** 2))


def test_nmpc_reaches_the_optimum_of_simple_cases(nmpc_controllers):
    lmpc = LmpcConfig()
    horizon = lmpc.prediction_horizon
    window = line_window(horizon)
    reference_command = np.array([0.5, 0.0])
    plans = {}
    for method, controller in nmpc_controllers.items():
        controller.reset()
        # On the line at its speed: nothing to correct.
        plan = controller.solve(np.zeros(3), np.zeros(2), window)
        assert plan.cost < 1e-12
        np.testing.assert_allclose(plan.commands, np.tile(reference_command, (horizon, 1)),
                                   atol=1e-6)
        # 10 cm to the left of it, parallel: holding the reference speed costs N_p * 0.01.
        side = 0.1 * np.array([-math.sin(0.3), math.cos(0.3), 0.0])
        hold = np.tile(reference_command, (horizon, 1))
        assert nmpc_cost(controller, side, reference_command, window, hold) == \
            pytest.approx(horizon * 0.01)
        plans[method] = plan = controller.solve(side, np.zeros(2), window)
        assert plan.cost == pytest.approx(
            nmpc_cost(controller, side, reference_command, window, plan.commands), rel=1e-6)
        assert plan.cost < 0.6 * horizon * 0.01          # 0.114
        assert np.linalg.norm(plan.predicted_errors[-1]) < 0.035
        # A local minimum: no feasible perturbation of the commands does better.
        rng = np.random.default_rng(1)
        for _ in range(20):
            moved = plan.commands + rng.normal(0.0, 1e-3, plan.commands.shape)
            before = reference_command
            for row in moved:      # back within the bounds, row after row
                row[:] = np.clip(np.clip(row, before - lmpc.increment_bounds,
                                         before + lmpc.increment_bounds),
                                 -lmpc.velocity_bounds, lmpc.velocity_bounds)
                before = row
            assert nmpc_cost(controller, side, reference_command, window, moved) > \
                plan.cost - 1e-9
    assert plans['ipopt'].cost == pytest.approx(plans['sqp'].cost, rel=1e-6)
    np.testing.assert_allclose(plans['ipopt'].commands, plans['sqp'].commands, atol=1e-4)


def test_nmpc_model_is_the_inner_loops_ramp_then_hold(nmpc_controllers):
    # The prediction of the NLP's period map against the kinematics integrated finely under the
    # command the inner loop tracks: the smoothstep over T_r = 0.1 s, then held to h = 0.2 s.
    from wmr_dualloop.core.ramp import smoothstep
    controller = nmpc_controllers['ipopt']
    rng = np.random.default_rng(4)
    # A random walk at the increment bounds, within the velocity bounds.
    previous = np.array([0.3, -0.5])
    steps = rng.choice([-1.0, 1.0], (20, 2)) * LmpcConfig().increment_bounds
    commands = np.clip(previous + np.cumsum(steps, axis=0), [-0.8, -1.0], [0.8, 1.0])
    start = np.array([1.0, -2.0, 0.4])
    poses = controller.predict_poses(start, previous, commands)
    q, before, dt = start.copy(), previous, 1e-4
    for m, command in enumerate(commands):
        for i in range(int(round(0.2 / dt))):
            u = before + (command - before) * smoothstep((i + 0.5) * dt / 0.1)[0]
            heading = q[2] + dt / 2 * u[1]           # midpoint rule
            q = q + dt * np.array([u[0] * math.cos(heading), u[0] * math.sin(heading), u[1]])
        before = command
        # RK4 in steps of T_r / 2: about 2 um per period of steps at the bounds, 7 um at most
        # over the horizon.
        assert np.abs(poses[m] - q).max() < 1e-5, m


def test_nmpc_failures_raise_solver_errors(nmpc_controllers):
    window = line_window(LmpcConfig().prediction_horizon)
    for controller in nmpc_controllers.values():
        # A previous command 1.2 m/s beyond the bound: no first increment reaches it.
        with pytest.raises(SolverError):
            controller.solve(np.zeros(3), window.velocity[0] - [2.0, 0.0], window)


def test_nmpc_without_casadi_is_a_config_error(monkeypatch):
    import builtins
    real_import = builtins.__import__

    def no_casadi(name, *args, **kwargs):
        if name == 'casadi':
            raise ImportError('no casadi')
        return real_import(name, *args, **kwargs)
    monkeypatch.setattr(builtins, '__import__', no_casadi)
    from wmr_dualloop.core.nmpc import NmpcConfig, NmpcController
    with pytest.raises(ConfigError, match=r'wmr_dualloop\[nmpc\]'):
        NmpcController(LmpcConfig(), NmpcConfig(), 0.2, 0.1)


# -- The closed loop ---------------------------------------------------------------------

# RMS position error [mm] over 10-20 s of the paper scenario, measured (docs/baselines.md has
# 10-60 s); every run is deterministic, the margin is for other platforms' arithmetic.
CLOSED_LOOP_RMS_MM = {
    ('lmpc-triggered', 'eso_aismc'): 0.742, ('lmpc-triggered', 'pi'): 2.222,
    ('lmpc', 'eso_aismc'): 0.501, ('lmpc', 'pi'): 1.579,
    ('mpc', 'eso_aismc'): 2.775, ('mpc', 'pi'): 3.336,
    ('kanayama-100Hz', 'eso_aismc'): 0.049, ('kanayama-100Hz', 'pi'): 0.218,
    ('nmpc-ipopt', 'eso_aismc'): 0.508, ('nmpc-ipopt', 'pi'): 1.762,
    ('nmpc-sqp-qrqp', 'eso_aismc'): 0.509, ('nmpc-sqp-qrqp', 'pi'): 1.762,
}


@pytest.mark.parametrize('case, inner', list(CLOSED_LOOP_RMS_MM))
def test_each_controller_with_each_inner_loop_tracks_the_paper_scenario(case, inner):
    from wmr_dualloop.tools.baselines import case_config
    if case.startswith('nmpc'):
        pytest.importorskip('casadi', reason='the nonlinear MPC needs CasADi (extra [nmpc])')
    config = case_config(load_experiment_config(PAPER), case, inner)
    trace = run_experiment(config, 20.0)
    metrics = compute_metrics(trace, window=(10.0, 20.0))
    assert metrics['rms_position_error_m'] * 1e3 == pytest.approx(
        CLOSED_LOOP_RMS_MM[(case, inner)], rel=0.1)
    assert metrics['convergence_time_s'] < 2.1
    assert metrics['max_abs_torque_nm'] <= config.force.torque_limit
    # Every command published within the outer loop's velocity bounds.
    assert np.all(np.abs(trace.outer_command) <= config.motion.lmpc.velocity_bounds + 1e-9)
    if case.startswith('kanayama'):
        assert trace.outer_time[1] == pytest.approx(0.01)     # at the inner rate
        assert not trace.solved.any()
    else:
        assert trace.outer_time[1] == pytest.approx(0.2)


def test_the_pi_loops_estimate_is_the_esos():
    # With inner: pi the trace's estimate is still the ESO's. Its error dynamics are driven by
    # the disturbance alone (the applied torque enters the observer and the plant alike), so
    # it follows the true lumped disturbance exactly as closely as under the paper's loop.
    from wmr_dualloop.tools.baselines import case_config
    config = load_experiment_config(PAPER)
    errors = {}
    for inner in ('eso_aismc', 'pi'):
        trace = run_experiment(case_config(config, 'lmpc-triggered', inner), 12.0)
        errors[inner] = compute_metrics(trace)['eso_max_abs_error_after_8s']
    assert errors['pi'] < 0.03
    assert errors['pi'] == pytest.approx(errors['eso_aismc'], rel=1e-6)
