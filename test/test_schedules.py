"""Tests of flex_deploy_sim.scenario.schedules: derivatives, continuity and the CASES.md formulas.

Finite differences: central differences with step h; their truncation error is
O(h^2 f''') and is far below the stated tolerances (1e-6 relative to the derivative's scale).
"""

import math

import pytest

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.scenario.schedules import (Constant, Cycloidal, Hat, Hold,
                                                make_schedule, make_time_function,
                                                PrintedReport, Sine, SpinUp, Window)

FD_RTOL = 1e-6   # relative to the derivative's scale (see the module docstring)

# (object, interior sample times away from kinks, time scale for the FD step)
SMOOTH_CASES = [
    (Cycloidal(start=0.0, duration=100.0, from_=0.0, to=math.pi), (3.0, 17.0, 50.0, 99.0), 100),
    (Cycloidal(start=5.0, duration=2.0, from_=1.0, to=-0.5), (5.3, 6.0, 6.9), 2.0),
    (PrintedReport(start=0.0, duration=100.0, from_=0.0, to=math.pi), (1.0, 40.0, 83.0), 100),
    (PrintedReport(start=-1.0, duration=4.0, from_=0.2, to=1.2), (0.0, 2.5), 4.0),
    (Hold(0.7), (0.0, 12.0), 1.0),
    (SpinUp(omega_s=6.0, T=15.0), (0.5, 7.5, 14.0, 16.0, 19.0), 15.0),
    (SpinUp(omega_s=-4.0, T=15.0, start=2.0), (3.0, 10.0, 18.0), 15.0),
    (Sine(amplitude=2.0, omega=8.77, phase=0.3), (0.0, 0.1, 1.7), 1.0 / 8.77),
    (Constant(3.0), (0.0, 5.0), 1.0),
    (Hat(t_peak=2.5, t_end=5.0, peak=2.0), (1.0, 3.0, 7.0), 1.0),
    (Window(t_on=0.0, t_off=2.5, scale=8.0), (1.0, 3.0), 1.0),
]


def _central(f, t, h):
    """Return the central differences (f(t+h) - f(t-h)) / 2h of value and rate."""
    vp, rp, _ = f.evaluate(t + h)
    vm, rm, _ = f.evaluate(t - h)
    return (vp - vm) / (2 * h), (rp - rm) / (2 * h)


@pytest.mark.parametrize('func, times, scale', SMOOTH_CASES,
                         ids=[type(c[0]).__name__ + str(i) for i, c in enumerate(SMOOTH_CASES)])
def test_rate_and_accel_match_finite_differences(func, times, scale):
    """Rate = d value/dt and accel = d rate/dt to FD_RTOL of the derivative's scale."""
    h = 1e-5 * scale
    rate_scale = max(abs(func.evaluate(t)[1]) for t in times) + 1e-30
    accel_scale = max(abs(func.evaluate(t)[2]) for t in times) + 1e-30
    for t in times:
        value, rate, accel = func.evaluate(t)
        assert isinstance(value, float) and isinstance(rate, float)
        assert isinstance(accel, float)
        fd_rate, fd_accel = _central(func, t, h)
        assert abs(fd_rate - rate) <= FD_RTOL * max(rate_scale, 1.0 / scale), (t, rate, fd_rate)
        assert abs(fd_accel - accel) <= FD_RTOL * max(accel_scale, 1.0 / scale ** 2), (
            t, accel, fd_accel)


def test_cycloidal_ends_are_smooth():
    """Cycloidal: rate and accel are zero at both ends and continuous across them."""
    s = Cycloidal(start=10.0, duration=100.0, from_=0.0, to=math.pi)
    assert s.evaluate(10.0) == (0.0, 0.0, 0.0)
    assert s.evaluate(110.0) == (math.pi, 0.0, 0.0)
    eps = 1e-6
    for t_end in (10.0, 110.0):
        for t in (t_end - eps, t_end + eps):
            _, rate, accel = s.evaluate(t)
            # rate = O(eps^2), accel = O(eps) near the ends: continuity to first order.
            assert abs(rate) < 1e-12 and abs(accel) < 1e-8, (t, rate, accel)
    # mid-deployment rate is the peak 2 Delta / duration
    assert s.evaluate(60.0)[1] == pytest.approx(2 * math.pi / 100.0, rel=1e-14)


def test_printed_matches_the_report_formula():
    """PrintedReport(0, Td, 0, pi) equals pi t/Td - sin(2 pi t/Td) (report Part II), to 1e-14."""
    td = 100.0
    s = PrintedReport(start=0.0, duration=td, from_=0.0, to=math.pi)
    for t in (0.0, 12.5, 33.3, 50.0, 77.0, 100.0):
        expected = math.pi * t / td - math.sin(2 * math.pi * t / td)
        assert s.evaluate(t)[0] == pytest.approx(expected, abs=1e-14)
    # CASES.md: the printed form starts and ends with a rate of -pi/Td
    assert s.evaluate(0.0)[1] == pytest.approx(-math.pi / td, rel=1e-14)
    assert s.evaluate(100.0)[1] == pytest.approx(-math.pi / td, rel=1e-14)
    assert s.evaluate(100.5) == (math.pi, 0.0, 0.0)
    assert s.evaluate(-1.0) == (0.0, 0.0, 0.0)


def test_printed_value_range_includes_the_overshoot():
    """The printed profile dips below 0 at tau = 1/6: pi (1/6 - sin(pi/3)/pi)."""
    s = PrintedReport(start=0.0, duration=100.0, from_=0.0, to=math.pi)
    low, high = s.value_range(0.0, 200.0)
    assert low == pytest.approx(math.pi / 6 - math.sin(math.pi / 3), abs=1e-14)
    assert high == pytest.approx(5 * math.pi / 6 + math.sin(math.pi / 3), abs=1e-14)
    assert Cycloidal(0.0, 100.0, 0.0, math.pi).value_range(0.0, 50.0) == pytest.approx(
        (0.0, math.pi / 2), abs=1e-15)


def test_spinup_is_c1_at_T_and_spins_at_omega_s():
    """The spin-up profile (Kane et al. 1987) is C1 at T and spins at ws after T."""
    ws, big_t = 6.0, 15.0
    s = SpinUp(omega_s=ws, T=big_t)
    eps = 1e-9
    v_minus, r_minus, _ = s.evaluate(big_t - eps)
    v_plus, r_plus, _ = s.evaluate(big_t + eps)
    assert abs(v_plus - v_minus) < 1e-7          # 2 eps ws = 1.2e-8
    assert abs(r_plus - r_minus) < 1e-7
    assert s.evaluate(big_t)[0] == pytest.approx(ws * big_t / 2, rel=1e-14)
    for t in (15.0, 17.0, 20.0):
        assert s.evaluate(t)[1] == ws
    # The issue quotes 75 rad at 20 s: 6 (20 - 7.5) = 75.
    assert s.evaluate(20.0)[0] == pytest.approx(75.0, rel=1e-14)
    assert s.evaluate(-1.0) == (0.0, 0.0, 0.0)


def test_time_functions_values():
    """Window, Hat and Sine values at a few hand-computed instants."""
    w = Window(t_on=0.0, t_off=2.5, scale=8.0)
    assert [w.evaluate(t)[0] for t in (-0.1, 0.0, 2.5, 2.6)] == [0.0, 8.0, 8.0, 0.0]
    h = Hat(t_peak=2.5, t_end=5.0, peak=2.0)
    assert [h.evaluate(t)[0] for t in (-1.0, 1.25, 2.5, 3.75, 5.0, 6.0)] == pytest.approx(
        [0.0, 1.0, 2.0, 1.0, 0.0, 0.0], abs=1e-15)
    assert Sine(amplitude=1.0, omega=8.77).evaluate(0.0) == pytest.approx((0.0, 8.77, 0.0))


def test_make_schedule_builds_each_type_and_round_trips():
    """make_schedule(to_dict()) rebuilds an equal object for every type."""
    for s in (Cycloidal(1.0, 2.0, 0.5, 3.0), PrintedReport(0.0, 100.0, 0.0, math.pi),
              Hold(0.25), SpinUp(6.0, 15.0, 1.0)):
        assert make_schedule(s.to_dict(), 'x', 'f.yaml') == s
    for f in (Constant(2.0), Window(0.0, 2.5, 8.0), Sine(1.0, 8.77, 0.1), Hat(2.5, 5.0, 3.0)):
        assert make_time_function(f.to_dict(), 'y', 'f.yaml') == f
    defaults = make_schedule({'type': 'cycloidal', 'duration': 100.0, 'to': 3.0}, 'x', None)
    assert defaults == Cycloidal(start=0.0, duration=100.0, from_=0.0, to=3.0)


@pytest.mark.parametrize('mapping, fragments', [
    ({'type': 'cycloid', 'duration': 1.0, 'to': 1.0},
     ['s.schedule.type', 'cycloidal, printed, hold, spinup', "'cycloid'"]),
    ({'type': 'cycloidal', 'to': 1.0}, ['s.schedule.duration is required']),
    ({'type': 'cycloidal', 'duration': -2.0, 'to': 1.0},
     ['s.schedule.duration must be > 0, got -2.0']),
    ({'type': 'printed', 'duration': 1.0, 'to': float('nan')}, ['s.schedule.to', 'nan']),
    ({'type': 'hold', 'value': 1.0, 'duration': 3.0},
     ['s.schedule.duration is not a known key', 'type, value']),
    ({'type': 'spinup', 'omega_s': 6.0, 'T': 0.0}, ['s.schedule.T must be > 0, got 0.0']),
    ({'type': 'hold', 'value': '1.0'}, ['s.schedule.value must be a number', "'1.0'"]),
    ('hold', ['s.schedule must be a mapping']),
])
def test_make_schedule_rejects_bad_input(mapping, fragments):
    """Each bad schedule raises ScenarioError naming the file, the key path and the value."""
    with pytest.raises(ScenarioError) as info:
        make_schedule(mapping, 's.schedule', 'case.yaml')
    message = str(info.value)
    assert message.startswith('case.yaml: ')
    for fragment in fragments:
        assert fragment in message


@pytest.mark.parametrize('mapping, fragments', [
    ({'type': 'window', 't_on': 3.0, 't_off': 2.0}, ['tf.t_off must be > 3, got 2.0']),
    ({'type': 'hat', 't_peak': 2.0}, ['tf.t_end is required']),
    ({'type': 'sine', 'omega': 1.0}, ['tf.amplitude is required']),
    ({'type': 'ramp'}, ['tf.type', 'constant, window, sine, hat', "'ramp'"]),
])
def test_make_time_function_rejects_bad_input(mapping, fragments):
    """Each bad time function raises ScenarioError naming the key path and the value."""
    with pytest.raises(ScenarioError) as info:
        make_time_function(mapping, 'tf', 'case.yaml')
    for fragment in fragments:
        assert fragment in str(info.value)
