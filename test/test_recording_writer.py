"""The MCAP layout of :class:`Recorder` and its interoperability: mcap + mcap-ros2-support,
rosbags, and rclpy's deserialisation of the stored bytes."""

import os
import types
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message
from recording_support import TYPES, sample_message, wire_bytes
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as RosbagsReader

from wmr_dualloop.recording import GRAPH_TOPICS, schema
from wmr_dualloop.recording import writer as writer_module
from wmr_dualloop.recording.writer import Recorder, RecordingError

QOS = [{'history': 'keep_last', 'depth': 7, 'reliability': 'reliable',
        'durability': 'volatile', 'deadline': {'sec': 0, 'nsec': 0},
        'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'automatic',
        'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
        'avoid_ros_namespace_conventions': False}]
PER_TOPIC = 20


def write_sample(path, **kwargs):
    """Every graph topic, PER_TOPIC messages each, as received from the middleware;
    return [(topic, log time, publish time, msg, bytes)]."""
    messages = [(topic, sample_message(topic, k)) for k in range(PER_TOPIC)
                for topic in GRAPH_TOPICS]
    written = []
    with Recorder(path, **kwargs) as recorder:
        for topic, (type_name, _) in GRAPH_TOPICS.items():
            recorder.add_topic('/' + topic.lstrip('/'), type_name, QOS)
        for i, ((topic, msg), data) in enumerate(zip(messages, wire_bytes(messages))):
            name = '/' + topic.lstrip('/')
            log, publish = 10 ** 9 + 10 ** 6 * i, 10 ** 9 + 10 ** 6 * i - 1000
            recorder.write(name, data, log, publish, sequence=i + 1)
            written.append((name, log, publish, msg, data))
    return written


@pytest.fixture(scope='module')
def sample(tmp_path_factory):
    path = tmp_path_factory.mktemp('writer') / 'sample.mcap'
    return path, write_sample(path)


def test_file_follows_the_ros2_profile(sample):
    path, written = sample
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        header, summary = reader.get_header(), reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == 'ros2'
    assert summary.statistics.message_count == len(written)
    assert summary.chunk_indexes and all(c.compression == 'zstd'
                                         for c in summary.chunk_indexes)
    assert all(c.message_index_offsets for c in summary.chunk_indexes)
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == {spec[0] for spec in GRAPH_TOPICS.values()}   # one per type
    for found in schemas.values():
        assert found.encoding == 'ros2msg'
        assert found.data.decode() == schema.message_definition(found.name)
    assert len(summary.channels) == len(GRAPH_TOPICS)
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        type_name = summary.schemas[channel.schema_id].name
        assert channel.metadata['topic_type_hash'] == schema.type_hash(type_name)
        assert yaml.safe_load(channel.metadata['offered_qos_profiles']) == QOS
    bag = yaml.safe_load(metadata['rosbag2']['serialized_metadata'])
    assert bag['version'] == 9 and bag['storage_identifier'] == 'mcap'
    assert bag['message_count'] == len(written)
    assert bag['relative_file_paths'] == ['sample.mcap'] and bag['ros_distro'] == 'jazzy'
    assert {t['topic_metadata']['name']: t['message_count']
            for t in bag['topics_with_message_count']} == \
        {c.topic: PER_TOPIC for c in summary.channels.values()}
    assert bag['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles'] == QOS


def test_mcap_ros2_decodes_what_was_written(sample):
    path, written = sample
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages(log_time_order=False))
    assert len(decoded) == len(written)
    for (_, channel, message, ros_msg), (topic, log, publish, msg, _) in zip(decoded, written):
        assert (channel.topic, message.log_time, message.publish_time) == (topic, log, publish)
        if hasattr(msg, 'header'):
            assert ros_msg.header.stamp.sec == msg.header.stamp.sec
            assert ros_msg.header.stamp.nanosec == msg.header.stamp.nanosec


def test_rclpy_deserialises_the_stored_bytes_to_the_published_message(sample):
    path, written = sample
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        messages = list(reader.iter_messages(log_time_order=False))
    for (found, channel, message), (topic, _, _, msg, data) in zip(messages, written):
        assert message.data == data                        # bytes unchanged
        assert deserialize_message(message.data, TYPES[found.name]) == msg


def test_rosbags_reads_the_file(sample):
    path, written = sample
    with AnyReader([Path(path)]) as reader:   # checks each channel's hash against our schema
        assert reader.message_count == len(written)
        rows = [(c.topic, t, reader.deserialize(raw, c.msgtype))
                for c, t, raw in reader.messages()]
        qos = reader.connections[0].ext.offered_qos_profiles
    assert [(r[0], r[1]) for r in rows] == [(w[0], w[1]) for w in written]
    odoms = [r[2] for r in rows if r[0] == '/odom']
    assert [o.pose.pose.position.x for o in odoms] == \
        [w[3].pose.pose.position.x for w in written if w[0] == '/odom']
    assert qos[0].depth == 7 and qos[0].reliability.name == 'RELIABLE'
    with RosbagsReader(path) as reader:        # the single-file reader of rosbag2 storage
        assert reader.message_count == len(written)
        assert {c.topic: c.msgcount for c in reader.connections} == \
            {w[0]: PER_TOPIC for w in written}


def test_chunks_end_on_time_so_a_killed_writer_loses_at_most_the_flush_period(
        tmp_path, monkeypatch):
    now = [100.0]    # the writer's monotonic clock [s], stepped by the test
    monkeypatch.setattr(writer_module, 'time', types.SimpleNamespace(monotonic=lambda: now[0]))
    path = tmp_path / 'live.mcap'
    recorder = Recorder(path, flush_period=0.05)
    recorder.add_topic('/odom', 'nav_msgs/msg/Odometry', QOS)
    data = serialize_message(sample_message('odom', 1))

    def on_disk():
        """The log times of the messages in the file, as a SIGKILL would leave it."""
        with open(path, 'rb') as stream:
            times = []
            try:
                for record in StreamReader(stream).records:
                    if type(record).__name__ == 'Message':
                        times.append(record.log_time)
            except Exception:                 # noqa: BLE001 (ends without footer)
                pass
        return times

    recorder.write('/odom', data, 1)
    now[0] += 0.044
    recorder.write('/odom', data, 2)          # the chunk is 44 ms old: kept in memory
    assert on_disk() == []
    now[0] += 0.002
    recorder.write('/odom', data, 3)          # 46 ms >= 0.9 flush_period: the chunk ends
    recorder.write('/odom', data, 4)          # a new chunk, in memory
    assert on_disk() == [1, 2, 3]
    now[0] += 0.044
    recorder.maybe_flush()                    # what the node's timer calls: not yet due
    assert on_disk() == [1, 2, 3]
    now[0] += 0.002
    recorder.maybe_flush()
    assert on_disk() == [1, 2, 3, 4]
    recorder.close()


def test_an_mcap_package_without_writer_flush_is_refused_before_any_file_is_made(
        tmp_path, monkeypatch):
    monkeypatch.delattr(Writer, 'flush')
    with pytest.raises(RecordingError, match=r'Writer\.flush'):
        Recorder(tmp_path / 'x.mcap')
    assert not (tmp_path / 'x.mcap').exists()


def test_misuse_is_a_recording_error(tmp_path):
    with pytest.raises(RecordingError, match='flush_period'):
        Recorder(tmp_path / 'x.mcap', flush_period=2.0)
    with pytest.raises(RecordingError, match='cannot write'):
        Recorder(tmp_path / 'no' / 'dir' / 'x.mcap')
    recorder = Recorder(tmp_path / 'x.mcap')
    with pytest.raises(RecordingError, match='add_topic'):
        recorder.write('/odom', b'', 0)
    recorder.close()
    recorder.close()                          # idempotent
    with pytest.raises(RecordingError, match='closed'):
        recorder.add_topic('/odom', 'nav_msgs/msg/Odometry')
    assert os.path.getsize(tmp_path / 'x.mcap') > 0
