"""Benchmark the compiled step on trees of bars: a tree against a chain, and its growth.

``.venv/bin/python bench/bench_trees.py [--quick] [--steps 100] [--repeat 11]
[--growth-steps 50] [--growth-repeat 7]``

1. Tree against chain: 4 arms of 3 bars of 8 elements (96 elements), each arm a bar clamped
   at the hub centre along +x, +y, -x or -y and two bars folded back accordion-style (as in
   ``four_booms``: offset pi, hinge axes +z, cycloidal from 0 to pi over 100 s), against one
   chain of the same 96 elements (12 bars of 8 elements, bar 0 clamped along +x, every other
   bar hinged to the previous bar's tip the same way), same section (the Case 1 tube), bar
   length (43.105 m, Case 1's three-bar arm), hub and solver (``four_booms``'s). The tree is
   solved as a bordered band (the hub's dofs as the border), the chain by a plain band LU.
2. Growth: 8 arms of 3 bars (at 45 degrees from one another, built like the arms above),
   about 64, 128, 256, 512 and 1000 elements in all: time per step and per element per
   step, whose spread (max / min) is 1 for a cost linear in the elements.

Each measurement is a block of steps from the initial state (``Simulation.reset``, then
``--steps`` steps of ``Simulation.advance``: the solver alone, never the observations; the
first steps of the deployment), after a warm-up step per model that loads or compiles the
kernels (excluded). The cases' blocks alternate within each of ``--repeat`` rounds (the
order reversed every other round) so that a slow spell of the shared machine hits them all;
reported are the medians over the rounds of the wall time (``time.perf_counter``) and of
the CPU time (``time.process_time``) per step, and the Newton iterations per step (the same
in every round: the same steps are taken). The default path is the compiled one.
"""

import argparse
import copy
import math
import os
import platform
import statistics
import sys
import time

import numba
import numpy as np

from flex_deploy_sim.scenario.loader import load_scenario, scenario_from_dict
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.solver.linear import bordered_layout

BAR_LENGTH = 43.105333333333334          # Case 1's three-bar arm: 129.316 m in all
RATIO_GOAL = 1.3                         # tree / chain per step, same elements
GROWTH_TOTALS = (64, 128, 256, 512, 1000)


def _template():
    """Return ``four_booms`` as a plain mapping, and its root bar and folded bar."""
    data = load_scenario('four_booms').to_dict()
    return data, data['bars'][0], data['bars'][1]


def _split(total, parts):
    """Return ``parts`` element counts summing to ``total``, as equal as can be."""
    base, extra = divmod(total, parts)
    return [base + (1 if k < extra else 0) for k in range(parts)]


def tree_scenario(n_arms, elements_per_bar, name):
    """Return a tree of ``n_arms`` arms on the hub, arm ``k`` along ``2 pi k / n_arms``.

    ``elements_per_bar``: the element count of each of an arm's bars (root first); the
    root is clamped at the hub centre, the others are hinged to the previous bar's tip,
    folded back (``four_booms``'s hinge and schedule).
    """
    data, root, fold = _template()
    bars = []
    for k in range(n_arms):
        phi = 2.0 * math.pi * k / n_arms
        direction = [round(math.cos(phi), 15) + 0.0, round(math.sin(phi), 15) + 0.0, 0.0]
        for j, n_el in enumerate(elements_per_bar):
            bar = copy.deepcopy(root if j == 0 else fold)
            bar.update(name=f'arm{k + 1}_bar{j + 1}', length=BAR_LENGTH, elements=n_el)
            if j == 0:
                bar['connection']['direction'] = direction
            bars.append(bar)
    data.update(name=name, description=f'bench_trees: {name}', bars=bars)
    return scenario_from_dict(data)


def chain_scenario(n_bars, n_el, name):
    """Return one chain of ``n_bars`` bars of ``n_el`` elements: bar 0 clamped along +x."""
    data, root, fold = _template()
    bars = []
    for j in range(n_bars):
        bar = copy.deepcopy(root if j == 0 else fold)
        bar.update(name=f'bar{j + 1}', length=BAR_LENGTH, elements=n_el)
        bars.append(bar)
    data.update(name=name, description=f'bench_trees: {name}', bars=bars)
    return scenario_from_dict(data)


class Case:
    """One model to time: its simulation, its layout and its rounds' timings."""

    def __init__(self, label, scenario):
        self.label = label
        self.sim = Simulation(scenario)
        self.n_el = int(self.sim.model.elements.shape[0])
        self.n_free = int(self.sim.model.n_free)
        self.kl, _, _, self.n_border = bordered_layout(self.sim.model)
        self.wall, self.cpu, self.its = [], [], []
        t0 = time.perf_counter()
        self.sim.advance()                   # loads or compiles the kernels: untimed
        self.warm_up = time.perf_counter() - t0

    def block(self, steps):
        """Time ``steps`` steps from the initial state; keep the per-step figures."""
        sim = self.sim
        sim.reset()
        its = 0
        c0 = time.process_time()
        t0 = time.perf_counter()
        for _ in range(steps):
            sim.advance()
            its += sim.last_report.iterations
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        self.wall.append(wall / steps)
        self.cpu.append(cpu / steps)
        self.its.append(its / steps)

    @property
    def us(self):
        """The median wall time per step [us]."""
        return 1e6 * statistics.median(self.wall)

    @property
    def cpu_us(self):
        """The median CPU time per step [us]."""
        return 1e6 * statistics.median(self.cpu)

    @property
    def it(self):
        """The median Newton iterations per step."""
        return statistics.median(self.its)


def interleave(cases, steps, repeat):
    """Run ``repeat`` rounds of one block per case, the order reversed every other round."""
    for r in range(repeat):
        for case in (cases if r % 2 == 0 else cases[::-1]):
            case.block(steps)
        print(f'  round {r + 1}/{repeat}: '
              + ', '.join(f'{c.label} {1e6 * c.wall[-1]:.0f} us' for c in cases),
              file=sys.stderr, flush=True)


def _machine():
    """Return the machine line: cores, processor, versions, load average."""
    load = ', '.join(f'{x:.2f}' for x in os.getloadavg())
    return (f'machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, '
            f'Python {platform.python_version()}, numpy {np.__version__}, numba '
            f'{numba.__version__}, load average {load}')


def tree_against_chain(steps, repeat):
    """Part 1: time the 4 x 3 x 8 tree against the 12 x 8 chain; return the ratio."""
    tree = Case('tree 4 arms x 3 bars x 8 el', tree_scenario(4, [8, 8, 8], 'tree_4x3x8'))
    chain = Case('chain 12 bars x 8 el', chain_scenario(12, 8, 'chain_12x8'))
    print(f'\n## Tree against chain ({steps} steps from t = 0 per block, {repeat} rounds, '
          f'medians)\n', flush=True)
    interleave([tree, chain], steps, repeat)
    print('| model | elements | unknowns | half-bandwidth | border | Newton it/step '
          '| wall us/step | CPU us/step | wall spread (max/min over rounds) |\n'
          '|---|---:|---:|---:|---:|---:|---:|---:|---:|')
    for c in (tree, chain):
        print(f'| {c.label} | {c.n_el} | {c.n_free} | {c.kl} | {c.n_border} | {c.it:.2f} '
              f'| {c.us:.0f} | {c.cpu_us:.0f} | {max(c.wall) / min(c.wall):.2f} |')
    per_round = [t / c for t, c in zip(tree.wall, chain.wall)]
    ratio = tree.us / chain.us
    per_it = ratio * chain.it / tree.it
    verdict = 'met' if ratio <= RATIO_GOAL else 'NOT met'
    print(f'\nratio tree / chain per step: {ratio:.3f} wall (median of the per-round ratios '
          f'{statistics.median(per_round):.3f}, from {min(per_round):.3f} to '
          f'{max(per_round):.3f}), {tree.cpu_us / chain.cpu_us:.3f} CPU; per Newton '
          f'iteration {per_it:.3f}. Goal <= {RATIO_GOAL}: {verdict}.')
    print(f'warm-up step (load or compile, excluded): tree {tree.warm_up:.2f} s, chain '
          f'{chain.warm_up:.2f} s')
    return ratio


def growth(steps, repeat):
    """Part 2: time 8-arm trees of about 64 to 1000 elements; return us/element/step."""
    cases = []
    for total in GROWTH_TOTALS:
        per_bar = _split(total // 8, 3)
        label = f'8 x ({"+".join(str(n) for n in per_bar)})'
        cases.append(Case(label, tree_scenario(8, per_bar, f'tree_8x{total}')))
    print(f'\n## Growth: 8 arms of 3 bars ({steps} steps from t = 0 per block, {repeat} '
          f'rounds, medians)\n', flush=True)
    interleave(cases, steps, repeat)
    print('| arms x (elements per bar) | elements | unknowns | half-bandwidth | border '
          '| Newton it/step | wall us/step | CPU us/step | wall us/element/step '
          '| wall us/element/iteration |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
    per_el = []
    for c in cases:
        per_el.append(c.us / c.n_el)
        print(f'| {c.label} | {c.n_el} | {c.n_free} | {c.kl} | {c.n_border} | {c.it:.2f} '
              f'| {c.us:.0f} | {c.cpu_us:.0f} | {c.us / c.n_el:.2f} '
              f'| {c.us / c.n_el / c.it:.2f} |')
    n = np.array([c.n_el for c in cases], dtype=float)
    slope = np.polyfit(np.log(n), np.log([c.us for c in cases]), 1)[0]
    print(f'\nper element per step: {min(per_el):.2f} to {max(per_el):.2f} us, spread '
          f'(max/min) {max(per_el) / min(per_el):.2f}; log-log slope of us/step against '
          f'elements {slope:.2f}')
    return per_el


def main(argv=None):
    """Parse the arguments, run the two parts and print their tables."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true',
                        help='few steps and rounds (a smoke run, not a measurement)')
    parser.add_argument('--steps', type=int, default=100, help='steps per block, part 1')
    parser.add_argument('--repeat', type=int, default=11, help='rounds, part 1')
    parser.add_argument('--growth-steps', type=int, default=50, help='steps per block, part 2')
    parser.add_argument('--growth-repeat', type=int, default=7, help='rounds, part 2')
    args = parser.parse_args(argv)
    if args.quick:
        args.steps, args.repeat, args.growth_steps, args.growth_repeat = 10, 2, 5, 1
    print(_machine(), flush=True)
    t0 = time.perf_counter()
    tree_against_chain(args.steps, args.repeat)
    growth(args.growth_steps, args.growth_repeat)
    print(f'\nbench_trees: {time.perf_counter() - t0:.0f} s in all; at the end {_machine()}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
