"""What a hostile or odd input does to the core, without ROS: stamps far from the clock, a gap
the observer must not integrate sub-step by sub-step, an inner-loop outage, the paths a topic
or a file can carry, a QP backend's warning."""

import math
import time
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from wmr_dualloop.core.eso import EsoConfig, ExtendedStateObserver
from wmr_dualloop.core.force_controller import ForceConfig, ForceController
from wmr_dualloop.core.motion_controller import INNER_SILENT, STALE
from wmr_dualloop.core.paths import PathError, path_from_stamps
from wmr_dualloop.core.plant import ModelConfig
from wmr_dualloop.core.qp import QpSolver, report_warnings_to
from wmr_dualloop.core.stamps import AHEAD, BACKWARDS, BEHIND, REPEAT, StampGate, StampLimits
from wmr_dualloop.core.trajectories import PathConfig
from wmr_dualloop.core.watchdog import Watchdog

S = 1_000_000_000   # ns per s
NOW = 1_800_000_000 * S


def test_a_stamp_far_ahead_is_refused_and_never_becomes_the_last_one():
    gate = StampGate(StampLimits())
    assert gate.judge(NOW, NOW) is None
    assert gate.judge(2_000_000_000 * S, NOW + S // 100) == AHEAD     # 15 years ahead
    assert gate.judge(NOW + 20 * S, NOW + S // 50) == AHEAD           # 20 s ahead
    # The real stamps after them go on being accepted: none is "backwards".
    for k in range(1, 100):
        assert gate.judge(NOW + k * S // 100, NOW + k * S // 100 + S // 1000) is None
    assert gate.last_ns == NOW + 99 * S // 100


def test_stamps_behind_backwards_and_repeated():
    gate = StampGate(StampLimits(ahead=1.0, behind=0.5))
    assert gate.judge(NOW - 2 * S, NOW) == BEHIND
    assert gate.judge(NOW, NOW) is None
    assert gate.judge(NOW, NOW + 1) == REPEAT
    assert gate.judge(NOW - S // 10, NOW) == BACKWARDS
    assert gate.judge(NOW + S // 2, NOW) is None                      # within 1 s ahead
    # Lockstep: the sender waits, so an old stamp is not refused for its age.
    lockstep = StampGate(StampLimits(), lockstep=True)
    assert lockstep.judge(NOW - 60 * S, NOW) is None
    # A clock that jumped back (a simulator restarted on /clock) does not block the stamps.
    restarted = StampGate(StampLimits())
    assert restarted.judge(50 * S, 50 * S) is None
    assert restarted.judge(0, 0) is None
    assert "ahead" in StampGate.describe(AHEAD, NOW + 20 * S, NOW)


def test_the_observer_integrates_a_long_gap_in_bounded_work():
    config = EsoConfig()
    observer = ExtendedStateObserver(config, ModelConfig().input_gains)
    observer.reset([0.2, 0.0])
    observer.step([0.2, 0.0], [1.0, 0.0], 0.01)
    start = time.perf_counter()
    estimate = observer.step([0.3, 0.1], [1.0, 0.0], 2e9 - 1.0)     # 15 years in one step
    elapsed = time.perf_counter() - start
    assert observer.truncated == 1
    assert np.all(np.isfinite(estimate))
    print(f'a 2e9 s gap: {elapsed * 1e3:.2f} ms, {config.max_substeps} sub-steps')
    # It is the same as integrating the gap's last max_substeps sub-steps from there.
    again = ExtendedStateObserver(config, ModelConfig().input_gains)
    again.reset([0.2, 0.0])
    again.step([0.2, 0.0], [1.0, 0.0], 0.01)
    kept = config.max_substeps * config.substep
    share = kept / (2e9 - 1.0)
    again._previous = [0.3 + (0.2 - 0.3) * share, 0.1 + (0.0 - 0.1) * share]
    np.testing.assert_allclose(estimate, again.step([0.3, 0.1], [1.0, 0.0], kept), rtol=1e-12)
    # A gap within the cap is integrated whole, as before.
    observer.step([0.3, 0.1], [1.0, 0.0], 0.5)
    assert observer.truncated == 1


def test_the_force_controller_steps_through_a_stamp_15_years_ahead_at_once():
    controller = ForceController(ForceConfig(), ModelConfig(), 0.1, 0.01)
    controller.offer(0.0, [(0.3, 0.0)])
    for k in range(5):
        controller.step(0.01 * k, (0.0, 0.0))
    start = time.perf_counter()
    out = controller.step(2e9, (0.0, 0.0))
    assert time.perf_counter() - start < 5.0    # a bound on hours, not a timing test
    assert np.all(np.isfinite(out.torques)) and controller.observer.truncated == 1


def transitions(changes):
    return [(c.started, c.fault) for c in changes]


def test_an_inner_loop_outage_is_one_state_until_its_estimate_comes_back():
    dog = Watchdog(odometry_timeout=0.5, inner_timeout=0.5)
    log = []
    t = 0
    for step in range(2000):                    # 20 s of odometry at 100 Hz
        t = step * S // 100
        log += transitions(dog.odometry(t))
        if step < 100:                          # the inner loop answers for 1 s, then dies
            log += transitions(dog.estimate(t + S // 1000))
        if step % 20 == 0:                      # an outer step every 0.2 s
            log += transitions(dog.check(t))
    assert log == [(True, INNER_SILENT)]
    assert dog.fault == INNER_SILENT
    # Odometry alone never ends it; the estimate does, once.
    log += transitions(dog.odometry(t + S))
    log += transitions(dog.estimate(t + S))
    log += transitions(dog.check(t + S))
    assert log == [(True, INNER_SILENT), (False, INNER_SILENT)] and dog.fault is None


def test_a_stale_spell_ends_at_the_next_odometry_and_gives_the_inner_loop_time_to_answer():
    dog = Watchdog(odometry_timeout=0.5, inner_timeout=0.5)
    dog.odometry(0)
    dog.estimate(S // 100)
    assert transitions(dog.check(S)) == [(True, STALE)]
    assert transitions(dog.check(2 * S)) == []                  # one state, not a repeat
    assert transitions(dog.odometry(3 * S)) == [(False, STALE)]
    assert transitions(dog.check(3 * S + S // 5)) == []          # not inner_silent at once
    assert transitions(dog.odometry(3 * S + S // 2)) == []
    assert transitions(dog.check(3 * S + S * 6 // 10)) == [(True, INNER_SILENT)]
    assert math.isnan(Watchdog(0.5, 0.5).ages(0)[0])


# -- paths ---------------------------------------------------------------------------------

BOUNDS = (0.8, 1.0)


@pytest.mark.parametrize('count', [2, 3, 4])
def test_timed_paths_of_two_and_three_poses_are_tracked(count):
    points = np.column_stack([np.arange(count, dtype=float), 0.2 * np.arange(count) ** 2])
    stamps = (np.arange(count) + 2) * S
    path = path_from_stamps(stamps, 0, points, PathConfig(), BOUNDS)
    ref = path.sample(np.linspace(0.0, path.end_time + 1.0, 400))
    assert all(np.all(np.isfinite(f)) for f in ref)
    np.testing.assert_allclose([path.sample(3.0).x, path.sample(3.0).y], points[1], atol=1e-9)


def test_a_path_stamped_before_its_start_is_refused_with_one_line():
    points = np.column_stack([np.arange(11, dtype=float), np.zeros(11)])
    stamps = (np.arange(11) + 2) * S                # poses at 2 ... 12 s
    assert path_from_stamps(stamps, 0, points, PathConfig(), BOUNDS).end_time > 12.0
    with pytest.raises(PathError, match='pose 10: due 8 s before the path starts') as refused:
        path_from_stamps(stamps, 20 * S, points, PathConfig(), BOUNDS)   # started at 20 s
    assert '\n' not in str(refused.value)
    with pytest.raises(PathError, match='does not follow'):
        path_from_stamps(np.array([1, 2, 2, 3]) * S, 0, points[:4], PathConfig(), BOUNDS)


coordinate = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
stamp_kinds = st.sampled_from(['zero', 'increasing', 'duplicate', 'relative', 'random'])


@settings(max_examples=150, deadline=None)
@given(points=st.lists(st.tuples(coordinate, coordinate), min_size=0, max_size=6),
       kind=stamp_kinds, start=st.integers(0, 30), data=st.data())
def test_every_path_a_topic_can_carry_is_refused_with_one_line_or_tracked(points, kind, start,
                                                                          data):
    count = len(points)
    if kind == 'zero':
        stamps = np.zeros(count, dtype=np.int64)
    elif kind == 'increasing':
        stamps = np.cumsum(data.draw(st.lists(st.integers(1, 5 * S), min_size=count,
                                              max_size=count)), dtype=np.int64)
    elif kind == 'duplicate':
        stamps = np.repeat(np.int64(3 * S), count)
    elif kind == 'relative':
        stamps = np.arange(count, dtype=np.int64) * S       # from 0, whatever the start
    else:
        stamps = np.array(data.draw(st.lists(st.integers(0, 40 * S), min_size=count,
                                             max_size=count)), dtype=np.int64)
    try:
        path = path_from_stamps(stamps, start * S, np.array(points).reshape(-1, 2),
                                PathConfig(), BOUNDS)
    except PathError as exc:
        assert str(exc) and '\n' not in str(exc)
        return
    end = path.end_time
    assert end is not None and end > 0.0
    ref = path.sample(np.linspace(0.0, end + 1.0, 200))
    assert all(np.all(np.isfinite(f)) for f in ref)


# -- the QP boundary -------------------------------------------------------------------------

def test_a_backend_warning_goes_to_the_handler_not_to_stderr():
    solver = QpSolver('clarabel', shortcut=False)
    # x >= 1 and x <= -1: infeasible, clarabel warns of it.
    p, q = np.eye(1), np.zeros(1)
    g, h = np.array([[-1.0], [1.0]]), np.array([-1.0, -1.0])
    seen = []
    report_warnings_to(seen.append)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('error')          # a warning that escaped would raise here
            with pytest.raises(Exception, match='no solution|failed'):
                solver.solve(p, q, g, h)
    finally:
        report_warnings_to(None)
    assert solver.warnings >= 1 and len(seen) == solver.warnings
    assert all(text.startswith('clarabel: ') for text in seen)
    assert any('Infeasible' in text for text in seen), seen
