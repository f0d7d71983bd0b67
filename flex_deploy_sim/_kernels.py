"""Compiled (numba) versions of the beam element's two hot kernels.

``strains`` and ``nodal_forces`` of ``flex_deploy_sim.beam`` loop over elements and Gauss
points here, on scalars, with the same formulas as the vectorised numpy versions in
``beam`` (which stay the reference implementation: ``test_beam.py`` checks that both agree
to round-off). Why: at the sizes of this package the numpy versions spend most of their
time in per-call overhead (about 20 array operations per call); compiled loops cut the
element work of a step by about an order of magnitude (README, "Performance").

Importing this module raises ImportError when numba is not installed; ``beam`` then keeps
the numpy path (as it does when ``FLEX_DEPLOY_SIM_NO_JIT=1`` is set).
"""

import math

from numba import njit
import numpy as np

# The same thresholds as flex_deploy_sim.rotations.
_SMALL = 1e-2
_SMALL_CUBIC = 0.1


@njit(cache=True)
def _coefficients(a):
    """Return sin(a)/a, (1-cos a)/a^2, (a-sin a)/a^3 (as ``rotations._coefficients``)."""
    a2 = a * a
    if a < _SMALL:
        sinc = 1.0 - a2 / 6.0 * (1.0 - a2 / 20.0)
        cosc = 0.5 - a2 / 24.0 * (1.0 - a2 / 30.0)
    else:
        sinc = math.sin(a) / a
        h = 0.5 * a
        cosc = 0.5 * (math.sin(h) / h) ** 2
    if a < _SMALL_CUBIC:
        sinc3 = 1.0 / 6.0 - a2 / 120.0 + a2 * a2 / 5040.0 - a2 * a2 * a2 / 362880.0
    else:
        sinc3 = (a - math.sin(a)) / a ** 3
    return sinc, cosc, sinc3


@njit(cache=True)
def _exp(phi, out):
    """Write ``exp(skew(phi))`` into ``out`` (3, 3)."""
    a = math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    sinc, cosc, _ = _coefficients(a)
    for i in range(3):
        for j in range(3):
            out[i, j] = cosc * phi[i] * phi[j]
        out[i, i] += 1.0 - cosc * a * a
    out[0, 1] -= sinc * phi[2]
    out[0, 2] += sinc * phi[1]
    out[1, 0] += sinc * phi[2]
    out[1, 2] -= sinc * phi[0]
    out[2, 0] -= sinc * phi[1]
    out[2, 1] += sinc * phi[0]


@njit(cache=True)
def _log(R, out):
    """Write the rotation vector of ``R`` (|phi| <= pi) into ``out`` (as ``log_so3``)."""
    v0 = 0.5 * (R[2, 1] - R[1, 2])
    v1 = 0.5 * (R[0, 2] - R[2, 0])
    v2 = 0.5 * (R[1, 0] - R[0, 1])
    cos_a = min(1.0, max(-1.0, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
    sin_a = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    a = math.atan2(sin_a, cos_a)
    if a < _SMALL:
        a2 = a * a
        factor = 1.0 + a2 / 6.0 + 7.0 * a2 * a2 / 360.0
    else:
        factor = a / max(sin_a, 1e-300)
    out[0] = factor * v0
    out[1] = factor * v1
    out[2] = factor * v2
    if cos_a < -0.9:
        # Near pi: the axis from the symmetric part, its sign from the skew part.
        best = -1.0
        k = 0
        for i in range(3):
            b = (R[i, i] - cos_a) / (1.0 - cos_a)
            if b > best:
                best = b
                k = i
        n = np.empty(3)
        for i in range(3):
            n[i] = (0.5 * (R[i, k] + R[k, i]) - (cos_a if i == k else 0.0)) / (1.0 - cos_a)
        nn = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        sign = 1.0
        if n[0] * v0 + n[1] * v1 + n[2] * v2 < 0.0:
            sign = -1.0
        for i in range(3):
            out[i] = sign * a * n[i] / nn


@njit(cache=True)
def strains(R, x, N, dN_ds, Gamma0, K0):
    """Return ``(Gamma, K, R_gp, dx_ds)`` exactly as ``beam.strains`` (numpy) defines them.

    R: (n_el, 3, 3, 3); x: (n_el, 3, 3); N: (n_gp, 3); dN_ds, Gamma0, K0: (n_el, n_gp, 3).
    """
    n_el = R.shape[0]
    n_gp = N.shape[0]
    Gamma = np.empty((n_el, n_gp, 3))
    K = np.empty((n_el, n_gp, 3))
    R_gp = np.empty((n_el, n_gp, 3, 3))
    dx_ds = np.empty((n_el, n_gp, 3))
    psi_n = np.empty((3, 3))
    rel = np.empty((3, 3))
    E = np.empty((3, 3))
    tmp = np.empty(3)
    for e in range(n_el):
        Rr = R[e, 1]
        for i in range(3):
            for a in range(3):
                for c in range(3):
                    s = 0.0
                    for b in range(3):
                        s += Rr[b, a] * R[e, i, b, c]
                    rel[a, c] = s
            _log(rel, tmp)
            psi_n[i, 0] = tmp[0]
            psi_n[i, 1] = tmp[1]
            psi_n[i, 2] = tmp[2]
        for g in range(n_gp):
            psi = np.zeros(3)
            dpsi = np.zeros(3)
            dx = np.zeros(3)
            for i in range(3):
                for c in range(3):
                    psi[c] += N[g, i] * psi_n[i, c]
                    dpsi[c] += dN_ds[e, g, i] * psi_n[i, c]
                    dx[c] += dN_ds[e, g, i] * x[e, i, c]
            _exp(psi, E)
            for a in range(3):
                for c in range(3):
                    s = 0.0
                    for b in range(3):
                        s += Rr[a, b] * E[b, c]
                    R_gp[e, g, a, c] = s
            # k = T(psi)^T psi' = psi' - cosc psi x psi' + sinc3 psi x (psi x psi')
            ang = math.sqrt(psi[0] * psi[0] + psi[1] * psi[1] + psi[2] * psi[2])
            _, cosc, sinc3 = _coefficients(ang)
            c0 = psi[1] * dpsi[2] - psi[2] * dpsi[1]
            c1 = psi[2] * dpsi[0] - psi[0] * dpsi[2]
            c2 = psi[0] * dpsi[1] - psi[1] * dpsi[0]
            cc0 = psi[1] * c2 - psi[2] * c1
            cc1 = psi[2] * c0 - psi[0] * c2
            cc2 = psi[0] * c1 - psi[1] * c0
            K[e, g, 0] = dpsi[0] - cosc * c0 + sinc3 * cc0 - K0[e, g, 0]
            K[e, g, 1] = dpsi[1] - cosc * c1 + sinc3 * cc1 - K0[e, g, 1]
            K[e, g, 2] = dpsi[2] - cosc * c2 + sinc3 * cc2 - K0[e, g, 2]
            for a in range(3):
                s = 0.0
                for b in range(3):
                    s += R_gp[e, g, b, a] * dx[b]
                Gamma[e, g, a] = s - Gamma0[e, g, a]
                dx_ds[e, g, a] = dx[a]
    return Gamma, K, R_gp, dx_ds


@njit(cache=True)
def nodal_forces(R_gp, dx_ds, N_mat, M_mat, wj, dN_ds, N):
    """Return ``(f, m)`` exactly as ``beam.nodal_forces`` (numpy) defines them.

    wj: (n_el, n_gp) Gauss weight times Jacobian; the other arrays as in ``beam``.
    """
    n_el = R_gp.shape[0]
    n_gp = N.shape[0]
    f = np.zeros((n_el, 3, 3))
    mom = np.zeros((n_el, 3, 3))
    n = np.empty(3)
    m = np.empty(3)
    for e in range(n_el):
        for g in range(n_gp):
            for a in range(3):
                sn = 0.0
                sm = 0.0
                for b in range(3):
                    sn += R_gp[e, g, a, b] * N_mat[e, g, b]
                    sm += R_gp[e, g, a, b] * M_mat[e, g, b]
                n[a] = sn
                m[a] = sm
            t = dx_ds[e, g]
            xn0 = t[1] * n[2] - t[2] * n[1]
            xn1 = t[2] * n[0] - t[0] * n[2]
            xn2 = t[0] * n[1] - t[1] * n[0]
            w = wj[e, g]
            for i in range(3):
                d = w * dN_ds[e, g, i]
                s = w * N[g, i]
                f[e, i, 0] += d * n[0]
                f[e, i, 1] += d * n[1]
                f[e, i, 2] += d * n[2]
                mom[e, i, 0] += d * m[0] - s * xn0
                mom[e, i, 1] += d * m[1] - s * xn1
                mom[e, i, 2] += d * m[2] - s * xn2
    return f, mom


@njit(cache=True)
def exp_many(phi):
    """Return ``exp(skew(phi_k))`` for rotation vectors ``phi`` (n, 3): shape (n, 3, 3)."""
    n = phi.shape[0]
    out = np.empty((n, 3, 3))
    for k in range(n):
        _exp(phi[k], out[k])
    return out


@njit(cache=True)
def log_many(R):
    """Return the rotation vectors (n, 3) of rotation matrices ``R`` (n, 3, 3)."""
    n = R.shape[0]
    out = np.empty((n, 3))
    for k in range(n):
        _log(R[k], out[k])
    return out
