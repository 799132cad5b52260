"""The tuning's Optuna study: trials run as campaigns on Dask, a journal file to resume from.

The study (TPE sampler seeded by the spec, minimising :mod:`.objective`'s J) lives in
``DIR/study.journal`` (Optuna's ``JournalFileBackend``: an append-only log, safe to cut off
mid-write), under the spec's name. Each trial suggests every dimension, then runs the
controller with those values on the training seeds of every family as one campaign
(:func:`wmr_dualloop.campaign.runner.run_campaign`, its runs in parallel on the cluster,
each result stored in ``DIR/runs`` as it arrives) and reports J. The first trial of a new
study is the controller's own configuration, when it lies within the ranges, so the best is
never worse than the defaults on the training set.

Resuming: a trial that an interruption left running (Ctrl-C, SIGTERM, a killed process) is
closed as failed and its values are queued again; its finished runs come from the store, so
it costs only the runs it had not finished. A configuration the loader refuses (values that
do not fit together, e.g. a control horizon past the prediction horizon) fails its trial
with the loader's message, and counts towards the budget; an interrupted trial does not.
"""

import os
import time
import warnings

import optuna
from optuna.storages.journal import JournalFileBackend, JournalStorage
from optuna.trial import TrialState

from ..campaign.runner import run_campaign
from ..core.errors import ConfigError
from .objective import evaluate

JOURNAL = 'study.journal'
REFUSED = 'refused'        # user attribute of a trial whose configuration was refused


class LostRuns(RuntimeError):
    """Some runs of a trial got no result (their worker died or could not run them)."""


def open_study(spec, out_dir):
    """The spec's study in ``out_dir`` (created, or loaded to continue), with the trials an
    interruption left running closed and queued again."""
    os.makedirs(out_dir, exist_ok=True)
    storage = JournalStorage(JournalFileBackend(os.path.join(out_dir, JOURNAL)))
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        study_name=spec.name, storage=storage, direction='minimize', load_if_exists=True,
        sampler=optuna.samplers.TPESampler(seed=spec.sampler_seed))
    trials = study.get_trials(deepcopy=False)
    for trial in trials:
        if trial.state == TrialState.RUNNING:
            study.enqueue_trial(trial.params)
            study.tell(trial.number, state=TrialState.FAIL)
    if not trials:
        defaults = spec.defaults()
        if defaults is not None:
            study.enqueue_trial(defaults)
    return study


def counted(study):
    """The trials that count towards the budget: complete, or refused."""
    return [t for t in study.get_trials(deepcopy=False)
            if t.state == TrialState.COMPLETE
            or (t.state == TrialState.FAIL and REFUSED in t.user_attrs)]


def _suggest(trial, dimension):
    if dimension.choice:
        return trial.suggest_categorical(dimension.name, list(dimension.choice))
    if dimension.integer:
        return trial.suggest_int(dimension.name, dimension.low, dimension.high,
                                 log=dimension.log)
    return trial.suggest_float(dimension.name, dimension.low, dimension.high, log=dimension.log)


def run_trial(spec, study, client, out_dir):
    """Ask, run and tell one trial; return it (its value is None when it was refused)."""
    trial = study.ask()
    chosen = {d.name: _suggest(trial, d) for d in spec.dimensions}
    try:
        campaign = spec.campaign(spec.training, {spec.controller: spec.overrides(chosen)})
    except ConfigError as exc:
        trial.set_user_attr(REFUSED, str(exc))
        study.tell(trial, state=TrialState.FAIL)
        return study.get_trials(deepcopy=False)[trial.number]
    outcome = run_campaign(campaign, out_dir, client, progress=False)
    if outcome.lost:
        raise LostRuns(next(r['error'] for r in outcome.rows if r['status'] == 'lost'))
    result = evaluate(spec.objective, campaign.runs, outcome.rows, campaign.bounds)
    for key in ('statistic', 'failed', 'torque_bound', 'runs'):
        trial.set_user_attr(key, result[key])
    trial.set_user_attr('executed', outcome.executed)
    study.tell(trial, result['value'])
    return study.get_trials(deepcopy=False)[trial.number]


def optimise(spec, study, client, out_dir, trials, bar=None):
    """Run trials until ``trials`` count; return ``(trials run, wall time [s])``. ``bar``, a
    tqdm bar, is advanced per counted trial and shows the best value."""
    ran, started = 0, time.perf_counter()
    while len(counted(study)) < trials:
        run_trial(spec, study, client, out_dir)
        ran += 1
        best = best_trial(study)
        if bar is not None:
            if best is not None:
                bar.set_postfix(best=f'{best.value:.4g}', trial=best.number, refresh=False)
            bar.update()
    return ran, time.perf_counter() - started


def best_trial(study):
    """The complete trial of the lowest value, None before the first."""
    complete = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    return min(complete, key=lambda t: t.value) if complete else None


def write_plots(study, out_dir):
    """The optimisation history and the parameter importances (fANOVA) as PNGs beside the
    results; returns the paths written and, for a plot that cannot be drawn (too few
    complete trials), why."""
    from optuna.visualization import matplotlib as plots
    from ..analysis.figures import plt, save
    written, notes = [], []
    for name, draw in (('optimisation_history.png', plots.plot_optimization_history),
                       ('parameter_importances.png', plots.plot_param_importances)):
        try:
            with warnings.catch_warnings():    # Optuna's matplotlib plots are "experimental"
                warnings.simplefilter('ignore', optuna.exceptions.ExperimentalWarning)
                ax = draw(study)
        except (ValueError, RuntimeError) as exc:
            notes.append(f'{name}: {exc}')
            plt.close('all')
            continue
        written.append(save(ax.figure, out_dir, name))
    return written, notes
