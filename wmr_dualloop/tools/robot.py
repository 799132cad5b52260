"""``wmr-robot``: the figures of an MJCF robot the controllers' model needs.

    wmr-robot describe FILE.xml [--json] [--base-body base_link]
                      [--wheel-joints left_wheel_joint right_wheel_joint]

Prints what :func:`~wmr_dualloop.core.robot_model.describe` computes with MuJoCo: the rolling
mass (body mass plus the wheels' spin inertia over r^2) and the yaw inertia about the axle
centre (``model.mass``, ``model.inertia`` of a parameter file), wheel radius and half track
(``model.wheel_radius``, ``model.half_track``), the body mass, the centre of mass in
base_link, and the smallest equal wheel torque at which the robot's wheels slip or it tips
(a bound for ``torque_limit``). Exit status 2 for a file it refuses, with one line saying why.
"""

import argparse
import json
import sys

from ..core.errors import WmrError
from ..core.robot_model import MujocoConfig, describe

ROWS = (('mass', 'rolling mass m [kg]'), ('inertia', 'yaw inertia J about the axle centre '
                                                     '[kg m^2]'),
        ('wheel_radius', 'wheel radius r [m]'), ('half_track', 'half track R [m]'),
        ('body_mass', 'body mass [kg]'), ('centre_of_mass', 'centre of mass in base_link [m]'),
        ('limit_torque', 'wheel torque at which it slips or tips [N m]'),
        ('limit', 'what happens first'), ('contacts', 'floor contacts at rest'))


def main(argv=None):
    """Entry point of ``wmr-robot``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest='command', required=True)
    show = commands.add_parser('describe', help='the model figures of an MJCF robot')
    show.add_argument('model', metavar='FILE.xml', help='MJCF file')
    show.add_argument('--json', action='store_true', help='print them as JSON')
    defaults = MujocoConfig()
    show.add_argument('--base-body', default=defaults.base_body, help='the base_link body')
    show.add_argument('--wheel-joints', nargs=2, default=list(defaults.wheel_joints),
                      metavar=('FIRST', 'SECOND'),
                      help='the driven wheel joints, the one turning toward +omega first')
    args = parser.parse_args(argv)
    try:
        figures = describe(MujocoConfig(model=args.model, base_body=args.base_body,
                                        wheel_joints=tuple(args.wheel_joints)))
    except WmrError as exc:
        print(f'wmr-robot: {exc}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    width = max(len(text) for _, text in ROWS) + 2
    print(f'{figures["model"]}')
    for key, text in ROWS:
        value = figures[key]
        shown = ', '.join(f'{v:.6g}' for v in value) if isinstance(value, list) else \
            f'{value:.10g}' if isinstance(value, float) else str(value)
        print(f'  {text.ljust(width)}{shown}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
