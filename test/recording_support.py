"""Shared pieces of the recording and analysis tests.

Sample messages of every graph type, a ROS context on a test's own domain, a bounded wait,
the wire bytes of messages and the messages of a headless run.
"""

import contextlib
import os

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from conftest import spin_until, unique_domain_id
from wmr_dualloop.recording import GRAPH_TOPICS

TYPES = {
    'nav_msgs/msg/Odometry': Odometry, 'geometry_msgs/msg/TwistStamped': TwistStamped,
    'sensor_msgs/msg/JointState': JointState, 'rosgraph_msgs/msg/Clock': Clock,
    'nav_msgs/msg/Path': Path, 'std_msgs/msg/Float64MultiArray': Float64MultiArray,
    'geometry_msgs/msg/AccelStamped': AccelStamped,
    'trajectory_msgs/msg/MultiDOFJointTrajectory': MultiDOFJointTrajectory,
    'diagnostic_msgs/msg/DiagnosticArray': DiagnosticArray,
}


def stamp(k, period=0.01):
    nanoseconds = int(round(k * period * 1e9))
    return Time(sec=nanoseconds // 10 ** 9, nanosec=nanoseconds % 10 ** 9)


def sample_message(topic, k):
    """Return a message of ``topic``'s graph type whose content depends on ``k``."""
    cls = TYPES[GRAPH_TOPICS[topic][0]]
    msg = cls()
    if cls is Clock:
        msg.clock = stamp(k)
        return msg
    if cls is Float64MultiArray:
        msg.layout.dim = [MultiArrayDimension(label='stamp,solved,deviation', size=3,
                                              stride=3)]
        msg.data = [k * 0.01, float(k % 2), 1e-3 * k]
        return msg
    msg.header.stamp = stamp(k)
    msg.header.frame_id = 'odom'
    if cls is DiagnosticArray:
        msg.status = [DiagnosticStatus(level=bytes([k % 3]), name='/lmpc', message=f'k {k}',
                                       values=[KeyValue(key='k', value=str(k))])]
    elif cls is Odometry:
        msg.child_frame_id = 'base_link'
        msg.pose.pose.position.x = 0.01 * k
        msg.pose.pose.orientation.z = 0.001 * k
        msg.pose.pose.orientation.w = 1.0
        msg.pose.covariance[0] = 1e-6 * k
        msg.twist.twist.linear.x = 0.5 + 1e-4 * k
    elif cls is TwistStamped:
        msg.twist.linear.x = 0.3 + 1e-3 * k
        msg.twist.angular.z = -1e-3 * k
    elif cls is AccelStamped:
        msg.accel.linear.x = 0.1 * k
        msg.accel.angular.z = -0.2 * k
    elif cls is JointState:
        msg.name = ['left_wheel_joint', 'right_wheel_joint']
        msg.effort = [0.1 * k, -0.1 * k]
    elif cls is MultiDOFJointTrajectory:
        msg.joint_names = ['base']
        msg.points = [MultiDOFJointTrajectoryPoint() for _ in range(2)]
        for i, point in enumerate(msg.points):
            point.time_from_start.sec = i
            point.velocities = [TwistStamped().twist]
            point.velocities[0].linear.x = 0.1 * (k + i)
    elif cls is Path:
        msg.poses = [PoseStamped() for _ in range(3)]
        for i, pose in enumerate(msg.poses):
            pose.header.stamp = stamp(i)
            pose.pose.position.x = float(i + k)
    elif cls is DiagnosticArray:
        msg.status = [DiagnosticStatus(level=DiagnosticStatus.WARN if k % 2 else
                                       DiagnosticStatus.OK, name='sample', message=f'k = {k}',
                                       values=[KeyValue(key='k', value=str(k))])]
    return msg


@contextlib.contextmanager
def ros_context(domain_id=None):
    """Yield a fresh initialised :class:`Context` on ``domain_id`` (default: one of its own),
    with an executor."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = Context()
    rclpy.init(context=context,
               domain_id=unique_domain_id() if domain_id is None else domain_id)
    executor = SingleThreadedExecutor(context=context)
    try:
        yield context, executor
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def wire_bytes(messages, timeout=20.0, batch=2000):
    """Return the CDR bytes of ``messages`` as a raw subscriber receives them.

    ``messages`` is a list of ``(relative topic, msg)``, published and taken through the
    middleware, in order per topic.

    (``rclpy.serialization.serialize_message`` may append uninitialised bytes past the end of
    the CDR data, which other readers reject; the wire carries exactly the CDR data.)
    """
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    topics = sorted({t for t, _ in messages})
    received = {t: [] for t in topics}
    with ros_context() as (context, executor):
        node = Node('wire_bytes', context=context)
        executor.add_node(node)
        qos = QoSProfile(depth=min(batch, len(messages)) + 1)
        publishers = {}
        for topic in topics:
            cls = TYPES[GRAPH_TOPICS[topic][0]]
            name = 'wire/' + topic.strip('/')
            publishers[topic] = node.create_publisher(cls, name, qos)
            node.create_subscription(cls, name, received[topic].append, qos, raw=True)
        assert spin_until(executor, lambda: all(
            p.get_subscription_count() for p in publishers.values()), timeout)
        for start in range(0, len(messages), batch):
            for topic, msg in messages[start:start + batch]:
                publishers[topic].publish(msg)
            done = min(start + batch, len(messages))
            assert spin_until(executor, lambda: sum(map(len, received.values())) == done,
                              timeout)
        node.destroy_node()
    cursors = {t: iter(v) for t, v in received.items()}
    return [next(cursors[t]) for t, _ in messages]


def _quaternion(msg_pose, yaw):
    import math
    msg_pose.orientation.z = math.sin(yaw / 2.0)
    msg_pose.orientation.w = math.cos(yaw / 2.0)


def _status(fields, values):
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=','.join(fields), size=len(fields),
                                          stride=len(fields))]
    msg.data = [float(values.get(f, 0.0)) for f in fields]
    return msg


def trace_messages(trace):
    """Return the graph's messages of a core :class:`Trace`.

    They come in the order the nodes publish them within each inner period, with the
    stamps and status fields of :mod:`wmr_dualloop.nodes`: an in-process stand-in for the
    ROS graph.
    """
    import math

    from wmr_dualloop.interfaces import LMPC_STATUS_FIELDS, PLANT_STATUS_FIELDS
    period = float(trace.time[1] - trace.time[0])
    outer = {int(round(t / period)): i for i, t in enumerate(trace.outer_time)}
    pulse = trace.pulse_window or (math.nan, math.nan)
    solves = 0
    out = [('reference_path', sample_message('reference_path', 0))]
    for j, t in enumerate(trace.time):
        when = stamp(j, period)
        out.append(('/clock', Clock(clock=when)))
        for topic, row in (('odom', trace.state[j]), ('reference', trace.reference[j])):
            msg = Odometry()
            msg.header.stamp, msg.header.frame_id, msg.child_frame_id = when, 'odom', 'base_link'
            msg.pose.pose.position.x, msg.pose.pose.position.y = float(row[0]), float(row[1])
            _quaternion(msg.pose.pose, float(row[2]))
            msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(row[3]), float(row[4])
            out.append((topic, msg))
        if j in outer:
            i = outer[j]
            solved = bool(trace.solved[i])
            solves += solved
            e_x, e_y, e_theta = map(float, trace.outer_error[i])
            v_c, omega_c = map(float, trace.outer_command[i])
            out.append(('lmpc_status', _status(LMPC_STATUS_FIELDS, dict(
                stamp=float(t), solved=float(solved), step_time=float(trace.step_time[i]),
                solve_time=float(trace.solve_time[i]) if solved else math.nan,
                solves=float(solves), e_x=e_x, e_y=e_y, e_theta=e_theta, v_c=v_c,
                omega_c=omega_c))))
            desired = TwistStamped()
            desired.header.stamp = when
            desired.twist.linear.x, desired.twist.angular.z = v_c, omega_c
            out.append(('desired_velocity', desired))
        for topic, values in (('smoothed_command', trace.command[j]),
                              ('velocity_estimate', trace.estimate[j, 0::2])):
            msg = TwistStamped()
            msg.header.stamp = when
            msg.twist.linear.x, msg.twist.angular.z = map(float, values)
            out.append((topic, msg))
        for topic, values in (('disturbance_estimate', trace.estimate[j, 1::2]),
                              ('disturbance', trace.disturbance[j])):
            msg = AccelStamped()
            msg.header.stamp = when
            msg.accel.linear.x, msg.accel.angular.z = map(float, values)
            out.append((topic, msg))
        torques = JointState()
        torques.header.stamp = when
        torques.name = ['left_wheel_joint', 'right_wheel_joint']
        torques.effort = [float(x) for x in trace.torques[j]]
        out.append(('wheel_torques', torques))
        out.append(('plant_status', _status(PLANT_STATUS_FIELDS, dict(
            stamp=float(t), applied=1.0, pulse_start=pulse[0], pulse_end=pulse[1]))))
    return out


def write_recording(path, messages, metadata=None, namespace=''):
    """Record ``messages`` (``(relative topic, msg)``) to ``path`` with :class:`Recorder`.

    The bytes are those received from the middleware; log times are 100 us apart.
    """
    from wmr_dualloop.recording.writer import Recorder
    data = wire_bytes(messages)
    record = {'namespace': namespace, **(metadata or {})}
    with Recorder(path, metadata=record) as recorder:
        for topic in dict.fromkeys(t for t, _ in messages):
            recorder.add_topic(namespace + '/' + topic.lstrip('/') if topic != '/clock'
                               else topic, GRAPH_TOPICS[topic][0], [])
        for i, ((topic, _), raw) in enumerate(zip(messages, data)):
            name = namespace + '/' + topic.lstrip('/') if topic != '/clock' else topic
            recorder.write(name, raw, 10 ** 18 + i * 10 ** 5)
