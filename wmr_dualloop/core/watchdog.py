"""The outer loop's watch on its inputs in realtime: which outage holds it at rest, and when.

Two outages stop the outer loop from commanding motion (it rests, :meth:`~.motion_controller.
MotionController.rest`):

- ``stale``: no odometry *received* for ``odometry_timeout`` (node clock; never ``now -
  stamp``): it ends at the next odometry;
- ``inner_silent``: no ``velocity_estimate`` from the inner loop for ``inner_timeout``
  (0: not watched): the plan is not re-solved against the error of a robot nobody drives. It
  ends only when an estimate comes again. (Ended by the next odometry instead, an inner loop
  that had died made the outer loop flip between holding at rest and commanding again every
  outer period, its command between 0 and -0.2 m/s.)

The inner loop answers odometry, so its silence is counted from the newest estimate or from
when the odometry (re)started, whichever is later: after a stale spell it has
``inner_timeout`` to answer again. Each outage is one state from its start to its end, so a
node logs one line at each (:class:`Transition`). Times: integer nanoseconds of the node
clock.
"""

from typing import NamedTuple

from .motion_controller import INNER_SILENT, STALE


class Transition(NamedTuple):
    """An outage starting (``started``) or ending, and the age [s] of what it lacks."""

    started: bool
    fault: str
    age: float


class Watchdog:
    """The outage state of the outer loop (module docstring)."""

    def __init__(self, odometry_timeout, inner_timeout):
        self.odometry_timeout = odometry_timeout
        self.inner_timeout = inner_timeout
        self.fault = None
        self.odometry_ns = None    # node time of the newest odometry
        self._estimate_ns = None   # node time of the newest estimate
        self._since_ns = None      # when the inner loop's silence counts from

    def ages(self, now_ns):
        """``(odometry age, inner loop's silence)`` [s] at ``now_ns`` (nan before any)."""
        if self.odometry_ns is None:
            return float('nan'), float('nan')
        return (now_ns - self.odometry_ns) / 1e9, (now_ns - self._since_ns) / 1e9

    def odometry(self, now_ns):
        """An odometry received at ``now_ns``: the transitions it causes."""
        ended = []
        if self.odometry_ns is None or self.fault == STALE:
            self._since_ns = max(now_ns, self._estimate_ns or now_ns)
        if self.fault == STALE:
            ended.append(Transition(False, STALE, (now_ns - self.odometry_ns) / 1e9))
            self.fault = None
        self.odometry_ns = now_ns
        return ended

    def estimate(self, now_ns):
        """A velocity estimate received at ``now_ns``: the transitions it causes."""
        self._estimate_ns = now_ns
        ended = []
        if self.fault == INNER_SILENT:
            ended.append(Transition(False, INNER_SILENT, (now_ns - self._since_ns) / 1e9))
            self.fault = None
        if self._since_ns is not None:
            self._since_ns = now_ns
        return ended

    def check(self, now_ns):
        """At an outer step at ``now_ns``: the outage that starts now, if any."""
        if self.odometry_ns is None:
            return []
        odometry_age, inner_age = self.ages(now_ns)
        if odometry_age > self.odometry_timeout:
            if self.fault != STALE:
                self.fault = STALE
                return [Transition(True, STALE, odometry_age)]
        elif self.fault is None and 0 < self.inner_timeout < inner_age:
            self.fault = INNER_SILENT
            return [Transition(True, INNER_SILENT, inner_age)]
        return []
