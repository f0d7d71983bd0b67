"""``/tf`` in recordings: decoded by two independent readers, checked against the poses.

The venv has no tf2_msgs, so the package encodes ``tf2_msgs/msg/TFMessage`` itself
(``ros/tf_frames.py``) and records it with a vendored schema and type hash
(``recording/vendored``). The recordings here are decoded by rosbags (its own Jazzy type
store, not the recorded schema) and by mcap_ros2 (from the recorded schema text), and every
transform is compared with the recorded ``~/hub/odometry`` and ``~/bars/poses`` of the same
stamp (equal to 1e-12: the same float64 values). The type hash is Jazzy's
(``ros2 topic info --verbose /tf`` reports it), and an orbit recording carries the
``inertial`` frame turned by n t about z.
"""

import math
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

from flex_deploy_sim.recording.recorder import read_messages
from flex_deploy_sim.ros import tf_frames
from flex_deploy_sim.ros.replay import message_class
from flex_deploy_sim.studies.batch import stream_batch

TF_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'
SMALL = ['bars[0].elements=1', 'bars[1].elements=1', 'solver.dt=0.5', 'duration=10.0']


def _record(tmp_path, scenario, overrides):
    path = tmp_path / f'{scenario}.mcap'
    stream_batch(scenario, overrides, quiet=True, mcap_path=path)
    return path


def _decoded_with_rosbags(path, topic='/tf'):
    store = get_typestore(Stores.ROS2_JAZZY)
    out = {}
    with AnyReader([Path(path)], default_typestore=store) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        assert [c.msgtype for c in connections] == [tf_frames.TF_TYPE]
        for connection, log_ns, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            out[log_ns] = {t.child_frame_id: (
                t.header.frame_id, t.header.stamp.sec * 10**9 + t.header.stamp.nanosec,
                [t.transform.translation.x, t.transform.translation.y,
                 t.transform.translation.z],
                [t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
                 t.transform.rotation.w]) for t in msg.transforms}
    return out


def _recorded(path, suffix):
    out = {}
    for topic, msg_type, log_ns, data, _ in read_messages(path):
        if topic.endswith(suffix):
            out[log_ns] = deserialize_message(data, message_class(msg_type))
    return out


def _xyz(p):
    return [p.x, p.y, p.z]


def _xyzw(q):
    return [q.x, q.y, q.z, q.w]


def test_tf_equals_the_recorded_poses_in_two_readers(tmp_path):
    path = _record(tmp_path, 'case1_2bar_L1_iratio5', SMALL)
    tf = _decoded_with_rosbags(path)
    odometry, poses = _recorded(path, '/hub/odometry'), _recorded(path, '/bars/poses')
    assert sorted(tf) == sorted(odometry) == sorted(poses) and len(tf) == 21
    for ns, frames in tf.items():
        assert sorted(frames) == ['bar1_root', 'bar1_tip', 'bar2_root', 'bar2_tip', 'hub']
        assert all(parent == 'world' and stamp == ns for parent, stamp, _, _ in
                   frames.values())
        hub = odometry[ns].pose.pose
        np.testing.assert_allclose(frames['hub'][2], _xyz(hub.position), atol=1e-12)
        np.testing.assert_allclose(frames['hub'][3], _xyzw(hub.orientation), atol=1e-12)
        nodes = poses[ns].poses                 # 3 nodes a bar: bar1 0..2, bar2 3..5
        for name, index in (('bar1_root', 0), ('bar1_tip', 2), ('bar2_root', 3),
                            ('bar2_tip', 5)):
            np.testing.assert_allclose(frames[name][2], _xyz(nodes[index].position),
                                       atol=1e-12)
            np.testing.assert_allclose(frames[name][3], _xyzw(nodes[index].orientation),
                                       atol=1e-12)
    # mcap_ros2 decodes the same messages from the recorded schema; the channel's hash.
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages(topics=['/tf']))
    assert len(decoded) == len(tf)
    for _, channel, message, msg in decoded:
        assert channel.metadata['topic_type_hash'] == TF_HASH
        ours = tf[message.log_time]
        for t in msg.transforms:
            assert _xyz(t.transform.translation) == ours[t.child_frame_id][2]
            assert _xyzw(t.transform.rotation) == ours[t.child_frame_id][3]


def test_in_orbit_the_inertial_frame_turns_at_the_orbit_rate(tmp_path):
    path = _record(tmp_path, 'case2_2bar_L1_mratio02', SMALL)
    tf = _decoded_with_rosbags(path)
    from flex_deploy_sim.scenario.loader import load_scenario
    n = load_scenario('case2_2bar_L1_mratio02').orbit.mean_motion
    for ns, frames in tf.items():
        parent, _, translation, q = frames[tf_frames.INERTIAL_FRAME]
        assert parent == 'world' and translation == [0.0, 0.0, 0.0]
        # dcm_ON = Rz(n t): N is O turned by -n t about z.
        angle = -n * ns * 1e-9
        np.testing.assert_allclose(q, [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)],
                                   atol=1e-12)


def _tree(tf, static):
    """Return ``{child: parent}`` over /tf and /tf_static; every child has one parent."""
    parents = {}
    for frames in list(tf.values()) + list(static.values()):
        for child, (parent, _, _, _) in frames.items():
            assert parents.setdefault(child, parent) == parent, child
    return parents


@pytest.mark.parametrize('scenario, mounts, alias', [
    ('case1_2bar_L1_iratio5', ['bar1_mount'], 'inertial'),
    ('case2_2bar_L1_mratio02', ['bar1_mount'], 'lvlh'),
    ('wings_late', ['bar1_mount', 'bar3_mount'], 'inertial'),
    ('mast_array', ['mast_mount'], 'inertial')])
def test_tf_static_and_tf_make_one_tree_rooted_at_the_world_frame(tmp_path, scenario, mounts,
                                                                  alias):
    """/tf_static and /tf, decoded by rosbags, make one tree rooted at the world frame.

    /tf_static comes once: the world frame's alias (N, or O in orbit) and the hub mounts
    (the clamp or the hub hinge's angle-0 frame, from the scenario); with /tf every frame
    has one parent and reaches the world frame.
    """
    from flex_deploy_sim.fem.rotations import quat_from_dcm
    from flex_deploy_sim.scenario.loader import load_scenario
    n_bars = len(load_scenario(scenario).bars)
    path = _record(tmp_path, scenario, [f'bars[{k}].elements=1' for k in range(n_bars)]
                   + ['solver.dt=0.5', 'duration=2.0'])
    static = _decoded_with_rosbags(path, '/tf_static')
    tf = _decoded_with_rosbags(path)
    assert list(static) == sorted(tf)[:1]            # one message, with the first sample
    frames = next(iter(static.values()))
    assert sorted(frames) == sorted([alias] + mounts)
    assert frames[alias][0] == 'world'
    assert frames[alias][2:] == ([0.0] * 3, [0.0, 0.0, 0.0, 1.0])
    sc = load_scenario(scenario)
    for bar in sc.bars:
        name = f'{bar.name}_mount'
        if name in frames:
            parent, _, translation, q = frames[name]
            assert parent == 'hub'
            np.testing.assert_allclose(translation, bar.connection.point_B, atol=1e-15)
            np.testing.assert_allclose(q, quat_from_dcm(bar.connection.dcm_BS), atol=1e-15)
    parents = _tree(tf, static)
    for child in parents:
        seen, frame = set(), child
        while frame != 'world':
            assert frame not in seen and frame in parents, child
            seen.add(frame)
            frame = parents[frame]


def test_frame_names_are_parameters_and_each_names_one_frame():
    """Frame ids come from the node's parameters; a shared id is refused naming its users."""
    from flex_deploy_sim.ros.node_parameters import frame_names, NodeConfigError
    from flex_deploy_sim.scenario.loader import load_scenario
    sc = load_scenario('wings_late')
    cfg = {'frame_id': 'w', 'hub_frame_id': 'b', 'inertial_frame_id': 'n',
           'orbit_frame_id': 'o', 'bar_frame_prefix': 'sat1/'}
    frames = frame_names(cfg, sc)
    assert frames.all() == ('w', 'b', 'n', 'o') and frames.bar('bar3', 'mount') == \
        'sat1/bar3_mount'
    statics = tf_frames.static_transforms(0, frames, sc)
    assert [t[2:4] for t in statics] == [('w', 'n'), ('b', 'sat1/bar1_mount'),
                                         ('b', 'sat1/bar3_mount')]
    with pytest.raises(NodeConfigError, match="frame id 'w' would name 2 frames: parameter "
                                              'frame_id and parameter hub_frame_id'):
        frame_names(dict(cfg, hub_frame_id='w'), sc)
    with pytest.raises(NodeConfigError, match="'bar1_root' would name 2 frames: parameter "
                                              "hub_frame_id and bar 'bar1' \\(root\\)"):
        frame_names(dict(cfg, hub_frame_id='bar1_root', bar_frame_prefix=''), sc)
    with pytest.raises(NodeConfigError, match='parameter orbit_frame_id must not be empty'):
        frame_names(dict(cfg, orbit_frame_id=''), sc)


@pytest.mark.parametrize('names', [('w', 'a'), ('world', 'hub_x'), ('abc', 'defgh')])
def test_the_encoding_aligns_any_frame_name_lengths(names):
    """Two transforms after strings of every length modulo 8: rosbags decodes them back."""
    store = get_typestore(Stores.ROS2_JAZZY)
    transforms = [(7, 8, names[0], names[1], (1.0, 2.0, 3.0), (0.0, 0.0, 0.6, 0.8)),
                  (9, 10, names[1], names[0] + 'z', (-1.0, 0.5, 1e-300), (1.0, 0.0, 0.0, 0.0))]
    data = tf_frames.encode_tf_message(transforms)
    msg = store.deserialize_cdr(data, tf_frames.TF_TYPE)
    for t, (sec, nanosec, parent, child, tr, rot) in zip(msg.transforms, transforms):
        assert (t.header.stamp.sec, t.header.stamp.nanosec) == (sec, nanosec)
        assert (t.header.frame_id, t.child_frame_id) == (parent, child)
        assert _xyz(t.transform.translation) == list(tr)
        assert _xyzw(t.transform.rotation) == list(rot)
    assert store.deserialize_cdr(tf_frames.encode_tf_message([]), tf_frames.TF_TYPE
                                 ).transforms == []
