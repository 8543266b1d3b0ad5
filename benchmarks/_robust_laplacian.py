"""The ``robust-laplacian`` package (Sharp & Crane 2020) in place of our Laplacian, for side-by-side runs.

``pip install robust-laplacian``: an intrinsic Delaunay Laplacian on the tufted
cover, with non-negative edge weights on any mesh, and its lumped mass. The
benchmarks swap it in for :func:`usd_skin_transfer.core.laplacian.laplacian_and_mass`
(the only place the transfer builds its operators) in their own process.
"""

import numpy as np
import scipy.sparse as sp


def laplacian_and_mass(V, F):
    """``(L, mass)`` in our conventions: L negative semi-definite csr (n,n), mass (n,)."""
    import robust_laplacian

    L, M = robust_laplacian.mesh_laplacian(np.ascontiguousarray(V, dtype=np.float64),
                                           np.ascontiguousarray(F, dtype=np.int64))
    mass = np.asarray(M.diagonal(), dtype=np.float64)
    positive = mass[mass > 0]
    mass = np.maximum(mass, 1e-8 * (positive.mean() if positive.size else 1.0))
    return sp.csr_matrix(-L), mass


def use_robust_laplacian():
    """Swap the package's Laplacian into this process's transfer."""
    from usd_skin_transfer.core import laplacian

    laplacian.laplacian_and_mass = laplacian_and_mass
