"""``study springs``: a spring-deployed, latched arm; its numbers against energy closure.

The quick study (2 elements per bar, dt = 0.2 s, two springs, one damper, elastic and
rigid) writes its table, CSV and figure, and its numbers hold what they must:

- every run latches, the stiffer spring sooner and (rigid bars) faster;
- energy: the spring's released energy equals the damper's work plus the latch's plastic
  loss plus what is left as kinetic and strain energy. Rigid bars: to 1e-4 of it (the
  scheme's O(dt^2) error; measured 2e-5 and 5e-5); elastic bars to 1 % (generalized-alpha
  takes some of the energy of the local modes; measured 0.35 %);
- rigid bars: the latch-up load is nil (the structure turns on as one body at zero
  momentum) and the hub stops (it drifts by 1.5e-5 rad: the scheme conserves the
  momentum of the rigid model's arcs to O(dt^2) only); elastic bars: the latch stops the
  root section only, so
  the latch takes almost nothing and the bars' energy rings on (hinge torque and root
  bending moment after the latch above 1 kN m, the hub swinging by more than 0.01
  rad).
"""

import csv

from flex_deploy_sim.studies import springs


def test_the_quick_study_writes_its_outputs_and_closes_the_energy(tmp_path):
    rows = springs.study(tmp_path, quick=True)
    for name in ('springs.md', 'springs.csv', 'springs.png'):
        assert (tmp_path / name).stat().st_size > 500, name
    with open(tmp_path / 'springs.csv') as f:
        table = list(csv.DictReader(f))
    assert len(table) == len(rows) == 4
    assert tuple(table[0]) == springs.COLUMNS
    by = {(r['model'], r['stiffness']): r for r in rows}
    for r in rows:
        assert r['latched']
    for model in springs.MODELS:
        assert by[model, 1000.0]['latch_time'] < by[model, 600.0]['latch_time']
    assert by['rigid', 1000.0]['latch_rate'] > by['rigid', 600.0]['latch_rate']
    for r in rows:
        limit = 1e-4 if r['model'] == 'rigid' else 1e-2
        assert abs(r['energy_closure']) < limit, r
    for k in (600.0, 1000.0):
        rigid, elastic = by['rigid', k], by['elastic', k]
        assert rigid['impact_loss'] > 1e3 and rigid['peak_latched_torque'] < 1e-3
        assert rigid['hub_swing_after_latch'] < 1e-4          # measured 1.5e-5 rad
        assert elastic['hub_swing_after_latch'] > 0.01
        assert elastic['impact_loss'] < 1e-3 * rigid['impact_loss']
        assert elastic['peak_latched_torque'] > 1e3 and elastic['peak_root_moment'] > 1e3
