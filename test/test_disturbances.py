"""External disturbance: paper values, pulse, acceleration mapping and reproducible noise."""

import math

import numpy as np
import pytest

from wmr_dualloop.core.disturbances import (
    BiasConfig, Disturbance, DisturbanceConfig, NoiseConfig, PulseConfig, SinusoidConfig)
from wmr_dualloop.core.errors import ConfigError

MASS, INERTIA = 4.0, 2.5   # paper's m [kg] and J [kg·m²]


def paper_disturbance():
    return Disturbance(DisturbanceConfig(), MASS, INERTIA)


def noisy(seed=0, std=(1.0, 2.0)):
    config = DisturbanceConfig(sinusoid=SinusoidConfig(enabled=False),
                               pulse=PulseConfig(enabled=False),
                               noise=NoiseConfig(enabled=True, std=std, seed=seed))
    return Disturbance(config, MASS, INERTIA)


def test_paper_sinusoid_on_both_channels():
    force = paper_disturbance().generalised_force(np.array([0.0, math.pi, 2 * math.pi, 10.0]))
    expected = [10.0, 8.0, -10.0, 8 * math.sin(5.0) + 10 * math.cos(5.0)]
    np.testing.assert_allclose(force[:, 0], expected, atol=1e-12)
    np.testing.assert_allclose(force[:, 1], expected, atol=1e-12)


def test_paper_pulse_peaks_at_30_s_on_the_angular_channel_only():
    disturbance = paper_disturbance()
    sinusoid = 8 * math.sin(15.0) + 10 * math.cos(15.0)
    force = disturbance.generalised_force(30.0)
    assert force.shape == (2,)
    assert force == pytest.approx([sinusoid, sinusoid + 10.0], abs=1e-12)
    pulse_only = Disturbance(DisturbanceConfig(sinusoid=SinusoidConfig(enabled=False)),
                             MASS, INERTIA)
    assert pulse_only.generalised_force(29.0)[1] < 1e-20   # exp(-50)·10 ≈ 2e-21
    assert pulse_only.generalised_force(20.0)[1] == 0.0
    assert pulse_only.generalised_force(30.1)[1] == pytest.approx(10 * math.exp(-0.5))
    assert disturbance.pulse_window() == pytest.approx((29.5, 30.5))
    assert pulse_only.generalised_force(np.array([29.5, 30.5]))[:, 1] == pytest.approx(
        [10 * math.exp(-12.5)] * 2)


def test_pulse_window_is_none_when_disabled():
    config = DisturbanceConfig(pulse=PulseConfig(enabled=False))
    assert Disturbance(config, MASS, INERTIA).pulse_window() is None


def test_channels_and_bias():
    config = DisturbanceConfig(sinusoid=SinusoidConfig(channel='linear'),
                               pulse=PulseConfig(channel='both'),
                               bias=BiasConfig(enabled=True, force=(1.0, -2.0)))
    force = Disturbance(config, MASS, INERTIA).generalised_force(np.array([0.0, 30.0]))
    sinusoid_30 = 8 * math.sin(15.0) + 10 * math.cos(15.0)
    np.testing.assert_allclose(force, [[11.0, -2.0], [sinusoid_30 + 11.0, 8.0]], atol=1e-12)


def test_acceleration_is_minus_force_over_mass_and_inertia():
    disturbance = paper_disturbance()
    t = np.linspace(0.0, 60.0, 21)
    force, acceleration = disturbance.generalised_force(t), disturbance.acceleration(t)
    assert acceleration.shape == (21, 2)
    np.testing.assert_allclose(acceleration, -force / [MASS, INERTIA], rtol=1e-15)
    assert disturbance.acceleration(0.0) == pytest.approx([-2.5, -4.0])
    grid = disturbance.acceleration(np.zeros((3, 4)))
    assert grid.shape == (3, 4, 2)


def test_noise_is_a_pure_function_of_time():
    t = np.concatenate([np.linspace(0.0, 30.0, 500), [10.23, 10.235, 10.24, 1e4]])
    forward = noisy().generalised_force(t)
    shuffled_source, order = noisy(), np.random.default_rng(1).permutation(t.size)
    shuffled = np.empty_like(forward)
    for i in order:
        shuffled[i] = shuffled_source.generalised_force(t[i])
    np.testing.assert_array_equal(forward, shuffled)
    # Held over each 0.01 s period, fresh at the next one.
    np.testing.assert_array_equal(forward[-4], forward[-3])
    assert np.all(forward[-2] != forward[-3])
    assert np.all(noisy().generalised_force(-1.0) == 0.0)


def test_noise_seed_and_standard_deviation():
    t = (np.arange(10_000) + 0.5) * 0.01
    first, other = noisy(seed=0).generalised_force(t), noisy(seed=1).generalised_force(t)
    assert np.mean(first == other) < 1e-3
    np.testing.assert_allclose(first.std(axis=0), [1.0, 2.0], rtol=0.03)
    np.testing.assert_allclose(first.mean(axis=0), [0.0, 0.0], atol=0.06)
    assert abs(np.corrcoef(first.T)[0, 1]) < 0.05


@pytest.mark.parametrize('build, field', [
    (lambda: PulseConfig(std=0.0), 'std'),
    (lambda: SinusoidConfig(channel='lateral'), 'channel'),
    (lambda: NoiseConfig(seed=-1), 'seed'),
    (lambda: NoiseConfig(std=(1.0, -1.0)), r'std\[1\]'),
    (lambda: NoiseConfig(period=0.0), 'period'),
    (lambda: BiasConfig(force=(1.0, 2.0, 3.0)), 'force'),
    (lambda: Disturbance(DisturbanceConfig(), 0.0, INERTIA), 'mass'),
    (lambda: Disturbance(DisturbanceConfig(), MASS, -1.0), 'inertia'),
])
def test_bad_configs_raise_config_error_naming_the_field(build, field):
    with pytest.raises(ConfigError, match=field):
        build()
