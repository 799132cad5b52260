import numpy as np
import pytest

from wmr_dualloop.core.errors import ConfigError
from wmr_dualloop.core.laguerre import laguerre_basis, laguerre_matrices, pulse_basis


@pytest.mark.parametrize('pole, count', [(0.5, 4), (0.8, 8), (0.95, 10)])
def test_functions_are_orthonormal_over_a_long_horizon(pole, count):
    basis = laguerre_basis(pole, count, 2000)
    np.testing.assert_allclose(basis.T @ basis, np.eye(count), atol=1e-9)


def test_difference_equation_and_initial_vector():
    a_l, l0 = laguerre_matrices(0.6, 4)
    beta = 1 - 0.36
    np.testing.assert_allclose(l0, np.sqrt(beta) * np.array([1, -0.6, 0.36, -0.216]))
    np.testing.assert_allclose(a_l[:, 0], [0.6, beta, -0.6 * beta, 0.36 * beta])
    np.testing.assert_allclose(np.triu(a_l, 1), 0.0)
    np.testing.assert_allclose(np.diag(a_l), 0.6)
    basis = laguerre_basis(0.6, 4, 5)
    np.testing.assert_allclose(basis[3], np.linalg.matrix_power(a_l, 3) @ l0)


def test_zero_pole_gives_unit_pulses():
    np.testing.assert_allclose(laguerre_basis(0.0, 6, 20), pulse_basis(6, 20), atol=1e-15)
    assert pulse_basis(6, 20)[6:].sum() == 0


@pytest.mark.parametrize('pole, count, name', [(1.0, 4, 'pole'), (-0.1, 4, 'pole'),
                                               (0.5, 0, 'terms')])
def test_bad_network_is_rejected(pole, count, name):
    with pytest.raises(ConfigError, match=name):
        laguerre_matrices(pole, count)
