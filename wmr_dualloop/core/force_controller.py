r"""The inner loop (paper section "Force controller"): desired velocity -> wheel torques.

Every inner period: the ESO (:mod:`.eso`) updates its velocity and disturbance estimates from
the measured velocity and the torques it applied; the AISMC (:mod:`.aismc`) computes the
channel torques that track the smoothed desired velocity; they are split into wheel torques
``tau_l = (tau_v + tau_w) / 2``, ``tau_r = (tau_v - tau_w) / 2`` and each is clipped to
``torque_limit``.

``inner: pi`` puts the baseline PI loop with model feedforward (:mod:`.velocity_pi`) in the
AISMC's place, on the measured velocity. The ESO still runs beside it, on the same
measurements and applied torques, so the estimate on the topics and in the trace keeps its
meaning (and shows the disturbance the PI rejects without knowing it); the sliding variables
and switching gains of :class:`ForceOutput` are nan then.

Command smoothing. The outer loop's command is piecewise constant every h; the paper "fits it
as a smooth curve ... taking into account the optimal control increment at the current time
and the control sequence at the previous time". We ramp from the value held when a new
command arrives to the new command along the C^1 smoothstep::

    eta_c(t) = eta_0 + (eta_new - eta_0) S((t - t_0) / T_r),   S(u) = 3u^2 - 2u^3 on [0, 1]

with ramp time ``T_r = timing.command_ramp`` (0 gives the raw step). A ramp no longer than
one inner period ``T`` (``timing.inner_period``), whatever made it that long, is a step: the
new command is tracked from the inner step it arrives at. Sampled every T, such a ramp hands
the velocity loop the value held at its start and the new one only at the next step, which
tracked every command one period late (the tracked command at step j was Kanayama's law's at
j - 1 exactly; its paper-scenario RMS 0.104 mm against 0.046 mm without the delay). The ramp
delays the
command by T_r / 2 on average; the LMPC's model accounts for it (:mod:`.lmpc`), which is why the
ramp time is a shared timing parameter rather than the inner loop's alone. The feed-forward
derivative ``eta_c'(t) = (eta_new - eta_0) S'(u) / T_r`` is continuous and zero at both ends,
so the torque does not jump when a command arrives.

The last authority. Whatever arrives, the command tracked is first clamped to the inner loop's
own velocity limits (``limits.v_max``, ``limits.omega_max``; an outer loop, or anyone on the
topic, asking for more gets the limit, counted in ``clamped``), and a ramp is stretched so
that its peak rate stays within ``limits.acceleration`` / ``limits.angular_acceleration``
(``T = max(T_r, 1.5 |delta| / rate_max)``): the defaults are the LMPC's bounds and rates the
paper's scenario never reaches, so its results are the same with or without them. A ramp
that the rate limit stretches and that replaces one still running is linear at the limit
instead (``T = max |delta| / rate_max``): an outer loop faster than the ramps it causes
(Kanayama's law at 100 Hz) retargets each before it ends, and smoothsteps restarted from zero
slope every period crawled (asked for 0.8 m/s from rest every 10 ms, the command reached
0.14 m/s in 0.5 s instead of 0.8 m/s in 0.2 s; on the paper scenario the robot took 17 s
instead of 2 to converge).

The same authority over the robot's speed: whatever the velocity loop asks, a channel torque
is limited to what keeps the measured velocity within its bound plus ``limits.overspeed``
(10 %) one period on (:meth:`ForceController._govern`): a loop wound up by a brake or a wrong
disturbance estimate cannot drive the robot past its limits, and the paper's scenario never
reaches the governor.

A late command. The ramp starts when the command becomes valid (its plan row's stamp plus
offset), not when it arrives: a row arriving delta after that, while the ramp begun then is
still on (it went to the previous plan's row for the same instant), retargets that ramp
instead of starting a new one. The command then is what it would have been had the plan come
in time, after a step of ``(eta_new - eta_old) S(delta / T_r)`` at arrival (0.7 % of the
change for a realtime loop's 10 ms). Starting afresh at arrival instead lagged the command by
delta and cost the paper scenario RMS 1.27 mm instead of 0.77 mm at 10 ms of delay, and
2.0 mm at 50 ms.
"""

import dataclasses
from typing import NamedTuple

import numpy as np

from .aismc import AismcConfig, SlidingModeController
from .command_schedule import CommandSchedule, ScheduleConfig
from .eso import EsoConfig, ExtendedStateObserver
from .plant import ModelConfig, split_wheel_torques, wheel_sum_difference
from .pose_feedback import NominalPose, PoseFeedbackConfig
from .ramp import linear_ramp, smoothstep
from .validation import Validated, check_live_change, spec
from .velocity_pi import PiConfig, VelocityPi

INNER_LOOPS = ('eso_aismc', 'pi')


@dataclasses.dataclass(frozen=True)
class LimitsConfig(Validated):
    """The inner loop's own bounds on the command it tracks, whatever it is sent."""

    v_max: float = spec('bound on |v| of the tracked command [m/s] (default: the LMPC\'s)',
                        0.8, lo=0.0, lo_open=True, hi=100.0, live=True)
    omega_max: float = spec('bound on |omega| of the tracked command [rad/s] (default: the '
                            'LMPC\'s)', 1.0, lo=0.0, lo_open=True, hi=100.0, live=True)
    acceleration: float = spec('peak rate of the tracked v [m/s^2] (above the paper '
                               'scenario\'s 3)', 4.0, lo=0.0, lo_open=True, hi=1e4, live=True)
    angular_acceleration: float = spec('peak rate of the tracked omega [rad/s^2] (above the '
                                       'paper scenario\'s 7.5)', 10.0, lo=0.0, lo_open=True,
                                       hi=1e4, live=True)
    overspeed: float = spec('fraction above v_max / omega_max of the measured velocity past '
                            'which no torque drives it further', 0.1, lo=0.0, hi=10.0,
                            live=True)
    overspeed_time: float = spec('time over which the governor brings a velocity past its '
                                 'bound back to it [s]; 0: one inner period', 0.1, lo=0.0,
                                 hi=10.0, live=True)

    @property
    def velocity(self):
        """``[v_max, omega_max]``."""
        return np.array([self.v_max, self.omega_max])

    @property
    def rates(self):
        """``[acceleration, angular_acceleration]``."""
        return np.array([self.acceleration, self.angular_acceleration])


@dataclasses.dataclass(frozen=True)
class ForceConfig(Validated):
    """Velocity loop (ESO + AISMC or PI), command schedule, limits and torque bound."""

    inner: str = spec('velocity loop: eso_aismc (the paper\'s ESO + AISMC) or pi (PI with '
                      'model feedforward on the measured velocity; the ESO runs beside it for '
                      'its estimate)', 'eso_aismc', choices=INNER_LOOPS)
    eso: EsoConfig = dataclasses.field(default_factory=EsoConfig)
    aismc: AismcConfig = dataclasses.field(default_factory=AismcConfig)
    pi: PiConfig = dataclasses.field(default_factory=PiConfig)
    schedule: ScheduleConfig = dataclasses.field(default_factory=ScheduleConfig)
    limits: LimitsConfig = dataclasses.field(default_factory=LimitsConfig)
    pose_feedback: PoseFeedbackConfig = dataclasses.field(default_factory=PoseFeedbackConfig)
    torque_limit: float = spec('saturation of each wheel torque [N m]', 20.0, lo=0.0,
                               lo_open=True, hi=1e4, live=True)


NO_SIGNALS = (float('nan'), float('nan'))   # the sliding signals of a PI inner loop


class ForceOutput(NamedTuple):
    """One inner step's torques and the internal signals worth recording.

    The pairs are tuples of floats (the step runs every inner period, and a 2-element array
    costs more to make than the step's arithmetic); ``np.asarray`` gives arrays."""

    torques: tuple            # (2,) [tau_l, tau_r] after saturation
    command: tuple            # (2,) smoothed desired velocity
    command_rate: tuple       # (2,) its derivative
    estimate: np.ndarray      # (4,) ESO [v^, d^_v, omega^, d^_omega]
    surface: tuple            # (2,) sliding variables s (nan with inner: pi)
    gain: tuple               # (2,) adapted switching gains gamma^ (nan with inner: pi)


class ForceController:
    """ESO + AISMC (or PI) for both channels with command smoothing and torque saturation."""

    def __init__(self, config: ForceConfig, model: ModelConfig, ramp_time, period):
        self.config = config
        self.ramp_time = ramp_time
        self.period = period
        gains = model.input_gains
        self._input_gains = tuple(float(g) for g in gains)
        self.observer = ExtendedStateObserver(config.eso, gains)
        self._sliding = config.inner == 'eso_aismc'
        self.velocity_loop = SlidingModeController(config.aismc, gains) if self._sliding \
            else VelocityPi(config.pi, gains)
        self.schedule = CommandSchedule(config.schedule)
        self.nominal = NominalPose(config.pose_feedback)
        self.reset()

    def reconfigure(self, config: ForceConfig):
        """Swap in ``config``, which may differ from the current one in live fields only
        (gains, schedule, torque limit); observer, surface and plan state are kept."""
        check_live_change(self.config, config)
        self.config = config
        self.observer.config = config.eso
        self.velocity_loop.config = config.aismc if self._sliding else config.pi
        self.schedule.config = config.schedule
        self.nominal.reconfigure(config.pose_feedback)

    def reset(self):
        """Forget all state; the next :meth:`step` initialises from its measurement."""
        self.started = False
        self._ramp = None
        self.velocity_loop.reset()
        self.schedule.reset()
        self.nominal.reset()
        self.clamped = 0          # commands clamped to the limits
        self.saturated_steps = 0  # steps with a wheel torque at its limit
        self.governed_steps = 0   # steps with a torque cut for overspeed (:meth:`_govern`)

    def offer(self, stamp, commands, offsets=(0.0,), poses=None):
        """A plan from the outer loop: ``commands`` (m, 2) valid from ``stamp + offsets``,
        with the poses (m, 3) predicted for then if it has them (:mod:`.command_schedule`);
        False when it is older than the plan in use."""
        return self.schedule.offer(stamp, commands, offsets, poses)

    def _ramp_to(self, t, target, ramp, start=None):
        """Ramp from ``start`` (default: the value held) at ``t`` to ``target``, clamped to
        the limits, taking at least long enough to stay within the rate limits; linear at
        them when it replaces a ramp still running (module docstring)."""
        limits = self.config.limits
        bounds, rates = (limits.v_max, limits.omega_max), \
            (limits.acceleration, limits.angular_acceleration)
        wanted = [float(target[0]), float(target[1])]
        clamped = [min(max(x, -b), b) for x, b in zip(wanted, bounds)]
        if clamped != wanted:
            self.clamped += 1
        running = start is None and t < self._ramp[0] + self._ramp[3] - 1e-12
        start = self._shaped(t)[0] if start is None else start
        duration = self.ramp_time if ramp is None else ramp
        limited = max(abs(c - s) / r for c, s, r in zip(clamped, start, rates))
        if running and 1.5 * limited > duration:
            shape, length = linear_ramp, limited
        else:
            shape, length = smoothstep, max(duration, 1.5 * limited)
        if length <= self.period * (1.0 + 1e-9):
            length = 0.0    # a step (module docstring: a ramp within one inner period)
        self._ramp = (float(t), start, clamped, length, shape)

    def _shaped(self, t):
        """``(command, rate)`` of the ramp at ``t``, as ``[v, omega]`` lists of floats."""
        t0, start, target, ramp, shape = self._ramp
        if ramp <= 0.0:
            return list(target), [0.0, 0.0]
        value, slope = shape((t - t0) / ramp)
        (s_v, s_w), (g_v, g_w) = start, target
        return ([s_v + (g_v - s_v) * value, s_w + (g_w - s_w) * value],
                [(g_v - s_v) * slope / ramp, (g_w - s_w) * slope / ramp])

    def _renominate(self, target):
        """Anchor the nominal pose at a plan row that has one; drop it on a stop or a row
        without one (the command is then followed as planned)."""
        if target.pose is not None and self.config.pose_feedback.enabled:
            self.nominal.anchor(target.since, target.pose)
        else:
            self.nominal.reset()

    def _corrected(self, command, measured_pose):
        """The pose feedback's command about the nominal, clamped to the limits."""
        limits = self.config.limits
        corrected = self.nominal.correct(command, measured_pose)
        return [min(max(c, -b), b) for c, b in zip(corrected, (limits.v_max, limits.omega_max))]

    def _govern(self, channels, measured, elapsed):
        """Limit, in place, each channel torque to what keeps its velocity within its bound
        plus ``limits.overspeed`` one period on; which channels it limited.

        The clamped command never asks for such a speed, but a velocity loop that wound up
        while something held the wheels (a drive's brake, an obstacle) or whose disturbance
        estimate is wrong can drive past it: released after 0.6 s of brake at 0.6 m/s, the
        paper's loop reached 2.3 m/s and 3.0 rad/s. With ``B`` the bound times ``1 +
        overspeed``, ``m`` the measured velocity, ``b0`` the channel's input gain and ``T``
        the period, the torque is clipped to ``[(-B - m), (B - m)] / (b0 T)``: the nominal
        acceleration that reaches +/-B in one period, the disturbance left out (what wound
        the loop up is in its estimate). Below the bound that only caps acceleration toward
        it, beyond it it brakes back, over ``limits.overspeed_time`` rather than one period:
        braking to the bound within one period acts on a measurement that is as old as the
        odometry's latency, and with 50 ms of it the paper's loop oscillated to 20 N m and
        lost the robot (4.5 m RMS; 76 mm over 0.1 s, 64 mm without the governor). A limited
        channel's integral holds, as under saturation."""
        limits = self.config.limits
        factor = 1.0 + limits.overspeed
        cut = [False, False]
        if elapsed <= 0.0:
            return cut
        # Past the bound, back to it over overspeed_time: braking to it within one period
        # acts on a measurement that may be tens of ms old, and oscillates.
        back = max(elapsed, limits.overspeed_time)
        for i, bound in enumerate((limits.v_max * factor, limits.omega_max * factor)):
            gain, m = self._input_gains[i], measured[i]
            low = (-bound - m) / (gain * (back if m < -bound else elapsed))
            high = (bound - m) / (gain * (back if m > bound else elapsed))
            if not low <= channels[i] <= high:
                channels[i] = min(max(channels[i], low), high)
                cut[i] = True
        if cut[0] or cut[1]:
            self.governed_steps += 1
        return cut

    def step(self, t, measured_velocity, measured_pose=None):
        """Return the :class:`ForceOutput` at ``t`` for the measured ``[v, omega]`` (and
        ``[x, y, theta]``, which the pose feedback needs).

        The first step holds the measured velocity, so the first plan is ramped to from there
        and, if none comes, the schedule brings the robot to rest after its timeout.
        """
        # Floats throughout: this runs every inner period, and numpy's per-call cost on
        # 2-element arrays was most of the headless run's time.
        t = float(t)
        measured = [float(measured_velocity[0]), float(measured_velocity[1])]
        if self._ramp is None:
            self._ramp = (t, measured, measured, 0.0, smoothstep)
            if self.schedule.stamp is None:
                # Stamped just before t, so that a plan computed at the start still wins.
                self.schedule.offer(t - 1e-6, [measured])
        target = self.schedule.update(t)
        if target is not None:
            late = target.since is not None and target.since < t - 1e-9 \
                and abs(self._ramp[0] - target.since) < 1e-9
            self._ramp_to(self._ramp[0] if late else t, target.value, target.ramp,
                          self._ramp[1] if late else None)
            self._renominate(target)
        if not self.started:
            self.observer.reset(measured)
            self._time, self._channels = t, (0.0, 0.0)
            self._saturated = (False, False)
            self.started = True
        elapsed = t - self._time
        estimate = self.observer.step(measured, self._channels, elapsed)
        command, rate = self._shaped(t)
        if self.nominal.pose is not None:
            self.nominal.advance(t, self._shaped((self.nominal.time + t) / 2.0)[0])
            if measured_pose is not None:
                command = self._corrected(command, measured_pose)
        v_hat, d_v, w_hat, d_w = estimate.tolist()
        loop = self.velocity_loop
        tracked = (v_hat, w_hat) if self._sliding else measured
        channels = loop.step(command, rate, tracked, (d_v, d_w), elapsed, self._saturated)
        governed = self._govern(channels, measured, elapsed)
        limit = self.config.torque_limit
        wheels = split_wheel_torques(channels)
        left, right = wheels
        torques = (min(max(left, -limit), limit), min(max(right, -limit), limit))
        saturated = torques != wheels
        self._saturated = (saturated or governed[0], saturated or governed[1])
        self.saturated_steps += int(saturated)
        self._channels = wheel_sum_difference(torques)
        self._time = t
        if self._sliding:
            surface, gain = loop.signals()
        else:
            surface = gain = NO_SIGNALS
        return ForceOutput(torques, tuple(command), tuple(rate), estimate, surface, gain)
