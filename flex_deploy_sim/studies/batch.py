"""The ``simulate`` sub-command: run a scenario without a ROS graph, write a CSV time history.

``python -m flex_deploy_sim simulate SCENARIO [--set KEY=VALUE ...] [--csv FILE] [--quiet]``

It drives the same ``Simulation`` façade as the ROS node. CSV columns (SI units), one row
per output sample (every ``output.decimation`` steps, and t = 0):

=====================  =====================================================================
column                 meaning
=====================  =====================================================================
t                      time [s]
hub_angle              hub rotation about the deployment axis since t = 0, unwrapped [rad]
                       (relative to LVLH in orbit)
hub_rate               hub angular rate about that axis [rad/s]
hinge_<k>              prescribed relative angle of hinge k (1-based) [rad]
hinge_rate_<k>         its rate [rad/s]
hinge_torque_<k>       drive torque of hinge k's motor on the outer bar, about its axis [N m]
hinge_error            largest hinge orientation error [rad]
tip_deflection         elastic deflection of the outermost tip, hub frame [m]
tip_x, tip_y, tip_z    outermost tip position in N [m]
linear_momentum        magnitude of the total linear momentum [kg m/s]
angular_momentum       total angular momentum about the deployment axis (N) [kg m^2/s]
angular_momentum_norm  its magnitude [kg m^2/s]
kinetic_energy         [J]
strain_energy          [J]
energy                 kinetic + strain + gravity-gradient potential [J]
newton_iterations      Newton iterations of the step that produced the row
step_cuts              step halvings of that step
=====================  =====================================================================
"""

import csv
import sys
import time

import numpy as np

from flex_deploy_sim.errors import FlexDeployError
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies.common import add_scenario_arguments


def csv_header(n_hinges):
    """Return the CSV column names for a structure with ``n_hinges`` hinges."""
    cols = ['t', 'hub_angle', 'hub_rate']
    cols += [f'hinge_{k + 1}' for k in range(n_hinges)]
    cols += [f'hinge_rate_{k + 1}' for k in range(n_hinges)]
    cols += [f'hinge_torque_{k + 1}' for k in range(n_hinges)]
    cols += ['hinge_error', 'tip_deflection', 'tip_x', 'tip_y', 'tip_z', 'linear_momentum',
             'angular_momentum', 'angular_momentum_norm', 'kinetic_energy', 'strain_energy',
             'energy', 'newton_iterations', 'step_cuts']
    return cols


def csv_row(sim, obs):
    """Return one CSV row (list of numbers) of an observation."""
    axis_N = sim.model.R0[0] @ sim.model.deploy_axis_B
    tip = obs.node_positions_N[-1]
    L = obs.angular_momentum_N
    return ([obs.t, obs.hub_angle, obs.hub_rate] + list(obs.hinge_angles)
            + list(obs.hinge_rates) + list(obs.hinge_torques)
            + [obs.hinge_error, obs.tip_deflection, tip[0], tip[1], tip[2],
               float(np.linalg.norm(obs.linear_momentum_N)), float(L @ axis_N),
               float(np.linalg.norm(L)), obs.kinetic_energy, obs.strain_energy, obs.energy,
               obs.newton_iterations, obs.step_cuts])


class _Progress:
    """A progress bar on a terminal (tqdm when installed), silent otherwise."""

    def __init__(self, total, enabled):
        self.bar = None
        if enabled and sys.stderr.isatty():
            try:
                from tqdm import tqdm
                self.bar = tqdm(total=total, unit='sim s', file=sys.stderr,
                                bar_format='{l_bar}{bar}| {n:.1f}/{total:.1f} s [{elapsed}]')
            except ImportError:
                self.bar = None
        self.last = 0.0

    def update(self, t):
        if self.bar is not None:
            self.bar.update(t - self.last)
            self.last = t

    def close(self):
        if self.bar is not None:
            self.bar.close()


def run_batch(scenario, overrides=None, csv_path=None, quiet=False, out=sys.stdout,
              mcap_path=None, overwrite=False):
    """Run a scenario to its end; write the CSV (and the MCAP); return ``(simulation, rows)``.

    ``mcap_path``: record every sample to this MCAP file as ``sim_node`` would (its topics,
    stamped with sim time), through ``flex_deploy_sim.ros.outputs`` (rclpy is imported only then);
    an existing file there is kept and the run refused unless ``overwrite``.

    Raises:
        ScenarioError: the scenario or an override is invalid.
        ConvergenceError: a step failed; the rows up to the last converged step have
            been written to the CSV first.
    """
    sim = Simulation(scenario, overrides)
    header = csv_header(len(sim.model.hinges))
    rows = []
    progress = _Progress(sim.scenario.duration, not quiet)
    recording = None
    if mcap_path:
        from flex_deploy_sim.ros.outputs import BatchRecording
        recording = BatchRecording(sim, mcap_path, {'scenario_overrides': list(overrides or [])},
                                   overwrite=overwrite)
    handle = open(csv_path, 'w', newline='') if csv_path else None
    writer = csv.writer(handle) if handle else None
    if writer:
        writer.writerow(header)

    def on_sample(obs):
        row = csv_row(sim, obs)
        rows.append(row)
        if writer:
            writer.writerow([repr(float(v)) for v in row])
        if recording:
            recording.sample(obs)
        progress.update(obs.t)

    try:
        sim.run(on_sample)
    finally:
        progress.close()
        if handle:
            handle.close()
        if recording:
            recording.close()
    return sim, rows


def _summary(sim, rows, wall, csv_path):
    cols = csv_header(len(sim.model.hinges))
    data = np.array(rows, dtype=float)
    col = {c: data[:, i] for i, c in enumerate(cols)}
    n_steps = sim.state.step_index
    lines = [
        f'scenario {sim.scenario.name} ({sim.scenario.model}, {sim.scenario.solver.scheme}, '
        f'dt = {sim.dt:g} s): {n_steps} steps to t = {sim.t:g} s in {wall:.2f} s wall '
        f'({sim.t / max(wall, 1e-9):.1f}x real time)',
        f'  final hub angle {col["hub_angle"][-1]:+.6f} rad; range '
        f'[{col["hub_angle"].min():+.6f}, {col["hub_angle"].max():+.6f}] rad',
    ]
    if np.isfinite(col['tip_deflection']).any():
        k = int(np.nanargmax(np.abs(col['tip_deflection'])))
        lines.append(f'  peak |tip deflection| {col["tip_deflection"][k]:+.6g} m at '
                     f't = {col["t"][k]:g} s')
    for j in range(len(sim.model.hinges)):
        tq = col[f'hinge_torque_{j + 1}']
        lines.append(f'  hinge {j + 1}: final angle {col[f"hinge_{j + 1}"][-1]:.6f} rad, '
                     f'peak |torque| {np.abs(tq).max():.6g} N m')
    lines.append(f'  largest hinge error {col["hinge_error"].max():.3g} rad; Newton iterations '
                 f'per sample mean {col["newton_iterations"][1:].mean():.2f}' if len(rows) > 1
                 else '')
    if csv_path:
        lines.append(f'  CSV written to {csv_path}')
    return '\n'.join(line for line in lines if line)


def _cmd_simulate(args):
    t0 = time.perf_counter()
    try:
        sim, rows = run_batch(args.scenario, args.set, args.csv, args.quiet,
                              mcap_path=args.mcap, overwrite=args.overwrite)
    except FlexDeployError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    if not args.quiet:
        print(_summary(sim, rows, time.perf_counter() - t0, args.csv))
    return 0


def add_parser(subparsers):
    """Register the ``simulate`` sub-command on an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        'simulate', help='run a scenario without ROS and write a CSV time history',
        description='Run a scenario file or bundled scenario to its end.')
    add_scenario_arguments(p, 'override a scenario key by its dotted path, e.g. model=rigid or '
                              'solver.dt=0.05 (repeatable)')
    p.add_argument('--csv', metavar='FILE', help='write the time history to FILE')
    p.add_argument('--mcap', metavar='FILE',
                   help='also record the run to FILE (MCAP, the topics of sim_node); an '
                        'existing FILE is kept and the run refused, unless --overwrite')
    p.add_argument('--overwrite', action='store_true',
                   help='let --mcap replace an existing recording')
    p.add_argument('--quiet', action='store_true', help='no progress bar and no summary')
    p.set_defaults(func=_cmd_simulate)
    return p
