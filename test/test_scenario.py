"""Tests of flex_deploy_sim.scenario.loader: bundled files, derived numbers, validation, overrides.

Reference numbers come from shared/reference/CASES.md (Part II Case 1 and 2, Part I, the
verification problems); each test states its tolerance.
"""

import copy
import math

import numpy as np
import pytest
import yaml

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.scenario.loader import (apply_overrides, Clamp, Free, Hinge,
                                             list_bundled, load_scenario, scenario_from_dict)
from flex_deploy_sim.scenario.schedules import Cycloidal, Hold, SpinUp

M_BARS = 1459.39                      # CASES.md: total mass of all bars, 100 slug [kg]
LENGTHS = {'L1': 129.316, 'L2': 158.377}  # CASES.md: total length of all bars [m]

EXPECTED_BUNDLED = (
    [f'case1_{n}bar_{ln}_iratio{i}' for n in (2, 3) for ln in ('L1', 'L2') for i in (1, 5)]
    + [f'case2_{n}bar_L1_mratio{m}' for n in (2, 3) for m in ('02', '05')]
    + ['spinup_kane', 'spinup_simo', 'part1_hub_beam', 'flying_spaghetti'])

BASE = {
    'duration': 10.0,
    'hub': {'mass': 100.0, 'inertia': [10.0, 10.0, 10.0]},
    'bars': [
        {'length': 2.0, 'section': {'E': 7e10, 'G': 2.7e10, 'A': 1e-4, 'Iy': 1e-9,
                                    'Iz': 1e-9, 'density': 2700.0}},
        {'length': 2.0, 'section': {'E': 7e10, 'G': 2.7e10, 'A': 1e-4, 'Iy': 1e-9,
                                    'Iz': 1e-9, 'density': 2700.0},
         'connection': {'type': 'hinge', 'schedule': {'type': 'cycloidal', 'duration': 5.0,
                                                      'to': 3.0}}},
    ],
}


def _with(changes=None, delete=()):
    """Return a copy of BASE with dotted-key ``changes`` applied and ``delete`` paths removed."""
    data = apply_overrides(BASE, changes or {})
    for path in delete:
        *head, last = path.split('.')
        node = data
        for key in head:
            node = node[int(key)] if key.isdigit() else node[key]
        del node[last]
    return data


def _error(data, source='case.yaml'):
    """Return the message of the ScenarioError raised by validating ``data``."""
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, source)
    return str(info.value)


# ----------------------------------------------------------------------------------------------
# Bundled scenarios
# ----------------------------------------------------------------------------------------------

def test_bundled_list_is_complete():
    """list_bundled() names every scenario issue 3 and the brief ask for."""
    assert set(EXPECTED_BUNDLED) <= set(list_bundled())


@pytest.mark.parametrize('name', EXPECTED_BUNDLED)
def test_every_bundled_scenario_loads_and_round_trips(name, tmp_path):
    """Each bundled file loads; a YAML dump of to_dict() loads back to an equal Scenario."""
    scenario = load_scenario(name)
    assert scenario.name == name
    dumped = tmp_path / 'dump.yaml'
    dumped.write_text(yaml.safe_dump(scenario.to_dict(), sort_keys=False))
    again = load_scenario(dumped)
    assert again == scenario
    assert again.source == str(dumped)


@pytest.mark.parametrize('n_bars', (2, 3))
@pytest.mark.parametrize('length', ('L1', 'L2'))
@pytest.mark.parametrize('iratio', (1, 5))
def test_case1_derived_numbers(n_bars, length, iratio):
    """Case 1 (CASES.md): bar mass 1459.39 kg (0.01 kg), L (1e-9 m), IRATIO (1e-9 rel)."""
    s = load_scenario(f'case1_{n_bars}bar_{length}_iratio{iratio}')
    total_length = sum(bar.length for bar in s.bars)
    total_mass = sum(bar.length * bar.section.rho_A for bar in s.bars)
    assert len(s.bars) == n_bars
    assert total_length == pytest.approx(LENGTHS[length], abs=1e-9)
    assert total_mass == pytest.approx(M_BARS, abs=0.01)
    i_hub = s.hub.inertia_B[2, 2]
    assert (M_BARS * total_length ** 2 / 3) / i_hub == pytest.approx(iratio, rel=1e-9)
    assert np.allclose(s.hub.inertia_B, i_hub * np.eye(3), rtol=0, atol=0)
    assert s.hub.translation_fixed and s.hub.rotation_mode == 'free'
    assert s.duration == 200.0 and s.solver.dt == 0.1 and s.model == 'elastic'
    section = s.bars[0].section
    assert section.E == 6.8948e10 and section.G == 2.6545e10 and section.shear_factor == 0.5
    # CASES.md: A2 = A1 L1/L2 = 3.4590e-3, I2 = 1.6629e-5 (4 digits), J = 2 I
    a_ref, i_ref = {'L1': (4.2364e-3, 2.4944e-5), 'L2': (3.4590e-3, 1.6629e-5)}[length]
    assert section.A == pytest.approx(a_ref, rel=2e-5)
    assert section.Iy == pytest.approx(i_ref, rel=5e-5) and section.Iz == section.Iy
    assert section.J == pytest.approx(2 * section.Iy, rel=1e-15)
    assert isinstance(s.bars[0].connection, Clamp)
    assert np.allclose(s.bars[0].connection.dcm_BS, np.eye(3), atol=0)
    for k, bar in enumerate(s.bars[1:], start=1):
        hinge = bar.connection
        assert isinstance(hinge, Hinge) and bar.n_elements == 4
        # accordion: +z, -z alternate; fold offset pi; cycloidal 0 -> pi over 100 s
        assert hinge.axis.tolist() == [0.0, 0.0, 1.0 if k % 2 else -1.0]
        assert hinge.offset == math.pi
        assert hinge.schedule == Cycloidal(start=0.0, duration=100.0, from_=0.0, to=math.pi)


@pytest.mark.parametrize('n_bars', (2, 3))
@pytest.mark.parametrize('mratio, tag', ((0.2, '02'), (0.5, '05')))
def test_case2_derived_numbers(n_bars, mratio, tag):
    """Case 2 (CASES.md): hub mass M/MRATIO (1e-12 rel), IRATIO 5, orbit at 321869 m."""
    s = load_scenario(f'case2_{n_bars}bar_L1_mratio{tag}')
    total_length = sum(bar.length for bar in s.bars)
    total_mass = sum(bar.length * bar.section.rho_A for bar in s.bars)
    assert total_mass / s.hub.mass == pytest.approx(mratio, rel=1e-12)
    assert (M_BARS * total_length ** 2 / 3) / s.hub.inertia_B[2, 2] == pytest.approx(
        5.0, rel=1e-9)
    assert not s.hub.translation_fixed
    orbit = s.orbit
    assert orbit.altitude == 321869.0 and orbit.mu == 3.986004418e14
    assert orbit.earth_radius == 6371000.0 and orbit.gravity_gradient
    assert orbit.initial_direction_angle == 0.0 and orbit.initial_rate == 'lvlh'
    # CASES.md: n = sqrt(mu / r^3), r = 6371000 + 321869 m (1e-15 rel): period 90.8 min
    assert orbit.radius == 6692869.0
    assert orbit.mean_motion == pytest.approx(math.sqrt(3.986004418e14 / 6692869.0 ** 3),
                                              rel=1e-15)
    assert 2 * math.pi / orbit.mean_motion / 60 == pytest.approx(90.8, abs=0.05)


def test_part1_beam_properties():
    """Part I (CASES.md): hub 7000 kg / 5.25e4 kg m^2, beam 36 m, 2 elements; exact products."""
    s = load_scenario('part1_hub_beam')
    assert s.hub.mass == 7000.0 and s.hub.inertia_B[2, 2] == 5.25e4
    assert s.hub.translation_fixed and s.hub.rotation_mode == 'free'
    bar = s.bars[0]
    assert bar.length == 36.0 and bar.n_elements == 2 and bar.n_nodes == 5
    sec = bar.section
    assert sec.EA == pytest.approx(3e10 * 0.25, rel=1e-15)
    assert sec.GA == pytest.approx(0.83333 * 1.154e10 * 0.25, rel=1e-15)
    assert sec.EI_y == pytest.approx(3e10 * 5e-3, rel=1e-15) and sec.EI_z == sec.EI_y
    assert sec.rho_A == pytest.approx(1000.0 * 0.25, rel=1e-15)
    assert sec.rho_I == pytest.approx([1000.0 * 1e-2, 1000.0 * 5e-3, 1000.0 * 5e-3], rel=1e-15)
    (load,) = s.loads
    assert load.target == 'hub' and load.moment.tolist() == [0.0, 0.0, 1e6]
    assert load.time_function.omega == 8.77 and load.time_function.amplitude == 1.0
    assert s.solver.dt == 0.01 and s.solver.scheme == 'trapezoidal'


def test_spinup_properties():
    """Kane (EI = 7e10 * 8.218e-9) and Simo (EA 2.8e7, EI 1.4e4, rho A 1.2) data, 1e-15 rel."""
    kane = load_scenario('spinup_kane')
    sec = kane.bars[0].section
    assert sec.EI_z == pytest.approx(7e10 * 8.218e-9, rel=1e-15)
    assert sec.EA == pytest.approx(7e10 * 7.3e-5, rel=1e-15)
    assert sec.rho_A == pytest.approx(2767 * 7.3e-5, rel=1e-15)
    assert kane.bars[0].length == 8.0 and kane.bars[0].n_elements == 8
    assert kane.hub.rotation_mode == 'prescribed'
    assert kane.hub.rotation_schedule == SpinUp(omega_s=6.0, T=15.0, start=0.0)
    assert kane.duration == 20.0 and kane.solver.dt == 0.01
    assert kane.solver.scheme == 'midpoint'
    simo = load_scenario('spinup_simo')
    sec = simo.bars[0].section
    assert sec.EA == pytest.approx(2.8e7, rel=1e-15)
    assert sec.EI_y == pytest.approx(1.4e4, rel=1e-15)
    assert sec.rho_A == 1.2 and simo.bars[0].length == 10.0
    assert simo.hub.rotation_schedule == SpinUp(omega_s=4.0, T=15.0)


def test_flying_spaghetti_properties():
    """Flying spaghetti (CASES.md): EA = GA = 1e4, EI = 100, rho A = 1, rho I = 10; end load."""
    s = load_scenario('flying_spaghetti')
    assert s.hub is None
    bar = s.bars[0]
    sec = bar.section
    assert sec.C_N.tolist() == pytest.approx([1e4, 1e4, 1e4], rel=1e-15)
    assert sec.C_M[1:].tolist() == pytest.approx([100.0, 100.0], rel=1e-15)
    assert sec.rho_A == 1.0 and sec.rho_I[1:].tolist() == [10.0, 10.0]
    free = bar.connection
    assert isinstance(free, Free)
    tip = free.position_N + bar.length * free.dcm_NS[:, 0]
    assert tip == pytest.approx([6.0, 0.0, 0.0], abs=1e-14)
    (load,) = s.loads
    assert (load.bar_index, load.node_index) == (0, 2 * 10)   # node -1 of 10 3-node elements
    assert load.force.tolist() == [8.0, 0.0, 0.0] and load.moment.tolist() == [0.0, 0.0, -80.0]
    assert load.time_function.evaluate(2.5)[0] == 1.0
    assert load.time_function.evaluate(2.6)[0] == 0.0


# ----------------------------------------------------------------------------------------------
# Defaults, derived values, immutability
# ----------------------------------------------------------------------------------------------

def test_defaults_are_filled():
    """Defaults of the schema (config/README.md) appear in the Scenario and in to_dict()."""
    s = scenario_from_dict(copy.deepcopy(BASE), 'case.yaml')
    assert s.name == 'case' and s.description == '' and s.model == 'elastic'
    assert s.decimation == 1 and s.orbit is None and s.loads == ()
    assert [b.name for b in s.bars] == ['bar1', 'bar2'] and s.bars[0].n_elements == 4
    sec = s.bars[0].section
    assert sec.shear_factor == 5.0 / 6.0 and sec.J == 2e-9
    assert sec.rho_A == pytest.approx(2700.0 * 1e-4, rel=1e-15)
    assert sec.rho_I == pytest.approx(2700.0 * np.array([2e-9, 1e-9, 1e-9]), rel=1e-15)
    hinge = s.bars[1].connection
    assert hinge.offset == math.pi and hinge.initial_angle == 0.0
    assert hinge.limits.tolist() == [-2 * math.pi, 2 * math.pi]
    solver = s.solver
    assert (solver.scheme, solver.dt, solver.convergence) == ('midpoint', 0.1, 'residual')
    assert (solver.residual_tol, solver.increment_tol) == (1e-8, 0.01)
    assert (solver.max_iterations, solver.max_step_cuts) == (25, 4)
    assert solver.predictor == 'auto' and solver.rotary_inertia is True
    assert (solver.element_tangent, solver.tangent_refresh) == ('closed_form', 'iteration')
    assert solver.rho_inf == 0.9
    assert s.hub.translation_fixed and s.hub.rotation_mode == 'free'
    assert s.hub.rotation_schedule is None
    held = _with({'bars[1].connection.initial_angle': 0.5},
                 delete=['bars.1.connection.schedule'])
    assert scenario_from_dict(held).bars[1].connection.schedule == Hold(0.5)


def test_frames_are_orthonormal_and_up_is_orthogonalised():
    """dcm_BS columns: e1 = direction, e3 = up orthogonalised, e2 = e3 x e1 (right-handed)."""
    s = scenario_from_dict(_with({'bars[0].connection': {
        'type': 'clamp', 'direction': [1.0, 1.0, 0.0], 'up': [0.0, 1.0, 1.0]}}))
    dcm = s.bars[0].connection.dcm_BS
    assert dcm.T @ dcm == pytest.approx(np.eye(3), abs=1e-15)
    assert np.linalg.det(dcm) == pytest.approx(1.0, abs=1e-15)
    assert dcm[:, 0] == pytest.approx(np.array([1.0, 1.0, 0.0]) / math.sqrt(2), abs=1e-15)
    assert dcm[:, 2] @ np.array([0.0, 1.0, 1.0]) > 0.0


def test_arrays_are_read_only_and_diagonal_inertia_becomes_a_matrix():
    """Arrays inside the frozen Scenario cannot be written."""
    s = scenario_from_dict(copy.deepcopy(BASE))
    assert s.hub.inertia_B.shape == (3, 3)
    for array in (s.hub.inertia_B, s.hub.position_N, s.bars[0].section.rho_I,
                  s.bars[0].connection.dcm_BS, s.bars[1].connection.limits):
        with pytest.raises(ValueError):
            array[0] = 1.0


def test_equality_sees_a_changed_value():
    """Scenario equality compares content: a changed E makes two scenarios unequal."""
    a = scenario_from_dict(copy.deepcopy(BASE))
    b = scenario_from_dict(_with({'bars[1].section.E': 7.1e10}))
    assert a == scenario_from_dict(copy.deepcopy(BASE))
    assert a != b


def test_to_dict_is_plain_yaml():
    """to_dict() holds only plain Python types: yaml.safe_dump accepts it."""
    for name in ('flying_spaghetti', 'case2_3bar_L1_mratio05', 'spinup_kane'):
        text = yaml.safe_dump(load_scenario(name).to_dict())
        assert 'numpy' not in text


# ----------------------------------------------------------------------------------------------
# Bad input
# ----------------------------------------------------------------------------------------------

BAD = [
    ('unknown key', _with({'solver.dtt': 0.1}),
     ['case.yaml: solver.dtt is not a known key', 'scheme, dt, convergence']),
    ('unknown top key', _with({'durations': 1.0}), ['durations', 'allowed keys', 'bars']),
    ('missing duration', _with(delete=['duration']), ['duration is required']),
    ('missing section E', _with(delete=['bars.0.section.E']),
     ['bars[0].section.E is required']),
    ('wrong type', _with({'bars[0].length': 'long'}),
     ['bars[0].length must be a number', "'long'"]),
    ('bool as number', _with({'hub.mass': True}), ['hub.mass must be a number', 'True']),
    ('negative E', _with({'bars[1].section.E': -3.0}),
     ['case.yaml: bars[1].section.E must be > 0, got -3.0']),
    ('zero length', _with({'bars[0].length': 0}), ['bars[0].length must be > 0, got 0.0']),
    ('zero elements', _with({'bars[0].elements': 0}), ['bars[0].elements must be >= 1, got 0']),
    ('float elements', _with({'bars[0].elements': 4.5}),
     ['bars[0].elements must be an integer', '4.5']),
    ('nan', _with({'hub.mass': float('nan')}), ['hub.mass must be a finite number, got nan']),
    ('inf', _with({'solver.dt': float('inf')}), ['solver.dt must be a finite number, got inf']),
    ('vector length', _with({'hub.position': [1.0, 2.0]}),
     ['hub.position must have 3 components, got 2', '[1.0, 2.0]']),
    ('vector entry', _with({'hub.initial_rate': [0.0, 'x', 0.0]}),
     ['hub.initial_rate[1] must be a number', "'x'"]),
    ('non-SPD inertia', _with({'hub.inertia': [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0],
                                               [0.0, 0.0, 1.0]]}),
     ['hub.inertia must be symmetric positive definite', '[[1.0, 2.0, 0.0]', 'eigenvalues']),
    ('asymmetric inertia', _with({'hub.inertia': [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0],
                                                  [0.0, 0.0, 1.0]]}),
     ['hub.inertia must be symmetric positive definite', '0.1']),
    ('negative inertia', _with({'hub.inertia': [1.0, -1.0, 1.0]}),
     ['hub.inertia must be symmetric positive definite', '-1.0']),
    ('zero direction', _with({'bars[0].connection': {'direction': [0.0, 0.0, 0.0]}}),
     ['bars[0].connection.direction must not be a zero-length vector', '[0.0, 0.0, 0.0]']),
    ('zero hinge axis', _with({'bars[1].connection.axis': [0.0, 0.0, 0.0]}),
     ['bars[1].connection.axis must not be a zero-length vector']),
    ('up parallel', _with({'bars[0].connection': {'direction': [0.0, 0.0, 2.0],
                                                  'up': [0.0, 0.0, -1.0]}}),
     ['bars[0].connection.up must not be parallel to bars[0].connection.direction',
      '[0.0, 0.0, -1.0]']),
    ('hinge on bar 0 without a hub',
     _with({'hub': None, 'bars[0].connection': {'type': 'hinge'}}),
     ["bars[0].connection.type is 'hinge' for bar 0 without a hub", "must be 'free'"]),
    ('clamp on a bar', _with({'bars[1].connection': {'type': 'clamp', 'parent': 'bar1'}}),
     ["bars[1].connection.type is 'clamp' with bars[1].connection.parent = 'bar1'",
      "valid parent: 'hub'"]),
    ('clamp without hub', _with({'hub': None, 'bars[0].connection': {'type': 'clamp'}}),
     ["bars[0].connection.type is 'clamp' but the scenario has no hub"]),
    ('free with hub', _with({'bars[0].connection': {'type': 'free'}}),
     ["bars[0].connection.type is 'free' but the scenario has a hub"]),
    ('clamp key on free', _with({'hub': None, 'bars[0].connection': {'point': [0, 0, 0]}}),
     ['bars[0].connection.point is not a known key', 'type, position, direction, up']),
    ('limits order', _with({'bars[1].connection.limits': [1.0, -1.0]}),
     ['bars[1].connection.limits must be [lower, upper] with lower < upper', '[1.0, -1.0]']),
    ('limits equal', _with({'bars[1].connection.limits': [1.0, 1.0]}),
     ['bars[1].connection.limits', '[1.0, 1.0]']),
    ('initial outside limits', _with({'bars[1].connection': {'initial_angle': 4.0,
                                                             'limits': [0.0, 3.5]}}),
     ['bars[1].connection.initial_angle must be within limits [0.0, 3.5], got 4.0']),
    ('schedule end outside limits', _with({'bars[1].connection.limits': [-0.1, 2.0]}),
     ['bars[1].connection.schedule reaches', '3.0', 'outside limits [-0.1, 2.0]']),
    ('printed overshoot outside limits', _with({
        'bars[1].connection.limits': [-0.1, 3.2],
        'bars[1].connection.schedule.type': 'printed'}),
     ['bars[1].connection.schedule reaches', 'outside limits [-0.1, 3.2]']),
    ('schedule start != initial angle', _with({'bars[1].connection.initial_angle': 0.5}),
     ['bars[1].connection.schedule starts at 0.0', 'initial_angle is 0.5']),
    ('unknown model', _with({'model': 'flexible'}), ['model must be one of elastic, rigid',
                                                     "'flexible'"]),
    ('unknown scheme', _with({'solver.scheme': 'rk4'}),
     ['solver.scheme must be one of trapezoidal, midpoint, generalized_alpha', "'rk4'"]),
    ('rho_inf above 1', _with({'solver.rho_inf': 1.5}),
     ['solver.rho_inf must be <= 1, got 1.5']),
    ('rho_inf below 0', _with({'solver.rho_inf': -0.1}),
     ['solver.rho_inf must be >= 0, got -0.1']),
    ('unknown element tangent', _with({'solver.element_tangent': 'exact'}),
     ['solver.element_tangent must be one of difference, closed_form', "'exact'"]),
    ('unknown connection type', _with({'bars[1].connection.type': 'slider'}),
     ['bars[1].connection.type must be one of clamp, free, hinge', "'slider'"]),
    ('unknown schedule type', _with({'bars[1].connection.schedule.type': 'linear'}),
     ['bars[1].connection.schedule.type must be one of cycloidal, printed, hold, spinup']),
    ('prescribed without schedule', _with({'hub.rotation.mode': 'prescribed'}),
     ['hub.rotation.schedule is required']),
    ('schedule with free rotation', _with({'hub.rotation.schedule': {'type': 'hold',
                                                                     'value': 0.0}}),
     ['hub.rotation.schedule is only allowed with hub.rotation.mode: prescribed']),
    ('empty bars', _with({'bars': []}), ['bars must be a non-empty list', '[]']),
    ('duplicate bar names', _with({'bars[0].name': 'a', 'bars[1].name': 'a'}),
     ["bars[1].name must be unique, got 'a'"]),
    ('no density', _with(delete=['bars.0.section.density']),
     ['bars[0].section needs density', 'mass_per_length']),
    ('orbit altitude', _with({'orbit': {'altitude': -5.0}}),
     ['orbit.altitude must be > 0, got -5.0']),
    ('orbit direction', _with({'orbit': {'altitude': 4e5, 'initial_direction': 'up'}}),
     ['orbit.initial_direction must be one of along_track, radial', "'up'"]),
    ('load bar name', _with({'loads': [{'target': 'node', 'bar': 'mast'}]}),
     ["loads[0].bar must name a bar (bar1, bar2), got 'mast'"]),
    ('load node range', _with({'loads': [{'target': 'node', 'bar': 1, 'node': 9}]}),
     ['loads[0].node must be in -9 to 8', 'got 9']),
    ('load node on hub', _with({'loads': [{'target': 'hub', 'node': 2}]}),
     ['loads[0].node is only allowed with target: node']),
    ('load target', _with({'loads': [{'target': 'tip'}]}),
     ["loads[0].target must be one of hub, node; got 'tip'"]),
    ('load time function', _with({'loads': [{'target': 'hub',
                                             'time_function': {'type': 'window', 't_on': 1.0,
                                                               't_off': 0.5}}]}),
     ['loads[0].time_function.t_off must be > 1, got 0.5']),
    ('decimation', _with({'output.decimation': 0}), ['output.decimation must be >= 1, got 0']),
    ('gravity_gradient type', _with({'orbit': {'altitude': 4e5, 'gravity_gradient': 1}}),
     ['orbit.gravity_gradient must be true or false', '1']),
]


@pytest.mark.parametrize('data, fragments', [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_is_rejected_with_path_and_value(data, fragments):
    """Each bad input raises ScenarioError; the message names the file, key path and value."""
    message = _error(data)
    assert message.startswith('case.yaml: '), message
    for fragment in fragments:
        assert fragment in message, message


def test_base_scenario_is_valid():
    """The BASE mapping the bad-input cases start from is itself valid (so they can fail)."""
    scenario_from_dict(copy.deepcopy(BASE), 'case.yaml')


def test_yaml_syntax_error_names_file_and_line(tmp_path):
    """A YAML syntax error becomes a ScenarioError with the file name and the line."""
    path = tmp_path / 'broken.yaml'
    path.write_text('duration: 1.0\nbars:\n  - length: 2.0\n   section: {E: 1}\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message and 'line 4' in message, message


def test_yaml_duplicate_key_and_non_finite_literal(tmp_path):
    """Duplicate keys are an error (with the line); '.inf' is rejected as non-finite."""
    dup = tmp_path / 'dup.yaml'
    dup.write_text('duration: 1.0\nduration: 2.0\n')
    with pytest.raises(ScenarioError, match=r'dup\.yaml.*line 2.*duplicate key'):
        load_scenario(dup)
    path = tmp_path / 'inf.yaml'
    text = yaml.safe_dump(_with({'duration': 1.0}))
    path.write_text(text.replace('duration: 1.0', 'duration: .inf'))
    with pytest.raises(ScenarioError, match=r'inf\.yaml: duration must be a finite number'):
        load_scenario(path)


def test_exponent_without_dot_is_a_float(tmp_path):
    """'E: 7e10' (no dot; a string in YAML 1.1) is read as the float 7e10."""
    path = tmp_path / 'exp.yaml'
    path.write_text(yaml.safe_dump(copy.deepcopy(BASE)) + '\n')
    text = path.read_text().replace('E: 70000000000.0', 'E: 7e10')
    assert 'E: 7e10' in text
    path.write_text(text)
    assert load_scenario(path).bars[0].section.E == 7e10


def test_unknown_source_lists_bundled_names():
    """A source that is neither a file nor a bundled name lists the bundled scenarios."""
    with pytest.raises(ScenarioError, match=r'no scenario file .*spinup_kane'):
        load_scenario('no_such_case')


# ----------------------------------------------------------------------------------------------
# Overrides
# ----------------------------------------------------------------------------------------------

def test_overrides_as_key_value_strings():
    """--set style strings: values parsed as YAML, list indices as [i] or .i."""
    s = load_scenario('case1_2bar_L1_iratio5', ['model=rigid', 'solver.dt=0.05',
                                                'bars[0].elements=8', 'bars.1.elements=6',
                                                'bars[1].section.E=1e12'])
    assert s.model == 'rigid' and s.solver.dt == 0.05
    assert (s.bars[0].n_elements, s.bars[1].n_elements) == (8, 6)
    assert s.bars[1].section.E == 1e12 and s.bars[0].section.E == 6.8948e10


def test_overrides_as_dict_and_new_mapping():
    """A dict of dotted keys; a missing mapping (orbit) is created and then validated."""
    s = load_scenario('part1_hub_beam', {'orbit.altitude': 4e5, 'hub.translation': 'free',
                                         'loads[0].time_function.omega': 5.0})
    assert s.orbit.altitude == 4e5 and s.orbit.initial_rate == 'lvlh'
    assert not s.hub.translation_fixed and s.loads[0].time_function.omega == 5.0


def test_unknown_override_key_lists_allowed_keys():
    """An override of a key the schema does not have is rejected with the allowed keys."""
    with pytest.raises(ScenarioError) as info:
        load_scenario('spinup_kane', ['solver.dtt=0.1'])
    message = str(info.value)
    for fragment in ('solver.dtt is not a known key', 'dt', 'max_step_cuts',
                     'set by override solver.dtt'):
        assert fragment in message, message


@pytest.mark.parametrize('override, fragment', [
    ('bars[3].length=1.0', 'index 3 out of range, bars has 1 entries'),
    ('model.kind=1', 'model is not a mapping'),
    ('solver.dt', 'override must be KEY=VALUE'),
    ('bars[x].length=1', 'is not a dotted key path'),
    ('solver.dt=-1', 'solver.dt must be > 0, got -1.0 (valid range [1e-12, 1e+06] s) (set by '
                     'override solver.dt)'),
])
def test_bad_overrides(override, fragment):
    """Malformed or impossible overrides raise ScenarioError saying why."""
    with pytest.raises(ScenarioError) as info:
        load_scenario('spinup_kane', [override])
    assert fragment in str(info.value), str(info.value)


def test_overrides_do_not_touch_the_input():
    """apply_overrides returns a copy; the mapping passed in is unchanged."""
    before = copy.deepcopy(BASE)
    apply_overrides(BASE, {'bars[0].length': 9.0, 'orbit.altitude': 1.0})
    assert BASE == before
