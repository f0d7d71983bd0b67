"""``sim_node`` on a reduced-basis scenario: its modal topics and diagnostics (issue 10).

With a ``reduced:`` block (``Simulation.reduced``) the node publishes the integrator's
coordinates on ``~/modal/amplitudes`` (one dimension ``reduced``, size = stride = n), an
empty array on ``~/modal/frequencies`` (dimension ``mode``, size 0, as for a rigid model),
and the diagnostic key-values ``reduced basis`` and ``reduced coordinates``; it never
computes modes (``outputs.compute_modes`` / ``modal_amplitudes``). The node's side is
checked with a stand-in (``DressedAsReduced``: the full model steps, and the façade reports
three made-up coordinates), so these tests do not depend on a reduced integrator's physics;
the same checks then run against the projected integrator (``reduced.method: projected``),
skipped while it cannot be imported. A private context and domain per test, as in
``test_node.py``; the pumping waits on conditions with a generous deadline.
"""


from domains import domain_id
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from ros_harness import RosEnv

from flex_deploy_sim.ros import messages
from flex_deploy_sim.ros import outputs
from flex_deploy_sim.ros import sim_node
from flex_deploy_sim.simulation import Simulation

# Domains 200..231 belong to this module (test_node 13..52, test_node_process 57..96,
# test_replay 100..199).
DOMAIN_ID = domain_id(200, 32)
SCENARIO = 'case1_2bar_L1_iratio5'
SMALL = ['bars[0].elements=1', 'bars[1].elements=1', 'solver.dt=0.5', 'duration=30']
DT = 0.5
TIMEOUT = 60.0          # deadline of every wait [wall s]
FAST = 20.0             # real-time factor of the runs
MODAL_KEYS = ('modal_amplitudes', 'modal_frequencies', 'odometry', 'diagnostics')


class DressedAsReduced(Simulation):
    """The full model stepping, seen by the node as a reduced-basis run of 3 coordinates.

    Coordinates: ``(t [s], hub angle [rad], step index)`` of the current state, so that a
    published array names the sample it belongs to.
    """

    DESCRIPTION = 'stand-in basis: (t, hub angle, step index)'
    reduced = True

    def reduced_coordinates(self):
        """Return ``(t, hub_angle, step_index)`` of the current state, shape (3,)."""
        s = self.state
        return np.array([s.t, s.hub_angle, float(s.step_index)])

    def basis_description(self):
        """Return the stand-in's description."""
        return self.DESCRIPTION


@pytest.fixture
def mode_calls(monkeypatch):
    """Count the calls of the mode computations the node's outputs make (real ones run)."""
    calls = {'compute_modes': 0, 'modal_amplitudes': 0}
    for name in calls:
        real = getattr(outputs, name)

        def counted(*args, _real=real, _name=name, **kwargs):
            calls[_name] += 1
            return _real(*args, **kwargs)

        monkeypatch.setattr(outputs, name, counted)
    return calls


class Ros(RosEnv):
    """A private context and executor; a probe node subscribed to the modal topics."""

    def __init__(self):
        super().__init__(DOMAIN_ID, TIMEOUT)
        self.probe = rclpy.create_node('reduced_probe', context=self.ctx)
        self.received = {key: [] for key in MODAL_KEYS}
        names = outputs.topic_names()
        for key in MODAL_KEYS:
            self.probe.create_subscription(
                sim_node.message_class(outputs.topic_type(key)), names[key],
                lambda msg, key=key: self.received[key].append(msg), QoSProfile(depth=1000))
        self.add(self.probe)

    def run(self, scenario, overrides, **params):
        """Start a ``SimNode``, pump until its duration and its last sample arrived."""
        params.setdefault('real_time_factor', FAST)
        params.update(scenario=scenario, scenario_overrides=list(overrides))
        node = self.add(sim_node.SimNode(context=self.ctx, parameter_overrides=[
            Parameter(name, value=value) for name, value in params.items()]))
        self.spin_until(lambda: node.done)
        end = node.clock_ns()
        self.spin_until(lambda: self.received['odometry'] and messages.stamp_to_ns(
            self.received['odometry'][-1].header.stamp) >= end
            and len(self.received['modal_amplitudes']) == len(self.received['odometry'])
            # The end's sample and the end of the run each publish a status stamped `end`.
            and sum(messages.stamp_to_ns(m.header.stamp) == end
                    for m in self.received['diagnostics']) >= 2)
        return node


@pytest.fixture
def ros():
    env = Ros()
    try:
        yield env
    finally:
        env.close()


def _layout(msg):
    return [(d.label, d.size, d.stride) for d in msg.layout.dim], msg.layout.data_offset


def _diagnostic_values(msg):
    return {kv.key: kv.value for kv in msg.status[0].values}


def _projected_or_skip():
    """Return the projected-integrator Simulation of part1_hub_beam, or skip the test."""
    try:
        return Simulation('part1_hub_beam', ['reduced.method=projected'])
    except ImportError as exc:          # ModuleNotFoundError included
        if (exc.name or '').startswith('flex_deploy_sim.reduced'):
            pytest.skip(f'reduced.method: projected is not importable yet ({exc})')
        raise


def test_full_model_publishes_modes_and_no_reduced_keys(ros, mode_calls):
    """The control: the full model computes its modes (so the counters see the calls)."""
    node = ros.run(SCENARIO, SMALL, duration=2.0, publish_period=DT)
    assert mode_calls['compute_modes'] >= 1
    assert mode_calls['modal_amplitudes'] == len(ros.received['modal_amplitudes']) == 5
    amplitudes, frequencies = (ros.received[k][-1] for k in MODAL_KEYS[:2])
    n = node.cfg['modal.n_modes']
    assert _layout(amplitudes) == ([('mode', n, n)], 0)
    assert _layout(frequencies) == ([('mode', n, n)], 0) and min(frequencies.data) > 0.0
    values = _diagnostic_values(ros.received['diagnostics'][-1])
    assert 'reduced basis' not in values and 'reduced coordinates' not in values
    assert int(values['modal recomputations']) == mode_calls['compute_modes']


def test_reduced_run_publishes_its_coordinates_and_no_modes(ros, mode_calls, monkeypatch):
    """Stand-in: every sample's amplitudes are the coordinates of that sample's state.

    Each ``~/modal/amplitudes`` message carries ``(t, hub angle, step index)`` of the state
    its odometry shows (t equal to the stamp to 1e-12 s, the hub angle to the odometry yaw
    to 1e-9 rad: the quaternion's round-off), with the ``reduced`` layout; frequencies are
    empty; the diagnostics name the basis and the count; no mode is ever computed.
    """
    monkeypatch.setattr(sim_node, 'Simulation', DressedAsReduced)
    node = ros.run(SCENARIO, SMALL, duration=5.0, publish_period=DT)
    assert isinstance(node.sim, DressedAsReduced)
    assert mode_calls == {'compute_modes': 0, 'modal_amplitudes': 0}
    r = ros.received
    assert len(r['modal_amplitudes']) == len(r['odometry']) == 11     # t = 0, 0.5, ..., 5
    for amp, odom in zip(r['modal_amplitudes'], r['odometry']):
        assert _layout(amp) == ([('reduced', 3, 3)], 0)
        t = messages.stamp_to_ns(odom.header.stamp) * 1e-9
        q = odom.pose.pose.orientation
        yaw = 2.0 * np.arctan2(q.z, q.w)
        assert amp.data[0] == pytest.approx(t, abs=1e-12)
        assert amp.data[1] == pytest.approx(yaw, abs=1e-9)
        assert amp.data[2] == round(t / DT)
    # The hub turned far more than the yaw tolerance (measured 3.3e-5 rad by t = 5 s).
    assert abs(r['modal_amplitudes'][-1].data[1]) > 1e-5
    for freq in r['modal_frequencies']:
        assert list(freq.data) == [] and _layout(freq) == ([('mode', 0, 0)], 0)
    values = _diagnostic_values(r['diagnostics'][-1])
    assert values['reduced basis'] == DressedAsReduced.DESCRIPTION
    assert values['reduced coordinates'] == '3'
    assert values['modal recomputations'] == '0'


def test_reduced_keys_in_a_recorded_diagnostic_without_ros_graph(mode_calls):
    """The batch path (``Outputs`` without publishers) gives the same topics and keys."""
    sim = DressedAsReduced(SCENARIO, SMALL)
    sim.advance()
    out = outputs.Outputs(sim)
    out.publish_sample(sim.observe(), 0)
    data = out.publish_diagnostics(0, 'ok', 'batch run', [])
    amp = deserialize_message(out.last['modal_amplitudes'][1],
                              sim_node.message_class(outputs.topic_type('modal_amplitudes')))
    assert list(amp.data) == [DT, sim.state.hub_angle, 1.0]
    diag = deserialize_message(data, sim_node.message_class(outputs.topic_type('diagnostics')))
    keys = [kv.key for kv in diag.status[0].values]
    assert keys == ['reduced basis', 'reduced coordinates', 'recording']
    assert mode_calls == {'compute_modes': 0, 'modal_amplitudes': 0}


def test_projected_integrator_on_the_modal_topics(ros, mode_calls):
    """The real projected integrator (part1_hub_beam): the same layout, keys, no modes.

    The last published amplitudes equal ``sim.reduced_coordinates()`` of the final state
    exactly (the node stops there), and the diagnostics carry ``sim.basis_description()``.
    """
    n = _projected_or_skip().reduced_coordinates().size
    node = ros.run('part1_hub_beam', ['reduced.method=projected'], duration=0.5,
                   publish_period=0.1)
    assert node.sim.reduced
    assert mode_calls == {'compute_modes': 0, 'modal_amplitudes': 0}
    r = ros.received
    assert len(r['modal_amplitudes']) == len(r['odometry']) == 6
    for amp in r['modal_amplitudes']:
        assert _layout(amp) == ([('reduced', n, n)], 0)
    final = node.sim.reduced_coordinates()
    assert list(r['modal_amplitudes'][-1].data) == final.tolist()
    assert np.abs(final).max() > 0.0
    assert all(list(f.data) == [] for f in r['modal_frequencies'])
    values = _diagnostic_values(r['diagnostics'][-1])
    assert values['reduced basis'] == node.sim.basis_description()
    assert values['reduced coordinates'] == str(n)


def test_strain_model_on_the_modal_topics(ros, mode_calls):
    """The strain model (part1_hub_beam, its default basis): 12 strain coordinates.

    The same layout and keys as the projected integrator; the last amplitudes are the final
    state's ``reduced_coordinates()`` exactly; the diagnostics describe the strain modes.
    """
    node = ros.run('part1_hub_beam', ['reduced.method=strain', 'solver.dt=0.005'],
                   duration=0.5, publish_period=0.1)
    assert node.sim.reduced
    assert mode_calls == {'compute_modes': 0, 'modal_amplitudes': 0}
    r = ros.received
    assert len(r['modal_amplitudes']) == len(r['odometry']) == 6
    for amp in r['modal_amplitudes']:
        assert _layout(amp) == ([('reduced', 12, 12)], 0)
    final = node.sim.reduced_coordinates()
    assert list(r['modal_amplitudes'][-1].data) == final.tolist()
    assert np.abs(final).max() > 0.0
    values = _diagnostic_values(r['diagnostics'][-1])
    assert values['reduced basis'] == node.sim.basis_description()
    assert 'strain coordinates' in values['reduced basis']
    assert values['reduced coordinates'] == '12'
