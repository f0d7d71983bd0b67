"""Recordings for the tests of reading damaged files: whole, cut, with flipped bytes.

:func:`record_run` writes what ``sim_node`` writes for a two-hinge run (``/clock``, joint
states, hub odometry, the user metadata of a scenario) with the recorder, in chunks of 2 KiB,
so that a file holds many chunks and a cut anywhere keeps a readable prefix.
"""

import random

from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from flex_deploy_sim.recording.recorder import McapRecorder, qos_dict

N_SAMPLES = 200
DT_NS = 50_000_000
JOINTS = '/sim_node/joint_states'
ODOMETRY = '/sim_node/hub/odometry'
METADATA = {'scenario': {'yaml': 'name: two_bar\n'},
            'package': {'name': 'flex_deploy_sim', 'version': 'test'}}


def stamp(t_ns):
    """Return a builtin_interfaces/Time of ``t_ns`` nanoseconds."""
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def messages(i):
    """Return ``[(topic, message)]`` of sample ``i``, logged at ``i * DT_NS``."""
    t_ns = i * DT_NS
    joints = JointState(name=['hinge_1', 'hinge_2'], position=[0.01 * i, -0.02 * i],
                        velocity=[0.5, -0.5], effort=[float(i), -2.0 * i])
    joints.header.stamp = stamp(t_ns)
    odom = Odometry()
    odom.header.stamp = stamp(t_ns)
    odom.header.frame_id = 'world'
    odom.pose.pose.orientation.w = 1.0
    odom.pose.pose.position.x = 0.1 * i
    return [('/clock', Clock(clock=stamp(t_ns))), (JOINTS, joints), (ODOMETRY, odom)]


TYPES = {'/clock': 'rosgraph_msgs/msg/Clock', JOINTS: 'sensor_msgs/msg/JointState',
         ODOMETRY: 'nav_msgs/msg/Odometry'}


def record_run(path, n_samples=N_SAMPLES, metadata=METADATA, **kwargs):
    """Record ``n_samples`` samples to ``path``; return ``[(topic, log ns, data)]`` written."""
    written = []
    kwargs.setdefault('chunk_size', 2048)
    with McapRecorder(path, metadata=metadata, flush_period=0, **kwargs) as rec:
        for topic, msg_type in TYPES.items():
            rec.add_topic(topic, msg_type, qos_dict(depth=1, reliability='best_effort')
                          if topic == '/clock' else None)
        for i in range(n_samples):
            for topic, msg in messages(i):
                data = serialize_message(msg)
                assert rec.write(topic, data, i * DT_NS)
                written.append((topic, i * DT_NS, data))
    return written


def flipped(data, n_bytes, seed):
    """Return ``data`` with ``n_bytes`` bytes (after the magic) XOR-ed with a nonzero byte."""
    out = bytearray(data)
    rng = random.Random(seed)
    for offset in rng.sample(range(8, len(out)), n_bytes):
        out[offset] ^= rng.randrange(1, 256)
    return bytes(out)
