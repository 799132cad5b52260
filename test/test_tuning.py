"""wmr-tune: the spec and its checks, the objective, a tiny tuning on a local cluster, and
resuming the same study after an interruption."""

import json
import os
import signal
import subprocess
import sys
import time
import types

import pytest
import yaml

pytest.importorskip('optuna', reason='wmr-tune needs Optuna (extra [tune])')

from optuna.storages.journal import JournalFileBackend, JournalStorage  # noqa: E402
from optuna.trial import TrialState  # noqa: E402
import optuna  # noqa: E402

from wmr_dualloop.core.errors import ConfigError  # noqa: E402
from wmr_dualloop.tools.tune import main  # noqa: E402
from wmr_dualloop.tuning.objective import evaluate  # noqa: E402
from wmr_dualloop.tuning.spec import Objective, load_tuning, tuning_from_mapping  # noqa: E402

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
SMOKE = os.path.join(REPO, 'config', 'campaigns', 'smoke.yaml')
TINY = {'campaign': SMOKE, 'controller': 'lmpc-triggered', 'families': ['model-mismatch'],
        'training': {'first_seed': 0, 'runs': 2, 'duration': 11.0},
        'held_out': {'first_seed': 100, 'runs': 1, 'duration': 11.0},
        'trials': 3, 'sampler_seed': 0,
        'objective': {'statistic': 'median', 'failed_run_penalty': 0.01,
                      'torque_bound_penalty': 0.001},
        'parameters': {'lmpc': {'trigger.kappa': {'low': 0.5, 'high': 4.0, 'log': True},
                                'lmpc.state_weights': [{'low': 0.5, 'high': 20.0}, 1.0,
                                                       1.0]}}}


def write_spec(directory, document=TINY):
    path = os.path.join(directory, 'tiny.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(document, stream)
    return path


def journal_study(out):
    storage = JournalStorage(JournalFileBackend(os.path.join(out, 'study.journal')))
    return optuna.load_study(study_name='tiny', storage=storage)


def test_the_shipped_tuning_specs_load_with_the_same_protocol():
    directory = os.path.join(REPO, 'config', 'tuning')
    specs = [load_tuning(os.path.join(directory, name)) for name in sorted(os.listdir(directory))]
    assert len(specs) >= 5
    protocol = {(s.campaign_path, s.families, s.training, s.held_out, s.trials, s.objective)
                for s in specs}
    assert len(protocol) == 1, 'every controller is tuned by the same protocol and budget'
    assert all(s.defaults() is not None for s in specs), 'the defaults are the first trial'


@pytest.mark.parametrize('change, message', [
    ({'budget': 3}, r'unknown key\(s\) budget'),
    ({'controller': 'pid'}, r"controller='pid': not a controller of"),
    ({'families': ['model-mismatch', 'moon']}, r'families: moon not in'),
    ({'training': {'first_seed': 0, 'runs': 2, 'duration': 5.0}},
     r'training.duration=5.0: expected seconds > 10'),
    ({'objective': {'statistic': 'mode'}}, r"objective.statistic='mode'"),
    ({'objective': {'metric': 'rms_m'}}, r"objective.metric: unknown metric 'rms_m'"),
    ({'objective': {'across_families': 'sum'}}, r"objective.across_families='sum'"),
    ({'parameters': {'lmpc': {'trigger.kappa': {'low': 4.0, 'high': 0.5}}}},
     r'parameters.lmpc.trigger.kappa: needs low < high'),
    ({'parameters': {'lmpc': {'trigger.kappa': {'low': 0.0, 'high': 2.0, 'log': True}}}},
     r'parameters.lmpc.trigger.kappa: a log range needs low > 0'),
    ({'parameters': {'lmpc': {'trigger.kappa': {'low': 0.5, 'high': 2.0, 'step': 1}}}},
     r'parameters.lmpc.trigger.kappa: unknown key\(s\) step'),
    ({'parameters': {'lmpc': {'kanayama.k_xx': {'low': 1.0, 'high': 2.0}}}},
     r'unknown parameter\(s\) in the lmpc section: kanayama.k_xx'),
    ({'parameters': {'lmpc': {'trigger.kappa': {'low': -1.0, 'high': 2.0}}}},
     r'trigger.kappa'),
    ({'parameters': {'moon': {'k': {'low': 1.0, 'high': 2.0}}}}, r"unknown section 'moon'"),
])
def test_a_bad_spec_is_refused_naming_the_key(tmp_path, change, message):
    with pytest.raises(ConfigError, match=message):
        tuning_from_mapping({**TINY, **change}, str(tmp_path / 'tiny.yaml'))


def test_the_cli_refuses_a_bad_spec_with_status_2(tmp_path, capsys):
    spec = write_spec(tmp_path, {**TINY, 'trials': 0})
    assert main(['--spec', spec, '--workers', '1', '--out', str(tmp_path / 'out')]) == 2
    assert 'tiny.yaml.trials=0: expected an integer >= 1' in capsys.readouterr().err
    assert not os.path.exists(tmp_path / 'out')


def test_the_objective_is_the_statistic_plus_a_penalty_per_failed_run_and_torque_bound():
    def run(key, limit=20.0, family='f'):
        return types.SimpleNamespace(key=key, family=family, config=types.SimpleNamespace(
            force=types.SimpleNamespace(torque_limit=limit)))

    def row(rms, torque=5.0, converged=1.0, status='ok'):
        return {'status': status, 'rms_position_error_m': rms, 'convergence_time_s': converged,
                'max_position_error_after_10s_m': rms, 'finite_state': True,
                'final_position_error_m': rms, 'rms_heading_error_rad': 0.0,
                'max_abs_torque_nm': torque, 'tracking_cost': 1.0}
    runs = [run('a'), run('b'), run('c'), run('d', limit=6.0), run('a')]
    rows = [row(1e-3), row(2e-3, torque=20.0), row(4e-3, converged=float('nan')),
            row(8e-3, torque=6.0), row(1e-3)]
    objective = Objective(failed_run_penalty=0.1, torque_bound_penalty=0.01)
    result = evaluate(objective, runs, rows, {'max_position_error_after_10s_m': 0.5})
    # Runs 'a' counted once; the median of 1, 2, 4, 8 mm is 3 mm; c never converged; b and d
    # reach their own torque limits.
    assert result == {'value': pytest.approx(3e-3 + 0.1 + 0.02), 'statistic': 3e-3,
                      'failed': 1, 'torque_bound': 2, 'runs': 4}
    bounded = evaluate(Objective(statistic='p75', torque_bound_penalty=1.0, torque_bound=5.0),
                       runs, rows, {})
    assert bounded['statistic'] == pytest.approx(5e-3) and bounded['torque_bound'] == 4
    # Per family, then their geometric mean: medians 1.5 and 6 mm give 3 mm.
    runs = [run('a'), run('b'), run('c', family='g'), run('d', family='g')]
    rows = [row(1e-3), row(2e-3), row(4e-3), row(8e-3)]
    across = evaluate(Objective(across_families='geometric_mean'), runs, rows, {})
    assert across['statistic'] == pytest.approx(3e-3) and across['value'] == across['statistic']
    assert evaluate(Objective(), runs, rows, {})['statistic'] == pytest.approx(3e-3)
    runs[3].family = 'f'                          # per family: 2 and 4 mm
    assert evaluate(Objective(across_families='geometric_mean'), runs, rows, {})[
        'statistic'] == pytest.approx((2e-3 * 4e-3) ** 0.5)


@pytest.mark.slow   # a Dask cluster, 3 + 1 trials
def test_a_tiny_tuning_runs_resumes_after_an_interruption_and_writes_the_overrides(tmp_path):
    spec = write_spec(tmp_path)
    out = str(tmp_path / 'out')
    store = os.path.join(out, 'runs')
    command = [sys.executable, '-m', 'wmr_dualloop.tools.tune', '--spec', spec,
               '--workers', '1', '--out', out]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    # Two runs a trial: the third stored run is trial 1's first.
    deadline = time.monotonic() + 180.0
    while time.monotonic() < deadline and process.poll() is None and not (
            os.path.isdir(store) and len(os.listdir(store)) >= 3):
        time.sleep(0.02)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert 'the same command resumes' in stderr
    before = {t.number: (t.state, t.params, t.value) for t in journal_study(out).trials}
    assert before[0][0] == TrialState.COMPLETE
    assert before[0][1] == {'lmpc:trigger.kappa': 2.0, 'lmpc:lmpc.state_weights[0]': 1.0}
    assert sum(state == TrialState.COMPLETE for state, _, _ in before.values()) < 3
    stored = {}
    for name in os.listdir(store):
        with open(os.path.join(store, name), 'rb') as stream:
            stored[name] = stream.read()

    assert main(['--spec', spec, '--workers', '1', '--out', out]) == 0
    trials = journal_study(out).trials
    for number, (state, params, value) in before.items():    # the same study, continued
        if state == TrialState.COMPLETE:
            assert trials[number].value == value and trials[number].params == params
    interrupted = [t for t in trials if t.state == TrialState.FAIL]
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    assert len(complete) == 3 and len(trials) == 3 + len(interrupted)
    for trial in interrupted:                  # queued again and run, from the stored runs
        again = next(t for t in complete if t.number > trial.number
                     and t.params == trial.params)
        assert again.user_attrs['executed'] < 2
    for name, content in stored.items():
        with open(os.path.join(store, name), 'rb') as stream:
            assert stream.read() == content, 'a finished run was run again'

    with open(os.path.join(out, 'best_overrides.yaml'), encoding='utf-8') as stream:
        entry = yaml.safe_load(stream)
    best = min(complete, key=lambda t: t.value)
    assert entry['name'] == 'lmpc-triggered-tuned'
    assert entry['overrides']['lmpc']['controller'] == 'lmpc-triggered'
    assert entry['overrides']['lmpc']['trigger.kappa'] == pytest.approx(
        best.params['lmpc:trigger.kappa'], rel=1e-3)
    assert entry['overrides']['lmpc']['lmpc.state_weights'][1:] == [1.0, 1.0]
    with open(os.path.join(out, 'tuning.json'), encoding='utf-8') as stream:
        report = json.load(stream)
    assert report['trials_counted'] == 3 and report['best_trial'] == best.number
    held = {(c['family'], c['controller']): c for c in report['held_out_cells']}
    assert set(held) == {('model-mismatch', 'lmpc-triggered'),
                         ('model-mismatch', 'lmpc-triggered-tuned')}
    assert all(c['runs'] == 1 and c['failed'] == 0 for c in held.values())
    for name in ('optimisation_history.png', 'parameter_importances.png',
                 os.path.join('held-out', 'summary.md')):
        assert os.path.getsize(os.path.join(out, name)) > 1000

    # A larger budget continues the same study: one more trial, nothing else run again.
    assert main(['--spec', spec, '--workers', '1', '--out', out, '--trials', '4']) == 0
    assert len([t for t in journal_study(out).trials if t.state == TrialState.COMPLETE]) == 4


@pytest.mark.slow   # loads the robustness campaign
def test_the_tuned_entries_held_out_runs_are_the_robustness_campaigns():
    """docs/tuning.md compares tuned and default controllers on held-out seeds: each shipped
    spec's held-out runs, of the default and of the `-tuned` entry of robustness.yaml, are
    that campaign's own runs, key for key, and no training run is."""
    from wmr_dualloop.campaign.spec import load_campaign
    robustness = load_campaign(os.path.join(REPO, 'config', 'campaigns', 'robustness.yaml'))
    keys = {(r.family, r.controller, r.seed): r.key for r in robustness.runs}
    entries = {c['name']: c['overrides'] for c in yaml.safe_load(open(os.path.join(
        REPO, 'config', 'campaigns', 'robustness.yaml'), encoding='utf-8'))['controllers']}
    directory = os.path.join(REPO, 'config', 'tuning')
    tuned = 0
    for name in sorted(os.listdir(directory)):
        spec = load_tuning(os.path.join(directory, name))
        controllers = {spec.controller: spec.overrides()}
        if f'{spec.controller}-tuned' in entries:
            controllers[f'{spec.controller}-tuned'] = entries[f'{spec.controller}-tuned']
            tuned += 1
        for run in spec.campaign(spec.held_out, controllers).runs:
            assert run.key == keys[(run.family, run.controller, run.seed)]
        assert spec.training.first_seed > max(seed for _, _, seed in keys)
    assert tuned >= 1
