"""Kernels of the strain-coordinate reduced model (``reduced.strain``): one step, plain loops.

Self-contained on purpose, as ``_floating_kernels``: the functions call only each other and
numpy, so numba's per-file cache (keyed by this file alone) stays valid. Compiled with
``jit.cache.njit(cache=True)`` when ``flex_deploy_sim.jit.enabled``, else plain Python (slow,
the same arithmetic).

Symbols (``strain``'s docstring has the formulation). Coordinates ``x = [theta, q]`` (n,):
the hub angle about the axis [rad] and the strain coordinates [-]; ``v`` their rates. The
rod's quadrature: ``nseg`` equal segments of ``ng`` Gauss points each (point ``j ng + i``);
``C`` (ng, ng) integrates the Lagrange interpolant of a segment's point values from the
segment's start to each point, ``W`` (ng,) over the whole segment (both scaled to the
segment's length); ``w`` (n_p,) the points' weights. Per point: ``Kphi`` (n_p, nq), the
section angle's rows (``phi = theta + Kphi q``), ``Be``, ``Bg`` (n_p, nq) the axial and shear
strain rows. ``props = [rho_A, rho_I, I0, cx, cy, m0]``: the rod's mass and rotary inertia
per length [kg/m, kg m], the hub's inertia about the axis [kg m^2], the rod's base in the
plane at ``theta = 0`` [m], the hub's mass [kg]. With a free hub the coordinates end with
the hub's offset in the plane ``h`` (2,) [m] (``x = [theta, q, h]``; ``nq`` is the rows'
width, ``Kphi.shape[1]``). Plane vectors are ``(x, y)`` in the hub's initial frame; ``S`` turns
them by +90 degrees.
"""

import numpy as np

from flex_deploy_sim import jit


if jit.enabled:
    from flex_deploy_sim.jit.cache import njit as _njit
    _compile = _njit(cache=True)
    _internal = _njit(cache=True, no_cpython_wrapper=True)
else:
    def _compile(fn):
        """Leave ``fn`` plain Python (numba disabled)."""
        return fn
    _internal = _compile


@_internal
def _segment(j, x, v, need_D, ng, Kphi, Be, Bg, f, F, g, G, ephi):
    """Fill the integrands of segment ``j`` at its points.

    ``f = R(phi) t`` (the centre line's tangent), ``F = df/dx``, ``g = F v`` (its rate),
    ``G = dg/dx`` (only with ``need_D``), ``ephi = dphi/dx`` of every point.
    """
    n = x.size
    nq = Kphi.shape[1]
    for i in range(ng):
        pt = j * ng + i
        phi = x[0]
        phid = v[0]
        ephi[i, 0] = 1.0
        t1 = 1.0
        t2 = 0.0
        td1 = 0.0
        td2 = 0.0
        for k in range(nq):
            kp = Kphi[pt, k]
            ephi[i, k + 1] = kp
            phi += kp * x[k + 1]
            phid += kp * v[k + 1]
            t1 += Be[pt, k] * x[k + 1]
            t2 += Bg[pt, k] * x[k + 1]
            td1 += Be[pt, k] * v[k + 1]
            td2 += Bg[pt, k] * v[k + 1]
        for k in range(nq + 1, n):
            ephi[i, k] = 0.0
        c = np.cos(phi)
        s = np.sin(phi)
        fx = c * t1 - s * t2
        fy = s * t1 + c * t2
        f[i, 0] = fx
        f[i, 1] = fy
        rx = c * td1 - s * td2
        ry = s * td1 + c * td2
        g[i, 0] = -fy * phid + rx
        g[i, 1] = fx * phid + ry
        for k in range(n):
            e = ephi[i, k]
            bx = 0.0
            by = 0.0
            if 0 < k <= nq:
                bx = Be[pt, k - 1]
                by = Bg[pt, k - 1]
            Fx = -fy * e + c * bx - s * by
            Fy = fx * e + s * bx + c * by
            F[i, 0, k] = Fx
            F[i, 1, k] = Fy
            if need_D:
                G[i, 0, k] = -Fy * phid - ry * e
                G[i, 1, k] = Fx * phid + rx * e


@_internal
def _base(x, v, props, nq, r0, J0, rd0, D0):
    """Set the rod's base (position, its Jacobian, rate, rate's Jacobian) at the hub angle.

    With a free hub (``n = 1 + nq + 2``) the hub's offset in the plane, the last two
    coordinates, moves the base with it.
    """
    n = x.size
    c = np.cos(x[0])
    s = np.sin(x[0])
    bx = c * props[3] - s * props[4]
    by = s * props[3] + c * props[4]
    r0[0] = bx
    r0[1] = by
    for a in range(2):
        for k in range(n):
            J0[a, k] = 0.0
            D0[a, k] = 0.0
    J0[0, 0] = -by
    J0[1, 0] = bx
    rd0[0] = -by * v[0]
    rd0[1] = bx * v[0]
    D0[0, 0] = -bx * v[0]
    D0[1, 0] = -by * v[0]
    if n > nq + 1:
        for a in range(2):
            r0[a] += x[nq + 1 + a]
            rd0[a] += v[nq + 1 + a]
            J0[a, nq + 1 + a] = 1.0


@_internal
def _work(ng, n):
    """Return the work arrays of a pass along the rod: a segment's integrands, the start's."""
    return (np.empty((ng, 2)), np.empty((ng, 2, n)), np.empty((ng, 2)), np.zeros((ng, 2, n)),
            np.empty((ng, n)), np.empty(2), np.empty(2), np.empty((2, n)), np.empty((2, n)))


@_internal
def _advance(W, f, F, g, G, need_D, r0, J0, rd0, D0):
    """Move the running values (position, Jacobian, rate, rate's Jacobian) over a segment."""
    ng = W.size
    n = J0.shape[1]
    for a in range(2):
        for li in range(ng):
            cw = W[li]
            r0[a] += cw * f[li, a]
            rd0[a] += cw * g[li, a]
            for k in range(n):
                J0[a, k] += cw * F[li, a, k]
                if need_D:
                    D0[a, k] += cw * G[li, a, k]


@_internal
def evaluate(x, v, need_D, nseg, ng, C, W, w, Kphi, Be, Bg, props, M, p, dTdx, B):
    """Fill the mass matrix ``M`` (n, n), the momenta ``p = M v`` and (``need_D``) more.

    With ``need_D``: ``dT/dx`` and ``B = int rho_A J^T (d r_dot / dx)`` (n, n), the
    gyroscopic part of the step's Jacobian.

    ``dT/dx``'s hub-angle entry is 0 with a fixed hub (the kinetic energy does not depend on
    the hub angle: it is left out, so that the angle's momentum is kept exactly); with a free
    hub it is not (the hub's velocity does not turn with the angle).
    """
    n = x.size
    rhoA = props[0]
    rhoI = props[1]
    free = n > Kphi.shape[1] + 1
    for k in range(n):
        p[k] = 0.0
        dTdx[k] = 0.0
        for li in range(n):
            M[k, li] = 0.0
            if need_D:
                B[k, li] = 0.0
    M[0, 0] = props[2]
    p[0] = props[2] * v[0]
    for k in range(Kphi.shape[1] + 1, n):
        M[k, k] = props[5]
        p[k] = props[5] * v[k]
    f, F, g, G, ephi, r0, rd0, J0, D0 = _work(ng, n)
    J = np.empty((2, n))
    D = np.zeros((2, n))
    rd = np.empty(2)
    _base(x, v, props, Kphi.shape[1], r0, J0, rd0, D0)
    for j in range(nseg):
        _segment(j, x, v, need_D, ng, Kphi, Be, Bg, f, F, g, G, ephi)
        for i in range(ng):
            for a in range(2):
                acc = rd0[a]
                for li in range(ng):
                    acc += C[i, li] * g[li, a]
                rd[a] = acc
                for k in range(n):
                    acc = J0[a, k]
                    for li in range(ng):
                        acc += C[i, li] * F[li, a, k]
                    J[a, k] = acc
                if need_D:
                    for k in range(n):
                        acc = D0[a, k]
                        for li in range(ng):
                            acc += C[i, li] * G[li, a, k]
                        D[a, k] = acc
            wp = w[j * ng + i]
            phid = 0.0
            for k in range(n):
                phid += ephi[i, k] * v[k]
            for k in range(n):
                p[k] += wp * (rhoA * (J[0, k] * rd[0] + J[1, k] * rd[1])
                              + rhoI * ephi[i, k] * phid)
                if need_D and (k > 0 or free):
                    dTdx[k] += wp * rhoA * (D[0, k] * rd[0] + D[1, k] * rd[1])
                for li in range(k, n):
                    M[k, li] += wp * (rhoA * (J[0, k] * J[0, li] + J[1, k] * J[1, li])
                                      + rhoI * ephi[i, k] * ephi[i, li])
                if need_D:
                    for li in range(n):
                        B[k, li] += wp * rhoA * (J[0, k] * D[0, li] + J[1, k] * D[1, li])
        _advance(W, f, F, g, G, need_D, r0, J0, rd0, D0)
    for k in range(n):
        for li in range(k):
            M[k, li] = M[li, k]


@_internal
def _lu_solve(A, b, out):
    """Write ``A^-1 b`` into ``out`` by Gaussian elimination with partial pivoting.

    ``A`` is overwritten (``b`` is not); False if it is singular.
    """
    n = b.size
    y = b.copy()
    for j in range(n):
        piv = j
        big = abs(A[j, j])
        for i in range(j + 1, n):
            if abs(A[i, j]) > big:
                big = abs(A[i, j])
                piv = i
        if not big > 0.0:
            return False
        if piv != j:
            for k in range(n):
                tmp = A[j, k]
                A[j, k] = A[piv, k]
                A[piv, k] = tmp
            tmp = y[j]
            y[j] = y[piv]
            y[piv] = tmp
        for i in range(j + 1, n):
            f = A[i, j] / A[j, j]
            for k in range(j, n):
                A[i, k] -= f * A[j, k]
            y[i] -= f * y[j]
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, n):
            acc -= A[i, k] * out[k]
        out[i] = acc / A[i, i]
    return True


@_internal
def _newton(x0, p0, vm, dt, Q, K, rtol, floor, max_iterations, nseg, ng, C, W, w, Kphi, Be,
            Bg, props, hist):
    """One step of the variational midpoint rule: Newton on the mean rate ``vm``.

    ``x_m = x0 + dt/2 vm`` and ``M(x_m) vm - dt/2 (dT/dx - K x + Q)(x_m, vm) = p0``; then
    ``x1 = x0 + dt vm`` and ``p1 = 2 M(x_m) vm - p0``. ``vm`` holds the predictor and is
    overwritten. The iteration matrix is ``M + dt/2 (B - B^T) + dt^2/4 K`` at ``x_m``: the
    residual's derivative but for ``dt^2/4 d(dT/dx)/dx`` (its second derivatives of the
    positions cancel between the momenta and ``dT/dx``). Converged when the
    residual's largest entry is within ``rtol`` of the largest term of the balance (momenta,
    impulses; at least ``floor``). ``dt`` may be negative (a composition's backward
    substep). Returns ``(ok, iterations,
    code, x1, p1)``; code 0 converged, 1 not within ``max_iterations``, 2 not
    finite, 3 a singular iteration matrix.
    """
    n = x0.size
    M = np.empty((n, n))
    A = np.empty((n, n))
    Bm = np.empty((n, n))
    p = np.empty(n)
    dT = np.empty(n)
    xm = np.empty(n)
    r = np.empty(n)
    dv = np.empty(n)
    code = 1
    it = 0
    for it in range(max_iterations + 1):
        for k in range(n):
            xm[k] = x0[k] + 0.5 * dt * vm[k]
        evaluate(xm, vm, True, nseg, ng, C, W, w, Kphi, Be, Bg, props, M, p, dT, Bm)
        rn = 0.0
        scale = floor
        for k in range(n):
            kx = 0.0
            for li in range(n):
                kx += K[k, li] * xm[li]
            r[k] = p[k] - 0.5 * dt * (dT[k] - kx + Q[k]) - p0[k]
            rn = max(rn, abs(r[k]))
            scale = max(scale, abs(p[k]), abs(p0[k]),
                        0.5 * abs(dt) * max(abs(dT[k]), abs(kx), abs(Q[k])))
        hist[it] = rn
        if not np.isfinite(rn):
            code = 2
            break
        if rn <= rtol * scale:
            code = 0
            break
        if it == max_iterations:
            break
        for k in range(n):
            for li in range(n):
                A[k, li] = (M[k, li] + 0.5 * dt * (Bm[k, li] - Bm[li, k])
                            + 0.25 * dt * dt * K[k, li])
        if not _lu_solve(A, r, dv):
            code = 3
            break
        for k in range(n):
            vm[k] -= dv[k]
    x1 = np.empty(n)
    p1 = np.empty(n)
    for k in range(n):
        x1[k] = x0[k] + dt * vm[k]
        p1[k] = 2.0 * p[k] - p0[k]
    return code == 0, it, code, x1, p1


@_compile
def step(x0, p0, guesses, dt, weights, Qs, K, rtol, floor, max_iterations, nseg, ng, C, W, w,
         Kphi, Be, Bg, props):
    """One step of ``dt`` as substeps ``weights[k] dt`` of the midpoint rule (``_newton``).

    One weight 1: the variational midpoint rule; Yoshida's three (``w1, w0, w1``, ``w0 < 0``):
    its fourth-order symmetric composition. ``guesses`` (n_sub, n): each substep's predicted
    mean rate (overwritten by the converged ones); ``Qs`` (n_sub, n): their loads. Returns
    ``(ok, iterations, code, history, x1, p1)`` (history: every residual norm, in order).
    """
    n_sub = weights.size
    hist = np.zeros(n_sub * (max_iterations + 1))
    sub_hist = np.zeros(max_iterations + 1)
    x = x0.copy()
    p = p0.copy()
    total = 0
    used = 0
    code = 0
    ok = True
    for k in range(n_sub):
        vm = guesses[k]
        ok, it, code, x1, p1 = _newton(x, p, vm, weights[k] * dt, Qs[k], K, rtol, floor,
                                       max_iterations, nseg, ng, C, W, w, Kphi, Be, Bg,
                                       props, sub_hist)
        for i in range(it + 1):
            hist[used + i] = sub_hist[i]
        used += it + 1
        total += it
        if not ok:
            break
        x = x1
        p = p1
    return ok, total, code, hist[:used].copy(), x, p


@_compile
def generalized_inertia(x, v, nseg, ng, C, W, w, Kphi, Be, Bg, props):
    """Return ``(M, p, dT/dx)`` at ``(x, v)`` (for the accelerations)."""
    n = x.size
    M = np.empty((n, n))
    p = np.empty(n)
    dT = np.empty(n)
    evaluate(x, v, True, nseg, ng, C, W, w, Kphi, Be, Bg, props, M, p, dT, np.empty((n, n)))
    return M, p, dT


@_compile
def points(x, v, a, seg, Cn, Kn, Ben, Bgn, nseg, ng, C, W, Kphi, Be, Bg, props):
    """Positions, rates and accelerations of points along the rod.

    Point ``k`` lies in segment ``seg[k]``; ``Cn[k]`` (ng,) integrates from the segment's
    start to it; ``Kn``, ``Ben``, ``Bgn`` (n_k, nq) are its rows of the section angle and the
    strains. Returns ``(r, rd, rdd, phi, phid, phidd, strain)``: (n_k, 2) plane positions,
    rates and accelerations [m, m/s, m/s^2], (n_k,) section angles and their rates, and
    (n_k, 2) the axial and shear strains.
    """
    n = x.size
    nq = Kphi.shape[1]
    nk = seg.size
    r = np.zeros((nk, 2))
    rd = np.zeros((nk, 2))
    rdd = np.zeros((nk, 2))
    phi = np.zeros(nk)
    phid = np.zeros(nk)
    phidd = np.zeros(nk)
    strain = np.zeros((nk, 2))
    f, F, g, G, ephi, r0, rd0, J0, D0 = _work(ng, n)
    _base(x, v, props, Kphi.shape[1], r0, J0, rd0, D0)
    for j in range(nseg):
        _segment(j, x, v, True, ng, Kphi, Be, Bg, f, F, g, G, ephi)
        for kk in range(nk):
            if seg[kk] != j:
                continue
            for b in range(2):
                pos = r0[b]
                vel = rd0[b]
                acc = 0.0
                for k in range(n):
                    jk = J0[b, k]
                    dk = D0[b, k]
                    for li in range(ng):
                        jk += Cn[kk, li] * F[li, b, k]
                        dk += Cn[kk, li] * G[li, b, k]
                    acc += jk * a[k] + dk * v[k]
                for li in range(ng):
                    pos += Cn[kk, li] * f[li, b]
                    vel += Cn[kk, li] * g[li, b]
                r[kk, b] = pos
                rd[kk, b] = vel
                rdd[kk, b] = acc
            ph = x[0]
            phd = v[0]
            phdd = a[0]
            e1 = 0.0
            e2 = 0.0
            for k in range(nq):
                ph += Kn[kk, k] * x[k + 1]
                phd += Kn[kk, k] * v[k + 1]
                phdd += Kn[kk, k] * a[k + 1]
                e1 += Ben[kk, k] * x[k + 1]
                e2 += Bgn[kk, k] * x[k + 1]
            phi[kk] = ph
            phid[kk] = phd
            phidd[kk] = phdd
            strain[kk, 0] = e1
            strain[kk, 1] = e2
        _advance(W, f, F, g, G, True, r0, J0, rd0, D0)
    return r, rd, rdd, phi, phid, phidd, strain


@_compile
def finish(x1, p1, v0, a_mid_prev, dt, gap, out_rows, nseg, ng, C, W, w, Kphi, Be, Bg, props):
    """Finish a step: the rates, the accelerations and every output array (``outputs``).

    ``v1 = M(x1)^-1 p1``; the step's mean rate ``a_mid = (v1 - v0) / dt`` and the end
    accelerations extrapolated linearly through the last mean rate ``a_mid_prev`` (at ``gap``
    [s] before this one's; ``gap <= 0``: none). Returns ``(ok, v1, a_mid, a1, nodes,
    strains)``.
    """
    n = x1.size
    M = np.empty((n, n))
    pp = np.empty(n)
    dT = np.empty(n)
    zero = np.zeros(n)
    evaluate(x1, zero, False, nseg, ng, C, W, w, Kphi, Be, Bg, props, M, pp, dT, M)
    v1 = np.empty(n)
    ok = _lu_solve(M, p1, v1)
    a_mid = np.empty(n)
    a1 = np.empty(n)
    for k in range(n):
        a_mid[k] = (v1[k] - v0[k]) / dt
        if gap > 0.0:
            a1[k] = a_mid[k] + (a_mid[k] - a_mid_prev[k]) * (0.5 * dt / gap)
        else:
            a1[k] = a_mid[k]
    nodes, strains = outputs(x1, v1, a1, out_rows, nseg, ng, C, W, Kphi, Be, Bg, props)
    return ok, v1, a_mid, a1, nodes, strains


@_compile
def outputs(x1, v1, a1, out_rows, nseg, ng, C, W, Kphi, Be, Bg, props):
    """Every output array of the coordinates ``(x1, v1, a1)``.

    ``out_rows = (nodes, seg, Cn, Kn, Ben, Bgn, R0, E, x_hub, axis, gp_rows, signs,
    c_axis)``. Node arrays of the FE nodes (hub 0, bar ``nodes`` with ``points``' rows):
    positions ``x_hub + E r``, rotations ``exp(phi axis) R0``, rates, angular rates and
    accelerations along ``axis`` (all in N); the strains ``(Gamma, K)`` (n_el, n_gp, 3) at
    the FE stiffness points (``gp_rows = (Bk, Be, Bg)``, each (n_el, n_gp, nq); ``signs`` of
    the curvature and shear components, the curvature's section axis ``c_axis``). Returns
    ``((x, R, v, W, a, A), (Gamma, K))``.
    """
    nodes, seg, Cn, Kn, Ben, Bgn, R0, E, x_hub, axis, gp_rows, signs, c_axis = out_rows
    n = x1.size
    nq = Kphi.shape[1]
    r, rd, rdd, phi, phid, phidd, _ = points(x1, v1, a1, seg, Cn, Kn, Ben, Bgn, nseg, ng, C,
                                             W, Kphi, Be, Bg, props)
    P = R0.shape[0]
    X = np.zeros((P, 3))
    V = np.zeros((P, 3))
    Acc = np.zeros((P, 3))
    R = np.empty((P, 3, 3))
    Om = np.zeros((P, 3))
    Al = np.zeros((P, 3))
    Kx = np.zeros((3, 3))
    Kx[0, 1] = -axis[2]
    Kx[0, 2] = axis[1]
    Kx[1, 0] = axis[2]
    Kx[1, 2] = -axis[0]
    Kx[2, 0] = -axis[1]
    Kx[2, 1] = axis[0]
    K2 = Kx @ Kx
    Rot = np.empty((3, 3))
    for kk in range(nodes.size + 1):
        if kk == 0:
            i = 0
            ang = x1[0]
            rate = v1[0]
            acc = a1[0]
            for c in range(3):
                X[0, c] = x_hub[c]
                if n > nq + 1:
                    X[0, c] += E[c, 0] * x1[nq + 1] + E[c, 1] * x1[nq + 2]
                    V[0, c] = E[c, 0] * v1[nq + 1] + E[c, 1] * v1[nq + 2]
                    Acc[0, c] = E[c, 0] * a1[nq + 1] + E[c, 1] * a1[nq + 2]
        else:
            i = nodes[kk - 1]
            ang = phi[kk - 1]
            rate = phid[kk - 1]
            acc = phidd[kk - 1]
            for c in range(3):
                X[i, c] = x_hub[c] + E[c, 0] * r[kk - 1, 0] + E[c, 1] * r[kk - 1, 1]
                V[i, c] = E[c, 0] * rd[kk - 1, 0] + E[c, 1] * rd[kk - 1, 1]
                Acc[i, c] = E[c, 0] * rdd[kk - 1, 0] + E[c, 1] * rdd[kk - 1, 1]
        s = np.sin(ang)
        cm = 1.0 - np.cos(ang)
        for a in range(3):
            for b in range(3):
                Rot[a, b] = s * Kx[a, b] + cm * K2[a, b]
            Rot[a, a] += 1.0
        for a in range(3):
            Om[i, a] = rate * axis[a]
            Al[i, a] = acc * axis[a]
            for b in range(3):
                R[i, a, b] = (Rot[a, 0] * R0[i, 0, b] + Rot[a, 1] * R0[i, 1, b]
                              + Rot[a, 2] * R0[i, 2, b])
    Bk_g, Be_g, Bg_g = gp_rows
    ne, npt = Bk_g.shape[0], Bk_g.shape[1]
    Gam = np.zeros((ne, npt, 3))
    Kap = np.zeros((ne, npt, 3))
    other = 3 - c_axis
    for e in range(ne):
        for g in range(npt):
            kap = 0.0
            eps = 0.0
            gam = 0.0
            for k in range(nq):
                kap += Bk_g[e, g, k] * x1[k + 1]
                eps += Be_g[e, g, k] * x1[k + 1]
                gam += Bg_g[e, g, k] * x1[k + 1]
            Gam[e, g, 0] = eps
            Gam[e, g, other] = signs[1] * gam
            Kap[e, g, c_axis] = signs[0] * kap
    return (X, R, V, Om, Acc, Al), (Gam, Kap)
