"""The commanded hub wrench (``Inputs.hub_wrench``) in the physics: the momentum balance.

A torque ``T`` on the hub changes the angular momentum about the fixed hub centre by exactly
``T t`` (Euler's second law; the schemes conserve momentum to the Newton tolerance without
loads, so the balance holds to about that tolerance times the momentum scale). A torque about
the hinge axis z in the hub frame B keeps its direction (the structure turns about z only),
so B and N give the same run. Checked on the compiled step and the Python path, elastic
bars, hinges moving (the default deployment), so that the bars ring while the hub is pushed.
"""

import dataclasses

import numpy as np
import pytest

from flex_deploy_sim.fem.dynamics import HubWrench
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.solver.integrators import Stepper

CASE = 'case1_2bar_L1_iratio5'
FAST = ['solver.dt=0.5', 'bars.0.elements=2', 'bars.1.elements=2']
TORQUE_Z = 2.0e4   # N m: of the order of the deployment's own hub torque


def _run(frame, compiled=None, steps=20, force=(0.0, 0.0, 0.0)):
    """Run ``steps`` solver steps under a held wrench; return the times, H_z and the sim."""
    sim = Simulation(CASE, FAST)
    if compiled is not None:
        sim.stepper = Stepper(sim.model, sim.scenario.solver, compiled=compiled)
        sim.reset()
    sim.set_inputs(dataclasses.replace(
        sim.inputs, hub_wrench=HubWrench(frame, force, (0.0, 0.0, TORQUE_Z))))
    t, h = [sim.t], [sim.observe().angular_momentum_N[2]]
    for _ in range(steps):
        obs = sim.step()
        t.append(obs.t)
        h.append(obs.angular_momentum_N[2])
    return np.array(t), np.array(h), sim


@pytest.mark.parametrize('frame', ['N', 'B'])
def test_a_held_hub_torque_adds_exactly_its_impulse_to_the_angular_momentum(frame):
    """H_z(t) - H_z(0) = T t to 1e-9 of T t (Newton tolerance; the balance is exact)."""
    t, h, _ = _run(frame)
    np.testing.assert_allclose(h - h[0], TORQUE_Z * (t - t[0]), rtol=1e-9, atol=1e-6)


def test_the_python_path_applies_the_same_wrench():
    """The Python path gives the same momenta as the compiled one (to Newton tolerance)."""
    _, h, sim = _run('B', compiled=True)
    assert sim.stepper.compiled
    _, h_py, sim = _run('B', compiled=False)
    assert not sim.stepper.compiled
    np.testing.assert_allclose(h_py, h, rtol=1e-9, atol=1e-6)


def test_a_hub_force_is_applied_at_the_hub_centre():
    """A force on a free hub moves the centre of mass at F / M_total (Newton's second law)."""
    force = (300.0, -200.0, 0.0)
    sim = Simulation(CASE, FAST + ['hub.translation=free'])
    p0 = sim.observe().linear_momentum_N
    sim.set_inputs(dataclasses.replace(
        sim.inputs, hub_wrench=HubWrench('N', force, (0.0, 0.0, 0.0))))
    for _ in range(10):
        obs = sim.step()
    np.testing.assert_allclose(obs.linear_momentum_N - p0, np.array(force) * obs.t,
                               rtol=1e-9, atol=1e-6)


def test_the_floating_frame_model_applies_the_held_torque():
    """Part I's floating-frame model: H_z(t) - H_z(0) = T t.

    The model balances its own momentum to 1e-13; the observation rebuilds the nodes from its
    cubic manifold, whose H_z differs by 7.6e-9 of T t here (measured): tolerance 1e-7.
    """
    sim = Simulation('part1_hub_beam', ['loads=[]', 'reduced.method=floating',
                                        'duration=0.5'])
    sim.set_inputs(dataclasses.replace(
        sim.inputs, hub_wrench=HubWrench('B', (0.0, 0.0, 0.0), (0.0, 0.0, 1.0e5))))
    h0 = sim.observe().angular_momentum_N[2]
    for _ in range(20):
        obs = sim.step()
    assert obs.t == pytest.approx(0.2)
    np.testing.assert_allclose(obs.angular_momentum_N[2] - h0, 1.0e5 * obs.t, rtol=1e-7)
