"""The graph's interface, in one place: every topic, its type, QoS, publisher and content.

The nodes take their topics' QoS from here, the recorder and the Foxglove bridge the topics to
subscribe before any publisher appears, the launcher's observer and the trace builder the
topics and types they read, and ``make docs`` the topic table of docs/ros-graph.md (a test
fails when it is stale). Names are relative (``-r __ns:=/robot1`` moves the graph) except
``/clock`` and ``/diagnostics``.

QoS kinds (:func:`wmr_dualloop.nodes.qos` builds the profiles):

- ``command``: reliable, keep last 100, volatile: lockstep has one message outstanding at a
  time and may lose none, a recording may lose none either (its subscriber can be
  descheduled for tens of milliseconds), and a late command is worth nothing to a later
  subscriber;
- ``state``: reliable, keep last 100, volatile: the LMPC answers every odometry but may fall
  up to an outer period (20 samples) behind in lockstep, and a recording must see every sample;
- ``latched``: reliable, transient local, depth 1: published once (or when it changes), a
  subscriber that comes later still gets it;
- ``clock``: best effort, depth 1, the profile of rclpy's own ``/clock`` subscription.
"""

import importlib
from typing import NamedTuple

from .core.motion_controller import REASONS


class Topic(NamedTuple):
    """One topic of the graph."""

    name: str
    type: str          # package/msg/Type
    qos: str           # a QoS kind of the module docstring
    publisher: str     # who publishes it
    content: str       # what it carries, for docs/ros-graph.md


TOPICS = {t.name: t for t in (
    Topic('odom', 'nav_msgs/msg/Odometry', 'state', 'plant_sim (a robot\'s driver)',
          '`frames.odom` -> `frames.base_link`; pose (x, y, yaw), twist v, omega in base_link; '
          'every inner period'),
    Topic('ground_truth', 'nav_msgs/msg/Odometry', 'state', 'plant_sim',
          'the simulated robot\'s true state (odom is the sensor\'s: `odometry.*` noise and '
          'latency), for metrics and viewers'),
    Topic('joint_states', 'sensor_msgs/msg/JointState', 'state', 'plant_sim '
          '(`publish_joint_states`), a robot', 'wheel angles and speeds; the force '
          'controller\'s measurement with `velocity_source: joint_states`; identify\'s '
          'wheel radius and half track'),
    Topic('desired_velocity', 'geometry_msgs/msg/TwistStamped', 'command', 'lmpc',
          'v_c, omega_c; stamp = the odometry it came from (remap to `cmd_vel` for a '
          'velocity-controlled robot)'),
    Topic('desired_plan', 'trajectory_msgs/msg/MultiDOFJointTrajectory', 'command', 'lmpc',
          'this step\'s command, then the rest of the plan (its rows past the constrained '
          'ones projected onto the bounds), point j at j h, with the pose predicted for it '
          '(transforms, in odom)'),
    Topic('link/desired_plan', 'trajectory_msgs/msg/MultiDOFJointTrajectory', 'command',
          'link (the simulated link)', 'the plans that got through, when they arrive; in '
          'lockstep an empty plan marks what is delivered'),
    Topic('wheel_torques', 'sensor_msgs/msg/JointState', 'command', 'force_controller '
          '(identify while wmr-identify drives)',
          '`joints`, effort [N m]; stamp = the measurement it answers'),
    Topic('effort_commands', 'std_msgs/msg/Float64MultiArray', 'command', 'force_controller '
          '(`output: effort_array`; identify likewise)', 'the two torques in `effort_joints` '
          'order (default: that of `joints`), for a ros2_control effort group controller'),
    Topic('cmd_vel', 'geometry_msgs/msg/TwistStamped', 'command', 'lmpc (remapped '
          '`desired_velocity`)', 'what a velocity-controlled robot (`robot: velocity`) takes'),
    Topic('reference', 'nav_msgs/msg/Odometry', 'state', 'lmpc',
          'the reference pose and velocity at each odometry stamp'),
    Topic('reference_path', 'nav_msgs/msg/Path', 'latched', 'lmpc',
          'the reference over its motion, whenever a trajectory starts'),
    Topic('trajectory', 'nav_msgs/msg/Path', 'latched', 'a user, a planner',
          'the path to track (`trajectory.name: topic`): timed (pose stamps strictly '
          'increasing) or untimed (all zero)'),
    Topic('predicted_path', 'nav_msgs/msg/Path', 'state', 'lmpc',
          'the predicted poses over N_p, each stamped at its due time'),
    Topic('lmpc_status', 'std_msgs/msg/Float64MultiArray', 'state', 'lmpc',
          'per outer step: the fields of `LMPC_STATUS_FIELDS` (names in `layout.dim[0].label`)'),
    Topic('velocity_estimate', 'geometry_msgs/msg/TwistStamped', 'state', 'force_controller',
          'ESO v^, omega^'),
    Topic('disturbance_estimate', 'geometry_msgs/msg/AccelStamped', 'state',
          'force_controller', 'ESO d^_v (`linear.x`), d^_omega (`angular.z`)'),
    Topic('smoothed_command', 'geometry_msgs/msg/TwistStamped', 'state', 'force_controller',
          'the clamped, ramped desired velocity the AISMC tracks'),
    Topic('disturbance', 'geometry_msgs/msg/AccelStamped', 'state', 'plant_sim',
          'the true lumped disturbance'),
    Topic('plant_status', 'std_msgs/msg/Float64MultiArray', 'state', 'plant_sim',
          'per answered odometry: the fields of `PLANT_STATUS_FIELDS`'),
    Topic('received', 'std_msgs/msg/Header', 'command', 'recorder, foxglove_bridge, the '
          'launcher\'s observer', 'an observer\'s receipt: `frame_id` its node name, `stamp` '
          'the newest odometry stamp it has taken (0 before the first), sent once it has '
          'matched every topic it reads'),
    Topic('/clock', 'rosgraph_msgs/msg/Clock', 'clock', 'plant_sim (`publish_clock`)',
          'simulated time'),
    Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'command', 'every node',
          'one status per node at 1 Hz: OK / WARN / ERROR, message, key values'),
)}
"""Every topic of the graph by relative name."""

LMPC_STATUS_FIELDS = ('stamp', 'solved', 'reason_code', 'steps_since_solve', 'deviation',
                      'threshold', 'step_time', 'solve_time', 'solves', 'failures', 'e_x',
                      'e_y', 'e_theta', 'v_c', 'omega_c', 'overruns', 'odometry_age',
                      'trajectory_time')
"""Fields of ``lmpc_status`` (``layout.dim[0].label`` joins them with ','); times in s,
``stamp`` the odometry's (its clock's seconds), ``trajectory_time`` the step's time on the
trajectory (stamp - t_start), ``solve_time`` nan when the step did not solve, ``reason_code``
indexes :data:`REASON_CODES`, ``odometry_age`` the time since the odometry the step used was
received, on the node's clock (nan in lockstep). A ``stale`` or ``inner_silent`` row is
stamped with the node's clock and has nan errors; a ``waiting`` row (before the start) nan
errors too."""

REASON_CODES = {name: code for code, name in enumerate(REASONS)}
"""``reason`` of a motion step -> its code in ``lmpc_status`` (0 stored, 1 start, 2 periodic,
3 exhausted, 4 deviation, 5 fallback, 6 overrun, 7 stale, 8 waiting, 9 done, 10
inner_silent, 11 approach)."""

PLANT_STATUS_FIELDS = ('stamp', 'latency', 'arrival_interval', 'publish_interval', 'applied',
                       'pulse_start', 'pulse_end')
"""Fields of ``plant_status``, one message per ``wheel_torques`` received for an odometry
stamp: ``latency`` wall seconds from publishing that odometry to receiving its torques;
``arrival_interval`` wall seconds since the previous torques arrived; ``publish_interval``
wall seconds between that odometry and the one before; ``applied`` 1 when the torques were in
time to be integrated over the next period; the disturbance pulse window [s] (nan: none)."""

WHEEL_JOINTS = ('left_wheel_joint', 'right_wheel_joint')
"""The simulated robot's wheel joints (the paper's left, turning toward +omega, first)."""

# The topics a run's analysis rebuilds its trace from (the trace builder's), and those that
# carry a std_msgs/Header whose stamp is the odometry's.
INNER_TOPICS = ('odom', 'reference', 'wheel_torques', 'smoothed_command', 'velocity_estimate',
                'disturbance_estimate', 'disturbance')
FORCE_TOPICS = ('wheel_torques', 'smoothed_command', 'velocity_estimate',
                'disturbance_estimate')
STATUS_TOPICS = ('lmpc_status', 'plant_status')


def message_class(type_name):
    """The installed message class of ``package/msg/Type``, or None when not installed."""
    package, namespace, name = type_name.split('/')
    try:
        return getattr(importlib.import_module(f'{package}.{namespace}'), name)
    except (ImportError, AttributeError, ValueError):
        return None


def recorded_qos(topic):
    """What the recorder asks of a topic's publishers: 'reliable', 'latched' or
    'best_effort'."""
    kind = TOPICS[topic].qos
    return {'latched': 'latched', 'clock': 'best_effort'}.get(kind, 'reliable')
