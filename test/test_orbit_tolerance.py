"""Rigid orbit runs at tight residual tolerances reach their end (issue 12).

The stall was round-off, not the tangent: the unknowns are known to their last bit only
(``eps |x|`` for a node at ``x``; in orbit the origin is the centre of mass, 10.8 m from the
hub of ``case2_2bar_L1_mratio02``), and through the inertia ``c_M = 2 / dt^2`` that leaves a
residual no update can remove: measured up to 1.8e-9 N, estimated by
``integrators.iterate_floor`` (8.5e-9 N at the end of the deployment). That is far above
``residual_tol`` times the force scale of a free-floating rigid model (its floor
``1e-9 M L / dt^2`` = 0.11 N: 1.1e-11 N at 1e-10), and beyond the stall rule's reach of 100
times that. Before the fix both cases below stalled near t = 94 to 96 s (the residual
constant to the bit, the update below the iterate's last bit) at 1e-10 and at 1e-12, on
both paths, in these 100 s runs. The stall rule now also reaches 100 times the iterate's
floor (``newton.Evaluation.floor``).

The tight runs must agree with the default-tolerance run (1e-8) to the accuracy their
residuals imply (``_implied``): a step that ends with a weighted residual ``r`` [N] is off by
an angular impulse of at most ``r L dt``; coherent over all ``n`` steps and acting on the
hub's inertia alone for the rest of the run, that turns the hub by at most
``sum_k r L dt (T - t_k) / I_hub``.
"""

from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest

from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.solver.compiled import step_kernels
from flex_deploy_sim.solver.integrators import iterate_floor, Stepper
from flex_deploy_sim.solver.newton import STALL_FACTOR
from flex_deploy_sim.solver.schemes import tangent_coefficients

CASES = ('case2_2bar_L1_mratio02', 'case2_3bar_L1_mratio02')
# 1000 steps of the scenarios' dt = 0.1 s: still stalled before the fix (at t = 94.5 and
# 93.9 s for 2 bars at 1e-10 and 1e-12, at 95.6 and 94.9 s for 3 bars).
SHORT = ('duration=100',)
DEFAULT_TOL = 1e-8


@lru_cache(maxsize=None)
def _run(name, model, tol):
    """Run ``name`` to its end; return ``(simulation, step reports)``."""
    sim = Simulation(name, list(SHORT) + [f'model={model}', f'solver.residual_tol={tol}'])
    reports = []
    while not sim.finished:
        sim.advance()
        reports.append(sim.last_report)
    return sim, tuple(reports)


def _final_residual(reports):
    """Return the largest last residual norm over the steps [N] (their substeps too)."""
    return max(max(h[-1] for h in rep.residual_norms) for rep in reports)


def _floor_at(stepper, x, dt):
    """Return the stepper's round-off floor [N] (strains + iterate) with nodes at ``x``."""
    newmark = stepper.newmark if stepper.end_point else None
    c_M = tangent_coefficients(newmark, dt)[1]
    return stepper.floor + iterate_floor(stepper.floor_weights, stepper.L, x, c_M)


def _implied(sim, n_steps, r_max):
    """Return the hub-angle change [rad] step residuals up to ``r_max`` [N] can explain."""
    dt = sim.dt
    i_hub = float(np.min(np.linalg.eigvalsh(sim.scenario.hub.inertia_B)))
    # sum over steps k of (T - t_k) = dt n (n + 1) / 2
    return r_max * sim.stepper.L * dt * dt * n_steps * (n_steps + 1) / 2.0 / i_hub


def _check_against_default(name, model, tol):
    sim, reports = _run(name, model, tol)
    ref, ref_reports = _run(name, model, DEFAULT_TOL)
    assert sim.state.t == pytest.approx(100.0, abs=1e-6)
    # Steps that met the tolerance only at the round-off floor say so.
    n_floor = sum(rep.at_floor for rep in reports)
    assert n_floor > 0
    # Every step ended within the stall rule's reach (STALL_FACTOR) of the floor estimate.
    r_max = max(_final_residual(reports), _final_residual(ref_reports))
    assert r_max <= STALL_FACTOR * _floor_at(sim.stepper, sim.state.x, sim.dt)
    bound = _implied(sim, len(reports), r_max)
    diff = abs(sim.state.hub_angle - ref.state.hub_angle)
    assert diff <= bound, (diff, bound)
    return diff, bound, n_floor, r_max


@pytest.mark.parametrize('tol', [1e-10, 1e-12])
@pytest.mark.parametrize('name', CASES)
def test_rigid_orbit_runs_end_at_tight_tolerance(name, tol):
    """Rigid model in orbit at 1e-10 and 1e-12: to t = 100 s, psi as at 1e-8.

    Measured: psi(100) within 1.2e-12 rad (2 bars) and 9.3e-13 rad (3 bars) of the 1e-8 run,
    against implied bounds of 7e-10 rad (residuals up to 1.9e-9 N); 998 to 1000 of the
    1000 steps report ``at_floor`` (130 to 144 at 1e-8 already).
    """
    _check_against_default(name, 'rigid', tol)


@pytest.mark.parametrize('name', CASES)
def test_elastic_orbit_runs_end_at_1e_12(name):
    """Elastic model in orbit at 1e-12: to t = 100 s, psi as at 1e-8.

    Measured: 8.7e-13 and 2.2e-12 rad against implied bounds of 6e-7 and 1.5e-6 rad
    (residuals up to 3.8e-6 N: the strains' floor, ``residual_floor``, is 2.9e-6 N there, so
    every step is at the floor at 1e-8 already).
    """
    _check_against_default(name, 'elastic', 1e-12)


@pytest.mark.parametrize('name', CASES)
def test_python_and_compiled_paths_agree_at_the_floor(name):
    """From t = 90 s to 100 s at 1e-12 (both stalled there before): both paths get through.

    No step cut on either; hub angles equal to 1e-9 relative (test_fast_step.py's bound).
    Iterations per step may differ by one: at the floor the residuals are round-off, so
    whether one falls by half (and another iteration is needed to see the stall) is
    round-off too (measured: 3 of the 100 steps, 3 bars; hub angles 3e-14 rad apart).
    """
    sim = Simulation(name, list(SHORT) + ['model=rigid'])
    sim.run(until=90.0)
    settings = replace(sim.scenario.solver, residual_tol=1e-12)
    paths = [Stepper(sim.model, settings, compiled=False)]
    if step_kernels is not None:
        paths.append(Stepper(sim.model, settings, compiled=True))
    ends = []
    for stepper in paths:
        s, reports = sim.state, []
        while s.t < 100.0 - 1e-6:
            s, rep = stepper.step(s, sim.dt, sim.inputs)
            assert s is not None, rep.reason
            reports.append(rep)
        assert all(r.step_cuts == 0 for r in reports)
        assert any(r.at_floor for r in reports)
        ends.append((s, np.array([r.iterations for r in reports])))
    for s, its in ends[1:]:
        assert np.abs(its - ends[0][1]).max() <= 1
        assert abs(s.hub_angle - ends[0][0].hub_angle) <= 1e-9 * abs(ends[0][0].hub_angle)


@pytest.mark.parametrize('name', CASES)
def test_the_stall_is_round_off_not_the_tangent(name):
    """At t = 94.4 s (rigid, in orbit) Newton contracts by 1e3 and more per iteration.

    The tangent against central differences of the residual (steps 1e-6 m and rad):
    the spectral radius of ``I - K^-1 J_fd``, Newton's contraction with this tangent, is
    below 1e-3 (measured 1.5e-5 and 2.8e-5). Plain Newton then stops where the update no longer
    changes the iterate (its last bit), at a residual no larger than the floor estimate
    ``iterate_floor`` (measured 0.15 and 0.04 of it, after two updates).
    """
    sim = Simulation(name, list(SHORT) + ['model=rigid'])
    sim.run(until=94.4)
    st = Stepper(sim.model, sim.scenario.solver, compiled=False)
    s0, dt, inputs = sim.state, sim.dt, sim.inputs
    z = st._predict(s0, dt)
    norms = []
    for _ in range(8):
        ev = st._evaluate(s0, z, dt, inputs)
        norms.append(float(np.linalg.norm(ev.r)))
        K = np.asarray(st._tangent(s0, ev, dt))
        z_new = st._apply(z, -np.linalg.solve(K, ev.r))
        if np.array_equal(z_new[0], z[0]) and np.array_equal(z_new[1], z[1]):
            break
        z = z_new
    else:
        pytest.fail(f'the iterate kept changing: residuals {norms}')
    floor = _floor_at(st, ev.data['x'], dt)
    assert min(norms) <= floor, (norms, floor)
    n = K.shape[0]
    J = np.empty_like(K)
    h = 1e-6
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        J[:, j] = (st._evaluate(s0, st._apply(z, e), dt, inputs).r
                   - st._evaluate(s0, st._apply(z, -e), dt, inputs).r) / (2.0 * h)
    rho = max(abs(np.linalg.eigvals(np.eye(n) - np.linalg.solve(K, J))))
    assert rho < 1e-3, rho
