"""The WMR simulated by MuJoCo (``plant.engine: mujoco``), with the interface of
:class:`~.plant.Plant`.

The robot is an MJCF file (:mod:`.robot_model`: the base body, two driven wheel joints, a
floor): wheels with real contact and friction, casters, tyres that scrub in turns, a body
that can pitch and roll. Per :meth:`MujocoPlant.step` (one inner period) the held wheel
torques drive the wheel joints' motor actuators for a whole number of MuJoCo timesteps.

What applies as with the ODE plant:

- the disturbance (:mod:`.disturbances`) as an external wrench on the base, set at every
  timestep: a force ``m d_v`` along the heading through the base's centre of mass and a yaw
  torque ``J d_omega``, with m, J the robot's rolling mass and yaw inertia about the axle
  centre (:func:`.robot_model.describe`), so the generalised force is the ODE plant's;
- the drive lag ``torque_lag`` T_a: each motor torque follows its command as
  ``tau_m = tau + (tau_m(t0) - tau) exp(-(t - t0) / T_a)``, evaluated at every timestep;
- odometry noise and latency (:mod:`.odometry`), applied to :meth:`MujocoPlant.odometry`.

What does not: ``plant.model`` (the truth is the MJCF), ``plant.step`` (MuJoCo's timestep
is ``plant.mujoco.timestep`` or the file's), and the ODE plant's wheel friction, slip, payload
step and slope: they are the contact model's business here, and a configuration asking for
them with this engine is refused (:class:`~.plant.PlantConfig`). Floor and caster friction and a
payload fixed to the base are options of the MJCF (``plant.mujoco.*``).

State: the base frame's planar pose ``[x, y, yaw]`` (yaw unwrapped) and its twist ``[v,
omega]`` (v along the heading, omega the yaw rate), which is also what :meth:`odometry`
gives (an ideal twist sensor: the wheel encoders' speeds are :meth:`wheel_states`, and with
tyres that scrub or slip they differ from the base's twist). A non-finite MuJoCo state, or
one MuJoCo had to reset for a diverging acceleration, raises :class:`SimulationError` naming
the step and the state.
"""

import math

import numpy as np

from .errors import ConfigError, SimulationError
from .plant import ModelConfig
from .robot_model import import_mujoco, load_robot, settled_state

STEP_TOLERANCE = 1e-9   # relative: a period this close to a whole number of timesteps is one


def _yaw(quat):
    w, x, y, z = quat
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class MujocoPlant:
    """MuJoCo integration of the MJCF robot under held wheel torques (module docstring).

    The attributes of :class:`~.plant.Plant`: ``state``, ``time``, ``command``,
    ``motor_torques``, ``loaded`` (always False: a payload is on from the start),
    ``disturbance``, and ``model`` (the :class:`ModelConfig` of the MJCF), ``robot``
    (:class:`~.robot_model.Robot`).
    """

    def __init__(self, config, disturbance, robot=None):
        self._mujoco = import_mujoco()
        self.config = config
        self.robot = load_robot(config.mujoco) if robot is None else robot
        robot = self.robot
        self.model = ModelConfig(mass=robot.rolling_mass, inertia=robot.yaw_inertia,
                                 wheel_radius=robot.wheel_radius, half_track=robot.half_track)
        self.disturbance = disturbance
        self.loaded = False
        self._data = self._mujoco.MjData(robot.model)
        self._rest, _ = settled_state(robot)
        self._timestep = robot.model.opt.timestep
        self._step_index = 0
        self.reset(np.zeros(5))

    def reset(self, state, time=0.0):
        """Put the robot at rest height on its floor with ``[x, y, yaw, v, omega]`` at
        ``time``; motor torques and command zero."""
        mujoco, robot, data = self._mujoco, self.robot, self._data
        x, y, yaw, v, omega = np.array(state, dtype=float).reshape(5).tolist()
        mujoco.mj_resetData(robot.model, data)
        data.qpos[:] = self._rest
        q = robot.base_qpos
        rest_yaw = _yaw(self._rest[q + 3:q + 7])
        turn = np.array([math.cos((yaw - rest_yaw) / 2.0), 0.0, 0.0,
                         math.sin((yaw - rest_yaw) / 2.0)])
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, turn, self._rest[q + 3:q + 7])
        data.qpos[q:q + 2] = x, y
        data.qpos[q + 3:q + 7] = quat
        d = robot.base_dof
        data.qvel[d:d + 2] = v * math.cos(yaw), v * math.sin(yaw)
        data.qvel[d + 5] = omega
        r, R = robot.wheel_radius, robot.half_track
        data.qvel[robot.wheel_dof] = robot.signs * np.array([v + R * omega, v - R * omega]) / r
        data.time = float(time)
        self.time = float(time)
        self.command = np.zeros(2)
        self.motor_torques = np.zeros(2)
        self._step_index = 0
        self._yaw = yaw
        self._apply_disturbance(self.disturbance.acceleration(np.array([self.time]))[0])
        mujoco.mj_forward(robot.model, data)
        self.state = self._read_state()
        self._acceleration = self._body_acceleration()

    def _apply_disturbance(self, acceleration):
        data, robot = self._data, self.robot
        d_v, d_w = acceleration
        force = self.model.mass * d_v
        data.xfrc_applied[robot.base] = (force * math.cos(self._yaw), force * math.sin(self._yaw),
                                         0.0, 0.0, 0.0, self.model.inertia * d_w)

    def _read_state(self):
        data, robot = self._data, self.robot
        q, d = robot.base_qpos, robot.base_dof
        yaw = _yaw(data.qpos[q + 3:q + 7])
        self._yaw += math.remainder(yaw - self._yaw, 2.0 * math.pi)
        heading = math.cos(self._yaw), math.sin(self._yaw)
        linear = data.qvel[d:d + 2]
        # The free joint's angular velocity is in the body frame: its world z is the yaw rate.
        omega = float(data.xmat[robot.base][6:9] @ data.qvel[d + 3:d + 6])
        x, y = data.qpos[q:q + 2].tolist()
        return np.array([x, y, self._yaw, heading[0] * linear[0] + heading[1] * linear[1],
                         omega])

    def _body_acceleration(self):
        """``[v', omega']`` from MuJoCo's accelerations of the last forward pass."""
        data, robot = self._data, self.robot
        d = robot.base_dof
        linear = data.qacc[d:d + 2]
        yaw = self._yaw
        return np.array([math.cos(yaw) * linear[0] + math.sin(yaw) * linear[1],
                         float(data.xmat[robot.base][6:9] @ data.qacc[d + 3:d + 6])])

    def step(self, torques, duration):
        """Advance by ``duration`` (a whole number of MuJoCo timesteps) with ``torques =
        [tau_l, tau_r]`` commanded; return the state."""
        mujoco, robot, data = self._mujoco, self.robot, self._data
        count = round(duration / self._timestep)
        if count < 1 or abs(count * self._timestep - duration) > STEP_TOLERANCE * duration:
            raise ConfigError(f'timing.inner_period={duration!r}: must be a whole number of '
                              f'MuJoCo timesteps ({self._timestep!r} s, plant.mujoco.timestep '
                              f'or {robot.path})')
        command = np.array(torques, dtype=float)
        self.command = command
        offsets = self._timestep * np.arange(count)
        lag = self.config.torque_lag
        if lag > 0.0:
            motor = command + (self.motor_torques - command) * np.exp(-offsets / lag)[:, None]
            self.motor_torques = command + (self.motor_torques - command) * math.exp(
                -duration / lag)
        else:
            motor = np.broadcast_to(command, (count, 2))
            self.motor_torques = command
        disturbance = self.disturbance.acceleration(self.time + offsets)
        before = self.state[3:].copy()
        model, step, atan2, cos, sin = robot.model, mujoco.mj_step, math.atan2, math.cos, math.sin
        ctrl, wrench, quat = data.ctrl, data.xfrc_applied[robot.base], data.qpos[
            robot.base_qpos + 3:robot.base_qpos + 7]
        actuators = robot.actuators
        forces = (disturbance * (self.model.mass, self.model.inertia)).tolist()
        drives = (motor * robot.signs).tolist()
        for (force, torque), drive in zip(forces, drives):
            ctrl[actuators] = drive
            w, x, y, z = quat.tolist()
            # The heading the force acts along, from the base's quaternion (planar yaw).
            yaw = atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            wrench[:] = (force * cos(yaw), force * sin(yaw), 0.0, 0.0, 0.0, torque)
            step(model, data)
        self._check_finite()
        self._step_index += 1
        self.time += duration
        self.state = self._read_state()
        self._acceleration = (self.state[3:] - before) / duration
        return self.state.copy()

    def _check_finite(self):
        data = self._data
        if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
                and np.isfinite(data.qacc).all()):
            raise SimulationError(
                f'{self.robot.path}: MuJoCo state not finite at step {self._step_index + 1} '
                f'(t = {self.time:.3f} s to {data.time:.3f} s, from the state '
                f'{np.array2string(self.state, precision=4)}): '
                f'qpos={np.array2string(data.qpos, precision=4, max_line_width=10**4)} '
                f'qvel={np.array2string(data.qvel, precision=4, max_line_width=10**4)}')

    def odometry(self):
        """``[x, y, yaw, v, omega]``: the base's planar pose and twist (module docstring)."""
        return self.state.copy()

    def wheel_states(self):
        """``(angles, speeds)`` of the two wheel joints [rad, rad/s], signed so that positive
        rolls forward."""
        robot, data = self.robot, self._data
        return (data.qpos[robot.wheel_qpos] * robot.signs,
                data.qvel[robot.wheel_dof] * robot.signs)

    def lumped_disturbance(self, nominal: ModelConfig):
        """``[d_v, d_omega]`` the ESO estimates, relative to the ``nominal`` model: the base's
        twist acceleration over the last :meth:`step` (its change over the period; after
        :meth:`reset`, MuJoCo's acceleration under zero torque) minus what the nominal model
        predicts from the torques commanded, ``a - b_nom tau_bar``."""
        c_l, c_r = self.command.tolist()
        b_v, b_w = nominal.input_gains
        a_v, a_w = self._acceleration.tolist()
        return np.array([a_v - b_v * (c_l + c_r), a_w - b_w * (c_l - c_r)])
