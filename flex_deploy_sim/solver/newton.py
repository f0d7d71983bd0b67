"""A generic Newton-Raphson loop with the seed report's and a residual convergence test.

The loop knows nothing of beams: the caller supplies ``evaluate(z) -> Evaluation``,
``solve(z, evaluation) -> dz``, ``apply(z, dz) -> z`` and ``distance(z) -> float`` (the norm
of ``z - z_n``, for the report's relative increment test, Part II section 3.1:
``||dq_i|| / ||q_i - q_n|| < Lambda``).

A residual that stops decreasing (by less than half in one iteration) while within
``STALL_FACTOR`` (100) of the tolerance, or of the round-off floor the iterate itself sets
(the evaluation's ``floor``: its positions are known to their last bit only), has reached
the round-off floor of the arithmetic and counts as converged; so does one whose last update
no longer changed the iterate (an update below 1e-12 of the step's motion) while the
residual is below ``FLOOR_LIMIT`` (1e-6) of the force scale. Anywhere else, stalling is a
failure.

A tolerance below that floor (the evaluation's ``at_floor``: the force scale was raised so
that the tolerance is the round-off) can no longer be told by the residual, so there the
last update must be small too: an update of relative size ``delta`` (of the step's motion)
leaves an error of about ``delta^2`` (quadratic convergence), and ``delta^2 <=
residual_tol`` is required; the predictor itself may pass. Why: a good predictor puts the
first iterate under the floor while it is still off by far more than round-off, and steps
accepted there lose momentum at that level (1.9e-9 of the hub's peak spin momentum over
40 s of a free-hub Case 1 at ``residual_tol`` 1e-12, where the tests allow 1e-9; 1.1e-13
with this rule). A step accepted there is reported as converged at the round-off floor
(``FLOOR_REASON``), as one accepted by the stall rule is.
"""

from dataclasses import dataclass

import numpy as np

# A residual that stops decreasing within this factor of the tolerance counts as converged.
STALL_FACTOR = 100.0
# ... and one whose iterate no longer changes, if the residual is below this fraction of
# the force scale.
FLOOR_LIMIT = 1e-6
# The reason of a solve accepted at the round-off floor (by the stall rule, or below a
# tolerance that round-off had raised: ``Evaluation.at_floor``).
FLOOR_REASON = 'residual at the round-off floor'
# A kept (stale) tangent must reduce the residual at least by this factor per iteration.
CONTRACTION = 0.3


def _update(apply, evaluate, z, dz):
    """Apply ``dz`` and evaluate; return ``(z, evaluation)`` or ``(z, None)`` if not finite."""
    if not np.all(np.isfinite(dz)):
        return z, None
    z_new = apply(z, dz)
    return z_new, evaluate(z_new)


@dataclass(frozen=True)
class Evaluation:
    """One residual evaluation.

    Attributes:
        r: residual vector, shape (n,), in consistent (scaled) units.
        scale: the force scale the residual is compared with (same units as ``r``).
        data: whatever the caller needs to keep from the evaluation.
        at_floor: the scale was raised to the round-off floor (module docstring).
        floor: the residual's round-off floor set by the iterate itself (same units as
            ``r``), an upper estimate for the stall rule (module docstring).
    """

    r: np.ndarray
    scale: float
    data: object = None
    at_floor: bool = False
    floor: float = 0.0


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of one Newton solve.

    Attributes:
        z: the last iterate (meaningful only when ``converged``).
        evaluation: the residual evaluation at ``z``.
        converged: whether the convergence test passed.
        iterations: number of linear solves made.
        residual_norms: residual norm at every evaluation.
        increment_ratios: ``||dz|| / ||z - z_n||`` after every update.
        reason: why the loop stopped.
    """

    z: object
    evaluation: Evaluation
    converged: bool
    iterations: int
    residual_norms: tuple
    increment_ratios: tuple
    reason: str


def newton_solve(evaluate, solve, apply, distance, z0, test='residual', residual_tol=1e-8,
                 increment_tol=0.01, max_iterations=25, increment_norm=None,
                 solve_fresh=None):
    """Run Newton-Raphson from ``z0``.

    Args:
        evaluate, solve, apply, distance: the problem's callbacks (module docstring).
        solve_fresh: optional solver with a freshly built tangent, for a ``solve`` that may
            use a kept (stale) one and then returns ``(dz, fresh)``. An update from a stale
            tangent that fails to reduce the residual by ``CONTRACTION`` is discarded and
            redone with ``solve_fresh`` from the same iterate (modified Newton with a
            safeguard).
        z0: the predictor.
        test: ``'residual'`` (``||r|| <= residual_tol * scale``) or ``'increment'`` (the
            report's test with ``Lambda = increment_tol``, followed by one more evaluation so
            that the returned evaluation belongs to the returned iterate).
        max_iterations: the most linear solves allowed.
        increment_norm: norm used for ``dz`` (default Euclidean).

    Returns:
        ``NewtonResult``; a non-finite residual stops the loop unconverged.
    """
    norm = increment_norm or np.linalg.norm
    z = z0
    res_hist, inc_hist = [], []
    ev = evaluate(z)
    for it in range(max_iterations + 1):
        rn = float(np.linalg.norm(ev.r))
        res_hist.append(rn)
        if not np.isfinite(rn):
            return NewtonResult(z, ev, False, it, tuple(res_hist), tuple(inc_hist),
                                'non-finite residual')
        if rn <= residual_tol * ev.scale and (
                not ev.at_floor or it == 0 or inc_hist[-1] ** 2 <= residual_tol):
            return NewtonResult(z, ev, True, it, tuple(res_hist), tuple(inc_hist),
                                FLOOR_REASON if ev.at_floor else 'residual below tolerance')
        # Round-off floor: an iteration that no longer reduces a residual already within
        # STALL_FACTOR of the tolerance (or of the iterate's floor) has reached the
        # precision of the arithmetic.
        # So has one whose last update was below round-off relative to the step's motion
        # (the iterate no longer changes), provided the residual is small (FLOOR_LIMIT).
        if it > 0 and rn >= 0.5 * res_hist[-2] and (
                rn <= STALL_FACTOR * max(residual_tol * ev.scale, ev.floor)
                or (inc_hist[-1] < 1e-12 and rn <= FLOOR_LIMIT * ev.scale)):
            return NewtonResult(z, ev, True, it, tuple(res_hist), tuple(inc_hist),
                                FLOOR_REASON)
        if it == max_iterations:
            break
        if solve_fresh is None:
            dz, fresh = solve(z, ev), True
        else:
            dz, fresh = solve(z, ev)
        z_new, ev_new = _update(apply, evaluate, z, dz)
        if not fresh and not (ev_new is not None
                              and np.linalg.norm(ev_new.r) <= CONTRACTION * rn):
            dz = solve_fresh(z, ev)
            z_new, ev_new = _update(apply, evaluate, z, dz)
        if ev_new is None:
            return NewtonResult(z, ev, False, it + 1, tuple(res_hist), tuple(inc_hist),
                                'non-finite increment')
        z, ev = z_new, ev_new
        ratio = float(norm(dz)) / max(float(distance(z)), 1e-300)
        inc_hist.append(ratio)
        if test == 'increment' and ratio < increment_tol:
            rn = float(np.linalg.norm(ev.r))
            res_hist.append(rn)
            ok = np.isfinite(rn)
            return NewtonResult(z, ev, bool(ok), it + 1, tuple(res_hist), tuple(inc_hist),
                                'increment below Lambda' if ok else 'non-finite residual')
    return NewtonResult(z, ev, False, max_iterations, tuple(res_hist), tuple(inc_hist),
                        f'no convergence in {max_iterations} iterations')
