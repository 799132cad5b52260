"""``wmr-campaign``: every controller under every scenario family, many seeds, with statistics.

    wmr-campaign --spec FILE [--workers N | --scheduler tcp://HOST:PORT] --out DIR

Reads the campaign spec (format: :mod:`wmr_dualloop.campaign.spec`, docs/campaigns.md),
checks it and the configuration of every run, then runs every run headless on Dask
distributed: a local cluster of ``--workers`` processes (default: the machine's cores) or
the user's scheduler at ``--scheduler``. Writes under ``DIR``:

- ``runs/<key>.json``: each finished run's result, kept under the hash of what its
  configuration changes from the defaults, its seed, duration and the results version of the
  code; running the same command again resumes an interrupted campaign and never repeats a
  finished run (results of another results version are not reused, and it says so);
- ``runs.parquet``: one row per run (family, controller, seed, drawn parameters, overrides,
  full configuration, status and error, failure criteria met, every metric of
  ``wmr-experiment``, wall time, worker host, process id and address);
- ``summary.md`` and ``summary.json``: per family and controller, the median, p95 and max of
  the RMS and peak position errors, the median convergence time and the failure rate, with
  the failure criteria stated;
- ``campaign_boxplots.png`` and ``campaign_error_distributions.png``.

Ctrl-C (SIGINT) or SIGTERM stops the campaign cleanly: the runs in progress are cancelled,
the finished ones stay stored. Exit status: 0 when every run has a result (failed runs
included), 1 when some runs got no result because their worker died or could not run them
(the same command runs them again), 2 for a bad spec, 130 when interrupted.
"""

import argparse
import os
import signal
import sys

from ..campaign import figures
from ..campaign.runner import dask_client, run_campaign
from ..campaign.spec import load_campaign
from ..campaign.store import RESULTS_VERSION, RunStore, write_parquet
from ..campaign.summary import (annotate, criteria_text, markdown, ranking, ranking_markdown,
                                summarize)
from ..core.errors import WmrError
from .report import write_json


def write_report(campaign, outcome, out_dir, cluster):
    """Write the table, the summary and the figures; return the summary markdown."""
    rows = annotate(outcome.rows, campaign.bounds)
    write_parquet(rows, os.path.join(out_dir, 'runs.parquet'))
    cells = summarize(rows, campaign.families, campaign.controllers)
    text = markdown(cells, campaign.bounds)
    text += ('\nMedian RMS position error [mm] of each cell, and its ratio to the lowest of '
             'its family (the lowest in bold):\n\n' + ranking_markdown(cells))
    with open(os.path.join(out_dir, 'summary.md'), 'w', encoding='utf-8') as stream:
        stream.write(f'# Campaign {os.path.basename(campaign.path)}\n\n{text}')
    write_json(os.path.join(out_dir, 'summary.json'), {
        'spec': os.path.abspath(campaign.path), 'parameter_file': campaign.parameter_file,
        'duration_s': campaign.duration, 'cluster': cluster, 'runs': len(rows),
        'distinct_runs': len({r['key'] for r in rows}), 'executed': outcome.executed,
        'reused': outcome.reused, 'lost': outcome.lost, 'wall_time_s': outcome.wall_time_s,
        'failure_bounds': campaign.bounds, 'failure_criteria': criteria_text(campaign.bounds),
        'cells': cells, 'ranking': ranking(cells)})
    figures.boxplots(rows, campaign.families, campaign.controllers, out_dir)
    figures.error_distributions(rows, campaign.families, campaign.controllers, out_dir)
    return text


def interrupt(signum, frame):
    """SIGTERM handler: stop as Ctrl-C does (what is finished stays stored)."""
    raise KeyboardInterrupt


def add_cluster_arguments(parser):
    """``--workers N`` or ``--scheduler ADDR``: where the runs go."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int, help='local worker processes (default: cores)')
    where.add_argument('--scheduler', help='address of your Dask scheduler, tcp://host:port')


def check_cluster_arguments(parser, args):
    """Refuse a worker count below one (the parser's error: exit 2)."""
    if args.workers is not None and args.workers < 1:
        parser.error('--workers must be at least 1')


def cluster_name(client, scheduler):
    """How the cluster is named in the output: the scheduler's address, or the local
    workers' count."""
    return scheduler or f'local, {len(client.scheduler_info()["workers"])} workers'


def main(argv=None):
    """Entry point of ``wmr-campaign``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--spec', required=True, help='campaign spec (config/campaigns/*.yaml)')
    add_cluster_arguments(parser)
    parser.add_argument('--out', required=True, help='output directory')
    args = parser.parse_args(argv)
    check_cluster_arguments(parser, args)
    try:
        campaign = load_campaign(args.spec)
    except WmrError as exc:
        print(f'wmr-campaign: {exc}', file=sys.stderr)
        return 2
    distinct = len({run.key for run in campaign.runs})
    print(f'{len(campaign.runs)} runs ({distinct} distinct), {len(campaign.families)} '
          f'families x {len(campaign.controllers)} controllers')
    os.makedirs(args.out, exist_ok=True)
    _say_if_outdated(RunStore(os.path.join(args.out, 'runs')))
    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        with dask_client(args.workers, args.scheduler) as client:
            cluster = cluster_name(client, args.scheduler)
            print(f'cluster: {cluster}')
            outcome = run_campaign(campaign, args.out, client)
    except KeyboardInterrupt:
        done = len({run.key for run in campaign.runs} & RunStore(
            os.path.join(args.out, 'runs')).keys())
        print(f'wmr-campaign: interrupted with {done} of {distinct} runs finished; the same '
              'command resumes', file=sys.stderr)
        return 130
    except OSError as exc:    # the scheduler cannot be reached, the output cannot be written
        print(f'wmr-campaign: {exc}', file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(write_report(campaign, outcome, args.out, cluster))
    print(f'executed {outcome.executed}, reused {outcome.reused}, lost {outcome.lost} in '
          f'{outcome.wall_time_s:.1f} s; wrote {args.out}')
    if outcome.lost:
        error = next(row['error'] for row in outcome.rows if row['status'] == 'lost')
        print(f'wmr-campaign: {outcome.lost} runs got no result (their worker died or could '
              f'not run them: {error}); the same command runs them again', file=sys.stderr)
        return 1
    return 0


def _say_if_outdated(store):
    """Say that the store's results of another results version will not be reused."""
    others = store.other_versions()
    if others:
        held = ', '.join(f'{count} of results version {version}' if version is not None
                         else f'{count} written before results carried a version'
                         for version, count in sorted(others.items(), key=str))
        print(f'wmr-campaign: {store.directory} holds results this code does not reuse '
              f'({held}; this code computes results version {RESULTS_VERSION}): their runs '
              'run again', file=sys.stderr)


if __name__ == '__main__':
    sys.exit(main())
