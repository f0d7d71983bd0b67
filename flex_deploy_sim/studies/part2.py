"""``study part2``: the seed report's Part II parametric studies (Figs. 3 to 9), checked.

Every bundled Case 1 and Case 2 scenario (``case1_*``, ``case2_*``) runs with elastic bars
and with rigid bars (``model=rigid``) to 200 s, under the CASES.md readings and under the
alternative readings that may change a verdict:

- ``cycloidal`` / ``lvlh``: the scenario as bundled (CASES.md: cycloidal schedule; Case 2 at
  rest in the LVLH frame);
- ``printed`` (Case 1): the report's printed schedule ``theta = pi t/Td - sin(2 pi t/Td)``
  on every hinge. It starts with a hinge rate of ``-pi/Td``; to keep CASES.md's "all
  momentum zero at t = 0" the hub starts at the rate that cancels the bars' momentum
  (``closed_form.chain_rate(theta = 0)`` times that hinge rate). Case 2 is not run with it:
  "at rest in LVLH" with a hinge already moving is not defined by the report;
- ``inertial`` (Case 2): zero inertial rate at t = 0 (``orbit.initial_rate=inertial``);
- ``lvlh_no_gg``, ``inertial_no_gg`` (Case 2): the same without gravity gradient
  (``orbit.gravity_gradient=false``), a control that isolates the gravity gradient's effect.

The hub angle is the one of the batch CSV (rotation about the hinge axis since t = 0; in orbit
relative to LVLH). Where a structure starts at rest in the inertial frame (Case 1, Case 2's
``inertial`` reading) the findings measure the rotation in that frame, so that the orbit's
own rate ``n`` (``n t = 0.23 rad`` at 200 s) is not counted as an effect of the deployment:
``inertial`` runs are plotted and measured as ``hub_angle + n t``.

Figures (which case goes where is not in the text; this is the reading): Fig. 3: two bars,
L1, IRATIO 1 and 5 (one panel each); Fig. 4: two bars, L2, IRATIO 1 and 5; Fig. 5: three
bars, L1 and L2, IRATIO 1 and 5 (four panels: the report has one three-bar figure); Figs. 6
and 7: two bars in orbit, MRATIO 0.2 and 0.5; Figs. 8 and 9: three bars in orbit, MRATIO 0.2
and 0.5. Each panel: hub rotation angle [rad] against time [s], 0 to 200 s, elastic and
rigid curves, the closed-form rigid curve (Case 1, :mod:`flex_deploy_sim.studies.closed_form`),
the alternative reading dashed.

Key numbers per case and reading: the hub angle at the end of deployment (t = 100 s), its
range (max - min) after deployment (100 to 200 s) and over the run, the elastic-minus-rigid
difference ``d(t)`` at 100 s and 200 s, and the flexibility effect ``E(a, b) = max |d|`` over
``[a, b]``. The findings (CASES.md: 5 for Case 1, 4 for Case 2) are checked by criteria
written next to their numbers in ``reproduction.md``.

``--quick`` (CI size): 2 elements per bar and dt = 0.2 s, the same runs. Its key numbers are
compared with the full study's in ``test/test_study_part2.py``.

Outputs in ``--out`` (default ``study_part2``): ``fig3.png`` ... ``fig9.png``,
``csv/<case>__<reading>__<model>.csv`` (the batch CSV columns,
:func:`flex_deploy_sim.studies.batch.csv_header`), ``key_numbers.csv`` and
``reproduction.md``.
"""

import csv
from dataclasses import dataclass
import fnmatch
import math
from pathlib import Path
import time

import numpy as np

from flex_deploy_sim.scenario.loader import list_bundled, load_scenario
from flex_deploy_sim.studies import closed_form
from flex_deploy_sim.studies.batch import csv_header, run_batch
from flex_deploy_sim.studies.common import panel_grid, save_small_png, study_command

T_DEPLOY = 100.0
"""End of deployment [s] (CASES.md: Td = 100 s)."""
T_END = 200.0
"""Simulated time [s] (CASES.md)."""
MODELS = ('elastic', 'rigid')
READINGS = {
    'case1': ('cycloidal', 'printed'),
    'case2': ('lvlh', 'inertial', 'lvlh_no_gg', 'inertial_no_gg'),
}
"""The readings each case family runs (the first is CASES.md's)."""
READING_LABELS = {
    'cycloidal': 'cycloidal schedule (CASES.md)',
    'printed': 'printed schedule, zero initial momentum',
    'lvlh': 'at rest in LVLH (CASES.md)',
    'inertial': 'zero inertial rate',
    'lvlh_no_gg': 'at rest in LVLH, no gravity gradient',
    'inertial_no_gg': 'zero inertial rate, no gravity gradient',
}
FIGURES = {
    'fig3': ('Fig. 3 Rotational Angle of the Rigid Mass vs. Time (2-Bar Deployment), L1',
             ('case1_2bar_L1_iratio1', 'case1_2bar_L1_iratio5')),
    'fig4': ('Fig. 4 Rotational Angle of the Rigid Mass vs. Time (2-Bar Deployment), L2',
             ('case1_2bar_L2_iratio1', 'case1_2bar_L2_iratio5')),
    'fig5': ('Fig. 5 Rotational Angle of the Rigid Mass vs. Time (3-Bar Deployment)',
             ('case1_3bar_L1_iratio1', 'case1_3bar_L1_iratio5', 'case1_3bar_L2_iratio1',
              'case1_3bar_L2_iratio5')),
    'fig6': ('Fig. 6 Rotational Angle of the Rigid Mass vs. Time (2-Bar Deployment in Orbit), '
             'MRATIO 0.2', ('case2_2bar_L1_mratio02',)),
    'fig7': ('Fig. 7 Rotational Angle of the Rigid Mass vs. Time (2-Bar Deployment in Orbit), '
             'MRATIO 0.5', ('case2_2bar_L1_mratio05',)),
    'fig8': ('Fig. 8 Rotational Angle of the Rigid Mass vs. Time (3-Bar Deployment in Orbit), '
             'MRATIO 0.2', ('case2_3bar_L1_mratio02',)),
    'fig9': ('Fig. 9 Rotational Angle of the Rigid Mass vs. Time (3-Bar Deployment in Orbit), '
             'MRATIO 0.5', ('case2_3bar_L1_mratio05',)),
}
"""Figure key -> (title, bundled cases, one panel each)."""


def case_names():
    """Return the bundled Case 1 and Case 2 scenario names, sorted."""
    return sorted(n for n in list_bundled()
                  if fnmatch.fnmatch(n, 'case1_*') or fnmatch.fnmatch(n, 'case2_*'))


def family(case):
    """Return ``'case1'`` or ``'case2'``."""
    return case.split('_', 1)[0]


def quick_overrides(n_bars):
    """Return the CI-size overrides: dt = 0.2 s and 2 elements per bar."""
    return ['solver.dt=0.2'] + [f'bars.{k}.elements=2' for k in range(n_bars)]


def reading_overrides(case, reading):
    """Return the scenario overrides of ``reading`` for ``case`` (see the module docstring)."""
    base = load_scenario(case)
    hinges = range(1, len(base.bars))
    if reading in ('cycloidal', 'lvlh'):
        return []
    if reading == 'printed':
        out = [f'bars.{k}.connection.schedule.type=printed' for k in hinges]
        sc = load_scenario(case, out)
        rate0 = sc.bars[1].connection.schedule.evaluate(0.0)[1]
        n_bars, I_hub, m, length = closed_form.case1_parameters(sc)
        w0 = float(closed_form.chain_rate(n_bars, I_hub, m, length, 0.0)) * rate0
        return out + [f'hub.initial_rate=[0.0, 0.0, {w0!r}]']
    out = ['orbit.initial_rate=' + ('inertial' if reading.startswith('inertial') else 'lvlh')]
    if reading.endswith('no_gg'):
        out.append('orbit.gravity_gradient=false')
    return out


@dataclass
class Run:
    """One run: its time history (hub angle in the frame it starts at rest in) and cost."""

    case: str
    reading: str
    model: str
    t: np.ndarray
    hub_angle: np.ndarray
    momentum0: float
    wall: float
    closed_form: np.ndarray = None


def run(case, reading, model, quick=False, csv_dir=None):
    """Run ``case`` under ``reading`` with ``model`` bars to 200 s; return the ``Run``.

    The batch CSV goes to ``csv_dir/<case>__<reading>__<model>.csv`` when ``csv_dir`` is
    given. Rigid Case 1 runs carry the closed-form curve at the same times.
    """
    sc0 = load_scenario(case)
    overrides = [f'model={model}', f'duration={T_END!r}'] + reading_overrides(case, reading)
    if quick:
        overrides += quick_overrides(len(sc0.bars))
    path = None
    if csv_dir is not None:
        path = Path(csv_dir) / f'{case}__{reading}__{model}.csv'
        path.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    sim, rows = run_batch(case, overrides, csv_path=path, quiet=True)
    wall = time.perf_counter() - start
    cols = csv_header(len(sim.model.hinges))
    return _make_run(sim.scenario, case, reading, model, np.array(rows, dtype=float), cols,
                     wall)


def _make_run(scenario, case, reading, model, data, cols, wall):
    """Return the ``Run`` of a time history ``data`` (rows of the batch CSV columns)."""
    t = data[:, cols.index('t')]
    hub = data[:, cols.index('hub_angle')]
    orbit = scenario.orbit
    if orbit is not None and orbit.initial_rate == 'inertial':
        hub = hub + orbit.mean_motion * t
    r = Run(case, reading, model, t, hub, float(data[0, cols.index('angular_momentum')]), wall)
    if family(case) == 'case1' and model == 'rigid':
        r.closed_form = closed_form.hub_angle_history(scenario, t)
    return r


def _at(r, t):
    """Return the hub angle of ``r`` at time ``t`` (linear interpolation)."""
    return float(np.interp(t, r.t, r.hub_angle))


def _window(r, a, b):
    """Return the hub angles of ``r`` on ``[a, b]``."""
    k = (r.t >= a - 1e-9) & (r.t <= b + 1e-9)
    return r.hub_angle[k]


def key_numbers(elastic, rigid):
    """Return the key numbers of one case and reading (a dict; angles in rad).

    ``psi_e_100``, ``psi_r_100``: hub angles at the end of deployment; ``range_e_after``,
    ``range_r_after``: max - min on 100 to 200 s; ``range_e``, ``range_r``: over the run;
    ``d_100``, ``d_200``: elastic minus rigid; ``E_<a>_<b>``: max |elastic - rigid| on
    ``[a, b]`` s; ``cf_error``: max |rigid - closed form| over every sample (Case 1).
    """
    d = elastic.hub_angle - np.interp(elastic.t, rigid.t, rigid.hub_angle)

    def E(a, b):
        k = (elastic.t >= a - 1e-9) & (elastic.t <= b + 1e-9)
        return float(np.max(np.abs(d[k])))

    out = {'case': elastic.case, 'reading': elastic.reading,
           'psi_e_100': _at(elastic, T_DEPLOY), 'psi_r_100': _at(rigid, T_DEPLOY),
           'psi_e_200': _at(elastic, T_END), 'psi_r_200': _at(rigid, T_END)}
    for name, r in (('e', elastic), ('r', rigid)):
        after = _window(r, T_DEPLOY, T_END)
        out[f'range_{name}_after'] = float(after.max() - after.min())
        out[f'range_{name}'] = float(r.hub_angle.max() - r.hub_angle.min())
    out['d_100'] = out['psi_e_100'] - out['psi_r_100']
    out['d_200'] = out['psi_e_200'] - out['psi_r_200']
    for a, b in ((0, 25), (25, 50), (50, 75), (75, 100), (0, 100), (100, 200), (0, 200)):
        out[f'E_{a}_{b}'] = E(a, b)
    out['cf_error'] = (float(np.max(np.abs(rigid.hub_angle - rigid.closed_form)))
                       if rigid.closed_form is not None else math.nan)
    out['momentum0_e'] = elastic.momentum0
    out['momentum0_r'] = rigid.momentum0
    return out


def _corr(a, b):
    """Return the Pearson correlation of two runs' hub angles on a common time grid."""
    t = np.linspace(0.0, T_END, 401)
    x, y = np.interp(t, a.t, a.hub_angle), np.interp(t, b.t, b.hub_angle)
    return float(np.corrcoef(x, y)[0, 1])


def _maxdiff(a, b):
    """Return max |a - b| of two runs' hub angles over the run [rad]."""
    t = np.linspace(0.0, T_END, 2001)
    return float(np.max(np.abs(np.interp(t, a.t, a.hub_angle) - np.interp(t, b.t, b.hub_angle))))


def _f(x):
    """Format an angle [rad]."""
    return f'{x:+.4f}' if abs(x) >= 1e-3 or x == 0 else f'{x:+.2e}'


def _g(x):
    """Format a positive magnitude [rad]."""
    return f'{x:.4f}' if abs(x) >= 1e-3 else f'{x:.2e}'


def _case1_name(bars, L, iratio):
    return f'case1_{bars}bar_{L}_iratio{iratio}'


def _case2_name(bars, mratio):
    return f'case2_{bars}bar_L1_mratio{mratio}'


TIE = 0.05
"""Relative difference below which two compared numbers count as equal (a tie): a 5 %
difference is about what one can tell apart on the report's plots."""


@dataclass(frozen=True)
class Clause:
    """One inequality of a criterion: its relative slack ``r`` and its kind.

    ``kind`` 'more': ``r = (a - b) / max(|a|, |b|)`` of a claim "a more than b": holds for
    ``r > TIE``, a tie for ``|r| <= TIE``, contradicted below; 'threshold': ``r`` the
    relative slack of a bound, holds for ``r >= 0``.
    """

    r: float
    kind: str

    @property
    def outcome(self):
        """Return 'holds', 'tie' or 'fails'."""
        if self.kind == 'threshold':
            return 'holds' if self.r >= 0.0 else 'fails'
        if self.r > TIE:
            return 'holds'
        return 'tie' if self.r >= -TIE else 'fails'

    @property
    def distance(self):
        """Return the distance of ``r`` to the nearest boundary between outcomes."""
        if self.kind == 'threshold':
            return abs(self.r)
        return min(abs(self.r - TIE), abs(self.r + TIE))


def more(a, b):
    """Return the clause "a more than b" (both >= 0)."""
    return Clause((a - b) / max(abs(a), abs(b), 1e-300), 'more')


def at_least(x, bound):
    """Return the clause "x >= bound" (relative slack)."""
    return Clause((x - bound) / max(abs(bound), 1e-300), 'threshold')


def at_most(x, bound):
    """Return the clause "x <= bound" (relative slack)."""
    return Clause((bound - x) / max(abs(bound), 1e-300), 'threshold')


@dataclass(frozen=True)
class Verdict:
    """One check of a finding: what is compared, under which reading, with what result.

    ``outcome``: 'holds' (every clause holds), 'tie' (no clause contradicted, some compared
    numbers within ``TIE`` of each other: the claimed difference is not seen) or 'fails';
    ``margin``: the smallest distance of a clause to a boundary between outcomes (relative).
    """

    what: str
    reading: str
    outcome: str
    numbers: str
    margin: float

    @property
    def holds(self):
        """True when the finding holds in this check."""
        return self.outcome == 'holds'


def verdict(what, reading, clauses, numbers):
    """Return the ``Verdict`` of ``clauses`` (all must hold)."""
    outcomes = [c.outcome for c in clauses]
    outcome = ('fails' if 'fails' in outcomes else 'tie' if 'tie' in outcomes else 'holds')
    return Verdict(what, reading, outcome, numbers, min(c.distance for c in clauses))


def check_findings(keys, runs):
    """Return the report's findings with their verdicts.

    ``keys[(case, reading)]``: :func:`key_numbers`; ``runs[(case, reading, model)]``: the
    ``Run``. Returns a list of ``(finding id, text, criterion, verdicts)``, verdicts a list
    of ``Verdict``.
    """
    findings = []
    c1 = READINGS['case1']

    def add(fid, text, criterion, verdicts):
        findings.append((fid, text, criterion, verdicts))

    # -- Case 1 ---------------------------------------------------------------------------
    v = []
    for rd in c1:
        for bars in (2, 3):
            for L in ('L1', 'L2'):
                for ir in (1, 5):
                    k = keys[(_case1_name(bars, L, ir), rd)]
                    q = [k[f'E_{a}_{b}'] for a, b in ((0, 25), (25, 50), (50, 75), (75, 100))]
                    clauses = [at_most(q[0], 0.25 * k['E_0_200'])]
                    clauses += [at_least(q[i + 1], (1.0 - TIE) * q[i]) for i in range(3)]
                    v.append(verdict(f'{bars} bars, {L}, IRATIO {ir}', rd, clauses,
                                     'E over 0-25, 25-50, 50-75, 75-100 s: '
                                     + ', '.join(_g(x) for x in q)
                                     + f'; E(0, 200) = {_g(k["E_0_200"])}'))
    add('C1.1', 'The flexibility effect is small early in the deployment and grows with time.',
        'E(0, 25) <= 0.25 E(0, 200) (small in the first quarter of the deployment) and the '
        'maxima of |elastic - rigid| over the four quarters of the deployment do not '
        f'decrease (by more than {TIE:.0%})', v)

    v = []
    for rd in c1:
        for bars in (2, 3):
            for L in ('L1', 'L2'):
                for ir in (1, 5):
                    k = keys[(_case1_name(bars, L, ir), rd)]
                    ref = abs(k['psi_r_100'])
                    v.append(verdict(f'{bars} bars, {L}, IRATIO {ir}', rd,
                                     [at_least(k['E_100_200'], 0.1 * ref)],
                                     f'E(100, 200) = {_g(k["E_100_200"])}, '
                                     f'{k["E_100_200"] / ref:.0%} of the rigid turn '
                                     f'|psi_r(100)| = {_g(ref)}'))
    add('C1.2', 'The elastic and rigid models differ substantially after deployment ends '
        '(t > 100 s).',
        'E(100, 200) >= 10 % of the rigid hub turn |psi_r(100)|', v)

    v = []
    for rd in c1:
        for bars in (2, 3):
            for ir in (1, 5):
                a = keys[(_case1_name(bars, 'L1', ir), rd)]
                b = keys[(_case1_name(bars, 'L2', ir), rd)]
                v.append(verdict(f'{bars} bars, IRATIO {ir}', rd,
                                 [more(b['range_e'], a['range_e'])],
                                 f'elastic range over the run L2 {_g(b["range_e"])} against L1 '
                                 f'{_g(a["range_e"])} (after deployment: '
                                 f'{_g(b["range_e_after"])} against {_g(a["range_e_after"])})'))
    add('C1.3', 'Longer bars (L2) give a wider excursion of the hub angle than shorter ones '
        '(L1), at equal IRATIO.',
        f'range (max - min) of the elastic hub angle over 0-200 s larger at L2 (by more than '
        f'{TIE:.0%})', v)

    v = []
    for rd in c1:
        for bars in (2, 3):
            for L in ('L1', 'L2'):
                a = keys[(_case1_name(bars, L, 1), rd)]
                b = keys[(_case1_name(bars, L, 5), rd)]
                v.append(verdict(f'{bars} bars, {L}: hub turn', rd,
                                 [more(abs(b['psi_e_100']), abs(a['psi_e_100'])),
                                  more(b['range_e'], a['range_e'])],
                                 f'|psi_e(100)| IRATIO 5 {_g(abs(b["psi_e_100"]))} against '
                                 f'IRATIO 1 {_g(abs(a["psi_e_100"]))}; range '
                                 f'{_g(b["range_e"])} against {_g(a["range_e"])}'))
                v.append(verdict(f'{bars} bars, {L}: flexibility effect', rd,
                                 [more(b['E_0_200'], a['E_0_200'])],
                                 f'E(0, 200) IRATIO 5 {_g(b["E_0_200"])} against IRATIO 1 '
                                 f'{_g(a["E_0_200"])}'))
    add('C1.4', 'IRATIO = 5 shows a more pronounced effect than IRATIO = 1, at equal L.',
        'two readings of "effect": the hub turn (|psi_e(100)| and the elastic range over the '
        'run both larger at IRATIO 5) and the flexibility effect (E(0, 200) larger at '
        f'IRATIO 5); larger means by more than {TIE:.0%}', v)

    v = []
    for rd in c1:
        for L in ('L1', 'L2'):
            for ir in (1, 5):
                a = keys[(_case1_name(2, L, ir), rd)]
                b = keys[(_case1_name(3, L, ir), rd)]
                rho = _corr(runs[(_case1_name(2, L, ir), rd, 'elastic')],
                            runs[(_case1_name(3, L, ir), rd, 'elastic')])
                v.append(verdict(f'{L}, IRATIO {ir}', rd,
                                 [more(a['E_0_200'], b['E_0_200']), at_least(rho, 0.9)],
                                 f'E(0, 200) 3 bars {_g(b["E_0_200"])} against 2 bars '
                                 f'{_g(a["E_0_200"])} (|d(100)|: {_g(abs(b["d_100"]))} '
                                 f'against {_g(abs(a["d_100"]))}); correlation of the '
                                 f'elastic curves {rho:.3f}'))
    add('C1.5', 'Three bars show less flexibility effect than two bars, with a similar trend.',
        f'E(0, 200) smaller with 3 bars (by more than {TIE:.0%}), and the 2- and 3-bar '
        'elastic hub angles correlated (Pearson >= 0.9 over 0-200 s)', v)

    # -- Case 2 ---------------------------------------------------------------------------
    c2 = ('lvlh', 'inertial')

    def mr(m):
        return 'MRATIO 0.' + m[1]

    def c2_f1(bars, m, rd):
        ground = _case1_name(bars, 'L1', 5)
        orb = _case2_name(bars, m)
        rho = [_corr(runs[(ground, 'cycloidal', md)], runs[(orb, rd, md)]) for md in MODELS]
        q = keys[(orb, rd)]['psi_e_100'] / keys[(ground, 'cycloidal')]['psi_e_100']
        return verdict(f'{bars} bars, {mr(m)}', rd,
                       [at_least(rho[0], 0.9), at_least(rho[1], 0.9), at_least(q, 0.5),
                        at_most(q, 2.0)],
                       f'correlation with Case 1 ({bars} bars, L1, IRATIO 5): elastic '
                       f'{rho[0]:.3f}, rigid {rho[1]:.3f}; psi_e(100) orbit / ground = {q:.2f}')

    def c2_f2(bars, m, rd):
        ground = keys[(_case1_name(bars, 'L1', 5), 'cycloidal')]
        k = keys[(_case2_name(bars, m), rd)]
        ng = keys[(_case2_name(bars, m), rd + '_no_gg')]
        numbers = (f'|psi(100)| elastic / rigid: orbit {_g(abs(k["psi_e_100"]))} / '
                   f'{_g(abs(k["psi_r_100"]))}, Case 1 {_g(abs(ground["psi_e_100"]))} / '
                   f'{_g(abs(ground["psi_r_100"]))}, the same orbit without gravity gradient '
                   f'{_g(abs(ng["psi_e_100"]))} / {_g(abs(ng["psi_r_100"]))}')
        return [verdict(f'{bars} bars, {mr(m)}: against {name}', rd,
                        [more(abs(other[f'psi_{x}_100']), abs(k[f'psi_{x}_100']))
                         for x in 'er'], numbers)
                for name, other in (('Case 1', ground), ('no gravity gradient', ng))]

    def gravity_effect(bars, m, rd, md):
        orb = runs[(_case2_name(bars, m), rd, md)]
        return (_maxdiff(orb, runs[(_case1_name(bars, 'L1', 5), 'cycloidal', md)]),
                _maxdiff(orb, runs[(_case2_name(bars, m), rd + '_no_gg', md)]))

    def c2_f3(bars, rd):
        g = {m: [gravity_effect(bars, m, rd, md) for md in MODELS] for m in ('02', '05')}
        numbers = ('elastic / rigid: max |orbit - Case 1|: MRATIO 0.5 '
                   f'{_g(g["05"][0][0])} / {_g(g["05"][1][0])}, MRATIO 0.2 '
                   f'{_g(g["02"][0][0])} / {_g(g["02"][1][0])}; max |gravity gradient on - '
                   f'off|: MRATIO 0.5 {_g(g["05"][0][1])} / {_g(g["05"][1][1])}, MRATIO 0.2 '
                   f'{_g(g["02"][0][1])} / {_g(g["02"][1][1])}')
        return [verdict(f'{bars} bars: against {name}', rd,
                        [more(g['05'][i][j], g['02'][i][j]) for i in range(2)], numbers)
                for j, name in enumerate(('Case 1', 'no gravity gradient'))]

    sub = {}
    for bars in (2, 3):
        for rd in c2:
            sub[('F1', bars, rd)] = [c2_f1(bars, m, rd) for m in ('02', '05')]
            sub[('F2', bars, rd)] = [x for m in ('02', '05') for x in c2_f2(bars, m, rd)]
            sub[('F3', bars, rd)] = c2_f3(bars, rd)

    add('C2.1', "The two-bar curves have almost the same trend as Case 1's Fig. 3.",
        'the elastic and the rigid hub angles in orbit correlated with those of Case 1 (two '
        'bars, L1, IRATIO 5: the same structure) with Pearson >= 0.9 over 0-200 s, and the '
        'elastic hub angle at 100 s within a factor 2 of the ground one',
        [x for rd in c2 for x in sub[('F1', 2, rd)]])
    add('C2.2', "Gravity gradient reduces the effect of deployment on the hub's rotation.",
        '|psi(100)| (the hub turn at the end of deployment, in the frame the structure starts '
        "at rest in) smaller in orbit than on the ground (Case 1, the report's comparison "
        f'with Fig. 3) by more than {TIE:.0%}, for both the elastic and the rigid bars; also '
        'checked against the same orbit without gravity gradient (a control the report did '
        'not run; it differs from Case 1 by the free hub translation only)',
        [x for rd in c2 for x in sub[('F2', 2, rd)]])
    add('C2.3', 'MRATIO = 0.5 shows more gravity effect than MRATIO = 0.2, at IRATIO = 5.',
        'the gravity effect, max over 0-200 s of |hub angle in orbit - hub angle of Case 1| '
        '(or of the same orbit without gravity gradient), larger at MRATIO 0.5 by more than '
        f'{TIE:.0%}, for both the elastic and the rigid bars',
        [x for rd in c2 for x in sub[('F3', 2, rd)]])
    v = []
    for rd in c2:
        two = [x.outcome for f in ('F1', 'F2', 'F3') for x in sub[(f, 2, rd)]]
        three_v = [x for f in ('F1', 'F2', 'F3') for x in sub[(f, 3, rd)]]
        three = [x.outcome for x in three_v]
        same = sum(1 for a, b in zip(two, three) if a == b)
        detail = '; '.join(f'{x.what}: {x.outcome} ({x.numbers})' for x in three_v)
        v.append(Verdict('three bars', rd, 'holds' if two == three else 'fails',
                         f'{same} of {len(two)} outcomes of C2.1 to C2.3 the same as with two '
                         f'bars. Three bars: {detail}',
                         min(x.margin for x in three_v)))
    add('C2.4', 'The three-bar case shows the same tendency.',
        'each check of C2.1 to C2.3 has the same outcome (holds, tie or fails) for the '
        'three-bar cases (against Case 1 with three bars, L1, IRATIO 5) as for the two-bar '
        'cases', v)
    return findings


def _panel_title(case):
    """Return a short panel title: bars, length, IRATIO (and MRATIO)."""
    parts = case.split('_')
    bars = parts[1].replace('bar', ' bars')
    if family(case) == 'case1':
        return f'{bars}, {parts[2]}, IRATIO {parts[3][6:]}'
    return f'{bars}, {parts[2]}, IRATIO 5, MRATIO 0.{parts[3][-1]}'


def _figure(path, key, runs):
    """Draw one report figure: a panel per case, elastic, rigid, closed form, alternatives.

    Saved at 100 dpi with a 64-colour palette (14 to 45 kB).
    """
    title, cases = FIGURES[key]
    n = len(cases)
    plt, fig, axes = panel_grid(n, (4.4, 2.9), (0.8, 1.4))
    for ax, case in zip(axes.ravel(), cases):
        main, alt = READINGS[family(case)][:2]
        for rd, style, lw in ((main, '-', 1.6), (alt, '--', 1.0)):
            label = READING_LABELS[rd] + (', angle in N' if rd == 'inertial' else '')
            e, r = runs[(case, rd, 'elastic')], runs[(case, rd, 'rigid')]
            ax.plot(e.t, e.hub_angle, style, color='tab:blue', lw=lw,
                    label=f'elastic bars, {label}')
            ax.plot(r.t, r.hub_angle, style, color='tab:red', lw=lw,
                    label=f'rigid bars, {label}')
            if r.closed_form is not None and rd == main:
                k = slice(None, None, max(1, len(r.t) // 50))
                ax.plot(r.t[k], r.closed_form[k], 'k.', ms=3,
                        label='rigid bars, closed form (CASES.md)')
        ax.set_xlim(0.0, T_END)
        ax.axvline(T_DEPLOY, color='0.6', lw=0.6)
        ax.set_title(_panel_title(case), fontsize=9)
        ax.set_xlabel('time [s]')
        ax.set_ylabel('hub rotation angle [rad]')
        ax.grid(True, alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc='lower center', ncol=2, fontsize=7, frameon=False)
    fig.suptitle(title.replace(' (', '\n('), fontsize=9)
    fig.tight_layout(rect=(0, 1.0 / fig.get_figheight(), 1, 1))
    save_small_png(fig, path)
    plt.close(fig)


KEY_COLUMNS = ('case', 'reading', 'psi_e_100', 'psi_r_100', 'psi_e_200', 'psi_r_200',
               'range_e_after', 'range_r_after', 'range_e', 'range_r', 'd_100', 'd_200',
               'E_0_25', 'E_25_50', 'E_50_75', 'E_75_100', 'E_0_100', 'E_100_200', 'E_0_200',
               'cf_error', 'momentum0_e', 'momentum0_r')


def plan():
    """Return the study's runs: ``(case, reading, model)`` in order."""
    return [(case, rd, model) for case in case_names() for rd in READINGS[family(case)]
            for model in MODELS]


def study(out_dir, quick=False, progress=print):
    """Run the study into ``out_dir``; return ``(keys, findings, runs)``.

    ``keys[(case, reading)]``: :func:`key_numbers`; ``findings``: :func:`check_findings`;
    ``runs[(case, reading, model)]``: the ``Run``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = {}
    start = time.perf_counter()
    for case, rd, model in plan():
        runs[(case, rd, model)] = run(case, rd, model, quick, out / 'csv')
        if model == MODELS[-1]:
            progress(f'[part2] {case} {rd}: done at {time.perf_counter() - start:.0f} s')
    keys, findings = report(out, runs, quick, time.perf_counter() - start)
    return keys, findings, runs


def load_runs(out_dir):
    """Return the runs of a finished study from its CSVs (``runs`` as :func:`study`'s)."""
    runs = {}
    for case, rd, model in plan():
        sc = load_scenario(case, [f'model={model}'] + reading_overrides(case, rd))
        path = Path(out_dir) / 'csv' / f'{case}__{rd}__{model}.csv'
        cols = csv_header(len(sc.bars) - 1)
        data = np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)
        runs[(case, rd, model)] = _make_run(sc, case, rd, model, data, cols, 0.0)
    return runs


def report(out_dir, runs, quick, wall):
    """Write the figures, ``key_numbers.csv`` and ``reproduction.md``; return keys, findings."""
    out = Path(out_dir)
    keys = {}
    for case, rd, model in plan():
        if model == MODELS[0]:
            keys[(case, rd)] = key_numbers(runs[(case, rd, 'elastic')],
                                           runs[(case, rd, 'rigid')])
    for key in FIGURES:
        _figure(out / f'{key}.png', key, runs)
    with open(out / 'key_numbers.csv', 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(KEY_COLUMNS))
        w.writeheader()
        for k in keys.values():
            w.writerow({c: (k[c] if isinstance(k[c], str) else repr(k[c])) for c in KEY_COLUMNS})
    findings = check_findings(keys, runs)
    (out / 'reproduction.md').write_text(markdown(keys, findings, quick, wall))
    return keys, findings


_OUTCOME = {'holds': 'holds', 'tie': f'**does not hold** (a tie: within {TIE:.0%})',
            'fails': '**does not hold**'}


def markdown(keys, findings, quick, wall):
    """Return ``reproduction.md``."""
    size = ('**Quick run (CI size): 2 elements per bar, dt = 0.2 s.**' if quick
            else 'Scenario defaults: midpoint scheme, dt = 0.1 s, 4 elements per bar.')
    lines = ["# Part II study: the report's parametric studies (Figs. 3 to 9)", '',
             f'Every bundled Case 1 and Case 2 scenario, elastic and rigid bars, 0 to 200 s. '
             f'{size} {len(keys) * 2} runs in {wall:.0f} s. Angles in rad: the hub rotation '
             'about the hinge axis since t = 0 (in orbit relative to LVLH; for the '
             '`inertial` readings relative to the inertial frame, the frame they start at '
             'rest in). d = elastic - rigid; E(a, b) = max |d| on [a, b] s; range = max - '
             'min. Closed-form error: max |rigid - closed form| over every sample (Case 1, '
             "criterion 1e-4 rad; the printed schedule's rate jump at t = 100 s costs the "
             'time integrator one step of error, |dpsi/dtheta(pi)| dt pi / (2 Td), 2.5e-4 to '
             '4.9e-4 rad at dt = 0.1 s).', '',
             'Readings: ' + '; '.join(f'`{k}`: {v}' for k, v in READING_LABELS.items()) + '.',
             '', f'Comparisons "more" / "less" need a relative difference above {TIE:.0%}; '
             'within it the check is a tie and the claimed difference is not seen.',
             '', '## Key numbers', '',
             '| case | reading | psi elastic (100 s) | psi rigid (100 s) | range elastic / '
             'rigid after 100 s | d(100 s) | d(200 s) | E(0, 200) | closed-form error |',
             '| --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for k in keys.values():
        cf = '' if math.isnan(k['cf_error']) else f'{k["cf_error"]:.1e}'
        lines.append(f'| {k["case"]} | {k["reading"]} | {_f(k["psi_e_100"])} | '
                     f'{_f(k["psi_r_100"])} | {_g(k["range_e_after"])} / '
                     f'{_g(k["range_r_after"])} | {_f(k["d_100"])} | {_f(k["d_200"])} | '
                     f'{_g(k["E_0_200"])} | {cf} |')
    lines += ['', "## The report's findings (CASES.md), checked", '']
    for fid, text, criterion, verdicts in findings:
        lines += [f'### {fid}. {text}', '', f'Criterion: {criterion}.', '']
        by_reading = {}
        for x in verdicts:
            by_reading.setdefault(x.reading, []).append(x.holds)
            lines.append(f'- {x.what} [{x.reading}]: {_OUTCOME[x.outcome]}: {x.numbers}')
        summary = ', '.join(f'{rd}: {sum(h)} of {len(h)}' for rd, h in by_reading.items())
        lines += ['', f'**{fid} holds in {summary} checks.**', '']
    return '\n'.join(lines) + '\n'


def add_parser(study_subparsers):
    """Register ``study part2``."""
    p = study_subparsers.add_parser('part2', help="the seed report's Part II parametric "
                                    'studies (Figs. 3 to 9), elastic against rigid bars')
    p.add_argument('--out', default='study_part2', help='output folder (default %(default)s)')
    p.add_argument('--quick', action='store_true',
                   help='CI size: 2 elements per bar and dt = 0.2 s')
    p.set_defaults(func=study_command(
        'part2', study, 'reproduction.md, key_numbers.csv, fig3.png to fig9.png and csv/'))
