"""The one boundary to the QP backends (qpsolvers); nothing else in the package calls them.

Solves::

    minimise    1/2 z^T P z + q^T z
    subject to  G z <= h,   A z = b

with the backend named by the caller (``clarabel`` by default elsewhere), checked against
``qpsolvers.available_solvers``. With ``shortcut`` on and no equality constraints, the
unconstrained minimiser ``z = -P^-1 q`` is tried first: when it satisfies ``G z <= h`` it *is*
the QP optimum (the problem is strictly convex), and the backend is not called. Sparse-only
backends get CSC matrices. A failed or infeasible solve (qpsolvers' ``QPError``, or no solution
found) raises :class:`SolverError`; any other exception is a bug and propagates.

What a backend warns during a solve (Clarabel's ``UserWarning: Clarabel.rs terminated with
status PrimalInfeasible``, which a relaxed corner solve meets) is caught here, counted in
:attr:`QpSolver.warnings` and handed to the handler set with :func:`report_warnings_to` (a
node's logger), instead of going raw to stderr past the node's log.

qpsolvers is imported on first use: it loads every installed backend (most of a second), which
a process that never solves (the force controller, the plant) should not pay at start-up.
"""

import time
import warnings
from typing import NamedTuple

import numpy as np

from .errors import ConfigError, SolverError

# Backends that take an initial guess; the others ignore or warn about ``initvals``.
_WARM_STARTABLE = frozenset({'osqp', 'proxqp', 'qpswift', 'scs'})
_FEASIBILITY_TOLERANCE = 1e-9
_handler = [None]   # called with the text of each backend warning; None: Python's warnings


def report_warnings_to(handler):
    """Hand the text of every backend warning to ``handler(text)`` (None: back to Python's
    ``warnings``)."""
    _handler[0] = handler


class QpResult(NamedTuple):
    """A solved QP: the minimiser, how it was found, and the wall time of the solve [s]."""

    x: np.ndarray
    method: str
    solve_time: float


def available_solvers():
    """The installed qpsolvers backends, in qpsolvers' order."""
    import qpsolvers
    return list(qpsolvers.available_solvers)


class QpSolver:
    """A named qpsolvers backend with the unconstrained shortcut and warm start."""

    def __init__(self, name, shortcut=True):
        import qpsolvers
        if name not in qpsolvers.available_solvers:
            raise ConfigError(f'solver={name!r}: not installed, available: '
                              f'{", ".join(qpsolvers.available_solvers)}')
        self.name = name
        self.shortcut = shortcut
        self._qpsolvers = qpsolvers
        self._sparse = name in qpsolvers.sparse_solvers and name not in qpsolvers.dense_solvers
        self._previous = None
        self.warnings = 0   # backend warnings caught during solves

    def solve(self, p, q, g=None, h=None, a=None, b=None):
        """Return the :class:`QpResult` of the problem, or raise :class:`SolverError`."""
        start = time.perf_counter()
        if self.shortcut and a is None:
            x = -np.linalg.solve(p, q)
            if g is None or np.all(g @ x <= h + _FEASIBILITY_TOLERANCE):
                return QpResult(x, 'unconstrained', time.perf_counter() - start)
        qpsolvers = self._qpsolvers
        if self._sparse:
            from scipy import sparse
            p = sparse.csc_matrix(p)
            g = None if g is None else sparse.csc_matrix(g)
            a = None if a is None else sparse.csc_matrix(a)
        initvals = self._previous if self.name in _WARM_STARTABLE else None
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter('always')
                solution = qpsolvers.solve_problem(qpsolvers.Problem(p, q, g, h, a, b),
                                                   solver=self.name, initvals=initvals)
        except qpsolvers.exceptions.QPError as exc:
            # qpsolvers turns what a backend raises about the problem into these; anything
            # else is a bug, and propagates.
            raise SolverError(f'{self.name} failed: {exc}') from exc
        finally:
            self._report(caught)
        if not solution.found or solution.x is None or not np.all(np.isfinite(solution.x)):
            raise SolverError(f'{self.name} found no solution (infeasible or not converged)')
        self._previous = solution.x
        return QpResult(solution.x, self.name, time.perf_counter() - start)

    def _report(self, caught):
        self.warnings += len(caught)
        for record in caught:
            if _handler[0] is None:
                warnings.warn_explicit(record.message, record.category, record.filename,
                                       record.lineno)
            else:
                _handler[0](f'{self.name}: {record.message}')
