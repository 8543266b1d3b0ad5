"""What :func:`.transfer.transfer_weights` returns: weights and why each point got them."""

import dataclasses

import numpy as np
import scipy.sparse as sp

from . import influences


@dataclasses.dataclass(frozen=True)
class IslandReport:
    """What happened to one connected piece of the garment."""

    index: int
    n_vertices: int
    n_matched: int
    policy: str
    gap: float = 0.0


@dataclasses.dataclass(frozen=True)
class TransferResult:
    """Weights for every garment point and why each got them.

    All per-point arrays have shape (n,) and refer to the input points. A point on
    the back shell of a double-sided garment (:mod:`.shells`) is in none of
    ``matched``, ``inpainted`` and ``fallback``: it has its front's weights.
    ``weights_csr`` is (n,J) sparse; :attr:`weights` is its dense copy.
    ``flipped_pieces`` counts the pieces turned outwards, and the patches of a
    doubtful piece turned on their own (:func:`.winding.inward_faces`).
    """

    weights_csr: sp.csr_matrix
    matched: np.ndarray
    inpainted: np.ndarray
    fallback: np.ndarray
    smoothed: np.ndarray
    rejected_distance: np.ndarray
    rejected_angle: np.ndarray
    inner_layer: np.ndarray
    masked: np.ndarray
    unreferenced: np.ndarray
    back_shell: np.ndarray
    islands: tuple
    flipped_pieces: int
    max_influences: int
    max_distance: float
    timings: dict

    @property
    def weights(self):
        """(n,J) float64 dense weights, rows sum to 1."""
        return self.weights_csr.toarray()

    def sparse_influences(self):
        """(indices (n,K) int32, weights (n,K) float32), sorted by weight, padded with 0."""
        return influences.pack_influences(self.weights_csr, self.max_influences)
