"""``wmr-graph-bench``: the three-process graph against the headless run, side by side.

    wmr-graph-bench --config config/paper.yaml [--duration 60] [--plan-wait S] [--json FILE]

Runs, in this order and in one session: the headless :func:`run_experiment`, then
``wmr-launch`` in lockstep and in realtime (each a fresh set of processes), and prints

- lockstep: the wall time of the simulated run (first odometry to last torques, as the
  launcher measures it), its realtime factor and the ratio to the headless wall time;
- realtime: inner-loop period jitter (torques arriving at the plant) and the latency from an
  odometry stamp to its torques arriving at the plant, p50 / p99 / max;
- tracking: RMS position error of the realtime run against the lockstep one.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

from ..core.config import load_experiment_config
from ..core.metrics import compute_metrics
from ..core.simulation import run_experiment
from .options import DURATION, add_duration_argument


def run_launcher(config, mode, duration, extra=()):
    """Run ``wmr-launch`` once; return ``(metrics, wall seconds of the whole launch)``."""
    with tempfile.TemporaryDirectory() as directory:
        path = os.path.join(directory, 'metrics.json')
        command = [sys.executable, '-m', 'wmr_dualloop.tools.launch', '--config', config,
                   '--mode', mode, '--duration', repr(float(duration)), '--json', path,
                   *extra]
        started = time.perf_counter()
        result = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True)
        wall = time.perf_counter() - started
        if result.returncode != 0 or not os.path.exists(path):
            raise RuntimeError(f'wmr-launch --mode {mode} failed ({result.returncode}):\n'
                               + result.stderr[-3000:])
        with open(path, encoding='utf-8') as stream:
            return json.load(stream), wall


def _number(value):
    return math.nan if value is None else float(value)


def bench(config_path, duration=DURATION, plan_wait=0.0):
    """The figures as a dict (see the module docstring)."""
    config = load_experiment_config(config_path)
    started = time.perf_counter()
    headless = compute_metrics(run_experiment(config, duration))
    headless_wall = time.perf_counter() - started
    lockstep, lockstep_launch = run_launcher(config_path, 'lockstep', duration)
    realtime, realtime_launch = run_launcher(config_path, 'realtime', duration,
                                             ('--plan-wait', repr(float(plan_wait))))
    # The launcher's JSON writes nan as null (a run shorter than the RMS window's 10 s).
    rms = {'headless': headless['rms_position_error_m'],
           'lockstep': _number(lockstep['rms_position_error_m']),
           'realtime': _number(realtime['rms_position_error_m'])}
    return {
        'duration_s': duration,
        'plan_wait_s': plan_wait,
        'headless_wall_s': headless_wall,
        'lockstep_wall_s': lockstep['wall_time_s'],
        'lockstep_launch_wall_s': lockstep_launch,
        'lockstep_realtime_factor': lockstep['realtime_factor'],
        'lockstep_over_headless': lockstep['wall_time_s'] / headless_wall,
        'lockstep_final_error_minus_headless_m':
            lockstep['final_position_error_m'] - headless['final_position_error_m'],
        'realtime_wall_s': realtime['wall_time_s'],
        'realtime_launch_wall_s': realtime_launch,
        'realtime_realtime_factor': realtime['realtime_factor'],
        'jitter_ms': realtime['jitter_ms'],
        'latency_ms': realtime['latency_ms'],
        'odom_jitter_ms': realtime['odom_jitter_ms'],
        'late_torques': realtime['late_torques'],
        'rms_position_error_m': rms,
        'realtime_rms_over_lockstep': rms['realtime'] / rms['lockstep'],
    }


def format_bench(results):
    """The figures as text."""
    lines = [f'{results["duration_s"]:g} s paper scenario, three processes vs headless']
    for key, value in results.items():
        if key == 'duration_s':
            continue
        if isinstance(value, dict):
            text = '  '.join(f'{k} {v:.4g}' for k, v in value.items())
        elif isinstance(value, float):
            text = f'{value:.4g}'
        else:
            text = str(value)
        lines.append(f'{key:<40}{text}')
    return '\n'.join(lines)


def main(argv=None):
    """Run the benchmark and print it; ``--json FILE`` also writes it."""
    parser = argparse.ArgumentParser(prog='wmr-graph-bench', description=__doc__.split('\n')[0])
    parser.add_argument('--config', required=True)
    add_duration_argument(parser)
    parser.add_argument('--plan-wait', type=float, default=0.0, metavar='SECONDS',
                        help='passed to wmr-launch for the realtime run')
    parser.add_argument('--json', metavar='FILE')
    args = parser.parse_args(argv)
    try:
        results = bench(args.config, args.duration, args.plan_wait)
    except RuntimeError as exc:
        sys.stderr.write(f'wmr-graph-bench: {exc}\n')
        return 1
    sys.stdout.write(format_bench(results) + '\n')
    if args.json:
        from .report import write_json
        write_json(args.json, results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
