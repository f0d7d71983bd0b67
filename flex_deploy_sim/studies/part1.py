"""``study part1``: the seed report's Part I study (Figs. 2 and 3), the floating frame, strains.

The problem is the bundled ``part1_hub_beam`` (CASES.md: hub and 36 m beam, hub moment
``M0 sin(w0 t)``, ``w0`` the first bending frequency, dt = 0.01 s, 10 s). Each case (a load
level and a mesh) runs, in the same process, one after the other:

- the reference: the full model at ``REFERENCE_DT`` (1/32 of the report's step), and again
  at twice that step, for the reference's own error (a third of the difference: second
  order);
- the full model at the report's dt, and at its converged dt: the coarsest of ``DT_LADDER``
  within ``DT_TOL`` (0.1 %) of the reference;
- every basis of ``BASES``: the report's and the floating-frame ones at the report's dt; the
  strain model (``converged``) on the cases of 4 or more elements, at the coarsest step of
  the ladder within 0.1 % of its own run at the finest;
- the strain model's convergence in the number of modes (``STRAIN_MODES``), at the default
  basis's converged dt.

Every run is compared with the reference on the lateral tip displacement
(``Observation.tip_deflection``, in the hub frame, sampled every 0.01 s): the RMS error over
the run relative to the reference's peak ``max |tip|`` and relative to its RMS (the
stricter measure, about twice the other); the time at which the error first exceeds 10 % of
the peak; the solver's cost per simulated second (``Simulation.advance``, CPU time) relative to
the full model's at the report's dt and at its converged dt.

The report's M0 (1e6 N m) drives the beam at resonance (about 19 m of tip deflection within
10 s) where its 2-element mesh is far from converged, so the study also runs M0/10 and
M0/100 and a converged mesh (16 elements). A run whose step fails is kept up to its failure,
and the table says when it failed.

Outputs in ``--out`` (default ``study_part1``): ``fig2_modes.png``, ``fig3_derivatives.png``,
``fig4_beyond.png`` (per case: the tip displacement of the reference and of the best bases,
and the error of every body-axes, floating and strain model), ``fig5_strain_modes.png``
(the strain model's error against the number of bending modes), ``csv/<case>__<run>.csv``
(t, tip deflection, hub angle), ``part1.csv`` (the table), ``strain_modes.csv`` and
``part1.md`` (the tables and the report's findings checked against the numbers).
``redraw_figures(out)`` redraws the figures from the CSVs of a study without running it.
"""

import csv
from dataclasses import dataclass
import math
from pathlib import Path
import time

import numpy as np

from flex_deploy_sim.errors import FlexDeployError
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies.common import panel_grid, save_small_png, study_command

SCENARIO = 'part1_hub_beam'
SAMPLE_DT = 0.01
"""The histories' sampling [s] (the report's dt)."""
M0 = 1.0e6
"""The report's moment amplitude [N m] (CASES.md)."""


@dataclass(frozen=True)
class Basis:
    """One reduced model of the study: a label, its figure and its scenario overrides.

    ``converged``: the model runs at the coarsest step of ``DT_LADDER`` that converges it
    to ``DT_TOL`` (against its own run at ``DT_LADDER``'s finest), on the cases of a
    converged mesh only (a continuum model: the 2-element full model is not its reference);
    otherwise at the case's dt (the report's 0.01 s).
    """

    key: str
    label: str
    figure: str
    overrides: tuple
    converged: bool = False


def _projected(modes, derivatives=(), method='nelson', update_every=0, frame='inertial'):
    """Return the overrides of a projected basis."""
    items = ', '.join(f'{k}: {n}' for k, n in modes)
    out = ['reduced.method=projected', f'reduced.modes={{{items}}}',
           f'reduced.update_every={update_every}', f'reduced.frame={frame}']
    if derivatives:
        pairs = ', '.join(f'[{r}, {s}]' for r, s in derivatives)
        out += [f'reduced.derivatives=[{pairs}]', f'reduced.derivative_method={method}']
    return tuple(out)


BASES = (
    Basis('modes5', '5 modes (1 rigid, 2 bending, 2 axial), fixed', 'fig2',
          _projected((('rigid', 1), ('bending', 2), ('axial', 2)))),
    Basis('modes9', '9 modes (1 rigid, 4 bending, 4 axial), fixed', 'fig2',
          _projected((('rigid', 1), ('bending', 4), ('axial', 4)))),
    Basis('modes3_updated', '3 modes (1 rigid, 2 bending), updated every step', 'fig2',
          _projected((('rigid', 1), ('bending', 2)), update_every=1)),
    Basis('deriv5', '5: 1 rigid, 2 bending + d1/d1, d1/d2 (Nelson)', 'fig3',
          _projected((('rigid', 1), ('bending', 2)), ((1, 1), (1, 2)))),
    Basis('deriv9', '9: 1 rigid, 4 bending + d1/d1, d1/d2, d1/d3, d2/d2 (Nelson)', 'fig3',
          _projected((('rigid', 1), ('bending', 4)), ((1, 1), (1, 2), (1, 3), (2, 2)))),
    Basis('static5', '5: 1 rigid, 2 bending + static d1/d1, d1/d2', 'fig3',
          _projected((('rigid', 1), ('bending', 2)), ((1, 1), (1, 2)), 'static')),
    Basis('static9', '9: 1 rigid, 4 bending + static d1/d1, d1/d2, d1/d3, d2/d2', 'fig3',
          _projected((('rigid', 1), ('bending', 4)), ((1, 1), (1, 2), (1, 3), (2, 2)),
                     'static')),
    Basis('modes5_body', '5 modes, fixed, body frame', 'fig4',
          _projected((('rigid', 1), ('bending', 2), ('axial', 2)), frame='body')),
    Basis('modes9_body', '9 modes, fixed, body frame', 'fig4',
          _projected((('rigid', 1), ('bending', 4), ('axial', 4)), frame='body')),
    Basis('modes3_updated_body', '3 modes, updated every step, body frame', 'fig4',
          _projected((('rigid', 1), ('bending', 2)), update_every=1, frame='body')),
    Basis('deriv5_body', '5 with derivatives (Nelson), body frame', 'fig4',
          _projected((('rigid', 1), ('bending', 2)), ((1, 1), (1, 2)), frame='body')),
    Basis('deriv9_body', '9 with derivatives (Nelson), body frame', 'fig4',
          _projected((('rigid', 1), ('bending', 4)), ((1, 1), (1, 2), (1, 3), (2, 2)),
                     frame='body')),
    Basis('floating2', 'floating frame, 2 in-plane clamped modes (cubic)', 'fig4',
          ('reduced.method=floating', 'reduced.n_modes=2', 'reduced.kinds=[bending]')),
    Basis('floating3', 'floating frame, 3 in-plane clamped modes (cubic)', 'fig4',
          ('reduced.method=floating', 'reduced.n_modes=3', 'reduced.kinds=[bending]')),
    Basis('floating3_linear', 'floating frame, 3 in-plane clamped modes, linear', 'fig4',
          ('reduced.method=floating', 'reduced.n_modes=3', 'reduced.kinds=[bending]',
           'reduced.nonlinearity=linear')),
    Basis('strain', 'strain coordinates, 6 bending + 2 axial + 4 shear strain modes', 'fig4',
          ('reduced.method=strain',), converged=True),
)

REFERENCE_DT = 0.0003125
"""The reference's step [s]: the full model at 1/32 of the report's dt (its estimated
error, from the run at twice this step, is in the table)."""

DT_LADDER = (0.01, 0.005, 0.0025, 0.00125, 0.000625)
"""The steps [s] tried for the models run at their converged dt (``converged``, and the full
model's own row ``full_converged``), coarsest first."""

DT_TOL = 1e-3
"""A run is converged in dt when its RMS difference to the finest run of its ladder (the
reference, for the full model) is within this fraction of the RMS signal."""

STRAIN_MODES = ((1, 2, 4), (2, 2, 4), (3, 2, 4), (4, 2, 4), (5, 2, 4), (6, 2, 4), (8, 2, 4),
                (6, 0, 0), (6, 2, 0), (6, 0, 4), (6, 1, 2))
"""The strain model's convergence in modes: ``(bending, axial, shear)`` counts, run at the
default basis's converged dt on the converged-mesh cases."""

FIGURES = {
    'fig2': ('fig2_modes.png', 'Fig. 2: modal bases (seed Part I section 4.1)'),
    'fig3': ('fig3_derivatives.png',
             'Fig. 3: modes and modal derivatives (seed Part I section 4.2)'),
    'fig4': ('fig4_beyond.png', 'Beyond the report: the bases in body axes, the '
             'floating-frame modal model and the strain-coordinate rod'),
}


@dataclass(frozen=True)
class Case:
    """A load level and a mesh."""

    key: str
    label: str
    moment: float
    elements: int
    duration: float

    @property
    def converged_mesh(self):
        """True for the cases the continuum models are judged on (4 or more elements)."""
        return self.elements >= 4

    def overrides(self):
        """Return the scenario overrides of the case."""
        return (f'loads.0.moment=[0.0, 0.0, {self.moment!r}]',
                f'bars.0.elements={self.elements}', f'duration={self.duration!r}')


def cases(quick=False):
    """Return the study's cases: M0, M0/10, M0/100 on 2 and 16 elements (quick: fewer)."""
    if quick:
        return (Case('M0_el2', 'M0, 2 elements (the report)', M0, 2, 1.0),
                Case('M0by10_el4', 'M0/10, 4 elements', M0 / 10.0, 4, 1.0))
    out = []
    for div, name in ((1, 'M0'), (10, 'M0/10'), (100, 'M0/100')):
        for el in (2, 16):
            label = f'{name}, {el} elements' + (' (the report)' if div == 1 and el == 2
                                                else '')
            out.append(Case(f'{name.replace("/", "by")}_el{el}', label, M0 / div, el, 10.0))
    return tuple(out)


@dataclass
class Run:
    """The outcome of one run: its time history and what it cost."""

    t: np.ndarray
    tip: np.ndarray
    hub_angle: np.ndarray
    ms_per_step: float
    failure: str
    description: str
    dt: float = 0.01

    @property
    def ms_per_second(self):
        """Solver time per simulated second [ms]."""
        return self.ms_per_step / self.dt


def run(case, overrides=(), dt=None):
    """Run ``SCENARIO`` for ``case`` with extra ``overrides``; return the ``Run``.

    ``dt``: the step [s] (default the scenario's, 0.01 s); the history is sampled every
    0.01 s whatever the step, so that runs compare sample by sample. Only
    ``Simulation.advance`` is timed, in the process's CPU time (``time.process_time``: the
    machine is shared, and every step here is single-threaded). A failed step ends the run;
    the history up to it is kept and ``failure`` says what happened.
    """
    extra = [] if dt is None else [f'solver.dt={dt!r}']
    sim = Simulation(SCENARIO, list(case.overrides()) + list(overrides) + extra)
    every = max(1, int(round(SAMPLE_DT / sim.dt)))
    t, tip, hub = [sim.t], [sim.observe().tip_deflection], [sim.state.hub_angle]
    spent = 0.0
    steps = 0
    failure = ''
    end = sim.scenario.duration
    while sim.t < end - 1e-9 * sim.dt:
        start = time.process_time()
        try:
            sim.advance()
        except FlexDeployError as exc:
            failure = f'failed at t = {sim.t:.2f} s: {exc}'.split(';')[0]
            break
        spent += time.process_time() - start
        steps += 1
        if steps % every:
            continue
        obs = sim.observe()
        t.append(sim.t)
        tip.append(obs.tip_deflection)
        hub.append(sim.state.hub_angle)
    description = sim.basis_description() or 'full model'
    return Run(np.array(t), np.array(tip), np.array(hub), 1e3 * spent / max(steps, 1),
               failure, description, float(sim.dt))


def compare(full, red, duration):
    """Return ``(rms_rel, t_10, peak, rms_rms)`` of a run against the reference ``full``.

    ``rms_rel``: RMS of the tip error over the whole run relative to the reference's peak
    (a run that failed counts its missing part as the reference's RMS: an error of 100 %
    of the signal); ``rms_rms``: the same RMS relative to the reference's RMS (the stricter
    measure, about twice the other here); ``t_10``: first time the error exceeds 10 % of
    the peak (the failure time if it failed first, ``inf`` if never); ``peak``: the
    reference's ``max |tip|``.
    """
    peak = float(np.max(np.abs(full.tip)))
    n = min(len(red.t), len(full.t))
    err = red.tip[:n] - full.tip[:n]
    missing = full.tip[n:]
    sq = float(np.sum(err ** 2) + np.sum(missing ** 2))
    rms = math.sqrt(sq / len(full.t)) / peak
    signal = math.sqrt(float(np.mean(full.tip ** 2)))
    over = np.nonzero(np.abs(err) > 0.1 * peak)[0]
    if over.size:
        t_10 = float(full.t[over[0]])
    elif n < len(full.t):
        t_10 = float(red.t[-1])
    else:
        t_10 = math.inf
    return rms, t_10, peak, math.sqrt(sq / len(full.t)) / signal


def write_csv(path, r):
    """Write one run's time history."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['t', 'tip_deflection', 'hub_angle'])
        for row in zip(r.t, r.tip, r.hub_angle):
            w.writerow([f'{v:.10g}' for v in row])


BEYOND = {
    'strain': ('strain coordinates, 6 + 2 + 4 strain modes', 'strain 12', '#CC79A7', '-',
               1.3),
    'floating3': ('floating frame, 3 clamped modes, cubic', 'floating 3 cubic', '#0072B2',
                  '-', 1.8),
    'floating3_linear': ('floating frame, 3 clamped modes, linear', 'floating 3 linear',
                         '#009E73', '-', 1.3),
    'floating2': ('floating frame, 2 clamped modes, cubic', 'floating 2 cubic', None, '-',
                  0.9),
    'deriv9_body': ('body frame, 9 vectors: 4 modes + 4 derivatives', 'body 9 with deriv.',
                    '#D55E00', '--', 1.5),
    'modes5_body': ("body frame, the report's 5 modes, fixed", 'body 5 modes', '#AA3377',
                    '--', 1.3),
    'modes9_body': ('body frame, 9 modes, fixed', 'body 9 modes', None, '--', 0.9),
    'modes3_updated_body': ('body frame, 3 modes updated every step', 'body 3 updated', None,
                            '--', 0.9),
    'deriv5_body': ('body frame, 5 vectors: 2 modes + 2 derivatives', 'body 5 with deriv.',
                    None, '--', 0.9),
}
"""Fig. 4's bases: name, tag (in the panels' titles), colour (None: grey, one legend entry
per group), line style, width. Okabe-Ito colours for the bases that make the point; the
floating model solid, the projected bases in body axes dashed. Also the legend's order.
"""

BEYOND_TIP = ('strain', 'floating3', 'deriv9_body')
"""The bases drawn over the full model's tip displacement in fig. 4 (the errors show all)."""

BEYOND_OFF_SCALE = 3.0
"""Fig. 4's tip panels show up to this many times the full model's peak, else a note."""

BEYOND_FLOOR = -6
"""Fig. 4's error axes go down to the error of every basis at ``BEYOND_EARLY`` of the run,
but not below ``10**BEYOND_FLOOR``; a curve under the axis after that time gets a note."""

BEYOND_EARLY = 0.1
"""The fraction of the run before which an error under fig. 4's error axis goes unnoted."""


def _below_note(name, t, e, bottom, after):
    """Return a note if the rising error ``e`` is under the axis ``bottom`` after ``after``.

    'name: under 1e-06 until t = ... s', 'name: under 1e-06 throughout (max ...)' if it
    never reaches it, or '' if it does by ``after`` [s].
    """
    above = np.nonzero(e >= bottom)[0]
    if not above.size:
        return f'{name}: under {bottom:.0e} throughout (max {np.max(e):.1e})'
    if t[above[0]] <= after:
        return ''
    return f'{name}: under {bottom:.0e} until t = {t[above[0]]:.2f} s'


def _off_scale_note(name, t, y, lim):
    """Return 'name: off scale after t = ... s (max ...)' if ``|y|`` passes ``lim``, or ''."""
    over = np.nonzero(np.abs(y) > lim)[0]
    if not over.size:
        return ''
    return (f'{name}: off scale after t = {t[over[0]]:.2f} s '
            f'(max |tip| {np.max(np.abs(y)):.3g} m)')


def _reference(runs):
    """Return the run the figures compare with: the reference, else the full model's."""
    return runs.get('reference', runs['full'])


def _running_error(full, r):
    """Return ``(t, e)``: the largest ``|tip - full tip|`` so far / the full peak."""
    peak = float(np.max(np.abs(full.tip)))
    n = min(len(r.t), len(full.t))
    e = np.maximum.accumulate(np.abs(r.tip[:n] - full.tip[:n])) / peak
    return full.t[:n], e


def _beyond_figure(path, title, cases_, results):
    """Draw fig. 4: per case, the tip displacement and the error of every basis of ``BEYOND``.

    Left: the full model (black) and the bases of ``BEYOND_TIP``; the axis spans every
    curve up to ``BEYOND_OFF_SCALE`` times the full model's peak, and a note on the panel
    says when a curve leaves it. Right: the largest error so far relative to the full
    model's peak, log scale, with the study's 10 % threshold, the title naming the bases
    that stay under it; the axis spans every curve (its first samples, below a millionth,
    excepted). A run that stops early (a failed step) ends with a cross and a note.
    """
    n = len(cases_)
    plt, fig, axes = panel_grid(2 * n, (5.6, 2.5), (3.6, 1.0))
    legend = {}
    for i, case in enumerate(cases_):
        ax_tip, ax_err = axes[i, 0], axes[i, 1]
        runs = results[case.key]
        full = _reference(runs)
        peak = float(np.max(np.abs(full.tip)))
        legend['full'] = ax_tip.plot(full.t, full.tip, 'k-', lw=2.0)[0]
        tip_keys = [k for k in BEYOND_TIP if k in runs][:2]
        shown = [runs[k] for k in tip_keys]
        top = max(float(np.max(np.abs(r.tip))) for r in shown + [full])
        lim = 1.08 * min(top, BEYOND_OFF_SCALE * peak)
        notes = []
        for key, r in zip(tip_keys, shown):
            name, _, colour, style, width = BEYOND[key]
            ax_tip.plot(r.t, r.tip, color=colour, ls=style, lw=width)
            note = _off_scale_note(name, r.t, r.tip, lim)
            if note:
                notes.append(note)
        ax_tip.set_ylim(-lim, lim)
        ax_tip.set_title(f'{case.label}: lateral tip displacement', fontsize=9)
        ax_tip.set_ylabel('tip [m]')
        err_notes, under, over = [], [], []
        lowest, highest = 1.0, 0.0
        errors = []
        for key, (name, tag, colour, style, width) in BEYOND.items():
            if key not in runs:
                continue
            r = runs[key]
            t, e = _running_error(full, r)
            colour = colour or '0.6'
            h = ax_err.plot(t, e, color=colour, ls=style, lw=width)[0]
            legend.setdefault(key if colour != '0.6' else style, h)
            if len(r.t) < len(full.t):
                ax_err.plot(t[-1:], e[-1:], 'x', color=colour, ms=6)
                err_notes.append(f'{name}: step failed at t = {r.t[-1]:.2f} s')
            elif float(np.max(e)) <= 0.1:
                under.append(tag)
            if len(r.t) < len(full.t) or float(np.max(e)) > 0.1:
                over.append(tag)
            errors.append((tag, t, e))
            late = e[t >= BEYOND_EARLY * case.duration]
            if late.size and late[0] > 0.0:
                lowest = min(lowest, float(late[0]))
            highest = max(highest, float(np.max(e)))
        bottom = 10.0 ** max(math.floor(math.log10(lowest)), BEYOND_FLOOR)
        for tag, t, e in errors:
            note = _below_note(tag, t, e, bottom, BEYOND_EARLY * case.duration)
            if note:
                err_notes.append(note)
        ax_err.set_yscale('log')
        ax_err.set_ylim(bottom, 10.0 ** math.ceil(math.log10(max(highest, 0.2) * 1.2)))
        ax_err.axhline(0.1, color='k', lw=0.8, ls=':')
        if not under:
            verdict = 'no basis stays under 10 %'
        elif len(under) <= len(over):
            verdict = 'under 10 % to the end: ' + ', '.join(under)
        else:
            verdict = 'over 10 % before the end: ' + ', '.join(over) + '; the others under'
        ax_err.set_title(f'{case.label}: max |error| so far / full peak\n'
                         + _wrap(verdict, 95), fontsize=8)
        ax_err.set_ylabel('error / peak')
        for ax, lines in ((ax_tip, notes), (ax_err, err_notes)):
            if lines:
                ax.text(0.01, 0.03, '\n'.join(lines), transform=ax.transAxes, fontsize=7,
                        va='bottom', ha='left', color='0.15',
                        bbox={'facecolor': 'white', 'alpha': 0.85, 'lw': 0})
            ax.set_xlim(0.0, case.duration)
            ax.grid(True, alpha=0.3)
        if i == n - 1:
            ax_tip.set_xlabel('time t [s]')
            ax_err.set_xlabel('time t [s]')
    handles, labels = [legend['full']], ['full model (the reference)']
    for key, (name, _, colour, style, _) in BEYOND.items():
        if colour and key in legend:
            handles.append(legend[key])
            labels.append(name)
    for style, kind in (('-', 'floating frame'), ('--', 'body frame')):
        names = [v[0].split(', ', 1)[1] for v in BEYOND.values()
                 if v[2] is None and v[3] == style]
        if names:
            handles.append(legend[style])
            labels.append(f'grey: other {kind}: ' + '; '.join(names))
    labels.append('dotted: 10 % of the peak')
    handles.append(plt.Line2D([], [], color='k', lw=0.8, ls=':'))
    right = 1.0 - 3.4 / fig.get_figwidth()
    fig.legend(handles, [_wrap(lab, 40) for lab in labels], loc='center left',
               bbox_to_anchor=(right + 0.005, 0.5), fontsize=7.5, frameon=False,
               labelspacing=1.0)
    fig.suptitle(title + '\nleft: the tip displacement of the full model and of two bases; '
                 'right: the error of every basis', fontsize=10)
    fig.tight_layout(rect=(0, 0, right, 0.97))
    save_small_png(fig, path)
    plt.close(fig)


STRAIN_FIGURE = 'fig5_strain_modes.png'
"""The strain model's convergence in the number of bending modes (``_strain_figure``)."""


def _strain_figure(path, cases_, strain_rows):
    """Draw the strain model's error against the number of bending modes, per case.

    The rows with 2 axial and 4 shear modes, bending 1 to 8; the stricter measure (RMS over
    RMS) and the other, log scale, with the goals 1 % (M0) and 0.3 % (below).
    """
    plt, fig, axes = panel_grid(1, (5.6, 3.4), (0.2, 0.6))
    ax = axes[0, 0]
    colours = ('#0072B2', '#D55E00', '#009E73', '#CC79A7')
    shown = [c for c in cases_ if any(r['case'] == c.key for r in strain_rows)]
    for colour, case in zip(colours, shown):
        pts = sorted((int(r['bending']), float(r['rms_error_rel_rms']),
                      float(r['rms_error_rel_peak'])) for r in strain_rows
                     if r['case'] == case.key and int(r['axial']) == 2
                     and int(r['shear']) == 4)
        if not pts:
            continue
        nb, strict, loose = zip(*pts)
        ax.semilogy(nb, strict, 'o-', color=colour, label=f'{case.label}: RMS / RMS')
        ax.semilogy(nb, loose, 's--', color=colour, ms=3, lw=0.8,
                    label=f'{case.label}: RMS / peak')
    ax.axhline(0.01, color='k', lw=0.8, ls=':')
    ax.axhline(0.003, color='k', lw=0.8, ls='-.')
    ax.set_xlabel('bending strain modes (with 2 axial, 4 shear)')
    ax.set_ylabel('RMS tip error against the reference')
    ax.set_title('Strain coordinates: convergence in the number of modes\n'
                 'dotted: the 1 % goal at M0; dash-dot: 0.3 % at M0/10 and M0/100',
                 fontsize=9)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    save_small_png(fig, path)
    plt.close(fig)


def _wrap(text, width):
    """Return ``text`` broken into lines of at most about ``width`` characters."""
    import textwrap
    return '\n'.join(textwrap.wrap(text, width))


def load_results(out_dir, cases_=None):
    """Return the study's runs as ``_figure`` takes them, read from ``out_dir/csv``.

    Only the time histories are kept (cost 0, no failure text: a run that failed is the
    shorter CSV). ``cases_``: default ``cases()``.
    """
    results = {}
    for case in cases_ or cases():
        results[case.key] = {}
        for key in list(FULL_ROWS) + [b.key for b in BASES]:
            path = Path(out_dir) / 'csv' / f'{case.key}__{key}.csv'
            if not path.exists() and key != 'full':
                continue
            data = np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)
            results[case.key][key] = Run(data[:, 0], data[:, 1], data[:, 2], 0.0, '', '')
    return results


def redraw_figures(out_dir, quick=False, figures=None):
    """Redraw the figures of a study in ``out_dir`` from its ``csv/`` (no run).

    ``figures``: the keys of ``FIGURES`` to draw (default all).
    """
    cs = cases(quick)
    results = load_results(out_dir, cs)
    for figure, (name, title) in FIGURES.items():
        if figures is None or figure in figures:
            _figure(Path(out_dir) / name, title, cs, results, figure)
    path = Path(out_dir) / 'strain_modes.csv'
    if path.exists() and (figures is None or 'fig5' in figures):
        with open(path, newline='') as f:
            rows = list(csv.DictReader(f))
        _strain_figure(Path(out_dir) / STRAIN_FIGURE, cs, rows)


def _figure(path, title, cases_, results, figure):
    """Draw one figure: a panel per case, the full model and that figure's bases."""
    if figure == 'fig4':
        _beyond_figure(path, title, cases_, results)
        return
    n = len(cases_)
    plt, fig, axes = panel_grid(n, (5.2, 3.0), (3.6, 0.6))
    for ax, case in zip(axes.ravel(), cases_):
        full = _reference(results[case.key])
        ax.plot(full.t, full.tip, 'k-', lw=2.0, label='full model (the reference)')
        for b in BASES:
            if b.figure != figure:
                continue
            r = results[case.key][b.key]
            ax.plot(r.t, r.tip, lw=1.0, label=b.label + (' (failed)' if r.failure else ''))
        peak = float(np.max(np.abs(full.tip)))
        ax.set_ylim(-1.6 * peak, 1.6 * peak)
        ax.set_title(case.label, fontsize=9)
        ax.set_xlabel('time t [s]')
        ax.set_ylabel('lateral tip displacement [m]')
        ax.grid(True, alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    labels = [lab.replace(' (failed)', '') for lab in labels]
    right = 1.0 - 3.4 / fig.get_figwidth()
    fig.legend(handles, labels, loc='center left', bbox_to_anchor=(right + 0.01, 0.5),
               fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, right, 0.96))
    save_small_png(fig, path)
    plt.close(fig)


def study(out_dir, quick=False, progress=print):
    """Run the study into ``out_dir``; return ``(rows, findings)`` (see the module docstring)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    rows = []
    strain_rows = []
    cs = cases(quick)
    for case in cs:
        runs = results[case.key] = {}

        def keep(key, label, r, ref=None, note=''):
            runs[key] = r
            write_csv(out / 'csv' / f'{case.key}__{key}.csv', r)
            if ref is not None:
                rows.append(_row(case, key, label, r.description, r, ref, note))

        progress(f'[part1] {case.label}: reference (full model, dt {REFERENCE_DT:g} s)')
        ref = run(case, dt=REFERENCE_DT)
        check = run(case, dt=2.0 * REFERENCE_DT)
        keep('reference', f'full model, reference (dt {REFERENCE_DT:g} s)', ref)
        estimate = _richardson_row(case, ref, check)
        rows.append(estimate)
        progress(f'[part1] {case.label}: full model, dt {SAMPLE_DT:g} s')
        full = run(case)
        keep('full', f"full model, dt {full.dt:g} s (the report's)", full, ref)
        progress(f'[part1] {case.label}: full model at its converged dt')
        conv, dt = _converged(case, (), ref)
        keep('full_converged', f'full model, dt {dt:g} s (converged to {_p(DT_TOL)})', conv,
             ref)
        for b in BASES:
            if b.converged and not case.converged_mesh:
                continue
            progress(f'[part1] {case.label}: {b.label}')
            if b.converged:
                finest = run(case, b.overrides, dt=DT_LADDER[-1])
                r, dt = _converged(case, b.overrides, finest)
                keep(b.key, f'{b.label}, dt {dt:g} s', r, ref,
                     f'converged in dt to {_p(DT_TOL)} (against its run at '
                     f'{DT_LADDER[-1]:g} s)')
            else:
                r = run(case, b.overrides)
                keep(b.key, b.label, r, ref)
        if case.converged_mesh:
            dt = runs['strain'].dt
            for counts in STRAIN_MODES:
                progress(f'[part1] {case.label}: strain modes {counts}, dt {dt:g} s')
                r = run(case, _strain_overrides(counts), dt=dt)
                rms, _, _, strict = compare(ref, r, case.duration)
                strain_rows.append({'case': case.key, 'bending': counts[0],
                                    'axial': counts[1], 'shear': counts[2], 'dt_s': dt,
                                    'rms_error_rel_peak': rms, 'rms_error_rel_rms': strict,
                                    'ms_per_step': r.ms_per_step, 'failure': r.failure})
    _costs(rows)
    for figure, (name, title) in FIGURES.items():
        _figure(out / name, title, cs, results, figure)
    _write_rows(out / 'part1.csv', rows)
    if strain_rows:
        _write_rows(out / 'strain_modes.csv', strain_rows)
        _strain_figure(out / STRAIN_FIGURE, cs, strain_rows)
    findings = check_findings(rows, cs)
    (out / 'part1.md').write_text(markdown(rows, findings, cs, quick, strain_rows))
    return rows, findings


def _strain_overrides(counts):
    """Return the overrides of the strain model with ``(bending, axial, shear)`` modes."""
    b, a, sh = counts
    return ('reduced.method=strain',
            f'reduced.strain_modes={{bending: {b}, axial: {a}, shear: {sh}}}')


def _write_rows(path, rows):
    with open(path, 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _converged(case, overrides, target):
    """Return ``(run, dt)``: the coarsest step of ``DT_LADDER`` within ``DT_TOL`` of ``target``.

    ``target``: the reference (full model) or the model's own run at the finest step. The
    finest step is returned if none is within (its row then shows its error).
    """
    for dt in DT_LADDER:
        if dt == target.dt:
            return target, dt
        r = run(case, overrides, dt=dt)
        if not r.failure and compare(target, r, case.duration)[3] <= DT_TOL:
            return r, dt
    return r, dt


def _richardson_row(case, ref, check):
    """Return the reference's row: its error estimated from its run at twice its step.

    Second order: the error of the reference is about a third of its difference to the
    run at twice the step.
    """
    rms, _, peak, strict = compare(ref, check, case.duration)
    row = _row(case, 'reference', f'full model, reference (dt {ref.dt:g} s)', ref.description,
               ref, ref, f'error estimated as 1/3 of its difference to the run at '
               f'{check.dt:g} s')
    row.update(rms_error_rel_peak=rms / 3.0, rms_error_rel_rms=strict / 3.0)
    return row


def _row(case, key, label, description, r, ref, note=''):
    """Return the table row of one run (errors against ``ref``, the reference)."""
    rms, t_10, peak, strict = compare(ref, r, case.duration)
    size = _size(description) if key not in ('full', 'full_converged', 'reference') else ''
    return {'case': case.key, 'case_label': case.label, 'basis': key, 'label': label,
            'size': size, 'dt_s': r.dt, 'rms_error_rel_peak': rms,
            'rms_error_rel_rms': strict, 't_error_10pct_s': t_10,
            'full_peak_m': peak, 'ms_per_step': r.ms_per_step,
            'ms_per_sim_s': r.ms_per_second, 'cost_rel_full': math.nan,
            'cost_rel_converged': math.nan, 'failure': r.failure, 'note': note,
            'description': description}


def _costs(rows):
    """Fill every row's costs per simulated second relative to the full model's rows."""
    for r in rows:
        full = _get(rows, r['case'], 'full')
        conv = _get(rows, r['case'], 'full_converged')
        r['cost_rel_full'] = r['ms_per_sim_s'] / full['ms_per_sim_s']
        r['cost_rel_converged'] = r['ms_per_sim_s'] / conv['ms_per_sim_s']


def _size(description):
    """Return the number of basis vectors named in a basis description ('' for the full)."""
    for word in description.replace('(', ' ').split():
        if word.isdigit():
            return int(word)
    return ''


FULL_ROWS = ('reference', 'full', 'full_converged')
"""The full model's rows of a case (the others are reduced models)."""


def _get(rows, case, basis):
    """Return the row of ``basis`` in ``case``."""
    return next(r for r in rows if r['case'] == case and r['basis'] == basis)


def check_findings(rows, cs):
    """Return the report's Part I findings, each with the numbers that confirm or refute it.

    Each finding is a tuple ``(text of the finding, verdict per case)`` where a verdict is
    ``(case label, holds: bool, the numbers)``. The criteria are written next to the numbers.
    """
    findings = []

    def each(text, test):
        verdicts = []
        for c in cs:
            holds, numbers = test(c.key, c.duration)
            verdicts.append((c.label, holds, numbers))
        findings.append((text, verdicts))

    def fixed(key, T):
        a, b = _get(rows, key, 'modes5'), _get(rows, key, 'modes9')
        return (a['t_error_10pct_s'] < T and b['t_error_10pct_s'] < T,
                f"10 % error reached at {_t(a['t_error_10pct_s'])} (5 modes) and "
                f"{_t(b['t_error_10pct_s'])} (9 modes) of {T:g} s "
                '(criterion: both before the end)')
    each('1. None of the fixed modal bases follows the full response for long.', fixed)

    def more(key, T):
        a, b = _get(rows, key, 'modes5'), _get(rows, key, 'modes9')
        return (b['rms_error_rel_rms'] < a['rms_error_rel_rms'],
                f"RMS error {_p(a['rms_error_rel_rms'])} (5 modes), "
                f"{_p(b['rms_error_rel_rms'])} (9 modes) (criterion: 9 below 5)")
    each('2. The more modes in the basis, the better the results.', more)

    def updated(key, T):
        c = _get(rows, key, 'modes3_updated')
        a, b = _get(rows, key, 'modes5'), _get(rows, key, 'modes9')
        best_fixed = min(a['rms_error_rel_rms'], b['rms_error_rel_rms'])
        return (c['rms_error_rel_rms'] < best_fixed and c['cost_rel_full'] > 1.0,
                f"RMS error {_p(c['rms_error_rel_rms'])} against {_p(best_fixed)} for the "
                f"best fixed basis, cost {c['cost_rel_full']:.2f} x the full model's at the "
                'same dt (criterion: more accurate than the fixed bases and dearer than the '
                'full model)')
    each('3. Updating the modes at every step is much better, but costly.', updated)

    def derivs(key, T):
        pairs = (('deriv5', 'modes5'), ('deriv9', 'modes9'))
        ratios = [_get(rows, key, d)['rms_error_rel_rms']
                  / max(_get(rows, key, m)['rms_error_rel_rms'], 1e-300) for d, m in pairs]
        return (all(0.5 < q < 2.0 for q in ratios),
                'RMS error with derivatives / with modes only, same size: '
                + ', '.join(f'{q:.2f}' for q in ratios)
                + ' (5 and 9 vectors; criterion: within a factor 2: "not improved very much",'
                ' "depends on the number of vectors rather than their nature")')
    each('4. Adding modal derivatives does not improve the results very much; what counts '
         'is the number of vectors.', derivs)

    def promising(key, T):
        reduced = [r for r in rows if r['case'] == key and r['basis'] not in FULL_ROWS]
        good = [r for r in reduced if r['rms_error_rel_rms'] < 0.01]
        paying = [r for r in good if r['cost_rel_converged'] <= 0.2]
        best = min(reduced, key=lambda r: r['rms_error_rel_rms'])
        text = (f"most accurate: {best['label']}, RMS error {_p(best['rms_error_rel_rms'])} "
                f"at {best['cost_rel_converged']:.3f} x the converged full model's cost")
        if good:
            cheap = min(good, key=lambda r: r['cost_rel_converged'])
            text += (f"; cheapest under 1 %: {cheap['label']}, "
                     f"{_p(cheap['rms_error_rel_rms'])} at {cheap['cost_rel_converged']:.3f} x")
        return (not paying, text + ' (criterion: the finding fails if some reduced model has '
                'an RMS error below 1 % of the RMS signal at a fifth of the converged full '
                "model's cost per simulated second or less)")
    each('5. Conclusion: a reduced basis technique is not very promising for this problem.',
         promising)
    return findings


def _t(value):
    """Format a time, or 'never'."""
    return 'never' if math.isinf(value) else f'{value:.2f} s'


def _p(value):
    """Format a ratio as a percentage."""
    return f'{100.0 * value:.3g} %'


def markdown(rows, findings, cs, quick, strain_rows=()):
    """Return ``part1.md``."""
    lines = ['# Part I study: reduced bases for the hub with a flexible beam', '',
             f'Scenario `{SCENARIO}` (CASES.md); lateral tip displacement in the hub frame, '
             'sampled every 0.01 s, against the reference: the full model of the same case at '
             f'dt {REFERENCE_DT:g} s. Errors: the RMS of the tip error over the run relative '
             "to the reference's peak, and relative to its RMS (the stricter, about twice "
             'the other); t(10 %): when the error first exceeds 10 % of the peak. Cost: '
             'solver time per simulated second relative to the full model at the '
             "report's dt (0.01 s, as the report's bases run) and at its own converged dt "
             f'(the coarsest of {", ".join(f"{d:g}" for d in DT_LADDER)} s within '
             f'{_p(DT_TOL)} of the reference, RMS over RMS); the strain model runs at its own '
             'converged dt, on the cases of 4 or more elements (it models the continuum '
             'rod).' + (' **Quick run (CI size): 1 s per case.**' if quick else ''), '']
    for c in cs:
        lines += [f'## {c.label}', '',
                  '| model | size | dt [s] | RMS error / peak | RMS error / RMS | t(10 %) | '
                  'ms per step | cost / full at 0.01 s | cost / converged full | note |',
                  '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
        for r in rows:
            if r['case'] != c.key:
                continue
            note = r['failure'] or r.get('note', '')
            if r['basis'] == 'reference':
                note = f"peak {r['full_peak_m']:.4g} m; " + note
            lines.append(f"| {r['label']} | {r['size']} | {r['dt_s']:g} | "
                         f"{_p(r['rms_error_rel_peak'])} | {_p(r['rms_error_rel_rms'])} | "
                         f"{_t(r['t_error_10pct_s'])} | {r['ms_per_step']:.3f} | "
                         f"{r['cost_rel_full']:.3f} | {r['cost_rel_converged']:.3f} | "
                         f'{note} |')
        lines.append('')
    if strain_rows:
        lines += ['## The strain model: convergence in the number of strain modes', '',
                  'RMS tip error over the RMS signal against the reference, each basis at the '
                  "default basis's converged dt.", '',
                  '| case | bending | axial | shear | dt [s] | RMS error / peak | '
                  'RMS error / RMS | ms per step |', '| --- | --- | --- | --- | --- | --- | '
                  '--- | --- |']
        for r in strain_rows:
            lines.append(f"| {r['case']} | {r['bending']} | {r['axial']} | {r['shear']} | "
                         f"{r['dt_s']:g} | {_p(r['rms_error_rel_peak'])} | "
                         f"{_p(r['rms_error_rel_rms'])} | {r['ms_per_step']:.3f} |")
        lines.append('')
    lines += ["## The report's findings (section 5), checked", '']
    for text, verdicts in findings:
        lines.append(f'**{text}**')
        lines.append('')
        for label, holds, numbers in verdicts:
            lines.append(f"- {label}: {'holds' if holds else '**does not hold**'}: {numbers}")
        lines.append('')
    return '\n'.join(lines) + '\n'


def read_rows(path):
    """Return the rows of a ``part1.csv`` (numbers as floats), e.g. to redo ``part1.md``."""
    numeric = ('dt_s', 'rms_error_rel_peak', 'rms_error_rel_rms', 't_error_10pct_s',
               'full_peak_m', 'ms_per_step', 'ms_per_sim_s', 'cost_rel_full',
               'cost_rel_converged')
    with open(path, newline='') as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for key in numeric:
            r[key] = float(r[key])
        r['size'] = int(r['size']) if r['size'] else ''
    return rows


def add_parser(study_subparsers):
    """Register ``study part1``."""
    p = study_subparsers.add_parser('part1', help="the seed report's Part I study (reduced "
                                    'bases, Figs. 2 and 3), the floating-frame and the '
                                    'strain-coordinate models, against a converged reference')
    p.add_argument('--out', default='study_part1', help='output folder (default %(default)s)')
    p.add_argument('--quick', action='store_true',
                   help="CI size: two cases of 1 s (the report's mesh at M0; M0/10 on 4 "
                        'elements)')
    p.set_defaults(func=study_command(
        'part1', study, 'part1.md, part1.csv, strain_modes.csv, fig2_modes.png, '
        'fig3_derivatives.png, fig4_beyond.png, fig5_strain_modes.png and csv/'))
