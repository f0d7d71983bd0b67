"""``study springs``: a spring-deployed, latched arm: does it deploy, when, how hard.

The questions a deployment engineer asks of a spring-driven hinge (``spring_latch``: the
Part II Case 1 arm, its elbow hinge driven by a preloaded torsion spring and a damper,
locked by a latch at pi), for spring stiffnesses and dampers around the bundled one,
elastic against rigid bars:

- does it latch (or stall short of the latch), and when: the deployment time and the
  relative rate at latching;
- the latch-up load: the peak hinge torque after the latch, and the peak bending moment
  at the root of the inner bar (at the hub; elastic bars only: the rigid model has none);
- the energy the latch's plastic impact takes;
- the hub's final angle.

``springs.csv`` holds one row per run, ``springs.md`` the table and the headline numbers,
``springs.png`` the deployment time and the latch rate against the stiffness, one curve per
damper, elastic and rigid, and the hinge angle of the bundled case over time.
"""

import csv
from pathlib import Path

import numpy as np

from flex_deploy_sim.fem.observables import energies
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies.common import panel_grid, save_small_png, study_command

SCENARIO = 'spring_latch'
STIFFNESSES = (500.0, 600.0, 700.0, 850.0, 1000.0)
DAMPERS = (4000.0, 8000.0, 16000.0)
QUICK_STIFFNESSES = (600.0, 1000.0)
QUICK_DAMPERS = (8000.0,)
MODELS = ('elastic', 'rigid')
COLUMNS = ('model', 'stiffness', 'damping', 'latched', 'latch_time', 'latch_rate',
           'impact_loss', 'peak_latched_torque', 'peak_root_moment', 'final_hinge_angle',
           'final_hub_angle', 'hub_swing_after_latch', 'energy_closure')


def _drive(k, c):
    return [f'bars[1].connection.drive.stiffness={k!r}',
            f'bars[1].connection.drive.damping={c!r}']


def root_moment(sim):
    """Return the bending moment [N m] about z at the root of bar 0 (its first Gauss point).

    ``EI_z`` times the curvature ``K_z`` of the first element's first Gauss point; 0 for the
    rigid model.
    """
    strains = sim.state.strains
    if strains is None:
        return 0.0
    return float(sim.model.ref.C_M[0][2] * strains.K[0, 0, 2])


def run(overrides):
    """Run ``spring_latch`` with ``overrides``; return its row (a dict) and the series."""
    sim = Simulation(SCENARIO, list(overrides))
    o = sim.observe()
    t, angle, hub = [o.t], [o.hinge_angles[0]], [o.hub_angle]
    peak_root = 0.0
    while not sim.finished:
        sim.advance()
        o = sim.observe()
        t.append(o.t)
        angle.append(o.hinge_angles[0])
        hub.append(o.hub_angle)
        peak_root = max(peak_root, abs(root_moment(sim)))
    hs = sim.state.hinges
    ev = hs.events[0] if hs.events else None
    drive = sim.model.hinges[0].drive
    released = drive.potential(angle[0]) - drive.potential(angle[-1])
    ke, se, _ = energies(sim.model, sim.state)
    closure = (released - float(hs.dissipated[0]) - float(hs.impact_loss[0]) - ke - se) \
        / released
    after = np.array(hub)[np.array(t) >= ev.t] if ev else np.zeros(1)
    row = dict(model=sim.scenario.model, stiffness=sim.model.hinges[0].drive.stiffness,
               damping=sim.model.hinges[0].drive.damping, latched=ev is not None,
               latch_time=ev.t if ev else float('nan'), latch_rate=ev.rate if ev else 0.0,
               impact_loss=ev.energy_lost if ev else 0.0,
               peak_latched_torque=float(hs.peak_latched[0]), peak_root_moment=peak_root,
               final_hinge_angle=float(o.hinge_angles[0]), final_hub_angle=float(o.hub_angle),
               hub_swing_after_latch=0.5 * float(after.max() - after.min()),
               energy_closure=closure)
    return row, {'t': np.array(t), 'angle': np.array(angle), 'hub': np.array(hub)}


def study(out, quick=False):
    """Run the study into the folder ``out``; return its rows (a list of dicts)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base = (['solver.dt=0.2', 'bars[0].elements=2', 'bars[1].elements=2'] if quick else [])
    ks = QUICK_STIFFNESSES if quick else STIFFNESSES
    cs = QUICK_DAMPERS if quick else DAMPERS
    rows, series = [], {}
    for model in MODELS:
        for c in cs:
            for k in ks:
                row, s = run(base + [f'model={model}'] + _drive(k, c))
                rows.append(row)
                series[model, k, c] = s
    _write_csv(out / 'springs.csv', rows)
    _write_md(out / 'springs.md', rows, base)
    _figure(out / 'springs.png', rows, series, ks, cs)
    return rows


def _write_csv(path, rows):
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([r[c] for c in COLUMNS])


def _write_md(path, rows, base):
    lines = ['# study springs', '',
             f'`{SCENARIO}` (the Case 1 arm, spring-deployed, latched at pi), '
             f'{"overrides " + " ".join(base) if base else "as bundled"}; stiffness k '
             '[N m/rad] and damper c [N m s/rad] of the elbow hinge varied, the free angle '
             '4 rad. Latch time [s], rate at latching [rad/s], the energy the latch takes '
             '[J], the peak hinge torque after the latch [N m], the peak bending moment at '
             "the inner bar's root [N m] (elastic only), the final hub angle [rad] and half "
             'the range the hub swings through after the latch [rad]. The elastic latch '
             "stops the outer bar's root section only: the bars' kinetic energy is not "
             'taken by the impact but rings on in the structure (no structural damping is '
             'modelled), which the latch-up load and the hub swing show. Energy closure: '
             "the spring's released energy less the damper's work, the latch's loss and the "
             'kinetic and strain energy left at the end, over the released energy (the '
             "scheme's own dissipation; rigid bars: its O(dt^2) error).", '',
             '| model | k | c | latched | t_latch | rate | impact loss | peak torque after '
             '| peak root moment | hub angle | hub swing | energy closure |',
             '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for r in rows:
        lines.append(f'| {r["model"]} | {r["stiffness"]:g} | {r["damping"]:g} | '
                     f'{"yes" if r["latched"] else "no (stalls)"} | {r["latch_time"]:.2f} | '
                     f'{r["latch_rate"]:.4f} | {r["impact_loss"]:.4g} | '
                     f'{r["peak_latched_torque"]:.4g} | {r["peak_root_moment"]:.4g} | '
                     f'{r["final_hub_angle"]:+.4f} | {r["hub_swing_after_latch"]:.4f} | '
                     f'{r["energy_closure"]:+.2e} |')
    lines.append('')
    open(path, 'w').write('\n'.join(lines))


def _figure(path, rows, series, ks, cs):
    plt, fig, axes = panel_grid(4, (4.6, 2.6), (0.4, 0.6))
    panels = (('latch_time', 'latch time [s]'), ('latch_rate', 'rate at latching [rad/s]'),
              ('final_hub_angle', 'final hub angle [rad]'))
    for ax, (key, label) in zip(axes.flat, panels):
        for i, c in enumerate(cs):
            for model in MODELS:
                pts = [(r['stiffness'], r[key]) for r in rows
                       if r['model'] == model and r['damping'] == c]
                x, y = zip(*pts)
                ax.plot(x, y, 'o-' if model == 'elastic' else 's--', color=f'C{i}', lw=1.0,
                        label=f'{model}, c = {c:g}')
        ax.set_xlabel('spring stiffness k [N m/rad]')
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
    axes.flat[0].legend(fontsize=6)
    ax = axes.flat[3]
    k0, c0 = ks[len(ks) // 2], cs[len(cs) // 2]
    for model in MODELS:
        s = series[model, k0, c0]
        ax.plot(s['t'], s['angle'], '-' if model == 'elastic' else '--', lw=1.0,
                label=f'{model}, k = {k0:g}, c = {c0:g}')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('hinge angle [rad]')
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    fig.suptitle('A spring-deployed, latched arm (study springs)', fontsize=10)
    fig.tight_layout()
    save_small_png(fig, path)
    plt.close(fig)


def add_parser(study_subparsers):
    """Register ``study springs``."""
    p = study_subparsers.add_parser('springs', help='a spring-deployed, latched arm: latch '
                                    'time and rate, latch-up load and hub angle against the '
                                    'spring and damper')
    p.add_argument('--out', default='study_springs', help='output folder (default %(default)s)')
    p.add_argument('--quick', action='store_true',
                   help='CI size: 2 elements per bar, dt = 0.2 s, 2 springs, 1 damper')
    p.set_defaults(func=study_command('springs', study,
                                      'springs.md, springs.csv and springs.png'))
