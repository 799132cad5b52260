"""The approach phase: from far starts, restarts and outages the default controller reaches
the path within its bounds; the paper's run never enters it."""

import os

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from wmr_dualloop.core.approach import Approach, ApproachConfig
from wmr_dualloop.core.config import load_experiment_config, replaced
from wmr_dualloop.core.errors import ConfigError
from wmr_dualloop.core.motion_controller import APPROACH, INNER_SILENT
from wmr_dualloop.core.simulation import ClosedLoop
from wmr_dualloop.core.trajectories import make_trajectory

PAPER = os.path.join(os.path.dirname(__file__), '..', 'config', 'paper.yaml')
CONVERGED = 0.05      # |e_p| below this from the convergence time on [m]
# The starts a restart far from the path gave (docs/dual-loop.md, "The approach phase").
FAR_STARTS = [(-2.5, 0.0, 3.0), (-5.0, 3.0, 2.5), (4.0, -4.0, -2.0), (0.0, 6.0, 3.1)]


def converged_at(times, position_error):
    """The first time after which ``position_error`` stays below :data:`CONVERGED`."""
    above = np.nonzero(position_error >= CONVERGED)[0]
    if above.size == 0:
        return float(times[0])
    return float(times[above[-1] + 1]) if above[-1] + 1 < times.size else float('inf')


def far_run(initial_error, duration):
    """The paper's configuration from ``initial_error``: (config, loop, trace)."""
    config = replaced(load_experiment_config(PAPER), 'scenario',
                      initial_error=tuple(float(e) for e in initial_error))
    loop = ClosedLoop(config)
    return config, loop, loop.run(duration)


def assert_reached_within_bounds(config, trace, start=0.0, within=20.0, final=0.005):
    """Converged within ``within`` s of ``start``, within ``final`` at the end, every command
    within the LMPC's velocity and increment bounds and every torque within its limit."""
    after = trace.time >= start
    error = trace.position_error()
    assert converged_at(trace.time[after], error[after]) <= start + within
    assert error[-1] < final
    lmpc = config.motion.lmpc
    commands = trace.outer_command
    assert np.all(np.abs(commands) <= lmpc.velocity_bounds + 1e-9)
    assert np.all(np.abs(np.diff(commands, axis=0)) <= lmpc.increment_bounds + 1e-9)
    assert np.abs(trace.torques).max() <= config.force.torque_limit


def test_the_phase_engages_above_and_ends_below_the_thresholds_with_hysteresis():
    approach = Approach(ApproachConfig(), 0.2)
    assert not approach.update([0.5, 0.5, 0.1])          # the paper's start: the LMPC's
    assert approach.update([1.2, 0.0, 0.0])              # beyond 1 m
    assert approach.update([0.5, 0.0, 0.0])              # between: still engaged
    assert approach.update([0.05, 0.0, 0.5])             # close, but the heading is not
    assert not approach.update([0.05, 0.0, 0.2])         # both below: released
    assert not approach.update([0.9, 0.0, 1.4])          # between: still released
    assert approach.update([0.0, 0.0, 1.6])              # facing away: engaged
    assert not Approach(ApproachConfig(enabled=False), 0.2).update([5.0, 0.0, 3.0])


def test_a_release_threshold_at_or_above_its_engage_threshold_is_refused():
    with pytest.raises(ConfigError, match='release_distance=1.0'):
        ApproachConfig(release_distance=1.0)
    with pytest.raises(ConfigError, match='release_heading=2.0'):
        ApproachConfig(engage_heading=1.0, release_heading=2.0)


def test_the_law_turns_on_the_spot_toward_a_target_behind_and_keeps_pace_on_the_path():
    trajectory = make_trajectory(load_experiment_config(PAPER).trajectory)
    approach, bounds = Approach(ApproachConfig(), 0.2), np.array([0.8, 1.0])
    ref = trajectory.sample(6.0)
    facing_away = [ref.x + 3.0 * np.cos(ref.theta), ref.y + 3.0 * np.sin(ref.theta),
                   ref.theta]
    command = approach.step(6.0, facing_away, trajectory, bounds)
    assert command[0] == 0.0 and abs(command[1]) == 1.0
    on_path = approach.step(6.0, [ref.x, ref.y, ref.theta], trajectory, bounds)
    assert on_path[0] == pytest.approx(ref.v, rel=0.15)
    assert abs(on_path[1] - ref.omega) < 0.15     # chasing a point 1.2 s on, it cuts in a little


def test_the_intercept_is_the_first_point_of_the_reference_reachable_by_its_time():
    trajectory = make_trajectory(load_experiment_config(PAPER).trajectory)
    approach, bounds = Approach(ApproachConfig(), 0.2), np.array([0.8, 1.0])
    pose = [6.0, -3.0, 0.0]     # 3-7 m off the rose, facing away from it

    def needed(tau):
        ref = trajectory.sample(tau)
        bearing = np.arctan2(ref.y - pose[1], ref.x - pose[0])
        return abs(bearing - pose[2]) / 1.0 + np.hypot(ref.x - pose[0], ref.y - pose[1]) / 0.8
    tau = approach.target_time(2.0, pose, trajectory, bounds)
    assert tau > 2.0 + 5.0
    assert needed(tau) <= tau - 2.0 < needed(tau - 0.2) + 0.2


def test_the_papers_run_never_enters_the_approach():
    config = load_experiment_config(PAPER)
    loop = ClosedLoop(config)
    loop.run(20.0)
    assert loop.motion.approaches == 0


@pytest.mark.parametrize('initial_error', FAR_STARTS)
def test_from_far_starts_the_default_controller_reaches_the_path_within_20_s(initial_error):
    config, loop, trace = far_run(initial_error, 30.0)
    assert np.hypot(*initial_error[:2]) > 2.0
    assert loop.motion.approaches > 0
    assert_reached_within_bounds(config, trace)


@pytest.mark.slow
@settings(max_examples=30, deadline=None, derandomize=True)
@given(distance=st.floats(0.0, 6.0), direction=st.floats(-np.pi, np.pi),
       heading=st.floats(-np.pi, np.pi))
@example(distance=5.982, direction=-2.874, heading=2.05)
@example(distance=5.968, direction=2.886, heading=1.585)
def test_from_any_start_within_6_m_and_any_heading_the_robot_reaches_the_path(
        distance, direction, heading):
    """Within 21 s: 899 of 900 random starts took at most 20 s; the slowest, the second
    example, 20.7 s (6 m beyond the rose's first petal, facing away: the robot has to cross
    the rose and turn about at a far petal; the nonlinear MPC needs 18.57 s there). The
    first example, the slowest of an earlier sample, takes 19.5 s."""
    config, _, trace = far_run((distance * np.cos(direction), distance * np.sin(direction),
                                heading), 25.0)
    assert_reached_within_bounds(config, trace, within=21.0)


def test_after_an_inner_loop_outage_the_robot_reaches_the_path_again():
    """The motion controller rests 8 s (as the node does while the inner loop is silent);
    the robot stops while the reference runs on, about 4 m ahead when the outage ends."""
    config = load_experiment_config(PAPER)
    loop = ClosedLoop(config)
    step, reasons = loop.motion.step, []

    def outage(t, pose):
        out = loop.motion.rest(t, INNER_SILENT) if 4.0 <= t < 12.0 else step(t, pose)
        reasons.append(out.reason)
        return out
    loop.motion.step = outage
    trace = loop.run(36.0)
    assert trace.position_error()[int(12.0 / config.timing.inner_period)] > 3.0
    assert APPROACH in reasons
    assert_reached_within_bounds(config, trace, start=12.0)


@pytest.mark.ros
@pytest.mark.slow
def test_a_restart_far_from_the_path_reaches_it_in_the_graph(graph_factory):
    """``~/stop`` 10 s into the rose, then ``~/start`` with the curve anchored at the origin:
    the reference starts over 4-5 m away, facing elsewhere, and the robot reaches it."""
    from std_srvs.srv import Trigger
    graph = graph_factory(extra={'plant_sim': {'duration': 36.0}})
    node, lmpc, plant = graph.observer, graph.nodes['lmpc'], graph.nodes['plant_sim']
    start, stop = (node.create_client(Trigger, f'/lmpc/{name}') for name in ('start', 'stop'))
    assert graph.spin_until(lambda: start.service_is_ready() and stop.service_is_ready(),
                            timeout=20)

    def call(client):
        future = client.call_async(Trigger.Request())
        assert graph.spin_until(future.done, timeout=20) and future.result().success
    assert graph.spin_until(lambda: (plant.step_index or 0) >= 1000, timeout=120)
    call(stop)
    stopped = plant.step_index
    assert graph.spin_until(lambda: plant.step_index >= stopped + 200, timeout=60)
    call(start)
    samples = []

    def sample():
        ref = lmpc.motion.trajectory.sample((plant._stamp(plant.step_index) - lmpc.t_start) / 1e9)
        samples.append(((plant._stamp(plant.step_index) - lmpc.t_start) / 1e9,
                        np.hypot(ref.x - plant.plant.state[0], ref.y - plant.plant.state[1])))
        return plant.done
    assert graph.spin_until(sample, timeout=300)
    times, error = np.array(samples).T
    assert error[0] > 4.0
    assert lmpc.motion.approaches > 0
    assert converged_at(times, error) <= 20.0
    assert error[-1] < 0.005
