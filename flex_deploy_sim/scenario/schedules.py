"""Prescribed motions (schedules) and load time functions of a scenario.

A *schedule* prescribes an angle: a hinge's relative angle, or the hub's rotation about a
fixed axis. A *time function* scales an applied load. Both are frozen dataclasses with

    evaluate(t) -> (value, rate, accel)

for a scalar time ``t`` [s], returning floats: [rad], [rad/s], [rad/s^2] for schedules,
dimensionless, [1/s], [1/s^2] for time functions. The rate and acceleration are the exact
first and second time derivatives of the value wherever the value is smooth; at a kink (the
ends of the printed schedule, the edges of a window, the corners of a hat) the value on the
closed side of the interval is returned. Schedules also offer ``value_range(t0, t1)``, the
exact minimum and maximum of the value on ``[t0, t1]`` (used to check hinge limits), and
every object offers ``to_dict()``, the scenario mapping that rebuilds it.

Symbols: ``tau = (t - start) / duration`` is the normalised time of a deployment,
``Delta = to - from_`` the travel.

:func:`make_schedule` and :func:`make_time_function` build these objects from the mappings of
a scenario file, validating every key; they raise :class:`~flex_deploy_sim.errors.ScenarioError`
naming the file, the key path and the bad value. The field readers used for that
(:class:`_Fields`) are shared with :mod:`flex_deploy_sim.scenario.loader`.
"""

from dataclasses import dataclass
import math

import numpy as np

from flex_deploy_sim.errors import ScenarioError, short_repr

_TWO_PI = 2.0 * math.pi

# Sentinel for "no default: the key is required".
REQUIRED = object()


# ----------------------------------------------------------------------------------------------
# Field readers shared with scenario.py
# ----------------------------------------------------------------------------------------------

def _describe(value):
    """Return ``repr(value)`` (cut to 200 characters, ``short_repr``) and its type name."""
    return f'{short_repr(value)} ({type(value).__name__})'


def _key_text(key, limit=80):
    """Return a mapping key as it appears in a key path: ``str(key)``, cut to ``limit``."""
    text = key if isinstance(key, str) else short_repr(key, limit)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def join_path(where, key):
    """Return the key path of ``key`` inside ``where``: ``a.b``, ``a[2]`` for an int key."""
    if isinstance(key, int):
        return f'{where}[{key}]'
    return f'{where}.{key}' if where else str(key)


def check_float(value, path, source, gt=None, ge=None, le=None, within=None):
    """Return ``value`` as a finite float, or raise ScenarioError naming ``path``.

    ``gt`` / ``ge``: optional strict / non-strict lower bound; ``le``: an upper bound;
    ``within``: an optional ``Range`` (checked after the other bounds), the physical range
    that keeps the model's arithmetic away from zero, denormal and overflowing numbers.
    """
    valid = f' (valid range {within.text()})' if within is not None else ''
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ScenarioError(f'{path} must be a number, got {_describe(value)}{valid}',
                            source, path)
    try:
        number = float(value)
    except OverflowError:           # an int beyond the largest float (about 1.8e308)
        raise ScenarioError(f'{path} must be a finite number, got an integer of '
                            f'{int(value).bit_length()} bits ({short_repr(value, 40)}){valid}',
                            source, path) from None
    if not math.isfinite(number):
        raise ScenarioError(f'{path} must be a finite number, got {number!r}{valid}',
                            source, path)
    if gt is not None and not number > gt:
        raise ScenarioError(f'{path} must be > {gt:g}, got {number!r}{valid}', source, path)
    if ge is not None and not number >= ge:
        raise ScenarioError(f'{path} must be >= {ge:g}, got {number!r}{valid}', source, path)
    if le is not None and not number <= le:
        raise ScenarioError(f'{path} must be <= {le:g}, got {number!r}{valid}', source, path)
    if within is not None:
        within.check(number, path, source)
    return number


@dataclass(frozen=True)
class Range:
    """A closed range ``[low, high]`` of a float key, in ``unit`` (for the message)."""

    low: float
    high: float
    unit: str = ''

    def text(self):
        """Return the range as the messages and config/README.md write it."""
        unit = f' {self.unit}' if self.unit else ''
        return f'[{self.low:g}, {self.high:g}]{unit}'

    def check(self, number, path, source):
        """Raise ScenarioError naming ``path`` unless ``low <= number <= high``."""
        if not self.low <= number <= self.high:
            raise ScenarioError(f'{path} must be in {self.text()}, got {number!r}', source,
                                path)


def check_vector(value, path, source, n=3, within=None):
    """Return ``value`` as a read-only float ndarray of shape (n,), or raise ScenarioError.

    ``within``: an optional ``Range`` of every component (``check_float``).
    """
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(f'{path} must be a list of {n} numbers, got {_describe(value)}',
                            source, path)
    if len(value) != n:
        raise ScenarioError(f'{path} must have {n} components, got {len(value)}: '
                            f'{short_repr(value)}',
                            source, path)
    vec = np.array([check_float(x, join_path(path, i), source, within=within)
                    for i, x in enumerate(value)], dtype=float)
    vec.setflags(write=False)
    return vec


class _Fields:
    """Validated access to one mapping of a scenario file.

    Construction checks that ``data`` is a mapping whose keys are all in ``allowed``. A key
    whose value is null (None) counts as absent, so ``to_dict()`` output with ``None`` for
    optional parts loads again. ``where`` is the key path of the mapping (``''`` at the top).
    """

    def __init__(self, data, where, source, allowed):
        if not isinstance(data, dict):
            raise ScenarioError(
                f'{where or "the scenario"} must be a mapping, got {_describe(data)}',
                source, where)
        for key in data:
            if key not in allowed:
                path = join_path(where, _key_text(key))
                raise ScenarioError(
                    f'{path} is not a known key; allowed keys'
                    f'{" in " + where if where else ""}: {", ".join(allowed)}', source, path)
        self.data = data
        self.where = where
        self.source = source

    def path(self, key):
        """Return the key path of ``key``."""
        return join_path(self.where, key)

    def has(self, key):
        """Return True if ``key`` is present and not null."""
        return self.data.get(key) is not None

    def raw(self, key, default=REQUIRED):
        """Return the value of ``key`` unchecked, ``default`` if absent; raise if required."""
        value = self.data.get(key)
        if value is None:
            if default is REQUIRED:
                where = f' in {self.where}' if self.where else ''
                raise ScenarioError(f'{self.path(key)} is required (missing{where})',
                                    self.source, self.path(key))
            return default
        return value

    def float(self, key, default=REQUIRED, gt=None, ge=None, le=None, within=None):
        """Return the value as a finite number, bounded as in :func:`check_float`."""
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return default
        return check_float(value, self.path(key), self.source, gt=gt, ge=ge, le=le,
                           within=within)

    def int(self, key, default=REQUIRED, ge=None, le=None):
        """Return an int, optionally ``>= ge`` and ``<= le``."""
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return default
        path = self.path(key)
        valid = (f' (valid range {ge}..{le})' if ge is not None and le is not None else
                 f' (valid: >= {ge})' if ge is not None else
                 f' (valid: <= {le})' if le is not None else '')
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ScenarioError(f'{path} must be an integer, got {_describe(value)}{valid}',
                                self.source, path)
        if ge is not None and value < ge:
            raise ScenarioError(f'{path} must be >= {ge}, got {short_repr(value)}{valid}',
                                self.source, path)
        if le is not None and value > le:
            raise ScenarioError(f'{path} must be <= {le}, got {short_repr(value)}{valid}',
                                self.source, path)
        return int(value)

    def bool(self, key, default=REQUIRED):
        """Return the value as true or false (0 and 1 are rejected)."""
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise ScenarioError(f'{self.path(key)} must be true or false, got '
                                f'{_describe(value)}', self.source, self.path(key))
        return value

    def str(self, key, default=REQUIRED):
        """Return a string."""
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise ScenarioError(f'{self.path(key)} must be a string, got {_describe(value)}',
                                self.source, self.path(key))
        return value

    def enum(self, key, choices, default=REQUIRED):
        """Return a string that is one of ``choices``."""
        value = self.raw(key, default)
        if not isinstance(value, str) or value not in choices:
            raise ScenarioError(f'{self.path(key)} must be one of {", ".join(choices)}; got '
                                f'{short_repr(value)}', self.source, self.path(key))
        return value

    def vector(self, key, default=REQUIRED, n=3, within=None):
        """Return a read-only float ndarray of shape (n,), each component ``within``."""
        value = self.raw(key, default)
        return check_vector(value, self.path(key), self.source, n=n, within=within)


# ----------------------------------------------------------------------------------------------
# Schedules [rad]
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Cycloidal:
    """Cycloidal deployment from ``from_`` to ``to`` over ``[start, start + duration]``.

    With ``tau = (t - start) / duration`` clipped to [0, 1] and ``Delta = to - from_``::

        value = from_ + Delta (tau - sin(2 pi tau) / (2 pi))
        rate  = (Delta / duration) (1 - cos(2 pi tau))
        accel = (Delta / duration^2) 2 pi sin(2 pi tau)

    Rate and acceleration are zero outside (0, 1) and continuous everywhere; the value holds
    ``from_`` before the start and ``to`` after the end. CASES.md's default profile.
    """

    start: float
    duration: float
    from_: float
    to: float

    def evaluate(self, t):
        """Return ``(value, rate, accel)`` at time ``t`` [s]: [rad], [rad/s], [rad/s^2]."""
        tau = (float(t) - self.start) / self.duration
        delta = self.to - self.from_
        if tau <= 0.0:
            return float(self.from_), 0.0, 0.0
        if tau >= 1.0:
            return float(self.to), 0.0, 0.0
        arg = _TWO_PI * tau
        value = self.from_ + delta * (tau - math.sin(arg) / _TWO_PI)
        rate = delta / self.duration * (1.0 - math.cos(arg))
        accel = delta / self.duration ** 2 * _TWO_PI * math.sin(arg)
        return value, rate, accel

    def value_range(self, t0, t1):
        """Return (min, max) of the value on ``[t0, t1]`` [rad] (the profile is monotonic)."""
        a, b = self.evaluate(t0)[0], self.evaluate(t1)[0]
        return min(a, b), max(a, b)

    def to_dict(self):
        """Return the scenario mapping of this schedule."""
        return {'type': 'cycloidal', 'start': self.start, 'duration': self.duration,
                'from': self.from_, 'to': self.to}


@dataclass(frozen=True)
class PrintedReport:
    """The seed report's printed deployment formula, generalised to any start and travel.

    With ``tau = (t - start) / duration`` and ``Delta = to - from_``, for 0 <= tau <= 1::

        value = from_ + Delta (tau - sin(2 pi tau) / pi)
        rate  = (Delta / duration) (1 - 2 cos(2 pi tau))
        accel = (Delta / duration^2) 4 pi sin(2 pi tau)

    so that from_ = 0, to = pi, start = 0 gives the printed theta = pi t/Td - sin(2 pi t/Td).
    The rate jumps from 0 to ``-Delta/duration`` at the start and back to 0 after the end,
    where the value holds ``to``; the value overshoots both ends (by 0.109 Delta). Selectable
    as CASES.md requires; not the default.
    """

    start: float
    duration: float
    from_: float
    to: float

    def evaluate(self, t):
        """Return ``(value, rate, accel)`` at time ``t`` [s]: [rad], [rad/s], [rad/s^2]."""
        tau = (float(t) - self.start) / self.duration
        delta = self.to - self.from_
        if tau < 0.0:
            return float(self.from_), 0.0, 0.0
        if tau > 1.0:
            return float(self.to), 0.0, 0.0
        arg = _TWO_PI * tau
        value = self.from_ + delta * (tau - math.sin(arg) / math.pi)
        rate = delta / self.duration * (1.0 - 2.0 * math.cos(arg))
        accel = delta / self.duration ** 2 * 2.0 * _TWO_PI * math.sin(arg)
        return value, rate, accel

    def value_range(self, t0, t1):
        """Return (min, max) of the value on ``[t0, t1]`` [rad].

        The extremes are at the ends or where the rate vanishes, tau = 1/6 and 5/6.
        """
        times = [t0, t1] + [self.start + f * self.duration for f in (1.0 / 6.0, 5.0 / 6.0)
                            if t0 <= self.start + f * self.duration <= t1]
        values = [self.evaluate(t)[0] for t in times]
        return min(values), max(values)

    def to_dict(self):
        """Return the scenario mapping of this schedule."""
        return {'type': 'printed', 'start': self.start, 'duration': self.duration,
                'from': self.from_, 'to': self.to}


@dataclass(frozen=True)
class Hold:
    """A constant angle: ``value`` [rad], zero rate and acceleration."""

    value: float

    def evaluate(self, t):
        """Return ``(value, 0, 0)`` at any time ``t`` [s]."""
        return float(self.value), 0.0, 0.0

    def value_range(self, t0, t1):
        """Return (value, value) [rad]."""
        return float(self.value), float(self.value)

    def to_dict(self):
        """Return the scenario mapping of this schedule."""
        return {'type': 'hold', 'value': self.value}


@dataclass(frozen=True)
class SpinUp:
    """Spin-up profile of Kane, Ryan & Banerjee (1987) and Simo & Vu-Quoc (1986).

    With ``s = t - start`` (value, rate and acceleration zero for s < 0)::

        s <  T: value = (ws/T) (s^2/2 + (T/(2 pi))^2 (cos(2 pi s/T) - 1))
                rate  = (ws/T) (s - (T/(2 pi)) sin(2 pi s/T))
                accel = (ws/T) (1 - cos(2 pi s/T))
        s >= T: value = ws (s - T/2),  rate = ws,  accel = 0

    The value, rate and acceleration are continuous at s = 0 and s = T. ``omega_s`` [rad/s]
    is the final rate ws, ``T`` [s] the spin-up time.
    """

    omega_s: float
    T: float
    start: float = 0.0

    def evaluate(self, t):
        """Return ``(value, rate, accel)`` at time ``t`` [s]: [rad], [rad/s], [rad/s^2]."""
        s = float(t) - self.start
        ws, big_t = self.omega_s, self.T
        if s <= 0.0:
            return 0.0, 0.0, 0.0
        if s >= big_t:
            return ws * (s - 0.5 * big_t), float(ws), 0.0
        arg = _TWO_PI * s / big_t
        c = big_t / _TWO_PI
        value = ws / big_t * (0.5 * s * s + c * c * (math.cos(arg) - 1.0))
        rate = ws / big_t * (s - c * math.sin(arg))
        accel = ws / big_t * (1.0 - math.cos(arg))
        return value, rate, accel

    def value_range(self, t0, t1):
        """Return (min, max) of the value on ``[t0, t1]`` [rad] (the profile is monotonic).

        ``t1`` may be ``inf``: the value then grows without bound (``+-inf``) unless
        ``omega_s`` is 0.
        """
        a = self.evaluate(t0)[0]
        if math.isinf(t1):
            b = 0.0 if self.omega_s == 0.0 else math.copysign(math.inf, self.omega_s)
        else:
            b = self.evaluate(t1)[0]
        return min(a, b), max(a, b)

    def to_dict(self):
        """Return the scenario mapping of this schedule."""
        return {'type': 'spinup', 'omega_s': self.omega_s, 'T': self.T, 'start': self.start}


# ----------------------------------------------------------------------------------------------
# Load time functions [dimensionless]
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Constant:
    """A constant factor: ``value = scale``, zero rate and acceleration."""

    scale: float = 1.0

    def evaluate(self, t):
        """Return ``(scale, 0, 0)`` at any time ``t`` [s]."""
        return float(self.scale), 0.0, 0.0

    def to_dict(self):
        """Return the scenario mapping of this time function."""
        return {'type': 'constant', 'scale': self.scale}


@dataclass(frozen=True)
class Window:
    """A rectangular window: ``value = scale`` for t_on <= t <= t_off, else 0; rate 0."""

    t_on: float
    t_off: float
    scale: float = 1.0

    def evaluate(self, t):
        """Return ``(value, 0, 0)`` at time ``t`` [s]."""
        inside = self.t_on <= float(t) <= self.t_off
        return (float(self.scale) if inside else 0.0), 0.0, 0.0

    def to_dict(self):
        """Return the scenario mapping of this time function."""
        return {'type': 'window', 't_on': self.t_on, 't_off': self.t_off, 'scale': self.scale}


@dataclass(frozen=True)
class Sine:
    """A sine: ``value = amplitude sin(omega t + phase)``, omega [rad/s], phase [rad].

    rate = amplitude omega cos(omega t + phase), accel = -amplitude omega^2 sin(omega t + phase).
    """

    amplitude: float
    omega: float
    phase: float = 0.0

    def evaluate(self, t):
        """Return ``(value, rate, accel)`` at time ``t`` [s]."""
        arg = self.omega * float(t) + self.phase
        s, c = math.sin(arg), math.cos(arg)
        return (self.amplitude * s, self.amplitude * self.omega * c,
                -self.amplitude * self.omega ** 2 * s)

    def to_dict(self):
        """Return the scenario mapping of this time function."""
        return {'type': 'sine', 'amplitude': self.amplitude, 'omega': self.omega,
                'phase': self.phase}


@dataclass(frozen=True)
class Hat:
    """A hat: linear from 0 to ``peak`` on [0, t_peak], back to 0 on [t_peak, t_end], 0 after.

    value = peak t / t_peak on [0, t_peak], peak (t_end - t) / (t_end - t_peak) on
    (t_peak, t_end], 0 elsewhere; rate the slope of the piece, accel 0.
    """

    t_peak: float
    t_end: float
    peak: float = 1.0

    def evaluate(self, t):
        """Return ``(value, rate, 0)`` at time ``t`` [s]."""
        t = float(t)
        if 0.0 <= t <= self.t_peak:
            slope = self.peak / self.t_peak
            return slope * t, slope, 0.0
        if self.t_peak < t <= self.t_end:
            slope = -self.peak / (self.t_end - self.t_peak)
            return slope * (t - self.t_end), slope, 0.0
        return 0.0, 0.0, 0.0

    def to_dict(self):
        """Return the scenario mapping of this time function."""
        return {'type': 'hat', 't_peak': self.t_peak, 't_end': self.t_end, 'peak': self.peak}


# ----------------------------------------------------------------------------------------------
# Builders
# ----------------------------------------------------------------------------------------------

SCHEDULE_TYPES = ('cycloidal', 'printed', 'hold', 'spinup')
TIME_FUNCTION_TYPES = ('constant', 'window', 'sine', 'hat')

_SCHEDULE_KEYS = {
    'cycloidal': ('type', 'start', 'duration', 'from', 'to'),
    'printed': ('type', 'start', 'duration', 'from', 'to'),
    'hold': ('type', 'value'),
    'spinup': ('type', 'omega_s', 'T', 'start'),
}
_TIME_FUNCTION_KEYS = {
    'constant': ('type', 'scale'),
    'window': ('type', 't_on', 't_off', 'scale'),
    'sine': ('type', 'amplitude', 'omega', 'phase'),
    'hat': ('type', 't_peak', 't_end', 'peak'),
}


def _typed(d, where, source, keys_by_type):
    """Check the ``type`` of mapping ``d`` and return (type, _Fields for that type's keys)."""
    if not isinstance(d, dict):
        raise ScenarioError(f'{where} must be a mapping with a type ({", ".join(keys_by_type)})'
                            f', got {_describe(d)}', source, where)
    head = _Fields({'type': d.get('type')}, where, source, ('type',))
    kind = head.enum('type', tuple(keys_by_type))
    return kind, _Fields(d, where, source, keys_by_type[kind])


SCHEDULE_TIME_RANGE = Range(1e-6, 1e12, 's')
"""The range of a schedule's ``duration``, a spin-up's ``T``, a hat's ``t_peak`` and its
``t_end - t_peak`` (a shorter motion divides the travel by a denormal square:
config/README.md, "Limits")."""
TIME_RANGE = Range(-1e12, 1e12, 's')
"""The range of an instant: a schedule's ``start``, a window's ``t_on`` and ``t_off``."""
ANGLE_RANGE = Range(-1e4, 1e4, 'rad')
"""The range of an angle (about 1600 turns): schedule values, hinge offsets, initial angles
and limits, phases, the orbit's initial direction (their sines and exponentials need a
finite, moderate argument)."""
RATE_RANGE = Range(-1e4, 1e4, 'rad/s')
"""The range of an angular rate: a spin-up's ``omega_s``, the hub's initial rate."""
FREQUENCY_RANGE = Range(-1e6, 1e6, 'rad/s')
"""The range of a sine's ``omega`` (its acceleration is ``amplitude omega^2``)."""
FACTOR_RANGE = Range(-1e6, 1e6)
"""The range of a time function's ``scale``, ``amplitude`` and ``peak`` (dimensionless)."""


def make_schedule(d, where, source):
    """Build a schedule from the validated scenario mapping ``d`` at key path ``where``.

    ``d``: ``{type: cycloidal | printed, start (default 0) [s], duration (> 0) [s],
    from (default 0) [rad], to [rad]}``, ``{type: hold, value [rad]}`` or
    ``{type: spinup, omega_s [rad/s], T (> 0) [s], start (default 0) [s]}``.
    ``source``: the file name for error messages. Raises ScenarioError.
    """
    kind, f = _typed(d, where, source, _SCHEDULE_KEYS)
    if kind in ('cycloidal', 'printed'):
        cls = Cycloidal if kind == 'cycloidal' else PrintedReport
        return cls(start=f.float('start', 0.0, within=TIME_RANGE),
                   duration=f.float('duration', gt=0.0, within=SCHEDULE_TIME_RANGE),
                   from_=f.float('from', 0.0, within=ANGLE_RANGE),
                   to=f.float('to', within=ANGLE_RANGE))
    if kind == 'hold':
        return Hold(value=f.float('value', within=ANGLE_RANGE))
    return SpinUp(omega_s=f.float('omega_s', within=RATE_RANGE),
                  T=f.float('T', gt=0.0, within=SCHEDULE_TIME_RANGE),
                  start=f.float('start', 0.0, within=TIME_RANGE))


def make_time_function(d, where, source):
    """Build a load time function from the scenario mapping ``d`` at key path ``where``.

    ``d``: ``{type: constant, scale (default 1)}``, ``{type: window, t_on [s], t_off [s]
    (> t_on), scale (default 1)}``, ``{type: sine, amplitude, omega [rad/s], phase (default 0)
    [rad]}`` or ``{type: hat, t_peak (> 0) [s], t_end (> t_peak) [s], peak (default 1)}``.
    Raises ScenarioError.
    """
    kind, f = _typed(d, where, source, _TIME_FUNCTION_KEYS)

    def factor(key, default=1.0):
        return f.float(key, default, within=FACTOR_RANGE)

    if kind == 'constant':
        return Constant(scale=factor('scale'))
    if kind == 'window':
        t_on = f.float('t_on', within=TIME_RANGE)
        return Window(t_on=t_on, t_off=f.float('t_off', gt=t_on, within=TIME_RANGE),
                      scale=factor('scale'))
    if kind == 'sine':
        return Sine(amplitude=factor('amplitude', REQUIRED),
                    omega=f.float('omega', within=FREQUENCY_RANGE),
                    phase=f.float('phase', 0.0, within=ANGLE_RANGE))
    t_peak = f.float('t_peak', gt=0.0, within=SCHEDULE_TIME_RANGE)
    t_end = f.float('t_end', gt=t_peak, within=TIME_RANGE)
    fall = t_end - t_peak
    if fall < SCHEDULE_TIME_RANGE.low:
        raise ScenarioError(f'{f.path("t_end")} must be at least {SCHEDULE_TIME_RANGE.low:g} s '
                            f'after t_peak ({t_peak!r} s; the fall t_end - t_peak must be in '
                            f'{SCHEDULE_TIME_RANGE.text()}), got {t_end!r}', source,
                            f.path('t_end'))
    return Hat(t_peak=t_peak, t_end=t_end, peak=factor('peak'))
