r"""Identify the robot's model from a short drive: excitation, fit, and what it gives the loops.

The model identified is the paper's reduced dynamics (eqs. 40-41) with friction, per channel
(``v`` and ``omega``; the channel torques are ``tau_v = tau_l + tau_r`` and
``tau_w = tau_l - tau_r``)::

    v'     = b_v tau_v - d_v v     - c_v g_v
    omega' = b_w tau_w - d_w omega - c_w g_w

    g_v = (sgn phi_l + sgn phi_r) / 2,   g_w = (sgn phi_l - sgn phi_r) / 2,
    phi_l ~ v + R omega,  phi_r ~ v - R omega      (the wheel speeds' signs, :mod:`.plant`)

with ``b_v = 1 / (m r)`` and ``b_w = R / (J r)`` the torque-to-acceleration gains, ``d`` the
viscous and ``c`` the Coulomb deceleration (Coulomb friction on the wheels opposes each
wheel's rotation, so in pure translation it is ``-c_v sgn v``, in pure rotation
``-c_w sgn omega``, and a turn on the move, with both wheels turning forwards, brakes the
translation only: g_w = 0). Optionally the torque reaches the wheels through a first-order
lag ``T_a tau_m' = tau - tau_m`` (the drive's current loop). From the file's wheel radius r
and half track R: ``m = 1 / (b_v r)``, ``J = R / (b_w r)``; Coulomb friction as the wheel
torque that gives it, ``c_v / (2 b_v)`` and ``c_w / (2 b_w)`` (the same number on both
channels for friction in the wheels alone; more on the angular one when the tyres scrub or
casters swivel in turns).

Fit (:func:`fit_model`): linear least squares on state-variable-filtered signals. Velocity,
torques and the friction signs are filtered by the same zero-phase low-pass (Butterworth,
order 2, ``identify.filter_cutoff``, forwards and backwards), the acceleration is the
central difference of the filtered velocity; filtering every term of a linear-in-parameters
equation by the same linear filter keeps the equation, and removes the odometry noise that
differentiation amplifies. The torque commanded at odometry stamp t_k acts over
[t_k, t_k+1] (the graph's convention: the torque answering an odometry carries its stamp),
so the central difference at t_k is matched with the mean of the torques at t_k-1 and t_k.
With the lag, the torques are first replaced by their mean over each period under the lag
(exact for a command held over the period); T_a is the minimiser of the summed
1 - R^2 of the two channels, over a grid refined by a bounded scalar search. Rows where a
filtered wheel ground speed is below ``identify.stick_speed``, and those the filter spreads
them to, are left out: there a wheel sticks or creeps, its friction is anything between
-c and c rather than +/-c, and fitting those rows biased m by 16 % on the ODE plant's
Coulomb friction. Assumptions: no other force acts (an external disturbance, a slope, a
pull on a cable go into the friction and gain estimates); the twist of ``odom`` is the
robot's (encoder slip scales b); both wheels' friction is alike (an asymmetric viscous term
couples the channels); the signs of the wheel speeds are those of the filtered velocity.

Intervals: a circular block bootstrap (blocks of ``identify.block`` seconds, 400 resamples,
fixed seed) of the regression rows, 95 % percentile intervals of every parameter and of m
and J. The filtered residual is correlated over about 1 / cutoff, so the covariance of plain
least squares (white residuals) would make the intervals too narrow; blocks much longer than
that keep the correlation inside each. Per channel the fit reports R^2 and the residual's RMS
(acceleration units).

A fit it cannot trust raises :class:`IdentificationError` naming the reason: too little
excitation (the velocity's response below ``identify.min_snr`` times the odometry noise, or
fewer than 3 s of data), a residual too large (R^2 below ``identify.min_r2``), or estimates
that are not physical (a gain not positive, m or J outside ModelConfig's range, an interval
wider than ``identify.max_interval`` of the estimate, or a friction term significantly
negative).

Wheel radius and half track (:func:`fit_geometry`), when the robot publishes its wheel speeds
(``joint_states``): from the rolling kinematics (the paper's convention: the left
wheel's speed w_l turns the robot toward +omega)::

    v = r (w_l + w_r) / 2,    omega = (r / R) (w_l - w_r) / 2

each a regression through the origin, of the odometry's twist on the wheel speeds
interpolated to the odometry's stamps, both filtered by the fit's low-pass (the same linear
filter on both sides keeps the equation and removes the noise): r from the first, r / R from
the second, R their ratio; intervals by the same block bootstrap (the two channels drawn with
the same blocks, so R's draws pair r's). Assumptions: the odometry's twist does not come from
these wheel speeds (wheel odometry computed with the file's r and R gives those back: use a
twist from elsewhere, a laser or visual odometry, an external tracker); the wheels roll
without slip (slip and tyre scrub make r and R the effective ones, which is what turns wheel
torques into the robot's motion). m and J are then computed with the fitted r and R.

Excitation (:class:`Excitation`, ``reset``/``step`` like the other components, one step per
odometry): at rest for ``identify.listen`` seconds (the odometry noise is measured there),
then segments of ``identify.cycle`` seconds in turn: spinning on the spot at +omega_0,
shuttling straight at +/-v_0, spinning at -omega_0, shuttling again (omega_0, v_0:
``OPERATING`` of the bounds, omega_0 R at most v_max). Spinning, the wheels turn opposite
ways, shuttling the same way, so through the excitation about these operating speeds a
wheel seldom stops (only at the shuttles' turns and between segments): with a multisine
about zero speed both wheels crossed zero so often that the stick rows left 10 % of the data
and J off by 9 % with the odometry noise. The spins give the angular channel's Coulomb term
(each way), the shuttles the linear one's; each channel's gain is in both.

On each channel the excitation is a multisine, the sum of sines at the harmonics
k / ``identify.cycle`` Hz inside ``identify.band`` (interleaved: alternate harmonics on the
two channels, so the two are orthogonal over each cycle), with Schroeder's
phases (a low crest factor: the torque bound is used by the signal, not its peaks),
normalised to a peak of 1. A multisine puts all its power in the band where the velocity
response is large and the gain separates from the friction, and none at zero frequency, so
the robot does not drift from the operating speed. (A PRBS has power down to zero frequency,
and its velocity random-walks; a chirp excites one frequency at a time, and the amplitude
rule below would chase it.) Its amplitude, per channel and kind of segment, starts at
``identify.initial_amplitude`` of the torque bound and doubles every
``identify.doubling_time`` while the velocity's RMS over the last second is below
``identify.response`` of the segment's operating speed (at least ``NOISE_FACTOR`` times the
odometry noise), and halves as fast when it exceeds it by half. Around it, a weak PI loop
holds the operating speeds, with the friction fitted so far (refitted every second) as
feedforward and its integral in torque (a robot far heavier than the file says still gets
moving), and a weak position loop (``identify.position_bandwidth``): spinning, the distance
along the heading is pulled back to the start; shuttling, it turns back at ``SHUTTLE_TURN``
of ``identify.radius`` and steers toward the line through the start. Beyond v_max
(omega_max) a channel is pulled back to its reference instead. Each channel's excitation
peaks at ``EXCITATION_SHARE`` of the wheel torque bound (the torque limit, or
``identify.torque_max`` below it), and each wheel torque is clipped to the bound. After
``identify.duration`` (or on :meth:`Excitation.stop`, or farther than ``identify.radius``
from the start) it brakes to rest: a velocity loop to zero, then zero torques.
"""

import dataclasses
import math

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import butter, filtfilt, lfilter

from .errors import ConfigError, IdentificationError
from .plant import ModelConfig, split_wheel_torques, wheel_sum_difference
from .validation import Validated, spec

EXCITATION_SHARE = 0.8    # peak of each channel's excitation, of the wheel torque bound
NEGATIVE_FRICTION = 0.05  # of the RMS acceleration: a friction term below it is not physical
BOOTSTRAP_SAMPLES = 400
BOOTSTRAP_SEED = 20
LAG_GRID = (0.0, 0.005, 0.01, 0.02, 0.03, 0.05, 0.075, 0.1, 0.15, 0.2)   # T_a tried [s]
MIN_SECONDS = 3.0         # least data a fit is made from
REST_SPEED = (0.01, 0.02)  # [m/s, rad/s] at rest, braking done
REST_TIME = 0.5           # s at rest before the torques go to zero
BRAKE_TIMEOUT = 5.0       # s of braking at most
LOOP_GAIN = 1.0           # [1/s] and
LOOP_INTEGRAL = 0.5       # [torque bounds per s per operating speed of error]: weak PI
LOOP_SHARE = 0.8          # of the wheel torque bound: the most the loops ask per channel
OPERATING = 0.55          # operating speeds, of the bounds
RESPONSE_WINDOW = 0.3     # s of a segment before its response is judged
SEGMENT_RAMP = 1.0        # s: the ramp into a segment's operating speed
SEGMENTS = (('spin', 1), ('shuttle', 1), ('spin', -1), ('shuttle', -1))
LATERAL_GAIN = 2.0        # [rad/m] and
LATERAL_TURN = 0.3        # [rad]: a shuttle's turn toward the line through the start
NOISE_FACTOR = 3.0        # least response of a segment, times the odometry noise
SHUTTLE_TURN = 0.6        # of the radius: where a shuttle turns back
BRAKE_TIME = 0.5          # s: time constant of the pull back from beyond a speed bound
REFIT_EVERY = 1.0         # s between the excitation's refits of the gains
PHASES = ('listen', 'excite', 'brake', 'done')


@dataclasses.dataclass(frozen=True)
class IdentifyConfig(Validated):
    """The excitation's bounds and shape, and the fit's acceptance thresholds."""

    duration: float = spec('excitation time, after the listen time [s]', 30.0, lo=3.0,
                           hi=3600.0)
    listen: float = spec('time at rest first, measuring the odometry noise [s]', 1.0,
                         lo=0.0, hi=60.0)
    radius: float = spec('farthest the robot may go from its start: beyond it the excitation '
                         'ends and it brakes [m]', 0.5, lo=0.0, lo_open=True, hi=100.0)
    v_max: float = spec('bound on |v| during the excitation [m/s]', 0.3, lo=0.0, lo_open=True,
                        hi=10.0)
    omega_max: float = spec('bound on |omega| during the excitation [rad/s]', 1.0, lo=0.0,
                            lo_open=True, hi=20.0)
    torque_max: float = spec('bound on each wheel torque [N m], below the force controller\'s '
                             'torque_limit; 0: torque_limit', 0.0, lo=0.0, hi=1e4)
    band: tuple = spec('frequency band of the multisine [Hz]', (0.2, 2.0), length=2,
                       lo=0.0, lo_open=True, hi=50.0)
    cycle: float = spec('period of the multisine [s] (frequency resolution 1 / cycle)', 5.0,
                        lo=1.0, hi=60.0)
    initial_amplitude: float = spec('first excitation amplitude, of the wheel torque bound',
                                    0.002, lo=0.0, lo_open=True, hi=1.0)
    doubling_time: float = spec('time in which the amplitude doubles while the response is '
                                'below target [s]', 0.5, lo=0.05, hi=60.0)
    response: float = spec('target RMS of the velocity response about a segment\'s '
                           'operating speed, of that speed', 0.3, lo=0.01, hi=1.0)
    position_bandwidth: float = spec('gain of the position loops: the speed asked per metre '
                                     'along the heading from the start, the turn rate per '
                                     'radian of heading off a shuttle\'s [1/s]', 0.4, lo=0.0,
                                     hi=10.0)
    filter_cutoff: float = spec('cutoff of the fit\'s low-pass [Hz]', 4.0, lo=0.1, hi=100.0)
    stick_speed: float = spec('wheel ground speed below which a wheel may stick: rows there '
                              '(and as far as the filter spreads them) are left out of the fit '
                              '[m/s]', 0.03, lo=0.0, hi=10.0)
    block: float = spec('block length of the bootstrap [s]', 2.0, lo=0.1, hi=60.0)
    fit_lag: bool = spec('fit a first-order drive lag too', True, kind=bool)
    min_snr: float = spec('least ratio of the velocity response\'s RMS to the odometry '
                          'noise', 5.0, lo=1.0, hi=1e4)
    min_r2: float = spec('least R^2 of each channel\'s fit', 0.6, lo=0.0, hi=1.0)
    max_interval: float = spec('widest 95 % interval of m and J accepted, of the estimate',
                               0.2, lo=0.0, lo_open=True, hi=10.0)
    acceleration_margin: float = spec('share of the torque limit that limits.acceleration '
                                      'and angular_acceleration may use on their own channel',
                                      0.5, lo=0.0, lo_open=True, hi=1.0)

    def __post_init__(self):
        super().__post_init__()
        low, high = self.band
        if not low < high:
            raise ConfigError(f'identify.band={list(self.band)!r}: the first must be below '
                              'the second')
        if len(harmonics(self)) < 4:
            raise ConfigError(f'identify.band={list(self.band)!r}: fewer than 4 harmonics of '
                              f'1 / cycle={1.0 / self.cycle:g} Hz in it: widen it or lengthen '
                              'cycle')


@dataclasses.dataclass(frozen=True)
class IdentifySection(Validated):
    """The ``/**/identify`` section of a parameter file: ``identify.*``."""

    identify: IdentifyConfig = dataclasses.field(default_factory=IdentifyConfig)


def harmonics(config: IdentifyConfig):
    """The harmonics k of 1 / cycle inside the band."""
    low, high = config.band
    return [k for k in range(1, int(high * config.cycle) + 1)
            if low <= k / config.cycle <= high]


class Multisine:
    """``sum_k sin(2 pi k t / T + phi_k)`` over one channel's harmonics, peak 1 (Schroeder's
    phases ``phi_k = -pi j (j + 1) / n`` of the j-th of n)."""

    def __init__(self, ks, cycle):
        self.frequencies = 2.0 * np.pi * np.asarray(ks, dtype=float) / cycle
        n = len(ks)
        self.phases = -np.pi * np.arange(n) * (np.arange(n) + 1) / n
        grid = np.linspace(0.0, cycle, 4096, endpoint=False)
        self.scale = 1.0 / np.max(np.abs(self._raw(grid)))

    def _raw(self, t):
        t = np.asarray(t, dtype=float)
        return np.sin(np.multiply.outer(t, self.frequencies) + self.phases).sum(axis=-1)

    def __call__(self, t):
        return self.scale * self._raw(t)


def _lowpass(cutoff, period):
    """The fit's filter: ``(b, a)`` of a Butterworth low-pass of order 2 at ``cutoff`` [Hz]
    (at most 0.4 of the sampling rate), and the samples its transient lasts."""
    cutoff = min(cutoff, 0.4 / period)
    return butter(2, 2.0 * cutoff * period), max(2, int(round(1.0 / (cutoff * period))))


def _lagged(torques, period, lag):
    """The mean over each period of the torque a first-order lag ``T_a tau_m' = tau - tau_m``
    applies under ``torques`` (rows per sample, each held for a period, from rest)."""
    if lag <= 0.0:
        return torques
    decay = math.exp(-period / lag)
    share = lag / period * (1.0 - decay)
    # tau_m at each sample time, from the commands before it.
    start = lfilter([0.0, 1.0 - decay], [1.0, -decay], torques, axis=0)
    return torques + (start - torques) * share


@dataclasses.dataclass(frozen=True)
class ChannelFit:
    """One channel's estimates ``[b, d, c]`` (gain, viscous, Coulomb), their 95 % intervals
    (3, 2), R^2 and the residual's RMS (m/s^2 or rad/s^2), and the velocity response's ratio
    to the odometry noise."""

    parameters: tuple
    intervals: tuple
    r2: float
    residual: float
    snr: float

    @property
    def gain(self):
        """b."""
        return self.parameters[0]


@dataclasses.dataclass(frozen=True)
class Identification:
    """The identified model: both channels, m and J with intervals, the lag, the data span."""

    linear: ChannelFit
    angular: ChannelFit
    mass: float
    mass_interval: tuple
    inertia: float
    inertia_interval: tuple
    torque_lag: float
    wheel_radius: float
    half_track: float
    seconds: float

    @property
    def coulomb_torques(self):
        """Wheel Coulomb torque ``[from the linear, from the angular channel]`` [N m]."""
        return (self.linear.parameters[2] / (2.0 * self.linear.gain),
                self.angular.parameters[2] / (2.0 * self.angular.gain))

    def acceleration_limits(self, torque_limit, velocity_limits, margin):
        """``(acceleration, angular_acceleration)`` the torque limit gives each channel with
        ``margin`` of its wheel torque budget ``2 torque_limit``, against the Coulomb and the
        viscous friction at the velocity limits."""
        limits = []
        for fit, top in zip((self.linear, self.angular), velocity_limits):
            b, d, c = fit.parameters
            limits.append(max(margin * b * 2.0 * torque_limit - max(c, 0.0)
                              - max(d, 0.0) * top, 0.0))
        return tuple(limits)

    def lines(self):
        """The estimates as text lines, each with its interval."""
        (m_lo, m_hi), (j_lo, j_hi) = self.mass_interval, self.inertia_interval
        out = [f'mass     m = {self.mass:.4g} kg  [{m_lo:.4g}, {m_hi:.4g}]',
               f'inertia  J = {self.inertia:.4g} kg m^2  [{j_lo:.4g}, {j_hi:.4g}]']
        units = (('m/s^2', 'v'), ('rad/s^2', 'omega'))
        for name, fit, (unit, velocity) in zip(('linear', 'angular'),
                                               (self.linear, self.angular), units):
            (b, d, c), ((b_lo, b_hi), (d_lo, d_hi), (c_lo, c_hi)) = fit.parameters, \
                fit.intervals
            out.append(f'{name:7s}  b = {b:.4g} [{b_lo:.4g}, {b_hi:.4g}] {unit}/(N m),  '
                       f'viscous {d:.3g} [{d_lo:.3g}, {d_hi:.3g}] 1/s,  Coulomb {c:.3g} '
                       f'[{c_lo:.3g}, {c_hi:.3g}] {unit};  R^2 {fit.r2:.3f}, residual '
                       f'{fit.residual:.3g} {unit} RMS, response/noise {fit.snr:.0f}')
        coulomb_v, coulomb_w = self.coulomb_torques
        out.append(f'wheel Coulomb torque {coulomb_v:.3g} N m (linear), {coulomb_w:.3g} N m '
                   f'(angular); drive lag {self.torque_lag * 1000:.0f} ms; '
                   f'{self.seconds:.1f} s of data')
        return out


def _uniform(times, torques, velocities):
    """The samples on a uniform grid of their median period (recordings may jitter)."""
    times = np.asarray(times, dtype=float)
    torques = np.asarray(torques, dtype=float).reshape(-1, 2)
    velocities = np.asarray(velocities, dtype=float).reshape(-1, 2)
    if len(times) < 10:
        raise IdentificationError(f'too little excitation: {len(times)} samples')
    period = float(np.median(np.diff(times)))
    if not period > 0.0:
        raise IdentificationError('the samples\' times do not increase')
    if np.all(np.abs(np.diff(times) - period) < 1e-6 * period + 1e-9):
        return period, torques, velocities
    grid = times[0] + period * np.arange(int((times[-1] - times[0]) / period) + 1)
    # The torque is held from its stamp on: take the last one at or before each grid time.
    index = np.clip(np.searchsorted(times, grid + 1e-9, side='right') - 1, 0, len(times) - 1)
    speeds = np.column_stack([np.interp(grid, times, velocities[:, i]) for i in range(2)])
    return period, torques[index], speeds


def _noise(velocities):
    """The odometry noise of each channel where it was not measured at rest: from the median
    absolute second difference (white noise's has the standard deviation sqrt(6) sigma; a
    smooth velocity's, sampled at 100 Hz, is of order a' T^2, and the median ignores the
    kinks where the torque jumps). The velocity's content above the fit's band is no
    measure: the force controller's torques move the robot there too."""
    second = np.diff(velocities, n=2, axis=0)
    return np.median(np.abs(second), axis=0) / (0.6745 * math.sqrt(6.0))


def _regression(period, torques, velocities, half_track, lowpass, lag, stick_speed):
    """Per channel ``(X (n, 3), y (n,))`` of the filtered model, and the filtered velocity."""
    filt, edge = lowpass
    smooth = filtfilt(*filt, velocities, axis=0)
    channels = np.column_stack(wheel_sum_difference(_lagged(torques, period, lag).T))
    # The torque over [t_k-1, t_k+1], which the central difference at t_k sees.
    acting = np.vstack([channels[:1], (channels[1:] + channels[:-1]) / 2.0])
    wheels = np.column_stack([smooth[:, 0] + half_track * smooth[:, 1],
                              smooth[:, 0] - half_track * smooth[:, 1]])
    left, right = np.sign(wheels).T
    signs = np.column_stack([(left + right) / 2.0, (left - right) / 2.0])
    acting, signs = filtfilt(*filt, acting, axis=0), filtfilt(*filt, signs, axis=0)
    acceleration = np.gradient(smooth, period, axis=0)
    # Rows where a wheel sticks or nearly (its friction is not +/-c there), and those the
    # filter spreads them to, are dropped; so are the filter's start and end transients.
    still = np.min(np.abs(wheels), axis=1) < stick_speed
    still[:edge] = still[-edge:] = True
    spread = max(1, edge // 2)
    keep = ~np.convolve(still, np.ones(2 * spread + 1), mode='same').astype(bool)
    return [(np.column_stack([acting[keep, i], -smooth[keep, i], -signs[keep, i]]),
             acceleration[keep, i]) for i in range(2)], smooth


def _solve(x, y):
    theta, *_ = np.linalg.lstsq(x, y, rcond=None)
    return theta


def quick_fit(times, torques, velocities, model: ModelConfig, config: IdentifyConfig):
    """``((b_v, d_v, c_v), (b_w, d_w, c_w))`` of a plain fit of the data so far, without
    lag, intervals or checks (the excitation's loops use it)."""
    period, torques, velocities = _uniform(times, torques, velocities)
    rows, _ = _regression(period, torques, velocities, model.half_track,
                          _lowpass(config.filter_cutoff, period), 0.0, config.stick_speed)
    return tuple(tuple(float(p) for p in _solve(x, y)) if len(y) > 10 else (0.0, 0.0, 0.0)
                 for x, y in rows)


def fit_model(times, torques, velocities, model: ModelConfig, config: IdentifyConfig,
              noise=None):
    """Fit the module docstring's model to samples: ``times`` (n,), the wheel ``torques``
    (n, 2) ``[tau_l, tau_r]`` commanded at each time, the measured ``velocities`` (n, 2)
    ``[v, omega]``; r and R from ``model``. ``noise`` (2,): the odometry noise's standard
    deviation where it was measured at rest (else it is estimated from the data).

    Returns an :class:`Identification`; raises :class:`IdentificationError` for a fit it
    cannot trust (module docstring).
    """
    period, torques, velocities = _uniform(times, torques, velocities)
    seconds = period * (len(velocities) - 1)
    if seconds < MIN_SECONDS:
        raise IdentificationError(f'too little excitation: {seconds:.1f} s of data, '
                                  f'{MIN_SECONDS:g} s at least')
    lowpass = _lowpass(config.filter_cutoff, period)
    noise = _noise(velocities) if noise is None else np.asarray(noise, dtype=float)
    response = np.std(velocities, axis=0)
    snr = response / np.maximum(noise, 1e-12)
    names = ('linear (v)', 'angular (omega)')
    for i in range(2):
        if snr[i] < config.min_snr:
            raise IdentificationError(
                f'too little excitation on the {names[i]} channel: velocity RMS '
                f'{response[i]:.3g}, {snr[i]:.1f} times the odometry noise ({noise[i]:.2g}), '
                f'{config.min_snr:g} needed')

    def fitted(lag):
        rows, _ = _regression(period, torques, velocities, model.half_track, lowpass, lag,
                              config.stick_speed)
        thetas = [_solve(x, y) for x, y in rows]
        cost = sum(np.sum((y - x @ t) ** 2) / np.sum((y - y.mean()) ** 2)
                   for (x, y), t in zip(rows, thetas))
        return cost, rows, thetas

    lag = 0.0
    if config.fit_lag:
        # The grid's best, refined between its neighbours (the cost is smooth in T_a).
        costs = [fitted(g)[0] for g in LAG_GRID]
        best = int(np.argmin(costs))
        lag = float(minimize_scalar(lambda g: fitted(g)[0], method='bounded', bounds=(
            LAG_GRID[max(best - 1, 0)], LAG_GRID[min(best + 1, len(LAG_GRID) - 1)]),
            options={'xatol': 2e-4}).x)
    _, rows, thetas = fitted(lag)
    fits = [_channel(x, y, theta, period, config, s) for (x, y), theta, s
            in zip(rows, thetas, snr)]
    for name, (fit, _), (_, y) in zip(names, fits, rows):
        _check_channel(name, fit, config, float(np.sqrt(np.mean(y ** 2))))
    r, R = model.wheel_radius, model.half_track
    (linear, gains_v), (angular, gains_w) = fits
    estimates = {}
    for name, value, draws in (('mass', 1.0 / (linear.gain * r), 1.0 / (gains_v * r)),
                               ('inertia', R / (angular.gain * r), R / (gains_w * r))):
        estimates[name] = (value, _interval(name, value, draws, config))
    (mass, mass_interval), (inertia, inertia_interval) = estimates['mass'], estimates['inertia']
    return Identification(linear=linear, angular=angular, mass=float(mass),
                          mass_interval=mass_interval, inertia=float(inertia),
                          inertia_interval=inertia_interval, torque_lag=float(lag),
                          wheel_radius=r, half_track=R, seconds=float(seconds))


def _check_channel(name, fit, config, scale):
    """Refuse a channel's fit that is poor or not physical; ``scale``: the RMS of its
    acceleration (a friction term below -NEGATIVE_FRICTION of it is not physical)."""
    if fit.r2 < config.min_r2:
        raise IdentificationError(f'residual too large on the {name} channel: R^2 '
                                  f'{fit.r2:.2f}, {config.min_r2:g} needed')
    if not fit.gain > 0.0:
        raise IdentificationError(f'not physical: the {name} channel\'s torque gain is '
                                  f'{fit.gain:.3g} (it must be positive)')
    for what, (lo, hi) in zip(('viscous', 'Coulomb'), fit.intervals[1:]):
        if hi < -NEGATIVE_FRICTION * scale:
            raise IdentificationError(f'not physical: the {name} channel\'s {what} friction '
                                      f'is negative (interval [{lo:.3g}, {hi:.3g}])')


def _interval(name, value, draws, config):
    """The 95 % interval of m or J from the bootstrap draws; IdentificationError when the
    value is outside ModelConfig's range or the interval too wide."""
    record = next(f for f in dataclasses.fields(ModelConfig) if f.name == name).metadata['spec']
    if not record.lo < value <= record.hi:
        raise IdentificationError(f'not physical: {name} {value:.4g} outside '
                                  f'{record.allowed()}')
    draws = draws[np.isfinite(draws) & (draws > 0.0)]
    if len(draws) < 0.9 * BOOTSTRAP_SAMPLES:
        raise IdentificationError(f'too little excitation: the {name}\'s torque gain is not '
                                  'positive in most bootstrap resamples')
    low, high = (float(q) for q in np.percentile(draws, [2.5, 97.5]))
    width = (high - low) / value
    if width > config.max_interval:
        raise IdentificationError(
            f'too little excitation: the {name}\'s 95 % interval [{low:.4g}, {high:.4g}] is '
            f'{width:.0%} of the estimate {value:.4g}, {config.max_interval:.0%} accepted')
    return (low, high)


def _channel(x, y, theta, period, config, snr):
    """The :class:`ChannelFit` of one channel's rows and the bootstrap draws of its first
    parameter."""
    residual = y - x @ theta
    r2 = 1.0 - float(np.sum(residual ** 2) / np.sum((y - y.mean()) ** 2))
    block = max(1, int(round(config.block / period)))
    count = max(len(y) // block, 1)
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    draws = np.empty((BOOTSTRAP_SAMPLES, x.shape[1]))
    # Circular blocks: every row is drawn equally often (plain moving blocks underweight
    # the ends, where the braking is).
    for i in range(BOOTSTRAP_SAMPLES):
        index = ((rng.integers(0, len(y), size=count)[:, None] + np.arange(block))
                 % len(y)).ravel()
        draws[i] = _solve(x[index], y[index])
    intervals = tuple(tuple(float(q) for q in np.percentile(draws[:, j], [2.5, 97.5]))
                      for j in range(x.shape[1]))
    fit = ChannelFit(parameters=tuple(float(t) for t in theta), intervals=intervals, r2=r2,
                     residual=float(np.sqrt(np.mean(residual ** 2))), snr=float(snr))
    return fit, draws[:, 0]


@dataclasses.dataclass(frozen=True)
class Geometry:
    """Wheel radius and half track fitted from wheel speeds and odometry (module docstring):
    the estimates, their 95 % intervals, both regressions (:class:`ChannelFit` of ``[r]``
    and ``[r / R]``), and the data span."""

    wheel_radius: float
    wheel_radius_interval: tuple
    half_track: float
    half_track_interval: tuple
    linear: ChannelFit
    angular: ChannelFit
    seconds: float

    def lines(self):
        """The estimates as text lines, each with its interval."""
        (r_lo, r_hi), (h_lo, h_hi) = self.wheel_radius_interval, self.half_track_interval
        return [f'wheel radius r = {self.wheel_radius:.5g} m  [{r_lo:.5g}, {r_hi:.5g}], half '
                f'track R = {self.half_track:.5g} m  [{h_lo:.5g}, {h_hi:.5g}]: from '
                f'joint_states with odometry ({self.seconds:.1f} s; R^2 {self.linear.r2:.4f} '
                f'on v, {self.angular.r2:.4f} on omega)']


def fit_geometry(times, velocities, wheel_times, wheel_speeds, config: IdentifyConfig):
    """Fit r and R (module docstring) to the odometry's ``velocities`` (n, 2) ``[v, omega]``
    at ``times`` (n,) and the wheel speeds (m, 2) ``[w_l, w_r]`` [rad/s] at ``wheel_times``
    (m,), interpolated to the odometry's times within their span. Returns a
    :class:`Geometry`; raises :class:`IdentificationError` for a fit it cannot trust (too
    little of either motion, R^2 below ``identify.min_r2``, r or R outside ModelConfig's
    range or its interval wider than ``identify.max_interval``)."""
    times = np.asarray(times, dtype=float)
    wheel_times = np.asarray(wheel_times, dtype=float)
    wheel_speeds = np.asarray(wheel_speeds, dtype=float).reshape(-1, 2)
    if len(wheel_times) < 10:
        raise IdentificationError(f'too little excitation: {len(wheel_times)} joint_states '
                                  'samples')
    velocities = np.asarray(velocities, dtype=float).reshape(-1, 2)
    inside = (times >= wheel_times[0]) & (times <= wheel_times[-1])
    # Both on a grid of the odometry's median period over their common span.
    period = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
    if not period > 0.0 or inside.sum() < 10:
        raise IdentificationError('too little excitation: fewer than 10 odometry samples '
                                  'within the joint_states\' span')
    span = times[inside]
    grid = span[0] + period * np.arange(int((span[-1] - span[0]) / period) + 1)
    speeds, velocities = ([np.interp(grid, t, values[:, i]) for i in range(2)]
                          for t, values in ((wheel_times, wheel_speeds), (times, velocities)))
    speeds, velocities = np.column_stack(speeds), np.column_stack(velocities)
    seconds = period * (len(grid) - 1)
    if seconds < MIN_SECONDS:
        raise IdentificationError(f'too little excitation: {seconds:.1f} s of joint_states '
                                  f'with odometry, {MIN_SECONDS:g} s at least')
    filt, edge = _lowpass(config.filter_cutoff, period)
    rolled = filtfilt(*filt, np.column_stack(wheel_sum_difference(speeds.T)) / 2.0,
                      axis=0)[edge:-edge]
    measured = filtfilt(*filt, velocities, axis=0)[edge:-edge]
    fits = []
    for i, name in enumerate(('v on (w_l + w_r) / 2', 'omega on (w_l - w_r) / 2')):
        x, y = rolled[:, i:i + 1], measured[:, i]
        if not np.std(x) > 0.0:
            raise IdentificationError(f'too little excitation: the wheels never turned for '
                                      f'{name}')
        fit, draws = _channel(x, y, _solve(x, y), period, config, math.inf)
        if not fit.gain > 0.0:
            raise IdentificationError(f'not physical: {name} gives {fit.gain:.3g} (it must be '
                                      'positive): joint_states\' signs or order are not the '
                                      'paper\'s (its first wheel turns the robot toward '
                                      '+omega, both positive rolling forward)')
        if fit.r2 < config.min_r2:
            raise IdentificationError(f'residual too large fitting {name}: R^2 {fit.r2:.2f}, '
                                      f'{config.min_r2:g} needed (wheels slipping?)')
        fits.append((fit, draws))
    (linear, radii), (angular, ratios) = fits
    radius = linear.gain
    half_track = radius / angular.gain
    return Geometry(wheel_radius=radius, wheel_radius_interval=_interval(
                        'wheel_radius', radius, radii, config),
                    half_track=half_track, half_track_interval=_interval(
                        'half_track', half_track, radii / ratios, config),
                    linear=linear, angular=angular, seconds=float(seconds))


class Excitation:
    """The identification drive as a state machine stepped on each odometry (module
    docstring): ``listen`` at rest, ``excite``, ``brake``, ``done``.

    ``step(t, measured)`` with ``measured = [x, y, theta, v, omega]`` returns the wheel
    torques ``(tau_l, tau_r)`` to apply until the next odometry and records the sample;
    :meth:`samples` gives what :func:`fit_model` takes.
    """

    def __init__(self, config: IdentifyConfig, model: ModelConfig, torque_limit):
        self.config = config
        self.model = model
        self.bound = min(torque_limit, config.torque_max) if config.torque_max > 0.0 \
            else float(torque_limit)
        ks = harmonics(config)
        self.signals = (Multisine(ks[1::2], config.cycle), Multisine(ks[0::2], config.cycle))
        # The operating speeds: spinning at omega_0 with v about 0 keeps the wheels turning
        # opposite ways, shuttling at +/-v_0 with omega about 0 the same way.
        spin = OPERATING * min(config.omega_max, config.v_max / model.half_track)
        shuttle = OPERATING * config.v_max
        self.operating = {'spin': (0.0, spin), 'shuttle': (shuttle, 0.0)}
        self.scales = (shuttle, spin)
        half_track = model.half_track
        self.targets = {'spin': (config.response * half_track * spin, config.response * spin),
                        'shuttle': (config.response * shuttle,
                                    config.response * shuttle / half_track)}
        self.reset()

    @property
    def total_time(self):
        """The longest the drive takes [s]: listen, excitation, braking."""
        return self.config.listen + self.config.duration + BRAKE_TIMEOUT

    def bounds(self):
        """What the drive keeps to, as text lines (the dry run prints them)."""
        c = self.config
        low, high = c.band
        (_, spin), (shuttle, _) = self.operating['spin'], self.operating['shuttle']
        return [f'wheel torque  |tau| <= {self.bound:g} N m (each channel\'s multisine peaks '
                f'at {EXCITATION_SHARE * self.bound:g} N m of it)',
                f'speeds        |v| <= {c.v_max:g} m/s, |omega| <= {c.omega_max:g} rad/s: '
                f'spins at +/-{spin:.3g} rad/s and shuttles at +/-{shuttle:.3g} m/s, '
                f'{c.cycle:g} s each',
                f'radius        {c.radius:g} m about the start (shuttles turn back at '
                f'{SHUTTLE_TURN * c.radius:g} m)',
                f'multisine     {low:g}-{high:g} Hz, cycle {c.cycle:g} s, amplitude from '
                f'{c.initial_amplitude * self.bound:.3g} N m doubling every '
                f'{c.doubling_time:g} s up to a velocity RMS of {c.response:.0%} of the '
                'operating speed',
                f'duration      {c.listen:g} s at rest, {c.duration:g} s of excitation, '
                f'braking to rest (at most {BRAKE_TIMEOUT:g} s): '
                f'{self.total_time:g} s at most']

    def reset(self):
        """Forget the drive: the next :meth:`step` starts listening there."""
        self.phase = PHASES[0]
        self.reason = None
        self._start = None
        self._times, self._torques, self._velocities, self._phases = [], [], [], []
        self._wheel_times, self._wheel_speeds = [], []
        first = self.config.initial_amplitude * self.bound
        self.amplitude = {kind: [first, first] for kind in self.operating}
        self.parameters = tuple((g, 0.0, 0.0) for g in self.model.input_gains)
        self._next_refit = None
        self._rest_since = None
        self._brake_start = None
        self._segment = None
        self._integral = [0.0, 0.0]
        self.noise = None
        self.farthest = 0.0   # m from the start, the most so far

    @property
    def gains(self):
        """``(b_v, b_w)`` the loops use: the file's, then the refits'."""
        return tuple(p[0] for p in self.parameters)

    def stop(self, reason):
        """End the excitation now (``reason``: why); it brakes to rest from the next step."""
        if self.phase in ('listen', 'excite'):
            self.phase, self.reason = 'brake', reason

    @property
    def done(self):
        """Whether the drive has ended and the robot is at rest (torques zero)."""
        return self.phase == 'done'

    def samples(self, phases=('excite', 'brake')):
        """``(times (n,), torques (n, 2), velocities (n, 2))`` recorded in ``phases``."""
        index = [i for i, p in enumerate(self._phases) if p in phases]
        return (np.asarray(self._times)[index], np.asarray(self._torques).reshape(-1, 2)[index],
                np.asarray(self._velocities).reshape(-1, 2)[index])

    def wheel_samples(self):
        """``(times (m,), speeds (m, 2))`` of the wheel speeds recorded while the drive
        moved (:meth:`record_wheels`), for :func:`fit_geometry`."""
        return (np.asarray(self._wheel_times, dtype=float),
                np.asarray(self._wheel_speeds, dtype=float).reshape(-1, 2))

    def record_wheels(self, t, speeds):
        """Record the wheel speeds ``[w_l, w_r]`` [rad/s] measured at ``t`` (joint_states),
        from the excitation on."""
        if self.phase in ('excite', 'brake'):
            self._wheel_times.append(float(t))
            self._wheel_speeds.append(tuple(float(w) for w in speeds))

    def step(self, t, measured):
        """Wheel torques for the odometry ``measured = [x, y, theta, v, omega]`` at ``t``."""
        t = float(t)
        x, y, theta, v, omega = (float(m) for m in measured)
        if self._start is None:
            self._start = (t, x, y)
            self._theta_last, self._theta_turns = theta, 0.0
        # Heading unwrapped (odometry gives it in (-pi, pi]).
        jump = theta - self._theta_last
        self._theta_turns -= 2.0 * math.pi * round(jump / (2.0 * math.pi))
        self._theta_last = theta
        heading = theta + self._theta_turns
        t0, x0, y0 = self._start
        c = self.config
        if self.phase == 'listen' and t - t0 >= c.listen:
            self.phase = 'excite'
            self._excite_start = self._last = t
            self._next_refit = t + REFIT_EVERY
            if len(self._velocities) > 10:
                self.noise = np.std(np.asarray(self._velocities), axis=0)
        self.farthest = max(self.farthest, math.hypot(x - x0, y - y0))
        if self.phase == 'excite':
            if t - t0 >= c.listen + c.duration:
                self.stop('end')
            elif math.hypot(x - x0, y - y0) > c.radius:
                self.stop('radius')
        if self.phase == 'excite':
            channels = self._excite(t, (x - x0, y - y0), heading, (v, omega))
        elif self.phase == 'brake':
            channels = self._brake(t, (v, omega))
        else:
            channels = (0.0, 0.0)
        left, right = split_wheel_torques(channels)
        bound = self.bound
        torques = (min(max(left, -bound), bound), min(max(right, -bound), bound))
        self._times.append(t)
        self._torques.append(torques)
        self._velocities.append((v, omega))
        self._phases.append(self.phase)
        return torques

    def _references(self, t, offset, heading):
        """The segment's kind and ``[v_ref, omega_ref]``: spinning (each way in turn) with
        the distance along the heading pulled back to 0, or shuttling straight through the
        start, turning back at ``SHUTTLE_TURN`` of the radius, the heading held to the
        segment's first, turned by up to ``LATERAL_TURN`` toward the line through the start.
        ``offset``: the robot's position less the start's."""
        c = self.config
        index = int((t - self._excite_start) // c.cycle)
        kind, sense = SEGMENTS[index % len(SEGMENTS)]
        if index != self._segment:
            self._segment, self._segment_start = index, t
            self._hold, self._sense = heading, sense
        bw = c.position_bandwidth
        # Into each segment's operating speed over SEGMENT_RAMP, not in a step.
        ramp = min(1.0, (t - self._segment_start) / SEGMENT_RAMP)
        v_0, omega_0 = (ramp * speed for speed in self.operating[kind])
        along = offset[0] * math.cos(heading) + offset[1] * math.sin(heading)
        if kind == 'spin':
            return kind, (-bw * along, self._sense * omega_0)
        if self._sense * along > SHUTTLE_TURN * c.radius:
            self._sense = -self._sense
        lateral = -offset[0] * math.sin(self._hold) + offset[1] * math.cos(self._hold)
        turn = min(max(-LATERAL_GAIN * lateral * self._sense, -LATERAL_TURN), LATERAL_TURN)
        return kind, (self._sense * v_0, -bw * (heading - self._hold - turn))

    def _excite(self, t, offset, heading, velocity):
        c = self.config
        if t >= self._next_refit:
            self._next_refit = t + REFIT_EVERY
            self._refit()
        elapsed, self._last = t - self._last, t
        kind, references = self._references(t, offset, heading)
        self._adapt(t, kind)
        tau = t - self._excite_start
        # The friction model's signs g at the reference's wheel speeds.
        v_ref, omega_ref = references
        left = _sign(v_ref + self.model.half_track * omega_ref)
        right = _sign(v_ref - self.model.half_track * omega_ref)
        signs = ((left + right) / 2.0, (left - right) / 2.0)
        channels = []
        for i, (limit, signal) in enumerate(zip((c.v_max, c.omega_max), self.signals)):
            b, viscous, coulomb = self.parameters[i]
            speed, reference = velocity[i], references[i]
            error = reference - speed
            # The integral in torque, rising at a share of the bound per second for an error
            # of the operating speed: it gets a robot the file's gains undersize moving.
            top = LOOP_SHARE * self.bound
            self._integral[i] = min(max(self._integral[i] + LOOP_INTEGRAL * self.bound
                                        * error / self.scales[i] * elapsed, -top), top)
            # Feedforward of the friction fitted so far, with a weak PI on its error.
            loop = (viscous * reference + coulomb * signs[i] + LOOP_GAIN * error) / b \
                + self._integral[i]
            if abs(speed) > limit:
                # Back to the reference over BRAKE_TIME instead of excitation and loop.
                channels.append(-(speed - reference) / (BRAKE_TIME * b))
                self._integral[i] = 0.0
            else:
                loop = min(max(loop, -LOOP_SHARE * self.bound), LOOP_SHARE * self.bound)
                channels.append(self.amplitude[kind][i] * float(signal(tau)) + loop)
        return tuple(channels)

    def _adapt(self, t, kind):
        """Grow each channel's amplitude of this kind of segment (doubling every
        ``doubling_time``) while the velocity's RMS over the last second of the segment is
        below its target, and lower it when the response overshoots by half."""
        c = self.config
        period = self._period()
        count = min(int(round(1.0 / period)), int((t - self._segment_start) / period))
        if count < int(round(RESPONSE_WINDOW / period)):
            return
        recent = np.asarray(self._velocities[-count:])
        factor = 2.0 ** (period / c.doubling_time)
        top = EXCITATION_SHARE * self.bound
        noise = (0.0, 0.0) if self.noise is None else self.noise
        amplitude = self.amplitude[kind]
        for i, (target, operating) in enumerate(zip(self.targets[kind],
                                                    self.operating[kind])):
            target = max(target, NOISE_FACTOR * noise[i])
            rms = float(np.std(recent[:, i]))
            if rms < target:
                amplitude[i] = min(amplitude[i] * factor, top)
            elif rms > 1.5 * target:
                amplitude[i] /= factor

    def _period(self):
        times = self._times
        return (times[-1] - times[0]) / (len(times) - 1) if len(times) > 1 else 0.01

    def _refit(self):
        times, torques, velocities = self.samples(('excite',))
        if len(times) < 100:
            return
        try:
            found = quick_fit(times, torques, velocities, self.model, self.config)
        except (IdentificationError, ValueError, np.linalg.LinAlgError):
            return
        self.parameters = tuple(
            (b, max(d, 0.0), max(c, 0.0)) if b > 0.0 else old
            for (b, d, c), old in zip(found, self.parameters))

    def _brake(self, t, velocity):
        """A velocity loop to rest (bandwidth 4 rad/s on the gains identified so far), then
        zero torques once at rest for ``REST_TIME`` or after ``BRAKE_TIMEOUT``."""
        if self._brake_start is None:
            self._brake_start = t
        noise = (0.0, 0.0) if self.noise is None else self.noise
        at_rest = all(abs(s) < max(limit, 3.0 * n)
                      for s, limit, n in zip(velocity, REST_SPEED, noise))
        if at_rest:
            self._rest_since = t if self._rest_since is None else self._rest_since
        else:
            self._rest_since = None
        if (self._rest_since is not None and t - self._rest_since >= REST_TIME) \
                or t - self._brake_start >= BRAKE_TIMEOUT:
            self.phase = 'done'
            return (0.0, 0.0)
        return tuple(-4.0 * s / g for s, g in zip(velocity, self.gains))


def _sign(value):
    return (value > 0.0) - (value < 0.0)


def tuned_parameters(identified: Identification, force, config: IdentifyConfig):
    """What the identification changes in a parameter file, as ``{section: {dotted name:
    value}}`` (sections as :func:`~.config.read_parameter_file` names them), for the force
    controller's config ``force``:

    - ``model.mass``, ``model.inertia`` (shared);
    - ``eso.initial_disturbance``: zero, the lumped disturbance of this robot at rest with
      the identified model (a file's other value belongs to a disturbance it simulates);
    - ``eso.torque_lag``: the identified drive lag, when it was fitted;
    - ``limits.acceleration`` and ``angular_acceleration``: what ``acceleration_margin`` of
      the torque limit gives each channel against the identified friction at
      ``limits.v_max`` / ``omega_max`` (:meth:`Identification.acceleration_limits`), or the
      file's own where it is lower (a limit chosen below what the drives give stays).
    """
    acceleration, angular = identified.acceleration_limits(
        force.torque_limit, (force.limits.v_max, force.limits.omega_max),
        config.acceleration_margin)
    if not acceleration > 0.0 or not angular > 0.0:
        raise IdentificationError(
            f'the torque limit {force.torque_limit:g} N m does not overcome the identified '
            f'friction at the velocity limits with a margin of {config.acceleration_margin:g}'
            f' (accelerations {acceleration:.3g} m/s^2, {angular:.3g} rad/s^2)')
    limits = force.limits
    controller = {'eso.initial_disturbance': [0.0, 0.0],
                  'limits.acceleration': round(min(acceleration, limits.acceleration), 3),
                  'limits.angular_acceleration': round(min(angular,
                                                           limits.angular_acceleration), 3)}
    if config.fit_lag:
        controller['eso.torque_lag'] = round(identified.torque_lag, 4)
    return {'shared': {'model.mass': round(identified.mass, 4),
                       'model.inertia': round(identified.inertia, 4)},
            'force_controller': controller}


def drive_headless(excitation, plant, sensor, period, joint_states=False):
    """Run ``excitation`` on a plant (:class:`~.plant.Plant` interface) through the odometry
    ``sensor`` (:class:`~.odometry.OdometrySensor`), one step per ``period``, until it is
    done; the plant starts where it was reset. With ``joint_states`` the wheel speeds are
    recorded too, as ``plant_sim`` publishes them: the MuJoCo plant's wheel joints', the ODE
    plant's from the odometry's twist (ideal encoders)."""
    excitation.reset()
    sensor.reset()
    t0 = plant.time
    wheels = getattr(plant, 'wheel_states', None)
    for j in range(int(math.ceil(excitation.total_time / period)) + 1):
        t = t0 + j * period
        measured = sensor.step(t - t0, plant.odometry())
        torques = excitation.step(t, measured)
        if joint_states:
            excitation.record_wheels(t, wheels()[1] if wheels is not None
                                     else plant.model.wheel_speeds(*measured[3:]))
        if excitation.done:
            break
        plant.step(torques, period)
    return excitation
