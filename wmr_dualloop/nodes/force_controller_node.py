"""``force_controller_node``: the inner loop, desired velocity + odometry -> wheel torques.

    ros2 run wmr_dualloop force_controller_node --ros-args --params-file config/paper.yaml
        [-p mode:=lockstep] [-p use_sim_time:=true] [-r __ns:=/robot1]

Node ``force_controller``. Subscribes ``desired_plan`` (the LMPC's stamped plan) and
``desired_velocity`` (a one-row plan, for any other outer loop; a plan of the same stamp
supersedes it) and hands them to the core through the simulated link (``link.*``, perfect by
default: :class:`~wmr_dualloop.core.link.Inbox`). Every ``odom`` is answered with one
:meth:`ForceController.step`, all stamped with the odometry's stamp:

- ``wheel_torques`` (JointState ``left_wheel_joint``, ``right_wheel_joint``; effort N m);
- ``velocity_estimate`` (TwistStamped: ESO v^, omega^), ``disturbance_estimate``
  (AccelStamped: ``linear.x`` = d^_v, ``angular.z`` = d^_omega) and ``smoothed_command``
  (TwistStamped: the ramped desired velocity the AISMC tracked).

``mode: lockstep``: an odometry at or after an outer instant k h (``timing.outer_period``) is
answered only once the plan stamped k h has been received (the plan when the LMPC publishes
plans, else the desired velocity), which is the order of the headless loop; ``realtime``: at
once, with whatever has arrived, or, with ``plan_wait`` > 0, at an outer instant when that
plan arrives but no later than ``plan_wait`` wall seconds after the odometry.
"""

import math
import sys

from geometry_msgs.msg import AccelStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from ..core.force_controller import ForceController
from ..core.link import Inbox
from . import (WHEEL_JOINTS, MessageFilter, finite, main_loop, qos, read_odometry, set_stamp,
               stamp_ns)
from .parameters import ParameterSet


class ForceControllerNode(Node):
    """ESO + AISMC with command smoothing as a ROS node."""

    NODE_NAME = 'force_controller'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.parameters = ParameterSet(self, self.NODE_NAME)
        configs = self.parameters.configs
        force, timing = configs['force'], configs['timing']
        self.outer_period = timing.outer_period
        self.lockstep = configs['node'].mode == 'lockstep'
        self.plan_wait = 0.0 if self.lockstep else configs['node'].plan_wait
        self.controller = ForceController(force, configs['model'], timing.command_ramp)
        self.inbox = Inbox(force.link)
        self.parameters.on_change(lambda c: self.controller.reconfigure(c['force']))
        self._torque_pub = self.create_publisher(JointState, 'wheel_torques', qos('command'))
        self._velocity_pub = self.create_publisher(TwistStamped, 'velocity_estimate',
                                                   qos('state'))
        self._disturbance_pub = self.create_publisher(AccelStamped, 'disturbance_estimate',
                                                      qos('state'))
        self._command_pub = self.create_publisher(TwistStamped, 'smoothed_command',
                                                  qos('state'))
        self._torques = JointState()
        self._torques.name = list(WHEEL_JOINTS)
        self._velocity, self._command = TwistStamped(), TwistStamped()
        self._disturbance = AccelStamped()
        for msg in (self._velocity, self._command, self._disturbance):
            msg.header.frame_id = 'base_link'
        self._newest = {'plan': -math.inf, 'velocity': -math.inf, 'alone': -math.inf}
        self._waiting = None         # lockstep: the odometry waiting for its plan
        self._answered_ns = None     # stamp of the last odometry answered
        self.filter = MessageFilter(self)
        self._plan_sub = self.create_subscription(
            MultiDOFJointTrajectory, 'desired_plan', self._on_plan, qos('command'))
        self.create_subscription(TwistStamped, 'desired_velocity', self._on_velocity,
                                 qos('command'))
        self.create_subscription(Odometry, 'odom', self._on_odom, qos('state'), raw=True)
        self._wait_timer = None
        if self.plan_wait > 0:
            self._wait_timer = self.create_timer(
                self.plan_wait, self._give_up_waiting,
                clock=Clock(clock_type=ClockType.STEADY_TIME), autostart=False)
        self.get_logger().info(
            f'ESO + AISMC, torque limit {force.torque_limit:g} N m, mode {configs["node"].mode}'
            + (f', link {force.link}' if force.link.impaired else ''))

    def _on_plan(self, msg):
        stamp = stamp_ns(msg.header.stamp) / 1e9
        if not self.filter.check('desired_plan', all(p.velocities for p in msg.points),
                                 'a point without velocity'):
            return
        commands = [(p.velocities[0].linear.x, p.velocities[0].angular.z) for p in msg.points]
        offsets = [stamp_ns(p.time_from_start) / 1e9 for p in msg.points]
        values = [v for row in commands for v in row]
        if not self.filter.check('desired_plan', finite(values), 'NaN or Inf velocity') or \
                not self.filter.check('desired_plan', offsets == sorted(offsets),
                                      'times not increasing'):
            return
        if commands:
            self.inbox.receive(stamp, commands, offsets)
            self._newest['plan'] = max(self._newest['plan'], stamp)
            self._retry()

    def _on_velocity(self, msg):
        stamp = stamp_ns(msg.header.stamp) / 1e9
        if not self.filter.check('desired_velocity', finite((msg.twist.linear.x,
                                                             msg.twist.angular.z)),
                                 'NaN or Inf velocity'):
            return
        self.inbox.receive(stamp, [(msg.twist.linear.x, msg.twist.angular.z)])
        self._newest['velocity'] = max(self._newest['velocity'], stamp)
        if self._plan_sub.get_publisher_count() == 0:
            # No plan of this stamp can come (a restarted LMPC whose plan publisher is not
            # matched yet, or an outer loop without plans): the velocity is that step.
            self._newest['alone'] = max(self._newest['alone'], stamp)
        self._retry()

    def _ready(self, t):
        """Lockstep: whether the outer step due by ``t`` has been received."""
        needed = math.floor(t / self.outer_period + 1e-9) * self.outer_period - 1e-6
        if self._newest['plan'] >= needed or self._newest['alone'] >= needed:
            return True
        return self._newest['velocity'] >= needed and self._plan_sub.get_publisher_count() == 0

    def _retry(self):
        waiting = self._waiting
        if waiting is not None and self._ready(waiting[0] / 1e9):
            self._answer_waiting()

    def _answer_waiting(self):
        waiting, self._waiting = self._waiting, None
        if self._wait_timer is not None:
            self._wait_timer.cancel()
        if waiting is not None:
            self._answer(*waiting)

    def _give_up_waiting(self):
        self._answer_waiting()

    def _on_odom(self, raw):
        ns, _, velocity = read_odometry(raw)
        if not self.filter.check('odom', finite(velocity), 'NaN or Inf velocity') or \
                not self.filter.check('odom', self._answered_ns is None
                                      or ns >= self._answered_ns, 'stamp went backwards'):
            return
        if ns == self._answered_ns:
            self._publish()   # the plant asks again (a lost message): same answer
            return
        if self._waiting is not None:
            self._answer_waiting()   # realtime: a newer odometry ends the wait
        t = ns / 1e9
        if self.lockstep and not self._ready(t):
            self._waiting = (ns, velocity)
        elif self._wait_timer is not None and self._at_outer_instant(t) \
                and not self._ready(t):
            self._waiting = (ns, velocity)
            self._wait_timer.reset()
        else:
            self._answer(ns, velocity)

    def _at_outer_instant(self, t):
        return abs(t - round(t / self.outer_period) * self.outer_period) < 1e-6

    def _answer(self, ns, velocity):
        t = ns / 1e9
        for stamp, commands, offsets in self.inbox.due(t):
            self.controller.offer(stamp, commands, offsets)
        out = self.controller.step(t, velocity)
        set_stamp(self._torques.header.stamp, ns)
        self._torques.effort = [float(out.torques[0]), float(out.torques[1])]
        estimate = out.estimate.tolist()
        for message in (self._velocity, self._command, self._disturbance):
            message.header.stamp = self._torques.header.stamp
        self._velocity.twist.linear.x, self._velocity.twist.angular.z = estimate[0], estimate[2]
        self._disturbance.accel.linear.x = estimate[1]
        self._disturbance.accel.angular.z = estimate[3]
        self._command.twist.linear.x, self._command.twist.angular.z = out.command.tolist()
        self._answered_ns = ns
        self._publish()

    def _publish(self):
        self._torque_pub.publish(self._torques)    # first: the plant is waiting for it
        self._velocity_pub.publish(self._velocity)
        self._disturbance_pub.publish(self._disturbance)
        self._command_pub.publish(self._command)


def main(args=None):
    """Run the node until SIGINT/SIGTERM (see :func:`main_loop`)."""
    return main_loop(ForceControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
