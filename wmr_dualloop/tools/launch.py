"""``wmr-launch``: the graph's nodes as processes, observed, with the metrics of the run.

    wmr-launch --config config/paper.yaml [--mode lockstep|realtime] [--duration 60]
               [--controller lmpc-triggered|lmpc|mpc] [--robot torque|velocity]
               [--json FILE] [--record FILE.mcap] [--exit-on-death]
               [--restart [--restart-delay 0.5] [--max-restarts 3]]
               [--namespace NS] [--realtime-factor X] [--plan-wait SECONDS]
               [--clock sim|system] [--realtime-priority N]
               [--trajectory NAME | --trajectory-file CSV] [--origin X Y YAW]
               [--anchor origin|start_pose] [--trajectory-start first_odometry|on_request]
               [--start-pose X Y YAW]
               [--link-delay S] [--link-jitter S] [--link-loss P] [--link-seed N]
               [--link-outage START END] [--foxglove [[HOST:]PORT]]

With ``--robot torque`` (default) it starts ``lmpc_node`` and ``force_controller_node`` (and,
when the configuration impairs the link, ``link_node`` between them, the force controller's
plan subscriptions remapped to its output), then ``plant_sim_node``; with ``--robot velocity``
the LMPC alone drives a simulated velocity-controlled robot (its ``desired_velocity``
remapped to the robot's ``cmd_vel``, its inner-loop check off). Each node runs as ``python -m
wmr_dualloop.nodes.executable <node> --ros-args --params-file CONFIG --params-file <the launcher's
settings>`` (:mod:`.supervisor`). An observer node in this process (:mod:`.observer`) keeps
the messages and, at the end, builds the :class:`~wmr_dualloop.core.metrics.Trace`, so the
table has the keys of ``wmr-experiment``, plus ``realtime_factor`` (simulated seconds over the
wall seconds from the first odometry to the last torques), ``finished_at_s`` (the trajectory
time the LMPC reported ``done``, nan if it did not), and in realtime ``jitter_ms`` (|interval
between two answers arriving at the plant - T / realtime_factor|), ``latency_ms`` (odometry
published -> its answer received, at the plant) and ``odom_jitter_ms``, each with p50, p99 and
max, from ``plant_status``.

The run ends when the plant has simulated ``--duration`` seconds and the observer has every
answer, on Ctrl-C/SIGTERM, or when the graph stops making progress (lockstep: 30 s; either
mode once a node has died: 3 s). A node that dies makes the exit status 1 while the others
keep running, as ROS 2 launch does; ``--exit-on-death`` stops everything at once;
``--restart`` (ROS 2 launch's ``respawn``) starts a dead ``lmpc`` or ``force_controller``
again, ``plant_sim`` never (it is the simulated world and owns time). The options set
parameters over the file (:mod:`.options`), in the launcher's configuration and the
recording's ``config_overrides`` too, so an analysis rebuilds the configuration that ran. The
children and this process get ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless it is set.

``--clock system`` (realtime, realtime factor 1) runs the graph as on a real robot: the plant
stamps with the system clock like a robot's driver and publishes no ``/clock``, the nodes run
on the system clock (``use_sim_time`` false), and the LMPC starts the trajectory at the first
odometry's stamp; the metrics are in trajectory time all the same. The default ``sim`` runs
every node on the plant's ``/clock``.

``--foxglove [HOST:]PORT`` also starts ``foxglove_node`` (node ``foxglove_bridge``, with the
same ``--ros-args`` and ``use_sim_time``, at nice 10) with the other nodes, serving the graph
to Foxglove at ``ws://HOST:PORT`` (default ``127.0.0.1:8765``; docs/foxglove.md); like any
node, its death counts, and it is not restarted.

The observer and the bridge are the plant's observers (``wait_for_observers``): t = 0 waits
until each has matched every topic it reads, and a lockstep run never leads the slower by more
than ``observer_lag`` odometry samples (:mod:`wmr_dualloop.nodes.receipts`). At the end the
launcher prints, per stamped topic, the samples received, the first and last stamp, the
period and the samples missed in gaps (:mod:`wmr_dualloop.recording.samples`; the inner-loop
topics also against t = 0 and the end); with ``--record`` the recording holds that account,
and the exit status is 3 when it missed a sample of the inner-loop topics. ``--realtime-priority
N`` runs ``force_controller`` and ``plant_sim`` at ``SCHED_FIFO`` priority N where permitted
(their ``realtime_priority``).
"""

import argparse
import sys

from ..core.errors import WmrError
from ..core.motion_controller import CONTROLLERS
from ..live.settings import DEFAULT_HOST, DEFAULT_PORT, parse_endpoint
from .options import (add_duration_argument, add_link_arguments, add_robot_argument,
                      add_trajectory_arguments)
from .supervisor import GraphRun, log


def _endpoint(text):
    try:
        return parse_endpoint(text)
    except WmrError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parse_args(argv):
    """The launcher's options."""
    parser = argparse.ArgumentParser(prog='wmr-launch', description=__doc__.split('\n')[0])
    parser.add_argument('--config', required=True, help='ROS parameter file of the run')
    parser.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep')
    add_duration_argument(parser)
    parser.add_argument('--controller', choices=CONTROLLERS, default=None)
    parser.add_argument('--json', metavar='FILE', help='write the metrics as JSON')
    parser.add_argument('--record', metavar='FILE.mcap',
                        help='record every graph topic to this MCAP file')
    parser.add_argument('--exit-on-death', action='store_true',
                        help='stop every node as soon as one dies (and is not restarted)')
    parser.add_argument('--restart', action='store_true',
                        help='start lmpc or force_controller again when it dies; never '
                             'plant_sim, which is the simulated world and owns time')
    parser.add_argument('--restart-delay', type=float, default=0.5, metavar='SECONDS',
                        help='--restart: wall seconds between a death and the restart')
    parser.add_argument('--max-restarts', type=int, default=3, metavar='N',
                        help='--restart: restarts per node; a death beyond them counts as '
                             'without --restart')
    parser.add_argument('--namespace', default='', help='namespace of the whole graph')
    parser.add_argument('--realtime-factor', type=float, default=1.0,
                        help='realtime mode: simulated seconds per wall second')
    parser.add_argument('--plan-wait', type=float, default=0.0, metavar='SECONDS',
                        help='realtime mode: the force controller holds its answer at an '
                             'outer instant up to this long for that instant\'s plan')
    parser.add_argument('--realtime-priority', type=int, default=0, metavar='N',
                        help='run force_controller and plant_sim at SCHED_FIFO priority N '
                             '(1-99) where the system permits it (they say so when refused); '
                             '0: normal priority')
    parser.add_argument('--clock', choices=('sim', 'system'), default='sim',
                        help="the nodes' clock: the plant's /clock (default), or the system "
                             "clock with the plant stamping like a real robot's driver "
                             '(realtime mode, realtime factor 1)')
    add_robot_argument(parser)
    add_trajectory_arguments(parser)
    add_link_arguments(parser)
    parser.add_argument('--foxglove', nargs='?', const=f'{DEFAULT_HOST}:{DEFAULT_PORT}',
                        type=_endpoint, metavar='[HOST:]PORT',
                        help='also start foxglove_node, serving the graph to Foxglove on a '
                             f'WebSocket (default {DEFAULT_HOST}:{DEFAULT_PORT}; a host other '
                             'than loopback lets other machines read every topic)')
    args = parser.parse_args(argv)
    if args.duration <= 0:
        parser.error('--duration must be positive')
    if args.realtime_factor <= 0:
        parser.error('--realtime-factor must be positive')
    if not 0.0 <= args.plan_wait <= 1.0:
        parser.error('--plan-wait must be in [0, 1] s')
    if args.clock == 'system' and (args.mode != 'realtime' or args.realtime_factor != 1.0):
        parser.error('--clock system runs in realtime at realtime factor 1 (the system clock '
                     'does not wait for the graph)')
    if not 0 <= args.realtime_priority <= 99:
        parser.error('--realtime-priority must be in [0, 99]')
    if args.restart_delay < 0:
        parser.error('--restart-delay must not be negative')
    if args.max_restarts < 0:
        parser.error('--max-restarts must not be negative')
    if args.namespace:
        args.namespace = '/' + args.namespace.strip('/')
    return args


def main(argv=None):
    """Run the launcher; returns the exit status (0 ok, 1 a node died or no metrics, 2 bad
    configuration, 3 the recording missed samples, 130 interrupted)."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        run = GraphRun(args)
    except WmrError as exc:
        log(f'configuration error: {exc}')
        return 2
    return run.run()


if __name__ == '__main__':
    sys.exit(main())
