"""The ``modes`` sub-command: the lowest modes of a scenario's configuration, with their kinds.

``python -m flex_deploy_sim modes SCENARIO [--set KEY=VALUE ...] [--n N] [--at T] [--csv FILE]``

It prints the first N modes (default 10, rigid ones included, rigid first) of the linearised
problem (seed Part I, eq. 3.3) at t = 0, or after simulating the scenario to sim time T.
Each mode's kind (``fem.mode_kinds``: rigid, bending_in_plane, bending_out_of_plane, axial,
torsion) is the largest share of its kinetic energy; a rigid mode's share is its share in the
rigid-body motions, and its motion (in-plane for the spin about the deployment axis) is
printed next to it. CSV columns (one row per mode):

==========================  ==================================================================
column                      meaning
==========================  ==================================================================
mode                        mode number, from 1
t                           time of the configuration [s]
omega                       natural frequency [rad/s] (0 for the rigid modes)
frequency_hz                omega / (2 pi) [Hz]
kind                        the mode's kind
share                       the share of its kind (rigid: its rigid-body share)
rigid                       kinetic-energy share in the rigid-body motions
bending_in_plane            kinetic-energy share of each kind of motion (these four sum to 1)
bending_out_of_plane
axial
torsion
==========================  ==================================================================

Bad input (unknown scenario, bad ``--set``, ``--n`` < 1, ``--at`` < 0 or a time the
simulation does not reach) prints one line ``error: ...`` on stderr and exits 1, as
``simulate`` does (2 is argparse's, for a malformed command line).
"""

import csv
import math
import sys

from flex_deploy_sim.errors import FlexDeployError
from flex_deploy_sim.fem.mode_kinds import all_modes, MOTION_KINDS
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies.common import add_scenario_arguments, open_for_writing

CSV_HEADER = ('mode', 't', 'omega', 'frequency_hz', 'kind', 'share', 'rigid') + MOTION_KINDS
"""The CSV columns of ``--csv``."""

EXIT_BAD_INPUT = 1
"""Exit code for bad input (the argparse convention)."""


def compute(scenario, overrides=None, n=10, at=0.0):
    """Return ``(simulation, omega, phi, kinds)``: the ``n`` lowest modes at sim time ``at``.

    ``omega`` [rad/s] (n,), ``phi`` (n_free, n), ``kinds`` a list of ``ModeKind``
    (``fem.mode_kinds.all_modes``).

    Raises:
        ScenarioError: the scenario or an override is invalid.
        ConvergenceError: the simulation to ``at`` failed.
    """
    sim = Simulation(scenario, overrides)
    if at > 0.0:
        sim.run(until=at)
    omega, phi, kinds = all_modes(sim.model, sim.state, n)
    return sim, omega, phi, kinds


def csv_rows(t, omega, kinds):
    """Return the CSV rows (lists, ``CSV_HEADER`` order) of the modes."""
    rows = []
    for i, (w, k) in enumerate(zip(omega, kinds)):
        rows.append([i + 1, t, float(w), float(w) / (2.0 * math.pi), k.kind, k.share,
                     k.rigid_share] + [k.shares[m] for m in MOTION_KINDS])
    return rows


def format_table(sim, omega, kinds):
    """Return the printed table of the modes (str)."""
    n_rigid = sum(k.kind == 'rigid' for k in kinds)
    lines = [f'modes of {sim.scenario.name} at t = {sim.t:g} s ({sim.model.n_free} free dofs; '
             f'{len(kinds)} lowest shown, {n_rigid} rigid)',
             f'{"mode":>4}  {"omega [rad/s]":>13}  {"f [Hz]":>10}  kind']
    for i, (w, k) in enumerate(zip(omega, kinds)):
        text = f'{k.kind} {k.share:.3f}'
        if k.kind == 'rigid':
            text += f' ({k.motion} motion {k.shares[k.motion]:.3f})'
        lines.append(f'{i + 1:>4}  {w:>13.4f}  {w / (2.0 * math.pi):>10.4f}  {text}')
    return '\n'.join(lines)


def _error(message):
    """Print a one-line error on stderr; return the bad-input exit code."""
    print('error: ' + ' '.join(str(message).split()), file=sys.stderr)
    return EXIT_BAD_INPUT


def run(args):
    """Run the sub-command with parsed ``args``; return the exit code (0, or 1 on bad input)."""
    if args.n < 1:
        return _error(f'--n must be >= 1, got {args.n}')
    if not math.isfinite(args.at) or args.at < 0.0:
        return _error(f'--at must be a finite time >= 0 s, got {args.at:g}')
    try:
        sim, omega, _, kinds = compute(args.scenario, args.set, args.n, args.at)
    except FlexDeployError as exc:
        where = f' (simulating to --at {args.at:g} s)' if args.at > 0.0 else ''
        return _error(f'{exc}{where}')
    print(format_table(sim, omega, kinds))
    if len(kinds) < args.n:
        print(f'  (the model has only {len(kinds)} modes)')
    if args.csv:
        try:
            with open_for_writing(args.csv, text=True) as handle:
                writer = csv.writer(handle)
                writer.writerow(CSV_HEADER)
                for row in csv_rows(sim.t, omega, kinds):
                    writer.writerow([v if isinstance(v, (int, str)) else repr(float(v))
                                     for v in row])
        except OSError as exc:
            return _error(f'--csv {args.csv}: cannot write: {exc.strerror or exc}')
        print(f'  CSV written to {args.csv}')
    return 0


def add_parser(subparsers):
    """Register the ``modes`` sub-command on an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        'modes', help='print the lowest modes of a scenario with their kinds',
        description='Print the lowest natural frequencies and mode kinds (rigid ones '
                    'included) of a scenario at t = 0 or after simulating to --at.')
    add_scenario_arguments(p)
    p.add_argument('--n', type=int, default=10, metavar='N',
                   help='number of modes to print, rigid ones included (default 10)')
    p.add_argument('--at', type=float, default=0.0, metavar='T',
                   help='simulate to sim time T [s] first (default 0)')
    p.add_argument('--csv', metavar='FILE', help='also write the modes to FILE')
    p.set_defaults(func=run)
    return p
