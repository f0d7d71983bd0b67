#!/usr/bin/env python3
"""Cost per step of every Part I reduced basis against the full model, by mesh.

``.venv/bin/python bench/bench_reduced.py [--elements 2 16 32] [--duration 2]`` runs, for
each mesh, the full model (the scenario's solver, compiled when numba is there) and every
basis of ``studies.part1.BASES`` on ``part1_hub_beam`` at M0/10 (moderate deformation), one
after the other in the same process, and prints ms per step (``Simulation.advance`` only)
and the ratio to the full model, with the RMS tip error relative to the full model's peak.
The study itself (``python -m flex_deploy_sim study part1``) measures the same on its
cases; this script adds the converged meshes where reduction should pay off most.
"""

import argparse
import os
import platform
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from flex_deploy_sim.studies.part1 import BASES, Case, compare, M0, run  # noqa: E402


def main(argv=None):
    """Run the benchmark and print a Markdown table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--elements', type=int, nargs='+', default=[2, 16, 32])
    ap.add_argument('--duration', type=float, default=2.0)
    ap.add_argument('--moment', type=float, default=M0 / 10.0)
    args = ap.parse_args(argv)
    print(f'machine: {platform.machine()}, {os.cpu_count()} cores, Python '
          f'{platform.python_version()}; part1_hub_beam, moment {args.moment:g} N m, '
          f'{args.duration:g} s, dt 0.01 s')
    # Warm-up: the first use of the compiled full step and of the floating kernels compiles
    # (or loads) them; do it before anything is timed.
    warm = Case('warm', 'warm-up', args.moment, 2, 0.02)
    run(warm)
    for b in BASES:
        run(warm, b.overrides)
    print('| elements | model | ms per step | cost / full | RMS error / peak | note |')
    print('| --- | --- | --- | --- | --- | --- |')
    for el in args.elements:
        case = Case(f'el{el}', f'{el} elements', args.moment, el, args.duration)
        full = run(case)
        print(f'| {el} | full model | {full.ms_per_step:.3f} | 1.00 | | |', flush=True)
        for b in BASES:
            r = run(case, b.overrides)
            rms, _, _ = compare(full, r, args.duration)
            print(f'| {el} | {b.label} | {r.ms_per_step:.3f} | '
                  f'{r.ms_per_step / full.ms_per_step:.2f} | {100 * rms:.3g} % | '
                  f'{r.failure} |', flush=True)


if __name__ == '__main__':
    main()
