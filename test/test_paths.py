"""A user's own path: timed and untimed poses, the speed profile's bounds, continuity, the end
of a trajectory, refusals naming the pose, CSV files, placement and anchoring."""

import math

import numpy as np
import pytest

from wmr_dualloop.core.paths import Finite, PathError, path_from_poses, read_path_csv
from wmr_dualloop.core.reference_state import wrap_angle
from wmr_dualloop.core.trajectories import (FileConfig, PathConfig, TrajectoryConfig, anchored,
                                            make_trajectory)

CONFIG = PathConfig()
BOUNDS = (0.8, 1.0)


def figure_eight(rate=10.0, period=40.0, size=2.0):
    """Gerono's eight sampled at ``rate`` Hz over one ``period``: ``(times, points)``."""
    t = np.arange(0.0, period + 1e-9, 1.0 / rate)
    w = 2.0 * np.pi / period
    return t, np.column_stack([size * np.sin(w * t), size * np.sin(w * t) * np.cos(w * t)])


def test_a_timed_path_passes_its_poses_at_their_times_and_holds_before_and_after():
    times, points = figure_eight()
    path = path_from_poses(times + 2.0, points, CONFIG)
    ref = path.sample(times + 2.0)
    np.testing.assert_allclose(np.column_stack([ref.x, ref.y]), points, atol=1e-9)
    before = path.sample(np.array([0.0, 1.9]))
    np.testing.assert_allclose(before.x, 0.0, atol=1e-12)
    np.testing.assert_array_equal(before.v, 0.0)
    assert before.theta[0] == pytest.approx(math.pi / 4, abs=1e-3)   # the way it will go
    # It ends at speed: brought to rest along its last turn, then held.
    assert path.end_time > 42.0
    end = path.sample(np.array([path.end_time, path.end_time + 5.0]))
    np.testing.assert_allclose(end.v, 0.0, atol=1e-12)
    assert end.x[0] == end.x[1] and end.y[0] == end.y[1]
    braking = path.sample(np.linspace(42.0, path.end_time, 200))
    assert np.all(np.abs(braking.v_dot) <= 1.5 * CONFIG.acceleration + 1e-9)
    assert np.all(np.diff(braking.v) <= 1e-12)


def test_a_timed_path_has_continuous_velocities_and_rates():
    times, points = figure_eight(rate=2.0)
    path = path_from_poses(times, points, CONFIG)
    t = np.linspace(0.5, 39.5, 40000)
    ref = path.sample(t)
    dt = t[1] - t[0]
    for field in ('v', 'omega', 'v_dot', 'omega_dot'):
        jumps = np.abs(np.diff(getattr(ref, field)))
        assert jumps.max() < 100 * dt, field          # no step anywhere between the poses
    # The rates are the derivatives of the velocities.
    np.testing.assert_allclose(np.gradient(ref.v, dt)[1:-1], ref.v_dot[1:-1], atol=1e-4)
    np.testing.assert_allclose(np.gradient(ref.omega, dt)[1:-1], ref.omega_dot[1:-1],
                               atol=1e-4)


def test_an_untimed_path_is_time_parameterised_within_every_bound():
    _, points = figure_eight()
    speed, omega_max = 0.6, 0.5
    config = PathConfig(speed=speed, acceleration=0.4, angular_acceleration=0.8)
    path = path_from_poses(None, points[::4], config, (0.8, omega_max))
    t = np.linspace(-1.0, path.end_time + 1.0, 60001)
    ref = path.sample(t)
    assert ref.v.max() <= speed and ref.v.min() >= 0.0
    assert np.abs(ref.omega).max() <= omega_max
    assert np.abs(ref.v_dot).max() <= config.acceleration
    assert np.abs(ref.omega_dot).max() <= config.angular_acceleration
    assert ref.v.max() > 0.5 * speed                  # it does move at a useful speed
    # At rest at both ends, on the first and the last point.
    start, end = path.sample(0.0), path.sample(path.end_time)
    assert start.v == end.v == 0.0
    assert (start.x, start.y) == pytest.approx(tuple(points[0]), abs=1e-9)
    assert (end.x, end.y) == pytest.approx(tuple(points[::4][-1]), abs=1e-6)
    dt = t[1] - t[0]
    for field in ('v', 'omega', 'v_dot', 'omega_dot'):
        assert np.abs(np.diff(getattr(ref, field))).max() < 50 * dt, field   # continuous
    # The heading is the path's tangent, the turn rate its curvature times the speed.
    heading = np.arctan2(np.gradient(ref.y, dt), np.gradient(ref.x, dt))
    moving = ref.v > 0.05
    np.testing.assert_allclose(wrap_angle(heading - ref.theta)[moving], 0.0, atol=1e-3)


def test_the_cruise_speed_is_capped_at_the_outer_loops_v_max():
    points = np.array([[0.0, 0.0], [20.0, 0.0]])
    path = path_from_poses(None, points, PathConfig(speed=2.0), (0.8, 1.0))
    assert path.sample(np.linspace(0.0, path.end_time, 2000)).v.max() <= 0.8


@pytest.mark.parametrize('times, points, message', [
    (None, [[0.0, 0.0]], 'at least 2'),
    (None, [[0.0, 0.0], [1.0, np.nan], [2.0, 0.0]], 'pose 1: non-finite'),
    (None, [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 0.0]], 'pose 2: repeats pose 1'),
    (None, [[0.0, 0.0], [1.0, 0.0], [0.0, 0.05]], 'pose 1: the path turns back'),
    ([0.0, 1.0, 1.0], [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], 'pose 2: time 1 s does not follow'),
    ([0.0, 2.0, 1.0], [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], 'pose 2: time 1 s does not'),
    ([0.0, 0.0, 1.0], [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], 'pose 1: time 0 s'),
])
def test_a_path_the_robot_cannot_follow_is_refused_naming_the_pose(times, points, message):
    with pytest.raises(PathError, match=message):
        path_from_poses(times, points, CONFIG, BOUNDS)


def test_a_timed_path_that_stops_is_refused():
    # x = (t - 3)^3: always forward, but at rest at t = 3 s, where the heading is undefined.
    times = np.arange(7.0)
    points = np.column_stack([(times - 3.0) ** 3, np.zeros(7)])
    with pytest.raises(PathError, match='pose 3: the timed path comes to a stop'):
        path_from_poses(times, points, CONFIG, BOUNDS)


def test_csv_files_timed_and_untimed_with_or_without_header(tmp_path):
    timed = tmp_path / 'timed.csv'
    timed.write_text('t,x,y\n0,0,0\n1,0.5,0\n2,1.0,0.1\n')
    times, points = read_path_csv(str(timed))
    np.testing.assert_array_equal(times, [0.0, 1.0, 2.0])
    assert points.shape == (3, 2)
    untimed = tmp_path / 'untimed.csv'
    untimed.write_text('0,0\n1,0\n2,1\n')
    times, points = read_path_csv(str(untimed))
    assert times is None and points[2].tolist() == [2.0, 1.0]
    bad = tmp_path / 'bad.csv'
    bad.write_text('x,y\n0,0\n1,a\n')
    with pytest.raises(PathError, match='row 1'):
        read_path_csv(str(bad))
    with pytest.raises(PathError, match='cannot read'):
        read_path_csv(str(tmp_path / 'missing.csv'))


def test_a_file_trajectory_is_placed_like_a_built_in_curve(tmp_path):
    path = tmp_path / 'line.csv'
    path.write_text('x,y\n0,0\n1,0\n2,0\n3,0\n')
    config = TrajectoryConfig(name='file', origin=(1.0, 2.0, math.pi / 2),
                              file=FileConfig(path=str(path)))
    trajectory = make_trajectory(config, BOUNDS)
    end = trajectory.sample(trajectory.end_time)
    assert (end.x, end.y) == pytest.approx((1.0, 5.0), abs=1e-6)
    assert end.theta == pytest.approx(math.pi / 2, abs=1e-6)
    with pytest.raises(Exception, match='file.path'):
        TrajectoryConfig(name='file')


def test_anchoring_moves_the_curve_so_it_starts_at_the_robot():
    rose = make_trajectory(TrajectoryConfig())
    pose = (5.0, -3.0, 1.0)
    moved = anchored(rose, pose)
    start = moved.sample(0.0)
    assert (start.x, start.y, start.theta) == pytest.approx(pose, abs=1e-12)
    t = np.linspace(0.0, 40.0, 400)
    a, b = rose.sample(t), moved.sample(t)
    np.testing.assert_allclose(a.v, b.v)
    np.testing.assert_allclose(a.omega, b.omega)
    # Distances between samples are kept (a rigid motion).
    np.testing.assert_allclose(np.hypot(np.diff(a.x), np.diff(a.y)),
                               np.hypot(np.diff(b.x), np.diff(b.y)), atol=1e-12)


def test_a_built_in_curve_with_a_duration_ends_at_rest_within_the_bounds():
    config = TrajectoryConfig(name='circle', duration=10.0)
    circle = make_trajectory(config)
    assert isinstance(circle, Finite)
    ref = circle.sample(np.linspace(10.0, circle.end_time, 500))
    assert ref.v[0] == pytest.approx(0.5) and ref.v[-1] == pytest.approx(0.0, abs=1e-12)
    assert np.abs(ref.v_dot).max() <= 1.5 * config.path.acceleration + 1e-9
    assert np.abs(ref.omega_dot).max() <= 1.5 * config.path.angular_acceleration + 1e-9
    # Braking along its last turn: still on the circle of radius 2.
    np.testing.assert_allclose(np.hypot(ref.x, ref.y), 2.0, atol=1e-9)
    assert make_trajectory(TrajectoryConfig()).end_time is None
