"""The node executables' entry point: stop signals caught from the process's first instant.

    python -m wmr_dualloop.nodes.executable lmpc_node --ros-args ...   # what ros2 run runs
    lmpc_node --ros-args ...                                          # the console script

A node module imports rclpy, numpy and scipy (about a second) before its ``main`` can set up
anything; Ctrl-C in that second printed a KeyboardInterrupt traceback. This module imports
only the standard library and :mod:`wmr_dualloop.nodes` (which imports no more) before it
installs :class:`~wmr_dualloop.nodes.StopSignals`, then imports the node and runs its
``main``: SIGINT or SIGTERM at any moment exits with status 0 and no traceback. The node is
the script's name when it ends in ``_node`` (a console script), else the first argument.
"""

import importlib
import os
import sys

from . import Interrupted, stop_signals


def main(argv=None):
    """Run the node named by ``argv`` (default ``sys.argv``); its exit status."""
    argv = list(sys.argv if argv is None else argv)
    signals = stop_signals()
    try:
        name = os.path.basename(argv[0])
        if not name.endswith('_node'):
            name = argv[1] if len(argv) > 1 else ''
            argv = argv[:1] + argv[2:]
        try:
            module = importlib.import_module(f'{__package__}.{name}')
        except ModuleNotFoundError as exc:
            if exc.name != f'{__package__}.{name}':
                raise
            module = None
        if not name.endswith('_node') or not hasattr(module, 'main'):
            sys.stderr.write(f'no node executable {name!r} in {__package__}\n')
            return 2
        sys.argv = argv
        return module.main(argv)
    except Interrupted:
        return 0
    except Exception:
        # Interrupted inside a C extension's initialisation, the import machinery reports an
        # ImportError instead: a failure after a stop signal is the stop's.
        if signals.received:
            return 0
        raise


if __name__ == '__main__':
    sys.exit(main())
