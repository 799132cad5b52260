"""Print the README's parameter tables (markdown) from the configuration dataclasses.

    python -m wmr_dualloop.tools.parameter_table [--update README.md]

One table per node section, generated from the same specs that validate the YAML and declare
the ROS parameters, so the documentation cannot drift from the code (a test checks the README
holds every name).
"""

import sys

from ..core.config import NODE_CONFIGS, SHARED_SECTIONS, parameter_specs


def _value(value):
    if isinstance(value, tuple):
        return '[' + ', '.join(f'{v:g}' for v in value) + ']'
    if isinstance(value, float):
        return f'{value:g}'
    return str(value).lower() if isinstance(value, bool) else str(value)


def rows(config, prefix=''):
    """``(name, default, allowed, live, description)`` for each leaf of ``config``."""
    for name, value, spec in parameter_specs(config, prefix):
        typed = spec.kind not in (bool, str) or spec.choices
        allowed = spec.allowed() if typed else spec.kind.__name__
        yield name, _value(value), allowed, 'yes' if spec.live else 'no', spec.doc


def markdown():
    """All tables as one markdown string."""
    parts = []
    sections = [('`/**` (shared by all nodes)', [(c, f'{n}.') for n, c in
                                                 SHARED_SECTIONS.items()])]
    sections += [(f'`/**/{node}`', [(cls, '')]) for node, cls in NODE_CONFIGS.items()]
    for title, configs in sections:
        parts.append(f'#### {title}\n')
        parts.append('| parameter | default | allowed | live | meaning |')
        parts.append('| --- | --- | --- | --- | --- |')
        for cls, prefix in configs:
            for name, value, allowed, live, doc in rows(cls, prefix):
                parts.append(f'| `{name}` | {value} | {allowed} | {live} | {doc} |')
        parts.append('')
    return '\n'.join(parts)


BEGIN, END = '<!-- parameters:begin -->\n', '<!-- parameters:end -->\n'


def update(path):
    """Replace the text between the BEGIN and END markers of ``path`` with the tables."""
    with open(path, encoding='utf-8') as stream:
        text = stream.read()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(head + BEGIN + markdown() + END + tail)


def main(argv=None):
    """Print the tables, or write them into a file with ``--update FILE``."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ['--update'] and len(argv) == 2:
        update(argv[1])
    else:
        sys.stdout.write(markdown())
    return 0


if __name__ == '__main__':
    sys.exit(main())
