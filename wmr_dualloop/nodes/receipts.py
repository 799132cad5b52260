"""An observer's receipts on ``received``: ready, then the newest odometry stamp it has taken.

The recorder, the Foxglove bridge and the launcher's observer read the graph without driving
it, so nothing made a lockstep plant wait for them: a recording could start late, or lose
samples when its process was descheduled long enough for a reliable writer's keep-last
history to overwrite what it had not taken. With :class:`Receipts` each of them publishes a
``std_msgs/Header`` on ``received`` (``frame_id``: the observer's fully qualified node name,
``stamp``: the newest odometry stamp its callbacks have taken, 0 before the first):

- only once it is **ready**: every topic it reads that has publishers in the graph has them
  all matched on its subscription, ``odom`` included, for :data:`READY_POLLS` looks in a row
  (the plant's ``wait_for_observers`` holds t = 0 until that many observers are ready);
- then every :data:`EVERY` new odometry stamps, and at each look (:data:`POLL`) when one is
  not yet reported, so the last stamp of a run is acknowledged too (the plant's
  ``observer_lag`` bounds how far a lockstep run may lead the slowest observer).
"""

from rclpy.clock import Clock, ClockType
from std_msgs.msg import Header

from . import advertise, set_stamp

POLL = 0.05         # wall s between looks at the matching (and sends of a pending receipt)
READY_POLLS = 3     # looks in a row with everything matched before the first receipt
EVERY = 5           # new odometry stamps per receipt


class Receipts:
    """The receipts of ``node``; ``reads()`` returns its ``(absolute topic, subscription)``
    pairs, looked at again at every :data:`POLL` until it is ready."""

    def __init__(self, node, reads):
        self._node, self._reads = node, reads
        self._odom = node.resolve_topic_name('odom')
        self._publisher = advertise(node, 'received')
        self._message = Header(frame_id=node.get_fully_qualified_name())
        self.newest = None        # newest odometry stamp taken [ns]
        self._unsent = 0
        self._polls = 0
        self.ready = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = node.create_timer(POLL, self._poll, clock=steady)

    def matched(self):
        """Whether every read topic with publishers has them all matched, odom included."""
        reads = dict(self._reads())
        if self._odom not in reads:
            return False
        for name, subscription in reads.items():
            publishers = self._node.count_publishers(name)
            if (name == self._odom and publishers == 0) or \
                    subscription.get_publisher_count() < publishers:
                return False
        return True

    def _poll(self):
        if not self.ready:
            self._polls = self._polls + 1 if self.matched() else 0
            self.ready = self._polls >= READY_POLLS
        if self.ready and (self.newest is None or self._unsent):
            self._send()

    def received(self, stamp_ns):
        """Note an odometry message stamped ``stamp_ns`` taken by the node's callback."""
        if self.newest is None or stamp_ns > self.newest:
            self.newest = stamp_ns
            self._unsent += 1
            if self.ready and self._unsent >= EVERY:
                self._send()

    def _send(self):
        set_stamp(self._message.stamp, self.newest or 0)
        self._publisher.publish(self._message)
        self._unsent = 0
