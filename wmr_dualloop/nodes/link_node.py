"""``link_node``: the simulated lossy link between the outer loop and the inner loop.

    ros2 run wmr_dualloop link_node --ros-args --params-file config/paper.yaml
        -p link.delay:=0.1 -p link.loss:=0.3 [-p mode:=lockstep]
    ros2 run wmr_dualloop force_controller_node ... -r desired_plan:=link/desired_plan
        -r desired_velocity:=link/desired_velocity [-p lockstep_sync:=every]

Test apparatus, not control: the paper ran its outer loop on a workstation over Wi-Fi, and the
force controller that runs on a robot holds no fault injector, so the impairment lives here,
between them (``wmr-launch`` starts it and does the remapping whenever ``link.*`` impairs the
link). It subscribes ``desired_plan`` and ``desired_velocity`` (the LMPC's) and ``odom``, and
gives every plan the fate the core's :class:`~wmr_dualloop.core.link.Inbox` draws for it (the
same as in the headless runner: seeded loss, delay and jitter, outage windows), publishing the
plans that have arrived on ``link/desired_plan``, oldest arrival first (a bare desired
velocity travels as the one-row plan of its stamp).

``mode: realtime``: a plan is published once its arrival time has come: when it is received
if it is due then, else at the first odometry whose stamp reaches it (a bare desired velocity
waits for its plan, which the LMPC sends right after it, so the plan is not cut to one row).
``lockstep``: at each odometry t (at an outer instant, once the LMPC's plan stamped t has come,
as the force controller would wait), every plan due by t is published, then an empty plan
stamped t, which tells a force controller with ``lockstep_sync: every`` that everything due by
t is there: the order of the headless loop. Odometry in other frames or stamped beyond
``stamp_limits`` of the node clock is dropped, as the controllers drop it
(:mod:`..core.stamps`).
"""

import math
import sys

from rclpy.node import Node

from ..core.grid import OuterGrid, seconds_to_ns
from ..core.link import Inbox
from ..core.stamps import StampGate
from . import MessageFilter, advertise, listen, main_loop, read_odometry, stamp_ns
from .parameters import ParameterSet
from .plan_message import plan_message, read_plan


class LinkNode(Node):
    """Delays and drops the outer loop's plans on their way to the inner loop."""

    NODE_NAME = 'link'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.parameters = ParameterSet(self, self.NODE_NAME)
        configs = self.parameters.configs
        self.inbox = Inbox(configs['own'].link)
        self.lockstep = configs['node'].mode == 'lockstep'
        self.outer_period = configs['timing'].outer_period
        self.grid = OuterGrid(self.outer_period)
        self.frames = configs['frames']
        self.base_link = self.frames.base_link
        self.filter = MessageFilter(self)
        self.stamps = StampGate(configs['node'].stamp_limits, self.lockstep)
        self._out = advertise(self, 'link/desired_plan')
        self._plan_sub = listen(self, 'desired_plan', self._on_plan)
        listen(self, 'desired_velocity', self._on_velocity)
        listen(self, 'odom', self._on_odom, raw=True)
        self._newest = -math.inf     # stamp of the newest complete decision received [s]
        self._odometry = -math.inf   # stamp of the newest odometry [s]
        self._waiting = None         # lockstep: an odometry stamp waiting for its decision
        self.get_logger().info(f'{configs["own"].link}, mode {configs["node"].mode}')

    def _on_plan(self, msg):
        if msg.points and all(p.velocities for p in msg.points):
            self._take(*read_plan(msg), True)

    def _on_velocity(self, msg):
        # With a plan publisher the plan of this stamp follows: deliver with it.
        self._take(stamp_ns(msg.header.stamp) / 1e9,
                   [(msg.twist.linear.x, msg.twist.angular.z)], [0.0], None,
                   self._plan_sub.get_publisher_count() == 0)

    def _take(self, stamp, commands, offsets, poses, complete):
        self.inbox.receive(stamp, commands, offsets, poses)
        if not complete:
            return
        self._newest = max(self._newest, stamp)
        if self.lockstep:
            if self._waiting is not None and self._decided(self._waiting):
                self._forward(self._waiting)
        else:
            self._deliver(self._odometry)

    def _on_odom(self, raw):
        ns, _, _, frame, child = read_odometry(raw)
        # A stamp far ahead would otherwise release every plan at once (realtime) or hold
        # the relay's wait (lockstep); the force controller drops it as well.
        if not self.filter.frames('odom', frame, child, self.frames) or \
                not self.filter.stamp('odom', self.stamps, ns,
                                      self.get_clock().now().nanoseconds, self)[0]:
            return
        t = ns / 1e9
        self._odometry = max(self._odometry, t)
        if not self.lockstep:
            self._deliver(t)
        elif self._decided(t):
            self._forward(t)
        else:
            self._waiting = t

    def _decided(self, t):
        """Lockstep: whether the LMPC's decision due by ``t`` has been received."""
        return self.grid.reached(self._newest, t)

    def _forward(self, t):
        self._waiting = None
        self._deliver(t)
        # everything due by t is delivered
        self._out.publish(plan_message(seconds_to_ns(t), [], [], None, self.base_link))

    def _deliver(self, t):
        for stamp, commands, offsets, poses in self.inbox.due(t):
            self._out.publish(plan_message(seconds_to_ns(stamp), commands.tolist(),
                                           offsets.tolist(), poses, self.base_link))


def main(args=None):
    """Run the node until SIGINT/SIGTERM (see :func:`main_loop`)."""
    return main_loop(LinkNode, args)


if __name__ == '__main__':
    sys.exit(main())
