"""The time-discretisation formulas of the three schemes (``integrators`` module docstring).

``newmark_parameters``: ``(beta, gamma, alpha_m, alpha_f)`` of the end-point schemes (the
trapezoidal rule and generalized-alpha); ``newmark_update``: their rates from a
configuration increment; ``midpoint_update``: the implicit midpoint scheme's;
``tangent_coefficients``: the derivatives of those rates by the configuration, which scale
the inertia terms of the step's tangent. The compiled step (``compiled.step_kernels``) uses
the same formulas.
"""


def newmark_update(dq, v0, ab0, a0, dt, newmark):
    """Return ``(a_bar_1, v_1, a_1)`` of the end-point schemes from the increment ``dq``.

    Newmark on the pseudo-accelerations, ``dq = dt v_0 + dt^2 ((1/2 - beta) a_bar_0 +
    beta a_bar_1)``, ``v_1 = v_0 + dt ((1 - gamma) a_bar_0 + gamma a_bar_1)``, and the true
    accelerations from ``(1 - alpha_m) a_bar_1 + alpha_m a_bar_0 = (1 - alpha_f) a_1 +
    alpha_f a_0`` (the trapezoidal rule: ``a_bar = a``). ``dq``: ``x_1 - x_0`` or the
    rotation increment ``Theta``; ``newmark``: ``newmark_parameters``.
    """
    beta, gamma, alpha_m, alpha_f = newmark
    ab1 = (dq - dt * v0 - (0.5 - beta) * dt * dt * ab0) / (beta * dt * dt)
    v1 = v0 + dt * ((1.0 - gamma) * ab0 + gamma * ab1)
    a1 = ((1.0 - alpha_m) * ab1 + alpha_m * ab0 - alpha_f * a0) / (1.0 - alpha_f)
    return ab1, v1, a1


def midpoint_update(dq, v0, dt):
    """Return ``(v_1, a_1)`` of the implicit midpoint scheme from the increment ``dq``.

    ``dq = dt (v_0 + v_1) / 2`` (``x_1 - x_0``, or the rotation increment ``Theta`` with
    the angular velocities), and ``a_1 = (v_1 - v_0) / dt``, the step's mean acceleration.
    """
    v1 = 2.0 / dt * dq - v0
    a1 = (v1 - v0) / dt
    return v1, a1


def newmark_parameters(settings):
    """Return ``(beta, gamma, alpha_m, alpha_f)`` of the end-point schemes.

    The trapezoidal rule: Newmark ``beta = 1/4``, ``gamma = 1/2``, no alphas. The
    generalized-alpha scheme (Chung & Hulbert 1993, on the Lie group after Arnold & Bruls
    2007), from the spectral radius at infinite frequency ``rho = solver.rho_inf``:
    ``alpha_m = (2 rho - 1) / (rho + 1)``, ``alpha_f = rho / (rho + 1)``, ``gamma = 1/2 +
    alpha_f - alpha_m``, ``beta = (gamma + 1/2)^2 / 4`` (second order, unconditionally
    stable for linear problems; rho = 1 is the trapezoidal rule). None for the midpoint
    scheme.
    """
    if settings.scheme == 'trapezoidal':
        return (0.25, 0.5, 0.0, 0.0)
    if settings.scheme != 'generalized_alpha':
        return None
    rho = settings.rho_inf
    alpha_m = (2.0 * rho - 1.0) / (rho + 1.0)
    alpha_f = rho / (rho + 1.0)
    gamma = 0.5 + alpha_f - alpha_m
    return (0.25 * (gamma + 0.5) ** 2, gamma, alpha_m, alpha_f)


def tangent_coefficients(newmark, dt):
    """Return ``(c_K, c_M, c_V, c_arm)``: how the step's tangent weighs its terms.

    End-point schemes (``newmark`` from ``newmark_parameters``): the equations hold at the
    step's end, ``c_K = c_arm = 1``, ``c_M = d a / d x = (1 - alpha_m) / ((1 - alpha_f) beta
    dt^2)`` and ``c_V = d v / d x = gamma / (beta dt)`` (the trapezoidal rule: 4/dt^2 and
    2/dt). The midpoint scheme (``newmark`` None): the forces act at the middle,
    ``c_K = c_arm = 1/2``, ``c_M = 2/dt^2``, ``c_V`` None (its spin balance is written in
    angular momentum).
    """
    if newmark is None:
        return 0.5, 2.0 / dt ** 2, None, 0.5
    beta, gamma, alpha_m, alpha_f = newmark
    c_M = (1.0 - alpha_m) / ((1.0 - alpha_f) * beta * dt * dt)
    c_V = gamma / (beta * dt)
    return 1.0, c_M, c_V, 1.0
