"""The whole Newton step of ``integrators.Stepper`` as one compiled (numba) function.

``newton_step`` does what ``Stepper._try`` does through ``newton.newton_solve`` and
``dynamics``: the predictor, the master rates of the scheme, the slave maps, the residual of
the trapezoidal or of the midpoint equations with its force scale, the reduced tangent
``T^T K T`` (row-weighted), its factorisation, the update, the report's increment test or
the residual test with the round-off rules, and the safeguarded modified Newton of
``solver.tangent_reuse`` and ``solver.tangent_refresh``. The formulas are those of the
Python modules, line for line (their docstrings explain them); ``test_fast_step.py``
checks that both paths give the same steps to round-off. Why: in Python every residual
evaluation costs some 60 numpy calls (0.3 ms) and every tangent about 1 ms of overhead;
compiled, a step of the bundled cases takes about a tenth of a millisecond (docs/performance.md,
"Performance").

The reduced tangent is stored and factorised as a band matrix (LU with partial pivoting,
LAPACK's ``gbtrf`` scheme): the chain of bars numbered from the hub outward gives a
half-bandwidth of about three nodes' dofs whatever the mesh, so the cost of a step grows
linearly with the number of elements. A tree with several arms on the hub is a
bordered-band matrix (``solver.linear.bordered_layout``): the arms banded one after the
other, the hub's dofs as the border, eliminated through their Schur complement
(``_bordered_factor``), so its cost too grows linearly.

Importing this module raises ImportError when numba is not installed; the Python path then
serves (as it does with ``FLEX_DEPLOY_SIM_NO_JIT=1``).
"""

import math

import numpy as np

from flex_deploy_sim.fem._kernels import _exp, _forces_one, _midpoint_rotation
from flex_deploy_sim.fem._kernels import _midpoint_spin_of, _relative_rotation, _strains_psi
from flex_deploy_sim.fem._kernels import averaged_tangent, closed_form_from_geometry, tangent
from flex_deploy_sim.jit.cache import njit
from flex_deploy_sim.solver.compiled.compiled_model import CompiledModel

# The constants of flex_deploy_sim.solver.newton (the loops must behave the same).
STALL_FACTOR = 100.0
FLOOR_LIMIT = 1e-6
CONTRACTION = 0.3
# The double-precision machine epsilon.
EPS = 2.220446049250313e-16

# Reason codes of newton_step (integrators.FAST_REASONS gives their texts).
CONVERGED_RESIDUAL = 0
CONVERGED_FLOOR = 1
CONVERGED_INCREMENT = 2
FAIL_NONFINITE_RESIDUAL = 3
FAIL_NONFINITE_INCREMENT = 4
FAIL_ITERATIONS = 5

# How the functions are compiled: what a fresh install's first start pays
# (bench/bench_compile.py). numba compiles every jitted function that another calls as a
# function of its own, and then again inside each caller's machine code (it links the
# callee's code in and optimises and compiles the whole once more), so every level of calls
# compiles all below it again, and each argument (a tuple of arrays counts each array) costs
# code at every call and in every wrapper. So:
# - glue, and code called from one place, is written into its caller (``_inline``: numba's
#   own inlining, before typing; the same arithmetic). Only at a few call sites: numba's
#   inlining costs per site, more the larger the caller;
# - the functions only compiled code calls take no Python-callable wrapper
#   (``_internal_only``: the wrapper unboxes every argument, some 100 arrays for
#   ``_evaluate``);
# - the helpers take the model's fields they need, not the named tuple of some 60 fields;
# - ``newton_step`` returns from one place, and calls ``_assemble`` from one;
# - no slice assignment from an array (``_copy2``, ``_copy3``: compiled functions, not
#   inlined: they have some 20 call sites, and numba's inlining copies the callee's IR and
#   runs its front end again at each, which cost some 5 s of the first start);
# - the differenced element tangents are compiled only when used (``newton_step``).
_inline = njit(cache=True, inline='always')
_internal_only = njit(cache=True, no_cpython_wrapper=True)


# -- small 3-vector and 3x3 helpers ------------------------------------------------------------
@_internal_only
def _cross(a, b, out):
    """Write ``a x b`` into ``out`` (3,)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@_internal_only
def _matvec(A, b, out):
    """Write ``A b`` into ``out`` (3,)."""
    for i in range(3):
        out[i] = A[i, 0] * b[0] + A[i, 1] * b[1] + A[i, 2] * b[2]


@_internal_only
def _tmatvec(A, b, out):
    """Write ``A^T b`` into ``out`` (3,)."""
    for i in range(3):
        out[i] = A[0, i] * b[0] + A[1, i] * b[1] + A[2, i] * b[2]


@_internal_only
def _matmul(A, B, out):
    """Write ``A B`` into ``out`` (3, 3)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@_internal_only
def _matmul_t(A, B, out):
    """Write ``A B^T`` into ``out`` (3, 3)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[j, 0] + A[i, 1] * B[j, 1] + A[i, 2] * B[j, 2]


@_internal_only
def _skew(a, out):
    """Write ``skew(a)`` into ``out`` (3, 3)."""
    out[0, 0] = 0.0
    out[0, 1] = -a[2]
    out[0, 2] = a[1]
    out[1, 0] = a[2]
    out[1, 1] = 0.0
    out[1, 2] = -a[0]
    out[2, 0] = -a[1]
    out[2, 1] = a[0]
    out[2, 2] = 0.0


@_internal_only
def _copy2(src, dst):
    """Write ``src`` into ``dst`` (2-D, the same shape): ``dst[:, :] = src`` as a loop.

    numba compiles a slice assignment from an array with its broadcasting checks and their
    error messages (string formatting: some 15 functions more to compile).
    """
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@_internal_only
def _copy3(src, dst):
    """Write ``src`` into ``dst`` (3-D, the same shape), as ``_copy2``."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            for k in range(src.shape[2]):
                dst[i, j, k] = src[i, j, k]


# -- band LU with partial pivoting -------------------------------------------------------------
@njit(cache=True)
def band_factor(ab, n, kl, mult, piv):
    """Factorise the band matrix in ``ab`` in place; return False on a zero pivot.

    Storage: entry (i, j) of the n x n matrix, ``|i - j| <= kl``, at ``ab[i, j - i + kl]``;
    ``ab`` has ``3 kl + 1`` columns, the last ``kl`` hold the fill-in of the row swaps.
    After the call ``ab`` holds U, ``mult[k, i]`` the multiplier of row ``k + 1 + i`` at
    column k, ``piv[0, k]`` the row swapped with row k (as LAPACK's ``dgbtrf``: the
    elimination is the product of the elementary steps, L is never permuted back) and
    ``piv[1, k]`` the last column of U's row k that can be nonzero. Why: a row reaches
    ``2 kl`` past the diagonal only after swaps with rows that far below; here swaps are
    with rows a few below, so the elimination skips the columns that stay zero (the
    same arithmetic on the nonzero ones: the factors are the same to the last bit).
    """
    w = 2 * kl
    ext = piv[1]
    for i in range(n):
        ext[i] = min(i + kl, n - 1)
    for k in range(n):
        last = min(k + kl, n - 1)
        p = k
        best = abs(ab[k, kl])
        for i in range(k + 1, last + 1):
            v = abs(ab[i, k - i + kl])
            if v > best:
                best = v
                p = i
        piv[0, k] = p
        if best == 0.0 or not math.isfinite(best):
            return False
        if p != k:
            jmax = min(max(ext[k], ext[p]), k + w)
            for j in range(k, jmax + 1):
                tmp = ab[k, j - k + kl]
                ab[k, j - k + kl] = ab[p, j - p + kl]
                ab[p, j - p + kl] = tmp
            e = ext[k]
            ext[k] = jmax
            ext[p] = max(e, ext[p])
        jmax = ext[k]
        pivot = ab[k, kl]
        for i in range(k + 1, last + 1):
            li = ab[i, k - i + kl] / pivot
            mult[k, i - k - 1] = li
            ab[i, k - i + kl] = 0.0
            if li != 0.0:
                for j in range(k + 1, jmax + 1):
                    ab[i, j - i + kl] -= li * ab[k, j - k + kl]
                if ext[i] < jmax:
                    ext[i] = jmax
    return True


@njit(cache=True)
def band_solve(ab, n, kl, mult, piv, b, out):
    """Solve with the factors of ``band_factor``: ``out = A^-1 b`` (``b`` is kept)."""
    for i in range(n):
        out[i] = b[i]
    for k in range(n):
        p = piv[0, k]
        if p != k:
            tmp = out[k]
            out[k] = out[p]
            out[p] = tmp
        last = min(k + kl, n - 1)
        for i in range(k + 1, last + 1):
            out[i] -= mult[k, i - k - 1] * out[k]
    for k in range(n - 1, -1, -1):
        s = out[k]
        for j in range(k + 1, piv[1, k] + 1):
            s -= ab[k, j - k + kl] * out[j]
        out[k] = s / ab[k, kl]


# -- the evaluation of one iterate -------------------------------------------------------------
@_internal_only
def _make_work(P, n_el, n_gp, n_free):
    """Return the arrays of one evaluation (see ``_evaluate``)."""
    return (np.empty((P, 3)), np.empty((P, 3, 3)),             # 0, 1: z (master x, R)
            np.empty((P, 3)), np.empty((P, 3, 3)),             # 2, 3: x1, R1 (physical)
            np.empty((P, 3)), np.empty((P, 3)),                # 4, 5: v1, W1
            np.empty((P, 3)), np.empty((P, 3)),                # 6, 7: a1, A1
            np.empty((P, 3)), np.empty((P, 3)),                # 8, 9: arm, r_x
            np.empty((P, 3)), np.empty((P, 3)),                # 10, 11: r_m, m_in
            np.empty((P, 3)),                                  # 12: x_arm
            np.zeros((n_el, n_gp, 3)), np.zeros((n_el, n_gp, 3)),  # 13, 14: Gamma1, K1
            np.empty(n_free),                                  # 15: r
            np.empty(4),                        # 16: [norm r, scale, at floor, iterate floor]
            # 17-20: per element and Gauss point, the end rotation and x', the force
            # geometry's (the end's for the trapezoidal rule); 21, 22: the nodes' midpoint
            # rotations and their rotation over the step (the closed-form tangent's).
            np.empty((n_el, n_gp, 3, 3)), np.empty((n_el, n_gp, 3)),
            np.empty((n_el, n_gp, 3, 3)), np.empty((n_el, n_gp, 3)),
            np.empty((P, 3, 3)), np.empty((P, 3)),
            # 23, 24: the pseudo-accelerations of the end-point schemes.
            np.empty((P, 3)), np.empty((P, 3)))


@_inline
def _mass_times(el, M_e, hub_mass, u, out):
    """Write the translational mass times the node vectors ``u`` (P, 3) into ``out``.

    ``el``, ``M_e``, ``hub_mass``: the model's ``elements``, ``M_e``, ``hub_mass``.
    """
    out[:, :] = 0.0
    for e in range(el.shape[0]):
        for i in range(3):
            pi = el[e, i]
            for j in range(3):
                m = M_e[e, i, j]
                pj = el[e, j]
                for c in range(3):
                    out[pi, c] += m * u[pj, c]
    if hub_mass > 0.0:
        for c in range(3):
            out[0, c] += hub_mass * u[0, c]


@_internal_only
def _newmark(dq, v0, ab0, a0, dt, newmark):
    """Return ``(a_bar_1, v_1, a_1)`` of one coordinate (``integrators.newmark_update``).

    ``dq``: its increment over the step (``x_1 - x_0``, or a component of ``Theta``).
    """
    beta, gamma, alpha_m, alpha_f = newmark
    ab1 = (dq - dt * v0 - (0.5 - beta) * dt * dt * ab0) / (beta * dt * dt)
    v1 = v0 + dt * ((1.0 - gamma) * ab0 + gamma * ab1)
    a1 = ((1.0 - alpha_m) * ab1 + alpha_m * ab0 - alpha_f * a0) / (1.0 - alpha_f)
    return ab1, v1, a1


@_internal_only
def _evaluate(mc, s0, step, wk, tmp):
    """Evaluate the step equations at the iterate in ``wk[0]``, ``wk[1]``; fill ``wk``.

    As ``Stepper._evaluate`` (``_master_rates``, ``dynamics.physical_kinematics``, the
    scheme's residual, ``map_to_masters_many`` and the force scale).
    """
    x0, R0, v0, W0, a0, A0, G0s, K0s, H0, arm0, ab0, Ab0 = s0
    dt, t_eval, d_map, dd_map, ddd_map, Q_map, WQ, AQ, Rh, Wh, Ah, load_scale, e_R = step
    zx, zR, x1, R1, v1, W1, a1, A1, arm, r_x, r_m, m_in, x_arm = wk[:13]
    r, norms = wk[15], wk[16]
    R_ev = wk[21]
    vm, Wm, am, Am, f_in, f_int, f_ext, m_int, m_ext, _, Mx, F = tmp
    P = x0.shape[0]
    trap = mc.scheme != 1
    th = np.empty(3)
    rel = np.empty((3, 3))
    ab1, Ab1 = wk[23], wk[24]
    w3 = np.empty(3)
    u3 = np.empty(3)
    q3 = np.empty(3)
    g3 = np.empty(3)
    # Master rates (Stepper._master_rates).
    for p in range(P):
        for c in range(3):
            vm[p, c] = v0[p, c]
            am[p, c] = a0[p, c]
            Wm[p, c] = W0[p, c]
            Am[p, c] = A0[p, c]
            ab1[p, c] = ab0[p, c]
            Ab1[p, c] = Ab0[p, c]
        if mc.tr_free[p]:
            for c in range(3):
                if trap:
                    ab1[p, c], vm[p, c], am[p, c] = _newmark(
                        zx[p, c] - x0[p, c], v0[p, c], ab0[p, c], a0[p, c], dt, mc.newmark)
                else:
                    vm[p, c] = 2.0 / dt * (zx[p, c] - x0[p, c]) - v0[p, c]
                    am[p, c] = (vm[p, c] - v0[p, c]) / dt
        if mc.rot_free[p]:
            _relative_rotation(R0[p], zR[p], rel, th)
            for c in range(3):
                wk[22][p, c] = th[c]
            for c in range(3):
                if trap:
                    Ab1[p, c], Wm[p, c], Am[p, c] = _newmark(
                        th[c], W0[p, c], Ab0[p, c], A0[p, c], dt, mc.newmark)
                else:
                    Wm[p, c] = 2.0 / dt * th[c] - W0[p, c]
                    Am[p, c] = (Wm[p, c] - W0[p, c]) / dt
    if mc.hub_fixed:
        for c in range(3):
            vm[0, c] = 0.0
            am[0, c] = 0.0
    if mc.hub_prescribed:
        _copy2(Rh, zR[0])
        for c in range(3):
            Wm[0, c] = Wh[c]
            Am[0, c] = Ah[c]
    # Physical kinematics (dynamics.physical_kinematics).
    dd_N = np.empty(3)
    ddd_N = np.empty(3)
    for p in range(P):
        m = mc.master[p]
        Rm = zR[m]
        _matvec(Rm, d_map[p], w3)
        for c in range(3):
            arm[p, c] = w3[c]
        _matvec(Rm, dd_map[p], dd_N)
        _matvec(Rm, ddd_map[p], ddd_N)
        _matvec(Rm, Wm[m], w3)                      # w
        _matvec(Rm, Am[m], g3)                      # alpha
        _matmul(Rm, Q_map[p], R1[p])
        _cross(w3, arm[p], u3)                      # w x arm
        _cross(w3, u3, q3)                          # w x (w x arm)
        for c in range(3):
            x1[p, c] = zx[m, c] + arm[p, c]
            v1[p, c] = vm[m, c] + u3[c] + dd_N[c]
        _cross(g3, arm[p], u3)                      # alpha x arm
        for c in range(3):
            a1[p, c] = am[m, c] + u3[c] + q3[c] + ddd_N[c]
        _cross(w3, dd_N, u3)
        for c in range(3):
            a1[p, c] += 2.0 * u3[c]
        _tmatvec(Q_map[p], Wm[m], w3)               # Q^T W_m
        _tmatvec(Q_map[p], Am[m], g3)               # Q^T A_m
        _cross(WQ[p], w3, u3)
        for c in range(3):
            W1[p, c] = w3[c] + WQ[p, c]
            A1[p, c] = g3[c] - u3[c] + AQ[p, c]
    # Inertia.
    J = mc.J_nodes
    if trap:
        _mass_times(mc.elements, mc.M_e, mc.hub_mass, a1, f_in)
        for p in range(P):
            _matvec(J[p], W1[p], w3)                # J W
            _matvec(J[p], A1[p], g3)                # J A
            _cross(W1[p], w3, u3)
            for c in range(3):
                q3[c] = g3[c] + u3[c]
            _matvec(R1[p], q3, w3)
            for c in range(3):
                m_in[p, c] = w3[c]
        for p in range(P):
            for c in range(3):
                x_arm[p, c] = x1[p, c]
    else:
        for p in range(P):
            for c in range(3):
                u3[c] = v1[p, c] - v0[p, c]
                x_arm[p, c] = 0.5 * (x0[p, c] + x1[p, c])
                arm[p, c] = 0.5 * (arm0[p, c] + arm[p, c])
            for c in range(3):
                Mx[p, c] = u3[c] / dt
        _mass_times(mc.elements, mc.M_e, mc.hub_mass, Mx, f_in)
        for p in range(P):
            _matvec(J[p], W1[p], w3)
            _matvec(R1[p], w3, g3)
            for c in range(3):
                m_in[p, c] = (g3[c] - H0[p, c]) / dt
    # Internal forces; the midpoint rotations (midpoint scheme) serve them and the loads.
    if not trap and (mc.elastic or mc.has_loads or mc.gg):
        # A node that is its own master and turns with it has R1 = z: its log(R0^T R1)
        # is the master rates' one.
        known = np.empty(P, dtype=np.bool_)
        for p in range(P):
            known[p] = mc.rot_free[p] and mc.master[p] == p and _is_identity(Q_map[p])
        _mid_rotations(R0, R1, R_ev, wk[22], known)
    f_int[:, :] = 0.0
    m_int[:, :] = 0.0
    if mc.elastic:
        _internal(mc, s0, wk, trap, R_ev, f_int, m_int)
    # Applied loads, at the instant and configuration where the equations hold.
    f_ext[:, :] = 0.0
    m_ext[:, :] = 0.0
    if mc.has_loads or mc.gg:
        if trap:
            _copy3(R1, R_ev)
        for k in range(mc.load_node.shape[0]):
            s = load_scale[k]
            if s == 0.0:
                continue
            p = mc.load_node[k]
            fr = mc.load_frame[k]
            for c in range(3):
                u3[c] = s * mc.load_force[k, c]
                q3[c] = s * mc.load_moment[k, c]
            if fr == 0:
                for c in range(3):
                    w3[c] = u3[c]
                    g3[c] = q3[c]
            else:
                pf = 0 if fr == 1 else p
                _matvec(R_ev[pf], u3, w3)
                _matvec(R_ev[pf], q3, g3)
            for c in range(3):
                f_ext[p, c] += w3[c]
                m_ext[p, c] += g3[c]
        if mc.gg:
            n2 = mc.mean_motion ** 2
            _mass_times(mc.elements, mc.M_e, mc.hub_mass, x_arm, Mx)
            for p in range(P):
                s = Mx[p, 0] * e_R[0] + Mx[p, 1] * e_R[1] + Mx[p, 2] * e_R[2]
                for c in range(3):
                    f_ext[p, c] -= n2 * (Mx[p, c] - 3.0 * s * e_R[c])
                _tmatvec(R_ev[p], e_R, w3)
                _matvec(J[p], w3, u3)
                _matvec(R_ev[p], u3, g3)           # J_N e
                _cross(e_R, g3, w3)
                for c in range(3):
                    m_ext[p, c] += 3.0 * n2 * w3[c]
    # Residual and its mapping onto the free master dofs.
    phys = 0.0
    L2 = mc.L * mc.L
    for p in range(P):
        for c in range(3):
            r_x[p, c] = f_in[p, c] + f_int[p, c] - f_ext[p, c]
            r_m[p, c] = m_in[p, c] + m_int[p, c] - m_ext[p, c]
            phys += f_in[p, c] ** 2 + f_int[p, c] ** 2 + f_ext[p, c] ** 2
            phys += (m_in[p, c] ** 2 + m_int[p, c] ** 2 + m_ext[p, c] ** 2) / L2
    terms = 1e-9 * mc.total_mass * mc.L / dt ** 2
    rn = 0.0
    for part in range(4):
        F[:, :] = 0.0
        for p in range(P):
            m = mc.master[p]
            for c in range(3):
                if part == 0:
                    u3[c] = r_x[p, c]
                    q3[c] = r_m[p, c]
                elif part == 1:
                    u3[c] = f_in[p, c]
                    q3[c] = m_in[p, c]
                elif part == 2:
                    u3[c] = f_int[p, c]
                    q3[c] = m_int[p, c]
                else:
                    u3[c] = f_ext[p, c]
                    q3[c] = m_ext[p, c]
            _cross(arm[p], u3, w3)
            for c in range(3):
                F[m, c] += u3[c]
                F[m, 3 + c] += q3[c] + w3[c]
        ss = 0.0
        for p in range(P):
            for k in range(6):
                i = mc.dof_index[p, k]
                if i >= 0:
                    val = F[p, k] * mc.res_weights[i]
                    ss += val * val
                    if part == 0:
                        r[i] = val
        if part == 0:
            rn = math.sqrt(ss)
        else:
            terms = max(terms, math.sqrt(ss))
    tol = mc.residual_tol
    roundoff = 4.0 * EPS * math.sqrt(max(r.shape[0], 1)) * math.sqrt(phys)
    # The iterate's own round-off (integrators.iterate_floor), through c_M = d a / d x.
    if trap:
        beta, _, alpha_m, alpha_f = mc.newmark
        c_M = (1.0 - alpha_m) / ((1.0 - alpha_f) * beta * dt * dt)
    else:
        c_M = 2.0 / (dt * dt)
    m_x = 0.0
    for p in range(P):
        m_x += mc.floor_m_abs[p] * math.sqrt(x1[p, 0] ** 2 + x1[p, 1] ** 2 + x1[p, 2] ** 2)
    norms[0] = rn
    norms[1] = max(terms, (mc.floor + roundoff) / tol)
    norms[2] = 1.0 if (mc.floor + roundoff) / tol > terms else 0.0
    norms[3] = EPS * c_M * (m_x + mc.floor_j_abs / mc.L)


@_internal_only
def _gather(el, x, R, xe, Re):
    """Copy the element node arrays of ``x`` (P, 3), ``R`` (P, 3, 3) into (n_el, 3, ...).

    ``el``: the model's ``elements`` (n_el, 3).
    """
    for e in range(el.shape[0]):
        for i in range(3):
            p = el[e, i]
            for a in range(3):
                xe[e, i, a] = x[p, a]
                for b in range(3):
                    Re[e, i, a, b] = R[p, a, b]


@_internal_only
def _psi_rows(R, p_mid, nodes, psi, rel, th):
    """Write ``psi_i = log(R_mid^T R_i)`` of an element's end nodes into ``psi`` (3, 3).

    The middle node's own row is zero (its relative rotation is the identity).
    """
    Rr = R[p_mid]
    for i in range(3):
        if i == 1:
            psi[1, 0] = 0.0
            psi[1, 1] = 0.0
            psi[1, 2] = 0.0
            continue
        _relative_rotation(Rr, R[nodes[i]], rel, th)
        psi[i, 0] = th[0]
        psi[i, 1] = th[1]
        psi[i, 2] = th[2]


@_internal_only
def _is_identity(Q):
    """Return True when the 3x3 ``Q`` is exactly the identity."""
    for i in range(3):
        for j in range(3):
            if Q[i, j] != (1.0 if i == j else 0.0):
                return False
    return True


@_inline
def _mid_rotations(R0, R1, out, phi, known):
    """Write each node's rotation halfway along its geodesic, ``R0 exp(log(R0^T R1)/2)``.

    ``phi`` (P, 3) holds ``log(R0^T R1)`` where ``known`` and receives it elsewhere.
    """
    rel = np.empty((3, 3))
    E = np.empty((3, 3))
    th = np.empty(3)
    for p in range(R0.shape[0]):
        if known[p]:
            for c in range(3):
                th[c] = 0.5 * phi[p, c]
            _exp(th, E)
            _matmul(R0[p], E, out[p])
            continue
        _midpoint_rotation(R0[p], R1[p], out[p], rel, th, E)
        phi[p, 0] = 2.0 * th[0]
        phi[p, 1] = 2.0 * th[1]
        phi[p, 2] = 2.0 * th[2]


@_inline
def _internal(mc, s0, wk, trap, R_mid, f_int, m_int):
    """Add the internal node forces and moments of the scheme into ``f_int``, ``m_int``.

    As ``dynamics.internal_forces`` (trapezoidal) or ``internal_forces_averaged``
    (midpoint, with the nodes' midpoint rotations ``R_mid``); fills the end strains.
    """
    x0 = s0[0]
    G0s, K0s = s0[6], s0[7]
    x1, R1 = wk[2], wk[3]
    Gam1, Kap1 = wk[13], wk[14]
    el = mc.elements
    N = mc.N
    n_gp = N.shape[0]
    xe = np.empty((3, 3))
    xm = np.empty((3, 3))
    psi = np.empty((3, 3))
    Gm = np.empty((n_gp, 3))
    Km = np.empty((n_gp, 3))
    Nm = np.empty((n_gp, 3))
    Mm = np.empty((n_gp, 3))
    rel = np.empty((3, 3))
    th = np.empty(3)
    f = np.empty((3, 3))
    mom = np.empty((3, 3))
    for e in range(el.shape[0]):
        Rg1, dx1 = wk[17][e], wk[18][e]
        Rgm, dxm = wk[19][e], wk[20][e]
        nodes = el[e]
        pm = nodes[1]
        for i in range(3):
            p = nodes[i]
            for a in range(3):
                xe[i, a] = x1[p, a]
        _psi_rows(R1, pm, nodes, psi, rel, th)
        _strains_psi(R1[pm], psi, xe, N, mc.dN_ds[e], mc.Gamma0[e], mc.K0[e], Gam1[e],
                     Kap1[e], Rg1, dx1)
        if trap:
            for g in range(n_gp):
                for c in range(3):
                    Nm[g, c] = mc.C_N[e, c] * Gam1[e, g, c]
                    Mm[g, c] = mc.C_M[e, c] * Kap1[e, g, c]
            _copy3(Rg1, Rgm)
            _copy2(dx1, dxm)
            _forces_one(Rg1, dx1, Nm, Mm, mc.wj[e], mc.dN_ds[e], N, f, mom)
        else:
            for i in range(3):
                p = nodes[i]
                for a in range(3):
                    xm[i, a] = 0.5 * (x0[p, a] + x1[p, a])
            _psi_rows(R_mid, pm, nodes, psi, rel, th)
            _strains_psi(R_mid[pm], psi, xm, N, mc.dN_ds[e], mc.Gamma0[e], mc.K0[e], Gm, Km,
                         Rgm, dxm)
            for g in range(n_gp):
                for c in range(3):
                    Nm[g, c] = mc.C_N[e, c] * 0.5 * (G0s[e, g, c] + Gam1[e, g, c])
                    Mm[g, c] = mc.C_M[e, c] * 0.5 * (K0s[e, g, c] + Kap1[e, g, c])
            _forces_one(Rgm, dxm, Nm, Mm, mc.wj[e], mc.dN_ds[e], N, f, mom)
        for i in range(3):
            p = nodes[i]
            for c in range(3):
                f_int[p, c] += f[i, c]
                m_int[p, c] += mom[i, c]


# -- the reduced tangent -----------------------------------------------------------------------
@_internal_only
def _put_border(bcol, brow, ri, cj, v):
    """Add ``v`` to entry (ri, cj) of a tree's border, where ri or cj >= ``n_band``.

    The bordered-band matrix: the leading ``n_band`` rows and columns are banded (``ab``,
    ``band_factor``'s storage); the border's columns (every row) are in ``bcol``
    (n, n_border), its rows (the band's columns) in ``brow`` (n_border, n_band). A chain has
    no border.
    """
    na = brow.shape[1]
    if cj >= na:
        bcol[ri, cj - na] += v
    else:
        brow[ri - na, cj] += v


@_internal_only
def _bordered_factor(ab, kl, mult, piv, bcol, brow):
    """Factorise the bordered-band matrix in place; return False on a zero pivot.

    ``K = [[A, B], [C, D]]`` with ``A`` banded (``ab``, factorised by ``band_factor``),
    ``[B; D]`` in ``bcol``, ``C`` in ``brow``. Afterwards ``bcol``'s leading rows hold
    ``Y = A^-1 B`` and its last ``n_border`` rows the LU factors (partial pivoting, pivots
    in ``piv[0, n_band:]``) of the Schur complement ``S = D - C Y``: the cost of the band
    factorisation plus ``n_border`` band solves (``_solve_into`` solves with it).
    """
    na = ab.shape[0]
    ok = band_factor(ab, na, kl, mult, piv)
    nb = brow.shape[0]
    if not ok or nb == 0:
        return ok
    col = np.empty(na)
    y = np.empty(na)
    for j in range(nb):
        for i in range(na):
            col[i] = bcol[i, j]
        band_solve(ab, na, kl, mult, piv, col, y)
        for i in range(na):
            bcol[i, j] = y[i]
    for i in range(nb):
        for j in range(nb):
            acc = 0.0
            for m in range(na):
                acc += brow[i, m] * bcol[m, j]
            bcol[na + i, j] -= acc
    for k in range(nb):
        p = k
        best = abs(bcol[na + k, k])
        for i in range(k + 1, nb):
            if abs(bcol[na + i, k]) > best:
                best = abs(bcol[na + i, k])
                p = i
        piv[0, na + k] = na + p
        if best == 0.0 or not math.isfinite(best):
            return False
        if p != k:
            for j in range(nb):
                tmp = bcol[na + k, j]
                bcol[na + k, j] = bcol[na + p, j]
                bcol[na + p, j] = tmp
        for i in range(k + 1, nb):
            li = bcol[na + i, k] / bcol[na + k, k]
            bcol[na + i, k] = li
            for j in range(k + 1, nb):
                bcol[na + i, j] -= li * bcol[na + k, j]
    return True


@_internal_only
def _add_block(maps, arm, p, q, B, ab, kl, C, border):
    """Add the physical 6x6 block ``B`` at nodes (p, q) as ``T_p^T B T_q`` into ``ab``.

    ``border``: None for a chain, else a tree's ``(bcol, brow)`` (``_put_border``): an
    argument, so that numba compiles the chain's version without the border's branch.

    ``T_p`` maps the master's increments onto node p's: ``dx_p = dx_m - skew(arm_p) dth_m``,
    ``dth_p = dth_m``; rows carry the residual weights. ``maps`` = (``mc.master``,
    ``mc.dof_index``, ``mc.res_weights``): the model's named tuple itself would be copied
    into every call, with its 40 arrays' reference counts (0.5 us a call here).
    ``C`` (6, 6) is a work array.
    """
    master, dof_index, res_weights = maps
    na = ab.shape[0]
    mp = master[p]
    mq = master[q]
    for i in range(6):
        for j in range(6):
            C[i, j] = B[i, j]
    if mq != q:
        # C T_q: the rotation columns get -B[:, :3] skew(arm_q).
        a0, a1, a2 = arm[q, 0], arm[q, 1], arm[q, 2]
        for i in range(6):
            b0, b1, b2 = B[i, 0], B[i, 1], B[i, 2]
            # row b of B's translation part times -skew(a): -(b x ... ) = (a x b)^T form.
            C[i, 3] += -(b1 * a2 - b2 * a1)
            C[i, 4] += -(b2 * a0 - b0 * a2)
            C[i, 5] += -(b0 * a1 - b1 * a0)
    if mp != p:
        # T_p^T C: the rotation rows get + skew(arm_p) C[:3, :].
        a0, a1, a2 = arm[p, 0], arm[p, 1], arm[p, 2]
        for j in range(6):
            c0, c1, c2 = C[0, j], C[1, j], C[2, j]
            C[3, j] += a1 * c2 - a2 * c1
            C[4, j] += a2 * c0 - a0 * c2
            C[5, j] += a0 * c1 - a1 * c0
    for i in range(6):
        ri = dof_index[mp, i]
        if ri < 0:
            continue
        wi = res_weights[ri]
        for j in range(6):
            cj = dof_index[mq, j]
            if cj < 0:
                continue
            if border is None:
                ab[ri, cj - ri + kl] += wi * C[i, j]
            elif ri < na and cj < na:
                ab[ri, cj - ri + kl] += wi * C[i, j]
            else:
                _put_border(border[0], border[1], ri, cj, wi * C[i, j])


@_internal_only
def _element_turns(el, R0, R1, trap, R_end, R_mid):
    """Write each element's middle-node rotation at the end and at the step's midpoint.

    The midpoint scheme's forces act through the midpoint geometry, so the rows of its
    tangent turn with ``R_mid``, its columns with ``R_end``; for the trapezoidal rule both
    are the end rotation. ``el``: the model's ``elements``.
    """
    rel = np.empty((3, 3))
    E = np.empty((3, 3))
    th = np.empty(3)
    for e in range(el.shape[0]):
        p = el[e, 1]
        _copy2(R1[p], R_end[e])
        if trap:
            _copy2(R1[p], R_mid[e])
        else:
            _midpoint_rotation(R0[p], R1[p], R_mid[e], rel, th, E)


@_internal_only
def _rotate_kept(el, R0, R1, trap, kept_Ke, kept_R, Ke):
    """Write the kept element tangents turned with their elements into ``Ke``.

    The internal forces are objective: turning an element's whole configuration by ``Q``
    turns its forces by ``Q``, so its tangent becomes ``Qb K Qb^T`` with ``Qb`` = diag(Q,
    ..., Q) over the six 3-vectors of its dofs. Rows turn with the geometry the forces act
    through, ``Q_row = R_mid,now R_mid,then^T``, columns with the end state's, ``Q_col =
    R_end,now R_end,then^T`` (``_element_turns``; ``kept_R[0]``, ``kept_R[1]`` hold the
    kept ``R_end``, ``R_mid``): exact for a rigid motion, and it follows the change of the
    turn within a step as the elements' rates change. Off by the strain change. ``el``: the
    model's ``elements``.
    """
    n_el = el.shape[0]
    R_end = np.empty((n_el, 3, 3))
    R_mid = np.empty((n_el, 3, 3))
    _element_turns(el, R0, R1, trap, R_end, R_mid)
    Qr = np.empty((3, 3))
    Qc = np.empty((3, 3))
    T = np.empty((3, 3))
    for e in range(n_el):
        _matmul_t(R_mid[e], kept_R[1, e], Qr)
        _matmul_t(R_end[e], kept_R[0, e], Qc)
        for bi in range(6):
            for bj in range(6):
                r0 = 3 * bi
                c0 = 3 * bj
                for i in range(3):
                    for j in range(3):
                        T[i, j] = (Qr[i, 0] * kept_Ke[e, r0, c0 + j]
                                   + Qr[i, 1] * kept_Ke[e, r0 + 1, c0 + j]
                                   + Qr[i, 2] * kept_Ke[e, r0 + 2, c0 + j])
                for i in range(3):
                    for j in range(3):
                        Ke[e, r0 + i, c0 + j] = (T[i, 0] * Qc[j, 0] + T[i, 1] * Qc[j, 1]
                                                 + T[i, 2] * Qc[j, 2])


@_internal_only
def _rotation_block(trap, J, W1, m_in, R1, c_M, c_V, dt, p, B):
    """Write node p's rotational inertia block of the tangent into ``B[3:, 3:]`` (zeroed).

    End-point schemes: ``-skew(m_in) + R (c_M J + c_V (skew(W) J - skew(J W))) R^T``;
    midpoint: ``-skew(R J W) / dt + c_M R J R^T`` (``Stepper._rotation_blocks``).
    """
    S = np.empty((3, 3))
    T1 = np.empty((3, 3))
    T2 = np.empty((3, 3))
    h3 = np.empty(3)
    w3 = np.empty(3)
    B[:, :] = 0.0
    if trap:
        _matvec(J[p], W1[p], h3)
        _skew(W1[p], S)
        _matmul(S, J[p], T1)
        _skew(h3, S)
        for i in range(3):
            for j in range(3):
                T1[i, j] = c_M * J[p, i, j] + c_V * (T1[i, j] - S[i, j])
        _skew(m_in[p], S)
        for i in range(3):
            for j in range(3):
                B[3 + i, 3 + j] = -S[i, j]
    else:
        _matvec(J[p], W1[p], w3)
        _matvec(R1[p], w3, h3)
        _skew(h3, S)
        for i in range(3):
            for j in range(3):
                B[3 + i, 3 + j] = -S[i, j] / dt
                T1[i, j] = c_M * J[p, i, j]
    _matmul(R1[p], T1, T2)
    for i in range(3):
        for j in range(3):
            B[3 + i, 3 + j] += (T2[i, 0] * R1[p, j, 0] + T2[i, 1] * R1[p, j, 1]
                                + T2[i, 2] * R1[p, j, 2])


@_inline
def _assemble(mc, s0, step, wk, buf, factor, turned, differenced, border, driven, hw):
    """Assemble and factorise the row-weighted reduced tangent at ``wk``; False if singular.

    ``buf`` = ``(Ke, xe0, Re0, xe1, Re1)``: work arrays; ``factor`` = ``(ab, mult, piv,
    kept_Ke, kept_R)``: the band matrix and its factors (``band_factor``), the kept element
    tangents. As ``Stepper._factorise`` with ``dynamics.physical_tangent`` and
    ``map_matrix``. The element tangents are built afresh (closed form, from the Gauss-point
    geometry and strains the evaluation kept in ``wk``, or differenced; kept in
    ``kept_Ke``, ``kept_R`` when ``solver.tangent_reuse`` is on), or, with ``turned``, the
    kept ones turned with their elements (``_rotate_kept``). ``differenced`` is None for the
    closed-form tangents (``newton_step`` says why it is an argument).
    """
    Ke, xe0, Re0, xe1, Re1 = buf
    ab, mult, piv, kept_Ke, kept_R = factor
    x0, R0, v0, W0, a0, A0, G0s, K0s, H0, arm0, ab0, Ab0 = s0
    dt = step[0]
    e_R = step[12]
    x1, R1, W1, arm, r_x, m_in = wk[2], wk[3], wk[5], wk[8], wk[9], wk[11]
    kl = mc.kl
    na = ab.shape[0]
    ab[:, :] = 0.0
    if border is not None:
        border[0][:, :] = 0.0
        border[1][:, :] = 0.0
    trap = mc.scheme != 1
    beta, gamma, alpha_m, alpha_f = mc.newmark
    # d a / d x and d v / d x of the end-point schemes (trapezoidal: 4/dt^2 and 2/dt).
    c_V = gamma / (beta * dt)
    if trap:
        c_K, c_M, c_arm = 1.0, (1.0 - alpha_m) / ((1.0 - alpha_f) * beta * dt * dt), 1.0
    else:
        c_K, c_M, c_arm = 0.5, 2.0 / dt ** 2, 0.5
    el = mc.elements
    n_el = el.shape[0]
    if not mc.elastic:
        Ke[:, :, :] = 0.0
    elif turned:
        _rotate_kept(el, R0, R1, trap, kept_Ke, kept_R, Ke)
    else:
        if differenced is None:
            # From the geometry and strains the evaluation at wk kept.
            spin = np.empty((x1.shape[0], 3, 3))
            if trap:
                for p in range(spin.shape[0]):
                    for i in range(3):
                        for j in range(3):
                            spin[p, i, j] = 1.0 if i == j else 0.0
            else:
                rel = np.empty((3, 3))
                for p in range(spin.shape[0]):
                    _midpoint_spin_of(wk[22][p], R0[p], wk[21][p], spin[p], rel)
            closed_form_from_geometry(wk[19], wk[20], wk[17], wk[18], wk[13], wk[14], G0s,
                                      K0s, spin, el, mc.C_N, mc.C_M, mc.N, mc.dN_ds, mc.wj,
                                      1.0 if trap else 0.5, Ke)
        elif trap:
            _gather(el, x1, R1, xe1, Re1)
            _copy3(tangent(xe1, Re1, mc.C_N, mc.C_M, mc.N, mc.dN_ds, mc.Gamma0, mc.K0, mc.wj,
                           mc.hx, mc.hth), Ke)
        else:
            _gather(el, x1, R1, xe1, Re1)
            _gather(el, x0, R0, xe0, Re0)
            _copy3(averaged_tangent(xe0, Re0, xe1, Re1, G0s, K0s, mc.C_N, mc.C_M, mc.N,
                                    mc.dN_ds, mc.Gamma0, mc.K0, mc.wj, mc.hx, mc.hth), Ke)
        if mc.tangent_reuse > 0:
            _copy3(Ke, kept_Ke)
            _element_turns(el, R0, R1, trap, kept_R[0], kept_R[1])
    maps = (mc.master, mc.dof_index, mc.res_weights)
    G = np.zeros((3, 3))
    if mc.gg:
        n2 = mc.mean_motion ** 2
        for i in range(3):
            for j in range(3):
                G[i, j] = c_K * n2 * ((1.0 if i == j else 0.0) - 3.0 * e_R[i] * e_R[j])
    B = np.empty((6, 6))
    C = np.empty((6, 6))
    MG = np.empty((3, 3))
    for e in range(n_el):
        if mc.elem_direct[e]:
            # Every node its own master or hinged with no offset (T = identity on the
            # master's dofs): scatter the 18 x 18 element matrix directly.
            red = mc.elem_red[e]
            for a in range(3):
                for b in range(3):
                    m = mc.M_e[e, a, b]
                    for i in range(3):
                        for j in range(3):
                            MG[i, j] = G[i, j] * m
                        MG[i, i] += c_M * m
                    for i in range(6):
                        ri = red[6 * a + i]
                        if ri < 0:
                            continue
                        wi = mc.res_weights[ri]
                        for j in range(6):
                            cj = red[6 * b + j]
                            if cj < 0:
                                continue
                            v = Ke[e, 6 * a + i, 6 * b + j]
                            if i < 3 and j < 3:
                                v += MG[i, j]
                            if border is None:
                                ab[ri, cj - ri + kl] += wi * v
                            elif ri < na and cj < na:
                                ab[ri, cj - ri + kl] += wi * v
                            else:
                                _put_border(border[0], border[1], ri, cj, wi * v)
            continue
        for a in range(3):
            for b in range(3):
                m = mc.M_e[e, a, b]
                for i in range(6):
                    for j in range(6):
                        B[i, j] = Ke[e, 6 * a + i, 6 * b + j]
                for i in range(3):
                    B[i, i] += c_M * m
                    for j in range(3):
                        B[i, j] += G[i, j] * m
                _add_block(maps, arm, el[e, a], el[e, b], B, ab, kl, C, border)
    # Rotational inertia blocks of every node, the hub's mass, the clamp-offset term.
    P = x1.shape[0]
    J = mc.J_nodes
    S = np.empty((3, 3))
    T1 = np.empty((3, 3))
    T2 = np.empty((3, 3))
    for p in range(P):
        _rotation_block(trap, J, W1, m_in, R1, c_M, c_V, dt, p, B)
        if p == 0 and mc.hub_mass > 0.0:
            for i in range(3):
                B[i, i] += c_M * mc.hub_mass
                for j in range(3):
                    B[i, j] += G[i, j] * mc.hub_mass
        # Rotation-only blocks (and the hub's, a master) map onto the master unchanged.
        _add_block(maps, arm, mc.master[p], mc.master[p], B, ab, kl, C, border)
    for p in range(P):
        m = mc.master[p]
        if m == p:
            continue
        # c_arm skew(r_x) skew(arm) on the master's rotation block.
        _skew(r_x[p], S)
        _skew(arm[p], T1)
        _matmul(S, T1, T2)
        B[:, :] = 0.0
        for i in range(3):
            for j in range(3):
                B[3 + i, 3 + j] = c_arm * T2[i, j]
        _add_block(maps, arm, m, m, B, ab, kl, C, border)
    if driven is not None:
        _hinge_border(mc, s0, step, wk, Ke, driven, hw, border[0], border[1],
                      (c_M, c_V, c_arm), G)
    if border is None:
        ok = band_factor(ab, ab.shape[0], kl, mult, piv)
    else:
        ok = _bordered_factor(ab, kl, mult, piv, border[0], border[1])
    return ok


# -- the slave maps at the step's end ---------------------------------------------------------
@_internal_only
def _chain_point(Qk, Wk, Ak, s, c, c_d, c_dd, d, dd, ddd, work):
    """Write the offset of the point at arc length ``s`` of a rigid bar and its rates.

    The bar starts at ``c`` (rates ``c_d``, ``c_dd``) with axes ``Qk`` turning at the
    material ``Wk``, ``Ak``: ``d = c + Qk r``, ``dd = c_d + Qk (W x r)``, ``ddd = c_dd +
    Qk (A x r + W x (W x r))`` with ``r = s e1``. The outputs may be the inputs ``c...``.
    """
    r, w_r, u, v, q, t = work[0], work[1], work[2], work[3], work[4], work[5]
    r[0] = s
    _cross(Wk, r, w_r)
    _cross(Ak, r, u)
    _cross(Wk, w_r, v)
    for i in range(3):
        q[i] = u[i] + v[i]
    _matvec(Qk, r, u)
    _matvec(Qk, w_r, v)
    _matvec(Qk, q, t)
    for i in range(3):
        d[i] = c[i] + u[i]
        dd[i] = c_d[i] + v[i]
        ddd[i] = c_dd[i] + t[i]


@_inline
def slave_maps(mc, th, th_d, th_dd):
    """Return ``(d, dd, ddd, Q, W_Q, A_Q)`` as ``dynamics.slave_maps`` (and ``rigid_chain``).

    ``th``, ``th_d``, ``th_dd``: the hinge angles [rad], rates and accelerations.
    """
    P = mc.master.shape[0]
    d = np.zeros((P, 3))
    dd = np.zeros((P, 3))
    ddd = np.zeros((P, 3))
    Q = np.empty((P, 3, 3))
    WQ = np.zeros((P, 3))
    AQ = np.zeros((P, 3))
    phi = np.empty(3)
    E = np.empty((3, 3))
    if not mc.rigid:
        _copy2(mc.d_static, d)
        _copy3(mc.Q_static, Q)
        for k in range(mc.hinge_root.shape[0]):
            p = mc.hinge_root[k]
            for c in range(3):
                phi[c] = mc.hinge_axis[k, c] * (mc.hinge_offset[k] + th[k])
                WQ[p, c] = th_d[k] * mc.hinge_axis[k, c]
                AQ[p, c] = th_dd[k] * mc.hinge_axis[k, c]
            _exp(phi, Q[p])
            if mc.hinge_on_hub[k]:
                # A hub hinge turns the root frame dcm_BS about its axis.
                _matmul(mc.Q_static[p], Q[p], E)
                _copy2(E, Q[p])
        return d, dd, ddd, Q, WQ, AQ
    # The rigid tree (model.rigid_chain): every bar node on the base, bar after bar.
    for p in range(P):
        for i in range(3):
            for j in range(3):
                Q[p, i, j] = 1.0 if i == j else 0.0
    cpos = mc.root_point.copy()
    c_d = np.zeros(3)
    c_dd = np.zeros(3)
    Qk = mc.dcm_first.copy()
    Wk = np.zeros(3)
    Ak = np.zeros(3)
    Qn = np.empty((3, 3))
    w_in = np.empty(3)
    u = np.empty(3)
    v = np.empty(3)
    work = np.zeros((6, 3))
    for k in range(mc.bar_start.shape[0]):
        if k > 0 and not mc.bar_link[k]:
            q = mc.bar_attach[k]
            for c in range(3):
                if q < 0:
                    cpos[c] = mc.bar_base_point[k, c]
                    c_d[c] = 0.0
                    c_dd[c] = 0.0
                    Wk[c] = 0.0
                    Ak[c] = 0.0
                else:
                    cpos[c] = d[q, c]
                    c_d[c] = dd[q, c]
                    c_dd[c] = ddd[q, c]
                    Wk[c] = WQ[q, c]
                    Ak[c] = AQ[q, c]
            if q < 0:
                _copy2(mc.bar_base_dcm[k], Qk)
            else:
                _copy2(Q[q], Qk)
        h = mc.bar_hinge[k]
        if h >= 0:
            a = mc.hinge_axis[h]
            for c in range(3):
                phi[c] = a[c] * (mc.hinge_offset[h] + th[h])
            _exp(phi, E)
            _tmatvec(E, Wk, w_in)
            _tmatvec(E, Ak, u)
            _cross(a, w_in, v)
            for c in range(3):
                Ak[c] = u[c] - th_d[h] * v[c] + th_dd[h] * a[c]
                Wk[c] = w_in[c] + th_d[h] * a[c]
            _matmul(Qk, E, Qn)
            _copy2(Qn, Qk)
        n = mc.bar_count[k]
        length = mc.bar_lengths[k]
        step = length / (n - 1)
        for i in range(n):
            p = mc.bar_start[k] + i
            _chain_point(Qk, Wk, Ak, i * step, cpos, c_d, c_dd, d[p], dd[p], ddd[p], work)
            for c in range(3):
                WQ[p, c] = Wk[c]
                AQ[p, c] = Ak[c]
            _copy2(Qk, Q[p])
        _chain_point(Qk, Wk, Ak, length, cpos, c_d, c_dd, cpos, c_d, c_dd, work)
    return d, dd, ddd, Q, WQ, AQ


# -- the Newton loop ---------------------------------------------------------------------------
@_inline
def _apply(dof_index, zx, zR, dz, nx, nR):
    """Write the iterate ``z + dz`` into ``nx``, ``nR`` (spatial spin on the rotations).

    ``dof_index``: the model's (P, 6) index of each node's free dofs (-1: fixed).
    """
    P = zx.shape[0]
    phi = np.empty(3)
    E = np.empty((3, 3))
    for p in range(P):
        for c in range(3):
            i = dof_index[p, c]
            nx[p, c] = zx[p, c] + (dz[i] if i >= 0 else 0.0)
            j = dof_index[p, 3 + c]
            phi[c] = dz[j] if j >= 0 else 0.0
        if phi[0] == 0.0 and phi[1] == 0.0 and phi[2] == 0.0:
            _copy2(zR[p], nR[p])
        else:
            _exp(phi, E)
            _matmul(E, zR[p], nR[p])


@_inline
def _distance(tr_free, rot_free, L, x0, R0, zx, zR):
    """Return the weighted norm of ``z - z_n`` (``Stepper._distance``).

    ``tr_free``, ``rot_free``, ``L``: the model's.
    """
    s = 0.0
    rel = np.empty((3, 3))
    th = np.empty(3)
    for p in range(zx.shape[0]):
        if tr_free[p]:
            for c in range(3):
                s += (zx[p, c] - x0[p, c]) ** 2
        if rot_free[p]:
            _relative_rotation(R0[p], zR[p], rel, th)
            s += (th[0] ** 2 + th[1] ** 2 + th[2] ** 2) * L * L
    return math.sqrt(s)


@_inline
def _predict(predictor, scheme, hub_fixed, s0, dt, c_ex, a_prev, A_prev, zx, zR):
    """Write the predictor into ``zx``, ``zR`` (``Stepper._predict``).

    ``predictor``: 0 constant, 1 the report's, 2 second order, 3 extrapolated (the new
    acceleration ``a + c_ex (a - a_prev)``, ``Stepper._extrapolation``); ``scheme``,
    ``hub_fixed``: the model's.
    """
    x0, R0, v0, W0, a0, A0 = s0[0], s0[1], s0[2], s0[3], s0[4], s0[5]
    P = x0.shape[0]
    if predictor == 0:
        _copy2(x0, zx)
        _copy3(R0, zR)
        return
    phi = np.empty(3)
    E = np.empty((3, 3))
    h = (0.25 if predictor == 1 else 0.5) * dt ** 2
    # The extrapolated acceleration over the step: the new one (midpoint scheme) or the
    # mean of the old and new (trapezoidal rule).
    w_new = 0.5 if scheme != 1 else 1.0
    for p in range(P):
        for c in range(3):
            ap = a0[p, c]
            Ap = A0[p, c]
            if predictor == 3:
                ap += w_new * c_ex * (a0[p, c] - a_prev[p, c])
                Ap += w_new * c_ex * (A0[p, c] - A_prev[p, c])
            zx[p, c] = x0[p, c] + dt * v0[p, c] + h * ap
            phi[c] = dt * W0[p, c] + h * Ap
        _exp(phi, E)
        _matmul(R0[p], E, zR[p])
    if hub_fixed:
        for c in range(3):
            zx[0, c] = x0[0, c]


@_internal_only
def _border_solve(bcol, brow, piv, r, dz):
    """Finish a bordered-band solve: ``dz`` holds ``A^-1 r_a`` in its leading rows.

    ``z_b = S^-1 (r_b - C A^-1 r_a)``, then ``z_a = A^-1 r_a - Y z_b``
    (``_bordered_factor``'s factors).
    """
    na = brow.shape[1]
    nb = brow.shape[0]
    # The border (``_bordered_factor``): z_b = S^-1 (r_b - C A^-1 r_a), z_a -= Y z_b.
    zb = np.empty(nb)
    for i in range(nb):
        acc = r[na + i]
        for m in range(na):
            acc -= brow[i, m] * dz[m]
        zb[i] = acc
    for k in range(nb):
        p = piv[0, na + k] - na
        if p != k:
            tmp = zb[k]
            zb[k] = zb[p]
            zb[p] = tmp
        for i in range(k + 1, nb):
            zb[i] -= bcol[na + i, k] * zb[k]
    for k in range(nb - 1, -1, -1):
        acc = zb[k]
        for j in range(k + 1, nb):
            acc -= bcol[na + k, j] * zb[j]
        zb[k] = acc / bcol[na + k, k]
    for i in range(na):
        acc = dz[i]
        for j in range(nb):
            acc -= bcol[i, j] * zb[j]
        dz[i] = acc
    for i in range(nb):
        dz[na + i] = zb[i]


@_inline
def _solve_into(kl, factor, ok, r, dz, border):
    """``dz = -K^-1 r`` with the factors, or NaN when the factorisation failed."""
    if not ok:
        dz[:] = np.nan
        return
    ab, mult, piv = factor[0], factor[1], factor[2]
    band_solve(ab, ab.shape[0], kl, mult, piv, r, dz)
    if border is not None:
        _border_solve(border[0], border[1], piv, r, dz)
    for i in range(dz.shape[0]):
        dz[i] = -dz[i]


@_inline
def _all_finite(v):
    for i in range(v.shape[0]):
        if not math.isfinite(v[i]):
            return False
    return True


@_inline
def _turn(a, R0, R1):
    """Return ``log(R0[0]^T R1[0]) . a`` [rad] (``a``: the deployment axis)."""
    rel = np.empty((3, 3))
    th = np.empty(3)
    _relative_rotation(R0[0], R1[0], rel, th)
    return th[0] * a[0] + th[1] * a[1] + th[2] * a[2]


@_inline
def _result(code, its, n_fresh, wk, R0, deploy_axis):
    """Return ``newton_step``'s result: the node vectors of ``wk`` packed in one array.

    ``newton_step`` returns it from one place: each call site of a function (inlined or not)
    compiles its arguments' reference counting and unpacking again (the 25 arrays of ``wk``
    here). Flags and codes are passed as variables, not literals: numba compiles a called
    function once per distinct literal argument.
    """
    P = wk[2].shape[0]
    out = np.empty((10, P, 3))
    for k, src in enumerate((wk[2], wk[4], wk[5], wk[6], wk[7], wk[9], wk[10], wk[12],
                             wk[23], wk[24])):
        _copy2(src, out[k])
    return code, its, n_fresh, _turn(deploy_axis, R0, wk[3]), out, wk[3], wk[13], wk[14]


# -- driven hinges (solver.driven) -------------------------------------------------------------
# ``driven`` = (free, hs0, in_hinge, prm, th_fixed, out): the free hinges' indices (n_h,);
# every hinge's (angle, rate, accel, pseudo-accel) at the start (4, n_hinges); per node and
# free hinge, whether the node turns with it (P, n_h); the drives' parameters (n_h, 14:
# stiffness, free angle, damping, friction torque and rate, the motor's commanded torque,
# its limit and no-load speed, has a motor, has stops, their stiffness and damping, the
# limits); the other hinges' (angle, rate, accel) at the step's end (3, n_hinges); and
# ``out`` (7, n_h), which receives the free hinges' angle, rate, accel, pseudo-accel and
# drive torque (whole, dissipative, motor) of the accepted iterate.
# ``hw`` = (zth, th, th_d, th_dd, ab, tau): one work set's hinge iterate (n_h,), every
# hinge's motion (n_hinges,) and the free hinges' torques (3, n_h).
@_internal_only
def _drive_parts(prm, j, ang, rate, out):
    """Write drive j's torque, its dissipative and its motor part into ``out`` (3,).

    ``scenario.drives.Drive.torque`` with the motor's torque ``prm[j, 5]`` given.
    """
    push = 0.0
    if prm[j, 9] != 0.0:
        if ang > prm[j, 13]:
            push = -prm[j, 10] * (ang - prm[j, 13])
        elif ang < prm[j, 12]:
            push = -prm[j, 10] * (ang - prm[j, 12])
    cons = -prm[j, 0] * (ang - prm[j, 1]) + push
    dis = -prm[j, 2] * rate
    if prm[j, 3] > 0.0:
        dis -= prm[j, 3] * math.tanh(rate / prm[j, 4])
    if push < 0.0:
        dis += min(0.0, push - prm[j, 11] * rate) - push
    elif push > 0.0:
        dis += max(0.0, push - prm[j, 11] * rate) - push
    mot = 0.0
    if prm[j, 8] != 0.0:
        lim = prm[j, 6]
        mot = min(max(prm[j, 5], -lim), lim)
        wmax = prm[j, 7]
        if math.isfinite(wmax) and mot * rate > 0.0:
            mot *= max(0.0, 1.0 - abs(rate) / wmax)
    out[0] = cons + dis + mot
    out[1] = dis
    out[2] = mot


@_internal_only
def _drive_slope(prm, j, ang, rate, dang, drate):
    """Return ``d tau / d theta_1`` of drive j (``DrivenStepper._drive_slope``)."""
    t3 = np.empty(3)
    h = 1e-7 * max(1.0, abs(ang))
    g = 1e-7 * max(1.0, abs(rate))
    _drive_parts(prm, j, ang + h, rate, t3)
    tp = t3[0]
    _drive_parts(prm, j, ang - h, rate, t3)
    t_a = (tp - t3[0]) / (2 * h)
    _drive_parts(prm, j, ang, rate + g, t3)
    tp = t3[0]
    _drive_parts(prm, j, ang, rate - g, t3)
    t_r = (tp - t3[0]) / (2 * g)
    return t_a * dang + t_r * drate


@_internal_only
def _hinge_motion(scheme, newmark, dt, driven, hw):
    """Write every hinge's motion at the step's end from the free hinges' iterate."""
    free, hs0, th_fixed = driven[0], driven[1], driven[4]
    zth, th, th_d, th_dd, ab = hw[0], hw[1], hw[2], hw[3], hw[4]
    for k in range(th.shape[0]):
        th[k] = th_fixed[0, k]
        th_d[k] = th_fixed[1, k]
        th_dd[k] = th_fixed[2, k]
        ab[k] = th_fixed[2, k]
    for j in range(free.shape[0]):
        k = free[j]
        dq = zth[j] - hs0[0, k]
        if scheme != 1:
            ab[k], th_d[k], th_dd[k] = _newmark(dq, hs0[1, k], hs0[3, k], hs0[2, k], dt,
                                                newmark)
        else:
            th_d[k] = 2.0 / dt * dq - hs0[1, k]
            th_dd[k] = (th_d[k] - hs0[1, k]) / dt
            ab[k] = th_dd[k]
        th[k] = zth[j]


@_internal_only
def _hinge_axis(mc, s0, wk, k, end, a):
    """Write free hinge k's axis in N into ``a``: at the end (``end``) or where it holds."""
    p = mc.hinge_root[k]
    R = np.empty((3, 3))
    if end or mc.scheme != 1:
        _copy2(wk[3][p], R)
    else:
        rel = np.empty((3, 3))
        th = np.empty(3)
        E = np.empty((3, 3))
        _midpoint_rotation(s0[1][p], wk[3][p], R, rel, th, E)
    _matvec(R, mc.hinge_axis[k], a)


@_internal_only
def _evaluate_driven(mc, s0, step_in, wk, tmp, driven, hw):
    """``_evaluate`` with the free hinges' iterate in ``hw``; add their residual rows.

    As ``DrivenStepper._evaluate``: the slave maps of the iterate's hinge motion, then
    ``Q_k - tau_k`` (over L) per free hinge, appended after the masters' rows; the norm and
    the force scale take them in.
    """
    dt = step_in[0]
    _hinge_motion(mc.scheme, mc.newmark, dt, driven, hw)
    d_map, dd_map, ddd_map, Q_map, WQ, AQ = slave_maps(mc, hw[1], hw[2], hw[3])
    step = (dt, step_in[1], d_map, dd_map, ddd_map, Q_map, WQ, AQ, step_in[8], step_in[9],
            step_in[10], step_in[11], step_in[12])
    _evaluate(mc, s0, step, wk, tmp)
    free, hs0, in_hinge, prm = driven[0], driven[1], driven[2], driven[3]
    th, th_d, tau = hw[1], hw[2], hw[5]
    r_x, r_m, x_arm, r, norms = wk[9], wk[10], wk[12], wk[15], wk[16]
    n = mc.res_weights.shape[0]
    a = np.empty(3)
    acc = np.empty(3)
    d3 = np.empty(3)
    c3 = np.empty(3)
    t3 = np.empty(3)
    ss = 0.0
    qmax = 0.0
    tmax = 0.0
    for j in range(free.shape[0]):
        k = free[j]
        p = mc.hinge_root[k]
        _hinge_axis(mc, s0, wk, k, False, a)
        acc[:] = 0.0
        for q in range(in_hinge.shape[0]):
            if in_hinge[q, j]:
                for c in range(3):
                    d3[c] = x_arm[q, c] - x_arm[p, c]
                _cross(d3, r_x[q], c3)
                for c in range(3):
                    acc[c] += r_m[q, c] + c3[c]
        Q = a[0] * acc[0] + a[1] * acc[1] + a[2] * acc[2]
        if mc.scheme != 1:
            ang, rate = th[k], th_d[k]
        else:
            ang = 0.5 * (hs0[0, k] + th[k])
            rate = (th[k] - hs0[0, k]) / dt
        _drive_parts(prm, j, ang, rate, t3)
        for c in range(3):
            tau[c, j] = t3[c]
        r[n + j] = (Q - t3[0]) / mc.L
        ss += r[n + j] ** 2
        qmax = max(qmax, abs(Q))
        tmax = max(tmax, abs(t3[0]))
    norms[0] = math.sqrt(norms[0] ** 2 + ss)
    norms[1] = max(norms[1], qmax / mc.L, tmax / mc.L)


@_internal_only
def _hinge_vectors(mc, s0, wk, driven, end, Jv):
    """Write every node's motion per unit free-hinge angle into ``Jv`` (n_h, P, 6).

    ``[a x (x_q - x_root); a]`` for the nodes that turn with the hinge (``end``: the end
    geometry; else where the equations hold, the midpoint positions for the midpoint
    scheme), zero elsewhere.
    """
    free, in_hinge = driven[0], driven[2]
    x = wk[2] if end else wk[12]
    a = np.empty(3)
    d3 = np.empty(3)
    c3 = np.empty(3)
    Jv[:, :, :] = 0.0
    for j in range(free.shape[0]):
        k = free[j]
        p = mc.hinge_root[k]
        _hinge_axis(mc, s0, wk, k, end, a)
        for q in range(in_hinge.shape[0]):
            if in_hinge[q, j]:
                for c in range(3):
                    d3[c] = x[q, c] - x[p, c]
                _cross(a, d3, c3)
                for c in range(3):
                    Jv[j, q, c] = c3[c]
                    Jv[j, q, 3 + c] = a[c]


@_internal_only
def _onto_master(a, v):
    """Map a slave node's 6-vector onto its master's dofs: ``v[3:] += a x v[:3]``.

    ``a``: the node's lever arm (``T``'s rotation columns are ``-skew(a)`` on the
    translation rows).
    """
    v0, v1, v2 = v[0], v[1], v[2]
    v[3] += a[1] * v2 - a[2] * v1
    v[4] += a[2] * v0 - a[0] * v2
    v[5] += a[0] * v1 - a[1] * v0


@_internal_only
def _hinge_block(mc, arm, p, q, B, Jr, Jc, rows, cols, n):
    """Add the physical block ``B`` at nodes (p, q) to the free hinges' rows and columns.

    Rows (unweighted; ``_hinge_border`` weights them): ``J_p^T B T_q`` onto q's master;
    columns (weighted as the residual): ``T_p^T B J_q`` onto p's master, and ``J_p^T B
    J_q`` on the hinges' own rows (the end geometry on both sides, ``Jc``).
    """
    n_h = Jr.shape[0]
    mp = mc.master[p]
    mq = mc.master[q]
    v = np.empty(6)
    u = np.empty(6)
    for j in range(n_h):
        if Jr[j, p, 3] != 0.0 or Jr[j, p, 4] != 0.0 or Jr[j, p, 5] != 0.0:
            for c in range(6):
                acc = 0.0
                for i in range(6):
                    acc += Jr[j, p, i] * B[i, c]
                v[c] = acc
            if mq != q:
                _onto_master(arm[q], v)
            for c in range(6):
                cj = mc.dof_index[mq, c]
                if cj >= 0:
                    rows[j, cj] += v[c]
        if Jc[j, q, 3] != 0.0 or Jc[j, q, 4] != 0.0 or Jc[j, q, 5] != 0.0:
            for i in range(6):
                acc = 0.0
                for c in range(6):
                    acc += B[i, c] * Jc[j, q, c]
                u[i] = acc
            for jj in range(n_h):
                if Jc[jj, p, 3] != 0.0 or Jc[jj, p, 4] != 0.0 or Jc[jj, p, 5] != 0.0:
                    acc = 0.0
                    for i in range(6):
                        acc += Jc[jj, p, i] * u[i]
                    cols[n + jj, j] += acc / mc.L
            if mp != p:
                _onto_master(arm[p], u)
            for i in range(6):
                ri = mc.dof_index[mp, i]
                if ri >= 0:
                    cols[ri, j] += mc.res_weights[ri] * u[i]


@_internal_only
def _hinge_border(mc, s0, step, wk, Ke, driven, hw, bcol, brow, coefficients, G):
    """Add the free hinges' rows and columns of the tangent into the border.

    ``coefficients`` = ``(c_M, c_V, c_arm)`` and ``G`` (the gravity gradient's stiffness,
    3x3) as ``_assemble`` has them.

    As ``DrivenStepper._tangent`` and ``_columns``: ``J^T K T``, ``T^T K J`` and ``J^T K
    J`` over the element blocks (stiffness, mass, gravity gradient) and the nodes'
    rotational inertia, the turn of the axis and the lever arms with the master, the
    rigid model's lever arms turning with the hinge, and the drive's slope.
    """
    free, hs0, in_hinge, prm = driven[0], driven[1], driven[2], driven[3]
    n_h = free.shape[0]
    n = mc.res_weights.shape[0]
    P = wk[2].shape[0]
    dt = step[0]
    trap = mc.scheme != 1
    c_M, c_V, c_arm = coefficients
    Jr = np.empty((n_h, P, 6))
    Jc = np.empty((n_h, P, 6))
    _hinge_vectors(mc, s0, wk, driven, False, Jr)
    _hinge_vectors(mc, s0, wk, driven, True, Jc)
    rows = np.zeros((n_h, n + n_h))
    cols = np.zeros((n + n_h, n_h))
    arm = wk[8]
    el = mc.elements
    B = np.empty((6, 6))
    for e in range(el.shape[0]):
        for a_ in range(3):
            for b_ in range(3):
                p = el[e, a_]
                q = el[e, b_]
                m = mc.M_e[e, a_, b_]
                for i in range(6):
                    for j in range(6):
                        B[i, j] = Ke[e, 6 * a_ + i, 6 * b_ + j] if mc.elastic else 0.0
                for i in range(3):
                    B[i, i] += c_M * m
                    for j in range(3):
                        B[i, j] += G[i, j] * m
                _hinge_block(mc, arm, p, q, B, Jr, Jc, rows, cols, n)
    for p in range(P):
        _rotation_block(trap, mc.J_nodes, wk[5], wk[11], wk[3], c_M, c_V, dt, p, B)
        _hinge_block(mc, arm, p, p, B, Jr, Jc, rows, cols, n)
    r_x, r_m = wk[9], wk[10]
    a = np.empty(3)
    g3 = np.empty(3)
    c3 = np.empty(3)
    d3 = np.empty(3)
    for j in range(n_h):
        k = free[j]
        root = mc.hinge_root[k]
        _hinge_axis(mc, s0, wk, k, False, a)
        # The axis and the lever arms turn with the master of the hinge's nodes.
        g3[:] = 0.0
        for q in range(P):
            if in_hinge[q, j]:
                for c in range(3):
                    d3[c] = Jr[j, q, c]
                _cross(d3, r_x[q], c3)
                for c in range(3):
                    g3[c] += c3[c]
                _cross(a, r_m[q], c3)
                for c in range(3):
                    g3[c] += c3[c]
        mr = mc.master[root]
        for c in range(3):
            cj = mc.dof_index[mr, 3 + c]
            if cj >= 0:
                rows[j, cj] += c_arm * g3[c]
        if mc.rigid:
            g3[:] = 0.0
            geo = 0.0
            for q in range(P):
                if in_hinge[q, j]:
                    for c in range(3):
                        d3[c] = Jc[j, q, c]
                    _cross(d3, r_x[q], c3)
                    for c in range(3):
                        g3[c] += c3[c]
                    for c in range(3):
                        d3[c] = Jr[j, q, c]
                    _cross(d3, r_x[q], c3)
                    geo += a[0] * c3[0] + a[1] * c3[1] + a[2] * c3[2]
            mq = mc.master[root]
            for c in range(3):
                ri = mc.dof_index[mq, 3 + c]
                if ri >= 0:
                    cols[ri, j] += c_arm * g3[c] / mc.L
            cols[n + j, j] += c_arm * geo / mc.L
        th, th_d = hw[1], hw[2]
        if trap:
            slope = _drive_slope(prm, j, th[k], th_d[k], 1.0, c_V)
        else:
            slope = _drive_slope(prm, j, 0.5 * (hs0[0, k] + th[k]),
                                 (th[k] - hs0[0, k]) / dt, 0.5, 1.0 / dt)
        cols[n + j, j] -= slope / mc.L
    for j in range(n_h):
        for c in range(n):
            if rows[j, c] != 0.0:
                _put_border(bcol, brow, n + j, c, rows[j, c] / mc.L)
        for i in range(n + n_h):
            if cols[i, j] != 0.0:
                _put_border(bcol, brow, i, n + j, cols[i, j])


@njit(cache=True)
def newton_step(mc_fields, s0, step, kept, use_kept, hist, differenced, border, driven):
    """Run the Newton iteration of one step; return ``(code, its, n_fresh, turn, ...)``.

    ``mc_fields``: the fields of the ``CompiledModel`` as a plain tuple (numba types a plain
    tuple argument in half the time of a named tuple: 3 against 6.5 us a call here); the
    named tuple ``mc`` is rebuilt inside, at no cost. ``differenced``: None for the
    closed-form element tangents (``solver.element_tangent``), True for the differenced
    ones. An argument, not a field of ``mc``, so that numba compiles the step once for each
    and leaves the other's code out (it prunes a branch on ``argument is None`` before
    typing): the first start with the default closed-form tangents does not compile the
    two difference tangents.

    ``s0`` = ``(x, R, v, W, a, A, Gamma, K, a_bar, A_bar)`` of the start (``Gamma``, ``K``
    the element strains, zeros for the rigid model; ``a_bar``, ``A_bar`` the
    pseudo-accelerations of generalized-alpha, equal to ``a``, ``A`` otherwise);
    ``step`` = ``(dt, t_eval, th, th_d, th_dd, hub_motion, load_scale, e_R, c_ex, a_prev,
    A_prev)``: the hinge angles, rates and
    accelerations and the prescribed hub angle, rate and acceleration at the step's end
    (zeros when the hub turns freely), the load factors and the orbit's radial direction
    at the instant where the equations hold, and the extrapolated predictor's factor and
    previous accelerations (``compiled.path.CompiledPath.try_step`` builds both).

    ``border``: None for a chain, else the border of a tree's bordered-band tangent
    ``(bcol, brow)`` (``_bordered_factor``), kept with ``kept`` (an argument, as
    ``differenced``: the chain's step is compiled without the border's code).

    ``driven``: None without free hinges, else their data (the tuple above
    ``_drive_parts``): their angles are unknowns after the masters' (in the border, which
    is then never None), their rows the virtual work along each hinge (``solver.driven``),
    and ``driven[5]`` receives their motion and torques.

    ``kept`` is the (band, multipliers, pivots) factor kept from earlier steps: used when
    ``use_kept`` (``solver.tangent_reuse``), and overwritten by every fresh factorisation
    when ``mc.tangent_reuse > 0``. ``hist`` receives the residual norms (a count of them
    is ``iterations + 1``, or ``+ 2`` after the increment test). ``code`` is one of the
    module's reason codes; ``its`` counts the linear solves, ``n_fresh`` the
    factorisations, ``turn`` [rad] is the hub's rotation over the step about the deployment
    axis (``log(R_n^T R_n+1)`` of node 0 projected on it). Then the last evaluation (the
    state at the step's end): ``nodes`` (10, P, 3) = x, v, W, a, A, r_x, r_m, x_arm, a_bar,
    A_bar; ``R`` (P, 3, 3); the end strains ``Gamma``, ``K``.
    """
    mc = CompiledModel(*mc_fields)
    x0, R0, v0, W0 = s0[0], s0[1], s0[2], s0[3]
    P = x0.shape[0]
    n_el = mc.elements.shape[0]
    n_gp = mc.N.shape[0]
    n = mc.res_weights.shape[0]
    if driven is None:
        n_h = 0
    else:
        n_h = driven[0].shape[0]
    n_tot = n + n_h
    dt, t_eval, th, th_d, th_dd, hub_motion, load_scale, e_R, c_ex, a_prev, A_prev = step
    d_map, dd_map, ddd_map, Q_map, WQ, AQ = slave_maps(mc, th, th_d, th_dd)
    Rh = np.empty((3, 3))
    Wh = np.empty(3)
    Ah = np.empty(3)
    phi = np.empty(3)
    E = np.empty((3, 3))
    for c in range(3):
        phi[c] = mc.hub_axis[c] * hub_motion[0]
        Wh[c] = mc.hub_axis[c] * hub_motion[1]
        Ah[c] = mc.hub_axis[c] * hub_motion[2]
    _exp(phi, E)
    _matmul(mc.hub_R0, E, Rh)
    step = (dt, t_eval, d_map, dd_map, ddd_map, Q_map, WQ, AQ, Rh, Wh, Ah, load_scale, e_R)
    # The start's spatial angular momenta R J W and lever arms x - x_master.
    H0 = np.empty((P, 3))
    arm0 = np.empty((P, 3))
    w3 = np.empty(3)
    for p in range(P):
        _matvec(mc.J_nodes[p], W0[p], w3)
        _matvec(R0[p], w3, H0[p])
        for c in range(3):
            arm0[p, c] = x0[p, c] - x0[mc.master[p], c]
    s0 = (x0, R0, v0, W0, s0[4], s0[5], s0[6], s0[7], H0, arm0, s0[8], s0[9])
    wk = _make_work(P, n_el, n_gp, n_tot)
    wn = _make_work(P, n_el, n_gp, n_tot)
    n_hinges = th.shape[0]
    hk = (np.empty(n_h), np.empty(n_hinges), np.empty(n_hinges), np.empty(n_hinges),
          np.empty(n_hinges), np.empty((3, n_h)))
    hn = (np.empty(n_h), np.empty(n_hinges), np.empty(n_hinges), np.empty(n_hinges),
          np.empty(n_hinges), np.empty((3, n_h)))
    tmp = (np.empty((P, 3)), np.empty((P, 3)), np.empty((P, 3)), np.empty((P, 3)),
           np.empty((P, 3)), np.empty((P, 3)), np.empty((P, 3)), np.empty((P, 3)),
           np.empty((P, 3)), np.empty((P, 3, 3)), np.empty((P, 3)), np.empty((P, 6)))
    buf = (np.empty((n_el, 18, 18)), np.empty((n_el, 3, 3)), np.empty((n_el, 3, 3, 3)),
           np.empty((n_el, 3, 3)), np.empty((n_el, 3, 3, 3)))
    if mc.tangent_reuse > 0:
        own = kept
    else:
        na = mc.n_band
        own = (np.empty((na, 3 * mc.kl + 1)), np.empty((na, mc.kl)),
               np.empty((2, n_tot), np.int64), np.empty((0, 18, 18)), np.empty((2, 0, 3, 3)))
    dz = np.empty(n_tot)
    iw = mc.inc_weights
    _predict(mc.predictor, mc.scheme, mc.hub_fixed, s0, dt, c_ex, a_prev, A_prev, wk[0],
             wk[1])
    if driven is None:
        _evaluate(mc, s0, step, wk, tmp)
    else:
        # First order (DrivenStepper._predict).
        for j in range(n_h):
            k = driven[0][j]
            hk[0][j] = driven[1][0, k] + dt * driven[1][1, k]
        _evaluate_driven(mc, s0, step, wk, tmp, driven, hk)
    n_fresh = 0
    have_kept = use_kept
    kept_ok = True
    refresh = use_kept
    n_hist = 0
    ratio_last = 0.0
    # The outcome (one exit: ``_result``'s docstring says why).
    code = FAIL_ITERATIONS
    its = mc.max_iterations
    for it in range(mc.max_iterations + 1):
        rn = wk[16][0]
        scale = wk[16][1]
        hist[n_hist] = rn
        n_hist += 1
        if not math.isfinite(rn):
            code, its = FAIL_NONFINITE_RESIDUAL, it
            break
        if rn <= mc.residual_tol * scale and (
                wk[16][2] == 0.0 or it == 0 or ratio_last * ratio_last <= mc.residual_tol):
            # Below a tolerance that round-off raised: converged at the floor.
            code = CONVERGED_RESIDUAL if wk[16][2] == 0.0 else CONVERGED_FLOOR
            its = it
            break
        if it > 0 and rn >= 0.5 * hist[n_hist - 2] and (
                rn <= STALL_FACTOR * max(mc.residual_tol * scale, wk[16][3])
                or (ratio_last < 1e-12 and rn <= FLOOR_LIMIT * scale)):
            code, its = CONVERGED_FLOOR, it
            break
        if it == mc.max_iterations:
            break
        # With a kept factor, first a solve with it and, when that does not contract the
        # residual, a second with a fresh factorisation; else one fresh solve. Written as a
        # loop of at most two passes, so that each call has one place (``_result``).
        fresh = not have_kept
        for attempt in range(2):
            turned = not fresh and attempt == 0
            if turned and not refresh:
                ok = kept_ok
            else:
                # Turned: the kept element tangents turned with the elements, the rest of
                # the tangent (inertia, loads, clamp terms) exact here: refactorised once a
                # step.
                ok = _assemble(mc, s0, step, wk, buf, own, turned, differenced, border,
                               driven, hk)
                if turned:
                    refresh = False
                else:
                    n_fresh += 1
                if turned or attempt == 1:
                    kept_ok = ok
                elif mc.tangent_reuse > 0 or mc.once_per_step:
                    have_kept = True
                    kept_ok = ok
            _solve_into(mc.kl, own, ok, wk[15], dz, border)
            good = _all_finite(dz)
            if good:
                _apply(mc.dof_index, wk[0], wk[1], dz, wn[0], wn[1])
                if driven is None:
                    _evaluate(mc, s0, step, wn, tmp)
                else:
                    for j in range(n_h):
                        hn[0][j] = hk[0][j] + dz[n + j]
                    _evaluate_driven(mc, s0, step, wn, tmp, driven, hn)
            if fresh or attempt == 1 or (good and wn[16][0] <= CONTRACTION * rn):
                break
        if not good:
            code, its = FAIL_NONFINITE_INCREMENT, it + 1
            break
        wk, wn = wn, wk
        hk, hn = hn, hk
        s = 0.0
        for i in range(n):
            s += (dz[i] * iw[i]) ** 2
        dist = _distance(mc.tr_free, mc.rot_free, mc.L, x0, R0, wk[0], wk[1])
        if driven is not None:
            dh = 0.0
            for j in range(n_h):
                s += (dz[n + j] * mc.L) ** 2
                dh += ((hk[0][j] - driven[1][0, driven[0][j]]) * mc.L) ** 2
            dist = math.sqrt(dist ** 2 + dh)
        ratio_last = math.sqrt(s) / max(dist, 1e-300)
        if mc.increment_test and ratio_last < mc.increment_tol:
            rn = wk[16][0]
            hist[n_hist] = rn
            if math.isfinite(rn):
                code, its = CONVERGED_INCREMENT, it + 1
            else:
                code, its = FAIL_NONFINITE_RESIDUAL, it + 1
            break
    if driven is not None:
        out = driven[5]
        for j in range(n_h):
            k = driven[0][j]
            out[0, j] = hk[0][j]
            out[1, j] = hk[2][k]
            out[2, j] = hk[3][k]
            out[3, j] = hk[4][k]
            for c in range(3):
                out[4 + c, j] = hk[5][c, j]
    return _result(code, its, n_fresh, wk, R0, mc.deploy_axis)


# The name the callers used when the model's fields were repacked by a function of their own.
newton_step_packed = newton_step
