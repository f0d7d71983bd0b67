"""The compiled solver path of ``integrators.Stepper``: one numba call per Newton solve.

``CompiledPath(stepper)`` packs the stepper's model and settings into a ``CompiledModel``
(``build_compiled_model``), keeps the work arrays the compiled step writes into (the residual
history, the kept band factor of ``solver.tangent_reuse``) and runs one step's Newton solve
as ``step_kernels.newton_step`` (``try_step``). It returns what the Python path's
``Stepper._try`` returns, with the same formulas and loop, so the two agree to round-off
(test_fast_step.py). ``FAST_REASONS`` words the compiled step's reason codes as ``newton``
words them.

Only built when ``step_kernels`` is available (numba installed, ``FLEX_DEPLOY_SIM_NO_JIT``
unset).
"""

import numpy as np

from flex_deploy_sim.fem import beam
from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.solver.compiled import step_kernels
from flex_deploy_sim.solver.compiled.compiled_model import CompiledModel
from flex_deploy_sim.solver.linear import bordered_layout
from flex_deploy_sim.solver.newton import FLOOR_REASON, NewtonResult
from flex_deploy_sim.solver.state import State

# The texts of the compiled step's reason codes (``step_kernels``), as ``newton`` words them.
FAST_REASONS = ('residual below tolerance', FLOOR_REASON,
                'increment below Lambda', 'non-finite residual', 'non-finite increment',
                'no convergence in {} iterations')

_FRAME_CODES = {'N': 0, 'B': 1, 'S': 2}
_ZERO3 = np.zeros(3)


def build_compiled_model(stepper):
    """Return the ``CompiledModel`` of a ``Stepper``'s model, settings and weights."""
    model = stepper.model
    sc = model.scenario
    st = stepper.settings
    ref = model.ref
    kl, index, order, n_border = bordered_layout(model)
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
    # The scenario's loads, then (with a hub) the hub's unit loads that a commanded wrench
    # scales (dyn.HUB_UNIT_LOADS): as (node, frame, force, moment).
    loads = [(dyn._load_node(model, ld), ld.frame, ld.force, ld.moment) for ld in sc.loads]
    if model.has_hub:
        loads += [(0,) + unit for unit in dyn.HUB_UNIT_LOADS]
    orbit = sc.orbit
    hinges = model.hinges

    def c(a, dtype=None):
        # A fresh writable C array: the compiled step is typed by layout and flags.
        return np.array(a, dtype=dtype, order='C')

    return CompiledModel(
        scheme=('trapezoidal', 'midpoint', 'generalized_alpha').index(st.scheme),
        elements=c(model.elements, dtype=np.int64), master=c(model.master, dtype=np.int64),
        dof_index=index, res_weights=c(stepper.res_weights[order]),
        inc_weights=c(stepper.inc_weights[order]), tr_free=c(stepper.tr_free),
        rot_free=c(stepper.rot_free), M_e=c(M_e, dtype=float),
        hub_mass=float(sc.hub.mass) if model.has_hub else 0.0,
        J_nodes=c(model.J_nodes, dtype=float), N=c(N, dtype=float), dN_ds=c(dN),
        Gamma0=c(G0), K0=c(K0), C_N=c(C_N, dtype=float), C_M=c(C_M, dtype=float),
        wj=c(wj), hx=c(hx, dtype=float), hth=float(beam.FD_STEP_ROTATION),
        elastic=bool(not model.rigid and n_el > 0), has_loads=bool(loads),
        gg=bool(orbit is not None and orbit.gravity_gradient),
        mean_motion=float(orbit.mean_motion) if orbit is not None else 0.0,
        load_node=np.array([ld[0] for ld in loads], dtype=np.int64),
        load_frame=np.array([_FRAME_CODES[ld[1]] for ld in loads], dtype=np.int64),
        load_force=np.array([ld[2] for ld in loads], dtype=float).reshape(-1, 3),
        load_moment=np.array([ld[3] for ld in loads], dtype=float).reshape(-1, 3),
        L=float(stepper.L), total_mass=float(model.total_mass), floor=float(stepper.floor),
        floor_m_abs=c(stepper.floor_weights[0], dtype=float),
        floor_j_abs=float(stepper.floor_weights[1]),
        residual_tol=float(st.residual_tol), increment_tol=float(st.increment_tol),
        increment_test=st.convergence == 'increment',
        max_iterations=int(st.max_iterations),
        predictor=('constant', 'report', 'second_order', 'extrapolated').index(
            stepper.predictor),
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
        elem_direct=c(_direct_elements(model), dtype=bool),
        closed_form=st.element_tangent == 'closed_form',
        once_per_step=st.tangent_refresh == 'step',
        newmark=tuple(float(c) for c in (stepper.newmark or (0.25, 0.5, 0.0, 0.0))),
        hinge_on_hub=np.array([h.on_hub for h in hinges], dtype=bool),
        bar_attach=np.array(model.bar_attach, dtype=np.int64),
        bar_hinge=np.array(model.bar_hinge, dtype=np.int64),
        bar_link=np.array(model.bar_chain_link, dtype=bool),
        bar_base_point=c(model.bar_base_point, dtype=float),
        bar_base_dcm=c(model.bar_base_dcm, dtype=float),
        n_band=int(model.n_free - n_border))


def _direct_elements(model):
    """Per element: True when the map T is the identity on its nodes' masters."""
    if model.rigid:
        return np.zeros(model.elements.shape[0], dtype=bool)
    no_arm = np.all(model.d_static == 0.0, axis=1)
    return np.all(no_arm[model.elements], axis=1)


def _no_strains(mc):
    """Zero strains of the compiled model's shape, for a start state without any."""
    zeros = np.zeros((mc.elements.shape[0], mc.N.shape[0], 3))
    return beam.Strains(zeros, zeros, None, None)


class CompiledPath:
    """A ``Stepper``'s Newton solve of one step as one compiled call (module docstring).

    Args:
        stepper: the ``Stepper`` whose model, settings, weights and predictor it runs; it
            adds the compiled step's fresh factorisations to ``stepper.n_factorisations``
            and asks ``stepper._extrapolation`` for the extrapolated predictor's history.

    Attributes:
        mc: the ``CompiledModel``; ``kept``: the arrays the compiled step keeps its tangent
            in for ``solver.tangent_reuse`` (band, multipliers, pivots (n_free, ...), element
            tangents (n_el, 18, 18), element rotations (2, n_el, 3, 3)); ``border``: a
            tree's, the hub's columns (n_free, n_border) and rows (n_border, n_band) of the
            tangent and then their factors (None for a chain).
    """

    def __init__(self, stepper):
        self.stepper = stepper
        self.mc = build_compiled_model(stepper)
        self._mc_fields = tuple(self.mc)
        self._hist = np.zeros(self.mc.max_iterations + 2)
        self._no_scales = np.zeros(self.mc.load_node.shape[0])
        self._n_scenario_loads = len(stepper.model.scenario.loads)
        self._mean_motion = self.mc.mean_motion
        self._no_strains = _no_strains(self.mc)
        # None for the closed-form element tangents (step_kernels.newton_step says why).
        self._differenced = None if self.mc.closed_form else True
        self.reset()

    def reset(self):
        """Forget the kept tangent; zero the arrays it is kept in."""
        n, kl, na = self.stepper.model.n_free, self.mc.kl, self.mc.n_band
        n_el = self.mc.elements.shape[0]
        self.kept = (np.zeros((na, 3 * kl + 1)), np.zeros((na, kl)),
                     np.zeros((2, n), dtype=np.int64), np.zeros((n_el, 18, 18)),
                     np.zeros((2, n_el, 3, 3)))
        # A tree's border (None for a chain): written by every factorisation, kept with it.
        self.border = None if n == na else (np.zeros((n, n - na)), np.zeros((n - na, na)))
        # With free hinges (their angles in the border), per count of them.
        self._driven_cache = {}
        self._driven_n = 0
        # The kept factor's validity: the step it was built for [s] (None: no kept factor)
        # and the converged steps since.
        self._factor_dt = None
        self._factor_age = 0

    def _driven_arrays(self, n_h):
        """Return the kept factor and border sized for ``n_h`` free hinges (cached)."""
        if n_h == 0:
            return self.kept, self.border
        cached = self._driven_cache.get(n_h)
        if cached is None:
            n, kl, na = self.stepper.model.n_free + n_h, self.mc.kl, self.mc.n_band
            n_el = self.mc.elements.shape[0]
            kept = (np.zeros((na, 3 * kl + 1)), np.zeros((na, kl)),
                    np.zeros((2, n), dtype=np.int64), np.zeros((n_el, 18, 18)),
                    np.zeros((2, n_el, 3, 3)))
            border = (np.zeros((n, n - na)), np.zeros((n - na, na)))
            cached = self._driven_cache[n_h] = (kept, border)
        return cached

    def try_step(self, s0, dt, inputs, driven=None):
        """Return ``(State | None, NewtonResult)`` of one Newton solve from ``s0`` over ``dt``.

        As ``Stepper._try`` on the Python path (``step_kernels.newton_step``); the result's
        ``z`` and ``evaluation`` are None, its increment history empty. ``driven``: the free
        hinges' data (``step_kernels``, above ``_drive_parts``), or None.
        """
        stepper = self.stepper
        model = stepper.model
        mc = self.mc
        sc = model.scenario
        t1 = s0.t + dt
        t_eval = t1 if mc.scheme != 1 else s0.t + 0.5 * dt
        th, th_d, th_dd = inputs.hinge_motion(t1)
        if model.hub_rotation_prescribed:
            hub_motion = np.array(inputs.hub_schedule.evaluate(t1), dtype=float)
        else:
            hub_motion = _ZERO3
        if sc.loads or inputs.hub_wrench is not None:
            scales = self._no_scales.copy()
            for k, ld in enumerate(sc.loads):
                scales[k] = ld.time_function.evaluate(t_eval)[0]
            if inputs.hub_wrench is not None and model.has_hub:
                scales[self._n_scenario_loads:] = inputs.hub_wrench_scales(
                    t_eval, self._mean_motion)
        else:
            scales = self._no_scales
        e_R = dyn.radial_direction(sc.orbit, t_eval) if mc.gg else _ZERO3
        strains = s0.strains
        if strains is None:
            strains = self._no_strains
        ab0, Ab0 = s0.pseudo if s0.pseudo is not None else (s0.a, s0.A)
        state0 = (s0.x, s0.R, s0.v, s0.W, s0.a, s0.A, strains.Gamma, strains.K, ab0, Ab0)
        if stepper.predictor == 'extrapolated':
            c_ex, a_prev, A_prev = stepper._extrapolation(s0, dt)
        else:
            c_ex, a_prev, A_prev = 0.0, s0.a, s0.A
        step = (float(dt), float(t_eval), th, th_d, th_dd, hub_motion, scales, e_R,
                float(c_ex), a_prev, A_prev)
        reuse = stepper.settings.tangent_reuse
        use_kept = bool(reuse and self._factor_dt == dt and self._factor_age <= reuse)
        hist = self._hist
        n_h = 0 if driven is None else driven[0].shape[0]
        kept, border = self._driven_arrays(n_h)
        if self._driven_n != n_h:
            self._factor_dt = None              # the kept factor has another size
        self._driven_n = n_h
        code, its, n_fresh, turn, nodes, R1, G1, K1 = step_kernels.newton_step(
            self._mc_fields, state0, step, kept, use_kept and self._factor_dt is not None,
            hist, self._differenced, border, driven if n_h else None)
        stepper.n_factorisations += n_fresh
        if reuse and n_fresh:
            # The compiled step keeps its factor in self.kept (band, multipliers, pivots).
            self._factor_dt, self._factor_age = dt, 0
        n_hist = its if code == step_kernels.FAIL_NONFINITE_INCREMENT else its + 1
        reason = FAST_REASONS[code].format(mc.max_iterations)
        converged = code <= step_kernels.CONVERGED_INCREMENT
        res = NewtonResult(None, None, converged, int(its), tuple(hist[:n_hist].tolist()), (),
                           reason)
        if not converged:
            self._factor_dt = None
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
            pseudo=pseudo, hinges=None), res
