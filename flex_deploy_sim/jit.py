"""Speed settings: the compiled kernels (``kernels``) and the BLAS thread count.

``kernels`` is the ``_kernels`` module (the element and SO(3) kernels) and ``step_kernels``
the ``_step_kernels`` module (the whole Newton step) when numba is installed, else both are
None; set ``FLEX_DEPLOY_SIM_NO_JIT=1`` to use the numpy reference versions everywhere.

The compiled functions are cached on disk in ``_jit_cache.cache_dir()``, a directory
named after a digest of their sources (that module says why).

``limit_blas_threads()`` caps BLAS at ``FLEX_DEPLOY_SIM_BLAS_THREADS`` threads (default 1;
0 leaves BLAS alone). The solver's dense factorisations are small (up to a few hundred
unknowns), where threads only cost: on the project's 2-core machine an LU of 198 unknowns
took 10.5 ms with OpenBLAS's two threads and 0.28 ms with one. The cap applies to the whole
process (threadpoolctl); ``Simulation`` calls it once.
"""

import os

from threadpoolctl import threadpool_limits

kernels = None
step_kernels = None
if not os.environ.get('FLEX_DEPLOY_SIM_NO_JIT'):
    try:
        from flex_deploy_sim import _kernels as kernels
        from flex_deploy_sim import _step_kernels as step_kernels
        from flex_deploy_sim._jit_cache import remove_stale
        remove_stale()
    except ImportError:          # numba not installed: the numpy versions serve
        kernels = None
        step_kernels = None


_BLAS_LIMIT = []


def limit_blas_threads():
    """Cap the BLAS threads of this process (see the module docstring), once."""
    if _BLAS_LIMIT:
        return
    n = int(os.environ.get('FLEX_DEPLOY_SIM_BLAS_THREADS', '1'))
    _BLAS_LIMIT.append(threadpool_limits(limits=n, user_api='blas') if n > 0 else None)
