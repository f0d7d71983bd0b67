"""Benchmark a driven (free) hinge against a prescribed one, per step, in one run.

``.venv/bin/python bench/bench_driven.py [--steps 100] [--repeat 5] [--model elastic]``

The bundled ``spring_latch`` (the Case 1 arm, its elbow hinge driven by a spring and a
damper) against the same scenario with the elbow hinge prescribed (the cycloidal schedule
of ``case1_2bar_L1_iratio1``), same mesh, scheme (generalized-alpha, rho_inf 0.5), step
and tolerance, each on the compiled path (the default; its first start compiles) and on
the Python one. Each measurement is ``--steps`` steps from the initial state after
``Simulation.reset``; the four blocks alternate within each of ``--repeat`` rounds (the
order reversed every other round); reported are the medians of the wall time per step and
the Newton iterations per step, and the ratios driven / prescribed on each path.
"""

import argparse
import copy
import statistics
import time

from flex_deploy_sim.scenario.loader import load_scenario, scenario_from_dict
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.solver.driven import DrivenStepper
from flex_deploy_sim.solver.integrators import Stepper


def _prescribed(model):
    """Return ``spring_latch`` with its elbow hinge prescribed (the Case 1 schedule)."""
    data = copy.deepcopy(load_scenario('spring_latch').to_dict())
    data['model'] = model
    conn = data['bars'][1]['connection']
    del conn['drive']
    conn['schedule'] = {'type': 'cycloidal', 'start': 0.0, 'duration': 100.0,
                        'from': 0.0, 'to': 3.141592653589793}
    return scenario_from_dict(data)


def _block(sim, steps):
    sim.reset()
    its = 0
    start = time.perf_counter()
    for _ in range(steps):
        sim.advance()
        its += sim.last_report.iterations
    return (time.perf_counter() - start) / steps, its / steps


def main(argv=None):
    """Run the benchmark and print its table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--steps', type=int, default=100)
    p.add_argument('--repeat', type=int, default=5)
    p.add_argument('--model', default='elastic', choices=('elastic', 'rigid'))
    args = p.parse_args(argv)
    order = []
    for compiled in (True, False):
        path = 'compiled' if compiled else 'Python'
        driven = Simulation('spring_latch', overrides=[f'model={args.model}'])
        driven.stepper = DrivenStepper(driven.model, driven.scenario.solver,
                                       compiled=compiled)
        prescribed = Simulation(_prescribed(args.model))
        prescribed.stepper = Stepper(prescribed.model, prescribed.scenario.solver,
                                     compiled=compiled)
        order += [(f'driven, {path}', driven), (f'prescribed, {path}', prescribed)]
    for _, sim in order:
        sim.reset()
        _block(sim, 2)
    runs = {name: [] for name, _ in order}
    for r in range(args.repeat):
        for name, sim in (order if r % 2 == 0 else order[::-1]):
            runs[name].append(_block(sim, args.steps))
    wall = {k: statistics.median(v[0] for v in runs[k]) for k in runs}
    its = {k: runs[k][0][1] for k in runs}
    print(f'{args.model}, {args.steps} steps x {args.repeat} rounds')
    for k in runs:
        print(f'  {k:22s} {wall[k] * 1e3:8.3f} ms/step  {its[k]:.2f} Newton iterations/step  '
              f'{wall[k] / its[k] * 1e3:8.3f} ms/iteration')
    for path in ('compiled', 'Python'):
        d, q = f'driven, {path}', f'prescribed, {path}'
        print(f'  {path}: driven / prescribed {wall[d] / wall[q]:.3f} per step, '
              f'{(wall[d] / its[d]) / (wall[q] / its[q]):.3f} per iteration')


if __name__ == '__main__':
    main()
