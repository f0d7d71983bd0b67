"""Kinematics, residuals and tangents of the semi-discrete equations of motion.

Everything here is a function of ``(model, inputs, state-like arrays)`` and returns arrays;
nothing is cached between calls.

Symbols (per physical node, P nodes): ``x`` position [m] in N, ``R = dcm_NS`` rotation,
``v`` velocity [m/s] in N, ``W`` material angular velocity [rad/s] (``R^T dR/dt = skew(W)``),
``a`` acceleration [m/s^2] in N, ``A = dW/dt`` material angular acceleration [rad/s^2].
``r_x`` force residual [N] in N, ``r_m`` moment residual [N m] in N (spatial).
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from flex_deploy_sim.fem import beam
from flex_deploy_sim.fem.compiled import kernels
from flex_deploy_sim.fem.model import rigid_chain
from flex_deploy_sim.fem.rotations import cross, dexp_inv_so3, dexp_so3, exp_so3, log_so3, skew

I3 = np.eye(3)


#: The frames a hub wrench may be given in: the hub body B, inertial N, orbit frame O.
WRENCH_FRAMES = ('B', 'N', 'O')


@dataclass(frozen=True)
class HubWrench:
    """A force [N] and a torque [N m] on the hub, held until replaced (zero-order hold).

    ``frame``: ``'B'`` (hub body: turns with the hub), ``'N'`` (inertial) or ``'O'`` (the orbit
    frame, ``dcm_NO = Rz(n t)``: held constant in O). ``force``, ``torque``: 3 components
    each, in that frame. The force acts at the hub's reference node (the hub centre).
    """

    frame: str
    force: tuple
    torque: tuple

    def scales(self, t, mean_motion=0.0):
        """Return the 12 factors of the hub's unit loads (``HUB_UNIT_LOADS``) at ``t`` [s].

        Order: force in B (3), torque in B (3), force in N (3), torque in N (3).
        """
        out = np.zeros(12)
        f = np.asarray(self.force, dtype=float)
        m = np.asarray(self.torque, dtype=float)
        if self.frame == 'B':
            out[0:3], out[3:6] = f, m
            return out
        if self.frame == 'O':
            c, s = np.cos(mean_motion * t), np.sin(mean_motion * t)
            dcm_NO = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            f, m = dcm_NO @ f, dcm_NO @ m
        out[6:9], out[9:12] = f, m
        return out


#: The hub's unit loads that a ``HubWrench`` scales: ``(frame, force, moment)`` each.
HUB_UNIT_LOADS = tuple(
    (frame, tuple(np.eye(3)[c] if kind == 'force' else np.zeros(3)),
     tuple(np.eye(3)[c] if kind == 'torque' else np.zeros(3)))
    for frame in ('B', 'N') for kind in ('force', 'torque') for c in range(3))


@dataclass(frozen=True)
class Inputs:
    """Time-dependent inputs of a step: what the schedules and commands prescribe.

    Attributes:
        hinge_schedules: one object per hinge with ``evaluate(t) -> (angle, rate, accel)``.
        hub_schedule: the hub rotation schedule when the hub rotation is prescribed, else None.
        hub_wrench: the commanded ``HubWrench`` on the hub (held), or None for none.
        hinge_efforts: per hinge, the commanded motor torque [N m] that replaces a motor
            drive's time function (held), or None; empty: no commands.
    """

    hinge_schedules: tuple
    hub_schedule: object = None
    hub_wrench: object = None
    hinge_efforts: tuple = ()

    def hub_wrench_scales(self, t, mean_motion=0.0):
        """Return the 12 factors of ``HUB_UNIT_LOADS`` at ``t`` (zeros without a wrench)."""
        if self.hub_wrench is None:
            return np.zeros(12)
        return self.hub_wrench.scales(t, mean_motion)

    def hinge_motion(self, t):
        """Hinge angles, rates and accelerations at ``t``, each shape (n_hinges,)."""
        n = len(self.hinge_schedules)
        out = np.zeros((3, n))
        for k, s in enumerate(self.hinge_schedules):
            out[:, k] = s.evaluate(t)
        return out[0], out[1], out[2]


@dataclass(frozen=True)
class SlaveMaps:
    """The map of every physical node onto its master at one instant (see ``model``)."""

    d: np.ndarray
    dd: np.ndarray
    ddd: np.ndarray
    Q: np.ndarray
    WQ: np.ndarray
    AQ: np.ndarray


def slave_maps(model, inputs, t):
    """Evaluate the slave maps at time ``t`` [s] (offsets in the master's frame)."""
    th, th_d, th_dd = inputs.hinge_motion(t)
    if model.rigid:
        d, dd, ddd, Q, W, A = rigid_chain(model, th, th_d, th_dd)
        return SlaveMaps(d, dd, ddd, Q, W, A)
    P = model.n_nodes
    Q = model.Q_static.copy()
    WQ = np.zeros((P, 3))
    AQ = np.zeros((P, 3))
    for k, h in enumerate(model.hinges):
        p = h.outer_root
        Q[p] = exp_so3(h.axis_S * (h.offset + th[k]))
        if h.Q_pre is not None:
            Q[p] = h.Q_pre @ Q[p]
        WQ[p] = th_d[k] * h.axis_S
        AQ[p] = th_dd[k] * h.axis_S
    zeros = np.zeros((P, 3))
    return SlaveMaps(model.d_static, zeros, zeros, Q, WQ, AQ)


def hub_prescribed(model, inputs, t):
    """Prescribed hub rotation ``(dcm_NB, W, A)`` at ``t`` (material rate about its axis)."""
    th, th_d, th_dd = inputs.hub_schedule.evaluate(t)
    a = model.hub_axis_B
    return model.R0[0] @ exp_so3(a * th), th_d * a, th_dd * a


def physical_kinematics(model, maps, x, R, v, W, a, A):
    """Positions, rotations and their rates of every node from the masters' values.

    The master entries of the (P, ...) input arrays are used; the returned arrays hold every
    node. Slave rates follow the rigid map exactly:
    ``v_p = v_m + w x r + R_m dd``,
    ``a_p = a_m + alpha x r + w x (w x r) + 2 w x R_m dd + R_m ddd``,
    ``W_p = Q^T W_m + W_Q``, ``A_p = Q^T A_m - W_Q x (Q^T W_m) + A_Q`` (the cross term of
    FORMULATION.md's hinge section).

    Returns:
        ``(x, R, v, W, a, A, arm)`` with ``arm = R_m d`` [m], each shape (P, 3) or (P, 3, 3).
    """
    m = model.master
    Rm = R[m]
    arm = np.einsum('pij,pj->pi', Rm, maps.d)
    dd_N = np.einsum('pij,pj->pi', Rm, maps.dd)
    ddd_N = np.einsum('pij,pj->pi', Rm, maps.ddd)
    w = np.einsum('pij,pj->pi', Rm, W[m])
    alpha = np.einsum('pij,pj->pi', Rm, A[m])
    xp = x[m] + arm
    Rp = Rm @ maps.Q
    vp = v[m] + cross(w, arm) + dd_N
    ap = (a[m] + cross(alpha, arm) + cross(w, cross(w, arm))
          + 2.0 * cross(w, dd_N) + ddd_N)
    QT = np.swapaxes(maps.Q, 1, 2)
    Wm_p = np.einsum('pij,pj->pi', QT, W[m])
    Wp = Wm_p + maps.WQ
    Ap = np.einsum('pij,pj->pi', QT, A[m]) - cross(maps.WQ, Wm_p) + maps.AQ
    return xp, Rp, vp, Wp, ap, Ap, arm


def mid_rotation(R0, R1):
    """Rotation halfway along the geodesic from ``R0`` to ``R1``, shape (..., 3, 3)."""
    Theta = log_so3(np.swapaxes(R0, -1, -2) @ R1)
    return R0 @ exp_so3(0.5 * Theta)


def scatter_nodes(model, fe):
    """Add element nodal vectors (n_el, 3, 3) into node vectors (P, 3)."""
    return model.element_scatter @ fe.reshape(-1, 3)


def external_loads(model, t, x, R, inputs=None):
    """Return the applied forces and moments on every node at ``t`` (both (P, 3), N frame).

    Includes the scenario's loads, the commanded hub wrench of ``inputs`` (``HubWrench``; its
    B components turn with the hub's ``R[0]``) and, in orbit, the gravity gradient on every
    mass element
    about the orbiting centre of mass (FORMULATION.md "Orbit and gravity gradient"):
    ``f = -n^2 M (x - 3 e_R (e_R . x))`` with the consistent mass, and on the rotary inertia
    ``m = 3 n^2 e_R x (J_N e_R)``, with the radial direction ``e_R(t)`` turning at ``n``.
    """
    P = model.n_nodes
    f = np.zeros((P, 3))
    mom = np.zeros((P, 3))
    for load in model.scenario.loads:
        p = _load_node(model, load)
        scale = load.time_function.evaluate(t)[0]
        if scale == 0.0:
            continue
        if load.frame == 'N':
            Rf = I3
        elif load.frame == 'B':
            Rf = R[0]
        else:
            Rf = R[p]
        f[p] += scale * (Rf @ load.force)
        mom[p] += scale * (Rf @ load.moment)
    orbit = model.scenario.orbit
    wrench = getattr(inputs, 'hub_wrench', None)
    if wrench is not None and model.has_hub:
        k = inputs.hub_wrench_scales(t, orbit.mean_motion if orbit is not None else 0.0)
        f[0] += R[0] @ k[0:3] + k[6:9]
        mom[0] += R[0] @ k[3:6] + k[9:12]
    if orbit is not None and orbit.gravity_gradient:
        n = orbit.mean_motion
        e = radial_direction(orbit, t)
        Mx = model.mass_nodes @ x
        f -= n * n * (Mx - 3.0 * np.outer(Mx @ e, e))
        J_N = R @ model.J_nodes @ np.swapaxes(R, 1, 2)
        Je = J_N @ e
        mom += 3.0 * n * n * cross(e, Je)
    return f, mom


def radial_direction(orbit, t):
    """Return the radial unit vector ``e_R`` in N at ``t`` (N: x radial at t = 0)."""
    n = orbit.mean_motion
    return np.array([np.cos(n * t), np.sin(n * t), 0.0])


def _load_node(model, load):
    if load.target == 'hub':
        return 0
    return int(model.bar_nodes[load.bar_index][load.node_index])


def internal_forces(model, x, R):
    """Return internal node forces, moments (P, 3) and strain energy [J] at a configuration."""
    if model.rigid or model.elements.size == 0:
        P = model.n_nodes
        return np.zeros((P, 3)), np.zeros((P, 3)), 0.0
    f, m, energy = beam.internal_forces(model.ref, x[model.elements], R[model.elements])
    return scatter_nodes(model, f), scatter_nodes(model, m), float(np.sum(energy))


def internal_forces_averaged(model, strains0, x0, R0, x1, R1):
    """Return the internal forces of the momentum-conserving midpoint scheme.

    The stress resultants come from the average of the strains at both ends of the step,
    ``N = C_N (Gamma_n + Gamma_n+1) / 2``, ``M = C_M (K_n + K_n+1) / 2``, and act through the
    geometry of the midpoint configuration (``x`` averaged, rotations halfway along their
    geodesic); after Simo, Tarnow & Doblare (1995). The internal forces then satisfy
    ``sum f = 0`` and ``sum (x_mid x f + m) = 0`` exactly, so the scheme conserves linear and
    angular momentum.

    Returns:
        ``(f, m, strains1)``: node forces and moments (P, 3) and the strains at the end.
    """
    P = model.n_nodes
    if model.rigid or model.elements.size == 0:
        return np.zeros((P, 3)), np.zeros((P, 3)), None
    el = model.elements
    f, m, s1 = _averaged_element_forces(model.ref, strains0.Gamma, strains0.K, x0[el], R0[el],
                                        x1[el], R1[el])
    return scatter_nodes(model, f), scatter_nodes(model, m), s1


def _averaged_element_forces(ref, Gamma0, K0, x0e, R0e, x1e, R1e):
    """Return element forces ``f``, moments ``m`` (n_el, 3, 3) and end strains (midpoint)."""
    s1 = beam.strains(ref, x1e, R1e)
    sm = beam.strains(ref, 0.5 * (x0e + x1e), mid_rotation(R0e, R1e))
    N_mat = _c(ref.C_N) * 0.5 * (Gamma0 + s1.Gamma)
    M_mat = _c(ref.C_M) * 0.5 * (K0 + s1.K)
    f, m = beam.nodal_forces(ref, sm.R_gp, sm.dx_ds, N_mat, M_mat)
    return f, m, s1


def _stacked_averaged_forces(*args):
    """Return the midpoint element forces stacked as ``[f_1, m_1, ..., m_3]`` (n_el, 18)."""
    f, m, _ = _averaged_element_forces(*args)
    return np.concatenate([f, m], axis=-1).reshape(f.shape[0], 18)


def averaged_tangent(model, strains0, x0, R0, x1, R1):
    """Return the element tangents (n_el, 18, 18) of the midpoint internal forces.

    The derivative with respect to the end state, by central differences of the very
    function the residual uses (``internal_forces_averaged``), so Newton converges
    quadratically also when the configuration turns a lot within a step. Compiled loops
    (``_kernels.averaged_tangent``) when numba is installed, else ``averaged_tangent_numpy``.
    """
    if kernels is None:
        return averaged_tangent_numpy(model, strains0, x0, R0, x1, R1)
    el = model.elements
    ref = model.ref
    c = np.ascontiguousarray
    wj = c(ref.weights[None, :] * ref.jac)
    return kernels.averaged_tangent(
        c(x0[el]), c(R0[el]), c(x1[el]), c(R1[el]), c(strains0.Gamma), c(strains0.K),
        c(np.broadcast_to(ref.C_N, (el.shape[0], 3))),
        c(np.broadcast_to(ref.C_M, (el.shape[0], 3))), ref.N, ref.dN_ds, ref.Gamma0,
        ref.K0, wj, beam.FD_STEP_TRANSLATION * ref.length, beam.FD_STEP_ROTATION)


def closed_form_averaged_tangent(model, strains0, x0, R0, x1, R1):
    """Return the closed-form element tangents (n_el, 18, 18) of the midpoint forces.

    ``beam.closed_form_blocks`` with the midpoint geometry and the averaged strains: the
    strain change is halved and the midpoint geometry turns by half the end's spin (exact
    to first order in the rotation over the step; ``beam.closed_form_tangent`` says how
    close it is to the exact derivative). Compiled (``_kernels``) when numba is installed.
    """
    el = model.elements
    ref = model.ref
    c = np.ascontiguousarray
    if kernels is not None:
        wj = c(ref.weights[None, :] * ref.jac)
        return kernels.closed_form_averaged_tangent(
            c(x0[el]), c(R0[el]), c(x1[el]), c(R1[el]), c(strains0.Gamma), c(strains0.K),
            c(np.broadcast_to(ref.C_N, (el.shape[0], 3))),
            c(np.broadcast_to(ref.C_M, (el.shape[0], 3))), ref.N, ref.dN_ds, ref.Gamma0,
            ref.K0, wj)
    return closed_form_averaged_tangent_numpy(model, strains0, x0, R0, x1, R1)


def closed_form_averaged_tangent_numpy(model, strains0, x0, R0, x1, R1):
    """Return ``closed_form_averaged_tangent`` in numpy (the reference version)."""
    el = model.elements
    ref = model.ref
    x0e, R0e, x1e, R1e = x0[el], R0[el], x1[el], R1[el]
    s1 = beam.strains_numpy(ref, x1e, R1e)
    sm = beam.strains_numpy(ref, 0.5 * (x0e + x1e), mid_rotation(R0e, R1e))
    N_mat = _c(ref.C_N) * 0.5 * (strains0.Gamma + s1.Gamma)
    M_mat = _c(ref.C_M) * 0.5 * (strains0.K + s1.K)
    n = np.einsum('egab,egb->ega', sm.R_gp, N_mat)
    m = np.einsum('egab,egb->ega', sm.R_gp, M_mat)
    return beam.closed_form_blocks(ref, sm.R_gp, s1.R_gp, sm.dx_ds, s1.dx_ds, n, m, 0.5,
                                   midpoint_spin(R0e, R1e))


def midpoint_spin(R0, R1):
    """Return twice the spin of the geodesic midpoint per unit spin of ``R1`` (..., 3, 3).

    ``R_m = R0 exp(phi / 2)``, ``phi = log(R0^T R1)``: a spatial spin ``eps`` of R1 turns
    ``R_m`` by ``R_m J_r(phi / 2) J_l^-1(phi) R0^T eps / 2`` (``J_l = dexp_so3``,
    ``J_r(x) = J_l(x)^T``); ``I + O(|phi|^2)``.
    """
    phi = log_so3(np.swapaxes(R0, -1, -2) @ R1)
    Rm = R0 @ exp_so3(0.5 * phi)
    J_r = np.swapaxes(dexp_so3(0.5 * phi), -1, -2)
    return Rm @ J_r @ dexp_inv_so3(phi) @ np.swapaxes(R0, -1, -2)


def turn_element_tangents(K_e, R_end_then, R_mid_then, R_end, R_mid):
    """Return element tangents ``K_e`` (n_el, 18, 18) turned with their elements.

    The internal forces are objective: turning an element's whole configuration by ``Q``
    turns its forces by ``Q``, so its tangent becomes ``Qb K Qb^T``, ``Qb`` = diag(Q, ..., Q)
    over the six 3-vectors of its dofs. The rows turn with the geometry the forces act
    through, ``Q_row = R_mid R_mid_then^T``, the columns with the end state's, ``Q_col =
    R_end R_end_then^T`` (each (n_el, 3, 3): the elements' middle-node rotations at the
    step's midpoint and end; the same for the trapezoidal rule). Exact for a rigid motion,
    and it follows the change of the turn within a step as the elements' rates change; off
    by the strain change: the kept tangent of ``solver.tangent_reuse``.
    """
    Qr = R_mid @ np.swapaxes(R_mid_then, 1, 2)
    Qc = R_end @ np.swapaxes(R_end_then, 1, 2)
    n_el = K_e.shape[0]
    Kb = K_e.reshape(n_el, 6, 3, 6, 3)
    return np.einsum('eij,eajbk,elk->eaibl', Qr, Kb, Qc).reshape(n_el, 18, 18)


def averaged_tangent_numpy(model, strains0, x0, R0, x1, R1):
    """Return ``averaged_tangent`` by batched numpy differences (the reference version)."""
    el = model.elements
    ref = model.ref
    n_el = el.shape[0]
    h = np.zeros((n_el, 3, 6))
    h[:, :, :3] = beam.FD_STEP_TRANSLATION * ref.length[:, None, None]
    h[:, :, 3:] = beam.FD_STEP_ROTATION
    h = h.reshape(n_el, 18)
    du = np.zeros((18, n_el, 18))
    du[np.arange(18), :, np.arange(18)] = h.T
    du = du.reshape(18 * n_el, 3, 6)
    big = beam._tile(ref, 18)

    def rep(a):
        return np.concatenate([a] * 18, axis=0)

    G0, K0 = rep(strains0.Gamma), rep(strains0.K)
    x0b, R0b, x1b, R1b = rep(x0[el]), rep(R0[el]), rep(x1[el]), rep(R1[el])
    r_p = _stacked_averaged_forces(big, G0, K0, x0b, R0b, *beam.perturb(x1b, R1b, du))
    r_m = _stacked_averaged_forces(big, G0, K0, x0b, R0b, *beam.perturb(x1b, R1b, -du))
    d = (r_p - r_m).reshape(18, n_el, 18) / (2.0 * h.T[:, :, None])
    return np.transpose(d, (1, 2, 0))


def _c(C):
    C = np.asarray(C)
    return C[:, None, :] if C.ndim == 2 else C


def element_strains(model, x, R):
    """Strains of every element at a configuration (``beam.Strains``), or None if rigid."""
    if model.rigid or model.elements.size == 0:
        return None
    return beam.strains(model.ref, x[model.elements], R[model.elements])


def strain_energy(model, strains):
    """Strain energy [J] from element strains (0 for the rigid model)."""
    if strains is None:
        return 0.0
    ref = model.ref
    dens = (_c(ref.C_N) * strains.Gamma ** 2).sum(-1) + (_c(ref.C_M) * strains.K ** 2).sum(-1)
    return float(0.5 * np.sum(dens * ref.jac * ref.weights))


def map_to_masters(model, r_x, r_m, arm):
    """Map physical node residuals onto the free master dofs (virtual work of the map).

    ``f_m += r_x,p``, ``m_m += r_m,p + arm_p x r_x,p``; returns the reduced vector (n_free,).
    """
    out = model.master_scatter @ np.hstack([r_x, r_m + cross(arm, r_x)])
    return out.ravel()[model.free_dofs]


# Physical systems up to this many dofs are assembled as dense arrays (bincount), larger
# ones as sparse matrices: below it, scipy.sparse's per-call overhead dominates.
DENSE_MAX_DOFS = 300


def assemble(rows, cols, vals, shape):
    """Sum COO triplets into a dense array (small) or a CSC matrix (large)."""
    if shape[0] <= DENSE_MAX_DOFS:
        flat = np.bincount(rows * shape[1] + cols, weights=vals, minlength=shape[0] * shape[1])
        return flat.reshape(shape)
    return sp.coo_matrix((vals, (rows, cols)), shape=shape).tocsc()


def map_to_masters_many(model, fx, fm, arm):
    """Map k sets of node vectors at once (``map_to_masters`` of each): (k, n_free).

    fx, fm: forces and moments, shape (k, P, 3); one sparse product for all k.
    """
    k, P = fx.shape[0], fx.shape[1]
    F = np.concatenate([fx, fm + cross(arm[None], fx)], axis=-1)          # (k, P, 6)
    out = model.master_scatter @ F.transpose(1, 0, 2).reshape(P, 6 * k)
    return out.reshape(P, k, 6).transpose(1, 0, 2).reshape(k, 6 * P)[:, model.free_dofs]


def map_matrix(model, arm):
    """Return the map T (6P, n_free) from free master increments to physical increments.

    Dense for small models, sparse for large ones (``assemble``).
    """
    P = model.n_nodes
    m = model.master
    p_idx = np.arange(P)
    rows, cols, vals = [], [], []
    for i in range(3):
        rows += [6 * p_idx + i, 6 * p_idx + 3 + i]
        cols += [6 * m + i, 6 * m + 3 + i]
        vals += [np.ones(P), np.ones(P)]
    S = skew(arm)
    for i in range(3):
        for j in range(3):
            rows.append(6 * p_idx + i)
            cols.append(6 * m + 3 + j)
            vals.append(-S[:, i, j])
    T = assemble(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
                 (6 * P, 6 * P))
    return T[:, model.free_dofs]


def physical_tangent(model, x, R, c_K, c_M, t=None, r_x=None, arm=None, c_arm=1.0,
                     K_e=None, rot_blocks=None):
    """Return the physical tangent (6P, 6P): stiffness x ``c_K`` + mass x ``c_M`` (+ map term).

    Dense for small models, sparse for large ones (``assemble``).

    Args:
        x, R: configuration at which the element tangents are taken.
        c_K: factor of the stiffness (1 for the trapezoidal rule, 1/2 for the midpoint).
        c_M: factor of the mass (4/dt^2 trapezoidal, 2/dt^2 midpoint).
        t: time, for the gravity-gradient stiffness.
        r_x, arm, c_arm: slave force residuals and lever arms for the geometric term of the
            clamp offset, ``skew(r_x) skew(arm)`` on the master's rotation block.
        K_e: element tangents to use instead of ``c_K`` times ``beam.tangent`` at (x, R).
        rot_blocks: (P, 3, 3) rotational inertia blocks replacing ``c_M R J R^T``.
    """
    P = model.n_nodes
    rows, cols, vals = [], [], []
    if not model.rigid and model.elements.size and (c_K != 0.0 or K_e is not None):
        if K_e is None:
            K_e = c_K * beam.tangent(model.ref, x[model.elements], R[model.elements])
        ed = model.elem_dofs
        rows.append(np.repeat(ed, 18, axis=1).ravel())
        cols.append(np.tile(ed, (1, 18)).ravel())
        vals.append(K_e.ravel())
    mr, mc, mv = model.mass_rows, model.mass_cols, model.mass_vals
    if c_M != 0.0:
        for i in range(3):
            rows.append(6 * mr + i)
            cols.append(6 * mc + i)
            vals.append(c_M * mv)
        if rot_blocks is None:
            rot_blocks = c_M * (R @ model.J_nodes @ np.swapaxes(R, 1, 2))
        pi = np.arange(P)
        for i in range(3):
            for j in range(3):
                rows.append(6 * pi + 3 + i)
                cols.append(6 * pi + 3 + j)
                vals.append(rot_blocks[:, i, j])
    orbit = model.scenario.orbit
    if orbit is not None and orbit.gravity_gradient and c_K != 0.0:
        n = orbit.mean_motion
        e = radial_direction(orbit, t)
        G = n * n * (I3 - 3.0 * np.outer(e, e))
        for i in range(3):
            for j in range(3):
                rows.append(6 * mr + i)
                cols.append(6 * mc + j)
                vals.append(c_K * G[i, j] * mv)
    if r_x is not None and arm is not None:
        G = c_arm * skew(r_x) @ skew(arm)
        m = model.master
        for i in range(3):
            for j in range(3):
                rows.append(6 * m + 3 + i)
                cols.append(6 * m + 3 + j)
                vals.append(G[:, i, j])
    return assemble(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
                    (6 * P, 6 * P))


def inertia_trapezoidal(model, R, W, a, A):
    """Inertia forces ``M a`` and spatial moments ``R (J A + W x J W)``, each (P, 3)."""
    f = model.mass_nodes @ a
    JW = np.einsum('pij,pj->pi', model.J_nodes, W)
    JA = np.einsum('pij,pj->pi', model.J_nodes, A)
    m = np.einsum('pij,pj->pi', R, JA + cross(W, JW))
    return f, m


def spatial_angular_momentum(model, R, W):
    """Spatial angular momentum of each node's rotary inertia ``R J W`` (P, 3) [N m s]."""
    return np.einsum('pij,pj->pi', R, np.einsum('pij,pj->pi', model.J_nodes, W))
