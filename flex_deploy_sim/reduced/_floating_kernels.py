"""Kernels of the floating-frame reduced model (``reduced.floating``): one step, plain loops.

Self-contained on purpose: the functions here call only each other and numpy, so numba's
per-file cache (keyed by this file alone) stays valid. They are compiled with
``jit.cache.njit(cache=True)`` when ``flex_deploy_sim.jit.enabled``, else they run as plain
Python (slow, the same arithmetic). Written with scalar loops and few temporaries: on 3 x 3
blocks numba's BLAS calls and small allocations cost more than the arithmetic.

Symbols (``floating``'s docstring has the formulation): ``m`` modal coordinates ``q``
[kg^0.5 m], the polynomial basis ``b(q) = [1, q_1..q_m, q_k q_l (k <= l)]`` of size ``nb_``
(pairs ``pk, pl``), ``w`` the hub's angular velocity in B [rad/s]. Invariants
``inv = (J0, Mtt, Cv, Jv, Mb, Kb, Kg, I0inv, kb, ks, qw, tr)``; geometry ``geo = (U, V,
Q0)``
(node rows of ``u = U b``, ``psi = V bs``, reference section rotations in B). The section
rotations, the strains and the elastic energy use the longer basis ``bs(q) = [b(q),
q_i q_j q_k]``; ``kb`` and ``ks`` = ``(pk, pl, ui, uj, uk)`` index the pairs and triples of
``b`` and ``bs``. Loads
``(node, frame, force, moment)`` with ``node`` the physical node (the hub is 0) and ``frame``
0 N, 1 B, 2 S.
"""

import numpy as np

from flex_deploy_sim import jit


if jit.enabled:
    from flex_deploy_sim.jit.cache import njit as _njit
    _compile = _njit(cache=True)
    # The functions only the compiled ones call: without a Python-callable wrapper, whose
    # compilation (the unboxing of every argument) costs more than the function itself.
    _internal = _njit(cache=True, no_cpython_wrapper=True)
else:
    def _compile(fn):
        """Leave ``fn`` plain Python (numba disabled)."""
        return fn
    _internal = _compile


@_internal
def exp3(v, out):
    """Write Rodrigues' ``exp(skew(v))`` of a rotation vector (3,) into ``out`` (3, 3)."""
    th2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    if th2 < 1e-12:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
    else:
        th = np.sqrt(th2)
        a = np.sin(th) / th
        b = (1.0 - np.cos(th)) / th2
    out[0, 0] = 1.0 - b * (v[1] * v[1] + v[2] * v[2])
    out[1, 1] = 1.0 - b * (v[0] * v[0] + v[2] * v[2])
    out[2, 2] = 1.0 - b * (v[0] * v[0] + v[1] * v[1])
    out[0, 1] = -a * v[2] + b * v[0] * v[1]
    out[1, 0] = a * v[2] + b * v[0] * v[1]
    out[0, 2] = a * v[1] + b * v[0] * v[2]
    out[2, 0] = -a * v[1] + b * v[0] * v[2]
    out[1, 2] = -a * v[0] + b * v[1] * v[2]
    out[2, 1] = a * v[0] + b * v[1] * v[2]


@_internal
def mul33(A, B, out):
    """Write ``A B`` of (3, 3) matrices into ``out``."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@_internal
def _copy_into(src, dst):
    """Write the (n, n) ``src`` into ``dst`` element by element (see ``accelerations``)."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@_internal
def basis(q, kb, out):
    """Write ``b(q) = [1, q, q_k q_l, q_i q_j q_k]`` into ``out`` (nb_,)."""
    pk, pl, ui, uj, uk = kb
    m = q.size
    out[0] = 1.0
    for k in range(m):
        out[1 + k] = q[k]
    for p in range(pk.size):
        out[1 + m + p] = q[pk[p]] * q[pl[p]]
    n0 = 1 + m + pk.size
    for t in range(ui.size):
        out[n0 + t] = q[ui[t]] * q[uj[t]] * q[uk[t]]


@_internal
def basis_rate(q, qd, kb, out):
    """Write ``D(q) qd`` (the rate of ``b`` at the rates ``qd``) into ``out``."""
    pk, pl, ui, uj, uk = kb
    m = q.size
    out[0] = 0.0
    for k in range(m):
        out[1 + k] = qd[k]
    for p in range(pk.size):
        out[1 + m + p] = q[pk[p]] * qd[pl[p]] + qd[pk[p]] * q[pl[p]]
    n0 = 1 + m + pk.size
    for t in range(ui.size):
        i, j, k = ui[t], uj[t], uk[t]
        out[n0 + t] = qd[i] * q[j] * q[k] + q[i] * qd[j] * q[k] + q[i] * q[j] * qd[k]


@_internal
def basis_curvature(q, qd, kb, out):
    """Add ``(dD(q)/dt) qd`` (the rate terms of ``b``'s second derivative) to ``out``."""
    pk, pl, ui, uj, uk = kb
    m = q.size
    for p in range(pk.size):
        out[1 + m + p] += 2.0 * qd[pk[p]] * qd[pl[p]]
    n0 = 1 + m + pk.size
    for t in range(ui.size):
        i, j, k = ui[t], uj[t], uk[t]
        out[n0 + t] += 2.0 * (qd[i] * qd[j] * q[k] + qd[i] * q[j] * qd[k]
                              + q[i] * qd[j] * qd[k])


@_internal
def basis_transpose(q, y, kb, out):
    """Write ``D(q)^T y`` (m,) into ``out``."""
    pk, pl, ui, uj, uk = kb
    m = q.size
    for j in range(m):
        out[j] = y[1 + j]
    for p in range(pk.size):
        yp = y[1 + m + p]
        out[pk[p]] += yp * q[pl[p]]
        out[pl[p]] += yp * q[pk[p]]
    n0 = 1 + m + pk.size
    for t in range(ui.size):
        yt = y[n0 + t]
        i, j, k = ui[t], uj[t], uk[t]
        out[i] += yt * q[j] * q[k]
        out[j] += yt * q[i] * q[k]
        out[k] += yt * q[i] * q[j]


@_internal
def rate_transpose(q, qd, y, kb, out):
    """Add ``(d(D(q) qd)/dq)^T y`` (m,) to ``out``."""
    pk, pl, ui, uj, uk = kb
    m = q.size
    for p in range(pk.size):
        yp = y[1 + m + p]
        out[pk[p]] += yp * qd[pl[p]]
        out[pl[p]] += yp * qd[pk[p]]
    n0 = 1 + m + pk.size
    for t in range(ui.size):
        yt = y[n0 + t]
        i, j, k = ui[t], uj[t], uk[t]
        out[i] += yt * (qd[j] * q[k] + q[j] * qd[k])
        out[j] += yt * (qd[i] * q[k] + q[i] * qd[k])
        out[k] += yt * (qd[i] * q[j] + q[i] * qd[j])


@_compile
def kinetic(q, w, qd, inv, grad, h, p, dtdq):
    """Write the momenta and, when ``grad``, ``dT/dq`` of the kinetic energy.

    The compiled callers pass ``grad`` as ``np.bool_``: numba compiles a function once per
    literal argument (``False`` or ``True`` written in the call), not once per type.

    ``h = dT/dw`` (3,) [kg m^2/s] about the hub centre in B, ``p = dT/dqd`` (m,)
    [kg^0.5 m/s], ``dtdq`` (m,). ``T = 1/2 w.I w + w.(sum b_a bd_b Cv_ab + sum bd_b Jv_b)
    + 1/2 bd.Mb bd`` with ``I = J0 + tr(Sig) I3 - Sig``, ``Sig = sum b_a b_b Mtt_ab``.
    """
    J0, Mtt, Cv, Jv, Mb, Kb, Kg, I0inv, kb, ks, qw, tr = inv
    nbb = Mb.shape[0]
    b = np.empty(nbb)
    bd = np.empty(nbb)
    basis(q, kb, b)
    basis_rate(q, qd, kb, bd)
    Y = np.zeros((nbb, 3, 3))
    Sig = np.zeros((3, 3))
    for a in range(nbb):
        for c in range(nbb):
            bc = b[c]
            if bc == 0.0:
                continue
            for i in range(3):
                for j in range(3):
                    Y[a, i, j] += bc * Mtt[a, c, i, j]
        for i in range(3):
            for j in range(3):
                Sig[i, j] += b[a] * Y[a, i, j]
    tr = Sig[0, 0] + Sig[1, 1] + Sig[2, 2]
    for i in range(3):
        h[i] = (J0[i, 0] - Sig[i, 0]) * w[0] + (J0[i, 1] - Sig[i, 1]) * w[1] \
            + (J0[i, 2] - Sig[i, 2]) * w[2] + tr * w[i]
    gbd = np.empty(nbb)
    for c in range(nbb):
        # cb = sum_a b_a Cv[a, c] + Jv[c]; gbd_c = w.cb + (Mb bd)_c; h += bd_c cb
        c0 = Jv[c, 0]
        c1 = Jv[c, 1]
        c2 = Jv[c, 2]
        mb = 0.0
        for a in range(nbb):
            ba = b[a]
            if ba != 0.0:
                c0 += ba * Cv[a, c, 0]
                c1 += ba * Cv[a, c, 1]
                c2 += ba * Cv[a, c, 2]
            mb += Mb[c, a] * bd[a]
        gbd[c] = w[0] * c0 + w[1] * c1 + w[2] * c2 + mb
        h[0] += bd[c] * c0
        h[1] += bd[c] * c1
        h[2] += bd[c] * c2
    basis_transpose(q, gbd, kb, p)
    if not grad:
        return
    w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    gb = np.empty(nbb)
    for a in range(nbb):
        s = 0.0
        for i in range(3):
            for j in range(3):
                s += w[i] * Y[a, i, j] * w[j]
        d0 = 0.0
        d1 = 0.0
        d2 = 0.0
        for c in range(nbb):
            bc = bd[c]
            if bc != 0.0:
                d0 += bc * Cv[a, c, 0]
                d1 += bc * Cv[a, c, 1]
                d2 += bc * Cv[a, c, 2]
        gb[a] = (Y[a, 0, 0] + Y[a, 1, 1] + Y[a, 2, 2]) * w2 - s \
            + w[0] * d0 + w[1] * d1 + w[2] * d2
    basis_transpose(q, gb, kb, dtdq)
    rate_transpose(q, qd, gbd, kb, dtdq)


@_internal
def elastic_force(q, w, inv, out):
    """Write the elastic force ``dV/dq + Kgeo(w) q`` (m,) into ``out``.

    ``V = 1/2 bs.Kb bs`` and the centrifugal geometric stiffening ``sum_ab E_ab Kg_ab q``,
    ``E = skew(w)^2`` (an empty ``Kg``: none).
    """
    J0, Mtt, Cv, Jv, Mb, Kb, Kg, I0inv, kb, ks, qw, tr = inv
    ns = Kb.shape[0]
    m = q.size
    b = np.empty(ns)
    basis(q, ks, b)
    y = np.zeros(ns)
    for a in range(1, ns):
        s = 0.0
        for c in range(ns):
            s += Kb[a, c] * b[c]
        y[a] = s
    basis_transpose(q, y, ks, out)
    if Kg.shape[0] == 0:
        return
    w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    for i in range(3):
        for j in range(3):
            e = w[i] * w[j] - (w2 if i == j else 0.0)
            if e == 0.0:
                continue
            for k in range(m):
                s = 0.0
                for n in range(m):
                    s += Kg[i, j, k, n] * q[n]
                out[k] += e * s


@_internal
def generalized_loads(R, q, scales, loads, geo, kb, M_B, Q):
    """Write the loads' moment ``M_B`` (3,) [N m] and modal forces ``Q`` (m,).

    ``M_B`` is about the hub centre in B, at hub attitude ``R = dcm_NB`` and coordinates
    ``q``.

    A node force ``f`` and moment ``mu`` (in B) do the work ``f.(dth x u + U D dq) +
    mu.(dth + V D dq)`` (a force on a fixed hub: ``u = 0``, no work); ``node`` -1 takes a
    moment only.
    """
    node, frame, force, moment = loads
    U, V, Q0 = geo
    nbb = U.shape[2]
    m = q.size
    M_B[:] = 0.0
    Q[:] = 0.0
    if node.size == 0:
        return
    b = np.empty(nbb)
    basis(q, kb, b)
    y = np.zeros(nbb)
    E = np.empty((3, 3))
    Qi = np.empty((3, 3))
    psi = np.empty(3)
    f = np.empty(3)
    mu = np.empty(3)
    tmp = np.empty(m)
    for j in range(node.size):
        s = scales[j]
        if s == 0.0:
            continue
        i = node[j]
        for a in range(3):
            if frame[j] == 0:
                f[a] = s * (R[0, a] * force[j, 0] + R[1, a] * force[j, 1]
                            + R[2, a] * force[j, 2])
                mu[a] = s * (R[0, a] * moment[j, 0] + R[1, a] * moment[j, 1]
                             + R[2, a] * moment[j, 2])
            else:
                f[a] = s * force[j, a]
                mu[a] = s * moment[j, a]
        if frame[j] == 2 and i >= 0:
            for a in range(3):
                acc = 0.0
                for c in range(nbb):
                    acc += V[i, a, c] * b[c]
                psi[a] = acc
            exp3(psi, E)
            mul33(E, Q0[i], Qi)
            f0 = f.copy()
            m0 = mu.copy()
            for a in range(3):
                f[a] = Qi[a, 0] * f0[0] + Qi[a, 1] * f0[1] + Qi[a, 2] * f0[2]
                mu[a] = Qi[a, 0] * m0[0] + Qi[a, 1] * m0[1] + Qi[a, 2] * m0[2]
        if i < 0:
            for a in range(3):
                M_B[a] += mu[a]
            continue
        u0 = 0.0
        u1 = 0.0
        u2 = 0.0
        for c in range(nbb):
            u0 += U[i, 0, c] * b[c]
            u1 += U[i, 1, c] * b[c]
            u2 += U[i, 2, c] * b[c]
            y[c] = (U[i, 0, c] * f[0] + U[i, 1, c] * f[1] + U[i, 2, c] * f[2]
                    + V[i, 0, c] * mu[0] + V[i, 1, c] * mu[1] + V[i, 2, c] * mu[2])
        M_B[0] += u1 * f[2] - u2 * f[1] + mu[0]
        M_B[1] += u2 * f[0] - u0 * f[2] + mu[1]
        M_B[2] += u0 * f[1] - u1 * f[0] + mu[2]
        basis_transpose(q, y, kb, tmp)
        for k in range(m):
            Q[k] += tmp[k]


@_internal
def residual(z, R0, w0, q0, qd0, h0, p0, dt, scales, inv, geo, loads, r):
    """Write into ``r`` (3 + m,) the midpoint step's residual at ``z = [w1, qd1]``.

    ``exp(dt w_m) h_1 - h_0 - dt exp(dt w_m / 2) M_B(t_m)`` (the inertial angular momentum
    balance, premultiplied by ``R_0^T``) and ``p_1 - p_0 - dt (dT/dq - dV/dq - Kgeo q + Q)``
    at the midpoint ``(q_m, w_m, qd_m, t_m)``; for the hub translation's coordinates (from
    ``tr[0]``, -1: none) ``exp(dt w_m) p_1 - p_0 - dt exp(dt w_m / 2) F_B``.
    """
    kb = inv[8]
    m = q0.size
    wm = np.empty(3)
    for a in range(3):
        wm[a] = 0.5 * (w0[a] + z[a])
    qd1 = z[3:]
    qdm = np.empty(m)
    q1 = np.empty(m)
    qm = np.empty(m)
    for k in range(m):
        qdm[k] = 0.5 * (qd0[k] + qd1[k])
        q1[k] = q0[k] + dt * qdm[k]
        qm[k] = 0.5 * (q0[k] + q1[k])
    E = np.empty((3, 3))
    Eh = np.empty((3, 3))
    exp3(dt * wm, E)
    exp3(0.5 * dt * wm, Eh)
    h1 = np.empty(3)
    p1 = np.empty(m)
    dum = np.empty(m)
    kinetic(q1, z[:3], qd1, inv, np.bool_(False), h1, p1, dum)
    Rm = np.empty((3, 3))
    mul33(R0, Eh, Rm)
    M_B = np.empty(3)
    Qf = np.empty(m)
    generalized_loads(Rm, qm, scales, loads, geo, kb, M_B, Qf)
    for a in range(3):
        r[a] = (E[a, 0] * h1[0] + E[a, 1] * h1[1] + E[a, 2] * h1[2] - h0[a]
                - dt * (Eh[a, 0] * M_B[0] + Eh[a, 1] * M_B[1] + Eh[a, 2] * M_B[2]))
    hm = np.empty(3)
    pm = np.empty(m)
    ft = np.empty(m)
    kinetic(qm, wm, qdm, inv, np.bool_(True), hm, pm, ft)
    fe = np.empty(m)
    elastic_force(qm, wm, inv, fe)
    for k in range(m):
        r[3 + k] = p1[k] - p0[k] - dt * (ft[k] - fe[k] + Qf[k])
    t0 = inv[11][0]
    if t0 >= 0:
        # The hub translation's momenta are the linear momentum in B: its balance in the
        # inertial frame, like the angular one, conserves it exactly without loads.
        for a in range(3):
            r[3 + t0 + a] = (E[a, 0] * p1[t0] + E[a, 1] * p1[t0 + 1] + E[a, 2] * p1[t0 + 2]
                             - p0[t0 + a]
                             - dt * (Eh[a, 0] * Qf[t0] + Eh[a, 1] * Qf[t0 + 1]
                                     + Eh[a, 2] * Qf[t0 + 2]))


@_internal
def wnorm(r, I0inv, qw):
    """Energy-weighted norm ``sqrt(r_h I0^-1 r_h + sum qw r_p^2)`` [kg^0.5 m/s].

    ``qw``: 1 for the modal rows, ``1 / total mass`` for the hub translation's.
    """
    s = 0.0
    for a in range(3):
        for b in range(3):
            s += r[a] * I0inv[a, b] * r[b]
    for k in range(3, r.size):
        s += qw[k - 3] * r[k] * r[k]
    return np.sqrt(max(s, 0.0))


@_internal
def jacobian_inverse(z, zs, R0, w0, q0, qd0, h0, p0, dt, scales, inv, geo, loads):
    """Inverse of the residual's Jacobian by forward differences, (n, n)."""
    n = z.size
    r0 = np.empty(n)
    rp = np.empty(n)
    residual(z, R0, w0, q0, qd0, h0, p0, dt, scales, inv, geo, loads, r0)
    Jm = np.empty((n, n))
    zp = z.copy()
    for j in range(n):
        hj = 1e-7 * (abs(z[j]) + zs[j])
        zp[j] = z[j] + hj
        residual(zp, R0, w0, q0, qd0, h0, p0, dt, scales, inv, geo, loads, rp)
        zp[j] = z[j]
        for i in range(n):
            Jm[i, j] = (rp[i] - r0[i]) / hj
    return np.linalg.inv(Jm)


@_compile
def accelerations(R, q, w, qd, scales, q_scale, inv, geo, loads):
    """Return ``(w_dot, q_ddot)`` from the equations of motion at one instant.

    ``d/dt [h; p] = [M_B - w x h; dT/dq - dV/dq - Kgeo q + Q]`` with ``[h; p] = Mf(q)
    [w; qd]``: ``Mf`` column by column from unit velocities, the convective part
    ``(d[h; p]/dq) qd`` by a central difference along ``qd``.
    """
    kb = inv[8]
    m = q.size
    n = 3 + m
    Mf = np.zeros((n, n))
    h = np.empty(3)
    p = np.empty(m)
    dum = np.empty(m)
    ev = np.zeros(3)
    eq = np.zeros(m)
    for j in range(n):
        if j < 3:
            ev[j] = 1.0
        else:
            eq[j - 3] = 1.0
        kinetic(q, ev, eq, inv, np.bool_(False), h, p, dum)
        # Element by element: numba compiles a slice assignment from an array with its
        # broadcasting checks and their string-formatted errors.
        for i in range(3):
            Mf[i, j] = h[i]
        for i in range(m):
            Mf[3 + i, j] = p[i]
        ev[:] = 0.0
        eq[:] = 0.0
    rhs = np.zeros(n)
    nq = np.sqrt(np.sum(qd * qd))
    if nq > 0.0:
        eps = 1e-4 * (q_scale + np.sqrt(np.sum(q * q))) / nq
        hp = np.empty(3)
        pp = np.empty(m)
        kinetic(q + eps * qd, w, qd, inv, np.bool_(False), hp, pp, dum)
        kinetic(q - eps * qd, w, qd, inv, np.bool_(False), h, p, dum)
        for a in range(3):
            rhs[a] -= (hp[a] - h[a]) / (2.0 * eps)
        for k in range(m):
            rhs[3 + k] -= (pp[k] - p[k]) / (2.0 * eps)
    ft = np.empty(m)
    kinetic(q, w, qd, inv, np.bool_(True), h, p, ft)
    fe = np.empty(m)
    elastic_force(q, w, inv, fe)
    M_B = np.empty(3)
    Qf = np.empty(m)
    # A writable copy: the same specialisation of generalized_loads as residual's (numba
    # compiles a function again for a read-only array argument).
    generalized_loads(R.copy(), q, scales, loads, geo, kb, M_B, Qf)
    rhs[0] += M_B[0] - (w[1] * h[2] - w[2] * h[1])
    rhs[1] += M_B[1] - (w[2] * h[0] - w[0] * h[2])
    rhs[2] += M_B[2] - (w[0] * h[1] - w[1] * h[0])
    for k in range(m):
        rhs[3 + k] += ft[k] - fe[k] + Qf[k]
    sol = np.linalg.solve(Mf, rhs)
    return sol[:3].copy(), sol[3:].copy()


@_internal
def newton(z, zs, R0, w0, q0, qd0, dt, scales, Jinv, have_jacobian, rtol, floor,
           max_iterations, refresh, inv, geo, loads):
    """Solve the midpoint step by Newton from the predictor ``z`` (modified in place).

    The Jacobian inverse ``Jinv`` (n, n) is reused (modified in place) from earlier steps
    unless ``have_jacobian`` is False or an iteration reduces the residual by a factor
    larger than ``refresh`` (0 < refresh < 1).
    Returns ``(converged, iterations, n_inversions, code, history)``; ``code``: 0 residual
    below tolerance, 1 at the round-off floor, 3 non-finite residual, 5 no convergence.
    """
    I0inv = inv[7]
    qw = inv[10]
    m = q0.size
    n = 3 + m
    h0 = np.empty(3)
    p0 = np.empty(m)
    dum = np.empty(m)
    kinetic(q0, w0, qd0, inv, np.bool_(False), h0, p0, dum)
    hist = np.zeros(max_iterations + 1)
    r = np.empty(n)
    residual(z, R0, w0, q0, qd0, h0, p0, dt, scales, inv, geo, loads, r)
    nr = wnorm(r, I0inv, qw)
    hist[0] = nr
    s2 = 0.0
    for a in range(3):
        for b in range(3):
            s2 += h0[a] * I0inv[a, b] * h0[b]
    for k in range(m):
        s2 += qw[k] * p0[k] * p0[k]
    tol = rtol * max(np.sqrt(s2), nr, floor)
    n_inv = 0
    if nr <= tol:
        return True, 0, n_inv, 0, hist[:1]
    fresh = False
    if not have_jacobian:
        _copy_into(jacobian_inverse(z, zs, R0, w0, q0, qd0, h0, p0, dt, scales, inv, geo,
                                    loads), Jinv)
        n_inv += 1
        fresh = True
    it = 0
    code = 5
    while it < max_iterations:
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += Jinv[i, j] * r[j]
            z[i] -= s
        it += 1
        residual(z, R0, w0, q0, qd0, h0, p0, dt, scales, inv, geo, loads, r)
        nr_new = wnorm(r, I0inv, qw)
        if not np.isfinite(nr_new):
            code = 3
            break
        if nr_new <= tol:
            code = 0
            break
        if nr_new >= 0.5 * nr and nr_new <= 1e3 * tol:
            code = 1
            break
        if nr_new > refresh * nr and not fresh:
            _copy_into(jacobian_inverse(z, zs, R0, w0, q0, qd0, h0, p0, dt, scales, inv,
                                        geo, loads), Jinv)
            n_inv += 1
            fresh = True
        else:
            fresh = False
        nr = nr_new
    return code <= 1, it, n_inv, code, hist[:it + 1]


@_compile
def node_arrays(x_o, R, w, wd, q, qd, qdd, geo, kb, ks):
    """Return the physical node arrays ``(x, R, v, W, a, A)`` of every node (hub first).

    ``u_i = U_i b``, ``x_i = x_o + R u_i`` (``x_o``: the fixed origin of B, the hub's initial
    centre; the hub is node 0, its rows hold only the translation coordinates),
    ``v_i = R (w x u_i + U_i bd)``, ``a_i = R (wd x u_i + U_i bdd + w x (w x u_i) + 2 w x
    U_i bd)``; sections
    ``R_i = R exp(psi_i) Q0_i`` with ``psi_i = V_i bs``, material rates ``W_i = Q_i^T (w +
    V_i bsd)``, ``A_i = Q_i^T (wd + V_i bsdd + w x V_i bsd)`` (``b``, ``bs`` and their
    rates: the bases of ``kb`` and ``ks``).
    """
    U, V, Q0 = geo
    nb = U.shape[0]
    nbb = U.shape[2]
    nbs = V.shape[2]
    P = nb
    b = np.empty(nbb)
    bd = np.empty(nbb)
    bdd = np.empty(nbb)
    basis(q, kb, b)
    basis_rate(q, qd, kb, bd)
    basis_rate(q, qdd, kb, bdd)
    basis_curvature(q, qd, kb, bdd)
    bs = np.empty(nbs)
    bsd = np.empty(nbs)
    bsdd = np.empty(nbs)
    basis(q, ks, bs)
    basis_rate(q, qd, ks, bsd)
    basis_rate(q, qdd, ks, bsdd)
    basis_curvature(q, qd, ks, bsdd)
    x = np.empty((P, 3))
    Rn = np.empty((P, 3, 3))
    v = np.empty((P, 3))
    W = np.empty((P, 3))
    a = np.empty((P, 3))
    A = np.empty((P, 3))
    u = np.empty(3)
    ud = np.empty(3)
    udd = np.empty(3)
    psi = np.empty(3)
    psid = np.empty(3)
    psidd = np.empty(3)
    E = np.empty((3, 3))
    Qi = np.empty((3, 3))
    g = np.empty(3)
    for i in range(nb):
        for c in range(3):
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            t0 = 0.0
            t1 = 0.0
            t2 = 0.0
            for k in range(nbb):
                Uk = U[i, c, k]
                s0 += Uk * b[k]
                s1 += Uk * bd[k]
                s2 += Uk * bdd[k]
            for k in range(nbs):
                Vk = V[i, c, k]
                t0 += Vk * bs[k]
                t1 += Vk * bsd[k]
                t2 += Vk * bsdd[k]
            u[c] = s0
            ud[c] = s1
            udd[c] = s2
            psi[c] = t0
            psid[c] = t1
            psidd[c] = t2
        # w x u, then the velocity and acceleration in B.
        wu0 = w[1] * u[2] - w[2] * u[1]
        wu1 = w[2] * u[0] - w[0] * u[2]
        wu2 = w[0] * u[1] - w[1] * u[0]
        vb0 = wu0 + ud[0]
        vb1 = wu1 + ud[1]
        vb2 = wu2 + ud[2]
        ab0 = (wd[1] * u[2] - wd[2] * u[1] + udd[0] + w[1] * wu2 - w[2] * wu1
               + 2.0 * (w[1] * ud[2] - w[2] * ud[1]))
        ab1 = (wd[2] * u[0] - wd[0] * u[2] + udd[1] + w[2] * wu0 - w[0] * wu2
               + 2.0 * (w[2] * ud[0] - w[0] * ud[2]))
        ab2 = (wd[0] * u[1] - wd[1] * u[0] + udd[2] + w[0] * wu1 - w[1] * wu0
               + 2.0 * (w[0] * ud[1] - w[1] * ud[0]))
        for c in range(3):
            x[i, c] = x_o[c] + R[c, 0] * u[0] + R[c, 1] * u[1] + R[c, 2] * u[2]
            v[i, c] = R[c, 0] * vb0 + R[c, 1] * vb1 + R[c, 2] * vb2
            a[i, c] = R[c, 0] * ab0 + R[c, 1] * ab1 + R[c, 2] * ab2
        exp3(psi, E)
        mul33(E, Q0[i], Qi)
        for c in range(3):
            for d in range(3):
                Rn[i, c, d] = R[c, 0] * Qi[0, d] + R[c, 1] * Qi[1, d] + R[c, 2] * Qi[2, d]
        for c in range(3):
            g[c] = w[c] + psid[c]
        for c in range(3):
            W[i, c] = Qi[0, c] * g[0] + Qi[1, c] * g[1] + Qi[2, c] * g[2]
        g[0] = wd[0] + psidd[0] + w[1] * psid[2] - w[2] * psid[1]
        g[1] = wd[1] + psidd[1] + w[2] * psid[0] - w[0] * psid[2]
        g[2] = wd[2] + psidd[2] + w[0] * psid[1] - w[1] * psid[0]
        for c in range(3):
            A[i, c] = Qi[0, c] * g[0] + Qi[1, c] * g[1] + Qi[2, c] * g[2]
    return x, Rn, v, W, a, A


@_compile
def strains(q, S, inv):
    """Element strains ``(Gamma, K)``, each (n_el, n_gp, 3), of ``S bs(q)``."""
    n_el, n_gp = S.shape[0], S.shape[1]
    nbb = S.shape[3]
    b = np.empty(nbb)
    basis(q, inv[9], b)
    G = np.empty((n_el, n_gp, 3))
    K = np.empty((n_el, n_gp, 3))
    for e in range(n_el):
        for g in range(n_gp):
            for c in range(3):
                sg = 0.0
                sk = 0.0
                for k in range(nbb):
                    sg += S[e, g, c, k] * b[k]
                    sk += S[e, g, 3 + c, k] * b[k]
                G[e, g, c] = sg
                K[e, g, c] = sk
    return G, K


@_compile
def step(x_o, R0, vec0, gap, dt, scales_m, Jinv, have_jacobian, rtol, floor, max_iterations,
         refresh, w_scale, q_scale, inv, geo, loads, S):
    """One midpoint step: Newton, the end accelerations and every output array.

    ``vec0``: the start's ``FloatingCoordinates.vec``.
    The end accelerations extrapolate the step's mean rates ``d = (z_1 - z_0) / dt`` (at
    ``t_m``) linearly with the previous ones ``dmid_*`` (at ``t_m - gap``); the predictor
    extrapolates those through the start accelerations.
    Returns ``(ok, iterations, n_inversions, code, history, vec, nodes, strains)`` with
    ``vec = [w1, wd1, d_w, Theta, q1, qd1, qdd1, d_q]`` (12 + 4 m,), ``nodes = (x, R, v, W,
    a, A)`` (``R[0]`` the hub's new attitude), ``strains = (Gamma, K)`` and ``Theta = dt w_m``
    the hub's rotation in B over the step.
    """
    kb = inv[8]
    m = (vec0.size - 12) // 4
    w0 = vec0[0:3]
    wd0 = vec0[3:6]
    dmid_w = vec0[6:9]
    q0 = vec0[12:12 + m]
    qd0 = vec0[12 + m:12 + 2 * m]
    qdd0 = vec0[12 + 2 * m:12 + 3 * m]
    dmid_q = vec0[12 + 3 * m:]
    n = 3 + m
    z = np.empty(n)
    zs = np.empty(n)
    # Predictor: the mean rates of the step extrapolated linearly from the last step's
    # (at t_m - gap) through the accelerations at the start (at t_0 = t_m - dt / 2).
    back = gap - 0.5 * dt
    f = gap / back if back > 1e-9 * dt else 1.0
    for a in range(3):
        z[a] = w0[a] + dt * (dmid_w[a] + f * (wd0[a] - dmid_w[a]))
        zs[a] = w_scale
    for k in range(m):
        z[3 + k] = qd0[k] + dt * (dmid_q[k] + f * (qdd0[k] - dmid_q[k]))
        zs[3 + k] = q_scale[k]
    ok, it, n_inv, code, hist = newton(z, zs, R0, w0, q0, qd0, dt, scales_m, Jinv,
                                       have_jacobian, rtol, floor, max_iterations, refresh,
                                       inv, geo, loads)
    w1 = z[:3].copy()
    qd1 = z[3:].copy()
    Theta = np.empty(3)
    for a in range(3):
        Theta[a] = 0.5 * dt * (w0[a] + w1[a])
    q1 = np.empty(m)
    for k in range(m):
        q1[k] = q0[k] + 0.5 * dt * (qd0[k] + qd1[k])
    E = np.empty((3, 3))
    exp3(Theta, E)
    R1 = np.empty((3, 3))
    mul33(R0, E, R1)
    c = 0.5 * dt / gap
    d_w = (w1 - w0) / dt
    d_q = (qd1 - qd0) / dt
    wd1 = d_w + c * (d_w - dmid_w)
    qdd1 = d_q + c * (d_q - dmid_q)
    nodes = node_arrays(x_o, R1, w1, wd1, q1, qd1, qdd1, geo, kb, inv[9])
    st = strains(q1, S, inv)
    # One vector for the reduced coordinates: boxing each small array costs more than it.
    out = np.empty(12 + 4 * m)
    for a in range(3):
        out[a] = w1[a]
        out[3 + a] = wd1[a]
        out[6 + a] = d_w[a]
        out[9 + a] = Theta[a]
    for k in range(m):
        out[12 + k] = q1[k]
        out[12 + m + k] = qd1[k]
        out[12 + 2 * m + k] = qdd1[k]
        out[12 + 3 * m + k] = d_q[k]
    return ok, it, n_inv, code, hist, out, nodes, st
