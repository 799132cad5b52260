"""``wmr-experiment``: the paper's numerical experiment, headless, in numbers and figures.

    wmr-experiment --config config/paper.yaml [--controller lmpc-triggered|lmpc|mpc]
                   [--duration 60] [--out DIR] [--json FILE]
                   [--link-delay S] [--link-jitter S] [--link-loss P] [--link-seed N]
                   [--link-outage START END]

The ``--link-*`` options impair the link into the inner loop as the force controller node's
``link.*`` parameters do (:mod:`.link_options`).
"""

import argparse
import dataclasses
import json
import math
import sys

import numpy as np
from tqdm import tqdm

from ..core.config import load_experiment_config
from ..core.errors import WmrError
from ..core.lmpc import ReferenceWindow
from ..core.metrics import compute_metrics
from ..core.motion_controller import CONTROLLERS
from ..core.simulation import ClosedLoop, initial_state
from .link_options import add_link_arguments, link_overrides

_UNITS = (('_ms', 'ms'), ('_s', 's'), ('_m', 'm'), ('_rad', 'rad'), ('_nm', 'N m'))


def format_metrics(metrics, columns=None):
    """A plain-text table of one metrics dict, or of several side by side (``columns`` maps
    a label to a metrics dict; ``metrics`` is then ignored)."""
    columns = columns or {'value': metrics}
    labels = list(columns)
    keys = [k for k in next(iter(columns.values())) if not isinstance(
        next(iter(columns.values()))[k], dict)]
    width = max(len(k) for k in keys) + 2
    cell = max(12, *(len(label) + 2 for label in labels))
    lines = ['metric'.ljust(width) + ''.join(label.rjust(cell) for label in labels)]
    for key in keys:
        row = key.ljust(width)
        for label in labels:
            value = columns[label].get(key, float('nan'))
            if isinstance(value, float):
                text = 'nan' if math.isnan(value) else f'{value:.6g}'
            else:
                text = str(value)
            row += text.rjust(cell)
        lines.append(row)
    return '\n'.join(lines)


def write_json(path, payload):
    """Write ``payload`` as JSON (NaN becomes null so any JSON reader accepts it)."""
    def clean(value):
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v) for v in value]
        if isinstance(value, np.generic):
            return clean(value.item())
        return value
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(clean(payload), stream, indent=2, sort_keys=True)
        stream.write('\n')


def with_controller(config, controller):
    """The configuration with another outer-loop controller."""
    if controller is None:
        return config
    motion = dataclasses.replace(config.motion, controller=controller)
    return dataclasses.replace(config, motion=motion)


def run_with_progress(config, duration, description):
    """Run the closed loop with a progress bar on a terminal."""
    loop = ClosedLoop(config)
    steps = int(round(duration / config.timing.inner_period)) + 1
    with tqdm(total=steps, desc=description, unit='step', leave=False, disable=None) as bar:
        return loop.run(duration, progress=bar.update)


def initial_window(config):
    """``(error, previous_feedback, window)`` of the first outer step, for Fig. 17."""
    loop = ClosedLoop(config)
    state = initial_state(config, loop.trajectory)
    h = config.motion.lmpc.period
    ref = loop.trajectory.sample(h * np.arange(-1, config.motion.lmpc.prediction_horizon + 1))
    error = np.array(config.scenario.initial_error)
    previous = np.array([ref.v[0], ref.omega[0]]) - state[3:]
    return error, previous, ReferenceWindow(ref.theta, np.column_stack([ref.v, ref.omega]))


def write_figures(config, runs, out_dir):
    """All figures of a run (or overlay) plus the Laguerre sweep of Fig. 17."""
    from . import figures
    lmpc = config.motion.lmpc
    paths = figures.trace_figures(runs, out_dir, lmpc.velocity_bounds,
                                  config.force.torque_limit)
    path, _ = figures.laguerre_cost_sweep(lmpc, *initial_window(config), out_dir)
    return paths + [path]


def main(argv=None):
    """Entry point of ``wmr-experiment``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', required=True, help='ROS parameter file (config/*.yaml)')
    parser.add_argument('--controller', choices=CONTROLLERS, help='override the controller')
    parser.add_argument('--duration', type=float, default=60.0, help='simulated seconds')
    parser.add_argument('--out', help='directory for the PNG figures')
    parser.add_argument('--json', help='write the metrics to this JSON file')
    add_link_arguments(parser)
    args = parser.parse_args(argv)
    try:
        config = with_controller(load_experiment_config(args.config, link_overrides(args)),
                                 args.controller)
        if not args.duration > 0:
            raise WmrError(f'--duration={args.duration}: must be positive')
        trace = run_with_progress(config, args.duration, config.motion.controller)
    except WmrError as exc:
        print(f'wmr-experiment: {exc}', file=sys.stderr)
        return 2
    metrics = compute_metrics(trace)
    print(format_metrics(metrics))
    if args.json:
        write_json(args.json, metrics)
    if args.out:
        for path in write_figures(config, [(config.motion.controller, trace)], args.out):
            print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
