"""``wmr-baselines``: the paper's controllers against the baselines, headless, side by side.

    wmr-baselines --config config/paper.yaml [--duration 60] [--json FILE] [--only NAME ...]

Every outer loop of :data:`CASES` with each inner loop (``eso_aismc``, ``pi``) on the
configuration's scenario, one run after another in one process (docs/baselines.md):

- tracking: RMS position error over 10-60 s, convergence time, largest wheel torque;
- outer-loop compute: median, p95 and max wall time of an outer step (every step, a triggered
  LMPC step that keeps its plan included), and the outer loop's total per simulated second
  (Kanayama's law steps 20 times as often as the 5 Hz controllers); solves and fallbacks.

The NMPC cases need CasADi (``pip install wmr_dualloop[nmpc]``); without it they are listed
as skipped.
"""

import argparse
import sys

import numpy as np
from tqdm import tqdm

from ..core.config import load_experiment_config, replaced
from ..core.errors import ConfigError
from ..core.force_controller import INNER_LOOPS
from ..core.metrics import compute_metrics
from ..core.simulation import ClosedLoop
from .options import add_config_argument, add_duration_argument
from .report import write_json

# name -> (MotionConfig changes, NmpcConfig changes, at the inner rate)
CASES = {
    'lmpc-triggered': ({'controller': 'lmpc-triggered'}, {}, False),
    'lmpc': ({'controller': 'lmpc'}, {}, False),
    'mpc': ({'controller': 'mpc'}, {}, False),
    'kanayama-100Hz': ({'controller': 'kanayama'}, {}, True),
    'nmpc-ipopt': ({'controller': 'nmpc'}, {'method': 'ipopt'}, False),
    'nmpc-sqp-qrqp': ({'controller': 'nmpc'}, {'method': 'sqp', 'qp_solver': 'qrqp'}, False),
    'nmpc-sqp-osqp': ({'controller': 'nmpc'}, {'method': 'sqp', 'qp_solver': 'osqp'}, False),
}


def case_config(config, name, inner):
    """The configuration of case ``name`` with inner loop ``inner``."""
    motion, nmpc, inner_rate = CASES[name]
    config = replaced(config, 'force', inner=inner)
    if inner_rate:
        # The one outer period is the inner one; raw steps, shaped by the inner loop's limits.
        config = replaced(config, 'timing', outer_period=config.timing.inner_period,
                          command_ramp=0.0)
    config = replaced(config, 'motion.nmpc', **nmpc)
    return replaced(config, 'motion', **motion)


def run_case(config, duration):
    """Figures of one run (module docstring)."""
    loop = ClosedLoop(config)
    trace = loop.run(duration)
    metrics = compute_metrics(trace)
    steps = trace.step_time * 1e3
    return {
        'rms_position_error_mm': metrics['rms_position_error_m'] * 1e3,
        'convergence_time_s': metrics['convergence_time_s'],
        'max_abs_torque_nm': metrics['max_abs_torque_nm'],
        'step_median_ms': float(np.median(steps)),
        'step_p95_ms': float(np.percentile(steps, 95)),
        'step_max_ms': float(np.max(steps)),
        'outer_ms_per_s': float(np.sum(steps) / trace.time[-1]),
        'outer_rate_hz': 1.0 / config.timing.outer_period,
        'solves': metrics['solves'],
        'fallbacks': loop.motion.failures,
    }


def main(argv=None):
    """Entry point of ``wmr-baselines``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_config_argument(parser)
    add_duration_argument(parser)
    parser.add_argument('--only', nargs='+', choices=list(CASES), help='run these cases only')
    parser.add_argument('--json', help='write every figure to this JSON file')
    args = parser.parse_args(argv)
    config = load_experiment_config(args.config)
    names = args.only or list(CASES)
    results, skipped = {}, {}
    with tqdm(total=len(names) * len(INNER_LOOPS), desc='wmr-baselines', unit='run',
              disable=None) as bar:
        for name in names:
            for inner in INNER_LOOPS:
                try:
                    results[f'{name}|{inner}'] = run_case(case_config(config, name, inner),
                                                          args.duration)
                except ConfigError as exc:    # CasADi not installed
                    skipped[f'{name}|{inner}'] = str(exc)
                bar.update()
    print(f'{"outer loop":16s}{"inner":>10s}{"rate":>6s}{"RMS mm":>9s}{"conv s":>8s}'
          f'{"median ms":>11s}{"p95 ms":>9s}{"max ms":>9s}{"ms per s":>10s}{"solves":>8s}'
          f'{"fallbacks":>10s}')
    for key, row in results.items():
        name, inner = key.split('|')
        print(f'{name:16s}{inner:>10s}{row["outer_rate_hz"]:6.0f}'
              f'{row["rms_position_error_mm"]:9.3f}{row["convergence_time_s"]:8.2f}'
              f'{row["step_median_ms"]:11.3f}{row["step_p95_ms"]:9.3f}{row["step_max_ms"]:9.2f}'
              f'{row["outer_ms_per_s"]:10.2f}{row["solves"]:8d}{row["fallbacks"]:10d}')
    for key, why in skipped.items():
        print(f'{key}: skipped ({why})')
    if args.json:
        write_json(args.json, {'duration_s': args.duration, 'results': results,
                               'skipped': skipped})
    return 0


if __name__ == '__main__':
    sys.exit(main())
