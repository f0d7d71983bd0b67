"""Linear algebra of the Newton step: factorising the reduced tangent and its band.

``lu_solver`` factorises a tangent (dense or sparse) and returns its solve function;
``half_bandwidth`` gives the structural half-bandwidth of the reduced tangent, which the
compiled step's band LU (``compiled.step_kernels.band_factor``) is sized by;
``bordered_layout`` orders the unknowns of a tree whose several arms share the hub: the arms
banded, the hub's dofs last as the border of a bordered-band matrix (the compiled step
eliminates them by a Schur complement, ``step_kernels._bordered_factor``).
"""

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla


def lu_solver(K):
    """Factorise ``K`` (dense LU for a dense array, sparse LU otherwise); return its solver.

    ``K``: a square matrix (n, n), an ndarray or a scipy sparse matrix. The returned
    function maps a right-hand side ``r`` (n,) to ``K^-1 r`` (n,).
    """
    if isinstance(K, np.ndarray):
        lu = sla.lu_factor(K, check_finite=False)
        return lambda r: sla.lu_solve(lu, r, check_finite=False)
    lu = spla.splu(K.tocsc())
    return lu.solve


def bordered_layout(model):
    """Return ``(kl, index, order, n_border)``: the compiled step's ordering of the unknowns.

    A chain (one arm on the hub) keeps the order of ``model.free_dofs`` and ``n_border =
    0``. When several bars are attached to the hub of an elastic model, each arm's dofs are
    banded and the hub couples them all: its free dofs go last as the border. ``order``
    gives, for each compiled row, its row in ``free_dofs`` order; ``index`` (P, 6) each node
    dof's compiled row (-1: not free); ``kl`` the half-bandwidth of the leading
    ``n - n_border`` rows and columns.
    """
    kl, index = half_bandwidth(model)
    n = model.free_dofs.size
    hub_rows = index[0][index[0] >= 0] if model.has_hub else np.zeros(0, dtype=np.int64)
    if model.rigid or len(model.hub_arms) < 2 or hub_rows.size == 0 or hub_rows.size == n:
        return kl, index, np.arange(n), 0
    rest = np.setdiff1d(np.arange(n), hub_rows)
    order = np.concatenate([rest, np.sort(hub_rows)])
    new_of_old = np.empty(n, dtype=np.int64)
    new_of_old[order] = np.arange(n)
    index = np.where(index >= 0, new_of_old[np.maximum(index, 0)], -1)
    n_band = rest.size
    return _bandwidth(model, index, n_band), index, order, n - n_band


def _bandwidth(model, index, n_band):
    """Half-bandwidth of the reduced tangent's rows and columns below ``n_band``."""
    kl = 0
    groups = [[int(model.master[p])] for p in range(model.n_nodes)]
    groups += [[int(model.master[p]) for p in e] for e in model.elements]
    for g in groups:
        dofs = index[g].ravel()
        dofs = dofs[(dofs >= 0) & (dofs < n_band)]
        if dofs.size:
            kl = max(kl, int(dofs.max() - dofs.min()))
    return kl


def half_bandwidth(model):
    """Return the half-bandwidth of the reduced tangent (its rows and columns: free dofs).

    An element couples the dofs of its nodes' masters; a node's own block, its master's.
    Returns ``(kl, index)``: ``index`` (P, 6) gives each node dof's row among the free dofs
    (-1 when not free).
    """
    P = model.n_nodes
    index = -np.ones(6 * P, dtype=np.int64)
    index[model.free_dofs] = np.arange(model.free_dofs.size)
    index = index.reshape(P, 6)
    return _bandwidth(model, index, index.size), index
