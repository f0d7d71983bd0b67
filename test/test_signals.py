"""Every executable stops on SIGINT and SIGTERM, in every state, with exit code 0.

A matrix of child processes (``python -m flex_deploy_sim.ros.<module>``): ``sim_node``,
``replay`` and ``attitude_hold``, each idle, running and finished, each signal. Each cell
(an executable in a state) starts two processes at once, with their own names, topics and
files, waits for a sign that each is in that state (a log line, or a message this process
receives), sends SIGINT to one and SIGTERM to the other and requires each to exit within
``EXIT_BOUND`` seconds (a bound on the exit, not a measure of its speed), with code 0 and
no traceback.

The states: ``sim_node`` idle is a lockstep run waiting for a wrench that never comes,
running is stepping at real time while recording (the MCAP must be finished), finished is
stopped after a failed step (``exit_on_failure`` false; a run past its ``duration`` exits by
itself). ``replay`` idle waits for subscribers that never come, running replays in a loop,
finished has replayed all but a last message an hour later, which it waits for (it starts
once this process subscribed, so the first messages are not lost to discovery).
``attitude_hold`` idle has never had odometry, running answers the odometry published here,
finished has had odometry that stopped (the simulator ended).
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import threading

from domains import domain_id
from fault_harness import child_env
from geometry_msgs.msg import WrenchStamped
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from ros_harness import closing, RosEnv
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from flex_deploy_sim.recording.recorder import McapRecorder

# Domains 98..99: apart from the other node test modules' (0..96, 100..101).
DOMAIN_ID = domain_id(98, 2)
EXIT_BOUND = 20.0
READY_TIMEOUT = 120.0
SMALL = '[bars.0.elements=1,bars.1.elements=1,solver.dt=0.5'
FAILS = SMALL + ',solver.max_iterations=2,solver.max_step_cuts=0]'
SIGNALS = {'SIGINT': signal.SIGINT, 'SIGTERM': signal.SIGTERM}


class Child:
    """A child process whose stdout and stderr are read line by line in threads."""

    def __init__(self, module, args):
        argv = [sys.executable, '-m', f'flex_deploy_sim.ros.{module}', *args]
        env = child_env(ROS_DOMAIN_ID=DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        self.proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.out, self.err = [], []
        self._readers = [threading.Thread(target=self._read, args=(stream, lines), daemon=True)
                         for stream, lines in ((self.proc.stdout, self.out),
                                               (self.proc.stderr, self.err))]
        for reader in self._readers:
            reader.start()

    @staticmethod
    def _read(stream, lines):
        for line in stream:
            lines.append(line)

    def said(self, text):
        return any(text in line for line in self.err)

    def signal(self, signum):
        assert self.proc.poll() is None, ''.join(self.err)
        self.proc.send_signal(signum)

    def exited(self):
        """Wait for the exit (bounded by ``EXIT_BOUND``); return the code, stdout and stderr."""
        try:
            self.proc.wait(timeout=EXIT_BOUND)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f'no exit within {EXIT_BOUND} s of the signal; stderr:\n'
                        + ''.join(self.err)[-3000:])
        for reader in self._readers:
            reader.join(timeout=EXIT_BOUND)
        return self.proc.returncode, ''.join(self.out), ''.join(self.err)

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture(scope='module')
def ros():
    yield from closing(RosEnv(DOMAIN_ID, READY_TIMEOUT))


@pytest.fixture
def children():
    started = []
    yield lambda module, args: started.append(Child(module, args)) or started[-1]
    for child in started:
        child.kill()


def _alive(child):
    assert child.proc.poll() is None, ''.join(child.err)[-3000:]
    return True


def _recording(path, topic, messages):
    """Write ``messages`` ``[(log time [s], text)]`` on ``topic`` to ``path``."""
    rec = McapRecorder(path)
    rec.add_topic(topic, 'std_msgs/msg/String')
    for t, text in messages:
        rec.write(topic, serialize_message(String(data=text)), int(t * 1e9))
    assert rec.close()
    return path


def _probe(ros, name):
    """Return a new node of this process on the test's context (destroyed by the test)."""
    return ros.add(rclpy.create_node(f'{name}_{os.getpid()}', context=ros.ctx))


def _sim_node(ros, start, state, tmp_path, tag):
    """Start sim_node towards ``state``; return (child, ready condition)."""
    name = f'signals_{state}_{tag}_{os.getpid()}'
    params = {'idle': ['wrench_lockstep:=true', 'lockstep_timeout:=3600.0',
                       f'scenario_overrides:={SMALL}]'],
              'running': ['real_time_factor:=1.0', f'scenario_overrides:={SMALL}]',
                          f'record_path:={tmp_path / f"run_{tag}.mcap"}'],
              'finished': ['real_time_factor:=0.0', 'exit_on_failure:=false',
                           f'scenario_overrides:={FAILS}']}[state]
    args = ['--ros-args', '-r', f'__node:={name}']
    for p in ['publish_period:=0.5'] + params:
        args += ['-p', p]
    child = start('sim_node', args)
    sign = 'the node stops advancing' if state == 'finished' else 'scenario case1'
    if state != 'running':
        return child, lambda: child.said(sign)
    received = []                               # stepping: its joint states arrive here
    _probe(ros, f'sim_probe_{tag}').create_subscription(
        JointState, f'/{name}/joint_states', received.append, QoSProfile(depth=10))
    return child, lambda: child.said(sign) and received


def _replay(ros, start, state, tmp_path, tag):
    """Start replay towards ``state``; return (child, ready condition)."""
    topic = f'/signals_probe_{tag}'
    path = _recording(tmp_path / f'probe_{tag}.mcap', topic, [(0.0, 'a'), (0.1, 'b')] + (
        [(3600.0, 'last')] if state == 'finished' else []))
    args = {'idle': ['--wait-subscribers', '5', '--wait-timeout', '3600'],
            'running': ['--loop', '--rate', '0.5'],
            'finished': ['--wait-subscribers', '1', '--wait-timeout', '3600']}[state]
    probe = _probe(ros, f'replay_probe_{tag}')
    received = []
    if state != 'idle':
        probe.create_subscription(String, topic, received.append, 10)
    child = start('replay', [str(path), *args])
    if state == 'idle':                        # waiting for five subscribers, none coming
        return child, lambda: probe.count_publishers(topic) > 0
    return child, lambda: any(m.data == 'b' for m in received)


def _attitude_hold(ros, start, state, tmp_path, tag):
    """Start attitude_hold towards ``state``; return (child, ready condition)."""
    odometry_topic, wrench_topic = f'/signals_{tag}/odometry', f'/signals_{tag}/wrench'
    child = start('attitude_hold', ['--ros-args', '-r', f'__node:=hold_{tag}_{os.getpid()}',
                                    '-p', 'use_sim_time:=false',
                                    '-p', f'odometry_topic:={odometry_topic}',
                                    '-p', f'wrench_topic:={wrench_topic}'])
    probe = _probe(ros, f'hold_probe_{tag}')
    wrenches = []
    probe.create_subscription(WrenchStamped, wrench_topic, wrenches.append, 10)
    odometry = probe.create_publisher(Odometry, odometry_topic, 10)
    msg = Odometry()
    msg.pose.pose.orientation.w = 1.0
    done = []

    def ready():
        if done:
            return True
        if odometry.get_subscription_count() == 0:
            return False
        if state == 'idle':                    # no odometry ever
            return True
        odometry.publish(msg)
        if wrenches and state == 'finished':   # the simulator ended: no more odometry
            ros.destroy(probe)
            done.append(True)
        return bool(wrenches)

    return child, ready


STARTERS = {'sim_node': _sim_node, 'replay': _replay, 'attitude_hold': _attitude_hold}


@pytest.mark.parametrize('state', ['idle', 'running', 'finished'])
@pytest.mark.parametrize('executable', list(STARTERS))
def test_a_signal_ends_the_executable_cleanly(ros, children, tmp_path, executable, state):
    """SIGINT and SIGTERM in ``state``: exit within the bound, code 0, no traceback."""
    cells = {signame: STARTERS[executable](ros, children, state, tmp_path, signame.lower())
             for signame in SIGNALS}
    ros.spin_until(lambda: all(_alive(child) and ready() for child, ready in cells.values()))
    for signame, (child, _) in cells.items():
        child.signal(SIGNALS[signame])
    for signame, (child, _) in cells.items():
        code, out, err = child.exited()
        assert code == 0, f'{signame}: {out}{err}'
        assert 'Traceback' not in out + err, signame
        if executable == 'sim_node' and state == 'running':
            path = Path(tmp_path / f'run_{signame.lower()}.mcap')
            assert f'recording {path} finished' in out + err, signame
            with open(path, 'rb') as stream:
                assert make_reader(stream).get_summary() is not None
        if executable == 'replay':
            assert 'replayed' in out, signame
    for node in list(ros.nodes):
        ros.destroy(node)
