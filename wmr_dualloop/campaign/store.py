"""Where a campaign keeps its results: one file per finished run, and the Parquet table.

``DIR/runs/<key>.json`` holds the result of the run whose :func:`~.spec.run_key` is ``key``
(status, error, every metric, wall time, host, process, and the :data:`RESULTS_VERSION` of
the code that computed it). It is written to a temporary file and renamed into place, so an
interrupted campaign leaves finished runs whole and nothing half-written under a run's name; a
campaign started again with the same ``DIR`` skips every key already there. The key holds the
results version, so results of another version are never reused: their runs run again
(:meth:`RunStore.other_versions` counts them, for the message that says so).
``DIR/runs.parquet`` is rewritten at the end of a campaign with one row per run of its spec.
"""

import collections
import json
import os

import pyarrow as pa
import pyarrow.parquet as pq

# The version of the code paths that change a run's results: the control laws and their
# solvers, the plants and disturbances, the simulation loop, the metrics, and every
# parameter's default value (a run keyed by what it changes from the defaults would keep its
# key). Bump it in the commit that changes any of them, so stored results are not reused for
# runs whose results now differ; every stored run of a campaign is then run again once
# (docs/campaigns.md). A change that leaves every run bitwise the same keeps it.
RESULTS_VERSION = 1


class RunStore:
    """The finished runs' results under a directory, one JSON file per run key."""

    def __init__(self, directory):
        self.directory = directory
        os.makedirs(directory, exist_ok=True)

    def _path(self, key):
        return os.path.join(self.directory, f'{key}.json')

    def keys(self):
        """The keys of the finished runs."""
        return {name[:-5] for name in os.listdir(self.directory) if name.endswith('.json')}

    def get(self, key):
        """The result stored under ``key``."""
        with open(self._path(key), encoding='utf-8') as stream:
            return json.load(stream)

    def put(self, key, result):
        """Store ``result`` under ``key`` (atomically: whole or not at all), with the results
        version of this code."""
        temporary = self._path(key) + f'.{os.getpid()}.tmp'
        try:
            with open(temporary, 'w', encoding='utf-8') as stream:
                json.dump({**result, 'results_version': RESULTS_VERSION}, stream)
            os.replace(temporary, self._path(key))
        except BaseException:     # an interruption here leaves no stray file behind
            if os.path.exists(temporary):
                os.remove(temporary)
            raise

    def other_versions(self):
        """``{results version: count}`` of the stored results not of :data:`RESULTS_VERSION`
        (None: written before results carried a version)."""
        versions = collections.Counter(self.get(key).get('results_version')
                                       for key in self.keys())
        versions.pop(RESULTS_VERSION, None)
        return dict(versions)


def _column(values):
    """An Arrow array of one column; values of mixed kinds become their JSON text."""
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return pa.array([None if v is None else json.dumps(v) for v in values], pa.string())


def write_parquet(rows, path):
    """Write ``rows`` (dicts; a key missing from a row is null there) as a Parquet file."""
    names = list(dict.fromkeys(name for row in rows for name in row))
    table = pa.table({name: _column([row.get(name) for row in rows]) for name in names})
    pq.write_table(table, path)
    return path
