"""Where the compiled functions are cached on disk, and ``njit`` that puts them there.

numba keys each function's on-disk cache by the modification time and size of its own file
only, so a change to a function it calls from another file goes unnoticed (numba's
documented caching limit: "cache invalidation fails to recognize changes in symbols defined
in a different file") and stale machine code would run after an update. The modules with
compiled functions (``_JIT_SOURCES``) therefore decorate them with this module's ``njit``,
which caches into a directory named after a digest of all of them (``cache_dir``): any
change to any of them compiles afresh. Directories of other digests are removed when the
package's modules are imported (``remove_stale``).

A listener of numba's compile events (``numba.core.event``, which fire only when a function
is compiled, not when it is loaded from the cache) gives the package's compilation notice
when the first of its functions starts compiling (``flex_deploy_sim.jit.compile_notice``)
and counts the package's compilations (``COMPILED``: one entry per function and signature).

Importing this module raises ImportError when numba is not installed.
"""

import hashlib
import os
from pathlib import Path
import shutil

import numba
from numba.core import event

from flex_deploy_sim import jit

_JIT_SOURCES = ('fem/_kernels.py', 'solver/compiled/step_kernels.py',
                'solver/compiled/compiled_model.py')
# The package's root folder (the sources above are named relative to it).
_PACKAGE_DIR = Path(__file__).resolve().parent.parent


def source_digest():
    """Return the first 16 hex digits of the SHA-256 of the compiled modules' sources."""
    h = hashlib.sha256()
    for name in _JIT_SOURCES:
        h.update((_PACKAGE_DIR / name).read_bytes())
    return h.hexdigest()[:16]


def cache_dir(digest=None):
    """Return the directory of the compiled functions' cache for ``digest`` (``Path``).

    The package's ``__pycache__/numba-<digest>`` when the package directory is writable;
    else ``$NUMBA_CACHE_DIR`` (when the user set it) or ``$XDG_CACHE_HOME`` (default
    ``~/.cache``) ``/flex_deploy_sim-<install>/numba-<digest>``, with ``<install>`` a hash
    of the package's directory, so that two installs do not remove each other's caches.
    ``NUMBA_CACHE_DIR`` also wins over a writable package directory.
    """
    digest = digest or source_digest()
    user = os.environ.get('NUMBA_CACHE_DIR')
    if not user and os.access(_PACKAGE_DIR, os.W_OK):
        return _PACKAGE_DIR / '__pycache__' / f'numba-{digest}'
    base = Path(user or os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    install = hashlib.sha256(str(_PACKAGE_DIR).encode()).hexdigest()[:8]
    return base / f'flex_deploy_sim-{install}' / f'numba-{digest}'


CACHE_DIR = cache_dir()
# The package's functions compiled in this process (qualified names), in order.
COMPILED = []


class _CompileWatch(event.Listener):
    """Notice and count the compilations of the package's functions (module docstring)."""

    def on_start(self, ev):
        """Note a compilation that starts, if it is of one of the package's functions."""
        fn = getattr(ev.data.get('dispatcher'), 'py_func', None)
        module = getattr(fn, '__module__', '') or ''
        if module.startswith('flex_deploy_sim.'):
            jit.compile_notice(CACHE_DIR)
            COMPILED.append(f'{module}.{fn.__qualname__}')

    def on_end(self, ev):
        """Nothing to do when a compilation ends."""


event.register('numba:compile', _CompileWatch())


def njit(**options):
    """Return numba's ``njit`` decorator with these options, caching into ``CACHE_DIR``.

    numba picks a function's cache location when it is decorated, from
    ``numba.config.CACHE_DIR``: it is set for that moment only, so other numba code in the
    process keeps its own cache. ``no_cfunc_wrapper`` defaults to True: the package never
    passes a compiled function as a value, and numba would compile a C-callable wrapper of
    every function for that.
    """
    options.setdefault('no_cfunc_wrapper', True)

    def decorate(fn):
        previous = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = str(CACHE_DIR)
        try:
            return numba.njit(**options)(fn)
        finally:
            numba.config.CACHE_DIR = previous
    return decorate


def remove_stale():
    """Remove the cache directories of other digests next to ``CACHE_DIR`` (best effort)."""
    prefix = CACHE_DIR.name.rsplit('-', 1)[0]
    try:
        for other in CACHE_DIR.parent.glob(prefix + '-*'):
            if other != CACHE_DIR and other.is_dir():
                shutil.rmtree(other, ignore_errors=True)
    except OSError:
        pass
