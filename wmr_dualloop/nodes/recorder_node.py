"""``recorder_node``: record topics of the graph to an MCAP file, byte for byte.

    ros2 run wmr_dualloop recorder_node --ros-args -p output:=run.mcap [-p topics:=[odom,...]]
        [-p config:=config/paper.yaml] [-p flush_period:=0.5] [-p duration:=0.0]
        [-r __ns:=/robot1]

Parameters (all read-only after start):

- ``output`` (string, required): the MCAP file to write;
- ``topics`` (string array, default :data:`GRAPH_TOPICS`): topics to record; relative names
  resolve against the node's namespace, so a namespaced graph is recorded with ``__ns``;
- ``flush_period`` (double, s, (0, 1], default 0.5): longest time a received message waits in
  memory before its chunk is written; a SIGKILL loses at most that much;
- ``config`` (string, default ''): the ROS parameter file of the run; its text is stored in the
  file's ``wmr_dualloop`` metadata record so that ``wmr-analyze`` can draw Fig. 17;
- ``metadata`` (string array of ``key=value``, default []): more entries for that record;
- ``duration`` (double, s of the node's clock, default 0 = until stopped): stop by itself;
- ``queue_depth`` (integer, default 1000): history depth of each subscription.

Each topic is subscribed raw (the CDR bytes as published, never deserialised) as soon as its
type is known: from the graph, or for the graph's own topics from :data:`GRAPH_TOPICS` (type
and offered QoS), so that the recorder is ready before the publishers start. Once publishers
are seen the request follows rosbag2's ``adapt_request_to_offers`` (:mod:`.raw_topics`):
reliable (transient-local) only when every publisher offers it; the subscription is recreated
when a publisher that needs another request appears. The channel is written at the first
message with the publishers' offered QoS profiles. SIGINT, SIGTERM and the end of
``duration`` finish the file (summary, index and end magic), with the account of every
stamped topic (samples, first and last stamp, the gaps against its period:
:mod:`wmr_dualloop.recording.samples`) in the metadata record ``wmr_dualloop_samples``.

The node is an observer of the graph (:mod:`.receipts`): once it has matched every recorded
topic's publishers it sends receipts of the odometry it has taken on ``received``, so a
lockstep plant with ``wait_for_observers`` starts only when it is ready and never outpaces
it.

:class:`TopicRecorder` is the same recorder for another node, e.g. the launcher's observer,
which feeds it the messages it already receives.
"""

import os
import signal
import sys
import time

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from ..core.errors import WmrError
from ..recording import GRAPH_TOPICS
from ..recording.samples import SAMPLES_METADATA, STAMPED_TYPES, SampleLog, to_metadata
from ..recording.writer import Recorder, RecordingError
from . import header_stamp_ns, make_executor
from ..interfaces import message_class
from .receipts import Receipts
from .raw_topics import describe, kind_needs, offer_needs, request_profile

DISCOVERY_PERIOD = 0.1   # s of wall time between looks at the graph for missing topics


class _Topic:
    def __init__(self, name, fed):
        self.name = name
        self.fed = fed            # the node's own callbacks pass its messages to write()
        self.type_name = None
        self.subscription = None
        self.request = None       # (reliable, transient_local) of the subscription
        self.offers = []          # offered QoS profiles of the publishers seen
        self.type_hash = None
        self.stamped = False      # its messages start with a stamp (accounted for)


def run_metadata(node, config=None, entries=(), topics=()):
    """Return the ``wmr_dualloop`` metadata record of a recording made by ``node``.

    ``config`` is the run's parameter file (its text is stored), ``entries`` ``key=value``
    strings or a dict of more entries.
    """
    record = {'recorder': f'wmr_dualloop {node.get_name()} (pid {os.getpid()})',
              'namespace': node.get_namespace(), 'topics': ','.join(topics),
              'started_unix_time': f'{time.time():.6f}',
              'clock': 'ros' if node.get_parameter('use_sim_time').value else 'system'}
    if config:
        try:
            with open(config, encoding='utf-8') as stream:
                record['config_yaml'] = stream.read()
        except OSError as exc:
            raise RecordingError(f'config: cannot read {config}: {exc.strerror}') from None
        record['config_path'] = os.path.abspath(config)
    if isinstance(entries, dict):
        record.update({str(k): str(v) for k, v in entries.items()})
        return record
    for entry in entries:
        key, sep, value = entry.partition('=')
        if not sep or not key:
            raise RecordingError(f'metadata: {entry!r} is not key=value')
        record[key] = value
    return record


class TopicRecorder:
    """Record topics of ``node``'s graph to an MCAP file.

    Topics in ``topics`` (default: every graph topic) are subscribed raw by this object on
    ``node``; topics in ``fed`` are ones the node already receives raw, whose callbacks pass
    the bytes to :meth:`write` (the launcher's observer: no second subscription). The stamps
    of the stamped topics go to :attr:`samples` (a
    :class:`~wmr_dualloop.recording.samples.SampleLog`), accounted for in the file at
    :meth:`close`. Names are
    relative to the node's namespace or absolute. Callbacks take the message only (rclpy's
    EventsExecutor fails on ``(msg, info)`` callbacks of late subscriptions), so a message's
    MCAP publish time is its log time, as the MCAP spec asks when the send time is unknown.
    """

    def __init__(self, node, output, topics=None, *, fed=(), flush_period=0.5, depth=1000,
                 metadata=None, discovery_timer=True, receipts=None):
        self.node = node
        self._depth = int(depth)
        self.samples = SampleLog()
        self.receipts = receipts       # a Receipts told of each odometry written
        self._odom = node.resolve_topic_name('odom')
        self.recorder = Recorder(output, flush_period=flush_period, metadata=metadata,
                                 flush_thread=True)
        self._known = {node.resolve_topic_name(name): spec
                       for name, spec in GRAPH_TOPICS.items()}
        fed_names = {node.resolve_topic_name(n) for n in fed}
        wanted = list(GRAPH_TOPICS) if topics is None else list(topics)
        self._topics = {}
        for name in wanted:
            resolved = node.resolve_topic_name(name)
            self._topics.setdefault(resolved, _Topic(resolved, resolved in fed_names))
        for resolved in fed_names:
            self._topics.setdefault(resolved, _Topic(resolved, True))
        self._discovery = None
        if discovery_timer:
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self._discovery = node.create_timer(DISCOVERY_PERIOD, self.discover, clock=steady)
        self.discover()

    @property
    def topics(self):
        """The absolute names of the recorded topics."""
        return sorted(self._topics)

    def subscriptions(self):
        """``(absolute topic, subscription)`` of the topics this object subscribes."""
        return [(t.name, t.subscription) for t in self._topics.values()
                if t.subscription is not None]

    def pending_topics(self):
        """Return the topics whose type is still unknown (not subscribed, or not writable)."""
        return sorted(t.name for t in self._topics.values()
                      if t.type_name is None or (t.subscription is None and not t.fed))

    def discover(self):
        """Subscribe to recorded topics that have appeared, adapt to new publishers."""
        graph = dict(self.node.get_topic_names_and_types())
        for topic in self._topics.values():
            known = self._known.get(topic.name)
            if topic.type_name is None:
                types = graph.get(topic.name) or []
                topic.type_name = types[0] if types else (known[0] if known else None)
                if topic.type_name is None:
                    continue
            infos = [i for i in self.node.get_publishers_info_by_topic(topic.name)
                     if i.topic_type == topic.type_name]
            if infos:
                topic.offers = [i.qos_profile for i in infos]
                topic.type_hash = str(infos[0].topic_type_hash)
            if topic.fed:
                continue
            if infos:
                need = offer_needs(topic.offers)
            elif topic.subscription is None:
                need = kind_needs(known[1] if known else None)
            else:
                continue
            if topic.request != need:
                self._subscribe(topic, need)
        if self._discovery is not None and not self.pending_topics():
            self._discovery.timer_period_ns = int(1e9)   # keep watching for new publishers

    def _subscribe(self, topic, need):
        msg_class = message_class(topic.type_name)
        if msg_class is None:
            self.node.get_logger().warning(
                f'{topic.name}: type {topic.type_name} is not installed; not recorded')
            topic.type_name = None
            return
        if topic.subscription is not None:
            self.node.destroy_subscription(topic.subscription)
        name = topic.name

        def callback(data):
            self._write(name, data)

        topic.subscription = self.node.create_subscription(
            msg_class, name, callback, request_profile(need, self._depth), raw=True)
        topic.request = need
        self.node.get_logger().debug(f'subscribed {name} ({topic.type_name}, {describe(need)})')

    def write(self, name, data):
        """Record the serialized message ``data`` of the topic ``name`` received just now."""
        self._write(self.node.resolve_topic_name(name), data)

    def _write(self, name, data):
        log_time = self.node.get_clock().now().nanoseconds
        recorder = self.recorder
        if recorder.closed:
            return
        if not recorder.has_topic(name):
            topic = self._topics.get(name)
            if topic is None or topic.type_name is None:
                known = self._known.get(name)
                if known is None:
                    raise RecordingError(f'{name}: not a recorded topic of known type')
                topic = self._topics.setdefault(name, _Topic(name, True))
                topic.type_name = known[0]
            infos = self.node.get_publishers_info_by_topic(name)
            if infos:
                topic.offers = [i.qos_profile for i in infos]
                topic.type_hash = str(infos[0].topic_type_hash)
            type_hash = topic.type_hash if (topic.type_hash or '').startswith('RIHS01_') \
                else None
            recorder.add_topic(name, topic.type_name, topic.offers, type_hash)
            topic = self._topics[name]
            topic.stamped = topic.type_name in STAMPED_TYPES and name != '/diagnostics'
        recorder.write(name, data, log_time)
        if self._topics[name].stamped:
            stamp = header_stamp_ns(data)
            self.samples.add(name, stamp)
            if name == self._odom and self.receipts is not None:
                self.receipts.received(stamp)

    def close(self, start_ns=None, end_ns=None, expected=()):
        """Write the account of the samples (``start_ns``, ``end_ns``: the stamps the
        ``expected`` topics were published from and to, when known) and finish the MCAP file
        (idempotent; also after the node was destroyed); the account."""
        summary = self.samples.summary(start_ns, end_ns, expected)
        if not self.recorder.closed:
            self.recorder.add_metadata(SAMPLES_METADATA, to_metadata(summary))
        self.recorder.close()
        if self._discovery is not None:
            try:
                self._discovery.cancel()
            except InvalidHandle:     # the node, and with it the timer, is already gone
                pass
        return summary


class RecorderNode(Node):
    """The ``recorder_node`` executable's node: a :class:`TopicRecorder` with parameters."""

    def __init__(self, node_name='recorder', *, extra_metadata=None, discovery_timer=True,
                 **kwargs):
        """Declare the parameters, open the file and subscribe to the known topics.

        With ``discovery_timer=False`` the caller runs :meth:`discover` between spins (every
        :data:`DISCOVERY_PERIOD` while topics are missing), as ``main`` does.
        """
        super().__init__(node_name, **kwargs)
        read_only = dict(read_only=True)
        output = self.declare_parameter('output', '', ParameterDescriptor(
            description='MCAP file to write', **read_only)).value
        topics = self.declare_parameter('topics', list(GRAPH_TOPICS), ParameterDescriptor(
            description='topics to record (relative names resolve in the node namespace)',
            **read_only)).value
        flush_period = self.declare_parameter('flush_period', 0.5, ParameterDescriptor(
            description='longest time [s] a message waits in memory before it is written',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=1.0)],
            **read_only)).value
        config = self.declare_parameter('config', '', ParameterDescriptor(
            description='ROS parameter file of the run, stored in the recording',
            **read_only)).value
        metadata = self.declare_parameter(
            'metadata', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
                description='key=value entries for the wmr_dualloop metadata record',
                **read_only)).value or []
        duration = self.declare_parameter('duration', 0.0, ParameterDescriptor(
            description='stop after this many seconds of the node clock (0: until stopped)',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e9)],
            **read_only)).value
        depth = self.declare_parameter('queue_depth', 1000, ParameterDescriptor(
            description='history depth of each subscription',
            integer_range=[IntegerRange(from_value=1, to_value=100000)], **read_only)).value
        if not output:
            raise RecordingError('parameter output: the MCAP file to write is required')
        if not topics:
            raise RecordingError('parameter topics: at least one topic is required')
        record = run_metadata(self, config, metadata, topics)
        record.update(extra_metadata or {})
        self.done = False
        self.topic_recorder = TopicRecorder(
            self, output, topics, flush_period=flush_period, depth=depth, metadata=record,
            discovery_timer=discovery_timer,
            receipts=Receipts(self, lambda: self.topic_recorder.subscriptions()))
        self.recorder = self.topic_recorder.recorder
        if duration > 0.0:
            self._stopper = self.create_timer(duration, self._stop)
        self.get_logger().info(f'recording {len(self.topic_recorder.topics)} topics to '
                               f'{output}')

    def pending_topics(self):
        """Topics not subscribed yet."""
        return self.topic_recorder.pending_topics()

    def discover(self):
        """See :meth:`TopicRecorder.discover`."""
        self.topic_recorder.discover()

    def _stop(self):
        self.done = True

    def close(self):
        """Finish the MCAP file (idempotent)."""
        self.topic_recorder.close()

    def destroy_node(self):
        """Finish the file, then destroy the node."""
        self.close()
        return super().destroy_node()


def main(args=None):
    """Entry point of ``recorder_node``.

    SIGINT and SIGTERM end the spin loop (rclpy's own handlers would shut the context down
    under the executor); the file is finished in ``finally`` either way.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, frame: stop.append(number))
    try:
        node = RecorderNode(discovery_timer=False)
        executor = make_executor()      # the EventsExecutor: a third of the CPU per message
        executor.add_node(node)
        next_look = time.monotonic() + DISCOVERY_PERIOD
        try:
            while rclpy.ok() and not node.done and not stop:
                executor.spin_once(timeout_sec=DISCOVERY_PERIOD / 2)
                now = time.monotonic()
                if now >= next_look:
                    node.discover()
                    next_look = now + (DISCOVERY_PERIOD if node.pending_topics() else 1.0)
        finally:
            executor.shutdown()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except WmrError as exc:
        print(f'recorder_node: {exc}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
