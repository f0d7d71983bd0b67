"""The Newton iteration's starting point: the predicted configuration at a step's end.

``solver.predictor`` (``Stepper.predictor``, ``auto`` resolved):

``constant``
    the start configuration.
``report``
    the seed report's predictors (Part II eqs. 3.15, 3.16): ``x + dt v + dt^2/4 a``, and
    the rotation ``R exp(dt W + dt^2/4 A)``.
``second_order``
    the Taylor series to second order: ``x + dt v + dt^2/2 a`` (and its rotation alike).
``extrapolated``
    as ``second_order``, with the acceleration extrapolated linearly through the last two
    steps (``extrapolation``); for the end-point schemes the step's mean of the start and the
    extrapolated accelerations.

A fixed hub keeps its position. Arrays: ``x`` (P, 3) [m], ``R`` (P, 3, 3).
"""

from flex_deploy_sim.fem.rotations import exp_so3


def predict(predictor, end_point, s0, dt, hub_translation_fixed):
    """Return ``(x, R)``: the predicted configuration ``dt`` [s] after the state ``s0``.

    ``predictor``: a name of the module docstring; ``end_point``: the scheme holds its
    equations at the step's end (trapezoidal, generalized-alpha) rather than its middle.
    """
    if predictor == 'constant':
        return (s0.x.copy(), s0.R.copy())
    if predictor == 'extrapolated':
        c, a_prev, A_prev = extrapolation(end_point, s0, dt)
        a_new = s0.a + c * (s0.a - a_prev)
        A_new = s0.A + c * (s0.A - A_prev)
        if end_point:
            a_step = 0.5 * (s0.a + a_new)
            A_step = 0.5 * (s0.A + A_new)
        else:
            a_step, A_step = a_new, A_new
        x = s0.x + dt * s0.v + 0.5 * dt ** 2 * a_step
        R = s0.R @ exp_so3(dt * s0.W + 0.5 * dt ** 2 * A_step)
    else:
        c = 0.25 if predictor == 'report' else 0.5
        x = s0.x + dt * s0.v + c * dt ** 2 * s0.a
        R = s0.R @ exp_so3(dt * s0.W + c * dt ** 2 * s0.A)
    if hub_translation_fixed:
        x[0] = s0.x[0]
    return (x, R)


def extrapolation(end_point, s0, dt):
    """Return ``(c, a_prev, A_prev)``: the new acceleration is ``a + c (a - a_prev)``.

    Linear through the last two steps' accelerations, at the instants where they
    hold: the end of a step for the trapezoidal rule (``c = dt / dt_n``), its middle
    for the midpoint scheme (``c = (dt_n + dt) / (dt_n + dt_n-1)``). ``c = 0`` (the
    second-order predictor) until two steps have been taken.
    """
    prev = s0.previous
    if prev is None or prev[0] <= 0.0 or s0.dt_last <= 0.0:
        return 0.0, s0.a, s0.A
    if end_point:
        c = dt / s0.dt_last
    else:
        c = (s0.dt_last + dt) / (s0.dt_last + prev[0])
    return c, prev[1], prev[2]
