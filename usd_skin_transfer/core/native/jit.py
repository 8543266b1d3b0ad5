"""Compiling the loops of this package with numba, and when it pays.

The loops live in ``topology_loops``, ``geometry_loops``, ``weight_loops``,
``influence_loops`` and ``closest_loops``; callers pass one to :func:`compiled`.
Each is plain Python over numpy arrays, so it also runs uncompiled
(tests cross-check it that way and against the numpy formulation it speeds
up). :func:`compiled` imports numba on first need only: its import and cache
load cost about 0.5 s and 50 MiB once per process, more than small garments
save, so callers choose the kernel by size.
"""

import contextlib
import dataclasses
import functools
import os
import sys

#: Most threads one garment's parallel loops take, so that a batch worker on a
#: many-core node leaves the other cores to the other workers.
MAX_THREADS = 8


def numba_loaded():
    """True when numba is already imported in this process (the load is paid)."""
    return "numba" in sys.modules


def thread_count():
    """Threads for one parallel loop: the machine's cores, at most :data:`MAX_THREADS`."""
    return min(MAX_THREADS, os.cpu_count() or 1)


def worth_it(size, threshold="faces"):
    """Whether a loaded numba should run the loop for ``size`` items.

    Parameters
    ----------
    size : int
        Faces, queries or stored entries, as the threshold counts them.
    threshold : str
        Field of :data:`THRESHOLDS`.
    """
    return numba_loaded() and size >= getattr(THRESHOLDS, threshold)


@functools.cache
def compiled(kernel):
    """``kernel`` compiled with numba (cached on disk); the Python function without numba."""
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a declared dependency
        return kernel
    # Helpers a loop calls must be compiled too; they are swapped in where the
    # loop looks them up (its module) before its first, compiling, call.
    module = sys.modules[kernel.__module__]
    for name in getattr(module, "JIT_HELPERS", ()):
        helper = getattr(module, name)
        if not isinstance(helper, numba.core.registry.CPUDispatcher):
            setattr(module, name, numba.njit(cache=True, nogil=True)(helper))
    return numba.njit(cache=True, nogil=True)(kernel)


@dataclasses.dataclass
class Thresholds:
    """Sizes from which the compiled loops run; below them the numpy forms do.

    Numba's import and cache load cost about 0.5 s once per process, so only
    the orientation search, the closest-point tree and the smoothing sweeps
    load it (from their thresholds); every other loop runs compiled once it is loaded, from
    ``faces`` faces (or queries) or ``entries`` stored weights.
    """

    faces: int = 100_000
    entries: int = 1_000_000
    #: Closest-point queries from which the compiled tree runs (and loads numba):
    #: 200k queries on a 100k-triangle body, trees built: 0.56 s with libigl's AABB, 0.38 s compiled.
    closest_queries: int = 150_000
    #: The numpy double cover costs ~1.5 s at 2M faces, the compiled search ~0.2 s.
    orientation_faces: int = 500_000
    #: Below this many (rows × joints) cells the sweeps are one scipy sparse
    #: product each, cheaper than loading numba.
    sweep_cells: int = 2_000_000
    #: Rows × sweeps from which the plain method's Gauss-Seidel smoothing (a baseline)
    #: loads numba and runs compiled (once loaded, it always does): its numpy loop costs
    #: about 10 µs a row, numba's load 0.5 s once.
    reference_sweep_rows: int = 50_000


THRESHOLDS = Thresholds()


@contextlib.contextmanager
def compiled_everywhere():
    """Run every compiled loop whatever the size (warm-ups: load or compile them all once)."""
    import numba  # noqa: F401  (loaded: the gates below open)

    saved = dataclasses.asdict(THRESHOLDS)
    for name in saved:
        setattr(THRESHOLDS, name, 0)
    try:
        yield
    finally:
        for name, value in saved.items():
            setattr(THRESHOLDS, name, value)
