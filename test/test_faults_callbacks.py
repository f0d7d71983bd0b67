"""No exception in a callback of ``sim_node`` ends the node; bad parameters are range errors.

In process (a private ``RosEnv``, the node's real rclpy logger): a rejected command's warning
followed by an internal error in the planner must not kill the node (rclpy refuses a log call
site whose severity changes); every callback (each command topic's intake, the stepping
timer, the diagnostics timer, both services, the parameter callback) gets an injected
exception after a warning, and the node must keep stepping, report it (log, count,
``/diagnostics``) and keep serving. A failed node keeps publishing an ERROR status at the
diagnostics rate and rejects, with a reason, and counts the commands it receives. Every
numeric parameter is tried at its extremes at runtime and at start-up: a refusal names the
parameter, never an unexpected exception.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from domains import domain_id
from geometry_msgs.msg import WrenchStamped
import pytest
import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from ros_harness import closing, RosEnv
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from flex_deploy_sim.errors import ConvergenceError
from flex_deploy_sim.ros import diagnostics
from flex_deploy_sim.ros import node_parameters
from flex_deploy_sim.ros.node_parameters import NodeConfigError
from flex_deploy_sim.ros.sim_node import SimNode

# Domains 100..101: apart from the other node test modules' (0..96).
DOMAIN_ID = domain_id(100, 2)
TIMEOUT = 60.0
SMALL = ['bars[0].elements=1', 'bars[1].elements=1', 'solver.dt=0.5']
LEVELS = {DiagnosticStatus.OK: 'ok', DiagnosticStatus.WARN: 'warn',
          DiagnosticStatus.ERROR: 'error', DiagnosticStatus.STALE: 'stale'}


class Ros(RosEnv):
    """A private context, a client node (publishers, services), the statuses it hears."""

    def __init__(self):
        super().__init__(DOMAIN_ID, TIMEOUT)
        self.client = self.add(rclpy.create_node('callbacks_client', context=self.ctx))
        qos = QoSProfile(depth=100)
        self.publishers = {
            'targets': self.client.create_publisher(JointState, '/sim_node/hinge_targets', qos),
            'trajectory': self.client.create_publisher(
                JointTrajectory, '/sim_node/hinge_trajectory', qos),
            'array': self.client.create_publisher(Float64MultiArray,
                                                  '/sim_node/hinge_commands', qos),
            'wrench': self.client.create_publisher(WrenchStamped, '/sim_node/hub/wrench',
                                                   qos)}
        self.reset_client = self.client.create_client(Trigger, '/sim_node/reset')
        self.pause_client = self.client.create_client(SetBool, '/sim_node/pause')
        self.statuses = []

    def sim_node(self, **params):
        params.setdefault('real_time_factor', 20.0)
        params.setdefault('publish_period', 0.5)
        params.setdefault('diagnostics_period', 0.2)
        params.setdefault('scenario_overrides', list(SMALL))
        return self.add(SimNode(context=self.ctx, parameter_overrides=[
            Parameter(name, value=value) for name, value in params.items()]))

    def listen(self):
        """Subscribe to /diagnostics now (a monitor that joins late)."""
        self.client.create_subscription(DiagnosticArray, '/diagnostics', self._status,
                                        QoSProfile(depth=100))

    def _status(self, msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.statuses.append((LEVELS[status.level], status.message, values))

    def send(self, kind, msg, node):
        """Publish ``msg`` on ``kind``'s topic; wait until the node has counted it."""
        before = node.commands.stats()['commands_received'] + node.guard.total
        self.publishers[kind].publish(msg)
        self.spin_until(lambda: node.commands.stats()['commands_received']
                        + node.guard.total > before)


@pytest.fixture
def ros():
    yield from closing(Ros())


def _targets(names, positions, velocities=()):
    return JointState(name=list(names), position=list(positions), velocity=list(velocities))


def _valid_command(kind, node):
    """Return a valid command of ``kind`` for ``node``: hold the current hinge angles."""
    names = list(node.sim.model.hinge_names)
    angles = [float(a) for a in node.sim.inputs.hinge_motion(node.sim.t)[0]]
    if kind == 'targets':
        return _targets(names, angles)
    if kind == 'array':
        return Float64MultiArray(data=angles)
    if kind == 'trajectory':
        point = JointTrajectoryPoint(positions=angles)
        point.time_from_start.sec = 1
        return JointTrajectory(joint_names=names, points=[point])
    msg = WrenchStamped()
    msg.header.frame_id = node.cfg['hub_frame_id']
    return msg


def _raise_once(monkeypatch, obj, attr, exc):
    """Make ``obj.attr`` raise ``exc`` on its next call, then behave as before."""
    real = getattr(obj, attr)
    raised = []

    def fake(*args, **kwargs):
        if not raised:
            raised.append(True)
            raise exc
        return real(*args, **kwargs)

    monkeypatch.setattr(obj, attr, fake)
    return raised


def _warn_with_a_bad_target(ros, node):
    """Send a target beyond the hinge limits: rejected, with a warning logged."""
    rejected = node.commands.stats()['commands_rejected']
    name = node.sim.model.hinge_names[0]
    ros.send('targets', _targets([name], [100.0]), node)
    assert node.commands.stats()['commands_rejected'] == rejected + 1
    assert node.commands.rejection_reasons.get('invalid command', 0) >= 1


def test_an_internal_error_after_a_warning_does_not_kill_the_node(ros, monkeypatch, capfd):
    """Rejected target (WARN), then the planner raises: both logged; the node steps on."""
    node = ros.sim_node()
    ros.spin_until(lambda: node.sim.t >= 1.0)
    _warn_with_a_bad_target(ros, node)
    _raise_once(monkeypatch, node.commands.commander, 'plan', IndexError('stub planner bug'))
    ros.send('targets', _valid_command('targets', node), node)
    assert node.commands.rejection_reasons['internal error: IndexError'] == 1
    t = node.sim.t
    ros.spin_until(lambda: node.sim.t >= t + 2.0)                   # still stepping
    applied = node.commands.stats()['commands_applied']
    ros.send('targets', _valid_command('targets', node), node)      # and taking commands
    assert node.commands.stats()['commands_applied'] == applied + 1
    node.publish_diagnostics()
    values = ros_status(node)[2]
    assert values['callback exceptions'] == '1'
    assert 'hinge_targets command callback: IndexError: stub planner bug' in values[
        'callback exception (latest)']
    err = capfd.readouterr().err
    assert 'rejected hinge_targets command' in err and 'stub planner bug' in err
    assert 'Logger severity cannot be changed' not in err and 'Traceback' not in err


def ros_status(node):
    """Return the node's last published status: (level, message, values)."""
    from rclpy.serialization import deserialize_message
    _, data = node.outputs.last['diagnostics']
    status = deserialize_message(data, DiagnosticArray).status[0]
    return LEVELS[status.level], status.message, {kv.key: kv.value for kv in status.values}


def _inject_intake(kind):
    def inject(ros, node, monkeypatch):
        _raise_once(monkeypatch, node.commands, '_handle_burst', RuntimeError('stub intake'))
        ros.send(kind, _valid_command(kind, node), node)
        return node.commands.callback_name(kind)
    return inject


def _inject_timer(ros, node, monkeypatch):
    raised = _raise_once(monkeypatch, node.sim, 'advance', RuntimeError('stub tick'))
    ros.spin_until(lambda: raised and node.failure is not None)
    t = node.sim.t
    for _ in range(10):
        ros.executor.spin_once(timeout_sec=0.01)
    assert node.sim.t == t                      # the timer's exception stops the stepping
    assert ros.call(ros.reset_client, Trigger.Request()).success     # until a reset
    return 'the stepping timer'


def _inject_diagnostics_timer(ros, node, monkeypatch):
    raised = _raise_once(monkeypatch, diagnostics, 'timer_period', RuntimeError('stub diag'))
    ros.spin_until(lambda: raised)
    return 'the diagnostics timer'


def _inject_reset(ros, node, monkeypatch):
    _raise_once(monkeypatch, node.sim, 'reset', RuntimeError('stub reset'))
    answer = ros.call(ros.reset_client, Trigger.Request())
    assert not answer.success and 'RuntimeError: stub reset' in answer.message
    return 'the ~/reset service'


def _inject_pause(ros, node, monkeypatch):
    _raise_once(monkeypatch, node.stepping.pacer, 'restart', RuntimeError('stub pause'))
    answer = ros.call(ros.pause_client, SetBool.Request(data=True))
    assert not answer.success and 'RuntimeError: stub pause' in answer.message
    return 'the ~/pause service'


def _inject_parameters(ros, node, monkeypatch):
    _raise_once(monkeypatch, node_parameters, 'checked_updates', RuntimeError('stub param'))
    result = node.set_parameters([Parameter('real_time_factor', value=10.0)])[0]
    assert not result.successful and 'RuntimeError: stub param' in result.reason
    return 'the parameter callback'


INJECTIONS = {'targets': _inject_intake('targets'),
              'trajectory': _inject_intake('trajectory'),
              'array': _inject_intake('array'),
              'wrench': _inject_intake('wrench'),
              'stepping timer': _inject_timer,
              'diagnostics timer': _inject_diagnostics_timer,
              'reset service': _inject_reset,
              'pause service': _inject_pause,
              'parameter callback': _inject_parameters}


@pytest.mark.parametrize('callback', list(INJECTIONS))
def test_an_exception_in_any_callback_after_a_warning_is_reported_and_survived(
        ros, monkeypatch, capfd, callback):
    """Warning, then an exception in ``callback``: logged, counted, shown; the node goes on."""
    node = ros.sim_node()
    ros.listen()
    ros.spin_until(lambda: node.sim.t >= 1.0)
    _warn_with_a_bad_target(ros, node)
    name = INJECTIONS[callback](ros, node, monkeypatch)
    assert node.guard.counts[name] == 1
    # Reported: a status after the exception counts it and names the callback.
    ros.statuses.clear()
    ros.spin_until(lambda: any(v['callback exceptions'] == '1' and name in
                               v['callback exception (latest)'] for _, _, v in ros.statuses))
    # Still stepping and serving: clock on, a service, a command, a parameter.
    if node.paused:
        assert ros.call(ros.pause_client, SetBool.Request(data=False)).success
    t = node.sim.t
    ros.spin_until(lambda: node.sim.t >= t + 2.0)
    applied = node.commands.stats()['commands_applied']
    ros.send('targets', _valid_command('targets', node), node)
    assert node.commands.stats()['commands_applied'] == applied + 1
    assert node.set_parameters([Parameter('real_time_factor', value=15.0)])[0].successful
    assert ros.call(ros.pause_client, SetBool.Request(data=False)).success
    err = capfd.readouterr().err
    assert f'unexpected exception in {name}: RuntimeError: stub' in err
    assert 'Traceback' not in err and 'Logger severity' not in err


def test_a_failed_node_keeps_reporting_error_and_counts_refused_commands(ros, monkeypatch):
    """After a failed step: ERROR at the diagnostics rate to a late monitor; commands refused."""
    node = ros.sim_node(diagnostics_period=0.25)
    raised = _raise_once(monkeypatch, node.sim, 'advance', ConvergenceError('forced failure'))
    ros.spin_until(lambda: raised and node.failure is not None)
    ros.listen()                                           # a monitor joins after it failed
    ros.spin_until(lambda: len(ros.statuses) >= 4)
    assert all(level == 'error' and 'forced failure' in message
               for level, message, _ in ros.statuses)
    stats = node.commands.stats()
    ros.send('targets', _valid_command('targets', node), node)
    after = node.commands.stats()
    assert after['commands_received'] == stats['commands_received'] + 1
    assert after['commands_rejected'] == stats['commands_rejected'] + 1
    assert after['commands_applied'] == stats['commands_applied']
    assert node.commands.rejection_reasons == {'node failed': 1}
    assert 'call ~/reset first' in node.commands.last_rejection
    ros.statuses.clear()
    ros.spin_until(lambda: ros.statuses)
    values = ros.statuses[-1][2]
    assert values['commands_rejected'] == str(after['commands_rejected'])
    assert values['rejected commands (targets)'] == '1'


# -- parameters at their extremes

NUMERIC = [spec for spec in node_parameters.PARAMETERS if spec.kind in ('double', 'integer')]
EXTREMES = [1e308, -1e308, math.nan, math.inf, -math.inf, 0.0, -1.0, 'abc', True, 3]


def _acceptable(spec, value):
    """Return True if ``value`` is a valid value of ``spec`` (its type and range)."""
    if spec.kind == 'double' and not isinstance(value, float):
        return False
    if spec.kind == 'integer' and (isinstance(value, bool) or not isinstance(value, int)):
        return False
    if isinstance(value, float) and not math.isfinite(value):
        return False
    low_ok = value > spec.low if spec.strict_low else value >= spec.low
    return low_ok and value <= spec.high and (spec.name != 'publish_period' or value >= 0.5)


@pytest.mark.parametrize('spec', [s for s in NUMERIC if not s.read_only], ids=lambda s: s.name)
def test_runtime_extremes_are_accepted_or_refused_as_range_errors(ros, spec):
    """set_parameters with each extreme: valid values taken, others refused naming the name."""
    node = ros.sim_node()
    for value in EXTREMES:
        result = node.set_parameters([Parameter(spec.name, value=value)])[0]
        assert result.successful == _acceptable(spec, value), (value, result.reason)
        if not result.successful:
            assert 'unexpected exception' not in result.reason, result.reason
            assert spec.name in result.reason or 'Wrong parameter type' in result.reason
        ros.executor.spin_once(timeout_sec=0.01)
    assert node.guard.total == 0 and node.failure is None


@pytest.mark.parametrize('spec', NUMERIC, ids=lambda s: s.name)
def test_start_up_extremes_are_clear_errors(ros, spec):
    """parameter_overrides with 1e308, -1e308, nan: a range error naming the parameter."""
    for value in (1e308, -1e308, math.nan):
        if spec.kind == 'integer':
            value = 10 ** 18 if value == 1e308 else -10 ** 18
        if _acceptable(spec, value):
            continue
        with pytest.raises((NodeConfigError, InvalidParameterValueException)) as info:
            ros.sim_node(**{spec.name: value})
        assert spec.name in str(info.value) or spec.name in repr(info.value.args)


def test_publish_period_beyond_the_largest_time_is_a_range_error():
    """publish_steps of 1e308 s: the range (dt and the largest time), not OverflowError."""
    with pytest.raises(NodeConfigError, match=r'publish_period must be in \[0\.5, 1e\+09\] s'):
        node_parameters.publish_steps(1e308, 0.5)
    assert node_parameters.publish_steps(node_parameters.MAX_SECONDS, 0.5) == 2 * 10 ** 9


def test_two_nodes_of_one_name_both_warn_and_step_on(ros, capfd):
    """A second ``sim_node`` in the graph: WARN naming the count and the name, both step on.

    The graph is read at most every max(diagnostics_period, 0.5) s; the warning is logged
    once and clears when the twin leaves.
    """
    from ros_harness import last_status
    first = ros.sim_node(real_time_factor=5.0)
    ros.spin_until(lambda: first.sim.t >= 1.0)
    assert 'ROS graph' not in last_status(first)[1], last_status(first)
    twin = ros.sim_node(real_time_factor=5.0)
    warning = '2 nodes named /sim_node are in the ROS graph'

    def warned(node):
        return 'diagnostics' in node.outputs.last and warning in last_status(node)[1]

    ros.spin_until(lambda: warned(first) and warned(twin))
    assert last_status(first)[0] == last_status(twin)[0] == 'warn'
    assert '__node:=NAME' in last_status(first)[1]
    t_first, t_twin = first.sim.t, twin.sim.t
    ros.spin_until(lambda: first.sim.t > t_first + 1.0 and twin.sim.t > t_twin + 1.0)
    ros.destroy(twin)
    ros.spin_until(lambda: 'ROS graph' not in last_status(first)[1])
    assert capfd.readouterr().err.count(warning) == 2          # once from each node
    assert first.failure is None
