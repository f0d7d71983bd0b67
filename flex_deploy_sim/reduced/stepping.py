"""The step with halvings that the floating and strain reduced models share.

``step_with_cuts(attempt, s0, t, dt, max_step_cuts)`` runs ``attempt(state, dt) -> (state or
None, iterations, residual history, reason)`` once and, when it fails, again on ``2^k``
substeps of ``dt / 2^k`` for ``k = 1 .. max_step_cuts``; it returns ``(state or None,
StepReport)`` with the integrators' contract. ``report`` builds a ``StepReport`` without the
frozen dataclass's per-field setattr (once per step).
"""

from flex_deploy_sim.solver.integrators import StepReport


def report(converged, t, dt, iterations, step_cuts, residual_norms, reason):
    """Return a ``StepReport`` without the frozen dataclass's per-field setattr."""
    r = object.__new__(StepReport)
    r.__dict__.update(converged=converged, t=t, dt=dt, iterations=iterations,
                      step_cuts=step_cuts, residual_norms=residual_norms, reason=reason)
    return r


def step_with_cuts(attempt, s0, t, dt, max_step_cuts):
    """Return ``(state or None, StepReport)`` of a step of ``dt`` [s] from ``s0`` at ``t``.

    The substeps' states keep their own step indices; the returned one counts one step.
    """
    new, it, hist, reason = attempt(s0, dt)
    if new is not None:
        return new, report(True, t, dt, it, 0, (hist,), '')
    total = it
    hists = [hist]
    for level in range(1, max_step_cuts + 1):
        n_sub = 2 ** level
        h = dt / n_sub
        s = s0
        hists = []
        for _ in range(n_sub):
            s, it, hist, reason = attempt(s, h)
            total += it
            hists.append(hist)
            if s is None:
                break
        if s is not None:
            s.__dict__['step_index'] = s0.step_index + 1
            return s, StepReport(True, t, dt, total, level, tuple(hists))
    return None, StepReport(False, t, dt, total, max_step_cuts, tuple(hists), reason)
