"""``wmr-bench``: outer-loop cost per controller and QP backend, and the tracking studies.

    wmr-bench --config config/paper.yaml [--duration 60] [--json FILE]

Everything is measured in one run, side by side, on the same machine state:

1. per outer step wall time (median, p95, total over the run) of MPC (N_c = 6), MPC (N_c = 20),
   LMPC (N per input) and LMPC with the solution condition, for every installed qpsolvers
   backend, with the unconstrained shortcut on (the default) and off (every step goes to the
   backend); the ratios to MPC (N_c = 20);
2. where an LMPC step's time goes (reference sampling, matrix build, QP);
3. the headless closed loop's real-time factor;
4. the solution condition's solves against accuracy over kappa (kappa = 0: every step);
5. tracking against the inner-loop rate, with the ESO's compensation off, and under the
   readings of the paper's constraints and ESO gains;
6. with ``--reference REV``: the headless run's wall time against the same run at git
   revision REV of this checkout, alternating, three times each (:mod:`.speed`), and the
   plant's integration error at its default step against 1 ms RK4 steps;
7. the engines side by side: the headless closed loop's real-time factor, and the plant's
   alone (the run's torques replayed into a fresh plant, only its steps timed), with the ODE
   plant on ``--config`` and the MuJoCo plant on each robot of ``config/robots`` beside it
   (skipped, saying how to install it, without mujoco).
"""

import argparse
import glob
import os
import sys
import time

import numpy as np
from tqdm import tqdm

from ..core.config import load_experiment_config, replaced
from ..core.errors import ConfigError
from ..core.eso import ObserverGains
from ..core.lmpc import LmpcController, ReferenceWindow
from ..core.metrics import compute_metrics
from ..core.qp import available_solvers
from ..core.simulation import make_plant, run_experiment
from .report import format_metrics, write_json
from .speed import compare_with_reference, integration_error

VARIANTS = {
    'mpc_nc6': dict(controller='mpc', lmpc={'control_horizon': 6}),
    'mpc_nc20': dict(controller='mpc', lmpc={'control_horizon': 20}),
    'lmpc': dict(controller='lmpc', lmpc={}),
    'lmpc_triggered': dict(controller='lmpc-triggered', lmpc={}),
}
TRACKING_KEYS = ('convergence_time_s', 'rms_position_error_m', 'max_abs_torque_nm',
                 'eso_max_abs_error_after_8s', 'tracking_cost', 'solves', 'wall_time_s')


def variant_config(config, name, solver, shortcut):
    spec = VARIANTS[name]
    config = replaced(config, 'motion', controller=spec['controller'])
    return replaced(config, 'motion.lmpc', solver=solver, unconstrained_shortcut=shortcut,
                    **spec['lmpc'])


def outer_loop_timing(config, duration, bar):
    """Section 1: {(variant, solver, shortcut): figures}."""
    rows = {}
    for shortcut in (True, False):
        for solver in available_solvers():
            for name in VARIANTS:
                trace = run_experiment(variant_config(config, name, solver, shortcut), duration)
                steps = trace.step_time * 1e3
                rows[(name, solver, shortcut)] = {
                    'median_ms': float(np.median(steps)),
                    'p95_ms': float(np.percentile(steps, 95)),
                    'max_ms': float(np.max(steps)),
                    'total_ms': float(np.sum(steps)),
                    'solves': int(np.count_nonzero(trace.solved)),
                    'rms_position_error_m': compute_metrics(trace)['rms_position_error_m'],
                }
                bar.update()
    return rows


def step_breakdown(config, repeats=300):
    """Section 2: median microseconds of the parts of an LMPC step, at the paper's start."""
    from ..analysis.figures import initial_window
    error, previous, _ = initial_window(config)
    lmpc = config.motion.lmpc
    controller = LmpcController(lmpc, config.timing.outer_period, config.timing.command_ramp)
    from ..core.trajectories import make_trajectory
    trajectory = make_trajectory(config.trajectory)
    h = config.timing.outer_period
    offsets = h * np.arange(-1, lmpc.prediction_horizon + 1)
    parts = {'sample_reference': [], 'build_matrices': [], 'qp_and_sequence': []}
    for k in range(repeats):
        t0 = time.perf_counter()
        ref = trajectory.sample(k * h + offsets)
        window = ReferenceWindow(ref.theta, np.column_stack([ref.v, ref.omega]))
        t1 = time.perf_counter()
        controller.cost_matrices(error * 0.02, previous * 0.0, window)
        t2 = time.perf_counter()
        controller.solve(error * 0.02, previous * 0.0, window)
        t3 = time.perf_counter()
        parts['sample_reference'].append(t1 - t0)
        parts['build_matrices'].append(t2 - t1)
        parts['qp_and_sequence'].append((t3 - t2) - (t2 - t1))
    return {k: float(np.median(v) * 1e6) for k, v in parts.items()}


def tracking(config, duration):
    """Metrics of one run restricted to the tracking keys."""
    metrics = compute_metrics(run_experiment(config, duration))
    return {k: metrics[k] for k in TRACKING_KEYS}


def studies(config, duration, bar):
    """Sections 4 and 5: named configurations -> tracking metrics."""
    cases = {}
    for kappa in (0.0, 0.5, 1.0, 2.0, 4.0, 8.0):
        cases[f'kappa={kappa:g}'] = replaced(config, 'motion.trigger', kappa=kappa)
    for rate in (100, 500, 1000):
        cases[f'inner {rate} Hz'] = replaced(config, 'timing', inner_period=1.0 / rate)
    cases['ESO compensation off'] = replaced(config, 'force.aismc',
                                             disturbance_compensation=False)
    cases['ESO off, gamma0=6'] = replaced(config, 'force.aismc', disturbance_compensation=False,
                                          gamma_initial=6.0)
    cases['command |w|<=0.3'] = replaced(config, 'motion.lmpc', omega_max=0.3)
    cases['feedback |w~|<=0.3'] = replaced(config, 'motion.lmpc', omega_max=0.3,
                                           constraint_on='feedback')
    cases['euler model, no ramp model'] = replaced(
        replaced(config, 'motion.lmpc', discretisation='euler'), 'timing', command_ramp=0.0)
    literal = replaced(config, 'force.eso', linear=ObserverGains(30.0, 30.0),
                       angular=ObserverGains(255.0, 255.0))
    cases['ESO gains literal'] = literal
    results = {}
    for name, case in cases.items():
        results[name] = tracking(case, duration)
        bar.update()
    return results


def plant_time(config, trace):
    """Wall seconds a fresh plant of ``config`` spends stepping through ``trace``'s torques."""
    plant = make_plant(config)
    plant.reset(trace.state[0])
    period = config.timing.inner_period
    spent = 0.0
    for torques in trace.torques[:-1]:
        started = time.perf_counter()
        plant.step(torques, period)
        spent += time.perf_counter() - started
    return spent


def engines(config, robots, duration, bar):
    """Section 7: {label: (closed-loop factor, plant-only factor)}, or a reason string
    when MuJoCo is missing."""
    runs = {'model (ODE) ' + config.trajectory.name: config}
    try:
        runs.update({'mujoco ' + os.path.splitext(os.path.basename(path))[0]:
                     load_experiment_config(path) for path in robots})
        rows = {}
        for label, run in runs.items():
            trace = run_experiment(run, duration)
            rows[label] = (duration / trace.wall_time, duration / plant_time(run, trace))
            bar.update()
    except ConfigError as exc:
        return str(exc)
    return rows


def write_figures(out_dir, timing, study):
    """Fig. 19 (total outer-loop time per controller and backend) and the kappa curve."""
    import os

    from ..analysis.figures import plt, save
    os.makedirs(out_dir, exist_ok=True)
    solvers = available_solvers()
    fig, ax = plt.subplots(figsize=(8, 4))
    width = 0.8 / len(VARIANTS)
    for i, name in enumerate(VARIANTS):
        totals = [timing[(name, solver, True)]['total_ms'] for solver in solvers]
        ax.bar(np.arange(len(solvers)) + i * width, totals, width, label=name)
    ax.set_xticks(np.arange(len(solvers)) + 0.4 - width / 2)
    ax.set_xticklabels(solvers)
    ax.set_ylabel('outer-loop time over the run [ms]')
    ax.set_title('Outer-loop computation time (Fig. 19)')
    ax.legend(fontsize=8)
    paths = [save(fig, out_dir, 'fig19_outer_loop_time.png')]
    kappas = [(float(k.split('=')[1]), v) for k, v in study.items() if k.startswith('kappa=')]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot([v['solves'] for _, v in kappas], [v['rms_position_error_m'] * 1e3 for _, v in kappas],
            marker='o')
    for kappa, v in kappas:
        ax.annotate(f'kappa={kappa:g}', (v['solves'], v['rms_position_error_m'] * 1e3),
                    fontsize=7)
    ax.set_xlabel('QP solves in the run')
    ax.set_ylabel('RMS position error 10-60 s [mm]')
    ax.set_title('Solution condition: solves against accuracy')
    ax.grid(alpha=0.3)
    paths.append(save(fig, out_dir, 'kappa_sweep.png'))
    return paths


def main(argv=None):
    """Entry point of ``wmr-bench``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', default='config/paper.yaml')
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--json', help='write every figure to this JSON file')
    parser.add_argument('--out', help='directory for fig19_outer_loop_time.png and '
                        'kappa_sweep.png')
    parser.add_argument('--reference', metavar='REV',
                        help='git revision to time the headless run against (section 6)')
    args = parser.parse_args(argv)
    config = load_experiment_config(args.config)
    robots = sorted(glob.glob(os.path.join(os.path.dirname(args.config), 'robots', '*.yaml')))
    total = 2 * len(available_solvers()) * len(VARIANTS) + 3 + 15 + 6 * bool(args.reference) \
        + 1 + len(robots)
    with tqdm(total=total, desc='wmr-bench', unit='run', disable=None) as bar:
        timing = outer_loop_timing(config, args.duration, bar)
        walls, traces = [], []
        for _ in range(3):
            traces.append(run_experiment(config, args.duration))
            walls.append(traces[-1].wall_time)
            bar.update()
        study = studies(config, args.duration, bar)
        speed = compare_with_reference(args.reference, args.duration, 3, bar.update) \
            if args.reference else None
        engine_rows = engines(config, robots, args.duration, bar)
    breakdown = step_breakdown(config)

    print('\n1. Outer-loop time per step over the run [ms] (shortcut on = default)')
    header = f'{"variant":16s}{"solver":10s}{"shortcut":>9s}{"median":>9s}{"p95":>9s}' \
             f'{"max":>9s}{"total":>10s}{"solves":>8s}'
    print(header)
    for (name, solver, shortcut), row in timing.items():
        print(f'{name:16s}{solver:10s}{str(shortcut):>9s}{row["median_ms"]:9.3f}'
              f'{row["p95_ms"]:9.3f}{row["max_ms"]:9.3f}{row["total_ms"]:10.1f}'
              f'{row["solves"]:8d}')
    ratios = {}
    for shortcut in (True, False):
        for solver in available_solvers():
            base = timing[('mpc_nc20', solver, shortcut)]['total_ms']
            for name in ('mpc_nc6', 'lmpc', 'lmpc_triggered'):
                ratios[f'{name}/mpc_nc20 {solver} shortcut={shortcut}'] = \
                    timing[(name, solver, shortcut)]['total_ms'] / base
    print('\nRatios of total outer-loop time to MPC (N_c = 20) [paper: LMPC 0.564, LMPC + '
          'trigger 0.385 of MPC]')
    for key, value in ratios.items():
        print(f'  {key:52s} {value:.3f}')
    lmpc_rows = {s: timing[('lmpc', s, True)] for s in available_solvers()}
    fastest = min(lmpc_rows, key=lambda s: lmpc_rows[s]['median_ms'])
    print(f'\n2. LMPC step parts at the fastest backend ({fastest}), median us: {breakdown}')
    factor = args.duration / np.median(walls)
    print(f'\n3. Headless {args.duration:g} s closed loop: wall {np.median(walls):.3f} s median '
          f'of 3 (max {max(walls):.3f} s) -> {factor:.1f} x real time')
    print('\n4-5. Tracking studies')
    print(format_metrics(None, columns=study))
    drift = integration_error(config, traces[0])
    print(f'\n6. Plant integration at plant.step = {config.scenario.plant.step:g} s (0: one RK4 '
          f'step per inner period) against 1 ms steps: {drift:.2e} m largest position '
          'difference over the run')
    if speed is not None:
        print(f'   Headless {args.duration:g} s run [s], alternating with revision '
              f'{speed["revision"]}: reference {", ".join(f"{t:.3f}" for t in speed["reference"])}'
              f'; current {", ".join(f"{t:.3f}" for t in speed["current"])} -> '
              f'{speed["speedup"]:.2f} x faster (median ratio; worst pair '
              f'{speed["speedup_worst"]:.2f} x)')
    print(f'\n7. Engines: real-time factor over {args.duration:g} s (closed loop; plant alone)')
    if isinstance(engine_rows, str):
        print(f'   skipped: {engine_rows}')
    else:
        for label, (loop, plant) in engine_rows.items():
            print(f'   {label:28s}{loop:9.1f} x{plant:11.1f} x')
    figures = {
        'ratio_lmpc_to_mpc20': ratios['lmpc/mpc_nc20 clarabel shortcut=True'],
        'ratio_lmpc_triggered_to_mpc20': ratios['lmpc_triggered/mpc_nc20 clarabel shortcut=True'],
        'lmpc_step_median_ms': lmpc_rows[fastest]['median_ms'],
        'lmpc_step_p95_ms': lmpc_rows[fastest]['p95_ms'],
        'fastest_backend': fastest,
        'headless_realtime_factor': float(factor),
        'headless_wall_time_s': [float(w) for w in walls],
        'ratios': ratios,
        'timing': {f'{n}|{s}|shortcut={c}': row for (n, s, c), row in timing.items()},
        'lmpc_step_breakdown_us': breakdown,
        'studies': study,
        'plant_integration_error_m': drift,
        'speed_against_reference': speed,
        'engines_realtime_factor': engine_rows if isinstance(engine_rows, str) else {
            label: {'closed_loop': loop, 'plant': plant}
            for label, (loop, plant) in engine_rows.items()},
    }
    print('\nSummary: ' + ', '.join(f'{k}={v:.3f}' if isinstance(v, float) else f'{k}={v}'
                                    for k, v in figures.items() if not isinstance(v, (dict,
                                                                                      list))))
    if args.json:
        write_json(args.json, figures)
    if args.out:
        for path in write_figures(args.out, timing, study):
            print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
