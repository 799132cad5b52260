"""Open a recording for analysis: check it, find the graph's topics, yield decoded messages.

Every problem with the file is a :class:`RecordingReadError` whose text names the file and
what is wrong or missing (not MCAP, unfinished, not the ``ros2`` profile, a topic absent),
so that command-line tools print one line instead of a traceback.

Messages are decoded by rosbags from the schemas stored in the file (or, on request, by
``rclpy.serialization.deserialize_message`` into the installed message classes).
"""

import dataclasses
import os

from mcap.exceptions import McapError
from mcap.reader import make_reader

from ..core.errors import WmrError
from ..interfaces import message_class
from .samples import SAMPLES_METADATA, STAMPED_TYPES, SampleLog, from_metadata
from .writer import PROFILE, WMR_METADATA

MCAP_MAGIC = b'\x89MCAP0\r\n'


class RecordingReadError(WmrError, ValueError):
    """A recording cannot be analysed; the message says why."""


@dataclasses.dataclass
class Recording:
    """The summary of one finished MCAP recording."""

    path: str
    namespace: str                # '' or '/robot1'
    topics: dict                  # absolute topic -> message type
    counts: dict                  # absolute topic -> messages
    metadata: dict                # the wmr_dualloop metadata record ({} if absent)
    library: str
    samples: dict = None          # the recorder's account of the samples (None if absent)

    def absolute(self, name):
        """Return the absolute topic of a relative graph name (``/clock`` stays)."""
        return name if name.startswith('/') else f'{self.namespace}/{name}'

    def require(self, names, path_label=None):
        """Raise unless every relative topic in ``names`` was recorded with messages."""
        missing = [n for n in names if not self.counts.get(self.absolute(n))]
        if missing:
            label = path_label or self.path
            present = ', '.join(sorted(self.topics)) or 'none'
            raise RecordingReadError(
                f'{label}: missing topic(s) {", ".join(self.absolute(n) for n in missing)} '
                f'(recorded: {present})')


def _check_file(path):
    try:
        with open(path, 'rb') as stream:
            start = stream.read(len(MCAP_MAGIC))
            stream.seek(0, os.SEEK_END)
            size = stream.tell()
            stream.seek(max(size - len(MCAP_MAGIC), 0))
            end = stream.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise RecordingReadError(f'{path}: cannot read it ({exc.strerror})') from None
    if start != MCAP_MAGIC:
        raise RecordingReadError(f'{path}: not an MCAP file (it does not start with the MCAP '
                                 'magic bytes)')
    if size < 2 * len(MCAP_MAGIC) or end != MCAP_MAGIC:
        raise RecordingReadError(
            f'{path}: unfinished or truncated MCAP file (no summary and end magic, as when '
            f'the recorder was killed); recover it with: wmr-analyze --recover {path} '
            'FIXED.mcap')


def open_recording(path, namespace=None):
    """Check ``path`` and return its :class:`Recording`.

    ``namespace`` (e.g. ``/robot1``) defaults to the one stored by the recorder, else to the
    namespace of the single ``odom`` topic in the file, else none.
    """
    path = os.fspath(path)
    _check_file(path)
    try:
        with open(path, 'rb') as stream:
            reader = make_reader(stream)
            header = reader.get_header()
            summary = reader.get_summary()
            metadata, samples = {}, None
            if summary is not None:
                for record in reader.iter_metadata():
                    if record.name == WMR_METADATA:
                        metadata = dict(record.metadata)
                    elif record.name == SAMPLES_METADATA:
                        samples = from_metadata(record.metadata)
    except (McapError, EOFError, ValueError, OSError) as exc:
        raise RecordingReadError(f'{path}: damaged MCAP file ({type(exc).__name__}: {exc}); '
                                 f'try: wmr-analyze --recover {path} FIXED.mcap') from None
    if summary is None or summary.statistics is None:
        raise RecordingReadError(f'{path}: MCAP file without a summary (statistics and '
                                 'index); rewrite it with: wmr-analyze --recover')
    if header.profile != PROFILE:
        raise RecordingReadError(f'{path}: MCAP profile {header.profile!r}, expected '
                                 f'{PROFILE!r} (a ROS 2 recording)')
    topics, counts = {}, {}
    for channel in summary.channels.values():
        found = summary.schemas.get(channel.schema_id)
        topics[channel.topic] = found.name if found else ''
        counts[channel.topic] = summary.statistics.channel_message_counts.get(channel.id, 0)
    if namespace is None:
        namespace = metadata.get('namespace')
    if namespace is None:
        odoms = [t for t, kind in topics.items()
                 if t.endswith('/odom') and kind == 'nav_msgs/msg/Odometry']
        namespace = odoms[0][:-len('/odom')] if len(odoms) == 1 else ''
    namespace = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return Recording(path=path, namespace=namespace, topics=topics, counts=counts,
                     metadata=metadata, library=header.library, samples=samples)


def _rclpy_decoder(summary, path):
    from rclpy.serialization import deserialize_message
    classes = {}

    def decode(schema, data):
        cls = classes.get(schema.name)
        if cls is None:
            cls = classes[schema.name] = message_class(schema.name)
            if cls is None:
                raise RecordingReadError(f'{path}: message type {schema.name} is not installed')
        return deserialize_message(data, cls)
    return decode


def _rosbags_decoder(summary, path):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.EMPTY)
    for found in summary.schemas.values():
        try:
            store.register(get_types_from_msg(found.data.decode('utf-8'), found.name))
        except Exception as exc:  # noqa: BLE001 (parser errors of several kinds)
            raise RecordingReadError(f'{path}: the schema of {found.name} does not parse '
                                     f'({type(exc).__name__}: {exc})') from None
    return lambda schema, data: store.deserialize_cdr(data, schema.name)


DECODERS = {'rosbags': _rosbags_decoder, 'rclpy': _rclpy_decoder}


def iter_messages(recording, names, decoder='rosbags'):
    """Yield ``(relative name, log_time_ns, message)`` for the relative topics ``names``.

    Messages come in the order they were recorded (file order: as the recorder received them).

    ``decoder`` ``'rosbags'`` (default, about twice as fast) builds the types from the file's
    own schemas, so no ROS installation is needed; ``'rclpy'`` gives the installed message
    classes, the objects a live subscriber receives. Both have the same field names.
    """
    wanted = {recording.absolute(n): n for n in names}
    path = recording.path
    try:
        with open(path, 'rb') as stream:
            reader = make_reader(stream)
            decode = DECODERS[decoder](reader.get_summary(), path)
            for found, channel, message in reader.iter_messages(topics=list(wanted),
                                                                log_time_order=False):
                try:
                    decoded = decode(found, message.data)
                except Exception as exc:  # noqa: BLE001 (each decoder raises its own kinds)
                    raise RecordingReadError(
                        f'{path}: a message on {channel.topic} does not decode as '
                        f'{found.name} ({type(exc).__name__})') from None
                yield wanted[channel.topic], message.log_time, decoded
    except (McapError, EOFError, OSError) as exc:
        raise RecordingReadError(f'{path}: damaged MCAP file ({type(exc).__name__}: {exc}); '
                                 f'try: wmr-analyze --recover {path} FIXED.mcap') from None


def recorded_samples(recording):
    """The account of the samples of a recording (:mod:`.samples`): the recorder's, or, for a
    file without one (another recorder, a recovered file), counted from the stamps in it."""
    if recording.samples is not None:
        return recording.samples
    from ..nodes import header_stamp_ns
    log = SampleLog()
    try:
        with open(recording.path, 'rb') as stream:
            reader = make_reader(stream)
            for found, channel, message in reader.iter_messages(log_time_order=False):
                if found is not None and found.name in STAMPED_TYPES \
                        and channel.topic != '/diagnostics':
                    log.add(channel.topic, header_stamp_ns(message.data))
    except (McapError, EOFError, OSError) as exc:
        raise RecordingReadError(f'{recording.path}: damaged MCAP file ({type(exc).__name__}: '
                                 f'{exc})') from None
    return log.summary()
