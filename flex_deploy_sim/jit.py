"""The compiled kernels when numba is installed, else None: ``from ...jit import kernels``.

Set ``FLEX_DEPLOY_SIM_NO_JIT=1`` to use the numpy reference versions everywhere.
"""

import os

kernels = None
if not os.environ.get('FLEX_DEPLOY_SIM_NO_JIT'):
    try:
        from flex_deploy_sim import _kernels as kernels
    except ImportError:          # numba not installed: the numpy versions serve
        kernels = None
