"""The compiled element and SO(3) kernels in use: ``kernels`` is ``fem._kernels`` or None.

None when numba is missing or ``FLEX_DEPLOY_SIM_NO_JIT`` is set (``flex_deploy_sim.jit``);
the modules of this layer then use their numpy reference versions.
"""

from flex_deploy_sim import jit

kernels = jit.load('flex_deploy_sim.fem._kernels')
