"""A process-wide cache of body surfaces, keyed by the body's content.

A :class:`~.matching.BodySurface` builds its search trees on first need. Within
one stage every garment reuses it; across stages a long-lived process (a batch
worker) would build it again for each stage of the same body. :data:`SURFACES`
keeps the most recently used surfaces, keyed by a hash of the body's points,
triangles and weights, so 500 garment stages on one body build its trees once
per process.

Off by default (``max_entries == 0``): one-off runs keep no memory after they
return. The batch runner turns it on in each worker; a script that calls
``transfer_stage`` in a loop can do the same with ``SURFACES.resize(n)``.
"""

import collections
import hashlib
import threading

import numpy as np

#: Bytes of the content hash (128 bits, 32 hex digits).
_KEY_SIZE = 16


def _feed(hasher, array, dtype):
    array = np.ascontiguousarray(array, dtype=dtype)
    # Shape and dtype first, so equal bytes in other shapes never collide.
    hasher.update(f"{array.dtype.str}{array.shape}".encode())
    hasher.update(array.tobytes())


def surface_key(points, triangles, weights):
    """Hash of a body surface's content.

    Parameters
    ----------
    points : (n, 3) float array
    triangles : (m, 3) int array
    weights : (n, J) scipy.sparse matrix or dense array

    Returns
    -------
    str
        32 hex digits.
    """
    hasher = hashlib.blake2b(digest_size=_KEY_SIZE)
    _feed(hasher, points, np.float64)
    _feed(hasher, triangles, np.int64)
    if hasattr(weights, "tocsr"):
        csr = weights.tocsr().copy()
        csr.sort_indices()
        hasher.update(f"csr{csr.shape}".encode())
        for part, dtype in ((csr.indptr, np.int64), (csr.indices, np.int64), (csr.data, np.float64)):
            _feed(hasher, part, dtype)
    else:
        _feed(hasher, weights, np.float64)
    return hasher.hexdigest()


class SurfaceCache:
    """Least-recently-used ``BodySurface`` objects by content key.

    Parameters
    ----------
    max_entries : int
        Surfaces kept; 0 keeps none (every call builds a new surface).
    """

    def __init__(self, max_entries=0):
        self.max_entries = int(max_entries)
        self._surfaces = collections.OrderedDict()
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def resize(self, max_entries):
        """Keep at most ``max_entries`` surfaces from now on (0 turns the cache off)."""
        with self._lock:
            self.max_entries = int(max_entries)
            self._trim()

    def clear(self):
        """Drop every cached surface."""
        with self._lock:
            self._surfaces.clear()

    def __len__(self):
        return len(self._surfaces)

    def surface(self, points, triangles, weights, key=None):
        """The surface of this body: cached when the same content was seen, else built.

        Parameters
        ----------
        points : (n, 3) float array
        triangles : (m, 3) int array
        weights : (n, J) scipy.sparse matrix or dense array
        key : str, optional
            :func:`surface_key` of these arrays, when the caller has it.

        Returns
        -------
        BodySurface
        """
        from .matching import BodySurface  # libigl only once a surface is built

        if self.max_entries <= 0:
            return BodySurface(points, triangles, weights)
        key = key or surface_key(points, triangles, weights)
        with self._lock:
            found = self._surfaces.get(key)
            if found is not None:
                self._surfaces.move_to_end(key)
                self.hits += 1
                return found
        built = BodySurface(points, triangles, weights)
        with self._lock:
            self.misses += 1
            self._surfaces[key] = built
            self._trim()
        return built

    def _trim(self):
        while len(self._surfaces) > max(self.max_entries, 0):
            self._surfaces.popitem(last=False)


#: The process's cache (off until something turns it on).
SURFACES = SurfaceCache()
