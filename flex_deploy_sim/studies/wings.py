"""``study wings``: two solar-array wings, one of them late: how far the hub turns.

The first question a GNC engineer asks of a spacecraft with two wings: if one wing deploys
late, how far does the hub turn, what do the two hinge motors need, and what torque holds
the attitude? The study runs ``wings_symmetric`` (two mirror-image Case 1 wings) with wing
B's schedule (``bars[3]``) delayed:

- symmetric against 10 s late, elastic against rigid bars: hub angle, both hinge torques,
  the wings' tip deflections (``wings.csv``, ``wings.png``);
- the peak hub excursion as a function of the delay, 0 to 20 s, elastic and rigid bars,
  with the rigid closed form (``closed_form.tree_hub_angle_history``, zero angular momentum)
  beside them;
- what an attitude-hold controller needs (the ``attitude_hold`` PD law, closed as
  ``study hold`` closes it): peak and RMS hub torque, symmetric and late;
- a refinement check: the late elastic case at half the step and twice the elements.

``wings.md`` holds the table and the headline numbers.
"""

import csv
import dataclasses
from pathlib import Path

import numpy as np

from flex_deploy_sim.fem.dynamics import HubWrench
from flex_deploy_sim.ros.attitude_hold import AttitudeHold, PARAMETERS
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies import closed_form
from flex_deploy_sim.studies.common import panel_grid, save_small_png, study_command
from flex_deploy_sim.studies.hold import world_attitude

SCENARIO = 'wings_symmetric'
LATE_BAR = 3
"""Wing B's outer bar (``bar4``): its hinge schedule is the one delayed."""
DELAYS = (0.0, 2.5, 5.0, 7.5, 10.0, 12.5, 15.0, 17.5, 20.0)
QUICK_DELAYS = (0.0, 10.0, 20.0)
LATE = 10.0


def delay_overrides(delay):
    """Return the overrides that start wing B's deployment ``delay`` [s] late."""
    return [f'bars[{LATE_BAR}].connection.schedule.start={float(delay)!r}']


def run(overrides, law=None, scenario=SCENARIO):
    """Run the wings, open loop (``law`` None) or held by ``law``; return the time series.

    A dict of arrays over the steps: ``t`` [s], ``hub_angle`` [rad], ``torque_z`` [N m]
    (the hold torque acting over the step ending at ``t``), ``hinge_a``, ``hinge_b`` [N m]
    (the two wings' hinge torques), ``tip_a``, ``tip_b`` [m] (the outer tips' deflections),
    and ``scenario``.
    """
    sim = Simulation(scenario, list(overrides))
    obs = sim.observe()
    rows = []

    def row(o, tau):
        rows.append((o.t, o.hub_angle, tau, o.hinge_torques[0], o.hinge_torques[1],
                     o.tip_deflections[1], o.tip_deflections[3]))
    row(obs, 0.0)
    while not sim.finished:
        tau_B = np.zeros(3)
        if law is not None:
            tau_B = law.update(obs.t, *world_attitude(obs))
            sim.set_inputs(dataclasses.replace(
                sim.inputs, hub_wrench=HubWrench('B', (0.0, 0.0, 0.0), tuple(tau_B))))
        obs = sim.step()
        row(obs, tau_B[2])
    data = np.array(rows, dtype=float)
    keys = ('t', 'hub_angle', 'torque_z', 'hinge_a', 'hinge_b', 'tip_a', 'tip_b')
    out = {k: data[:, i] for i, k in enumerate(keys)}
    out['scenario'] = sim.scenario
    return out


def peaks(series):
    """Return the figures of one run (peak magnitudes; hold torque peak and RMS)."""
    tau = series['torque_z'][1:]
    return {'hub': float(np.abs(series['hub_angle']).max()),
            'final_hub': float(series['hub_angle'][-1]),
            'hinge_a': float(np.abs(series['hinge_a']).max()),
            'hinge_b': float(np.abs(series['hinge_b']).max()),
            'tip_a': float(np.nanmax(np.abs(series['tip_a']))),
            'tip_b': float(np.nanmax(np.abs(series['tip_b']))),
            'hold_peak': float(np.abs(tau).max()) if tau.size else 0.0,
            'hold_rms': float(np.sqrt(np.mean(tau ** 2))) if tau.size else 0.0}


def _base(quick):
    if quick:
        return ['solver.dt=0.2'] + [f'bars[{k}].elements=2' for k in range(4)]
    return []


def study(out, quick=False):
    """Run the study into the folder ``out``; return its numbers (a dict)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base = _base(quick)
    kp, kd = PARAMETERS['kp'][0], PARAMETERS['kd'][0]
    runs = {}
    for model in ('elastic', 'rigid'):
        for case, delay in (('symmetric', 0.0), ('late', LATE)):
            runs[model, case] = run(base + [f'model={model}'] + delay_overrides(delay))
    held = {(model, case): run(base + [f'model={model}'] + delay_overrides(delay),
                               AttitudeHold(kp, kd))
            for model in ('elastic', 'rigid')
            for case, delay in (('symmetric', 0.0), ('late', LATE))}
    delays = QUICK_DELAYS if quick else DELAYS
    sweep = []
    for delay in delays:
        el = peaks(run(base + delay_overrides(delay)))['hub']
        rigid = run(base + ['model=rigid'] + delay_overrides(delay))
        cf = closed_form.tree_hub_angle_history(rigid['scenario'], rigid['t'])
        sweep.append((delay, el, peaks(rigid)['hub'], float(np.abs(cf).max())))
    sc = runs['elastic', 'late']['scenario']
    dt = sc.solver.dt
    fine = [f'solver.dt={dt / 2!r}'] + [f'bars[{k}].elements={2 * b.n_elements}'
                                        for k, b in enumerate(sc.bars)]
    refined = peaks(run(base + fine + delay_overrides(LATE)))
    result = {'runs': {k: peaks(v) for k, v in runs.items()},
              'held': {k: peaks(v) for k, v in held.items()},
              'sweep': sweep, 'refined': refined, 'dt': dt,
              'elements': [b.n_elements for b in sc.bars], 'kp': kp, 'kd': kd}
    _write_csv(out / 'wings.csv', runs, held)
    _write_md(out / 'wings.md', result, quick)
    _figure(out / 'wings.png', runs, held, sweep)
    return result


def _write_csv(path, runs, held):
    keys = ('hub_angle', 'hinge_a', 'hinge_b', 'tip_a', 'tip_b')
    series = {f'{m}_{c}': r for (m, c), r in runs.items()}
    series.update({f'held_{m}_{c}': r for (m, c), r in held.items()})
    cols = ['t'] + [f'{k}_{name}' for name in series for k in keys]
    cols += [f'torque_z_held_{m}_{c}' for (m, c) in held]
    t = runs['elastic', 'symmetric']['t']
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(cols)
        for i in range(t.size):
            w.writerow([repr(float(t[i]))]
                       + [repr(float(r[k][i])) for r in series.values() for k in keys]
                       + [repr(float(held[c]['torque_z'][i])) for c in held])


def _write_md(path, result, quick):
    r, h = result['runs'], result['held']
    el_late, ri_late = r['elastic', 'late'], r['rigid', 'late']
    refined = result['refined']
    lines = [
        '# Two wings, one late (`study wings`)', '',
        f'Scenario `{SCENARIO}` ({"quick: " if quick else ""}dt = {result["dt"]:g} s, '
        f'{", ".join(str(n) for n in result["elements"])} elements per bar), wing B '
        f'(`bars[{LATE_BAR}]`) delayed by the time given; hub centre fixed, rotation free, '
        'zero momentum at t = 0. Hinge A is `bar2_hinge` (wing A), B `bar4_hinge`.', '',
        '| bars | wing B | peak abs hub angle [rad] | final hub angle [rad] '
        '| peak abs hinge torque A [N m] | B [N m] | peak abs tip deflection A [m] '
        '| B [m] |', '| --- | --- | --- | --- | --- | --- | --- | --- |']
    for (model, case), s in r.items():
        lines.append(f'| {model} | {"on time" if case == "symmetric" else f"{LATE:g} s late"} '
                     f'| {s["hub"]:.4g} | {s["final_hub"]:.4g} | {s["hinge_a"]:.4g} '
                     f'| {s["hinge_b"]:.4g} | {s["tip_a"]:.4g} | {s["tip_b"]:.4g} |')
    lines += ['', '## Peak hub excursion against the delay', '',
              '| delay [s] | elastic [rad] | rigid [rad] | rigid closed form [rad] |',
              '| --- | --- | --- | --- |']
    for delay, el, ri, cf in result['sweep']:
        lines.append(f'| {delay:g} | {el:.4g} | {ri:.4g} | {cf:.4g} |')
    lines += ['', '## Holding the hub', '',
              f'PD attitude hold (`attitude_hold`: kp = {result["kp"]:g} N m/rad, kd = '
              f'{result["kd"]:g} N m s/rad, one sample of delay, no torque limit):', '',
              '| bars | wing B | peak abs hub angle [rad] | peak abs hold torque [N m] '
              '| RMS hold torque [N m] |', '| --- | --- | --- | --- | --- |']
    for (model, case), s in h.items():
        lines.append(f'| {model} | {"on time" if case == "symmetric" else f"{LATE:g} s late"} '
                     f'| {s["hub"]:.4g} | {s["hold_peak"]:.4g} | {s["hold_rms"]:.4g} |')
    d_hub = refined['hub'] / el_late['hub'] - 1.0
    d_hinge = refined['hinge_a'] / el_late['hinge_a'] - 1.0
    lines += [
        '',
        f'- Wing B {LATE:g} s late turns the hub by up to {el_late["hub"]:.4g} rad with '
        f'elastic bars, {ri_late["hub"]:.4g} rad with rigid bars; on time, '
        f'{r["elastic", "symmetric"]["hub"]:.2g} rad (round-off: the wings are mirror '
        'images).',
        f'- Holding the hub against the late wing takes '
        f'{h["elastic", "late"]["hold_peak"]:.4g} N m at peak '
        f'({h["elastic", "late"]["hold_rms"]:.4g} N m RMS) with elastic bars, '
        f'{h["rigid", "late"]["hold_peak"]:.4g} N m ({h["rigid", "late"]["hold_rms"]:.4g} N m '
        f'RMS) with rigid bars; against wings on time '
        f'{h["elastic", "symmetric"]["hold_peak"]:.3g} N m (round-off).',
        f'- Rigid bars against the closed form (zero momentum, rigid rods): the peak hub '
        f'angle agrees to {max(abs(ri - cf) for _, _, ri, cf in result["sweep"]):.2g} rad '
        'over the delays.',
        f'- Refinement (dt / 2, twice the elements), late elastic case: the peak hub angle '
        f'moves by {100 * d_hub:+.4f} %, the peak hinge torque A by {100 * d_hinge:+.4f} %.',
        '']
    Path(path).write_text('\n'.join(lines))


def _figure(path, runs, held, sweep):
    plt, fig, axes = panel_grid(6, (4.6, 2.6), (0.4, 0.6))
    colours = {('elastic', 'symmetric'): 'C0', ('elastic', 'late'): 'C1',
               ('rigid', 'symmetric'): 'C2', ('rigid', 'late'): 'C3'}
    panels = (('hub_angle', 'hub angle [rad]'), ('hinge_a', 'hinge torque A [N m]'),
              ('hinge_b', 'hinge torque B [N m]'), ('tip_b', 'tip deflection B [m]'))
    for ax, (key, label) in zip(axes.flat, panels):
        for (model, case), series in runs.items():
            ax.plot(series['t'], series[key], lw=1.0, color=colours[model, case],
                    ls='-' if model == 'elastic' else '--',
                    label=f'{model}, {"on time" if case == "symmetric" else "B late"}')
        ax.set_xlabel('t [s]')
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
    axes.flat[0].legend(fontsize=7)
    ax = axes.flat[4]
    d = np.array(sweep)
    ax.plot(d[:, 0], d[:, 1], 'o-', lw=1.0, label='elastic')
    ax.plot(d[:, 0], d[:, 2], 's--', lw=1.0, label='rigid')
    ax.plot(d[:, 0], d[:, 3], 'k:', lw=1.0, label='rigid, closed form')
    ax.set_xlabel('wing B delay [s]')
    ax.set_ylabel('peak abs hub angle [rad]')
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    ax = axes.flat[5]
    for (model, case), series in held.items():
        ax.plot(series['t'], series['torque_z'], lw=1.0, color=colours[model, case],
                ls='-' if model == 'elastic' else '--',
                label=f'{model}, {"on time" if case == "symmetric" else "B late"}')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('hold torque [N m]')
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    fig.suptitle('Two wings, one late (study wings)', fontsize=10)
    fig.tight_layout()
    save_small_png(fig, path)
    plt.close(fig)


def add_parser(study_subparsers):
    """Register ``study wings``."""
    p = study_subparsers.add_parser('wings', help='two wings, one late: the hub excursion '
                                    'against the delay, hinge and hold torques')
    p.add_argument('--out', default='study_wings', help='output folder (default %(default)s)')
    p.add_argument('--quick', action='store_true',
                   help='CI size: 2 elements per bar, dt = 0.2 s, delays 0, 10 and 20 s')
    p.set_defaults(func=study_command('wings', study, 'wings.md, wings.csv and wings.png'))
