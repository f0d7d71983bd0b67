"""The compilation notice: a cold kernel cache says at once that it compiles, and where to.

numba's compile events fire only when a function is compiled, never when it is loaded from
the cache, so the notice (``jit.compile_notice``, hooked in ``jit.cache``) is given exactly
when a first run would otherwise sit silent for a minute. Checked on a throwaway function
of a ``flex_deploy_sim.*`` module (the listener's filter), compiled fresh (no cache), with the
callback the node installs (its logger) replaced by a list; and that the node installs it.
"""

import types

import numba
import pytest

from flex_deploy_sim import jit
from flex_deploy_sim.jit import cache


@pytest.fixture
def notices(monkeypatch):
    """Collect the notices of this test (as if none had been given in this process)."""
    got = []
    monkeypatch.setitem(jit._NOTICE, 'given', False)
    monkeypatch.setitem(jit._NOTICE, 'callback', got.append)
    return got


def _package_function():
    """Return a fresh function that numba sees as one of the package's."""
    code = compile('def probe(x):\n    return 2 * x + 1\n', '<probe>', 'exec')
    namespace = {'__name__': 'flex_deploy_sim.compile_probe'}
    exec(code, namespace)
    fn = namespace['probe']
    assert isinstance(fn, types.FunctionType) and fn.__module__ == 'flex_deploy_sim.compile_probe'
    return fn


def test_the_first_compilation_gives_one_notice_with_the_time_and_the_cache(notices):
    """One notice for the first compilation of the process, naming the time and the cache."""
    before = len(cache.COMPILED)
    fast = numba.njit(_package_function())
    assert fast(3) == 7
    assert len(notices) == 1
    assert f'about {jit.COMPILE_SECONDS} s' in notices[0]
    assert str(cache.CACHE_DIR) in notices[0] and 'warm_up' in notices[0]
    assert cache.COMPILED[before:] == ['flex_deploy_sim.compile_probe.probe']
    numba.njit(_package_function())(4)           # a second compilation: no second notice
    assert len(notices) == 1


def test_other_code_compiling_gives_no_notice(notices):
    """A function outside the package (the user's own numba code) is none of its business."""
    assert numba.njit(lambda x: x + 1)(1) == 2
    assert notices == []


def test_the_node_sends_the_notice_to_its_log(monkeypatch):
    """sim_node installs its logger's info as the notice's callback (before it compiles)."""
    import rclpy
    from rclpy.parameter import Parameter

    from flex_deploy_sim.ros import sim_node
    monkeypatch.setitem(jit._NOTICE, 'callback', None)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=232)
    try:
        node = sim_node.SimNode(context=ctx, parameter_overrides=[Parameter(
            'scenario_overrides', value=['bars.0.elements=1', 'bars.1.elements=1'])])
        assert jit._NOTICE['callback'] == node.get_logger().info
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
