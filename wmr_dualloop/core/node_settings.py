"""What each node adds to its core config: the run settings of the ROS graph.

Mode, durations, waits and timeouts: not control laws, but read from the same parameter
file, so :func:`~wmr_dualloop.core.config.load_experiment_config` validates them too (a
launcher or an analysis reading a file meant for ``ros2 run`` must not call them unknown),
and :mod:`wmr_dualloop.nodes.parameters` declares them as the nodes' parameters.
"""

import dataclasses

from .errors import ConfigError
from .stamps import StampLimits
from .validation import Validated, spec

MODES = ('lockstep', 'realtime')


def realtime_priority():
    """The spec of a node's ``realtime_priority`` (the inner loop's nodes have one)."""
    return spec('SCHED_FIFO priority of every thread of the process, 1 (lowest) to 99, where '
                'the system permits it (CAP_SYS_NICE or RLIMIT_RTPRIO; refused: said at '
                'start-up, normal priority kept); 0: the normal scheduler', 0, kind=int, lo=0,
                hi=99)


@dataclasses.dataclass(frozen=True)
class LmpcNodeConfig(Validated):
    """What the lmpc node adds to :class:`MotionConfig`."""

    mode: str = spec('lockstep: step on each odometry stamp k h (the plant waits); realtime: '
                     'step on a timer every h of ROS time on the newest odometry', 'realtime',
                     choices=MODES)
    duration: float = spec('length of the published reference_path of an endless trajectory '
                           '[s]; 0 means 60 s', 0.0, lo=0.0, hi=1e6)
    start_stamp: float = spec('with trajectory.start first_odometry: the stamp [s] at which '
                              'trajectory time is 0, instead of the first odometry\'s (the '
                              'launcher sets 0, where its simulated robot starts, so a '
                              'restarted LMPC resumes the trajectory); negative: not set', -1.0,
                              lo=-1.0, hi=1e12)
    odometry_timeout: float = spec('realtime: time since the newest odometry was received '
                                   '(node clock) after which the outer loop stops commanding '
                                   'motion [s]', 0.5, lo=0.0, lo_open=True, hi=60.0)
    inner_timeout: float = spec('realtime: time without velocity_estimate from the inner loop '
                                '(node clock) after which the outer loop holds at rest instead '
                                'of planning against a robot nobody drives [s]; 0: no check '
                                '(a robot without our force controller)', 0.5, lo=0.0,
                                hi=60.0)
    stamp_limits: StampLimits = dataclasses.field(default_factory=StampLimits)


DEFAULT_JOINTS = ('left_wheel_joint', 'right_wheel_joint')


@dataclasses.dataclass(frozen=True)
class TorqueOutputConfig(Validated):
    """How a node that drives the wheels publishes their torques (the force controller, and
    the identification drive, which must drive the robot as it would)."""

    output: str = spec('joint_state: wheel_torques (sensor_msgs/JointState, names and '
                       'effort); effort_array: effort_commands (std_msgs/Float64MultiArray in '
                       'effort_joints order, as a ros2_control effort group controller takes)',
                       'joint_state', choices=('joint_state', 'effort_array'))
    joints: tuple = spec('wheel joint names: [the one whose torque tau_l turns the robot '
                         'toward +omega in the paper\'s convention, the other]',
                         DEFAULT_JOINTS, kind=str, length=2)
    effort_joints: tuple = spec('order of the effort_commands entries (names of joints); '
                                'default: the order of joints', DEFAULT_JOINTS, kind=str,
                                length=2)

    def __post_init__(self):
        super().__post_init__()
        if self.effort_joints == DEFAULT_JOINTS and self.joints != DEFAULT_JOINTS:
            # Left at its default, it follows joints: the default names mean nothing then.
            object.__setattr__(self, 'effort_joints', self.joints)
        if set(self.effort_joints) != set(self.joints):
            raise ConfigError(f'effort_joints={list(self.effort_joints)!r}: must name the '
                              f'joints {list(self.joints)!r}')


@dataclasses.dataclass(frozen=True)
class ForceNodeConfig(TorqueOutputConfig):
    """What the force_controller node adds to :class:`ForceConfig`."""

    mode: str = spec('lockstep: at each odometry stamp wait for the outer step\'s plan due by '
                     'then; realtime: answer every odometry at once with the newest plan',
                     'realtime', choices=MODES)
    plan_wait: float = spec('realtime: longest wall time to hold the answer to an odometry at '
                            'an outer instant k h for the plan stamped k h [s]; 0 answers at '
                            'once', 0.0, lo=0.0, hi=1.0)
    lockstep_sync: str = spec('lockstep: wait at each outer instant for that step\'s plan '
                              '(outer), or at every odometry for a plan message stamped at it '
                              'or later (every: behind the link relay, whose empty plans mark '
                              'what is delivered)', 'outer', choices=('outer', 'every'))
    velocity_source: str = spec('measured velocity from: odometry (twist of odom) or '
                                'joint_states (wheel speeds w of joints: v = r (w_0 + w_1) / 2, '
                                'omega = r (w_0 - w_1) / (2 R)); each message of that topic '
                                'is answered', 'odometry', choices=('odometry', 'joint_states'))
    stamp_limits: StampLimits = dataclasses.field(default_factory=StampLimits)
    realtime_priority: int = realtime_priority()


@dataclasses.dataclass(frozen=True)
class IdentifyNodeConfig(TorqueOutputConfig):
    """What the identify node adds to :class:`~.identification.IdentifyConfig` (the tool
    fills output, joints, effort_joints and torque_limit from the force controller's
    section of the file)."""

    torque_limit: float = spec('saturation of each wheel torque [N m] (the force '
                               'controller\'s)', 20.0, lo=0.0, lo_open=True, hi=1e4)
    odometry_timeout: float = spec('wall time without odometry after which the drive sets '
                                   'the torques to zero and ends [s]', 0.2, lo=0.01, hi=10.0)
    stamp_limits: StampLimits = dataclasses.field(default_factory=StampLimits)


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
                                     '(the launcher: 3)', 1, kind=int, lo=0, hi=100)
    wait_for_drivers: int = spec('publishers of what drives the robot (wheel_torques, or '
                                 'cmd_vel for robot: velocity) to wait for before t = 0', 1,
                                 kind=int, lo=0, hi=100)
    wait_for_observers: int = spec('observers (recorder, Foxglove bridge, the launcher\'s '
                                   'observer) whose receipts on `received` to wait for before '
                                   't = 0; in lockstep the run then never leads the slowest '
                                   'by more than observer_lag samples (the launcher: 1, 2 with '
                                   'a bridge)', 0, kind=int, lo=0, hi=100)
    observer_lag: int = spec('lockstep: odometry samples the plant may publish past the newest '
                             'one every observer has acknowledged; with the receipts\' 5 '
                             'below the topics\' history depth (100), so no reliable writer '
                             'overwrites a sample an observer has not taken', 50, kind=int,
                             lo=1, hi=90)
    observer_timeout: float = spec('lockstep: wall seconds the run waits for an observer\'s '
                                   'receipt before going on without it (warned; waited for '
                                   'again once it has caught up)', 5.0, lo=0.0, lo_open=True,
                                   hi=3600.0)
    start_timeout: float = spec('longest wall time to wait for them before starting anyway '
                                '[s]; 0: forever', 30.0, lo=0.0, hi=3600.0)
    stall_timeout: float = spec('lockstep: wall seconds without the awaited torques before '
                                'warning and publishing the odometry again', 1.0, lo=0.01,
                                hi=3600.0)
    publish_clock: bool = spec('publish simulated time on /clock', True, kind=bool)
    stamps: str = spec('simulation: stamp odometry with simulated time from 0; system '
                       '(realtime, factor 1, no /clock): with the system clock, as a real '
                       'robot\'s driver does', 'simulation', choices=('simulation', 'system'))
    publish_joint_states: bool = spec('publish joint_states (wheel angles and speeds)', False,
                                      kind=bool)
    stamp_limits: StampLimits = dataclasses.field(default_factory=StampLimits)
    realtime_priority: int = realtime_priority()

    def __post_init__(self):
        super().__post_init__()
        if self.stamps == 'system' and (self.mode != 'realtime' or self.realtime_factor != 1.0
                                        or self.publish_clock):
            raise ConfigError('stamps=\'system\': needs mode realtime, realtime_factor 1 '
                              'and publish_clock false')


@dataclasses.dataclass(frozen=True)
class LinkNodeConfig(Validated):
    """What the link relay node adds to :class:`~.link.LinkConfig`."""

    mode: str = spec('lockstep: forward each odometry to the force controller once what is due '
                     'by its stamp is delivered; realtime: deliver on arrival time',
                     'realtime', choices=MODES)
    stamp_limits: StampLimits = dataclasses.field(default_factory=StampLimits)


NODE_SETTINGS = {'lmpc': LmpcNodeConfig, 'force_controller': ForceNodeConfig,
                 'plant_sim': PlantNodeConfig, 'link': LinkNodeConfig,
                 'identify': IdentifyNodeConfig}
