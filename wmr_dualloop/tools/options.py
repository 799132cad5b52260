"""Command-line options that several tools share, and the configuration overrides they make.

Each option sets parameters over the parameter file, in the ``overrides`` format of
:func:`~wmr_dualloop.core.config.load_experiment_config` (section -> dotted parameters), so
``wmr-experiment`` and ``wmr-launch`` run the same configuration from the same options, and
the launcher stores the overrides in its recording for ``wmr-analyze``. An option not given
leaves the file's value; the help texts are the parameters' descriptions.

- the link impairment (the simulated link relay's parameters, ``link.*``): ``--link-delay``,
  ``--link-jitter``, ``--link-loss``, ``--link-seed``, ``--link-outage START END``;
- the trajectory: ``--trajectory NAME``, ``--trajectory-file CSV`` (a path from a file: name
  ``file``), ``--origin X Y YAW``, ``--anchor origin|start_pose``, ``--trajectory-start
  first_odometry|on_request``, and where the simulated robot starts, ``--start-pose X Y YAW``;
- ``--robot torque|velocity``: the simulated robot takes wheel torques, or velocity commands;
- ``--controller NAME`` (each tool adds its own): the outer loop's controller,
  ``lmpc.controller``.

And the defaults the tools share: ``--config`` (:func:`add_config_argument`: the package's
own config/paper.yaml, found from any working directory) and ``--duration``
(:data:`DURATION`, :func:`add_duration_argument`).
"""

import os

from ..core.config import ROBOTS, parameter_specs
from ..core.link import LinkConfig
from ..core.trajectories import ANCHORS, START_MODES, TRAJECTORIES, TrajectoryConfig
from ..recording.schema import SchemaError, share_directory

DURATION = 60.0
"""Simulated seconds of a run when a tool is not told otherwise: the paper's scenario."""

PACKAGE = 'wmr_dualloop'

_METAVARS = {'seed': 'N', 'outage': ('START', 'END'), 'loss': 'P'}


def _doc(name):
    return next(spec.doc for field, _, spec in parameter_specs(TrajectoryConfig)
                if field == name)


def paper_config():
    """The path of the package's config/paper.yaml: the source tree's when the package runs
    from one (the file next to the package), else the installed share directory's
    (``<prefix>/share/wmr_dualloop/config``, colcon's or pip's)."""
    tree = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', 'config',
                                        'paper.yaml'))
    if os.path.isfile(tree):
        return tree
    try:
        return os.path.join(share_directory(PACKAGE), 'config', 'paper.yaml')
    except SchemaError:
        return tree     # neither: the tool's error names the file it looked for


def add_config_argument(parser):
    """Add ``--config FILE``, by default the package's config/paper.yaml."""
    parser.add_argument('--config', default=paper_config(),
                        help='ROS parameter file (default: the package\'s config/paper.yaml)')


def add_duration_argument(parser, default=DURATION):
    """Add ``--duration SECONDS`` of simulated time."""
    parser.add_argument('--duration', type=float, default=default,
                        help=f'simulated seconds (default: {default:g})')


def add_link_arguments(parser):
    """Add ``--link-delay``, ``--link-jitter``, ``--link-loss``, ``--link-seed`` and
    ``--link-outage START END`` to an argparse parser."""
    group = parser.add_argument_group(
        'link impairment between the outer and the inner loop (link.*; default: the file)')
    for name, _, spec in parameter_specs(LinkConfig):
        group.add_argument(f'--link-{name}', type=spec.kind, nargs=spec.length,
                           metavar=_METAVARS.get(name, 'S'), help=spec.doc)


def add_trajectory_arguments(parser):
    """Add the trajectory options and ``--start-pose``."""
    group = parser.add_argument_group('trajectory (trajectory.*; default: the file)')
    group.add_argument('--trajectory', choices=tuple(TRAJECTORIES) + ('file',),
                       help=_doc('name'))
    group.add_argument('--trajectory-file', metavar='CSV', help='a path from a CSV file '
                       '(rows t,x,y timed or x,y untimed): trajectory.name file')
    group.add_argument('--origin', type=float, nargs=3, metavar=('X', 'Y', 'YAW'),
                       help=_doc('origin'))
    group.add_argument('--anchor', choices=ANCHORS, help=_doc('anchor'))
    group.add_argument('--trajectory-start', choices=START_MODES, help=_doc('start'))
    group.add_argument('--start-pose', type=float, nargs=3, metavar=('X', 'Y', 'YAW'),
                       help='the simulated robot starts at this pose (plant_sim start: pose)')


def add_robot_argument(parser):
    """Add ``--robot torque|velocity``."""
    parser.add_argument('--robot', choices=ROBOTS, default=None,
                        help='torque: the three nodes, the force controller driving wheel '
                             'torques (default); velocity: a velocity-controlled robot on '
                             'cmd_vel that the LMPC drives alone')


def _merge(overrides, section, values):
    if values:
        overrides.setdefault(section, {}).update(values)


def option_overrides(args):
    """The configuration overrides of the options in ``args`` ({} when none is given)."""
    overrides = {}
    link = {name: getattr(args, f'link_{name}') for name, _, _ in parameter_specs(LinkConfig)
            if getattr(args, f'link_{name}', None) is not None}
    _merge(overrides, 'link', {f'link.{k}': v for k, v in link.items()})
    trajectory = {}
    if getattr(args, 'trajectory', None):
        trajectory['name'] = args.trajectory
    if getattr(args, 'trajectory_file', None):
        trajectory.update({'name': 'file', 'file.path': args.trajectory_file})
    for option, key in (('origin', 'origin'), ('anchor', 'anchor'),
                        ('trajectory_start', 'start')):
        if getattr(args, option, None) is not None:
            trajectory[key] = getattr(args, option)
    _merge(overrides, 'shared', {f'trajectory.{k}': v for k, v in trajectory.items()})
    plant = {}
    if getattr(args, 'start_pose', None) is not None:
        plant.update({'start': 'pose', 'initial_pose': list(args.start_pose)})
    if getattr(args, 'robot', None):
        plant['robot'] = args.robot
    _merge(overrides, 'plant_sim', plant)
    _merge(overrides, 'lmpc', {'controller': args.controller}
           if getattr(args, 'controller', None) else {})
    return overrides
