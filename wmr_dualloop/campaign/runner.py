"""Running a campaign's runs on Dask distributed, each once, results streaming into the store.

The client submits every run whose key is not in the store yet (runs with the same key are
submitted once), one task per run, and stores each result as it arrives
(``distributed.as_completed``), so an interrupted campaign keeps every run that had finished
and the next one submits only the others. A task never raises: a run that raises comes back
as a result with ``status: raised`` and its error text, and the campaign goes on. A task
that got no result (its worker died: ``KilledWorker``; or the worker could not run it, e.g.
without this package) is reported as ``lost`` and not stored, so the next campaign runs it
again.

The cluster is either a local one, ``LocalCluster(n_workers, threads_per_worker=1,
processes=True)`` listening on 127.0.0.1 only (its HTTP endpoints, the dashboard where bokeh
is installed, on a free loopback port), with the workers' statistical profiler off (it samples
the running task's stack every 10 ms under the GIL, and a run is one long Python loop: it cost
about 3 % of each run's time; the dashboard's profile page stays empty), or the user's own
scheduler and workers
(``Client('tcp://host:port')``); the workers then need only this package installed: a task
carries the run's parameters, not files.
"""

import contextlib
import dataclasses
import json
import os
import socket
import time

import dask
import numpy as np
from dask.system import CPU_COUNT
from distributed import Client, LocalCluster, as_completed, get_worker
from tqdm import tqdm

from ..core.config import load_experiment_config
from ..core.metrics import compute_metrics
from ..core.simulation import run_experiment
from .store import RunStore


def execute(sections, duration):
    """One run on a worker: its result (status, metrics, wall and CPU time of the whole run,
    host, process)."""
    started, cpu = time.perf_counter(), time.process_time()
    result = {'status': 'ok', 'error': ''}
    try:
        trace = run_experiment(load_experiment_config(None, sections), duration)
        result.update(compute_metrics(trace), finite_state=bool(np.isfinite(trace.state).all()))
    except Exception as exc:  # the run's failure is its result; the campaign goes on
        result.update(status='raised', error=f'{type(exc).__name__}: {exc}')
    result.update(run_wall_time_s=time.perf_counter() - started,
                  run_cpu_time_s=time.process_time() - cpu, host=socket.gethostname(),
                  pid=os.getpid(), worker=get_worker().address)
    return result


@contextlib.contextmanager
def dask_client(workers=None, scheduler=None):
    """A :class:`distributed.Client` of the scheduler at ``scheduler``, or of a new local
    cluster of ``workers`` one-thread processes (default: the machine's cores)."""
    if scheduler:
        with Client(scheduler) as client:
            yield client
        return
    with dask.config.set({'distributed.worker.profile.enabled': False}), \
            LocalCluster(n_workers=workers or CPU_COUNT, threads_per_worker=1, processes=True,
                         host='127.0.0.1', dashboard_address='127.0.0.1:0') as cluster, \
            Client(cluster) as client:
        yield client


@dataclasses.dataclass
class Outcome:
    """What a campaign ran: a row per run of the spec and how each result was had."""

    rows: list
    executed: int        # results computed by this campaign
    reused: int          # distinct runs already in the store
    lost: int            # runs without a result: not stored, run again next time
    wall_time_s: float   # from the first submission to the last result


def _row(campaign, run, result):
    """A run's row: what it is (enough to run it again), then its result."""
    sampled = {f'param.{section}.{key}': value for section, params in run.sampled.items()
               for key, value in params.items()}
    return {'family': run.family, 'controller': run.controller, 'seed': run.seed,
            'duration_s': run.duration, 'key': run.key, **sampled, **result,
            'parameter_file': campaign.parameter_file,
            'overrides': json.dumps(run.overrides, sort_keys=True),
            'config': json.dumps(dataclasses.asdict(run.config), sort_keys=True)}


def run_campaign(campaign, out_dir, client, progress=True):
    """Run every run of ``campaign`` not yet in ``out_dir``'s store; return the
    :class:`Outcome`. An exception (KeyboardInterrupt included) cancels what is left.
    ``progress``: a bar of the runs (on a terminal)."""
    store = RunStore(os.path.join(out_dir, 'runs'))
    finished = store.keys()
    todo = {}
    for run in campaign.runs:
        if run.key not in finished:
            todo.setdefault(run.key, run)
    reused = len({run.key for run in campaign.runs} & finished)
    lost = {}
    started = time.perf_counter()
    futures = {client.submit(execute, run.sections, run.duration, key=f'wmr-run-{key}'): key
               for key, run in todo.items()}
    try:
        with tqdm(total=len(futures), desc='campaign', unit='run',
                  disable=None if progress else True) as bar:
            for future in as_completed(list(futures)):
                key = futures.pop(future)
                if future.status == 'finished':
                    store.put(key, future.result())
                else:    # 'error': the worker died or could not run it, or 'cancelled'
                    error = repr(future.exception()) if future.status == 'error' \
                        else future.status
                    lost[key] = {'status': 'lost', 'error': error}
                bar.update()
    except BaseException:
        client.cancel(list(futures))
        raise
    wall = time.perf_counter() - started
    results = {}
    rows = []
    for run in campaign.runs:
        if run.key not in results:
            results[run.key] = lost[run.key] if run.key in lost else store.get(run.key)
        rows.append(_row(campaign, run, results[run.key]))
    return Outcome(rows, len(todo) - len(lost), reused, len(lost), wall)
