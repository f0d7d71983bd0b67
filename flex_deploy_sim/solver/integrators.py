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

All schemes run as one compiled function per step (``_step_kernels.newton_step``) when
numba is installed, with the same formulas and loop as the Python path here
(``Stepper(compiled=False)`` or ``FLEX_DEPLOY_SIM_NO_JIT=1`` selects the latter).

A step whose Newton iteration fails is retried as 2, 4, ... substeps (``max_step_cuts``
halvings); if that fails too the step returns ``(None, report)`` and the caller raises.
The schedules' rates and accelerations enter at the instants where the equations hold, inside
each iteration (never sampled once per step).
"""

from dataclasses import dataclass, fields, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from flex_deploy_sim.fem import beam
from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem.rotations import exp_so3, log_so3, skew
from flex_deploy_sim.solver.compiled import step_kernels
from flex_deploy_sim.solver.compiled.compiled_model import CompiledModel
from flex_deploy_sim.solver.newton import Evaluation, newton_solve, NewtonResult


@dataclass(frozen=True)
class State:
    """The state at one instant; replaced, never mutated.

    Attributes:
        t: time [s].
        x, R, v, W, a, A: node arrays (P, 3) / (P, 3, 3), see ``dynamics``.
        strains: element strains at ``t`` (``beam.Strains``; after a compiled step only its
            ``Gamma`` and ``K`` are kept) or None for the rigid model.
        hub_angle: unwrapped rotation of node 0 about the deployment axis since t = 0 [rad].
        reaction_x, reaction_m: physical node residuals of the converged step (P, 3) [N, N m]
            (inertia + internal - applied): on a slave node, the force the constraint applies.
        arm_origin: node positions (P, 3) [m] at which those residuals act.
        step_index: number of steps taken since the initial state.
        dt_last: the step that led here [s] (0 for an initial state).
        previous: ``(dt_last, a, A)`` of the state that step started from, or None for an
            initial state: the ``extrapolated`` predictor's acceleration history.
        pseudo: ``(a_bar, A_bar)``, the pseudo-accelerations (P, 3) of the
            generalized-alpha scheme (its Newmark update's accelerations, which lag the
            true ones ``a``, ``A``), or None: equal to ``a``, ``A`` (the other schemes, and
            any initial state).
    """

    t: float
    x: np.ndarray
    R: np.ndarray
    v: np.ndarray
    W: np.ndarray
    a: np.ndarray
    A: np.ndarray
    strains: object
    hub_angle: float
    reaction_x: np.ndarray
    reaction_m: np.ndarray
    arm_origin: np.ndarray
    step_index: int = 0
    dt_last: float = 0.0
    previous: object = None
    pseudo: object = None

    @classmethod
    def of_fields(cls, **values):
        """Return the State of every field given by name, as ``State(**values)``.

        Why: the frozen dataclass's ``__init__`` sets each of the 15 fields through
        ``object.__setattr__`` (3.2 us here, once per step); this fills the instance's
        ``__dict__`` at once (0.9 us). Every field must be given (checked).
        """
        if values.keys() != _STATE_FIELDS:
            raise TypeError(f'State.of_fields needs exactly the fields; missing '
                            f'{sorted(_STATE_FIELDS - values.keys())}, unknown '
                            f'{sorted(values.keys() - _STATE_FIELDS)}')
        s = object.__new__(cls)
        s.__dict__.update(values)
        return s


_STATE_FIELDS = frozenset(f.name for f in fields(State))


@dataclass(frozen=True)
class StepReport:
    """What one ``step`` call did.

    Attributes:
        converged: True when the returned state is valid.
        t: the time the step started from [s]; dt: the step requested [s].
        iterations: Newton iterations summed over substeps.
        step_cuts: number of halvings used (0 = the step went through at once).
        residual_norms: residual history of the last attempt of every substep.
        reason: a short explanation when not converged.
    """

    converged: bool
    t: float
    dt: float
    iterations: int
    step_cuts: int
    residual_norms: tuple
    reason: str = ''


def _freeze(*arrays):
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.setflags(write=False)


def _solve_dense_or_sparse(K):
    """Factorise ``K`` (dense LU for a dense array, sparse LU otherwise); return its solver."""
    if isinstance(K, np.ndarray):
        lu = sla.lu_factor(K, check_finite=False)
        return lambda r: sla.lu_solve(lu, r, check_finite=False)
    lu = spla.splu(K.tocsc())
    return lu.solve


# The texts of the compiled step's reason codes (``_step_kernels``), as ``newton`` words them.
FAST_REASONS = ('residual below tolerance', 'residual at the round-off floor',
                'increment below Lambda', 'non-finite residual', 'non-finite increment',
                'no convergence in {} iterations')

_FRAME_CODES = {'N': 0, 'B': 1, 'S': 2}


def half_bandwidth(model):
    """Return the half-bandwidth of the reduced tangent (its rows and columns: free dofs).

    An element couples the dofs of its nodes' masters; a node's own block, its master's.
    """
    P = model.n_nodes
    index = -np.ones(6 * P, dtype=np.int64)
    index[model.free_dofs] = np.arange(model.free_dofs.size)
    index = index.reshape(P, 6)
    kl = 0
    groups = [[int(model.master[p])] for p in range(P)]
    groups += [[int(model.master[p]) for p in e] for e in model.elements]
    for g in groups:
        dofs = index[g].ravel()
        dofs = dofs[dofs >= 0]
        if dofs.size:
            kl = max(kl, int(dofs.max() - dofs.min()))
    return kl, index


class Stepper:
    """Common machinery of the three schemes (see the module docstring).

    Args:
        model, settings: the ``Model`` and the scenario's ``SolverSettings``.
        compiled: run each step as one compiled function (``_step_kernels``); None (the
            default) does so whenever numba is installed, False keeps the Python path.
    """

    def __init__(self, model, settings, compiled=None):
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
        dof_scale = np.ones((model.n_nodes, 6))
        dof_scale[:, 3:] = 1.0 / self.L
        self.res_weights = dof_scale.ravel()[model.free_dofs]
        # Round-off floor of the residual: the strains carry an error of order eps, so the
        # internal forces one of eps * EA per node; a tolerance below it can never be met.
        # (A floor a few times higher is caught by the Newton loop's stall rule.)
        if model.rigid or model.elements.size == 0:
            self.floor = 0.0
        else:
            c_max = float(np.max(np.asarray(model.ref.C_N)))
            self.floor = 16.0 * np.finfo(float).eps * c_max * np.sqrt(model.elements.shape[0])
        inc_scale = np.ones((model.n_nodes, 6))
        inc_scale[:, 3:] = self.L
        self.inc_weights = inc_scale.ravel()[model.free_dofs]
        if compiled is None:
            compiled = step_kernels is not None
        if compiled and step_kernels is None:
            raise RuntimeError('compiled=True needs numba (and FLEX_DEPLOY_SIM_NO_JIT unset)')
        self.compiled = bool(compiled and model.n_free > 0)
        if self.compiled:
            self._mc = self._compiled_model()
            self._mc_fields = tuple(self._mc)
            self._hist = np.zeros(self._mc.max_iterations + 2)
            self._no_scales = np.zeros(0)
            self._no_strains = _no_strains(self._mc)
        self.reset()

    def _compiled_model(self):
        """Return the ``CompiledModel`` of this stepper's model and settings."""
        model = self.model
        sc = model.scenario
        st = self.settings
        ref = model.ref
        kl, index = half_bandwidth(model)
        n_el = model.elements.shape[0]
        if n_el:
            M_e = beam.mass_matrix(ref)
            wj = ref.weights[None, :] * ref.jac
            C_N = np.broadcast_to(ref.C_N, (n_el, 3))
            C_M = np.broadcast_to(ref.C_M, (n_el, 3))
            hx = beam.FD_STEP_TRANSLATION * ref.length
            N, dN, G0, K0 = ref.N, ref.dN_ds, ref.Gamma0, ref.K0
        else:
            M_e = np.zeros((0, 3, 3))
            wj = np.zeros((0, 2))
            C_N = C_M = np.zeros((0, 3))
            hx = np.zeros(0)
            N, dN, G0, K0 = np.zeros((2, 3)), np.zeros((0, 2, 3)), np.zeros((0, 2, 3)), \
                np.zeros((0, 2, 3))
        loads = sc.loads
        orbit = sc.orbit
        hinges = model.hinges

        def c(a, dtype=None):
            # A fresh writable C array: the compiled step is typed by layout and flags.
            return np.array(a, dtype=dtype, order='C')

        return CompiledModel(
            scheme=('trapezoidal', 'midpoint', 'generalized_alpha').index(st.scheme),
            elements=c(model.elements, dtype=np.int64), master=c(model.master, dtype=np.int64),
            dof_index=index, res_weights=c(self.res_weights), inc_weights=c(self.inc_weights),
            tr_free=c(self.tr_free), rot_free=c(self.rot_free), M_e=c(M_e, dtype=float),
            hub_mass=float(sc.hub.mass) if model.has_hub else 0.0,
            J_nodes=c(model.J_nodes, dtype=float), N=c(N, dtype=float), dN_ds=c(dN),
            Gamma0=c(G0), K0=c(K0), C_N=c(C_N, dtype=float), C_M=c(C_M, dtype=float),
            wj=c(wj), hx=c(hx, dtype=float), hth=float(beam.FD_STEP_ROTATION),
            elastic=bool(not model.rigid and n_el > 0), has_loads=bool(loads),
            gg=bool(orbit is not None and orbit.gravity_gradient),
            mean_motion=float(orbit.mean_motion) if orbit is not None else 0.0,
            load_node=np.array([dyn._load_node(model, ld) for ld in loads], dtype=np.int64),
            load_frame=np.array([_FRAME_CODES[ld.frame] for ld in loads], dtype=np.int64),
            load_force=np.array([ld.force for ld in loads], dtype=float).reshape(-1, 3),
            load_moment=np.array([ld.moment for ld in loads], dtype=float).reshape(-1, 3),
            L=float(self.L), total_mass=float(model.total_mass), floor=float(self.floor),
            residual_tol=float(st.residual_tol), increment_tol=float(st.increment_tol),
            increment_test=st.convergence == 'increment',
            max_iterations=int(st.max_iterations),
            predictor=('constant', 'report', 'second_order', 'extrapolated').index(
                self.predictor),
            tangent_reuse=int(st.tangent_reuse), hub_fixed=bool(model.hub_translation_fixed),
            hub_prescribed=bool(model.hub_rotation_prescribed), kl=int(kl),
            rigid=bool(model.rigid), d_static=c(model.d_static, dtype=float),
            Q_static=c(model.Q_static, dtype=float),
            hinge_root=np.array([h.outer_root for h in hinges], dtype=np.int64),
            hinge_axis=np.array([h.axis_S for h in hinges], dtype=float).reshape(-1, 3),
            hinge_offset=np.array([h.offset for h in hinges], dtype=float),
            bar_start=np.array([b[0] for b in model.bar_nodes], dtype=np.int64),
            bar_count=np.array([b.size for b in model.bar_nodes], dtype=np.int64),
            bar_lengths=c(model.bar_lengths, dtype=float),
            dcm_first=c(model.bar_dcm_first, dtype=float),
            root_point=c(model.bar_root_point, dtype=float),
            hub_R0=c(model.R0[0], dtype=float), hub_axis=c(model.hub_axis_B, dtype=float),
            deploy_axis=c(model.deploy_axis_B, dtype=float),
            elem_red=c(index[model.master[model.elements]].reshape(n_el, 18), dtype=np.int64),
            elem_direct=c(self._direct_elements(), dtype=bool),
            closed_form=st.element_tangent == 'closed_form',
            once_per_step=st.tangent_refresh == 'step',
            newmark=tuple(float(c) for c in (self.newmark or (0.25, 0.5, 0.0, 0.0))))

    def _direct_elements(self):
        """Per element: True when the map T is the identity on its nodes' masters."""
        model = self.model
        if model.rigid:
            return np.zeros(model.elements.shape[0], dtype=bool)
        no_arm = np.all(model.d_static == 0.0, axis=1)
        return np.all(no_arm[model.elements], axis=1)

    def reset(self):
        """Forget the kept tangent (``tangent_reuse``); call when the run restarts."""
        self._factor = None
        self._factor_dt = None
        self._factor_age = 0
        self._step_factor = None
        self.n_factorisations = 0
        if self.compiled:
            n, kl = self.model.n_free, self._mc.kl
            n_el = self._mc.elements.shape[0]
            self._kept = (np.zeros((n, 3 * kl + 1)), np.zeros((n, kl)),
                          np.zeros((2, n), dtype=np.int64), np.zeros((n_el, 18, 18)),
                          np.zeros((2, n_el, 3, 3)))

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
            v[tr] = 2.0 / dt * (x1[tr] - s0.x[tr]) - s0.v[tr]
            a[tr] = (v[tr] - s0.v[tr]) / dt
            W[rf] = 2.0 / dt * Theta - s0.W[rf]
            A[rf] = (W[rf] - s0.W[rf]) / dt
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
            f_ext, m_ext = dyn.external_loads(model, t1, x1, R1)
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
            R_mid = dyn.mid_rotation(s0.R, R1) if (sc.loads or sc.orbit) else R1
            f_ext, m_ext = dyn.external_loads(model, s0.t + 0.5 * dt, x_arm, R_mid)
            arm0 = s0.x - s0.x[model.master]
            arm = 0.5 * (arm0 + arm1)
        r_x = f_in + f_int - f_ext
        r_m = m_in + m_int - m_ext
        parts = dyn.map_to_masters_many(model, np.stack([r_x, f_in, f_int, f_ext]),
                                        np.stack([r_m, m_in, m_int, m_ext]), arm)
        parts *= self.res_weights
        r = parts[0]
        terms = max(float(np.max(np.sqrt(np.sum(parts[1:] ** 2, axis=1)))),
                    1e-9 * model.total_mass * self.L / dt ** 2)
        # The residual is compared with tol * scale; the scale never lets the tolerance fall
        # below round-off: that of the strains (self.floor) and that of summing the node
        # terms (of total size `phys`) onto the masters.
        tol = self.settings.residual_tol
        phys = np.sqrt(sum(np.sum(f * f) for f in (f_in, f_int, f_ext))
                       + sum(np.sum(m * m) for m in (m_in, m_int, m_ext)) / self.L ** 2)
        roundoff = 4.0 * np.finfo(float).eps * np.sqrt(max(r.size, 1)) * phys
        scale = max(terms, (self.floor + roundoff) / tol)
        at_floor = bool((self.floor + roundoff) / tol > terms)
        data = dict(x=x1, R=R1, v=v1, W=W1, a=a1, A=A1, arm=arm, r_x=r_x, r_m=r_m, m_in=m_in,
                    x_arm=x_arm, strains=strains1, R_master=R1m, pseudo=pseudo)
        return Evaluation(r=r, scale=float(scale), data=data, at_floor=at_floor)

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
        """Build and factorise the reduced tangent of the step equations at ``ev``.

        The element tangents are built afresh (``solver.element_tangent``: closed form or
        differenced; kept when ``tangent_reuse`` is on), or with ``turned`` the kept ones
        are turned with their elements.
        """
        model = self.model
        d = ev.data
        if self.end_point:
            beta, gamma, alpha_m, alpha_f = self.newmark
            # d a / d x and d v / d x (the trapezoidal rule: 4/dt^2 and 2/dt).
            c_M = (1.0 - alpha_m) / ((1.0 - alpha_f) * beta * dt * dt)
            c_V = gamma / (beta * dt)
            c_K, c_arm = 1.0, 1.0
            xK, RK = d['x'], d['R']
        else:
            c_K, c_M, c_arm = 0.5, 2.0 / dt ** 2, 0.5
            # The element tangents and rotational blocks are passed in below, so the
            # configuration argument of physical_tangent is not used for them here.
            xK, RK = d['x_arm'], d['R']
        t_K = s0.t + (dt if self.end_point else 0.5 * dt)
        R1, W1 = d['R'], d['W']
        J = model.J_nodes
        JW = np.einsum('pij,pj->pi', J, W1)
        Rt = np.swapaxes(R1, 1, 2)
        el = model.elements
        K_e = None
        if model.rigid or not el.size:
            pass
        elif turned:
            K_e = dyn.turn_element_tangents(self._kept_K_e, *self._kept_R,
                                            *self._element_turns(s0, d['R']))
        else:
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
        if self.end_point:
            # d/dth [R (J A + W x J W)], with dA = c_M dTheta, dW = c_V dTheta,
            # dTheta ~ R^T dth (right perturbation).
            gyro = skew(W1) @ J - skew(JW)
            rot = (-skew(d['m_in']) + R1 @ (c_M * J + c_V * gyro) @ Rt)
        else:
            # d/dth [(R J W)_n+1 / dt] with dW = 2/dt dTheta.
            rot = (-skew(dyn.spatial_angular_momentum(model, R1, W1)) / dt
                   + R1 @ (c_M * J) @ Rt)
        K = dyn.physical_tangent(model, xK, RK, c_K, c_M, t=t_K, r_x=d['r_x'], arm=d['arm'],
                                 c_arm=c_arm, K_e=K_e, rot_blocks=rot)
        T = dyn.map_matrix(model, d['arm'])
        K_red = T.T @ K @ T
        # Rows carry res_weights: scale the matrix the same way.
        w = self.res_weights
        if isinstance(K_red, np.ndarray):
            K_red = w[:, None] * K_red
        else:
            K_red = K_red.multiply(w[:, None]).tocsc()
        return _solve_dense_or_sparse(K_red)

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
        if self.predictor == 'constant':
            return (s0.x.copy(), s0.R.copy())
        if self.predictor == 'extrapolated':
            c, a_prev, A_prev = self._extrapolation(s0, dt)
            a_new = s0.a + c * (s0.a - a_prev)
            A_new = s0.A + c * (s0.A - A_prev)
            if self.end_point:
                a_step = 0.5 * (s0.a + a_new)
                A_step = 0.5 * (s0.A + A_new)
            else:
                a_step, A_step = a_new, A_new
            x = s0.x + dt * s0.v + 0.5 * dt ** 2 * a_step
            R = s0.R @ exp_so3(dt * s0.W + 0.5 * dt ** 2 * A_step)
        else:
            c = 0.25 if self.predictor == 'report' else 0.5
            x = s0.x + dt * s0.v + c * dt ** 2 * s0.a
            R = s0.R @ exp_so3(dt * s0.W + c * dt ** 2 * s0.A)
        if self.model.hub_translation_fixed:
            x[0] = s0.x[0]
        return (x, R)

    def _extrapolation(self, s0, dt):
        """Return ``(c, a_prev, A_prev)``: the new acceleration is ``a + c (a - a_prev)``.

        Linear through the last two steps' accelerations, at the instants where they
        hold: the end of a step for the trapezoidal rule (``c = dt / dt_n``), its middle
        for the midpoint scheme (``c = (dt_n + dt) / (dt_n + dt_n-1)``). ``c = 0`` (the
        second-order predictor) until two steps have been taken.
        """
        prev = s0.previous
        if prev is None or prev[0] <= 0.0 or s0.dt_last <= 0.0:
            return 0.0, s0.a, s0.A
        if self.end_point:
            c = dt / s0.dt_last
        else:
            c = (s0.dt_last + dt) / (s0.dt_last + prev[0])
        return c, prev[1], prev[2]

    def _distance(self, s0, z):
        x, R = z
        dx = (x - s0.x)[self.tr_free]
        dth = log_so3(np.swapaxes(s0.R[self.rot_free], 1, 2) @ R[self.rot_free]) * self.L
        return np.sqrt(np.sum(dx ** 2) + np.sum(dth ** 2))

    def _try_compiled(self, s0, dt, inputs):
        """``_try`` as one compiled function (``_step_kernels.newton_step``)."""
        model = self.model
        mc = self._mc
        sc = model.scenario
        t1 = s0.t + dt
        t_eval = t1 if mc.scheme != 1 else s0.t + 0.5 * dt
        th, th_d, th_dd = inputs.hinge_motion(t1)
        if model.hub_rotation_prescribed:
            hub_motion = np.array(inputs.hub_schedule.evaluate(t1), dtype=float)
        else:
            hub_motion = _ZERO3
        if sc.loads:
            scales = np.array([ld.time_function.evaluate(t_eval)[0] for ld in sc.loads],
                              dtype=float)
        else:
            scales = self._no_scales
        e_R = dyn.radial_direction(sc.orbit, t_eval) if mc.gg else _ZERO3
        strains = s0.strains
        if strains is None:
            strains = self._no_strains
        ab0, Ab0 = s0.pseudo if s0.pseudo is not None else (s0.a, s0.A)
        state0 = (s0.x, s0.R, s0.v, s0.W, s0.a, s0.A, strains.Gamma, strains.K, ab0, Ab0)
        if self.predictor == 'extrapolated':
            c_ex, a_prev, A_prev = self._extrapolation(s0, dt)
        else:
            c_ex, a_prev, A_prev = 0.0, s0.a, s0.A
        step = (float(dt), float(t_eval), th, th_d, th_dd, hub_motion, scales, e_R,
                float(c_ex), a_prev, A_prev)
        reuse = self.settings.tangent_reuse
        use_kept = bool(reuse and self._factor is not None and self._factor_dt == dt
                        and self._factor_age <= reuse)
        hist = self._hist
        code, its, n_fresh, turn, nodes, R1, G1, K1 = step_kernels.newton_step_packed(
            self._mc_fields, state0, step, self._kept, use_kept, hist)
        self.n_factorisations += n_fresh
        if reuse and n_fresh:
            # The compiled step keeps its factor in self._kept (band, multipliers, pivots).
            self._factor, self._factor_dt, self._factor_age = self._kept, dt, 0
        n_hist = its if code == step_kernels.FAIL_NONFINITE_INCREMENT else its + 1
        reason = FAST_REASONS[code].format(mc.max_iterations)
        converged = code <= step_kernels.CONVERGED_INCREMENT
        res = NewtonResult(None, None, converged, int(its), tuple(hist[:n_hist].tolist()), (),
                           reason)
        if not converged:
            self._factor = None
            return None, res
        self._factor_age += 1
        strains = beam.Strains(G1, K1, None, None) if mc.elastic else None
        # The node vectors are views of one array: freezing it freezes them all.
        nodes.setflags(write=False)
        R1.setflags(write=False)
        x1, v1, W1, a1, A1, r_x, r_m, x_arm, ab1, Ab1 = nodes
        pseudo = (ab1, Ab1) if mc.scheme == 2 else None
        return State.of_fields(
            t=s0.t + dt, x=x1, R=R1, v=v1, W=W1, a=a1, A=A1, strains=strains,
            hub_angle=s0.hub_angle + turn, reaction_x=r_x, reaction_m=r_m, arm_origin=x_arm,
            step_index=s0.step_index + 1, dt_last=dt, previous=(s0.dt_last, s0.a, s0.A),
            pseudo=pseudo), res

    def _try(self, s0, dt, inputs):
        if self.compiled:
            return self._try_compiled(s0, dt, inputs)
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
                                     (res.residual_norms,))
        total_it = res.iterations
        hist = [res.residual_norms]
        reason = res.reason
        for level in range(1, self.settings.max_step_cuts + 1):
            n_sub = 2 ** level
            h = dt / n_sub
            s = state
            ok = True
            hist = []
            for _ in range(n_sub):
                s_new, res = self._try(s, h, inputs)
                total_it += res.iterations
                hist.append(res.residual_norms)
                if s_new is None:
                    ok = False
                    reason = res.reason
                    break
                s = s_new
            if ok:
                if level:
                    s = replace(s, step_index=state.step_index + 1)
                return s, StepReport(True, state.t, dt, total_it, level, tuple(hist))
        return None, StepReport(False, state.t, dt, total_it, self.settings.max_step_cuts,
                                tuple(hist), reason)


_ZERO3 = np.zeros(3)


def newmark_update(dq, v0, ab0, a0, dt, newmark):
    """Return ``(a_bar_1, v_1, a_1)`` of the end-point schemes from the increment ``dq``.

    Newmark on the pseudo-accelerations, ``dq = dt v_0 + dt^2 ((1/2 - beta) a_bar_0 +
    beta a_bar_1)``, ``v_1 = v_0 + dt ((1 - gamma) a_bar_0 + gamma a_bar_1)``, and the true
    accelerations from ``(1 - alpha_m) a_bar_1 + alpha_m a_bar_0 = (1 - alpha_f) a_1 +
    alpha_f a_0`` (the trapezoidal rule: ``a_bar = a``). ``dq``: ``x_1 - x_0`` or the
    rotation increment ``Theta``; ``newmark``: ``newmark_parameters``.
    """
    beta, gamma, alpha_m, alpha_f = newmark
    ab1 = (dq - dt * v0 - (0.5 - beta) * dt * dt * ab0) / (beta * dt * dt)
    v1 = v0 + dt * ((1.0 - gamma) * ab0 + gamma * ab1)
    a1 = ((1.0 - alpha_m) * ab1 + alpha_m * ab0 - alpha_f * a0) / (1.0 - alpha_f)
    return ab1, v1, a1


def newmark_parameters(settings):
    """Return ``(beta, gamma, alpha_m, alpha_f)`` of the end-point schemes.

    The trapezoidal rule: Newmark ``beta = 1/4``, ``gamma = 1/2``, no alphas. The
    generalized-alpha scheme (Chung & Hulbert 1993, on the Lie group after Arnold & Bruls
    2007), from the spectral radius at infinite frequency ``rho = solver.rho_inf``:
    ``alpha_m = (2 rho - 1) / (rho + 1)``, ``alpha_f = rho / (rho + 1)``, ``gamma = 1/2 +
    alpha_f - alpha_m``, ``beta = (gamma + 1/2)^2 / 4`` (second order, unconditionally
    stable for linear problems; rho = 1 is the trapezoidal rule). None for the midpoint
    scheme.
    """
    if settings.scheme == 'trapezoidal':
        return (0.25, 0.5, 0.0, 0.0)
    if settings.scheme != 'generalized_alpha':
        return None
    rho = settings.rho_inf
    alpha_m = (2.0 * rho - 1.0) / (rho + 1.0)
    alpha_f = rho / (rho + 1.0)
    gamma = 0.5 + alpha_f - alpha_m
    return (0.25 * (gamma + 0.5) ** 2, gamma, alpha_m, alpha_f)


def _no_strains(mc):
    """Zero strains of the compiled model's shape, for a start state without any."""
    zeros = np.zeros((mc.elements.shape[0], mc.N.shape[0], 3))
    return beam.Strains(zeros, zeros, None, None)


def initial_state(model, inputs, t0=0.0):
    """Return the state at ``t0``: the scenario's initial pose, rates and consistent accelerations.

    Velocities: the base (hub, or the free bar's root) turns at the hub's ``initial_rate``
    (plus the orbit rate ``n`` about the orbit normal when ``orbit.initial_rate: lvlh``, or the
    prescribed hub rate); the bars follow it rigidly with the hinge rates of the schedules.
    In orbit the system's centre of mass is put at the origin of N at rest. Accelerations
    solve the equations of motion at ``t0`` (linear in the accelerations).
    """
    sc = model.scenario
    P = model.n_nodes
    x = model.x0.copy()
    R = model.R0.copy()
    th, th_d, th_dd = inputs.hinge_motion(t0)
    _, dd, _, _, Wc, _ = dyn.rigid_chain(model, th, th_d, th_dd)
    omega_N = np.zeros(3)
    if model.has_hub:
        hub = sc.hub
        if model.hub_rotation_prescribed:
            R[0], W0, _ = dyn.hub_prescribed(model, inputs, t0)
            omega_N = R[0] @ W0
        else:
            omega_N = R[0] @ np.asarray(hub.initial_rate_B, dtype=float)
    if sc.orbit is not None and sc.orbit.initial_rate == 'lvlh':
        omega_N = omega_N + np.array([0.0, 0.0, sc.orbit.mean_motion])
    base = 0
    x_base = x[base]
    R_base = R[0] if model.has_hub else np.eye(3)
    v = np.cross(omega_N, x - x_base) + dd @ R_base.T
    W = np.einsum('pji,pj->pi', R, np.broadcast_to(omega_N, (P, 3))) + Wc
    if model.has_hub:
        W[0] = R[0].T @ omega_N
        v[0] = 0.0
    if sc.orbit is not None:
        Mx = model.mass_nodes @ x
        x = x - Mx.sum(0) / model.total_mass
        p = (model.mass_nodes @ v).sum(0)
        v = v - p / model.total_mass
    if model.hub_translation_fixed:
        v[0] = 0.0
    a = np.zeros((P, 3))
    A = np.zeros((P, 3))
    maps = dyn.slave_maps(model, inputs, t0)
    x, R, v, W, a, A, arm = dyn.physical_kinematics(model, maps, x, R, v, W, a, A)
    if model.hub_rotation_prescribed:
        _, _, A0 = dyn.hub_prescribed(model, inputs, t0)
        A[0] = A0
        x, R, v, W, a, A, arm = dyn.physical_kinematics(model, maps, x, R, v, W, a, A)
    # Consistent accelerations: r(a) = r(0) + T^T diag(M, J_N) T [a_m, alpha_m] = 0.
    f_in, m_in = dyn.inertia_trapezoidal(model, R, W, a, A)
    f_int, m_int, _ = dyn.internal_forces(model, x, R)
    f_ext, m_ext = dyn.external_loads(model, t0, x, R)
    r = dyn.map_to_masters(model, f_in + f_int - f_ext, m_in + m_int - m_ext, arm)
    if model.n_free:
        K = dyn.physical_tangent(model, x, R, 0.0, 1.0)
        T = dyn.map_matrix(model, arm)
        sol = -_solve_dense_or_sparse(T.T @ K @ T)(r)
        full = np.zeros(P * 6)
        full[model.free_dofs] = sol
        full = full.reshape(-1, 6)
        a = a + full[:, :3]
        A = A + np.einsum('pji,pj->pi', R, full[:, 3:])
        x, R, v, W, a, A, arm = dyn.physical_kinematics(model, maps, x, R, v, W, a, A)
    strains = dyn.element_strains(model, x, R)
    zeros = np.zeros((P, 3))
    s = State(t=float(t0), x=x, R=R, v=v, W=W, a=a, A=A, strains=strains, hub_angle=0.0,
              reaction_x=zeros, reaction_m=zeros.copy(), arm_origin=x)
    _freeze(s.x, s.R, s.v, s.W, s.a, s.A, s.reaction_x, s.reaction_m)
    return s
