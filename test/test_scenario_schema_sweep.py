"""Hostile values for every numeric scenario key: a clear error naming the key, or a finite run.

The keys are walked from the validated mappings (``Scenario.to_dict``: every default filled)
of scenarios that together use every part of the schema: a clamped hub beam with a sine
load, hinged bars from zero momentum, an orbit, a prescribed hub spin-up, a free bar with a
window load, the other schedules and time functions, the prescribed initial rate, and both
``reduced:`` methods. Every numeric leaf (and every component of a vector) is set, in turn,
to each of ``HOSTILE`` (huge, tiny, non-finite, signed zero, an integer beyond the largest
float, a string, a list, a bool) and every vector to a zero-length and a too-short list.
Loading must then raise ``ScenarioError`` whose message names the key (or its vector) and
what is allowed, or give a scenario whose every number is finite. Validation only: nothing
is built or run here (the end-to-end runs are in ``test_faults_scenario2.py``).
"""

import math
import re

import pytest

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.scenario.loader import load_scenario, scenario_from_dict
from flex_deploy_sim.scenario.schedules import join_path

BASES = {
    'hub_beam': ('part1_hub_beam', []),
    'hinged': ('case1_2bar_L1_iratio5', []),
    'orbit': ('case2_2bar_L1_mratio02', []),
    'spinup': ('spinup_kane', []),
    'free_bar': ('flying_spaghetti', []),
    'hat': ('part1_hub_beam', ['loads[0].time_function={type: hat, t_peak: 1.0, t_end: 2.0}',
                               'hub.initial_rate=[0.0, 0.0, 0.1]']),
    'constant': ('part1_hub_beam', ['loads[0].time_function={type: constant, scale: 2.0}',
                                    'loads[0].target=node', 'loads[0].bar=0']),
    'printed': ('case1_2bar_L1_iratio1', ['bars[1].connection.schedule.type=printed']),
    'hold': ('case1_2bar_L1_iratio1', ['bars[1].connection.schedule={type: hold, value: 0.0}']),
    'hinge_spinup': ('case1_2bar_L1_iratio1', [
        'bars[1].connection.schedule={type: spinup, omega_s: 0.0, T: 10.0}']),
    'projected': ('part1_hub_beam', ['reduced.method=projected',
                                     'reduced.modes={rigid: 1, bending: 2}',
                                     'reduced.derivatives=[[1, 2]]']),
    'floating': ('part1_hub_beam', ['reduced.method=floating', 'reduced.kinds=[bending]']),
}

HOSTILE = [1e308, -1e308, 1e160, -1e160, 1e-300, math.nan, math.inf, -math.inf, -0.0,
           10 ** 400, -10 ** 400, 'abc', [1.0], True]
VECTOR_HOSTILE = [[], [1.0], 'abc', 1.0]
# What a refusal says is allowed (a range, a bound, the choices or the shape).
ALLOWED = ('valid', 'list of', 'must be in', 'must be >', 'must be <', 'must be one of',
           'must have',
           'must be a pair', 'must be an integer in', 'must be along_track', 'zero-length',
           'must be symmetric', 'must be within', 'must equal', 'must be [', 'must agree',
           'outside limits', 'must be a mapping', 'must be a list', 'must be a non-empty',
           'must be a bar name', 'must name a bar', 'must not be parallel', 'limit')


def _numeric(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _leaves(data, path=''):
    """Yield ``(path, value, is_vector)`` for every numeric leaf and numeric list of ``data``."""
    if isinstance(data, dict):
        for key, value in data.items():
            if key in ('name', 'description'):
                continue
            yield from _leaves(value, join_path(path, key))
    elif isinstance(data, list):
        if data and all(_numeric(v) for v in data):
            yield path, data, True
        for i, value in enumerate(data):
            yield from _leaves(value, join_path(path, i))
    elif _numeric(data):
        yield path, data, False


def _all_finite(data):
    if isinstance(data, dict):
        return all(_all_finite(v) for v in data.values())
    if isinstance(data, list):
        return all(_all_finite(v) for v in data)
    return not isinstance(data, float) or math.isfinite(data)


def _cases():
    """Return the parameters: each key path once, in the first base that has it."""
    cases, seen = [], set()
    for base, (name, overrides) in BASES.items():
        data = load_scenario(name, overrides).to_dict()
        for path, _, is_vector in _leaves(data):
            if path in seen:
                continue
            seen.add(path)
            for value in (VECTOR_HOSTILE if is_vector else HOSTILE):
                cases.append(pytest.param(base, path, value, id=f'{base}:{path}={value!r}'[:120]))
    return cases


_DATA = {}


def _data(base):
    if base not in _DATA:
        name, overrides = BASES[base]
        sc = load_scenario(name, overrides)
        _DATA[base] = (sc.source, sc.to_dict())
    return _DATA[base]


def _parent(path):
    """Return the key path without its trailing indices (``a.b[2][0]`` -> ``a.b``)."""
    return re.sub(r'(\[[0-9]+\])+$', '', path)


@pytest.mark.parametrize('base, path, value', _cases())
def test_hostile_value_is_refused_naming_the_key_or_loads_finite(base, path, value):
    source, data = _data(base)
    try:
        sc = scenario_from_dict(data, source, {path: value})
    except ScenarioError as err:
        message = str(err)
        leaf = re.split(r'[.\[]', _parent(path))[-1]
        named = path in message or _parent(path) in message or (
            f'{leaf} =' in message and _parent(path).rsplit('.', 1)[0] in message)
        assert named, message
        assert any(a in message for a in ALLOWED), message
        assert len(message) < 2000, message
        return
    assert _all_finite(sc.to_dict()), sc.to_dict()


def test_the_sweep_covers_every_kind_of_key():
    """The walk reaches the keys the issue named, and more than 120 numeric keys in all."""
    paths = {path for base in BASES for path, _, _ in _leaves(_data(base)[1])}
    for key in ('hub.position[2]', 'bars[0].connection.point[0]', 'bars[0].connection.direction',
                'bars[1].connection.axis[2]', 'bars[1].connection.offset', 'hub.rotation.axis',
                'loads[0].moment[2]', 'loads[0].time_function.omega', 'orbit.initial_direction',
                'solver.residual_tol', 'reduced.derivative_step', 'hub.inertia[0][1]',
                'loads[0].time_function.t_end', 'bars[1].connection.schedule.omega_s',
                'hub.initial_rate[2]', 'bars[0].section.rotary_inertia_per_length[0]'):
        assert key in paths, key
    assert len(paths) > 120
