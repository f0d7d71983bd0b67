"""Hinge commands into ``sim_node``: the subscriptions, validation, recording and counts.

``CommandIntake`` subscribes to the three command topics (``outputs.COMMAND_TOPICS``) as raw
bytes, records every received command on its own topic (valid or not), turns it into the
``HingeCommander`` payload (``command_payload``) and applies it to the simulation's hinge
schedules at the current sim time, or rejects it with a warning naming the reason; it counts
both per kind. ``hold_current_angles`` replaces the schedules by holds (``auto_deploy``
false).
"""

import dataclasses

from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory

from flex_deploy_sim.errors import CommandError
from flex_deploy_sim.ros import messages
from flex_deploy_sim.ros import outputs as out_mod
from flex_deploy_sim.ros.commands import COMMAND_KINDS, HingeCommander
from flex_deploy_sim.scenario.schedules import Hold

#: Message class of each command kind, and of the ``events`` topic.
MESSAGE_CLASSES = {'events': String, 'targets': JointState, 'trajectory': JointTrajectory,
                   'array': Float64MultiArray}


def command_payload(kind, msg, now_ns=None):
    """Return the ``HingeCommander`` payload (plain lists) of a command message.

    ``targets`` (JointState): ``(names, positions, velocities)``; ``array``
    (Float64MultiArray): the values; ``trajectory`` (JointTrajectory): ``(joint_names,
    [(time from now [s], positions, velocities)])``. A trajectory's ``time_from_start``
    counts from its header stamp, or from now (``now_ns``, the published clock [ns]) when
    the stamp is zero or ``now_ns`` is None; points whose time has passed are dropped, and a
    trajectory with no point left is a CommandError naming the stamp and the clock.
    """
    if kind == 'targets':
        return list(msg.name), list(msg.position), list(msg.velocity)
    if kind == 'array':
        return list(msg.data)
    stamp_ns = messages.stamp_to_ns(msg.header.stamp)
    shift = 0.0 if (stamp_ns == 0 or now_ns is None) else (stamp_ns - now_ns) * 1e-9
    points = [(p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec + shift,
               list(p.positions), list(p.velocities)) for p in msg.points]
    if shift < 0.0 and msg.points:
        points = [p for p in points if p[0] > 0.0]
        if not points:
            raise CommandError(
                f'hinge_trajectory: every point is in the past: header stamp '
                f'{stamp_ns * 1e-9:.9g} s plus the last time_from_start is before the clock '
                f'{now_ns * 1e-9:.9g} s (stamp 0 starts the trajectory on receipt)')
    return list(msg.joint_names), points


def make_commander(model, max_rate, max_accel):
    """Return the ``HingeCommander`` of ``model``'s hinges with these limits.

    ``max_rate`` [rad/s]: the rate limit of a target given without one; ``max_accel``
    [rad/s^2]: the acceleration limit of every move. Raises CommandError for bad limits.
    """
    return HingeCommander(model.hinge_names, [h.limits for h in model.hinges],
                          max_rate, max_accel)


def hold_current_angles(sim):
    """Replace the simulation's hinge schedules by holds at the current hinge angles."""
    angles = sim.inputs.hinge_motion(sim.t)[0]
    holds = tuple(Hold(float(a)) for a in angles)
    sim.set_inputs(dataclasses.replace(sim.inputs, hinge_schedules=holds))


class CommandIntake:
    """Take the node's hinge commands: subscribe, record, validate, apply, count.

    Args:
        node: the ``rclpy`` node the subscriptions belong to (and whose logger warns).
        sim: the ``Simulation`` whose hinge schedules the commands replace.
        outputs: the node's ``Outputs`` (every received command is recorded there).
        commander: the ``HingeCommander``; replaced when the rate limits change.
        clock_ns: a function returning the published clock [ns].
        qos: the subscriptions' ``QoSProfile``.

    Attributes:
        rejected, accepted: commands per kind (``COMMAND_KINDS``).
    """

    def __init__(self, node, sim, outputs, commander, clock_ns, qos):
        self.node = node
        self.sim = sim
        self.outputs = outputs
        self.commander = commander
        self.clock_ns = clock_ns
        self.rejected = {kind: 0 for kind in COMMAND_KINDS}
        self.accepted = {kind: 0 for kind in COMMAND_KINDS}
        for kind, (rel, _) in out_mod.COMMAND_TOPICS.items():
            node.create_subscription(
                MESSAGE_CLASSES[kind], rel,
                lambda data, kind=kind: self._on_bytes(kind, data), qos, raw=True)

    def _on_bytes(self, kind, data):
        msg = deserialize_message(data, MESSAGE_CLASSES[kind])
        self.handle(kind, msg, data)

    def handle(self, kind, msg, data):
        """Record a command, then apply it at the current sim time or reject it.

        ``msg``: the message, ``data``: its serialized bytes (what is recorded). Returns True
        if it was applied. A rejected command changes nothing; it is logged with the reason
        and counted per kind.
        """
        sim = self.sim
        self.outputs.record_command(kind, data, self.clock_ns())
        try:
            schedules = self.commander.apply_targets(
                sim.t, sim.inputs.hinge_schedules, kind,
                command_payload(kind, msg, self.clock_ns()))
        except CommandError as exc:
            self.rejected[kind] += 1
            self.node.get_logger().warning(f'rejected {out_mod.COMMAND_TOPICS[kind][0][2:]} '
                                           f'command at t = {sim.t:g} s: {exc}')
            return False
        sim.set_inputs(dataclasses.replace(sim.inputs, hinge_schedules=schedules))
        self.accepted[kind] += 1
        return True
