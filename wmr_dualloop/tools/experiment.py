"""``wmr-experiment``: the paper's numerical experiment, headless, in numbers and figures.

    wmr-experiment --config config/paper.yaml [--controller lmpc-triggered|lmpc|mpc]
                   [--duration 60] [--out DIR] [--json FILE] [--robot torque|velocity]
                   [--trajectory NAME | --trajectory-file CSV] [--origin X Y YAW]
                   [--anchor origin|start_pose] [--start-pose X Y YAW]
                   [--link-delay S] [--link-jitter S] [--link-loss P] [--link-seed N]
                   [--link-outage START END]

The options set parameters over the file as ``wmr-launch``'s do (:mod:`.options`).
"""

import argparse
import sys

from tqdm import tqdm

from ..core.config import load_experiment_config
from ..core.errors import WmrError
from ..core.metrics import compute_metrics
from ..core.motion_controller import CONTROLLERS
from ..core.simulation import ClosedLoop
from .options import (add_link_arguments, add_robot_argument, add_trajectory_arguments,
                      option_overrides)
from .report import format_metrics, write_json


def run_with_progress(config, duration, description):
    """Run the closed loop with a progress bar on a terminal."""
    loop = ClosedLoop(config)
    steps = int(round(duration / config.timing.inner_period)) + 1
    with tqdm(total=steps, desc=description, unit='step', leave=False, disable=None) as bar:
        return loop.run(duration, progress=bar.update)


def write_figures(config, runs, out_dir):
    """All figures of a run (or overlay) plus the Laguerre sweep of Fig. 17."""
    from ..analysis import figures
    lmpc = config.motion.lmpc
    paths = figures.trace_figures(runs, out_dir, lmpc.velocity_bounds,
                                  config.force.torque_limit)
    path, _ = figures.laguerre_cost_sweep(lmpc, config.timing.outer_period,
                                          *figures.initial_window(config), out_dir)
    return paths + [path]


def main(argv=None):
    """Entry point of ``wmr-experiment``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', required=True, help='ROS parameter file (config/*.yaml)')
    parser.add_argument('--controller', choices=CONTROLLERS, help='override the controller')
    parser.add_argument('--duration', type=float, default=60.0, help='simulated seconds')
    parser.add_argument('--out', help='directory for the PNG figures')
    parser.add_argument('--json', help='write the metrics to this JSON file')
    add_robot_argument(parser)
    add_trajectory_arguments(parser)
    add_link_arguments(parser)
    args = parser.parse_args(argv)
    try:
        config = load_experiment_config(args.config, option_overrides(args))
        if not args.duration > 0:
            raise WmrError(f'--duration={args.duration}: must be positive')
        trace = run_with_progress(config, args.duration, config.motion.controller)
    except WmrError as exc:
        print(f'wmr-experiment: {exc}', file=sys.stderr)
        return 2
    metrics = compute_metrics(trace)
    metrics['plant_engine'] = config.scenario.plant.engine
    print(format_metrics(metrics))
    if args.json:
        write_json(args.json, metrics)
    if args.out:
        for path in write_figures(config, [(config.motion.controller, trace)], args.out):
            print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
