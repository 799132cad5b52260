"""``recorder_node``: raw subscriptions with the publishers' QoS, namespaces, clean stops and a
real SIGKILL followed by ``wmr-analyze --recover``."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from recorder_process import (RecorderProcessError, start_recorder_process,
                              stop_recorder_process, wait_for_recorder)
from conftest import domain_env, spin_until, unique_domain_id
from recording_support import TYPES, ros_context, sample_message
from rosbags.highlevel import AnyReader

from wmr_dualloop.nodes.recorder_node import RecorderNode, TopicRecorder, run_metadata
from wmr_dualloop.recording import GRAPH_TOPICS

pytestmark = pytest.mark.ros

ROOT = os.path.join(os.path.dirname(__file__), '..')
PAPER = os.path.join(ROOT, 'config', 'paper.yaml')
NS = '/recording_test'     # keeps any other graph on the same domain out of these recordings


def summary_of(path):
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        messages = [(c.topic, deserialize_message(m.data, TYPES[s.name]))
                    for s, c, m in reader.iter_messages(log_time_order=False)]
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return summary, messages, metadata


def recorder_node(context, path, namespace=None, **parameters):
    overrides = [Parameter('output', value=str(path))]
    overrides += [Parameter(k, value=v) for k, v in parameters.items()]
    return RecorderNode(context=context, parameter_overrides=overrides,
                        **({'namespace': namespace} if namespace else {}))


def test_in_process_recording_is_the_published_messages_with_their_qos(tmp_path):
    path = tmp_path / 'run.mcap'
    with ros_context() as (context, executor):
        source = Node('source', namespace='/robot1', context=context)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        path_pub = source.create_publisher(TYPES['nav_msgs/msg/Path'], 'reference_path',
                                           latched)
        path_msg = sample_message('reference_path', 4)
        path_pub.publish(path_msg)                 # before the recorder exists
        odom = source.create_publisher(TYPES['nav_msgs/msg/Odometry'], 'odom', 10)
        status = source.create_publisher(TYPES['std_msgs/msg/Float64MultiArray'],
                                         'lmpc_status', QoSProfile(
                                             depth=5,
                                             reliability=ReliabilityPolicy.BEST_EFFORT))
        recorder = recorder_node(context, path, namespace='/robot1', config=PAPER,
                                 metadata=['controller=lmpc-triggered'],
                                 topics=['odom', 'reference_path', 'lmpc_status', '/clock'])
        executor.add_node(source)
        executor.add_node(recorder)
        assert spin_until(executor, lambda: odom.get_subscription_count() and
                          status.get_subscription_count(), 15.0)
        assert spin_until(executor, lambda: recorder.recorder.topic_counts().get(
            '/robot1/reference_path'), 15.0), 'latched message not received'
        sent = []
        for k in range(50):
            for topic, publisher in (('odom', odom), ('lmpc_status', status)):
                msg = sample_message(topic, k)
                publisher.publish(msg)
                sent.append(('/robot1/' + topic, msg))
            executor.spin_once(timeout_sec=0.0)
        assert spin_until(executor, lambda: sum(recorder.recorder.topic_counts().values())
                          == len(sent) + 1, 10.0)
        assert recorder.pending_topics() == []           # known types: subscribed at once
        assert not recorder.recorder.has_topic('/clock')  # never published: no channel
        recorder.destroy_node()
        source.destroy_node()
    summary, messages, metadata = summary_of(path)
    assert messages[0] == ('/robot1/reference_path', path_msg)
    for topic in ('/robot1/odom', '/robot1/lmpc_status'):   # in order within each topic
        assert [m for t, m in messages if t == topic] == [m for t, m in sent if t == topic]
    assert len(messages) == len(sent) + 1
    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == {'/robot1/odom', '/robot1/reference_path', '/robot1/lmpc_status'}
    offered = {t: yaml.safe_load(c.metadata['offered_qos_profiles'])
               for t, c in channels.items()}
    assert offered['/robot1/reference_path'][0]['durability'] == 'transient_local'
    assert offered['/robot1/lmpc_status'][0]['reliability'] == 'best_effort'
    assert offered['/robot1/odom'][0]['reliability'] == 'reliable'
    assert all(len(v) == 1 for v in offered.values())
    record = metadata['wmr_dualloop']
    assert record['namespace'] == '/robot1' and record['controller'] == 'lmpc-triggered'
    with open(PAPER, encoding='utf-8') as stream:
        assert record['config_yaml'] == stream.read()


def test_topic_recorder_records_what_a_node_already_receives(tmp_path):
    """The launcher's wiring: its observer feeds the topics it subscribes, the recorder
    subscribes the others on the same node."""
    path = tmp_path / 'tap.mcap'
    with ros_context() as (context, executor):
        source = Node('source', namespace=NS, context=context)
        odom = source.create_publisher(TYPES['nav_msgs/msg/Odometry'], 'odom', 100)
        clock = source.create_publisher(TYPES['rosgraph_msgs/msg/Clock'], '/clock', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        observer = Node('observer', namespace=NS, context=context)
        tap = TopicRecorder(observer, path, ['/clock'], fed=['odom'],
                            metadata=run_metadata(observer, PAPER, {'mode': 'lockstep'}))
        observer.create_subscription(TYPES['nav_msgs/msg/Odometry'], 'odom',
                                     lambda raw: tap.write('odom', raw), 100, raw=True)
        executor.add_node(source)
        executor.add_node(observer)
        assert spin_until(executor, lambda: odom.get_subscription_count() == 1
                          and clock.get_subscription_count() == 1, 15.0)
        for k in range(20):
            odom.publish(sample_message('odom', k))
            clock.publish(sample_message('/clock', k))
            executor.spin_once(timeout_sec=0.01)
        counts = tap.recorder.topic_counts
        assert spin_until(executor, lambda: counts().get(f'{NS}/odom') == 20
                          and counts().get('/clock', 0) >= 15, 10.0), counts()
        tap.close()
        observer.destroy_node()
        source.destroy_node()
    summary, messages, metadata = summary_of(path)
    assert [m for t, m in messages if t == f'{NS}/odom'] == \
        [sample_message('odom', k) for k in range(20)]
    channels = {c.topic: yaml.safe_load(c.metadata['offered_qos_profiles'])
                for c in summary.channels.values()}
    assert channels['/clock'][0]['reliability'] == 'best_effort'
    assert metadata['wmr_dualloop']['mode'] == 'lockstep'
    assert 'config_yaml' in metadata['wmr_dualloop']


def test_parameters_are_validated(tmp_path):
    with ros_context() as (context, _):
        with pytest.raises(Exception, match='output'):
            RecorderNode(context=context)
        with pytest.raises(Exception, match='flush_period'):
            recorder_node(context, tmp_path / 'x.mcap', flush_period=5.0)
        with pytest.raises(Exception, match='metadata'):
            recorder_node(context, tmp_path / 'x.mcap', metadata=['novalue'])


def publish_for(seconds, rate, domain_id, topics=('odom', 'wheel_torques'), namespace=NS):
    """Publish ``topics`` at ``rate`` Hz for ``seconds`` once the recorder is subscribed.

    Return the list of (absolute topic, k, wall time).
    """
    sent = []
    with ros_context(domain_id) as (context, executor):
        node = Node('source', namespace=namespace, context=context)
        publishers = {t: node.create_publisher(TYPES[GRAPH_TOPICS[t][0]], t, 100)
                      for t in topics}
        assert spin_until(executor, lambda: all(p.get_subscription_count()
                                                for p in publishers.values()), 20.0)
        time.sleep(0.2)
        start = time.monotonic()
        k = 0
        while time.monotonic() - start < seconds:
            for topic, publisher in publishers.items():
                publisher.publish(sample_message(topic, k))
                sent.append((f'{namespace}/{topic}', k, time.monotonic()))
            k += 1
            time.sleep(max(0.0, start + k / rate - time.monotonic()))
        node.destroy_node()
    return sent


@pytest.mark.parametrize('how', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_clean_stop_finishes_the_file(tmp_path, how):
    domain = unique_domain_id()
    path = tmp_path / 'clean.mcap'
    process = start_recorder_process(path, topics=['odom', 'wheel_torques'], namespace=NS,
                                     env=domain_env(domain))
    try:
        sent = publish_for(1.0, 100, domain)
        time.sleep(0.3)
    finally:
        process.send_signal(how)
        assert process.wait(20) == 0
    summary, messages, metadata = summary_of(path)
    assert summary.statistics.message_count == len(sent) == len(messages)
    assert 'rosbag2' in metadata


def test_end_of_duration_finishes_the_file(tmp_path):
    path = tmp_path / 'timed.mcap'
    process = subprocess.Popen(
        [sys.executable, '-m', 'wmr_dualloop.nodes.recorder_node', '--ros-args',
         '-p', f'output:={path}', '-p', 'duration:=1.5', '-r', f'__ns:={NS}'],
        env=domain_env(unique_domain_id()))
    assert process.wait(30) == 0
    summary, _, _ = summary_of(path)
    assert summary.statistics.message_count == 0


def test_sigkill_then_recover_keeps_all_but_the_last_second(tmp_path):
    domain = unique_domain_id()
    broken, fixed = tmp_path / 'broken.mcap', tmp_path / 'fixed.mcap'
    process = start_recorder_process(broken, topics=['odom', 'wheel_torques'], namespace=NS,
                                     env=domain_env(domain))
    try:
        sent = publish_for(3.0, 100, domain)
        killed_at = time.monotonic()
    finally:
        process.kill()                                  # SIGKILL: no chance to finish
        process.wait(10)
    assert process.returncode == -signal.SIGKILL
    with pytest.raises(Exception):
        with open(broken, 'rb') as stream:
            make_reader(stream).get_summary()
    with pytest.raises(Exception):
        with AnyReader([Path(broken)]) as reader:
            list(reader.messages())
    result = subprocess.run(
        [sys.executable, '-m', 'wmr_dualloop.tools.analyze', '--recover', str(broken),
         str(fixed)], capture_output=True, text=True, env=domain_env(domain), timeout=60)
    assert result.returncode == 0, result.stderr
    summary, messages, _ = summary_of(fixed)
    assert len(sent) >= 500
    for topic in (f'{NS}/odom', f'{NS}/wheel_torques'):     # each topic arrives in order
        expected = [k * 10 ** 7 for t, k, at in sent if t == topic and at <= killed_at - 1.0]
        kept = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                for t, m in messages if t == topic]
        assert kept[:len(expected)] == expected, topic
    with AnyReader([Path(fixed)]) as reader:
        assert reader.message_count == len(messages)
        assert sum(1 for _ in reader.messages()) == len(messages)


def test_launcher_helpers_start_wait_for_and_stop_a_namespaced_recorder(tmp_path):
    path = tmp_path / 'stopped.mcap'
    note = 'a, "b": c = d'
    domain = unique_domain_id()
    process = start_recorder_process(path, namespace='/robot3', config=PAPER,
                                     metadata={'note': note}, env=domain_env(domain))
    with ros_context(domain) as (context, executor):
        node = Node('launcher', namespace='/robot3', context=context)
        executor.add_node(node)
        wait_for_recorder(node, timeout=20.0, process=process)
        odom = node.create_publisher(TYPES['nav_msgs/msg/Odometry'], 'odom', 10)
        assert spin_until(executor, lambda: odom.get_subscription_count() == 1, 10.0)
        for k in range(10):
            odom.publish(sample_message('odom', k))
        time.sleep(0.5)
        node.destroy_node()
    assert stop_recorder_process(process) == 0
    assert not os.path.exists(process.params_file)
    summary, messages, metadata = summary_of(path)
    assert [t for t, _ in messages] == ['/robot3/odom'] * 10
    record = metadata['wmr_dualloop']
    assert record['note'] == note and record['namespace'] == '/robot3'
    assert record['config_path'] == os.path.abspath(PAPER)


def test_wait_for_recorder_reports_a_recorder_that_died(tmp_path):
    domain = unique_domain_id()
    process = start_recorder_process(tmp_path / 'no' / 'dir' / 'x.mcap',
                                     env=domain_env(domain), stderr=subprocess.PIPE)
    with ros_context(domain) as (context, _):
        node = Node('launcher', context=context)
        with pytest.raises(RecorderProcessError, match='exited with code 2'):
            wait_for_recorder(node, timeout=20.0, process=process)
        node.destroy_node()
    assert 'cannot write' in process.stderr.read().decode()
