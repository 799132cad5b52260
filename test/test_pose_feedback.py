"""On-board pose feedback around the plan (core/pose_feedback.py): the poses the plan predicts,
the correction toward them, and what it does to the paper's scenario."""

import math
import warnings

import numpy as np
import pytest
import yaml

from wmr_dualloop.core.config import flatten, load_experiment_config, replaced
from wmr_dualloop.core.force_controller import ForceController
from wmr_dualloop.core.metrics import compute_metrics
from wmr_dualloop.core.pose_feedback import NominalPose, PoseFeedbackConfig, predict_poses
from wmr_dualloop.core.ramp import smoothstep
from wmr_dualloop.core.simulation import ClosedLoop, run_experiment

PAPER = load_experiment_config('config/paper.yaml')
FEEDBACK = replaced(PAPER, 'force.pose_feedback', enabled=True)


def test_the_predicted_poses_are_the_unicycle_under_the_ramped_commands():
    """Against 10 us steps of the same ramped command through the unicycle: the 20 midpoint
    sub-steps per period stay within 5 um over a 20-row (4 s) plan."""
    h, ramp = 0.2, 0.1
    rng = np.random.default_rng(1)
    commands = np.column_stack([0.4 + 0.1 * rng.standard_normal(20),
                                0.3 + 0.3 * rng.standard_normal(20)])
    previous, pose = np.array([0.35, 0.1]), np.array([1.0, -2.0, 0.7])
    predicted = predict_poses(pose, commands, previous, h, ramp)
    dt = 1e-5
    x, y, theta = pose
    fine = []
    for start, row in zip(np.vstack([previous, commands[:-1]]), commands):
        fine.append((x, y, theta))
        for i in range(int(round(h / dt))):
            v, w = start + (row - start) * smoothstep((i + 0.5) * dt / ramp)[0]
            middle = theta + w * dt / 2
            x, y, theta = x + v * math.cos(middle) * dt, y + v * math.sin(middle) * dt, \
                theta + w * dt
    assert predicted.shape == (20, 3)
    np.testing.assert_array_equal(predicted[0], pose)
    assert np.abs(predicted - np.array(fine)).max() < 5e-6


def test_the_correction_is_kanayamas_law_about_the_nominal():
    nominal = NominalPose(PoseFeedbackConfig(enabled=True))
    command = [0.5, 0.2]
    assert nominal.correct(command, [0.0, 0.0, 0.0]) == command        # no nominal yet
    nominal.anchor(0.0, [1.0, 2.0, 0.3])
    np.testing.assert_allclose(nominal.correct(command, [1.0, 2.0, 0.3]), command)
    # 1 cm behind along the heading: faster by K_x x_e; 1 cm to the right of the nominal's
    # path: turn left by v K_y y_e.
    ahead = [math.cos(0.3), math.sin(0.3)]
    behind = [1.0 - 0.01 * ahead[0], 2.0 - 0.01 * ahead[1], 0.3]
    np.testing.assert_allclose(nominal.correct(command, behind), [0.5 + 10.0 * 0.01, 0.2])
    right = [1.0 + 0.01 * ahead[1], 2.0 - 0.01 * ahead[0], 0.3]
    np.testing.assert_allclose(nominal.correct(command, right), [0.5, 0.2 + 0.5 * 64.0 * 0.01])
    nominal.advance(0.1, [0.5, 0.0])                                     # moves with the plan
    np.testing.assert_allclose(nominal.pose, [1.0 + 0.05 * ahead[0], 2.0 + 0.05 * ahead[1], 0.3])


def held_off_the_plan(config, poses, seconds=3.0):
    """A robot driven by the force controller at 0.4 m/s straight along x, its position
    jumped 5 cm sideways at 1 s (what an unseen push does between two outer steps); the
    plan carries ``poses`` (the straight line) or none: the lateral offset at the end."""
    from wmr_dualloop.core.simulation import make_plant
    force = ForceController(config.force, config.model, config.timing.command_ramp,
                            config.timing.inner_period)
    quiet = replaced(replaced(config, 'scenario.disturbance.sinusoid', enabled=False),
                     'scenario.disturbance.pulse', enabled=False)
    plant = make_plant(quiet)
    plant.reset(np.array([0.0, 0.0, 0.0, 0.4, 0.0]))
    h, period = 0.2, config.timing.inner_period
    for j in range(int(seconds / period)):
        t = j * period
        if j % 20 == 0:
            offsets = h * np.arange(20)
            line = np.column_stack([0.4 * (t + offsets), np.zeros(20), np.zeros(20)])
            force.offer(t, np.tile([0.4, 0.0], (20, 1)), offsets,
                        line if poses else None)
        if j == 100:
            plant.state[1] += 0.05
        measured = plant.odometry()
        plant.step(force.step(t, measured[3:], measured[:3]).torques, period)
    return plant.state[1], force


def test_the_inner_loop_brings_the_robot_back_to_the_plans_poses():
    offset, _ = held_off_the_plan(FEEDBACK, poses=True)
    assert abs(offset) < 0.005                       # back on the line within 2 s
    offset, _ = held_off_the_plan(FEEDBACK, poses=False)
    assert offset == pytest.approx(0.05, abs=0.005)  # without poses: as planned, still off
    offset, _ = held_off_the_plan(PAPER, poses=True)
    assert offset == pytest.approx(0.05, abs=0.005)  # feedback off: the poses are ignored


def test_pose_feedback_off_or_without_poses_changes_nothing():
    """The paper's configuration with the poses on every plan is the paper's run, bitwise."""
    trace = run_experiment(PAPER, 20.0)
    loop = ClosedLoop(PAPER)
    loop.force.offer = lambda stamp, commands, offsets, poses=None: \
        ForceController.offer(loop.force, stamp, commands, offsets, None)
    np.testing.assert_array_equal(loop.run(20.0).state, trace.state)


def test_on_the_papers_scenario_the_robot_follows_the_nominal_and_solves_no_more():
    paper = compute_metrics(run_experiment(PAPER, 60.0))
    loop = ClosedLoop(FEEDBACK)
    metrics = compute_metrics(loop.run(60.0))
    assert metrics['rms_position_error_m'] < 0.5 * paper['rms_position_error_m']
    assert metrics['solves'] <= paper['solves']
    assert metrics['max_abs_torque_nm'] < 1.1 * paper['max_abs_torque_nm']
    assert loop.force.governed_steps == 0


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('poses', ['unicycle', 'reference'])
def test_the_graph_runs_pose_feedback_as_headless_and_carries_the_poses(poses):
    """By parameters alone, over the real nodes in lockstep, at the faster outer rate (a
    variant of the comparison): the same run as headless, the poses on every plan."""
    from test_nodes_baselines import assert_same, run_both
    shared = {'timing.outer_period': 0.1, 'timing.command_ramp': 0.05}
    lmpc = {'lmpc.prediction_horizon': 40, 'lmpc.control_horizon': 12, 'lmpc.dv_max': 0.1,
            'lmpc.domega_max': 0.25, 'lmpc.laguerre_pole': 0.8944, 'plan_poses': poses}
    trace, headless = run_both(4.0, shared=shared, lmpc=lmpc,
                               force={'pose_feedback.enabled': True})
    assert trace.outer_time.size == 41
    assert_same(trace, headless)
    without = run_experiment(load_experiment_config(
        'config/paper.yaml', {'shared': shared, 'lmpc': lmpc, 'force_controller': {}}), 4.0)
    assert np.abs(headless.state - without.state).max() > 1e-4   # the feedback acted


@pytest.mark.ros
def test_the_force_controller_node_refuses_pose_feedback_without_the_pose():
    from conftest import InProcessGraph
    from wmr_dualloop.core.errors import ConfigError
    with pytest.raises(ConfigError, match='velocity_source: odometry'):
        InProcessGraph(nodes=('force_controller',),
                       extra={'force_controller': {'pose_feedback.enabled': True,
                                                   'velocity_source': 'joint_states'}})


def _plan_poses(config, t, offset):
    """The poses handed on by a first step at ``t`` from the reference's pose + ``offset``,
    with the reference's poses and the step's plan."""
    from wmr_dualloop.core.motion_controller import MotionController
    from wmr_dualloop.core.trajectories import make_trajectory
    trajectory = make_trajectory(config.trajectory)
    motion = MotionController(config.motion, trajectory, config.model.half_track, 0.2, 0.1)
    ref = trajectory.sample(t + 0.2 * np.arange(config.motion.lmpc.prediction_horizon))
    reference = np.column_stack([ref.x, ref.y, ref.theta])
    output = motion.step(t, reference[0] + offset)
    _, _, poses = motion.planned_sequence(output)
    return poses, reference, output.plan


def test_reference_poses_are_the_reference_at_each_row_and_hold_the_robot_to_it():
    """``plan_poses: reference``: each row's pose is the reference's at the row's time, and on
    the paper's scenario the pose feedback about them beats the one about the unicycle."""
    config = replaced(FEEDBACK, 'motion', plan_poses='reference')
    poses, reference, _ = _plan_poses(config, 3.0, np.array([0.1, 0.2, 0.3]))
    np.testing.assert_allclose(poses, reference, atol=1e-12)
    unicycle = compute_metrics(run_experiment(FEEDBACK, 60.0))
    reference = compute_metrics(run_experiment(config, 60.0))
    assert reference['rms_position_error_m'] < 0.5 * unicycle['rms_position_error_m']
    assert reference['solves'] <= 98          # the paper's count


def test_predicted_poses_are_the_reference_less_the_plans_predicted_errors():
    """``plan_poses: predicted``: row j's pose is q_r(k+j) - q~*(k+j|k), the first the
    measured pose itself; ``feasible`` hands on the reference's poses while the reference
    stays within the velocity bounds over the plan, and the predicted ones once a corner
    tighter than v_r / omega_max (omega_r = 2.15 rad/s, the bound 1) is in it."""
    offset = np.array([0.01, -0.02, 0.05])
    config = replaced(replaced(FEEDBACK, 'motion', plan_poses='predicted'), 'motion.lmpc',
                      increments_of='command')
    poses, reference, plan = _plan_poses(config, 3.0, offset)
    np.testing.assert_allclose(poses, reference - plan.predicted_errors[:len(poses)],
                               atol=1e-12)
    np.testing.assert_allclose(poses[0], reference[0] + offset, atol=1e-12)
    road = replaced(replaced(config, 'motion', plan_poses='feasible'), 'trajectory',
                    name='right_angle')
    road = replaced(road, 'trajectory.right_angle', leg_length=10.0, speed=0.56,
                    corner_radius=0.26)
    # The corner starts at 10 m / 0.56 m/s = 17.9 s: not in the 4 s plan at 10 s, in it at 16.
    before, reference, _ = _plan_poses(road, 10.0, offset)
    np.testing.assert_allclose(before, reference, atol=1e-12)
    into, reference, plan = _plan_poses(road, 16.0, offset)
    np.testing.assert_allclose(into, reference - plan.predicted_errors[:len(into)],
                               atol=1e-12)
    assert np.abs(into - reference).max() > 1e-3


def _spec_overrides(name):
    """The overrides of controller ``name`` of config/campaigns/robustness.yaml (the shipped
    variant, not a copy of it), flattened per section."""
    with open('config/campaigns/robustness.yaml') as spec:
        controllers = {c['name']: c['overrides'] for c in yaml.safe_load(spec)['controllers']}
    return {section: flatten(values) for section, values in controllers[name].items()}


def _spec_controller(name, lag):
    """The paper's scenario under ``name`` (:func:`_spec_overrides`), the plant's torques
    lagging by ``lag`` seconds unmodelled."""
    overrides = {**_spec_overrides(name), 'plant_sim': {'plant.torque_lag': lag}}
    return load_experiment_config('config/paper.yaml', overrides)


@pytest.mark.parametrize('lag', [0.0, 0.03])
def test_the_lag_tolerant_variant_tracks_under_drive_lag_where_the_paper_loop_cycles(lag):
    """``lmpc-triggered-pfr-h0.1-lag-tolerant`` (docs/dual-loop.md) over 30 s: within 0.1 mm
    RMS and the trigger's few solves with no lag and with an unmodelled 30 ms lag, where the
    same outer loop over the paper's inner loop limit-cycles (above 5 mm, a solve every
    step)."""
    tolerant = compute_metrics(run_experiment(
        _spec_controller('lmpc-triggered-pfr-h0.1-lag-tolerant', lag), 30.0))
    assert tolerant['rms_position_error_m'] < 1e-4
    assert tolerant['solves'] < 100                 # of 301 outer steps
    if lag:
        paper_inner = compute_metrics(run_experiment(
            _spec_controller('lmpc-triggered-pfr-h0.1', lag), 30.0))
        assert paper_inner['rms_position_error_m'] > 5e-3
        assert paper_inner['solves'] > 250


def _road(name, speed, radius, duration):
    """``name``'s metrics on a right-angled road of 10 m legs."""
    overrides = _spec_overrides(name)
    overrides['shared'] = {**overrides['shared'], 'trajectory.name': 'right_angle',
                           'trajectory.right_angle.leg_length': 10.0,
                           'trajectory.right_angle.speed': speed,
                           'trajectory.right_angle.corner_radius': radius}
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')     # clarabel warns of the infeasible problems
        return compute_metrics(run_experiment(
            load_experiment_config('config/paper.yaml', overrides), duration))


def test_the_corner_variant_follows_corners_the_reference_variant_fights():
    """``lmpc-triggered-pff-h0.1-lag-tolerant`` against the same loop with the paper's
    increments and the reference's poses: through a corner the bounds can follow (0.45 m/s
    round 0.66 m, at 22 s) it stays within 1.5 mm RMS over 10-30 s where the other leaves
    more than twice as much (measured 0.72 against 3.15 mm); through one they cannot (0.76
    m/s round 0.33 m, omega_r = 2.3 rad/s) its largest error stays below half the campaign's
    failure bound of 0.5 m, which the other exceeds (measured 0.16 against 0.57 m)."""
    corner, fighting = (_road(name, 0.45, 0.66, 30.0) for name in (
        'lmpc-triggered-pff-h0.1-lag-tolerant', 'lmpc-triggered-pfr-h0.1-lag-tolerant'))
    assert corner['rms_position_error_m'] < 1.5e-3
    assert fighting['rms_position_error_m'] > 2.0 * corner['rms_position_error_m']
    assert corner['solves'] <= 98                            # of 301 steps
    tight, failing = (_road(name, 0.76, 0.33, 25.0) for name in (
        'lmpc-triggered-pff-h0.1-lag-tolerant', 'lmpc-triggered-pfr-h0.1-lag-tolerant'))
    assert tight['max_position_error_after_10s_m'] < 0.25
    assert failing['max_position_error_after_10s_m'] > 0.5


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('name', ['lmpc-triggered-pfr-h0.1-lag-tolerant',
                                  'lmpc-triggered-pff-h0.1-lag-tolerant'])
def test_the_graph_runs_the_lag_tolerant_variants_as_headless_through_a_tight_corner(name):
    """The lag-tolerant variants' parameters over the real nodes in lockstep, on a
    right-angled road whose corner (at 3.6 s) is tighter than the bounds allow (the paper's
    increments: the QP is infeasible there, and relaxed), with a 20 ms unmodelled drive lag:
    the same run as headless."""
    from test_nodes_baselines import run_both
    variant = _spec_overrides(name)
    shared = {**variant['shared'], 'trajectory.name': 'right_angle',
              'trajectory.right_angle.leg_length': 2.0, 'trajectory.right_angle.speed': 0.56,
              'trajectory.right_angle.corner_radius': 0.26}
    plant = {'plant.torque_lag': 0.02}
    trace, headless = run_both(6.0, shared=shared, lmpc=variant['lmpc'],
                               force=variant['force_controller'], plant=plant)
    # Not to 1e-9 as the other variants: near the corner the bounds are active and the
    # backend's interior-point solves carry the last-bit differences of the graph's inputs
    # (the heading through the odometry's quaternion) into the commands at ~1e-7 (measured:
    # commands 3e-8, torques 2e-7 N m, positions 2e-9 m). The bound is 1e-6 m.
    np.testing.assert_array_equal(trace.solved, headless.solved)
    np.testing.assert_allclose(trace.outer_command, headless.outer_command, atol=1e-5)
    np.testing.assert_allclose(trace.torques, headless.torques, atol=1e-5)
    np.testing.assert_allclose(trace.state[:, :2], headless.state[:, :2], atol=1e-6)
    loop = ClosedLoop(load_experiment_config('config/paper.yaml', {
        **variant, 'shared': shared, 'plant_sim': plant}))
    loop.run(6.0)
    assert loop.motion.failures == 0
    # The command's increments keep every problem feasible; the paper's need relaxing.
    assert (loop.motion.relaxed > 0) == (name == 'lmpc-triggered-pfr-h0.1-lag-tolerant')
