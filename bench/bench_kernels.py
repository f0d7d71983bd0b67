"""Benchmark of the compiled element-tangent kernels against their previous versions.

Run from the checkout: ``.venv/bin/python bench/bench_kernels.py [--baseline REV]``.

A spin-up-like straight beam (``spinup_kane``, 8 and 16 elements) in a slightly bent and
turned state. Timed, per call, min over repeats of many calls, all in one run (the machine
is shared: compare the ratios, not the absolute times across runs):

1. ``_kernels.tangent`` (the plain element tangent) against ``beam.tangent_numpy``, the
   batched numpy differences it replaces (whole calls through ``beam``).
2. ``_kernels.averaged_tangent`` (the midpoint tangent) against the version of
   ``_kernels.py`` at git revision ``REV`` (default: the one before the structure-aware
   rotational columns), called with the same arrays; also the largest difference of the
   two results relative to the largest entry (round-off only).
"""

import argparse
import importlib.util
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flex_deploy_sim.fem import _kernels, beam  # noqa: E402
from flex_deploy_sim.fem.model import build_model  # noqa: E402
from flex_deploy_sim.fem.rotations import exp_so3  # noqa: E402
from flex_deploy_sim.scenario.loader import load_scenario  # noqa: E402

BASELINE = 'e67bdbf'


def load_baseline(rev, directory):
    """Import ``flex_deploy_sim/_kernels.py`` of git revision ``rev`` as a module."""
    source = subprocess.run(['git', 'show', f'{rev}:flex_deploy_sim/_kernels.py'], cwd=ROOT,
                            check=True, capture_output=True, text=True).stdout
    path = Path(directory) / 'baseline_kernels.py'
    path.write_text(source)
    spec = importlib.util.spec_from_file_location('baseline_kernels', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def states(n_el):
    """Return the model and two nearby bent, turned states ``(x0, R0), (x1, R1)``."""
    model = build_model(load_scenario('spinup_kane', [f'bars[0].elements={n_el}']))
    X, R_ref = model.x0, model.R0
    s = X[:, 0] / X[:, 0].max()
    turn = exp_so3(np.array([0.0, 0.0, 0.7]))
    x0 = (turn @ (X + np.stack([0 * s, 0.3 * s ** 2, 0.05 * s ** 3], axis=-1)).T).T
    bend = exp_so3(np.stack([0.02 * s, -0.1 * s, 0.6 * s], axis=-1))
    R0 = turn @ bend @ R_ref
    x1 = x0 + 1e-3 * np.stack([-s, s, 0.5 * s], axis=-1)
    R1 = exp_so3(np.stack([0.001 * s, 0.002 * s, 0.01 * s], axis=-1)) @ R0
    return model, x0, R0, x1, R1


def best_time(fn, calls, repeats):
    """Return the minimum over ``repeats`` of the mean time of ``calls`` calls of ``fn``."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def compare(label, old, new, calls, repeats):
    """Time ``old`` and ``new`` interleaved (min of repeats); print both and the ratio."""
    t_old, t_new = np.inf, np.inf
    for _ in range(repeats):
        t_old = min(t_old, best_time(old, calls, 1))
        t_new = min(t_new, best_time(new, calls, 1))
    print(f'{label:44s} {1e6 * t_old:10.1f} us {1e6 * t_new:10.1f} us '
          f'{t_old / t_new:7.2f}x')


def main(argv=None):
    """Run the comparisons and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--baseline', default=BASELINE,
                        help=f'git revision of the old _kernels.py (default {BASELINE})')
    parser.add_argument('--repeats', type=int, default=30)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        old = load_baseline(args.baseline, tmp)
        print(f'{"":44s} {"before":>13s} {"after":>13s} {"ratio":>8s}')
        for n_el in (8, 16):
            model, x0, R0, x1, R1 = states(n_el)
            el = model.elements
            ref = model.ref
            c = np.ascontiguousarray
            xe0, Re0, xe1, Re1 = c(x0[el]), c(R0[el]), c(x1[el]), c(R1[el])
            st0 = beam.strains(ref, xe0, Re0)
            wj = c(ref.weights[None, :] * ref.jac)
            hx = beam.FD_STEP_TRANSLATION * ref.length
            hth = beam.FD_STEP_ROTATION
            C_N, C_M = c(ref.C_N), c(ref.C_M)
            avg = (xe0, Re0, xe1, Re1, st0.Gamma, st0.K, C_N, C_M, ref.N, ref.dN_ds,
                   ref.Gamma0, ref.K0, wj, hx, hth)
            K_old = old.averaged_tangent(*avg)
            K_new = _kernels.averaged_tangent(*avg)
            K_np = beam.tangent_numpy(ref, xe1, Re1)
            K_jit = beam.tangent(ref, xe1, Re1)
            calls = max(20, 2000 // n_el)
            compare(f'tangent, {n_el} el (numpy -> compiled)',
                    lambda: beam.tangent_numpy(ref, xe1, Re1),
                    lambda: beam.tangent(ref, xe1, Re1), max(5, calls // 20), args.repeats)
            compare(f'averaged_tangent, {n_el} el ({args.baseline} -> now)',
                    lambda: old.averaged_tangent(*avg),
                    lambda: _kernels.averaged_tangent(*avg), calls, args.repeats)
            d_plain = np.abs(K_jit - K_np).max() / np.abs(K_np).max()
            d_avg = np.abs(K_new - K_old).max() / np.abs(K_old).max()
            print(f'  max |diff| / max |K|: tangent {d_plain:.1e}, averaged_tangent {d_avg:.1e}')


if __name__ == '__main__':
    main()
