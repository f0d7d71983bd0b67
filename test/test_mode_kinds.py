"""Mode kinds (fem.mode_kinds) and modal bases by kind (reduced.bases), seed Part I sec. 3.1.

References: Euler-Bernoulli clamped-free beam, omega_n = (beta_n L)^2 / L^2 sqrt(EI / rho A)
with beta L = 1.87510, 4.69409 (CASES.md, verification problems); clamped-free bar
omega_1 = pi/2 sqrt(EA / rho A) / L and shaft omega_1 = pi/2 sqrt(GJ / rho_J) / L (first
quarter-wave); the Part I data and the 8.77 rad/s first bending frequency at L = 36 m with
the report's mesh (CASES.md, Part I).
"""

import numpy as np
import pytest

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem import mode_kinds as mk
from flex_deploy_sim.fem.modes import compute_modes
from flex_deploy_sim.reduced.bases import modal_basis
from flex_deploy_sim.scenario.loader import load_scenario
from flex_deploy_sim.simulation import Simulation

CLAMPED = ['hub.rotation.mode=prescribed', 'hub.rotation.schedule={type: hold, value: 0.0}']
"""Overrides that hold the hub of part1_hub_beam still: the beam is clamped-free."""

BASES = {  # the report's modal bases (seed Part I sec. 4.1; CASES.md cases a to c)
    'a': (('rigid', 1), ('bending_in_plane', 2), ('axial', 2)),
    'b': (('rigid', 1), ('bending_in_plane', 4), ('axial', 4)),
    'c': (('rigid', 1), ('bending_in_plane', 2)),
}


def _modes(sim, n=None):
    """Return ``all_modes`` of the simulation's state (all modes by default)."""
    return mk.all_modes(sim.model, sim.state, sim.model.n_free if n is None else n)


def _of_kind(omega, kinds, kind):
    """Return the indices and frequencies [rad/s] of the modes of one kind, ascending."""
    idx = [i for i, k in enumerate(kinds) if k.kind == kind]
    return idx, omega[idx]


@pytest.fixture(scope='module')
def part1():
    """Return the report's Part I problem at t = 0 and its modes."""
    sim = Simulation('part1_hub_beam')
    omega, phi, kinds = _modes(sim)
    _, M = mk.linearise(sim.model, sim.state)
    return sim, omega, phi, kinds, M


@pytest.fixture(scope='module')
def slender():
    """Return a slender clamped-free beam: part1's, I = 5e-5 m^4 (L / r = 2546), 16 elements."""
    sim = Simulation('part1_hub_beam', CLAMPED + [
        'bars[0].elements=16', 'bars[0].section.Iy=5.0e-5', 'bars[0].section.Iz=5.0e-5'])
    return sim, _modes(sim)


def test_slender_cantilever_bending_matches_euler_bernoulli(slender):
    """First two bending frequencies, each plane, within 5e-5 of Euler-Bernoulli.

    Tolerance: the neglected shear and rotary inertia lower them by about
    (beta L)^2 (r/L)^2 (1 + E/kG) / 2 = 1.1e-6 and 7e-6, the 16-element mesh raises them by
    about 3e-6 and 6e-6 (measured against 32 elements); 5e-5 leaves room for both. Shares:
    a bending mode of a straight beam has no other motion (> 0.99 asked).
    """
    sim, (omega, _, kinds) = slender
    sec, L = sim.scenario.bars[0].section, sim.scenario.bars[0].length
    assert not any(k.kind == 'rigid' for k in kinds)       # the hub is held: no rigid mode
    for kind in ('bending_in_plane', 'bending_out_of_plane'):
        idx, w = _of_kind(omega, kinds, kind)
        EI = sec.EI_z if kind == 'bending_in_plane' else sec.EI_y
        for n, beta_L in enumerate((1.87510, 4.69409)):
            w_eb = beta_L ** 2 / L ** 2 * np.sqrt(EI / sec.rho_A)
            assert abs(w[n] / w_eb - 1.0) < 5e-5, (kind, n, w[n], w_eb)
            assert kinds[idx[n]].shares[kind] > 0.99


def test_cantilever_axial_and_torsion_quarter_waves():
    """First axial and torsion frequencies of the clamped-free part1 beam (16 elements).

    Closed forms pi/2 sqrt(EA/rho A)/L and pi/2 sqrt(GJ/rho_J)/L with the model's polar
    rotary inertia rho_J; the 16 quadratic elements' error is 6e-8 (measured against 8 and
    32 elements), so 1e-6 relative; each mode classified by its kind with share > 0.99.
    """
    sim = Simulation('part1_hub_beam', CLAMPED + ['bars[0].elements=16'])
    omega, _, kinds = _modes(sim)
    sec, L = sim.scenario.bars[0].section, sim.scenario.bars[0].length
    idx, w = _of_kind(omega, kinds, 'axial')
    assert abs(w[0] / (np.pi / 2 * np.sqrt(sec.EA / sec.rho_A) / L) - 1.0) < 1e-6
    assert kinds[idx[0]].shares['axial'] > 0.99
    idx, w = _of_kind(omega, kinds, 'torsion')
    assert abs(w[0] / (np.pi / 2 * np.sqrt(sec.GJ / sec.rho_I[0]) / L) - 1.0) < 1e-6
    assert kinds[idx[0]].shares['torsion'] > 0.99


def test_part1_first_bending_is_the_reports_forcing_frequency(part1):
    """CASES.md: 8.77 rad/s at L = 36 m with the report's mesh (to its 3 digits)."""
    _, omega, _, kinds, _ = part1
    _, w = _of_kind(omega, kinds, 'bending_in_plane')
    assert abs(w[0] - 8.77) < 0.005


def test_part1_rigid_modes_first_and_exact(part1):
    """Hub rotation free, translation fixed: 3 rigid modes first, the spin about z first.

    The spin is the exact rigid rotation about the hub centre (every node dtheta = e_z,
    dx = e_z x x, to round-off) with in-plane motion only.
    """
    sim, omega, phi, kinds, _ = part1
    assert [k.kind for k in kinds[:3]] == ['rigid'] * 3
    assert all(k.kind != 'rigid' for k in kinds[3:])
    assert np.all(omega[:3] == 0.0) and omega[3] > 1.0
    assert kinds[0].shares['bending_in_plane'] > 1.0 - 1e-12
    model, state = sim.model, sim.state
    T = dyn.map_matrix(model, state.x - state.x[model.master])
    u = np.asarray(T @ phi[:, 0]).reshape(-1, 6)
    spin = u[0, 5]
    ez = np.array([0.0, 0.0, 1.0])
    assert np.allclose(u[:, 3:], spin * ez, rtol=0, atol=1e-12 * abs(spin))
    assert np.allclose(u[:, :3], spin * np.cross(ez, state.x), rtol=0, atol=1e-12 * abs(spin))


def test_part1_degenerate_bending_pairs_separated(part1):
    """Iy = Iz and an isotropic hub: equal in- and out-of-plane frequencies, yet pure kinds.

    The 8 + 8 bending modes of the 2-element beam come in pairs equal to 1e-9; each mode of a
    pair has share > 0.99 (here 1 - 1e-20) of its own plane; the modes stay M-orthonormal.
    """
    _, omega, phi, kinds, M = part1
    i_ip, w_ip = _of_kind(omega, kinds, 'bending_in_plane')
    i_op, w_op = _of_kind(omega, kinds, 'bending_out_of_plane')
    assert len(i_ip) == len(i_op) == 8
    assert np.allclose(w_ip, w_op, rtol=1e-9)
    for i in i_ip:
        assert kinds[i].shares['bending_in_plane'] > 0.99
    for i in i_op:
        assert kinds[i].shares['bending_out_of_plane'] > 0.99
    assert np.abs(phi.T @ M @ phi - np.eye(phi.shape[1])).max() < 1e-10
    assert sum(k.kind == 'axial' for k in kinds) == 4
    assert sum(k.kind == 'torsion' for k in kinds) == 4


def test_separate_unmixes_a_rotated_degenerate_pair(part1):
    """A 45-degree mixture of the first bending pair (share 0.5 each) is turned back."""
    sim, _, phi, kinds, M = part1
    c = np.sqrt(0.5)
    mixed = phi[:, 3:5] @ np.array([[c, -c], [c, c]])
    shares, _ = mk.kind_shares(sim.model, sim.state, mixed, M=M)
    assert np.allclose(shares[:2], 0.5, atol=1e-9)
    out = mk.separate(sim.model, sim.state, mixed)
    assert np.abs(out.T @ M @ out - np.eye(2)).max() < 1e-12
    got = mk.classify(sim.model, sim.state, np.zeros(2), out, M)
    assert [k.kind for k in got] == ['bending_in_plane', 'bending_out_of_plane']
    assert min(k.share for k in got) > 1.0 - 1e-9


def test_eigh_rigid_vectors_classified_rigid(part1):
    """Raw eigensolver vectors of the zero eigenvalues (any mixture) are classified rigid."""
    import scipy.linalg as sla
    sim, _, _, _, M = part1
    K, _ = mk.linearise(sim.model, sim.state)
    lam, vec = sla.eigh(K, M, subset_by_index=[0, 5])
    kinds = mk.classify(sim.model, sim.state, lam, vec, M)
    assert [k.kind for k in kinds[:3]] == ['rigid'] * 3
    assert min(k.rigid_share for k in kinds[:3]) > 1.0 - 1e-9
    assert [k.kind for k in kinds[3:5]] != ['rigid'] * 2


def test_free_hub_has_six_rigid_modes_spin_first():
    """With the hub's translation free: 6 rigid modes, the spin first.

    The spin (about the mass centre) comes before the in-plane translations; the first
    bending frequency rises (the hub recoils: CASES.md needs L = 37.08 m for 8.77 rad/s).
    """
    sim = Simulation('part1_hub_beam', ['hub.translation=free'])
    omega, phi, kinds = _modes(sim, 10)
    assert [k.kind for k in kinds[:6]] == ['rigid'] * 6 and kinds[6].kind != 'rigid'
    assert kinds[0].shares['bending_in_plane'] > 1.0 - 1e-12
    assert kinds[1].shares['bending_in_plane'] > 1.0 - 1e-12          # translation along y
    assert kinds[2].shares['axial'] > 1.0 - 1e-12                     # translation along x
    assert kinds[6].kind == 'bending_in_plane' and omega[6] > 8.78
    longer = Simulation('part1_hub_beam', ['hub.translation=free', 'bars[0].length=37.08'])
    omega, _, kinds = _modes(longer, 7)
    assert kinds[6].kind == 'bending_in_plane' and abs(omega[6] - 8.77) < 0.005


def test_deformed_state_keeps_exact_rigid_modes():
    """At t = 1 s of part1 (away from equilibrium) the rigid modes stay rigid motions.

    The tangent's Rayleigh quotient of the rigid spin is no longer zero there (internal
    forces), but all_modes keeps the 3 rigid modes exact and the elastic ones M-orthogonal to
    them; basis (c) of the report (recomputed each step) can still be formed.
    """
    sim = Simulation('part1_hub_beam')
    sim.run(until=1.0)
    omega, phi, kinds = _modes(sim, 8)
    _, M = mk.linearise(sim.model, sim.state)
    assert [k.kind for k in kinds[:3]] == ['rigid'] * 3
    assert min(k.rigid_share for k in kinds[:3]) > 1.0 - 1e-12
    assert max(k.rigid_share for k in kinds[3:]) < 1e-12
    assert np.abs(phi.T @ M @ phi - np.eye(8)).max() < 1e-10
    Gamma, desc = modal_basis(sim.model, sim.state, BASES['c'])
    assert [d[0] for d in desc] == ['rigid', 'bending_in_plane', 'bending_in_plane']
    # Recomputed at the bent state (8.586 rad/s): not t = 0's 8.772, within 10 % of it.
    assert 1e-3 < abs(desc[1][2] / 8.7723 - 1.0) < 0.1


@pytest.mark.parametrize('name, n_cols', [('a', 5), ('b', 9), ('c', 3)])
def test_report_bases(part1, name, n_cols):
    """The report's bases: column counts, M-orthonormal columns, kinds in the spec's order."""
    sim, omega, _, kinds, M = part1
    spec = BASES[name]
    Gamma, desc = modal_basis(sim.model, sim.state, spec)
    assert Gamma.shape == (sim.model.n_free, n_cols)
    assert np.abs(Gamma.T @ M @ Gamma - np.eye(n_cols)).max() < 1e-10
    expected = [(kind, j + 1) for kind, count in spec for j in range(count)]
    assert [(d[0], d[1]) for d in desc] == expected
    _, w_ip = _of_kind(omega, kinds, 'bending_in_plane')
    _, w_ax = _of_kind(omega, kinds, 'axial')
    got = {kind: [d[2] for d in desc if d[0] == kind] for kind, _ in spec}
    assert got['rigid'] == [0.0]
    assert np.allclose(got['bending_in_plane'], w_ip[:len(got['bending_in_plane'])])
    if 'axial' in got:
        assert np.allclose(got['axial'], w_ax[:len(got['axial'])])
    assert abs(desc[1][2] - 8.77) < 0.005


def test_basis_spec_from_a_scenario_reduced_block(part1):
    """A scenario's reduced.modes (the alias 'bending') selects basis (a)."""
    sim = part1[0]
    scenario = load_scenario('part1_hub_beam', [
        'reduced={method: projected, modes: {rigid: 1, bending: 2, axial: 2}}'])
    Gamma, desc = modal_basis(sim.model, sim.state, scenario.reduced.modes)
    assert Gamma.shape[1] == 5
    assert [d[0] for d in desc] == ['rigid'] + ['bending_in_plane'] * 2 + ['axial'] * 2


def test_basis_asking_too_many_modes_names_the_key(part1):
    """Five axial modes of a 2-element beam (4 axial dofs): ScenarioError, key and count."""
    sim = part1[0]
    with pytest.raises(ScenarioError) as err:
        modal_basis(sim.model, sim.state, (('rigid', 1), ('axial', 5)))
    assert err.value.key == 'reduced.modes.axial'
    assert 'only 4' in str(err.value) and 'reduced.modes.axial' in str(err.value)
    with pytest.raises(ScenarioError) as err:
        modal_basis(sim.model, sim.state, (('rigid', 4),))
    assert err.value.key == 'reduced.modes.rigid' and 'only 3' in str(err.value)
    with pytest.raises(ScenarioError) as err:
        modal_basis(sim.model, sim.state, (('wobble', 1),))
    assert 'reduced.modes.wobble' in str(err.value)


def test_compute_modes_keeps_the_slender_beams_first_bending_modes(slender):
    """Check that ``fem.modes.compute_modes`` (the node's modes) finds the same elastic modes.

    The slender beam's first bending eigenvalue (0.044 rad^2/s^2) lies below the old
    threshold ``RIGID_TOL trace(K)/trace(M)`` (0.46 here), which counted it as rigid and
    dropped it; the rigid modes are now those the constraints admit (none: the hub is held),
    and the first four frequencies equal ``all_modes``'s to the problem's round-off: the
    eigenvalues span 11 decades (axial 1e5 rad/s against bending 0.2 rad/s), so the
    lowest carries a relative error of about eps 1e11 = 1e-5 (LAPACK's subset solver and
    the full one differ by 4e-5 in omega here); 2e-4 allows it, and a dropped mode would
    be off by a factor 6.
    """
    sim, (omega, _, kinds) = slender
    basis = compute_modes(sim.model, sim.state, sim.inputs, 4)
    assert basis.n_rigid == 0
    elastic = [w for w, k in zip(omega, kinds) if k.kind != 'rigid'][:4]
    assert np.allclose(basis.frequencies, elastic, rtol=2e-4)


def test_compute_modes_at_a_loaded_state_counts_the_rigid_modes():
    """Count the 3 rigid modes of part1_hub_beam after 1 s, whatever the tangent there.

    The hub's free rotations are rigid modes although the loaded state's tangent is not zero
    on them (its lowest eigenvalues are then -1.64, -0.12 and 1.01 rad^2/s^2); the first
    elastic frequencies equal ``all_modes``'s (1e-9).
    """
    sim = Simulation('part1_hub_beam')
    sim.run(until=1.0)
    basis = compute_modes(sim.model, sim.state, sim.inputs, 3)
    omega, _, kinds = mk.all_modes(sim.model, sim.state, 8)
    elastic = [w for w, k in zip(omega, kinds) if k.kind != 'rigid'][:3]
    assert basis.n_rigid == 3
    assert np.allclose(np.sort(basis.frequencies), np.sort(elastic), rtol=1e-9)
