"""Hinge commands: validation of incoming commands and smooth motion planning.

Pure Python (numpy, scipy and ruckig, no rclpy): the ROS node converts its messages to plain
lists and calls these functions. Three command kinds:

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
degree <= 5 in the local time ``u = t - knots[k]`` [s]. A move to a target is ruckig's
time-optimal jerk-limited trajectory (the generator MoveIt 2 uses), converted exactly: each
of its constant-jerk phases is one cubic segment (:func:`schedule_from_ruckig`), so the
angle is C2 and the jerk piecewise constant. A trajectory is a C2 piecewise quintic Hermite
through its points (interior segments: the clamped cubic spline).

Symbols: ``p`` angle [rad], ``v`` rate [rad/s], ``a`` acceleration [rad/s^2], ``j`` jerk
[rad/s^3], ``h`` or ``T`` a segment duration [s], ``s = u / T`` the normalised time of a
segment. Planning is deterministic: the same inputs give the same schedule, so a recorded
command stream re-applied at the same sim times reproduces a run.

Cost (bench/bench_flood.py): one ruckig calculation per move (tens of microseconds). A
trajectory costs O(m) time and memory (scipy's banded cubic spline, vectorised segments and
the exact extremes of angle, rate and acceleration): 10,000 points in a fraction of a second.
"""

import bisect
from collections import deque
from dataclasses import dataclass
import math
import time

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory
from scipy.interpolate import CubicSpline

from flex_deploy_sim.errors import CommandError

COMMAND_KINDS = ('targets', 'array', 'trajectory')

#: The most points a trajectory may have; a longer one is rejected and changes nothing. A
#: trajectory of this many points is validated and planned in well under a second.
MAX_TRAJECTORY_POINTS = 10_000
#: How many planning times :class:`HingeCommander` keeps (``plan_seconds``), newest last.
PLAN_TIMES_KEPT = 200_000

# Rounding allowance of the limit checks: a move that ends exactly on a limit is inside.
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
    """Return (min, max) over all segments of :func:`_window_ranges`."""
    low, high = _window_ranges(coefficients, h, s_lo, s_hi)
    return float(low.min()), float(high.max())


def _window_ranges(coefficients, h, s_lo, s_hi):
    """Return (min, max), each shape (n,), of each segment's values on ``[s_lo, s_hi]``.

    ``coefficients``: shape (n, 6), power basis in ``u`` [s]; ``h``: shape (n,), the
    durations [s]; ``s_lo``, ``s_hi``: shape (n,), windows in normalised time ``s = u / h``
    inside [0, 1]. In ``s`` the derivative is a quartic; coefficients below ``_ROOT_TRIM``
    of its largest are dropped, and the roots of each degree group are the eigenvalues of
    the stacked companion matrices (in closed form for degrees 1 and 2: the spline's
    cubics). Every root's real part, clipped into its window, is a candidate: a point of the
    window can only give a value the segment takes, so complex or outside roots are harmless
    and a true extremum is never missed.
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
        if deg <= 2:        # closed form: the real parts of the roots, as eigvals gives them
            half = 0.5 * monic[:, -1]
            spread = np.sqrt(np.maximum(half * half - monic[:, 0], 0.0)) if deg == 2 else 0.0
            roots[rows, 0] = -half - spread if deg == 2 else -monic[:, 0]
            if deg == 2:
                roots[rows, 1] = -half + spread
            continue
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
    return values.min(axis=1), values.max(axis=1)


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


def _check_jerk(max_jerk):
    """Return ``max_jerk`` [rad/s^3] as a finite float > 0, or raise CommandError."""
    j = _check_number(max_jerk, 'max_jerk')
    if j <= 0.0:
        raise CommandError(f'max_jerk must be > 0 rad/s^3, got {j!r}')
    return j


def _inside(vmin, vmax, lo, hi):
    """Return True if [vmin, vmax] lies in [lo, hi], up to rounding (1e-12 relative)."""
    tol = _LIMIT_RTOL * max(1.0, abs(vmin), abs(vmax))
    return lo - tol <= vmin and vmax <= hi + tol


def default_max_jerk(max_rate, max_accel):
    """Return the default jerk limit [rad/s^3], ``max_accel**2 / max_rate``.

    With it, a move from rest that reaches ``max_rate`` has a triangular acceleration that
    just touches ``max_accel``: the acceleration ramps up and down in ``max_rate /
    max_accel`` each (the time the rate takes to reach its limit at full acceleration), so
    the rate rises smoothly over ``2 max_rate / max_accel``, like a cycloid, with no step
    in the acceleration. (A larger jerk gives shorter moves with sharper acceleration
    corners; ``max_rate`` is then still reached.)
    """
    return max_accel * max_accel / max_rate


def _phase_segment(p, v, a, j):
    """Return the coefficients (6,) of a constant-jerk phase from state (p, v, a), jerk j."""
    return (float(p), float(v), 0.5 * float(a), float(j) / 6.0, 0.0, 0.0)


def _ruckig_segments(traj):
    """Return ``[(duration, coefficients)]`` of a one-dof, one-section ruckig trajectory.

    ruckig's profile is an optional brake (up to two phases, ``profile.brake``) then seven
    phases; each phase ``i`` has a duration ``t[i]``, a jerk ``j[i]`` and its start state
    ``p[i], v[i], a[i]``, from which ruckig's own ``at_time`` integrates. Each phase becomes
    the cubic ``p + v u + a/2 u^2 + j/6 u^3`` of :func:`_phase_segment`; phases of zero
    duration are left out.
    """
    profile = traj.profiles[0][0]
    brake = profile.brake
    phases = []
    if brake.duration > 0.0:
        phases += zip(brake.t, brake.j, brake.p, brake.v, brake.a)
    phases += zip(profile.t, profile.j, profile.p, profile.v, profile.a)
    return [(t, _phase_segment(p, v, a, j)) for t, j, p, v, a in phases if t > 0.0]


def _schedule(t0, segments, hold):
    """Return the :class:`PiecewiseQuintic` of consecutive ``(duration, coefficients)``.

    Knots are ``t0`` plus the running sum of the durations; a segment too short to advance
    the knot in floating point is left out (its neighbours meet to rounding).
    """
    knots, coefficients = [t0], []
    offset = 0.0
    for duration, c in segments:
        offset += duration
        if t0 + offset > knots[-1]:
            knots.append(t0 + offset)
            coefficients.append(c)
    return PiecewiseQuintic(knots=tuple(knots), coefficients=tuple(coefficients),
                            hold=float(hold))


def schedule_from_ruckig(t0, traj, hold):
    """Return ruckig's one-dof trajectory ``traj``, started at ``t0`` [s], as a schedule.

    The :class:`PiecewiseQuintic` has one cubic segment per phase (:func:`_ruckig_segments`)
    and holds ``hold`` [rad] (the target) after ``t0 + traj.duration``; it equals
    ``traj.at_time(t - t0)`` to rounding. Its ``value_range`` is exact; ruckig's own
    ``position_extrema`` can be narrower than the motion (a constant-acceleration phase in
    which the rate changes sign is not searched, pantor/ruckig#215), so they are not used.
    """
    return _schedule(float(t0), _ruckig_segments(traj), hold)


def _ruckig_move(p0, v0, a0, target, max_rate, max_accel, max_jerk):
    """Return ruckig's time-optimal trajectory from (p0, v0, a0) to (target, 0, 0)."""
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [p0], [v0], [a0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [target], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [max_rate], [max_accel], [max_jerk]
    traj = Trajectory(1)
    try:
        result = Ruckig(1).calculate(inp, traj)
    except RuckigError as exc:
        result = exc
    if result != Result.Working:
        raise CommandError(
            f'no move from {p0!r} rad at {v0!r} rad/s (accel {a0!r} rad/s^2) to {target!r} '
            f'rad with max_rate {max_rate!r} rad/s, max_accel {max_accel!r} rad/s^2 and '
            f'max_jerk {max_jerk!r} rad/s^3: ruckig says {str(result).strip()}')
    return traj


def _braking_phases(v0, a0, max_accel, max_jerk):
    """Return ``[(duration, jerk)]`` of the time-optimal stop to zero rate and acceleration.

    Closed form. Let ``s`` be the sign of ``v_z = v0 + a0 |a0| / (2 j)``, the rate at which
    the acceleration would reach zero at full jerk ``j``; in the frame ``V = s v0``,
    ``A = s a0`` the stop decelerates. An acceleration below ``-max_accel`` is first brought
    to ``-max_accel`` (jerk +j, which leaves ``v_z`` unchanged). Then the jerk is -j until
    the peak deceleration ``a_p``, held there while ``a_p = max_accel``, and +j back to zero:
    the rate balance ``V + A^2 / (2 j) - a_p^2 / j - a_p t_hold = 0`` gives
    ``a_p = sqrt(j V + A^2 / 2)`` without a hold (if that is <= max_accel), else
    ``t_hold = (V + A^2 / (2 j) - max_accel^2 / j) / max_accel``. The phases are
    ``(A + a_p) / j``, ``t_hold`` and ``a_p / j``.
    """
    j = max_jerk
    v_zero = v0 + a0 * abs(a0) / (2.0 * j)
    if v_zero == 0.0:
        return [(abs(a0) / j, -math.copysign(j, a0))] if a0 != 0.0 else []
    s = math.copysign(1.0, v_zero)
    V, A = s * v0, s * a0
    phases = []
    if A < -max_accel:
        t = (-max_accel - A) / j
        phases.append((t, s * j))
        V, A = V + A * t + 0.5 * j * t * t, -max_accel
    peak = math.sqrt(max(j * V + 0.5 * A * A, 0.0))
    hold = 0.0
    if peak > max_accel:
        peak = max_accel
        hold = max((V + A * A / (2.0 * j) - max_accel * max_accel / j) / max_accel, 0.0)
    phases += [((A + peak) / j, -s * j), (hold, 0.0), (peak / j, s * j)]
    return [(t, jerk) for t, jerk in phases if t > 0.0]


def _braking_segments(p0, v0, a0, max_accel, max_jerk):
    """Return ``([(duration, coefficients)], end angle)`` of :func:`_braking_phases`' stop."""
    segments = []
    p, v, a = p0, v0, a0
    for t, j in _braking_phases(v0, a0, max_accel, max_jerk):
        segments.append((t, _phase_segment(p, v, a, j)))
        p, v, a = (p + t * (v + t * (0.5 * a + t * j / 6.0)), v + t * (a + 0.5 * t * j),
                   a + t * j)
    return segments, p


def _phase_turns(p, v, a, j, t):
    """Return the angles at the zeros of the rate ``v + a u + j u^2 / 2`` for 0 < u <= t."""
    if j == 0.0:
        roots = [-v / a] if a != 0.0 else []
    else:
        disc = a * a - 2.0 * j * v
        roots = [(-a + sign * math.sqrt(disc)) / j for sign in (-1.0, 1.0)] if (
            disc >= 0.0) else []
    return [p + u * (v + u * (0.5 * a + u * j / 6.0)) for u in roots if 0.0 < u <= t]


def _cubic_segments_range(segments, p_end):
    """Return the exact (min, max) angle [rad] of consecutive constant-jerk segments.

    ``segments``: ``[(duration, coefficients)]`` of :func:`_phase_segment`; ``p_end``: the
    end angle. The candidates are every segment's start, ``p_end`` and the zeros of each
    segment's rate (:func:`_phase_turns`): plain floats, a few microseconds for a move.
    """
    values = [p_end]
    for t, (p, v, half_a, sixth_j, _, _) in segments:
        values.append(p)
        values += _phase_turns(p, v, 2.0 * half_a, 6.0 * sixth_j, t)
    return min(values), max(values)


def _highest_unavoidable(p0, v0, a0, max_accel, max_jerk):
    """Return the highest angle [rad] that every motion from (p0, v0, a0) reaches.

    The hardest deceleration (the jerk at its limit towards ``-max_accel``, then that
    acceleration held) has, at every time, the smallest acceleration any allowed motion can
    have, hence the smallest rate and angle; its angle rises until its rate turns negative
    and falls for ever after. Its highest angle, at ``p0`` or at a zero of its rate (phase 1:
    a quadratic; phase 2: ``p1 + v1^2 / (2 max_accel)``), is reached by every motion.
    """
    j = -math.copysign(max_jerk, a0 + max_accel)
    t1 = abs(a0 + max_accel) / max_jerk
    values = [p0] + _phase_turns(p0, v0, a0, j, t1)
    v1 = v0 + t1 * (a0 + 0.5 * t1 * j)
    if v1 > 0.0:
        p1 = p0 + t1 * (v0 + t1 * (0.5 * a0 + t1 * j / 6.0))
        values.append(p1 + v1 * v1 / (2.0 * max_accel))
    return max(values)


def braking_range(p0, v0, a0, max_accel, max_jerk):
    """Return the (min, max) angle [rad] that every motion from the hinge's state reaches.

    From angle ``p0`` [rad], rate ``v0`` [rad/s] and acceleration ``a0`` [rad/s^2], with
    ``max_accel`` [rad/s^2] and ``max_jerk`` [rad/s^3]: the turning points of braking as
    hard as the limits allow, in each direction (:func:`_highest_unavoidable`, closed
    form). Moving at ``v0 > 0`` from zero acceleration, the upper end is
    ``p0 + (2/3) v0 sqrt(2 v0 / j)`` when ``v0 <= max_accel**2 / (2 j)`` (the turn inside
    the jerk phase), else ``p0 + v0 a / j - a^3 / (6 j^2) + (v0 - a^2 / (2 j))^2 / (2 a)``
    (``a = max_accel``, ``j = max_jerk``). No move from that state stays inside a range
    that this one leaves.
    """
    return (-_highest_unavoidable(-p0, -v0, -a0, max_accel, max_jerk),
            _highest_unavoidable(p0, v0, a0, max_accel, max_jerk))


def plan_move(t0, theta0, rate0, accel0, target, max_rate, max_accel, limits=None,
              max_jerk=None):
    """Plan a smooth move from the hinge state at ``t0`` to ``target`` at rest.

    ``t0`` [s]; ``theta0`` [rad], ``rate0`` [rad/s], ``accel0`` [rad/s^2]: the current state
    (from the current schedule at ``t0``, so replanning mid-move is smooth); ``target`` [rad];
    ``max_rate`` [rad/s] > 0, ``max_accel`` [rad/s^2] > 0, ``max_jerk`` [rad/s^3] > 0 (None:
    :func:`default_max_jerk` of ``max_rate`` and ``max_accel``); ``limits``: the hinge's
    (lo, hi) [rad] or None. Returns a :class:`PiecewiseQuintic` whose value, rate and
    acceleration equal the given state at ``t0`` and ``(target, 0, 0)`` at its end and
    after.

    The move is ruckig's time-optimal one within the three limits (a state beyond them is
    first brought inside by ruckig's brake), one cubic segment per constant-jerk phase
    (:func:`schedule_from_ruckig`). It may overshoot the target (when arriving fast) inside
    the hinge limits, which are checked with the schedule's exact ``value_range`` (not
    ruckig's ``position_extrema``: ruckig 0.19 misses the turn of a constant-acceleration
    phase, upstream issue pantor/ruckig#215). If it leaves them, and braking alone stays
    inside
    (:func:`braking_range`), the plan is that stop followed by ruckig's move from rest.

    Raises CommandError for non-finite input, non-positive limits, a target outside
    ``limits``, or a state from which braking alone leaves ``limits`` (naming the range
    braking reaches).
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
    max_jerk = _check_jerk(default_max_jerk(max_rate, max_accel) if max_jerk is None
                           else max_jerk)
    lo, hi = _check_limits(limits)
    if not lo <= target <= hi:
        raise CommandError(f'target {target!r} rad is outside the hinge limits [{lo}, {hi}]')
    if v0 == 0.0 and a0 == 0.0 and target == p0:
        return PiecewiseQuintic(knots=(t0,), coefficients=(), hold=target)

    segments = _ruckig_segments(_ruckig_move(p0, v0, a0, target, max_rate, max_accel,
                                             max_jerk))
    if _inside(*_cubic_segments_range(segments, target), lo, hi):
        return _schedule(t0, segments, target)
    vmin, vmax = braking_range(p0, v0, a0, max_accel, max_jerk)
    if not _inside(vmin, vmax, lo, hi):
        raise CommandError(
            f'the hinge at {p0!r} rad moving at {v0!r} rad/s (accel {a0!r} rad/s^2) cannot '
            f'reach {target!r} rad inside the hinge limits [{lo}, {hi}] with max_accel '
            f'{max_accel!r} rad/s^2 and max_jerk {max_jerk!r} rad/s^3: braking alone reaches '
            f'[{vmin!r}, {vmax!r}] rad')
    segments, p_rest = _braking_segments(p0, v0, a0, max_accel, max_jerk)
    if p_rest != target:
        segments += _ruckig_segments(_ruckig_move(p_rest, 0.0, 0.0, target, max_rate,
                                                  max_accel, max_jerk))
    low, high = _cubic_segments_range(segments, target)
    if not _inside(low, high, lo, hi):
        raise CommandError(f'the move to {target!r} rad passes through [{low!r}, {high!r}] '
                           f'rad, outside the hinge limits [{lo}, {hi}]')
    return _schedule(t0, segments, target)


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


def _derivative_peaks(coefficients, h, order):
    """Return each segment's exact max |d^order value / du^order| on [0, h], shape (n,).

    ``coefficients``: shape (n, 6), power basis in ``u`` [s]; ``h``: shape (n,) [s]. The
    derivative is again a polynomial of degree <= 5 (padded with zeros), whose extremes
    :func:`_window_ranges` finds from the roots of its own derivative.
    """
    d = coefficients
    for _ in range(order):
        d = d[:, 1:] * np.arange(1.0, d.shape[1])
    d = np.concatenate([d, np.zeros((len(d), 6 - d.shape[1]))], axis=1)
    zeros = np.zeros(len(h))
    low, high = _window_ranges(d, h, zeros, zeros + 1.0)
    return np.maximum(-low, high)


def _check_segment_limit(peaks, limit, times, what, unit, name):
    """Raise CommandError naming the first segment whose ``peaks`` exceed ``limit``.

    Segment k runs from the start (k = 0) or ``times[k - 1]`` to ``times[k]`` [s], relative
    to the start; ``what``, ``unit`` and ``name`` word the message (the quantity, its unit,
    the limit's parameter name).
    """
    over = np.flatnonzero(peaks > limit * (1.0 + _LIMIT_RTOL))
    if len(over):
        k = int(over[0])
        start = f'points[{k - 1}] at {float(times[k - 1])!r} s' if k else 'the current state'
        raise CommandError(
            f'hinge_trajectory: segment {k} (to points[{k}] at {float(times[k])!r} s, from '
            f'{start}) reaches a peak {what} of {float(peaks[k])!r} {unit}, more than the limit '
            f'({name} {limit!r} {unit}); {len(over)} of {len(peaks)} segments exceed it: '
            f'slow the trajectory down')


def plan_trajectory(t0, theta0, rate0, accel0, times, positions, velocities=None,
                    limits=None, max_rate=None, max_accel=None):
    """Plan a C2 schedule through timed points, from the state at ``t0`` to rest at the end.

    ``t0`` [s] and ``theta0, rate0, accel0`` [rad, rad/s, rad/s^2]: the current state.
    ``times``: shape (m,), [s] relative to ``t0``, strictly increasing, > 0, at most
    :data:`MAX_TRAJECTORY_POINTS`. ``positions``: shape (m,), [rad]. ``velocities``: shape
    (m,) [rad/s] or None/empty; the last one must be 0 (the trajectory ends at rest).
    ``limits``: the hinge's (lo, hi) [rad] or None. ``max_rate`` [rad/s] and ``max_accel``
    [rad/s^2]: limits of |rate| and |acceleration| anywhere on the schedule, or None for
    none (the node passes ``default_max_rate`` and ``max_accel``).

    Piecewise quintic Hermite through the knots ``t0, t0 + times``: each segment matches
    (p, v, a) at both of its ends, so the schedule is C2 by construction. The knot states:

    * at ``t0`` the given state; at the last point ``(position, 0, 0)``;
    * interior rates: the given velocities, or (default) the slopes of the clamped cubic
      spline through all knots with end slopes ``rate0`` and 0;
    * interior accelerations: the mean of the two one-sided cubic Hermite accelerations at
      the knot. With the default rates these are equal (that is the C2 condition of the
      cubic spline), so interior segments are exactly the spline's cubics; only the first
      and last segments differ, to meet ``accel0`` and the zero end acceleration.

    Every step is O(m) and vectorised. The timing is the caller's; the rate and
    acceleration limits are checked exactly (each segment's derivative extremes:
    :func:`_derivative_peaks`). Raises CommandError for bad input, when the interpolant
    leaves ``limits`` between points, or when it exceeds ``max_rate`` or ``max_accel``
    (naming the first such segment, the value reached and the limit).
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
    h = np.diff(knot_t)
    for order, limit, what, unit, name in ((1, max_rate, 'rate', 'rad/s', 'default_max_rate'),
                                           (2, max_accel, 'acceleration', 'rad/s^2',
                                            'max_accel')):
        if limit is not None:
            _check_segment_limit(_derivative_peaks(coefficients, h, order), limit, times,
                                 what, unit, name)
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
    ``max_accel`` [rad/s^2] > 0: the acceleration limit of every move; ``max_jerk``
    [rad/s^3] > 0: the jerk limit of every move, None for :func:`default_max_jerk` of
    ``default_max_rate`` and ``max_accel`` (``max_accel**2 / default_max_rate``: the
    acceleration ramps in the time the rate takes to reach its limit). Trajectories are
    refused when they exceed ``default_max_rate`` or ``max_accel`` anywhere.

    Attributes ``plan_seconds`` and ``plan_cpu_seconds``: the wall and thread CPU time [s] of
    each :meth:`plan` call (the last :data:`PLAN_TIMES_KEPT`), what bench/bench_flood.py
    reports as the planning time.
    """

    def __init__(self, hinge_names, limits, default_max_rate, max_accel, max_jerk=None):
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
        if max_jerk is None:
            max_jerk = default_max_jerk(self.default_max_rate, self.max_accel)
            if not 0.0 < max_jerk < math.inf:
                raise CommandError(f'the default max_jerk = max_accel**2 / default_max_rate '
                                   f'= {max_jerk!r} rad/s^3 must be finite and > 0; give '
                                   f'max_jerk or less extreme limits')
        self.max_jerk = _check_jerk(max_jerk)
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
                                       limits=self.limits[i], max_jerk=self.max_jerk)
                else:
                    new[i] = plan_trajectory(t, *state, spec[1], spec[2], spec[3],
                                             limits=self.limits[i],
                                             max_rate=self.default_max_rate,
                                             max_accel=self.max_accel)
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
