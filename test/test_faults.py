"""The fault study's measurements on synthetic recordings: the last message, rest and the
distance moved, recovery, a killed node's gap, what counts as lost from a recording."""

import math

import numpy as np
import pytest

from conftest import CONFIG
from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.trajectories import make_trajectory
from wmr_dualloop.analysis.faults import ANSWERS, down_window, gap_rows, measure, simulated_at
from wmr_dualloop.tools.fault_cases import Case

T = 0.01


def series(duration=30.0, behind=lambda t: 0.0, speed=lambda t: 0.5, holes=None):
    """A recorded run on the reference but ``behind(t)`` metres off in x, moving at
    ``speed(t)`` (v and omega alike)."""
    config = load_experiment_config(CONFIG)
    t = T * np.arange(int(round(duration / T)) + 1)
    ref = make_trajectory(config.trajectory).sample(t)
    speeds = np.vectorize(speed)(t)
    state = np.column_stack([ref.x + np.vectorize(behind)(t), ref.y, speeds, speeds])
    ns = np.array([int(round(s * 1e9)) for s in t])
    stamps = {topic: set(ns.tolist()) for topic in ('odom', 'reference', *ANSWERS)}
    for topic, (start, end) in (holes or {}).items():
        stamps[topic] -= {s for s in ns.tolist() if start * 1e9 < s < end * 1e9}
    status = [[s, 1.0, 2.0] for s in np.arange(0.0, duration + 1e-9, 0.2)
              if not (holes and 'reference' in holes
                      and holes['reference'][0] < s < holes['reference'][1])]
    return config, {'stamps': stamps, 'time': t, 'state': state, 'received': ns + 10 ** 12,
                    'torques': np.full((t.size, 2), 3.0), 'status': status}


def test_rest_distance_and_recovery_are_measured_from_the_last_message():
    def behind(t):
        return 0.0 if t < 12 else min(t - 12, 8.0) * 0.1 if t < 20 else max(0.8 - (t - 20), 0)

    config, run = series(behind=behind, speed=lambda t: 0.01 if 14 <= t < 20 else 0.5)
    figures = measure(run, config, 30.0, silenced=11.8, back=20.0, end=20.0)
    assert figures['peak_error_m'] == pytest.approx(0.8, abs=1e-6)
    assert figures['rest_after_s'] == pytest.approx(2.2)
    assert 0.1 < figures['moved_m'] < 20.0
    assert figures['tracking_after_s'] == pytest.approx(0.8 - 0.01, abs=0.011)  # below 10 mm
    assert figures['max_abs_torque_nm'] == 3.0 and figures['missing'] == {}
    assert figures['peak_speed'] == [0.5, 0.5]


def test_a_robot_that_never_stops_or_recovers_says_so():
    config, run = series(behind=lambda t: 0.0 if t < 12 else 0.5)
    figures = measure(run, config, 30.0, silenced=12.0, back=20.0)
    assert math.isnan(figures['rest_after_s']) and math.isnan(figures['tracking_after_s'])


def test_a_killed_nodes_gap_is_apart_and_any_other_gap_is_lost():
    config, run = series(holes={'reference': (12.0, 13.5), 'wheel_torques': (5.0, 5.02)})
    silenced, back = down_window(run, 'lmpc')
    assert silenced == pytest.approx(12.0) and back == pytest.approx(13.6)
    missing, gaps = gap_rows(run, 'lmpc')
    assert gaps == 149 and missing == {'wheel_torques': 1}
    assert measure(run, config, 31.0)['missing']['odom'] == 100   # meant to be longer


def test_a_node_that_does_not_come_back_is_silent_from_its_last_message():
    config, run = series(holes={'reference': (12.0, 31.0)})
    silenced, back = down_window(run, 'lmpc')
    assert silenced == pytest.approx(12.0) and math.isnan(back)


def test_the_restart_is_placed_in_simulated_time_by_the_receive_times():
    _, run = series()
    wall = run['received'][1234]
    assert simulated_at(run, wall) == pytest.approx(12.34)


def test_cases_pass_their_fault_to_the_launcher_and_the_analysis_alike():
    case = Case('x', 'x', link={'loss': 0.3, 'outage': [12.0, 20.0]}, lmpc={'solve_budget': 1e-6})
    assert case.arguments == ['--link-loss', '0.3', '--link-outage', '12.0', '20.0']
    config = load_experiment_config(CONFIG, case.overrides())
    assert config.link.loss == 0.3 and config.link.outage == (12.0, 20.0)
    assert config.motion.solve_budget == 1e-6
    assert Case('k', 'k', kill='lmpc', restart=True).arguments == ['--restart']
    assert Case('k', 'k', kill='lmpc').arguments == []


def test_a_trajectory_anchored_at_the_start_pose_is_measured_where_the_lmpc_put_it():
    from wmr_dualloop.core.config import replaced
    from wmr_dualloop.core.simulation import scenario_start
    from wmr_dualloop.core.trajectories import anchored
    config, run = series()
    moved = replaced(config, 'trajectory', anchor='start_pose')
    trajectory = make_trajectory(moved.trajectory)
    placed = anchored(trajectory, scenario_start(moved.scenario, trajectory)[:3])
    ref = placed.sample(run['time'])
    run['state'][:, 0], run['state'][:, 1] = ref.x, ref.y
    assert measure(run, moved, 30.0)['rms_position_error_m'] < 1e-9
    assert measure(run, config, 30.0)['rms_position_error_m'] > 0.1   # unanchored: off
