"""Tests of the hinge-command planner built on ruckig: defects, closed forms, the conversion.

The node's defaults (flex_deploy_sim/ros/node_parameters.py) are used where a scenario names
them: ``default_max_rate`` 0.05 rad/s, ``max_accel`` 0.01 rad/s^2; the jerk limit is then
the commander's default ``max_accel**2 / default_max_rate`` = 0.002 rad/s^3.

Tolerances: the converted schedule against ruckig's own ``at_time`` 1e-12 (rad, rad/s,
rad/s^2; both evaluate the same cubics from the same phase states, in a different order of
rounding, ~1e-16); closed forms 1e-12 relative; continuity at the switch 1e-12 (the new
plan starts from the old plan's state, evaluated once).
"""

import math

import numpy as np
import pytest
from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory

from flex_deploy_sim.errors import CommandError
from flex_deploy_sim.ros import commands
from flex_deploy_sim.ros.commands import (braking_range, HingeCommander, plan_move,
                                          schedule_from_ruckig)
from flex_deploy_sim.scenario.schedules import Hold

NODE_RATE = 0.05        # rad/s, node parameter default_max_rate
NODE_ACCEL = 0.01       # rad/s^2, node parameter max_accel
NODE_JERK = NODE_ACCEL ** 2 / NODE_RATE     # rad/s^3, HingeCommander's default
LIMITS = (-0.5, 0.5)    # rad
TOL = 1e-12


def _commander():
    return HingeCommander(['h'], [LIMITS], NODE_RATE, NODE_ACCEL)


def _moving_state_schedules():
    """Return the commander and the schedules of a move from rest at 0 to 0.1 rad."""
    commander = _commander()
    return commander, commander.apply_targets(0.0, (Hold(0.0),), 'targets',
                                              (['h'], [0.1], []))


def _ruckig(state, target, v_max, a_max, j_max, interface=ControlInterface.Position):
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = (
        [state[0]], [state[1]], [state[2]])
    inp.target_position, inp.target_velocity, inp.target_acceleration = [target], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v_max], [a_max], [j_max]
    inp.control_interface = interface
    traj = Trajectory(1)
    assert Ruckig(1).calculate(inp, traj) == Result.Working
    return traj


def _exact_range(traj):
    """Return the exact (min, max) of a one-dof ruckig trajectory's position, from its phases.

    Independent of the package: every phase's start and end, and each zero of the rate
    ``v + a u + j u^2 / 2`` inside a phase (linear when the jerk is 0).
    """
    profile = traj.profiles[0][0]
    brake = profile.brake
    phases = list(zip(brake.t, brake.j, brake.p, brake.v, brake.a)) if (
        brake.duration > 0.0) else []
    phases += zip(profile.t, profile.j, profile.p, profile.v, profile.a)
    values = [profile.p[-1]]
    for t, j, p, v, a in phases:
        values.append(p)
        roots = np.roots([0.5 * j, a, v]) if j != 0.0 else ([-v / a] if a != 0.0 else [])
        values += [p + u * v + u * u * a / 2.0 + u ** 3 * j / 6.0
                   for u in np.real_if_close(roots) if np.isreal(u) and 0.0 < u < t]
    return min(values), max(values)


def _assert_close(a, b, tol=TOL):
    for x, y in zip(a, b):
        assert abs(x - y) <= tol * max(1.0, abs(y)), (a, b)


def _assert_ends_at_rest_within(schedule, t, state, target, max_accel):
    _assert_close(schedule.evaluate(t), state)
    assert schedule.evaluate(schedule.end_time) == (target, 0.0, 0.0)
    low, high = schedule.value_range(t, schedule.end_time)
    assert LIMITS[0] <= low and high <= LIMITS[1]
    times = np.linspace(t, schedule.end_time, 4001)
    accel = np.array([schedule.evaluate(x)[2] for x in times])
    assert np.abs(accel).max() <= max_accel * (1.0 + 1e-9)


# ----------------------------------------------------------------------------------------------
# The defects
# ----------------------------------------------------------------------------------------------

def test_negative_then_default_then_huge_rate_sequence_is_planned():
    """Refused velocity -1, then 0.1 rad at the default rate, then at 1e308 rad/s: planned."""
    commander = _commander()
    current = (Hold(0.0),)
    with pytest.raises(CommandError, match=r'velocity\[0\] = -1.0 rad/s'):
        commander.apply_targets(0.0, current, 'targets', (['h'], [0.1], [-1.0]))
    first = commander.apply_targets(0.0, current, 'targets', (['h'], [0.1], []))
    for t in (0.5, 2.0, 0.5 * first[0].end_time):
        state = first[0].evaluate(t)
        second = commander.apply_targets(t, first, 'targets', (['h'], [0.1], [1e308]))[0]
        _assert_ends_at_rest_within(second, t, state, 0.1, NODE_ACCEL)


def test_valid_target_at_a_high_rate_on_a_slow_hinge_is_accepted():
    """0.1 rad at max rate 1000 mid-move: braking takes ~0.007 rad, well inside the limits."""
    commander, first = _moving_state_schedules()
    t = 2.0
    state = first[0].evaluate(t)
    low, high = braking_range(*state, NODE_ACCEL, NODE_JERK)
    assert 0.0 < high - state[0] < 0.05 and low == state[0]       # not the old 8.7 rad
    second = commander.apply_targets(t, first, 'targets', (['h'], [0.1], [1000.0]))[0]
    _assert_ends_at_rest_within(second, t, state, 0.1, NODE_ACCEL)


def _turn_distance_from_constant_rate(v0, a_max, j_max):
    """Return how far the hinge goes from rate ``v0`` > 0 at zero acceleration (closed form).

    Braking as hard as allowed: jerk ``-j_max`` until ``-a_max``, then ``-a_max`` held. If
    the rate reaches 0 in the jerk phase (``v0 <= a_max**2 / (2 j_max)``), at
    ``t = sqrt(2 v0 / j_max)``, the distance is ``v0 t - j_max t^3 / 6 = 2/3 v0 t``;
    otherwise the jerk phase ``a_max / j_max`` covers ``v0 a/j - a^3 / (6 j^2)`` and leaves
    ``v1 = v0 - a^2 / (2 j)``, then ``v1^2 / (2 a)``.
    """
    if v0 <= a_max ** 2 / (2.0 * j_max):
        return 2.0 / 3.0 * v0 * math.sqrt(2.0 * v0 / j_max)
    t1 = a_max / j_max
    v1 = v0 - a_max ** 2 / (2.0 * j_max)
    return v0 * t1 - j_max * t1 ** 3 / 6.0 + v1 ** 2 / (2.0 * a_max)


@pytest.mark.parametrize('v0', [0.001, 0.02, 0.025, 0.05, 0.3])
@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_braking_range_from_constant_rate_is_the_closed_form(v0, sign):
    d = _turn_distance_from_constant_rate(v0, NODE_ACCEL, NODE_JERK)
    low, high = braking_range(0.2, sign * v0, 0.0, NODE_ACCEL, NODE_JERK)
    expected = (0.2, 0.2 + d) if sign > 0 else (0.2 - d, 0.2)
    _assert_close((low, high), expected)


TURNING_STATES = [(0.1, 0.02, 0.008), (0.1, 0.02, -0.009), (0.0, -0.01, 0.01),
                  (0.0, 0.001, -0.01), (0.3, 0.0, 0.006), (0.0, 0.04, 0.002),
                  (0.0, -0.04, -0.004), (0.3, 0.04, -0.005)]


@pytest.mark.parametrize('state', TURNING_STATES)
def test_braking_range_is_where_ruckigs_move_back_turns(state):
    """A move to a target far behind turns where braking as hard as allowed turns.

    ruckig's time-optimal move (no rate limit) to a target 1 rad behind the direction in
    which the hinge ends up moving: its exact far extreme (:func:`_exact_range`) is the
    braking range's end on that side; every move reaches it.
    """
    low, high = braking_range(*state, NODE_ACCEL, NODE_JERK)
    up = high > state[0] or (high == state[0] and low == state[0] and state[1] >= 0.0)
    target = state[0] - 1.0 if up else state[0] + 1.0
    traj = _ruckig(state, target, 1e3, NODE_ACCEL, NODE_JERK)
    reached = _exact_range(traj)
    if up:
        _assert_close((high,), (reached[1],), 1e-10)
    else:
        _assert_close((low,), (reached[0],), 1e-10)
    assert reached[0] <= low + 1e-12 and high - 1e-12 <= reached[1]


@pytest.mark.parametrize('state', TURNING_STATES + [(0.0, 0.01, -0.03), (0.0, 0.08, 0.02)])
def test_stop_of_the_fallback_is_ruckigs_time_optimal_stop(state):
    """The closed-form stop to zero rate and acceleration has ruckig's duration and end."""
    traj = _ruckig(state, 0.0, 1e3, NODE_ACCEL, NODE_JERK, ControlInterface.Velocity)
    segments, p_end = commands._braking_segments(*state, NODE_ACCEL, NODE_JERK)
    assert sum(t for t, _ in segments) == pytest.approx(traj.duration, rel=1e-10, abs=1e-12)
    _assert_close((p_end,), (traj.at_time(traj.duration)[0][0],), 1e-10)


def test_a_state_that_cannot_stop_inside_the_limits_is_refused_with_its_braking_range():
    """At 0.45 rad moving at 0.05 rad/s towards 0.5: every motion reaches 0.6896 rad."""
    d = _turn_distance_from_constant_rate(0.05, NODE_ACCEL, NODE_JERK)
    assert d == pytest.approx(0.05 * 5.0 - 0.002 * 125.0 / 6.0 + 0.025 ** 2 / 0.02, rel=1e-12)
    expected = r'limits \[-0.5, 0.5\].*braking alone reaches \[0.45, 0.68958\d*\] rad'
    with pytest.raises(CommandError, match=expected) as info:
        plan_move(0.0, 0.45, 0.05, 0.0, 0.0, NODE_RATE, NODE_ACCEL, limits=LIMITS,
                  max_jerk=NODE_JERK)
    reached = float(str(info.value).split('braking alone reaches [')[1].split(',')[1]
                    .split(']')[0])
    assert reached == pytest.approx(0.45 + d, rel=1e-12)


def test_trajectory_the_rate_limit_forbids_is_refused_with_the_segment_and_rate():
    """10,000 points alternating 0 and 0.5 rad every 10 ms: refused, nothing replaced."""
    commander = _commander()
    current = (Hold(0.0),)
    points = [(0.01 * (k + 1), [0.5 * ((k + 1) % 2)], []) for k in range(10_000)]
    points[-1] = (points[-1][0], [0.0], [])
    with pytest.raises(CommandError, match=r'segment 0 \(to points\[0\] .*rad/s.*'
                                           r'default_max_rate 0.05 rad/s'):
        commander.apply_targets(0.0, current, 'trajectory', (['h'], points))


def test_trajectory_the_accel_limit_forbids_is_refused_with_the_segment_and_accel():
    """A 0.02 rad step in 1 s: rate 0.024 rad/s < 0.05 but acceleration > 0.01 rad/s^2."""
    commander = _commander()
    points = [(float(t), [0.02 if t > 10.0 else 0.0], []) for t in range(1, 41)]
    with pytest.raises(CommandError, match=r'segment \d \(to points\[\d\] .*rad/s\^2.*'
                                           r'max_accel 0.01 rad/s\^2'):
        commander.apply_targets(0.0, (Hold(0.0),), 'trajectory', (['h'], points))


def test_gentle_trajectory_is_accepted_within_both_limits():
    commander = _commander()
    times = 5.0 + 2.0 * np.arange(41)                     # 5 s to 85 s
    positions = 0.1 * (1.0 - np.cos(np.pi * (times - 5.0) / 80.0))  # 0 to 0.2 rad at rest
    points = [(float(t), [float(p)], []) for t, p in zip(times, positions)]
    schedule = commander.apply_targets(0.0, (Hold(0.0),), 'trajectory', (['h'], points))[0]
    samples = np.array([schedule.evaluate(t) for t in np.linspace(0.0, times[-1], 20001)])
    assert np.abs(samples[:, 1]).max() <= NODE_RATE
    assert np.abs(samples[:, 2]).max() <= NODE_ACCEL


# ----------------------------------------------------------------------------------------------
# The conversion of ruckig's profile
# ----------------------------------------------------------------------------------------------

CONVERSION_CASES = [
    ((0.0, 0.0, 0.0), 0.4),                 # rest to rest, rate limited
    ((0.3, 0.04, -0.005), -0.2),            # moving away from the target
    ((0.1, 0.09, 0.002), 0.3),              # above the rate limit: ruckig's brake first
    ((0.0, 0.01, 0.03), 0.2),               # above the acceleration limit
    ((0.2, 0.0, 0.0), 0.2005),              # short: jerk phases only
]


@pytest.mark.parametrize('state, target', CONVERSION_CASES)
def test_converted_schedule_equals_ruckig_and_its_range_is_exact(state, target):
    t0 = 1234.5
    traj = _ruckig(state, target, NODE_RATE, NODE_ACCEL, NODE_JERK)
    schedule = schedule_from_ruckig(t0, traj, target)
    assert schedule.end_time == pytest.approx(t0 + traj.duration, abs=1e-9)
    for u in np.linspace(0.0, traj.duration, 2001):
        p, v, a = traj.at_time(float(u))
        _assert_close(schedule.evaluate(t0 + u), (p[0], v[0], a[0]))
    _assert_close(schedule.value_range(t0, schedule.end_time), _exact_range(traj))
    extrema = traj.position_extrema[0]            # ruckig's own: right here or too narrow
    assert extrema.min >= _exact_range(traj)[0] - TOL
    assert extrema.max <= _exact_range(traj)[1] + TOL


def test_a_move_whose_turn_ruckigs_extrema_miss_is_refused():
    """From 0.3 rad at +0.04 rad/s to -0.2 rad, the hinge turns at 0.4017 rad (closed form).

    ruckig's position_extrema give 0.379 rad (the turn is inside a constant-acceleration
    phase, pantor/ruckig#215); with the upper limit at 0.39 the move must be refused.
    """
    state = (0.3, 0.04, -0.005)
    traj = _ruckig(state, -0.2, NODE_RATE, NODE_ACCEL, NODE_JERK)
    assert traj.position_extrema[0].max < 0.39 < _exact_range(traj)[1]
    with pytest.raises(CommandError, match=r'braking alone reaches \[0.3, 0.401744\d*\] rad'):
        plan_move(0.0, *state, -0.2, NODE_RATE, NODE_ACCEL, limits=(-0.5, 0.39),
                  max_jerk=NODE_JERK)


@pytest.mark.parametrize('state, target', CONVERSION_CASES)
def test_move_is_ruckigs_time_optimal_motion(state, target):
    """plan_move's schedule is ruckig's trajectory (its duration and states)."""
    traj = _ruckig(state, target, NODE_RATE, NODE_ACCEL, NODE_JERK)
    schedule = plan_move(10.0, *state, target, NODE_RATE, NODE_ACCEL, max_jerk=NODE_JERK)
    assert schedule.end_time - 10.0 == pytest.approx(traj.duration, rel=1e-12)
    for u in np.linspace(0.0, traj.duration, 101):
        p, v, a = traj.at_time(float(u))
        _assert_close(schedule.evaluate(10.0 + u), (p[0], v[0], a[0]))


@pytest.mark.parametrize('max_jerk, expected', [(0.0, NODE_JERK), (0.05, 0.05)])
def test_node_max_jerk_parameter_sets_the_commanders_jerk(max_jerk, expected):
    """The node's ``max_jerk`` (0 = the default ``max_accel**2 / default_max_rate``).

    The planned move from rest at 0 to 0.1 rad is ruckig's with that jerk (1e-12, as above);
    a higher jerk gives a shorter move.
    """
    from types import SimpleNamespace

    from flex_deploy_sim.ros.node_commands import make_commander
    model = SimpleNamespace(hinge_names=['h'], hinges=[SimpleNamespace(limits=LIMITS)])
    commander = make_commander(model, NODE_RATE, NODE_ACCEL, max_jerk)
    assert commander.max_jerk == expected
    schedule = commander.apply_targets(0.0, (Hold(0.0),), 'targets', (['h'], [0.1], []))[0]
    traj = _ruckig((0.0, 0.0, 0.0), 0.1, NODE_RATE, NODE_ACCEL, expected)
    assert schedule.end_time == pytest.approx(traj.duration, rel=1e-12)
    for u in np.linspace(0.0, traj.duration, 21):
        p, v, a = traj.at_time(float(u))
        _assert_close(schedule.evaluate(u), (p[0], v[0], a[0]))
