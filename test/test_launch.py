"""``wmr-launch``: three processes, metrics back, clean stops, node deaths and restarts, no
orphans, link impairment flags."""

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from conftest import CONFIG
from wmr_dualloop.core.config import load_experiment_config
from wmr_dualloop.core.metrics import compute_metrics
from wmr_dualloop.core.simulation import run_experiment
from wmr_dualloop.analysis.faults import read_run
from wmr_dualloop.analysis.recorded import analyse, recorded_config
from wmr_dualloop.recording.reader import open_recording, recorded_samples
from wmr_dualloop.tools.graph import node_overrides
from wmr_dualloop.tools.launch import main, parse_args
from wmr_dualloop.tools.supervisor import GraphRun, stop_children

pytestmark = pytest.mark.ros

STARTED = re.compile(r'\[wmr-launch\] started (\w+) \(pid (\d+)\)')
RESTARTED = re.compile(r'\[wmr-launch\] restarted (\w+) \(pid (\d+), restart (\d+)\)')


def recorded_tracking(path):
    """``(last odometry stamp, position error there, largest torque)`` of a recording, the
    error against the trajectory: from the plant's true state alone, so it holds however late
    the recorder matched the endpoints of a restarted node."""
    from wmr_dualloop.core.trajectories import make_trajectory
    run = read_run(path)
    t, (x, y, _, _) = run['time'][-1], run['state'][-1]
    ref = make_trajectory(load_experiment_config(CONFIG).trajectory).sample(t)
    return (float(t), float(((ref.x - x) ** 2 + (ref.y - y) ** 2) ** 0.5),
            float(abs(run['torques']).max()))


class Launcher:
    """``wmr-launch`` as a subprocess, its output collected by threads (no pipe can fill)."""

    def __init__(self, *args, env):
        command = [sys.executable, '-m', 'wmr_dualloop.tools.launch', '--config', CONFIG,
                   *args]
        self.process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True, process_group=0)
        self.out, self.err = [], []
        self._threads = [threading.Thread(target=self._read, args=(stream, lines), daemon=True)
                         for stream, lines in ((self.process.stdout, self.out),
                                               (self.process.stderr, self.err))]
        for thread in self._threads:
            thread.start()

    @staticmethod
    def _read(stream, lines):
        for line in stream:
            lines.append(line)

    @property
    def stderr(self):
        return ''.join(self.err)

    @property
    def stdout(self):
        return ''.join(self.out)

    def children(self, count=3, timeout=60.0):
        """Wait until ``count`` children have started; their pids by node name."""
        deadline = time.monotonic() + timeout
        while len(children(self.stderr)) < count and time.monotonic() < deadline \
                and self.process.poll() is None:
            time.sleep(0.05)
        return children(self.stderr)

    def wait_for_the_plant(self, timeout=60.0):
        """Wait until the plant runs (it waits for its subscribers before that)."""
        deadline = time.monotonic() + timeout
        while 'publishing odometry' not in self.stderr and time.monotonic() < deadline \
                and self.process.poll() is None:
            time.sleep(0.05)
        assert 'publishing odometry' in self.stderr, self.stderr

    def kill_when_running(self, node, after):
        """SIGKILL ``node`` ``after`` wall seconds into the plant's run; the first pids."""
        pids = self.children()
        self.wait_for_the_plant()
        time.sleep(after)
        os.kill(pids[node], signal.SIGKILL)
        return pids

    def finish(self, timeout):
        """Wait for the launcher to end; its exit status."""
        try:
            self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
            pytest.fail(f'the launcher did not end within {timeout} s:\n{self.stderr}')
        for thread in self._threads:
            thread.join(timeout=5.0)
        return self.process.returncode


def children(stderr):
    return {name: int(pid) for name, pid in STARTED.findall(stderr)}


def process_groups():
    groups = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat', encoding='utf-8') as stream:
                    fields = stream.read().rsplit(')', 1)[1].split()
            except OSError:
                continue
            if fields[0] != 'Z':
                groups.setdefault(int(fields[2]), []).append(int(entry))
    return groups


def assert_no_orphans(pids):
    alive = [pid for pid in pids if os.path.exists(f'/proc/{pid}')]
    groups = process_groups()
    left = {pid: groups[pid] for pid in pids if pid in groups}
    assert not alive and not left, f'processes left behind: {alive} {left}'


def test_namespaced_lockstep_run_returns_the_metrics_and_leaves_nothing_behind(tmp_path,
                                                                               ros_env):
    path = tmp_path / 'metrics.json'
    run = Launcher('--duration', '3', '--json', str(path), '--namespace', 'robot1',
                   '--controller', 'lmpc', env=ros_env)
    code = run.finish(timeout=120)
    err = run.stderr
    assert code == 0, err
    pids = children(err)
    assert set(pids) == {'lmpc', 'force_controller', 'plant_sim'}
    assert_no_orphans(pids.values())
    metrics = json.loads(path.read_text())
    config = load_experiment_config(CONFIG, {'lmpc': {'controller': 'lmpc'}})
    headless = compute_metrics(run_experiment(config, 3.0))
    assert set(headless) | {'realtime_factor'} <= set(metrics)
    assert metrics['sim_time_s'] == pytest.approx(3.0)
    assert metrics['final_position_error_m'] == pytest.approx(
        headless['final_position_error_m'], abs=1e-6)
    assert metrics['solves'] == metrics['steps'] == 16     # --controller lmpc: every step
    assert metrics['realtime_factor'] > 0.0       # measured; how fast depends on the machine
    assert 'realtime_factor' in run.stdout and 'final_position_error_m' in run.stdout
    for name in pids:   # every child's output is prefixed with its node name
        assert f'[{name}] [INFO]' in err


def test_a_dead_node_makes_the_exit_status_nonzero_while_the_others_run_on(ros_env):
    run = Launcher('--mode', 'realtime', '--duration', '4', env=ros_env)
    pids = run.kill_when_running('lmpc', after=0.5)
    code = run.finish(timeout=60)
    err = run.stderr
    assert code == 1, err
    assert 'lmpc died (exit status -9)' in err
    # The plant ran on to the end of its simulated 4 s after the death was seen.
    assert err.index('lmpc died') < err.index('done: 4 s simulated')
    assert_no_orphans(pids.values())


def test_exit_on_death_stops_everything_at_once(ros_env):
    run = Launcher('--mode', 'realtime', '--duration', '30', '--exit-on-death', env=ros_env)
    pids = run.children()
    run.wait_for_the_plant()
    os.kill(pids['lmpc'], signal.SIGKILL)
    code = run.finish(timeout=60)       # generous: the outcome below is what is tested
    err = run.stderr
    assert code == 1, err
    assert 'lmpc died (exit status -9)' in err
    assert 'done: 30 s simulated' not in err        # stopped long before the plant's end
    assert_no_orphans(pids.values())


def test_sigint_to_the_launcher_stops_cleanly(ros_env):
    run = Launcher('--duration', '600', env=ros_env)
    pids = run.children()
    run.wait_for_the_plant()
    run.process.send_signal(signal.SIGINT)
    code = run.finish(timeout=60)
    err = run.stderr
    assert code == 130, err
    assert 'done: 600 s simulated' not in err
    assert 'still running' not in err               # SIGINT was enough for every node
    assert 'died' not in err
    assert_no_orphans(pids.values())


def test_restart_brings_a_killed_lmpc_back_and_tracking_resumes(tmp_path, ros_env):
    path, record = tmp_path / 'metrics.json', tmp_path / 'run.mcap'
    run = Launcher('--mode', 'realtime', '--duration', '25', '--restart', '--json', str(path),
                   '--record', str(record), env=ros_env)
    pids = run.kill_when_running('lmpc', after=3.0)
    code = run.finish(timeout=60)
    err = run.stderr
    # Every death was restarted, but the recording lacks the reference while no LMPC ran.
    assert code == 3, err
    reference = recorded_samples(open_recording(str(record)))['/reference']
    assert reference['missed'] > 100 and reference['gaps'][0][0] > 2.0, reference
    restarted = RESTARTED.findall(err)
    assert [(name, count) for name, _, count in restarted] == [('lmpc', '1')], err
    metrics = json.loads(path.read_text())
    assert metrics['restarts'] == {'lmpc': 1}
    # The inner loop follows the stored plan for schedule.max_open_loop (1.2 s), then brakes;
    # the robot is at rest ~1.8 m behind until the new LMPC's commands arrive, 2-4.5 s after
    # the kill here (DDS discovery of the new process dominates). Catching up at the velocity
    # bound takes ~6 s, converging to 2-3 cm another 6 s: 25 s leave time for both.
    end, error, torque = recorded_tracking(record)
    assert end == pytest.approx(25.0) and error < 0.02, err
    assert torque <= load_experiment_config(CONFIG).force.torque_limit
    assert_no_orphans([*pids.values(), *(int(pid) for _, pid, _ in restarted)])


def test_a_lockstep_run_carries_on_after_an_lmpc_restart(tmp_path, ros_env):
    path, record = tmp_path / 'metrics.json', tmp_path / 'run.mcap'
    run = Launcher('--duration', '30', '--restart', '--json', str(path), '--record',
                   str(record), env=ros_env)
    pids = run.kill_when_running('lmpc', after=1.0)
    code = run.finish(timeout=90)
    err = run.stderr
    # 3 when the dead LMPC had not yet answered every odometry with its reference (it may lag
    # an outer period in lockstep): those are missing from the recording, and it says so.
    missed = recorded_samples(open_recording(str(record)))['/reference']['missed']
    assert code == (3 if missed else 0), err
    assert json.loads(path.read_text())['restarts'] == {'lmpc': 1}
    # The plant waited for the outer step the dead LMPC did not finish (sending its odometry
    # again every stall_timeout); the new LMPC decided on the first odometry it got.
    headless = compute_metrics(run_experiment(load_experiment_config(CONFIG), 30.0))
    end, error, torque = recorded_tracking(record)
    assert end == pytest.approx(30.0)
    assert error < 2 * headless['final_position_error_m'] + 1e-3, err
    assert torque <= load_experiment_config(CONFIG).force.torque_limit
    restarted = [int(pid) for _, pid, _ in RESTARTED.findall(err)]
    assert_no_orphans([*pids.values(), *restarted])


def test_a_death_beyond_max_restarts_counts(ros_env):
    launch = GraphRun(parse_args(['--config', CONFIG, '--restart', '--max-restarts', '1',
                                  '--restart-delay', '0']))
    supervisor = launch.supervisor
    first = supervisor.start('lmpc', [sys.executable, '-c', 'raise SystemExit(3)'])
    first.process.wait()
    assert not supervisor.check()               # restarted at once (no delay)
    second = supervisor.children[0]
    assert second is not first and supervisor.replaced == [first]
    assert supervisor.restarts == {'lmpc': 1}
    second.process.wait()
    assert supervisor.check()                   # the limit: a death as without --restart
    assert supervisor.deaths == [('lmpc', 3)] and supervisor.children == [second]
    stop_children(supervisor.children + supervisor.replaced)
    assert_no_orphans([first.pid, second.pid])


def test_restart_never_restarts_the_plant(ros_env):
    run = Launcher('--mode', 'realtime', '--duration', '30', '--restart', env=ros_env)
    pids = run.kill_when_running('plant_sim', after=0.5)
    code = run.finish(timeout=60)
    err = run.stderr
    assert code == 1, err
    assert 'plant_sim died (exit status -9); not restarted' in err
    assert not RESTARTED.findall(err)
    # Abandoned for want of progress, not at the end of the 30 s run.
    assert 'no progress for 3 s' in err
    assert 'done: 30 s simulated' not in err
    assert_no_orphans(pids.values())


def test_link_flags_reach_the_node_the_config_and_the_recording(tmp_path, ros_env):
    path, recording = tmp_path / 'metrics.json', tmp_path / 'run.mcap'
    run = Launcher('--duration', '3', '--link-loss', '0.3', '--link-delay', '0.05',
                   '--link-seed', '3', '--link-outage', '1.0', '2.0', '--json', str(path),
                   '--record', str(recording), env=ros_env)
    code = run.finish(timeout=120)
    assert code == 0, run.stderr
    assert_no_orphans(children(run.stderr).values())
    metrics = json.loads(path.read_text())
    link = {'loss': 0.3, 'delay': 0.05, 'seed': 3, 'outage': [1.0, 2.0]}
    config = load_experiment_config(CONFIG, {'link': {'link': link}})
    headless = compute_metrics(run_experiment(config, 3.0))
    perfect = compute_metrics(run_experiment(load_experiment_config(CONFIG), 3.0))
    assert metrics['final_position_error_m'] == pytest.approx(
        headless['final_position_error_m'], abs=1e-6)
    assert abs(headless['final_position_error_m'] - perfect['final_position_error_m']) > 1e-3
    assert recorded_config(open_recording(str(recording))) == config


def test_a_link_flag_out_of_range_is_a_configuration_error(capsys):
    assert main(['--config', CONFIG, '--link-loss', '1.5']) == 2
    assert 'configuration error: link.loss=1.5: out of range' in capsys.readouterr().err


STARTED_AT = re.compile(r'trajectory started at t_start = ([0-9.]+) s')


@pytest.mark.slow
@pytest.mark.parametrize('start', ['paper', 'anywhere'])
def test_a_robot_stamping_with_the_system_clock_tracks_the_rose(start, ros_env, tmp_path):
    """As on a real robot: the plant stamps like a driver, no /clock, every node on the system
    clock; three processes, so the graph keeps realtime on two slow cores."""
    path = tmp_path / 'run.mcap'
    anywhere = ('--anchor', 'start_pose', '--start-pose', '5', '-3', '1') \
        if start == 'anywhere' else ()
    run = Launcher('--mode', 'realtime', '--clock', 'system', '--duration', '30',
                   '--record', str(path), *anywhere, env=ros_env)
    code = run.finish(timeout=150)
    err = run.stderr
    assert code == 0, err[-3000:]
    assert float(STARTED_AT.search(err).group(1)) > 1.7e9   # system time, not a simulation's 0
    assert 'stamps are on' not in err                       # no clock warning from any node
    analysed = analyse(str(path))
    trace = analysed.trace
    assert trace.time[0] == pytest.approx(0.0, abs=0.011)   # analysed in trajectory time
    assert trace.time[-1] == pytest.approx(30.0, abs=0.05)
    metrics = compute_metrics(trace, window=(10.0, 30.0))
    assert metrics['convergence_time_s'] < 3.0
    assert metrics['rms_position_error_m'] < 0.002
    if start == 'anywhere':
        assert trace.reference[0, :3] == pytest.approx([5.0, -3.0, 1.0], abs=0.05)


def test_the_system_clock_runs_every_node_on_it_and_only_in_realtime():
    for extra in (('--mode', 'lockstep'), ('--mode', 'realtime', '--realtime-factor', '2')):
        with pytest.raises(SystemExit):
            parse_args(['--config', CONFIG, '--clock', 'system', *extra])
    for clock, sim_time in (('sim', True), ('system', False)):
        launch = GraphRun(parse_args(['--config', CONFIG, '--mode', 'realtime', '--clock', clock]))
        sections = node_overrides(launch.args, launch.config, launch.overrides, launch.nodes)
        values = {name.split('/')[-1]: section['ros__parameters']
                  for name, section in sections.items()}
        assert [values[n]['use_sim_time'] for n in ('lmpc', 'force_controller')] == \
            [sim_time] * 2
        assert ('start_stamp' in values['lmpc']) == sim_time   # t_start: 0, or the first stamp
        assert values['plant_sim'].get('stamps', 'simulation') == \
            ('simulation' if sim_time else 'system')
        assert values['plant_sim'].get('publish_clock', True) == sim_time
