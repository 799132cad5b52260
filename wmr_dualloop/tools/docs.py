"""``make docs``: the generated parts of README.md and docs/*.md, written from the code.

    python -m wmr_dualloop.tools.docs [--check]

Each part sits in its page between ``<!-- generated: NAME (make docs) -->`` and
``<!-- end: NAME -->``; the text around the markers is written by hand and left alone.
``--check`` writes nothing and exits 1 naming every stale part (``test/test_docs.py`` does
the same check). The parts (:data:`PARTS`):

- ``graph`` (README.md): a mermaid flowchart of the nodes and their topics. The edges are the
  publishers and subscriptions that the node classes create when they are built in-process as
  ``wmr-launch`` starts them (its node list, parameters and remappings), for the paper's
  graph (solid) and for each option of :data:`VARIANTS` (dotted: what the option adds);
- ``topics`` (docs/ros-graph.md): every topic of :data:`~wmr_dualloop.interfaces.TOPICS`
  with its type, the QoS profile of its kind (:func:`wmr_dualloop.nodes.qos`), the nodes that
  publish and subscribe it (the same endpoints) and its content;
- ``status`` (docs/ros-graph.md): the fields of ``lmpc_status`` and ``plant_status`` and the
  reason codes;
- ``parameters`` (docs/ros-graph.md): one table per shared section and per node, from the
  specs that validate the YAML and declare the ROS parameters
  (:data:`~wmr_dualloop.nodes.parameters.NODE_SECTIONS`);
- ``fault-cases`` (docs/faults.md): the cases ``wmr-fault-study`` runs.

Building the nodes needs rclpy: each graph gets a fresh Context on a domain id of its own with
localhost discovery, and the nodes are destroyed without spinning.
"""

import argparse
import functools
import importlib
import inspect
import os
import re
import sys
import time

from ..core.config import SHARED_SECTIONS, load_experiment_config, parameter_specs
from ..interfaces import LMPC_STATUS_FIELDS, PLANT_STATUS_FIELDS, REASON_CODES, TOPICS
from ..recording import GRAPH_TOPICS

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), '..', '..'))
CONFIG = os.path.join(ROOT, 'config', 'paper.yaml')

# (the parameter that adds endpoints, configuration overrides as wmr-launch's options make
# them, parameters over the launcher's)
VARIANTS = (
    ('', {}, {}),
    ('`link.*`', {'link': {'link.delay': 0.1}}, {}),
    ('`robot: velocity`', {'plant_sim': {'robot': 'velocity'}}, {}),
    ('`trajectory.name: topic`', {}, {'lmpc': {'trajectory.name': 'topic'}}),
    ('`output: effort_array`', {}, {'force_controller': {'output': 'effort_array'}}),
    ('`publish_joint_states: true`', {}, {'plant_sim': {'publish_joint_states': True}}),
    ('`velocity_source: joint_states`', {},
     {'force_controller': {'velocity_source': 'joint_states'}}),
)
OBSERVERS = ('recorder', 'foxglove_bridge')   # subscribe every topic of TOPICS
_IGNORED = ('/parameter_events', '/rosout')  # rclpy's own endpoints


def _relative(name):
    return name if name in TOPICS else name.lstrip('/')


def _node_class(module_name, node_name):
    module = importlib.import_module(f'wmr_dualloop.nodes.{module_name}')
    return next(cls for _, cls in inspect.getmembers(module, inspect.isclass)
                if cls.__module__ == module.__name__
                and getattr(cls, 'NODE_NAME', None) == node_name)


def _domain_id():
    return 1 + (os.getpid() * 11 + int(time.time() * 1000)) % 230


def graph_endpoints(overrides, parameters):
    """``[(node, 'pub' | 'sub', topic)]``, nodes in start order, of the graph that
    ``wmr-launch --config config/paper.yaml`` starts with the options that make
    ``overrides``: its nodes (:mod:`.graph`) built in-process with the launcher's parameters
    and remappings, ``parameters`` (node -> values) set over them."""
    import rclpy
    from rclpy.context import Context

    from ..nodes.parameters import overrides_from_file
    from . import graph
    config = load_experiment_config(CONFIG, overrides)
    nodes = graph.graph_nodes(config)
    sections = graph.node_overrides(graph.RunSettings(), config, overrides, nodes)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    context = Context()
    rclpy.init(context=context, domain_id=_domain_id(),
               args=['--ros-args', '--log-level', 'warn'])
    endpoints = []
    try:
        for name in nodes:
            values = dict(sections[f'/**/{name}']['ros__parameters'])
            values.update(parameters.get(name, {}))
            remaps = graph.node_remaps(name, nodes, config)
            node = _node_class(graph.MODULES[name], name)(
                context=context, parameter_overrides=overrides_from_file(CONFIG, name, values),
                cli_args=['--ros-args', *remaps] if remaps else None)
            try:
                for kind, handles in (('pub', node.publishers), ('sub', node.subscriptions)):
                    endpoints += sorted((name, kind, _relative(h.topic_name)) for h in handles
                                        if h.topic_name not in _IGNORED)
            finally:
                node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return endpoints


@functools.lru_cache(maxsize=None)
def endpoint_options():
    """``{(node, kind, topic): the VARIANTS index that first has it}``: 0 for the paper's
    graph; topics nobody publishes and the registry does not know (a remapping's dead end)
    left out."""
    first = {}
    for index, (_, overrides, parameters) in enumerate(VARIANTS):
        for endpoint in graph_endpoints(overrides, parameters):
            first.setdefault(endpoint, index)
    published = {topic for _, kind, topic in first if kind == 'pub'}
    return {e: i for e, i in first.items() if e[2] in published or e[2] in TOPICS}


# -- the README's diagram ------------------------------------------------------------------

def _id(prefix, name):
    return prefix + re.sub(r'\W', '_', name.strip('/'))


def graph_diagram():
    """The mermaid flowchart of the nodes and topics, and its legend."""
    endpoints = endpoint_options()
    nodes = list(dict.fromkeys(node for node, _, _ in endpoints))
    topics = [t for t in TOPICS if any(e[2] == t for e in endpoints)]
    subscribed = {t for _, kind, t in endpoints if kind == 'sub'}
    # Topics only the observers read share one box per set of publishers (and option).
    first = {t: min(i for e, i in endpoints.items() if e[2] == t) for t in topics}
    first_node = {n: min(i for e, i in endpoints.items() if e[0] == n) for n in nodes}
    boxes = {}
    for topic in topics:
        key = topic if topic in subscribed else (first[topic], tuple(sorted(
            n for n, kind, t in endpoints if kind == 'pub' and t == topic)))
        boxes.setdefault(key, []).append(topic)
    box_id = {topic: _id('t_', names[0]) for names in boxes.values() for topic in names}
    lines = ['```mermaid', 'flowchart LR',
             '    classDef rosnode fill:#dbeafe,stroke:#1e40af,stroke-width:2px',
             '    classDef option fill:#f3f4f6,stroke:#6b7280,stroke-dasharray:4 3']
    for node in nodes + list(OBSERVERS):
        optional = node in OBSERVERS or first_node[node]
        lines.append(f'    {_id("n_", node)}(["{node}"]):::'
                     + ('option' if optional else 'rosnode'))
    lines.append('    subgraph topics ["topics (all recorded and served)"]')
    for names in boxes.values():
        optional = first[names[0]]
        lines.append(f'        {box_id[names[0]]}["{"<br>".join(names)}"]'
                     + (':::option' if optional else ''))
    lines.append('    end')
    edges = {}
    for (node, kind, topic), index in endpoints.items():
        pair = ((_id('n_', node), box_id[topic]) if kind == 'pub'
                else (box_id[topic], _id('n_', node)))
        edges[pair] = min(index, edges.get(pair, index))
    for (source, target), index in sorted(edges.items(), key=lambda item: item[1]):
        lines.append(f'    {source} {"-.->" if index else "-->"} {target}')
    for node in OBSERVERS:
        lines.append(f'    topics -.-> {_id("n_", node)}')
    lines.append('```')
    lines.append('')
    added = []
    for index, (tag, _, _) in enumerate(VARIANTS[1:], 1):
        new = [f'node `{n}`' for n in nodes if first_node[n] == index]
        new += [f'`{t}`' for t in topics if first[t] == index]
        new = new or [f'`{n}` {"publishes" if k == "pub" else "subscribes"} `{t}`'
                      for (n, k, t), i in endpoints.items() if i == index]
        added.append(f'{tag}: {", ".join(new)}')
    lines.append('Solid: the paper\'s graph (`make demo`). Dotted: what a parameter adds ('
                 + '; '.join(added) + '), and the nodes `' + '` and `'.join(OBSERVERS)
                 + '` (`wmr-launch --record`, `--foxglove`), which take every topic.')
    return '\n'.join(lines) + '\n'


# -- docs/ros-graph.md ---------------------------------------------------------------------

def _qos_text(kind):
    from ..nodes import qos
    profile = qos(kind)
    words = [profile.reliability.name.lower().replace('_', ' '),
             profile.durability.name.lower().replace('_', ' '),
             f'{profile.history.name.lower().replace("_", " ")} {profile.depth}']
    return f'{kind}: ' + ', '.join(words)


def _who(topic, kind):
    """The nodes with an endpoint of ``kind`` on ``topic``, each with the option that adds
    it when the node is in the paper's graph without it."""
    endpoints = endpoint_options()
    default = {e[0] for e, i in endpoints.items() if i == 0}
    return [f'{node} ({VARIANTS[index][0]})' if index and node in default else node
            for (node, k, t), index in endpoints.items() if k == kind and t == topic]


def topic_table():
    """Every topic: type, QoS, publishers, subscribers, content."""
    lines = ['| topic | type | QoS | published by | subscribed by | content |',
             '| --- | --- | --- | --- | --- | --- |']
    for topic in TOPICS.values():
        publishers = '; '.join(_who(topic.name, 'pub')) or topic.publisher
        subscribers = '; '.join(_who(topic.name, 'sub')
                                + (list(OBSERVERS) if topic.name in GRAPH_TOPICS else []))
        lines.append(f'| `{topic.name}` | {topic.type.replace("/msg/", "/")} | '
                     f'{_qos_text(topic.qos)} | {publishers} | {subscribers} | '
                     f'{topic.content} |')
    return '\n'.join(lines) + '\n'


def status_fields():
    """The columns of the two status topics and the reason codes."""
    def listed(fields):
        return ', '.join(f'{i} `{name}`' for i, name in enumerate(fields))
    codes = ', '.join(f'{code} `{name}`' for name, code in REASON_CODES.items())
    return (f'- `lmpc_status` (one row per outer step): {listed(LMPC_STATUS_FIELDS)};\n'
            f'- `reason_code`: {codes};\n'
            f'- `plant_status` (one row per answered odometry): '
            f'{listed(PLANT_STATUS_FIELDS)}.\n')


def _value(value):
    if isinstance(value, tuple):
        return '[' + ', '.join(v if isinstance(v, str) else f'{v:g}' for v in value) + ']'
    if isinstance(value, float):
        return f'{value:g}'
    return str(value).lower() if isinstance(value, bool) else str(value)


def parameter_rows(config, prefix=''):
    """``(name, default, allowed, live, description)`` for each leaf of ``config``."""
    for name, value, spec in parameter_specs(config, prefix):
        typed = spec.kind not in (bool, str) or spec.choices
        allowed = spec.allowed() if typed else spec.kind.__name__
        yield name, _value(value), allowed, 'yes' if spec.live else 'no', spec.doc


def _parameter_table(title, configs):
    lines = [f'#### {title}', '', '| parameter | default | allowed | live | meaning |',
             '| --- | --- | --- | --- | --- |']
    for cls, prefix in configs:
        for name, value, allowed, live, doc in parameter_rows(cls, prefix):
            lines.append(f'| `{name}` | {value} | {allowed} | {live} | {doc} |')
    return lines + ['']


def parameter_tables():
    """One table per shared section (with the nodes that read it), then one per node."""
    from ..nodes.parameters import NODE_SECTIONS
    lines = []
    for section, cls in SHARED_SECTIONS.items():
        readers = [node for node, parts in NODE_SECTIONS.items() if section in parts]
        lines += _parameter_table(f'`/**`: `{section}.*` (read by {", ".join(readers)})',
                                  [(cls, f'{section}.')])
    for node, parts in NODE_SECTIONS.items():
        own = [(cls, prefix) for key, (prefix, cls) in parts.items()
               if key in ('own', 'node')]
        lines += _parameter_table(f'`/**/{node}`', own)
    return '\n'.join(lines)


# -- docs/faults.md ------------------------------------------------------------------------

def fault_cases():
    """The cases of ``wmr-fault-study``."""
    from .fault_cases import CASES
    lines = ['| case | fault | mode |', '| --- | --- | --- |']
    lines += [f'| `{c.name}` | {c.fault} | {c.mode} |' for c in CASES]
    lines.append('| `bad-parameter` | an unknown key, a value out of range, a wrong type in the '
                 'parameter file | - |')
    return '\n'.join(lines) + '\n'


PARTS = {
    'README.md': {'graph': graph_diagram},
    'docs/ros-graph.md': {'topics': topic_table, 'status': status_fields,
                          'parameters': parameter_tables},
    'docs/faults.md': {'fault-cases': fault_cases},
}
"""page (relative to the repository) -> {part name: function returning its text}."""


def markers(name):
    """The opening and closing marker lines of part ``name``."""
    return (f'<!-- generated: {name} (make docs) -->\n', f'<!-- end: {name} -->\n')


def split(text, name):
    """``(head, body, tail)`` of ``text`` around part ``name``; ValueError when its markers
    are missing."""
    begin, end = markers(name)
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f'expected one pair of markers {begin.strip()} ... {end.strip()}')
    head, rest = text.split(begin)
    body, tail = rest.split(end)
    return head + begin, body, end + tail


def regenerate(root=ROOT, write=True):
    """Generate every part; write the pages when ``write``. Return the stale
    ``page: part`` names (those that differed before)."""
    stale = []
    for page, parts in PARTS.items():
        path = os.path.join(root, page)
        with open(path, encoding='utf-8') as stream:
            text = original = stream.read()
        for name, make in parts.items():
            try:
                head, body, tail = split(text, name)
            except ValueError as exc:
                raise ValueError(f'{page}: {exc}') from None
            generated = make()
            if body != generated:
                stale.append(f'{page}: {name}')
                text = head + generated + tail
        if write and text != original:
            with open(path, 'w', encoding='utf-8') as stream:
                stream.write(text)
    return stale


def main(argv=None):
    """Entry point: regenerate (or ``--check``) the generated parts."""
    parser = argparse.ArgumentParser(prog='python -m wmr_dualloop.tools.docs',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--check', action='store_true',
                        help='write nothing; exit 1 when a part is stale')
    args = parser.parse_args(argv)
    try:
        stale = regenerate(write=not args.check)
    except ValueError as exc:
        print(f'{parser.prog}: {exc}', file=sys.stderr)
        return 2
    for name in stale:
        print(f'{"stale" if args.check else "regenerated"}: {name}')
    return 1 if args.check and stale else 0


if __name__ == '__main__':
    sys.exit(main())
