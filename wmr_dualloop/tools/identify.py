"""``wmr-identify``: find a robot's rolling mass and yaw inertia (and friction, drive lag) from a
short drive or a recording, and write a parameter file with them.

    wmr-identify --params-file FILE --out FILE [--duration S] [--dry-run] [--ros-args ...]
    wmr-identify --from RUN.mcap --params-file FILE --out FILE

Online, it is the node ``identify`` (:mod:`..nodes.identify_node`): it drives the robot
through ``odom`` and ``wheel_torques`` (or ``effort_commands``) as the force controller would
with FILE's ``output``, ``joints``, ``effort_joints`` and ``torque_limit``, within FILE's
``identify.*`` bounds (:mod:`..core.identification`), then fits the model. ``--dry-run``
prints the bounds and the duration and does not move the robot. ``--from`` fits the same
model to a recording's ``odom`` and ``wheel_torques``. Wheel radius and half track are fitted
from the wheel speeds of ``joint_states`` (FILE's ``joints``) against the odometry's twist
when the robot publishes them (online) or the recording has them
(:func:`~..core.identification.fit_geometry`), else they are FILE's ``model.*``; it prints
which, and writes the fitted ones.

It prints each estimate with its 95 % interval and the fit's residual, and writes a copy of
FILE with ``model.mass``, ``model.inertia``, the observer's initial disturbance and drive
lag, and ``limits.acceleration`` / ``angular_acceleration`` replaced
(:func:`~..core.identification.tuned_parameters`). A fit it cannot trust is refused with the
reason, and nothing is written.

Exit status: 0 done and written; 2 a configuration error; 3 the fit refused; 4 the robot left
``identify.radius`` (braked; fitted and written if the fit can be trusted); 5 no odometry for
``odometry_timeout`` (torques zero, nothing written); 6 no odometry at all; 130 Ctrl-C
(braked to rest, nothing written).
"""

import argparse
import dataclasses
import signal
import sys
import time

import numpy as np
import yaml

from ..core.config import NODE_CONFIGS, build, read_parameter_file, section_key
from ..core.errors import ConfigError, IdentificationError, WmrError
from ..core.identification import Excitation, fit_geometry, fit_model, tuned_parameters
from ..core.force_controller import ForceConfig
from ..core.node_settings import IdentifyNodeConfig
from ..core.plant import ModelConfig

FROM_FORCE = ('output', 'joints', 'effort_joints', 'torque_limit')   # the drive's own
STATUS = {'end': 0, 'radius': 4, 'odometry': 5, 'no odometry': 6, 'interrupted': 130}
START_TIMEOUT = 30.0   # wall s to wait for the first odometry


def file_parameters(path, extra=None):
    """The identify node's parameters from a parameter file: its ``/**`` section, the force
    controller's ``output``, ``joints``, ``effort_joints``, ``torque_limit``, the
    ``identify`` section, then ``extra``; ConfigError on a bad one."""
    sections = read_parameter_file(path)
    values = {k: v for k, v in sections['shared'].items() if k.startswith('model.')}
    values.update({k: v for k, v in sections['force_controller'].items() if k in FROM_FORCE})
    values.update(sections['identify'])
    values.update(extra or {})
    return values


def configs(values):
    """``(identify, node settings, model, force controller)`` configs of parameter values."""
    own = build(NODE_CONFIGS['identify'], {k: v for k, v in values.items()
                                           if k.startswith('identify.')}).identify
    settings = build(IdentifyNodeConfig, {k: v for k, v in values.items() if k in FROM_FORCE})
    model = build(ModelConfig, {k: v for k, v in values.items() if k.startswith('model.')},
                  'model.')
    return own, settings, model


def write_identified(path, out, changes, lines):
    """Write a copy of the parameter file ``path`` to ``out`` with ``changes`` (``{section:
    {dotted: value}}``) applied, nested or dotted as the file has them, the estimates as a
    header comment."""
    with open(path, encoding='utf-8') as stream:
        document = yaml.safe_load(stream) or {}
    for section, values in changes.items():
        try:
            key = section_key(document, section)
        except KeyError:
            key = '/**' if section == 'shared' else f'/**/{section}'
            document[key] = {'ros__parameters': {}}
        params = document[key].setdefault('ros__parameters', {})
        for dotted, value in values.items():
            _set(params, dotted, value)
    header = ''.join(f'# {line}\n' for line in
                     [f'wmr-identify: {path} with the identified model', *lines])
    with open(out, 'w', encoding='utf-8') as stream:
        stream.write(header)
        yaml.safe_dump(document, stream, sort_keys=False, default_flow_style=None)


def _set(params, dotted, value):
    """Set ``dotted`` in a ros__parameters mapping, where it is (a dotted key, or nested)."""
    parts = dotted.split('.')
    node = params
    for i, part in enumerate(parts):
        rest = '.'.join(parts[i:])
        if rest in node or i == len(parts) - 1:
            node[rest] = value
            return
        node = node.setdefault(part, {})


def recorded_samples(path, joints):
    """``((times, torques (n, 2) in joints order, velocities (n, 2)), wheels)`` of a
    recording's ``odom`` and the ``wheel_torques`` answering each odometry (matched by
    stamp); ``wheels``: ``(times (m,), speeds (m, 2))`` of its ``joint_states`` of the
    joints, or None when it has none."""
    from ..nodes import stamp_ns
    from ..recording.reader import iter_messages, open_recording
    recording = open_recording(path)
    recording.require(('odom', 'wheel_torques'))
    odometry, torques, speeds = {}, {}, {}
    for topic, _, msg in iter_messages(recording, ('odom', 'wheel_torques', 'joint_states')):
        ns = stamp_ns(msg.header.stamp)
        names = list(getattr(msg, 'name', ()))
        if topic == 'odom':
            odometry[ns] = (msg.twist.twist.linear.x, msg.twist.twist.angular.z)
        elif not all(j in names for j in joints):
            continue
        elif topic == 'wheel_torques' and len(msg.effort) == len(names):
            torques[ns] = tuple(msg.effort[names.index(j)] for j in joints)
        elif topic == 'joint_states' and len(msg.velocity) == len(names):
            speeds[ns] = tuple(msg.velocity[names.index(j)] for j in joints)
    stamps = sorted(set(odometry) & set(torques))
    if not stamps:
        raise IdentificationError(f'{path}: no odom answered by wheel_torques of the joints '
                                  f'{", ".join(joints)}')
    wheels = None
    if speeds:
        wheel_stamps = sorted(speeds)
        wheels = (np.array(wheel_stamps) / 1e9, np.array([speeds[s] for s in wheel_stamps]))
    return (np.array(stamps) / 1e9, np.array([torques[s] for s in stamps]),
            np.array([odometry[s] for s in stamps])), wheels


def measured_geometry(model, samples, wheels, config):
    """``(model, geometry, line)``: the model with r and R fitted from ``wheels`` (``(times,
    speeds)`` of joint_states, or None) against the odometry of ``samples``, the
    :class:`~..core.identification.Geometry` (None without wheels), and a line saying which
    were used."""
    if wheels is None or not len(wheels[0]):
        return model, None, (f'wheel radius r = {model.wheel_radius:g} m, half track R = '
                             f'{model.half_track:g} m: the file\'s (no joint_states)')
    times, _, velocities = samples
    geometry = fit_geometry(times, velocities, *wheels, config)
    model = dataclasses.replace(model, wheel_radius=geometry.wheel_radius,
                                half_track=geometry.half_track)
    return model, geometry, geometry.lines()[0]


def drive(values, ros_args):
    """Run the identify node until the drive ends; ``(reason, excitation)``."""
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from ..nodes import make_executor
    from ..nodes.arguments import command_line_overrides
    from ..nodes.identify_node import IdentifyNode
    interrupted = []
    previous = {number: signal.signal(number, lambda n, _frame: interrupted.append(n))
                for number in (signal.SIGINT, signal.SIGTERM)}
    argv = ['wmr-identify', *ros_args]
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        overrides = [Parameter(k, value=list(v) if isinstance(v, tuple) else v)
                     for k, v in values.items()]
        overrides += command_line_overrides(argv, IdentifyNode.NODE_NAME)
        node = IdentifyNode(parameter_overrides=overrides)
        executor = make_executor()
        executor.add_node(node)
        started = time.monotonic()
        stopping = None
        while rclpy.ok() and node.ended is None:
            executor.spin_once(timeout_sec=0.05)
            if interrupted and stopping is None:
                print('wmr-identify: interrupted: braking to rest', file=sys.stderr)
                node.stop('interrupted')
                stopping = time.monotonic()
            if not node.started and time.monotonic() - started > START_TIMEOUT:
                return 'no odometry', node.excitation
            if stopping is not None and (len(interrupted) > 1 or not node.started):
                return 'interrupted', node.excitation
        # The last torques (zero) reach the robot before the node goes.
        for _ in range(4):
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        return node.ended, node.excitation
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for number, handler in previous.items():
            signal.signal(number, handler)


def main(argv=None):
    """Entry point of ``wmr-identify``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    mine = argv[:len(argv) - len(ros_args)]
    parser = argparse.ArgumentParser(prog='wmr-identify', description=__doc__.splitlines()[0])
    parser.add_argument('--params-file', required=True, help='the robot\'s parameter file')
    parser.add_argument('--out', help='where to write the identified parameter file')
    parser.add_argument('--duration', type=float, help='excitation time [s] '
                        '(identify.duration)')
    parser.add_argument('--dry-run', action='store_true',
                        help='print the excitation\'s bounds and duration, do not move')
    parser.add_argument('--from', dest='recording', metavar='RUN.mcap',
                        help='fit a recording\'s odom and wheel_torques instead of driving')
    args = parser.parse_args(mine)
    if not args.dry_run and not args.out:
        parser.error('--out is required (except with --dry-run)')
    try:
        extra = {} if args.duration is None else {'identify.duration': args.duration}
        values = file_parameters(args.params_file, extra)
        own, settings, model = configs(values)
        force = build(ForceConfig, dict(read_parameter_file(args.params_file)
                                        ['force_controller']))
    except WmrError as exc:
        print(f'wmr-identify: configuration error: {exc}', file=sys.stderr)
        return 2
    if args.dry_run:
        excitation = Excitation(own, model, settings.torque_limit)
        print('\n'.join(excitation.bounds()))
        return 0
    reason, noise = 'end', None
    try:
        if args.recording:
            samples, wheels = recorded_samples(args.recording, settings.joints)
        else:
            reason, excitation = drive(values, ros_args)
            print(f'wmr-identify: drive ended ({reason}); farthest {excitation.farthest:.3f} m '
                  'from the start', file=sys.stderr)
            if reason in ('interrupted', 'odometry', 'no odometry'):
                return STATUS[reason]
            samples, noise = excitation.samples(), excitation.noise
            wheels = excitation.wheel_samples()
        model, geometry, source = measured_geometry(model, samples, wheels, own)
        identified = fit_model(*samples, model, own, noise=noise)
        changes = tuned_parameters(identified, force, own)
        if geometry is not None:
            changes['shared'].update({'model.wheel_radius': round(geometry.wheel_radius, 5),
                                      'model.half_track': round(geometry.half_track, 5)})
    except ConfigError as exc:
        print(f'wmr-identify: configuration error: {exc}', file=sys.stderr)
        return 2
    except WmrError as exc:
        print(f'wmr-identify: refused: {exc}; nothing written', file=sys.stderr)
        return STATUS[reason] or 3
    lines = [source, *identified.lines()]
    print('\n'.join(lines))
    write_identified(args.params_file, args.out, changes, lines)
    print(f'wrote {args.out}')
    return STATUS[reason]


if __name__ == '__main__':
    sys.exit(main())
