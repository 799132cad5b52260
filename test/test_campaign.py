"""wmr-campaign: the spec and its checks, a smoke campaign on 2 local workers, a failing run,
resuming after an interruption, and a campaign on a scheduler and a worker started apart."""

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest
import yaml
from conftest import free_port

from wmr_dualloop.campaign import spec as campaign_spec
from wmr_dualloop.campaign import store as campaign_store
from wmr_dualloop.campaign.spec import changed_parameters, load_campaign, run_key
from wmr_dualloop.campaign.store import RESULTS_VERSION, RunStore
from wmr_dualloop.campaign.summary import metric_names
from wmr_dualloop.core.config import ExperimentConfig, load_experiment_config
from wmr_dualloop.core.lmpc import LmpcConfig
from wmr_dualloop.core.validation import spec
from wmr_dualloop.core.errors import ConfigError
from wmr_dualloop.core.metrics import compute_metrics
from wmr_dualloop.core.simulation import run_experiment
from wmr_dualloop.tools.campaign import main

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
CAMPAIGNS = os.path.join(REPO, 'config', 'campaigns')
SMOKE = os.path.join(CAMPAIGNS, 'smoke.yaml')
PAPER = os.path.join(REPO, 'config', 'paper.yaml')
LMPC = {'name': 'lmpc-triggered', 'overrides': {'lmpc': {'controller': 'lmpc-triggered'}}}
MISMATCH = {'plant_sim': {'plant.model.mass': {'relative_uniform': [0.8, 1.2]}}}


def write_spec(directory, runs, families, controllers=(LMPC,), **extra):
    path = os.path.join(directory, 'spec.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump({'parameter_file': PAPER, 'duration': 12.0, 'runs_per_cell': runs,
                        'controllers': list(controllers), 'families': families, **extra},
                       stream)
    return path


def read_rows(out):
    return pq.read_table(os.path.join(out, 'runs.parquet')).to_pylist()


def read_summary(out):
    with open(os.path.join(out, 'summary.json'), encoding='utf-8') as stream:
        return json.load(stream)


def test_a_seed_draws_the_same_parameters_for_every_controller_and_the_keys_are_stable():
    campaign = load_campaign(SMOKE)
    mass = {(r.controller, r.seed): r.config.scenario.plant.model.mass
            for r in campaign.runs if r.family == 'model-mismatch'}
    assert mass[('mpc', 0)] == mass[('lmpc-triggered', 0)]
    assert mass[('mpc', 1)] == mass[('lmpc-triggered', 1)] != mass[('mpc', 0)]
    assert all(0.8 * 4.0 <= m <= 1.2 * 4.0 for m in mass.values())
    assert len({r.key for r in campaign.runs}) == len(campaign.runs) == 8
    assert [r.key for r in load_campaign(SMOKE).runs] == [r.key for r in campaign.runs]


def _widened(cls, name, field):
    """``cls`` with one more field, as a later version of the code would have it."""
    return dataclasses.make_dataclass(cls.__name__, [(name, float, field)], bases=(cls,),
                                      frozen=True)


def _as(cls, instance, **values):
    return cls(**{f.name: getattr(instance, f.name) for f in dataclasses.fields(instance)},
               **values)


def test_a_run_is_keyed_by_what_it_changes_so_a_parameter_added_at_its_default_keeps_it():
    config = load_experiment_config(PAPER)
    key = run_key(config, 3, 60.0)
    assert changed_parameters(ExperimentConfig()) == {}
    # A field added at the top and one added deep inside, both at their defaults: same key.
    Wider = _widened(ExperimentConfig, 'new_gain', dataclasses.field(default=1.0))
    assert run_key(_as(Wider, config), 3, 60.0) == key
    WiderLmpc = _widened(LmpcConfig, 'new_weight', spec('a later weight', 0.25, lo=0.0))
    deeper = dataclasses.replace(config, motion=dataclasses.replace(
        config.motion, lmpc=_as(WiderLmpc, config.motion.lmpc)))
    assert run_key(deeper, 3, 60.0) == key
    # Any value away from its default changes it: the new field's, an old one's, the seed's.
    assert run_key(_as(Wider, config, new_gain=2.0), 3, 60.0) != key
    assert changed_parameters(_as(Wider, config, new_gain=2.0))['new_gain'] == 2.0
    lighter = dataclasses.replace(config, model=dataclasses.replace(config.model, mass=3.9))
    assert changed_parameters(lighter) == {**changed_parameters(config), 'model.mass': 3.9}
    assert run_key(lighter, 3, 60.0) != key
    assert run_key(config, 4, 60.0) != key and run_key(config, 3, 30.0) != key


def test_a_results_version_bump_keys_every_run_anew_and_the_store_says_so(
        tmp_path, capsys, monkeypatch):
    from wmr_dualloop.tools.campaign import _say_if_outdated
    config = load_experiment_config(PAPER)
    key = run_key(config, 0, 60.0)
    store = RunStore(str(tmp_path / 'runs'))
    store.put(key, {'status': 'ok'})
    with open(tmp_path / 'runs' / 'old.json', 'w', encoding='utf-8') as stream:
        json.dump({'status': 'ok'}, stream)          # a result of before results versions
    assert store.get(key)['results_version'] == RESULTS_VERSION
    assert store.other_versions() == {None: 1}
    monkeypatch.setattr(campaign_spec, 'RESULTS_VERSION', RESULTS_VERSION + 1)
    monkeypatch.setattr(campaign_store, 'RESULTS_VERSION', RESULTS_VERSION + 1)
    assert run_key(config, 0, 60.0) != key
    assert store.other_versions() == {None: 1, RESULTS_VERSION: 1}
    _say_if_outdated(store)
    message = capsys.readouterr().err
    assert f'1 of results version {RESULTS_VERSION}' in message
    assert '1 written before results carried a version' in message
    assert 'their runs run again' in message


@pytest.mark.parametrize('name', ['paper', pytest.param('robustness', marks=pytest.mark.slow),
                                  'smoke', 'corners'])
def test_the_shipped_campaigns_load_and_robustness_has_20_seeds_per_cell(name):
    campaign = load_campaign(os.path.join(CAMPAIGNS, f'{name}.yaml'))
    cells = {}
    for run in campaign.runs:
        cells[(run.family, run.controller)] = cells.get((run.family, run.controller), 0) + 1
    assert len(cells) == len(campaign.families) * len(campaign.controllers)
    if name == 'robustness':
        assert min(cells.values()) >= 20 and len(campaign.families) >= 5


@pytest.mark.slow
def test_the_corners_campaign_runs_the_robustness_campaigns_runs_of_the_same_controllers():
    """corners.yaml measures the corner variant one change at a time on the road families of
    robustness.yaml: its NMPC, lag-tolerant and corner-variant runs are robustness.yaml's
    own, key for key (docs/dual-loop.md compares the two campaigns' cells)."""
    corners = load_campaign(os.path.join(CAMPAIGNS, 'corners.yaml'))
    robustness = {(r.family, r.controller, r.seed): r.key
                  for r in load_campaign(os.path.join(CAMPAIGNS, 'robustness.yaml')).runs}
    names = {'nmpc': 'nmpc', 'pfr-h0.1-lag-tolerant': 'lmpc-triggered-pfr-h0.1-lag-tolerant',
             'pff-h0.1-lag-tolerant': 'lmpc-triggered-pff-h0.1-lag-tolerant'}
    shared = [r for r in corners.runs if r.controller in names]
    assert len(shared) == 3 * 2 * 20
    for run in shared:
        assert run.key == robustness[(run.family, names[run.controller], run.seed)]


def test_an_unknown_parameter_fails_at_load_with_the_loaders_message(tmp_path):
    path = write_spec(tmp_path, 2, [{'name': 'typo', 'parameters': {
        'plant_sim': {'plant.model.masss': {'uniform': [3.0, 5.0]}}}}])
    with pytest.raises(ConfigError) as error:
        load_campaign(path)
    message = str(error.value)
    assert "family 'typo', controller 'lmpc-triggered', seed 0" in message
    assert 'unknown parameter(s) in the plant_sim section: plant.model.masss' in message
    assert '\n' not in message


def test_a_drawn_value_out_of_range_fails_at_load_naming_the_seed(tmp_path):
    path = write_spec(tmp_path, 3, [{'name': 'negative', 'parameters': {
        'plant_sim': {'plant.model.mass': {'normal': [0.0, 1.0]}}}}])
    with pytest.raises(ConfigError, match=r"seed \d: plant.model.mass=-[0-9.e-]+: out of "
                                          r"range, allowed \(0, 10000\]"):
        load_campaign(path)


@pytest.mark.parametrize('change, message', [
    ({'seeds': 3}, r'unknown key\(s\) seeds; expected parameter_file'),
    ({'duration': 5.0}, r'duration=5.0: expected seconds > 10'),
    ({'failure': {'bounds': {'rms_error': 0.1}}}, r"unknown metric 'rms_error'"),
    ({'families': [{'name': 'f', 'parameters': {'plant': {'step': 0.001}}}]},
     r"unknown section 'plant'; expected shared, lmpc, force_controller, plant_sim"),
    ({'families': [{'name': 'f', 'parameters': {'plant_sim': {
        'plant.model.mass': {'gaussian': [4.0, 0.1]}}}}]},
     r'unknown parameter\(s\) in the plant_sim section: plant.model.mass.gaussian'),
    ({'families': [{'name': 'f', 'parameters': {'plant_sim': {
        'plant.model.mass': {'uniform': [5.0, 3.0]}}}}]}, r'uniform needs low <= high'),
    ({'families': [{'name': 'f', 'parameters': {'plant_sim': {
        'initial_error': {'relative_normal': [0.1, 0.1]}}}}]},
     r'relative_normal arguments do not match the nominal'),
    ({'controllers': [LMPC, LMPC]}, r"name 'lmpc-triggered' given twice"),
])
def test_a_bad_spec_fails_at_load_in_one_line(tmp_path, change, message):
    families = [{'name': 'mismatch', 'parameters': MISMATCH}]
    document = {'parameter_file': PAPER, 'duration': 12.0, 'runs_per_cell': 2,
                'controllers': [LMPC], 'families': families, **change}
    path = os.path.join(tmp_path, 'spec.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(document, stream)
    with pytest.raises(ConfigError, match=message) as error:
        load_campaign(path)
    assert '\n' not in str(error.value)


@pytest.mark.slow   # a Dask cluster
def test_the_smoke_campaign_on_two_local_workers_writes_table_summary_and_figures(tmp_path):
    out = str(tmp_path / 'smoke')
    assert main(['--spec', SMOKE, '--workers', '2', '--out', out]) == 0
    rows = read_rows(out)
    assert len(rows) == 8 and all(r['status'] == 'ok' and not r['failed'] for r in rows)
    assert set(metric_names()) | {'run_wall_time_s', 'run_cpu_time_s', 'host', 'pid',
                                  'worker'} <= set(rows[0])
    # Every run ran the spec's 12 s of simulated time, in a worker's process.
    assert all(r['pid'] != os.getpid() and r['sim_time_s'] == pytest.approx(12.0) for r in rows)
    assert len({r['pid'] for r in rows}) <= 2
    summary = read_summary(out)
    assert [(c['family'], c['controller'], c['runs']) for c in summary['cells']] == [
        ('nominal', 'lmpc-triggered', 1), ('nominal', 'mpc', 1),
        ('model-mismatch', 'lmpc-triggered', 3), ('model-mismatch', 'mpc', 3)]
    assert summary['executed'] == 8 and summary['reused'] == 0
    assert any('max_position_error_after_10s_m > 0.5' in c for c in summary['failure_criteria'])
    with open(os.path.join(out, 'summary.md'), encoding='utf-8') as stream:
        assert '| model-mismatch | mpc | 3 |' in stream.read()
    for name in ('campaign_boxplots.png', 'campaign_error_distributions.png'):
        assert os.path.getsize(os.path.join(out, name)) > 10000
    # A row is enough to run its run again: same configuration, same result.
    row = next(r for r in rows if r['family'] == 'model-mismatch' and r['seed'] == 1)
    config = load_experiment_config(row['parameter_file'], json.loads(row['overrides']))
    again = compute_metrics(run_experiment(config, row['duration_s']))
    assert again['rms_position_error_m'] == row['rms_position_error_m']
    assert row['param.plant_sim.plant.model.mass'] == config.scenario.plant.model.mass


@pytest.mark.slow   # a Dask cluster
def test_a_run_that_raises_is_recorded_as_failed_and_the_campaign_goes_on(tmp_path):
    spec = write_spec(tmp_path, 2, [
        {'name': 'broken', 'parameters': {'lmpc': {'lmpc.solver': 'no-such-solver'}}},
        {'name': 'mismatch', 'parameters': MISMATCH}])
    out = str(tmp_path / 'out')
    assert main(['--spec', spec, '--workers', '1', '--out', out]) == 0
    rows = read_rows(out)
    broken = [r for r in rows if r['family'] == 'broken']
    assert len(broken) == 2 and all(r['status'] == 'raised' and r['failure'] == 'raised'
                                    for r in broken)
    assert all("solver='no-such-solver': not installed" in r['error'] for r in broken)
    assert all(r['rms_position_error_m'] is None for r in broken)
    others = [r for r in rows if r['family'] == 'mismatch']
    assert len(others) == 2 and all(r['status'] == 'ok' and r['rms_position_error_m'] < 0.01
                                    for r in others)
    cells = {c['family']: c for c in read_summary(out)['cells']}
    assert cells['broken']['failure_rate'] == 1.0 and cells['broken']['failures']['raised'] == 2
    assert cells['mismatch']['failure_rate'] == 0.0


@pytest.mark.slow   # a Dask cluster
def test_an_interrupted_campaign_resumes_and_never_repeats_a_finished_run(tmp_path):
    runs = 12
    spec = write_spec(tmp_path, runs, [{'name': 'mismatch', 'parameters': MISMATCH}])
    out = str(tmp_path / 'out')
    store = os.path.join(out, 'runs')
    command = [sys.executable, '-m', 'wmr_dualloop.tools.campaign', '--spec', spec,
               '--workers', '2', '--out', out]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    deadline = time.monotonic() + 120.0
    # Finished runs only: the store writes each to a temporary file first, then renames it.
    while time.monotonic() < deadline and process.poll() is None and not (
            os.path.isdir(store)
            and sum(n.endswith('.json') for n in os.listdir(store)) >= 2):
        time.sleep(0.02)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    first = {}
    for name in os.listdir(store):
        with open(os.path.join(store, name), 'rb') as stream:
            first[name] = stream.read()
    assert 2 <= len(first) < runs and all(name.endswith('.json') for name in first)
    assert f'interrupted with {len(first)} of {runs} runs finished' in stderr

    assert main(['--spec', spec, '--workers', '2', '--out', out]) == 0
    summary = read_summary(out)
    assert summary['executed'] == runs - len(first) and summary['reused'] == len(first)
    assert len(os.listdir(store)) == runs
    for name, content in first.items():
        with open(os.path.join(store, name), 'rb') as stream:
            assert stream.read() == content, 'a finished run was run again'
    assert len(read_rows(out)) == runs

    assert main(['--spec', spec, '--workers', '1', '--out', out]) == 0
    assert read_summary(out)['executed'] == 0


@pytest.fixture
def dask_cluster():
    """``dask scheduler`` and one ``dask worker`` (no nanny: its pid is the worker's), each
    its own process, on 127.0.0.1 only; yields (address, worker process)."""
    bin_dir = os.path.dirname(sys.executable)
    address = f'tcp://127.0.0.1:{free_port()}'
    scheduler = subprocess.Popen(
        [os.path.join(bin_dir, 'dask'), 'scheduler', '--host', '127.0.0.1', '--port',
         address.rsplit(':', 1)[1], '--no-dashboard', '--dashboard-address', '127.0.0.1:0'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = subprocess.Popen(
        [os.path.join(bin_dir, 'dask'), 'worker', address, '--nthreads', '1', '--no-nanny',
         '--host', '127.0.0.1', '--no-dashboard', '--dashboard-address', '127.0.0.1:0',
         '--death-timeout', '60'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        yield address, worker
    finally:
        for process in (worker, scheduler):
            process.terminate()
            process.wait(timeout=30)


@pytest.mark.slow   # a Dask cluster
def test_a_campaign_on_a_scheduler_started_apart_runs_on_its_workers(tmp_path, dask_cluster):
    from distributed import Client
    address, worker = dask_cluster
    with Client(address, timeout=60) as client:
        client.wait_for_workers(1, timeout=60)
        worker_address = next(iter(client.scheduler_info()['workers']))
    spec = write_spec(tmp_path, 3, [{'name': 'mismatch', 'parameters': MISMATCH}])
    out = str(tmp_path / 'out')
    assert main(['--spec', spec, '--scheduler', address, '--out', out]) == 0
    rows = read_rows(out)
    assert len(rows) == 3 and all(r['status'] == 'ok' for r in rows)
    assert {r['pid'] for r in rows} == {worker.pid} != {os.getpid()}
    assert {r['worker'] for r in rows} == {worker_address}
    assert {r['host'] for r in rows} == {socket.gethostname()}
    assert read_summary(out)['cluster'] == address


def test_the_ranking_gives_each_controller_its_ratio_to_the_best_of_each_family():
    from wmr_dualloop.campaign.summary import ranking, ranking_markdown

    def cell(family, controller, median, failed=0):
        return {'family': family, 'controller': controller, 'failed': failed,
                'rms_position_error_m': {'median': median}}
    cells = [cell('a', 'x', 0.002), cell('a', 'y', 0.001), cell('a', 'z', float('nan'), 3),
             cell('b', 'x', 0.004), cell('b', 'y', 0.006, 1), cell('b', 'z', 0.005)]
    ranks = ranking(cells)
    assert list(ranks) == ['x', 'y', 'z']
    assert ranks['x']['ratios'] == {'a': 2.0, 'b': 1.0} and ranks['x']['lowest_in'] == ['b']
    assert ranks['y']['ratios']['b'] == pytest.approx(1.5) and ranks['y']['lowest_in'] == ['a']
    assert ranks['z']['ratios']['a'] == float('inf') and ranks['z']['worst_ratio'] == float('inf')
    assert [ranks[c]['failed'] for c in 'xyz'] == [0, 1, 3]
    table = ranking_markdown(cells)
    assert '| x | 2.00 (x2.00) | **4.00 (x1.00)** | 1 of 2 | 2.00 | 0 |' in table
