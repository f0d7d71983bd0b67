"""Package tests: package.xml, a colcon build resolved the way ``ros2 run`` does, the CLI.

The colcon test builds a copy of the package in a temporary workspace with colcon from the
package index (isolated install layout), then finds each executable as ros2cli does
(``ament_index_python.get_package_prefix``, then ``<prefix>/lib/flex_deploy_sim/<name>``) and
runs it with ``--help``.
"""

import os
from pathlib import Path
import shutil
import subprocess
import sys
import sysconfig
from xml.etree import ElementTree

import pytest

import flex_deploy_sim

ROOT = Path(__file__).resolve().parent.parent
PKG = 'flex_deploy_sim'
EXECUTABLES = ['sim_node', 'replay', 'attitude_hold', 'warm_up', 'foxglove_bridge']
REQUIRED_EXEC_DEPENDS = [
    'rclpy', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'nav_msgs', 'trajectory_msgs',
    'visualization_msgs', 'diagnostic_msgs', 'rosgraph_msgs', 'std_srvs', 'python3-numpy',
    'python3-scipy', 'python3-yaml',
]
REQUIRED_TEST_DEPENDS = ['ament_flake8', 'python3-pytest']
PACKAGE_SOURCES = ['package.xml', 'setup.py', 'setup.cfg', 'resource', PKG, 'config',
                   'launch', 'rviz', 'README.md']
BUILD_TIMEOUT = 600
RUN_TIMEOUT = 120


def _base_env():
    """Return a copy of the environment without a caller's PYTHONPATH, COLCON or ROS prefix."""
    env = dict(os.environ)
    for name in ('PYTHONPATH', 'COLCON_PREFIX_PATH', 'AMENT_PREFIX_PATH', 'COLCON_HOME'):
        env.pop(name, None)
    return env


# --- package.xml ------------------------------------------------------------------------------

def test_package_xml_format3():
    """package.xml is format 3, ament_python, with a maintainer e-mail and every dependency."""
    root = ElementTree.parse(ROOT / 'package.xml').getroot()
    assert root.tag == 'package'
    assert root.get('format') == '3'
    assert root.findtext('name') == PKG
    assert root.findtext('version') == flex_deploy_sim.__version__
    assert root.findtext('license') == 'Apache-2.0'
    maintainer = root.find('maintainer')
    assert maintainer is not None and '@' in maintainer.get('email', '')
    assert root.findtext('export/build_type') == 'ament_python'
    exec_depends = {e.text.strip() for e in root.findall('exec_depend')}
    missing = [d for d in REQUIRED_EXEC_DEPENDS if d not in exec_depends]
    assert not missing, f'missing exec_depend: {missing}'
    assert any('mcap' in d for d in exec_depends), 'no exec_depend for the MCAP library'
    test_depends = {e.text.strip() for e in root.findall('test_depend')}
    assert set(REQUIRED_TEST_DEPENDS) <= test_depends


def test_package_xml_catkin_pkg():
    """catkin_pkg (what colcon-ros uses) parses and validates package.xml."""
    package = pytest.importorskip('catkin_pkg.package')
    parsed = package.parse_package(str(ROOT / 'package.xml'))
    parsed.validate()
    assert parsed.name == PKG
    assert parsed.package_format == 3
    assert parsed.get_build_type() == 'ament_python'
    names = {dep.name for dep in parsed.exec_depends}
    assert set(REQUIRED_EXEC_DEPENDS) <= names


# --- colcon build and ros2-run-style resolution -----------------------------------------------

def colcon_build(ws):
    """Build a copy of the package with colcon in workspace ``ws``; return its install prefix.

    Also used by test_node_process.py.
    """
    dest = ws / 'src' / PKG
    dest.mkdir(parents=True)
    for name in PACKAGE_SOURCES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name,
                            ignore=shutil.ignore_patterns('__pycache__', '*.pyc'))
        elif src.is_file():
            shutil.copy2(src, dest / name)
    env = _base_env()
    env['AMENT_PREFIX_PATH'] = sys.prefix
    env['COLCON_HOME'] = str(ws / 'colcon_home')
    cmd = [sys.executable, '-m', 'colcon', '--log-base', str(ws / 'log'), 'build',
           '--base-paths', str(ws / 'src'), '--build-base', str(ws / 'build'),
           '--install-base', str(ws / 'install')]
    result = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True,
                            timeout=BUILD_TIMEOUT)
    assert result.returncode == 0, (
        f'colcon build failed ({result.returncode}):\n{result.stdout}\n{result.stderr}')
    prefix = ws / 'install' / PKG
    assert prefix.is_dir(), f'no isolated install prefix {prefix}:\n{result.stdout}'
    return prefix


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory):
    """Build a copy of the package with colcon; return the package's install prefix."""
    return colcon_build(tmp_path_factory.mktemp('colcon_ws'))


def _install_site_packages(prefix):
    """Return the install's site-packages, as colcon lays it out for this interpreter."""
    path = Path(sysconfig.get_path('purelib', vars={'base': str(prefix),
                                                    'platbase': str(prefix)}))
    assert (path / PKG / '__init__.py').is_file(), f'package not installed in {path}'
    return path


def _run_env(prefix):
    """Return the environment a sourced colcon install gives (for this package)."""
    env = _base_env()
    env['AMENT_PREFIX_PATH'] = os.pathsep.join([str(prefix), sys.prefix])
    env['PYTHONPATH'] = str(_install_site_packages(prefix))
    return env


def _ros2_run_resolve(package, executable):
    """Find ``executable`` of ``package`` as ``ros2 run`` does; return its path."""
    from ament_index_python.packages import get_package_prefix

    prefix = get_package_prefix(package)
    base = os.path.join(prefix, 'lib', package)
    found = []
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames[:] = [d for d in dirnames if not d.startswith('.')]
        for name in filenames:
            path = os.path.join(dirpath, name)
            if name == executable and os.access(path, os.X_OK):
                found.append(path)
    assert len(found) == 1, f'{executable}: expected one executable under {base}, got {found}'
    return Path(found[0])


@pytest.mark.parametrize('executable', EXECUTABLES)
def test_ros2_run_resolves_and_runs(colcon_install, executable, monkeypatch, tmp_path):
    """Each executable is found like ``ros2 run`` finds it and answers ``--help``."""
    env = _run_env(colcon_install)
    monkeypatch.setenv('AMENT_PREFIX_PATH', env['AMENT_PREFIX_PATH'])
    path = _ros2_run_resolve(PKG, executable)
    assert path.parent == colcon_install / 'lib' / PKG
    result = subprocess.run([str(path), '--help'], env=env, cwd=tmp_path,
                            capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'usage:' in result.stdout and executable in result.stdout


def test_sim_node_tolerates_ros_args(colcon_install, monkeypatch, tmp_path):
    """``sim_node --help --ros-args --params-file ...`` (as ``ros2 run`` passes it) works."""
    env = _run_env(colcon_install)
    monkeypatch.setenv('AMENT_PREFIX_PATH', env['AMENT_PREFIX_PATH'])
    path = _ros2_run_resolve(PKG, 'sim_node')
    params = colcon_install / 'share' / PKG / 'config' / 'sim_node.yaml'
    result = subprocess.run([str(path), '--help', '--ros-args', '--params-file', str(params)],
                            env=env, cwd=tmp_path, capture_output=True, text=True,
                            timeout=RUN_TIMEOUT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'usage:' in result.stdout


def test_installed_scripts_use_installed_package(colcon_install, tmp_path):
    """The scripts' shebang names a Python that imports flex_deploy_sim from the install."""
    env = _run_env(colcon_install)
    for executable in EXECUTABLES:
        script = colcon_install / 'lib' / PKG / executable
        first = script.read_text().splitlines()[0]
        assert first.startswith('#!'), f'{script}: no shebang'
        interpreter = first[2:].strip().split()
        result = subprocess.run(
            interpreter + ['-c', 'import flex_deploy_sim; print(flex_deploy_sim.__file__)'],
            env=env, cwd=tmp_path, capture_output=True, text=True, timeout=RUN_TIMEOUT)
        assert result.returncode == 0, result.stdout + result.stderr
        imported = Path(result.stdout.strip().splitlines()[-1]).resolve()
        assert colcon_install.resolve() in imported.parents, imported


def test_share_files_installed(colcon_install):
    """package.xml, the ament index marker, config, launch and RViz files are in share/."""
    share = colcon_install / 'share' / PKG
    assert (share / 'package.xml').is_file()
    marker = colcon_install / 'share' / 'ament_index' / 'resource_index' / 'packages' / PKG
    assert marker.is_file()
    assert (share / 'config' / 'sim_node.yaml').is_file()
    assert (share / 'launch' / 'flex_deploy_sim.launch.py').is_file()
    vendored = list(colcon_install.glob(
        f'lib/python*/site-packages/{PKG}/recording/vendored/share/tf2_msgs/msg/TFMessage.*'))
    assert sorted(p.name for p in vendored) == ['TFMessage.json', 'TFMessage.msg']
    assert (share / 'rviz' / 'flex_deploy_sim.rviz').is_file()
    for name in sorted(p.name for p in (ROOT / 'config').glob('*.yaml')):
        assert (share / 'config' / name).is_file(), name
    if (ROOT / 'config' / 'README.md').is_file():
        assert (share / 'config' / 'README.md').is_file()
    source = sorted(p.name for p in (ROOT / 'config' / 'scenarios').glob('*.yaml'))
    installed = sorted(p.name for p in (share / 'config' / 'scenarios').glob('*.yaml'))
    assert installed == source


def test_installed_info_lists_installed_scenarios(colcon_install, tmp_path):
    """From the install, ``python -m flex_deploy_sim info`` uses the share directory."""
    env = _run_env(colcon_install)
    result = subprocess.run([sys.executable, '-m', PKG, 'info'], env=env, cwd=tmp_path,
                            capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert result.returncode == 0, result.stdout + result.stderr
    share_config = colcon_install / 'share' / PKG / 'config'
    assert str(share_config) in result.stdout
    for path in (share_config / 'scenarios').glob('*.yaml'):
        assert path.stem in result.stdout


# --- the batch command from the checkout ------------------------------------------------------

def test_info_from_checkout():
    """``python -m flex_deploy_sim info`` exits 0 and prints the version and the scenarios."""
    env = _base_env()
    env['AMENT_PREFIX_PATH'] = sys.prefix
    env['PYTHONPATH'] = str(ROOT)
    result = subprocess.run([sys.executable, '-m', PKG, 'info'], env=env, cwd=ROOT,
                            capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f'flex_deploy_sim {flex_deploy_sim.__version__}' in result.stdout
    for path in (ROOT / 'config' / 'scenarios').glob('*.yaml'):
        assert path.stem in result.stdout


def test_resources_bundled_scenarios_checkout():
    """``bundled_scenarios()`` maps each checkout scenario's name to its YAML file."""
    from flex_deploy_sim import resources

    scenarios = resources.bundled_scenarios()
    assert isinstance(scenarios, dict)
    source = {p.stem for p in (ROOT / 'config' / 'scenarios').glob('*.yaml')}
    assert source <= set(scenarios)
    for name, path in scenarios.items():
        assert isinstance(path, Path) and path.is_file() and path.stem == name
    assert list(scenarios) == sorted(scenarios)
