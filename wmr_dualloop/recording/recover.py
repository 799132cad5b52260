"""Turn an unfinished MCAP file (recorder killed: no summary, no end magic) into a finished one.

The input is read front to back with mcap's :class:`~mcap.stream_reader.StreamReader`, which
hands out the records of a chunk only once the whole chunk has been read and decompressed (and
its CRC checked), so every message kept comes from a complete chunk; reading stops at the first
record that is cut off or damaged. Schemas, channels (with their metadata), messages (bytes
and times unchanged) and Metadata records other than ``rosbag2`` are written again through
:class:`.writer.Recorder`, which adds a fresh ``rosbag2`` metadata record and the summary.
"""

import dataclasses
import os

from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from .writer import PROFILE, WMR_METADATA, Recorder, RecordingError


@dataclasses.dataclass
class Recovery:
    """What :func:`recover` found."""

    messages: int = 0
    topics: dict = dataclasses.field(default_factory=dict)   # topic -> messages
    complete: bool = False     # the input had its footer (nothing was missing)
    stopped_at: str = ''       # why reading stopped early, '' if it reached the footer
    first_time: int = 0
    last_time: int = 0


def recover(source, destination, flush_period=1.0):
    """Copy every complete chunk of ``source`` into the finished MCAP file ``destination``.

    Return a :class:`Recovery`; raise :class:`RecordingError` if ``source`` is not MCAP.
    """
    source, destination = os.fspath(source), os.fspath(destination)
    if os.path.abspath(source) == os.path.abspath(destination):
        raise RecordingError('--recover needs two different files')
    try:
        stream = open(source, 'rb')
    except OSError as exc:
        raise RecordingError(f'cannot read {source}: {exc.strerror}') from None
    result = Recovery()
    with stream:
        records = StreamReader(stream, validate_crcs=True).records
        try:
            header = next(records)
        except Exception as exc:  # noqa: BLE001 (any failure here means: not MCAP)
            raise RecordingError(f'{source}: not an MCAP file ({_describe(exc)})') from None
        if not isinstance(header, Header) or header.profile != PROFILE:
            raise RecordingError(f'{source}: not a ROS 2 MCAP file (profile '
                                 f'{getattr(header, "profile", None)!r}, expected {PROFILE!r})')
        schemas, channels = {}, {}
        out = Recorder(destination, flush_period=flush_period)
        try:
            _copy(records, out, schemas, channels, result)
        finally:
            out.close()
    result.topics = out.topic_counts()
    return result


def _copy(records, out, schemas, channels, result):
    while True:
        try:
            record = next(records)
        except StopIteration:
            result.stopped_at = 'end of file before the footer'
            return
        except Exception as exc:  # noqa: BLE001 (cut-off records, CRC and zstd errors alike)
            result.stopped_at = _describe(exc)
            return
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            topic = _topic_of(record.channel_id, out, schemas, channels)
            out.write(topic, record.data, record.log_time, record.publish_time, record.sequence)
            result.messages += 1
            result.first_time = min(result.first_time or record.log_time, record.log_time)
            result.last_time = max(result.last_time, record.log_time)
        elif isinstance(record, Metadata) and record.name != 'rosbag2':
            out.add_metadata(record.name, record.metadata)
        elif isinstance(record, Footer):
            result.complete = True
            return


def _topic_of(channel_id, out, schemas, channels):
    channel = channels.get(channel_id)
    if channel is None:
        raise RecordingError(f'message on channel {channel_id} before its Channel record')
    if not out.has_topic(channel.topic):
        found = schemas.get(channel.schema_id)
        if found is None:
            raise RecordingError(f'channel {channel.topic} refers to a missing schema')
        metadata = channel.metadata
        out.add_topic(channel.topic, found.name,
                      offered_qos=metadata.get('offered_qos_profiles', '[]'),
                      type_hash=metadata.get('topic_type_hash', ''),
                      definition=found.data.decode('utf-8'))
    return channel.topic


def _describe(exc):
    text = str(exc).strip()
    return f'{type(exc).__name__}: {text}' if text else type(exc).__name__


__all__ = ['Recovery', 'recover', 'WMR_METADATA']
