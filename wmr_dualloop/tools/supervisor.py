"""The launcher's processes: start them, watch them, restart them, stop them, no orphans.

:class:`GraphRun` is one run of ``wmr-launch``: it starts the nodes of :mod:`.graph` (the
plant last, once the others are in the graph), follows the run through the observer
(:mod:`.observer`), ends it (duration reached, SIGINT/SIGTERM, no progress, a death with
``--exit-on-death``) and reports its metrics (:mod:`.report`).

Each node runs as ``python -m wmr_dualloop.nodes.executable <module>`` in its own process
group, its output lines prefixed with its name (on stderr). :class:`Supervisor` keeps the
current process of each node and applies ROS 2 launch's ``respawn``: a dead restartable node
is started again with the same command line ``restart_delay`` wall seconds after its death,
up to ``max_restarts`` times; any other death counts (:attr:`Supervisor.deaths`). Stopping sends
SIGINT to each process group, then SIGTERM, then SIGKILL after grace periods.
"""

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

import yaml

from ..core.config import load_experiment_config
from ..core.errors import ConfigError, WmrError
from ..core.grid import OuterGrid, seconds_to_ns
from ..core.metrics import compute_metrics
from ..interfaces import FORCE_TOPICS, INNER_TOPICS
from .graph import BRIDGE_NICENESS, RESTARTABLE, graph_nodes, node_command, node_overrides
from .options import option_overrides
from ..recording.samples import format_samples, missed
from .report import format_metrics, timing_figures, write_json

STOP_GRACE = (5.0, 3.0, 5.0)   # s after SIGINT, after SIGTERM, after SIGKILL
START_TIMEOUT = 60.0        # s for the nodes to appear in the graph
STALL_TIMEOUT = 30.0        # s without progress after which a lockstep run is abandoned
STALL_AFTER_DEATH = 3.0     # the same (in either mode) once a node has died for good
SETTLE = 0.3                # s between the end of a run and stopping the nodes
FINAL_WAIT = 5.0            # s for the last answers once the plant has finished
INCOMPLETE = 3              # exit status of a run whose recording missed samples


def log(text):
    """A line of the launcher's own on stderr."""
    sys.stderr.write(f'[wmr-launch] {text}\n')
    sys.stderr.flush()


class Child:
    """One node process in its own process group, its output prefixed with its name."""

    def __init__(self, name, command, env):
        self.name, self.command, self.env = name, command, env
        self.process = subprocess.Popen(command, stdin=subprocess.DEVNULL,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        env=env, process_group=0)
        self.pid = self.process.pid
        self.stopping = False
        self._reader = threading.Thread(target=self._forward, daemon=True)
        self._reader.start()

    def _forward(self):
        for line in iter(self.process.stdout.readline, b''):
            sys.stderr.write(f'[{self.name}] {line.decode(errors="replace").rstrip()}\n')
            sys.stderr.flush()

    def poll(self):
        """The exit status, None while it runs."""
        return self.process.poll()

    def signal(self, number):
        """Send ``number`` to the child's process group (gone already: nothing)."""
        try:
            os.killpg(self.pid, number)
        except ProcessLookupError:
            pass

    def group_alive(self):
        """Whether any process of its group is still there."""
        try:
            os.killpg(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    def join_output(self):
        """Wait for the last output lines."""
        self._reader.join(timeout=2.0)


def stop_children(children):
    """SIGINT to every process group, then SIGTERM, then SIGKILL; wait for all."""
    for child in children:
        child.stopping = True
    for number, grace in zip((signal.SIGINT, signal.SIGTERM, signal.SIGKILL), STOP_GRACE):
        alive = [c for c in children if c.poll() is None or c.group_alive()]
        if not alive:
            break
        if number != signal.SIGINT:
            log(f'{", ".join(c.name for c in alive)} still running: '
                f'{signal.Signals(number).name}')
        for child in alive:
            child.signal(number)
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline and any(
                c.poll() is None or c.group_alive() for c in alive):
            time.sleep(0.02)
    for child in children:
        child.process.wait()
        child.join_output()


class Supervisor:
    """The node processes of one run and the restart policy."""

    def __init__(self, env, restartable=(), restart=False, restart_delay=0.5,
                 max_restarts=3):
        self.env = env
        self.restartable = restartable if restart else ()
        self.restart_delay, self.max_restarts = restart_delay, max_restarts
        self.children = []          # the current process of each node
        self.replaced = []          # dead processes whose node was restarted
        self.deaths = []            # (name, exit status) of the deaths not restarted
        self.pending = {}           # name -> wall time of its restart
        self.restarts = {}          # name -> restarts so far

    def start(self, name, command):
        """Start node ``name`` with ``command``."""
        child = Child(name, command, self.env)
        self.children.append(child)
        log(f'started {name} (pid {child.pid})')
        return child

    def check(self):
        """Note new deaths, restart the nodes whose restart is due; whether a death counts."""
        for child in self.children:
            code = child.poll()
            if code is None or child.stopping or child.name in dict(self.deaths) \
                    or child.name in self.pending:
                continue
            done = self.restarts.get(child.name, 0)
            if child.name in self.restartable and done < self.max_restarts:
                self.pending[child.name] = time.monotonic() + self.restart_delay
                log(f'{child.name} died (exit status {code}); restart {done + 1} of '
                    f'{self.max_restarts} in {self.restart_delay:g} s')
                continue
            self.deaths.append((child.name, code))
            if not self.restartable:
                why = ''
            elif child.name in self.restartable:
                why = f'; not restarted: --max-restarts {self.max_restarts} reached'
            else:
                why = '; not restarted: the plant is the simulated world and owns time'
            log(f'{child.name} died (exit status {code}){why}')
        now = time.monotonic()
        for name, due in list(self.pending.items()):
            if now >= due:
                del self.pending[name]
                self._restart(name)
        return bool(self.deaths)

    def _restart(self, name):
        index, old = next((i, c) for i, c in enumerate(self.children) if c.name == name)
        child = Child(name, old.command, old.env)
        self.children[index] = child
        self.replaced.append(old)
        self.restarts[name] = self.restarts.get(name, 0) + 1
        log(f'restarted {name} (pid {child.pid}, restart {self.restarts[name]})')

    def finish(self):
        """At the end of a run: a restart still pending counts as a death."""
        for child in self.children:
            if child.name in self.pending:
                self.deaths.append((child.name, child.poll()))
                log(f'{child.name} not restarted: the run ended first')

    def stop(self):
        """Stop every process (current and replaced) and report unclean exits."""
        stop_children(self.children + self.replaced)
        for child in self.children:
            code = child.process.returncode
            if child.name not in dict(self.deaths) and child.name not in self.pending \
                    and code != 0:
                log(f'{child.name} exited with status {code} when stopped')


class GraphRun:
    """One run of the graph (``wmr-launch``'s parsed options ``args``); :meth:`run` returns
    the exit status."""

    def __init__(self, args):
        self.args = args
        self.config_path = os.path.abspath(args.config)
        self.overrides = option_overrides(args)
        self.config = load_experiment_config(self.config_path, self.overrides)
        if self.config.scenario.robot == 'velocity' and self.config.link.impaired:
            raise ConfigError('--robot velocity: the link relay feeds the force controller, '
                              'which a velocity-controlled robot does not have')
        self.nodes = graph_nodes(self.config)
        self.answers = [t for t in INNER_TOPICS
                        if 'force_controller' in self.nodes or t not in FORCE_TOPICS]
        self.period = self.config.timing.inner_period
        env = dict(os.environ)
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        env['PYTHONUNBUFFERED'] = '1'
        self.supervisor = Supervisor(env, RESTARTABLE, args.restart, args.restart_delay,
                                     args.max_restarts)
        self.interrupted = False
        self.metrics = None
        self.matched = {}           # topic -> publishers the observer matched at the end

    def _on_signal(self, number, _frame):
        if not self.interrupted:
            log(f'{signal.Signals(number).name}: stopping')
        self.interrupted = True

    def run(self):
        """Run the graph; the exit status (0, 1 a node died or no metrics, 3 the recording
        missed samples, 130 stopped)."""
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions

        from ..nodes import make_executor
        from .observer import ObserverThread, make_observer
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        previous = {n: signal.signal(n, self._on_signal) for n in (signal.SIGINT, signal.SIGTERM)}
        context = Context()
        rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
        # What the analysis of the recording needs to rebuild this run's configuration.
        # A file-relative MJCF path goes in absolute: the analysis reads the stored text from
        # a temporary file elsewhere.
        plant = self.config.scenario.plant
        recorded = self.overrides if plant.engine == 'model' else {
            **self.overrides, 'plant_sim': {**self.overrides.get('plant_sim', {}),
                                            'plant.mujoco.model': plant.mujoco.model}}
        metadata = {'mode': self.args.mode, 'config_overrides': json.dumps(recorded),
                    'plant_engine': plant.engine}
        observer = make_observer(context, self.args.namespace or None, self.args.record,
                                 self.config_path, metadata)
        executor = make_executor(context)
        executor.add_node(observer)
        self.thread = ObserverThread(executor, context)
        status = 1
        directory = tempfile.TemporaryDirectory(prefix='wmr-launch-')
        self.overrides_path = os.path.join(directory.name, 'launch.yaml')
        with open(self.overrides_path, 'w', encoding='utf-8') as stream:
            yaml.safe_dump(node_overrides(self.args, self.config, self.overrides, self.nodes),
                           stream)
        try:
            status = self._run(observer)
            self.matched = {t: observer.publishers(t) for t in self.answers}
        finally:
            self.supervisor.stop()
            directory.cleanup()
            rclpy.shutdown(context=context)
            self.thread.join()
            executor.shutdown()
            for number, handler in previous.items():
                signal.signal(number, handler)
        try:
            summary, expected = self._samples(observer, finished=status == 0)
            reported = self._report(observer, summary) if self.thread.failure is None else 1
            sys.stdout.write(format_samples(summary) + '\n')
            sys.stdout.flush()
        finally:
            observer.destroy_node()
        lost = missed(summary, expected)
        if lost and self.args.record:
            log(f'the recording is incomplete: {lost} sample(s) of the inner-loop topics missed '
                '(per topic above)')
            reported = reported or INCOMPLETE
        return status or reported

    def _samples(self, observer, finished):
        """Finish the recording, if any; the account of the samples received and the
        inner-loop topics (``expected`` from the stamp of t = 0 and, when the run got there, to
        its end, on the plant's simulated stamps)."""
        expected = [observer.resolve_topic_name(t) for t in self.answers + ['ground_truth']]
        start = end = None
        if self.args.clock == 'sim':
            start = 0
            steps = round(self.args.duration / self.period)
            end = seconds_to_ns(steps * self.period) if finished else None
        if observer.tap:
            summary = observer.tap.close(start, end, expected)
            log(f'recorded {self.args.record}')
            return summary, expected
        return observer.samples().summary(start, end, expected), expected

    def _command(self, name, extra=(), prefix=()):
        return node_command(name, self.nodes, self.config, self.config_path,
                            self.overrides_path, self.args.namespace, extra, prefix)

    def _failed(self):
        """Whether the run must end now: the observer failed, or a node died with
        ``--exit-on-death``."""
        if self.thread.failure is not None:
            log(f'the observer failed: {type(self.thread.failure).__name__}: '
                f'{self.thread.failure}')
            return True
        return self.supervisor.check() and self.args.exit_on_death

    def _wait(self, condition, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            if self.interrupted or self._failed():
                return False
            time.sleep(0.02)
        return False

    def _run(self, observer):
        args, supervisor = self.args, self.supervisor
        for name in self.nodes[:-1]:
            supervisor.start(name, self._command(name))
        if args.foxglove:
            host, port = args.foxglove
            supervisor.start('foxglove_bridge', self._command('foxglove_bridge', (
                '-p', f'host:={host}', '-p', f'port:={port}',
                '-p', f'use_sim_time:={str(args.clock == "sim").lower()}'),
                prefix=('nice', '-n', str(BRIDGE_NICENESS))))
        present = ('reference', 'lmpc_status') + tuple(t for t in FORCE_TOPICS
                                                       if t in self.answers)
        if not self._wait(lambda: all(observer.publishers(t) > 0 for t in present),
                          START_TIMEOUT):
            if not (self.interrupted or supervisor.deaths or self.thread.failure):
                log(f'{", ".join(self.nodes[:-1])} did not appear in the graph')
            return 130 if self.interrupted else 1
        supervisor.start('plant_sim', self._command('plant_sim'))
        started = time.monotonic()
        end = args.duration - 0.5 * self.period
        grid = OuterGrid(self.config.timing.outer_period)
        deadline = None if args.mode == 'lockstep' else \
            started + args.duration / args.realtime_factor + START_TIMEOUT
        progress, progress_at, finished_at = None, time.monotonic(), None
        while True:
            time.sleep(0.02)
            now = time.monotonic()
            if self.interrupted:
                return 130
            if self._failed():
                return 1
            stamp = observer.plant_stamp
            if stamp != progress:
                progress, progress_at = stamp, now
            if stamp is not None and stamp >= end:
                finished_at = finished_at or now
                answered = all(observer.newest.get(t, -1) >= observer.newest.get('odom', 0)
                               for t in self.answers) and \
                    grid.reached(observer.outer_stamp or -math.inf, args.duration)
                if answered or now - finished_at > FINAL_WAIT:
                    time.sleep(SETTLE)   # let the nodes finish their last callbacks
                    break
            if deadline is not None and now > deadline:
                log('realtime run did not finish in time (the observer saw the plant at '
                    f't = {progress} s and the outer loop at {observer.outer_stamp} s of '
                    f'{args.duration:g} s)')
                return 1
            # A realtime plant advances on its own unless it is dead or waits for a dead
            # node; a pending or recent restart keeps the normal limit, which covers the
            # restart delay, the start of the node and the plant's stall_timeout.
            if finished_at is None and (args.mode == 'lockstep' or supervisor.deaths):
                limit = STALL_AFTER_DEATH if supervisor.deaths else STALL_TIMEOUT
                if now - progress_at > limit:
                    log(f'no progress for {limit:g} s'
                        + (f' (t = {progress:g} s)' if progress is not None else ''))
                    return 1
        supervisor.finish()
        return 1 if supervisor.deaths else 0

    def _report(self, observer, samples):
        from ..analysis.diagnostics import format_rows
        builder = observer.builder()
        restarts = self.supervisor.restarts
        try:
            # A node's messages between its death and its restart are lost for good.
            trace = builder.trace(complete=self.args.mode == 'lockstep' and not restarts)
        except WmrError as exc:
            log(f'no metrics: {exc}')
            return 1
        metrics = compute_metrics(trace)
        wall = builder.wall_time
        metrics['realtime_factor'] = float(trace.time[-1] / wall) if wall > 0 else math.nan
        metrics['plant_engine'] = self.config.scenario.plant.engine
        if builder.dropped:
            log(f'{builder.dropped} inner-loop rows incomplete (dropped)')
        for topic, count in builder.interpolated.items():
            log(f'{topic}: {count} missed sample(s) interpolated in the metrics')
        for topic, count in builder.malformed.items():
            log(f'{topic}: {count} malformed message(s) dropped')
        odom_end = builder.last_stamp('odom')
        for topic in self.answers:
            last = builder.last_stamp(topic)
            if last is not None and last < odom_end - 1e-9:
                log(f'{topic}: nothing after t = {last:g} s (odometry to {odom_end:g} s, '
                    f'{self.matched.get(topic, "?")} publisher(s) matched at the end)')
        if self.args.mode == 'realtime' and builder.counts['plant_status']:
            metrics.update(timing_figures(builder.plant_status(),
                                          self.period / self.args.realtime_factor))
        if self.args.restart:
            metrics['restarts'] = dict(restarts)
        health = builder.timeline.rows((builder.t_start_ns or 0) / 1e9)
        self.metrics = dict(metrics, diagnostics=health, samples=samples)
        sys.stdout.write(format_metrics(metrics) + '\n' + format_rows(health) + '\n')
        for key in ('jitter_ms', 'latency_ms', 'odom_jitter_ms'):
            if key in metrics:
                figures = metrics[key]
                sys.stdout.write(f'{key:<40}' + '  '.join(
                    f'{k} {v:.3f}' for k, v in figures.items()) + '\n')
        if 'restarts' in metrics:
            sys.stdout.write(f'{"restarts":<40}' + ('  '.join(
                f'{k} {v}' for k, v in metrics['restarts'].items()) or 'none') + '\n')
        sys.stdout.flush()
        if self.args.json:
            write_json(self.args.json, self.metrics)
        return 0
