"""Speed settings: whether the compiled (numba) kernels are used, and the BLAS thread count.

``enabled`` is True when numba is installed and ``FLEX_DEPLOY_SIM_NO_JIT`` is unset; each
layer with compiled functions then loads its module through ``load`` (``fem.compiled.kernels``:
the element and SO(3) kernels; ``solver.compiled.step_kernels``: the whole Newton step), and
with ``enabled`` False the numpy reference versions serve everywhere.

The compiled functions are cached on disk in ``cache.cache_dir()``, a directory named after a
digest of their sources (that module says why).

Compiling them (the first run of an install, or after an update of their sources) takes a
while, so the moment it starts, before the first function is compiled, one line says so
(``compile_notice``): on the process's stderr, or to the callback that
``set_compile_notice`` installs (the ROS node passes its logger's ``info``, so the physics
layers need no rclpy). ``python -m flex_deploy_sim warm_up`` (``ros2 run flex_deploy_sim
warm_up``) compiles everything at set-up time instead.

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
import sys

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # optional (module docstring)
    threadpool_limits = None

enabled = (not os.environ.get('FLEX_DEPLOY_SIM_NO_JIT')
           and importlib.util.find_spec('numba') is not None)
_STALE_REMOVED = []

# The cold compilation of what the node's first start on the default scenario compiles (the
# full model's step, the element kernels, the modal outputs' modes), on the project's 2-core
# machine [s] (bench/bench_compile.py --baseline 9763bf1 --repeat 2: 56.1 and 49.5 s, against
# 137.4 and 102.9 s for 9763bf1; the machine is shared, single runs spread by +-20 %;
# everything ``warm_up`` compiles takes about twice as long).
COMPILE_SECONDS = 60
_NOTICE = {'callback': None, 'given': False}


def set_compile_notice(callback):
    """Send the compilation notice (``compile_notice``) to ``callback(text)`` from now on.

    None restores the default, a line on the process's stderr. The notice is given once per
    process, when the first of the package's functions starts compiling (a cold cache).
    """
    _NOTICE['callback'] = callback


def compile_notice(cache_dir):
    """Give the one-line compilation notice, once per process; ``cache_dir`` is where to."""
    if _NOTICE['given']:
        return
    _NOTICE['given'] = True
    text = (f'flex_deploy_sim: compiling the numba kernels for this install (first run '
            f'only, about {COMPILE_SECONDS} s on a 2-core machine; `warm_up` does it ahead); '
            f'cached afterwards in {cache_dir}')
    callback = _NOTICE['callback']
    if callback is not None:
        try:
            callback(text)
            return
        except Exception:  # a logger that is gone: the default below
            pass
    # The real stderr: the notice is for whoever waits at the terminal (and pytest's capsys,
    # which replaces sys.stderr, keeps the outputs that tests check).
    print(text, file=sys.__stderr__ or sys.stderr, flush=True)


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
