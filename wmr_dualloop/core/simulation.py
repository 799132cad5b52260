"""The headless closed loop, with the timing the ROS graph has.

Per inner period ``T`` (``timing.inner_period``, 10 ms default), at ``t = j T``:

1. the odometry at t is the plant's true pose and encoder twist through the sensor model
   (:mod:`.odometry`: exact by default, else noisy and late as ``odometry.*`` says);
2. every ``h / T``-th period the motion controller steps on that pose; its command and the
   rest of its stored plan go to the inner loop over the link (:mod:`.link`: perfect by
   default, else delayed and lost as configured in the ``link`` section, the link relay
   node's);
3. the force controller takes every message that has arrived by t (oldest first), follows the
   newest plan (:mod:`.command_schedule`) and returns torques for the odometry;
4. the plant integrates ``T`` under those torques (RK4, one step per period by default; with
   ``plant.engine: mujoco`` a whole number of MuJoCo timesteps, :mod:`.mujoco_plant`).

The trace records the true state and the plant's lumped disturbance
(:meth:`.plant.Plant.lumped_disturbance`), both as the plant node publishes them
(``ground_truth``, ``disturbance``).

The ROS lockstep mode reproduces exactly this sequence, which is what makes a lockstep ROS run
equal to :func:`run_experiment` of the same configuration. Trajectory time is the simulated
time (t_start = 0). With ``robot: velocity`` the motion controller's command drives a
:class:`~.velocity_robot.VelocityRobot` directly, held over each outer period (no force
controller: the torques and estimates of the trace are nan).
"""

import time

import numpy as np

from .config import ExperimentConfig, ScenarioConfig
from .disturbances import Disturbance
from .errors import ConfigError
from .force_controller import ForceController
from .link import Inbox
from .metrics import Trace
from .motion_controller import DONE, MotionController
from .odometry import OdometrySensor
from .plant import Plant
from .trajectories import anchored, make_trajectory
from .velocity_robot import VelocityRobot


def initial_state(config: ExperimentConfig, trajectory):
    """The robot's start ``[x, y, theta, v, omega]``: the reference at 0 minus q~(0)."""
    return scenario_start(config.scenario, trajectory)


def scenario_start(scenario: ScenarioConfig, trajectory):
    """:func:`initial_state` from the scenario alone (what the plant node knows):
    ``initial_pose``, or the reference at 0 minus ``initial_error`` (the pose when there is no
    trajectory to start from, a path that arrives on a topic)."""
    v0 = scenario.initial_velocity
    if scenario.start == 'pose' or trajectory is None:
        return np.array([*scenario.initial_pose, v0[0], v0[1]], dtype=float)
    ref = trajectory.sample(0.0)
    e0 = scenario.initial_error
    return np.array([ref.x - e0[0], ref.y - e0[1], ref.theta - e0[2], v0[0], v0[1]])


def make_plant(config: ExperimentConfig):
    """The simulated robot with its true parameters and disturbance."""
    return scenario_plant(config.scenario)


def scenario_plant(scenario: ScenarioConfig):
    """:func:`make_plant` from the scenario alone (what the plant node knows): the
    torque-driven :class:`Plant` (or, ``plant.engine: mujoco``, the
    :class:`~.mujoco_plant.MujocoPlant` of ``plant.mujoco``, its disturbance scaled by the
    MJCF's rolling mass and yaw inertia), or the :class:`VelocityRobot` for
    ``robot: velocity``."""
    if scenario.plant.engine == 'mujoco':
        if scenario.robot == 'velocity':
            raise ConfigError('robot=\'velocity\': the MuJoCo engine simulates a torque-driven '
                              'robot (plant.engine: model for a velocity robot)')
        from .mujoco_plant import MujocoPlant
        from .robot_model import load_robot
        robot = load_robot(scenario.plant.mujoco)
        return MujocoPlant(scenario.plant, Disturbance(
            scenario.disturbance, robot.rolling_mass, robot.yaw_inertia), robot)
    true_model = scenario.plant.model
    disturbance = Disturbance(scenario.disturbance, true_model.mass, true_model.inertia)
    if scenario.robot == 'velocity':
        return VelocityRobot(scenario.velocity_robot, scenario.plant.step, disturbance)
    return Plant(scenario.plant, disturbance)


def scenario_odometry(scenario: ScenarioConfig, period):
    """The odometry sensor of the scenario, sampled every inner ``period``."""
    return OdometrySensor(scenario.odometry, period)


class ClosedLoop:
    """Plant, force controller and motion controller wired as in the paper's Fig. 2."""

    def __init__(self, config: ExperimentConfig):
        self.config = config
        if config.trajectory.name == 'topic':
            raise ConfigError('trajectory.name=\'topic\': a path on a topic needs the ROS graph; '
                              'headless, give it as a file (name: file)')
        self.trajectory = make_trajectory(config.trajectory, config.velocity_bounds)
        self.plant = make_plant(config)
        self.odometry = scenario_odometry(config.scenario, config.timing.inner_period)
        timing = config.timing
        self.force = ForceController(config.force, config.model, timing.command_ramp,
                                     timing.inner_period)
        self.motion = MotionController(config.motion, self.trajectory,
                                       config.model.half_track, timing.outer_period,
                                       timing.command_ramp, budget_clock='cpu')
        self.velocity_robot = config.scenario.robot == 'velocity'

    def run(self, duration, progress=None):
        """Simulate ``duration`` seconds; return the :class:`Trace`.

        ``progress`` is an optional callable taking the number of inner periods just done.
        """
        cfg = self.config
        period = cfg.timing.inner_period
        inbox = Inbox(cfg.link)
        steps = int(round(duration / period))
        state0 = initial_state(cfg, self.trajectory)
        if cfg.trajectory.anchor == 'start_pose' and self.trajectory is not None:
            self.motion.set_trajectory(anchored(self.trajectory, state0[:3]))
            self.trajectory = self.motion.trajectory
        self.plant.reset(state0)
        self.odometry.reset()
        self.force.reset()
        # As the lmpc node does: the first odometry's velocity is the previous command.
        self.motion.reset(previous_command=self.odometry.step(0.0, self.plant.odometry())[3:])
        held = state0[3:]
        n = steps + 1
        rec = {name: np.empty((n, width)) for name, width in
               (('state', 5), ('torques', 2), ('command', 2), ('estimate', 4),
                ('disturbance', 2))}
        outer, outer_every = [], cfg.outer_every
        started = time.perf_counter()
        for j in range(n):
            t = j * period
            measured = self.odometry.step(t, self.plant.odometry())
            if j % outer_every == 0:
                out = self.motion.step(t, measured[:3])
                inbox.receive(t, *self.motion.planned_sequence(out))
                outer.append((t, out))
            rec['state'][j] = self.plant.state
            rec['disturbance'][j] = self.plant.lumped_disturbance(cfg.model)
            if self.velocity_robot:
                for _, commands, _, _ in inbox.due(t):
                    held = commands[0]
                rec['torques'][j] = rec['estimate'][j] = np.nan
                rec['command'][j] = held
                inputs = held
            else:
                for stamp, commands, offsets, poses in inbox.due(t):
                    self.force.offer(stamp, commands, offsets, poses)
                force = self.force.step(t, measured[3:], measured[:3])
                rec['torques'][j] = force.torques
                rec['command'][j] = force.command
                rec['estimate'][j] = force.estimate
                inputs = force.torques
            if j < steps:
                self.plant.step(inputs, period)
            if progress is not None and j % 100 == 0:
                progress(min(100, n - j))
        wall = time.perf_counter() - started
        times = period * np.arange(n)
        return self._trace(times, rec, outer, wall)

    def _trace(self, times, rec, outer, wall):
        ref = self.trajectory.sample(times)
        reference = np.column_stack([ref.x, ref.y, ref.theta, ref.v, ref.omega])
        outputs = [o for _, o in outer]
        return Trace(
            time=times, state=rec['state'], reference=reference, torques=rec['torques'],
            command=rec['command'], estimate=rec['estimate'], disturbance=rec['disturbance'],
            outer_time=np.array([t for t, _ in outer]),
            outer_command=np.array([o.command for o in outputs]),
            outer_error=np.array([o.error for o in outputs]),
            solved=np.array([o.solved for o in outputs]),
            step_time=np.array([o.step_time for o in outputs]),
            solve_time=np.array([o.solve_time for o in outputs]),
            pulse_window=self.plant.disturbance.pulse_window(), wall_time=wall,
            finished_at=next((t for t, o in outer if o.reason == DONE), float('nan')))


def run_experiment(config: ExperimentConfig, duration, progress=None):
    """Build a :class:`ClosedLoop` and run it; return the :class:`Trace`."""
    return ClosedLoop(config).run(duration, progress)
