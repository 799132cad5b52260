"""A differential-drive robot in MuJoCo: its MJCF loaded, checked, and measured.

:class:`MujocoConfig` names what the MuJoCo plant needs of a user's MJCF (``plant.mujoco.*``):
the file, the base body (whose frame is the robot's ``base_link``: REP-103, x forward, y left,
z up, its origin the midpoint of the drive axle), the two driven wheel joints, and options
that change the file's world without editing it (floor and caster friction, a payload, the
timestep). :func:`load_robot` loads the file with ``mujoco.MjSpec``, applies those options,
adds a motor actuator on each wheel joint that has none, and refuses, with one line naming the
file and the fault (:class:`ConfigError`), a file that does not load, lacks a named joint or
body, or whose wheels cannot touch a floor.

Wheel order is the paper's: the first joint's torque tau_l turns the robot toward +omega (the
paper's left wheel, ``w_l = (v + R omega) / r``), which on a REP-103 robot is the wheel at
y = -R. A file with the two the other way round is refused (swap ``wheel_joints``); a joint
whose positive rotation rolls backward is driven and read with the opposite sign, so a
positive torque always drives forward.

:func:`describe` gives the ODE model's figures from the MJCF, with MuJoCo's own masses and
inertias (``mj_setConst`` at compile, ``mj_forward`` for the frames)::

    m = M + sum_i I_i / r^2            (rolling mass: body mass plus the wheels' spin inertia)
    J = I_zz,c + sum_i I_i y_i^2 / r^2  (yaw inertia about the axle centre c, wheels' spin
                                         inertia lumped as the paper's model lumps it)

with M the subtree mass of the base, I_i the spin inertia of wheel i about its joint axis, y_i
its lateral offset (R), and I_zz,c the composite inertia about the vertical through c
(parallel-axis theorem over every body). It also finds, by simulating from rest with equal
torque on both wheels, the smallest wheel torque at which a wheel slips or the body tips.
"""

import dataclasses
import math
import os

import numpy as np

from .errors import ConfigError
from .validation import Validated, spec

INSTALL_HINT = "pip install '.[mujoco]'"
SETTLE_TIME = 0.5        # s at rest before the settled pose is taken
LIMIT_TEST_TIME = 0.5    # s of each run from rest in the tip and slip search
SLIP_RATIO = 0.1         # a wheel whose contact moves below (1 - this) of its rim speed slips
TIP_PITCH = 0.05         # rad of pitch or roll that counts as tipping


@dataclasses.dataclass(frozen=True)
class MujocoConfig(Validated):
    """The MJCF robot of ``plant.engine: mujoco`` (module docstring)."""

    model: str = spec('MJCF file of the robot and its floor; a relative path is relative to '
                      'the folder of the parameter file that sets it', '', kind=str,
                      optional=True)
    base_body: str = spec('body whose frame is base_link (origin at the axle centre)',
                          'base_link', kind=str)
    wheel_joints: tuple = spec('driven wheel joints: [the one whose torque tau_l turns the '
                               'robot toward +omega (at y = -R in REP-103), the other]',
                               ('left_wheel_joint', 'right_wheel_joint'), kind=str, length=2)
    timestep: float = spec('MuJoCo timestep [s]; 0: the file\'s (timing.inner_period must be '
                           'a whole number of them)', 0.0, lo=0.0, hi=0.1)
    floor_friction: float = spec('sliding friction of the floor (the world body\'s geoms), '
                                 'the one of its contacts with the tyres; 0: the file\'s', 0.0,
                                 lo=0.0, hi=10.0)
    caster_friction: float = spec('sliding friction of the robot\'s contact geoms other than '
                                  'the drive wheels (casters), the one of their contacts with '
                                  'the floor; 0: the file\'s', 0.0, lo=0.0, hi=10.0)
    payload_mass: float = spec('mass of a payload fixed to the base [kg]; 0: none', 0.0,
                               lo=0.0, hi=1e4)
    payload_position: tuple = spec('where the payload sits in base_link [x, y, z] [m]',
                                   (0.0, 0.0, 0.1), length=3, lo=-10.0, hi=10.0)


def import_mujoco():
    """The ``mujoco`` module, or ConfigError saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise ConfigError(f'plant.engine=\'mujoco\' needs the mujoco package: '
                          f'{INSTALL_HINT}') from None
    return mujoco


def _fault(path, text):
    return ConfigError(f'{path}: {text}')


class Robot:
    """A compiled MJCF robot: ``model``, and the ids and figures the plant and
    :func:`describe` use. Build it with :func:`load_robot`."""

    def __init__(self, config: MujocoConfig, model):
        mujoco = import_mujoco()
        self.config, self.path, self.model = config, config.model, model
        self.base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, config.base_body)
        base_joint = model.body_jntadr[self.base]
        if model.body_jntnum[self.base] < 1 \
                or model.jnt_type[base_joint] != mujoco.mjtJoint.mjJNT_FREE:
            raise _fault(self.path, f'base body {config.base_body!r} has no free joint (the '
                         'robot must move freely on its floor)')
        self.base_qpos = model.jnt_qposadr[base_joint]
        self.base_dof = model.jnt_dofadr[base_joint]
        self.joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
                       for name in config.wheel_joints]
        self.wheel_bodies = [model.jnt_bodyid[j] for j in self.joints]
        self.wheel_qpos = np.array([model.jnt_qposadr[j] for j in self.joints])
        self.wheel_dof = np.array([model.jnt_dofadr[j] for j in self.joints])
        self.actuators = [self._actuator(j) for j in self.joints]
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        self._measure(data)
        self._check_floor()

    def _actuator(self, joint):
        model = self.model
        for a in range(model.nu):
            if model.actuator_trnid[a, 0] == joint:
                return a
        raise _fault(self.path, f'no actuator on {self.model.joint(joint).name!r}')

    def _measure(self, data):
        model, base = self.model, self.base
        rotation = data.xmat[base].reshape(3, 3)
        centre = data.xpos[base]
        radii, offsets, self.signs, spins = [], [], [], []
        for name, joint, body in zip(self.config.wheel_joints, self.joints, self.wheel_bodies):
            geom = self._tyre(name, body)
            radii.append(float(model.geom_size[geom, 0]))
            offsets.append(rotation.T @ (data.xpos[body] - centre))
            axis = rotation.T @ data.xaxis[joint]
            # Rolling on the floor, the wheel's centre moves as axis x (r z): forward or back.
            forward = np.cross(axis, [0.0, 0.0, 1.0])[0]
            if abs(forward) < 0.5:
                raise _fault(self.path, f'wheel joint {name!r}: its axis {axis.round(3)} is not '
                             'lateral in the base frame, so it does not roll the robot forward')
            self.signs.append(1.0 if forward > 0 else -1.0)
            inertia = self._world_inertia(data, body)
            spins.append(float(axis @ inertia @ axis))
        if offsets[0][1] >= offsets[1][1]:
            raise _fault(self.path, f'wheel joint {self.config.wheel_joints[0]!r} is at y = '
                         f'{offsets[0][1]:+.3f} m, {self.config.wheel_joints[1]!r} at '
                         f'{offsets[1][1]:+.3f} m: the first must be the one whose torque turns '
                         'toward +omega, at y < 0 in REP-103 (swap plant.mujoco.wheel_joints)')
        self.signs = np.array(self.signs)
        self.wheel_radius = float(np.mean(radii))
        self.half_track = float((offsets[1][1] - offsets[0][1]) / 2.0)
        bodies = self._subtree()
        masses = model.body_mass[bodies]
        self.body_mass = float(model.body_subtreemass[base])
        com = (masses[:, None] * data.xipos[bodies]).sum(axis=0) / self.body_mass
        self.centre_of_mass = rotation.T @ (com - centre)
        yaw = sum(self._world_inertia(data, b)[2, 2]
                  + model.body_mass[b] * float(np.sum((data.xipos[b] - centre)[:2] ** 2))
                  for b in bodies)
        r = self.wheel_radius
        self.rolling_mass = self.body_mass + sum(spins) / r ** 2
        self.yaw_inertia = float(yaw + sum(s * o[1] ** 2 for s, o in zip(spins, offsets)) / r ** 2)
        self.wheel_height = float(-min(o[2] for o in offsets))

    def _world_inertia(self, data, body):
        rotation = data.ximat[body].reshape(3, 3)
        return rotation @ np.diag(self.model.body_inertia[body]) @ rotation.T

    def _subtree(self):
        model = self.model
        return [b for b in range(model.nbody) if self._descends(b)]

    def _descends(self, body):
        model = self.model
        while body > 0:
            if body == self.base:
                return True
            body = model.body_parentid[body]
        return False

    def _tyre(self, name, body):
        model = self.model
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body
                 and (model.geom_contype[g] or model.geom_conaffinity[g])]
        if not geoms:
            raise _fault(self.path, f'wheel joint {name!r}: its body has no contact geom '
                         '(a tyre)')
        return geoms[0]

    def contact_geoms(self):
        """The robot's geoms that collide: ``(tyres, others)`` (others: the casters)."""
        model = self.model
        tyres = {self._tyre(n, b) for n, b in zip(self.config.wheel_joints, self.wheel_bodies)}
        robot = set(self._subtree())
        others = {g for g in range(model.ngeom) if model.geom_bodyid[g] in robot
                  and (model.geom_contype[g] or model.geom_conaffinity[g])} - tyres
        return sorted(tyres), sorted(others)

    def _check_floor(self):
        model = self.model
        floor = [g for g in range(model.ngeom) if model.geom_bodyid[g] == 0]
        tyres, _ = self.contact_geoms()
        for tyre in tyres:
            touching = [g for g in floor if model.geom_contype[g] & model.geom_conaffinity[tyre]
                        or model.geom_contype[tyre] & model.geom_conaffinity[g]]
            if not touching:
                raise _fault(self.path, 'no floor contact: no geom of the world body collides '
                             f'with the tyre {model.geom(tyre).name or tyre!r} (contype/'
                             'conaffinity)')


def _load_spec(config: MujocoConfig):
    mujoco = import_mujoco()
    path = config.model
    if not path:
        raise ConfigError('plant.mujoco.model=\'\': an MJCF file is required with '
                          'plant.engine: mujoco')
    if not os.path.isfile(path):
        raise _fault(path, 'no such MJCF file')
    try:
        robot = mujoco.MjSpec.from_file(path)
    except ValueError as exc:
        raise _fault(path, 'MJCF does not load: ' + ' '.join(str(exc).split())) from None
    if robot.body(config.base_body) is None:
        raise _fault(path, f'no body {config.base_body!r} (plant.mujoco.base_body)')
    for name in config.wheel_joints:
        joint = robot.joint(name)
        if joint is None:
            raise _fault(path, f'no joint {name!r} (plant.mujoco.wheel_joints)')
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            raise _fault(path, f'wheel joint {name!r} is not a hinge')
    return robot


def _apply_options(robot, config: MujocoConfig):
    mujoco = import_mujoco()
    if config.timestep > 0.0:
        robot.option.timestep = config.timestep
    if config.floor_friction > 0.0:
        for geom in robot.worldbody.geoms:
            geom.friction[0] = config.floor_friction
            # MuJoCo takes the larger friction of two geoms unless one has the higher
            # priority: the floor's then holds against the tyres, the casters' against it.
            geom.priority = 1
    driven = {robot.joint(n).parent.name for n in config.wheel_joints}
    if config.caster_friction > 0.0:
        base = robot.body(config.base_body)
        for geom in _all_geoms(base):
            if geom.parent.name not in driven:
                geom.friction[0] = config.caster_friction
                geom.priority = 2
    if config.payload_mass > 0.0:
        payload = robot.body(config.base_body).add_body()
        payload.name = 'wmr_payload'
        payload.pos = list(config.payload_position)
        payload.mass = config.payload_mass
        # A 10 cm cube's inertia (m a^2 / 6): the payload is a box, not a point.
        cube = config.payload_mass * 0.1 ** 2 / 6.0
        payload.inertia = [cube, cube, cube]
        payload.explicitinertial = True
    existing = {a.target for a in robot.actuators if a.trntype == mujoco.mjtTrn.mjTRN_JOINT}
    for name in config.wheel_joints:
        if name not in existing:
            motor = robot.add_actuator()
            motor.name = f'{name}_motor'
            motor.target = name
            motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
            motor.set_to_motor()
            motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _all_geoms(body):
    yield from body.geoms
    for child in body.bodies:
        yield from _all_geoms(child)


def load_robot(config: MujocoConfig):
    """The :class:`Robot` of ``config``, options applied; ConfigError (one line naming the file
    and the fault) for a file that does not load, lacks a named body or joint, or has no
    floor its wheels touch."""
    robot = _load_spec(config)
    _apply_options(robot, config)
    try:
        model = robot.compile()
    except ValueError as exc:
        raise _fault(config.model, 'MJCF does not compile: '
                     + ' '.join(str(exc).split())) from None
    # A diverging state must stop the run, not be reset to the file's pose behind its back.
    model.opt.disableflags |= import_mujoco().mjtDisableBit.mjDSBL_AUTORESET
    return Robot(config, model)


def settled_state(robot: Robot):
    """``(qpos, contacts)``: the robot at rest on its floor after :data:`SETTLE_TIME` from the
    file's pose, and the number of contacts then."""
    mujoco = import_mujoco()
    model = robot.model
    data = mujoco.MjData(model)
    for _ in range(int(round(SETTLE_TIME / model.opt.timestep))):
        mujoco.mj_step(model, data)
    return data.qpos.copy(), data.ncon


def _failure(robot: Robot, torque, qpos):
    """``'slip'``, ``'tip'`` or None: what ``torque`` on both wheels does from rest."""
    mujoco = import_mujoco()
    model = robot.model
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    data.ctrl[robot.actuators] = torque * robot.signs
    for _ in range(int(round(LIMIT_TEST_TIME / model.opt.timestep))):
        mujoco.mj_step(model, data)
        quat = data.qpos[robot.base_qpos + 3:robot.base_qpos + 7]
        up = np.empty(9)
        mujoco.mju_quat2Mat(up, quat)
        if up[8] < math.cos(TIP_PITCH):
            return 'tip'
    rim = data.qvel[robot.wheel_dof] * robot.signs * robot.wheel_radius
    base = data.qvel[robot.base_dof:robot.base_dof + 3]
    heading = up.reshape(3, 3)[:, 0]
    ground = float(base @ heading)
    slipping = np.abs(ground) < (1.0 - SLIP_RATIO) * np.abs(rim) - 1e-3
    return 'slip' if slipping.any() else None


def limit_torque(robot: Robot, qpos=None):
    """``(torque, kind)``: the smallest equal torque on both wheels [N m] (forward or back,
    from rest) at which within :data:`LIMIT_TEST_TIME` a wheel slips (its contact moves
    slower than (1 - :data:`SLIP_RATIO`) of its rim) or the body tips (pitch or roll beyond
    :data:`TIP_PITCH`), to 1 %; kind is ``'slip'`` or ``'tip'``."""
    qpos = settled_state(robot)[0] if qpos is None else qpos

    def failure(torque):
        return _failure(robot, torque, qpos) or _failure(robot, -torque, qpos)
    low, high = 0.0, 1.0
    while failure(high) is None:
        low, high = high, 2.0 * high
        if high > 1e5:
            return math.inf, 'none'
    while high - low > 0.01 * high:
        middle = (low + high) / 2.0
        if failure(middle) is None:
            low = middle
        else:
            high = middle
    return high, failure(high)


def describe(config: MujocoConfig):
    """The ODE model's figures of the MJCF robot (module docstring) as a dict: ``mass``
    (rolling), ``inertia`` (yaw, about the axle centre), ``wheel_radius``, ``half_track``,
    ``body_mass``, ``centre_of_mass`` (in base_link), ``limit_torque`` and ``limit`` (slip
    or tip), ``contacts`` at rest."""
    robot = load_robot(config)
    qpos, contacts = settled_state(robot)
    torque, kind = limit_torque(robot, qpos)
    return {'model': config.model, 'mass': robot.rolling_mass, 'inertia': robot.yaw_inertia,
            'wheel_radius': robot.wheel_radius, 'half_track': robot.half_track,
            'body_mass': robot.body_mass,
            'centre_of_mass': [float(c) for c in robot.centre_of_mass],
            'limit_torque': torque, 'limit': kind, 'contacts': int(contacts)}
