"""``plant_sim_node``: the simulated WMR, wheel torques -> odometry (node ``plant_sim``).

    ros2 run wmr_dualloop plant_sim_node --ros-args --params-file config/paper.yaml
        [-p mode:=lockstep] [-p duration:=60.0] [-p realtime_factor:=1.0] [-r __ns:=/robot1]
        [-p robot:=velocity]                       # a velocity-controlled robot on cmd_vel
        [-p stamps:=system -p publish_clock:=false]  # stamped like a real robot's driver

Integrates the WMR (:class:`~wmr_dualloop.core.plant.Plant`, true parameters ``plant.*``,
disturbance ``disturbance.*``; with ``plant.engine: mujoco`` the MJCF robot of
``plant.mujoco.*`` in MuJoCo, :class:`~wmr_dualloop.core.mujoco_plant.MujocoPlant`, one
inner period of MuJoCo timesteps per odometry; or, with ``robot: velocity``, the
velocity-controlled
:class:`~wmr_dualloop.core.velocity_robot.VelocityRobot` driven by ``cmd_vel``, TwistStamped)
from ``initial_pose``, or the reference's start minus ``initial_error``, and publishes at
every inner period T (``timing.inner_period``) and at t = 0, stamped with simulated time (or,
``stamps: system``, with the system clock's time at the start plus the simulated time):

- ``odom`` (Odometry, ``frames.odom`` -> ``frames.base_link``, per docs/ros-graph.md), first: the
  true pose and the encoder twist through the odometry sensor model (``odometry.*``: noise,
  latency; :mod:`~wmr_dualloop.core.odometry`), as the headless runner feeds its controllers;
- ``ground_truth`` (Odometry, same frames): the true state, for metrics and viewers;
- ``/clock`` (when ``publish_clock``), so the other nodes can run on ``use_sim_time``;
- ``disturbance`` (AccelStamped): the true lumped disturbance ``[d_v, d_omega]`` the ESO
  estimates against the nominal model ``model.*``
  (:meth:`~wmr_dualloop.core.plant.Plant.lumped_disturbance`);
- ``joint_states`` (with ``publish_joint_states``): wheel angles and speeds of
  ``left_wheel_joint`` (the paper's left: ``w = (v + R omega) / r``) and ``right_wheel_joint``
  (with MuJoCo, the wheel joints' own angles and speeds).

It subscribes ``wheel_torques`` and publishes ``plant_status`` (fields
:data:`PLANT_STATUS_FIELDS`) for every odometry answered: the wall-clock latency from
publishing that odometry to receiving its torques, measured here, and the intervals.

``mode: lockstep``: t advances by T only when the torques stamped t arrive (callback-driven:
the torque callback integrates and publishes the next odometry; a velocity robot waits only at
outer instants for the command stamped then), so a run is the same on any machine and as fast
as the graph answers; after ``stall_timeout`` wall seconds without them it warns and publishes
the odometry again. ``realtime``: a wall-clock timer every ``T / realtime_factor`` integrates
T with the newest torques. Its motor drive (:mod:`..core.drive`) behaves like a real one: once
the newest torques are ``drive.torque_timeout`` older than the simulated time it brakes the
wheels to rest and holds them (warned once per episode); a velocity robot is commanded to rest
``velocity_robot.command_timeout`` after its newest command, as diff_drive_controller is.
Either mode starts once ``wait_for_subscribers`` subscriptions on ``odom``,
``wait_for_drivers`` publishers of what drives the robot and ``wait_for_observers`` ready
observers (their receipts on ``received``, :mod:`.receipts`) exist (at most
``start_timeout``, then it starts anyway and says so), so a graph started in any order starts
at t = 0 with everyone present, and stops at ``duration`` (0: never). In lockstep, torques
that would take the run more than ``observer_lag`` odometry samples past the newest stamp an
observer has acknowledged are held until it catches up: the run goes at the pace of the
slowest observer as of the slowest controller, and no reliable writer's history (100 samples)
is overwritten before an observer has taken it. An observer silent for ``observer_timeout``
is warned about and no longer waited for until it has caught up. ``realtime_priority`` runs
the process at real-time priority (:mod:`.scheduling`).

Realtime, a torque (or command) stamped more than ``stamp_limits.ahead`` after the simulated
time, more than ``stamp_limits.behind`` before it or before the newest one is dropped, counted
and logged once per kind (:mod:`..core.stamps`): one stamped far ahead would otherwise stay
the newest and hold its torques on the wheels (lockstep applies only the torques stamped
with the odometry awaited).

Health on ``/diagnostics`` (1 Hz wall clock, the clock of its other timers): braking, late
torques, latency, dropped messages, the worst gap between two answers (also in the last line,
``done``), the observers and how often a lockstep run waited for them.
"""

import math
import sys
import time

import numpy as np
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ..core.drive import Drive
from ..core.errors import SimulationError
from ..core.grid import seconds_to_ns
from ..core.simulation import scenario_odometry, scenario_plant, scenario_start
from ..core.stamps import StampGate
from ..core.trajectories import make_trajectory
from ..interfaces import PLANT_STATUS_FIELDS, WHEEL_JOINTS
from . import (MessageFilter, advertise, finite, listen, main_loop, set_stamp, stamp_ns,
               yaw_to_quaternion)
from .diagnostics import ERROR, OK, WARN, Diagnostics
from .parameters import ParameterSet
from .scheduling import use_realtime_priority

START_POLL = 0.05     # wall s between looks at the graph before the start
CATCH_UP_LIMIT = 50   # realtime: periods a late tick may integrate before it skips them


class PlantSimNode(Node):
    """The simulated robot, its disturbance and its clock."""

    NODE_NAME = 'plant_sim'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.filter = MessageFilter(self)
        self.parameters = ParameterSet(self, self.NODE_NAME)
        configs = self.parameters.configs
        scenario, self.settings = configs['own'], configs['node']
        timing, frames = configs['timing'], configs['frames']
        self.period = timing.inner_period
        self.outer_every = round(timing.outer_period / timing.inner_period)
        self.lockstep = self.settings.mode == 'lockstep'
        self.velocity_robot = scenario.robot == 'velocity'
        self.command_timeout = scenario.velocity_robot.command_timeout
        duration = self.settings.duration
        self.steps = int(round(duration / self.period)) if duration > 0 else None
        self.plant = scenario_plant(scenario)
        self.odometry = scenario_odometry(scenario, self.period)
        true_model = self.plant.model if scenario.robot == 'torque' else scenario.plant.model
        self.drive = Drive(scenario.drive, true_model.input_gains)
        self.true_model = true_model
        self.engine = scenario.plant.engine
        self._gap_limit = scenario.drive.torque_timeout
        self.state0 = scenario_start(scenario, make_trajectory(configs['trajectory']))
        self._nominal = configs['model']
        pulse = self.plant.disturbance.pulse_window()
        self._pulse = pulse if pulse is not None else (math.nan, math.nan)
        self._odom_pub = advertise(self, 'odom')
        self._truth_pub = advertise(self, 'ground_truth')
        self._clock_pub = (advertise(self, '/clock')
                           if self.settings.publish_clock else None)
        self._disturbance_pub = advertise(self, 'disturbance')
        self._status_pub = advertise(self, 'plant_status')
        self._joints_pub = (advertise(self, 'joint_states')
                            if self.settings.publish_joint_states else None)
        self._odom, self._truth = Odometry(), Odometry()
        for message in (self._odom, self._truth):
            message.header.frame_id = frames.odom
            message.child_frame_id = frames.base_link
        self._clock_msg = ClockMessage()
        self._disturbance = AccelStamped()
        self._disturbance.header.frame_id = frames.base_link
        self._joints = JointState()
        self._joints.name = list(WHEEL_JOINTS)
        self._wheel_angles = np.zeros(2)
        self._status = Float64MultiArray()
        fields = PLANT_STATUS_FIELDS
        self._status.layout.dim = [MultiArrayDimension(label=','.join(fields),
                                                       size=len(fields), stride=len(fields))]
        self.step_index = None       # j of the odometry last published; None before the start
        self.done = False
        self._epoch_ns = 0           # stamp of t = 0
        self._applied = np.zeros(2)  # torques (or the velocity command) held over the period
        self._newest = np.zeros(2)   # realtime: the newest torques (or command) received
        self._newest_ns = None
        self.stamps = StampGate(self.settings.stamp_limits)
        self._sent = {}              # odometry stamp ns -> (wall time, publish interval)
        self._last_publish = math.nan
        self._last_arrival = math.nan
        self.worst_gap = 0.0         # longest wall time between two answers arriving [s]
        self.long_gaps = 0           # of them longer than drive.torque_timeout
        self._latencies = []         # realtime: latencies [s] since the last health report
        self._late = 0
        self._resent = -math.inf     # lockstep: wall time of the last repeated odometry
        self._ready_polls = 0
        self._wait_started = time.monotonic()
        self._receipts = {}          # observer name -> newest odometry stamp it acknowledged
        self._ignored = set()        # observers not waited for (silent for observer_timeout)
        self._held = None            # lockstep: torques (ns, inputs, arrived) held for them
        self._held_since = math.nan
        self.holds = 0               # lockstep: times the run waited for an observer
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.velocity_robot:
            self._driver_sub = listen(self, 'cmd_vel', self._on_command)
        else:
            self._driver_sub = listen(self, 'wheel_torques', self._on_torques)
        self._receipt_sub = listen(self, 'received', self._on_receipt)
        self._start_timer = self.create_timer(START_POLL, self._maybe_start, clock=self._steady)
        self._tick_timer = None
        self._stall_timer = None
        self.diagnostics = Diagnostics(self, self._health, clock=self._steady)
        self.get_logger().info(
            f'{scenario.robot} robot, mode {self.settings.mode}, T = {self.period:g} s'
            + ('' if self.lockstep else f', realtime factor {self.settings.realtime_factor:g}')
            + (f', duration {duration:g} s' if self.steps is not None else '')
            + f', stamps {self.settings.stamps}, engine {scenario.plant.engine}')
        use_realtime_priority(self.settings.realtime_priority, self.get_logger())
        self.diagnostics.start()

    # -- start ----------------------------------------------------------------------------
    def _maybe_start(self):
        settings = self.settings
        present = self._odom_pub.get_subscription_count() >= settings.wait_for_subscribers \
            and self._driver_sub.get_publisher_count() >= settings.wait_for_drivers \
            and len(self._receipts) >= settings.wait_for_observers
        waited = time.monotonic() - self._wait_started
        overdue = settings.start_timeout > 0 and waited > settings.start_timeout
        if not present and not overdue:
            self._ready_polls = 0
            return
        self._ready_polls += 1
        if present and self._ready_polls < 3:
            return   # matched for two polls: the other endpoints of those nodes have too
        if not present:
            self.get_logger().warning(
                f'starting without everyone after {waited:.0f} s (start_timeout): '
                f'{self._odom_pub.get_subscription_count()} odom subscriber(s), '
                f'{self._driver_sub.get_publisher_count()} driver(s), '
                f'{len(self._receipts)} ready observer(s)')
        self._start_timer.cancel()
        self.plant.reset(self.state0)
        self.odometry.reset()
        self.step_index = 0
        if settings.stamps == 'system':
            self._epoch_ns = time.time_ns()
        self._started_wall = time.perf_counter()
        self.get_logger().info(f't = 0 at stamp {self._epoch_ns / 1e9:.3f} s: publishing '
                               'odometry')
        if self.lockstep:
            stall = settings.stall_timeout
            self._stall_timer = self.create_timer(min(stall, 0.5), self._check_stall,
                                                  clock=self._steady)
        else:
            self._tick_timer = self.create_timer(self.period / settings.realtime_factor,
                                                 self._tick, clock=self._steady)
        self._publish_state()
        self._run_velocity_robot()

    # -- publishing -----------------------------------------------------------------------
    def _stamp(self, index):
        return self._epoch_ns + seconds_to_ns(index * self.period)

    def _publish_state(self):
        """Publish odometry, clock, ground truth, disturbance (and joints) of the state at
        t = j T (a repeat of the same t publishes the same odometry: the sensor repeats its
        sample)."""
        t = self.step_index * self.period
        ns = self._stamp(self.step_index)
        measured = self.odometry.step(t, self.plant.odometry())
        _fill_odometry(self._odom, ns, measured)
        now = time.perf_counter()
        self._odom_pub.publish(self._odom)
        self._sent[ns] = (now, now - self._last_publish)
        self._last_publish = now
        if self._clock_pub is not None:
            set_stamp(self._clock_msg.clock, ns)
            self._clock_pub.publish(self._clock_msg)
        _fill_odometry(self._truth, ns, self.plant.state)
        self._truth_pub.publish(self._truth)
        lumped = self.plant.lumped_disturbance(self._nominal)
        set_stamp(self._disturbance.header.stamp, ns)
        self._disturbance.accel.linear.x, self._disturbance.accel.angular.z = lumped.tolist()
        self._disturbance_pub.publish(self._disturbance)
        if self._joints_pub is not None:
            if self.engine == 'mujoco':
                self._wheel_angles, speeds = self.plant.wheel_states()
            else:
                speeds = self.true_model.wheel_speeds(*measured[3:])
                self._wheel_angles = self._wheel_angles + speeds * (self.period if t > 0
                                                                    else 0.0)
            set_stamp(self._joints.header.stamp, ns)
            self._joints.position = self._wheel_angles.tolist()
            self._joints.velocity = speeds.tolist()
            self._joints_pub.publish(self._joints)

    def _publish_status(self, ns, arrived, applied):
        sent, interval = self._sent.pop(ns, (math.nan, math.nan))
        self._status.data = [(ns - self._epoch_ns) / 1e9, arrived - sent,
                             arrived - self._last_arrival, interval, float(applied),
                             *self._pulse]
        self._latencies.append(arrived - sent)
        self._late += not applied
        gap = arrived - self._last_arrival
        if gap > self.worst_gap:
            self.worst_gap = gap
        self.long_gaps += gap > self._gap_limit
        self._last_arrival = arrived
        self._status_pub.publish(self._status)

    def _finished(self):
        return self.steps is not None and self.step_index >= self.steps

    def _finish(self):
        self.done = True
        wall = time.perf_counter() - self._started_wall
        simulated = self.step_index * self.period
        self.get_logger().info(f'done: {simulated:g} s simulated in {wall:.3f} s wall '
                               f'(x{simulated / wall:.2f}); torques: worst gap '
                               f'{self.worst_gap * 1e3:.1f} ms, {self.long_gaps} gap(s) over '
                               f'{self._gap_limit:g} s')
        for timer in (self._tick_timer, self._stall_timer):
            if timer is not None:
                timer.cancel()

    def _integrate(self, inputs):
        """One period of the plant under ``inputs``; False, the run finished and the error
        logged, when its state stopped being finite (nothing non-finite is published)."""
        try:
            self.plant.step(inputs, self.period)
        except SimulationError as exc:
            self.get_logger().error(f'simulation stopped: {exc}')
            self._finish()
            return False
        return True

    def _advance(self, inputs):
        """Lockstep: integrate one period under ``inputs`` and publish the next state."""
        if not self._integrate(inputs):
            return
        self._applied = np.asarray(inputs, dtype=float)
        self.step_index += 1
        self._publish_state()

    # -- drivers ----------------------------------------------------------------------------
    def _on_torques(self, msg):
        arrived = time.perf_counter()
        if self.step_index is None or (self.done and self.lockstep):
            return
        if not self.filter.check('wheel_torques', tuple(msg.name) == WHEEL_JOINTS
                                 and len(msg.effort) == 2, 'expected effort for '
                                 + ', '.join(WHEEL_JOINTS)) or \
                not self.filter.check('wheel_torques', finite(msg.effort), 'NaN or Inf effort'):
            return
        self._received(stamp_ns(msg.header.stamp), np.array(msg.effort, dtype=float), arrived)

    def _on_command(self, msg):
        arrived = time.perf_counter()
        command = (msg.twist.linear.x, msg.twist.angular.z)
        if self.step_index is None or (self.done and self.lockstep) or \
                not self.filter.check('cmd_vel', finite(command), 'NaN or Inf velocity'):
            return
        self._received(stamp_ns(msg.header.stamp), np.array(command), arrived)

    def _received(self, ns, inputs, arrived):
        current = self._stamp(self.step_index)
        if not self.lockstep:
            what = 'cmd_vel' if self.velocity_robot else 'wheel_torques'
            accepted, repeat = self.filter.stamp(what, self.stamps, ns, current)
            if not accepted:
                return
            if not repeat:
                self._newest, self._newest_ns = inputs, ns
            if ns in self._sent:
                self._publish_status(ns, arrived, ns == current)
            return
        if ns != current:
            return   # an answer to an odometry sent again, already used
        if self._finished():
            self._publish_status(ns, arrived, False)
            self._finish()
            return
        if self._behind():
            self._held, self._held_since = (ns, inputs, arrived), time.monotonic()
            self.holds += 1
            return
        self._step(ns, inputs, arrived)

    def _step(self, ns, inputs, arrived):
        self._advance(inputs)
        self._publish_status(ns, arrived, True)
        self._run_velocity_robot()

    # -- observers --------------------------------------------------------------------------
    def _behind(self, ignored=False):
        """Lockstep: the observers (waited for, or with ``ignored`` the others) more than
        ``observer_lag`` samples behind the odometry the plant would publish next."""
        needed = self._stamp(self.step_index + 1 - self.settings.observer_lag)
        return [name for name, ns in self._receipts.items()
                if ns < needed and (name in self._ignored) == ignored]

    def _on_receipt(self, msg):
        name, ns = msg.frame_id, stamp_ns(msg.stamp)
        self._receipts[name] = max(ns, self._receipts.get(name, ns))
        if self.step_index is None or self.done:
            return
        if name in self._ignored and name not in self._behind(ignored=True):
            self._ignored.discard(name)
            self.get_logger().info(f'observer {name} has caught up: waited for again')
        if self._held is not None and not self._behind():
            held, self._held = self._held, None
            self._step(*held)

    def _release_held(self):
        """Lockstep: go on without the observers silent for ``observer_timeout``."""
        if time.monotonic() - self._held_since <= self.settings.observer_timeout:
            return
        for name in self._behind():
            self.get_logger().warning(
                f'observer {name}: no receipt past t = '
                f'{(self._receipts[name] - self._epoch_ns) / 1e9:g} s for '
                f'{self.settings.observer_timeout:g} s: going on without waiting for it')
            self._ignored.add(name)
        held, self._held = self._held, None
        self._step(*held)

    def _run_velocity_robot(self):
        """Lockstep, velocity robot: the command holds between outer instants, so publish and
        integrate on to the next one, where the LMPC decides."""
        if not (self.lockstep and self.velocity_robot):
            return
        while self.step_index % self.outer_every and not self._finished():
            self._advance(self._applied)
        if self._finished():
            self._finish()

    def _check_stall(self):
        if self.done or self.step_index is None:
            return
        if self._held is not None:    # the torques came: the observers are awaited
            self._release_held()
            return
        now = time.perf_counter()
        ns = self._stamp(self.step_index)
        sent, interval = self._sent.get(ns, (now, math.nan))
        if now - max(sent, self._resent) > self.settings.stall_timeout:
            self.get_logger().warning(
                f'no answer for t = {self.step_index * self.period:g} s after {now - sent:.1f} s:'
                ' publishing the odometry again')
            self._publish_state()
            self._sent[ns] = (sent, interval)   # the latency counts from the first attempt
            self._resent = now

    # -- realtime ---------------------------------------------------------------------------
    def _tick(self):
        # Simulated time follows the wall clock: a late tick integrates every period that is
        # due (each with the torques newest at the tick), as a robot's physics would not wait.
        due = int((time.perf_counter() - self._started_wall)
                  * self.settings.realtime_factor / self.period + 0.1)
        if due - self.step_index > CATCH_UP_LIMIT:
            skipped = due - self.step_index - 1
            self.get_logger().warning(f'{skipped + 1} periods late: skipping them')
            self._started_wall += skipped * self.period / self.settings.realtime_factor
            if self.settings.stamps == 'system':
                # Stamped like a real driver's: after a stall the stamps jump with the clock.
                self._epoch_ns += seconds_to_ns(skipped * self.period)
            due = self.step_index + 1
        while self.step_index < due:
            if self._finished():
                if not self.done:
                    self._finish()
                return
            self._applied = self._drive()
            if not self._integrate(self._applied):
                return
            self.step_index += 1
            self._publish_state()
        oldest = self._stamp(self.step_index - 100)
        for ns in [ns for ns in self._sent if ns < oldest]:
            del self._sent[ns]   # torques that never came

    def _drive(self):
        """What the robot gets over the next period: the newest torques through the drive,
        or the newest velocity command (rest once it is older than its timeout)."""
        age = None if self._newest_ns is None else \
            (self._stamp(self.step_index) - self._newest_ns) / 1e9
        if self.velocity_robot:
            fresh = age is not None and age <= self.command_timeout
            return self._newest.copy() if fresh else np.zeros(2)
        was_braking = self.drive.braking
        torques = self.drive.torques(age, self._newest, self.plant.state[3:], self.period)
        if self.drive.braking != was_braking and self._newest_ns is not None:
            if self.drive.braking:
                self.get_logger().warning(f'no wheel_torques for {age:.2f} s: braking the '
                                          'wheels to rest until they return')
            else:
                self.get_logger().info('wheel_torques are back: brake released')
        return torques

    # -- health ----------------------------------------------------------------------------
    def _health(self):
        latencies, self._latencies = self._latencies, []
        late, self._late = self._late, 0
        values = {'t_s': math.nan if self.step_index is None else self.step_index * self.period,
                  'braking': self.drive.braking, 'late_answers': late,
                  'latency_p99_ms': float(np.percentile(latencies, 99)) * 1e3
                  if latencies else math.nan,
                  'dropped': sum(self.filter.dropped.values()), **self.filter.counts(),
                  'worst_torque_gap_ms': self.worst_gap * 1e3,
                  'observers': len(self._receipts), 'observer_holds': self.holds,
                  'observers_not_waited_for': len(self._ignored)}
        if self.step_index is None:
            return WARN, 'waiting for the graph before t = 0', values
        if self.done:
            return OK, 'done', values
        if self.drive.braking and not self.lockstep:
            return ERROR, 'no wheel torques: the drive brakes and holds the wheels', values
        if late:
            return WARN, f'{late} answers too late for their period in the last second', values
        return OK, 'running', values


def _fill_odometry(message, ns, state):
    """Stamp ``message`` (Odometry) ``ns`` and fill it with ``[x, y, theta, v, omega]``."""
    x, y, theta, v, w = state.tolist()
    set_stamp(message.header.stamp, ns)
    message.pose.pose.position.x, message.pose.pose.position.y = x, y
    yaw_to_quaternion(message.pose.pose.orientation, theta)
    message.twist.twist.linear.x, message.twist.twist.angular.z = v, w


def main(args=None):
    """Run the node until SIGINT/SIGTERM (see :func:`main_loop`)."""
    return main_loop(PlantSimNode, args)


if __name__ == '__main__':
    sys.exit(main())
