"""The compiled Newton step (``_step_kernels``) against the Python path it replaces.

The compiled step implements the formulas of ``integrators`` and ``dynamics`` again, so
every feature is run both ways here and the steps must agree to round-off: same iteration
counts, states equal to 1e-9 relative (the two sum the same terms in different orders; the
Newton tolerance is 1e-8 and more, so any formula difference shows far above this).
"""

import dataclasses
from dataclasses import fields, replace

import numpy as np
import pytest
import scipy.linalg as sla

from flex_deploy_sim.fem import beam, dynamics
from flex_deploy_sim.fem.rotations import exp_so3
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.solver import integrators
from flex_deploy_sim.solver.compiled import step_kernels as sk
from flex_deploy_sim.solver.integrators import half_bandwidth, Stepper

# Every feature of the step: schemes, hub fixed / free / prescribed, hinges, clamp offsets,
# the rigid chain, loads in frames N and B, gravity gradient, no hub, both convergence
# tests, the kept tangent, the closed-form and the differenced element tangents, one tangent
# per step, the predictors.
CASES = [
    ('case1_2bar_L1_iratio5', {}, 12),
    ('case1_2bar_L1_iratio5', {'solver.scheme': 'trapezoidal'}, 12),
    ('case1_3bar_L2_iratio1', {'model': 'rigid'}, 12),
    ('case1_3bar_L2_iratio1', {'model': 'rigid', 'solver.scheme': 'trapezoidal'}, 8),
    ('case1_3bar_L1_iratio5', {'solver.tangent_reuse': 3}, 12),
    ('spinup_kane', {}, 12),
    ('spinup_simo', {'solver.convergence': 'increment'}, 8),
    ('case2_2bar_L1_mratio02', {}, 8),
    ('case2_2bar_L1_mratio02', {'solver.scheme': 'trapezoidal'}, 8),
    ('part1_hub_beam', {}, 8),
    ('flying_spaghetti', {}, 8),
    ('flying_spaghetti', {'solver.predictor': 'constant'}, 4),
    ('spinup_kane', {'solver.predictor': 'report'}, 4),
    ('case1_2bar_L1_iratio5', {'solver.element_tangent': 'closed_form',
                               'solver.tangent_refresh': 'step'}, 12),
    ('spinup_kane', {'solver.element_tangent': 'closed_form',
                     'solver.tangent_refresh': 'step'}, 12),
    ('case2_2bar_L1_mratio02', {'solver.scheme': 'trapezoidal',
                                'solver.element_tangent': 'closed_form'}, 8),
    ('flying_spaghetti', {'solver.tangent_refresh': 'step'}, 8),
    ('case1_2bar_L1_iratio5', {'solver.scheme': 'trapezoidal',
                               'solver.predictor': 'extrapolated'}, 12),
    # Steps cut into 2 and 4 substeps (the extrapolation over unequal steps).
    ('flying_spaghetti', {'solver.max_iterations': 2}, 12),
    ('case1_2bar_L1_iratio5', {'solver.scheme': 'generalized_alpha'}, 12),
    ('spinup_kane', {'solver.scheme': 'generalized_alpha', 'solver.rho_inf': 0.5}, 12),
    ('case2_2bar_L1_mratio02', {'solver.scheme': 'generalized_alpha'}, 8),
    ('flying_spaghetti', {'solver.scheme': 'generalized_alpha', 'solver.rho_inf': 0.0}, 8),
    # The differenced element tangents: the compiled step's other specialisation
    # (step_kernels.newton_step's ``differenced``).
    ('case1_2bar_L1_iratio5', {'solver.element_tangent': 'difference'}, 12),
    ('case2_2bar_L1_mratio02', {'solver.scheme': 'trapezoidal',
                                'solver.element_tangent': 'difference'}, 8),
]


def _pair(name, overrides):
    fast = Simulation(name, overrides or None)
    slow = Simulation(name, overrides or None)
    slow.stepper = Stepper(slow.model, slow.scenario.solver, compiled=False)
    assert fast.stepper.compiled and not slow.stepper.compiled
    return fast, slow


def _rel(u, v):
    return np.abs(np.asarray(u) - np.asarray(v)).max() / max(np.abs(v).max(), 1e-300)


@pytest.mark.parametrize('name, overrides, n_steps', CASES)
def test_compiled_step_equals_the_python_step(name, overrides, n_steps):
    """Iterations equal; x, R, v, W, a, A, strains and hub angle agree to 1e-9 relative."""
    fast, slow = _pair(name, overrides)
    for _ in range(n_steps):
        fast.advance()
        slow.advance()
        rf, rs = fast.last_report, slow.last_report
        assert rf.iterations == rs.iterations
        assert rf.step_cuts == rs.step_cuts
        assert len(rf.residual_norms[-1]) == len(rs.residual_norms[-1])
    a, b = fast.state, slow.state
    for field in ('x', 'R', 'v', 'W', 'a', 'A', 'arm_origin'):
        assert _rel(getattr(a, field), getattr(b, field)) < 1e-9, field
    assert abs(a.hub_angle - b.hub_angle) <= 1e-9 * max(abs(b.hub_angle), 1e-6)
    if b.strains is not None:
        scale = max(np.abs(b.strains.Gamma).max(), 1e-12)
        assert np.abs(a.strains.Gamma - b.strains.Gamma).max() < 1e-7 * scale
        assert _rel(a.strains.K, b.strains.K) < 1e-7
    # Reactions where they are not round-off (the clamp and the hinges carry loads).
    if np.abs(b.reaction_x).max() > 1e-3:
        assert _rel(a.reaction_x, b.reaction_x) < 1e-6
    assert fast.stepper.n_factorisations == slow.stepper.n_factorisations


def test_compiled_step_fails_like_the_python_step():
    """An iteration cap that cannot be met: both paths fail with the same report."""
    over = {'solver.max_iterations': 2, 'solver.max_step_cuts': 1, 'solver.dt': 2.0}
    fast, slow = _pair('flying_spaghetti', over)
    rf = fast.stepper.step(fast.state, fast.dt, fast.inputs)
    rs = slow.stepper.step(slow.state, slow.dt, slow.inputs)
    assert rf[0] is None and rs[0] is None
    assert rf[1].reason == rs[1].reason == 'no convergence in 2 iterations'
    assert rf[1].iterations == rs[1].iterations
    assert np.allclose(rf[1].residual_norms[-1], rs[1].residual_norms[-1], rtol=1e-6)


def _banded(rng, n, kl):
    A = rng.standard_normal((n, n))
    i, j = np.indices((n, n))
    A[np.abs(i - j) > kl] = 0.0
    A[np.arange(n), np.arange(n)] *= 1e-3      # small pivots: row swaps are needed
    return A


def _pack(A, kl):
    n = A.shape[0]
    ab = np.zeros((n, 3 * kl + 1))
    for i in range(n):
        for j in range(max(0, i - kl), min(n, i + kl + 1)):
            ab[i, j - i + kl] = A[i, j]
    return ab


@pytest.mark.parametrize('n, kl', [(1, 0), (7, 1), (40, 5), (99, 17), (30, 29)])
def test_band_lu_solves_like_lapack(n, kl):
    """``band_factor`` + ``band_solve`` against a dense LAPACK solve: 1e-10 relative."""
    rng = np.random.default_rng(n + kl)
    A = _banded(rng, n, kl)
    b = rng.standard_normal(n)
    ab = _pack(A, kl)
    mult = np.zeros((n, kl))
    piv = np.zeros((2, n), dtype=np.int64)
    assert sk.band_factor(ab, n, kl, mult, piv)
    x = np.zeros(n)
    sk.band_solve(ab, n, kl, mult, piv, b, x)
    ref = sla.solve(A, b)
    assert np.abs(x - ref).max() <= 1e-10 * np.abs(ref).max()
    assert np.abs(A @ x - b).max() <= 1e-10 * np.abs(b).max() * np.linalg.cond(A) ** 0.5


def test_band_lu_reports_a_singular_matrix():
    """A zero column gives False (the step then fails as a non-finite increment)."""
    A = _banded(np.random.default_rng(0), 10, 2)
    A[:, 4] = 0.0
    mult = np.zeros((10, 2))
    piv = np.zeros((2, 10), dtype=np.int64)
    assert not sk.band_factor(_pack(A, 2), 10, 2, mult, piv)


def test_half_bandwidth_covers_the_reduced_tangent(monkeypatch):
    """The structural band of ``half_bandwidth`` holds every nonzero of the Python tangent."""
    sim = Simulation('case1_3bar_L1_iratio5')
    slow = Stepper(sim.model, sim.scenario.solver, compiled=False)
    kl, _ = half_bandwidth(sim.model)
    s0 = sim.state
    ev = slow._evaluate(s0, slow._predict(s0, sim.dt), sim.dt, sim.inputs)
    seen = {}
    real = integrators._solve_dense_or_sparse

    def grab(K):
        seen['K'] = K
        return real(K)

    monkeypatch.setattr(integrators, '_solve_dense_or_sparse', grab)
    slow._factorise(s0, ev, sim.dt)
    K = seen['K']
    K = np.asarray(K.todense()) if hasattr(K, 'todense') else K
    i, j = np.nonzero(K)
    assert np.abs(i - j).max() <= kl
    assert kl < 0.2 * K.shape[0]                 # and it is a narrow band


def test_turned_element_tangents_are_exact_for_a_rigid_turn():
    """Objectivity: K at a turned configuration = Qb K Qb^T (1e-7 relative, the FD error)."""
    sim = Simulation('case1_2bar_L1_iratio5')
    model = sim.model
    for _ in range(3):
        sim.advance()
    el = model.elements
    x, R = np.array(sim.state.x), np.array(sim.state.R)
    rng = np.random.default_rng(3)
    x += 1e-3 * rng.standard_normal(x.shape)        # strained, so K has geometric terms
    K = beam.tangent(model.ref, x[el], R[el])
    Q = exp_so3(np.array([0.4, -1.3, 2.2]))
    x_t = x @ Q.T + np.array([1.0, -2.0, 0.5])
    R_t = Q @ R
    K_t = beam.tangent(model.ref, x_t[el], R_t[el])
    R_then, R_now = R[el[:, 1]], R_t[el[:, 1]]
    turned = dynamics.turn_element_tangents(K, R_then, R_then, R_now, R_now)
    assert np.abs(turned - K_t).max() <= 1e-7 * np.abs(K_t).max()


def test_higher_order_predictors_save_newton_iterations():
    """``second_order`` and ``extrapolated`` predict as documented and save iterations.

    The midpoint predictors: ``x + dt v + dt^2/2 a`` and, with the acceleration
    extrapolated through the last two steps (equal steps: ``2 a_n - a_n-1``),
    ``x + dt v + dt^2/2 (2 a_n - a_n-1)`` (1e-14). Over 6 s of the spin-up (measured: 1382,
    972 and 638 iterations) each needs under 0.8 of the previous one's Newton iterations,
    for the same tip deflection (1e-6 relative, the Newton tolerance).
    """
    runs = {}
    for predictor in ('report', 'second_order', 'extrapolated'):
        sim = Simulation('spinup_kane', {'solver.predictor': predictor, 'duration': 6.0})
        its = 0
        while not sim.finished:
            sim.advance()
            its += sim.last_report.iterations
        runs[predictor] = (its, sim.observe().tip_deflection, sim)
    assert runs['second_order'][0] < 0.8 * runs['report'][0]
    assert runs['extrapolated'][0] < 0.8 * runs['second_order'][0]
    tip = runs['report'][1]
    for predictor in ('second_order', 'extrapolated'):
        assert abs(runs[predictor][1] - tip) <= 1e-6 * abs(tip)
    for predictor in ('second_order', 'extrapolated'):
        sim = runs[predictor][2]
        slow = Stepper(sim.model, sim.scenario.solver, compiled=False)
        s0, dt = sim.state, sim.dt
        a, A = s0.a, s0.A
        if predictor == 'extrapolated':
            a, A = 2.0 * s0.a - s0.previous[1], 2.0 * s0.A - s0.previous[2]
        x, R = slow._predict(s0, dt)
        assert np.abs(x - (s0.x + dt * s0.v + 0.5 * dt ** 2 * a)).max() <= 1e-14
        assert np.abs(R - s0.R @ exp_so3(dt * s0.W + 0.5 * dt ** 2 * A)).max() <= 1e-14


def test_extrapolation_factor_over_unequal_steps():
    """The extrapolated predictor's factor: linear through the instants where a holds.

    Midpoint: the steps' middles, ``c = (dt_n + dt) / (dt_n + dt_n-1)``; trapezoidal: the
    steps' ends, ``c = dt / dt_n``; 0 (second order) until two steps have been taken.
    """
    for scheme, want in (('midpoint', (0.1 + 0.05) / (0.1 + 0.2)), ('trapezoidal', 0.5)):
        sim = Simulation('case1_2bar_L1_iratio5', {'solver.scheme': scheme,
                                                   'solver.predictor': 'extrapolated'})
        stepper = sim.stepper
        s0 = sim.state
        a_prev = np.ones_like(s0.a)
        s1 = replace(s0, dt_last=0.1, previous=(0.2, a_prev, 2.0 * a_prev))
        c, a_got, A_got = stepper._extrapolation(s1, 0.05)
        assert c == pytest.approx(want, rel=1e-15)
        assert a_got is a_prev
        for start in (s0, replace(s0, dt_last=0.1, previous=(0.0, a_prev, a_prev))):
            assert stepper._extrapolation(start, 0.05)[0] == 0.0


def test_state_of_fields_equals_the_constructor():
    """``State.of_fields`` (the compiled step's fast path) builds what ``State`` builds."""
    sim = Simulation('case1_2bar_L1_iratio5')
    sim.advance()
    s = sim.state
    values = {f.name: getattr(s, f.name) for f in fields(integrators.State)}
    a, b = integrators.State(**values), integrators.State.of_fields(**values)
    assert a == b and type(a) is type(b)
    assert replace(b, step_index=7).step_index == 7
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.t = 1.0
    values.pop('previous')
    with pytest.raises(TypeError, match='previous'):
        integrators.State.of_fields(**values)


def test_one_tangent_per_step_gives_the_full_newton_answer():
    """``tangent_refresh: step`` reuses the step's tangent and converges to the same state.

    Spin-up, 20 s at dt = 0.01 s: fewer factorisations than Newton iterations (measured
    1.02 against 1.18 a step, full Newton 1.12 and 1.12), the tip deflection's peak equal
    to full Newton's to 1e-6 relative (the Newton tolerance is 1e-8 of the force scale).
    """
    runs = {}
    for refresh in ('iteration', 'step'):
        sim = Simulation('spinup_kane', {'solver.tangent_refresh': refresh})
        its, tips = 0, []
        while not sim.finished:
            sim.advance()
            its += sim.last_report.iterations
            tips.append(sim.observe().tip_deflection)
        runs[refresh] = (its, sim.stepper.n_factorisations, min(tips))
    its, n_fact, peak = runs['step']
    assert n_fact < its
    assert runs['iteration'][0] == runs['iteration'][1]
    assert abs(peak - runs['iteration'][2]) <= 1e-6 * abs(peak)
