"""Linear algebra of the Newton step: factorising the reduced tangent and its band.

``lu_solver`` factorises a tangent (dense or sparse) and returns its solve function;
``half_bandwidth`` gives the structural half-bandwidth of the reduced tangent, which the
compiled step's band LU (``compiled.step_kernels.band_factor``) is sized by.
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
    kl = 0
    groups = [[int(model.master[p])] for p in range(P)]
    groups += [[int(model.master[p]) for p in e] for e in model.elements]
    for g in groups:
        dofs = index[g].ravel()
        dofs = dofs[dofs >= 0]
        if dofs.size:
            kl = max(kl, int(dofs.max() - dofs.min()))
    return kl, index
