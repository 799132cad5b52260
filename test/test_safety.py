"""The on-board side is safe by itself: every plan row it is sent is within the bounds, it
clamps whatever else arrives, bounds open-loop driving, and the drive brakes a robot nobody
drives; the outer loop rests when it must and never jumps its command."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from wmr_dualloop.core.config import ScenarioConfig
from wmr_dualloop.core.drive import Drive, DriveConfig
from wmr_dualloop.core.force_controller import ForceConfig, ForceController, LimitsConfig
from wmr_dualloop.core.lmpc import LmpcConfig
from wmr_dualloop.core.motion_controller import DONE, WAITING, MotionConfig, MotionController
from wmr_dualloop.core.plant import ModelConfig
from wmr_dualloop.core.paths import Finite
from wmr_dualloop.core.simulation import scenario_plant
from wmr_dualloop.core.trajectories import Circle, CircleConfig, PathConfig, Rose, RoseConfig

finite = dict(allow_nan=False, allow_infinity=False)
LMPC = LmpcConfig(solver='quadprog')
H, T = 0.2, 0.01


def motion(trajectory, **config):
    return MotionController(MotionConfig(lmpc=LMPC, **config), trajectory, 0.4, H, 0.1)


@settings(max_examples=120, deadline=None)
@given(error=st.tuples(st.floats(-5, 5, **finite), st.floats(-5, 5, **finite),
                       st.floats(-np.pi, np.pi, **finite)),
       t=st.floats(0.0, 40.0, **finite), steps=st.integers(1, 8),
       previous=st.tuples(st.floats(-0.8, 0.8, **finite), st.floats(-1.0, 1.0, **finite)),
       controller=st.sampled_from(['lmpc-triggered', 'lmpc', 'mpc']))
def test_every_published_plan_row_is_within_every_bound(error, t, steps, previous, controller):
    rose = Rose(RoseConfig())
    outer = motion(rose, controller=controller)
    outer.reset(previous_command=previous)
    command = np.array(previous)
    for k in range(steps):
        time = round(t / H) * H + k * H
        ref = rose.sample(time)
        pose = np.array([ref.x, ref.y, ref.theta]) - np.array(error) * (1.0 - 0.1 * k)
        out = outer.step(time, pose)
        rows, offsets, poses = outer.planned_sequence(out)
        # The whole prediction is handed on (the inner loop bounds how long it follows it),
        # its constrained rows as solved.
        ell = out.steps_since_solve
        if out.plan is None:                          # a failed solve: the held command
            assert len(rows) == 1
        else:
            assert len(rows) == LMPC.prediction_horizon - ell
            np.testing.assert_array_equal(rows[1:outer.usable_rows - ell],
                                          out.plan.commands[ell + 1:outer.usable_rows])
        assert np.all(np.diff(offsets) > 0)
        assert np.all(np.abs(rows) <= LMPC.velocity_bounds + 1e-6)
        increments = np.diff(np.vstack([command, rows]), axis=0)
        assert np.all(np.abs(increments) <= LMPC.increment_bounds + 1e-6)
        command = rows[0]


def test_a_trajectory_that_ends_is_done_and_the_command_comes_to_rest():
    circle = Finite(Circle(CircleConfig()), 4.0, PathConfig())
    outer = motion(circle, controller='lmpc')
    outer.reset()
    outputs = []
    for k in range(60):
        ref = circle.sample(k * H)
        outputs.append(outer.step(k * H, [ref.x, ref.y, ref.theta]))
    reasons = [o.reason for o in outputs]
    first = reasons.index(DONE)
    assert first * H == pytest.approx(circle.end_time, abs=H)
    assert set(reasons[first:]) == {DONE}
    commands = np.array([o.command for o in outputs])
    assert np.all(np.abs(np.diff(commands, axis=0)) <= LMPC.increment_bounds + 1e-9)
    np.testing.assert_allclose(commands[-5:], 0.0)
    assert not any(o.solved for o in outputs[first:])


def test_a_new_trajectory_takes_over_without_a_jump_in_the_command():
    rose = Rose(RoseConfig())
    outer = motion(rose, controller='lmpc')
    outer.reset()
    commands = []
    for k in range(40):
        if k == 20:     # a circle elsewhere, as a path arriving on the topic would replace it
            outer.set_trajectory(Circle(CircleConfig(radius=1.0, center=(2.0, 0.0))))
        ref = rose.sample(k * H)
        commands.append(outer.step(k * H, [ref.x, ref.y, ref.theta]).command)
    jumps = np.abs(np.diff(np.array(commands), axis=0))
    assert np.all(jumps <= LMPC.increment_bounds + 1e-9)
    assert jumps[19:22].max() > 0.05         # it did change course


def test_without_a_trajectory_the_outer_loop_waits_at_rest():
    outer = motion(None)
    outer.reset(previous_command=(0.5, 0.6))
    outs = [outer.step(k * H, [0.0, 0.0, 0.0]) for k in range(5)]
    assert {o.reason for o in outs} == {WAITING}
    np.testing.assert_allclose([o.command for o in outs][-1], 0.0)
    assert outer.solves == 0


def drive_robot(force, seconds, plan=None, stop_sending_at=None, start=(0.0, 0.0),
                disturbance=True):
    """The force controller on the simulated robot, sent ``plan`` rows every h."""
    scenario = ScenarioConfig() if disturbance else ScenarioConfig(
        disturbance=dict_disturbance_off())
    plant = scenario_plant(scenario)
    plant.reset([0.0, 0.0, 0.0, *start])
    controller = ForceController(force, ModelConfig(), 0.1, T)
    states, commands = [], []
    for j in range(int(round(seconds / T)) + 1):
        t = j * T
        if plan is not None and j % 20 == 0 and (stop_sending_at is None or t < stop_sending_at):
            controller.offer(t, plan(t), H * np.arange(len(plan(t))))
        out = controller.step(t, plant.state[3:])
        states.append(plant.state.copy())
        commands.append(np.concatenate([out.command, out.command_rate]))
        plant.step(out.torques, T)
    controller.commands = np.array(commands)
    return np.array(states), controller


def dict_disturbance_off():
    from wmr_dualloop.core.disturbances import DisturbanceConfig, PulseConfig, SinusoidConfig
    return DisturbanceConfig(sinusoid=SinusoidConfig(enabled=False),
                             pulse=PulseConfig(enabled=False))


def test_an_absurd_command_is_clamped_to_the_inner_loops_limits():
    force = ForceConfig()
    states, controller = drive_robot(force, 8.0, plan=lambda t: [[100.0, -100.0]])
    limits = force.limits
    assert controller.clamped >= 1
    assert np.abs(states[:, 3]).max() <= 1.05 * limits.v_max
    assert np.abs(states[:, 4]).max() <= 1.05 * limits.omega_max
    assert np.abs(states[-100:, 3]).min() > 0.95 * limits.v_max   # it does drive at the limit
    # What it tracks never exceeds the limits, nor do its rates.
    tracked = controller.commands
    assert np.all(np.abs(tracked[:, :2]) <= limits.velocity + 1e-12)
    assert np.all(np.abs(tracked[:, 2:]) <= limits.rates + 1e-9)


def test_the_paper_scenario_never_reaches_the_limits():
    from wmr_dualloop.core.config import load_experiment_config
    from wmr_dualloop.core.simulation import run_experiment
    import dataclasses
    config = load_experiment_config(None)
    loose = dataclasses.replace(config, force=dataclasses.replace(
        config.force, limits=LimitsConfig(v_max=100.0, omega_max=100.0, acceleration=1e4,
                                          angular_acceleration=1e4)))
    a, b = run_experiment(config, 20.0), run_experiment(loose, 20.0)
    np.testing.assert_array_equal(a.state, b.state)


@pytest.mark.parametrize('start', [(0.8, 1.0), (-0.8, -1.0), (0.8, -1.0), (0.0, 0.0)])
def test_the_robot_is_at_rest_within_5_s_of_the_last_plan(start):
    # A plan of the LMPC's constrained length at full speed; then nothing more comes.
    force = ForceConfig()
    rows = lambda t: [start] * 6                            # noqa: E731
    states, _ = drive_robot(force, 12.0, plan=rows, stop_sending_at=3.0, start=start)
    last = 2.8                                              # stamp of the last plan
    after = np.arange(len(states)) * T >= last + 5.0
    assert np.all(np.abs(states[after, 3]) < 0.05) and np.all(np.abs(states[after, 4]) < 0.05)
    # It followed the stored plan at most max_open_loop past its stamp, then stopped.
    following = (np.arange(len(states)) * T > last) & \
        (np.arange(len(states)) * T < last + force.schedule.max_open_loop)
    if any(start):
        assert np.abs(states[following, 3] - start[0]).max() < 0.1


def test_the_drive_brakes_a_robot_nobody_drives_to_rest():
    scenario = ScenarioConfig()
    plant = scenario_plant(scenario)
    plant.reset([0.0, 0.0, 0.0, 0.8, 1.0], time=12.0)
    drive = Drive(DriveConfig(), scenario.plant.model.input_gains)
    states = []
    for j in range(500):           # 5 s; the last torques came at 12 s
        age = 0.2 + j * T
        torques = drive.torques(age, [3.0, 3.0], plant.state[3:], T)
        assert np.all(np.abs(torques) <= DriveConfig().torque_limit)
        states.append(plant.step(torques, T))
    states = np.array(states)
    moving = np.nonzero((np.abs(states[:, 3]) >= 0.05) | (np.abs(states[:, 4]) >= 0.05))[0]
    assert drive.braking
    assert (moving[-1] + 1) * T <= 2.0          # at rest within 2 s, and it stays at rest
    assert np.hypot(*states[-1, :2]) <= 0.5
    # Torques that are fresh again release the brake.
    np.testing.assert_array_equal(drive.torques(0.0, [1.0, 2.0], states[-1, 3:], T), [1.0, 2.0])
    assert not drive.braking


def test_a_loop_wound_up_by_a_brake_does_not_drive_the_robot_past_its_limits():
    """The wheels held at rest for 0.6 s (a drive's brake, an obstacle) while 0.6 m/s is
    asked: integral, adaptive gain and disturbance estimate wind up. Released, the robot
    stays within the limits plus the overspeed margin (without the governor it reached
    2.3 m/s and 3.0 rad/s); on the paper's scenario the governor never acts."""
    from wmr_dualloop.core.config import load_experiment_config, replaced
    from wmr_dualloop.core.simulation import ClosedLoop, make_plant
    config = load_experiment_config('config/paper.yaml')
    limits = config.force.limits
    peaks = {}
    for overspeed in (limits.overspeed, 10.0):     # the governor, and (far off) none
        force = ForceController(replaced(config, 'force.limits', overspeed=overspeed).force,
                                config.model, 0.1, T)
        plant = make_plant(config)
        plant.reset(np.array([0.0, 0.0, 0.0, 0.6, 0.3]))
        peak = np.zeros(2)
        for j in range(800):
            if j % 20 == 0:
                force.offer(j * T, [[0.6, 0.3]])
            plant.step(force.step(j * T, plant.odometry()[3:]).torques, T)
            if 200 <= j < 260:
                plant.state[3:] = 0.0
            elif j >= 260:
                peak = np.maximum(peak, np.abs(plant.state[3:]))
        peaks[overspeed] = peak
    bound = limits.velocity * (1.0 + limits.overspeed)
    assert np.all(peaks[limits.overspeed] <= bound), peaks
    assert np.all(peaks[10.0] > 2.0 * limits.velocity), peaks
    loop = ClosedLoop(config)
    loop.run(60.0)
    assert loop.force.governed_steps == 0


def test_the_governor_brakes_back_gently_enough_for_old_odometry():
    """50 ms of odometry latency: a governor braking a velocity past its bound back within
    one period acts on a measurement five periods old and loses the robot; over
    ``overspeed_time`` (0.1 s) the loop tracks as well as without a governor, about."""
    from wmr_dualloop.core.config import load_experiment_config
    from wmr_dualloop.core.metrics import compute_metrics
    from wmr_dualloop.core.simulation import run_experiment

    def rms(**limits):
        config = load_experiment_config('config/paper.yaml', {
            'plant_sim': {'odometry.latency': 0.05},
            'force_controller': {f'limits.{k}': v for k, v in limits.items()}})
        return compute_metrics(run_experiment(config, 60.0))['rms_position_error_m']
    gentle, deadbeat, none = rms(), rms(overspeed_time=0.0), rms(overspeed=10.0)
    assert deadbeat > 1.0                  # metres: the robot is lost
    assert gentle < 1.5 * none and gentle < 0.2
