"""``sim_node``'s recording against other writers and a removed file (in process).

A path another recorder is writing to is refused at start-up, naming the path and the
holder, and the other file is left untouched. A recording whose folder is removed during
the run turns the status to WARN ("recording: file removed at t = ... s") within one
diagnostics period, and the simulation goes on. ``replay_commands`` refuses a recording of
another scenario (naming both, and the settings that differ) and an empty file.

The scenario is Case 1 cut down to one element per bar and ``dt = 0.5 s``.
"""

import os
import shutil

from domains import domain_id
import pytest
from rclpy.parameter import Parameter
from ros_harness import last_status, RosEnv

from flex_deploy_sim.errors import RecordingError
from flex_deploy_sim.recording.recorder import McapRecorder
from flex_deploy_sim.ros.node_parameters import NodeConfigError
from flex_deploy_sim.ros.sim_node import SimNode

# Domains 200..229 (test_replay takes 100..199, the other node tests below 100).
DOMAIN_ID = domain_id(200, 30)
TIMEOUT = 60.0
SMALL = ['bars[0].elements=1', 'bars[1].elements=1', 'solver.dt=0.5']


class Ros(RosEnv):
    """A private context and executor for sim nodes."""

    def __init__(self):
        super().__init__(DOMAIN_ID, TIMEOUT)

    def sim_node(self, **params):
        params.setdefault('real_time_factor', 20.0)
        params.setdefault('publish_period', 0.5)
        params.setdefault('scenario_overrides', list(SMALL))
        return self.add(SimNode(context=self.ctx, parameter_overrides=[
            Parameter(name, value=value) for name, value in params.items()]))


@pytest.fixture
def ros():
    env = Ros()
    yield env           # torn down whether the test passed or not
    env.close()


def test_a_path_being_recorded_to_is_refused_with_record_overwrite(ros, tmp_path):
    path = tmp_path / 'busy.mcap'
    with McapRecorder(path, overwrite=True, flush_period=0) as other:
        other.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        other.flush()
        before = path.read_bytes()
        with pytest.raises(RecordingError) as info:
            ros.sim_node(record_path=str(path), record_overwrite=True)
        assert str(path) in str(info.value)
        assert f'this process (pid {os.getpid()}) is recording to it' in str(info.value)
        assert path.read_bytes() == before
    assert other.error is None


def test_a_removed_recording_is_a_warning_and_the_run_goes_on(ros, tmp_path):
    folder = tmp_path / 'runs'
    path = folder / 'run.mcap'
    node = ros.sim_node(record_path=str(path), diagnostics_period=0.2, real_time_factor=5.0)
    ros.spin_until(lambda: node.sim.t >= 2.0 and 'diagnostics' in node.outputs.last)
    level, message, values = last_status(node)
    assert 'recording' not in message and values['recording'] == 'on', message
    assert values['world frame'] == 'world = N (inertial)'
    shutil.rmtree(folder)
    t_removed = node.sim.t
    ros.spin_until(lambda: 'recording: file' in last_status(node)[1])
    level, message, _ = last_status(node)
    assert level == 'warn'
    assert message.startswith('recording: file removed at t = ')
    found_s = float(message.split('t = ')[1].split(' s')[0])
    assert t_removed <= found_s <= t_removed + 0.2 * node.cfg['real_time_factor'] + 0.5
    assert str(path) in message
    ros.spin_until(lambda: node.sim.t >= found_s + 2.0)          # the simulation goes on
    assert node.failure is None and node.outputs.recording_error is None
    assert last_status(node)[:2] == ('warn', message)
    assert not path.exists()


def _recording_of(path, scenario, overrides):
    """Write a command-less recording whose metadata is that of ``scenario`` + overrides."""
    from flex_deploy_sim.ros.outputs import recording_metadata
    from flex_deploy_sim.simulation import Simulation
    with McapRecorder(path, metadata=recording_metadata(Simulation(scenario, overrides), {})):
        pass
    return str(path)


def test_replay_commands_of_another_scenario_is_refused_naming_both(ros, tmp_path):
    other = _recording_of(tmp_path / 'other.mcap', 'part1_hub_beam', ['model=rigid'])
    with pytest.raises(NodeConfigError) as info:
        ros.sim_node(replay_commands=other)
    text = str(info.value)
    assert other in text and "'part1_hub_beam'" in text and "'case1_2bar_L1_iratio5'" in text
    settings = _recording_of(tmp_path / 'dt.mcap', 'case1_2bar_L1_iratio5',
                             SMALL + ['solver.dt=0.25'])
    with pytest.raises(NodeConfigError, match=r'solver\.dt: 0\.25 recorded, 0\.5 here'):
        ros.sim_node(replay_commands=settings)
    same = _recording_of(tmp_path / 'same.mcap', 'case1_2bar_L1_iratio5', SMALL)
    node = ros.sim_node(replay_commands=same)
    assert len(node.replay) == 0


def test_replay_commands_of_a_damaged_file_is_refused(ros, tmp_path):
    path = tmp_path / 'empty.mcap'
    path.write_bytes(b'')
    with pytest.raises(NodeConfigError, match='empty'):
        ros.sim_node(replay_commands=str(path))
