"""The observables an ``Observation`` computes when first read (``fem/observables.py``).

The hinge error, the tip deflection, the momenta and the energies are computed from the
state the observation was made of, when first read. The reference is the same observables
read at once (the eager computation, ``observe`` followed by every read): read ten steps
later, after the simulation moved on, they must be the same bits. That holds because a
``State`` is replaced, never mutated, and the observation keeps a copy of its hinge angles.
"""

import numpy as np
import pytest

from flex_deploy_sim.fem import observables
from flex_deploy_sim.simulation import Simulation

CASES = [('case1_2bar_L1_iratio5', None), ('case2_2bar_L1_mratio02', None),
         ('case1_3bar_L1_iratio1', ['model=rigid']), ('flying_spaghetti', None)]


def _derived(obs):
    return (obs.hinge_error, obs.tip_deflection, obs.linear_momentum_N.copy(),
            obs.angular_momentum_N.copy(), obs.kinetic_energy, obs.strain_energy,
            obs.potential_energy)


@pytest.mark.parametrize('name, overrides', CASES)
def test_derived_observables_read_late_equal_those_read_at_once(name, overrides):
    sim = Simulation(name, overrides)
    late, at_once = [], []
    for _ in range(12):
        late.append(sim.step())
        at_once.append(_derived(sim.observe()))
    for obs, ref in zip(late, at_once):
        got = _derived(obs)
        for a, b in zip(got, ref):
            np.testing.assert_array_equal(a, b)
    # And they are the functions of the module, applied to the state.
    obs, state = sim.observe(), sim.state
    p, L = observables.momenta(sim.model, state)
    np.testing.assert_array_equal(obs.angular_momentum_N, L)
    assert obs.energy == sum(observables.energies(sim.model, state))
    assert obs.hinge_error == observables.hinge_error(sim.model, state, obs.hinge_angles)
