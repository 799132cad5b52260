"""The cost of one headless run, side by side with the same run at a reference commit.

A speed-up is a ratio, and machines here differ 4x and more in speed between sessions, so the
reference is measured in the same session, alternating with the current code: the reference
commit's tree is exported with ``git archive`` into a temporary directory, and each run is a
fresh interpreter (``python -c``) that imports the package from one tree, runs its own
``config/paper.yaml`` scenario once for a second (imports and caches), then times
``run_experiment`` over the duration. Both sides pay the same interpreter and import costs,
which the timing excludes.

Also measured here: what the plant's default integration (one RK4 step per inner period)
costs in accuracy: the run's torques replayed through the plant at 1 ms steps.
"""

import contextlib
import os
import statistics
import subprocess
import sys
import tempfile

import numpy as np

from ..core.config import replaced
from ..core.simulation import make_plant
from .options import DURATION

PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TIMED_RUN = """
import sys, time
sys.path.insert(0, sys.argv[1])
from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.simulation import run_experiment
config = load_experiment_config(sys.argv[2])
run_experiment(config, 1.0)
started, cpu = time.perf_counter(), time.process_time()
run_experiment(config, float(sys.argv[3]))
print(time.perf_counter() - started, time.process_time() - cpu)
"""


@contextlib.contextmanager
def reference_tree(revision):
    """A temporary directory holding the tree of git ``revision`` of this checkout; raises
    ``RuntimeError`` saying why when this is no git checkout or the revision is unknown."""
    with tempfile.TemporaryDirectory(prefix='wmr-reference-') as directory:
        export_commit(revision, directory)
        yield directory


def export_commit(revision, directory):
    """Write the tree of ``revision`` of this checkout into ``directory``."""
    try:
        archive = subprocess.run(['git', '-C', PACKAGE_ROOT, 'archive', revision],
                                 capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as error:
        detail = getattr(error, 'stderr', b'') or b''
        raise RuntimeError(f'cannot export {revision!r} from {PACKAGE_ROOT} (a git checkout '
                           f'is needed): {detail.decode(errors="replace").strip() or error}')
    subprocess.run(['tar', '-x', '-C', directory], input=archive, check=True)


def timed_run(tree, duration):
    """``(wall, CPU)`` time [s] of one ``duration`` headless run of ``tree``'s paper
    scenario."""
    result = subprocess.run([sys.executable, '-c', TIMED_RUN, tree,
                             os.path.join(tree, 'config', 'paper.yaml'), str(duration)],
                            capture_output=True, text=True, check=True)
    wall, cpu = result.stdout.split()[-2:]
    return float(wall), float(cpu)


def compare_with_reference(revision, duration=DURATION, repeats=3, progress=None):
    """Headless run times of this tree and of ``revision``, alternating ``repeats`` times:
    ``{'reference': [...], 'current': [...], 'speedup': median ratio, ...}``."""
    times = {'reference': [], 'current': []}
    with reference_tree(revision) as tree:
        for _ in range(repeats):
            for name, root in (('reference', tree), ('current', PACKAGE_ROOT)):
                times[name].append(timed_run(root, duration)[0])
                if progress is not None:
                    progress()
    medians = {name: statistics.median(values) for name, values in times.items()}
    return {'revision': revision, 'duration_s': duration, **times,
            'reference_median_s': medians['reference'], 'current_median_s': medians['current'],
            'speedup': medians['reference'] / medians['current'],
            'speedup_worst': min(times['reference']) / max(times['current'])}


def integration_error(config, trace, fine_step=0.001):
    """Largest position difference [m] between the run's plant and the same plant driven by
    the run's torques (held over each inner period) at RK4 steps of ``fine_step``."""
    plant = make_plant(replaced(config, 'scenario.plant', step=fine_step))
    plant.reset(trace.state[0])
    period = config.timing.inner_period
    positions = [plant.state[:2].copy()]
    for torques in trace.torques[:-1]:
        plant.step(torques, period)
        positions.append(plant.state[:2].copy())
    return float(np.max(np.hypot(*(np.array(positions) - trace.state[:, :2]).T)))
