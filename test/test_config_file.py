"""config/sim_node.yaml: keyed for any node name, every parameter, each at its default."""

from pathlib import Path

import yaml

from flex_deploy_sim.ros.node_parameters import PARAMETERS

CONFIG = Path(__file__).resolve().parent.parent / 'config' / 'sim_node.yaml'


def _flatten(tree, prefix=''):
    """Return ``{dotted.name: value}`` of a nested ``ros__parameters`` mapping."""
    out = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def test_the_parameter_file_applies_to_any_node_and_holds_the_documented_defaults():
    """The README's --params-file line runs as the defaults do (paced, until stopped)."""
    data = yaml.safe_load(CONFIG.read_text())
    assert list(data) == ['/**'], 'keyed /** so that a renamed node reads it too'
    values = _flatten(data['/**']['ros__parameters'])
    # A default computed at start (None: exit_on_failure follows duration) is left out.
    fixed = [spec for spec in PARAMETERS if spec.default is not None]
    assert sorted(values) == sorted(spec.name for spec in fixed)
    for spec in fixed:
        got = values[spec.name]
        assert got == spec.default and type(got) is type(spec.default), (
            f'{spec.name}: {got!r} in {CONFIG.name}, default {spec.default!r}')
