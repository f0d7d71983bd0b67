"""Driven hinges (``scenario.drives``, ``solver.driven``): closed forms and conservation laws.

The closed forms are those of a rigid bar of mass m, length L on a hinge at the centre of
a hub whose centre is fixed (mass per length 2 kg/m, L = 10 m: ``I_bar = m L^2 / 3``,
exact for the consistent mass of the 3-node elements; no rotary inertia, so nothing else
turns with the bar).
"""

import math

import numpy as np
import pytest

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.fem.observables import energies, momenta
from flex_deploy_sim.fem.rotations import cross
from flex_deploy_sim.scenario.loader import scenario_from_dict
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.solver.compiled import step_kernels
from flex_deploy_sim.solver.driven import drive_energy, DrivenStepper
from flex_deploy_sim.solver.integrators import Stepper

M_BAR = 20.0
L_BAR = 10.0
I_BAR = M_BAR * L_BAR ** 2 / 3.0
I_HUB = 2000.0


def _bar(name, drive, parent='hub', elements=2, **connection):
    conn = {'type': 'hinge', 'parent': parent, 'axis': [0.0, 0.0, 1.0], 'drive': drive}
    if parent == 'hub':
        conn.update(point=[0.0, 0.0, 0.0], direction=[1.0, 0.0, 0.0], up=[0.0, 0.0, 1.0])
    conn.update(connection)
    return {'name': name, 'length': L_BAR, 'elements': elements,
            'section': {'E': 7e10, 'G': 2.7e10, 'A': 1e-3, 'Iy': 1e-5, 'Iz': 1e-5, 'J': 2e-5,
                        'mass_per_length': M_BAR / L_BAR},
            'connection': conn}


def _scenario(drive, model='rigid', held=True, dt=0.01, duration=10.0, scheme='midpoint',
              bars=None, tol=1e-12, limits=None, initial=0.0, rho_inf=0.9):
    rotation = {'mode': 'free', 'axis': [0.0, 0.0, 1.0]}
    if held:
        rotation = {'mode': 'prescribed', 'axis': [0.0, 0.0, 1.0],
                    'schedule': {'type': 'hold', 'value': 0.0}}
    extra = {'initial_angle': initial}
    if limits is not None:
        extra['limits'] = limits
    return scenario_from_dict({
        'name': 'driven_test', 'model': model, 'duration': duration,
        'hub': {'mass': 500.0, 'inertia': [I_HUB] * 3, 'translation': 'fixed',
                'rotation': rotation},
        'bars': bars or [_bar('arm', drive, **extra)],
        'solver': {'scheme': scheme, 'dt': dt, 'residual_tol': tol,
                   'rotary_inertia': model != 'rigid', 'rho_inf': rho_inf,
                   'max_iterations': 30}})


def _history(sim, n):
    out = [(sim.t, sim.state.hinges.angle.copy(), sim.state)]
    for _ in range(n):
        sim.advance()
        out.append((sim.t, sim.state.hinges.angle.copy(), sim.state))
    return out


def _frequency(t, y):
    """Return the mean angular frequency [rad/s] of ``y(t)`` from its upward zero crossings."""
    idx = np.nonzero((y[:-1] < 0.0) & (y[1:] >= 0.0))[0]
    # Cubic interpolation of the crossing from the 4 samples around it.
    times = []
    for i in idx:
        j = slice(max(i - 1, 0), i + 3)
        c = np.polyfit(t[j] - t[i], y[j], 3)
        roots = np.roots(c)
        r = [x.real for x in roots if abs(x.imag) < 1e-12 and -1e-9 <= x.real <= t[i + 1] - t[i]]
        times.append(t[i] + r[0])
    times = np.array(times)
    return 2.0 * math.pi * (len(times) - 1) / (times[-1] - times[0])


def test_fixed_hub_spring_frequency_is_sqrt_k_over_I():
    """Small amplitude on a held hub: omega = sqrt(k / I_bar) to 1e-4 relative."""
    k = I_BAR * 4.0                       # omega = 2 rad/s
    sim = Simulation(_scenario({'type': 'spring', 'stiffness': k, 'free_angle': 1e-4},
                               dt=math.pi / 400.0, duration=40.0))
    h = _history(sim, 900)
    t = np.array([x[0] for x in h])
    y = np.array([x[1][0] for x in h]) - 1e-4
    omega = _frequency(t, y)
    # The midpoint rule's period error (omega dt)^2 / 12 = 5e-6.
    assert omega == pytest.approx(2.0, rel=1e-4)


def test_large_amplitude_period_from_energy():
    """A 2.5 rad swing on a free hub: the period is the energy quadrature's to 1e-4.

    The hinge sits r = 3 m from the centre of the hub (free rotation, centre fixed), so the
    inertia the spring drives changes with the angle: with zero momentum the hub's rate is
    ``-M12 / M11 theta_dot`` and ``I_eff(theta) theta_dot^2 / 2 + k (theta - A)^2 / 2 = E``,
    ``I_eff = M22 - M12^2 / M11`` (planar two-body inertias, written here from the
    geometry: ``M11 = I_hub + m (r^2 + r L cos(theta) + L^2 / 3)``, ``M12 = m (L^2 / 3 +
    r L cos(theta) / 2)``, ``M22 = m L^2 / 3``). From rest at 0 the angle swings to 2A;
    with ``theta = A (1 - cos u)`` the period is ``2 int_0^pi sqrt(I_eff / k) du``.
    """
    k, A, r = 400.0, 1.25, 3.0
    m, L = M_BAR, L_BAR
    u = np.linspace(0.0, math.pi, 4001)
    c = np.cos(A * (1.0 - np.cos(u)))
    M11 = I_HUB + m * (r * r + r * L * c + L * L / 3.0)
    M12 = m * (L * L / 3.0 + 0.5 * r * L * c)
    I_eff = m * L * L / 3.0 - M12 ** 2 / M11
    period = 2.0 * np.trapezoid(np.sqrt(I_eff / k), u)
    dt = period / 400.0
    sim = Simulation(_scenario({'type': 'spring', 'stiffness': k, 'free_angle': A},
                               held=False, dt=dt, duration=dt * 900,
                               bars=[_bar('arm', {'type': 'spring', 'stiffness': k,
                                                  'free_angle': A}, point=[r, 0.0, 0.0])]))
    h = _history(sim, 900)
    t = np.array([x[0] for x in h])
    y = np.array([x[1][0] for x in h]) - A
    assert 2.0 * math.pi / _frequency(t, y) == pytest.approx(period, rel=1e-4)
    assert np.max(y) == pytest.approx(A, rel=1e-5)


def test_free_hub_two_body_frequency():
    """Free hub: omega = sqrt(k (1 / I_bar + 1 / I_hub)) (hinge at the hub centre)."""
    k = 500.0
    expected = math.sqrt(k * (1.0 / I_BAR + 1.0 / I_HUB))
    dt = 2.0 * math.pi / expected / 400.0
    sim = Simulation(_scenario({'type': 'spring', 'stiffness': k, 'free_angle': 1e-4},
                               held=False, dt=dt, duration=dt * 900))
    h = _history(sim, 900)
    t = np.array([x[0] for x in h])
    y = np.array([x[1][0] for x in h]) - 1e-4
    assert _frequency(t, y) == pytest.approx(expected, rel=1e-4)


@pytest.mark.parametrize('scheme', ['trapezoidal', 'generalized_alpha'])
def test_motor_on_a_held_hub_turns_the_bar_as_tau_t2_over_2I(scheme):
    """Constant motor torque, held hub, rigid bar: theta = tau t^2 / (2 I_bar) to 1e-9.

    The end-point schemes hold the equation with the exact kinematic accelerations, and
    Newmark integrates a constant acceleration exactly.
    """
    tau = 3.0
    sim = Simulation(_scenario({'type': 'motor', 'motor': {'scale': tau}}, dt=0.05,
                               duration=4.0, scheme=scheme))
    for _ in range(80):
        sim.advance()
        th = sim.state.hinges.angle[0]
        assert th == pytest.approx(tau * sim.t ** 2 / (2.0 * I_BAR), rel=1e-9)
    assert sim.observe().hinge_torques[0] == pytest.approx(tau, rel=1e-12)


def test_motor_on_a_held_hub_midpoint_is_second_order():
    """The midpoint scheme: off by O((theta_dot dt)^2) (its chord against the arc).

    Its momentum balance takes the nodes' velocity change over the step along the
    midpoint's geometry, a relative error of about ``(theta_dot dt)^2 / 8``: below 1e-6
    here, and 4 times smaller at half the step.
    """
    tau = 3.0
    errors = []
    for dt in (0.05, 0.025):
        sim = Simulation(_scenario({'type': 'motor', 'motor': {'scale': tau}}, dt=dt,
                                   duration=4.0))
        for _ in range(round(4.0 / dt)):
            sim.advance()
        exact = tau * sim.t ** 2 / (2.0 * I_BAR)
        errors.append(abs(sim.state.hinges.angle[0] / exact - 1.0))
    assert errors[0] < 1e-6
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.05)


def _momentum_error(model, dt, duration=10.0, scheme='midpoint'):
    """Return the largest |H_z| over a free-hub motor run, and the bar's peak momentum."""
    drive = {'type': 'motor', 'motor': {'scale': 5.0, 'torque': {
        'type': 'sine', 'amplitude': 1.0, 'omega': 1.3}}}
    sim = Simulation(_scenario(drive, model=model, held=False, dt=dt, duration=duration,
                               scheme=scheme))
    peak = worst = 0.0
    for _ in range(round(duration / dt)):
        sim.advance()
        peak = max(peak, I_BAR * abs(sim.state.hinges.rate[0]))
        worst = max(worst, abs(momenta(sim.model, sim.state)[1][2]))
    return worst, peak


def test_motor_on_a_free_hub_keeps_the_momentum():
    """Any motor torque is internal: H_z stays at zero to 1e-9 of the bar's momentum.

    Elastic bars, midpoint scheme: exact (the hinge turns one node, whose balance is
    written in angular momentum). The rigid model moves every node of the bar along the
    hinge's arc, which the midpoint's chord follows to O(dt^2) only: second order there.
    """
    worst, peak = _momentum_error('elastic', 0.05)
    assert peak > 1.0
    assert worst < 1e-9 * peak
    coarse, _ = _momentum_error('rigid', 0.1)
    fine, _ = _momentum_error('rigid', 0.05)
    assert coarse / fine == pytest.approx(4.0, rel=0.1)
    assert fine < 1e-5 * peak


def test_held_hub_reaction_torque_integrates_to_the_momentum():
    """Held hub: H_z(t) = the time integral of the torque that holds the hub.

    The holder's torque is the sum of every node's residual moment about the hub centre
    (inertia + internal - applied: the masters' are zero, the hub's and its slaves' are
    what the holder supplies), at the midpoint positions where the scheme writes it; the
    midpoint balance makes ``dt`` times it the momentum change of the step (elastic bars,
    motor, spring and damper together).
    """
    drive = {'type': 'motor', 'motor': {'scale': 4.0, 'torque': {
        'type': 'sine', 'amplitude': 1.0, 'omega': 0.9}}, 'stiffness': 20.0, 'damping': 3.0}
    sim = Simulation(_scenario(drive, model='elastic', held=True, dt=0.05, duration=10.0))
    impulse = 0.0
    for _ in range(200):
        sim.advance()
        s = sim.state
        arm = s.arm_origin - s.arm_origin[0]
        impulse += sim.dt * (s.reaction_m.sum(0) + cross(arm, s.reaction_x).sum(0))[2]
        h = momenta(sim.model, s)[1][2]
        assert h == pytest.approx(impulse, rel=1e-8, abs=1e-9 * I_BAR)
    assert abs(h) > 1.0


def _energy(sim):
    ke, se, pe = energies(sim.model, sim.state)
    hs = sim.state.hinges
    return ke + se + pe + drive_energy(sim.model, hs) + float(np.sum(hs.dissipated)) \
        - float(np.sum(hs.motor_work)) + float(np.sum(hs.impact_loss))


def _energy_drift(dt, damping, model='rigid', scheme='midpoint'):
    """Return the largest energy-balance error of a two-hinge spring deployment [J]."""
    k, free = 200.0, 2.0
    bars = [_bar('arm', {'type': 'spring', 'stiffness': k, 'free_angle': free,
                         'damping': damping}),
            _bar('tip', {'type': 'spring', 'stiffness': k, 'free_angle': -free,
                         'damping': damping}, parent='arm', offset=0.0)]
    sim = Simulation(_scenario(None, model=model, held=False, dt=dt, duration=20.0,
                               bars=bars, scheme=scheme))
    e0 = _energy(sim)
    assert e0 == pytest.approx(2 * 0.5 * k * free ** 2, rel=1e-12)
    worst = 0.0
    for _ in range(round(20.0 / dt)):
        sim.advance()
        worst = max(worst, abs(_energy(sim) - e0))
    return worst / e0, float(np.sum(sim.state.hinges.dissipated)) / e0


@pytest.mark.parametrize('damping', [0.0, 40.0])
def test_spring_deployment_energy_balance_is_second_order(damping):
    """Free hub, two spring hinges (and dampers), rigid bars: the energies balance.

    Kinetic energy + the springs' energy + the dampers' dissipated work (trapezoidal rule
    in the angle) stays at the springs' initial energy to O(dt^2): 4 times closer at half
    the step, and within 2e-3 of it at dt = 0.05 s (a swing takes some 8 s). With the
    dampers, the dissipated work is most of it by the end.
    """
    coarse, _ = _energy_drift(0.1, damping)
    fine, dissipated = _energy_drift(0.05, damping)
    assert fine < 2e-3
    assert coarse / fine == pytest.approx(4.0, rel=0.25)
    if damping:
        assert dissipated > 0.5


def test_latch_is_a_plastic_impact_that_keeps_the_momentum():
    """Rigid bar, free hub, spring to a latch: momentum kept, energy lost = closed form.

    The latch locks the hinge at once; with the hinge at the hub centre the impact is
    between two rotors of inertia I_hub and I_bar about one axis: the kinetic energy lost
    is ``mu w^2 / 2``, ``mu = I_hub I_bar / (I_hub + I_bar)``, w the relative rate.
    """
    k, latch = 300.0, 1.2
    sim = Simulation(_scenario({'type': 'spring', 'stiffness': k, 'free_angle': 3.0,
                                'latch': latch}, held=False, dt=0.05, duration=20.0))
    while True:
        before = sim.state
        sim.advance()
        if sim.state.hinges.latched[0]:
            break
    hs = sim.state.hinges
    ev, = hs.events
    assert ev.angle == pytest.approx(latch, abs=1e-10)
    assert before.t < ev.t <= sim.t
    mu = I_HUB * I_BAR / (I_HUB + I_BAR)
    assert ev.energy_lost == pytest.approx(0.5 * mu * ev.rate ** 2, rel=1e-9)
    # The impact alone, at the instant: momentum to round-off, the rates after.
    stepper = sim.stepper
    hit = Stepper.step(stepper, before, ev.t - before.t, sim.inputs)[0]
    h_before = momenta(sim.model, hit)[1][2]
    locked = stepper.latch_impact(hit, 0)
    assert momenta(sim.model, locked)[1][2] == pytest.approx(h_before, abs=1e-12 * I_BAR)
    assert locked.hinges.rate[0] == 0.0
    # Locked: hub and bar turn together at H / (I_hub + I_bar).
    w = locked.W[0][2]
    assert w == pytest.approx(h_before / (I_HUB + I_BAR), rel=1e-9)
    for _ in range(40):
        sim.advance()
        assert sim.state.hinges.angle[0] == ev.angle
        assert sim.state.W[0][2] == pytest.approx(w, rel=1e-9)


def _latch_time(dt, elements, model='rigid', scheme='midpoint'):
    bars = [_bar('arm', {'type': 'spring', 'stiffness': 300.0, 'free_angle': 3.0,
                         'damping': 10.0, 'latch': 1.5}, elements=elements)]
    sim = Simulation(_scenario(None, model=model, held=False, dt=dt, duration=30.0,
                               bars=bars, tol=1e-10, scheme=scheme, rho_inf=0.5))
    while not sim.state.hinges.latched[0]:
        sim.advance()
    ev = sim.state.hinges.events[0]
    return ev.t, ev.rate


def test_latch_time_and_rate_converge_in_dt():
    """Rigid bar: latch time and rate are second order in dt (ratio ~4 per halving)."""
    t1, w1 = _latch_time(0.1, 2)
    t2, w2 = _latch_time(0.05, 2)
    t3, w3 = _latch_time(0.025, 2)
    assert abs(t2 - t1) / abs(t3 - t2) == pytest.approx(4.0, rel=0.2)
    assert abs(w2 - w1) / abs(w3 - w2) == pytest.approx(4.0, rel=0.2)
    assert abs(t3 - t2) < 1e-3 * t3


def test_elastic_latch_time_and_rate_converge_in_elements_and_dt():
    """Elastic bar (generalized-alpha, rho_inf 0.5): settled in elements, second order in dt.

    Measured: 2 -> 4 -> 8 elements change the latch time by 2e-7 and 1.4e-8 s, the rate
    by 4e-5 and 4e-6 rad/s; dt 0.1 -> 0.05 -> 0.025 s change the latch time by 3.0e-3 and
    7.8e-4 s (ratio 3.8: second order), the rate by 6.5e-3 and 2e-4 rad/s.
    """
    e = [_latch_time(0.05, n, 'elastic', 'generalized_alpha') for n in (2, 4, 8)]
    (t2, w2), (t4, w4), (t8, w8) = e
    assert abs(t4 - t2) < 1e-6 and abs(t8 - t4) < 0.3 * abs(t4 - t2)
    assert abs(w4 - w2) < 1e-4 and abs(w8 - w4) < 0.3 * abs(w4 - w2)
    ta, wa = _latch_time(0.1, 2, 'elastic', 'generalized_alpha')
    tb, wb = _latch_time(0.025, 2, 'elastic', 'generalized_alpha')
    assert abs(ta - t2) / abs(t2 - tb) == pytest.approx(4.0, rel=0.25)
    assert abs(wa - w2) > 3.0 * abs(w2 - wb)
    assert abs(t2 - tb) < 1e-3 * tb


def test_drive_errors_name_the_key():
    """Bad drives are refused with the key, the value and what is valid."""
    with pytest.raises(ScenarioError, match=r'drive.stiffness must be > 0'):
        _scenario({'type': 'spring'})
    with pytest.raises(ScenarioError, match=r'drive.latch must be within the limits'):
        _scenario({'type': 'spring', 'stiffness': 1.0, 'latch': 9.0})
    with pytest.raises(ScenarioError, match=r'drive.type must be one of prescribed, spring'):
        _scenario({'type': 'rubber'})
    with pytest.raises(ScenarioError, match=r'drive.motor is given for a .spring.'):
        _scenario({'type': 'spring', 'stiffness': 1.0, 'motor': {'scale': 1.0}})
    bar = _bar('arm', {'type': 'spring', 'stiffness': 1.0})
    bar['connection']['schedule'] = {'type': 'hold', 'value': 0.0}
    with pytest.raises(ScenarioError, match=r'a driven hinge has no schedule'):
        _scenario(None, bars=[bar])


def test_prescribed_and_driven_hinges_mix_in_a_tree():
    """wings_springs with wing A on its schedule: each hinge keeps its own law.

    Wing A's hinge follows the cycloidal schedule exactly; wing B's drive torque (the spring
    and damper law at the solved angle and rate) equals the torque the structure's node
    residuals put on its axis (``observables.hinge_torques``, computed independently from
    the reactions) to the Newton tolerance.
    """
    from flex_deploy_sim.fem.observables import hinge_torques
    from flex_deploy_sim.scenario.loader import load_scenario

    data = load_scenario('wings_springs', ['solver.dt=0.5'] + [
        f'bars[{k}].elements=1' for k in range(4)]).to_dict()
    conn = data['bars'][1]['connection']
    del conn['drive']
    conn['schedule'] = {'type': 'cycloidal', 'start': 0.0, 'duration': 100.0, 'from': 0.0,
                        'to': math.pi}
    sim = Simulation(scenario_from_dict(data))
    assert sim.model.driven_hinges == (1,)
    schedule = sim.scenario.bars[1].connection.schedule
    for _ in range(40):
        sim.advance()
        hs = sim.state.hinges
        assert hs.angle[0] == schedule.evaluate(sim.t)[0]
        drive = sim.model.hinges[1].drive
        law = drive.torque(sim.t, hs.angle[1], hs.rate[1])
        assert hs.torque[1] == pytest.approx(law, rel=1e-12)
        assert hinge_torques(sim.model, sim.state)[1] == pytest.approx(law, rel=1e-6)
    assert hs.angle[1] > 0.1 and abs(sim.observe().hub_angle) > 1e-4


def test_a_speed_limited_motor_approaches_its_no_load_speed():
    """Held hub, rigid bar, motor tau on its torque-speed line: the rate's closed form.

    ``I theta_ddot = tau (1 - theta_dot / w)`` from rest: ``theta_dot = w (1 - exp(-t /
    T))``, ``T = I w / tau`` (trapezoidal rule, dt = T / 200: its error is O((dt / T)^2),
    below 1e-5 here).
    """
    tau, w = 20.0, 0.05
    T = I_BAR * w / tau
    dt = T / 200.0
    sim = Simulation(_scenario({'type': 'motor', 'motor': {'scale': tau, 'speed_limit': w}},
                               dt=dt, duration=3 * T, scheme='trapezoidal'))
    for _ in range(600):
        sim.advance()
        want = w * (1.0 - math.exp(-sim.t / T))
        assert sim.state.hinges.rate[0] == pytest.approx(want, rel=1e-5, abs=1e-9)
    assert sim.state.hinges.rate[0] < w


def test_regularised_friction_creeps_at_its_closed_form_rate():
    """A motor at half the friction torque: the hinge creeps at ``w_f artanh(1/2)``.

    The regularised Coulomb law ``-T_f tanh(theta_dot / w_f)`` balances a constant torque
    ``T_f / 2`` at that rate; the held-hub rigid bar reaches it within 1e-6 relative.
    """
    T_f, w_f = 10.0, 1e-3
    drive = {'type': 'motor', 'motor': {'scale': 0.5 * T_f},
             'friction': {'torque': T_f, 'rate': w_f}}
    sim = Simulation(_scenario(drive, dt=0.05, duration=20.0, scheme='trapezoidal'))
    for _ in range(400):
        sim.advance()
    assert sim.state.hinges.rate[0] == pytest.approx(w_f * math.atanh(0.5), rel=1e-6)


def test_a_damped_stop_holds_the_spring_at_the_static_balance():
    """A spring pushing past the upper limit: the stop holds it at the static balance.

    Spring ``-k (theta - theta_f)`` with theta_f beyond the limit, stop ``-k_s (theta -
    theta_max)``: at rest ``theta = (k theta_f + k_s theta_max) / (k + k_s)``. The contact
    never pulls: its torque is <= 0 throughout; a damper settles the bounce.
    """
    k, theta_f, high, k_s = 50.0, 2.0, 1.0, 5000.0
    drive = {'type': 'spring', 'stiffness': k, 'free_angle': theta_f, 'damping': 200.0,
             'stops': {'stiffness': k_s, 'damping': 400.0}}
    sim = Simulation(_scenario(drive, dt=0.05, duration=80.0, limits=[-1.0, high]))
    drv = sim.model.hinges[0].drive
    touched = False
    for _ in range(1600):
        sim.advance()
        hs = sim.state.hinges
        contact = drv.torque(sim.t, hs.angle[0], hs.rate[0]) \
            - (-k * (hs.angle[0] - theta_f) - 200.0 * hs.rate[0])
        assert contact <= 1e-12
        touched = touched or hs.angle[0] > high
    assert touched
    want = (k * theta_f + k_s * high) / (k + k_s)
    assert sim.state.hinges.angle[0] == pytest.approx(want, abs=1e-7)


COMPILED_CASES = [
    ('spring_latch', ['duration=70', 'solver.dt=0.2', 'bars[0].elements=2',
                      'bars[1].elements=2']),
    ('spring_latch', ['model=rigid', 'duration=80']),
    ('spring_latch', ['solver.scheme=midpoint', 'duration=20']),
    ('spring_latch', ['solver.scheme=trapezoidal', 'duration=20']),
    ('spring_stall', ['duration=30']),
    ('motor_arm', ['model=rigid', 'duration=100', 'solver.dt=0.2']),
    ('wings_springs', ['duration=70', 'solver.dt=0.5']
     + [f'bars[{k}].elements=1' for k in range(4)]),
]


@pytest.mark.skipif(step_kernels is None, reason='numba is not in use (the compiled step)')
@pytest.mark.parametrize('name,overrides', COMPILED_CASES)
def test_the_compiled_step_equals_the_python_step(name, overrides):
    """Driven hinges on both solver paths: the same states to 1e-9, iterations within 5 %.

    Elastic and rigid, all three schemes, friction and a stall, a speed-limited motor, two
    latches in a tree; the runs that reach their latches latch on both paths at the same
    instant. (The iteration counts differ where a step converges at the round-off floor on
    one path and one iteration later on the other: 1727 against 1770 over the rigid run.)
    """
    runs = []
    for compiled in (False, True):
        sim = Simulation(name, overrides)
        sim.stepper = DrivenStepper(sim.model, sim.scenario.solver, compiled=compiled)
        assert sim.stepper.compiled == compiled
        sim.reset()
        its = []
        while not sim.finished:
            sim.advance()
            its.append(sim.last_report.iterations)
        runs.append((sim.state, its))
    (a, ia), (b, ib) = runs
    assert sum(ia) == pytest.approx(sum(ib), rel=0.05)
    scale = np.abs(a.x).max()
    assert np.abs(a.x - b.x).max() <= 1e-9 * scale
    assert np.abs(a.hinges.angle - b.hinges.angle).max() <= 1e-9
    assert np.abs(a.hinges.rate - b.hinges.rate).max() <= 1e-9
    assert a.hinges.latched == b.hinges.latched
    for ea, eb in zip(a.hinges.events, b.hinges.events):
        assert ea.t == pytest.approx(eb.t, abs=1e-9)
        assert ea.rate == pytest.approx(eb.rate, abs=1e-9)
