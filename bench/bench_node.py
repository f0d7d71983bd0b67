"""Benchmark of ``sim_node``: its own cost per published sample against the solver's step.

Run from the checkout: ``.venv/bin/python bench/bench_node.py [--steps N] [--duration S]``.

1. The solver alone, a batch step: ``Simulation.step()`` on the default scenario (two-bar
   Case 1, 4 elements per bar, dt = 0.1 s) with every observable of its observation read
   (what the batch command writes: the hinge error, the tip deflection, the momenta and
   the energies are computed when first read), split into the step (``advance``), the
   observation of poses and hinges (``observe``) and those read-on-demand observables.
2. The node's work per published sample on its own path: ``Outputs.publish_clock`` and
   ``publish_sample`` with real rclpy publishers (one subscriber each, in another context
   of the same process) and an MCAP recording, over ``--steps`` stored steps; its parts
   timed where they are called: the modal tracker (amplitudes, and the eigensolves when the
   hinges moved), the serialization, the publishers, the recorder, and the rest. Once
   through the CDR templates (the node's default) and once through message objects and
   ``serialize_message`` (``templates=False``). A sample is ``/clock``, odometry, bar poses,
   joint states, modal amplitudes and frequencies and markers (the diagnostics go at their
   own rate, 1 Hz of wall time).
3. The real-time factor ``sim_node`` reaches with ``real_time_factor: 0`` and
   ``publish_period`` = dt (a sample every step) over ``--duration`` sim seconds: recording
   (the issue's goal: 150x); a viewer in another process subscribed to every state topic;
   nothing reading (then the sample topics are skipped); and recording with
   ``publish_period`` 0.5 s. Each against the solver alone, measured in the same run
   (best of two, before and after).
"""

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402

from flex_deploy_sim.fem.modes import compute_modes  # noqa: E402
from flex_deploy_sim.recording.recorder import McapRecorder  # noqa: E402
from flex_deploy_sim.ros import messages  # noqa: E402
from flex_deploy_sim.ros import outputs  # noqa: E402
from flex_deploy_sim.ros.sim_node import message_class, SimNode  # noqa: E402
from flex_deploy_sim.simulation import Simulation  # noqa: E402

SCENARIO = 'case1_2bar_L1_iratio5'
DOMAIN_ID = 99


class _Timed:
    """Wrap ``obj.name`` so that the wall time spent in it adds up in ``totals[label]``."""

    def __init__(self, totals, label, obj, name):
        self.totals, self.label = totals, label
        self.inner = getattr(obj, name)
        setattr(obj, name, self)

    def __call__(self, *args, **kwargs):
        t = time.perf_counter()
        try:
            return self.inner(*args, **kwargs)
        finally:
            self.totals[self.label] += time.perf_counter() - t


def bench_parts(steps, tmp, templates=True):
    """Time the solver and each part of the node's work per published sample; return a dict.

    The node's path itself (``Outputs.publish_clock`` and ``publish_sample``, with real
    publishers, one subscriber per topic and an MCAP recording) over ``steps`` stored steps
    of the default scenario, its parts timed where they are called: the modal tracker, the
    serialization (``templates``: through templates, or message objects), the publishers'
    ``publish``, the recorder's ``write``. ``rest``: the remainder (the world view, the
    dictionaries, the bookkeeping).
    """
    sim = Simulation(SCENARIO)
    sim.step()                            # load (or compile) the kernels, untimed
    sim.reset()
    states = []
    advance = observe = derived = 0.0
    for _ in range(steps):
        t = time.perf_counter()
        sim.advance()
        t1 = time.perf_counter()
        obs = sim.observe()
        t2 = time.perf_counter()
        read_derived(obs)
        t3 = time.perf_counter()
        advance += t1 - t
        observe += t2 - t1
        derived += t3 - t2
        states.append((sim.observe(), sim.state))

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    node = rclpy.create_node('bench_publisher', context=ctx)
    sub_ctx = rclpy.Context()
    rclpy.init(context=sub_ctx, domain_id=DOMAIN_ID)
    sub_node = rclpy.create_node('bench_subscriber', context=sub_ctx)
    executor = SingleThreadedExecutor(context=sub_ctx)
    executor.add_node(sub_node)
    names = outputs.topic_names()
    publishers = {}
    for key in outputs.STATE_TOPICS:
        cls = message_class(outputs.topic_type(key))
        publishers[key] = node.create_publisher(cls, names[key], QoSProfile(depth=10))
        sub_node.create_subscription(cls, names[key], lambda msg: None, QoSProfile(depth=10),
                                     raw=True)
    deadline = time.monotonic() + 20.0
    while (any(p.get_subscription_count() == 0 for p in publishers.values())
           and time.monotonic() < deadline):
        executor.spin_once(timeout_sec=0.05)
    recorder = McapRecorder(Path(tmp) / f'bench_{int(templates)}.mcap')
    out = outputs.Outputs(sim, publishers=publishers, recorder=recorder, templates=templates)
    timing = dict.fromkeys(('modal', 'serialize', 'publish', 'record'), 0.0)
    _Timed(timing, 'modal', out.modal, 'update')
    if templates:
        _Timed(timing, 'serialize', out.templates, 'serialize')
    else:
        timed = _Timed(timing, 'serialize', outputs, 'serialize_message')
    for publisher in publishers.values():
        _Timed(timing, 'publish', publisher, 'publish')
    _Timed(timing, 'record', recorder, 'write')
    compute_modes(sim.model, states[-1][1], sim.inputs, out.modal.n_modes)
    modes_t = time.perf_counter()
    for _ in range(5):
        compute_modes(sim.model, states[-1][1], sim.inputs, out.modal.n_modes)
    modes = (time.perf_counter() - modes_t) / 5
    # The first sample makes the templates (and a basis): untimed, as a node's first.
    sim.state = states[0][1]
    out.publish_sample(states[0][0], messages.seconds_to_ns(states[0][0].t))
    for key in timing:
        timing[key] = 0.0
    total = 0.0
    for obs, state in states[1:]:
        sim.state = state          # the modal amplitudes read the state of the sample
        ns = messages.seconds_to_ns(obs.t)
        t = time.perf_counter()
        out.publish_clock(ns)
        out.publish_sample(obs, ns)
        total += time.perf_counter() - t
        executor.spin_once(timeout_sec=0.0)
    if not templates:
        outputs.serialize_message = timed.inner
    out.close()
    executor.shutdown()
    sub_node.destroy_node()
    node.destroy_node()
    rclpy.shutdown(context=sub_ctx)
    rclpy.shutdown(context=ctx)
    n = steps - 1
    result = {key: value / n for key, value in timing.items()}
    result['total'] = total / n
    result['rest'] = result['total'] - sum(timing.values()) / n
    result['advance'] = advance / steps
    result['observe'] = observe / steps
    result['derived'] = derived / steps
    result['solver'] = (advance + observe + derived) / steps
    result['modes'] = modes
    result['recomputations'] = out.modal.recomputations
    result['dt'] = sim.dt
    return result


_SUBSCRIBER = """
import sys
import rclpy
from rclpy.qos import QoSProfile
from flex_deploy_sim.ros import outputs
from flex_deploy_sim.ros.sim_node import message_class
rclpy.init(domain_id=int(sys.argv[1]))
node = rclpy.create_node('bench_viewer')
names = outputs.topic_names()
for key in outputs.STATE_TOPICS:
    node.create_subscription(message_class(outputs.topic_type(key)), names[key],
                             lambda msg: None, QoSProfile(depth=10), raw=True)
print('ready', flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
"""


def bench_rtf(duration, record_path=None, publish_period=0.1, subscribe=False):
    """Run ``SimNode`` at real_time_factor 0 for ``duration`` sim s; return sim / wall.

    ``subscribe``: a viewer in another process subscribes to every state topic (raw bytes),
    and the run starts once the node's publishers see it.
    """
    viewer = None
    if subscribe:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        viewer = subprocess.Popen([sys.executable, '-c', _SUBSCRIBER, str(DOMAIN_ID)],
                                  stdout=subprocess.PIPE, env=env, text=True)
        viewer.stdout.readline()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    params = [Parameter('real_time_factor', value=0.0), Parameter('duration', value=duration),
              Parameter('publish_period', value=publish_period)]
    if record_path:
        params.append(Parameter('record_path', value=str(record_path)))
    node = SimNode(context=ctx, parameter_overrides=params)
    node.stepping.paused = subscribe          # as the ~/pause service does
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        if subscribe:
            deadline = time.monotonic() + 30.0
            pubs = [p for p in node.publishers if p.topic_name in
                    set(outputs.topic_names(node.get_name()).values())]
            while (min(p.get_subscription_count() for p in pubs) == 0
                   and time.monotonic() < deadline):
                executor.spin_once(timeout_sec=0.05)
            node.stepping.paused = False
            node.stepping.pacer.restart()
        executor.spin_once(timeout_sec=1.0)         # the first tick publishes t = 0
        t0 = time.perf_counter()
        sim_0 = node.sim.t
        while not node.done and node.failure is None:
            executor.spin_once(timeout_sec=0.1)
        wall = time.perf_counter() - t0
        sim_t = node.sim.t - sim_0
    finally:
        node.destroy_node()
        executor.shutdown()
        rclpy.shutdown(context=ctx)
        if viewer is not None:
            viewer.send_signal(signal.SIGINT)
            viewer.wait(timeout=10)
    return sim_t / wall


def read_derived(obs):
    """Read the observables an ``Observation`` computes when first read.

    What a batch run writes to its CSV: the hinge error, the tip deflection, the momenta and
    the energies.
    """
    return (obs.hinge_error, obs.tip_deflection, obs.linear_momentum_N,
            obs.angular_momentum_N, obs.energy)


def bench_solver(steps):
    """Return the mean wall time [s] of a batch step: ``Simulation.step()``, all read."""
    sim = Simulation(SCENARIO)
    read_derived(sim.step())
    sim.reset()
    t = time.perf_counter()
    for _ in range(steps):
        read_derived(sim.step())
    return (time.perf_counter() - t) / steps


def main(argv=None):
    """Print the table of the node's costs and the real-time factors reached."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=300, help='steps of the cost part')
    parser.add_argument('--duration', type=float, default=30.0,
                        help='sim seconds of each real-time-factor run')
    parser.add_argument('--repeat', type=int, default=2,
                        help='runs of each real-time factor (alternating)')
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        # The real-time factors first, in a process that has made no other ROS participant
        # yet, the variants alternating so that a slow spell of the machine hits them all.
        rtf = {'solver': [], 'rec': [], 'sub': [], 'none': [], 'half': []}
        dt = Simulation(SCENARIO).dt
        for k in range(args.repeat):
            rtf['solver'].append(dt / bench_solver(args.steps))
            rtf['rec'].append(bench_rtf(args.duration, Path(tmp) / f'rtf_{k}.mcap'))
            rtf['none'].append(bench_rtf(args.duration))
            rtf['half'].append(bench_rtf(args.duration, Path(tmp) / f'rtf_half_{k}.mcap',
                                         publish_period=0.5))
            rtf['sub'].append(bench_rtf(args.duration, subscribe=True))
        parts = bench_parts(args.steps, tmp, templates=True)
        plain = bench_parts(args.steps, tmp, templates=False)
    solver = parts['solver']
    rows = [
        ('solver: Simulation.advance (the step)', 'advance'),
        ('solver: Simulation.observe (poses, hinges)', 'observe'),
        ('solver: hinge error, tip, momenta, energies', 'derived'),
        ('solver: all three (the solver alone, a batch step)', 'solver'),
        ('node: modal amplitudes and frequencies', 'modal'),
        ('node: serialize (7 messages)', 'serialize'),
        ('node: publish bytes (7 topics, 1 subscriber)', 'publish'),
        ('node: record to MCAP (7 messages)', 'record'),
        ('node: the rest (world view, bookkeeping)', 'rest'),
        ('node: total per published sample', 'total'),
    ]
    print(f'scenario {SCENARIO}, dt = {parts["dt"]:g} s, {args.steps} steps, Python '
          f'{sys.version.split()[0]}, {os.cpu_count()} cores')
    print(f'{"part (ms per sample)":<50} {"templates":>10} {"messages":>10} {"of solver":>10}')
    for label, key in rows:
        print(f'{label:<50} {parts[key] * 1e3:10.3f} {plain[key] * 1e3:10.3f} '
              f'{parts[key] / solver:10.1%}')
    print(f'modes: one recomputation (eigensolve) {parts["modes"] * 1e3:.3f} ms; '
          f'{parts["recomputations"]} recomputations over the {args.steps} samples')

    def runs(key):
        return ', '.join(f'{v:.1f}x' for v in rtf[key])

    alone = max(rtf['solver'])
    print(f'real-time factor, real_time_factor 0, publish_period = dt = {dt:g} s, '
          f'{args.duration:g} s of sim time, {args.repeat} runs each:')
    print(f'  solver alone (a batch step)                        {runs("solver")}')
    print(f'  the step alone (Simulation.advance)                {dt / parts["advance"]:.1f}x')
    for key, label in (('rec', 'node, recording (the goal: 150x)'),
                       ('sub', 'node, a viewer subscribed to every state topic'),
                       ('none', 'node, nothing reading or recording (skipped)'),
                       ('half', 'node, recording, publish_period 0.5 s')):
        ratios = ', '.join(f'{v / s:.2f}' for v, s in zip(rtf[key], rtf['solver']))
        print(f'  {label:<50} {runs(key)} ({ratios} of the solver alone)')
    print(f'  best solver alone {alone:.1f}x; best node recording {max(rtf["rec"]):.1f}x')
    return 0


if __name__ == '__main__':
    sys.exit(main())
