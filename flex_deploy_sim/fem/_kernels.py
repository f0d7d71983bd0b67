"""Compiled (numba) versions of the beam element's hot kernels.

``strains`` and ``nodal_forces`` of ``flex_deploy_sim.fem.beam`` loop over elements and Gauss
points here, on scalars, with the same formulas as the vectorised numpy versions in
``beam`` (which stay the reference implementation: ``test_beam.py`` and ``test_kernels.py``
check that both agree to round-off); so do the two difference tangents, ``tangent``
(``beam.tangent``) and ``averaged_tangent`` (``dynamics.averaged_tangent``), which reuse
the unperturbed strains wherever a perturbation leaves them unchanged. Why: at the sizes
of this package the numpy versions spend most of their time in per-call overhead (about 20
array operations per call); compiled loops cut the element work of a step by about an order
of magnitude (docs/performance.md, "Performance").

Importing this module raises ImportError when numba is not installed; ``beam`` then keeps
the numpy path (as it does when ``FLEX_DEPLOY_SIM_NO_JIT=1`` is set).
"""

import math

import numpy as np

from flex_deploy_sim.jit.cache import njit

# The functions only compiled code calls take no Python-callable wrapper: compiling one (the
# unboxing of every argument) costs more than the function itself.
_internal_only = njit(cache=True, no_cpython_wrapper=True)

# The same thresholds as flex_deploy_sim.fem.rotations.
_SMALL = 1e-2
_SMALL_CUBIC = 0.1


@_internal_only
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


@_internal_only
def _exp(phi, out):
    """Write ``exp(skew(phi))`` into ``out`` (3, 3)."""
    a = math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    sinc, cosc, _ = _coefficients(a)
    _exp_with(phi, a, sinc, cosc, out)


@_internal_only
def _exp_with(phi, a, sinc, cosc, out):
    """Write ``exp(skew(phi))`` into ``out`` given |phi| = a and its two coefficients."""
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


@_internal_only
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
        n0 = (0.5 * (R[0, k] + R[k, 0]) - (cos_a if k == 0 else 0.0)) / (1.0 - cos_a)
        n1 = (0.5 * (R[1, k] + R[k, 1]) - (cos_a if k == 1 else 0.0)) / (1.0 - cos_a)
        n2 = (0.5 * (R[2, k] + R[k, 2]) - (cos_a if k == 2 else 0.0)) / (1.0 - cos_a)
        nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        sign = 1.0
        if n0 * v0 + n1 * v1 + n2 * v2 < 0.0:
            sign = -1.0
        out[0] = sign * a * n0 / nn
        out[1] = sign * a * n1 / nn
        out[2] = sign * a * n2 / nn


@_internal_only
def _relative_rotation(Rr, Ri, rel, out):
    """Write ``log(Rr^T Ri)`` into ``out`` (3,); ``rel`` (3, 3) is a work array."""
    for a in range(3):
        for c in range(3):
            s = 0.0
            for b in range(3):
                s += Rr[b, a] * Ri[b, c]
            rel[a, c] = s
    _log(rel, out)


@_internal_only
def _strains_one(Re, xe, N, dNe, G0e, K0e, Gam, Kap, Rgp, dx_out):
    """Strains of one element into the given (n_gp, ...) arrays (see ``strains``)."""
    psi_n = np.empty((3, 3))
    rel = np.empty((3, 3))
    tmp = np.empty(3)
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
    _strains_psi(Rr, psi_n, xe, N, dNe, G0e, K0e, Gam, Kap, Rgp, dx_out)


@_internal_only
def _strains_psi(Rr, psi_n, xe, N, dNe, G0e, K0e, Gam, Kap, Rgp, dx_out):
    """Strains of one element from its middle rotation ``Rr`` and ``psi_n = log(Rr^T R_i)``.

    ``psi_n`` (3 nodes, 3); outputs as ``_strains_one``. On scalars (``exp`` written out as
    in ``_exp``), no allocation: this runs 24 times per element in the tangents.
    """
    n_gp = N.shape[0]
    for g in range(n_gp):
        p0 = 0.0
        p1 = 0.0
        p2 = 0.0
        d0 = 0.0
        d1 = 0.0
        d2 = 0.0
        x0 = 0.0
        x1 = 0.0
        x2 = 0.0
        for i in range(3):
            p0 += N[g, i] * psi_n[i, 0]
            p1 += N[g, i] * psi_n[i, 1]
            p2 += N[g, i] * psi_n[i, 2]
            d0 += dNe[g, i] * psi_n[i, 0]
            d1 += dNe[g, i] * psi_n[i, 1]
            d2 += dNe[g, i] * psi_n[i, 2]
            x0 += dNe[g, i] * xe[i, 0]
            x1 += dNe[g, i] * xe[i, 1]
            x2 += dNe[g, i] * xe[i, 2]
        ang = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        sinc, cosc, sinc3 = _coefficients(ang)
        diag = 1.0 - cosc * ang * ang
        e00 = cosc * p0 * p0 + diag
        e11 = cosc * p1 * p1 + diag
        e22 = cosc * p2 * p2 + diag
        e01 = cosc * p0 * p1 - sinc * p2
        e02 = cosc * p0 * p2 + sinc * p1
        e10 = cosc * p1 * p0 + sinc * p2
        e12 = cosc * p1 * p2 - sinc * p0
        e20 = cosc * p2 * p0 - sinc * p1
        e21 = cosc * p2 * p1 + sinc * p0
        for a in range(3):
            r0 = Rr[a, 0]
            r1 = Rr[a, 1]
            r2 = Rr[a, 2]
            Rgp[g, a, 0] = r0 * e00 + r1 * e10 + r2 * e20
            Rgp[g, a, 1] = r0 * e01 + r1 * e11 + r2 * e21
            Rgp[g, a, 2] = r0 * e02 + r1 * e12 + r2 * e22
        # k = T(psi)^T psi' = psi' - cosc psi x psi' + sinc3 psi x (psi x psi')
        c0 = p1 * d2 - p2 * d1
        c1 = p2 * d0 - p0 * d2
        c2 = p0 * d1 - p1 * d0
        cc0 = p1 * c2 - p2 * c1
        cc1 = p2 * c0 - p0 * c2
        cc2 = p0 * c1 - p1 * c0
        Kap[g, 0] = d0 - cosc * c0 + sinc3 * cc0 - K0e[g, 0]
        Kap[g, 1] = d1 - cosc * c1 + sinc3 * cc1 - K0e[g, 1]
        Kap[g, 2] = d2 - cosc * c2 + sinc3 * cc2 - K0e[g, 2]
        for a in range(3):
            Gam[g, a] = (Rgp[g, 0, a] * x0 + Rgp[g, 1, a] * x1 + Rgp[g, 2, a] * x2
                         - G0e[g, a])
        dx_out[g, 0] = x0
        dx_out[g, 1] = x1
        dx_out[g, 2] = x2


@_internal_only
def _geometry_psi(Rr, psi_n, xe, N, dNe, Rgp, dx_out, E, psi):
    """Only ``R_gp`` and ``dx_ds`` of ``_strains_psi`` (what the midpoint geometry needs).

    ``E`` (3, 3) and ``psi`` (3,) are work arrays.
    """
    n_gp = N.shape[0]
    for g in range(n_gp):
        for c in range(3):
            psi[c] = 0.0
            dx_out[g, c] = 0.0
        for i in range(3):
            for c in range(3):
                psi[c] += N[g, i] * psi_n[i, c]
                dx_out[g, c] += dNe[g, i] * xe[i, c]
        _exp(psi, E)
        for a in range(3):
            for c in range(3):
                s = 0.0
                for b in range(3):
                    s += Rr[a, b] * E[b, c]
                Rgp[g, a, c] = s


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


@_internal_only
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


@_internal_only
def _midpoint_nodes(x0e, R0e, x1e, R1e, xm, Rm, rel, th, E):
    """Write the midpoint nodes of one element into ``xm``, ``Rm``.

    Positions averaged, each rotation halfway along its geodesic, ``R0 exp(log(R0^T R1)/2)``;
    ``rel``, ``th``, ``E`` are work arrays.
    """
    for i in range(3):
        for a in range(3):
            xm[i, a] = 0.5 * (x0e[i, a] + x1e[i, a])
        _midpoint_rotation(R0e[i], R1e[i], Rm[i], rel, th, E)


@_internal_only
def _midpoint_rotation(R0i, R1i, Rmi, rel, th, E):
    """Write ``R0i exp(log(R0i^T R1i) / 2)`` into ``Rmi``; ``rel``, ``th``, ``E`` work arrays."""
    _relative_rotation(R0i, R1i, rel, th)
    th[0] *= 0.5
    th[1] *= 0.5
    th[2] *= 0.5
    _exp(th, E)
    for a in range(3):
        for c in range(3):
            s = 0.0
            for b in range(3):
                s += R0i[a, b] * E[b, c]
            Rmi[a, c] = s


@_internal_only
def _spun(h, c, Re, a, E, spin, out):
    """Write ``exp(h e_c) Re[a]`` into ``out`` (node a turned by the spatial spin h e_c)."""
    spin[0] = 0.0
    spin[1] = 0.0
    spin[2] = 0.0
    spin[c] = h
    _exp(spin, E)
    for i in range(3):
        for j in range(3):
            s = 0.0
            for b in range(3):
                s += E[i, b] * Re[a, b, j]
            out[i, j] = s


@_internal_only
def _relative_row(Rr, Re, i, rel, tmp, psi, a):
    """Write ``log(Rr^T Re[i])`` into row ``a`` of ``psi``; ``rel``, ``tmp`` work arrays."""
    for p in range(3):
        for c in range(3):
            s = 0.0
            for b in range(3):
                s += Rr[b, p] * Re[i, b, c]
            rel[p, c] = s
    _log(rel, tmp)
    psi[a, 0] = tmp[0]
    psi[a, 1] = tmp[1]
    psi[a, 2] = tmp[2]


@_internal_only
def _perturbed_psi(Re, a, Ra, psi_b, rel, tmp, Rr, psi):
    """Middle rotation ``Rr`` and ``psi`` of an element whose node ``a`` turned to ``Ra``.

    ``Re`` (3, 3, 3): the nodes, ``psi_b``: their ``log(R_1^T R_i)``. A non-middle node
    changes only its own relative rotation (one log); a turned middle node all three.
    ``rel`` (3, 3), ``tmp`` (3,) work arrays.
    """
    if a == 1:
        for p in range(3):
            for c in range(3):
                Rr[p, c] = Ra[p, c]
        for i in range(3):
            if i == 1:
                _relative_row(Rr, Rr.reshape((1, 3, 3)), np.int64(0), rel, tmp, psi,
                              np.int64(1))
            else:
                _relative_row(Rr, Re, i, rel, tmp, psi, i)
    else:
        for p in range(3):
            for c in range(3):
                Rr[p, c] = Re[1, p, c]
                psi[p, c] = psi_b[p, c]
        _relative_row(Rr, Ra.reshape((1, 3, 3)), np.int64(0), rel, tmp, psi, a)


@_internal_only
def _stack(f, mom, out, k):
    """Write ``f``, ``mom`` (3, 3) as ``[f_1, m_1, f_2, m_2, f_3, m_3]`` into ``out[k]``."""
    for i in range(3):
        for c in range(3):
            out[k, 6 * i + c] = f[i, c]
            out[k, 6 * i + 3 + c] = mom[i, c]


@njit(cache=True)
def tangent(x, R, C_N, C_M, N, dN_ds, Gamma0, K0, wj, hx, hth):
    """Return the central-difference element tangents, (n_el, 18, 18), of the internal forces.

    The same differences as ``beam.tangent_numpy``: dof k of node a perturbed by +-h
    (translation ``x_a + h e_c`` with ``h = hx[e]``, rotation ``exp(hth e_c) R_a``), column
    k = (r+ - r-) / (2 h), r = [f_1, m_1, f_2, m_2, f_3, m_3] with ``N = C_N Gamma``,
    ``M = C_M K``. x: (n_el, 3, 3); R: (n_el, 3, 3, 3); C_N, C_M: (n_el, 3); wj: (n_el,
    n_gp) Gauss weight times Jacobian; N, dN_ds, Gamma0, K0 as in ``strains``.
    Shortcuts (the same differences, not an approximation): moving a node leaves every
    rotation, so R_gp and K, unchanged and shifts x' by ``h N_a'`` (so Gamma by
    ``h N_a' R^T e_c``); turning a non-middle node changes only its own relative rotation.
    """
    n_el = x.shape[0]
    n_gp = N.shape[0]
    K = np.empty((n_el, 18, 18))
    Gb = np.empty((n_gp, 3))
    Kb = np.empty((n_gp, 3))
    Mb = np.empty((n_gp, 3))
    Rgb = np.empty((n_gp, 3, 3))
    dxb = np.empty((n_gp, 3))
    Gam = np.empty((n_gp, 3))
    Kap = np.empty((n_gp, 3))
    Rgp = np.empty((n_gp, 3, 3))
    dx = np.empty((n_gp, 3))
    Nm = np.empty((n_gp, 3))
    Mm = np.empty((n_gp, 3))
    psi_b = np.empty((3, 3))
    psi = np.empty((3, 3))
    rel = np.empty((3, 3))
    tmp = np.empty(3)
    E = np.empty((3, 3))
    Ra = np.empty((3, 3))
    Rr = np.empty((3, 3))
    spin = np.empty(3)
    f = np.empty((3, 3))
    mom = np.empty((3, 3))
    r = np.empty((2, 18))
    for e in range(n_el):
        xe = x[e]
        Re = R[e]
        dNe = dN_ds[e]
        G0e = Gamma0[e]
        K0e = K0[e]
        wje = wj[e]
        for p in range(3):
            for c in range(3):
                Rr[p, c] = Re[1, p, c]
        for i in range(3):
            _relative_row(Rr, Re, i, rel, tmp, psi_b, i)
        _strains_psi(Rr, psi_b, xe, N, dNe, G0e, K0e, Gb, Kb, Rgb, dxb)
        for g in range(n_gp):
            for c in range(3):
                Mb[g, c] = C_M[e, c] * Kb[g, c]
        for k in range(18):
            a = k // 6
            c = k % 6
            h = hx[e] if c < 3 else hth
            for sgn in range(2):
                sign = 1.0 if sgn == 0 else -1.0
                if c < 3:
                    for g in range(n_gp):
                        step = sign * h * dNe[g, a]
                        for cc in range(3):
                            Nm[g, cc] = C_N[e, cc] * (Gb[g, cc] + step * Rgb[g, c, cc])
                            dx[g, cc] = dxb[g, cc]
                        dx[g, c] += step
                    _forces_one(Rgb, dx, Nm, Mb, wje, dNe, N, f, mom)
                else:
                    _spun(sign * h, c - 3, Re, a, E, spin, Ra)
                    _perturbed_psi(Re, a, Ra, psi_b, rel, tmp, Rr, psi)
                    _strains_psi(Rr, psi, xe, N, dNe, G0e, K0e, Gam, Kap, Rgp, dx)
                    for g in range(n_gp):
                        for cc in range(3):
                            Nm[g, cc] = C_N[e, cc] * Gam[g, cc]
                            Mm[g, cc] = C_M[e, cc] * Kap[g, cc]
                    _forces_one(Rgp, dx, Nm, Mm, wje, dNe, N, f, mom)
                _stack(f, mom, r, sgn)
            for row in range(18):
                K[e, row, k] = (r[0, row] - r[1, row]) / (2.0 * h)
    return K


@njit(cache=True)
def averaged_tangent(x0, R0, x1, R1, G0s, K0s, C_N, C_M, N, dN_ds, Gamma0, K0, wj, hx, hth):
    """Return the central-difference tangent (n_el, 18, 18) of the midpoint forces.

    The same differences as ``dynamics.averaged_tangent`` (numpy): dof k of node a perturbed
    by +-h (translation ``hx[e]``, spatial spin ``hth``), column k = (r+ - r-) / (2 h).
    """
    n_el = x0.shape[0]
    n_gp = N.shape[0]
    K = np.empty((n_el, 18, 18))
    r = np.empty((2, 18))
    spin = np.empty(3)
    E = np.empty((3, 3))
    # Unperturbed end and midpoint geometry of an element, reused by the perturbed columns:
    # moving a node leaves every rotation (and so psi, R_gp and K) unchanged, and changes x'
    # linearly, so only Gamma_n+1 and the midpoint x' need updating there; turning a
    # non-middle node a changes only its own end relative rotation psi_a, its own midpoint
    # rotation and that one's relative rotation (one log, one log-exp and one log instead of
    # three each).
    psi1b = np.empty((3, 3))
    G1b = np.empty((n_gp, 3))
    K1b = np.empty((n_gp, 3))
    M1b = np.empty((n_gp, 3))
    Rg1b = np.empty((n_gp, 3, 3))
    dx1b = np.empty((n_gp, 3))
    psimb = np.empty((3, 3))
    Rgmb = np.empty((n_gp, 3, 3))
    dxmb = np.empty((n_gp, 3))
    xmb = np.empty((3, 3))
    Rmb = np.empty((3, 3, 3))
    # Perturbed ones.
    psi1 = np.empty((3, 3))
    Gam1 = np.empty((n_gp, 3))
    Kap1 = np.empty((n_gp, 3))
    Rgp1 = np.empty((n_gp, 3, 3))
    dx1 = np.empty((n_gp, 3))
    psim = np.empty((3, 3))
    Rm = np.empty((3, 3, 3))
    Rma = np.empty((3, 3))
    Rgpm = np.empty((n_gp, 3, 3))
    Ra = np.empty((3, 3))
    Rr = np.empty((3, 3))
    rel = np.empty((3, 3))
    th = np.empty(3)
    Nm = np.empty((n_gp, 3))
    Mm = np.empty((n_gp, 3))
    dxm = np.empty((n_gp, 3))
    f = np.empty((3, 3))
    mom = np.empty((3, 3))
    for e in range(n_el):
        x1e = x1[e]
        R0e = R0[e]
        R1e = R1[e]
        dNe = dN_ds[e]
        G0e = Gamma0[e]
        K0e = K0[e]
        wje = wj[e]
        G0se = G0s[e]
        K0se = K0s[e]
        for p in range(3):
            for c in range(3):
                Rr[p, c] = R1e[1, p, c]
        for i in range(3):
            _relative_row(Rr, R1e, i, rel, th, psi1b, i)
        _strains_psi(Rr, psi1b, x1e, N, dNe, G0e, K0e, G1b, K1b, Rg1b, dx1b)
        _midpoint_nodes(x0[e], R0e, x1e, R1e, xmb, Rmb, rel, th, E)
        for p in range(3):
            for c in range(3):
                Rr[p, c] = Rmb[1, p, c]
        for i in range(3):
            _relative_row(Rr, Rmb, i, rel, th, psimb, i)
        _geometry_psi(Rr, psimb, xmb, N, dNe, Rgmb, dxmb, E, th)
        for g in range(n_gp):
            for c in range(3):
                M1b[g, c] = C_M[e, c] * 0.5 * (K0se[g, c] + K1b[g, c])
        for k in range(18):
            a = k // 6
            c = k % 6
            h = hx[e] if c < 3 else hth
            for sgn in range(2):
                sign = 1.0 if sgn == 0 else -1.0
                if c < 3:
                    for g in range(n_gp):
                        step = sign * h * dNe[g, a]
                        for cc in range(3):
                            Nm[g, cc] = C_N[e, cc] * 0.5 * (G0se[g, cc] + G1b[g, cc]
                                                            + step * Rg1b[g, c, cc])
                            dxm[g, cc] = dxmb[g, cc]
                        dxm[g, c] += 0.5 * step
                    _forces_one(Rgmb, dxm, Nm, M1b, wje, dNe, N, f, mom)
                    _stack(f, mom, r, sgn)
                    continue
                _spun(sign * h, c - 3, R1e, a, E, spin, Ra)
                # End strains.
                _perturbed_psi(R1e, a, Ra, psi1b, rel, th, Rr, psi1)
                _strains_psi(Rr, psi1, x1e, N, dNe, G0e, K0e, Gam1, Kap1, Rgp1, dx1)
                # Midpoint geometry: only node a's midpoint rotation moves.
                _midpoint_rotation(R0e[a], Ra, Rma, rel, th, E)
                for i in range(3):
                    for p in range(3):
                        for cc in range(3):
                            Rm[i, p, cc] = Rma[p, cc] if i == a else Rmb[i, p, cc]
                _perturbed_psi(Rm, a, Rma, psimb, rel, th, Rr, psim)
                _geometry_psi(Rr, psim, xmb, N, dNe, Rgpm, dxm, E, th)
                for g in range(n_gp):
                    for cc in range(3):
                        Nm[g, cc] = C_N[e, cc] * 0.5 * (G0se[g, cc] + Gam1[g, cc])
                        Mm[g, cc] = C_M[e, cc] * 0.5 * (K0se[g, cc] + Kap1[g, cc])
                _forces_one(Rgpm, dxm, Nm, Mm, wje, dNe, N, f, mom)
                _stack(f, mom, r, sgn)
            for row in range(18):
                K[e, row, k] = (r[0, row] - r[1, row]) / (2.0 * h)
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


@_internal_only
def _closed_form_one(Rm, R1, dxm, dx1, nm, mm, C_Ne, C_Me, wje, dNe, N, half, spin, Ke,
                     Kmid):
    """Write the closed-form element tangent (18, 18) into ``Ke`` (``closed_form_blocks``).

    Per Gauss point: ``Rm``, ``dxm``, ``nm``, ``mm`` the rotation, x' and spatial stress
    resultants of the geometry the forces act through; ``R1``, ``dx1`` the rotation and x'
    of the state whose strains give the stress; ``half`` the factor of the strain change
    (1 plain, 0.5 for the midpoint forces). ``spin`` (3, 3, 3): per node, the spin of the
    force geometry per unit end spin, divided by ``half`` (the identity for the plain
    forces); ``Kmid`` (18, 3, 3) a work array for the columns it multiplies.
    """
    n_gp = N.shape[0]
    cN = np.empty((3, 3))
    cM = np.empty((3, 3))
    A = np.empty((3, 3))
    B = np.empty((3, 3))
    D = np.empty((3, 3))
    Dm = np.empty((3, 3))
    for i in range(18):
        for j in range(18):
            Ke[i, j] = 0.0
        for j in range(3):
            for k in range(3):
                Kmid[i, j, k] = 0.0
    for g in range(n_gp):
        for a in range(3):
            for b in range(3):
                sn = 0.0
                sm = 0.0
                for c in range(3):
                    sn += Rm[g, a, c] * C_Ne[c] * R1[g, b, c]
                    sm += Rm[g, a, c] * C_Me[c] * R1[g, b, c]
                cN[a, b] = half * sn
                cM[a, b] = half * sm
        d0, d1, d2 = dx1[g, 0], dx1[g, 1], dx1[g, 2]
        e0, e1, e2 = dxm[g, 0], dxm[g, 1], dxm[g, 2]
        n0, n1, n2 = half * nm[g, 0], half * nm[g, 1], half * nm[g, 2]
        m0, m1, m2 = half * mm[g, 0], half * mm[g, 1], half * mm[g, 2]
        # End spin: A = cN skew(x1') (force), D = -skew(xm') A (its moment). The spin of
        # the force geometry: -skew(n) (force) and skew(xm') skew(n) (its moment).
        # B = skew(n) - skew(xm') cN: the moment per stretch.
        for a in range(3):
            c0, c1, c2 = cN[a, 0], cN[a, 1], cN[a, 2]
            A[a, 0] = c1 * d2 - c2 * d1
            A[a, 1] = c2 * d0 - c0 * d2
            A[a, 2] = c0 * d1 - c1 * d0
        for b in range(3):
            c0, c1, c2 = cN[0, b], cN[1, b], cN[2, b]
            B[0, b] = -(e1 * c2 - e2 * c1)
            B[1, b] = -(e2 * c0 - e0 * c2)
            B[2, b] = -(e0 * c1 - e1 * c0)
            a0, a1, a2 = A[0, b], A[1, b], A[2, b]
            D[0, b] = -(e1 * a2 - e2 * a1)
            D[1, b] = -(e2 * a0 - e0 * a2)
            D[2, b] = -(e0 * a1 - e1 * a0)
        B[0, 1] -= n2
        B[0, 2] += n1
        B[1, 0] += n2
        B[1, 2] -= n0
        B[2, 0] -= n1
        B[2, 1] += n0
        # skew(xm') skew(n) = n xm'^T - (xm'.n) I
        en = e0 * n0 + e1 * n1 + e2 * n2
        Dm[0, 0], Dm[0, 1], Dm[0, 2] = n0 * e0 - en, n0 * e1, n0 * e2
        Dm[1, 0], Dm[1, 1], Dm[1, 2] = n1 * e0, n1 * e1 - en, n1 * e2
        Dm[2, 0], Dm[2, 1], Dm[2, 2] = n2 * e0, n2 * e1, n2 * e2 - en
        w = wje[g]
        for i in range(3):
            for j in range(3):
                wa = w * dNe[g, i] * dNe[g, j]
                wb = w * dNe[g, i] * N[g, j]
                wc = w * N[g, i] * dNe[g, j]
                wd = w * N[g, i] * N[g, j]
                r = 6 * i
                s = 6 * j
                for p in range(3):
                    for q in range(3):
                        Ke[r + p, s + q] += wa * cN[p, q]
                        Ke[r + p, s + 3 + q] += wb * A[p, q]
                        Ke[r + 3 + p, s + q] += wc * B[p, q]
                        Ke[r + 3 + p, s + 3 + q] += wa * cM[p, q] + wd * D[p, q]
                        Kmid[r + 3 + p, j, q] += wd * Dm[p, q]
                # -N_i' N_j skew(n) on the force rows, -N_i' N_j skew(m) on the moment rows.
                Kmid[r, j, 1] += wb * n2
                Kmid[r, j, 2] -= wb * n1
                Kmid[r + 1, j, 0] -= wb * n2
                Kmid[r + 1, j, 2] += wb * n0
                Kmid[r + 2, j, 0] += wb * n1
                Kmid[r + 2, j, 1] -= wb * n0
                Kmid[r + 3, j, 1] += wb * m2
                Kmid[r + 3, j, 2] -= wb * m1
                Kmid[r + 4, j, 0] -= wb * m2
                Kmid[r + 4, j, 2] += wb * m0
                Kmid[r + 5, j, 0] += wb * m1
                Kmid[r + 5, j, 1] -= wb * m0
    for i in range(18):
        for j in range(3):
            for q in range(3):
                Ke[i, 6 * j + 3 + q] += (Kmid[i, j, 0] * spin[j, 0, q]
                                         + Kmid[i, j, 1] * spin[j, 1, q]
                                         + Kmid[i, j, 2] * spin[j, 2, q])


@_internal_only
def _midpoint_spin(R0i, R1i, Rmi, out, rel, phi):
    """Write twice the spin of ``Rmi = R0 exp(log(R0^T R1)/2)`` per unit spin of ``R1i``.

    ``rel`` (3, 3), ``phi`` (3,) work arrays; see ``_midpoint_spin_of``.
    """
    _relative_rotation(R0i, R1i, rel, phi)
    _midpoint_spin_of(phi, R0i, Rmi, out, rel)


@_internal_only
def _midpoint_spin_of(phi, R0i, Rmi, out, rel):
    """Write twice the spin of the midpoint ``Rmi = R0 exp(phi/2)`` per unit spin of R1.

    ``phi = log(R0^T R1)``. A spatial spin ``eps`` of R1 changes phi by ``J_l^-1(phi) R0^T
    eps`` and turns the midpoint by ``Rm J_r(phi/2) dphi / 2``: ``out = Rm J_r(phi/2)
    J_l^-1(phi) R0^T`` (``I + O(|phi|^2)``); ``rel`` (3, 3) is a work array.
    """
    a = math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    _, cosc, sinc3 = _coefficients(0.5 * a)
    a2 = a * a
    if a < _SMALL_CUBIC:
        c2 = 1.0 / 12.0 + a2 / 720.0 + a2 * a2 / 30240.0
    else:
        c2 = (1.0 - 0.5 * a * math.sin(a) / (1.0 - math.cos(a))) / a2
    # J_r(phi/2) = I + p1 S + p2 S^2 and J_l^-1(phi) = I - S/2 + c2 S^2 with S = skew(phi);
    # their product is I + k1 S + k2 S^2, as S^3 = -a^2 S and S^4 = -a^2 S^2.
    p1 = -0.5 * cosc
    p2 = 0.25 * sinc3
    k1 = p1 - 0.5 - a2 * (p1 * c2 - 0.5 * p2)
    k2 = p2 + c2 - 0.5 * p1 - a2 * p2 * c2
    for i in range(3):
        for j in range(3):
            rel[i, j] = k2 * phi[i] * phi[j]
        rel[i, i] += 1.0 - k2 * a2
    rel[0, 1] -= k1 * phi[2]
    rel[0, 2] += k1 * phi[1]
    rel[1, 0] += k1 * phi[2]
    rel[1, 2] -= k1 * phi[0]
    rel[2, 0] -= k1 * phi[1]
    rel[2, 1] += k1 * phi[0]
    for i in range(3):
        r0 = Rmi[i, 0] * rel[0, 0] + Rmi[i, 1] * rel[1, 0] + Rmi[i, 2] * rel[2, 0]
        r1 = Rmi[i, 0] * rel[0, 1] + Rmi[i, 1] * rel[1, 1] + Rmi[i, 2] * rel[2, 1]
        r2 = Rmi[i, 0] * rel[0, 2] + Rmi[i, 1] * rel[1, 2] + Rmi[i, 2] * rel[2, 2]
        for j in range(3):
            out[i, j] = r0 * R0i[j, 0] + r1 * R0i[j, 1] + r2 * R0i[j, 2]


@_internal_only
def _resultants(Rg, C_Ne, C_Me, G, Kp, G_other, K_other, nm, mm):
    """Spatial ``n = Rg C_N Gamma``, ``m = Rg C_M K`` into ``nm``, ``mm`` (n_gp, 3).

    With ``G_other``, ``K_other`` of the shape of ``G`` (not size 0) the strains are the
    averages ``(G + G_other) / 2``, ``(K + K_other) / 2`` (the midpoint forces).
    """
    avg = G_other.shape[0] > 0
    for g in range(G.shape[0]):
        for a in range(3):
            sn = 0.0
            sm = 0.0
            for c in range(3):
                gc = 0.5 * (G[g, c] + G_other[g, c]) if avg else G[g, c]
                kc = 0.5 * (Kp[g, c] + K_other[g, c]) if avg else Kp[g, c]
                sn += Rg[g, a, c] * C_Ne[c] * gc
                sm += Rg[g, a, c] * C_Me[c] * kc
            nm[g, a] = sn
            mm[g, a] = sm


@_internal_only
def closed_form_from_geometry(Rgm, dxm, Rg1, dx1, Gam1, Kap1, G0s, K0s, spin, elements, C_N,
                              C_M, N, dN_ds, wj, half, K):
    """Write the closed-form element tangents into ``K`` (n_el, 18, 18) from Gauss points.

    ``Rgm``, ``dxm`` (n_el, n_gp, ...): the force geometry; ``Rg1``, ``dx1``, ``Gam1``,
    ``Kap1``: the end state's rotation, x' and strains; ``G0s``, ``K0s`` the start strains,
    averaged with the end's when ``half`` is 0.5 (the midpoint forces); ``spin`` (P, 3, 3)
    per node the force geometry's spin per unit end spin divided by ``half``, gathered
    with ``elements`` (n_el, 3).
    """
    n_gp = N.shape[0]
    nm = np.empty((n_gp, 3))
    mm = np.empty((n_gp, 3))
    Kmid = np.empty((18, 3, 3))
    spin_e = np.empty((3, 3, 3))
    none = np.empty((0, 3))
    for e in range(elements.shape[0]):
        for i in range(3):
            s = spin[elements[e, i]]
            # Element by element: a slice assignment would compile numba's broadcasting
            # checks and their string-formatted errors.
            for a in range(3):
                for b in range(3):
                    spin_e[i, a, b] = s[a, b]
        if half == 1.0:
            _resultants(Rgm[e], C_N[e], C_M[e], Gam1[e], Kap1[e], none, none, nm, mm)
        else:
            _resultants(Rgm[e], C_N[e], C_M[e], Gam1[e], Kap1[e], G0s[e], K0s[e], nm, mm)
        _closed_form_one(Rgm[e], Rg1[e], dxm[e], dx1[e], nm, mm, C_N[e], C_M[e], wj[e],
                         dN_ds[e], N, half, spin_e, K[e], Kmid)


@njit(cache=True)
def closed_form_tangent(x, R, C_N, C_M, N, dN_ds, Gamma0, K0, wj):
    """Return the closed-form element tangents (n_el, 18, 18) of the internal forces.

    The linearisation of ``f_a = int N_a' n``, ``m_a = int (N_a' m - N_a x' x n)`` with
    the interpolated spin ``delta theta(s) = sum N_a delta theta_a`` (module docstring of
    ``beam``): material part ``c = R C R^T`` plus the geometric stiffness of the stress
    resultants (Simo & Vu-Quoc 1986, section 5, in the spatial form). The forces' rotation
    field is Crisfield-Jelenic's, whose exact variation ``tangent`` (the difference
    tangent) includes: the two agree to round-off on elements without relative rotation,
    and elsewhere differ by an error falling with the element length squared
    (``beam.closed_form_tangent``). Arguments as ``tangent`` without the steps.
    """
    n_el = x.shape[0]
    Gam, Kap, Rg, dx = strains(R, x, N, dN_ds, Gamma0, K0)
    spin = np.zeros((3 * n_el, 3, 3))
    for p in range(3 * n_el):
        for c in range(3):
            spin[p, c, c] = 1.0
    elements = np.arange(3 * n_el).reshape(n_el, 3)
    K = np.empty((n_el, 18, 18))
    closed_form_from_geometry(Rg, dx, Rg, dx, Gam, Kap, Gam, Kap, spin, elements, C_N, C_M,
                              N, dN_ds, wj, 1.0, K)
    return K


@njit(cache=True)
def closed_form_averaged_tangent(x0, R0, x1, R1, G0s, K0s, C_N, C_M, N, dN_ds, Gamma0, K0,
                                 wj):
    """Return the closed-form tangents (n_el, 18, 18) of the midpoint internal forces.

    The forces act through the midpoint geometry with the average of the start strains
    ``G0s``, ``K0s`` and the end strains; their derivative with respect to the end state,
    as ``closed_form_tangent``, with the strain change halved and the midpoint geometry
    turning with the end's spin as the geodesic midpoint does (``_midpoint_spin``).
    Arguments as ``averaged_tangent``.
    """
    n_el = x0.shape[0]
    n_gp = N.shape[0]
    Gam, Kap, Rg1, dx1 = strains(R1, x1, N, dN_ds, Gamma0, K0)
    Rgm = np.empty((n_el, n_gp, 3, 3))
    dxm = np.empty((n_el, n_gp, 3))
    xm = np.empty((3, 3))
    Rm = np.empty((3, 3, 3))
    psi = np.empty((3, 3))
    rel = np.empty((3, 3))
    th = np.empty(3)
    E = np.empty((3, 3))
    spin = np.empty((3 * n_el, 3, 3))
    for e in range(n_el):
        _midpoint_nodes(x0[e], R0[e], x1[e], R1[e], xm, Rm, rel, th, E)
        for i in range(3):
            _relative_row(Rm[1], Rm, i, rel, th, psi, i)
            _midpoint_spin(R0[e, i], R1[e, i], Rm[i], spin[3 * e + i], rel, th)
        _geometry_psi(Rm[1], psi, xm, N, dN_ds[e], Rgm[e], dxm[e], E, th)
    elements = np.arange(3 * n_el).reshape(n_el, 3)
    K = np.empty((n_el, 18, 18))
    closed_form_from_geometry(Rgm, dxm, Rg1, dx1, Gam, Kap, G0s, K0s, spin, elements, C_N,
                              C_M, N, dN_ds, wj, 0.5, K)
    return K


@njit(cache=True)
def quat_many(R):
    """Return the quaternions ``[x, y, z, w]`` (n, 4) of ``R`` (n, 3, 3), as ``quat_from_dcm``.

    Shepperd's method with the same candidate order and ties (the first largest) as the
    numpy version in ``rotations``.
    """
    n = R.shape[0]
    out = np.empty((n, 4))
    cand = np.empty(4)
    row = np.empty(4)
    for m in range(n):
        Rm = R[m]
        tr = Rm[0, 0] + Rm[1, 1] + Rm[2, 2]
        cand[0] = 1.0 + 2.0 * Rm[0, 0] - tr
        cand[1] = 1.0 + 2.0 * Rm[1, 1] - tr
        cand[2] = 1.0 + 2.0 * Rm[2, 2] - tr
        cand[3] = 1.0 + tr
        k = 0
        for j in range(1, 4):
            if cand[j] > cand[k]:
                k = j
        s01 = Rm[0, 1] + Rm[1, 0]
        s02 = Rm[0, 2] + Rm[2, 0]
        s12 = Rm[1, 2] + Rm[2, 1]
        d21 = Rm[2, 1] - Rm[1, 2]
        d02 = Rm[0, 2] - Rm[2, 0]
        d10 = Rm[1, 0] - Rm[0, 1]
        if k == 0:
            row[0], row[1], row[2], row[3] = cand[0], s01, s02, d21
        elif k == 1:
            row[0], row[1], row[2], row[3] = s01, cand[1], s12, d02
        elif k == 2:
            row[0], row[1], row[2], row[3] = s02, s12, cand[2], d10
        else:
            row[0], row[1], row[2], row[3] = d21, d02, d10, cand[3]
        nrm = math.sqrt(row[0] * row[0] + row[1] * row[1] + row[2] * row[2] + row[3] * row[3])
        sign = -1.0 if row[3] / nrm < 0.0 else 1.0
        for j in range(4):
            out[m, j] = sign * row[j] / nrm
    return out
