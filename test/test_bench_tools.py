"""The tools behind the numbers of docs/benchmarks.md and docs/faults.md on short runs: what
they write (the schema the pages quote) and relations their figures must satisfy whatever the
machine's speed; never how fast they are."""

import json
import math

import pytest

from conftest import CONFIG
from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.qp import available_solvers
from wmr_dualloop.core.simulation import run_experiment
from wmr_dualloop.tools import bench, graph_bench, link_study, speed


def test_bench_writes_every_section_and_its_counts_add_up(tmp_path, capsys):
    path = tmp_path / 'bench.json'
    assert bench.main(['--config', CONFIG, '--duration', '1', '--json', str(path)]) == 0
    out = capsys.readouterr().out
    assert '1. Outer-loop time per step' in out and '4-5. Tracking studies' in out
    figures = json.loads(path.read_text())
    assert {'ratio_lmpc_to_mpc20', 'ratio_lmpc_triggered_to_mpc20', 'lmpc_step_median_ms',
            'fastest_backend', 'headless_realtime_factor', 'ratios', 'timing', 'studies',
            'lmpc_step_breakdown_us', 'plant_integration_error_m'} <= set(figures)
    solvers = available_solvers()
    timing = figures['timing']
    assert set(timing) == {f'{name}|{solver}|shortcut={shortcut}' for name in bench.VARIANTS
                           for solver in solvers for shortcut in (True, False)}
    steps = 6                                      # outer steps at 0, 0.2, ..., 1.0 s
    for solver in solvers:
        for shortcut in (True, False):
            row = {name: timing[f'{name}|{solver}|shortcut={shortcut}'] for name in bench.VARIANTS}
            assert row['lmpc']['solves'] == row['mpc_nc20']['solves'] == steps
            assert 1 <= row['lmpc_triggered']['solves'] <= steps
            for figures_of in row.values():
                assert figures_of['median_ms'] <= figures_of['p95_ms'] <= figures_of['max_ms']
            ratio = figures['ratios'][f'lmpc/mpc_nc20 {solver} shortcut={shortcut}']
            assert ratio == pytest.approx(row['lmpc']['total_ms'] / row['mpc_nc20']['total_ms'])
    assert figures['fastest_backend'] in solvers
    assert figures['lmpc_step_median_ms'] == \
        timing[f'lmpc|{figures["fastest_backend"]}|shortcut=True']['median_ms']
    studies = figures['studies']
    assert studies['kappa=0']['solves'] == steps >= studies['kappa=8']['solves']
    assert set(studies['kappa=0']) == set(bench.TRACKING_KEYS)
    assert 0.0 <= figures['plant_integration_error_m'] < 1e-6
    engines = figures['engines_realtime_factor']
    assert '7. Engines' in out
    try:
        import mujoco  # noqa: F401
    except ImportError:
        assert "pip install '.[mujoco]'" in engines
    else:
        assert set(engines) == {'model (ODE) rose', 'mujoco paper_robot', 'mujoco service_base'}
        for row in engines.values():
            assert 0.0 < row['closed_loop'] and 0.0 < row['plant']


def test_link_study_grid_and_that_the_stored_plan_helps_on_a_lossy_link(tmp_path, capsys):
    path = tmp_path / 'link.json'
    assert link_study.main(['--config', CONFIG, '--duration', '14', '--losses', '0', '0.5',
                            '--delays', '0', '0.1', '--json', str(path)]) == 0
    assert '| 50 % |' in capsys.readouterr().out
    grids = json.loads(path.read_text())
    assert (grids['losses'], grids['delays_s']) == ([0.0, 0.5], [0.0, 0.1])
    follow, hold = grids['rms_m_follow_plan'], grids['rms_m_hold']
    assert all(len(row) == 2 for row in follow + hold) and len(follow) == len(hold) == 2
    assert follow[0][0] == pytest.approx(hold[0][0], rel=1e-9)   # a perfect link: the same
    assert follow[1][1] > follow[0][0] and hold[1][1] > hold[0][0]   # impairment costs
    assert follow[1][0] < hold[1][0]               # 50 % loss: the stored plan bridges gaps


@pytest.mark.slow   # two fresh interpreters and a git archive
def test_speed_compares_two_trees_run_for_run_and_replays_the_plant_exactly(tmp_path):
    result = speed.compare_with_reference('HEAD', duration=0.2, repeats=1)
    assert result['revision'] == 'HEAD' and result['duration_s'] == 0.2
    assert len(result['reference']) == len(result['current']) == 1
    assert all(t > 0 for t in result['reference'] + result['current'])
    assert result['speedup'] == pytest.approx(result['reference_median_s']
                                              / result['current_median_s'])
    with pytest.raises(RuntimeError, match='cannot export'):
        speed.compare_with_reference('no-such-revision', duration=0.2, repeats=1)
    config = load_experiment_config(CONFIG)
    trace = run_experiment(config, 2.0)
    own_step = speed.integration_error(config, trace, fine_step=config.timing.inner_period)
    assert own_step < 1e-12                        # the run's own integration, replayed
    assert own_step <= speed.integration_error(config, trace) < 1e-6


@pytest.mark.ros
@pytest.mark.slow
def test_graph_bench_lockstep_equals_headless_and_its_percentiles_are_ordered(ros_env):
    results = graph_bench.bench(CONFIG, duration=2.0)
    assert {'headless_wall_s', 'lockstep_wall_s', 'lockstep_realtime_factor',
            'lockstep_over_headless', 'realtime_wall_s', 'jitter_ms', 'latency_ms',
            'odom_jitter_ms', 'late_torques', 'rms_position_error_m',
            'realtime_rms_over_lockstep'} <= set(results)
    assert abs(results['lockstep_final_error_minus_headless_m']) < 1e-6
    for key in ('jitter_ms', 'latency_ms', 'odom_jitter_ms'):
        figures = results[key]
        assert figures['p50'] <= figures['p99'] <= figures['max'], key
    assert results['late_torques'] >= 0
    assert results['lockstep_wall_s'] > 0 and results['realtime_wall_s'] > 0
    assert math.isnan(results['rms_position_error_m']['lockstep'])   # 2 s: before the window
    assert 'lockstep_realtime_factor' in graph_bench.format_bench(results)
