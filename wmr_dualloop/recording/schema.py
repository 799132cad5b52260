"""Message definitions and type hashes of installed ROS 2 message types, as rosbag2 stores them.

The schema of an MCAP channel in the ``ros2`` profile (encoding ``ros2msg``) is the *complete*
message definition that rosbag2's ``LocalMessageDefinitionSource::get_full_text`` builds from
the installed ``.msg`` files:

1. the raw text of ``share/<pkg>/msg/<Type>.msg`` of the root type;
2. for every dependency, in the order of a depth-first walk that visits the dependencies of
   each definition in sorted order and includes each dependency once: a newline, a line of 80
   ``=``, a line ``MSG: <dependency as written in the .msg, e.g. std_msgs/Header>`` and the raw
   text of that dependency, followed by its own dependencies.

Dependencies are the field types found by rosbag2's regular expression (the first word of a
line, minus an array suffix, when it is not a primitive type); a type without a package is
qualified with the package of the definition it appears in.

The official type hash (``RIHS01_...``) of a type is read from ``share/<pkg>/msg/<Type>.json``,
which ``rosidl_generator_type_description`` installs next to the ``.msg`` file.

Packages are found as ``ament_index`` finds them: under the prefixes of ``AMENT_PREFIX_PATH``
that hold ``share/ament_index/resource_index/packages/<pkg>``; when that variable is unset
(ROS installed from wheels into a virtual environment), under ``sys.prefix``.
"""

import functools
import json
import os
import re
import sys

from ..core.errors import WmrError

DELIMITER = '=' * 80 + '\n'
SCHEMA_ENCODING = 'ros2msg'

# rosbag2_cpp/local_message_definition_source.cpp: MSG_FIELD_TYPE_REGEX and PRIMITIVE_TYPES.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'})
_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_NAME})/(?:({_NAME})/)?({_NAME})$')


class SchemaError(WmrError, LookupError):
    """A message type name is malformed or its definition is not installed."""


def _prefixes():
    paths = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return paths or [sys.prefix]


def share_directory(package):
    """Return ``<prefix>/share/<package>`` of the first prefix whose index lists it."""
    for prefix in _prefixes():
        marker = os.path.join(prefix, 'share', 'ament_index', 'resource_index', 'packages',
                              package)
        if os.path.isfile(marker):
            return os.path.join(prefix, 'share', package)
    raise SchemaError(f'package {package!r} is not installed (searched {_prefixes()})')


def split_type_name(type_name):
    """Split ``nav_msgs/msg/Odometry`` or ``nav_msgs/Odometry`` into its three parts."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise SchemaError(f'message type {type_name!r}: expected package/msg/Type')
    package, namespace, name = match.groups()
    return package, namespace or 'msg', name


def _definition_file(type_name, extension):
    package, namespace, name = split_type_name(type_name)
    path = os.path.join(share_directory(package), namespace, name + extension)
    if not os.path.isfile(path):
        raise SchemaError(f'message type {type_name!r}: no {path}')
    return path


@functools.lru_cache(maxsize=None)
def _msg_text(type_name):
    with open(_definition_file(type_name, '.msg'), encoding='utf-8') as stream:
        return stream.read()


def dependencies(text, package):
    """Return the non-primitive field types of a ``.msg`` text, sorted.

    A type written without a package is qualified with ``package``.
    """
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


@functools.lru_cache(maxsize=None)
def message_definition(type_name):
    """Return the complete ``ros2msg`` definition of ``type_name`` (module docstring)."""
    seen = set()

    def append(name, depth):
        if depth <= 0:
            raise SchemaError(f'message type {type_name!r}: definitions nest too deeply')
        text = _msg_text(name)
        parts = [text]
        for dependency in dependencies(text, split_type_name(name)[0]):
            if dependency not in seen:
                seen.add(dependency)
                parts.append('\n' + DELIMITER + f'MSG: {dependency}\n')
                parts.append(append(dependency, depth - 1))
        return ''.join(parts)

    return append(type_name, 50)


@functools.lru_cache(maxsize=None)
def type_hash(type_name):
    """Return the official ``RIHS01_<sha256>`` hash of ``type_name`` (installed .json)."""
    package, namespace, name = split_type_name(type_name)
    path = _definition_file(type_name, '.json')
    with open(path, encoding='utf-8') as stream:
        hashes = json.load(stream)['type_hashes']
    full_name = f'{package}/{namespace}/{name}'
    for entry in hashes:
        if entry['type_name'] == full_name:
            return entry['hash_string']
    raise SchemaError(f'message type {type_name!r}: no hash of it in {path}')
