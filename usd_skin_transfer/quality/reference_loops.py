"""The plain method's smoothing loop, for real garments (:func:`.reference.reference_smooth`).

Plain Python over numpy arrays, like the loops of :mod:`usd_skin_transfer.core.native`:
:func:`usd_skin_transfer.core.native.jit.compiled` compiles it, and the tests run it
uncompiled against the per-vertex numpy loop it speeds up. The baselines run once per
garment in every quality report, and that numpy loop was their slowest part.
"""

import numpy as np


def gauss_seidel_sweeps(W, order, indptr, indices, steps, alpha):  # pragma: no cover - compiled
    """``steps`` in-place sweeps ``w_i ← (1 − α)·w_i + α·mean(w_j)`` over ``order``, in its order.

    Each point reads the values already updated in the same sweep, as the authors'
    sample does; a point with no neighbour is scaled by 1 − α.

    Parameters
    ----------
    W : (n,k) float64 array, modified in place
    order : (s,) int array
        Rows to update, in update order.
    indptr, indices : CSR arrays of the (n,n) adjacency
    steps : int
    alpha : float
    """
    k = W.shape[1]
    acc = np.empty(k)
    for _ in range(steps):
        for row in order:
            start = indptr[row]
            end = indptr[row + 1]
            acc[:] = 0.0
            for p in range(start, end):
                nb = indices[p]
                for c in range(k):
                    acc[c] += W[nb, c]
            for c in range(k):
                # The same operations in the same order as the numpy loop: equal to the last bit.
                mean = alpha * (acc[c] / (end - start)) if end > start else 0.0
                W[row, c] = (1.0 - alpha) * W[row, c] + mean
