"""``wmr-analyze``: the metrics and figures of recorded runs, from their MCAP files alone.

    wmr-analyze run.mcap [--out DIR] [--json FILE]          one run: as wmr-experiment prints
    wmr-analyze a.mcap b.mcap ... [--out DIR] [--json FILE] runs overlaid, labelled by file,
                                                            with a side-by-side metrics table
    wmr-analyze --recover broken.mcap fixed.mcap            finish a file left by a killed
                                                            recorder (complete chunks kept)

The metrics (same keys as ``wmr-experiment``) and figures (Figs. 5-16 and 18) come from the
recorded topics; Fig. 17 and the constraint lines need the run's configuration, which the
recorder stores when given one (``config`` parameter, ``wmr-launch --record``); ``--config``
supplies or overrides it. Exit code 2 and one line on stderr for a file that is not MCAP, is
unfinished, or lacks a topic. Odometry stamps that some topic does not answer in the middle of
a run (a node that was down and restarted) are left out with a note on stderr, as are
malformed messages (counted). The nodes' ``/diagnostics`` follow the metrics as a timeline of
level changes (and under ``diagnostics`` in the JSON), then, per stamped topic, the samples,
the first and last stamp, the period and the samples missed in gaps: the recorder's account
(``samples`` in the JSON), or one counted from the file's stamps when it has none.
"""

import argparse
import os
import sys

from ..analysis.diagnostics import format_rows
from ..analysis.recorded import analyse as analyse_recording
from ..core.errors import WmrError
from ..recording.reader import RecordingReadError
from ..recording.samples import format_samples
from .report import format_metrics, write_json

PROG = 'wmr-analyze'


def _note(text):
    sys.stderr.write(f'{PROG}: {text}\n')


def analyse(path, label=None, namespace=None, config_path=None):
    """:func:`wmr_dualloop.analysis.recorded.analyse`, its notes on stderr."""
    return analyse_recording(path, label, namespace, config_path, note=_note)


def _labels(paths):
    stems = [os.path.splitext(os.path.basename(p))[0] for p in paths]
    return stems if len(set(stems)) == len(stems) else [os.path.normpath(p) for p in paths]


def write_run_figures(runs, out_dir):
    """Write the trace figures of ``runs`` overlaid, and Fig. 17 if a configuration is known.

    Return ``(paths, notes)``.
    """
    from ..analysis import figures
    config = next((r.config for r in runs if r.config is not None), None)
    notes = []
    if config is None:
        nan = float('nan')
        bounds, limit = (nan, nan), nan
        notes.append('no configuration recorded: Fig. 17 and the constraint lines are left '
                     'out (pass --config FILE)')
    else:
        bounds, limit = config.motion.lmpc.velocity_bounds, config.force.torque_limit
    series = [(r.label, r.trace) for r in runs]
    paths = figures.trace_figures(series, out_dir, bounds, limit)
    if config is not None:
        path, _ = figures.laguerre_cost_sweep(config.motion.lmpc, config.timing.outer_period,
                                              *figures.initial_window(config), out_dir)
        paths.append(path)
    return paths, notes


def recover_file(source, destination):
    """``--recover``: print what was kept; return the exit code."""
    from ..recording.recover import recover
    result = recover(source, destination)
    span = (result.last_time - result.first_time) * 1e-9 if result.messages else 0.0
    state = 'the input was complete' if result.complete else f'stopped at: {result.stopped_at}'
    print(f'{destination}: {result.messages} messages over {span:.3f} s on '
          f'{len(result.topics)} topics recovered ({state})')
    for topic, count in sorted(result.topics.items()):
        print(f'  {topic}: {count}')
    return 0


def main(argv=None):
    """Entry point of ``wmr-analyze``."""
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument('files', nargs='+', metavar='FILE.mcap', help='recordings')
    parser.add_argument('--recover', action='store_true',
                        help='finish an unfinished recording: FILES are BROKEN FIXED')
    parser.add_argument('--out', help='directory for the PNG figures')
    parser.add_argument('--json', help='write the metrics to this JSON file')
    parser.add_argument('--namespace', help='namespace of the recorded graph (default: as '
                        'recorded)')
    parser.add_argument('--config', help='ROS parameter file of the run(s) (default: the one '
                        'stored in the recording)')
    args = parser.parse_args(argv)
    try:
        if args.recover:
            if len(args.files) != 2:
                parser.error('--recover takes two files: BROKEN.mcap FIXED.mcap')
            return recover_file(*args.files)
        labels = _labels(args.files)
        runs = [analyse(path, label, args.namespace, args.config)
                for path, label in zip(args.files, labels)]
    except (RecordingReadError, WmrError) as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 2
    if len(runs) == 1:
        print(format_metrics(runs[0].metrics))
        print(format_rows(runs[0].health))
        print(format_samples(runs[0].samples))
        payload = dict(runs[0].metrics, diagnostics=runs[0].health, samples=runs[0].samples)
    else:
        columns = {r.label: r.metrics for r in runs}
        print(format_metrics(None, columns))
        for run in runs:
            print(format_rows(run.health, f'{run.label} diagnostics'))
            print(f'{run.label} samples:\n{format_samples(run.samples)}')
        payload = {r.label: dict(r.metrics, diagnostics=r.health, samples=r.samples)
                   for r in runs}
    if args.json:
        write_json(args.json, payload)
    if args.out:
        try:
            paths, notes = write_run_figures(runs, args.out)
        except (OSError, WmrError) as exc:
            print(f'{PROG}: cannot write figures to {args.out}: {exc}', file=sys.stderr)
            return 2
        for note in notes:
            print(f'note: {note}')
        for path in paths:
            print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
