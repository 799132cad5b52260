"""A core :class:`~wmr_dualloop.core.metrics.Trace` from the graph's messages.

Fed with ``(relative topic, message)`` pairs in any order (the launcher's observer now, an
MCAP recording later; messages are read by attribute only, so decoded recordings work too):

========================  =================================================================
``odom``                  inner-rate rows: time (stamp), and the state unless ``ground_truth``
``ground_truth``          the true state ``[x, y, theta, v, omega]`` when published (the
                          plant's; ``odom`` is then what the controllers measured)
``reference``             reference ``[x_r, y_r, theta_r, v_r, omega_r]`` (same stamp)
``wheel_torques``         torques ``[tau_l, tau_r]`` (effort)
``smoothed_command``      command (twist linear.x, angular.z)
``velocity_estimate``     ``v^``, ``omega^`` (twist linear.x, angular.z)
``disturbance_estimate``  ``d^_v``, ``d^_omega`` (accel linear.x, angular.z)
``disturbance``           true lumped disturbance ``[d_v, d_omega]``
``lmpc_status``           outer rows (fields named by ``layout.dim[0].label``); ``stale``
                          rows (no odometry) are not outer steps and are skipped
``plant_status``          the pulse window (unless given) and the plant's timing figures
========================  =================================================================

Inner-rate rows are the odometry stamps; the other inner-rate topics are matched to them by
stamp. A message seen twice (a lockstep retransmission) counts once. A sample a topic missed
between two it has, up to :data:`MAX_INTERPOLATED` rows in a row (a message lost under load),
is linearly interpolated from them (yaw along the shorter arc) and counted in
:attr:`TraceBuilder.interpolated`; a missed odometry sample is a missing row (the metrics are
over the rows there are). Rows at the start or the end that some topic has not answered (a
subscriber late to match, the run stopped between two messages) are dropped; a longer gap in
the middle (a node down for a while) raises :class:`TraceError`, or with ``complete=False`` is
dropped; both kinds are counted in :attr:`TraceBuilder.dropped`. A run without our force
controller (a velocity-controlled robot) has none of its topics: torques, command and
estimates are then nan.

Times are trajectory times: the stamps minus ``t_start``, which the ``lmpc_status`` rows give
(``stamp - trajectory_time``; 0 for a recording without that field), so a run stamped with the
system clock is analysed like a simulated one. Outer rows that did not track (``stale``,
``inner_silent``, ``waiting``) are skipped. A malformed message (a wrong number of values, a
status array whose data does not fit its label) is dropped and counted in
:attr:`TraceBuilder.malformed`, as the nodes drop them.
"""

import math

import numpy as np

from ..core.errors import WmrError
from ..core.grid import seconds_to_ns
from ..core.metrics import Trace
from ..core.motion_controller import DONE, INNER_SILENT, STALE, WAITING
from ..interfaces import (FORCE_TOPICS, INNER_TOPICS, PLANT_STATUS_FIELDS, REASON_CODES,
                          WHEEL_JOINTS)
from ..nodes import quaternion_to_yaw, stamp_ns

OUTER_TOPICS = ('lmpc_status',)
MAX_INTERPOLATED = 5           # consecutive rows a topic may miss and still be interpolated
_POSES = ('odom', 'ground_truth', 'reference')   # column 2 is a yaw
STATE_TOPIC = 'ground_truth'   # the true state, when the plant publishes it apart from odom
TOPICS = INNER_TOPICS + (STATE_TOPIC,) + OUTER_TOPICS + ('plant_status',)


def required_topics(present):
    """The topics a trace needs, given the ``present`` ones: the force controller's all
    together or none (a velocity-controlled robot), the others always."""
    force = any(t in present for t in FORCE_TOPICS)
    return tuple(t for t in INNER_TOPICS + OUTER_TOPICS if force or t not in FORCE_TOPICS)


_OUTER_FIELDS = ('stamp', 'solved', 'step_time', 'solve_time', 'e_x', 'e_y', 'e_theta', 'v_c',
                 'omega_c', 'reason_code')
_SKIPPED = {REASON_CODES[r] for r in (STALE, INNER_SILENT, WAITING)}
_DONE = REASON_CODES[DONE]


class TraceError(WmrError, ValueError):
    """The messages do not make a trace; the message says what is missing."""


def _odometry(msg):
    pose, twist = msg.pose.pose, msg.twist.twist
    return (pose.position.x, pose.position.y, quaternion_to_yaw(pose.orientation),
            twist.linear.x, twist.angular.z)


def _columns(msg, wanted, cache):
    """Indices of ``wanted`` in a Float64MultiArray whose label names its fields, or None
    when its data does not have as many values as the label names."""
    label = msg.layout.dim[0].label if msg.layout.dim else ''
    names = label.split(',')
    if len(msg.data) != len(names):
        return None
    index = cache.get(label)
    if index is None:
        missing = [f for f in wanted if f not in names]
        if missing:
            raise TraceError(f'status array lacks the field(s) {", ".join(missing)} '
                             f'(layout label {label!r})')
        index = cache[label] = [names.index(f) for f in wanted]
    return index


def _short_gaps(here):
    """The rows missing from ``here`` (bool per row) in runs of at most
    :data:`MAX_INTERPOLATED` with a present row on both sides."""
    fill = np.zeros_like(here)
    present = np.nonzero(here)[0]
    for before, after in zip(present[:-1], present[1:]):
        if 1 < after - before <= MAX_INTERPOLATED + 1:
            fill[before + 1:after] = True
    return fill


def _interpolate(rows, stamps, topic):
    """A topic's values at ``stamps`` (int ns) from its ``rows`` {stamp: values}, linear
    between the neighbouring samples (yaw unwrapped, then wrapped to (-pi, pi])."""
    known = np.array(sorted(rows), dtype=np.int64)
    values = np.array([rows[s] for s in known.tolist()], dtype=float)
    if topic in _POSES:
        values[:, 2] = np.unwrap(values[:, 2])
    out = np.column_stack([np.interp(stamps, known, values[:, k])
                           for k in range(values.shape[1])])
    if topic in _POSES:
        out[:, 2] = np.pi - np.mod(np.pi - out[:, 2], 2 * np.pi)
    return out


def _well_formed(topic, msg):
    if topic == 'wheel_torques':
        return tuple(msg.name) == WHEEL_JOINTS and len(msg.effort) == 2
    return True


class TraceBuilder:
    """Collect messages with :meth:`add`; :meth:`trace` returns the :class:`Trace`.

    ``pulse_window`` (s, s) or None; when not given, it is taken from ``plant_status``.
    """

    def __init__(self, pulse_window=None):
        self.pulse_window = pulse_window
        self._pulse_given = pulse_window is not None
        self._rows = {name: {} for name in INNER_TOPICS + (STATE_TOPIC,)}
        self._outer = {}
        self._plant = {}
        self._index = {}
        self.counts = dict.fromkeys(TOPICS, 0)
        self.wall_time = float('nan')
        self.dropped = 0
        self.interpolated = {}
        self.malformed = {}
        self.t_start_ns = None
        self._done_ns = None

    def _malformed(self, topic):
        self.malformed[topic] = self.malformed.get(topic, 0) + 1

    def _status_row(self, topic, msg, fields):
        """The values of ``fields`` in a status message; None (counted) when malformed."""
        index = _columns(msg, fields, self._index)
        if index is None:
            self._malformed(topic)
            return None
        return [msg.data[i] for i in index]

    def add(self, topic, msg):
        """Take one message of a relative ``topic``; other topics are ignored."""
        if topic in self._rows:
            if not _well_formed(topic, msg):
                self._malformed(topic)
                return
            self._rows[topic][stamp_ns(msg.header.stamp)] = self._values(topic, msg)
        elif topic == 'lmpc_status':
            row = self._status_row(topic, msg, _OUTER_FIELDS)
            if row is None:
                return
            stamp = seconds_to_ns(row[0])
            if row[-1] == _DONE and (self._done_ns is None or stamp < self._done_ns):
                self._done_ns = stamp
            if row[-1] not in _SKIPPED:
                self._outer[stamp] = row
                if self.t_start_ns is None:
                    self.t_start_ns = stamp - seconds_to_ns(self._trajectory_time(msg))
        elif topic == 'plant_status':
            row = self._status_row(topic, msg, PLANT_STATUS_FIELDS)
            if row is None:
                return
            self._plant[seconds_to_ns(row[0])] = row
            if not self._pulse_given:
                start, end = row[-2], row[-1]
                self.pulse_window = None if math.isnan(start) else (start, end)
        else:
            return
        self.counts[topic] += 1

    @staticmethod
    def _trajectory_time(msg):
        names = msg.layout.dim[0].label.split(',')
        return msg.data[names.index('trajectory_time')] if 'trajectory_time' in names \
            else msg.data[0]

    @staticmethod
    def _values(topic, msg):
        if topic in ('odom', 'ground_truth', 'reference'):
            return _odometry(msg)
        if topic == 'wheel_torques':
            return (msg.effort[0], msg.effort[1])
        if topic in ('smoothed_command', 'velocity_estimate'):
            return (msg.twist.linear.x, msg.twist.angular.z)
        return (msg.accel.linear.x, msg.accel.angular.z)

    @property
    def finished_at(self):
        """Trajectory time [s] of the first ``done`` row, nan if the trajectory did not end."""
        if self._done_ns is None:
            return float('nan')
        return (self._done_ns - (self.t_start_ns or 0)) / 1e9

    def missing_topics(self):
        """The required topics that received no message (the force controller's topics are
        required together: some but not all of them is a gap, none a velocity robot)."""
        force = [t for t in FORCE_TOPICS if not self.counts[t]]
        partial = force if len(force) < len(FORCE_TOPICS) else []
        return [t for t in required_topics(()) if not self.counts[t]] + partial

    def last_stamp(self, topic):
        """Newest stamp [s] received on an inner-rate topic or a status topic, or None."""
        rows = self._rows.get(topic) or {'lmpc_status': self._outer,
                                         'plant_status': self._plant}.get(topic) or {}
        return max(rows) / 1e9 if rows else None

    def answered(self):
        """Odometry stamps [s] answered on every inner-rate topic."""
        stamps = set(self._rows['odom'])
        for topic in INNER_TOPICS[1:]:
            stamps &= self._rows[topic].keys()
        return np.array(sorted(stamps)) / 1e9

    def plant_status(self):
        """``{field: array}`` of the plant's status rows in stamp order."""
        rows = [self._plant[s] for s in sorted(self._plant)]
        table = np.array(rows, dtype=float).reshape(len(rows), len(PLANT_STATUS_FIELDS))
        return {name: table[:, i] for i, name in enumerate(PLANT_STATUS_FIELDS)}

    def trace(self, complete=True):
        """Return the :class:`Trace` of the messages so far."""
        missing = self.missing_topics()
        if missing:
            raise TraceError(f'no messages on {", ".join(missing)}')
        stamps = np.array(sorted(self._rows['odom']), dtype=np.int64)
        present = np.ones(stamps.size, dtype=bool)
        inner = [t for t in INNER_TOPICS + (STATE_TOPIC,) if self.counts[t]]
        state_topic = STATE_TOPIC if STATE_TOPIC in inner else 'odom'
        fills = {}
        for topic in inner[1:]:
            rows = self._rows[topic]
            here = np.fromiter((s in rows for s in stamps.tolist()), bool, stamps.size)
            fills[topic] = _short_gaps(here)
            here |= fills[topic]
            first = int(np.argmax(here))    # rows before a topic's first sample are dropped
            gaps = np.nonzero(~here[first:])[0] + first
            if complete and gaps.size and here[gaps[0]:].any():
                raise TraceError(f'{topic}: no message for the odometry stamp '
                                 f'{stamps[gaps[0]] * 1e-9:.6f} s')
            present &= here
        last = np.nonzero(present)[0]
        if last.size == 0:
            raise TraceError('no odometry stamp is answered on every inner-loop topic')
        keep = present & (np.arange(stamps.size) <= last[-1])
        self.dropped = int(np.count_nonzero(~keep[:last[-1] + 1]))
        stamps = stamps[keep]
        nan = np.full((stamps.size, 2), np.nan)
        columns = {}
        self.interpolated = {}
        for topic in INNER_TOPICS + (state_topic,):
            if topic not in inner:
                columns[topic] = nan
                continue
            rows = self._rows[topic]
            width = len(next(iter(rows.values())))
            values = np.array([rows.get(s, (np.nan,) * width) for s in stamps.tolist()],
                              dtype=float)
            fill = fills[topic][keep] if topic in fills else np.zeros(stamps.size, bool)
            if fill.any():
                values[fill] = _interpolate(rows, stamps[fill], topic)
                self.interpolated[topic] = int(np.count_nonzero(fill))
            columns[topic] = values
        t_start = self.t_start_ns or 0
        time = (stamps - t_start) / 1e9
        outer = np.array([self._outer[s] for s in sorted(self._outer)],
                         dtype=float).reshape(-1, len(_OUTER_FIELDS))
        outer[:, 0] = (np.round(outer[:, 0] * 1e9) - t_start) / 1e9
        outer = outer[outer[:, 0] <= time[-1]]   # both integer ns / 1e9: exact
        state = columns[state_topic]
        state[:, 2] = np.unwrap(state[:, 2])
        estimate = np.column_stack([columns['velocity_estimate'][:, 0],
                                    columns['disturbance_estimate'][:, 0],
                                    columns['velocity_estimate'][:, 1],
                                    columns['disturbance_estimate'][:, 1]])
        solved = outer[:, 1] > 0.5
        return Trace(
            time=time, state=state, reference=columns['reference'],
            torques=columns['wheel_torques'], command=columns['smoothed_command'],
            estimate=estimate, disturbance=columns['disturbance'], outer_time=outer[:, 0],
            outer_command=outer[:, 7:9], outer_error=outer[:, 4:7], solved=solved,
            step_time=outer[:, 2], solve_time=np.where(solved, outer[:, 3], np.nan),
            pulse_window=self.pulse_window, wall_time=self.wall_time,
            finished_at=self.finished_at)
