"""``study hold``: the hub torque that holds the attitude during a deployment, elastic or rigid.

The GNC question of a deployment: what torque must the attitude control system give to hold
the hub while the bars unfold, and do the bars ring under that controller? The study runs
the scenario (default: the node's, ``case1_2bar_L1_iratio5``) four times, elastic and rigid
bars, open loop and held by the ``attitude_hold`` control law (``ros.attitude_hold.
AttitudeHold``, PD by default), and writes ``hold.md`` (the table), ``hold.csv`` (the time
series) and ``hold.png``.

The loop is closed exactly as the node closes it through DDS in lockstep
(``wrench_lockstep``): the torque computed from the sample at ``t_k`` acts, held, over the
step from ``t_k`` to ``t_k + dt`` (one sample of delay: its effect shows first in the sample
at ``t_k + dt``). The torque is in the hub frame B about the hinge axis, from the attitude
relative to the world frame (N; the orbit frame O in orbit).

A refinement check reruns the held elastic case at half the step and twice the elements per
bar and reports how much the peak and RMS torque moved: the stated numbers carry that much
discretisation error.
"""

import csv
import dataclasses
from pathlib import Path

import numpy as np

from flex_deploy_sim.fem.dynamics import HubWrench
from flex_deploy_sim.fem.rotations import dcm_from_quat, quat_from_dcm
from flex_deploy_sim.ros.attitude_hold import AttitudeHold, PARAMETERS
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies.common import panel_grid, save_small_png, study_command

SCENARIO = 'case1_2bar_L1_iratio5'
KP = PARAMETERS['kp'][0]
KD = PARAMETERS['kd'][0]


def world_attitude(obs, mean_motion=0.0):
    """Return ``(quat_WB [x, y, z, w], omega_BW_B [rad/s])`` of an observation.

    W is N, or the orbit frame O in orbit (``dcm_NO = Rz(n t)``), as the node publishes it.
    """
    if not mean_motion:
        return np.asarray(obs.hub_quat_NB), np.asarray(obs.omega_BN_B)
    c, s = np.cos(mean_motion * obs.t), np.sin(mean_motion * obs.t)
    dcm_ON = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    dcm_NB = dcm_from_quat(obs.hub_quat_NB)
    omega_BO_B = np.asarray(obs.omega_BN_B) - dcm_NB.T @ np.array([0.0, 0.0, mean_motion])
    return quat_from_dcm(dcm_ON @ dcm_NB), omega_BO_B


def run(scenario=SCENARIO, overrides=(), law=None):
    """Run ``scenario`` open loop (``law`` None) or held by ``law``; return the time series.

    Returns a dict of arrays over the samples (every solver step): ``t`` [s], ``hub_angle``
    [rad], ``torque_z`` [N m] (the torque about the hub's z axis acting over the step that
    ends at ``t``; 0 at t = 0), ``tip_deflection`` [m], ``hinge_torque`` [N m] (hinge 1).
    """
    sim = Simulation(scenario, list(overrides))
    orbit = sim.scenario.orbit
    n = orbit.mean_motion if orbit is not None else 0.0
    obs = sim.observe()
    rows = [(obs.t, obs.hub_angle, 0.0, obs.tip_deflection, obs.hinge_torques[0])]
    while not sim.finished:
        tau_B = np.zeros(3)
        if law is not None:
            tau_B = law.update(obs.t, *world_attitude(obs, n))
            sim.set_inputs(dataclasses.replace(
                sim.inputs, hub_wrench=HubWrench('B', (0.0, 0.0, 0.0), tuple(tau_B))))
        obs = sim.step()
        rows.append((obs.t, obs.hub_angle, tau_B[2], obs.tip_deflection,
                     obs.hinge_torques[0]))
    data = np.array(rows, dtype=float)
    keys = ('t', 'hub_angle', 'torque_z', 'tip_deflection', 'hinge_torque')
    return {k: data[:, i] for i, k in enumerate(keys)}


def summary(series):
    """Return the figures of one run: peak |hub angle|, peak and RMS torque, peak deflection."""
    tau = series['torque_z'][1:]
    return {'peak_hub_angle': float(np.abs(series['hub_angle']).max()),
            'peak_torque': float(np.abs(tau).max()) if tau.size else 0.0,
            'rms_torque': float(np.sqrt(np.mean(tau ** 2))) if tau.size else 0.0,
            'peak_tip_deflection': float(np.nanmax(np.abs(series['tip_deflection']))),
            'peak_hinge_torque': float(np.abs(series['hinge_torque']).max())}


def _overrides(quick):
    if quick:
        return ['solver.dt=0.2', 'bars.0.elements=2', 'bars.1.elements=2']
    return []


def study(out, quick=False, scenario=SCENARIO, kp=KP, kd=KD):
    """Run the study into the folder ``out``; return the summaries ``{(model, loop): dict}``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base = _overrides(quick)
    runs, sums = {}, {}
    for model in ('elastic', 'rigid'):
        for loop in ('open', 'held'):
            law = AttitudeHold(kp, kd) if loop == 'held' else None
            runs[model, loop] = run(scenario, base + [f'model={model}'], law)
            sums[model, loop] = summary(runs[model, loop])
    sim = Simulation(scenario, base)
    dt = sim.dt
    fine = [f'solver.dt={dt / 2!r}']
    fine += [f'bars.{k}.elements={2 * b.n_elements}' for k, b in enumerate(sim.scenario.bars)]
    refined = summary(run(scenario, base + fine + ['model=elastic'], AttitudeHold(kp, kd)))
    _write_csv(out / 'hold.csv', runs)
    _write_md(out / 'hold.md', scenario, sim, quick, kp, kd, sums, refined)
    _figure(out / 'hold.png', runs)
    return sums, refined


def _write_csv(path, runs):
    keys = ('hub_angle', 'torque_z', 'tip_deflection', 'hinge_torque')
    cols = ['t'] + [f'{k}_{model}_{loop}' for (model, loop) in runs for k in keys]
    t = runs['elastic', 'open']['t']
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(cols)
        for i in range(t.size):
            w.writerow([repr(float(t[i]))] + [repr(float(runs[r][k][i]))
                                              for r in runs for k in keys])


def _write_md(path, scenario, sim, quick, kp, kd, sums, refined):
    el, ri = sums['elastic', 'held'], sums['rigid', 'held']
    lines = [
        '# Holding the hub during the deployment (`study hold`)', '',
        f'Scenario `{scenario}` ({"quick: " if quick else ""}dt = {sim.dt:g} s, '
        f'{", ".join(str(b.n_elements) for b in sim.scenario.bars)} elements per bar), '
        f'PD attitude hold kp = {kp:g} N m/rad, kd = {kd:g} N m s/rad, no torque limit, '
        'one sample of delay (the torque from the sample at t_k acts over the next step).', '',
        '| bars | loop | peak abs hub angle [rad] | peak abs torque [N m] | RMS torque [N m] '
        '| peak abs tip deflection [m] | peak abs hinge torque [N m] |',
        '| --- | --- | --- | --- | --- | --- | --- |']
    for (model, loop), s in sums.items():
        lines.append(f'| {model} | {loop} | {s["peak_hub_angle"]:.4g} | {s["peak_torque"]:.4g} '
                     f'| {s["rms_torque"]:.4g} | {s["peak_tip_deflection"]:.4g} '
                     f'| {s["peak_hinge_torque"]:.4g} |')
    ratio_el = sums['elastic', 'open']['peak_hub_angle'] / el['peak_hub_angle']
    ratio_ri = sums['rigid', 'open']['peak_hub_angle'] / ri['peak_hub_angle']
    d_peak = refined['peak_torque'] / el['peak_torque'] - 1.0
    d_rms = refined['rms_torque'] / el['rms_torque'] - 1.0
    lines += [
        '',
        f'- The controller holds the hub within {el["peak_hub_angle"]:.3g} rad (elastic) and '
        f'{ri["peak_hub_angle"]:.3g} rad (rigid): {ratio_el:.0f} and {ratio_ri:.0f} times '
        'less than the open-loop excursion.',
        f'- Elastic bars need {el["peak_torque"] / ri["peak_torque"]:.2f} times the peak and '
        f'{el["rms_torque"] / ri["rms_torque"]:.2f} times the RMS torque of rigid bars.',
        f'- Refinement (dt / 2, twice the elements): the held elastic peak torque moves by '
        f'{100 * d_peak:+.2f} %, the RMS by {100 * d_rms:+.2f} %.', '']
    Path(path).write_text('\n'.join(lines))


def _figure(path, runs):
    plt, fig, axes = panel_grid(5, (4.6, 2.6), (0.4, 0.6))
    colours = {('elastic', 'open'): 'C0', ('elastic', 'held'): 'C1',
               ('rigid', 'open'): 'C2', ('rigid', 'held'): 'C3'}
    panels = (('hub_angle', 'hub angle [rad]', None, 1.0),
              ('hub_angle', 'held hub angle [mrad]', 'held', 1e3),
              ('torque_z', 'hub torque [N m]', 'held', 1.0),
              ('tip_deflection', 'tip deflection [m]', None, 1.0),
              ('hinge_torque', 'hinge torque [N m]', None, 1.0))
    for ax, (key, label, only, scale) in zip(axes.flat, panels):
        for (model, loop), series in runs.items():
            if only is not None and loop != only:
                continue
            ax.plot(series['t'], scale * series[key], lw=1.0, color=colours[model, loop],
                    ls='-' if model == 'elastic' else '--', label=f'{model}, {loop}')
        ax.set_xlabel('t [s]')
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
    axes.flat[0].legend(fontsize=7)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    fig.suptitle('Attitude hold during the deployment (study hold)', fontsize=10)
    fig.tight_layout()
    save_small_png(fig, path)
    plt.close(fig)


def add_parser(study_subparsers):
    """Register ``study hold``."""
    p = study_subparsers.add_parser('hold', help='the hub torque that holds the attitude '
                                    'during the deployment, elastic against rigid bars')
    p.add_argument('--out', default='study_hold', help='output folder (default %(default)s)')
    p.add_argument('--quick', action='store_true',
                   help='CI size: 2 elements per bar and dt = 0.2 s')
    p.set_defaults(func=study_command('hold', study, 'hold.md, hold.csv and hold.png'))
