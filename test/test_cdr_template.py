"""The node's serialization by templates (``ros/cdr_template.py``) against rclpy's.

Every sample topic of the node is serialized by writing its numbers into a copy of a
template (``Outputs(templates=True)``, the default). The reference is the ordinary path,
message objects and ``rclpy.serialization.serialize_message`` (``templates=False``): every
message of both paths must read back (``deserialize_message``) equal, field by field and
bit for bit in its floats, over runs that move every number (elastic, rigid, orbit, three
bars, no hub). Raw bytes are not compared: the serializer leaves alignment padding
uninitialised.
"""

import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray

from flex_deploy_sim.fem.model import rigid_chain, rigid_pose
from flex_deploy_sim.ros import cdr_template, messages, outputs
from flex_deploy_sim.ros.sim_node import message_class
from flex_deploy_sim.simulation import Simulation

CASES = [
    ('case1_2bar_L1_iratio5', None),
    ('case1_3bar_L1_iratio1', ['model=rigid']),
    ('case2_2bar_L1_mratio02', None),
    ('case1_3bar_L2_iratio5', None),
    ('flying_spaghetti', None),
]


def _decoded(out, key):
    return deserialize_message(out.last[key][1], message_class(outputs.topic_type(key)))


@pytest.mark.parametrize('name, overrides', CASES)
def test_templates_give_the_messages_of_the_ordinary_path(name, overrides):
    sim = Simulation(name, overrides)
    fast = outputs.Outputs(sim)
    plain = outputs.Outputs(sim, templates=False)
    steps = 12
    for _ in range(steps):
        obs = sim.step()
        ns = messages.seconds_to_ns(obs.t)
        for out in (fast, plain):
            out.publish_clock(ns)
            out.publish_sample(obs, ns)
        assert set(fast.last) == set(plain.last)
        for key in plain.last:
            a, b = _decoded(fast, key), _decoded(plain, key)
            assert a == b, key
    # Every topic went through its template: none fell back to message objects.
    assert fast.templates.built == 0
    assert fast.templates.filled == steps * (1 + len(outputs.SAMPLE_KEYS))
    # The poses' floats moved (the run is not standing still), and read back bit for bit.
    poses = _decoded(fast, 'poses')
    assert poses.poses[-1].position.x == float(obs.node_positions_N[-1, 0]) or sim.scenario.orbit


def test_stamps_and_special_values_go_through_unchanged():
    """Stamps at 0, 1 ns short of a second and about 68 years; NaN, inf, -0.0, subnormals."""
    def build(values, ns):
        msg = messages.joint_state(['a', 'bb', 'ccc'], _Obs(values), ns)
        return msg

    values = {'hinge_angles': np.array([np.nan, np.inf, -0.0]),
              'hinge_rates': np.array([5e-324, -1e308, 1.0]),
              'hinge_torques': np.array([-np.inf, 0.1, 2.0 ** -1074])}
    template = cdr_template.probe(build, _finite(values), 0)
    assert template is not None
    for ns in (0, 999_999_999, 1_000_000_000, 2 ** 31 * 1_000_000_000 - 1):
        msg = deserialize_message(template.fill(values, ns), type(build(values, ns)))
        assert messages.stamp_to_ns(msg.header.stamp) == ns
        assert msg.name == ['a', 'bb', 'ccc']
        got = np.array([msg.position, msg.velocity, msg.effort]).view(np.uint64)
        want = np.array([values['hinge_angles'], values['hinge_rates'],
                         values['hinge_torques']]).view(np.uint64)
        np.testing.assert_array_equal(got, want)


class _Obs:
    def __init__(self, values):
        self.__dict__.update(values)


def _finite(values):
    return {k: np.nan_to_num(v, nan=0.5, posinf=1.5, neginf=-1.5) for k, v in values.items()}


def test_a_builder_that_transforms_its_values_falls_back_to_the_ordinary_path():
    """A template can only copy numbers: a builder that scales them is refused (None)."""
    def scaled(values, ns):
        return messages.labelled_array(2.0 * values['data'])

    data = np.array([1.0, 2.0, 3.0])
    assert cdr_template.probe(scaled, {'data': data}, 0, stamped=False) is None
    cache = cdr_template.TemplateCache()
    for k in range(3):
        out = cache.serialize('x', scaled, {'data': data + k}, 0, stamped=False)
        assert deserialize_message(out, Float64MultiArray).data.tolist() == (
            2.0 * (data + k)).tolist()
    assert (cache.built, cache.filled) == (3, 0)


def test_a_new_shape_makes_a_new_template():
    """Four modes, then six (a re-made basis), then four again: each read back right."""
    def build(values, ns):
        return messages.labelled_array(values['data'])

    cache = cdr_template.TemplateCache()
    for n in (4, 6, 4, 0):
        data = np.arange(n, dtype=float) * math.pi
        out = cache.serialize('amplitudes', build, {'data': data}, 0, stamped=False)
        msg = deserialize_message(out, Float64MultiArray)
        assert msg.data.tolist() == data.tolist()
        assert msg.layout.dim[0].size == n
        assert out[:4] == serialize_message(build({'data': data}, 0))[:4]
    assert cache.built == 0 and cache.filled == 4


class _Publisher:
    def __init__(self, subscribers):
        self.subscribers = subscribers
        self.sent = []

    def get_subscription_count(self):
        return self.subscribers

    def publish(self, data):
        self.sent.append(data)


def test_no_subscriber_and_no_recording_builds_nothing():
    """A sample topic nobody reads is skipped, and its modal amplitudes are not computed."""
    sim = Simulation('case1_2bar_L1_iratio5')
    pubs = {key: _Publisher(0) for key in outputs.STATE_TOPICS}
    pubs['poses'].subscribers = 1
    out = outputs.Outputs(sim, publishers=pubs)
    calls = []
    update = out.modal.update
    out.modal.update = lambda *a: calls.append(1) or update(*a)
    obs = sim.step()
    out.publish_sample(obs, messages.seconds_to_ns(obs.t))
    assert len(pubs['poses'].sent) == 1
    assert len(pubs['markers'].sent) == 1                # latched: built for late joiners
    assert all(not p.sent for key, p in pubs.items() if key not in ('poses', 'markers'))
    assert calls == []
    assert out.skipped['modal_amplitudes'] == 1 and out.skipped['poses'] == 0
    pubs['modal_amplitudes'].subscribers = 1
    out.publish_sample(obs, messages.seconds_to_ns(obs.t))
    assert len(pubs['modal_amplitudes'].sent) == 1 and calls == [1]
    assert not pubs['modal_frequencies'].sent


def test_rigid_pose_is_rigid_chain_without_the_rates():
    """``rigid_pose`` against ``rigid_chain`` at zero rates, to round-off.

    The offsets to 1e-15 of the structure's length, the rotations to 1e-15 (the hinge
    rotation's sin may differ in the last bit).
    """
    for name in ('case1_2bar_L1_iratio5', 'case1_3bar_L2_iratio1'):
        model = Simulation(name).model
        rng = np.random.default_rng(3)
        length = float(np.sum(model.bar_lengths))
        for _ in range(20):
            angles = rng.uniform(-np.pi, np.pi, len(model.hinges))
            zeros = np.zeros_like(angles)
            d, _, _, Q, _, _ = rigid_chain(model, angles, zeros, zeros)
            d1, Q1 = rigid_pose(model, angles)
            np.testing.assert_allclose(d1, d, rtol=0, atol=1e-15 * length)
            np.testing.assert_allclose(Q1, Q, rtol=0, atol=1e-15)
