"""The baselines through the real nodes, chosen by parameters only, against the headless run."""

import numpy as np
import pytest

from conftest import CONFIG, InProcessGraph
from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.errors import ConfigError
from wmr_dualloop.core.simulation import run_experiment

pytestmark = pytest.mark.ros

NODES = ('lmpc', 'force_controller', 'plant_sim')


def run_both(duration, shared=None, lmpc=None, force=None, plant=None):
    """The lockstep graph and the headless loop of the same parameters: their traces."""
    shared = shared or {}
    extra = {name: dict(shared) for name in NODES}
    extra['lmpc'].update(lmpc or {})
    extra['force_controller'].update(force or {})
    extra['plant_sim'].update(plant or {})
    extra['plant_sim']['duration'] = duration
    graph = InProcessGraph(extra=extra)
    try:
        assert graph.run(duration, timeout=300.0), 'the lockstep run did not finish'
        trace = graph.observer.builder().trace()
    finally:
        graph.close()
    sections = {'shared': shared, 'lmpc': lmpc or {}, 'force_controller': force or {},
                'plant_sim': plant or {}}
    headless = run_experiment(load_experiment_config(CONFIG, sections), duration)
    return trace, headless


def assert_same(trace, headless):
    assert trace.time.size == headless.time.size
    np.testing.assert_array_equal(trace.solved, headless.solved)
    np.testing.assert_allclose(trace.outer_time, headless.outer_time, atol=1e-9)
    np.testing.assert_allclose(trace.outer_command, headless.outer_command, atol=1e-9)
    np.testing.assert_allclose(trace.torques, headless.torques, atol=1e-9)
    np.testing.assert_allclose(trace.estimate, headless.estimate, atol=1e-9)
    np.testing.assert_allclose(trace.state[:, [0, 1, 3, 4]], headless.state[:, [0, 1, 3, 4]],
                               atol=1e-9)


def test_kanayama_at_100_hz_with_the_pi_loop_runs_in_the_graph_as_headless():
    timing = {'timing.outer_period': 0.01, 'timing.command_ramp': 0.0}
    trace, headless = run_both(2.0, shared=timing, lmpc={'controller': 'kanayama'},
                               force={'inner': 'pi'})
    assert trace.outer_time.size == 201                   # a decision every 10 ms
    assert_same(trace, headless)
    assert trace.position_error()[-1] < 0.05              # converging (0.71 m at 0)


def test_the_nonlinear_mpc_runs_in_the_graph_as_headless():
    pytest.importorskip('casadi', reason='the nonlinear MPC needs CasADi (extra [nmpc])')
    trace, headless = run_both(2.0, lmpc={'controller': 'nmpc', 'nmpc.method': 'sqp'})
    assert trace.solved.all() and trace.outer_time.size == 11
    assert_same(trace, headless)


def test_the_lmpc_node_refuses_kanayama_at_the_outer_period_of_the_lmpc():
    with pytest.raises(ConfigError, match='timing.outer_period: 0.01'):
        InProcessGraph(nodes=('lmpc',), extra={'lmpc': {'controller': 'kanayama'}})
