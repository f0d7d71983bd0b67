"""package.xml declares, under keys rosdep resolves, every package the code and tests import.

The keys below were checked by hand against ros/rosdistro's ``rosdep/python.yaml`` (its 2025
state, with ``noble`` entries) and ``jazzy/distribution.yaml`` (rcl_interfaces and ament_lint
repositories): a key used in package.xml must be one of them. threadpoolctl, mcap, dask,
distributed and ruckig (Python module) have no key there.
"""

import ast
from pathlib import Path
import sys
from xml.etree import ElementTree

ROOT = Path(__file__).resolve().parent.parent

#: Python module -> the rosdep key that installs it (python.yaml: apt on noble, or pip).
ROSDEP_KEYS = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'numba': 'python3-numba',
    'yaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib', 'PIL': 'python3-pil',
    'mcap': 'mcap-ros2-support',        # no key of its own; mcap-ros2-support requires it
    'mcap_ros2': 'mcap-ros2-support',   # pip key
    'pytest': 'python3-pytest',
    'rosbags': 'python3-rosbags-pip',   # pip key, test only
}
#: Imported only when present (each import sits in a try or behind an option): no key.
OPTIONAL = {'threadpoolctl', 'tqdm', 'distributed', 'imageio_ffmpeg', 'foxglove'}
#: Required, but without a usable rosdep key (package.xml says why): pinned in requirements.txt.
PIP_ONLY = {'ruckig'}
#: The linters the lint test runs (setup.cfg) and their keys.
LINT_KEYS = {'python3-flake8', 'python3-flake8-docstrings', 'python3-flake8-quotes',
             'python3-flake8-import-order', 'python3-pep8-naming'}
#: ROS 2 Jazzy packages (jazzy/distribution.yaml) the code may import, and ament_flake8
#: (ament_lint repository), whose configuration setup.cfg mirrors.
ROS_PACKAGES = {'ament_flake8', 'rclpy', 'builtin_interfaces', 'rcl_interfaces', 'std_msgs',
                'geometry_msgs',
                'sensor_msgs', 'nav_msgs', 'trajectory_msgs', 'visualization_msgs',
                'diagnostic_msgs', 'rosgraph_msgs', 'std_srvs', 'ament_index_python',
                'launch', 'launch_ros', 'tf2_msgs'}
LOCAL = {'flex_deploy_sim', 'references', 'ros_harness', 'domains', 'dev', 'fault_harness',
         'test_package', 'recording_samples', 'test_node',
         'conftest'}


def _imports(folder):
    """Return the top-level names of the absolute imports in ``folder``'s Python files."""
    names = set()
    for path in (ROOT / folder).rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return {n for n in names if n not in sys.stdlib_module_names and n not in LOCAL}


def _depends():
    """Return ``{tag: set(keys)}`` of package.xml's dependency elements."""
    root = ElementTree.parse(ROOT / 'package.xml').getroot()
    out = {}
    for tag in ('exec_depend', 'test_depend', 'depend', 'build_depend'):
        out[tag] = {e.text.strip() for e in root.findall(tag)}
    return out


def test_every_import_is_declared_under_a_resolvable_key():
    """Runtime imports are exec_depends, test-only ones test_depends; no unknown key."""
    deps = _depends()
    run = deps['exec_depend'] | deps['depend']
    test = run | deps['test_depend']
    pinned = {line.split('==')[0].strip().lower()
              for line in (ROOT / 'requirements.txt').read_text().splitlines()
              if '==' in line and not line.startswith('#')}
    assert PIP_ONLY <= pinned, f'not pinned in requirements.txt: {sorted(PIP_ONLY - pinned)}'
    for name in sorted((_imports('flex_deploy_sim') | _imports('launch')) - OPTIONAL
                       - PIP_ONLY):
        key = name if name in ROS_PACKAGES else ROSDEP_KEYS.get(name)
        assert key is not None, f'{name}: imported by the package, no rosdep key known'
        assert key in run, f'{name}: package.xml has no exec_depend {key}'
    for name in sorted(_imports('test') - OPTIONAL - PIP_ONLY):
        key = name if name in ROS_PACKAGES else ROSDEP_KEYS.get(name)
        assert key is not None, f'{name}: imported by the tests, no rosdep key known'
        assert key in test, f'{name}: package.xml has no test_depend (or exec_depend) {key}'
    assert LINT_KEYS <= deps['test_depend']
    known = set(ROSDEP_KEYS.values()) | ROS_PACKAGES | LINT_KEYS
    for tag, keys in deps.items():
        unknown = keys - known
        assert not unknown, f'{tag}: keys rosdep cannot resolve: {sorted(unknown)}'
