"""The integrators' values: the state at one instant, a step's report, the initial state.

``State`` is frozen and replaced by every converged step, never mutated (its arrays are made
read-only, ``_freeze``), so a failed Newton step is thrown away with no rollback.
``StepReport`` is what one ``step(state, dt, inputs)`` call did (the integrators' contract,
``integrators`` module docstring). ``initial_state`` builds the scenario's state at ``t0``.
"""

from dataclasses import dataclass, fields
from types import SimpleNamespace

import numpy as np

from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem.observables import momenta
from flex_deploy_sim.solver.linear import lu_solver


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
        hinges: the driven hinges' ``HingeState`` (``solver.driven``), or None when every
            hinge is prescribed.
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
    hinges: object = None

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
        at_floor: True when the step (one of its substeps) converged at the round-off floor
            (``newton.FLOOR_REASON``): its residual stopped falling near the round-off of
            the strains, the node sums or the iterate itself (``integrators.residual_floor``,
            ``iterate_floor``), or met a tolerance that round-off had raised; it is as low as
            round-off allows, not necessarily ``residual_tol`` times the force scale.
    """

    converged: bool
    t: float
    dt: float
    iterations: int
    step_cuts: int
    residual_norms: tuple
    reason: str = ''
    at_floor: bool = False


def _initial_kinematics(model, maps, R, omega_N, dd, Wc):
    """Return ``physical_kinematics`` of the initial pose turning at ``omega_N`` (3,) [rad/s].

    The base (hub, or the free bar's root) turns at ``omega_N`` (in N) and the bars follow it
    rigidly, plus the hinge motion's node velocities ``dd`` (P, 3) [m/s, in the base frame]
    and material rates ``Wc`` (P, 3) [rad/s] (``rigid_chain``); accelerations zero. In orbit
    the system's centre of mass is moved to the origin of N, at rest. Linear in
    ``omega_N``. Returns ``(x, R, v, W, a, A, arm)`` as ``physical_kinematics`` does.
    """
    sc = model.scenario
    P = model.n_nodes
    x = model.x0.copy()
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
    return dyn.physical_kinematics(model, maps, x, R.copy(), v, W, a, A)


def zero_momentum_rate(model, kinematics):
    """Return the hub's initial rate (3,) [rad/s, in B] that cancels the bars' momentum.

    ``kinematics(omega_N)``: the initial ``(x, R, v, W, ...)`` with the hub turning at
    ``omega_N`` (3,) [rad/s, in N] (``_initial_kinematics``; without the orbit rate: the
    momentum is the one relative to the frame ``orbit.initial_rate`` selects, which turns
    rigidly with the structure). The angular momentum ``H`` is measured as the momentum
    observable measures it (``fem.observables.momenta``: about the hub centre when its
    translation is fixed, else about the system's centre of mass, node masses and rotary
    inertias). ``H`` is affine in ``omega_N``: ``H = H_0 + I_sys omega_N``, ``H_0`` the
    hinges' share; ``I_sys`` (3, 3), the whole structure's inertia turning rigidly, is built
    column by column, and ``omega_N = -I_sys^-1 H_0``. Exactly zero when ``H_0`` is (hinges
    at rest at t = 0, as the cycloidal schedule starts), so such runs are unchanged.
    """
    def momentum(omega_N):
        x, R, v, W = kinematics(omega_N)[:4]
        return momenta(model, SimpleNamespace(x=x, R=R, v=v, W=W))[1]

    h0 = momentum(np.zeros(3))
    if not np.any(h0):
        return np.zeros(3)
    inertia = np.column_stack([momentum(e) - h0 for e in np.eye(3)])
    omega_N = np.linalg.solve(inertia, -h0)
    return model.R0[0].T @ omega_N


def _freeze(*arrays):
    """Make the given ndarrays read-only (other values are skipped)."""
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.setflags(write=False)


def initial_state(model, inputs, t0=0.0):
    """Return the state at ``t0``: the scenario's initial pose, rates and consistent accelerations.

    Velocities: the base (hub, or the free bar's root) turns at the hub's ``initial_rate``
    (plus the orbit rate ``n`` about the orbit normal when ``orbit.initial_rate: lvlh``, or the
    prescribed hub rate); the bars follow it rigidly with the hinge rates of the schedules.
    With ``hub.initial_rate: zero_momentum`` the hub rate is the one that cancels the
    angular momentum of the bars' motion (``zero_momentum_rate``). In orbit the system's
    centre of mass is put at the origin of N at rest. Accelerations solve the equations of
    motion at ``t0`` (linear in the accelerations).
    """
    sc = model.scenario
    P = model.n_nodes
    R = model.R0.copy()
    th, th_d, th_dd = inputs.hinge_motion(t0)
    _, dd, _, _, Wc, _ = dyn.rigid_chain(model, th, th_d, th_dd)
    maps = dyn.slave_maps(model, inputs, t0)

    def kinematics(omega_N):
        return _initial_kinematics(model, maps, R, omega_N, dd, Wc)

    omega_N = np.zeros(3)
    if model.has_hub:
        hub = sc.hub
        if model.hub_rotation_prescribed:
            R[0], W0, _ = dyn.hub_prescribed(model, inputs, t0)
            omega_N = R[0] @ W0
        else:
            rate_B = np.asarray(hub.initial_rate_B, dtype=float)
            if getattr(hub, 'zero_momentum', False):
                rate_B = zero_momentum_rate(model, kinematics)
            omega_N = R[0] @ rate_B
    if sc.orbit is not None and sc.orbit.initial_rate == 'lvlh':
        omega_N = omega_N + np.array([0.0, 0.0, sc.orbit.mean_motion])
    x, R, v, W, a, A, arm = kinematics(omega_N)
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
        sol = -lu_solver(T.T @ K @ T)(r)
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
