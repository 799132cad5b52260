"""The ROS 2 graph: ``lmpc`` (outer loop), ``force_controller`` (inner loop), ``plant_sim``.

One node class per module, each with its ``main``; the control laws are the core's, the nodes
only convert messages to numpy arrays and back and call ``step``. This module holds what the
nodes share, without importing rclpy at module level (the trace builder also serves recordings
read without ROS): stamp and yaw conversions, message checks, and (importing rclpy when
called) the QoS profiles, the executor and the main loop.

Topics, their types and QoS: :mod:`wmr_dualloop.interfaces`.

Every inner-rate message carries the stamp of the odometry it belongs to, every outer-rate one
the stamp of the odometry it was computed from, so a recording can be re-aligned exactly.
"""

import math
import os
import struct


SPIN_TIMEOUT = 0.1   # s: longest a stop request waits for the spin loop to notice it


class MessageFilter:
    """Counts and logs the messages a node drops as malformed, so that none of them reaches a
    control law: ``check(what, ok, why)`` returns ``ok``.

    Without a ``kind`` the log is throttled; with one (a hostile stamp, a wrong frame) only
    the first of each ``(what, kind)`` is logged, with its value, and every one is counted in
    :attr:`kinds`, which the node reports on ``/diagnostics`` (:meth:`counts`).
    """

    def __init__(self, node, throttle=5.0):
        self._logger = node.get_logger()
        self._throttle = throttle
        self.dropped = {}
        self.kinds = {}

    def check(self, what, ok, why, kind=None):
        """Count and log ``what`` as dropped for ``why`` unless ``ok``; return ``ok``."""
        if not ok:
            self.dropped[what] = self.dropped.get(what, 0) + 1
            if kind is None:
                self._logger.warning(f'dropped {what}: {why} ({self.dropped[what]} so far)',
                                     throttle_duration_sec=self._throttle)
                return ok
            count = self.kinds[what, kind] = self.kinds.get((what, kind), 0) + 1
            if count == 1:
                self._logger.warning(f'dropped {what} ({kind}): {why}; the next ones of this '
                                     'kind are only counted (dropped_* on /diagnostics)')
        return ok

    def frames(self, what, frame_id, child_frame_id, frames):
        """Whether an odometry's frames are ``frames.odom`` -> ``frames.base_link`` (else
        dropped, kind ``frame``)."""
        return self.check(what, (frame_id, child_frame_id) == (frames.odom, frames.base_link),
                          f'frames {frame_id!r} -> {child_frame_id!r}, expected '
                          f'{frames.odom!r} -> {frames.base_link!r}', 'frame')

    def stamp(self, what, gate, ns, now_ns, node=None):
        """Judge the stamp ``ns`` with the :class:`~..core.stamps.StampGate` ``gate`` at the
        time ``now_ns``: ``(accepted, repeat)``. A refused stamp is dropped with its kind; the
        first of a kind far from the clock of ``node`` (when given: its time is ``now_ns``)
        says what to set if the node and the sender run on different clocks
        (:func:`.clock_check.clock_advice`)."""
        from ..core.stamps import BACKWARDS, REPEAT
        from .clock_check import clock_advice
        last = gate.last_ns
        verdict = gate.judge(ns, now_ns)
        if verdict in (None, REPEAT):
            return True, verdict == REPEAT
        why = gate.describe(verdict, ns, now_ns, last)
        if node is not None and verdict != BACKWARDS and (what, verdict) not in self.kinds:
            advice = clock_advice(ns / 1e9, now_ns / 1e9,
                                  bool(node.get_parameter('use_sim_time').value), what)
            why += '' if advice is None else f' ({advice})'
        self.check(what, False, why, verdict)
        return False, False

    def counts(self):
        """``{'dropped_<what>_<kind>': count}`` of the drops of a kind, for diagnostics."""
        return {f'dropped_{what}_{kind}': count for (what, kind), count in self.kinds.items()}


def finite(values):
    """Whether every number in ``values`` is finite."""
    return all(math.isfinite(v) for v in values)


def stamp_ns(stamp):
    """``builtin_interfaces/Time`` -> integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_stamp(stamp, ns):
    """Write integer nanoseconds into a ``builtin_interfaces/Time`` (or Duration)."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def yaw_to_quaternion(quaternion, yaw):
    """Write the rotation by ``yaw`` about z into a ``geometry_msgs/Quaternion``."""
    quaternion.x = quaternion.y = 0.0
    quaternion.z = math.sin(0.5 * yaw)
    quaternion.w = math.cos(0.5 * yaw)


def _yaw(qx, qy, qz, qw):
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def quaternion_to_yaw(q):
    """Yaw [rad] in (-pi, pi] of a ``geometry_msgs/Quaternion``."""
    return _yaw(q.x, q.y, q.z, q.w)


_CDR_KINDS = {b'\x00\x00': '>', b'\x00\x01': '<'}   # plain CDR, big / little endian


def read_odometry(raw):
    """``(stamp_ns, [x, y, theta], [v, omega], frame_id, child_frame_id)`` of a serialized
    nav_msgs/Odometry.

    The controllers read only these numbers of each odometry message; taking them from the
    CDR bytes at their offsets costs a few microseconds where building the Python message
    (two 36-element covariance arrays) costs about sixty, and it is on the inner loop's
    critical path. Any other encapsulation falls back to rclpy's deserialisation.
    """
    order = _CDR_KINDS.get(raw[:2])
    if order is None:
        from nav_msgs.msg import Odometry
        from rclpy.serialization import deserialize_message
        msg = deserialize_message(raw, Odometry)
        pose, twist = msg.pose.pose, msg.twist.twist
        return (stamp_ns(msg.header.stamp),
                [pose.position.x, pose.position.y, quaternion_to_yaw(pose.orientation)],
                [twist.linear.x, twist.angular.z], msg.header.frame_id, msg.child_frame_id)
    # Offsets count from the end of the 4-byte encapsulation header; the header's stamp and
    # frame_id, then child_frame_id (strings: uint32 length with the NUL, aligned to 4), then
    # pose.pose (7 doubles, aligned to 8), pose.covariance (36), twist.twist (6), ...
    (length,) = struct.unpack_from(order + 'I', raw, 12)
    frame_id = bytes(raw[16:16 + max(length - 1, 0)]).decode('utf-8', 'replace')
    offset = (12 + length + 3) & ~3
    (length,) = struct.unpack_from(order + 'I', raw, 4 + offset)
    child = bytes(raw[8 + offset:8 + offset + max(length - 1, 0)]).decode('utf-8', 'replace')
    offset = (offset + 4 + length + 7) & ~7
    x, y, _, qx, qy, qz, qw = struct.unpack_from(order + '7d', raw, 4 + offset)
    v, = struct.unpack_from(order + 'd', raw, 4 + offset + 344)
    omega, = struct.unpack_from(order + 'd', raw, 4 + offset + 384)
    return header_stamp_ns(raw), [x, y, _yaw(qx, qy, qz, qw)], [v, omega], frame_id, child


def header_stamp_ns(raw):
    """Stamp [ns] of a serialized (CDR) message whose first field is a std_msgs/Header."""
    order = _CDR_KINDS.get(raw[:2], '<')
    sec, nanosec = struct.unpack_from(order + 'iI', raw, 4)
    return sec * 1_000_000_000 + nanosec


def qos(kind):
    """The QoS profile of a kind of topic (rclpy imported here).

    - ``command``: reliable, keep last 100, volatile: lockstep needs every desired velocity,
      plan and torque message, and so does a recording: a reliable writer keeps only its
      last ``depth`` samples for a reader that has not acknowledged them, and at lockstep's
      ~400 torques/s a recorder descheduled for 25 ms lost some with 10;
    - ``state``: reliable, keep last 100, volatile, for odometry and the published estimates
      and status: the lmpc node answers every odometry with its reference but may fall up to
      an outer period (20 samples) behind the plant in lockstep, and a recording must see
      every sample;
    - ``latched``: reliable, transient local, depth 1, for ``reference_path``, published once;
    - ``clock``: best effort, depth 1, the profile of rclpy's own ``/clock`` subscription;
    - ``observer``: reliable, keep last 10000, for the launcher's subscriptions, whose reader
      must not drop samples while its thread is busy.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    reliable = dict(history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
    if kind == 'command':
        return QoSProfile(depth=100, **reliable)
    if kind == 'state':
        return QoSProfile(depth=100, **reliable)
    if kind == 'observer':
        return QoSProfile(depth=10000, **reliable)
    if kind == 'latched':
        return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    if kind == 'clock':
        return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.BEST_EFFORT)
    raise ValueError(f'unknown QoS kind {kind!r}')


def topic_qos(name):
    """The QoS profile of the graph's topic ``name`` (:data:`wmr_dualloop.interfaces.TOPICS`)."""
    from ..interfaces import TOPICS
    return qos(TOPICS[name].qos)


def advertise(node, name):
    """``node``'s publisher of the graph's topic ``name``, with its type and QoS."""
    from ..interfaces import TOPICS, message_class
    return node.create_publisher(message_class(TOPICS[name].type), name, topic_qos(name))


def listen(node, name, callback, raw=False):
    """``node``'s subscription to the graph's topic ``name``, with its type and QoS."""
    from ..interfaces import TOPICS, message_class
    return node.create_subscription(message_class(TOPICS[name].type), name, callback,
                                    topic_qos(name), raw=raw)


def make_executor(context=None):
    """The executor the node processes spin: rclpy's EventsExecutor (about twice as fast
    per message here) unless ``WMR_EXECUTOR=single`` asks for the SingleThreadedExecutor."""
    choice = os.environ.get('WMR_EXECUTOR', 'events')
    if choice == 'events':
        try:
            from rclpy.experimental.events_executor import EventsExecutor
        except ImportError:
            pass
        else:
            return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


def spin(executor, stopped, context=None):
    """Spin until ``stopped()`` or the context shuts down. The waits are bounded
    (:data:`SPIN_TIMEOUT`) so a stop request is seen between callbacks (the EventsExecutor's
    own ``spin`` returns only when the context shuts down)."""
    import rclpy
    from rclpy.task import Future
    never = Future()
    while rclpy.ok(context=context) and not stopped():
        executor.spin_until_future_complete(never, timeout_sec=SPIN_TIMEOUT)


class Interrupted(BaseException):
    """A stop signal that came before the node process spins (a BaseException, like
    KeyboardInterrupt, so that no ``except Exception`` on the way swallows it)."""


class StopSignals:
    """SIGINT and SIGTERM of a node process, from its first instant to its end.

    Until :meth:`spinning`, a signal raises :class:`Interrupted` wherever the process is
    (importing rclpy and numpy, ``rclpy.init``, building the node: a second or more), which the
    entry point turns into a clean exit; from then on it only sets a flag that the spin loop
    checks between callbacks (rclpy's own handler would shut the context down under a running
    callback, whose next publish then fails with a FATAL "publisher's context is invalid").
    """

    def __init__(self):
        import signal
        import sys
        self.received = []
        self._raising = True
        self._previous = {number: signal.signal(number, self._handle)
                          for number in (signal.SIGINT, signal.SIGTERM)}
        # Raised where Python cannot propagate it (a finaliser, a callback from C), it would
        # be printed as "Exception ignored"; the flag stops the process all the same.
        self._unraisable = sys.unraisablehook
        sys.unraisablehook = self._ignore_interrupted

    def _ignore_interrupted(self, unraisable):
        if not isinstance(unraisable.exc_value, Interrupted):
            self._unraisable(unraisable)

    def _handle(self, number, _frame):
        self.received.append(number)
        if self._raising:
            self._raising = False
            raise Interrupted

    def spinning(self):
        """From now on a signal only sets the flag (:attr:`received`)."""
        self._raising = False

    def restore(self):
        """Put back the handlers found at construction."""
        import signal
        import sys
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        sys.unraisablehook = self._unraisable


_signals = []   # the process's StopSignals, once a node executable has installed them


def stop_signals():
    """The process's :class:`StopSignals`, installed at the first call."""
    if not _signals:
        _signals.append(StopSignals())
    return _signals[0]


def main_loop(node_class, args=None):
    """``main`` of a node executable, after the Jazzy ``composed.py`` pattern: init, build the
    node, spin, destroy the node, ``try_shutdown``.

    SIGINT or SIGTERM at any moment ends the process within a spin timeout with status 0 and
    no traceback (:class:`StopSignals`; :mod:`.executable` installs them before the node's
    imports). ``-p`` values of the command line win over every parameter file
    (:mod:`.arguments`); a parameter file that cannot be read, whose section for this node
    holds a parameter the node does not have, or a ``-p`` the node does not have, is refused.
    A configuration error ends the process with status 2 and one line naming the parameter.
    """
    import sys
    argv = list(sys.argv if args is None else args)
    signals = stop_signals()
    node = None
    try:
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from ..core.errors import ConfigError
        from .arguments import command_line_overrides
        try:
            overrides = command_line_overrides(argv, node_class.NODE_NAME)
            try:
                rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
            except RuntimeError as exc:   # rclpy's RCLError: arguments rcl refuses
                raise ConfigError(' '.join(str(exc).split(', at ')[0].split())) from None
            node = node_class(parameter_overrides=overrides)
            executor = make_executor()
            executor.add_node(node)
            signals.spinning()
            try:
                spin(executor, lambda: bool(signals.received))
            finally:
                executor.shutdown()
        except ConfigError as exc:
            sys.stderr.write(f'[{node_class.NODE_NAME}] configuration error: {exc}\n')
            return 2
        finally:
            signals.spinning()   # a signal during the clean-up must not interrupt it
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    except Interrupted:
        return 0
    except Exception:
        if signals.received:   # raised by the interrupted code (a C extension's import)
            return 0
        raise
    finally:
        signals.restore()
        _signals.clear()
    return 0
