"""The ``--link-*`` options shared by ``wmr-launch`` and ``wmr-experiment``.

Each sets one field of the force controller's link impairment
(:class:`~wmr_dualloop.core.link.LinkConfig`, parameters ``link.*``) over the parameter file;
an option not given leaves the file's value. The help texts are the parameters' descriptions.
"""

from ..core.config import parameter_specs
from ..core.link import LinkConfig

_METAVARS = {'seed': 'N', 'outage': ('START', 'END'), 'loss': 'P'}


def add_link_arguments(parser):
    """Add ``--link-delay``, ``--link-jitter``, ``--link-loss``, ``--link-seed`` and
    ``--link-outage START END`` to an argparse parser."""
    group = parser.add_argument_group(
        'link impairment into the inner loop (force_controller link.*; default: the file)')
    for name, _, spec in parameter_specs(LinkConfig):
        group.add_argument(f'--link-{name}', type=spec.kind, nargs=spec.length,
                           metavar=_METAVARS.get(name, 'S'), help=spec.doc)


def link_overrides(args):
    """``{'force_controller': {'link': {field: value}}}`` of the options given ({} if none),
    in the format of :func:`~wmr_dualloop.core.config.load_experiment_config`."""
    values = {name: getattr(args, f'link_{name}') for name, _, _ in parameter_specs(LinkConfig)
              if getattr(args, f'link_{name}') is not None}
    return {'force_controller': {'link': values}} if values else {}
