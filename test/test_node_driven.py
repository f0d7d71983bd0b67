"""The node with driven hinges: a motor in closed loop from a second node, latches, refusals.

Launch-free node tests (test_node.py's harness) on the bundled driven scenarios, rigid bars
for speed: a PD controller node of the test commands ``~/hinge_efforts`` from every
``joint_states`` sample and brings the motor hinge to its target; the recording
re-simulates to the same hinge angles (1e-12 rad); the latch of ``spring_latch`` appears on
``~/events`` (recorded) and in ``/diagnostics``; an angle command to a driven hinge and
efforts for a hinge without a motor are rejected with the reason while the run goes on.
"""


from domains import domain_id
import pytest
import rclpy
from rclpy.serialization import deserialize_message
from ros_harness import RosEnv
from sensor_msgs.msg import JointState
import test_node as tn

from flex_deploy_sim.recording.recorder import read_messages
from flex_deploy_sim.ros import outputs

DOMAIN_ID = domain_id(140, 3)        # 140..142: apart from the other node tests' domains
RIGID = ['model=rigid', 'bars[0].elements=1', 'bars[1].elements=1']
# The motor free of its own profile, its limits far away (the controller's torque acts).
MOTOR = RIGID + ['bars[1].connection.drive.motor.scale=0',
                 'bars[1].connection.drive.motor.limit=1e7',
                 'bars[1].connection.drive.motor.speed_limit=10', 'duration=60']
TARGET = 1.0          # rad
KP, KD = 4.0e5, 1.6e6  # N m/rad, N m s/rad: about 0.6 rad/s, damping ratio 1 on ~1e6 kg m^2


class Ros(tn.Ros):
    """test_node's helpers on this module's domain."""

    def __init__(self):
        RosEnv.__init__(self, DOMAIN_ID, tn.TIMEOUT)


@pytest.fixture
def ros():
    env = Ros()
    try:
        yield env
    finally:
        env.close()


class Controller:
    """A second node: PD on ``bar2_hinge`` from each joint_states, efforts out."""

    def __init__(self, ros):
        self.node = rclpy.create_node('motor_pd', context=ros.ctx)
        names = outputs.topic_names()
        self.pub = self.node.create_publisher(JointState, names['effort'], 10)
        self.node.create_subscription(JointState, names['joint_states'], self.on_state, 10)
        self.sent = 0
        ros.add(self.node, spin=False)
        ros.executor.add_node(self.node)

    def on_state(self, msg):
        k = list(msg.name).index('bar2_hinge')
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.name = ['bar2_hinge']
        out.effort = [KP * (TARGET - msg.position[k]) - KD * msg.velocity[k]]
        self.pub.publish(out)
        self.sent += 1


def _angles(path):
    topic = outputs.topic_names()['joint_states']
    return {log_ns: deserialize_message(data, JointState).position[0]
            for _, _, log_ns, data, _ in read_messages(path, topics=[topic])}


def test_a_motor_hinge_runs_in_closed_loop_from_a_second_node(ros, tmp_path):
    """PD efforts from another node bring the motor hinge to 1 rad; re-simulated to 1e-12."""
    first = tmp_path / 'live.mcap'
    probe = ros.probe()
    ctl = Controller(ros)
    node = ros.sim_node(MOTOR, scenario='motor_arm', duration=60.0, real_time_factor=10.0,
                        record_path=str(first))
    tn._run_to_end(ros, node, probe)
    js = probe.received['joint_states'][-1]
    assert ctl.sent > 50 and node.accepted['effort'] > 50
    assert node.rejected['effort'] == 0
    assert js.position[0] == pytest.approx(TARGET, abs=0.02)
    assert abs(js.velocity[0]) < 0.01
    # joint_states effort: the drive torque, the PD's answer to the previous sample.
    assert abs(js.effort[0]) < 0.05 * KP
    assert node.close()
    ros.destroy(node)
    ros.destroy(ctl.node)          # the re-simulation takes the recorded efforts only
    second = tmp_path / 'resim.mcap'
    resim = ros.sim_node(MOTOR, scenario='motor_arm', duration=60.0, real_time_factor=0.0,
                         record_path=str(second), replay_commands=str(first))
    ros.spin_until(lambda: resim.done)
    assert resim.close()
    live, again = _angles(first), _angles(second)
    assert sorted(live) == sorted(again)
    assert max(live.values()) > 0.9
    for stamp, angle in live.items():
        assert abs(again[stamp] - angle) <= 1e-12


def test_latch_event_angle_command_refused_and_efforts_refused(ros, tmp_path):
    """spring_latch: the latch on ~/events (recorded); bad commands rejected, run goes on."""
    path = tmp_path / 'latch.mcap'
    probe = ros.probe()
    node = ros.sim_node(RIGID + ['duration=70'], scenario='spring_latch', duration=70.0,
                        record_path=str(path))
    ros.spin_until(lambda: probe.publishers['targets'].get_subscription_count() > 0
                   and probe.publishers['effort'].get_subscription_count() > 0)
    probe.publishers['targets'].publish(tn._targets(['bar2_hinge'], [0.5]))
    ros.spin_until(lambda: node.rejected['targets'] == 1)
    assert 'bar2_hinge is driven by its spring' in node.commands.last_rejection
    effort = JointState()
    effort.name = ['bar2_hinge']
    effort.effort = [10.0]
    probe.publishers['effort'].publish(effort)
    ros.spin_until(lambda: node.rejected['effort'] == 1)
    assert 'without a motor' in node.commands.last_rejection
    tn._run_to_end(ros, node, probe)
    assert node.sim.state.hinges.latched[0]
    status = probe.received['diagnostics'][-1].status[0]
    values = {v.key: v.value for v in status.values}
    assert values['latch bar2_hinge'].startswith('latch bar2_hinge: at t = 53.')
    assert node.close()
    topic = outputs.topic_names()['events']
    texts = [deserialize_message(data, tn._msg_class('std_msgs/msg/String')).data
             for _, _, _, data, _ in read_messages(path, topics=[topic])]
    assert any(t.startswith('latch bar2_hinge: at t = 53.') for t in texts)
