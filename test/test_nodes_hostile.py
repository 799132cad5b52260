"""Hostile or odd messages into the real nodes: stamps far ahead, odometry in another frame,
the short and odd timed paths, an inner loop that dies; and how node processes leave (stop
signals at any moment of start-up, a broken parameter file)."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import CONFIG, InProcessGraph
from wmr_dualloop.core.grid import seconds_to_ns
from wmr_dualloop.nodes import qos, set_stamp
from wmr_dualloop.nodes.plan_message import plan_message

pytestmark = pytest.mark.ros

EPOCH_AHEAD = 2_000_000_000   # s: a stamp about 15 years ahead


def odometry(ns, frame='odom', child='base_link', v=0.1):
    from nav_msgs.msg import Odometry
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = frame, child
    set_stamp(msg.header.stamp, ns)
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = v
    return msg


def test_odometry_stamped_years_and_seconds_ahead_stops_nothing():
    from nav_msgs.msg import Odometry
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    duration = 3.0
    graph = InProcessGraph(extra={'plant_sim': {'duration': duration}})
    try:
        plant, force, lmpc = (graph.nodes[n] for n in ('plant_sim', 'force_controller', 'lmpc'))
        hostile = graph.observer.create_publisher(Odometry, 'odom', qos('state'))
        plans = graph.observer.create_publisher(MultiDOFJointTrajectory, 'desired_plan',
                                                qos('command'))
        assert graph.spin_until(lambda: (plant.step_index or 0) >= 100, timeout=60)
        at = plant.step_index * plant.period
        hostile.publish(odometry(EPOCH_AHEAD * 1_000_000_000))
        hostile.publish(odometry(seconds_to_ns(at + 20.0)))
        # A plan far ahead would be the newest: the schedule would refuse every real one.
        plans.publish(plan_message(EPOCH_AHEAD * 1_000_000_000, [[0.8, 1.0]], [0.0]))
        assert graph.run(duration, timeout=120)
        # Every odometry of the plant was answered (lockstep waits for each torque), the
        # LMPC decided at every outer instant, and only the two hostile ones were dropped.
        assert graph.observer.newest['wheel_torques'] == seconds_to_ns(duration)
        assert lmpc.decided_stamp == pytest.approx(duration)
        for node in (force, lmpc):
            values = node._health()[2]
            assert values['dropped_odom_ahead'] == 2
        assert lmpc.filter.dropped == {'odom': 2}, lmpc.filter.dropped
        assert force.filter.dropped == {'odom': 2, 'desired_plan': 1}, force.filter.dropped
        assert force.controller.observer.truncated == 0
        # The plan in use is the LMPC's last, not the hostile one.
        assert duration - 0.2 - 1e-9 <= force.controller.schedule.stamp <= duration + 1e-9
    finally:
        graph.close()


def force_alone():
    return InProcessGraph(nodes=('force_controller',), extra={'force_controller': {
        'mode': 'realtime', 'use_sim_time': True}})


def test_the_force_controller_drops_odometry_in_another_frame():
    from nav_msgs.msg import Odometry
    graph = force_alone()
    try:
        node = graph.nodes['force_controller']
        odom = graph.observer.create_publisher(Odometry, 'odom', qos('state'))
        assert graph.spin_until(lambda: odom.get_subscription_count() > 0, timeout=10)
        odom.publish(odometry(seconds_to_ns(0.01), frame='map', v=5.0))
        odom.publish(odometry(seconds_to_ns(0.02), child='base_footprint', v=5.0))
        assert graph.spin_until(lambda: node.filter.dropped.get('odom', 0) == 2, timeout=5)
        assert node._answered_ns is None                   # neither reached the controller
        odom.publish(odometry(seconds_to_ns(0.03)))
        assert graph.spin_until(lambda: node._answered_ns == seconds_to_ns(0.03), timeout=5)
        assert node._health()[2]['dropped_odom_frame'] == 2
        assert all(np.isfinite(node._torques.message.effort))
    finally:
        graph.close()


def test_in_realtime_a_stamp_20_s_ahead_does_not_make_the_real_ones_go_backwards():
    from nav_msgs.msg import Odometry
    graph = force_alone()
    try:
        node = graph.nodes['force_controller']
        odom = graph.observer.create_publisher(Odometry, 'odom', qos('state'))
        assert graph.spin_until(lambda: odom.get_subscription_count() > 0, timeout=10)
        odom.publish(odometry(seconds_to_ns(0.01)))
        odom.publish(odometry(seconds_to_ns(20.02)))
        odom.publish(odometry(EPOCH_AHEAD * 1_000_000_000))
        for k in range(2, 30):
            odom.publish(odometry(seconds_to_ns(0.01 * k)))
        assert graph.spin_until(lambda: node._answered_ns == seconds_to_ns(0.29), timeout=10)
        assert node.filter.dropped == {'odom': 2} and node.filter.kinds == {('odom', 'ahead'): 2}
        assert node.controller.observer.truncated == 0
    finally:
        graph.close()


def path_message(points, stamps=None, header=0.0):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    msg = Path()
    msg.header.frame_id = 'odom'
    set_stamp(msg.header.stamp, seconds_to_ns(header))
    for i, (x, y) in enumerate(points):
        pose = PoseStamped()
        pose.header.frame_id = 'odom'
        if stamps is not None:
            set_stamp(pose.header.stamp, seconds_to_ns(stamps[i]))
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def test_short_and_oddly_stamped_paths_are_refused_or_tracked_and_never_crash_the_lmpc():
    from nav_msgs.msg import Odometry, Path
    from rosgraph_msgs.msg import Clock
    graph = InProcessGraph(nodes=('lmpc',), extra={'lmpc': {
        'mode': 'lockstep', 'trajectory.name': 'topic'}})
    try:
        lmpc = graph.nodes['lmpc']
        odom = graph.observer.create_publisher(Odometry, 'odom', qos('state'))
        ticks = graph.observer.create_publisher(Clock, '/clock', qos('clock'))
        paths = graph.observer.create_publisher(Path, 'trajectory', qos('latched'))
        assert graph.spin_until(lambda: odom.get_subscription_count() > 0
                                and paths.get_subscription_count() > 0, timeout=10)
        clock = [0.0]

        def advance(seconds):
            end = clock[0] + seconds
            while clock[0] < end - 1e-9:
                clock[0] = round(clock[0] + 0.01, 2)
                tick = Clock()
                set_stamp(tick.clock, seconds_to_ns(clock[0]))
                ticks.publish(tick)
                odom.publish(odometry(seconds_to_ns(clock[0])))
                assert graph.spin_until(lambda: lmpc._latest is not None
                                        and lmpc._latest[0] == seconds_to_ns(clock[0]),
                                        timeout=5)

        advance(0.2)
        ten = np.column_stack([np.linspace(0.0, 2.0, 11), np.zeros(11)])
        cases = [
            (path_message(ten[:1], [3.0]), 'refused'),                   # one pose
            (path_message(ten[:2], [3.0, 5.0]), 'tracked'),              # two
            (path_message(ten[:3], [6.0, 7.0, 8.0]), 'tracked'),         # three
            (path_message(ten[:3], [9.0, 9.0, 10.0]), 'refused'),        # duplicate stamps
            (path_message(ten, np.arange(2.0, 12.1, 1.0)), 'tracked'),   # 2 ... 12 s, header 0
        ]
        for message, outcome in cases:
            refused, trajectory = lmpc.refused_paths, lmpc.motion.trajectory
            paths.publish(message)
            assert graph.spin_until(lambda: lmpc.refused_paths > refused
                                    or lmpc.motion.trajectory is not trajectory, timeout=10)
            assert (lmpc.refused_paths > refused) == (outcome == 'refused'), message
            advance(0.4)
        advance(20.0 - clock[0])
        # Poses stamped 2 ... 12 s, header 0, arriving at 20 s: all due before the start.
        refused = lmpc.refused_paths
        paths.publish(path_message(ten, np.arange(2.0, 12.1, 1.0)))
        assert graph.spin_until(lambda: lmpc.refused_paths == refused + 1, timeout=10)
        advance(0.4)
        assert lmpc.state != 'waiting' and lmpc.decided_stamp == pytest.approx(clock[0])
    finally:
        graph.close()


def test_an_inner_loop_outage_is_one_state_and_the_command_does_not_flip():
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    graph = InProcessGraph(nodes=('lmpc',), extra={'lmpc': {
        'mode': 'realtime', 'use_sim_time': False, 'inner_timeout': 0.5}})
    try:
        lmpc = graph.nodes['lmpc']
        changes = []
        log = lmpc._log
        lmpc._log = lambda transitions: (changes.extend(transitions), log(transitions))
        odom = graph.observer.create_publisher(Odometry, 'odom', qos('state'))
        estimate = graph.observer.create_publisher(TwistStamped, 'velocity_estimate',
                                                   qos('state'))
        commands = []
        graph.observer.create_subscription(
            TwistStamped, 'desired_velocity',
            lambda m: commands.append((time.monotonic(), m.twist.linear.x)), qos('command'))
        assert graph.spin_until(lambda: odom.get_subscription_count() > 0
                                and estimate.get_subscription_count() > 0, timeout=10)

        def feed(seconds, inner_alive):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                now = lmpc.get_clock().now().nanoseconds
                odom.publish(odometry(now, v=0.3))
                if inner_alive:
                    msg = TwistStamped()
                    set_stamp(msg.header.stamp, now)
                    estimate.publish(msg)
                graph.spin_until(lambda: False, timeout=0.01)

        feed(1.0, True)
        assert lmpc.fault is None and not changes
        died = time.monotonic()
        feed(4.0, False)                                      # the inner loop is dead
        assert [(c.started, c.fault) for c in changes] == [(True, 'inner_silent')]
        resting = [v for t, v in commands if t > died + 1.0]
        assert len(resting) >= 10
        # Brought to rest within the increment bounds and held: never commanding again.
        assert np.all(np.abs(np.diff(resting)) <= 0.2 + 1e-9)
        assert np.all(np.abs(resting[-5:]) < 1e-9), resting
        assert np.all(np.diff(np.abs(resting)) <= 1e-9), resting
        feed(1.0, True)                                       # it comes back
        assert [(c.started, c.fault) for c in changes] == [(True, 'inner_silent'),
                                                           (False, 'inner_silent')]
        assert lmpc.fault is None
    finally:
        graph.close()


# -- processes -------------------------------------------------------------------------------

NODES = ('lmpc_node', 'force_controller_node', 'plant_sim_node')


def node_process(name, env, *args):
    return subprocess.Popen([sys.executable, '-m', 'wmr_dualloop.nodes.executable', name,
                             '--ros-args', *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, process_group=0)


@pytest.mark.slow
def test_a_stop_signal_at_any_moment_of_start_up_exits_cleanly_within_a_second(ros_env):
    # From 0.3 s: before, the interpreter may still be importing its site module (its venv's
    # .pth files), before any of the package's code runs, and prints KeyboardInterrupt there.
    results = []
    for attempt, delay in enumerate((0.3, 0.45, 0.6, 0.8, 1.0, 1.3, 1.8, 2.5)):
        for name in NODES:
            number = signal.SIGINT if (attempt + len(name)) % 2 else signal.SIGTERM
            process = node_process(name, ros_env, '--params-file', CONFIG)
            try:
                time.sleep(delay)
                sent = time.monotonic()
                process.send_signal(number)
                output, _ = process.communicate(timeout=10)
                took = time.monotonic() - sent
            finally:
                if process.poll() is None:
                    os.killpg(process.pid, signal.SIGKILL)
                    process.wait()
            results.append((name, delay, number, process.returncode, took))
            assert process.returncode in (0, 130), (name, delay, output)
            assert 'Traceback' not in output and 'FATAL' not in output, (name, delay, output)
            assert took < 1.0 + 0.5, (name, delay, took)    # 1 s, with scheduler slack
    print('worst exit after the signal: %.2f s' % max(r[-1] for r in results))


@pytest.mark.parametrize('content', [None, '/**:\n  ros__parameters: [1, 2\n', '- 1\n- 2\n'])
def test_a_missing_or_broken_parameter_file_is_one_line_and_exit_2(ros_env, tmp_path, content):
    path = tmp_path / 'params.yaml'
    if content is not None:
        path.write_text(content)
    process = node_process('force_controller_node', ros_env, '--params-file', str(path))
    output, _ = process.communicate(timeout=60)
    assert process.returncode == 2, output
    lines = [line for line in output.splitlines() if line.strip()]
    assert len(lines) == 1 and str(path) in lines[0], output
    assert 'Traceback' not in output
