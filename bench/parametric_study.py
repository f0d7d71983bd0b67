"""Reproduce the seed report's parametric studies (Part II, Figs. 3 to 9) as tables.

``python bench/parametric_study.py [--csv-dir DIR] [--dt DT] [--cases PATTERN]``

For every bundled Case 1 and Case 2 scenario it runs the elastic and the rigid-bar model
to 200 s and prints the hub angle at t = 25, 50, 100, 150 and 200 s, the elastic-minus-rigid
difference and the hub angle's excursion (max - min). With ``--csv-dir`` the full time
histories go to ``DIR/<scenario>_<model>.csv`` (the batch command's columns). The report's
findings (CASES.md) can be read off the table: the flexibility effect is small early and
grows; elastic and rigid differ most after deployment (t > 100 s); L2 swings wider than L1;
IRATIO 5 more than IRATIO 1; three bars less than two; gravity gradient reduces the effect.
Not a test: it takes minutes.
"""

import argparse
import fnmatch
import os

import numpy as np

from flex_deploy_sim.resources import bundled_scenarios
from flex_deploy_sim.studies.batch import csv_header, run_batch

TIMES = (25.0, 50.0, 100.0, 150.0, 200.0)


def study(name, dt, csv_dir):
    """Run the elastic and rigid models of one scenario; return {model: (t, hub_angle)}."""
    out = {}
    for model in ('elastic', 'rigid'):
        overrides = [f'model={model}', f'solver.dt={dt}']
        path = os.path.join(csv_dir, f'{name}_{model}.csv') if csv_dir else None
        sim, rows = run_batch(name, overrides, csv_path=path, quiet=True)
        cols = csv_header(len(sim.model.hinges))
        data = np.array(rows)
        out[model] = (data[:, cols.index('t')], data[:, cols.index('hub_angle')])
    return out


def main(argv=None):
    """Run the study and print one table row per scenario and model."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--csv-dir', help='write the time histories here')
    parser.add_argument('--dt', type=float, default=0.1, help='solver step [s]')
    parser.add_argument('--cases', default='case*', help='scenario name pattern')
    args = parser.parse_args(argv)
    if args.csv_dir:
        os.makedirs(args.csv_dir, exist_ok=True)
    names = sorted(n for n in bundled_scenarios() if fnmatch.fnmatch(n, args.cases))
    head = ' '.join(f'{"t=" + format(t, "g"):>10s}' for t in TIMES)
    print(f'hub angle [rad], dt = {args.dt} s\n{"scenario":26s} {"model":8s} {head} '
          f'{"excursion":>10s}')
    for name in names:
        res = study(name, args.dt, args.csv_dir)
        for model in ('elastic', 'rigid', 'diff'):
            if model == 'diff':
                t, e = res['elastic']
                vals = [np.interp(x, t, e) - np.interp(x, *res['rigid']) for x in TIMES]
                exc = (e.max() - e.min()) - (res['rigid'][1].max() - res['rigid'][1].min())
            else:
                t, h = res[model]
                vals = [np.interp(x, t, h) for x in TIMES]
                exc = h.max() - h.min()
            row = ' '.join(f'{v:+10.5f}' for v in vals)
            print(f'{name:26s} {model:8s} {row} {exc:+10.5f}', flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
