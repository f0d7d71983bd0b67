"""The compiled Newton step: one numba function per time step (``step_kernels``).

``step_kernels`` is the module ``step_kernels`` (the whole Newton step of
``solver.integrators.Stepper``) or None when numba is missing or ``FLEX_DEPLOY_SIM_NO_JIT`` is
set; ``compiled_model`` holds the named tuple of arrays that the compiled step reads.
"""

from flex_deploy_sim import jit

step_kernels = jit.load('flex_deploy_sim.solver.compiled.step_kernels')
