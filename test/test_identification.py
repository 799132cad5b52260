"""Identification of the robot's model (core/identification.py, nodes/identify_node.py,
tools/identify.py): known parameters recovered on the ODE plant, the drive's bounds, the
refusals, the written file, one run through the graph and the fit of a recorded run."""

import dataclasses
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from conftest import CONFIG, InProcessGraph
from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.disturbances import (Disturbance, DisturbanceConfig, PulseConfig,
                                            SinusoidConfig)
from wmr_dualloop.core.errors import ConfigError, IdentificationError
from wmr_dualloop.core.identification import (Excitation, IdentifyConfig, drive_headless,
                                              fit_geometry, fit_model, tuned_parameters)
from wmr_dualloop.core.node_settings import ForceNodeConfig
from wmr_dualloop.core.odometry import OdometryConfig, OdometrySensor
from wmr_dualloop.core.plant import FrictionConfig, ModelConfig, Plant, PlantConfig

ROOT = os.path.join(os.path.dirname(__file__), '..')
PAPER = ModelConfig()
QUIET = DisturbanceConfig(sinusoid=SinusoidConfig(enabled=False),
                          pulse=PulseConfig(enabled=False))
FRICTION = FrictionConfig(coulomb=(0.3, 0.3), viscous=(0.05, 0.05))
NOISE = OdometryConfig(pose_std=(0.002, 0.002, 0.002), twist_std=(0.01, 0.02), seed=3)
# A robot of the service-base class the paper's file knows nothing of: 20x the mass.
HEAVY = ModelConfig(mass=79.0, inertia=6.0, wheel_radius=0.08, half_track=0.25)


# What a user measured of the paper's robot, 10 % and 12.5 % off.
MISMEASURED = dataclasses.replace(PAPER, wheel_radius=0.09, half_track=0.45)


def _drive(true=PAPER, nominal=None, friction=FRICTION, lag=0.02, odometry=OdometryConfig(),
           config=IdentifyConfig(), torque_limit=20.0, joint_states=False):
    """The drive on the ODE plant from rest at the origin; the excitation, the plant's
    states at each odometry."""
    plant = Plant(PlantConfig(model=true, friction=friction, torque_lag=lag),
                  Disturbance(QUIET, true.mass, true.inertia))
    plant.reset(np.zeros(5))
    states = []

    class Recorded(OdometrySensor):
        def step(self, t, odometry):
            states.append(plant.state.copy())
            return super().step(t, odometry)
    nominal = nominal or dataclasses.replace(PAPER, wheel_radius=true.wheel_radius,
                                             half_track=true.half_track)
    excitation = Excitation(config, nominal, torque_limit)
    drive_headless(excitation, plant, Recorded(odometry, 0.01), 0.01, joint_states)
    return excitation, np.array(states)


def _fit(excitation, true, config=IdentifyConfig()):
    return fit_model(*excitation.samples(), true, config, noise=excitation.noise)


def _errors(found, true):
    errors = abs(found.mass / true.mass - 1.0), abs(found.inertia / true.inertia - 1.0)
    print(f'm {found.mass:.4g} J {found.inertia:.4g}: off by {errors[0]:.2%}, {errors[1]:.2%}')
    return errors


@pytest.fixture(scope='module')
def paper_drive():
    return _drive()


def test_the_ode_plant_s_mass_and_inertia_within_2_percent(paper_drive):
    excitation, _ = paper_drive
    found = _fit(excitation, PAPER)
    mass, inertia = _errors(found, PAPER)
    assert mass < 0.02 and inertia < 0.02
    # The intervals hold the truth, and so do the friction and the lag.
    assert found.mass_interval[0] < PAPER.mass < found.mass_interval[1] or mass < 0.005
    assert found.coulomb_torques == pytest.approx((0.3, 0.3), rel=0.05)
    assert found.torque_lag == pytest.approx(0.02, abs=0.003)
    assert found.linear.r2 > 0.99 and found.angular.r2 > 0.99


def test_a_robot_20_times_heavier_than_the_file_says_within_2_percent():
    friction = FrictionConfig(coulomb=(0.5, 0.5), viscous=(0.02, 0.02))
    excitation, _ = _drive(true=HEAVY, friction=friction, lag=0.0, torque_limit=6.0)
    assert max(_errors(_fit(excitation, HEAVY), HEAVY)) < 0.02


@pytest.mark.parametrize('true', [PAPER, HEAVY], ids=['paper', 'heavy'])
def test_with_the_plant_s_odometry_noise_within_10_percent(true):
    excitation, _ = _drive(true=true, odometry=NOISE,
                           torque_limit=20.0 if true is PAPER else 6.0)
    found = _fit(excitation, true)
    assert max(_errors(found, true)) < 0.10
    assert excitation.noise == pytest.approx(NOISE.twist_std, rel=0.2)


def _geometry_and_model(excitation, model, true):
    """r and R from the drive's joint_states, then m and J with them: both checked against
    ``true``, the figures printed."""
    times, _, velocities = excitation.samples()
    geometry = fit_geometry(times, velocities, *excitation.wheel_samples(), IdentifyConfig())
    print(geometry.lines()[0])
    for value, interval, exact in ((geometry.wheel_radius, geometry.wheel_radius_interval,
                                    true.wheel_radius),
                                   (geometry.half_track, geometry.half_track_interval,
                                    true.half_track)):
        assert value == pytest.approx(exact, rel=0.005)
        # The interval holds the estimate (to rounding) and is narrow.
        assert interval[0] - 1e-9 <= value <= interval[1] + 1e-9
        assert interval[1] - interval[0] < 0.01 * value
    fitted = dataclasses.replace(model, wheel_radius=geometry.wheel_radius,
                                 half_track=geometry.half_track)
    found = fit_model(*excitation.samples(), fitted, IdentifyConfig(), noise=excitation.noise)
    assert max(_errors(found, true)) < 0.02
    return geometry


@pytest.mark.parametrize('odometry', [OdometryConfig(), NOISE], ids=['exact', 'noise'])
def test_wheel_radius_and_half_track_from_joint_states(odometry):
    """The file's r and R 10-12 % off: joint_states with odometry give the plant's (plant_sim
    publishes the wheel speeds of the odometry's twist), and m and J with them."""
    excitation, _ = _drive(nominal=MISMEASURED, odometry=odometry, joint_states=True)
    _geometry_and_model(excitation, MISMEASURED, PAPER)
    # With the file's r and R the same drive gives m and J off by as much.
    found = _fit(excitation, MISMEASURED)
    assert abs(found.mass / PAPER.mass - 1.0) > 0.05


def test_joint_states_that_do_not_follow_the_odometry_are_refused():
    excitation, _ = _drive(joint_states=True)
    times, _, velocities = excitation.samples()
    wheel_times, speeds = excitation.wheel_samples()
    # The wheels swapped: omega comes out of the difference with the wrong sign.
    with pytest.raises(IdentificationError, match='omega on'):
        fit_geometry(times, velocities, wheel_times, speeds[:, ::-1], IdentifyConfig())
    with pytest.raises(IdentificationError, match='joint_states'):
        fit_geometry(times, velocities, wheel_times[:5], speeds[:5], IdentifyConfig())


def test_the_drive_keeps_to_its_bounds_and_ends_at_rest():
    config = IdentifyConfig(torque_max=2.0, radius=0.5, v_max=0.3, omega_max=1.0)
    excitation, states = _drive(config=config)
    _, torques, velocities = excitation.samples(('listen', 'excite', 'brake'))
    assert np.max(np.abs(torques)) <= 2.0 + 1e-12
    # Speeds: the bound plus what one period of full torque adds before the pull-back.
    assert np.max(np.abs(states[:, 3])) < 0.3 * 1.25
    assert np.max(np.abs(states[:, 4])) < 1.0 * 1.25
    assert np.max(np.hypot(states[:, 0], states[:, 1])) <= 0.5
    # It grew from small: the first 0.2 s of excitation torques are 5 % of the bound.
    _, excited, _ = excitation.samples(('excite',))
    assert np.max(np.abs(excited[:20])) < 0.05 * 2.0
    assert excitation.done and excitation.reason == 'end'
    assert np.all(np.abs(states[-1, 3:]) < 0.02) and excitation.step(99.0, states[-1]) == (0, 0)


def test_a_drive_that_meets_its_radius_brakes():
    excitation, states = _drive(config=IdentifyConfig(radius=0.01))
    assert excitation.reason == 'radius' and excitation.done
    assert np.all(np.abs(states[-1, 3:]) < 0.02)


def test_refused_too_little_excitation(paper_drive):
    excitation, _ = paper_drive
    times, torques, velocities = excitation.samples()
    with pytest.raises(IdentificationError, match='too little excitation'):
        fit_model(times[:200], torques[:200], velocities[:200], PAPER, IdentifyConfig())
    quiet = 1e-3 * velocities + 1e-3 * np.random.default_rng(0).normal(size=velocities.shape)
    with pytest.raises(IdentificationError, match='too little excitation'):
        fit_model(times, torques, quiet, PAPER, IdentifyConfig(), noise=(1e-3, 1e-3))


def test_refused_a_residual_too_large(paper_drive):
    excitation, _ = paper_drive
    times, torques, velocities = excitation.samples()
    shuffled = np.random.default_rng(1).permutation(torques)
    with pytest.raises(IdentificationError, match='residual too large'):
        fit_model(times, shuffled, velocities, PAPER, IdentifyConfig())


def test_refused_estimates_that_are_not_physical(paper_drive):
    excitation, _ = paper_drive
    times, torques, velocities = excitation.samples()
    with pytest.raises(IdentificationError, match='not physical'):
        fit_model(times, -torques, velocities, PAPER, IdentifyConfig(min_r2=0.0))
    tiny = dataclasses.replace(PAPER, wheel_radius=1e-5)
    with pytest.raises(IdentificationError, match='not physical: mass'):
        fit_model(times, torques, velocities, tiny, IdentifyConfig())


def test_a_bad_identify_parameter_names_itself():
    with pytest.raises(ConfigError, match='band'):
        IdentifyConfig(band=(2.0, 1.0))
    with pytest.raises(ConfigError, match='radius'):
        load_experiment_config(None, {'identify': {'identify.radius': -1.0}})


def test_the_tuned_file_carries_the_model_and_what_the_torque_limit_gives(
        tmp_path, paper_drive):
    from wmr_dualloop.tools.identify import write_identified
    excitation, _ = paper_drive
    found = _fit(excitation, PAPER)
    base = load_experiment_config(CONFIG)
    changes = tuned_parameters(found, base.force, IdentifyConfig())
    out = tmp_path / 'identified.yaml'
    write_identified(CONFIG, out, changes, found.lines())
    config = load_experiment_config(str(out))
    assert config.model.mass == pytest.approx(found.mass, rel=1e-3)
    assert config.model.inertia == pytest.approx(found.inertia, rel=1e-3)
    assert config.force.eso.initial_disturbance == (0.0, 0.0)
    # Half of the channel torque, less the Coulomb and viscous friction at v_max, unless
    # the file's is lower.
    b, d, c = found.linear.parameters
    assert config.force.limits.acceleration == base.force.limits.acceleration   # below
    assert tuned_parameters(found, dataclasses.replace(base.force, torque_limit=2.0),
                            IdentifyConfig())['force_controller']['limits.acceleration'] \
        == pytest.approx(0.5 * b * 4.0 - c - d * 0.8, abs=1e-3)
    assert config.scenario == base.scenario and config.motion == base.motion
    assert out.read_text().startswith('# wmr-identify')


def test_effort_joints_follow_joints_by_default():
    settings = ForceNodeConfig(joints=('right_wheel', 'left_wheel'))
    assert settings.effort_joints == ('right_wheel', 'left_wheel')
    assert ForceNodeConfig(joints=('a', 'b'), effort_joints=('b', 'a')).effort_joints == \
        ('b', 'a')
    with pytest.raises(ConfigError, match='effort_joints'):
        ForceNodeConfig(joints=('a', 'b'), effort_joints=('a', 'c'))


def _tool(*args, env=None):
    return subprocess.run([sys.executable, '-m', 'wmr_dualloop.tools.identify', *args],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)


def test_dry_run_prints_the_bounds_and_does_not_drive():
    done = _tool('--params-file', CONFIG, '--dry-run', '--duration', '12')
    assert done.returncode == 0, done.stderr
    assert '|tau| <= 20 N m' in done.stdout and '12 s of excitation' in done.stdout
    bad = _tool('--params-file', CONFIG, '--out', 'x.yaml', '--duration', '1')
    assert bad.returncode == 2 and 'identify.duration' in bad.stderr


def _ode_robot_file(tmp_path):
    """paper.yaml with the plant a friction-and-lag robot, without the paper's disturbance."""
    with open(CONFIG, encoding='utf-8') as stream:
        document = yaml.safe_load(stream)
    plant = document['/**/plant_sim']['ros__parameters']
    plant['disturbance']['sinusoid']['enabled'] = False
    plant['disturbance']['pulse']['enabled'] = False
    plant['plant'].update(torque_lag=0.02,
                          friction={'coulomb': [0.3, 0.3], 'viscous': [0.05, 0.05]})
    plant.update(start='pose', initial_pose=[1.0, -2.0, 0.5])
    path = tmp_path / 'ode_robot.yaml'
    path.write_text(yaml.safe_dump(document))
    return str(path)


def drive_through_graph(path, values, timeout):
    """The identify node (parameters ``values``) driving plant_sim of the file ``path`` in
    lockstep, publishing joint_states, until the drive ends; ``(reason, excitation)``."""
    from rclpy.parameter import Parameter

    from wmr_dualloop.nodes.identify_node import IdentifyNode
    graph = InProcessGraph(path, nodes=('plant_sim',), extra={'plant_sim': {
        'wait_for_subscribers': 2, 'publish_joint_states': True}})
    try:
        # On the plant's /clock: the node judges odometry stamps against its own clock.
        node = IdentifyNode(context=graph.context, parameter_overrides=[
            Parameter('use_sim_time', value=True), *(
                Parameter(k, value=list(v) if isinstance(v, tuple) else v)
                for k, v in values.items())])
        graph.executor.add_node(node)
        assert graph.spin_until(lambda: node.ended is not None, timeout=timeout)
        graph.executor.remove_node(node)
        node.destroy_node()
        return node.ended, node.excitation
    finally:
        graph.close()


@pytest.mark.ros
@pytest.mark.slow
def test_through_the_graph_against_plant_sim(tmp_path, monkeypatch):
    """The identify node drives plant_sim in lockstep through odom and wheel_torques."""
    from wmr_dualloop.tools.identify import configs, file_parameters
    path = _ode_robot_file(tmp_path)
    # The node's file has the mismeasured geometry; plant_sim's robot is the paper's.
    values = file_parameters(path, {'identify.duration': 20.0, 'model.wheel_radius':
                                    MISMEASURED.wheel_radius, 'model.half_track':
                                    MISMEASURED.half_track})
    ended, excitation = drive_through_graph(path, values, 240)
    assert ended == 'end'
    own, _, model = configs(values)
    assert len(excitation.wheel_samples()[0]) > 1000
    _geometry_and_model(excitation, model, PAPER)
    # It started where the robot stood, not at the origin.
    assert excitation._start[1:] == pytest.approx((1.0, -2.0))


def test_offline_from_a_recorded_tracking_run(tmp_path):
    """A normal tracking run (the paper's rose without its disturbance, on the friction-and-
    lag robot, 40 s) fitted from its recording: the controller's own torques excite enough."""
    pytest.importorskip('rclpy')
    from recording_support import trace_messages, write_recording

    from wmr_dualloop.core.simulation import run_experiment
    path = _ode_robot_file(tmp_path)
    config = load_experiment_config(path, {'plant_sim': {'start': 'reference'}})
    run = tmp_path / 'run.mcap'
    trace = run_experiment(config, 40.0)
    messages = trace_messages(trace)
    write_recording(run, messages)
    out = tmp_path / 'identified.yaml'
    done = _tool('--from', str(run), '--params-file', path, '--out', str(out))
    assert done.returncode == 0, done.stderr
    assert 'mass     m = ' in done.stdout and 'R^2' in done.stdout
    assert 'the file\'s (no joint_states)' in done.stdout
    found = load_experiment_config(str(out)).model
    assert max(_errors(found, PAPER)) < 0.02
    # The same run with the robot's joint_states, fitted with a mismeasured geometry.
    with_joints = tmp_path / 'joints.mcap'
    write_recording(with_joints, messages + _joint_states(trace))
    wrong = tmp_path / 'mismeasured.yaml'
    document = yaml.safe_load(open(path, encoding='utf-8'))
    document['/**']['ros__parameters']['model'].update(
        wheel_radius=MISMEASURED.wheel_radius, half_track=MISMEASURED.half_track)
    wrong.write_text(yaml.safe_dump(document))
    done = _tool('--from', str(with_joints), '--params-file', str(wrong), '--out', str(out))
    assert done.returncode == 0, done.stderr
    assert 'from joint_states with odometry' in done.stdout
    found = load_experiment_config(str(out)).model
    assert found.wheel_radius == pytest.approx(PAPER.wheel_radius, rel=0.005)
    assert found.half_track == pytest.approx(PAPER.half_track, rel=0.005)
    assert max(_errors(found, PAPER)) < 0.02


def _joint_states(trace):
    """The wheel speeds of the trace's twists at its stamps, as plant_sim publishes them."""
    from sensor_msgs.msg import JointState

    from recording_support import stamp
    period = float(trace.time[1] - trace.time[0])
    out = []
    for j, (v, omega) in enumerate(trace.state[:, 3:]):
        msg = JointState()
        msg.header.stamp = stamp(j, period)
        msg.name = ['left_wheel_joint', 'right_wheel_joint']
        msg.velocity = PAPER.wheel_speeds(v, omega).tolist()
        out.append(('joint_states', msg))
    return out


def test_the_paper_s_disturbed_run_is_refused():
    """Its disturbance (8 sin + 10 cos N m on both channels) is a force the model does not
    have: the fit explains almost none of the acceleration, and says so."""
    from wmr_dualloop.core.simulation import run_experiment
    config = load_experiment_config(CONFIG)
    trace = run_experiment(config, 30.0)
    with pytest.raises(IdentificationError, match='residual too large'):
        fit_model(trace.time, trace.torques, trace.state[:, 3:], config.model,
                  IdentifyConfig())


def test_a_torque_limit_that_cannot_beat_the_friction_is_refused(paper_drive):
    excitation, _ = paper_drive
    force = dataclasses.replace(load_experiment_config(CONFIG).force, torque_limit=0.2)
    with pytest.raises(IdentificationError, match='does not overcome'):
        tuned_parameters(_fit(excitation, PAPER), force, IdentifyConfig())


def _plant_process(path, env, mode):
    command = [sys.executable, '-m', 'wmr_dualloop.nodes.plant_sim_node', '--ros-args',
               '--params-file', path, '-p', f'mode:={mode}', '-p', 'wait_for_subscribers:=1',
               '-p', 'wait_for_drivers:=1']
    return subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, process_group=0)


def _identify_process(path, out, env, duration):
    return subprocess.Popen([sys.executable, '-m', 'wmr_dualloop.tools.identify',
                             '--params-file', path, '--out', str(out), '--duration',
                             str(duration), '--ros-args', '-p', 'use_sim_time:=true'],
                            env=env, cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for_driving(process, seconds):
    """Let ``process`` drive for ``seconds`` after its first odometry (its log says when)."""
    import select
    deadline = time.monotonic() + 60.0
    seen = ''
    while time.monotonic() < deadline and 'first odom' not in seen:
        ready, _, _ = select.select([process.stderr], [], [], 0.5)
        if ready:
            seen += process.stderr.readline()
    assert 'first odom' in seen, seen
    time.sleep(seconds)


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('how', ['end', 'ctrl-c', 'robot dies'])
def test_the_tool_s_exit_status_says_what_ended_the_drive(tmp_path, ros_env, how):
    path = _ode_robot_file(tmp_path)
    out = tmp_path / 'identified.yaml'
    plant = _plant_process(path, ros_env, 'lockstep' if how == 'end' else 'realtime')
    tool = _identify_process(path, out, ros_env, 6.0 if how == 'end' else 60.0)
    try:
        if how != 'end':
            _wait_for_driving(tool, 3.0)
            if how == 'ctrl-c':
                tool.send_signal(signal.SIGINT)
            else:
                os.killpg(plant.pid, signal.SIGKILL)
        stdout, stderr = tool.communicate(timeout=120)
    finally:
        for process in (plant, tool):
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL) if process is plant else process.kill()
                process.wait()
    expected = {'end': 0, 'ctrl-c': 130, 'robot dies': 5}[how]
    assert tool.returncode == expected, stdout + stderr
    if how == 'end':
        assert max(_errors(load_experiment_config(str(out)).model, PAPER)) < 0.05
        assert 'mass     m = ' in stdout
    else:
        assert not out.exists()
        assert ('braking to rest' if how == 'ctrl-c' else 'no odom for') in stderr
