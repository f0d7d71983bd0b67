"""Linearisation and modes of the current configuration (seed Part I, eq. 3.3).

``(K_T - omega^2 M) phi = 0`` on the free master degrees of freedom (the same unknowns as
the Newton iteration: the prescribed hinge angles and any fixed hub motion are not among
them), at the current configuration and zero velocity. ``K_T`` is the tangent of the internal
forces (and of the gravity gradient in orbit), symmetrised; ``M`` the translational
consistent mass plus the nodes' rotary inertia, both mapped through the clamp and hinge maps.
The rigid modes are those the constraints admit, built exactly (``mode_kinds.rigid_modes``);
the elastic modes solve the eigenproblem on their M-orthogonal complement. ``RIGID_TOL``
(``1e-8`` times the mean stiffness-to-mass ratio ``trace(K) / trace(M)``) is the level below
which ``mode_kinds`` calls an eigenvalue zero.

Modal amplitudes (FORMULATION.md, "Modes and modal derivatives"): the deformation ``dq`` of a
state relative to the rigid configuration with the same hub pose and hinge angles (node
offsets in N, rotations by the logarithm of ``R R_rigid^T``) projected on the
mass-normalised elastic modes, ``eta = Phi_e^T M dq`` [kg^0.5 m].
"""

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem.model import rigid_pose
from flex_deploy_sim.fem.rotations import log_so3
from flex_deploy_sim.scenario.loader import format_bytes, MEMORY_LIMIT

RIGID_TOL = 1e-8

DENSE_MATRICES = 5
"""Dense (n_free, n_free) float arrays a modal analysis holds at its peak (``linearise``: the
reduced K and M and their symmetrised copies; the eigensolver's work): measured 3.9 to 4.0
times n_free^2 doubles above the run's own memory (2 bars of 50 to 200 elements)."""


@dataclass(frozen=True)
class ModalBasis:
    """Modes of one configuration.

    Attributes:
        t: time of the configuration [s].
        hinge_angles: hinge angles at that time [rad], shape (n_hinges,).
        frequencies: elastic natural frequencies, ascending [rad/s], shape (n_modes,).
        shapes: mass-normalised elastic mode shapes on the free dofs, (n_free, n_modes).
        n_rigid: number of rigid modes found (below the elastic ones).
        mass: the mass matrix used (n_free, n_free), dense.
    """

    t: float
    hinge_angles: np.ndarray
    frequencies: np.ndarray
    shapes: np.ndarray
    n_rigid: int
    mass: np.ndarray


def modes_memory(n_free):
    """Return the estimated peak memory [bytes] of a modal analysis of ``n_free`` unknowns."""
    return DENSE_MATRICES * 8 * int(n_free) ** 2


def check_modes_memory(model):
    """Raise ScenarioError if a modal analysis of ``model`` would exceed ``MEMORY_LIMIT``.

    The modal analysis (``linearise``, ``compute_modes``: the node's modal outputs, the MCAP
    of ``simulate --mcap``, the ``modes`` command, the reduced bases) works on dense matrices
    of the free dofs, so its memory grows with their square; the check runs before any is
    allocated. The message names the largest bar's ``elements`` and the count that fits.
    """
    need = modes_memory(model.n_free)
    if need <= MEMORY_LIMIT:
        return
    sc = model.scenario
    counts = [bar.n_elements for bar in sc.bars]
    k = int(np.argmax(counts))
    fits = int(np.sqrt(MEMORY_LIMIT / (DENSE_MATRICES * 8)))
    per_element = model.n_free / max(sum(counts), 1)
    raise ScenarioError(
        f'bars[{k}].elements is {counts[k]}: the modal analysis of this model ({model.n_free} '
        f'unknowns, dense matrices) would need about {format_bytes(need)}; the memory limit is '
        f'{format_bytes(MEMORY_LIMIT)} (about {fits} unknowns, {int(fits / per_element)} '
        f'elements in all)', sc.source or None, f'bars[{k}].elements')


def linearise(model, state):
    """Return the tangent stiffness and mass ``(K_T, M)`` on the free dofs, dense arrays.

    Rows and columns follow ``model.free_dofs`` (per master node: dx [m] then a spatial
    rotation [rad]); ``K_T`` is symmetrised. Raises ScenarioError (``check_modes_memory``)
    when the dense matrices would not fit in ``MEMORY_LIMIT``.
    """
    check_modes_memory(model)
    arm = state.x - state.x[model.master]
    T = dyn.map_matrix(model, arm)
    K = dyn.physical_tangent(model, state.x, state.R, 1.0, 0.0, t=state.t)
    M = dyn.physical_tangent(model, state.x, state.R, 0.0, 1.0)
    K_red = _dense(T.T @ K @ T)
    M_red = _dense(T.T @ M @ T)
    return 0.5 * (K_red + K_red.T), 0.5 * (M_red + M_red.T)


def _dense(A):
    """Return ``A`` as a dense array."""
    return A if isinstance(A, np.ndarray) else A.toarray()


def compute_modes(model, state, inputs, n_modes):
    """Return the ``ModalBasis`` with the ``n_modes`` lowest elastic modes of ``state``."""
    angles = inputs.hinge_motion(state.t)[0]
    n = model.n_free
    if model.rigid or n == 0:
        return ModalBasis(state.t, angles, np.zeros(0), np.zeros((n, 0)), 0, np.zeros((n, n)))
    K, M = linearise(model, state)
    lam_ref = np.trace(K) / max(np.trace(M), 1e-300)
    # The rigid modes the constraints admit, built exactly (``mode_kinds.rigid_modes``); the
    # elastic ones solve eq. 3.3 on their M-orthogonal complement. (A threshold on the
    # eigenvalue instead counted the first bending modes of a slender beam as rigid, and
    # missed rigid modes at a loaded state, whose tangent is not zero on a rigid rotation.)
    from flex_deploy_sim.fem.mode_kinds import rigid_modes
    G = rigid_modes(model, state, M)
    n_rigid = G.shape[1]
    n_el = n - n_rigid
    if n_el <= 0:
        return ModalBasis(state.t, angles, np.zeros(0), np.zeros((n, 0)), n_rigid, M)
    n_want = min(n_el, n_modes)
    if n <= 600 or n_want >= n_el - 1:
        Z = sla.null_space((M @ G).T) if n_rigid else np.eye(n)
        Kz, Mz = Z.T @ K @ Z, Z.T @ M @ Z
        lam_e, Y = sla.eigh(0.5 * (Kz + Kz.T), 0.5 * (Mz + Mz.T),
                            subset_by_index=[0, n_want - 1])
        phi_e = Z @ Y
    else:
        lam, phi = spla.eigsh(K, k=n_want + n_rigid, M=M, sigma=-1e-6 * lam_ref, which='LM')
        order = np.argsort(lam)[n_rigid:]
        lam_e, phi_e = lam[order], phi[:, order]
    # eigh normalises to phi^T M phi = I already; enforce it against round-off and fix signs.
    norms = np.sqrt(np.einsum('im,ij,jm->m', phi_e, M, phi_e))
    phi_e = phi_e / norms
    sign = np.sign(phi_e[np.argmax(np.abs(phi_e), axis=0), np.arange(phi_e.shape[1])])
    phi_e = phi_e * np.where(sign == 0, 1.0, sign)
    return ModalBasis(state.t, angles, np.sqrt(np.maximum(lam_e, 0.0)), phi_e, n_rigid, M)


def deformation(model, state, inputs, rigid=None):
    """Return the deformation of ``state`` from its rigid configuration on the free dofs.

    Shape (n_free,) [m, rad]; zero for the rigid model and without a hub. ``rigid``: the
    rigid configuration ``rigid_pose(model, angles)`` at the state's hinge angles, when the
    caller has it (default: computed).
    """
    n = model.n_free
    if model.rigid or not model.has_hub:
        return np.zeros(n)
    if rigid is None:
        rigid = rigid_pose(model, inputs.hinge_motion(state.t)[0])
    d, Q = rigid
    R_hub = state.R[0]
    x_rigid = state.x[0] + d @ R_hub.T
    R_rigid = R_hub @ Q
    dq = np.zeros((model.n_nodes, 6))
    dq[:, :3] = state.x - x_rigid
    dq[:, 3:] = log_so3(state.R @ np.swapaxes(R_rigid, 1, 2))
    dq[0] = 0.0
    return dq.ravel()[model.free_dofs]


def modal_amplitudes(basis, model, state, inputs, rigid=None):
    """Return the elastic modal amplitudes ``eta = Phi_e^T M dq`` of ``state``, (n_modes,).

    ``rigid``: as :func:`deformation`'s.
    """
    dq = deformation(model, state, inputs, rigid)
    return basis.shapes.T @ (basis.mass @ dq)
