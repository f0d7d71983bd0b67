"""Strain-coordinate reduced model: a geometrically exact rod on a few strain modes.

Why. Displacement bases (the seed report's Part I, and the floating frame's modal manifold)
cannot carry a large rotation of the bar's sections with few vectors: at the report's own
amplitude on ``part1_hub_beam`` the tip swings 19 m on a 36 m beam and every such basis
leaves the full model within seconds. A bar bent by a root moment is close to a circle, and
a curvature field carries a circle exactly at any amplitude. Here the reduced coordinates
are the amplitudes of the rod's strain fields, and the positions and section rotations come
from integrating those strains along the rod, exactly: the geometric variable-strain
approach (Boyer, Lebastard, Candelier and Renda, IEEE T-RO 37, 2021; Renda et al. 2018 on
piecewise-constant strains), here in the plane of the hub's rotation.

Kinematics. The hub turns by ``theta`` about its axis; the bar is clamped to it at the base
``c`` (in the plane, in the hub's initial frame B0). A Reissner (shear-deformable,
extensible) rod in the plane with arc length ``s`` in [0, L] has the section angle and the
centre line::

    phi(s) = theta + int_0^s kappa,      r(s) = R(theta) c + int_0^s R(phi) (1 + eps, gamma)

with the curvature ``kappa``, the axial strain ``eps`` and the shear strain ``gamma`` each a
sum of modes: ``kappa(s) = sum_k q_k beta_k(s) / L`` (``strain_basis: modes``: the
curvatures of the clamped-free Euler-Bernoulli bending modes, 1 at the root;
``legendre``: Legendre polynomials ``P_k(2 s / L - 1)``, the first a constant curvature),
``eps = sum_k q_k P_k``, ``gamma = sum_k q_k P_k``. The coordinates ``x = [theta, q]``
(``q`` dimensionless: radians of root curvature times L, or strains). ``phi`` is linear in
``x``; ``r`` is the integral of ``R(phi) t`` by Gauss quadrature on ``segments`` equal
segments of ``gauss_points`` points, the running integral to each point by the segment's
Lagrange interpolant (spectral accuracy: with the default 3 x 8 points the tip of a circle
bent by a tip moment is exact to round-off, and a 10 s run at M0 on part1_hub_beam differs
from one on 8 x 8 points by 3e-10 of the RMS tip signal).

Dynamics. ``T = 1/2 I0 theta_dot^2 + 1/2 int (rho_A |r_dot|^2 + rho_I phi_dot^2) ds`` and
``V = 1/2 int (EI kappa^2 + EA eps^2 + kGA gamma^2) ds = 1/2 q.K q`` (K constant: the strains
are linear in ``q``; the nonlinearity is all in the kinematics). ``T`` does not depend on
``theta``, so the hub angle is cyclic and its momentum ``p_theta`` (the angular momentum
about the hub centre, hub and bar) changes only by the applied moment. The generalised mass
``M(x) = I0 e0 e0^T + int (rho_A J^T J + rho_I e e^T) ds`` (``J = dr/dx``, ``e = dphi/dx``)
and ``dT/dx = int rho_A (d r_dot / dx)^T r_dot ds`` come by the same quadrature
(``_strain_kernels.evaluate``).

Time integration: the variational midpoint rule (the discrete Lagrangian ``dt L(x_m,
(x1 - x0) / dt)`` at the step's midpoint; Marsden and West 2001): with the momenta
``p = M v``::

    M(x_m) v_m - dt/2 (dT/dx - K x + Q)(x_m, v_m) = p_0,   x_m = x_0 + dt/2 v_m
    x_1 = x_0 + dt v_m,   p_1 = 2 M(x_m) v_m - p_0

symplectic and second order; the hub's momentum is kept exactly (to the Newton tolerance)
under no load, for any step. Newton runs on the ``n = 1 + sum(counts)`` unknowns ``v_m``
with the iteration matrix ``M(x_m) + dt^2/4 K`` (the gyroscopic and geometric terms left
out: 3 to 5 iterations per step on part1_hub_beam). The end rates ``v_1 = M(x_1)^-1 p_1``.
The load's moment about the hub axis acts with its time function averaged over the step's
ends (the trapezoidal rule's sampling, as the other models). The scenario's
``solver.scheme`` is not used; ``solver.dt``, ``max_iterations`` and ``max_step_cuts`` are.

Output. Every step builds the full model's node arrays: positions, section rotations (about
the hub axis), rates and accelerations of every FE node at its arc length, the strains at
the FE stiffness points (their strain energy converges to ``V`` with the mesh), zero
reactions. The end accelerations extrapolate the mean rates of this step and the last.

Free hub (``hub.translation: free``): the hub's offset in the plane ``h`` joins the
coordinates (``x = [theta, q, h]``, the rod's base ``h + R(theta) c``, the hub's mass in
``T``); ``T`` then depends on ``theta`` (the hub's velocity does not turn with it) but not on
``h``, and the rotation about the hub's initial centre (``theta`` shifted, ``h`` turned) is a
linear symmetry of the discrete Lagrangian, so the scheme keeps the linear momentum and the
angular momentum about that point exactly (``angular_momentum``, ``linear_momentum``).

Scope (``check_scenario``): a hub free in rotation, fixed or free in translation, with one
bar clamped to it, in the plane normal to the hub axis; loads on the hub only, moments about
its axis, forces in the plane (in frame N with a free hub; they do no work on a fixed hub); a
uniform section; no orbit. ``model: rigid`` keeps only the hub angle (and offset). Anything
else raises ``ScenarioError`` with the key.
"""

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import legendre
from scipy.optimize import brentq

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.fem import beam
from flex_deploy_sim.fem.rotations import log_so3
from flex_deploy_sim.reduced import _strain_kernels as kern
from flex_deploy_sim.reduced.stepping import step_with_cuts
from flex_deploy_sim.scenario.loader import (along_axis, DEFAULT_STRAIN_MODES, off_axis,
                                             PLANE_TOL, reduced_refusal, section_axis_along)
from flex_deploy_sim.solver import integrators
from flex_deploy_sim.solver.integrators import State

RTOL = 1e-12
"""Newton tolerance: the residual's largest entry relative to the largest momentum."""

REASONS = ('', 'no convergence in {} iterations', 'non-finite residual',
           'singular iteration or mass matrix')

HEAD = 'reduced.method: strain'


def clamped_free_roots(count):
    """Return the first ``count`` roots ``beta L`` of ``cos x cosh x = -1`` (ascending)."""
    out = []
    for k in range(count):
        guess = (2 * k + 1) * np.pi / 2
        out.append(brentq(lambda z: np.cos(z) + 1.0 / np.cosh(z), guess - 0.6, guess + 0.6,
                          xtol=1e-15))
    return np.array(out)


def _mode_curvature(bl, z):
    """Return the curvature shape of the clamped-free mode ``bl = beta L`` and its integral.

    At ``z = s / L``: ``(shape, integral)``, the shape 1 at the root, the integral over
    ``[0, z]`` times 1 / L.

    ``(cosh + cos - sigma (sinh + sin)) / 2`` of ``bl z``, written with decaying exponentials
    (``cosh x - sigma sinh x = ((1 + sigma) e^-x + (1 - sigma) e^x) / 2``) so that the
    higher modes keep their digits.
    """
    den = np.sinh(bl) + np.sin(bl)
    sigma = (np.cosh(bl) + np.cos(bl)) / den
    one_minus = (-np.exp(-bl) + np.sin(bl) - np.cos(bl)) / den
    x = bl * z
    hyp = 0.5 * ((1.0 + sigma) * np.exp(-x) + one_minus * np.exp(x))
    shape = 0.5 * (hyp + np.cos(x) - sigma * np.sin(x))
    # int_0^x of (cosh - sigma sinh) = sinh - sigma (cosh - 1)
    ihyp = 0.5 * (-(1.0 + sigma) * np.exp(-x) + one_minus * np.exp(x)) + sigma
    integral = 0.5 * (ihyp + np.sin(x) - sigma * (1.0 - np.cos(x))) / bl
    return shape, integral


def _legendre(k, z):
    """Return ``P_k(2 z - 1)`` and its integral over ``[0, z]``."""
    c = np.zeros(k + 1)
    c[k] = 1.0
    xi = 2.0 * z - 1.0
    return legendre.legval(xi, c), 0.5 * legendre.legval(xi, legendre.legint(c, lbnd=-1))


@dataclass(frozen=True)
class StrainBasis:
    """The strain modes of a rod of length ``L``: counts per field and the bending shapes.

    ``rows(s)`` evaluates them at arc lengths ``s`` (m,): the section angle's rows
    ``Kphi`` (m, nq) (``phi = theta + Kphi q``), the curvature's ``Bk`` [1/m], the axial
    and shear strains' ``Be``, ``Bg``. Coordinates in the order bending, axial, shear.
    """

    length: float
    bending: int
    axial: int
    shear: int
    shapes: str = 'modes'

    @property
    def n_strain(self):
        """Number of strain coordinates."""
        return self.bending + self.axial + self.shear

    def labels(self):
        """Return the coordinates' names: ``kappa1..``, ``eps1..``, ``gamma1..``."""
        return ([f'kappa{k + 1}' for k in range(self.bending)]
                + [f'eps{k + 1}' for k in range(self.axial)]
                + [f'gamma{k + 1}' for k in range(self.shear)])

    def rows(self, s):
        """Return ``(Kphi, Bk, Be, Bg)`` at the arc lengths ``s`` (see the class)."""
        s = np.asarray(s, dtype=float)
        z = s / self.length
        nq = self.n_strain
        Kphi = np.zeros((s.size, nq))
        Bk = np.zeros((s.size, nq))
        Be = np.zeros((s.size, nq))
        Bg = np.zeros((s.size, nq))
        roots = clamped_free_roots(self.bending) if self.shapes == 'modes' else ()
        for k in range(self.bending):
            if self.shapes == 'modes':
                shape, integral = _mode_curvature(roots[k], z)
            else:
                shape, integral = _legendre(k, z)
            Bk[:, k] = shape / self.length
            Kphi[:, k] = integral
        for k in range(self.axial):
            Be[:, self.bending + k] = _legendre(k, z)[0]
        for k in range(self.shear):
            Bg[:, self.bending + self.axial + k] = _legendre(k, z)[0]
        return Kphi, Bk, Be, Bg


def _gauss(ng):
    """Return Gauss points and weights on [-1, 1] and the running-integral matrix.

    ``C[i, li] = int_{-1}^{xi_i} ell_l``, ``ell_l`` the Lagrange polynomial of the points.
    """
    xi, wi = legendre.leggauss(ng)
    return xi, wi, _running(xi, xi)


def _running(nodes, at):
    """Return ``int_{-1}^{at_i} ell_l`` (len(at), len(nodes)) of the Lagrange polynomials."""
    V = legendre.legvander(nodes, nodes.size - 1)
    coef = np.linalg.inv(V)                       # columns: Lagrange polynomials' coefficients
    out = np.empty((np.size(at), nodes.size))
    for li in range(nodes.size):
        out[:, li] = legendre.legval(at, legendre.legint(coef[:, li], lbnd=-1))
    return out


class Quadrature:
    """The rod's quadrature: ``segments`` equal segments of ``ng`` Gauss points.

    Attributes:
        s, w: the points' arc lengths and weights (n_p,) [m]; C (ng, ng), W (ng,): the
            running and the whole-segment integration weights of one segment [m].
    """

    def __init__(self, length, segments, ng):
        xi, wi, C = _gauss(ng)
        h = length / segments
        self.length = float(length)
        self.segments = int(segments)
        self.ng = int(ng)
        self.h = h
        self._xi = xi
        self.s = np.concatenate([(j + 0.5 * (xi + 1.0)) * h for j in range(segments)])
        self.w = np.tile(wi * h / 2.0, segments)
        self.C = np.ascontiguousarray(C * h / 2.0)
        self.W = np.ascontiguousarray(wi * h / 2.0)

    def locate(self, s):
        """Return ``(segment, weights)`` of arc lengths ``s``.

        ``weights`` (n, ng) [m]: the running-integral weights from each one's segment start.
        """
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        seg = np.minimum((s / self.h).astype(np.int64), self.segments - 1)
        local = 2.0 * (s - seg * self.h) / self.h - 1.0
        weights = _running(self._xi, local) * self.h / 2.0
        return seg, np.ascontiguousarray(weights)


@dataclass(frozen=True)
class StrainCoordinates:
    """The reduced state of one instant.

    Attributes:
        x: ``[theta, q]`` (n,): hub angle about the axis since the start [rad], strain
            coordinates [-]. v: their rates; p: the momenta ``M(x) v`` [kg m^2/s];
            a: accelerations (the end of the last step: its mean rate extrapolated);
            a_mid: the last step's mean rate of ``v`` (at ``t_mid`` [s]).
        vms: the mean rates of the last steps' substeps, newest first (a tuple of up to
            three (n_sub, n) arrays, all of steps of ``dt``), for the predictor; dt: the
            last step [s].
    """

    x: np.ndarray
    v: np.ndarray
    p: np.ndarray
    a: np.ndarray
    a_mid: np.ndarray
    t_mid: float
    vms: tuple = ()
    dt: float = 0.0


@dataclass(frozen=True)
class StrainState(State):
    """An ``integrators.State`` that also carries its ``StrainCoordinates`` (``reduced``)."""

    reduced: object = None


def check_scenario(scenario):
    """Raise ``ScenarioError`` unless the strain model can run ``scenario`` (module scope).

    The checks are ``scenario.loader.reduced_refusal``'s (loading a ``reduced:`` block runs
    them too).
    """
    refusal = reduced_refusal(scenario, 'strain')
    if refusal is not None:
        raise ScenarioError(refusal[0], scenario.source, refusal[1])


class StrainStepper:
    """Strain-coordinate reduced integrator with the contract of ``integrators.Stepper``.

    Args:
        model: the ``Model`` (``check_scenario`` must accept its scenario).
        reduced_settings: the scenario's ``ReducedSettings`` (``strain_modes``,
            ``strain_basis``, ``segments``, ``gauss_points``) or None (their defaults).
        solver_settings: the ``SolverSettings``; default the scenario's.
        counts: ``(bending, axial, shear)``, overrides the settings' when given.

    Attributes:
        basis: the ``StrainBasis``; quadrature: the ``Quadrature``; n: number of coordinates
            (hub angle and strains); K: the stiffness (n, n) (zero hub row and column).
    """

    def __init__(self, model, reduced_settings=None, solver_settings=None, counts=None):
        sc = model.scenario
        check_scenario(sc)
        rs = reduced_settings
        if counts is None:
            counts = dict(DEFAULT_STRAIN_MODES if rs is None else rs.strain_modes)
            counts = (counts.get('bending', 0), counts.get('axial', 0), counts.get('shear', 0))
        if model.rigid:
            counts = (0, 0, 0)
        shapes = 'modes' if rs is None else rs.strain_basis
        self.integrator = 'yoshida4' if rs is None else rs.integrator
        if self.integrator == 'yoshida4':
            w1 = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))
            self._weights = np.array([w1, 1.0 - 2.0 * w1, w1])
        else:
            self._weights = np.ones(1)
        segments = 3 if rs is None else rs.segments
        ng = 8 if rs is None else rs.gauss_points
        self.model = model
        self.settings = solver_settings if solver_settings is not None else sc.solver
        self._max_it = int(self.settings.max_iterations)
        hub = sc.hub
        bar = sc.bars[0]
        L = float(bar.length)
        self.basis = StrainBasis(L, *[int(c) for c in counts], shapes)
        self.quadrature = quad = Quadrature(L, segments, ng)
        self.free_hub = not hub.translation_fixed
        self.nq = self.basis.n_strain
        self.n = 1 + self.nq + (2 if self.free_hub else 0)
        # The plane: e1 along the bar, e2 = axis x e1, in B.
        axis_B = np.asarray(model.deploy_axis_B, dtype=float)      # B's z axis here
        conn = bar.connection
        e1 = np.asarray(conn.dcm_BS[:, 0], dtype=float)
        e2 = np.cross(axis_B, e1)
        self._e_B = np.stack([e1, e2])
        c_axis, c_sign = section_axis_along(conn.dcm_BS, axis_B)
        other = 3 - c_axis
        ref = model.ref
        EI, EA, kGA = ref.C_M[:, c_axis], ref.C_N[:, 0], ref.C_N[:, other]
        rho_A, rho_I = ref.rho_A, ref.rho_I[:, c_axis]
        if not model.rigid:
            for name, arr in (('EI', EI), ('EA', EA), ('kGA', kGA), ('rho_A', rho_A),
                              ('rho_I', rho_I)):
                if np.ptp(arr) > 1e-12 * abs(arr[0]):
                    raise ScenarioError(f'{HEAD} needs a uniform section along bars[0] '
                                        f'({name} varies)', sc.source, 'bars[0].section')
        self._section = (float(EI[0]), float(EA[0]), float(kGA[0]))
        self._strain_signs = (c_sign, float(np.cross(axis_B, e1) @ conn.dcm_BS[:, other]))
        self._c_axis = c_axis
        point = np.asarray(conn.point_B, dtype=float)
        I0 = float(axis_B @ hub.inertia_B @ axis_B)
        if model.rigid:
            rho_I_total = float(axis_B @ (model.J_nodes[1:].sum(axis=0)) @ axis_B) / L
            rho_A_eff = float(model.total_mass - hub.mass) / L
            props_rho = (rho_A_eff, rho_I_total)
        else:
            props_rho = (float(rho_A[0]), float(rho_I[0]))
        self._props = np.array([props_rho[0], props_rho[1], I0, point @ e1, point @ e2,
                                float(hub.mass)])
        Kphi, Bk, Be, Bg = self.basis.rows(quad.s)
        self._geo = (quad.segments, quad.ng, quad.C, quad.W, quad.w, np.ascontiguousarray(Kphi),
                     np.ascontiguousarray(Be), np.ascontiguousarray(Bg), self._props)
        K = np.zeros((self.n, self.n))
        if self.basis.n_strain:
            wq = quad.w[:, None]
            EI0, EA0, kGA0 = self._section
            K[1:1 + self.nq, 1:1 + self.nq] = (EI0 * (Bk * wq).T @ Bk + EA0 * (Be * wq).T @ Be
                                               + kGA0 * (Bg * wq).T @ Bg)
        self.K = K
        # The FE nodes: the hub (node 0) and the bar's nodes at their arc lengths; the FE
        # stiffness points (strains for the strain energy and the observers).
        self._bar_nodes = np.asarray(model.bar_nodes[0], dtype=np.int64)
        X = np.asarray(model.x0, dtype=float)
        s_nodes = np.linalg.norm(X[self._bar_nodes] - X[self._bar_nodes[0]], axis=1)
        self._node_rows = self._point_rows(s_nodes)
        nq = self.basis.n_strain
        self._elastic = not model.rigid and model.elements.size > 0
        if self._elastic:
            Xgp = np.einsum('gk,ekc->egc', ref.N, ref.X)
            s_gp = np.linalg.norm(Xgp - X[self._bar_nodes[0]], axis=2)
            _, Bk_g, Be_g, Bg_g = self.basis.rows(s_gp.ravel())
            gp_rows = tuple(np.ascontiguousarray(B.reshape(s_gp.shape + (nq,)))
                            for B in (Bk_g, Be_g, Bg_g))
        else:
            gp_rows = tuple(np.zeros((0, 2, nq)) for _ in range(3))
        self._R0 = np.ascontiguousarray(model.R0, dtype=float)
        E = np.ascontiguousarray(self._R0[0] @ self._e_B.T)   # (3, 2): the plane's axes in N
        self._out_rows = (self._bar_nodes,) + self._node_rows + (
            self._R0, E, np.array(model.x0[0], dtype=float), self._R0[0] @ axis_B, gp_rows,
            np.array(self._strain_signs, dtype=float), int(c_axis))
        self._x_hub = np.array(model.x0[0], dtype=float)
        self._loads = sc.loads
        self._moments = np.array([float(np.asarray(ld.moment) @ axis_B) for ld in sc.loads])
        self._E_N = np.ascontiguousarray(model.R0[0] @ self._e_B.T)     # (3, 2) plane axes in N
        self._forces = [np.asarray(ld.force, dtype=float) @ self._E_N for ld in sc.loads]
        self._axis_B = axis_B
        self._wrench = None
        self._mean_motion = 0.0
        self._floor = 1e-9 * max(I0, 1.0)
        zeros = np.zeros((model.n_nodes, 3))
        zeros.setflags(write=False)
        self._zeros = zeros
        self._cache = None

    def _point_rows(self, s):
        """Return the kernel's rows of points at arc lengths ``s`` (``points``' arguments)."""
        seg, Cn = self.quadrature.locate(s)
        Kn, _, Ben, Bgn = self.basis.rows(s)
        return (seg, Cn, np.ascontiguousarray(Kn), np.ascontiguousarray(Ben),
                np.ascontiguousarray(Bgn))

    # -- contract ---------------------------------------------------------------------------
    def reset(self):
        """Nothing is kept between steps but the states (the contract's hook)."""
        self._cache = None

    def describe(self):
        """Return a one-line description of the model (for /diagnostics)."""
        b = self.basis
        name = self.model.scenario.bars[0].name
        if b.n_strain == 0:
            return (f'strain coordinates: rigid {name} (hub angle only'
                    f'{", hub translation free" if self.free_hub else ""})')
        shapes = ('clamped-free mode curvatures' if b.shapes == 'modes'
                  else 'Legendre curvatures')
        q = self.quadrature
        hub = ', hub translation free' if self.free_hub else ''
        return (f'strain coordinates: {name} as a planar Reissner rod on {b.n_strain} strain '
                f'modes, {b.bending} bending ({shapes}), {b.axial} axial, {b.shear} shear '
                f'({", ".join(b.labels())}); quadrature {q.segments} x {q.ng} points, '
                f'{self.integrator}{hub}')

    def reduced_coordinates(self, state):
        """Return the strain coordinates ``q`` (n - 1,) [-] of ``state``."""
        return np.array(self._coordinates(state).x[1:1 + self.nq], dtype=float)

    def initial_state(self, inputs, t0=0.0):
        """Return the ``StrainState`` of the scenario's initial state at ``t0``."""
        return self.from_state(integrators.initial_state(self.model, inputs, t0))

    def from_state(self, state):
        """Return ``state`` as a ``StrainState`` (its deformation fitted by the rod).

        A state of this model is returned as it is. Otherwise the hub angle is the state's,
        ``q`` the mass-weighted least-squares fit (Gauss-Newton) of the rod's node positions
        and section angles to the state's, the rates the fit of the node velocities and
        section rates; accelerations from the equations of motion.
        """
        if self._own(state):
            return state
        c = self._project(state)
        return self._make_state(state.t, c, state.step_index, state.dt_last, state.previous)

    def step(self, state, dt, inputs):
        """Advance ``state`` by ``dt`` [s]; return ``(new_state, StepReport)``.

        ``new_state`` is None when the step failed after ``max_step_cuts`` halvings.
        ``inputs``: only its commanded hub wrench acts here (its torque about the axis).
        """
        self._wrench = getattr(inputs, 'hub_wrench', None)
        s0 = self.from_state(state)
        return step_with_cuts(self._try, s0, state.t, dt, self.settings.max_step_cuts)

    def refuse_wrench(self, wrench):
        """Return why ``wrench`` (a ``HubWrench``) cannot act here, or None.

        Its torque must be along the hub axis (the model stays in the plane normal to it).
        Its force does no work on a fixed hub; with a free hub it must lie in the plane and
        be given in the world frame (a force turning with the hub is not modelled).
        """
        torque = np.asarray(wrench.torque, dtype=float)
        force = np.asarray(wrench.force, dtype=float)
        axis = self._axis_B if wrench.frame == 'B' else self._hub_axis_N()
        plane = (f'the strain model stays in the plane normal to the hub axis '
                 f'{np.round(axis, 12).tolist()} ({wrench.frame})')
        if off_axis(torque, axis) > PLANE_TOL:
            return f'{plane}: the torque {torque.tolist()} N m has a component off it'
        if self.free_hub and np.any(force):
            if wrench.frame == 'B':
                return ('with a free hub translation the strain model takes the hub force in '
                        f'the world frame only; the force {force.tolist()} N is in the hub '
                        'frame')
            if along_axis(force, axis) > PLANE_TOL:
                return f'{plane}: the force {force.tolist()} N has a component along the axis'
        return None

    # -- diagnostics ------------------------------------------------------------------------
    def angular_momentum(self, state):
        """Return the angular momentum about the hub centre's initial position in N (3,).

        [kg m^2/s]. Fixed hub: ``p_theta`` (hub and beam) on the hub axis. Free hub:
        ``p_theta + (h x P)`` with ``P`` the linear momentum (the momenta of the hub offset
        ``h``): the invariant of rotations about that point.
        """
        c = self._coordinates(state)
        H = c.p[0]
        if self.free_hub:
            h, P = c.x[1 + self.nq:], c.p[1 + self.nq:]
            H += h[0] * P[1] - h[1] * P[0]
        return H * self._hub_axis_N()

    def linear_momentum(self, state):
        """Return the linear momentum in N (3,) [kg m/s] (zero with a fixed hub)."""
        if not self.free_hub:
            return np.zeros(3)
        return self._E_N @ self._coordinates(state).p[1 + self.nq:]

    def energy(self, state):
        """Return the mechanical energy ``T + V`` [J] of the reduced model."""
        c = self._coordinates(state)
        return float(0.5 * c.v @ c.p + 0.5 * c.x @ self.K @ c.x)

    def static_tip_moment(self, moment):
        """Return ``(x, tip)``: the static equilibrium under a tip moment [N m] about the axis.

        Hub angle 0: ``K q = moment dphi(L)/dq`` (the moment's virtual work on the tip
        section, linear in ``q``); ``tip``: the tip's plane position (2,) [m].
        """
        Kphi_L = self.basis.rows(np.array([self.basis.length]))[0][0]
        x = np.zeros(self.n)
        if self.basis.n_strain:
            x[1:1 + self.nq] = np.linalg.solve(self.K[1:1 + self.nq, 1:1 + self.nq],
                                               moment * Kphi_L)
        rows = self._point_rows(np.array([self.basis.length]))
        zero = np.zeros(self.n)
        r = kern.points(x, zero, zero, *rows, *self._geo[:4], *self._geo[5:])[0]
        return x, r[0]

    # -- internals --------------------------------------------------------------------------
    def _hub_axis_N(self):
        return self._R0[0] @ self._axis_B

    def _own(self, state):
        return (isinstance(state, StrainState) and state.reduced is not None
                and state.reduced.x.size == self.n)

    def _coordinates(self, state):
        if self._own(state):
            return state.reduced
        return self._project(state)

    def _load(self, t):
        """Return the generalised load (n,) at ``t`` (scenario loads and wrench).

        The moment about the hub axis [N m]; with a free hub the forces' components along
        the plane's axes [N] (in N: the loader refuses a hub force in B with a free hub, and
        ``refuse_wrench`` a commanded one).
        """
        Q = np.zeros(self.n)
        for ld, m, f in zip(self._loads, self._moments, self._forces):
            scale = ld.time_function.evaluate(t)[0]
            Q[0] += scale * m
            if self.free_hub:
                Q[1 + self.nq:] += scale * f
        if self._wrench is not None:
            w = self._wrench.scales(t, self._mean_motion)
            Q[0] += w[3:6] @ self._axis_B + w[9:12] @ self._hub_axis_N()
            if self.free_hub:
                Q[1 + self.nq:] += w[6:9] @ self._E_N
        return Q

    def _step_load(self, t0, t1):
        """Return the step's generalised load: the loads averaged over its ends."""
        if not self._loads and self._wrench is None:
            return np.zeros(self.n)
        cache = self._cache
        q0 = cache[1] if cache is not None and cache[0] == t0 else self._load(t0)
        q1 = self._load(t1)
        self._cache = (t1, q1)
        return 0.5 * (q0 + q1)

    def _accelerations(self, x, v, t):
        """Return the accelerations at ``(x, v)``: ``M a = Q - K x + dT/dx - Mdot v``."""
        M, p, dT = kern.generalized_inertia(x, v, *self._geo)
        eps = 1e-7 / max(np.max(np.abs(v)), 1e-12)
        p_plus = kern.generalized_inertia(x + eps * v, v, *self._geo)[1]
        p_minus = kern.generalized_inertia(x - eps * v, v, *self._geo)[1]
        Mdot_v = (p_plus - p_minus) / (2 * eps) if np.any(v) else np.zeros(self.n)
        return np.linalg.solve(M, self._load(t) - self.K @ x + dT - Mdot_v)

    def _try(self, s0, dt):
        """One attempt of a step of ``dt``: ``(state or None, iterations, history, reason)``."""
        c = s0.reduced
        w = self._weights
        history = c.vms if c.dt == dt else ()
        if len(history) == 3:               # the quadratic through the last three steps
            guesses = 3.0 * (history[0] - history[1]) + history[2]
        elif len(history) == 2:
            guesses = 2.0 * history[0] - history[1]
        else:
            ends = np.concatenate([[0.0], np.cumsum(w)])
            guesses = c.v + (0.5 * (ends[:-1] + ends[1:]) * dt)[:, None] * c.a
        Qs = np.empty((w.size, self.n))
        t = s0.t
        for k in range(w.size):
            Qs[k] = self._step_load(t, t + w[k] * dt)
            t += w[k] * dt
        ok, it, code, hist, x1, p1 = kern.step(c.x, c.p, guesses, float(dt), w, Qs, self.K,
                                               RTOL, self._floor, self._max_it, *self._geo)
        hist = tuple(hist.tolist())
        if ok:
            t_mid = s0.t + 0.5 * dt
            ok, v1, a_mid, a1, nodes, strains = kern.finish(
                x1, p1, c.v, c.a_mid, float(dt), t_mid - c.t_mid, self._out_rows,
                *self._geo)
            code = 3
        if not ok:
            self._cache = None
            return None, int(it), hist, REASONS[code].format(self._max_it)
        coords = StrainCoordinates(x1, v1, p1, a1, a_mid, t_mid, (guesses,) + history[:2],
                                   float(dt))
        s = self._state(s0.t + dt, coords, nodes, strains, s0.step_index + 1, dt,
                        (s0.dt_last, s0.a, s0.A))
        return s, int(it), hist, ''

    def _state(self, t, c, nodes, strains, step_index, dt_last, previous):
        """Build the StrainState without the frozen dataclass's per-field setattr."""
        for arr in nodes:
            arr.setflags(write=False)
        x, R, v, W, a, A = nodes
        s = object.__new__(StrainState)
        s.__dict__.update(t=float(t), x=x, R=R, v=v, W=W, a=a, A=A,
                          strains=beam.Strains(strains[0], strains[1], None, None)
                          if self._elastic else None,
                          hub_angle=float(c.x[0]), reaction_x=self._zeros,
                          reaction_m=self._zeros, arm_origin=x, step_index=step_index,
                          dt_last=dt_last, previous=previous, pseudo=None, hinges=None,
                          reduced=c)
        return s

    def _make_state(self, t, c, step_index=0, dt_last=0.0, previous=None):
        """Return the StrainState of the coordinates ``c`` at ``t``."""
        nodes, strains = kern.outputs(c.x, c.v, c.a, self._out_rows, *self._geo[:4],
                                      *self._geo[5:])
        return self._state(t, c, nodes, strains, step_index, dt_last, previous)

    def _project(self, state):
        """Return the ``StrainCoordinates`` of a full state (see ``from_state``)."""
        model = self.model
        n = self.n
        axis_N = self._hub_axis_N()
        nodes = self._bar_nodes
        E = self._R0[0] @ self._e_B.T
        target_r = (np.asarray(state.x)[nodes] - self._x_hub) @ E
        rot = np.einsum('iab,icb->iac', np.asarray(state.R)[nodes], self._R0[nodes])
        target_phi = log_so3(rot) @ axis_N
        target_rd = np.asarray(state.v)[nodes] @ E
        target_phid = np.asarray(state.W)[nodes] @ axis_N
        theta = float(state.hub_angle)
        theta_dot = float(np.asarray(state.W)[0] @ axis_N)
        L = self.basis.length
        m_node = np.asarray(model.mass_nodes.sum(axis=1)).ravel()[nodes]
        wt = np.sqrt(np.maximum(m_node, 1e-12 * np.max(m_node)))
        rows = self._node_rows
        zero = np.zeros(n)

        def residual(x):
            r, _, _, phi, _, _, _ = kern.points(x, zero, zero, *rows, *self._geo[:4],
                                                *self._geo[5:])
            return np.concatenate([((r - target_r) * wt[:, None]).ravel(),
                                   (phi - target_phi) * wt * L])

        def jacobian(x, columns):
            out = np.empty((2 * nodes.size + nodes.size, len(columns)))
            for col, k in enumerate(columns):
                d = np.zeros(n)
                d[k] = 1e-6
                out[:, col] = (residual(x + d) - residual(x - d)) / 2e-6
            return out

        nq = self.nq
        strains = list(range(1, 1 + nq))
        rigid = [0] + list(range(1 + nq, n))
        x = np.zeros(n)
        x[0] = theta
        v = np.zeros(n)
        v[0] = theta_dot
        if self.free_hub:
            x[1 + nq:] = (np.asarray(state.x)[0] - self._x_hub) @ E
            v[1 + nq:] = np.asarray(state.v)[0] @ E
        if nq:
            for _ in range(12):
                Jac = jacobian(x, strains)
                dq = np.linalg.lstsq(Jac, -residual(x), rcond=None)[0]
                x[1:1 + nq] += dq
                if np.max(np.abs(dq)) < 1e-13:
                    break
            # The rates: J_q qd = target - J_rigid (theta_dot, h_dot), the fit's Jacobians.
            rhs = np.concatenate([(target_rd * wt[:, None]).ravel(), target_phid * wt * L])
            rhs -= jacobian(x, rigid) @ v[rigid]
            v[1:1 + nq] = np.linalg.lstsq(jacobian(x, strains), rhs, rcond=None)[0]
        p = kern.generalized_inertia(x, v, *self._geo)[1]
        a = self._accelerations(x, v, state.t)
        return StrainCoordinates(x, v, p, a, a, float(state.t))
