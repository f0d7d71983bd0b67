"""The node on trees of bars: every hinge and bar published, commands by name, re-simulation.

Launch-free node tests (test_node.py's harness) on the bundled trees: ``joint_states``
carries every hinge, ``bars/poses`` every bar node, the markers draw one strip per bar; a
command addressed to one hinge by name moves that hinge only; the hub angle equals the
batch command's; a recorded run with a command re-simulates to the same hub angles
(1e-12 rad).
"""


from domains import domain_id
import numpy as np
import pytest
from ros_harness import RosEnv
import test_node as tn

from flex_deploy_sim.recording.recorder import read_messages
from flex_deploy_sim.ros import outputs
from flex_deploy_sim.studies import batch

DOMAIN_ID = domain_id(10, 3)         # 10..12: apart from the other node tests' domains
BOOMS = ['duration=10'] + [f'bars[{k}].elements=1' for k in range(8)] + ['solver.dt=0.5']
WINGS = ['duration=20'] + [f'bars[{k}].elements=1' for k in range(4)] + ['solver.dt=0.5']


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


def test_every_hinge_and_bar_of_four_booms_is_published(ros, tmp_path):
    """joint_states: 4 hinges; poses: 8 bars x 3 nodes; 8 strips; hub angle = batch CSV."""
    probe = ros.probe()
    node = ros.sim_node(BOOMS, scenario='four_booms', duration=10.0)
    tn._run_to_end(ros, node, probe)
    r = probe.received
    js = r['joint_states'][-1]
    names = [f'boom{k}_tip_hinge' for k in range(1, 5)]
    assert list(js.name) == names
    assert len(js.position) == len(js.velocity) == len(js.effort) == 4
    assert len(r['poses'][-1].poses) == 24
    marks = r['markers'][-1].markers
    assert [m.type for m in marks] == [marks[0].CUBE] + [marks[0].LINE_STRIP] * 8
    # Each boom's strip starts at the hub centre (the clamps).
    for m in marks[1::2]:
        assert np.hypot(m.points[0].x, m.points[0].y) < 1e-9
    csv_path = tmp_path / 'booms.csv'
    batch.run_batch('four_booms', BOOMS, csv_path=str(csv_path), quiet=True)
    data = np.genfromtxt(csv_path, delimiter=',', names=True)
    yaw = np.unwrap([tn._yaw(m.pose.pose.orientation) for m in r['odometry']])
    assert np.abs(data['hub_angle']).max() > 1e-3
    np.testing.assert_allclose(yaw, data['hub_angle'], rtol=0, atol=1e-9)
    assert 'hinge_4' in data.dtype.names and 'tip_deflection_boom4_tip' in data.dtype.names


def test_a_command_by_name_moves_that_hinge_only(ros):
    """A target for boom3's hinge: it moves, the other three hold their angle."""
    probe = ros.probe()
    node = ros.sim_node(BOOMS, scenario='four_booms', auto_deploy=False, duration=10.0)
    ros.spin_until(lambda: probe.publishers['targets'].get_subscription_count() > 0)
    probe.publishers['targets'].publish(tn._targets(['boom3_tip_hinge'], [0.3]))
    ros.spin_until(lambda: node.accepted['targets'] == 1)
    tn._run_to_end(ros, node, probe)
    js = probe.received['joint_states'][-1]
    assert js.position[2] > 0.05
    assert list(js.position[:2]) == [0.0, 0.0] and js.position[3] == 0.0


def test_a_tree_run_records_and_re_simulates(ros, tmp_path):
    """wings_late with a command to wing B: recorded, re-simulated hub angles to 1e-12."""
    first = tmp_path / 'live.mcap'
    probe = ros.probe()
    node = ros.sim_node(WINGS, scenario='wings_late', auto_deploy=False, duration=20.0,
                        record_path=str(first), default_max_rate=0.3, max_accel=0.5)
    ros.spin_until(lambda: probe.publishers['targets'].get_subscription_count() > 0)
    ros.spin_until(lambda: node.sim.t >= 2.0)
    probe.publishers['targets'].publish(tn._targets(['bar4_hinge'], [0.8]))
    ros.spin_until(lambda: node.accepted['targets'] == 1)
    ros.spin_until(lambda: node.done)
    assert node.close()
    ros.destroy(node)
    second = tmp_path / 'resim.mcap'
    resim = ros.sim_node(WINGS, scenario='wings_late', auto_deploy=False, duration=20.0,
                         record_path=str(second), replay_commands=str(first),
                         real_time_factor=0.0, default_max_rate=0.3, max_accel=0.5)
    ros.spin_until(lambda: resim.done)
    assert resim.close()
    live, again = tn._hub_angles(first), tn._hub_angles(second)
    assert sorted(live) == sorted(again) and len(live) == 41
    assert max(abs(v) for v in live.values()) > 1e-3     # wing B alone turned the hub
    for stamp, angle in live.items():
        assert abs(again[stamp] - angle) <= 1e-12
    topic = outputs.topic_names()['joint_states']
    assert sum(1 for _ in read_messages(second, topics=[topic])) == 41


def test_the_hub_marker_scales_with_the_longest_arm():
    """Hub cube 0.1 x reach: a chain's total length; four booms' one arm (129.316 m)."""
    from flex_deploy_sim.ros.outputs import Outputs
    from flex_deploy_sim.simulation import Simulation
    chain = Outputs(Simulation('case1_3bar_L1_iratio5'))
    assert chain.hub_size == 0.1 * float(np.sum(chain.sim.model.bar_lengths))
    booms = Outputs(Simulation('four_booms'))
    assert abs(booms.hub_size - 0.1 * 129.316) < 1e-12
    assert abs(booms.line_width - 0.005 * 129.316) < 1e-12
    mast = Outputs(Simulation('mast_array'))
    assert abs(mast.hub_size - 0.1 * (20.0 + 40.0 + 40.0)) < 1e-12
