"""The MuJoCo plant: its interface and conventions, the shipped robots, bad input."""

import math
import os

import numpy as np
import pytest

from wmr_dualloop.core.config import load_experiment_config, replaced
from wmr_dualloop.core.disturbances import BiasConfig, Disturbance, DisturbanceConfig
from wmr_dualloop.core.errors import ConfigError, SimulationError
from wmr_dualloop.core.metrics import compute_metrics
from wmr_dualloop.core.plant import PlantConfig, SlopeConfig
from wmr_dualloop.core.robot_model import INSTALL_HINT, MujocoConfig

pytest.importorskip('mujoco', reason=f'MuJoCo is not installed: {INSTALL_HINT}')

ROBOTS = os.path.join(os.path.dirname(__file__), '..', 'config', 'robots')
SERVICE = os.path.join(ROBOTS, 'service_base.xml')
PAPER = os.path.join(ROBOTS, 'paper_robot.xml')


def quiet(**bias):
    """Disturbances off (a constant bias [N, N m] if given)."""
    off = DisturbanceConfig(sinusoid=DisturbanceConfig().sinusoid.__class__(enabled=False),
                            pulse=DisturbanceConfig().pulse.__class__(enabled=False))
    if bias:
        off = DisturbanceConfig(sinusoid=off.sinusoid, pulse=off.pulse,
                                bias=BiasConfig(enabled=True, force=bias['force']))
    return off


def make(path=SERVICE, disturbance=None, **plant):
    from wmr_dualloop.core.mujoco_plant import MujocoPlant
    from wmr_dualloop.core.robot_model import load_robot
    config = PlantConfig(engine='mujoco', mujoco=MujocoConfig(model=path), **plant)
    robot = load_robot(config.mujoco)
    return MujocoPlant(config, Disturbance(disturbance or quiet(), robot.rolling_mass,
                                           robot.yaw_inertia), robot)


def test_reset_puts_the_robot_at_the_pose_and_velocity_asked():
    plant = make()
    plant.reset([1.0, -2.0, 3.0, 0.3, 0.2], time=5.0)
    assert plant.time == 5.0
    np.testing.assert_allclose(plant.state, [1.0, -2.0, 3.0, 0.3, 0.2], atol=1e-9)
    np.testing.assert_allclose(plant.odometry(), plant.state)
    angles, speeds = plant.wheel_states()
    r, R = plant.model.wheel_radius, plant.model.half_track
    np.testing.assert_allclose(speeds, [(0.3 + R * 0.2) / r, (0.3 - R * 0.2) / r])


def test_the_papers_sign_conventions_hold():
    # tau_l + tau_r > 0 drives forward, tau_l - tau_r > 0 turns toward +omega, and the yaw
    # stays unwrapped through a full turn.
    plant = make()
    plant.reset([0.0, 0.0, 0.0, 0.0, 0.0])
    for _ in range(50):
        plant.step([2.0, 2.0], 0.01)
    assert plant.state[3] > 0.05 and abs(plant.state[4]) < 1e-3
    plant.reset([0.0, 0.0, 0.0, 0.0, 0.0])
    for _ in range(50):
        plant.step([2.0, -2.0], 0.01)
    assert plant.state[4] > 0.2 and abs(plant.state[3]) < 1e-2
    angles, speeds = plant.wheel_states()
    assert speeds[0] > 0 > speeds[1] and angles[0] > 0 > angles[1]
    while plant.time < 20.0 and plant.state[2] < 2.5 * math.pi:
        plant.step([2.0, -2.0], 0.01)
    assert plant.state[2] > 2.5 * math.pi


def test_the_model_follows_the_odes_prediction_for_a_short_push():
    # Under a torque sum from rest, v' = (tau_l + tau_r) / (m r) with the rolling mass (wheel
    # spin inertia included) and lumped_disturbance against the true model is about zero.
    plant = make()
    plant.reset([0.0, 0.0, 0.0, 0.0, 0.0])
    for _ in range(20):
        plant.step([3.0, 3.0], 0.01)
    expected = 6.0 / (plant.model.mass * plant.model.wheel_radius)
    lumped = plant.lumped_disturbance(plant.model)
    assert abs(lumped[0]) < 0.05 * expected and abs(lumped[1]) < 0.05
    assert plant.state[3] == pytest.approx(expected * 0.2, rel=0.05)


def test_the_disturbance_is_a_wrench_on_the_base():
    # A bias generalised force tau_d accelerates by d = -tau_d / [m, J]: the lumped
    # disturbance at zero torque, relative to the true model, is that d (to the contacts'
    # losses: the tyres' scrub resists a yaw, about 1 N m on the paper robot's thin tyres).
    pushed = make(disturbance=quiet(force=(20.0, 0.0)))
    pushed.reset([0.0, 0.0, 0.5, 0.0, 0.0])
    turned = make(PAPER, disturbance=quiet(force=(0.0, 20.0)))
    turned.reset([0.0, 0.0, 0.5, 0.0, 0.0])
    for _ in range(30):
        pushed.step([0.0, 0.0], 0.01)
        turned.step([0.0, 0.0], 0.01)
    assert pushed.lumped_disturbance(pushed.model)[0] == pytest.approx(
        -20.0 / pushed.model.mass, rel=0.05)
    assert turned.lumped_disturbance(turned.model)[1] == pytest.approx(
        -20.0 / turned.model.inertia, rel=0.1)
    heading = pushed.state[2]
    assert pushed.state[3] < 0.0 and turned.state[4] < 0.0 and heading == pytest.approx(
        0.5, abs=1e-3)
    # The service base's 4 cm tyres scrub: against 2 N m it turns at about half the rate the
    # ODE model gives.
    held = make(disturbance=quiet(force=(0.0, 2.0)))
    held.reset(np.zeros(5))
    for _ in range(30):
        held.step([0.0, 0.0], 0.01)
    assert 0.0 < -held.state[4] < 0.6 * 0.3 * 2.0 / held.model.inertia


def test_the_drive_lag_delays_the_motor_torques():
    plant = make(torque_lag=0.05)
    plant.reset(np.zeros(5))
    plant.step([4.0, 4.0], 0.01)
    np.testing.assert_allclose(plant.motor_torques, 4.0 * (1.0 - math.exp(-0.2)))
    np.testing.assert_array_equal(plant.command, [4.0, 4.0])
    lagged_speed = plant.state[3]
    direct = make()
    direct.reset(np.zeros(5))
    direct.step([4.0, 4.0], 0.01)
    assert lagged_speed < 0.7 * direct.state[3]


def test_a_non_finite_state_stops_the_run_naming_step_and_state():
    plant = make()
    plant.reset(np.zeros(5))
    plant.step([1.0, 1.0], 0.01)
    plant._data.qvel[0] = math.nan   # what a diverging simulation leaves
    with pytest.raises(SimulationError, match=r'service_base.xml: MuJoCo state not finite at '
                                              r'step 2 \(t = 0.010 s.*qpos=\[') as error:
        plant.step([1.0, 1.0], 0.01)
    assert '\n' not in str(error.value)


def _write(tmp_path, text, name='robot.xml'):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _edited(tmp_path, old, new, source=SERVICE):
    with open(source, encoding='utf-8') as stream:
        text = stream.read()
    assert old in text
    return _write(tmp_path, text.replace(old, new))


@pytest.mark.parametrize('old, new, fault', [
    ('<mujoco model', '<mujoco model=', 'MJCF does not load'),
    ('name="left_wheel_joint"', 'name="wheel_a"', "no joint 'left_wheel_joint'"),
    ('name="base_link"', 'name="chassis_body"', "no body 'base_link'"),
    ('<geom name="floor" type="plane"', '<geom name="floor" contype="0" conaffinity="0" '
     'type="plane"', 'no floor contact'),
    ('<body name="left_wheel" pos="0 -0.25 0">', '<body name="left_wheel" pos="0 0.25 0.001">',
     'first must be the one whose torque turns toward \\+omega'),
])
def test_bad_mjcf_is_refused_in_one_line_naming_file_and_fault(tmp_path, old, new, fault):
    from wmr_dualloop.core.robot_model import load_robot
    path = _edited(tmp_path, old, new)
    with pytest.raises(ConfigError, match=fault) as error:
        load_robot(MujocoConfig(model=path))
    assert str(error.value).startswith(path) and '\n' not in str(error.value)


def test_a_missing_file_and_unsupported_conditions_are_refused():
    from wmr_dualloop.core.robot_model import load_robot
    with pytest.raises(ConfigError, match='nowhere.xml: no such MJCF file'):
        load_robot(MujocoConfig(model='nowhere.xml'))
    with pytest.raises(ConfigError, match='slope: not modelled by engine: mujoco'):
        PlantConfig(engine='mujoco', mujoco=MujocoConfig(model=SERVICE),
                    slope=SlopeConfig(force=3.0))
    with pytest.raises(ConfigError, match='mujoco.model=.*required'):
        PlantConfig(engine='mujoco')


def test_options_change_the_world_the_file_describes():
    from wmr_dualloop.core.robot_model import load_robot
    plain = load_robot(MujocoConfig(model=SERVICE))
    loaded = load_robot(MujocoConfig(model=SERVICE, payload_mass=20.0,
                                     payload_position=(0.2, 0.0, 0.3), floor_friction=0.3,
                                     caster_friction=0.05, timestep=0.002))
    assert loaded.body_mass == pytest.approx(plain.body_mass + 20.0)
    assert loaded.yaw_inertia > plain.yaw_inertia + 20.0 * 0.2 ** 2 * 0.99
    assert loaded.centre_of_mass[0] > plain.centre_of_mass[0] + 0.03
    assert loaded.model.opt.timestep == 0.002
    _, casters = loaded.contact_geoms()
    assert [loaded.model.geom_friction[g, 0] for g in casters] == [0.05, 0.05]
    assert loaded.model.geom_friction[0, 0] == 0.3
    # The contacts take them (MuJoCo would take the larger of two geoms' frictions).
    import mujoco
    data = mujoco.MjData(loaded.model)
    for _ in range(20):
        mujoco.mj_step(loaded.model, data)
    frictions = {loaded.model.geom(c.geom2).name: c.friction[0] for c in data.contact}
    assert frictions == {'left_tyre': 0.3, 'right_tyre': 0.3, 'front_caster_ball': 0.05,
                         'rear_caster_ball': 0.05}


@pytest.mark.parametrize('name', ['paper_robot', 'service_base'])
def test_the_shipped_params_files_model_is_what_describe_computes(name):
    from wmr_dualloop.core.robot_model import describe
    config = load_experiment_config(os.path.join(ROBOTS, f'{name}.yaml'))
    plant = config.scenario.plant
    assert plant.engine == 'mujoco'
    assert plant.mujoco.model == os.path.normpath(os.path.join(ROBOTS, f'{name}.xml'))
    figures = describe(plant.mujoco)
    for field in ('mass', 'inertia', 'wheel_radius', 'half_track'):
        assert getattr(config.model, field) == pytest.approx(figures[field], rel=1e-9)
    assert figures['limit'] in ('slip', 'tip') and figures['limit_torque'] > 1.0


def test_the_papers_robot_has_the_papers_figures():
    from wmr_dualloop.core.robot_model import describe
    figures = describe(MujocoConfig(model=PAPER))
    assert [round(figures[k], 9) for k in ('mass', 'inertia', 'wheel_radius', 'half_track')] \
        == [4.0, 2.5, 0.1, 0.4]


def test_the_mjcf_path_is_relative_to_the_params_file(tmp_path, monkeypatch):
    from wmr_dualloop.nodes.arguments import command_line_overrides
    monkeypatch.chdir(tmp_path)
    params = os.path.join(ROBOTS, 'service_base.yaml')
    expected = os.path.normpath(SERVICE)
    assert load_experiment_config(params).scenario.plant.mujoco.model == expected
    overrides = command_line_overrides(['x', '--ros-args', '--params-file', params],
                                       'plant_sim')
    assert {p.name: p.value for p in overrides}['plant.mujoco.model'] == expected
    # A -p value is the user's own, taken as given.
    overrides = command_line_overrides(['x', '--ros-args', '--params-file', params, '-p',
                                        'plant.mujoco.model:=/elsewhere/r.xml'], 'plant_sim')
    assert {p.name: p.value for p in overrides}['plant.mujoco.model'] == '/elsewhere/r.xml'


@pytest.mark.slow
def test_the_service_base_tracks_the_rose_from_its_start_pose():
    from wmr_dualloop.core.simulation import run_experiment
    config = load_experiment_config(os.path.join(ROBOTS, 'service_base.yaml'))
    trace = run_experiment(config, 16.0)
    metrics = compute_metrics(trace, window=(10.0, 16.0))
    assert metrics['convergence_time_s'] <= 3.0
    assert metrics['rms_position_error_m'] <= 0.005
    assert metrics['max_abs_torque_nm'] <= 6.0 + 1e-9
    assert np.isfinite(trace.state).all()


def test_a_velocity_robot_on_mujoco_is_refused():
    from wmr_dualloop.core.simulation import scenario_plant
    config = load_experiment_config(os.path.join(ROBOTS, 'service_base.yaml'))
    with pytest.raises(ConfigError, match='velocity'):
        scenario_plant(replaced(config, 'scenario', robot='velocity').scenario)


def test_wmr_robot_describe_prints_the_params_files_model():
    import json
    import subprocess
    import sys
    config = load_experiment_config(os.path.join(ROBOTS, 'service_base.yaml'))
    done = subprocess.run([sys.executable, '-m', 'wmr_dualloop.tools.robot', 'describe',
                           SERVICE, '--json'], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    for field in ('mass', 'inertia', 'wheel_radius', 'half_track'):
        assert figures[field] == pytest.approx(getattr(config.model, field), rel=1e-9)
    assert len(figures['centre_of_mass']) == 3 and figures['limit'] in ('slip', 'tip')
    refused = subprocess.run([sys.executable, '-m', 'wmr_dualloop.tools.robot', 'describe',
                              'nowhere.xml'], capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2
    assert refused.stderr.strip() == 'wmr-robot: nowhere.xml: no such MJCF file'


@pytest.mark.ros
@pytest.mark.slow
def test_the_lockstep_graph_on_a_mujoco_robot_equals_the_headless_run(graph_factory):
    # plant_sim with plant.engine: mujoco (the MJCF found relative to the params file) in
    # the in-process lockstep graph: the same run as headless, and joint_states are the
    # wheel joints' own.
    from wmr_dualloop.core.simulation import run_experiment
    params = os.path.join(ROBOTS, 'service_base.yaml')
    duration = 2.0
    graph = graph_factory(params, extra={'plant_sim': {'duration': duration,
                                                       'publish_joint_states': True}})
    plant = graph.nodes['plant_sim']
    assert type(plant.plant).__name__ == 'MujocoPlant'
    assert graph.run(duration, timeout=240.0)
    trace = graph.observer.builder().trace(complete=True)
    headless = run_experiment(load_experiment_config(params), duration)
    assert trace.time.size == headless.time.size
    np.testing.assert_allclose(trace.state, headless.state, atol=1e-9)
    np.testing.assert_allclose(trace.torques, headless.torques, atol=1e-9)
    np.testing.assert_allclose(trace.disturbance, headless.disturbance, atol=1e-9)
    angles, speeds = plant.plant.wheel_states()
    assert list(plant._joints.position) == angles.tolist() and speeds[0] != 0.0


@pytest.mark.ros
@pytest.mark.slow
def test_plant_sim_refuses_a_bad_mjcf_at_start_up_in_one_line(tmp_path, ros_env):
    # The MJCF named relative to the second parameter file: resolved against its folder, then
    # refused (it does not exist there) with one line naming the file and the fault.
    import subprocess
    import sys
    override = tmp_path / 'robot.yaml'
    override.write_text('/**/plant_sim:\n  ros__parameters:\n'
                        '    plant: {mujoco: {model: missing.xml}}\n')
    result = subprocess.run(
        [sys.executable, '-m', 'wmr_dualloop.nodes.plant_sim_node', '--ros-args',
         '--params-file', os.path.join(ROBOTS, 'service_base.yaml'), '--params-file',
         str(override)], capture_output=True, text=True, timeout=60, env=ros_env)
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if 'configuration error' in line]
    assert lines == [f'[plant_sim] configuration error: {tmp_path / "missing.xml"}: no such '
                     'MJCF file']
