"""Sparse Cholesky backends for the inpainting: ``factorize(A, solver) -> solve``.

In order of preference: CHOLMOD called directly (:mod:`.native.cholmod`: GIL
released, every right-hand side in one BLAS-3 pass), CHOLMOD through kvxopt's
own API (one global workspace, so inline only), scipy's SuperLU. All give the
same solutions to rounding; tests check each against a dense solve.
"""

from concurrent import futures

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .native import cholmod, jit, weight_loops

try:  # CHOLMOD (supernodal, BLAS-3) ships inside the kvxopt wheels.
    from kvxopt import cholmod as _kvxopt_cholmod, matrix as _kv_matrix, spmatrix as _kv_spmatrix
except ImportError:  # pragma: no cover - exercised only where kvxopt is missing
    _kvxopt_cholmod = None


# Right-hand sides fuller than this go to the dense solve: on a 324k-row region
# with 15 columns CHOLMOD's sparse solve takes 0.8 s at 1 % fill, 2.2 s at 5 %,
# 6 s at 10 % and minutes when full, against 1.6 s for the dense one.
_SPARSE_RHS_FRACTION = 0.03
# The big region factors on one core while the other takes the small ones,
# from this many unknown rows; below it a thread's workspace costs more than it saves.
_FACTOR_THREADS = 2
_PARALLEL_ROWS = 100_000


def cholmod_available():
    """True when the CHOLMOD backend (kvxopt) can be used."""
    return _kvxopt_cholmod is not None


def factorize(A, solver="auto"):
    """Factor a symmetric positive definite sparse matrix.

    Parameters
    ----------
    A : (r,r) scipy.sparse matrix
    solver : str
        ``"cholmod"``, ``"scipy"`` or ``"auto"`` (CHOLMOD when installed).

    Returns
    -------
    solve : callable
        ``solve(B)`` with B an (r,k) scipy.sparse matrix or array, returns the
        (r,k) float64 array X with A X = B.

    Raises
    ------
    ArithmeticError
        Where the factorisation breaks down (a pivot not positive, or zero), with either solver.
    """
    if solver == "auto":
        solver = "cholmod" if _kvxopt_cholmod is not None else "scipy"
    if solver == "cholmod":
        if _kvxopt_cholmod is None:
            raise RuntimeError("solver 'cholmod' needs kvxopt (pip install kvxopt)")
        return cholmod.Factor(A).solve if cholmod.available() else _factor_cholmod(A)
    try:
        lu = spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", options={"SymmetricMode": True})
    except RuntimeError as exc:  # SuperLU's "exactly singular": CHOLMOD's negative pivot, found by LU
        raise ArithmeticError(f"matrix is singular ({exc})") from exc
    return lambda B: lu.solve(B.toarray() if sp.issparse(B) else np.asarray(B, dtype=np.float64))


def _kv_sparse(M):
    M = sp.coo_matrix(M)
    return _kv_spmatrix(M.data, M.row.astype(np.int64), M.col.astype(np.int64), M.shape)


def _kv_lower(A):
    """Lower triangle of csr ``A`` for CHOLMOD, read off the rows (no tril copy)."""
    A = sp.csr_matrix(A)
    if jit.worth_it(A.nnz, "entries"):
        rows, cols, vals = jit.compiled(weight_loops.lower_triangle)(A.indptr, A.indices, A.data)
        return _kv_spmatrix(vals, rows, cols, A.shape)
    rows = np.repeat(np.arange(A.shape[0], dtype=np.int64), np.diff(A.indptr))
    keep = A.indices <= rows
    return _kv_spmatrix(A.data[keep], rows[keep], A.indices[keep].astype(np.int64), A.shape)


def _factor_cholmod(A):
    S = _kv_lower(A)
    _kvxopt_cholmod.options["supernodal"] = 2
    factor = _kvxopt_cholmod.symbolic(S)
    _kvxopt_cholmod.numeric(S, factor)

    def solve(B):
        if not sp.issparse(B) or B.nnz > _SPARSE_RHS_FRACTION * B.shape[0] * max(B.shape[1], 1):
            rhs = _kv_matrix(np.asfortranarray(B.toarray() if sp.issparse(B) else B, dtype=np.float64))
            _kvxopt_cholmod.solve(factor, rhs)
            return np.array(rhs)
        # kvxopt's dense solve loops over the columns (one pass over L each);
        # CHOLMOD's sparse solve takes them in blocks and skips what a sparse B
        # does not reach, but its cost climbs steeply with B's fill.
        colptr, rowind, values = (np.asarray(a).ravel() for a in _kvxopt_cholmod.spsolve(factor, _kv_sparse(B)).CCS)
        return sp.csc_matrix((values, rowind, colptr), shape=B.shape).toarray()

    return solve


class _Inline:
    """A stand-in executor that runs each call at once (for backends holding the GIL)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def shutdown(self, wait=True):
        pass

    def submit(self, fn, *args):
        future = futures.Future()
        try:
            future.set_result(fn(*args))
        except BaseException as error:  # re-raised by result(), as a pool would
            future.set_exception(error)
        return future


def factor_pool(solver, n_unknown, workers=_FACTOR_THREADS):
    """Factorisation threads for large solves where CHOLMOD is called directly (it releases the GIL).

    kvxopt's API shares one global CHOLMOD workspace and scipy's SuperLU holds
    the GIL, so those factor inline.

    Parameters
    ----------
    solver : str
    n_unknown : int
        Rows to factor.
    workers : int

    Returns
    -------
    concurrent.futures.Executor-like, with ``submit`` and ``shutdown``
    """
    native = solver in ("auto", "cholmod") and cholmod.available()
    parallel = native and n_unknown >= _PARALLEL_ROWS
    return futures.ThreadPoolExecutor(max_workers=workers) if parallel else _Inline()
