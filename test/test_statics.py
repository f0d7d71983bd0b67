"""Large-deflection statics and frequencies of Beam3 cantilevers against references."""

import numpy as np
import pytest
import references

from flex_deploy_sim.errors import ConvergenceError
from flex_deploy_sim.fem import statics
from flex_deploy_sim.fem.rotations import log_so3
from flex_deploy_sim.fem.rotations import rotation_about

# Slender limit: EA L^2 / EI = kGA L^2 / EI = 1e6 (shear and stretch corrections ~1e-6).
L = 1.0
EI = 1.0
SLENDER_C_N = (1e6, 1e6, 1e6)
SLENDER_C_M = (1.0, EI, EI)


@pytest.fixture(scope='module')
def slender16():
    return statics.straight_cantilever(L, 16, SLENDER_C_N, SLENDER_C_M)


def test_end_moment_full_circle(slender16):
    """M = 2 pi EI / L about -y rolls the bar (along x, bending towards +z) into a circle.

    CASES.md: tip back at the root (within 1e-3 L), tip section turned by 2 pi (R_tip = I).
    """
    result = statics.solve(slender16, tip_moment_N=(0.0, -2.0 * np.pi * EI / L, 0.0),
                           n_load_steps=8)
    assert np.linalg.norm(result.x[-1]) < 1e-3 * L
    np.testing.assert_allclose(result.R[-1], np.eye(3), atol=1e-6)
    # The middle node has turned by pi and sits at the top of the circle, height L / pi.
    middle = result.x[16]
    np.testing.assert_allclose(middle, [0.0, 0.0, L / np.pi], atol=1e-3 * L)
    assert np.linalg.norm(log_so3(result.R[16])) == pytest.approx(np.pi, abs=1e-6)


def test_end_moment_half_circle(slender16):
    """M = pi EI / L: tip at height 2 L / pi, axial position 0, within 1e-3 L (CASES.md)."""
    M = np.pi * EI / L
    result = statics.solve(slender16, tip_moment_N=(0.0, -M, 0.0), n_load_steps=4)
    axial, height = references.end_moment_circle(L, EI, M)
    assert result.x[-1, 0] == pytest.approx(axial, abs=1e-3 * L)
    assert result.x[-1, 2] == pytest.approx(height, abs=1e-3 * L)
    assert result.x[-1, 2] == pytest.approx(2.0 * L / np.pi, abs=1e-3 * L)


@pytest.mark.parametrize('load', sorted(references.ELASTICA_TIP))
def test_elastica_dead_tip_load(load):
    """Dead transverse tip load P L^2 / EI = 1 ... 10, 10 elements, slender limit.

    CASES.md elastica table; tolerance 0.5 % of each value (measured: better than 1e-4).
    """
    cant = statics.straight_cantilever(L, 10, SLENDER_C_N, SLENDER_C_M)
    result = statics.solve(cant, tip_force_N=(0.0, 0.0, load * EI / L ** 2),
                           n_load_steps=max(2, int(load)))
    vertical, shortening = references.ELASTICA_TIP[load]
    assert result.x[-1, 2] / L == pytest.approx(vertical, rel=5e-3)
    assert (L - result.x[-1, 0]) / L == pytest.approx(shortening, rel=5e-3)


def _bathe_bolourchi(J):
    bb = references.BATHE_BOLOURCHI
    E, G, A, inertia = bb['E'], bb['G'], bb['A'], bb['I']
    k = 5.0 / 6.0
    return statics.arc_cantilever(bb['radius'], bb['angle'], 8,
                                  (E * A, k * G * A, k * G * A),
                                  (G * J, E * inertia, E * inertia))


@pytest.mark.parametrize('P, n_steps', [(300.0, 6), (600.0, 12)])
def test_bathe_bolourchi_bend(P, n_steps):
    """45-degree bend, 8 elements, shear factor 5/6, J = 1/6 (polar moment, GJ = 8.33e5).

    Published tips (CASES.md; read with x, y swapped, see references.py). Each coordinate
    must lie within the published spread (Simo & Vu-Quoc 1986 vs Bathe & Bolourchi 1979)
    widened by 0.5: the sources differ by up to 0.6 among themselves, mostly through the
    torsion constant (J = 0.1406 or 1/6) and the mesh. With J = 1/6 this element is also
    within 0.15 of Simo & Vu-Quoc (measured 0.06 to 0.11).
    """
    cant = _bathe_bolourchi(references.J_SQUARE_POLAR)
    np.testing.assert_allclose(cant.X[-1], [70.71, 29.29, 0.0], atol=5e-3)
    tip = statics.solve(cant, tip_force_N=(0.0, 0.0, P), n_load_steps=n_steps).x[-1]
    svq = references.bathe_bolourchi_tip('Simo & Vu-Quoc 1986', P)
    bb = references.bathe_bolourchi_tip('Bathe & Bolourchi 1979', P)
    low = np.minimum(svq, bb) - 0.5
    high = np.maximum(svq, bb) + 0.5
    assert np.all((tip >= low) & (tip <= high)), (tip, low, high)
    np.testing.assert_allclose(tip, svq, atol=0.15)


def test_bathe_bolourchi_bend_saint_venant_torsion():
    """Check the 45-degree bend at P = 300 with J = 0.1406 (Saint-Venant).

    Softer in torsion, the tip rises higher (measured (58.54, 22.11, 40.48)); still within
    the published spread widened by 0.5.
    """
    cant = _bathe_bolourchi(references.J_SQUARE_SAINT_VENANT)
    tip = statics.solve(cant, tip_force_N=(0.0, 0.0, 300.0), n_load_steps=6).x[-1]
    svq = references.bathe_bolourchi_tip('Simo & Vu-Quoc 1986', 300.0)
    bb = references.bathe_bolourchi_tip('Bathe & Bolourchi 1979', 300.0)
    assert np.all(tip >= np.minimum(svq, bb) - 0.5)
    assert np.all(tip <= np.maximum(svq, bb) + 0.5)


@pytest.mark.parametrize('n_el, rel', [(8, (5e-3, 5e-3, 1e-2)), (16, (5e-4, 1e-3, 2e-3))])
def test_clamped_free_frequencies(n_el, rel):
    """Check omega = (beta L)^2 sqrt(EI / (rho_A L^4)), beta L = 1.87510, 4.69409, 7.85476.

    Slender (EA L^2/EI = 1e6), rotary inertia radius of gyration 1e-3 L. Bending about e2
    and e3 have equal EI, so the modes come in pairs. Measured errors with 8 elements:
    7e-6, 2e-4, 1.8e-3; 16 elements: 2e-6, 6e-6, 7e-5.
    """
    rho_A = 1.5
    cant = statics.straight_cantilever(2.0, n_el, (3e6, 2e6, 2e6), (3.0, EI, EI), rho_A=rho_A)
    omega = statics.clamped_frequencies(cant, 6)
    # Pairs equal to 1e-5: the difference tangent's round-off (~1e-11 of EA, with
    # EA L^2/EI = 1e6) splits them by about 2e-6, depending on the order of operations.
    np.testing.assert_allclose(omega[0::2], omega[1::2], rtol=1e-5)
    for k, beta_L in enumerate(references.BETA_L_CLAMPED_FREE):
        expected = references.clamped_free_omega(beta_L, EI, rho_A, 2.0)
        assert omega[2 * k] == pytest.approx(expected, rel=rel[k])


def test_three_dimensional_frame_invariance():
    """Check frame invariance of a 3D large-deflection solution.

    A cantilever along a general direction under the rotated tip load gives the planar
    solution rotated, to 1e-8 L (moderate EA so that round-off stays far below it).
    """
    C_N, C_M = (1e4, 5e3, 5e3), (0.8, 1.0, 1.3)
    planar = statics.straight_cantilever(L, 6, C_N, C_M)
    P = np.array([0.0, 0.4, 3.0])
    ref = statics.solve(planar, tip_force_N=P, n_load_steps=3, tol=1e-12)
    Q = rotation_about([0.4, -0.7, 0.6], 2.1)
    rotated = statics.straight_cantilever(L, 6, C_N, C_M, direction=Q[:, 0], up=Q[:, 2])
    result = statics.solve(rotated, tip_force_N=Q @ P, n_load_steps=3, tol=1e-12)
    np.testing.assert_allclose(result.x, ref.x @ Q.T, atol=1e-8 * L)
    np.testing.assert_allclose(result.R, np.einsum('ab,nbc->nac', Q, ref.R), atol=1e-8)
    assert np.max(np.abs(ref.x[:, 1])) > 0.05 * L     # the case is genuinely 3D


def test_newton_iterations_are_bounded(slender16):
    """A broken tangent shows up as many iterations: the half circle takes at most 5."""
    result = statics.solve(slender16, tip_moment_N=(0.0, -np.pi, 0.0), n_load_steps=4)
    assert max(result.iterations) <= 5


def test_failed_load_step_raises_convergence_error(slender16):
    with pytest.raises(ConvergenceError) as info:
        statics.solve(slender16, tip_moment_N=(0.0, -2.0 * np.pi, 0.0), n_load_steps=1,
                      max_iter=2)
    assert info.value.report['step'] == 1
    assert len(info.value.report['residuals']) == 3
