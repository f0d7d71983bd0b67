"""A small static Newton solver for clamped-free chains of Beam3 elements.

Used by the tests and benchmarks to verify the beam element against closed forms and
published large-deflection results. The chain's nodes are numbered along it (element ``e``
owns nodes ``2e, 2e + 1, 2e + 2``), node 0 is clamped at its reference pose and the tip node
``2 n_el`` carries dead loads (fixed direction in N). Unknowns: 6 per free node,
``[dx, dtheta]`` [m, rad], positions updated additively and rotations multiplicatively,
``R <- exp_so3(dtheta) R`` (spatial spin; FORMULATION.md, "Rotation storage and updates").
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.linalg

from flex_deploy_sim.errors import ConvergenceError
from flex_deploy_sim.fem import beam
from flex_deploy_sim.fem.rotations import exp_so3


@dataclass(frozen=True)
class Cantilever:
    """A clamped-free chain of Beam3 elements.

    ``X`` (n_nodes, 3) [m] and ``R0`` (n_nodes, 3, 3) reference nodal poses (dcm_NS);
    ``conn`` (n_el, 3) node numbers of each element; ``ref`` the elements' BeamRef.
    """

    X: np.ndarray
    R0: np.ndarray
    conn: np.ndarray
    ref: beam.BeamRef

    @property
    def n_nodes(self):
        """Number of nodes, ``2 n_el + 1``."""
        return self.X.shape[0]


class StaticResult(NamedTuple):
    """Converged static state.

    ``x`` (n_nodes, 3) [m], ``R`` (n_nodes, 3, 3) dcm_NS and the Newton iterations used by
    each load step (list of int).
    """

    x: np.ndarray
    R: np.ndarray
    iterations: list


def _default_rho_I(rho_A, length):
    """Negligible rotary inertia: radius of gyration 1e-3 of the length [kg m]."""
    r2 = (1e-3 * length) ** 2
    return rho_A * r2 * np.array([2.0, 1.0, 1.0])


def _chain(X_nodes, R_nodes, C_N, C_M, rho_A, rho_I):
    """Build a :class:`Cantilever` from nodal poses along a chain of 2 n_el + 1 nodes."""
    n_el = (X_nodes.shape[0] - 1) // 2
    conn = 2 * np.arange(n_el)[:, None] + np.arange(3)[None, :]
    ref = beam.make_reference(X_nodes[conn], R_nodes[conn], C_N, C_M, rho_A, rho_I)
    return Cantilever(X=X_nodes, R0=R_nodes, conn=conn, ref=ref)


def straight_cantilever(L, n_el, C_N, C_M, rho_A=1.0, rho_I=None,
                        direction=(1.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)):
    """Return a straight cantilever of length ``L`` [m] from the origin along ``direction``.

    Section axes: ``e1 = direction``, ``e3 = up`` (made orthogonal to e1), ``e2 = e3 x e1``.
    C_N = (EA, kGA_2, kGA_3) [N], C_M = (GJ, EI_2, EI_3) [N m^2], rho_A [kg/m],
    rho_I = (rho_J, rho_I2, rho_I3) [kg m]; by default a negligible rotary inertia
    (radius of gyration 1e-3 L).
    """
    e1 = np.asarray(direction, dtype=float)
    e1 = e1 / np.linalg.norm(e1)
    e3 = np.asarray(up, dtype=float)
    e3 = e3 - (e3 @ e1) * e1
    e3 = e3 / np.linalg.norm(e3)
    e2 = np.cross(e3, e1)
    R = np.column_stack([e1, e2, e3])
    s = np.linspace(0.0, L, 2 * n_el + 1)
    if rho_I is None:
        rho_I = _default_rho_I(rho_A, L)
    return _chain(s[:, None] * e1[None, :], np.broadcast_to(R, (s.size, 3, 3)).copy(),
                  C_N, C_M, rho_A, rho_I)


def arc_cantilever(radius, angle, n_el, C_N, C_M, rho_A=1.0, rho_I=None):
    """Return a circular-arc cantilever in the x-y plane (Bathe & Bolourchi 1979).

    The root is at the origin, tangent to +x, and the arc turns towards +y about the centre
    ``(0, radius, 0)``: the point at arc angle ``phi`` is
    ``radius (sin phi, 1 - cos phi, 0)`` (tip (70.71, 29.29, 0) for radius 100 [m] and
    angle pi/4 [rad]). Section axes: e1 the tangent, e3 = z, e2 = e3 x e1 (towards the
    centre). Sections as in :func:`straight_cantilever`.
    """
    phi = np.linspace(0.0, angle, 2 * n_el + 1)
    X = radius * np.stack([np.sin(phi), 1.0 - np.cos(phi), np.zeros_like(phi)], axis=-1)
    R = exp_so3(phi[:, None] * np.array([0.0, 0.0, 1.0]))
    if rho_I is None:
        rho_I = _default_rho_I(rho_A, radius * angle)
    return _chain(X, R, C_N, C_M, rho_A, rho_I)


def _assemble_tangent(cantilever, x, R):
    """Return the assembled tangent (6 n_nodes, 6 n_nodes) and residual (6 n_nodes,)."""
    conn = cantilever.conn
    xe, Re = x[conn], R[conn]
    Ke = beam.tangent(cantilever.ref, xe, Re)
    re = beam.stacked_residual(cantilever.ref, xe, Re)
    dofs = (6 * conn[:, :, None] + np.arange(6)[None, None, :]).reshape(-1, 18)
    n = 6 * cantilever.n_nodes
    K = np.zeros((n, n))
    np.add.at(K, (dofs[:, :, None], dofs[:, None, :]), Ke)
    r = np.zeros(n)
    np.add.at(r, dofs, re)
    return K, r


def _residual(cantilever, x, R):
    """Return the assembled internal force vector (6 n_nodes,)."""
    conn = cantilever.conn
    re = beam.stacked_residual(cantilever.ref, x[conn], R[conn])
    dofs = (6 * conn[:, :, None] + np.arange(6)[None, None, :]).reshape(-1, 18)
    r = np.zeros(6 * cantilever.n_nodes)
    np.add.at(r, dofs, re)
    return r


def _roundoff_floor(ref):
    """Return the residual norm below which round-off dominates [N, N m].

    The internal forces carry rounding errors of ``eps EA`` (forces) and
    ``eps (EA h + EI / h)`` (moments) for element length ``h``, whatever the load; the
    floor is 1e3 times that.
    """
    h_max = np.max(ref.length)
    h_min = np.min(ref.length)
    scale = max(np.max(ref.C_N) * max(1.0, h_max), np.max(ref.C_M) / h_min)
    return 1e3 * np.finfo(float).eps * scale


def solve(cantilever, tip_force_N=(0.0, 0.0, 0.0), tip_moment_N=(0.0, 0.0, 0.0),
          n_load_steps=10, tol=1e-10, max_iter=30):
    """Return the :class:`StaticResult` under a dead tip force and moment.

    tip_force_N: (3,) [N] and tip_moment_N: (3,) [N m] in N components, applied in
    ``n_load_steps`` equal increments. Full Newton on the assembled (non-symmetric,
    finite-difference) tangent; a load step has converged when the residual norm (forces and
    moments together) is at most ``tol`` times the norm of the applied load, or below the
    round-off floor of the section stiffnesses (``_roundoff_floor``). Raises
    :class:`~flex_deploy_sim.errors.ConvergenceError` (report: load step, load factor,
    residual history) if a step does not converge in ``max_iter`` iterations.
    """
    load = np.zeros(6 * cantilever.n_nodes)
    load[-6:-3] = np.asarray(tip_force_N, dtype=float)
    load[-3:] = np.asarray(tip_moment_N, dtype=float)
    free = np.arange(6, 6 * cantilever.n_nodes)
    x = cantilever.X.copy()
    R = cantilever.R0.copy()
    iterations = []
    floor = _roundoff_floor(cantilever.ref)
    for step in range(1, n_load_steps + 1):
        lam = step / n_load_steps
        target = max(tol * np.linalg.norm(lam * load), floor)
        history = []
        for it in range(max_iter + 1):
            K, r_int = _assemble_tangent(cantilever, x, R)
            res = (r_int - lam * load)[free]
            norm = np.linalg.norm(res)
            history.append(norm)
            if not np.isfinite(norm):
                break
            if norm <= target:
                break
            du = np.zeros(6 * cantilever.n_nodes)
            du[free] = scipy.linalg.solve(K[np.ix_(free, free)], -res)
            du = du.reshape(-1, 6)
            x = x + du[:, :3]
            R = exp_so3(du[:, 3:]) @ R
        else:
            it = None
        if it is None or not np.isfinite(norm):
            raise ConvergenceError(
                f'static load step {step}/{n_load_steps} (load factor {lam:.4g}) did not '
                f'converge in {max_iter} Newton iterations; residual history {history}',
                report={'step': step, 'load_factor': lam, 'residuals': history})
        iterations.append(it)
    return StaticResult(x=x, R=R, iterations=iterations)


def assembled_mass(cantilever):
    """Return the assembled mass (6 n_nodes, 6 n_nodes) [kg, kg m^2] at the reference.

    Consistent translational mass ``kron(M_e, I_3)`` and the lumped rotary inertia rotated
    to N, ``R0_a diag(J_a) R0_a^T``, on the rotation DOFs.
    """
    ref = cantilever.ref
    conn = cantilever.conn
    n = 6 * cantilever.n_nodes
    M = np.zeros((n, n))
    Me = beam.mass_matrix(ref)
    Je = beam.lumped_rotary_inertia(ref)
    t = 6 * conn[:, :, None] + np.arange(3)[None, None, :]          # (n_el, 3, 3)
    block = np.einsum('eab,cd->eacbd', Me, np.eye(3))
    np.add.at(M, (t[:, :, :, None, None], t[:, None, None, :, :]), block)
    Rn = cantilever.R0[conn]                                          # (n_el, 3, 3, 3)
    J_N = np.einsum('eiab,eib,eicb->eiac', Rn, Je, Rn)
    r = t + 3
    np.add.at(M, (r[:, :, :, None], r[:, :, None, :]), J_N)
    return M


def clamped_frequencies(cantilever, n):
    """Return the ``n`` lowest natural frequencies [rad/s] of the clamped-free chain.

    Generalised eigenproblem of the symmetrised tangent at the reference and the assembled
    mass (:func:`assembled_mass`), with the clamped node's six DOFs removed
    (``scipy.linalg.eigh``). Returns shape (n,).
    """
    K, _ = _assemble_tangent(cantilever, cantilever.X, cantilever.R0)
    K = 0.5 * (K + K.T)
    M = assembled_mass(cantilever)
    free = np.arange(6, 6 * cantilever.n_nodes)
    w2 = scipy.linalg.eigh(K[np.ix_(free, free)], M[np.ix_(free, free)],
                           eigvals_only=True, subset_by_index=(0, n - 1))
    return np.sqrt(np.maximum(w2, 0.0))
