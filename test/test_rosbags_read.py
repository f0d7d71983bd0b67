"""rosbags reads every recorded message, also joint states with empty arrays.

rclpy's ``serialize_message`` gives an empty ``float64[]`` 4 to 8 bytes that its encoding
does not use (its size estimate aligns the absent elements), and rosbags refuses a message
with more than 3 bytes past its end. The recording holds the bytes cut at the encoding's
end (``messages.cdr_trimmed``): a hinge-less structure (the floating model on
``part1_hub_beam``) is read in full by rosbags and by mcap_ros2's decoder, and rclpy decodes
each message to what it published.
"""

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from flex_deploy_sim.ros import messages
from flex_deploy_sim.studies import batch

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.mark.parametrize('msg', [
    JointState(),
    JointState(name=['a'], position=[], velocity=[2.0], effort=[]),
    JointState(name=['hinge_1'], position=[0.5], velocity=[1.0], effort=[-3.0]),
    Float64MultiArray(),
    Float64MultiArray(data=[1.0, 2.0]),
])
def test_trimmed_bytes_decode_alike_in_rclpy_and_rosbags(msg):
    data = serialize_message(msg)
    name = f'{type(msg).__module__.split(".")[0]}/msg/{type(msg).__name__}'
    trimmed = messages.cdr_trimmed(data, type(msg))
    assert len(trimmed) % 4 == 0 and len(data) - 8 <= len(trimmed) <= len(data)
    assert deserialize_message(trimmed, type(msg)) == msg
    decoded = TYPESTORE.deserialize_cdr(trimmed, name)
    if isinstance(msg, JointState):
        assert list(decoded.velocity) == list(msg.velocity)
    else:
        assert list(decoded.data) == list(msg.data)


def test_the_untrimmed_empty_joint_state_is_what_rosbags_refuses():
    """The evidence: rclpy's bytes of an empty JointState have 8 bytes past the encoding."""
    data = serialize_message(JointState())
    assert len(data) == 44 and len(messages.cdr_trimmed(data, JointState)) == 36
    with pytest.raises(Exception, match='size mismatch'):
        TYPESTORE.deserialize_cdr(data, 'sensor_msgs/msg/JointState')
    data = serialize_message(Float64MultiArray())       # no dimension, no data
    assert len(data) == 20 and len(messages.cdr_trimmed(data, Float64MultiArray)) == 16
    with pytest.raises(Exception, match='size mismatch'):
        TYPESTORE.deserialize_cdr(data, 'std_msgs/msg/Float64MultiArray')
    labelled = Float64MultiArray()      # one dimension: what is left fits rosbags' 3 bytes
    labelled.layout.dim = [MultiArrayDimension(label='reduced', size=0, stride=0)]
    data = serialize_message(labelled)
    trimmed = messages.cdr_trimmed(data, Float64MultiArray)
    assert TYPESTORE.deserialize_cdr(trimmed, 'std_msgs/msg/Float64MultiArray').layout.dim[
        0].label == 'reduced'


@pytest.fixture(scope='module')
def floating(tmp_path_factory):
    """Return the path of a 0.5 s recording of the hinge-less floating model."""
    path = tmp_path_factory.mktemp('floating') / 'floating.mcap'
    batch.run_batch('part1_hub_beam', ['reduced.method=floating', 'duration=0.5'],
                    quiet=True, mcap_path=str(path))
    return path


def test_a_hinge_less_recording_reads_in_full_with_rosbags(floating):
    with AnyReader([floating], default_typestore=TYPESTORE) as reader:
        total = reader.message_count
        decoded = {}
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            decoded.setdefault(connection.topic, []).append(msg)
    assert sum(len(v) for v in decoded.values()) == total > 0
    joints = decoded['/sim_node/joint_states']
    assert len(joints) == 51
    assert all(len(j.name) == len(j.position) == len(j.effort) == 0 for j in joints)


def test_a_hinge_less_recording_reads_in_full_with_mcap_ros2(floating):
    with open(floating, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        count = reader.get_summary().statistics.message_count
        seen = 0
        for _, channel, message, ros_msg in reader.iter_decoded_messages():
            seen += 1
            if channel.topic == '/sim_node/joint_states':
                rclpy_msg = deserialize_message(message.data, JointState)
                assert list(ros_msg.position) == list(rclpy_msg.position) == []
                assert ros_msg.header.stamp.nanosec == rclpy_msg.header.stamp.nanosec
    assert seen == count > 0
