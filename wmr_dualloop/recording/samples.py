"""What a recording holds of each topic, and what it missed: samples, first and last stamp,
gaps.

A topic whose messages carry a stamp (a ``std_msgs/Header`` first, or ``/clock``'s time) is a
stream with a period: the publisher's, estimated as the median interval between consecutive
distinct stamps. An interval longer than 1.5 periods is a gap of ``round(interval / period) -
1`` missed samples. Samples missed before the first or after the last one are counted only
against an expected ``start`` and ``end`` stamp (the launcher knows its run's; a recorder
started by hand does not). Repeated stamps (a lockstep plant sending its odometry again) count
once. ROS-free: :class:`SampleLog` takes stamps; the recorder feeds it, writes
:meth:`SampleLog.summary` into the file (metadata record :data:`SAMPLES_METADATA`, one JSON
value per topic), and ``wmr-launch`` and ``wmr-analyze`` print :func:`format_samples`.
"""

import json

import numpy as np

SAMPLES_METADATA = 'wmr_dualloop_samples'
GAP_FACTOR = 1.5        # an interval longer than this many periods is a gap
STAMPED_TYPES = frozenset((
    'nav_msgs/msg/Odometry', 'nav_msgs/msg/Path', 'sensor_msgs/msg/JointState',
    'geometry_msgs/msg/TwistStamped', 'geometry_msgs/msg/AccelStamped',
    'trajectory_msgs/msg/MultiDOFJointTrajectory', 'rosgraph_msgs/msg/Clock'))
"""Types whose serialized messages start with a stamp (``header.stamp`` or ``clock``)."""
SHOWN_GAPS = 5          # gaps listed per topic (all of them are counted)


def summarize(stamps_ns, start_ns=None, end_ns=None, period=None):
    """The account of one topic's stamps [ns]: ``samples`` (distinct stamps), ``first`` and
    ``last`` [s], ``period`` [s] (given, or estimated; nan with fewer than 3 samples),
    ``missed`` (in gaps, and before ``start_ns`` or after ``end_ns`` when given), ``gaps``
    (the first :data:`SHOWN_GAPS` as ``[after s, before s, missed]``)."""
    stamps = np.unique(np.asarray(stamps_ns, dtype=np.int64))
    account = {'samples': int(stamps.size), 'first': float('nan'), 'last': float('nan'),
               'period': float('nan') if period is None else float(period), 'missed': 0,
               'gaps': []}
    if stamps.size == 0:
        return account
    account['first'], account['last'] = stamps[0] / 1e9, stamps[-1] / 1e9
    intervals = np.diff(stamps) / 1e9
    if period is None:
        if intervals.size < 2:
            return account
        period = float(np.median(intervals))
        account['period'] = period
    gaps = []
    if start_ns is not None and stamps[0] - start_ns > 0.5 * period * 1e9:
        gaps.append([start_ns / 1e9, stamps[0] / 1e9,
                     int(round((stamps[0] - start_ns) / 1e9 / period))])
    for i in np.nonzero(intervals > GAP_FACTOR * period)[0]:
        gaps.append([stamps[i] / 1e9, stamps[i + 1] / 1e9,
                     int(round(intervals[i] / period)) - 1])
    if end_ns is not None and end_ns - stamps[-1] > 0.5 * period * 1e9:
        gaps.append([stamps[-1] / 1e9, end_ns / 1e9,
                     int(round((end_ns - stamps[-1]) / 1e9 / period))])
    account['missed'] = sum(g[2] for g in gaps)
    account['gaps'] = gaps[:SHOWN_GAPS]
    return account


class SampleLog:
    """The stamps received per topic; :meth:`summary` accounts for them."""

    def __init__(self):
        self._stamps = {}

    def add(self, topic, stamp_ns):
        """Note one message of ``topic`` stamped ``stamp_ns``."""
        self._stamps.setdefault(topic, []).append(stamp_ns)

    def summary(self, start_ns=None, end_ns=None, expected=()):
        """``{topic: summarize(...)}``; ``start_ns``/``end_ns`` apply to the ``expected``
        topics (those published for every sample from the start to the end)."""
        return {topic: summarize(stamps, *((start_ns, end_ns) if topic in expected
                                           else (None, None)))
                for topic, stamps in sorted(self._stamps.items())}


def to_metadata(summary):
    """The MCAP metadata record of a summary: one JSON value per topic."""
    return {topic: json.dumps(account, sort_keys=True) for topic, account in summary.items()}


def from_metadata(record):
    """The summary a recording's metadata record holds."""
    return {topic: json.loads(text) for topic, text in record.items()}


def missed(summary, topics=None):
    """Samples missed on ``topics`` (default: all) of a summary."""
    return sum(a['missed'] for t, a in summary.items() if topics is None or t in topics)


def format_samples(summary):
    """A plain-text table: per topic the samples, first and last stamp, period, missed and
    the first gaps."""
    lines = [f'{"topic":<28}{"samples":>9}{"first [s]":>16}{"last [s]":>16}'
             f'{"period [s]":>12}{"missed":>8}  gaps']
    for topic, a in summary.items():
        gaps = ', '.join(f'{g[0]:.3f}-{g[1]:.3f} ({g[2]})' for g in a['gaps'])
        if len(a['gaps']) >= SHOWN_GAPS:
            gaps += ', ...'
        lines.append(f'{topic:<28}{a["samples"]:>9}{a["first"]:>16.6f}{a["last"]:>16.6f}'
                     f'{a["period"]:>12.4g}{a["missed"]:>8}  {gaps}'.rstrip())
    return '\n'.join(lines)
