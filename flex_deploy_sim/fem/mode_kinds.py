"""Modes classified by kind: rigid, in-plane and out-of-plane bending, axial, torsion.

The modes are those of the linearised problem (seed Part I, eq. 3.3)
``(K_T - omega^2 M) phi = 0`` on the free dofs (``modes.linearise``). A mode's kind is read
from where its kinetic energy goes. The mode is mapped to every physical node
(``phi_phys = T phi``, the slave maps of ``dynamics.map_matrix``) and each node's translation
and rotation are split in that node's bar directions

- ``e1``: the bar axis at the node (its section axis ``R[:, 0]``, current configuration);
- ``e_n``: the deployment axis (``model.deploy_axis_B`` turned to N by the hub's rotation,
  the normal of the deployment plane), made orthogonal to ``e1``;
- ``e_t = e_n x e1``, in the deployment plane.

Kinds of motion: ``axial``: translation along e1; ``bending_in_plane``: translation along e_t
and rotation about e_n; ``bending_out_of_plane``: translation along e_n and rotation about
e_t; ``torsion``: rotation about e1. The hub node uses the first bar's root directions; its
rotation about e_n counts as in-plane and about e_t and e1 as out-of-plane. With
``phi_k`` the physical mode masked to kind k, the share of kind k is
``phi_k^T M_phys phi_k / phi^T M_phys phi`` (the translational mass is
``mass_nodes (x) I3``, so directions do not couple within one frame; the shares are
normalised to sum to 1). The *rigid share* is the part of the mode's kinetic energy in the
rigid-body motions the constraints admit (``rigid_modes``): ``|G^T M phi|^2`` for the
M-orthonormal rigid basis ``G``.

A mode is ``rigid`` when its rigid share exceeds 1/2 (``RIGID_SHARE``); otherwise its kind
is the motion kind of the largest share. The eigenvalue threshold of ``fem.modes``
(``RIGID_TOL * trace(K)/trace(M)``) does not decide the kind: the mean ratio is dominated by
the stiff shear and rotation dofs, so on a slender bar the first bending modes fall below
it (part1_hub_beam clamped, I = 5e-5 m^4, 16 elements: threshold 0.46 rad^2/s^2, first
bending lambda = 0.044 rad^2/s^2), and away from equilibrium a rigid rotation's eigenvalue
is not zero (see below). The eigenvectors of a zero eigenvalue at an equilibrium are
rigid-body motions, so their rigid share is 1 and they are rigid by this rule too.

``all_modes`` builds the rigid modes explicitly (a rotation about an axis ``a``: every node
``dtheta = a``, ``dx = a x (x - x_pivot)``; a translation ``dx = b``; only those the
constraints admit), in the order: rotation about the deployment axis (in-plane), in-plane
translations (along e_t, e1), then the out-of-plane motions (translation along e_n,
rotations about e_t and e1). The pivot is the hub centre when the hub's translation is
fixed, else the mass centre. The elastic modes are the eigenmodes of ``K_T`` on the
M-orthogonal complement of the rigid modes. At an equilibrium configuration (t = 0 of the
bundled cases) that is the plain eigenproblem: the rigid motions are null vectors of
``K_T``. Away from equilibrium the internal forces make the tangent's Rayleigh quotient of
a rigid rotation non-zero (``-f . (a x (a x r))``; on part1_hub_beam at t = 1 s the plain
eigenproblem's three lowest eigenvalues are -1.64, -0.12 and 1.01 rad^2/s^2), so an
unconstrained eigensolution mixes the rigid rotations into the bending modes; the
complement keeps the rigid modes exact (reported at frequency 0).

Degenerate clusters (relative eigenvalue gap below ``CLUSTER_TOL`` plus a round-off floor):
eigensolvers return arbitrary mixtures (Part I: in-plane and out-of-plane bending have equal
frequencies since Iy = Iz and the hub inertia is isotropic). Within each cluster the
eigenvectors are turned (an orthogonal transformation, so they stay M-orthonormal) to the
eigenvectors of the kinetic-energy operator ``sum_k w_k S_k``,
``S_k = V^T T^T P_k^T M_phys P_k T V``, with distinct weights ``w_k``: when the cluster is
spanned by vectors of one kind each, these are the pure ones. The vectors of one kind are
then turned among themselves to diagonalise ``K_T`` (``separate``).

Symbols: ``n_free`` free dofs (per master node dx [m], spatial rotation [rad]), ``P``
physical nodes, ``M`` (n_free, n_free) [kg, kg m, kg m^2], modes mass-normalised
(``phi^T M phi = 1``, [kg^-0.5]).
"""

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem import modes
from flex_deploy_sim.fem.modes import RIGID_TOL
from flex_deploy_sim.scenario.loader import MODE_KINDS

MOTION_KINDS = tuple(k for k in MODE_KINDS if k != 'rigid')
"""The kinds of motion a mode's kinetic energy is split into (``MODE_KINDS`` but rigid)."""

CLUSTER_TOL = 1e-6
"""Eigenvalues within this relative distance (plus the round-off floor
``RIGID_TOL * trace(K)/trace(M)``) form a degenerate cluster."""

RIGID_SHARE = 0.5
"""A mode with more than this share of its kinetic energy in rigid-body motions is rigid."""

# Motion kind (index into MOTION_KINDS) of each local component of a node:
# [dx along e1, e_t, e_n, rotation about e1, e_t, e_n].
_IP, _OOP, _AX, _TOR = (MOTION_KINDS.index(k) for k in (
    'bending_in_plane', 'bending_out_of_plane', 'axial', 'torsion'))
_BAR_COMPONENTS = np.array([_AX, _IP, _OOP, _TOR, _OOP, _IP])
_HUB_COMPONENTS = np.array([_AX, _IP, _OOP, _OOP, _OOP, _IP])
_KIND_WEIGHTS = np.array([1.0, 2.0, 3.0, 4.0])


@dataclass(frozen=True)
class ModeKind:
    """The kind of one mode.

    Attributes:
        kind: one of ``MODE_KINDS``.
        shares: kinetic-energy share of each kind of motion (``MOTION_KINDS`` -> float in
            [0, 1], summing to 1).
        rigid_share: share of the kinetic energy in the admitted rigid-body motions, [0, 1].
    """

    kind: str
    shares: dict
    rigid_share: float

    @property
    def share(self):
        """The share of the mode's own kind (the rigid share for a rigid mode)."""
        return self.rigid_share if self.kind == 'rigid' else self.shares[self.kind]

    @property
    def motion(self):
        """The kind of motion with the largest share (in-plane for the rigid spin)."""
        return max(MOTION_KINDS, key=lambda k: self.shares[k])


def linearise(model, state):
    """Return ``(K_T, M)`` on the free dofs (``modes.linearise``), dense (n_free, n_free).

    The rigid-bar model has no stiffness: ``K_T = 0`` and ``M`` the mapped mass.
    """
    if not model.rigid:
        return modes.linearise(model, state)
    arm = state.x - state.x[model.master]
    T = dyn.map_matrix(model, arm)
    M_phys = dyn.physical_tangent(model, state.x, state.R, 0.0, 1.0)
    M = T.T @ M_phys @ T
    M = M.toarray() if hasattr(M, 'toarray') else np.asarray(M)
    M = 0.5 * (M + M.T)
    return np.zeros_like(M), M


def node_frames(model, state):
    """Return every physical node's directions ``[e1, e_t, e_n]`` as columns, (P, 3, 3).

    Bar nodes: ``e1`` their section axis ``R[:, 0]``, ``e_n`` the deployment axis in N made
    orthogonal to ``e1``, ``e_t = e_n x e1``. The hub node takes the first bar's root frame.
    """
    R = state.R
    R_hub = R[0] if model.has_hub else np.eye(3)
    n_N = R_hub @ model.deploy_axis_B
    F = np.tile(np.eye(3), (model.n_nodes, 1, 1))
    for nodes in model.bar_nodes:
        e1 = R[nodes][:, :, 0]
        e1 = e1 / np.linalg.norm(e1, axis=1)[:, None]
        en = n_N[None, :] - (e1 @ n_N)[:, None] * e1
        norm = np.linalg.norm(en, axis=1)
        # A bar along the deployment axis: its section axis e3 stands in for the normal.
        weak = norm < 1e-6
        if np.any(weak):
            alt = R[nodes][weak][:, :, 2]
            en[weak] = alt - np.sum(alt * e1[weak], axis=1)[:, None] * e1[weak]
            norm[weak] = np.linalg.norm(en[weak], axis=1)
        en = en / norm[:, None]
        F[nodes, :, 0] = e1
        F[nodes, :, 1] = np.cross(en, e1)
        F[nodes, :, 2] = en
    if model.has_hub:
        F[0] = F[model.bar_nodes[0][0]]
    return F


def _components(model):
    """Return the motion kind of each node's local component, (P, 6) int."""
    comp = np.tile(_BAR_COMPONENTS, (model.n_nodes, 1))
    if model.has_hub:
        comp[0] = _HUB_COMPONENTS
    return comp


class _Physical:
    """The physical mass, slave map and node frames of one configuration."""

    def __init__(self, model, state):
        arm = state.x - state.x[model.master]
        self.T = dyn.map_matrix(model, arm)
        self.M = dyn.physical_tangent(model, state.x, state.R, 0.0, 1.0)
        self.F = node_frames(model, state)
        self.comp = _components(model)
        self.P = model.n_nodes

    def parts(self, V):
        """Return the physical modes of ``V`` (n_free, c) masked to each kind, (4, 6P, c)."""
        U = np.asarray(self.T @ V).reshape(self.P, 2, 3, -1)
        loc = np.einsum('pij,pkic->pkjc', self.F, U).reshape(self.P, 6, -1)
        out = np.empty((len(MOTION_KINDS), 6 * self.P, V.shape[1]))
        for k in range(len(MOTION_KINDS)):
            masked = np.where((self.comp == k)[:, :, None], loc, 0.0).reshape(self.P, 2, 3, -1)
            out[k] = np.einsum('pij,pkjc->pkic', self.F, masked).reshape(6 * self.P, -1)
        return out

    def energy_matrices(self, V):
        """Return ``S_k = (P_k T V)^T M_phys (P_k T V)`` for each kind, (4, c, c)."""
        B = self.parts(V)
        return np.array([b.T @ np.asarray(self.M @ b) for b in B])


def kind_shares(model, state, phi, rigid=None, M=None):
    """Return the kinetic-energy shares of modes ``phi`` (n_free, m).

    Args:
        rigid: the M-orthonormal rigid modes (n_free, r), default ``rigid_modes``.
        M: the reduced mass matrix (n_free, n_free), default from ``modes.linearise``.

    Returns:
        ``(shares, rigid_share)``: shares of each kind of motion (4, m), rows in
        ``MOTION_KINDS`` order, each column summing to 1; and the rigid shares (m,).
    """
    if M is None:
        M = linearise(model, state)[1]
    if rigid is None:
        rigid = rigid_modes(model, state, M)
    phi = np.atleast_2d(np.asarray(phi, dtype=float).T).T
    phys = _Physical(model, state)
    S = np.array([np.einsum('ic,ic->c', b, np.asarray(phys.M @ b)) for b in phys.parts(phi)])
    S = np.maximum(S, 0.0)
    total = S.sum(axis=0)
    shares = S / np.where(total > 0.0, total, 1.0)
    norm = np.sum(phi * (M @ phi), axis=0)
    proj = rigid.T @ (M @ phi)
    rigid_share = np.clip(np.sum(proj ** 2, axis=0) / np.where(norm > 0, norm, 1.0), 0.0, 1.0)
    return shares, rigid_share


def classify(model, state, lam, phi, M, rigid=None):
    """Return the ``ModeKind`` of each mode.

    Args:
        model, state: the model and the configuration of the modes.
        lam: eigenvalues omega^2 [rad^2/s^2], shape (m,) (not used for the kind, see the
            module docstring; kept for the caller's symmetry with ``eigh``).
        phi: mode shapes on the free dofs, (n_free, m).
        M: the reduced mass matrix (n_free, n_free).
        rigid: the M-orthonormal rigid modes (default ``rigid_modes``).

    Returns:
        list of ``ModeKind``, one per mode: rigid when the rigid share exceeds
        ``RIGID_SHARE``, else the kind of motion with the largest share.
    """
    shares, rigid_share = kind_shares(model, state, phi, rigid, M)
    out = []
    for i in range(shares.shape[1]):
        d = {k: float(shares[j, i]) for j, k in enumerate(MOTION_KINDS)}
        is_rigid = rigid_share[i] > RIGID_SHARE
        kind = 'rigid' if is_rigid else MOTION_KINDS[int(np.argmax(shares[:, i]))]
        out.append(ModeKind(kind, d, float(rigid_share[i])))
    return out


def rigid_modes(model, state, M=None):
    """Return the rigid-body modes the constraints admit, M-orthonormal, (n_free, r).

    Candidates, in order: rotation about the deployment axis e_n, translations along e_t
    and e1, translation along e_n, rotations about e_t and e1 (the hub's directions, see
    ``node_frames``); a rotation about ``a`` moves every node by ``dtheta = a``,
    ``dx = a x (x - x_pivot)`` (pivot: the hub centre when its translation is fixed, else the
    mass centre). A candidate is kept when the slave maps reproduce it from its free-dof
    part (so a fixed hub translation or a prescribed hub rotation excludes it) and it is
    independent of those before it; the kept ones are M-orthonormalised in this order
    (Gram-Schmidt, twice).
    """
    if M is None:
        M = linearise(model, state)[1]
    n = model.n_free
    if n == 0:
        return np.zeros((0, 0))
    F = node_frames(model, state)
    e1, et, en = F[0].T if model.has_hub else F[model.bar_nodes[0][0]].T
    x = state.x
    if model.has_hub and model.hub_translation_fixed:
        pivot = x[0]
    else:
        m_row = np.asarray(model.mass_nodes.sum(axis=1)).ravel()
        pivot = m_row @ x / m_row.sum()
    P = model.n_nodes
    cands = []
    for kind, a in (('rot', en), ('tr', et), ('tr', e1), ('tr', en), ('rot', et), ('rot', e1)):
        u = np.zeros((P, 6))
        if kind == 'rot':
            u[:, :3] = np.cross(a, x - pivot)
            u[:, 3:] = a
        else:
            u[:, :3] = a
        cands.append(u.ravel())
    arm = x - x[model.master]
    T = dyn.map_matrix(model, arm)
    kept = []
    for u in cands:
        q = u[model.free_dofs]
        scale = np.linalg.norm(u)
        if np.linalg.norm(np.asarray(T @ q) - u) > 1e-9 * scale:
            continue
        norm0 = np.sqrt(q @ M @ q)
        if norm0 == 0.0:
            continue
        for _ in range(2):
            for g in kept:
                q = q - g * (g @ M @ q)
        norm = np.sqrt(max(q @ M @ q, 0.0))
        if norm > 1e-6 * norm0:
            kept.append(q / norm)
    if not kept:
        return np.zeros((n, 0))
    return np.array(kept).T


def _clusters(lam, rigid, floor):
    """Return index lists of eigenvalue clusters (ascending ``lam``; rigid ones together).

    Neighbours closer than ``CLUSTER_TOL`` relative plus ``floor`` (absolute, the eigenvalues'
    round-off: the lowest eigenvalues of a stiff problem carry an error of order
    ``eps * lambda_max``, 2e-6 relative on spinup_kane's first bending pair) join a cluster.
    """
    groups = []
    for i, value in enumerate(lam):
        if groups:
            j = groups[-1][-1]
            both_rigid = rigid[i] and rigid[j]
            gap = abs(value - lam[j])
            close = gap <= CLUSTER_TOL * max(abs(value), abs(lam[j])) + floor
            if both_rigid or close:
                groups[-1].append(i)
                continue
        groups.append([i])
    return groups


def separate(model, state, V, phys=None, K=None):
    """Turn the M-orthonormal modes ``V`` (n_free, c) of one cluster to separate the kinds.

    Returns ``V Q`` (Q orthogonal, c x c): the eigenvectors of ``sum_k w_k S_k`` (see the
    module docstring), ordered by their dominant kind (``MOTION_KINDS`` order). With the
    stiffness ``K`` (n_free, n_free) the vectors of one dominant kind are then turned to
    diagonalise ``K`` among themselves (Rayleigh-Ritz, ascending), so that a cluster that
    joined distinct eigenvalues of one kind gives back its eigenvectors.
    """
    if V.shape[1] < 2:
        return V
    phys = phys or _Physical(model, state)
    S = phys.energy_matrices(V)
    C = np.tensordot(_KIND_WEIGHTS, S, axes=1)
    _, Q = np.linalg.eigh(0.5 * (C + C.T))
    W = V @ Q
    diag = np.einsum('bc,kbd,dc->kc', Q, S, Q)
    dominant = np.argmax(diag, axis=0)
    out = []
    for k in range(len(MOTION_KINDS)):
        Wk = W[:, dominant == k]
        if Wk.shape[1] > 1 and K is not None:
            Kk = Wk.T @ K @ Wk
            _, Y = np.linalg.eigh(0.5 * (Kk + Kk.T))
            Wk = Wk @ Y
        out.append(Wk)
    return np.concatenate(out, axis=1)


def _fix_signs(phi):
    """Make each column's largest-magnitude component positive (in place); return phi."""
    if phi.size:
        idx = np.argmax(np.abs(phi), axis=0)
        sign = np.sign(phi[idx, np.arange(phi.shape[1])])
        phi *= np.where(sign == 0, 1.0, sign)
    return phi


def all_modes(model, state, n):
    """Return the ``n`` lowest modes of ``state``, rigid ones first, with their kinds.

    Args:
        model: the ``Model``.
        state: the configuration (positions ``x`` (P, 3) [m], rotations ``R`` (P, 3, 3)).
        n: number of modes wanted (clipped to ``model.n_free``).

    Returns:
        ``(omega, phi, kinds)``: natural frequencies [rad/s] (n,), ascending, 0 for the rigid
        modes; mass-normalised shapes on the free dofs (n_free, n), each with its
        largest-magnitude component positive; list of ``ModeKind``. The rigid modes are
        built explicitly (``rigid_modes``), the elastic ones solve eq. 3.3 on their
        M-orthogonal complement, and degenerate clusters are separated by kind
        (``separate``).
    """
    n_free = model.n_free
    n = int(min(n, n_free))
    if n <= 0:
        return np.zeros(0), np.zeros((n_free, 0)), []
    K, M = linearise(model, state)
    lam_ref = np.trace(K) / max(np.trace(M), 1e-300)
    G = rigid_modes(model, state, M)
    r = G.shape[1]
    lam_list = [np.zeros(r)]
    phi_list = [G]
    n_el = n_free - r
    if n_el > 0 and n > r:
        Z = sla.null_space((M @ G).T) if r else np.eye(n_free)
        Kz = Z.T @ K @ Z
        Mz = Z.T @ M @ Z
        n_want = min(n_el, n - r + 4)
        lam, Y = sla.eigh(0.5 * (Kz + Kz.T), 0.5 * (Mz + Mz.T),
                          subset_by_index=[0, n_want - 1])
        phi = Z @ Y
        phys = _Physical(model, state)
        rigid = lam < RIGID_TOL * lam_ref
        for group in _clusters(lam, rigid, RIGID_TOL * lam_ref):
            V = separate(model, state, phi[:, group], phys, K)
            lam_list.append(np.sum(V * (K @ V), axis=0))
            phi_list.append(V)
    lam = np.concatenate(lam_list)[:n]
    phi = np.concatenate(phi_list, axis=1)[:, :n]
    phi = phi / np.sqrt(np.sum(phi * (M @ phi), axis=0))
    _fix_signs(phi)
    kinds = classify(model, state, lam, phi, M, rigid=G)
    omega = np.sqrt(np.maximum(lam, 0.0))
    omega[[k.kind == 'rigid' for k in kinds]] = 0.0
    return omega, phi, kinds
