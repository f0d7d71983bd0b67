"""Finite rotations: SO(3) exponential, logarithm, their Jacobians and quaternions.

Every function is vectorised over leading axes: a rotation vector ``phi`` has shape
``(..., 3)`` [rad] and a rotation matrix ``R`` has shape ``(..., 3, 3)`` [-].

Conventions
-----------
- ``R = dcm_NS`` maps components in a frame S to components in a frame N; its columns are
  S's axes written in N.
- ``skew(v) @ w == cross(v, w)``.
- Spatial (left) increments: ``R <- exp_so3(dtheta) @ R`` with ``dtheta`` in N components.
- The left Jacobian ``T(phi) = dexp_so3(phi)`` relates rates of the rotation vector to the
  spatial angular velocity, ``d/dt exp(skew(phi)) = skew(T(phi) phidot) exp(skew(phi))``, and
  ``T(phi)^T = T(-phi)`` to the material one,
  ``exp(skew(phi))^T d/dt exp(skew(phi)) = skew(T(phi)^T phidot)``
  (Simo & Vu-Quoc 1986, CMAME 58, eq. 2.11; Crisfield & Jelenic 1999, Proc. R. Soc. A 455).
- Quaternions are ``[x, y, z, w]`` (ROS ``geometry_msgs/Quaternion`` order), scalar last, with
  ``w >= 0``; ``dcm_from_quat(quat_from_dcm(R)) == R``.

The coefficient functions switch to Taylor series below fixed angles so that they keep full
double precision near zero, where the closed forms lose digits to cancellation.
"""

import math

import numpy as np

from flex_deploy_sim.fem.compiled import kernels

# Angle below which the Taylor series of the coefficient functions are used [rad].
_SMALL = 1e-2
# Angle below which the series of (a - sin a) / a^3 and of the dexp-inverse term are used.
_SMALL_CUBIC = 0.1


def skew(v):
    """Return the cross-product matrix of ``v``.

    v: vectors, shape (..., 3). Returns shape (..., 3, 3) with ``skew(v) @ w = v x w``.
    """
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    S[..., 0, 1] = -w
    S[..., 0, 2] = y
    S[..., 1, 0] = w
    S[..., 1, 2] = -x
    S[..., 2, 0] = -y
    S[..., 2, 1] = x
    return S


def cross(a, b):
    """Return the cross product ``a x b`` of vectors of shape (..., 3) (broadcasting).

    Same result as ``numpy.cross`` on the last axis, without its axis bookkeeping, which
    dominates for the small arrays of this package.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def unskew(S):
    """Return the axial vector of the skew-symmetric part of ``S``.

    S: matrices, shape (..., 3, 3). Returns shape (..., 3); ``unskew(skew(v)) == v``.
    """
    S = np.asarray(S, dtype=float)
    v = np.empty(S.shape[:-2] + (3,))
    v[..., 0] = S[..., 2, 1] - S[..., 1, 2]
    v[..., 1] = S[..., 0, 2] - S[..., 2, 0]
    v[..., 2] = S[..., 1, 0] - S[..., 0, 1]
    return 0.5 * v


def _angle(phi):
    """Return ``|phi|``, shape (...)."""
    return np.sqrt(np.sum(phi * phi, axis=-1))


def _coefficients(a):
    """Return sin(a)/a, (1-cos a)/a^2 and (a-sin a)/a^3 for angles ``a`` of shape (...).

    The Taylor series are evaluated everywhere (most angles here are small increments) and
    replaced by the closed forms only where the angle is large enough for them to be exact.
    """
    a = np.asarray(a, dtype=float)
    shape = a.shape
    a = a.reshape(-1)
    a2 = a * a
    sinc = 1.0 - a2 / 6.0 * (1.0 - a2 / 20.0)
    cosc = 0.5 - a2 / 24.0 * (1.0 - a2 / 30.0)
    sinc3 = 1.0 / 6.0 - a2 / 120.0 + a2 * a2 / 5040.0 - a2 * a2 * a2 / 362880.0
    big = np.flatnonzero(a >= _SMALL)
    if big.size:
        ab = a[big]
        sinc[big] = np.sin(ab) / ab
        # (1 - cos a)/a^2 written as 0.5 (sin(a/2)/(a/2))^2 to avoid cancellation.
        cosc[big] = 0.5 * (np.sin(0.5 * ab) / (0.5 * ab)) ** 2
        big3 = np.flatnonzero(a >= _SMALL_CUBIC)
        if big3.size:
            ab = a[big3]
            sinc3[big3] = (ab - np.sin(ab)) / ab ** 3
    return sinc.reshape(shape), cosc.reshape(shape), sinc3.reshape(shape)


def exp_so3_numpy(phi):
    """Return the rotation matrix ``exp(skew(phi))`` (Rodrigues' formula).

    phi: rotation vectors, shape (..., 3) [rad], any magnitude.
    Returns shape (..., 3, 3). Accurate to round-off for all angles, including near zero.
    """
    phi = np.asarray(phi, dtype=float)
    a = _angle(phi)
    sinc, cosc, _ = _coefficients(a)
    # exp(S) = I + sinc S + cosc S^2 with S^2 = phi phi^T - a^2 I.
    R = (cosc * a * a * -1.0 + 1.0)[..., None, None] * np.eye(3) + \
        cosc[..., None, None] * (phi[..., :, None] * phi[..., None, :])
    sp = sinc[..., None] * phi
    R[..., 0, 1] -= sp[..., 2]
    R[..., 0, 2] += sp[..., 1]
    R[..., 1, 0] += sp[..., 2]
    R[..., 1, 2] -= sp[..., 0]
    R[..., 2, 0] -= sp[..., 1]
    R[..., 2, 1] += sp[..., 0]
    return R


def exp_so3_one(phi):
    """Return ``exp(skew(phi))`` of one rotation vector, (3, 3): ``exp_so3_numpy`` in scalars.

    The same formula, series and switch-over angle as ``exp_so3_numpy``, evaluated with
    Python floats: about ten times cheaper for a single rotation, equal to it to round-off
    (``math.sin`` and numpy's ``sin`` may differ in the last bit).
    """
    x, y, z = float(phi[0]), float(phi[1]), float(phi[2])
    a = math.sqrt(x * x + y * y + z * z)
    if a >= _SMALL:
        sinc = math.sin(a) / a
        cosc = 0.5 * (math.sin(0.5 * a) / (0.5 * a)) ** 2
    else:
        a2 = a * a
        sinc = 1.0 - a2 / 6.0 * (1.0 - a2 / 20.0)
        cosc = 0.5 - a2 / 24.0 * (1.0 - a2 / 30.0)
    d = cosc * a * a * -1.0 + 1.0
    sx, sy, sz = sinc * x, sinc * y, sinc * z
    return np.array([
        [d + cosc * (x * x), cosc * (x * y) - sz, cosc * (x * z) + sy],
        [cosc * (y * x) + sz, d + cosc * (y * y), cosc * (y * z) - sx],
        [cosc * (z * x) - sy, cosc * (z * y) + sx, d + cosc * (z * z)]])


def log_so3_numpy(R):
    """Return the rotation vector ``phi`` with ``exp_so3(phi) == R`` and ``|phi| <= pi``.

    R: rotation matrices, shape (..., 3, 3). Returns shape (..., 3) [rad].
    Near zero the series of a/sin(a) is used; near pi (where the skew part vanishes) the axis
    is read from the symmetric part and its sign from the skew part.
    """
    R = np.asarray(R, dtype=float)
    v = unskew(R)                                    # sin(a) n
    cos_a = np.clip(0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    sin_a = _angle(v)
    a = np.arctan2(sin_a, cos_a)
    small = a < _SMALL
    a2 = a * a
    factor = np.where(small, 1.0 + a2 / 6.0 + 7.0 * a2 * a2 / 360.0,
                      a / np.where(small, 1.0, np.maximum(sin_a, 1e-300)))
    phi = factor[..., None] * v
    near_pi = cos_a < -0.9
    if np.any(near_pi):
        Rp, cp, vp = R[near_pi], cos_a[near_pi], v[near_pi]
        sym = 0.5 * (Rp + np.swapaxes(Rp, -1, -2))
        B = (sym - cp[:, None, None] * np.eye(3)) / (1.0 - cp)[:, None, None]   # n n^T
        diag = np.diagonal(B, axis1=-2, axis2=-1)
        k = np.argmax(diag, axis=-1)
        n = np.take_along_axis(B, k[:, None, None], axis=-1)[..., 0]
        n = n / np.sqrt(np.sum(n * n, axis=-1, keepdims=True))
        sign = np.where(np.sum(n * vp, axis=-1) < 0.0, -1.0, 1.0)
        phi[near_pi] = (sign * a[near_pi])[:, None] * n
    return phi


def log_so3_one(R):
    """Return ``log_so3_numpy`` of one rotation matrix ``R`` (3, 3), in scalars, shape (3,).

    The same formulas, series and branches, evaluated with Python floats (for the near-pi
    branch, numpy's): about ten times cheaper for one matrix, equal to round-off.
    """
    R = np.asarray(R, dtype=float)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    vx, vy, vz = 0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)
    cos_a = min(max(0.5 * ((r00 + r11 + r22) - 1.0), -1.0), 1.0)
    sin_a = math.sqrt(vx * vx + vy * vy + vz * vz)
    a = math.atan2(sin_a, cos_a)
    if a < _SMALL:
        a2 = a * a
        factor = 1.0 + a2 / 6.0 + 7.0 * a2 * a2 / 360.0
    else:
        factor = a / max(sin_a, 1e-300)
    if cos_a < -0.9:
        return log_so3_numpy(R)
    return np.array([factor * vx, factor * vy, factor * vz])


# Arrays of at least this many rotations go to the compiled loops of ``_kernels`` (when
# numba is installed); smaller ones stay with numpy, whose call overhead is then no larger.
_JIT_MIN = 8


def exp_so3(phi):
    """Return the rotation matrix ``exp(skew(phi))`` (Rodrigues' formula).

    phi: rotation vectors, shape (..., 3) [rad], any magnitude. Returns shape (..., 3, 3).
    Same result as ``exp_so3_numpy`` (the reference) to round-off: from compiled loops for
    large arrays, from ``exp_so3_one`` for a single vector.
    """
    phi = np.asarray(phi, dtype=float)
    if phi.shape == (3,):
        return exp_so3_one(phi)
    if kernels is None or phi.size < 3 * _JIT_MIN:
        return exp_so3_numpy(phi)
    flat = np.ascontiguousarray(phi.reshape(-1, 3))
    return kernels.exp_many(flat).reshape(phi.shape[:-1] + (3, 3))


def log_so3(R):
    """Return the rotation vector ``phi`` with ``exp_so3(phi) == R`` and ``|phi| <= pi``.

    R: rotation matrices, shape (..., 3, 3). Returns shape (..., 3) [rad]. Same result as
    ``log_so3_numpy`` (the reference) to round-off: from compiled loops for large arrays,
    from ``log_so3_one`` for a single matrix.
    """
    R = np.asarray(R, dtype=float)
    if R.shape == (3, 3):
        return log_so3_one(R)
    if kernels is None or R.size < 9 * _JIT_MIN:
        return log_so3_numpy(R)
    flat = np.ascontiguousarray(R.reshape(-1, 3, 3))
    return kernels.log_many(flat).reshape(R.shape[:-2] + (3,))


def dexp_so3(phi):
    """Return the left Jacobian ``T(phi) = I + (1-cos a)/a^2 S + (a-sin a)/a^3 S^2``.

    phi: rotation vectors, shape (..., 3) [rad]; ``S = skew(phi)``, ``a = |phi|``.
    Returns shape (..., 3, 3) with ``d/dt exp(S) = skew(T phidot) exp(S)``.
    """
    phi = np.asarray(phi, dtype=float)
    _, cosc, sinc3 = _coefficients(_angle(phi))
    S = skew(phi)
    eye = np.broadcast_to(np.eye(3), S.shape)
    return eye + cosc[..., None, None] * S + sinc3[..., None, None] * (S @ S)


def dexp_inv_so3(phi):
    """Return ``T(phi)^-1 = I - S/2 + (1 - (a/2) cot(a/2))/a^2 S^2``.

    phi: rotation vectors, shape (..., 3) [rad], ``|phi| < 2 pi`` (singular at 2 pi).
    Returns shape (..., 3, 3).
    """
    phi = np.asarray(phi, dtype=float)
    a = _angle(phi)
    a2 = a * a
    small = a < _SMALL_CUBIC
    safe = np.where(small, 1.0, a)
    half = 0.5 * safe
    coef = np.where(
        small,
        1.0 / 12.0 + a2 / 720.0 + a2 * a2 / 30240.0 + a2 * a2 * a2 / 1209600.0,
        (1.0 - half * np.cos(half) / np.sin(half)) / safe ** 2)
    S = skew(phi)
    eye = np.broadcast_to(np.eye(3), S.shape)
    return eye - 0.5 * S + coef[..., None, None] * (S @ S)


def quat_from_dcm(R):
    """Return the unit quaternion ``[x, y, z, w]`` (``w >= 0``) of rotation matrices ``R``.

    R: shape (..., 3, 3). Returns shape (..., 4). Shepperd's method: the largest of the four
    squared components is computed first, so no branch divides by a small number. Compiled
    loops (``_kernels.quat_many``) when numba is installed, else ``quat_from_dcm_numpy``:
    the numpy version's two dozen array operations cost 50 us even for one matrix.
    """
    R = np.asarray(R, dtype=float)
    if kernels is None:
        return quat_from_dcm_numpy(R)
    flat = np.ascontiguousarray(R.reshape(-1, 3, 3))
    if not flat.flags.writeable:
        # numba compiles a function once per argument type, and a read-only array is a
        # type of its own: a state's read-only rotations would compile quat_many twice.
        flat = flat.copy()
    return kernels.quat_many(flat).reshape(R.shape[:-2] + (4,))


def quat_from_dcm_numpy(R):
    """Return ``quat_from_dcm`` in numpy (the reference version)."""
    R = np.asarray(R, dtype=float)
    r00, r11, r22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = r00 + r11 + r22
    # Candidates: 4 q_k^2 for k = x, y, z, w.
    cand = np.stack([1.0 + 2.0 * r00 - tr, 1.0 + 2.0 * r11 - tr, 1.0 + 2.0 * r22 - tr,
                     1.0 + tr], axis=-1)
    k = np.argmax(cand, axis=-1)
    s01 = R[..., 0, 1] + R[..., 1, 0]
    s02 = R[..., 0, 2] + R[..., 2, 0]
    s12 = R[..., 1, 2] + R[..., 2, 1]
    d21 = R[..., 2, 1] - R[..., 1, 2]
    d02 = R[..., 0, 2] - R[..., 2, 0]
    d10 = R[..., 1, 0] - R[..., 0, 1]
    # Rows: 4 q_k q_j for the candidate k, components ordered x, y, z, w.
    rows = np.stack([
        np.stack([cand[..., 0], s01, s02, d21], axis=-1),
        np.stack([s01, cand[..., 1], s12, d02], axis=-1),
        np.stack([s02, s12, cand[..., 2], d10], axis=-1),
        np.stack([d21, d02, d10, cand[..., 3]], axis=-1),
    ], axis=-2)
    q = np.take_along_axis(rows, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
    return np.where(q[..., 3:4] < 0.0, -q, q)


def dcm_from_quat(q):
    """Return the rotation matrix of quaternions ``q = [x, y, z, w]``.

    q: shape (..., 4), normalised here. Returns shape (..., 3, 3).
    """
    q = np.asarray(q, dtype=float)
    if q.shape == (4,):
        # One quaternion: the same arithmetic in Python floats (the same bits, 10x cheaper).
        x, y, z, w = q.tolist()
        n = math.sqrt(x * x + y * y + z * z + w * w)
        x, y, z, w = x / n, y / n, z / n, w / n
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    q = q / np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def rotation_about(axis, angle):
    """Return the rotation by ``angle`` [rad] about ``axis`` (normalised here).

    axis: shape (..., 3); angle: shape (...) or scalar, broadcast together.
    Returns shape (..., 3, 3).
    """
    axis = np.asarray(axis, dtype=float)
    unit = axis / _angle(axis)[..., None]
    return exp_so3(unit * np.asarray(angle, dtype=float)[..., None])
