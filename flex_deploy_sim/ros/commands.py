"""Hinge commands: validation of incoming commands and smooth motion planning.

Pure Python (numpy and scipy, no rclpy): the ROS node converts its messages to plain lists
and calls these functions. Three command kinds, after issue 4 ("Commands in"):

* ``targets`` (sensor_msgs/JointState): hinge names, target angles [rad], optional maximum
  rates [rad/s]; see :func:`validate_joint_targets` and :func:`plan_move`;
* ``array`` (std_msgs/Float64MultiArray): one target angle per hinge, in hinge order; see
  :func:`validate_array_command`;
* ``trajectory`` (trajectory_msgs/JointTrajectory): timed points, at most
  :data:`MAX_TRAJECTORY_POINTS`; see :func:`validate_trajectory` and
  :func:`plan_trajectory`.

:class:`HingeCommander` ties them together: validate, read the current hinge state from the
current schedules, plan, and return a new tuple of schedules. Validation and planning are
separate steps (:meth:`HingeCommander.validate`, :meth:`HingeCommander.plan`) so that the
node can validate every command of a burst and plan only the newest one per hinge.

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

Cost (issue 12, bench/bench_flood.py): planning a move from a moving state takes about
0.25 ms of CPU (closed-form extremes of the rest-ended quintic, a sampled screen of the
duration grid in one matrix product, an interpolating search of the boundary); the old
search took about 34 ms. A trajectory costs O(m) time and memory (scipy's banded cubic
spline, vectorised segments and extremes): 10,000 points in about 0.15 s.
"""

import bisect
from collections import deque
from dataclasses import dataclass
import math
import time

import numpy as np
from scipy.interpolate import CubicSpline

from flex_deploy_sim.errors import CommandError

COMMAND_KINDS = ('targets', 'array', 'trajectory')

#: The most points a trajectory may have; a longer one is rejected and changes nothing. A
#: trajectory of this many points is validated and planned in well under a second.
MAX_TRAJECTORY_POINTS = 10_000
#: How many planning times :class:`HingeCommander` keeps (``plan_seconds``), newest last.
PLAN_TIMES_KEPT = 200_000

# Duration search of plan_move: log-spaced candidates around a characteristic time, then
# a search of the bracket [last infeasible, first feasible] down to a relative width.
_GRID_DECADES = (-3.0, 3.0)
_GRID_POINTS = 241          # 40 per decade
_GRID_UNIT = np.logspace(_GRID_DECADES[0], _GRID_DECADES[1], _GRID_POINTS)
_BOUNDARY_RTOL = 1e-12
# A brake whose worst limit ratio is this close (relative) to the best one counts as best.
_BRAKE_RTOL = 1e-9
# Rounding allowance of the hinge-limit checks: a move that ends exactly on a limit is inside.
_LIMIT_RTOL = 1e-12
# Derivative coefficients below this fraction of the largest are dropped before root finding
# (a cubic spline segment's quartic and quintic terms are rounding noise).
_ROOT_TRIM = 1e-12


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
        """Return the exact (min, max) of the value on ``[t0, t1]`` [rad], ``t0 <= t1``.

        The candidates are ``t0``, ``t1``, the knots, and the real roots of each segment's
        derivative inside the segment (all segments at once: :func:`_window_value_range`).
        """
        t0, t1 = float(t0), float(t1)
        values = [self.evaluate(t0)[0], self.evaluate(t1)[0]]
        if t0 <= self.knots[-1] <= t1:
            values.append(float(self.hold))
        if self.coefficients:
            knots = np.asarray(self.knots)
            h = np.diff(knots)
            use = (knots[:-1] <= t1) & (knots[1:] >= t0)
            if use.any():
                start = knots[:-1][use]
                s_lo = np.clip((t0 - start) / h[use], 0.0, 1.0)
                s_hi = np.clip((t1 - start) / h[use], 0.0, 1.0)
                low, high = _window_value_range(np.asarray(self.coefficients)[use], h[use],
                                                s_lo, s_hi)
                values += [low, high]
        return min(values), max(values)

    @property
    def end_time(self):
        """Return the time [s] after which the schedule holds its end value."""
        return self.knots[-1]

    def to_dict(self):
        """Return a plain mapping of this schedule (type and parameters), for logging."""
        return {'type': 'piecewise_quintic', 'kind': self.kind, 'knots': list(self.knots),
                'coefficients': [list(c) for c in self.coefficients], 'hold': self.hold}


def _window_value_range(coefficients, h, s_lo, s_hi):
    """Return (min, max) over segments of their values on the windows ``[s_lo, s_hi]``.

    ``coefficients``: shape (n, 6), power basis in ``u`` [s]; ``h``: shape (n,), the
    durations [s]; ``s_lo``, ``s_hi``: shape (n,), windows in normalised time ``s = u / h``
    inside [0, 1]. In ``s`` the derivative is a quartic; coefficients below ``_ROOT_TRIM``
    of its largest are dropped, and the roots of each degree group are the eigenvalues of
    the stacked companion matrices. Every root's real part, clipped into its window, is a
    candidate: a point of the window can only give a value the segment takes, so complex or
    outside roots are harmless and a true extremum is never missed.
    """
    n = len(h)
    powers = h[:, None] ** np.arange(6)
    q = coefficients * powers                                  # q(s) = p(h s)
    d = q[:, 1:] * np.arange(1.0, 6.0)                         # q'(s), shape (n, 5)
    scale = np.abs(d).max(axis=1)
    with np.errstate(divide='ignore', invalid='ignore'):
        dn = np.where(scale[:, None] > 0.0, d / scale[:, None], 0.0)
    significant = np.abs(dn) > _ROOT_TRIM
    degree = np.where(significant.any(axis=1),
                      4 - np.argmax(significant[:, ::-1], axis=1), 0)
    roots = np.full((n, 4), np.nan)
    for deg in range(1, 5):
        rows = np.flatnonzero(degree == deg)
        if rows.size == 0:
            continue
        monic = dn[rows, :deg] / dn[rows, deg][:, None]
        companion = np.zeros((rows.size, deg, deg))
        companion[:, 0, :] = -monic[:, ::-1]
        if deg > 1:
            companion[:, np.arange(1, deg), np.arange(deg - 1)] = 1.0
        roots[rows, :deg] = np.linalg.eigvals(companion).real
    roots = np.where(np.isfinite(roots), roots, s_lo[:, None])
    s = np.concatenate([s_lo[:, None], s_hi[:, None],
                        np.clip(roots, s_lo[:, None], s_hi[:, None])], axis=1)
    values = np.zeros_like(s)
    for i in range(5, -1, -1):
        values = values * s + q[:, i:i + 1]
    return float(values.min()), float(values.max())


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


def _quintic_hermite_many(p0, v0, a0, p1, v1, a1, h):
    """Return the coefficients of :func:`quintic_hermite` for arrays of segments, (n, 6)."""
    dp = p1 - p0
    c3 = (20.0 * dp - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h * h) / (2.0 * h ** 3)
    c4 = (-30.0 * dp + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h * h) / (
        2.0 * h ** 4)
    c5 = (12.0 * dp - 6.0 * (v1 + v0) * h - (a0 - a1) * h * h) / (2.0 * h ** 5)
    return np.stack([p0, v0, 0.5 * a0, c3, c4, c5], axis=1)


# ----------------------------------------------------------------------------------------------
# Extremes of a segment that ends at rest
# ----------------------------------------------------------------------------------------------
#
# In normalised time s = u / T, the quintic Hermite from (p0, v0, a0) to (p0 + D, 0, 0) is
# q(s) = p0 + V s + A s^2 / 2 + c3 s^3 + c4 s^4 + c5 s^5 with V = v0 T, A = a0 T^2 and
# c3 = 10 D - 6 V - 3 A / 2, c4 = -15 D + 8 V + 3 A / 2, c5 = 6 D - 3 V - A / 2. Since
# q'(1) = q''(1) = 0, q'(s) = (1 - s)^2 k(s) and q''(s) = (1 - s) g(s) with the quadratics
# k = (V, A + 2 V, 5 c5) and g = (A, 6 c3 + A, -20 c5) (ascending powers), and
# q'''(s) = 6 c3 + 24 c4 s + 60 c5 s^2. Every extreme on [0, 1] is therefore at an end or at
# a root of a quadratic: closed form, a few microseconds in plain floats, or one numpy
# expression for a whole duration grid. The rate is q' / T, the acceleration q'' / T^2.


def _quadratic_points(k0, k1, k2):
    """Return points of (0, 1): the real roots of ``k0 + k1 s + k2 s^2`` and its vertex.

    The callers take extremes over candidate points, where any extra point of [0, 1] is
    harmless; the vertex stands for a double root computed as a close complex pair.
    """
    if k2 != 0.0:
        vertex = -k1 / (2.0 * k2)
        disc = k1 * k1 - 4.0 * k2 * k0
        if disc >= 0.0:
            q = -0.5 * (k1 + math.copysign(math.sqrt(disc), k1))
            points = (vertex, q / k2, k0 / q) if q != 0.0 else (vertex, q / k2)
        else:
            points = (vertex,)
    elif k1 != 0.0:
        points = (-k0 / k1,)
    else:
        return ()
    return [s for s in points if 0.0 < s < 1.0]


def _rest_interior_extremes(V, A, D):
    """Return (min, max of q - p0, max |q'|, max |q''|) at the critical points in (0, 1).

    Normalised as above; ``inf, -inf, -inf, -inf`` where there is none. With the ends
    (:func:`_rest_extremes`) these are the exact extremes on [0, 1]. (Plain float code:
    the planner evaluates it some ten times per move.)
    """
    c3 = 10.0 * D - 6.0 * V - 1.5 * A
    c4 = -15.0 * D + 8.0 * V + 1.5 * A
    c5 = 6.0 * D - 3.0 * V - 0.5 * A
    k1, k2 = A + 2.0 * V, 5.0 * c5
    g1, g2 = 6.0 * c3 + A, -20.0 * c5
    vmin, vmax = math.inf, -math.inf
    for s in _quadratic_points(V, k1, k2):
        value = s * (V + s * (0.5 * A + s * (c3 + s * (c4 + s * c5))))
        if value < vmin:
            vmin = value
        if value > vmax:
            vmax = value
    rate = -math.inf
    for s in _quadratic_points(A, g1, g2):
        r = (1.0 - s) * (1.0 - s) * abs(V + s * (k1 + s * k2))
        if r > rate:
            rate = r
    accel = -math.inf
    for s in _quadratic_points(6.0 * c3, 24.0 * c4, 60.0 * c5):
        r = (1.0 - s) * abs(A + s * (g1 + s * g2))
        if r > accel:
            accel = r
    return vmin, vmax, rate, accel


def _rest_extremes(V, A, D):
    """Return (min, max of q - p0, max |q'|, max |q''|) on [0, 1] (normalised, see above).

    The ends give q - p0 = 0 and D, |q'| = |V| and 0, |q''| = |A| and 0.
    """
    vmin, vmax, rate, accel = _rest_interior_extremes(V, A, D)
    return min(vmin, 0.0, D), max(vmax, 0.0, D), max(rate, abs(V)), max(accel, abs(A))


def _quadratic_points_many(k0, k1, k2):
    """Return candidate points, shape (3, n), in [0, 1]: :func:`_quadratic_points` for arrays.

    The two roots (from the clamped discriminant) and the vertex, clipped into [0, 1];
    undefined ones (a vanishing quadratic) are 0. As there, extra points are harmless.
    """
    with np.errstate(all='ignore'):
        q = -0.5 * (k1 + np.copysign(np.sqrt(np.maximum(k1 * k1 - 4.0 * k2 * k0, 0.0)), k1))
        points = np.stack([q / k2, k0 / q, -0.5 * k1 / k2])
    return np.fmin(np.fmax(points, 0.0), 1.0)       # fmax maps nan to 0


def _rest_rate_accel_many(V, A, D):
    """Return (max |q'|, max |q''|) of :func:`_rest_extremes` for arrays (broadcast)."""
    c3 = 10.0 * D - 6.0 * V - 1.5 * A
    c5 = 6.0 * D - 3.0 * V - 0.5 * A
    k1, k2 = A + 2.0 * V, 5.0 * c5
    g1, g2 = 6.0 * c3 + A, -20.0 * c5
    s = _quadratic_points_many(A, g1, g2)
    rate = np.maximum(((1.0 - s) ** 2 * np.abs(V + s * (k1 + s * k2))).max(axis=0), np.abs(V))
    s = _quadratic_points_many(6.0 * c3, 24.0 * (-15.0 * D + 8.0 * V + 1.5 * A), 60.0 * c5)
    accel = np.maximum(((1.0 - s) * np.abs(A + s * (g1 + s * g2))).max(axis=0), np.abs(A))
    return rate, accel


def _sample_basis(s):
    """Return the (3, 3 n) basis of the rest-ended quintic at the points ``s``, shape (n,).

    Rows: the factors of V, A and D (above); columns: the angle q - p0, then q', then q''.
    """
    value = np.stack([s - 6 * s**3 + 8 * s**4 - 3 * s**5,
                      0.5 * s**2 - 1.5 * s**3 + 1.5 * s**4 - 0.5 * s**5,
                      10 * s**3 - 15 * s**4 + 6 * s**5])
    rate = np.stack([1 - 18 * s**2 + 32 * s**3 - 15 * s**4,
                     s - 4.5 * s**2 + 6 * s**3 - 2.5 * s**4,
                     30 * s**2 - 60 * s**3 + 30 * s**4])
    accel = np.stack([-36 * s + 96 * s**2 - 60 * s**3,
                      1 - 9 * s + 18 * s**2 - 10 * s**3,
                      60 * s - 180 * s**2 + 120 * s**3])
    return np.concatenate([value, rate, accel], axis=1)


_SAMPLE_POINTS = np.linspace(0.0, 1.0, 33)
_SCREEN_CHUNK = 40          # one decade of the duration grid: the first feasible point is
#                             usually in the decade above the necessary duration
_SAMPLE_BASIS = _sample_basis(_SAMPLE_POINTS)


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


def _check_numbers(values, label):
    """Return ``values`` as a finite float array, shape (n,), or raise naming the index."""
    try:
        out = np.asarray(values, dtype=float)
        ok = out.ndim == 1 and bool(np.isfinite(out).all())
    except (TypeError, ValueError):
        ok = False
    if not ok:
        for i, x in enumerate(values):
            _check_number(x, f'{label}[{i}]')
        out = np.asarray([float(x) for x in values], dtype=float)
    return out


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


def _inside(vmin, vmax, lo, hi):
    """Return True if [vmin, vmax] lies in [lo, hi], up to rounding (1e-12 relative)."""
    tol = _LIMIT_RTOL * max(1.0, abs(vmin), abs(vmax))
    return lo - tol <= vmin and vmax <= hi + tol


def _duration_grid(t_ref):
    """Return the deterministic log-spaced candidate durations around ``t_ref`` [s]."""
    return t_ref * _GRID_UNIT


def _to_rest_excess(p0, v0, a0, target, T, max_rate, max_accel, lo, hi):
    """Return the worst limit excess of the move of duration ``T`` [s] to rest at ``target``.

    The quintic from (p0, v0, a0) to (target, 0, 0): the largest of |rate|/max_rate - 1,
    |accel|/max_accel - 1 and the distances [rad] by which the angle leaves [lo, hi] (with
    the rounding allowance of :func:`_inside`). The move respects every limit if and only
    if the excess is <= 0; the extremes are exact (:func:`_rest_extremes`).

    Returns ``(excess, parts)``: ``parts`` are those four excesses over the critical points
    inside the move only (-inf where there is none). The ends do not depend on ``T`` (the
    state at the start, rest at the target), so where a limit is first met it is met
    inside the move, by one of the parts, which crosses zero smoothly there; ``excess``
    may instead sit on an end's constant value, or switch between parts, which misleads an
    interpolating search (:func:`_refine_boundary`).
    """
    V, A, D = v0 * T, a0 * T * T, target - p0
    imin, imax, irate, iaccel = _rest_interior_extremes(V, A, D)
    end_lo, end_hi = (p0, p0 + D) if D >= 0.0 else (p0 + D, p0)
    vmin = p0 + imin if p0 + imin < end_lo else end_lo
    vmax = p0 + imax if p0 + imax > end_hi else end_hi
    tol = _LIMIT_RTOL * max(1.0, abs(vmin), abs(vmax))
    low, high = lo - tol, hi + tol
    parts = (irate / T / max_rate - 1.0, iaccel / (T * T) / max_accel - 1.0,
             low - (p0 + imin), (p0 + imax) - high)
    return max(abs(V) / T / max_rate - 1.0, abs(A) / (T * T) / max_accel - 1.0,
               low - end_lo, end_hi - high, *parts), parts


def _sampled_feasible(p0, v0, a0, target, grid, max_rate, max_accel, lo, hi):
    """Return, for each duration of ``grid``, False where the move is surely infeasible.

    The move's angle, rate and acceleration are linear in (V, A, D) = (v0 T, a0 T^2,
    target - p0) with fixed polynomials in ``s`` (``_SAMPLE_BASIS``), so one matrix product
    gives them at ``_SAMPLE_POINTS`` for every duration at once. Sampled extremes never
    exceed the true ones: a duration that fails here (by more than a 1e-9 rounding slack)
    fails :func:`_to_rest_excess` too. A pass is only a candidate.
    """
    n = len(_SAMPLE_POINTS)
    squares = grid * grid
    x = np.empty((len(grid), 3))
    x[:, 0] = grid
    x[:, 0] *= v0
    x[:, 1] = squares
    x[:, 1] *= a0
    x[:, 2] = target - p0
    y = x @ _SAMPLE_BASIS
    peaks = np.abs(y[:, n:]).reshape(len(grid), 2, n).max(axis=2)
    slack = 1.0 + 1e-9
    ok = (peaks[:, 0] <= slack * max_rate * grid) & (peaks[:, 1] <= slack * max_accel * squares)
    if lo > -math.inf or hi < math.inf:
        tol = 1e-9 * max(1.0, abs(p0), abs(lo) if math.isfinite(lo) else 0.0,
                         abs(hi) if math.isfinite(hi) else 0.0)
        values = y[:, :n]
        ok &= (values.min(axis=1) >= lo - tol - p0) & (values.max(axis=1) <= hi + tol - p0)
    return ok


def _refine_boundary(excess, a, parts_a, b, parts_b):
    """Return the feasible end of the bracket [a, b] shrunk to ``_BOUNDARY_RTOL`` of ``b``.

    ``excess(T)`` returns ``(e, parts)`` (:func:`_to_rest_excess`): the move is feasible
    where ``e <= 0``; ``a`` is infeasible, ``b`` feasible, ``parts_a`` and ``parts_b`` their
    parts. The search interpolates the part that is worst at ``a`` (a smooth function
    through the boundary) with Illinois (modified regula falsi) steps; a step that would
    move ``b`` by less than the tolerance probes ``b (1 - tol)`` instead, which ends the
    search when it is infeasible, and a bisection step replaces a step the interpolation
    cannot make or one after three that moved the same end. Usually six to ten evaluations
    (bisection takes about 36). The returned duration is one where ``e`` was computed
    <= 0.
    """
    weight_a = weight_b = 1.0
    side = 0
    for _ in range(200):
        width = b - a
        tol = _BOUNDARY_RTOL * b
        if width <= tol:
            break
        j = max(range(4), key=parts_a.__getitem__)
        fa, fb = parts_a[j] * weight_a, parts_b[j] * weight_b
        m = math.nan
        if abs(side) < 3 and fa > 0.0 and math.isfinite(fa) and -math.inf < fb <= 0.0:
            m = b - fb * width / (fb - fa)
            if b - m < tol:
                m = b - tol
        if not a < m < b:
            m = 0.5 * (a + b)
            side = 0
        e, parts = excess(m)
        if e <= 0.0:
            b, parts_b, weight_b = m, parts, 1.0
            side = side + 1 if side > 0 else 1
            if side >= 2:
                weight_a *= 0.5
        else:
            a, parts_a, weight_a = m, parts, 1.0
            side = side - 1 if side < 0 else -1
            if side <= -2:
                weight_b *= 0.5
    return b


def _smallest_feasible(p0, v0, a0, target, t_ref, max_rate, max_accel, lo, hi):
    """Return the smallest grid-bracketed duration [s] of a feasible move to rest, or None.

    Feasible: :func:`_to_rest_excess` <= 0. Grid points below the necessary duration
    ``max(|D| / max_rate, |v0| / max_accel)`` are skipped (the mean rate over the move is
    D / T and the mean acceleration -v0 / T, so a shorter move breaks a limit); the next
    ``_SCREEN_CHUNK`` points, then the rest, are screened (:func:`_sampled_feasible`), and
    the candidates are checked exactly in increasing order. The first feasible grid point
    is refined against the grid point before it (:func:`_refine_boundary`). The feasible
    end is kept, so the returned duration satisfies the limits exactly as
    :func:`_to_rest_excess` computes them.
    """
    def excess(T):
        return _to_rest_excess(p0, v0, a0, target, T, max_rate, max_accel, lo, hi)

    grid = _duration_grid(t_ref)
    necessary = max(abs(target - p0) / max_rate, abs(v0) / max_accel) * (1.0 - 1e-9)
    start = max(int(np.searchsorted(grid, necessary)) - 1, 0)
    for first, end in ((start, start + _SCREEN_CHUNK), (start + _SCREEN_CHUNK, len(grid))):
        chunk = grid[first:end]
        if not len(chunk):
            break
        for k in first + np.flatnonzero(_sampled_feasible(p0, v0, a0, target, chunk,
                                                          max_rate, max_accel, lo, hi)):
            b = float(grid[k])
            eb, parts_b = excess(b)
            if eb > 0.0:
                continue
            while k > 0:
                a = float(grid[k - 1])
                ea, parts_a = excess(a)
                if ea > 0.0:
                    return _refine_boundary(excess, a, parts_a, b, parts_b)
                b, parts_b, k = a, parts_a, k - 1     # the screen's slack let one pass
            return b
    return None


def _brake(p0, v0, a0, max_rate, max_accel, t_ref):
    """Return (coefficients, duration) of a segment that brings the hinge to rest.

    The rate is the cubic Hermite from (v0, a0) to (0, 0), so the angle is the quartic that
    ends at ``p1 = p0 + v0 T/2 + a0 T^2/12`` (the integral of that rate). The duration is the
    smallest grid value that respects both limits, or, when none does (the initial state
    itself violates them, or an acceleration towards a rate at its limit makes that
    unavoidable), the smallest grid value whose worst ratio |rate|/max_rate,
    |accel|/max_accel is within ``_BRAKE_RTOL`` of the smallest one. (The worst ratio is
    often the initial state's own over a range of durations: the tolerance makes the
    shortest of those the choice, not the one rounding favours.) The grid is evaluated at
    once (:func:`_rest_rate_accel_many`).
    """
    grid = _duration_grid(t_ref)
    V, A = v0 * grid, a0 * grid * grid
    rate, accel = _rest_rate_accel_many(V, A, V / 2.0 + A / 12.0)
    ratio = np.maximum(rate / grid / max_rate, accel / (grid * grid) / max_accel)
    bound = max(1.0, float(ratio.min()) * (1.0 + _BRAKE_RTOL))
    T = float(grid[np.flatnonzero(ratio <= bound)[0]])
    p1 = p0 + v0 * T / 2.0 + a0 * T * T / 12.0
    return quintic_hermite(p0, v0, a0, p1, 0.0, 0.0, T), T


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
    2. One quintic Hermite segment, with the smallest duration (the first feasible point of
       a grid over six decades around a characteristic time, then the boundary before it to
       1e-12 relative: :func:`_smallest_feasible`) for which |rate| <= max_rate,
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
    T = _smallest_feasible(p0, v0, a0, target, t_ref, max_rate, max_accel, lo, hi)
    if T is not None:
        c = quintic_hermite(p0, v0, a0, target, 0.0, 0.0, T)
        return PiecewiseQuintic(knots=(t0, t0 + T), coefficients=(c,), hold=target)

    c_brake, T_brake = _brake(p0, v0, a0, max_rate, max_accel, t_ref)
    p_rest = _poly_state(c_brake, T_brake)[0]
    dmin, dmax, _, _ = _rest_extremes(v0 * T_brake, a0 * T_brake * T_brake,
                                      v0 * T_brake / 2.0 + a0 * T_brake * T_brake / 12.0)
    vmin, vmax = p0 + dmin, p0 + dmax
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


def _clamped_spline_slopes(t, p, v_start, v_end):
    """Return the slopes [rad/s] at the knots of the clamped cubic spline, shape (m,).

    ``t``, ``p``: knot times [s] and values [rad], shape (m,), m >= 2; ``v_start``,
    ``v_end``: the end slopes [rad/s]. ``scipy.interpolate.CubicSpline`` with first-derivative
    end conditions solves the tridiagonal system in O(m) (a banded solver).
    """
    spline = CubicSpline(t, p, bc_type=((1, float(v_start)), (1, float(v_end))))
    return spline(t, 1)


def _hermite_cubic_accels(t, p, v):
    """Return the mean of the two one-sided cubic Hermite accelerations at the interior knots.

    ``t``, ``p``, ``v``: knot times [s], values [rad], rates [rad/s], shape (m,); returns
    shape (m - 2,) [rad/s^2].
    """
    hl, hr = t[1:-1] - t[:-2], t[2:] - t[1:-1]
    left = (6.0 * (p[:-2] - p[1:-1]) / hl + 2.0 * v[:-2] + 4.0 * v[1:-1]) / hl
    right = (6.0 * (p[2:] - p[1:-1]) / hr - 4.0 * v[1:-1] - 2.0 * v[2:]) / hr
    return 0.5 * (left + right)


def plan_trajectory(t0, theta0, rate0, accel0, times, positions, velocities=None,
                    limits=None):
    """Plan a C2 schedule through timed points, from the state at ``t0`` to rest at the end.

    ``t0`` [s] and ``theta0, rate0, accel0`` [rad, rad/s, rad/s^2]: the current state.
    ``times``: shape (m,), [s] relative to ``t0``, strictly increasing, > 0, at most
    :data:`MAX_TRAJECTORY_POINTS`. ``positions``: shape (m,), [rad]. ``velocities``: shape
    (m,) [rad/s] or None/empty; the last one must be 0 (the trajectory ends at rest).
    ``limits``: the hinge's (lo, hi) [rad] or None.

    Piecewise quintic Hermite through the knots ``t0, t0 + times``: each segment matches
    (p, v, a) at both of its ends, so the schedule is C2 by construction. The knot states:

    * at ``t0`` the given state; at the last point ``(position, 0, 0)``;
    * interior rates: the given velocities, or (default) the slopes of the clamped cubic
      spline through all knots with end slopes ``rate0`` and 0;
    * interior accelerations: the mean of the two one-sided cubic Hermite accelerations at
      the knot. With the default rates these are equal (that is the C2 condition of the
      cubic spline), so interior segments are exactly the spline's cubics; only the first
      and last segments differ, to meet ``accel0`` and the zero end acceleration.

    Every step is O(m) and vectorised. The timing is the caller's: rate and acceleration
    limits are not enforced. Raises CommandError for bad input or when the interpolant
    leaves ``limits`` between points.
    """
    t0 = _check_number(t0, 't0')
    p0, v0, a0 = (_check_number(x, n) for n, x in
                  (('theta0', theta0), ('rate0', rate0), ('accel0', accel0)))
    lo, hi = _check_limits(limits)
    times, positions = list(times), list(positions)
    if len(times) > MAX_TRAJECTORY_POINTS:
        raise CommandError(f'a trajectory has {len(times)} points, more than the limit of '
                           f'{MAX_TRAJECTORY_POINTS} points per trajectory')
    times = _check_numbers(times, 'times')
    positions = _check_numbers(positions, 'positions')
    if not len(times) or len(positions) != len(times):
        raise CommandError(f'need at least one point and one position per time, got '
                           f'{len(times)} times and {len(positions)} positions')
    steps = np.diff(np.concatenate([[0.0], times]))
    if not (steps > 0.0).all():
        i = int(np.flatnonzero(~(steps > 0.0))[0])
        raise CommandError(
            f'times must be strictly increasing and > 0: times[{i}] = {float(times[i])!r} s '
            f'is not > '
            f'{"times[%d] = %r s" % (i - 1, float(times[i - 1])) if i else "0"}')
    knot_t = np.concatenate([[t0], t0 + times])
    knot_p = np.concatenate([[p0], positions])
    if velocities is not None and len(velocities) > 0:
        if len(velocities) != len(times):
            raise CommandError(f'velocities must be empty or one per point ({len(times)}), '
                               f'got {len(velocities)}')
        vel = _check_numbers(list(velocities), 'velocities')
        if vel[-1] != 0.0:
            raise CommandError(f'the last velocity must be 0 (a trajectory ends at rest), '
                               f'got {float(vel[-1])!r} rad/s')
        knot_v = np.concatenate([[v0], vel])
    elif len(knot_t) > 2:
        knot_v = _clamped_spline_slopes(knot_t, knot_p, v0, 0.0)
        knot_v[0], knot_v[-1] = v0, 0.0
    else:
        knot_v = np.array([v0, 0.0])
    knot_a = np.zeros(len(knot_t))
    knot_a[0] = a0
    knot_a[1:-1] = _hermite_cubic_accels(knot_t, knot_p, knot_v)
    # Local times are differences of absolute knots, so consecutive segments meet exactly.
    coefficients = _quintic_hermite_many(knot_p[:-1], knot_v[:-1], knot_a[:-1], knot_p[1:],
                                         knot_v[1:], knot_a[1:], np.diff(knot_t))
    schedule = PiecewiseQuintic(knots=tuple(knot_t.tolist()),
                                coefficients=tuple(map(tuple, coefficients.tolist())),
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


def check_trajectory_length(n_points):
    """Raise CommandError if a trajectory of ``n_points`` points is longer than allowed.

    The limit is :data:`MAX_TRAJECTORY_POINTS`; the message names both numbers.
    """
    if n_points > MAX_TRAJECTORY_POINTS:
        raise CommandError(f'hinge_trajectory: {n_points} points, more than the limit of '
                           f'{MAX_TRAJECTORY_POINTS} points per trajectory '
                           f'(MAX_TRAJECTORY_POINTS); send it in parts')


def validate_trajectory(joint_names, points, hinge_names, limits):
    """Validate a JointTrajectory-like command; return one plan input per named joint.

    ``joint_names``: known, unique, non-empty; ``points``: a non-empty list of
    ``(time_from_start_s, positions, velocities)`` with times [s] strictly increasing and
    > 0, ``positions`` one finite angle [rad] per joint inside its limits, ``velocities``
    empty or one finite rate [rad/s] per joint. Returns
    ``[(index, times, positions, velocities or None)]``, one entry per joint, each list of
    shape (n_points,). Raises CommandError naming the offending index and values, or the
    number of points when there are more than :data:`MAX_TRAJECTORY_POINTS`.
    """
    indices = _check_names(joint_names, hinge_names, 'hinge_trajectory')
    points = list(points)
    if not points:
        raise CommandError('hinge_trajectory: no points given; need at least one')
    check_trajectory_length(len(points))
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

@dataclass(frozen=True)
class ValidCommand:
    """A validated command, ready to plan (:meth:`HingeCommander.validate`).

    ``kind``: one of :data:`COMMAND_KINDS`; ``plans``: ``((index, spec), ...)``, one per
    commanded hinge, where ``spec`` is ``('move', target [rad], max_rate [rad/s])`` or
    ``('trajectory', times [s], positions [rad], velocities [rad/s] or None)``.
    """

    kind: str
    plans: tuple

    @property
    def hinges(self):
        """The indices of the commanded hinges."""
        return frozenset(i for i, _ in self.plans)


class HingeCommander:
    """Turn validated commands into new hinge schedules; holds configuration only.

    ``hinge_names``: shape (n,), in hinge order; ``limits``: n pairs (lo, hi) [rad];
    ``default_max_rate`` [rad/s] > 0: the rate limit of a target without one;
    ``max_accel`` [rad/s^2] > 0: the acceleration limit of every move.

    Attributes ``plan_seconds`` and ``plan_cpu_seconds``: the wall and thread CPU time [s] of
    each :meth:`plan` call (the last :data:`PLAN_TIMES_KEPT`), what bench/bench_flood.py
    reports as the planning time.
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
        self.plan_seconds = deque(maxlen=PLAN_TIMES_KEPT)
        self.plan_cpu_seconds = deque(maxlen=PLAN_TIMES_KEPT)

    def validate(self, command_kind, payload):
        """Validate a command without planning it; return a :class:`ValidCommand`.

        ``command_kind``: one of :data:`COMMAND_KINDS`; ``payload``: ``(names, positions,
        velocities)`` for ``'targets'``, the values for ``'array'``, ``(joint_names,
        points)`` for ``'trajectory'``. Raises CommandError naming the problem.
        """
        if command_kind == 'targets':
            try:
                names, positions, velocities = payload
            except (TypeError, ValueError):
                raise CommandError('targets payload must be (names, positions, '
                                   'velocities)') from None
            plans = tuple((i, ('move', target, rate)) for i, target, rate in
                          validate_joint_targets(names, positions, velocities,
                                                 self.hinge_names, self.limits,
                                                 self.default_max_rate))
        elif command_kind == 'array':
            targets = validate_array_command(payload, self.hinge_names, self.limits)
            plans = tuple((i, ('move', target, self.default_max_rate))
                          for i, target in enumerate(targets))
        elif command_kind == 'trajectory':
            try:
                joint_names, points = payload
            except (TypeError, ValueError):
                raise CommandError('trajectory payload must be (joint_names, '
                                   'points)') from None
            plans = tuple((i, ('trajectory', times, positions, velocities))
                          for i, times, positions, velocities in
                          validate_trajectory(joint_names, points, self.hinge_names,
                                              self.limits))
        else:
            raise CommandError(f'unknown command kind {command_kind!r}; valid kinds: '
                               f'{", ".join(COMMAND_KINDS)}')
        return ValidCommand(command_kind, plans)

    def plan(self, t, schedules, command):
        """Plan every hinge of ``command`` (a :class:`ValidCommand`) from its state at ``t``.

        ``t`` [s]: the sim time; ``schedules``: the current schedules, one per hinge.
        Returns ``{index: PiecewiseQuintic}``; raises CommandError when a hinge cannot be
        planned (nothing is replaced then). The wall time goes to ``plan_seconds``, the
        thread's CPU time to ``plan_cpu_seconds``.
        """
        start, start_cpu = time.perf_counter(), time.thread_time()
        try:
            new = {}
            for i, spec in command.plans:
                state = schedules[i].evaluate(t)
                if spec[0] == 'move':
                    new[i] = plan_move(t, *state, spec[1], spec[2], self.max_accel,
                                       limits=self.limits[i])
                else:
                    new[i] = plan_trajectory(t, *state, spec[1], spec[2], spec[3],
                                             limits=self.limits[i])
            return new
        finally:
            self.plan_seconds.append(time.perf_counter() - start)
            self.plan_cpu_seconds.append(time.thread_time() - start_cpu)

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
        new = self.plan(t, schedules, self.validate(command_kind, payload))
        return tuple(new.get(i, s) for i, s in enumerate(schedules))
