"""ROS-free MCAP writer in the ``ros2`` profile, laid out as rosbag2's MCAP storage writes it.

- Header: profile ``ros2``; library ``wmr_dualloop <version>; mcap-python/<version>``.
- One Schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``, data the complete
  message definition (:func:`.schema.message_definition`).
- One Channel per topic: message encoding ``cdr``; metadata ``offered_qos_profiles`` (the
  publishers' offered QoS in rosbag2's YAML layout, :func:`offered_qos_yaml`) and
  ``topic_type_hash`` (``RIHS01_...``).
- Messages: the CDR bytes exactly as received, ``log_time`` = receive time, ``publish_time`` =
  the publisher's send time, ``sequence`` = the publication sequence number when known.
- Chunked (zstd), with message indexes, and a summary (schemas, channels, statistics, chunk and
  metadata indexes, summary offsets) written by :meth:`Recorder.close`, which also writes the
  Metadata record ``rosbag2`` (key ``serialized_metadata``: the bag metadata of version 9, as
  rosbag2's ``update_metadata`` writes it, so that ``ros2 bag info`` reads the QoS strings).

A received message waits at most ``flush_period`` seconds of wall time in memory: a write, a
call of :meth:`Recorder.maybe_flush` or the optional flusher thread ends the chunk in progress
once it is 0.9 ``flush_period`` old and hands it to the operating system, so a process killed
without warning loses at most that much data; see :mod:`.recover` for turning such a file into
a finished one.
"""

import os
import threading
import time

import yaml
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from .. import __version__
from ..core.errors import WmrError
from . import schema

PROFILE = 'ros2'
MESSAGE_ENCODING = 'cdr'
LIBRARY = f'wmr_dualloop {__version__}; {LIBRARY_IDENTIFIER}'
BAG_METADATA_VERSION = 9     # rosbag2 Jazzy: QoS policies as strings
WMR_METADATA = 'wmr_dualloop'  # our own Metadata record (configuration of the run)
INFINITE_NS = 2 ** 63 - 1    # rmw's RMW_DURATION_INFINITE in nanoseconds
_QOS_POLICIES = ('history', 'reliability', 'durability', 'liveliness')


class RecordingError(WmrError, OSError):
    """The recording cannot be written (file, topic or message problem)."""


def _duration_dict(value):
    nanoseconds = value if isinstance(value, int) else int(value.nanoseconds)
    sec, nsec = divmod(min(max(nanoseconds, 0), INFINITE_NS), 10 ** 9)
    return {'sec': sec, 'nsec': nsec}


def qos_to_dict(profile):
    """Return rosbag2's fields of one QoS profile as a dict.

    ``profile`` is a dict with those keys or an object with the attributes of
    ``rclpy.qos.QoSProfile`` (policies as enums, durations as ``rclpy.duration.Duration``).
    """
    if isinstance(profile, dict):
        return dict(profile)
    out = {}
    for field in ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                  'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'):
        value = getattr(profile, field)
        if field in _QOS_POLICIES:
            value = value.name.lower()
        elif field == 'depth':
            value = int(value)
        elif field == 'avoid_ros_namespace_conventions':
            value = bool(value)
        else:
            value = _duration_dict(value)
        out[field] = value
    return out


def offered_qos_yaml(profiles):
    """Return the ``offered_qos_profiles`` channel metadata of a list of profiles.

    It is ``YAML::Dump`` of the sequence of profiles as rosbag2
    (``serialize_rclcpp_qos_vector``, metadata version 9) writes it::

        - history: keep_last
          depth: 10
          reliability: reliable
          durability: volatile
          deadline:
            sec: 9223372036
            nsec: 854775807
          ...
          avoid_ros_namespace_conventions: false
    """
    if isinstance(profiles, str):
        return profiles
    items = [qos_to_dict(p) for p in profiles]
    if not items:
        return '[]'
    lines = []
    for item in items:
        prefix = '- '
        for key in ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                    'liveliness', 'liveliness_lease_duration',
                    'avoid_ros_namespace_conventions'):
            value = item[key]
            if isinstance(value, dict):
                lines.append(f'{prefix}{key}:')
                lines.append(f'    sec: {int(value["sec"])}')
                lines.append(f'    nsec: {int(value["nsec"])}')
            elif isinstance(value, bool):
                lines.append(f'{prefix}{key}: {"true" if value else "false"}')
            else:
                lines.append(f'{prefix}{key}: {value}')
            prefix = '  '
    return '\n'.join(lines)


class Recorder:
    """Write serialized ROS 2 messages to an MCAP file.

    ``topic`` names are absolute (``/robot1/odom``); ``type_name`` is ``pkg/msg/Type``.
    Thread-safe: every public method takes one lock.
    """

    def __init__(self, path, *, flush_period=0.5, chunk_size=1024 * 1024,
                 compression='zstd', metadata=None, ros_distro=None, flush_thread=False):
        if not 0.0 < flush_period <= 1.0:
            raise RecordingError(f'flush_period={flush_period}: must be in (0, 1] s')
        kinds = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                 'none': CompressionType.NONE}
        if compression not in kinds:
            raise RecordingError(f'compression={compression!r}: expected one of {list(kinds)}')
        if not callable(getattr(Writer, 'flush', None)):
            # mcap >= 1.2 has Writer.flush(); ending chunks on time relies on it.
            raise RecordingError('the installed mcap package has no Writer.flush(); '
                                 'install mcap>=1.2')
        self.path = os.fspath(path)
        self.flush_period = float(flush_period)
        self.ros_distro = ros_distro or os.environ.get('ROS_DISTRO', 'jazzy')
        try:
            self._stream = open(self.path, 'wb')
        except OSError as exc:
            raise RecordingError(f'cannot write {self.path}: {exc.strerror}') from None
        self._lock = threading.Lock()
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=kinds[compression])
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schemas = {}    # type name -> schema id
        self._topics = {}     # topic -> dict(channel, type, qos, hash, count)
        self._pending = 0     # messages in the chunk in progress
        self._last_flush = time.monotonic()
        self._first_time = None
        self._last_time = None
        self._closed = False
        self.message_count = 0
        if metadata:
            self.add_metadata(WMR_METADATA, metadata)
        self._stop_flushing = threading.Event()
        self._flusher = None
        if flush_thread:
            self._flusher = threading.Thread(target=self._flush_loop, name='mcap-flush',
                                             daemon=True)
            self._flusher.start()

    # -- topics -------------------------------------------------------------------------------

    def has_topic(self, topic):
        """Whether a channel exists for ``topic``."""
        return topic in self._topics

    def add_topic(self, topic, type_name, offered_qos=(), type_hash=None, definition=None):
        """Register the channel of ``topic``; return its id (the existing one if registered).

        ``offered_qos`` is a list of profiles (see :func:`qos_to_dict`) or the YAML text;
        ``type_hash`` defaults to the installed official hash, ``definition`` to the installed
        complete definition of ``type_name``.
        """
        with self._lock:
            self._check_open()
            if topic in self._topics:
                return self._topics[topic]['channel']
            if definition is None:
                definition = schema.message_definition(type_name)
            if type_hash is None:
                type_hash = schema.type_hash(type_name)
            qos_yaml = offered_qos_yaml(offered_qos)
            schema_id = self._schemas.get(type_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(
                    name=type_name, encoding=schema.SCHEMA_ENCODING,
                    data=definition.encode('utf-8'))
                self._schemas[type_name] = schema_id
            channel = self._writer.register_channel(
                topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_id,
                metadata={'offered_qos_profiles': qos_yaml, 'topic_type_hash': type_hash})
            self._topics[topic] = dict(channel=channel, type=type_name, qos=qos_yaml,
                                       hash=type_hash, count=0)
            return channel

    # -- messages -----------------------------------------------------------------------------

    def write(self, topic, data, log_time, publish_time=None, sequence=0):
        """Append one serialized message (``bytes``) received at ``log_time`` (ns)."""
        with self._lock:
            self._check_open()
            entry = self._topics.get(topic)
            if entry is None:
                raise RecordingError(f'topic {topic!r} has no channel: call add_topic first')
            log_time = int(log_time)
            self._writer.add_message(
                channel_id=entry['channel'], log_time=log_time, data=bytes(data),
                publish_time=int(log_time if publish_time is None else publish_time),
                sequence=int(sequence) & 0xFFFFFFFF)
            entry['count'] += 1
            self.message_count += 1
            self._pending += 1
            if self._first_time is None or log_time < self._first_time:
                self._first_time = log_time
            if self._last_time is None or log_time > self._last_time:
                self._last_time = log_time
            self._maybe_flush_locked(time.monotonic())

    def add_metadata(self, name, data):
        """Write a Metadata record (``data`` maps strings to strings)."""
        with self._lock:
            self._check_open()
            self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})
            self._stream.flush()

    # -- flushing and closing -----------------------------------------------------------------

    def flush(self):
        """End the chunk in progress and hand everything written so far to the OS."""
        with self._lock:
            if not self._closed:
                self._flush_locked(time.monotonic())

    def maybe_flush(self):
        """:meth:`flush` if the chunk in progress is older than 0.9 ``flush_period``."""
        with self._lock:
            if not self._closed:
                self._maybe_flush_locked(time.monotonic())

    def close(self):
        """Write the ``rosbag2`` metadata, the summary and the end magic; close the file.

        Safe to call more than once.
        """
        self._stop_flushing.set()
        if self._flusher is not None and self._flusher is not threading.current_thread():
            self._flusher.join()
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.add_metadata('rosbag2', {
                    'serialized_metadata': bag_metadata_yaml(
                        os.path.basename(self.path), self._topic_list(), self._first_time,
                        self._last_time, self.ros_distro)})
                self._writer.finish()
            finally:
                self._stream.close()

    @property
    def closed(self):
        """Whether :meth:`close` was called."""
        return self._closed

    def topic_counts(self):
        """``{topic: messages written}``."""
        with self._lock:
            return {topic: entry['count'] for topic, entry in self._topics.items()}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _topic_list(self):
        return [dict(name=topic, **entry) for topic, entry in self._topics.items()]

    def _check_open(self):
        if self._closed:
            raise RecordingError(f'{self.path}: the recording is closed')

    def _flush_loop(self):
        while not self._stop_flushing.wait(0.1 * self.flush_period):
            self.maybe_flush()

    def _maybe_flush_locked(self, now):
        if self._pending and now - self._last_flush >= 0.9 * self.flush_period:
            self._flush_locked(now)

    def _flush_locked(self, now):
        self._writer.flush()
        self._pending = 0
        self._last_flush = now


def bag_metadata_yaml(file_name, topics, first_time, last_time, ros_distro):
    """Return rosbag2's ``BagMetadata`` (version 9) as YAML, for the ``rosbag2`` record.

    ``topics`` are dicts with ``name``, ``type``, ``qos`` (YAML text), ``hash`` and ``count``.
    """
    start = int(first_time or 0)
    duration = int((last_time or 0) - start) if first_time is not None else 0
    count = sum(t['count'] for t in topics)
    document = {
        'version': BAG_METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [{
            'topic_metadata': {
                'name': t['name'],
                'type': t['type'],
                'serialization_format': MESSAGE_ENCODING,
                'offered_qos_profiles': yaml.safe_load(t['qos']) or [],
                'type_description_hash': t['hash'],
            },
            'message_count': t['count'],
        } for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{
            'path': file_name,
            'starting_time': {'nanoseconds_since_epoch': start},
            'duration': {'nanoseconds': duration},
            'message_count': count,
        }],
        'custom_data': {},
        'ros_distro': ros_distro,
    }
    return yaml.safe_dump(document, sort_keys=False, default_flow_style=False).strip()
