"""The ``sim_node`` executable: the ROS 2 node that steps a scenario and publishes its state.

``ros2 run flex_deploy_sim sim_node --ros-args --params-file config/sim_node.yaml`` (or the
same entry point from the venv). The node wraps the ``Simulation`` façade and adds nothing to
the physics: a steady-clock timer advances whole solver steps at the requested real-time
factor, hinge commands replace the hinge schedules through ``HingeCommander``, and
:class:`flex_deploy_sim.ros.outputs.Outputs` builds, serializes, publishes and records every
message. Topics, parameters and services are listed in the README ("ROS interface").

Time: the published clock is ``offset + sim time`` [ns]; the offset grows at every reset so
``/clock`` never goes back. Every header stamp and every recorded ``log_time`` is that clock.
A command is applied at the sim time it is received, before the step that starts then; a
recorded command is re-applied (``replay_commands``) before the step that starts at its
recorded time, and a recorded reset (``~/events``) at the clock it happened, so a
re-simulation takes exactly the same steps.
"""

import argparse
from collections import deque
import dataclasses
import math
from pathlib import Path
import signal
import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType, SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from flex_deploy_sim.errors import CommandError, ConvergenceError, FlexDeployError
from flex_deploy_sim.recording.recorder import McapRecorder, read_messages, read_metadata
from flex_deploy_sim.ros import messages
from flex_deploy_sim.ros import outputs as out_mod
from flex_deploy_sim.ros.commands import COMMAND_KINDS, HingeCommander
from flex_deploy_sim.ros.replay import message_class
from flex_deploy_sim.scenario.schedules import Hold
from flex_deploy_sim.simulation import Simulation

EXIT_OK = 0
EXIT_ERROR = 1
NODE_NAME = 'sim_node'
#: Wall seconds over which the achieved real-time factor is measured.
RATE_WINDOW = 2.0

PARAMETER_HELP = """parameters (set with --ros-args -p NAME:=VALUE or --params-file FILE):
  scenario               scenario file or bundled name (read-only) [case1_2bar_L1_iratio5]
  scenario_overrides     KEY=VALUE scenario overrides, string array (read-only) [[]]
  real_time_factor       1.0 paces to the wall clock, 0.0 = as fast as possible [1.0]
  publish_period         sim seconds between published samples, >= dt [0.1]
  tick_period            wall seconds between ticks of the stepping timer [0.02]
  duration               exit after this much sim time [s]; 0.0 = run until stopped [0.0]
  auto_deploy            follow the scenario's hinge schedules, else hold [true]
  frame_id, hub_frame_id world and hub frame ids (read-only) [world, hub]
  record_path            MCAP file or folder; empty = no recording (read-only) ['']
  record_overwrite       replace an existing recording there, else refuse (read-only) [false]
  replay_commands        MCAP whose recorded commands are re-applied (read-only) ['']
  modal.n_modes          elastic modes published, 1..50 (read-only) [4]
  modal.recompute_angle  hinge motion [rad] after which the modes are recomputed [0.05]
  default_max_rate       rate limit [rad/s] of a hinge target without one [0.05]
  max_accel              acceleration limit [rad/s^2] of hinge moves [0.01]
"""


def strip_ros_args(argv):
    """Return ``argv`` without the ROS arguments (``--ros-args`` and everything after it)."""
    argv = list(argv)
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    return argv


def build_parser():
    """Return the argument parser of ``sim_node``."""
    return argparse.ArgumentParser(
        prog='sim_node',
        description='flex_deploy_sim simulation node (ROS 2): steps a scenario, publishes '
                    'its state, takes hinge commands, records MCAP.',
        epilog=(PARAMETER_HELP + '\nROS arguments go after --ros-args, e.g. '
                '--ros-args --params-file config/sim_node.yaml'),
        formatter_class=argparse.RawDescriptionHelpFormatter)


class NodeConfigError(FlexDeployError, ValueError):
    """A parameter of the node is invalid (the message names it, its value and the range)."""


# ----------------------------------------------------------------------------------------------
# Parameters
# ----------------------------------------------------------------------------------------------

INF = float('inf')


@dataclasses.dataclass(frozen=True)
class ParameterSpec:
    """One node parameter: default, ROS type name, description, range, read-only flag.

    ``low``/``high``: the closed range of a number; ``strict_low``: the value must be
    greater than ``low`` (checked by :func:`check_parameter`; the descriptor holds the
    closed range).
    """

    name: str
    default: object
    kind: str            # 'string', 'double', 'integer', 'bool', 'string_array'
    description: str
    low: float = None
    high: float = None
    strict_low: bool = False
    read_only: bool = False


PARAMETERS = (
    ParameterSpec('scenario', 'case1_2bar_L1_iratio5', 'string',
                  'scenario file path, or the name of a bundled scenario', read_only=True),
    ParameterSpec('scenario_overrides', [], 'string_array',
                  'KEY=VALUE overrides of the scenario (dotted key paths, YAML values)',
                  read_only=True),
    ParameterSpec('real_time_factor', 1.0, 'double',
                  'sim seconds per wall second; 0 = as fast as possible', 0.0, INF),
    ParameterSpec('publish_period', 0.1, 'double',
                  'sim seconds between published samples; snapped to whole solver steps, '
                  'must be >= the solver step', 0.0, INF, strict_low=True),
    ParameterSpec('tick_period', 0.02, 'double',
                  'wall seconds between ticks of the stepping timer (steady clock)', 0.0,
                  10.0, strict_low=True),
    ParameterSpec('duration', 0.0, 'double',
                  'exit cleanly after this much sim time [s]; 0 = run until stopped', 0.0,
                  INF),
    ParameterSpec('auto_deploy', True, 'bool',
                  "follow the scenario's hinge schedules from t = 0 (true) or hold the "
                  'initial hinge angles and wait for commands (false); applies at start and '
                  'at every reset'),
    ParameterSpec('frame_id', 'world', 'string',
                  'world frame id (N, or the orbit frame O in orbit)', read_only=True),
    ParameterSpec('hub_frame_id', 'hub', 'string', 'hub body frame id (B)', read_only=True),
    ParameterSpec('record_path', '', 'string',
                  'MCAP file (.mcap) or bag folder to record to; empty = no recording',
                  read_only=True),
    ParameterSpec('record_overwrite', False, 'bool',
                  'let record_path replace an existing recording (false: refuse to start)',
                  read_only=True),
    ParameterSpec('replay_commands', '', 'string',
                  'an MCAP recording whose hinge commands are re-applied at their sim times',
                  read_only=True),
    ParameterSpec('modal.n_modes', 4, 'integer', 'elastic modes published', 1, 50,
                  read_only=True),
    ParameterSpec('modal.recompute_angle', 0.05, 'double',
                  'hinge motion [rad] since the last modes after which they are recomputed',
                  0.0, INF, strict_low=True),
    ParameterSpec('default_max_rate', 0.05, 'double',
                  'rate limit [rad/s] of a hinge target given without one', 0.0, INF,
                  strict_low=True),
    ParameterSpec('max_accel', 0.01, 'double',
                  'acceleration limit [rad/s^2] of every planned hinge move', 0.0, INF,
                  strict_low=True),
)
SPECS = {spec.name: spec for spec in PARAMETERS}


def check_parameter(name, value):
    """Return ``value`` of parameter ``name`` checked (numbers finite, in range), or raise.

    Raises NodeConfigError naming the parameter, the value and what is allowed.
    """
    spec = SPECS[name]
    if spec.kind in ('double', 'integer'):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise NodeConfigError(f'parameter {name} must be a number, got {value!r}')
        if isinstance(value, float) and math.isnan(value):
            raise NodeConfigError(f'parameter {name} must not be NaN')
        low_ok = value > spec.low if spec.strict_low else value >= spec.low
        if not low_ok or value > spec.high:
            lo = '(' if spec.strict_low else '['
            raise NodeConfigError(f'parameter {name} must be in {lo}{spec.low}, {spec.high}], '
                                  f'got {value!r}')
        if spec.kind == 'double' and math.isinf(value) and spec.high == INF:
            raise NodeConfigError(f'parameter {name} must be finite, got {value!r}')
    if spec.kind == 'string_array':
        value = list(value)
    return value


# ----------------------------------------------------------------------------------------------
# The node
# ----------------------------------------------------------------------------------------------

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


MESSAGE_CLASSES = {'events': String, 'targets': JointState, 'trajectory': JointTrajectory,
                   'array': Float64MultiArray}
ROS_TYPES = {'string': ParameterType.PARAMETER_STRING,
             'double': ParameterType.PARAMETER_DOUBLE,
             'integer': ParameterType.PARAMETER_INTEGER,
             'bool': ParameterType.PARAMETER_BOOL,
             'string_array': ParameterType.PARAMETER_STRING_ARRAY}


def descriptor(spec):
    """Return the ``ParameterDescriptor`` of a ``ParameterSpec`` (type, range, read-only)."""
    d = ParameterDescriptor(type=ROS_TYPES[spec.kind], description=spec.description,
                            read_only=spec.read_only)
    if spec.kind == 'double' and spec.low is not None:
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    if spec.kind == 'integer' and spec.low is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                        step=1)]
    return d


class SimNode(Node):
    """Step a scenario on a steady-clock timer; publish, record, take hinge commands.

    Keyword arguments go to ``rclpy.node.Node`` (``context``, ``parameter_overrides``,
    ``namespace``). Raises NodeConfigError (a bad parameter), ScenarioError or
    RecordingError at construction; the node is destroyed first.

    Attributes (read by tests and the bench): ``sim``, ``outputs``, ``paused``,
    ``failure`` (the error text of a failed step, or None), ``done`` (duration
    reached), ``rejected`` and ``accepted`` (per command kind), ``replayed``.
    """

    def __init__(self, node_name=NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        self.outputs = None
        try:
            self._setup()
        except BaseException:
            self.close()
            self.destroy_node()
            raise

    # -- set-up

    def _setup(self):
        self.cfg = self._declare_parameters()
        cfg = self.cfg
        self.sim = Simulation(cfg['scenario'], cfg['scenario_overrides'] or None)
        self._check_publish_period(cfg['publish_period'])
        self.commander = self._make_commander(cfg['default_max_rate'], cfg['max_accel'])
        self.paused = False
        self.failure = None
        self.done = False
        self.rejected = {kind: 0 for kind in COMMAND_KINDS}
        self.accepted = {kind: 0 for kind in COMMAND_KINDS}
        self.replayed = 0
        self.steps = 0
        self._offset_ns = 0
        self._last_clock_ns = -1
        self._initial_published = False
        self._apply_auto_deploy()
        self._L0 = self.sim.observe().angular_momentum_N.copy()
        self._replay = self._load_replay(cfg['replay_commands'])
        self._replay_index = 0

        names = out_mod.topic_names(resolve=self.resolve_topic_name)
        qos = QoSProfile(depth=out_mod.QOS_DEPTH)
        publishers = {}
        for key, (rel, _) in {**out_mod.STATE_TOPICS, **out_mod.EVENT_TOPICS}.items():
            msg_class = message_class(out_mod.topic_type(key))
            publishers[key] = self.create_publisher(msg_class, rel, qos)
        recorder = None
        if cfg['record_path']:
            recorder = McapRecorder(
                cfg['record_path'],
                metadata=out_mod.recording_metadata(self.sim, self._parameter_strings()),
                overwrite=cfg['record_overwrite'])
        self.outputs = out_mod.Outputs(
            self.sim, cfg['frame_id'], cfg['hub_frame_id'], names=names,
            publishers=publishers, recorder=recorder, n_modes=cfg['modal.n_modes'],
            recompute_angle=cfg['modal.recompute_angle'])
        self._recording_reported = False
        for kind, (rel, _) in out_mod.COMMAND_TOPICS.items():
            self.create_subscription(
                MESSAGE_CLASSES[kind], rel,
                lambda data, kind=kind: self._on_command_bytes(kind, data), qos, raw=True)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/pause', self._on_pause)

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._anchor = None          # (wall s, clock s) of the pacing anchor
        self._behind_since = None    # wall s of the last re-anchoring when behind
        self._window = deque()        # (wall s, clock s) per tick
        self.achieved_rtf = None
        self.behind = False
        self._timer = self.create_timer(cfg['tick_period'], self._on_tick,
                                        clock=self._steady)
        self._kick = self.create_guard_condition(self._on_tick)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f'scenario {self.sim.scenario.name} ({self.sim.scenario.model}, dt = '
            f'{self.sim.dt:g} s), real_time_factor {cfg["real_time_factor"]:g}, publishing '
            f'every {self._publish_every} steps'
            + (f', recording to {recorder.path}' if recorder else '')
            + (f', replaying {len(self._replay)} commands' if self._replay else ''))

    def _declare_parameters(self):
        cfg = {}
        for spec in PARAMETERS:
            d = descriptor(spec)
            if spec.kind == 'string_array':
                # An empty list cannot carry its type: declare the type, default []. An
                # empty override (which rclpy would retype as BYTE_ARRAY) is the default.
                given = self._parameter_overrides.get(spec.name)
                if given is not None and given.value is not None and len(given.value) == 0:
                    del self._parameter_overrides[spec.name]
                param = self.declare_parameter(spec.name, Parameter.Type.STRING_ARRAY, d)
                value = param.value if param.type_ != Parameter.Type.NOT_SET else []
            else:
                value = self.declare_parameter(spec.name, spec.default, d).value
            cfg[spec.name] = check_parameter(spec.name, value)
        return cfg

    def _parameter_strings(self):
        return {name: str(value) for name, value in self.cfg.items()}

    def _check_publish_period(self, period):
        dt = self.sim.dt
        steps = round(period / dt)
        if period < dt * (1.0 - 1e-9) or steps < 1:
            raise NodeConfigError(
                f'parameter publish_period must be >= the solver step dt = {dt:g} s, got '
                f'{period!r}')
        return steps

    @property
    def _publish_every(self):
        return self._check_publish_period(self.cfg['publish_period'])

    def _make_commander(self, max_rate, max_accel):
        model = self.sim.model
        return HingeCommander(model.hinge_names, [h.limits for h in model.hinges],
                              max_rate, max_accel)

    def _apply_auto_deploy(self):
        if self.cfg['auto_deploy']:
            return
        angles = self.sim.inputs.hinge_motion(self.sim.t)[0]
        holds = tuple(Hold(float(a)) for a in angles)
        self.sim.set_inputs(dataclasses.replace(self.sim.inputs, hinge_schedules=holds))

    def _load_replay(self, path):
        """Return the recorded commands of ``path`` as ``[(log ns, kind, msg, data)]``."""
        if not path:
            return []
        if not Path(path).exists():
            raise NodeConfigError(f'parameter replay_commands: no such file {path!r}')
        wanted = {}
        for kind, (rel, msg_type) in {**out_mod.COMMAND_TOPICS, **out_mod.EVENT_TOPICS}.items():
            wanted[rel[1:]] = (kind, msg_type)   # '/hinge_targets', '/events'
        out = []
        for topic, msg_type, log_ns, data, _ in read_messages(path):
            for suffix, (kind, expected) in wanted.items():
                if topic.endswith(suffix) and msg_type == expected:
                    msg = deserialize_message(data, MESSAGE_CLASSES[kind])
                    out.append((int(log_ns), kind, msg, bytes(data)))
        out.sort(key=lambda item: item[0])     # stable: file order at equal times
        recorded = read_metadata(path).get('scenario', {}).get('yaml')
        current = out_mod.recording_metadata(self.sim, {})['scenario']['yaml']
        if recorded is not None and recorded != current:
            self.get_logger().warning(
                f'replay_commands: {path} was recorded with another scenario; the states '
                f'will differ from the recording')
        return out

    # -- time

    def clock_ns(self):
        """Return the published clock [ns]: the reset offset plus the sim time."""
        return self._offset_ns + messages.seconds_to_ns(self.sim.t)

    def _wall(self):
        return self._steady.now().nanoseconds * 1e-9

    def _duration_reached(self):
        duration = self.cfg['duration']
        return duration > 0.0 and self.clock_ns() >= messages.seconds_to_ns(duration) - (
            messages.seconds_to_ns(1e-9 * self.sim.dt))

    # -- stepping

    def _on_tick(self):
        """Advance whole steps towards the paced target, for at most one tick's wall budget.

        If the budget ran out with work still due (real_time_factor 0, or behind), the
        guard condition is triggered so the executor comes back as soon as it has served
        the other ready callbacks: waiting for the timer instead would idle, since a timer
        whose callback overran its period skips to the next period boundary.
        """
        if not self._initial_published:
            self._publish_initial()
        if self.paused or self.failure is not None or self.done:
            return
        start = self._wall()
        rtf = self.cfg['real_time_factor']
        budget = self.cfg['tick_period']
        dt = self.sim.dt
        if self._anchor is None:
            self._anchor = (start, self.clock_ns() * 1e-9)
        target = self._anchor[1] + (start - self._anchor[0]) * rtf
        while True:
            if self._duration_reached():
                self._finish()
                break
            if rtf > 0.0 and self.clock_ns() * 1e-9 + dt > target + 1e-9 * dt:
                break
            if not self._advance():
                break
            if self._wall() - start >= budget:
                if not self.done:
                    self._kick.trigger()
                break
        if self._anchor is None:        # a failed step restarted the pacing
            return
        now = self._wall()
        clock_s = self.clock_ns() * 1e-9
        # Measured over at least ten steps' worth of wall time, so that whole-step pacing
        # does not show up as a wrong factor.
        window = max(RATE_WINDOW, 10.0 * dt / rtf) if rtf > 0.0 else RATE_WINDOW
        if rtf > 0.0:
            lag = self._anchor[1] + (now - self._anchor[0]) * rtf - clock_s
            if lag > dt + rtf * budget:      # behind: no backlog, pace from here
                self._anchor = (now, clock_s)
                self._behind_since = now
            # Behind while a re-anchoring happened within the window.
            self.behind = (self._behind_since is not None
                           and now - self._behind_since <= window)
        self._window.append((now, clock_s))
        while self._window and now - self._window[0][0] > window:
            self._window.popleft()
        first = self._window[0]
        if now - first[0] > 0.2:
            self.achieved_rtf = (clock_s - first[1]) / (now - first[0])

    def _restart_pacing(self):
        self._anchor = None
        self._behind_since = None
        self._window.clear()
        self.achieved_rtf = None
        self.behind = False

    def _advance(self):
        """Take one solver step (after due replayed commands); return False on failure."""
        self._apply_due_replay()
        try:
            self.sim.advance()
        except ConvergenceError as exc:
            self._fail(exc)
            return False
        self.steps += 1
        ns = self.clock_ns()
        self._publish_clock(ns)
        if self.sim.state.step_index % self._publish_every == 0 or self._duration_reached():
            self._publish_sample(self.sim.observe(), ns)
        return True

    def _publish_clock(self, ns):
        if ns > self._last_clock_ns:
            self.outputs.publish_clock(ns)
            self._last_clock_ns = ns

    def _publish_initial(self):
        self._initial_published = True
        ns = self.clock_ns()
        self._publish_clock(ns)
        self._publish_sample(self.sim.observe(), ns)

    def _publish_sample(self, obs, ns):
        self.outputs.publish_sample(obs, ns)
        self._publish_diagnostics(obs, ns)

    def _publish_diagnostics(self, obs=None, ns=None):
        obs = self.sim.observe() if obs is None else obs
        ns = self.clock_ns() if ns is None else ns
        rtf = self.cfg['real_time_factor']
        if self.failure is not None:
            level, message = 'error', f'solver failed: {self.failure}'
        elif self.outputs.recording_error is not None:
            level, message = 'warn', self.outputs.recording_error
        elif self.behind:
            level, message = 'warn', 'behind the requested real-time factor'
        elif self.paused:
            level, message = 'ok', 'paused'
        elif self.done:
            level, message = 'ok', 'duration reached'
        else:
            level, message = 'ok', 'running'
        achieved = 'n/a' if self.achieved_rtf is None else float(self.achieved_rtf)
        values = [('real time factor (requested)', float(rtf)),
                  ('real time factor (achieved)', achieved),
                  ('state', message if level != 'error' else 'failed')]
        values += out_mod.solver_values(obs, self._L0)
        values += [(f'rejected commands ({k})', n) for k, n in self.rejected.items()]
        values += [(f'accepted commands ({k})', n) for k, n in self.accepted.items()]
        values += [('replayed commands', self.replayed),
                   ('modal recomputations', self.outputs.modal.recomputations)]
        self.outputs.publish_diagnostics(ns, level, message, values)
        if self.outputs.recording_error is not None and not self._recording_reported:
            self._recording_reported = True
            self.get_logger().error(self.outputs.recording_error + '; the simulation goes on')

    def _fail(self, exc):
        self.failure = str(exc)
        self.get_logger().error(f'solver step failed, the node stops advancing (call '
                                f'~/reset to recover): {exc}')
        self._publish_diagnostics()
        if self.outputs.recorder is not None and self.outputs.recorder.is_open:
            self.outputs.close()
            self.get_logger().info(f'recording {self.outputs.recorder.path} finished after '
                                   f'the solver failure')
        self._restart_pacing()

    def _finish(self):
        if not self.done:
            self.done = True
            self._publish_diagnostics()
            self.get_logger().info(f'duration {self.cfg["duration"]:g} s reached at sim '
                                   f'time {self.sim.t:g} s')

    # -- commands

    def _apply_due_replay(self):
        """Re-apply the recorded commands and resets that are due at the current clock."""
        while (self._replay_index < len(self._replay)
               and self._replay[self._replay_index][0] <= self.clock_ns()):
            _, kind, msg, data = self._replay[self._replay_index]
            self._replay_index += 1
            self.replayed += 1
            if kind != 'events':
                self.handle_command(kind, msg, data)
            elif msg.data == 'reset':
                self.reset()

    def _on_command_bytes(self, kind, data):
        msg = deserialize_message(data, MESSAGE_CLASSES[kind])
        self.handle_command(kind, msg, data)

    def handle_command(self, kind, msg, data):
        """Record a command, then apply it at the current sim time or reject it.

        Returns True if it was applied. A rejected command changes nothing; it is logged
        with the reason and counted per kind.
        """
        self.outputs.record_command(kind, data, self.clock_ns())
        try:
            schedules = self.commander.apply_targets(
                self.sim.t, self.sim.inputs.hinge_schedules, kind,
                command_payload(kind, msg, self.clock_ns()))
        except CommandError as exc:
            self.rejected[kind] += 1
            self.get_logger().warning(f'rejected {out_mod.COMMAND_TOPICS[kind][0][2:]} '
                                      f'command at t = {self.sim.t:g} s: {exc}')
            return False
        self.sim.set_inputs(dataclasses.replace(self.sim.inputs, hinge_schedules=schedules))
        self.accepted[kind] += 1
        return True

    # -- services

    def _on_reset(self, request, response):
        response.message = self.reset()
        response.success = True
        return response

    def reset(self):
        """Return to the scenario's initial state; the clock goes on. Return a report.

        The reset is published and recorded on ``~/events`` at the clock it happened, so a
        re-simulation (``replay_commands``) repeats it there.
        """
        last = max(self._last_clock_ns, self.clock_ns())
        self.outputs.publish_event('reset', last)
        self.sim.reset()
        self._apply_auto_deploy()
        self._offset_ns = last + messages.seconds_to_ns(self.sim.dt)
        self.failure = None
        self.done = False
        self.outputs.modal.reset()
        self._restart_pacing()
        self._publish_initial()
        message = (f'reset to the initial state of {self.sim.scenario.name}; '
                   f'clock continues at {self._offset_ns * 1e-9:.9g} s')
        self.get_logger().info(message)
        return message

    def _on_pause(self, request, response):
        self.paused = bool(request.data)
        self._restart_pacing()
        response.success = True
        response.message = (f'{"paused" if self.paused else "running"} at sim time '
                            f'{self.sim.t:g} s')
        self._publish_diagnostics()
        return response

    # -- parameters at runtime

    def _on_set_parameters(self, params):
        updates = {}
        try:
            for p in params:
                if p.name not in SPECS:
                    continue
                value = check_parameter(p.name, p.value)
                if p.name == 'publish_period':
                    self._check_publish_period(value)
                updates[p.name] = value
            if 'default_max_rate' in updates or 'max_accel' in updates:
                commander = self._make_commander(
                    updates.get('default_max_rate', self.cfg['default_max_rate']),
                    updates.get('max_accel', self.cfg['max_accel']))
            else:
                commander = self.commander
        except (NodeConfigError, CommandError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.cfg.update(updates)
        self.commander = commander
        if 'tick_period' in updates:
            self._timer.timer_period_ns = int(round(updates['tick_period'] * 1e9))
        if 'modal.recompute_angle' in updates:
            self.outputs.modal.recompute_angle = updates['modal.recompute_angle']
        if 'real_time_factor' in updates:
            self._restart_pacing()
        return SetParametersResult(successful=True)

    # -- end

    def close(self):
        """Finish the recording (idempotent); return True if it ended properly."""
        if self.outputs is None:
            return True
        return self.outputs.close()

    def destroy_node(self):
        """Finish the recording, then destroy the node."""
        self.close()
        return super().destroy_node()


def run(argv):
    """Initialise rclpy with ``argv``, spin a ``SimNode`` until done or stopped; exit code.

    SIGINT and SIGTERM end the run between two callbacks, never inside one. rclpy's own
    handlers (Jazzy) shut the context down from the signal, so a timer callback that is
    publishing at that moment fails ("publisher's context is invalid"), and Python's SIGINT
    handler raises KeyboardInterrupt anywhere, possibly while a message is being recorded.
    So rclpy is initialised without signal handlers and two Python handlers only ask the
    loop to stop; the loop then ends, the recording is finished in ``finally`` and the
    context is shut down. ``ExternalShutdownException`` still ends the loop if something
    else shuts the context down.
    """
    stop = []

    def request_stop(signum, frame):
        stop.append(signum)

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        try:
            node = SimNode()
        except (FlexDeployError, InvalidParameterTypeException,
                InvalidParameterValueException) as exc:
            get_logger(NODE_NAME).error(f'cannot start: {exc}')
            return EXIT_ERROR
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not node.done and not stop:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            ok = node.close()
            if node.outputs is not None and node.outputs.recorder is not None:
                rec = node.outputs.recorder
                status = 'finished' if ok else f'ended early: {node.outputs.recording_error}'
                print(f'sim_node: recording {rec.path} {status} ({rec.message_count} '
                      f'messages)', file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return EXIT_OK


def main(argv=None):
    """Run ``sim_node`` until its duration is reached, Ctrl-C or SIGTERM (exit 0).

    ``--help`` prints the usage without starting ROS. A bad parameter or scenario at
    start-up is logged and gives exit code 1.
    """
    if argv is None:
        argv = sys.argv[1:]
    build_parser().parse_args(strip_ros_args(argv))
    return run(['sim_node'] + list(argv))


if __name__ == '__main__':
    sys.exit(main())
