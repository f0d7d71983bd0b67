"""Benchmark: the cold compilation of the numba kernels, as a fresh install's first start pays it.

Each run is a child Python with an empty temporary numba cache (``NUMBA_CACHE_DIR``, which
``jit.cache.cache_dir`` honours: the package's compiled functions then cache under it) that
does one of two workloads, then the same child again on the now filled cache (the warm
start):

- ``first``: what the node's first start compiles on the default scenario:
  ``Simulation('case1_2bar_L1_iratio5')`` (midpoint rule, closed-form tangents), three steps
  with their observations and the node's modal outputs (``fem.modes``: the modes of the
  first sample and its modal amplitudes; ``python -m flex_deploy_sim simulate`` compiles
  the same less the modes' element tangents);
- ``all``: everything ``python -m flex_deploy_sim warm_up`` compiles
  (``flex_deploy_sim.studies.warm_up.WORKLOADS``: the full model with both schemes and both
  element tangents, rigid bars, an orbit, the node's modes, the floating reduced model).

Reported per run: the child's wall time (start to exit, imports included) and CPU time (user
+ sys; the machine is shared, so the CPU time is the steadier figure), when the compilation
notice came (``jit.compile_notice``; seconds after the child's start), the number of
compilations of the package's functions (one per function and type signature) and of
numba's own helpers, and the warm start's wall time. Then, for the first cold run of each
tree, the compile time per module and per function: exclusive of the functions it compiled
on the way (numba compiles a callee before its caller), with the signatures compiled.

``--baseline REV`` also measures the package as of git revision ``REV`` (exported with ``git
archive``), its runs alternating with the checkout's, all in one session. The ``all``
workload of a baseline uses this checkout's ``warm_up.py`` (it only drives the façade).

    .venv/bin/python bench/bench_compile.py [--workload first|all] [--repeat 2]
        [--baseline REV] [--top 25]
"""

import argparse
import importlib.util
import json
import os
from pathlib import Path
import resource
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SCENARIO = 'case1_2bar_L1_iratio5'


# -- the child: one workload, with numba's compile events recorded ----------------------------
def _first():
    """Compile what the node's first start compiles: the default scenario's first steps."""
    from flex_deploy_sim.fem.modes import compute_modes, modal_amplitudes
    from flex_deploy_sim.simulation import Simulation
    sim = Simulation(DEFAULT_SCENARIO)
    for _ in range(3):
        sim.step()
    basis = compute_modes(sim.model, sim.state, sim.inputs, 4)
    modal_amplitudes(basis, sim.model, sim.state, sim.inputs)


def _all():
    """Compile everything ``warm_up`` compiles (its ``WORKLOADS``, this checkout's file)."""
    path = ROOT / 'flex_deploy_sim' / 'studies' / 'warm_up.py'
    spec = importlib.util.spec_from_file_location('bench_warm_up', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.run_workloads(module.WORKLOADS)


def _name(dispatcher):
    """Return ``module.function`` of a numba dispatcher (the module's last part)."""
    fn = getattr(dispatcher, 'py_func', None)
    if fn is None:
        return str(dispatcher)
    return f'{fn.__module__}.{fn.__qualname__}'


def child(workload, out):
    """Run ``workload`` recording numba's compilations; write them as JSON to ``out``."""
    t0 = time.perf_counter()
    from numba.core import event
    notice = []
    with event.install_recorder('numba:compile') as rec:
        import flex_deploy_sim
        from flex_deploy_sim import jit
        if hasattr(jit, 'set_compile_notice'):
            jit.set_compile_notice(lambda text: notice.append(time.perf_counter() - t0))
        t_import = time.perf_counter() - t0
        {'first': _first, 'all': _all}[workload]()
    stack, rows = [], []
    for ts, ev in rec.buffer:
        if ev.is_start:
            stack.append([ts, 0.0, _name(ev.data['dispatcher']), str(ev.data['args'])])
            continue
        start, inner, name, args = stack.pop()
        total = ts - start
        if stack:
            stack[-1][1] += total
        rows.append({'name': name, 'args': args, 'exclusive': total - inner,
                     'inclusive': total})
    Path(out).write_text(json.dumps({
        'package': flex_deploy_sim.__file__, 'import': t_import,
        'notice': notice[0] if notice else None,
        'workload': time.perf_counter() - t0 - t_import, 'rows': rows}))


# -- the parent: cold and warm runs of each tree ----------------------------------------------
def _run_child(tree, workload, cache):
    """Run one child on ``tree`` with the numba cache ``cache``; return its measurements."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(tree))
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    with tempfile.NamedTemporaryFile(suffix='.json') as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, str(Path(__file__).resolve()), '--child', workload,
                        '--out', out.name], env=env, cwd=str(tree), check=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        data = json.loads(Path(out.name).read_text())
    data['wall'] = wall
    data['cpu'] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if not Path(data['package']).resolve().is_relative_to(Path(tree).resolve()):
        raise SystemExit(f'the child imported {data["package"]}, not the tree {tree}')
    return data


def _counts(data):
    """Return (compilations of the package's functions, of numba's own) of one run."""
    ours = sum(1 for r in data['rows'] if r['name'].startswith('flex_deploy_sim.'))
    return ours, len(data['rows']) - ours


def _breakdown(label, data, top):
    """Print the compile time per module and the ``top`` functions of one cold run."""
    per_fn = {}
    for r in data['rows']:
        name = r['name'] if r['name'].startswith('flex_deploy_sim.') else 'numba internals'
        e = per_fn.setdefault(name, [0.0, 0])
        e[0] += r['exclusive']
        e[1] += 1
    per_module = {}
    for name, (t, n) in per_fn.items():
        module = name.rsplit('.', 1)[0] if name != 'numba internals' else name
        m = per_module.setdefault(module, [0.0, 0])
        m[0] += t
        m[1] += n
    print(f'\n{label}: compile time per module (wall, exclusive)\n')
    print('| module | s | compilations |\n|---|---:|---:|')
    for module, (t, n) in sorted(per_module.items(), key=lambda kv: -kv[1][0]):
        print(f'| {module} | {t:.1f} | {n} |')
    print(f'\n{label}: the {top} costliest functions (exclusive s, signatures)\n')
    print('| function | s | signatures |\n|---|---:|---:|')
    ours = [kv for kv in per_fn.items() if kv[0] != 'numba internals']
    for name, (t, n) in sorted(ours, key=lambda kv: -kv[1][0])[:top]:
        print(f'| {name.replace("flex_deploy_sim.", "")} | {t:.1f} | {n} |')
    repeated = sorted(n for n, (_, k) in per_fn.items() if k > 1 and n != 'numba internals')
    if repeated:
        print(f'\nCompiled for more than one signature: {", ".join(repeated)}')


def _export(rev, directory):
    """Export the checkout at git revision ``rev`` into ``directory``; return its path."""
    archive = subprocess.run(['git', 'archive', rev], cwd=ROOT, check=True,
                             capture_output=True).stdout
    subprocess.run(['tar', '-x', '-C', str(directory)], input=archive, check=True)
    return Path(directory)


def main(argv=None):
    """Parse the arguments, run the cold and warm children, print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--workload', choices=('first', 'all'), default='first')
    parser.add_argument('--repeat', type=int, default=2, help='cold runs per tree')
    parser.add_argument('--baseline', metavar='REV', help='also measure git revision REV')
    parser.add_argument('--top', type=int, default=25, help='functions listed per tree')
    parser.add_argument('--child', choices=('first', 'all'), help=argparse.SUPPRESS)
    parser.add_argument('--out', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        child(args.child, args.out)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        trees = [('checkout', ROOT)]
        if args.baseline:
            base = Path(tmp) / 'baseline'
            base.mkdir()
            trees.insert(0, (f'baseline {args.baseline}', _export(args.baseline, base)))
        results = {label: [] for label, _ in trees}
        for k in range(args.repeat):
            for label, tree in trees:
                cache = Path(tmp) / f'cache-{label.split()[0]}-{k}'
                cold = _run_child(tree, args.workload, cache)
                warm = _run_child(tree, args.workload, cache)
                results[label].append((cold, warm))
                ours, theirs = _counts(cold)
                print(f'{label} run {k + 1}: cold {cold["wall"]:.1f} s wall, {cold["cpu"]:.1f} '
                      f's CPU, {ours} + {theirs} compilations; warm {warm["wall"]:.2f} s '
                      f'wall ({_counts(warm)[0]} compilations)', file=sys.stderr, flush=True)
        print(f'\nCold compilation, workload `{args.workload}` (a child per run, empty cache; '
              f'then warm: the same child on the filled cache)\n')
        print('| tree | run | cold wall s | cold CPU s | notice after s | compilations '
              '(package + numba) | warm wall s |\n|---|---:|---:|---:|---:|---|---:|')
        for label, runs in results.items():
            for k, (cold, warm) in enumerate(runs):
                ours, theirs = _counts(cold)
                notice = '-' if cold['notice'] is None else f'{cold["notice"]:.2f}'
                print(f'| {label} | {k + 1} | {cold["wall"]:.1f} | {cold["cpu"]:.1f} | '
                      f'{notice} | {ours} + {theirs} | {warm["wall"]:.2f} |')
        for label, runs in results.items():
            _breakdown(label, runs[0][0], args.top)
    return 0


if __name__ == '__main__':
    sys.exit(main())
