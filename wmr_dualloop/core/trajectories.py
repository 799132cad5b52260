"""Reference trajectories with exact analytic derivatives.

Each built-in curve supplies only the position and its first three time derivatives;
:func:`~.reference_state.reference_from_derivatives` turns them into the reference pose and
velocities of the paper's reference robot and their rates, with no finite differences, so
v̇_r and ω̇_r (needed by the feed-forward of the inner loop) are exact. Every built-in curve
keeps v_r > 0, otherwise θ_r and ω_r are undefined.

Every trajectory is a function of **trajectory time** t = (clock time) − t_start, never of a
clock's absolute value: the lmpc node chooses t_start (the first odometry, or a ``~/start``
request), the headless runner starts at 0. ``trajectory.origin`` places a built-in curve in the
odometry frame (:class:`Placed`, an SE(2) transform: rotate by yaw, then translate);
``anchor: start_pose`` moves it so that its pose at t = 0 is the robot's (:func:`anchored`);
``duration`` > 0 ends it (:class:`~.paths.Finite`: brought to rest, then held). A user's own
path, from the ``trajectory`` topic or a CSV file, is built by :mod:`.paths`.
"""

import dataclasses
import math

import numpy as np

from .errors import ConfigError
from .paths import Finite, path_from_poses, read_path_csv
from .reference_state import Reference, reference_from_derivatives, wrap_angle
from .validation import spec, Validated


def _from_complex(z, dz, ddz, dddz):
    """:func:`reference_from_derivatives` for a position written as z = x + iy."""
    return reference_from_derivatives(
        np.real(z), np.imag(z), np.real(dz), np.imag(dz),
        np.real(ddz), np.imag(ddz), np.real(dddz), np.imag(dddz))


def _complex(point):
    return complex(point[0], point[1])


class Endless:
    """A built-in curve: defined for every t, it never ends (``end_time`` None)."""

    end_time = None


@dataclasses.dataclass(frozen=True)
class RoseConfig(Validated):
    """Three-petalled rose of the paper (κ1 = petal_length, κ2 = angular_rate)."""

    petal_length: float = spec('petal length κ1 [m]', 3.0, lo=0.0, lo_open=True)
    angular_rate: float = spec('polar angle rate κ2 [rad/s]', math.pi / 45.0,
                               lo=0.0, lo_open=True)
    petal_factor: int = spec('k in r = κ1 cos(k φ), the 3 of cos(3κ2 t)', 3, kind=int, lo=1)


class Rose(Endless):
    """x_r = κ1 cos(kκ2 t) cos(κ2 t), y_r = κ1 cos(kκ2 t) sin(κ2 t), k = 3 in the paper.

    The paper also states a constant ω_r = π/16; that is not this curve's angular velocity, so
    the exact ω_r = (ẋÿ − ẏẍ)/v_r² is used instead. With the paper's values it ranges over
    about 0.14..0.70 rad/s while v_r ranges over κ1κ2·[1, 3] ≈ 0.21..0.63 m/s; the curve starts
    at (κ1, 0) heading +y and closes after π/κ2 = 45 s.
    """

    def __init__(self, config: RoseConfig):
        self.config = config

    def sample(self, t):
        """Reference at time ``t`` [s] (float or array)."""
        c = self.config
        # cos(kφ) e^{iφ} = (e^{i(k+1)φ} + e^{-i(k-1)φ}) / 2: two rotating phasors, so every
        # derivative is a multiplication by the phasor's i·rate.
        rates = np.array([c.petal_factor + 1, -(c.petal_factor - 1)]) * c.angular_rate
        phasors = 0.5 * c.petal_length * np.exp(1j * np.multiply.outer(t, rates))
        z = [np.sum(phasors * (1j * rates) ** n, axis=-1) for n in range(4)]
        return _from_complex(*z)


@dataclasses.dataclass(frozen=True)
class CircleConfig(Validated):
    """Counter-clockwise circle starting at angle 0 (the point center + [radius, 0])."""

    radius: float = spec('circle radius [m]', 2.0, lo=0.0, lo_open=True)
    speed: float = spec('constant linear speed v_r [m/s]', 0.5, lo=0.0, lo_open=True)
    center: tuple = spec('circle center [x, y] [m]', (0.0, 0.0), length=2)


class Circle(Endless):
    """z_r = center + radius·exp(i (speed/radius) t); ω_r = speed/radius."""

    def __init__(self, config: CircleConfig):
        self.config = config

    def sample(self, t):
        """Reference at time ``t`` [s] (float or array)."""
        c = self.config
        rate = c.speed / c.radius
        z = c.radius * np.exp(1j * rate * np.asarray(t, dtype=float))
        return _from_complex(_complex(c.center) + z, 1j * rate * z, -rate ** 2 * z,
                             -1j * rate ** 3 * z)


@dataclasses.dataclass(frozen=True)
class LemniscateConfig(Validated):
    """Figure-eight of Gerono, one loop of the eight per half period."""

    size: float = spec('half width a of the eight [m]', 2.0, lo=0.0, lo_open=True)
    period: float = spec('time for the whole eight [s]', 40.0, lo=0.0, lo_open=True)
    center: tuple = spec('crossing point [x, y] [m]', (0.0, 0.0), length=2)


class Lemniscate(Endless):
    """x_r = cx + a sin(wt), y_r = cy + a sin(wt) cos(wt), w = 2π/period.

    ẋ = a w cos(wt) and ẏ = a w cos(2wt) never vanish together, so v_r > 0 throughout.
    """

    def __init__(self, config: LemniscateConfig):
        self.config = config

    def sample(self, t):
        """Reference at time ``t`` [s] (float or array)."""
        c = self.config
        a, w = c.size, 2.0 * np.pi / c.period
        phase = w * np.asarray(t, dtype=float)
        s1, c1, s2, c2 = np.sin(phase), np.cos(phase), np.sin(2 * phase), np.cos(2 * phase)
        return reference_from_derivatives(
            c.center[0] + a * s1, c.center[1] + 0.5 * a * s2,
            a * w * c1, a * w * c2,
            -a * w ** 2 * s1, -2.0 * a * w ** 2 * s2,
            -a * w ** 3 * c1, -4.0 * a * w ** 3 * c2)


@dataclasses.dataclass(frozen=True)
class LineConfig(Validated):
    """Straight line at constant speed."""

    start: tuple = spec('position at t = 0 [x, y] [m]', (0.0, 0.0), length=2)
    heading: float = spec('direction of travel θ_r [rad]', 0.0)
    speed: float = spec('constant linear speed v_r [m/s]', 0.5, lo=0.0, lo_open=True)


class Line(Endless):
    """z_r = start + speed·t·exp(i heading); ω_r = 0."""

    def __init__(self, config: LineConfig):
        self.config = config

    def sample(self, t):
        """Reference at time ``t`` [s] (float or array)."""
        c = self.config
        velocity = c.speed * np.exp(1j * c.heading)
        t = np.asarray(t, dtype=float)
        return _from_complex(_complex(c.start) + velocity * t, velocity, 0j, 0j)


@dataclasses.dataclass(frozen=True)
class RightAngleConfig(Validated):
    """Right-angled road (paper's Ref. 24): +x leg, 90° left arc, +y leg."""

    start: tuple = spec('position at t = 0 [x, y] [m]', (0.0, 0.0), length=2)
    leg_length: float = spec('length of each straight leg [m]', 5.0, lo=0.0, lo_open=True)
    corner_radius: float = spec('radius of the corner arc [m]', 1.0, lo=0.0, lo_open=True)
    speed: float = spec('constant linear speed v_r [m/s]', 0.5, lo=0.0, lo_open=True)


class RightAngle(Endless):
    """Straight along +x for leg_length, quarter circle to the left, then straight along +y.

    Travelled at constant speed; the path continues straight along +y after the second leg
    (and along the first leg's line for t < 0), so it is defined for every t. Position and
    heading are continuous; ω_r steps between 0 and speed/corner_radius at the two joins.
    """

    def __init__(self, config: RightAngleConfig):
        self.config = config

    def joins(self):
        """Times [s] at which the arc starts and ends."""
        c = self.config
        return (c.leg_length / c.speed,
                (c.leg_length + 0.5 * np.pi * c.corner_radius) / c.speed)

    def sample(self, t):
        """Reference at time ``t`` [s] (float or array)."""
        c = self.config
        v, radius = c.speed, c.corner_radius
        s = v * np.asarray(t, dtype=float)
        corner = _complex(c.start) + c.leg_length
        arc_end = c.leg_length + 0.5 * np.pi * radius
        on_first, on_arc = s < c.leg_length, (s >= c.leg_length) & (s < arc_end)
        # Arc: center corner + i·radius, angle from -π/2 to 0, so z - center = -i·radius·e^{iψ}.
        psi = (s - c.leg_length) / radius
        arm = -1j * radius * np.exp(1j * psi)
        rate = v / radius
        z = np.select([on_first, on_arc],
                      [corner + (s - c.leg_length), corner + 1j * radius + arm],
                      corner + radius + 1j * (radius + s - arc_end))
        dz = np.select([on_first, on_arc], [v + 0j, 1j * rate * arm], 1j * v)
        ddz = np.where(on_arc, -rate ** 2 * arm, 0j)
        dddz = np.where(on_arc, -1j * rate ** 3 * arm, 0j)
        return _from_complex(z, dz, ddz, dddz)


TRAJECTORIES = {'rose': Rose, 'circle': Circle, 'lemniscate': Lemniscate, 'line': Line,
                'right_angle': RightAngle}


@dataclasses.dataclass(frozen=True)
class PathConfig(Validated):
    """How a path is time-parameterised and brought to rest (:mod:`.paths`)."""

    speed: float = spec('cruise speed of an untimed path (capped at the outer loop\'s v_max) '
                        '[m/s]', 0.5, lo=0.0, lo_open=True, hi=100.0)
    acceleration: float = spec('tangential acceleration bound of an untimed path, and of '
                               'bringing a trajectory that ends at speed to rest [m/s^2]', 0.5,
                               lo=0.0, lo_open=True, hi=100.0)
    angular_acceleration: float = spec('angular acceleration bound, likewise [rad/s^2]', 1.0,
                                       lo=0.0, lo_open=True, hi=100.0)


@dataclasses.dataclass(frozen=True)
class FileConfig(Validated):
    """A path read from a CSV file (``trajectory.name: file``)."""

    path: str = spec('CSV file: rows t,x,y (timed, t in s of trajectory time) or x,y '
                     '(untimed); a header line is optional', '', kind=str, optional=True)


START_MODES = ('first_odometry', 'on_request')
ANCHORS = ('origin', 'start_pose')


@dataclasses.dataclass(frozen=True)
class TrajectoryConfig(Validated):
    """Which reference trajectory to follow, where it lies and when it starts; every shape
    keeps its own sub-config."""

    name: str = spec('reference trajectory: a built-in curve, a path on the trajectory topic '
                     '(nav_msgs/Path) or from a CSV file', 'rose', kind=str,
                     choices=tuple(TRAJECTORIES) + ('topic', 'file'))
    start: str = spec('when trajectory time 0 is: the stamp of the first odometry, or a '
                      '~/start request (std_srvs/Trigger) of the lmpc node', 'first_odometry',
                      choices=START_MODES)
    origin: tuple = spec('pose [x, y, yaw] of a built-in curve or file path in the odometry '
                         'frame [m, m, rad]', (0.0, 0.0, 0.0), length=3, lo=-1e6, hi=1e6)
    anchor: str = spec('origin: as placed by origin; start_pose: moved so that its pose at '
                       'trajectory time 0 is the robot\'s at the start', 'origin',
                       choices=ANCHORS)
    duration: float = spec('trajectory time after which a built-in curve is brought to rest '
                           '[s]; 0: never', 0.0, lo=0.0, hi=1e6)
    path: PathConfig = dataclasses.field(default_factory=PathConfig)
    file: FileConfig = dataclasses.field(default_factory=FileConfig)
    rose: RoseConfig = dataclasses.field(default_factory=RoseConfig)
    circle: CircleConfig = dataclasses.field(default_factory=CircleConfig)
    lemniscate: LemniscateConfig = dataclasses.field(default_factory=LemniscateConfig)
    line: LineConfig = dataclasses.field(default_factory=LineConfig)
    right_angle: RightAngleConfig = dataclasses.field(default_factory=RightAngleConfig)

    def __post_init__(self):
        super().__post_init__()
        if self.name == 'file' and not self.file.path:
            raise ConfigError('file.path=\'\': required with name: file')


def make_trajectory(config: TrajectoryConfig, velocity_bounds=None):
    """Return the trajectory selected by ``config.name``, placed at ``config.origin`` and
    ended after ``config.duration`` (0: never), or None for ``topic`` (a path arrives later).

    ``velocity_bounds`` ``(v_max, omega_max)`` time-parameterise an untimed file path (the
    outer loop's bounds; default: no bound beyond ``path.speed``).
    """
    if config.name == 'topic':
        return None
    if config.name == 'file':
        times, points = read_path_csv(config.file.path)
        trajectory = path_from_poses(times, points, config.path, velocity_bounds)
    else:
        trajectory = TRAJECTORIES[config.name](getattr(config, config.name))
        if config.duration > 0:
            trajectory = Finite(trajectory, config.duration, config.path)
    return place(trajectory, config.origin)


def place(trajectory, origin):
    """``trajectory`` moved by ``origin = (x, y, yaw)`` (itself for the identity, so the
    paper's scenario is computed exactly as before)."""
    return trajectory if tuple(origin) == (0.0, 0.0, 0.0) else Placed(trajectory, origin)


def anchored(trajectory, pose):
    """``trajectory`` moved and rotated so that its pose at t = 0 is ``pose = [x, y, yaw]``."""
    start = trajectory.sample(0.0)
    yaw = float(pose[2]) - start.theta
    c, s = math.cos(yaw), math.sin(yaw)
    return Placed(trajectory, (float(pose[0]) - (c * start.x - s * start.y),
                               float(pose[1]) - (s * start.x + c * start.y), yaw))


class Placed:
    """A trajectory in another frame: ``p' = R(yaw) p + (x, y)``, ``theta' = theta + yaw``;
    velocities and their rates are frame-independent (body quantities)."""

    def __init__(self, trajectory, origin):
        self.inner = trajectory
        self.origin = tuple(float(o) for o in origin)
        self._cos, self._sin = math.cos(self.origin[2]), math.sin(self.origin[2])
        self.end_time = trajectory.end_time

    def sample(self, t):
        """Reference at trajectory time ``t`` [s] (float or array)."""
        ref = self.inner.sample(t)
        x0, y0, yaw = self.origin
        c, s = self._cos, self._sin
        theta = wrap_angle(ref.theta + yaw)
        return ref._replace(x=x0 + c * ref.x - s * ref.y, y=y0 + s * ref.x + c * ref.y,
                            theta=theta)


def pose_error(reference, pose):
    """Pose error q_r − q = [x_r − x, y_r − y, wrap(θ_r − θ)], shape (..., 3).

    ``reference`` is a :class:`Reference` or a (..., 3) array ``[x_r, y_r, θ_r]``; ``pose`` is
    (..., 3).
    """
    if isinstance(reference, Reference):
        reference = np.stack(np.broadcast_arrays(reference.x, reference.y, reference.theta),
                             axis=-1)
    difference = np.asarray(reference, dtype=float) - np.asarray(pose, dtype=float)
    difference[..., 2] = wrap_angle(difference[..., 2])
    return difference
