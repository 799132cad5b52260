"""Nothing is lost unsaid: a lockstep run waits for its observers, a realtime one accounts for
what they missed; the metrics survive a missed sample."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import CONFIG, unique_domain_id
from recording_support import trace_messages
from test_launch import Launcher
from wmr_dualloop.analysis.trace import TraceBuilder, TraceError
from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.metrics import compute_metrics
from wmr_dualloop.core.simulation import run_experiment
from wmr_dualloop.recording.reader import open_recording, recorded_samples
from wmr_dualloop.recording.samples import SampleLog, format_samples, summarize

INNER = ('/odom', '/ground_truth', '/reference', '/wheel_torques', '/smoothed_command',
         '/velocity_estimate', '/disturbance_estimate', '/disturbance')
ECHO = """
import rclpy
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory
rclpy.init()
node = Node('echo')
node.create_subscription(MultiDOFJointTrajectory, 'desired_plan',
                         lambda msg: print(msg, flush=True), 10)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""


def ms(k):
    return int(k * 10_000_000)      # sample k of a 10 ms stream, in ns


# -- the account of the samples ------------------------------------------------------------

def test_a_gap_counts_the_samples_missed_against_the_streams_period():
    stamps = [ms(k) for k in range(100) if k not in (10, 11, 12, 50)] + [ms(20)]  # a repeat
    account = summarize(stamps)
    assert account['samples'] == 96 and account['period'] == pytest.approx(0.01)
    assert account['missed'] == 4
    assert account['gaps'] == [[pytest.approx(0.09), pytest.approx(0.13), 3],
                               [pytest.approx(0.49), pytest.approx(0.51), 1]]
    assert (account['first'], account['last']) == (0.0, pytest.approx(0.99))


def test_samples_missed_before_the_first_and_after_the_last_count_against_the_run():
    stamps = [ms(k) for k in range(458, 2001)]          # a recording that began 4.58 s late
    assert summarize(stamps)['missed'] == 0             # nothing to see in the stamps alone
    late = summarize(stamps, start_ns=0, end_ns=ms(2010))
    assert late['missed'] == 458 + 10
    assert late['gaps'][0] == [0.0, pytest.approx(4.58), 458]


def test_the_expected_topics_alone_are_held_to_the_runs_start_and_end():
    log = SampleLog()
    for k in range(5, 50):
        log.add('/odom', ms(k))
        log.add('/predicted_path', ms(k))
    summary = log.summary(0, ms(49), expected=['/odom'])
    assert summary['/odom']['missed'] == 5 and summary['/predicted_path']['missed'] == 0
    table = format_samples(summary)
    assert '/odom' in table and '0.000-0.050 (5)' in table


@pytest.mark.ros
def test_the_recorder_acknowledges_once_ready_and_writes_what_it_missed(tmp_path):
    """recorder_node as an observer: no receipt before it has matched the odometry's
    publisher, then the newest stamp it took; its file accounts for 7 samples never sent."""
    from rclpy.node import Node
    from recording_support import ros_context, sample_message, spin_until
    from test_recording_node import recorder_node
    from wmr_dualloop.nodes import listen, advertise
    path, receipts = tmp_path / 'run.mcap', []
    with ros_context(unique_domain_id()) as (context, executor):
        plant = Node('plant', context=context)
        listen(plant, 'received', receipts.append)
        recorder = recorder_node(context, path, topics=['odom'])
        executor.add_node(plant)
        executor.add_node(recorder)
        spin_until(executor, lambda: False, 0.5)
        assert receipts == []                       # nothing published odom yet
        odom = advertise(plant, 'odom')
        assert spin_until(executor, lambda: receipts, 15.0)
        assert receipts[-1].frame_id == '/recorder' and receipts[-1].stamp.sec == 0
        sent = [k for k in range(60) if not 20 <= k < 27]
        for k in sent:
            odom.publish(sample_message('odom', k))
            executor.spin_once(timeout_sec=0.0)
        newest = sample_message('odom', sent[-1]).header.stamp
        assert spin_until(executor, lambda: receipts[-1].stamp == newest, 15.0)
        executor.remove_node(recorder)
        recorder.destroy_node()
    recording = open_recording(str(path))
    account = recording.samples['/odom']
    assert account['samples'] == len(sent) and account['missed'] == 7
    assert [g[2] for g in account['gaps']] == [7]


# -- the metrics survive a missed sample ----------------------------------------------------

@pytest.fixture(scope='module')
def messages():
    return trace_messages(run_experiment(load_experiment_config(CONFIG), 3.0))


def stamp_of(msg):
    return msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec


def trace_without(messages, lost):
    """The trace of ``messages`` less those of ``lost`` {topic: stamps in samples}."""
    builder = TraceBuilder()
    for topic, msg in messages:
        if topic in lost and hasattr(msg, 'header') and stamp_of(msg) in {
                ms(k) for k in lost[topic]}:
            continue
        builder.add(topic, msg)
    return builder


def test_a_missed_sample_is_interpolated_and_a_late_start_dropped(messages):
    full = trace_without(messages, {}).trace()
    builder = trace_without(messages, {'reference': [0], 'disturbance': [154, 155],
                                       'wheel_torques': [200]})
    trace = builder.trace()
    assert builder.interpolated == {'disturbance': 2, 'wheel_torques': 1}
    assert builder.dropped == 1 and trace.time[0] == pytest.approx(0.01)
    assert trace.time.size == full.time.size - 1
    # Row i of the trace is row i + 1 of the full one (the first was dropped).
    before, after = full.disturbance[153], full.disturbance[156]
    assert trace.disturbance[153] == pytest.approx(before + (after - before) / 3)
    assert trace.disturbance[154] == pytest.approx(before + 2 * (after - before) / 3)
    between = full.torques[199:202]
    assert trace.torques[199] == pytest.approx(0.5 * (between[0] + between[2]))
    got, want = compute_metrics(trace), compute_metrics(full)
    assert got['tracking_cost'] == pytest.approx(want['tracking_cost'], rel=0.02)
    assert got['final_position_error_m'] == want['final_position_error_m']


def test_a_long_gap_is_no_missed_sample_but_an_outage(messages):
    builder = trace_without(messages, {'reference': range(100, 110)})
    with pytest.raises(TraceError, match='reference: no message for the odometry stamp 1.0'):
        builder.trace()
    assert builder.trace(complete=False).time.size == 301 - 10


# -- lockstep loses nothing ------------------------------------------------------------------

def recorded_account(path):
    recording = open_recording(str(path))
    assert recording.samples is not None          # the recorder's own account
    return recording, recorded_samples(recording)


def assert_every_sample(path, duration, err):
    recording, account = recorded_account(path)
    samples = round(duration / 0.01) + 1
    for topic in INNER:
        assert account[topic]['samples'] == samples, (topic, account[topic], err[-3000:])
        assert account[topic]['missed'] == 0, (topic, account[topic])
        assert recording.counts[topic] >= samples
    assert account['/desired_plan']['missed'] == 0


def frozen_launch(env, after, pause, *args):
    """``wmr-launch *args``, frozen by SIGSTOP ``after`` s into the plant's run for ``pause``
    s (its observer with it); ``(the Launcher, its exit status)``."""
    run = Launcher(*args, env=env)
    run.wait_for_the_plant()
    time.sleep(after)
    os.kill(run.process.pid, signal.SIGSTOP)
    time.sleep(pause)
    os.kill(run.process.pid, signal.SIGCONT)
    return run, run.finish(timeout=120)


@pytest.mark.ros
@pytest.mark.slow
def test_a_lockstep_run_waits_for_an_observer_descheduled_for_two_seconds(tmp_path, ros_env):
    """SIGSTOP freezes the launcher (its observer with it) for 2 s, 200 odometry samples of
    an unwaited run at the graph's pace and twice a writer's history: the plant holds
    instead, and the recording has every sample."""
    record = tmp_path / 'run.mcap'
    run, code = frozen_launch(ros_env, 0.5, 2.0, '--duration', '4', '--record', str(record))
    assert code == 0, run.stderr
    assert_every_sample(record, 4.0, run.stderr)
    assert 'missed' in run.stdout and 'going on without' not in run.stderr


@pytest.fixture
def burners():
    """Two CPU-bound processes, stopped in teardown."""
    processes = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                 for _ in range(2)]
    yield
    for process in processes:
        process.kill()
        process.wait(timeout=10)


@pytest.mark.ros
@pytest.mark.slow
def test_five_recorded_lockstep_runs_under_load_have_every_sample(tmp_path, ros_env, burners):
    """Beside two CPU-bound processes and a user's echo of desired_plan. Each run has a domain
    of its own: once, the controllers of a run started right after another in the same domain
    got a stamp from before their plant's first (then dropped its odometry as going
    backwards, and the run stalled at t = 0)."""
    duration = 5.0
    for index in range(5):
        env = dict(ros_env, ROS_DOMAIN_ID=str(unique_domain_id()))
        echo = subprocess.Popen([sys.executable, '-c', ECHO], env=env,
                                stdout=subprocess.DEVNULL)
        try:
            record = tmp_path / f'run{index}.mcap'
            run = Launcher('--duration', str(duration), '--record', str(record), env=env)
            code = run.finish(timeout=240)
        finally:
            echo.kill()
            echo.wait(timeout=10)
        assert code == 0, run.stderr
        assert_every_sample(record, duration, run.stderr)
        assert '/desired_plan' in run.stdout and 'the recording is incomplete' not in run.stderr


# -- realtime says what it lost ---------------------------------------------------------------

@pytest.mark.ros
@pytest.mark.slow
def test_a_realtime_recording_that_missed_samples_says_so_and_exits_3(tmp_path, ros_env):
    """A realtime plant cannot wait: an observer frozen for 3 s loses what the writers'
    histories (100 samples, 1 s) no longer hold. The recording accounts for it, the launcher
    prints it and exits 3, the metrics are still computed."""
    record, metrics = tmp_path / 'run.mcap', tmp_path / 'metrics.json'
    run, code = frozen_launch(ros_env, 1.0, 3.0, '--mode', 'realtime', '--duration', '8',
                              '--record', str(record), '--json', str(metrics))
    assert code == 3, run.stderr[-3000:]
    assert 'the recording is incomplete' in run.stderr
    _, account = recorded_account(record)
    lost = account['/odom']['missed']
    assert lost > 0, account['/odom']
    assert account['/odom']['samples'] + lost == 801
    assert '/odom' in run.stdout and str(lost) in run.stdout
    assert json.loads(metrics.read_text())['max_abs_torque_nm'] > 0
    analysed = subprocess.run([sys.executable, '-m', 'wmr_dualloop.tools.analyze', str(record)],
                              capture_output=True, text=True, timeout=120, env=ros_env)
    assert analysed.returncode == 0, analysed.stderr
    row = next(line for line in analysed.stdout.splitlines() if line.startswith('/odom '))
    assert row.split()[1:2] == [str(801 - lost)] and row.split()[5] == str(lost)


# -- real-time priority ----------------------------------------------------------------------

class Logger:
    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(('warning', text))

    def info(self, text):
        self.lines.append(('info', text))


def test_a_refused_realtime_priority_is_said_once_and_changes_nothing(monkeypatch):
    from wmr_dualloop.nodes.scheduling import use_realtime_priority

    def refuse(*_):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    logger = Logger()
    assert not use_realtime_priority(50, logger)
    assert len(logger.lines) == 1 and logger.lines[0][0] == 'warning'
    assert 'realtime_priority 50: refused' in logger.lines[0][1]
    assert 'Operation not permitted' in logger.lines[0][1]
    assert not use_realtime_priority(0, logger) and len(logger.lines) == 1


def test_a_permitted_realtime_priority_applies_to_every_thread(monkeypatch):
    from wmr_dualloop.nodes.scheduling import use_realtime_priority
    applied = []
    monkeypatch.setattr(os, 'sched_setscheduler',
                        lambda tid, policy, param: applied.append((tid, policy,
                                                                   param.sched_priority)))
    logger = Logger()
    assert use_realtime_priority(30, logger)
    threads = {int(t) for t in os.listdir('/proc/self/task')}
    assert {tid for tid, _, _ in applied} == threads
    assert {(policy, level) for _, policy, level in applied} == {(os.SCHED_FIFO, 30)}
    assert logger.lines == [('info', f'realtime_priority 30: SCHED_FIFO for the '
                             f'{len(threads)} threads of the process')]
