"""Benchmark of ``sim_node``'s command intake under a flood of hinge targets (issue 12).

Run from the checkout: ``.venv/bin/python bench/bench_flood.py [--duration 60] [--rate 1000]
[--topic hinge_commands|hinge_targets|both] [--publisher-depth 10]``.

The simulator node (the default scenario, ``real_time_factor`` 1, default parameters) spins
in this process; a publisher node in a child process floods ``~/hinge_commands``
(std_msgs/Float64MultiArray) or ``~/hinge_targets`` (sensor_msgs/JointState) at ``--rate``
commands per second for ``--duration`` wall seconds, each a new target in [-1, 1] rad (the
hinge is moving when most of them arrive, the costly case to plan). When the publisher is
done the node is spun two more seconds, then the intake's counters
(``CommandIntake.stats()``) are read. Printed per run: the commands sent, and the fractions
of them received, applied, superseded, rejected and reported lost; the planning time per
planned command (``HingeCommander.plan_seconds``, wall, and ``plan_cpu_seconds``, the
thread's CPU time: mean and 99th percentile) and the planning time per received command;
the node's wall time in the command callbacks per command; the sim time reached and the
real-time factor achieved during the flood.

``flood(topic, rate_hz, duration_s)`` returns those figures as a dict, for
bench/bench_faults.py.
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

from flex_deploy_sim.ros.sim_node import SimNode  # noqa: E402

#: The topics this bench floods: name -> command kind.
TOPICS = {'hinge_commands': 'array', 'hinge_targets': 'targets'}
HINGE = 'bar2_hinge'          # the default scenario's one hinge
DOMAIN_ID = 10 + os.getpid() % 3
DRAIN_S = 2.0                 # wall seconds the node spins after the publisher is done
MATCH_TIMEOUT_S = 30.0


def _message(kind, target):
    """Return the command message of ``kind`` for one target [rad]."""
    if kind == 'array':
        from std_msgs.msg import Float64MultiArray

        return Float64MultiArray(data=[target])
    from sensor_msgs.msg import JointState

    return JointState(name=[HINGE], position=[target])


def publish(topic, rate_hz, duration_s, domain_id, namespace, depth):
    """Publish ``rate_hz`` commands a second on ``topic`` for ``duration_s``; return the count.

    The child process of :func:`flood`: waits for the node's subscription (and one second
    more, for the match to settle on both sides), then publishes on a fixed schedule (the
    commands due are sent, then it sleeps until the next one is due).
    """
    kind = TOPICS[topic]
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node('flood_publisher', context=ctx)
    try:
        name = f'{namespace}/sim_node/{topic}'
        pub = node.create_publisher(type(_message(kind, 0.0)), name,
                                    QoSProfile(depth=depth,
                                               reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + MATCH_TIMEOUT_S
        while pub.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                raise RuntimeError(f'no subscriber on {name} after {MATCH_TIMEOUT_S} s')
            time.sleep(0.05)
        time.sleep(1.0)
        rng = np.random.default_rng(12)
        n = int(round(rate_hz * duration_s))
        targets = rng.uniform(-1.0, 1.0, n)
        messages = [_message(kind, float(x)) for x in targets]
        start = time.perf_counter()
        sent = 0
        while sent < n:
            due = min(n, int((time.perf_counter() - start) * rate_hz) + 1)
            while sent < due:
                pub.publish(messages[sent])
                sent += 1
            wait = start + sent / rate_hz - time.perf_counter()
            if wait > 0.0:
                time.sleep(wait)
        return {'sent': sent, 'publish_seconds': time.perf_counter() - start}
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _percentile(values, q):
    return float(np.percentile(values, q)) if len(values) else float('nan')


def flood(topic, rate_hz, duration_s, publisher_depth=10, domain_id=DOMAIN_ID):
    """Flood the node's ``topic`` (``TOPICS``) at ``rate_hz`` for ``duration_s``; return figures.

    Returns a dict: ``scenario``, ``topic``, ``rate_hz``, ``duration_s``, ``sent``; the intake's
    ``stats()`` (``commands_received``, ``commands_applied``, ``commands_rejected``,
    ``commands_superseded``, ``commands_lost``); the fractions of ``sent``
    (``received_fraction``, ``applied_fraction``, ``superseded_fraction``,
    ``effective_fraction`` = applied + superseded, ``rejected_fraction``,
    ``lost_fraction``, None when the RMW does not report losses); the planning times [s]
    ``plan_mean_s``, ``plan_p99_s`` (wall, per planned command), ``plan_cpu_mean_s``,
    ``plan_cpu_p99_s`` (thread CPU), ``plan_per_received_s`` (all planning over the
    commands received), ``plans``; ``callback_per_received_s`` (the wall time in the
    command callbacks per command), ``batches``; ``sim_time_s`` and ``achieved_rtf`` of the
    flood. Raises RuntimeError if the publisher fails.
    """
    if topic not in TOPICS:
        raise ValueError(f'topic must be one of {sorted(TOPICS)}, got {topic!r}')
    namespace = f'/bench_flood_{os.getpid()}'
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = None
    try:
        node = SimNode(context=ctx, namespace=namespace)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        child = subprocess.Popen(
            [sys.executable, __file__, '--publish', topic, '--rate', str(rate_hz),
             '--duration', str(duration_s), '--domain', str(domain_id), '--namespace',
             namespace, '--publisher-depth', str(publisher_depth)],
            stdout=subprocess.PIPE, text=True)
        sub = node.commands.subscriptions[TOPICS[topic]]
        while child.poll() is None and node.count_publishers(sub.topic_name) == 0:
            executor.spin_once(timeout_sec=0.05)
        t_sim0, t_wall0 = node.sim.t, time.monotonic()
        while child.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        t_sim1, t_wall1 = node.sim.t, time.monotonic()
        end = time.monotonic() + DRAIN_S
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        out, _ = child.communicate()
        if child.returncode != 0:
            raise RuntimeError(f'the publisher failed with exit code {child.returncode}')
        published = json.loads(out.strip().splitlines()[-1])
        stats = node.commands.stats()
        plans = np.array(node.commander.plan_seconds)
        plans_cpu = np.array(node.commander.plan_cpu_seconds)
        sent = published['sent']
        received = stats['commands_received']
        lost = stats['commands_lost']
        return {
            'scenario': node.sim.scenario.name, 'topic': topic, 'rate_hz': rate_hz,
            'duration_s': duration_s, 'sent': sent,
            'publish_seconds': published['publish_seconds'], **stats,
            'received_fraction': received / sent,
            'applied_fraction': stats['commands_applied'] / sent,
            'superseded_fraction': stats['commands_superseded'] / sent,
            'effective_fraction': (stats['commands_applied']
                                   + stats['commands_superseded']) / sent,
            'rejected_fraction': stats['commands_rejected'] / sent,
            'lost_fraction': None if lost < 0 else lost / sent,
            'plans': len(plans),
            'plan_mean_s': float(plans.mean()) if len(plans) else float('nan'),
            'plan_p99_s': _percentile(plans, 99),
            'plan_cpu_mean_s': float(plans_cpu.mean()) if len(plans) else float('nan'),
            'plan_cpu_p99_s': _percentile(plans_cpu, 99),
            'plan_per_received_s': float(plans.sum()) / max(received, 1),
            'callback_per_received_s': node.commands.busy_seconds / max(received, 1),
            'batches': node.commands.batches,
            'sim_time_s': t_sim1 - t_sim0,
            'achieved_rtf': (t_sim1 - t_sim0) / max(t_wall1 - t_wall0, 1e-9),
        }
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.shutdown(context=ctx)


def report(result):
    """Return the printed lines of one :func:`flood` result."""
    r = result
    lost = ('not reported (RMW without the message-lost event)' if r['lost_fraction'] is None
            else f'{r["commands_lost"]} ({r["lost_fraction"]:.2%})')
    return [
        f'~/{r["topic"]} at {r["rate_hz"]:g} Hz for {r["duration_s"]:g} s (scenario '
        f'{r["scenario"]}): sent {r["sent"]} (in {r["publish_seconds"]:.2f} s)',
        f'  received   {r["commands_received"]:7d}  {r["received_fraction"]:8.2%}',
        f'  applied    {r["commands_applied"]:7d}  {r["applied_fraction"]:8.2%}',
        f'  superseded {r["commands_superseded"]:7d}  {r["superseded_fraction"]:8.2%}'
        f'  (applied + superseded {r["effective_fraction"]:.2%})',
        f'  rejected   {r["commands_rejected"]:7d}  {r["rejected_fraction"]:8.2%}',
        f'  lost       {lost}',
        f'  planning per planned command ({r["plans"]} plans): wall mean '
        f'{r["plan_mean_s"] * 1e3:.3f} ms, p99 {r["plan_p99_s"] * 1e3:.3f} ms; CPU mean '
        f'{r["plan_cpu_mean_s"] * 1e3:.3f} ms, p99 {r["plan_cpu_p99_s"] * 1e3:.3f} ms',
        f'  planning per received command {r["plan_per_received_s"] * 1e3:.3f} ms; command '
        f'callbacks per received command {r["callback_per_received_s"] * 1e3:.3f} ms '
        f'({r["batches"]} callbacks)',
        f'  sim time during the flood {r["sim_time_s"]:.1f} s, real-time factor '
        f'{r["achieved_rtf"]:.3f} (requested 1)',
    ]


def main(argv=None):
    """Run the floods of the command line and print their figures (module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0,
                        help='wall seconds of each flood [60]')
    parser.add_argument('--rate', type=float, default=1000.0,
                        help='commands per second [1000]')
    parser.add_argument('--topic', choices=sorted(TOPICS) + ['both'], default='both',
                        help='the topic to flood [both, one run each]')
    parser.add_argument('--publisher-depth', type=int, default=10,
                        help="the publisher's queue depth (reliable) [10]")
    parser.add_argument('--publish', choices=sorted(TOPICS), help=argparse.SUPPRESS)
    parser.add_argument('--domain', type=int, default=DOMAIN_ID, help=argparse.SUPPRESS)
    parser.add_argument('--namespace', default='', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.publish:
        print(json.dumps(publish(args.publish, args.rate, args.duration, args.domain,
                                 args.namespace, args.publisher_depth)))
        return 0
    topics = sorted(TOPICS) if args.topic == 'both' else [args.topic]
    print(f'bench_flood: Python {sys.version.split()[0]}, {os.cpu_count()} cores, RMW '
          f'{rclpy.get_rmw_implementation_identifier()}, publisher depth '
          f'{args.publisher_depth}')
    for topic in topics:
        for line in report(flood(topic, args.rate, args.duration, args.publisher_depth,
                                 args.domain)):
            print(line, flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
