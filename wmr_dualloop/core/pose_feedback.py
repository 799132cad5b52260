r"""On-board pose feedback around the outer loop's plan (``force.pose_feedback``; the ancillary
controller of tube MPC).

The robot's pose reaches the LMPC every h = 0.2 s; in between, what the velocity loop's errors
integrate into the pose goes uncorrected, and with the solution condition the stored plan's
drift adds to it. The plan therefore carries, with each row j of commands, the pose the robot
should have when the row becomes valid (``stamp + j h``), predicted on the workstation from the
pose it planned from (:func:`predict_poses`). With ``pose_feedback.enabled`` the inner loop
propagates that nominal pose between rows under the planned command it is tracking
(:class:`NominalPose`, re-anchored at every row) and corrects the deviation of the measured
pose from it at its own rate with Kanayama's law about the nominal (:mod:`.kanayama`)::

    [x_e, y_e]^T = R(theta)^T [x_n - x, y_n - y]^T,   theta_e = wrap(theta_n - theta)
    v_c     = v_n cos(theta_e) + K_x x_e
    omega_c = omega_n + v_n (K_y y_e + K_theta sin(theta_e))

(x_n, y_n, theta_n) the nominal pose, (v_n, omega_n) the ramped planned command; the result is
clamped to the inner loop's velocity limits like any command. The QP, its constraints and its
few solves stay on the workstation; what the link carries grows by a pose per row. The
solution condition then compares the measured error with a prediction the robot is held to.

Prediction: the unicycle ``x' = v cos(theta)``, ``y' = v sin(theta)``, ``theta' = omega``
under the command the inner loop will track, each row reached from the row before along the
smoothstep ramp over ``T_r = timing.command_ramp`` (:mod:`.ramp`), integrated with
:data:`PREDICTION_SUBSTEPS` midpoint sub-steps per period (their error, ~1e-7 m over a row of
the paper's rose, is reset at every row).

A plan without poses (a plain ``desired_velocity``, an outer loop that sends none, Kanayama's
law), a stop, or no measured pose leaves the command as planned.
"""

import dataclasses
import functools
import math

import numpy as np

from .kanayama import KanayamaGains, KanayamaLaw
from .ramp import smoothstep
from .reference_state import wrap_angle
from .validation import spec

PREDICTION_SUBSTEPS = 20


@dataclasses.dataclass(frozen=True)
class PoseFeedbackConfig(KanayamaGains):
    """Whether the inner loop corrects the deviation from the plan's poses, and its gains."""

    enabled: bool = spec('correct the deviation of the measured pose from the plan\'s poses '
                         'at the inner rate (Kanayama\'s law about the nominal; needs the pose '
                         'of odom)', False, kind=bool)


def predict_poses(pose, commands, previous, period, ramp):
    """``(m, 3)`` poses ``[x, y, theta]`` at the start of each of the ``m`` rows of
    ``commands``, starting from ``pose`` with ``previous`` the command held before row 0
    (module docstring)."""
    commands = np.atleast_2d(np.asarray(commands, dtype=float))
    starts = np.vstack([np.asarray(previous, dtype=float), commands[:-1]])
    dt = period / PREDICTION_SUBSTEPS
    shape = np.array(_ramp_shape(period, ramp))
    velocity = starts[:, None, :] + (commands - starts)[:, None, :] * shape[None, :, None]
    v, omega = velocity[..., 0].ravel(), velocity[..., 1].ravel()
    turned = np.concatenate([[0.0], np.cumsum(omega * dt)])
    heading = pose[2] + turned[:-1] + omega * dt / 2.0
    x = pose[0] + np.concatenate([[0.0], np.cumsum(v * np.cos(heading) * dt)])
    y = pose[1] + np.concatenate([[0.0], np.cumsum(v * np.sin(heading) * dt)])
    rows = PREDICTION_SUBSTEPS * np.arange(len(commands))
    return np.column_stack([x[rows], y[rows], pose[2] + turned[rows]])


@functools.lru_cache(maxsize=8)
def _ramp_shape(period, ramp):
    """The ramp's value at the middle of each sub-step of a period (the same for every plan of
    a configuration: it runs at every solve)."""
    dt = period / PREDICTION_SUBSTEPS
    middles = (np.arange(PREDICTION_SUBSTEPS) + 0.5) * dt
    return tuple(smoothstep(u / ramp)[0] if ramp > 0.0 else 1.0 for u in middles)


class NominalPose:
    """The plan's pose between its rows, and the command that corrects toward it."""

    def __init__(self, config: PoseFeedbackConfig):
        self.reconfigure(config)
        self.reset()

    def reconfigure(self, config: PoseFeedbackConfig):
        """New gains; the nominal is kept."""
        self.config = config
        self._law = KanayamaLaw(config)

    def reset(self):
        """No nominal until a row with a pose anchors one."""
        self.time = None
        self.pose = None

    def anchor(self, t, pose):
        """The nominal is ``pose`` ``[x, y, theta]`` at ``t``."""
        self.time, self.pose = float(t), [float(p) for p in pose]

    def advance(self, t, command):
        """Move the nominal on to ``t`` under ``command`` ``[v, omega]`` (its value at the
        middle of the interval: a midpoint step)."""
        if self.pose is None:
            return
        dt = float(t) - self.time
        x, y, theta = self.pose
        v, omega = float(command[0]), float(command[1])
        middle = theta + omega * dt / 2.0
        self.pose = [x + v * math.cos(middle) * dt, y + v * math.sin(middle) * dt,
                     theta + omega * dt]
        self.time = float(t)

    def correct(self, command, measured_pose):
        """Kanayama's command ``[v, omega]`` about the nominal moving at ``command``, for the
        ``measured_pose``; ``command`` itself while there is no nominal."""
        if self.pose is None:
            return [float(command[0]), float(command[1])]
        x, y, theta = self.pose
        error = (x - float(measured_pose[0]), y - float(measured_pose[1]),
                 wrap_angle(theta - float(measured_pose[2])))
        return list(self._law.command(error, (x, y, theta, command[0], command[1])))
