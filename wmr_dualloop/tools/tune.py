"""``wmr-tune``: tune one controller's parameters on a campaign's families, with Optuna.

    wmr-tune --spec config/tuning/NAME.yaml [--workers N | --scheduler tcp://HOST:PORT]
             --out DIR [--trials N]

Reads the tuning spec (format: :mod:`wmr_dualloop.tuning.spec`, docs/tuning.md), then runs
trials until the spec's ``trials`` (or ``--trials``) count: each one a campaign of the
controller with the trial's values on the training seeds of the spec's families, on Dask
(a local cluster of ``--workers`` processes, default the machine's cores, or the user's
scheduler), judged by the spec's objective. Then it evaluates the best values against the
controller's own on the held-out seeds. Writes under ``DIR``:

- ``study.journal``: the Optuna study; the same command continues it (an interrupted trial
  is run again, its finished runs reused from ``runs/``), a larger ``--trials`` extends it;
- ``best_overrides.yaml``: the best values as a campaign controller entry
  (``<controller>-tuned``, the controller's overrides with the tuned parameters, 4
  significant digits);
- ``held-out/``: the campaign report (``summary.md``, ``runs.parquet``, figures) of the
  controller and ``<controller>-tuned`` on the held-out seeds;
- ``tuning.md``, ``tuning.json``: the best trial, the defaults' trial, the held-out
  comparison per family, the trials run and their rate;
- ``optimisation_history.png``, ``parameter_importances.png``.

Ctrl-C (SIGINT) or SIGTERM stops cleanly; the same command resumes. Exit status: 0 done, 1
when runs got no result (their worker died or could not run them), 2 for a bad spec, 130
when interrupted.
"""

import argparse
import json
import math
import os
import signal
import sys

import yaml
from tqdm import tqdm

from ..campaign.runner import dask_client, run_campaign
from ..campaign.summary import RMS, annotate, summarize
from ..core.errors import WmrError
from ..tuning.objective import evaluate
from ..tuning.spec import load_tuning
from ..tuning.study import (LostRuns, best_trial, counted, open_study, optimise,
                            write_plots)
from .campaign import (add_cluster_arguments, check_cluster_arguments, cluster_name, interrupt,
                       write_report)
from .report import write_json


def _rounded(value):
    """Floats to 4 significant digits (what a parameter file keeps), lists element-wise."""
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    return float(f'{value:.4g}') if isinstance(value, float) else value


def best_entry(spec, trial):
    """The campaign controller entry of ``trial``'s values: ``{'name', 'overrides'}``."""
    chosen = {name: _rounded(value) for name, value in trial.params.items()}
    return {'name': f'{spec.controller}-tuned', 'overrides': spec.overrides(chosen)}


def _held_out(spec, entry, out_dir, client, cluster):
    """Run the controller and its tuned entry on the held-out seeds; the summary cells."""
    campaign = spec.campaign(spec.held_out, {spec.controller: spec.overrides(),
                                             entry['name']: entry['overrides']})
    directory = os.path.join(out_dir, 'held-out')
    outcome = run_campaign(campaign, directory, client)
    if outcome.lost:
        raise LostRuns(next(r['error'] for r in outcome.rows if r['status'] == 'lost'))
    write_report(campaign, outcome, directory, cluster)
    rows = annotate(outcome.rows, campaign.bounds)
    cells = summarize(rows, campaign.families, campaign.controllers)
    objective = {}
    for name in campaign.controllers:
        pairs = [(run, row) for run, row in zip(campaign.runs, rows) if run.controller == name]
        objective[name] = evaluate(spec.objective, *zip(*pairs), campaign.bounds)
    return cells, objective


def _mm(value):
    return 'nan' if value is None or not math.isfinite(value) else f'{value * 1e3:.3f}'


def report(spec, study, entry, held_out, rate, cluster):
    """The ``tuning.md`` text and the ``tuning.json`` document."""
    trials = study.get_trials(deepcopy=False)
    best = best_trial(study)
    first = trials[0] if trials and trials[0].state.name == 'COMPLETE' else None
    defaults = spec.defaults()
    cells, objective = held_out
    tuned = entry['name']
    lines = [f'# Tuning {spec.name}: {spec.controller}', '',
             f'Spec `{spec.path}`, campaign `{spec.campaign_path}`; families '
             f'{", ".join(spec.families)}; training seeds {spec.training.first_seed}-'
             f'{spec.training.first_seed + spec.training.runs - 1} ({spec.training.duration:g} '
             f's), held-out seeds {spec.held_out.first_seed}-'
             f'{spec.held_out.first_seed + spec.held_out.runs - 1} '
             f'({spec.held_out.duration:g} s); objective: {spec.objective.statistic} of '
             f'{spec.objective.metric} ({spec.objective.across_families} across families) + '
             f'{spec.objective.failed_run_penalty:g} per failed run '
             f'+ {spec.objective.torque_bound_penalty:g} per run at the torque bound.', '',
             f'{len(counted(study))} trials counted of {len(trials)} in the study; this '
             f'command ran {rate["trials"]} in {rate["wall_time_s"]:.1f} s '
             f'({rate["trials_per_minute"]:.2f} per minute, cluster: {cluster}).', '',
             f'Best: trial {best.number}, J = {best.value:.6g} on the training seeds'
             + (f' (the defaults, trial 0: J = {first.value:.6g})' if first and defaults else '')
             + '.', '',
             '| parameter | default | tuned |', '| --- | ---: | ---: |']
    for name, value in best.params.items():
        default = defaults.get(name) if defaults else None
        lines.append(f'| {name} | {default if default is not None else "-"} '
                     f'| {_rounded(value)} |')
    lines += ['', f'Held-out seeds: median / p95 RMS position error [mm], failed runs, '
              f'`{spec.controller}` (default) against `{tuned}`:', '',
              '| family | default | tuned | failed default / tuned |',
              '| --- | ---: | ---: | ---: |']
    by = {(c['family'], c['controller']): c for c in cells}
    for family in spec.families:
        d, t = by[(family, spec.controller)], by[(family, tuned)]
        lines.append(f'| {family} | {_mm(d[RMS]["median"])} / {_mm(d[RMS]["p95"])} '
                     f'| {_mm(t[RMS]["median"])} / {_mm(t[RMS]["p95"])} '
                     f'| {d["failed"]} / {t["failed"]} |')
    before, after = objective[spec.controller]['value'], objective[tuned]['value']
    lines += ['', f'Objective on the held-out seeds: default {before:.6g}, tuned {after:.6g}.',
              '']
    document = {'spec': os.path.abspath(spec.path), 'controller': spec.controller,
                'families': list(spec.families), 'trials_counted': len(counted(study)),
                'trials_in_study': len(trials), 'best_trial': best.number,
                'best_value': best.value, 'best_params': best.params,
                'best_user_attrs': best.user_attrs, 'defaults': defaults,
                'defaults_value': first.value if first and defaults else None,
                'tuned_entry': entry, 'held_out_cells': cells, 'held_out_objective': objective,
                'rate': rate, 'cluster': cluster}
    return '\n'.join(lines), document


def main(argv=None):
    """Entry point of ``wmr-tune``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--spec', required=True, help='tuning spec (config/tuning/*.yaml)')
    add_cluster_arguments(parser)
    parser.add_argument('--out', required=True, help='output directory (the study lives there)')
    parser.add_argument('--trials', type=int,
                        help='trials that count before stopping (default: the spec\'s)')
    args = parser.parse_args(argv)
    check_cluster_arguments(parser, args)
    if args.trials is not None and args.trials < 1:
        parser.error('--trials must be at least 1')
    try:
        spec = load_tuning(args.spec)
    except WmrError as exc:
        print(f'wmr-tune: {exc}', file=sys.stderr)
        return 2
    trials = args.trials or spec.trials
    study = open_study(spec, args.out)
    print(f'{spec.name}: {spec.controller}, {len(spec.dimensions)} dimensions, '
          f'{len(spec.families)} families x {spec.training.runs} training seeds; '
          f'{len(counted(study))} of {trials} trials done')
    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        with dask_client(args.workers, args.scheduler) as client:
            cluster = cluster_name(client, args.scheduler)
            with tqdm(total=trials, initial=min(len(counted(study)), trials), unit='trial',
                      desc=f'tuning {spec.controller}', disable=None) as bar:
                ran, wall = optimise(spec, study, client, args.out, trials, bar)
            best = best_trial(study)
            if best is None:
                print('wmr-tune: no trial completed (every configuration was refused: see '
                      'study.journal)', file=sys.stderr)
                return 1
            entry = best_entry(spec, best)
            held_out = _held_out(spec, entry, args.out, client, cluster)
    except KeyboardInterrupt:
        print(f'wmr-tune: interrupted with {len(counted(study))} of {trials} trials done; the '
              'same command resumes', file=sys.stderr)
        return 130
    except LostRuns as exc:
        print(f'wmr-tune: runs got no result (their worker died or could not run them: {exc});'
              ' the same command runs them again', file=sys.stderr)
        return 1
    except OSError as exc:
        print(f'wmr-tune: {exc}', file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)
    rate = {'trials': ran, 'wall_time_s': wall,
            'trials_per_minute': 60.0 * ran / wall if wall > 0 else math.nan}
    with open(os.path.join(args.out, 'best_overrides.yaml'), 'w', encoding='utf-8') as stream:
        stream.write(f'# wmr-tune --spec {args.spec}: trial {best.number} of '
                     f'{len(study.get_trials(deepcopy=False))}, J = {best.value:.6g} on the '
                     'training seeds.\n# A controller entry for a campaign spec '
                     '(docs/tuning.md).\n')
        yaml.safe_dump(entry, stream, sort_keys=False, default_flow_style=None, width=95)
    text, document = report(spec, study, entry, held_out, rate, cluster)
    with open(os.path.join(args.out, 'tuning.md'), 'w', encoding='utf-8') as stream:
        stream.write(text)
    write_json(os.path.join(args.out, 'tuning.json'), json.loads(json.dumps(document,
                                                                            default=str)))
    plots, notes = write_plots(study, args.out)
    print(text)
    for note in notes:
        print(f'wmr-tune: no plot {note}', file=sys.stderr)
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
