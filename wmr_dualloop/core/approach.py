r"""The approach phase: from an error the LMPC cannot take, the robot brought onto the reference.

The LMPC's model is the error system linearised about the reference (:mod:`.lmpc`, eq. 9):
valid for small errors, and the velocity bounds leave the robot little margin to catch up
(0.8 m/s against the rose's 0.21-0.63). From a start a few metres off, or facing away, the
linear model plans the wrong way and the robot reverses back and forth without reaching the
path. The motion controller (:mod:`.motion_controller`) therefore drives such an error with
a nonlinear law, an intercept and pursuit, and hands the robot to its predictive controller
once the error is small.

**Switching**, a hysteresis on the error q~ = q_r - q (``|e_p| = ||(e_x, e_y)||``): the phase
engages when ``|e_p| > engage_distance`` or ``|e_theta| > engage_heading``, and ends when
``|e_p| < release_distance`` and ``|e_theta| < release_heading`` both hold; in between it
keeps its state. It is a function of the error alone, so it engages wherever a large error
comes from: a start far off, a restart with the reference anchored elsewhere, an outage the
robot drifted through.

**Intercept.** With the robot at p = (x, y) heading theta at trajectory time t, and the
reference r sampled at ``tau_i = t + i h`` over ``horizon`` seconds, the intercept is the
first sample the robot can reach by its time, turning toward it at ``omega_max`` and then
driving at ``v_a = speed v_max``::

    d_i = || r(tau_i) - p ||,   a_i = wrap(atan2(r(tau_i) - p) - theta)
    i*  = min { i : |a_i| / omega_max + d_i / v_a <= tau_i - t }     (the last sample if none)

The point pursued is the reference at ``tau = max(tau_{i*}, t + lookahead)``: the intercept,
or once the robot is on the reference a point ``lookahead`` seconds on, as pure pursuit
chases. **Law**: the robot steers toward a point g on the reference's tangent at r(tau),
``tangent`` metres beyond it less a share ``behind`` of the distance (at most
``behind_max``), so that it comes in along the reference's direction instead of across it,
and drives at the speed that reaches r(tau) at tau once turned (forward only: a point behind
the robot turns it on the spot first)::

    d       = || r(tau) - p ||,   u = [cos theta_r(tau), sin theta_r(tau)]
    g       = r(tau) + (tangent - min(behind d, behind_max)) u
    alpha   = wrap(atan2(g - p) - theta)
    v_c     = min(v_max, d / max(tau - t - |alpha| / omega_max, h)) max(cos alpha, 0)
    omega_c = sat(turn_gain alpha, omega_max)

A robot behind the reference's schedule runs, one ahead of it slows and waits where the
reference will pass. The motion controller brings the command there within the increment
bounds and keeps it within the velocity bounds, as every command it sends.
"""

import dataclasses
import math

import numpy as np

from .errors import ConfigError
from .trajectories import wrap_angle
from .validation import Validated, spec


@dataclasses.dataclass(frozen=True)
class ApproachConfig(Validated):
    """When the approach phase engages and ends, and its law (module docstring)."""

    enabled: bool = spec('drive a large error with the approach law (intercept and pursuit) '
                         'instead of the predictive controller (lmpc-triggered, lmpc, mpc)',
                         True, kind=bool, live=True)
    engage_distance: float = spec('position error |e_p| above which the approach engages [m]',
                                  1.0, lo=0.0, lo_open=True, hi=1e3, live=True)
    engage_heading: float = spec('heading error |e_theta| above which the approach engages '
                                 '[rad]', 1.5, lo=0.0, lo_open=True, hi=math.pi, live=True)
    release_distance: float = spec('position error below which, with the heading error below '
                                   'release_heading, the approach ends [m]', 0.15, lo=0.0,
                                   lo_open=True, hi=1e3, live=True)
    release_heading: float = spec('heading error below which, with the position error below '
                                  'release_distance, the approach ends [rad]', 0.3, lo=0.0,
                                  lo_open=True, hi=math.pi, live=True)
    speed: float = spec('share of lmpc.v_max the intercept search reckons the robot drives at',
                        1.0, lo=0.0, lo_open=True, hi=1.0, live=True)
    turn_gain: float = spec('gain of the turn rate on the bearing error [1/s]', 3.0, lo=0.0,
                            lo_open=True, hi=100.0, live=True)
    lookahead: float = spec('least time ahead on the reference of the point pursued [s]', 1.2,
                            lo=0.0, lo_open=True, hi=60.0, live=True)
    tangent: float = spec('distance beyond the point pursued, along the reference\'s heading, '
                          'of the point steered to [m]', 0.3, lo=0.0, hi=100.0, live=True)
    behind: float = spec('share of the distance to the point pursued that the point steered '
                         'to is set back along the reference\'s heading', 0.3, lo=0.0, hi=10.0,
                         live=True)
    behind_max: float = spec('largest set-back of the point steered to [m]', 1.4, lo=0.0,
                             hi=100.0, live=True)
    horizon: float = spec('how far along the reference the intercept is searched [s]', 30.0,
                          lo=0.0, lo_open=True, hi=3600.0, live=True)

    def __post_init__(self):
        super().__post_init__()
        for name in ('distance', 'heading'):
            release, engage = getattr(self, f'release_{name}'), getattr(self, f'engage_{name}')
            if release >= engage:
                raise ConfigError(f'release_{name}={release!r}: out of range, allowed '
                                  f'(0, engage_{name}={engage!r})')


class Approach:
    """The phase's state (engaged or not) and its law, at the outer ``period`` h."""

    def __init__(self, config: ApproachConfig, period):
        self.period = period
        self.reconfigure(config)
        self.reset()

    def reconfigure(self, config: ApproachConfig):
        """New thresholds and gains; the phase's state is kept."""
        self.config = config

    def reset(self):
        """Not engaged: the next step decides on its error alone."""
        self.engaged = False

    def update(self, error):
        """Whether the phase is engaged after this step's ``error`` q~ (3,) (the hysteresis
        of the module docstring)."""
        cfg = self.config
        distance, heading = math.hypot(error[0], error[1]), abs(float(error[2]))
        if not cfg.enabled:
            self.engaged = False
        elif self.engaged:
            self.engaged = not (distance < cfg.release_distance
                                and heading < cfg.release_heading)
        else:
            self.engaged = distance > cfg.engage_distance or heading > cfg.engage_heading
        return self.engaged

    def target_time(self, t, pose, trajectory, bounds):
        """The trajectory time tau of the point pursued from ``pose`` ``[x, y, theta]`` at
        ``t``; ``bounds`` the velocity bounds ``[v_max, omega_max]``."""
        cfg = self.config
        v_max, omega_max = float(bounds[0]), float(bounds[1])
        ahead = self.period * np.arange(int(math.ceil(cfg.horizon / self.period)) + 1)
        ref = trajectory.sample(t + ahead)
        dx, dy = ref.x - pose[0], ref.y - pose[1]
        turn = np.abs(wrap_angle(np.arctan2(dy, dx) - pose[2]))
        needed = turn / omega_max + np.hypot(dx, dy) / (cfg.speed * v_max)
        reachable = np.nonzero(needed <= ahead)[0]
        first = reachable[0] if reachable.size else len(ahead) - 1
        return t + max(float(ahead[first]), cfg.lookahead)

    def step(self, t, pose, trajectory, bounds):
        """The command ``[v_c, omega_c]`` (2,) the law asks for from ``pose`` ``[x, y,
        theta]`` at trajectory time ``t``, ``bounds`` the velocity bounds ``[v_max,
        omega_max]``."""
        cfg = self.config
        tau = self.target_time(t, pose, trajectory, bounds)
        target = trajectory.sample(tau)
        x, y, theta = (float(p) for p in pose)
        distance = math.hypot(target.x - x, target.y - y)
        offset = cfg.tangent - min(cfg.behind * distance, cfg.behind_max)
        alpha = wrap_angle(math.atan2(target.y + offset * math.sin(target.theta) - y,
                                      target.x + offset * math.cos(target.theta) - x) - theta)
        omega_max = float(bounds[1])
        left = max(tau - t - abs(alpha) / omega_max, self.period)
        speed = min(float(bounds[0]), distance / left)
        return np.array([speed * max(math.cos(alpha), 0.0),
                         min(max(cfg.turn_gain * alpha, -omega_max), omega_max)])
