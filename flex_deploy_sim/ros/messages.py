"""Build the node's ROS 2 messages from an ``Observation`` (no publishing, no I/O).

Every builder takes plain values (an ``Observation``, a stamp in nanoseconds, frame ids) and
returns a message object; :mod:`flex_deploy_sim.ros.outputs` serializes it once and hands the
bytes to the publisher and the recorder.

Frames (README, "Frames"): the world frame ``frame_id`` is N without an orbit and the orbit
frame O (LVLH: x radial out, y along-track, z orbit normal) in orbit; ``hub_frame_id`` is B.
In orbit, N is the non-rotating frame centred on the system's centre of mass with x radial
at t = 0 and z the orbit normal, so ``dcm_NO = rotation about z by n t`` (n the mean motion);
:func:`world_view` applies that rotation. Units are SI.
"""

from dataclasses import dataclass
import importlib
import math
import struct

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion
from nav_msgs.msg import Odometry
import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from visualization_msgs.msg import Marker, MarkerArray

from flex_deploy_sim.fem.rotations import dcm_from_quat, quat_from_dcm

NS_PER_S = 1_000_000_000
#: Name of the single diagnostic status the node publishes.
DIAGNOSTIC_NAME = 'sim_node: solver'
DIAGNOSTIC_HARDWARE_ID = 'flex_deploy_sim'
#: Marker namespace; marker id 0 is the hub, ids 1..n the bars.
MARKER_NS = 'flex_deploy_sim'
#: Diagnostic levels by name.
LEVELS = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN,
          'error': DiagnosticStatus.ERROR, 'stale': DiagnosticStatus.STALE}


def seconds_to_ns(t):
    """Return the time ``t`` [s] as integer nanoseconds (rounded to the nearest ns)."""
    return int(round(float(t) * NS_PER_S))


def stamp(ns):
    """Return a ``builtin_interfaces/Time`` of ``ns`` nanoseconds (>= 0)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def stamp_to_ns(time_msg):
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(time_msg.sec) * NS_PER_S + int(time_msg.nanosec)


@dataclass(frozen=True)
class WorldView:
    """The poses and velocities of an ``Observation`` in the published world frame.

    Attributes:
        hub_position_W: hub centre [m], shape (3,).
        hub_quat_WB: hub attitude [x, y, z, w], shape (4,).
        v_hub_B: hub velocity relative to the world frame, in B [m/s], shape (3,).
        omega_BW_B: hub angular velocity relative to the world frame, in B [rad/s], (3,).
        node_positions_W: bar nodes [m], shape (n, 3); node_quats_WS: (n, 4).
    """

    hub_position_W: np.ndarray
    hub_quat_WB: np.ndarray
    v_hub_B: np.ndarray
    omega_BW_B: np.ndarray
    node_positions_W: np.ndarray
    node_quats_WS: np.ndarray


def orbit_dcm_ON(mean_motion, t):
    """Return ``dcm_ON = Rz(n t)`` (N components to the orbit frame O's) at time ``t`` [s]."""
    c, s = math.cos(mean_motion * t), math.sin(mean_motion * t)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def world_view(obs, mean_motion=None):
    """Return the ``WorldView`` of ``obs``: in N, or in the orbit frame O when in orbit.

    ``mean_motion`` [rad/s]: the orbit's n, or None without an orbit (then the world frame is
    N and only the hub velocity is rotated into B). In orbit ``dcm_NO = Rz(n t)``,
    ``omega_ON = n e_z``: positions ``r_O = dcm_ON r_N``, attitudes ``dcm_OX = dcm_ON dcm_NX``,
    velocity relative to O ``v - omega_ON x r`` (then in B), ``omega_BO = omega_BN - n e_z``.
    """
    dcm_NB = dcm_from_quat(obs.hub_quat_NB)
    v_N = np.asarray(obs.hub_velocity_N, dtype=float)
    if not mean_motion:
        return WorldView(obs.hub_position_N, obs.hub_quat_NB, dcm_NB.T @ v_N, obs.omega_BN_B,
                         obs.node_positions_N, obs.node_quats_NS)
    n = float(mean_motion)
    dcm_ON = orbit_dcm_ON(n, obs.t)
    omega_ON_N = np.array([0.0, 0.0, n])
    r_N = np.asarray(obs.hub_position_N, dtype=float)
    v_rel_B = dcm_NB.T @ (v_N - np.cross(omega_ON_N, r_N))
    omega_BO_B = np.asarray(obs.omega_BN_B, dtype=float) - dcm_NB.T @ omega_ON_N
    quat_OB = quat_from_dcm(dcm_ON @ dcm_NB)
    nodes_O = np.asarray(obs.node_positions_N, dtype=float) @ dcm_ON.T
    q = np.asarray(obs.node_quats_NS, dtype=float)
    if len(q):
        quats_OS = quat_from_dcm(dcm_ON @ dcm_from_quat(q))
    else:
        quats_OS = q
    return WorldView(dcm_ON @ r_N, quat_OB, v_rel_B, omega_BO_B, nodes_O, quats_OS)


def _point(p):
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _quat(q):
    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def event(text):
    """Return a ``std_msgs/String`` event message (``'reset'``)."""
    return String(data=str(text))


def clock(ns):
    """Return the ``rosgraph_msgs/Clock`` of ``ns`` nanoseconds."""
    return Clock(clock=stamp(ns))


def odometry(view, ns, frame_id, hub_frame_id):
    """Return the hub's ``nav_msgs/Odometry`` (pose in ``frame_id``, twist in the child frame).

    Pose: hub centre [m] and attitude of B in the world frame. Twist (Odometry convention: in
    ``child_frame_id``, here B): linear velocity [m/s] and angular velocity [rad/s] of B
    relative to the world frame. Covariances are left zero (exact simulated values).
    """
    msg = Odometry()
    msg.header.stamp = stamp(ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = hub_frame_id
    msg.pose.pose.position = _point(view.hub_position_W)
    msg.pose.pose.orientation = _quat(view.hub_quat_WB)
    v, w = view.v_hub_B, view.omega_BW_B
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = (
        float(v[0]), float(v[1]), float(v[2]))
    msg.twist.twist.angular.x, msg.twist.twist.angular.y, msg.twist.twist.angular.z = (
        float(w[0]), float(w[1]), float(w[2]))
    return msg


def pose_array(view, ns, frame_id):
    """Return every bar node's pose (``geometry_msgs/PoseArray``): bar by bar, root to tip.

    Position [m] in the world frame; orientation of the node's cross-section frame S (e1 along
    the bar axis). A bar of e elements has 2 e + 1 nodes; a hinged bar's root node coincides
    with the inner bar's tip node (both are listed).
    """
    msg = PoseArray()
    msg.header.stamp = stamp(ns)
    msg.header.frame_id = frame_id
    msg.poses = [Pose(position=_point(p), orientation=_quat(q))
                 for p, q in zip(view.node_positions_W.tolist(), view.node_quats_WS.tolist())]
    return msg


def joint_state(names, obs, ns):
    """Return the hinges' ``sensor_msgs/JointState``.

    ``position`` [rad], ``velocity`` [rad/s]: the hinge angles and rates; ``effort`` [N m]:
    the torque each hinge motor supplies to the outer bar about the hinge axis.
    """
    msg = JointState()
    msg.header.stamp = stamp(ns)
    msg.name = list(names)
    msg.position = np.asarray(obs.hinge_angles, dtype=float).tolist()
    msg.velocity = np.asarray(obs.hinge_rates, dtype=float).tolist()
    msg.effort = np.asarray(obs.hinge_torques, dtype=float).tolist()
    return msg


def labelled_array(values, label='mode'):
    """Return a ``std_msgs/Float64MultiArray`` with one dimension ``label`` (size = stride = n)."""
    data = np.asarray(values, dtype=float).ravel().tolist()
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(data), stride=len(data))]
    msg.layout.data_offset = 0
    msg.data = data
    return msg


def markers(view, ns, frame_id, bar_slices, hub_size, line_width, has_hub=True):
    """Return the ``visualization_msgs/MarkerArray`` of the hub (CUBE) and the bars.

    ``bar_slices``: one ``slice`` per bar into the node arrays; ``hub_size`` [m]: cube side;
    ``line_width`` [m]: the bars' LINE_STRIP width. Marker id 0 is the hub (omitted without a
    hub), id k + 1 is bar k; namespace :data:`MARKER_NS`.
    """
    t = stamp(ns)
    out = MarkerArray()
    if has_hub:
        hub = Marker()
        hub.header.stamp = t
        hub.header.frame_id = frame_id
        hub.ns = MARKER_NS
        hub.id = 0
        hub.type = Marker.CUBE
        hub.action = Marker.ADD
        hub.pose.position = _point(view.hub_position_W)
        hub.pose.orientation = _quat(view.hub_quat_WB)
        hub.scale.x = hub.scale.y = hub.scale.z = float(hub_size)
        hub.color.r, hub.color.g, hub.color.b, hub.color.a = 0.8, 0.7, 0.2, 1.0
        out.markers.append(hub)
    positions = view.node_positions_W
    for k, sl in enumerate(bar_slices):
        bar = Marker()
        bar.header.stamp = t
        bar.header.frame_id = frame_id
        bar.ns = MARKER_NS
        bar.id = k + 1
        bar.type = Marker.LINE_STRIP
        bar.action = Marker.ADD
        bar.pose.orientation.w = 1.0
        bar.scale.x = float(line_width)
        bar.color.r, bar.color.g, bar.color.b, bar.color.a = 0.3, 0.6, 1.0, 1.0
        bar.points = [_point(p) for p in positions[sl].tolist()]
        out.markers.append(bar)
    return out


def diagnostic_array(ns, level, message, values, name=DIAGNOSTIC_NAME):
    """Return a ``diagnostic_msgs/DiagnosticArray`` with the node's single status.

    ``level``: a key of :data:`LEVELS`; ``values``: ``(key, value)`` pairs, values turned into
    strings (floats with ``repr``, so they read back exactly); ``name``: the status name,
    ``'<node name>: solver'`` (the diagnostic_updater convention).
    """
    status = DiagnosticStatus()
    status.level = LEVELS[level]
    status.name = name
    status.message = str(message)
    status.hardware_id = DIAGNOSTIC_HARDWARE_ID
    status.values = [KeyValue(key=str(k), value=_text(v)) for k, v in values]
    msg = DiagnosticArray()
    msg.header.stamp = stamp(ns)
    msg.status = [status]
    return msg


def _text(value):
    if isinstance(value, float):
        return repr(value)
    return str(value)


# -------------------------------------------------------------------- the CDR length used

#: Sizes (= XCDR1 alignments) of the .msg primitive types.
_PRIMITIVE_SIZES = {
    'boolean': 1, 'octet': 1, 'char': 1, 'uint8': 1, 'int8': 1, 'uint16': 2, 'int16': 2,
    'uint32': 4, 'int32': 4, 'float': 4, 'uint64': 8, 'int64': 8, 'double': 8,
    'long double': 8, 'wchar': 2}
_U32 = struct.Struct('<I')


def _align(pos, size):
    return pos + (-pos % size)


def _walk(slot_types, body, pos):
    """Return the offset in ``body`` (the CDR after its 4-byte header) after the fields."""
    for slot in slot_types:
        pos = _walk_one(slot, body, pos)
    return pos


def _walk_one(slot, body, pos):
    kind = type(slot).__name__
    if kind == 'BasicType':
        size = _PRIMITIVE_SIZES[slot.typename]
        return _align(pos, size) + size
    if kind in ('UnboundedString', 'BoundedString'):
        pos = _align(pos, 4)
        return pos + 4 + _U32.unpack_from(body, pos)[0]
    if kind == 'NamespacedType':
        module = importlib.import_module('.'.join(slot.namespaces))
        return _walk(getattr(module, slot.name).SLOT_TYPES, body, pos)
    if kind in ('UnboundedSequence', 'BoundedSequence', 'Array'):
        if kind == 'Array':
            count = slot.size
        else:
            pos = _align(pos, 4)
            count = _U32.unpack_from(body, pos)[0]
            pos += 4
        item = slot.value_type
        if type(item).__name__ == 'BasicType' and count:
            size = _PRIMITIVE_SIZES[item.typename]
            return _align(pos, size) + count * size
        for _ in range(count):
            pos = _walk_one(item, body, pos)
        return pos
    raise ValueError(f'no CDR length rule for a field of type {kind}')


def cdr_trimmed(data, msg_class):
    """Return the CDR bytes ``data`` of a ``msg_class`` message without the bytes past its end.

    rclpy's ``serialize_message`` (rmw_fastrtps_cpp's ``rmw_serialize``) returns the size
    the type support estimates rather than what its serializer wrote, and the estimate
    aligns an empty ``float64[]`` to 8 bytes although nothing follows the length: a
    message ending in such fields (a JointState without joints, an empty Float64MultiArray)
    carries 4 to 8 bytes more than its encoding, never written (not zeros). Readers that
    check the length (rosbags: at most 3 bytes of final padding, as the encapsulation's
    options allow) refuse it. The result ends at the last field, padded with zeros to a
    multiple of 4 (as XCDR1 pads a payload); every reader decodes it to the same message.
    ``data`` comes back unchanged if it has nothing to cut, or is not little-endian CDR.
    """
    if len(data) < 4 or bytes(data[:2]) != b'\x00\x01':
        return data
    try:
        used = 4 + _walk(msg_class.SLOT_TYPES, memoryview(data)[4:], 0)
    except (struct.error, ValueError, KeyError, ImportError, AttributeError):
        return data
    end = _align(used, 4)
    if end >= len(data):
        return data
    return bytes(data[:used]) + bytes(end - used)
