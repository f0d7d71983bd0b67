"""Floating-frame (corotated) reduced model: exact hub rotation, bar modes clamped to the hub.

Why. The seed report's reduced bases (Part I, eqs. 2.5 to 2.12) are modes of the whole
unrestrained structure at one configuration: a large rigid rotation has to be represented by
vectors of that configuration, which they cannot do for long. Here the hub's rotation is kept
exact and nonlinear and only the deformation is reduced, in the hub's moving frame B: the
floating frame of reference (Shabana, *Dynamics of Multibody Systems*, 3rd ed. 2005, ch. 5;
Wu & Tiso 2016, Multibody Syst. Dyn. 36, floating-frame reduction with modal derivatives).

Generalized coordinates. The hub attitude ``R = dcm_NB`` (a rotation matrix, updated on
SO(3)), its angular velocity ``w = omega_BN_B`` and the modal coordinates ``q`` (m,)
[kg^0.5 m] of the mass-normalised modes of the bar clamped to the hub (``clamped_modes``).
With ``hub.translation: free`` three more coordinates ``rho`` [m], the hub centre's offset
from its initial position ``x_o`` in B (``x_hub = x_o + R rho``), join ``q`` as linear
columns (the identity at every node, no stiffness); B's origin stays at ``x_o``. The bar's
deformation lies on a polynomial manifold in B: with the basis ``b(q) = [1, q_k, q_k q_l]``
(k <= l) and ``bs(q) = [b(q), q_i q_j q_k]``, node ``i`` (the hub is node 0, at ``X_0 = 0``
with its own mass and inertia) has::

    u_i = U_i b(q)   = X_i + Phi_i q (+ rho) + 1/2 Theta_i q q    (offset from x_o)
    psi_i = V_i bs(q) = Psi_i q + 1/2 Theta^r_i q q + Xi_i q q q  (section rotation vector)
    x_i = x_o + R u_i,   v_i = R (w x u_i + u_i'),   R_i = R exp(psi_i) Q0_i
    a_i = R (wd x u_i + u_i'' + w x (w x u_i) + 2 w x u_i')

``Phi, Psi``: the modes' rows; ``Theta``: static modal derivatives (``static_derivatives``,
Idelsohn & Cardona 1985, the seed's eqs. 3.7 to 3.9 without the mass terms): the
foreshortening of a bent bar; ``Xi``: the third-order static derivatives of the section
rotations (``cubic_derivatives``), which keep a bent slender bar free of spurious shear
(without them the quadratic manifold locks, FORMULATION.md). ``nonlinearity='linear'`` keeps
``U = [X, Phi]``, ``V = [0, Psi]``.

Kinetic energy, with the constant consistent mass ``m_ij I3`` (node x node) of the bar, the
hub's inertia ``J_hub`` and the sections' rotary inertia ``J_i`` turned to B (their further
rotation by ``psi_i`` is dropped in the inertia and the cubic part of ``psi`` in their
kinetic energy: relative errors O(|psi|) on a term that is 1e-4 of the total inertia on
part1_hub_beam; measured: 8e-8 of the angular momentum)::

    T = 1/2 w.I(q) w + w.(sum_ab b_a b_b' Cv_ab + sum_b b_b' Jv_b) + 1/2 b'.Mb b'
    I(q) = J0 + tr(Sig) I3 - Sig,   Sig = sum_ab b_a b_b Mtt_ab

with the invariants, precomputed once so that the cost of a step does not grow with the mesh:
``Mtt_ab = sum_ij m_ij U_ia U_jb^T`` (3, 3), ``Cv_ab = vee(Mtt_ab^T - Mtt_ab)``
(``= sum_ij m_ij U_ia x U_jb``), ``Jv_b = sum_i J_i V_ib``, ``Mb = tr(Mtt) + V^T J V`` and
``J0 = J_hub + sum_i J_i``. The linear model's ``Mb`` block is ``Phi^T M Phi + Psi^T J Psi =
I``. Elastic energy ``V(q) = 1/2 bs.Kb bs`` with ``Kb = S^T C S``: the element strains
``(Gamma, K) = S bs(q)`` at the stiffness Gauss points are the Taylor polynomial, to third
order, of the FE strains along the manifold (``strain_matrix``, central differences), so
``Kb``'s linear block is ``Lam = diag(omega_k^2)`` and the curvature's cubic term gives the
bending hardening while the truncation drops the quartic membrane term that would lock.
Equations (Euler-Poincare for the hub, Lagrange for q)::

    d/dt (R h) = R M_B,              h = dT/dw     (angular momentum about the hub centre)
    d/dt p - dT/dq + dV/dq = Q,      p = dT/dqd

``M_B``, ``Q``: the loads' moment about ``x_o`` and generalized forces (virtual work through
``u_i`` and ``psi_i``; a force on a fixed hub does no work). ``h`` is the angular momentum
about the fixed point ``x_o``; the momenta of ``rho`` are the linear momentum in B, and
their equation is replaced by its inertial balance ``d/dt (R p_rho) = R F_B``. The centrifugal
stiffening comes out of ``T`` through the foreshortening. ``nonlinearity='centrifugal'``
instead adds to the linear model the geometric stiffness of the centrifugal load field
(``geometric_stiffness``, Wallrapp & Schwertassek 1991).

Time integration: the implicit midpoint rule with the angular momentum balance written in the
inertial frame (energy-momentum friendly; Simo & Wong 1991 for the rigid part)::

    R1 = R0 exp(dt w_m),  q1 = q0 + dt qd_m,  (w, qd)_m = averages of the step's ends
    R1 h1 - R0 h0 = dt R_m M_B(q_m, R_m),     R_m = R0 exp(dt w_m / 2)
    p1 - p0 = dt (dT/dq - dV/dq + Q)(q_m, w_m, qd_m)
    R1 p_rho1 - R0 p_rho0 = dt R_m F_B        (free hub)

The loads act on the midpoint configuration with their time functions averaged over the
step's ends (the trapezoidal rule's sampling, as in the full model: a sine's midpoint value
would be larger by 1 / cos(w0 dt / 2), 1e-3 on part1_hub_beam). Without loads ``R h`` (and
``R p_rho``) are conserved to the Newton tolerance (``RTOL``, relative 1e-13 per step;
measured drift 7e-13 over 270 steps); the energy is not an exact invariant of the midpoint
rule (measured: bounded, 5e-8 relative). The unknowns ``[w1, qd1]`` (3 + m, + 3 with a free
hub) are found by Newton with a finite-difference Jacobian of the small residual, its
inverse kept across steps until an iteration reduces the residual by less than
``1 / REFRESH``. The whole step runs in one compiled function
(``_floating_kernels.step``). The scenario's ``solver.scheme`` is not used (always the
midpoint rule; on part1_hub_beam at M0/10 the full model's trapezoidal and midpoint results
differ by 0.05 % of the peak tip deflection, RMS); ``solver.dt``, ``max_iterations`` and
``max_step_cuts`` are.

Output. Every step builds the full node arrays ``x, R, v, W, a, A`` (the end accelerations
extrapolated from the mean rates of this step and the last, second order), ``hub_angle``
(the sum of ``dt w_m . deploy_axis_B``), zero reactions and the strains ``S bs(q)``, whose
strain energy is the model's ``V``: the FE strains of the output positions would carry the
manifold's higher-order stretching.

Limits. The manifold is a Taylor expansion about the undeformed bar: on part1_hub_beam it
follows the full model to 0.7 % (RMS of the peak) at M0/10 (tip 6 m on 36 m) but not at the
report's M0 (tip 19 m; see notes/floating.md). Scope: a hub with free rotation (translation
fixed or free) and one bar clamped to it; anything else raises ``ScenarioError``
(``check_scenario``).
"""

from dataclasses import dataclass
import itertools

import numpy as np
import scipy.linalg as sla

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.fem import beam
from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem.modes import linearise
from flex_deploy_sim.fem.rotations import exp_so3, log_so3
from flex_deploy_sim.reduced import _floating_kernels as kern
from flex_deploy_sim.reduced.stepping import step_with_cuts
from flex_deploy_sim.scenario.loader import MODE_KIND_ALIASES, MODE_KINDS, reduced_refusal
from flex_deploy_sim.solver import integrators
from flex_deploy_sim.solver.integrators import State

RTOL = 1e-13
"""Newton tolerance: weighted residual / momentum norm of the step (see ``newton``)."""

REFRESH = 0.03
"""Newton recomputes its kept Jacobian when an iteration reduces the residual by less than
this factor (a fresh one costs 4 + m residuals; measured on part1_hub_beam)."""

DEGENERATE_RTOL = 1e-6
"""Eigenvalues closer than this (relative) form one cluster, split by in/out of plane."""

STRAIN_FD_STEP = 1e-5
"""Step of the first differences (strains): largest node offset / length, or rotation [rad]."""

DERIVATIVE_STEP = 1e-3
"""Step of the second differences (strains, tangent), measured as ``STRAIN_FD_STEP``."""

CUBIC_STEP = 1e-2
"""Step of the third differences (strains, internal forces), measured as ``STRAIN_FD_STEP``."""

REASONS = ('residual below tolerance', 'residual at the round-off floor', '',
           'non-finite residual', '', 'no convergence in {} iterations')

_FRAME_CODES = {'N': 0, 'B': 1, 'S': 2}

NONLINEARITIES = ('cubic', 'quadratic', 'centrifugal', 'linear')
"""The elastic models of ``FloatingStepper`` (its ``nonlinearity`` argument)."""


class FloatingCoordinates:
    """The reduced state of one instant (all in B), kept as one vector.

    ``vec = [omega_B, omega_dot_B, mid_omega_dot, turn, q, q_dot, q_ddot, mid_q_ddot]``
    (12 + 4 m,), read through the attributes (views):

    Attributes:
        q, q_dot, q_ddot: coordinates (m,) (modal [kg^0.5 m]; with a free hub the last
            three are the hub offset ``rho`` [m]), rates and accelerations.
        omega_B, omega_dot_B: hub angular velocity (3,) [rad/s] and its rate [rad/s^2].
        mid_omega_dot, mid_q_ddot: the last step's mean rates of change of ``omega_B`` and
            ``q_dot`` (the accelerations at its midpoint ``t_mid``), for the extrapolated
            end accelerations and the predictor of the next step; at an initial state the
            accelerations and ``t_mid = t``.
        turn: the hub's rotation vector over the last step in B (3,) [rad] (0 initially).
        t_mid: the time of those mean rates [s].
    """

    __slots__ = ('vec', 'm', 't_mid')

    def __init__(self, vec, m, t_mid):
        self.vec = vec
        self.m = m
        self.t_mid = t_mid

    @classmethod
    def of(cls, q, q_dot, q_ddot, omega_B, omega_dot_B, mid_omega_dot, mid_q_ddot, t_mid):
        """Return the coordinates of these parts (the turn zero)."""
        vec = np.concatenate([omega_B, omega_dot_B, mid_omega_dot, np.zeros(3), q, q_dot,
                              q_ddot, mid_q_ddot]).astype(float)
        return cls(vec, int(np.size(q)), float(t_mid))

    omega_B = property(lambda self: self.vec[0:3], doc='hub angular velocity in B (3,)')
    omega_dot_B = property(lambda self: self.vec[3:6], doc='its rate (3,)')
    mid_omega_dot = property(lambda self: self.vec[6:9], doc='last mean rate (3,)')
    turn = property(lambda self: self.vec[9:12], doc='last step rotation vector (3,)')
    q = property(lambda self: self.vec[12:12 + self.m], doc='coordinates (m,)')
    q_dot = property(lambda self: self.vec[12 + self.m:12 + 2 * self.m], doc='rates (m,)')
    q_ddot = property(lambda self: self.vec[12 + 2 * self.m:12 + 3 * self.m],
                      doc='accelerations (m,)')
    mid_q_ddot = property(lambda self: self.vec[12 + 3 * self.m:], doc='last mean rate (m,)')


@dataclass(frozen=True)
class FloatingState(State):
    """An ``integrators.State`` that also carries its ``FloatingCoordinates`` (``reduced``).

    The node arrays are those the reduced coordinates give (``FloatingStepper``), so
    ``fem.observables.observe`` and the writers work unchanged.
    """

    reduced: object = None


@dataclass(frozen=True)
class ClampedModes:
    """Modes of the bar clamped to the hub, from the FE model at its initial state.

    Attributes:
        frequencies: natural frequencies, ascending [rad/s], shape (m,).
        kinds: kind of each mode (``bending_in_plane``, ``bending_out_of_plane``, ``axial``,
            ``torsion``), by the largest share of modal kinetic energy.
        Phi, Psi: translational and rotational rows in B per bar node, (nb, 3, m)
            [kg^-0.5]; mass-normalised (``Phi^T M Phi + Psi^T J Psi = I``), the largest
            component of each mode positive.
        n_dofs: number of dofs of the clamped bar.
        shapes: the modes on the clamped bar's free dofs (n_dofs, m) (N frame, as
            ``modes.linearise`` orders them); K_clamped: that tangent (n_dofs, n_dofs).
    """

    frequencies: np.ndarray
    kinds: tuple
    Phi: np.ndarray
    Psi: np.ndarray
    n_dofs: int
    shapes: np.ndarray = None
    K_clamped: np.ndarray = None


def check_scenario(scenario, n_modes=None):
    """Raise ``ScenarioError`` unless the floating model can run ``scenario``.

    It needs a hub with a free rotation (its translation fixed or free), no orbit, and one
    bar clamped to the hub (no hinges: ``scenario.loader.reduced_refusal``, which loading a
    ``reduced:`` block checks too); ``n_modes`` (when given) must be >= 0.
    """
    src = scenario.source
    head = 'reduced.method: floating'
    refusal = reduced_refusal(scenario, 'floating')
    if refusal is not None:
        raise ScenarioError(refusal[0], src, refusal[1])
    if n_modes is not None and n_modes < 0:
        raise ScenarioError(f'{head}: reduced.n_modes must be >= 0, got {n_modes}', src,
                            'reduced.n_modes')


def _kinds(kinds):
    """Return ``kinds`` (None or names of mode kinds, ``bending`` allowed) as mode kinds.

    Raises ValueError naming an unknown kind.
    """
    if kinds is None:
        return None
    allowed = tuple(k for k in MODE_KINDS if k != 'rigid')
    out = tuple(MODE_KIND_ALIASES.get(k, k) for k in kinds)
    bad = [k for k in out if k not in allowed]
    if bad:
        raise ValueError(f'mode kinds must be among {", ".join(allowed)} (or bending), got '
                         f'{", ".join(map(str, bad))}')
    return out


def _bar_frame(model):
    """Return the unit vectors ``(e1, e_t, e_n)`` in B of the (straight) bar."""
    e1 = model.bar_dcm_first[:, 0]
    en = model.deploy_axis_B - (model.deploy_axis_B @ e1) * e1
    en = en / np.linalg.norm(en)
    return e1, np.cross(en, e1), en


def _kind_shares(model, Phi, Psi, M_b, J_B):
    """Kinetic-energy shares (4, m) of: axial, in-plane bending, out-of-plane, torsion."""
    e1, et, en = _bar_frame(model)

    def tr(e):
        c = np.einsum('iak,a->ik', Phi, e)
        return np.einsum('ik,ij,jk->k', c, M_b, c)

    def rot(e):
        c = np.einsum('iak,a->ik', Psi, e)
        return np.einsum('ik,i->k', c ** 2, np.einsum('a,iab,b->i', e, J_B, e))

    S = np.array([tr(e1), tr(et) + rot(en), tr(en) + rot(et), rot(e1)])
    return S / np.maximum(S.sum(0), 1e-300)


_KINDS = ('axial', 'bending_in_plane', 'bending_out_of_plane', 'torsion')


def clamped_modes(model, n_modes, kinds=None):
    """Return the ``ClampedModes``: the ``n_modes`` lowest modes of the bar clamped to the hub.

    The FE model is linearised at its initial (undeformed) configuration
    (``modes.linearise``) and the hub node's dofs (the first ones of ``free_dofs``) are
    dropped, which clamps the bar's root (a slave of the hub). Degenerate pairs (the bending
    modes of a round section) are split into in-plane and out-of-plane modes (in-plane
    first). ``kinds``: None for the lowest modes of every kind, else a tuple of kinds to keep.

    Raises:
        ScenarioError: ``reduced.n_modes`` larger than the clamped bar's dofs.
    """
    nb = model.bar_nodes[0].size
    if model.rigid or n_modes == 0:
        z = np.zeros((nb, 3, 0))
        return ClampedModes(np.zeros(0), (), z, z.copy(), 0, np.zeros((0, 0)),
                            np.zeros((0, 0)))
    state = _Config(model.x0, model.R0, 0.0)
    K, M = linearise(model, state)
    keep = model.free_dofs >= 6
    K = K[np.ix_(keep, keep)]
    M = M[np.ix_(keep, keep)]
    n = int(keep.sum())
    if n_modes > n:
        raise ScenarioError(f'reduced.n_modes must be at most {n} (the dofs of the clamped '
                            f'bar), got {n_modes}', model.scenario.source, 'reduced.n_modes')
    lam, phi = sla.eigh(K, M)
    M_b = _bar_mass(model)
    J_B = _bar_rotary_inertia_B(model)
    # Split degenerate clusters into in-plane and out-of-plane motion (in-plane first).
    i = 0
    while i < n:
        j = i + 1
        while j < n and lam[j] - lam[i] <= DEGENERATE_RTOL * max(abs(lam[i]), 1e-300):
            j += 1
        if j - i > 1:
            Phi_c, Psi_c = _node_rows(model, keep, phi[:, i:j])
            e1, et, en = _bar_frame(model)
            c_t = np.einsum('iak,a->ik', Phi_c, en)
            c_r = np.einsum('iak,a->ik', Psi_c, et)
            jt = np.einsum('a,iab,b->i', et, J_B, et)
            Q = c_t.T @ M_b @ c_t + c_r.T @ (jt[:, None] * c_r)
            _, V = np.linalg.eigh(0.5 * (Q + Q.T))
            phi[:, i:j] = phi[:, i:j] @ V
        i = j
    Phi, Psi = _node_rows(model, keep, phi)
    shares = _kind_shares(model, Phi, Psi, M_b, J_B)
    all_kinds = [_KINDS[int(np.argmax(shares[:, k]))] for k in range(n)]
    if kinds is None:
        idx = np.arange(n_modes)
    else:
        idx = np.array([k for k in range(n) if all_kinds[k] in kinds], dtype=int)[:n_modes]
        if idx.size < n_modes:
            raise ScenarioError(f'reduced.n_modes: only {idx.size} modes of kinds {kinds} '
                                f'exist, got {n_modes}', model.scenario.source,
                                'reduced.n_modes')
    phi = phi[:, idx]
    # Mass normalisation against round-off and the sign convention.
    phi = phi / np.sqrt(np.einsum('ik,ij,jk->k', phi, M, phi))
    sign = np.sign(phi[np.argmax(np.abs(phi), axis=0), np.arange(idx.size)])
    phi = phi * np.where(sign == 0.0, 1.0, sign)
    Phi, Psi = _node_rows(model, keep, phi)
    freq = np.sqrt(np.maximum(lam[idx], 0.0))
    return ClampedModes(freq, tuple(all_kinds[k] for k in idx), np.ascontiguousarray(Phi),
                        np.ascontiguousarray(Psi), n, phi, K)


def _node_rows(model, keep, phi):
    """Return the rows ``(Phi, Psi)`` (nb, 3, k) in B of clamped-dof vectors ``phi`` (n, k)."""
    P = model.n_nodes
    k = phi.shape[1]
    full = np.zeros((P * 6, k))
    full[model.free_dofs[keep]] = phi
    phys = full.reshape(P, 6, k)[model.bar_nodes[0]]
    R_hub = model.R0[0]
    return (np.einsum('ba,ibk->iak', R_hub, phys[:, :3]),
            np.einsum('ba,ibk->iak', R_hub, phys[:, 3:]))


def geometric_stiffness(model, modes):
    """Return the modal geometric stiffness of the inertial load field, (3, 3, m, m).

    Wallrapp & Schwertassek (1991, IJNME 32, "Representation of geometric stiffening in
    multibody system simulation"): the reference configuration moving with the hub has the
    acceleration field ``a_i = E X_i``, ``E = skew(w)^2 + skew(wd)``; its d'Alembert load
    ``-M E X`` stresses the clamped bar quasi-statically (``u = K^-1 f``, linear in E), and
    that stress stiffens the modes by ``sum_ab E_ab Kg_ab``. ``Kg_ab`` is the modal
    projection of the derivative of the tangent along the static response to the unit field
    ``a_i = e_a (e_b . X_i)``, by central differences of ``modes.linearise``. It adds the
    centrifugal stiffening (and the softening of an angular acceleration) that the linear
    floating model lacks; it is not derived from a potential, so energy is no longer an
    exact invariant of the model (angular momentum still is).
    """
    m = modes.frequencies.size
    out = np.zeros((3, 3, m, m))
    if m == 0:
        return out
    P = model.n_nodes
    bar = model.bar_nodes[0]
    keep = model.free_dofs >= 6
    R_hub = model.R0[0]
    X = (model.x0[bar] - model.x0[0]) @ R_hub
    M_b = _bar_mass(model)
    lu = sla.cho_factor(modes.K_clamped)
    for a in range(3):
        for b in range(3):
            acc = np.zeros((bar.size, 3))
            acc[:, a] = X[:, b]
            f = np.zeros((P, 6))
            f[bar, :3] = -(M_b @ acc) @ R_hub.T
            u = sla.cho_solve(lu, f.ravel()[model.free_dofs[keep]])
            full = np.zeros(P * 6)
            full[model.free_dofs[keep]] = u
            full = full.reshape(P, 6)
            eps = STRAIN_FD_STEP * model.L_char / max(np.abs(full[:, :3]).max(), 1e-300)
            eps = min(eps, STRAIN_FD_STEP / max(np.abs(full[:, 3:]).max(), 1e-300))
            Ks = []
            for s in (eps, -eps):
                x = model.x0.copy()
                R = model.R0.copy()
                x[bar] += s * full[bar, :3]
                R[bar] = exp_so3(s * full[bar, 3:]) @ model.R0[bar]
                K = linearise(model, _Config(x, R, 0.0))[0]
                Ks.append(K[np.ix_(keep, keep)])
            dK = (Ks[0] - Ks[1]) / (2.0 * eps)
            out[a, b] = modes.shapes.T @ dK @ modes.shapes
    return 0.5 * (out + np.swapaxes(out, 2, 3))


class _Config:
    """A configuration with the attributes ``modes.linearise`` reads (x, R, t)."""

    def __init__(self, x, R, t):
        self.x = x
        self.R = R
        self.t = t


def _bar_mass(model):
    """Consistent translational mass of the bar's nodes, dense (nb, nb) [kg]."""
    bar = model.bar_nodes[0]
    return model.mass_nodes[bar][:, bar].toarray()


def _bar_rotary_inertia_B(model):
    """Rotary inertia of the bar's nodes in B at the reference, (nb, 3, 3) [kg m^2]."""
    bar = model.bar_nodes[0]
    Q0 = np.einsum('ba,ibc->iac', model.R0[0], model.R0[bar])
    return Q0 @ model.J_nodes[bar] @ np.swapaxes(Q0, 1, 2)


def _vee_of_skew_part(A):
    """Return ``vee(A^T - A)`` over the last two axes (..., 3)."""
    S = np.swapaxes(A, -1, -2) - A
    return np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)


def _config_along(model, keep, vec):
    """Return ``(x, R)`` of the reference moved by the clamped-dof vector ``vec`` (n,)."""
    P = model.n_nodes
    full = np.zeros(P * 6)
    full[model.free_dofs[keep]] = vec
    full = full.reshape(P, 6)
    bar = model.bar_nodes[0]
    x = model.x0.copy()
    R = model.R0.copy()
    x[bar] += full[bar, :3]
    R[bar] = exp_so3(full[bar, 3:]) @ model.R0[bar]
    return x, R


def static_derivatives(model, modes):
    """Return the static modal derivatives of the clamped bar and their pairs.

    ``Theta_kl = -K^-1 (dK/dq_l) phi_k`` (Idelsohn & Cardona 1985; seed Part I section 3.2
    without the mass terms), symmetrised in k and l, for every pair k <= l; ``dK/dq_l`` by
    central differences of ``modes.linearise`` along mode l (largest node offset
    ``DERIVATIVE_STEP`` of the bar length, or section rotation ``DERIVATIVE_STEP`` rad, the
    larger). Returns ``(Theta, pk, pl)``: (n_dofs, n_pairs)
    on the clamped bar's dofs and the pair indices (n_pairs,).
    """
    m = modes.frequencies.size
    pk, pl = np.triu_indices(m)
    keep = model.free_dofs >= 6
    phi = modes.shapes
    dK = []
    for k in range(m):
        size = max(np.abs(modes.Phi[:, :, k]).max() / model.L_char,
                   np.abs(modes.Psi[:, :, k]).max(), 1e-300)
        h = DERIVATIVE_STEP / size
        Ks = []
        for s in (h, -h):
            x, R = _config_along(model, keep, s * phi[:, k])
            K = linearise(model, _Config(x, R, 0.0))[0]
            Ks.append(K[np.ix_(keep, keep)])
        dK.append((Ks[0] - Ks[1]) / (2.0 * h))
    lu = sla.cho_factor(modes.K_clamped)
    Theta = np.zeros((phi.shape[0], pk.size))
    for p, (k, l) in enumerate(zip(pk, pl)):
        Theta[:, p] = -0.5 * sla.cho_solve(lu, dK[l] @ phi[:, k] + dK[k] @ phi[:, l])
    return Theta, pk.astype(np.int64), pl.astype(np.int64)


def _basis_np(q, kb):
    """Return ``b(q) = [1, q, q_k q_l, q_i q_j q_k]`` (nb_,) (numpy; see the kernels)."""
    pk, pl, ui, uj, uk = kb
    return np.concatenate([[1.0], q, q[pk] * q[pl], q[ui] * q[uj] * q[uk]])


def _basis_jacobian(q, kb):
    """Return ``D(q) = db/dq`` (nb_, m) (numpy)."""
    pk, pl, ui, uj, uk = kb
    m = q.size
    D = np.zeros((1 + m + pk.size + ui.size, m))
    D[1:1 + m] = np.eye(m)
    rows = 1 + m + np.arange(pk.size)
    np.add.at(D, (rows, pk), q[pl])
    np.add.at(D, (rows, pl), q[pk])
    rows = 1 + m + pk.size + np.arange(ui.size)
    np.add.at(D, (rows, ui), q[uj] * q[uk])
    np.add.at(D, (rows, uj), q[ui] * q[uk])
    np.add.at(D, (rows, uk), q[ui] * q[uj])
    return D


def _triples(m):
    """All index triples i <= j <= k below m, as three int arrays."""
    t = [(i, j, k) for i in range(m) for j in range(i, m) for k in range(j, m)]
    return tuple(np.array([x[n] for x in t], dtype=np.int64) for n in range(3))


def _no_index():
    """Return an empty index array."""
    return np.zeros(0, dtype=np.int64)


def invariants(model, modes, order=3, Kg=None):
    """Return the invariants, geometry and strain matrix of the floating model.

    The nodes are all the model's (the hub first). The coordinates are ``q_ext = [q, rho]``:
    the m modal coordinates and, when the hub's translation is free, the hub centre's
    offset ``rho`` (3,) [m] from the origin of B in B (``x_hub = x_o + R rho``; three more
    linear columns, the identity at every node, without stiffness).

    ``inv = (J0, Mtt, Cv, Jv, Mb, Kb, Kg, I0inv, kb, ks, qw, tr)`` with ``Mtt_ab = sum_ij m_ij
    U_ia U_jb^T`` (nb_, nb_, 3, 3) over all nodes (the hub's mass included), ``Cv_ab =
    vee(Mtt_ab^T - Mtt_ab)``, ``Jv_b = sum_i J_i V_ib``, ``Mb = tr(Mtt) + V^T J V``, ``J0 =
    sum_i J_i`` (the hub's inertia and the sections'), the stiffness ``Kb = S^T C S`` of the
    strains ``S bs``, the index tuples of the bases (``kb``, ``ks`` = ``(pk, pl, ui, uj,
    uk)``: pairs and triples of ``b`` and ``bs``), the residual weights ``qw`` (1 for a
    mode, ``1 / total mass`` for ``rho``) and ``tr = [index of rho in q_ext]`` (-1: fixed
    hub); ``geo = (U, V, Q0)``: node rows of ``u = U b`` and
    ``psi = V bs`` in B, and the sections' reference rotations in B; ``S`` (n_el, n_gp, 6,
    n_s) the Taylor coefficients of the element strains ``(Gamma, K)`` in ``bs`` along the
    manifold (``strain_matrix``).

    ``order``: 1 the linear model ``u = X + Phi q``; 2 the quadratic manifold ``+ 1/2 Theta
    q q`` (static modal derivatives) with strains to third order; 3 the cubic manifold, also
    ``psi += Xi q q q`` (third-order static derivatives, ``cubic_derivatives``), strains to
    third order. ``Kg`` (3, 3, m, m): the centrifugal geometric stiffness or None.
    """
    P = model.n_nodes
    R_hub = model.R0[0]
    m = modes.frequencies.size
    free = not model.hub_translation_fixed
    m_ext = m + (3 if free else 0)
    keep = model.free_dofs >= 6
    X = (model.x0 - model.x0[0]) @ R_hub
    Q0 = np.einsum('ba,ibc->iac', R_hub, model.R0)
    M_all = model.mass_nodes.toarray()
    J_all = Q0 @ model.J_nodes @ np.swapaxes(Q0, 1, 2)

    def all_rows(rows):
        return np.concatenate([np.zeros((1,) + rows.shape[1:]), rows], axis=0)

    e = _no_index()
    kb = ks = (e, e, e, e, e)
    cols_t = [X[:, :, None], all_rows(modes.Phi)]
    cols_r = [np.zeros((P, 3, 1)), all_rows(modes.Psi)]
    if free:
        cols_t.append(np.broadcast_to(np.eye(3), (P, 3, 3)))
        cols_r.append(np.zeros((P, 3, 3)))
    if order >= 2 and m:
        Theta, pk, pl = static_derivatives(model, modes)
        c = np.where(pk == pl, 0.5, 1.0)
        Th_t, Th_r = _node_rows(model, keep, Theta * c)
        cols_t.append(all_rows(Th_t))
        cols_r.append(all_rows(Th_r))
        kb = (pk, pl, e, e, e)
        ks = (pk, pl) + _triples(m)
        cols_r.append(np.zeros((P, 3, ks[2].size)))
    U = np.ascontiguousarray(np.concatenate(cols_t, axis=2), dtype=float)
    V = np.ascontiguousarray(np.concatenate(cols_r, axis=2), dtype=float)
    Q0 = np.ascontiguousarray(Q0, dtype=float)
    nbb = U.shape[2]
    if order >= 3 and m:
        Xi = cubic_derivatives(model, modes, (U, V, Q0), kb, ks, m_ext)
        V[:, :, nbb:] = all_rows(_node_rows(model, keep, Xi)[1])
    geo = (U, V, Q0)
    Vk = V[:, :, :nbb]
    J0 = J_all.sum(0)
    Mtt = np.einsum('iak,ij,jbl->klab', U, M_all, U)
    Cv = _vee_of_skew_part(Mtt)
    Jv = np.einsum('iab,ibk->ka', J_all, Vk)
    Mb = np.trace(Mtt, axis1=2, axis2=3) + np.einsum('iak,iab,ibl->kl', Vk, J_all, Vk)
    Mb = 0.5 * (Mb + Mb.T)
    Sig0 = Mtt[0, 0]
    I0 = J0 + np.trace(Sig0) * np.eye(3) - Sig0
    if Kg is None:
        Kg = np.zeros((0, 3, m_ext, m_ext))
    elif free:
        Kg = np.pad(Kg, ((0, 0), (0, 0), (0, 3), (0, 3)))
    monomials = ([(k,) for k in range(m_ext)] + list(zip(ks[0], ks[1]))
                 + list(zip(ks[2], ks[3], ks[4])))
    S = strain_matrix(model, geo, kb, ks, monomials, m_ext)
    ns = V.shape[2]
    if S is None:
        Kb = np.zeros((ns, ns))
        S = np.zeros((0, 0, 6, ns))
    else:
        if free:
            S[..., 1 + m:1 + m_ext] = 0.0        # a rigid translation does not strain
        ref = model.ref
        wj = (ref.weights[None, :] * ref.jac)[:, :, None]
        Wt = np.concatenate([dyn._c(ref.C_N) * wj, dyn._c(ref.C_M) * wj], axis=2)
        Kb = np.einsum('egca,egc,egcb->ab', S, Wt, S)
        Kb = 0.5 * (Kb + Kb.T)
    qw = np.ones(m_ext)
    qw[m:] = 1.0 / model.total_mass
    c = np.ascontiguousarray
    inv = tuple(c(a, dtype=float) for a in (J0, Mtt, Cv, Jv, Mb, Kb, Kg, np.linalg.inv(I0)))
    inv = inv + (tuple(c(a, dtype=np.int64) for a in kb),
                 tuple(c(a, dtype=np.int64) for a in ks), c(qw, dtype=float),
                 np.array([m if free else -1], dtype=np.int64))
    return inv, geo, c(S, dtype=float)


def _taylor(fn, monomials, m, scale):
    """Taylor coefficients of ``fn(q)`` at 0 for each monomial (a tuple of mode indices).

    The mixed derivative over the multiplicities' factorials by tensor products of central
    differences, with the steps ``_FD_STEPS[order] * scale`` (scale: (m,) per mode, the
    coordinate that moves a node by the bar length or turns a section by 1 rad).
    Returns the list of coefficients (arrays like ``fn``'s value).
    """
    out = []
    for mono in monomials:
        order = {k: mono.count(k) for k in sorted(set(mono))}
        h = _FD_STEPS[len(mono)] * scale
        val = 0.0
        denom = 1.0
        for k, n in order.items():
            denom *= h[k] ** n * float(np.prod(np.arange(1, n + 1)))
        for combo in itertools.product(*(_STENCILS[n] for n in order.values())):
            q = np.zeros(m)
            w = 1.0
            for k, (off, wt) in zip(order, combo):
                q[k] = off * h[k]
                w *= wt
            val = val + w * fn(q)
        out.append(val / denom)
    return out


def _mode_scale(model, geo, m):
    """Per mode: the coordinate that moves a node by the bar length or turns it by 1 rad."""
    U, V = geo[0], geo[1]
    L = model.L_char
    return np.array([1.0 / max(np.abs(U[:, :, 1 + k]).max() / L, np.abs(V[:, :, 1 + k]).max(),
                               1e-300) for k in range(m)])


def cubic_derivatives(model, modes, geo, kb, ks, m_ext=None):
    """Return the third-order static derivatives ``Xi`` (n_dofs, n_triples) of the rotations.

    The cubic Taylor coefficients ``f3`` of the internal forces along the quadratic
    manifold ``geo`` (``_taylor``; ``m_ext`` coordinates, the modes' and the hub
    translation's) are balanced by cubic section rotations, ``Xi_r = -K_rr^-1 f3_r`` on the
    rotational dofs (translational rows zero): the next order of the static condensation
    of a quadratic manifold (Rutzmoser et al. 2017, "Generalization of quadratic manifolds
    for reduced order modeling of nonlinear structural dynamics", Comput. Struct. 192)
    restricted to the rotations. It turns the sections with the bent centre line so that a
    slender bar stays free of shear: without it the quadratic manifold locks (FORMULATION.md;
    on part1_hub_beam the energy of a 6 m tip deflection came out 47 % too high). Balancing
    the translations too (the dead-load static shape) made the dynamics worse (61 % error at
    M0/10): a dead-load static correction is not the shape of the motion.
    """
    m = modes.frequencies.size if m_ext is None else m_ext
    keep = model.free_dofs >= 6
    P = model.n_nodes
    x_hub = np.array(model.x0[0], dtype=float)
    R_hub = np.ascontiguousarray(model.R0[0], dtype=float)
    z3 = np.zeros(3)
    zm = np.zeros(m)

    def force(q):
        x, R = kern.node_arrays(x_hub, R_hub, z3, z3, q, zm, zm, geo, kb, ks)[:2]
        f, mom, _ = dyn.internal_forces(model, x, R)
        full = np.concatenate([f, mom], axis=1).reshape(P * 6)
        return full[model.free_dofs[keep]]

    f3 = _taylor(force, list(zip(*ks[2:])), m, _mode_scale(model, geo, m))
    rot = model.free_dofs[keep] % 6 >= 3
    lu = sla.cho_factor(modes.K_clamped[np.ix_(rot, rot)])
    Xi = np.zeros((rot.size, len(f3)))
    for t, f in enumerate(f3):
        Xi[rot, t] = -sla.cho_solve(lu, f[rot])
    return Xi


_STENCILS = {1: ((1, 0.5), (-1, -0.5)), 2: ((1, 1.0), (0, -2.0), (-1, 1.0)),
             3: ((2, 0.5), (1, -1.0), (-1, 1.0), (-2, -0.5))}
"""Central-difference stencils ``(offset / h, weight)`` of the first three derivatives."""

_FD_STEPS = {1: STRAIN_FD_STEP, 2: DERIVATIVE_STEP, 3: CUBIC_STEP}


def strain_matrix(model, geo, kb, ks, monomials, m):
    """Return the strain coefficients ``S`` (n_el, n_gp, 6, 1 + n_monomials).

    Column 0 (the constant) is zero; the others are the Taylor coefficients (``_taylor``)
    of the element strains ``(Gamma, K)`` along the manifold ``geo`` for ``monomials``.
    None for the rigid model.
    """
    n_el = model.elements.shape[0]
    if model.rigid or n_el == 0:
        return None
    n_gp = model.ref.weights.size
    S = np.zeros((n_el, n_gp, 6, 1 + len(monomials)))
    if m == 0:
        return S
    x_hub = np.array(model.x0[0], dtype=float)
    R_hub = np.ascontiguousarray(model.R0[0], dtype=float)
    z3 = np.zeros(3)
    zm = np.zeros(m)

    def eps(q):
        x, R = kern.node_arrays(x_hub, R_hub, z3, z3, q, zm, zm, geo, kb, ks)[:2]
        st = dyn.element_strains(model, x, R)
        return np.concatenate([st.Gamma, st.K], axis=2)

    for col, c in enumerate(_taylor(eps, monomials, m, _mode_scale(model, geo, m))):
        S[..., 1 + col] = c
    return S


class FloatingStepper:
    """Floating-frame reduced integrator with the contract of ``integrators.Stepper``.

    Args:
        model: the ``Model`` (``check_scenario`` must accept its scenario).
        reduced_settings: the scenario's ``ReducedSettings`` (``n_modes`` used) or None
            (4 modes).
        solver_settings: the ``SolverSettings`` (``max_iterations``, ``max_step_cuts``);
            default the scenario's.
        kinds: None (the lowest ``n_modes`` modes of every kind) or a tuple of mode kinds to
            draw them from (e.g. ``('bending_in_plane',)``).
        n_modes: overrides ``reduced_settings.n_modes`` when given.
        nonlinearity: ``'cubic'`` (default): the cubic manifold of the modes, their static
            modal derivatives and third-order static derivatives, strains to third order
            (``invariants``); ``'quadratic'``: without the third-order derivatives (it
            locks on slender bars, kept for comparison); ``'centrifugal'``: the linear
            model plus the centrifugal geometric stiffness (``geometric_stiffness``);
            ``'linear'``: the plain linear floating model.

    Attributes:
        modes: the ``ClampedModes``; n_factorisations: Jacobian inversions since ``reset``.
    """

    def __init__(self, model, reduced_settings=None, solver_settings=None, kinds=None,
                 n_modes=None, nonlinearity='cubic'):
        sc = model.scenario
        if n_modes is None:
            n_modes = 4 if reduced_settings is None else reduced_settings.n_modes
        check_scenario(sc, n_modes)
        kinds = _kinds(kinds)
        if nonlinearity not in NONLINEARITIES:
            raise ValueError(f'nonlinearity must be one of {NONLINEARITIES}, got '
                             f'{nonlinearity!r}')
        self.model = model
        self.nonlinearity = nonlinearity
        self.settings = solver_settings if solver_settings is not None else sc.solver
        self.modes = clamped_modes(model, int(n_modes), kinds)
        self.m = self.modes.frequencies.size
        self.free_hub = not model.hub_translation_fixed
        self.m_ext = self.m + (3 if self.free_hub else 0)
        Kg = None
        if nonlinearity == 'centrifugal' and self.m:
            Kg = geometric_stiffness(model, self.modes)
            Kg = 0.5 * (Kg + np.swapaxes(Kg, 0, 1))
        order = {'cubic': 3, 'quadratic': 2}.get(nonlinearity, 1)
        self._inv, self._geo, self._S = invariants(model, self.modes, order, Kg)
        self._kb, self._ks = self._inv[8], self._inv[9]
        self._elastic = not model.rigid and model.elements.size > 0
        self._loads = sc.loads
        # The scenario's loads, then the hub's unit loads a commanded wrench scales.
        loads = [(dyn._load_node(model, ld), ld.frame, ld.force, ld.moment) for ld in sc.loads]
        loads += [(0,) + unit for unit in dyn.HUB_UNIT_LOADS]
        self._load_data = (
            np.array([ld[0] for ld in loads], dtype=np.int64),
            np.array([_FRAME_CODES[ld[1]] for ld in loads], dtype=np.int64),
            np.array([ld[2] for ld in loads], dtype=float).reshape(-1, 3),
            np.array([ld[3] for ld in loads], dtype=float).reshape(-1, 3))
        self._no_scales = np.zeros(len(loads))
        self._wrench = None
        self._mean_motion = sc.orbit.mean_motion if sc.orbit is not None else 0.0
        self._x_hub = np.array(model.x0[0], dtype=float)
        self._axis = np.asarray(model.deploy_axis_B, dtype=float)
        I0 = np.linalg.inv(self._inv[7])
        self._I_ref = float(np.trace(I0) / 3.0)
        # Scales of the finite-difference steps and the residual floor: rates of 1e-3 rad/s.
        self._w_scale = 1e-3
        self._q_scale = 1e-3 * np.sqrt(self._I_ref)
        self._q_scales = np.full(self.m_ext, self._q_scale)
        self._q_scales[self.m:] = 1e-3 * model.L_char           # hub translation rates
        self._floor = 1e-9 * np.sqrt(self._I_ref)
        zeros = np.zeros((model.n_nodes, 3))
        zeros.setflags(write=False)
        self._zeros = zeros
        self._max_it = int(self.settings.max_iterations)
        self.reset()

    # -- contract ---------------------------------------------------------------------------
    def reset(self):
        """Forget the kept Jacobian; call when the run restarts."""
        self._Jinv = np.zeros((3 + self.m_ext, 3 + self.m_ext))
        self._have_J = False
        self._J_dt = None
        self._scale_cache = None
        self.n_factorisations = 0

    def describe(self):
        """Return a one-line description of the basis (for /diagnostics)."""
        name = self.model.scenario.bars[0].name
        hub = ', hub translation free' if self.free_hub else ''
        if self.m == 0:
            return f'floating frame: rigid {name} (no elastic modes{hub})'
        parts = ', '.join(f'{k} {f:.4g} rad/s'
                          for k, f in zip(self.modes.kinds, self.modes.frequencies))
        n2, n3 = self._kb[0].size, self._ks[2].size
        extra = {'cubic': f' + {n2} static modal derivatives + {n3} of third order',
                 'quadratic': f' + {n2} static modal derivatives',
                 'centrifugal': ' + centrifugal geometric stiffness', 'linear': ''}
        return (f'floating frame: {self.m} clamped modes of {name} ({parts})'
                f'{extra[self.nonlinearity]}{hub}')

    def reduced_coordinates(self, state):
        """Return the modal amplitudes ``q`` (m,) [kg^0.5 m] of ``state``."""
        return np.array(self._coordinates(state).q[:self.m], dtype=float)

    def initial_state(self, inputs, t0=0.0):
        """Return the ``FloatingState`` of the scenario's initial state at ``t0``."""
        return self.from_state(integrators.initial_state(self.model, inputs, t0))

    def from_state(self, state):
        """Return ``state`` as a ``FloatingState`` (its deformation projected on the basis).

        A state of this model (coordinates of this basis's size) is returned as it is.
        Otherwise ``q`` is the mass-weighted
        least-squares fit of ``u(q)`` to the node offsets in B (Gauss-Newton), ``qd`` that of
        the relative velocities; accelerations from the equations of motion; the node arrays
        are rebuilt from the reduced coordinates.
        """
        if self._own(state):
            return state
        c = self._project(state)
        return self._make_state(state.t, state.R[0], c, state.hub_angle, state.step_index,
                                state.dt_last, state.previous)

    def step(self, state, dt, inputs):
        """Advance ``state`` by ``dt`` [s]; return ``(new_state, StepReport)``.

        ``new_state`` is None when the step failed after ``max_step_cuts`` halvings.
        ``inputs``: only its commanded hub wrench acts here (no hinges).
        """
        self._wrench = getattr(inputs, 'hub_wrench', None)
        s0 = self.from_state(state)
        return step_with_cuts(self._try, s0, state.t, dt, self.settings.max_step_cuts)

    # -- diagnostics ------------------------------------------------------------------------
    def angular_momentum(self, state):
        """Angular momentum about the hub centre in N of the reduced model (3,) [kg m^2/s]."""
        c = self._coordinates(state)
        h, _ = self._momenta(c)
        return state.R[0] @ h

    def energy(self, state):
        """Return the mechanical energy of the reduced model ``T + V`` [J].

        ``V = 1/2 bs.Kb bs``; the centrifugal geometric stiffness, when used, has no
        potential and is not in it.
        """
        c = self._coordinates(state)
        h, p = self._momenta(c)
        T = 0.5 * (c.omega_B @ h + c.q_dot @ p)
        b = _basis_np(c.q, self._ks)
        return float(T + 0.5 * b @ self._inv[5] @ b)

    # -- internals --------------------------------------------------------------------------
    def _momenta(self, c):
        h = np.empty(3)
        p = np.empty(self.m_ext)
        kern.kinetic(c.q, c.omega_B, c.q_dot, self._inv, False, h, p, np.empty(self.m_ext))
        return h, p

    def _own(self, state):
        """Return True when ``state`` carries coordinates of this basis (by their size)."""
        return (isinstance(state, FloatingState) and state.reduced is not None
                and state.reduced.q.size == self.m_ext)

    def _coordinates(self, state):
        if self._own(state):
            return state.reduced
        return self._project(state)

    def _with_wrench(self, scales, t):
        """Return the load factors ``scales`` of the scenario's loads, then the wrench's."""
        out = self._no_scales.copy()
        out[:len(scales)] = scales
        if self._wrench is not None:
            out[len(self._loads):] = self._wrench.scales(t, self._mean_motion)
        return out

    def _scales(self, t):
        if not self._loads and self._wrench is None:
            return self._no_scales
        return self._with_wrench([ld.time_function.evaluate(t)[0] for ld in self._loads], t)

    def _step_scales(self, t0, t1):
        """Load factors of a step: the mean of the time functions at its ends (cached).

        The commanded wrench is held over the step (its value at the step's middle: the
        same as at both ends, except for a wrench held in the turning orbit frame).
        """
        if not self._loads and self._wrench is None:
            return self._no_scales
        cache = self._scale_cache
        if cache is not None and cache[0] == t0:
            s0 = cache[1]
        else:
            s0 = [ld.time_function.evaluate(t0)[0] for ld in self._loads]
        s1 = [ld.time_function.evaluate(t1)[0] for ld in self._loads]
        self._scale_cache = (t1, s1)
        return self._with_wrench([0.5 * (a + b) for a, b in zip(s0, s1)], 0.5 * (t0 + t1))

    def _try(self, s0, dt):
        """One attempt of a step of ``dt``: ``(state or None, iterations, history, reason)``."""
        c = s0.reduced
        if self._J_dt != dt:
            self._have_J = False
        gap = s0.t + 0.5 * dt - c.t_mid
        out = kern.step(self._x_hub, s0.R[0], c.vec, gap, float(dt),
                        self._step_scales(s0.t, s0.t + dt), self._Jinv, self._have_J, RTOL,
                        self._floor, self._max_it, REFRESH,
                        self._w_scale, self._q_scales, self._inv, self._geo, self._load_data,
                        self._S)
        ok, it, n_inv, code, hist, vec, nodes, st = out
        self.n_factorisations += int(n_inv)
        if n_inv:
            self._have_J = True
            self._J_dt = dt
        hist = tuple(hist.tolist())
        if not ok:
            self._have_J = False
            reason = REASONS[code].format(self._max_it)
            return None, int(it), hist, reason
        coords = FloatingCoordinates(vec, self.m_ext, s0.t + 0.5 * dt)
        x, R, v, W, a, A = nodes
        strains = beam.Strains(st[0], st[1], None, None) if self._elastic else None
        turn = float(vec[9:12] @ self._axis)
        s = self._state(s0.t + dt, x, R, v, W, a, A, strains, s0.hub_angle + turn,
                        s0.step_index + 1, dt, (s0.dt_last, s0.a, s0.A), coords)
        return s, int(it), hist, ''

    def _state(self, t, x, R, v, W, a, A, strains, hub_angle, step_index, dt_last, previous,
               coords):
        """Build the FloatingState without the frozen dataclass's per-field setattr."""
        for arr in (x, R, v, W, a, A):
            arr.setflags(write=False)
        s = object.__new__(FloatingState)
        s.__dict__.update(t=t, x=x, R=R, v=v, W=W, a=a, A=A, strains=strains,
                          hub_angle=hub_angle, reaction_x=self._zeros,
                          reaction_m=self._zeros, arm_origin=x, step_index=step_index,
                          dt_last=dt_last, previous=previous, pseudo=None, reduced=coords)
        return s

    def _make_state(self, t, R_hub, c, hub_angle, step_index=0, dt_last=0.0, previous=None):
        """Return the FloatingState of hub attitude ``R_hub`` and coordinates ``c``."""
        R_hub = np.ascontiguousarray(R_hub, dtype=float)
        x, R, v, W, a, A = kern.node_arrays(self._x_hub, R_hub, c.omega_B, c.omega_dot_B, c.q,
                                            c.q_dot, c.q_ddot, self._geo, self._kb,
                                            self._ks)
        strains = None
        if self._elastic:
            strains = beam.Strains(*kern.strains(c.q, self._S, self._inv), None, None)
        return self._state(float(t), x, R, v, W, a, A, strains, float(hub_angle),
                           step_index, dt_last, previous, c)

    def _project(self, state):
        """Return the ``FloatingCoordinates`` of a full state (see ``from_state``)."""
        model = self.model
        U, V, Q0 = self._geo
        kb, ks = self._kb, self._ks
        R = np.ascontiguousarray(state.R[0], dtype=float)
        w = np.array(state.W[0], dtype=float)
        m = self.m_ext
        q = np.zeros(m)
        qd = np.zeros(m)
        if m:
            M_all = model.mass_nodes.toarray()
            J_all = Q0 @ model.J_nodes @ np.swapaxes(Q0, 1, 2)
            u_t = (state.x - self._x_hub) @ R
            Qi = np.einsum('ba,ibc->iac', R, state.R)
            psi_t = log_so3(Qi @ np.swapaxes(Q0, 1, 2))
            vrel = state.v @ R - np.cross(w, u_t)
            psid = np.einsum('iab,ib->ia', Qi, state.W) - w

            def fit(q, target_u, target_psi, rate):
                A_t = np.einsum('iab,bk->iak', U, _basis_jacobian(q, kb))
                A_r = np.einsum('iab,bk->iak', V, _basis_jacobian(q, ks))
                N = (np.einsum('iak,ij,jal->kl', A_t, M_all, A_t)
                     + np.einsum('iak,iab,ibl->kl', A_r, J_all, A_r))
                if rate:
                    du, dp = target_u, target_psi
                else:
                    du = target_u - U @ _basis_np(q, kb)
                    dp = target_psi - V @ _basis_np(q, ks)
                rhs = (np.einsum('iak,ij,ja->k', A_t, M_all, du)
                       + np.einsum('iak,iab,ib->k', A_r, J_all, dp))
                return np.linalg.solve(N, rhs)

            for _ in range(8 if kb[0].size else 1):
                q = q + fit(q, u_t, psi_t, False)
            qd = fit(q, vrel, psid, True)
        wd, qdd = kern.accelerations(R, q, w, qd, self._scales(state.t), self._q_scale,
                                     self._inv, self._geo, self._load_data)
        return FloatingCoordinates.of(q, qd, qdd, w, wd, wd, qdd, state.t)
