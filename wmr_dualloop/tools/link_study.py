"""``wmr-link-study``: tracking against link loss and delay, with and without the stored plan.

    wmr-link-study --config config/paper.yaml [--duration 60] [--out DIR] [--json FILE]
                   [--losses P ...] [--delays S ...]

Headless runs of the paper scenario with the outer-to-inner link impaired
(``link``: seeded loss and fixed delay), the inner loop either following the
newest plan in time (``schedule.follow_plan: true``, the stored sequence) or holding the first
row of the newest message, as a plain desired-velocity consumer would. Prints the RMS position
error over 10-60 s for every pair and writes a heat map per mode.
"""

import argparse
import sys

import numpy as np
from tqdm import tqdm

from ..core.config import load_experiment_config, replaced
from ..core.metrics import compute_metrics
from ..core.simulation import run_experiment
from .options import add_config_argument, add_duration_argument
from .report import write_json

LOSSES = (0.0, 0.1, 0.3, 0.5)
DELAYS = (0.0, 0.05, 0.1, 0.2)


def study(config, duration, losses=LOSSES, delays=DELAYS, seed=1, progress=None):
    """``{follow_plan: array (len(losses), len(delays)) of RMS [m]}`` and the solve counts."""
    grids = {}
    for follow in (True, False):
        grid = np.empty((len(losses), len(delays)))
        for i, loss in enumerate(losses):
            for j, delay in enumerate(delays):
                case = replaced(config, 'link', loss=loss, delay=delay, seed=seed)
                case = replaced(case, 'force.schedule', follow_plan=follow)
                metrics = compute_metrics(run_experiment(case, duration))
                grid[i, j] = metrics['rms_position_error_m']
                if progress is not None:
                    progress(1)
        grids[follow] = grid
    return grids


def heat_maps(grids, out_dir, losses=LOSSES, delays=DELAYS):
    """One PNG with a heat map per mode; returns its path."""
    import os

    from matplotlib.colors import LogNorm

    from ..analysis.figures import plt, save
    os.makedirs(out_dir, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    fig.subplots_adjust(left=0.07, right=0.86, wspace=0.3)
    values = np.concatenate([g.ravel() for g in grids.values()]) * 1e3
    norm = LogNorm(vmin=max(float(np.nanmin(values)), 1e-3), vmax=float(np.nanmax(values)))
    for ax, (follow, grid) in zip(axes, grids.items()):
        image = ax.imshow(grid * 1e3, origin='lower', cmap='viridis', norm=norm)
        ax.set_xticks(range(len(delays)))
        ax.set_xticklabels([f'{d * 1e3:g}' for d in delays])
        ax.set_yticks(range(len(losses)))
        ax.set_yticklabels([f'{p * 100:g}' for p in losses])
        ax.set_xlabel('delay [ms]')
        ax.set_ylabel('loss [%]')
        ax.set_title('following the stored plan' if follow else 'holding the last command')
        for i in range(len(losses)):
            for j in range(len(delays)):
                ax.text(j, i, f'{grid[i, j] * 1e3:.2f}', ha='center', va='center',
                        color='w', fontsize=8)
    fig.colorbar(image, cax=fig.add_axes([0.89, 0.15, 0.02, 0.7]),
                 label='RMS position error 10-60 s [mm]')
    return save(fig, out_dir, 'link_study.png', tight=False)


def table(grids, losses=LOSSES, delays=DELAYS):
    """Markdown table of both modes."""
    lines = ['| loss \\ delay | ' + ' | '.join(f'{d * 1e3:g} ms' for d in delays) + ' |',
             '| --- |' + ' --- |' * len(delays)]
    for i, loss in enumerate(losses):
        cells = [f'{grids[True][i, j] * 1e3:.2f} / {grids[False][i, j] * 1e3:.2f}'
                 for j in range(len(delays))]
        lines.append(f'| {loss * 100:g} % | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def main(argv=None):
    """Entry point of ``wmr-link-study``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_config_argument(parser)
    add_duration_argument(parser)
    parser.add_argument('--out', help='directory for link_study.png')
    parser.add_argument('--json', help='write the grids to this JSON file')
    parser.add_argument('--losses', type=float, nargs='+', default=LOSSES, metavar='P',
                        help='loss probabilities of the grid (default: %(default)s)')
    parser.add_argument('--delays', type=float, nargs='+', default=DELAYS, metavar='S',
                        help='delays of the grid [s] (default: %(default)s)')
    args = parser.parse_args(argv)
    config = load_experiment_config(args.config)
    losses, delays = tuple(args.losses), tuple(args.delays)
    total = 2 * len(losses) * len(delays)
    with tqdm(total=total, desc='link study', unit='run', disable=None) as bar:
        grids = study(config, args.duration, losses, delays, progress=bar.update)
    print('RMS position error 10-60 s [mm], following the stored plan / holding the last '
          'command')
    print(table(grids, losses, delays))
    if args.out:
        print(f'wrote {heat_maps(grids, args.out, losses, delays)}')
    if args.json:
        write_json(args.json, {'losses': list(losses), 'delays_s': list(delays),
                               'rms_m_follow_plan': grids[True].tolist(),
                               'rms_m_hold': grids[False].tolist()})
    return 0


if __name__ == '__main__':
    sys.exit(main())
