"""The differential-drive WMR: kinematics and reduced dynamics, integrated with RK4.

Paper section "Mathematical description of the WMR model" (eqs. 1-7 and 40-41)::

    x' = v cos(theta),  y' = v sin(theta),  theta' = omega             (kinematics, eq. 3)
    m v'     = (tau_l + tau_r) / r      + m d_v                         (eq. 40)
    J omega' = R (tau_l - tau_r) / r    + J d_omega                     (eq. 41)

where ``(d_v, d_omega) = -M_bar^-1 tau_bar_d`` is the disturbance acceleration supplied by
:mod:`.disturbances`. Symbols: m -> ``mass``, J -> ``inertia``, r -> ``wheel_radius``,
R -> ``half_track`` (half the distance between the wheels). The state is
``[x, y, theta, v, omega]`` in the ``odom`` frame with ``v, omega`` in ``base_link``.

The torques are held constant over a call to :meth:`Plant.step` (the inner-loop period), and
the ODE is integrated with classic RK4 at ``PlantConfig.step``. Heading is kept unwrapped.
"""

import dataclasses
import math

import numpy as np

from .validation import Validated, spec


@dataclasses.dataclass(frozen=True)
class ModelConfig(Validated):
    """Physical parameters m, J, r, R of the WMR (paper: 4 kg, 2.5 kg m^2, 0.1 m, 0.4 m)."""

    mass: float = spec('robot mass m [kg]', 4.0, lo=0.0, lo_open=True, hi=1e4)
    inertia: float = spec('yaw moment of inertia J [kg m^2]', 2.5, lo=0.0, lo_open=True, hi=1e4)
    wheel_radius: float = spec('drive wheel radius r [m]', 0.1, lo=0.0, lo_open=True, hi=10.0)
    half_track: float = spec('half the distance between the wheels R [m]', 0.4,
                             lo=0.0, lo_open=True, hi=10.0)

    @property
    def input_gains(self):
        """``(b_v, b_omega) = (1/(m r), R/(J r))``: acceleration per unit of tau_l +/- tau_r."""
        return (1.0 / (self.mass * self.wheel_radius),
                self.half_track / (self.inertia * self.wheel_radius))


@dataclasses.dataclass(frozen=True)
class PlantConfig(Validated):
    """The simulated robot: the true parameters (may differ from the controllers' model)."""

    model: ModelConfig = dataclasses.field(default_factory=ModelConfig)
    step: float = spec('RK4 integration step [s]', 0.001, lo=1e-6, hi=0.1)


def wheel_sum_difference(torques):
    """``[tau_l, tau_r] -> [tau_l + tau_r, tau_l - tau_r]`` (the paper's tau_bar per channel)."""
    return np.array([torques[0] + torques[1], torques[0] - torques[1]])


def split_wheel_torques(channel_torques):
    """Inverse of :func:`wheel_sum_difference`: ``[tau_v, tau_omega] -> [tau_l, tau_r]``."""
    return np.array([channel_torques[0] + channel_torques[1],
                     channel_torques[0] - channel_torques[1]]) / 2.0


class Plant:
    """RK4 integration of the WMR under held wheel torques and a time-varying disturbance.

    ``disturbance`` is any object with ``acceleration(t) -> (len(t), 2)`` (vectorised).
    """

    def __init__(self, config: PlantConfig, disturbance):
        self.config = config
        self.disturbance = disturbance
        self.state = np.zeros(5)
        self.time = 0.0

    def reset(self, state, time=0.0):
        """Set ``[x, y, theta, v, omega]`` at ``time``."""
        self.state = np.array(state, dtype=float).reshape(5)
        self.time = float(time)

    def step(self, torques, duration):
        """Advance by ``duration`` with ``torques = [tau_l, tau_r]`` held; return the state.

        ``duration`` is split into whole RK4 steps of at most ``config.step``.
        """
        count = max(1, round(duration / self.config.step))
        dt = duration / count
        b_v, b_w = self.config.model.input_gains
        tau_v, tau_w = wheel_sum_difference(torques)
        acc_v, acc_w = b_v * tau_v, b_w * tau_w
        # The velocity dynamics do not depend on the state, so the disturbance is needed only
        # at the RK4 stage times t, t + dt/2, t + dt: evaluate them all in one vectorised call.
        stage_times = self.time + dt * np.arange(2 * count + 1) / 2.0
        dist = self.disturbance.acceleration(stage_times)
        dv = (acc_v + dist[:, 0]).tolist()
        dw = (acc_w + dist[:, 1]).tolist()
        x, y, th, v, w = self.state.tolist()
        half = dt / 2.0
        for i in range(count):
            a0, a1, a2 = 2 * i, 2 * i + 1, 2 * i + 2
            # Stage velocities follow from the (state-independent) accelerations.
            v1, w1 = v, w
            v2, w2 = v + half * dv[a0], w + half * dw[a0]
            v3, w3 = v + half * dv[a1], w + half * dw[a1]
            v4, w4 = v + dt * dv[a1], w + dt * dw[a1]
            th1 = th
            th2 = th + half * w1
            th3 = th + half * w2
            th4 = th + dt * w3
            x += dt / 6.0 * (v1 * math.cos(th1) + 2 * v2 * math.cos(th2)
                             + 2 * v3 * math.cos(th3) + v4 * math.cos(th4))
            y += dt / 6.0 * (v1 * math.sin(th1) + 2 * v2 * math.sin(th2)
                             + 2 * v3 * math.sin(th3) + v4 * math.sin(th4))
            th += dt / 6.0 * (w1 + 2 * w2 + 2 * w3 + w4)
            v += dt / 6.0 * (dv[a0] + 4 * dv[a1] + dv[a2])
            w += dt / 6.0 * (dw[a0] + 4 * dw[a1] + dw[a2])
        self.state = np.array([x, y, th, v, w])
        self.time += duration
        return self.state.copy()
