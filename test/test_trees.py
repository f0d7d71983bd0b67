"""Trees of bars: several arms on the hub, bars hinged to any node, hub hinges.

Sources and tolerances:
- chains keep their numbers: a chain spelled with explicit ``parent`` and ``node`` is the
  chain, bit for bit; the tree code path (``bar_chain_link`` off) gives the chain to 1e-12;
- the compiled step equals the Python step on trees (test_fast_step.py's criteria: same
  iterations, states to 1e-9 relative);
- mirror symmetry: the symmetric wings' hub does not turn (1e-12 rad), full, rigid and
  compiled;
- angular momentum about the fixed hub centre is conserved by the midpoint scheme to 1e-9
  of the momentum's scale (the sum of the nodes' |x x m v|) through every bundled tree's
  deployment;
- rigid bars: the hub angle of the late wing equals the zero-momentum quadrature
  (``closed_form.tree_hub_angle_history``) to 1e-6 rad, and the error falls as dt^2
  without the section rotary inertia the quadrature leaves out;
- every mistake a tree can hold is refused naming the bar and the key.
"""

import copy
import hashlib

import numpy as np
import pytest

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.fem.model import build_model
from flex_deploy_sim.fem.observables import tip_deflection
from flex_deploy_sim.scenario.loader import load_scenario, scenario_from_dict
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.solver.integrators import Stepper
from flex_deploy_sim.solver.linear import bordered_layout, half_bandwidth
from flex_deploy_sim.studies import closed_form

TREES = ('wings_symmetric', 'wings_late', 'four_booms', 'mast_array')


def _raw(name):
    return load_scenario(name).to_dict()


def _digest(sim, n_steps):
    h = hashlib.sha256()
    for _ in range(n_steps):
        sim.step()
        s = sim.state
        for a in (s.x, s.R, s.v, s.W, s.a, s.A, s.reaction_m):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(np.asarray(sim.observe().hinge_torques).tobytes())
    return h.hexdigest()


def _python(sim):
    sim.stepper = Stepper(sim.model, sim.scenario.solver, compiled=False)
    return sim


@pytest.mark.parametrize('compiled', [True, False])
def test_a_chain_spelled_as_a_tree_is_the_chain_bit_for_bit(compiled):
    """``parent: bar1`` / ``node: 8`` (bar1's tip) on case1_3bar: the same bits."""
    data = _raw('case1_3bar_L1_iratio5')
    data['bars'][1]['connection'].update(parent='bar1', node=8)
    data['bars'][2]['connection'].update(parent='bar2', node=-1)
    tree = Simulation(scenario_from_dict(data))
    chain = Simulation('case1_3bar_L1_iratio5')
    assert tree.model.is_chain
    if not compiled:
        _python(tree), _python(chain)
    assert _digest(tree, 10) == _digest(chain, 10)


def test_the_tree_path_gives_the_chain_to_round_off(monkeypatch):
    """The chain through the tree kinematics (bars read off their parent's tip node)."""
    from flex_deploy_sim.fem import model as model_module
    chain = Simulation('case1_3bar_L1_iratio5', ['model=rigid'])
    original = model_module.build_model

    def as_tree(scenario):
        m = original(scenario)
        object.__setattr__(m, 'bar_chain_link', (False,) * len(m.bar_nodes))
        return m
    monkeypatch.setattr('flex_deploy_sim.simulation.build_model', as_tree)
    tree = Simulation('case1_3bar_L1_iratio5', ['model=rigid'])
    assert not any(tree.model.bar_chain_link)
    for _ in range(20):
        chain.step()
        tree.step()
    assert np.abs(tree.state.x - chain.state.x).max() < 1e-12 * chain.model.L_char
    assert abs(tree.state.hub_angle - chain.state.hub_angle) < 1e-12


def _late_wing_variant(kind):
    """Trees of every shape the step handles, built from wings_late."""
    data = _raw('wings_late')
    data['duration'] = 2.0
    if kind == 'mid_node':
        # bar2 on bar1's middle node, a fifth bar on bar2's tip node 4 (mid-bar branch).
        data['bars'][1]['connection']['node'] = 4
        extra = copy.deepcopy(data['bars'][3])
        extra.update(name='bar5', length=20.0)
        extra['connection'].update(parent='bar2', node=4, axis=[0.0, 0.0, 1.0])
        data['bars'].append(extra)
    elif kind == 'hub_free':
        data['hub']['translation'] = 'free'
    elif kind == 'orbit':
        data['orbit'] = {'altitude': 500000.0, 'gravity_gradient': True}
        data['hub']['initial_rate'] = [0.0, 0.0, 0.0]
    elif kind == 'loads':
        data['loads'] = [{'target': 'node', 'bar': 3, 'node': -1, 'frame': 'B',
                          'force': [0.0, 5.0, 0.0], 'moment': [0.0, 0.0, 0.0]},
                         {'target': 'hub', 'frame': 'B', 'force': [0.0, 0.0, 0.0],
                          'moment': [0.0, 0.0, 50.0]}]
    elif kind == 'no_hub':
        # A free-flying tree: the wing without a hub, bar3 hinged to bar1's root.
        data['hub'] = None
        data['bars'][0]['connection'] = {'type': 'free'}
        data['bars'][2]['connection'] = copy.deepcopy(data['bars'][1]['connection'])
        data['bars'][2]['connection'].update(parent='bar1', node=0, offset=0.5)
        for k in (1, 2, 3):
            data['bars'][k]['connection']['schedule'].update(start=0.0, duration=4.0)
    elif kind == 'hub_hinges':
        for k in (0, 2):
            c = data['bars'][k]['connection']
            c.update(type='hinge', parent='hub', axis=[0.0, 0.0, 1.0 if k == 0 else -1.0],
                     initial_angle=0.0,
                     schedule={'type': 'cycloidal', 'duration': 20.0, 'to': 0.3})
            c['point'] = [1.0, 0.0, 0.0] if k == 0 else [-1.0, 0.0, 0.0]
    return scenario_from_dict(data)


DIFFERENTIAL = [
    ('wings_late', [], 10),
    ('wings_late', ['solver.scheme=trapezoidal'], 10),
    ('wings_late', ['solver.scheme=generalized_alpha'], 8),
    ('wings_late', ['solver.tangent_reuse=3'], 10),
    ('wings_late', ['model=rigid'], 10),
    ('four_booms', [], 8),
    ('four_booms', ['model=rigid', 'solver.scheme=trapezoidal'], 8),
    ('mast_array', [], 10),
    ('mast_array', ['model=rigid'], 10),
    ('mid_node', [], 8),
    ('hub_free', [], 8),
    ('orbit', [], 8),
    ('loads', [], 8),
    ('no_hub', [], 8),
    ('hub_hinges', [], 10),
    ('hub_hinges', ['model=rigid'], 10),
]


def _make(name, overrides):
    if name in TREES:
        return Simulation(name, overrides or None)
    scenario = _late_wing_variant(name)
    if overrides:
        from flex_deploy_sim.scenario.loader import apply_overrides
        scenario = scenario_from_dict(apply_overrides(scenario.to_dict(), overrides))
    return Simulation(scenario)


def _rel(u, v):
    return np.abs(np.asarray(u) - np.asarray(v)).max() / max(np.abs(v).max(), 1e-300)


@pytest.mark.parametrize('name, overrides, n_steps', DIFFERENTIAL)
def test_compiled_step_equals_the_python_step_on_trees(name, overrides, n_steps):
    """Same iterations; x, R, v, W, a, A, reactions to 1e-9 relative (test_fast_step.py)."""
    fast = _make(name, overrides)
    slow = _python(_make(name, overrides))
    assert fast.stepper.compiled
    assert not fast.model.is_chain or name == 'mast_array'
    for _ in range(n_steps):
        fast.advance()
        slow.advance()
        assert fast.last_report.iterations == slow.last_report.iterations
        assert fast.last_report.step_cuts == slow.last_report.step_cuts
    a, b = fast.state, slow.state
    for field in ('x', 'R', 'v', 'W', 'a', 'A'):
        assert _rel(getattr(a, field), getattr(b, field)) < 1e-9, field
    assert abs(a.hub_angle - b.hub_angle) <= 1e-9 * max(abs(b.hub_angle), 1e-6)
    assert _rel(a.reaction_m, b.reaction_m) < 1e-6
    np.testing.assert_allclose(fast.observe().hinge_torques, slow.observe().hinge_torques,
                               rtol=1e-6, atol=1e-6 * np.abs(slow.observe().hinge_torques).max())


def test_several_arms_make_a_bordered_band_with_the_chains_bandwidth():
    """Four booms: the hub's 3 rotation dofs are the border, the band is one chain's."""
    booms = build_model(load_scenario('four_booms'))
    kl, index, order, n_border = bordered_layout(booms)
    assert n_border == 3
    assert set(index[0][3:]) == set(range(booms.n_free - 3, booms.n_free))
    chain_kl, _ = half_bandwidth(build_model(load_scenario('case1_2bar_L1_iratio5')))
    plain_kl, _ = half_bandwidth(booms)
    assert kl == chain_kl
    assert plain_kl > 10 * kl          # without the border the hub widens the band
    # A chain has no border and keeps its order.
    chain = build_model(load_scenario('case1_3bar_L1_iratio5'))
    kl_c, _, order_c, nb_c = bordered_layout(chain)
    assert nb_c == 0 and np.array_equal(order_c, np.arange(chain.n_free))


@pytest.mark.parametrize('overrides, duration', [
    ([], 30.0), (['model=rigid'], 150.0), (['solver.scheme=trapezoidal'], 20.0)])
@pytest.mark.parametrize('compiled', [True, False])
def test_symmetric_wings_leave_the_hub_still(overrides, duration, compiled):
    """Mirror-image wings: |hub angle| < 1e-12 rad through the deployment (full, rigid)."""
    if not compiled and duration > 30.0:
        duration = 30.0
    sim = Simulation('wings_symmetric', overrides + [f'duration={duration}'])
    if not compiled:
        _python(sim)
    worst = 0.0
    while not sim.finished:
        sim.step()
        worst = max(worst, abs(sim.state.hub_angle))
    assert worst < 1e-12
    # ... while the wings do move (the check is not vacuous).
    assert abs(sim.observe().hinge_angles[0]) > 0.01


def test_symmetric_wings_each_ring_like_an_arm_on_a_held_hub():
    """A wing of the symmetric pair is Case 1's arm on a held hub (the hub cannot turn)."""
    wings = Simulation('wings_symmetric', ['duration=20.0'])
    held = Simulation('case1_2bar_L1_iratio5', [
        'duration=20.0', 'hub.rotation.mode=prescribed', 'hub.initial_rate=[0, 0, 0]',
        'hub.rotation.schedule={type: cycloidal, duration: 1.0, to: 0.0}'])
    wings.run()
    held.run()
    a, b = wings.observe(), held.observe()
    assert abs(a.tip_deflections[1] - b.tip_deflection) < 1e-6 * abs(b.tip_deflection)
    # The mirror image bends the other way about +z.
    assert abs(a.tip_deflections[3] + b.tip_deflection) < 1e-6 * abs(b.tip_deflection)
    np.testing.assert_allclose(a.hinge_torques, b.hinge_torques[0], rtol=1e-6)
    assert abs(b.tip_deflection) > 1.0     # it does ring: 3.4 m at 20 s


def _momentum_scale(model, state):
    Mv = model.mass_nodes @ state.v
    return float(np.abs(np.cross(state.x - state.x[0], Mv)).sum())


@pytest.mark.parametrize('name', TREES)
def test_midpoint_conserves_angular_momentum_through_every_bundled_tree(name):
    """|L| < 1e-9 of max sum |x x m v| over the deployment (midpoint, hub centre fixed)."""
    end = {'wings_symmetric': 105.0, 'wings_late': 115.0, 'four_booms': 105.0,
           'mast_array': 155.0}[name]
    sim = Simulation(name, [f'duration={end}'])
    L_max, scale = 0.0, 0.0
    while not sim.finished:
        sim.step()
        if sim.n_steps % 10 == 0 or sim.finished:
            obs = sim.observe()
            L_max = max(L_max, float(np.abs(obs.angular_momentum_N).max()))
            scale = max(scale, _momentum_scale(sim.model, sim.state))
    assert scale > 1e4                 # the arms carry momentum (kg m^2/s)
    assert L_max < 1e-9 * scale


def _rigid_error(name, overrides):
    sim = Simulation(name, ['model=rigid'] + overrides)
    t, psi = [], []
    while not sim.finished:
        sim.step()
        t.append(sim.state.t)
        psi.append(sim.observe().hub_angle)
    ref = closed_form.tree_hub_angle_history(sim.scenario, np.array(t))
    return float(np.abs(np.array(psi) - ref).max()), float(np.abs(ref).max())


def test_late_wing_rigid_hub_angle_is_the_zero_momentum_quadrature():
    """wings_late, rigid: 1e-6 rad of the quadrature (peak 0.094 rad).

    Without the section rotary inertia (which the quadrature leaves out) the error falls as
    dt^2: measured 3.7e-7 and 9.4e-8 rad at dt 0.1 and 0.05 s.
    """
    err, peak = _rigid_error('wings_late', ['duration=130.0'])
    assert err < 1e-6 and peak > 0.09
    e1, _ = _rigid_error('wings_late', ['duration=130.0', 'solver.rotary_inertia=false'])
    e2, _ = _rigid_error('wings_late', ['duration=130.0', 'solver.rotary_inertia=false',
                                        'solver.dt=0.05'])
    assert 3.0 < e1 / e2 < 5.0


@pytest.mark.parametrize('name', ['four_booms', 'mast_array'])
def test_rigid_trees_follow_the_quadrature(name):
    """Four booms and the mast: 1e-5 of the peak hub angle (0.38 and 0.58 rad)."""
    err, peak = _rigid_error(name, ['duration=160.0', 'solver.rotary_inertia=false'])
    assert err < 1e-5 * peak and peak > 0.3


def test_the_tree_quadrature_is_the_chains_closed_form():
    """The planar tree quadrature on case1_3bar: the chain's closed form to 1e-12 rad."""
    sc = load_scenario('case1_3bar_L1_iratio5')
    t = np.linspace(0.0, 120.0, 25)
    np.testing.assert_allclose(closed_form.tree_hub_angle_history(sc, t),
                               closed_form.hub_angle_history(sc, t), atol=1e-12)


def test_every_bar_has_its_tip_deflection():
    """tip_deflections: one per bar; the last is the chain's tip deflection."""
    sim = Simulation('case1_3bar_L1_iratio5', ['duration=10.0'])
    sim.run()
    obs = sim.observe()
    assert obs.tip_deflections.shape == (3,)
    assert obs.tip_deflections[-1] == pytest.approx(obs.tip_deflection, rel=1e-12)
    booms = Simulation('four_booms', ['duration=10.0'])
    booms.run()
    d = booms.observe().tip_deflections
    assert d.shape == (8,)
    # Quarter-turn symmetry: the four booms bend alike.
    np.testing.assert_allclose(d[1::2], d[1], rtol=1e-6)
    assert abs(d[1]) > 1e-3


def _broken(change):
    data = _raw('wings_late')
    change(data)
    return data


def _set(k, **values):
    return lambda d: d['bars'][k]['connection'].update(values)


@pytest.mark.parametrize('change, key, words', [
    (_set(1, parent='bar2'), 'bars[1].connection.parent',
     ["names bar 'bar2' itself", 'cycle']),
    (_set(1, parent='bar4'), 'bars[1].connection.parent',
     ["'bar4', which is not an earlier bar", 'listed before its children']),
    (_set(3, parent='wing'), 'bars[3].connection.parent',
     ["'wing', which is not an earlier bar", "valid for bars[3]: ['hub', 'bar1', 'bar2', "
      "'bar3']"]),
    (lambda d: d['bars'][2].update(name='bar1'), 'bars[2].name',
     ['must be unique', 'also bars[0].name']),
    (_set(3, node=9), 'bars[3].connection.node',
     ["is 9, beyond the 9 nodes of the parent bar 'bar3'", 'valid: 0..8']),
    (_set(3, node=-10), 'bars[3].connection.node', ['beyond the 9 nodes']),
    (_set(3, axis=[0.0, 0.0, 0.0]), 'bars[3].connection.axis',
     ['must not be a zero-length vector']),
    (_set(3, parent=3), 'bars[3].connection.parent', ['must be the name of an earlier bar']),
    (_set(2, parent='bar1'), 'bars[2].connection.parent',
     ["'clamp' with bars[2].connection.parent = 'bar1'"]),
    (_set(3, parent='hub', node=2), 'bars[3].connection.node',
     ['is not a known key', 'allowed keys in bars[3].connection: type, parent, point']),
    (lambda d: d.update(hub=None), 'bars[0].connection.type', ["'clamp' but the scenario has "
                                                               'no hub']),
])
def test_tree_mistakes_are_refused_naming_the_bar_and_the_key(change, key, words):
    """Each mistake: a ScenarioError with the key path and what is wrong."""
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_broken(change))
    text = str(info.value)
    assert key in text, text
    for w in words:
        assert w.lower() in text.lower(), text


def test_folded_bars_on_each_other_are_normal():
    """The accordion starts folded: bars lying on each other at t = 0 load without error."""
    model = build_model(load_scenario('mast_array'))
    tips = model.x0[model.bar_tips]
    assert np.linalg.norm(tips[2] - model.x0[model.bar_nodes[1][0]]) < 1e-9


@pytest.mark.parametrize('method', ['projected', 'floating'])
def test_reduced_models_refuse_a_tree_saying_why(method):
    """A reduced model needs one bar: a tree is refused with the reason."""
    data = _raw('wings_symmetric')
    data['reduced'] = {'method': method}
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    text = str(info.value)
    assert 'needs one bar' in text and 'a tree of bars' in text
    assert 'bars[1].connection.type is hinge' in text


def test_a_tree_round_trips_through_its_mapping():
    """to_dict -> load gives an equal scenario, parents and nodes included."""
    for name in TREES:
        sc = load_scenario(name)
        again = scenario_from_dict(sc.to_dict())
        assert again == sc
        assert build_model(again).bar_attach == build_model(sc).bar_attach


def test_the_chains_tip_deflection_is_unchanged_by_the_tree_kinematics():
    """``tip_deflection`` (the outermost tip) on a chain state: the last bar's entry."""
    sim = Simulation('case1_2bar_L1_iratio5', ['duration=5.0'])
    sim.run()
    angles = sim.observe().hinge_angles
    assert tip_deflection(sim.model, sim.state, angles) == pytest.approx(
        sim.observe().tip_deflections[-1], rel=1e-12)
