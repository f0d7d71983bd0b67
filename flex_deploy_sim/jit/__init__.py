"""Speed settings: whether the compiled (numba) kernels are used, and the BLAS thread count.

``enabled`` is True when numba is installed and ``FLEX_DEPLOY_SIM_NO_JIT`` is unset; each
layer with compiled functions then loads its module through ``load`` (``fem.compiled.kernels``:
the element and SO(3) kernels; ``solver.compiled.step_kernels``: the whole Newton step), and
with ``enabled`` False the numpy reference versions serve everywhere.

The compiled functions are cached on disk in ``cache.cache_dir()``, a directory named after a
digest of their sources (that module says why).

``limit_blas_threads()`` caps BLAS at ``FLEX_DEPLOY_SIM_BLAS_THREADS`` threads (default 1;
0 leaves BLAS alone). The solver's dense factorisations are small (up to a few hundred
unknowns), where threads only cost: on the project's 2-core machine an LU of 198 unknowns
took 10.5 ms with OpenBLAS's two threads and 0.28 ms with one. The cap applies to the whole
process (threadpoolctl); ``Simulation`` calls it once. threadpoolctl is optional (it has no
rosdep key): without it the cap is skipped, and ``OPENBLAS_NUM_THREADS=1`` in the environment
does the same.
"""

import importlib
import importlib.util
import os

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # optional (module docstring)
    threadpool_limits = None

enabled = (not os.environ.get('FLEX_DEPLOY_SIM_NO_JIT')
           and importlib.util.find_spec('numba') is not None)
_STALE_REMOVED = []


def load(module_name):
    """Return the compiled module ``module_name`` when ``enabled``, else None.

    The first load also removes the disk caches of older sources (``cache.remove_stale``).
    """
    if not enabled:
        return None
    try:
        module = importlib.import_module(module_name)
        if not _STALE_REMOVED:
            from flex_deploy_sim.jit.cache import remove_stale
            remove_stale()
            _STALE_REMOVED.append(True)
    except ImportError:          # numba unusable: the numpy versions serve
        return None
    return module


_BLAS_LIMIT = []


def limit_blas_threads():
    """Cap the BLAS threads of this process (see the module docstring), once."""
    if _BLAS_LIMIT:
        return
    n = int(os.environ.get('FLEX_DEPLOY_SIM_BLAS_THREADS', '1'))
    if n > 0 and threadpool_limits is not None:
        _BLAS_LIMIT.append(threadpool_limits(limits=n, user_api='blas'))
    else:
        _BLAS_LIMIT.append(None)
