"""Reduced-basis dynamics (seed Part I): integrators that solve for a few coordinates.

``make_reduced_stepper`` returns the integrator a scenario's ``reduced:`` block selects:
``projected`` (``projected.ProjectedStepper``: the seed report's Part I, eqs. 2.5 to 2.12,
the full Newton system projected on a basis of modes, possibly with modal derivatives) or
``floating`` (``floating.FloatingStepper``: the hub's motion exact, each bar's deformation in
its own modes in the hub's moving frame) or ``strain`` (``strain.StrainStepper``: the bar as
a geometrically exact rod on a few strain modes, in the plane of the hub's rotation). All
keep the full model's contract ``step(state, dt, inputs) -> (state, report)`` and add
``reduced_coordinates(state)`` and ``describe()``. ``bases``: mode selection by kind;
``derivatives``: modal derivatives. Imports the base modules, ``scenario``, ``fem`` and ``solver``.
"""


def make_reduced_stepper(model, reduced, solver_settings):
    """Return the reduced-basis integrator of ``reduced`` (a ``ReducedSettings``)."""
    if reduced.method == 'strain':
        from flex_deploy_sim.reduced.strain import StrainStepper
        return StrainStepper(model, reduced, solver_settings)
    if reduced.method == 'floating':
        from flex_deploy_sim.reduced.floating import FloatingStepper
        return FloatingStepper(model, reduced, solver_settings, kinds=reduced.kinds,
                               nonlinearity=reduced.nonlinearity)
    from flex_deploy_sim.reduced.projected import ProjectedStepper
    return ProjectedStepper(model, reduced, solver_settings)
