"""Time integrators with one contract: ``step(state, dt, inputs) -> (state | None, report)``.

Three schemes, chosen by ``solver.scheme``:

``trapezoidal``
    The seed report's scheme (Part II eqs. 3.6 to 3.16): Newmark with beta = 1/4,
    gamma = 1/2, solved by Newton-Raphson, predictors 3.15 and 3.16, and the report's relative
    increment test (``solver.convergence: increment``, ``Lambda = solver.increment_tol``) or a
    residual test. Rotations use its Lie-group form (Simo & Vu-Quoc 1988): the material
    increment ``Theta = log(R_n^T R_n+1) = dt W_n + dt^2/4 (A_n + A_n+1)``. The equations
    hold at ``t_n+1``. Conserves momentum only to O(dt^2).

``midpoint``
    A momentum-conserving implicit midpoint scheme: ``x_n+1 - x_n = dt (v_n + v_n+1)/2``,
    ``M (v_n+1 - v_n)/dt + f_int = f_ext`` with the internal forces of averaged strains acting
    through the midpoint geometry (``dynamics.internal_forces_averaged``) and each node's spin
    balance written in spatial angular momentum, ``(R J W)_n+1 - (R J W)_n = dt m``. Linear
    and angular momentum are conserved to the Newton tolerance whenever no external load acts
    and no clamp offset is present; energy stays bounded where the trapezoidal rule blows up.

``generalized_alpha``
    Chung & Hulbert (1993), on the rotations after Arnold & Bruls (2007): the trapezoidal
    rule's structure with Newmark's beta, gamma on pseudo-accelerations ``a_bar``
    (``x_n+1 = x_n + dt v_n + dt^2 ((1/2 - beta) a_bar_n + beta a_bar_n+1)``, rotations on
    ``Theta`` alike) and the true accelerations from ``(1 - alpha_m) a_bar_n+1 + alpha_m
    a_bar_n = (1 - alpha_f) a_n+1 + alpha_f a_n``; the equations hold at ``t_n+1`` with the
    true ones. Parameters from ``solver.rho_inf`` (``newmark_parameters``); 1 is the
    trapezoidal rule. The state keeps ``a_bar`` (``State.pseudo``).

All schemes run as one compiled function per step (``compiled.path.CompiledPath``, which
calls ``compiled.step_kernels.newton_step``) when numba is installed, with the same formulas
and loop as the Python path here (``Stepper(compiled=False)`` or ``FLEX_DEPLOY_SIM_NO_JIT=1``
selects the latter).

A step whose Newton iteration fails is retried as 2, 4, ... substeps (``max_step_cuts``
halvings); if that fails too the step returns ``(None, report)`` and the caller raises.
The schedules' rates and accelerations enter at the instants where the equations hold, inside
each iteration (never sampled once per step).

``Stepper`` holds the step contract, the step cuts and the Python path's Newton pieces (the
residual, the tangent and its reuse, the update); the rest lives next to it: ``state`` (the
``State`` and ``StepReport`` values, ``initial_state``), ``schemes`` (the Newmark,
generalized-alpha and midpoint formulas), ``predictors`` (the Newton start),
``linear`` (the LU factorisation, the tangent's band) and ``compiled.path`` (the compiled
path). Their public names are importable from here too.
"""

from dataclasses import replace

import numpy as np

from flex_deploy_sim.fem import beam
from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem.rotations import exp_so3, log_so3, skew
from flex_deploy_sim.solver import predictors
from flex_deploy_sim.solver.compiled import step_kernels
from flex_deploy_sim.solver.compiled.path import CompiledPath, FAST_REASONS
from flex_deploy_sim.solver.linear import half_bandwidth, lu_solver
from flex_deploy_sim.solver.newton import Evaluation, FLOOR_REASON, newton_solve
from flex_deploy_sim.solver.schemes import (midpoint_update, newmark_parameters,
                                            newmark_update, tangent_coefficients)
from flex_deploy_sim.solver.state import _freeze, initial_state, State, StepReport

# Names other modules import from here (they live in the modules above).
__all__ = ['FAST_REASONS', 'half_bandwidth', 'initial_state', 'newmark_parameters',
           'newmark_update', 'State', 'Stepper', 'StepReport']

# The factorisation ``Stepper._factorise`` calls, looked up in this module at each call (so a
# test can wrap it here: test_fast_step.py).
_solve_dense_or_sparse = lu_solver


def residual_floor(model):
    """Return the round-off floor of the weighted residual's norm [N].

    The strains carry an error of order eps, so the internal forces one of eps * EA per node;
    a tolerance below it can never be met. (A floor a few times higher is caught by the
    Newton loop's stall rule.) Zero for a rigid model or one without elements. The iterate's
    own round-off is ``iterate_floor``.
    """
    if model.rigid or model.elements.size == 0:
        return 0.0
    c_max = float(np.max(np.asarray(model.ref.C_N)))
    return 16.0 * np.finfo(float).eps * c_max * np.sqrt(model.elements.shape[0])


def iterate_floor_weights(model):
    """Return ``(m_abs, j_abs)``, the model's weights in ``iterate_floor``.

    ``m_abs`` (P,) [kg]: per node, the column sum of the absolute translational mass matrix;
    ``j_abs`` [kg m^2]: the sum of the nodes' rotary inertia norms (Frobenius).
    """
    m_abs = np.asarray(abs(model.mass_nodes).sum(axis=0), dtype=float).ravel()
    j_abs = float(np.sum(np.linalg.norm(model.J_nodes, axis=(1, 2))))
    return m_abs, j_abs


def iterate_floor(weights, L, x, c_M):
    """Return the round-off floor the iterate itself sets on the weighted residual [N].

    The unknowns are known to their last bit only: a node at ``x_p`` to ``eps |x_p|``, a
    rotation to ``eps``. Through the step's inertia (``c_M = d a / d x``,
    ``tangent_coefficients``) that is a residual of up to ``eps c_M (sum_p m_p |x_p| +
    sum_p |J_p| / L)`` (moments weighted by 1/L, as the residual is) that no update can
    remove: an update below the last bit leaves the iterate as it was. It grows as 1/dt^2
    and with the distance from the origin of N (in orbit the centre of mass, not the hub),
    and it can exceed ``residual_tol`` times the force scale of a free-floating rigid model
    (its floor ``1e-9 M L / dt^2``) many times over: rigid orbit runs stalled at 1e-10
    without it (issue 12). An upper estimate (the stalls measured 8e-4 to 0.21 of it), so
    the Newton loop's stall rule uses it (``Evaluation.floor``) and the force scale does not.

    Args:
        weights: ``iterate_floor_weights(model)``.
        L: the characteristic length [m]; x: node positions (P, 3) [m];
        c_M: the inertia factor of the tangent [1/s^2].
    """
    m_abs, j_abs = weights
    r_abs = np.sqrt(np.einsum('pi,pi->p', x, x))
    return float(np.finfo(float).eps * c_M * (m_abs @ r_abs + j_abs / L))


def _dof_weights(model, rotation_weight):
    """Return per free dof: 1 for a translation, ``rotation_weight`` for a rotation."""
    scale = np.ones((model.n_nodes, 6))
    scale[:, 3:] = rotation_weight
    return scale.ravel()[model.free_dofs]


class Stepper:
    """Common machinery of the three schemes (see the module docstring).

    Args:
        model, settings: the ``Model`` and the scenario's ``SolverSettings``.
        compiled: run each step as one compiled function (``compiled.path``); None (the
            default) does so whenever numba is installed, False keeps the Python path.

    Attributes:
        scheme, end_point, newmark, predictor: the scheme, whether its equations hold at the
            step's end (not the midpoint), its ``newmark_parameters`` and the predictor
            (``auto`` resolved).
        rot_free, tr_free: per node (P,), whether its rotation / translation is unknown.
        L: the characteristic length [m]; res_weights, inc_weights: per free dof, the
            residual's and the increment's weights (moments / L, rotations * L).
        floor: the residual's round-off floor (``residual_floor``); floor_weights: the
            model's weights in the iterate's (``iterate_floor``).
        compiled: True when steps run on the compiled path (``compiled_path``).
        n_factorisations: tangent factorisations since the last ``reset``.
    """

    #: Whether the stepper solves for driven hinges' angles (``driven.DrivenStepper``).
    takes_driven_hinges = False

    def __init__(self, model, settings, compiled=None):
        if model.driven_hinges and not self.takes_driven_hinges:
            names = ', '.join(model.hinges[k].name for k in model.driven_hinges)
            raise ValueError(f'the hinges {names} are driven (not prescribed): step them with '
                             f'solver.driven.DrivenStepper (simulation.make_stepper does)')
        self.model = model
        self.settings = settings
        self.scheme = settings.scheme
        # The trapezoidal rule and generalized-alpha hold the equations at the step's end.
        self.end_point = self.scheme != 'midpoint'
        self.newmark = newmark_parameters(settings)
        self.predictor = settings.predictor
        if self.predictor == 'auto':
            self.predictor = 'report' if self.end_point else 'extrapolated'
        masters = model.is_master.copy()
        self.rot_free = masters.copy()
        if model.hub_rotation_prescribed:
            self.rot_free[0] = False
        self.tr_free = masters.copy()
        if model.hub_translation_fixed:
            self.tr_free[0] = False
        self.L = max(model.L_char, 1e-12)
        self.res_weights = _dof_weights(model, 1.0 / self.L)
        self.floor = residual_floor(model)
        self.floor_weights = iterate_floor_weights(model)
        self.inc_weights = _dof_weights(model, self.L)
        if compiled is None:
            compiled = step_kernels is not None
        if compiled and step_kernels is None:
            raise RuntimeError('compiled=True needs numba (and FLEX_DEPLOY_SIM_NO_JIT unset)')
        self.compiled = bool(compiled and model.n_free > 0)
        self.compiled_path = CompiledPath(self) if self.compiled else None
        self.reset()

    def reset(self):
        """Forget the kept tangent (``tangent_reuse``); call when the run restarts."""
        self._factor = None
        self._factor_dt = None
        self._factor_age = 0
        self._step_factor = None
        self.n_factorisations = 0
        if self.compiled_path is not None:
            self.compiled_path.reset()

    # -- master rates from master configuration -------------------------------------------
    def _master_rates(self, s0, x1, R1, dt, inputs, t1):
        model = self.model
        v = s0.v.copy()
        a = s0.a.copy()
        W = s0.W.copy()
        A = s0.A.copy()
        tr = self.tr_free
        rf = self.rot_free
        Theta = log_so3(np.swapaxes(s0.R[rf], 1, 2) @ R1[rf])
        pseudo = None
        if self.end_point:
            # Newmark on the pseudo-accelerations, the true ones from the
            # generalized-alpha relation (the trapezoidal rule: both the same).
            ab0, Ab0 = s0.pseudo if s0.pseudo is not None else (s0.a, s0.A)
            ab, Ab = ab0.copy(), Ab0.copy()
            ab[tr], v[tr], a[tr] = newmark_update(x1[tr] - s0.x[tr], s0.v[tr], ab0[tr],
                                                  s0.a[tr], dt, self.newmark)
            Ab[rf], W[rf], A[rf] = newmark_update(Theta, s0.W[rf], Ab0[rf], s0.A[rf], dt,
                                                  self.newmark)
            pseudo = (ab, Ab)
        else:
            v[tr], a[tr] = midpoint_update(x1[tr] - s0.x[tr], s0.v[tr], dt)
            W[rf], A[rf] = midpoint_update(Theta, s0.W[rf], dt)
        if model.hub_translation_fixed:
            v[0] = 0.0
            a[0] = 0.0
        if model.hub_rotation_prescribed:
            R1 = R1.copy()
            R1[0], W[0], A[0] = dyn.hub_prescribed(model, inputs, t1)
        return R1, v, W, a, A, pseudo

    # -- one Newton solve --------------------------------------------------------------------
    def _evaluate(self, s0, z, dt, inputs):
        model = self.model
        t1 = s0.t + dt
        x1m, R1m = z
        R1m, vm, Wm, am, Am, pseudo = self._master_rates(s0, x1m, R1m, dt, inputs, t1)
        maps = dyn.slave_maps(model, inputs, t1)
        x1, R1, v1, W1, a1, A1, arm1 = dyn.physical_kinematics(
            model, maps, x1m, R1m, vm, Wm, am, Am)
        if self.end_point:
            f_in, m_in = dyn.inertia_trapezoidal(model, R1, W1, a1, A1)
            f_int, m_int, _ = dyn.internal_forces(model, x1, R1)
            f_ext, m_ext = dyn.external_loads(model, t1, x1, R1, inputs)
            arm = arm1
            x_arm = x1
            strains1 = None
        else:
            f_in = model.mass_nodes @ (v1 - s0.v) / dt
            m_in = (dyn.spatial_angular_momentum(model, R1, W1)
                    - dyn.spatial_angular_momentum(model, s0.R, s0.W)) / dt
            f_int, m_int, strains1 = dyn.internal_forces_averaged(
                model, s0.strains, s0.x, s0.R, x1, R1)
            x_arm = 0.5 * (s0.x + x1)
            # The midpoint rotations matter to the applied loads only (frames B and S, the
            # rotary gravity gradient): skip them when there are none.
            sc = model.scenario
            R_mid = (dyn.mid_rotation(s0.R, R1)
                     if (sc.loads or sc.orbit or inputs.hub_wrench is not None) else R1)
            f_ext, m_ext = dyn.external_loads(model, s0.t + 0.5 * dt, x_arm, R_mid, inputs)
            arm0 = s0.x - s0.x[model.master]
            arm = 0.5 * (arm0 + arm1)
        r_x = f_in + f_int - f_ext
        r_m = m_in + m_int - m_ext
        parts = dyn.map_to_masters_many(model, np.stack([r_x, f_in, f_int, f_ext]),
                                        np.stack([r_m, m_in, m_int, m_ext]), arm)
        parts *= self.res_weights
        r = parts[0]
        scale, at_floor = self._residual_scale(parts, (f_in, f_int, f_ext),
                                               (m_in, m_int, m_ext), dt)
        c_M = tangent_coefficients(self.newmark, dt)[1]
        data = dict(x=x1, R=R1, v=v1, W=W1, a=a1, A=A1, arm=arm, r_x=r_x, r_m=r_m, m_in=m_in,
                    x_arm=x_arm, strains=strains1, R_master=R1m, pseudo=pseudo)
        return Evaluation(r=r, scale=float(scale), data=data, at_floor=at_floor,
                          floor=iterate_floor(self.floor_weights, self.L, x1, c_M))

    def _residual_scale(self, parts, forces, moments, dt):
        """Return ``(scale, at_floor)``: what the residual's norm is compared with, over tol.

        ``parts``: the weighted master residual and its inertia, internal and applied terms
        (4, n_free); ``forces``, ``moments``: those node terms (each (P, 3)). The scale is
        the largest term, but never lets the tolerance fall below round-off: that of the
        strains (``floor``) and that of summing the node terms (of total size ``phys``)
        onto the masters; ``at_floor`` says that round-off set it.
        """
        r = parts[0]
        terms = max(float(np.max(np.sqrt(np.sum(parts[1:] ** 2, axis=1)))),
                    1e-9 * self.model.total_mass * self.L / dt ** 2)
        tol = self.settings.residual_tol
        phys = np.sqrt(sum(np.sum(f * f) for f in forces)
                       + sum(np.sum(m * m) for m in moments) / self.L ** 2)
        roundoff = 4.0 * np.finfo(float).eps * np.sqrt(max(r.size, 1)) * phys
        scale = max(terms, (self.floor + roundoff) / tol)
        at_floor = bool((self.floor + roundoff) / tol > terms)
        return scale, at_floor

    def _solve(self, s0, z, ev, dt):
        """Solve with the kept tangent when ``tangent_reuse`` allows; return ``(dz, fresh)``.

        The kept tangent is rebuilt once a step (at the step's first solve) from the kept
        element tangents turned with their elements (``dynamics.turn_element_tangents``) and
        the inertia, load and clamp terms of the current iterate.
        """
        reuse = self.settings.tangent_reuse
        if (reuse and self._factor is not None and self._factor_dt == dt
                and self._factor_age <= reuse):
            if self._refresh:
                self._factor = self._factorise(s0, ev, dt, turned=True)
                self._refresh = False
            return -self._factor(ev.r), False
        self._refresh = False
        if self._step_factor is not None:
            return -self._step_factor(ev.r), False
        return self._solve_fresh(s0, z, ev, dt), True

    def _solve_fresh(self, s0, z, ev, dt):
        """Solve with a tangent built at ``ev`` (kept for later steps if reuse is on)."""
        factor = self._factorise(s0, ev, dt)
        self.n_factorisations += 1
        if self.settings.tangent_refresh == 'step':
            self._step_factor = factor
        if self.settings.tangent_reuse:
            self._factor, self._factor_dt, self._factor_age = factor, dt, 0
        return -factor(ev.r)

    def _factorise(self, s0, ev, dt, turned=False):
        """Build and factorise the reduced tangent at ``ev`` (``_tangent``); return its solver.

        The solver maps a weighted residual (n_free,) to ``K^-1 r``.
        """
        return _solve_dense_or_sparse(self._tangent(s0, ev, dt, turned))

    def _tangent(self, s0, ev, dt, turned=False):
        """Return the reduced tangent of the step equations at ``ev``, rows weighted.

        ``T^T K T`` over the free dofs (n_free, n_free), a dense array or a sparse CSC
        matrix, each row multiplied by its ``res_weights`` (as the residual is). The element
        tangents are built afresh or, with ``turned``, the kept ones turned
        (``_element_tangents``).
        """
        K, T = self._physical_tangent(s0, ev, dt, turned)
        K_red = T.T @ K @ T
        # Rows carry res_weights: scale the matrix the same way.
        w = self.res_weights
        if isinstance(K_red, np.ndarray):
            return w[:, None] * K_red
        return K_red.multiply(w[:, None]).tocsc()

    def _physical_tangent(self, s0, ev, dt, turned=False):
        """Return ``(K, T)``: the physical tangent (6P, 6P) at ``ev`` and the map T.

        ``dynamics.physical_tangent`` with the scheme's coefficients, the element tangents
        (``_element_tangents``) and rotational blocks, and ``dynamics.map_matrix`` (6P,
        n_free) at the iterate's lever arms.
        """
        model = self.model
        d = ev.data
        newmark = self.newmark if self.end_point else None
        c_K, c_M, c_V, c_arm = tangent_coefficients(newmark, dt)
        # The midpoint scheme passes its element tangents and rotational blocks in below, so
        # the configuration argument of physical_tangent is not used for them there.
        xK = d['x'] if self.end_point else d['x_arm']
        t_K = s0.t + (dt if self.end_point else 0.5 * dt)
        K = dyn.physical_tangent(model, xK, d['R'], c_K, c_M, t=t_K, r_x=d['r_x'],
                                 arm=d['arm'], c_arm=c_arm,
                                 K_e=self._element_tangents(s0, d, turned),
                                 rot_blocks=self._rotation_blocks(d, dt, c_M, c_V))
        return K, dyn.map_matrix(model, d['arm'])

    def _element_tangents(self, s0, d, turned):
        """Return the element tangents (n_el, 18, 18) at the iterate ``d``, or None (rigid).

        Built afresh (``solver.element_tangent``: closed form or differenced; kept when
        ``tangent_reuse`` is on), or with ``turned`` the kept ones turned with their elements.
        """
        model = self.model
        el = model.elements
        if model.rigid or not el.size:
            return None
        if turned:
            return dyn.turn_element_tangents(self._kept_K_e, *self._kept_R,
                                             *self._element_turns(s0, d['R']))
        closed = self.settings.element_tangent == 'closed_form'
        if self.end_point:
            fn = beam.closed_form_tangent if closed else beam.tangent
            K_e = fn(model.ref, d['x'][el], d['R'][el])
        else:
            fn = dyn.closed_form_averaged_tangent if closed else dyn.averaged_tangent
            K_e = fn(model, s0.strains, s0.x, s0.R, d['x'], d['R'])
        if self.settings.tangent_reuse:
            self._kept_K_e = K_e
            self._kept_R = self._element_turns(s0, d['R'])
        return K_e

    def _rotation_blocks(self, d, dt, c_M, c_V):
        """Return each node's rotational inertia block of the tangent (P, 3, 3).

        End-point schemes: d/dth [R (J A + W x J W)], with dA = c_M dTheta, dW = c_V dTheta,
        dTheta ~ R^T dth (right perturbation). Midpoint: d/dth [(R J W)_n+1 / dt] with
        dW = 2/dt dTheta.
        """
        R1, W1 = d['R'], d['W']
        J = self.model.J_nodes
        Rt = np.swapaxes(R1, 1, 2)
        if self.end_point:
            JW = np.einsum('pij,pj->pi', J, W1)
            gyro = skew(W1) @ J - skew(JW)
            return (-skew(d['m_in']) + R1 @ (c_M * J + c_V * gyro) @ Rt)
        return (-skew(dyn.spatial_angular_momentum(self.model, R1, W1)) / dt
                + R1 @ (c_M * J) @ Rt)

    def _element_turns(self, s0, R1):
        """Return each element's middle-node rotation at the end and at the midpoint.

        (``dynamics.turn_element_tangents``; for the trapezoidal rule both are the end's.)
        """
        p = self.model.elements[:, 1]
        R_end = R1[p]
        if self.end_point:
            return R_end, R_end
        return R_end, dyn.mid_rotation(s0.R[p], R_end)

    def _apply(self, z, dz):
        model = self.model
        full = np.zeros(model.n_nodes * 6)
        full[model.free_dofs] = dz
        full = full.reshape(-1, 6)
        x, R = z
        x = x + full[:, :3]
        R = exp_so3(full[:, 3:]) @ R
        return (x, R)

    def _predict(self, s0, dt):
        """Return the Newton start ``(x, R)`` of the step (``predictors.predict``)."""
        return predictors.predict(self.predictor, self.end_point, s0, dt,
                                  self.model.hub_translation_fixed)

    def _extrapolation(self, s0, dt):
        """Return ``(c, a_prev, A_prev)`` of the extrapolated predictor (``predictors``)."""
        return predictors.extrapolation(self.end_point, s0, dt)

    def _distance(self, s0, z):
        x, R = z
        dx = (x - s0.x)[self.tr_free]
        dth = log_so3(np.swapaxes(s0.R[self.rot_free], 1, 2) @ R[self.rot_free]) * self.L
        return np.sqrt(np.sum(dx ** 2) + np.sum(dth ** 2))

    def _try(self, s0, dt, inputs):
        """Return ``(State | None, NewtonResult)`` of one Newton solve over ``dt``."""
        if self.compiled:
            return self.compiled_path.try_step(s0, dt, inputs)
        st = self.settings
        self._refresh = True
        self._step_factor = None
        res = newton_solve(
            evaluate=lambda z: self._evaluate(s0, z, dt, inputs),
            solve=lambda z, ev: self._solve(s0, z, ev, dt),
            solve_fresh=lambda z, ev: self._solve_fresh(s0, z, ev, dt),
            apply=self._apply,
            distance=lambda z: self._distance(s0, z),
            z0=self._predict(s0, dt),
            test=st.convergence, residual_tol=st.residual_tol,
            increment_tol=st.increment_tol, max_iterations=st.max_iterations,
            increment_norm=lambda dz: np.linalg.norm(dz * self.inc_weights))
        if not res.converged:
            self._factor = None
            return None, res
        self._factor_age += 1
        return self._new_state(s0, dt, res.evaluation.data), res

    def _new_state(self, s0, dt, d):
        """Return the ``State`` at the step's end (the Python path)."""
        model = self.model
        strains = d['strains']
        if strains is None:
            strains = dyn.element_strains(model, d['x'], d['R'])
        turn = float(log_so3(s0.R[0].T @ d['R'][0]) @ model.deploy_axis_B)
        hub_angle = s0.hub_angle + turn
        s = State(t=s0.t + dt, x=d['x'], R=d['R'], v=d['v'], W=d['W'], a=d['a'], A=d['A'],
                  strains=strains, hub_angle=hub_angle, reaction_x=d['r_x'],
                  reaction_m=d['r_m'], arm_origin=d['x_arm'], step_index=s0.step_index + 1,
                  dt_last=dt, previous=(s0.dt_last, s0.a, s0.A),
                  pseudo=d['pseudo'] if self.scheme == 'generalized_alpha' else None)
        _freeze(s.x, s.R, s.v, s.W, s.a, s.A, s.reaction_x, s.reaction_m, s.arm_origin,
                *(s.pseudo or ()))
        return s

    def step(self, state, dt, inputs):
        """Advance ``state`` by ``dt`` [s]; return ``(new_state, StepReport)``.

        ``new_state`` is None when the step failed after ``max_step_cuts`` halvings.
        """
        s_new, res = self._try(state, dt, inputs)
        if s_new is not None:
            return s_new, StepReport(True, state.t, dt, res.iterations, 0,
                                     (res.residual_norms,), at_floor=res.reason == FLOOR_REASON)
        total_it = res.iterations
        hist = [res.residual_norms]
        reason = res.reason
        for level in range(1, self.settings.max_step_cuts + 1):
            n_sub = 2 ** level
            h = dt / n_sub
            s = state
            ok = True
            hist = []
            at_floor = False
            for _ in range(n_sub):
                s_new, res = self._try(s, h, inputs)
                total_it += res.iterations
                hist.append(res.residual_norms)
                if s_new is None:
                    ok = False
                    reason = res.reason
                    break
                at_floor = at_floor or res.reason == FLOOR_REASON
                s = s_new
            if ok:
                if level:
                    # One step of dt, whatever the substeps: its count, and its end time
                    # ``state.t + dt`` rather than the sum of the substeps' ``h``.
                    s = replace(s, step_index=state.step_index + 1, t=state.t + dt)
                return s, StepReport(True, state.t, dt, total_it, level, tuple(hist),
                                     at_floor=at_floor)
        return None, StepReport(False, state.t, dt, total_it, self.settings.max_step_cuts,
                                tuple(hist), reason)
