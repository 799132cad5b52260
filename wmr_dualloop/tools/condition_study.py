"""``wmr-condition-study``: the paper scenario under each realistic condition, one at a time.

    wmr-condition-study --config config/paper.yaml [--duration 60] [--json FILE] [--plant-cost]

Headless runs of the paper scenario, each with one condition of the plant or its odometry
switched on through its ``plant_sim`` parameters (:data:`CONDITIONS`; the models are in
:mod:`wmr_dualloop.core.plant` and :mod:`wmr_dualloop.core.odometry`, and docs/conditions.md
discusses them). Prints a markdown table of the tracking, the ESO's error against the plant's
lumped disturbance and the torque, against the unchanged scenario in the first row.

``--plant-cost`` also measures the wall time of one inner period of
:meth:`~wmr_dualloop.core.plant.Plant.step` for each plant condition, side by side with the
paper's plant (rounds interleaved; the minimum and median over rounds).
"""

import argparse
import sys
import time

import numpy as np
from tqdm import tqdm

from ..core.config import load_experiment_config
from ..core.metrics import compute_metrics
from ..core.simulation import make_plant, run_experiment
from .options import add_config_argument, add_duration_argument
from .report import write_json

# label -> plant_sim parameters (dotted names, as in a parameter file).
CONDITIONS = {
    'paper scenario': {},
    'mass and inertia +30 %': {'plant.model.mass': 5.2, 'plant.model.inertia': 3.25},
    'torque lag 10 ms': {'plant.torque_lag': 0.01},
    'torque lag 20 ms': {'plant.torque_lag': 0.02},
    'torque lag 50 ms': {'plant.torque_lag': 0.05},
    'Coulomb 0.3 N m + viscous 0.02 N m s/rad per wheel': {
        'plant.friction.coulomb': [0.3, 0.3], 'plant.friction.viscous': [0.02, 0.02]},
    'Coulomb 1 N m per wheel': {'plant.friction.coulomb': [1.0, 1.0]},
    'slip 5 %': {'plant.slip': [0.05, 0.05]},
    'slip 10 %': {'plant.slip': [0.1, 0.1]},
    'slip 5 % left, 15 % right': {'plant.slip': [0.05, 0.15]},
    'payload +2 kg, +1 kg m^2 at 20 s': {'plant.payload.time': 20.0, 'plant.payload.mass': 2.0,
                                         'plant.payload.inertia': 1.0},
    'payload +4 kg, +2.5 kg m^2 at 20 s': {'plant.payload.time': 20.0,
                                           'plant.payload.mass': 4.0,
                                           'plant.payload.inertia': 2.5},
    'slope 4 N along x (6 deg for 4 kg)': {'plant.slope.force': 4.0},
    'slope 20 N along x (31 deg for 4 kg)': {'plant.slope.force': 20.0},
    'odometry noise 5 mm, 5 mrad, 0.01 m/s, 0.01 rad/s': {
        'odometry.pose_std': [0.005, 0.005, 0.005], 'odometry.twist_std': [0.01, 0.01],
        'odometry.seed': 1},
    'odometry noise 20 mm, 20 mrad, 0.05 m/s, 0.05 rad/s': {
        'odometry.pose_std': [0.02, 0.02, 0.02], 'odometry.twist_std': [0.05, 0.05],
        'odometry.seed': 1},
    'odometry latency 10 ms': {'odometry.latency': 0.01},
    'odometry latency 20 ms': {'odometry.latency': 0.02},
    'odometry latency 50 ms': {'odometry.latency': 0.05},
}
COLUMNS = (('rms_position_error_m', 'RMS 10-60 s [mm]', 1e3),
           ('max_position_error_after_10s_m', 'max after 10 s [mm]', 1e3),
           ('eso_median_abs_error_after_8s', 'ESO median err [m/s^2]', 1.0),
           ('eso_max_abs_error_after_8s', 'ESO max err [m/s^2]', 1.0),
           ('max_abs_torque_nm', 'max torque [N m]', 1.0))


def study(path, duration, conditions=CONDITIONS, progress=None):
    """``{label: metrics}``, the metrics with ``eso_median_abs_error_after_8s`` (median over
    both channels of ``|d^ - d|`` after 8 s, the pulse included) and the run's wall time."""
    results = {}
    for label, overrides in conditions.items():
        config = load_experiment_config(path, {'plant_sim': overrides})
        started = time.perf_counter()
        trace = run_experiment(config, duration)
        metrics = compute_metrics(trace)
        error = np.abs(trace.estimate[:, 1::2] - trace.disturbance)[trace.time >= 8.0]
        metrics['eso_median_abs_error_after_8s'] = float(np.median(error)) if error.size \
            else float('nan')
        metrics['run_wall_time_s'] = time.perf_counter() - started
        results[label] = metrics
        if progress is not None:
            progress(1)
    return results


def plant_cost(path, conditions=CONDITIONS, periods=1000, rounds=7):
    """``{label: (min, median) wall time [s] of one inner period of Plant.step}`` for the
    conditions that change the plant, measured in interleaved rounds."""
    plants = {}
    for label, overrides in conditions.items():
        if not overrides or any(name.startswith('plant.') for name in overrides):
            config = load_experiment_config(path, {'plant_sim': overrides})
            plants[label] = (make_plant(config), config.timing.inner_period)
    times = {label: [] for label in plants}
    torques = np.array([0.5, 0.3])
    for _ in range(rounds):
        for label, (plant, period) in plants.items():
            plant.reset([0.0, 0.0, 0.0, 0.3, 0.1])
            started = time.perf_counter()
            for _ in range(periods):
                plant.step(torques, period)
            times[label].append((time.perf_counter() - started) / periods)
    return {label: (min(values), float(np.median(values))) for label, values in times.items()}


def table(results):
    """Markdown table of :func:`study`'s results."""
    lines = ['| condition | ' + ' | '.join(title for _, title, _ in COLUMNS) + ' |',
             '| --- |' + ' --- |' * len(COLUMNS)]
    for label, metrics in results.items():
        cells = [f'{metrics[key] * scale:.3g}' for key, _, scale in COLUMNS]
        lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def main(argv=None):
    """Entry point of ``wmr-condition-study``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_config_argument(parser)
    add_duration_argument(parser)
    parser.add_argument('--json', help='write the metrics of every condition to this file')
    parser.add_argument('--plant-cost', action='store_true',
                        help='also time Plant.step under each plant condition')
    args = parser.parse_args(argv)
    with tqdm(total=len(CONDITIONS), desc='conditions', unit='run', disable=None) as bar:
        results = study(args.config, args.duration, progress=bar.update)
    print(table(results))
    payload = {'parameters': CONDITIONS, 'metrics': results}
    if args.plant_cost:
        costs = plant_cost(args.config)
        print('\n| plant | one inner period of Plant.step: min [us] | median [us] |\n'
              '| --- | --- | --- |')
        for label, (low, median) in costs.items():
            print(f'| {label} | {low * 1e6:.1f} | {median * 1e6:.1f} |')
        payload['plant_step_s'] = costs
    if args.json:
        write_json(args.json, payload)
    return 0


if __name__ == '__main__':
    sys.exit(main())
