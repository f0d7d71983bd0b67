"""Import boundaries between the package's layers (docs/architecture.md, "Layout").

Every module of ``flex_deploy_sim`` belongs to one layer, named by its subpackage (or, for a
top-level module, by its own name). A layer may import only the layers listed for it in
``ALLOWED`` (and itself); the layers below the ROS layer may import neither rclpy, mcap nor
any ROS message package. The check reads the sources with ``ast`` (imports inside functions
count too) and runs on any tree laid out like the package, so that a deliberate violation in
a throwaway copy can show that it fails.
"""

import ast
from pathlib import Path
import shutil

import pytest

PACKAGE = 'flex_deploy_sim'
PACKAGE_DIR = Path(__file__).resolve().parent.parent / PACKAGE

# Layer of each top-level name of the package, lowest first.
LAYER_OF = {
    '__init__': 'base', 'errors': 'base', 'resources': 'base', 'jit': 'base',
    'scenario': 'scenario',
    'fem': 'fem',
    'solver': 'solver',
    'reduced': 'reduced',
    'simulation': 'simulation',
    'recording': 'recording',
    'ros': 'ros',
    'studies': 'studies',
    '__main__': 'studies',
}

# The layers each layer may import (besides itself).
ALLOWED = {
    'base': set(),
    'scenario': {'base'},
    'fem': {'base', 'scenario'},
    'solver': {'base', 'scenario', 'fem'},
    'reduced': {'base', 'scenario', 'fem', 'solver'},
    'simulation': {'base', 'scenario', 'fem', 'solver', 'reduced'},
    'recording': {'base'},
    'ros': {'base', 'scenario', 'fem', 'solver', 'reduced', 'simulation', 'recording'},
    'studies': {'base', 'scenario', 'fem', 'solver', 'reduced', 'simulation', 'recording',
                'ros'},
}

# Third-party imports that belong to the ROS and recording layers only.
ROS_ONLY = ('rclpy', 'mcap', 'mcap_ros2', 'rosidl_runtime_py', 'std_msgs', 'geometry_msgs',
            'sensor_msgs', 'nav_msgs', 'trajectory_msgs', 'visualization_msgs',
            'diagnostic_msgs', 'rosgraph_msgs', 'std_srvs', 'builtin_interfaces',
            'rcl_interfaces')
PHYSICS_LAYERS = ('base', 'scenario', 'fem', 'solver', 'reduced', 'simulation')
ROS_FREE_LAYERS = PHYSICS_LAYERS + ('recording',)


def _module_layer(path, root):
    """Return the layer of the module at ``path`` (inside the package folder ``root``)."""
    rel = path.relative_to(root).with_suffix('')
    return LAYER_OF.get(rel.parts[0])


def _imports(path):
    """Yield ``(line, dotted name)`` of every import in the module at ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == PACKAGE:
                # A submodule or subpackage, or a name of the package's __init__ (base).
                for alias in node.names:
                    if alias.name in LAYER_OF:
                        yield node.lineno, f'{PACKAGE}.{alias.name}'
                    else:
                        yield node.lineno, f'{PACKAGE}.__init__'
            else:
                yield node.lineno, node.module


def violations(root):
    """Return the import-boundary violations of the package tree at ``root``, as strings."""
    root = Path(root)
    found = []
    for path in sorted(root.rglob('*.py')):
        layer = _module_layer(path, root)
        where = f'{PACKAGE}/{path.relative_to(root)}'
        if layer is None:
            found.append(f'{where}: belongs to no layer (add it to LAYER_OF and '
                         'docs/architecture.md)')
            continue
        for line, name in _imports(path):
            parts = name.split('.')
            if parts[0] == PACKAGE:
                if len(parts) == 1:
                    parts.append('__init__')
                target = LAYER_OF.get(parts[1])
                if target is None:
                    found.append(f'{where}:{line}: imports {name}, which is in no layer')
                elif target != layer and target not in ALLOWED[layer]:
                    found.append(f'{where}:{line}: layer {layer!r} imports {name} '
                                 f'(layer {target!r}); {layer!r} may import '
                                 f'{sorted(ALLOWED[layer]) or "nothing of the package"}')
            elif layer in ROS_FREE_LAYERS and parts[0] in ROS_ONLY:
                if layer == 'recording' and parts[0] in ('mcap', 'mcap_ros2'):
                    continue
                found.append(f'{where}:{line}: layer {layer!r} imports {name}: the physics '
                             'and solver layers never import rclpy, mcap or ROS messages')
    return found


def test_every_layer_is_described():
    assert set(ALLOWED) == set(LAYER_OF.values())
    for layer, allowed in ALLOWED.items():
        assert allowed <= set(ALLOWED), layer


def test_the_package_keeps_its_import_boundaries():
    assert violations(PACKAGE_DIR) == []


def test_every_top_level_name_has_a_layer():
    names = {p.stem if p.is_file() else p.name for p in PACKAGE_DIR.iterdir()
             if (p.suffix == '.py' or (p.is_dir() and (p / '__init__.py').exists()))}
    assert names <= set(LAYER_OF), sorted(names - set(LAYER_OF))


@pytest.fixture
def package_copy(tmp_path):
    """Return a throwaway copy of the package's sources to plant violations in."""
    dest = tmp_path / PACKAGE
    shutil.copytree(PACKAGE_DIR, dest, ignore=shutil.ignore_patterns('__pycache__'))
    assert violations(dest) == []
    return dest


@pytest.mark.parametrize('layer_dir, source, expected', [
    ('fem', 'import rclpy\n', "layer 'fem' imports rclpy"),
    ('solver', 'from mcap.writer import Writer\n', "layer 'solver' imports mcap.writer"),
    ('fem', 'from flex_deploy_sim.ros import messages\n',
     "layer 'fem' imports flex_deploy_sim.ros (layer 'ros')"),
    ('solver', 'def f():\n    from flex_deploy_sim.simulation import Simulation\n',
     "layer 'solver' imports flex_deploy_sim.simulation (layer 'simulation')"),
    ('scenario', 'from flex_deploy_sim import fem\n',
     "layer 'scenario' imports flex_deploy_sim.fem (layer 'fem')"),
    ('recording', 'import rclpy.serialization\n', "layer 'recording' imports rclpy"),
])
def test_a_deliberate_violation_fails(package_copy, layer_dir, source, expected):
    """A throwaway module that crosses a boundary is reported with its file and line."""
    (package_copy / layer_dir / 'throwaway_violation.py').write_text(
        '"""A deliberate violation."""\n' + source)
    found = violations(package_copy)
    assert len(found) == 1, found
    assert found[0].startswith(f'{PACKAGE}/{layer_dir}/throwaway_violation.py:')
    assert expected in found[0]


def test_a_module_outside_every_layer_fails(package_copy):
    (package_copy / 'stray.py').write_text('"""A module in no layer."""\n')
    assert violations(package_copy) == [f'{PACKAGE}/stray.py: belongs to no layer (add it '
                                        'to LAYER_OF and docs/architecture.md)']
