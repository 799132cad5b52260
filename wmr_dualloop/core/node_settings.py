"""What each node adds to its core config: the run settings of the ROS graph.

Mode, durations, waits and timeouts: not control laws, but read from the same parameter
file, so :func:`~wmr_dualloop.core.config.load_experiment_config` validates them too (a
launcher or an analysis reading a file meant for ``ros2 run`` must not call them unknown),
and :mod:`wmr_dualloop.nodes.parameters` declares them as the nodes' parameters.
"""

import dataclasses

from .validation import Validated, spec

MODES = ('lockstep', 'realtime')


@dataclasses.dataclass(frozen=True)
class LmpcNodeConfig(Validated):
    """What the lmpc node adds to :class:`MotionConfig`."""

    mode: str = spec('lockstep: step on each odometry stamp k h (the plant waits); realtime: '
                     'step on a timer every h of ROS time on the newest odometry', 'realtime',
                     choices=MODES)
    duration: float = spec('length of the published reference_path [s]; 0 means 60 s', 0.0,
                           lo=0.0, hi=1e6)
    odometry_timeout: float = spec('realtime: age of the newest odometry (node time: '
                                   'simulated with use_sim_time) after which the outer loop '
                                   'stops commanding motion [s]', 0.5, lo=0.0, lo_open=True,
                                   hi=60.0)


@dataclasses.dataclass(frozen=True)
class ForceNodeConfig(Validated):
    """What the force_controller node adds to :class:`ForceConfig`."""

    mode: str = spec('lockstep: at each odometry stamp wait for the outer step\'s plan due by '
                     'then; realtime: answer every odometry at once with the newest plan',
                     'realtime', choices=MODES)
    plan_wait: float = spec('realtime: longest wall time to hold the answer to an odometry at '
                            'an outer instant k h for the plan stamped k h [s]; 0 answers at '
                            'once', 0.0, lo=0.0, hi=1.0)


@dataclasses.dataclass(frozen=True)
class PlantNodeConfig(Validated):
    """What the plant_sim node adds to :class:`ScenarioConfig`."""

    mode: str = spec('lockstep: advance one period when the torques for the last odometry '
                     'arrive; realtime: advance on a wall-clock timer with the newest torques',
                     'realtime', choices=MODES)
    realtime_factor: float = spec('simulated seconds per wall second in realtime mode', 1.0,
                                  lo=0.0, lo_open=True, hi=1000.0)
    duration: float = spec('simulated time after which the plant stops [s]; 0 runs forever',
                           0.0, lo=0.0, hi=1e6)
    wait_for_subscribers: int = spec('odom subscriptions to wait for before t = 0 '
                                     '(the launcher: 3)', 0, kind=int, lo=0, hi=100)
    stall_timeout: float = spec('lockstep: wall seconds without the awaited torques before '
                                'warning and publishing the odometry again', 1.0, lo=0.01,
                                hi=3600.0)
    publish_clock: bool = spec('publish simulated time on /clock', True, kind=bool)
    torque_timeout: float = spec('realtime: simulated seconds after the stamp of the newest '
                                 'torques at which the drive stops applying them (zero '
                                 'torque, the wheels coast)', 0.1, lo=0.0, lo_open=True,
                                 hi=60.0)


NODE_SETTINGS = {'lmpc': LmpcNodeConfig, 'force_controller': ForceNodeConfig,
                 'plant_sim': PlantNodeConfig}
