"""The ``foxglove_bridge`` executable: the simulator's topics on a Foxglove WebSocket server.

``ros2 run flex_deploy_sim foxglove_bridge [--ros-args -p port:=8765]``, then open
``ws://127.0.0.1:8765`` in the Foxglove app (docs/foxglove.md). Nothing is served unless this
executable runs; it needs the optional ``foxglove-sdk`` package
(``pip install flex_deploy_sim[foxglove]``), and says so in one line when it is missing.

The bridge is a ROS 2 node. It subscribes without deserializing (``raw=True``) to the output
topics of the simulator node ``sim_node_name`` (``ros.outputs``: the state topics, ``~/events``,
and ``/tf`` and ``/tf_static`` where ``tf2_msgs`` is installed), with the publishers' QoS, and
hands each message's CDR bytes unchanged to a ``foxglove-sdk`` channel of the same topic name
(message encoding ``cdr``, schema encoding ``ros2msg``, the schema text the MCAP recorder writes:
``recording.recorder.schema_text``). The channels are advertised from the start; the server
sends a message only to the clients subscribed to its channel. The server keeps no history,
so the last message of a latched topic (``~/markers``, ``/tf_static``) is logged again when a
client subscribes to it: a client that connects while the simulator is paused or finished
still sees the structure (the clients already subscribed get that copy too).

Time: a message is logged at its sample time, the stamp it carries (``/clock``'s clock, the
header stamp, the first marker's or transform's header stamp: see :func:`sample_stamp_ns`); a
message without a stamp (the modal arrays, the events) at the latest ``/clock`` time, so that
the app sees one time base, the simulator's.
"""

import argparse
from functools import partial
import struct
import sys

NODE_NAME = 'foxglove_bridge'
EXIT_OK = 0
EXIT_ERROR = 1
#: name -> (default, description) of the node's parameters (read-only).
PARAMETERS = {
    'sim_node_name': ('sim_node', 'the simulator node whose topics are served '
                      '(a name, or /namespace/name)'),
    'host': ('127.0.0.1', 'address the WebSocket server listens on'),
    'port': (8765, 'TCP port of the WebSocket server (0: any free port)'),
}
#: What the user is told when foxglove-sdk cannot be imported.
MISSING_SDK = (f'{NODE_NAME}: the foxglove-sdk package is not installed: '
               'pip install flex_deploy_sim[foxglove]')
#: Longest wait of the executor between two checks for a stop signal [wall s].
SPIN_TIMEOUT = 0.1
#: Topic key -> byte offset of the ``builtin_interfaces/Time`` that stamps the message, in
#: its CDR bytes (after the 4-byte encapsulation header: a header first, or a sequence
#: length and then the first element's header).
STAMP_OFFSETS = {
    'clock': 4, 'odometry': 4, 'poses': 4, 'joint_states': 4, 'diagnostics': 4,
    'markers': 8, 'tf': 8, 'tf_static': 8,
}
_TIME = struct.Struct('<iI')
_COUNT = struct.Struct('<I')


class FoxgloveMissing(ImportError):
    """foxglove-sdk is not installed (the message is :data:`MISSING_SDK`)."""


def import_foxglove():
    """Return the ``foxglove`` module; raise :class:`FoxgloveMissing` if it is not installed."""
    try:
        import foxglove
    except ImportError as exc:
        raise FoxgloveMissing(MISSING_SDK) from exc
    return foxglove


def sample_stamp_ns(key, data):
    """Return the sample time [ns] that topic ``key``'s CDR bytes ``data`` carry, or None.

    None for a topic without a stamp, an empty ``MarkerArray`` or ``TFMessage``, or bytes
    that are not little-endian CDR.
    """
    offset = STAMP_OFFSETS.get(key)
    if offset is None or len(data) < offset + _TIME.size or data[1] != 0x01:
        return None
    if offset == 8 and _COUNT.unpack_from(data, 4)[0] == 0:
        return None
    sec, nanosec = _TIME.unpack_from(data, offset)
    ns = sec * 1_000_000_000 + nanosec
    return ns if ns >= 0 else None


def served_topics(sim_node_name='sim_node', with_tf=None):
    """Return ``{key: (absolute topic name, message type, latched)}`` that the bridge serves.

    ``sim_node_name``: the simulator's name, or ``/namespace/name``; ``with_tf``: add
    ``/tf`` and ``/tf_static`` (default: where ``tf2_msgs`` is installed).
    """
    from flex_deploy_sim.ros import outputs, tf_frames

    namespace, _, name = sim_node_name.strip().rpartition('/')
    names = outputs.topic_names(name, namespace or '/')
    topics = {key: (names[key], outputs.topic_type(key), key in outputs.LATCHED)
              for key in list(outputs.STATE_TOPICS) + list(outputs.EVENT_TOPICS)}
    if with_tf is None:
        with_tf = tf_frames.tf_message_class() is not None
    if with_tf:
        topics['tf'] = (tf_frames.TF_TOPIC, tf_frames.TF_TYPE, False)
        topics['tf_static'] = (tf_frames.TF_STATIC_TOPIC, tf_frames.TF_TYPE, True)
    return topics


def make_node(context=None, node_name=NODE_NAME, **kwargs):
    """Create the bridge node and start its server; return the node.

    ``kwargs`` go to ``rclpy.node.Node`` (for example ``parameter_overrides``). The node's
    attributes: ``server`` (the ``foxglove.WebSocketServer``; ``server.port`` is the port it
    listens on), ``channels`` (``{key: foxglove.Channel}``), ``forwarded`` (``{key: count}``
    of the messages handed to the server). ``destroy_node`` stops the server.

    :raises FoxgloveMissing: foxglove-sdk is not installed.
    :raises ValueError: a bad parameter value.
    :raises RuntimeError: the server cannot listen on ``host``:``port``.
    """
    foxglove = import_foxglove()
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile

    from flex_deploy_sim.recording.recorder import schema_text
    from flex_deploy_sim.ros import outputs
    from flex_deploy_sim.ros.replay import message_class

    class FoxgloveBridge(Node):
        """Forward the simulator's messages to a Foxglove WebSocket server (module docstring)."""

        def __init__(self):
            super().__init__(node_name, context=context, **kwargs)
            for name, (default, text) in PARAMETERS.items():
                self.declare_parameter(name, default, ParameterDescriptor(
                    description=text, read_only=True))
            get = self.get_parameter
            sim_name = str(get('sim_node_name').value)
            host = str(get('host').value)
            port = int(get('port').value)
            if not 0 <= port <= 65535:
                raise ValueError(f'port {port} is out of range 0..65535')
            self.topics = served_topics(sim_name)
            self.fox_context = foxglove.Context()
            self.channels = {}
            self.forwarded = {key: 0 for key in self.topics}
            self.clock_ns = None
            self.server = None
            self.latest = {}            # latched key -> (log time, bytes) of its last message
            self._latched_keys = {}     # topic -> key, of the latched topics
            volatile = QoSProfile(depth=outputs.QOS_DEPTH)
            latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            for key, (topic, msg_type, is_latched) in self.topics.items():
                schema = foxglove.Schema(name=msg_type, encoding='ros2msg',
                                         data=schema_text(msg_type).encode('utf-8'))
                self.channels[key] = foxglove.Channel(
                    topic, schema=schema, message_encoding='cdr', context=self.fox_context)
                self.create_subscription(message_class(msg_type), topic,
                                         partial(self._forward, key),
                                         latched if is_latched else volatile, raw=True)
                if is_latched:
                    self._latched_keys[topic] = key
            self.server = foxglove.start_server(name=f'flex_deploy_sim ({sim_name})',
                                                host=host, port=port,
                                                server_listener=_Listener(self),
                                                context=self.fox_context)
            self.url = f'ws://{host}:{self.server.port}'
            self.get_logger().info(f'serving {len(self.channels)} topics of {sim_name} to '
                                   f'Foxglove at {self.url}')

        def _forward(self, key, data):
            """Log the CDR bytes ``data`` of topic ``key`` at their sample time."""
            ns = sample_stamp_ns(key, data)
            if key == 'clock' and ns is not None:
                self.clock_ns = ns
            if ns is None:
                ns = self.clock_ns
            data = bytes(data)
            if key in self._latched_keys.values():
                self.latest[key] = (ns, data)
            self.channels[key].log(data, log_time=ns)
            self.forwarded[key] += 1

        def on_subscribe(self, topic):
            """Log the last message of latched ``topic`` again (a server thread calls it)."""
            key = self._latched_keys.get(topic)
            last = self.latest.get(key)
            channel = self.channels.get(key)
            if last is not None and channel is not None:
                channel.log(last[1], log_time=last[0])

        def destroy_node(self):
            """Stop the server, close the channels, destroy the node."""
            if self.server is not None:
                self.server.stop()
                self.server = None
            for channel in self.channels.values():
                channel.close()
            self.channels = {}
            super().destroy_node()

    return FoxgloveBridge()


class _Listener:
    """The server's listener (``foxglove.websocket.ServerListener``): subscriptions."""

    def __init__(self, bridge):
        self.bridge = bridge

    def on_subscribe(self, client, channel):
        """Give a client that subscribes to a latched topic its last message."""
        self.bridge.on_subscribe(channel.topic)


def build_parser():
    """Return the command line parser (only ``--help``: the settings are ROS parameters)."""
    epilog = 'parameters (--ros-args -p NAME:=VALUE):\n' + '\n'.join(
        f'  {name:14s} {text} [{default}]' for name, (default, text) in PARAMETERS.items())
    return argparse.ArgumentParser(
        prog=NODE_NAME, description='Serve the topics of the simulator node on a Foxglove '
        'WebSocket server (needs foxglove-sdk: pip install flex_deploy_sim[foxglove]).',
        epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter)


def main(argv=None):
    """Run the bridge until Ctrl-C or SIGTERM (exit code 0); exit 1 if it cannot start.

    ``--help`` works without foxglove-sdk; without it the bridge prints :data:`MISSING_SDK`
    on stderr and exits 1.
    """
    from flex_deploy_sim.ros.stop_signals import non_ros_args, StopSignals
    argv = sys.argv[1:] if argv is None else list(argv)
    rest = non_ros_args(NODE_NAME, [NODE_NAME] + argv)
    if rest is None:
        return EXIT_ERROR
    build_parser().parse_args(rest[1:])
    try:
        import_foxglove()
    except FoxgloveMissing as exc:
        print(exc, file=sys.stderr)
        return EXIT_ERROR
    with StopSignals() as stop:
        return _spin(argv, stop)


def _spin(argv, stop):
    """Initialise rclpy, spin the bridge until ``stop`` is true; return the exit code."""
    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import ExternalShutdownException

    from flex_deploy_sim.ros.stop_signals import init_rclpy
    context = rclpy.Context()
    if not init_rclpy(NODE_NAME, [NODE_NAME] + argv, context):
        return EXIT_ERROR
    node = None
    try:
        node = make_node(context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        while context.ok() and not stop:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (TypeError, ValueError, RuntimeError, InvalidParameterTypeException,
            InvalidParameterValueException) as exc:
        print(f'{NODE_NAME}: cannot start: {exc}', file=sys.stderr)
        return EXIT_ERROR
    finally:
        if node is not None:
            node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
