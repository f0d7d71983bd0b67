"""``study wings``: two wings, one late; its numbers against the rigid closed form.

- The rigid late-wing excursion of every delay equals the zero-momentum quadrature
  (``closed_form.tree_hub_angle_history``) to 1e-5 rad at the quick study's dt = 0.2 s
  (test_trees.py holds the model to 1e-6 rad at dt = 0.1 s).
- The torque that holds the hub at rest against the late wing is dH/dt of the held tree's
  angular momentum (``closed_form.tree_momentum`` with the hub still), within 4 % of its
  peak with stiff gains: the PD law holds the hub only to within its error, so the torque
  also carries what moves the hub (measured 3.1 % here; 1.4 % for the one arm of
  test_study_hold.py).
- Wings on time need no torque and do not turn the hub (round-off).
"""

import numpy as np

from flex_deploy_sim.ros.attitude_hold import AttitudeHold
from flex_deploy_sim.studies import closed_form
from flex_deploy_sim.studies import wings

QUICK = ['solver.dt=0.2'] + [f'bars[{k}].elements=2' for k in range(4)]


def test_the_held_late_wing_needs_the_closed_form_torque():
    """Rigid bars, stiff gains: hold torque = dH/dt of the held tree within 4 % of peak."""
    series = wings.run(QUICK + ['model=rigid'] + wings.delay_overrides(wings.LATE),
                       AttitudeHold(1.0e7, 3.0e7))
    sc = series['scenario']
    bars = closed_form._planar_bars(sc)
    I_hub = float(sc.hub.inertia_B[2, 2])
    t_mid = series['t'][1:] - 0.5 * sc.solver.dt
    h = 1e-4
    want = np.array([(closed_form.tree_momentum(bars, I_hub, t + h, 0.0, True)
                      - closed_form.tree_momentum(bars, I_hub, t - h, 0.0, True)) / (2 * h)
                     for t in t_mid])
    got = series['torque_z'][1:]
    assert np.abs(want).max() > 1e3
    assert np.abs(got - want).max() < 0.04 * np.abs(want).max()


def test_the_study_writes_its_table_and_agrees_with_the_closed_form(tmp_path):
    """--quick: files written; rigid = quadrature; excursion grows with the delay."""
    result = wings.study(tmp_path, quick=True)
    sweep = np.array(result['sweep'])
    assert sweep[0, 1] < 1e-10 and sweep[0, 2] < 1e-10          # on time: no turn
    assert np.all(np.abs(sweep[:, 2] - sweep[:, 3]) < 1e-5)
    assert np.all(np.diff(sweep[:, 1]) > 0) and np.all(np.diff(sweep[:, 2]) > 0)
    assert result['held']['elastic', 'symmetric']['hold_peak'] < 1e-3
    assert result['held']['elastic', 'late']['hold_peak'] > 1e3
    assert result['held']['elastic', 'late']['hub'] * 10 < result['runs'][
        'elastic', 'late']['hub']
    text = (tmp_path / 'wings.md').read_text()
    assert '| elastic | 10 s late |' in text and 'Refinement' in text
    assert (tmp_path / 'wings.png').stat().st_size > 10_000
    assert (tmp_path / 'wings.csv').read_text().startswith('t,hub_angle_elastic_symmetric')
