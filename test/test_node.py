"""Launch-free tests of ``sim_node``: topics, commands, pause/reset, batch agreement, MCAP.

Each test has a private ``rclpy.Context`` on a domain of this module's own
(``DOMAIN_ID``), a ``SingleThreadedExecutor`` and nodes made with ``parameter_overrides``.
The executor is pumped to a condition with a generous deadline; nothing asserts wall-clock
durations. The scenario is Case 1 (two bars) cut down to one element per bar and
``dt = 0.5 s`` so that a run of tens of sim seconds takes about a second.
"""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys

from domains import domain_id
from mcap.reader import make_reader
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from ros_harness import RosEnv
import yaml

from flex_deploy_sim.errors import RecordingError
from flex_deploy_sim.recording.recorder import read_messages, read_metadata
from flex_deploy_sim.ros import messages
from flex_deploy_sim.ros import outputs
from flex_deploy_sim.ros.sim_node import NodeConfigError, SimNode
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies import batch

ROOT = Path(__file__).resolve().parent.parent
# Domains 10..99 belong to the node tests (the recorder/replay tests use 100 and up).
DOMAIN_ID = domain_id(13, 40)
SCENARIO = 'case1_2bar_L1_iratio5'
#: RIHS01 hash of tf2_msgs/msg/TFMessage on Jazzy (``ros2 topic info --verbose /tf``).
TF_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'
SMALL = ['bars[0].elements=1', 'bars[1].elements=1', 'solver.dt=0.5', 'duration=30']
DT = 0.5
TIMEOUT = 60.0          # generous deadline of every wait [wall s]
# Paced well above real time but below the solver's speed, so the in-process subscriber
# keeps up (a single-threaded executor takes one message per topic per wait).
FAST = 20.0

TYPES = {key: outputs.topic_type(key) for key in outputs.STATE_TOPICS}


def _msg_class(msg_type):
    import importlib

    pkg, _, name = msg_type.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def _stamp_ns(key, msg):
    if key == 'clock':
        return messages.stamp_to_ns(msg.clock)
    if key == 'markers':
        return messages.stamp_to_ns(msg.markers[-1].header.stamp)
    if key in ('modal_amplitudes', 'modal_frequencies'):
        return None
    return messages.stamp_to_ns(msg.header.stamp)


def _yaw(q):
    return 2.0 * math.atan2(q.z, q.w)


class Probe:
    """A node in the test that subscribes to every state topic and calls the services."""

    def __init__(self, ros, node_name='sim_node'):
        self.node = rclpy.create_node('probe', context=ros.ctx)
        self.received = {key: [] for key in outputs.STATE_TOPICS}
        names = outputs.topic_names(node_name)
        qos = QoSProfile(depth=1000)
        for key in outputs.STATE_TOPICS:
            self.node.create_subscription(
                _msg_class(TYPES[key]), names[key],
                lambda msg, key=key: self.received[key].append(msg), qos)
        self.publishers = {
            kind: self.node.create_publisher(_msg_class(outputs.topic_type(kind)),
                                             names[kind], QoSProfile(depth=10))
            for kind in outputs.COMMAND_TOPICS}
        from std_srvs.srv import SetBool, Trigger

        self.reset_client = self.node.create_client(Trigger, f'/{node_name}/reset')
        self.pause_client = self.node.create_client(SetBool, f'/{node_name}/pause')
        self.Trigger, self.SetBool = Trigger, SetBool
        ros.executor.add_node(self.node)

    def clock_s(self):
        clocks = self.received['clock']
        return messages.stamp_to_ns(clocks[-1].clock) * 1e-9 if clocks else -1.0

    def call(self, ros, client, request):
        assert client.wait_for_service(timeout_sec=TIMEOUT)
        future = client.call_async(request)
        ros.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        assert future.done()
        return future.result()

    def pause(self, ros, flag):
        return self.call(ros, self.pause_client, self.SetBool.Request(data=flag))

    def reset(self, ros):
        return self.call(ros, self.reset_client, self.Trigger.Request())


class Ros(RosEnv):
    """A private context, an executor and helpers to make nodes and pump."""

    def __init__(self):
        super().__init__(DOMAIN_ID, TIMEOUT)

    def sim_node(self, overrides=SMALL, **params):
        params.setdefault('real_time_factor', FAST)
        params.setdefault('publish_period', DT)
        params['scenario_overrides'] = list(overrides)
        return self.add(SimNode(context=self.ctx, parameter_overrides=[
            Parameter(name, value=value) for name, value in params.items()]))

    def probe(self):
        probe = Probe(self)
        self.add(probe.node, spin=False)     # Probe adds itself to the executor
        return probe

    def drain(self, cycles=50):
        """Give in-flight messages a chance to arrive (a fixed number of short spins)."""
        for _ in range(cycles):
            self.executor.spin_once(timeout_sec=0.01)


@pytest.fixture
def ros():
    env = Ros()
    try:
        yield env
    finally:
        env.close()


def _received_all(probe, keys=tuple(outputs.STATE_TOPICS)):
    return all(probe.received[k] for k in keys)


def _run_to_end(ros, node, probe):
    """Pump until the node reached its duration and the last samples arrived."""
    ros.spin_until(lambda: node.done)
    end = node.clock_ns()
    ros.spin_until(lambda: probe.received['joint_states'] and messages.stamp_to_ns(
        probe.received['joint_states'][-1].header.stamp) >= end)
    ros.drain()


# ----------------------------------------------------------------------------------------------
# Topics, types, frames, clock
# ----------------------------------------------------------------------------------------------

def test_every_topic_with_types_frames_and_monotonic_clock(ros):
    """Every documented topic arrives with its type and frame ids; /clock only increases."""
    probe = ros.probe()
    node = ros.sim_node(duration=10.0, frame_id='w_test', hub_frame_id='hub_test')
    _run_to_end(ros, node, probe)
    assert _received_all(probe)
    graph = dict(probe.node.get_topic_names_and_types())
    for key, name in outputs.topic_names().items():
        assert graph.get(name) == [outputs.topic_type(key)], (name, graph.get(name))
    r = probe.received
    clocks = [messages.stamp_to_ns(m.clock) for m in r['clock']]
    assert all(b > a for a, b in zip(clocks, clocks[1:]))
    assert clocks[0] == 0 and clocks[-1] == messages.seconds_to_ns(10.0)
    assert len(clocks) == 21                    # t = 0 and every step of 0.5 s
    odom = r['odometry'][-1]
    assert odom.header.frame_id == 'w_test' and odom.child_frame_id == 'hub_test'
    assert r['poses'][-1].header.frame_id == 'w_test'
    assert len(r['poses'][-1].poses) == 6       # 2 bars x (2 elements... 1 element: 3 nodes)
    js = r['joint_states'][-1]
    assert list(js.name) == ['bar2_hinge']
    assert len(js.position) == len(js.velocity) == len(js.effort) == 1
    for key in ('modal_amplitudes', 'modal_frequencies'):
        layout = r[key][-1].layout
        assert [(d.label, d.size, d.stride) for d in layout.dim] == [('mode', 4, 4)]
        assert len(r[key][-1].data) == 4
    freqs = r['modal_frequencies'][-1].data
    assert all(b >= a > 0 for a, b in zip(freqs, freqs[1:]))
    marks = r['markers'][-1].markers
    assert [m.type for m in marks] == [marks[0].CUBE, marks[0].LINE_STRIP, marks[0].LINE_STRIP]
    assert all(m.header.frame_id == 'w_test' for m in marks)
    assert [len(m.points) for m in marks[1:]] == [3, 3]
    status = r['diagnostics'][-1].status[0]
    assert status.name == messages.DIAGNOSTIC_NAME
    keys = {kv.key for kv in status.values}
    for needed in ('real time factor (achieved)', 'newton iterations', 'step cuts',
                   'hinge constraint error [rad]', 'angular momentum drift [kg m^2/s]',
                   'rejected commands (targets)', 'recording'):
        assert needed in keys
    # Stamps of the sample topics are those of /clock.
    stamps = {_stamp_ns('odometry', m) for m in r['odometry']}
    assert stamps <= set(clocks)


def test_a_late_viewer_gets_the_structure_of_a_finished_run(ros):
    """~/markers is transient-local (depth 1): a subscriber that joins after the end gets it.

    Nobody subscribes while the node runs and nothing is recorded; once the node has
    reached its duration, a transient-local subscriber receives one MarkerArray at once,
    the bytes of the last sample's (stamped at the end).
    """
    from rclpy.qos import DurabilityPolicy
    from visualization_msgs.msg import MarkerArray
    node = ros.sim_node(duration=1.0)
    ros.spin_until(lambda: node.done)
    stamp_ns, data = node.outputs.last['markers']
    assert stamp_ns == node.clock_ns()
    viewer = ros.add(rclpy.create_node(f'late_viewer_{os.getpid()}', context=ros.ctx))
    got = []
    viewer.create_subscription(
        MarkerArray, '/sim_node/markers', got.append,
        QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL), raw=True)
    ros.spin_until(lambda: got)
    ros.drain()
    assert len(got) == 1 and bytes(got[0]) == bytes(data)


def test_bad_parameters_refused_at_start_and_at_runtime(ros):
    """A bad value at start-up raises with the reason; at runtime it is refused."""
    with pytest.raises(NodeConfigError, match='publish_period'):
        ros.sim_node(publish_period=0.1)        # < dt = 0.5
    with pytest.raises(Exception, match='real_time_factor'):
        ros.sim_node(real_time_factor=-1.0)
    with pytest.raises(Exception, match='scenario'):
        ros.sim_node(scenario='no_such_scenario')
    with pytest.raises(RecordingError, match='cannot record'):
        ros.sim_node(record_path='/proc/no_such_dir/run.mcap')
    node = ros.sim_node(duration=1.0)
    result = node.set_parameters([Parameter('publish_period', value=0.2)])[0]
    assert not result.successful and 'publish_period' in result.reason
    result = node.set_parameters([Parameter('scenario', value='case1_2bar_L2_iratio1')])[0]
    assert not result.successful and 'read-only' in result.reason
    result = node.set_parameters([Parameter('max_accel', value=0.0)])[0]
    assert not result.successful and 'max_accel' in result.reason
    result = node.set_parameters([Parameter('real_time_factor', value=float('nan'))])[0]
    assert not result.successful
    result = node.set_parameters([Parameter('real_time_factor', value=3.0),
                                  Parameter('publish_period', value=1.0)])[0]
    assert result.successful
    assert node.cfg['real_time_factor'] == 3.0 and node.cfg['publish_period'] == 1.0
    desc = node.describe_parameter('modal.n_modes')
    assert desc.read_only and desc.integer_range[0].to_value == 50


# ----------------------------------------------------------------------------------------------
# Commands
# ----------------------------------------------------------------------------------------------

def _joint_states(probe):
    return [(messages.stamp_to_ns(m.header.stamp), m.position[0], m.velocity[0])
            for m in probe.received['joint_states']]


def _targets(names, positions, velocities=()):
    from sensor_msgs.msg import JointState

    return JointState(name=list(names), position=list(positions), velocity=list(velocities))


def _trajectory(names, points):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory(joint_names=list(names))
    for t, positions in points:
        sec = int(math.floor(t))
        msg.points.append(JointTrajectoryPoint(
            positions=list(positions),
            time_from_start=Duration(sec=sec, nanosec=int(round((t - sec) * 1e9)))))
    return msg


def _stamped(msg, seconds):
    """Return ``msg`` with its header stamped at ``seconds`` of the published clock."""
    sec = int(math.floor(seconds))
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = int(round((seconds - sec) * 1e9))
    return msg


def _array(values):
    from std_msgs.msg import Float64MultiArray

    return Float64MultiArray(data=list(values))


def test_hinge_target_moves_smoothly_and_retarget_stays_smooth(ros):
    """A target is reached with a continuous rate; a new target mid-move stays smooth."""
    probe = ros.probe()
    node = ros.sim_node(auto_deploy=False, default_max_rate=0.2, max_accel=0.05)
    ros.spin_until(lambda: node.clock_ns() > 0 and probe.publishers['targets']
                   .get_subscription_count() > 0)
    probe.publishers['targets'].publish(_targets(['bar2_hinge'], [0.6], [0.15]))
    ros.spin_until(lambda: node.accepted['targets'] == 1)
    t_first = node.sim.t
    ros.spin_until(lambda: node.sim.t >= t_first + 3.0)
    probe.publishers['targets'].publish(_targets(['bar2_hinge'], [0.3]))
    ros.spin_until(lambda: node.accepted['targets'] == 2)
    final = node.sim.inputs.hinge_schedules[0]
    ros.spin_until(lambda: node.sim.t > final.end_time + 2 * DT)
    ros.drain()
    samples = _joint_states(probe)
    assert samples[-1][1] == pytest.approx(0.3, abs=1e-6)
    assert samples[-1][2] == pytest.approx(0.0, abs=1e-9)
    rates = np.array([s[2] for s in samples])
    positions = np.array([s[1] for s in samples])
    assert positions.max() > 0.1                # it moved
    assert rates.max() > 0.05 and rates.min() < -0.01     # forwards, then back
    assert np.abs(rates).max() <= 0.2 + 1e-9
    # |rate change| per sample <= max_accel * dt: no jump at the start or at the retarget.
    assert np.abs(np.diff(rates)).max() <= 0.05 * DT * (1 + 1e-6)


def test_trajectory_header_stamp_sets_its_start(ros):
    """A trajectory's points are reached at its header stamp + time_from_start (1e-9 rad).

    Points already past are dropped, a trajectory with none left is rejected and changes
    nothing, and stamp 0 starts on receipt.
    """
    probe = ros.probe()
    node = ros.sim_node(auto_deploy=False, duration=30.0, default_max_rate=0.5,
                        max_accel=2.0)            # the limits the trajectories keep
    ros.spin_until(lambda: probe.publishers['trajectory'].get_subscription_count() > 0)
    ros.spin_until(lambda: node.sim.t >= 3.0)
    probe.pause(ros, True)
    now = node.clock_ns() * 1e-9
    start = now + 4 * DT                                   # in the future, on a step
    probe.publishers['trajectory'].publish(
        _stamped(_trajectory(['bar2_hinge'], [(2.0, [0.3]), (4.0, [0.5])]), start))
    ros.spin_until(lambda: node.accepted['trajectory'] == 1)
    schedule = node.sim.inputs.hinge_schedules[0]
    assert schedule.evaluate(start + 2.0)[0] == pytest.approx(0.3, abs=1e-9)
    assert schedule.evaluate(start + 4.0)[0] == pytest.approx(0.5, abs=1e-9)
    probe.publishers['trajectory'].publish(
        _stamped(_trajectory(['bar2_hinge'], [(1.0, [0.1])]), now - 2.0))      # all past
    ros.spin_until(lambda: node.rejected['trajectory'] == 1)
    assert node.sim.inputs.hinge_schedules[0] is schedule
    # Partly past: the points still ahead are kept, at their stamped times.
    probe.publishers['trajectory'].publish(
        _stamped(_trajectory(['bar2_hinge'], [(1.0, [0.1]), (3.0, [-0.2])]), now - 2.0))
    ros.spin_until(lambda: node.accepted['trajectory'] == 2)
    assert node.sim.inputs.hinge_schedules[0].evaluate(now + 1.0)[0] == pytest.approx(
        -0.2, abs=1e-9)
    probe.publishers['trajectory'].publish(_trajectory(['bar2_hinge'], [(2.0, [0.25])]))
    ros.spin_until(lambda: node.accepted['trajectory'] == 3)
    assert node.sim.inputs.hinge_schedules[0].evaluate(now + 2.0)[0] == pytest.approx(
        0.25, abs=1e-9)


BAD_COMMANDS = [
    ('targets', _targets(['no_such_hinge'], [0.1])),
    ('targets', _targets(['bar2_hinge'], [float('nan')])),
    ('targets', _targets(['bar2_hinge'], [7.0])),             # limits are +-2 pi
    ('targets', _targets(['bar2_hinge', 'bar2_hinge'], [0.1, 0.2])),
    ('array', _array([0.1, 0.2])),                            # one hinge, two values
    ('trajectory', _trajectory(['bar2_hinge'], [(2.0, [0.1]), (1.0, [0.2])])),
]


def _paused_command_run(ros, bad):
    """Pause at t = 0, send a target (and the bad commands), resume; return joint states."""
    probe = ros.probe()
    node = ros.sim_node(auto_deploy=False, default_max_rate=0.2, max_accel=0.05,
                        duration=12.0)
    ros.spin_until(lambda: probe.received['clock']
                   and probe.publishers['targets'].get_subscription_count() > 0
                   and probe.publishers['array'].get_subscription_count() > 0
                   and probe.publishers['trajectory'].get_subscription_count() > 0)
    probe.pause(ros, True)
    probe.publishers['targets'].publish(_targets(['bar2_hinge'], [0.4]))
    ros.spin_until(lambda: node.accepted['targets'] == 1)
    schedules = node.sim.inputs.hinge_schedules
    if bad:
        for kind, msg in BAD_COMMANDS:
            probe.publishers[kind].publish(msg)
        ros.spin_until(lambda: sum(node.rejected.values()) == len(BAD_COMMANDS))
        assert node.sim.inputs.hinge_schedules is schedules
    probe.pause(ros, False)
    _run_to_end(ros, node, probe)
    result = _joint_states(probe), dict(node.rejected), probe.received['diagnostics'][-1]
    ros.destroy(node)
    ros.destroy(probe.node)
    return result


def test_bad_commands_rejected_counted_and_change_nothing(ros):
    """Each kind of bad command is rejected and counted; the motion is that of a clean run."""
    clean, clean_rejected, _ = _paused_command_run(ros, bad=False)
    dirty, rejected, diag = _paused_command_run(ros, bad=True)
    assert clean_rejected == {'targets': 0, 'array': 0, 'trajectory': 0, 'wrench': 0, 'effort': 0}
    assert rejected == {'targets': 4, 'array': 1, 'trajectory': 1, 'wrench': 0, 'effort': 0}
    values = {kv.key: kv.value for kv in diag.status[0].values}
    assert values['rejected commands (targets)'] == '4'
    assert values['rejected commands (array)'] == '1'
    assert values['rejected commands (trajectory)'] == '1'
    clean_at = {stamp: (p, v) for stamp, p, v in clean}
    dirty_at = {stamp: (p, v) for stamp, p, v in dirty}
    common = sorted(set(clean_at) & set(dirty_at))
    assert len(common) >= 20
    for stamp in common:
        assert dirty_at[stamp] == clean_at[stamp]
    assert clean_at[common[-1]][0] == pytest.approx(0.4, abs=1e-6)


# ----------------------------------------------------------------------------------------------
# Pause, reset
# ----------------------------------------------------------------------------------------------

def test_pause_stops_time_and_reset_keeps_clock_monotonic(ros):
    """Paused, sim time stands still; reset returns to the initial state, /clock goes on."""
    probe = ros.probe()
    node = ros.sim_node()
    ros.spin_until(lambda: probe.clock_s() >= 8.0)
    assert probe.pause(ros, True).success
    t_paused = node.sim.t
    ros.drain()
    clock_at_pause = probe.clock_s()
    n_clock = len(probe.received['clock'])
    ros.drain(100)
    assert node.sim.t == t_paused
    assert len(probe.received['clock']) == n_clock
    assert probe.clock_s() == pytest.approx(t_paused, abs=1e-9) == clock_at_pause
    odom_before = probe.received['odometry'][-1]
    assert abs(_yaw(odom_before.pose.pose.orientation)) > 1e-6   # the hub turned
    assert probe.reset(ros).success
    ros.spin_until(lambda: messages.stamp_to_ns(probe.received['odometry'][-1].header.stamp)
                   > messages.stamp_to_ns(odom_before.header.stamp))
    first = probe.received['odometry'][-1]
    q = first.pose.pose.orientation
    assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)
    assert probe.received['joint_states'][-1].position[0] == 0.0
    assert node.sim.t == 0.0
    assert probe.pause(ros, False).success
    ros.spin_until(lambda: probe.clock_s() >= t_paused + 3.0)
    clocks = [messages.stamp_to_ns(m.clock) for m in probe.received['clock']]
    assert all(b > a for a, b in zip(clocks, clocks[1:]))


def test_failed_step_keeps_node_alive_with_error_diagnostic(ros, tmp_path):
    """A step that does not converge: ERROR diagnostic, no new state, recording written out.

    The recording stays open (a reset goes on into the same file, issue 12) with every
    message written to the file; it is finished when the node closes.
    """
    probe = ros.probe()
    path = tmp_path / 'fail.mcap'
    node = ros.sim_node(SMALL + ['solver.max_iterations=1', 'solver.max_step_cuts=0'],
                        record_path=str(path))
    ros.spin_until(lambda: node.failure is not None)
    ros.spin_until(lambda: any(m.status[0].level == m.status[0].ERROR
                               for m in probe.received['diagnostics']))
    error = [m for m in probe.received['diagnostics'] if m.status[0].level == m.status[0].ERROR]
    assert 'did not converge' in error[0].status[0].message
    assert node.sim.t == 0.0
    ros.drain()
    assert all(messages.stamp_to_ns(m.clock) == 0 for m in probe.received['clock'])
    rec = node.outputs.recorder
    assert rec.is_open and rec.written_count == rec.message_count > 0
    assert probe.reset(ros).success
    assert node.close()
    summary = make_reader(open(path, 'rb')).get_summary()
    assert summary is not None and summary.statistics.message_count >= rec.written_count


# ----------------------------------------------------------------------------------------------
# Agreement with the batch command
# ----------------------------------------------------------------------------------------------

def test_rigid_case1_hub_angle_matches_batch_csv(ros, tmp_path):
    """The published hub yaw of rigid Case 1 equals the batch command's CSV to 1e-9 rad."""
    overrides = SMALL + ['model=rigid']
    csv_path = tmp_path / 'batch.csv'
    _, rows = batch.run_batch(SCENARIO, overrides, csv_path=str(csv_path), quiet=True)
    data = np.genfromtxt(csv_path, delimiter=',', names=True)
    probe = ros.probe()
    node = ros.sim_node(overrides, duration=30.0)
    _run_to_end(ros, node, probe)
    t = np.array([_stamp_ns('odometry', m) / 1e9 for m in probe.received['odometry']])
    yaw = np.unwrap([_yaw(m.pose.pose.orientation) for m in probe.received['odometry']])
    assert t[0] == 0.0 and t[-1] == 30.0 and len(t) == len(data['t'])
    np.testing.assert_allclose(t, data['t'], rtol=0, atol=1e-12)
    assert np.abs(data['hub_angle']).max() > 1e-3
    np.testing.assert_allclose(yaw, data['hub_angle'], rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------------------------
# Recording
# ----------------------------------------------------------------------------------------------

def test_recording_round_trip(ros, tmp_path):
    """Every topic recorded with its schema and cdr; decoded equals published; stamps."""
    probe = ros.probe()
    path = tmp_path / 'run.mcap'
    node = ros.sim_node(duration=10.0, record_path=str(path), auto_deploy=False)
    ros.spin_until(lambda: probe.clock_s() >= 2.0
                   and probe.publishers['targets'].get_subscription_count() > 0)
    probe.publishers['targets'].publish(_targets(['bar2_hinge'], [0.2]))
    probe.publishers['array'].publish(_array([1.0, 2.0]))       # rejected, still recorded
    ros.spin_until(lambda: node.accepted['targets'] == 1 and node.rejected['array'] == 1)
    _run_to_end(ros, node, probe)
    assert node.close()

    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary.statistics.message_count > 0
    channels = {c.topic: c for c in summary.channels.values()}
    names = outputs.topic_names()
    for key, topic in names.items():
        channel = channels[topic]
        assert channel.message_encoding == 'cdr'
        schema = summary.schemas[channel.schema_id]
        assert schema.name == outputs.topic_type(key) and schema.encoding == 'ros2msg'
        assert 'offered_qos_profiles' in channel.metadata
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')

    recorded = {key: [] for key in names}
    by_topic = {topic: key for key, topic in names.items()}
    tf_stamps = []                      # /tf: no tf2_msgs here (test_tf.py decodes it)
    assert channels['/tf'].metadata['topic_type_hash'] == TF_HASH
    static = []                         # /tf_static: one message, with the first sample
    for topic, msg_type, log_ns, data, _ in read_messages(path):
        if topic == '/tf':
            tf_stamps.append(log_ns)
            continue
        if topic == '/tf_static':
            static.append(log_ns)
            continue
        key = by_topic[topic]
        recorded[key].append((log_ns, deserialize_message(data, _msg_class(msg_type))))
    for key in outputs.STATE_TOPICS:
        got = probe.received[key]
        rec = [m for _, m in recorded[key]]
        assert len(got) == len(rec) > 0, key
        for a, b in zip(got, rec):
            assert a == b, key
        for log_ns, msg in recorded[key]:
            stamp = _stamp_ns(key, msg)
            if stamp is not None:
                assert log_ns == stamp, key
    # The samples without a header share the stamps of the sample topics.
    assert ([t for t, _ in recorded['modal_amplitudes']]
            == [t for t, _ in recorded['joint_states']] == tf_stamps)
    assert static == tf_stamps[:1]
    assert channels['/tf_static'].metadata['topic_type_hash'] == TF_HASH
    assert 'transient_local' in channels['/tf_static'].metadata['offered_qos_profiles']
    assert [m.position[0] for _, m in recorded['targets']] == [0.2]
    assert [list(m.data) for _, m in recorded['array']] == [[1.0, 2.0]]
    assert recorded['targets'][0][0] >= messages.seconds_to_ns(2.0)

    meta = read_metadata(path)
    assert yaml.safe_load(meta['scenario']['yaml']) == node.sim.scenario.to_dict()
    assert meta['package']['name'] == 'flex_deploy_sim'
    assert meta['parameters']['record_path'] == str(path)
    assert meta['parameters']['auto_deploy'] == 'False'
    assert 'rosbag2' in meta


def test_sigint_leaves_complete_mcap(ros, tmp_path):
    """A node in its own process stopped with SIGINT exits 0 and leaves a finished MCAP."""
    path = tmp_path / 'sigint.mcap'
    probe = ros.probe()
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(DOMAIN_ID)
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT), env.get('PYTHONPATH', '')])
    args = [sys.executable, '-c', 'import sys; from flex_deploy_sim.ros.sim_node import main; '
            'sys.exit(main(sys.argv[1:]))', '--ros-args', '-p', 'real_time_factor:=5.0',
            '-p', 'publish_period:=0.5', '-p', f'record_path:={path}', '-p',
            'scenario_overrides:=[bars.0.elements=1,bars.1.elements=1,solver.dt=0.5]']
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        ros.spin_until(lambda: probe.clock_s() >= 2.0 or proc.poll() is not None)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out + err
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics.message_count > 0
    topics = {c.topic for c in summary.channels.values()}
    assert set(outputs.topic_names().values()) <= topics
    clocks = [messages.stamp_to_ns(deserialize_message(data, _msg_class(t)).clock)
              for _, t, _, data, _ in read_messages(path, topics=['/clock'], strict=True)]
    assert clocks[-1] >= messages.seconds_to_ns(2.0)


# ----------------------------------------------------------------------------------------------
# Re-simulation
# ----------------------------------------------------------------------------------------------

def _hub_angles(path):
    out = {}
    topic = outputs.topic_names()['odometry']
    for _, msg_type, log_ns, data, _ in read_messages(path, topics=[topic]):
        msg = deserialize_message(data, _msg_class(msg_type))
        out[log_ns] = _yaw(msg.pose.pose.orientation)
    return out


def _resimulate(ros, node, first, second, duration):
    """Close the live ``node``; re-simulate ``first`` into ``second``; check the hub angles.

    Returns the re-simulating node (closed). The hub angles of both recordings must have
    the same stamps and agree to 1e-12 rad, and the commands must have turned the hub.
    """
    ros.spin_until(lambda: node.done)
    assert node.close()
    ros.destroy(node)
    limits = {key: node.cfg[key] for key in ('default_max_rate', 'max_accel', 'max_jerk')}
    node = ros.sim_node(auto_deploy=False, duration=duration, record_path=str(second),
                        replay_commands=str(first), real_time_factor=0.0, **limits)
    ros.spin_until(lambda: node.done)
    assert node.close()
    live, resim = _hub_angles(first), _hub_angles(second)
    assert sorted(live) == sorted(resim)
    assert max(abs(v) for v in live.values()) > 1e-4       # the commands turned the hub
    for stamp, angle in live.items():
        assert abs(resim[stamp] - angle) <= 1e-12
    return node, live


def test_resimulation_reproduces_recorded_hub_angles(ros, tmp_path):
    """replay_commands re-applies the recorded commands: hub angles equal to 1e-12."""
    first = tmp_path / 'live.mcap'
    probe = ros.probe()
    node = ros.sim_node(auto_deploy=False, duration=20.0, record_path=str(first),
                        default_max_rate=0.3, max_accel=0.5)     # the trajectory's limits
    ros.spin_until(lambda: probe.publishers['targets'].get_subscription_count() > 0
                   and probe.publishers['trajectory'].get_subscription_count() > 0
                   and probe.publishers['array'].get_subscription_count() > 0)
    ros.spin_until(lambda: node.sim.t >= 2.0)
    probe.publishers['targets'].publish(_targets(['bar2_hinge'], [0.8]))
    ros.spin_until(lambda: node.accepted['targets'] == 1)
    ros.spin_until(lambda: node.sim.t >= 7.0)
    probe.publishers['trajectory'].publish(_trajectory(['bar2_hinge'], [(3.0, [0.5]),
                                                                        (6.0, [0.9])]))
    probe.publishers['targets'].publish(_targets(['nope'], [0.1]))         # rejected
    ros.spin_until(lambda: node.accepted['trajectory'] == 1 and node.rejected['targets'] == 1)
    ros.spin_until(lambda: node.sim.t >= 14.0)
    probe.publishers['array'].publish(_array([0.2]))
    ros.spin_until(lambda: node.accepted['array'] == 1)
    second = tmp_path / 'resim.mcap'
    node, live = _resimulate(ros, node, first, second, 20.0)
    assert node.replayed == 4 and node.accepted == {
        'targets': 1, 'trajectory': 1, 'array': 1, 'wrench': 0, 'effort': 0}
    assert len(live) == 41
    # The re-simulation recorded the replayed commands again, at the same times.
    commands = [outputs.topic_names()[k] for k in outputs.COMMAND_TOPICS]
    assert ([(t, bytes(d)) for t_, _, t, d, _ in read_messages(first, topics=commands)]
            == [(t, bytes(d)) for t_, _, t, d, _ in read_messages(second, topics=commands)])


def test_resimulation_repeats_a_reset(ros, tmp_path):
    """A reset is recorded on ~/events and replayed at its clock: hub angles to 1e-12."""
    first = tmp_path / 'live_reset.mcap'
    probe = ros.probe()
    node = ros.sim_node(auto_deploy=False, duration=14.0, record_path=str(first),
                        default_max_rate=0.2, max_accel=0.05)
    ros.spin_until(lambda: probe.publishers['targets'].get_subscription_count() > 0
                   and probe.publishers['array'].get_subscription_count() > 0)
    ros.spin_until(lambda: node.sim.t >= 2.0)
    probe.publishers['targets'].publish(_targets(['bar2_hinge'], [0.8]))
    ros.spin_until(lambda: node.accepted['targets'] == 1)
    ros.spin_until(lambda: node.sim.t >= 5.0)
    assert probe.reset(ros).success
    ros.spin_until(lambda: node.clock_ns() >= messages.seconds_to_ns(8.0))
    probe.publishers['array'].publish(_array([0.5]))
    ros.spin_until(lambda: node.accepted['array'] == 1)
    second = tmp_path / 'resim_reset.mcap'
    node, _ = _resimulate(ros, node, first, second, 14.0)
    assert node.replayed == 3 and node.accepted == {
        'targets': 1, 'trajectory': 0, 'array': 1, 'wrench': 0, 'effort': 0}
    events = outputs.topic_names()['events']
    recorded = [[(t, bytes(d)) for _, _, t, d, _ in read_messages(path, topics=[events])]
                for path in (first, second)]
    assert len(recorded[0]) == 1 and recorded[0] == recorded[1]


# ----------------------------------------------------------------------------------------------
# Frames in orbit (no ROS graph)
# ----------------------------------------------------------------------------------------------

def test_orbit_world_view_is_the_lvlh_frame():
    """In orbit the published yaw follows the LVLH-relative hub angle of the observation."""
    sim = Simulation('case2_2bar_L1_mratio02', SMALL)
    n = sim.scenario.orbit.mean_motion
    obs0 = sim.observe()
    view0 = messages.world_view(obs0, n)
    np.testing.assert_allclose(view0.hub_position_W, obs0.hub_position_N, atol=1e-12)
    yaw0 = 2 * math.atan2(view0.hub_quat_WB[2], view0.hub_quat_WB[3])
    for _ in range(6):
        obs = sim.step()
    view = messages.world_view(obs, n)
    yaw = 2 * math.atan2(view.hub_quat_WB[2], view.hub_quat_WB[3])
    assert yaw - yaw0 == pytest.approx(obs.hub_angle, abs=1e-9)
    assert view.omega_BW_B[2] == pytest.approx(obs.hub_rate, abs=1e-12)
    # Without the orbit rotation the inertial yaw also holds n t.
    inertial = messages.world_view(obs, None)
    yaw_N = 2 * math.atan2(inertial.hub_quat_WB[2], inertial.hub_quat_WB[3])
    assert yaw_N - yaw0 == pytest.approx(obs.hub_angle + n * obs.t, abs=1e-9)
    # The node says which frame its world frame is (log line and /diagnostics).
    from flex_deploy_sim.ros.diagnostics import world_frame
    assert world_frame(sim).startswith('O (orbit frame, LVLH')
    assert world_frame(Simulation(SCENARIO, SMALL)) == 'N (inertial)'


def test_batch_mcap_records_the_node_topics(tmp_path):
    """``run_batch(..., mcap_path=...)`` writes the node's topics; the yaw matches the CSV."""
    path = tmp_path / 'batch.mcap'
    overrides = SMALL + ['model=rigid', 'duration=5']
    sim, rows = batch.run_batch(SCENARIO, overrides, quiet=True, mcap_path=str(path))
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    topics = {c.topic for c in summary.channels.values()}
    assert set(outputs.topic_names().values()) <= topics
    angles = _hub_angles(path)
    assert len(angles) == len(rows) == 11
    for row in rows:
        assert angles[messages.seconds_to_ns(row[0])] == pytest.approx(row[1], abs=1e-12)
    meta = read_metadata(path)
    assert yaml.safe_load(meta['scenario']['yaml']) == sim.scenario.to_dict()
    # A second run to the same file is refused and the first recording kept, unless allowed.
    before = path.read_bytes()
    with pytest.raises(RecordingError, match='kept'):
        batch.run_batch(SCENARIO, overrides, quiet=True, mcap_path=str(path))
    assert path.read_bytes() == before
    batch.run_batch(SCENARIO, overrides, quiet=True, mcap_path=str(path), overwrite=True)
    assert len(_hub_angles(path)) == 11


def test_existing_recording_refused_unless_record_overwrite(ros, tmp_path):
    """``record_path`` on an existing recording: start-up refused, the file untouched."""
    path = tmp_path / 'kept.mcap'
    path.write_bytes(b'an earlier recording')
    with pytest.raises(RecordingError, match='kept'):
        ros.sim_node(record_path=str(path))
    assert path.read_bytes() == b'an earlier recording'
    node = ros.sim_node(record_path=str(path), record_overwrite=True, duration=1.0)
    assert node.get_parameter('record_overwrite').value is True


class _FullDisk:
    """A recorder whose disk is full: every write fails, as McapRecorder reports it."""

    path = Path('/full/run.mcap')
    message_count = 0
    is_open = True
    error = None

    def add_topic(self, topic, msg_type, qos=None):
        return 1

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        self.is_open = False
        self.error = f'recording to {self.path} stopped: writing failed: No space left'
        return False

    def close(self):
        return False


def test_full_disk_stops_recording_not_outputs():
    """A failed write stops the recording; samples still go out; the diagnostic says so."""
    sim = Simulation(SCENARIO, SMALL)
    out = outputs.Outputs(sim, recorder=_FullDisk())
    obs = sim.observe()
    out.publish_clock(0)
    out.publish_sample(obs, 0)
    assert 'No space left' in out.recording_error
    data = out.publish_diagnostics(0, 'warn', out.recording_error, [])
    from diagnostic_msgs.msg import DiagnosticArray

    values = {kv.key: kv.value for kv in deserialize_message(data, DiagnosticArray)
              .status[0].values}
    assert values['recording'].startswith('stopped: ') and 'No space left' in values['recording']
    assert set(out.last) == {'clock', 'diagnostics', *outputs.SAMPLE_KEYS}
