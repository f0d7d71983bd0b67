"""The Foxglove bridge and the shipped Foxglove layout.

The protocol test runs a ``SimNode`` and the bridge (``ros.foxglove_bridge``) in one private
``rclpy.Context`` and connects a minimal WebSocket client of its own (below: RFC 6455 over a
socket) that speaks the Foxglove WebSocket protocol: subprotocol ``foxglove.sdk.v1`` (its
name in foxglove-sdk, which refuses the older name ``foxglove.websocket.v1``), ``serverInfo``
and ``advertise`` read, channels subscribed to, and the binary ``messageData`` frames (opcode
0x01, uint32 subscription id, uint64 log time [ns], the CDR payload) decoded with
``deserialize_message``. It is skipped when foxglove-sdk is not installed. The layout test
reads ``config/foxglove/flex_deploy_sim.foxglove.json``: it must parse, and every topic,
frame, executable and parameter it names must exist.
"""

import base64
import hashlib
import json
import math
import os
from pathlib import Path
import re
import socket
import struct
import threading

from domains import domain_id
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from ros_harness import RosEnv
from sensor_msgs.msg import JointState

from flex_deploy_sim.recording.recorder import schema_text
from flex_deploy_sim.ros import foxglove_bridge, messages, outputs, tf_frames
from flex_deploy_sim.ros.node_parameters import SPECS
from flex_deploy_sim.ros.sim_node import SimNode
from flex_deploy_sim.simulation import Simulation

ROOT = Path(__file__).resolve().parent.parent
LAYOUT = ROOT / 'config' / 'foxglove' / 'flex_deploy_sim.foxglove.json'
DOMAIN_ID = domain_id(97, 3)
TIMEOUT = 30.0          # deadline of every wait [wall s]
SMALL = ['bars[0].elements=1', 'bars[1].elements=1', 'solver.dt=0.5', 'duration=120']
DT = 0.5
FAST = 20.0
#: The subprotocols the client offers; foxglove-sdk 0.30 accepts the first.
SUBPROTOCOLS = ('foxglove.sdk.v1', 'foxglove.websocket.v1')
_GUID = '258EAFA5-E914-47DA-95CA-C5AB0DC85B11'


# ----------------------------------------------------------------------------------------------
# A minimal Foxglove WebSocket client
# ----------------------------------------------------------------------------------------------

class FoxgloveClient:
    """Connect to a Foxglove WebSocket server and collect what it sends, in a thread.

    ``topics``: the topics to subscribe to as soon as they are advertised. Attributes:
    ``server_info`` (the ``serverInfo`` JSON), ``channels`` (``{channel id: advertised
    channel}``), ``received`` (``{topic: [(log time ns, payload bytes)]}``), ``error``.
    """

    def __init__(self, port, topics, timeout=TIMEOUT):
        self.sock = socket.create_connection(('127.0.0.1', port), timeout=timeout)
        self._handshake(port)
        self.topics = set(topics)
        self.server_info = None
        self.channels = {}
        self.subscriptions = {}         # subscription id -> topic
        self.received = {topic: [] for topic in self.topics}
        self.error = None
        self.closed = False
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _handshake(self, port):
        key = base64.b64encode(os.urandom(16)).decode('ascii')
        request = (f'GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n'
                   f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n'
                   f'Sec-WebSocket-Version: 13\r\n'
                   f'Sec-WebSocket-Protocol: {", ".join(SUBPROTOCOLS)}\r\n\r\n')
        self.sock.sendall(request.encode('ascii'))
        response = b''
        while b'\r\n\r\n' not in response:
            chunk = self.sock.recv(4096)
            assert chunk, 'the server closed the connection during the handshake'
            response += chunk
        head, self._buffer = response.split(b'\r\n\r\n', 1)
        lines = head.decode('latin-1').split('\r\n')
        assert lines[0].split()[1] == '101', lines[0]
        headers = {k.strip().lower(): v.strip()
                   for k, _, v in (line.partition(':') for line in lines[1:])}
        accept = base64.b64encode(hashlib.sha1((key + _GUID).encode()).digest()).decode()
        assert headers.get('sec-websocket-accept') == accept
        assert headers.get('sec-websocket-protocol') in SUBPROTOCOLS, headers

    def _read(self, n):
        while len(self._buffer) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError('the server closed the connection')
            self._buffer += chunk
        data, self._buffer = self._buffer[:n], self._buffer[n:]
        return data

    def _frame(self):
        """Return ``(fin, opcode, payload)`` of the next frame (the server does not mask)."""
        b0, b1 = self._read(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack('>H', self._read(2))[0]
        elif n == 127:
            n = struct.unpack('>Q', self._read(8))[0]
        mask = self._read(4) if b1 & 0x80 else None
        payload = self._read(n)
        if mask:
            payload = bytes(c ^ mask[i % 4] for i, c in enumerate(payload))
        return bool(b0 & 0x80), b0 & 0x0F, payload

    def _send(self, opcode, payload):
        mask = os.urandom(4)
        n = len(payload)
        head = bytes([0x80 | opcode])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 1 << 16:
            head += bytes([0x80 | 126]) + struct.pack('>H', n)
        else:
            head += bytes([0x80 | 127]) + struct.pack('>Q', n)
        masked = bytes(c ^ mask[i % 4] for i, c in enumerate(payload))
        with self._lock:
            self.sock.sendall(head + mask + masked)

    def send_json(self, obj):
        """Send ``obj`` as a text frame."""
        self._send(0x1, json.dumps(obj).encode('utf-8'))

    def _messages(self):
        """Yield ``(opcode, payload)`` of every complete message (pings answered)."""
        parts, first = [], None
        while not self.closed:
            fin, opcode, payload = self._frame()
            if opcode == 0x9:
                self._send(0xA, payload)
                continue
            if opcode in (0xA,):
                continue
            if opcode == 0x8:
                return
            if opcode != 0x0:
                first, parts = opcode, []
            parts.append(payload)
            if fin:
                yield first, b''.join(parts)

    def _run(self):
        try:
            for opcode, payload in self._messages():
                if opcode == 0x1:
                    self._on_json(json.loads(payload))
                elif opcode == 0x2:
                    self._on_binary(payload)
        except (OSError, ConnectionError, ValueError) as exc:
            if not self.closed:
                self.error = exc

    def _on_json(self, msg):
        op = msg.get('op')
        if op == 'serverInfo':
            self.server_info = msg
        elif op == 'advertise':
            wanted = []
            for channel in msg['channels']:
                self.channels[channel['id']] = channel
                if channel['topic'] in self.topics:
                    sub_id = len(self.subscriptions) + 1
                    self.subscriptions[sub_id] = channel['topic']
                    wanted.append({'id': sub_id, 'channelId': channel['id']})
            if wanted:
                self.send_json({'op': 'subscribe', 'subscriptions': wanted})

    def _on_binary(self, payload):
        if payload[0] != 0x01:          # messageData; other binary ops are not asked for
            return
        sub_id, log_time = struct.unpack_from('<IQ', payload, 1)
        self.received[self.subscriptions[sub_id]].append((log_time, payload[13:]))

    def advertised(self):
        """Return ``{topic: advertised channel}``."""
        return {c['topic']: c for c in list(self.channels.values())}

    def close(self):
        """Close the connection and wait for the reader."""
        self.closed = True
        try:
            self._send(0x8, struct.pack('>H', 1000))
        except OSError:
            pass
        self.sock.close()
        self._thread.join(timeout=5.0)


# ----------------------------------------------------------------------------------------------
# The bridge
# ----------------------------------------------------------------------------------------------

@pytest.fixture
def ros():
    env = RosEnv(DOMAIN_ID, TIMEOUT)
    try:
        yield env
    finally:
        env.close()


def _sim_node(ros):
    params = {'real_time_factor': FAST, 'publish_period': DT, 'scenario_overrides': SMALL}
    return ros.add(SimNode(context=ros.ctx, parameter_overrides=[
        Parameter(name, value=value) for name, value in params.items()]))


def test_client_subscribes_and_decodes_odometry_and_poses(ros):
    """A Foxglove client gets the channels, the hub odometry and poses; a late one the markers."""
    pytest.importorskip('foxglove', reason='foxglove-sdk is not installed '
                        '(pip install flex_deploy_sim[foxglove])')
    bridge = ros.add(foxglove_bridge.make_node(
        ros.ctx, parameter_overrides=[Parameter('port', value=0)]))
    names = outputs.topic_names()
    wanted = [names[k] for k in ('odometry', 'poses', 'joint_states', 'modal_amplitudes',
                                 'clock')]
    client = FoxgloveClient(bridge.server.port, wanted)
    try:
        ros.spin_until(lambda: client.server_info is not None
                       and set(wanted) <= set(client.advertised()))
        assert client.error is None
        advertised = client.advertised()
        for key, (topic, msg_type, _) in bridge.topics.items():
            channel = advertised[topic]
            assert (channel['encoding'], channel['schemaName'], channel['schemaEncoding'],
                    channel['schema']) == ('cdr', msg_type, 'ros2msg', schema_text(msg_type))
        ros.spin_until(lambda: len(client.subscriptions) == len(wanted))
        node = _sim_node(ros)
        received = client.received
        ros.spin_until(lambda: len(received[names['odometry']]) >= 3
                       and len(received[names['poses']]) >= 3
                       and received[names['joint_states']] and received[names['clock']]
                       and received[names['modal_amplitudes']])
        assert client.error is None
    finally:
        client.close()
    odometry = [(t, deserialize_message(data, Odometry))
                for t, data in received[names['odometry']]]
    for log_time, odom in odometry:
        q = odom.pose.pose.orientation
        assert math.isclose(math.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2), 1.0,
                            abs_tol=1e-9)
        stamp = messages.stamp_to_ns(odom.header.stamp)
        assert log_time == stamp                # logged at its sample time
        assert 0 <= stamp <= node.clock_ns() and stamp % messages.seconds_to_ns(DT) == 0
        assert odom.header.frame_id == SPECS['frame_id'].default
        assert odom.child_frame_id == SPECS['hub_frame_id'].default
    stamps = [messages.stamp_to_ns(o.header.stamp) for _, o in odometry]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    for log_time, data in received[names['poses']]:
        poses = deserialize_message(data, PoseArray)
        assert len(poses.poses) == 6            # as test_node.py: 2 bars, 1 element each
        assert log_time == messages.stamp_to_ns(poses.header.stamp)
    for log_time, data in received[names['joint_states']]:
        assert log_time == messages.stamp_to_ns(deserialize_message(data, JointState).header.stamp)
    # Unstamped arrays are logged at the latest /clock time (sim time, not wall time).
    assert all(t <= node.clock_ns() for t, _ in received[names['modal_amplitudes']])
    assert bridge.forwarded['odometry'] >= len(odometry)
    _late_client_gets_the_latched_markers(ros, bridge, node)


def _late_client_gets_the_latched_markers(ros, bridge, node):
    """Check that a client subscribing while the node is paused gets the last markers."""
    from std_srvs.srv import SetBool
    from visualization_msgs.msg import MarkerArray

    pause = node.create_client(SetBool, '/sim_node/pause')
    assert ros.call(pause, SetBool.Request(data=True)).success
    ros.spin_until(lambda: 'markers' in bridge.latest)
    for _ in range(20):                         # samples in flight arrive
        ros.executor.spin_once(timeout_sec=0.01)
    stamp, _ = bridge.latest['markers']
    forwarded = bridge.forwarded['markers']
    topic = outputs.topic_names()['markers']
    client = FoxgloveClient(bridge.server.port, [topic])
    try:
        ros.spin_until(lambda: client.received[topic])
        assert client.error is None
    finally:
        client.close()
    assert bridge.forwarded['markers'] == forwarded     # paused: the copy of the last one
    log_time, data = client.received[topic][0]
    markers = deserialize_message(data, MarkerArray).markers
    assert log_time == stamp == messages.stamp_to_ns(markers[0].header.stamp)
    assert markers[0].header.frame_id == SPECS['frame_id'].default


def test_sample_stamp_of_every_topic_is_its_sample_time():
    """``sample_stamp_ns`` reads each stamped topic's stamp from its CDR bytes."""
    sim = Simulation('case1_2bar_L1_iratio5', SMALL)
    out = outputs.Outputs(sim)
    ns = messages.seconds_to_ns(12.5)
    out.publish_clock(ns)
    out.publish_sample(sim.observe(), ns)
    for key, (_, data) in out.last.items():
        expected = ns if key in foxglove_bridge.STAMP_OFFSETS else None
        assert foxglove_bridge.sample_stamp_ns(key, data) == expected, key
    assert foxglove_bridge.sample_stamp_ns('tf', tf_frames.encode_tf_message([])) is None
    data = tf_frames.encode_tf_message([(3, 250, 'world', 'hub', (0, 0, 0), (0, 0, 0, 1))])
    assert foxglove_bridge.sample_stamp_ns('tf', data) == 3_000_000_250


def test_missing_sdk_is_one_line(monkeypatch, capsys):
    """Without foxglove-sdk the executable says how to install it, in one line, exit 1."""
    import sys

    monkeypatch.setitem(sys.modules, 'foxglove', None)      # import foxglove: ImportError
    assert foxglove_bridge.main([]) == foxglove_bridge.EXIT_ERROR
    err = capsys.readouterr().err.strip()
    assert err == foxglove_bridge.MISSING_SDK and '\n' not in err
    assert 'pip install flex_deploy_sim[foxglove]' in err
    with pytest.raises(foxglove_bridge.FoxgloveMissing):
        foxglove_bridge.make_node()


# ----------------------------------------------------------------------------------------------
# The layout
# ----------------------------------------------------------------------------------------------

def _strings(value, keys=False):
    """Yield every string of a JSON value (and its object keys if ``keys``)."""
    if isinstance(value, str):
        yield value
    elif isinstance(value, list):
        for item in value:
            yield from _strings(item, keys)
    elif isinstance(value, dict):
        for key, item in value.items():
            if keys:
                yield key
            yield from _strings(item, keys)


def test_layout_names_only_what_exists():
    """The layout parses; its topics, frames, executables and parameters exist."""
    layout = json.loads(LAYOUT.read_text())
    panels = layout['configById']
    kinds = {panel_id.split('!')[0] for panel_id in panels}
    assert {'3D', 'Plot'} <= kinds
    # The layout tree names only the configured panels, each once.
    tree_ids = [s for s in _strings(layout['layout']) if '!' in s]
    tree_ids += [s for p in panels.values() for t in p.get('tabs', [])
                 for s in _strings(t.get('layout'))]
    assert sorted(tree_ids) == sorted(i for i in panels if not i.startswith('Tab!'))
    published = set(outputs.topic_names().values()) - {
        outputs.resolve_name(name) for name, _ in outputs.COMMAND_TOPICS.values()}
    published |= {tf_frames.TF_TOPIC, tf_frames.TF_STATIC_TOPIC}
    frames = {spec.default for name, spec in SPECS.items() if name.endswith('frame_id')}
    world = SPECS['frame_id'].default
    named_topics = set()
    for panel_id, config in panels.items():
        kind = panel_id.split('!')[0]
        if kind == '3D':
            assert config['followTf'] == world
            assert config.get('fixedFrame', world) == world
            named_topics |= set(config['topics'])
            for frame in config.get('transforms', {}):
                assert frame.removeprefix('frame:') in frames, frame
            for key in ('followTf', 'fixedFrame'):
                assert config.get(key, world) in frames
        elif kind == 'Plot':
            assert config['paths']
            for path in config['paths']:
                named_topics.add(path['value'].split('.')[0])
        else:
            named_topics |= {s.split('.')[0] for s in _strings(config)
                             if s.startswith('/') and ' ' not in s}
    assert named_topics <= published, sorted(named_topics - published)
    threedee = [c for i, c in panels.items() if i.startswith('3D!')]
    assert any(outputs.topic_names()['markers'] in c['topics'] for c in threedee)
    assert any(tf_frames.TF_TOPIC in c['topics'] for c in threedee)
    plotted = {p['value'] for i, c in panels.items() if i.startswith('Plot!')
               for p in c['paths']}
    names = outputs.topic_names()
    assert any(v.startswith((names['odometry'] + '.pose.pose.orientation',
                             names['joint_states'] + '.position')) for v in plotted)
    assert any(v.startswith(names['joint_states'] + '.effort') for v in plotted)
    # Commands in the text panels: executables of setup.py, their parameters.
    setup = (ROOT / 'setup.py').read_text()
    known = {'foxglove_bridge': set(foxglove_bridge.PARAMETERS), 'sim_node': set(SPECS)}
    text = '\n'.join(_strings(layout))
    runs = re.findall(r'ros2 run flex_deploy_sim (\w+)([^\n`]*)', text)
    assert runs, 'the layout says how to start the bridge'
    for executable, rest in runs:
        assert f"'{executable} = flex_deploy_sim." in setup, executable
        for parameter in re.findall(r'-p\s+([\w.]+):=', rest):
            assert parameter in known[executable], (executable, parameter)
    for url_port in re.findall(r'ws://[\w.]+:(\d+)', text):
        assert int(url_port) == foxglove_bridge.PARAMETERS['port'][0]


def test_layout_is_installed():
    """setup.py installs config/foxglove/*.json to share/flex_deploy_sim/config/foxglove."""
    setup = (ROOT / 'setup.py').read_text()
    assert "'/config/foxglove', _files('config/foxglove/*.json')" in setup
    assert LAYOUT.is_file()
