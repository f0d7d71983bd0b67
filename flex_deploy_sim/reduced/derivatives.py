"""Modal derivatives of the current configuration (seed Part I, eqs. 3.4 to 3.9).

The modes ``phi_r`` of ``(K_T(q) - lam M(q)) phi = 0`` (seed eq. 3.3, ``lam = omega^2``
[rad^2/s^2], ``phi^T M phi = 1``) depend on the configuration; with the configuration moved
along mode ``s`` by the modal amplitude ``z_s`` (``dq = phi_s z_s``, eq. 3.5), the
derivatives ``d phi_r / d z_s`` (eq. 3.4) enrich a reduced basis (eq. 3.6). Two kinds:

Nelson's derivative (eqs. 3.7, 3.8; Nelson 1976, AIAA J. 14, 1201)
    the exact derivative of the eigenvector, inertia included. Differentiating eq. 3.3
    gives ``(K - lam M) dphi = f`` with ``f = -(dK - lam dM) phi + dlam M phi`` and
    ``dlam = phi^T (dK - lam dM) phi``; ``K - lam M`` is singular (null vector ``phi``), so
    the row and column ``k`` of the largest ``|phi_k|`` are deleted and ``v_k = 0``; then
    ``dphi = v + c phi`` with ``c`` fixed by the differentiated normalisation
    ``2 phi^T M dphi + phi^T dM phi = 0``. (``nelson_derivative``.)

Static derivative (Idelsohn & Cardona 1985, CMAME 49, 253)
    the inertia terms dropped: ``K dphi = -dK phi``. ``K`` is singular (or nearly so: see
    below) on the rigid modes, so the solve is taken on their M-orthogonal complement.
    (``static_derivative``.)

``dK = dK_T/dz_s`` (eq. 3.9, ``sum_j phi_sj dK_T/dq_j``) is the central difference of the
tangent along ``phi_s`` (``stiffness_derivative``; ``modal_derivatives`` extrapolates two of
them, order 4); ``dM`` likewise (the translational mass is constant, the nodes' rotary
inertia ``R J R^T`` turns with them). The step moves the farthest node by ``h_rel L_char``
(``derivative_step``, ``h_rel = 1e-4``: 3.6 mm on the 36 m beam).

Accuracy (``test/test_modal_derivatives.py``, ``part1_hub_beam`` at t = 0 and after 0.5 s of
its load): Nelson's derivatives agree with Richardson-extrapolated differences of the
eigenvectors to 8e-7 relative for the in-plane modes and 1.8e-6 for out-of-plane modes
along in-plane ones (where ``dM != 0``); the eigenvalue derivatives to 7e-6 of
``lam_r / h1`` (``h1`` the amplitude that moves a node by L).

Symmetry: static derivatives are symmetric, ``dphi_r/dz_s = dphi_s/dz_r``, where
``dK_s phi_r`` is a third derivative of the strain energy in commuting coordinates: for
in-plane pairs (rotations about one axis; 2e-7 measured). Spatial spin increments about
different axes do not commute, and pairs that mix in-plane and out-of-plane modes (or
out-of-plane pairs of a curved, stressed beam) differ by about the Lie bracket of the two
modes' rotations (relative O(1) on those small derivatives). Nelson's derivatives are not
symmetric (3e-2 relative for the first two bending modes, deformed).

Coordinates: the free dofs of ``fem.modes.linearise`` (per master node ``dx`` [m] and a
spatial rotation increment [rad], in the order of ``model.free_dofs``); a configuration
moved by ``dz`` is ``x + dz_x``, ``exp(dz_theta) R`` on the masters, slaves following the
clamp and hinge maps (``perturbed_state``).

Repeated eigenvalues (decision): Nelson's deleted system is singular when ``lam_r`` is
repeated, and the derivative of a nearly repeated pair grows as the inverse of the gap.
With equal section inertias (``Iy = Iz``, as in ``part1_hub_beam``) every in-plane bending
mode has an out-of-plane twin of the same frequency, and ``eigh`` returns arbitrary mixtures
of the two. ``nelson_derivative`` detects that (another eigenvalue within ``gap_tol`` of
``lam_r``, relative) and raises ``DegenerateModeError``; the remedy offered is to work on
the in-plane subspace (``in_plane_subspace``: translations normal to the deployment axis
and the rotation about it, at every master node; for ``part1_hub_beam`` ``x, y, theta_z``,
13 dofs, the report's 13 unknowns), where the twins are absent. For a planar configuration
the in-plane and out-of-plane dofs decouple exactly (mirror symmetry), so the restricted
eigenpairs are eigenpairs of the full problem; ``subspace_coupling`` measures that.

Rigid modes at a deformed configuration: the tangent of the internal forces is not zero on
a rigid rotation when the structure is stressed (``K u_rot`` is the rotated force), so the
"rigid" eigenvalues are small but not zero (about +-1 rad^2/s^2 against 78 for the first
bending mode after 0.5 s of the Part I load). They are identified by count (the number of
rigid motions the constraints allow, ``rigid_mode_count``), not by a threshold.
"""

from dataclasses import replace

import numpy as np
import scipy.linalg as sla

from flex_deploy_sim.errors import FlexDeployError
from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem.modes import linearise
from flex_deploy_sim.fem.rotations import exp_so3, log_so3

GAP_TOL = 1e-6
NORM_TOL = 1e-8
SUBSPACE_TOL = 1e-8
METHODS = ('nelson', 'static')


class ModalDerivativeError(FlexDeployError, ValueError):
    """Bad input to a modal-derivative function (shape, normalisation, not an eigenpair)."""


class DegenerateModeError(ModalDerivativeError):
    """Nelson's method asked for a repeated (or nearly repeated) eigenvalue."""


def perturbed_state(model, state, inputs, dz):
    """Return the configuration of ``state`` moved by the free-dof increment ``dz``, at rest.

    Masters as ``Stepper._apply``: ``x += dz_x``, ``R = exp_so3(dz_theta) @ R``; slave nodes
    from the clamp and hinge maps at ``state.t`` (``dynamics.slave_maps``); velocities and
    accelerations zero, strains of the new configuration, no reactions. Usable by
    ``fem.modes.linearise`` (which reads ``x``, ``R`` and ``t``).

    Args:
        model, state, inputs: the ``Model``, a ``State`` and the ``Inputs`` (hinge schedules).
        dz: increment on the free dofs, shape (n_free,) [m, rad].

    Returns:
        A new ``State`` (same ``t``).
    """
    dz = _vector(dz, model.n_free, 'dz')
    P = model.n_nodes
    full = np.zeros(6 * P)
    full[model.free_dofs] = dz
    full = full.reshape(P, 6)
    x = state.x + full[:, :3]
    R = exp_so3(full[:, 3:]) @ state.R
    zeros = np.zeros((P, 3))
    maps = dyn.slave_maps(model, inputs, state.t)
    x, R, _, _, _, _, _ = dyn.physical_kinematics(model, maps, x, R, zeros, zeros, zeros,
                                                  zeros)
    turn = float(log_so3(state.R[0].T @ R[0]) @ model.deploy_axis_B)
    return replace(state, x=x, R=R, v=zeros, W=zeros.copy(), a=zeros.copy(), A=zeros.copy(),
                   strains=dyn.element_strains(model, x, R),
                   hub_angle=state.hub_angle + turn, reaction_x=zeros.copy(),
                   reaction_m=zeros.copy(), arm_origin=x.copy(), previous=None, pseudo=None)


def stiffness_derivative(model, state, inputs, direction, h, order=2):
    """Return ``(dK, dM)``: the derivatives of ``linearise``'s ``(K_T, M)`` along ``direction``.

    Seed eq. 3.9, ``dK_T/dz_s = sum_j phi_sj dK_T/dq_j`` with ``direction = phi_s``, by
    differences of the tangent along ``phi_s``: ``order=2`` the central difference
    ``D(h) = (K_T(q + h phi_s) - K_T(q - h phi_s)) / (2 h)`` (error O(h^2)); ``order=4``
    its Richardson extrapolation ``(4 D(h) - D(2 h)) / 3`` (error O(h^4), four tangents).
    The same for ``M`` (its rotary part ``R J R^T`` turns with the nodes; zero for the
    translations and for isotropic inertia).

    Why order 4 may be needed: on ``part1_hub_beam`` after 0.5 s of its load, the
    out-of-plane modes' Nelson derivatives from ``order=2`` at ``h_rel = 1e-4`` are off by
    up to 4e-4 (their rigid-rotation components react to the second derivative of the
    stressed tangent), against 2e-8 with ``order=4``; in-plane modes get 4e-7 from either.

    Args:
        direction: free-dof vector ``phi_s``, shape (n_free,) [m, rad per unit amplitude].
        h: step in the amplitude of ``direction`` (> 0); ``derivative_step`` picks one.
        order: 2 or 4.

    Returns:
        ``(dK, dM)``, each (n_free, n_free), per unit amplitude of ``direction``.
    """
    direction = _vector(direction, model.n_free, 'direction')
    if not (np.isfinite(h) and h > 0.0):
        raise ModalDerivativeError(f'h must be a finite step > 0, got {h!r}')
    if order not in (2, 4):
        raise ModalDerivativeError(f'order must be 2 or 4, got {order!r}')

    def central(step):
        K_p, M_p = linearise(model, perturbed_state(model, state, inputs, step * direction))
        K_m, M_m = linearise(model, perturbed_state(model, state, inputs, -step * direction))
        return (K_p - K_m) / (2.0 * step), (M_p - M_m) / (2.0 * step)

    dK, dM = central(h)
    if order == 4:
        dK2, dM2 = central(2.0 * h)
        dK = (4.0 * dK - dK2) / 3.0
        dM = (4.0 * dM - dM2) / 3.0
    return dK, dM


def derivative_step(model, direction, h_rel=1e-4):
    """Return the step ``h`` whose largest nodal displacement ``|h phi_s|`` is ``h_rel L``.

    ``L = model.L_char`` (total bar length); the displacement is the largest norm of a
    master node's translation in ``direction`` (shape (n_free,)); a purely rotational
    ``direction`` uses ``L`` times its largest rotation instead.
    """
    direction = _vector(direction, model.n_free, 'direction')
    if not (np.isfinite(h_rel) and h_rel > 0.0):
        raise ModalDerivativeError(f'h_rel must be a finite step > 0, got {h_rel!r}')
    L = max(model.L_char, 1e-12)
    full = np.zeros(6 * model.n_nodes)
    full[model.free_dofs] = direction
    full = full.reshape(-1, 6)
    amp = float(np.max(np.linalg.norm(full[:, :3], axis=1)))
    rot = float(np.max(np.linalg.norm(full[:, 3:], axis=1)))
    if amp <= 1e-12 * L * rot:
        amp = L * rot
    if amp == 0.0:
        raise ModalDerivativeError('direction is zero: no step can be chosen')
    return h_rel * L / amp


def eigenvalue_derivative(dK, dM, lam_r, phi_r):
    """Return ``dlam_r/dz_s = phi_r^T (dK - lam_r dM) phi_r`` [rad^2/s^2 per amplitude].

    ``phi_r`` (n,) mass-normalised; ``dK``, ``dM`` (n, n) along ``z_s``; ``lam_r`` simple.
    """
    return float(phi_r @ ((dK - lam_r * dM) @ phi_r))


def nelson_derivative(K, M, dK, dM, lam_r, phi_r, lams=None, gap_tol=GAP_TOL):
    """Return Nelson's eigenvector derivative ``dphi_r/dz_s`` (seed eqs. 3.7, 3.8), (n,).

    Differentiating ``(K - lam M) phi = 0`` (eq. 3.3) along ``z_s``:
    ``(K - lam_r M) dphi = f``, ``f = -(dK - lam_r dM) phi_r + dlam M phi_r`` with the
    eigenvalue derivative ``dlam = phi_r^T (dK - lam_r dM) phi_r``. ``K - lam_r M`` has the
    null vector ``phi_r``; following Nelson (1976, AIAA J. 14, 1201), the particular solution
    ``v`` with ``v_k = 0`` for ``k = argmax |phi_r|`` solves the system with row and column
    ``k`` deleted (eq. 3.7, ``(K - lam_r M)* v* = f*``), which is regular for a simple
    ``lam_r``, even when ``K`` itself is singular (rigid modes: ``-lam_r M`` is regular on
    them); then ``dphi = v + c phi_r`` with
    ``c = -phi_r^T M v - phi_r^T dM phi_r / 2`` from the normalisation ``phi^T M phi = 1``
    differentiated.

    The report prints eq. 3.8 as ``f = M phi_r^T (phi_r^T dK phi_r) - dK phi_r``: the
    transpose on the first ``phi_r`` is a misprint (``f`` is a vector; ``M phi_r`` times the
    scalar ``dlam``), and its ``dM = 0`` (no mass derivative). This is the formula with the
    mass derivative kept (Nelson's eq. for ``dM != 0``); with ``dM = 0`` it is eq. 3.8.

    Args:
        K, M: tangent and mass (n, n), symmetric; M positive definite.
        dK, dM: their derivatives along ``z_s`` (``stiffness_derivative``), (n, n).
        lam_r: the eigenvalue ``omega_r^2`` [rad^2/s^2]; phi_r: its eigenvector (n,),
            ``phi_r^T M phi_r = 1``.
        lams: all eigenvalues of ``(K, M)`` (or those near ``lam_r``) for the gap check;
            None computes them.
        gap_tol: another eigenvalue within ``gap_tol |lam_r|`` of ``lam_r`` is a repeat.

    Raises:
        DegenerateModeError: ``lam_r`` is repeated within ``gap_tol`` (use
            ``in_plane_subspace`` / ``restrict`` to separate the twins).
        ModalDerivativeError: ``phi_r`` is not mass-normalised, or ``lam_r`` is not an
            eigenvalue of ``(K, M)``.
    """
    n = K.shape[0]
    phi_r = _vector(phi_r, n, 'phi_r')
    Mphi = M @ phi_r
    norm = float(phi_r @ Mphi)
    if abs(norm - 1.0) > NORM_TOL:
        raise ModalDerivativeError(f'phi_r must be mass-normalised (phi^T M phi = 1), got '
                                   f'{norm:.12g}')
    if lams is None:
        lams = sla.eigh(K, M, eigvals_only=True)
    _check_simple(np.asarray(lams, dtype=float), lam_r, gap_tol)
    dlam = eigenvalue_derivative(dK, dM, lam_r, phi_r)
    f = -(dK - lam_r * dM) @ phi_r + dlam * Mphi
    k = int(np.argmax(np.abs(phi_r)))
    keep = np.arange(n) != k
    A = (K - lam_r * M)[np.ix_(keep, keep)]
    v = np.zeros(n)
    v[keep] = sla.solve(A, f[keep], assume_a='sym')
    c = -float(Mphi @ v) - 0.5 * float(phi_r @ (dM @ phi_r))
    return v + c * phi_r


def _check_simple(lams, lam_r, gap_tol):
    """Raise unless exactly one of ``lams`` lies within ``gap_tol |lam_r|`` of ``lam_r``."""
    scale = max(abs(lam_r), np.finfo(float).tiny)
    gaps = np.abs(lams - lam_r) / scale
    close = np.flatnonzero(gaps <= gap_tol)
    if close.size == 0:
        raise ModalDerivativeError(
            f'lam_r = {lam_r:.9g} is not an eigenvalue of (K, M) within {gap_tol:g} relative '
            f'(nearest {lams[np.argmin(gaps)]:.9g}); pass omega^2, not omega')
    if close.size > 1:
        raise DegenerateModeError(
            f'lam_r = {lam_r:.9g} is repeated: eigenvalues {lams[close].tolist()} lie within '
            f'{gap_tol:g} relative; the method of Nelson needs a simple eigenvalue: restrict the '
            f'problem to a subspace without the twin (in_plane_subspace, restrict)')


def static_derivative(K, dK, phi_r, rigid_modes=None, M=None):
    """Return the static modal derivative ``dphi_r/dz_s`` (Idelsohn & Cardona 1985), (n,).

    The inertia terms of Nelson's equation dropped: ``K dphi = -dK phi_r``. For an
    unrestrained structure ``K`` is singular on the rigid modes ``U`` (nearly so at a
    stressed configuration); the solution is taken on their M-orthogonal complement:
    ``dphi = sum_e phi_e phi_e^T (-dK phi_r) / lam_e`` over the elastic modes, which gives

    - ``K dphi = -(I - M U U^T) dK phi_r`` (the load with its rigid-body part, the inertia
      relief, removed), and
    - ``U^T M dphi = 0``.

    Computed without the elastic modes by a deflated solve: with ``U`` the rigid
    eigenvectors of ``(K, M)`` (``U^T M U = I``), ``K + sigma M U U^T M`` moves their
    eigenvalues by ``sigma = trace(K)/trace(M)`` and leaves the elastic ones, so it is
    regular; it is solved with the projected load ``(I - M U U^T)(-dK phi_r)`` and the
    result M-orthogonalised to ``U`` (for exact eigenvectors ``U`` either step alone gives
    the same result).

    Args:
        K: tangent (n, n), symmetric; dK: its derivative along ``z_s`` (n, n).
        phi_r: the mode (n,).
        rigid_modes: ``U``, the rigid eigenvectors of ``(K, M)``, mass-normalised,
            (n, n_rigid); None or empty when ``K`` is regular (then a plain solve).
        M: mass (n, n); needed with ``rigid_modes``.
    """
    n = K.shape[0]
    phi_r = _vector(phi_r, n, 'phi_r')
    rhs = -dK @ phi_r
    if rigid_modes is None or np.size(rigid_modes) == 0:
        return sla.solve(K, rhs, assume_a='sym')
    if M is None:
        raise ModalDerivativeError('static_derivative needs M with rigid_modes (the '
                                   'projection is M-orthogonal)')
    U = np.asarray(rigid_modes, dtype=float).reshape(n, -1)
    MU = M @ U
    gram = U.T @ MU
    if np.max(np.abs(gram - np.eye(U.shape[1]))) > NORM_TOL:
        raise ModalDerivativeError('rigid_modes must be mass-orthonormal (U^T M U = I), '
                                   f'got U^T M U =\n{gram}')
    rhs = rhs - MU @ (U.T @ rhs)
    sigma = np.trace(K) / np.trace(M)
    y = sla.solve(K + sigma * (MU @ MU.T), rhs, assume_a='sym')
    return y - U @ (MU.T @ y)


def in_plane_subspace(model, state):
    """Return the in-plane dofs as an orthonormal selection ``E``, shape (n_free, n_in).

    The plane is normal to the deployment axis ``a = R_hub model.deploy_axis_B`` (in N, at
    ``state``; without a hub ``deploy_axis_B`` read in N): per master node the two translations
    normal to ``a`` and the rotation about ``a`` (columns in node order). For ``a = z``
    these are the free dofs ``x, y, theta_z``, i.e. ``E`` selects columns of the identity
    (13 of the 27 free dofs of ``part1_hub_beam``).
    """
    return _plane_dofs(model, state, in_plane=True)


def out_of_plane_subspace(model, state):
    """Return the complement of ``in_plane_subspace``, shape (n_free, n_free - n_in).

    Per master node the translation along the deployment axis ``a`` and the two rotations
    about axes normal to it (``z, theta_x, theta_y`` for ``a = z``).
    """
    return _plane_dofs(model, state, in_plane=False)


def _plane_dofs(model, state, in_plane):
    """Return the in-plane (or out-of-plane) selection of the free dofs (see above)."""
    R_base = state.R[0] if model.has_hub else np.eye(3)
    a = R_base @ model.deploy_axis_B
    # Two unit vectors normal to a: the coordinate axis least aligned with it, orthogonalised.
    e1 = np.eye(3)[int(np.argmin(np.abs(a)))]
    e1 = e1 - (e1 @ a) * a
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    in_plane_sets = ((0, (e1, e2)), (3, (a,)))
    normal_sets = ((0, (a,)), (3, (e1, e2)))
    P = model.n_nodes
    index = -np.ones(6 * P, dtype=np.int64)
    index[model.free_dofs] = np.arange(model.n_free)
    index = index.reshape(P, 6)
    cols = []
    for p in range(P):
        for block, vectors in (in_plane_sets if in_plane else normal_sets):
            dofs = index[p, block:block + 3]
            for vec in vectors:
                col = np.zeros(model.n_free)
                col[dofs[dofs >= 0]] = vec[dofs >= 0]
                norm = np.linalg.norm(col)
                if norm > 1e-12:
                    cols.append(col / norm)
    return np.array(cols).T.reshape(model.n_free, -1)


def restrict(A, subspace):
    """Return ``E^T A E`` for the selection ``E = subspace`` (n, m); ``A`` itself for None."""
    return A if subspace is None else subspace.T @ A @ subspace


def subspace_coupling(K, M, subspace):
    """Return how far ``subspace`` is from invariant: ``max`` of the coupling ratios.

    ``||E^T A F|| / ||A||`` (Frobenius) for ``A = K, M`` with ``F`` the orthonormal
    complement of ``E``; about round-off (1e-12 or below) when the configuration is
    symmetric about the plane, so that the restricted eigenpairs are exact.
    """
    E = np.asarray(subspace, dtype=float)
    F = sla.null_space(E.T)
    return max(float(np.linalg.norm(E.T @ A @ F) / np.linalg.norm(A)) for A in (K, M))


def rigid_mode_count(model, subspace=None, state=None):
    """Return the number of rigid modes the constraints allow (in ``subspace``, if given).

    The rigid motions of the free dofs: three translations unless the hub's translation is
    fixed, three rotations (about the hub's centre) unless its rotation is prescribed; a
    model without a hub has six. Within ``subspace`` (n_free, m) only those lying in it
    count (for the in-plane dofs of a hub with fixed translation: one). ``state`` gives the
    node positions for the rotations (default: the reference positions).
    """
    if model.rigid:
        return 0
    x = model.x0 if state is None else state.x
    U = _rigid_motions(model, x)
    if U.shape[1] == 0:
        return 0
    if subspace is None:
        return int(np.linalg.matrix_rank(U))
    Q = sla.orth(U)
    s = np.linalg.svd(np.asarray(subspace).T @ Q, compute_uv=False)
    return int(np.count_nonzero(s > 1.0 - SUBSPACE_TOL))


def _rigid_motions(model, x):
    """Return the rigid motions allowed on the free dofs as columns, (n_free, 0..6)."""
    P = model.n_nodes
    cols = []
    trans = not (model.has_hub and model.hub_translation_fixed)
    rot = not (model.has_hub and model.hub_rotation_prescribed)
    centre = x[0]
    for i in range(3):
        e = np.eye(3)[i]
        if trans:
            u = np.zeros((P, 6))
            u[:, :3] = e
            cols.append(u.ravel()[model.free_dofs])
        if rot:
            u = np.zeros((P, 6))
            u[:, :3] = np.cross(e, x - centre)
            u[:, 3:] = e
            cols.append(u.ravel()[model.free_dofs])
    return np.array(cols).T.reshape(model.n_free, -1)


def eigenmodes(K, M, subspace=None):
    """Return every mode ``(lams, phis)`` of ``(K, M)`` (restricted to ``subspace``).

    ``lams`` ascending (m,) [rad^2/s^2]; ``phis`` (n, m) mass-normalised on the full dofs
    (``E phi_sub``), each with its largest-magnitude component positive (as
    ``compute_modes``).
    """
    lams, phis = sla.eigh(restrict(K, subspace), restrict(M, subspace))
    if subspace is not None:
        phis = subspace @ phis
    norms = np.sqrt(np.einsum('im,ij,jm->m', phis, M, phis))
    phis = phis / norms
    sign = np.sign(phis[np.argmax(np.abs(phis), axis=0), np.arange(phis.shape[1])])
    return lams, phis * np.where(sign == 0.0, 1.0, sign)


def elastic_modes(model, state, n_modes, subspace=None):
    """Return ``(lams, phis, rigid)`` of ``state``: elastic and rigid modes, full free dofs.

    The ``rigid_mode_count`` modes of smallest ``|lam|`` are the rigid ones (``rigid``,
    (n_free, n_rigid)); the next ``n_modes`` are ``lams`` (n_modes,) [rad^2/s^2] and
    ``phis`` (n_free, n_modes), as ``eigenmodes`` orders and signs them.
    """
    K, M = linearise(model, state)
    lams, phis = eigenmodes(K, M, subspace)
    n_rigid = rigid_mode_count(model, subspace, state)
    order = np.argsort(np.abs(lams))
    rigid_idx = np.sort(order[:n_rigid])
    elastic = np.setdiff1d(np.arange(lams.size), rigid_idx)[:n_modes]
    return lams[elastic], phis[:, elastic], phis[:, rigid_idx]


def modal_derivatives(model, state, inputs, phis, lams, pairs, method='nelson', h_rel=1e-4,
                      subspace=None, order=4, gap_tol=GAP_TOL):
    """Return the modal derivatives ``dphi_r/dz_s`` for the ``(r, s)`` pairs (seed eq. 3.6).

    Args:
        model, state, inputs: the configuration (its velocities are ignored).
        phis: mass-normalised modes on the free dofs, (n_free, m) (``elastic_modes``).
        lams: their eigenvalues ``omega^2`` (m,) [rad^2/s^2] (nelson only; None for static).
        pairs: iterable of ``(r, s)``, 0-based columns of ``phis``.
        method: ``'nelson'`` (eqs. 3.7 to 3.9) or ``'static'`` (Idelsohn & Cardona).
        h_rel: the step of ``stiffness_derivative`` moves some node by ``h_rel L_char``
            (``derivative_step``).
        subspace: a selection ``E`` (n_free, n_sub) such as ``in_plane_subspace``: the
            eigenproblem is restricted to it (the modes ``r`` of the pairs must lie in it;
            the directions ``phi_s`` may be any free-dof vectors) and the results expanded
            back; None uses every free dof.
        order: difference order of ``stiffness_derivative`` (4 by default: see there).
        gap_tol: repeated-eigenvalue tolerance of ``nelson_derivative``.

    Returns:
        A list of vectors (n_free,), one per pair, per unit modal amplitude ``z_s``.

    Raises:
        ModalDerivativeError: bad method, pair, mode outside ``subspace``;
            DegenerateModeError for a repeated ``lam_r`` (nelson).
    """
    if method not in METHODS:
        raise ModalDerivativeError(f'method must be one of {list(METHODS)}, got {method!r}')
    n = model.n_free
    phis = np.asarray(phis, dtype=float).reshape(n, -1)
    lams = np.zeros(0) if lams is None else np.asarray(lams, dtype=float).ravel()
    m = phis.shape[1]
    if method == 'nelson' and lams.size != m:
        raise ModalDerivativeError(f'lams must have one value per mode ({m}), got {lams.size}')
    pairs = [tuple(int(i) for i in p) for p in pairs]
    for p in pairs:
        if len(p) != 2 or not all(0 <= i < m for i in p):
            raise ModalDerivativeError(f'pairs must be (r, s) with 0 <= r, s < {m}, got {p}')
    E = None if subspace is None else np.asarray(subspace, dtype=float).reshape(n, -1)
    ref = perturbed_state(model, state, inputs, np.zeros(n))
    K, M = linearise(model, ref)
    K_s, M_s = restrict(K, E), restrict(M, E)
    phis_s = phis if E is None else E.T @ phis
    if E is not None:
        rs = sorted({r for r, _ in pairs})
        off = np.linalg.norm(phis[:, rs] - E @ phis_s[:, rs], axis=0)
        off = off / np.linalg.norm(phis[:, rs], axis=0)
        if np.any(off > SUBSPACE_TOL):
            bad = [rs[i] for i in np.flatnonzero(off > SUBSPACE_TOL)]
            raise ModalDerivativeError(
                f'modes {bad} (the r of pairs) do not lie in the subspace (relative distance '
                f'{off.max():.3g}); compute them with elastic_modes(..., subspace=...)')
    all_lams, all_phis = sla.eigh(K_s, M_s)
    rigid = None
    if method == 'static':
        n_rigid = rigid_mode_count(model, E, state)
        rigid = all_phis[:, np.sort(np.argsort(np.abs(all_lams))[:n_rigid])]
    derivs = {}
    out = []
    for r, s in pairs:
        if s not in derivs:
            h = derivative_step(model, phis[:, s], h_rel)
            dK, dM = stiffness_derivative(model, ref, inputs, phis[:, s], h, order)
            derivs[s] = (restrict(dK, E), restrict(dM, E))
        dK_s, dM_s = derivs[s]
        if method == 'nelson':
            d = nelson_derivative(K_s, M_s, dK_s, dM_s, lams[r], phis_s[:, r], all_lams,
                                  gap_tol)
        else:
            d = static_derivative(K_s, dK_s, phis_s[:, r], rigid, M_s)
        out.append(d if E is None else E @ d)
    return out


def _vector(v, n, name):
    """Return ``v`` as a float vector of length ``n`` or raise ``ModalDerivativeError``."""
    v = np.asarray(v, dtype=float)
    if v.shape != (n,):
        raise ModalDerivativeError(f'{name} must have shape ({n},), got {v.shape}')
    if not np.all(np.isfinite(v)):
        raise ModalDerivativeError(f'{name} must be finite')
    return v
