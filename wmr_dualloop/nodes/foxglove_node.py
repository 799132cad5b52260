"""``foxglove_node``: the graph's topics, live, to Foxglove over a WebSocket (foxglove-sdk).

    ros2 run wmr_dualloop foxglove_node [--ros-args -p host:=127.0.0.1 -p port:=8765
        -p backlog:=1024 -p use_sim_time:=true -r __ns:=/robot1]

then, in Foxglove: open connection -> Foxglove WebSocket -> ``ws://localhost:8765``
(``docs/foxglove.md``). Parameters: the fields of
:class:`~wmr_dualloop.live.settings.BridgeSettings` (host, port, backlog, queue_depth,
discovery_period, time_period), all read-only.

Every topic of the graph is advertised as one channel (``ros2msg`` schema from the installed
definitions, the recordings' own; ``cdr`` encoding): the graph's topics
(:data:`~wmr_dualloop.recording.GRAPH_TOPICS`) from the start, so that a layout can subscribe
before the publishers appear, and every other topic under the node's namespace once
discovery sees it (a robot's own topics). A channel stays advertised when its publishers go:
a viewer of a node that was killed keeps its panels, which stop updating.

A topic is subscribed on the ROS side only while a client is subscribed to its channel (so an
unwatched topic costs nothing, not even a DDS reader), except latched topics (every publisher
offers transient local: ``reference_path``, ``trajectory``), which are always subscribed so
that their newest message is kept and sent to a client when it subscribes. Subscriptions are
raw: the serialized bytes go to the server as received, stamped with the node's clock at
arrival; their QoS follows the publishers' offers (:mod:`.raw_topics`). Clients' subscription
changes are applied, and the node's time (``/clock`` with ``use_sim_time``, else system time)
is broadcast, every ``time_period`` of wall time, so Foxglove's timeline follows the graph in
lockstep and in realtime. At 1 Hz of wall time ``/diagnostics`` gets one status of the bridge
(clients, channels, forwarded messages, the backlog bound and policy).

The bridge is an observer of the graph (:mod:`.receipts`): it always takes ``odom`` (one more
raw subscription, whose stamps it acknowledges on ``received``), and is ready once every topic
it subscribes has its publishers matched, so a lockstep plant with ``wait_for_observers``
never outpaces its ROS subscriptions (``queue_depth``). A client slower than the graph loses
the oldest of its ``backlog`` instead: the graph does not wait for a viewer's network.
"""

import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from ..live.server import LiveServer
from ..live.settings import BridgeSettings
from ..recording import GRAPH_TOPICS
from ..recording.schema import SchemaError
from ..interfaces import message_class
from . import header_stamp_ns, listen, main_loop
from .diagnostics import OK, WARN, Diagnostics
from .parameters import declare_config
from .raw_topics import describe, kind_needs, offer_needs, request_profile
from .receipts import Receipts


class _Topic:
    __slots__ = ('type_name', 'need', 'request', 'subscription')

    def __init__(self, type_name):
        self.type_name = type_name
        self.need = None           # (reliable, transient_local) the offers ask for
        self.request = None        # the one of the current subscription
        self.subscription = None


class FoxgloveBridgeNode(Node):
    """The ``foxglove_bridge`` node: a :class:`LiveServer` fed with the graph's topics."""

    NODE_NAME = 'foxglove_bridge'

    def __init__(self, **kwargs):
        """Read the parameters, start the server, advertise the known topics."""
        super().__init__(self.NODE_NAME, **kwargs)
        self.settings = declare_config(self, BridgeSettings)
        self._known = {self.resolve_topic_name(name): spec
                       for name, spec in GRAPH_TOPICS.items()}
        self._topics = {}               # absolute name -> _Topic (advertised)
        self._unsupported = {}          # absolute name -> why it is not advertised
        self._last_time = None
        self.server = LiveServer(self.settings, self.get_fully_qualified_name())
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.settings.discovery_period, self.discover, clock=steady)
        self.create_timer(self.settings.time_period, self.tick, clock=steady)
        self.diagnostics = Diagnostics(self, self.status, clock=steady)
        self.receipts = Receipts(self, self._reads)
        self._odom_sub = listen(self, 'odom', lambda raw: self.receipts.received(
            header_stamp_ns(raw)), raw=True)
        self.discover()
        self.server.start()     # after the known topics: see LiveServer.start
        logger = self.get_logger()
        logger.info(f'serving {self.server.url} ({len(self._topics)} topics; backlog '
                    f'{self.settings.backlog} messages per client)')
        if not self.settings.loopback:
            logger.warning(f'host {self.settings.host}: '
                           + ('every interface' if self.settings.wildcard else
                              'a non-loopback address')
                           + ' listens: any machine that reaches it can read every topic')
        self.diagnostics.start()

    def _reads(self):
        return [(self.resolve_topic_name('odom'), self._odom_sub)] + [
            (name, t.subscription) for name, t in self._topics.items()
            if t.subscription is not None]

    def _in_scope(self, name):
        namespace = self.get_namespace().rstrip('/')
        return name in self._known or name.startswith(namespace + '/')

    def discover(self):
        """Advertise new topics, follow the publishers' offers, apply subscriptions."""
        graph = dict(self.get_topic_names_and_types())
        for name in set(self._known) | {n for n in graph if self._in_scope(n)}:
            known = self._known.get(name)
            types = graph.get(name) or []
            type_name = types[0] if types else (known[0] if known else None)
            if type_name is None or self._unsupported.get(name, (None,))[0] == type_name:
                continue
            infos = [i for i in self.get_publishers_info_by_topic(name)
                     if i.topic_type == type_name]
            topic = self._topics.get(name)
            if topic is None or topic.type_name != type_name:
                topic = self._advertise(name, type_name, topic)
                if topic is None:
                    continue
            if infos:
                topic.need = offer_needs([i.qos_profile for i in infos])
            elif topic.need is None:
                topic.need = kind_needs(known[1] if known else None)
            self.server.advertise(name, type_name, latched=topic.need[1])
        self._apply_subscriptions()

    def _advertise(self, name, type_name, old):
        why = None
        if message_class(type_name) is None:
            why = f'type {type_name} is not installed'
        else:
            try:
                self.server.advertise(name, type_name)
            except SchemaError as exc:
                why = str(exc)
        if why is not None:
            self._unsupported[name] = (type_name, why)
            self.get_logger().warning(f'{name}: not advertised: {why}')
            return None
        self._unsupported.pop(name, None)
        if old is not None and old.subscription is not None:
            self.destroy_subscription(old.subscription)
        topic = self._topics[name] = _Topic(type_name)
        return topic

    def _apply_subscriptions(self):
        """Subscribe the topics clients watch, and the latched ones; drop the others."""
        watched = self.server.subscribed_topics()
        for name, topic in self._topics.items():
            wanted = topic.need is not None and (name in watched or topic.need[1])
            if wanted and topic.request != topic.need:
                self._subscribe(name, topic)
            elif not wanted and topic.subscription is not None:
                self.destroy_subscription(topic.subscription)
                topic.subscription = topic.request = None

    def _subscribe(self, name, topic):
        if topic.subscription is not None:
            self.destroy_subscription(topic.subscription)
        forward, clock = self.server.forward, self.get_clock()

        def callback(data):
            forward(name, data, clock.now().nanoseconds)

        topic.subscription = self.create_subscription(
            message_class(topic.type_name), name, callback,
            request_profile(topic.need, self.settings.queue_depth), raw=True)
        topic.request = topic.need
        self.get_logger().debug(f'subscribed {name} ({topic.type_name}, '
                                f'{describe(topic.need)})')

    def tick(self):
        """Apply the clients' subscriptions; broadcast the node's time when it moved."""
        self._apply_subscriptions()
        now = self.get_clock().now().nanoseconds
        if now > 0 and now != self._last_time:     # 0: no /clock yet with use_sim_time
            self._last_time = now
            self.server.broadcast_time(now)

    def status(self):
        """The bridge's health: ``(level, message, values)`` (:mod:`.diagnostics`)."""
        values = self.server.status()
        values['ros_subscriptions'] = sum(t.subscription is not None
                                          for t in self._topics.values())
        values['time'] = 'ros (/clock)' if self.get_parameter('use_sim_time').value \
            else 'system'
        values['exposure'] = ('loopback only' if self.settings.loopback else
                              'every interface' if self.settings.wildcard else
                              f'the network of {self.settings.host}')
        message = (f'serving {values["url"]}: {values["subscribed_clients"]} client(s) '
                   f'subscribed to {values["subscribed_channels"]} of {values["channels"]} '
                   'channels')
        level = OK
        if self._unsupported:
            level = WARN
            message += f'; {len(self._unsupported)} topic(s) not advertised'
            values['not_advertised'] = ', '.join(
                f'{name} ({why})' for name, (_, why) in sorted(self._unsupported.items()))
        return level, message, values

    def destroy_node(self):
        """Stop the server (clients are disconnected), then destroy the node."""
        self.server.close()
        return super().destroy_node()


def main(args=None):
    """Entry point of ``foxglove_node``: exit 0 on SIGINT/SIGTERM, 2 on a bad parameter (or a
    host and port it cannot serve on)."""
    return main_loop(FoxgloveBridgeNode, args)


if __name__ == '__main__':
    sys.exit(main())
