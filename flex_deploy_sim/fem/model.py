"""The immutable structural model built from a scenario.

The formulation is written in the inertial frame N (FORMULATION.md, "Coordinates"): every
bar node carries an absolute position ``x`` [m] and a cross-section rotation ``R = dcm_NS``;
the hub is one more rigid-body node (node 0) whose rotation is ``dcm_NB``.

Physical nodes and masters
--------------------------
Every physical node ``p`` is attached to a *master* node ``m`` (possibly itself) by the map::

    x_p = x_m + R_m d_p(t),        R_p = R_m Q_p(t)

- a node that is its own master: ``d = 0``, ``Q = I``;
- the root of bar 1 clamped to the hub at ``point_B`` with section axes ``dcm_BS``:
  ``d = point_B``, ``Q = dcm_BS`` (constant);
- the root of bar k+1 hinged to the tip of bar k (seed Part II eqs. 3.17 to 3.25, in their
  finite-rotation form): ``d = 0``, ``Q(t) = exp((offset + theta_k(t)) skew(a_k))`` with the
  axis ``a_k`` in the inner bar's tip section frame. The constraint holds exactly at position
  level, so the hinge angle error is round-off. A bar hinged to another node of any earlier
  bar is the same map onto that node;
- the root of a bar clamped to the hub at ``point_B`` (any bar of a tree): as bar 1's; a bar
  hinged to the hub at ``point_B``: ``d = point_B``, ``Q(t) = dcm_BS exp((offset +
  theta(t)) skew(a_S))`` with ``a_S = dcm_BS^T a_B``;
- in the rigid-bar model every bar node is attached to the hub with ``d_p(t)``, ``Q_p(t)``
  given by the rigid chain at the current hinge angles.

With spatial spin increments the map's linearisation is ``dx_p = dx_m - skew(R_m d_p) dth_m``,
``dth_p = dth_m`` (the report's ``T_B`` generalised), so only the masters' free degrees of
freedom are unknowns; slave nodes never drift.

Symbols: ``P`` physical nodes, ``n_el`` beam elements, ``rho_A`` [kg/m], ``rho_I`` [kg m].
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.fem import beam
from flex_deploy_sim.fem.rotations import cross, exp_so3, exp_so3_one
from flex_deploy_sim.scenario.drives import Drive, PRESCRIBED
from flex_deploy_sim.scenario.loader import Hinge


E1 = np.array([1.0, 0.0, 0.0])


@dataclass(frozen=True)
class HingeDef:
    """One prescribed hinge: the root of bar ``bar`` on a node of its parent (bar or hub).

    Attributes:
        index: hinge number (0-based), in the order of the bars; in a chain hinge k joins
            bar k and bar k + 1.
        name: hinge name, the outer bar's name followed by ``_hinge`` (``bar2_hinge``).
        inner_tip: physical node index the hinge sits on: the parent bar's node (its tip in
            a chain), or 0 (the hub).
        outer_root: physical node index of the outer bar's root.
        axis_S: unit hinge axis in the section frame it turns (the parent's at that node; a
            hub hinge's ``dcm_BS^T axis_B``), shape (3,).
        offset: rotation about the axis at hinge angle 0 [rad].
        limits: (lower, upper) hinge angle limits [rad].
        outer_nodes: indices of every physical node beyond the hinge (the outer bar and
            every bar it carries).
        bar: the outer bar's index; parent_bar: the parent bar's index, -1 for the hub.
        Q_pre: a hub hinge's root section frame at angle 0, ``dcm_BS`` (3, 3); None on a
            bar.
        drive: the hinge's ``scenario.drives.Drive`` (``PRESCRIBED``: its schedule gives the
            angle; else the angle is an unknown, ``solver.driven``).
    """

    index: int
    name: str
    inner_tip: int
    outer_root: int
    axis_S: np.ndarray
    offset: float
    limits: tuple
    outer_nodes: np.ndarray
    bar: int = 0
    parent_bar: int = 0
    Q_pre: object = None
    drive: Drive = PRESCRIBED

    @property
    def on_hub(self):
        """Whether the hinge joins its bar to the hub."""
        return self.parent_bar == -1

    @property
    def axis_inner(self):
        """The hinge axis in the frame of the node it sits on (B for the hub), shape (3,)."""
        return self.axis_S if self.Q_pre is None else self.Q_pre @ self.axis_S

    def rotation_inner(self, angle):
        """Return the outer root's frame in the inner node's frame at ``angle`` [rad]."""
        E = exp_so3(self.axis_S * (self.offset + angle))
        return E if self.Q_pre is None else self.Q_pre @ E


@dataclass(frozen=True)
class Model:
    """Reference geometry, connectivity, sections, masses and constraints (never mutated).

    Attributes:
        scenario: the validated scenario the model was built from.
        rigid: True for the rigid-bar model.
        n_nodes: number of physical nodes P (hub first when there is one).
        has_hub: whether node 0 is the hub.
        bar_nodes: per bar, an int array of its physical node indices, root to tip.
        elements: element connectivity, shape (n_el, 3).
        ref: the beam reference data of all elements (``beam.BeamRef``).
        mass_nodes: translational node mass matrix, sparse (P, P) [kg]; the full
            translational mass is ``mass_nodes (x) I_3``.
        J_nodes: material rotary inertia of each node, shape (P, 3, 3) [kg m^2].
        x0, R0: initial node positions (P, 3) [m] and rotations (P, 3, 3).
        master: master node of each physical node, shape (P,).
        is_master: bool mask, shape (P,).
        d_static, Q_static: constant part of the slave map (clamps), shapes (P, 3), (P, 3, 3).
        hinges: tuple of ``HingeDef``.
        chain_d, chain_Q: rigid-chain data (see ``rigid_chain``).
        free_dofs: indices into the 6P physical dof vector of the free master dofs.
        L_char: characteristic length (total bar length) [m].
        total_mass: total mass [kg].
        deploy_axis_B: the deployment axis in the base frame (first hinge axis or z).
        bar_parent: per bar, its parent bar's index, -1 for the hub, -2 for the root of a
            structure without a hub (tuple of int).
        bar_attach: per bar, the physical node its root is attached to (-1: the hub's
            point or none), tuple of int.
        bar_hinge: per bar, the index of its hinge (-1: clamped or free), tuple of int.
        bar_chain_link: per bar, whether it hangs on the previous bar's tip (tuple of bool).
        bar_base_point, bar_base_dcm: per bar on the hub (or the free root), the root point
            [m] and section frame at hinge angle 0 in the base frame, shapes (n_bars, 3),
            (n_bars, 3, 3) (zeros / identity for the others).
        bar_tips: per bar, the physical node of its tip, shape (n_bars,).
    """

    scenario: object
    rigid: bool
    n_nodes: int
    has_hub: bool
    bar_nodes: tuple
    elements: np.ndarray
    ref: object
    mass_nodes: object
    J_nodes: np.ndarray
    x0: np.ndarray
    R0: np.ndarray
    master: np.ndarray
    is_master: np.ndarray
    d_static: np.ndarray
    Q_static: np.ndarray
    hinges: tuple
    bar_lengths: np.ndarray
    bar_dcm_first: np.ndarray
    bar_root_point: np.ndarray
    free_dofs: np.ndarray
    L_char: float
    total_mass: float
    deploy_axis_B: np.ndarray
    hub_translation_fixed: bool
    hub_rotation_prescribed: bool
    hub_axis_B: np.ndarray
    tip_node: int
    elem_dofs: np.ndarray
    mass_rows: np.ndarray
    mass_cols: np.ndarray
    mass_vals: np.ndarray
    element_scatter: object
    master_scatter: object
    bar_parent: tuple = ()
    bar_attach: tuple = ()
    bar_hinge: tuple = ()
    bar_chain_link: tuple = ()
    bar_base_point: np.ndarray = None
    bar_base_dcm: np.ndarray = None
    bar_tips: np.ndarray = None

    @property
    def is_chain(self):
        """Whether the bars form the seed report's chain (every bar on the previous tip)."""
        return all(self.bar_chain_link[1:]) and self.bar_parent[0] < 0 and \
            self.bar_hinge[0] < 0

    @property
    def hub_arms(self):
        """Indices of the bars attached to the hub (or the free root), in order."""
        return tuple(k for k, p in enumerate(self.bar_parent) if p < 0)

    @property
    def driven_hinges(self):
        """Indices of the hinges whose drive is not prescribed (tuple of int)."""
        return tuple(h.index for h in self.hinges if h.drive.free)

    @property
    def hinge_names(self):
        """Names of the hinges, in order (tuple of str)."""
        return tuple(h.name for h in self.hinges)

    @property
    def n_free(self):
        """Number of unknowns of the Newton iteration."""
        return int(self.free_dofs.size)


def rigid_chain(model, angles, rates, accels):
    """Rigid kinematics of every bar node of the tree in the base frame (B, or N without a hub).

    Args:
        model: the ``Model``.
        angles, rates, accels: hinge angles [rad], rates [rad/s], accelerations [rad/s^2],
            each shape (n_hinges,).

    Returns:
        ``(d, dd, ddd, Q, W, A)``: node offsets from the base point, their first and second
        time derivatives, all in the base frame, shape (P, 3) [m, m/s, m/s^2]; the section
        rotations relative to the base frame ``Q`` (P, 3, 3); and ``Q``'s material angular
        velocity ``W`` (Q^T dQ/dt = skew(W)) and its derivative ``A``, shape (P, 3).
        Hub rows (node 0) are zero / identity. Bar by bar: a bar on the previous bar's tip
        starts where that bar ended; a bar on another node starts with that node's values;
        a bar on the hub at its point and frame, at rest in the base frame.
    """
    P = model.n_nodes
    d = np.zeros((P, 3))
    dd = np.zeros((P, 3))
    ddd = np.zeros((P, 3))
    Q = np.tile(np.eye(3), (P, 1, 1))
    W = np.zeros((P, 3))
    A = np.zeros((P, 3))
    c = model.bar_root_point.copy()
    c_d = np.zeros(3)
    c_dd = np.zeros(3)
    Qk = model.bar_dcm_first.copy()
    Wk = np.zeros(3)
    Ak = np.zeros(3)
    for k, nodes in enumerate(model.bar_nodes):
        if k > 0 and not model.bar_chain_link[k]:
            q = model.bar_attach[k]
            if q < 0:
                c, Qk = model.bar_base_point[k].copy(), model.bar_base_dcm[k].copy()
                c_d, c_dd, Wk, Ak = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
            else:
                c, c_d, c_dd, Qk, Wk, Ak = (d[q].copy(), dd[q].copy(), ddd[q].copy(),
                                            Q[q].copy(), W[q].copy(), A[q].copy())
        j = model.bar_hinge[k]
        if j >= 0:
            h = model.hinges[j]
            E = exp_so3(h.axis_S * (h.offset + angles[j]))
            a = h.axis_S
            Wk_in = E.T @ Wk
            Ak = E.T @ Ak - rates[j] * cross(a, Wk_in) + accels[j] * a
            Wk = Wk_in + rates[j] * a
            Qk = Qk @ E
        n = nodes.size
        s = np.linspace(0.0, model.bar_lengths[k], n)
        r_S = np.outer(s, E1)
        d[nodes] = c + r_S @ Qk.T
        w_r = cross(Wk, r_S)
        dd[nodes] = c_d + w_r @ Qk.T
        ddd[nodes] = c_dd + (cross(Ak, r_S) + cross(Wk, w_r)) @ Qk.T
        Q[nodes] = Qk
        W[nodes] = Wk
        A[nodes] = Ak
        tip = E1 * model.bar_lengths[k]
        w_t = cross(Wk, tip)
        c = c + Qk @ tip
        c_d = c_d + Qk @ w_t
        c_dd = c_dd + Qk @ (cross(Ak, tip) + cross(Wk, w_t))
    return d, dd, ddd, Q, W, A


def rigid_pose(model, angles):
    """Return ``(d, Q)`` of :func:`rigid_chain` at these hinge angles, without the rates.

    ``d``: node offsets from the base point in the base frame, shape (P, 3) [m]; ``Q``: the
    section rotations relative to the base frame, (P, 3, 3). ``rigid_chain``'s arithmetic
    without the derivatives it also computes, and with the hinge rotations of
    ``exp_so3_one``: equal to it to round-off. :class:`RigidPose` keeps what does not
    depend on the angles, for a caller that asks often.
    """
    return RigidPose(model)(angles)


class RigidPose:
    """:func:`rigid_pose` of one model: ``RigidPose(model)(angles)`` returns ``(d, Q)``.

    The bars' straight node offsets in their own frames are computed once.
    """

    def __init__(self, model):
        self.model = model
        self.r_S = [np.outer(np.linspace(0.0, model.bar_lengths[k], nodes.size), E1)
                    for k, nodes in enumerate(model.bar_nodes)]
        self.tips = [E1 * length for length in model.bar_lengths]
        self._Q0 = np.tile(np.eye(3), (model.n_nodes, 1, 1))
        # A bar's nodes as a slice when they are consecutive (they are: bar by bar).
        self.rows = [slice(int(n[0]), int(n[-1]) + 1) if n.size and np.array_equal(
            n, np.arange(n[0], n[-1] + 1)) else n for n in model.bar_nodes]
        self.hinge_turns = [(h.axis_S, h.offset) for h in model.hinges]

    def __call__(self, angles):
        """Return ``(d, Q)`` at the hinge angles ``angles`` [rad], shape (n_hinges,)."""
        model = self.model
        d = np.zeros((model.n_nodes, 3))
        Q = self._Q0.copy()
        c = model.bar_root_point.copy()
        Qk = model.bar_dcm_first.copy()
        for k, rows in enumerate(self.rows):
            if k > 0 and not model.bar_chain_link[k]:
                q = model.bar_attach[k]
                if q < 0:
                    c, Qk = model.bar_base_point[k].copy(), model.bar_base_dcm[k].copy()
                else:
                    c, Qk = d[q].copy(), Q[q].copy()
            j = model.bar_hinge[k]
            if j >= 0:
                axis, offset = self.hinge_turns[j]
                Qk = Qk @ exp_so3_one(axis * (offset + angles[j]))
            d[rows] = c + self.r_S[k] @ Qk.T
            Q[rows] = Qk
            c = c + Qk @ self.tips[k]
        return d, Q


def rigid_tip(model, angles):
    """Return the outermost tip's offset (3,) [m] and section rotation (3, 3), rigid chain.

    The same as row ``model.tip_node`` of ``rigid_chain``'s ``d`` and ``Q`` at these hinge
    angles (zero rates), without the rates and the other nodes.
    """
    if not model.is_chain:
        d, Q = RigidPose(model)(angles)
        return d[model.tip_node], Q[model.tip_node]
    c = model.bar_root_point.copy()
    Qk = model.bar_dcm_first.copy()
    for k in range(len(model.bar_nodes)):
        if k > 0:
            h = model.hinges[k - 1]
            Qk = Qk @ exp_so3(h.axis_S * (h.offset + angles[k - 1]))
        if k < len(model.bar_nodes) - 1:
            c = c + Qk[:, 0] * model.bar_lengths[k]
    return c + Qk[:, 0] * model.bar_lengths[-1], Qk


def build_model(scenario):
    """Build the immutable ``Model`` of a validated ``Scenario``.

    Raises:
        ScenarioError: for combinations the model cannot represent (a rigid model without a
            hub).
    """
    rigid = scenario.model == 'rigid'
    has_hub = scenario.hub is not None
    if rigid and not has_hub:
        raise ScenarioError('model: rigid needs a hub (the rigid bars are slaved to it), '
                            'got no hub', scenario.source, 'model')
    if not rigid and not scenario.solver.rotary_inertia:
        raise ScenarioError('solver.rotary_inertia: false is only valid with model: rigid (the '
                            'elastic nodes need their rotary inertia), got model: elastic',
                            scenario.source, 'solver.rotary_inertia')
    bars = scenario.bars
    offset = 1 if has_hub else 0
    bar_nodes = []
    start = offset
    for bar in bars:
        n = 2 * bar.n_elements + 1
        bar_nodes.append(np.arange(start, start + n))
        start += n
    P = start
    conn0 = bars[0].connection
    if has_hub:
        root_point = np.asarray(conn0.point_B, dtype=float)
        dcm_first = np.asarray(conn0.dcm_BS, dtype=float)
    else:
        root_point = np.asarray(conn0.position_N, dtype=float)
        dcm_first = np.asarray(conn0.dcm_NS, dtype=float)
    # The tree: each bar's parent, attachment node, hinge and base frame.
    n_bars = len(bars)
    bar_parent, bar_attach, bar_hinge, chain_link = [], [], [], []
    base_point = np.zeros((n_bars, 3))
    base_dcm = np.tile(np.eye(3), (n_bars, 1, 1))
    hinged = []
    for k, bar in enumerate(bars):
        c = bar.connection
        is_hinge = isinstance(c, Hinge)
        if is_hinge:
            parent = c.parent_index
            link = bool(c.chain_link)
        else:
            parent = -1 if has_hub else -2
            link = False
        bar_parent.append(int(parent))
        chain_link.append(link)
        bar_attach.append(int(bar_nodes[parent][c.node]) if parent >= 0 else -1)
        bar_hinge.append(len(hinged) if is_hinge else -1)
        if is_hinge:
            hinged.append(k)
        if parent < 0:
            if has_hub:             # a clamp or a hub hinge: point_B, dcm_BS
                base_point[k], base_dcm[k] = c.point_B, c.dcm_BS
            else:                   # the free root of a structure without a hub
                base_point[k], base_dcm[k] = c.position_N, c.dcm_NS
    descendants = [[k] for k in range(n_bars)]
    for k in range(n_bars - 1, -1, -1):
        if bar_parent[k] >= 0:
            descendants[bar_parent[k]] += descendants[k]
    hinges = []
    for j, k in enumerate(hinged):
        c = bars[k].connection
        outer = np.concatenate([bar_nodes[i] for i in sorted(descendants[k])])
        if c.on_hub:
            axis_S = np.asarray(c.dcm_BS, dtype=float).T @ np.asarray(c.axis, dtype=float)
            axis_S = axis_S / np.linalg.norm(axis_S)
            q_pre = np.asarray(c.dcm_BS, dtype=float)
            inner = 0
        else:
            axis_S = np.asarray(c.axis, dtype=float)
            q_pre = None
            inner = bar_attach[k]
        hinges.append(HingeDef(
            index=j, name=f'{bars[k].name}_hinge', inner_tip=int(inner),
            outer_root=int(bar_nodes[k][0]), axis_S=axis_S, offset=float(c.offset),
            limits=tuple(float(v) for v in c.limits), outer_nodes=outer, bar=k,
            parent_bar=int(c.parent_index), Q_pre=q_pre, drive=c.drive))
    bar_lengths = np.array([b.length for b in bars], dtype=float)
    topology = dict(bar_parent=tuple(bar_parent), bar_attach=tuple(bar_attach),
                    bar_hinge=tuple(bar_hinge), bar_chain_link=tuple(chain_link),
                    bar_base_point=base_point, bar_base_dcm=base_dcm)
    if has_hub:
        hub = scenario.hub
        rot_axis = np.asarray(hub.rotation_axis_B, dtype=float)
    else:
        rot_axis = np.array([0.0, 0.0, 1.0])
    if not hinges:
        deploy_axis = np.array([0.0, 0.0, 1.0])
    elif hinges[0].on_hub:
        deploy_axis = np.asarray(bars[hinged[0]].connection.axis, dtype=float)
    elif hinges[0].parent_bar == 0:
        deploy_axis = dcm_first @ hinges[0].axis_S
    else:
        deploy_axis = None          # from the initial pose, below

    # Preliminary model for the rigid chain (geometry only).
    proto = _Proto(P, bar_nodes, hinges, bar_lengths, dcm_first, root_point, topology)
    angles0 = np.array([bars[k].connection.initial_angle for k in hinged], dtype=float)
    zeros = np.zeros_like(angles0)
    d0, _, _, Q0, _, _ = rigid_chain(proto, angles0, zeros, zeros)
    if deploy_axis is None:
        deploy_axis = Q0[hinges[0].inner_tip] @ hinges[0].axis_S
    x0 = np.zeros((P, 3))
    R0 = np.tile(np.eye(3), (P, 1, 1))
    if has_hub:
        x_hub = np.asarray(scenario.hub.position_N, dtype=float)
        R_hub = _initial_hub_attitude(scenario)
        x0[0] = x_hub
        R0[0] = R_hub
        x0[offset:] = x_hub + d0[offset:] @ R_hub.T
        R0[offset:] = R_hub @ Q0[offset:]
    else:
        x0[:] = d0
        R0[:] = Q0

    # Elements and sections.
    elements = []
    C_N, C_M, rho_A, rho_I = [], [], [], []
    for k, bar in enumerate(bars):
        nodes = bar_nodes[k]
        for e in range(bar.n_elements):
            elements.append(nodes[2 * e:2 * e + 3])
            C_N.append(bar.section.C_N)
            C_M.append(bar.section.C_M)
            rho_A.append(bar.section.rho_A)
            rho_I.append(bar.section.rho_I)
    elements = np.array(elements, dtype=int)
    ref = beam.make_reference(x0[elements], R0[elements], np.array(C_N), np.array(C_M),
                              np.array(rho_A), np.array(rho_I))
    M_e = beam.mass_matrix(ref)
    J_e = beam.lumped_rotary_inertia(ref)
    if not scenario.solver.rotary_inertia:
        J_e = np.zeros_like(J_e)
    rows = np.repeat(elements, 3, axis=1).ravel()
    cols = np.tile(elements, (1, 3)).ravel()
    vals = M_e.ravel()
    J_diag = np.zeros((P, 3))
    np.add.at(J_diag, elements, J_e)
    J_nodes = np.einsum('pi,ij->pij', J_diag, np.eye(3))
    total_mass = float(M_e.sum())
    if has_hub:
        hub = scenario.hub
        rows = np.concatenate([rows, [0]])
        cols = np.concatenate([cols, [0]])
        vals = np.concatenate([vals, [hub.mass]])
        J_nodes[0] += np.asarray(hub.inertia_B, dtype=float)
        total_mass += hub.mass
    mass_nodes = sp.csr_matrix(sp.coo_matrix((vals, (rows, cols)), shape=(P, P)))

    # Masters and static slave maps.
    master = np.arange(P)
    d_static = np.zeros((P, 3))
    Q_static = np.tile(np.eye(3), (P, 1, 1))
    if rigid:
        master[:] = 0
    else:
        for k in range(n_bars):
            if bar_parent[k] == -1:
                r0 = bar_nodes[k][0]
                master[r0] = 0
                d_static[r0] = base_point[k]
                Q_static[r0] = base_dcm[k]
        for h in hinges:
            master[h.outer_root] = h.inner_tip
    is_master = master == np.arange(P)

    hub_fixed = bool(has_hub and scenario.hub.translation_fixed)
    hub_presc = bool(has_hub and scenario.hub.rotation_mode == 'prescribed')
    free = np.zeros((P, 6), dtype=bool)
    free[is_master] = True
    if hub_fixed:
        free[0, :3] = False
    if hub_presc:
        free[0, 3:] = False
    free_dofs = np.flatnonzero(free.ravel())

    elem_dofs = (6 * elements[:, :, None] + np.arange(6)[None, None, :]).reshape(-1, 18)
    # Scatter matrices (sums as sparse products, much faster than np.add.at): element node
    # vectors (3 n_el rows) onto nodes, and node vectors onto their masters.
    n_en = elements.size
    element_scatter = sp.csr_matrix((np.ones(n_en), (elements.ravel(), np.arange(n_en))),
                                    shape=(P, n_en))
    master_scatter = sp.csr_matrix((np.ones(P), (master, np.arange(P))), shape=(P, P))
    m_rows = mass_nodes.tocoo()
    return Model(
        scenario=scenario, rigid=rigid, n_nodes=P, has_hub=has_hub,
        bar_nodes=tuple(bar_nodes), elements=elements, ref=ref, mass_nodes=mass_nodes,
        J_nodes=J_nodes, x0=x0, R0=R0, master=master, is_master=is_master,
        d_static=d_static, Q_static=Q_static, hinges=tuple(hinges),
        bar_lengths=bar_lengths, bar_dcm_first=dcm_first, bar_root_point=root_point,
        free_dofs=free_dofs, L_char=float(bar_lengths.sum()), total_mass=total_mass,
        deploy_axis_B=deploy_axis / np.linalg.norm(deploy_axis),
        hub_translation_fixed=hub_fixed, hub_rotation_prescribed=hub_presc,
        hub_axis_B=rot_axis, tip_node=int(bar_nodes[-1][-1]), elem_dofs=elem_dofs,
        mass_rows=m_rows.row, mass_cols=m_rows.col, mass_vals=m_rows.data,
        element_scatter=element_scatter, master_scatter=master_scatter,
        bar_tips=np.array([n[-1] for n in bar_nodes], dtype=int), **topology)


class _Proto:
    """The geometry subset of a model that ``rigid_chain`` needs, before the model exists."""

    def __init__(self, P, bar_nodes, hinges, bar_lengths, dcm_first, root_point, topology):
        self.__dict__.update(topology)
        self.n_nodes = P
        self.bar_nodes = bar_nodes
        self.hinges = hinges
        self.bar_lengths = bar_lengths
        self.bar_dcm_first = dcm_first
        self.bar_root_point = root_point


def _initial_hub_attitude(scenario):
    """Return the initial ``dcm_NB`` of the hub: identity, or the orbit's initial direction."""
    orbit = scenario.orbit
    if orbit is None:
        return np.eye(3)
    # N: x radial at t = 0, y along-track, z orbit normal. B's deployment direction (x) starts
    # at the angle `initial_direction_angle` from along-track towards radial.
    alpha = orbit.initial_direction_angle
    return exp_so3(np.array([0.0, 0.0, np.pi / 2 - alpha]))
