"""Hinge commands into ``sim_node``: the subscriptions, validation, recording and counts.

``CommandIntake`` subscribes to the three command topics (``outputs.COMMAND_TOPICS``) as raw
bytes, records every received command on its own topic (valid or not), turns it into the
``HingeCommander`` payload (``command_payload``) and applies it to the simulation's hinge
schedules at the current sim time, or rejects it with a warning naming the reason; it counts
both per kind. ``hold_current_angles`` replaces the schedules by holds (``auto_deploy``
false).

Floods and faults (issue 12):

* The subscriptions are reliable with a queue of ``COMMAND_QUEUE_DEPTH`` (1000) commands,
  and each callback takes every command already queued on its topic (up to that many), so a
  burst costs one wake-up. All the commands of a burst arrive at the same sim time: each is
  recorded and validated, then only the newest command per hinge is planned; the older ones
  it replaces are counted as superseded. The schedules that result are those of applying
  the burst one command at a time (a command planned at time t starts from the state at t,
  which a command planned before it at t does not change), so re-simulation is unaffected.
* A trajectory of more than ``commands.MAX_TRAJECTORY_POINTS`` points is rejected from its
  point count in the serialized bytes, before it is deserialized (rclpy takes about 40 us a
  point to deserialize one).
* No exception leaves a command callback: an unexpected one rejects the command, is counted
  with its reason and logged once per kind and exception type (then at most every
  ``INTERNAL_ERROR_LOG_PERIOD`` seconds), and the simulation goes on unchanged.
* Losses the middleware reports (the subscription's message-lost event) are counted; with
  rmw_fastrtps_cpp the event exists, but it only fires for gaps seen on the wire (UDP), not
  for samples dropped from a full reader queue or on the shared-memory and intra-process
  paths. ``stats()['commands_lost']`` is -1 when the RMW does not offer the event.

Counts: ``received = applied + rejected + superseded`` after every callback.
"""

import dataclasses
import struct
import time
import traceback

from geometry_msgs.msg import WrenchStamped
from rclpy.event_handler import SubscriptionEventCallbacks, UnsupportedEventTypeError
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory

from flex_deploy_sim.errors import CommandError
from flex_deploy_sim.ros import messages
from flex_deploy_sim.ros import outputs as out_mod
from flex_deploy_sim.ros.callback_guard import describe, error_safely, stderr_line
from flex_deploy_sim.ros.callback_guard import warning_safely
from flex_deploy_sim.ros.commands import check_trajectory_length, HingeCommander
from flex_deploy_sim.ros.hinge_efforts import EFFORT_KIND, efforts_from_message
from flex_deploy_sim.ros.hub_wrench import wrench_from_message, WRENCH_KIND
from flex_deploy_sim.scenario.schedules import Hold

#: Message class of each command kind, and of the ``events`` topic.
MESSAGE_CLASSES = {'events': String, 'targets': JointState, 'trajectory': JointTrajectory,
                   'array': Float64MultiArray, WRENCH_KIND: WrenchStamped,
                   EFFORT_KIND: JointState}
#: Every command kind the node takes: the hinge kinds and the hub wrench.
INPUT_KINDS = tuple(out_mod.COMMAND_TOPICS)
#: Commands queued per command topic before the middleware drops the oldest.
COMMAND_QUEUE_DEPTH = 1000
#: The QoS of the command subscriptions: reliable, keep last ``COMMAND_QUEUE_DEPTH``.
COMMAND_QOS = QoSProfile(depth=COMMAND_QUEUE_DEPTH, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: The keys of ``CommandIntake.stats()``, in order.
STATS_KEYS = ('commands_received', 'commands_applied', 'commands_rejected',
              'commands_superseded', 'commands_lost')
#: Rejected commands logged per kind and ``REJECTION_LOG_PERIOD`` [wall s]; the others
#: are counted and summarised in the next message.
REJECTION_LOG_BURST = 5
REJECTION_LOG_PERIOD = 1.0
#: An unexpected exception is logged once per kind and type, then at most this often [s].
INTERNAL_ERROR_LOG_PERIOD = 10.0


def command_payload(kind, msg, now_ns=None):
    """Return the ``HingeCommander`` payload (plain lists) of a command message.

    ``targets`` (JointState): ``(names, positions, velocities)``; ``array``
    (Float64MultiArray): the values; ``trajectory`` (JointTrajectory): ``(joint_names,
    [(time from now [s], positions, velocities)])``. A trajectory's ``time_from_start``
    counts from its header stamp, or from now (``now_ns``, the published clock [ns]) when
    the stamp is zero or ``now_ns`` is None; points whose time has passed are dropped, and a
    trajectory with no point left is a CommandError naming the stamp and the clock. A
    trajectory longer than ``commands.MAX_TRAJECTORY_POINTS`` is a CommandError.
    """
    if kind == 'targets':
        return list(msg.name), list(msg.position), list(msg.velocity)
    if kind == 'array':
        return list(msg.data)
    check_trajectory_length(len(msg.points))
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


def trajectory_point_count(data):
    """Return the number of points of a serialized JointTrajectory, or None if unreadable.

    ``data``: the CDR bytes (4 bytes of encapsulation header, then the body, aligned from
    its start): the header (stamp, frame_id), the joint names, then the point count. Reads
    only those fields, so a huge trajectory is sized without being deserialized.
    """
    try:
        view = memoryview(data)
        if len(view) < 8:
            return None
        fmt = '<I' if view[1] & 1 else '>I'      # CDR_LE 0x0001, CDR_BE 0x0000
        pos = 8                                  # stamp: int32 sec, uint32 nanosec

        def u32(at):
            at = (at + 3) & ~3
            return struct.unpack_from(fmt, view, 4 + at)[0], at + 4

        length, pos = u32(pos)                   # frame_id
        pos += length
        names, pos = u32(pos)
        if names > len(view):
            return None
        for _ in range(names):
            length, pos = u32(pos)
            pos += length
        return u32(pos)[0]
    except (struct.error, TypeError, ValueError):
        return None


def make_commander(model, max_rate, max_accel, max_jerk=0.0):
    """Return the ``HingeCommander`` of ``model``'s hinges with these limits.

    ``max_rate`` [rad/s]: the rate limit of a target given without one; ``max_accel``
    [rad/s^2]: the acceleration limit of every move; ``max_jerk`` [rad/s^3]: the jerk limit
    of every move, 0 for ``max_accel**2 / max_rate`` (the node parameter's default).
    Raises CommandError for bad limits.
    """
    return HingeCommander(model.hinge_names, [h.limits for h in model.hinges],
                          max_rate, max_accel, max_jerk if max_jerk > 0.0 else None)


def hold_current_angles(sim):
    """Replace the simulation's hinge schedules by holds at the current hinge angles."""
    angles = sim.inputs.hinge_motion(sim.t)[0]
    holds = tuple(Hold(float(a)) for a in angles)
    sim.set_inputs(dataclasses.replace(sim.inputs, hinge_schedules=holds))


class CommandRefused(CommandError):
    """Every command is refused now (the node failed): the reason, without the command's."""


class _LogLimiter:
    """Log at most ``burst`` messages per key and ``period`` [wall s]; count the others.

    The first message after a quiet period says how many were left out before it.
    ``clock``: wall seconds, monotonic (tests pass their own). Each severity is logged from
    its own call (``warning``, ``error``): rclpy refuses a call site whose severity changes
    between calls (``ValueError``). Neither method raises: a logger that fails writes the
    line to stderr instead (``callback_guard.error_safely``).
    """

    def __init__(self, logger, burst, period, clock=time.monotonic):
        self.logger = logger
        self.burst = burst
        self.period = period
        self.clock = clock
        self._state = {}            # key -> [window start, logged in window, left out]

    def _admit(self, key, text):
        """Return ``text`` (with the count left out before it) if ``key`` may log, else None."""
        now = self.clock()
        state = self._state.get(key)
        if state is None or now - state[0] >= self.period:
            left_out = state[2] if state is not None else 0
            state = self._state[key] = [now, 0, 0]
            if left_out:
                text += f' ({left_out} more like it were not logged)'
        if state[1] >= self.burst:
            state[2] += 1
            return None
        state[1] += 1
        return text

    def log(self, level, key, text):
        """Log ``text`` at ``level`` ('warning' or 'error') through that level's method."""
        {'warning': self.warning, 'error': self.error}[level](key, text)

    def warning(self, key, text):
        """Log ``text`` as a warning unless ``key`` is over its rate."""
        text = self._admit(key, text)
        if text is not None:
            warning_safely(self.logger, text)

    def error(self, key, text):
        """Log ``text`` as an error unless ``key`` is over its rate."""
        text = self._admit(key, text)
        if text is not None:
            error_safely(self.logger, text)


def _where(exc):
    """Return ``file:line in function`` of the innermost frame of ``exc``'s traceback."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return 'unknown place'
    last = frames[-1]
    return f'{last.filename.rsplit("/", 1)[-1]}:{last.lineno} in {last.name}'


@dataclasses.dataclass
class _Taken:
    """One received command of a burst: its bytes, message (once decoded) and plan input."""

    data: bytes
    msg: object = None
    command: object = None


class CommandIntake:
    """Take the node's hinge commands: subscribe, record, validate, apply, count.

    Args:
        node: the ``rclpy`` node the subscriptions belong to (and whose logger warns).
        sim: the ``Simulation`` whose hinge schedules the commands replace.
        outputs: the node's ``Outputs`` (every received command is recorded there).
        commander: the ``HingeCommander``; replaced when the rate limits change.
        clock_ns: a function returning the published clock [ns].
        qos: the node's output ``QoSProfile``; the command subscriptions use
            ``COMMAND_QOS`` instead (a deeper queue).
        wrench: the node's ``hub_wrench.WrenchInput`` (``~/hub/wrench``), or None to
            reject every wrench; wrench_frames: ``(hub_frame_id, world_frame_id,
            in_orbit)``; on_wrench: called after a wrench was applied (the lockstep wakes).

    Attributes:
        rejected, accepted: commands per kind (``COMMAND_KINDS``); accepted = applied or
            superseded.
        rejection_reasons: rejected commands per reason (``'invalid command'``, ``'node
            failed'`` (``refusal``), or ``'internal error: <exception type>'``);
            last_rejection: the message of the latest rejection, or None.
        lost_supported: whether the RMW reports lost messages (the message-lost event).
        batches: bursts handled (callbacks and ``handle`` calls); busy_seconds: wall time
            spent in the command callbacks [s].
    """

    def __init__(self, node, sim, outputs, commander, clock_ns, qos, wrench=None,
                 wrench_frames=('hub', 'world', False), on_wrench=None, guard=None,
                 refusal=None, efforts=None):
        self.node = node
        self.efforts = efforts
        self.guard = guard
        self.refusal = refusal
        self.wrench = wrench
        self.wrench_frames = wrench_frames
        self.on_wrench = on_wrench
        self.sim = sim
        self.outputs = outputs
        self.commander = commander
        self.clock_ns = clock_ns
        self.rejected = {kind: 0 for kind in INPUT_KINDS}
        self.accepted = {kind: 0 for kind in INPUT_KINDS}
        self.rejection_reasons = {}
        self.last_rejection = None
        self.batches = 0
        self.busy_seconds = 0.0
        self._received = self._applied = self._superseded = 0
        self._lost = {kind: 0 for kind in INPUT_KINDS}
        self.lost_supported = True
        logger = node.get_logger()
        self._rejections = _LogLimiter(logger, REJECTION_LOG_BURST, REJECTION_LOG_PERIOD)
        self._internal = _LogLimiter(logger, 1, INTERNAL_ERROR_LOG_PERIOD)
        self.subscriptions = {}
        for kind, (rel, _) in out_mod.COMMAND_TOPICS.items():
            self.subscriptions[kind] = self._subscribe(kind, rel)

    def _subscribe(self, kind, rel):
        def on_bytes(data):
            self._on_bytes(kind, data)

        def on_lost(info):
            self._on_lost(kind, info)

        args = (MESSAGE_CLASSES[kind], rel, on_bytes, COMMAND_QOS)
        if self.lost_supported:
            try:
                return self.node.create_subscription(
                    *args, raw=True,
                    event_callbacks=SubscriptionEventCallbacks(message_lost=on_lost))
            except UnsupportedEventTypeError:
                self.lost_supported = False
        return self.node.create_subscription(*args, raw=True)

    # -- counts

    def stats(self):
        """Return the command counters (``STATS_KEYS``) as integers.

        ``commands_received``: commands taken from the topics (and the replay);
        ``commands_applied``: planned and installed; ``commands_rejected``: invalid, not
        plannable, or an internal error (see ``rejection_reasons``);
        ``commands_superseded``: valid, but replaced by a newer command of the same burst
        before taking effect; ``commands_lost``: messages the RMW reported lost (message-lost
        event), or -1 when the RMW does not support that event.
        """
        lost = sum(self._lost.values()) if self.lost_supported else -1
        return dict(zip(STATS_KEYS, (self._received, self._applied,
                                     sum(self.rejected.values()), self._superseded, lost)))

    def _reject(self, kind, exc, internal=False, reason='invalid command'):
        """Count a rejected command of ``kind`` and log the reason (rate-limited)."""
        self.rejected[kind] += 1
        topic = out_mod.COMMAND_TOPICS[kind][0][2:]
        if internal:
            reason = f'internal error: {type(exc).__name__}'
            text = (f'internal error while handling a {topic} command at t = '
                    f'{self.sim.t:g} s: {describe(exc)} (at {_where(exc)}); the '
                    f'command is rejected and the simulation goes on unchanged')
            self._internal.error((kind, type(exc).__name__), text)
            if self.guard is not None:
                self.guard.caught(self.callback_name(kind), exc, log=False)
        else:
            text = f'rejected {topic} command at t = {self.sim.t:g} s: {exc}'
            self._rejections.warning(kind, text)
        self.last_rejection = text
        self.rejection_reasons[reason] = self.rejection_reasons.get(reason, 0) + 1

    @staticmethod
    def callback_name(kind):
        """Return the name of ``kind``'s command callback (``CallbackGuard``, diagnostics)."""
        return f'the {out_mod.COMMAND_TOPICS[kind][0][2:]} command callback'

    def _callback_failed(self, kind, key, what, exc):
        """Log and count an exception that reached a command callback; never raise."""
        try:
            if self.guard is not None:
                self.guard.caught(self.callback_name(kind), exc)
            else:
                self._internal.error(key, f'internal error {what}: {describe(exc)} (at '
                                          f'{_where(exc)})')
        except Exception:                                 # noqa: B902 - the last defence
            stderr_line(f'internal error {what}: {type(exc).__name__}')

    # -- callbacks

    def _on_lost(self, kind, info):
        try:
            change = int(info.total_count_change)
            self._lost[kind] += change
            self._rejections.warning(
                ('lost', kind),
                f'the middleware reports {change} {out_mod.COMMAND_TOPICS[kind][0][2:]} '
                f'command(s) lost ({self._lost[kind]} in all)')
        except Exception as exc:                          # noqa: B902 - never escape
            self._callback_failed(kind, ('lost', type(exc).__name__),
                                  'counting lost commands', exc)

    def _on_bytes(self, kind, data):
        """Take ``data`` and every command queued behind it on this topic; handle them."""
        start = time.perf_counter()
        try:
            if self.guard is not None:
                self.guard.returned(self.callback_name(kind))
            taken = [_Taken(bytes(data))]
            taken += [_Taken(bytes(d)) for d in self._drain(kind, COMMAND_QUEUE_DEPTH - 1)]
            if len(taken) >= COMMAND_QUEUE_DEPTH:
                self._rejections.warning(
                    ('full', kind),
                    f'the {out_mod.COMMAND_TOPICS[kind][0][2:]} queue was full '
                    f'({COMMAND_QUEUE_DEPTH} commands): older commands may have been dropped '
                    f'by the middleware, which does not count them')
            self._handle_burst(kind, taken)
        except Exception as exc:                          # noqa: B902 - never escape
            self._callback_failed(kind, ('callback', type(exc).__name__),
                                  f'in the {kind} command callback', exc)
        finally:
            self.busy_seconds += time.perf_counter() - start

    def _drain(self, kind, limit):
        """Return up to ``limit`` more serialized commands already queued for ``kind``."""
        sub = self.subscriptions.get(kind)
        out = []
        if sub is None:
            return out
        try:
            with sub.handle:
                while len(out) < limit:
                    taken = sub.handle.take_message(sub.msg_type, True)
                    if taken is None:
                        break
                    out.append(taken[0])
        except Exception as exc:                          # noqa: B902 - keep what was taken
            self._callback_failed(kind, ('drain', type(exc).__name__),
                                  f'taking queued {kind} commands', exc)
        return out

    def handle(self, kind, msg, data):
        """Record a command, then apply it at the current sim time or reject it.

        ``msg``: the message, ``data``: its serialized bytes (what is recorded). Returns True
        if it was applied. A rejected command changes nothing; it is logged with the reason
        and counted per kind. Never raises (an unexpected error rejects the command).
        """
        taken = _Taken(data, msg)
        try:
            return self._handle_burst(kind, [taken]) == 1
        except Exception as exc:                          # noqa: B902 - never escape
            self._callback_failed(kind, ('handle', type(exc).__name__),
                                  f'handling a {kind} command', exc)
            return False

    def _handle_burst(self, kind, taken):
        """Record and validate every command of ``taken``, then plan the newest per hinge.

        Returns the number of commands applied. Planning from the schedules before the
        burst gives the same schedules as applying the commands one by one (module
        docstring); a command whose hinges are all taken by newer ones is superseded
        without planning.
        """
        if kind == WRENCH_KIND:
            return self._handle_wrench_burst(taken)
        if kind == EFFORT_KIND:
            return self._handle_effort_burst(taken)
        sim = self.sim
        now_ns = self.clock_ns()
        valid = []
        for item in taken:
            self._received += 1
            if self._guarded(kind, self._validate_hinge_command, kind, item, now_ns):
                valid.append(item)
        t = sim.t
        base = tuple(sim.inputs.hinge_schedules)
        schedules = list(base)
        claimed = set()
        applied = []
        for item in reversed(valid):
            hinges = item.command.hinges
            if hinges <= claimed:
                self._superseded += 1
                self.accepted[kind] += 1
                continue
            plans = self._guarded(kind, self.commander.plan, t, base, item.command)
            if plans is None:
                continue
            for i, schedule in plans.items():
                if i not in claimed:
                    schedules[i] = schedule
            claimed |= hinges
            applied.append(item)
        if applied:
            try:
                sim.set_inputs(dataclasses.replace(sim.inputs,
                                                   hinge_schedules=tuple(schedules)))
            except Exception as exc:                      # noqa: B902 - nothing changes
                for _ in applied:
                    self._reject(kind, exc, internal=True)
                return 0
        self._applied += len(applied)
        self.accepted[kind] += len(applied)
        self.batches += 1
        return len(applied)

    def _guarded(self, kind, fn, *args):
        """Return ``fn(*args)`` (True if that is None), or None after rejecting the command.

        A CommandError rejects it as invalid; any other exception as an internal error
        (counted with its type, logged once); neither escapes.
        """
        try:
            out = fn(*args)
        except CommandRefused as exc:
            self._reject(kind, exc, reason='node failed')
            return None
        except CommandError as exc:
            self._reject(kind, exc)
            return None
        except Exception as exc:                          # noqa: B902 - never escape
            self._reject(kind, exc, internal=True)
            return None
        return True if out is None else out

    def _check_refusal(self):
        """Raise CommandRefused if ``refusal`` says every command is refused now."""
        why = self.refusal() if self.refusal is not None else None
        if why:
            raise CommandRefused(why)

    def _validate_hinge_command(self, kind, item, now_ns):
        """Record ``item``, decode it (sized first if a trajectory) and validate it."""
        self.outputs.record_command(kind, item.data, now_ns)
        self._check_refusal()
        if item.msg is None:
            if kind == 'trajectory':
                count = trajectory_point_count(item.data)
                if count is not None:
                    check_trajectory_length(count)
            item.msg = deserialize_message(item.data, MESSAGE_CLASSES[kind])
        item.command = self.commander.validate(kind, command_payload(kind, item.msg, now_ns))
        model = getattr(self.sim, 'model', None)
        driven = sorted(set(model.driven_hinges) & set(item.command.hinges)) if model else ()
        if driven:
            names = ', '.join(model.hinges[k].name for k in driven)
            raise CommandError(f'hinge_{kind}: {names} is driven by its '
                               f'{model.hinges[driven[0]].drive.kind} (its angle follows '
                               f'from the drive, not from commands); command only the '
                               f'prescribed hinges')

    def _validate_wrench(self, item, now_ns):
        """Record ``item``, decode it and turn it into a ``HubWrench`` (or raise why not)."""
        self.outputs.record_command(WRENCH_KIND, item.data, now_ns)
        self._check_refusal()
        if item.msg is None:
            item.msg = deserialize_message(item.data, WrenchStamped)
        if self.wrench is None:
            raise CommandError('hub/wrench: this node takes no hub wrench')
        hub_id, world_id, in_orbit = self.wrench_frames
        item.command = wrench_from_message(item.msg, hub_id, world_id, in_orbit,
                                           self.sim.model.has_hub)
        refuse = getattr(getattr(self.sim, 'stepper', None), 'refuse_wrench', None)
        reason = refuse(item.command) if refuse is not None else None
        if reason:
            raise CommandError(f'hub/wrench: {reason}')

    def _handle_wrench_burst(self, taken):
        """Record and validate every wrench of ``taken``; hold the newest valid one.

        The older valid wrenches of a burst are superseded (they would have been held for
        no time). Returns the number applied (0 or 1).
        """
        now_ns = self.clock_ns()
        newest = None
        for item in taken:
            self._received += 1
            if not self._guarded(WRENCH_KIND, self._validate_wrench, item, now_ns):
                continue
            if newest is not None:
                self._superseded += 1
                self.accepted[WRENCH_KIND] += 1
            newest = item
        self.batches += 1
        if newest is None:
            return 0
        try:
            self.wrench.apply(newest.command, now_ns,
                              messages.stamp_to_ns(newest.msg.header.stamp))
        except Exception as exc:                          # noqa: B902 - nothing changes
            self._reject(WRENCH_KIND, exc, internal=True)
            return 0
        self._applied += 1
        self.accepted[WRENCH_KIND] += 1
        if self.on_wrench is not None:
            self.on_wrench()
        return 1

    def _validate_effort(self, item, now_ns):
        """Record ``item``, decode it and turn it into ``{hinge: torque}`` (or raise why not)."""
        self.outputs.record_command(EFFORT_KIND, item.data, now_ns)
        self._check_refusal()
        if item.msg is None:
            item.msg = deserialize_message(item.data, JointState)
        if self.efforts is None:
            raise CommandError('hinge_efforts: this node takes no hinge efforts')
        item.command = efforts_from_message(item.msg, self.sim.model)

    def _handle_effort_burst(self, taken):
        """Record and validate every effort command of ``taken``; hold them in order.

        A later command of the burst replaces an earlier one's torques for the hinges it
        names. Returns the number applied.
        """
        now_ns = self.clock_ns()
        merged = {}
        n = 0
        for item in taken:
            self._received += 1
            if not self._guarded(EFFORT_KIND, self._validate_effort, item, now_ns):
                continue
            merged.update(item.command)
            n += 1
        self.batches += 1
        if not n:
            return 0
        try:
            self.efforts.apply(merged, now_ns)
        except Exception as exc:                          # noqa: B902 - nothing changes
            for _ in range(n):
                self._reject(EFFORT_KIND, exc, internal=True)
            return 0
        self._applied += n
        self.accepted[EFFORT_KIND] += n
        return n
