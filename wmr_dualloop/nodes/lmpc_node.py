"""``lmpc_node``: the outer loop, odometry -> desired velocity every h (node ``lmpc``).

    ros2 run wmr_dualloop lmpc_node --ros-args --params-file config/paper.yaml
        [-p mode:=lockstep] [-p use_sim_time:=true] [-r __ns:=/robot1]

Subscribes ``odom``; every outer step (``mode: lockstep``: at each odometry stamp k h;
``realtime``: at the first odometry, then on a timer every h of ROS time, on the newest
odometry) it calls :meth:`MotionController.step` and publishes, stamped with that odometry:

- ``desired_velocity`` (TwistStamped, base_link): ``linear.x = v_c``, ``angular.z = omega_c``;
- ``desired_plan`` (MultiDOFJointTrajectory): this step's command, then the rest of the stored
  plan, point j valid ``time_from_start = j h`` after the stamp (the inner loop follows it
  when a message is late or lost, :mod:`..core.command_schedule`);
- ``lmpc_status`` (Float64MultiArray, fields :data:`LMPC_STATUS_FIELDS`).

For every odometry it publishes ``reference`` (Odometry, frame odom, child ``reference``):
the reference pose and ``[v_r, omega_r]`` at that stamp; once at start ``reference_path``
(Path, transient local) over ``duration`` (60 s when 0) at 0.1 s spacing.

Stale odometry (realtime): when the timer finds the newest odometry older than
``odometry_timeout`` in the node's time (ROS time: simulated with ``use_sim_time``, which
stops with the plant, so a dead plant is no stale odometry), the outer loop stops commanding
motion with :meth:`MotionController.stop` (the command goes to rest within the increment
bounds; stamped with the node's clock, kept newer than the last command), publishes a
``stale`` status row each period and warns (throttled). The next odometry restarts the outer
loop as at start: previous command from the measured velocity, a fresh solve. Lockstep has
no such check: there the plant waits for the graph. The same timer, not a second one on the
steady clock: rclpy's EventsExecutor served this node's ROS-time timer up to a second late
with a steady-clock timer beside it.
"""

import math
import sys

import numpy as np
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from ..core.config import ExperimentConfig
from ..core.motion_controller import MotionController, planned_sequence
from ..core.trajectories import make_trajectory
from . import (LMPC_STATUS_FIELDS, REASON_CODES, MessageFilter, finite, main_loop, qos,
               read_odometry, seconds_to_ns, set_stamp, yaw_to_quaternion)
from .parameters import ParameterSet

PATH_SPACING = 0.1    # s between the poses of reference_path
PATH_DEFAULT = 60.0   # s of reference_path when duration is 0


def _check(configs):
    """The constraints across sections that :class:`ExperimentConfig` checks."""
    ExperimentConfig(model=configs['model'], trajectory=configs['trajectory'],
                     timing=configs['timing'], motion=configs['motion'])


def _status_message(fields):
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=','.join(fields), size=len(fields),
                                          stride=len(fields))]
    return msg


class LmpcNode(Node):
    """The motion controller (LMPC, triggered LMPC or MPC baseline) as a ROS node."""

    NODE_NAME = 'lmpc'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.parameters = ParameterSet(self, self.NODE_NAME, check=_check)
        configs = self.parameters.configs
        motion, timing = configs['motion'], configs['timing']
        self.period = motion.lmpc.period
        self.lockstep = configs['node'].mode == 'lockstep'
        self.odometry_timeout = configs['node'].odometry_timeout
        self.trajectory = make_trajectory(configs['trajectory'])
        self.motion = MotionController(motion, self.trajectory, configs['model'].half_track,
                                       timing.command_ramp)
        self.parameters.on_change(lambda c: self.motion.reconfigure(c['motion']))
        self._velocity_pub = self.create_publisher(TwistStamped, 'desired_velocity',
                                                   qos('command'))
        self._plan_pub = self.create_publisher(MultiDOFJointTrajectory, 'desired_plan',
                                               qos('command'))
        self._status_pub = self.create_publisher(Float64MultiArray, 'lmpc_status', qos('state'))
        self._reference_pub = self.create_publisher(Odometry, 'reference', qos('state'))
        self._path_pub = self.create_publisher(Path, 'reference_path', qos('latched'))
        self._velocity_msg = TwistStamped()
        self._velocity_msg.header.frame_id = 'base_link'
        self._status_msg = _status_message(LMPC_STATUS_FIELDS)
        self._reference_msg = Odometry()
        self._reference_msg.header.frame_id = 'odom'
        self._reference_msg.child_frame_id = 'reference'
        self._latest = None          # (stamp ns, t, pose) of the newest odometry
        self._decided_ns = None      # stamp of the last outer step
        self._decided = ()           # its messages, sent again when its odometry repeats
        self._started = False        # False before the first odometry and while it is stale
        self.stale = False
        self.filter = MessageFilter(self)
        self.create_subscription(Odometry, 'odom', self._on_odom, qos('state'), raw=True)
        if not self.lockstep:
            self._timer = self.create_timer(self.period, self._on_timer)
        self._publish_path(configs['node'].duration or PATH_DEFAULT)
        self.get_logger().info(
            f'{motion.controller}, h = {self.period:g} s, N_p = {motion.lmpc.prediction_horizon}'
            f', N_c = {motion.lmpc.control_horizon}, mode {configs["node"].mode}')

    @property
    def decided_stamp(self):
        """Stamp [s] of the odometry of the last outer step, None before the first."""
        return None if self._decided_ns is None else self._decided_ns / 1e9

    def _publish_path(self, duration):
        times = PATH_SPACING * np.arange(int(math.floor(duration / PATH_SPACING + 1e-9)) + 1)
        ref = self.trajectory.sample(times)
        path = Path()
        path.header.frame_id = 'odom'
        for t, x, y, theta in zip(times, ref.x, ref.y, ref.theta):
            pose = PoseStamped()
            pose.header.frame_id = 'odom'
            set_stamp(pose.header.stamp, seconds_to_ns(t))
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            yaw_to_quaternion(pose.pose.orientation, float(theta))
            path.poses.append(pose)
        self._path_pub.publish(path)

    def _on_odom(self, raw):
        ns, position, velocity = read_odometry(raw)
        if not self.filter.check('odom', finite(position) and finite(velocity),
                                 'NaN or Inf pose or velocity') or \
                not self.filter.check('odom', self._latest is None or ns >= self._latest[0],
                                      'stamp went backwards'):
            return
        t = ns / 1e9
        restart = not self._started
        if restart:
            if self.stale:
                self.get_logger().info(f'odometry is back at t = {t:.3f} s: commanding again')
                self.stale = False
            self.motion.restart(previous_command=velocity)
            self._started = True
        repeated = self._latest is not None and ns == self._latest[0]
        self._latest = (ns, t, position)
        reference = None
        if repeated or ns == self._decided_ns:
            # The plant sends an odometry again when its torques do not come: whatever the
            # inner loop waits for may be this node's last decision, lost (e.g. published by
            # a restarted node before its subscribers had matched), so send it again.
            for publisher, message in self._decided:
                publisher.publish(message)
        elif restart:
            # The first odometry of this process (or the first after a gap) is decided on at
            # once, on the grid or not: a restarted node may find the plant waiting for an
            # outer step its predecessor did not finish.
            reference = self._decide(ns, t, position)
        elif self.lockstep:
            on_grid = abs(t - round(t / self.period) * self.period) < 1e-6
            if on_grid and ns > self._decided_ns:
                reference = self._decide(ns, t, position)
        self._publish_reference(ns, t, reference)

    def _on_timer(self):
        if self._latest is None:
            return      # nothing commanded yet
        if self._started and self._latest[0] != self._decided_ns:
            self._decide(*self._latest)
            return
        now = self.get_clock().now().nanoseconds
        age = (now - self._latest[0]) / 1e9
        if age <= self.odometry_timeout:
            return
        self._started = False
        if not self.stale:
            self.stale = True
            self.get_logger().warning(f'no odometry for {age:.2f} s (odometry_timeout '
                                      f'{self.odometry_timeout:g} s): stopping')
        else:
            self.get_logger().warning(f'still no odometry ({age:.1f} s): holding at rest',
                                      throttle_duration_sec=5.0)
        ns = max(now, self._decided_ns + 1)
        t = ns / 1e9
        self._publish_step(ns, t, self.motion.stop(t), age)

    def _decide(self, ns, t, position):
        """One outer step on the odometry stamped ``ns``; returns the reference at t."""
        out = self.motion.step(t, position)
        age = math.nan if self.lockstep else \
            (self.get_clock().now().nanoseconds - ns) / 1e9
        self._publish_step(ns, t, out, age)
        return out.reference

    def _publish_step(self, ns, t, out, odometry_age):
        """Publish the command, plan and status of an outer step stamped ``ns``."""
        velocity = self._velocity_msg
        set_stamp(velocity.header.stamp, ns)
        velocity.twist.linear.x, velocity.twist.angular.z = (float(v) for v in out.command)
        self._velocity_pub.publish(velocity)
        plan = self._plan_message(ns, out)
        self._plan_pub.publish(plan)
        status = self._status_msg
        solve_time = self.motion.plan.solve_time if out.solved else math.nan
        status.data = [t, float(out.solved), float(REASON_CODES[out.reason]),
                       float(out.steps_since_solve), out.deviation, out.threshold,
                       out.step_time, solve_time, float(self.motion.solves),
                       float(self.motion.failures), *(float(e) for e in out.error),
                       *(float(c) for c in out.command), float(self.motion.overruns),
                       odometry_age]
        self._status_pub.publish(status)
        self._decided_ns = ns
        self._decided = ((self._velocity_pub, velocity), (self._plan_pub, plan),
                         (self._status_pub, status))

    def _plan_message(self, ns, out):
        commands, offsets = planned_sequence(out, self.period)
        plan = MultiDOFJointTrajectory()
        plan.header.frame_id = 'base_link'
        set_stamp(plan.header.stamp, ns)
        plan.joint_names = ['base_link']
        for (v, w), offset in zip(commands.tolist(), offsets.tolist()):
            point = MultiDOFJointTrajectoryPoint()
            twist = Twist()
            twist.linear.x, twist.angular.z = v, w
            point.velocities = [twist]
            set_stamp(point.time_from_start, seconds_to_ns(offset))
            plan.points.append(point)
        return plan

    def _publish_reference(self, ns, t, reference):
        if reference is None:
            ref = self.trajectory.sample(t)
            reference = (ref.x, ref.y, ref.theta, ref.v, ref.omega)
        msg = self._reference_msg
        set_stamp(msg.header.stamp, ns)
        x, y, theta, v, w = (float(r) for r in reference)
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        yaw_to_quaternion(msg.pose.pose.orientation, theta)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
        self._reference_pub.publish(msg)


def main(args=None):
    """Run the node until SIGINT/SIGTERM (see :func:`main_loop`)."""
    return main_loop(LmpcNode, args)


if __name__ == '__main__':
    sys.exit(main())
