"""Launch-free tests of ``replay``: republish a recording to a subscriber in the same process."""

import re

from builtin_interfaces.msg import Time
from domains import domain_id
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from flex_deploy_sim.errors import RecordingError
from flex_deploy_sim.recording import recorder
from flex_deploy_sim.recording.recorder import McapRecorder, qos_dict
from flex_deploy_sim.ros import replay

N_MESSAGES = 50
SPACING_NS = 20_000_000  # 20 ms of recorded (sim) time between samples
T0_NS = 3_000_000_000
DOMAIN_ID = domain_id(100, 100)


def _stamp(t_ns):
    """Return a builtin_interfaces/Time for ``t_ns`` nanoseconds."""
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def _joint_state(i, t_ns):
    """Return the i-th recorded JointState."""
    msg = JointState(name=['hinge_1', 'hinge_2'], position=[0.01 * i, -0.02 * i],
                     velocity=[0.5, -0.5], effort=[float(i), 0.0])
    msg.header.stamp = _stamp(t_ns)
    msg.header.frame_id = 'hub'
    return msg


def _record(path, with_clock=True):
    """Record N_MESSAGES JointStates (and /clock) at SPACING_NS; return the JointStates."""
    sent = []
    with McapRecorder(path) as rec:
        rec.add_topic('/flex_deploy_sim/joint_states', 'sensor_msgs/msg/JointState',
                      qos_dict(depth=10))
        if with_clock:
            rec.add_topic('/clock', 'rosgraph_msgs/msg/Clock',
                          qos_dict(depth=1, reliability='best_effort'))
        for i in range(N_MESSAGES):
            t_ns = T0_NS + i * SPACING_NS
            if with_clock:
                rec.write('/clock', serialize_message(Clock(clock=_stamp(t_ns))), t_ns)
            msg = _joint_state(i, t_ns)
            rec.write('/flex_deploy_sim/joint_states', serialize_message(msg), t_ns)
            sent.append(msg)
    return sent


@pytest.fixture
def ros():
    """Yield ``(context, executor)`` of a private context on this test's own domain."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    executor = SingleThreadedExecutor(context=context)
    nodes = []
    try:
        yield context, executor, nodes
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.shutdown(context=context)


def _nodes(ros, depth=200):
    """Create the replay node and a subscriber node; return them and the received lists."""
    context, executor, nodes = ros
    replay_node = rclpy.create_node('flex_deploy_sim_replay', context=context)
    listener = rclpy.create_node('replay_listener', context=context)
    nodes += [replay_node, listener]
    executor.add_node(replay_node)
    executor.add_node(listener)
    received = {'joints': [], 'clock': []}
    listener.create_subscription(
        JointState, '/flex_deploy_sim/joint_states', received['joints'].append,
        QoSProfile(depth=depth, reliability=QoSReliabilityPolicy.RELIABLE,
                   durability=QoSDurabilityPolicy.VOLATILE))
    listener.create_subscription(
        Clock, '/clock', received['clock'].append,
        QoSProfile(depth=depth, reliability=QoSReliabilityPolicy.BEST_EFFORT))
    return replay_node, executor, received


def _drain(executor, received, n_joints, n_clock):
    """Spin until the expected counts arrived (bounded by a generous number of spins)."""
    for _ in range(400):
        if len(received['joints']) >= n_joints and len(received['clock']) >= n_clock:
            return
        executor.spin_once(timeout_sec=0.01)


def _clock_ns(msg):
    """Return the nanoseconds of a Clock message."""
    return msg.clock.sec * 1_000_000_000 + msg.clock.nanosec


def test_replay_at_twice_the_rate_delivers_everything(ros, tmp_path):
    """At --rate 2 every message arrives in order and equal; the schedule is half-spaced."""
    path = tmp_path / 'run.mcap'
    sent = _record(path)
    node, executor, received = _nodes(ros)
    replayer = replay.Replayer(node, str(path), rate=2.0, topics=None, clock=True,
                               loop=False, delay=0.3, wait_subscribers=1, wait_timeout=20.0,
                               keep_schedule=True)
    assert replayer.clock_publisher is None  # the recording's own /clock is replayed
    counts = replayer.run(executor)
    _drain(executor, received, N_MESSAGES, N_MESSAGES)
    assert counts == {'/flex_deploy_sim/joint_states': N_MESSAGES, '/clock': N_MESSAGES}
    assert replayer.loops == 1
    # Delivered: all, in order, equal to what was recorded.
    joints = received['joints']
    assert len(joints) == N_MESSAGES
    for got, want in zip(joints, sent):
        assert got == want
    # The schedule: message i due (t_i - t_0) / rate after the start, i.e. 10 ms apart, and
    # never published before it was due.
    due = {}
    for topic, log_time_ns, due_s, published_s in replayer.schedule:
        due.setdefault(topic, []).append((log_time_ns, due_s))
        assert published_s >= due_s
    for topic, entries in due.items():
        assert [t for t, _ in entries] == [T0_NS + i * SPACING_NS for i in range(N_MESSAGES)]
        for t_ns, due_s in entries:
            # due_s is a difference of time.monotonic() readings, whose spacing is 2e-12 s
            # after 5 h of uptime: 1 us is far below the 10 ms between messages.
            assert due_s == pytest.approx((t_ns - T0_NS) / 1e9 / 2.0, abs=1e-6)
    # /clock (best effort, so count only what arrived): increasing, inside the recorded span;
    # the replayed schedule spans the same sim time as the recording.
    clocks = [_clock_ns(c) for c in received['clock']]
    assert clocks and clocks == sorted(clocks)
    assert T0_NS <= clocks[0] and clocks[-1] <= T0_NS + (N_MESSAGES - 1) * SPACING_NS
    clock_times = [t for t, _ in due['/clock']]
    assert clock_times[-1] - clock_times[0] == (N_MESSAGES - 1) * SPACING_NS


def test_replay_generates_clock_from_log_time(ros, tmp_path):
    """With --clock and no recorded /clock, /clock carries each message's log time."""
    path = tmp_path / 'noclock.mcap'
    _record(path, with_clock=False)
    node, executor, received = _nodes(ros)
    replayer = replay.Replayer(node, str(path), rate=4.0, topics=None, clock=True,
                               loop=False, delay=0.3, wait_subscribers=1, wait_timeout=20.0)
    assert replayer.clock_publisher is not None
    counts = replayer.run(executor)
    _drain(executor, received, N_MESSAGES, N_MESSAGES)
    assert counts == {'/flex_deploy_sim/joint_states': N_MESSAGES, '/clock': N_MESSAGES}
    assert len(received['joints']) == N_MESSAGES
    clocks = [_clock_ns(c) for c in received['clock']]
    assert clocks == sorted(clocks)
    assert set(clocks) <= {T0_NS + i * SPACING_NS for i in range(N_MESSAGES)}
    stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
              for m in received['joints']]
    assert stamps == [T0_NS + i * SPACING_NS for i in range(N_MESSAGES)]


def test_replay_topic_filter_and_loop(ros, tmp_path):
    """--topics limits the publishers; --loop repeats until stop()."""
    path = tmp_path / 'run.mcap'
    _record(path)
    node, executor, received = _nodes(ros)
    replayer = replay.Replayer(node, str(path), rate=10.0,
                               topics=['/flex_deploy_sim/joint_states'], clock=False,
                               loop=True, delay=0.3, wait_subscribers=1, wait_timeout=20.0)
    assert list(replayer.publishers) == ['/flex_deploy_sim/joint_states']

    def stop_after_two_passes(msg):
        if len(received['joints']) >= 2 * N_MESSAGES:
            replayer.stop()
    node.create_subscription(JointState, '/flex_deploy_sim/joint_states',
                             stop_after_two_passes, 200)
    replayer.run(executor)
    assert replayer.loops >= 2
    assert replayer.counts['/flex_deploy_sim/joint_states'] >= 2 * N_MESSAGES
    assert '/clock' not in replayer.counts
    assert received['clock'] == []
    with pytest.raises(RecordingError, match='/nope'):
        replay.Replayer(node, str(path), topics=['/nope'])


def test_qos_profile_from_recorded_metadata():
    """The recorded offered_qos_profiles become the publisher's QoS; none gives reliable 10."""
    from flex_deploy_sim.recording.recorder import qos_yaml
    profile = replay.qos_profile_from_metadata(
        {'offered_qos_profiles': qos_yaml(qos_dict(depth=3, reliability='best_effort',
                                                   durability='transient_local'))})
    assert profile.depth == 3
    assert profile.reliability == QoSReliabilityPolicy.BEST_EFFORT
    assert profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL
    fallback = replay.qos_profile_from_metadata({})
    assert fallback.depth == 10 and fallback.reliability == QoSReliabilityPolicy.RELIABLE


def test_main_reports_missing_and_unreadable_files(tmp_path, capsys):
    """A missing or non-MCAP file exits with 1 and says why; a bad rate is a usage error."""
    assert replay.main([str(tmp_path / 'missing.mcap')]) == replay.EXIT_ERROR
    assert 'missing.mcap' in capsys.readouterr().err
    bogus = tmp_path / 'bogus.mcap'
    bogus.write_bytes(b'plain text, no magic')
    assert replay.main([str(bogus), '--ros-args', '-r', '__ns:=/x']) == replay.EXIT_ERROR
    assert 'not an MCAP file' in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        replay.main([str(bogus), '--rate', '0'])
    assert info.value.code == 2


def _record_with_a_command_input(path):
    """Record joint states, /clock and a simulator command input (hinge targets)."""
    with McapRecorder(path) as rec:
        rec.add_topic('/flex_deploy_sim/joint_states', 'sensor_msgs/msg/JointState',
                      qos_dict(depth=10))
        rec.add_topic('/sim_node/hinge_targets', 'sensor_msgs/msg/JointState',
                      qos_dict(depth=10))
        for i in range(3):
            t_ns = T0_NS + i * SPACING_NS
            data = serialize_message(_joint_state(i, t_ns))
            rec.write('/flex_deploy_sim/joint_states', data, t_ns)
            rec.write('/sim_node/hinge_targets', data, t_ns)


def test_the_subscriber_wait_skips_the_command_inputs_and_takes_a_named_list(ros, tmp_path):
    """--wait-subscribers waits on what a viewer reads, not on the inputs only a sim reads.

    The listener subscribes to the joint states only: the default wait is met; a wait named
    on the command input is not (it times out and says on which topic); an unknown name is
    refused with the replayed topics.
    """
    path = tmp_path / 'run.mcap'
    _record_with_a_command_input(path)
    node, executor, _ = _nodes(ros)
    replayer = replay.Replayer(node, str(path), wait_subscribers=1, wait_timeout=20.0)
    assert replayer.wait_topics == ['/flex_deploy_sim/joint_states']
    assert replay.is_command_input('/renamed_sim/hinge_targets')
    assert replayer.wait_for_subscribers(executor)
    named = replay.Replayer(node, str(path), wait_subscribers=1, wait_timeout=0.3,
                            wait_topics=['/sim_node/hinge_targets'])
    assert not named.wait_for_subscribers(executor)
    with pytest.raises(RecordingError, match='/nowhere'):
        replay.Replayer(node, str(path), wait_subscribers=1, wait_topics=['/nowhere'])


def _damaged_recordings(tmp_path):
    """Return ``{kind: path}``: a recording cut in half, one with a CRC-bad chunk, empties."""
    whole = tmp_path / 'whole.mcap'
    with McapRecorder(whole, chunk_size=1024, flush_period=0) as rec:
        rec.add_topic('/flex_deploy_sim/joint_states', 'sensor_msgs/msg/JointState')
        for i in range(N_MESSAGES):
            t_ns = T0_NS + i * SPACING_NS
            rec.write('/flex_deploy_sim/joint_states', serialize_message(_joint_state(i, t_ns)),
                      t_ns)
    data = whole.read_bytes()
    last = serialize_message(_joint_state(N_MESSAGES - 1, T0_NS + (N_MESSAGES - 1) * SPACING_NS))
    flipped = bytearray(data)
    flipped[data.rindex(last[-16:]) + 3] ^= 0xFF      # a hinge effort in the last chunk
    files = {'truncated': data[:len(data) // 2], 'corrupt': bytes(flipped), 'empty': b'',
             'magic only': data[:8]}
    paths = {}
    for kind, content in files.items():
        paths[kind] = tmp_path / f'{kind.replace(" ", "_")}.mcap'
        paths[kind].write_bytes(content)
    return paths


@pytest.mark.parametrize('kind, needle', [('corrupt', 'CRC mismatch'), ('empty', '0 bytes'),
                                          ('magic only', 'only 8 bytes')])
def test_main_refuses_corrupt_and_empty_recordings(tmp_path, capsys, kind, needle):
    """Exit 1 and the reason (the byte offset of a corrupt chunk); nothing is replayed."""
    path = _damaged_recordings(tmp_path)[kind]
    assert replay.main([str(path), '--rate', '50']) == replay.EXIT_ERROR
    out, err = capsys.readouterr()
    assert err.startswith(f'replay: {path}: ') and needle in err and out == ''
    if kind == 'corrupt':
        assert re.search(r'Chunk at byte \d+', err) and 'recover' in err


def test_main_replays_the_readable_part_of_a_truncated_recording(tmp_path, capsys):
    """A file cut in half: a warning with the count and time, the messages before the cut."""
    path = _damaged_recordings(tmp_path)['truncated']
    readable = list(recorder.read_messages(path))
    assert 0 < len(readable) < N_MESSAGES
    assert replay.main([str(path), '--rate', '50']) == replay.EXIT_OK
    out, err = capsys.readouterr()
    assert err.startswith(f'replay: warning: {path}: truncated')
    assert f'replaying the {len(readable)} messages before the cut' in err
    assert f'replayed {path}: {len(readable)} messages' in out
