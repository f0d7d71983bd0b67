"""Fault tests of the hinge commands (issue 12, "Commands"): sizes, exceptions, floods.

Huge trajectories, raising callbacks, a 1 kHz flood, and what is counted.
Launch-free: a private ``rclpy.Context`` on a domain of this module's own, the node in a
namespace of its own (``NS``) so that no other test's node is heard, and the executor pumped
to a condition with a generous deadline. Nothing asserts wall-clock time: the planning cost
is asserted by what it does (ruckig calculations per move, memory of a long trajectory);
its timings are in bench/bench_flood.py.

Tolerances: knot values of a planned trajectory 1e-9 rad and its interior segments against
scipy's clamped cubic spline 1e-9 rad (both rounding, ~1e-15, of different evaluations); the
simulated hinge angle against its schedule 1e-6 rad (the hinge constraint is met to the
Newton tolerance, as in test_node.py); a burst against one-by-one application: exactly equal.
"""

import dataclasses
import math
import os
import struct
import threading
import time
import tracemalloc

from domains import domain_id
import numpy as np
import pytest
import rclpy
from rclpy.event_handler import UnsupportedEventTypeError
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from ros_harness import RosEnv
from scipy.interpolate import CubicSpline

from flex_deploy_sim.errors import CommandError
from flex_deploy_sim.ros import commands
from flex_deploy_sim.ros import node_commands
from flex_deploy_sim.ros.commands import HingeCommander, MAX_TRAJECTORY_POINTS
from flex_deploy_sim.ros.node_commands import CommandIntake, STATS_KEYS
from flex_deploy_sim.ros.sim_node import SimNode
from flex_deploy_sim.scenario.schedules import Hold

DOMAIN_ID = domain_id(53, 4)          # 53..56: apart from the other node tests' domains
NS = f'/faults_commands_{os.getpid()}'
HINGE = 'bar2_hinge'
SMALL = ['bars[0].elements=1', 'bars[1].elements=1', 'solver.dt=0.5', 'duration=30']
TIMEOUT = 60.0


# ----------------------------------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------------------------------

@pytest.fixture
def ros():
    env = RosEnv(DOMAIN_ID, TIMEOUT)
    try:
        yield env
    finally:
        env.close()


def _sim_node(ros, **params):
    params.setdefault('real_time_factor', 20.0)
    params.setdefault('publish_period', 0.5)
    params.setdefault('auto_deploy', False)
    params['scenario_overrides'] = SMALL
    return ros.add(SimNode(context=ros.ctx, namespace=NS, parameter_overrides=[
        Parameter(name, value=value) for name, value in params.items()]))


def _publisher(ros, msg_class, topic, depth=10):
    """Return a publisher on the node's ``topic`` from a probe node, once it is matched."""
    probe = ros.add(rclpy.create_node(f'probe_{len(ros.nodes)}', context=ros.ctx))
    pub = probe.create_publisher(msg_class, f'{NS}/sim_node/{topic}', QoSProfile(depth=depth))
    ros.spin_until(lambda: pub.get_subscription_count() > 0)
    return pub


def _assert_consistent(stats):
    assert set(stats) == set(STATS_KEYS)
    assert all(isinstance(v, int) for v in stats.values())
    assert stats['commands_received'] == (stats['commands_applied'] + stats['commands_rejected']
                                          + stats['commands_superseded'])


class _Cdr:
    """A little-endian CDR (XCDR1) writer: alignment counts from the end of the header."""

    def __init__(self):
        self.buf = bytearray(b'\x00\x01\x00\x00')

    def _align(self, n):
        self.buf += b'\x00' * (-(len(self.buf) - 4) % n)

    def u32(self, value, fmt='<I'):
        self._align(4)
        self.buf += struct.pack(fmt, value)

    def string(self, text):
        data = text.encode() + b'\x00'
        self.u32(len(data))
        self.buf += data

    def doubles(self, values):
        self.u32(len(values))
        if values:
            self._align(8)
            self.buf += struct.pack(f'<{len(values)}d', *values)


def _trajectory_bytes(n_points, frame_id='', names=(HINGE,)):
    """Return the serialized JointTrajectory of ``n_points`` points at 0.1 rad, 10 ms apart."""
    cdr = _Cdr()
    cdr.u32(0, '<i')
    cdr.u32(0)
    cdr.string(frame_id)
    cdr.u32(len(names))
    for name in names:
        cdr.string(name)
    cdr.u32(n_points)
    for k in range(n_points):
        cdr.doubles([0.1] * len(names))
        for _ in range(3):                 # velocities, accelerations, effort: empty
            cdr.u32(0)
        ns = (k + 1) * 10_000_000
        cdr.u32(ns // 1_000_000_000, '<i')
        cdr.u32(ns % 1_000_000_000)
    return bytes(cdr.buf)


def _trajectory(times, positions, names=(HINGE,)):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory(joint_names=list(names))
    for t, p in zip(times, positions):
        sec = int(math.floor(t))
        msg.points.append(JointTrajectoryPoint(
            positions=[float(p)],
            time_from_start=Duration(sec=sec, nanosec=int(round((t - sec) * 1e9)))))
    return msg


# ----------------------------------------------------------------------------------------------
# Sizes of trajectories
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize('frame_id, names, n', [('', (HINGE,), 3), ('world', (HINGE,), 1),
                                                ('odd_len', ('a', 'bc', 'def'), 7)])
def test_point_count_is_read_from_the_serialized_bytes(frame_id, names, n):
    """The count read from the CDR header equals the message's; the test writer is CDR."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from rclpy.serialization import deserialize_message

    msg = JointTrajectory(joint_names=list(names))
    msg.header.frame_id = frame_id
    msg.points = [JointTrajectoryPoint(positions=[0.1] * len(names)) for _ in range(n)]
    assert node_commands.trajectory_point_count(serialize_message(msg)) == n
    ours = deserialize_message(_trajectory_bytes(n, frame_id, names), JointTrajectory)
    assert list(ours.joint_names) == list(names) and len(ours.points) == n
    assert ours.points[-1].time_from_start.nanosec == n * 10_000_000
    assert node_commands.trajectory_point_count(b'\x00\x01') is None


def test_a_trajectory_over_the_limit_is_refused_with_its_size():
    cmd = HingeCommander([HINGE], [(-6.3, 6.3)], 0.05, 0.01)
    points = [(0.01 * (k + 1), [0.1], []) for k in range(MAX_TRAJECTORY_POINTS + 1)]
    with pytest.raises(CommandError, match=f'{MAX_TRAJECTORY_POINTS + 1} points, more than '
                                           f'the limit of {MAX_TRAJECTORY_POINTS}'):
        cmd.validate('trajectory', ([HINGE], points))
    with pytest.raises(CommandError, match='limit'):
        commands.plan_trajectory(0.0, 0.0, 0.0, 0.0, [p[0] for p in points], [0.1] * len(points))


def test_100k_point_trajectory_rejected_and_the_node_steps_on(ros):
    """100,000 points: refused from the byte header (named count and limit), nothing changes."""
    from trajectory_msgs.msg import JointTrajectory

    node = _sim_node(ros)
    pub = _publisher(ros, JointTrajectory, 'hinge_trajectory')
    schedules = node.sim.inputs.hinge_schedules
    pub.publish(_trajectory_bytes(100_000))
    ros.spin_until(lambda: node.rejected['trajectory'] == 1)
    assert '100000 points, more than the limit of 10000' in node.commands.last_rejection
    assert node.commands.rejection_reasons == {'invalid command': 1}
    assert node.sim.inputs.hinge_schedules is schedules
    t = node.sim.t
    ros.spin_until(lambda: node.sim.t >= t + 2.0)
    assert node.failure is None
    stats = node.commands.stats()
    _assert_consistent(stats)
    assert stats['commands_received'] == stats['commands_rejected'] == 1


def test_5000_point_trajectory_is_planned_and_followed(ros):
    """Knots reached, interior segments equal scipy's clamped cubic spline, angle follows.

    The rate and acceleration limits are raised to what this trajectory needs (its points
    are 0.1 s apart, the first one 0.1 s after the current angle): one the limits forbid
    is refused (test_planner_ruckig.py).
    """
    from trajectory_msgs.msg import JointTrajectory

    node = _sim_node(ros, default_max_rate=10.0, max_accel=1000.0)
    pub = _publisher(ros, JointTrajectory, 'hinge_trajectory')
    m = 5000
    times = 0.1 * np.arange(1, m + 1)
    positions = 0.4 * np.sin(0.013 * np.arange(m)) + 0.1 * np.cos(0.031 * np.arange(m))
    positions[-1] = positions[-2]
    pub.publish(_trajectory(times, positions))
    ros.spin_until(lambda: node.accepted['trajectory'] == 1)
    schedule = node.sim.inputs.hinge_schedules[0]
    t0, p0 = schedule.knots[0], schedule.coefficients[0][0]
    assert len(schedule.knots) == m + 1
    for k in (0, 1, 777, 2500, m - 2, m - 1):
        assert schedule.evaluate(t0 + times[k])[0] == pytest.approx(positions[k], abs=1e-9)
    knot_t = np.concatenate([[t0], t0 + times])
    spline = CubicSpline(knot_t, np.concatenate([[p0], positions]), bc_type=((1, 0.0),
                                                                             (1, 0.0)))
    for k in (1, 2, 100, 3141, m - 2):                   # interior segments only
        t = 0.5 * (knot_t[k] + knot_t[k + 1])
        assert schedule.evaluate(t)[0] == pytest.approx(float(spline(t)), abs=1e-9)
    for _ in range(3):
        t_reached = node.sim.t + 1.0
        ros.spin_until(lambda: node.sim.t >= t_reached)
        angle = float(node.sim.observe().hinge_angles[0])
        assert angle == pytest.approx(schedule.evaluate(node.sim.t)[0], abs=1e-6)
    assert node.failure is None


# ----------------------------------------------------------------------------------------------
# Exceptions in the callbacks
# ----------------------------------------------------------------------------------------------

def test_raising_planner_or_parser_rejects_logs_once_and_the_node_goes_on(ros, monkeypatch,
                                                                          capfd):
    """An unexpected exception: counted with its reason, logged once, nothing changes."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    node = _sim_node(ros)
    array = _publisher(ros, Float64MultiArray, 'hinge_commands')
    targets = _publisher(ros, JointState, 'hinge_targets')
    schedules = node.sim.inputs.hinge_schedules

    def raising_plan(*args, **kwargs):
        raise RuntimeError('stub planner failure')

    def raising_payload(*args, **kwargs):
        raise ValueError('stub parser failure')

    monkeypatch.setattr(node.commands.commander, 'plan', raising_plan)
    for n, target in enumerate((0.2, 0.3), start=1):
        array.publish(Float64MultiArray(data=[target]))
        ros.spin_until(lambda: node.rejected['array'] == n)
    monkeypatch.setattr(node_commands, 'command_payload', raising_payload)
    targets.publish(JointState(name=[HINGE], position=[0.4]))
    ros.spin_until(lambda: node.rejected['targets'] == 1)
    assert node.commands.rejection_reasons == {'internal error: RuntimeError': 2,
                                               'internal error: ValueError': 1}
    assert node.sim.inputs.hinge_schedules is schedules
    t = node.sim.t
    ros.spin_until(lambda: node.sim.t >= t + 2.0)         # still stepping
    assert node.failure is None
    monkeypatch.undo()
    array.publish(Float64MultiArray(data=[0.5]))
    ros.spin_until(lambda: node.accepted['array'] == 1)
    assert node.sim.inputs.hinge_schedules[0].evaluate(1e9)[0] == 0.5
    stats = node.commands.stats()
    _assert_consistent(stats)
    assert (stats['commands_received'], stats['commands_rejected']) == (4, 3)
    err = capfd.readouterr().err
    assert err.count('stub planner failure') == 1            # once per kind and type
    assert err.count('stub parser failure') == 1
    assert 'Traceback' not in err


# ----------------------------------------------------------------------------------------------
# Floods
# ----------------------------------------------------------------------------------------------

def test_1khz_flood_is_received_and_accounted(ros):
    """2 s of 1 kHz targets from another thread: >= 99 % received, every one accounted."""
    from std_msgs.msg import Float64MultiArray

    node = _sim_node(ros, default_max_rate=0.2, max_accel=0.05)
    pub = _publisher(ros, Float64MultiArray, 'hinge_commands', depth=1000)
    targets = np.random.default_rng(4).uniform(-1.0, 1.0, 2000)
    msgs = [Float64MultiArray(data=[float(x)]) for x in targets]

    def flood():
        start = time.perf_counter()
        for i, msg in enumerate(msgs):
            pub.publish(msg)
            wait = start + (i + 1) * 1e-3 - time.perf_counter()
            if wait > 0.0:
                time.sleep(wait)

    thread = threading.Thread(target=flood)
    thread.start()
    while thread.is_alive():
        ros.executor.spin_once(timeout_sec=0.01)
    thread.join()
    sent = len(msgs)
    ros.spin_until(lambda: node.commands.stats()['commands_received'] >= sent, timeout=20.0)
    for _ in range(20):
        ros.executor.spin_once(timeout_sec=0.01)
    stats = node.commands.stats()
    _assert_consistent(stats)
    lost = max(stats['commands_lost'], 0)
    assert stats['commands_received'] >= 0.99 * sent
    assert stats['commands_received'] + lost <= sent
    assert stats['commands_rejected'] == 0
    assert stats['commands_applied'] + stats['commands_superseded'] == stats['commands_received']
    assert node.commands.lost_supported          # rmw_fastrtps_cpp offers the event
    # The newest command wins: the last target is where the hinge goes.
    assert node.sim.inputs.hinge_schedules[0].evaluate(1e9)[0] == targets[-1]
    assert node.failure is None


# ----------------------------------------------------------------------------------------------
# The intake without ROS: bursts, unsupported events, the log limiter
# ----------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Inputs:
    hinge_schedules: tuple


class _Sim:
    def __init__(self, schedules, t):
        self.inputs = _Inputs(tuple(schedules))
        self.t = t

    def set_inputs(self, inputs):
        self.inputs = inputs


class _Logger:
    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(('warning', text))

    def error(self, text):
        self.lines.append(('error', text))


class _Node:
    """What ``CommandIntake`` needs of a node; ``lost_events=False`` is an RMW without them."""

    def __init__(self, lost_events=True):
        self.lost_events = lost_events
        self.logger = _Logger()

    def get_logger(self):
        return self.logger

    def create_subscription(self, *args, event_callbacks=None, **kwargs):
        if event_callbacks is not None and not self.lost_events:
            raise UnsupportedEventTypeError('message lost is not supported')
        return None


class _Outputs:
    def record_command(self, kind, data, ns):
        pass


def _intake(hinges=('a', 'b'), lost_events=True):
    commander = HingeCommander(hinges, [(-2.0, 2.0)] * len(hinges), 0.2, 0.05)
    sim = _Sim([commands.plan_move(0.0, 0.0, 0.0, 0.0, 0.5, 0.2, 0.05)] + [Hold(0.1)] * (
        len(hinges) - 1), t=1.7)
    return CommandIntake(_Node(lost_events), sim, _Outputs(), commander, lambda: 1_700_000_000,
                         None)


def _js(names, positions):
    from sensor_msgs.msg import JointState

    return JointState(name=list(names), position=list(positions))


def test_a_burst_gives_the_schedules_of_one_by_one_application():
    """Planning only the newest command per hinge equals applying all in order (exactly)."""
    from std_msgs.msg import Float64MultiArray

    burst = [('targets', _js(['a'], [0.9])), ('targets', _js(['b'], [-0.4])),
             ('targets', _js(['a', 'b'], [1.2, 0.3])), ('targets', _js(['a'], [5.0])),
             ('targets', _js(['b'], [-1.1])), ('targets', _js(['zz'], [0.0])),
             ('targets', _js(['a'], [-0.7]))]
    intake = _intake()
    base = intake.sim.inputs.hinge_schedules
    expected = base
    for _, msg in burst:
        try:
            expected = intake.commander.apply_targets(
                1.7, expected, 'targets', node_commands.command_payload('targets', msg))
        except CommandError:
            pass
    taken = [node_commands._Taken(serialize_message(m), m) for _, m in burst]
    assert intake._handle_burst('targets', taken) == 2        # 'a' -0.7 and 'b' -1.1
    assert intake.sim.inputs.hinge_schedules == expected
    stats = intake.stats()
    _assert_consistent(stats)
    assert stats == {'commands_received': 7, 'commands_applied': 2, 'commands_rejected': 2,
                     'commands_superseded': 3, 'commands_lost': 0}
    assert intake.accepted['targets'] == 5
    # An array after them plans both hinges from the same state: one plan, the rest superseded.
    arrays = [Float64MultiArray(data=[x, -x]) for x in (0.1, 0.2, 0.3)]
    assert intake._handle_burst('array', [node_commands._Taken(serialize_message(m), m)
                                          for m in arrays]) == 1
    assert intake.stats()['commands_superseded'] == 5


def test_lost_count_is_minus_one_without_the_rmw_event():
    intake = _intake(lost_events=False)
    assert not intake.lost_supported and intake.stats()['commands_lost'] == -1
    intake = _intake()
    intake._on_lost('array', type('Info', (), {'total_count': 3, 'total_count_change': 3})())
    assert intake.stats()['commands_lost'] == 3
    assert 'reports 3 hinge_commands command(s) lost' in intake.node.logger.lines[-1][1]


def test_rejections_are_logged_at_a_limited_rate():
    now = [0.0]
    log = _Logger()
    limiter = node_commands._LogLimiter(log, burst=2, period=1.0, clock=lambda: now[0])
    for _ in range(5):
        limiter.log('warning', 'k', 'bad')
    assert len(log.lines) == 2
    now[0] = 1.5
    limiter.log('warning', 'k', 'bad')
    assert log.lines[-1] == ('warning', 'bad (3 more like it were not logged)')


# ----------------------------------------------------------------------------------------------
# Planning cost, by what the planner does (timings: bench/bench_flood.py)
# ----------------------------------------------------------------------------------------------

def test_a_move_is_one_ruckig_calculation(monkeypatch):
    """Each replanned move costs one ruckig calculation (plus the stop when it falls back)."""
    calls = []

    class CountingRuckig(commands.Ruckig):
        def calculate(self, *args):
            calls.append(1)
            return super().calculate(*args)

    monkeypatch.setattr(commands, 'Ruckig', CountingRuckig)
    first = commands.plan_move(0.0, 0.0, 0.0, 0.0, 1.0, 0.05, 0.01)
    rng = np.random.default_rng(5)
    for _ in range(200):
        t = rng.uniform(1.0, first.end_time - 1.0)
        calls.clear()
        plan = commands.plan_move(t, *first.evaluate(t), rng.uniform(-2.0, 2.0), 0.05, 0.01,
                                  limits=(-6.3, 6.3))
        assert plan.evaluate(plan.end_time)[1:] == (0.0, 0.0)
        assert len(calls) == 1


def test_trajectory_memory_grows_linearly_with_its_points():
    """A 10,000-point plan stays far below a dense m x m matrix (800 MB) and scales ~m."""
    def peak(m):
        times = list(0.1 * np.arange(1, m + 1))
        positions = list(0.3 * np.sin(0.01 * np.arange(m)))
        tracemalloc.start()
        try:
            commands.plan_trajectory(0.0, 0.0, 0.0, 0.0, times, positions, limits=(-1.0, 1.0))
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    small, large = peak(1000), peak(MAX_TRAJECTORY_POINTS)
    assert large < 100e6
    assert large / small < 20.0               # 10 x the points: ~10 x the memory, not 100 x
