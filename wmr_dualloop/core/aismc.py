r"""Adaptive integral sliding-mode control of one velocity channel (paper eqs. 50-55).

With e = v_c - v^ (desired minus estimated velocity), for the linear channel and likewise the
angular one (gains b0 = 1/(m r) and R/(J r), channel torque tau_bar = tau_l +/- tau_r)::

    s      = e + p z,   z' = fal(e, sigma_2, delta_2),   z(0) = -e(0) / p    (eq. 51)
    gamma^' = rho |s|                                                        (eq. 53)
    tau_bar = (1 / b0) [ v_c' + p fal(e) - d^ + gamma^ sat(s / phi) ]        (eq. 55)

so that ``s' = -gamma^ sat(s/phi) - (d^ - d)``, the ESO's disturbance error d^ - d being what
the switching term has to dominate (Theorem 3, ``V_4 = s^2/2 + (gamma^ - gamma_H)^2 / (2 rho)``
gives ``V_4' = -s (d^ - d) - gamma_H |s| <= 0`` for ``gamma_H >= |d^ - d|``; the alternative
law ``|s| / rho`` does not make V_4 decrease, which is why ``rho |s|`` is used). Choices where
the text is silent: z starts so that s(0) = 0 (the integral surface's point, "only a sliding
phase"); sgn is replaced by ``sat(s/phi)`` with boundary layer phi against chattering; gamma^
starts at ``gamma_initial`` and is capped at ``gamma_max``; the integral z is frozen while the
channel torque is saturated (anti-windup). ``disturbance_compensation: false`` drops d^ (the
paper's without-ESO comparison). Paper values: p_v = 4, p_omega = 6, rho = 0.01,
delta_2 = 0.01.
"""

import dataclasses

import numpy as np

from .eso import fal
from .validation import Validated, spec


@dataclasses.dataclass(frozen=True)
class SurfaceConfig(Validated):
    """The sliding-surface constant p of one channel."""

    surface_gain: float = spec('sliding surface constant p', 4.0, lo=0.0, lo_open=True,
                               hi=1e4, live=True)


@dataclasses.dataclass(frozen=True)
class AismcConfig(Validated):
    """Surface, adaptation and switching settings of both channels' AISMC."""

    linear: SurfaceConfig = dataclasses.field(default_factory=SurfaceConfig)
    angular: SurfaceConfig = dataclasses.field(
        default_factory=lambda: SurfaceConfig(surface_gain=6.0))
    sigma: float = spec('fal exponent sigma_2 of the surface', 0.5, lo=0.0, lo_open=True,
                        hi=1.0, live=True)
    delta: float = spec('fal linear-zone half width delta_2', 0.01, lo=0.0, lo_open=True,
                        hi=10.0, live=True)
    adaptation_rate: float = spec('adaptation rate rho of the switching gain', 0.01, lo=0.0,
                                  hi=1e6, live=True)
    gamma_initial: float = spec('initial switching gain [1/s^2 units of the channel]', 0.5,
                                lo=0.0, hi=1e6)
    gamma_max: float = spec('upper limit of the adapted switching gain', 20.0, lo=0.0,
                            hi=1e6, live=True)
    boundary_layer: float = spec('boundary layer phi of sat(s/phi)', 0.02, lo=0.0,
                                 lo_open=True, hi=10.0, live=True)
    disturbance_compensation: bool = spec('feed the ESO disturbance estimate forward', True,
                                          kind=bool, live=True)


class SlidingModeController:
    """Both channels' AISMC; arrays are ``[linear, angular]``."""

    def __init__(self, config: AismcConfig, input_gains):
        self.config = config
        self.input_gains = np.asarray(input_gains, dtype=float)
        self._gains = tuple(float(g) for g in input_gains)
        self.reset()

    def reset(self):
        """Forget the integral and the adapted gain; the next step starts on s = 0."""
        # Lists of floats per channel: two channels are far cheaper than numpy's 2-element
        # calls, and this runs every inner period; the properties give arrays.
        self._integral = None
        self._gain = [float(self.config.gamma_initial)] * 2
        self._surface = [0.0, 0.0]

    @property
    def integral(self):
        """The integral of fal(e) per channel (None before the first step)."""
        return None if self._integral is None else np.array(self._integral)

    @property
    def gain(self):
        """The adapted switching gains gamma^ ``(2,)``."""
        return np.array(self._gain)

    @property
    def surface(self):
        """The sliding variables s ``(2,)`` of the last step."""
        return np.array(self._surface)

    def signals(self):
        """``(surface, gain)`` of the last step as tuples of floats (what the force controller
        records every period, without the properties' arrays)."""
        return tuple(self._surface), tuple(self._gain)

    def step(self, command, command_rate, velocity, disturbance, elapsed, saturated):
        """Return the channel torques ``[tau_l + tau_r, tau_l - tau_r]`` (unsaturated), a
        list of two floats, updating each channel's integral, surface and gain (module
        docstring).

        ``velocity`` and ``disturbance`` are the ESO's estimates; ``saturated`` (bool (2,))
        says which channels were clipped on the previous step, whose integral then holds.
        """
        cfg = self.config
        first = self._integral is None
        if first:
            self._integral = [0.0, 0.0]
        sigma, delta, rho, cap = cfg.sigma, cfg.delta, cfg.adaptation_rate, cfg.gamma_max
        layer, compensate = cfg.boundary_layer, cfg.disturbance_compensation
        torques = []
        # Floats, channel by channel: this runs every inner period.
        for index, p in enumerate((cfg.linear.surface_gain, cfg.angular.surface_gain)):
            error = float(command[index]) - float(velocity[index])
            shaped = fal(error, sigma, delta)
            if first:
                integral = -error / p
            else:
                integral = self._integral[index] + (0.0 if saturated[index] else
                                                    elapsed * shaped)
            self._integral[index] = integral
            surface = error + p * integral
            gain = min(self._gain[index] + elapsed * rho * abs(surface), cap)
            self._surface[index], self._gain[index] = surface, gain
            switching = gain * min(max(surface / layer, -1.0), 1.0)
            compensation = float(disturbance[index]) if compensate else 0.0
            torques.append((float(command_rate[index]) + p * shaped - compensation + switching)
                           / self._gains[index])
        return torques
