r"""A user's own path as a reference trajectory: timed or untimed poses, splined.

A path is a list of positions ``(x_i, y_i)`` in the odometry frame, with or without times
(``nav_msgs/Path`` on the ``trajectory`` topic: the pose stamps; a CSV file: a ``t`` column).

**Timed** (times strictly increasing): pose i is due at trajectory time ``t_i``. x(t) and y(t)
are interpolated by a quintic spline (scipy ``make_interp_spline``, C^4, so v_r, omega_r and
their rates, which need the third derivative, are continuous; lower order for fewer than six
poses; a derivative beyond the spline's order is zero: two poses are a straight line at
constant speed), and :func:`~.reference_state.reference_from_derivatives` gives the reference.
Before ``t_0`` the reference holds the first pose at rest; after the last pose it is brought
to rest along its last turn (:class:`Finite`, which also ends a built-in curve given a
``duration``), then holds.

**Untimed** (no times): the package time-parameterises the geometry:

1. a quintic spline through the points over their chord length, resampled by arc length s
   into splines X(s), Y(s): heading ``theta(s) = atan2(Y', X')``, curvature ``k(s)`` and its
   derivative ``k'(s)``;
2. a speed profile ``v(s)`` starting and ending at rest, under the cruise speed
   (``path.speed``, at most the outer loop's ``v_max``), ``|omega| = |k| v <= omega_max``, the
   tangential acceleration ``|a| <= path.acceleration`` and the angular acceleration
   ``|omega'| = |k' v^2 + k a| <= path.angular_acceleration``: the curvature-limited speed
   ``min(speed, omega_max / |k|, sqrt(alpha / |k'|))``, then a forward pass (accelerate as
   much as allowed) and a backward pass (decelerate likewise), the classic numerical
   integration of time-optimal path parameterisation;
3. the acceleration of that profile (bang-bang, so discontinuous) is averaged over a 0.2 s
   window, which keeps it within its bound, keeps the speed non-negative and the travelled
   distance, and makes the acceleration continuous (so v_r' and omega_r' are); every bound is
   planned with a margin and checked on the result, the margin growing until they hold;
4. the reference at trajectory time t: s(t) from that profile, ``v_r = s'``, ``v_r' = s''``,
   ``omega_r = k(s) s'``, ``omega_r' = k'(s) s'^2 + k(s) s''``, the pose from X, Y, theta.

A path the robot cannot follow is refused with :class:`PathError`, whose one-line message
names the pose and why: fewer than 2 poses, a non-finite value, times not strictly increasing
(duplicate stamps included), a timed path whose last pose is due at or before its start (pose
stamps are absolute times of the node clock, not times from the header's: stamps 2 ... 12 s
on a clock at 20 s are all past), a repeated position, or a cusp (the path turning back by
more than :data:`CUSP_ANGLE` between consecutive poses, or a timed path's speed falling to
zero between them: reversing is not supported). Paths are in the odometry frame; a file path
may be placed and anchored like a built-in curve (:func:`~.trajectories.make_trajectory`).
"""

import csv
import math

import numpy as np
from scipy.interpolate import make_interp_spline

from .errors import ConfigError
from .reference_state import Reference, reference_from_derivatives, wrap_angle

CUSP_ANGLE = math.radians(120.0)   # turn between consecutive chords treated as a reversal
SMOOTHING = 0.2                     # s: averaging window of the profile's acceleration
PROFILE_STEP = 0.005                # s: time grid of the smoothed profile
_MARGINS = (0.95, 0.9, 0.85, 0.8, 0.7, 0.6, 0.5)


class PathError(ConfigError):
    """A path the robot cannot follow; the message names the pose index and why."""


def path_from_poses(times, points, config, velocity_bounds=None):
    """The trajectory of a path: ``points`` (n, 2); ``times`` (n,) of trajectory time, or
    None / all zero for an untimed path. ``config`` is a
    :class:`~.trajectories.PathConfig`; ``velocity_bounds`` ``(v_max, omega_max)``."""
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < 2:
        raise PathError(f'path: {len(points)} pose(s), at least 2 needed')
    bad = np.nonzero(~np.isfinite(points).all(axis=1))[0]
    if bad.size:
        raise PathError(f'path pose {bad[0]}: non-finite position {points[bad[0]].tolist()}')
    steps = np.hypot(*np.diff(points, axis=0).T)
    repeated = np.nonzero(steps < 1e-9)[0]
    if repeated.size:
        raise PathError(f'path pose {repeated[0] + 1}: repeats pose {repeated[0]}')
    _check_turns(points)
    if times is not None and np.any(np.asarray(times, dtype=float) != 0.0):
        times = np.asarray(times, dtype=float)
        if not np.all(np.isfinite(times)):
            index = int(np.nonzero(~np.isfinite(times))[0][0])
            raise PathError(f'path pose {index}: non-finite time')
        backwards = np.nonzero(np.diff(times) <= 0.0)[0]
        if backwards.size:
            i = backwards[0] + 1
            raise PathError(f'path pose {i}: time {times[i]:.9g} s does not follow '
                            f'{times[i - 1]:.9g} s (a timed path needs strictly increasing '
                            'stamps; an untimed one all zero)')
        if times[-1] <= 0.0:
            raise PathError(f'path pose {len(times) - 1}: due {-times[-1]:.9g} s before the '
                            'path starts, as are all the others (a pose stamp is a time of the '
                            'node clock, not one from the start)')
        return Finite(TimedPath(times, points), float(times[-1]), config)
    return UntimedPath(points, config, velocity_bounds)


def path_from_stamps(stamps_ns, start_ns, points, config, velocity_bounds=None):
    """The trajectory of a path whose poses are stamped ``stamps_ns`` (n,) (integer ns of the
    node clock; all zero or None: untimed), started at the node time ``start_ns``: a timed
    pose is due at trajectory time ``(stamp - start) / 1e9``. :class:`PathError` as
    :func:`path_from_poses`."""
    if stamps_ns is None or not np.any(stamps_ns):
        return path_from_poses(None, points, config, velocity_bounds)
    times = (np.asarray(stamps_ns, dtype=np.int64) - int(start_ns)) / 1e9
    return path_from_poses(times, points, config, velocity_bounds)


def _check_turns(points):
    chords = np.diff(points, axis=0)
    if len(chords) < 2:
        return
    heading = np.arctan2(chords[:, 1], chords[:, 0])
    turns = np.abs(wrap_angle(np.diff(heading)))
    cusps = np.nonzero(turns > CUSP_ANGLE)[0]
    if cusps.size:
        i = cusps[0] + 1
        raise PathError(f'path pose {i}: the path turns back by {math.degrees(turns[i - 1]):.0f}'
                        f' deg (a cusp needs reversing, which is not supported)')


class Finite:
    """A trajectory that ends at ``end`` [s] and is brought to rest along its last turn.

    From the state at ``end`` (speed v_e, turn rate omega_e) both are scaled down together by
    ``1 - S(u)``, ``u = (t - end) / T_b``, S the smoothstep ``3u^2 - 2u^3``, so the reference
    keeps the curvature it had (an arc, a straight line when omega_e = 0, a turn on the spot
    when v_e = 0) and its rates stay within the path's bounds: T_b = 1.5 max(v_e / a,
    |omega_e| / alpha) with a, alpha = ``path.acceleration``, ``path.angular_acceleration``
    (the smoothstep's peak rate is 1.5 times its mean). Travelled: ``D(u) = T_b (u - u^3 +
    u^4/2)`` times the speed, turned likewise. After ``end_time = end + T_b`` the reference holds
    its final pose at rest.
    """

    def __init__(self, trajectory, end, path_config):
        self.inner = trajectory
        self.end = float(end)
        last = trajectory.sample(self.end)
        self._last = last
        self.braking = 1.5 * max(abs(last.v) / path_config.acceleration,
                                 abs(last.omega) / path_config.angular_acceleration)
        self.end_time = self.end + self.braking

    def sample(self, t):
        """Reference at trajectory time ``t`` [s] (float or array)."""
        scalar = np.ndim(t) == 0
        t = np.atleast_1d(np.asarray(t, dtype=float))
        inside = t <= self.end
        ref = self.inner.sample(np.where(inside, t, self.end))
        if not inside.all():
            ref = Reference(*(np.where(inside, field, value) for field, value in
                              zip(ref, self._braking(t))))
        return Reference(*(float(f[0]) for f in ref)) if scalar else ref

    def _braking(self, t):
        last, duration = self._last, self.braking
        u = np.clip((t - self.end) / duration, 0.0, 1.0) if duration > 0 else np.ones_like(t)
        share = 1.0 - u * u * (3.0 - 2.0 * u)
        rate = -6.0 * u * (1.0 - u) / duration if duration > 0 else np.zeros_like(t)
        travelled = duration * (u - u ** 3 + 0.5 * u ** 4)
        heading = last.theta + last.omega * travelled
        distance = last.v * travelled
        if abs(last.omega) > 1e-9 and abs(last.v) > 1e-12:
            radius = last.v / last.omega
            x = last.x + radius * (np.sin(heading) - math.sin(last.theta))
            y = last.y - radius * (np.cos(heading) - math.cos(last.theta))
        else:
            x = last.x + distance * math.cos(last.theta)
            y = last.y + distance * math.sin(last.theta)
        return (x, y, wrap_angle(heading), last.v * share, last.omega * share, last.v * rate,
                last.omega * rate)


def _spline_order(count):
    return min(5, count - 1)


def _derivatives(spline):
    """The first three derivatives of ``spline``; those beyond its order are zero."""
    def zero(t):
        return np.zeros((np.size(t), 2))
    return [spline.derivative(n) if n <= spline.k else zero for n in (1, 2, 3)]


class TimedPath:
    """Positions due at given trajectory times, splined; at rest before the first."""

    end_time = None   # ended by the Finite wrapper of path_from_poses

    def __init__(self, times, points):
        self.times = np.asarray(times, dtype=float)
        self.spline = make_interp_spline(self.times, points, k=_spline_order(len(times)))
        self._derivatives = _derivatives(self.spline)
        dense = np.linspace(self.times[0], self.times[-1], 20 * len(self.times))
        speed = np.hypot(*self._derivatives[0](dense).T)
        stopped = np.nonzero(speed < 1e-3 * max(speed.max(), 1e-9))[0]
        if stopped.size:
            index = int(np.searchsorted(self.times, dense[stopped[0]]))
            raise PathError(f'path pose {min(index, len(self.times) - 1)}: the timed path '
                            'comes to a stop or reverses there (heading undefined)')

    def sample(self, t):
        """Reference at trajectory time ``t`` [s] (float or array)."""
        scalar = np.ndim(t) == 0
        t = np.atleast_1d(np.asarray(t, dtype=float))
        early = t < self.times[0]
        at = np.maximum(t, self.times[0])
        position = self.spline(at)
        d1, d2, d3 = (d(at) for d in self._derivatives)
        ref = reference_from_derivatives(position[:, 0], position[:, 1], d1[:, 0], d1[:, 1],
                                         d2[:, 0], d2[:, 1], d3[:, 0], d3[:, 1])
        if early.any():
            rest = np.where(early, 0.0, 1.0)
            ref = ref._replace(v=ref.v * rest, omega=ref.omega * rest, v_dot=ref.v_dot * rest,
                               omega_dot=ref.omega_dot * rest)
        return Reference(*(float(f[0]) for f in ref)) if scalar else ref


class UntimedPath:
    """Positions only: time-parameterised within the bounds (module docstring)."""

    def __init__(self, points, config, velocity_bounds=None):
        v_max, omega_max = velocity_bounds if velocity_bounds is not None else (math.inf,) * 2
        self.limits = (min(config.speed, v_max), omega_max, config.acceleration,
                       config.angular_acceleration)
        self._geometry(points)
        for margin in _MARGINS:
            self._profile(margin)
            if self.violation() <= 1.0:
                break
        else:
            raise PathError(f'path: no speed profile within the bounds (worst at '
                            f'{self.violation():.2f} times a bound)')
        self.end_time = float(self._t[-1])

    def _geometry(self, points):
        chord = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
        rough = make_interp_spline(chord, points, k=_spline_order(len(points)))
        u = np.linspace(0.0, chord[-1], max(200, 40 * len(points)))
        ds = np.hypot(*rough.derivative(1)(u).T)
        arc = np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(u))])
        self.length = float(arc[-1])
        count = int(min(20000, max(200, math.ceil(self.length / 0.005)))) + 1
        self._s = np.linspace(0.0, self.length, count)
        resampled = rough(np.interp(self._s, arc, u))
        self.spline = make_interp_spline(self._s, resampled, k=5 if count > 5 else count - 1)
        self._d = _derivatives(self.spline)
        self._curvature = self.curvature(self._s)

    def curvature(self, s):
        """``(theta, k, k')`` at arc lengths ``s`` [m] (arrays)."""
        d1, d2, d3 = (d(s) for d in self._d)
        x1, y1, x2, y2, x3, y3 = d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1], d3[:, 0], d3[:, 1]
        norm_sq = x1 * x1 + y1 * y1
        norm = np.sqrt(norm_sq)
        cross = x1 * y2 - y1 * x2
        kappa = cross / norm ** 3
        # d/ds of cross / |p'|^3, divided by |p'| since the spline's parameter is s only
        # approximately the arc length.
        d_kappa = ((x1 * y3 - y1 * x3) * norm_sq - 3.0 * cross * (x1 * x2 + y1 * y2)) \
            / norm ** 6
        return np.arctan2(y1, x1), kappa, d_kappa

    def _profile(self, margin):
        speed, omega_max, accel, alpha = (b * margin for b in self.limits)
        _, kappa, d_kappa = self._curvature
        ds = self._s[1] - self._s[0]
        with np.errstate(divide='ignore'):
            limit = np.minimum.reduce([np.full_like(kappa, speed), omega_max / np.abs(kappa),
                                       np.sqrt(alpha / np.abs(d_kappa))])
        limit[0] = limit[-1] = 0.0
        v = limit.copy()
        for i in range(len(v) - 1):
            _, high = _accel_interval(v[i], kappa[i], d_kappa[i], accel, alpha)
            v[i + 1] = min(v[i + 1], math.sqrt(max(v[i] * v[i] + 2.0 * high * ds, 0.0)))
        for i in range(len(v) - 1, 0, -1):
            low, _ = _accel_interval(v[i], kappa[i], d_kappa[i], accel, alpha)
            v[i - 1] = min(v[i - 1], math.sqrt(max(v[i] * v[i] - 2.0 * low * ds, 0.0)))
        # Time along the profile (constant acceleration per arc step), then the speed on a
        # uniform time grid and its mean acceleration per time step, averaged over SMOOTHING.
        steps = 2.0 * ds / np.maximum(v[1:] + v[:-1], 1e-12)
        times = np.concatenate([[0.0], np.cumsum(steps)])
        grid = np.arange(0.0, times[-1] + PROFILE_STEP, PROFILE_STEP)
        speed_grid = np.interp(grid, times, v)   # v is linear in t within each arc step
        speed_grid[-1] = 0.0
        mean_accel = np.diff(speed_grid) / PROFILE_STEP
        width = max(1, int(round(SMOOTHING / PROFILE_STEP)))
        smoothed = np.convolve(mean_accel, np.full(width, 1.0 / width))
        accel_nodes = np.concatenate([[0.0], 0.5 * (smoothed[1:] + smoothed[:-1]), [0.0]])
        # Integrate the piecewise-linear acceleration exactly; scale to the path's length.
        dt = PROFILE_STEP
        v_nodes = np.concatenate([[0.0], np.cumsum(0.5 * (accel_nodes[1:] + accel_nodes[:-1])
                                                   * dt)])
        s_steps = v_nodes[:-1] * dt + (2.0 * accel_nodes[:-1] + accel_nodes[1:]) * dt * dt / 6.0
        s_nodes = np.concatenate([[0.0], np.cumsum(s_steps)])
        scale = self.length / s_nodes[-1]
        self._t = dt * np.arange(len(s_nodes))
        self._s_nodes, self._v_nodes, self._a_nodes = (s_nodes * scale, v_nodes * scale,
                                                       accel_nodes * scale)

    def _state(self, t):
        """``(s, v, a)`` of the profile at trajectory times ``t`` (array)."""
        t = np.clip(t, 0.0, self._t[-1])
        k = np.minimum((t / PROFILE_STEP).astype(int), len(self._t) - 2)
        delta = t - self._t[k]
        a0, a1 = self._a_nodes[k], self._a_nodes[k + 1]
        jerk = (a1 - a0) / PROFILE_STEP
        v0 = self._v_nodes[k]
        s = self._s_nodes[k] + v0 * delta + a0 * delta ** 2 / 2 + jerk * delta ** 3 / 6
        v = np.maximum(v0 + a0 * delta + jerk * delta ** 2 / 2, 0.0)
        return np.clip(s, 0.0, self.length), v, a0 + jerk * delta

    def sample(self, t):
        """Reference at trajectory time ``t`` [s] (float or array)."""
        scalar = np.ndim(t) == 0
        s, v, a = self._state(np.atleast_1d(np.asarray(t, dtype=float)))
        position = self.spline(s)
        theta, kappa, d_kappa = self.curvature(s)
        ref = Reference(position[:, 0], position[:, 1], theta, v, kappa * v, a,
                        d_kappa * v * v + kappa * a)
        return Reference(*(float(f[0]) for f in ref)) if scalar else ref

    def violation(self):
        """The largest ratio of a profile quantity to its bound, on the profile's grid."""
        speed, omega_max, accel, alpha = self.limits
        t = np.concatenate([self._t, self._t[:-1] + 0.5 * PROFILE_STEP])
        ref = self.sample(t)
        return float(max(np.max(ref.v) / speed, np.max(np.abs(ref.omega)) / omega_max,
                         np.max(np.abs(ref.v_dot)) / accel,
                         np.max(np.abs(ref.omega_dot)) / alpha))


def _accel_interval(v, kappa, d_kappa, accel, alpha):
    """The tangential accelerations a allowed at speed v: ``|a| <= accel`` and
    ``|d_kappa v^2 + kappa a| <= alpha``."""
    low, high = -accel, accel
    if abs(kappa) > 1e-12:
        bound_a = (-alpha - d_kappa * v * v) / kappa
        bound_b = (alpha - d_kappa * v * v) / kappa
        low, high = max(low, min(bound_a, bound_b)), min(high, max(bound_a, bound_b))
    if low > high:   # the speed is above what the angular bound admits: decelerate
        low = high = min(low, high)
    return low, high


def read_path_csv(path):
    """``(times or None, points (n, 2))`` from a CSV file of rows ``t,x,y`` or ``x,y``; a
    first line that is not numbers is a header. One-line :class:`PathError` otherwise."""
    try:
        with open(path, encoding='utf-8', newline='') as stream:
            rows = [row for row in csv.reader(stream) if row and any(c.strip() for c in row)]
    except OSError as exc:
        raise PathError(f'trajectory file {path}: cannot read it ({exc.strerror})') from None
    if rows and not _numeric(rows[0]):
        rows = rows[1:]
    if not rows:
        raise PathError(f'trajectory file {path}: no rows')
    width = len(rows[0])
    if width not in (2, 3):
        raise PathError(f'trajectory file {path}: {width} columns, expected t,x,y or x,y')
    values = []
    for number, row in enumerate(rows):
        if len(row) != width or not _numeric(row):
            raise PathError(f'trajectory file {path}: row {number} ({",".join(row)}) is not '
                            f'{width} numbers')
        values.append([float(c) for c in row])
    table = np.array(values)
    return (table[:, 0], table[:, 1:]) if width == 3 else (None, table)


def _numeric(row):
    try:
        [float(c) for c in row]
    except ValueError:
        return False
    return True
