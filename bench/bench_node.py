"""Benchmark of ``sim_node``: its own cost per published sample against the solver's step.

Run from the checkout: ``.venv/bin/python bench/bench_node.py [--steps N] [--duration S]``.

1. The solver: the mean wall time of ``Simulation.step()`` on the default scenario (two-bar
   Case 1, 4 elements per bar, dt = 0.1 s); it includes the façade's observation.
2. The node's work per published sample, split into building the messages (with the modal
   amplitudes; the occasional mode recomputation is timed apart), serializing them,
   publishing the bytes (a real rclpy publisher with one subscriber in another context of
   the same process) and writing them to an MCAP recording. A sample is ``/clock``,
   odometry, bar poses, joint states, modal amplitudes and frequencies, markers and
   diagnostics.
3. The real-time factor the node reaches with ``real_time_factor: 0`` on the default
   scenario: sim time over wall time of a run of ``--duration`` sim seconds, with the
   default ``publish_period`` 0.1 s (a sample every step) without and with recording, and
   with ``publish_period`` 0.5 s and recording.
"""

import argparse
import os
from pathlib import Path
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
from rclpy.serialization import serialize_message  # noqa: E402

from flex_deploy_sim.fem.modes import compute_modes  # noqa: E402
from flex_deploy_sim.recording.recorder import McapRecorder  # noqa: E402
from flex_deploy_sim.ros import messages  # noqa: E402
from flex_deploy_sim.ros import outputs  # noqa: E402
from flex_deploy_sim.ros.sim_node import message_class, SimNode  # noqa: E402
from flex_deploy_sim.simulation import Simulation  # noqa: E402

SCENARIO = 'case1_2bar_L1_iratio5'
DOMAIN_ID = 99


def _build_sample(out, sim, obs, ns):
    """Return the messages of one sample as ``[(key, msg)]`` (what ``Outputs`` builds)."""
    view = messages.world_view(obs, out.mean_motion)
    freqs, amps = out.modal.update(sim, obs.hinge_angles)
    values = outputs.solver_values(obs, obs.angular_momentum_N)
    return [
        ('clock', messages.clock(ns)),
        ('odometry', messages.odometry(view, ns, 'world', 'hub')),
        ('poses', messages.pose_array(view, ns, 'world')),
        ('joint_states', messages.joint_state(out.hinge_names, obs, ns)),
        ('modal_amplitudes', messages.labelled_array(amps)),
        ('modal_frequencies', messages.labelled_array(freqs)),
        ('markers', messages.markers(view, ns, 'world', out.bar_slices, out.hub_size,
                                     out.line_width)),
        ('diagnostics', messages.diagnostic_array(ns, 'ok', 'running', values)),
    ]


def bench_parts(steps, tmp):
    """Time the solver step and each part of the node's per-sample work; return a dict."""
    sim = Simulation(SCENARIO)
    sim.step()                            # load (or compile) the kernels, untimed
    sim.reset()
    observations = []
    t0 = time.perf_counter()
    for _ in range(steps):
        observations.append((sim.step(), sim.state))
    solver = (time.perf_counter() - t0) / steps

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
    recorder = McapRecorder(Path(tmp) / 'bench.mcap')
    out = outputs.Outputs(sim, recorder=recorder)

    timing = {'build': 0.0, 'serialize': 0.0, 'publish': 0.0, 'record': 0.0}
    out.modal.update(sim, observations[0][0].hinge_angles)       # warm-up
    t = time.perf_counter()
    for _ in range(5):
        compute_modes(sim.model, sim.state, sim.inputs, out.modal.n_modes)
    modes = (time.perf_counter() - t) / 5
    for obs, state in observations:
        sim.state = state          # the modal amplitudes read the state of the sample
        ns = messages.seconds_to_ns(obs.t)
        t = time.perf_counter()
        sample = _build_sample(out, sim, obs, ns)
        timing['build'] += time.perf_counter() - t
        t = time.perf_counter()
        data = [(key, serialize_message(msg)) for key, msg in sample]
        timing['serialize'] += time.perf_counter() - t
        t = time.perf_counter()
        for key, payload in data:
            publishers[key].publish(payload)
        timing['publish'] += time.perf_counter() - t
        t = time.perf_counter()
        for key, payload in data:
            recorder.write(names[key], payload, ns)
        timing['record'] += time.perf_counter() - t
        executor.spin_once(timeout_sec=0.0)
    recorder.close()
    executor.shutdown()
    sub_node.destroy_node()
    node.destroy_node()
    rclpy.shutdown(context=sub_ctx)
    rclpy.shutdown(context=ctx)
    result = {key: value / steps for key, value in timing.items()}
    result['solver'] = solver
    result['modes'] = modes
    result['recomputations'] = out.modal.recomputations
    result['dt'] = sim.dt
    return result


def bench_rtf(duration, record_path=None, publish_period=0.1):
    """Run ``SimNode`` at real_time_factor 0 for ``duration`` sim s; return sim / wall."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    params = [Parameter('real_time_factor', value=0.0), Parameter('duration', value=duration),
              Parameter('publish_period', value=publish_period)]
    if record_path:
        params.append(Parameter('record_path', value=str(record_path)))
    node = SimNode(context=ctx, parameter_overrides=params)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.spin_once(timeout_sec=1.0)         # the first tick publishes t = 0
    t0 = time.perf_counter()
    while not node.done and node.failure is None:
        executor.spin_once(timeout_sec=0.1)
    wall = time.perf_counter() - t0
    sim_t = node.sim.t
    node.destroy_node()
    executor.shutdown()
    rclpy.shutdown(context=ctx)
    return sim_t / wall


def main(argv=None):
    """Print the table of the node's costs and the real-time factor reached."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=200, help='steps of the cost part')
    parser.add_argument('--duration', type=float, default=30.0,
                        help='sim seconds of each real-time-factor run')
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        parts = bench_parts(args.steps, tmp)
        rtf = bench_rtf(args.duration)
        rtf_rec = bench_rtf(args.duration, Path(tmp) / 'rtf.mcap')
        rtf_half = bench_rtf(args.duration, Path(tmp) / 'rtf_half.mcap', publish_period=0.5)
    node_cost = sum(parts[k] for k in ('build', 'serialize', 'publish', 'record'))
    rows = [
        ('solver step (Simulation.step, with observe)', parts['solver']),
        ('node: build messages (incl. modal amplitudes)', parts['build']),
        ('node: serialize (8 messages)', parts['serialize']),
        ('node: publish bytes (8 topics, 1 subscriber)', parts['publish']),
        ('node: record to MCAP (8 messages)', parts['record']),
        ('node: total per published sample', node_cost),
        ('modes: one recomputation (eigensolve)', parts['modes']),
    ]
    print(f'scenario {SCENARIO}, dt = {parts["dt"]:g} s, {args.steps} steps, Python '
          f'{sys.version.split()[0]}, {os.cpu_count()} cores')
    print(f'{"part":<50} {"ms":>9} {"of a step":>10}')
    for label, seconds in rows:
        print(f'{label:<50} {seconds * 1e3:9.3f} {seconds / parts["solver"]:9.1%}')
    print(f'mode recomputations over the {args.steps} samples: {parts["recomputations"]}')
    print(f'real-time factor with real_time_factor 0: solver alone '
          f'{parts["dt"] / parts["solver"]:.1f}x; node publishing every step (publish_period '
          f'0.1 s) {rtf:.1f}x, recording too {rtf_rec:.1f}x; publish_period 0.5 s and '
          f'recording {rtf_half:.1f}x')
    return 0


if __name__ == '__main__':
    sys.exit(main())
