"""What the launch-free node tests share: a private ROS context and executor, pumped.

``RosEnv(domain_id)`` initialises its own ``rclpy.Context`` on that domain (each test module
takes its own, so that modules do not hear each other), keeps the nodes it is given, pumps
the executor until a condition holds or a deadline passes, and shuts everything down.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message

LEVEL_NAMES = {DiagnosticStatus.OK: 'ok', DiagnosticStatus.WARN: 'warn',
               DiagnosticStatus.ERROR: 'error', DiagnosticStatus.STALE: 'stale'}


def last_status(node):
    """Return ``(level name, message, {key: value})`` of a SimNode's last diagnostic status."""
    _, data = node.outputs.last['diagnostics']
    status = deserialize_message(data, DiagnosticArray).status[0]
    return LEVEL_NAMES[status.level], status.message, {kv.key: kv.value for kv in status.values}


class RosEnv:
    """A private context and executor, and the nodes added to it."""

    def __init__(self, domain_id, timeout):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.nodes = []
        self.timeout = timeout

    def add(self, node, spin=True):
        """Keep ``node`` (destroyed on ``close``); add it to the executor unless ``spin``."""
        if spin:
            self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_until(self, condition, timeout=None):
        """Pump the executor until ``condition()`` holds; fail after ``timeout`` [wall s]."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while not condition():
            assert time.monotonic() < deadline, 'condition not met before the deadline'
            self.executor.spin_once(timeout_sec=0.05)

    def call(self, client, request):
        """Call a service through ``client``; return the response (fail on a timeout)."""
        assert client.wait_for_service(timeout_sec=self.timeout)
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=self.timeout)
        assert future.done(), 'no service response before the deadline'
        return future.result()

    def destroy(self, node):
        """Remove ``node`` from the executor and destroy it."""
        self.executor.remove_node(node)
        node.destroy_node()
        self.nodes.remove(node)

    def close(self):
        """Destroy every node and shut the context down."""
        for node in list(self.nodes):
            self.destroy(node)
        self.executor.shutdown()
        rclpy.shutdown(context=self.ctx)


def closing(env):
    """Yield ``env``, then close it (the body of a fixture that yields from it)."""
    try:
        yield env
    finally:
        env.close()
