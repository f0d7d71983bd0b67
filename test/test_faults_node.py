"""Fault injection on ``sim_node`` (issue 12): storage, scripted runs, exceptions in callbacks.

Processes (``fault_harness``): a scripted run whose Newton solve fails at t = 70 s must exit
with code 1, say why, print no traceback and leave a finished MCAP holding every sample up
to the failure; a run on a full disk (``RLIMIT_FSIZE``: ``EFBIG``) must exit 1 naming the
file and the OS's reason; a recording node killed with SIGKILL must leave everything older
than ``record_flush_period`` readable.

In process (a private ``RosEnv``): after a failed step ``~/reset`` goes on recording into the
same file and the status returns to OK (or, when the recording failed, the reset says why it
does not go on); an exception raised by a stub in the timer, ``~/reset``, ``~/pause`` or the
parameter callback is logged once with its type and message, shown as an ERROR status and
answered, and the node keeps spinning; the intake's command counters are in the status.

The scenario is Case 1 cut down to one element per bar and ``dt = 0.5 s``; with
``solver.max_iterations=2`` and no step cuts its Newton solve fails on the step from
t = 70 s (deterministic: the residual history of that step is printed in the message).
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from domains import domain_id
from fault_harness import child_env, file_size_limit, Finished, run_cli
from mcap.reader import make_reader
import pytest
import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from ros_harness import RosEnv
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from flex_deploy_sim.errors import ConvergenceError
from flex_deploy_sim.recording.recorder import read_messages
from flex_deploy_sim.ros import messages
from flex_deploy_sim.ros import node_parameters
from flex_deploy_sim.ros import sim_node as sim_node_mod
from flex_deploy_sim.ros.node_parameters import NodeConfigError
from flex_deploy_sim.ros.sim_node import SimNode

# Domains 3..9: the node test modules own 10..99 and up (test_node.py, test_node_process.py).
DOMAIN_ID = domain_id(3, 7)
TIMEOUT = 60.0
DT = 0.5
DT_NS = 500_000_000
SMALL = ['bars[0].elements=1', 'bars[1].elements=1', 'solver.dt=0.5']
SMALL_ROS = '[bars.0.elements=1,bars.1.elements=1,solver.dt=0.5'
#: With these the Newton solve of the step from t = 70 s fails (no step cuts).
FAILS_AT_70_ROS = SMALL_ROS + ',solver.max_iterations=2,solver.max_step_cuts=0]'
FAILURE_T = 70.0
NODE = [sys.executable, '-m', 'flex_deploy_sim.ros.sim_node', '--ros-args']


def _node_argv(*params):
    argv = list(NODE)
    for p in params:
        argv += ['-p', p]
    return argv


def _stamp_s(msg):
    return messages.stamp_to_ns(msg.header.stamp) * 1e-9


def _joint_state_stamps(path, topic='/sim_node/joint_states', strict=False):
    """Return the log times [ns] of the joint states recorded in ``path``."""
    records = read_messages(path, topics=[topic], strict=strict)
    return [log_ns for _, _, log_ns, _, _ in records]


def _reported_count(finished):
    """Return the message count the node printed at exit ('N messages in the file'), or None."""
    match = re.search(r'\((\d+) (?:of \d+ )?messages in the file\)', finished.output)
    return int(match.group(1)) if match else None


# ----------------------------------------------------------------------------------------------
# Processes: a scripted run that fails, a full disk, kill -9
# ----------------------------------------------------------------------------------------------

def test_scripted_run_exits_1_after_a_newton_failure_with_the_recording_finished(tmp_path):
    """exit_on_failure (default with duration > 0): code 1, the reason, a finished MCAP."""
    path = tmp_path / 'scripted.mcap'
    finished = run_cli(None, argv=_node_argv(
        'duration:=200.0', 'real_time_factor:=0.0', 'publish_period:=0.5',
        f'scenario_overrides:={FAILS_AT_70_ROS}', f'record_path:={path}'),
        timeout=TIMEOUT, env=child_env(ROS_DOMAIN_ID=DOMAIN_ID))
    finished.assert_clean(1, 'solver step failed at sim time 70 s', 'did not converge',
                          'exit_on_failure', f'recording {path} finished', 'exit code 1')
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()      # finished: summary and footer
    assert summary is not None
    # Every sample up to the failure, none after: t = 0, 0.5, ..., 70 s (strict: complete).
    stamps = _joint_state_stamps(path, strict=True)
    assert stamps == [k * DT_NS for k in range(int(FAILURE_T / DT) + 1)]
    assert _reported_count(finished) == summary.statistics.message_count


@pytest.fixture(scope='module')
def full_disk(tmp_path_factory):
    """Run a node recording at 20x real time onto a 256 KiB 'disk' (files capped: EFBIG)."""
    path = tmp_path_factory.mktemp('full') / 'full.mcap'
    finished = run_cli(None, argv=_node_argv(
        'duration:=400.0', 'real_time_factor:=20.0', 'publish_period:=0.5',
        'record_flush_period:=0.2', f'scenario_overrides:={SMALL_ROS}]',
        f'record_path:={path}'),
        timeout=TIMEOUT, preexec_fn=file_size_limit(256 * 1024),
        env=child_env(ROS_DOMAIN_ID=DOMAIN_ID, ROS_LOG_DIR=path.parent / 'log'))
    return path, finished


def test_full_disk_exits_1_naming_the_file_and_the_os_reason(full_disk):
    """A failed recording write: ERROR log with the file and reason, exit 1, no traceback."""
    path, finished = full_disk
    finished.assert_clean(1, f'recording to {path} stopped', 'File too large',
                          'exit_on_failure is true', f'recording {path} ended early',
                          'exit code 1 (exit_on_failure): the recording failed')
    list(read_messages(path))               # what is there reads (non-strict) without error


def test_full_disk_keeps_what_reached_the_file_and_reports_that_count(full_disk):
    """The messages written before the disk was full read back; the exit line counts them."""
    path, finished = full_disk
    readable = list(read_messages(path))
    assert len(readable) > 0
    assert _reported_count(finished) == len(readable)


def test_sigkill_loses_at_most_the_flush_period(tmp_path):
    """A kill -9 of a node recording at 10x real time: everything older than 0.5 s + 1 s kept.

    The sim time reached at the kill is the last joint-state stamp a subscriber here
    received (it can only lag the node's); at 10x real time a 768 KiB chunk takes about
    11 s of wall time to fill, so without the flush period nothing would be readable.
    """
    rtf, flush, margin = 10.0, 0.5, 1.0
    path = tmp_path / 'killed.mcap'
    name = f'faults_kill_{os.getpid()}'
    ros = RosEnv(DOMAIN_ID, TIMEOUT)
    received = []
    probe = ros.add(rclpy.create_node('kill_probe', context=ros.ctx))
    probe.create_subscription(JointState, f'/{name}/joint_states', received.append,
                              QoSProfile(depth=100))
    argv = _node_argv('real_time_factor:=10.0', 'publish_period:=0.5',
                      f'record_flush_period:={flush}', f'scenario_overrides:={SMALL_ROS}]',
                      f'record_path:={path}') + ['-r', f'__node:={name}']
    proc = subprocess.Popen(argv, env=child_env(ROS_DOMAIN_ID=DOMAIN_ID), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        ros.spin_until(lambda: proc.poll() is not None or (
            received and _stamp_s(received[-1]) >= 30.0))
        assert proc.poll() is None, proc.communicate()
        at_kill = _stamp_s(received[-1])
        proc.kill()
        out, err = proc.communicate(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        ros.close()
    Finished(proc.returncode, out, err).assert_clean(-signal.SIGKILL, f'recording to {path}')
    assert 'not supported' not in err
    stamps = _joint_state_stamps(path, topic=f'/{name}/joint_states')
    assert stamps and stamps[-1] * 1e-9 >= at_kill - rtf * (flush + margin)
    assert stamps == [k * DT_NS for k in range(len(stamps))]     # no gap before the last


# ----------------------------------------------------------------------------------------------
# In process: reset after a failure, exceptions in callbacks, diagnostics
# ----------------------------------------------------------------------------------------------

class Ros(RosEnv):
    """A private context, an executor, a client node for the services."""

    def __init__(self):
        super().__init__(DOMAIN_ID, TIMEOUT)
        self.client_node = self.add(rclpy.create_node('faults_client', context=self.ctx))
        self.reset_client = self.client_node.create_client(Trigger, '/sim_node/reset')
        self.pause_client = self.client_node.create_client(SetBool, '/sim_node/pause')

    def sim_node(self, **params):
        params.setdefault('real_time_factor', 20.0)
        params.setdefault('publish_period', DT)
        params.setdefault('scenario_overrides', list(SMALL))
        return self.add(SimNode(context=self.ctx, parameter_overrides=[
            Parameter(name, value=value) for name, value in params.items()]))

    def reset(self):
        return self.call(self.reset_client, Trigger.Request())

    def pause(self, flag):
        return self.call(self.pause_client, SetBool.Request(data=flag))


@pytest.fixture
def ros():
    env = Ros()
    try:
        yield env
    finally:
        env.close()


def _status(node):
    """Return the last published diagnostic status of ``node``: (level name, message, values)."""
    _, data = node.outputs.last['diagnostics']
    status = deserialize_message(data, DiagnosticArray).status[0]
    level = {DiagnosticStatus.OK: 'ok', DiagnosticStatus.WARN: 'warn',
             DiagnosticStatus.ERROR: 'error', DiagnosticStatus.STALE: 'stale'}[status.level]
    return level, status.message, {kv.key: kv.value for kv in status.values}


def _fail_once_at(node, monkeypatch, t_fail, exc):
    """Make ``node.sim.advance`` raise ``exc`` once, on the step from ``t_fail`` [s]."""
    real = node.sim.advance
    raised = []

    def advance():
        if not raised and node.sim.t >= t_fail:
            raised.append(node.sim.t)
            raise exc
        real()

    monkeypatch.setattr(node.sim, 'advance', advance)
    return raised


def test_reset_after_a_failure_goes_on_recording_into_the_same_file(ros, tmp_path, monkeypatch):
    """A failed step, then ~/reset: status OK again, one file with both runs and the reset."""
    path = tmp_path / 'resumed.mcap'
    node = ros.sim_node(record_path=str(path))
    assert node.cfg['exit_on_failure'] is False                 # duration 0: run on
    _fail_once_at(node, monkeypatch, 5.0, ConvergenceError('forced: did not converge'))
    ros.spin_until(lambda: node.failure is not None)
    level, message, _ = _status(node)
    assert level == 'error' and 'forced: did not converge' in message
    assert node.outputs.recorder.is_open
    answer = ros.reset()
    assert answer.success and f'recording goes on into {path}' in answer.message
    reset_ns = node.publishing.offset_ns
    ros.spin_until(lambda: node.sim.t >= 3.0)
    level, message, values = _status(node)
    assert (level, message) == ('ok', 'running') and values['recording'] == 'on'
    assert node.close()
    stamps = _joint_state_stamps(path, strict=True)
    assert stamps[:11] == [k * DT_NS for k in range(11)]       # 0 .. 5 s, all of them
    assert stamps[11:15] == [reset_ns + k * DT_NS for k in range(4)]   # then the second run
    events = [deserialize_message(d, String).data
              for _, _, _, d, _ in read_messages(path, topics=['/sim_node/events'])]
    assert events == ['reset']


class FailingRecorder:
    """A recorder whose disk fills after ``capacity`` messages (as McapRecorder reports it)."""

    capacity = 30
    instances = []

    def __init__(self, path, metadata=None, overwrite=False, flush_period=1.0):
        self.path = Path(path)
        self.flush_period = flush_period
        self.message_count = 0
        self.is_open = True
        self.error = None
        self.flushes = 0
        FailingRecorder.instances.append(self)

    @property
    def written_count(self):
        return min(self.message_count, 20)        # the last ones still in a buffer

    def add_topic(self, topic, msg_type, qos=None):
        return 1

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        if not self.is_open:
            return False
        if self.message_count >= self.capacity:
            self.is_open = False
            self.error = (f'recording to {self.path} stopped: writing a message on {topic} '
                          'failed: No space left on device')
            return False
        self.message_count += 1
        return True

    def flush(self):
        self.flushes += 1

    def close(self):
        self.is_open = False
        return self.error is None


@pytest.fixture
def failing_recorder(monkeypatch):
    FailingRecorder.instances = []
    monkeypatch.setattr(sim_node_mod, 'McapRecorder', FailingRecorder)
    return FailingRecorder


def test_failed_recording_is_an_error_the_run_goes_on_and_reset_says_why(ros, tmp_path,
                                                                         failing_recorder):
    """Without exit_on_failure a full disk is an ERROR status; the sim and a reset go on."""
    path = tmp_path / 'full.mcap'
    node = ros.sim_node(record_path=str(path), record_flush_period=0.25)
    rec = failing_recorder.instances[0]
    assert rec.flush_period == 0.25
    ros.spin_until(lambda: node.outputs.recording_error is not None and node.sim.t >= 10.0)
    level, message, values = _status(node)
    assert level == 'error' and str(path) in message and 'No space left' in message
    assert values['recorded messages'] == '20'                 # what reached the file
    assert node.failure is None and node.exit_reason is None
    answer = ros.reset()
    assert answer.success and 'the recording does not go on' in answer.message
    assert 'No space left' in answer.message
    ros.spin_until(lambda: node.sim.t >= 2.0)
    level, message, _ = _status(node)
    assert level == 'error' and 'No space left' in message


def test_failed_recording_with_exit_on_failure_stops_and_finishes(ros, tmp_path, failing_recorder):
    """exit_on_failure: the run stops at the failed write and asks to exit (code 1)."""
    node = ros.sim_node(record_path=str(tmp_path / 'full.mcap'), exit_on_failure=True)
    ros.spin_until(lambda: node.exit_reason is not None)
    assert 'the recording failed' in node.exit_reason and 'No space left' in node.exit_reason
    t_stop = node.sim.t
    for _ in range(20):
        ros.executor.spin_once(timeout_sec=0.01)
    assert node.sim.t == t_stop
    assert sim_node_mod.recording_report(node.outputs, node.close()).startswith(
        f'recording {tmp_path / "full.mcap"} ended early')


def test_paused_and_failed_runs_write_out_their_recording(ros, tmp_path, failing_recorder,
                                                          monkeypatch):
    """Pausing and a failed step flush the recording (nothing is left in a buffer)."""
    monkeypatch.setattr(failing_recorder, 'capacity', 10 ** 6)
    node = ros.sim_node(record_path=str(tmp_path / 'f.mcap'))
    rec = failing_recorder.instances[0]
    ros.spin_until(lambda: node.sim.t >= 1.0)
    assert ros.pause(True).success and rec.flushes == 1
    assert ros.pause(False).success
    _fail_once_at(node, monkeypatch, node.sim.t + 1.0, ConvergenceError('forced'))
    ros.spin_until(lambda: node.failure is not None)
    assert rec.flushes == 2 and rec.is_open


# -- exceptions in callbacks: a raising stub in each one

def test_exception_in_the_timer_stops_stepping_not_the_node(ros, monkeypatch, capfd):
    """The tick raises: logged once (type, message, no traceback), ERROR, services answer."""
    node = ros.sim_node()
    _fail_once_at(node, monkeypatch, 2.0, RuntimeError('stub tick failure'))
    ros.spin_until(lambda: node.failure is not None)
    t_stop = node.sim.t
    level, message, values = _status(node)
    assert level == 'error' and 'RuntimeError: stub tick failure' in message
    assert 'stepping timer' in message and values['callback exceptions'] == '1'
    assert ros.pause(True).success and ros.pause(False).success      # still spinning
    assert node.sim.t == t_stop
    assert ros.reset().success
    ros.spin_until(lambda: node.sim.t >= 1.0)                        # steps again
    assert _status(node)[0] == 'ok'
    err = capfd.readouterr().err
    assert err.count('RuntimeError: stub tick failure') == 2    # the guard's and the stop's
    assert err.count('unexpected exception in the stepping timer') == 2
    assert 'Traceback' not in err


def test_exception_in_reset_is_answered_and_logged_once(ros, monkeypatch, capfd):
    """~/reset raises: success false with the reason, ERROR, one log line for three calls."""
    node = ros.sim_node()
    ros.spin_until(lambda: node.sim.t >= 1.0)

    def broken():
        raise ValueError('stub reset failure')

    monkeypatch.setattr(node.sim, 'reset', broken)
    answers = [ros.reset() for _ in range(3)]
    assert all(not a.success and 'ValueError: stub reset failure' in a.message
               for a in answers)
    level, message, values = _status(node)
    assert level == 'error' and '~/reset service: ValueError: stub reset failure' in message
    assert values['callback exceptions'] == '3'
    t = node.sim.t
    ros.spin_until(lambda: node.sim.t >= t + 2.0)                    # the node goes on
    monkeypatch.undo()
    assert ros.reset().success                                        # and recovers
    ros.spin_until(lambda: node.sim.t >= 1.0)
    assert _status(node)[0] == 'ok'
    err = capfd.readouterr().err
    assert err.count('stub reset failure') == 1 and 'Traceback' not in err
    assert node.guard.counts['the ~/reset service'] == 3


def test_exception_in_pause_is_answered(ros, monkeypatch):
    """~/pause raises: success false with the reason; the status says so; pause recovers."""
    node = ros.sim_node()

    def broken():
        raise KeyError('stub pause failure')

    monkeypatch.setattr(node.stepping.pacer, 'restart', broken)
    answer = ros.pause(True)
    assert not answer.success and "KeyError: 'stub pause failure'" in answer.message
    level, message, _ = _status(node)
    assert level == 'error' and 'the ~/pause service' in message
    monkeypatch.undo()
    assert ros.pause(False).success and not node.paused
    ros.spin_until(lambda: node.sim.t >= 1.0)
    assert _status(node)[0] == 'ok'


def test_exception_in_the_parameter_callback_refuses_the_change(ros, monkeypatch):
    """The parameter callback raises: the change is refused with the reason; node goes on."""
    node = ros.sim_node()

    def broken(params, dt):
        raise ZeroDivisionError('stub parameter failure')

    monkeypatch.setattr(node_parameters, 'checked_updates', broken)
    result = node.set_parameters([Parameter('real_time_factor', value=5.0)])[0]
    assert not result.successful
    assert 'ZeroDivisionError: stub parameter failure' in result.reason
    assert node.cfg['real_time_factor'] == 20.0
    assert _status(node)[0] == 'error'
    monkeypatch.undo()
    assert node.set_parameters([Parameter('real_time_factor', value=5.0)])[0].successful
    ros.spin_until(lambda: node.sim.t >= 1.0)
    assert _status(node)[0] == 'ok'


def test_command_counters_are_in_the_status(ros, monkeypatch):
    """Every counter of the command intake's stats() is a key-value of /diagnostics."""
    node = ros.sim_node()
    counters = {'commands_received': 7, 'commands_applied': 4, 'commands_rejected': 1,
                'commands_superseded': 1, 'commands_lost': 1}
    monkeypatch.setattr(node.commands, 'stats', lambda: dict(counters), raising=False)
    node.publish_diagnostics()
    values = _status(node)[2]
    assert {k: values[k] for k in counters} == {k: str(v) for k, v in counters.items()}


# -- the new parameters

def test_exit_on_failure_and_record_flush_period_parameters(ros, tmp_path, failing_recorder):
    """exit_on_failure follows duration unless given; record_flush_period is read-only."""
    for params, expected in (({}, False), ({'duration': 5.0}, True)):
        node = ros.sim_node(**params)
        assert node.cfg['exit_on_failure'] is expected
        assert node.describe_parameter('record_flush_period').read_only
        ros.destroy(node)
    node = ros.sim_node(duration=5.0, exit_on_failure=False,
                        record_path=str(tmp_path / 'r.mcap'))
    assert node.cfg['exit_on_failure'] is False
    assert failing_recorder.instances[-1].flush_period == 1.0          # the default [s]
    result = node.set_parameters([Parameter('record_flush_period', value=2.0)])[0]
    assert not result.successful and 'read-only' in result.reason
    assert node.set_parameters([Parameter('exit_on_failure', value=True)])[0].successful
    with pytest.raises(InvalidParameterValueException, match='record_flush_period'):
        ros.sim_node(record_flush_period=-1.0)           # the descriptor's range [0, inf]
    with pytest.raises(InvalidParameterValueException, match='record_flush_period'):
        ros.sim_node(record_flush_period=float('inf'))     # beyond MAX_SECONDS
    with pytest.raises(NodeConfigError, match='record_flush_period must be in'):
        node_parameters.check_parameter('record_flush_period', 1e308)
