"""Benchmark: the floating-frame reduced model against the full model on part1_hub_beam.

For each moment amplitude (M0, M0/10, M0/100) and mesh (2, 8, 16, 32 elements) the full
model (the scenario's default solver, compiled) and the floating model with 2, 4 and 8
clamped modes run the scenario's 10 s at dt = 0.01 s in the same process. Reported: the RMS
error of the lateral tip displacement (``observables.tip_deflection``) relative to the full
model's peak, the largest error relative to that peak, the time the error first exceeds
10 % of the peak, ms per step (``Simulation.advance`` for the full model, ``step`` for the
floating model: observables excluded) and the cost ratio full / floating per simulated
second (the ratio of the times per step: both take the same steps). Times are the process's
CPU time (``time.process_time``; the machine is shared), the smaller of ``--repeat`` runs. A
floating run whose step fails (its Newton iteration, after the step cuts) stops there; its
errors are then over the steps it took. Prints a Markdown table.

    .venv/bin/python bench/bench_floating.py [--elements 2 8 16 32] [--modes 2 4 8]
        [--scales 1 0.1 0.01] [--kinds bending_in_plane] [--nonlinearity cubic]
        [--repeat 2]
"""

import argparse
import time

import numpy as np

from flex_deploy_sim.fem.observables import tip_deflection
from flex_deploy_sim.reduced.floating import FloatingStepper
from flex_deploy_sim.simulation import Simulation

M0 = 1.0e6


def _full(overrides, repeat=1):
    """Run the full model; return (times, tip deflections, seconds in advance, steps, sim)."""
    sim = Simulation('part1_hub_beam', overrides=overrides)
    sim.advance()                      # warm-up (compilation) outside the timing
    best = None
    for _ in range(repeat):
        sim.reset()
        out = _full_run(sim)
        if best is None or out[2] < best[2]:
            best = out
    return best + (sim,)


def _full_run(sim):
    """One run of ``sim`` from its initial state."""
    angles = sim.inputs.hinge_motion(0.0)[0]
    t = [0.0]
    tip = [tip_deflection(sim.model, sim.state, angles)]
    spent = 0.0
    n = 0
    while not sim.finished:
        c = time.process_time()
        sim.advance()
        spent += time.process_time() - c
        n += 1
        t.append(sim.state.t)
        tip.append(tip_deflection(sim.model, sim.state, angles))
    return np.array(t[1:]), np.array(tip[1:]), spent, n


def _floating(sim, n_modes, kinds, nonlinearity='cubic', repeat=1):
    """Run the floating model on ``sim``'s model; same outputs as ``_full``."""
    model = sim.model
    fs = FloatingStepper(model, sim.scenario.reduced, sim.scenario.solver, kinds=kinds,
                         n_modes=n_modes, nonlinearity=nonlinearity)
    fs.step(fs.initial_state(sim.inputs), sim.dt, sim.inputs)    # warm-up (compilation)
    best = None
    for _ in range(repeat):
        fs.reset()
        out = _floating_run(sim, fs)
        if best is None or out[2] < best[2]:
            best = out
    return best + (fs,)


def _floating_run(sim, fs):
    """One run of the floating stepper ``fs`` on ``sim``'s scenario."""
    model = sim.model
    angles = sim.inputs.hinge_motion(0.0)[0]
    dt = sim.dt
    s = fs.initial_state(sim.inputs)
    t = [0.0]
    tip = [tip_deflection(model, s, angles)]
    spent = 0.0
    n = 0
    end = sim.scenario.duration - 1e-9 * dt
    while s.t < end:
        c = time.process_time()
        s_new, rep = fs.step(s, dt, sim.inputs)
        spent += time.process_time() - c
        if s_new is None:              # the manifold left its range: stop there
            break
        s = s_new
        n += 1
        t.append(s.t)
        tip.append(tip_deflection(model, s, angles))
    return np.array(t[1:]), np.array(tip[1:]), spent, n


def main():
    """Run the benchmark and print the Markdown table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--elements', type=int, nargs='+', default=[2, 8, 16, 32])
    ap.add_argument('--modes', type=int, nargs='+', default=[2, 4, 8])
    ap.add_argument('--scales', type=float, nargs='+', default=[1.0, 0.1, 0.01])
    ap.add_argument('--nonlinearity', default='cubic',
                    choices=('cubic', 'quadratic', 'centrifugal', 'linear'))
    ap.add_argument('--repeat', type=int, default=2, help='runs per model (the fastest counts)')
    ap.add_argument('--kinds', nargs='*', default=None,
                    help='mode kinds to draw the modes from (default: all kinds)')
    args = ap.parse_args()
    kinds = tuple(args.kinds) if args.kinds else None
    print('| M0 scale | elements | modes | RMS err / peak | max err / peak | t(err > 10 %) '
          '[s] | full ms/step | floating ms/step | cost ratio |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- |')
    for scale in args.scales:
        for n_el in args.elements:
            ov = [f'loads.0.moment=[0,0,{scale * M0!r}]', f'bars.0.elements={n_el}']
            t, tip_f, spent_f, n_f, sim = _full(ov, args.repeat)
            peak = float(np.max(np.abs(tip_f)))
            for m in args.modes:
                t_r, tip_r, spent_r, n_r, fs = _floating(sim, m, kinds, args.nonlinearity,
                                                         args.repeat)
                failed = t_r.size < t.size
                tip_r = np.concatenate([tip_r, np.full(t.size - t_r.size, np.nan)])
                err = np.abs(tip_r - tip_f) / peak
                over = np.flatnonzero(~(err <= 0.1))
                t_over = f'{t[over[0]]:.2f}' if over.size else '-'
                if failed:
                    t_over += f' (step failed at {t_r[-1]:.2f} s)'
                ok = np.isfinite(err)
                ms_f = 1e3 * spent_f / n_f
                ms_r = 1e3 * spent_r / max(n_r, 1)
                ratio = (spent_f / n_f) / (spent_r / max(n_r, 1))
                print(f'| {scale:g} | {n_el} | {m} | {np.sqrt(np.mean(err[ok] ** 2)):.2e} | '
                      f'{err[ok].max():.2e} | {t_over} | {ms_f:.3f} | {ms_r:.4f} | '
                      f'{ratio:.1f} |', flush=True)


if __name__ == '__main__':
    main()
