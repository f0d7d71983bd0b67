"""Lint test: flake8 configured like ROS 2's ament_flake8 (setup.cfg) passes on all code."""

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parent.parent
TARGETS = ['flex_deploy_sim', 'test', 'bench', 'launch', 'docs', 'setup.py', 'dev.py']
REQUIRED_PLUGINS = ['flake8-quotes', 'flake8-import-order', 'flake8-docstrings', 'pep8-naming',
                    'pycodestyle', 'pyflakes']


def _flake8(*args):
    """Run ``python -m flake8`` with this interpreter in the checkout root."""
    return subprocess.run([sys.executable, '-m', 'flake8', *args], cwd=ROOT,
                          capture_output=True, text=True)


def test_flake8_plugins_active():
    """The plugins that make the config ament-like are installed and loaded by flake8."""
    result = _flake8('--version')
    assert result.returncode == 0, result.stderr
    listed = result.stdout.replace('_', '-').lower()
    missing = [name for name in REQUIRED_PLUGINS if name not in listed]
    assert not missing, f'flake8 plugins not loaded: {missing}\n{result.stdout}'


def test_flake8():
    """All code is flake8 clean with the setup.cfg configuration."""
    targets = [t for t in TARGETS if (ROOT / t).exists()]
    result = _flake8('--config', str(ROOT / 'setup.cfg'), *targets)
    assert result.returncode == 0, (
        f'flake8 found violations (exit {result.returncode}):\n{result.stdout}{result.stderr}')
