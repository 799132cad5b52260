r"""Nonlinear MPC on the unicycle kinematics through CasADi: a baseline (``controller: nmpc``).

At step k, with the pose ``q_0 = q_r(k) - q~(k)`` (odom frame), the previous command
``u_{-1} = eta_c(k-1) = eta_r(k-1) - eta~(k-1)``, the reference poses ``r_m = q_r(k+m)`` and
velocities ``eta_r(k+m)``, a multiple-shooting NLP over the poses ``q_1 .. q_{N_p}`` and the
commands ``u_0 .. u_{N_p-1}`` (``u_m = eta_c(k+m)``)::

    minimise   sum_{m=1}^{N_p} (r_m - q_m)^T Q (r_m - q_m) + a sum_{m=0}^{N_p-1} |Delta eta~_m|^2
    subject to q_{m+1} = F(q_m, u_{m-1}, u_m)                         m = 0 .. N_p-1
               |u_m| <= eta_max,   |u_m - u_{m-1}| <= Delta eta_max     m = 0 .. N_p-1

- ``F``: the pose after one period h of the kinematics ``x' = v cos(theta)``, ``y' = v
  sin(theta)``, ``theta' = omega`` under the velocity the inner loop tracks: the smoothstep
  from ``u_{m-1}`` to ``u_m`` over ``timing.command_ramp`` T_r (:mod:`.force_controller`),
  then ``u_m`` held; classic RK4 in steps of at most T_r / 2 (one step over h without a
  ramp), the ramp's end on a step boundary (about 2 um per period at the paper's h = 0.2 s
  when the command changes by the increment bounds each step). The LMPC's model accounts for
  the ramp by its average over the period (the ramp share of :mod:`.lmpc`); with that average
  here, the paper scenario's RMS error was 0.64 mm instead of 0.51 mm over 10-20 s;
- ``Delta eta~_m = (eta_r(k+m) - u_m) - (eta_r(k+m-1) - u_{m-1})``: the increments of the
  error system's input, the ones the LMPC and the MPC weight (for the MPC baseline with
  ``N_c = N_p`` the cost above is its cost before linearisation);
- ``Q = diag(lmpc.state_weights)``, ``a = lmpc.input_weight``, the bounds ``lmpc.v_max, ...``
  and the horizon ``lmpc.prediction_horizon``: the LMPC's, imposed on every one of the N_p
  commands (``lmpc.constraint_on: feedback`` bounds ``eta~ = eta_r - u`` and its increments
  instead, as there). The heading error is ``theta_r - theta`` with the reference's headings
  unwrapped along the window and ``theta_0 = theta_r(k) - e_theta`` (e_theta wrapped), so it
  is continuous over the horizon.

Solvers (``nmpc.method``): ``ipopt`` (interior point, MUMPS) or ``sqp`` (CasADi's
``sqpmethod`` with the Gauss-Newton Hessian of the residuals, each QP by ``nmpc.qp_solver``,
``qrqp`` (CasADi's active set) or ``osqp``). Every step solves (no trigger), warm-started from
the previous solution shifted by one step (its last stage repeated); the first solve starts
from the reference velocities, clipped to the velocity bounds and, row by row from the
previous command, to the increment bounds, and the poses they lead to. A solver that reports
failure, or a solution outside the bounds by more than :data:`BOUND_TOLERANCE`, raises
:class:`SolverError` (the motion controller then falls back, as for the LMPC); within the
tolerance the commands are projected onto the bounds, row after row, so that every published
row is within the velocity bounds and each within the increment bounds of the one before.

CasADi is an optional dependency (``pip install wmr_dualloop[nmpc]``), imported when an
:class:`NmpcController` is built.
"""

import dataclasses
import time

import numpy as np

from .errors import ConfigError, SolverError
from .lmpc import LmpcConfig, Plan, ReferenceWindow, command_bounds, onto_bounds
from .reference_state import wrap_angle
from .validation import Validated, spec

METHODS = ('ipopt', 'sqp')
QP_SOLVERS = ('qrqp', 'osqp')
BOUND_TOLERANCE = 1e-5   # largest bound violation of a solution accepted (then projected)


@dataclasses.dataclass(frozen=True)
class NmpcConfig(Validated):
    """The NLP solver of the nonlinear MPC; horizon, weights and bounds are the LMPC's."""

    method: str = spec('NLP solver of the nonlinear MPC: ipopt (interior point) or sqp '
                       '(CasADi sqpmethod)', 'ipopt', choices=METHODS)
    qp_solver: str = spec('QP solver of the sqp method (CasADi conic plugin)', 'qrqp',
                          choices=QP_SOLVERS)
    max_iterations: int = spec('iteration limit of the NLP solver per step; a step that '
                               'reaches it fails (fallback)', 100, kind=int, lo=1, hi=10000)
    tolerance: float = spec('convergence tolerance of the NLP solver (optimality and '
                            'constraint violation)', 1e-6, lo=1e-12, hi=1e-2)


def _import_casadi():
    try:
        import casadi
    except ImportError:
        raise ConfigError('controller=nmpc needs CasADi: pip install '
                          '\'wmr_dualloop[nmpc]\'') from None
    return casadi


class NmpcController:
    """The nonlinear MPC; :meth:`solve` has the call of :meth:`.lmpc.PredictiveController.solve`
    and needs the reference positions in the window (``ReferenceWindow.position``)."""

    def __init__(self, config: LmpcConfig, nmpc: NmpcConfig, period, command_ramp=0.0):
        self.config = config
        self.nmpc = nmpc
        self.period = period
        self._ramp = command_ramp
        self._horizon = config.prediction_horizon
        self._casadi = _import_casadi()
        self._solver, self._predict = self._build()
        self.method = 'ipopt' if nmpc.method == 'ipopt' else f'sqpmethod/{nmpc.qp_solver}'
        self.iterations = 0       # of the NLP solver in the last solve
        self.reset()

    def reset(self):
        """Forget the previous solution: the next solve starts from the reference."""
        self._previous = None     # the last solution: x0, lam_x0, lam_g0 of the NLP

    def _build(self):
        """The NLP solver and the prediction ``(q_0, u_{-1}, U) -> poses`` (first guesses)."""
        ca = self._casadi
        cfg, n = self.config, self._horizon
        state, before, after = ca.SX.sym('q', 3), ca.SX.sym('u0', 2), ca.SX.sym('u1', 2)
        step = ca.Function('F', [state, before, after],
                           [self._period_map(ca, state, before, after)])
        poses, commands = ca.SX.sym('X', 3, n), ca.SX.sym('U', 2, n)
        start, previous = ca.SX.sym('q0', 3), ca.SX.sym('u_prev', 2)
        reference_poses = ca.SX.sym('R', 3, n)
        reference_velocity = ca.SX.sym('E', 2, n + 1)   # eta_r(k-1 .. k+N_p-1)
        # The cost is the sum of squares of these residuals.
        root_q, root_a = ca.DM(np.sqrt(cfg.state_weights)), np.sqrt(cfg.input_weight)
        residuals, defects, increments = [], [], []
        pose, command_before, rolled, rolled_pose = start, previous, [], start
        for m in range(n):
            command = commands[:, m]
            defects.append(poses[:, m] - step(pose, command_before, command))
            rolled_pose = step(rolled_pose, command_before, command)
            rolled.append(rolled_pose)
            residuals.append(root_q * (reference_poses[:, m] - poses[:, m]))
            change = (reference_velocity[:, m + 1] - command) \
                - (reference_velocity[:, m] - command_before)
            residuals.append(root_a * change)
            increments.append(command - command_before)
            pose, command_before = poses[:, m], command
        decision = ca.vertcat(ca.vec(poses), ca.vec(commands))
        parameters = ca.vertcat(start, previous, ca.vec(reference_poses),
                                ca.vec(reference_velocity))
        residual = ca.vertcat(*residuals)
        constraints = ca.vertcat(*defects, *increments)
        nlp = {'x': decision, 'p': parameters, 'f': ca.dot(residual, residual),
               'g': constraints}
        options = self._options()
        if self.nmpc.method == 'sqp':
            # Gauss-Newton: 2 J^T J of the residuals, positive semi-definite, so every QP is
            # convex (OSQP requires it) without regularising a curvature that is not there.
            jacobian = ca.jacobian(residual, decision)
            weight_f, weight_g = ca.SX.sym('lam_f'), ca.SX.sym('lam_g', constraints.shape[0])
            options['hess_lag'] = ca.Function(
                'nlp_hess_l', [decision, parameters, weight_f, weight_g],
                [2 * weight_f * (jacobian.T @ jacobian)])
        solver = ca.nlpsol('nmpc', 'ipopt' if self.nmpc.method == 'ipopt' else 'sqpmethod',
                           nlp, options)
        predict = ca.Function('predict', [start, previous, commands], [ca.horzcat(*rolled)])
        return solver, predict

    def predict_poses(self, pose, previous_command, commands):
        """The poses ``(N_p, 3)`` the model predicts at ``k+1 .. k+N_p`` from ``pose`` at k
        under ``commands`` (N_p, 2) after ``previous_command``."""
        return np.asarray(self._predict(pose, previous_command, np.asarray(commands).T)).T

    def _period_map(self, ca, state, before, after):
        """The pose after one period h from ``state`` under the inner loop's command: the
        smoothstep from ``before`` to ``after`` over the ramp, then ``after`` held; RK4 in
        steps of at most half the ramp, the ramp's end on a step boundary."""
        h, ramp = self.period, min(self._ramp, self.period)

        def rate(q, u):
            return ca.vertcat(u[0] * ca.cos(q[2]), u[0] * ca.sin(q[2]), u[1])

        def command(t):
            if t >= ramp:
                return after
            u = t / ramp
            return before + (after - before) * (u * u * (3.0 - 2.0 * u))
        edges = [0.0]
        if ramp > 0.0:
            edges += [ramp / 2.0, ramp]
        hold = h - edges[-1]
        if hold > 1e-12:
            count = max(1, int(np.ceil(hold / (ramp / 2.0 if ramp > 0.0 else h) - 1e-9)))
            edges += list(edges[-1] + hold * np.arange(1, count + 1) / count)
        q = state
        for t0, t1 in zip(edges[:-1], edges[1:]):
            dt, mid = t1 - t0, (t0 + t1) / 2.0
            k1 = rate(q, command(t0))
            k2 = rate(q + dt / 2 * k1, command(mid))
            k3 = rate(q + dt / 2 * k2, command(mid))
            k4 = rate(q + dt * k3, command(t1))
            q = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return q

    def _options(self):
        nmpc = self.nmpc
        if nmpc.method == 'ipopt':
            return {'print_time': False, 'ipopt.print_level': 0, 'ipopt.sb': 'yes',
                    'ipopt.max_iter': nmpc.max_iterations, 'ipopt.tol': nmpc.tolerance,
                    'ipopt.constr_viol_tol': nmpc.tolerance}
        if nmpc.qp_solver == 'osqp':
            # At 1e-10 a QP of the paper scenario took OSQP 1.6 s; at 1e-8 the RMS is the same.
            qp = {'osqp': {'verbose': False, 'eps_abs': 1e-8, 'eps_rel': 1e-8,
                           'polish': True, 'max_iter': 4000}, 'warm_start_primal': True}
        else:
            qp = {'print_iter': False, 'print_header': False, 'print_info': False}
        qp['error_on_fail'] = False
        return {'print_time': False, 'print_header': False, 'print_iteration': False,
                'print_status': False, 'qpsol': nmpc.qp_solver, 'qpsol_options': qp,
                'max_iter': nmpc.max_iterations, 'tol_pr': nmpc.tolerance,
                'tol_du': nmpc.tolerance, 'error_on_fail': False}

    def solve(self, error, previous_feedback, window: ReferenceWindow):
        """Solve at step k for ``error`` q~(k) and ``previous_feedback`` eta~(k-1); the
        :class:`.lmpc.Plan` (``coefficients``: the NLP's solution, poses then commands).

        Raises :class:`SolverError` when the solver fails or its solution leaves the bounds.
        """
        started = time.perf_counter()
        n = self._horizon
        error = np.asarray(error, float)
        velocity = np.asarray(window.velocity, float)
        previous = velocity[0] - np.asarray(previous_feedback, float)
        theta = window.theta[1] + np.concatenate(
            [[0.0], np.cumsum(wrap_angle(np.diff(window.theta[1:])))])
        reference = np.column_stack([window.position[1:], theta])    # q_r(k .. k+N_p)
        start = reference[0] - error
        start[2] = reference[0, 2] - wrap_angle(error[2])
        parameters = np.concatenate([start, previous, reference[1:].reshape(-1),
                                     velocity[:n + 1].reshape(-1)])
        lo, hi, d_lo, d_hi = command_bounds(self.config, velocity[:n + 1])
        if self._previous is None:
            # Within the increment bounds from the previous command too: from a feasible
            # point the SQP's line search does not stall (a robot reversing at 0.5 m/s did).
            commands = onto_bounds(np.clip(velocity[1:n + 1], lo, hi), previous, lo, hi,
                                   d_lo, d_hi)
            poses = self.predict_poses(start, previous, commands)
            guess = {'x0': np.concatenate([poses.reshape(-1), commands.reshape(-1)])}
        else:
            guess = {key: self._shifted(value) for key, value in self._previous.items()}
            # The headings on the branch of this step's start (theta_r may wrap between steps).
            turns = np.round((start[2] - self._previous['x0'][2]) / (2.0 * np.pi))
            guess['x0'][2:3 * n:3] += 2.0 * np.pi * turns
        inf = np.full(3 * n, np.inf)
        result = self._solver(
            p=parameters, **guess,
            lbx=np.concatenate([-inf, lo.reshape(-1)]), ubx=np.concatenate([inf, hi.reshape(-1)]),
            lbg=np.concatenate([np.zeros(3 * n), d_lo.reshape(-1)]),
            ubg=np.concatenate([np.zeros(3 * n), d_hi.reshape(-1)]))
        stats = self._solver.stats()
        self.iterations = int(stats['iter_count'])
        if not stats['success']:
            self.reset()
            raise SolverError(f'{self.method} failed: {stats["return_status"]}')
        solution = np.asarray(result['x']).reshape(-1)
        poses = solution[:3 * n].reshape(n, 3)
        commands = self._project(solution[3 * n:].reshape(n, 2), previous, lo, hi, d_lo, d_hi)
        self._previous = {'x0': np.concatenate([solution[:3 * n], commands.reshape(-1)]),
                          'lam_x0': np.asarray(result['lam_x']).reshape(-1),
                          'lam_g0': np.asarray(result['lam_g']).reshape(-1)}
        predicted = np.empty((n + 1, 3))
        predicted[0] = error
        predicted[1:] = reference[1:] - poses
        predicted[:, 2] = wrap_angle(predicted[:, 2])
        feedback = velocity[1:n + 1] - commands
        increments = np.diff(feedback, axis=0, prepend=np.asarray(previous_feedback, float)[None])
        return Plan(increments, feedback, commands, predicted, solution, float(result['f']),
                    self.method, time.perf_counter() - started)

    def _shifted(self, vector):
        """A vector laid out as the NLP's variables or constraints (N_p rows of 3, then of
        2) one step on: each block without its first row, its last row repeated."""
        n = self._horizon
        blocks = (vector[:3 * n].reshape(n, 3), vector[3 * n:].reshape(n, 2))
        return np.concatenate([np.vstack([b[1:], b[-1:]]).reshape(-1) for b in blocks])

    @staticmethod
    def _project(commands, previous, lo, hi, d_lo, d_hi):
        """``commands`` moved onto the bounds row by row; SolverError if any row is further
        than :data:`BOUND_TOLERANCE` from them."""
        projected = onto_bounds(commands, previous, lo, hi, d_lo, d_hi)
        off = np.max(np.abs(projected - commands), axis=1)
        far = np.nonzero(off > BOUND_TOLERANCE)[0]
        if far.size:
            raise SolverError(f'solution leaves the bounds at row {far[0]} by '
                              f'{off[far[0]]:.3g}')
        return projected
