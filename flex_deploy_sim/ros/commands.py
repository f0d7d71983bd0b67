"""Hinge commands: validation of incoming commands and smooth motion planning.

Pure Python (numpy only, no rclpy): the ROS node converts its messages to plain lists and
calls these functions. Three command kinds, after issue 4 ("Commands in"):

* ``targets`` (sensor_msgs/JointState): hinge names, target angles [rad], optional maximum
  rates [rad/s]; see :func:`validate_joint_targets` and :func:`plan_move`;
* ``array`` (std_msgs/Float64MultiArray): one target angle per hinge, in hinge order; see
  :func:`validate_array_command`;
* ``trajectory`` (trajectory_msgs/JointTrajectory): timed points; see
  :func:`validate_trajectory` and :func:`plan_trajectory`.

:class:`HingeCommander` ties them together: validate, read the current hinge state from the
current schedules, plan, and return a new tuple of schedules.

Every planned motion is a :class:`PiecewiseQuintic`, a schedule with the protocol of
:mod:`flex_deploy_sim.scenario.schedules`: ``evaluate(t) -> (value, rate, accel)`` [rad], [rad/s],
[rad/s^2], ``value_range(t0, t1)`` and ``to_dict()``. Each segment ``k`` is a polynomial of
degree <= 5 in the local time ``u = t - knots[k]`` [s], so value, rate and acceleration are
continuous at every knot by construction (quintic Hermite interpolation of the state
``(p, v, a)`` at both ends of each segment).

Symbols: ``p`` angle [rad], ``v`` rate [rad/s], ``a`` acceleration [rad/s^2], ``h`` or ``T``
a segment duration [s], ``s = u / T`` the normalised time of a segment, ``D`` the travel.
Planning is deterministic: the same inputs give the same schedule, so a recorded command
stream re-applied at the same sim times reproduces a run.
"""

import bisect
from dataclasses import dataclass
import math

import numpy as np

from flex_deploy_sim.errors import CommandError

COMMAND_KINDS = ('targets', 'array', 'trajectory')

# Duration search of plan_move: log-spaced candidates around a characteristic time, then
# bisection on the bracket [last infeasible, first feasible].
_GRID_DECADES = (-3.0, 3.0)
_GRID_POINTS = 241          # 40 per decade
_BISECTIONS = 60
# Rounding allowance of the hinge-limit checks: a move that ends exactly on a limit is inside.
_LIMIT_RTOL = 1e-12


# ----------------------------------------------------------------------------------------------
# The schedule
# ----------------------------------------------------------------------------------------------

def _poly_state(c, u):
    """Return (value, rate, accel) of the power-basis polynomial ``c`` at local time ``u``."""
    value = rate = accel = 0.0
    for i in range(len(c) - 1, -1, -1):
        accel = accel * u + 2.0 * rate
        rate = rate * u + value
        value = value * u + c[i]
    return value, rate, accel


@dataclass(frozen=True)
class PiecewiseQuintic:
    """A C2 piecewise polynomial angle schedule [rad], held at rest after its last knot.

    ``knots``: absolute times [s], strictly increasing, shape (n + 1,).
    ``coefficients``: n tuples of 6 floats, segment k's power-basis coefficients in
    ``u = t - knots[k]`` [s] (SI units: rad, rad/s, rad/s^2/2, ...).
    ``hold``: the value [rad] held (rate and acceleration 0) for ``t >= knots[-1]``.
    ``kind``: ``'move'`` or ``'trajectory'``, for logs only.

    Before ``knots[0]`` the first segment's polynomial is continued (never asked by the
    simulator, but smooth and defined). With no segments the schedule is a hold.
    """

    knots: tuple
    coefficients: tuple
    hold: float
    kind: str = 'move'

    def evaluate(self, t):
        """Return ``(value, rate, accel)`` at time ``t`` [s]: [rad], [rad/s], [rad/s^2]."""
        t = float(t)
        if not self.coefficients or t >= self.knots[-1]:
            return float(self.hold), 0.0, 0.0
        k = min(max(bisect.bisect_right(self.knots, t) - 1, 0), len(self.coefficients) - 1)
        return _poly_state(self.coefficients[k], t - self.knots[k])

    def value_range(self, t0, t1):
        """Return the exact (min, max) of the value on ``[t0, t1]`` [rad], ``t0 <= t1``."""
        t0, t1 = float(t0), float(t1)
        times = [t0, t1]
        for k, c in enumerate(self.coefficients):
            for u in _real_roots(np.polynomial.polynomial.polyder(c)):
                tk = self.knots[k] + u
                if self.knots[k] <= tk <= self.knots[k + 1] and t0 <= tk <= t1:
                    times.append(tk)
        times += [tk for tk in self.knots if t0 <= tk <= t1]
        values = [self.evaluate(tk)[0] for tk in times]
        return min(values), max(values)

    @property
    def end_time(self):
        """Return the time [s] after which the schedule holds its end value."""
        return self.knots[-1]

    def to_dict(self):
        """Return a plain mapping of this schedule (type and parameters), for logging."""
        return {'type': 'piecewise_quintic', 'kind': self.kind, 'knots': list(self.knots),
                'coefficients': [list(c) for c in self.coefficients], 'hold': self.hold}


def _real_roots(c):
    """Return the real roots of the power-basis polynomial ``c`` (trailing zeros trimmed).

    A root counts as real when its imaginary part is at most 1e-6 of max(1, |root|) (a
    double root computed as a close complex pair). Degrees 1 and 2 in closed form, higher
    ones as the eigenvalues of the companion matrix (what ``np.roots`` does, without its
    per-call overhead: the planner solves some 600 of these per command).
    """
    c = [float(x) for x in c]
    while c and c[-1] == 0.0:
        c.pop()
    n = len(c) - 1
    if n <= 0:
        return []
    if n == 1:
        return [-c[0] / c[1]]
    if n == 2:
        a, b, k = c[2], c[1], c[0]
        disc = b * b - 4.0 * a * k
        if disc >= 0.0:
            # The stable pair: q = -(b + sign(b) sqrt(disc)) / 2, roots q / a and k / q.
            q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
            return [q / a, k / q] if q != 0.0 else [0.0, 0.0]
        re = -b / (2.0 * a)
        im = math.sqrt(-disc) / (2.0 * abs(a))
        return [re, re] if im <= 1e-6 * max(1.0, math.hypot(re, im)) else []
    companion = np.zeros((n, n))
    companion[0, :] = [-x / c[n] for x in c[n - 1::-1]]
    companion[np.arange(1, n), np.arange(n - 1)] = 1.0
    roots = np.linalg.eigvals(companion)
    return [float(r.real) for r in roots if abs(r.imag) <= 1e-6 * max(1.0, abs(r))]


def _polyval(c, s):
    """Return the power-basis polynomial ``c`` at ``s`` (Horner, plain floats)."""
    out = 0.0
    for ci in reversed(c):
        out = out * s + ci
    return out


def _polyder(c):
    """Return the derivative's coefficients of the power-basis polynomial ``c``."""
    return [i * c[i] for i in range(1, len(c))]


def quintic_hermite(p0, v0, a0, p1, v1, a1, h):
    """Return the 6 power-basis coefficients of the quintic matching (p, v, a) at 0 and h.

    The polynomial in ``u`` [s] on ``[0, h]`` has value, rate and acceleration ``p0, v0, a0``
    at ``u = 0`` and ``p1, v1, a1`` at ``u = h``.
    """
    dp = p1 - p0
    c3 = (20.0 * dp - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h * h) / (2.0 * h ** 3)
    c4 = (-30.0 * dp + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h * h) / (
        2.0 * h ** 4)
    c5 = (12.0 * dp - 6.0 * (v1 + v0) * h - (a0 - a1) * h * h) / (2.0 * h ** 5)
    return (float(p0), float(v0), 0.5 * float(a0), c3, c4, c5)


def _segment_extremes(c, h):
    """Return (min value, max value, max |rate|, max |accel|) of segment ``c`` on [0, h].

    The extremes are found exactly, at the ends and at the real roots in [0, h] of the
    derivative polynomials, evaluated in the normalised time ``s = u / h`` for conditioning.
    """
    q = [float(ci) * h ** i for i, ci in enumerate(c)]           # q(s) = p(h s)
    dq = _polyder(q)
    ddq = _polyder(dq)
    dddq = _polyder(ddq)

    def candidates(deriv):
        return [0.0, 1.0] + [s for s in _real_roots(deriv) if 0.0 < s < 1.0]

    values = [_polyval(q, s) for s in candidates(dq)]
    rate = max(abs(_polyval(dq, s)) for s in candidates(ddq)) / h
    accel = max(abs(_polyval(ddq, s)) for s in candidates(dddq)) / h ** 2
    return min(values), max(values), rate, accel


# ----------------------------------------------------------------------------------------------
# Planning
# ----------------------------------------------------------------------------------------------

def _check_number(value, label):
    """Return ``value`` as a finite float or raise CommandError naming ``label``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise CommandError(f'{label} must be a number, got {value!r}') from None
    if not math.isfinite(x):
        raise CommandError(f'{label} must be finite, got {x!r}')
    return x


def _check_limits(limits):
    """Return ``limits`` as (lo, hi) floats with lo <= hi, or (-inf, inf) for None."""
    if limits is None:
        return -math.inf, math.inf
    lo, hi = (float(x) for x in limits)
    if math.isnan(lo) or math.isnan(hi) or lo > hi:
        raise CommandError(f'limits must be (lo, hi) with lo <= hi, got {tuple(limits)!r}')
    return lo, hi


def _rest_to_rest_duration(travel, max_rate, max_accel):
    """Return the shortest duration [s] of a rest-to-rest quintic with the given limits.

    The profile ``10 s^3 - 15 s^4 + 6 s^5`` has peak rate ``15/8 D/T`` (at s = 1/2) and peak
    acceleration ``10/sqrt(3) D/T^2`` (at s = 1/2 -+ sqrt(3)/6).
    """
    d = abs(travel)
    return max(15.0 * d / (8.0 * max_rate), math.sqrt(10.0 * d / (math.sqrt(3.0) * max_accel)))


def _excess(c, h, max_rate, max_accel, lo, hi):
    """Return (worst limit ratio, inside hinge limits) of segment ``c`` on [0, h]."""
    vmin, vmax, rate, accel = _segment_extremes(c, h)
    return max(rate / max_rate, accel / max_accel), _inside(vmin, vmax, lo, hi)


def _inside(vmin, vmax, lo, hi):
    """Return True if [vmin, vmax] lies in [lo, hi], up to rounding (1e-12 relative)."""
    tol = _LIMIT_RTOL * max(1.0, abs(vmin), abs(vmax))
    return lo - tol <= vmin and vmax <= hi + tol


def _duration_grid(t_ref):
    """Return the deterministic log-spaced candidate durations around ``t_ref`` [s]."""
    return t_ref * np.logspace(_GRID_DECADES[0], _GRID_DECADES[1], _GRID_POINTS)


def _smallest_feasible(make, t_ref, max_rate, max_accel, lo, hi):
    """Return the smallest grid-bracketed duration whose segment respects all limits, or None.

    ``make(T)`` returns the segment coefficients for duration ``T``. The first feasible grid
    point is refined by bisection against the grid point before it; the feasible end is kept,
    so the returned duration satisfies the limits exactly as computed by
    :func:`_segment_extremes`.
    """
    def feasible(T):
        ratio, inside = _excess(make(T), T, max_rate, max_accel, lo, hi)
        return ratio <= 1.0 and inside

    grid = _duration_grid(t_ref)
    previous = None
    for T in grid:
        if feasible(T):
            if previous is None:
                return float(T)
            a, b = previous, float(T)
            for _ in range(_BISECTIONS):
                mid = 0.5 * (a + b)
                if feasible(mid):
                    b = mid
                else:
                    a = mid
            return b
        previous = float(T)
    return None


def _brake(p0, v0, a0, max_rate, max_accel, t_ref):
    """Return (coefficients, duration) of a segment that brings the hinge to rest.

    The rate is the cubic Hermite from (v0, a0) to (0, 0), so the angle is the quartic that
    ends at ``p1 = p0 + v0 T/2 + a0 T^2/12`` (the integral of that rate). The duration is the
    smallest grid value that respects both limits, or, when none does (the initial state
    itself violates them, or an acceleration towards a rate at its limit makes that
    unavoidable), the grid value with the smallest worst ratio |rate|/max_rate,
    |accel|/max_accel.
    """
    best = None
    for T in _duration_grid(t_ref):
        T = float(T)
        p1 = p0 + v0 * T / 2.0 + a0 * T * T / 12.0
        c = quintic_hermite(p0, v0, a0, p1, 0.0, 0.0, T)
        ratio, _ = _excess(c, T, max_rate, max_accel, -math.inf, math.inf)
        if ratio <= 1.0:
            return c, T
        if best is None or ratio < best[0]:
            best = (ratio, c, T)
    return best[1], best[2]


def plan_move(t0, theta0, rate0, accel0, target, max_rate, max_accel, limits=None):
    """Plan a smooth move from the hinge state at ``t0`` to ``target`` at rest.

    ``t0`` [s]; ``theta0`` [rad], ``rate0`` [rad/s], ``accel0`` [rad/s^2]: the current state
    (from the current schedule at ``t0``, so replanning mid-move is smooth); ``target`` [rad];
    ``max_rate`` [rad/s] > 0, ``max_accel`` [rad/s^2] > 0; ``limits``: the hinge's (lo, hi)
    [rad] or None. Returns a :class:`PiecewiseQuintic` whose value, rate and acceleration
    equal the given state at ``t0`` and ``(target, 0, 0)`` at its end and after.

    Plan (in this order, the first that works):

    1. From rest (``rate0 == accel0 == 0``): the rest-to-rest quintic of the shortest
       duration allowed by both limits (closed form, :func:`_rest_to_rest_duration`).
    2. One quintic Hermite segment, with the smallest duration (grid over six decades around
       a characteristic time, then bisection) for which |rate| <= max_rate,
       |accel| <= max_accel and the angle stays inside ``limits``. It may overshoot the
       target (when arriving fast); that is allowed inside the hinge limits.
    3. A brake segment to rest (:func:`_brake`), then the shortest rest-to-rest quintic to
       the target. This is the fallback when no single quintic respects the limits, e.g.
       when the initial state already violates them: the brake then exceeds them as little
       as its profile allows, and the rest of the move respects them.

    Raises CommandError for non-finite input, non-positive limits, a target outside
    ``limits``, or when even the brake would leave ``limits``.
    """
    t0 = _check_number(t0, 't0')
    p0, v0, a0 = (_check_number(x, n) for n, x in
                  (('theta0', theta0), ('rate0', rate0), ('accel0', accel0)))
    target = _check_number(target, 'target')
    max_rate = _check_number(max_rate, 'max_rate')
    max_accel = _check_number(max_accel, 'max_accel')
    if max_rate <= 0.0 or max_accel <= 0.0:
        raise CommandError(f'max_rate and max_accel must be > 0, got {max_rate!r} and '
                           f'{max_accel!r}')
    lo, hi = _check_limits(limits)
    if not lo <= target <= hi:
        raise CommandError(f'target {target!r} rad is outside the hinge limits [{lo}, {hi}]')
    travel = target - p0

    if v0 == 0.0 and a0 == 0.0:
        if travel == 0.0:
            return PiecewiseQuintic(knots=(t0,), coefficients=(), hold=target)
        if not lo <= p0 <= hi:
            raise CommandError(f'the current angle {p0!r} rad is outside the hinge limits '
                               f'[{lo}, {hi}]; a move from it would leave them')
        T = _rest_to_rest_duration(travel, max_rate, max_accel)
        c = quintic_hermite(p0, 0.0, 0.0, target, 0.0, 0.0, T)
        return PiecewiseQuintic(knots=(t0, t0 + T), coefficients=(c,), hold=target)

    # Characteristic time of the search: travel, stopping and rate-reaching times.
    t_ref = max(abs(travel) / max_rate, math.sqrt(abs(travel) / max_accel),
                abs(v0) / max_accel, max_rate / max_accel)
    T = _smallest_feasible(lambda T: quintic_hermite(p0, v0, a0, target, 0.0, 0.0, T),
                           t_ref, max_rate, max_accel, lo, hi)
    if T is not None:
        c = quintic_hermite(p0, v0, a0, target, 0.0, 0.0, T)
        return PiecewiseQuintic(knots=(t0, t0 + T), coefficients=(c,), hold=target)

    c_brake, T_brake = _brake(p0, v0, a0, max_rate, max_accel, t_ref)
    p_rest = _poly_state(c_brake, T_brake)[0]
    vmin, vmax, _, _ = _segment_extremes(c_brake, T_brake)
    if not _inside(vmin, vmax, lo, hi):
        raise CommandError(
            f'the hinge at {p0!r} rad moving at {v0!r} rad/s (accel {a0!r} rad/s^2) cannot '
            f'reach {target!r} rad inside the hinge limits [{lo}, {hi}] with max_rate '
            f'{max_rate!r} rad/s and max_accel {max_accel!r} rad/s^2: braking alone reaches '
            f'[{vmin!r}, {vmax!r}]')
    knots = [t0, t0 + T_brake]
    coefficients = [c_brake]
    if target != p_rest:
        T = _rest_to_rest_duration(target - p_rest, max_rate, max_accel)
        coefficients.append(quintic_hermite(p_rest, 0.0, 0.0, target, 0.0, 0.0, T))
        knots.append(knots[-1] + T)
    return PiecewiseQuintic(knots=tuple(knots), coefficients=tuple(coefficients), hold=target)


def _clamped_cubic_spline(t, p, v_start, v_end):
    """Return (slopes, second derivatives) at the knots of the clamped cubic spline.

    ``t``, ``p``: knot times [s] and values [rad], shape (m,), m >= 2; ``v_start``,
    ``v_end``: the end slopes [rad/s]. Solves the standard tridiagonal system for the second
    derivatives ``M`` (C2 continuity at the interior knots, the slopes at the ends).
    """
    m = len(t)
    h = np.diff(t)
    d = np.diff(p) / h
    A = np.zeros((m, m))
    rhs = np.zeros(m)
    A[0, 0], A[0, 1], rhs[0] = 2.0 * h[0], h[0], 6.0 * (d[0] - v_start)
    A[-1, -2], A[-1, -1], rhs[-1] = h[-1], 2.0 * h[-1], 6.0 * (v_end - d[-1])
    for i in range(1, m - 1):
        A[i, i - 1], A[i, i], A[i, i + 1] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        rhs[i] = 6.0 * (d[i] - d[i - 1])
    M = np.linalg.solve(A, rhs)
    slopes = np.empty(m)
    slopes[:-1] = d - h * (2.0 * M[:-1] + M[1:]) / 6.0
    slopes[-1] = d[-1] + h[-1] * (M[-2] + 2.0 * M[-1]) / 6.0
    return slopes, M


def _hermite_cubic_accels(t, p, v, k):
    """Return the mean of the two one-sided cubic Hermite accelerations at interior knot k."""
    hl, hr = t[k] - t[k - 1], t[k + 1] - t[k]
    left = (6.0 * (p[k - 1] - p[k]) / hl + 2.0 * v[k - 1] + 4.0 * v[k]) / hl
    right = (6.0 * (p[k + 1] - p[k]) / hr - 4.0 * v[k] - 2.0 * v[k + 1]) / hr
    return 0.5 * (left + right)


def plan_trajectory(t0, theta0, rate0, accel0, times, positions, velocities=None,
                    limits=None):
    """Plan a C2 schedule through timed points, from the state at ``t0`` to rest at the end.

    ``t0`` [s] and ``theta0, rate0, accel0`` [rad, rad/s, rad/s^2]: the current state.
    ``times``: shape (m,), [s] relative to ``t0``, strictly increasing, > 0. ``positions``:
    shape (m,), [rad]. ``velocities``: shape (m,) [rad/s] or None/empty; the last one must be
    0 (the trajectory ends at rest). ``limits``: the hinge's (lo, hi) [rad] or None.

    Piecewise quintic Hermite through the knots ``t0, t0 + times``: each segment matches
    (p, v, a) at both of its ends, so the schedule is C2 by construction. The knot states:

    * at ``t0`` the given state; at the last point ``(position, 0, 0)``;
    * interior rates: the given velocities, or (default) the slopes of the clamped cubic
      spline through all knots with end slopes ``rate0`` and 0;
    * interior accelerations: the mean of the two one-sided cubic Hermite accelerations at
      the knot. With the default rates these are equal (that is the C2 condition of the
      cubic spline), so interior segments are exactly the spline's cubics; only the first
      and last segments differ, to meet ``accel0`` and the zero end acceleration.

    The timing is the caller's: rate and acceleration limits are not enforced. Raises
    CommandError for bad input or when the interpolant leaves ``limits`` between points.
    """
    t0 = _check_number(t0, 't0')
    p0, v0, a0 = (_check_number(x, n) for n, x in
                  (('theta0', theta0), ('rate0', rate0), ('accel0', accel0)))
    lo, hi = _check_limits(limits)
    times = [_check_number(x, f'times[{i}]') for i, x in enumerate(times)]
    positions = [_check_number(x, f'positions[{i}]') for i, x in enumerate(positions)]
    if not times or len(positions) != len(times):
        raise CommandError(f'need at least one point and one position per time, got '
                           f'{len(times)} times and {len(positions)} positions')
    for i, tr in enumerate(times):
        previous = times[i - 1] if i else 0.0
        if not tr > previous:
            raise CommandError(
                f'times must be strictly increasing and > 0: times[{i}] = {tr!r} s is not > '
                f'{"times[%d] = %r s" % (i - 1, previous) if i else "0"}')
    knot_t = np.array([t0] + [t0 + tr for tr in times])
    knot_p = np.array([p0] + positions)
    if velocities is not None and len(velocities) > 0:
        if len(velocities) != len(times):
            raise CommandError(f'velocities must be empty or one per point ({len(times)}), '
                               f'got {len(velocities)}')
        vel = [_check_number(x, f'velocities[{i}]') for i, x in enumerate(velocities)]
        if vel[-1] != 0.0:
            raise CommandError(f'the last velocity must be 0 (a trajectory ends at rest), '
                               f'got {vel[-1]!r} rad/s')
        knot_v = np.array([v0] + vel)
    else:
        knot_v, _ = _clamped_cubic_spline(knot_t, knot_p, v0, 0.0)
        knot_v[0], knot_v[-1] = v0, 0.0
    m = len(knot_t)
    knot_a = np.zeros(m)
    knot_a[0] = a0
    for k in range(1, m - 1):
        knot_a[k] = _hermite_cubic_accels(knot_t, knot_p, knot_v, k)
    # Local times are differences of absolute knots, so consecutive segments meet exactly.
    coefficients = tuple(
        quintic_hermite(knot_p[k], knot_v[k], knot_a[k], knot_p[k + 1], knot_v[k + 1],
                        knot_a[k + 1], float(knot_t[k + 1] - knot_t[k]))
        for k in range(m - 1))
    schedule = PiecewiseQuintic(knots=tuple(float(x) for x in knot_t),
                                coefficients=tuple(tuple(float(x) for x in c)
                                                   for c in coefficients),
                                hold=float(knot_p[-1]), kind='trajectory')
    low, high = schedule.value_range(t0, schedule.end_time)
    if not _inside(low, high, lo, hi):
        raise CommandError(f'the trajectory passes through [{low!r}, {high!r}] rad, outside '
                           f'the hinge limits [{lo}, {hi}]')
    return schedule


# ----------------------------------------------------------------------------------------------
# Validation at the boundary
# ----------------------------------------------------------------------------------------------

def _valid_names(hinge_names):
    """Return the hinge names formatted for a message."""
    return ', '.join(repr(n) for n in hinge_names)


def _check_names(names, hinge_names, what):
    """Return the hinge indices of ``names``: non-empty, known, unique; or raise."""
    names = list(names)
    if not names:
        raise CommandError(f'{what}: no joint names given; valid names: '
                           f'{_valid_names(hinge_names)}')
    index = {n: i for i, n in enumerate(hinge_names)}
    seen = set()
    out = []
    for j, name in enumerate(names):
        if name not in index:
            raise CommandError(f'{what}: unknown hinge name {name!r} at index {j}; valid '
                               f'names: {_valid_names(hinge_names)}')
        if name in seen:
            raise CommandError(f'{what}: duplicate hinge name {name!r} at index {j}; each '
                               f'hinge may appear once')
        seen.add(name)
        out.append(index[name])
    return out


def _check_angle(value, label, name, limits):
    """Return ``value`` as a finite angle inside ``limits`` (lo, hi) [rad] or raise."""
    x = _check_number(value, label)
    lo, hi = limits
    if not lo <= x <= hi:
        raise CommandError(f'{label} = {x!r} rad for hinge {name!r} is outside its limits '
                           f'[{lo}, {hi}] rad')
    return x


def validate_joint_targets(names, positions, velocities, hinge_names, limits,
                           default_max_rate):
    """Validate a JointState-like target command; return [(index, target, max_rate)].

    ``names``: hinge names (non-empty, known, unique); ``positions``: one target [rad] per
    name, finite and inside that hinge's ``limits[index] = (lo, hi)``; ``velocities``: empty
    or one maximum rate [rad/s] per name, each finite and >= 0, where 0 means
    ``default_max_rate``. ``hinge_names``: all hinge names, in hinge order. Raises
    CommandError naming the problem and the valid names or range.
    """
    indices = _check_names(names, hinge_names, 'hinge_targets')
    positions, velocities = list(positions), list(velocities or [])
    if len(positions) != len(indices):
        raise CommandError(f'hinge_targets: {len(indices)} names but {len(positions)} '
                           f'positions; need one position per name')
    if velocities and len(velocities) != len(indices):
        raise CommandError(f'hinge_targets: {len(indices)} names but {len(velocities)} '
                           f'velocities; velocity must be empty or one per name')
    out = []
    for j, (i, name) in enumerate(zip(indices, names)):
        target = _check_angle(positions[j], f'hinge_targets: position[{j}]', name, limits[i])
        rate = default_max_rate
        if velocities:
            v = _check_number(velocities[j], f'hinge_targets: velocity[{j}] for {name!r}')
            if v < 0.0:
                raise CommandError(f'hinge_targets: velocity[{j}] = {v!r} rad/s for {name!r} '
                                   f'must be a maximum rate > 0 (or 0 for the default '
                                   f'{default_max_rate!r} rad/s)')
            if v > 0.0:
                rate = v
        out.append((i, target, float(rate)))
    return out


def validate_array_command(values, hinge_names, limits):
    """Validate a Float64MultiArray-like command: one target [rad] per hinge, in order.

    Returns the targets as a list of floats, shape (n_hinges,). Raises CommandError for a
    wrong length (naming the expected length and the hinge names), a non-finite value, or a
    value outside its hinge's ``limits[i] = (lo, hi)``.
    """
    values = list(values)
    if len(values) != len(hinge_names):
        raise CommandError(f'hinge_commands: expected {len(hinge_names)} values, one per '
                           f'hinge in order ({_valid_names(hinge_names)}), got {len(values)}')
    return [_check_angle(x, f'hinge_commands: data[{i}]', name, limits[i])
            for i, (x, name) in enumerate(zip(values, hinge_names))]


def validate_trajectory(joint_names, points, hinge_names, limits):
    """Validate a JointTrajectory-like command; return one plan input per named joint.

    ``joint_names``: known, unique, non-empty; ``points``: a non-empty list of
    ``(time_from_start_s, positions, velocities)`` with times [s] strictly increasing and
    > 0, ``positions`` one finite angle [rad] per joint inside its limits, ``velocities``
    empty or one finite rate [rad/s] per joint. Returns
    ``[(index, times, positions, velocities or None)]``, one entry per joint, each list of
    shape (n_points,). Raises CommandError naming the offending index and values.
    """
    indices = _check_names(joint_names, hinge_names, 'hinge_trajectory')
    points = list(points)
    if not points:
        raise CommandError('hinge_trajectory: no points given; need at least one')
    n = len(indices)
    times, pos, vel = [], [], []
    for k, point in enumerate(points):
        try:
            t, p, v = point
        except (TypeError, ValueError):
            raise CommandError(f'hinge_trajectory: points[{k}] must be (time_from_start, '
                               f'positions, velocities), got {point!r}') from None
        t = _check_number(t, f'hinge_trajectory: points[{k}].time_from_start')
        if k == 0 and not t > 0.0:
            raise CommandError(f'hinge_trajectory: points[0].time_from_start = {t!r} s must '
                               f'be > 0')
        if k > 0 and not t > times[-1]:
            raise CommandError(f'hinge_trajectory: times must be strictly increasing: '
                               f'points[{k}].time_from_start = {t!r} s is not > '
                               f'points[{k - 1}].time_from_start = {times[-1]!r} s')
        p, v = list(p), list(v or [])
        if len(p) != n:
            raise CommandError(f'hinge_trajectory: points[{k}] has {len(p)} positions, '
                               f'expected {n} (one per joint name)')
        if v and len(v) != n:
            raise CommandError(f'hinge_trajectory: points[{k}] has {len(v)} velocities, '
                               f'expected 0 or {n} (one per joint name)')
        pos.append([_check_angle(x, f'hinge_trajectory: points[{k}].positions[{j}]',
                                 joint_names[j], limits[indices[j]])
                    for j, x in enumerate(p)])
        vel.append([_check_number(x, f'hinge_trajectory: points[{k}].velocities[{j}]')
                    for j, x in enumerate(v)])
        times.append(t)
    has_vel = [bool(v) for v in vel]
    if any(has_vel) and not all(has_vel):
        raise CommandError('hinge_trajectory: velocities must be given for every point or '
                           'for none, got them for points '
                           f'{[k for k, h in enumerate(has_vel) if h]}')
    out = []
    for j, i in enumerate(indices):
        v = [vel[k][j] for k in range(len(points))] if all(has_vel) else None
        out.append((i, list(times), [pos[k][j] for k in range(len(points))], v))
    return out


# ----------------------------------------------------------------------------------------------
# The commander
# ----------------------------------------------------------------------------------------------

class HingeCommander:
    """Turn validated commands into new hinge schedules; holds configuration only.

    ``hinge_names``: shape (n,), in hinge order; ``limits``: n pairs (lo, hi) [rad];
    ``default_max_rate`` [rad/s] > 0: the rate limit of a target without one;
    ``max_accel`` [rad/s^2] > 0: the acceleration limit of every move.
    """

    def __init__(self, hinge_names, limits, default_max_rate, max_accel):
        self.hinge_names = tuple(str(n) for n in hinge_names)
        if len(set(self.hinge_names)) != len(self.hinge_names):
            raise CommandError(f'hinge names must be unique, got {list(self.hinge_names)}')
        self.limits = tuple(_check_limits(lim) for lim in limits)
        if len(self.limits) != len(self.hinge_names):
            raise CommandError(f'need one (lo, hi) pair per hinge ({len(self.hinge_names)}), '
                               f'got {len(self.limits)}')
        self.default_max_rate = _check_number(default_max_rate, 'default_max_rate')
        self.max_accel = _check_number(max_accel, 'max_accel')
        if self.default_max_rate <= 0.0 or self.max_accel <= 0.0:
            raise CommandError(f'default_max_rate and max_accel must be > 0, got '
                               f'{self.default_max_rate!r} and {self.max_accel!r}')

    def apply_targets(self, t, schedules, command_kind, payload):
        """Return a new tuple of schedules with the commanded hinges replanned at time ``t``.

        ``t`` [s]: the sim time of the command; ``schedules``: the current schedules, one per
        hinge (objects with ``evaluate``); ``command_kind``: one of :data:`COMMAND_KINDS`;
        ``payload``: ``(names, positions, velocities)`` for ``'targets'``, the values for
        ``'array'``, ``(joint_names, points)`` for ``'trajectory'``. Validates and plans
        every hinge before returning, so on CommandError nothing is replaced; hinges not
        commanded keep their schedule object.
        """
        t = _check_number(t, 'command time t')
        schedules = tuple(schedules)
        if len(schedules) != len(self.hinge_names):
            raise CommandError(f'need one schedule per hinge ({len(self.hinge_names)}), got '
                               f'{len(schedules)}')
        if command_kind == 'targets':
            try:
                names, positions, velocities = payload
            except (TypeError, ValueError):
                raise CommandError('targets payload must be (names, positions, '
                                   'velocities)') from None
            plans = validate_joint_targets(names, positions, velocities, self.hinge_names,
                                           self.limits, self.default_max_rate)
            new = {i: plan_move(t, *schedules[i].evaluate(t), target, rate, self.max_accel,
                                limits=self.limits[i]) for i, target, rate in plans}
        elif command_kind == 'array':
            targets = validate_array_command(payload, self.hinge_names, self.limits)
            new = {i: plan_move(t, *schedules[i].evaluate(t), target, self.default_max_rate,
                                self.max_accel, limits=self.limits[i])
                   for i, target in enumerate(targets)}
        elif command_kind == 'trajectory':
            try:
                joint_names, points = payload
            except (TypeError, ValueError):
                raise CommandError('trajectory payload must be (joint_names, '
                                   'points)') from None
            plans = validate_trajectory(joint_names, points, self.hinge_names, self.limits)
            new = {i: plan_trajectory(t, *schedules[i].evaluate(t), times, positions,
                                      velocities, limits=self.limits[i])
                   for i, times, positions, velocities in plans}
        else:
            raise CommandError(f'unknown command kind {command_kind!r}; valid kinds: '
                               f'{", ".join(COMMAND_KINDS)}')
        return tuple(new.get(i, s) for i, s in enumerate(schedules))
