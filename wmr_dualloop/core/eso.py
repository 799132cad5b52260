r"""Second-order nonlinear extended state observer, one per velocity channel (paper eq. 43).

For the linear channel (eq. 42) with chi_1 = v_a, chi_2 = tau_dv (the lumped disturbance
acceleration), b0 = 1/(m r) and tau_bar = tau_l + tau_r; the angular channel (Note 3) is the
same with chi_3 = omega_a, chi_4 = tau_domega, b0 = R/(J r), tau_bar = tau_l - tau_r::

    e_1 = chi^_1 - chi_1
    chi^_1' = chi^_2 - beta_a e_1 + b0 tau_bar
    chi^_2' = -beta_b fal(e_1, sigma, delta)

    fal(e, sigma, delta) = |e|^sigma sgn(e)        for |e| >  delta      (Note 2)
                           e / delta^(1 - sigma)   for |e| <= delta

This is the form that reproduces Theorem 2 exactly (``V_3 = beta_b int fal + e_22^2 / 2``).

Reading of the paper's gains: it lists "beta_1 = beta_2 = 30, beta_3 = beta_4 = 255" and
groups them as beta_13 = diag(beta_1, beta_3), beta_24 = diag(beta_2, beta_4). We read them as
the same tuning on both channels, 30 on the first (velocity) equation and 255 on the second
(disturbance) equation: ``velocity_gain = 30``, ``disturbance_gain = 255``, as ADRC tuning
usually has the second gain far above the first. The literal alternative, (30, 30) on the
linear and (255, 255) on the angular channel, leaves a steady disturbance-estimation error of
``beta_a eps / beta_b'`` (eps the disturbance rate) about ten times larger on the linear channel
and is measured in docs/paper.md. sigma and delta are not given; sigma = 0.5 and delta = 0.01 are
the usual choices.

The observer is a continuous-time ODE sampled by the inner loop: each :meth:`step` integrates it
over the elapsed period with explicit Euler sub-steps, interpolating the measurement linearly
between the previous and the newest sample (a first-order hold: a zero-order hold would bias
e_1 by about half the velocity change per period, and through ``beta_a e_1`` the disturbance
estimate with it) under the torque applied over that period, so the stiff gains stay stable
at a 100 Hz inner loop. In fal's linear zone the error dynamics have poles at
``s = -15 +/- 48 j`` (``s^2 + beta_a s + beta_b / delta^(1 - sigma) = 0``); one Euler step of
10 ms maps them to ``|1 + s dt| = 0.97`` against the exact ``exp(-15 dt) = 0.86`` (hardly damped,
near instability), sub-steps of 2 ms (``substep``, the default) to 0.975 against 0.970. Replaying
the paper scenario's measurements, the estimates at 2 ms sub-steps stay within 8 % of the
continuous observer's own estimation error of it (1 ms: 4 %, 10 ms: 40 %), at half the cost of
1 ms sub-steps (the test suite checks the bound at 10 %).

Actuator lag (ours; ``torque_lag``, 0 by default: the paper's torques act at once). A real
wheel drive applies the commanded torque through its current loop, about a first-order lag
``tau_m' = (tau_c - tau_m) / T_a``. Unmodelled, the lag puts the commanded instead of the
applied torque into ``b0 tau_bar``, so the disturbance estimate carries the difference one lag
late, and the ESO + AISMC loop, stiff enough for the paper's disturbance, limit-cycles: with a
20 ms lag on the paper's scenario the wheel torques swing by +/- 2 N m at 4 Hz and the
position error grows from 0.10 to 5.3 mm (Kanayama's law over this loop; a PI loop is not
affected). With ``torque_lag = T_a`` the observer integrates the lag's response: over each
sub-step of length dt the applied torque is taken at its mean under the commanded torque
held, ``tau_c + (tau_m - tau_c) T_a / dt (1 - e^(-dt / T_a))``, and ``tau_m`` moves on to
``tau_c + (tau_m - tau_c) e^(-dt / T_a)`` (the exact response, from 0 at the reset).

Bounded work. A step integrates at most ``max_substeps`` sub-steps (1 s at the defaults): a
longer gap between measurements (a sensor that paused, a stamp far ahead) is integrated over
its last ``max_substeps * substep`` seconds, from the measurement interpolated there, and
counted in :attr:`ExtendedStateObserver.truncated`. In fal's linear zone the error decays as
``exp(-15 t)``, so what is left out of a gap that long had faded to below 1e-6 of itself; a
stamp 15 years ahead otherwise meant 2e11 sub-steps, hours in one callback.
"""

import dataclasses
import math

import numpy as np

from .validation import Validated, spec


def fal(e, sigma, delta, linear_zone=None):
    """Han's fal function (Note 2) of a float; ``linear_zone`` = ``delta ** (1 - sigma)``,
    given by callers that evaluate it often."""
    magnitude = abs(e)
    if magnitude > delta:
        return magnitude ** sigma * (1.0 if e > 0 else -1.0)
    return e / (delta ** (1.0 - sigma) if linear_zone is None else linear_zone)


@dataclasses.dataclass(frozen=True)
class ObserverGains(Validated):
    """The two gains of one channel's ESO."""

    velocity_gain: float = spec('gain on the velocity equation (paper beta_1/beta_3)', 30.0,
                                lo=0.0, lo_open=True, hi=1e6, live=True)
    disturbance_gain: float = spec('gain on the disturbance equation (paper beta_2/beta_4)',
                                   255.0, lo=0.0, lo_open=True, hi=1e7, live=True)


@dataclasses.dataclass(frozen=True)
class EsoConfig(Validated):
    """Gains, fal shape, integration and initial estimate of the two ESOs."""

    linear: ObserverGains = dataclasses.field(default_factory=ObserverGains)
    angular: ObserverGains = dataclasses.field(default_factory=ObserverGains)
    sigma: float = spec('fal exponent sigma_1', 0.5, lo=0.0, lo_open=True, hi=1.0, live=True)
    delta: float = spec('fal linear-zone half width delta_1', 0.01, lo=0.0, lo_open=True,
                        hi=10.0, live=True)
    substep: float = spec('longest Euler sub-step of the observer ODE [s]', 0.002, lo=1e-6,
                          hi=0.1)
    max_substeps: int = spec('most Euler sub-steps of one step: a longer gap between two '
                             'measurements is integrated over its last max_substeps * substep '
                             'seconds only (the observer forgets faster than that), so no '
                             'stamp makes a step take long', 500, kind=int, lo=1, hi=1000000)
    torque_lag: float = spec('time constant T_a of the first-order lag the observer assumes '
                             'from the commanded to the applied wheel torques [s]; 0: they '
                             'act at once (the paper)', 0.0, lo=0.0, hi=1.0)
    initial_disturbance: tuple = spec('initial disturbance estimate [linear m/s^2, angular '
                                      'rad/s^2]', (0.0, 0.0), length=2, lo=-1e6, hi=1e6)


class ExtendedStateObserver:
    """Both channels' ESOs; the estimate is ``[v^, d^_v, omega^, d^_omega]``."""

    def __init__(self, config: EsoConfig, input_gains):
        self.config = config
        self.input_gains = np.asarray(input_gains, dtype=float)
        self._gains = tuple(float(g) for g in input_gains)
        self.estimate = np.zeros(4)
        self.truncated = 0   # steps whose gap was longer than max_substeps sub-steps

    def reset(self, velocity):
        """Start from the measured ``[v, omega]`` and the configured disturbance estimate."""
        d0 = self.config.initial_disturbance
        self.estimate = np.array([velocity[0], d0[0], velocity[1], d0[1]], dtype=float)
        self._previous = [float(velocity[0]), float(velocity[1])]
        self.applied = [0.0, 0.0]   # the lag's applied channel torques (torque_lag > 0)

    def step(self, measured_velocity, channel_torques, elapsed):
        """Integrate over ``elapsed`` seconds; return the estimate ``(4,)`` (a new array
        each step, kept as :attr:`estimate`).

        ``channel_torques = [tau_l + tau_r, tau_l - tau_r]`` were applied over that interval.
        """
        cfg = self.config
        if elapsed <= 0:
            return self.estimate
        count = max(1, math.ceil(elapsed / cfg.substep - 1e-9))
        measured = [float(measured_velocity[0]), float(measured_velocity[1])]
        previous, self._previous = self._previous, measured
        if count > cfg.max_substeps:
            # Only the gap's last max_substeps sub-steps, from the measurement there.
            self.truncated += 1
            count = cfg.max_substeps
            kept = count * cfg.substep / elapsed
            previous = [m + (p - m) * kept for p, m in zip(previous, measured)]
            elapsed = count * cfg.substep
        dt = elapsed / count
        gains = ((cfg.linear.velocity_gain, cfg.linear.disturbance_gain),
                 (cfg.angular.velocity_gain, cfg.angular.disturbance_gain))
        sigma, delta = cfg.sigma, cfg.delta
        linear_zone = delta ** (1.0 - sigma)
        estimate = self.estimate.tolist()
        # Scalar arithmetic: two channels of a few sub-steps are far cheaper in floats than
        # in numpy's small-array calls, and this runs every inner period.
        lag = cfg.torque_lag
        if lag > 0.0:
            decay = math.exp(-dt / lag)
            share = lag / dt * (1.0 - decay)
        for channel, (beta_a, beta_b) in enumerate(gains):
            velocity, disturbance = estimate[2 * channel], estimate[2 * channel + 1]
            gain, commanded = self._gains[channel], float(channel_torques[channel])
            drive = gain * commanded
            start = previous[channel]
            slope = (measured[channel] - start) / count
            correction = dt * beta_b
            applied = self.applied[channel]
            for i in range(count):
                if lag > 0.0:
                    drive = gain * (commanded + (applied - commanded) * share)
                    applied = commanded + (applied - commanded) * decay
                e1 = velocity - (start + i * slope)
                velocity_rate = disturbance - beta_a * e1 + drive
                disturbance -= correction * fal(e1, sigma, delta, linear_zone)
                velocity += dt * velocity_rate
            self.applied[channel] = applied
            estimate[2 * channel], estimate[2 * channel + 1] = velocity, disturbance
        self.estimate = np.array(estimate)
        return self.estimate
