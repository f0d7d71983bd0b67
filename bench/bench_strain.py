"""Benchmark: the strain-coordinate reduced model against the full model on part1_hub_beam.

Both run ``--duration`` seconds of part1_hub_beam on ``--elements`` (16) elements, in the
same process, alternating, ``--repeat`` times each: the full model (compiled, the
scenario's trapezoidal rule) at ``--full-dt`` (0.000625 s: the step that converges it to
0.1 % of the RMS tip signal at M0, study part1) and the strain model (default basis, 6
bending + 2 axial + 4 shear strain modes, Yoshida's fourth-order composition) at
``--strain-dt`` (0.005 s: converged to 0.1 % against its own run at 0.000625 s), and the
strain model's second-order midpoint rule at the full model's step (the like-for-like per
step). Reported per model: ms per step of ``Simulation.advance`` (the whole step the node
and the batch command take: the solver, the output node arrays, the checks), the best of
the repeats in CPU time (``time.process_time``: the machine is shared), ms per simulated
second, and the ratios to the full model's in the same run. Prints a Markdown table.

    .venv/bin/python bench/bench_strain.py [--duration 2] [--repeat 5] [--elements 16]
        [--moment 1e6] [--full-dt 0.000625] [--strain-dt 0.005]
"""

import argparse
import time

from flex_deploy_sim.simulation import Simulation


def _overrides(args, dt, extra=()):
    return [f'loads.0.moment=[0.0, 0.0, {args.moment!r}]', f'bars.0.elements={args.elements}',
            f'duration={args.duration!r}', f'solver.dt={dt!r}'] + list(extra)


def _time(sim):
    """Run ``sim`` from its initial state to its end; return CPU seconds and steps."""
    sim.reset()
    spent = 0.0
    n = 0
    while not sim.finished:
        c = time.process_time()
        sim.advance()
        spent += time.process_time() - c
        n += 1
    return spent, n


def main(argv=None):
    """Run the benchmark; print the table."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--duration', type=float, default=2.0)
    p.add_argument('--repeat', type=int, default=5)
    p.add_argument('--elements', type=int, default=16)
    p.add_argument('--moment', type=float, default=1.0e6)
    p.add_argument('--full-dt', type=float, default=0.000625)
    p.add_argument('--strain-dt', type=float, default=0.005)
    args = p.parse_args(argv)
    models = {
        'full model': Simulation('part1_hub_beam', _overrides(args, args.full_dt)),
        'strain, yoshida4': Simulation('part1_hub_beam', _overrides(
            args, args.strain_dt, ['reduced.method=strain'])),
        'strain, midpoint': Simulation('part1_hub_beam', _overrides(
            args, args.full_dt, ['reduced.method=strain', 'reduced.integrator=midpoint'])),
    }
    for sim in models.values():
        sim.advance()                  # compilation outside the timing
    best = {}
    for _ in range(args.repeat):
        for name, sim in models.items():
            spent, n = _time(sim)
            per_step = 1e3 * spent / n
            best[name] = min(best.get(name, (per_step, n))[0], per_step), n
    full_step = best['full model'][0]
    full_second = full_step / args.full_dt
    print(f'part1_hub_beam, M = {args.moment:g} N m, {args.elements} elements, '
          f'{args.duration:g} s, best of {args.repeat}')
    print()
    print('| model | dt [s] | ms per step | ms per simulated s | per step / full | '
          'per simulated s / full |')
    print('| --- | --- | --- | --- | --- | --- |')
    for name, sim in models.items():
        per_step, _ = best[name]
        per_second = per_step / sim.dt
        print(f'| {name} | {sim.dt:g} | {per_step:.4f} | {per_second:.1f} | '
              f'{per_step / full_step:.3f} | {per_second / full_second:.4f} |')


if __name__ == '__main__':
    main()
