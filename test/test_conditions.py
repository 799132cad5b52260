"""Realistic conditions: each has the effect its model claims, in numbers, then in closed loop.

Plant-level checks use no disturbance and the paper's robot (m = 4 kg, J = 2.5 kg m^2,
r = 0.1 m, R = 0.4 m) unless said otherwise.
"""

import copy
import dataclasses
import math

import numpy as np
import pytest

from conftest import CONFIG, InProcessGraph
from problems import ConstantDisturbance, NoDisturbance
from wmr_dualloop.core.command_schedule import ScheduleConfig
from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.disturbances import Disturbance, DisturbanceConfig
from wmr_dualloop.core.errors import ConfigError
from wmr_dualloop.core.force_controller import ForceController
from wmr_dualloop.core.metrics import compute_metrics
from wmr_dualloop.core.odometry import OdometryConfig, OdometrySensor
from wmr_dualloop.core.plant import (FrictionConfig, ModelConfig, PayloadConfig, Plant,
                                     PlantConfig, SlopeConfig, wheel_sum_difference)
from wmr_dualloop.core.simulation import run_experiment

MODEL = ModelConfig()
B_V, B_W = MODEL.input_gains      # 2.5 m/s^2 per N m, 1.6 rad/s^2 per N m
PERIOD = 0.01


def plant(disturbance=None, **conditions):
    """A plant with the conditions, integrated at 1 ms: the tests check its physics."""
    return Plant(PlantConfig(**{'step': 0.001, **conditions}),
                 disturbance or NoDisturbance())


def run_plant(p, torques, duration, period=PERIOD):
    """Step ``p`` under constant ``torques``; return the states at 0, T, 2T, ..."""
    states = [p.state.copy()]
    for _ in range(round(duration / period)):
        states.append(p.step(torques, period))
    return np.array(states)


# -- torque lag -------------------------------------------------------------------------------
def test_torque_lag_step_response_reaches_63_percent_at_its_time_constant():
    lag = 0.05
    p = plant(torque_lag=lag)
    p.reset(np.zeros(5))
    command = np.array([1.0, 0.6])
    run_plant(p, command, lag)
    np.testing.assert_allclose(p.motor_torques, (1.0 - math.exp(-1.0)) * command, rtol=1e-12)
    # v = b_v c (t - T_a (1 - exp(-t / T_a))) for the channel torque c = tau_l + tau_r.
    t = 0.3
    run_plant(p, command, t - lag)
    ramp = t - lag * (1.0 - math.exp(-t / lag))
    assert p.state[3] == pytest.approx(B_V * 1.6 * ramp, rel=1e-9)
    assert p.state[4] == pytest.approx(B_W * 0.4 * ramp, rel=1e-9)
    without = plant()
    without.reset(np.zeros(5))
    run_plant(without, command, t)
    assert without.state[3] == pytest.approx(B_V * 1.6 * t, rel=1e-12)


# -- friction ---------------------------------------------------------------------------------
def test_coulomb_friction_stops_a_coasting_robot_in_the_predicted_distance():
    c, eps, v0 = 0.2, 0.1, 0.5
    p = plant(friction=FrictionConfig(coulomb=(c, c), smoothing=eps))
    p.reset([0.0, 0.0, 0.0, v0, 0.0])
    states = run_plant(p, [0.0, 0.0], 3.0)
    deceleration = 2 * c * B_V                      # 1 m/s^2
    v_eps = eps * MODEL.wheel_radius                # the smooth sign's width in m/s
    coulomb_distance = v0 ** 2 / (2 * deceleration)  # 0.125 m
    predicted = coulomb_distance + math.pi ** 2 * v_eps ** 2 / (12 * deceleration)
    assert states[-1, 0] == pytest.approx(predicted, rel=1e-6)
    assert states[-1, 0] == pytest.approx(coulomb_distance, rel=1e-3)
    assert states[:, 3].min() > -1e-12 and abs(states[-1, 3]) < 1e-12   # stopped, no reversal
    stopped = np.argmax(states[:, 3] < 0.01 * v0) * PERIOD
    assert stopped == pytest.approx(v0 / deceleration, abs=0.02)
    np.testing.assert_allclose(states[:, [1, 2, 4]], 0.0, atol=1e-15)


def test_viscous_friction_decays_the_velocities_at_the_predicted_rates():
    b, v0, w0 = 0.01, 0.5, 0.4
    p = plant(friction=FrictionConfig(viscous=(b, b)))
    p.reset([0.0, 0.0, 0.0, v0, w0])
    run_plant(p, [0.0, 0.0], 2.0)
    r, R = MODEL.wheel_radius, MODEL.half_track
    rate_v = 2 * b / (MODEL.mass * r ** 2)                # 0.5 1/s
    rate_w = 2 * b * R ** 2 / (MODEL.inertia * r ** 2)    # 0.128 1/s
    assert p.state[3] == pytest.approx(v0 * math.exp(-rate_v * 2.0), rel=1e-10)
    assert p.state[4] == pytest.approx(w0 * math.exp(-rate_w * 2.0), rel=1e-10)
    assert p.state[2] == pytest.approx(w0 * (1 - math.exp(-rate_w * 2.0)) / rate_w, rel=1e-10)


def test_friction_acts_on_each_wheel_separately():
    # Coulomb friction on the left wheel only, robot rolling straight: half the linear
    # deceleration, and a yaw acceleration -R c / (J r) (the left wheel is the one the
    # positive tau_l - tau_r speeds up).
    c = 0.2
    p = plant(friction=FrictionConfig(coulomb=(c, 0.0), smoothing=0.01))
    p.reset([0.0, 0.0, 0.0, 0.5, 0.0])
    p.step([0.0, 0.0], 0.001)
    assert p.state[3] == pytest.approx(0.5 - c * B_V * 0.001, rel=1e-6)
    assert p.state[4] == pytest.approx(-c * B_W * 0.001, rel=1e-3)


# -- slip -------------------------------------------------------------------------------------
def test_encoders_see_the_rim_speeds_the_slip_makes():
    s_l, s_r = 0.1, 0.3
    p = plant(slip=(s_l, s_r))
    v, w = 0.5, 0.2
    p.reset([1.0, 2.0, 0.3, v, w])
    measured = p.odometry()
    R = MODEL.half_track
    u_l, u_r = (v + R * w) / (1 - s_l), (v - R * w) / (1 - s_r)
    np.testing.assert_allclose(measured, [1.0, 2.0, 0.3, (u_l + u_r) / 2, (u_l - u_r) / (2 * R)],
                               rtol=1e-14)
    np.testing.assert_array_equal(p.state, [1.0, 2.0, 0.3, v, w])   # the body is unaffected


def test_slip_lowers_the_distance_travelled_under_the_same_wheel_motion_by_its_ratio():
    # The inner loop holds the measured (encoder) speed at 0.5 m/s for 10 s: the same wheel
    # motion with and without slip; the robot covers (1 - s) of the distance.
    config = load_experiment_config(CONFIG)
    force_config = dataclasses.replace(config.force, schedule=ScheduleConfig(
        command_timeout=60.0, max_open_loop=60.0))

    def distance(slip):
        p = plant(slip=(slip, slip))
        force = ForceController(force_config, config.model, config.timing.command_ramp,
                                PERIOD)
        force.offer(0.0, [[0.5, 0.0]])
        for j in range(1000):
            p.step(force.step(j * PERIOD, p.odometry()[3:]).torques, PERIOD)
        return p.state[0], p.state[3], p.odometry()[3]
    x0, v0, measured0 = distance(0.0)
    x, v, measured = distance(0.2)
    assert x0 == pytest.approx(5.0, abs=0.05)
    assert x / x0 == pytest.approx(0.8, abs=5e-4)
    assert measured == pytest.approx(measured0, abs=1e-6) and measured0 == pytest.approx(0.5)
    assert v == pytest.approx(0.8 * 0.5, abs=1e-6)


# -- payload ----------------------------------------------------------------------------------
def test_payload_step_changes_the_acceleration_by_the_mass_ratio_at_its_time():
    t_p, dm, dj = 0.505, 2.0, 1.5          # inside an inner period: the step is split there
    disturbance = ConstantDisturbance([0.3, -0.2])
    p = plant(disturbance, payload=PayloadConfig(time=t_p, mass=dm, inertia=dj))
    p.reset(np.zeros(5))
    torques = [1.0, 0.5]
    run_plant(p, torques, 1.0)
    ratio_v, ratio_w = MODEL.mass / (MODEL.mass + dm), MODEL.inertia / (MODEL.inertia + dj)
    a_v, a_w = B_V * 1.5 + 0.3, B_W * 0.5 - 0.2     # before, per the paper's model
    assert p.loaded
    assert p.state[3] == pytest.approx(a_v * t_p + ratio_v * a_v * (1.0 - t_p), rel=1e-12)
    assert p.state[4] == pytest.approx(a_w * t_p + ratio_w * a_w * (1.0 - t_p), rel=1e-12)
    early = plant(disturbance, payload=PayloadConfig(time=t_p, mass=dm, inertia=dj))
    early.reset(np.zeros(5))
    run_plant(early, torques, 0.5)
    assert not early.loaded and early.state[3] == pytest.approx(a_v * 0.5, rel=1e-12)


def test_a_payload_at_the_start_is_on_from_the_reset():
    p = plant(payload=PayloadConfig(time=0.0, mass=4.0))
    p.reset(np.zeros(5))
    assert p.loaded
    p.step([1.0, 1.0], 1.0)
    assert p.state[3] == pytest.approx(B_V * 2.0 / 2.0)


# -- slope ------------------------------------------------------------------------------------
@pytest.mark.parametrize('heading', [0.0, math.pi / 3, 0.3 + math.pi / 2, math.pi, -2.0])
def test_slope_force_projects_on_the_heading(heading):
    force, direction = 6.0, 0.3
    p = plant(slope=SlopeConfig(force=force, direction=direction))
    p.reset([0.0, 0.0, heading, 0.0, 0.0])
    run_plant(p, [0.0, 0.0], 1.0)
    acceleration = force * math.cos(direction - heading) / MODEL.mass
    assert p.state[3] == pytest.approx(acceleration * 1.0, abs=1e-12)
    assert p.state[4] == 0.0 and p.state[2] == heading   # no moment about the centre
    assert p.state[0] == pytest.approx(0.5 * acceleration * math.cos(heading), abs=1e-12)


# -- odometry noise and latency ---------------------------------------------------------------
NOISE = dict(pose_std=(0.01, 0.02, 0.03), twist_std=(0.04, 0.05), seed=11)


def sample_sensor(config, truths):
    sensor = OdometrySensor(config, PERIOD)
    return np.array([sensor.step(k * PERIOD, truth) for k, truth in enumerate(truths)])


def test_odometry_noise_has_the_configured_std_and_depends_only_on_seed_and_sample():
    n = 20000
    noise = sample_sensor(OdometryConfig(**NOISE), np.zeros((n, 5)))
    std = NOISE['pose_std'] + NOISE['twist_std']
    np.testing.assert_allclose(noise.std(axis=0), std, rtol=0.03)
    assert np.all(np.abs(noise.mean(axis=0)) < 4 * np.array(std) / math.sqrt(n))
    correlation = np.corrcoef(noise.T) - np.eye(5)
    assert np.abs(correlation).max() < 0.05
    np.testing.assert_array_equal(sample_sensor(OdometryConfig(**NOISE), np.zeros((n, 5))),
                                  noise)
    alone = OdometrySensor(OdometryConfig(**NOISE), PERIOD)
    np.testing.assert_array_equal(alone.step(12345 * PERIOD, np.zeros(5)), noise[12345])
    other = sample_sensor(OdometryConfig(**dict(NOISE, seed=12)), np.zeros((100, 5)))
    assert np.abs(other - noise[:100]).min() > 0.0


def test_odometry_latency_delays_the_measurement_by_exactly_its_time():
    p = plant(Disturbance(DisturbanceConfig(), MODEL.mass, MODEL.inertia))
    p.reset([0.0, 0.0, 0.2, 0.1, 0.0])
    rng = np.random.default_rng(0)
    truths = [p.odometry()]
    for _ in range(200):
        p.step(rng.normal(size=2), PERIOD)
        truths.append(p.odometry())
    for noise in ({}, NOISE):
        prompt = sample_sensor(OdometryConfig(**noise), truths)
        late = sample_sensor(OdometryConfig(latency=0.05, **noise), truths)
        np.testing.assert_array_equal(late[5:], prompt[:-5])
        np.testing.assert_array_equal(late[:5], np.tile(prompt[0], (5, 1)))
    np.testing.assert_array_equal(sample_sensor(OdometryConfig(), truths), truths)


def test_a_sample_asked_again_is_repeated_not_delayed_further():
    sensor = OdometrySensor(OdometryConfig(latency=0.02, **NOISE), PERIOD)
    first = [sensor.step(k * PERIOD, np.full(5, float(k))) for k in range(4)]
    again = sensor.step(3 * PERIOD, np.full(5, 99.0))
    np.testing.assert_array_equal(again, first[3])
    assert sensor.step(4 * PERIOD, np.full(5, 4.0))[0] == pytest.approx(2.0, abs=0.1)


def test_a_latency_that_is_not_a_whole_number_of_periods_is_rejected():
    with pytest.raises(ConfigError, match='odometry.latency=0.015'):
        OdometrySensor(OdometryConfig(latency=0.015), PERIOD)
    with pytest.raises(ConfigError, match='odometry.latency=0.015'):
        load_experiment_config(CONFIG, {'plant_sim': {'odometry.latency': 0.015}})


# -- the lumped disturbance -------------------------------------------------------------------
EVERYTHING = dict(torque_lag=0.02, slip=(0.05, 0.12),
                  friction=FrictionConfig(coulomb=(0.2, 0.3), viscous=(0.02, 0.01)),
                  payload=PayloadConfig(time=0.3, mass=1.0, inertia=0.5),
                  slope=SlopeConfig(force=5.0, direction=1.0),
                  model=ModelConfig(mass=4.6, inertia=2.2, wheel_radius=0.105))


@pytest.mark.parametrize('conditions', [{}, EVERYTHING], ids=['paper', 'everything'])
def test_the_lumped_disturbance_is_what_an_ideal_observer_sees(conditions):
    # The left-limit derivative of the encoder twist at t (a backward difference over the last
    # delta of the period, under the same torques) minus the nominal model's b tau_bar.
    true = conditions.get('model', MODEL)
    p = Plant(PlantConfig(**{'step': 0.001, **conditions}),
              Disturbance(DisturbanceConfig(), true.mass, true.inertia))
    p.reset([0.0, 0.0, 0.3, 0.4, 0.1])
    rng = np.random.default_rng(2)
    delta = 1e-6
    for _ in range(60):
        torques = rng.normal(0.0, 2.0, size=2)
        probe = copy.deepcopy(p)
        probe.step(torques, PERIOD - delta)
        before = probe.odometry()[3:]
        probe.step(torques, delta)
        p.step(torques, PERIOD)
        observed = (probe.odometry()[3:] - before) / delta \
            - np.array(MODEL.input_gains) * wheel_sum_difference(torques)
        np.testing.assert_allclose(p.lumped_disturbance(MODEL), observed, atol=2e-3)
    if not conditions:   # nothing but the disturbance: it is the disturbance, to rounding
        d = p.disturbance.acceleration(np.array([p.time]))[0]
        np.testing.assert_allclose(p.lumped_disturbance(MODEL), d, rtol=1e-12, atol=1e-12)


# -- closed loop: each condition on the paper scenario ----------------------------------------
DURATION = 15.0
WINDOW = (5.0, DURATION)


def with_scenario(config, **changes):
    plant_changes = {k: v for k, v in changes.items() if k != 'odometry'}
    scenario = dataclasses.replace(
        config.scenario, plant=dataclasses.replace(config.scenario.plant, **plant_changes),
        odometry=changes.get('odometry', config.scenario.odometry))
    return dataclasses.replace(config, scenario=scenario)


@pytest.fixture(scope='module')
def paper():
    config = load_experiment_config(CONFIG)
    trace = run_experiment(config, DURATION)
    return config, trace, compute_metrics(trace, window=WINDOW)


def closed_loop(paper, **changes):
    config = with_scenario(paper[0], **changes)
    trace = run_experiment(config, DURATION)
    eso_error = np.abs(trace.estimate[:, 1::2] - trace.disturbance)
    return trace, compute_metrics(trace, window=WINDOW), eso_error


def rms(metrics):
    return metrics['rms_position_error_m']


def test_closed_loop_torque_lag(paper):
    # 20 ms of lag: the ESO sees torques that the wheels do not yet apply; the lumped term
    # b (tau_m - tau) follows every torque change faster than the observer can.
    trace, metrics, eso_error = closed_loop(paper, torque_lag=0.02)
    assert rms(metrics) > 2.5 * rms(paper[2])
    assert np.abs(trace.disturbance - paper[1].disturbance).max() > 1.0
    assert np.median(eso_error[trace.time >= 8.0]) > 0.5


def test_closed_loop_friction(paper):
    # Friction is a slowly varying lumped disturbance (but for the Coulomb jumps when a wheel
    # reverses): the ESO takes it, and the tracking is almost the paper's.
    trace, metrics, eso_error = closed_loop(
        paper, friction=FrictionConfig(coulomb=(0.3, 0.3), viscous=(0.02, 0.02)))
    assert np.abs(trace.disturbance - paper[1].disturbance).max() > 1.0
    assert np.median(eso_error[trace.time >= 8.0]) < 0.03
    assert np.abs(trace.position_error() - paper[1].position_error()).max() > 1e-5
    assert rms(metrics) == pytest.approx(rms(paper[2]), rel=0.2)


def test_closed_loop_slip(paper):
    # The inner loop holds the encoder speed: the robot runs (1 - s) slower than commanded
    # and the outer loop's feedback has to make it up.
    trace, metrics, eso_error = closed_loop(paper, slip=(0.1, 0.1))
    assert rms(metrics) > 10 * rms(paper[2])
    assert np.median(eso_error[trace.time >= 8.0]) < 0.03


def test_closed_loop_payload_step(paper):
    t_p = 8.0
    payload = PayloadConfig(time=t_p, mass=4.0, inertia=2.5)
    trace, metrics, eso_error = closed_loop(paper, payload=payload)
    before = trace.time <= t_p
    np.testing.assert_array_equal(trace.state[before], paper[1].state[before])
    assert np.abs(trace.disturbance - paper[1].disturbance)[~before].max() > 0.5
    # The heavier body's b tau term changes with every torque, faster than the observer: it
    # estimates the lumped disturbance to a few per cent of its size, not to the paper's 1 %.
    late = trace.time >= t_p + 2.0
    size = np.median(np.abs(trace.disturbance[late]), axis=0)
    assert np.all(np.median(eso_error[late], axis=0) < 0.1 * size)
    assert np.abs(trace.position_error() - paper[1].position_error()).max() > 1e-5
    assert rms(metrics) == pytest.approx(rms(paper[2]), rel=0.1)


def test_closed_loop_slope(paper):
    force, direction = 20.0, 0.5
    slope = SlopeConfig(force=force, direction=direction)
    trace, metrics, eso_error = closed_loop(paper, slope=slope)
    # Without model mismatch the lumped disturbance is the disturbance plus the slope's pull.
    pull = force * np.cos(direction - trace.state[:, 2]) / MODEL.mass
    np.testing.assert_allclose(trace.disturbance[:, 0] - paper[1].disturbance[:, 0], pull,
                               atol=1e-12)
    assert np.median(eso_error[trace.time >= 8.0]) < 0.03
    assert np.abs(trace.position_error() - paper[1].position_error()).max() > 1e-5
    assert rms(metrics) == pytest.approx(rms(paper[2]), rel=0.2)


def test_closed_loop_odometry_noise(paper):
    trace, metrics, _ = closed_loop(paper, odometry=OdometryConfig(
        pose_std=(0.005, 0.005, 0.005), twist_std=(0.01, 0.01), seed=1))
    assert rms(metrics) > 2 * rms(paper[2])
    # The truth is the plant's: sensing does not change it (without mismatch it is d(t)).
    np.testing.assert_array_equal(trace.disturbance, paper[1].disturbance)


def test_closed_loop_odometry_latency(paper):
    trace, metrics, _ = closed_loop(paper, odometry=OdometryConfig(latency=0.02))
    assert rms(metrics) > 5 * rms(paper[2])
    np.testing.assert_array_equal(trace.disturbance, paper[1].disturbance)


# -- the ROS graph goes through the same models -------------------------------------------------
GRAPH_CONDITIONS = {'plant.torque_lag': 0.02, 'plant.slip': [0.05, 0.1],
                    'plant.friction.coulomb': [0.2, 0.3], 'plant.friction.viscous': [0.02, 0.01],
                    'plant.payload.time': 1.0, 'plant.payload.mass': 1.0,
                    'plant.payload.inertia': 0.5, 'plant.slope.force': 5.0,
                    'plant.slope.direction': 1.0, 'odometry.pose_std': [0.002, 0.002, 0.004],
                    'odometry.twist_std': [0.01, 0.01], 'odometry.seed': 5,
                    'odometry.latency': 0.02}


@pytest.mark.ros
def test_lockstep_with_every_condition_equals_the_headless_run():
    from rclpy.serialization import deserialize_message
    from wmr_dualloop.analysis.trace import TraceBuilder
    duration = 2.0
    graph = InProcessGraph(extra={'plant_sim': dict(GRAPH_CONDITIONS, duration=duration)})
    try:
        assert graph.run(duration), 'the lockstep run did not finish'
        observer = graph.observer
        trace = observer.builder().trace()
        # Without ground_truth the state falls back to odom: what the controllers measured.
        measured = TraceBuilder()
        for topic, raw in observer.received:
            if topic != 'ground_truth':
                measured.add(topic, deserialize_message(raw, observer.types[topic]))
        measured = measured.trace()
    finally:
        graph.close()
    config = load_experiment_config(CONFIG, {'plant_sim': GRAPH_CONDITIONS})
    headless = run_experiment(config, duration)
    assert trace.time.size == headless.time.size == round(duration / PERIOD) + 1
    np.testing.assert_array_equal(trace.solved, headless.solved)
    for name in ('state', 'torques', 'estimate', 'disturbance', 'outer_command'):
        np.testing.assert_allclose(getattr(trace, name), getattr(headless, name), atol=1e-9,
                                   err_msg=name)
    assert np.abs(measured.state[:, :2] - headless.state[:, :2]).max() > 3e-3
    assert abs(compute_metrics(trace, window=(0.0, duration))['rms_position_error_m']
               - compute_metrics(headless, window=(0.0, duration))['rms_position_error_m']) \
        < 1e-6


def test_the_condition_study_names_real_parameters_and_tabulates_each_run():
    from wmr_dualloop.tools.condition_study import CONDITIONS, study, table
    for overrides in CONDITIONS.values():   # each loads: every name is a plant_sim parameter
        load_experiment_config(CONFIG, {'plant_sim': overrides})
    chosen = {label: CONDITIONS[label] for label in ('paper scenario', 'slip 10 %')}
    results = study(CONFIG, 2.0, chosen)
    assert results['slip 10 %']['final_position_error_m'] \
        > results['paper scenario']['final_position_error_m']
    lines = table(results).splitlines()
    assert len(lines) == 4 and lines[3].startswith('| slip 10 % | ')
