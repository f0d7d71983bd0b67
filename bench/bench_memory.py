"""Benchmark: peak memory of long batch runs, and what a SIGKILL of a recorder loses.

Run from the checkout::

    .venv/bin/python bench/bench_memory.py [--hours 1 10] [--set KEY=VALUE ...] [--kill9]

1. ``peak_memory(hours)``: the peak resident memory (``ru_maxrss`` of the process) of
   ``python -m flex_deploy_sim simulate SCENARIO --set duration=<hours * 3600> --csv FILE
   --mcap FILE`` on the default scenario (two-bar Case 1, 4 elements per bar, dt = 0.1 s:
   36,000 samples a simulated hour), run in a child process; with the wall time, the rows
   and the file sizes. Printed for each ``--hours`` (default 1 and 10), and the growth per
   simulated hour between the first two. Before the streaming batch (issue 12) it grew by
   about 150 MB a simulated hour. A 10-hour run takes about ten times the 1-hour one
   (minutes to an hour of wall time, see the printed figures); ``--set model=rigid --set
   solver.dt=0.5`` gives a quick check.
2. ``recorder_kill_loss(flush_period)`` (with ``--kill9``): a child records a small message
   every 5 ms through ``McapRecorder`` (stamped with the system-wide monotonic clock), is
   killed with SIGKILL after ``seconds``; the loss is the wall time between the kill and the
   newest message read back from the file. With ``flush_period`` 0 (chunks by size only,
   rosbag2's behaviour) the loss is everything not yet in a 768 KiB chunk.

Both functions are importable (``bench/bench_faults.py`` combines them with the node's).
"""

import argparse
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

from flex_deploy_sim.recording import recorder  # noqa: E402

SCENARIO = 'case1_2bar_L1_iratio5'

_PEAK_RSS = ('import resource, sys, time\n'
             'from flex_deploy_sim.studies.cli import main\n'
             't0 = time.perf_counter()\n'
             'code = main(sys.argv[1:])\n'
             'print("bench: peak RSS kB", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,'
             ' "wall s", time.perf_counter() - t0)\n'
             'sys.exit(code)\n')


def _child_env():
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT)] + [
        p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    return env


def peak_memory(hours, scenario=SCENARIO, overrides=(), workdir=None):
    """Run a batch of ``hours`` simulated hours with ``--csv`` and ``--mcap``; measure it.

    Returns a dict: ``hours``, ``peak_rss_mb`` (peak resident memory of the child process
    [MB]), ``wall_s`` (its run time [s]), ``rows`` (CSV data rows), ``csv_mb`` and
    ``mcap_mb`` (file sizes [MB]). The files go to ``workdir`` (default a temporary
    directory, removed afterwards).

    Raises:
        RuntimeError: the command failed (its output is in the message).
    """
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        table, path = Path(tmp, 'run.csv'), Path(tmp, 'run.mcap')
        argv = [sys.executable, '-c', _PEAK_RSS, 'simulate', scenario,
                '--set', f'duration={hours * 3600.0!r}']
        for item in overrides:
            argv += ['--set', item]
        argv += ['--csv', str(table), '--mcap', str(path), '--quiet']
        proc = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT,
                              env=_child_env())
        match = re.search(r'bench: peak RSS kB (\d+) wall s ([0-9.e+-]+)', proc.stdout)
        if proc.returncode != 0 or match is None:
            raise RuntimeError(f'{" ".join(argv[3:])} failed ({proc.returncode}):\n'
                               f'{proc.stdout[-2000:]}{proc.stderr[-2000:]}')
        with open(table, 'rb') as handle:
            rows = sum(1 for _ in handle) - 1
        return {'hours': hours, 'peak_rss_mb': int(match.group(1)) / 1024.0,
                'wall_s': float(match.group(2)), 'rows': rows,
                'csv_mb': table.stat().st_size / 2**20, 'mcap_mb': path.stat().st_size / 2**20}


_RECORD_UNTIL_KILLED = (
    'import sys, time\n'
    'from rclpy.serialization import serialize_message\n'
    'from std_msgs.msg import String\n'
    'from flex_deploy_sim.recording.recorder import McapRecorder\n'
    'rec = McapRecorder(sys.argv[1], flush_period=float(sys.argv[2]))\n'
    'rec.add_topic("/tick", "std_msgs/msg/String")\n'
    'print("recording", flush=True)\n'
    'i = 0\n'
    'while True:\n'
    '    rec.write("/tick", serialize_message(String(data=str(i))), time.monotonic_ns())\n'
    '    i += 1\n'
    '    time.sleep(0.005)\n')


def recorder_kill_loss(flush_period=recorder.DEFAULT_FLUSH_PERIOD, seconds=5.0):
    """Kill a recording child with SIGKILL after ``seconds``; return what it lost.

    Returns a dict: ``flush_period`` [s], ``kept`` (messages read back), ``loss_s`` (wall
    time from the newest message kept to the kill [s]; the whole run when nothing was
    kept).
    """
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, 'killed.mcap')
        proc = subprocess.Popen([sys.executable, '-c', _RECORD_UNTIL_KILLED, str(path),
                                 repr(float(flush_period))], stdout=subprocess.PIPE,
                                text=True, env=_child_env())
        try:
            proc.stdout.readline()
            started = time.monotonic_ns()
            time.sleep(seconds)
            killed = time.monotonic_ns()
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        times = [t for _, _, t, _, _ in recorder.read_messages(path)]
        newest = times[-1] if times else started
        return {'flush_period': float(flush_period), 'kept': len(times),
                'loss_s': (killed - newest) * 1e-9}


def main(argv=None):
    """Print the peak memory of each ``--hours`` run (and, with ``--kill9``, the loss)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--hours', type=float, nargs='+', default=[1.0, 10.0],
                        help='simulated hours of each run (default 1 10)')
    parser.add_argument('--scenario', default=SCENARIO)
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='scenario override, e.g. model=rigid (repeatable)')
    parser.add_argument('--kill9', action='store_true',
                        help='also measure the SIGKILL loss of the recorder')
    args = parser.parse_args(argv)
    print(f'scenario {args.scenario} {" ".join(args.set)}, simulate --csv --mcap')
    results = []
    for hours in args.hours:
        r = peak_memory(hours, args.scenario, args.set)
        results.append(r)
        print(f'  {r["hours"]:g} h sim time: peak RSS {r["peak_rss_mb"]:.1f} MB, '
              f'{r["rows"]} rows, CSV {r["csv_mb"]:.1f} MB, MCAP {r["mcap_mb"]:.1f} MB, '
              f'{r["wall_s"]:.0f} s wall', flush=True)
    if len(results) > 1 and results[1]['hours'] != results[0]['hours']:
        a, b = results[0], results[1]
        growth = (b['peak_rss_mb'] - a['peak_rss_mb']) / (b['hours'] - a['hours'])
        print(f'  growth: {growth:+.2f} MB per simulated hour '
              f'({100.0 * (b["peak_rss_mb"] / a["peak_rss_mb"] - 1.0):+.1f} % from '
              f'{a["hours"]:g} h to {b["hours"]:g} h)')
    if args.kill9:
        for period in (recorder.DEFAULT_FLUSH_PERIOD, 0.0):
            r = recorder_kill_loss(period)
            print(f'  SIGKILL after 5 s, flush_period {r["flush_period"]:g} s: '
                  f'{r["kept"]} messages kept, {r["loss_s"]:.2f} s of wall time lost')
    return 0


if __name__ == '__main__':
    sys.exit(main())
