"""The ROS arguments of a node process, read so that parameters behave as ROS users expect.

rcl merges the parameters of ``--params-file`` files and ``-p name:=value`` with a rule that
surprises: ``-p`` values go into the ``/**`` section, so a value of the same name in the
node's own section of a file (``/**/lmpc:``) wins over the command line. A node here instead
applies its ``-p`` values last (as ``parameter_overrides``, which rclpy applies over rcl's),
so ``--params-file config/paper.yaml -p trigger.kappa:=5.0`` runs with kappa 5.0.

The same reading refuses two mistakes rcl lets through: a ``-p`` name the node does not have,
and a parameter file whose section for this node (``/**/lmpc``, ``lmpc``, ``/robot1/lmpc``,
...) holds a name the node does not have (another node's, e.g. ``torque_limit`` under
``lmpc``, or a typo). The ``/**`` section may hold any parameter of the package's nodes, since
every node reads it.
"""

import yaml

from ..core.config import file_relative, flatten, section_node
from ..core.errors import ConfigError
from .parameters import ROS_PARAMETERS, ROS_PREFIXES, declared_names

# rcl's ROS-argument flags that take a value (rcl/arguments.h) besides -p and --params-file.
_VALUED = ('-r', '--remap', '--log-level', '--log-config-file', '-e', '--enclave')


def ros_arguments(argv):
    """``(params_files, params)`` of the ``--ros-args`` parts of ``argv``: the files in order,
    and ``{name: value}`` of ``-p`` / ``--param``, values read as YAML (as rcl does)."""
    files, params = [], {}
    inside = False
    items = iter(argv)
    for item in items:
        if item == '--ros-args':
            inside = True
        elif item == '--':
            inside = False
        elif inside and item in ('-p', '--param'):
            name, separator, text = next(items, '').partition(':=')
            if not separator or not name:
                raise ConfigError(f'-p {name}{separator}{text}: expected name:=value')
            params[name] = yaml.safe_load(text) if text.strip() else ''
        elif inside and item == '--params-file':
            files.append(next(items, ''))
        elif inside and item in _VALUED:
            next(items, None)
    return files, params


def _own(name):
    return name in ROS_PARAMETERS or name.startswith(ROS_PREFIXES)


def _document(path):
    """The mapping of sections of a parameter file; ConfigError when it cannot be read as one
    (missing, not YAML, not a mapping of sections: checked before rcl, whose refusal is a
    traceback)."""
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream) or {}
    except OSError as exc:
        raise ConfigError(f'parameter file {path}: cannot read it ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        problem = ' '.join(str(exc).split())
        raise ConfigError(f'parameter file {path}: not valid YAML ({problem})') from None
    if not isinstance(document, dict):
        raise ConfigError(f'parameter file {path}: expected a mapping of node sections')
    for key, body in document.items():
        if not isinstance(body, dict):
            raise ConfigError(f'parameter file {path}: section {key!r} is not a mapping')
    return document


def check_file_sections(path, node_name):
    """Raise ConfigError if the parameter file ``path`` cannot be read as one, or if its
    section for ``node_name`` holds a parameter that node does not declare."""
    mine = set(declared_names(node_name))
    for key, body in _document(path).items():
        if section_node(key) != node_name:
            continue
        names = flatten(body.get('ros__parameters') or {})
        stray = sorted(n for n in names if n not in mine and not _own(n))
        if stray:
            raise ConfigError(f'{path}: section {key!r} holds {", ".join(stray)}, not '
                              f'parameter(s) of {node_name}')


def command_line_overrides(argv, node_name):
    """The ``parameter_overrides`` (rclpy Parameters) that make ``-p`` win, after checking the
    parameter files' sections for ``node_name`` and that every ``-p`` name is the node's."""
    from rclpy.parameter import Parameter
    files, params = ros_arguments(argv)
    for path in files:
        check_file_sections(path, node_name)
    mine = set(declared_names(node_name))
    stray = sorted(n for n in params if n not in mine and not _own(n))
    if stray:
        raise ConfigError(f'-p {", ".join(stray)}: not parameter(s) of {node_name}')
    return [Parameter(name, value=value)
            for name, value in {**_file_relative(files, node_name), **params}.items()]


def _file_relative(files, node_name):
    """The file-relative paths (core.config.FILE_RELATIVE) the files set for ``node_name``
    (its sections and ``/**``), made absolute against their file's folder (rcl would hand
    them on as written); the last file wins."""
    paths = {}
    for path in files:
        for key, body in _document(path).items():
            if section_node(key) in ('shared', node_name) and isinstance(body, dict):
                paths.update(file_relative(flatten(body.get('ros__parameters') or {}), path))
    return paths
