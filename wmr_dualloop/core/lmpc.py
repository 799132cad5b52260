r"""Laguerre-function MPC on the linearised tracking-error model (paper eqs. 9-32).

Symbols: q~ = q_r - q -> ``error`` ``[e_x, e_y, e_theta]``; eta~ = eta_r - eta ->
``feedback`` (the error system's input, eq. 9); Delta eta~ -> ``increment``; eta_c = eta_r -
eta~ -> ``command`` (the desired velocity [v_c, omega_c]); mu -> ``coefficients``; h ->
``period`` (``timing.outer_period``); N_p, N_c -> ``prediction_horizon``, ``control_horizon``.

Error model (eq. 9), linearised about the reference, discretised with Euler (eq. 10)::

    q~(k+1) = A_h q~(k) + B_h eta~(k)
    A_h = [[1, 0, -v_r sin(th_r) h],      B_h = [[cos(th_r) h, 0],
           [0, 1,  v_r cos(th_r) h],             [sin(th_r) h, 0],
           [0, 0,  1             ]]              [0,           h]]

(the paper prints ``v_r sin(th_r) h`` in row 2 of A_h, a typo: the derivative of
``y' = v sin(th)`` is ``v cos(th)``). The augmented state ``x(k) = [q~(k); eta~(k-1)]`` (eq. 11)
is driven by the increments, which the Laguerre network parameterises per input,
``Delta eta~(k+m) = blockdiag(L_v(m)^T, L_w(m)^T) mu`` (eq. 19). The cost (eqs. 22-25)::

    J = sum_{m=1}^{N_p} x(k+m)^T Q x(k+m) + mu^T R_L mu = mu^T Omega mu + 2 mu^T Upsilon x(k) + c

with ``Q = C^T diag(state_weights) C`` (the paper: ``Q = C^T C``) and ``R_L = a I`` (paper
``a = 0.5``). Constraints (eqs. 26-27) are imposed over the first ``constraint_horizon`` steps,
on the command (``constraint_on: command``: ``|eta_c| <= eta_max``, ``|Delta eta_c| <=
Delta eta_max``) or on the error system's input (``feedback``: the same bounds on eta~,
Delta eta~). Both are box constraints on ``[Delta eta~(m); eta~(m)]``, linear in mu, so the
constraint matrix is built once and only its bounds change. ``terminal_constraint`` adds
Theorem 1's ``x(k+N_p) = 0``.

``increments_of: command`` lets the Laguerre network span the increments of the command
instead, ``Delta eta_c(k+m) = -blockdiag(L_v(m)^T, L_w(m)^T) nu``, so that
``Delta eta~(k+m) = Delta eta_r(k+m) + L(m)^T nu``: the reference's own increments enter the
prediction as known input (``eta~(k+m) = eta_r(k+m) - eta_c(k-1) + sum_{j<=m} L(j)^T nu``),
the bounds on the command no longer move with the reference, and ``nu = 0`` (hold the
previous command) always meets them. The weight stays the paper's: ``a |mu|^2`` with
``mu = mu_r + nu``, ``mu_r`` the basis's least-squares fit of ``Delta eta_r`` over the
horizon, so where the reference's increments lie in the span of the basis the problem is the
paper's under a change of variables (the tests check it). Where they do not (a step in
omega_r at the entry of a corner, which no sum of 8 Laguerre functions makes while keeping
the command's other increments within their bounds), the paper's problem is infeasible and
this one plans the corner within its bounds.

A reference the bounds cannot follow (a corner tighter than ``v_r / omega_max``, whose
omega_r steps past the bound) can make the problem infeasible: the Laguerre functions span no
increment sequence that keeps the command within its increment bounds through the step.
``infeasible: relax`` then solves once more with one slack s >= 0 added to every bound,
``G mu <= h + s``, at the cost ``J + w s^2`` (w = :data:`RELAX_WEIGHT`): the plan that
violates the bounds least, projected onto them row by row from the previous command
(:func:`onto_bounds`; ``method`` ``relaxed``). ``fail`` (default, the paper's) raises
:class:`SolverError`.

``linearisation: frozen`` (default) holds A_h, B_h at the current reference over the horizon,
as the paper assumes; ``along_horizon`` evaluates them at each predicted reference sample (on
the paper scenario it converges slower, docs/paper.md).
Either way the products of A_h collapse to sums, because ``A(i) A(j) = 0`` for this model
(only column 3 of A is non-zero and row 3 of A is zero)::

    A_h(m-1) ... A_h(j) = I + h sum_{l=j}^{m-1} A(l)

so the prediction matrices are cumulative sums, built in O(N_p N) per step instead of the
O(N_p^2) products of eq. 20 (equal to them; the tests check against eq. 20 literally).

The baseline MPC of :mod:`.mpc` is this same controller with the pulse basis (Laguerre pole 0,
N = N_c), which is what ordinary MPC with N_c free increments per input is.
"""

import dataclasses
import math
import time
from typing import NamedTuple, Optional

import numpy as np

from .errors import SolverError
from .laguerre import laguerre_basis
from .qp import QpSolver
from .reference_state import wrap_angle
from .validation import Validated, check_int, spec

# The relaxed solve's weight on the slack's square: a bound violated by 0.01 m/s (or rad/s)
# costs 100, beyond any tracking cost of a feasible plan (the paper's scenario: J < 3).
RELAX_WEIGHT = 1e6


@dataclasses.dataclass(frozen=True)
class LmpcConfig(Validated):
    """Horizons, weights, Laguerre network, constraints and QP backend of the outer loop."""

    prediction_horizon: int = spec('prediction horizon N_p [steps]', 20, kind=int, lo=1,
                                   hi=500)
    control_horizon: int = spec('control horizon N_c [steps]: stored sequence length, and the '
                                'MPC baseline decision length', 6, kind=int, lo=1, hi=500)
    constraint_horizon: int = spec('steps over which the constraints are imposed; 0 means N_c',
                                   0, kind=int, lo=0, hi=500)
    laguerre_terms: int = spec('Laguerre functions N per input', 8, kind=int, lo=1, hi=100)
    laguerre_pole: float = spec('Laguerre pole alpha', 0.8, lo=0.0, hi=1.0, hi_open=True)
    state_weights: tuple = spec('diagonal of the weight on [e_x, e_y, e_theta]',
                                (1.0, 1.0, 1.0), length=3, lo=0.0, hi=1e6, live=True)
    input_weight: float = spec('weight a of R_L = a I on the coefficients', 0.5, lo=0.0,
                               lo_open=True, hi=1e6, live=True)
    v_max: float = spec('bound on |v| [m/s]', 0.8, lo=0.0, lo_open=True, hi=100.0, live=True)
    omega_max: float = spec('bound on |omega| [rad/s]', 1.0, lo=0.0, lo_open=True, hi=100.0,
                            live=True)
    dv_max: float = spec('bound on |Delta v| per step [m/s]', 0.2, lo=0.0, lo_open=True,
                         hi=100.0, live=True)
    domega_max: float = spec('bound on |Delta omega| per step [rad/s]', 0.5, lo=0.0,
                             lo_open=True, hi=100.0, live=True)
    constraint_on: str = spec('what the bounds limit: the command eta_c or the feedback eta~',
                              'command', choices=('command', 'feedback'))
    linearisation: str = spec('error model held at the current reference or evaluated along '
                              'the horizon', 'frozen', choices=('frozen', 'along_horizon'))
    discretisation: str = spec('euler: eq. 10 as printed, at the sample; midpoint: at the '
                               'half period, with the reference velocity change the held '
                               'command does not follow', 'midpoint',
                               choices=('euler', 'midpoint'))
    terminal_constraint: bool = spec('impose x(k+N_p) = 0 (Theorem 1)', False, kind=bool)
    solver: str = spec('qpsolvers backend', 'clarabel', kind=str)
    unconstrained_shortcut: bool = spec('skip the backend when the unconstrained optimum is '
                                        'feasible', True, kind=bool)
    increments_of: str = spec('what the Laguerre network spans: the increments of the '
                              'feedback eta~ (the paper), or of the command eta_c (the '
                              'reference\'s own change then enters the prediction as known)',
                              'feedback', choices=('feedback', 'command'))
    infeasible: str = spec('when a solve fails (the bounds admit no plan): fail (the motion '
                           'controller falls back to the stored plan or the previous command), '
                           'or relax (solve again with every bound widened by one least slack, '
                           'the plan then projected onto the bounds)', 'fail',
                           choices=('fail', 'relax'))

    def __post_init__(self):
        super().__post_init__()
        # Both horizons index into the prediction, so neither may exceed it.
        check_int('constraint_horizon', self.constraint_horizon, 0, self.prediction_horizon)
        check_int('control_horizon', self.control_horizon, 1, self.prediction_horizon)

    @property
    def constrained_steps(self):
        """Number of steps carrying constraints."""
        return self.constraint_horizon or self.control_horizon

    @property
    def velocity_bounds(self):
        """``eta_max = [v_max, omega_max]``."""
        return np.array([self.v_max, self.omega_max])

    @property
    def increment_bounds(self):
        """``Delta eta_max = [dv_max, domega_max]``."""
        return np.array([self.dv_max, self.domega_max])


class ReferenceWindow(NamedTuple):
    """The reference sampled at ``k-1, k, ..., k+N_p`` (N_p + 2 rows)."""

    theta: np.ndarray      # (N_p + 2,) theta_r
    velocity: np.ndarray   # (N_p + 2, 2) [v_r, omega_r]
    position: Optional[np.ndarray] = None   # (N_p + 2, 2) [x_r, y_r] (the nonlinear MPC's)

    @property
    def v(self):
        """v_r samples."""
        return self.velocity[:, 0]

    @property
    def omega(self):
        """omega_r samples."""
        return self.velocity[:, 1]


def command_bounds(config: LmpcConfig, reference_velocity):
    """``(lo, hi)`` (n, 2) of the commands and ``(d_lo, d_hi)`` (n, 2) of their increments
    that ``config``'s bounds allow, for the reference velocities at ``k-1 .. k+n-1``: the
    bounds themselves (``constraint_on: command``), or the feedback's bounds about the
    reference (``feedback``: eta_c = eta_r - eta~)."""
    eta_max, d_max = config.velocity_bounds, config.increment_bounds
    reference_velocity = np.asarray(reference_velocity, float)
    if config.constraint_on == 'feedback':
        now = reference_velocity[1:]
        change = np.diff(reference_velocity, axis=0)
        return now - eta_max, now + eta_max, change - d_max, change + d_max
    n = len(reference_velocity) - 1
    return (np.tile(-eta_max, (n, 1)), np.tile(eta_max, (n, 1)),
            np.tile(-d_max, (n, 1)), np.tile(d_max, (n, 1)))


def onto_bounds(commands, previous, lo, hi, d_lo, d_hi):
    """``commands`` (n, 2) moved onto the bounds row by row: each within the increment bounds
    ``[d_lo, d_hi]`` of the row before (``previous`` before the first), then within the
    velocity bounds ``[lo, hi]`` (all (n, 2)); rows already within them are kept as they are.
    In floats: it runs at every solve, over up to N_p rows."""
    before = [float(previous[0]), float(previous[1])]
    rows = []
    columns = (np.asarray(b, float).tolist() for b in (commands, lo, hi, d_lo, d_hi))
    for row, low, high, step_lo, step_hi in zip(*columns):
        before = [min(max(min(max(r, b + dl), b + dh), l_), h_) for r, b, dl, dh, l_, h_ in
                  zip(row, before, step_lo, step_hi, low, high)]
        rows.append(before)
    return np.array(rows, dtype=float).reshape(-1, 2)


class Plan(NamedTuple):
    """An optimal sequence at step k (row m is step k+m, m = 0 .. N_p-1)."""

    increments: np.ndarray        # (N_p, 2) Delta eta~(k+m)
    feedback: np.ndarray          # (N_p, 2) eta~(k+m)
    commands: np.ndarray          # (N_p, 2) eta_c(k+m) = eta_r(k+m) - eta~(k+m)
    predicted_errors: np.ndarray  # (N_p + 1, 3) q~*(k+m|k), m = 0 .. N_p
    coefficients: np.ndarray      # (2N,) mu
    cost: float                   # J at the optimum (including the constant term)
    method: str                   # 'unconstrained' or the backend's name
    solve_time: float             # [s], build + solve
    # What the motion controller hands on (:meth:`.motion_controller.MotionController.
    # planned_sequence`), set when it adopts the plan: every row within the bounds, and the
    # poses predicted at the start of each.
    sequence: Optional[np.ndarray] = None   # (N_p, 2)
    poses: Optional[np.ndarray] = None      # (N_p, 3) [x, y, theta]


class PredictiveController:
    """Linear MPC of the error system with increments spanned by a per-input basis.

    ``basis`` is the ``(N_p, n)`` matrix whose row m holds the n basis functions at step m
    (the same basis for both inputs); :class:`LmpcController` and :class:`.mpc.MpcController`
    differ only in it.
    """

    def __init__(self, config: LmpcConfig, basis, period, command_ramp=0.0):
        self.config = config
        self.period = period
        horizon = config.prediction_horizon
        n = basis.shape[1]
        # lb[m] maps mu to Delta eta~(k+m); lc[m] = sum_{j<=m} lb[j] maps it to the change of
        # eta~ since k-1. One extra column carries the known part of the input (eta~(k-1) and
        # the reference's own change over each period) through the same recursions.
        lb = np.zeros((horizon, 2, 2 * n + 1))
        lb[:, 0, :n] = basis
        lb[:, 1, n:2 * n] = basis
        lc = np.cumsum(lb, axis=0)
        self._lc_basis = np.ascontiguousarray(lc[:, :, :2 * n])
        # The inner loop ramps each new command over ``command_ramp`` seconds, so over period k
        # the robot receives on average eta_c(k) - (T_r / 2h) Delta eta_c(k): the model's input
        # is eta~(k) + c (Delta eta_r(k) - Delta eta~(k)) with c = T_r / (2h).
        self._ramp_share = command_ramp / (2.0 * period)
        self._lc_model = lc - self._ramp_share * lb
        # With the model frozen over the horizon, the running sums of the prediction do not
        # depend on the step: keep them, so a step only scales and adds three matrices.
        model = self._lc_model[:, :, :2 * n]
        self._steps = np.arange(1.0, horizon + 1)
        steps_in = self._steps[:, None]
        self._sum_v = np.cumsum(model[:, 0], axis=0)
        self._sum_w = np.cumsum(model[:, 1], axis=0)
        self._arc_w = steps_in * self._sum_w - np.cumsum(steps_in * model[:, 1], axis=0)
        self._n = 2 * n
        steps = config.constrained_steps
        rows = np.concatenate([lb[:steps, :, :2 * n], lc[:steps, :, :2 * n]]).reshape(-1, 2 * n)
        self._g = np.vstack([rows, -rows])
        self._weights = np.tile(np.asarray(config.state_weights), horizon)
        self._hessian_reg = config.input_weight * np.eye(2 * n)
        self._basis_fit = np.linalg.pinv(basis)
        self._eta_max = np.tile(config.velocity_bounds, (steps, 1))
        self._d_max = np.tile(config.increment_bounds, (steps, 1))
        self.solver = QpSolver(config.solver, config.unconstrained_shortcut)
        # Its own backend instance: the relaxed problem has one variable more, which a warm
        # start from the plain one's solution would not fit.
        self._relaxed_solver = QpSolver(config.solver, shortcut=False)
        # [G, -1; 0, -1]: every bound widened by the slack s, and s >= 0.
        self._g_relaxed = np.zeros((len(self._g) + 1, self._n + 1))
        self._g_relaxed[:-1, :-1], self._g_relaxed[:, -1] = self._g, -1.0

    @property
    def variables(self):
        """Number of decision variables (2 N)."""
        return self._n

    def _relaxed(self, hessian, gradient, bounds, a, b):
        """The solve of ``infeasible: relax`` (module docstring): ``[mu; s]`` with the slack
        ``s >= 0`` on every bound; the result's ``x`` is mu alone."""
        n = self._n
        p = np.zeros((n + 1, n + 1))
        p[:n, :n], p[n, n] = hessian, RELAX_WEIGHT
        a = None if a is None else np.hstack([a, np.zeros((len(a), 1))])
        result = self._relaxed_solver.solve(p, np.append(gradient, 0.0), self._g_relaxed,
                                            np.append(bounds, 0.0), a, b)
        return result._replace(x=result.x[:n], method='relaxed')

    def prediction(self, error, known_input, window: ReferenceWindow):
        """Return ``(P, F)``: ``q~(k+m) = F[m] + P[m] @ mu`` for m = 1 .. N_p.

        ``P`` is ``(N_p, 3, 2N)``; ``F`` (N_p, 3) includes the response to ``known_input``
        (N_p, 2), the input the model sees besides the increments.
        """
        cfg = self.config
        h = self.period
        theta, v = window.theta, window.v
        if cfg.discretisation == 'midpoint':
            # Half a period on: the average of each sample and the next, the heading through
            # its wrapped difference.
            theta = theta[1:-1] + 0.5 * wrap_angle(theta[2:] - theta[1:-1])
            v = 0.5 * (v[1:-1] + v[2:])
        else:
            theta, v = theta[1:-1], v[1:-1]
        if cfg.linearisation == 'frozen':
            return self._frozen_prediction(error, known_input, theta[0], v[0])
        cos, sin = np.cos(theta), np.sin(theta)
        # C_a(m) = sum_{l<m} a_l with a = -v_r sin(th_r), b = v_r cos(th_r) (column 3 of A).
        cum_a = np.cumsum(-v * sin)
        cum_b = np.cumsum(v * cos)
        columns = np.concatenate([self._lc_model[:, :, :self._n], known_input[:, :, None]],
                                 axis=2)
        # One cumulative sum over the horizon gives the five running sums the products of
        # A_h collapse to (module docstring), for every column at once.
        lc_v, lc_w = columns[:, 0, :], columns[:, 1, :]
        terms = np.stack([cos[:, None] * lc_v, sin[:, None] * lc_v, lc_w,
                          cum_a[:, None] * lc_w, cum_b[:, None] * lc_w], axis=1)
        sums = np.cumsum(terms, axis=0)
        s_w = sums[:, 2]
        p = np.empty((len(theta), 3, columns.shape[2]))
        p[:, 0] = h * sums[:, 0] + h * h * (cum_a[:, None] * s_w - sums[:, 3])
        p[:, 1] = h * sums[:, 1] + h * h * (cum_b[:, None] * s_w - sums[:, 4])
        p[:, 2] = h * s_w
        free = p[:, :, -1].copy()
        free[:, 0] += error[0] + h * cum_a * error[2]
        free[:, 1] += error[1] + h * cum_b * error[2]
        free[:, 2] += error[2]
        return p[:, :, :-1], free

    def _frozen_prediction(self, error, known_input, theta, v):
        """:meth:`prediction` with A_h, B_h constant over the horizon: the same sums, with the
        increments' part precomputed; only the known input is summed per step."""
        h = self.period
        cos, sin = math.cos(theta), math.sin(theta)
        a, b = -v * sin, v * cos
        p = np.empty((len(self._steps), 3, self._n))
        p[:, 0] = (h * cos) * self._sum_v + (h * h * a) * self._arc_w
        p[:, 1] = (h * sin) * self._sum_v + (h * h * b) * self._arc_w
        p[:, 2] = h * self._sum_w
        sums = np.cumsum(np.column_stack([known_input, self._steps * known_input[:, 1]]),
                         axis=0)
        arc = self._steps * sums[:, 1] - sums[:, 2]
        free = np.empty((len(self._steps), 3))
        drift = self._steps * (h * error[2])
        free[:, 0] = error[0] + a * drift + (h * cos) * sums[:, 0] + (h * h * a) * arc
        free[:, 1] = error[1] + b * drift + (h * sin) * sums[:, 0] + (h * h * b) * arc
        free[:, 2] = error[2] + h * sums[:, 1]
        return p, free

    def cost_matrices(self, error, previous_feedback, window: ReferenceWindow):
        """Return ``(H, g, c, P, F)`` with ``J(mu) = mu^T H mu + 2 g^T mu + c`` (eqs. 24-25:
        H = Omega, g = Upsilon x(k)) and the predicted errors ``F + P mu`` (N_p x 3)."""
        return self._cost_matrices(
            error, self._known_feedback(previous_feedback, window.velocity), window)

    def _cost_matrices(self, error, known, window):
        """:meth:`cost_matrices` for ``known`` (:meth:`_known_feedback`)."""
        cfg = self.config
        n = self._n
        reference = window.velocity
        if cfg.discretisation == 'midpoint':
            known = known + 0.5 * (reference[2:] - reference[1:-1])
        if self._ramp_share and cfg.increments_of == 'feedback':
            known = known + self._ramp_share * (reference[1:-1] - reference[:-2])
        p_steps, free = self.prediction(np.asarray(error, float), known, window)
        p = p_steps.reshape(-1, n)
        free_flat = free.reshape(-1)
        pw = p.T * self._weights
        constant = float(free_flat @ (self._weights * free_flat))
        gradient = pw @ free_flat
        if cfg.increments_of == 'command':
            # a |nu + mu_r|^2: the paper's a |mu|^2 with mu = mu_r + nu, mu_r the basis's
            # least-squares fit of the reference's increments.
            fit = (self._basis_fit @ np.diff(reference[:-1], axis=0)).T.reshape(-1)
            gradient = gradient + cfg.input_weight * fit
            constant += cfg.input_weight * float(fit @ fit)
        return pw @ p + self._hessian_reg, gradient, constant, p_steps, free

    def _known_feedback(self, previous_feedback, reference):
        """(N_p, 2) the part of eta~(k+m) that the decision variables do not move:
        eta~(k-1) (``increments_of: feedback``), or eta_r(k+m) - eta_c(k-1) (``command``)."""
        horizon = self.config.prediction_horizon
        if self.config.increments_of == 'feedback':
            return np.broadcast_to(previous_feedback, (horizon, 2))
        return previous_feedback + (reference[1:-1] - reference[0])

    def solve(self, error, previous_feedback, window: ReferenceWindow):
        """Solve at step k for ``error`` q~(k) and ``previous_feedback`` eta~(k-1).

        Raises :class:`SolverError` when the backend fails or the problem is infeasible.
        """
        start = time.perf_counter()
        cfg = self.config
        previous_feedback = np.asarray(previous_feedback, float)
        known = self._known_feedback(previous_feedback, window.velocity)
        hessian, gradient, constant, p, free = self._cost_matrices(error, known, window)
        a = b = None
        if cfg.terminal_constraint:
            a = np.vstack([p[-1], self._lc_basis[-1]])
            b = -np.concatenate([free[-1], known[-1]])
        # J = mu^T H mu + 2 g^T mu has the minimiser of 1/2 mu^T H mu + g^T mu.
        bounds = self._bound_vector(known, window)
        try:
            result = self.solver.solve(hessian, gradient, self._g, bounds, a, b)
        except SolverError:
            if cfg.infeasible != 'relax':
                raise
            result = self._relaxed(hessian, gradient, bounds, a, b)
        mu = result.x
        predicted = np.empty((len(free) + 1, 3))
        predicted[0] = error
        predicted[1:] = free + p @ mu
        feedback = known + self._lc_basis @ mu
        if result.method == 'relaxed':
            # Outside the bounds by the slack: the commands projected onto them.
            reference = window.velocity[:-1]
            commands = onto_bounds(reference[1:] - feedback, reference[0] - previous_feedback,
                                   *command_bounds(cfg, reference))
            feedback = reference[1:] - commands
        increments = np.diff(feedback, axis=0, prepend=previous_feedback[None])
        cost = float(mu @ hessian @ mu + 2.0 * gradient @ mu + constant)
        commands = window.velocity[1:-1] - feedback
        return Plan(increments, feedback, commands, predicted, mu, cost,
                    result.method, time.perf_counter() - start)

    def _bound_vector(self, known, window):
        """``h`` of ``G mu <= h``: the upper bounds on the decision's part of
        ``[Delta eta~(m); eta~(m)]`` over the constrained steps, then the negated lower
        bounds: the bounds on eta~ (``constraint_on: feedback``) or on eta_c = eta_r - eta~
        (``command``), less ``known``, the part the decision does not move."""
        cfg = self.config
        steps = cfg.constrained_steps
        eta_max, d_max = self._eta_max, self._d_max
        reference = window.velocity[:steps + 1]
        known = known[:steps]
        change = reference[1:] - reference[:-1]
        # The known part's own increments: the reference's, when the command's are spanned.
        known_increment = change if cfg.increments_of == 'command' else 0.0
        if cfg.constraint_on == 'feedback':
            inc_centre, val_centre = -known_increment, -known
        else:
            inc_centre = change - known_increment
            val_centre = reference[1:] - known
        inc_lo, inc_hi = inc_centre - d_max, inc_centre + d_max
        val_lo, val_hi = val_centre - eta_max, val_centre + eta_max
        return np.concatenate([inc_hi.reshape(-1), val_hi.reshape(-1),
                               -inc_lo.reshape(-1), -val_lo.reshape(-1)])


class LmpcController(PredictiveController):
    """The paper's LMPC: the increments are spanned by N Laguerre functions per input."""

    def __init__(self, config: LmpcConfig, period, command_ramp=0.0):
        super().__init__(config, laguerre_basis(config.laguerre_pole, config.laguerre_terms,
                                                config.prediction_horizon), period, command_ramp)
