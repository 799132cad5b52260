"""``wmr-torque-gap-bench``: the torque stream's worst gap in realtime, beside busy processes,
with and without real-time priority for the inner loop.

    wmr-torque-gap-bench --config config/paper.yaml [--duration 300] [--burners 2]
                         [--priority 50] [--json FILE]

Starts ``--burners`` CPU-bound processes (``while True: pass``, normal priority), then runs
``wmr-launch --mode realtime`` twice, each a fresh graph: without ``--realtime-priority`` and
with ``--realtime-priority PRIORITY`` (``force_controller`` and ``plant_sim`` at
``SCHED_FIFO``; a node that is refused says so, and the report says whether it was). The
torque stream's gap is the wall time between two torque messages arriving at the plant: the
plant's last line gives the worst one and the number longer than ``drive.torque_timeout``
(each a braking of the simulated drive) over the whole run; the p50 and p99 come from the
``plant_status`` rows (``arrival_interval``) the recording holds, with how many it holds (the
launcher's observer runs at normal priority and may miss some), and the samples it missed.
The burners are stopped whatever happens.
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

from ..analysis.trace import TraceBuilder
from ..core.config import load_experiment_config
from ..recording.reader import iter_messages, open_recording, recorded_samples
from ..recording.samples import missed
from .report import percentiles_ms, write_json

DONE = re.compile(r'torques: worst gap ([0-9.]+) ms, (\d+) gap\(s\) over')


def run_once(config_path, duration, priority, directory):
    """One realtime launch; its figures."""
    record = os.path.join(directory, f'priority{priority}.mcap')
    command = [sys.executable, '-m', 'wmr_dualloop.tools.launch', '--config', config_path,
               '--mode', 'realtime', '--duration', repr(float(duration)), '--record', record,
               *(('--realtime-priority', str(priority)) if priority else ())]
    result = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    if not os.path.exists(record):
        raise RuntimeError(f'wmr-launch failed ({result.returncode}):\n{result.stderr[-3000:]}')
    recording = open_recording(record)
    builder = TraceBuilder()
    for topic, _, msg in iter_messages(recording, ['plant_status']):
        builder.add(topic, msg)
    done = DONE.search(result.stderr)
    if done is None:
        raise RuntimeError(f'the plant did not finish ({result.returncode}):\n'
                           + result.stderr[-3000:])
    gaps = builder.plant_status()['arrival_interval'][1:]
    gaps = gaps[np.isfinite(gaps)]
    return {'worst_gap_ms': float(done.group(1)), 'gaps_over_timeout': int(done.group(2)),
            'recorded_gap_ms': percentiles_ms(gaps), 'recorded_answers': int(gaps.size + 1),
            'exit_status': result.returncode,
            'samples_missed': missed(recorded_samples(recording)),
            'priority_refused': 'refused by the system' in result.stderr}


def bench(config_path, duration, burners, priority):
    """The figures of both runs, keyed ``normal`` and ``realtime_priority_<N>``."""
    busy = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(burners)]
    out = {'duration_s': duration, 'burners': burners, 'load_before': os.getloadavg()[0],
           'torque_timeout_s': load_experiment_config(config_path).scenario.drive.torque_timeout}
    try:
        with tempfile.TemporaryDirectory(prefix='wmr-torque-gaps-') as directory:
            for label, level in (('normal', 0), (f'realtime_priority_{priority}', priority)):
                out[label] = run_once(config_path, duration, level, directory)
    finally:
        for process in busy:
            process.kill()
            process.wait()
    out['load_after'] = os.getloadavg()[0]
    return out


def main(argv=None):
    """Entry point of ``wmr-torque-gap-bench``."""
    parser = argparse.ArgumentParser(prog='wmr-torque-gap-bench',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--config', required=True)
    parser.add_argument('--duration', type=float, default=300.0,
                        help='simulated (= wall) seconds of each realtime run')
    parser.add_argument('--burners', type=int, default=2, help='CPU-bound processes beside')
    parser.add_argument('--priority', type=int, default=50,
                        help='SCHED_FIFO priority of the second run (1-99)')
    parser.add_argument('--json', help='write the figures to this JSON file')
    args = parser.parse_args(argv)
    if args.duration <= 0 or args.burners < 0 or not 1 <= args.priority <= 99:
        parser.error('--duration > 0, --burners >= 0, --priority in [1, 99]')
    result = bench(args.config, args.duration, args.burners, args.priority)
    print(f'{args.duration:g} s realtime beside {args.burners} CPU-bound process(es), load '
          f'average {result["load_before"]:.2f} before, {result["load_after"]:.2f} after')
    for label, run in result.items():
        if not isinstance(run, dict):
            continue
        gap = run['recorded_gap_ms']
        print(f'{label:<24} worst torque gap {run["worst_gap_ms"]:.1f} ms, '
              f'{run["gaps_over_timeout"]} over {result["torque_timeout_s"]:g} s; recorded rows '
              f'{run["recorded_answers"]}: p50 {gap["p50"]:.2f} ms, p99 {gap["p99"]:.2f} ms; '
              f'recording missed {run["samples_missed"]} samples; exit {run["exit_status"]}'
              + ('  (priority refused)' if run['priority_refused'] else ''))
    if args.json:
        write_json(args.json, result)
    return 0


if __name__ == '__main__':
    sys.exit(main())
