import numpy as np
import pytest

from wmr_dualloop.core.errors import ConfigError
from wmr_dualloop.core.plant import (ModelConfig, Plant, PlantConfig, split_wheel_torques,
                                     wheel_sum_difference)


class NoDisturbance:
    def acceleration(self, t):
        return np.zeros((np.size(t), 2))


class ConstantDisturbance:
    def __init__(self, value):
        self.value = np.asarray(value, float)

    def acceleration(self, t):
        return np.tile(self.value, (np.size(t), 1))


def test_constant_velocities_follow_the_exact_arc():
    plant = Plant(PlantConfig(), NoDisturbance())
    plant.reset([1.0, 2.0, 0.3, 0.5, 0.2])
    state = plant.step([0.0, 0.0], 4.0)
    radius = 0.5 / 0.2
    theta = 0.3 + 0.2 * 4.0
    expected_x = 1.0 + radius * (np.sin(theta) - np.sin(0.3))
    expected_y = 2.0 - radius * (np.cos(theta) - np.cos(0.3))
    np.testing.assert_allclose(state, [expected_x, expected_y, theta, 0.5, 0.2], atol=1e-10)
    assert plant.time == pytest.approx(4.0)


def test_torques_accelerate_as_the_reduced_dynamics_say():
    model = ModelConfig()
    plant = Plant(PlantConfig(model=model), ConstantDisturbance([0.3, -0.2]))
    plant.reset(np.zeros(5))
    state = plant.step([1.0, 0.5], 2.0)
    b_v, b_w = model.input_gains
    assert b_v == pytest.approx(1 / (4.0 * 0.1)) and b_w == pytest.approx(0.4 / (2.5 * 0.1))
    assert state[3] == pytest.approx(2.0 * (b_v * 1.5 + 0.3))
    assert state[4] == pytest.approx(2.0 * (b_w * 0.5 - 0.2))
    assert state[2] == pytest.approx(0.5 * 2.0 ** 2 * (b_w * 0.5 - 0.2))


def test_rk4_converges_at_fourth_order_under_a_time_varying_disturbance():
    class Sine:
        def acceleration(self, t):
            t = np.asarray(t)
            return np.column_stack([np.sin(3 * t), np.cos(2 * t)])

    def final(step):
        plant = Plant(PlantConfig(step=step), Sine())
        plant.reset([0, 0, 0, 0.5, 0.1])
        return plant.step([0.1, 0.0], 3.0)
    exact = final(1e-4)
    coarse, fine = (np.abs(final(s) - exact).max() for s in (0.02, 0.01))
    assert coarse / fine > 12   # 2^4 = 16 for a fourth-order method


def test_wheel_split_round_trips():
    np.testing.assert_allclose(split_wheel_torques(wheel_sum_difference([1.5, -0.5])),
                               [1.5, -0.5])


@pytest.mark.parametrize('field', ['mass', 'inertia', 'wheel_radius', 'half_track'])
def test_non_positive_physical_parameter_is_rejected(field):
    with pytest.raises(ConfigError, match=field):
        ModelConfig(**{field: 0.0})
