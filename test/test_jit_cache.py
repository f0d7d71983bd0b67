"""The compiled functions' disk cache follows every change of their sources.

numba keys a function's cache by its own file's time stamp and size only, so a change in a
function it calls from another file would leave stale machine code (numba's documented
caching limit). ``jit.cache`` puts the cache of all compiled modules in a directory named
after a digest of their sources; these tests check the digest, the directory, that the
functions use it, and that other numba code's setting is left alone.
"""

import shutil

import pytest

numba = pytest.importorskip('numba')

from flex_deploy_sim.fem.compiled import kernels as compiled_kernels  # noqa: E402
from flex_deploy_sim.jit import cache as _jit_cache  # noqa: E402
from flex_deploy_sim.solver.compiled import step_kernels  # noqa: E402


def test_digest_follows_every_compiled_source(tmp_path, monkeypatch):
    """Changing any one of the three sources changes the digest and so the directory."""
    for name in _jit_cache._JIT_SOURCES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(_jit_cache._PACKAGE_DIR / name, tmp_path / name)
    monkeypatch.setattr(_jit_cache, '_PACKAGE_DIR', tmp_path)
    base = _jit_cache.source_digest()
    assert base == _jit_cache.CACHE_DIR.name.rsplit('-', 1)[1]
    seen = {base}
    for name in _jit_cache._JIT_SOURCES:
        path = tmp_path / name
        original = path.read_bytes()
        path.write_bytes(original + b'\n# changed\n')
        seen.add(_jit_cache.source_digest())
        path.write_bytes(original)
    assert len(seen) == 4
    assert _jit_cache.source_digest() == base


def test_cache_locations(tmp_path, monkeypatch):
    """NUMBA_CACHE_DIR is honoured (per install, then per digest), else the package's."""
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path))
    where = _jit_cache.cache_dir('abc')
    assert where.name == 'numba-abc' and where.parent.parent == tmp_path
    assert where.parent.name.startswith('flex_deploy_sim-')
    monkeypatch.delenv('NUMBA_CACHE_DIR')
    where = _jit_cache.cache_dir('abc')
    assert where.name == 'numba-abc'


def test_compiled_functions_cache_there_and_numba_setting_is_kept():
    """The kernels' caches lie in CACHE_DIR; numba.config.CACHE_DIR is restored."""
    kernels, step = compiled_kernels, step_kernels
    assert kernels is not None and step is not None
    for fn in (kernels.strains, kernels.closed_form_tangent, step.newton_step_packed):
        cache = getattr(fn, '_cache', None)
        path = getattr(cache, '_cache_path', None)
        if path is None:
            pytest.skip('this numba keeps no _cache_path')
        assert str(path).startswith(str(_jit_cache.CACHE_DIR))
    assert numba.config.CACHE_DIR != str(_jit_cache.CACHE_DIR)


def test_remove_stale_keeps_only_the_current_directory(tmp_path, monkeypatch):
    current = tmp_path / 'numba-1111'
    for name in ('numba-1111', 'numba-2222', 'numba-3333', 'other'):
        (tmp_path / name).mkdir()
        (tmp_path / name / 'x.nbi').write_text('x')
    monkeypatch.setattr(_jit_cache, 'CACHE_DIR', current)
    _jit_cache.remove_stale()
    assert sorted(p.name for p in tmp_path.iterdir()) == ['numba-1111', 'other']
