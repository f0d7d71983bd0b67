"""The compiled element kernels agree with the numpy reference versions to round-off."""

import numpy as np

from flex_deploy_sim.fem import _kernels, beam
from flex_deploy_sim.fem.rotations import exp_so3


def _element_state(seed, big_angle=None):
    """Return a curved reference and a strongly deformed 3D state of 5 elements."""
    rng = np.random.default_rng(seed)
    n_el = 5
    s = np.linspace(0.0, 1.0, 3)
    X = np.stack([np.stack([s + e, 0.1 * s ** 2, 0.05 * s], axis=-1) for e in range(n_el)])
    R0 = np.tile(np.eye(3), (n_el, 3, 1, 1))
    ref = beam.make_reference(X, R0, np.array([1e4, 5e3, 5e3]), np.array([20.0, 30.0, 40.0]),
                              1.0, np.array([0.2, 0.1, 0.1]))
    x = X + 0.1 * rng.standard_normal(X.shape)
    spins = 0.4 * rng.standard_normal((n_el, 3, 3))
    if big_angle is not None:                 # a node turned by nearly pi from the middle
        spins[0, 0] = np.array([0.0, 0.0, big_angle])
        spins[0, 1] = 0.0
    R = exp_so3(spins) @ exp_so3(np.array([0.3, -5.0, 2.0]))   # and a large rigid turn
    return ref, x, R


def test_compiled_kernels_match_the_numpy_reference():
    """Strains and nodal forces agree to 1e-12 relative, also with a relative angle near pi."""
    assert beam._kernels is _kernels              # the compiled path is the one in use
    for seed, big in ((1, None), (2, None), (3, 3.1), (4, -3.05)):
        ref, x, R = _element_state(seed, big)
        a = beam.strains(ref, x, R)
        b = beam.strains_numpy(ref, x, R)
        for u, v in zip(a, b):
            assert np.abs(u - v).max() <= 1e-12 * max(np.abs(v).max(), 1.0)
        N = ref.C_N[:, None, :] * b.Gamma
        M = ref.C_M[:, None, :] * b.K
        for u, v in zip(beam.nodal_forces(ref, b.R_gp, b.dx_ds, N, M),
                        beam.nodal_forces_numpy(ref, b.R_gp, b.dx_ds, N, M)):
            assert np.abs(u - v).max() <= 1e-12 * np.abs(v).max()


def test_compiled_exp_and_log_match_the_numpy_reference():
    """Check compiled exp and log against the numpy versions (1e-14 and 1e-12).

    Angles from 0 to 12 rad, and near pi where log takes its other branch.
    """
    from flex_deploy_sim.fem import rotations
    rng = np.random.default_rng(7)
    axes = rng.standard_normal((400, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([np.geomspace(1e-9, 12.0, 300), np.pi - np.geomspace(1e-9, 0.3, 100)])
    phi = axes * angles[:, None]
    R = rotations.exp_so3(phi)
    assert np.abs(R - rotations.exp_so3_numpy(phi)).max() < 1e-14
    assert np.abs(rotations.log_so3(R) - rotations.log_so3_numpy(R)).max() < 1e-12


def test_compiled_midpoint_tangent_matches_the_numpy_reference():
    """Check the compiled midpoint tangent against the numpy one (1e-9 relative).

    Same differences, so only round-off in the differenced forces separates them; on a
    turning Case 1 state.
    """
    from flex_deploy_sim.fem import dynamics
    from flex_deploy_sim.simulation import Simulation
    sim = Simulation('case1_2bar_L1_iratio5', ['bars[0].elements=2', 'bars[1].elements=2'])
    for _ in range(20):
        sim.advance()
    s0 = sim.state
    x1 = s0.x + 0.01
    R1 = exp_so3(np.array([0.01, 0.02, -0.03])) @ s0.R
    args = (sim.model, s0.strains, s0.x, s0.R, x1, R1)
    K_np = dynamics.averaged_tangent_numpy(*args)
    K_jit = dynamics.averaged_tangent(*args)
    assert np.abs(K_jit - K_np).max() <= 1e-9 * np.abs(K_np).max()


def test_compiled_tangent_matches_the_numpy_reference():
    """Check the compiled element tangent against the numpy one (1e-9 relative).

    Same differences, so only round-off in the differenced forces separates them; on curved,
    strongly deformed elements, also with a relative angle near pi.
    """
    for seed, big in ((1, None), (2, None), (3, 3.1), (4, -3.05)):
        ref, x, R = _element_state(seed, big)
        K_np = beam.tangent_numpy(ref, x, R)
        K_jit = beam.tangent(ref, x, R)
        assert K_jit.shape == (ref.n_el, 18, 18)
        assert np.abs(K_jit - K_np).max() <= 1e-9 * np.abs(K_np).max()
