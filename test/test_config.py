import os

import pytest

from wmr_dualloop.core.config import (NODE_CONFIGS, SHARED_SECTIONS, load_experiment_config,
                                      parameter_specs, read_parameter_file)
from wmr_dualloop.core.errors import ConfigError
from wmr_dualloop.core.node_settings import NODE_SETTINGS

PAPER = os.path.join(os.path.dirname(__file__), '..', 'config', 'paper.yaml')


def write(tmp_path, text):
    path = tmp_path / 'params.yaml'
    path.write_text(text)
    return str(path)


def test_paper_file_holds_the_papers_values():
    config = load_experiment_config(PAPER)
    lmpc = config.motion.lmpc
    assert (config.timing.outer_period, lmpc.prediction_horizon, lmpc.control_horizon) == \
        (0.2, 20, 6)
    assert (lmpc.v_max, lmpc.dv_max, lmpc.domega_max, lmpc.input_weight) == (0.8, 0.2, 0.5, 0.5)
    assert config.motion.trigger.kappa == 2.0
    assert (config.model.mass, config.model.inertia) == (4.0, 2.5)
    assert (config.model.wheel_radius, config.model.half_track) == (0.1, 0.4)
    aismc = config.force.aismc
    assert (aismc.linear.surface_gain, aismc.angular.surface_gain) == (4.0, 6.0)
    assert (aismc.adaptation_rate, aismc.delta) == (0.01, 0.01)
    assert config.scenario.initial_error == (-0.5, 0.5, 0.1)
    pulse = config.scenario.disturbance.pulse
    assert (pulse.amplitude, pulse.mean, pulse.std, pulse.channel) == (10.0, 30.0, 0.1,
                                                                       'angular')


def leaves(config):
    """``{(section, dotted parameter): value}`` of every leaf of a loaded configuration."""
    parts = [('shared', f'{name}.', getattr(config, name)) for name in SHARED_SECTIONS]
    parts += [('lmpc', '', config.motion), ('force_controller', '', config.force),
              ('plant_sim', '', config.scenario), ('link', 'link.', config.link)]
    return {(section, prefix + name): value for section, prefix, part in parts
            for name, value, _ in parameter_specs(part)}


def same(value, written):
    return (list(value) == list(written)) if isinstance(value, (tuple, list)) \
        else value == written


def test_defaults_and_the_paper_file_agree_except_where_the_file_says_otherwise():
    defaults, paper = leaves(load_experiment_config(None)), leaves(load_experiment_config(PAPER))
    assert defaults.keys() == paper.keys()
    written = {(section, name): value for section, values in read_parameter_file(PAPER).items()
               for name, value in values.items()}
    settings = {(node, name) for node, cls in NODE_SETTINGS.items()
                for name, _, _ in parameter_specs(cls)}
    assert set(written) - set(paper) <= settings     # the rest are the nodes' own settings
    for key, value in written.items():
        if key in paper:
            assert same(paper[key], value), key
    differ = {key for key in paper if not same(paper[key], defaults[key])}
    assert differ, 'the paper file changes nothing: the comparison would be empty'
    assert differ <= set(written), sorted(differ - set(written))


@pytest.mark.parametrize('section, body, needle', [
    ('/**/lmpc', 'lmpc: {prediction_horizon: -1}', 'lmpc.prediction_horizon=-1'),
    ('/**/lmpc', 'lmpc: {laguerre_pole: 1.2}', 'lmpc.laguerre_pole=1.2'),
    ('/**/lmpc', 'lmpc: {laguerre_terms: 0}', 'lmpc.laguerre_terms=0'),
    ('/**', 'model: {mass: -4.0}', 'model.mass=-4.0'),
    ('/**/plant_sim', 'plant: {model: {mass: 0}}', 'plant.model.mass=0'),
    ('/**/lmpc', 'lmpc: {horizon: 20}', 'lmpc.horizon'),
    ('/**/force_controller', 'eso.linear.velocity_gain: fast', 'eso.linear.velocity_gain'),
    ('/**/lmpc', 'lmpc: {prediction_horizon: 20.5}', 'expected an integer'),
])
def test_bad_values_fail_at_load_naming_the_parameter(tmp_path, section, body, needle):
    path = write(tmp_path, f'{section}:\n  ros__parameters:\n    {body}\n')
    with pytest.raises(ConfigError) as info:
        load_experiment_config(path)
    assert needle in str(info.value)


def test_out_of_range_message_names_the_range(tmp_path):
    path = write(tmp_path, '/**/lmpc:\n  ros__parameters:\n    lmpc: {laguerre_pole: 1.2}\n')
    with pytest.raises(ConfigError, match=r'allowed \[0, 1\)'):
        load_experiment_config(path)


def test_unknown_section_and_missing_ros_parameters(tmp_path):
    with pytest.raises(ConfigError, match='unknown section'):
        load_experiment_config(write(tmp_path, 'planner:\n  ros__parameters: {a: 1}\n'))
    with pytest.raises(ConfigError, match='ros__parameters'):
        load_experiment_config(write(tmp_path, '/**/lmpc:\n  lmpc: {prediction_horizon: 20}\n'))


def test_dotted_and_nested_keys_are_the_same(tmp_path):
    nested = write(tmp_path, '/**/lmpc:\n  ros__parameters:\n    trigger: {kappa: 3.0}\n')
    assert load_experiment_config(nested).motion.trigger.kappa == 3.0
    dotted = write(tmp_path, '/**/lmpc:\n  ros__parameters:\n    trigger.kappa: 4.0\n')
    assert load_experiment_config(dotted).motion.trigger.kappa == 4.0


def test_every_leaf_has_a_documented_spec():
    for cls in [*NODE_CONFIGS.values(), *SHARED_SECTIONS.values(), *NODE_SETTINGS.values()]:
        specs = list(parameter_specs(cls))
        undocumented = [name for name, _, spec in specs if not spec.doc.strip()]
        assert not undocumented, f'{cls.__name__}: {undocumented}'
        names = [name for name, _, _ in specs]
        assert len(names) == len(set(names)) >= 1


def test_node_settings_in_a_file_are_validated_not_called_unknown(tmp_path):
    good = write(tmp_path, 'force_controller:\n  ros__parameters:\n    plan_wait: 0.005\n'
                           'plant_sim:\n  ros__parameters:\n    stall_timeout: 0.2\n')
    assert load_experiment_config(good).force.torque_limit == 20.0
    bad = write(tmp_path, 'lmpc:\n  ros__parameters:\n    odometry_timeout: -1.0\n')
    with pytest.raises(ConfigError, match=r'odometry_timeout=-1.0: out of range'):
        load_experiment_config(bad)
    with pytest.raises(ConfigError, match='unknown parameter.*plan_wayt'):
        load_experiment_config(write(tmp_path, 'force_controller:\n  ros__parameters:\n'
                                               '    plan_wayt: 0.1\n'))


def test_the_inner_loops_velocity_limits_may_not_be_below_the_lmpcs_bounds():
    faster = {'lmpc': {'lmpc.v_max': 1.0}}
    with pytest.raises(ConfigError, match=r'limits\.v_max=0\.8: below lmpc\.v_max=1; .*'
                                          r'allowed: \[1, 100\]'):
        load_experiment_config(PAPER, faster)
    with pytest.raises(ConfigError, match=r'limits\.omega_max=1: below lmpc\.omega_max=1\.5'):
        load_experiment_config(PAPER, {'lmpc': {'lmpc.omega_max': 1.5}})
    # Raised together, or the inner loop's above the outer loop's: accepted.
    both = load_experiment_config(PAPER, {**faster, 'force_controller': {'limits.v_max': 1.0}})
    assert both.force.limits.v_max == both.motion.lmpc.v_max == 1.0
    slower = load_experiment_config(PAPER, {'lmpc': {'lmpc.v_max': 0.5}})
    assert slower.force.limits.v_max == 0.8
    # A velocity-controlled robot has no inner loop of ours to clamp anything.
    velocity = load_experiment_config(PAPER, {**faster, 'plant_sim': {'robot': 'velocity'}})
    assert velocity.motion.lmpc.v_max == 1.0
