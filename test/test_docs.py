"""The README documents every parameter and quotes the tables the code generates."""

import os

from wmr_dualloop.core.config import NODE_CONFIGS, SHARED_SECTIONS, parameter_specs
from wmr_dualloop.tools.parameter_table import markdown

README = os.path.join(os.path.dirname(__file__), '..', 'README.md')


def test_readme_holds_the_generated_parameter_tables():
    with open(README, encoding='utf-8') as stream:
        text = stream.read()
    assert markdown() in text, 'regenerate: python -m wmr_dualloop.tools.parameter_table'
    names = [name for cls in NODE_CONFIGS.values() for name, _, _ in parameter_specs(cls)]
    names += [name for section, cls in SHARED_SECTIONS.items()
              for name, _, _ in parameter_specs(cls, f'{section}.')]
    missing = [name for name in names if f'`{name}`' not in text]
    assert not missing
