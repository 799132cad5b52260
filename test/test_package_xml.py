"""package.xml declares every ROS package the code needs, so rosdep and colcon install them.

A ROS package is a top-level module the code imports that is an interface package (imported
as ``X.msg``, ``X.srv`` or ``X.action``) or that the ament index lists (``rclpy``), or the
package of a topic type in :data:`wmr_dualloop.interfaces.TOPICS` (the recorder and the
trace builder load those by name)."""

import ast
import os
import pathlib
import sys
import xml.etree.ElementTree as ElementTree

from wmr_dualloop.interfaces import TOPICS

REPO = pathlib.Path(__file__).resolve().parent.parent
INTERFACE_NAMESPACES = ('msg', 'srv', 'action')


def _imported_modules():
    """Every absolute module name imported anywhere in the package -> the files importing it."""
    imported = {}
    for path in (REPO / 'wmr_dualloop').rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                imported.setdefault(name, set()).add(path.relative_to(REPO).as_posix())
    return imported


def _ament_indexed(package):
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return any(os.path.isfile(os.path.join(prefix, 'share', 'ament_index', 'resource_index',
                                           'packages', package))
               for prefix in prefixes + [sys.prefix])


def _ros_packages_used():
    used = {}
    for module, files in _imported_modules().items():
        top, _, rest = module.partition('.')
        if top == 'wmr_dualloop':
            continue
        if rest.split('.')[0] in INTERFACE_NAMESPACES or _ament_indexed(top):
            used.setdefault(top, set()).update(files)
    for topic in TOPICS.values():
        used.setdefault(topic.type.split('/')[0], set()).add('wmr_dualloop/interfaces.py')
    return used


def _declared_runtime_depends():
    root = ElementTree.parse(REPO / 'package.xml').getroot()
    return {element.text.strip() for tag in ('depend', 'exec_depend')
            for element in root.iter(tag)}


def test_the_scan_finds_the_ros_packages_the_nodes_import():
    # The scan itself: these are imported at the top of the nodes and must be found, or the
    # test below would pass on an empty set.
    used = _ros_packages_used()
    assert {'rclpy', 'std_msgs', 'std_srvs', 'nav_msgs', 'geometry_msgs'} <= set(used)
    assert 'wmr_dualloop/nodes/lmpc_node.py' in used['std_srvs']


def test_package_xml_declares_every_ros_package_the_code_uses():
    missing = {package: sorted(files) for package, files in _ros_packages_used().items()
               if package not in _declared_runtime_depends()}
    assert not missing, f'package.xml lacks an exec_depend on: {missing}'
