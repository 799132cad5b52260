"""``wmr-campaign-bench``: what a campaign costs per run, against one headless run.

    wmr-campaign-bench [--config config/paper.yaml] [--runs 40] [--duration 60] [--json FILE]
                       [--reference REV]

Measured side by side in one process, on the machine as it is:

1. one headless run of the parameter file's scenario (``run_experiment`` and
   ``compute_metrics``, what ``wmr-experiment`` times), three times before the campaigns and
   three times after: the median of the six is "one headless run"; with ``--reference REV``
   it is instead the paper scenario's ``run_experiment`` at git revision REV, in a fresh
   interpreter each (:mod:`.speed`), so that the campaign is set against the older code;
2. a campaign of ``--runs`` runs (lmpc-triggered, the true mass and inertia drawn from
   ``nominal * U(0.8, 1.2)``) on a local cluster of 1 worker, then of 2 workers, each into a
   fresh store so that nothing is reused: the time from the first submission to the last
   result (T1, T2), and the median wall time of a run inside its worker (what the run itself
   cost there, without Dask); the cluster's start with the workers' imports is timed apart;
3. the scaling efficiency ``T1 / (2 T2)`` (issue 12 asks >= 0.8) and a 1000-run campaign on 2
   workers extrapolated from T2 (plus the start), against 200 times one
   headless run (issue 12: 3 times faster per run and 2 workers at 0.8 efficiency).

Wall times are only as quiet as the machine (the load average before and after is printed),
so the CPU times of the same runs (headless, and inside the workers, Dask's threads
included) give a load-independent estimate too: 1000 runs of the workers' CPU time on 2
workers at efficiency 0.8, against 200 times a headless run's CPU time.
"""

import argparse
import contextlib
import importlib
import os
import sys
import tempfile
import time

import numpy as np

from ..campaign.runner import dask_client, run_campaign
from ..campaign.spec import campaign_from_mapping
from ..core.config import load_experiment_config
from ..core.metrics import compute_metrics
from ..core.qp import available_solvers
from ..core.simulation import run_experiment
from .options import add_config_argument, add_duration_argument
from .report import write_json
from .speed import reference_tree, timed_run

BOUND_RUNS = 1000
BOUND_FACTOR = 200.0
BOUND_EFFICIENCY = 0.8


def headless_times(config, duration, repeats=3):
    """``(wall, cpu)`` times [s] of ``repeats`` headless runs in this process."""
    times = []
    for _ in range(repeats):
        started, cpu = time.perf_counter(), time.process_time()
        compute_metrics(run_experiment(config, duration))
        times.append((time.perf_counter() - started, time.process_time() - cpu))
    return times


def bench_campaign(parameter_file, runs, duration):
    """The benchmark's campaign: one controller, one model-mismatch family, ``runs`` seeds."""
    mismatch = {'relative_uniform': [0.8, 1.2]}
    document = {
        'parameter_file': os.path.abspath(parameter_file), 'duration': duration,
        'runs_per_cell': runs,
        'controllers': [{'name': 'lmpc-triggered',
                         'overrides': {'lmpc': {'controller': 'lmpc-triggered'}}}],
        'families': [{'name': 'model-mismatch',
                      'parameters': {'plant_sim': {'plant.model.mass': mismatch,
                                                   'plant.model.inertia': mismatch}}}]}
    return campaign_from_mapping(document, 'campaign bench', os.getcwd())


def warm_up():
    """What a worker imports before its first run: the runner, and the QP backends, which
    :mod:`..core.qp` imports on first use (0.3 s here): paid once per worker, they belong to
    the cluster's start, not to the runs a 1000-run campaign is extrapolated from."""
    importlib.import_module('wmr_dualloop.campaign.runner')
    available_solvers()


def campaign_times(campaign, workers):
    """``(start, wall, median wall, median CPU time of a run in its worker)`` [s] of the
    campaign on a new local cluster, into a fresh store."""
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        with dask_client(workers) as client:
            client.run(warm_up)
            start = time.perf_counter() - started
            outcome = run_campaign(campaign, out, client)
    failed = [row for row in outcome.rows if row['status'] != 'ok']
    if failed:
        raise RuntimeError(f'{len(failed)} bench runs failed: {failed[0]["error"]}')
    return (start, outcome.wall_time_s,
            float(np.median([r['run_wall_time_s'] for r in outcome.rows])),
            float(np.median([r['run_cpu_time_s'] for r in outcome.rows])))


def measure(parameter_file, runs, duration, reference=None):
    """Every figure of the benchmark, as a dict; "one headless run" is the current code's,
    or with ``reference`` (a git revision) that revision's paper scenario (:mod:`.speed`)."""
    load_before = os.getloadavg()
    config = load_experiment_config(parameter_file)
    with contextlib.ExitStack() as stack:
        tree = stack.enter_context(reference_tree(reference)) if reference else None

        def one_run_times():
            if tree is None:
                return headless_times(config, duration)
            return [timed_run(tree, duration) for _ in range(3)]
        before = one_run_times()
        campaign = bench_campaign(parameter_file, runs, duration)
        start1, wall1, task1, cpu1 = campaign_times(campaign, 1)
        start2, wall2, task2, cpu2 = campaign_times(campaign, 2)
        after = one_run_times()
    one_run = float(np.median([wall for wall, _ in before + after]))
    one_run_cpu = float(np.median([cpu for _, cpu in before + after]))
    projected = BOUND_RUNS * wall2 / runs + start2
    return {
        'reference_revision': reference,
        'duration_s': duration, 'runs': runs, 'cpu_count': os.cpu_count(),
        'load_average_before': list(load_before), 'load_average_after': list(os.getloadavg()),
        'headless_run_before_s': [wall for wall, _ in before],
        'headless_run_after_s': [wall for wall, _ in after],
        'headless_run_median_s': one_run, 'headless_run_cpu_median_s': one_run_cpu,
        'run_in_worker_median_1_worker_s': task1, 'run_in_worker_median_2_workers_s': task2,
        'run_in_worker_cpu_median_1_worker_s': cpu1,
        'run_in_worker_cpu_median_2_workers_s': cpu2,
        'campaign_1_worker_s': wall1, 'campaign_2_workers_s': wall2,
        'cluster_start_1_worker_s': start1, 'cluster_start_2_workers_s': start2,
        'per_run_1_worker_s': wall1 / runs, 'per_run_2_workers_s': wall2 / runs,
        'scaling_efficiency': wall1 / (2.0 * wall2),
        'projected_1000_runs_2_workers_s': projected,
        'bound_1000_runs_s': BOUND_FACTOR * one_run,
        'projected_over_bound': projected / (BOUND_FACTOR * one_run),
        'cpu_projected_over_bound': BOUND_RUNS * cpu2 / (2 * BOUND_EFFICIENCY)
        / (BOUND_FACTOR * one_run_cpu)}


def _seconds(values):
    return ', '.join(f'{v:.3f}' for v in values) + ' s'


def report(figures):
    """The figures in words."""
    f = figures
    efficiency = f['scaling_efficiency']
    ratio = f['projected_over_bound']
    return '\n'.join([
        f'one headless {f["duration_s"]:g} s run: median {f["headless_run_median_s"]:.3f} s; '
        f'before {_seconds(f["headless_run_before_s"])}, after '
        f'{_seconds(f["headless_run_after_s"])}',
        f'campaign of {f["runs"]} runs: 1 worker {f["campaign_1_worker_s"]:.1f} s '
        f'({f["per_run_1_worker_s"]:.3f} s/run), 2 workers {f["campaign_2_workers_s"]:.1f} s '
        f'({f["per_run_2_workers_s"]:.3f} s/run); a run inside its worker (median) '
        f'{f["run_in_worker_median_1_worker_s"]:.3f} s / '
        f'{f["run_in_worker_median_2_workers_s"]:.3f} s; cluster start '
        f'{f["cluster_start_1_worker_s"]:.1f} s / {f["cluster_start_2_workers_s"]:.1f} s',
        f'scaling efficiency 1 -> 2 workers T1 / (2 T2): {efficiency:.2f} (bound >= '
        f'{BOUND_EFFICIENCY:g}: {"met" if efficiency >= BOUND_EFFICIENCY else "missed"})',
        f'{BOUND_RUNS} runs on 2 workers, extrapolated: '
        f'{f["projected_1000_runs_2_workers_s"]:.0f} s = '
        f'{f["projected_1000_runs_2_workers_s"] / f["headless_run_median_s"]:.0f} x one '
        f'headless run (bound <= {BOUND_FACTOR:g} x = {f["bound_1000_runs_s"]:.0f} s: '
        + ('met' if ratio <= 1.0 else f'missed by {ratio:.2f} x') + ')',
        f'CPU time: one headless run {f["headless_run_cpu_median_s"]:.3f} s, a run inside its '
        f'worker {f["run_in_worker_cpu_median_1_worker_s"]:.3f} s / '
        f'{f["run_in_worker_cpu_median_2_workers_s"]:.3f} s: {BOUND_RUNS} such runs on 2 '
        f'workers at efficiency {BOUND_EFFICIENCY:g} = '
        f'{f["cpu_projected_over_bound"]:.2f} x the bound (load-independent estimate)',
        f'load average before {", ".join(f"{v:.2f}" for v in f["load_average_before"])}, '
        f'after {", ".join(f"{v:.2f}" for v in f["load_average_after"])} '
        f'({f["cpu_count"]} cores)'])


def main(argv=None):
    """Entry point of ``wmr-campaign-bench``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_config_argument(parser)
    parser.add_argument('--runs', type=int, default=40, help='runs per campaign')
    add_duration_argument(parser)
    parser.add_argument('--json', help='write the figures to this JSON file')
    parser.add_argument('--reference', metavar='REV', help='git revision whose headless run '
                        'is "one headless run" (default: the current code\'s)')
    args = parser.parse_args(argv)
    figures = measure(args.config, args.runs, args.duration, args.reference)
    print(report(figures))
    if args.json:
        write_json(args.json, figures)
    return 0


if __name__ == '__main__':
    sys.exit(main())
