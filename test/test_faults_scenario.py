"""Fault injection, scenario input (issue 12, "Scenario input"): each fault fails cleanly.

Every defect of the issue is reproduced as a user would produce it, with the command line
(``python -m flex_deploy_sim simulate ...``, and the node's start for the degenerate length)
through ``fault_harness.run_cli``; each run must end with exit code 1, a message that names the
file, the key, the value and the limit, and no traceback. They fail while the scenario is
loaded, before any kernel is compiled or any model built. The commands run concurrently (a
module fixture starts them all, each test waits for its own), so the file takes about the
time of the slowest few. Unit tests check the pieces: ``short_repr``, the memory estimate,
the physical ranges, the zero-momentum start (its angular momentum at t = 0 computed here
from the node masses and inertias, and its rate against the closed form of CASES.md).
"""

from concurrent.futures import ThreadPoolExecutor
import math
import os
from pathlib import Path
import re
import sys

from domains import domain_id
from fault_harness import child_env, ROOT, run_cli
import numpy as np
import pytest

from flex_deploy_sim.errors import ScenarioError, short_repr
from flex_deploy_sim.fem.model import build_model
from flex_deploy_sim.fem.modes import check_modes_memory
from flex_deploy_sim.scenario import loader
from flex_deploy_sim.scenario.loader import list_bundled, load_scenario, model_memory
from flex_deploy_sim.simulation import default_inputs
from flex_deploy_sim.solver.state import initial_state
from flex_deploy_sim.studies import closed_form

CASE = 'case1_2bar_L1_iratio1'
CASE_FILE = str(ROOT / 'config' / 'scenarios' / f'{CASE}.yaml')
WORK = Path(os.environ.get('TMPDIR', '/tmp')) / f'flex_faults_scenario_{os.getpid()}'


def _error(source, overrides=None):
    """Return the message of the ScenarioError that loading ``source`` raises."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(source, overrides)
    return str(info.value)


def _bomb(levels, use='duration'):
    """Return a YAML alias bomb: ``levels`` nested anchors of 9 aliases each, 9**levels values."""
    lines = ['a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]']
    for i in range(1, levels):
        lines.append(f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']')
    return '\n'.join(lines) + f'\n{use}: *a{levels - 1}\n'


FILES = {
    'list_key.yaml': 'duration: 1.0\n? [a, b]\n: 1\n',
    # ~520 bytes expanding to 9**9 = 3.9e8 strings: the "billion laughs".
    'bomb9.yaml': _bomb(9),
}

# name -> the command line (after ``python -m flex_deploy_sim``); {work} is WORK. One per
# defect (each costs about 2 s of CPU, mostly imports); their variants are tested in-process.
RUNS = {
    'elements_1e7': ['simulate', CASE, '--set', 'bars.0.elements=10000000', '--quiet'],
    'list_key': ['simulate', '{work}/list_key.yaml'],
    'bomb9': ['simulate', '{work}/bomb9.yaml'],
    'length_mcap': ['simulate', CASE, '--set', 'bars.0.length=1e-300', '--mcap',
                    '{work}/tiny.mcap', '--quiet'],
    'dt_1e-12': ['simulate', CASE, '--set', 'solver.dt=1e-12', '--quiet'],
    'hinge_after_duration': ['simulate', CASE, '--set', 'duration=50',
                             '--set', 'bars.1.connection.limits=[-0.1, 3.0]', '--quiet'],
    'directory': ['simulate', '{work}'],
    # A successful run: the printed schedule from zero momentum (the bundled default).
    'printed_csv': ['simulate', CASE, '--set', 'bars.1.connection.schedule.type=printed',
                    '--set', 'bars.0.elements=1', '--set', 'bars.1.elements=1',
                    '--set', 'duration=0.05', '--csv', '{work}/printed.csv', '--quiet'],
}

NODE_ARGV = [sys.executable, '-m', 'flex_deploy_sim.ros.sim_node', '--ros-args',
             '-p', f'scenario:={CASE}', '-p', 'scenario_overrides:=[bars.0.length=1e-300]']


@pytest.fixture(scope='module')
def ran():
    """Start every command of RUNS (and the node) at once; return name -> Future[Finished]."""
    WORK.mkdir(parents=True, exist_ok=True)
    for name, text in FILES.items():
        (WORK / name).write_text(text)
    pool = ThreadPoolExecutor(max_workers=3)
    futures = {name: pool.submit(run_cli, [a.format(work=WORK) for a in args])
               for name, args in RUNS.items()}
    env = child_env(ROS_DOMAIN_ID=str(domain_id(100, 30)))   # apart from the node tests
    futures['node'] = pool.submit(run_cli, None, argv=NODE_ARGV, env=env)
    yield {name: f.result for name, f in futures.items()}
    pool.shutdown(wait=True)
    for path in sorted(WORK.glob('*')):
        path.unlink()
    WORK.rmdir()


# ----------------------------------------------------------------------------------------------
# 1. Sizes with no limit
# ----------------------------------------------------------------------------------------------

def test_sizes_beyond_the_limits_are_refused_with_the_memory_they_would_take(ran):
    """10 million and 1e23 elements: refused by the element limit, saying what they'd take."""
    ran['elements_1e7']().assert_clean(
        1, CASE_FILE, 'bars[0].elements must be <= 10000', 'got 10000000',
        'would need about 228.3 GiB', 'the memory limit is 2.0 GiB',
        'set by override bars.0.elements')
    message = _error(CASE, ['bars[0].elements=100000000000000000000000'])
    for fragment in ('bars[0].elements must be <= 10000', 'got 100000000000000000000000',
                     'TiB', 'set by override bars[0].elements'):
        assert fragment in message, message
    message = _error('case1_3bar_L1_iratio1', [f'bars.{k}.elements=8000' for k in range(3)])
    assert 'the bars have 24000 elements in all, more than the limit of 20000' in message


def test_memory_estimate_covers_the_model_arrays_and_the_limits_admit_the_studies():
    """model_memory >= the arrays a built model holds; 3 bars of 64 elements pass every check.

    The model's share of the estimate (nodes and elements, without the solver's tangent and
    band) is compared with the bytes of every array of a built 2 x 50-element model.
    """
    model = build_model(load_scenario(CASE, ['bars.0.elements=50', 'bars.1.elements=50']))
    held = 0
    for value in list(vars(model).values()) + list(vars(model.ref).values()):
        if isinstance(value, np.ndarray):
            held += value.nbytes
        elif hasattr(value, 'data') and hasattr(value, 'indices'):     # scipy sparse
            held += value.data.nbytes + value.indices.nbytes + value.indptr.nbytes
    share = (model.n_nodes * loader._BYTES_PER_NODE_MODEL
             + model.elements.shape[0] * loader._BYTES_PER_ELEMENT_MODEL)
    assert held <= share <= model_memory([50, 50], True), (held, share)
    # Every bundled scenario, and the studies' largest meshes, are within the limits (the
    # modal analysis checked on the largest, three bars of 64 elements and a hub).
    for name in list_bundled():
        n_bars = len(load_scenario(name).bars)
        load_scenario(name, [f'bars.{k}.elements=64' for k in range(n_bars)])
    check_modes_memory(build_model(load_scenario(
        'case1_3bar_L1_iratio1', [f'bars.{k}.elements=64' for k in range(3)])))
    load_scenario(CASE, ['bars.0.elements=1000', 'bars.1.elements=1000'])   # bench/ sizes


def test_a_modal_analysis_too_large_for_memory_is_refused_before_allocating():
    """2 x 400 elements: simulate runs, but the dense modal analysis (node, --mcap) refuses."""
    model = build_model(load_scenario(CASE, ['bars.0.elements=400', 'bars.1.elements=400']))
    with pytest.raises(ScenarioError) as info:
        check_modes_memory(model)
    message = str(info.value)
    for fragment in (CASE_FILE, 'bars[0].elements is 400', '9603 unknowns', '3.4 GiB',
                     'the memory limit is 2.0 GiB'):
        assert fragment in message, message


# ----------------------------------------------------------------------------------------------
# 2. A list (or a mapping) as a mapping key
# ----------------------------------------------------------------------------------------------

def test_list_or_mapping_as_a_key_is_refused_with_its_line(ran, tmp_path):
    """``? [a, b]`` and ``? {a: 1}`` as keys: a YAML error at line 2, no TypeError."""
    ran['list_key']().assert_clean(1, f'{WORK}/list_key.yaml', 'line 2',
                                   'a list used as a mapping key')
    path = tmp_path / 'map_key.yaml'
    path.write_text('duration: 1.0\n? {a: 1}\n: 1\n')
    assert f'{path}: YAML syntax error at line 2' in _error(path)
    assert 'a mapping used as a mapping key' in _error(path)


# ----------------------------------------------------------------------------------------------
# 3. Alias bombs, recursive aliases, messages cut to 200 characters
# ----------------------------------------------------------------------------------------------

def test_alias_bomb_is_refused_in_a_short_message(ran, tmp_path):
    """9 levels of 9 aliases (520 bytes, 3.9e8 values) and a recursive anchor: refused."""
    assert len(FILES['bomb9.yaml']) < 600
    done = ran['bomb9']().assert_clean(1, f'{WORK}/bomb9.yaml',
                                       'expands to more than 100000 values', 'aliases')
    assert len(done.output) < 1000, len(done.output)
    path = tmp_path / 'recursive.yaml'
    path.write_text('a: &a [1, *a]\nduration: 1.0\n')
    assert 'line 1 contains an alias of itself' in _error(path)
    assert load_scenario(CASE, ['bars.1.section=&s {E: 7e10, G: 2.7e10, A: 1e-4, Iy: 1e-9, '
                                'Iz: 1e-9, density: 2700}']).bars[1].section.E == 7e10


def test_a_large_value_is_cut_to_200_characters_in_the_message(tmp_path):
    """A 7.4e4-value alias tree (under the limit) as a schedule: the message stays short.

    It used to print the whole expanded value (3.1 MB for a bigger tree).
    """
    levels = ['&a0 [' + ', '.join(['lol'] * 9) + ']']
    levels += [f'&a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']' for i in range(1, 4)]
    tree = '[' + ', '.join(levels + ['[' + ', '.join(['*a3'] * 9) + ']']) + ']'
    text = (ROOT / 'config' / 'scenarios' / f'{CASE}.yaml').read_text()
    text, n = re.subn(r'      schedule:.*?to: 3\.141592653589793\n', f'      schedule: {tree}\n',
                      text, count=1, flags=re.S)
    assert n == 1
    path = tmp_path / 'wide.yaml'
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert 'bars[1].connection.schedule must be a mapping' in message, message
    quoted = message.split(', got ', 1)[1]
    assert quoted.startswith("[['lol', 'lol',") and quoted.endswith('... (list)'), message
    assert len(quoted) == 200 + len(' (list)'), len(quoted)


def test_short_repr_is_bounded_for_huge_and_recursive_values():
    """short_repr: at most ``limit`` characters, ``...`` at a cut; exact below the limit."""
    loop = [1, 2]
    loop.append(loop)
    huge = [[['lol'] * 1000] * 1000] * 1000                  # 1e9 strings, shared rows
    for value in (loop, huge, 'x' * 10 ** 6, {'k': huge}):
        text = short_repr(value, 50)
        assert len(text) <= 50 and text.endswith('...'), text
    assert short_repr(10 ** 5000) == '<int of 16610 bits>'      # too long for repr()
    for value in ([1.5, 'a', (2,)], {'a': [1, None]}, 'abc', 3.25, np.arange(3)):
        assert short_repr(value) == repr(value)


def test_too_long_integers_and_too_large_files_are_refused(tmp_path):
    """A 5001-digit integer: a YAML error with its line; a 17 MiB file: refused unread."""
    path = tmp_path / 'big_int.yaml'
    path.write_text('duration: 1' + '0' * 5000 + '\n')
    message = _error(path)
    assert 'line 1' in message and '5001 digits, too many to read' in message, message
    big = tmp_path / 'big.yaml'
    with open(big, 'wb') as handle:
        handle.truncate(17 * 1024 ** 2)                      # sparse: nothing is written
    with pytest.raises(ScenarioError, match=r'big\.yaml: the scenario file is 17\.0 MiB, more '
                                            r'than the limit of 16\.0 MiB'):
        load_scenario(big)


# ----------------------------------------------------------------------------------------------
# 4. Degenerate lengths (and the other positive floats)
# ----------------------------------------------------------------------------------------------

def test_length_1e300_is_refused_by_simulate_mcap_and_by_the_node(ran):
    """``bars[0].length=1e-300``: refused with its range, by ``simulate --mcap`` and the node."""
    ran['length_mcap']().assert_clean(1, CASE_FILE, 'bars[0].length must be in [1e-06, 1e+06] m',
                                      'got 1e-300')
    assert not (WORK / 'tiny.mcap').exists()
    ran['node']().assert_clean(1, 'cannot start', 'bars[0].length must be in [1e-06, 1e+06] m',
                               'got 1e-300')


@pytest.mark.parametrize('key, value, fragment', [
    ('bars.0.section.E', '5e-324', 'bars[0].section.E must be in [0.001, 1e+16] Pa'),
    ('bars.0.section.G', '1e300', 'bars[0].section.G must be in [0.001, 1e+16] Pa'),
    ('bars.0.section.A', '1e-300', 'bars[0].section.A must be in [1e-12, 1e+06] m^2'),
    ('bars.1.section.Iy', '1e-300', 'bars[1].section.Iy must be in [1e-24, 1e+12] m^4'),
    ('bars.0.section.J', '5e-324', 'bars[0].section.J must be in [1e-24, 1e+12] m^4'),
    ('bars.0.section.density', '1e-300', 'bars[0].section.density must be in [1e-06, 1e+06]'),
    ('bars.0.section.mass_per_length', '5e-324', 'bars[0].section.mass_per_length must be in'),
    ('bars.0.section.shear_factor', '1e-300', 'bars[0].section.shear_factor must be in'),
    ('bars.0.section.rotary_inertia_per_length', '[1e-300, 1, 1]',
     'bars[0].section.rotary_inertia_per_length[0] must be in [1e-30, 1e+15] kg m'),
    ('hub.mass', '5e-324', 'hub.mass must be in [1e-06, 1e+15] kg'),
    ('hub.inertia', '[1e-300, 1e-300, 1e-300]', 'principal moments (eigenvalues) in [1e-12'),
    ('bars.1.connection.schedule.duration', '1e-300',
     'bars[1].connection.schedule.duration must be in [1e-06, 1e+12] s'),
    ('orbit.altitude', '1e-300', 'orbit.altitude must be in [1, 1e+12] m'),
    ('bars.0.length', '0', 'bars[0].length must be > 0, got 0.0'),
])
def test_degenerate_positive_floats_are_refused_with_their_range(key, value, fragment):
    """Zero, denormal and absurd values of the positive float keys: ScenarioError, range."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(CASE, [f'{key}={value}'])
    message = str(info.value)
    assert fragment in message and f'set by override {key}' in message, message


# ----------------------------------------------------------------------------------------------
# 5. A run that cannot end
# ----------------------------------------------------------------------------------------------

def test_a_run_of_more_than_1e8_steps_is_refused_with_its_step_count(ran):
    """A step of 1e-12 s (2e14 steps), a duration of 1e13 s: refused with count and limit."""
    ran['dt_1e-12']().assert_clean(1, CASE_FILE, 'duration / solver.dt = 200.0 s / 1e-12 s',
                                   '2e+14 steps', 'limit of 1e+08 steps',
                                   'set by override solver.dt')
    message = _error(CASE, ['duration=1e13'])
    for fragment in ('10000000000000.0 s / 0.1 s = 1e+14 steps', 'limit of 1e+08 steps',
                     'set by override duration'):
        assert fragment in message, message
    message = _error(CASE, ['duration=1e308'])       # past the range of duration itself
    for fragment in ('duration must be in [1e-12, 1e+14] s', 'got 1e+308',
                     'set by override duration'):
        assert fragment in message, message
    assert load_scenario(CASE, ['solver.dt=2e-6']).solver.dt == 2e-6      # 1e8 steps: allowed


# ----------------------------------------------------------------------------------------------
# 6. Hinge limits over the whole schedule
# ----------------------------------------------------------------------------------------------

def test_hinge_schedule_beyond_its_limits_after_the_duration_is_refused(ran):
    """Limits [-0.1, 3] with a run of 50 s (the schedule reaches pi at 100 s); 10 rad at 500 s."""
    ran['hinge_after_duration']().assert_clean(
        1, CASE_FILE, 'bars[1].connection.schedule reaches [0.0, 3.141592653589793] rad after '
        "the run's duration (50.0 s", 'holds 3.141592653589793 rad after t = 100.0 s',
        'outside limits [-0.1, 3.0]', 'for all t >= 0',
        'set by override bars.1.connection.limits')
    # The reproduction: 10 rad at 500 s, after a run of 200 s, limits of 2 pi.
    message = _error(CASE, ['bars.1.connection.schedule.to=10',
                            'bars.1.connection.schedule.duration=500'])
    assert 'reaches [0.0, 10.0] rad after' in message and (
        'outside limits [-6.283185307179586, 6.283185307179586]') in message, message


def test_a_spinup_on_a_hinge_is_refused_and_a_bounded_schedule_is_kept():
    """A hinge spin-up turns for ever (refused); a hold and a schedule inside the limits pass."""
    spin = {'bars.1.connection.schedule': {'type': 'spinup', 'omega_s': 0.01, 'T': 10.0}}
    with pytest.raises(ScenarioError, match=r'reaches \[0\.0, inf\] rad after .*omega_s = 0\.01'):
        load_scenario(CASE, spin)
    held = load_scenario(CASE, {'bars.1.connection.schedule': {'type': 'spinup',
                                                               'omega_s': 0.0, 'T': 10.0}})
    assert held.bars[1].connection.schedule.value_range(0.0, math.inf) == (0.0, 0.0)
    assert load_scenario(CASE, ['duration=50']).duration == 50.0


# ----------------------------------------------------------------------------------------------
# 7. Zero momentum at t = 0
# ----------------------------------------------------------------------------------------------

def _angular_momentum(model, state):
    """Return H (3,) [kg m^2/s] of ``state`` from the node masses and rotary inertias.

    ``H = sum_pq M_pq (x_p - o) x v_q + sum_p R_p J_p W_p``, ``o`` the hub centre when its
    translation is fixed, else the centre of mass (the frame where momentum is conserved).
    """
    M = model.mass_nodes.toarray()
    x, v = state.x, state.v
    o = x[0] if model.hub_translation_fixed else (M @ x).sum(0) / M.sum()
    H = np.cross(x - o, M @ v).sum(0)
    for p in range(model.n_nodes):
        H = H + state.R[p] @ (model.J_nodes[p] @ state.W[p])
    return H, o


def _printed(case, extra=()):
    """Return ``(model, initial state, scenario)`` of ``case`` with the printed schedule."""
    n_bars = len(load_scenario(case).bars)
    sc = load_scenario(case, [f'bars.{k}.connection.schedule.type=printed'
                              for k in range(1, n_bars)] + ['bars.0.elements=2'] + list(extra))
    model = build_model(sc)
    return model, initial_state(model, default_inputs(sc)), sc


@pytest.mark.parametrize('case, extra', [
    ('case1_2bar_L1_iratio1', ()), ('case1_3bar_L2_iratio5', ()),
    ('case1_2bar_L1_iratio5', ('model=rigid',)),
    ('case2_2bar_L1_mratio02', ()), ('case2_3bar_L1_mratio05', ()),
    ('case2_2bar_L1_mratio05', ('orbit.initial_rate=inertial',)),
])
def test_zero_momentum_start_of_the_printed_schedule(case, extra):
    """H(0) = 0 to round-off with the printed schedule (hinge rate -pi/Td at t = 0).

    In orbit the momentum is the one relative to the frame ``orbit.initial_rate`` selects:
    for LVLH the structure's rigid rotation at the orbit rate n about its centre of mass is
    taken out of the velocities first. Scale: the bars' own hinge momentum (the H the old
    zero-rate start had: 1.6e4 kg m^2/s for case1_2bar_L1_iratio1); round-off: 1e-12 of it.
    """
    model, s, sc = _printed(case, extra)
    assert sc.hub.zero_momentum
    n = sc.orbit.mean_motion if sc.orbit is not None and sc.orbit.initial_rate == 'lvlh' else 0.0
    omega = np.array([0.0, 0.0, n])
    _, o = _angular_momentum(model, s)
    rel = SimpleState(x=s.x, R=s.R, v=s.v - np.cross(omega, s.x - o),
                      W=s.W - np.einsum('pji,j->pi', s.R, omega))
    H, _ = _angular_momentum(model, rel)
    # The scale: the same start with the hub at rest (the momentum the hinges alone carry).
    still = load_scenario(sc.source, [f'bars.{k}.connection.schedule.type=printed'
                                      for k in range(1, len(sc.bars))]
                          + ['bars.0.elements=2', 'hub.initial_rate=[0, 0, 0]'] + list(extra))
    s0 = initial_state(build_model(still), default_inputs(still))
    H0, _ = _angular_momentum(model, SimpleState(x=s0.x, R=s0.R,
                                                 v=s0.v - np.cross(omega, s0.x - o),
                                                 W=s0.W - np.einsum('pji,j->pi', s0.R, omega)))
    assert np.linalg.norm(H0) > 1e3, H0
    assert np.linalg.norm(H) <= 1e-12 * np.linalg.norm(H0), (H, H0)


class SimpleState:
    """The fields of a State that ``_angular_momentum`` reads."""

    def __init__(self, x, R, v, W):
        self.x, self.R, self.v, self.W = x, R, v, W


@pytest.mark.parametrize('case', ['case1_2bar_L1_iratio1', 'case1_2bar_L2_iratio5',
                                  'case1_3bar_L2_iratio5'])
def test_zero_momentum_rate_is_the_closed_form_rate(case):
    """The hub rate equals ``closed_form.chain_rate(theta = 0)`` times the hinge rate.

    Rigid bars without rotary inertia (the closed form's assumptions, CASES.md): to 1e-12
    relative. With the bars' rotary inertia (the bundled case, elastic) the rate is smaller:
    to first order in ``r = rho_Iz / (rho_A l^2)``, two bars of mass m and length l folded
    at theta = 0, the hinge's momentum ``-theta' rho_A l^3 / 6`` gains ``+theta' rho_Iz l``
    (bar 2 turns at theta') and the inertia ``I_hub + 2 m l^2 / 3`` gains ``2 rho_Iz l``, so
    ``w = w_cf (1 - 6 r - 2 rho_Iz l / I)``: -9.3e-6 relative at L1, IRATIO 1; checked to 1e-9
    (the second-order terms, r^2 ~ 1e-10). Three bars: within ``10 r`` of the closed form.
    """
    for extra in (('model=rigid', 'solver.rotary_inertia=false'), ()):
        model, s, sc = _printed(case, extra)
        rate0 = sc.bars[1].connection.schedule.evaluate(0.0)[1]
        n_bars, I_hub, m, length = closed_form.case1_parameters(sc)
        w_cf = float(closed_form.chain_rate(n_bars, I_hub, m, length, 0.0)) * rate0
        assert s.W[0][:2].tolist() == [0.0, 0.0]
        if extra:
            assert s.W[0][2] == pytest.approx(w_cf, rel=1e-12, abs=0.0)
            continue
        rho_Iz = sc.bars[0].section.rho_I[2]
        r = rho_Iz / (sc.bars[0].section.rho_A * length ** 2)
        if n_bars == 2:
            inertia = I_hub + 2.0 * m * length ** 2 / 3.0 + 2.0 * rho_Iz * length
            expected = w_cf * (1.0 - 6.0 * r - 2.0 * rho_Iz * length / inertia)
            assert s.W[0][2] == pytest.approx(expected, rel=1e-9, abs=0.0)
            assert abs(s.W[0][2] / w_cf - 1.0) > 1e-6           # the correction is seen
        else:
            assert s.W[0][2] == pytest.approx(w_cf, rel=10.0 * r, abs=0.0)


def test_zero_momentum_is_the_free_hub_default_and_a_vector_is_kept():
    """Default and round trip; an explicit vector is used as given; prescribed refuses it."""
    sc = load_scenario(CASE, ['hub.initial_rate=null'])
    assert sc.hub.zero_momentum and sc.to_dict()['hub']['initial_rate'] == 'zero_momentum'
    assert loader.scenario_from_dict(sc.to_dict()) == sc
    given = load_scenario(CASE, ['hub.initial_rate=[0, 0, 0.01]'])
    assert not given.hub.zero_momentum
    s = initial_state(build_model(given), default_inputs(given))
    assert s.W[0].tolist() == [0.0, 0.0, 0.01]
    with pytest.raises(ScenarioError, match='zero_momentum is only for hub.rotation.mode: free'):
        load_scenario('spinup_kane', ['hub.initial_rate=zero_momentum'])
    with pytest.raises(ScenarioError, match="must be zero_momentum or a list of 3 numbers.*'z'"):
        load_scenario(CASE, ['hub.initial_rate=z'])


def test_printed_schedule_run_starts_with_zero_momentum(ran):
    """``simulate`` with the printed schedule: the CSV's angular momentum at t = 0 is round-off.

    Scale 1.6e4 kg m^2/s (the momentum of the old zero-rate start); bound 1e-12 of it.
    """
    ran['printed_csv']().assert_clean(0)
    rows = (WORK / 'printed.csv').read_text().splitlines()
    header = rows[0].split(',')
    first = dict(zip(header, map(float, rows[1].split(','))))
    assert first['t'] == 0.0 and abs(first['angular_momentum']) < 1e-12 * 1.6e4, first
    assert first['hub_rate'] == pytest.approx(-1.5707816830014e-3, rel=1e-9)


# ----------------------------------------------------------------------------------------------
# 8. A directory as the scenario; 9. the hub angle's axis in config/README.md
# ----------------------------------------------------------------------------------------------

def test_a_directory_is_reported_as_a_directory(ran):
    """A directory passed as the scenario: said to be a directory, its .yaml files listed."""
    ran['directory']().assert_clean(1, f"'{WORK}' is a directory, not a scenario file",
                                    'list_key.yaml')


def test_hub_angle_axis_is_the_first_hinge_axis_as_config_readme_says():
    """The hub angle's axis is the first hinge's (in B), not hub.rotation.axis; the doc agrees."""
    tilted = load_scenario(CASE, ['bars.1.connection.axis=[0, 1, 1]',
                                  'hub.rotation.axis=[1, 0, 0]'])
    model = build_model(tilted)
    assert model.deploy_axis_B == pytest.approx(np.array([0.0, 1.0, 1.0]) / math.sqrt(2.0),
                                                abs=1e-15)
    row = next(line for line in (ROOT / 'config' / 'README.md').read_text().splitlines()
               if line.startswith('| `hub.rotation.axis`'))
    assert 'not the axis of the hub angle' in row and "first hinge's axis in B" in row, row
