"""``study hold``: the closed loop of the attitude-hold law around the façade, and its numbers.

The rigid-bar torque is checked against the closed form of a perfectly held hub: with the hub
at rest the angular momentum about its centre is the chain's, ``H(theta, 0, theta_dot)``
(``closed_form.chain_momentum``, the same kinematics as CASES.md's dpsi/dtheta), and the hub
torque is ``dH/dt``. The PD law holds the hub only to within its error, so the held run
differs from that by the torque that moves the hub: measured 1.4 % of the peak with gains
1e7/3e7 (hub held to 0.59 mrad) and 3.5 % with the default 4e6/1e7 (1.5 mrad), so the
difference scales with the hold error. The test uses the stiffer gains and 2 %.
"""

import numpy as np
import pytest

from flex_deploy_sim.ros.attitude_hold import AttitudeHold
from flex_deploy_sim.scenario.loader import load_scenario
from flex_deploy_sim.studies import closed_form
from flex_deploy_sim.studies import hold

QUICK = ['solver.dt=0.2', 'bars.0.elements=2', 'bars.1.elements=2']


def _held_torque_closed_form(t, scenario):
    """Return the hub torque [N m] that holds the hub at rest at times ``t`` [s] (rigid)."""
    n_bars, I_hub, m, length = closed_form.case1_parameters(scenario)
    schedule = scenario.bars[1].connection.schedule
    h = 1e-4

    def momentum(s):
        th, th_d, _ = np.array([schedule.evaluate(v) for v in s]).T
        return closed_form.chain_momentum(n_bars, I_hub, m, length, th, 0.0, th_d)

    return (momentum(t + h) - momentum(t - h)) / (2 * h)


def test_a_held_rigid_deployment_needs_the_closed_form_torque():
    """Rigid bars, stiff gains: the torque is dH/dt of the held chain within 2 % of its peak."""
    scenario = load_scenario(hold.SCENARIO, QUICK + ['model=rigid'])
    series = hold.run(hold.SCENARIO, QUICK + ['model=rigid'], AttitudeHold(1.0e7, 3.0e7))
    dt = scenario.solver.dt
    t_mid = series['t'][1:] - 0.5 * dt       # the torque acts over the step ending at t
    want = _held_torque_closed_form(t_mid, scenario)
    got = series['torque_z'][1:]
    assert np.abs(want).max() == pytest.approx(6133.0, rel=1e-3)   # m l^2 scale, cycloidal
    assert np.abs(got - want).max() < 0.02 * np.abs(want).max()


def test_the_study_holds_the_hub_ten_times_better_and_writes_its_table(tmp_path):
    """--quick: held excursions at least 10x smaller than open loop; files written."""
    sums, refined = hold.study(tmp_path, quick=True)
    for model in ('elastic', 'rigid'):
        open_loop = sums[model, 'open']['peak_hub_angle']
        held = sums[model, 'held']['peak_hub_angle']
        assert open_loop > 0.3                          # CASES.md closed form: 0.34 rigid
        assert held * 10.0 < open_loop
        assert sums[model, 'open']['peak_torque'] == 0.0
    assert sums['elastic', 'held']['peak_torque'] > sums['rigid', 'held']['peak_torque']
    assert refined['peak_torque'] > 0.0
    text = (tmp_path / 'hold.md').read_text()
    assert '| elastic | held |' in text and 'Refinement' in text
    assert (tmp_path / 'hold.png').stat().st_size > 1000
    rows = (tmp_path / 'hold.csv').read_text().splitlines()
    assert len(rows) == 1 + 1001                       # 200 s at dt 0.2, and t = 0
