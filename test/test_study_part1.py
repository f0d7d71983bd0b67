"""``python -m flex_deploy_sim study part1 --quick``, end to end, as a new user runs it.

The quick study (two cases of 1 s: the report's mesh at M0, and M0/10 on 4 elements) must
write every figure, every run's CSV, the table and the findings; its numbers must be those of
the runs it wrote (the table is recomputed here from the CSVs), and the bases that follow
the full model in docs/physics.md must do so here too (stated bounds, measured values in the
comments).
"""

import csv
import math

import numpy as np
import pytest

from flex_deploy_sim.studies import part1
from flex_deploy_sim.studies.cli import main


@pytest.fixture(scope='module')
def study_dir(tmp_path_factory):
    """Run the quick study once; return its output folder."""
    out = tmp_path_factory.mktemp('part1')
    assert main(['study', 'part1', '--quick', '--out', str(out)]) == 0
    return out


def _rows(study_dir):
    with open(study_dir / 'part1.csv') as f:
        return list(csv.DictReader(f))


def _history(path):
    data = np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)
    return data[:, 0], data[:, 1]


def test_every_output_is_written(study_dir):
    for name, _ in part1.FIGURES.values():
        png = (study_dir / name).read_bytes()
        assert png.startswith(b'\x89PNG') and len(png) > 10000
    assert (study_dir / part1.STRAIN_FIGURE).read_bytes().startswith(b'\x89PNG')
    cases = part1.cases(quick=True)
    expected = 0
    for case in cases:
        for key in part1.FULL_ROWS:
            assert (study_dir / 'csv' / f'{case.key}__{key}.csv').exists()
        bases = [b for b in part1.BASES if case.converged_mesh or not b.converged]
        for b in bases:
            assert (study_dir / 'csv' / f'{case.key}__{b.key}.csv').exists()
        expected += len(part1.FULL_ROWS) + len(bases)
    assert len(_rows(study_dir)) == expected
    with open(study_dir / 'strain_modes.csv') as f:
        strain = list(csv.DictReader(f))
    assert len(strain) == len(part1.STRAIN_MODES) * sum(c.converged_mesh for c in cases)
    md = (study_dir / 'part1.md').read_text()
    for case in cases:
        assert f'## {case.label}' in md
    verdicts = md.count(': holds:') + md.count(': **does not hold**:')
    assert verdicts == 5 * len(cases)


def test_table_matches_the_written_runs(study_dir):
    """Both RMS errors of every row, recomputed from the CSVs against the reference (1e-6).

    The reference's own row carries its estimated error (a third of its difference to the
    run at twice its step, not written), not checked here.
    """
    for row in _rows(study_dir):
        if row['basis'] == 'reference':
            continue
        t_f, tip_f = _history(study_dir / 'csv' / f"{row['case']}__reference.csv")
        t_r, tip_r = _history(study_dir / 'csv' / f"{row['case']}__{row['basis']}.csv")
        np.testing.assert_allclose(t_r, t_f[:len(t_r)], atol=1e-9)
        peak = np.max(np.abs(tip_f))
        n = min(len(t_r), len(t_f))
        sq = np.sum((tip_r[:n] - tip_f[:n]) ** 2) + np.sum(tip_f[n:] ** 2)
        rms = math.sqrt(sq / len(t_f)) / peak
        strict = math.sqrt(sq / len(t_f)) / math.sqrt(np.mean(tip_f ** 2))
        assert float(row['rms_error_rel_peak']) == pytest.approx(rms, rel=1e-6, abs=1e-12)
        assert float(row['rms_error_rel_rms']) == pytest.approx(strict, rel=1e-6, abs=1e-12)
        assert float(row['full_peak_m']) == pytest.approx(peak, rel=1e-9)


def test_the_converged_rows_are_converged_in_dt(study_dir):
    """The full model's converged row is within 0.1 % of the reference (RMS over RMS).

    The reference's estimated error is far below that tolerance.
    """
    for row in _rows(study_dir):
        if row['basis'] == 'full_converged':
            assert float(row['rms_error_rel_rms']) <= part1.DT_TOL
            assert float(row['dt_s']) in part1.DT_LADDER
        if row['basis'] == 'reference':
            assert float(row['rms_error_rel_rms']) < 0.05 * part1.DT_TOL


def test_bases_that_follow_the_full_model(study_dir):
    """Check two bases against the full model on M0/10, 4 elements, 1 s.

    The body-frame 9-vector basis with derivatives stays within 1 % RMS of the full model's
    peak (measured 0.019 %); the report's fixed 5-mode basis in N does not (11.9 %).
    """
    rows = {(r['case'], r['basis']): r for r in _rows(study_dir)}
    key = part1.cases(quick=True)[1].key
    assert float(rows[(key, 'deriv9_body')]['rms_error_rel_peak']) < 0.01
    assert float(rows[(key, 'modes5')]['rms_error_rel_peak']) > 0.05
