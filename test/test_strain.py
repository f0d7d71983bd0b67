"""The strain-coordinate reduced model (``reduced.method: strain``) against closed forms.

- A tip moment ``M`` bends a rod with one constant-curvature mode into the circle of radius
  ``EI / M`` (CASES.md: ``2 pi EI / L`` closes it, ``pi EI / L`` makes a half circle with the
  tip at height ``2 L / pi``), to round-off: the positions are the exact integral of the
  strain.
- The rigid-body limit: a stiff beam (E and G 1e6 times the scenario's) under the hub moment
  turns as one rigid body, ``theta = M0 / I (t / w0 - sin(w0 t) / w0^2)`` with ``I = I0 +
  rho_A L^3 / 3 + rho_I L``; ``model: rigid`` the same.
- Angular momentum: with no load the hub's momentum (the angular momentum of hub and beam)
  is kept to the Newton tolerance over a spinning, ringing run, the energy to the scheme's
  order; under the hub moment it changes by exactly the impulse of the step's loads.
- Convergence to the full model as bending modes are added (part1_hub_beam at M0/10 over
  1.5 s, 16 elements, against the full model at dt 0.000625 s): the error falls by more
  than 3 times per mode up to 4 modes, to under 2e-4 of the RMS signal with the default
  basis.
"""

import math

import numpy as np
import pytest

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.reduced.strain import clamped_free_roots, StrainBasis
from flex_deploy_sim.scenario.loader import load_scenario
from flex_deploy_sim.simulation import Simulation

SCENARIO = 'part1_hub_beam'
EI = 3.0e10 * 5.0e-3         # E Iz of part1_hub_beam [N m^2]
L = 36.0
ONE_MODE = ['reduced.method=strain', 'reduced.strain_basis=legendre',
            'reduced.strain_modes={bending: 1, axial: 0, shear: 0}']


@pytest.mark.parametrize('moment, tip', [
    (2.0 * math.pi * EI / L, (0.0, 0.0)),
    (math.pi * EI / L, (0.0, 2.0 * L / math.pi)),
    (0.5 * math.pi * EI / L, (2.0 * L / math.pi, 2.0 * L / math.pi)),
])
def test_a_tip_moment_bends_one_curvature_mode_into_the_circle(moment, tip):
    """Tip and every FE node on the circle of radius EI / M, to 1e-12 L (round-off).

    On 8 quadrature segments of 8 points (the tip is exact on any: a Gauss rule; the nodes
    between Gauss points take the running integral of the segment's interpolant, 2e-9 L off
    on the default 3 segments for the full circle).
    """
    sim = Simulation(SCENARIO, ONE_MODE + ['bars.0.elements=8', 'reduced.segments=8'])
    st = sim.stepper
    x, r_tip = st.static_tip_moment(moment)
    assert x[1] == pytest.approx(moment * L / EI, rel=1e-14)      # q = kappa L
    np.testing.assert_allclose(r_tip, tip, atol=1e-12 * L)
    # Every node: on the circle through the root, centre (0, EI / M), at angle s M / EI.
    radius = EI / moment
    s = np.linalg.norm(sim.model.x0[st._bar_nodes], axis=1)
    rows = st._point_rows(s)
    from flex_deploy_sim.reduced import _strain_kernels as kern
    zero = np.zeros(st.n)
    r, _, _, phi, _, _, _ = kern.points(x, zero, zero, *rows, *st._geo[:4], *st._geo[5:])
    np.testing.assert_allclose(r[:, 0], radius * np.sin(s / radius), atol=1e-12 * L)
    np.testing.assert_allclose(r[:, 1], radius * (1.0 - np.cos(s / radius)), atol=1e-12 * L)
    np.testing.assert_allclose(phi, s / radius, atol=1e-13)


def test_clamped_free_roots_and_the_mode_curvature_shapes():
    """The roots beta L are 1.87510, 4.69409, 7.85476 (CASES.md); the curvature shapes fit.

    A mode's curvature is 0 at the free end and its integral (the section angle) matches the
    quadrature of the shape.
    """
    np.testing.assert_allclose(clamped_free_roots(3), [1.87510, 4.69409, 7.85476], atol=1e-5)
    basis = StrainBasis(L, 8, 0, 0, 'modes')
    s = np.linspace(0.0, L, 4001)
    Kphi, Bk, _, _ = basis.rows(s)
    np.testing.assert_allclose(Bk[0] * L, 1.0, rtol=1e-12)          # 1 at the root
    np.testing.assert_allclose(Bk[-1] * L, 0.0, atol=1e-9)          # no moment at the tip
    ds = s[1] - s[0]
    trap = np.concatenate([[np.zeros(8)], np.cumsum(0.5 * (Bk[1:] + Bk[:-1]) * ds, axis=0)])
    np.testing.assert_allclose(Kphi, trap, atol=2e-6)


def _hub_angle_rigid(t, M0, w0, inertia):
    return M0 / inertia * (t / w0 - np.sin(w0 * t) / w0 ** 2)


LIGHT = ['bars.0.section.density=1.0', 'hub.inertia=[52.5, 52.5, 52.5]',
         'loads.0.moment=[0.0, 0.0, 1000.0]']


def _rigid_error(extra):
    """Largest |theta - rigid closed form| / its peak over 2 s at dt 0.005 s."""
    ov = ['reduced.method=strain', 'duration=2.0', 'solver.dt=0.005', 'bars.0.elements=4']
    sim = Simulation(SCENARIO, ov + LIGHT + extra)
    rho_A, rho_I = 1.0 * 0.25, 1.0 * 5.0e-3
    inertia = 52.5 + rho_A * L ** 3 / 3.0 + rho_I * L
    t, theta = [], []
    while sim.t < 2.0 - 1e-9:
        sim.advance()
        t.append(sim.t)
        theta.append(sim.state.hub_angle)
    expect = _hub_angle_rigid(np.array(t), 1000.0, 8.77, inertia)
    return np.max(np.abs(np.array(theta) - expect)) / np.max(np.abs(expect))


def test_a_stiff_beam_turns_with_the_hub_as_one_rigid_body():
    """theta(t) tends to the rigid closed form as 1 / E; ``model: rigid`` is on it.

    part1_hub_beam with density, hub inertia and moment 1e-3 times (the same rigid motion):
    E and G 33 and 333 times the scenario's put the first frequency 180 and 570 times above
    w0, the elastic share of the motion ~(w0 / w1)^2 = 3e-5 and 3e-6: errors below 5e-5 and
    5e-6, falling ~10 times. The rigid model: the fourth-order scheme's error at
    w0 dt = 0.044, below 1e-7.
    """
    soft = _rigid_error(['bars.0.section.E=1.0e12', 'bars.0.section.G=3.85e11'])
    stiff = _rigid_error(['bars.0.section.E=1.0e13', 'bars.0.section.G=3.85e12'])
    rigid = _rigid_error(['model=rigid'])
    assert stiff < 5e-6 and soft < 5e-5, (soft, stiff)
    assert 7.0 < soft / stiff < 13.0, (soft, stiff)
    assert rigid < 1e-7, rigid


def test_no_load_keeps_the_angular_momentum_and_the_energy():
    """Spinning hub, beam set ringing by a 0.4 s hub moment pulse then free.

    Free phase: p_theta to 1e-12 relative over 300 steps (Newton tolerance 1e-12), energy
    to 1e-5 relative (fourth-order scheme, bounded); the FE observation of the same node
    velocities gives the same angular momentum to 1e-3 (its mass is the 16-element FE
    interpolation of the rod's, measured 5e-4).
    """
    sim = Simulation(SCENARIO, ['reduced.method=strain', 'bars.0.elements=16',
                                'solver.dt=0.005', 'hub.initial_rate=[0.0, 0.0, 0.3]',
                                'loads.0.time_function={type: hat, t_peak: 0.2, t_end: 0.4, '
                                'peak: 0.3}'])
    while sim.t < 0.5 - 1e-9:
        sim.advance()
    st = sim.stepper
    h0 = st.angular_momentum(sim.state)[2]
    e0 = st.energy(sim.state)
    assert abs(sim.reduced_coordinates()[0]) > 1e-3          # ringing
    hs, es = [], []
    for _ in range(300):
        sim.advance()
        hs.append(st.angular_momentum(sim.state)[2])
        es.append(st.energy(sim.state))
    np.testing.assert_allclose(hs, h0, rtol=1e-12)
    np.testing.assert_allclose(es, e0, rtol=1e-5)
    assert sim.observe().angular_momentum_N[2] == pytest.approx(h0, rel=1e-3)


@pytest.mark.parametrize('integrator', ['yoshida4', 'midpoint'])
def test_the_hub_momentum_changes_by_the_impulse_of_the_moment(integrator):
    """p_theta(t_n) - p_theta(0) = sum over (sub)steps of h M(ends averaged), to 1e-11."""
    sim = Simulation(SCENARIO, ['reduced.method=strain', 'solver.dt=0.005', 'bars.0.elements=4',
                                f'reduced.integrator={integrator}'])
    st = sim.stepper
    w = st._weights
    h0 = st.angular_momentum(sim.state)[2]
    M = lambda t: 1.0e6 * math.sin(8.77 * t)       # noqa: E731
    impulse = 0.0
    for _ in range(100):
        t = sim.t
        for wk in w:
            impulse += wk * sim.dt * 0.5 * (M(t) + M(t + wk * sim.dt))
            t += wk * sim.dt
        sim.advance()
    h = st.angular_momentum(sim.state)[2]
    assert h - h0 == pytest.approx(impulse, rel=1e-11)


def _tip_history(extra, dt, duration=1.5):
    sim = Simulation(SCENARIO, ['loads.0.moment=[0.0, 0.0, 1.0e5]', 'bars.0.elements=16',
                                f'duration={duration}', f'solver.dt={dt}'] + extra)
    every = int(round(0.05 / dt))
    tips = []
    k = 0
    while sim.t < duration - 1e-9:
        sim.advance()
        k += 1
        if k % every == 0:
            tips.append(sim.observe().tip_deflection)
    return np.array(tips)


def test_adding_bending_modes_converges_to_the_full_model():
    """M0/10 over 1.5 s: RMS error / RMS signal falls > 3x per mode up to 4 modes.

    Measured 93 %, 3.1 %, 0.15 %, 0.022 %; < 2e-4 with the default basis (6 bending, 2 axial,
    4 shear; measured 4.9e-5; the reference's own time error is ~1e-5 here).
    """
    ref = _tip_history([], 0.000625)
    errors = []
    for nb in (1, 2, 3, 4):
        tips = _tip_history(['reduced.method=strain',
                             f'reduced.strain_modes={{bending: {nb}, axial: 2, shear: 4}}'],
                            0.005)
        errors.append(np.sqrt(np.mean((tips - ref) ** 2) / np.mean(ref ** 2)))
    default = _tip_history(['reduced.method=strain'], 0.005)
    errors.append(np.sqrt(np.mean((default - ref) ** 2) / np.mean(ref ** 2)))
    assert all(b < a / 3.0 for a, b in zip(errors[:4], errors[1:4])), errors
    assert errors[-1] < 2e-4, errors


@pytest.mark.parametrize('overrides, key', [
    (['hub.translation=free', 'loads.0.frame=B', 'loads.0.force=[1.0, 0.0, 0.0]'],
     'loads[0].frame'),
    (['hub.translation=free', 'loads.0.force=[1.0, 0.0, 1.0]'], 'loads[0].force'),
    (['loads.0.moment=[1.0e5, 0.0, 1.0e6]'], 'loads[0].moment'),
    (['loads.0.target=bar', 'loads.0.bar=0', 'loads.0.node=-1'], 'loads[0].target'),
    (['bars.0.connection.direction=[0.0, 0.6, 0.8]'], 'bars[0].connection.direction'),
    (['bars.0.connection.point=[0.0, 0.0, 1.0]'], 'bars[0].connection.point'),
    (['hub.initial_rate=[0.1, 0.0, 0.0]'], 'hub.initial_rate'),
    (['reduced.strain_modes={bending: 2, twist: 1}'], 'reduced.strain_modes.twist'),
    (['reduced.strain_modes={bending: 13}'], 'reduced.strain_modes.bending'),
    (['reduced.integrator=rk4'], 'reduced.integrator'),
])
def test_what_the_planar_strain_model_does_not_model_is_refused(overrides, key):
    """Refused when the scenario loads, with the key and the valid values."""
    with pytest.raises(ScenarioError) as err:
        load_scenario(SCENARIO, ['reduced.method=strain'] + overrides)
    assert err.value.key == key, str(err.value)


def test_a_hinged_bar_is_refused_by_the_strain_model():
    with pytest.raises(ScenarioError) as err:
        load_scenario('case1_2bar_L1_iratio5', ['reduced.method=strain'])
    assert err.value.key == 'bars[1].connection.type'


def test_an_off_axis_wrench_torque_is_refused_and_an_axial_one_acts():
    """The node's hook refuses an off-axis torque with the reason; one along the axis acts.

    It changes the hub momentum by T t (to 1e-10).
    """
    import dataclasses
    from flex_deploy_sim.fem.dynamics import HubWrench
    sim = Simulation(SCENARIO, ['loads=[]', 'reduced.method=strain', 'solver.dt=0.01',
                                'bars.0.elements=4'])
    st = sim.stepper
    assert 'off it' in st.refuse_wrench(HubWrench('B', (0.0, 0.0, 0.0), (1.0, 0.0, 5.0)))
    good = HubWrench('B', (1.0e3, 0.0, 0.0), (0.0, 0.0, 1.0e5))
    assert st.refuse_wrench(good) is None
    sim.set_inputs(dataclasses.replace(sim.inputs, hub_wrench=good))
    for _ in range(20):
        sim.advance()
    assert st.angular_momentum(sim.state)[2] == pytest.approx(1.0e5 * sim.t, rel=1e-10)


def test_the_batch_run_describes_the_model_and_its_coordinates():
    sim = Simulation(SCENARIO, ['reduced.method=strain', 'duration=0.05'])
    text = sim.basis_description()
    assert '6 bending' in text and '2 axial' in text and '4 shear' in text
    sim.advance()
    assert sim.reduced_coordinates().shape == (12,)


def test_a_full_model_state_is_taken_over_by_the_fit():
    """``from_state``: a full model's state at M0/10 after 1 s, fitted by the rod.

    Node positions to 2e-5 m (measured 6.7e-6 m on a 0.05 m tip deflection, 36 m bar: the
    16-element FE shape against the rod's modes), velocities to 1e-3 of the largest
    (measured 1.1e-4), the hub's rate exactly.
    """
    ov = ['bars.0.elements=16', 'solver.dt=0.001', 'loads.0.moment=[0.0, 0.0, 1.0e5]']
    full = Simulation(SCENARIO, ov)
    while full.t < 1.0 - 1e-9:
        full.advance()
    strain = Simulation(SCENARIO, ov + ['reduced.method=strain']).stepper
    s = strain.from_state(full.state)
    np.testing.assert_allclose(s.x, full.state.x, atol=2e-5)
    np.testing.assert_allclose(s.v, full.state.v, atol=1e-3 * np.abs(full.state.v).max())
    np.testing.assert_allclose(s.W[0], full.state.W[0], rtol=1e-12, atol=1e-15)
    assert s.hub_angle == full.state.hub_angle
    assert strain.from_state(s) is s


FREE = ['hub.translation=free', 'bars.0.elements=16']


def test_a_free_hub_follows_the_full_model():
    """``hub.translation: free`` at M0/10 over 1.5 s against the full model (dt 0.000625 s).

    Tip deflection to 2e-4 of the RMS signal (measured 4.5e-5), the hub's position to 1e-5 m
    on its 0.09 m excursion (measured 1.4e-6 m).
    """
    def run(extra, dt):
        sim = Simulation(SCENARIO, FREE + ['loads.0.moment=[0.0, 0.0, 1.0e5]',
                                           'duration=1.5', f'solver.dt={dt}'] + extra)
        tips, hub = [], []
        k = 0
        every = int(round(0.05 / dt))
        while sim.t < 1.5 - 1e-9:
            sim.advance()
            k += 1
            if k % every == 0:
                tips.append(sim.observe().tip_deflection)
                hub.append(np.array(sim.state.x[0]))
        return np.array(tips), np.array(hub)

    ref_tip, ref_hub = run([], 0.000625)
    tip, hub = run(['reduced.method=strain'], 0.005)
    assert np.sqrt(np.mean((tip - ref_tip) ** 2) / np.mean(ref_tip ** 2)) < 2e-4
    assert np.max(np.abs(ref_hub)) > 0.05
    np.testing.assert_allclose(hub, ref_hub, atol=1e-5)


def test_a_free_hub_keeps_both_momenta_and_takes_the_impulse_of_a_force():
    """A free hub keeps its momenta with no load and takes a force's impulse exactly.

    After a moment pulse, 200 steps: the linear momentum kept to 1e-12 of m v and the angular
    momentum about the hub's initial centre to 1e-12 of H (measured 3e-14: the discrete
    Noether invariant of the variational midpoint rule, whose rotation about that point
    turns the hub's offset and shifts its angle); a constant force in N adds exactly F t to
    the linear momentum (1e-11).
    """
    sim = Simulation(SCENARIO, FREE + ['reduced.method=strain', 'solver.dt=0.005',
                                       'loads.0.time_function={type: hat, t_peak: 0.2, '
                                       't_end: 0.4, peak: 0.3}'])
    while sim.t < 0.5 - 1e-9:
        sim.advance()
    st = sim.stepper
    P0, H0 = st.linear_momentum(sim.state), st.angular_momentum(sim.state)
    scale = sim.model.total_mass * np.abs(sim.state.v).max()
    assert scale > 1.0 and abs(H0[2]) > 1.0
    for _ in range(200):
        sim.advance()
        np.testing.assert_allclose(st.linear_momentum(sim.state), P0, atol=1e-12 * scale)
        np.testing.assert_allclose(st.angular_momentum(sim.state), H0, rtol=1e-12)
    pushed = Simulation(SCENARIO, FREE + ['reduced.method=strain', 'solver.dt=0.005',
                                          'loads=[{target: hub, frame: N, force: [300.0, '
                                          '-200.0, 0.0], time_function: {type: constant}}]'])
    for _ in range(100):
        pushed.advance()
    np.testing.assert_allclose(pushed.stepper.linear_momentum(pushed.state),
                               np.array([300.0, -200.0, 0.0]) * pushed.t, rtol=1e-11)


def test_the_batch_summary_names_the_reduced_method_and_its_basis(capsys):
    """``simulate``'s end-of-run text: the reduced method instead of the unused scheme."""
    from flex_deploy_sim.studies.cli import main
    assert main(['simulate', SCENARIO, '--set', 'reduced.method=strain', '--set',
                 'duration=0.05']) == 0
    text = capsys.readouterr()
    text = text.out + text.err
    assert '(elastic, reduced.method strain, dt = 0.01 s)' in text
    assert 'strain coordinates: beam as a planar Reissner rod on 12 strain modes' in text
    assert 'trapezoidal' not in text
