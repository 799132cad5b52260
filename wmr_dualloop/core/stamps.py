"""Whether a message's stamp is one a node may act on, given its clock and what it accepted.

A node that shares its domain with other publishers cannot trust a stamp: one odometry stamped
15 years ahead, taken as the newest, made every real one after it look older ("stamp went
backwards") and stepped the observer through the gap. :class:`StampGate` judges each stamp
against the node's clock ``now`` and the last stamp it accepted:

- ``ahead``: more than ``stamp_limits.ahead`` after ``now`` (no sensor measures the future; a robot
  whose clock runs ahead of the node's by more than that is told so once);
- ``behind``: more than ``stamp_limits.behind`` before ``now`` (older than a controller may act on;
  the default is the outer loop's ``odometry_timeout``); not in lockstep, where the sender
  waits for the node, so that its clock (``/clock``, the sender's) may run an outer period
  ahead of the stamp it is answering;
- ``backwards``: before the last accepted stamp (a reordered or replayed message);
- ``repeat``: the last accepted stamp again (a sender asking again: the caller answers again);
- None: accepted.

The clock check comes first, so an accepted stamp lies within ``[now - behind, now + ahead]``
and a hostile one never becomes the reference the next stamps are compared with; a last stamp
that the clock has since left behind in the other direction (the node's time jumped back: a
simulator restarted on ``/clock``) is forgotten rather than blocking every stamp after it.
Pure: the nodes feed it integer nanoseconds and log and count what it refuses.
"""

import dataclasses

from .validation import Validated, spec

AHEAD, BEHIND, BACKWARDS, REPEAT = 'ahead', 'behind', 'backwards', 'repeat'


@dataclasses.dataclass(frozen=True)
class StampLimits(Validated):
    """How far a stamp may be from the node's clock before its message is dropped."""

    ahead: float = spec('largest lead of a message\'s stamp over the node clock; later '
                        'stamps are dropped, counted and logged once [s]', 1.0, lo=0.0,
                        lo_open=True, hi=3600.0)
    behind: float = spec('largest lag of a message\'s stamp behind the node clock; older '
                         'stamps are dropped, counted and logged once [s] (the outer loop\'s '
                         'odometry_timeout)', 0.5, lo=0.0, lo_open=True, hi=3600.0)


class StampGate:
    """The last accepted stamp of one stream and the verdict on each new one."""

    def __init__(self, limits: StampLimits, lockstep=False):
        self._ahead = round(limits.ahead * 1e9)
        self._behind = None if lockstep else round(limits.behind * 1e9)
        self.last_ns = None

    def reset(self):
        """Forget the last accepted stamp."""
        self.last_ns = None

    def ahead(self, stamp_ns, now_ns):
        """Whether ``stamp_ns`` is too far ahead of the node time ``now_ns``: the one check of
        a stream whose order its consumer judges itself (the force controller's plans, which
        the schedule orders, a plan far ahead having held off every real one after it)."""
        return stamp_ns > now_ns + self._ahead

    def judge(self, stamp_ns, now_ns):
        """The verdict on ``stamp_ns`` at node time ``now_ns`` (module docstring); an
        accepted stamp (None or ``repeat``) becomes the last one."""
        if self.ahead(stamp_ns, now_ns):
            return AHEAD
        if self._behind is not None and stamp_ns < now_ns - self._behind:
            return BEHIND
        last = self.last_ns
        if last is not None and last <= now_ns + self._ahead:
            if stamp_ns < last:
                return BACKWARDS
            if stamp_ns == last:
                return REPEAT
        self.last_ns = stamp_ns
        return None

    @staticmethod
    def describe(verdict, stamp_ns, now_ns, last_ns=None):
        """One line on why ``stamp_ns`` was refused, with its value."""
        stamp, now = stamp_ns / 1e9, now_ns / 1e9
        if verdict == AHEAD:
            return f'stamp {stamp:.3f} s is {stamp - now:.3f} s ahead of the node clock ' \
                   f'({now:.3f} s)'
        if verdict == BEHIND:
            return f'stamp {stamp:.3f} s is {now - stamp:.3f} s behind the node clock ' \
                   f'({now:.3f} s)'
        return f'stamp {stamp:.3f} s is before the last accepted one ({last_ns / 1e9:.3f} s)'
