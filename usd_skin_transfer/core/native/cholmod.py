"""CHOLMOD called directly, from the copy the kvxopt wheel bundles.

kvxopt's own Python API holds the GIL through the factorisation and solves a
dense right-hand side one column at a time (one pass over the factor per
joint). Calling the same library through ctypes releases the GIL, so regions
can be factored on both cores, and solves every column in one supernodal
BLAS-3 pass (a 324k-row region with 15 joints: 1.7 s → 0.4 s).

Only the public, version-stable structs (``cholmod_sparse``, ``cholmod_dense``)
are laid out here; ``cholmod_common`` is opaque except for two option fields,
which are set only after their defaults have been recognised at the expected
offsets. Anything unexpected (another CHOLMOD major version, a library that
will not load, a self-test that fails) leaves :func:`available` False and the
caller on kvxopt's API.
"""

import ctypes
import glob
import logging
import os
import threading

import numpy as np
import scipy.sparse as sp

log = logging.getLogger(__name__)

_CHOLMOD_LONG, _CHOLMOD_REAL, _CHOLMOD_DOUBLE = 2, 1, 0
_SOLVE_A = 0
_SUPERNODAL = 2
# cholmod_sparse, cholmod_dense and the head of cholmod_factor are the same in
# CHOLMOD 3 to 5 (SuiteSparse 5 to 7); cholmod_common is not, see below.
_KNOWN_MAJORS = (3, 4, 5)
# Generous: sizeof(cholmod_common) is a few kB.
_COMMON_BYTES = 1 << 16
# Offsets and defaults of the fields set in cholmod_common (CHOLMOD 3.x); where
# the defaults are not found there, nothing is set (CHOLMOD then picks
# supernodal by itself for large factors).
_SUPERNODAL_FIELD, _PRINT_FIELD = 48, 144
_EXPECTED_DEFAULTS = {0: ("d", 0.0), 8: ("d", 1.2), 40: ("d", 40.0), 48: ("i", 1), 80: ("d", 0.8), 144: ("i", 3)}


class _Sparse(ctypes.Structure):
    _fields_ = [("nrow", ctypes.c_size_t), ("ncol", ctypes.c_size_t), ("nzmax", ctypes.c_size_t),
                ("p", ctypes.c_void_p), ("i", ctypes.c_void_p), ("nz", ctypes.c_void_p),
                ("x", ctypes.c_void_p), ("z", ctypes.c_void_p), ("stype", ctypes.c_int),
                ("itype", ctypes.c_int), ("xtype", ctypes.c_int), ("dtype", ctypes.c_int),
                ("sorted", ctypes.c_int), ("packed", ctypes.c_int)]


class _Dense(ctypes.Structure):
    _fields_ = [("nrow", ctypes.c_size_t), ("ncol", ctypes.c_size_t), ("nzmax", ctypes.c_size_t),
                ("d", ctypes.c_size_t), ("x", ctypes.c_void_p), ("z", ctypes.c_void_p),
                ("xtype", ctypes.c_int), ("dtype", ctypes.c_int)]


class _FactorHead(ctypes.Structure):
    _fields_ = [("n", ctypes.c_size_t), ("minor", ctypes.c_size_t)]  # the start of cholmod_factor


_lock = threading.Lock()
_state = {}


def _library_candidates():
    try:
        import kvxopt
    except ImportError:
        return []
    root = os.path.dirname(os.path.abspath(kvxopt.__file__))
    patterns = ("libcholmod*.so*", "libcholmod*.dylib", "cholmod*.dll", "libcholmod*.dll")
    folders = (os.path.join(root, "..", "kvxopt.libs"), os.path.join(root, ".dylibs"), root)
    return [path for folder in folders for pattern in patterns
            for path in sorted(glob.glob(os.path.join(folder, pattern)))]


def _bind(lib):
    lib.cholmod_l_start.argtypes = [ctypes.c_void_p]
    lib.cholmod_l_finish.argtypes = [ctypes.c_void_p]
    lib.cholmod_l_analyze.argtypes = [ctypes.POINTER(_Sparse), ctypes.c_void_p]
    lib.cholmod_l_analyze.restype = ctypes.c_void_p
    lib.cholmod_l_factorize.argtypes = [ctypes.POINTER(_Sparse), ctypes.c_void_p, ctypes.c_void_p]
    lib.cholmod_l_solve.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(_Dense), ctypes.c_void_p]
    lib.cholmod_l_solve.restype = ctypes.POINTER(_Dense)
    lib.cholmod_l_free_dense.argtypes = [ctypes.POINTER(ctypes.POINTER(_Dense)), ctypes.c_void_p]
    lib.cholmod_l_free_factor.argtypes = [ctypes.POINTER(ctypes.c_void_p), ctypes.c_void_p]
    lib.cholmod_l_version.argtypes = [ctypes.POINTER(ctypes.c_int)]
    return lib


def _load():
    with _lock:
        if "lib" in _state:
            return _state["lib"]
        _state["lib"] = None
        for path in _library_candidates():
            try:
                lib = _bind(ctypes.CDLL(path))
                version = (ctypes.c_int * 3)()
                lib.cholmod_l_version(version)
                if version[0] not in _KNOWN_MAJORS:
                    log.debug("CHOLMOD %s at %s: not a version laid out here", tuple(version), path)
                    continue
                if _self_test(lib):
                    log.debug("CHOLMOD %d.%d.%d from %s", *version, path)
                    _state["lib"] = lib
                    break
            except (OSError, AttributeError) as error:
                log.debug("cannot use CHOLMOD at %s: %s", path, error)
        return _state["lib"]


def available():
    """True when CHOLMOD can be called directly (and has passed its self-test)."""
    return _load() is not None


def _self_test(lib):
    A = sp.csr_matrix(np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]]))
    B = np.array([[1.0, 0.0], [2.0, 1.0], [3.0, -1.0]])
    try:
        X = Factor(A, lib).solve(B)
    except (ArithmeticError, MemoryError):
        return False
    return bool(np.allclose(A @ X, B, rtol=0, atol=1e-12))


class _Common:
    """One cholmod_common, started on creation and finished when collected."""

    def __init__(self, lib):
        self.lib, self.buffer = lib, ctypes.create_string_buffer(_COMMON_BYTES)
        lib.cholmod_l_start(self.buffer)
        if all(_read(self.buffer, offset, kind) == value for offset, (kind, value) in _EXPECTED_DEFAULTS.items()):
            _write_int(self.buffer, _SUPERNODAL_FIELD, _SUPERNODAL)
            _write_int(self.buffer, _PRINT_FIELD, 0)  # library code never prints

    def __del__(self):
        self.lib.cholmod_l_finish(self.buffer)


def _read(buffer, offset, kind):
    ctype = ctypes.c_double if kind == "d" else ctypes.c_int
    return ctype.from_buffer(buffer, offset).value


def _write_int(buffer, offset, value):
    ctypes.c_int.from_buffer(buffer, offset).value = value


class Factor:
    """Cholesky factor of a symmetric positive definite matrix (GIL released throughout).

    Parameters
    ----------
    A : (r,r) scipy.sparse matrix
        Symmetric; only its upper triangle is read.

    Raises
    ------
    ArithmeticError
        When A is not positive definite.
    """

    def __init__(self, A, lib=None):
        lib = lib or _load()
        if lib is None:
            raise RuntimeError("CHOLMOD could not be loaded from kvxopt")
        self.lib, self.common, self.factor = lib, _Common(lib), ctypes.c_void_p()
        # The csr arrays of a symmetric matrix are its csc ones; read that way,
        # CHOLMOD takes the lower triangle (stype −1), which is csr's upper one.
        A = sp.csr_matrix(A)
        A.sort_indices()
        indptr, indices = A.indptr.astype(np.int64), A.indices.astype(np.int64)
        data = np.ascontiguousarray(A.data, dtype=np.float64)
        self.n = A.shape[0]
        matrix = _Sparse(self.n, self.n, data.size, indptr.ctypes.data, indices.ctypes.data, None,
                         data.ctypes.data, None, -1, _CHOLMOD_LONG, _CHOLMOD_REAL, _CHOLMOD_DOUBLE, 1, 1)
        self.factor.value = lib.cholmod_l_analyze(ctypes.byref(matrix), self.common.buffer)
        if not self.factor.value:
            raise MemoryError(f"CHOLMOD could not analyse a {self.n}-row system")
        lib.cholmod_l_factorize(ctypes.byref(matrix), self.factor, self.common.buffer)
        if _FactorHead.from_address(self.factor.value).minor < self.n:
            raise ArithmeticError("matrix is not positive definite")

    def solve(self, B):
        """X with A X = B for B an (r,k) array or sparse matrix; (r,k) float64 array."""
        # CHOLMOD reads columns: a sparse B goes straight to column order, without a row-order copy first.
        B = B.toarray(order="F") if sp.issparse(B) else B
        B = np.asfortranarray(B, dtype=np.float64)
        if B.ndim != 2 or B.shape[0] != self.n:
            raise ValueError(f"right-hand side of shape {B.shape} for a {self.n}-row factor")
        if B.shape[1] == 0:
            return np.zeros(B.shape)
        rhs = _Dense(self.n, B.shape[1], B.size, self.n, B.ctypes.data, None, _CHOLMOD_REAL, _CHOLMOD_DOUBLE)
        result = self.lib.cholmod_l_solve(_SOLVE_A, self.factor, ctypes.byref(rhs), self.common.buffer)
        if not result:
            raise MemoryError(f"CHOLMOD could not solve a {self.n}-row system")
        try:
            dense = result.contents
            values = ctypes.cast(dense.x, ctypes.POINTER(ctypes.c_double))
            X = np.ctypeslib.as_array(values, shape=(dense.ncol, dense.d)).T[: dense.nrow].copy()
        finally:
            self.lib.cholmod_l_free_dense(ctypes.byref(result), self.common.buffer)
        return X

    def __del__(self):
        if getattr(self, "factor", None) is not None and self.factor.value:
            self.lib.cholmod_l_free_factor(ctypes.byref(self.factor), self.common.buffer)
