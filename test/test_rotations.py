"""Property tests of flex_deploy_sim.fem.rotations (SO(3) exp, log, Jacobians, quaternions)."""

import numpy as np
import pytest

from flex_deploy_sim.fem.rotations import dcm_from_quat
from flex_deploy_sim.fem.rotations import dexp_inv_so3
from flex_deploy_sim.fem.rotations import dexp_so3
from flex_deploy_sim.fem.rotations import exp_so3
from flex_deploy_sim.fem.rotations import log_so3
from flex_deploy_sim.fem.rotations import quat_from_dcm
from flex_deploy_sim.fem.rotations import quat_from_dcm_numpy
from flex_deploy_sim.fem.rotations import rotation_about
from flex_deploy_sim.fem.rotations import skew
from flex_deploy_sim.fem.rotations import unskew


def _axes(rng, n):
    a = rng.standard_normal((n, 3))
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def test_skew_is_cross_product_and_unskew_inverts_it():
    rng = np.random.default_rng(1)
    v, w = rng.standard_normal((2, 5, 3))
    np.testing.assert_allclose(skew(v) @ w[..., None], np.cross(v, w)[..., None], atol=1e-14)
    np.testing.assert_allclose(unskew(skew(v)), v, atol=1e-15)


@pytest.mark.parametrize('angle', [0.0, 1e-12, 1e-8, 1e-4, 5e-3, 0.05, 1.0, 3.0,
                                   np.pi - 1e-4, np.pi - 1e-9])
def test_exp_log_round_trip(angle):
    rng = np.random.default_rng(2)
    phi = angle * _axes(rng, 20)
    R = exp_so3(phi)
    np.testing.assert_allclose(log_so3(R), phi, atol=1e-12 * max(1.0, angle), rtol=1e-12)
    np.testing.assert_allclose(exp_so3(log_so3(R)), R, atol=2e-15)


def test_log_at_pi_gives_a_half_turn():
    rng = np.random.default_rng(3)
    n = _axes(rng, 10)
    R = exp_so3(np.pi * n)
    phi = log_so3(R)
    np.testing.assert_allclose(np.linalg.norm(phi, axis=-1), np.pi, rtol=1e-14)
    np.testing.assert_allclose(np.abs(np.sum(phi * n, axis=-1)), np.pi, rtol=1e-12)
    np.testing.assert_allclose(exp_so3(phi), R, atol=1e-14)


def test_log_beyond_pi_returns_the_complement():
    n = np.array([0.0, 0.6, 0.8])
    phi = log_so3(exp_so3(5.0 * n))
    np.testing.assert_allclose(phi, (5.0 - 2.0 * np.pi) * n, atol=1e-14)


def test_exp_of_five_radians_matches_the_series_and_is_orthogonal():
    n = np.array([1.0, -2.0, 2.0]) / 3.0
    phi = 5.0 * n
    S = skew(phi)
    series = np.eye(3)
    term = np.eye(3)
    for k in range(1, 60):
        term = term @ S / k
        series = series + term
    R = exp_so3(phi)
    np.testing.assert_allclose(R, series, atol=1e-13)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(rotation_about(3.0 * n, 5.0), R, atol=1e-15)


@pytest.mark.parametrize('scale', [1e-7, 1e-3, 0.08, 0.12, 1.0, 3.0])
def test_dexp_matches_finite_differences(scale):
    """d/dt exp(S(phi)) = S(T phidot) exp(S(phi)), checked by a central difference."""
    rng = np.random.default_rng(4)
    phi = scale * rng.standard_normal((6, 3))
    dphi = rng.standard_normal((6, 3))
    h = 1e-6
    dR = (exp_so3(phi + h * dphi) - exp_so3(phi - h * dphi)) / (2.0 * h)
    omega = unskew(dR @ np.swapaxes(exp_so3(phi), -1, -2))
    expected = np.einsum('eab,eb->ea', dexp_so3(phi), dphi)
    np.testing.assert_allclose(omega, expected, atol=1e-8)
    material = unskew(np.swapaxes(exp_so3(phi), -1, -2) @ dR)
    np.testing.assert_allclose(
        material, np.einsum('eba,eb->ea', dexp_so3(phi), dphi), atol=1e-8)


@pytest.mark.parametrize('scale', [0.0, 1e-9, 0.05, 0.2, 2.0, 5.5])
def test_dexp_inverse(scale):
    rng = np.random.default_rng(5)
    phi = scale * _axes(rng, 8)
    np.testing.assert_allclose(dexp_inv_so3(phi) @ dexp_so3(phi),
                               np.broadcast_to(np.eye(3), (8, 3, 3)), atol=1e-12)


def test_quaternion_round_trip_and_sign():
    rng = np.random.default_rng(6)
    phi = np.concatenate([
        rng.uniform(0.0, np.pi, (200, 1)) * _axes(rng, 200),
        np.pi * _axes(rng, 5),                        # w = 0
        np.zeros((1, 3))])
    R = exp_so3(phi)
    q = quat_from_dcm(R)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, rtol=1e-15)
    assert np.all(q[:, 3] >= 0.0)
    np.testing.assert_allclose(dcm_from_quat(q), R, atol=1e-14)
    # [x, y, z, w]: a rotation by a about n is (sin(a/2) n, cos(a/2)).
    n = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(quat_from_dcm(rotation_about(n, 1.0)),
                               [0.0, 0.0, np.sin(0.5), np.cos(0.5)], atol=1e-15)
    # The compiled loops (when numba is installed) and the numpy reference agree.
    np.testing.assert_allclose(quat_from_dcm(R), quat_from_dcm_numpy(R), rtol=0, atol=1e-15)
    assert quat_from_dcm(R[0]).shape == (4,)


def test_single_rotation_exp_and_log_equal_the_numpy_reference():
    """``exp_so3_one``, ``log_so3_one`` (the scalar paths for one rotation) against numpy.

    The reference is ``exp_so3_numpy`` / ``log_so3_numpy``: the same formulas, so the only
    difference allowed is ``math.sin`` against numpy's ``sin`` in the last bit: 2 ulp of 1.
    Angles span 1e-9 to pi, across both series switch-overs (1e-2, 0.1) and into the
    near-pi branch of the log (cos a < -0.9).
    """
    from flex_deploy_sim.fem.rotations import exp_so3_numpy, exp_so3_one
    from flex_deploy_sim.fem.rotations import log_so3_numpy, log_so3_one
    rng = np.random.default_rng(7)
    axes = _axes(rng, 3000)
    angles = np.concatenate([10.0 ** rng.uniform(-9.0, np.log10(np.pi), 2000),
                             np.pi - 10.0 ** rng.uniform(-8.0, -0.5, 900),
                             [1e-2, np.nextafter(1e-2, 0.0), 0.1, np.pi] * 25])
    worst_exp = worst_log = 0.0
    for axis, angle in zip(axes, angles):
        phi = axis * angle
        R = exp_so3_one(phi)
        worst_exp = max(worst_exp, np.abs(R - exp_so3_numpy(phi)).max())
        assert R.shape == (3, 3)
        np.testing.assert_array_equal(exp_so3(phi), R)
        R_ref = exp_so3_numpy(phi)
        worst_log = max(worst_log, np.abs(log_so3_one(R_ref) - log_so3_numpy(R_ref)).max())
        np.testing.assert_array_equal(log_so3(R_ref), log_so3_one(R_ref))
    assert worst_exp <= 2 * np.finfo(float).eps
    assert worst_log <= 2 * np.finfo(float).eps * np.pi
    # One quaternion (its scalar path) against the same quaternion in a stack of one (the
    # array path): the same arithmetic, so the same bits; unnormalised inputs included.
    quats = rng.standard_normal((500, 4)) * 10.0 ** rng.uniform(-3.0, 3.0, (500, 1))
    for q in quats:
        np.testing.assert_array_equal(dcm_from_quat(q), dcm_from_quat(q[None])[0])
