"""A trial's number: a robust statistic of its runs' metric, plus penalties.

Over the trial's distinct runs (a family without random parameters is one run, whatever the
seeds)::

    J = S + P_f n_failed + P_tau n_torque

``S`` is the spec's statistic (median, mean, max or a percentile) of the metric ``m`` over the
runs where it is finite (0 when none is): over all runs pooled (``across_families: pooled``),
or per family and then the geometric mean of the families' (``geometric_mean``: each family
weighs the same whatever its errors' scale, and a relative gain counts the same in every
family; a family without a finite value is left out). ``n_failed`` counts the runs that fail
by the campaign's criteria (:mod:`wmr_dualloop.campaign.summary`: never converged, above a
bound, non-finite, raised), ``n_torque`` the runs whose peak wheel torque reaches the torque
bound (the spec's, or the run's own ``force.torque_limit``: a loop pinned at its
saturation), and ``P_f``, ``P_tau`` are the spec's penalties in the metric's units.
"""

import math

import numpy as np

from ..campaign.summary import annotate

TORQUE = 'max_abs_torque_nm'


def _statistic(name, values):
    if not values:
        return 0.0
    if name == 'median':
        return float(np.median(values))
    if name == 'mean':
        return float(np.mean(values))
    if name == 'max':
        return float(np.max(values))
    return float(np.percentile(values, int(name[1:])))


def evaluate(objective, runs, rows, bounds):
    """``{'value': J, 'statistic': S, 'failed': n_failed, 'torque_bound': n_torque,
    'runs': distinct runs}`` of ``rows`` (the campaign's rows of ``runs``, in the same order)
    under the campaign's failure ``bounds``."""
    distinct = {}
    for run, row in zip(runs, annotate(rows, bounds)):
        distinct.setdefault(run.key, (run, row))
    values, failed, torque = {}, 0, 0
    for run, row in distinct.values():
        metric = row.get(objective.metric)
        family = values.setdefault(run.family, [])
        if metric is not None and math.isfinite(metric):
            family.append(metric)
        failed += row['failed']
        bound = run.config.force.torque_limit if objective.torque_bound is None \
            else objective.torque_bound
        peak = row.get(TORQUE)
        torque += peak is not None and math.isfinite(peak) and peak >= bound * (1.0 - 1e-9)
    if objective.across_families == 'pooled':
        statistic = _statistic(objective.statistic, [v for f in values.values() for v in f])
    else:
        logs = [math.log(max(_statistic(objective.statistic, f), 1e-300))
                for f in values.values() if f]
        statistic = math.exp(sum(logs) / len(logs)) if logs else 0.0
    value = statistic + objective.failed_run_penalty * failed \
        + objective.torque_bound_penalty * torque
    return {'value': value, 'statistic': statistic, 'failed': failed, 'torque_bound': torque,
            'runs': len(distinct)}
