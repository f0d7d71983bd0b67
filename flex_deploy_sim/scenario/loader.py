"""Scenario files: loading, validation, overrides and the immutable Scenario value.

A scenario (YAML, SI units, documented key by key in ``config/README.md``) describes a
structure and a run: an optional rigid hub, the bars from the hub outward with their sections
and connections (clamp, free root, prescribed hinge), applied loads, an optional circular
orbit, solver settings, the duration and the output decimation.

Frames: N inertial; B hub body; S a bar's cross-section frame (e1 along the bar axis, e2 and
e3 the section's principal axes). ``dcm_BS`` maps S components to B components (its columns
are e1, e2, e3 in B), ``dcm_NS`` likewise to N.

Entry points: :func:`load_scenario` (a file or a bundled scenario's name),
:func:`scenario_from_dict` (a mapping in memory), :func:`list_bundled`, and
:func:`apply_overrides` (dotted-key edits such as ``solver.dt=0.05`` or
``bars[0].elements=8``). Every problem raises :class:`~flex_deploy_sim.errors.ScenarioError`
whose message names the file, the key path, the bad value (cut to 200 characters) and what is
allowed. The limits (``MAX_*``, ``MEMORY_LIMIT``, ``RANGES``; config/README.md, "Limits")
are checked here, before anything is built: the elements and the memory estimate of the
model (``model_memory``), the step count, the YAML's expanded size, the physical ranges of
the positive floats, and the hinge limits over the whole schedule.
"""

import copy
from dataclasses import dataclass
import errno
import math
import os
from pathlib import Path
import re
import stat
import sys
from typing import Optional, Tuple

import numpy as np
import yaml

from flex_deploy_sim.errors import ScenarioError, short_repr
from flex_deploy_sim.resources import file_kind
from flex_deploy_sim.scenario.drives import Drive, DRIVE_TYPES, PRESCRIBED
from flex_deploy_sim.scenario.schedules import (_describe, _Fields, ANGLE_RANGE, check_float,
                                                check_vector, FACTOR_RANGE, FREQUENCY_RANGE,
                                                Hold, join_path, make_schedule,
                                                make_time_function, Range, RATE_RANGE,
                                                REQUIRED, SCHEDULE_TIME_RANGE, TIME_RANGE)

MODELS = ('elastic', 'rigid')
TRANSLATIONS = ('fixed', 'free')
ROTATION_MODES = ('free', 'prescribed')
CONNECTION_TYPES = ('clamp', 'free', 'hinge')
LOAD_TARGETS = ('hub', 'node')
LOAD_FRAMES = ('N', 'B', 'S')
INITIAL_DIRECTIONS = ('along_track', 'radial')
INITIAL_RATES = ('lvlh', 'inertial')
SCHEMES = ('trapezoidal', 'midpoint', 'generalized_alpha')
CONVERGENCE_TESTS = ('residual', 'increment')
PREDICTORS = ('auto', 'report', 'second_order', 'extrapolated', 'constant')
ELEMENT_TANGENTS = ('difference', 'closed_form')
TANGENT_REFRESHES = ('iteration', 'step')
REDUCED_METHODS = ('projected', 'floating', 'strain')
STRAIN_KINDS = ('bending', 'axial', 'shear')
"""The strain fields of ``reduced.method: strain`` (``reduced.strain_modes``' keys)."""
STRAIN_BASES = ('modes', 'legendre')
"""The shapes of its bending strain modes (``reduced.strain_basis``)."""
DEFAULT_STRAIN_MODES = (('bending', 6), ('axial', 2), ('shear', 4))
STRAIN_INTEGRATORS = ('yoshida4', 'midpoint')
"""The time integrators of ``reduced.method: strain`` (``reduced.integrator``)."""
MODE_KINDS = ('rigid', 'bending_in_plane', 'bending_out_of_plane', 'axial', 'torsion')
"""The kinds of a mode, by its largest share of modal kinetic energy (``fem.mode_kinds``)."""
MODE_KIND_ALIASES = {'bending': 'bending_in_plane'}
"""``bending`` in a ``reduced.modes`` mapping: the report's (planar) bending modes."""
DERIVATIVE_METHODS = ('nelson', 'static')
REDUCED_FRAMES = ('inertial', 'body')
FLOATING_NONLINEARITIES = ('cubic', 'quadratic', 'centrifugal', 'linear')

NODES_PER_ELEMENT_ADDED = 2
"""Each 3-node element adds two nodes to a bar: a bar of n elements has 2 n + 1 nodes."""

ZERO_MOMENTUM = 'zero_momentum'
"""``hub.initial_rate: zero_momentum``: the hub rate that cancels the bars' momentum at t = 0
(``solver.state.initial_state``); the default of a free hub rotation."""

# ----------------------------------------------------------------------------------------------
# Limits (config/README.md, "Limits"): what a scenario may ask for, so that a typo cannot ask
# for a model that does not fit in memory, a run that never ends or numbers the arithmetic
# cannot hold.
# ----------------------------------------------------------------------------------------------

MAX_ELEMENTS_PER_BAR = 10_000
"""Largest ``bars[k].elements``."""
MAX_ELEMENTS = 20_000
"""Largest number of elements summed over all bars."""
MEMORY_LIMIT = 2 * 1024 ** 3
"""Largest estimated memory of the model and the solver (``model_memory``) [bytes], 2 GiB.
The node's modal analysis (dense, ``fem.modes.modes_memory``) is held to the same limit."""
MAX_STEPS = 100_000_000
"""Largest step count ``duration / solver.dt`` of a run (1e8)."""
MAX_YAML_VALUES = 100_000
"""Largest number of values (scalars, lists and mappings) a scenario file or an override
expands to, every alias counted as often as it is used (the bundled files: 100 to 230)."""
MAX_FILE_BYTES = 16 * 1024 ** 2
"""Largest scenario file [bytes], 16 MiB."""

RANGES = {
    'length': Range(1e-6, 1e6, 'm'),
    'modulus': Range(1e-3, 1e16, 'Pa'),
    'shear_factor': Range(1e-3, 1e3),
    'area': Range(1e-12, 1e6, 'm^2'),
    'second_moment': Range(1e-24, 1e12, 'm^4'),
    'density': Range(1e-6, 1e6, 'kg/m^3'),
    'mass_per_length': Range(1e-12, 1e9, 'kg/m'),
    'rotary_inertia_per_length': Range(1e-30, 1e15, 'kg m'),
    'hub_mass': Range(1e-6, 1e15, 'kg'),
    'hub_inertia': Range(1e-12, 1e18, 'kg m^2'),
    'dt': Range(1e-12, 1e6, 's'),
    'altitude': Range(1.0, 1e12, 'm'),
    'earth_radius': Range(1.0, 1e12, 'm'),
    'mu': Range(1.0, 1e25, 'm^3/s^2'),
    'duration': Range(1e-12, 1e14, 's'),
    'tolerance': Range(1e-16, 1e3),
    'derivative_step': Range(1e-12, 0.1),
    'position': Range(-1e9, 1e9, 'm'),
    'direction': Range(-1e6, 1e6),
    'force': Range(-1e12, 1e12, 'N'),
    'moment': Range(-1e12, 1e12, 'N m'),
    'angle': ANGLE_RANGE,
    'rate': RATE_RANGE,
    'time': TIME_RANGE,
    'schedule_time': SCHEDULE_TIME_RANGE,
    'frequency': FREQUENCY_RANGE,
    'factor': FACTOR_RANGE,
}
"""The physical range of each float key (config/README.md, "Limits"): far enough from zero,
denormal and overflowing numbers that every product the model forms is a normal float. The
positive keys first; then the signed ones, of a vector's every component: ``position``
(``hub.position``, a clamp's ``point``, a free root's ``position``), ``direction``
(``direction``, ``up``, the hinge and hub rotation axes: normalised on loading), the loads'
``force`` and ``moment``, ``angle`` (offsets, initial angles, limits, schedule values,
phases, the orbit's initial direction), ``rate`` (the hub's initial rate, a spin-up's
``omega_s``), ``time`` (a schedule's ``start``, a window's ``t_on`` and ``t_off``),
``frequency`` (a sine's ``omega``) and ``factor`` (a time function's ``scale``,
``amplitude`` and ``peak``)."""

MAX_ITERATIONS = 1000
"""Largest ``solver.max_iterations``."""
MAX_STEP_CUTS = 50
"""Largest ``solver.max_step_cuts`` (a step cut 50 times is 1e-15 of ``solver.dt``)."""
MAX_NODES = NODES_PER_ELEMENT_ADDED * MAX_ELEMENTS_PER_BAR + 1
"""Largest ``|loads[i].node|`` (the nodes of the largest bar)."""
MAX_MODES = 10_000
"""Largest ``reduced.n_modes``."""

# Memory estimate (``model_memory``), per node and per element [bytes], calibrated against the
# peak memory of a run (2 bars of 50 to 800 elements: 18 kB per element measured, 25 kB
# estimated). Model: positions, rotations, inertias, slave maps (per node); the elements'
# reference data and mass triplets. Solver: the element tangents' triplets (18 x 18 values,
# twice: tangent and mass) and the reduced tangent's band LU, 6 dofs a node times 3 kl + 1
# values, kl = 17 (an element couples 3 nodes' dofs).
_BYTES_PER_NODE_MODEL = 48 * 8
_BYTES_PER_ELEMENT_MODEL = 400 * 8
_BYTES_PER_ELEMENT_SOLVER = 2 * 18 * 18 * 24
_BAND_HALF_WIDTH = 17
_BYTES_PER_NODE_SOLVER = 6 * (3 * _BAND_HALF_WIDTH + 1) * 8

_TOP_KEYS = ('name', 'description', 'model', 'duration', 'output', 'hub', 'bars', 'loads',
             'orbit', 'solver', 'reduced')
_OUTPUT_KEYS = ('decimation',)
_HUB_KEYS = ('mass', 'inertia', 'translation', 'position', 'initial_rate', 'rotation')
_ROTATION_KEYS = ('mode', 'axis', 'schedule')
_BAR_KEYS = ('name', 'length', 'elements', 'section', 'connection')
_SECTION_KEYS = ('E', 'G', 'shear_factor', 'A', 'Iy', 'Iz', 'J', 'density', 'mass_per_length',
                 'rotary_inertia_per_length')
_CONNECTION_KEYS = {
    'clamp': ('type', 'parent', 'point', 'direction', 'up'),
    'free': ('type', 'position', 'direction', 'up'),
    'hinge': ('type', 'parent', 'node', 'axis', 'offset', 'initial_angle', 'limits',
              'schedule', 'drive'),
    'hub_hinge': ('type', 'parent', 'point', 'direction', 'up', 'axis', 'offset',
                  'initial_angle', 'limits', 'schedule', 'drive'),
}
_DRIVE_KEYS = ('type', 'stiffness', 'free_angle', 'damping', 'friction', 'motor', 'stops',
               'latch')
_FRICTION_KEYS = ('torque', 'rate')
_MOTOR_KEYS = ('torque', 'scale', 'limit', 'speed_limit')
_STOP_KEYS = ('stiffness', 'damping')
TORQUE_RANGE = Range(-1e12, 1e12, 'N m')
"""The range of a drive's torques and the factor of a motor's torque function."""
COEFFICIENT_RANGE = Range(0.0, 1e15)
"""The range of a drive's stiffness [N m/rad] and damping [N m s/rad] coefficients."""
HUB_PARENT = 'hub'
"""``connection.parent: hub``: the bar is attached to the hub."""
_LOAD_KEYS = ('target', 'bar', 'node', 'frame', 'force', 'moment', 'time_function')
_ORBIT_KEYS = ('altitude', 'mu', 'earth_radius', 'initial_direction', 'initial_rate',
               'gravity_gradient')
_REDUCED_KEYS = ('method', 'modes', 'derivatives', 'derivative_method', 'update_every',
                 'frame', 'n_modes', 'kinds', 'nonlinearity', 'derivative_step',
                 'strain_modes', 'strain_basis', 'segments', 'gauss_points', 'integrator')
_SOLVER_KEYS = ('scheme', 'dt', 'convergence', 'residual_tol', 'increment_tol',
                'max_iterations', 'max_step_cuts', 'predictor', 'rotary_inertia',
                'tangent_reuse', 'tangent_refresh', 'element_tangent', 'rho_inf')

_E1 = (1.0, 0.0, 0.0)
_E3 = (0.0, 0.0, 1.0)
_ZERO3 = (0.0, 0.0, 0.0)
_TWO_PI = 2.0 * math.pi
# A direction shorter than this, or an `up` within this (relative) of `direction`, is rejected.
_TINY = 1e-12
_PARALLEL_TOL = 1e-9
# Relative tolerance of Scenario equality (directions are re-normalised on every load).
_EQ_RTOL = 1e-12
_EQ_ATOL = 1e-14


def _frozen(array):
    """Return a read-only float copy of ``array``."""
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out


# ----------------------------------------------------------------------------------------------
# The Scenario value
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Section:
    """Cross-section and material of a bar (SI).

    ``E``, ``G`` [Pa]; ``shear_factor`` k [-]; ``A`` [m^2]; ``Iy``, ``Iz``, ``J`` [m^4];
    ``rho_A`` mass per length [kg/m]; ``rho_I`` rotary inertia per length
    ``[rho_J, rho_Iy, rho_Iz]`` [kg m], shape (3,).
    """

    E: float
    G: float
    shear_factor: float
    A: float
    Iy: float
    Iz: float
    J: float
    rho_A: float
    rho_I: np.ndarray

    @property
    def EA(self):
        """Axial stiffness E A [N]."""
        return self.E * self.A

    @property
    def GA(self):
        """Shear stiffness k G A [N] (with the shear factor)."""
        return self.shear_factor * self.G * self.A

    @property
    def GJ(self):
        """Torsional stiffness G J [N m^2]."""
        return self.G * self.J

    @property
    def EI_y(self):
        """Bending stiffness about e2, E Iy [N m^2]."""
        return self.E * self.Iy

    @property
    def EI_z(self):
        """Bending stiffness about e3, E Iz [N m^2]."""
        return self.E * self.Iz

    @property
    def C_N(self):
        """Force stiffnesses ``(EA, kGA, kGA)`` along (e1, e2, e3), shape (3,) [N]."""
        return _frozen([self.EA, self.GA, self.GA])

    @property
    def C_M(self):
        """Moment stiffnesses ``(GJ, EI_y, EI_z)`` about (e1, e2, e3), shape (3,) [N m^2]."""
        return _frozen([self.GJ, self.EI_y, self.EI_z])

    def to_dict(self):
        """Return the scenario mapping (mass given per length, rotary inertia as 3 values)."""
        return {'E': self.E, 'G': self.G, 'shear_factor': self.shear_factor, 'A': self.A,
                'Iy': self.Iy, 'Iz': self.Iz, 'J': self.J, 'mass_per_length': self.rho_A,
                'rotary_inertia_per_length': self.rho_I.tolist()}


@dataclass(frozen=True)
class Clamp:
    """A bar clamped to the hub: root at ``point_B`` [m], shape (3,); section frame ``dcm_BS``.

    ``dcm_BS`` (3, 3) maps S to B components; its columns are e1 (bar axis), e2 = e3 x e1, e3
    (the ``up`` vector orthogonalised against e1), in B.
    """

    point_B: np.ndarray
    dcm_BS: np.ndarray

    def to_dict(self):
        """Return the scenario mapping."""
        return {'type': 'clamp', 'point': self.point_B.tolist(),
                'direction': self.dcm_BS[:, 0].tolist(), 'up': self.dcm_BS[:, 2].tolist()}


@dataclass(frozen=True)
class Free:
    """Bar 0 of a structure without a hub: root node at ``position_N`` [m], frame ``dcm_NS``."""

    position_N: np.ndarray
    dcm_NS: np.ndarray

    def to_dict(self):
        """Return the scenario mapping."""
        return {'type': 'free', 'position': self.position_N.tolist(),
                'direction': self.dcm_NS[:, 0].tolist(), 'up': self.dcm_NS[:, 2].tolist()}


@dataclass(frozen=True)
class Hinge:
    """A bar hinged to a node of an earlier bar, or to the hub, with a prescribed angle.

    ``parent_index``: the parent bar's index, or -1 for the hub; ``node``: the parent bar's
    node index (0 root to ``2 n_elements`` tip) the hinge sits on (0 for the hub).
    ``chain_link``: True when the parent is the previous bar's tip (the default, the seed
    report's chain). ``axis`` unit vector, shape (3,): in the parent bar's section frame at
    that node, or in B for the hub; the outer bar's frame is ``R_parent exp(offset
    skew(axis)) exp(theta(t) skew(axis))`` on a bar, ``exp((offset + theta(t))
    skew(axis_B)) dcm_BS`` on the hub, where the hub hinge sits at ``point_B`` [m] with
    the section frame ``dcm_BS`` at angle 0 (None for a bar parent). ``offset`` [rad];
    ``initial_angle`` [rad]; ``limits`` (lower, upper) [rad], shape (2,); ``schedule``
    gives theta(t).
    """

    axis: np.ndarray
    offset: float
    initial_angle: float
    limits: np.ndarray
    schedule: object
    parent_index: int = -2
    parent: str = ''
    node: int = -1
    chain_link: bool = True
    point_B: Optional[np.ndarray] = None
    dcm_BS: Optional[np.ndarray] = None
    drive: Drive = PRESCRIBED

    @property
    def on_hub(self):
        """Whether the hinge joins the bar to the hub."""
        return self.parent_index == -1

    def to_dict(self):
        """Return the scenario mapping (``parent`` and ``node`` only when not the default)."""
        out = {'type': 'hinge', 'axis': self.axis.tolist(), 'offset': self.offset,
               'initial_angle': self.initial_angle, 'limits': self.limits.tolist(),
               'schedule': self.schedule.to_dict()}
        if self.drive.free:
            del out['schedule']
            out['drive'] = self.drive.to_dict()
        if not self.chain_link:
            out['parent'] = self.parent
            if self.on_hub:
                out.update(point=self.point_B.tolist(), direction=self.dcm_BS[:, 0].tolist(),
                           up=self.dcm_BS[:, 2].tolist())
            else:
                out['node'] = self.node
        return out


@dataclass(frozen=True)
class Bar:
    """One bar: ``name``, ``length`` [m], ``n_elements`` (3-node elements), section, connection.

    Its nodes are numbered 0 (root) to ``2 n_elements`` (tip).
    """

    name: str
    length: float
    n_elements: int
    section: Section
    connection: object

    @property
    def n_nodes(self):
        """Number of nodes along the bar, ``2 n_elements + 1``."""
        return NODES_PER_ELEMENT_ADDED * self.n_elements + 1

    def to_dict(self):
        """Return the scenario mapping."""
        return {'name': self.name, 'length': self.length, 'elements': self.n_elements,
                'section': self.section.to_dict(), 'connection': self.connection.to_dict()}


@dataclass(frozen=True)
class Hub:
    """The rigid hub.

    ``mass`` [kg]; ``inertia_B`` (3, 3) [kg m^2] about its centre, in B; ``translation_fixed``;
    ``position_N`` (3,) [m]; ``initial_rate_B`` (3,) [rad/s] (see config/README.md for the
    frame it is relative to in orbit); ``rotation_mode`` 'free' or 'prescribed';
    ``rotation_axis_B`` unit vector (3,); ``rotation_schedule`` (None unless prescribed);
    ``zero_momentum``: the initial rate is the one that cancels the bars' angular momentum at
    t = 0 (``hub.initial_rate: zero_momentum``, computed by ``solver.state.initial_state``;
    ``initial_rate_B`` is then zero and unused).
    """

    mass: float
    inertia_B: np.ndarray
    translation_fixed: bool
    position_N: np.ndarray
    initial_rate_B: np.ndarray
    rotation_mode: str
    rotation_axis_B: np.ndarray
    rotation_schedule: object
    zero_momentum: bool = False

    def to_dict(self):
        """Return the scenario mapping (the inertia as a full 3 x 3 list)."""
        schedule = self.rotation_schedule
        return {'mass': self.mass, 'inertia': self.inertia_B.tolist(),
                'translation': 'fixed' if self.translation_fixed else 'free',
                'position': self.position_N.tolist(),
                'initial_rate': (ZERO_MOMENTUM if self.zero_momentum
                                 else self.initial_rate_B.tolist()),
                'rotation': {'mode': self.rotation_mode, 'axis': self.rotation_axis_B.tolist(),
                             'schedule': None if schedule is None else schedule.to_dict()}}


@dataclass(frozen=True)
class Load:
    """An applied force and moment, scaled by ``time_function(t)``.

    ``target`` 'hub' or 'node'; ``bar_index``, ``node_index`` (non-negative, None for the hub);
    ``frame`` 'N', 'B' or 'S' (the node's section frame); ``force`` (3,) [N]; ``moment`` (3,)
    [N m].
    """

    target: str
    bar_index: Optional[int]
    node_index: Optional[int]
    frame: str
    force: np.ndarray
    moment: np.ndarray
    time_function: object

    def to_dict(self):
        """Return the scenario mapping (bar and node as resolved indices)."""
        out = {'target': self.target}
        if self.target == 'node':
            out.update(bar=self.bar_index, node=self.node_index)
        out.update(frame=self.frame, force=self.force.tolist(), moment=self.moment.tolist(),
                   time_function=self.time_function.to_dict())
        return out


@dataclass(frozen=True)
class Orbit:
    """A circular orbit.

    ``altitude`` [m], ``mu`` [m^3/s^2], ``earth_radius`` [m]; ``initial_direction_angle``
    [rad] in the orbit plane from along-track towards radial; ``initial_rate`` 'lvlh' or
    'inertial'; ``gravity_gradient``.
    """

    altitude: float
    mu: float
    earth_radius: float
    initial_direction_angle: float
    initial_rate: str
    gravity_gradient: bool

    @property
    def radius(self):
        """Orbit radius, earth_radius + altitude [m]."""
        return self.earth_radius + self.altitude

    @property
    def mean_motion(self):
        """Orbital rate n = sqrt(mu / r^3) [rad/s]."""
        return math.sqrt(self.mu / self.radius ** 3)

    def to_dict(self):
        """Return the scenario mapping (the initial direction as an angle)."""
        return {'altitude': self.altitude, 'mu': self.mu, 'earth_radius': self.earth_radius,
                'initial_direction': self.initial_direction_angle,
                'initial_rate': self.initial_rate, 'gravity_gradient': self.gravity_gradient}


@dataclass(frozen=True)
class SolverSettings:
    """Time integration settings; see config/README.md for each field."""

    scheme: str
    dt: float
    convergence: str
    residual_tol: float
    increment_tol: float
    max_iterations: int
    max_step_cuts: int
    predictor: str
    rotary_inertia: bool
    tangent_reuse: int
    tangent_refresh: str
    element_tangent: str
    rho_inf: float

    def to_dict(self):
        """Return the scenario mapping."""
        return {key: getattr(self, key) for key in _SOLVER_KEYS}


@dataclass(frozen=True)
class ReducedSettings:
    """The ``reduced:`` block: a reduced-basis integrator instead of the full model.

    Attributes:
        method: ``projected``, the seed report's Part I (eqs. 2.5 to 2.12: the Newton system
            projected on a basis Gamma of the free dofs), or ``floating``, the floating-frame
            modal model (the hub's motion exact, each bar's deformation in its own modes).
        modes: projected: ``((kind, count), ...)``, the basis's modes by kind (``MODE_KINDS``),
            the lowest ``count`` of each kind, in this order.
        derivatives: projected: ``((r, s), ...)``, modal derivatives ``d phi_r / d z_s``
            added to the basis; r and s number the basis's in-plane bending modes from 1
            (seed Part I section 4.2).
        derivative_method: ``nelson`` (seed eqs. 3.7 and 3.8) or ``static`` (Idelsohn and
            Cardona: mass terms dropped).
        update_every: projected: recompute the basis every this many steps (1: every step,
            the report's 3-vector case); 0 keeps the basis of the initial state.
        frame: projected: ``inertial`` keeps the basis vectors as computed (the report's
            method in this model's absolute coordinates); ``body`` turns them with the
            structure's mean rotation about the hub and moves the structure along its rigid
            modes by exact rotations, so that a finite rigid rotation stays rigid.
        n_modes: floating: elastic modes per bar (the bar clamped in its own frame).
        kinds: floating: the kinds of those modes (a tuple of ``MODE_KINDS`` but ``rigid``),
            or None for the lowest modes of every kind.
        nonlinearity: floating: the elastic model, ``cubic`` (the modes' cubic manifold),
            ``quadratic``, ``centrifugal`` or ``linear`` (``reduced.floating``).
        derivative_step: size of the configuration perturbation of the central differences
            of the tangent along a mode (seed eq. 3.9), as its largest nodal displacement
            relative to the structure's characteristic length.
        strain_modes: strain: ``((kind, count), ...)`` over ``STRAIN_KINDS``, the number of
            modes of each strain field (curvature, axial strain, shear strain).
        strain_basis: strain: the bending modes' shapes, ``modes`` (the curvatures of the
            clamped-free beam's bending modes) or ``legendre`` (Legendre polynomials along
            the bar, the first a constant curvature); axial and shear strains always take
            Legendre polynomials.
        segments, gauss_points: strain: the quadrature along the bar (equal segments, Gauss
            points in each).
        integrator: strain: ``yoshida4`` (Yoshida's fourth-order composition of three
            variational midpoint substeps) or ``midpoint`` (one, second order).
    """

    method: str
    modes: tuple
    derivatives: tuple
    derivative_method: str
    update_every: int
    frame: str
    n_modes: int
    kinds: Optional[tuple]
    nonlinearity: str
    derivative_step: float
    strain_modes: tuple = DEFAULT_STRAIN_MODES
    strain_basis: str = 'modes'
    segments: int = 3
    gauss_points: int = 8
    integrator: str = 'yoshida4'

    def to_dict(self):
        """Return the scenario mapping."""
        return {'method': self.method, 'modes': {k: n for k, n in self.modes},
                'derivatives': [list(p) for p in self.derivatives],
                'derivative_method': self.derivative_method,
                'update_every': self.update_every, 'frame': self.frame,
                'n_modes': self.n_modes,
                'kinds': None if self.kinds is None else list(self.kinds),
                'nonlinearity': self.nonlinearity,
                'derivative_step': self.derivative_step,
                'strain_modes': dict(self.strain_modes), 'strain_basis': self.strain_basis,
                'segments': self.segments, 'gauss_points': self.gauss_points,
                'integrator': self.integrator}


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario. ``source`` is the file it came from ('' if from memory).

    Two scenarios are equal when their :meth:`to_dict` mappings are (floats to a relative
    1e-12, since directions are re-normalised on loading); ``source`` is not compared.
    """

    name: str
    description: str
    model: str
    duration: float
    decimation: int
    hub: Optional[Hub]
    bars: Tuple[Bar, ...]
    loads: Tuple[Load, ...]
    orbit: Optional[Orbit]
    solver: SolverSettings
    reduced: Optional[ReducedSettings]
    source: str

    def to_dict(self):
        """Return the full validated mapping with defaults filled, in plain Python types.

        Loading a YAML dump of it gives an equal Scenario.
        """
        return {'name': self.name, 'description': self.description, 'model': self.model,
                'duration': self.duration, 'output': {'decimation': self.decimation},
                'hub': None if self.hub is None else self.hub.to_dict(),
                'bars': [bar.to_dict() for bar in self.bars],
                'loads': [load.to_dict() for load in self.loads],
                'orbit': None if self.orbit is None else self.orbit.to_dict(),
                'solver': self.solver.to_dict(),
                'reduced': None if self.reduced is None else self.reduced.to_dict()}

    def __eq__(self, other):
        """Compare the :meth:`to_dict` mappings (see the class docstring)."""
        if not isinstance(other, Scenario):
            return NotImplemented
        return _close(self.to_dict(), other.to_dict())

    __hash__ = None

    @property
    def hinge_bars(self):
        """Indices of the bars whose connection is a hinge, in order (the hinges' order)."""
        return tuple(k for k, bar in enumerate(self.bars) if isinstance(bar.connection, Hinge))

    @property
    def is_chain(self):
        """Whether the bars form the seed report's chain (each bar on the previous tip).

        Bar 0 clamped to the hub (or free), every further bar hinged to the previous bar's tip.
        """
        return (not isinstance(self.bars[0].connection, Hinge)
                and all(isinstance(b.connection, Hinge) and b.connection.chain_link
                        for b in self.bars[1:]))


def _close(a, b):
    """Return True if two plain mappings are equal, floats to a relative _EQ_RTOL."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(
            _close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(
            _close(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return math.isclose(a, b, rel_tol=_EQ_RTOL, abs_tol=_EQ_ATOL)
    return type(a) is type(b) and a == b


# ----------------------------------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------------------------------

def _unit(vec, path, source):
    """Return ``vec`` normalised, or raise if it is (nearly) zero-length."""
    norm = float(np.linalg.norm(vec))
    if not norm >= _TINY:
        raise ScenarioError(f'{path} must not be a zero-length vector, got {vec.tolist()}',
                            source, path)
    return vec / norm


def _frame(f, direction_default, up_default):
    """Return the section frame (3, 3) from ``direction`` and ``up`` of connection fields f."""
    e1 = _unit(f.vector('direction', _frozen(direction_default), within=RANGES['direction']),
               f.path('direction'), f.source)
    up = f.vector('up', _frozen(up_default), within=RANGES['direction'])
    up_unit = _unit(up, f.path('up'), f.source)
    normal = up_unit - np.dot(up_unit, e1) * e1
    if np.linalg.norm(normal) < _PARALLEL_TOL:
        raise ScenarioError(
            f'{f.path("up")} must not be parallel to {f.path("direction")}, got up = '
            f'{up.tolist()} and direction = {e1.tolist()}', f.source, f.path('up'))
    e3 = normal / np.linalg.norm(normal)
    return _frozen(np.column_stack([e1, np.cross(e3, e1), e3]))


def _inertia(value, path, source):
    """Return the hub inertia (3, 3) from [Ixx, Iyy, Izz] or a 3 x 3 list; check it is SPD."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    limits = RANGES['hub_inertia']
    entries = Range(-limits.high, limits.high, limits.unit)
    if isinstance(value, (list, tuple)) and len(value) == 3 and all(
            isinstance(row, (list, tuple)) for row in value):
        matrix = np.array([check_vector(row, join_path(path, i), source, within=entries)
                           for i, row in enumerate(value)])
    elif isinstance(value, (list, tuple)) and len(value) == 3:
        matrix = np.diag(check_vector(value, path, source, within=entries))
    else:
        raise ScenarioError(f'{path} must be [Ixx, Iyy, Izz] or a 3 x 3 list, got '
                            f'{_describe(value)}', source, path)
    scale = float(np.max(np.abs(matrix)))
    if scale == 0.0 or np.max(np.abs(matrix - matrix.T)) > 1e-12 * scale:
        raise ScenarioError(f'{path} must be symmetric positive definite, got '
                            f'{matrix.tolist()}', source, path)
    eigenvalues = np.linalg.eigvalsh(matrix)
    if eigenvalues[0] <= 0.0:
        raise ScenarioError(f'{path} must be symmetric positive definite, got '
                            f'{matrix.tolist()} (eigenvalues {eigenvalues.tolist()})',
                            source, path)
    if eigenvalues[0] < limits.low or eigenvalues[-1] > limits.high:
        raise ScenarioError(f'{path} must have its principal moments (eigenvalues) in '
                            f'{limits.text()}, got {eigenvalues.tolist()}', source, path)
    return _frozen(matrix)


def _hub(data, source):
    """Return the Hub of the ``hub`` mapping, or None for a missing/null hub."""
    if data is None:
        return None
    f = _Fields(data, 'hub', source, _HUB_KEYS)
    r = _Fields(f.raw('rotation', {}), 'hub.rotation', source, _ROTATION_KEYS)
    mode = r.enum('mode', ROTATION_MODES, 'free')
    axis = _frozen(_unit(r.vector('axis', _frozen(_E3), within=RANGES['direction']),
                         r.path('axis'), source))
    schedule = None
    if mode == 'prescribed':
        schedule = make_schedule(r.raw('schedule'), r.path('schedule'), source)
    elif r.has('schedule'):
        raise ScenarioError(f'{r.path("schedule")} is only allowed with '
                            f'hub.rotation.mode: prescribed, got mode {mode!r}',
                            source, r.path('schedule'))
    initial_rate, zero_momentum = _initial_rate(f, mode)
    if schedule is not None:
        implied = axis * schedule.evaluate(0.0)[1]
        if not np.allclose(initial_rate, implied, rtol=1e-12, atol=1e-12):
            raise ScenarioError(
                f'{f.path("initial_rate")} must equal axis * schedule rate at t = 0 '
                f'({implied.tolist()}) when the rotation is prescribed, got '
                f'{initial_rate.tolist()}', source, f.path('initial_rate'))
    return Hub(mass=f.float('mass', gt=0.0, within=RANGES['hub_mass']),
               inertia_B=_inertia(f.raw('inertia'), f.path('inertia'), source),
               translation_fixed=f.enum('translation', TRANSLATIONS, 'fixed') == 'fixed',
               position_N=f.vector('position', _frozen(_ZERO3), within=RANGES['position']),
               initial_rate_B=initial_rate, rotation_mode=mode, rotation_axis_B=axis,
               rotation_schedule=schedule, zero_momentum=zero_momentum)


def _initial_rate(f, mode):
    """Return ``(initial_rate_B, zero_momentum)`` of the hub fields ``f`` (rotation ``mode``).

    ``initial_rate``: a vector [rad/s], or ``zero_momentum`` (free rotation only). Absent: zero
    momentum for a free rotation (CASES.md: all momentum zero at t = 0), zero for a prescribed
    one (which must then start at rest).
    """
    path = f.path('initial_rate')
    value = f.raw('initial_rate', None)
    if value is None:
        return _frozen(_ZERO3), mode == 'free'
    if isinstance(value, str):
        if value != ZERO_MOMENTUM:
            raise ScenarioError(f'{path} must be {ZERO_MOMENTUM} or a list of 3 numbers '
                                f'[rad/s], got {short_repr(value)}', f.source, path)
        if mode != 'free':
            raise ScenarioError(f'{path}: {ZERO_MOMENTUM} is only for hub.rotation.mode: free '
                                f'(a prescribed rotation sets the rate itself), got mode '
                                f'{mode!r}', f.source, path)
        return _frozen(_ZERO3), True
    return f.vector('initial_rate', within=RANGES['rate']), False


def _section(data, where, source):
    """Return the Section of a ``bars[k].section`` mapping."""
    f = _Fields(data, where, source, _SECTION_KEYS)

    def positive(key, kind, default=REQUIRED):
        return f.float(key, default, gt=0.0, within=RANGES[kind])

    E, G = positive('E', 'modulus'), positive('G', 'modulus')
    shear_factor = positive('shear_factor', 'shear_factor', 5.0 / 6.0)
    A = positive('A', 'area')
    Iy, Iz = positive('Iy', 'second_moment'), positive('Iz', 'second_moment')
    J = positive('J', 'second_moment', Iy + Iz)
    density = positive('density', 'density', None)
    mass_per_length = positive('mass_per_length', 'mass_per_length', None)
    if density is None and mass_per_length is None:
        raise ScenarioError(f'{where} needs density [kg/m^3] and/or mass_per_length [kg/m]; '
                            f'neither is given', source, f.path('density'))
    rho_A = mass_per_length if mass_per_length is not None else density * A
    volume_density = density if density is not None else rho_A / A
    rho_I = volume_density * np.array([Iy + Iz, Iy, Iz])
    if f.has('rotary_inertia_per_length'):
        value = f.raw('rotary_inertia_per_length')
        path = f.path('rotary_inertia_per_length')
        limits = RANGES['rotary_inertia_per_length']
        if isinstance(value, (list, tuple, np.ndarray)):
            rho_I = check_vector(value, path, source, within=limits)
            for i, x in enumerate(rho_I):
                check_float(x, join_path(path, i), source, gt=0.0, within=limits)
        else:
            s = check_float(value, path, source, gt=0.0, within=limits)
            rho_I = np.array([2.0 * s, s, s])
    return Section(E=E, G=G, shear_factor=shear_factor, A=A, Iy=Iy, Iz=Iz, J=J, rho_A=rho_A,
                   rho_I=_frozen(rho_I))


def _parent(data, k, where, source, has_hub, earlier, own, kind):
    """Return ``(parent_index, parent_name)`` of bar ``k``'s ``connection.parent``.

    ``earlier``: the bars before bar ``k`` as ``(name, n_nodes)``; ``own``: bar k's name;
    ``kind``: its connection type. -1 is the hub; the default is the previous bar (the hub
    for bar 0 and for a clamp).
    """
    path = join_path(where, 'parent')
    if 'parent' not in data:
        if k == 0 or kind == 'clamp':
            return (-1, HUB_PARENT) if has_hub else (-2, '')
        return k - 1, earlier[k - 1][0]
    value = data['parent']
    names = [name for name, _ in earlier]
    valid = ([HUB_PARENT] if has_hub else []) + names
    if not isinstance(value, str):
        raise ScenarioError(f'{path} must be the name of an earlier bar or {HUB_PARENT!r}, '
                            f'got {_describe(value)} (valid: {valid})', source, path)
    if value == HUB_PARENT:
        if not has_hub:
            raise ScenarioError(f"{path} is 'hub' but the scenario has no hub (valid: "
                                f'{names})', source, path)
        return -1, HUB_PARENT
    if value in names:
        return names.index(value), value
    if value == own:
        raise ScenarioError(f'{path} names bar {short_repr(value)} itself: a bar cannot be its '
                            f'own parent (a cycle; valid: {valid})', source, path)
    raise ScenarioError(f'{path} names {short_repr(value)}, which is not an earlier bar: a '
                        f'parent must exist and be listed before its children, so the tree '
                        f'has no cycle (valid for bars[{k}]: {valid})', source, path)


def _connection(data, k, where, source, has_hub, duration, earlier=(), name=None):
    """Return the connection of bar ``k`` (Clamp, Free or Hinge).

    ``earlier``: the bars before bar ``k`` as ``(name, n_nodes)``; ``name``: bar k's name.
    """
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ScenarioError(f'{where} must be a mapping, got {_describe(data)}', source, where)
    default_type = 'hinge' if k > 0 else ('clamp' if has_hub else 'free')
    head = _Fields({'type': data.get('type')}, where, source, ('type',))
    kind = head.enum('type', CONNECTION_TYPES, default_type)
    type_path = head.path('type')
    parent_index, parent = _parent(data, k, where, source, has_hub, earlier, name, kind)
    if k == 0 and kind == 'hinge' and parent_index != -1:
        raise ScenarioError(f"{type_path} is 'hinge' for bar 0 without a hub: bar 0 is the "
                            f"root of a structure without a hub and must be 'free'", source,
                            type_path)
    if kind == 'free' and k > 0:
        raise ScenarioError(f"{type_path} must be 'hinge' or 'clamp' for bar {k} (only bar 0 "
                            f"of a structure without a hub is free), got 'free'", source,
                            type_path)
    if kind == 'clamp' and not has_hub:
        raise ScenarioError(f"{type_path} is 'clamp' but the scenario has no hub; use "
                            f"{'free' if k == 0 else 'hinge'}", source, type_path)
    if kind == 'clamp' and parent_index != -1:
        raise ScenarioError(f"{type_path} is 'clamp' with {join_path(where, 'parent')} = "
                            f'{short_repr(parent)}: a bar clamps to the hub only (valid parent: '
                            f"'hub'; a bar on another bar is hinged)", source,
                            join_path(where, 'parent'))
    if kind == 'free' and has_hub:
        raise ScenarioError(f"{type_path} is 'free' but the scenario has a hub; use clamp",
                            source, type_path)
    on_hub = kind == 'hinge' and parent_index == -1
    f = _Fields(data, where, source, _CONNECTION_KEYS['hub_hinge' if on_hub else kind])
    if kind == 'clamp':
        return Clamp(point_B=f.vector('point', _frozen(_ZERO3), within=RANGES['position']),
                     dcm_BS=_frame(f, _E1, _E3))
    if kind == 'free':
        return Free(position_N=f.vector('position', _frozen(_ZERO3), within=RANGES['position']),
                    dcm_NS=_frame(f, _E1, _E3))
    node = 0
    point_B = dcm_BS = None
    if on_hub:
        point_B = f.vector('point', _frozen(_ZERO3), within=RANGES['position'])
        dcm_BS = _frame(f, _E1, _E3)
    else:
        n_parent = earlier[parent_index][1]
        node = f.int('node', -1)
        if not -n_parent <= node < n_parent:
            raise ScenarioError(f'{f.path("node")} is {node}, beyond the {n_parent} nodes of '
                                f'the parent bar {short_repr(parent)} (valid: 0..{n_parent - 1}'
                                f' from its root, or -{n_parent}..-1 from its tip; -1 is the '
                                f'tip)', source, f.path('node'))
        node = node % n_parent
    chain_link = (parent_index == k - 1 and node == earlier[k - 1][1] - 1) if k > 0 else False
    axis = _frozen(_unit(f.vector('axis', _frozen(_E3), within=RANGES['direction']),
                         f.path('axis'), source))
    limits = f.vector('limits', _frozen((-_TWO_PI, _TWO_PI)), n=2, within=ANGLE_RANGE)
    if not limits[0] < limits[1]:
        raise ScenarioError(f'{f.path("limits")} must be [lower, upper] with lower < upper, '
                            f'got {limits.tolist()}', source, f.path('limits'))
    initial = f.float('initial_angle', 0.0, within=ANGLE_RANGE)
    if not limits[0] <= initial <= limits[1]:
        raise ScenarioError(f'{f.path("initial_angle")} must be within limits '
                            f'{limits.tolist()}, got {initial!r} (the limits: '
                            f'{f.path("limits")})', source,
                            f.path('initial_angle'), related=(f.path('limits'),))
    schedule = Hold(initial)
    drive = _drive(f, limits, initial, source)
    if drive.free and f.has('schedule'):
        raise ScenarioError(f'{f.path("schedule")} is given but {f.path("drive")}.type is '
                            f'{drive.kind!r}: a driven hinge has no schedule (its angle '
                            f"follows from its drive); remove one, or use type 'prescribed'",
                            source, f.path('schedule'), related=(f.path('drive'),))
    if f.has('schedule'):
        spath = f.path('schedule')
        schedule = make_schedule(f.raw('schedule'), spath, source)
        start_value = schedule.evaluate(0.0)[0]
        if not math.isclose(start_value, initial, rel_tol=1e-12, abs_tol=1e-12):
            raise ScenarioError(f'{spath} starts at {start_value!r} rad at t = 0 but '
                                f'initial_angle is {initial!r}; they must agree', source,
                                spath)
        low, high = schedule.value_range(0.0, duration)
        if low < limits[0] or high > limits[1]:
            raise ScenarioError(f'{spath} reaches [{low!r}, {high!r}] rad within the run '
                                f'(0 to {duration!r} s), outside limits {limits.tolist()} '
                                f'({f.path("limits")})', source, spath,
                                related=(f.path('limits'),))
        # The node runs on past the duration: the schedule must keep to the limits forever.
        low, high = schedule.value_range(0.0, math.inf)
        if low < limits[0] or high > limits[1]:
            raise ScenarioError(f"{spath} reaches [{low!r}, {high!r}] rad after the run's "
                                f'duration ({duration!r} s; {_after_end(schedule)}), outside '
                                f'limits {limits.tolist()} ({f.path("limits")}): a hinge '
                                f'schedule must stay within its limits for all t >= 0 (the node '
                                f'runs past the duration)',
                                source, spath, related=(f.path('limits'),))
    return Hinge(axis=axis, offset=f.float('offset', 0.0 if on_hub else math.pi,
                                           within=ANGLE_RANGE),
                 initial_angle=initial, limits=limits, schedule=schedule,
                 parent_index=parent_index, parent=parent, node=node, chain_link=chain_link,
                 point_B=point_B, dcm_BS=dcm_BS, drive=drive)


def _drive(f, limits, initial, source):
    """Return the ``Drive`` of a hinge's ``drive`` mapping (``scenario.drives``)."""
    if not f.has('drive'):
        return PRESCRIBED
    where = f.path('drive')
    d = _Fields(f.raw('drive'), where, source, _DRIVE_KEYS)
    kind = d.enum('type', DRIVE_TYPES, 'prescribed')
    if kind == 'prescribed':
        extra = [k for k in _DRIVE_KEYS if k != 'type' and d.has(k)]
        if extra:
            raise ScenarioError(f'{d.path(extra[0])} is given but {d.path("type")} is '
                                f"'prescribed' (the schedule gives the angle); use type "
                                f"'spring' or 'motor' for a driven hinge", source,
                                d.path(extra[0]))
        return PRESCRIBED
    coef = COEFFICIENT_RANGE
    stiffness = d.float('stiffness', 0.0, within=coef)
    if kind == 'spring' and not stiffness > 0.0:
        raise ScenarioError(f"{d.path('stiffness')} must be > 0 [N m/rad] for a 'spring' "
                            f'drive, got {stiffness!r}', source, d.path('stiffness'))
    values = dict(kind=kind, stiffness=stiffness,
                  free_angle=d.float('free_angle', initial, within=ANGLE_RANGE),
                  damping=d.float('damping', 0.0, within=coef), limits=tuple(limits))
    if d.has('friction'):
        fr = _Fields(d.raw('friction'), d.path('friction'), source, _FRICTION_KEYS)
        values.update(friction_torque=fr.float('torque', ge=0.0, within=TORQUE_RANGE),
                      friction_rate=fr.float('rate', 1e-3, gt=0.0, within=RATE_RANGE))
    if d.has('motor') or kind == 'motor':
        if kind != 'motor':
            raise ScenarioError(f"{d.path('motor')} is given for a 'spring' drive; use type "
                                f"'motor' (it may have a spring and a damper too)", source,
                                d.path('motor'))
        m = _Fields(d.raw('motor', {}), d.path('motor'), source, _MOTOR_KEYS)
        function = None
        if m.has('torque'):
            function = make_time_function(m.raw('torque'), m.path('torque'), source)
        values.update(motor_function=function,
                      motor_scale=m.float('scale', 0.0, within=TORQUE_RANGE),
                      motor_limit=m.float('limit', math.inf, gt=0.0, within=TORQUE_RANGE),
                      speed_limit=m.float('speed_limit', math.inf, gt=0.0,
                                          within=RATE_RANGE))
    if d.has('stops'):
        st = _Fields(d.raw('stops'), d.path('stops'), source, _STOP_KEYS)
        values.update(stops=True,
                      stop_stiffness=st.float('stiffness', gt=0.0, within=coef),
                      stop_damping=st.float('damping', 0.0, within=coef))
    if d.has('latch'):
        latch = d.float('latch', within=ANGLE_RANGE)
        if not limits[0] <= latch <= limits[1] or latch == initial:
            raise ScenarioError(f"{d.path('latch')} must be within the limits "
                                f'{list(limits)} and differ from initial_angle {initial!r} '
                                f'(it locks when the angle reaches it), got {latch!r}',
                                source, d.path('latch'))
        values['latch'] = latch
    return Drive(**values)


def _after_end(schedule):
    """Return what ``schedule`` does after its motion, for the hinge-limit message."""
    d = schedule.to_dict()
    if d['type'] == 'spinup':
        return f'it turns on at omega_s = {d["omega_s"]!r} rad/s for ever after t = ' \
               f'{d["start"] + d["T"]!r} s'
    if d['type'] in ('cycloidal', 'printed'):
        return f'it holds {d["to"]!r} rad after t = {d["start"] + d["duration"]!r} s'
    return 'it holds its value'


def model_memory(n_elements, has_hub):
    """Return the estimated memory [bytes] of the model and solver of these bars.

    ``n_elements``: elements of each bar (a sequence of int); ``has_hub``: one more node.
    The counts: ``P = hub + sum(2 n + 1)`` nodes, ``sum(n)`` elements (see the constants
    ``_BYTES_PER_*``; measured: a run's peak memory above the interpreter's grows by 18 kB
    an element, the estimate by 25 kB).
    """
    n_el = sum(int(n) for n in n_elements)
    nodes = int(has_hub) + sum(NODES_PER_ELEMENT_ADDED * int(n) + 1 for n in n_elements)
    return (nodes * (_BYTES_PER_NODE_MODEL + _BYTES_PER_NODE_SOLVER)
            + n_el * (_BYTES_PER_ELEMENT_MODEL + _BYTES_PER_ELEMENT_SOLVER))


def format_bytes(n):
    """Return ``n`` bytes as a short text: ``512 B``, ``1.5 MiB``, ``2.0 GiB``, ``4.2e+03 TiB``."""
    try:
        n = float(n)
    except OverflowError:           # an int beyond the largest float (about 1.8e308)
        return 'more than 1e296 TiB'
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024.0:
            return f'{n:.0f} {unit}' if unit == 'B' else f'{n:.1f} {unit}'
        n /= 1024.0
    return f'{n:.3g} TiB'


def _check_size(items, source, has_hub):
    """Refuse bars whose model would exceed the element limits or ``MEMORY_LIMIT``.

    ``items``: the raw ``bars`` entries; each ``elements`` is read as an int >= 1 first.
    Runs before any bar is built, so nothing is allocated for a model that does not fit.
    """
    counts = []
    for k, item in enumerate(items):
        f = _Fields(item, f'bars[{k}]', source, _BAR_KEYS)
        counts.append(f.int('elements', 4, ge=1))
    need = model_memory(counts, has_hub)
    cost = (f'the model and its solver would need about {format_bytes(need)}; the memory '
            f'limit is {format_bytes(MEMORY_LIMIT)}')
    for k, n in enumerate(counts):
        if n > MAX_ELEMENTS_PER_BAR:
            raise ScenarioError(f'bars[{k}].elements must be <= {MAX_ELEMENTS_PER_BAR} (the '
                                f'limit per bar), got {n} ({cost})', source,
                                f'bars[{k}].elements')
    total = sum(counts)
    if total > MAX_ELEMENTS:
        k = int(np.argmax(counts))
        raise ScenarioError(f'the bars have {total} elements in all, more than the limit of '
                            f'{MAX_ELEMENTS} ({cost}); bars[{k}].elements is {counts[k]}',
                            source, f'bars[{k}].elements')
    if need > MEMORY_LIMIT:
        k = int(np.argmax(counts))
        raise ScenarioError(f'the bars ({total} elements) are too large: {cost}; '
                            f'bars[{k}].elements is {counts[k]}', source,
                            f'bars[{k}].elements')


def _check_steps(duration, dt, source):
    """Refuse a run of more than ``MAX_STEPS`` steps (``duration / dt``)."""
    steps = duration / dt
    if steps > MAX_STEPS:
        count = f'{steps:.3g}' if math.isfinite(steps) else 'more than 1e308'
        raise ScenarioError(f'duration / solver.dt = {duration!r} s / {dt!r} s = {count} '
                            f'steps, more than the limit of {MAX_STEPS:.0e} steps per run; use '
                            f'a larger solver.dt or a shorter duration', source, 'duration',
                            related=('solver.dt',))


def _bars(data, source, has_hub, duration):
    """Return the tuple of Bars of the ``bars`` list."""
    if not isinstance(data, list) or not data:
        raise ScenarioError(f'bars must be a non-empty list, got {_describe(data)}', source,
                            'bars')
    if len(data) > MAX_ELEMENTS:
        raise ScenarioError(f'bars has {len(data)} entries, more than the limit of '
                            f'{MAX_ELEMENTS} elements in all', source, 'bars')
    _check_size(data, source, has_hub)
    bars, names, earlier = [], {}, []
    for k, item in enumerate(data):
        where = f'bars[{k}]'
        f = _Fields(item, where, source, _BAR_KEYS)
        name = f.str('name', f'bar{k + 1}')
        if name in names:
            raise ScenarioError(f'{f.path("name")} must be unique, got {short_repr(name)} '
                                f'(also bars[{names[name]}].name)', source, f.path('name'))
        names[name] = k
        bars.append(Bar(name=name, length=f.float('length', gt=0.0,
                                                  within=RANGES['length']),
                        n_elements=f.int('elements', 4, ge=1),
                        section=_section(f.raw('section'), f.path('section'), source),
                        connection=_connection(f.raw('connection', None), k,
                                               f.path('connection'), source, has_hub,
                                               duration, tuple(earlier), name)))
        earlier.append((name, bars[-1].n_nodes))
    return tuple(bars)


def _load(data, i, source, bars, has_hub):
    """Return the Load of ``loads[i]``."""
    where = f'loads[{i}]'
    f = _Fields(data, where, source, _LOAD_KEYS)
    target = f.enum('target', LOAD_TARGETS)
    frame = f.enum('frame', LOAD_FRAMES, 'N')
    bar_index = node_index = None
    if target == 'hub':
        if not has_hub:
            raise ScenarioError(f"{f.path('target')} is 'hub' but the scenario has no hub",
                                source, f.path('target'))
        for key in ('bar', 'node'):
            if f.has(key):
                raise ScenarioError(f'{f.path(key)} is only allowed with target: node, got '
                                    f'{short_repr(f.raw(key))}', source, f.path(key))
        if frame == 'S':
            raise ScenarioError(f"{f.path('frame')} must be N or B for a hub load, got 'S'",
                                source, f.path('frame'))
    else:
        bar_value = f.raw('bar')
        names = [bar.name for bar in bars]
        if isinstance(bar_value, str):
            if bar_value not in names:
                raise ScenarioError(f'{f.path("bar")} must name a bar ({", ".join(names)}), '
                                    f'got {short_repr(bar_value)}', source, f.path('bar'))
            bar_index = names.index(bar_value)
        else:
            bar_index = f.int('bar', ge=0)
            if bar_index >= len(bars):
                raise ScenarioError(f'{f.path("bar")} must be a bar name or an index 0 to '
                                    f'{len(bars) - 1}, got {bar_index}', source, f.path('bar'))
        n_nodes = bars[bar_index].n_nodes
        node = f.int('node', -1, ge=-MAX_NODES, le=MAX_NODES)
        if not -n_nodes <= node < n_nodes:
            raise ScenarioError(f'{f.path("node")} must be in {-n_nodes} to {n_nodes - 1} '
                                f'(bar {bars[bar_index].name!r} has {n_nodes} nodes), got '
                                f'{node}', source, f.path('node'))
        node_index = node % n_nodes
        if frame == 'B' and not has_hub:
            raise ScenarioError(f"{f.path('frame')} is 'B' but the scenario has no hub",
                                source, f.path('frame'))
    time_function = make_time_function(f.raw('time_function', {'type': 'constant'}),
                                       f.path('time_function'), source)
    return Load(target=target, bar_index=bar_index, node_index=node_index, frame=frame,
                force=f.vector('force', _frozen(_ZERO3), within=RANGES['force']),
                moment=f.vector('moment', _frozen(_ZERO3), within=RANGES['moment']),
                time_function=time_function)


def _orbit(data, source):
    """Return the Orbit of the ``orbit`` mapping, or None."""
    if data is None:
        return None
    f = _Fields(data, 'orbit', source, _ORBIT_KEYS)
    direction = f.raw('initial_direction', 'along_track')
    if isinstance(direction, str):
        name = f.enum('initial_direction', INITIAL_DIRECTIONS, 'along_track')
        angle = 0.0 if name == 'along_track' else math.pi / 2.0
    elif isinstance(direction, bool) or not isinstance(direction, (int, float)):
        raise ScenarioError(f'{f.path("initial_direction")} must be along_track, radial or an '
                            f'angle [rad], got {_describe(direction)}', source,
                            f.path('initial_direction'))
    else:
        angle = f.float('initial_direction', within=ANGLE_RANGE)
    return Orbit(altitude=f.float('altitude', gt=0.0, within=RANGES['altitude']),
                 mu=f.float('mu', 3.986004418e14, gt=0.0, within=RANGES['mu']),
                 earth_radius=f.float('earth_radius', 6371000.0, gt=0.0,
                                      within=RANGES['earth_radius']),
                 initial_direction_angle=angle,
                 initial_rate=f.enum('initial_rate', INITIAL_RATES, 'lvlh'),
                 gravity_gradient=f.bool('gravity_gradient', True))


def _solver(data, source):
    """Return the SolverSettings of the ``solver`` mapping."""
    f = _Fields(data, 'solver', source, _SOLVER_KEYS)
    return SolverSettings(
        scheme=f.enum('scheme', SCHEMES, 'midpoint'),
        dt=f.float('dt', 0.1, gt=0.0, within=RANGES['dt']),
        convergence=f.enum('convergence', CONVERGENCE_TESTS, 'residual'),
        residual_tol=f.float('residual_tol', 1e-8, gt=0.0, within=RANGES['tolerance']),
        increment_tol=f.float('increment_tol', 0.01, gt=0.0, within=RANGES['tolerance']),
        max_iterations=f.int('max_iterations', 25, ge=1, le=MAX_ITERATIONS),
        max_step_cuts=f.int('max_step_cuts', 4, ge=0, le=MAX_STEP_CUTS),
        predictor=f.enum('predictor', PREDICTORS, 'auto'),
        rotary_inertia=f.bool('rotary_inertia', True),
        tangent_reuse=f.int('tangent_reuse', 0, ge=0, le=MAX_STEPS),
        tangent_refresh=f.enum('tangent_refresh', TANGENT_REFRESHES, 'iteration'),
        element_tangent=f.enum('element_tangent', ELEMENT_TANGENTS, 'closed_form'),
        rho_inf=f.float('rho_inf', 0.9, ge=0.0, le=1.0, within=Range(0.0, 1.0)))


def _floating_kinds(raw, path, source):
    """Return the ``reduced.kinds`` list as a tuple of mode kinds, or None."""
    if raw is None:
        return None
    allowed = tuple(k for k in MODE_KINDS if k != 'rigid')
    if not isinstance(raw, list) or not raw:
        raise ScenarioError(f'{path} must be a non-empty list of mode kinds ({", ".join(allowed)}'
                            f', or bending), got {_describe(raw)}', source, path)
    kinds = []
    for i, name in enumerate(raw):
        kind = MODE_KIND_ALIASES.get(name, name) if isinstance(name, str) else name
        if kind not in allowed:
            raise ScenarioError(f'{path}[{i}] must be one of {", ".join(allowed)} (or bending), '
                                f'got {_describe(name)}', source, f'{path}[{i}]')
        kinds.append(kind)
    return tuple(kinds)


def _strain_modes(raw, path, source):
    """Return ``reduced.strain_modes`` (a mapping of strain kinds to counts) as pairs."""
    if raw is None:
        return DEFAULT_STRAIN_MODES
    if not isinstance(raw, dict) or not raw:
        raise ScenarioError(f'{path} must be a mapping of strain kinds ({", ".join(STRAIN_KINDS)})'
                            f' to counts, got {_describe(raw)}', source, path)
    counts = dict.fromkeys(STRAIN_KINDS, 0)
    for key, count in raw.items():
        where = join_path(path, str(key))
        if key not in STRAIN_KINDS:
            raise ScenarioError(f'{where} is not a strain kind; kinds: {", ".join(STRAIN_KINDS)}',
                                source, where)
        if isinstance(count, bool) or not isinstance(count, int) or not 0 <= count <= 12:
            raise ScenarioError(f'{where} must be an integer in 0..12, got {_describe(count)}',
                                source, where)
        counts[key] = int(count)
    return tuple(counts.items())


def _reduced(data, source):
    """Return the ReducedSettings of the ``reduced`` mapping, or None."""
    if data is None:
        return None
    f = _Fields(data, 'reduced', source, _REDUCED_KEYS)
    method = f.enum('method', REDUCED_METHODS)
    raw_modes = f.raw('modes', {'rigid': 1, 'bending': 2})
    path = f.path('modes')
    if not isinstance(raw_modes, dict) or not raw_modes:
        raise ScenarioError(f'{path} must be a mapping of mode kinds to counts (kinds: '
                            f'{", ".join(MODE_KINDS + tuple(MODE_KIND_ALIASES))}), got '
                            f'{_describe(raw_modes)}', source, path)
    modes = []
    for key, count in raw_modes.items():
        kind = MODE_KIND_ALIASES.get(key, key)
        where = join_path(path, str(key))
        if kind not in MODE_KINDS:
            raise ScenarioError(f'{where} is not a mode kind; kinds: '
                                f'{", ".join(MODE_KINDS + tuple(MODE_KIND_ALIASES))}',
                                source, where)
        if any(kind == k for k, _ in modes):
            raise ScenarioError(f'{where}: kind {kind} is given twice', source, where)
        if isinstance(count, bool) or not isinstance(count, int) or not 0 <= count <= 200:
            raise ScenarioError(f'{where} must be an integer in 0..200, got '
                                f'{_describe(count)}', source, where)
        modes.append((kind, int(count)))
    n_bending = dict(modes).get('bending_in_plane', 0)
    raw_pairs = f.raw('derivatives', [])
    path = f.path('derivatives')
    if not isinstance(raw_pairs, list):
        raise ScenarioError(f'{path} must be a list of [r, s] pairs, got '
                            f'{_describe(raw_pairs)}', source, path)
    pairs = []
    for i, pair in enumerate(raw_pairs):
        where = f'{path}[{i}]'
        if (not isinstance(pair, list) or len(pair) != 2
                or any(isinstance(v, bool) or not isinstance(v, int) for v in pair)
                or not all(1 <= v <= n_bending for v in pair)):
            raise ScenarioError(f'{where} must be a pair [r, s] of in-plane bending modes of '
                                f'the basis, each in 1..{n_bending} (reduced.modes.bending), '
                                f'got {_describe(pair)}', source, where)
        pairs.append((int(pair[0]), int(pair[1])))
    return ReducedSettings(
        method=method, modes=tuple(modes), derivatives=tuple(pairs),
        derivative_method=f.enum('derivative_method', DERIVATIVE_METHODS, 'nelson'),
        update_every=f.int('update_every', 0, ge=0, le=MAX_STEPS),
        frame=f.enum('frame', REDUCED_FRAMES, 'inertial'),
        n_modes=f.int('n_modes', 4, ge=1, le=MAX_MODES),
        kinds=_floating_kinds(f.raw('kinds', None), f.path('kinds'), source),
        nonlinearity=f.enum('nonlinearity', FLOATING_NONLINEARITIES, 'cubic'),
        derivative_step=f.float('derivative_step', 1e-4, gt=0.0,
                                within=RANGES['derivative_step']),
        strain_modes=_strain_modes(f.raw('strain_modes', None), f.path('strain_modes'),
                                   source),
        strain_basis=f.enum('strain_basis', STRAIN_BASES, 'modes'),
        segments=f.int('segments', 3, ge=1, le=64),
        gauss_points=f.int('gauss_points', 8, ge=2, le=16),
        integrator=f.enum('integrator', STRAIN_INTEGRATORS, 'yoshida4'))


PLANE_TOL = 1e-9
"""``reduced.method: strain``: the relative size of an out-of-plane component (a direction, a
moment, a rate) taken as zero."""


def section_axis_along(dcm_BS, axis_B):
    """Return ``(c, sign)``: the section axis (1 or 2) of ``dcm_BS`` along ``axis_B``, or None."""
    for c in (1, 2):
        d = float(dcm_BS[:, c] @ axis_B)
        if abs(abs(d) - 1.0) < PLANE_TOL:
            return c, float(np.sign(d))
    return None


def off_axis(vec, axis):
    """Return the size of ``vec``'s part normal to the unit ``axis``, relative (at least 1)."""
    vec = np.asarray(vec, dtype=float)
    return np.linalg.norm(vec - (vec @ axis) * axis) / max(np.linalg.norm(vec), 1.0)


def along_axis(vec, axis):
    """Return the size of ``vec``'s part along the unit ``axis``, relative (at least 1)."""
    vec = np.asarray(vec, dtype=float)
    return abs(vec @ axis) / max(np.linalg.norm(vec), 1.0)


def _strain_refusal(scenario, head):
    """Return ``(reason, key)`` for what the planar strain model does not model, or None."""
    hub = scenario.hub
    axis = np.array([0.0, 0.0, 1.0])        # the hub angle's axis without hinges: B's z axis
    plane = f'{head} models the plane normal to the hub axis {axis.tolist()}'
    if off_axis(hub.initial_rate_B, axis) > PLANE_TOL:
        return (f'{plane}: hub.initial_rate {np.asarray(hub.initial_rate_B).tolist()} rad/s '
                f'must be along it', 'hub.initial_rate')
    conn = scenario.bars[0].connection
    e1 = np.asarray(conn.dcm_BS[:, 0], dtype=float)
    if abs(e1 @ axis) > PLANE_TOL:
        return (f'{plane}: bars[0].connection.direction {e1.tolist()} must lie in it',
                'bars[0].connection.direction')
    point = np.asarray(conn.point_B, dtype=float)
    if along_axis(point, axis) > PLANE_TOL:
        return (f'{plane} through the hub centre: bars[0].connection.point {point.tolist()} m '
                f'must lie in it', 'bars[0].connection.point')
    if section_axis_along(conn.dcm_BS, axis) is None:
        return (f'{plane}: a section axis of bars[0] must be along it (bars[0].connection.up '
                f'along the hub axis or normal to it)', 'bars[0].connection.up')
    for i, ld in enumerate(scenario.loads):
        if ld.target != 'hub':
            return (f'{head} takes loads on the hub only (moments about its axis); '
                    f'loads[{i}].target is {ld.target!r} (valid: hub)', f'loads[{i}].target')
        if off_axis(ld.moment, axis) > PLANE_TOL:
            return (f'{head} takes hub moments about the hub axis {axis.tolist()} only; '
                    f'loads[{i}].moment is {np.asarray(ld.moment).tolist()} N m',
                    f'loads[{i}].moment')
        force = np.asarray(ld.force, dtype=float)
        if not hub.translation_fixed and np.any(force):
            if ld.frame != 'N':
                return (f'{head} with hub.translation: free takes hub forces in frame N only '
                        f'(a force turning with the hub is not modelled); loads[{i}].frame is '
                        f'{ld.frame!r}', f'loads[{i}].frame')
            if along_axis(force, axis) > PLANE_TOL:
                return (f'{plane}: loads[{i}].force {force.tolist()} N must lie in it',
                        f'loads[{i}].force')
    return None


def reduced_refusal(scenario, method):
    """Return ``(reason, key)``: why reduced ``method`` cannot run ``scenario``, or None.

    Both methods model what the seed report's Part I studies, an unrestrained hub (or a free
    structure) with one beam, and nothing else: no orbit (their modes are those of the
    unrestrained structure, which the gravity gradient restrains), no prescribed hub rotation
    and no hinge (a prescribed rotation turns the structure away from the configuration its
    basis belongs to; the projected model would report hinge torques that carry the residual
    its basis leaves out, 200 times the full model's on ``case1_2bar_L1_iratio5``). The
    floating model needs the hub (its frame is the hub frame); the projected model's
    ``frame: body`` turns about the hub, so it needs one too. The strain model is planar
    (``_strain_refusal``): the bar, its section, the initial rate and the loads' moments in or
    about the plane normal to the hub axis, loads on the hub only (with a free hub, its
    forces in frame N and in the plane).
    """
    head = f'reduced.method: {method}'
    hub = scenario.hub
    if method in ('floating', 'strain') and hub is None:
        frame = ('the floating frame is the hub frame' if method == 'floating'
                 else "the hub is the rod's base")
        return (f'{head} needs a hub ({frame}); hub is missing', 'hub')
    if scenario.orbit is not None:
        return (f'{head} does not model an orbit (its modes are those of the unrestrained '
                f'structure; the gravity gradient restrains them); orbit must be absent',
                'orbit')
    if hub is not None and hub.rotation_mode != 'free':
        return (f'{head} needs a free hub rotation (a prescribed one turns the structure away '
                f'from the configuration of its modes); hub.rotation.mode is '
                f'{hub.rotation_mode!r} (valid: free)', 'hub.rotation.mode')
    if len(scenario.bars) > 1 or isinstance(scenario.bars[0].connection, Hinge):
        k = 1 if len(scenario.bars) > 1 else 0
        kind = 'hinge' if isinstance(scenario.bars[k].connection, Hinge) else 'clamp'
        shape = 'a tree of bars' if not scenario.is_chain else 'a chain of bars'
        return (f'{head} needs one bar, bars[0], clamped or free (seed Part I: a hub with '
                f'one beam); the scenario has {len(scenario.bars)} bar(s), {shape}, '
                f'bars[{k}].connection.type is {kind} (a hinge turns the outer bar away from '
                f'the configuration of the modes, and the hinge torques would carry the '
                f'residual the basis leaves out; another arm on the hub is not in the basis '
                f'either; valid: one bar with connection type '
                f'{"clamp" if hub is not None else "free"})', f'bars[{k}].connection.type')
    if method == 'strain':
        refusal = _strain_refusal(scenario, head)
        if refusal is not None:
            return refusal
    reduced = scenario.reduced
    if (method == 'projected' and hub is None and reduced is not None
            and reduced.frame == 'body'):
        return (f"{head}: reduced.frame 'body' turns the basis about the hub, and the scenario "
                f'has no hub (valid without a hub: inertial)', 'reduced.frame')
    return None


def _check_reduced(scenario):
    """Refuse a ``reduced:`` block whose method cannot run ``scenario`` (``reduced_refusal``)."""
    if scenario.reduced is None:
        return scenario
    refusal = reduced_refusal(scenario, scenario.reduced.method)
    if refusal is not None:
        reason, key = refusal
        raise ScenarioError(reason, scenario.source or None, key, related=('reduced.method',))
    return scenario


def _validate(data, source, default_name):
    """Return the Scenario of the raw mapping ``data``."""
    f = _Fields(data, '', source, _TOP_KEYS)
    duration = f.float('duration', gt=0.0, within=RANGES['duration'])
    output = _Fields(f.raw('output', {}), 'output', source, _OUTPUT_KEYS)
    hub = _hub(f.raw('hub', None), source)
    bars = _bars(f.raw('bars'), source, hub is not None, duration)
    loads = f.raw('loads', [])
    if not isinstance(loads, list):
        raise ScenarioError(f'loads must be a list, got {_describe(loads)}', source, 'loads')
    solver = _solver(f.raw('solver', {}), source)
    _check_steps(duration, solver.dt, source)
    return _check_reduced(Scenario(
        name=f.str('name', default_name), description=f.str('description', ''),
        model=f.enum('model', MODELS, 'elastic'), duration=duration,
        decimation=output.int('decimation', 1, ge=1, le=MAX_STEPS), hub=hub, bars=bars,
        loads=tuple(_load(item, i, source, bars, hub is not None)
                    for i, item in enumerate(loads)),
        orbit=_orbit(f.raw('orbit', None), source), solver=solver,
        reduced=_reduced(f.raw('reduced', None), source), source=source or ''))


# ----------------------------------------------------------------------------------------------
# YAML and overrides
# ----------------------------------------------------------------------------------------------

class _Loader(yaml.SafeLoader):
    """Safe YAML loader that reads ``1e10`` as a float (YAML 1.2) and rejects duplicate keys.

    It also rejects a list or a mapping used as a mapping key, and an integer too long for
    Python's int-from-text conversion, each with its line.
    """

    def construct_mapping(self, node, deep=False):
        """Construct a mapping, raising on a key that appears twice or cannot be a key."""
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == 'tag:yaml.org,2002:merge':
                continue
            if not isinstance(key_node, yaml.ScalarNode):
                kind = 'list' if isinstance(key_node, yaml.SequenceNode) else 'mapping'
                raise yaml.constructor.ConstructorError(
                    'while constructing a mapping', node.start_mark,
                    f'found a {kind} used as a mapping key; keys must be names',
                    key_node.start_mark)
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    'while constructing a mapping', node.start_mark,
                    f'found duplicate key {short_repr(key)}', key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node):
        """Construct an int; one of more digits than Python converts is an error."""
        try:
            return super().construct_yaml_int(node)
        except ValueError as err:
            digits = sum(c.isdigit() for c in node.value)
            raise yaml.constructor.ConstructorError(
                None, None, f'the integer {short_repr(node.value, 40)} has {digits} digits, '
                f'too many to read (at most {sys.get_int_max_str_digits()})',
                node.start_mark) from err


_Loader.add_constructor('tag:yaml.org,2002:int', _Loader.construct_yaml_int)


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$'),
    list('-+0123456789'))


def _parse_yaml(text, source):
    """Return the YAML document ``text``; wrap syntax errors with the line and column.

    The document is composed first and its expanded size counted (``_expanded_size``): more
    than ``MAX_YAML_VALUES`` values, or an alias inside its own anchor, is refused before
    anything is built from it.
    """
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, source)
        return loader.construct_document(node)
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        where = f'line {mark.line + 1}, column {mark.column + 1}: ' if mark else ''
        problem = getattr(err, 'problem', None) or str(err)
        raise ScenarioError(f'YAML syntax error at {where}{problem}', source) from err
    except RecursionError as err:
        raise ScenarioError('the YAML is nested too deeply to read (lists or mappings inside '
                            'one another hundreds of levels deep)', source) from err
    finally:
        loader.dispose()


def _expanded_size(root, source):
    """Return the number of values of the composed YAML ``root`` with every alias expanded.

    Counted over the node graph (an alias is the anchored node itself, shared), each node
    once: linear in the file's size however far the aliases expand. Raises ScenarioError for
    more than ``MAX_YAML_VALUES`` values (an "alias bomb": nested anchors that expand to
    gigabytes) and for an alias used inside its own anchor (a recursive value).
    """
    sizes = {}
    started = set()
    stack = [(root, False)]
    while stack:
        node, finished = stack.pop()
        key = id(node)
        children = _yaml_children(node)
        if finished:
            started.discard(key)
            size = 1 + sum(sizes[id(c)] for c in children)
            if size > MAX_YAML_VALUES:
                line = node.start_mark.line + 1
                raise ScenarioError(f'the YAML value at line {line} expands to more than '
                                    f'{MAX_YAML_VALUES} values (the limit of a scenario file), '
                                    f'through aliases (*name) of anchors (&name): refused',
                                    source)
            sizes[key] = size
            continue
        if key in sizes:
            continue
        if key in started:
            line = node.start_mark.line + 1
            raise ScenarioError(f'the YAML value at line {line} contains an alias of itself '
                                f'(a recursive anchor): refused', source)
        started.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in sizes)
    return sizes[id(root)]


def _yaml_children(node):
    """Return the child nodes of a composed YAML node (keys and values of a mapping)."""
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


_PATH_PART = re.compile(r'^([A-Za-z_][A-Za-z0-9_]*)?((?:\[-?[0-9]+\])*)$')


def _split_key(key):
    """Return the tokens of a dotted key path: 'bars[0].x' and 'bars.0.x' -> ['bars', 0, 'x']."""
    if not isinstance(key, str) or not key:
        raise ScenarioError(f'override key must be a non-empty string, got {_describe(key)}')
    tokens = []
    for part in key.split('.'):
        if re.fullmatch(r'-?[0-9]+', part):
            tokens.append(int(part))
            continue
        match = _PATH_PART.match(part)
        if not part or not match or (match.group(1) is None and not tokens):
            raise ScenarioError(f'override key {key!r} is not a dotted key path (use, e.g., '
                                f'solver.dt or bars[0].elements)', key=key)
        if match.group(1) is not None:
            tokens.append(match.group(1))
        tokens.extend(int(i) for i in re.findall(r'\[(-?[0-9]+)\]', match.group(2)))
    return tokens


def _parse_overrides(overrides):
    """Return ``[(key, tokens, value)]`` from a dict or a list of 'KEY=VALUE' strings."""
    if overrides is None:
        return []
    if isinstance(overrides, dict):
        items = list(overrides.items())
    elif isinstance(overrides, (list, tuple)):
        items = []
        for item in overrides:
            if not isinstance(item, str) or '=' not in item:
                raise ScenarioError(f'override must be KEY=VALUE, got {item!r}')
            key, text = item.split('=', 1)
            items.append((key.strip(), _parse_yaml(text, f'override {item!r}')))
    else:
        raise ScenarioError(f'overrides must be a dict or a list of KEY=VALUE strings, got '
                            f'{_describe(overrides)}')
    return [(key, _split_key(key), value) for key, value in items]


def apply_overrides(data, overrides, source=None):
    """Return a deep copy of the raw mapping ``data`` with ``overrides`` applied.

    ``overrides``: dict of dotted key path -> value, or a list of 'KEY=VALUE' strings whose
    values are parsed as YAML. Missing mappings along the path are created; a list index must
    exist (0 to the length - 1: a negative index is refused). The result is not validated
    here (unknown keys are reported by validation).
    """
    data = copy.deepcopy(data)
    for key, tokens, value in _parse_overrides(overrides):
        node = data
        for depth, token in enumerate(tokens):
            here = _path_of(tokens[:depth])
            last = depth == len(tokens) - 1
            if isinstance(token, int):
                if not isinstance(node, list):
                    raise ScenarioError(f'override {key}: {here} is not a list, got '
                                        f'{_describe(node)}', source, key)
                if token < 0:
                    raise ScenarioError(f'override {key}: index {token} is negative; an index '
                                        f'counts from 0 ({here} has {len(node)} entries, 0 to '
                                        f'{len(node) - 1})', source, key)
                if token >= len(node):
                    raise ScenarioError(f'override {key}: index {token} out of range, {here} '
                                        f'has {len(node)} entries', source, key)
            elif not isinstance(node, dict):
                raise ScenarioError(f'override {key}: {here or "the scenario"} is not a '
                                    f'mapping, got {_describe(node)}', source, key)
            if last:
                node[token] = copy.deepcopy(value)
            elif isinstance(token, str) and node.get(token) is None:
                node[token] = {}
                node = node[token]
            else:
                node = node[token]
    return data


def _path_of(tokens):
    """Return the key path string of ``tokens``."""
    path = ''
    for token in tokens:
        path = join_path(path, token)
    return path


# ----------------------------------------------------------------------------------------------
# Entry points
# ----------------------------------------------------------------------------------------------

def _bundled():
    """Return the bundled scenarios: dict name -> Path."""
    try:
        from flex_deploy_sim.resources import bundled_scenarios
    except ModuleNotFoundError as err:
        # Only while resources.py is not in the tree yet: read the checkout's config/.
        if err.name != 'flex_deploy_sim.resources':
            raise
        directory = Path(__file__).resolve().parent.parent / 'config' / 'scenarios'
        return {p.stem: p for p in sorted(directory.glob('*.yaml'))}
    return bundled_scenarios()


def list_bundled():
    """Return the sorted names of the bundled scenarios (file stems of config/scenarios/)."""
    return sorted(_bundled())


_NOT_THERE = (errno.ENOENT, errno.ENOTDIR, errno.ENAMETOOLONG)


def _stat(path):
    """Return ``os.stat(path)``, None if nothing is there; raise ScenarioError otherwise.

    A symbolic link loop, a dangling link and an unreadable directory are named as such.
    """
    try:
        return os.stat(path)
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise ScenarioError(f'{str(path)!r} is a symbolic link loop (its links never reach '
                                f'a file), not a scenario file', key=str(path)) from None
        if err.errno in _NOT_THERE:
            if os.path.islink(path):
                raise ScenarioError(f'{str(path)!r} is a symbolic link to '
                                    f'{short_repr(os.readlink(path))}, which does not exist',
                                    key=str(path)) from None
            return None
        raise ScenarioError(f'cannot read the scenario file {str(path)!r}: '
                            f'{err.strerror or err}', key=str(path)) from None


def _resolve(source):
    """Return the Path of ``source``: an existing regular file, or a bundled scenario's name.

    A path that exists but is no regular file (a FIFO, a device, a socket, a directory) is
    refused naming what it is, before anything is opened.
    """
    if not isinstance(source, (str, Path)):
        raise ScenarioError(f'scenario source must be a path or a bundled scenario name, got '
                            f'{_describe(source)}')
    if not str(source) or '\0' in str(source):
        raise ScenarioError(f'scenario source must be a path or a bundled scenario name, got '
                            f'{short_repr(str(source))}', key=str(source))
    path = Path(source)
    info = _stat(path)
    if info is not None and stat.S_ISREG(info.st_mode):
        return path
    bundled = _bundled()
    if isinstance(source, str) and source in bundled:
        return bundled[source]
    if info is not None and not stat.S_ISDIR(info.st_mode):
        raise ScenarioError(f'{str(source)!r} is {file_kind(info.st_mode)}, not a regular '
                            f'file: give a scenario file (.yaml) or a bundled scenario name',
                            key=str(source))
    if info is not None:
        inside = sorted(p.name for p in path.glob('*.yaml'))
        listing = (f'; its .yaml files: {", ".join(inside[:10])}'
                   f'{", ..." if len(inside) > 10 else ""}' if inside else
                   '; it holds no .yaml file')
        raise ScenarioError(f'{str(source)!r} is a directory, not a scenario file (give a '
                            f'.yaml file in it, or a bundled scenario name){listing}',
                            key=str(source))
    raise ScenarioError(f'no scenario file {str(source)!r} and no bundled scenario of that '
                        f'name; bundled: {", ".join(sorted(bundled)) or "none"}',
                        key=str(source))


def scenario_from_dict(data, source=None, overrides=None):
    """Return the validated Scenario of the raw mapping ``data`` (as read from YAML).

    ``source``: the file name used in error messages and as the default ``name`` (its stem);
    ``overrides`` as in :func:`load_scenario`. Raises ScenarioError.
    """
    parsed = _parse_overrides(overrides)
    data = apply_overrides(data, overrides, source) if parsed else data
    default_name = Path(str(source)).stem if source else 'unnamed'
    try:
        return _validate(data, source, default_name)
    except ScenarioError as err:
        keys = getattr(err, 'keys', (err.key,))
        culprit = next((k for k, tokens, _ in parsed
                        if any(key is not None and _mentions(key, _path_of(tokens))
                               for key in keys)), None)
        if culprit is None:
            raise
        message = str(err)
        if err.source and message.startswith(f'{err.source}: '):
            message = message[len(f'{err.source}: '):]
        raise ScenarioError(f'{message} (set by override {culprit})', err.source,
                            err.key, keys[1:]) from err


def _mentions(error_key, override_path):
    """Return True if an error at ``error_key`` lies at or below ``override_path``."""
    return (error_key == override_path or error_key.startswith(override_path + '.')
            or error_key.startswith(override_path + '['))


def _read_text(path, name):
    """Return the text of the scenario file ``path``, read without blocking and within bound.

    Opened non-blocking (a FIFO swapped in after ``_resolve`` cannot hang the read) and read
    to at most ``MAX_FILE_BYTES`` + 1 bytes whatever its reported size (a ``/proc`` file
    reports 0); more is refused, as is a file that is not regular once open.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, 'O_CLOEXEC', 0))
    except OSError as err:
        raise ScenarioError(f'cannot read the scenario file: {err.strerror or err}',
                            name) from None
    too_big = (f'the scenario file is larger than the limit of '
               f'{format_bytes(MAX_FILE_BYTES)}')
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioError(f'the scenario file is {file_kind(info.st_mode)}, not a regular '
                                f'file', name)
        if info.st_size > MAX_FILE_BYTES:
            raise ScenarioError(f'the scenario file is {format_bytes(info.st_size)}, more than '
                                f'the limit of {format_bytes(MAX_FILE_BYTES)}', name)
        chunks, size = [], 0
        while size <= MAX_FILE_BYTES:
            chunk = os.read(fd, MAX_FILE_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > MAX_FILE_BYTES:
            raise ScenarioError(too_big, name)
        return b''.join(chunks).decode('utf-8')
    except OSError as err:
        raise ScenarioError(f'cannot read the scenario file: {err.strerror or err}',
                            name) from None
    except UnicodeDecodeError as err:
        raise ScenarioError(f'cannot read the scenario file: it is not UTF-8 text ({err})',
                            name) from None
    finally:
        os.close(fd)


def load_scenario(source, overrides=None):
    """Load, override and validate a scenario.

    ``source``: a path (str or Path) of a YAML file, or the name of a bundled scenario (see
    :func:`list_bundled`). ``overrides``: a dict of dotted key path -> value, or a list of
    'KEY=VALUE' strings with YAML values (``model=rigid``, ``solver.dt=0.05``,
    ``bars[0].elements=8`` or ``bars.0.elements=8``), applied before validation.
    Returns a :class:`Scenario`; raises ScenarioError.
    """
    path = _resolve(source)
    name = str(path)
    data = _parse_yaml(_read_text(path, name), name)
    if data is None:
        raise ScenarioError('the scenario file is empty', name)
    return scenario_from_dict(data, name, overrides)
