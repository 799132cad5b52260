"""The defaults the tools share: the package's parameter file from any working directory, one
run duration."""

import importlib
import os
import subprocess
import sys

import pytest

from wmr_dualloop.tools import options
from wmr_dualloop.tools.graph import RunSettings

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
TOOLS = ('bench', 'campaign_bench', 'link_study', 'condition_study', 'baselines')


def test_the_default_parameter_file_is_the_packages_from_any_working_directory(tmp_path):
    code = ('from wmr_dualloop.tools.options import paper_config; import os; '
            'print(os.path.abspath(paper_config()))')
    found = subprocess.run([sys.executable, '-c', code], cwd=tmp_path, capture_output=True,
                           text=True, env=dict(os.environ, PYTHONPATH=REPO), timeout=60)
    assert found.returncode == 0, found.stderr
    assert found.stdout.strip() == os.path.join(REPO, 'config', 'paper.yaml')


def test_an_installed_package_takes_it_from_its_share_directory(tmp_path, monkeypatch):
    # An install without the source tree: the ament index of the prefix names the package.
    (tmp_path / 'share/ament_index/resource_index/packages').mkdir(parents=True)
    (tmp_path / 'share/ament_index/resource_index/packages/wmr_dualloop').write_text('')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    tree = os.path.join(REPO, 'config', 'paper.yaml')
    real_isfile = os.path.isfile
    monkeypatch.setattr(os.path, 'isfile', lambda path: path != tree and real_isfile(path))
    assert options.paper_config() == str(tmp_path / 'share/wmr_dualloop/config/paper.yaml')


@pytest.mark.parametrize('tool', TOOLS)
def test_the_tools_default_to_it_and_to_one_duration(tool, capsys):
    module = importlib.import_module(f'wmr_dualloop.tools.{tool}')
    with pytest.raises(SystemExit):
        module.main(['--help'])
    shown = capsys.readouterr().out
    assert "default: the package's config/paper.yaml" in ' '.join(shown.split())
    assert f'default: {options.DURATION:g}' in shown


def test_the_launchers_run_settings_default_to_the_same_duration():
    assert RunSettings().duration == options.DURATION == 60.0
