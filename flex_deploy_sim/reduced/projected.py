"""The seed report's reduced-basis integrator (Part I, eqs. 2.5 to 2.12).

Each Newton iteration of the full scheme (trapezoidal, midpoint or generalized-alpha, the
Python path of ``solver.integrators.Stepper``) is projected on a basis ``Gamma`` of the free
dofs (``n_free x m``, M-orthonormal): the increment is ``dq = Gamma dchi`` (eq. 2.5), the
reduced tangent ``Gamma^T K* Gamma`` (eqs. 2.10, 2.11, with the inertia terms of the scheme
inside ``K*``) and the reduced residual ``Gamma^T r`` (eq. 2.12), and ``dchi`` solves
``(Gamma^T K* Gamma) dchi = -Gamma^T r`` (eq. 2.9). After every iteration the configuration
goes back to the full coordinates to re-evaluate the forces, as the report says after
eq. 2.12: so the full internal forces and tangent are still built at every iteration, and
the basis saves only the factorisation (FORMULATION.md, "Cost").

The hinge constraints and prescribed motions stay exact: the unknowns are the free master
dofs, as in the full model (the hinge angles and a fixed hub are not among them), and the
slave nodes follow their maps.

The basis (``reduced:`` block, ``ReducedSettings``): modes by kind (``bases.modal_basis``,
seed section 3.1), plus modal derivatives ``d phi_r / d z_s`` (``derivatives``, seed
section 3.2, eqs. 3.7 to 3.9, by Nelson's method or as static derivatives), computed at the
initial state and kept (``update_every: 0``) or recomputed every ``update_every`` steps at
the state the step starts from. On a change of basis the velocities and accelerations are
projected on the new basis (``dq_dot <- Gamma Gamma^T M dq_dot``): the reduced model's state
is its coordinates, and what the new basis cannot carry is lost, which is the truncation the
report blames for the error build-up of its updated 3-vector case (section 4.1).

The frame of the basis (``reduced.frame``):

``inertial`` (the default)
    The vectors stay as computed, in N, and an increment ``Gamma dchi`` is added to the
    positions and applied to the rotations by the exponential, as the full Newton update
    is. This is the report's method in this model's absolute coordinates. A rigid mode of
    such a basis is the rotation of the configuration it was computed at, so after the hub
    turns by ``psi`` the basis holds the rigid rotation only to first order: moving along it
    stretches the beam by about ``psi^2 / 2`` of its length, and the axial force of that
    stretch (``EA psi^2 / 2``) loads the reduced equations (docs/physics.md, Part I).
``body``
    The vectors turn with the structure: each node's translation and rotation blocks are
    multiplied by ``R_fit``, the rotation about the hub that best fits the nodes' current
    positions to those of the basis's configuration (mass-weighted least squares: the mean
    axes, about which the elastic modes carry no rigid rotation; restricted to the basis's
    rigid axes), the rigid modes are re-evaluated at the current configuration (rotation
    about the hub's current position), and an increment along them moves the structure by
    the exact rotation ``exp(dpsi a)`` about the hub. This is the report's basis written in
    body axes (the report's reference [1] describes the deformation "with respect to a
    single body axis system"), and it keeps a finite rigid rotation rigid. (Turning the
    vectors with the hub's own rotation instead is wrong for the free structure's modes:
    their elastic part turns the hub too.)

The convergence test is the full scheme's, applied to the part of the residual the basis
sees, ``M Gamma (Gamma^T M Gamma)^-1 Gamma^T r`` (zero exactly when ``Gamma^T r`` is), so
its scale and tolerance keep the full model's meaning. The predictor is the full scheme's
predicted increment, projected on the basis.
"""

import numpy as np

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem.modes import linearise
from flex_deploy_sim.fem.rotations import cross, exp_so3, log_so3
from flex_deploy_sim.reduced.bases import modal_basis
from flex_deploy_sim.reduced.derivatives import in_plane_subspace, modal_derivatives
from flex_deploy_sim.solver.integrators import Stepper
from flex_deploy_sim.solver.newton import Evaluation, newton_solve

# Basis vectors whose M-norm, after the others are removed, is below this fraction of the
# largest are dependent on them and dropped (``orthonormalise``).
DEPENDENCE_TOL = 1e-9


def orthonormalise(G, M):
    """Return an M-orthonormal basis of the span of ``G``'s columns and the rank kept.

    Args:
        G: basis vectors on the free dofs, shape (n, m).
        M: mass matrix on the free dofs, shape (n, n).

    Returns:
        ``(Q, kept)``: ``Q`` (n, k) with ``Q^T M Q = I`` spanning what ``G`` spans, and the
        indices of the columns of ``G`` that made it independent (modified Gram-Schmidt in
        the M inner product, in column order, done twice for round-off).
    """
    Q = []
    kept = []
    norms0 = np.sqrt(np.maximum(np.einsum('im,ij,jm->m', G, M, G), 0.0))
    ref = float(norms0.max()) if norms0.size else 0.0
    for j in range(G.shape[1]):
        v = G[:, j].copy()
        for _ in range(2):
            for q in Q:
                v -= q * float(q @ (M @ v))
        nv = float(np.sqrt(max(v @ (M @ v), 0.0)))
        if ref > 0.0 and nv > DEPENDENCE_TOL * max(norms0[j], 1e-300) and nv > 1e-14 * ref:
            Q.append(v / nv)
            kept.append(j)
    if not Q:
        return np.zeros((G.shape[0], 0)), kept
    return np.stack(Q, axis=1), kept


class ProjectedStepper(Stepper):
    """The full schemes with every Newton iteration projected on a basis (module docstring).

    Args:
        model: the ``Model``.
        reduced: the scenario's ``ReducedSettings`` (``method: projected``).
        settings: the scenario's ``SolverSettings`` (scheme, tolerances, step cuts).

    Attributes:
        basis: the basis ``Gamma`` (n_free, m) as computed (M-orthonormal; in the ``hub``
            frame, at the hub attitude of its configuration), None before the first step.
        basis_columns: what each column of the basis was built from (strings such as
            ``'rigid 1'``, ``'bending_in_plane 2'``, ``'d phi_1 / d z_2'``).
        n_basis_updates: bases computed since the last reset.
    """

    def __init__(self, model, reduced, settings):
        if model.n_free == 0:
            raise ScenarioError('reduced.method: projected needs free dofs; this model has '
                                'none (the hub is fixed and the bars are rigid)',
                                model.scenario.source, 'reduced.method')
        super().__init__(model, settings, compiled=False)
        self.reduced_settings = reduced
        self.hub_frame = reduced.frame == 'body'

    def reset(self):
        """Forget the basis (it is computed again at the next step) and the kept tangent."""
        super().reset()
        self.basis = None
        self.basis_columns = ()
        self._M = None
        self._ref = None
        self._rigid = None
        self._age = 0
        self.n_basis_updates = 0

    # -- the basis ---------------------------------------------------------------------------
    def build_basis(self, state, inputs):
        """Return ``(Gamma, columns, rigid, M)`` at ``state``: the ``reduced:`` block's basis.

        ``Gamma`` (n_free, m) is M-orthonormal, ``columns`` names its source vectors,
        ``rigid`` (m,) marks the rigid modes' columns and ``M`` (n_free, n_free) is the
        mass matrix of the configuration.
        """
        rs = self.reduced_settings
        G_modes, described = modal_basis(self.model, state, rs.modes)
        columns = [f'{kind} {index}' for kind, index, _ in described]
        rigid = [kind == 'rigid' for kind, _, _ in described]
        vectors = [G_modes]
        if rs.derivatives:
            bending = [(j, w) for j, (kind, _, w) in enumerate(described)
                       if kind == 'bending_in_plane']
            phis = G_modes[:, [j for j, _ in bending]]
            lams = np.array([w * w for _, w in bending])
            pairs = [(r - 1, s - 1) for r, s in rs.derivatives]
            # The in-plane problem: in-plane and out-of-plane bending share their frequencies
            # (a repeated eigenvalue, where Nelson's method is singular).
            derivs = modal_derivatives(self.model, state, inputs, phis, lams, pairs,
                                       method=rs.derivative_method, h_rel=rs.derivative_step,
                                       subspace=in_plane_subspace(self.model, state))
            vectors.append(np.stack(derivs, axis=1))
            columns += [f'd phi_{r} / d z_{s}' for r, s in rs.derivatives]
            rigid += [False] * len(derivs)
        _, M = linearise(self.model, state)
        G, kept = orthonormalise(np.concatenate(vectors, axis=1), M)
        return G, tuple(columns[j] for j in kept), np.array([rigid[j] for j in kept]), M

    def _use_basis(self, state, inputs):
        """Compute the basis at ``state`` and project its rates on it; return the state."""
        G, columns, rigid, M = self.build_basis(state, inputs)
        self.basis, self.basis_columns, self._rigid, self._M = G, columns, rigid, M
        self._ref = (state.x, state.R)
        # The rigid columns' motion, as a hub translation and a rotation: (k, 3) each.
        hub = self._node_blocks(G[:, rigid])[0]
        self._rigid_t, self._rigid_a = hub[:, :3], hub[:, 3:]
        self._lumped = np.asarray(self.model.mass_nodes.sum(axis=1)).ravel()
        self._age = 0
        self.n_basis_updates += 1
        if self.n_basis_updates > 1:
            state = self._project_rates(state, inputs)
        return state

    def _node_blocks(self, G):
        """Return the columns of ``G`` (n_free, k) as node blocks (P, k, 6): [dx, dtheta]."""
        model = self.model
        full = np.zeros((model.n_nodes * 6, G.shape[1]))
        full[model.free_dofs] = G
        return np.swapaxes(full.reshape(model.n_nodes, 6, -1), 1, 2)

    def _free(self, blocks):
        """Return node blocks (P, k, 6) as free-dof columns (n_free, k)."""
        P, k, _ = blocks.shape
        return np.swapaxes(blocks, 1, 2).reshape(P * 6, k)[self.model.free_dofs]

    def tangent_basis(self, z):
        """Return the basis at the configuration ``z = (x, R)``, shape (n_free, m).

        The ``inertial`` frame: the basis itself. The ``hub`` frame: its columns turned with
        the structure since the basis's configuration (``fit_rotation``), the rigid ones
        re-evaluated at ``z`` (node ``p``: ``dx = t + a x (x_p - x_hub)``, ``dtheta = a``,
        with ``t``, ``a`` turned).
        """
        G = self.basis
        if not self.hub_frame:
            return G
        x, R = z
        R_rel = self.fit_rotation(x)
        blocks = self._node_blocks(G)
        turned = np.concatenate([blocks[..., :3] @ R_rel.T, blocks[..., 3:] @ R_rel.T], axis=2)
        if np.any(self._rigid):
            t = self._rigid_t @ R_rel.T
            a = self._rigid_a @ R_rel.T
            arm = x - x[0]
            rig = np.empty((x.shape[0], a.shape[0], 6))
            rig[..., :3] = t[None, :, :] + cross(a[None, :, :], arm[:, None, :])
            rig[..., 3:] = a[None, :, :]
            turned[:, self._rigid, :] = rig
        return self._free(turned)

    def fit_rotation(self, x):
        """Return the rotation (3, 3) about the hub that best fits ``x`` to the basis's nodes.

        Mass-weighted least squares (the nodes' lumped masses, Kabsch's method) over the
        rotations about the basis's rigid axes: about the one axis of a planar basis
        (``atan2`` of the weighted cross and dot products), about any axis otherwise.
        Identity without rigid rotation columns.
        """
        axes = self._rigid_a
        axes = axes[np.linalg.norm(axes, axis=1) > 0.0]
        if axes.shape[0] == 0:
            return np.eye(3)
        X = self._ref[0] - self._ref[0][0]
        Y = x - x[0]
        m = self._lumped
        if np.linalg.matrix_rank(axes, tol=1e-9 * np.max(np.abs(axes))) == 1:
            a = axes[0] / np.linalg.norm(axes[0])
            s = float(np.sum(m * (np.cross(X, Y) @ a)))
            c = float(np.sum(m * (np.sum(X * Y, axis=1) - (X @ a) * (Y @ a))))
            return exp_so3(np.arctan2(s, c) * a)
        H = (m[:, None] * Y).T @ X
        U, _, Vt = np.linalg.svd(H)
        D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
        return U @ D @ Vt

    def _apply_reduced(self, z, dchi, G):
        """Return the configuration ``z`` moved by ``G dchi`` (module docstring, frames)."""
        if not self.hub_frame or not np.any(self._rigid):
            return self._apply(z, G @ dchi)
        rigid = self._rigid
        R_rel = self.fit_rotation(z[0])
        x, R = self._apply(z, G[:, ~rigid] @ dchi[~rigid])
        t = (dchi[rigid] @ self._rigid_t) @ R_rel.T
        a = (dchi[rigid] @ self._rigid_a) @ R_rel.T
        Q = exp_so3(a)
        hub = x[0]
        x = hub + t + (x - hub) @ Q.T
        if self.model.hub_translation_fixed:
            x[0] = hub
        return x, Q @ R

    def _project_rates(self, state, inputs):
        """Return ``state`` with its rates projected M-orthogonally on the current basis."""
        model = self.model
        G = self.tangent_basis((state.x, state.R))
        MG = self._M @ G
        proj = G @ np.linalg.solve(G.T @ MG, MG.T)
        pairs = [(state.v, state.W), (state.a, state.A)]
        if state.pseudo is not None:
            pairs.append(state.pseudo)
        projected = []
        for lin, ang in pairs:
            full = np.zeros((model.n_nodes, 6))
            full[:, :3] = lin
            full[:, 3:] = np.einsum('pij,pj->pi', state.R, ang)
            full = full.ravel()
            full[model.free_dofs] = proj @ full[model.free_dofs]
            full = full.reshape(-1, 6)
            projected.append((full[:, :3], np.einsum('pji,pj->pi', state.R, full[:, 3:])))
        # Slave rates from the masters' (the prescribed hinge rates enter through the maps);
        # the pseudo-accelerations transform as the accelerations do.
        maps = dyn.slave_maps(model, inputs, state.t)
        fields = dict(state.__dict__)
        (vm, Wm), (am, Am) = projected[:2]
        _, _, v, W, a, A, _ = dyn.physical_kinematics(model, maps, state.x, state.R,
                                                      vm, Wm, am, Am)
        fields.update(v=v, W=W, a=a, A=A)
        if state.pseudo is not None:
            abm, Abm = projected[2]
            _, _, _, _, ab, Ab, _ = dyn.physical_kinematics(model, maps, state.x, state.R,
                                                            vm, Wm, abm, Abm)
            fields['pseudo'] = (ab, Ab)
        for arr in (v, W, a, A) + tuple(fields['pseudo'] or ()):
            arr.setflags(write=False)
        return type(state)(**fields)

    # -- one step ----------------------------------------------------------------------------
    def step(self, state, dt, inputs):
        """Advance ``state`` by ``dt`` [s] in the reduced basis; ``(new_state, StepReport)``.

        The basis is computed at the step's start when there is none yet or when it is
        ``update_every`` steps old.
        """
        every = self.reduced_settings.update_every
        if self.basis is None or (every and self._age >= every):
            state = self._use_basis(state, inputs)
        new, report = super().step(state, dt, inputs)
        if new is not None:
            self._age += 1
        return new, report

    def _try(self, s0, dt, inputs):
        """One Newton solve of the step in the basis (the full ``_try``, projected)."""
        st = self.settings
        w = self.inc_weights
        res = newton_solve(
            evaluate=lambda z: self._evaluate_projected(s0, z, dt, inputs),
            solve=lambda z, ev: self._solve_projected(s0, ev, dt),
            apply=lambda z, dchi: self._apply_reduced(z, dchi, self.tangent_basis(z)),
            distance=lambda z: self._distance(s0, z),
            z0=self._predict_projected(s0, dt),
            test=st.convergence, residual_tol=st.residual_tol,
            increment_tol=st.increment_tol, max_iterations=st.max_iterations,
            increment_norm=lambda dchi: np.linalg.norm((self._G_last @ dchi) * w))
        if not res.converged:
            return None, res
        return self._new_state(s0, dt, res.evaluation.data), res

    def _evaluate_projected(self, s0, z, dt, inputs):
        """Evaluate the full residual at ``z``; keep the part the basis sees (docstring)."""
        ev = self._evaluate(s0, z, dt, inputs)
        G = self.tangent_basis(z)
        self._G_last = G
        w = self.res_weights
        rho = G.T @ (ev.r / w)
        MG = self._M @ G
        seen = MG @ np.linalg.solve(G.T @ MG, rho)
        data = dict(ev.data)
        data['rho'] = rho
        data['G'] = G
        return Evaluation(r=w * seen, scale=ev.scale, data=data, at_floor=ev.at_floor,
                          floor=ev.floor)

    def _solve_projected(self, s0, ev, dt):
        """Return ``dchi`` of eq. 2.9 with the reduced tangent at ``ev``."""
        G = ev.data['G']
        KG = self._tangent(s0, ev, dt) @ G
        KG = np.asarray(KG) / self.res_weights[:, None]
        self.n_factorisations += 1
        return -np.linalg.solve(G.T @ KG, ev.data['rho'])

    def _predict_projected(self, s0, dt):
        """Return the full scheme's predictor with its increment projected on the basis."""
        x, R = self._predict(s0, dt)
        model = self.model
        full = np.zeros((model.n_nodes, 6))
        full[:, :3] = x - s0.x
        full[:, 3:] = log_so3(R @ np.swapaxes(s0.R, 1, 2))
        dz = full.ravel()[model.free_dofs]
        z0 = (s0.x, s0.R)
        G = self.tangent_basis(z0)
        MG = self._M @ G
        self._G_last = G
        return self._apply_reduced(z0, np.linalg.solve(G.T @ MG, MG.T @ dz), G)

    # -- what the node and the study read ----------------------------------------------------
    def reduced_coordinates(self, state):
        """Return the basis coordinates of ``state``, shape (m,) [kg^0.5 m].

        ``chi = Gamma^T M dq`` with ``dq`` the free-dof displacement of ``state`` from the
        configuration the basis was computed at (rotations by the logarithm of
        ``R R_ref^T``); in the ``body`` frame, ``dq`` is first turned back by the
        structure's rotation since then (``fit_rotation``). Zeros before the first step.
        """
        if self.basis is None:
            n = sum(count for _, count in self.reduced_settings.modes)
            return np.zeros(n + len(self.reduced_settings.derivatives))
        x_ref, R_ref = self._ref
        x, R = state.x, state.R
        if self.hub_frame:
            back = self.fit_rotation(x).T
            x = x[0] + (x - x[0]) @ back.T
            R = back @ R
        full = np.zeros((self.model.n_nodes, 6))
        full[:, :3] = x - x_ref
        full[:, 3:] = log_so3(R @ np.swapaxes(R_ref, 1, 2))
        return (self._M @ self.basis).T @ full.ravel()[self.model.free_dofs]

    def describe(self):
        """Return a one-line description of the basis (for ``/diagnostics`` and tables)."""
        rs = self.reduced_settings
        parts = [f'{kind} {count}' for kind, count in rs.modes if count]
        if rs.derivatives:
            parts.append(f'{len(rs.derivatives)} {rs.derivative_method} modal derivatives '
                         + ' '.join(f'd{r}/d{s}' for r, s in rs.derivatives))
        when = ('fixed basis of the initial state' if not rs.update_every
                else 'recomputed every step' if rs.update_every == 1
                else f'recomputed every {rs.update_every} steps')
        m = (self.basis.shape[1] if self.basis is not None
             else sum(c for _, c in rs.modes) + len(rs.derivatives))
        return (f'projected (seed Part I eq. 2.9): {m} vectors ({", ".join(parts)}), {when}, '
                f'{rs.frame} frame')
