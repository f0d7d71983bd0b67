"""Verification of the dynamics core: closed forms, conservation laws and convergence rates.

Each test names the quantity, its tolerance and where the reference comes from.
"""

from dataclasses import replace

import numpy as np
import pytest
import references as ref
from scipy.integrate import quad

from flex_deploy_sim.errors import ConvergenceError
from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem.model import build_model, rigid_chain, rigid_tip
from flex_deploy_sim.fem.modes import compute_modes, modal_amplitudes
from flex_deploy_sim.scenario.loader import load_scenario
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.solver.newton import Evaluation, newton_solve


def run(name, overrides, until=None):
    """Run a bundled scenario with overrides; return the simulation and its observations."""
    sim = Simulation(name, overrides)
    obs = []
    sim.run(obs.append, until=until)
    return sim, obs


# -- the generic Newton loop on a toy problem ---------------------------------------------

def test_newton_converges_quadratically_on_a_toy_problem():
    """Newton on x^3 = 8 from 3: the residual ratio r_k+1 / r_k^2 stays bounded (quadratic)."""
    def evaluate(z):
        return Evaluation(r=np.array([z[0] ** 3 - 8.0]), scale=8.0)

    res = newton_solve(evaluate, lambda z, ev: -ev.r / (3.0 * z[0] ** 2),
                       lambda z, dz: z + dz, lambda z: abs(z[0] - 3.0), np.array([3.0]),
                       residual_tol=1e-14)
    assert res.converged
    assert abs(res.z[0] - 2.0) < 1e-13
    r = np.array(res.residual_norms)
    ratios = r[2:-1] / r[1:-2] ** 2
    assert np.all(ratios < 1.0)          # quadratic: r_{k+1} <= C r_k^2 with C ~ 0.1 here
    assert res.iterations <= 6


def test_newton_reports_failure_without_returning_convergence():
    """A problem with no root (x^2 + 1 = 0) ends unconverged with its residual history."""
    res = newton_solve(lambda z: Evaluation(np.array([z[0] ** 2 + 1.0]), 1.0),
                       lambda z, ev: -ev.r / (2.0 * z[0] if z[0] else 1.0),
                       lambda z, dz: z + dz, lambda z: 1.0, np.array([0.5]),
                       max_iterations=8)
    assert not res.converged
    assert len(res.residual_norms) == 9
    assert 'no convergence' in res.reason


def test_newton_accepts_a_round_off_floor_only_when_small():
    """A residual stuck at a floor counts as converged only near round-off.

    Within 100x the tolerance, or (the iterate no longer changing) below 1e-6 of the scale;
    a floor of 1e-3 of the scale is a failure.
    """
    def make(floor):
        def evaluate(z):
            return Evaluation(r=np.array([max(abs(z[0] - 1.0), floor)]), scale=1.0)
        return evaluate

    args = (lambda z, ev: np.array([1.0 - z[0]]), lambda z, dz: z + dz, lambda z: 1.0,
            np.array([0.0]))
    near = newton_solve(make(5e-11), *args, residual_tol=1e-12)
    still = newton_solve(make(1e-9), *args, residual_tol=1e-12)
    far = newton_solve(make(1e-3), *args, residual_tol=1e-12, max_iterations=5)
    assert near.converged and 'round-off' in near.reason
    assert still.converged and 'round-off' in still.reason
    assert not far.converged


# -- rigid bars: Case 1 closed form ---------------------------------------------------------

def _case1_mass_length_inertia(sc):
    bar = sc.bars[0]
    return bar.section.rho_A * bar.length, bar.length, float(sc.hub.inertia_B[2, 2])


def test_truth_function_matches_the_cases_closed_form():
    """The first-principles chain momentum reproduces CASES.md's two-bar dpsi/dtheta (1e-14)."""
    for theta in np.linspace(0.0, np.pi, 7):
        a = ref.planar_chain_rate(2, 3.0e6, 700.0, 60.0, theta)
        b = ref.case1_two_bar_rate(theta, 3.0e6, 700.0, 60.0)
        assert abs(a - b) < 1e-14


@pytest.mark.parametrize('name', ['case1_2bar_L1_iratio1', 'case1_2bar_L1_iratio5',
                                  'case1_3bar_L1_iratio1', 'case1_3bar_L1_iratio5'])
def test_rigid_case1_hub_angle_follows_the_closed_form(name):
    """Rigid bars: hub angle at the end of deployment within 1e-4 rad of the closed form.

    Reference: CASES.md, psi(pi) = int_0^pi dpsi/dtheta dtheta with zero angular momentum
    (two bars: the printed closed form; three bars: derived the same way in
    references.planar_chain_rate). The section rotary inertia is switched off, as the closed
    form has none. The hub angle is also checked at mid-deployment (theta = pi/2, t = 50 s).
    """
    sc = load_scenario(name, ['model=rigid', 'solver.scheme=trapezoidal',
                              'solver.rotary_inertia=false', 'duration=100'])
    m, l, I_hub = _case1_mass_length_inertia(sc)
    n_bars = len(sc.bars)
    sim = Simulation(sc)
    obs = []
    sim.run(obs.append)
    by_t = {round(o.t, 6): o for o in obs}
    for t, theta in ((50.0, np.pi / 2), (100.0, np.pi)):
        expected = quad(lambda th: ref.planar_chain_rate(n_bars, I_hub, m, l, th), 0.0, theta,
                        epsabs=1e-13)[0]
        assert abs(by_t[t].hub_angle - expected) < 1e-4, (t, by_t[t].hub_angle, expected)
    assert max(o.hinge_error for o in obs) < 1e-12


def test_stiff_elastic_bars_approach_the_rigid_closed_form():
    """Bars 1e4 times stiffer: hub angle at t = 100 s within 2e-4 rad of the rigid value.

    The nominal elastic bars differ from it by more than 100 times as much (CASES.md Case 1
    reading; the elastic/rigid difference is the report's finding 2).
    """
    sc = load_scenario('case1_2bar_L1_iratio5')
    m, l, I_hub = _case1_mass_length_inertia(sc)
    rigid = quad(lambda th: ref.case1_two_bar_rate(th, I_hub, m, l), 0.0, np.pi)[0]
    E, G = sc.bars[0].section.E, sc.bars[0].section.G
    stiff = [f'bars[{k}].section.{key}={1e4 * v}' for k in range(2)
             for key, v in (('E', E), ('G', G))]
    _, obs_stiff = run('case1_2bar_L1_iratio5', stiff + ['duration=100', 'solver.dt=0.2'])
    _, obs_soft = run('case1_2bar_L1_iratio5', ['duration=100', 'solver.dt=0.2'])
    err_stiff = abs(obs_stiff[-1].hub_angle - rigid)
    err_soft = abs(obs_soft[-1].hub_angle - rigid)
    assert err_stiff < 2e-4
    assert err_soft > 100 * err_stiff


# -- hinges ---------------------------------------------------------------------------------

@pytest.mark.parametrize('scheme', ['trapezoidal', 'midpoint'])
def test_hinge_angle_error_stays_at_round_off(scheme):
    """Hinge orientation error below 1e-10 rad along a whole three-bar elastic deployment."""
    _, obs = run('case1_3bar_L1_iratio5', [f'solver.scheme={scheme}', 'duration=110',
                                           'solver.dt=0.5', 'bars[0].elements=2',
                                           'bars[1].elements=2', 'bars[2].elements=2'])
    assert max(o.hinge_error for o in obs) < 1e-10
    assert abs(obs[-1].hinge_angles - np.pi).max() < 1e-12


def test_hinge_torque_matches_the_rigid_chain_momentum_balance():
    """Rigid two-bar chain: the motor torque is the rate of the outer bar's angular momentum.

    About the hinge point (which moves), ``tau = dH_outer/dt + m_outer (v_hinge x v_cm)``:
    checked against a central difference of the first-principles momentum of the outer
    rod at t = 30 s, to 1e-3 relative (the difference quotient's error).
    """
    sc = load_scenario('case1_2bar_L1_iratio5', [
        'model=rigid', 'solver.rotary_inertia=false', 'solver.scheme=trapezoidal',
        'solver.dt=0.05', 'duration=31'])
    m, l, _ = _case1_mass_length_inertia(sc)
    sim = Simulation(sc)
    samples = []
    sim.run(samples.append)
    obs = {round(o.t, 6): o for o in samples}

    def outer_H(t):
        o = obs[round(t, 6)]
        psi, psi_dot = o.hub_angle, o.hub_rate
        th, th_dot = o.hinge_angles[0], o.hinge_rates[0]
        v_hinge = l * psi_dot * np.array([-np.sin(psi), np.cos(psi)])
        phi = psi + np.pi + th
        phi_dot = psi_dot + th_dot
        e = np.array([np.cos(phi), np.sin(phi)])
        e_perp = np.array([-np.sin(phi), np.cos(phi)])
        v_cm = v_hinge + 0.5 * l * phi_dot * e_perp
        H = m * l * l / 12.0 * phi_dot + m * np.cross(0.5 * l * e, v_cm)
        return H, m * np.cross(v_hinge, v_cm)

    h = 0.5
    dH = (outer_H(30.0 + h)[0] - outer_H(30.0 - h)[0]) / (2 * h)
    tau_ref = dH + outer_H(30.0)[1]
    tau = obs[30.0].hinge_torques[0]
    assert abs(tau - tau_ref) < 1e-3 * abs(tau_ref)


# -- conservation ---------------------------------------------------------------------------

def test_midpoint_conserves_momentum_on_the_flying_spaghetti():
    """Free flight after the load: linear and angular momentum constant to 1e-9 relative.

    Simo & Vu-Quoc (1986) flying spaghetti (CASES.md), tight Newton tolerance 1e-12.
    """
    _, obs = run('flying_spaghetti', ['duration=12', 'solver.residual_tol=1e-12'])
    free = [o for o in obs if o.t > 2.5 + 1e-9]
    P = np.array([o.linear_momentum_N for o in free])
    L = np.array([o.angular_momentum_N for o in free])
    assert np.abs(P - P[0]).max() < 1e-9 * np.linalg.norm(P[0])
    assert np.abs(L - L[0]).max() < 1e-9 * np.linalg.norm(L[0])
    # The applied impulse: P = F * 2.5 s = (20, 0, 0) N s (exact for the window load).
    assert np.allclose(P[0], [20.0, 0.0, 0.0], atol=1e-9)


def test_midpoint_energy_stays_bounded_on_the_flying_spaghetti():
    """200 s at dt = 0.1 s: energy within 2 % of its value after the load (bounded).

    The plain trapezoidal rule is known to blow up here (CASES.md; Simo & Tarnow 1992).
    """
    _, obs = run('flying_spaghetti', [])
    free = [o for o in obs if o.t > 2.5 + 1e-9]
    E = np.array([o.energy for o in free])
    assert np.all(np.isfinite(E))
    assert np.abs(E - E[0]).max() < 0.02 * E[0]


def _hub_free_case(scheme, dt, duration=40.0):
    return run('case1_2bar_L1_iratio5', [f'solver.scheme={scheme}', f'solver.dt={dt}',
                                         'hub.translation=free', f'duration={duration}',
                                         'solver.residual_tol=1e-12'])


def test_midpoint_conserves_momentum_with_the_hub_free():
    """Keep P and L zero with the hub's translation free (midpoint scheme).

    Linear momentum and angular momentum about the centre of mass stay zero to 1e-9 of the
    hub's peak spin momentum ``I_hub max|psi_dot|``.
    """
    sim, obs = _hub_free_case('midpoint', 0.2)
    scale = sim.scenario.hub.inertia_B[2, 2] * max(abs(o.hub_rate) for o in obs)
    P = np.array([o.linear_momentum_N for o in obs])
    L = np.array([o.angular_momentum_N for o in obs])
    assert np.abs(L).max() < 1e-9 * scale
    assert np.abs(P).max() < 1e-9 * scale / sim.model.L_char


@pytest.mark.parametrize('scheme', ['trapezoidal', 'generalized_alpha'])
def test_end_point_momentum_error_shrinks_as_dt_squared(scheme):
    """Hub free: max |L| over 40 s falls by 4 (3.5..4.5) per halving of dt (measured 4.00).

    The trapezoidal rule and generalized-alpha (rho_inf 0.9) conserve momentum only to
    O(dt^2).
    """
    errs = []
    for dt in (0.4, 0.2):
        _, obs = _hub_free_case(scheme, dt)
        errs.append(max(np.linalg.norm(o.angular_momentum_N) for o in obs))
    assert 3.5 < errs[0] / errs[1] < 4.5


@pytest.mark.parametrize('scheme', ['trapezoidal', 'midpoint', 'generalized_alpha'])
def test_time_step_error_is_second_order(scheme):
    """Observed order of the hub angle at t = 40 s from dt = 0.4, 0.2, 0.1 s: 2 +- 0.2."""
    psi = [_hub_free_case(scheme, dt)[1][-1].hub_angle for dt in (0.4, 0.2, 0.1)]
    order = np.log2(abs(psi[0] - psi[1]) / abs(psi[1] - psi[2]))
    assert abs(order - 2.0) < 0.2, order


# -- frame invariance -----------------------------------------------------------------------

def _rotated_case(Q):
    d = Q @ np.array([1.0, 0.0, 0.0])
    u = Q @ np.array([0.0, 0.0, 1.0])
    return [f'bars[0].connection.direction={d.tolist()}', f'bars[0].connection.up={u.tolist()}',
            'duration=30', 'solver.dt=0.5']


def test_planar_case_rotated_into_an_arbitrary_plane_gives_the_same_answer():
    """Hub angle and tip deflection equal in the x-y plane and in a rotated plane (1e-8 rel)."""
    from flex_deploy_sim.fem.rotations import exp_so3
    Q = exp_so3(np.array([0.4, -1.1, 0.7]))
    _, base = run('case1_2bar_L1_iratio5', _rotated_case(np.eye(3)))
    _, rot = run('case1_2bar_L1_iratio5', _rotated_case(Q))
    for a, b in zip(base, rot):
        assert abs(a.hub_angle - b.hub_angle) <= 1e-8 * max(abs(a.hub_angle), 1e-6)
        assert abs(a.tip_deflection - b.tip_deflection) <= 1e-8 * max(
            abs(a.tip_deflection), 1e-6)


def test_out_of_plane_hinge_deployment_conserves_angular_momentum():
    """Deploy about a hinge axis tilted out of the hub's plane (3D), conserving momentum.

    The midpoint scheme keeps the angular momentum about the fixed hub centre at zero to 1e-9
    of the hub's spin momentum.
    """
    axis = (np.array([0.0, 1.0, 1.0]) / np.sqrt(2.0)).tolist()
    sim, obs = run('case1_2bar_L1_iratio5', [f'bars[1].connection.axis={axis}',
                                             'duration=40', 'solver.dt=0.4',
                                             'solver.residual_tol=1e-12'])
    L = np.array([o.angular_momentum_N for o in obs])
    omega = max(np.linalg.norm(o.omega_BN_B) for o in obs)
    scale = sim.scenario.hub.inertia_B[2, 2] * omega
    assert omega > 1e-4                       # the hub really turns, in 3D
    assert np.abs(obs[-1].omega_BN_B[:2]).max() > 1e-6
    assert np.abs(L).max() < 1e-9 * scale
    assert max(o.hinge_error for o in obs) < 1e-10


# -- spin-up ---------------------------------------------------------------------------------

def test_kane_spin_up_stays_bounded_with_the_stable_scheme():
    """Kane, Ryan & Banerjee spin-up, 8 elements, dt = 0.01 s, 20 s (CASES.md).

    A linear model diverges here; the geometrically exact beam stays bounded: the tip lags
    (negative) during spin-up, its peak is -0.7403 m at t = 6.53 s in our converged study
    (docs: refinement in step and mesh agrees to 4e-4 m), and after the spin-up it settles to
    within 1 cm of the rigid position.
    """
    _, obs = run('spinup_kane', [])
    tip = np.array([o.tip_deflection for o in obs])
    t = np.array([o.t for o in obs])
    assert obs[-1].t == pytest.approx(20.0)
    k = int(np.argmin(tip))
    assert tip[k] == pytest.approx(-0.7403, abs=2e-3)
    assert t[k] == pytest.approx(6.53, abs=0.05)
    assert np.abs(tip[t > 18.0]).max() < 0.01
    assert tip.max() < 0.01


# -- modes ----------------------------------------------------------------------------------

def test_part1_first_bending_frequency():
    """Part I hub + beam: first bending frequency 8.77 rad/s to 0.1 %.

    The report's mesh (two 3-node elements), L = 36 m, hub translation fixed: 8.77 rad/s is
    the report's w0 (CASES.md reading); with the hub fully free L = 37.08 m gives the same.
    Rigid modes: 3 and 6.
    """
    for L, tr, n_rigid in ((36.0, 'fixed', 3), (37.08, 'free', 6)):
        sim = Simulation('part1_hub_beam', [f'bars[0].length={L}', f'hub.translation={tr}'])
        basis = compute_modes(sim.model, sim.state, sim.inputs, 4)
        assert basis.n_rigid == n_rigid
        assert basis.frequencies[0] == pytest.approx(8.77, rel=1e-3)


def test_modal_amplitudes_recover_a_mode_shape():
    """A state displaced by 0.01 of mode 1 has amplitudes (0.01, 0, ...) to 1e-6."""
    sim = Simulation('part1_hub_beam', [])
    basis = compute_modes(sim.model, sim.state, sim.inputs, 4)
    assert np.allclose(modal_amplitudes(basis, sim.model, sim.state, sim.inputs), 0.0,
                       atol=1e-12)
    from dataclasses import replace

    from flex_deploy_sim.fem.rotations import exp_so3
    model = sim.model
    full = np.zeros(model.n_nodes * 6)
    full[model.free_dofs] = 0.01 * basis.shapes[:, 0]
    full = full.reshape(-1, 6)
    x = sim.state.x + full[:, :3]
    R = exp_so3(full[:, 3:]) @ sim.state.R
    maps = dyn.slave_maps(model, sim.inputs, 0.0)
    z = np.zeros_like(x)
    x, R, *_ = dyn.physical_kinematics(model, maps, x, R, z, z, z, z)
    eta = modal_amplitudes(basis, model, replace(sim.state, x=x, R=R), sim.inputs)
    assert eta[0] == pytest.approx(0.01, rel=1e-4)
    assert np.abs(eta[1:]).max() < 1e-6


# -- orbit ----------------------------------------------------------------------------------

def test_gravity_gradient_torque_on_a_rigid_structure():
    """Check the distributed tidal loads against the rigid-body gravity-gradient torque.

    On the rigid two-bar structure (hinge at 1 rad) they have zero resultant (1e-9 relative)
    and the moment 3 n^2 e_R x (I e_R) about the centre of mass (Basilisk's truth function),
    to 1e-9 relative.
    """
    sc = load_scenario('case2_2bar_L1_mratio02', ['model=rigid',
                                                  'bars[1].connection.initial_angle=1.0',
                                                  'bars[1].connection.schedule='
                                                  '{type: hold, value: 1.0}'])
    model = build_model(sc)
    x = model.x0 - (model.mass_nodes @ model.x0).sum(0) / model.total_mass
    R = model.R0
    t = 123.0
    f, m = dyn.external_loads(model, t, x, R)
    e = dyn.radial_direction(sc.orbit, t)
    n = sc.orbit.mean_motion
    Mx = model.mass_nodes @ x
    second = x.T @ Mx                                       # sum m x x^T (consistent mass)
    J_N = np.einsum('pij,pjk,plk->il', R, model.J_nodes, R)
    I_N = np.trace(second) * np.eye(3) - second + J_N
    expected = ref.gravity_gradient_torque(n, e, I_N)
    total = np.cross(x, f).sum(0) + m.sum(0)
    assert np.linalg.norm(f.sum(0)) < 1e-9 * np.abs(f).sum()
    assert np.allclose(total, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


# -- failure handling -----------------------------------------------------------------------

def test_failed_step_raises_with_its_report_and_keeps_the_state():
    """Raise ConvergenceError with the report when a step cannot converge; keep the state.

    The state and time are unchanged (no state from an unconverged step is ever kept).
    """
    sim = Simulation('flying_spaghetti', ['solver.dt=2.0', 'solver.max_iterations=1',
                                          'solver.max_step_cuts=1',
                                          'solver.residual_tol=1e-14'])
    before = sim.state
    with pytest.raises(ConvergenceError) as info:
        sim.step()
    assert sim.state is before
    report = info.value.report
    assert not report.converged and report.step_cuts == 1
    assert report.residual_norms
    assert 'did not converge' in str(info.value)


def test_step_cuts_rescue_a_hard_step():
    """With too few iterations for a full step, halving lets the step through (cuts > 0)."""
    sim = Simulation('flying_spaghetti', ['solver.dt=0.4', 'solver.max_iterations=3',
                                          'solver.max_step_cuts=4'])
    cuts = 0
    for _ in range(10):
        sim.step()
        cuts += sim.last_report.step_cuts
    assert cuts > 0
    assert sim.t == pytest.approx(4.0)


def test_gravity_gradient_pitch_libration_period():
    """Check the gravity-gradient pitch libration period of a rigid deployed structure.

    Near the radial direction it librates at ``omega^2 = 3 n^2 (I_yy - I_xx) / I_zz`` (body x
    along the bars), to 1 %: Case 2 geometry held straight, hub free, released 0.05 rad from
    radial at the LVLH rate (classical gravity-gradient libration, e.g. Hughes, Spacecraft
    Attitude Dynamics, section 9.3). Half a period later it is 2 x 0.05 rad away.
    """
    eps = 0.05
    sc = load_scenario('case2_2bar_L1_mratio02', [
        'model=rigid', f'bars[1].connection.initial_angle={np.pi}',
        f'bars[1].connection.schedule={{type: hold, value: {np.pi}}}',
        f'orbit.initial_direction={np.pi / 2 + eps}', 'solver.dt=5.0', 'duration=4000'])
    sim = Simulation(sc)
    model = sim.model
    x = sim.state.x - (model.mass_nodes @ sim.state.x).sum(0) / model.total_mass
    E = x.T @ (model.mass_nodes @ x)
    J_N = np.einsum('pij,pjk,plk->il', sim.state.R, model.J_nodes, sim.state.R)
    I_N = np.trace(E) * np.eye(3) - E + J_N
    R_B = sim.state.R[0]
    I_B = R_B.T @ I_N @ R_B
    n = sc.orbit.mean_motion
    omega = n * np.sqrt(3.0 * (I_B[1, 1] - I_B[0, 0]) / I_B[2, 2])
    obs = []
    sim.run(obs.append)
    t = np.array([o.t for o in obs])
    psi = np.array([o.hub_angle for o in obs])
    k = int(np.argmax(np.abs(psi)))            # the far turning point, half a period in
    assert 0 < k < len(psi) - 1
    # Parabola through the three samples around the minimum: half a period.
    a, b, _ = np.polyfit(t[k - 1:k + 2], psi[k - 1:k + 2], 2)
    t_half = -b / (2.0 * a)
    assert t_half == pytest.approx(np.pi / omega, rel=1e-2)
    assert abs(psi[k]) == pytest.approx(2.0 * eps, rel=2e-2)


def test_tangent_reuse_gives_the_same_answer_with_fewer_factorisations():
    """Check modified Newton (solver.tangent_reuse = 3) against full Newton.

    It lands on the full-Newton hub angle and tip deflection to 1e-7 relative after 30 s of
    Case 1, with at most half the factorisations.
    """
    results = {}
    for reuse in (0, 3):
        sim = Simulation('case1_2bar_L1_iratio5', [f'solver.tangent_reuse={reuse}',
                                                   'duration=30'])
        obs = sim.run()
        results[reuse] = (obs.hub_angle, obs.tip_deflection, sim.stepper.n_factorisations)
    (psi0, tip0, n0), (psi3, tip3, n3) = results[0], results[3]
    assert abs(psi3 - psi0) <= 1e-7 * abs(psi0)
    assert abs(tip3 - tip0) <= 1e-7 * abs(tip0)
    assert n3 <= 0.5 * n0


def test_rigid_tip_is_the_rigid_chain_tip():
    """``model.rigid_tip`` (the tip deflection's reference) equals ``rigid_chain``'s tip row.

    Three bars, random hinge angles: offset and rotation to 1e-14.
    """
    model = build_model(load_scenario('case1_3bar_L1_iratio5'))
    rng = np.random.default_rng(11)
    for _ in range(5):
        angles = rng.uniform(-3.0, 3.0, len(model.hinges))
        zeros = np.zeros_like(angles)
        d, _, _, Q, _, _ = rigid_chain(model, angles, zeros, zeros)
        d_tip, Q_tip = rigid_tip(model, angles)
        assert np.abs(d_tip - d[model.tip_node]).max() <= 1e-14 * max(1.0, np.abs(d).max())
        assert np.abs(Q_tip - Q[model.tip_node]).max() <= 1e-14


# -- generalized-alpha ----------------------------------------------------------------------

def test_generalized_alpha_parameters_and_its_trapezoidal_limit():
    """Chung & Hulbert (1993) parameters; rho_inf = 1 is the trapezoidal rule.

    alpha_m = (2 rho - 1)/(rho + 1), alpha_f = rho/(rho + 1), gamma = 1/2 + alpha_f -
    alpha_m, beta = (gamma + 1/2)^2/4 (exact); with rho = 1 (alpha_m = alpha_f = 1/2,
    gamma = 1/2, beta = 1/4) the pseudo-accelerations equal the true ones and the Case 1
    hub angle equals the trapezoidal rule's over 200 s to 1e-10 rad (measured 1.1e-12).
    """
    from flex_deploy_sim.solver.integrators import newmark_parameters
    solver = load_scenario('case1_2bar_L1_iratio5').solver
    for rho, want in ((1.0, (0.25, 0.5, 0.5, 0.5)), (0.0, (1.0, 1.5, -1.0, 0.0)),
                      (0.9, ((0.5 + 0.9 / 1.9 - 0.8 / 1.9 + 0.5) ** 2 / 4.0,
                             0.5 + 0.9 / 1.9 - 0.8 / 1.9, 0.8 / 1.9, 0.9 / 1.9))):
        got = newmark_parameters(replace(solver, scheme='generalized_alpha', rho_inf=rho))
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=1e-15)
    assert newmark_parameters(replace(solver, scheme='trapezoidal')) == (0.25, 0.5, 0.0, 0.0)
    _, trap = run('case1_2bar_L1_iratio5', ['solver.scheme=trapezoidal'])
    _, ga = run('case1_2bar_L1_iratio5', ['solver.scheme=generalized_alpha',
                                          'solver.rho_inf=1.0'])
    assert max(abs(a.hub_angle - b.hub_angle) for a, b in zip(trap, ga)) < 1e-10


def test_generalized_alpha_dissipates_more_as_rho_inf_falls():
    """Flying spaghetti, 200 s at dt = 0.1 s after the load: energy lost by the end.

    Measured: 0.4 % (trapezoidal), 2.5 % (rho_inf 0.9), 38 % (rho_inf 0.5); required:
    ordered so, above 20 % at 0.5, and never above the value after the load (+1 %).
    """
    loss = []
    for over in (['solver.scheme=trapezoidal'],
                 ['solver.scheme=generalized_alpha', 'solver.rho_inf=0.9'],
                 ['solver.scheme=generalized_alpha', 'solver.rho_inf=0.5']):
        _, obs = run('flying_spaghetti', over)
        E = np.array([o.energy for o in obs if o.t > 2.5 + 1e-9])
        assert np.all(np.isfinite(E)) and E.max() <= 1.01 * E[0]
        loss.append(1.0 - E[-1] / E[0])
    assert loss[0] < loss[1] < loss[2]
    assert loss[2] > 0.2
