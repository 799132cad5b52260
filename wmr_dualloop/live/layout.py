"""The Foxglove layout of a run, shipped as ``config/foxglove/wmr_dualloop.json``.

    python -m wmr_dualloop.live.layout [--config config/paper.yaml] [--write [FILE]]

builds the layout from the topic names, the field order of ``lmpc_status``
(:data:`~wmr_dualloop.interfaces.LMPC_STATUS_FIELDS`) and the bounds of a parameter file, and
prints it or writes it (default: the shipped file; a test checks that the two agree). The
panels (``docs/foxglove.md`` describes what each shows):

- a 3D panel seen from above (orthographic, frame ``odom``): ``reference_path``, a user's
  ``trajectory``, the LMPC's ``predicted_path``, the robot's path and its pose (``odom``);
- plots of the position errors ``e_x``, ``e_y`` and of ``e_theta`` (``lmpc_status``); of v
  and omega (odometry) against the LMPC's bounds, with the desired (``desired_velocity``) and
  smoothed (``smoothed_command``) commands; of the wheel torques against the torque limit; of
  the ESO's disturbance estimates against the true disturbance (linear, angular); of the
  solver activations (solved, reason code);
- the diagnostics summary of ``/diagnostics``.

Two user scripts (TypeScript, run by Foxglove on live data and on recordings alike) derive
what no topic carries: the robot's path (the poses of ``odom``, one every 2 cm) and the
constant bounds, emitted with each ``lmpc_status`` so that the plots draw them as lines.
Every topic the layout reads is recorded (:data:`~wmr_dualloop.recording.GRAPH_TOPICS`), so
the layout shows a recording as it shows a live run. Times are receive times (the bridge's and
the recorder's clocks: simulated time with ``use_sim_time``), which every message has.
"""

import argparse
import json
import os
import re
import sys

from ..core.config import load_experiment_config

LAYOUT_PATH = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'foxglove',
                           'wmr_dualloop.json')
DEFAULT_CONFIG = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'paper.yaml')
SCRIPT_PREFIX = '/studio_script/'
COLORS = {'reference': '#9e9e9e', 'robot': '#1e88e5', 'predicted': '#fb8c00',
          'trajectory': '#43a047', 'command': '#e53935', 'smoothed': '#8e24aa',
          'bound': '#616161', 'estimate': '#fb8c00', 'true': '#1e88e5'}

ROBOT_PATH_SCRIPT = """\
// The robot's path for the 3D panel: the poses of /odom, one every 2 cm. Starts over when
// time goes back (a seek in a recording, a new run).
import { Input, Message } from "./types";

export const inputs = ["/odom"];
export const output = "/studio_script/robot_path";

type PoseStamped = Message<"geometry_msgs/msg/PoseStamped">;
type Path = Message<"nav_msgs/msg/Path">;

const SPACING = 0.02; // m between kept poses
const poses: PoseStamped[] = [];
let last = -Infinity;

export default function script(event: Input<"/odom">): Path {
  const odom = event.message;
  const now = event.receiveTime.sec + event.receiveTime.nsec * 1e-9;
  if (now < last) {
    poses.length = 0;
  }
  last = now;
  const position = odom.pose.pose.position;
  const previous = poses[poses.length - 1];
  if (previous === undefined || Math.hypot(position.x - previous.pose.position.x,
                                           position.y - previous.pose.position.y) >= SPACING) {
    poses.push({ header: odom.header, pose: odom.pose.pose });
  }
  return { header: odom.header, poses };
}
"""

BOUNDS_SCRIPT = """\
// The bounds of the run's parameter file ({config}), with each /lmpc_status, for the plots.
import {{ Input }} from "./types";

export const inputs = ["/lmpc_status"];
export const output = "/studio_script/wmr_bounds";

type Bounds = {{
  v_max: number;
  v_min: number;
  omega_max: number;
  omega_min: number;
  torque_max: number;
  torque_min: number;
}};

export default function script(_event: Input<"/lmpc_status">): Bounds {{
  return {{
    v_max: {v_max!r},
    v_min: {v_min!r},
    omega_max: {omega_max!r},
    omega_min: {omega_min!r},
    torque_max: {torque_max!r},
    torque_min: {torque_min!r},
  }};
}}
"""


def _status_path(field):
    from ..interfaces import LMPC_STATUS_FIELDS
    return f'/lmpc_status.data[{LMPC_STATUS_FIELDS.index(field)}]'


def _series(value, label, color=None, thin=False):
    series = {'value': value, 'enabled': True, 'timestampMethod': 'receiveTime',
              'label': label}
    if color:
        series['color'] = color
    if thin:
        series['lineSize'] = 1
    return series


def _plot(title, series, unit):
    return {'foxglovePanelTitle': f'{title} [{unit}]' if unit else title, 'paths': series,
            'showXAxisLabels': True, 'showYAxisLabels': True, 'showLegend': True,
            'legendDisplay': 'floating', 'showPlotValuesInLegend': True, 'isSynced': True,
            'xAxisVal': 'timestamp', 'sidebarDimension': 240}


def _path_settings(color, width):
    return {'visible': True, 'type': 'line', 'lineWidth': width, 'gradient': [color, color]}


def _top_view():
    return {
        'foxglovePanelTitle': 'Top view (odom)',
        'cameraState': {'perspective': False, 'distance': 9.0, 'phi': 0.0,
                        'thetaOffset': 90.0, 'target': [0.0, 0.0, 0.0],
                        'targetOffset': [0.0, 0.0, 0.0], 'targetOrientation': [0, 0, 0, 1],
                        'fovy': 45.0, 'near': 0.01, 'far': 5000.0},
        'followMode': 'follow-none', 'followTf': 'odom', 'scene': {}, 'transforms': {},
        'topics': {
            '/reference_path': _path_settings(COLORS['reference'], 0.02),
            '/trajectory': _path_settings(COLORS['trajectory'], 0.02),
            '/predicted_path': _path_settings(COLORS['predicted'], 0.04),
            SCRIPT_PREFIX + 'robot_path': _path_settings(COLORS['robot'], 0.03),
            '/odom': {'visible': True, 'type': 'arrow', 'arrowScale': [0.4, 0.08, 0.08],
                      'color': COLORS['robot'], 'showCovariance': False},
        },
        'layers': {'grid': {'visible': True, 'layerId': 'foxglove.Grid', 'frameId': 'odom',
                            'size': 10, 'divisions': 10, 'lineWidth': 1,
                            'color': '#24242455', 'position': [0, 0, 0],
                            'rotation': [0, 0, 0], 'order': 1}},
        'publish': {'type': 'point', 'poseTopic': '/move_base_simple/goal',
                    'pointTopic': '/clicked_point', 'poseEstimateTopic': '/initialpose',
                    'poseEstimateXDeviation': 0.5, 'poseEstimateYDeviation': 0.5,
                    'poseEstimateThetaDeviation': 0.26179939},
        'imageMode': {},
    }


def _bounded(title, actual, command, smoothed, bound, unit):
    bounds = SCRIPT_PREFIX + 'wmr_bounds.'
    return _plot(title, [
        _series(actual, 'odometry', COLORS['robot']),
        _series(command, 'desired (LMPC)', COLORS['command']),
        _series(smoothed, 'smoothed command', COLORS['smoothed']),
        _series(bounds + bound + '_max', 'bound', COLORS['bound'], thin=True),
        _series(bounds + bound + '_min', '-bound', COLORS['bound'], thin=True)], unit)


def _split(first, second, direction, percent):
    return {'first': first, 'second': second, 'direction': direction,
            'splitPercentage': percent}


def make_layout(config_path=DEFAULT_CONFIG):
    """The layout (a dict, Foxglove's layout JSON) for the bounds of ``config_path``."""
    config = load_experiment_config(config_path)
    lmpc, limit = config.motion.lmpc, config.force.torque_limit
    bounds = BOUNDS_SCRIPT.format(
        config=os.path.basename(config_path), v_max=lmpc.v_max, v_min=-lmpc.v_max,
        omega_max=lmpc.omega_max, omega_min=-lmpc.omega_max, torque_max=limit,
        torque_min=-limit)
    panels = {
        '3D!top': _top_view(),
        'Plot!position_error': _plot('Position error (reference - robot)', [
            _series(_status_path('e_x'), 'e_x'), _series(_status_path('e_y'), 'e_y')], 'm'),
        'Plot!heading_error': _plot('Heading error', [
            _series(_status_path('e_theta'), 'e_theta')], 'rad'),
        'Plot!v': _bounded('Linear velocity v', '/odom.twist.twist.linear.x',
                           '/desired_velocity.twist.linear.x',
                           '/smoothed_command.twist.linear.x', 'v', 'm/s'),
        'Plot!omega': _bounded('Angular velocity omega', '/odom.twist.twist.angular.z',
                               '/desired_velocity.twist.angular.z',
                               '/smoothed_command.twist.angular.z', 'omega', 'rad/s'),
        'Plot!torques': _plot('Wheel torques', [
            _series('/wheel_torques.effort[0]', 'left', COLORS['robot']),
            _series('/wheel_torques.effort[1]', 'right', COLORS['command']),
            _series(SCRIPT_PREFIX + 'wmr_bounds.torque_max', 'limit', COLORS['bound'], True),
            _series(SCRIPT_PREFIX + 'wmr_bounds.torque_min', '-limit', COLORS['bound'],
                    True)], 'N m'),
        'Plot!eso_linear': _plot('ESO: linear disturbance', [
            _series('/disturbance_estimate.accel.linear.x', 'estimate', COLORS['estimate']),
            _series('/disturbance.accel.linear.x', 'true', COLORS['true'])], 'm/s^2'),
        'Plot!eso_angular': _plot('ESO: angular disturbance', [
            _series('/disturbance_estimate.accel.angular.z', 'estimate', COLORS['estimate']),
            _series('/disturbance.accel.angular.z', 'true', COLORS['true'])], 'rad/s^2'),
        'Plot!solver': _plot('Solver activations', [
            _series(_status_path('solved'), 'solved (1) / stored plan (0)'),
            _series(_status_path('reason_code'), 'reason code')], ''),
        'DiagnosticSummary!diagnostics': {'foxglovePanelTitle': 'Diagnostics',
                                          'topicToRender': '/diagnostics', 'pinnedIds': [],
                                          'hardwareIdFilter': '', 'sortByLevel': True},
    }
    plots = _split(
        _split(_split('Plot!position_error', 'Plot!heading_error', 'row', 50),
               _split('Plot!v', 'Plot!omega', 'row', 50), 'column', 50),
        _split(_split('Plot!torques', 'Plot!solver', 'row', 50),
               _split('Plot!eso_linear', 'Plot!eso_angular', 'row', 50), 'column', 50),
        'column', 50)
    return {
        'configById': panels,
        'globalVariables': {},
        'userNodes': {
            'robot_path': {'name': 'robot_path', 'sourceCode': ROBOT_PATH_SCRIPT},
            'wmr_bounds': {'name': 'wmr_bounds', 'sourceCode': bounds},
        },
        'playbackConfig': {'speed': 1.0},
        'layout': _split(_split('3D!top', 'DiagnosticSummary!diagnostics', 'column', 72),
                         plots, 'row', 40),
    }


def layout_topics(layout):
    """The recorded topics a layout reads: its panels' topics, with a user script's output
    replaced by the script's inputs."""
    inputs = {}
    for node in layout.get('userNodes', {}).values():
        code = node['sourceCode']
        output = re.search(r'export const output = "([^"]+)"', code).group(1)
        listed = re.search(r'export const inputs = \[([^\]]*)\]', code).group(1)
        inputs[output] = set(re.findall(r'"([^"]+)"', listed))
    used = set()
    for panel in layout['configById'].values():
        names = set(panel.get('topics', {}))
        names |= {re.match(r'(/[^.\[]+)', s['value']).group(1)
                  for s in panel.get('paths', [])}
        if 'topicToRender' in panel:
            names.add(panel['topicToRender'])
        for name in names:
            used |= inputs.get(name, {name})
    return used


def main(argv=None):
    """Print the layout, or write it (``--write [FILE]``)."""
    parser = argparse.ArgumentParser(prog='python -m wmr_dualloop.live.layout',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('--config', default=DEFAULT_CONFIG,
                        help='parameter file whose bounds the plots draw')
    parser.add_argument('--write', nargs='?', const=LAYOUT_PATH, metavar='FILE',
                        help='write the layout (default: the shipped file)')
    args = parser.parse_args(argv)
    text = json.dumps(make_layout(args.config), indent=2) + '\n'
    if args.write:
        with open(args.write, 'w', encoding='utf-8') as stream:
            stream.write(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
