"""Geometrically exact (Reissner-Simo) 3-node beam element, total Lagrangian, vectorised.

Kinematics (Simo 1985, CMAME 49; Simo & Vu-Quoc 1986, CMAME 58): a centre line ``x(s)`` [m]
in the inertial frame N and a section frame S with ``R(s) = dcm_NS`` (columns ``e1`` along the
bar, ``e2``, ``e3`` the principal section axes). Material strains, measured against the
stress-free reference ``X(s), R0(s)`` (which may be curved and twisted):

- ``Gamma = R^T x' - Gamma0`` (axial, shear 2, shear 3) [-],
- ``K = axial(R^T R') - K0`` (torsion, bending about e2, bending about e3) [1/m],

with ``' = d/ds`` along the reference arc length ``s``. Stress resultants in S components
``N = C_N Gamma`` [N] and ``M = C_M K`` [N m] with ``C_N = diag(EA, kGA_2, kGA_3)``,
``C_M = diag(GJ, EI_2, EI_3)``. Strain energy ``int 1/2 (Gamma.C_N Gamma + K.C_M K) ds``.

Discretisation: quadratic Lagrange shape functions ``N_a(xi)`` on nodes ``xi = -1, 0, 1``
(seed report Part II Fig. 1: three nodes, six DOFs each), two-point Gauss integration of the
stiffness (reduced, against shear locking), three-point Gauss for the mass (exact for the
quadratic products of a straight element). Positions are interpolated directly; rotations
after Crisfield & Jelenic (1999, Proc. R. Soc. A 455, sections 4-5): relative to the middle
node ``R_r``, ``psi_a = log(R_r^T R_a)``, ``psi(s) = sum N_a psi_a``,
``R(s) = R_r exp(psi(s))``, material curvature ``k = T(psi)^T psi'``. Only rotations relative
to the element's middle node enter, so the strains are objective, independent of the path
and of the number of full turns the element has made.

Virtual work: spatial spin variations ``delta theta(s) = sum N_a delta theta_a`` and
``delta x(s) = sum N_a delta x_a`` give the internal nodal force and spatial moment

    f_a = int N_a' n ds,    m_a = int (N_a' m - N_a x' x n) ds,

with spatial resultants ``n = R N``, ``m = R M`` (Simo & Vu-Quoc 1986, eq. 4.5). The
interpolation of the spin is the usual approximation (Simo & Vu-Quoc's), not the exact
variation of the Crisfield-Jelenic rotation field, so ``(f, m)`` equals the gradient of the
energy up to a discretisation error that vanishes with mesh refinement (and exactly on
straight elements in states of constant curvature); it is exactly momentum consistent:
``sum f_a = 0`` and ``sum (x_a x f_a + m_a) = 0`` for every state.

Array conventions: ``n_el`` elements, ``n_gp`` Gauss points; nodal positions ``x`` shape
``(n_el, 3, 3)`` [m] (element, node, component in N); nodal rotations ``R`` shape
``(n_el, 3, 3, 3)`` (element, node, 3x3 dcm_NS). Symbols: ``EA``, ``kGA`` [N], ``GJ``, ``EI``
[N m^2], ``rho_A`` [kg/m], ``rho_I = [rho_J, rho_I2, rho_I3]`` [kg m].
"""

from dataclasses import dataclass
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from flex_deploy_sim.fem.compiled import kernels as _kernels
from flex_deploy_sim.fem.rotations import cross
from flex_deploy_sim.fem.rotations import dexp_so3
from flex_deploy_sim.fem.rotations import exp_so3
from flex_deploy_sim.fem.rotations import log_so3
from flex_deploy_sim.fem.rotations import skew


_G2 = 1.0 / np.sqrt(3.0)
_G3 = np.sqrt(0.6)


class Beam3:
    """Three-node quadratic Reissner-Simo beam element (18 DOFs), class-level metadata.

    ``gauss_stiffness`` and ``gauss_mass`` are ``(points, weights)`` on ``xi in [-1, 1]``.
    """

    n_nodes = 3
    nodal_dofs = 6
    xi_nodes = (-1.0, 0.0, 1.0)
    gauss_stiffness = (np.array([-_G2, _G2]), np.array([1.0, 1.0]))
    gauss_mass = (np.array([-_G3, 0.0, _G3]), np.array([5.0, 8.0, 5.0]) / 9.0)

    @staticmethod
    def shape(xi):
        """Return the quadratic Lagrange values N_a(xi), (..., 3), at points xi (...)."""
        xi = np.asarray(xi, dtype=float)
        return np.stack([0.5 * xi * (xi - 1.0), 1.0 - xi * xi, 0.5 * xi * (xi + 1.0)], axis=-1)

    @staticmethod
    def dshape(xi):
        """Return ``dN_a/dxi``, shape (..., 3), for xi of shape (...)."""
        xi = np.asarray(xi, dtype=float)
        return np.stack([xi - 0.5, -2.0 * xi, xi + 0.5], axis=-1)


@dataclass(frozen=True)
class BeamRef:
    """Immutable reference data of ``n_el`` Beam3 elements (built by :func:`make_reference`).

    Stiffness rule (``n_gp = 2``): ``N`` (n_gp, 3), ``weights`` (n_gp,), ``jac`` (n_el, n_gp)
    = |dX/dxi| [m], ``dN_ds`` (n_el, n_gp, 3) [1/m], ``Gamma0``, ``K0`` (n_el, n_gp, 3) [-],
    [1/m]. Mass rule (3 points): ``N_mass`` (3, 3), ``weights_mass`` (3,), ``jac_mass``
    (n_el, 3) [m]. Sections: ``C_N``, ``C_M`` (n_el, 3) [N], [N m^2]; ``rho_A`` (n_el,)
    [kg/m]; ``rho_I`` (n_el, 3) [kg m]. ``X`` (n_el, 3, 3) [m], ``R0`` (n_el, 3, 3, 3),
    ``length`` (n_el,) [m] (arc length of the interpolated reference, 3-point rule).
    """

    X: np.ndarray
    R0: np.ndarray
    C_N: np.ndarray
    C_M: np.ndarray
    rho_A: np.ndarray
    rho_I: np.ndarray
    N: np.ndarray
    weights: np.ndarray
    jac: np.ndarray
    dN_ds: np.ndarray
    Gamma0: np.ndarray
    K0: np.ndarray
    N_mass: np.ndarray
    weights_mass: np.ndarray
    jac_mass: np.ndarray
    length: np.ndarray

    @property
    def n_el(self):
        """Number of elements."""
        return self.X.shape[0]


class Strains(NamedTuple):
    """Strains at the stiffness Gauss points of every element.

    ``Gamma`` (n_el, n_gp, 3) [-] and ``K`` (n_el, n_gp, 3) [1/m]: material strains minus
    their reference values; ``R_gp`` (n_el, n_gp, 3, 3) interpolated dcm_NS; ``dx_ds``
    (n_el, n_gp, 3) [-] centre-line tangent in N.
    """

    Gamma: np.ndarray
    K: np.ndarray
    R_gp: np.ndarray
    dx_ds: np.ndarray


def _per_element(value, n_el, width=None):
    """Broadcast a per-element property to (n_el,) or (n_el, width) floats."""
    value = np.asarray(value, dtype=float)
    shape = (n_el,) if width is None else (n_el, width)
    return np.array(np.broadcast_to(value, shape), dtype=float)


def make_reference(X, R0, C_N, C_M, rho_A, rho_I):
    """Build the :class:`BeamRef` of elements whose stress-free state is ``(X, R0)``.

    X: reference nodal positions, shape (n_el, 3, 3) [m]. R0: reference nodal rotations
    dcm_NS, shape (n_el, 3, 3, 3). C_N = (EA, kGA_2, kGA_3) [N], C_M = (GJ, EI_2, EI_3)
    [N m^2], each shape (3,) or (n_el, 3). rho_A: scalar or (n_el,) [kg/m]. rho_I =
    (rho_J, rho_I2, rho_I3), shape (3,) or (n_el, 3) [kg m].
    ``Gamma0`` and ``K0`` are the strains of the reference itself, so it is stress free.
    """
    X = np.asarray(X, dtype=float)
    R0 = np.asarray(R0, dtype=float)
    n_el = X.shape[0]
    xi, w = Beam3.gauss_stiffness
    N = Beam3.shape(xi)
    dN = Beam3.dshape(xi)
    dX = np.einsum('gi,eic->egc', dN, X)
    jac = np.linalg.norm(dX, axis=-1)
    dN_ds = dN[None, :, :] / jac[:, :, None]
    xi_m, w_m = Beam3.gauss_mass
    N_m = Beam3.shape(xi_m)
    jac_m = np.linalg.norm(np.einsum('gi,eic->egc', Beam3.dshape(xi_m), X), axis=-1)
    zeros = np.zeros((n_el, xi.size, 3))
    ref = BeamRef(
        X=X, R0=R0,
        C_N=_per_element(C_N, n_el, 3), C_M=_per_element(C_M, n_el, 3),
        rho_A=_per_element(rho_A, n_el), rho_I=_per_element(rho_I, n_el, 3),
        N=N, weights=np.array(w), jac=jac, dN_ds=dN_ds, Gamma0=zeros, K0=zeros,
        N_mass=N_m, weights_mass=np.array(w_m), jac_mass=jac_m,
        length=jac_m @ w_m)
    s0 = strains(ref, X, R0)
    return replace(ref, Gamma0=s0.Gamma, K0=s0.K)


def strains(ref, x, R):
    """Return the :class:`Strains` of the state ``(x, R)``.

    x: nodal positions, shape (n_el, 3, 3) [m]; R: nodal dcm_NS, shape (n_el, 3, 3, 3).
    Crisfield-Jelenic interpolation relative to the middle node (module docstring).
    Runs the compiled kernel (``_kernels``) when numba is installed, else ``strains_numpy``.
    """
    if _kernels is None:
        return strains_numpy(ref, x, R)
    c = np.ascontiguousarray
    return Strains(*_kernels.strains(c(R, dtype=float), c(x, dtype=float), ref.N, ref.dN_ds,
                                     ref.Gamma0, ref.K0))


def strains_numpy(ref, x, R):
    """Return the :class:`Strains` of ``(x, R)``: the vectorised numpy reference version."""
    R_r = R[:, 1]
    rel = np.einsum('eba,eibc->eiac', R_r, R)
    psi_n = log_so3(rel)                                        # (n_el, 3, 3)
    psi = np.einsum('gi,eic->egc', ref.N, psi_n)
    dpsi = np.einsum('egi,eic->egc', ref.dN_ds, psi_n)
    R_gp = np.einsum('eab,egbc->egac', R_r, exp_so3(psi))
    k = np.einsum('egba,egb->ega', dexp_so3(psi), dpsi)         # T(psi)^T psi'
    dx_ds = np.einsum('egi,eic->egc', ref.dN_ds, x)
    Gamma = np.einsum('egba,egb->ega', R_gp, dx_ds) - ref.Gamma0
    return Strains(Gamma=Gamma, K=k - ref.K0, R_gp=R_gp, dx_ds=dx_ds)


def nodal_forces(ref, R_gp, dx_ds, N_mat, M_mat):
    """Return the internal nodal forces and spatial moments of given stress resultants.

    R_gp: (n_el, n_gp, 3, 3) section rotations; dx_ds: (n_el, n_gp, 3) tangents [-];
    N_mat, M_mat: (n_el, n_gp, 3) material resultants [N], [N m].
    Returns ``f`` [N] and ``m`` [N m], each (n_el, 3 nodes, 3 components in N):
    ``f_a = int N_a' n ds``, ``m_a = int (N_a' m - N_a x' x n) ds`` (module docstring). The
    geometry (R_gp, dx_ds) and the stresses may come from different configurations (for
    example a mid-step geometry and averaged strains); ``sum f_a = 0`` always, and
    ``sum (x_a x f_a + m_a) = 0`` when ``dx_ds`` is the tangent interpolated from ``x``.
    Runs the compiled kernel when numba is installed, else ``nodal_forces_numpy``.
    """
    if _kernels is None:
        return nodal_forces_numpy(ref, R_gp, dx_ds, N_mat, M_mat)
    c = np.ascontiguousarray
    wj = c(ref.weights[None, :] * ref.jac)
    return _kernels.nodal_forces(c(R_gp, dtype=float), c(dx_ds, dtype=float),
                                 c(N_mat, dtype=float), c(M_mat, dtype=float), wj,
                                 ref.dN_ds, ref.N)


def nodal_forces_numpy(ref, R_gp, dx_ds, N_mat, M_mat):
    """Return the internal nodal forces and moments: the vectorised numpy reference version."""
    n = np.einsum('egab,egb->ega', R_gp, N_mat)
    m = np.einsum('egab,egb->ega', R_gp, M_mat)
    wj = ref.weights[None, :] * ref.jac                           # (n_el, n_gp)
    f = np.einsum('eg,egi,egc->eic', wj, ref.dN_ds, n)
    xn = cross(dx_ds, n)
    mom = (np.einsum('eg,egi,egc->eic', wj, ref.dN_ds, m)
           - np.einsum('eg,gi,egc->eic', wj, ref.N, xn))
    return f, mom


def internal_forces(ref, x, R):
    """Return the internal nodal forces, moments and strain energy of the state ``(x, R)``.

    x: (n_el, 3, 3) [m]; R: (n_el, 3, 3, 3). Returns ``f`` (n_el, 3, 3) [N], ``m``
    (n_el, 3, 3) [N m] (spatial, N components) and ``energy`` (n_el,) [J].
    """
    st = strains(ref, x, R)
    N_mat = ref.C_N[:, None, :] * st.Gamma
    M_mat = ref.C_M[:, None, :] * st.K
    f, m = nodal_forces(ref, st.R_gp, st.dx_ds, N_mat, M_mat)
    density = np.sum(N_mat * st.Gamma + M_mat * st.K, axis=-1)   # (n_el, n_gp)
    energy = 0.5 * np.sum(ref.weights[None, :] * ref.jac * density, axis=-1)
    return f, m, energy


def _tile(ref, k):
    """Return ``ref`` with every per-element array repeated ``k`` times along axis 0."""
    per_element = ('X', 'R0', 'C_N', 'C_M', 'rho_A', 'rho_I', 'jac', 'dN_ds', 'Gamma0',
                   'K0', 'jac_mass', 'length')
    return replace(ref, **{
        name: np.concatenate([getattr(ref, name)] * k, axis=0) for name in per_element})


def perturb(x, R, du):
    """Return the state ``(x + du_x, exp_so3(du_theta) R)`` of a stacked nodal increment.

    x: (..., 3, 3) [m]; R: (..., 3, 3, 3); du: (..., 3 nodes, 6) = [dx, dtheta] per node
    [m, rad], dtheta a spatial spin.
    """
    return x + du[..., :3], np.einsum('...ab,...bc->...ac', exp_so3(du[..., 3:]), R)


def stacked_residual(ref, x, R):
    """Return the internal forces stacked as ``[f_1, m_1, f_2, m_2, f_3, m_3]``, (n_el, 18)."""
    f, m, _ = internal_forces(ref, x, R)
    return np.concatenate([f, m], axis=-1).reshape(f.shape[0], 18)


# Relative translation step (times the element length) and rotation step [rad] of the
# finite-difference tangent; see tangent().
FD_STEP_TRANSLATION = 1e-5
FD_STEP_ROTATION = 1e-5


def tangent(ref, x, R):
    """Return the element tangent matrices ``K_e = d r / d u``, shape (n_el, 18, 18).

    r = [f_1, m_1, f_2, m_2, f_3, m_3] (internal force [N] and moment [N m] per node, see
    :func:`internal_forces`) and u = [dx_1, dtheta_1, ..., dx_3, dtheta_3] with
    ``x_a <- x_a + dx_a`` [m] and ``R_a <- exp_so3(dtheta_a) R_a`` [rad] (spatial spin).
    Columns are in [N/m], [N/rad], [N m/m], [N m/rad].

    Computed by central differences: dof k of node a perturbed by +-h, column
    ``(r+ - r-) / (2 h)``. Runs the compiled kernel (``_kernels.tangent``: element by
    element, reusing the unperturbed strains where a perturbation leaves them, so the same
    differences at a fraction of the work) when numba is installed, else
    :func:`tangent_numpy` (the 18 perturbed copies of every element stacked along the
    element axis: two kernel evaluations on ``18 n_el`` elements). Why not the closed form:
    the exact linearisation of the Crisfield-Jelenic interpolation involves the derivatives
    of log and of T(psi) (Jelenic & Crisfield 1999, eqs. 4.19-4.24) and is long and
    error-prone; the difference tangent needs no upkeep when the kernel changes.
    Steps: ``FD_STEP_TRANSLATION`` times the element length and ``FD_STEP_ROTATION`` rad,
    both 1e-5 (tuned). Measured against a Richardson-extrapolated difference on randomly
    deformed curved elements (test_beam.py): relative error of ``K_e v`` about 1e-11 with
    these steps, 6e-11 at 1e-4 (truncation), 1e-10 at 1e-6 and 1e-9 at 1e-7 (round-off).
    The matrix is not symmetric in general: stressed states give the usual unsymmetric
    geometric stiffness of spatial spins, and on curved elements the interpolated spin
    (module docstring) makes even the stress-free tangent slightly unsymmetric (relative
    1e-2 on the 8-element Bathe-Bolourchi arc, vanishing with refinement). Loads are not
    included.
    """
    if _kernels is None:
        return tangent_numpy(ref, x, R)
    c = np.ascontiguousarray
    wj = c(ref.weights[None, :] * ref.jac)
    return _kernels.tangent(c(x, dtype=float), c(R, dtype=float), c(ref.C_N), c(ref.C_M),
                            ref.N, ref.dN_ds, ref.Gamma0, ref.K0, wj,
                            FD_STEP_TRANSLATION * ref.length, FD_STEP_ROTATION)


def tangent_numpy(ref, x, R):
    """Return :func:`tangent` by batched numpy differences (the reference version)."""
    n_el = x.shape[0]
    h = np.zeros((n_el, 3, 6))
    h[:, :, :3] = FD_STEP_TRANSLATION * ref.length[:, None, None]
    h[:, :, 3:] = FD_STEP_ROTATION
    h = h.reshape(n_el, 18)
    # du[k, e] perturbs DOF k of element e by h[e, k].
    du = np.zeros((18, n_el, 18))
    du[np.arange(18), :, np.arange(18)] = h.T
    du = du.reshape(18 * n_el, 3, 6)
    big = _tile(ref, 18)
    x_big = np.concatenate([x] * 18, axis=0)
    R_big = np.concatenate([R] * 18, axis=0)
    r_plus = stacked_residual(big, *perturb(x_big, R_big, du)).reshape(18, n_el, 18)
    r_minus = stacked_residual(big, *perturb(x_big, R_big, -du)).reshape(18, n_el, 18)
    d = (r_plus - r_minus) / (2.0 * h.T[:, :, None])             # (k, e, row)
    return np.transpose(d, (1, 2, 0))


def closed_form_tangent(ref, x, R):
    """Return the closed-form element tangents (n_el, 18, 18), as :func:`tangent` lays out.

    The linearisation of the nodal forces (module docstring) with the interpolated spin:
    material part ``R C R^T`` plus the geometric stiffness of the stress resultants (Simo &
    Vu-Quoc 1986, section 5, spatial form). The forces' rotation field is Crisfield-
    Jelenic's, whose exact variation differs from the interpolated spin by terms of second
    order in the relative rotations within an element: the two tangents agree exactly
    (round-off) on elements without relative rotation and to 1.3e-3 relative on a strongly
    bent 8-element beam, the error falling with the element length squared
    (``test_closed_form_tangent.py``).
    Newton converges with it in as many iterations as with the difference tangent on the
    bundled cases (docs/performance.md, "Performance"), for a tenth of the work. Compiled kernel
    (``_kernels.closed_form_tangent``) when numba is installed, else numpy.
    """
    if _kernels is None:
        return closed_form_tangent_numpy(ref, x, R)
    c = np.ascontiguousarray
    n_el = x.shape[0]
    wj = c(ref.weights[None, :] * ref.jac)
    return _kernels.closed_form_tangent(
        c(x, dtype=float), c(R, dtype=float), c(np.broadcast_to(ref.C_N, (n_el, 3))),
        c(np.broadcast_to(ref.C_M, (n_el, 3))), ref.N, ref.dN_ds, ref.Gamma0, ref.K0, wj)


def closed_form_tangent_numpy(ref, x, R):
    """Return :func:`closed_form_tangent` in numpy (the reference version)."""
    st = strains_numpy(ref, x, R)
    n_el = x.shape[0]
    C_N = np.broadcast_to(ref.C_N, (n_el, 3))[:, None, :]
    C_M = np.broadcast_to(ref.C_M, (n_el, 3))[:, None, :]
    n = np.einsum('egab,egb->ega', st.R_gp, C_N * st.Gamma)
    m = np.einsum('egab,egb->ega', st.R_gp, C_M * st.K)
    return closed_form_blocks(ref, st.R_gp, st.R_gp, st.dx_ds, st.dx_ds, n, m, 1.0)


def closed_form_blocks(ref, R_m, R_1, dx_m, dx_1, n, m, half, spin=None):
    """Return the closed-form tangents (n_el, 18, 18) from Gauss-point quantities.

    The forces act through the geometry ``R_m``, ``dx_m`` (n_el, n_gp, ...) with the spatial
    resultants ``n``, ``m``; the stress comes from ``half`` times the strains of the state
    ``R_1``, ``dx_1`` being differentiated (``half`` = 1: the plain forces, where both
    states are one; 0.5: the midpoint forces, whose geometry moves by half the end's
    increment). Per Gauss point, with ``c_N = half R_m C_N R_1^T`` (``c_M`` alike), ``X``
    the skew matrix of x' and ``S_n``, ``S_m`` those of ``half n``, ``half m``:
    ``df_i = sum_j N_i' (N_j' c_N dx_j + N_j A dth_j)`` with ``A = c_N X_1 - S_n``, and
    ``dm_i = sum_j [N_i N_j' B dx_j + (N_i' N_j' c_M - N_i' N_j S_m - N_i N_j X_m A) dth_j]``
    with ``B = S_n - X_m c_N``; the terms of the geometry's own spin (``S_n``, ``S_m`` in
    the spin columns and ``X_m S_n``) act through ``spin`` (n_el, 3 nodes, 3, 3): the
    geometry's nodal spin per unit end spin divided by ``half`` (None: the identity).
    """
    n_el = R_m.shape[0]
    C_N = np.broadcast_to(ref.C_N, (n_el, 3))
    C_M = np.broadcast_to(ref.C_M, (n_el, 3))
    cN = half * np.einsum('egac,ec,egbc->egab', R_m, C_N, R_1)
    cM = half * np.einsum('egac,ec,egbc->egab', R_m, C_M, R_1)
    X1 = skew(dx_1)
    Xm = skew(dx_m)
    Sn = skew(half * n)
    Sm = skew(half * m)
    A = cN @ X1
    B = Sn - Xm @ cN
    D = -Xm @ A
    wj = ref.weights[None, :] * ref.jac
    dN = ref.dN_ds
    Nf = np.broadcast_to(ref.N, dN.shape)
    K = np.zeros((n_el, 3, 6, 3, 6))
    K[:, :, :3, :, :3] = np.einsum('eg,egi,egj,egpq->eipjq', wj, dN, dN, cN)
    K[:, :, :3, :, 3:] = np.einsum('eg,egi,egj,egpq->eipjq', wj, dN, Nf, A)
    K[:, :, 3:, :, :3] = np.einsum('eg,egi,egj,egpq->eipjq', wj, Nf, dN, B)
    K[:, :, 3:, :, 3:] = (np.einsum('eg,egi,egj,egpq->eipjq', wj, dN, dN, cM)
                          + np.einsum('eg,egi,egj,egpq->eipjq', wj, Nf, Nf, D))
    # The geometry's own spin.
    mid = np.zeros((n_el, 3, 6, 3, 3))
    mid[:, :, :3] = -np.einsum('eg,egi,egj,egpq->eipjq', wj, dN, Nf, Sn)
    mid[:, :, 3:] = (np.einsum('eg,egi,egj,egpq->eipjq', wj, Nf, Nf, Xm @ Sn)
                     - np.einsum('eg,egi,egj,egpq->eipjq', wj, dN, Nf, Sm))
    if spin is not None:
        mid = np.einsum('eipjk,ejkq->eipjq', mid, spin)
    K[:, :, :, :, 3:] += mid
    return K.reshape(n_el, 18, 18)


def mass_matrix(ref):
    """Return the consistent translational mass ``rho_A int N_a N_b ds``, (n_el, 3, 3) [kg].

    Three-point Gauss (exact for a straight element). The element's translational mass
    matrix on the 9 position DOFs is ``kron(M_e, I_3)``; it is constant in time.
    """
    wj = ref.weights_mass[None, :] * ref.jac_mass
    return ref.rho_A[:, None, None] * np.einsum('eg,ga,gb->eab', wj, ref.N_mass, ref.N_mass)


def lumped_rotary_inertia(ref):
    """Return the lumped nodal rotary inertias in the section frame, (n_el, 3, 3) [kg m^2].

    ``J_e[e, a] = rho_I * int N_a ds`` (row-sum lumping; the diagonal of the material inertia
    ``diag(rho_J, rho_I2, rho_I3)`` of node ``a``). In N components it is
    ``R_a diag(J) R_a^T``. Translations use the consistent mass, rotations this lumped one:
    the rotary inertia of slender bars is small (of order ``(r/L)^2`` of the translational
    one), and lumping keeps each node's rotational equation of rigid-body form
    (``J W' + W x J W`` in the section frame; Simo & Vu-Quoc 1988, CMAME 66), so the
    gyroscopic terms and the Lie-group update stay node-local.
    """
    wj = ref.weights_mass[None, :] * ref.jac_mass
    share = np.einsum('eg,ga->ea', wj, ref.N_mass)
    return ref.rho_I[:, None, :] * share[:, :, None]
