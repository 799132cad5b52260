"""Tracking metrics of a closed-loop run, computed from a :class:`Trace`.

The same trace is filled by the headless runner (:mod:`.simulation`), by the launcher from the
topics it observed and by the analysis of an MCAP recording, so the three report identical
figures for identical runs. Definitions (all times in seconds of simulated time):

- position error ``|e_p| = ||(x_r - x, y_r - y)||``, sampled every inner period;
- ``convergence_time_s``: the first time after which ``|e_p| < converged_below`` (0.05 m)
  holds until the disturbance pulse starts (mean - 5 std) or the run ends; nan if never;
- ``rms_position_error_m``: RMS of ``|e_p|`` over ``window`` (10-60 s, clipped to the run);
- ``max_position_error_after_convergence_m``: max ``|e_p|`` from convergence to the end
  (the pulse included; close to the 0.05 m bound by construction unless the pulse exceeds it),
  and ``max_position_error_after_10s_m``, the steady-state peak;
- ``pulse_recovery_time_s``: time from the pulse mean until ``|e_p|`` and ``|e_theta|`` stay
  below their recovery bands to the end (or 10 s later): 1.5 times their largest value over the
  5 s before the pulse, but at least 5 mm and 5 mrad; nan without a pulse; with the peaks of
  ``|e_p|`` and ``|e_theta|`` from the pulse's start to 10 s after it (``pulse_peak_*``);
- ``eso_max_abs_error_after_8s``: max over both channels of ``|d^ - d|`` (disturbance
  estimate minus the true lumped disturbance, m/s^2 and rad/s^2) after 8 s, outside the pulse
  window; ``eso_max_abs_error_pulse`` is the same max inside it;
- ``tracking_cost``: ``sum_k ||q~(k)||^2`` over the outer steps;
- solver figures over outer steps: ``solves``, ``steps``, median and p95 of the wall time of
  the steps that solved (``solve_time_*``) and of all steps (``step_time_*``);
- ``finished_at_s``: the trajectory time at which the outer loop reported ``done`` (the end of
  a trajectory that ends), nan if it did not.
"""

import dataclasses
from typing import Optional

import numpy as np

from .reference_state import wrap_angle


@dataclasses.dataclass
class Trace:
    """Time series of one run. Inner-rate arrays have n rows, outer-rate arrays k rows."""

    time: np.ndarray            # (n,)
    state: np.ndarray           # (n, 5) [x, y, theta, v, omega]
    reference: np.ndarray       # (n, 5) [x_r, y_r, theta_r, v_r, omega_r]
    torques: np.ndarray         # (n, 2) [tau_l, tau_r]
    command: np.ndarray         # (n, 2) smoothed desired velocity used by the inner loop
    estimate: np.ndarray        # (n, 4) ESO [v^, d^_v, omega^, d^_omega]
    disturbance: np.ndarray     # (n, 2) true lumped disturbance [d_v, d_omega]
    outer_time: np.ndarray      # (k,)
    outer_command: np.ndarray   # (k, 2) desired velocity published
    outer_error: np.ndarray     # (k, 3) q~ at the outer steps
    solved: np.ndarray          # (k,) bool
    step_time: np.ndarray       # (k,) wall time of each outer step [s]
    solve_time: np.ndarray      # (k,) wall time of the solving steps, nan where skipped
    pulse_window: Optional[tuple] = None
    wall_time: float = float('nan')
    finished_at: float = float('nan')   # trajectory time the outer loop reported done

    def position_error(self):
        """``|e_p|`` at the inner rate."""
        return np.hypot(self.reference[:, 0] - self.state[:, 0],
                        self.reference[:, 1] - self.state[:, 1])

    def heading_error(self):
        """``e_theta`` wrapped to (-pi, pi] at the inner rate."""
        return wrap_angle(self.reference[:, 2] - self.state[:, 2])


def _first_time_staying_below(time, values, bound, until):
    inside = time <= until
    above = np.nonzero((values >= bound) & inside)[0]
    if above.size == 0:
        return float(time[0])
    last = above[-1]
    return float(time[last + 1]) if last + 1 < time.size and time[last + 1] <= until \
        else float('nan')


def _ms(values, q):
    values = values[np.isfinite(values)]
    return float(np.percentile(values, q) * 1e3) if values.size else float('nan')


def compute_metrics(trace: Trace, window=(10.0, 60.0), converged_below=0.05):
    """Return the metrics dictionary (keys as in the module docstring)."""
    t = trace.time
    e_pos = trace.position_error()
    e_head = np.abs(trace.heading_error())
    end = float(t[-1])
    pulse = trace.pulse_window
    settle_until = pulse[0] if pulse and pulse[0] < end else end
    convergence = _first_time_staying_below(t, e_pos, converged_below, settle_until)
    in_window = (t >= window[0]) & (t <= window[1])
    rms = float(np.sqrt(np.mean(e_pos[in_window] ** 2))) if in_window.any() else float('nan')
    after = t >= convergence if np.isfinite(convergence) else np.zeros_like(t, bool)
    recovery = peak_position = peak_heading = float('nan')
    if pulse and pulse[1] < end:
        centre = (pulse[0] + pulse[1]) / 2.0
        before = (t >= centre - 5.0) & (t < pulse[0])
        band_p = max(1.5 * float(e_pos[before].max(initial=0.0)), 0.005)
        band_h = max(1.5 * float(e_head[before].max(initial=0.0)), 0.005)
        horizon = min(end, centre + 10.0)
        outside = (e_pos >= band_p) | (e_head >= band_h)
        recovery = _first_time_staying_below(t, outside.astype(float), 0.5, horizon)
        recovery = max(recovery - centre, 0.0) if np.isfinite(recovery) else float('nan')
        response = (t >= pulse[0]) & (t <= horizon)
        peak_position = float(e_pos[response].max())
        peak_heading = float(e_head[response].max())
    eso_error = np.abs(trace.estimate[:, 1::2] - trace.disturbance).max(axis=1)
    late = t >= 8.0
    in_pulse = (t >= pulse[0]) & (t <= pulse[1]) if pulse else np.zeros_like(t, bool)
    outer_errors = trace.outer_error
    return {
        'convergence_time_s': convergence,
        'rms_position_error_m': rms,
        'max_position_error_after_convergence_m':
            float(e_pos[after].max()) if after.any() else float('nan'),
        'max_position_error_after_10s_m':
            float(e_pos[t >= 10.0].max()) if (t >= 10.0).any() else float('nan'),
        'rms_heading_error_rad':
            float(np.sqrt(np.mean(e_head[in_window] ** 2))) if in_window.any() else float('nan'),
        'max_heading_error_after_convergence_rad':
            float(e_head[after].max()) if after.any() else float('nan'),
        'final_position_error_m': float(e_pos[-1]),
        'pulse_recovery_time_s': recovery,
        'pulse_peak_position_error_m': peak_position,
        'pulse_peak_heading_error_rad': peak_heading,
        'max_abs_torque_nm': float(np.abs(trace.torques).max()),
        'eso_max_abs_error_after_8s':
            float(eso_error[late & ~in_pulse].max(initial=0.0)),
        'eso_max_abs_error_pulse': float(eso_error[in_pulse].max(initial=0.0)),
        'tracking_cost': float(np.sum(outer_errors ** 2)),
        'solves': int(np.count_nonzero(trace.solved)),
        'steps': int(trace.solved.size),
        'solve_time_median_ms': _ms(trace.solve_time, 50),
        'solve_time_p95_ms': _ms(trace.solve_time, 95),
        'step_time_median_ms': _ms(trace.step_time, 50),
        'step_time_p95_ms': _ms(trace.step_time, 95),
        'outer_time_total_ms': float(np.nansum(trace.step_time) * 1e3),
        'wall_time_s': float(trace.wall_time),
        'finished_at_s': float(trace.finished_at),
        'sim_time_s': end,
    }
