"""The ``simulate`` batch command: CSV columns, agreement with the façade, errors."""

import csv
import os
import subprocess
import sys

import numpy as np
import pytest

from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies.batch import csv_header

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _simulate(*args):
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run([sys.executable, '-m', 'flex_deploy_sim', 'simulate', *args],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)


def test_simulate_writes_the_documented_columns_and_the_facade_values(tmp_path):
    """The CSV has the documented columns; its hub angle equals the façade's to 1e-15."""
    path = tmp_path / 'run.csv'
    res = _simulate('case1_3bar_L1_iratio5', '--set', 'model=rigid', '--set', 'duration=5',
                    '--set', 'solver.dt=0.5', '--csv', str(path))
    assert res.returncode == 0, res.stderr
    assert 'CSV written to' in res.stdout and 'final hub angle' in res.stdout
    with open(path) as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == csv_header(2)
    for col in ('t', 'hub_angle', 'hub_rate', 'hinge_1', 'hinge_2', 'tip_deflection',
                'angular_momentum', 'energy', 'newton_iterations'):
        assert col in rows[0]
    data = np.array(rows[1:], dtype=float)
    assert data.shape[0] == 11                       # t = 0, 0.5, ..., 5
    sim = Simulation('case1_3bar_L1_iratio5', ['model=rigid', 'duration=5', 'solver.dt=0.5'])
    obs = []
    sim.run(obs.append)
    psi = np.array([o.hub_angle for o in obs])
    assert np.abs(data[:, rows[0].index('hub_angle')] - psi).max() < 1e-15
    assert np.allclose(data[:, rows[0].index('t')], np.linspace(0.0, 5.0, 11))


def test_simulate_rejects_a_bad_override_with_the_key_and_value():
    """A negative step is refused with exit code 1 naming solver.dt and the value."""
    res = _simulate('case1_2bar_L1_iratio5', '--set', 'solver.dt=-1', '--quiet')
    assert res.returncode == 1
    assert 'solver.dt' in res.stderr and '-1' in res.stderr


def test_simulate_rejects_an_unknown_scenario_listing_the_bundled_ones():
    """An unknown scenario name is refused and the message lists the bundled scenarios."""
    res = _simulate('no_such_case', '--quiet')
    assert res.returncode == 1
    assert 'case1_2bar_L1_iratio5' in res.stderr


@pytest.mark.parametrize('convergence', ['increment', 'residual'])
def test_both_convergence_tests_reach_the_rigid_closed_form(convergence):
    """Check the report's increment test and the residual test against a tight solution.

    Both (Lambda = 1e-4; residual 1e-8) land within 2e-4 rad of the hub angle of the rigid
    two-bar case at t = 60 s solved to a residual of 1e-12.
    """
    ov = ['model=rigid', 'solver.scheme=trapezoidal', 'duration=60', 'solver.dt=0.2',
          f'solver.convergence={convergence}', 'solver.increment_tol=1e-4']
    ref = Simulation('case1_2bar_L1_iratio5', ov[:-2] + ['solver.residual_tol=1e-12']).run()
    obs = Simulation('case1_2bar_L1_iratio5', ov).run()
    assert abs(obs.hub_angle - ref.hub_angle) < 2e-4
