"""The numeric core: numpy, scipy, libigl and numba arrays in, arrays out; never ``pxr``.

In dependency order: ``geometry`` (mesh array checks, triangulation),
``matching`` (the body's search trees, closest point, the match test),
``cleanup`` (welding, orientation, pieces), ``islands`` (anchors for pieces
with no match), ``laplacian``, ``cholesky``, ``inpainting``,
``neighbourhood``, ``layers`` (inner layers of garments with thickness),
``smoothing``, ``influences``, ``results`` and ``transfer`` (the front door).
The compiled loops and the CHOLMOD binding live in :mod:`.native`.
"""

from .matching import BodySurface
from .results import TransferResult
from .transfer import transfer_weights

__all__ = ["BodySurface", "TransferResult", "transfer_weights"]
