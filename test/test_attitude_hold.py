"""The closed loop through ROS: ``attitude_hold`` holds the hub of a running ``sim_node``.

Both nodes run in one executor on a private context (launch-free). The simulator steps in
lockstep (``wrench_lockstep``): after each sample it waits for the wrench that answers it,
so the loop has exactly one sample of delay and the run is deterministic. The checks:

- the hub's excursion during the default deployment is at least 10 times smaller with the
  controller than without it (the open-loop run is the batch façade on the same scenario);
- the loop through DDS equals the batch closed loop of ``study hold`` (same law, same delay)
  to round-off: the node adds nothing and loses nothing;
- the delay: every wrench is applied at the clock of the sample it answers (its header
  stamp), so it acts over the next step: one sample;
- the recorded wrenches re-simulate the run (``replay_commands``, no controller): the hub
  angle of every sample to 1e-9 rad.
"""

import math

from domains import domain_id
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from ros_harness import RosEnv

from flex_deploy_sim.recording.recorder import read_messages
from flex_deploy_sim.ros import attitude_hold
from flex_deploy_sim.ros import sim_node
from flex_deploy_sim.ros.attitude_hold import AttitudeHold
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies import hold

DOMAIN_ID = domain_id(0, 3)            # 0..2: apart from the other node tests' domains
QUICK = ['bars.0.elements=2', 'bars.1.elements=2', 'solver.dt=0.2']
DT = 0.2
TIMEOUT = 240.0


def _sim_params(**params):
    base = dict(scenario=hold.SCENARIO, scenario_overrides=QUICK, real_time_factor=0.0,
                publish_period=DT, duration=200.0, exit_on_failure=False)
    base.update(params)
    return [Parameter(name, value=value) for name, value in base.items()]


@pytest.fixture
def ros():
    env = RosEnv(DOMAIN_ID, TIMEOUT)
    try:
        yield env
    finally:
        env.close()


def _odometry_angles(path):
    """Return ``{stamp ns: hub yaw [rad]}`` of the recorded hub odometry."""
    out = {}
    for topic, _, log_ns, data, _ in read_messages(path):
        if topic.endswith('/hub/odometry'):
            q = deserialize_message(data, Odometry).pose.pose.orientation
            out[log_ns] = 2.0 * math.atan2(q.z, q.w)
    return out


def _wrenches(path):
    """Return ``[(log ns, stamp ns, torque z)]`` of the recorded hub wrenches."""
    from geometry_msgs.msg import WrenchStamped
    out = []
    for topic, _, log_ns, data, _ in read_messages(path):
        if topic.endswith('/hub/wrench'):
            msg = deserialize_message(data, WrenchStamped)
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            out.append((log_ns, stamp, msg.wrench.torque.z))
    return out


def test_the_controller_holds_the_hub_and_the_recording_resimulates_it(ros, tmp_path):
    """Held 10x better than open loop, equal to the batch loop, one sample late, replayable."""
    run = tmp_path / 'held.mcap'
    sim = ros.add(sim_node.SimNode(context=ros.ctx, parameter_overrides=_sim_params(
        wrench_lockstep=True, lockstep_timeout=30.0, record_path=str(run))))
    ctrl = ros.add(attitude_hold.make_node(ros.ctx, parameter_overrides=[
        Parameter('use_sim_time', value=True)]))
    ros.spin_until(lambda: sim.done)
    held = sim.sim.observe()
    assert sim.lockstep_timeouts == 0
    assert sim.commands.rejected['wrench'] == 0
    ros.destroy(sim)                                   # finishes the recording
    angles = _odometry_angles(run)
    assert len(angles) == 1001
    peak_held = max(abs(a) for a in angles.values())

    # Open loop (the façade, same scenario): the controller's excursion is 10x smaller.
    free = Simulation(hold.SCENARIO, QUICK)
    peak_open = 0.0
    while not free.finished:
        peak_open = max(peak_open, abs(free.step().hub_angle))
    assert peak_open > 0.3
    assert peak_held * 10.0 < peak_open

    # The loop through DDS is the batch loop of `study hold` (same law, same delay).
    batch = hold.run(hold.SCENARIO, QUICK, AttitudeHold(hold.KP, hold.KD))
    node_angles = np.array([angles[k] for k in sorted(angles)])
    np.testing.assert_allclose(node_angles, batch['hub_angle'], rtol=0, atol=1e-9)

    # One sample of delay: each wrench applied at the clock of the sample it answers.
    wrenches = _wrenches(run)
    assert len(wrenches) >= 1000 and ctrl.samples >= 1000
    assert all(log_ns == stamp for log_ns, stamp, _ in wrenches)

    # Re-simulation from the recorded wrenches, no controller: every sample to 1e-9 rad.
    resim_path = tmp_path / 'resim.mcap'
    ros.destroy(ctrl)
    resim = ros.add(sim_node.SimNode(context=ros.ctx, parameter_overrides=_sim_params(
        replay_commands=str(run), record_path=str(resim_path))))
    ros.spin_until(lambda: resim.done)
    assert abs(resim.sim.observe().hub_angle - held.hub_angle) < 1e-9
    ros.destroy(resim)
    again = _odometry_angles(resim_path)
    assert sorted(again) == sorted(angles)
    assert max(abs(again[k] - angles[k]) for k in angles) < 1e-9


def test_bad_wrenches_are_rejected_with_the_reason_and_change_nothing(ros):
    """NaN, infinite and unknown-frame wrenches: rejected, counted, the held one stays."""
    from geometry_msgs.msg import WrenchStamped
    sim = ros.add(sim_node.SimNode(context=ros.ctx, parameter_overrides=_sim_params(
        duration=0.0, real_time_factor=1.0)))
    good = WrenchStamped()
    good.header.frame_id = 'hub'
    good.wrench.torque.z = 100.0
    assert sim.handle_command('wrench', good, b'')
    held = sim.sim.inputs.hub_wrench
    assert held.frame == 'B' and held.torque == (0.0, 0.0, 100.0)
    cases = {'nan': ('hub', 'force.y', float('nan'), 'wrench.force.y = nan'),
             'inf': ('world', 'torque.x', float('inf'), 'wrench.torque.x = inf'),
             'frame': ('map', 'torque.z', 1.0,
                       "'map' is neither the hub frame 'hub' nor the world frame 'world'"),
             # Past the scenario loads' range (1e12): the solver would only fail on it.
             'huge': ('hub', 'torque.z', 1e300,
                      'wrench.torque.z = 1e+300 N m is outside [-1e+12, 1e+12] N m')}
    for frame_id, field, value, reason in cases.values():
        bad = WrenchStamped()
        bad.header.frame_id = frame_id
        part, axis = field.split('.')
        setattr(getattr(bad.wrench, part), axis, value)
        assert not sim.handle_command('wrench', bad, b'')
        assert reason in sim.commands.last_rejection
        assert sim.sim.inputs.hub_wrench is held
    assert sim.commands.rejected['wrench'] == 4
    world = WrenchStamped()
    world.header.frame_id = 'world'
    world.wrench.force.x = 5.0
    assert sim.handle_command('wrench', world, b'')
    assert sim.sim.inputs.hub_wrench.frame == 'N'


def test_a_wrench_older_than_the_timeout_drops_to_zero_with_a_warning(ros):
    """wrench_timeout (sim s): the held wrench drops to zero after it, WARN in the status."""
    from geometry_msgs.msg import WrenchStamped
    sim = ros.add(sim_node.SimNode(context=ros.ctx, parameter_overrides=_sim_params(
        duration=3.0, wrench_timeout=1.0)))
    msg = WrenchStamped()
    msg.header.frame_id = 'hub'
    msg.wrench.torque.z = 50.0
    sim.handle_command('wrench', msg, b'')
    h0 = sim.sim.observe().angular_momentum_N[2]
    ros.spin_until(lambda: sim.done)
    assert sim.sim.inputs.hub_wrench is None
    assert sim.wrench.timeouts == 1 and sim.wrench.timed_out
    assert sim.wrench.expired_ns == 1_000_000_000       # held over exactly 1 s
    # Its impulse, and no more: the momentum balance (as test_hub_wrench) to 1e-9.
    h1 = sim.sim.observe().angular_momentum_N[2]
    assert h1 - h0 == pytest.approx(50.0 * 1.0, rel=1e-9)
    warn, text = sim.wrench.status()
    assert warn and 'timed out after 1 s' in text


def test_the_strain_model_refuses_a_torque_off_its_plane_and_keeps_the_held_one(ros):
    """A planar model's node: a torque about x is rejected with the reason; z is held."""
    from geometry_msgs.msg import WrenchStamped
    sim = ros.add(sim_node.SimNode(context=ros.ctx, parameter_overrides=[
        Parameter('scenario', value='part1_hub_beam'),
        Parameter('scenario_overrides', value=['reduced.method=strain', 'loads=[]']),
        Parameter('real_time_factor', value=1.0), Parameter('duration', value=0.0)]))
    good = WrenchStamped()
    good.header.frame_id = 'hub'
    good.wrench.torque.z = 100.0
    assert sim.handle_command('wrench', good, b'')
    held = sim.sim.inputs.hub_wrench
    bad = WrenchStamped()
    bad.header.frame_id = 'hub'
    bad.wrench.torque.x = 10.0
    assert not sim.handle_command('wrench', bad, b'')
    assert 'stays in the plane normal to the hub axis' in sim.commands.last_rejection
    assert sim.sim.inputs.hub_wrench is held
