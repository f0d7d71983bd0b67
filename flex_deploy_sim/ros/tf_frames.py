"""The transforms on ``/tf`` and ``/tf_static`` (``tf2_msgs/msg/TFMessage``), without tf2_msgs.

The frames (their names are node parameters, ``FrameNames``): the world frame
(``frame_id``), the root of the tree, is the inertial frame N without an orbit and the orbit
frame O (LVLH) in orbit; ``inertial_frame_id`` is always N and ``orbit_frame_id`` always O.

Each sample gives one ``TFMessage`` on ``/tf`` whose transforms are stamped with the
sample's time, all with the world frame as parent:

- ``hub_frame_id`` (B): the hub pose (with a hub);
- ``<prefix><bar>_root`` and ``<prefix><bar>_tip`` for every bar (its name in the scenario):
  the pose of the cross-section frame S of the bar's first and last node, as
  ``~/bars/poses`` carries them;
- in orbit, ``inertial_frame_id`` (N), which shares O's origin and is turned by
  ``dcm_ON = Rz(n t)`` (``messages.world_view``).

``/tf_static`` carries one ``TFMessage`` (``static_transforms``): the world frame's identity
onto N (no orbit) or onto O (in orbit), and ``<prefix><bar>_mount`` in the hub frame for
every bar attached to the hub: the clamp's, or a hub hinge's frame at hinge angle 0
(``point``, and the section frame of ``direction`` and ``up``).

The Python wheels of ROS 2 ship no ``tf2_msgs``, so the message is encoded here as CDR
(XCDR1, little endian: the encapsulation header, the sequence length, then each
``geometry_msgs/TransformStamped``: stamp, two strings, and seven float64 aligned to 8 bytes
from the payload's start), which any reader of the recording decodes with the schema the
recorder writes (``recording/vendored``). ``tf_message_class`` is the installed class, or
None: a node publishes ``/tf`` only where tf2_msgs is installed, and records it always.
"""

import struct

import numpy as np

from flex_deploy_sim.fem.rotations import quat_from_dcm
from flex_deploy_sim.ros.messages import orbit_dcm_ON

TF_TOPIC = '/tf'
TF_STATIC_TOPIC = '/tf_static'
TF_TYPE = 'tf2_msgs/msg/TFMessage'
INERTIAL_FRAME = 'inertial'
ORBIT_FRAME = 'lvlh'
_IDENTITY_QUAT = np.array([0.0, 0.0, 0.0, 1.0])


class FrameNames:
    """The frame ids of the tree (module docstring): world, hub, inertial, orbit, bar prefix."""

    def __init__(self, world='world', hub='hub', inertial=INERTIAL_FRAME, orbit=ORBIT_FRAME,
                 bar_prefix=''):
        self.world, self.hub, self.inertial, self.orbit = world, hub, inertial, orbit
        self.bar_prefix = bar_prefix

    def bar(self, name, end):
        """Return the frame id of bar ``name``'s ``end`` (``root``, ``tip`` or ``mount``)."""
        return f'{self.bar_prefix}{name}_{end}'

    def all(self):
        """Return the names as a tuple (world, hub, inertial, orbit)."""
        return (self.world, self.hub, self.inertial, self.orbit)


_ENCAPSULATION = b'\x00\x01\x00\x00'


def tf_message_class():
    """Return ``tf2_msgs.msg.TFMessage``, or None where tf2_msgs is not installed."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


def encode_tf_message(transforms):
    """Return the CDR bytes of a ``TFMessage`` holding ``transforms`` (module docstring).

    ``transforms``: ``[(sec, nanosec, parent frame, child frame, translation (3,),
    rotation [x, y, z, w] (4,))]``.
    """
    out = bytearray(_ENCAPSULATION)

    def align(n):
        out.extend(bytes(-(len(out) - len(_ENCAPSULATION)) % n))

    def string(text):
        data = text.encode('utf-8') + b'\x00'
        align(4)
        out.extend(struct.pack('<I', len(data)))
        out.extend(data)

    align(4)
    out.extend(struct.pack('<I', len(transforms)))
    for sec, nanosec, parent, child, translation, rotation in transforms:
        align(4)
        out.extend(struct.pack('<iI', int(sec), int(nanosec)))
        string(parent)
        string(child)
        align(8)
        out.extend(struct.pack('<7d', *(float(v) for v in translation),
                               *(float(v) for v in rotation)))
    return bytes(out)


def sample_transforms(view, ns, frame_id, hub_frame_id, bar_names, bar_slices, has_hub,
                      mean_motion=None, t=0.0, frames=None):
    """Return the transforms (``encode_tf_message``'s list) of a sample (module docstring).

    ``view``: the sample's ``messages.WorldView``; ``ns``: its stamp [ns]; ``bar_slices``:
    each bar's rows in ``view.node_positions_W``; ``mean_motion`` [rad/s] and ``t`` [s]:
    the orbit's n and the sample's time, for the inertial frame (None without an orbit);
    ``frames``: the ``FrameNames`` (default: ``frame_id``, ``hub_frame_id`` and the default
    names).
    """
    frames = frames or FrameNames(frame_id, hub_frame_id)
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    out = []
    if has_hub:
        out.append((sec, nanosec, frame_id, hub_frame_id, view.hub_position_W,
                    view.hub_quat_WB))
    nodes = np.asarray(view.node_positions_W, dtype=float)
    quats = np.asarray(view.node_quats_WS, dtype=float)
    for name, rows in zip(bar_names, bar_slices):
        first, last = rows.start, rows.stop - 1
        out.append((sec, nanosec, frame_id, frames.bar(name, 'root'), nodes[first],
                    quats[first]))
        out.append((sec, nanosec, frame_id, frames.bar(name, 'tip'), nodes[last],
                    quats[last]))
    if mean_motion:
        out.append((sec, nanosec, frame_id, frames.inertial, np.zeros(3),
                    quat_from_dcm(orbit_dcm_ON(mean_motion, t))))
    return out


def static_transforms(ns, frames, scenario):
    """Return the ``/tf_static`` transforms of a scenario (module docstring), stamped ``ns``.

    ``frames``: the ``FrameNames``; ``scenario``: the ``Scenario`` (its orbit and bars).
    """
    from flex_deploy_sim.scenario.loader import Clamp, Hinge
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    alias = frames.orbit if scenario.orbit is not None else frames.inertial
    out = [(sec, nanosec, frames.world, alias, np.zeros(3), _IDENTITY_QUAT)]
    if scenario.hub is None:
        return out
    for bar in scenario.bars:
        c = bar.connection
        if isinstance(c, Clamp) or (isinstance(c, Hinge) and c.on_hub):
            out.append((sec, nanosec, frames.hub, frames.bar(bar.name, 'mount'),
                        np.asarray(c.point_B, dtype=float), quat_from_dcm(c.dcm_BS)))
    return out
