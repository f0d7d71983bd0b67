"""The batch command ``python -m flex_deploy_sim``: argument parsing and sub-commands.

Sub-commands:

- ``info``: print the version and the bundled scenarios.
- ``summary RUN.mcap``: check a recording (valid, truncated, corrupt, empty) and print what
  it holds (topics, counts, sim-time span) and the final hub angle, hinge angles and peak
  hinge torques; exit 0 (valid), 3 (truncated) or 1 (corrupt, empty, unreadable).
- ``recover IN OUT``: rewrite a killed or damaged recording into a valid, indexed MCAP
  (:mod:`flex_deploy_sim.recording.recover`).
- ``simulate``: provided by :mod:`flex_deploy_sim.studies.batch` (the FE core) when that module
  exists; it registers itself through ``batch.add_parser(subparsers)``.
- ``modes SCENARIO``: the lowest modes and their kinds
  (:mod:`flex_deploy_sim.studies.modes_command`).
- ``study part1``: the seed report's Part I study (:mod:`flex_deploy_sim.studies.part1`);
  ``study part2`` its Part II studies; ``study hold`` the hub torque that holds the attitude
  during a deployment (:mod:`flex_deploy_sim.studies.hold`); ``study wings`` two wings, one
  late (:mod:`flex_deploy_sim.studies.wings`); ``study springs`` a spring-deployed, latched
  arm (:mod:`flex_deploy_sim.studies.springs`).
- ``plot RUN``: one figure of a run's CSV or MCAP (:mod:`flex_deploy_sim.studies.plot`).
- ``animate RUN.mcap|SCENARIO --out FILE``: a GIF or MP4 of the structure moving
  (:mod:`flex_deploy_sim.studies.animate`).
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
from flex_deploy_sim.studies import animate
from flex_deploy_sim.studies import hold
from flex_deploy_sim.studies import modes_command
from flex_deploy_sim.studies import part1
from flex_deploy_sim.studies import part2
from flex_deploy_sim.studies import plot
from flex_deploy_sim.studies import springs
from flex_deploy_sim.studies import sweep
from flex_deploy_sim.studies import warm_up
from flex_deploy_sim.studies import wings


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


#: Exit codes of ``summary``: a valid file; a truncated one (readable up to its cut, which
#: ``recover`` repairs); a corrupt, empty or unreadable one.
SUMMARY_VALID, SUMMARY_ERROR, SUMMARY_TRUNCATED = 0, 1, 3


def _final_states(scan, records):
    """Count the messages of ``records``; return the last odometry, joint state, peak effort."""
    from rclpy.serialization import deserialize_message

    from flex_deploy_sim.ros.replay import message_class

    last = {}
    peak_effort = None
    for record in records:
        if type(record).__name__ != 'Message':
            continue
        channel = scan.channels[record.channel_id]
        kind = channel.topic.rsplit('/', 1)[-1]
        if not (channel.topic.endswith('/joint_states')
                or channel.topic.endswith('/hub/odometry')):
            continue
        schema = scan.schemas.get(channel.schema_id)
        try:
            msg = deserialize_message(record.data, message_class(schema.name))
        except Exception:   # a type not installed, bytes of another type: no final state
            continue
        last[kind] = msg
        if kind == 'joint_states' and len(msg.effort):
            e = [abs(v) for v in msg.effort]
            peak_effort = e if peak_effort is None else [max(a, b)
                                                         for a, b in zip(peak_effort, e)]
    return last.get('odometry'), last.get('joint_states'), peak_effort


def summarize_recording(path):
    """Return ``(text, scan)``: the summary of an MCAP recording and its check.

    ``text`` (for stdout): the topics, message counts, sim-time span, final hub attitude,
    hinge angles and peak torques of the messages that could be read; ``scan``: the
    :class:`~flex_deploy_sim.recording.scan.McapScan` saying whether the file is valid,
    truncated, corrupt or empty, and where.

    :raises RecordingError: the file cannot be opened.
    """
    import math

    from flex_deploy_sim.recording.scan import McapScan

    scan = McapScan(path)
    odom, js, peak_effort = _final_states(scan, scan.records())
    counts = scan.topic_counts
    meta = {record.name: dict(record.metadata) for record in scan.metadata}
    lines = [f'recording {path}']
    if 'package' in meta:
        lines.append(f'  written by {meta["package"].get("name", "?")} '
                     f'{meta["package"].get("version", "?")}')
    if scan.start_ns is not None:
        lines.append(f'  sim time {scan.start_ns * 1e-9:g} s to {scan.end_ns * 1e-9:g} s, '
                     f'{scan.message_count} messages on {len(counts)} topics')
    else:
        lines.append('  no messages')
    for topic in sorted(counts):
        lines.append(f'    {topic}: {counts[topic]}')
    if odom is not None:
        q = odom.pose.pose.orientation
        yaw = 2.0 * math.atan2(q.z, q.w)
        lines.append(f'  final hub attitude: rotation about z {yaw:+.6f} rad (wrapped)')
    if js is not None:
        for k, name in enumerate(js.name):
            peak = f', peak |torque| {peak_effort[k]:.6g} N m' if peak_effort else ''
            lines.append(f'  {name}: final angle {js.position[k]:.6f} rad{peak}')
    return '\n'.join(lines), scan


def _scan_verdict(scan):
    """Return ``(exit code, stderr text or None)`` of a finished scan (``summary``)."""
    from flex_deploy_sim.recording import scan as scan_mod

    path = scan.path
    if scan.status == scan_mod.VALID:
        return SUMMARY_VALID, None
    if scan.status == scan_mod.TRUNCATED:
        last = ('none' if scan.end_ns is None
                else f'the last logged at t = {scan.end_ns * 1e-9:g} s')
        return SUMMARY_TRUNCATED, (
            f'warning: {path}: truncated: {scan.problem}. {scan.message_count} messages '
            f'recovered ({last}); `python -m flex_deploy_sim recover {path} OUT.mcap` '
            'writes them to a complete, indexed file')
    if scan.status == scan_mod.EMPTY:
        return SUMMARY_ERROR, f'error: {path}: empty: {scan.problem}'
    return SUMMARY_ERROR, (
        f'error: {path}: corrupt: {scan.problem}; the {scan.message_count} messages before '
        'it are counted above')


def _cmd_summary(args):
    """Print the summary of a recording on stdout, its problems on stderr; return the code.

    0: a valid file; 3: truncated (a warning; the counts are of the messages before the
    cut); 1: corrupt (naming the byte offset), empty, or not readable.
    """
    import sys

    from flex_deploy_sim.errors import RecordingError
    try:
        text, scan = summarize_recording(args.recording)
    except RecordingError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return SUMMARY_ERROR
    print(text)
    code, problem = _scan_verdict(scan)
    if problem is not None:
        sys.stdout.flush()
        print(problem, file=sys.stderr)
    return code


def _cmd_recover(args):
    """Rewrite a killed or damaged recording into a valid one; return 0, or 1 if not."""
    import sys

    from flex_deploy_sim.errors import RecordingError
    from flex_deploy_sim.recording.recover import recover
    try:
        result = recover(args.recording, args.output, overwrite=args.overwrite)
    except RecordingError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    print(result.text())
    if result.problem is not None:
        sys.stdout.flush()
        print(f'warning: {result.source}: {result.status}: {result.problem}; what follows '
              'is not in the output', file=sys.stderr)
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
    recover = subparsers.add_parser(
        'recover', help='rewrite a killed or damaged MCAP recording into a valid, indexed one')
    recover.add_argument('recording', help='the .mcap file to read (or its bag folder)')
    recover.add_argument('output', help='the .mcap file to write (or a bag folder)')
    recover.add_argument('--overwrite', action='store_true', help='replace an existing output')
    recover.set_defaults(func=_cmd_recover)
    _add_optional_commands(subparsers)
    modes_command.add_parser(subparsers)
    plot.add_parser(subparsers)
    animate.add_parser(subparsers)
    sweep.add_parser(subparsers)
    warm_up.add_parser(subparsers)
    study = subparsers.add_parser('study', help="the seed report's studies, with figures")
    studies = study.add_subparsers(dest='study', metavar='STUDY')
    studies.required = True
    part1.add_parser(studies)
    hold.add_parser(studies)
    part2.add_parser(studies)
    wings.add_parser(studies)
    springs.add_parser(studies)
    return parser


def main(argv=None):
    """Parse ``argv`` (default: ``sys.argv[1:]``), run the sub-command, return its exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    code = args.func(args)
    return 0 if code is None else int(code)
