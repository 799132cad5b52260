"""The reference robot's state, built from position derivatives, and the angle convention.

The paper's reference robot has the pose q_r = [x_r, y_r, θ_r] and velocities
η_r = [v_r, ω_r]; a trajectory (:mod:`.trajectories`, :mod:`.paths`) supplies the position
and its first three time derivatives, and :func:`reference_from_derivatives` gives the rest::

    θ_r = atan2(ẏ, ẋ)                       v_r = sqrt(ẋ² + ẏ²)
    ω_r = (ẋÿ − ẏẍ) / v_r²                  v̇_r = (ẋẍ + ẏÿ) / v_r
    ω̇_r = (ẋy⃛ − ẏx⃛) / v_r² − 2 ω_r v̇_r / v_r

Angles are wrapped to (-pi, pi] (:func:`wrap_angle`) everywhere in the package.
"""

import math
from typing import NamedTuple

import numpy as np


class Reference(NamedTuple):
    """Reference state at time t; each field a float (scalar t) or an array shaped like t.

    Units: x, y [m]; theta [rad] in (-pi, pi]; v [m/s]; omega [rad/s]; v_dot [m/s²];
    omega_dot [rad/s²].
    """

    x: object
    y: object
    theta: object
    v: object
    omega: object
    v_dot: object
    omega_dot: object


def wrap_angle(angle):
    """Wrap ``angle`` [rad] (float or array) to (-pi, pi]."""
    if isinstance(angle, float):      # the inner loop's case: Python's % is numpy's mod
        return math.pi - (math.pi - angle) % (2.0 * math.pi)
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def reference_from_derivatives(x, y, dx, dy, ddx, ddy, dddx, dddy):
    """Build a :class:`Reference` from position derivatives up to third order.

    Inputs broadcast together; 0-d results are returned as floats. The formulas are in the
    module docstring; ω̇_r is d/dt of (ẋÿ − ẏẍ)/v², using d(v²)/dt = 2 v v̇.
    """
    x, y, dx, dy, ddx, ddy, dddx, dddy = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (x, y, dx, dy, ddx, ddy, dddx, dddy)))
    speed_sq = dx * dx + dy * dy
    speed = np.sqrt(speed_sq)
    omega = (dx * ddy - dy * ddx) / speed_sq
    v_dot = (dx * ddx + dy * ddy) / speed
    omega_dot = (dx * dddy - dy * dddx) / speed_sq - 2.0 * omega * v_dot / speed
    theta = np.arctan2(dy, dx)
    # atan2 returns -pi for (negative, -0.0); the convention here is (-pi, pi].
    theta = np.where(theta == -np.pi, np.pi, theta)
    fields = (x, y, theta, speed, omega, v_dot, omega_dot)
    if x.ndim == 0:
        return Reference(*(float(f) for f in fields))
    return Reference(*(np.array(f) for f in fields))
