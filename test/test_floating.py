"""The floating-frame reduced model (``reduced.floating``) against closed forms and the full model.

References: Euler-Bernoulli clamped-free frequencies (``beta L = 1.87510, 4.69409, 7.85476``);
the full model (``Simulation``, trapezoidal, compiled) in the rigid-body limit (bars 1e4
times stiffer), in the linear regime (M0/1000) and at M0/10; conservation of the angular
momentum about the fixed hub centre once the loads stop; the numpy fallback of the kernels.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.fem.observables import observe, tip_deflection
from flex_deploy_sim.reduced.floating import (check_scenario, FloatingState,
                                              FloatingStepper)
from flex_deploy_sim.scenario.loader import load_scenario
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.solver.integrators import initial_state, State, StepReport

PART1 = 'part1_hub_beam'
IN_PLANE = ('bending_in_plane',)
STIFF = ['bars.0.section.E=3.0e14', 'bars.0.section.G=1.154e14']
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _run_both(overrides, until=None, **kw):
    """Run the full model and the floating model side by side.

    Returns ``(sim, fs, t, full, flo)`` with ``full``/``flo`` dicts of arrays: ``tip``
    (``tip_deflection``) [m], ``angle`` hub angle [rad], ``x_tip`` (n, 3) [m].
    """
    sim = Simulation(PART1, overrides=overrides)
    fs = FloatingStepper(sim.model, sim.scenario.reduced, sim.scenario.solver, **kw)
    angles = sim.inputs.hinge_motion(0.0)[0]
    s = fs.initial_state(sim.inputs)
    end = (sim.scenario.duration if until is None else until) - 1e-9 * sim.dt
    t, full, flo = [], {'tip': [], 'angle': [], 'x_tip': []}, {'tip': [], 'angle': [],
                                                               'x_tip': []}
    while sim.state.t < end:
        sim.advance()
        s, rep = fs.step(s, sim.dt, sim.inputs)
        assert s is not None, rep
        t.append(s.t)
        for out, st in ((full, sim.state), (flo, s)):
            out['tip'].append(tip_deflection(sim.model, st, angles))
            out['angle'].append(st.hub_angle)
            out['x_tip'].append(st.x[sim.model.tip_node].copy())
    conv = {k: np.array(v) for k, v in full.items()}, {k: np.array(v) for k, v in flo.items()}
    return sim, fs, np.array(t), conv[0], conv[1]


def test_clamped_modes_match_euler_bernoulli_and_are_mass_normalised():
    """Clamped-free bending frequencies of a fine mesh against Euler-Bernoulli.

    Tolerances: the Timoshenko corrections (shear and rotary inertia) of part1's beam,
    ``(r / L)^2 (beta L)^2 (1 + E / (k G)) / 2`` with ``r / L = 3.9e-3``: 1.1e-4, 7e-4,
    2e-3 for the first three; the 16 quadratic elements' discretisation error is far below.
    """
    sim = Simulation(PART1, overrides=['bars.0.elements=16'])
    fs = FloatingStepper(sim.model, n_modes=6, nonlinearity='linear')
    sec = sim.scenario.bars[0].section
    L = sim.scenario.bars[0].length
    c = np.sqrt(sec.E * sec.Iz / sec.rho_A)
    f = fs.modes.frequencies
    assert fs.modes.kinds == ('bending_in_plane', 'bending_out_of_plane') * 3
    for k, (beta_L, tol) in enumerate(((1.87510, 3e-4), (4.69409, 1.5e-3), (7.85476, 4e-3))):
        exact = (beta_L / L) ** 2 * c
        assert f[2 * k] == pytest.approx(exact, rel=tol)
        assert f[2 * k + 1] == pytest.approx(f[2 * k], rel=1e-9)      # round section
    Mb, Kb = fs._inv[4], fs._inv[5]
    lin = slice(1, 1 + fs.m)
    np.testing.assert_allclose(Mb[lin, lin], np.eye(fs.m), atol=1e-12)
    # The strains' energy reproduces the modal stiffness (central differences: 1e-8).
    np.testing.assert_allclose(Kb[lin, lin], np.diag(f ** 2), rtol=1e-6, atol=1e-6 * f[-1] ** 2)
    # The in-plane mode moves the tip normal to the beam in the plane, positive.
    U = fs._geo[0]
    assert U[-1, 1, 1] > 0.0 and abs(U[-1, 2, 1]) < 1e-8 * U[-1, 1, 1]


def test_rigid_body_limit_reproduces_the_full_model():
    """Bars 1e4 times stiffer: the hub angle and the tip path of the full model.

    The elastic tip deflection is then 6e-5 m (1.7e-6 of L), so both models are the same rigid
    body driven by the same sampled moment; what remains is the deflection's own difference
    and O(dt^2) scheme differences: tolerances 1e-5 of the peak hub angle and 1e-6 L of the
    tip position (measured 1.4e-7 and 2.4e-8).
    """
    sim, fs, t, full, flo = _run_both(STIFF, n_modes=4)
    peak = np.abs(full['angle']).max()
    assert peak > 0.25                                   # M0 turns it by about 0.29 rad
    assert np.abs(flo['angle'] - full['angle']).max() < 1e-5 * peak
    assert np.abs(flo['x_tip'] - full['x_tip']).max() < 1e-6 * 36.0
    # The small elastic deflection itself, to 5 % of its peak (measured 0.4 %).
    tip_peak = np.abs(full['tip']).max()
    assert 1e-5 < tip_peak < 1e-3
    assert np.abs(flo['tip'] - full['tip']).max() < 0.05 * tip_peak


def test_rigid_model_has_no_modes_and_matches_the_rigid_full_model():
    """``model: rigid``: zero modes, the hub angle of the full rigid model to 1e-7 relative."""
    sim, fs, t, full, flo = _run_both(['model=rigid'], until=5.0)
    assert fs.m == 0 and 'rigid' in fs.describe()
    peak = np.abs(full['angle']).max()
    assert np.abs(flo['angle'] - full['angle']).max() < 1e-7 * peak
    assert np.abs(flo['tip']).max() < 1e-12 * 36.0       # round-off of R^T (x - x_hub)


def test_small_amplitude_matches_the_full_model():
    """M0/1000 on 16 elements (tip 6 cm): the linear regime, 4 in-plane clamped modes.

    Tolerances 2e-3 (RMS) and 5e-3 (largest) of the full model's peak tip deflection: the
    truncation after 4 in-plane modes and the midpoint-versus-trapezoidal dispersion (the
    full model's two schemes differ by 5e-4 RMS at M0/10); measured 1.9e-4 and 5.9e-4.
    """
    ov = ['loads.0.moment=[0, 0, 1000.0]', 'bars.0.elements=16']
    sim, fs, t, full, flo = _run_both(ov, n_modes=4, kinds=IN_PLANE)
    peak = np.abs(full['tip']).max()
    assert 0.03 < peak < 0.1
    err = (flo['tip'] - full['tip']) / peak
    assert np.sqrt(np.mean(err ** 2)) < 2e-3
    assert np.abs(err).max() < 5e-3


def test_nonlinear_manifold_follows_the_full_model_at_a_tenth_of_m0():
    """M0/10 on 16 elements (tip 6 m on 36 m): the cubic manifold with 3 in-plane modes.

    RMS error below 1 % and largest below 5 % of the full model's peak (measured 0.76 % and
    3.1 %); the linear floating model, which misses the centrifugal stiffening, is off by
    more than 10 % RMS (measured 17 %), so this test separates the two.
    """
    ov = ['loads.0.moment=[0, 0, 1.0e5]', 'bars.0.elements=16']
    sim, fs, t, full, flo = _run_both(ov, n_modes=3, kinds=IN_PLANE)
    peak = np.abs(full['tip']).max()
    assert 5.0 < peak < 7.0
    err = (flo['tip'] - full['tip']) / peak
    assert np.sqrt(np.mean(err ** 2)) < 0.01
    assert np.abs(err).max() < 0.05
    lin = FloatingStepper(sim.model, n_modes=3, kinds=IN_PLANE, nonlinearity='linear')
    s = lin.initial_state(sim.inputs)
    angles = sim.inputs.hinge_motion(0.0)[0]
    tips = []
    while s.t < 10.0 - 1e-9:
        s, _ = lin.step(s, sim.dt, sim.inputs)
        tips.append(tip_deflection(sim.model, s, angles))
    assert np.sqrt(np.mean(((np.array(tips) - full['tip']) / peak) ** 2)) > 0.1


def test_angular_momentum_is_conserved_after_the_loads_stop():
    """Initial hub spin 0.3 rad/s, a tip force for 0.3 s, then free for 2.7 s.

    The model's own angular momentum ``R h`` about the fixed hub centre stays constant to
    1e-11 relative (Newton tolerance 1e-13 per step, 270 steps; measured 7e-13). The
    momentum ``observe`` computes from the node arrays differs from it by the sections'
    rotary inertia turned by their small elastic rotation (dropped in the model's inertia):
    1e-6 (measured 8e-8). The midpoint rule does not conserve energy exactly: bounded to
    1e-6 relative (measured 5e-8).
    """
    ov = ['hub.initial_rate=[0, 0, 0.3]', 'bars.0.elements=4', 'duration=3.0',
          'loads=[{target: node, bar: 0, node: -1, frame: B, force: [0, 2.0e4, 1.0e3], '
          'time_function: {type: window, t_on: 0.0, t_off: 0.3}}]']
    sim = Simulation(PART1, overrides=ov)
    fs = FloatingStepper(sim.model, n_modes=4)
    s = fs.initial_state(sim.inputs)
    H, H_obs, E, E_obs = [], [], [], []
    while s.t < 3.0 - 1e-9:
        s, rep = fs.step(s, 0.01, sim.inputs)
        if s.t > 0.3 + 1e-9:
            obs = observe(sim.model, sim.inputs, s)
            H.append(fs.angular_momentum(s))
            H_obs.append(obs.angular_momentum_N)
            E.append(fs.energy(s))
            E_obs.append(obs.energy)
    H, H_obs, E = np.array(H), np.array(H_obs), np.array(E)
    # observe's energy (node velocities, the output strains) is the model's (rotary: 1e-6).
    np.testing.assert_allclose(E_obs, E, rtol=1e-6)
    n = np.linalg.norm(H[0])
    assert n > 1e6                                          # 0.3 rad/s x 3.9e6 kg m^2
    assert np.abs(H - H[0]).max() < 1e-11 * n
    assert np.abs(H_obs - H_obs[0]).max() < 1e-6 * n
    assert (E.max() - E.min()) < 1e-6 * E.mean()
    # The load did deform the bar (a vibration, not a rigid spin only).
    assert np.abs(fs.reduced_coordinates(s)).max() > 1.0


def test_free_hub_translation_matches_the_full_model():
    """``hub.translation: free``, M0/100 on 16 elements, 3 in-plane modes.

    The hub's offset from its initial centre, in B, is three more coordinates (a rigid
    translation of every node). Tip deflection within 3e-3 (RMS) and 1e-2 (largest) of the
    full model's peak, the hub's path within 1e-2 of its largest excursion (measured 8e-4,
    3e-3 and 6e-4 of a 7 cm excursion).
    """
    ov = ['hub.translation=free', 'loads.0.moment=[0, 0, 1.0e4]', 'bars.0.elements=16']
    sim = Simulation(PART1, overrides=ov)
    fs = FloatingStepper(sim.model, n_modes=3, kinds=IN_PLANE)
    assert fs.m == 3 and fs.m_ext == 6
    angles = sim.inputs.hinge_motion(0.0)[0]
    s = fs.initial_state(sim.inputs)
    tips, hub = [], []
    while not sim.finished:
        sim.advance()
        s, rep = fs.step(s, sim.dt, sim.inputs)
        tips.append((tip_deflection(sim.model, sim.state, angles),
                     tip_deflection(sim.model, s, angles)))
        hub.append((sim.state.x[0], s.x[0]))
    tips, hub = np.array(tips), np.array(hub)
    peak = np.abs(tips[:, 0]).max()
    err = (tips[:, 1] - tips[:, 0]) / peak
    assert np.sqrt(np.mean(err ** 2)) < 3e-3 and np.abs(err).max() < 1e-2
    excursion = np.abs(hub[:, 0] - sim.model.x0[0]).max()
    assert excursion > 1e-3
    assert np.abs(hub[:, 1] - hub[:, 0]).max() < 1e-2 * excursion


def test_free_hub_conserves_linear_and_angular_momentum():
    """Free hub, initial spin, a tip force for 0.3 s, then no load for 2.7 s.

    The linear momentum and the angular momentum about the fixed origin are both balanced in
    the inertial frame by the scheme: constant to 1e-11 (measured 5e-13, 3e-13). ``observe``
    takes the angular momentum about the moving centre of mass: 1e-5 (measured 5e-7).
    """
    ov = ['hub.translation=free', 'hub.initial_rate=[0, 0, 0.3]', 'bars.0.elements=4',
          'duration=3.0',
          'loads=[{target: node, bar: 0, node: -1, frame: B, force: [0, 2.0e4, 1.0e3], '
          'time_function: {type: window, t_on: 0.0, t_off: 0.3}}]']
    sim = Simulation(PART1, overrides=ov)
    fs = FloatingStepper(sim.model, n_modes=4)
    s = fs.initial_state(sim.inputs)
    H, P, L = [], [], []
    while s.t < 3.0 - 1e-9:
        s, rep = fs.step(s, 0.01, sim.inputs)
        if s.t > 0.3 + 1e-9:
            obs = observe(sim.model, sim.inputs, s)
            H.append(fs.angular_momentum(s))
            P.append(obs.linear_momentum_N)
            L.append(obs.angular_momentum_N)
    H, P, L = np.array(H), np.array(P), np.array(L)
    assert np.linalg.norm(P[0]) > 1e4                        # the hub does move
    assert np.abs(P - P[0]).max() < 1e-11 * np.linalg.norm(P[0])
    assert np.abs(H - H[0]).max() < 1e-11 * np.linalg.norm(H[0])
    assert np.abs(L - L[0]).max() < 1e-5 * np.linalg.norm(L[0])
    assert np.linalg.norm(s.x[0] - sim.model.x0[0]) > 1.0


def test_node_loads_match_the_full_model_in_the_linear_regime():
    """A tip force in the section frame S and a hub moment in B, small (linear regime).

    The tip force acts through the mode rows (generalized forces), the moment through the
    hub: the full model's tip deflection to 2 % of its peak (6 modes of all kinds, 8
    elements; measured 0.8 % in plane, 0.05 % out of plane).
    """
    ov = ['bars.0.elements=8', 'duration=3.0',
          'loads=[{target: node, bar: 0, node: -1, frame: S, force: [0, 200.0, 50.0], '
          'time_function: {type: sine, amplitude: 1.0, omega: 3.0}}, '
          '{target: hub, frame: B, moment: [0, 0, 2000.0], '
          'time_function: {type: hat, t_peak: 0.5, t_end: 1.0}}]']
    sim, fs, t, full, flo = _run_both(ov, n_modes=6)
    peak = np.abs(full['tip']).max()
    assert peak > 1e-3
    assert np.abs(flo['tip'] - full['tip']).max() < 0.02 * peak
    # Out of plane: the tip's z motion (frame S force component along e3).
    z_peak = np.abs(full['x_tip'][:, 2]).max()
    assert z_peak > 1e-4
    assert np.abs(flo['x_tip'][:, 2] - full['x_tip'][:, 2]).max() < 0.02 * z_peak


def test_contract_of_the_stepper():
    """Step results are ``State``s that ``observe`` reads; reports as the full stepper's."""
    sim = Simulation(PART1)
    fs = FloatingStepper(sim.model, sim.scenario.reduced, sim.scenario.solver)
    s0 = initial_state(sim.model, sim.inputs)                 # a plain full-model state
    s1, rep = fs.step(s0, sim.dt, sim.inputs)
    assert isinstance(s1, FloatingState) and isinstance(s1, State)
    assert isinstance(rep, StepReport) and rep.converged and rep.step_cuts == 0
    assert rep.iterations >= 1 and len(rep.residual_norms) == 1
    assert s1.t == pytest.approx(sim.dt) and s1.step_index == 1
    for name in ('x', 'R', 'v', 'W', 'a', 'A'):
        assert getattr(s1, name).shape == getattr(s0, name).shape
    np.testing.assert_allclose(np.einsum('pji,pjk->pik', s1.R, s1.R),
                               np.broadcast_to(np.eye(3), s1.R.shape), atol=1e-12)
    obs = observe(sim.model, sim.inputs, s1, rep)
    assert np.isfinite(obs.tip_deflection) and obs.strain_energy >= 0.0
    assert fs.reduced_coordinates(s1).shape == (fs.m,) == (4,)
    assert fs.describe().startswith('floating frame: 4 clamped modes of beam')
    assert fs.n_factorisations >= 1
    fs.reset()
    assert fs.n_factorisations == 0
    # A Newton that cannot converge (one iteration, tight tolerance): None after the cuts.
    bad = FloatingStepper(sim.model, solver_settings=sim.scenario.solver.__class__(
        **{**sim.scenario.solver.to_dict(), 'max_iterations': 1, 'max_step_cuts': 1}))
    s, rep = bad.step(bad.initial_state(sim.inputs), sim.dt, sim.inputs)
    assert s is None and not rep.converged and rep.step_cuts == 1 and rep.reason


@pytest.mark.parametrize('name, overrides, key', [
    ('case1_2bar_L1_iratio1', [], 'bars[1].connection.type'),
    ('case2_2bar_L1_mratio02', [], 'orbit'),
    ('spinup_kane', [], 'hub.rotation.mode'),
])
def test_unsupported_scenarios_are_refused_with_the_key(name, overrides, key):
    """Hinges, orbits, a prescribed hub rotation: ScenarioError naming the key."""
    sc = load_scenario(name, overrides)
    with pytest.raises(ScenarioError) as err:
        check_scenario(sc)
    assert err.value.key == key and key in str(err.value)


def test_too_many_modes_are_refused():
    """More modes than the clamped bar's dofs: ScenarioError on reduced.n_modes."""
    sim = Simulation(PART1)
    with pytest.raises(ScenarioError) as err:
        FloatingStepper(sim.model, n_modes=500)
    assert err.value.key == 'reduced.n_modes'


def test_numpy_fallback_gives_the_compiled_result():
    """``FLEX_DEPLOY_SIM_NO_JIT=1``: the kernels as plain Python, the same numbers (1e-9)."""
    code = ('import json, numpy as np\n'
            'from flex_deploy_sim.simulation import Simulation\n'
            'from flex_deploy_sim.reduced.floating import FloatingStepper\n'
            'sim = Simulation("part1_hub_beam")\n'
            'fs = FloatingStepper(sim.model, n_modes=2, nonlinearity="cubic")\n'
            's = fs.initial_state(sim.inputs)\n'
            'for _ in range(5):\n'
            '    s, _ = fs.step(s, 0.01, sim.inputs)\n'
            'print(json.dumps([float(s.hub_angle)] + fs.reduced_coordinates(s).tolist()))\n')
    env = dict(os.environ, FLEX_DEPLOY_SIM_NO_JIT='1')
    out = subprocess.run([sys.executable, '-c', code], cwd=ROOT, env=env, check=True,
                         capture_output=True, text=True, timeout=120)
    slow = np.array(json.loads(out.stdout.strip().splitlines()[-1]))
    sim = Simulation(PART1)
    fs = FloatingStepper(sim.model, n_modes=2, nonlinearity='cubic')
    s = fs.initial_state(sim.inputs)
    for _ in range(5):
        s, _ = fs.step(s, 0.01, sim.inputs)
    fast = np.array([s.hub_angle] + fs.reduced_coordinates(s).tolist())
    np.testing.assert_allclose(slow, fast, rtol=1e-9, atol=1e-9 * np.abs(fast).max())


def test_the_facade_runs_the_floating_block():
    """``reduced: {method: floating, n_modes: 3, kinds: [bending]}`` through ``Simulation``.

    The façade builds the floating stepper from the scenario block, starts from its own
    state, and reports its coordinates and basis; after a reset it starts again at the
    same state (the same tip deflection after the same steps, to round-off).
    """
    sim = Simulation(PART1, ['reduced.method=floating', 'reduced.n_modes=3',
                             'reduced.kinds=[bending]', 'loads.0.moment=[0, 0, 1.0e5]'])
    assert sim.stepper.modes.kinds == ('bending_in_plane',) * 3
    assert 'floating' in sim.basis_description()
    for _ in range(20):
        sim.advance()
    q = sim.reduced_coordinates()
    tip = sim.observe().tip_deflection
    assert q.shape == (3,) and np.all(np.isfinite(q)) and abs(tip) > 0.0
    sim.reset()
    for _ in range(20):
        sim.advance()
    assert sim.observe().tip_deflection == pytest.approx(tip, rel=1e-12, abs=1e-15)
