"""A recorded run analysed, ROS-free: its configuration, trace, metrics and health.

What ``wmr-analyze`` prints for each file (:mod:`wmr_dualloop.tools.analyze`) and what the
fault study compares with the launcher's live metrics: the trace comes from the same
:class:`~.trace.TraceBuilder` the launcher's observer fills, from the recording alone.
"""

import json
import os
import tempfile
import time

from ..core.config import load_experiment_config
from ..core.errors import WmrError
from ..core.metrics import compute_metrics
from ..core.simulation import make_plant
from ..recording.reader import iter_messages, open_recording, recorded_samples
from .diagnostics import DiagnosticsTimeline
from .trace import TOPICS, TraceBuilder, TraceError, required_topics


class Run:
    """One analysed recording."""

    def __init__(self, label, recording, config, trace, metrics, seconds, health=None,
                 samples=None):
        self.label, self.recording, self.config = label, recording, config
        self.trace, self.metrics, self.seconds = trace, metrics, seconds
        self.health = health      # the diagnostics rows (analysis.diagnostics)
        self.samples = samples    # per topic: samples, first, last, gaps (recording.samples)


def recorded_config(recording, override=None):
    """Return the run's :class:`ExperimentConfig`, or None.

    From the ``override`` path if given, else from the parameter file text the recorder
    stored (``config_yaml``), with the launcher's ``config_overrides`` (JSON of the
    ``overrides`` of :func:`load_experiment_config`) applied when recorded.
    """
    if override:
        return load_experiment_config(override)
    text = recording.metadata.get('config_yaml')
    if not text:
        return None
    try:
        overrides = json.loads(recording.metadata.get('config_overrides') or '{}')
    except ValueError:
        raise WmrError(f'{recording.path}: the recorded config_overrides are not JSON') from None
    with tempfile.NamedTemporaryFile('w', suffix='.yaml', delete=False) as stream:
        stream.write(text)
    try:
        return load_experiment_config(stream.name, overrides)
    except WmrError as exc:
        raise WmrError(f'{recording.path}: the recorded configuration is invalid: {exc}') \
            from None
    finally:
        os.unlink(stream.name)


def analyse(path, label=None, namespace=None, config_path=None, note=None):
    """Read one recording; return its :class:`Run`. ``note(text)`` gets what was left out
    (default: nothing is said).

    The trace comes from :class:`~wmr_dualloop.analysis.trace.TraceBuilder`, the one the
    launcher fills live. The pulse window is the recorded ``plant_status``'s, else the
    configuration's. As the launcher does, ``wall_time_s`` spans the receive times from the
    first odometry to the last torques and ``realtime_factor`` is simulated over wall time
    (both nan when the recorder ran on simulated time).
    """
    note = note or (lambda text: None)
    started = time.perf_counter()
    recording = open_recording(path, namespace)
    recording.require(required_topics(
        [n for n in TOPICS if recording.counts.get(recording.absolute(n))]))
    config = recorded_config(recording, config_path)
    pulse = None
    if config is not None and not recording.counts.get(recording.absolute('plant_status')):
        pulse = make_plant(config).disturbance.pulse_window()
    builder = TraceBuilder(pulse_window=pulse)
    timeline = DiagnosticsTimeline()
    first = last = None
    for topic, log_time, msg in iter_messages(recording, TOPICS + ('/diagnostics',)):
        if topic == '/diagnostics':
            timeline.add(msg)
            continue
        builder.add(topic, msg)
        if topic == 'odom' and first is None:
            first = log_time
        elif topic == 'wheel_torques':
            last = log_time
    system_clock = recording.metadata.get('clock', 'system') == 'system'
    if system_clock and first is not None and last is not None:
        builder.wall_time = (last - first) * 1e-9
    try:
        trace = builder.trace()
    except TraceError as exc:
        # A node was down for a while (a crash, a restart): its rows are missing from the
        # run itself, not from the file. Analyse the odometry stamps that have every topic.
        trace = builder.trace(complete=False)
        note(f'{path}: {builder.dropped} odometry stamps without every topic left out ({exc})')
    for topic, count in builder.interpolated.items():
        note(f'{path}: {count} missed sample(s) on {topic} interpolated')
    for topic, count in builder.malformed.items():
        note(f'{path}: {count} malformed message(s) on {topic} dropped')
    metrics = compute_metrics(trace)
    wall = builder.wall_time
    metrics['realtime_factor'] = float(trace.time[-1] / wall) if wall > 0 else float('nan')
    # Recordings made before the MuJoCo engine carry no engine: theirs was the model's.
    metrics['plant_engine'] = recording.metadata.get('plant_engine', 'model')
    health = timeline.rows((builder.t_start_ns or 0) / 1e9)
    return Run(label or os.path.basename(path), recording, config, trace, metrics,
               time.perf_counter() - started, health, recorded_samples(recording))
