"""The core's modules import one another without a cycle, and each imports on its own."""

import ast
import os
import pathlib
import subprocess
import sys

CORE = pathlib.Path(__file__).resolve().parent.parent / 'wmr_dualloop' / 'core'
MODULES = sorted(path.stem for path in CORE.glob('*.py') if path.stem != '__init__')

# Each module imported first in a process of its own: forked from one that holds only the
# third-party libraries (cheaper than an interpreter per module), so a cycle that only a
# function-local import hides, or an import order that only works after another module, fails.
FRESH_IMPORTS = '''
import os, sys, traceback
import numpy, scipy.interpolate
failed = []
for name in sys.argv[1:]:
    pid = os.fork()
    if pid == 0:
        try:
            __import__('wmr_dualloop.core.' + name)
        except BaseException:
            traceback.print_exc()
            os._exit(1)
        os._exit(0)
    if os.waitpid(pid, 0)[1] != 0:
        failed.append(name)
print(' '.join(failed))
'''


def core_imports(name):
    """The core modules ``core/<name>.py`` imports, anywhere in it (functions included)."""
    path = CORE / f'{name}.py'
    imported = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            imported |= {node.module.split('.')[0]} if node.module else \
                {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            imported |= _absolute(node.module)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                imported |= _absolute(alias.name)
    return imported & set(MODULES)


def _absolute(module):
    parts = module.split('.')
    return {parts[2]} if parts[:2] == ['wmr_dualloop', 'core'] and len(parts) > 2 else set()


def find_cycle(graph):
    """A list of nodes forming a cycle of ``graph`` (node -> successors), or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = 'open'
        stack.append(node)
        for successor in sorted(graph[node]):
            if state.get(successor) == 'open':
                return stack[stack.index(successor):] + [successor]
            if successor not in state:
                cycle = visit(successor)
                if cycle:
                    return cycle
        state[node] = 'done'
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def test_find_cycle_finds_a_cycle_and_only_a_cycle():
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': set()}) is None
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert find_cycle({'a': {'a'}}) == ['a', 'a']


def test_the_core_modules_import_one_another_without_a_cycle():
    graph = {name: core_imports(name) for name in MODULES}
    # The scan sees the imports: the simulation imports the trajectories and the plant.
    assert {'trajectories', 'plant'} <= graph['simulation']
    cycle = find_cycle(graph)
    assert cycle is None, 'import cycle in core/: ' + ' -> '.join(cycle)


def test_each_core_module_imports_first_in_a_fresh_process():
    env = dict(os.environ, PYTHONPATH=str(CORE.parent.parent))
    done = subprocess.run([sys.executable, '-c', FRESH_IMPORTS, *MODULES], env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [], done.stderr
