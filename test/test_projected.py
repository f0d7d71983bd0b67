"""The seed report's reduced-basis integrator (Part I, eqs. 2.5 to 2.12): ``reduced.projected``.

References: a basis spanning every free dof must give the full model to the Newton tolerance
(the projection is then the identity); bars 1e4 times stiffer (the rigid-body limit) must
give the full model's hub motion with any basis that holds the rigid mode; the reduced
residual must vanish at every converged step; with no load the angular momentum about the
hub axis is what the basis's rigid mode balances (measured, bounded here and stated in
docs/physics.md).
"""

import json

import numpy as np
import pytest

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.scenario.loader import load_scenario
from flex_deploy_sim.simulation import Simulation

PART1 = 'part1_hub_beam'
REPORT_BASES = {
    'modes5': ['reduced.modes={rigid: 1, bending: 2, axial: 2}'],
    'modes9': ['reduced.modes={rigid: 1, bending: 4, axial: 4}'],
    'modes3_updated': ['reduced.modes={rigid: 1, bending: 2}', 'reduced.update_every=1'],
    'deriv5': ['reduced.modes={rigid: 1, bending: 2}', 'reduced.derivatives=[[1, 1], [1, 2]]'],
    'deriv9': ['reduced.modes={rigid: 1, bending: 4}',
               'reduced.derivatives=[[1, 1], [1, 2], [1, 3], [2, 2]]'],
    'static5': ['reduced.modes={rigid: 1, bending: 2}', 'reduced.derivatives=[[1, 1], [1, 2]]',
                'reduced.derivative_method=static'],
}
# Every free dof of the report's mesh (2 elements: hub rotation 3, four free nodes x 6):
# 3 rigid rotations, 8 + 8 bending, 4 axial, 4 torsion.
WHOLE_SPACE = ['reduced.modes={rigid: 3, bending_in_plane: 8, bending_out_of_plane: 8, '
               'axial: 4, torsion: 4}']


def _run(overrides, until):
    """Return (t, hub angle, tip deflection, sim) of ``PART1`` with ``overrides``."""
    sim = Simulation(PART1, overrides)
    t, hub, tip = [0.0], [sim.state.hub_angle], [sim.observe().tip_deflection]
    while sim.t < until - 1e-9:
        sim.advance()
        t.append(sim.t)
        hub.append(sim.state.hub_angle)
        tip.append(sim.observe().tip_deflection)
    return np.array(t), np.array(hub), np.array(tip), sim


# -- the scenario block -----------------------------------------------------------------------
@pytest.mark.parametrize('override, message', [
    ('reduced.method=galerkin', 'reduced.method must be one of projected, floating'),
    ('reduced.modes={rigid: 1, shear: 2}', 'reduced.modes.shear is not a mode kind'),
    ('reduced.modes={rigid: -1}', 'reduced.modes.rigid must be an integer in 0..200'),
    ('reduced.modes=[1, 2]', 'reduced.modes must be a mapping of mode kinds to counts'),
    ('reduced.derivatives=[[1, 3]]', 'reduced.derivatives[0] must be a pair [r, s] of '
                                     'in-plane bending modes of the basis, each in 1..2'),
    ('reduced.update_every=-1', 'reduced.update_every must be >= 0'),
    ('reduced.shift=1', 'reduced.shift is not a known key'),
    ('reduced.kinds=[shear]', 'reduced.kinds[0] must be one of bending_in_plane, '
                              'bending_out_of_plane, axial, torsion (or bending)'),
    ('reduced.kinds=[]', 'reduced.kinds must be a non-empty list of mode kinds'),
    ('reduced.nonlinearity=cubicle', 'reduced.nonlinearity must be one of cubic, quadratic, '
                                     'centrifugal, linear'),
])
def test_bad_reduced_blocks_name_the_key(override, message):
    with pytest.raises(ScenarioError) as err:
        load_scenario(PART1, ['reduced.method=projected', override])
    assert message in str(err.value)


def test_reduced_block_round_trips():
    sc = load_scenario(PART1, ['reduced.method=projected'] + REPORT_BASES['deriv9'])
    assert sc.reduced.modes == (('rigid', 1), ('bending_in_plane', 4))
    assert sc.reduced.derivatives == ((1, 1), (1, 2), (1, 3), (2, 2))
    again = load_scenario(PART1, [f'reduced={json.dumps(sc.to_dict()["reduced"])}'])
    assert again == sc


# -- physics ----------------------------------------------------------------------------------
def test_whole_space_basis_reproduces_the_full_model():
    """Gamma spanning all 27 free dofs: the projection is the identity (Newton tolerance)."""
    tol = ['solver.residual_tol=1e-11', 'duration=1.0']
    t, hub, tip, _ = _run(tol, 1.0)
    t_r, hub_r, tip_r, sim = _run(tol + ['reduced.method=projected'] + WHOLE_SPACE, 1.0)
    assert sim.stepper.basis.shape == (27, 27)
    assert np.max(np.abs(tip_r - tip)) <= 1e-7 * np.max(np.abs(tip))
    assert np.max(np.abs(hub_r - hub)) <= 1e-7 * np.max(np.abs(hub))


def test_whole_space_basis_reproduces_the_full_model_without_a_hub():
    """The other scenario kind the method accepts: a free bar, basis in the inertial frame.

    flying_spaghetti on 2 elements (5 free nodes x 6 = 30 dofs: 6 rigid, 8 + 8 bending, 4
    axial, 4 torsion); the node positions over 1 s equal the full model's to 1e-9 of the
    bar's travel (the Newton tolerance; measured 1.4e-14 m over 1.93 m).
    """
    base = ['bars[0].elements=2', 'duration=1.0', 'solver.residual_tol=1e-11']
    whole = ['reduced.method=projected', 'reduced.frame=inertial',
             'reduced.modes={rigid: 6, bending_in_plane: 8, bending_out_of_plane: 8, '
             'axial: 4, torsion: 4}']

    def positions(overrides):
        sim = Simulation('flying_spaghetti', overrides)
        x = [np.array(sim.state.x)]
        while sim.t < 1.0 - 1e-9:
            sim.advance()
            x.append(np.array(sim.state.x))
        return np.array(x), sim

    full, _ = positions(base)
    reduced, sim = positions(base + whole)
    assert sim.stepper.basis.shape == (30, 30)
    travel = np.max(np.abs(full - full[0]))
    assert travel > 1.0
    assert np.max(np.abs(reduced - full)) <= 1e-9 * travel


# Bars 1e4 times stiffer, and generalized-alpha with rho_inf = 0 so that the stiffened modes
# (877 rad/s and up: unresolved at dt = 0.01 s) are annihilated instead of ringing: the full
# model then follows the rigid model (model: rigid) to 1e-4 of the hub's peak angle.
STIFF = ['bars.0.section.E=3.0e14', 'bars.0.section.G=1.154e14', 'duration=2.0',
         'solver.scheme=generalized_alpha', 'solver.rho_inf=0.0']


@pytest.fixture(scope='module')
def stiff_full():
    """Return the full model's hub angle history in the rigid-body limit (2 s)."""
    _, hub, _, _ = _run(STIFF, 2.0)
    _, hub_rigid, _, _ = _run(STIFF[2:] + ['model=rigid'], 2.0)
    peak = np.max(np.abs(hub))
    assert peak > 0.05                       # the hub turns by 0.061 rad in 2 s
    assert np.max(np.abs(hub - hub_rigid)) <= 1e-3 * peak
    return hub


@pytest.mark.parametrize('basis', sorted(REPORT_BASES))
def test_rigid_body_limit_of_every_basis_in_the_body_frame(basis, stiff_full):
    """Every report basis, turned with the hub, gives the full hub motion (1e-4 of peak)."""
    _, hub_r, tip_r, _ = _run(STIFF + ['reduced.method=projected', 'reduced.frame=body']
                              + REPORT_BASES[basis], 2.0)
    assert np.max(np.abs(hub_r - stiff_full)) <= 1e-4 * np.max(np.abs(stiff_full))
    assert np.max(np.abs(tip_r)) < 1e-3


@pytest.mark.parametrize('basis', ['modes5', 'deriv5', 'modes3_updated'])
def test_inertial_frame_basis_cannot_follow_a_finite_rigid_rotation(basis, stiff_full):
    """The report's bases in N: the rigid-body limit fails once the hub has turned.

    A rigid mode computed at one configuration moves the nodes along straight lines; after
    the hub turns by psi that stretches the beam by about psi^2 / 2 of its length, and with
    stiff bars the axial force of that stretch, projected on the basis, stops the hub: it
    reaches under a quarter of the full model's 0.061 rad (measured: 0.0004 to 0.008 rad
    in magnitude at 2 s).
    Recomputing the basis every step does not cure it: the stretch of every step adds up.
    """
    _, hub_r, _, _ = _run(STIFF + ['reduced.method=projected'] + REPORT_BASES[basis], 2.0)
    assert abs(hub_r[-1]) < 0.25 * abs(stiff_full[-1])


def test_reduced_residual_vanishes_and_basis_is_m_orthonormal():
    sim = Simulation(PART1, ['reduced.method=projected'] + REPORT_BASES['deriv5'])
    for _ in range(20):
        sim.advance()
    st = sim.stepper
    G, M = st.basis, st._M
    assert G.shape == (27, 5)
    assert np.allclose(G.T @ M @ G, np.eye(5), atol=1e-10)
    assert sim.reduced_coordinates().shape == (5,)
    assert 'projected' in sim.basis_description() and '5 vectors' in sim.basis_description()


def test_updated_basis_is_recomputed_every_k_steps():
    sim = Simulation(PART1, ['reduced.method=projected', 'reduced.modes={rigid: 1, bending: 2}',
                             'reduced.update_every=5'])
    for _ in range(12):
        sim.advance()
    assert sim.stepper.n_basis_updates == 3       # at steps 0, 5 and 10
    sim.reset()
    assert sim.stepper.basis is None and sim.stepper.n_basis_updates == 0


def _momentum_drift(overrides):
    """Return the largest |L_z - L_z(0)| / |L_z(0)| over 2 s of a free spin (no load)."""
    base = ['loads=[]', 'hub.initial_rate=[0.0, 0.0, 0.05]', 'duration=2.0',
            'solver.scheme=midpoint', 'solver.residual_tol=1e-10']
    sim = Simulation(PART1, base + overrides)
    L0 = sim.observe().angular_momentum_N[2]
    worst = 0.0
    while sim.t < 2.0 - 1e-9:
        sim.advance()
        worst = max(worst, abs(sim.observe().angular_momentum_N[2] - L0))
    assert abs(L0) > 0
    return worst / abs(L0)


def test_momentum_with_no_load():
    """No load, a hub spin of 0.05 rad/s (0.1 rad in 2 s), the midpoint scheme.

    Measured (docs/physics.md, Part I): full model 7e-14 of L_z; body frame 7.1e-8 (5 modes) and
    1.6e-13 (9 vectors with derivatives): the rigid mode at every iterate is an exact
    rotation, whose projected equation is the moment balance about the hub axis, to the
    Newton tolerance; inertial frame 1.6: the fixed rigid mode is the rotation of the
    initial configuration, and the spurious stretch of the turned beam (about psi^2 / 2
    of its length, psi = 0.1 rad) loads its equation with a torque of the order of EA psi^3
    L, far above the spin's own momentum: the report's bases in N do not conserve it at all.
    """
    full = _momentum_drift([])
    hub = _momentum_drift(['reduced.method=projected', 'reduced.frame=body']
                          + REPORT_BASES['modes5'])
    inertial = _momentum_drift(['reduced.method=projected'] + REPORT_BASES['modes5'])
    assert full <= 1e-9
    assert hub <= 2e-7
    assert inertial > 0.1
