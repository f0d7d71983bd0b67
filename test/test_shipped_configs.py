"""The shipped RViz configuration and launch file name only what exists.

``rviz/flex_deploy_sim.rviz`` must parse as YAML, its fixed frame must be the node's default
world frame (``frame_id``), and every display's topic must be a topic the node publishes
(``ros.outputs.STATE_TOPICS``, resolved for the default node name) with the message type
the display class draws. ``launch/flex_deploy_sim.launch.py`` cannot run here (no
``launch`` wheel): its syntax tree is read instead. Every ``Node`` it starts of this
package must be a console script of ``setup.py``, every parameter it sets a parameter of
that executable, every launch configuration it reads a declared argument, and the files it
names must be installed (setup.py's data files; ``test_package.py`` checks the install).
"""

import ast
from pathlib import Path

import yaml

from flex_deploy_sim.ros import attitude_hold, outputs
from flex_deploy_sim.ros.node_parameters import SPECS

ROOT = Path(__file__).resolve().parent.parent
RVIZ = ROOT / 'rviz' / 'flex_deploy_sim.rviz'
LAUNCH = ROOT / 'launch' / 'flex_deploy_sim.launch.py'
#: RViz 2 display classes and the message type each one subscribes to.
DISPLAY_TYPES = {'rviz_default_plugins/MarkerArray': 'visualization_msgs/msg/MarkerArray',
                 'rviz_default_plugins/Odometry': 'nav_msgs/msg/Odometry',
                 'rviz_default_plugins/PoseArray': 'geometry_msgs/msg/PoseArray'}


def test_rviz_config_shows_the_nodes_topics_in_its_world_frame():
    config = yaml.safe_load(RVIZ.read_text())
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == SPECS['frame_id'].default == 'world'
    published = {outputs.resolve_name(name): msg_type
                 for name, msg_type in outputs.STATE_TOPICS.values()}
    shown = {}
    for display in manager['Displays']:
        if 'Topic' not in display:            # the grid, and TF (which reads /tf itself)
            assert display['Class'] in ('rviz_default_plugins/Grid', 'rviz_default_plugins/TF')
            continue
        topic = display['Topic']['Value']
        assert topic in published, f'{topic}: not a topic of sim_node'
        assert DISPLAY_TYPES[display['Class']] == published[topic], display['Name']
        shown[display['Class']] = topic
        latched = topic.rsplit('/', 1)[-1] in outputs.LATCHED
        assert display['Topic']['Durability Policy'] == (
            'Transient Local' if latched else 'Volatile'), topic
    assert set(shown) == set(DISPLAY_TYPES)


def _calls(tree, name):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, 'id', getattr(n.func, 'attr', None)) == name]


def _keywords(call):
    return {k.arg: k.value for k in call.keywords}


def test_launch_file_starts_existing_executables_with_their_parameters():
    tree = ast.parse(LAUNCH.read_text())
    setup = (ROOT / 'setup.py').read_text()
    declared = {ast.literal_eval(c.args[0]) for c in _calls(tree, 'DeclareLaunchArgument')}
    read = {ast.literal_eval(c.args[0]) for c in _calls(tree, 'LaunchConfiguration')}
    assert read <= declared and declared == {'scenario', 'hold', 'rviz'}
    parameters = {'sim_node': set(SPECS),
                  'attitude_hold': set(attitude_hold.PARAMETERS) | {'use_sim_time'}}
    started = set()
    for node in _calls(tree, 'Node'):
        kw = _keywords(node)
        package, executable = (ast.literal_eval(kw[k]) for k in ('package', 'executable'))
        if package != 'flex_deploy_sim':
            assert (package, executable) == ('rviz2', 'rviz2')
            continue
        assert f"'{executable} = flex_deploy_sim." in setup, executable
        started.add(executable)
        for entry in kw['parameters'].elts:
            if isinstance(entry, ast.Dict):
                names = {ast.literal_eval(k) for k in entry.keys}
                assert names <= parameters[executable], names - parameters[executable]
    assert started == {'sim_node', 'attitude_hold'}
    # The files it names are installed: share/<pkg>/config/sim_node.yaml and rviz/*.rviz.
    joins = [[ast.literal_eval(a) for a in c.args[1:]] for c in _calls(tree, 'join')]
    assert ['config', 'sim_node.yaml'] in joins and ['rviz', RVIZ.name] in joins
    assert (ROOT / 'config' / 'sim_node.yaml').is_file()
    assert "_files('rviz/*.rviz')" in setup and "_files('launch/*.launch.py')" in setup
