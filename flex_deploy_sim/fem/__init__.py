"""The finite-element model: what the structure is and which forces act on it.

``rotations``: SO(3) maps; ``beam``: the 3-node Reissner-Simo beam element; ``model``: the
immutable model built from a scenario; ``dynamics``: kinematics, residuals and tangents;
``observables``: what a user reads off a state; ``modes``: linearisation and modes;
``statics``: a static solver (verification); ``_kernels``: the compiled (numba) element and
SO(3) kernels, and ``compiled`` which of them are in use. No time integration here (that is
``solver``); imports only the base modules and ``scenario``.
"""
