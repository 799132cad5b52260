"""Message definitions as rosbag2 builds them, checked through the RIHS01 hash that rosbags
computes from our text against the official hash installed with the type."""

import os

import pytest
from mcap_ros2._dynamic import generate_dynamic
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from wmr_dualloop.recording import GRAPH_TOPICS, schema
from wmr_dualloop.recording.writer import offered_qos_yaml

GRAPH_TYPES = sorted({spec[0] for spec in GRAPH_TOPICS.values()})
MORE_TYPES = ['geometry_msgs/msg/PoseWithCovarianceStamped', 'sensor_msgs/msg/Imu',
              'std_msgs/msg/Header', 'nav_msgs/msg/OccupancyGrid', 'sensor_msgs/msg/LaserScan']


@pytest.mark.parametrize('type_name', GRAPH_TYPES + MORE_TYPES)
def test_rosbags_hash_of_our_definition_is_the_official_hash(type_name):
    text = schema.message_definition(type_name)
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(text, type_name))
    assert store.hash_rihs01(type_name) == schema.type_hash(type_name)
    assert schema.type_hash(type_name).startswith('RIHS01_')


@pytest.mark.parametrize('type_name', GRAPH_TYPES)
def test_mcap_ros2_parses_our_definition(type_name):
    assert type_name in generate_dynamic(type_name, schema.message_definition(type_name))


def test_definition_layout_is_rosbag2s():
    text = schema.message_definition('nav_msgs/msg/Odometry')
    share = schema.share_directory('nav_msgs')
    with open(os.path.join(share, 'msg', 'Odometry.msg'), encoding='utf-8') as stream:
        raw = stream.read()
    assert text.startswith(raw + '\n' + '=' * 80 + '\nMSG: geometry_msgs/PoseWithCovariance\n')
    blocks = text.split('\n' + '=' * 80 + '\n')
    names = [b.split('\n', 1)[0] for b in blocks[1:]]
    # depth-first, dependencies of each definition in sorted order, each once
    assert names == ['MSG: geometry_msgs/PoseWithCovariance', 'MSG: geometry_msgs/Pose',
                     'MSG: geometry_msgs/Point', 'MSG: geometry_msgs/Quaternion',
                     'MSG: geometry_msgs/TwistWithCovariance', 'MSG: geometry_msgs/Twist',
                     'MSG: geometry_msgs/Vector3', 'MSG: std_msgs/Header',
                     'MSG: builtin_interfaces/Time']
    assert len(set(names)) == len(names)


def test_package_lookup_follows_ament_prefix_path(monkeypatch, tmp_path):
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    with pytest.raises(schema.SchemaError, match='not installed'):
        schema.share_directory('nav_msgs')
    monkeypatch.delenv('AMENT_PREFIX_PATH')
    assert os.path.isdir(schema.share_directory('nav_msgs'))


@pytest.mark.parametrize('name', ['nav_msgs/msg/NoSuchType', 'no_such_pkg/msg/X', 'odometry'])
def test_unknown_or_malformed_types_are_named(name):
    with pytest.raises(schema.SchemaError, match=name.split('/')[0]):
        schema.message_definition(name)


def test_offered_qos_yaml_has_rosbag2s_layout_and_reads_back_in_rosbags():
    profile = {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
               'durability': 'transient_local',
               'deadline': {'sec': 9223372036, 'nsec': 854775807},
               'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'automatic',
               'liveliness_lease_duration': {'sec': 1, 'nsec': 5},
               'avoid_ros_namespace_conventions': False}
    text = offered_qos_yaml([profile])
    assert text == '\n'.join([
        '- history: keep_last', '  depth: 10', '  reliability: reliable',
        '  durability: transient_local', '  deadline:', '    sec: 9223372036',
        '    nsec: 854775807', '  lifespan:', '    sec: 0', '    nsec: 0',
        '  liveliness: automatic', '  liveliness_lease_duration:', '    sec: 1', '    nsec: 5',
        '  avoid_ros_namespace_conventions: false'])
    (qos,) = parse_qos(text)
    assert qos.history.name == 'KEEP_LAST' and qos.depth == 10
    assert qos.reliability.name == 'RELIABLE' and qos.durability.name == 'TRANSIENT_LOCAL'
    assert qos.liveliness_lease_duration.nsec == 5
    assert offered_qos_yaml([]) == '[]'


def test_offered_qos_from_rclpy_profiles():
    from rclpy.duration import Infinite
    from rclpy.qos import DurabilityPolicy, QoSProfile
    profile = QoSProfile(depth=3, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=Infinite)
    (qos,) = parse_qos(offered_qos_yaml([profile]))
    assert (qos.depth, qos.durability.name, qos.deadline.sec, qos.deadline.nsec) == \
        (3, 'TRANSIENT_LOCAL', 9223372036, 854775807)
