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
and is measured in the README. sigma and delta are not given; sigma = 0.5 and delta = 0.01 are
the usual choices.

The observer is a continuous-time ODE sampled by the inner loop: each :meth:`step` integrates it
over the elapsed period with explicit Euler sub-steps, interpolating the measurement linearly
between the previous and the newest sample (a first-order hold: a zero-order hold would bias
e_1 by about half the velocity change per period, and through ``beta_a e_1`` the disturbance
estimate with it) under the torque applied over that period, so the stiff gains stay stable
at a 100 Hz inner loop.
"""

import dataclasses

import numpy as np

from .validation import Validated, spec


def fal(e, sigma, delta):
    """Han's fal function (Note 2), element-wise on arrays."""
    e = np.asarray(e, dtype=float)
    magnitude = np.abs(e)
    inner = e / delta ** (1.0 - sigma) if delta > 0 else np.zeros_like(e)
    return np.where(magnitude > delta, magnitude ** sigma * np.sign(e), inner)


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
    substep: float = spec('longest Euler sub-step of the observer ODE [s]', 0.001, lo=1e-6,
                          hi=0.1)
    initial_disturbance: tuple = spec('initial disturbance estimate [linear m/s^2, angular '
                                      'rad/s^2]', (0.0, 0.0), length=2, lo=-1e6, hi=1e6)


class ExtendedStateObserver:
    """Both channels' ESOs; the estimate is ``[v^, d^_v, omega^, d^_omega]``."""

    def __init__(self, config: EsoConfig, input_gains):
        self.config = config
        self.input_gains = np.asarray(input_gains, dtype=float)
        self.estimate = np.zeros(4)

    def reset(self, velocity):
        """Start from the measured ``[v, omega]`` and the configured disturbance estimate."""
        d0 = self.config.initial_disturbance
        self.estimate = np.array([velocity[0], d0[0], velocity[1], d0[1]], dtype=float)
        self._previous = np.array(velocity, dtype=float)

    def step(self, measured_velocity, channel_torques, elapsed):
        """Integrate over ``elapsed`` seconds; return the estimate ``(4,)``.

        ``channel_torques = [tau_l + tau_r, tau_l - tau_r]`` were applied over that interval.
        """
        cfg = self.config
        count = max(1, int(np.ceil(elapsed / cfg.substep - 1e-9))) if elapsed > 0 else 0
        if count == 0:
            return self.estimate.copy()
        dt = elapsed / count
        gains = ((cfg.linear.velocity_gain, cfg.linear.disturbance_gain),
                 (cfg.angular.velocity_gain, cfg.angular.disturbance_gain))
        measured = [float(m) for m in measured_velocity]
        previous, self._previous = self._previous, np.array(measured)
        sigma, delta = cfg.sigma, cfg.delta
        linear_zone = delta ** (1.0 - sigma)
        updated = []
        # Scalar arithmetic: two channels of a few sub-steps are far cheaper in floats than
        # in numpy's small-array calls, and this runs every inner period.
        for channel, (beta_a, beta_b) in enumerate(gains):
            velocity, disturbance = self.estimate[2 * channel:2 * channel + 2].tolist()
            drive = float(self.input_gains[channel] * channel_torques[channel])
            start = float(previous[channel])
            slope = (measured[channel] - start) / count
            for i in range(count):
                e1 = velocity - (start + i * slope)
                if abs(e1) > delta:
                    shaped = abs(e1) ** sigma * (1.0 if e1 > 0 else -1.0)
                else:
                    shaped = e1 / linear_zone
                velocity_rate = disturbance - beta_a * e1 + drive
                disturbance -= dt * beta_b * shaped
                velocity += dt * velocity_rate
            updated += [velocity, disturbance]
        self.estimate = np.array(updated)
        return self.estimate.copy()
