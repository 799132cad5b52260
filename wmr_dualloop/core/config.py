"""The experiment configuration: one frozen dataclass tree, loaded from a ROS parameter file.

A file such as ``config/paper.yaml`` is a plain ROS 2 parameter file, so the same file serves
``ros2 run ... --params-file`` and the headless ``wmr-experiment``::

    /**:                       # shared by every node
      ros__parameters: {model: ..., trajectory: ..., timing: ...}
    /**/lmpc:                  # MotionConfig fields
      ros__parameters: {controller: ..., lmpc: ..., trigger: ...}
    /**/force_controller:      # ForceConfig fields
      ros__parameters: {eso: ..., aismc: ..., limits: ..., torque_limit: ...}
    /**/plant_sim:             # ScenarioConfig fields
      ros__parameters: {plant: ..., disturbance: ..., odometry: ..., initial_error: ...}
    /**/link:                  # RelayConfig: the simulated link (test apparatus)
      ros__parameters: {link: {delay: ..., loss: ...}}
    /**/identify:              # IdentifySection: wmr-identify's drive and fit
      ros__parameters: {identify: {duration: ..., radius: ...}}

Nested mappings and dotted keys (``lmpc.v_max: 0.8``) are both accepted, as in ROS. Every
key must name a field: an unknown key, a wrong type or an out-of-range value raises
:class:`ConfigError` naming the dotted parameter, the value and the allowed range.
"""

import dataclasses
import os
import typing

import yaml

from .disturbances import DisturbanceConfig
from .drive import DriveConfig
from .errors import ConfigError
from .force_controller import ForceConfig
from .identification import IdentifySection
from .link import LinkConfig, RelayConfig
from .motion_controller import MotionConfig, check_period
from .node_settings import NODE_SETTINGS
from .odometry import OdometryConfig, latency_samples
from .plant import ModelConfig, PlantConfig
from .trajectories import TrajectoryConfig
from .validation import Validated, spec
from .velocity_robot import VelocityRobotConfig


@dataclasses.dataclass(frozen=True)
class TimingConfig(Validated):
    """Inner-loop period, the outer period h, and command smoothing.

    ``outer_period`` is the one place h is set: the outer loop steps on it, and the force
    controller needs it to know, in lockstep, at which odometry stamps a new plan must arrive
    before it answers (and the ramp must fit in it).
    """

    inner_period: float = spec('inner-loop (odometry and torque) period [s]', 0.01,
                               lo=1e-4, hi=1.0)
    outer_period: float = spec('outer-loop period h: the sampling time of the LMPC [s]', 0.2,
                               lo=1e-3, hi=10.0)
    command_ramp: float = spec('smoothstep ramp of each new desired velocity in the inner loop, '
                               'known to the LMPC model [s]', 0.1, lo=0.0, hi=10.0)

    def __post_init__(self):
        super().__post_init__()
        if self.command_ramp > self.outer_period:
            raise ConfigError(f'command_ramp={self.command_ramp!r}: out of range, allowed '
                              f'[0, outer_period={self.outer_period!r}]')
        ratio = self.outer_period / self.inner_period
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(f'outer_period={self.outer_period!r}: must be a whole multiple '
                              f'of inner_period={self.inner_period!r}')


@dataclasses.dataclass(frozen=True)
class FramesConfig(Validated):
    """The frame ids of REP-105 that the nodes stamp and check."""

    odom: str = spec('frame of odometry poses, the reference and paths', 'odom', kind=str)
    base_link: str = spec('the robot\'s body frame (twists, commands)', 'base_link', kind=str)


ROBOTS = ('torque', 'velocity')
STARTS = ('reference', 'pose')


@dataclasses.dataclass(frozen=True)
class ScenarioConfig(Validated):
    """The simulated robot, its disturbances, its odometry and where it starts."""

    robot: str = spec('torque: the robot takes wheel torques (the force controller drives '
                      'it); velocity: it takes velocity commands on cmd_vel, as a '
                      'diff_drive_controller robot does', 'torque', choices=ROBOTS)
    plant: PlantConfig = dataclasses.field(default_factory=PlantConfig)
    drive: DriveConfig = dataclasses.field(default_factory=DriveConfig)
    velocity_robot: VelocityRobotConfig = dataclasses.field(default_factory=VelocityRobotConfig)
    disturbance: DisturbanceConfig = dataclasses.field(default_factory=DisturbanceConfig)
    odometry: OdometryConfig = dataclasses.field(default_factory=OdometryConfig)
    start: str = spec('reference: the robot starts at the reference\'s pose at t = 0 minus '
                      'initial_error; pose: at initial_pose', 'reference', choices=STARTS)
    initial_error: tuple = spec('initial error q~(0) = q_r(0) - q(0) [m, m, rad]',
                                (-0.5, 0.5, 0.1), length=3, lo=-1e3, hi=1e3)
    initial_pose: tuple = spec('initial pose [x, y, yaw] with start: pose [m, m, rad]',
                               (0.0, 0.0, 0.0), length=3, lo=-1e6, hi=1e6)
    initial_velocity: tuple = spec('initial [v, omega] of the robot', (0.0, 0.0), length=2,
                                   lo=-1e3, hi=1e3)


def check_inner_limits(limits, lmpc):
    """Raise ConfigError when the inner loop's velocity limits are below the outer loop's
    bounds: it would clamp the velocities the LMPC plans, which its prediction assumes the
    robot follows. Above them they are a looser last authority (a robot's own limits)."""
    for name in ('v_max', 'omega_max'):
        inner, outer = getattr(limits, name), getattr(lmpc, name)
        if inner < outer:
            raise ConfigError(f'limits.{name}={inner:g}: below lmpc.{name}={outer:g}; the '
                              'inner loop would clamp what the outer loop plans (allowed: '
                              f'[{outer:g}, 100])')


# Parameters naming a file relative to the parameter file that sets them (as a ROS launch
# file's $(dirname) would): read_parameter_file makes them absolute, so a file and the MJCF
# beside it work from any working directory.
FILE_RELATIVE = ('plant.mujoco.model',)

SHARED_SECTIONS = {'model': ModelConfig, 'trajectory': TrajectoryConfig,
                   'timing': TimingConfig, 'frames': FramesConfig}
NODE_CONFIGS = {'lmpc': MotionConfig, 'force_controller': ForceConfig,
                'plant_sim': ScenarioConfig, 'link': RelayConfig,
                # wmr-identify's drive, not part of a closed-loop run: validated only.
                'identify': IdentifySection}


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """Everything a closed-loop run needs; ``model`` is the controllers' nominal model."""

    model: ModelConfig = dataclasses.field(default_factory=ModelConfig)
    trajectory: TrajectoryConfig = dataclasses.field(default_factory=TrajectoryConfig)
    timing: TimingConfig = dataclasses.field(default_factory=TimingConfig)
    frames: FramesConfig = dataclasses.field(default_factory=FramesConfig)
    motion: MotionConfig = dataclasses.field(default_factory=MotionConfig)
    force: ForceConfig = dataclasses.field(default_factory=ForceConfig)
    scenario: ScenarioConfig = dataclasses.field(default_factory=ScenarioConfig)
    # Test apparatus, not control: the impairment of the link into the inner loop.
    link: LinkConfig = dataclasses.field(default_factory=LinkConfig)

    def __post_init__(self):
        latency_samples(self.scenario.odometry, self.timing.inner_period)
        check_period(self.motion, self.timing.outer_period, self.timing.inner_period)
        if self.scenario.robot == 'torque':
            check_inner_limits(self.force.limits, self.motion.lmpc)

    @property
    def outer_every(self):
        """Inner periods per outer period."""
        return round(self.timing.outer_period / self.timing.inner_period)

    @property
    def velocity_bounds(self):
        """The outer loop's ``(v_max, omega_max)``, which untimed paths are planned within."""
        return (self.motion.lmpc.v_max, self.motion.lmpc.omega_max)


def replaced(config, section, **changes):
    """``config`` with fields of one of its nested sections replaced, e.g.
    ``replaced(config, 'motion.lmpc', v_max=1.0)``."""
    parts = section.split('.')
    objects = [config]
    for part in parts:
        objects.append(getattr(objects[-1], part))
    value = dataclasses.replace(objects[-1], **changes)
    for obj, part in zip(reversed(objects[:-1]), reversed(parts)):
        value = dataclasses.replace(obj, **{part: value})
    return value


def _is_config(tp):
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def parameter_specs(config, prefix=''):
    """Yield ``(dotted_name, value, Spec)`` for every leaf field of a config (or its class,
    taken with its defaults)."""
    instance = config() if isinstance(config, type) else config
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        if dataclasses.is_dataclass(value):
            yield from parameter_specs(value, f'{prefix}{f.name}.')
        else:
            yield f'{prefix}{f.name}', value, f.metadata['spec']


def flatten(mapping, prefix=''):
    """``{'a': {'b': 1}, 'c.d': 2} -> {'a.b': 1, 'c.d': 2}``."""
    flat = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def build(cls, flat, prefix=''):
    """Build config class ``cls`` from dotted keys, consuming the keys it uses from ``flat``."""
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        name = f'{prefix}{f.name}'
        if _is_config(hints[f.name]):
            kwargs[f.name] = build(hints[f.name], flat, name + '.')
        elif name in flat:
            value = flat.pop(name)
            kwargs[f.name] = tuple(value) if isinstance(value, list) else value
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        raise ConfigError(f'{prefix}{exc}') from None


def reject_unknown(flat, where):
    """Raise ConfigError if any key of ``flat`` was not consumed by :func:`build`."""
    if flat:
        names = ', '.join(sorted(flat))
        raise ConfigError(f'unknown parameter(s) in {where}: {names}')


def section_node(key):
    """The node a parameter file's section key is for: ``'/**/lmpc'``, ``'/robot1/lmpc/'``
    -> ``'lmpc'``; ``'/**'`` -> ``'shared'``."""
    key = str(key).rstrip('/')
    return 'shared' if key in ('/**', '**') else key.split('/')[-1]


def section_key(document, node):
    """The key of ``node``'s section (``'shared'``: the ``/**`` one) in a parameter file's
    mapping; KeyError when it has none."""
    try:
        return next(k for k in document if section_node(k) == node)
    except StopIteration:
        raise KeyError(node) from None


def _section_name(key):
    name = section_node(key)
    if name == 'shared' or name in NODE_CONFIGS:
        return name
    raise ConfigError(f'unknown section {key!r}: expected /**, '
                      + ', '.join(f'/**/{n}' for n in NODE_CONFIGS))


def read_parameter_file(path):
    """Return ``{'shared': flat, 'lmpc': flat, ...}`` of dotted parameters from a YAML file
    (a relative path of :data:`FILE_RELATIVE` made absolute against the file's folder)."""
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream) or {}
    except OSError as exc:
        raise ConfigError(f'cannot read {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path} is not valid YAML: {exc}') from None
    sections = {'shared': {}, **{name: {} for name in NODE_CONFIGS}}
    if not isinstance(document, dict):
        raise ConfigError(f'{path}: expected a mapping of node sections')
    for key, body in document.items():
        params = (body or {}).get('ros__parameters') if isinstance(body, dict) else None
        if not isinstance(params, dict):
            raise ConfigError(f'{path}: section {key!r} needs a ros__parameters mapping')
        sections[_section_name(key)].update(flatten(params))
    for flat in sections.values():
        flat.update(file_relative(flat, path))
    return sections


def file_relative(flat, path):
    """``{name: absolute path}`` of the :data:`FILE_RELATIVE` parameters among the dotted
    ``flat`` values of the parameter file ``path``, relative ones joined to its folder."""
    folder = os.path.dirname(os.path.abspath(path))
    return {name: os.path.normpath(os.path.join(folder, flat[name]))
            for name in FILE_RELATIVE if isinstance(flat.get(name), str) and flat[name]}


def load_experiment_config(path=None, overrides=None):
    """Load an :class:`ExperimentConfig` from a parameter file (defaults when ``path`` is None).

    ``overrides`` maps section (``shared`` or a node name) to dotted parameters applied on top.
    """
    if path:
        sections = read_parameter_file(path)
    else:
        sections = {'shared': {}, **{name: {} for name in NODE_CONFIGS}}
    for section, values in (overrides or {}).items():
        sections[section].update(flatten(values))
    shared = dict(sections['shared'])
    parts = {name: build(cls, shared, f'{name}.') for name, cls in SHARED_SECTIONS.items()}
    reject_unknown(shared, 'the /** section')
    nodes = {}
    for node, cls in NODE_CONFIGS.items():
        flat = dict(sections[node])
        nodes[node] = build(cls, flat)
        build(NODE_SETTINGS[node], flat)    # validated here, used by the node itself
        reject_unknown(flat, f'the {node} section')
    return ExperimentConfig(model=parts['model'], trajectory=parts['trajectory'],
                            timing=parts['timing'], frames=parts['frames'], motion=nodes['lmpc'],
                            force=nodes['force_controller'], scenario=nodes['plant_sim'],
                            link=nodes['link'].link)
