"""Discrete Laguerre network that parameterises the input-increment sequence (paper eqs. 13-19).

Following L. Wang, *Model Predictive Control System Design and Implementation Using MATLAB*
(2009), ch. 3, with pole ``a`` (the paper's alpha, ``0 <= a < 1``), ``beta = 1 - a^2`` (the
paper's alpha_0) and ``N`` functions::

    L(k + 1) = A_l L(k)                                                     (eq. 15)
    L(0) = sqrt(beta) [1, -a, a^2, ..., (-a)^(N-1)]^T
    A_l  = lower-triangular Toeplitz, first column [a, beta, -a beta, a^2 beta, ...,
           (-a)^(N-2) beta]^T

The functions are orthonormal over an infinite horizon, ``sum_k L(k) L(k)^T = I``, and for
``a = 0`` they are unit pulses (``L(k) = e_k``): the network then reproduces ordinary MPC with
control horizon ``N``. An increment sequence is ``delta_u(k + m) = L(m)^T c`` (eq. 19) with
coefficient vector ``c`` (the paper's mu).
"""

import numpy as np

from .errors import ConfigError


def laguerre_matrices(pole, count):
    """Return ``(A_l, L(0))`` for pole ``a`` and ``count`` = N functions."""
    if not 0.0 <= pole < 1.0:
        raise ConfigError(f'laguerre pole={pole!r}: out of range, allowed [0, 1)')
    if count < 1:
        raise ConfigError(f'laguerre terms={count!r}: out of range, allowed [1, inf)')
    beta = 1.0 - pole * pole
    powers = (-pole) ** np.arange(count)
    first_column = np.concatenate(([pole], beta * powers[:count - 1]))
    a_l = np.zeros((count, count))
    for i in range(count):
        a_l[i:, i] = first_column[:count - i]
    return a_l, np.sqrt(beta) * powers


def laguerre_basis(pole, count, length):
    """Return the ``(length, count)`` matrix whose row m is ``L(m)^T``, m = 0 .. length-1."""
    a_l, l0 = laguerre_matrices(pole, count)
    rows = np.empty((length, count))
    current = l0
    for m in range(length):
        rows[m] = current
        current = a_l @ current
    return rows


def pulse_basis(count, length):
    """The ``a = 0`` basis in closed form: row m is the unit vector e_m (zero for m >= N)."""
    return np.eye(length, count)
