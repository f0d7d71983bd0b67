"""Benchmark of the faults of issue 12: a command flood, long runs' memory, a kill -9.

Run from the checkout::

    .venv/bin/python bench/bench_faults.py [--flood-seconds 60] [--hours 1 10] [--kill-seconds 30]

Prints, in this order (each part can be skipped with ``--skip flood|memory|kill``):

1. The flood (``bench_flood.flood``): ``~/hinge_commands`` and ``~/hinge_targets`` at
   1 kHz for ``--flood-seconds`` wall seconds into the default ``sim_node``: the fractions
   received, applied (or superseded by a newer target of the same burst) and lost, and the
   planning time per command.
2. Peak memory (``bench_memory.peak_memory``): the peak resident memory of a batch run
   (``simulate --csv --mcap``, default scenario, a sample every step) of each of ``--hours``
   simulated hours, and the growth between them (flat: the batch streams).
3. The kill -9 loss (``node_kill_loss``): a ``sim_node`` recording at real time (its default
   parameters, the issue's setting) is killed with SIGKILL after ``--kill-seconds``; the
   loss is the wall time between the newest sample read back from its file and the newest
   sample a subscriber here had received when it was killed (sim time over the real-time
   factor), with ``record_flush_period`` 1.0 and 0 (chunks by size only, rosbag2's way).
"""

import argparse
import os
from pathlib import Path
import platform
import signal
import subprocess
import sys
import tempfile
import time

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))
sys.path.insert(0, str(BENCH.parent))
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

import bench_flood  # noqa: E402
import bench_memory  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from flex_deploy_sim.recording.recorder import read_messages  # noqa: E402

KILL_DOMAIN = 20 + os.getpid() % 3


def _stamp_s(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def node_kill_loss(flush_period=1.0, seconds=30.0, rtf=1.0):
    """SIGKILL a recording ``sim_node`` after ``seconds`` of wall time; return the loss.

    Returns a dict: ``flush_period`` [wall s], ``sim_at_kill`` (the newest joint-state stamp
    received here [s]), ``sim_kept`` (the newest one in the file [s], or None), ``loss_s``
    (the difference over ``rtf``: wall seconds of samples lost; the whole run if none kept).
    """
    name = f'bench_kill_{os.getpid()}'
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, 'killed.mcap')
        argv = [sys.executable, '-m', 'flex_deploy_sim.ros.sim_node', '--ros-args',
                '-r', f'__node:={name}', '-p', f'real_time_factor:={rtf!r}',
                '-p', f'record_flush_period:={float(flush_period)!r}',
                '-p', f'record_path:={path}']
        env = dict(os.environ, ROS_DOMAIN_ID=str(KILL_DOMAIN),
                   PYTHONPATH=str(BENCH.parent))
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=KILL_DOMAIN)
        node = rclpy.create_node('bench_kill_probe', context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        received = []
        node.create_subscription(JointState, f'/{name}/joint_states', received.append,
                                 QoSProfile(depth=100))
        proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        try:
            while not received and proc.poll() is None:
                executor.spin_once(timeout_sec=0.05)
            end = time.monotonic() + seconds
            while time.monotonic() < end and proc.poll() is None:
                executor.spin_once(timeout_sec=0.01)
            at_kill = _stamp_s(received[-1]) if received else 0.0
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            executor.shutdown()
            node.destroy_node()
            rclpy.shutdown(context=ctx)
        kept = [_stamp_s(deserialize_message(data, JointState))
                for topic, _, _, data, _ in read_messages(path) if topic.endswith('/joint_states')]
    newest = kept[-1] if kept else None
    return {'flush_period': float(flush_period), 'sim_at_kill': at_kill, 'sim_kept': newest,
            'loss_s': (at_kill - (newest or 0.0)) / rtf}


def main(argv=None):
    """Run the three parts (module docstring) and print their figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--flood-seconds', type=float, default=60.0)
    parser.add_argument('--hours', type=float, nargs='+', default=[1.0, 10.0])
    parser.add_argument('--kill-seconds', type=float, default=30.0)
    parser.add_argument('--kill-rtf', type=float, default=1.0)
    parser.add_argument('--skip', nargs='*', default=[], choices=['flood', 'memory', 'kill'])
    args = parser.parse_args(argv)
    print(f'bench_faults: Python {platform.python_version()}, {os.cpu_count()} cores, '
          f'{platform.machine()}, load average {os.getloadavg()[0]:.1f}', flush=True)
    if 'flood' not in args.skip:
        for topic in sorted(bench_flood.TOPICS):
            r = bench_flood.flood(topic, 1000.0, args.flood_seconds)
            print('\n'.join(bench_flood.report(r)), flush=True)
    if 'memory' not in args.skip:
        results = []
        for hours in args.hours:
            r = bench_memory.peak_memory(hours)
            results.append(r)
            print(f'batch {hours:g} h of sim time: peak RSS {r["peak_rss_mb"]:.1f} MB '
                  f'({r["rows"]} rows; CSV {r["csv_mb"]:.1f} MB, MCAP {r["mcap_mb"]:.1f} MB; '
                  f'{r["wall_s"]:.0f} s wall)', flush=True)
        if len(results) > 1:
            a, b = results[0], results[-1]
            print(f'  peak memory {100 * (b["peak_rss_mb"] / a["peak_rss_mb"] - 1):+.1f} % from '
                  f'{a["hours"]:g} h to {b["hours"]:g} h', flush=True)
    if 'kill' not in args.skip:
        for period in (1.0, 0.0):
            r = node_kill_loss(period, args.kill_seconds, args.kill_rtf)
            kept = 'nothing' if r['sim_kept'] is None else f'samples to {r["sim_kept"]:.1f} s'
            print(f'kill -9 of a recording sim_node ({args.kill_rtf:g}x real time, '
                  f'record_flush_period '
                  f'{period:g} s) at sim time {r["sim_at_kill"]:.1f} s: {kept} kept, '
                  f'{r["loss_s"]:.2f} s of wall time lost', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
