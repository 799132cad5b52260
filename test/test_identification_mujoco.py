"""Identification on the shipped MuJoCo robots (contact, casters, tyre scrub): the rolling
mass within 5 % of ``wmr-robot describe``'s, the yaw inertia with its interval, and the
identified file tracking the rose anchored at the start pose."""

import os
import shutil

import numpy as np
import pytest
import yaml

from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.identification import (Excitation, drive_headless, fit_model,
                                              tuned_parameters)
from wmr_dualloop.core.metrics import compute_metrics
from wmr_dualloop.core.robot_model import INSTALL_HINT

pytest.importorskip('mujoco', reason=f'MuJoCo is not installed: {INSTALL_HINT}')
pytestmark = pytest.mark.slow

ROBOTS = os.path.join(os.path.dirname(__file__), '..', 'config', 'robots')
NOISE = {'pose_std': [0.002, 0.002, 0.002], 'twist_std': [0.01, 0.02], 'seed': 3}


def _start_file(tmp_path, robot, noise=False):
    """The robot's shipped file with the paper's mass and inertia (what a user starts from,
    with the measured geometry and torque limit) and the plant undisturbed for the drive."""
    with open(os.path.join(ROBOTS, f'{robot}.yaml'), encoding='utf-8') as stream:
        document = yaml.safe_load(stream)
    document['/**']['ros__parameters']['model'].update(mass=4.0, inertia=2.5)
    plant = document['/**/plant_sim']['ros__parameters']
    plant['disturbance']['sinusoid']['enabled'] = False
    plant['disturbance']['pulse']['enabled'] = False
    if noise:
        plant['odometry'] = NOISE
    shutil.copy(os.path.join(ROBOTS, f'{robot}.xml'), tmp_path)
    path = tmp_path / f'{robot}.yaml'
    path.write_text(yaml.safe_dump(document))
    return str(path)


def _identify(path, joint_states=False):
    """The drive headless on the file's MuJoCo plant; the fit, and the robot's MuJoCo
    figures (with ``joint_states``: the fit with the wheel geometry fitted from the wheel
    joints' speeds, and that geometry, as a pair)."""
    from wmr_dualloop.core.robot_model import load_robot
    from wmr_dualloop.core.simulation import scenario_odometry, scenario_plant, scenario_start
    from wmr_dualloop.tools.identify import configs, file_parameters
    config = load_experiment_config(path)
    own, settings, model = configs(file_parameters(path))
    plant = scenario_plant(config.scenario)
    plant.reset(scenario_start(config.scenario, None))
    excitation = Excitation(own, model, settings.torque_limit)
    drive_headless(excitation, plant, scenario_odometry(config.scenario, 0.01), 0.01,
                   joint_states)
    assert excitation.reason == 'end' and excitation.farthest < own.radius
    torques = excitation.samples()[1]
    assert np.max(np.abs(torques)) <= settings.torque_limit
    found = _fit(excitation, model, own, joint_states)
    return config, own, found, load_robot(config.scenario.plant.mujoco)


def _fit(excitation, model, own, joint_states):
    from wmr_dualloop.tools.identify import measured_geometry
    wheels = excitation.wheel_samples() if joint_states else None
    model, geometry, _ = measured_geometry(model, excitation.samples(), wheels, own)
    found = fit_model(*excitation.samples(), model, own, noise=excitation.noise)
    return (found, geometry) if joint_states else found


def test_service_base_identified_and_tracking(tmp_path):
    from wmr_dualloop.core.simulation import run_experiment
    from wmr_dualloop.tools.identify import write_identified
    path = _start_file(tmp_path, 'service_base')
    config, own, found, robot = _identify(path)
    print('\n'.join(found.lines()))
    assert found.mass == pytest.approx(robot.rolling_mass, rel=0.05)
    # The yaw channel: the tyres scrub and the casters swivel, so the turning response is the
    # rigid body's with a large yaw friction and an effective inertia above MuJoCo's.
    low, high = found.inertia_interval
    assert low < found.inertia < high and high - low < 0.2 * found.inertia
    assert 0.9 < found.inertia / robot.yaw_inertia < 1.5
    assert found.angular.r2 > own.min_r2 and found.angular.parameters[1] > 1.0
    out = tmp_path / 'identified.yaml'
    write_identified(path, out, tuned_parameters(found, config.force, own), found.lines())
    # Tracking the rose from the start pose, with the paper's disturbance back on.
    tracked = load_experiment_config(str(out), {'plant_sim': {
        'disturbance.sinusoid.enabled': True, 'disturbance.pulse.enabled': True}})
    assert tracked.trajectory.anchor == 'start_pose'
    metrics = compute_metrics(run_experiment(tracked, 20.0), window=(10.0, 20.0))
    assert metrics['convergence_time_s'] <= 3.0
    assert metrics['rms_position_error_m'] <= 0.005


@pytest.mark.parametrize('noise', [False, True], ids=['exact', 'odometry-noise'])
def test_paper_robot_identified(tmp_path, noise):
    _, _, found, robot = _identify(_start_file(tmp_path, 'paper_robot', noise))
    tolerance = 0.10 if noise else 0.05
    assert found.mass == pytest.approx(robot.rolling_mass, rel=tolerance)
    assert found.inertia == pytest.approx(robot.yaw_inertia, rel=tolerance)


@pytest.mark.parametrize('robot, tolerance', [('paper_robot', 0.005), ('service_base', 0.03)])
def test_wheel_geometry_from_joint_states(tmp_path, robot, tolerance):
    """The wheel joints' speeds against the base's twist: the paper robot's crowned tyres
    roll on r and R; the service base's 4 cm treads scrub, which widens its effective half
    track."""
    _, own, (found, geometry), mujoco_robot = _identify(_start_file(tmp_path, robot),
                                                        joint_states=True)
    print(geometry.lines()[0])
    assert geometry.wheel_radius == pytest.approx(mujoco_robot.wheel_radius, rel=0.01)
    assert geometry.half_track == pytest.approx(mujoco_robot.half_track, rel=tolerance)
    assert found.mass == pytest.approx(mujoco_robot.rolling_mass, rel=0.05)


@pytest.mark.ros
def test_service_base_identified_through_the_graph(tmp_path):
    """The identify node beside plant_sim (lockstep, MuJoCo, publishing joint_states) on the
    service base, from the paper's mass and inertia: describe's mass within 5 %, the wheel
    geometry from joint_states, the yaw inertia with its interval."""
    pytest.importorskip('rclpy')
    from test_identification import drive_through_graph
    from wmr_dualloop.tools.identify import configs, file_parameters
    path = _start_file(tmp_path, 'service_base')
    values = file_parameters(path, {'identify.duration': 20.0})
    ended, excitation = drive_through_graph(path, values, 400)
    assert ended == 'end'
    own, _, model = configs(values)
    found, geometry = _fit(excitation, model, own, True)
    print('\n'.join([geometry.lines()[0], *found.lines()]))
    from wmr_dualloop.core.robot_model import MujocoConfig, load_robot
    robot = load_robot(MujocoConfig(model=str(tmp_path / 'service_base.xml')))
    assert geometry.wheel_radius == pytest.approx(robot.wheel_radius, rel=0.01)
    assert geometry.half_track == pytest.approx(robot.half_track, rel=0.03)
    assert found.mass == pytest.approx(robot.rolling_mass, rel=0.05)
    low, high = found.inertia_interval
    assert low < found.inertia < high and 0.9 < found.inertia / robot.yaw_inertia < 1.5
