"""``wmr-launch``: three processes, metrics back, clean stops, node deaths, no orphans."""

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

STARTED = re.compile(r'\[wmr-launch\] started (\w+) \(pid (\d+)\)')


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
    started = time.monotonic()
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
    assert metrics['realtime_factor'] > 0.5
    assert 'realtime_factor' in run.stdout and 'final_position_error_m' in run.stdout
    for name in pids:   # every child's output is prefixed with its node name
        assert f'[{name}] [INFO]' in err
    assert time.monotonic() - started < 90


def test_a_dead_node_makes_the_exit_status_nonzero_while_the_others_run_on(ros_env):
    run = Launcher('--mode', 'realtime', '--duration', '4', env=ros_env)
    pids = run.children()
    # Kill the outer loop once the plant runs (it waits for its subscribers before that).
    deadline = time.monotonic() + 30
    while 'publishing odometry' not in run.stderr and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    os.kill(pids['lmpc'], signal.SIGKILL)
    killed = time.monotonic()
    code = run.finish(timeout=60)
    err = run.stderr
    assert code == 1, err
    assert 'lmpc died (exit status -9)' in err
    assert 'done: 4 s simulated' in err             # the plant ran to the end
    assert time.monotonic() - killed > 1.5
    assert_no_orphans(pids.values())


def test_exit_on_death_stops_everything_at_once(ros_env):
    run = Launcher('--mode', 'realtime', '--duration', '30', '--exit-on-death', env=ros_env)
    pids = run.children()
    time.sleep(1.0)
    os.kill(pids['lmpc'], signal.SIGKILL)
    killed = time.monotonic()
    code = run.finish(timeout=30)
    assert code == 1, run.stderr
    assert time.monotonic() - killed < 10.0
    assert_no_orphans(pids.values())


def test_sigint_to_the_launcher_stops_cleanly(ros_env):
    run = Launcher('--duration', '600', env=ros_env)
    pids = run.children()
    time.sleep(1.5)
    run.process.send_signal(signal.SIGINT)
    stopped = time.monotonic()
    code = run.finish(timeout=30)
    err = run.stderr
    assert code == 130, err
    assert time.monotonic() - stopped < 10.0
    assert 'still running' not in err               # SIGINT was enough for every node
    assert 'died' not in err
    assert_no_orphans(pids.values())
