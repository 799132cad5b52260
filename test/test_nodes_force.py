"""The force controller node on its own: realtime answers, the bounded wait for the plan at an
outer instant, plans superseding bare desired velocities (its core Inbox: test_link.py)."""

import time

import numpy as np
import pytest

from conftest import InProcessGraph
from wmr_dualloop.core.grid import seconds_to_ns
from wmr_dualloop.nodes import qos, set_stamp
from wmr_dualloop.tools.graph import RunSettings

pytestmark = pytest.mark.ros
ON_THE_SYSTEM_CLOCK = RunSettings(mode='realtime', duration=0.0, clock='system')


def _force_graph(plan_wait):
    """The force controller alone in realtime mode, on simulated time that no /clock moves
    from 0 (the stamps its tests send are within its stamp limits of it)."""
    return InProcessGraph(nodes=('force_controller',), extra={'force_controller': {
        'mode': 'realtime', 'plan_wait': plan_wait, 'use_sim_time': True}})


@pytest.fixture
def force_alone():
    graph = _force_graph(1.0)
    yield graph
    graph.close()


def _publishers(graph):
    from nav_msgs.msg import Odometry
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    node = graph.observer
    odom = node.create_publisher(Odometry, 'odom', qos('state'))
    plan = node.create_publisher(MultiDOFJointTrajectory, 'desired_plan', qos('command'))
    assert graph.spin_until(lambda: odom.get_subscription_count() > 0
                            and plan.get_subscription_count() > 0, timeout=10)
    return odom, plan


def _odometry(t, v=0.1):
    from nav_msgs.msg import Odometry
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
    set_stamp(msg.header.stamp, seconds_to_ns(t))
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = v
    return msg


def _plan(t, rows):
    from geometry_msgs.msg import Twist
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
    msg = MultiDOFJointTrajectory()
    set_stamp(msg.header.stamp, seconds_to_ns(t))
    for j, (v, w) in enumerate(rows):
        point = MultiDOFJointTrajectoryPoint()
        point.velocities = [Twist()]
        point.velocities[0].linear.x, point.velocities[0].angular.z = v, w
        set_stamp(point.time_from_start, seconds_to_ns(0.2 * j))
        msg.points.append(point)
    return msg


def _answered(graph, t):
    return graph.observer.newest.get('wheel_torques', -1) >= seconds_to_ns(t)


def test_realtime_answer_waits_for_the_plan_at_an_outer_instant_but_not_longer(force_alone):
    # Events, not wall-clock windows: the odometry is held (the node's waiting answer), the
    # plan or the plan_wait timer releases it; what the answer followed is the outcome.
    graph = force_alone
    node = graph.nodes['force_controller']
    odom, plan = _publishers(graph)

    def held(t):
        waiting = node._waiting
        return waiting is not None and waiting[0] == seconds_to_ns(t)

    odom.publish(_odometry(0.2))                  # an outer instant, no plan yet
    assert graph.spin_until(lambda: held(0.2), timeout=10)
    assert not _answered(graph, 0.2)
    plan.publish(_plan(0.2, [(0.5, 0.1), (0.6, 0.1)]))
    assert graph.spin_until(lambda: _answered(graph, 0.2), timeout=10)
    assert node.controller.schedule.stamp == pytest.approx(0.2)   # the answer took the plan
    odom.publish(_odometry(0.21))                 # between outer instants: never held
    assert graph.spin_until(lambda: _answered(graph, 0.21) or held(0.21), timeout=10)
    assert _answered(graph, 0.21) and node._waiting is None
    odom.publish(_odometry(0.4))                  # the plan for 0.4 never comes
    assert graph.spin_until(lambda: held(0.4) or _answered(graph, 0.4), timeout=10)
    assert held(0.4) and not _answered(graph, 0.4)
    assert graph.spin_until(lambda: _answered(graph, 0.4), timeout=30)   # plan_wait: 1 s
    assert node._waiting is None
    assert node.controller.schedule.stamp == pytest.approx(0.2)   # on the plan it had


@pytest.mark.parametrize('frame, child', [('', ''), ('o', 'base_link'), ('odom', 'b'),
                                          ('odom_frame', 'base_footprint_x')])
def test_odometry_read_from_cdr_matches_rclpy(frame, child):
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from wmr_dualloop.nodes import quaternion_to_yaw, read_odometry, stamp_ns, yaw_to_quaternion
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = frame, child
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345_678_901
    msg.pose.pose.position.x, msg.pose.pose.position.y = 1.25, -3.5
    yaw_to_quaternion(msg.pose.pose.orientation, 2.9)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = 0.4, -0.7
    msg.twist.twist.linear.y = msg.twist.twist.angular.x = 9.0     # not to be read
    msg.pose.covariance[0] = msg.twist.covariance[35] = 5.0
    ns, pose, velocity, frame_id, child_frame_id = read_odometry(serialize_message(msg))
    assert (frame_id, child_frame_id) == (frame, child)
    assert ns == stamp_ns(msg.header.stamp) == 12_345_678_901
    assert pose == [1.25, -3.5, quaternion_to_yaw(msg.pose.pose.orientation)]
    assert velocity == [0.4, -0.7]


@pytest.fixture
def force_now():
    graph = _force_graph(0.0)
    yield graph
    graph.close()


def test_malformed_messages_are_dropped_counted_and_never_reach_a_torque(force_now):
    graph = force_now
    node = graph.nodes['force_controller']
    odom, plan = _publishers(graph)
    plan.publish(_plan(0.2, [(float('nan'), 0.1), (0.6, 0.1)]))
    odom.publish(_odometry(0.21, v=float('inf')))
    assert graph.spin_until(lambda: node.filter.dropped.get('odom', 0) == 1
                            and node.filter.dropped.get('desired_plan', 0) == 1, timeout=5)
    assert not _answered(graph, 0.21)
    assert node.controller.schedule.stamp is None or node.controller.schedule.stamp < 0.2
    plan.publish(_plan(0.2, [(0.5, 0.1), (0.6, 0.1)]))
    odom.publish(_odometry(0.22))
    assert graph.spin_until(lambda: _answered(graph, 0.22), timeout=5)
    odom.publish(_odometry(0.215))                    # a stamp going backwards
    assert graph.spin_until(lambda: node.filter.dropped.get('odom', 0) == 2, timeout=5)
    torques = node._torques.message.effort
    assert all(np.isfinite(torques)) and max(abs(t) for t in torques) <= 20.0


def test_the_plant_drops_malformed_torques():
    from sensor_msgs.msg import JointState
    graph = InProcessGraph(nodes=('plant_sim',))
    try:
        plant = graph.nodes['plant_sim']
        publisher = graph.observer.create_publisher(JointState, 'wheel_torques', qos('command'))
        assert graph.spin_until(lambda: plant.step_index is not None
                                and publisher.get_subscription_count() > 0, timeout=10)
        for names, effort in ((['left_wheel_joint'], [1.0]),
                              (['left_wheel_joint', 'right_wheel_joint'], [float('nan'), 0.0]),
                              (['right_wheel_joint', 'left_wheel_joint'], [1.0, 0.0])):
            msg = JointState(name=names, effort=effort)
            set_stamp(msg.header.stamp, 0)
            publisher.publish(msg)
        assert graph.spin_until(lambda: plant.filter.dropped.get('wheel_torques', 0) == 3,
                                timeout=5)
        assert plant.step_index == 0              # nothing was integrated
    finally:
        graph.close()


def test_the_realtime_plant_stops_applying_torques_that_stop_coming():
    from sensor_msgs.msg import JointState
    graph = InProcessGraph(nodes=('plant_sim',), extra={'plant_sim': {'mode': 'realtime'}})
    try:
        plant = graph.nodes['plant_sim']
        publisher = graph.observer.create_publisher(JointState, 'wheel_torques', qos('command'))
        assert graph.spin_until(lambda: plant.step_index is not None
                                and publisher.get_subscription_count() > 0, timeout=10)
        drive = plant._drive
        steps = []      # (stamp of the step, newest torques' stamp, braking) [ns]

        def recorded_drive():
            torques = drive()
            steps.append((plant._stamp(plant.step_index), plant._newest_ns,
                          plant.drive.braking))
            return torques
        plant._drive = recorded_drive

        def answer(seconds):
            """Answer every odometry for ``seconds``; the last stamp answered [s]."""
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                stamp = plant.step_index * plant.period
                msg = JointState(name=['left_wheel_joint', 'right_wheel_joint'],
                                 effort=[2.0, 1.0])
                set_stamp(msg.header.stamp, seconds_to_ns(stamp))
                publisher.publish(msg)
                graph.spin_until(lambda: False, timeout=0.005)
            return stamp
        answer(0.3)
        assert not plant.drive.braking
        np.testing.assert_array_equal(plant._applied, [2.0, 1.0])
        assert graph.spin_until(lambda: plant.drive.braking, timeout=2.0)
        # In simulated time, whatever the scheduler did: the first step more than the
        # torque_timeout (0.1 s) past the newest torques' stamp brakes, one period after it.
        released = max(i for i, step in enumerate(steps) if not step[2])
        onset, newest, _ = steps[released + 1]
        assert onset - newest == seconds_to_ns(0.11)
        assert np.all(np.sign(plant._applied) != np.sign([2.0, 1.0]))   # against the motion
        answer(0.1)
        assert not plant.drive.braking
        np.testing.assert_array_equal(plant._applied, [2.0, 1.0])
    finally:
        graph.close()


def test_the_outer_loop_drops_malformed_odometry():
    from nav_msgs.msg import Odometry
    # The odometry below is at the origin, 3 m from the rose's start: without the approach
    # phase the LMPC plans on it, and its solves are what this test counts.
    graph = InProcessGraph(nodes=('lmpc',), extra={'lmpc': {'mode': 'lockstep',
                                                            'approach.enabled': False}})
    try:
        lmpc = graph.nodes['lmpc']
        odom = graph.observer.create_publisher(Odometry, 'odom', qos('state'))
        assert graph.spin_until(lambda: odom.get_subscription_count() > 0, timeout=10)
        bad = _odometry(0.0)
        bad.pose.pose.position.x = float('nan')
        odom.publish(bad)
        odom.publish(_odometry(0.2))
        odom.publish(_odometry(0.1))              # backwards
        assert graph.spin_until(lambda: lmpc.filter.dropped.get('odom', 0) == 2, timeout=5)
        assert lmpc.motion.solves == 1            # only the good odometry at 0.2 s was used
    finally:
        graph.close()


def test_the_outer_loop_stops_commanding_motion_when_the_odometry_goes_stale():
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    from wmr_dualloop.interfaces import LMPC_STATUS_FIELDS, REASON_CODES
    from wmr_dualloop.nodes import stamp_ns
    # The odometry is at the origin, 3 m from the rose's start: the approach phase off, so
    # that the step after the gap is the LMPC's fresh plan.
    graph = InProcessGraph(nodes=('lmpc',), settings=ON_THE_SYSTEM_CLOCK, extra={'lmpc': {
        'odometry_timeout': 0.3, 'inner_timeout': 0.0, 'approach.enabled': False}})
    try:
        lmpc = graph.nodes['lmpc']
        odom = graph.observer.create_publisher(Odometry, 'odom', qos('state'))
        commands = []
        graph.observer.create_subscription(
            TwistStamped, 'desired_velocity', lambda m: commands.append(
                (stamp_ns(m.header.stamp), m.twist.linear.x, m.twist.angular.z)),
            qos('command'))
        assert graph.spin_until(lambda: odom.get_subscription_count() > 0, timeout=10)

        def feed(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                msg = _odometry(lmpc.get_clock().now().nanoseconds / 1e9, v=0.6)
                msg.twist.twist.angular.z = -0.45
                odom.publish(msg)
                graph.spin_until(lambda: False, timeout=0.05)

        def status_rows():
            rows = [deserialize_message(raw, Float64MultiArray).data
                    for topic, raw in graph.observer.received if topic == 'lmpc_status']
            return np.array(rows).reshape(-1, len(LMPC_STATUS_FIELDS))

        feed(0.6)
        moving = len(commands)
        assert moving >= 2 and lmpc.fault is None
        graph.spin_until(lambda: False, timeout=1.5)          # no odometry: stale by 0.3 s
        assert lmpc.fault == 'stale'
        column = dict(zip(LMPC_STATUS_FIELDS, status_rows().T))
        stale = column['reason_code'] == REASON_CODES['stale']
        assert 3 <= stale.sum() <= 9                          # one row every h = 0.2 s
        assert np.all(np.isnan(column['e_x'][stale]))
        assert np.all(column['odometry_age'][stale] > 0.3)
        stopping = np.array(commands[moving - 1:])
        assert np.all(np.diff(stopping[:, 0]) > 0)            # stamps keep increasing
        steps = np.abs(np.diff(stopping[:, 1:], axis=0))
        assert np.all(steps <= np.array([0.2, 0.5]) + 1e-12)  # within dv_max, domega_max
        np.testing.assert_array_equal(stopping[-3:, 1:], 0.0)  # at rest, and held there
        solves = lmpc.motion.solves
        feed(0.3)                                             # odometry is back
        assert lmpc.fault is None
        rows = status_rows()[stale.size:]
        rows = rows[np.argmax(rows[:, 2] != REASON_CODES['stale']):]   # a last stale tick
        column = dict(zip(LMPC_STATUS_FIELDS, rows.T))
        assert column['reason_code'][0] == REASON_CODES['start'] and column['solved'][0] == 1
        assert np.all(column['reason_code'] != REASON_CODES['stale'])
        assert lmpc.motion.solves > solves                    # counts go on across the gap
    finally:
        graph.close()
