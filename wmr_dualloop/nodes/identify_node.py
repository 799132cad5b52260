"""``identify``: the identification drive as a node, odometry -> wheel torques.

Run by ``wmr-identify`` (:mod:`..tools.identify`), which gives it the parameter file's
``model.*``, ``identify.*`` and the force controller's ``output``, ``joints``,
``effort_joints`` and ``torque_limit``. Every ``odom`` is answered with one
:meth:`~..core.identification.Excitation.step`, published through the force controller's
own :class:`~.torque_output.TorqueOutput` (``wheel_torques`` or ``effort_commands``, stamped
with the odometry's stamp): the robot is driven as the force controller will drive it. Time
is the odometry's stamps (system clock or simulated, whichever the robot stamps with). The
wheel speeds of ``joint_states`` (of ``joints``, when the robot publishes them) are recorded
with their stamps, for the fit of the wheel radius and half track. As in the force controller,
an odometry in other frames than ``frames.odom`` -> ``frames.base_link``, or stamped more than
``stamp_limits.ahead`` after the node clock, more than ``stamp_limits.behind`` before it or
before the last one accepted, is dropped and counted (:mod:`..core.stamps`): on a simulated
robot stamping simulated time, run it with ``use_sim_time``. A repeated stamp (a plant asking
again) is answered again.

It ends (:attr:`IdentifyNode.ended`) when the drive is done (``end``: the excitation's
duration; ``radius``: the robot went farther than ``identify.radius``; ``interrupted``:
:meth:`IdentifyNode.stop`, e.g. on Ctrl-C, after braking to rest), or, ``odometry``, when no
odometry came for ``odometry_timeout`` wall seconds after the first: then the torques are
set to zero at once (a brake needs the velocity) and published again at each check.
"""

import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from ..core.identification import Excitation
from ..core.stamps import StampGate
from . import MessageFilter, finite, listen, read_odometry, stamp_ns
from .parameters import ParameterSet
from .torque_output import TorqueOutput

CHECK_PERIOD = 0.05   # wall s between checks for silent odometry


class IdentifyNode(Node):
    """The :class:`~..core.identification.Excitation` on ``odom`` and the torque topic."""

    NODE_NAME = 'identify'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.parameters = ParameterSet(self, self.NODE_NAME)
        configs = self.parameters.configs
        self.settings = settings = configs['node']
        self.excitation = Excitation(configs['own'].identify, configs['model'],
                                     settings.torque_limit)
        self.output = TorqueOutput(self, settings)
        self.frames = configs['frames']
        self.stamps = StampGate(settings.stamp_limits)
        self._torques = (0.0, 0.0)
        self.ended = None
        self._last_ns = None
        self._last_wall = None
        self.filter = MessageFilter(self)
        listen(self, 'odom', self._on_odom, raw=True)
        listen(self, 'joint_states', self._on_joints)
        self.create_timer(CHECK_PERIOD, self._check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def stop(self, reason='interrupted'):
        """End the excitation: brake to rest on the next odometry, then end with ``reason``."""
        self.excitation.stop(reason)

    def _on_odom(self, raw):
        ns, pose, velocity, frame, child = read_odometry(raw)
        if not self.filter.check('odom', finite(pose + velocity), 'NaN or Inf') or \
                not self.filter.frames('odom', frame, child, self.frames):
            return
        accepted, repeat = self.filter.stamp('odom', self.stamps, ns,
                                             self.get_clock().now().nanoseconds, self)
        if not accepted:
            return
        if repeat:
            self.output.publish(ns, self._torques)
            return
        if self._last_ns is None:
            self.get_logger().info(f'first odom (stamp {ns / 1e9:.3f} s): driving')
        self._last_ns, self._last_wall = ns, time.monotonic()
        if self.ended == 'odometry':
            return
        self._torques = self.excitation.step(ns / 1e9, pose + velocity) \
            if self.ended is None else (0.0, 0.0)
        self.output.publish(ns, self._torques)
        if self.ended is None and self.excitation.done:
            self.ended = self.excitation.reason or 'end'

    def _on_joints(self, msg):
        names = list(msg.name)
        joints = self.settings.joints
        speeds = [msg.velocity[names.index(n)] for n in joints] \
            if all(n in names for n in joints) and len(msg.velocity) == len(names) else None
        if self.filter.check('joint_states', speeds is not None and finite(speeds),
                             f'expected finite velocities of {", ".join(joints)}'):
            self.excitation.record_wheels(stamp_ns(msg.header.stamp) / 1e9, speeds)

    def _check(self):
        if self._last_wall is None or self.ended not in (None, 'odometry'):
            return
        silent = time.monotonic() - self._last_wall
        if silent > self.settings.odometry_timeout:
            if self.ended is None:
                self.get_logger().error(f'no odom for {silent:.2f} s: torques zero')
                self.ended = 'odometry'
            self.output.publish(self._last_ns, (0.0, 0.0))

    @property
    def started(self):
        """Whether an odometry has come."""
        return self._last_ns is not None
