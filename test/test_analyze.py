"""``wmr-analyze``: metrics and figures from a recording alone, equal to the live ones; overlays;
bad inputs as one clear line and exit code 2."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from recorder_process import start_recorder_process, stop_recorder_process, wait_for_recorder
from conftest import domain_env, spin_until, unique_domain_id
from recording_support import (TYPES, ros_context, sample_message, trace_messages,
                               write_recording)

from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.metrics import compute_metrics
from wmr_dualloop.core.simulation import run_experiment
from wmr_dualloop.analysis.trace import TOPICS, TraceBuilder
from wmr_dualloop.nodes.recorder_node import RecorderNode
from wmr_dualloop.recording import GRAPH_TOPICS
from wmr_dualloop.recording.reader import iter_messages, open_recording
from wmr_dualloop.tools.analyze import analyse, main

pytestmark = pytest.mark.ros

ROOT = os.path.join(os.path.dirname(__file__), '..')
PAPER = os.path.join(ROOT, 'config', 'paper.yaml')
FIGURES = {'fig05_xy_tracking.png', 'fig06_08_tracking_errors.png',
           'fig09_10_desired_velocities.png', 'fig11_12_velocity_estimation.png',
           'fig13_torques.png', 'fig14_15_disturbance_estimation.png', 'fig16_disturbance.png',
           'fig18_solver_activations.png'}


def paper_text():
    with open(PAPER, encoding='utf-8') as stream:
        return stream.read()


def same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a)
                      and math.isnan(b))


def cli(*args, env=None):
    return subprocess.run([sys.executable, '-m', 'wmr_dualloop.tools.analyze', *map(str, args)],
                          capture_output=True, text=True, timeout=120,
                          env=env or dict(os.environ))


@pytest.fixture(scope='module')
def run60(tmp_path_factory):
    """A recorded 60 s run of the paper's scenario, and its headless trace."""
    config = load_experiment_config(PAPER)
    trace = run_experiment(config, 60.0)
    path = tmp_path_factory.mktemp('analyze') / 'lmpc.mcap'
    write_recording(path, trace_messages(trace), {'config_yaml': paper_text()})
    return path, trace


def test_analysis_of_a_recording_equals_the_metrics_of_the_same_messages_live(tmp_path):
    """In-process source: a headless run's messages go through ROS to a recorder node and,
    at the same time, into a live trace builder."""
    config = load_experiment_config(PAPER)
    messages = trace_messages(run_experiment(config, 6.0))
    live = TraceBuilder(pulse_window=None)
    path = tmp_path / 'live.mcap'
    with ros_context() as (context, executor):
        source = Node('plant_sim', namespace='/analysis_test', context=context)
        publishers = {}
        for topic in dict.fromkeys(t for t, _ in messages):
            qos = QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL
                             if GRAPH_TOPICS[topic][1] == 'latched'
                             else DurabilityPolicy.VOLATILE)
            publishers[topic] = source.create_publisher(TYPES[GRAPH_TOPICS[topic][0]], topic,
                                                        qos)
        recorder = RecorderNode(context=context, namespace='/analysis_test',
                                parameter_overrides=[Parameter('output', value=str(path))])
        executor.add_node(source)
        executor.add_node(recorder)
        assert spin_until(executor, lambda: all(p.get_subscription_count()
                                                for p in publishers.values()), 15.0)
        counts = recorder.recorder.topic_counts
        for start in range(0, len(messages), 500):
            for topic, msg in messages[start:start + 500]:
                publishers[topic].publish(msg)
                live.add(topic, msg)
            done = min(start + 500, len(messages))
            assert spin_until(executor, lambda: sum(counts().values()) == done, 10.0)
        recorder.destroy_node()
        source.destroy_node()
    live_metrics = compute_metrics(live.trace())
    run = analyse(str(path), config_path=PAPER)
    for key, value in live_metrics.items():
        if key != 'wall_time_s':    # the recording knows only its receive times
            assert same(run.metrics[key], value), key
    assert run.metrics['steps'] == 31 and run.metrics['sim_time_s'] == 6.0


def test_a_recorded_run_reproduces_the_headless_metrics_and_figures(run60, tmp_path):
    path, trace = run60
    result = cli(path, '--out', tmp_path / 'figs', '--json', tmp_path / 'm.json')
    assert result.returncode == 0, result.stderr
    with open(tmp_path / 'm.json', encoding='utf-8') as stream:
        metrics = json.load(stream)
    expected = compute_metrics(trace)
    # as wmr-launch prints: the metrics, the pace, the plant engine (a recording without it
    # is the model's), the nodes' diagnostics timeline and the account of the samples
    # (counted from the file: this writer leaves none in it)
    assert set(metrics) == set(expected) | {'realtime_factor', 'plant_engine', 'diagnostics',
                                            'samples'}
    assert metrics['plant_engine'] == 'model'
    odom = metrics['samples']['/odom']
    assert (odom['samples'], odom['missed'], odom['last']) == (6001, 0, pytest.approx(60.0))
    assert '/odom' in result.stdout and 'missed' in result.stdout
    for key in ('rms_position_error_m', 'max_abs_torque_nm', 'tracking_cost', 'solves',
                'steps', 'eso_max_abs_error_after_8s', 'pulse_recovery_time_s',
                'final_position_error_m', 'sim_time_s', 'step_time_median_ms'):
        assert metrics[key] == pytest.approx(expected[key], rel=1e-9, abs=1e-12), key
    assert metrics['convergence_time_s'] == pytest.approx(expected['convergence_time_s'])
    assert set(os.listdir(tmp_path / 'figs')) == FIGURES | {'fig17_laguerre_sweep.png'}
    assert 'rms_position_error_m' in result.stdout


def test_rosbags_and_rclpy_decoding_give_the_same_trace(run60):
    path, _ = run60
    recording = open_recording(path)
    traces = []
    for decoder in ('rosbags', 'rclpy'):
        builder = TraceBuilder()
        for topic, _, msg in iter_messages(recording, TOPICS, decoder=decoder):
            builder.add(topic, msg)
        traces.append(builder.trace())
    for field in ('time', 'state', 'reference', 'torques', 'command', 'estimate',
                  'disturbance', 'outer_time', 'outer_command', 'outer_error', 'solved',
                  'step_time', 'solve_time'):
        assert np.array_equal(getattr(traces[0], field), getattr(traces[1], field),
                              equal_nan=True), field


def test_several_runs_are_overlaid_and_tabulated_by_file(run60, tmp_path):
    path, _ = run60
    config = load_experiment_config(PAPER, {'lmpc': {'controller': 'mpc'}})
    other = tmp_path / 'mpc.mcap'
    # recorded in a namespace, without its configuration
    write_recording(other, trace_messages(run_experiment(config, 20.0)),
                    namespace='/robot2')
    result = cli(path, other, '--out', tmp_path / 'figs', '--json', tmp_path / 'm.json')
    assert result.returncode == 0, result.stderr
    header = result.stdout.splitlines()[0].split()
    assert header == ['metric', 'lmpc', 'mpc']
    with open(tmp_path / 'm.json', encoding='utf-8') as stream:
        metrics = json.load(stream)
    assert set(metrics) == {'lmpc', 'mpc'}
    assert metrics['mpc']['sim_time_s'] == 20.0 and metrics['lmpc']['sim_time_s'] == 60.0
    assert metrics['mpc']['solves'] == metrics['mpc']['steps']     # MPC solves every step
    assert FIGURES | {'fig17_laguerre_sweep.png'} == set(os.listdir(tmp_path / 'figs'))


def test_without_a_configuration_fig17_is_skipped_with_a_note(tmp_path):
    config = load_experiment_config(PAPER)
    path = tmp_path / 'bare.mcap'
    write_recording(path, trace_messages(run_experiment(config, 2.0)))
    result = cli(path, '--out', tmp_path / 'figs')
    assert result.returncode == 0, result.stderr
    assert 'Fig. 17' in result.stdout
    assert set(os.listdir(tmp_path / 'figs')) == FIGURES
    result = cli(path, '--out', tmp_path / 'figs2', '--config', PAPER)
    assert result.returncode == 0 and 'fig17_laguerre_sweep.png' in os.listdir(
        tmp_path / 'figs2')


def test_rows_a_node_never_published_are_left_out_with_a_note(tmp_path, capsys):
    config = load_experiment_config(PAPER)
    messages = trace_messages(run_experiment(config, 2.0))
    down = [i for i, (topic, msg) in enumerate(messages) if topic == 'reference'
            and 0.5 < msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 < 0.8]
    path = tmp_path / 'gap.mcap'
    write_recording(path, [m for i, m in enumerate(messages) if i not in set(down)])
    run = analyse(path)
    assert len(down) == 29
    assert run.trace.time.size == 201 - 29 and run.metrics['sim_time_s'] == pytest.approx(2.0)
    assert '29 odometry stamps without every topic left out' in capsys.readouterr().err


def test_the_recorded_configuration_and_its_overrides_are_used(tmp_path):
    config = load_experiment_config(PAPER)
    path = tmp_path / 'overridden.mcap'
    overrides = {'lmpc': {'controller': 'mpc', 'lmpc': {'v_max': 0.7}}}
    write_recording(path, trace_messages(run_experiment(config, 1.0)),
                    {'config_yaml': paper_text(), 'config_overrides': json.dumps(overrides)})
    run = analyse(str(path))
    assert run.config.motion.controller == 'mpc'
    assert run.config.motion.lmpc.v_max == 0.7
    assert analyse(str(path), config_path=PAPER).config.motion.lmpc.v_max == 0.8


def bad_input(tmp_path, kind):
    if kind == 'text':
        path = tmp_path / 'notes.mcap'
        path.write_text('not a recording\n')
        return path, 'not an MCAP file'
    if kind == 'empty':
        path = tmp_path / 'empty.mcap'
        path.write_bytes(b'')
        return path, 'not an MCAP file'
    if kind == 'absent':
        return tmp_path / 'absent.mcap', 'cannot read'
    full = tmp_path / 'full.mcap'
    messages = [(t, sample_message(t, k)) for k in range(30)
                for t in ('odom', 'reference', 'wheel_torques')]
    write_recording(full, messages)
    if kind == 'missing-topic':
        return full, 'missing topic(s) /smoothed_command, /velocity_estimate'
    path = tmp_path / 'truncated.mcap'
    path.write_bytes(full.read_bytes()[:-300])
    return path, 'unfinished or truncated'


@pytest.mark.parametrize('kind', ['text', 'empty', 'absent', 'truncated', 'missing-topic'])
def test_bad_inputs_give_one_clear_line_and_exit_code_2(tmp_path, kind):
    path, expected = bad_input(tmp_path, kind)
    result = cli(path)
    assert result.returncode == 2
    assert 'Traceback' not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('wmr-analyze: ') and expected in lines[0]
    assert str(path) in lines[0]


def test_recover_cli_on_bad_input_is_one_line(tmp_path, capsys):
    notes = tmp_path / 'notes.txt'
    notes.write_text('x')
    assert main(['--recover', str(notes), str(tmp_path / 'out.mcap')]) == 2
    assert 'not an MCAP file' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['--recover', str(notes)])


def test_an_unfinished_file_analyses_after_recover(tmp_path):
    config = load_experiment_config(PAPER)
    full = tmp_path / 'full.mcap'
    write_recording(full, trace_messages(run_experiment(config, 3.0)),
                    {'config_yaml': paper_text()})
    with open(full, 'rb') as stream:
        last = make_reader(stream).get_summary().chunk_indexes[-1]
    cut = tmp_path / 'cut.mcap'                 # every chunk, no summary: a SIGKILL's leftover
    end = last.chunk_start_offset + last.chunk_length + last.message_index_length
    cut.write_bytes(full.read_bytes()[:end])
    assert cli(cut).returncode == 2
    assert main(['--recover', str(cut), str(tmp_path / 'fixed.mcap')]) == 0
    run = analyse(str(tmp_path / 'fixed.mcap'))
    assert run.metrics['sim_time_s'] == 3.0 and run.config is not None
    env = domain_env(unique_domain_id())
    assert cli(tmp_path / 'fixed.mcap', env=env).returncode == 0


def launcher_help():
    """Return the launcher's ``--help`` text, or None while it does not exist."""
    import importlib.util
    if importlib.util.find_spec('wmr_dualloop.tools.launch') is None:
        return None
    result = subprocess.run([sys.executable, '-m', 'wmr_dualloop.tools.launch', '--help'],
                            capture_output=True, text=True, timeout=60)
    return result.stdout if result.returncode == 0 else None


HELP = launcher_help()


@pytest.mark.skipif(HELP is None, reason='wmr-launch does not exist yet')
def test_a_launched_lockstep_run_analyses_to_the_metrics_the_launcher_printed(tmp_path):
    """With ``wmr-launch --record`` once it has it; until then the recorder is started
    beside the launcher the way ``--record`` does it (test/recorder_process.py)."""
    domain, path = unique_domain_id(), tmp_path / 'run.mcap'
    env = domain_env(domain)
    command = [sys.executable, '-m', 'wmr_dualloop.tools.launch', '--config', PAPER,
               '--duration', '6', '--json', str(tmp_path / 'live.json')]
    if '--record' in HELP:
        command += ['--record', str(path)]
    for attempt in range(2):
        # A second try only when the launcher itself lost messages ("no progress"): a
        # subscriber descheduled for longer than its publishers' depth lasts (100 samples,
        # ~0.25 s in lockstep) on a loaded 2-core machine misses some.
        process = None
        if '--record' not in HELP:
            process = start_recorder_process(path, config=PAPER, env=env)
            with ros_context(domain) as (context, _):
                node = Node('launcher_stand_in', context=context)
                wait_for_recorder(node, timeout=30.0, process=process)
                node.destroy_node()
        try:
            live = subprocess.run(command, capture_output=True, text=True, timeout=600,
                                  env=env)
        finally:
            if process is not None:
                stop_recorder_process(process)
        if live.returncode == 0 or 'no progress' not in live.stderr:
            break
    assert live.returncode == 0, live.stderr
    result = cli(path, '--json', tmp_path / 'analysed.json', env=env)
    assert result.returncode == 0, result.stderr
    with open(tmp_path / 'live.json', encoding='utf-8') as stream:
        printed = json.load(stream)
    with open(tmp_path / 'analysed.json', encoding='utf-8') as stream:
        analysed = json.load(stream)
    assert set(analysed) == set(printed)
    # The health of every node, from the recording as the launcher saw it live.
    names = {row['name'] for row in analysed['diagnostics']}
    assert {'/lmpc', '/force_controller', '/plant_sim'} <= names
    for key, value in printed.items():
        if key in ('wall_time_s', 'realtime_factor'):   # receive times of another process
            assert analysed[key] == pytest.approx(value, rel=0.2), key
        else:
            assert analysed[key] == value, key
