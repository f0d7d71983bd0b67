"""The full-model time integrators: the Newton loop, the schemes and the compiled step.

``newton``: a generic Newton-Raphson loop; ``integrators``: the state, the step contract
``step(state, dt, inputs) -> (state, report)`` and the trapezoidal, midpoint and
generalized-alpha schemes (the Python path); ``compiled/``: the same step as one numba
function. Imports the base modules, ``scenario`` and ``fem``.
"""
