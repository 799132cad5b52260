"""Reference trajectories: analytic derivatives, paper ranges, joins and pose errors."""

import math

import numpy as np
import pytest

from wmr_dualloop.core.errors import ConfigError
from wmr_dualloop.core.trajectories import (
    CircleConfig, LemniscateConfig, LineConfig, make_trajectory, pose_error, Reference,
    RightAngle, RightAngleConfig, RoseConfig, TrajectoryConfig, wrap_angle)

NAMES = ('rose', 'circle', 'lemniscate', 'line', 'right_angle')
STEP = 1e-5   # central-difference step [s]; truncation ~1e-10, rounding ~1e-11
TOLERANCE = 1e-6


def sample_times(trajectory):
    """Times over 0..60 s, kept 10 steps away from the right-angle's curvature steps."""
    t = np.linspace(0.0, 60.0, 301) + 0.0123
    if isinstance(trajectory, RightAngle):
        t = t[np.all(np.abs(t[:, None] - np.array(trajectory.joins())) > 10 * STEP, axis=1)]
    return t


def central(f, t):
    return (f(t + STEP) - f(t - STEP)) / (2 * STEP)


@pytest.mark.parametrize('name', NAMES)
def test_analytic_derivatives_match_finite_differences(name):
    trajectory = make_trajectory(TrajectoryConfig(name=name))
    t = sample_times(trajectory)
    ref = trajectory.sample(t)
    np.testing.assert_allclose(central(lambda s: trajectory.sample(s).x, t),
                               ref.v * np.cos(ref.theta), atol=TOLERANCE)
    np.testing.assert_allclose(central(lambda s: trajectory.sample(s).y, t),
                               ref.v * np.sin(ref.theta), atol=TOLERANCE)
    heading_rate = wrap_angle(trajectory.sample(t + STEP).theta
                              - trajectory.sample(t - STEP).theta) / (2 * STEP)
    np.testing.assert_allclose(heading_rate, ref.omega, atol=TOLERANCE)
    np.testing.assert_allclose(central(lambda s: trajectory.sample(s).v, t), ref.v_dot,
                               atol=TOLERANCE)
    np.testing.assert_allclose(central(lambda s: trajectory.sample(s).omega, t), ref.omega_dot,
                               atol=TOLERANCE)
    assert np.all(ref.v > 0.0)
    assert np.all((ref.theta > -np.pi) & (ref.theta <= np.pi))


@pytest.mark.parametrize('name', NAMES)
def test_scalar_sample_matches_array_sample(name):
    trajectory = make_trajectory(TrajectoryConfig(name=name))
    scalar = trajectory.sample(7.3)
    assert all(isinstance(value, float) for value in scalar)
    np.testing.assert_allclose(np.array(trajectory.sample(np.array([7.3]))).ravel(),
                               np.array(scalar), rtol=0, atol=1e-12)


def test_rose_is_the_papers_curve_with_its_speed_and_turn_rate_ranges():
    rose = make_trajectory(TrajectoryConfig())
    t = np.linspace(0.0, 45.0, 9001)
    ref = rose.sample(t)
    k1, k2 = 3.0, math.pi / 45.0
    np.testing.assert_allclose(ref.x, k1 * np.cos(3 * k2 * t) * np.cos(k2 * t), atol=1e-12)
    np.testing.assert_allclose(ref.y, k1 * np.cos(3 * k2 * t) * np.sin(k2 * t), atol=1e-12)
    assert ref.v.min() == pytest.approx(0.2094, abs=1e-3)
    assert ref.v.max() == pytest.approx(0.6283, abs=1e-3)
    assert ref.omega.min() == pytest.approx(0.1396, abs=1e-3)
    assert ref.omega.max() == pytest.approx(0.6981, abs=1e-3)


def test_circle_and_line_closed_forms():
    circle = make_trajectory(TrajectoryConfig(
        name='circle', circle=CircleConfig(radius=2.0, speed=0.5, center=(1.0, -1.0))))
    start, quarter = circle.sample(0.0), circle.sample(2 * math.pi)   # quarter lap: π R / (2 v)
    assert (start.x, start.y, start.theta) == pytest.approx((3.0, -1.0, math.pi / 2))
    assert (quarter.x, quarter.y, quarter.theta) == pytest.approx((1.0, 1.0, math.pi))
    assert start.omega == pytest.approx(0.25)
    line = make_trajectory(TrajectoryConfig(
        name='line', line=LineConfig(start=(1.0, 2.0), heading=math.pi / 2, speed=2.0)))
    ref = line.sample(np.array([0.0, 3.0]))
    np.testing.assert_allclose(ref.y, [2.0, 8.0])
    np.testing.assert_allclose(ref.x, [1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(ref.omega, [0.0, 0.0])


def test_lemniscate_is_gerono_and_never_stops():
    config = LemniscateConfig(size=2.0, period=40.0, center=(0.5, 0.0))
    lemniscate = make_trajectory(TrajectoryConfig(name='lemniscate', lemniscate=config))
    t = np.linspace(0.0, 40.0, 4001)
    ref = lemniscate.sample(t)
    w = 2 * math.pi / 40.0
    np.testing.assert_allclose(ref.x, 0.5 + 2.0 * np.sin(w * t), atol=1e-12)
    np.testing.assert_allclose(ref.y, 2.0 * np.sin(w * t) * np.cos(w * t), atol=1e-12)
    assert ref.v.min() > 0.1 * ref.v.max()


def test_right_angle_geometry_and_heading_continuity_across_joins():
    config = RightAngleConfig(start=(1.0, 1.0), leg_length=4.0, corner_radius=2.0, speed=0.5)
    road = make_trajectory(TrajectoryConfig(name='right_angle', right_angle=config))
    first, second = road.joins()
    assert (first, second) == pytest.approx((8.0, 8.0 + 2 * math.pi))
    for join in (first, second):
        before, after = road.sample(join - 1e-9), road.sample(join + 1e-9)
        assert abs(wrap_angle(after.theta - before.theta)) < 1e-8
        assert math.hypot(after.x - before.x, after.y - before.y) < 1e-8
    end = road.sample(second)
    assert (end.x, end.y, end.theta) == pytest.approx((7.0, 3.0, math.pi / 2))
    assert road.sample(0.5 * (first + second)).omega == pytest.approx(0.25)
    later = road.sample(second + 20.0)   # keeps going straight after the second leg
    assert (later.x, later.y, later.omega) == pytest.approx((7.0, 13.0, 0.0))


def test_wrap_angle_range():
    np.testing.assert_allclose(wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, -0.5, 7.0])),
                               [np.pi, np.pi, np.pi, -0.5, 7.0 - 2 * np.pi])
    assert isinstance(wrap_angle(1.0), float)


def test_pose_error_is_reference_minus_pose_with_wrapped_heading():
    ref = Reference(x=1.0, y=2.0, theta=3.1, v=0.5, omega=0.0, v_dot=0.0, omega_dot=0.0)
    error = pose_error(ref, np.array([[0.5, 2.5, -3.1], [1.0, 2.0, 3.0]]))
    np.testing.assert_allclose(error, [[0.5, -0.5, 6.2 - 2 * np.pi], [0.0, 0.0, 0.1]],
                               atol=1e-12)
    assert pose_error(ref, [1.0, 2.0, 3.1]).shape == (3,)


@pytest.mark.parametrize('build, field', [
    (lambda: CircleConfig(radius=-1.0), 'radius'),
    (lambda: TrajectoryConfig(name='spiral'), 'name'),
    (lambda: LineConfig(speed=0.0), 'speed'),
    (lambda: LemniscateConfig(period=0.0), 'period'),
    (lambda: RoseConfig(petal_factor=0), 'petal_factor'),
    (lambda: RightAngleConfig(start=(0.0,)), 'start'),
])
def test_bad_configs_raise_config_error_naming_the_field(build, field):
    with pytest.raises(ConfigError, match=field):
        build()
