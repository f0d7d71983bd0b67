"""``sim_node`` after ``colcon build``, resolved as ``ros2 run`` resolves it, in its own process.

The package is built into a temporary workspace (the helpers of ``test_package.py``), the
executable is found through the ament index (``<prefix>/lib/flex_deploy_sim/sim_node``) and
started with ``--ros-args``; a subscriber in this process, on the same private domain, waits
for ``/clock`` and ``~/joint_states`` with a timeout that allows for discovery and for the
first-start compilation of the kernels. SIGINT must end it with exit code 0.
"""

import signal
import subprocess
import time

from domains import domain_id
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from test_package import _ros2_run_resolve, _run_env, colcon_build, PKG

DOMAIN_ID = domain_id(57, 40)       # 57..96: apart from test_node.py's 13..52
# Discovery across processes takes up to 20 s; and the first start of a freshly installed copy
# compiles the numba kernels into its own cache (50 s to 80 s on the project's machine,
# docs/performance.md).
DISCOVERY_TIMEOUT = 300.0


@pytest.fixture(scope='module')
def installed(tmp_path_factory):
    """Build a copy of the package with colcon; return its install prefix."""
    return colcon_build(tmp_path_factory.mktemp('node_ws'))


def test_installed_sim_node_publishes_and_stops_on_sigint(installed, monkeypatch, tmp_path):
    """The ``ros2 run``-resolved executable publishes /clock and joint states; SIGINT: 0."""
    env = _run_env(installed)
    monkeypatch.setenv('AMENT_PREFIX_PATH', env['AMENT_PREFIX_PATH'])
    path = _ros2_run_resolve(PKG, 'sim_node')
    assert path.parent == installed / 'lib' / PKG
    env['ROS_DOMAIN_ID'] = str(DOMAIN_ID)
    params = installed / 'share' / PKG / 'config' / 'sim_node.yaml'
    cmd = [str(path), '--ros-args', '--params-file', str(params),
           '-p', 'real_time_factor:=2.0', '-p', 'publish_period:=0.5',
           '-p', 'scenario_overrides:=[bars.0.elements=1,bars.1.elements=1,solver.dt=0.5]']

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    executor = SingleThreadedExecutor(context=ctx)
    node = rclpy.create_node('process_probe', context=ctx)
    executor.add_node(node)
    clocks, joints = [], []
    node.create_subscription(Clock, '/clock', clocks.append, QoSProfile(depth=100))
    node.create_subscription(JointState, '/sim_node/joint_states', joints.append,
                             QoSProfile(depth=100))
    proc = subprocess.Popen(cmd, env=env, cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + DISCOVERY_TIMEOUT
        while not (clocks and joints) and proc.poll() is None:
            assert time.monotonic() < deadline, 'no /clock and joint states in time'
            executor.spin_once(timeout_sec=0.1)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    assert proc.returncode == 0, out + err
    assert list(joints[0].name) == ['bar2_hinge']
    stamps = [c.clock.sec * 10**9 + c.clock.nanosec for c in clocks]
    assert stamps == sorted(stamps)
    assert 'scenario case1_2bar_L1_iratio5 (elastic, dt = 0.5 s)' in err   # overrides applied
