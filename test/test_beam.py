"""Property tests of the Beam3 element kernels (flex_deploy_sim.fem.beam)."""

import numpy as np
import pytest
import references

from flex_deploy_sim.fem import beam
from flex_deploy_sim.fem import statics
from flex_deploy_sim.fem.rotations import exp_so3
from flex_deploy_sim.fem.rotations import rotation_about

C_N = np.array([2.0e4, 8.0e3, 6.0e3])      # EA, kGA_2, kGA_3 [N]
C_M = np.array([30.0, 50.0, 80.0])         # GJ, EI_2, EI_3 [N m^2]


def _chain_elements(X, R):
    """Slice nodal arrays of a chain (2 n_el + 1 nodes) into element arrays."""
    n_el = (X.shape[0] - 1) // 2
    conn = 2 * np.arange(n_el)[:, None] + np.arange(3)[None, :]
    return X[conn], R[conn]


def _helix_reference(n_el=3):
    """Return a curved and twisted stress-free reference (helix-like centre line)."""
    s = np.linspace(0.0, 1.5, 2 * n_el + 1)
    X = np.stack([np.sin(s), 1.0 - np.cos(s), 0.3 * s], axis=-1)
    R = exp_so3(np.outer(s, [0.2, 0.1, 1.0]))
    Xe, Re = _chain_elements(X, R)
    return beam.make_reference(Xe, Re, C_N, C_M, 2.0, (0.02, 0.01, 0.01))


def _straight_reference(n_el=2, L=1.2):
    s = np.linspace(0.0, L, 2 * n_el + 1)
    X = np.outer(s, [1.0, 0.0, 0.0])
    R = np.broadcast_to(np.eye(3), (s.size, 3, 3))
    Xe, Re = _chain_elements(X, R)
    return beam.make_reference(Xe, Re, C_N, C_M, 2.0, (0.02, 0.01, 0.01))


def _deformed(ref, seed, amplitude=0.05, spin=0.3):
    """Return a random deformed state near the reference of ``ref``."""
    rng = np.random.default_rng(seed)
    x = ref.X + amplitude * rng.standard_normal(ref.X.shape)
    R = np.einsum('eiab,eibc->eiac',
                  exp_so3(spin * rng.standard_normal(ref.X.shape)), ref.R0)
    return x, R


def _rigid(x, R, Q, c):
    """Apply the rigid motion x -> Q x + c, R -> Q R."""
    return np.einsum('ab,eib->eia', Q, x) + c, np.einsum('ab,eibc->eiac', Q, R)


def test_shape_functions_partition_of_unity():
    rng = np.random.default_rng(10)
    xi = rng.uniform(-1.0, 1.0, 50)
    np.testing.assert_allclose(beam.Beam3.shape(xi).sum(axis=-1), 1.0, atol=1e-15)
    np.testing.assert_allclose(beam.Beam3.dshape(xi).sum(axis=-1), 0.0, atol=1e-15)
    # Interpolation: N_a(xi_b) = delta_ab; linear fields are reproduced exactly.
    np.testing.assert_allclose(beam.Beam3.shape(np.array(beam.Beam3.xi_nodes)), np.eye(3))
    np.testing.assert_allclose(beam.Beam3.dshape(xi) @ np.array(beam.Beam3.xi_nodes), 1.0)


def test_class_metadata():
    assert beam.Beam3.n_nodes == 3 and beam.Beam3.nodal_dofs == 6
    xi, w = beam.Beam3.gauss_stiffness
    assert xi.size == 2 and w.sum() == pytest.approx(2.0)
    xi, w = beam.Beam3.gauss_mass
    assert xi.size == 3 and w.sum() == pytest.approx(2.0)


def test_mass_matrix_total_and_second_moment():
    """Straight element: sum M = rho_A L, second moment rho_A L^3 / 12 about the middle."""
    L = 1.7
    rho_A = 3.0
    ref = beam.make_reference(np.array([[[-L / 2, 0, 0], [0, 0, 0], [L / 2, 0, 0]]]),
                              np.broadcast_to(np.eye(3), (1, 3, 3, 3)), C_N, C_M, rho_A,
                              (1.0, 0.5, 0.5))
    M = beam.mass_matrix(ref)[0]
    s = np.array([-L / 2, 0.0, L / 2])
    assert M.sum() == pytest.approx(rho_A * L, rel=1e-14)
    assert s @ M @ s == pytest.approx(rho_A * L ** 3 / 12.0, rel=1e-14)
    np.testing.assert_allclose(M, M.T)
    J = beam.lumped_rotary_inertia(ref)[0]
    np.testing.assert_allclose(J.sum(axis=0), L * np.array([1.0, 0.5, 0.5]), rtol=1e-14)
    np.testing.assert_allclose(J[:, 0], L * np.array([1.0, 4.0, 1.0]) / 6.0, rtol=1e-14)


@pytest.mark.parametrize('make_ref', [_straight_reference, _helix_reference])
def test_reference_is_stress_free(make_ref):
    ref = make_ref()
    f, m, energy = beam.internal_forces(ref, ref.X, ref.R0)
    assert np.max(np.abs(f)) == 0.0 and np.max(np.abs(m)) == 0.0
    np.testing.assert_array_equal(energy, 0.0)


@pytest.mark.parametrize('make_ref', [_straight_reference, _helix_reference])
@pytest.mark.parametrize('angle', [0.7, 5.0, 75.0])
def test_rigid_motion_gives_zero_internal_force(make_ref, angle):
    """Rigid rotations of 5 and 75 rad (many full turns) leave the element unstressed."""
    ref = make_ref()
    Q = rotation_about([0.3, -0.5, 0.8], angle)
    x, R = _rigid(ref.X, ref.R0, Q, np.array([3.0, -1.0, 7.0]))
    f, m, energy = beam.internal_forces(ref, x, R)
    # Scale: the forces of a unit strain, C_N; tolerance 1e-9 of it.
    assert np.max(np.abs(f)) <= 1e-9 * C_N.max()
    assert np.max(np.abs(m)) <= 1e-9 * C_N.max()
    assert np.max(energy) <= 1e-18 * C_N.max()


def test_rigid_motion_accumulated_by_many_small_spins():
    """75 rad reached by 300 nodal spin increments (as a time integrator would) stays exact."""
    ref = _helix_reference()
    x, R = ref.X, ref.R0
    dQ = rotation_about([0.3, -0.5, 0.8], 0.25)
    for _ in range(300):
        x, R = _rigid(x, R, dQ, np.zeros(3))
    f, m, _ = beam.internal_forces(ref, x, R)
    assert np.max(np.abs(f)) <= 1e-9 * C_N.max()
    assert np.max(np.abs(m)) <= 1e-9 * C_N.max()


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_objectivity(seed):
    """A rigid rotation Q of a deformed state rotates f and m by Q; the energy is unchanged."""
    ref = _helix_reference()
    x, R = _deformed(ref, seed)
    f, m, energy = beam.internal_forces(ref, x, R)
    Q = rotation_about([1.0, 2.0, -0.5], 75.0)
    f2, m2, energy2 = beam.internal_forces(ref, *_rigid(x, R, Q, np.array([1.0, 2.0, 3.0])))
    scale = np.max(np.abs(f))
    np.testing.assert_allclose(f2, np.einsum('ab,eib->eia', Q, f), atol=1e-11 * scale)
    np.testing.assert_allclose(m2, np.einsum('ab,eib->eia', Q, m), atol=1e-11 * scale)
    np.testing.assert_allclose(energy2, energy, rtol=1e-11)


@pytest.mark.parametrize('seed', [3, 4, 5])
def test_momentum_consistency(seed):
    """Check sum f_a = 0 and sum (x_a x f_a + m_a) = 0 at random deformed states."""
    ref = _helix_reference()
    x, R = _deformed(ref, seed, amplitude=0.2, spin=1.0)
    f, m, _ = beam.internal_forces(ref, x, R)
    scale = np.max(np.abs(f)) * np.max(np.abs(x))
    np.testing.assert_allclose(f.sum(axis=1), 0.0, atol=1e-13 * np.max(np.abs(f)))
    np.testing.assert_allclose((np.cross(x, f) + m).sum(axis=1), 0.0, atol=1e-13 * scale)


def test_nodal_forces_momentum_with_split_geometry_and_stress():
    """Stresses from another state (as in energy-momentum schemes) keep both balances."""
    ref = _helix_reference()
    x, R = _deformed(ref, 6)
    st = beam.strains(ref, x, R)
    rng = np.random.default_rng(7)
    N_mat, M_mat = rng.standard_normal((2,) + st.Gamma.shape) * 100.0
    f, m = beam.nodal_forces(ref, st.R_gp, st.dx_ds, N_mat, M_mat)
    np.testing.assert_allclose(f.sum(axis=1), 0.0, atol=1e-11)
    np.testing.assert_allclose((np.cross(x, f) + m).sum(axis=1), 0.0, atol=1e-11)


def test_strains_of_a_uniform_stretch_and_twist():
    """Straight bar: x = (1 + e) X, twist rate k about e1: Gamma = (e, 0, 0), K = (k, 0, 0)."""
    ref = _straight_reference()
    e, k = 0.01, 0.3
    s = ref.X[..., 0]
    R = exp_so3(k * s[..., None] * np.array([1.0, 0.0, 0.0]))
    st = beam.strains(ref, (1.0 + e) * ref.X, R)
    np.testing.assert_allclose(st.Gamma, np.broadcast_to([e, 0.0, 0.0], st.Gamma.shape),
                               atol=1e-14)
    np.testing.assert_allclose(st.K, np.broadcast_to([k, 0.0, 0.0], st.K.shape), atol=1e-13)
    _, _, energy = beam.internal_forces(ref, (1.0 + e) * ref.X, R)
    assert energy.sum() == pytest.approx(0.5 * (C_N[0] * e ** 2 + C_M[0] * k ** 2) * 1.2,
                                         rel=1e-12)


@pytest.mark.parametrize('seed', [8, 9])
def test_tangent_matches_richardson_difference(seed):
    """K_e v against the Richardson extrapolation of central differences along v.

    Measured (helix, 3 elements): relative error about 1e-11 with the default steps
    (1e-5 L, 1e-5 rad), 1e-10 at 1e-6, 1e-9 at 1e-7 (round-off), 6e-11 at 1e-4 (truncation).
    """
    ref = _helix_reference()
    x, R = _deformed(ref, seed)
    K = beam.tangent(ref, x, R)
    assert K.shape == (ref.n_el, 18, 18)
    v = np.random.default_rng(seed).standard_normal((ref.n_el, 18))

    def central(h):
        du = (h * v).reshape(ref.n_el, 3, 6)
        plus = beam.stacked_residual(ref, *beam.perturb(x, R, du))
        minus = beam.stacked_residual(ref, *beam.perturb(x, R, -du))
        return (plus - minus) / (2.0 * h)

    richardson = (4.0 * central(5e-4) - central(1e-3)) / 3.0
    error = np.linalg.norm(np.einsum('eij,ej->ei', K, v) - richardson)
    assert error <= 1e-6 * np.linalg.norm(richardson)


def test_tangent_at_straight_reference_is_symmetric():
    ref = _straight_reference()
    K = beam.tangent(ref, ref.X, ref.R0)
    np.testing.assert_allclose(K, np.swapaxes(K, 1, 2), atol=1e-8 * np.max(np.abs(K)))


def test_tangent_asymmetry_at_curved_reference_vanishes_with_refinement():
    """Check that the curved-element tangent asymmetry decreases with refinement.

    The interpolated spin (module docstring of beam.py) is not the exact variation of the
    Crisfield-Jelenic rotation field, so the stress-free tangent is slightly unsymmetric.
    Measured on the Bathe-Bolourchi arc: relative asymmetry 3.6e-2, 9.6e-3,
    1.2e-3 with 2, 8, 32 elements; required here: below 2 % at 8 elements and decreasing.
    """
    E, G = 1e7, 5e6
    asym = []
    for n_el in (2, 8, 32):
        cant = statics.arc_cantilever(100.0, np.pi / 4, n_el, (E, G, G), (G / 6, E / 12, E / 12))
        K = beam.tangent(cant.ref, cant.ref.X, cant.ref.R0)
        asym.append(np.linalg.norm(K - np.swapaxes(K, 1, 2)) / np.linalg.norm(K))
    assert asym[1] < 0.02
    assert asym[2] < 0.25 * asym[0]


@pytest.mark.parametrize('n_el', [1, 4])
def test_linear_cantilever_flexibility(n_el):
    """Tip flexibilities of the assembled reference tangent against Timoshenko beam theory.

    Tip force along e3 (EI_2, kGA_3), along e2 (EI_3, kGA_2), along e1 (EA); the quadratic
    element with two-point integration is nodally exact here (relative 1e-8).
    """
    L = 2.0
    cant = statics.straight_cantilever(L, n_el, C_N, C_M)
    K, _ = statics._assemble_tangent(cant, cant.X, cant.R0)
    Kf = K[6:, 6:]

    def tip(dof):
        F = np.zeros(Kf.shape[0])
        F[-6 + dof] = 1.0
        return np.linalg.solve(Kf, F)[-6:]

    u = tip(2)
    assert u[2] == pytest.approx(references.timoshenko_tip_flexibility(L, C_M[1], C_N[2]),
                                 rel=1e-8)
    assert -u[4] == pytest.approx(references.timoshenko_tip_rotation_per_force(L, C_M[1]),
                                  rel=1e-8)
    u = tip(1)
    assert u[1] == pytest.approx(references.timoshenko_tip_flexibility(L, C_M[2], C_N[1]),
                                 rel=1e-8)
    u = tip(0)
    assert u[0] == pytest.approx(references.axial_flexibility(L, C_N[0]), rel=1e-8)
