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
def _strains_one(Re, xe, N, dNe, G0e, K0e, Gam, Kap, Rgp, dx_out):
    """Strains of one element into the given (n_gp, ...) arrays (see ``strains``)."""
    n_gp = N.shape[0]
    psi_n = np.empty((3, 3))
    rel = np.empty((3, 3))
    E = np.empty((3, 3))
    tmp = np.empty(3)
    psi = np.empty(3)
    dpsi = np.empty(3)
    dx = np.empty(3)
    Rr = Re[1]
    for i in range(3):
        for a in range(3):
            for c in range(3):
                s = 0.0
                for b in range(3):
                    s += Rr[b, a] * Re[i, b, c]
                rel[a, c] = s
        _log(rel, tmp)
        psi_n[i, 0] = tmp[0]
        psi_n[i, 1] = tmp[1]
        psi_n[i, 2] = tmp[2]
    for g in range(n_gp):
        for c in range(3):
            psi[c] = 0.0
            dpsi[c] = 0.0
            dx[c] = 0.0
        for i in range(3):
            for c in range(3):
                psi[c] += N[g, i] * psi_n[i, c]
                dpsi[c] += dNe[g, i] * psi_n[i, c]
                dx[c] += dNe[g, i] * xe[i, c]
        _exp(psi, E)
        for a in range(3):
            for c in range(3):
                s = 0.0
                for b in range(3):
                    s += Rr[a, b] * E[b, c]
                Rgp[g, a, c] = s
        # k = T(psi)^T psi' = psi' - cosc psi x psi' + sinc3 psi x (psi x psi')
        ang = math.sqrt(psi[0] * psi[0] + psi[1] * psi[1] + psi[2] * psi[2])
        _, cosc, sinc3 = _coefficients(ang)
        c0 = psi[1] * dpsi[2] - psi[2] * dpsi[1]
        c1 = psi[2] * dpsi[0] - psi[0] * dpsi[2]
        c2 = psi[0] * dpsi[1] - psi[1] * dpsi[0]
        cc0 = psi[1] * c2 - psi[2] * c1
        cc1 = psi[2] * c0 - psi[0] * c2
        cc2 = psi[0] * c1 - psi[1] * c0
        Kap[g, 0] = dpsi[0] - cosc * c0 + sinc3 * cc0 - K0e[g, 0]
        Kap[g, 1] = dpsi[1] - cosc * c1 + sinc3 * cc1 - K0e[g, 1]
        Kap[g, 2] = dpsi[2] - cosc * c2 + sinc3 * cc2 - K0e[g, 2]
        for a in range(3):
            s = 0.0
            for b in range(3):
                s += Rgp[g, b, a] * dx[b]
            Gam[g, a] = s - G0e[g, a]
            dx_out[g, a] = dx[a]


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
    for e in range(n_el):
        _strains_one(R[e], x[e], N, dN_ds[e], Gamma0[e], K0[e], Gamma[e], K[e], R_gp[e],
                     dx_ds[e])
    return Gamma, K, R_gp, dx_ds


@njit(cache=True)
def _forces_one(Rgp, dx, Nm, Mm, wje, dNe, N, f, mom):
    """Nodal forces and moments of one element into ``f``, ``mom`` (3, 3), zeroed here."""
    n_gp = N.shape[0]
    for i in range(3):
        for c in range(3):
            f[i, c] = 0.0
            mom[i, c] = 0.0
    for g in range(n_gp):
        n0 = Rgp[g, 0, 0] * Nm[g, 0] + Rgp[g, 0, 1] * Nm[g, 1] + Rgp[g, 0, 2] * Nm[g, 2]
        n1 = Rgp[g, 1, 0] * Nm[g, 0] + Rgp[g, 1, 1] * Nm[g, 1] + Rgp[g, 1, 2] * Nm[g, 2]
        n2 = Rgp[g, 2, 0] * Nm[g, 0] + Rgp[g, 2, 1] * Nm[g, 1] + Rgp[g, 2, 2] * Nm[g, 2]
        m0 = Rgp[g, 0, 0] * Mm[g, 0] + Rgp[g, 0, 1] * Mm[g, 1] + Rgp[g, 0, 2] * Mm[g, 2]
        m1 = Rgp[g, 1, 0] * Mm[g, 0] + Rgp[g, 1, 1] * Mm[g, 1] + Rgp[g, 1, 2] * Mm[g, 2]
        m2 = Rgp[g, 2, 0] * Mm[g, 0] + Rgp[g, 2, 1] * Mm[g, 1] + Rgp[g, 2, 2] * Mm[g, 2]
        xn0 = dx[g, 1] * n2 - dx[g, 2] * n1
        xn1 = dx[g, 2] * n0 - dx[g, 0] * n2
        xn2 = dx[g, 0] * n1 - dx[g, 1] * n0
        w = wje[g]
        for i in range(3):
            d = w * dNe[g, i]
            sh = w * N[g, i]
            f[i, 0] += d * n0
            f[i, 1] += d * n1
            f[i, 2] += d * n2
            mom[i, 0] += d * m0 - sh * xn0
            mom[i, 1] += d * m1 - sh * xn1
            mom[i, 2] += d * m2 - sh * xn2


@njit(cache=True)
def nodal_forces(R_gp, dx_ds, N_mat, M_mat, wj, dN_ds, N):
    """Return ``(f, m)`` exactly as ``beam.nodal_forces`` (numpy) defines them.

    wj: (n_el, n_gp) Gauss weight times Jacobian; the other arrays as in ``beam``.
    """
    n_el = R_gp.shape[0]
    f = np.empty((n_el, 3, 3))
    mom = np.empty((n_el, 3, 3))
    for e in range(n_el):
        _forces_one(R_gp[e], dx_ds[e], N_mat[e], M_mat[e], wj[e], dN_ds[e], N, f[e], mom[e])
    return f, mom


@njit(cache=True)
def _midpoint_nodes(x0e, R0e, x1e, R1e, xm, Rm, rel, th, E):
    """Write the midpoint nodes of one element into ``xm``, ``Rm``.

    Positions averaged, each rotation halfway along its geodesic, ``R0 exp(log(R0^T R1)/2)``;
    ``rel``, ``th``, ``E`` are work arrays.
    """
    for i in range(3):
        for a in range(3):
            xm[i, a] = 0.5 * (x0e[i, a] + x1e[i, a])
            for c in range(3):
                s = 0.0
                for b in range(3):
                    s += R0e[i, b, a] * R1e[i, b, c]
                rel[a, c] = s
        _log(rel, th)
        th[0] *= 0.5
        th[1] *= 0.5
        th[2] *= 0.5
        _exp(th, E)
        for a in range(3):
            for c in range(3):
                s = 0.0
                for b in range(3):
                    s += R0e[i, a, b] * E[b, c]
                Rm[i, a, c] = s


@njit(cache=True)
def _averaged_forces_one(x0e, R0e, xp, Rp, G0s, K0s, CN, CM, N, dNe, G0e, K0e, wje, work,
                         out):
    """Stacked midpoint forces ``[f_1, m_1, ..., m_3]`` (18,) of one element into ``out``.

    As ``dynamics._averaged_element_forces``: stresses from the averaged strains of the
    start (``G0s``, ``K0s``) and of the end state ``(xp, Rp)``, acting through the midpoint
    geometry (positions averaged, rotations halfway along their geodesic).
    """
    Gam1, Kap1, Rgp1, dx1, Gm, Km, Rgpm, dxm, Nm, Mm, xm, Rm, rel, th, E, f, mom = work
    _strains_one(Rp, xp, N, dNe, G0e, K0e, Gam1, Kap1, Rgp1, dx1)
    _midpoint_nodes(x0e, R0e, xp, Rp, xm, Rm, rel, th, E)
    _strains_one(Rm, xm, N, dNe, G0e, K0e, Gm, Km, Rgpm, dxm)
    n_gp = N.shape[0]
    for g in range(n_gp):
        for c in range(3):
            Nm[g, c] = CN[c] * 0.5 * (G0s[g, c] + Gam1[g, c])
            Mm[g, c] = CM[c] * 0.5 * (K0s[g, c] + Kap1[g, c])
    _forces_one(Rgpm, dxm, Nm, Mm, wje, dNe, N, f, mom)
    for i in range(3):
        for c in range(3):
            out[6 * i + c] = f[i, c]
            out[6 * i + 3 + c] = mom[i, c]


@njit(cache=True)
def averaged_tangent(x0, R0, x1, R1, G0s, K0s, C_N, C_M, N, dN_ds, Gamma0, K0, wj, hx, hth):
    """Return the central-difference tangent (n_el, 18, 18) of the midpoint forces.

    The same differences as ``dynamics.averaged_tangent`` (numpy): dof k of node a perturbed
    by +-h (translation ``hx[e]``, spatial spin ``hth``), column k = (r+ - r-) / (2 h).
    """
    n_el = x0.shape[0]
    n_gp = N.shape[0]
    K = np.empty((n_el, 18, 18))
    work = (np.empty((n_gp, 3)), np.empty((n_gp, 3)), np.empty((n_gp, 3, 3)),
            np.empty((n_gp, 3)), np.empty((n_gp, 3)), np.empty((n_gp, 3)),
            np.empty((n_gp, 3, 3)), np.empty((n_gp, 3)), np.empty((n_gp, 3)),
            np.empty((n_gp, 3)), np.empty((3, 3)), np.empty((3, 3, 3)), np.empty((3, 3)),
            np.empty(3), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)))
    xp = np.empty((3, 3))
    Rp = np.empty((3, 3, 3))
    r_plus = np.empty(18)
    r_minus = np.empty(18)
    spin = np.zeros(3)
    E = np.empty((3, 3))
    # Unperturbed end and midpoint geometry of an element, reused by the translational
    # columns: moving a node leaves every rotation (and so psi, R_gp and K) unchanged, and
    # changes x' linearly, so only Gamma_n+1 and the midpoint x' need updating there.
    G1b = np.empty((n_gp, 3))
    K1b = np.empty((n_gp, 3))
    Rg1b = np.empty((n_gp, 3, 3))
    dx1b = np.empty((n_gp, 3))
    Gmb = np.empty((n_gp, 3))
    Kmb = np.empty((n_gp, 3))
    Rgmb = np.empty((n_gp, 3, 3))
    dxmb = np.empty((n_gp, 3))
    xmb = np.empty((3, 3))
    Rmb = np.empty((3, 3, 3))
    rel = np.empty((3, 3))
    th = np.empty(3)
    Nm = np.empty((n_gp, 3))
    Mm = np.empty((n_gp, 3))
    dxm = np.empty((n_gp, 3))
    f = np.empty((3, 3))
    mom = np.empty((3, 3))
    for e in range(n_el):
        _strains_one(R1[e], x1[e], N, dN_ds[e], Gamma0[e], K0[e], G1b, K1b, Rg1b, dx1b)
        _midpoint_nodes(x0[e], R0[e], x1[e], R1[e], xmb, Rmb, rel, th, E)
        _strains_one(Rmb, xmb, N, dN_ds[e], Gamma0[e], K0[e], Gmb, Kmb, Rgmb, dxmb)
        for g in range(n_gp):
            for c in range(3):
                Mm[g, c] = C_M[e, c] * 0.5 * (K0s[e, g, c] + K1b[g, c])
        for k in range(18):
            a = k // 6
            c = k % 6
            h = hx[e] if c < 3 else hth
            for sgn in range(2):
                sign = 1.0 if sgn == 0 else -1.0
                out = r_plus if sgn == 0 else r_minus
                if c < 3:
                    for g in range(n_gp):
                        step = sign * h * dN_ds[e, g, a]
                        for cc in range(3):
                            Nm[g, cc] = C_N[e, cc] * 0.5 * (G0s[e, g, cc] + G1b[g, cc]
                                                            + step * Rg1b[g, c, cc])
                            dxm[g, cc] = dxmb[g, cc]
                        dxm[g, c] += 0.5 * step
                    _forces_one(Rgmb, dxm, Nm, Mm, wj[e], dN_ds[e], N, f, mom)
                    for i in range(3):
                        for cc in range(3):
                            out[6 * i + cc] = f[i, cc]
                            out[6 * i + 3 + cc] = mom[i, cc]
                    continue
                xp[:, :] = x1[e]
                Rp[:, :, :] = R1[e]
                spin[0] = 0.0
                spin[1] = 0.0
                spin[2] = 0.0
                spin[c - 3] = sign * h
                _exp(spin, E)
                for i in range(3):
                    for j in range(3):
                        sacc = 0.0
                        for b in range(3):
                            sacc += E[i, b] * R1[e, a, b, j]
                        Rp[a, i, j] = sacc
                _averaged_forces_one(x0[e], R0[e], xp, Rp, G0s[e], K0s[e], C_N[e], C_M[e],
                                     N, dN_ds[e], Gamma0[e], K0[e], wj[e], work, out)
            for r in range(18):
                K[e, r, k] = (r_plus[r] - r_minus[r]) / (2.0 * h)
    return K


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
