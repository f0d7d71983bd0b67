"""The batch command ``python -m flex_deploy_sim``: argument parsing and sub-commands.

Sub-commands:

- ``info``: print the version and the bundled scenarios.
- ``summary RUN.mcap``: print what a recording holds (topics, counts, sim-time span) and the
  final hub angle, hinge angles and peak hinge torques.
- ``simulate``: provided by :mod:`flex_deploy_sim.studies.batch` (the FE core) when that module
  exists; it registers itself through ``batch.add_parser(subparsers)``.
- ``modes SCENARIO``: the lowest modes and their kinds
  (:mod:`flex_deploy_sim.studies.modes_command`).
- ``study part1``: the seed report's Part I study (:mod:`flex_deploy_sim.studies.part1`);
  ``study part2`` its Part II studies; ``study hold`` the hub torque that holds the attitude
  during a deployment (:mod:`flex_deploy_sim.studies.hold`).
- ``plot RUN``: one figure of a run's CSV or MCAP (:mod:`flex_deploy_sim.studies.plot`).
- ``sweep SCENARIO --vary KEY=V1,V2,...``: runs of the product of values, locally or on
  Dask (:mod:`flex_deploy_sim.studies.sweep`).
- ``warm_up``: compile the numba kernels now, once per install
  (:mod:`flex_deploy_sim.studies.warm_up`).

Each sub-command parser sets ``func``, called with the parsed arguments; its return value is
the exit code.
"""

import argparse
import importlib
import importlib.util

from flex_deploy_sim import __version__
from flex_deploy_sim import resources
from flex_deploy_sim.studies import hold
from flex_deploy_sim.studies import modes_command
from flex_deploy_sim.studies import part1
from flex_deploy_sim.studies import part2
from flex_deploy_sim.studies import plot
from flex_deploy_sim.studies import sweep
from flex_deploy_sim.studies import warm_up


def _cmd_info(args):
    """Print the version, the config directory and the bundled scenarios; return 0."""
    print(f'flex_deploy_sim {__version__}')
    print(f'config directory: {resources.config_dir()}')
    scenarios = resources.bundled_scenarios()
    if scenarios:
        print(f'bundled scenarios ({len(scenarios)}):')
        width = max(len(name) for name in scenarios)
        for name, path in scenarios.items():
            print(f'  {name:<{width}}  {path}')
    else:
        print('bundled scenarios: none found')
    return 0


def summarize_recording(path):
    """Return a short text summary of an MCAP recording made by ``sim_node`` or ``--mcap``."""
    import math

    from rclpy.serialization import deserialize_message

    from flex_deploy_sim.recording import recorder
    from flex_deploy_sim.ros.replay import message_class

    counts = {}
    t_first = t_last = None
    last = {}
    peak_effort = None
    for topic, msg_type, log_ns, data, _ in recorder.read_messages(path):
        counts[topic] = counts.get(topic, 0) + 1
        t_first = log_ns if t_first is None else min(t_first, log_ns)
        t_last = log_ns if t_last is None else max(t_last, log_ns)
        if topic.endswith('/joint_states') or topic.endswith('/hub/odometry'):
            msg = deserialize_message(data, message_class(msg_type))
            last[topic.rsplit('/', 1)[-1]] = msg
            if topic.endswith('/joint_states') and len(msg.effort):
                e = [abs(v) for v in msg.effort]
                peak_effort = e if peak_effort is None else [max(a, b)
                                                             for a, b in zip(peak_effort, e)]
    meta = recorder.read_metadata(path)
    lines = [f'recording {path}']
    if 'package' in meta:
        lines.append(f'  written by {meta["package"].get("name", "?")} '
                     f'{meta["package"].get("version", "?")}')
    if t_first is not None:
        lines.append(f'  sim time {t_first * 1e-9:g} s to {t_last * 1e-9:g} s, '
                     f'{sum(counts.values())} messages on {len(counts)} topics')
    for topic in sorted(counts):
        lines.append(f'    {topic}: {counts[topic]}')
    odom = last.get('odometry')
    if odom is not None:
        q = odom.pose.pose.orientation
        yaw = 2.0 * math.atan2(q.z, q.w)
        lines.append(f'  final hub attitude: rotation about z {yaw:+.6f} rad (wrapped)')
    js = last.get('joint_states')
    if js is not None:
        for k, name in enumerate(js.name):
            peak = f', peak |torque| {peak_effort[k]:.6g} N m' if peak_effort else ''
            lines.append(f'  {name}: final angle {js.position[k]:.6f} rad{peak}')
    return '\n'.join(lines)


def _cmd_summary(args):
    """Print the summary of a recording; return 0, or 1 when it cannot be read."""
    from flex_deploy_sim.errors import RecordingError
    try:
        print(summarize_recording(args.recording))
    except RecordingError as exc:
        print(f'error: {exc}')
        return 1
    return 0


def _add_optional_commands(subparsers):
    """Register sub-commands of modules that may not exist yet (``batch``: ``simulate``)."""
    if importlib.util.find_spec('flex_deploy_sim.studies.batch') is not None:
        batch = importlib.import_module('flex_deploy_sim.studies.batch')
        batch.add_parser(subparsers)


def build_parser():
    """Return the argument parser of the batch command, with every available sub-command."""
    parser = argparse.ArgumentParser(
        prog='python -m flex_deploy_sim',
        description='Deployment dynamics of flexible space structures: batch command.')
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    subparsers.required = True
    info = subparsers.add_parser('info', help='print the version and the bundled scenarios')
    info.set_defaults(func=_cmd_info)
    summary = subparsers.add_parser('summary', help='summarise an MCAP recording')
    summary.add_argument('recording', help='the .mcap file')
    summary.set_defaults(func=_cmd_summary)
    _add_optional_commands(subparsers)
    modes_command.add_parser(subparsers)
    plot.add_parser(subparsers)
    sweep.add_parser(subparsers)
    warm_up.add_parser(subparsers)
    study = subparsers.add_parser('study', help="the seed report's studies, with figures")
    studies = study.add_subparsers(dest='study', metavar='STUDY')
    studies.required = True
    part1.add_parser(studies)
    hold.add_parser(studies)
    part2.add_parser(studies)
    return parser


def main(argv=None):
    """Parse ``argv`` (default: ``sys.argv[1:]``), run the sub-command, return its exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    code = args.func(args)
    return 0 if code is None else int(code)
