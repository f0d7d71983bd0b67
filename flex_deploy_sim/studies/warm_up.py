"""``warm_up``: compile the numba kernels at set-up time, not at the first start.

The first run of an install (or the first after an update of the compiled sources) compiles
the kernels and caches them (``flex_deploy_sim.jit``); ``warm_up`` pays that once, ahead:

    ros2 run flex_deploy_sim warm_up          # a colcon install
    python -m flex_deploy_sim warm_up         # a checkout or a pip install

It runs two steps of each configuration in ``WORKLOADS`` (what the node and the batch
command compile: the full model with both schemes and both element tangents, rigid bars, an
orbit, the node's modal outputs, the floating, projected and strain reduced models, and a tree
with several arms on the hub, whose bordered-band step is a specialisation of its own) and
prints the time each took and how many functions it compiled. Idempotent: on a warm cache it
compiles nothing and takes a few seconds (the scenarios' set-up and the steps). Exit code
0, or 1 when a run fails (its error printed).
"""

import argparse
import sys
import time

from flex_deploy_sim import jit
from flex_deploy_sim.errors import FlexDeployError
from flex_deploy_sim.fem.modes import compute_modes, modal_amplitudes
from flex_deploy_sim.simulation import Simulation

# (what it covers, scenario, overrides, whether to compute the node's modal outputs).
WORKLOADS = (
    ('full model, midpoint rule (the default)', 'case1_2bar_L1_iratio5', (), True),
    ('full model, trapezoidal rule', 'case1_2bar_L1_iratio5',
     ('solver.scheme=trapezoidal',), False),
    ('full model, difference tangents', 'case1_2bar_L1_iratio5',
     ('solver.element_tangent=difference',), False),
    ('full model, trapezoidal rule, difference tangents', 'case1_2bar_L1_iratio5',
     ('solver.scheme=trapezoidal', 'solver.element_tangent=difference'), False),
    ('rigid bars', 'case1_2bar_L1_iratio5', ('model=rigid',), False),
    ('orbit (Case 2)', 'case2_2bar_L1_mratio02', (), False),
    ('floating reduced model', 'part1_hub_beam',
     ('reduced.method=floating', 'reduced.n_modes=3'), False),
    ('projected reduced model', 'part1_hub_beam', ('reduced.method=projected',), False),
    ('strain-coordinate reduced model', 'part1_hub_beam', ('reduced.method=strain',), False),
    ('several arms on the hub (the bordered-band step)', 'wings_late', (), True),
    ('driven hinges (their angles in the border)', 'spring_latch', (), False),
)
STEPS = 2


def run_workloads(workloads, report=None):
    """Run ``STEPS`` steps (with observations) of each workload; return the seconds taken.

    ``report(label, seconds)`` is called after each workload.
    """
    t0 = time.perf_counter()
    for label, scenario, overrides, modes in workloads:
        t = time.perf_counter()
        sim = Simulation(scenario, list(overrides) or None)
        for _ in range(STEPS):
            sim.step()
        if modes:
            basis = compute_modes(sim.model, sim.state, sim.inputs, 4)
            modal_amplitudes(basis, sim.model, sim.state, sim.inputs)
        if report is not None:
            report(label, time.perf_counter() - t)
    return time.perf_counter() - t0


def build_parser(prog='warm_up'):
    """Return the argument parser of ``warm_up``."""
    return argparse.ArgumentParser(
        prog=prog, description='Compile the numba kernels now (once per install), so '
                               'that the first simulation starts at once.')


def add_parser(subparsers):
    """Register ``warm_up`` as a sub-command of the batch command."""
    p = subparsers.add_parser('warm_up', help='compile the numba kernels now (once per '
                                              'install)', description=build_parser().description)
    p.set_defaults(func=lambda args: warm_up())


def warm_up(out=sys.stdout):
    """Compile (or load) every kernel of ``WORKLOADS``; print what it did; return 0 or 1."""
    if not jit.enabled:
        print('warm_up: numba is not in use (not installed, or FLEX_DEPLOY_SIM_NO_JIT is '
              'set): nothing to compile', file=out)
        return 0
    from flex_deploy_sim.jit import cache

    def report(label, seconds):
        print(f'  {label}: {seconds:.2f} s', file=out, flush=True)

    print(f'warm_up: the compiled kernels of {len(WORKLOADS)} configurations, cache '
          f'{cache.CACHE_DIR}', file=out, flush=True)
    # This command says what it does itself: no compilation notice.
    jit.set_compile_notice(lambda text: None)
    before = len(cache.COMPILED)
    try:
        total = run_workloads(WORKLOADS, report)
    except FlexDeployError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    finally:
        jit.set_compile_notice(None)
    n = len(cache.COMPILED) - before
    if n:
        print(f'warm_up: compiled {n} functions in {total:.1f} s; later starts load them '
              f'from the cache', file=out)
    else:
        print(f'warm_up: nothing to compile, the cache was warm ({total:.1f} s)', file=out)
    return 0


def main(argv=None):
    """Entry point of ``ros2 run flex_deploy_sim warm_up``; return the exit code."""
    build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    return warm_up()


if __name__ == '__main__':
    sys.exit(main())
