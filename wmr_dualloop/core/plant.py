"""The differential-drive WMR: kinematics and reduced dynamics, integrated with RK4.

Paper section "Mathematical description of the WMR model" (eqs. 1-7 and 40-41)::

    x' = v cos(theta),  y' = v sin(theta),  theta' = omega             (kinematics, eq. 3)
    m v'     = (tau_l + tau_r) / r      + m d_v                         (eq. 40)
    J omega' = R (tau_l - tau_r) / r    + J d_omega                     (eq. 41)

where ``(d_v, d_omega) = -M_bar^-1 tau_bar_d`` is the disturbance acceleration supplied by
:mod:`.disturbances`. Symbols: m -> ``mass``, J -> ``inertia``, r -> ``wheel_radius``,
R -> ``half_track`` (half the distance between the wheels). The state is
``[x, y, theta, v, omega]`` in the ``odom`` frame with ``v, omega`` in ``base_link``.

Realistic conditions (fields of :class:`PlantConfig`, each off at its default of zero; all off,
the plant is the model above to the last bit). With all of them::

    m(t) v'     = (tau_ml + tau_mr + tau_fl + tau_fr) / r  + m d_v + F cos(psi - theta)
    J(t) omega' = R (tau_ml - tau_mr + tau_fl - tau_fr) / r + J d_omega

- Torque lag (``torque_lag`` = T_a): each wheel's motor torque follows its command tau_i as
  ``T_a tau_mi' = tau_i - tau_mi`` (without lag tau_mi = tau_i). The command is held over a
  call to :meth:`Plant.step`, so the exact solution
  ``tau_mi(t0 + u) = tau_i + (tau_mi(t0) - tau_i) exp(-u / T_a)`` is used at the RK4 stage times
  and the lag adds no state to the integrator. The motor torques start at zero.
- Wheel friction (``friction.*``): a torque against each wheel's rotation,
  ``tau_fi = -(c_i tanh(phi_i' / phi_eps) + b_i phi_i')``, with the wheel speeds
  ``phi_l' = (v + R omega) / ((1 - s_l) r)``, ``phi_r' = (v - R omega) / ((1 - s_r) r)``.
  Which wheel is faster for omega > 0 follows from the paper's sign of tau_l - tau_r: the power
  ``tau_l phi_l' + tau_r phi_r'`` must be ``(tau_l + tau_r) v / r + (tau_l - tau_r) R omega / r``
  (with the other pairing viscous friction would feed energy into the yaw). tanh is a smooth
  sign: with sgn the right-hand side jumps at rest, RK4 (whose order assumes a smooth right-hand
  side) takes stages on both sides, and a coasting wheel chatters about zero speed by one step's
  worth of c instead of stopping; tanh makes it Lipschitz (slope c / phi_eps) at the price that
  a wheel pushed by less than c creeps below phi_eps instead of sticking. A coasting robot
  stops in ``(v0^2 / 2 + pi^2 (r phi_eps)^2 / 12) / a_c`` (a_c its Coulomb deceleration), the
  Coulomb distance plus a term of order phi_eps^2. :class:`PlantConfig` rejects a phi_eps so
  small that RK4 at ``step`` is unstable near rest (a bound on the decay rate there times the
  step above 2.5; RK4's real-axis limit is 2.79): beyond it a stopping wheel chatters about
  zero speed instead of settling.
- Longitudinal slip (``slip`` = [s_l, s_r]): a wheel's contact point moves at (1 - s_i) times
  its rim speed r phi_i'. The traction force is still the wheel torque over r (the wheels'
  inertia is lumped into m and J, as in the paper), so slip leaves the body dynamics unchanged
  and makes the wheels turn faster, by 1 / (1 - s_i). What changes is what the wheel encoders
  measure (:meth:`Plant.odometry`)::

      v_e = (u_l + u_r) / 2,  omega_e = (u_l - u_r) / (2 R),
      u_l = (v + R omega) / (1 - s_l),  u_r = (v - R omega) / (1 - s_r)

  i.e. ``[v_e, omega_e] = S [v, omega]`` with a constant 2x2 matrix S (identity without slip):
  a loop that holds v_e at v_c moves the robot at (1 - s) v_c, and a given wheel rotation takes
  the robot (1 - s) as far.
- Payload step (``payload.*``): from t_p on the mass and inertia are m + dm and J + dJ. The
  disturbance is a generalised force, so its acceleration becomes ``m d_v / (m + dm)`` and
  ``J d_omega / (J + dJ)``. A step that straddles t_p is split there: the change is at t_p
  exactly.
- Slope (``slope.*``): a constant force of magnitude F towards the world direction psi acting
  through the robot's centre. Its component along the heading, ``F cos(psi - theta)``, drives
  the linear channel; the wheels' no-side-slip constraint takes the lateral component, and it
  has no moment about the centre. (A slope of angle alpha pulls with m g sin(alpha) along its
  fall line; F is given directly and does not follow the payload.)

Integration: the torques are held constant over a call to :meth:`Plant.step` (the inner-loop
period), and the ODE is integrated with classic RK4 in steps of at most ``PlantConfig.step``,
by default (0) one per call: the dynamics are smooth at that scale (the paper's pulse has a
standard deviation of 0.1 s), and over the paper's 60 s scenario one 10 ms step per period and
ten 1 ms steps agree to 5e-10 m in position (``wmr-bench`` measures it), at a tenth of the cost;
friction stiff enough to need shorter steps for RK4's stability gets them automatically
(:attr:`PlantConfig.longest_step`). Heading is kept unwrapped. Without friction and slope the
velocity dynamics depend on time only (disturbance, lagged torque, payload), so the velocity
stages are known in advance and only the pose needs the RK4 loop (the fast path); friction
and slope make them depend on the state, and the full right-hand side is evaluated at every
stage.
"""

import dataclasses
import functools
import math

import numpy as np

from .errors import ConfigError
from .robot_model import MujocoConfig
from .validation import Validated, spec

ENGINES = ('model', 'mujoco')
DISTURBANCE_BLOCK = 256   # calls whose disturbance is evaluated in one vectorised call
STABLE_RATE_STEP = 2.5   # largest decay rate x RK4 step accepted (RK4 is stable to 2.79)
TIME_TOLERANCE = 1e-9    # s: a payload time this close to a step boundary falls on it


@dataclasses.dataclass(frozen=True)
class ModelConfig(Validated):
    """Physical parameters m, J, r, R of the WMR (paper: 4 kg, 2.5 kg m^2, 0.1 m, 0.4 m)."""

    mass: float = spec('robot mass m [kg]', 4.0, lo=0.0, lo_open=True, hi=1e4)
    inertia: float = spec('yaw moment of inertia J [kg m^2]', 2.5, lo=0.0, lo_open=True, hi=1e4)
    wheel_radius: float = spec('drive wheel radius r [m]', 0.1, lo=0.0, lo_open=True, hi=10.0)
    half_track: float = spec('half the distance between the wheels R [m]', 0.4,
                             lo=0.0, lo_open=True, hi=10.0)

    @functools.cached_property
    def input_gains(self):
        """``(b_v, b_omega) = (1/(m r), R/(J r))``: acceleration per unit of tau_l +/- tau_r
        (computed once per model: the plant asks for the nominal's every inner period)."""
        return (1.0 / (self.mass * self.wheel_radius),
                self.half_track / (self.inertia * self.wheel_radius))

    def wheel_speeds(self, v, omega):
        """``[w_l, w_r] = [(v + R omega) / r, (v - R omega) / r]``: the wheel speeds [rad/s]
        that roll the twist without slip (the inverse of ``v = r (w_l + w_r) / 2``,
        ``omega = r (w_l - w_r) / (2 R)``)."""
        r, R = self.wheel_radius, self.half_track
        return np.array([v + R * omega, v - R * omega]) / r


@dataclasses.dataclass(frozen=True)
class FrictionConfig(Validated):
    """Coulomb and viscous friction torque on each wheel, against its rotation."""

    coulomb: tuple = spec('Coulomb friction torque c of each wheel [left, right] [N m]; 0: none',
                          (0.0, 0.0), length=2, lo=0.0, hi=1e3)
    viscous: tuple = spec('viscous friction b of each wheel [left, right] [N m s/rad]; 0: none',
                          (0.0, 0.0), length=2, lo=0.0, hi=1e3)
    smoothing: float = spec("wheel speed phi_eps of the smooth sign tanh(phi'/phi_eps) of the "
                            'Coulomb torque [rad/s]', 0.1, lo=0.0, lo_open=True, hi=1e3)

    @property
    def enabled(self):
        """Whether any friction acts."""
        return any(self.coulomb) or any(self.viscous)


@dataclasses.dataclass(frozen=True)
class PayloadConfig(Validated):
    """A load put on (or taken off, negative) at ``time``: m -> m + mass, J -> J + inertia."""

    time: float = spec('time t_p of the payload step [s]', 0.0, lo=0.0, hi=1e6)
    mass: float = spec('mass dm added at t_p [kg] (negative: removed, m + dm > 0); 0 with '
                       'inertia 0: no step', 0.0, lo=-1e4, hi=1e4)
    inertia: float = spec('yaw inertia dJ added at t_p [kg m^2] (negative: removed, J + dJ > 0)',
                          0.0, lo=-1e4, hi=1e4)

    @property
    def enabled(self):
        """Whether the step changes anything."""
        return self.mass != 0.0 or self.inertia != 0.0


@dataclasses.dataclass(frozen=True)
class SlopeConfig(Validated):
    """A constant force on the robot's centre, e.g. the pull m g sin(alpha) of a slope."""

    force: float = spec('magnitude F of a constant force on the robot [N]; 0: none', 0.0,
                        lo=0.0, hi=1e5)
    direction: float = spec('world direction psi the force points to, from the odom x axis '
                            '[rad]', 0.0)


@dataclasses.dataclass(frozen=True)
class PlantConfig(Validated):
    """The simulated robot: the true parameters (may differ from the controllers' model) and
    the conditions of the module docstring."""

    engine: str = spec('model: this module\'s equations; mujoco: the MJCF robot of '
                       'plant.mujoco in MuJoCo (mujoco_plant.py; plant.model, step and the '
                       'conditions below but torque_lag do not apply)', 'model', choices=ENGINES)
    mujoco: MujocoConfig = dataclasses.field(default_factory=MujocoConfig)
    model: ModelConfig = dataclasses.field(default_factory=ModelConfig)
    step: float = spec('longest RK4 integration step [s]; 0: automatic, one step per call '
                       '(the inner period) unless friction makes the dynamics stiff enough to '
                       'need shorter ones', 0.0, lo=0.0, hi=0.1)
    torque_lag: float = spec('time constant T_a of the first-order lag of each wheel torque '
                             'behind its command [s]; 0: none', 0.0, lo=0.0, hi=10.0)
    friction: FrictionConfig = dataclasses.field(default_factory=FrictionConfig)
    slip: tuple = spec('longitudinal slip ratio s of each wheel [left, right]: ground speed = '
                       '(1 - s) rim speed; 0: none', (0.0, 0.0), length=2, lo=0.0, hi=1.0,
                       hi_open=True)
    payload: PayloadConfig = dataclasses.field(default_factory=PayloadConfig)
    slope: SlopeConfig = dataclasses.field(default_factory=SlopeConfig)

    def __post_init__(self):
        super().__post_init__()
        for name in ('mass', 'inertia'):
            base, added = getattr(self.model, name), getattr(self.payload, name)
            if base + added <= 0.0:
                raise ConfigError(f'payload.{name}={added!r}: out of range, allowed '
                                  f'(-{base:g}, 10000] (the {name} must stay positive)')
        if self.engine == 'mujoco':
            self._check_mujoco()
        rate = self.friction_rate()
        if self.step > 0.0 and rate * self.step > STABLE_RATE_STEP:
            raise ConfigError(
                f'friction.smoothing={self.friction.smoothing!r}: too small for step='
                f'{self.step!r}: the friction decays the velocity at up to {rate:.3g} 1/s, '
                f'rate x step must stay below {STABLE_RATE_STEP:g} for RK4 (raise '
                'friction.smoothing or lower step)')

    def _check_mujoco(self):
        """The MuJoCo engine needs an MJCF and models none of the conditions but the lag
        (:mod:`.mujoco_plant`)."""
        if not self.mujoco.model:
            raise ConfigError('mujoco.model=\'\': an MJCF file is required with engine: '
                              'mujoco')
        asked = [name for name, on in (
            ('friction', self.friction.enabled), ('slip', any(self.slip)),
            ('payload', self.payload.enabled), ('slope', self.slope.force > 0.0)) if on]
        if asked:
            raise ConfigError(f'{asked[0]}: not modelled by engine: mujoco (its contacts have '
                              'their own friction and slip; a payload goes in '
                              'mujoco.payload_mass): turn it off or use engine: model')

    @property
    def longest_step(self):
        """The RK4 step to use at most [s]: ``step``, or with ``step`` 0 the stable limit of
        the friction (inf without it)."""
        if self.step > 0.0:
            return self.step
        rate = self.friction_rate()
        return 0.9 * STABLE_RATE_STEP / rate if rate > 0.0 else math.inf

    @property
    def loaded_model(self):
        """The :class:`ModelConfig` after the payload step."""
        return dataclasses.replace(self.model, mass=self.model.mass + self.payload.mass,
                                   inertia=self.model.inertia + self.payload.inertia)

    def friction_rate(self):
        """Bound [1/s] on the fastest decay of the velocity by friction (at rest, where tanh
        is steepest): the trace ``sum_i k_i (1/m + R^2/J) / r^2`` of the friction Jacobian's
        magnitude, ``k_i = (c_i / phi_eps + b_i) / (1 - s_i)``, at the lighter of the bodies
        before and after the payload step."""
        f, m = self.friction, self.model
        stiffness = sum((c / f.smoothing + b) / (1.0 - s)
                        for c, b, s in zip(f.coulomb, f.viscous, self.slip))
        mass = min(m.mass, m.mass + self.payload.mass)
        inertia = min(m.inertia, m.inertia + self.payload.inertia)
        return stiffness * (1.0 / mass + m.half_track ** 2 / inertia) / m.wheel_radius ** 2


@functools.lru_cache(maxsize=8)
def _stage_grid(duration, step, lag):
    """``(count, dt, stage offsets, lag decay at them or None)`` of one call's RK4 steps of
    at most ``step`` (rounded to the nearest whole count)."""
    count = max(1, round(duration / step)) if math.isfinite(step) else 1
    dt = duration / count
    offsets = dt * np.arange(2 * count + 1) / 2.0
    decay = np.exp(-offsets / lag)[:, None] if lag > 0.0 else None
    return count, dt, offsets, decay


def wheel_sum_difference(torques):
    """``[tau_l, tau_r] -> (tau_l + tau_r, tau_l - tau_r)`` (the paper's tau_bar per channel).

    A tuple: the inner loop converts every period, where a 2-element array costs more than
    the arithmetic."""
    left, right = torques
    return (left + right, left - right)


def split_wheel_torques(channel_torques):
    """Inverse of :func:`wheel_sum_difference`: ``[tau_v, tau_omega] -> (tau_l, tau_r)``."""
    linear, angular = channel_torques
    return ((linear + angular) / 2.0, (linear - angular) / 2.0)


class Plant:
    """RK4 integration of the WMR under held wheel torques, a time-varying disturbance and the
    conditions of its config.

    ``disturbance`` is any object with ``acceleration(t) -> (len(t), 2)`` (vectorised): the
    acceleration of the robot without payload. ``state`` is always the true state; what the
    odometry sees is :meth:`odometry` (then :mod:`.odometry` adds noise and latency).
    ``command`` holds the wheel torques commanded over the last step, ``motor_torques`` the
    torques the motors apply at ``time`` (the command itself without lag), ``loaded`` whether
    the payload is on.
    """

    def __init__(self, config: PlantConfig, disturbance):
        self.config = config
        self.disturbance = disturbance
        model = config.model
        r, R = model.wheel_radius, model.half_track
        self._bodies = (model, config.loaded_model)
        self._coupled = config.friction.enabled or config.slope.force > 0.0
        self._step = config.longest_step
        # Wheel angular speed per contact-point speed, and the encoders' S (None: identity).
        self._wheel_rate = tuple(1.0 / ((1.0 - s) * r) for s in config.slip)
        a_l, a_r = (1.0 / (1.0 - s) for s in config.slip)
        self._encoder = np.array([[(a_l + a_r) / 2.0, R * (a_l - a_r) / 2.0],
                                  [(a_l - a_r) / (2.0 * R), (a_l + a_r) / 2.0]]) \
            if any(config.slip) else None
        self.reset(np.zeros(5))

    @property
    def model(self):
        """The true :class:`ModelConfig` (without payload), as the MuJoCo plant has it."""
        return self.config.model

    def reset(self, state, time=0.0):
        """Set ``[x, y, theta, v, omega]`` at ``time``; motor torques and command zero."""
        self.state = np.array(state, dtype=float).reshape(5)
        self.time = float(time)
        self._block = None
        self.motor_torques = np.zeros(2)
        self.command = np.zeros(2)
        payload = self.config.payload
        self._load(payload.enabled and payload.time <= self.time + TIME_TOLERANCE)
        self._end_disturbance = self._scaled(
            self.disturbance.acceleration(np.array([self.time])))[0]
        self._end_extra = self._extra(*self.state[2:].tolist()) if self._extra else (0.0, 0.0)

    def _load(self, loaded):
        self.loaded = loaded
        body = self._bodies[int(loaded)]
        self._gains = body.input_gains
        self._mass = body.mass
        model = self._bodies[0]
        self._dist_scale = np.array([model.mass / body.mass, model.inertia / body.inertia]) \
            if loaded else None
        self._extra = self._make_extra() if self._coupled else None

    def _scaled(self, dist):
        return dist if self._dist_scale is None else dist * self._dist_scale

    def step(self, torques, duration):
        """Advance by ``duration`` with ``torques = [tau_l, tau_r]`` commanded; return the state.

        ``duration`` is split into whole RK4 steps of at most ``config.step`` (each side of a
        payload step that falls inside it separately).
        """
        command = np.array(torques, dtype=float)
        self.command = command
        payload = self.config.payload
        end = self.time + duration
        if payload.enabled and not self.loaded and payload.time < end - TIME_TOLERANCE:
            if payload.time > self.time + TIME_TOLERANCE:
                self._advance(command, payload.time - self.time)
            self._load(True)
            self._advance(command, end - self.time)
        else:
            self._advance(command, duration)
        return self.state.copy()

    def _advance(self, command, duration):
        count, dt, offsets, decay = _stage_grid(duration, self._step, self.config.torque_lag)
        b_v, b_w = self._gains
        # The time-only part of the velocity dynamics at the RK4 stage times t, t + dt/2,
        # t + dt of every step.
        dist = self._scaled(self._stage_disturbance(duration, offsets))
        if decay is None:
            tau_l, tau_r = command.tolist()
            self.motor_torques = command
            drive_v, drive_w = b_v * (tau_l + tau_r), b_w * (tau_l - tau_r)
            stages = dist.tolist()
            dv = [d_v + drive_v for d_v, _ in stages]
            dw = [d_w + drive_w for _, d_w in stages]
        else:
            motor = command + (self.motor_torques - command) * decay
            self.motor_torques = motor[-1]
            dv = (dist[:, 0] + b_v * (motor[:, 0] + motor[:, 1])).tolist()
            dw = (dist[:, 1] + b_w * (motor[:, 0] - motor[:, 1])).tolist()
        extra = self._extra
        x, y, th, v, w = self.state.tolist()
        half = dt / 2.0
        for i in range(count):
            a0, a1, a2 = 2 * i, 2 * i + 1, 2 * i + 2
            # Stage accelerations: the time-only part, plus friction and slope at the stage.
            av1, aw1 = dv[a0], dw[a0]
            if extra:
                e_v, e_w = extra(th, v, w)
                av1, aw1 = av1 + e_v, aw1 + e_w
            v2, w2 = v + half * av1, w + half * aw1
            th2 = th + half * w
            av2, aw2 = dv[a1], dw[a1]
            if extra:
                e_v, e_w = extra(th2, v2, w2)
                av2, aw2 = av2 + e_v, aw2 + e_w
            v3, w3 = v + half * av2, w + half * aw2
            th3 = th + half * w2
            av3, aw3 = dv[a1], dw[a1]
            if extra:
                e_v, e_w = extra(th3, v3, w3)
                av3, aw3 = av3 + e_v, aw3 + e_w
            v4, w4 = v + dt * av3, w + dt * aw3
            th4 = th + dt * w3
            av4, aw4 = dv[a2], dw[a2]
            if extra:
                e_v, e_w = extra(th4, v4, w4)
                av4, aw4 = av4 + e_v, aw4 + e_w
            x += dt / 6.0 * (v * math.cos(th) + 2 * v2 * math.cos(th2)
                             + 2 * v3 * math.cos(th3) + v4 * math.cos(th4))
            y += dt / 6.0 * (v * math.sin(th) + 2 * v2 * math.sin(th2)
                             + 2 * v3 * math.sin(th3) + v4 * math.sin(th4))
            th += dt / 6.0 * (w + 2 * w2 + 2 * w3 + w4)
            # 2 (k2 + k3): without friction and slope k2 = k3, and this is 4 k2 to the bit.
            v += dt / 6.0 * (av1 + 2 * (av2 + av3) + av4)
            w += dt / 6.0 * (aw1 + 2 * (aw2 + aw3) + aw4)
        self.state = np.array([x, y, th, v, w])
        self._end_disturbance = dist[-1]
        if extra:
            self._end_extra = extra(th, v, w)
        self.time += duration

    def _stage_disturbance(self, duration, offsets):
        """The disturbance at ``self.time + offsets``. Calls come on a regular grid (the inner
        period), so it is evaluated for :data:`DISTURBANCE_BLOCK` calls ahead in one vectorised
        call (numpy's per-call cost dominates for a few values) and handed out a row a call;
        off the grid, or after the block, a new block starts at the current time."""
        block = self._block
        if block is not None:
            start, step, key, rows, index = block
            if key == (duration, len(offsets)) and index < len(rows) \
                    and abs(start + index * step - self.time) <= TIME_TOLERANCE:
                self._block = (start, step, key, rows, index + 1)
                return rows[index]
        ahead = self.time + duration * np.arange(DISTURBANCE_BLOCK)[:, None] + offsets
        rows = self.disturbance.acceleration(ahead.ravel()).reshape(ahead.shape + (2,))
        self._block = (self.time, duration, (duration, len(offsets)), rows, 1)
        return rows[0]

    def _make_extra(self):
        """The friction and slope accelerations ``(a_v, a_omega)`` at a state, as a function
        closed over the constants of the current body (it runs four times per RK4 step)."""
        friction, slope = self.config.friction, self.config.slope
        gain_v, gain_w = self._gains
        half_track = self.config.model.half_track
        rate_l, rate_r = self._wheel_rate
        (c_l, c_r), (b_l, b_r) = friction.coulomb, friction.viscous
        eps = friction.smoothing
        pull, direction = slope.force / self._mass, slope.direction
        tanh, cos = math.tanh, math.cos

        def extra(theta, v, omega):
            speed_l = (v + half_track * omega) * rate_l
            speed_r = (v - half_track * omega) * rate_r
            tau_l = -(c_l * tanh(speed_l / eps) + b_l * speed_l)
            tau_r = -(c_r * tanh(speed_r / eps) + b_r * speed_r)
            return (gain_v * (tau_l + tau_r) + pull * cos(direction - theta),
                    gain_w * (tau_l - tau_r))
        return extra

    def odometry(self):
        """``[x, y, theta, v_e, omega_e]``: the true pose and the twist the wheel encoders give
        (``S [v, omega]``, module docstring; the true twist without slip)."""
        measured = self.state.copy()
        if self._encoder is not None:
            measured[3:] = self._encoder @ self.state[3:]
        return measured

    def lumped_disturbance(self, nominal: ModelConfig):
        """``[d_v, d_omega]`` the ESO estimates, relative to the ``nominal`` model.

        For the torques tau commanded over the last :meth:`step` (zero after :meth:`reset`):
        the acceleration of the twist the encoders measure at ``time`` (left limit, noise
        free) minus what the nominal model predicts from tau::

            d = S a - b_nom tau_bar,   a = b tau_bar_m + k d_ext + a_friction + a_slope

        (a the true body acceleration under the motor torques tau_m, b the true input gains,
        k the payload's scaling of the disturbance acceleration d_ext). An ideal observer of
        the encoder twist converges to it; it is the disturbance acceleration alone without
        any condition or model mismatch. Evaluated as
        ``k d_ext + (b - b_nom) tau_bar + b (tau_bar_m - tau_bar) + a_f + a_s + (S - I) a``,
        whose added terms are exactly zero when their conditions are off.
        """
        # Floats, channel by channel: this runs every inner period.
        (c_l, c_r), (m_l, m_r) = self.command.tolist(), self.motor_torques.tolist()
        commanded, motor = (c_l + c_r, c_l - c_r), (m_l + m_r, m_l - m_r)
        (d_v, d_w), (b_v, b_w), (n_v, n_w) = (self._end_disturbance.tolist(), self._gains,
                                              nominal.input_gains)
        (c_v, c_w), (m_v, m_w), (e_v, e_w) = commanded, motor, self._end_extra
        lumped = np.array([d_v + (b_v - n_v) * c_v + b_v * (m_v - c_v) + e_v,
                           d_w + (b_w - n_w) * c_w + b_w * (m_w - c_w) + e_w])
        if self._encoder is not None:
            gains = np.array(self._gains)
            motor = np.array(motor)
            body = gains * motor + self._end_disturbance + np.array(self._end_extra)
            lumped = lumped + (self._encoder - np.eye(2)) @ body
        return lumped
