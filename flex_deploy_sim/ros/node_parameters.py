"""The parameters of ``sim_node``: what each one is, declaring them, checking their values.

``PARAMETERS`` lists every parameter once (default, ROS type, description, range, read-only;
docs/reference.md, "Parameters"). ``declare_parameters`` declares them on the node and
returns their checked start values; ``checked_updates`` checks a runtime ``set_parameters``
request the same way (``SimNode`` then hands the accepted values to the parts they
concern). A bad value raises ``NodeConfigError`` naming the parameter, the value and what
is allowed.
"""

import dataclasses
import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from flex_deploy_sim.errors import FlexDeployError

INF = float('inf')
#: The largest time a time parameter may hold [s] (about 31.7 years): its nanoseconds, and
#: the clock they are added to, stay well inside a signed 64-bit integer.
MAX_SECONDS = 1.0e9

PARAMETER_HELP = """parameters (set with --ros-args -p NAME:=VALUE or --params-file FILE):
  scenario               scenario file or bundled name (read-only) [case1_2bar_L1_iratio5]
  scenario_overrides     KEY=VALUE scenario overrides, string array (read-only) [[]]
  real_time_factor       1.0 paces to the wall clock, 0.0 = as fast as possible [1.0]
  publish_period         sim seconds between published samples, >= dt [0.1]
  tick_period            wall seconds between ticks of the stepping timer [0.02]
  duration               exit after this much sim time [s]; 0.0 = run until stopped [0.0]
  auto_deploy            follow the scenario's hinge schedules, else hold [true]
  frame_id, hub_frame_id world and hub frame ids (read-only) [world, hub]
  inertial_frame_id, orbit_frame_id
                         N and the orbit frame O (read-only) [inertial, lvlh]
  bar_frame_prefix       prefix of <bar>_root, _tip, _mount (read-only) ['']
  record_path            MCAP file or folder; empty = no recording (read-only) ['']
  record_overwrite       replace an existing recording there, else refuse (read-only) [false]
  record_flush_period    wall seconds between forced chunk ends of the recording; 0 = only
                         when a chunk is full (read-only) [1.0]
  exit_on_failure        after a failed step or recording: finish the recording and exit
                         with code 1 [true if duration > 0 at start, else false]
  replay_commands        MCAP whose recorded commands are re-applied (read-only) ['']
  modal.n_modes          elastic modes published, 1..50 (read-only) [4]
  modal.recompute_angle  hinge motion [rad] after which the modes are recomputed [0.05]
  default_max_rate       rate limit [rad/s] of a hinge target without one, 1e-6..1e3 [0.05]
  max_accel              acceleration limit [rad/s^2] of hinge moves, 1e-6..1e6 [0.01]
  max_jerk               jerk limit [rad/s^3] of hinge moves; 0 = max_accel**2 /
                         default_max_rate [0.0]
  diagnostics_period     wall s between diagnostic statuses; 0 = every sample [1.0]
  wrench_timeout         sim s a ~/hub/wrench is held before it drops to zero; 0 = never [0.0]
  wrench_lockstep        wait for a ~/hub/wrench answering each sample [false]
  effort_timeout         sim s a ~/hinge_efforts torque is held; 0 = never [0.0]
  lockstep_timeout       wall s the lockstep waits before it steps on (WARN) [1.0]
"""


class NodeConfigError(FlexDeployError, ValueError):
    """A parameter of the node is invalid (the message names it, its value and the range)."""


@dataclasses.dataclass(frozen=True)
class ParameterSpec:
    """One node parameter: default, ROS type name, description, range, read-only flag.

    ``low``/``high``: the closed range of a number; ``strict_low``: the value must be
    greater than ``low`` (checked by :func:`check_parameter`; the descriptor's range then
    starts at the next double above ``low``).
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
                  'must be >= the solver step', 0.0, MAX_SECONDS, strict_low=True),
    ParameterSpec('tick_period', 0.02, 'double',
                  'wall seconds between ticks of the stepping timer (steady clock)', 0.0,
                  10.0, strict_low=True),
    ParameterSpec('duration', 0.0, 'double',
                  'exit cleanly after this much sim time [s]; 0 = run until stopped', 0.0,
                  MAX_SECONDS),
    ParameterSpec('auto_deploy', True, 'bool',
                  "follow the scenario's hinge schedules from t = 0 (true) or hold the "
                  'initial hinge angles and wait for commands (false); applies at start and '
                  'at every reset'),
    ParameterSpec('frame_id', 'world', 'string',
                  'world frame id (N, or the orbit frame O in orbit)', read_only=True),
    ParameterSpec('hub_frame_id', 'hub', 'string', 'hub body frame id (B)', read_only=True),
    ParameterSpec('inertial_frame_id', 'inertial', 'string',
                  'inertial frame id (N; /tf_static alias of the world frame without an '
                  'orbit, on /tf in orbit)', read_only=True),
    ParameterSpec('orbit_frame_id', 'lvlh', 'string',
                  'orbit frame id (O, LVLH; /tf_static alias of the world frame in orbit)',
                  read_only=True),
    ParameterSpec('bar_frame_prefix', '', 'string',
                  "prefix of the bars' frame ids (<prefix><bar>_root, _tip, _mount)",
                  read_only=True),
    ParameterSpec('record_path', '', 'string',
                  'MCAP file (.mcap) or bag folder to record to; empty = no recording',
                  read_only=True),
    ParameterSpec('record_overwrite', False, 'bool',
                  'let record_path replace an existing recording (false: refuse to start)',
                  read_only=True),
    ParameterSpec('record_flush_period', 1.0, 'double',
                  'wall seconds after which the recording writes out its current chunk, so '
                  'that a crash (kill -9) loses at most that; 0 = only when a chunk is full',
                  0.0, MAX_SECONDS, read_only=True),
    # default None: true when ``duration`` > 0 at start, else false (declare_parameters).
    ParameterSpec('exit_on_failure', None, 'bool',
                  'after a failed solver step or a failed recording write: finish the '
                  'recording and exit with code 1 (default: true when duration > 0 at '
                  'start, else false)'),
    ParameterSpec('replay_commands', '', 'string',
                  'an MCAP recording whose hinge commands are re-applied at their sim times',
                  read_only=True),
    ParameterSpec('modal.n_modes', 4, 'integer', 'elastic modes published', 1, 50,
                  read_only=True),
    ParameterSpec('modal.recompute_angle', 0.05, 'double',
                  'hinge motion [rad] since the last modes after which they are recomputed',
                  0.0, INF, strict_low=True),
    ParameterSpec('default_max_rate', 0.05, 'double',
                  'rate limit [rad/s] of a hinge target given without one', 1e-6, 1e3),
    ParameterSpec('max_accel', 0.01, 'double',
                  'acceleration limit [rad/s^2] of every planned hinge move', 1e-6, 1e6),
    ParameterSpec('max_jerk', 0.0, 'double',
                  'jerk limit [rad/s^3] of every planned hinge move; 0 = max_accel**2 / '
                  'default_max_rate (the acceleration ramps to max_accel in the time '
                  'max_accel takes to reach default_max_rate)', 0.0, 1e12),
    ParameterSpec('diagnostics_period', 1.0, 'double',
                  'wall seconds between diagnostic statuses published with the samples (a '
                  'status also goes out at once when its level changes, and on events); 0 = '
                  'with every sample', 0.0, 3600.0),
    ParameterSpec('wrench_timeout', 0.0, 'double',
                  'sim seconds a ~/hub/wrench is held without a newer one before it drops '
                  'to zero (WARN); 0 = held until the next', 0.0, MAX_SECONDS),
    ParameterSpec('effort_timeout', 0.0, 'double',
                  'sim seconds a ~/hinge_efforts torque is held without a newer one before '
                  "the motor goes back to its drive's own torque (WARN); 0 = held until the "
                  'next', 0.0, MAX_SECONDS),
    ParameterSpec('wrench_lockstep', False, 'bool',
                  'after each published sample, wait for a ~/hub/wrench stamped at that '
                  'sample (a controller in the loop: one sample of delay at any pace)'),
    ParameterSpec('lockstep_timeout', 1.0, 'double',
                  'wall seconds the lockstep waits for a wrench before it steps on (WARN)',
                  0.0, 3600.0, strict_low=True),
)
SPECS = {spec.name: spec for spec in PARAMETERS}
ROS_TYPES = {'string': ParameterType.PARAMETER_STRING,
             'double': ParameterType.PARAMETER_DOUBLE,
             'integer': ParameterType.PARAMETER_INTEGER,
             'bool': ParameterType.PARAMETER_BOOL,
             'string_array': ParameterType.PARAMETER_STRING_ARRAY}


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


def publish_steps(period, dt):
    """Return the solver steps between published samples: ``publish_period`` [s] / ``dt`` [s].

    Rounded to whole steps; raises NodeConfigError when the period is shorter than a step
    or not a finite number of seconds up to ``MAX_SECONDS``.
    """
    if not (isinstance(period, (int, float)) and dt * (1.0 - 1e-9) <= period <= MAX_SECONDS):
        raise NodeConfigError(
            f'parameter publish_period must be in [{dt:g}, {MAX_SECONDS:g}] s (at least the '
            f'solver step dt = {dt:g} s), got {period!r}')
    return max(1, round(period / dt))


def descriptor(spec):
    """Return the ``ParameterDescriptor`` of a ``ParameterSpec`` (type, range, read-only)."""
    d = ParameterDescriptor(type=ROS_TYPES[spec.kind], description=spec.description,
                            read_only=spec.read_only)
    if spec.kind == 'double' and spec.low is not None:
        # FloatingPointRange is closed: a strict lower bound starts at the next double up,
        # so that what the descriptor allows is what check_parameter accepts.
        low = math.nextafter(float(spec.low), INF) if spec.strict_low else float(spec.low)
        d.floating_point_range = [FloatingPointRange(
            from_value=low, to_value=float(spec.high), step=0.0)]
        bound = '>' if spec.strict_low else '>='
        d.additional_constraints = (f'{bound} {spec.low:g}' + (
            f' and <= {spec.high:g}' if spec.high != INF else ''))
    if spec.kind == 'integer' and spec.low is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                        step=1)]
    return d


def declare_parameters(node):
    """Declare every parameter on ``node``; return ``{name: checked value}``.

    Raises NodeConfigError for a bad value (overrides and parameter files included).
    """
    cfg = {}
    for spec in PARAMETERS:
        d = descriptor(spec)
        if spec.kind == 'string_array':
            value = _declare_string_array(node, spec.name, spec.default, d)
        else:
            value = node.declare_parameter(spec.name, default_value(spec, cfg), d).value
        cfg[spec.name] = check_parameter(spec.name, value)
    return cfg


def _declare_string_array(node, name, default, descriptor):
    """Declare a string-array parameter that holds a value even when empty; return it.

    rclpy types a value from the value itself, and an empty list has no element type (it
    becomes a byte array), so ``declare_parameter(name, [])`` cannot declare an empty string
    array, and declaring the type alone leaves the parameter unset: ``get_parameters`` then
    answers with no value, and ``ros2 param dump`` writes ``# Parameter not set``. The
    parameter is declared here with an explicitly typed ``Parameter`` (the override's strings,
    or ``default``), through the same internal call ``declare_parameters`` ends in. An empty
    override (a parameter file's ``[]``, which rclpy reads as a byte array) is the default.
    """
    given = node._parameter_overrides.get(name)
    value = list(default)
    if given is not None and given.value is not None:
        if isinstance(given.value, (str, bool, int, float)):
            raise NodeConfigError(f'parameter {name} must be a list of strings, got '
                                  f'{given.value!r} (of type {type(given.value).__name__}), e.g. '
                                  f'{name}:=[duration=10.0]')
        if len(given.value) and not all(isinstance(v, str) for v in given.value):
            raise NodeConfigError(f'parameter {name} must be a list of strings, got '
                                  f'{list(given.value)!r}')
        value = [str(v) for v in given.value]
    if name in node._parameters:
        raise NodeConfigError(f'parameter {name} is already declared')
    node._declare_parameter_common(
        [Parameter(name, Parameter.Type.STRING_ARRAY, value)], {name: descriptor})
    return node.get_parameter(name).value


def default_value(spec, cfg):
    """Return the default of ``spec`` given the values declared before it (``cfg``).

    ``exit_on_failure`` defaults to ``duration > 0`` (a scripted run); every other
    parameter to its ``ParameterSpec.default``.
    """
    if spec.name == 'exit_on_failure':
        return bool(cfg['duration'] > 0.0)
    return spec.default


def checked_updates(params, dt):
    """Return ``{name: checked value}`` of the node's parameters among ``params``.

    ``params``: the ``rclpy.parameter.Parameter`` list of a ``set_parameters`` request
    (names that are not the node's are left out); ``dt``: the solver step [s], the lower
    bound of ``publish_period``. Raises NodeConfigError for the first bad value.
    """
    updates = {}
    for p in params:
        if p.name not in SPECS:
            continue
        value = check_parameter(p.name, p.value)
        if p.name == 'publish_period':
            publish_steps(value, dt)
        updates[p.name] = value
    return updates


def parameter_strings(cfg):
    """Return the parameter values as strings (the recording's ``parameters`` metadata)."""
    return {name: str(value) for name, value in cfg.items()}


def frame_names(cfg, scenario):
    """Return the ``tf_frames.FrameNames`` of the node's parameters, checked.

    Raises:
        NodeConfigError: a frame id that is empty, or shared by two frames (each frame id
            names one frame: world, hub, inertial, orbit, every bar's root, tip and mount).
    """
    from flex_deploy_sim.ros.tf_frames import FrameNames
    frames = FrameNames(cfg['frame_id'], cfg['hub_frame_id'], cfg['inertial_frame_id'],
                        cfg['orbit_frame_id'], cfg['bar_frame_prefix'])
    named = {}
    keys = ('frame_id', 'hub_frame_id', 'inertial_frame_id', 'orbit_frame_id')
    for key, value in zip(keys, frames.all()):
        if not value:
            raise NodeConfigError(f'parameter {key} must not be empty')
        named.setdefault(value, []).append(f'parameter {key}')
    for bar in scenario.bars:
        for end in ('root', 'tip', 'mount'):
            named.setdefault(frames.bar(bar.name, end), []).append(
                f'bar {bar.name!r} ({end})')
    for value, users in named.items():
        if len(users) > 1:
            raise NodeConfigError(f'frame id {value!r} would name {len(users)} frames: '
                                  f'{" and ".join(users)}; each frame needs its own id '
                                  '(set frame_id, hub_frame_id, inertial_frame_id, '
                                  'orbit_frame_id or bar_frame_prefix)')
    return frames
