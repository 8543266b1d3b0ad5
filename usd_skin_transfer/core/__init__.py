"""The numeric core: numpy, scipy, libigl and numba arrays in, arrays out; never ``pxr``.

In dependency order: ``geometry`` (mesh array checks, triangulation),
``laplacian``, ``rows`` (csr rows replaced), ``nearest`` (copies from the
nearest points, ties shared), ``source_weights`` (the body's weights, every
point weighted), ``matching`` (the body's search trees, closest point, the
match test), ``cleanup`` (welding, pieces), ``orientation`` (consistent
winding), ``islands`` (anchors for pieces with no match), ``cholesky``,
``inpainting``, ``neighbourhood``, ``layers`` (inner layers of garments with
thickness), ``smoothing``, ``influences``, ``results`` and ``transfer`` (the
front door).
The compiled loops and the CHOLMOD binding live in :mod:`.native`.

The public names load on first access, so a module that only needs
``geometry`` (reading a stage, checking digests) does not pay for libigl.
"""

from ..lazy import lazy_attributes

#: Public names and the module that is their home.
_LAZY = {
    "BodySurface": "usd_skin_transfer.core.matching",
    "TransferResult": "usd_skin_transfer.core.results",
    "transfer_weights": "usd_skin_transfer.core.transfer",
}

__all__ = ["BodySurface", "TransferResult", "transfer_weights"]

__getattr__, __dir__ = lazy_attributes(globals(), _LAZY)
