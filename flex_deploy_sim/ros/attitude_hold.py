"""The ``attitude_hold`` executable: a PID controller that holds the hub's attitude.

``ros2 run flex_deploy_sim attitude_hold [--ros-args -p kp:=... -p kd:=...]``

An example of a node that closes a loop through the simulator's topics. On every
``nav_msgs/Odometry`` of the hub (``odometry_topic``, default ``/sim_node/hub/odometry``) it
publishes a ``geometry_msgs/WrenchStamped`` (``wrench_topic``, default
``/sim_node/hub/wrench``): zero force, and the torque in the hub frame B (``header.frame_id``
= the odometry's ``child_frame_id``), stamped with the odometry's stamp (sim time):

    tau_B = -(kp phi_err + ki int(phi_err) dt + kd omega_BW_B),  |tau_B| <= torque_limit

``phi_err`` [rad] is the rotation vector of the hub's attitude relative to the target
(``q_err = conj(q_WT) q_WB``, the shorter way round; its components are the same in T and in
B), ``omega_BW_B`` [rad/s] the odometry's angular velocity (in B, the Odometry convention).
A torque beyond ``torque_limit`` is scaled down along its direction, and the integral stops
growing while the torque is saturated (anti-windup). Gains and limits may be changed at
runtime; a bad value is refused with the reason.

The controller is event-driven: it runs once per odometry sample, on the simulator's sim time
(``use_sim_time`` defaults to true here, so its clock follows ``/clock``). The simulator applies
a wrench from the first solver step after it arrives, and holds it (zero-order hold): the loop
therefore has at least one sample of delay (docs/reference.md, "Attitude hold").
"""

import math
import sys

import numpy as np

NODE_NAME = 'attitude_hold'
EXIT_OK = 0
EXIT_ERROR = 1

#: name -> (default, description); numbers are doubles [SI].
PARAMETERS = {
    'kp': (4.0e6, 'proportional gain [N m/rad], >= 0'),
    'kd': (1.0e7, 'derivative gain [N m s/rad], >= 0'),
    'ki': (0.0, 'integral gain [N m/(rad s)], >= 0 (0 = PD)'),
    'torque_limit': (0.0, 'largest torque magnitude [N m], >= 0 (0 = no limit)'),
    'target_attitude': ([0.0, 0.0, 0.0, 1.0],
                        'target attitude of B in the world frame, quaternion [x, y, z, w]'),
    'odometry_topic': ('/sim_node/hub/odometry', 'the hub odometry to read (read-only)'),
    'wrench_topic': ('/sim_node/hub/wrench', 'the hub wrench to command (read-only)'),
}
_GAINS = ('kp', 'kd', 'ki', 'torque_limit')
#: Longest wait of the executor between two checks for a stop signal [wall s].
SPIN_TIMEOUT = 0.1
_READ_ONLY = ('odometry_topic', 'wrench_topic')


def quat_multiply(a, b):
    """Return the Hamilton product ``a b`` of quaternions ``[x, y, z, w]`` (shape (4,))."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def attitude_error(q_WT, q_WB):
    """Return the rotation vector [rad] (shape (3,)) of B relative to T, the shorter way.

    ``q_WT``, ``q_WB``: unit quaternions ``[x, y, z, w]`` of the target and the hub in W.
    """
    q = quat_multiply(np.array([-q_WT[0], -q_WT[1], -q_WT[2], q_WT[3]]), np.asarray(q_WB))
    if q[3] < 0.0:
        q = -q
    s = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
    if s < 1e-12:
        return 2.0 * q[:3]
    return (2.0 * math.atan2(s, q[3]) / s) * q[:3]


def check_target(value):
    """Return the target quaternion ``value`` normalised, or raise ValueError with why."""
    q = np.asarray(value, dtype=float)
    if q.shape != (4,) or not np.isfinite(q).all():
        raise ValueError(f'target_attitude must be 4 finite numbers [x, y, z, w], got {value}')
    norm = float(np.linalg.norm(q))
    if not 0.5 < norm < 2.0:
        raise ValueError(f'target_attitude must be a unit quaternion [x, y, z, w] (norm 1), '
                         f'got norm {norm:g}')
    return q / norm


def check_gain(name, value):
    """Return ``value`` of gain/limit ``name`` as a float, or raise ValueError with why."""
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')
    return v


class AttitudeHold:
    """The control law, without ROS: PID on the attitude error, saturated, anti-windup.

    ``update(t, q_WB, omega_BW_B) -> tau_B`` [N m], shape (3,); ``t`` [s] is the sample's
    sim time (the integral uses the interval since the previous sample).
    """

    def __init__(self, kp, kd, ki=0.0, torque_limit=0.0, target=(0.0, 0.0, 0.0, 1.0)):
        self.kp, self.kd, self.ki = kp, kd, ki
        self.torque_limit = torque_limit
        self.target = check_target(target)
        self.integral = np.zeros(3)
        self.saturated = False
        self._t_prev = None

    def update(self, t, q_WB, omega_BW_B):
        """Return the torque on the hub in B [N m] for the sample at sim time ``t`` [s]."""
        phi = attitude_error(self.target, q_WB)
        if self._t_prev is not None and t > self._t_prev and self.ki > 0.0 and \
                not self.saturated:
            self.integral = self.integral + phi * (t - self._t_prev)
        self._t_prev = t
        tau = -(self.kp * phi + self.ki * self.integral
                + self.kd * np.asarray(omega_BW_B, dtype=float))
        norm = float(np.linalg.norm(tau))
        self.saturated = self.torque_limit > 0.0 and norm > self.torque_limit
        if self.saturated:
            tau = tau * (self.torque_limit / norm)
        return tau


def make_node(context=None, node_name=NODE_NAME, **kwargs):
    """Create the ``attitude_hold`` node (rclpy imported here); return it.

    ``kwargs`` go to ``rclpy.node.Node`` (for example ``parameter_overrides``).
    """
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
    from rclpy.node import Node
    from rclpy.qos import QoSProfile

    class AttitudeHoldNode(Node):
        """Subscribe to the hub odometry, publish the holding torque (module docstring)."""

        def __init__(self):
            super().__init__(node_name, context=context, **kwargs)
            for name, (default, text) in PARAMETERS.items():
                self.declare_parameter(name, default, ParameterDescriptor(
                    description=text, read_only=name in _READ_ONLY))
            get = self.get_parameter
            self.law = AttitudeHold(
                *(check_gain(n, get(n).value) for n in _GAINS[:2]),
                ki=check_gain('ki', get('ki').value),
                torque_limit=check_gain('torque_limit', get('torque_limit').value),
                target=get('target_attitude').value)
            self.add_on_set_parameters_callback(self._on_set)
            qos = QoSProfile(depth=10)
            self.publisher = self.create_publisher(
                WrenchStamped, get('wrench_topic').value, qos)
            self.subscription = self.create_subscription(
                Odometry, get('odometry_topic').value, self._on_odometry, qos)
            self.samples = 0
            self.last_torque_B = np.zeros(3)

        def _on_set(self, params):
            """Check and apply runtime changes of the gains, the limit and the target."""
            try:
                for p in params:
                    if p.name in _GAINS:
                        check_gain(p.name, p.value)
                    elif p.name == 'target_attitude':
                        check_target(p.value)
                for p in params:
                    if p.name in _GAINS:
                        setattr(self.law, p.name, check_gain(p.name, p.value))
                    elif p.name == 'target_attitude':
                        self.law.target = check_target(p.value)
            except (TypeError, ValueError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            return SetParametersResult(successful=True)

        def _on_odometry(self, msg):
            """Compute and publish the torque for one odometry sample."""
            o = msg.pose.pose.orientation
            w = msg.twist.twist.angular
            stamp = msg.header.stamp
            t = stamp.sec + 1e-9 * stamp.nanosec
            tau = self.law.update(t, (o.x, o.y, o.z, o.w), (w.x, w.y, w.z))
            if not np.isfinite(tau).all():
                self.get_logger().error(f'non-finite torque {tau.tolist()} at t = {t} s; '
                                        'not published', throttle_duration_sec=5.0)
                return
            out = WrenchStamped()
            out.header.stamp = stamp
            out.header.frame_id = msg.child_frame_id
            out.wrench.torque.x, out.wrench.torque.y, out.wrench.torque.z = (
                float(tau[0]), float(tau[1]), float(tau[2]))
            self.publisher.publish(out)
            self.samples += 1
            self.last_torque_B = tau

    return AttitudeHoldNode()


def with_sim_time_default(argv):
    """Return ``argv`` with ``use_sim_time:=true`` set first, so a user's value still wins."""
    return ['--ros-args', '-p', 'use_sim_time:=true', '--'] + list(argv)


def main(argv=None):
    """Run ``attitude_hold`` until Ctrl-C or SIGTERM (exit code 0), or exit 1 on a bad parameter.

    The node has a private ``rclpy.Context``, for which rclpy installs no signal handlers:
    ``stop_signals.StopSignals`` asks the loop to stop instead, and the executor is spun with
    a short timeout (``SPIN_TIMEOUT``) so that a signal ends it while no odometry arrives
    (before the simulator starts or after it ended).
    """
    import argparse

    from flex_deploy_sim.ros.stop_signals import non_ros_args, StopSignals
    argv = sys.argv[1:] if argv is None else list(argv)
    rest = non_ros_args(NODE_NAME, [NODE_NAME] + argv)
    if rest is None:
        return EXIT_ERROR
    epilog = 'parameters (--ros-args -p NAME:=VALUE):\n' + '\n'.join(
        f'  {name:16s} {text} [{default}]' for name, (default, text) in PARAMETERS.items())
    argparse.ArgumentParser(
        prog=NODE_NAME, description='PID attitude hold of the simulated hub: subscribes to '
        'the hub odometry, publishes the hub wrench (sim time).', epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter).parse_args(rest[1:])
    with StopSignals() as stop:
        return _spin(argv, stop)


def _spin(argv, stop):
    """Initialise rclpy, spin the node until ``stop`` is true; return the exit code."""
    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import ExternalShutdownException

    from flex_deploy_sim.ros.stop_signals import init_rclpy
    context = rclpy.Context()
    if not init_rclpy(NODE_NAME, [NODE_NAME] + with_sim_time_default(argv), context):
        return EXIT_ERROR
    node = None
    try:
        node = make_node(context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        while context.ok() and not stop:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (TypeError, ValueError, InvalidParameterTypeException,
            InvalidParameterValueException) as exc:
        print(f'attitude_hold: cannot start: {exc}', file=sys.stderr)
        return EXIT_ERROR
    finally:
        if node is not None:
            node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
