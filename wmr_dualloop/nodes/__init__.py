"""The ROS 2 graph: ``lmpc`` (outer loop), ``force_controller`` (inner loop), ``plant_sim``.

One node class per module, each with its ``main``; the control laws are the core's, the nodes
only convert messages to numpy arrays and back and call ``step``. This module holds what the
nodes, the launcher and the trace builder share, without importing rclpy at module level (the
trace builder also serves recordings read without ROS): topic names, the field names of the
two status arrays, stamp and yaw conversions, and (importing rclpy when called) the QoS
profiles and the executor.

Topics (relative, so ``-r __ns:=/robot1`` moves them; ``/clock`` is absolute):

=======================  ==========================  ==============================  ========
topic                    type                        publisher -> subscribers        QoS
=======================  ==========================  ==============================  ========
``odom``                 nav_msgs/Odometry           plant_sim -> lmpc, force        state
``desired_velocity``     geometry_msgs/TwistStamped  lmpc -> force_controller        command
``desired_plan``         trajectory_msgs/            lmpc -> force_controller        command
                         MultiDOFJointTrajectory
``wheel_torques``        sensor_msgs/JointState      force_controller -> plant_sim   command
``reference``            nav_msgs/Odometry           lmpc                            state
``reference_path``       nav_msgs/Path               lmpc (once, at start)           latched
``lmpc_status``          std_msgs/Float64MultiArray  lmpc, every outer step          state
``velocity_estimate``    geometry_msgs/TwistStamped  force_controller                state
``disturbance_estimate`` geometry_msgs/AccelStamped  force_controller                state
``smoothed_command``     geometry_msgs/TwistStamped  force_controller                state
``disturbance``          geometry_msgs/AccelStamped  plant_sim                       state
``plant_status``         std_msgs/Float64MultiArray  plant_sim, per answered odom    state
``/clock``               rosgraph_msgs/Clock         plant_sim (``publish_clock``)   clock
=======================  ==========================  ==============================  ========

Every inner-rate message carries the stamp of the odometry it belongs to, every outer-rate one
the stamp of the odometry it was computed from, so a recording can be re-aligned exactly.
"""

import math
import os
import struct

from ..core.motion_controller import REASONS

LMPC_STATUS_FIELDS = ('stamp', 'solved', 'reason_code', 'steps_since_solve', 'deviation',
                      'threshold', 'step_time', 'solve_time', 'solves', 'failures', 'e_x',
                      'e_y', 'e_theta', 'v_c', 'omega_c', 'overruns', 'odometry_age')
"""Fields of ``lmpc_status`` (``layout.dim[0].label`` joins them with ','); times in s,
``solve_time`` nan when the step did not solve, ``reason_code`` indexes :data:`REASON_CODES`,
``odometry_age`` the age of the odometry the step used, in the node's time (nan in lockstep).
A ``stale`` row (no odometry for ``odometry_timeout``) is stamped with the node's clock and
has nan errors."""

REASON_CODES = {name: code for code, name in enumerate(REASONS)}
"""``reason`` of a motion step -> its code in ``lmpc_status`` (0 stored, 1 start, 2 periodic,
3 exhausted, 4 deviation, 5 fallback, 6 overrun, 7 stale)."""

PLANT_STATUS_FIELDS = ('stamp', 'latency', 'arrival_interval', 'publish_interval', 'applied',
                       'pulse_start', 'pulse_end')
"""Fields of ``plant_status``, one message per ``wheel_torques`` received for an odometry
stamp: ``latency`` wall seconds from publishing that odometry to receiving its torques;
``arrival_interval`` wall seconds since the previous torques arrived; ``publish_interval``
wall seconds between that odometry and the one before; ``applied`` 1 when the torques were in
time to be integrated over the next period; the disturbance pulse window [s] (nan: none)."""

WHEEL_JOINTS = ('left_wheel_joint', 'right_wheel_joint')


class MessageFilter:
    """Counts and logs (throttled) the messages a node drops as malformed, so that none of them
    reaches a control law: ``check(what, ok, why)`` returns ``ok``."""

    def __init__(self, node, throttle=5.0):
        self._logger = node.get_logger()
        self._throttle = throttle
        self.dropped = {}

    def check(self, what, ok, why):
        """Count and log ``what`` as dropped for ``why`` unless ``ok``; return ``ok``."""
        if not ok:
            self.dropped[what] = self.dropped.get(what, 0) + 1
            self._logger.warning(f'dropped {what}: {why} ({self.dropped[what]} so far)',
                                 throttle_duration_sec=self._throttle)
        return ok


def finite(values):
    """Whether every number in ``values`` is finite."""
    return all(math.isfinite(v) for v in values)


def seconds_to_ns(t):
    """Simulated time [s] -> integer nanoseconds."""
    return int(round(t * 1e9))


def stamp_ns(stamp):
    """``builtin_interfaces/Time`` -> integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def stamp_seconds(stamp):
    """``builtin_interfaces/Time`` -> seconds (float)."""
    return stamp_ns(stamp) / 1e9


def set_stamp(stamp, ns):
    """Write integer nanoseconds into a ``builtin_interfaces/Time`` (or Duration)."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def yaw_to_quaternion(quaternion, yaw):
    """Write the rotation by ``yaw`` about z into a ``geometry_msgs/Quaternion``."""
    quaternion.x = quaternion.y = 0.0
    quaternion.z = math.sin(0.5 * yaw)
    quaternion.w = math.cos(0.5 * yaw)


def quaternion_to_yaw(q):
    """Yaw [rad] in (-pi, pi] of a ``geometry_msgs/Quaternion``."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


_CDR_KINDS = {b'\x00\x00': '>', b'\x00\x01': '<'}   # plain CDR, big / little endian


def read_odometry(raw):
    """``(stamp_ns, [x, y, theta], [v, omega])`` of a serialized nav_msgs/Odometry.

    The controllers read only these five numbers of each odometry message; taking them from
    the CDR bytes at their offsets costs a few microseconds where building the Python message
    (two 36-element covariance arrays) costs about sixty, and it is on the inner loop's
    critical path. Any other encapsulation falls back to rclpy's deserialisation.
    """
    order = _CDR_KINDS.get(raw[:2])
    if order is None:
        from nav_msgs.msg import Odometry
        from rclpy.serialization import deserialize_message
        msg = deserialize_message(raw, Odometry)
        pose, twist = msg.pose.pose, msg.twist.twist
        return (stamp_ns(msg.header.stamp),
                [pose.position.x, pose.position.y, quaternion_to_yaw(pose.orientation)],
                [twist.linear.x, twist.angular.z])
    # Offsets count from the end of the 4-byte encapsulation header; the header's stamp and
    # frame_id, then child_frame_id (strings: uint32 length with the NUL, aligned to 4), then
    # pose.pose (7 doubles, aligned to 8), pose.covariance (36), twist.twist (6), ...
    sec, nanosec, length = struct.unpack_from(order + 'iII', raw, 4)
    offset = (12 + length + 3) & ~3
    (length,) = struct.unpack_from(order + 'I', raw, 4 + offset)
    offset = (offset + 4 + length + 7) & ~7
    x, y, _, qx, qy, qz, qw = struct.unpack_from(order + '7d', raw, 4 + offset)
    v, = struct.unpack_from(order + 'd', raw, 4 + offset + 344)
    omega, = struct.unpack_from(order + 'd', raw, 4 + offset + 384)
    theta = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return sec * 1_000_000_000 + nanosec, [x, y, theta], [v, omega]


def qos(kind):
    """The QoS profile of a kind of topic (rclpy imported here).

    - ``command``: reliable, keep last 10, volatile: lockstep needs every desired velocity,
      plan and torque message; 10 covers a burst without blocking the publisher;
    - ``state``: reliable, keep last 100, volatile, for odometry and the published estimates
      and status: the lmpc node answers every odometry with its reference but may fall up to
      an outer period (20 samples) behind the plant in lockstep, and a recording must see
      every sample;
    - ``latched``: reliable, transient local, depth 1, for ``reference_path``, published once;
    - ``clock``: best effort, depth 1, the profile of rclpy's own ``/clock`` subscription;
    - ``observer``: reliable, keep last 10000, for the launcher's subscriptions, whose reader
      must not drop samples while its thread is busy.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    reliable = dict(history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
    if kind == 'command':
        return QoSProfile(depth=10, **reliable)
    if kind == 'state':
        return QoSProfile(depth=100, **reliable)
    if kind == 'observer':
        return QoSProfile(depth=10000, **reliable)
    if kind == 'latched':
        return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    if kind == 'clock':
        return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.BEST_EFFORT)
    raise ValueError(f'unknown QoS kind {kind!r}')


def make_executor(context=None):
    """The executor the node processes spin: rclpy's EventsExecutor (about twice as fast
    per message here) unless ``WMR_EXECUTOR=single`` asks for the SingleThreadedExecutor."""
    choice = os.environ.get('WMR_EXECUTOR', 'events')
    if choice == 'events':
        try:
            from rclpy.experimental.events_executor import EventsExecutor
        except ImportError:
            pass
        else:
            return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


def spin(executor, context=None):
    """Spin until the context shuts down (SIGINT, SIGTERM), then raise
    ExternalShutdownException. The waits are bounded so the EventsExecutor, whose ``spin``
    does not return on a signal, notices the shutdown."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.task import Future
    never = Future()
    while rclpy.ok(context=context):
        executor.spin_until_future_complete(never, timeout_sec=0.25)
    raise ExternalShutdownException()


def main_loop(node_class, args=None):
    """``main`` of a node executable, the Jazzy ``composed.py`` pattern: init, build the node,
    spin in ``try``, stop on KeyboardInterrupt or ExternalShutdownException (SIGINT/SIGTERM
    arrive as the latter: a normal stop, exit 0), destroy the node, ``try_shutdown``.

    A configuration error ends the process with status 2 and one line naming the parameter.
    """
    import sys

    import rclpy
    from rclpy.executors import ExternalShutdownException

    from ..core.errors import ConfigError
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        executor = make_executor()
        executor.add_node(node)
        try:
            spin(executor)
        finally:
            executor.shutdown()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigError as exc:
        sys.stderr.write(f'[{node_class.NODE_NAME}] configuration error: {exc}\n')
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
