"""The nodes on a user's robot: stamps on another clock (the system-clock graph itself runs as
processes in test_launch.py), a robot that starts anywhere, a path of its own on the
trajectory topic, ~/start and ~/stop, a velocity-controlled robot, the effort-array output."""

import math

import numpy as np
import pytest

from conftest import CONFIG, InProcessGraph
from wmr_dualloop.core.metrics import compute_metrics
from wmr_dualloop.interfaces import LMPC_STATUS_FIELDS, REASON_CODES
from wmr_dualloop.core.stamps import StampGate, StampLimits
from wmr_dualloop.nodes import MessageFilter, qos, set_stamp

pytestmark = pytest.mark.ros


def merged(*parts):
    out = {}
    for part in parts:
        for node, values in part.items():
            out.setdefault(node, {}).update(values)
    return out


class FakeNode:
    """What MessageFilter uses of a node: use_sim_time and a logger that keeps the warnings."""

    def __init__(self, use_sim_time):
        self.warnings = []
        self._value = type('Parameter', (), {'value': use_sim_time})()

    def get_parameter(self, name):
        assert name == 'use_sim_time'
        return self._value

    def get_logger(self):
        return type('Logger', (), {'warning': lambda _, text, **_kw: self.warnings.append(text)})()


@pytest.mark.parametrize('sim_time, base, offset, fix', [
    (False, 1.8e9, 3.0, 'synchronise the two clocks'),   # two machines' clocks, 3 s apart
    (False, 0.0, 1.8e9, 'set use_sim_time:=true'),       # a simulator's stamps, a wall clock
    (True, 1.8e9, -1.8e9 + 5.0, 'set use_sim_time:=false'),
])
def test_stamps_on_another_clock_are_dropped_with_one_line_saying_what_to_set(
        sim_time, base, offset, fix):
    node = FakeNode(sim_time)
    drops = MessageFilter(node)
    gate = StampGate(StampLimits())
    stamps = base + 10.0 + 0.01 * np.arange(300)
    accepted = [drops.stamp('odometry', gate, int(s * 1e9), int((s + offset) * 1e9), node)[0]
                for s in stamps]
    assert not any(accepted)
    assert len(node.warnings) == 1 and fix in node.warnings[0], node.warnings
    assert sum(drops.counts().values()) == drops.dropped['odometry'] == 300


def test_a_backlog_within_the_limits_is_not_taken_for_another_clock():
    node = FakeNode(False)
    drops = MessageFilter(node)
    gate = StampGate(StampLimits())
    stamps = 1.8e9 + 0.01 * np.arange(6000)        # a minute of odometry
    # Every four seconds a 0.4 s backlog (a stalled process), in time between.
    lag = [0.4 if (s - 1.8e9) % 4.0 < 2.0 else 0.001 for s in stamps]
    accepted = [drops.stamp('odometry', gate, int(s * 1e9), int((s + d) * 1e9), node)[0]
                for s, d in zip(stamps, lag)]
    assert all(accepted) and not node.warnings


def eight(t):
    w = 2.0 * np.pi / 40.0
    return np.column_stack([2.0 * np.sin(w * t), 2.0 * np.sin(w * t) * np.cos(w * t)])


def path_message(points, stamps=None, frame='odom'):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    msg = Path()
    msg.header.frame_id = frame
    for i, (x, y) in enumerate(points):
        pose = PoseStamped()
        pose.header.frame_id = frame
        if stamps is not None:
            set_stamp(pose.header.stamp, int(round(stamps[i] * 1e9)))
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


class PathGraph:
    """The lockstep graph with ``trajectory.name: topic``, a path publisher in the observer."""

    def __init__(self, duration, plant=None, lmpc=None):
        from nav_msgs.msg import Path
        self.graph = InProcessGraph(extra=merged(
            {'lmpc': {'trajectory.name': 'topic', **(lmpc or {})},
             'plant_sim': {'trajectory.name': 'topic', 'duration': duration, 'start': 'pose',
                           'initial_pose': [0.05, -0.05, math.pi / 4], **(plant or {})}}))
        self.publisher = self.graph.observer.create_publisher(Path, 'trajectory', qos('latched'))

    def publish(self, msg):
        self.publisher.publish(msg)

    def rows(self):
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import Float64MultiArray
        data = [deserialize_message(raw, Float64MultiArray).data
                for topic, raw in self.graph.observer.received if topic == 'lmpc_status']
        return dict(zip(LMPC_STATUS_FIELDS, np.array(data).T))


def test_a_timed_path_on_the_topic_is_tracked_within_5_mm():
    t = np.arange(0.0, 40.0 + 1e-9, 0.1)
    paths = PathGraph(44.0)
    try:
        paths.publish(path_message(eight(t), stamps=t + 1.0))   # due from 1 s on
        assert paths.graph.run(44.0, timeout=300)
        trace = paths.graph.observer.builder().trace()
        lmpc = paths.graph.nodes['lmpc']
    finally:
        paths.graph.close()
    before = trace.time < 1.0
    assert np.all(trace.reference[before, 3] == 0.0)          # at rest before it is due
    metrics = compute_metrics(trace, window=(10.0, 41.0))
    assert metrics['rms_position_error_m'] < 0.005
    assert lmpc.state == 'done' and metrics['finished_at_s'] > 41.0
    assert np.abs(trace.state[-1, 3]) < 0.05                   # brought to rest at the end


def test_an_untimed_path_is_planned_within_the_bounds_and_a_new_one_replaces_it_smoothly():
    points = eight(np.arange(0.0, 40.0 + 1e-9, 0.5))
    paths = PathGraph(30.0)
    graph = paths.graph
    try:
        paths.publish(path_message(points))
        lmpc = graph.nodes['lmpc']
        assert graph.spin_until(lambda: (graph.observer.outer_stamp or 0) >= 12.0, timeout=120)
        # A bad path: refused with its pose, the running one goes on.
        paths.publish(path_message([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]]))
        assert graph.spin_until(lambda: lmpc.refused_paths == 1, timeout=30)
        running = lmpc.motion.trajectory
        # A new one (a circle from the robot's neighbourhood) replaces it.
        angle = np.linspace(0.0, 2 * np.pi, 60)[:-1]
        paths.publish(path_message(np.column_stack([np.cos(angle), np.sin(angle)]) * 0.8))
        assert graph.spin_until(lambda: lmpc.motion.trajectory is not running, timeout=30)
        assert graph.run(30.0, timeout=200)
        trace = graph.observer.builder().trace()
        rows = paths.rows()
    finally:
        graph.close()
    bounds = np.array([0.8, 1.0])
    commands = trace.outer_command
    assert np.all(np.abs(commands) <= bounds + 1e-9)
    assert np.all(np.abs(np.diff(commands, axis=0)) <= np.array([0.2, 0.5]) + 1e-9)
    reference = trace.reference[trace.time < 12.0]
    assert np.abs(reference[:, 3]).max() <= 0.5 and np.abs(reference[:, 4]).max() <= 1.0
    assert np.all(np.isfinite(rows['stamp']))


def test_on_request_waits_at_rest_for_start_and_stop_brings_it_to_rest():
    from std_srvs.srv import Trigger
    graph = InProcessGraph(extra={'lmpc': {'trajectory.start': 'on_request'},
                                  'plant_sim': {'duration': 12.0, 'initial_error': [0, 0, 0]}})
    try:
        node = graph.observer
        start = node.create_client(Trigger, '/lmpc/start')
        stop = node.create_client(Trigger, '/lmpc/stop')
        assert graph.spin_until(lambda: start.service_is_ready() and stop.service_is_ready(),
                                timeout=20)
        lmpc, plant = graph.nodes['lmpc'], graph.nodes['plant_sim']
        assert graph.spin_until(lambda: plant.step_index is not None
                                and plant.step_index >= 200, timeout=60)
        assert np.abs(plant.plant.state[3:]).max() < 0.01     # 2 s at rest, waiting
        assert lmpc.state == 'waiting'
        call = start.call_async(Trigger.Request())
        assert graph.spin_until(call.done, timeout=20) and call.result().success
        started = plant.step_index
        assert graph.spin_until(lambda: plant.step_index >= started + 300, timeout=60)
        assert plant.plant.state[3] > 0.1                     # moving on the rose
        call = stop.call_async(Trigger.Request())
        assert graph.spin_until(call.done, timeout=20) and call.result().success
        stopped = plant.step_index
        assert graph.spin_until(lambda: plant.step_index >= stopped + 400, timeout=60)
        assert np.abs(plant.plant.state[3:]).max() < 0.05    # at rest 4 s after ~/stop
        assert lmpc.state == 'waiting'
    finally:
        graph.close()


def test_a_velocity_controlled_robot_is_driven_by_the_lmpc_alone():
    graph = InProcessGraph(nodes=('lmpc', 'plant_sim'), extra={
        'lmpc': {'inner_timeout': 0.0},
        'plant_sim': {'robot': 'velocity', 'duration': 30.0, 'wait_for_drivers': 1}},
        remaps={'lmpc': ['-r', 'desired_velocity:=cmd_vel']})
    try:
        assert graph.run(30.0, timeout=200)
        trace = graph.observer.builder().trace()
    finally:
        graph.close()
    metrics = compute_metrics(trace, window=(10.0, 30.0))
    assert metrics['rms_position_error_m'] < 0.010
    assert np.all(np.isnan(trace.torques))


@pytest.mark.parametrize('names, order', [
    ({'effort_joints': ['right_wheel_joint', 'left_wheel_joint']}, slice(None, None, -1)),
    # joints alone: effort_joints follows it (a robot whose joints have other names).
    ({'joints': ['right_drive', 'left_drive']}, slice(None))], ids=['effort_joints', 'joints'])
def test_the_effort_array_carries_the_joint_state_torques_in_the_configured_order(
        names, order):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    efforts, joints = [], []
    graph = InProcessGraph(extra={'plant_sim': {'duration': 2.0}})
    second = None
    try:
        from conftest import _node_classes
        from wmr_dualloop.nodes.parameters import overrides_from_file
        second = _node_classes()['force_controller'](
            context=graph.context, parameter_overrides=overrides_from_file(
                CONFIG, 'force_controller', {
                    'mode': 'lockstep', 'use_sim_time': True, 'output': 'effort_array',
                    **names}),
            cli_args=['--ros-args', '-r', '__node:=effort_controller'])
        graph.executor.add_node(second)
        node = graph.observer
        node.create_subscription(Float64MultiArray, 'effort_commands',
                                 lambda m: efforts.append(list(m.data)), qos('command'))
        node.create_subscription(JointState, 'wheel_torques',
                                 lambda m: joints.append(list(m.effort)), qos('command'))
        assert graph.run(2.0)
    finally:
        if second is not None:
            graph.executor.remove_node(second)
            second.destroy_node()
        graph.close()
    count = min(len(efforts), len(joints))
    assert count > 150
    np.testing.assert_array_equal(np.array(efforts[:count])[:, order], np.array(joints[:count]))
    assert REASON_CODES['done'] == 9
