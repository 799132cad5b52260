"""The launcher's observer: an in-process node that keeps the graph's messages of a run.

It subscribes raw (the CDR bytes, never decoded on the way; keep last 10000, so nothing is
lost while its thread sleeps between looks) to the topics a run's trace is
built from (:data:`~wmr_dualloop.interfaces.INNER_TOPICS` and the two status topics), keeps
the bytes, follows the newest stamps (the launcher's progress), and, with ``record``, writes
them and every other graph topic to an MCAP file through the recorder's
:class:`~wmr_dualloop.nodes.recorder_node.TopicRecorder` (no second subscription). At the end
:meth:`GraphObserver.builder` decodes what it kept into a
:class:`~wmr_dualloop.analysis.trace.TraceBuilder`.

It is an observer of the graph (:mod:`wmr_dualloop.nodes.receipts`): once it has matched
every topic it reads it sends receipts of the odometry it has taken, for which the plant
(``wait_for_observers``) waits before t = 0 and, in lockstep, all along the run.

A malformed message (too short for its header, a status array without data) is counted in
``malformed`` and left out, as the nodes drop theirs; the spin thread's own failure (a bug) is
kept in :attr:`ObserverThread.failure` for the launcher to report, never swallowed.
"""

import math
import struct
import threading
import time

from ..interfaces import (INNER_TOPICS, LMPC_STATUS_FIELDS, PLANT_STATUS_FIELDS, STATUS_TOPICS,
                          TOPICS, message_class)

OBSERVED = INNER_TOPICS + ('ground_truth',) + STATUS_TOPICS + ('/diagnostics',)
# The time of a status row on the run's own scale (the plant's simulated t; the LMPC's step in
# trajectory time, not its odometry stamp, which a robot on the system clock has at ~1.8e9 s).
STATUS_TIME = {'plant_status': PLANT_STATUS_FIELDS.index('stamp'),
               'lmpc_status': LMPC_STATUS_FIELDS.index('trajectory_time')}
PERIOD = 0.02     # s between the observer's looks at its subscriptions


def make_observer(context, namespace=None, record=None, config_path=None, metadata=None):
    """A :class:`GraphObserver` node (imports rclpy)."""
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message

    from ..nodes import header_stamp_ns, qos
    from ..nodes.receipts import Receipts

    class GraphObserver(Node):
        """Raw subscriptions on the graph's topics; the messages are decoded at the end."""

        def __init__(self):
            super().__init__('wmr_launch_observer', namespace=namespace, context=context,
                             start_parameter_services=False)
            self.types = {topic: message_class(TOPICS[topic].type) for topic in OBSERVED}
            self.received = []
            self.newest = {}            # topic -> newest header stamp [ns]
            self.plant_stamp = None     # newest plant_status stamp [s]
            self.outer_stamp = None     # newest lmpc_status trajectory time [s]
            self.malformed = {}
            self.first_wall = self.last_wall = math.nan
            self.subscriptions_by_topic = {
                topic: self.create_subscription(kind, topic, self._callback(topic),
                                                qos('observer'), raw=True)
                for topic, kind in self.types.items()}
            self.tap = None
            if record:
                from ..nodes.recorder_node import TopicRecorder, run_metadata
                from ..recording import GRAPH_TOPICS
                self.tap = TopicRecorder(
                    self, record, [t for t in GRAPH_TOPICS if t not in self.types],
                    fed=list(self.types), metadata=run_metadata(self, config_path, metadata))
            self.receipts = Receipts(self, self._reads)

        def _reads(self):
            own = [(self.resolve_topic_name(t), s) for t, s in self.subscriptions_by_topic.items()]
            return own + (self.tap.subscriptions() if self.tap else [])

        def _drop(self, topic):
            self.malformed[topic] = self.malformed.get(topic, 0) + 1

        def _callback(self, topic):
            received = self.received
            kind = self.types[topic]

            def on_message(raw):
                now = time.perf_counter()
                try:
                    stamp = deserialize_message(raw, kind).data[STATUS_TIME[topic]] \
                        if topic in STATUS_TOPICS else header_stamp_ns(raw)
                except (struct.error, IndexError):
                    self._drop(topic)
                    return
                received.append((topic, raw))
                if self.tap:
                    self.tap.write(topic, raw)
                if topic == '/diagnostics':
                    return
                if topic == 'plant_status':
                    self.plant_stamp, self.last_wall = stamp, now
                elif topic == 'lmpc_status':
                    self.outer_stamp = stamp
                else:
                    if stamp > self.newest.get(topic, -1):
                        self.newest[topic] = stamp
                    if topic == 'odom':
                        self.receipts.received(stamp)
                        if math.isnan(self.first_wall):
                            self.first_wall = now
            return on_message

        def samples(self):
            """The :class:`~wmr_dualloop.recording.samples.SampleLog` of the stamped topics
            received (absolute names)."""
            from ..recording.samples import SampleLog
            log = SampleLog()
            for topic, raw in list(self.received):
                if topic not in STATUS_TOPICS and topic != '/diagnostics':
                    log.add(self.resolve_topic_name(topic), header_stamp_ns(raw))
            return log

        def publishers(self, topic):
            """Number of publishers matched with the subscription on ``topic``."""
            return self.subscriptions_by_topic[topic].get_publisher_count()

        def builder(self, pulse_window=None):
            """A :class:`TraceBuilder` fed with everything received so far, and the
            :class:`DiagnosticsTimeline` as its ``timeline``."""
            from ..analysis.diagnostics import DiagnosticsTimeline
            from ..analysis.trace import TraceBuilder
            builder = TraceBuilder(pulse_window)
            builder.timeline = DiagnosticsTimeline()
            for topic, raw in list(self.received):
                msg = deserialize_message(raw, self.types[topic])
                if topic == '/diagnostics':
                    builder.timeline.add(msg)
                else:
                    builder.add(topic, msg)
            for topic, count in self.malformed.items():
                builder.malformed[topic] = builder.malformed.get(topic, 0) + count
            builder.wall_time = self.last_wall - self.first_wall
            return builder

    return GraphObserver()


class ObserverThread:
    """Spins an observer's executor in a thread until its context shuts down.

    Nothing there is urgent: it takes what has queued up every :data:`PERIOD`, so the process
    wakes 50 times a second instead of for each of ~10 messages per step. An exception other
    than the context's shutdown ends the thread and is kept in :attr:`failure`.
    """

    def __init__(self, executor, context):
        self.executor, self.context = executor, context
        self.failure = None
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        import rclpy
        from rclpy.executors import ExternalShutdownException
        from rclpy.task import Future
        never = Future()
        try:
            while rclpy.ok(context=self.context):
                self.executor.spin_until_future_complete(never, timeout_sec=0.0)
                time.sleep(PERIOD)
        except ExternalShutdownException:
            pass
        except Exception as exc:  # noqa: BLE001 (reported by the launcher, not swallowed)
            if rclpy.ok(context=self.context):
                self.failure = exc

    def join(self, timeout=5.0):
        """Wait for the thread after the context has shut down."""
        self._thread.join(timeout=timeout)
