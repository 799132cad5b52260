import math

import numpy as np
import pytest

from conftest import CONFIG

from wmr_dualloop.core.aismc import AismcConfig, SlidingModeController
from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.disturbances import Disturbance, DisturbanceConfig, PulseConfig
from wmr_dualloop.core.eso import EsoConfig, ExtendedStateObserver, ObserverGains, fal
from wmr_dualloop.core.force_controller import ForceConfig, ForceController
from wmr_dualloop.core.metrics import compute_metrics
from wmr_dualloop.core.ramp import smoothstep
from wmr_dualloop.core.simulation import run_experiment
from wmr_dualloop.core.plant import ModelConfig, Plant, PlantConfig, wheel_sum_difference

MODEL = ModelConfig()
PAPER_DISTURBANCE = DisturbanceConfig(pulse=PulseConfig(enabled=False))


def test_fal_is_linear_inside_delta_and_a_power_outside():
    assert fal(0.005, 0.5, 0.01) == pytest.approx(0.005 / 0.1)
    assert fal(-0.04, 0.5, 0.01) == pytest.approx(-0.2)
    assert fal(0.01, 0.5, 0.01) == pytest.approx(0.1)   # continuous at delta


def open_loop(config, seconds=30.0, period=0.01):
    disturbance = Disturbance(PAPER_DISTURBANCE, MODEL.mass, MODEL.inertia)
    plant = Plant(PlantConfig(), disturbance)
    plant.reset(np.zeros(5))
    observer = ExtendedStateObserver(config, MODEL.input_gains)
    observer.reset([0.0, 0.0])
    torques, errors = np.zeros(2), []
    for j in range(int(seconds / period)):
        t = j * period
        estimate = observer.step(plant.state[3:], wheel_sum_difference(torques),
                                 period if j else 0.0)
        errors.append(np.concatenate([estimate[0::2] - plant.state[3:],
                                      estimate[1::2] - disturbance.acceleration(t)]))
        torques = np.array([0.3 * np.sin(t), 0.2 * np.cos(2 * t)])
        plant.step(torques, period)
    return np.array(errors)


def test_eso_converges_on_the_papers_disturbance():
    errors = open_loop(EsoConfig())
    late = np.abs(errors[800:]).max(axis=0)
    assert np.all(late[:2] < 1e-3)                     # velocities
    assert np.all(late[2:] < 0.05)                     # disturbances [m/s^2, rad/s^2]
    assert np.abs(errors[:5, 2:]).max() > 2.0          # it really started far off


def test_the_default_sub_steps_follow_the_continuous_observer():
    """The paper scenario's true velocities and applied torques replayed through the observer
    at its default sub-step and at 50 us (the continuous observer, to well below the
    difference): discretisation moves the estimates by under a tenth of the continuous
    observer's own disturbance-estimation error, per channel; single 10 ms steps do not."""
    from wmr_dualloop.core.config import load_experiment_config
    from wmr_dualloop.core.simulation import run_experiment
    config = load_experiment_config('config/paper.yaml')
    trace = run_experiment(config, 30.0)

    def replay(substep):
        observer = ExtendedStateObserver(EsoConfig(substep=substep), MODEL.input_gains)
        observer.reset(trace.state[0, 3:])
        estimates = [observer.estimate]
        for j in range(1, len(trace.time)):
            estimates.append(observer.step(trace.state[j, 3:],
                                           wheel_sum_difference(trace.torques[j - 1]), 0.01))
        return np.array(estimates)[trace.time >= 8.0]
    continuous = replay(5e-5)
    own_error = np.abs(continuous[:, 1::2] - trace.disturbance[trace.time >= 8.0]).max(axis=0)
    assert EsoConfig().substep == config.force.eso.substep == 0.002
    for substep, bound in ((EsoConfig().substep, 0.1), (0.01, None)):
        moved = np.abs(replay(substep) - continuous)[:, 1::2].max(axis=0)
        if bound is not None:
            assert np.all(moved < bound * own_error), (moved, own_error)
        else:
            assert np.any(moved > 0.2 * own_error), (moved, own_error)


def test_the_literal_gain_reading_estimates_worse():
    literal = EsoConfig(linear=ObserverGains(30.0, 30.0), angular=ObserverGains(255.0, 255.0))
    ours = np.abs(open_loop(EsoConfig())[800:, 2]).max()
    assert np.abs(open_loop(literal)[800:, 2]).max() > 3 * ours


def test_aismc_starts_on_the_surface_and_adapts_its_gain():
    smc = SlidingModeController(AismcConfig(), MODEL.input_gains)
    smc.step([0.5, 0.1], [0, 0], [0.0, 0.0], [0.0, 0.0], 0.0, np.zeros(2, bool))
    np.testing.assert_allclose(smc.surface, 0.0)
    for _ in range(10):
        smc.step([0.5, 0.1], [0, 0], [0.0, 0.0], [0.0, 0.0], 0.01, np.zeros(2, bool))
    assert np.all(smc.surface > 0) and np.all(smc.gain > AismcConfig().gamma_initial)


def track_step(config: ForceConfig, seconds=4.0):
    disturbance = Disturbance(PAPER_DISTURBANCE, MODEL.mass, MODEL.inertia)
    plant = Plant(PlantConfig(), disturbance)
    plant.reset(np.zeros(5))
    controller = ForceController(config, MODEL, ramp_time=0.1, period=0.01)
    log = []
    for j in range(int(seconds / 0.01)):
        if j % 20 == 0:     # the outer loop's period; a step in desired velocity at 0.5 s
            command = [0.5, 0.3] if j * 0.01 >= 0.5 else [0.0, 0.0]
            controller.offer(j * 0.01, [command])
        out = controller.step(j * 0.01, plant.state[3:])
        log.append(np.concatenate([[j * 0.01], plant.state[3:], out.torques]))
        plant.step(out.torques, 0.01)
    return np.array(log)


def test_aismc_tracks_a_step_in_desired_velocity_under_the_papers_disturbance():
    config = ForceConfig(eso=EsoConfig(initial_disturbance=(-2.5, -4.0)))
    log = track_step(config)
    settled = log[log[:, 0] > 1.5]
    np.testing.assert_allclose(settled[:, 1], 0.5, atol=5e-3)
    np.testing.assert_allclose(settled[:, 2], 0.3, atol=5e-3)
    assert np.abs(log[:, 3:]).max() <= config.torque_limit


def test_without_compensation_the_disturbance_is_not_rejected():
    config = ForceConfig(eso=EsoConfig(initial_disturbance=(-2.5, -4.0)),
                         aismc=AismcConfig(disturbance_compensation=False))
    settled = track_step(config)[-100:]
    assert np.abs(settled[:, 2] - 0.3).max() > 0.05


def test_torque_saturation_is_enforced():
    config = ForceConfig(torque_limit=0.5)
    log = track_step(config, seconds=1.0)
    assert np.abs(log[:, 3:]).max() == pytest.approx(0.5)


def test_smoothstep_is_c1_from_hold_to_target():
    assert smoothstep(0.0) == (0.0, 0.0) and smoothstep(1.0) == (1.0, 0.0)
    value, slope = smoothstep(0.5)
    assert value == pytest.approx(0.5) and slope == pytest.approx(1.5)


def test_the_observer_that_knows_the_actuator_lag_removes_its_limit_cycle():
    """A 20 ms torque lag in the plant: unmodelled, the paper's loop limit-cycles (about 4 mm
    RMS, a solve at every step); with ``eso.torque_lag`` at the lag, it tracks as without one
    (0.77 mm, 57 solves in 60 s: here 30 s)."""
    def run(model_lag):
        config = load_experiment_config(CONFIG, {
            'plant_sim': {'plant.torque_lag': 0.02},
            'force_controller': {'eso.torque_lag': model_lag}})
        return compute_metrics(run_experiment(config, 30.0), window=(10.0, 30.0))
    unmodelled, modelled = run(0.0), run(0.02)
    assert unmodelled['rms_position_error_m'] > 0.002
    assert modelled['rms_position_error_m'] < 0.001
    assert modelled['solves'] < 0.5 * unmodelled['solves']


def test_the_lag_the_observer_assumes_is_the_exact_first_order_response():
    """Over one step, the applied torque the observer carries on is the lag's exact response
    to the commanded torque held, whatever the sub-steps."""
    config = EsoConfig(torque_lag=0.02, substep=0.002)
    observer = ExtendedStateObserver(config, (0.25, 0.4))
    observer.reset([0.0, 0.0])
    observer.step([0.0, 0.0], [3.0, -1.0], 0.01)
    decay = math.exp(-0.01 / 0.02)
    assert observer.applied == pytest.approx([3.0 * (1 - decay), -1.0 * (1 - decay)], rel=1e-12)
