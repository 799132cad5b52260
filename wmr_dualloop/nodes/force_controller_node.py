"""``force_controller_node``: the inner loop, desired velocity + odometry -> wheel torques.

    ros2 run wmr_dualloop force_controller_node --ros-args --params-file config/paper.yaml
        [-p mode:=lockstep] [-p use_sim_time:=true] [-r __ns:=/robot1]
        [-p output:=effort_array -r effort_commands:=/effort_controller/commands]
        [-p velocity_source:=joint_states]

Node ``force_controller``, the on-board side: safe on its own whatever arrives. It subscribes
``desired_plan`` (the LMPC's stamped plan) and ``desired_velocity`` (a one-row plan, for any
other outer loop; a plan of the same stamp extends it) and hands them to the core as they
arrive, which clamps what it tracks to its own ``limits`` and bounds open-loop driving on a
stored plan (:mod:`..core.command_schedule`, :mod:`..core.force_controller`). Every
measurement (``odom``, or with ``velocity_source: joint_states`` each ``joint_states``:
``v = r (w_0 + w_1) / 2``, ``omega = r (w_0 - w_1) / (2 R)`` of the wheel speeds of
``joints``) is answered with one :meth:`ForceController.step`, all stamped with its stamp:

- ``wheel_torques`` (JointState, names ``joints``, effort N m), or with ``output:
  effort_array`` ``effort_commands`` (Float64MultiArray in ``effort_joints`` order, by
  default that of ``joints``: what a ros2_control effort group controller's ``commands``
  topic takes), :mod:`.torque_output`;
- ``velocity_estimate`` (TwistStamped: ESO v^, omega^), ``disturbance_estimate``
  (AccelStamped: ``linear.x`` = d^_v, ``angular.z`` = d^_omega) and ``smoothed_command``
  (TwistStamped: the clamped, ramped desired velocity the AISMC tracked).

``inner: pi`` puts the PI baseline (:mod:`..core.velocity_pi`) in the AISMC's place; the ESO
runs beside it, so the estimates are still published.

Sign convention (the paper's, :mod:`~wmr_dualloop.core.plant`): ``J omega' = R (tau_l -
tau_r) / r``, so the first of ``joints`` is the wheel whose torque turns the robot toward
+omega; on a REP-103 robot (x forward, y left, counter-clockwise +omega) that is the *right*
wheel: set ``joints: [right_wheel, left_wheel]`` there.

``mode: lockstep``: an odometry at or after an outer instant k h (``timing.outer_period``) is
answered only once the plan stamped k h has been received (``lockstep_sync: outer``; the plan
when the LMPC publishes plans, else the desired velocity), or, behind the link relay
(``lockstep_sync: every``), once a plan message stamped at or after the odometry has come
(the relay's empty plans mark what it has delivered); ``realtime``: at once, with whatever has
arrived, or, with ``plan_wait`` > 0, at an outer instant when that plan arrives but no later
than ``plan_wait`` wall seconds after the odometry.

Health on ``/diagnostics`` (1 Hz wall clock, the clock of the plan-wait timer): WARN when the
newest plan is older than two outer periods (following a stored plan, or stopping), ERROR
while it holds the robot at rest for lack of commands or when no measurement came for a
second; with the plan age, clamped commands, dropped messages (``dropped_<topic>_<kind>``
for the kinds of :mod:`..core.stamps` and ``frame``), saturated steps, steps whose torque the
overspeed governor limited and observer steps whose gap was cut (``eso.max_substeps``).
``realtime_priority`` runs the process at real-time priority (:mod:`.scheduling`).

**Hostile input.** A measurement stamped more than ``stamp_limits.ahead`` after the node clock,
more than ``stamp_limits.behind`` before it (realtime), or before the last one accepted, is
dropped (:mod:`..core.stamps`), as is an odometry whose frames are not ``frames.odom`` ->
``frames.base_link`` and a plan or desired velocity stamped more than ``stamp_limits.ahead``
after the node clock (the schedule would take it for the newest and ignore every real plan
after it); the first of each kind is logged with its value, every one counted.
"""

import math
import sys
import time

from geometry_msgs.msg import AccelStamped, TwistStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from ..core.command_schedule import STOP
from ..core.errors import ConfigError
from ..core.force_controller import ForceController
from ..core.grid import OuterGrid
from ..core.stamps import AHEAD, StampGate
from . import (MessageFilter, advertise, finite, listen, main_loop, read_odometry, set_stamp,
               stamp_ns)
from .diagnostics import ERROR, OK, WARN, Diagnostics
from .parameters import ParameterSet
from .plan_message import read_plan
from .torque_output import TorqueOutput
from .scheduling import use_realtime_priority

SILENT_AFTER = 1.0   # wall s without a measurement before the status says so


class ForceControllerNode(Node):
    """ESO + AISMC (or the PI baseline) with command smoothing and limits as a ROS node."""

    NODE_NAME = 'force_controller'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.parameters = ParameterSet(self, self.NODE_NAME)
        configs = self.parameters.configs
        force, timing, model = configs['own'], configs['timing'], configs['model']
        self.settings = settings = configs['node']
        self.outer_period = timing.outer_period
        self.grid = OuterGrid(self.outer_period)
        self.lockstep = settings.mode == 'lockstep'
        self.sync_every = self.lockstep and settings.lockstep_sync == 'every'
        self.plan_wait = 0.0 if self.lockstep else settings.plan_wait
        self.wheel_radius, self.half_track = model.wheel_radius, model.half_track
        if force.pose_feedback.enabled and settings.velocity_source == 'joint_states':
            raise ConfigError('pose_feedback.enabled needs the pose of odom: set '
                              'velocity_source: odometry, or pose_feedback.enabled: false')
        self.controller = ForceController(force, model, timing.command_ramp,
                                          timing.inner_period)
        self.parameters.on_change(lambda c: self.controller.reconfigure(c['own']))
        self.frames = frames = configs['frames']
        self._torques = TorqueOutput(self, settings)
        self._velocity_pub = advertise(self, 'velocity_estimate')
        self._disturbance_pub = advertise(self, 'disturbance_estimate')
        self._command_pub = advertise(self, 'smoothed_command')
        self._velocity, self._command = TwistStamped(), TwistStamped()
        self._disturbance = AccelStamped()
        for msg in (self._velocity, self._command, self._disturbance):
            msg.header.frame_id = frames.base_link
        self._newest = {'plan': -math.inf, 'velocity': -math.inf, 'alone': -math.inf}
        self._waiting = None         # lockstep: the measurement waiting for its plan
        self._answered_ns = None     # stamp of the last measurement answered
        self._measured_wall = None   # wall time of the newest measurement
        self._clamped_logged = 0
        self._governed_logged = 0
        self.filter = MessageFilter(self)
        self.stamps = StampGate(settings.stamp_limits, self.lockstep)
        self._plan_sub = listen(self, 'desired_plan', self._on_plan)
        listen(self, 'desired_velocity', self._on_velocity)
        if settings.velocity_source == 'joint_states':
            listen(self, 'joint_states', self._on_joints)
        else:
            listen(self, 'odom', self._on_odom, raw=True)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._wait_timer = None
        if self.plan_wait > 0:
            self._wait_timer = self.create_timer(self.plan_wait, self._answer_waiting,
                                                 clock=steady, autostart=False)
        self.diagnostics = Diagnostics(self, self._health, clock=steady)
        loop = 'ESO + AISMC' if force.inner == 'eso_aismc' else 'PI velocity loop (ESO beside it)'
        self.get_logger().info(
            f'{loop}, limits |v| <= {force.limits.v_max:g} m/s, |omega| <= '
            f'{force.limits.omega_max:g} rad/s, torque limit {force.torque_limit:g} N m, mode '
            f'{settings.mode}, measuring {settings.velocity_source}, output {settings.output}')
        use_realtime_priority(settings.realtime_priority, self.get_logger())
        self.diagnostics.start()

    # -- commands --------------------------------------------------------------------------
    def _on_plan(self, msg):
        if not self.filter.check('desired_plan', all(p.velocities for p in msg.points),
                                 'a point without velocity'):
            return
        if not self._command_in_time('desired_plan', stamp_ns(msg.header.stamp)):
            return
        stamp, commands, offsets, poses = read_plan(msg)
        values = [v for row in commands for v in row]
        if not self.filter.check('desired_plan', finite(values), 'NaN or Inf velocity') or \
                not self.filter.check('desired_plan', offsets == sorted(offsets),
                                      'times not increasing'):
            return
        if poses is not None and not self.filter.check(
                'desired_plan', finite([v for pose in poses for v in pose]), 'NaN or Inf pose'):
            return
        if commands:   # an empty plan only marks, in lockstep, what the link has delivered
            self.controller.offer(stamp, commands, offsets, poses)
        self._newest['plan'] = max(self._newest['plan'], stamp)
        self._retry()

    def _command_in_time(self, what, ns):
        """Drop a command stamped too far ahead (:meth:`StampGate.ahead`); True otherwise."""
        now = self.get_clock().now().nanoseconds
        return self.filter.check(what, not self.stamps.ahead(ns, now),
                                 StampGate.describe(AHEAD, ns, now), AHEAD)

    def _on_velocity(self, msg):
        if not self._command_in_time('desired_velocity', stamp_ns(msg.header.stamp)):
            return
        stamp = stamp_ns(msg.header.stamp) / 1e9
        command = (msg.twist.linear.x, msg.twist.angular.z)
        if not self.filter.check('desired_velocity', finite(command), 'NaN or Inf velocity'):
            return
        self.controller.offer(stamp, [command])
        self._newest['velocity'] = max(self._newest['velocity'], stamp)
        if self._plan_sub.get_publisher_count() == 0:
            # No plan of this stamp can come (a restarted LMPC whose plan publisher is not
            # matched yet, or an outer loop without plans): the velocity is that step.
            self._newest['alone'] = max(self._newest['alone'], stamp)
        self._retry()

    def _ready(self, t):
        """Lockstep: whether what is due by the measurement at ``t`` has been received."""
        if self.sync_every:
            return self._newest['plan'] >= t     # both stamps: ns / 1e9, compared exactly
        reached = self.grid.reached
        if reached(self._newest['plan'], t) or reached(self._newest['alone'], t):
            return True
        return reached(self._newest['velocity'], t) and self._plan_sub.get_publisher_count() == 0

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

    # -- measurements ----------------------------------------------------------------------
    def _on_odom(self, raw):
        ns, pose, velocity, frame, child = read_odometry(raw)
        if self.filter.frames('odom', frame, child, self.frames):
            self._measured(ns, velocity, 'odom', pose)

    def _on_joints(self, msg):
        names = list(msg.name)
        joints = self.settings.joints
        if not self.filter.check('joint_states', all(n in names for n in joints)
                                 and len(msg.velocity) == len(names),
                                 f'expected velocities of {", ".join(joints)}'):
            return
        first, second = (msg.velocity[names.index(n)] for n in joints)
        r, half_track = self.wheel_radius, self.half_track
        velocity = [r * (first + second) / 2.0, r * (first - second) / (2.0 * half_track)]
        self._measured(stamp_ns(msg.header.stamp), velocity, 'joint_states')

    def _measured(self, ns, velocity, what, pose=None):
        now = self.get_clock().now().nanoseconds
        if not self.filter.check(what, finite(velocity) and (pose is None or finite(pose)),
                                 'NaN or Inf velocity or pose') or \
                not self.filter.stamp(what, self.stamps, ns, now, self)[0]:
            return
        if self._measured_wall is None:
            self.get_logger().info(f'first {what} received (stamp {ns / 1e9:.3f} s): answering')
        self._measured_wall = time.monotonic()
        if ns == self._answered_ns:
            self._publish()   # the plant asks again (a lost message): same answer
            return
        if self._waiting is not None:
            self._answer_waiting()   # realtime: a newer measurement ends the wait
        t = ns / 1e9
        if self.lockstep and not self._ready(t):
            self._waiting = (ns, velocity, pose)
        elif self._wait_timer is not None and self._at_outer_instant(t) \
                and not self._ready(t):
            self._waiting = (ns, velocity, pose)
            self._wait_timer.reset()
        else:
            self._answer(ns, velocity, pose)

    def _at_outer_instant(self, t):
        return self.grid.on_grid(t)

    def _answer(self, ns, velocity, pose=None):
        out = self.controller.step(ns / 1e9, velocity, pose)
        self._torques.set(ns, out.torques)
        estimate = out.estimate.tolist()
        for message in (self._velocity, self._command, self._disturbance):
            set_stamp(message.header.stamp, ns)
        self._velocity.twist.linear.x, self._velocity.twist.angular.z = estimate[0], estimate[2]
        self._disturbance.accel.linear.x = estimate[1]
        self._disturbance.accel.angular.z = estimate[3]
        self._command.twist.linear.x, self._command.twist.angular.z = out.command
        self._answered_ns = ns
        self._publish()
        clamped = self.controller.clamped
        if clamped > self._clamped_logged:
            self._clamped_logged = clamped
            self.get_logger().warning(
                f'commands beyond the limits clamped ({clamped} so far)',
                throttle_duration_sec=5.0)
        governed = self.controller.governed_steps
        if governed > self._governed_logged:
            self._governed_logged = governed
            self.get_logger().warning(
                f'torque limited to keep the measured velocity within the limits + '
                f'{self.controller.config.limits.overspeed:.0%} ({governed} steps so far)',
                throttle_duration_sec=5.0)

    def _publish(self):
        self._torques.publish()    # first: the plant is waiting for it
        self._velocity_pub.publish(self._velocity)
        self._disturbance_pub.publish(self._disturbance)
        self._command_pub.publish(self._command)

    # -- health ----------------------------------------------------------------------------
    def _health(self):
        controller = self.controller
        schedule = controller.schedule
        t = None if self._answered_ns is None else self._answered_ns / 1e9
        plan_age = math.nan if t is None or schedule.stamp is None else t - schedule.stamp
        silent = math.nan if self._measured_wall is None \
            else time.monotonic() - self._measured_wall
        at_rest = schedule.source == STOP and schedule.current is not None \
            and not any(schedule.current)
        values = {'plan_age_s': plan_age, 'following': schedule.source or 'nothing',
                  'clamped': controller.clamped, 'saturated_steps': controller.saturated_steps,
                  'overspeed_steps': controller.governed_steps,
                  'rejected_plans': schedule.rejected, 'measurement_age_s': silent,
                  'observer_gaps_cut': controller.observer.truncated,
                  'dropped': sum(self.filter.dropped.values()), **self.filter.counts()}
        if self._measured_wall is None:
            return WARN, f'waiting for {self.settings.velocity_source}', values
        if silent > SILENT_AFTER:
            return ERROR, f'no {self.settings.velocity_source} for {silent:.1f} s', values
        if at_rest:
            return ERROR, 'holding the robot at rest: no commands', values
        if schedule.source == STOP:
            return WARN, 'stopping: no new commands', values
        if plan_age > 2.0 * self.outer_period:
            return WARN, f'following a stored plan ({plan_age:.2f} s old)', values
        if self.filter.dropped:
            return WARN, f'dropped messages: {self.filter.dropped}', values
        return OK, 'tracking the outer loop\'s commands', values


def main(args=None):
    """Run the node until SIGINT/SIGTERM (see :func:`main_loop`)."""
    return main_loop(ForceControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
