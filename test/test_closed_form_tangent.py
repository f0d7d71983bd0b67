"""The closed-form element tangents (``solver.element_tangent: closed_form``).

They linearise the nodal forces with the interpolated spin (``beam.closed_form_blocks``),
so they are checked against the central-difference tangents (``beam.tangent``,
``dynamics.averaged_tangent``, themselves checked against a Richardson extrapolation in
``test_beam.py``): equal to round-off where the two rotation fields' variations coincide
(no relative rotation within an element) and otherwise off by an error that falls with the
element length squared.
"""

import numpy as np
import pytest

from flex_deploy_sim.fem import beam
from flex_deploy_sim.fem import dynamics
from flex_deploy_sim.fem.model import build_model
from flex_deploy_sim.fem.rotations import exp_so3
from flex_deploy_sim.scenario.loader import load_scenario


def _bent_states(n_el, bend=1.0):
    """Model of the spin-up beam on ``n_el`` elements and two nearby bent, turned states.

    The beam is bent (curvature ``bend`` times 0.6 rad over its length about e3, with some
    twist and out-of-plane bending), stretched and turned; the second state is a small
    further motion (the start and end of a time step).
    """
    model = build_model(load_scenario('spinup_kane', [f'bars[0].elements={n_el}']))
    X, R_ref = model.x0, model.R0
    s = X[:, 0] / X[:, 0].max()
    turn = exp_so3(np.array([0.3, -0.2, 0.7]))
    x0 = (turn @ (X + np.stack([1e-4 * s, 0.3 * bend * s ** 2, 0.05 * bend * s ** 3],
                               axis=-1)).T).T
    R0 = turn @ exp_so3(bend * np.stack([0.02 * s, -0.1 * s, 0.6 * s], axis=-1)) @ R_ref
    x1 = x0 + 1e-3 * np.stack([-s, s, 0.5 * s], axis=-1)
    R1 = exp_so3(np.stack([0.001 * s, 0.002 * s, 0.01 * s], axis=-1)) @ R0
    return model, x0, R0, x1, R1


def _uniformly_turned_states(n_el):
    """States whose nodes all share one rotation (stretched, sheared, moved, turned)."""
    model = build_model(load_scenario('spinup_kane', [f'bars[0].elements={n_el}']))
    rng = np.random.default_rng(5)
    P = model.x0.shape[0]
    x0 = model.x0 + 1e-3 * rng.standard_normal((P, 3))
    x1 = x0 + 1e-3 * rng.standard_normal((P, 3))
    Q0 = exp_so3(np.array([0.4, -1.1, 2.0]))
    Q1 = exp_so3(np.array([0.01, 0.02, -0.03])) @ Q0
    R0 = np.broadcast_to(Q0 @ model.R0[0], (P, 3, 3)).copy()
    R1 = np.broadcast_to(Q1 @ model.R0[0], (P, 3, 3)).copy()
    return model, x0, R0, x1, R1


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def _both(model, x0, R0, x1, R1):
    """Closed-form and difference tangents, plain and midpoint, at the given states."""
    el = model.elements
    ref = model.ref
    s0 = dynamics.element_strains(model, x0, R0)
    plain = (beam.closed_form_tangent(ref, x1[el], R1[el]), beam.tangent(ref, x1[el], R1[el]))
    mid = (dynamics.closed_form_averaged_tangent(model, s0, x0, R0, x1, R1),
           dynamics.averaged_tangent(model, s0, x0, R0, x1, R1))
    return plain, mid


def test_closed_form_equals_the_difference_tangent_without_relative_rotation():
    """No rotation within the elements: both tangents agree to 1e-8 relative.

    Also for the midpoint forces over a step that turns the elements by 0.04 rad: their
    geometry's spin (``dynamics.midpoint_spin``) is exact, not the first-order half of the
    end's. The difference tangent's own error is about 1e-11 (``test_beam.py``); 1e-8
    leaves room for its round-off on the stiff axial entries.
    """
    plain, mid = _both(*_uniformly_turned_states(4))
    assert _rel(*plain) < 1e-8
    assert _rel(*mid) < 1e-8


def test_closed_form_error_falls_with_the_element_length_squared():
    """Bent beam: the error falls with the element length squared.

    Measured: 5.1e-3, 1.3e-3, 3.3e-4 (plain) and 2.5e-3, 6.4e-4, 1.6e-4 (midpoint) on 4, 8,
    16 elements. Required: ratios above 3.5 per halving and below 2e-3 on 8 elements.
    """
    errors = []
    for n_el in (4, 8, 16):
        plain, mid = _both(*_bent_states(n_el))
        errors.append((_rel(*plain), _rel(*mid)))
    errors = np.array(errors)
    assert np.all(errors[:-1] / errors[1:] > 3.5)
    assert np.all(errors[1] < 2e-3)


@pytest.mark.skipif(beam._kernels is None, reason='numba not installed')
def test_compiled_closed_form_equals_numpy():
    """The compiled kernels compute the numpy reference's formulas (1e-13 relative)."""
    model, x0, R0, x1, R1 = _bent_states(4)
    el = model.elements
    ref = model.ref
    s0 = dynamics.element_strains(model, x0, R0)
    assert _rel(beam.closed_form_tangent(ref, x1[el], R1[el]),
                beam.closed_form_tangent_numpy(ref, x1[el], R1[el])) < 1e-13
    assert _rel(dynamics.closed_form_averaged_tangent(model, s0, x0, R0, x1, R1),
                dynamics.closed_form_averaged_tangent_numpy(model, s0, x0, R0, x1, R1)) < 1e-13
