"""Property-based checks of the core: bounded inputs never give an out-of-bound output."""

import numpy as np
from hypothesis import given, settings, strategies as st

from wmr_dualloop.core.force_controller import ForceConfig, ForceController
from wmr_dualloop.core.lmpc import LmpcConfig, LmpcController, ReferenceWindow
from wmr_dualloop.core.plant import ModelConfig

finite = dict(allow_nan=False, allow_infinity=False)
CONFIG = LmpcConfig(solver='quadprog')
CONTROLLER = LmpcController(CONFIG, 0.2, command_ramp=0.1)
FORCE = ForceConfig()


@settings(max_examples=150, deadline=None)
@given(error=st.tuples(st.floats(-3, 3, **finite), st.floats(-3, 3, **finite),
                       st.floats(-np.pi, np.pi, **finite)),
       heading=st.floats(-np.pi, np.pi, **finite), speed=st.floats(0.05, 0.7, **finite),
       turn=st.floats(-0.9, 0.9, **finite),
       previous=st.tuples(st.floats(-0.8, 0.8, **finite), st.floats(-1.0, 1.0, **finite)))
def test_lmpc_commands_respect_their_bounds(error, heading, speed, turn, previous):
    count = CONFIG.prediction_horizon + 2
    theta = heading + turn * 0.2 * np.arange(-1, count - 1)
    window = ReferenceWindow(theta, np.column_stack([np.full(count, speed),
                                                     np.full(count, turn)]))
    previous_command = np.array(previous)
    previous_feedback = window.velocity[0] - previous_command
    plan = CONTROLLER.solve(np.array(error), previous_feedback, window)
    steps = CONFIG.constrained_steps
    commands = plan.commands[:steps]
    increments = np.diff(np.vstack([previous_command, commands]), axis=0)
    assert np.all(np.isfinite(plan.commands))
    assert np.all(np.abs(commands) <= CONFIG.velocity_bounds + 1e-6)
    assert np.all(np.abs(increments) <= CONFIG.increment_bounds + 1e-6)


@settings(max_examples=150, deadline=None)
@given(velocity=st.tuples(st.floats(-5, 5, **finite), st.floats(-5, 5, **finite)),
       command=st.tuples(st.floats(-2, 2, **finite), st.floats(-3, 3, **finite)),
       jump=st.tuples(st.floats(-2, 2, **finite), st.floats(-3, 3, **finite)),
       steps=st.integers(1, 30))
def test_inner_loop_torques_are_finite_and_saturated(velocity, command, jump, steps):
    controller = ForceController(FORCE, ModelConfig(), ramp_time=0.1, period=0.01)
    controller.offer(0.0, [command])
    for j in range(steps):
        if j == steps // 2:
            controller.offer(j * 0.01, [jump])
        measured = np.array(velocity) * (1 + 0.1 * np.sin(j))
        torques = controller.step(j * 0.01, measured).torques
        assert np.all(np.isfinite(torques))
        assert np.all(np.abs(torques) <= FORCE.torque_limit)
