"""``lmpc_node``: the outer loop, odometry -> desired velocity every h (node ``lmpc``).

    ros2 run wmr_dualloop lmpc_node --ros-args --params-file config/paper.yaml
        [-p mode:=lockstep] [-p use_sim_time:=true] [-r __ns:=/robot1]
        [-r desired_velocity:=cmd_vel]          # a velocity-controlled robot

**Trajectory time.** The reference is a function of ``t - t_start``, never of the clock's
absolute value, so the node works on the system clock, on ``/clock`` and with stamps of any
epoch. ``trajectory.start: first_odometry`` takes ``t_start`` = the stamp of the first
odometry (or ``start_stamp`` when set: the launcher sets 0, where its simulated robot starts,
so that a restarted LMPC resumes the trajectory instead of starting it over); ``on_request``
holds the robot at rest until a ``std_srvs/Trigger`` call on ``~/start`` (``t_start`` = the
newest odometry's stamp), and ``~/stop`` aborts a running
trajectory (the command brought to rest within the increment bounds; ``~/start`` then starts
it again from trajectory time 0). ``trajectory.anchor: start_pose`` moves the curve so that its
pose at 0 is the robot's at ``t_start``; with ``origin`` a (re)start may leave the robot metres
off the reference, an error the motion controller's approach phase drives onto it
(:mod:`..core.approach`; diagnostics ``approaching the reference``).

**A path of your own** (``trajectory.name: topic``): ``trajectory`` (nav_msgs/Path, reliable,
transient local: a path published before the node started still arrives), in the odometry
frame. Pose stamps strictly increasing: timed, pose i due at its stamp (node clock); all zero:
untimed, time-parameterised within the bounds (:mod:`..core.paths`). It starts at its header
stamp, or when the stamp is zero at ``t_start`` if it arrived before the start, else on arrival;
it replaces the running one without a jump in the command (the LMPC continues from its current
command within its increment bounds). A path the robot cannot follow (one pose, duplicate
stamps, every pose due before it starts, a cusp, ...) is refused with one line naming the pose
and why, counted, and the previous trajectory goes on. ``trajectory.name:
file`` reads the same from a CSV file at start-up.

**End.** Past the end of the trajectory's motion the reference holds its last pose at rest,
the command is brought to rest, each step reports ``done`` and the node logs it once.

Subscribes ``odom`` (``frames.odom`` -> ``frames.base_link``: other frames are dropped, counted,
warned once; so is a stamp beyond ``stamp_limits`` of the node clock, :mod:`..core.stamps`);
every outer step (``mode: lockstep``: at each odometry stamp on the grid ``t_start + k h``;
``realtime``: at the first odometry, then on a timer every h of the node clock, on the newest
odometry) it calls :meth:`MotionController.step` and publishes, stamped with that odometry:

- ``desired_velocity`` (TwistStamped, ``frames.base_link``): ``linear.x = v_c``,
  ``angular.z = omega_c``;
- ``desired_plan`` (MultiDOFJointTrajectory): this step's command, then the rest of the
  plan's constrained rows (each within the velocity bounds, row to row within the increment
  bounds), point j valid ``time_from_start = j h`` after the stamp;
- ``predicted_path`` (nav_msgs/Path): the predicted poses over N_p, each stamped at its due
  time (the reference there minus the predicted error);
- ``lmpc_status`` (Float64MultiArray, fields :data:`LMPC_STATUS_FIELDS`).

For every odometry it publishes ``reference`` (Odometry, child ``reference``): the reference
pose and ``[v_r, omega_r]`` at that stamp; ``reference_path`` (Path, transient local) whenever
a trajectory starts, over its motion (``duration`` or 60 s for an endless curve) at 0.1 s.

**Faults** (realtime; lockstep has the plant waiting for the graph instead): when no odometry
has been *received* for ``odometry_timeout`` (node clock; never ``now - stamp``, so the clocks
of robot and node need not agree), the step rests (``stale``); when the inner loop's
``velocity_estimate`` has not come for ``inner_timeout``, likewise (``inner_silent``: the
plan is not re-solved against the error of a robot nobody drives). Either is warned, shown on
``/diagnostics`` (1 Hz, node clock); each is one state (:mod:`..core.watchdog`), ``stale``
ending at the next odometry, ``inner_silent`` only at the next estimate, with one log line at
its start and one at its end, the LMPC then restarting from the measured velocity. Odometry
dropped for a stamp far from the node clock says which clock each side runs on. What the QP
backend warns goes to this node's log (:func:`..core.qp.report_warnings_to`). The decision
timer and the diagnostics timer run on the same (ROS) clock: rclpy's EventsExecutor served a
ROS-time timer up to a second late with a steady-clock timer beside it.
"""

import math
import sys

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from ..core.errors import ConfigError
from ..core.grid import OuterGrid, seconds_to_ns
from ..core.motion_controller import (DONE, INNER_SILENT, STALE, WAITING, MotionController,
                                      check_period)
from ..core.paths import path_from_stamps
from ..core.qp import report_warnings_to
from ..core.stamps import StampGate
from ..core.trajectories import anchored, make_trajectory
from ..core.watchdog import Watchdog
from ..interfaces import LMPC_STATUS_FIELDS, REASON_CODES
from . import (MessageFilter, advertise, finite, listen, main_loop, read_odometry, set_stamp,
               stamp_ns, yaw_to_quaternion)
from .diagnostics import ERROR, OK, WARN, Diagnostics
from .parameters import ParameterSet
from .plan_message import plan_message

PATH_SPACING = 0.1    # s between the poses of reference_path
PATH_DEFAULT = 60.0   # s of reference_path for an endless trajectory when duration is 0
PATH_POSES = 10000    # most poses of reference_path


def _nanoseconds(seconds):
    return np.round(np.asarray(seconds) * 1e9).astype(np.int64)


def status_message(fields):
    """A Float64MultiArray whose layout label names ``fields``."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=','.join(fields), size=len(fields),
                                          stride=len(fields))]
    return msg


class PendingPath:
    """A path received (or read) before it can start: poses with absolute stamps [ns]."""

    def __init__(self, stamps_ns, points, start_ns):
        self.stamps_ns, self.points, self.start_ns = stamps_ns, points, start_ns


class LmpcNode(Node):
    """The motion controller (LMPC, triggered LMPC or a baseline) as a ROS node."""

    NODE_NAME = 'lmpc'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.parameters = ParameterSet(self, self.NODE_NAME)
        configs = self.parameters.configs
        motion, timing = configs['own'], configs['timing']
        self.settings = configs['node']
        self.trajectory_config = configs['trajectory']
        self.frames = configs['frames']
        check_period(motion, timing.outer_period, timing.inner_period)
        self.period = timing.outer_period
        self.grid = OuterGrid(self.period)
        self.lockstep = self.settings.mode == 'lockstep'
        self.bounds = (motion.lmpc.v_max, motion.lmpc.omega_max)
        self.motion = MotionController(motion, None, configs['model'].half_track, self.period,
                                       timing.command_ramp,
                                       budget_clock='cpu' if self.lockstep else 'wall')
        self.parameters.on_change(lambda c: self.motion.reconfigure(c['own']))
        # The trajectory to start at the next start, and the running one's t_start [ns].
        self._ready = make_trajectory(self.trajectory_config, self.bounds)
        self._pending = None         # a PendingPath of the topic, waiting for the start
        self._armed = self.trajectory_config.start == 'first_odometry'
        self.t_start = None
        self.state = WAITING         # WAITING (not started, or stopped), 'running', DONE
        self._velocity_pub = advertise(self, 'desired_velocity')
        self._plan_pub = advertise(self, 'desired_plan')
        self._status_pub = advertise(self, 'lmpc_status')
        self._reference_pub = advertise(self, 'reference')
        self._path_pub = advertise(self, 'reference_path')
        self._predicted_pub = advertise(self, 'predicted_path')
        self._velocity_msg = TwistStamped()
        self._velocity_msg.header.frame_id = self.frames.base_link
        self._status_msg = status_message(LMPC_STATUS_FIELDS)
        self._reference_msg = Odometry()
        self._reference_msg.header.frame_id = self.frames.odom
        self._reference_msg.child_frame_id = 'reference'
        self._latest = None          # (stamp ns, pose, velocity) of the newest odometry
        self.watchdog = Watchdog(self.settings.odometry_timeout, self.settings.inner_timeout)
        self._decided_ns = None      # stamp of the last outer step
        self._decided = ()           # its messages, sent again when its odometry repeats
        self._tracking = False       # False before the first odometry and after a gap
        self.refused_paths = 0
        self.solver_warnings = 0
        report_warnings_to(self._on_solver_warning)
        self.filter = MessageFilter(self)
        self.stamps = StampGate(self.settings.stamp_limits, self.lockstep)
        listen(self, 'odom', self._on_odom, raw=True)
        listen(self, 'velocity_estimate', self._on_estimate, raw=True)
        if self.trajectory_config.name == 'topic':
            listen(self, 'trajectory', self._on_path)
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        if not self.lockstep:
            self._timer = self.create_timer(self.period, self._on_timer)
        self.diagnostics = Diagnostics(self, self._health)
        self.get_logger().info(
            f'{motion.controller}, h = {self.period:g} s, N_p = {motion.lmpc.prediction_horizon}'
            f', N_c = {motion.lmpc.control_horizon}, mode {self.settings.mode}, trajectory '
            f'{self.trajectory_config.name} (start: {self.trajectory_config.start})')
        self.diagnostics.start()

    @property
    def fault(self):
        """STALE or INNER_SILENT while that outage lasts (realtime), else None."""
        return self.watchdog.fault

    @property
    def decided_stamp(self):
        """Stamp [s] of the odometry of the last outer step, None before the first."""
        return None if self._decided_ns is None else self._decided_ns / 1e9

    def _on_solver_warning(self, text):
        self.solver_warnings += 1
        self.get_logger().warning(f'QP solver warned: {text} ({self.solver_warnings} so far)',
                                  throttle_duration_sec=5.0)

    def destroy_node(self):
        """Hand the QP backends' warnings back to Python's ``warnings``, then destroy."""
        report_warnings_to(None)
        return super().destroy_node()

    # -- trajectory ------------------------------------------------------------------------
    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    def _trajectory_time(self, ns):
        """Trajectory time [s] of the stamp ``ns``; before a start, the stamp itself."""
        return (ns - (self.t_start or 0)) / 1e9

    def _snap(self, ns):
        """A start time [ns]; in lockstep rounded up to the outer grid, where the force
        controller waits for the plans."""
        if not self.lockstep:
            return int(ns)
        return self.grid.ceil_ns(ns / 1e9)

    def _begin(self, t_start_ns, trajectory, pose):
        """Run ``trajectory`` from ``t_start_ns``, anchored at ``pose`` if so configured."""
        self._ready = trajectory
        if self.trajectory_config.anchor == 'start_pose':
            trajectory = anchored(trajectory, pose)
        self.t_start = self._snap(t_start_ns)
        self.motion.set_trajectory(trajectory)
        self.state = 'running'
        self._publish_path()
        self.get_logger().info(f'trajectory started at t_start = {self.t_start / 1e9:.3f} s')

    def _start(self, ns, pose):
        """Start at the odometry stamped ``ns``: the pending path (at its header stamp when
        it has one), else the ready trajectory."""
        if self._pending is not None:
            pending, self._pending = self._pending, None
            start = self._snap(pending.start_ns or ns)
            try:
                trajectory = self._build(pending, start)
            except ConfigError as exc:   # its poses all due before this start
                self._refuse(exc)
                return
            self._begin(start, trajectory, pose)
        elif self._ready is not None:
            self._begin(ns, self._ready, pose)

    def _refuse(self, exc):
        self.refused_paths += 1
        self.get_logger().error(f'trajectory refused ({self.refused_paths} so far): {exc}')

    def _build(self, pending, start_ns):
        return path_from_stamps(pending.stamps_ns, start_ns, pending.points,
                                self.trajectory_config.path, self.bounds)

    def _on_path(self, msg):
        if not self.filter.check('trajectory', msg.header.frame_id == self.frames.odom,
                                 f'frame {msg.header.frame_id!r}, expected '
                                 f'{self.frames.odom!r}'):
            self.refused_paths += 1
            return
        points = np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses],
                          dtype=float).reshape(-1, 2)
        stamps = np.array([stamp_ns(p.header.stamp) for p in msg.poses], dtype=np.int64)
        pending = PendingPath(stamps, points, stamp_ns(msg.header.stamp))
        # Refused now, not at its start: checked against the start it would have now.
        start = pending.start_ns or (self._latest[0] if self._latest is not None else 0)
        try:
            self._build(pending, self._snap(start))
        except ConfigError as exc:
            self._refuse(exc)
            return
        self._pending = pending
        self.get_logger().info(f'path of {len(points)} poses received')
        # Before the start it waits for it; after, it starts on arrival (in the odometry's
        # time base: the newest stamp) and replaces the running trajectory.
        if self._latest is not None and (self.state != WAITING or self._armed):
            self._start(self._latest[0], self._latest[1])

    def _on_start(self, request, response):
        if self._latest is None:
            response.success, response.message = False, 'no odometry yet'
        elif self._ready is None and self._pending is None:
            response.success, response.message = False, 'no trajectory yet'
        elif self.state != WAITING:
            response.success, response.message = False, f'already {self.state}'
        else:
            self._armed = True
            self._start(self._latest[0], self._latest[1])
            response.success = True
            response.message = f'started at t_start = {self.t_start / 1e9:.3f} s'
        return response

    def _on_stop(self, request, response):
        if self.state == WAITING:
            response.success, response.message = False, 'not running'
            return response
        self.state = WAITING
        self._armed = False
        self.t_start = None
        self.motion.set_trajectory(None)
        response.success, response.message = True, 'stopping'
        self.get_logger().info('~/stop: bringing the robot to rest')
        return response

    # -- odometry and steps ----------------------------------------------------------------
    def _on_estimate(self, _raw):
        self._log(self.watchdog.estimate(self._now_ns()))

    def _log(self, transitions):
        """One line when an outage starts, one when it ends (:mod:`..core.watchdog`)."""
        for change in transitions:
            if not change.started:
                self.get_logger().info(f'{change.fault} ended after {change.age:.2f} s: '
                                       'commanding again')
            elif change.fault == STALE:
                self.get_logger().warning(
                    f'no odometry for {change.age:.2f} s (odometry_timeout '
                    f'{self.settings.odometry_timeout:g} s): holding at rest')
            else:
                self.get_logger().warning(
                    f'no velocity_estimate from the inner loop for {change.age:.2f} s '
                    f'(inner_timeout {self.settings.inner_timeout:g} s): holding at rest '
                    'until it comes back')

    def _on_odom(self, raw):
        ns, position, velocity, frame, child = read_odometry(raw)
        if not self.filter.frames('odom', frame, child, self.frames) or \
                not self.filter.check('odom', finite(position) and finite(velocity),
                                      'NaN or Inf pose or velocity'):
            return
        accepted, repeated = self.filter.stamp('odom', self.stamps, ns, self._now_ns(), self)
        if not accepted:
            return
        self._log(self.watchdog.odometry(self._now_ns()))
        self._latest = (ns, position, velocity)
        if self.state == WAITING and self._armed:
            given = self.settings.start_stamp
            self._start(ns if given < 0 else seconds_to_ns(given), position)
        if self.fault is not None:   # the inner loop still silent: rest until it is back
            self._publish_reference(ns, None)
            return
        restart = not self._tracking
        if restart:
            self.motion.restart(previous_command=velocity)
            self._tracking = True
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
            reference = self._decide(ns, position)
        elif self.lockstep:
            t = self._trajectory_time(ns)
            if self.grid.on_grid(t) and ns > self._decided_ns:
                reference = self._decide(ns, position)
        self._publish_reference(ns, reference)

    def _on_timer(self):
        if self._latest is None:
            return      # nothing commanded yet
        now = self._now_ns()
        self._log(self.watchdog.check(now))
        if self.fault is not None:
            self._rest_step(now, self.fault, self.watchdog.ages(now)[0])
        elif self._tracking and self._latest[0] != self._decided_ns:
            self._decide(self._latest[0], self._latest[1])

    def _rest_step(self, now, reason, odometry_age):
        """A step without acting on a pose: rest, status row stamped with the node clock."""
        self._tracking = False
        ns = max(now, (self._decided_ns or 0) + 1)
        t = self._trajectory_time(ns)
        self._publish_step(ns, t, self.motion.rest(t, reason), odometry_age)

    def _decide(self, ns, position):
        """One outer step on the odometry stamped ``ns``; returns the reference at it."""
        t = self._trajectory_time(ns)
        if self.state == WAITING:
            out = self.motion.rest(t, WAITING)
        else:
            out = self.motion.step(t, position)
            if out.reason == DONE and self.state != DONE:
                self.state = DONE
                self.get_logger().info(f'trajectory done at trajectory time {t:.3f} s: '
                                       'holding the last pose at rest')
        age = math.nan if self.lockstep else self.watchdog.ages(self._now_ns())[0]
        self._publish_step(ns, t, out, age)
        return None if out.reason == WAITING else out.reference

    # -- publishing ------------------------------------------------------------------------
    def _publish_step(self, ns, t, out, odometry_age):
        """Publish the command, plan, predicted path and status of an outer step at ``ns``."""
        velocity = self._velocity_msg
        set_stamp(velocity.header.stamp, ns)
        velocity.twist.linear.x, velocity.twist.angular.z = (float(v) for v in out.command)
        self._velocity_pub.publish(velocity)
        plan = self._plan_message(ns, out)
        self._plan_pub.publish(plan)
        if out.plan is not None:
            self._predicted_pub.publish(self._predicted_path(ns, t, out))
        status = self._status_msg
        status.data = [ns / 1e9, float(out.solved), float(REASON_CODES[out.reason]),
                       float(out.steps_since_solve), out.deviation, out.threshold,
                       out.step_time, out.solve_time, float(self.motion.solves),
                       float(self.motion.failures), *(float(e) for e in out.error),
                       *(float(c) for c in out.command), float(self.motion.overruns),
                       odometry_age, t]
        self._status_pub.publish(status)
        self._decided_ns = ns
        self._decided = ((self._velocity_pub, velocity), (self._plan_pub, plan),
                         (self._status_pub, status))

    def _plan_message(self, ns, out):
        commands, offsets, poses = self.motion.planned_sequence(out)
        return plan_message(ns, commands.tolist(), offsets.tolist(),
                            None if poses is None else poses.tolist(), self.frames.base_link)

    def _predicted_path(self, ns, t, out):
        """The plan's predicted poses from this step on: q = q_r - q~*(k+m|k)."""
        rows = out.plan.predicted_errors[out.steps_since_solve:]
        times = t + self.period * np.arange(len(rows))
        ref = self.motion.trajectory.sample(times)
        x, y = ref.x - rows[:, 0], ref.y - rows[:, 1]
        theta = ref.theta - rows[:, 2]
        return self._path(ns + _nanoseconds(times - t), x, y, theta)

    def _path(self, stamps, x, y, theta):
        path = Path()
        path.header.frame_id = self.frames.odom
        set_stamp(path.header.stamp, int(stamps[0]))
        for stamp, px, py, yaw in zip(stamps.tolist(), x.tolist(), y.tolist(), theta.tolist()):
            pose = PoseStamped()
            pose.header.frame_id = self.frames.odom
            set_stamp(pose.header.stamp, int(stamp))
            pose.pose.position.x, pose.pose.position.y = px, py
            yaw_to_quaternion(pose.pose.orientation, yaw)
            path.poses.append(pose)
        return path

    def _publish_path(self):
        trajectory = self.motion.trajectory
        end = trajectory.end_time or self.settings.duration or PATH_DEFAULT
        # A path due years ahead is published in PATH_POSES poses, not one every 0.1 s.
        spacing = max(PATH_SPACING, end / PATH_POSES)
        times = spacing * np.arange(int(math.floor(max(end, 0.0) / spacing + 1e-9)) + 1)
        ref = trajectory.sample(times)
        self._path_pub.publish(self._path(self.t_start + _nanoseconds(times), ref.x, ref.y,
                                          ref.theta))

    def _publish_reference(self, ns, reference):
        if reference is None:
            trajectory = self.motion.trajectory if self.motion.trajectory is not None \
                else self._ready
            if trajectory is None:
                reference = (math.nan,) * 5
            else:
                t = self._trajectory_time(ns) if self.state != WAITING else 0.0
                ref = trajectory.sample(t)
                moving = self.state != WAITING
                reference = (ref.x, ref.y, ref.theta, ref.v * moving, ref.omega * moving)
        msg = self._reference_msg
        set_stamp(msg.header.stamp, ns)
        x, y, theta, v, w = (float(r) for r in reference)
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        yaw_to_quaternion(msg.pose.pose.orientation, theta)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, w
        self._reference_pub.publish(msg)

    # -- health ----------------------------------------------------------------------------
    def _health(self):
        odometry_age, inner_age = self.watchdog.ages(self._now_ns())
        values = {'state': self.state, 'solves': self.motion.solves,
                  'fallbacks': self.motion.failures, 'overruns': self.motion.overruns,
                  'odometry_age_s': odometry_age, 'inner_loop_age_s': inner_age,
                  'trajectory_time_s': self._trajectory_time(self._latest[0])
                  if self._latest is not None and self.t_start is not None else math.nan,
                  'refused_paths': self.refused_paths, 'solver_warnings': self.solver_warnings,
                  'approach_steps': self.motion.approaches,
                  'dropped': sum(self.filter.dropped.values()), **self.filter.counts()}
        if self.fault == STALE:
            return ERROR, f'no odometry for {odometry_age:.1f} s: holding at rest', values
        if self.fault == INNER_SILENT:
            return ERROR, 'inner loop silent: holding at rest', values
        if self._latest is None:
            return WARN, 'waiting for odometry', values
        if self.state == WAITING:
            waiting_for = '~/start' if self._ready is not None or self._pending is not None \
                else 'a trajectory'
            return OK, f'at rest, waiting for {waiting_for}', values
        if self.filter.dropped:
            return WARN, f'{self.state}; dropped messages: {self.filter.dropped}', values
        if self.state == DONE:
            return OK, 'trajectory done, at rest', values
        approaching = self.motion.approach is not None and self.motion.approach.engaged
        return OK, 'approaching the reference' if approaching else 'tracking', values


def main(args=None):
    """Run the node until SIGINT/SIGTERM (see :func:`main_loop`)."""
    return main_loop(LmpcNode, args)


if __name__ == '__main__':
    sys.exit(main())
