"""The ``replay`` executable: republish a recorded run (MCAP) at its recorded timing.

``ros2 run flex_deploy_sim replay RUN.mcap [--rate R] [--loop] [--topics T ...] [--clock]
[--delay S] [--wait-subscribers N] [--wait-topics T ...] [--wait-timeout S]``

Every recorded channel (or those named by ``--topics``) gets a publisher of the recorded type
with the recorded QoS (the channel's ``offered_qos_profiles``; depth 10, reliable, volatile if
it has none). The recorded serialized bytes are published as they are, message ``i`` at
``start + (t_i - t_0) / rate`` on the steady clock, where ``t_i`` is its log time: each
message is scheduled against the start instant, so delays do not accumulate. With
``--clock``, a ``rosgraph_msgs/Clock`` carrying the log time goes out on ``/clock`` before
each message whose log time differs from the last one sent, unless the recording has a
``/clock`` topic of its own that is being replayed (then that is replayed as recorded).

Before the first message the replay waits until each topic it waits on has
``--wait-subscribers`` subscribers (or ``--wait-timeout`` seconds have passed), then
``--delay`` seconds. It waits on the topics named by ``--wait-topics``; by default on every
replayed topic except the simulator's command inputs (``~/hinge_targets``,
``~/hinge_trajectory``, ``~/hinge_commands``, ``~/hub/wrench``, ``~/hinge_efforts``: only a
running simulator subscribes to those) and ``/clock``. The node's ``~/events`` (resets,
latches) are replayed with the rest. At the end
it prints the number of messages published per topic. The file is checked first
(:func:`readable`): a missing, empty, corrupt (a CRC mismatch, a bad record: the byte
offset is named) or non-MCAP file is an error (exit code 1) and nothing is replayed; a
truncated one (a killed recorder) replays the messages before the cut, with a warning.
Ctrl-C or SIGTERM ends the replay cleanly, in any state (waiting for subscribers,
replaying), with the summary (exit code 0).
"""

import argparse
import importlib
import sys
import time

from flex_deploy_sim.errors import FlexDeployError, RecordingError
from flex_deploy_sim.recording import recorder
from flex_deploy_sim.ros.outputs import COMMAND_TOPICS

EXIT_OK = 0
EXIT_ERROR = 1
CLOCK_TOPIC = '/clock'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
NODE_NAME = 'flex_deploy_sim_replay'
# Longest single wait between checks of the stop flag and of the subscriber counts [s].
_POLL_S = 0.05
# rmw's "infinite" duration (RMW_DURATION_INFINITE) and the Foxy-era stand-ins for it that
# rosbag2_storage's qos.cpp also maps to infinite, as (sec, nsec).
_INFINITE_DURATIONS = {(9223372036, 854775807), (0x7FFFFFFF, 0xFFFFFFFF),
                       (0x7FFFFFFF, 0x7FFFFFFF)}


def _positive_float(text):
    """Parse a float > 0 for argparse."""
    value = float(text)
    if not value > 0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'must be a finite number > 0, got {text}')
    return value


def _non_negative_float(text):
    """Parse a float >= 0 for argparse."""
    value = float(text)
    if not value >= 0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'must be a finite number >= 0, got {text}')
    return value


def _non_negative_int(text):
    """Parse an integer >= 0 for argparse."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be an integer >= 0, got {text}')
    return value


def build_parser():
    """Return the argument parser of ``replay``."""
    parser = argparse.ArgumentParser(
        prog='replay',
        description='Republish a recorded flex_deploy_sim run (MCAP) at its recorded timing.',
        epilog='ROS arguments go after --ros-args.')
    parser.add_argument('mcap', metavar='RUN.mcap', help='MCAP file recorded by sim_node')
    parser.add_argument('--rate', type=_positive_float, default=1.0,
                        help='playback speed factor (2 = twice as fast); default 1')
    parser.add_argument('--loop', action='store_true', help='repeat until stopped')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='replay only these topics (default: all)')
    parser.add_argument('--clock', action='store_true',
                        help='publish /clock from the log time of the recording')
    parser.add_argument('--delay', type=_non_negative_float, default=0.0,
                        help='seconds to wait before the first message; default 0')
    parser.add_argument('--wait-subscribers', type=_non_negative_int, default=0, metavar='N',
                        help='wait until every publisher has N subscribers; default 0')
    parser.add_argument('--wait-topics', nargs='+', metavar='TOPIC',
                        help='the topics --wait-subscribers waits on (default: every replayed '
                             'topic but the command inputs and /clock)')
    parser.add_argument('--wait-timeout', type=_non_negative_float, default=10.0,
                        metavar='S',
                        help='give up waiting for subscribers after S seconds; default 10')
    return parser


def is_command_input(topic):
    """Return True if ``topic`` is one of the simulator's command inputs (any node name)."""
    suffixes = [name[1:] for name, _ in COMMAND_TOPICS.values()]
    return any(topic.endswith(suffix) for suffix in suffixes)


def viewer_topics(topics):
    """Return the topics of ``topics`` a viewer subscribes to: not inputs, not ``/clock``."""
    return [t for t in topics if t != CLOCK_TOPIC and not is_command_input(t)]


def message_class(msg_type):
    """Return the Python class of ``pkg/msg/Type`` (imported from ``pkg.msg``).

    :raises FlexDeployError: the name is malformed or the package is not installed.
    """
    parts = msg_type.split('/')
    if len(parts) != 3 or not all(parts):
        raise FlexDeployError(f'message type {msg_type!r} not understood: expected '
                              f'pkg/msg/Type')
    pkg, namespace, name = parts
    try:
        return getattr(importlib.import_module(f'{pkg}.{namespace}'), name)
    except (ImportError, AttributeError) as exc:
        raise FlexDeployError(f'message type {msg_type} is not installed: {exc}') from None


def qos_profile_from_metadata(channel_metadata):
    """Return the rclpy QoSProfile a channel's ``offered_qos_profiles`` describes.

    The first recorded profile is used; without one (or if it cannot be read) the profile is
    depth 10, reliable, volatile. Unspecified (zero) durations stay unspecified.
    """
    from rclpy.duration import Duration, Infinite
    from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSLivelinessPolicy,
                           QoSProfile, QoSReliabilityPolicy)
    try:
        profiles = recorder.parse_qos_yaml(channel_metadata.get('offered_qos_profiles', ''))
    except RecordingError:
        profiles = []
    if not profiles:
        return QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                          durability=QoSDurabilityPolicy.VOLATILE)
    recorded = profiles[0]

    def policy(enum, key):
        value = enum(enum.get_from_short_key(recorded[key]))
        return enum.SYSTEM_DEFAULT if value.name == 'UNKNOWN' else value

    history = policy(QoSHistoryPolicy, 'history')
    if history == QoSHistoryPolicy.SYSTEM_DEFAULT:
        history = QoSHistoryPolicy.KEEP_LAST
    kwargs = {
        'history': history,
        'depth': recorded['depth'] or 10,
        'reliability': policy(QoSReliabilityPolicy, 'reliability'),
        'durability': policy(QoSDurabilityPolicy, 'durability'),
        'liveliness': policy(QoSLivelinessPolicy, 'liveliness'),
        'avoid_ros_namespace_conventions': recorded['avoid_ros_namespace_conventions'],
    }
    for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        sec, nsec = recorded[key]['sec'], recorded[key]['nsec']
        if (sec, nsec) in _INFINITE_DURATIONS:
            kwargs[key] = Infinite
        elif sec or nsec:
            kwargs[key] = Duration(seconds=sec, nanoseconds=nsec)
    return QoSProfile(**kwargs)


class Replayer:
    """Republish the messages of one recording through publishers of ``node``.

    :param node: the rclpy node that owns the publishers.
    :param path: the MCAP file.
    :param rate: playback speed factor (> 0); 2 plays twice as fast.
    :param topics: topic names to replay, default all recorded channels.
    :param clock: publish ``/clock`` from the log time (unless ``/clock`` is replayed).
    :param loop: repeat until :meth:`stop` is called.
    :param delay: seconds to wait after the subscriber wait, before the first message.
    :param wait_subscribers: subscribers each waited-on topic must have before the start.
    :param wait_topics: the topics waited on (each must be replayed); default
        :func:`viewer_topics` of the replayed ones.
    :param wait_timeout: seconds after which the subscriber wait gives up.
    :param keep_schedule: keep ``schedule`` (grows with every message; for tests).
    :raises RecordingError: the file cannot be read or has none of the requested topics.

    After :meth:`run`: ``counts`` (messages published per topic, ``/clock`` included),
    ``loops`` (passes completed) and, with ``keep_schedule``, ``schedule``: per published
    recorded message ``(topic, log_time_ns, due_s, published_s)``, the instants it was due
    and published, in seconds after the start instant on the steady clock.
    """

    def __init__(self, node, path, rate=1.0, topics=None, clock=False, loop=False,
                 delay=0.0, wait_subscribers=0, wait_timeout=10.0, keep_schedule=False,
                 wait_topics=None):
        if not rate > 0:
            raise FlexDeployError(f'rate must be > 0, got {rate}')
        self.node = node
        self.path = path
        self.rate = float(rate)
        self.loop = bool(loop)
        self.delay = float(delay)
        self.wait_subscribers = int(wait_subscribers)
        self.wait_timeout = float(wait_timeout)
        channels = recorder.read_channels(path)
        recorded = [c[0] for c in channels]
        if topics is not None:
            missing = sorted(set(topics) - set(recorded))
            if missing:
                raise RecordingError(
                    f'{path}: topics {missing} are not in the recording; recorded: '
                    f'{sorted(recorded)}')
        self.topics = [t for t in recorded if topics is None or t in topics]
        self.publishers = {}
        self.skipped = {}
        for topic, msg_type, metadata in channels:
            if topic not in self.topics or topic in self.publishers:
                continue
            try:
                cls = message_class(msg_type)
            except FlexDeployError as exc:
                self.skipped[topic] = str(exc)
                node.get_logger().warning(f'not replaying {topic}: {exc}')
                continue
            self.publishers[topic] = node.create_publisher(
                cls, topic, qos_profile_from_metadata(metadata))
        self.clock_publisher = None
        if clock and CLOCK_TOPIC not in self.publishers:
            from rosgraph_msgs.msg import Clock
            self.clock_publisher = node.create_publisher(Clock, CLOCK_TOPIC, 10)
        self.counts = {topic: 0 for topic in self.publishers}
        if wait_topics is None:
            self.wait_topics = viewer_topics(self.publishers)
        else:
            unknown = sorted(set(wait_topics) - set(self.publishers))
            if unknown:
                raise RecordingError(f'{path}: --wait-topics {unknown} are not replayed; '
                                     f'replayed: {sorted(self.publishers)}')
            self.wait_topics = list(wait_topics)
        if self.clock_publisher is not None:
            self.counts[CLOCK_TOPIC] = 0
        self.keep_schedule = bool(keep_schedule)
        self.schedule = []
        self.loops = 0
        self._stopped = False

    def stop(self):
        """Make :meth:`run` return before its next message."""
        self._stopped = True

    def _waited_publishers(self):
        """Return the publishers of the topics the subscriber wait is on."""
        return [self.publishers[topic] for topic in self.wait_topics]

    def _wait_until(self, executor, deadline):
        """Wait until the steady-clock instant ``deadline``, spinning ``executor`` meanwhile."""
        while not self._stopped:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            timeout = min(remaining, _POLL_S)
            if executor is not None:
                executor.spin_once(timeout_sec=timeout)
            else:
                time.sleep(timeout)

    def wait_for_subscribers(self, executor=None):
        """Wait until each waited-on topic has ``wait_subscribers`` subscribers, or the timeout.

        Return True if they all have them (also when there is nothing to wait on).
        """
        if self.wait_subscribers <= 0 or not self.wait_topics:
            return True
        deadline = time.monotonic() + self.wait_timeout
        while not self._stopped:
            short = [topic for topic, p in zip(self.wait_topics, self._waited_publishers())
                     if p.get_subscription_count() < self.wait_subscribers]
            if not short:
                return True
            if time.monotonic() >= deadline:
                self.node.get_logger().warning(
                    f'starting after {self.wait_timeout} s without {self.wait_subscribers} '
                    f'subscriber(s) on {short}')
                return False
            self._wait_until(executor, min(deadline, time.monotonic() + _POLL_S))
        return False

    def _publish_clock(self, log_time_ns):
        """Publish a Clock message holding ``log_time_ns``."""
        from rosgraph_msgs.msg import Clock
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(log_time_ns), 1_000_000_000)
        self.clock_publisher.publish(msg)
        self.counts[CLOCK_TOPIC] += 1

    def _play_once(self, executor, start):
        """Publish every message once, scheduled from the steady-clock instant ``start``.

        Return the instant the last message was due (the start of a following pass).
        """
        first_ns = None
        due = start
        last_clock_ns = None
        for topic, _, log_time_ns, data, _ in recorder.read_messages(
                self.path, topics=list(self.publishers)):
            if self._stopped:
                break
            if first_ns is None:
                first_ns = log_time_ns
            offset_s = max(0, log_time_ns - first_ns) / 1e9 / self.rate
            due = start + offset_s
            self._wait_until(executor, due)
            if self._stopped:
                break
            if self.clock_publisher is not None and log_time_ns != last_clock_ns:
                self._publish_clock(log_time_ns)
                last_clock_ns = log_time_ns
            self.publishers[topic].publish(bytes(data))
            self.counts[topic] += 1
            if self.keep_schedule:
                self.schedule.append(
                    (topic, log_time_ns, due - self._t0, time.monotonic() - self._t0))
        return due

    def run(self, executor=None):
        """Replay the recording (repeatedly with ``loop``); return the counts per topic.

        ``executor`` (optional) is spun while waiting, so callbacks of other nodes on it (a
        test's subscriber) run during the replay; without one the waits sleep.
        """
        self.wait_for_subscribers(executor)
        if self.delay > 0:
            self._wait_until(executor, time.monotonic() + self.delay)
        self._t0 = time.monotonic()
        start = self._t0
        while not self._stopped:
            start = self._play_once(executor, start)
            if not self._stopped:
                self.loops += 1
            if not self.loop or not self.publishers:
                break
        return dict(self.counts)

    def summary(self):
        """Return a short text: the messages published per topic."""
        lines = [f'replayed {self.path}: {sum(self.counts.values())} messages, '
                 f'{self.loops} pass(es) at rate {self.rate:g}']
        lines += [f'  {topic}: {count}' for topic, count in sorted(self.counts.items())]
        lines += [f'  {topic}: skipped ({reason})'
                  for topic, reason in sorted(self.skipped.items())]
        return '\n'.join(lines)


def readable(path):
    """Check ``path`` (``recording.scan``) before a replay; say on stderr what is wrong.

    Return True for a valid file and for a truncated one (a warning: the messages before
    the cut are replayed, up to the time given), False for a corrupt or empty one (an error
    naming the byte offset).

    :raises RecordingError: the file cannot be opened.
    """
    from flex_deploy_sim.recording import scan as scan_mod
    check = scan_mod.scan(path)
    if check.status == scan_mod.VALID:
        return True
    if check.status == scan_mod.TRUNCATED:
        last = '' if check.end_ns is None else f', up to t = {check.end_ns * 1e-9:g} s'
        print(f'replay: warning: {path}: truncated: {check.problem}; replaying the '
              f'{check.message_count} messages before the cut{last}', file=sys.stderr)
        return True
    advice = ('' if check.status == scan_mod.EMPTY else
              f'; `python -m flex_deploy_sim recover {path} OUT.mcap` keeps the '
              f'{check.message_count} messages before it')
    print(f'replay: {path}: {check.status}: {check.problem}{advice}', file=sys.stderr)
    return False


def main(argv=None):
    """Run ``replay``: parse the arguments, replay the file, print the summary."""
    if argv is None:
        argv = sys.argv[1:]
    argv = list(argv)
    from flex_deploy_sim.ros.stop_signals import non_ros_args
    rest = non_ros_args('replay', ['replay'] + argv)
    if rest is None:
        return EXIT_ERROR
    args = build_parser().parse_args(rest[1:])
    try:
        if not readable(args.mcap):
            return EXIT_ERROR
        channels = recorder.read_channels(args.mcap)
    except RecordingError as exc:
        print(f'replay: {exc}', file=sys.stderr)
        return EXIT_ERROR
    if not channels:
        print(f'replay: {args.mcap}: no recorded topics', file=sys.stderr)
        return EXIT_ERROR

    from flex_deploy_sim.ros.stop_signals import StopSignals
    replayers = []
    with StopSignals(on_stop=lambda: [r.stop() for r in replayers]) as stop:
        return _replay(args, argv, replayers, stop)


def _replay(args, argv, replayers, stop):
    """Initialise rclpy and replay until the end or ``stop``; return the exit code.

    SIGINT and SIGTERM (``stop_signals``) stop the replay before its next message; the
    summary is printed and the exit code is 0.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from flex_deploy_sim.ros.stop_signals import init_rclpy
    context = rclpy.Context()
    if not init_rclpy('replay', ['replay'] + argv, context):
        return EXIT_ERROR
    node = None
    replayer = None
    try:
        node = rclpy.create_node(NODE_NAME, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        replayer = Replayer(node, args.mcap, rate=args.rate, topics=args.topics,
                            clock=args.clock, loop=args.loop, delay=args.delay,
                            wait_subscribers=args.wait_subscribers,
                            wait_timeout=args.wait_timeout, wait_topics=args.wait_topics)
        replayers.append(replayer)
        if stop:
            replayer.stop()
        replayer.run(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except FlexDeployError as exc:
        print(f'replay: {exc}', file=sys.stderr)
        return EXIT_ERROR
    finally:
        if replayer is not None:
            print(replayer.summary())
        if node is not None:
            node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
