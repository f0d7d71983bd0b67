"""``python -m flex_deploy_sim study part2 --quick``: the report's Part II studies, checked.

The quick study (2 elements per bar, dt = 0.2 s; the full one: 4 elements, dt = 0.1 s) runs
once for the module. Checked here:

- every figure (Figs. 3 to 9, PNG under 150 kB), every run's CSV (the batch columns) and
  ``reproduction.md`` are written, and the command is registered;
- the rigid Case 1 curves equal the CASES.md closed form at every sample to 1e-4 rad (the
  issue's criterion) under the CASES.md schedule; under the printed schedule, up to its
  rate jump at t = 100 s, after which the offset is the one step of error the jump costs a
  trapezoidal-type rule, ``|dpsi/dtheta(pi)| dt pi / (2 Td)`` in magnitude (to 5 %; its
  sign depends on which side of the rounded step time t = 100 s falls);
- each of the report's findings: the quick study gives the outcome (holds, tie, fails) of
  the full study for every check, and moves each check's margin (its relative distance to
  the nearest boundary between outcomes) by less than the margin itself;
- the quick key numbers are within the refinement margin of the full ones: 1e-3 rad under
  the CASES.md readings (largest measured change 6.4e-4 rad, ``range_e_after`` of
  case1_2bar_L2_iratio1), 4e-3 rad under the printed schedule (largest 3.0e-3, ``d_200`` of
  case1_3bar_L2_iratio5, where the rate jump's first-order error doubles with dt).

``FULL_KEYS`` and ``FULL_VERDICTS`` were recorded from the full study,
``time .venv/bin/python -m flex_deploy_sim study part2 --out /tmp/part2`` (119 to 142 s wall on the
project's 2-core machine): key numbers per case and reading (``psi_e_100 psi_r_100
range_e_after d_100 d_200 E_0_200`` [rad]) and every check's outcome and margin. The largest
change of a margin by the quick study is 55 % of it (C1.4, 2 bars, L2, flexibility effect,
printed schedule: margin 0.0050 against 0.0078).
"""

import csv

import numpy as np
import pytest

from flex_deploy_sim.scenario.loader import load_scenario
from flex_deploy_sim.studies import closed_form, part2
from flex_deploy_sim.studies.batch import csv_header
from flex_deploy_sim.studies.cli import build_parser

FULL_KEYS = """
case1_2bar_L1_iratio1 cycloidal -0.21383 -0.20479 +0.11980 -0.00904 -0.06446 +0.08163
case1_2bar_L1_iratio1 printed -0.23052 -0.20479 +0.41281 -0.02573 -0.21635 +0.23572
case1_2bar_L1_iratio5 cycloidal -0.38347 -0.34169 +0.07844 -0.04178 -0.04376 +0.05938
case1_2bar_L1_iratio5 printed -0.46550 -0.34169 +0.23355 -0.12381 -0.12468 +0.15575
case1_2bar_L2_iratio1 cycloidal -0.44640 -0.20479 +0.41655 -0.24161 -0.21272 +0.24862
case1_2bar_L2_iratio1 printed -0.61972 -0.20479 +0.76572 -0.41493 -0.37472 +0.42981
case1_2bar_L2_iratio5 cycloidal -0.24950 -0.34169 +0.30695 +0.09218 -0.09961 +0.22992
case1_2bar_L2_iratio5 printed -0.27041 -0.34169 +0.81383 +0.07128 -0.43516 +0.45005
case1_3bar_L1_iratio1 cycloidal -0.25881 -0.24389 +0.12607 -0.01493 -0.07376 +0.09264
case1_3bar_L1_iratio1 printed -0.28107 -0.24389 +0.42203 -0.03718 -0.23581 +0.26016
case1_3bar_L1_iratio5 cycloidal -0.42332 -0.39013 +0.06002 -0.03320 -0.03687 +0.05297
case1_3bar_L1_iratio5 printed -0.52848 -0.39013 +0.28791 -0.13835 -0.15925 +0.17916
case1_3bar_L2_iratio1 cycloidal -0.52271 -0.24389 +0.45645 -0.27882 -0.25444 +0.28112
case1_3bar_L2_iratio1 printed -0.74768 -0.24389 +0.86377 -0.50379 -0.44970 +0.50598
case1_3bar_L2_iratio5 cycloidal -0.32893 -0.39012 +0.32565 +0.06120 -0.14285 +0.24133
case1_3bar_L2_iratio5 printed -0.42548 -0.39012 +0.93149 -0.03535 -0.51517 +0.52887
case2_2bar_L1_mratio02 lvlh -0.44748 -0.41243 +0.13831 -0.03505 -0.03745 +0.05259
case2_2bar_L1_mratio02 inertial -0.40781 -0.37287 +0.07958 -0.03495 -0.03734 +0.05259
case2_2bar_L1_mratio02 lvlh_no_gg -0.44581 -0.41073 +0.12710 -0.03508 -0.03739 +0.05263
case2_2bar_L1_mratio02 inertial_no_gg -0.40592 -0.37093 +0.06716 -0.03499 -0.03731 +0.05264
case2_2bar_L1_mratio05 lvlh -0.47448 -0.44589 +0.12493 -0.02859 -0.03004 +0.04606
case2_2bar_L1_mratio05 inertial -0.43618 -0.40770 +0.06797 -0.02847 -0.02992 +0.04604
case2_2bar_L1_mratio05 lvlh_no_gg -0.47278 -0.44416 +0.11356 -0.02862 -0.03000 +0.04611
case2_2bar_L1_mratio05 inertial_no_gg -0.43428 -0.40577 +0.05573 -0.02851 -0.02989 +0.04609
case2_3bar_L1_mratio02 lvlh -0.49003 -0.46140 +0.13267 -0.02863 -0.03136 +0.04660
case2_3bar_L1_mratio02 inertial -0.44088 -0.41247 +0.06205 -0.02840 -0.03108 +0.04643
case2_3bar_L1_mratio02 lvlh_no_gg -0.48807 -0.45943 +0.12041 -0.02864 -0.03121 +0.04663
case2_3bar_L1_mratio02 inertial_no_gg -0.43877 -0.41034 +0.04909 -0.02843 -0.03097 +0.04646
case2_3bar_L1_mratio05 lvlh -0.50638 -0.48177 +0.12044 -0.02460 -0.02615 +0.04096
case2_3bar_L1_mratio05 inertial -0.45907 -0.43471 +0.05170 -0.02436 -0.02586 +0.04078
case2_3bar_L1_mratio05 lvlh_no_gg -0.50444 -0.47982 +0.10817 -0.02462 -0.02603 +0.04099
case2_3bar_L1_mratio05 inertial_no_gg -0.45700 -0.43262 +0.03899 -0.02439 -0.02579 +0.04081
"""
FULL_VERDICTS = """
C1.1 | 2 bars, L1, IRATIO 1 | cycloidal | holds | 0.3703
C1.1 | 2 bars, L1, IRATIO 5 | cycloidal | fails | 0.2093
C1.1 | 2 bars, L2, IRATIO 1 | cycloidal | holds | 0.2465
C1.1 | 2 bars, L2, IRATIO 5 | cycloidal | holds | 0.0567
C1.1 | 3 bars, L1, IRATIO 1 | cycloidal | holds | 0.3494
C1.1 | 3 bars, L1, IRATIO 5 | cycloidal | fails | 0.1651
C1.1 | 3 bars, L2, IRATIO 1 | cycloidal | holds | 0.4033
C1.1 | 3 bars, L2, IRATIO 5 | cycloidal | holds | 0.0961
C1.1 | 2 bars, L1, IRATIO 1 | printed | holds | 0.5384
C1.1 | 2 bars, L1, IRATIO 5 | printed | fails | 0.1600
C1.1 | 2 bars, L2, IRATIO 1 | printed | holds | 0.6593
C1.1 | 2 bars, L2, IRATIO 5 | printed | holds | 0.1823
C1.1 | 3 bars, L1, IRATIO 1 | printed | holds | 0.4016
C1.1 | 3 bars, L1, IRATIO 5 | printed | fails | 0.0992
C1.1 | 3 bars, L2, IRATIO 1 | printed | holds | 0.9531
C1.1 | 3 bars, L2, IRATIO 5 | printed | holds | 0.3089
C1.2 | 2 bars, L1, IRATIO 1 | cycloidal | holds | 2.4975
C1.2 | 2 bars, L1, IRATIO 5 | cycloidal | holds | 0.3012
C1.2 | 2 bars, L2, IRATIO 1 | cycloidal | holds | 11.1403
C1.2 | 2 bars, L2, IRATIO 5 | cycloidal | holds | 4.2282
C1.2 | 3 bars, L1, IRATIO 1 | cycloidal | holds | 2.3326
C1.2 | 3 bars, L1, IRATIO 5 | cycloidal | holds | 0.0631
C1.2 | 3 bars, L2, IRATIO 1 | cycloidal | holds | 10.5268
C1.2 | 3 bars, L2, IRATIO 5 | cycloidal | holds | 4.1826
C1.2 | 2 bars, L1, IRATIO 1 | printed | holds | 10.5105
C1.2 | 2 bars, L1, IRATIO 5 | printed | holds | 2.8476
C1.2 | 2 bars, L2, IRATIO 1 | printed | holds | 19.9879
C1.2 | 2 bars, L2, IRATIO 5 | printed | holds | 12.1713
C1.2 | 3 bars, L1, IRATIO 1 | printed | holds | 9.6671
C1.2 | 3 bars, L1, IRATIO 5 | printed | holds | 3.5924
C1.2 | 3 bars, L2, IRATIO 1 | printed | holds | 19.7466
C1.2 | 3 bars, L2, IRATIO 5 | printed | holds | 12.5566
C1.3 | 2 bars, IRATIO 1 | cycloidal | holds | 0.3377
C1.3 | 2 bars, IRATIO 5 | cycloidal | holds | 0.2230
C1.3 | 3 bars, IRATIO 1 | cycloidal | holds | 0.3128
C1.3 | 3 bars, IRATIO 5 | cycloidal | holds | 0.1955
C1.3 | 2 bars, IRATIO 1 | printed | holds | 0.2809
C1.3 | 2 bars, IRATIO 5 | printed | holds | 0.3498
C1.3 | 3 bars, IRATIO 1 | printed | holds | 0.2672
C1.3 | 3 bars, IRATIO 5 | printed | holds | 0.3400
C1.4 | 2 bars, L1: hub turn | cycloidal | holds | 0.2916
C1.4 | 2 bars, L1: flexibility effect | cycloidal | fails | 0.2226
C1.4 | 2 bars, L2: hub turn | cycloidal | fails | 0.1682
C1.4 | 2 bars, L2: flexibility effect | cycloidal | fails | 0.0252
C1.4 | 3 bars, L1: hub turn | cycloidal | holds | 0.3024
C1.4 | 3 bars, L1: flexibility effect | cycloidal | fails | 0.3783
C1.4 | 3 bars, L2: hub turn | cycloidal | fails | 0.1832
C1.4 | 3 bars, L2: flexibility effect | cycloidal | fails | 0.0916
C1.4 | 2 bars, L1: hub turn | printed | holds | 0.0824
C1.4 | 2 bars, L1: flexibility effect | printed | fails | 0.2893
C1.4 | 2 bars, L2: hub turn | printed | fails | 0.1718
C1.4 | 2 bars, L2: flexibility effect | printed | tie | 0.0050
C1.4 | 3 bars, L1: hub turn | printed | holds | 0.1510
C1.4 | 3 bars, L1: flexibility effect | printed | fails | 0.2613
C1.4 | 3 bars, L2: hub turn | printed | fails | 0.2363
C1.4 | 3 bars, L2: flexibility effect | printed | tie | 0.0067
C1.5 | L1, IRATIO 1 | cycloidal | fails | 0.0689
C1.5 | L1, IRATIO 5 | cycloidal | holds | 0.0579
C1.5 | L2, IRATIO 1 | cycloidal | fails | 0.0656
C1.5 | L2, IRATIO 5 | cycloidal | tie | 0.0028
C1.5 | L1, IRATIO 1 | printed | fails | 0.0439
C1.5 | L1, IRATIO 5 | printed | fails | 0.0807
C1.5 | L2, IRATIO 1 | printed | fails | 0.1005
C1.5 | L2, IRATIO 5 | printed | fails | 0.0888
C2.1 | 2 bars, MRATIO 0.2 | lvlh | holds | 0.1019
C2.1 | 2 bars, MRATIO 0.5 | lvlh | holds | 0.0999
C2.1 | 2 bars, MRATIO 0.2 | inertial | holds | 0.1098
C2.1 | 2 bars, MRATIO 0.5 | inertial | holds | 0.1066
C2.2 | 2 bars, MRATIO 0.2: against Case 1 | lvlh | fails | 0.0931
C2.2 | 2 bars, MRATIO 0.2: against no gravity gradient | lvlh | tie | 0.0459
C2.2 | 2 bars, MRATIO 0.5: against Case 1 | lvlh | fails | 0.1418
C2.2 | 2 bars, MRATIO 0.5: against no gravity gradient | lvlh | tie | 0.0461
C2.2 | 2 bars, MRATIO 0.2: against Case 1 | inertial | fails | 0.0097
C2.2 | 2 bars, MRATIO 0.2: against no gravity gradient | inertial | tie | 0.0448
C2.2 | 2 bars, MRATIO 0.5: against Case 1 | inertial | fails | 0.0708
C2.2 | 2 bars, MRATIO 0.5: against no gravity gradient | inertial | tie | 0.0453
C2.3 | 2 bars: against Case 1 | lvlh | holds | 0.1209
C2.3 | 2 bars: against no gravity gradient | lvlh | tie | 0.0289
C2.3 | 2 bars: against Case 1 | inertial | holds | 0.3872
C2.3 | 2 bars: against no gravity gradient | inertial | tie | 0.0433
C2.4 | three bars | lvlh | holds | 0.0323
C2.4 | three bars | inertial | holds | 0.0042
"""

KEY_COLUMNS = ('psi_e_100', 'psi_r_100', 'range_e_after', 'd_100', 'd_200', 'E_0_200')
REFINEMENT = {'cycloidal': 1e-3, 'printed': 4e-3, 'lvlh': 1e-3, 'inertial': 1e-3,
              'lvlh_no_gg': 1e-3, 'inertial_no_gg': 1e-3}
"""Largest allowed |quick - full| of a key number per reading [rad] (see the docstring)."""


def _full_keys():
    out = {}
    for line in FULL_KEYS.strip().splitlines():
        case, reading, *values = line.split()
        out[(case, reading)] = dict(zip(KEY_COLUMNS, map(float, values)))
    return out


def _full_verdicts():
    out = []
    for line in FULL_VERDICTS.strip().splitlines():
        fid, what, reading, outcome, margin = (x.strip() for x in line.split('|'))
        out.append((fid, what, reading, outcome, float(margin)))
    return out


@pytest.fixture(scope='module')
def quick(tmp_path_factory):
    """Run the quick study once; return ``(out_dir, keys, findings, runs)``."""
    out = tmp_path_factory.mktemp('part2')
    keys, findings, runs = part2.study(out, quick=True, progress=lambda text: None)
    return out, keys, findings, runs


def test_the_command_is_registered():
    args = build_parser().parse_args(['study', 'part2', '--quick', '--out', 'x'])
    assert callable(args.func) and args.quick and args.out == 'x'


def test_every_output_is_written(quick):
    out, keys, findings, runs = quick
    for key in part2.FIGURES:
        png = (out / f'{key}.png').read_bytes()
        assert png.startswith(b'\x89PNG') and 5000 < len(png) < 150_000, key
    assert len(runs) == 64
    for case, reading, model in part2.plan():
        path = out / 'csv' / f'{case}__{reading}__{model}.csv'
        with open(path) as f:
            rows = list(csv.reader(f))
        n_hinges = len(load_scenario(case).bars) - 1
        assert rows[0] == csv_header(n_hinges)
        assert float(rows[-1][0]) == pytest.approx(200.0) and len(rows) == 1002
    with open(out / 'key_numbers.csv') as f:
        assert len(list(csv.DictReader(f))) == 32
    md = (out / 'reproduction.md').read_text()
    for fid in ('C1.1', 'C1.2', 'C1.3', 'C1.4', 'C1.5', 'C2.1', 'C2.2', 'C2.3', 'C2.4'):
        assert f'### {fid}.' in md and f'**{fid} holds in' in md
    for case, reading in keys:
        assert f'| {case} | {reading} |' in md


def test_closed_form_is_the_cases_two_bar_form():
    """The chain's momentum balance gives CASES.md's printed two-bar dpsi/dtheta (1e-14)."""
    theta = np.linspace(-0.5, np.pi, 13)
    a = closed_form.chain_rate(2, 3.0e6, 700.0, 60.0, theta)
    b = closed_form.two_bar_rate(theta, 3.0e6, 700.0, 60.0)
    assert np.max(np.abs(a - b)) < 1e-14


def test_rigid_case1_follows_the_closed_form(quick):
    """Rigid Case 1, every sample: 1e-4 rad (cycloidal); printed: the rate jump's one step."""
    _, keys, _, runs = quick
    for case in part2.case_names():
        if part2.family(case) != 'case1':
            continue
        r = runs[(case, 'cycloidal', 'rigid')]
        assert len(r.t) == 1001
        assert np.max(np.abs(r.hub_angle - r.closed_form)) < 1e-4, case
        p = runs[(case, 'printed', 'rigid')]
        err = p.hub_angle - p.closed_form
        before = p.t < part2.T_DEPLOY - 1e-6
        assert np.max(np.abs(err[before])) < 1e-4, case
        n_bars, I_hub, m, length = closed_form.case1_parameters(load_scenario(case))
        slope = abs(float(closed_form.chain_rate(n_bars, I_hub, m, length, np.pi)))
        jump = slope * 0.2 * np.pi / (2.0 * part2.T_DEPLOY)
        after = err[~before] - err[before][-1]
        assert np.max(np.abs(np.abs(after) - jump)) < 0.05 * jump, case
        # zero initial momentum under the printed schedule (the hub's start rate cancels
        # the bars'; a hub at rest would start with 1.6e4 kg m^2/s, two bars, L1, IRATIO 1):
        # below 1e-4 of the scale I_hub |dpsi/dtheta(pi)| pi / Td
        assert abs(p.momentum0) < 1e-4 * I_hub * abs(slope) * np.pi / part2.T_DEPLOY


def test_quick_key_numbers_are_within_the_refinement_margin(quick):
    _, keys, _, _ = quick
    full = _full_keys()
    assert set(full) == set(keys)
    for key, numbers in full.items():
        for col, value in numbers.items():
            assert abs(keys[key][col] - value) < REFINEMENT[key[1]], (key, col)


def test_each_finding_has_the_full_studys_verdict(quick):
    """Outcome of every check as in the full study; its margin moved by less than itself."""
    _, _, findings, _ = quick
    got = [(fid, v.what, v.reading, v.outcome, v.margin)
           for fid, _, _, verdicts in findings for v in verdicts]
    want = _full_verdicts()
    assert [g[:4] for g in got] == [w[:4] for w in want]
    for g, w in zip(got, want):
        assert abs(g[4] - w[4]) < w[4], g


def test_verdict_summary(quick):
    """The headline verdicts of the full study (docs/physics.md): which findings hold where."""
    _, _, findings, _ = quick
    count = {(fid, rd): sum(v.holds for v in vs if v.reading == rd)
             for fid, _, _, vs in findings for rd in {v.reading for v in vs}}
    assert count[('C1.2', 'cycloidal')] == 8 and count[('C1.3', 'cycloidal')] == 4
    assert count[('C1.1', 'cycloidal')] == 6
    assert count[('C1.5', 'cycloidal')] == 1
    assert count[('C2.1', 'lvlh')] == 2 and count[('C2.2', 'lvlh')] == 0
    assert count[('C2.2', 'inertial')] == 0
