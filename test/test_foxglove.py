"""The Foxglove bridge: a protocol client against the server, the lockstep graph in-process and
the realtime graph through ``wmr-launch --foxglove``; what it receives is what the recorder
wrote, byte for byte; latched topics reach late clients; garbage and disconnects are shrugged
off; the shipped layout uses only recorded topics."""

import json
import os
import socket
import time

import pytest
from conftest import CONFIG, free_port, InProcessGraph
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from recording_support import TYPES, sample_message, wire_bytes
from test_launch import Launcher

from wmr_dualloop.core.errors import ConfigError
from wmr_dualloop.live.client import FoxgloveClient
from wmr_dualloop.live.server import LiveServer
from wmr_dualloop.live.settings import BridgeSettings, parse_endpoint, url
from wmr_dualloop.nodes.foxglove_node import FoxgloveBridgeNode
from wmr_dualloop.nodes.recorder_node import RecorderNode
from wmr_dualloop.recording import GRAPH_TOPICS
from wmr_dualloop.recording.schema import message_definition

pytestmark = pytest.mark.ros

WATCHED = ('/odom', '/desired_velocity', '/wheel_torques', '/predicted_path', '/diagnostics')
EXACT = ('/odom', '/desired_velocity', '/wheel_torques', '/predicted_path')


def connect(port, timeout=30.0):
    """A client of the server on ``port``, once it accepts connections."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return FoxgloveClient(f'ws://127.0.0.1:{port}')
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def recorded_bytes(path):
    """``{topic: [serialized message, ...]}`` of an MCAP file, in file order."""
    found = {}
    with open(path, 'rb') as stream:
        for _, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            found.setdefault(channel.topic, []).append(bytes(message.data))
    return found


def same_values(decoded, msg):
    """The fields the layout plots, from a client's rosbags decoding and rclpy's."""
    if isinstance(msg, Path):
        return [(p.pose.position.x, p.pose.position.y, p.header.stamp.sec,
                 p.header.stamp.nanosec) for p in decoded.poses] == \
            [(p.pose.position.x, p.pose.position.y, p.header.stamp.sec,
              p.header.stamp.nanosec) for p in msg.poses]
    if isinstance(msg, DiagnosticArray):
        return [(s.name, s.level, s.message) for s in decoded.status] == \
            [(s.name, int.from_bytes(s.level, 'little'), s.message) for s in msg.status]
    stamp = (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == \
        (msg.header.stamp.sec, msg.header.stamp.nanosec)
    if hasattr(msg, 'effort'):
        return stamp and list(decoded.effort) == list(msg.effort)
    if hasattr(msg, 'pose'):
        return stamp and all(
            (p.position.x, p.position.y, p.orientation.z, t.linear.x, t.angular.z) ==
            (q.position.x, q.position.y, q.orientation.z, u.linear.x, u.angular.z)
            for p, t, q, u in [(decoded.pose.pose, decoded.twist.twist, msg.pose.pose,
                                msg.twist.twist)])
    return stamp and (decoded.twist.linear.x, decoded.twist.angular.z) == \
        (msg.twist.linear.x, msg.twist.angular.z)


def assert_decodes_as_published(client, topic, payloads):
    kind = TYPES[GRAPH_TOPICS[topic.lstrip('/') if topic != '/diagnostics' else topic][0]]
    for data in payloads:
        assert same_values(client.decode(topic, data), deserialize_message(data, kind)), topic


def test_endpoints_and_settings_are_checked():
    assert parse_endpoint('8765') == ('127.0.0.1', 8765)
    assert parse_endpoint('0.0.0.0:9000') == ('0.0.0.0', 9000)
    assert parse_endpoint('[::1]:0') == ('::1', 0)
    assert parse_endpoint('localhost:8765') == ('localhost', 8765)
    for bad in ('a:b:c', 'host:', '70000', 'bad_host!:1', ''):
        with pytest.raises(ConfigError):
            parse_endpoint(bad)
    assert BridgeSettings().loopback and not BridgeSettings().wildcard
    assert BridgeSettings(host='0.0.0.0').wildcard
    assert not BridgeSettings(host='::').loopback
    assert not BridgeSettings(host='192.0.2.7').loopback
    assert url('::1', 8765) == 'ws://[::1]:8765'
    with pytest.raises(ConfigError, match='backlog'):
        BridgeSettings(backlog=0)


def test_server_sends_the_bytes_with_the_recordings_schema_and_latches():
    """ROS-free: advertise, subscribe, forward, unsubscribe; a garbage-sending client and an
    abrupt disconnect leave the server serving the others."""
    odom = [sample_message('odom', k) for k in range(5)]
    path = sample_message('reference_path', 7)
    data = wire_bytes([('odom', m) for m in odom] + [('reference_path', path)])
    server = LiveServer(BridgeSettings(port=0), 'test')
    try:
        server.advertise('/odom', 'nav_msgs/msg/Odometry')
        server.advertise('/reference_path', 'nav_msgs/msg/Path', latched=True)
        server.start()
        server.forward('/reference_path', data[-1], 42)    # before anyone is there
        client = connect(server.port)
        assert client.wait(lambda: len(client.channels) == 2, 10.0)
        channels = client.topics()
        assert client.server_info['capabilities'] == ['time']
        for topic, kind in (('/odom', 'nav_msgs/msg/Odometry'),
                            ('/reference_path', 'nav_msgs/msg/Path')):
            assert channels[topic]['encoding'] == 'cdr'
            assert channels[topic]['schemaEncoding'] == 'ros2msg'
            assert channels[topic]['schemaName'] == kind
            assert channels[topic]['schema'] == message_definition(kind)
        assert client.subscribe(['/odom', '/reference_path', '/absent']) == \
            ['/odom', '/reference_path']
        assert client.wait(lambda: client.messages('/reference_path'), 10.0)
        assert client.messages('/reference_path') == [(42, data[-1])]   # the kept one
        assert client.wait(lambda: server.subscribed_topics() == {'/odom', '/reference_path'},
                           10.0)
        for k, raw in enumerate(data[:-1]):
            server.forward('/odom', raw, 1000 + k)
        server.broadcast_time(123_456_789)
        assert client.wait(lambda: len(client.messages('/odom')) == 5 and client.times, 10.0)
        assert client.messages('/odom') == [(1000 + k, raw) for k, raw in enumerate(data[:-1])]
        assert client.times == [123_456_789]
        decoded = client.decode('/odom', data[3])
        assert decoded.pose.pose.position.x == odom[3].pose.pose.position.x
        assert decoded.child_frame_id == 'base_link'

        rude = connect(server.port)
        assert rude.wait(lambda: len(rude.channels) == 2, 10.0)
        rude.subscribe(['/reference_path'])
        # A kept message goes to all the channel's subscribers (the SDK has no per-client
        # send): the first client gets it again, the same bytes and timestamp.
        assert client.wait(lambda: len(client.messages('/reference_path')) == 2, 10.0)
        assert rude.wait(lambda: rude.messages('/reference_path') == [(42, data[-1])], 10.0)
        for garbage in ('garbage', b'\x99\x00\x01', '{"op": "subscribe"}',
                        json.dumps({'op': 'subscribe',
                                    'subscriptions': [{'id': 1, 'channelId': 999}]}),
                        json.dumps({'op': 'unsubscribe', 'subscriptionIds': [77]})):
            rude.send(garbage)
        assert rude.wait(lambda: len(rude.statuses) >= 4, 10.0)   # errors reported to it
        rude.connection.socket.shutdown(socket.SHUT_RDWR)      # no close frame
        assert client.wait(lambda: server.subscribed_topics() == {'/odom', '/reference_path'}
                           and server.status()['subscribed_clients'] == 1, 10.0)
        client.unsubscribe(['/odom'])
        assert client.wait(lambda: server.subscribed_topics() == {'/reference_path'}, 10.0)
        server.forward('/odom', data[0], 2000)
        again = connect(server.port)
        assert again.wait(lambda: len(again.channels) == 2, 10.0)
        again.subscribe(['/odom'])
        assert again.wait(lambda: server.status()['subscribed_clients'] == 2, 10.0)
        server.forward('/odom', data[1], 3000)
        assert again.wait(lambda: again.messages('/odom') == [(3000, data[1])], 10.0)
        assert all(t != 2000 for t, _ in client.messages('/odom'))   # unsubscribed
        assert server.status()['forwarded'] == 8
        for each in (client, rude, again):
            each.close()
    finally:
        server.close()


def _fakes(context, lmpc):
    """A node standing in for the topics the graph may not publish yet: a latched user path,
    ``/diagnostics`` and, unless the LMPC publishes it, ``predicted_path`` (sim time)."""
    node = Node('fake_viewer_sources', context=context,
                parameter_overrides=[Parameter('use_sim_time', value=True)])
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.trajectory = sample_message('trajectory', 3)
    node.create_publisher(Path, 'trajectory', latched).publish(node.trajectory)
    diagnostics = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
    predicted = None if lmpc.count_publishers('predicted_path') else \
        node.create_publisher(Path, 'predicted_path', 10)
    counter = iter(range(10 ** 6))

    def publish():
        k = next(counter)
        msg = DiagnosticArray()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name='fake', message=str(k),
                                       values=[KeyValue(key='k', value=str(k))])]
        diagnostics.publish(msg)
        if predicted is not None:
            path = Path()
            path.header.frame_id = 'odom'
            path.poses = [PoseStamped() for _ in range(4)]
            for i, pose in enumerate(path.poses):
                pose.header.stamp.sec = k + i
                pose.pose.position.x = 0.1 * (k + i)
            predicted.publish(path)
    node.create_timer(0.2, publish)
    return node


DURATION = 3.0


def test_lockstep_graph_through_the_bridge_is_what_the_recorder_wrote(tmp_path):
    """In-process: the three nodes, the observer, a recorder and the bridge; a client
    subscribed before t = 0 gets every message of the watched topics, byte for byte as
    recorded, and a client connecting mid-run gets the latched paths."""
    port, path = free_port(), tmp_path / 'lockstep.mcap'
    # Five odom subscribers: lmpc, force_controller, the observer, the recorder, the bridge.
    graph = InProcessGraph(extra={'plant_sim': {'duration': DURATION,
                                                'wait_for_subscribers': 5}})
    sim_time = Parameter('use_sim_time', value=True)
    added = []
    try:
        recorder = RecorderNode(context=graph.context, parameter_overrides=[
            Parameter('output', value=str(path)), sim_time])
        bridge = FoxgloveBridgeNode(context=graph.context, parameter_overrides=[
            Parameter('port', value=port), Parameter('backlog', value=100_000), sim_time,
            Parameter('time_period', value=0.02)])
        fakes = _fakes(graph.context, graph.nodes['lmpc'])
        added = [recorder, bridge, fakes]
        for node in added:
            graph.executor.add_node(node)
        client = connect(port)
        assert client.wait(lambda: set(WATCHED) <= set(client.topics()), 10.0)
        first = [t for t in WATCHED if t != '/odom']
        assert client.subscribe(first) == first
        topics = bridge._topics
        assert graph.spin_until(lambda: all(
            topics[t].subscription is not None and topics[t].subscription.get_publisher_count()
            for t in first), 30.0), 'the bridge did not match the publishers'
        assert client.subscribe(['/odom']) == ['/odom']   # the plant starts once it is matched
        plant = graph.nodes['plant_sim']
        assert graph.spin_until(lambda: (plant.step_index or 0) >= 150, 60.0)
        late = connect(port)
        assert late.wait(lambda: {'/reference_path', '/trajectory'} <= set(late.topics()), 10)
        late.subscribe(['/reference_path', '/trajectory'])
        assert late.wait(lambda: late.messages('/reference_path')
                         and late.messages('/trajectory'), 10.0)
        assert graph.run(DURATION), 'the lockstep run did not finish'
        counts = recorder.recorder.topic_counts()
        assert client.wait(lambda: all(client.counts[t] == counts[t] for t in EXACT), 20.0), \
            (dict(client.counts), counts)
        assert graph.spin_until(lambda: any(
            client.decode('/diagnostics', d).status[0].name == '/foxglove_bridge'
            for _, d in client.messages('/diagnostics')), 10.0)
        recorder.destroy_node()
        added.remove(recorder)
        recorded = recorded_bytes(path)
        for topic in EXACT:
            payloads = [d for _, d in client.messages(topic)]
            assert payloads == recorded[topic], topic
            assert_decodes_as_published(client, topic, payloads)
        diagnostics = [d for _, d in client.messages('/diagnostics')]
        assert set(diagnostics) <= set(recorded['/diagnostics'])   # subscribed after t = 0
        assert_decodes_as_published(client, '/diagnostics', diagnostics)
        status = {kv.key: kv.value for _, d in client.messages('/diagnostics')
                  for s in client.decode('/diagnostics', d).status
                  if s.name == '/foxglove_bridge' for kv in s.values}
        assert status['backlog'] == '100000' and 'drop the oldest' in status['backlog_policy']
        assert status['time'] == 'ros (/clock)' and status['exposure'] == 'loopback only'
        for topic in ('/reference_path', '/trajectory'):
            (_, kept), = late.messages(topic)
            assert kept == recorded[topic][0]
        assert client.decode('/trajectory', late.messages('/trajectory')[0][1]) \
            .poses[1].pose.position.x == fakes.trajectory.poses[1].pose.position.x
        # The timeline follows simulated time: from t = 0 to the end of the run.
        assert client.times == sorted(client.times)
        assert 0 < client.times[0] and DURATION - 0.1 <= client.times[-1] / 1e9 <= DURATION
        odom_times = [t for t, _ in client.messages('/odom')]
        stamps = [deserialize_message(d, TYPES['nav_msgs/msg/Odometry']).header.stamp
                  for d in recorded['/odom']]
        assert all(s.sec * 10 ** 9 + s.nanosec <= t <= s.sec * 10 ** 9 + s.nanosec + 10 ** 7
                   for s, t in zip(stamps, odom_times))   # received within the step
        client.close()
        late.close()
    finally:
        for node in added:
            graph.executor.remove_node(node)
            node.destroy_node()
        graph.close()


def is_subsequence(part, whole):
    it = iter(whole)
    return all(any(x == y for y in it) for x in part)


def test_realtime_launch_serves_the_graph_and_survives_rude_clients(tmp_path, ros_env):
    port, path = free_port(), tmp_path / 'realtime.mcap'
    run = Launcher('--mode', 'realtime', '--duration', '12', '--record', str(path),
                   '--foxglove', f'127.0.0.1:{port}', env=ros_env)
    try:
        client = connect(port, timeout=60.0)
        assert client.wait(lambda: set(WATCHED) <= set(client.topics()), 20.0)
        assert client.subscribe(WATCHED) == list(WATCHED)
        run.wait_for_the_plant()
        assert client.wait(lambda: client.counts['/odom'] > 100, 20.0), run.stderr
        rude = connect(port)
        assert rude.wait(lambda: rude.topics(), 10.0)
        rude.subscribe(['/odom', '/clock'])
        for garbage in ('not json', b'\x02' + b'\xff' * 40, '{"op": "advertise"}'):
            rude.send(garbage)
        rude.connection.socket.shutdown(socket.SHUT_RDWR)    # gone without a close frame
        again = connect(port)
        assert again.wait(lambda: {'/odom', '/reference_path'} <= set(again.topics()), 10.0)
        again.subscribe(['/odom', '/reference_path'])
        assert again.wait(lambda: again.messages('/reference_path')
                          and len(again.messages('/odom')) > 50, 20.0), run.stderr
        code = run.finish(timeout=120)
        assert code == 0, run.stderr
        assert 'foxglove_bridge exited' not in run.stderr
        assert client.closed.wait(10.0)      # the bridge stopped: its server went away
    finally:
        run.finish(timeout=120)
    recorded = recorded_bytes(path)
    for topic in ('/odom', '/desired_velocity', '/wheel_torques'):
        payloads = [d for _, d in client.messages(topic)]
        # The bridge subscribed when the client did, and it yields the CPU (nice 10): a late
        # start, then the recorded messages in their order (all of them unless it starved).
        assert len(payloads) >= 20 and is_subsequence(payloads, recorded[topic]), topic
        assert_decodes_as_published(client, topic, payloads)
    predicted = [d for _, d in client.messages('/predicted_path')]
    assert set(predicted) <= set(recorded.get('/predicted_path', []))
    # The launcher's recorder misses a node's diagnostics until it has discovered the node:
    # the bridge starts after it (1 to 10 s here). The missed ones of each node come first.
    by_node = {}
    for _, d in client.messages('/diagnostics'):
        by_node.setdefault(client.decode('/diagnostics', d).status[0].name, []).append(d)
    assert len(by_node.get('/foxglove_bridge', [])) >= 3
    for payloads in by_node.values():
        missed = [i for i, d in enumerate(payloads)
                  if d not in set(recorded.get('/diagnostics', []))]
        assert missed == list(range(len(missed)))
    assert any(client.decode('/diagnostics', d).status[0].name == '/foxglove_bridge'
               for _, d in client.messages('/diagnostics'))
    assert again.messages('/reference_path')[0][1] == recorded['/reference_path'][0]
    # The timeline follows the plant's simulated time, in realtime.
    assert client.times == sorted(client.times) and 11.0 <= client.times[-1] / 1e9 <= 12.0


def test_shipped_layout_is_generated_and_uses_recorded_topics():
    from wmr_dualloop.live.layout import LAYOUT_PATH, layout_topics, make_layout
    with open(LAYOUT_PATH, encoding='utf-8') as stream:
        shipped = json.load(stream)
    assert shipped == make_layout(CONFIG), \
        'regenerate: python -m wmr_dualloop.live.layout --write'
    recorded = {n if n.startswith('/') else '/' + n for n in GRAPH_TOPICS}
    used = layout_topics(shipped)
    assert {'/reference_path', '/predicted_path', '/odom', '/wheel_torques', '/diagnostics',
            '/disturbance', '/disturbance_estimate', '/lmpc_status'} <= used
    assert used <= recorded, used - recorded
    assert os.path.basename(LAYOUT_PATH) == 'wmr_dualloop.json'
