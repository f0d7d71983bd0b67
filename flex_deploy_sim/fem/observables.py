"""What a user reads off a state: hub attitude, node poses, hinges, tip deflection, invariants.

Frames: N inertial (or the orbiting inertial frame centred on the system's centre of mass),
B hub body, S cross-section (e1 along the bar axis). ``quat_NB`` is ``[x, y, z, w]`` (ROS
order) of ``dcm_NB``, which maps B components to N components.
"""

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem.model import rigid_tip, RigidPose
from flex_deploy_sim.fem.rotations import cross, log_so3, quat_from_dcm


@dataclass(frozen=True)
class Observation:
    """The observables of one state (all SI).

    Attributes:
        t: time [s].
        hub_position_N: base node position in N [m].
        hub_velocity_N: base node velocity in N [m/s].
        hub_quat_NB: base node attitude, quaternion [x, y, z, w].
        omega_BN_B: base node angular velocity in B [rad/s].
        hub_angle: unwrapped rotation about the deployment axis since t = 0 [rad]; relative to
            the LVLH frame in orbit (the orbit rate n t subtracted).
        hub_rate: ``omega_BN_B`` about the deployment axis [rad/s] (LVLH-relative in orbit).
        node_positions_N: every bar node, bar by bar, root to tip, shape (n, 3) [m].
        node_quats_NS: their section attitudes, shape (n, 4).
        hinge_angles: prescribed relative angles [rad].
        hinge_rates: prescribed relative rates [rad/s].
        hinge_torques: drive torque each hinge motor supplies about its axis on the outer bar
            [N m].
        newton_iterations: Newton iterations of the step that produced the state.
        step_cuts: step cuts of the step that produced the state.

    The properties (the hinge error, the tip deflections, the momenta and the energies) are
    computed when first read (from the state, which is never mutated, and the hinge angles of
    the observation): a caller that reads only the poses (the node's samples) does not pay
    for them, one that reads them gets the same values.
    """

    t: float
    hub_position_N: np.ndarray
    hub_velocity_N: np.ndarray
    hub_quat_NB: np.ndarray
    omega_BN_B: np.ndarray
    hub_angle: float
    hub_rate: float
    node_positions_N: np.ndarray
    node_quats_NS: np.ndarray
    hinge_angles: np.ndarray
    hinge_rates: np.ndarray
    hinge_torques: np.ndarray
    newton_iterations: int
    step_cuts: int
    derived: object = field(default=None, repr=False, compare=False)

    @property
    def hinge_error(self):
        """Largest rotation between the actual and the prescribed relative orientation [rad].

        Over all hinges (``hinge_error``).
        """
        return self.derived.hinge_error

    @property
    def tip_deflection(self):
        """Elastic deflection of the outermost tip [m] (``tip_deflection``)."""
        return self.derived.tip_deflection

    @property
    def tip_deflections(self):
        """Elastic deflection of every bar's tip [m], shape (n_bars,) (``tip_deflections``)."""
        return self.derived.tip_deflections

    @property
    def linear_momentum_N(self):
        """Linear momentum in N [kg m/s], shape (3,) (``momenta``)."""
        return self.derived.momenta[0]

    @property
    def angular_momentum_N(self):
        """Angular momentum in N [kg m^2/s], shape (3,) (``momenta``).

        About the fixed hub centre, or about the system's centre of mass when the hub is free
        or absent.
        """
        return self.derived.momenta[1]

    @property
    def kinetic_energy(self):
        """Kinetic energy [J]."""
        return self.derived.energies[0]

    @property
    def strain_energy(self):
        """Strain energy [J]."""
        return self.derived.energies[1]

    @property
    def potential_energy(self):
        """Gravity-gradient potential energy [J]."""
        return self.derived.energies[2]

    @property
    def energy(self):
        """Total mechanical energy [J]."""
        return self.kinetic_energy + self.strain_energy + self.potential_energy


class _Derived:
    """The observables of a state computed when first read (``Observation``)."""

    def __init__(self, model, state, angles):
        self.model, self.state, self.angles = model, state, angles

    @cached_property
    def hinge_error(self):
        return hinge_error(self.model, self.state, self.angles)

    @cached_property
    def tip_deflection(self):
        return tip_deflection(self.model, self.state, self.angles)

    @cached_property
    def tip_deflections(self):
        return tip_deflections(self.model, self.state, self.angles)

    @cached_property
    def momenta(self):
        return momenta(self.model, self.state)

    @cached_property
    def energies(self):
        return energies(self.model, self.state)


def hinge_torques(model, state):
    """Drive torque of every hinge motor [N m], from the converged step's node residuals.

    The residual (inertia + internal - applied) summed over all nodes beyond hinge k is what
    the inner side applies to the outer side; its moment about the hinge point projected on
    the hinge axis is the motor torque (FORMULATION.md, "The hinge's drive torque").
    """
    out = np.zeros(len(model.hinges))
    for k, h in enumerate(model.hinges):
        nodes = h.outer_nodes
        arm = state.arm_origin[nodes] - state.arm_origin[h.outer_root]
        m = state.reaction_m[nodes].sum(0) + cross(arm, state.reaction_x[nodes]).sum(0)
        axis_N = state.R[h.inner_tip] @ h.axis_inner
        out[k] = float(axis_N @ m)
    return out


def hinge_error(model, state, angles):
    """Largest rotation angle between actual and prescribed hinge orientation [rad]."""
    err = 0.0
    for k, h in enumerate(model.hinges):
        rel = h.rotation_inner(angles[k]).T @ state.R[h.inner_tip].T @ state.R[h.outer_root]
        err = max(err, float(np.linalg.norm(log_so3(rel))))
    return err


def tip_deflection(model, state, angles):
    """Elastic deflection of the outermost tip [m], in the hub frame.

    The tip's offset from where a rigid structure with the same hub pose and hinge angles
    would put it, resolved in B along ``axis x e_bar``: perpendicular to the rigid outer bar's
    direction ``e_bar``, in the plane normal to the deployment axis, positive in the sense of
    positive rotation about that axis (a beam lagging a positive spin-up is negative).
    NaN without a hub.
    """
    if not model.has_hub:
        return float('nan')
    d_tip, Q_tip = rigid_tip(model, angles)
    p = model.tip_node
    R_hub = state.R[0]
    delta_B = R_hub.T @ (state.x[p] - state.x[0]) - d_tip
    e_bar = Q_tip[:, 0]
    perp = cross(model.deploy_axis_B, e_bar)
    nrm = np.linalg.norm(perp)
    if nrm < 1e-12:
        return float('nan')
    return float(delta_B @ perp / nrm)


def tip_deflections(model, state, angles):
    """Elastic deflection of every bar's tip [m], in the hub frame, shape (n_bars,).

    As :func:`tip_deflection`, for each bar: its tip's offset from where the rigid structure
    (same hub pose and hinge angles) puts it, along ``deploy_axis_B x e_bar`` with
    ``e_bar`` the rigid bar's direction; positive in the sense of positive rotation about
    the deployment axis (so the two wings of a mirror-symmetric pair bend with opposite
    signs). The last bar's entry is ``tip_deflection`` of a chain. NaN without a hub, or
    for a bar along the deployment axis.
    """
    n_bars = len(model.bar_nodes)
    if not model.has_hub:
        return np.full(n_bars, np.nan)
    d, Q = RigidPose(model)(angles)
    R_hub = state.R[0]
    out = np.full(n_bars, np.nan)
    for k in range(n_bars):
        p = int(model.bar_tips[k])
        delta_B = R_hub.T @ (state.x[p] - state.x[0]) - d[p]
        perp = cross(model.deploy_axis_B, Q[p][:, 0])
        nrm = np.linalg.norm(perp)
        if nrm >= 1e-12:
            out[k] = float(delta_B @ perp / nrm)
    return out


def momenta(model, state):
    """Linear momentum (3,) [kg m/s] and angular momentum (3,) [kg m^2/s] in N.

    About the hub centre when its translation is fixed, else about the centre of mass.
    """
    Mv = model.mass_nodes @ state.v
    p = Mv.sum(0)
    if model.hub_translation_fixed:
        origin = state.x[0]
    else:
        origin = (model.mass_nodes @ state.x).sum(0) / model.total_mass
    L = cross(state.x - origin, Mv).sum(0)
    L = L + dyn.spatial_angular_momentum(model, state.R, state.W).sum(0)
    return p, L


def energies(model, state):
    """Kinetic, strain and gravity-gradient potential energy [J]."""
    Mv = model.mass_nodes @ state.v
    JW = np.einsum('pij,pj->pi', model.J_nodes, state.W)
    ke = 0.5 * float(np.sum(state.v * Mv) + np.sum(state.W * JW))
    se = dyn.strain_energy(model, state.strains)
    pe = 0.0
    orbit = model.scenario.orbit
    if orbit is not None and orbit.gravity_gradient:
        n = orbit.mean_motion
        e = dyn.radial_direction(orbit, state.t)
        Mx = model.mass_nodes @ state.x
        pe = 0.5 * n * n * float(np.sum(state.x * Mx) - 3.0 * (state.x @ e) @ (Mx @ e))
        J_N = state.R @ model.J_nodes @ np.swapaxes(state.R, 1, 2)
        pe += 0.5 * n * n * float(np.sum(3.0 * np.einsum('i,pij,j->p', e, J_N, e)
                                         - np.trace(J_N, axis1=1, axis2=2)))
    return ke, se, pe


def observe(model, inputs, state, report=None):
    """Compute the ``Observation`` of ``state`` under ``inputs``."""
    hs = getattr(state, 'hinges', None)
    if hs is None:
        angles, rates, _ = inputs.hinge_motion(state.t)
        torques = hinge_torques(model, state)
    else:
        angles, rates, torques = hs.angle, hs.rate, hs.torque.copy()
    bar_nodes = np.concatenate(model.bar_nodes)
    R0 = state.R[0]
    omega_B = state.W[0]
    axis = model.deploy_axis_B
    hub_angle = state.hub_angle
    hub_rate = float(omega_B @ axis)
    orbit = model.scenario.orbit
    if orbit is not None:
        hub_angle -= orbit.mean_motion * state.t
        hub_rate -= orbit.mean_motion
    angles = np.array(angles, dtype=float)         # a copy: the lazy observables read it
    return Observation(
        t=state.t, hub_position_N=state.x[0].copy(), hub_velocity_N=state.v[0].copy(),
        hub_quat_NB=quat_from_dcm(R0), omega_BN_B=omega_B.copy(), hub_angle=float(hub_angle),
        hub_rate=hub_rate, node_positions_N=state.x[bar_nodes].copy(),
        node_quats_NS=quat_from_dcm(state.R[bar_nodes]),
        hinge_angles=angles, hinge_rates=np.asarray(rates, float),
        hinge_torques=torques,
        newton_iterations=int(report.iterations) if report else 0,
        step_cuts=int(report.step_cuts) if report else 0,
        derived=_Derived(model, state, angles))
