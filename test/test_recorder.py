"""Tests of the MCAP recorder: the layout rosbag2 writes, read back with mcap and mcap_ros2."""

import errno
import gc
import io
import os
from pathlib import Path
import subprocess
import sys

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseArray
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader, NonSeekingReader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from visualization_msgs.msg import Marker, MarkerArray
import yaml

from flex_deploy_sim import __version__
from flex_deploy_sim.errors import RecordingError
from flex_deploy_sim.recording import recorder
from flex_deploy_sim.recording.recorder import McapRecorder, qos_dict


def _stamp(t_ns):
    """Return a builtin_interfaces/Time for ``t_ns`` nanoseconds."""
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def _messages(t_ns):
    """Return ``{topic: (type name, message)}``: one message of each type the node publishes."""
    odom = Odometry()
    odom.header.stamp = _stamp(t_ns)
    odom.header.frame_id = 'world'
    odom.child_frame_id = 'hub'
    odom.pose.pose.position.x = 1.5
    odom.pose.pose.orientation.w = 1.0
    odom.twist.twist.angular.z = 0.25
    joints = JointState(name=['hinge_1', 'hinge_2'], position=[0.1, -0.2],
                        velocity=[0.0, 0.5], effort=[1.0, 2.0])
    joints.header.stamp = _stamp(t_ns)
    modal = Float64MultiArray(data=[1e-3, 2e-4, -3e-5])
    modal.layout.dim = [MultiArrayDimension(label='mode', size=3, stride=3)]
    poses = PoseArray(poses=[Pose(), Pose()])
    poses.header.stamp = _stamp(t_ns)
    poses.poses[1].position.y = 2.0
    marker = Marker(ns='bars', id=3, type=Marker.CYLINDER)
    marker.header.stamp = _stamp(t_ns)
    markers = MarkerArray(markers=[marker])
    status = DiagnosticStatus(level=DiagnosticStatus.OK, name='solver', message='ok',
                              values=[KeyValue(key='newton_iterations', value='3')])
    diagnostics = DiagnosticArray(status=[status])
    diagnostics.header.stamp = _stamp(t_ns)
    return {
        '/clock': ('rosgraph_msgs/msg/Clock', Clock(clock=_stamp(t_ns))),
        '/flex_deploy_sim/hub/odometry': ('nav_msgs/msg/Odometry', odom),
        '/flex_deploy_sim/joint_states': ('sensor_msgs/msg/JointState', joints),
        '/flex_deploy_sim/modal/amplitudes': ('std_msgs/msg/Float64MultiArray', modal),
        '/flex_deploy_sim/bars/poses': ('geometry_msgs/msg/PoseArray', poses),
        '/flex_deploy_sim/markers': ('visualization_msgs/msg/MarkerArray', markers),
        '/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', diagnostics),
    }


QOS = {
    '/clock': qos_dict(depth=1, reliability='best_effort'),
    '/flex_deploy_sim/markers': qos_dict(depth=1, durability='transient_local'),
}
TIMES_NS = [0, 20_000_000, 40_000_000, 1_060_000_000]
USER_METADATA = {
    'scenario': {'yaml': 'name: two_bar\nbars: []\n'},
    'package': {'name': 'flex_deploy_sim', 'version': __version__},
}


def _record(target, **kwargs):
    """Record every topic of :func:`_messages` at TIMES_NS to ``target``; return what went in."""
    written = []
    with McapRecorder(target, metadata=USER_METADATA, **kwargs) as rec:
        for topic, (msg_type, _) in _messages(0).items():
            rec.add_topic(topic, msg_type, QOS.get(topic))
        for t_ns in TIMES_NS:
            for topic, (msg_type, msg) in _messages(t_ns).items():
                assert rec.write(topic, serialize_message(msg), t_ns)
                written.append((topic, msg_type, t_ns, msg))
        assert rec.message_count == len(written)
    assert not rec.is_open and rec.error is None
    return written


def _fields(msg):
    """Return the fields of a ROS message (rclpy class or mcap_ros2 decoded) as plain data."""
    if hasattr(msg, 'get_fields_and_field_types'):
        out = {}
        for name, field_type in msg.get_fields_and_field_types().items():
            value = getattr(msg, name)
            # rclpy gives a 'byte' field as bytes of length 1, mcap_ros2 as an int.
            out[name] = ord(value) if field_type in ('byte', 'octet') else _fields(value)
        return out
    if isinstance(msg, (bytes, bytearray)):
        return list(msg)  # uint8[]: bytes from mcap_ros2, array('B') from rclpy
    if hasattr(msg, '__slots__') and not isinstance(msg, str):
        return {name: _fields(getattr(msg, name)) for name in msg.__slots__}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == 'array':
        return [_fields(item) for item in msg]
    if hasattr(msg, 'tolist'):
        return msg.tolist()
    return msg


@pytest.fixture
def recorded(tmp_path):
    """Return ``(path, written)`` of a finished recording with every topic."""
    path = tmp_path / 'run.mcap'
    return path, _record(path, chunk_size=4096)


def test_round_trip_decodes_with_mcap_ros2(recorded):
    """Every message decodes from the ros2msg schema to what was written, at its log time."""
    path, written = recorded
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages(log_time_order=False))
    assert len(decoded) == len(written)
    for (schema, channel, message, value), (topic, msg_type, t_ns, msg) in zip(
            decoded, written):
        assert channel.topic == topic
        assert schema.name == msg_type
        assert schema.encoding == 'ros2msg'
        assert channel.message_encoding == 'cdr'
        assert message.log_time == t_ns
        assert message.publish_time == t_ns
        original = _fields(msg)
        assert _fields(value) == original
        assert _fields(deserialize_message(message.data, type(msg))) == original


def test_header_schemas_and_channel_metadata(recorded):
    """Profile ros2, library flex_deploy_sim; QoS YAML as given; type hashes; one schema each."""
    path, _ = recorded
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == 'ros2'
    assert header.library == f'flex_deploy_sim {__version__}'
    types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert types == {topic: entry[0] for topic, entry in _messages(0).items()}
    assert len(summary.schemas) == len(set(types.values()))
    for channel in summary.channels.values():
        profiles = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        expected = QOS.get(channel.topic, qos_dict())
        assert len(profiles) == 1
        assert profiles[0] == expected
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        assert channel.metadata['topic_type_hash'] == recorder.type_hash(
            types[channel.topic])
    stats = summary.statistics
    assert stats.message_count == len(TIMES_NS) * len(types)
    assert stats.message_start_time == TIMES_NS[0]
    assert stats.message_end_time == TIMES_NS[-1]
    assert stats.chunk_count > 1 and len(summary.chunk_indexes) == stats.chunk_count


def test_rosbag2_metadata_record_and_user_metadata(recorded):
    """The rosbag2 record parses as bag information YAML with the right counts; user data too."""
    path, written = recorded
    with open(path, 'rb') as stream:
        records = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
    assert records['scenario'] == USER_METADATA['scenario']
    assert records['package'] == USER_METADATA['package']
    info = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    assert info['version'] == recorder.METADATA_VERSION
    assert info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['message_count'] == len(written)
    assert info['starting_time'] == {'nanoseconds_since_epoch': TIMES_NS[0]}
    assert info['duration'] == {'nanoseconds': TIMES_NS[-1] - TIMES_NS[0]}
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert info['relative_file_paths'] == ['run.mcap']
    assert info['files'][0]['message_count'] == len(written)
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == set(_messages(0))
    for name, entry in topics.items():
        meta = entry['topic_metadata']
        assert entry['message_count'] == len(TIMES_NS)
        assert meta['type'] == _messages(0)[name][0]
        assert meta['serialization_format'] == 'cdr'
        assert meta['offered_qos_profiles'] == [QOS.get(name, qos_dict())]
        assert meta['type_description_hash'].startswith('RIHS01_')
    assert recorder.read_metadata(path)['package'] == USER_METADATA['package']


def test_schema_text_layout():
    """Odometry's schema: its .msg, then each dependency once, sorted depth first."""
    text = recorder.schema_text('nav_msgs/msg/Odometry')
    own = Path(os.environ['AMENT_PREFIX_PATH'].split(os.pathsep)[0], 'share', 'nav_msgs',
               'msg', 'Odometry.msg')
    if own.is_file():
        assert text.startswith(own.read_text())
    for label in ('MSG: geometry_msgs/PoseWithCovariance', 'MSG: std_msgs/Header',
                  'MSG: builtin_interfaces/Time', 'MSG: geometry_msgs/Vector3'):
        assert text.count(label + '\n') == 1, label
    labels = [line[5:] for line in text.splitlines() if line.startswith('MSG: ')]
    assert labels == [
        'geometry_msgs/PoseWithCovariance', 'geometry_msgs/Pose', 'geometry_msgs/Point',
        'geometry_msgs/Quaternion', 'geometry_msgs/TwistWithCovariance',
        'geometry_msgs/Twist', 'geometry_msgs/Vector3', 'std_msgs/Header',
        'builtin_interfaces/Time']
    delimiter = '\n' + '=' * 80 + '\nMSG: '
    assert text.count(delimiter) == len(labels)
    assert 'MSG: nav_msgs/Odometry' not in text


def test_msg_dependencies_resolution():
    """Builtins and constants are skipped; arrays, same-package and Header names resolved."""
    text = ('# comment with words\nuint8 OK=0\nstring<=8 short\nfloat64[] a\n'
            'int32[<=3] b\nPoint[3] c\ngeometry_msgs/Pose[] d\nHeader header\n'
            'wstring w\n  builtin_interfaces/Time t  # trailing\n')
    assert recorder.msg_dependencies(text, 'geometry_msgs') == [
        'builtin_interfaces/Time', 'geometry_msgs/Point', 'geometry_msgs/Pose',
        'std_msgs/Header']


def test_unknown_type_and_bad_qos_are_refused(tmp_path):
    """An uninstalled type or a bad QoS value is a RecordingError naming it."""
    with McapRecorder(tmp_path / 'x.mcap') as rec:
        with pytest.raises(RecordingError, match='no_such_msgs'):
            rec.add_topic('/x', 'no_such_msgs/msg/Nothing')
        with pytest.raises(RecordingError, match='reliability'):
            rec.add_topic('/y', 'std_msgs/msg/Float64MultiArray',
                          qos_dict(reliability='sometimes'))
        with pytest.raises(RecordingError, match='not understood'):
            rec.add_topic('/z', 'Float64')


def test_qos_yaml_accepts_rmw_enum_values():
    """Integer policies (rmw values, older bags) map to the names rosbag2 writes."""
    text = recorder.qos_yaml([{'history': 1, 'depth': 5, 'reliability': 2, 'durability': 1,
                               'deadline': 1_500_000_000}])
    parsed = recorder.parse_qos_yaml(text)[0]
    assert parsed['history'] == 'keep_last' and parsed['depth'] == 5
    assert parsed['reliability'] == 'best_effort'
    assert parsed['durability'] == 'transient_local'
    assert parsed['deadline'] == {'sec': 1, 'nsec': 500_000_000}
    assert text.startswith('- history: keep_last\n  depth: 5\n')


def test_directory_path_gives_rosbag2_bag_layout(tmp_path):
    """A directory path records <dir>/<dir>_0.mcap plus metadata.yaml, creating parents."""
    bag = tmp_path / 'deeper' / 'bag1'
    with McapRecorder(bag) as rec:
        rec.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        rec.write('/clock', serialize_message(Clock(clock=_stamp(5))), 5)
    assert rec.path == bag / 'bag1_0.mcap'
    assert rec.path.is_file()
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == ['bag1_0.mcap'] and info['message_count'] == 1


@pytest.mark.parametrize('where', ['under_a_file', 'proc'])
def test_unwritable_path_raises_at_construction(tmp_path, where):
    """An unwritable path is a RecordingError naming the path and the OS's reason."""
    if where == 'under_a_file':
        blocker = tmp_path / 'plain_file'
        blocker.write_text('x')
        target = blocker / 'run.mcap'
    else:
        target = Path('/proc/flex_deploy_sim_test/run.mcap')
    with pytest.raises(RecordingError) as info:
        McapRecorder(target)
    message = str(info.value)
    assert str(target) in message
    assert info.value.errno is not None
    assert os.strerror(info.value.errno) in message


class _FullDisk(io.BytesIO):
    """A stream that fails with ENOSPC once ``full`` is set."""

    full = False

    def write(self, data):
        if self.full:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return super().write(data)


def test_full_disk_stops_recording_without_raising():
    """A write failure sets ``error``, returns False, and nothing is raised, also on close."""
    stream = _FullDisk()
    rec = McapRecorder(stream, chunk_size=1024)
    rec.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    data = serialize_message(JointState(name=['a'], position=[1.0]))
    assert rec.write('/joint_states', data, 0)
    stream.full = True
    results = [rec.write('/joint_states', data, i * 1000) for i in range(1, 200)]
    assert results[-1] is False and False in results
    assert not rec.is_open
    assert 'No space left on device' in rec.error
    assert rec.write('/joint_states', data, 10**9) is False
    assert rec.close() is False
    assert rec.close() is False


def test_hard_kill_leaves_complete_chunks_readable(tmp_path):
    """An unclosed file is readable up to its last complete chunk with the streaming reader."""
    path = tmp_path / 'killed.mcap'
    rec = McapRecorder(path, chunk_size=2048)
    rec.add_topic('/odom', 'nav_msgs/msg/Odometry')
    sent = []
    for i in range(120):
        msg = Odometry()
        msg.header.stamp = _stamp(i * 10_000_000)
        msg.pose.pose.position.x = float(i)
        data = serialize_message(msg)
        assert rec.write('/odom', data, i * 10_000_000)
        sent.append(data)
    snapshot = tmp_path / 'snapshot.mcap'
    snapshot.write_bytes(path.read_bytes())  # what a SIGKILL now would leave on disk
    rec.close()
    per_chunk = 2048 // len(sent[0]) + 2
    got = list(recorder.read_messages(snapshot))
    assert len(sent) - per_chunk <= len(got) < len(sent)
    for i, (topic, msg_type, t_ns, data, _) in enumerate(got):
        assert (topic, msg_type, t_ns) == ('/odom', 'nav_msgs/msg/Odometry', i * 10_000_000)
        assert deserialize_message(data, Odometry).pose.pose.position.x == float(i)
    # mcap's own non-seeking reader yields the same messages before it hits the cut.
    streamed = []
    with open(snapshot, 'rb') as stream:
        with pytest.raises(EndOfFile):
            for _, _, message in NonSeekingReader(stream).iter_messages(
                    log_time_order=False):
                streamed.append(message.log_time)
    assert streamed == [t for _, _, t, _, _ in got]
    with pytest.raises(RecordingError, match='not a complete MCAP file'):
        list(recorder.read_messages(snapshot, strict=True))
    assert len(list(recorder.read_messages(path, strict=True))) == len(sent)
    assert recorder.read_channels(snapshot)[0][:2] == ('/odom', 'nav_msgs/msg/Odometry')


def test_garbage_collected_recorder_finishes_its_file(tmp_path):
    """A recorder dropped without close still writes the summary (weakref finalizer)."""
    path = tmp_path / 'dropped.mcap'
    rec = McapRecorder(path)
    rec.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    for i in range(3):
        rec.write('/clock', serialize_message(Clock(clock=_stamp(i))), i)
    del rec
    gc.collect()
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary.statistics.message_count == 3


def test_read_messages_filters_topics_and_rejects_non_mcap(recorded, tmp_path):
    """``topics`` keeps only the named topics; a non-MCAP or missing file is an error."""
    path, written = recorded
    got = list(recorder.read_messages(path, topics=['/clock']))
    assert [g[2] for g in got] == [w[2] for w in written if w[0] == '/clock']
    bogus = tmp_path / 'bogus.mcap'
    bogus.write_text('not mcap at all')
    with pytest.raises(RecordingError, match='not an MCAP file'):
        list(recorder.read_messages(bogus))
    with pytest.raises(RecordingError, match='cannot read recording'):
        recorder.read_channels(tmp_path / 'missing.mcap')


def test_write_checks_topic_and_time(tmp_path):
    """Writing an unregistered topic or a negative time is a RecordingError (a caller bug)."""
    with McapRecorder(tmp_path / 'x.mcap') as rec:
        rec.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        with pytest.raises(RecordingError, match='/clock'):
            rec.write('/other', b'', 0)
        with pytest.raises(RecordingError, match='>= 0'):
            rec.write('/clock', serialize_message(Clock()), -1)
        assert rec.add_topic('/clock', 'rosgraph_msgs/msg/Clock') == 1
        with pytest.raises(RecordingError, match='already recorded'):
            rec.add_topic('/clock', 'std_msgs/msg/Float64MultiArray')


def test_an_existing_recording_is_kept(tmp_path):
    """A path holding a recording is refused (EEXIST, naming it) and its bytes are untouched.

    With ``overwrite=True`` it is replaced; the bag-folder form is guarded the same way.
    """
    path = tmp_path / 'run.mcap'
    _record(path)
    before = path.read_bytes()
    with pytest.raises(RecordingError) as info:
        McapRecorder(path)
    assert info.value.errno == errno.EEXIST and str(path) in str(info.value)
    assert 'kept' in str(info.value)
    assert path.read_bytes() == before
    with McapRecorder(path, overwrite=True):
        pass
    assert len(path.read_bytes()) < len(before)         # replaced by an empty recording
    bag = tmp_path / 'bag'
    with McapRecorder(bag):
        pass
    with pytest.raises(RecordingError, match='exists'):
        McapRecorder(bag)


def test_the_fast_message_path_writes_the_file_mcap_writes(tmp_path, monkeypatch):
    """The recorder's own Message records against mcap's ``Writer.add_message``.

    The same serialized messages (serialized once: the serializer's alignment padding is not
    initialised), recorded once through ``_fast_add_message`` and once through the
    library's method, in several chunks (chunk_size 4096) and across a time going back
    (a log time older than the chunk's start), give the same file, byte for byte: records,
    message indexes, chunk indexes, statistics and summary.
    """
    payloads = []
    for t_ns in TIMES_NS + [10_000_000, 3_000_000_000]:
        for topic, (msg_type, msg) in _messages(t_ns).items():
            payloads.append((topic, msg_type, serialize_message(msg), t_ns))

    def record(path):
        with McapRecorder(path, metadata=USER_METADATA, chunk_size=4096) as rec:
            for topic, (msg_type, _) in _messages(0).items():
                rec.add_topic(topic, msg_type, QOS.get(topic))
            for topic, _, data, t_ns in payloads:
                assert rec.write(topic, data, t_ns)
        return Path(path).read_bytes()

    (tmp_path / 'fast').mkdir()
    (tmp_path / 'library').mkdir()
    fast = record(tmp_path / 'fast' / 'run.mcap')      # one name: the metadata holds it
    assert recorder._fast_add_message(recorder.Writer(io.BytesIO())) is not None
    monkeypatch.setattr(recorder, '_fast_add_message', lambda writer: None)
    library = record(tmp_path / 'library' / 'run.mcap')
    assert fast == library
    got = [(m.log_time, m.data) for _, _, m in make_reader(
        io.BytesIO(fast)).iter_messages(log_time_order=False)]
    assert sorted(got) == sorted((t_ns, data) for _, _, data, t_ns in payloads)


_HOLD_LOCK = (
    'import sys\n'
    'from flex_deploy_sim.recording.recorder import McapRecorder\n'
    'rec = McapRecorder(sys.argv[1], overwrite=True)\n'
    'print("recording", flush=True)\n'
    'sys.stdin.readline()\n'
    'rec.close()\n')


def test_a_second_writer_of_the_same_path_is_refused(tmp_path):
    """Two recorders of one path with overwrite: the second raises, naming path and holder.

    The first one's file stays a valid recording of its own messages; once it is closed the
    path can be recorded to again.
    """
    path = tmp_path / 'shared.mcap'
    first = McapRecorder(path, overwrite=True, chunk_size=1024)
    first.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    for i in range(100):
        assert first.write('/clock', serialize_message(Clock(clock=_stamp(i))), i)
    size = path.stat().st_size
    assert size > 0
    with pytest.raises(RecordingError) as info:
        McapRecorder(path, overwrite=True)
    text = str(info.value)
    assert str(path) in text and f'pid {os.getpid()}' in text and 'locked' in text
    assert info.value.errno == errno.EWOULDBLOCK
    assert path.stat().st_size == size                   # not truncated by the refusal
    assert first.close()
    assert [t for _, _, t, _, _ in recorder.read_messages(path, strict=True)] == list(range(100))
    with McapRecorder(path, overwrite=True):             # released on close
        pass


def test_a_writer_in_another_process_is_refused_by_pid(tmp_path):
    """A recorder in a child process holds the path: this one is refused with its pid."""
    from fault_harness import child_env
    path = tmp_path / 'held.mcap'
    child = subprocess.Popen([sys.executable, '-c', _HOLD_LOCK, str(path)],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                             env=child_env())
    try:
        assert child.stdout.readline().strip() == 'recording'
        with pytest.raises(RecordingError, match=f'process {child.pid} is recording'):
            McapRecorder(path, overwrite=True)
        child.communicate('\n', timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 0
    with open(path, 'rb') as stream:                     # the child's file, finished by it
        assert make_reader(stream).get_summary().statistics.message_count == 0
    with McapRecorder(path, overwrite=True):             # released when the child exited
        pass
