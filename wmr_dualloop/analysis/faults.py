"""The figures of a recorded run of the fault study, read from its MCAP file, ROS-free.

``wmr-fault-study`` (:mod:`wmr_dualloop.tools.faults`, whose docstring defines the figures)
runs the cases; this module measures what they recorded.
"""

import math

import numpy as np

from ..core.grid import seconds_to_ns
from ..core.simulation import scenario_start
from ..core.trajectories import anchored, make_trajectory
from ..nodes import stamp_ns

RECOVERED = 0.01      # m: the error below which the robot counts as tracking again
AT_REST = 0.05        # m/s and rad/s
ONSET = 12.0          # s of simulated time at which the timed faults begin
ANSWERS = ('wheel_torques', 'velocity_estimate', 'disturbance_estimate', 'smoothed_command',
           'disturbance')
PUBLISHED_BY = {'lmpc': ('reference',),
                'force_controller': ('wheel_torques', 'velocity_estimate',
                                     'disturbance_estimate', 'smoothed_command')}


def read_run(path):
    """The recorded series the measurements need, by relative topic: the true state (the
    plant's ``ground_truth``, else ``odom``) with its stamps and receive times."""
    from ..recording.reader import iter_messages, open_recording
    recording = open_recording(path)
    state_topic = 'ground_truth' if recording.counts.get(
        recording.absolute('ground_truth')) else 'odom'
    stamps = {topic: set() for topic in ('odom', 'reference', *ANSWERS)}
    state, received, torques, status = {}, {}, [], []
    topics = list(stamps) + ['lmpc_status', state_topic]
    for topic, log_time, msg in iter_messages(recording, topics):
        if topic == 'lmpc_status':
            status.append(list(msg.data))
            continue
        ns = stamp_ns(msg.header.stamp)
        if topic in stamps:
            stamps[topic].add(ns)
        if topic == state_topic:
            pose, twist = msg.pose.pose, msg.twist.twist
            state[ns] = (pose.position.x, pose.position.y, twist.linear.x, twist.angular.z)
            received[ns] = log_time
        elif topic == 'wheel_torques':
            torques.append(msg.effort)
    times = np.array(sorted(state), dtype=np.int64)
    return {'stamps': stamps, 'time': times / 1e9,
            'state': np.array([state[s] for s in times.tolist()], dtype=float).reshape(-1, 4),
            'received': np.array([received[s] for s in times.tolist()], dtype=np.int64),
            'torques': np.array(torques, dtype=float).reshape(-1, 2),
            'status': status}


def _first_staying(t, ok, start, end=math.inf):
    """The first time >= ``start`` from which ``ok`` holds until before ``end`` (nan if
    never)."""
    inside = (t >= start) & (t < end)
    bad = np.nonzero(inside & ~ok)[0]
    candidates = np.nonzero(inside)[0]
    if candidates.size == 0:
        return math.nan
    if bad.size == 0:
        return float(t[candidates[0]])
    following = bad[-1] + 1
    return float(t[following]) if following < t.size and t[following] < end else math.nan


def measure(series, config, duration, silenced=None, back=None, end=math.inf):
    """The figures of one recorded run (see the module docstring). ``silenced``: the stamp
    [s] of the last message before the fault, ``back``: when messages came again, ``end``:
    when the fault ended (the robot may move again after it)."""
    t, state = series['time'], series['state']
    trajectory = make_trajectory(config.trajectory)
    if config.trajectory.anchor == 'start_pose':
        # Where the LMPC put it: at the robot's start pose, as the headless run does.
        trajectory = anchored(trajectory, scenario_start(config.scenario, trajectory)[:3])
    ref = trajectory.sample(t)
    error = np.hypot(ref.x - state[:, 0], ref.y - state[:, 1])
    after = t >= 10.0
    onset = t >= (ONSET if silenced is None else silenced)
    figures = {'rms_position_error_m': float(np.sqrt(np.mean(error[after] ** 2))),
               'peak_error_m': float(error[after].max()),
               'peak_speed': [float(np.abs(state[onset, 2]).max()),
                              float(np.abs(state[onset, 3]).max())],
               'max_abs_torque_nm': float(np.abs(series['torques']).max())
               if series['torques'].size else math.nan,
               'torque_limit_nm': config.force.torque_limit}
    if silenced is not None:
        resting = (np.abs(state[:, 2]) < AT_REST) & (np.abs(state[:, 3]) < AT_REST)
        rest = _first_staying(t, resting, silenced, min(end, back or math.inf))
        figures['rest_after_s'] = rest - silenced if math.isfinite(rest) else math.nan
        until = rest if math.isfinite(rest) else min(end, back or t[-1])
        moving = (t >= silenced) & (t <= until)
        steps = np.hypot(np.diff(state[moving, 0]), np.diff(state[moving, 1]))
        figures['moved_m'] = float(steps.sum())
    if back is not None:
        tracking = _first_staying(t, error < RECOVERED, back)
        figures['tracking_after_s'] = tracking - back if math.isfinite(tracking) else math.nan
    period = config.timing.inner_period
    expected = {seconds_to_ns(k * period) for k in range(int(round(duration / period)) + 1)}
    stamps = series['stamps']
    figures['missing'] = {k: v for k, v in {'odom': len(expected - stamps['odom'])}.items()
                          if v}
    return figures


def gap_rows(series, node):
    """Rows of ``node``'s topics absent while it was out, and any other topic's lost rows."""
    stamps = series['stamps']
    missing, gap = {}, set()
    for topic in ('reference', *ANSWERS):
        gone = stamps['odom'] - stamps[topic]
        if node is not None and topic in PUBLISHED_BY.get(node, ()) and len(stamps[topic]) > 1:
            before, after = longest_gap(stamps[topic])
            quiet = {s for s in gone if before < s < after}
            gap |= quiet
            gone -= quiet
        if gone:
            missing[topic] = len(gone)
    return missing, len(gap)


def down_window(series, node):
    """``(last stamp before, first stamp after)`` [s] the longest gap in what ``node``
    publishes every step (the process down), from the recording; the first is the last
    message before the fault, the second nan when nothing came after."""
    if node == 'lmpc':
        stamps = [row[0] for row in series['status']]
        scale = 1.0
    else:
        stamps = series['stamps']['wheel_torques']
        scale = 1e-9
    before, after = longest_gap(stamps)
    last = max(stamps)
    if series['time'][-1] - last * scale > (after - before) * scale:
        return float(last * scale), math.nan      # it stopped and did not come back
    return float(before * scale), float(after * scale)


def longest_gap(stamps):
    """``(last stamp before, first stamp after)`` the longest gap between ``stamps``."""
    ordered = np.array(sorted(stamps))
    i = int(np.argmax(np.diff(ordered)))
    return ordered[i], ordered[i + 1]


def simulated_at(series, wall_ns):
    """The simulated time [s] of the first state received at or after ``wall_ns``."""
    i = int(np.searchsorted(series['received'], wall_ns))
    return float(series['time'][min(i, series['time'].size - 1)])
