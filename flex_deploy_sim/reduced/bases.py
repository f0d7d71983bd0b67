"""Modal bases for the projected reduced-basis integrator (seed Part I, section 3.1).

The modal method takes the basis ``Gamma = Phi = [phi_1 ... phi_m]`` (eqs. 3.1 and 3.2),
the eigenvectors of the linearised problem (eq. 3.3) at one configuration. The report's
bases are named by kind (one rigid mode, the first bending modes, the first axial modes), so
the modes are picked by kind (``fem.mode_kinds``): ``spec = ((kind, count), ...)`` (a
``ReducedSettings.modes``) selects the lowest ``count`` modes of each kind, in the spec's
order. ``rigid`` modes come in the order of ``mode_kinds.rigid_modes``: the first is the
rigid rotation about the deployment axis (in-plane), then the in-plane translations (free
hub), then the out-of-plane motions.

The report's bases on ``part1_hub_beam`` (two 3-node elements: 3 rigid, 8 + 8 bending,
4 axial and 4 torsion modes on the 27 free dofs): (a) rigid 1 + bending 2 + axial 2,
(b) rigid 1 + bending 4 + axial 4, (c) rigid 1 + bending 2 (recomputed every step). The
report's ``bending`` is ``bending_in_plane`` (``scenario.loader.MODE_KIND_ALIASES``).
"""

import numpy as np

from flex_deploy_sim.errors import ScenarioError
from flex_deploy_sim.fem.mode_kinds import all_modes
from flex_deploy_sim.scenario.loader import MODE_KIND_ALIASES, MODE_KINDS

_FIRST_TRY = 8
"""The first try computes the ``2 m + _FIRST_TRY`` lowest modes (m asked); doubled until
every kind has enough (the eigenproblem on a subset is the cost of a basis update)."""


def modal_basis(model, state, spec):
    """Return the modal basis of ``state`` selected by kind.

    Args:
        model: the ``Model``.
        state: the configuration (``x`` (P, 3) [m], ``R`` (P, 3, 3)) of the eigenproblem.
        spec: ``((kind, count), ...)``, kinds from ``MODE_KINDS`` (or ``bending``).

    Returns:
        ``(Gamma, description)``: ``Gamma`` (n_free, m), m = the sum of the counts, the
        mass-normalised modes (M-orthonormal) in the spec's order, the lowest ``count`` of
        each kind by frequency; ``description``: one ``(kind, index, omega)`` per column,
        ``index`` numbering the modes of that kind from 1, ``omega`` [rad/s].

    Raises:
        ScenarioError: a kind is unknown, or fewer modes of a kind exist than asked (the
            key ``reduced.modes.<kind>`` and the number that exist).
    """
    wanted = []
    for name, count in spec:
        kind = MODE_KIND_ALIASES.get(name, name)
        key = f'reduced.modes.{name}'
        if kind not in MODE_KINDS:
            raise ScenarioError(f'{key} is not a mode kind; kinds: {", ".join(MODE_KINDS)}',
                                model.scenario.source, key)
        wanted.append((kind, int(count), key))
    total = sum(c for _, c, _ in wanted)
    n_free = model.n_free
    n = min(n_free, 2 * total + _FIRST_TRY)
    while True:
        omega, phi, kinds = all_modes(model, state, n)
        by_kind = {k: [i for i, m in enumerate(kinds) if m.kind == k] for k in MODE_KINDS}
        if n >= n_free or all(len(by_kind[k]) >= c for k, c, _ in wanted):
            break
        n = min(n_free, 2 * n)
    columns, description = [], []
    for kind, count, key in wanted:
        have = by_kind[kind]
        if len(have) < count:
            counts = ', '.join(f'{k} {len(by_kind[k])}' for k in MODE_KINDS)
            raise ScenarioError(
                f'{key}: {count} {kind} modes asked, but the model has only {len(have)} '
                f'(its {n_free} modes at t = {state.t:g} s: {counts})',
                model.scenario.source, key)
        for j, i in enumerate(have[:count]):
            columns.append(i)
            description.append((kind, j + 1, float(omega[i])))
    Gamma = phi[:, columns] if columns else np.zeros((n_free, 0))
    return Gamma, description
