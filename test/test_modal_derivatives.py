"""Modal derivatives (seed Part I, eqs. 3.7 to 3.9) against finite differences of the modes.

The problem is the report's, ``part1_hub_beam`` (hub translation fixed, rotation free, one
36 m beam of two 3-node elements), at t = 0 and after 0.5 s of its hub moment (tip 0.26 m
off the rigid line, where ``dK/dz`` is not trivially zero and the twin in-plane and
out-of-plane frequencies have split by 1e-3).

Reference (the acceptance criterion): the eigenvectors of ``(K_T(q), M(q))`` at the
configurations ``q +- eps phi_s``, M(q)-normalised, signed by the component that is largest
at the reference and restricted to the same subspace as the derivative, differenced:
``D(eps) = (phi_r(+eps) - phi_r(-eps)) / (2 eps)``, then Richardson-extrapolated over
``eps, eps/2, eps/4`` (error O(eps^6)); ``eps`` moves some node by ``FD_STEP_REL * L``.

Why these steps (step study on the pairs r, s < 3, both configurations; numbers and the
script in /work/notes/derivatives.md): the modes are strongly nonlinear in the amplitude
(slenderness EA L^2 / EI = 6.5e4: 21.6 mm of bending shifts the first eigenvalue by
1.3 %), so the plain central difference has a truncation error of 6e-4 (in-plane) to 1e-3
(out-of-plane) relative already at ``eps = 1e-4 L``, while its round-off (the difference
tangent's noise, about 1e-11 of ``|K|``, over ``eps``) reaches 2e-5 (in-plane) to 8e-4
(out-of-plane, deformed) at ``1e-6 L``: no single central step reaches 1e-5. The
extrapolated difference at ``6e-4 L`` (21.6, 10.8 and 5.4 mm) stays below 1e-6 in-plane and
1.8e-6 out-of-plane, truncation and noise together (it agrees with itself at ``4e-4 L`` to
1.5e-6, which ``test_nelson_matches_fd_in_plane`` checks). The derivatives' ``dK`` uses the
module default (order 4 at ``h_rel = 1e-4``), converged to 2e-7 (order 4 at 3e-4 and
3e-5 agree with it to that level).
"""

import numpy as np
import pytest
import scipy.linalg as sla

from flex_deploy_sim.fem.modes import compute_modes, linearise
from flex_deploy_sim.fem.rotations import exp_so3
from flex_deploy_sim.reduced import derivatives as drv
from flex_deploy_sim.simulation import Simulation

TOL = 1e-5               # the acceptance criterion (relative to the derivative's norm)
FD_STEP_REL = 6e-4       # largest nodal displacement of eps phi_s over L (docstring)
PAIRS = [(r, s) for r in range(3) for s in range(3)]


@pytest.fixture(scope='module')
def part1():
    """Return ``(model, inputs, {'t0': state, 'deformed': state})`` of part1_hub_beam."""
    sim = Simulation('part1_hub_beam')
    start = sim.state
    sim.run(until=0.5)
    return sim.model, sim.inputs, {'t0': start, 'deformed': sim.state}


def fd_mode_derivative(model, inputs, state, subspace, lam_r, phi_r, direction, step_rel):
    """Return the extrapolated difference ``(dphi_r, dlam_r)`` along ``direction``.

    The eigenpairs of the restricted problem at ``state`` moved by ``+-eps direction``,
    the one nearest ``lam_r``, M(q)-normalised, signed by the largest component of
    ``phi_r``; central differences at ``eps, eps/2, eps/4`` Richardson-extrapolated.
    """
    E = subspace
    k = int(np.argmax(np.abs(E.T @ phi_r)))
    eps = drv.derivative_step(model, direction, step_rel)

    def central(e):
        out = []
        for sign in (1.0, -1.0):
            st = drv.perturbed_state(model, state, inputs, sign * e * direction)
            K, M = linearise(model, st)
            lam, phi = sla.eigh(E.T @ K @ E, E.T @ M @ E)
            gaps = np.abs(lam - lam_r)
            j = int(np.argmin(gaps))
            assert np.sort(gaps)[1] > 10.0 * gaps[j], 'mode identification is ambiguous'
            v = phi[:, j] / np.sqrt(phi[:, j] @ (E.T @ M @ E) @ phi[:, j])
            out.append((lam[j], E @ (v * np.sign(v[k]))))
        return ((out[0][1] - out[1][1]) / (2.0 * e), (out[0][0] - out[1][0]) / (2.0 * e))

    d1, d2, d4 = (central(eps / q) for q in (1.0, 2.0, 4.0))
    r1 = [(4.0 * b - a) / 3.0 for a, b in zip(d1, d2)]
    r2 = [(4.0 * b - a) / 3.0 for a, b in zip(d2, d4)]
    return tuple((16.0 * b - a) / 15.0 for a, b in zip(r1, r2))


def rel(a, b):
    """Return ``|a - b| / |b|``."""
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize('config', ['t0', 'deformed'])
def test_nelson_matches_fd_in_plane(part1, config):
    """Nelson's derivatives of the in-plane modes match the modes' differences to 1e-5.

    Pairs r, s in the three lowest in-plane elastic modes (the report's bending modes).
    The difference is also taken at 2/3 of the step: its agreement bounds the reference's
    own error (truncation and round-off), which must sit well below the tolerance.
    """
    model, inputs, states = part1
    state = states[config]
    E = drv.in_plane_subspace(model, state)
    assert E.shape == (27, 13)          # the report's 13 unknowns (hub angle + 4 nodes x 3)
    lams, phis, _ = drv.elastic_modes(model, state, 3, E)
    derivs = drv.modal_derivatives(model, state, inputs, phis, lams, PAIRS, subspace=E)
    for (r, s), d in zip(PAIRS, derivs):
        fd, _ = fd_mode_derivative(model, inputs, state, E, lams[r], phis[:, r], phis[:, s],
                                   FD_STEP_REL)
        fd_b, _ = fd_mode_derivative(model, inputs, state, E, lams[r], phis[:, r],
                                     phis[:, s], FD_STEP_REL * 2.0 / 3.0)
        assert rel(fd_b, fd) < 0.3 * TOL, (r, s, rel(fd_b, fd))
        assert rel(d, fd) < TOL, (r, s, rel(d, fd))


def test_nelson_out_of_plane_uses_mass_derivative(part1):
    """Out-of-plane modes along in-plane ones (deformed): ``dM`` terms needed for 1e-5.

    The rotary inertia ``R J R^T`` of the beam nodes (``J = rho diag(Iy + Iz, Iy, Iz)``)
    turns with an in-plane mode and changes the out-of-plane mass block; Nelson's
    ``-(dK - lam dM) phi`` and ``c = -phi^T M v - phi^T dM phi / 2`` carry it. Dropping
    ``dM`` (the report's printed eq. 3.8) costs 3e-4 to 1e-2 here (measured).
    """
    model, inputs, states = part1
    state = states['deformed']
    E = drv.in_plane_subspace(model, state)
    F = drv.out_of_plane_subspace(model, state)
    lam_o, phi_o, _ = drv.elastic_modes(model, state, 3, F)
    lam_i, phi_i, _ = drv.elastic_modes(model, state, 2, E)
    phis = np.hstack([phi_o, phi_i])
    lams = np.concatenate([lam_o, lam_i])
    pairs = [(r, 3 + s) for r in range(3) for s in range(2)]
    derivs = drv.modal_derivatives(model, state, inputs, phis, lams, pairs, subspace=F)
    K, M = linearise(model, state)
    for (r, s), d in zip(pairs, derivs):
        fd, _ = fd_mode_derivative(model, inputs, state, F, lams[r], phis[:, r], phis[:, s],
                                   FD_STEP_REL)
        assert rel(d, fd) < TOL, (r, s, rel(d, fd))
        h = drv.derivative_step(model, phis[:, s])
        dK, dM = drv.stiffness_derivative(model, state, inputs, phis[:, s], h, order=4)
        Kf, Mf, dKf = (F.T @ A @ F for A in (K, M, dK))
        no_dM = F @ drv.nelson_derivative(Kf, Mf, dKf, 0.0 * dKf, lams[r], F.T @ phis[:, r])
        assert rel(no_dM, fd) > 10.0 * TOL, (r, s, rel(no_dM, fd))


def test_nelson_normalisation_and_equation(part1):
    """Nelson's derivative solves eq. 3.7 and keeps ``phi^T M phi = 1`` to first order.

    ``2 phi^T M dphi + phi^T dM phi = 0`` (round-off, 1e-10 of its terms) with ``dM != 0``
    (out-of-plane mode along an in-plane one, deformed), and
    ``(K - lam M) dphi = -(dK - lam dM) phi + dlam M phi`` on every row (the deleted row
    too: the system is consistent).
    """
    model, inputs, states = part1
    state = states['deformed']
    F = drv.out_of_plane_subspace(model, state)
    lam_o, phi_o, _ = drv.elastic_modes(model, state, 2, F)
    _, phi_i, _ = drv.elastic_modes(model, state, 1, drv.in_plane_subspace(model, state))
    K, M = linearise(model, state)
    h = drv.derivative_step(model, phi_i[:, 0])
    dK, dM = drv.stiffness_derivative(model, state, inputs, phi_i[:, 0], h, order=4)
    Kf, Mf, dKf, dMf = (F.T @ A @ F for A in (K, M, dK, dM))
    for r in range(2):
        phi = F.T @ phi_o[:, r]
        d = drv.nelson_derivative(Kf, Mf, dKf, dMf, lam_o[r], phi)
        mass_term = float(phi @ dMf @ phi)
        assert abs(mass_term) > 1e-8                     # the dM term is exercised
        terms = abs(mass_term) + 2.0 * np.sqrt(d @ Mf @ d)
        assert abs(2.0 * phi @ Mf @ d + mass_term) < 1e-10 * terms
        dlam = drv.eigenvalue_derivative(dKf, dMf, lam_o[r], phi)
        f = -(dKf - lam_o[r] * dMf) @ phi + dlam * (Mf @ phi)
        res = (Kf - lam_o[r] * Mf) @ d - f
        assert np.linalg.norm(res) < 1e-9 * np.linalg.norm(Kf @ d)


@pytest.mark.parametrize('config', ['t0', 'deformed'])
def test_eigenvalue_derivative_matches_fd(part1, config):
    """``dlam = phi^T (dK - lam dM) phi`` matches the eigenvalues' differences.

    Compared on the scale ``lam_r / h1``, the eigenvalue change over the amplitude ``h1``
    that moves a node by L (``|dlam| / scale`` is 0.03 to 0.6 deformed). At t = 0
    the mirror symmetry of the straight beam (bending w -> -w) makes every
    bending-bending-bending derivative zero: the formula gives 1e-9 of the scale (1e-7
    allowed). The differences carry the eigenvalues' noise (about 1e-7 rad^2/s^2, over
    ``eps``): measured up to 7e-6 of the scale, deformed, and 5e-7 at t = 0 (3e-5 and 1e-5
    allowed).
    """
    model, inputs, states = part1
    state = states[config]
    E = drv.in_plane_subspace(model, state)
    lams, phis, _ = drv.elastic_modes(model, state, 3, E)
    for r, s in PAIRS:
        h = drv.derivative_step(model, phis[:, s])
        dK, dM = drv.stiffness_derivative(model, state, inputs, phis[:, s], h, order=4)
        dlam = drv.eigenvalue_derivative(dK, dM, lams[r], phis[:, r])
        _, fd = fd_mode_derivative(model, inputs, state, E, lams[r], phis[:, r], phis[:, s],
                                   FD_STEP_REL)
        scale = lams[r] / drv.derivative_step(model, phis[:, s], 1.0)
        if config == 't0':
            assert abs(dlam) < 1e-7 * scale and abs(fd) < 1e-5 * scale, (r, s, dlam, fd)
        else:
            assert abs(dlam) > 0.01 * scale
            assert abs(dlam - fd) < 3e-5 * scale, (r, s, dlam, fd)


def test_degenerate_twins_raise_in_full_space(part1):
    """At t = 0 the in-plane and out-of-plane twins coincide: Nelson refuses them.

    ``Iy = Iz``: the lowest elastic frequency is double (gap 1e-9 relative, round-off);
    without a subspace ``DegenerateModeError`` names the repeated eigenvalues.
    """
    model, inputs, states = part1
    state = states['t0']
    basis = compute_modes(model, state, inputs, 2)
    lams = basis.frequencies ** 2
    assert abs(lams[1] - lams[0]) < 1e-6 * lams[0]
    with pytest.raises(drv.DegenerateModeError, match='repeated'):
        drv.modal_derivatives(model, state, inputs, basis.shapes, lams, [(0, 0)])


def test_full_space_agrees_with_in_plane_once_split(part1):
    """Deformed: the planar state decouples the dofs exactly; full and restricted agree.

    The twins are 1e-3 apart, so Nelson's method works without a subspace; the in-plane
    mode's derivative along an in-plane mode must then be the restricted one (to the
    difference noise amplified by lam / gap = 1e3: 1e-5 allowed, 1e-7 measured).
    """
    model, inputs, states = part1
    state = states['deformed']
    E = drv.in_plane_subspace(model, state)
    K, M = linearise(model, state)
    assert drv.subspace_coupling(K, M, E) < 1e-12
    lam_i, phi_i, _ = drv.elastic_modes(model, state, 2, E)
    lam_f, phi_f, rigid = drv.elastic_modes(model, state, 4, None)
    assert rigid.shape[1] == 3
    # The full problem's in-plane modes are the restricted ones (same eigenpairs).
    j = [int(np.argmin(np.abs(lam_f - lam))) for lam in lam_i]
    for a, b in zip(j, range(2)):
        assert abs(lam_f[a] - lam_i[b]) < 1e-9 * lam_i[b]
        assert rel(phi_f[:, a] * np.sign(phi_f[:, a] @ M @ phi_i[:, b]), phi_i[:, b]) < 1e-8
    pairs = [(0, 0), (0, 1), (1, 0)]
    full = drv.modal_derivatives(model, state, inputs, phi_f[:, j], lam_f[j], pairs)
    part = drv.modal_derivatives(model, state, inputs, phi_i, lam_i, pairs, subspace=E)
    for p, a, b in zip(pairs, full, part):
        sign = np.sign(phi_f[:, j[p[0]]] @ M @ phi_i[:, p[0]])
        sign *= np.sign(phi_f[:, j[p[1]]] @ M @ phi_i[:, p[1]])
        assert rel(sign * a, b) < TOL, p


@pytest.mark.parametrize('config, subspace', [('t0', 'in_plane'), ('deformed', 'full')])
def test_static_derivative_equation_and_rigid_orthogonality(part1, config, subspace):
    """Static derivative: ``K dphi = -(I - M U U^T) dK phi`` and ``U^T M dphi = 0``.

    ``U``: the rigid modes (1 in-plane, 3 in full; at the deformed state their eigenvalues
    are +-0.9 rad^2/s^2, not zero: the stressed tangent). Round-off tolerances.
    """
    model, inputs, states = part1
    state = states[config]
    E = drv.in_plane_subspace(model, state) if subspace == 'in_plane' else None
    lams, phis, U = drv.elastic_modes(model, state, 3, E)
    assert U.shape[1] == (1 if E is not None else 3)
    K, M = linearise(model, state)
    Ks, Ms = drv.restrict(K, E), drv.restrict(M, E)
    Us = U if E is None else E.T @ U
    for r, s in [(0, 0), (0, 1), (2, 1)]:
        h = drv.derivative_step(model, phis[:, s])
        dK, _ = drv.stiffness_derivative(model, state, inputs, phis[:, s], h, order=4)
        dKs = drv.restrict(dK, E)
        phi = phis[:, r] if E is None else E.T @ phis[:, r]
        d = drv.static_derivative(Ks, dKs, phi, Us, Ms)
        load = dKs @ phi
        load_elastic = load - Ms @ Us @ (Us.T @ load)
        assert np.linalg.norm(Ks @ d + load_elastic) < 1e-9 * np.linalg.norm(load)
        assert np.max(np.abs(Us.T @ Ms @ d)) < 1e-10 * np.sqrt(d @ Ms @ d)
        # The same through modal_derivatives.
        via = drv.modal_derivatives(model, state, inputs, phis, None, [(r, s)],
                                    method='static', subspace=E)[0]
        assert rel(via if E is None else E.T @ via, d) < 1e-10


@pytest.mark.parametrize('config', ['t0', 'deformed'])
def test_static_derivatives_symmetric_in_plane(part1, config):
    """``dphi_r/dz_s = dphi_s/dz_r`` for static derivatives in the plane (to 1e-5).

    ``dK_s phi_r`` is the third derivative of the strain energy along ``r`` and ``s``
    (symmetric) when the coordinates commute, as the in-plane ones do (rotations about
    one axis). Measured 2e-7. (Not so for pairs mixing in-plane and out-of-plane modes:
    spatial spins about different axes do not commute, and the two derivatives differ by
    about their Lie bracket ``phi_r x phi_s``, relative O(1) on derivatives 30 times smaller
    than the in-plane ones. Nelson's derivatives are not symmetric: 7e-4 at t = 0 and 3e-2
    deformed for (0, 1).)
    """
    model, inputs, states = part1
    state = states[config]
    E = drv.in_plane_subspace(model, state)
    lams, phis, _ = drv.elastic_modes(model, state, 3, E)
    pairs = [(0, 1), (1, 0), (0, 2), (2, 0), (1, 2), (2, 1)]
    d = drv.modal_derivatives(model, state, inputs, phis, None, pairs, method='static',
                              subspace=E)
    for i in range(0, len(pairs), 2):
        assert rel(d[i], d[i + 1]) < TOL, pairs[i]
    n = drv.modal_derivatives(model, state, inputs, phis, lams, pairs[:2], subspace=E)
    assert rel(n[0], n[1]) > 10.0 * TOL


def test_perturbed_state_moves_masters_and_slaves(part1):
    """``perturbed_state``: masters as ``Stepper._apply``, the clamped root follows the hub."""
    model, inputs, states = part1
    state = states['deformed']
    same = drv.perturbed_state(model, state, inputs, np.zeros(model.n_free))
    np.testing.assert_allclose(same.x, state.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(same.R, state.R, rtol=0, atol=1e-12)
    assert np.all(same.v == 0.0) and np.all(same.W == 0.0)
    dz = np.zeros(model.n_free)
    dz[:3] = [0.0, 0.0, 0.3]                    # hub spin about z [rad] (first free dofs)
    dz[3:6] = [0.1, -0.2, 0.05]                 # node 2 translation [m]
    moved = drv.perturbed_state(model, state, inputs, dz)
    np.testing.assert_allclose(moved.R[0], exp_so3(np.array([0.0, 0.0, 0.3])) @ state.R[0],
                               atol=1e-14)
    np.testing.assert_allclose(moved.x[2], state.x[2] + [0.1, -0.2, 0.05], atol=1e-14)
    root = model.bar_nodes[0][0]
    np.testing.assert_allclose(moved.R[root], moved.R[0] @ model.Q_static[root], atol=1e-14)
    np.testing.assert_allclose(moved.x[root], moved.x[0], atol=1e-14)
    np.testing.assert_allclose(moved.x[3:], state.x[3:], atol=1e-14)


def test_derivative_step_and_rigid_counts(part1):
    """The step moves the farthest node by ``h_rel L``; rigid modes by the constraints."""
    model, _, states = part1
    state = states['t0']
    _, phis, _ = drv.elastic_modes(model, state, 1, drv.in_plane_subspace(model, state))
    h = drv.derivative_step(model, phis[:, 0], 1e-4)
    full = np.zeros(6 * model.n_nodes)
    full[model.free_dofs] = h * phis[:, 0]
    disp = np.linalg.norm(full.reshape(-1, 6)[:, :3], axis=1)
    assert abs(disp.max() - 1e-4 * model.L_char) < 1e-12 * model.L_char
    E = drv.in_plane_subspace(model, state)
    F = drv.out_of_plane_subspace(model, state)
    assert drv.rigid_mode_count(model) == 3
    assert drv.rigid_mode_count(model, E) == 1
    assert drv.rigid_mode_count(model, F) == 2
    free_sim = Simulation('part1_hub_beam', ['hub.translation=free'])
    free = free_sim.model
    E_free = drv.in_plane_subspace(free, free_sim.state)
    assert drv.rigid_mode_count(free) == 6
    assert drv.rigid_mode_count(free, E_free) == 3


def test_bad_input_is_rejected(part1):
    """Bad method, pair, eigenvalue, normalisation or subspace: ``ModalDerivativeError``."""
    model, inputs, states = part1
    state = states['t0']
    E = drv.in_plane_subspace(model, state)
    lams, phis, _ = drv.elastic_modes(model, state, 2, E)
    call = drv.modal_derivatives
    with pytest.raises(drv.ModalDerivativeError, match='method'):
        call(model, state, inputs, phis, lams, [(0, 0)], method='exact', subspace=E)
    with pytest.raises(drv.ModalDerivativeError, match='pairs'):
        call(model, state, inputs, phis, lams, [(0, 2)], subspace=E)
    with pytest.raises(drv.ModalDerivativeError, match='not an eigenvalue'):
        call(model, state, inputs, phis, np.sqrt(lams), [(0, 0)], subspace=E)
    with pytest.raises(drv.ModalDerivativeError, match='mass-normalised'):
        call(model, state, inputs, 2.0 * phis, lams, [(0, 0)], subspace=E)
    F = drv.out_of_plane_subspace(model, state)
    with pytest.raises(drv.ModalDerivativeError, match='do not lie in the subspace'):
        call(model, state, inputs, phis, lams, [(0, 0)], subspace=F)
    with pytest.raises(drv.ModalDerivativeError, match='shape'):
        drv.perturbed_state(model, state, inputs, np.zeros(3))
    with pytest.raises(drv.ModalDerivativeError, match='h must be'):
        drv.stiffness_derivative(model, state, inputs, phis[:, 0], 0.0)
