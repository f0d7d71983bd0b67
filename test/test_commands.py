"""Tests of flex_deploy_sim.ros.commands: planned moves, trajectories, validation, the commander.

Tolerances and their provenance:

* continuity at knots (CONT_TOL = 1e-9, absolute in rad, rad/s, rad/s^2): the left limit is
  the previous segment's polynomial evaluated at its own end by an independent numpy
  evaluation (:func:`_left_state`), the right value the schedule's ``evaluate``; they differ
  only by rounding (~1e-15);
* limits (LIMIT_RTOL = 1e-9, relative to the limit), sampled on 20001 points per move;
* finite differences (FD_RTOL = 1e-6, relative to the derivative's scale): central
  differences with step 1e-5 of the duration; the truncation error O(h^2 f''') is ~1e-10.
"""

import json
import math

import numpy as np
import pytest

from flex_deploy_sim.errors import CommandError
from flex_deploy_sim.ros.commands import (COMMAND_KINDS, HingeCommander, PiecewiseQuintic,
                                          plan_move, plan_trajectory, quintic_hermite,
                                          validate_array_command, validate_joint_targets,
                                          validate_trajectory)
from flex_deploy_sim.scenario.schedules import Cycloidal, Hold

CONT_TOL = 1e-9
LIMIT_RTOL = 1e-9
FD_RTOL = 1e-6
N_SAMPLES = 20001

HINGES = ('root', 'mid', 'tip')
LIMITS = ((-1.0, 2.0), (0.0, math.pi), (-math.pi, math.pi))
MAX_RATE = 0.5      # rad/s
MAX_ACCEL = 0.2     # rad/s^2


def _left_state(schedule, k):
    """Return (value, rate, accel) of segment k - 1 at its end, by numpy's polyval."""
    c = np.array(schedule.coefficients[k - 1])
    h = schedule.knots[k] - schedule.knots[k - 1]
    d1 = np.polynomial.polynomial.polyder(c)
    d2 = np.polynomial.polynomial.polyder(d1)
    pv = np.polynomial.polynomial.polyval
    return pv(h, c), pv(h, d1), pv(h, d2)


def _assert_state(actual, expected, tol=CONT_TOL):
    """Assert value, rate and accel agree, each to ``tol``."""
    for name, a, b in zip(('value', 'rate', 'accel'), actual, expected):
        assert abs(a - b) <= tol, f'{name}: {a!r} != {b!r}'


def _assert_c2_at_knots(schedule):
    """Assert value, rate and accel are continuous at every interior knot and at the end."""
    for k in range(1, len(schedule.knots)):
        _assert_state(schedule.evaluate(schedule.knots[k]), _left_state(schedule, k))


def _samples(schedule):
    """Return (times, states) sampled densely over the schedule's span; states (N, 3)."""
    t = np.linspace(schedule.knots[0], schedule.knots[-1], N_SAMPLES)
    return t, np.array([schedule.evaluate(ti) for ti in t])


def _assert_limits(schedule, max_rate, max_accel, t_from=None):
    """Assert |rate| <= max_rate and |accel| <= max_accel on samples (from ``t_from``)."""
    t, states = _samples(schedule)
    if t_from is not None:
        states = states[t >= t_from]
    assert np.abs(states[:, 1]).max() <= max_rate * (1.0 + LIMIT_RTOL)
    assert np.abs(states[:, 2]).max() <= max_accel * (1.0 + LIMIT_RTOL)


def _assert_fd_derivatives(schedule, times, rate_scale, accel_scale):
    """Assert rate = d value/dt and accel = d rate/dt by central differences."""
    h = 1e-5 * (schedule.knots[-1] - schedule.knots[0])
    for t in times:
        vp, rp, _ = schedule.evaluate(t + h)
        vm, rm, _ = schedule.evaluate(t - h)
        _, rate, accel = schedule.evaluate(t)
        assert abs((vp - vm) / (2 * h) - rate) <= FD_RTOL * rate_scale
        assert abs((rp - rm) / (2 * h) - accel) <= FD_RTOL * accel_scale


def _interior_times(schedule, fractions=(0.1, 0.33, 0.5, 0.71, 0.93)):
    """Return times at the given fractions of every segment."""
    return [a + f * (b - a) for a, b in zip(schedule.knots[:-1], schedule.knots[1:])
            for f in fractions]


# ----------------------------------------------------------------------------------------------
# The quintic Hermite segment
# ----------------------------------------------------------------------------------------------

def test_quintic_hermite_matches_both_end_states():
    c = quintic_hermite(0.3, -0.2, 0.7, 1.1, 0.4, -0.5, 2.5)
    schedule = PiecewiseQuintic(knots=(1.0, 3.5), coefficients=(c,), hold=1.1)
    _assert_state(schedule.evaluate(1.0), (0.3, -0.2, 0.7), 1e-12)
    _assert_state(_left_state(schedule, 1), (1.1, 0.4, -0.5), 1e-12)


# ----------------------------------------------------------------------------------------------
# plan_move
# ----------------------------------------------------------------------------------------------

def test_move_from_rest_reaches_target_at_rest_within_limits():
    s = plan_move(2.0, 0.2, 0.0, 0.0, 1.7, MAX_RATE, MAX_ACCEL, limits=LIMITS[0])
    _assert_state(s.evaluate(2.0), (0.2, 0.0, 0.0))
    _assert_c2_at_knots(s)                                   # left limit at the end
    _assert_state(s.evaluate(s.end_time), (1.7, 0.0, 0.0))  # right value at the end
    _assert_state(s.evaluate(s.end_time + 50.0), (1.7, 0.0, 0.0))
    _assert_limits(s, MAX_RATE, MAX_ACCEL)
    _assert_fd_derivatives(s, _interior_times(s), MAX_RATE, MAX_ACCEL)


def _rest_to_rest_duration(travel, v, a, j):
    """Return the closed-form shortest rest-to-rest duration [s] within rate, accel, jerk.

    The peak acceleration is ``min(a, sqrt(v j))``. With ``v j >= a^2`` reaching ``v``
    takes ``v/a + a/j`` over ``v (v/a + a/j) / 2``: a cruise when the travel allows it
    (``D/v + v/a + a/j``), else a peak rate ``vp`` with ``vp^2/a + vp a/j = D`` while
    ``vp >= a^2/j`` (``2 (vp/a + a/j)``). With ``v j < a^2`` the rate is reached in
    ``2 sqrt(v/j)`` over ``v sqrt(v/j)`` (``D/v + 2 sqrt(v/j)``). Otherwise four jerk
    phases ``t1 = (D / (2 j))^(1/3)``: ``4 t1``.
    """
    d = abs(travel)
    if v * j >= a * a:
        if d >= v * (v / a + a / j):
            return d / v + v / a + a / j
        vp = 0.5 * a * (-a / j + math.sqrt((a / j) ** 2 + 4.0 * d / a))
        if vp >= a * a / j:
            return 2.0 * (vp / a + a / j)
    elif d >= 2.0 * v * math.sqrt(v / j):
        return d / v + 2.0 * math.sqrt(v / j)
    return 4.0 * (d / (2.0 * j)) ** (1.0 / 3.0)


@pytest.mark.parametrize('travel', [1e-4, 0.05, 0.4, 1.0, 3.0, -2.0])
@pytest.mark.parametrize('max_jerk', [None, 0.02, 1.0])
def test_move_from_rest_is_the_shortest_one(travel, max_jerk):
    """The duration is the closed-form jerk-limited rest-to-rest one (None: a^2/v = 0.08)."""
    j = MAX_ACCEL ** 2 / MAX_RATE if max_jerk is None else max_jerk
    s = plan_move(0.0, 0.0, 0.0, 0.0, travel, MAX_RATE, MAX_ACCEL, max_jerk=max_jerk)
    assert s.end_time == pytest.approx(_rest_to_rest_duration(travel, MAX_RATE, MAX_ACCEL, j),
                                       rel=1e-9)
    _assert_limits(s, MAX_RATE, MAX_ACCEL)


def test_move_from_moving_state_is_continuous_and_within_limits():
    t0, state = 3.0, (0.3, 0.4, -0.1)
    s = plan_move(t0, *state, 1.0, MAX_RATE, MAX_ACCEL, limits=LIMITS[0])
    _assert_state(s.evaluate(t0), state)
    _assert_c2_at_knots(s)
    _assert_state(s.evaluate(s.end_time), (1.0, 0.0, 0.0))
    _assert_limits(s, MAX_RATE, MAX_ACCEL)
    _assert_fd_derivatives(s, _interior_times(s), MAX_RATE, MAX_ACCEL)


def test_move_reversing_direction_overshoots_inside_the_limits():
    """Moving away from the target: the planned motion turns round, within the limits."""
    s = plan_move(0.0, 0.5, 0.45, 0.0, 0.0, MAX_RATE, MAX_ACCEL, limits=LIMITS[0])
    low, high = s.value_range(0.0, s.end_time)
    assert high > 0.5 and low >= 0.0 - 1e-12
    _assert_c2_at_knots(s)
    _assert_limits(s, MAX_RATE, MAX_ACCEL)


def test_move_accelerating_at_the_rate_limit_brakes_first():
    """At max_rate with accel away from zero the rate must exceed the limit briefly.

    The first phase takes the acceleration from a0 = 0.05 down at full jerk ``j = a^2/v =
    0.08``: the rate peaks at ``v0 + a0^2 / (2 j)`` after ``a0 / j`` = 0.625 s and is back
    at max_rate after ``2 a0 / j``, where the phase ends; then the limits hold.
    """
    j = MAX_ACCEL ** 2 / MAX_RATE
    s = plan_move(0.0, 0.0, MAX_RATE, 0.05, 1.5, MAX_RATE, MAX_ACCEL, limits=LIMITS[0])
    _assert_state(s.evaluate(0.0), (0.0, MAX_RATE, 0.05))
    _assert_c2_at_knots(s)
    _assert_state(s.evaluate(s.end_time), (1.5, 0.0, 0.0))
    assert s.knots[1] == pytest.approx(2 * 0.05 / j, rel=1e-9)
    _assert_state(s.evaluate(0.05 / j)[1:], (MAX_RATE + 0.05 ** 2 / (2 * j), 0.0))
    _assert_limits(s, MAX_RATE + 0.05 ** 2 / (2 * j), MAX_ACCEL)
    _assert_limits(s, MAX_RATE, MAX_ACCEL, t_from=s.knots[1])
    _assert_fd_derivatives(s, _interior_times(s), MAX_RATE, MAX_ACCEL)


def test_move_from_a_state_above_the_limits_brakes_then_respects_them():
    s = plan_move(0.0, -0.5, 2.0 * MAX_RATE, 0.0, 1.9, MAX_RATE, MAX_ACCEL, limits=(-1.0, 5.0))
    _assert_state(s.evaluate(0.0), (-0.5, 2.0 * MAX_RATE, 0.0))
    _assert_c2_at_knots(s)
    _assert_state(s.evaluate(s.end_time), (1.9, 0.0, 0.0))
    _t, states = _samples(s)
    assert np.abs(states[:, 1]).max() <= 2.0 * MAX_RATE * (1.0 + LIMIT_RTOL)  # only slows
    _assert_limits(s, MAX_RATE, MAX_ACCEL, t_from=s.knots[-2])


def test_move_that_cannot_stop_inside_the_limits_is_rejected():
    # Stopping distance v^2 / (2 a) = 0.625 rad > 0.1 rad to the upper limit.
    with pytest.raises(CommandError, match=r'limits \[-1.0, 1.0\]'):
        plan_move(0.0, 0.9, MAX_RATE, 0.0, 0.95, MAX_RATE, MAX_ACCEL, limits=(-1.0, 1.0))


def test_move_to_a_target_outside_the_limits_is_rejected():
    with pytest.raises(CommandError, match=r'2.5.*\[-1.0, 2.0\]'):
        plan_move(0.0, 0.0, 0.0, 0.0, 2.5, MAX_RATE, MAX_ACCEL, limits=LIMITS[0])


def test_move_to_a_limit_exactly_is_accepted():
    s = plan_move(0.0, 0.0, 0.1, 0.0, 2.0, MAX_RATE, MAX_ACCEL, limits=LIMITS[0])
    assert s.value_range(0.0, s.end_time)[1] <= 2.0 + 1e-12


@pytest.mark.parametrize('max_rate, max_accel', [(0.0, 1.0), (1.0, -1.0), (math.nan, 1.0)])
def test_move_with_bad_limits_is_rejected(max_rate, max_accel):
    with pytest.raises(CommandError, match='max_'):
        plan_move(0.0, 0.0, 0.0, 0.0, 1.0, max_rate, max_accel)


def test_move_to_the_current_angle_at_rest_is_a_hold():
    s = plan_move(4.0, 0.7, 0.0, 0.0, 0.7, MAX_RATE, MAX_ACCEL)
    assert s.evaluate(3.0) == (0.7, 0.0, 0.0) and s.evaluate(9.0) == (0.7, 0.0, 0.0)


@pytest.mark.parametrize('fraction', [0.2, 0.5, 0.8])
@pytest.mark.parametrize('new_target', [-0.8, 0.4, 1.9])
def test_replanning_mid_move_is_continuous(fraction, new_target):
    first = plan_move(0.0, 0.0, 0.0, 0.0, 1.5, MAX_RATE, MAX_ACCEL, limits=LIMITS[0])
    t_switch = fraction * first.end_time
    state = first.evaluate(t_switch)
    second = plan_move(t_switch, *state, new_target, MAX_RATE, MAX_ACCEL, limits=LIMITS[0])
    _assert_state(second.evaluate(t_switch), state)
    _assert_c2_at_knots(second)
    _assert_state(second.evaluate(second.end_time), (new_target, 0.0, 0.0))
    _assert_limits(second, MAX_RATE, MAX_ACCEL)


def test_move_is_deterministic_and_logs_as_plain_data():
    a = plan_move(1.0, 0.3, 0.2, -0.05, -0.4, MAX_RATE, MAX_ACCEL, limits=LIMITS[0])
    b = plan_move(1.0, 0.3, 0.2, -0.05, -0.4, MAX_RATE, MAX_ACCEL, limits=LIMITS[0])
    assert a == b
    d = a.to_dict()
    assert d['type'] == 'piecewise_quintic' and json.loads(json.dumps(d)) == d


# ----------------------------------------------------------------------------------------------
# plan_trajectory
# ----------------------------------------------------------------------------------------------

TRAJECTORIES = [
    # (t0, start state, times, positions, velocities)
    (0.0, (0.1, 0.0, 0.0), [1.0, 2.5, 4.0], [0.5, 0.2, 0.8], None),
    (7.5, (0.1, 0.2, 0.05), [0.5, 1.0, 2.0, 3.5, 5.0], [0.3, 0.6, 0.4, -0.2, 0.0], None),
    (2.0, (-0.3, -0.1, 0.3), [1.0, 2.0, 3.0, 4.0], [0.0, 0.5, 0.5, 1.0], [0.2, 0.3, 0.1, 0.0]),
    (0.0, (0.1, 0.2, 0.3), [1.0], [0.5], None),
]


@pytest.mark.parametrize('t0, state, times, positions, velocities', TRAJECTORIES)
def test_trajectory_passes_through_points_c2_and_ends_at_rest(
        t0, state, times, positions, velocities):
    s = plan_trajectory(t0, *state, times, positions, velocities, limits=(-1.0, 2.0))
    _assert_state(s.evaluate(t0), state)
    for tr, p in zip(times, positions):
        assert abs(s.evaluate(t0 + tr)[0] - p) <= CONT_TOL
    if velocities is not None:
        for tr, v in zip(times, velocities):
            assert abs(s.evaluate(t0 + tr)[1] - v) <= CONT_TOL
    _assert_c2_at_knots(s)
    _assert_state(s.evaluate(t0 + times[-1]), (positions[-1], 0.0, 0.0))
    _assert_state(s.evaluate(t0 + times[-1] + 10.0), (positions[-1], 0.0, 0.0))
    _, states = _samples(s)
    _assert_fd_derivatives(s, _interior_times(s), np.abs(states[:, 1]).max(),
                           np.abs(states[:, 2]).max())


def test_trajectory_interior_segments_are_the_clamped_cubic_spline():
    """With default velocities the interior segments have zero quartic and quintic terms."""
    s = plan_trajectory(0.0, 0.0, 0.0, 0.0, [1.0, 2.0, 3.0, 4.0], [0.5, 0.2, 0.8, 0.1])
    for c in s.coefficients[1:-1]:
        assert abs(c[4]) <= 1e-9 and abs(c[5]) <= 1e-9


def test_trajectory_leaving_the_limits_between_points_is_rejected():
    # The spline through two equal points overshoots them (to 1.026 rad).
    with pytest.raises(CommandError, match=r'outside the hinge limits \[0.0, 1.0\]'):
        plan_trajectory(0.0, 0.0, 0.0, 0.0, [1.0, 1.2, 2.0], [1.0, 1.0, 0.0], limits=(0.0, 1.0))


def test_trajectory_with_nonzero_last_velocity_is_rejected():
    with pytest.raises(CommandError, match='last velocity must be 0'):
        plan_trajectory(0.0, 0.0, 0.0, 0.0, [1.0, 2.0], [0.5, 1.0], [0.1, 0.2])


# ----------------------------------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------------------------------

def test_joint_targets_valid_command():
    out = validate_joint_targets(['tip', 'root'], [0.5, -0.5], [0.0, 0.3], HINGES, LIMITS, 0.1)
    assert out == [(2, 0.5, 0.1), (0, -0.5, 0.3)]
    assert validate_joint_targets(['mid'], [1.0], [], HINGES, LIMITS, 0.1) == [(1, 1.0, 0.1)]


@pytest.mark.parametrize('names, positions, velocities, expected', [
    (['elbow'], [0.1], [], r"'elbow'.*valid names: 'root', 'mid', 'tip'"),
    ([], [], [], r"no joint names.*valid names: 'root', 'mid', 'tip'"),
    (['root', 'root'], [0.1, 0.2], [], r"duplicate hinge name 'root'"),
    (['root', 'mid'], [0.1], [], r'2 names but 1 positions'),
    (['root', 'mid'], [0.1, 0.2], [0.1], r'2 names but 1 velocities'),
    (['mid'], [math.nan], [], r'position\[0\] must be finite, got nan'),
    (['mid'], [math.inf], [], r'position\[0\] must be finite, got inf'),
    (['mid'], [0.1], [math.inf], r"velocity\[0\] for 'mid' must be finite, got inf"),
    (['mid'], [0.1], [-0.2], r'-0.2 rad/s.*> 0'),
    (['mid', 'root'], [0.5, 2.5], [], r"2.5 rad for hinge 'root'.*\[-1.0, 2.0\]"),
    (['mid'], [-0.1], [], r"-0.1 rad for hinge 'mid'.*\[0.0, 3.14159"),
])
def test_joint_targets_bad_commands_are_rejected(names, positions, velocities, expected):
    with pytest.raises(CommandError, match=expected):
        validate_joint_targets(names, positions, velocities, HINGES, LIMITS, 0.1)


def test_array_command_valid():
    assert validate_array_command([0.0, 1.0, -1.0], HINGES, LIMITS) == [0.0, 1.0, -1.0]


@pytest.mark.parametrize('values, expected', [
    ([0.0, 1.0], r"expected 3 values.*'root', 'mid', 'tip'.*got 2"),
    ([0.0, 1.0, 0.0, 0.0], r'expected 3 values.*got 4'),
    ([0.0, math.nan, 0.0], r'data\[1\] must be finite, got nan'),
    ([0.0, 1.0, -math.inf], r'data\[2\] must be finite, got -inf'),
    ([0.0, 1.0, 4.0], r"data\[2\] = 4.0 rad for hinge 'tip'.*\[-3.14159"),
])
def test_array_bad_commands_are_rejected(values, expected):
    with pytest.raises(CommandError, match=expected):
        validate_array_command(values, HINGES, LIMITS)


def test_trajectory_validation_returns_per_joint_inputs():
    points = [(1.0, [0.1, 0.2], [0.0, 0.1]), (2.0, [0.3, 0.4], [0.0, 0.0])]
    out = validate_trajectory(['tip', 'mid'], points, HINGES, LIMITS)
    assert out == [(2, [1.0, 2.0], [0.1, 0.3], [0.0, 0.0]),
                   (1, [1.0, 2.0], [0.2, 0.4], [0.1, 0.0])]
    out = validate_trajectory(['mid'], [(1.0, [0.2], [])], HINGES, LIMITS)
    assert out == [(1, [1.0], [0.2], None)]


@pytest.mark.parametrize('names, points, expected', [
    (['knee'], [(1.0, [0.1], [])], r"'knee'.*valid names: 'root', 'mid', 'tip'"),
    ([], [(1.0, [], [])], r'no joint names.*valid names'),
    (['mid', 'mid'], [(1.0, [0.1, 0.1], [])], r"duplicate hinge name 'mid'"),
    (['mid'], [], r'no points'),
    (['mid'], [(0.0, [0.1], [])], r'points\[0\].time_from_start = 0.0 s must be > 0'),
    (['mid'], [(-1.0, [0.1], [])], r'points\[0\].time_from_start = -1.0 s must be > 0'),
    (['mid'], [(1.0, [0.1], []), (1.0, [0.2], [])],
     r'points\[1\].time_from_start = 1.0 s is not > points\[0\].time_from_start = 1.0 s'),
    (['mid'], [(2.0, [0.1], []), (1.5, [0.2], [])], r'points\[1\].*1.5 s is not > .*2.0 s'),
    (['mid'], [(1.0, [0.1, 0.2], [])], r'points\[0\] has 2 positions, expected 1'),
    (['mid'], [(1.0, [0.1], [0.0, 0.0])], r'points\[0\] has 2 velocities, expected 0 or 1'),
    (['mid'], [(1.0, [math.nan], [])], r'points\[0\].positions\[0\] must be finite, got nan'),
    (['mid'], [(1.0, [0.1], [math.inf])], r'velocities\[0\] must be finite, got inf'),
    (['mid'], [(math.inf, [0.1], [])], r'time_from_start must be finite, got inf'),
    (['mid'], [(1.0, [5.0], [])], r"5.0 rad for hinge 'mid'.*\[0.0, 3.14159"),
    (['mid'], [(1.0, [0.1], [0.0]), (2.0, [0.2], [])], r'every point or for none'),
])
def test_trajectory_bad_commands_are_rejected(names, points, expected):
    with pytest.raises(CommandError, match=expected):
        validate_trajectory(names, points, HINGES, LIMITS)


# ----------------------------------------------------------------------------------------------
# HingeCommander
# ----------------------------------------------------------------------------------------------

def _commander():
    return HingeCommander(HINGES, LIMITS, default_max_rate=MAX_RATE, max_accel=MAX_ACCEL)


def _current():
    return (Cycloidal(start=0.0, duration=10.0, from_=0.0, to=1.0), Hold(1.0), Hold(0.0))


def test_commander_targets_replace_only_the_commanded_hinges():
    current = _current()
    new = _commander().apply_targets(4.0, current, 'targets', (['root'], [-0.5], []))
    assert new[1] is current[1] and new[2] is current[2]
    _assert_state(new[0].evaluate(4.0), current[0].evaluate(4.0))
    _assert_state(new[0].evaluate(new[0].end_time), (-0.5, 0.0, 0.0))
    _assert_limits(new[0], MAX_RATE, MAX_ACCEL)


def test_commander_uses_the_commanded_rate_limit():
    new = _commander().apply_targets(0.0, _current(), 'targets', (['tip'], [1.0], [0.1]))
    _assert_limits(new[2], 0.1, MAX_ACCEL)


def test_commander_array_replans_every_hinge():
    current = _current()
    new = _commander().apply_targets(5.0, current, 'array', [0.5, 2.0, -1.0])
    for old, s, target in zip(current, new, (0.5, 2.0, -1.0)):
        _assert_state(s.evaluate(5.0), old.evaluate(5.0))
        _assert_state(s.evaluate(s.end_time), (target, 0.0, 0.0))


def test_commander_trajectory_follows_the_points():
    current = _current()
    points = [(5.0, [0.8], []), (10.0, [0.2], [])]
    new = _commander().apply_targets(2.0, current, 'trajectory', (['root'], points))
    assert new[1] is current[1] and new[2] is current[2]
    _assert_state(new[0].evaluate(2.0), current[0].evaluate(2.0))
    assert abs(new[0].evaluate(7.0)[0] - 0.8) <= CONT_TOL
    _assert_state(new[0].evaluate(12.0), (0.2, 0.0, 0.0))
    _assert_limits(new[0], MAX_RATE, MAX_ACCEL)


def test_commander_new_target_mid_move_is_continuous():
    commander = _commander()
    first = commander.apply_targets(0.0, _current(), 'targets', (['mid'], [2.5], []))
    t_switch = 0.5 * first[1].end_time
    second = commander.apply_targets(t_switch, first, 'targets', (['mid'], [0.5], []))
    _assert_state(second[1].evaluate(t_switch), first[1].evaluate(t_switch))
    _assert_limits(second[1], MAX_RATE, MAX_ACCEL)


@pytest.mark.parametrize('kind, payload, expected', [
    ('targets', (['elbow'], [0.1], []), r"'elbow'.*valid names"),
    ('targets', (['root', 'tip'], [0.1, 9.0], []), r"9.0 rad for hinge 'tip'"),
    ('array', [0.1, 0.2], r'expected 3 values'),
    ('trajectory', (['root'], [(1.0, [0.1], []), (0.5, [0.2], [])]), r'not >'),
    ('twist', [], r"unknown command kind 'twist'; valid kinds: targets, array, trajectory"),
])
def test_commander_rejects_bad_commands_and_changes_nothing(kind, payload, expected):
    current = _current()
    snapshot = tuple(current)
    with pytest.raises(CommandError, match=expected):
        _commander().apply_targets(1.0, current, kind, payload)
    assert all(a is b for a, b in zip(current, snapshot)) and len(current) == len(snapshot)


def test_commander_is_deterministic():
    points = [(5.0, [0.8, 0.4], []), (10.0, [0.2, 0.1], [])]
    runs = [_commander().apply_targets(1.5, _current(), 'trajectory', (['root', 'tip'], points))
            for _ in range(2)]
    assert runs[0] == runs[1]
    assert [s.to_dict() for s in runs[0]] == [s.to_dict() for s in runs[1]]


def test_command_kinds_are_the_three_topics():
    assert COMMAND_KINDS == ('targets', 'array', 'trajectory')
