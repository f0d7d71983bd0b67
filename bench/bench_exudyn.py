"""Benchmark ``flex_deploy_sim`` against the peer code Exudyn, in the same process.

Run from the checkout: ``.venv/bin/python bench/bench_exudyn.py [--quick]``. It is not a
test and is not run in CI. Exudyn is an optional peer installed by hand
(``.venv/bin/pip install exudyn``); without it the script prints ``exudyn not installed`` and
exits 0.

1. Spin-up (Kane, Ryan & Banerjee 1987; ``config/scenarios/spinup_kane.yaml``): an 8 m beam
   clamped to a hub whose rotation is prescribed by the spin-up profile, 20 s at
   dt = 0.01 s. Exudyn: planar geometrically exact (Timoshenko) beam elements
   ``ObjectBeamGeometricallyExact2D`` (2 nodes, linear), with the root node's x, y fixed and
   its rotation prescribed by a ``CoordinateConstraint`` whose offset is a user function of
   time (so it is evaluated at the instant of every Newton iteration). Run with Exudyn's
   full-Newton trapezoidal rule (Newmark beta = 1/4, gamma = 1/2) and with its
   generalized-alpha (spectral radius 0.9), 8 elements (the scenario's element count) and 16
   elements (the same 17 nodes as our 8 three-node elements: 51 planar unknowns, against our
   102 in 3D). Metric: the minimum of the tip deflection in the hub frame (perpendicular to
   the rigid beam direction, negative = lagging) and its time.
2. Two-bar Case 1 deployment (``case1_2bar_L1_iratio5.yaml``): a rigid hub free to rotate
   about z at a fixed centre, bar 1 clamped to it (its root node is the hub's node), bar 2
   joined to bar 1's tip by a revolute joint whose relative angle follows the cycloidal
   schedule (three coordinate constraints, the rotation one with a time-dependent offset),
   accordion fold, 200 s at dt = 0.1 s, 4 and 8 elements per bar (8 has our 9 nodes per
   bar). Bars use the scenario's mass per length (not density x area) and density x Iz as
   rotary inertia. Metric: the hub angle at t = 100 s and 200 s.

Each solve is timed with ``time.perf_counter`` around the solve only (model building and
``Assemble`` excluded), the best of ``REPEATS`` runs for both codes; ours is timed around
its steps (``Simulation.advance``; the observations are computed afterwards from the kept
states), with each of ``MODES``: full Newton (the defaults: a new closed-form tangent at
every iteration) and ``solver.tangent_refresh: step`` (one tangent per step). Exudyn
records its outputs with in-memory sensors, no solution file. Exudyn's adaptive step is off, so a
failing Newton iteration is reported as a divergence instead of being hidden by step cuts
(with it on, the trapezoidal spin-up grinds through ever smaller steps and did not reach
14 s in two minutes). Exudyn's default absolute Newton tolerance (1e-10) stalls at
round-off in the spin-up's first steps (t = 0.07 s, where the residual is tiny), so it is
raised to ``SPIN_ABS_TOL`` and ``CASE1_ABS_TOL``; the relative tolerance stays 1e-8.
``--quick`` runs 5 s of the spin-up and 20 s of Case 1.
"""

import argparse
import math
import os
from pathlib import Path
import platform
import subprocess
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flex_deploy_sim.fem.observables import observe  # noqa: E402
from flex_deploy_sim.scenario.loader import load_scenario  # noqa: E402
from flex_deploy_sim.simulation import Simulation  # noqa: E402

SPINUP = 'spinup_kane'
CASE1 = 'case1_2bar_L1_iratio5'
VERBOSE = 0
REL_TOL = 1e-8
SPIN_ABS_TOL = 1e-6
# Our solver settings compared: full Newton-Raphson (the defaults: a new closed-form
# tangent every iteration) and one tangent per step (modified Newton within the step).
MODES = {'full Newton': {}, 'one tangent per step': {'solver.tangent_refresh': 'step'}}
CASE1_ABS_TOL = 1e-4
LINEAR_SOLVER = 'EigenSparse'
REPEATS = 3  # runs take 0.1 s to 1 s: the best of 3, ours and Exudyn's alike


def spinup_angle(t, omega_s, T):
    """Return the spin-up profile's hub angle theta(t) [rad] (CASES.md)."""
    if t < T:
        return (omega_s / T) * (t * t / 2 + (T / (2 * math.pi)) ** 2
                                * (math.cos(2 * math.pi * t / T) - 1))
    return omega_s * (t - T / 2)


def cycloidal_angle(t, angle_from, angle_to, start, duration):
    """Return the cycloidal hinge schedule theta(t) [rad] (CASES.md's default reading)."""
    s = min(max((t - start) / duration, 0.0), 1.0)
    return angle_from + (angle_to - angle_from) * (s - math.sin(2 * math.pi * s) / (2 * math.pi))


def import_exudyn():
    """Return the ``exudyn`` module and its item interface, or None if it is not installed."""
    try:
        import exudyn
        from exudyn import itemInterface
    except ImportError:
        return None
    return exudyn, itemInterface


class ExudynModel:
    """A planar Exudyn model built from geometrically exact 2D beams.

    Args:
        exu: the ``exudyn`` module; ``ii``: its ``itemInterface``.
    """

    def __init__(self, exu, ii):
        self.exu = exu
        self.ii = ii
        self.SC = exu.SystemContainer()
        self.mbs = self.SC.AddSystem()
        ground = self.mbs.AddNode(ii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
        self.m_ground = self.mbs.AddMarker(ii.MarkerNodeCoordinate(nodeNumber=ground,
                                                                   coordinate=0))

    def beam(self, start, direction, length, n_elements, section, root=None):
        """Add a straight bar of ``n_elements`` elements; return its node numbers.

        ``root``: an existing node to start from (the bar is then clamped to it); its
        reference position must be ``start``. The elements ignore the nodes' reference
        rotations, so a rotation coordinate is the rotation from the straight reference.
        """
        ii = self.ii
        start = np.asarray(start, dtype=float)
        direction = np.asarray(direction, dtype=float)
        nodes = [] if root is None else [root]
        for k in range(0 if root is None else 1, n_elements + 1):
            p = start + direction * length * k / n_elements
            nodes.append(self.mbs.AddNode(ii.NodeRigidBody2D(
                referenceCoordinates=[p[0], p[1], 0.0], initialCoordinates=[0.0, 0.0, 0.0],
                initialVelocities=[0.0, 0.0, 0.0])))
        E, A, Iz = section.E, section.A, section.Iz
        for a, b in zip(nodes[:-1], nodes[1:]):
            self.mbs.AddObject(ii.ObjectBeamGeometricallyExact2D(
                nodeNumbers=[a, b], length=length / n_elements,
                massPerLength=section.rho_A,
                crossSectionInertia=section.rho_I[2],
                bendingStiffness=E * Iz, axialStiffness=E * A,
                shearStiffness=section.shear_factor * section.G * A,
                includeReferenceRotations=False))
        return nodes

    def coordinate(self, node, k):
        """Return a coordinate marker on coordinate ``k`` of ``node``."""
        return self.mbs.AddMarker(self.ii.MarkerNodeCoordinate(nodeNumber=node, coordinate=k))

    def constrain(self, m0, m1, offset=None):
        """Constrain ``q(m1) - q(m0)`` to 0, or to ``offset(t)`` if it is given."""
        kwargs = {}
        if offset is not None:
            kwargs['offsetUserFunction'] = lambda mbs, t, item, loff: offset(t)
        self.mbs.AddObject(self.ii.CoordinateConstraint(markerNumbers=[m0, m1], **kwargs))

    def fix(self, node, k, offset=None):
        """Fix coordinate ``k`` of ``node`` to 0, or prescribe it as ``offset(t)``."""
        self.constrain(self.m_ground, self.coordinate(node, k), offset)

    def sensor(self, node, variable):
        """Add an in-memory sensor of ``node`` (``Position`` or ``Coordinates``)."""
        var = getattr(self.exu.OutputVariableType, variable)
        return self.mbs.AddSensor(self.ii.SensorNode(nodeNumber=node, outputVariableType=var,
                                                     storeInternal=True, writeToFile=False))

    def solve(self, dt, end, solver, abs_tol, adaptive=False):
        """Assemble and solve to ``end``; return a dict (timing, steps, success).

        ``solver``: 'trapezoidal' (Newmark beta = 1/4, gamma = 1/2) or 'genalpha:RHO' (the
        generalized-alpha with spectral radius RHO); both full Newton, fixed step.
        """
        exu = self.exu
        self.mbs.Assemble()
        ss = exu.SimulationSettings()
        ti = ss.timeIntegration
        n_steps = int(round(end / dt))
        ti.numberOfSteps = n_steps
        ti.endTime = n_steps * dt
        ti.adaptiveStep = adaptive
        ti.verboseMode = VERBOSE
        ti.newton.useModifiedNewton = False
        ti.newton.absoluteTolerance = abs_tol
        ti.newton.relativeTolerance = REL_TOL
        ga = ti.generalizedAlpha
        if solver == 'trapezoidal':
            ga.useNewmark = True
            ga.newmarkBeta = 0.25
            ga.newmarkGamma = 0.5
            ga.useIndex2Constraints = False
        else:
            ga.useNewmark = False
            ga.spectralRadius = float(solver.split(':')[1])
        ss.solution.file.write = False
        ss.solution.sensors.writePeriod = dt
        ss.linearSolver.solverType = getattr(exu.LinearSolverType, LINEAR_SOLVER)
        ss.show.statistics = False
        ss.show.computationTime = False
        exu.config.printToConsole = VERBOSE > 0  # silence the failure banner
        t0 = time.perf_counter()
        try:
            ok = exu.SolveDynamic(self.mbs, ss, storeSolver=True, showHints=False)
        except exu.SolverError:  # raised when a step's Newton iteration fails
            ok = False
        wall = time.perf_counter() - t0
        exu.config.printToConsole = True
        it = self.mbs.sys['dynamicSolver'].it
        return {'wall': wall, 'ok': bool(ok), 'newton': int(it.newtonStepsCount),
                'factorisations': int(it.newtonJacobiCount),
                'n_unknowns': self.mbs.systemData.ODE2Size() + self.mbs.systemData.AEsize()}

    def data(self, sensor):
        """Return the stored data of ``sensor`` (columns t, values)."""
        return np.asarray(self.mbs.GetSensorStoredData(sensor))


def exudyn_spinup(mods, n_elements, solver, end, abs_tol=SPIN_ABS_TOL):
    """Run the spin-up in Exudyn; return a result dict."""
    exu, ii = mods
    sc = load_scenario(SPINUP)
    bar = sc.bars[0]
    sched = sc.hub.rotation_schedule
    model = ExudynModel(exu, ii)
    nodes = model.beam([0.0, 0.0], [1.0, 0.0], bar.length, n_elements, bar.section)
    model.fix(nodes[0], 0)
    model.fix(nodes[0], 1)
    model.fix(nodes[0], 2, lambda t: spinup_angle(t - sched.start, sched.omega_s, sched.T))
    s_tip = model.sensor(nodes[-1], 'Position')
    s_hub = model.sensor(nodes[0], 'Coordinates')
    res = model.solve(sc.solver.dt, end, solver, abs_tol)
    tip, hub = model.data(s_tip), model.data(s_hub)
    n = min(len(tip), len(hub))
    t, x, y, th = tip[:n, 0], tip[:n, 1], tip[:n, 2], hub[:n, 3]
    # tip in the hub frame: the component perpendicular to the rigid beam direction
    defl = -np.sin(th) * x + np.cos(th) * y
    res['t'] = t
    res['steps'] = int(round(t[-1] / sc.solver.dt))
    res['tip'] = defl
    res['axial'] = np.cos(th) * x + np.sin(th) * y - bar.length
    res['dt'] = sc.solver.dt
    return res


def exudyn_case1(mods, n_elements, solver, end, abs_tol=CASE1_ABS_TOL):
    """Run the two-bar Case 1 deployment in Exudyn; return a result dict."""
    exu, ii = mods
    sc = load_scenario(CASE1)
    b1, b2 = sc.bars
    hinge = b2.connection
    sched = hinge.schedule
    model = ExudynModel(exu, ii)
    # the hub: a rigid body on a planar rigid node at the fixed centre, free to rotate
    hub = model.mbs.AddNode(ii.NodeRigidBody2D(referenceCoordinates=[0.0, 0.0, 0.0],
                                               initialCoordinates=[0.0, 0.0, 0.0],
                                               initialVelocities=[0.0, 0.0, 0.0]))
    model.mbs.AddObject(ii.ObjectRigidBody2D(nodeNumber=hub, mass=sc.hub.mass,
                                             inertia=sc.hub.inertia_B[2, 2]))
    model.fix(hub, 0)
    model.fix(hub, 1)
    # bar 1 clamped to the hub at its centre along +x: its root node is the hub's node
    n1 = model.beam([0.0, 0.0], [1.0, 0.0], b1.length, n_elements, b1.section, root=hub)
    # bar 2 folded back along -x from bar 1's tip (hinge angle 0 = folded)
    n2 = model.beam([b1.length, 0.0], [-1.0, 0.0], b2.length, n_elements, b2.section)
    for k in (0, 1):
        model.constrain(model.coordinate(n1[-1], k), model.coordinate(n2[0], k))
    # relative rotation about +z: phi2 - phi1 = theta(t) (both measured from the fold)
    model.constrain(model.coordinate(n1[-1], 2), model.coordinate(n2[0], 2),
                    lambda t: cycloidal_angle(t, sched.from_, sched.to,
                                              sched.start, sched.duration))
    s_hub = model.sensor(hub, 'Coordinates')
    res = model.solve(sc.solver.dt, end, solver, abs_tol)
    hub_data = model.data(s_hub)
    res['t'] = hub_data[:, 0]
    res['steps'] = int(round(res['t'][-1] / sc.solver.dt))
    res['hub'] = hub_data[:, 3]
    res['dt'] = sc.solver.dt
    return res


def ours(name, end, mode='full Newton', elements=None):
    """Run our ``Simulation`` of scenario ``name`` to ``end``; return a result dict.

    Only the solver is timed (``Simulation.advance``, every step); the observations (hub
    angle, tip deflection) are computed afterwards from the kept states, as Exudyn's
    sensors record theirs outside its Newton loop. ``mode``: a key of ``MODES`` (solver
    settings); ``elements``: elements per bar (None: the scenario's).
    """
    over = dict(MODES[mode])
    if name == SPINUP:
        over['solver.dt'] = 0.01
    if elements is not None:
        for k in range(len(load_scenario(name).bars)):
            over[f'bars.{k}.elements'] = elements
    sim = Simulation(name, over)
    sim.advance()                       # load (or compile) the kernels outside the timing
    sim.reset()
    kept = [(sim.state, None)]
    its = 0
    t0 = time.perf_counter()
    while sim.state.t < end - 1e-9 * sim.dt:
        sim.advance()
        its += sim.last_report.iterations
        kept.append((sim.state, sim.last_report))
    wall = time.perf_counter() - t0
    obs = [observe(sim.model, sim.inputs, s, r) for s, r in kept]
    t = np.array([o.t for o in obs])
    return {'wall': wall, 'ok': True, 'steps': len(obs) - 1, 'dt': sim.dt,
            'newton': its, 'factorisations': sim.stepper.n_factorisations, 't': t,
            'tip': np.array([o.tip_deflection for o in obs]),
            'hub': np.array([o.hub_angle for o in obs])}


def checkout():
    """Return ``git describe --always --dirty`` of the checkout, or 'unknown'."""
    try:
        out = subprocess.run(['git', 'describe', '--always', '--dirty'], cwd=ROOT,
                             capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return 'unknown'
    return out.stdout.strip()


def best_of(n, run, *args):
    """Call ``run(*args)`` ``n`` times; return the result with the least wall time."""
    return min((run(*args) for _ in range(n)), key=lambda res: res['wall'])


def peak(res):
    """Return the minimum tip deflection [m] and its time [s]."""
    i = int(np.argmin(res['tip']))
    return res['tip'][i], res['t'][i]


def hub_at(res, times):
    """Return the hub angle [rad] at each of ``times`` (NaN past the end of the run)."""
    t = res['t']
    out = []
    for tq in times:
        i = int(np.argmin(np.abs(t - tq)))
        out.append(res['hub'][i] if abs(t[i] - tq) < 1e-6 else math.nan)
    return out


def row(case, code, res, metric):
    """Return one table row as a list of strings."""
    steps = res['steps']
    per = 1e3 * res['wall'] / max(steps, 1)
    nit = res['newton'] / max(steps, 1)
    nfac = res['factorisations'] / max(steps, 1)
    status = 'ok' if res['ok'] else f'FAILED at t = {res["t"][-1] + res["dt"]:.2f} s'
    return [case, code, f'{res["dt"]:g}', f'{steps}', f'{res["wall"]:.3f}', f'{per:.4f}',
            f'{nit:.2f}', f'{nfac:.2f}', metric, status]


def print_table(rows):
    """Print ``rows`` (the first is the header) as a Markdown table."""
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    for n, r in enumerate(rows):
        print('| ' + ' | '.join(c.ljust(w) for c, w in zip(r, widths)) + ' |')
        if n == 0:
            print('|' + '|'.join('-' * (w + 2) for w in widths) + '|')


def compare(case, scenario, end, mesh, run_exudyn, exudyn_meshes, metric, mods):
    """Run ours in every one of ``MODES`` and Exudyn's two solvers; return the results.

    ``mesh`` labels our scenario's mesh; ``exudyn_meshes``: ``(elements per bar, label)``
    pairs for ``run_exudyn(mods, n, solver, end)``; ``metric(res, ref)``: the metric column,
    with deviations from ``ref`` (our full-Newton run; None for that run itself). Returns
    ``(rows, ratios, exudyn_runs)``: table rows, ``(case, our mode, Exudyn run, ours/theirs
    per step)`` and ``(label, result)`` of every Exudyn run.
    """
    rows, ratios, exudyn_runs = [], [], []
    ref = best_of(REPEATS, ours, scenario, end)
    rows.append(row(case, f'ours midpoint, {mesh}, full Newton', ref, metric(ref, None)))
    per_step = {'full Newton': ref['wall'] / ref['steps']}
    for mode in list(MODES)[1:]:
        res = best_of(REPEATS, ours, scenario, end, mode)
        rows.append(row(case, f'ours midpoint, {mode}', res, metric(res, ref)))
        per_step[mode] = res['wall'] / res['steps']
    for solver, name in (('trapezoidal', 'trapezoidal'), ('genalpha:0.9', 'gen-alpha 0.9')):
        for n_el, label in exudyn_meshes:
            res = best_of(REPEATS, run_exudyn, mods, n_el, solver, end)
            tag = f'{name}, {label} GE2D'
            exudyn_runs.append((tag, res))
            rows.append(row(case, f'Exudyn {tag}', res, metric(res, ref)))
            theirs = res['wall'] / max(res['steps'], 1)
            ratios += [(case, mode, tag, per / theirs) for mode, per in per_step.items()]
    return rows, ratios, exudyn_runs


def main(argv=None):
    """Run the comparison and print the table; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true',
                        help='smoke check: 5 s of the spin-up, 20 s of Case 1')
    args = parser.parse_args(argv)
    mods = import_exudyn()
    if mods is None:
        print('exudyn not installed')
        return 0
    exu = mods[0]
    end_spin = 5.0 if args.quick else load_scenario(SPINUP).duration
    end_case = 20.0 if args.quick else load_scenario(CASE1).duration
    times = [tq for tq in (100.0, 200.0) if tq <= end_case] or [end_case]
    print(f'machine: {platform.processor() or platform.machine()}, '
          f'{os.cpu_count()} CPUs, Python {platform.python_version()}, '
          f'numpy {np.__version__}, exudyn {exu.__version__}')
    print(f'flex_deploy_sim checkout: {checkout()}')
    print('timing: wall time of the solve only (perf_counter), same process; '
          f'the best of {REPEATS} runs, ours and Exudyn alike')
    print()

    header = ['case', 'code / solver', 'dt [s]', 'steps', 'wall [s]', 'per step [ms]',
              'Newton it/step', 'Jacobians/step', 'metric', 'status']
    rows = [header]

    def spin_metric(res, ref):
        tip, tpk = peak(res)
        text = f'tip min {tip:.5f} m at {tpk:.2f} s'
        if ref is not None:
            ref_tip = peak(ref)[0]
            text += f' ({100 * (tip - ref_tip) / abs(ref_tip):+.4f} %)'
        return text

    def hub_metric(res, ref):
        hub = hub_at(res, times)
        text = 'hub ' + ', '.join(f'{v:.5f} @ {tq:g} s' for v, tq in zip(hub, times))
        if ref is not None:
            text += ' (' + ', '.join(f'{100 * (v - r) / abs(r):+.4f} %'
                                     for v, r in zip(hub, hub_at(ref, times))) + ')'
        return text

    print(f'spin-up: ours (midpoint, 8 three-node elements) to {end_spin:g} s ...', flush=True)
    more, spin_ratios, exu_spin = compare(
        'spin-up', SPINUP, end_spin, '8 quadratic (3D)', exudyn_spinup,
        ((8, '8'), (16, '16')), spin_metric, mods)
    rows += more
    print(f'Case 1: ours (midpoint, 4 three-node elements per bar) to {end_case:g} s ...',
          flush=True)
    more, case_ratios, exu_case = compare(
        'Case 1', CASE1, end_case, '4+4 quadratic (3D)', exudyn_case1,
        ((4, '4+4'), (8, '8+8')), hub_metric, mods)
    rows += more
    ratios = spin_ratios + case_ratios

    print()
    print_table(rows)
    print()
    print('ratio = (our wall time per step) / (Exudyn wall time per step); > 1: ours slower')
    for case, mode, label, ratio in ratios:
        print(f'  {case:8s} ours {mode:20s} vs Exudyn {label:24s} {ratio:8.2f}')
    print()
    print('metric deviations are relative to ours; GE2D = ObjectBeamGeometricallyExact2D '
          '(2-node, linear);')
    print('16 GE2D on the spin-up and 8+8 on Case 1 have the same nodes as our meshes')
    matched_accuracy(exu_spin, exu_case, end_spin, end_case, times)
    return 0


def matched_accuracy(exu_spin, exu_case, end_spin, end_case, times):
    """Print, for each Exudyn run, our cheapest run that is at least as accurate.

    Errors are against our converged reference (16 elements per bar; the refinement study
    of docs/physics.md, "Verification", shows 8 and 16 agree to 5 digits): the spin-up's tip
    peak, and the larger of the Case 1 hub-angle errors at the sampled times. Ours run each of
    ``MODES`` on 1 to 8 elements per bar (the best of ``REPEATS`` runs each).
    """
    print()
    print('matched accuracy (ours: midpoint; errors against ours with 16 elements per bar):')
    spin_ref = peak(ours(SPINUP, end_spin, elements=16))[0]
    case_ref = hub_at(ours(CASE1, end_case, elements=16), times)

    def spin_err(res):
        return abs(peak(res)[0] - spin_ref) / abs(spin_ref)

    def case_err(res):
        return max(abs(v - r) / abs(r) for v, r in zip(hub_at(res, times), case_ref))

    for case, exu, err, name, meshes, end in (
            ('spin-up', exu_spin, spin_err, SPINUP, (2, 3, 4, 8), end_spin),
            ('Case 1', exu_case, case_err, CASE1, (1, 2, 4, 8), end_case)):
        mine = [(n, mode, best_of(REPEATS, ours, name, end, mode, n))
                for n in meshes for mode in MODES]
        for n, mode, res in mine:
            print(f'  {case:8s} ours {n} el/bar, {mode:20s}: error {100 * err(res):.4f} %, '
                  f'{1e3 * res["wall"] / res["steps"]:.4f} ms/step')
        for label, res in exu:
            e = err(res)
            per = res['wall'] / max(res['steps'], 1)
            status = '' if res['ok'] else ' (diverged later)'
            for wanted in MODES:
                ok = [(r['wall'] / r['steps'], n, err(r)) for n, mode, r in mine
                      if mode == wanted and err(r) <= e]
                if not ok:
                    print(f'  {case:8s} Exudyn {label:28s} error {100 * e:.4f} %{status}: '
                          f'no mesh of ours ({wanted}) as accurate among those run')
                    continue
                best = min(ok)
                print(f'  {case:8s} Exudyn {label:28s} error {100 * e:.4f} %{status}, '
                      f'{1e3 * per:.4f} ms/step; ours {wanted}, {best[1]} el/bar, error '
                      f'{100 * best[2]:.4f} %, {1e3 * best[0]:.4f} ms/step: ratio '
                      f'{best[0] / per:.2f}')


if __name__ == '__main__':
    sys.exit(main())
