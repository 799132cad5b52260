"""The graph of one run: which nodes, in which order, with which parameters and remappings.

Pure functions of the configuration and the run's settings, no processes and no rclpy: the
launcher (:mod:`.supervisor`) starts what they describe, ``make docs`` (:mod:`.docs`) builds
the same nodes in-process to draw the graph.
"""

import dataclasses
import sys

from ..core.config import flatten
from ..nodes.parameters import declared_names
from .options import DURATION

MODULES = {'lmpc': 'lmpc_node', 'link': 'link_node', 'force_controller': 'force_controller_node',
           'plant_sim': 'plant_sim_node', 'foxglove_bridge': 'foxglove_node'}
BRIDGE_NICENESS = 10        # the viewer yields the CPU to the control loops
RESTARTABLE = ('lmpc', 'force_controller')


@dataclasses.dataclass(frozen=True)
class RunSettings:
    """What a run sets on its nodes besides the configuration (``wmr-launch``'s options)."""

    mode: str = 'lockstep'
    duration: float = DURATION
    plan_wait: float = 0.0
    realtime_factor: float = 1.0
    clock: str = 'sim'          # 'system': the nodes on the system clock, the plant as a driver
    foxglove: tuple = None      # (host, port) of a Foxglove bridge, or None
    realtime_priority: int = 0  # SCHED_FIFO priority of the inner loop's processes; 0: none


def graph_nodes(config):
    """The nodes of a run of ``config``, in start order (the plant last)."""
    if config.scenario.robot == 'velocity':
        return ['lmpc', 'plant_sim']
    relay = ['link'] if config.link.impaired else []
    return ['lmpc', *relay, 'force_controller', 'plant_sim']


def node_overrides(settings, config, overrides, nodes):
    """The launcher's parameters for each node, as a parameter file's sections.

    ``settings``: the run's ``mode``, ``duration``, ``plan_wait``, ``realtime_factor``,
    ``clock``, ``foxglove`` and ``realtime_priority`` (:class:`RunSettings`, or the launcher's
    parsed options). The plant waits for the launcher's observer and the bridge, if any, as
    observers (their receipts), and for their ``odom`` subscriptions beside the nodes'. They go
    in a second ``--params-file``; each node's section holds every parameter the options set
    that the node declares (shared ones included), so nothing depends on how rcl orders a
    file's ``/**`` section against the first file's node sections.
    """
    velocity = config.scenario.robot == 'velocity'
    observers = 1 + (settings.foxglove is not None)
    subscribers = observers + sum(n in nodes for n in ('lmpc', 'force_controller', 'link'))
    drivers = int(('lmpc' if velocity else 'force_controller') in nodes)
    priority = {'realtime_priority': settings.realtime_priority} \
        if settings.realtime_priority else {}
    duration = float(settings.duration)
    sim_time = settings.clock == 'sim'
    own = {
        'lmpc': {'mode': settings.mode, 'use_sim_time': sim_time, 'duration': duration,
                 **({'inner_timeout': 0.0} if velocity else {}),
                 # On /clock the first odometry is t = 0; on the system clock it is now.
                 **({'start_stamp': 0.0}
                    if sim_time and config.trajectory.start == 'first_odometry' else {})},
        'force_controller': {'mode': settings.mode, 'use_sim_time': sim_time,
                             'plan_wait': float(settings.plan_wait),
                             **({'lockstep_sync': 'every'} if 'link' in nodes else {}),
                             **priority},
        'link': {'mode': settings.mode, 'use_sim_time': sim_time},
        'plant_sim': {'mode': settings.mode, 'duration': duration,
                      'wait_for_subscribers': subscribers, 'wait_for_drivers': drivers,
                      'wait_for_observers': observers, **priority,
                      'realtime_factor': float(settings.realtime_factor),
                      **({} if sim_time else {'stamps': 'system', 'publish_clock': False})},
    }
    sections = {}
    for name in nodes:
        mine = set(declared_names(name))
        values = {k: v for section in ('shared', name)
                  for k, v in flatten(overrides.get(section, {})).items() if k in mine}
        values.update(own[name])
        sections[f'/**/{name}'] = {'ros__parameters': values}
    return sections


def node_remaps(name, nodes, config):
    """The ``-r`` remappings of node ``name`` in a graph of ``nodes``."""
    if name == 'force_controller' and 'link' in nodes:
        # The relay delivers bare velocities as one-row plans on link/desired_plan, and
        # nothing publishes link/desired_velocity: the remap cuts the unimpaired direct path.
        return ['-r', 'desired_plan:=link/desired_plan',
                '-r', 'desired_velocity:=link/desired_velocity']
    if name == 'lmpc' and config.scenario.robot == 'velocity':
        return ['-r', 'desired_velocity:=cmd_vel']
    return []


def node_command(name, nodes, config, config_path, overrides_path, namespace='', extra=(),
                 prefix=()):
    """The command line of node ``name``'s process: its module with the parameter file, the
    launcher's parameters (``overrides_path``), its remappings, ``extra`` ``--ros-args``."""
    ros = ['--ros-args', '--params-file', config_path, '--params-file', overrides_path,
           *node_remaps(name, nodes, config), *extra]
    if namespace:
        ros += ['-r', f'__ns:={namespace}']
    return [*prefix, sys.executable, '-m', 'wmr_dualloop.nodes.executable', MODULES[name], *ros]
