"""Benchmark the physics core: cost per step and per simulated second, and its scaling.

``python bench/bench_core.py [--quick]``

1. The Kane spin-up (8 three-node elements, dt = 0.01 s, 20 s, midpoint scheme) and the
   two-bar Case 1 deployment (4 elements per bar, dt = 0.1 s, 200 s, the three schemes and
   the solver settings that trade work per step): wall time per step, per simulated second,
   Newton iterations and factorisations per step.
2. Cost per step against the number of elements (a free straight beam, 8 to 1000
   elements): the time of a few steps of a moving beam, and the fitted log-log slope, which
   must be about 1 (band LU of the banded tangent, element loops).
3. The compiled step against the Python path, in the same run (a ratio).

Only the solver is timed (``Simulation.advance``), never the observations.

Timings are wall-clock on a shared machine: compare ratios within one run, not across runs.
"""

import argparse
import os
import platform
import time

import numpy as np

from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.solver.integrators import Stepper


def timed_run(name, overrides, until=None, compiled=None):
    """Run a scenario's steps; return (wall s, steps, Newton it/step, factorisations, sim).

    Only the solver is timed (``Simulation.advance``), not the observations. ``compiled``:
    None for the default (the compiled step when numba is installed), False for the Python
    path (``Stepper(compiled=False)``).
    """
    sim = Simulation(name, overrides)
    if compiled is False:
        sim.stepper = Stepper(sim.model, sim.scenario.solver, compiled=False)
    sim.advance()                        # load or compile the kernels, untimed
    sim.reset()
    end = sim.scenario.duration if until is None else until
    its = 0
    t0 = time.perf_counter()
    while sim.state.t < end - 1e-9 * sim.dt:
        sim.advance()
        its += sim.last_report.iterations
    wall = time.perf_counter() - t0
    steps = sim.state.step_index
    return wall, steps, its / steps, sim.stepper.n_factorisations, sim


def scaling(n_elements, n_steps):
    """Return the wall time per step [s] of a free beam with ``n_elements`` elements."""
    L = 10.0
    overrides = [f'bars[0].elements={n_elements}', 'solver.dt=0.05', 'duration=100',
                 f'bars[0].length={L}']
    sim = Simulation('flying_spaghetti', overrides)
    for _ in range(3):                       # get it moving (load on), untimed
        sim.advance()
    t0 = time.perf_counter()
    for _ in range(n_steps):
        sim.advance()
    return (time.perf_counter() - t0) / n_steps, sim.model.n_free


def main(argv=None):
    """Run the benchmarks and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true', help='shorter runs (smoke check)')
    args = parser.parse_args(argv)
    print(f'machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, '
          f'Python {platform.python_version()}')
    spin_end = 2.0 if args.quick else 20.0
    case_end = 20.0 if args.quick else 200.0
    variants = [
        ('  the same, tangent_refresh step', ['solver.tangent_refresh=step']),
        ('  the same, tangent_reuse 20', ['solver.tangent_reuse=20']),
        ('  the same, element_tangent difference', ['solver.element_tangent=difference']),
    ]
    cases = [('spin-up (Kane), 8 el, dt 0.01, midpoint', 'spinup_kane', [], spin_end)]
    cases += [(label, 'spinup_kane', ov, spin_end) for label, ov in variants]
    cases += [('Case 1 two bars, 4 el/bar, dt 0.1, midpoint', 'case1_2bar_L1_iratio5', [],
               case_end)]
    cases += [(label, 'case1_2bar_L1_iratio5', ov, case_end) for label, ov in variants]
    cases += [
        ('Case 1 two bars, 4 el/bar, dt 0.1, trapezoidal', 'case1_2bar_L1_iratio5',
         ['solver.scheme=trapezoidal'], case_end),
        ('Case 1 two bars, 4 el/bar, dt 0.1, generalized-alpha', 'case1_2bar_L1_iratio5',
         ['solver.scheme=generalized_alpha'], case_end),
        ('Case 1 two bars, rigid, dt 0.1', 'case1_2bar_L1_iratio5', ['model=rigid'],
         case_end),
    ]
    print(f'\n{"case":50s} {"unknowns":>8s} {"steps":>6s} {"ms/step":>8s} '
          f'{"s per sim s":>11s} {"Newton it/step":>14s} {"LU/step":>8s}')
    for label, name, ov, end in cases:
        wall, steps, its, nfac, sim = timed_run(name, ov, until=end)
        print(f'{label:50s} {sim.model.n_free:8d} {steps:6d} {1e3 * wall / steps:8.3f} '
              f'{wall / end:11.4f} {its:14.2f} {nfac / steps:8.2f}')

    print('\ncompiled step against the Python path (same run, full Newton):')
    for label, name, end in (('spin-up', 'spinup_kane', min(spin_end, 2.0)),
                             ('Case 1', 'case1_2bar_L1_iratio5', min(case_end, 20.0))):
        fast = timed_run(name, [], until=end)
        slow = timed_run(name, [], until=end, compiled=False)
        print(f'  {label:8s} compiled {1e3 * fast[0] / fast[1]:7.3f} ms/step, Python '
              f'{1e3 * slow[0] / slow[1]:7.3f} ms/step: {slow[0] / fast[0]:5.1f}x')

    sizes = [8, 32, 128, 512] if args.quick else [8, 16, 32, 64, 128, 256, 512, 1000]
    print(f'\n{"elements":>8s} {"unknowns":>8s} {"ms/step":>9s}')
    per_step = []
    for n in sizes:
        dt_step, n_free = scaling(n, 3 if n >= 256 else 5)
        per_step.append(dt_step)
        print(f'{n:8d} {n_free:8d} {1e3 * dt_step:9.2f}')
    big = np.array(sizes) >= 64
    slope = np.polyfit(np.log(np.array(sizes)[big]), np.log(np.array(per_step)[big]), 1)[0]
    print(f'log-log slope of cost per step vs elements (64..{sizes[-1]}): {slope:.2f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
