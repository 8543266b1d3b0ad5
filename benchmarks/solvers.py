"""Sparse solvers and smoothing kernels, side by side on the synthetic cases.

Part 1, the inpainting solve.  For each size the system is the reference's:
``Q = -L + L M^-1 L`` (``L = 2 cotmatrix``, Voronoi mass) of the garment,
unknown rows = the rows the reference leaves unmatched, and
``Q_uu X = -Q_uk W_k`` restricted to the k *active* joints (non-zero
right-hand side).  Backends:

* ``igl``              : ``igl.min_quad_with_fixed`` on the full Q, all joints
                         (what the reference does; factor + solve not separable);
* ``cholmod``          : kvxopt CHOLMOD, supernodal, default orderings (AMD, and
                         METIS when AMD's fill is high, if CHOLMOD has METIS);
* ``cholmod-amd``      : supernodal, ``nmethods=1`` with an explicit AMD permutation;
* ``cholmod-nm2``      : supernodal, ``nmethods=2`` without a permutation (AMD only;
                         ``nmethods=1`` without a permutation fails in kvxopt);
* ``cholmod-simplicial``: ``supernodal=0`` (LDL^T), default orderings;
* ``splu``             : scipy SuperLU, MMD(A^T+A), symmetric mode;
* ``factorized``       : ``scipy.sparse.linalg.factorized`` (UMFPACK if
                         scikit-umfpack is installed, else SuperLU/COLAMD).

Variants run alternately (A B C ... A B C ...) and the medians are printed,
with the max abs difference of each solution from igl's.

Part 2, the smoothing sweeps (10 Gauss-Seidel sweeps over the reference's
smoothing region on the inpainted weights): the reference's per-vertex Python
loop, a numba kernel (all columns, in place) and an exact Gauss-Seidel built on
``scipy.sparse.linalg.spsolve_triangular`` (one sweep = one unit lower
triangular solve).

Usage::

    python benchmarks/solvers.py --sizes 50k,200k --repeat 3
    python benchmarks/solvers.py --sizes 1M --repeat 1 --skip splu,factorized
"""

import argparse
import os
import statistics
import sys
import time

import igl
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.dirname(HERE)]
import synthetic  # noqa: E402
from usd_skin_transfer.quality import reference, reference_matching  # noqa: E402

SOLVERS = ("igl", "cholmod", "cholmod-amd", "cholmod-nm2", "cholmod-simplicial", "splu", "factorized")
SMOOTHERS = ("python", "numba", "triangular")


def build_system(n):
    """The reference's inpainting system for the case of size ``n``.

    Returns
    -------
    dict
        ``Q`` (n,n) csc, ``known`` (nk,) int, ``unknown`` (nu,) int,
        ``W_known`` (nk,J), ``A`` = Q_uu (nu,nu) csc, ``B`` (nu,k) rhs of the
        active joints, ``active`` (k,) int, ``V``, ``F``, ``matched``, ``D``.
    """
    V_body, F_body, W_body, V, F = synthetic.make_case(n)
    D = reference_matching.reference_distance(V)
    matched, W_closest = reference_matching.reference_match(V_body, F_body, W_body, V, F, D)
    Q = reference.reference_quadratic(V, F)
    known, unknown = np.flatnonzero(matched), np.flatnonzero(~matched)
    A = sp.csc_matrix(Q[unknown][:, unknown])
    rhs = -(Q[unknown][:, known] @ W_closest[known])
    active = np.flatnonzero(np.abs(rhs).max(axis=0) > 0)
    return {"Q": Q, "known": known.astype(np.int64), "unknown": unknown, "W_closest": W_closest,
            "A": A, "B": np.asfortranarray(rhs[:, active]), "active": active,
            "V": V, "F": F, "matched": matched, "D": D}


# ----------------------------------------------------------------- solvers


def solve_igl(system):
    """igl.min_quad_with_fixed on the full Q, all joints; returns (X (nu,k), times)."""
    Q, known, W = system["Q"], system["known"], system["W_closest"]
    n, J = W.shape
    started = time.perf_counter()
    Z = igl.min_quad_with_fixed(Q, np.zeros((n, J)), known, np.ascontiguousarray(W[known]),
                                sp.csc_matrix((0, n)), np.zeros((0, J)), True)
    total = time.perf_counter() - started
    return Z[system["unknown"]][:, system["active"]], {"factor": float("nan"), "solve": float("nan"),
                                                       "total": total}


def _kv_lower(A):
    """kvxopt spmatrix of the lower triangle of csc ``A`` (nu,nu)."""
    from kvxopt import matrix, spmatrix
    low = sp.tril(A).tocoo()
    return spmatrix(matrix(low.data), matrix(low.row.astype(np.int64)), matrix(low.col.astype(np.int64)),
                    A.shape)


def solve_cholmod(system, supernodal=2, nmethods=0, amd=False):
    """kvxopt CHOLMOD with the given options; returns (X (nu,k), times)."""
    from kvxopt import amd as kv_amd, cholmod, matrix
    saved = dict(cholmod.options)
    cholmod.options.update({"supernodal": supernodal, "nmethods": nmethods})
    try:
        started = time.perf_counter()
        S = _kv_lower(system["A"])
        convert = time.perf_counter() - started
        p = kv_amd.order(S) if amd else None
        F = cholmod.symbolic(S, p=p) if p is not None else cholmod.symbolic(S)
        analyse = time.perf_counter() - started - convert
        cholmod.numeric(S, F)
        factor = time.perf_counter() - started - convert - analyse
        t0 = time.perf_counter()
        X = matrix(system["B"])
        cholmod.solve(F, X)
        X = np.array(X)
        solve = time.perf_counter() - t0
    finally:
        cholmod.options.clear()
        cholmod.options.update(saved)
    return X, {"convert": convert, "analyse": analyse, "factor": factor, "solve": solve,
               "total": convert + analyse + factor + solve}


def solve_splu(system):
    """SuperLU, MMD(A^T+A), symmetric mode; returns (X (nu,k), times)."""
    started = time.perf_counter()
    lu = spla.splu(system["A"], permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    factor = time.perf_counter() - started
    t0 = time.perf_counter()
    X = lu.solve(np.ascontiguousarray(system["B"]))
    solve = time.perf_counter() - t0
    return X, {"factor": factor, "solve": solve, "total": factor + solve}


def solve_factorized(system):
    """scipy.sparse.linalg.factorized, one column at a time; returns (X (nu,k), times)."""
    started = time.perf_counter()
    solve_one = spla.factorized(system["A"])
    factor = time.perf_counter() - started
    t0 = time.perf_counter()
    X = np.column_stack([solve_one(np.ascontiguousarray(b)) for b in system["B"].T])
    solve = time.perf_counter() - t0
    return X, {"factor": factor, "solve": solve, "total": factor + solve}


SOLVER_FUNCTIONS = {
    "igl": solve_igl,
    "cholmod": lambda s: solve_cholmod(s),
    "cholmod-amd": lambda s: solve_cholmod(s, nmethods=1, amd=True),
    "cholmod-nm2": lambda s: solve_cholmod(s, nmethods=2),
    "cholmod-simplicial": lambda s: solve_cholmod(s, supernodal=0),
    "splu": solve_splu,
    "factorized": solve_factorized,
}


def bench_solvers(system, names, repeat):
    """Alternate the solvers; returns {name: {"times": [dict], "diff": float}}."""
    out = {name: {"times": [], "diff": None} for name in names}
    X_ref = None
    for _ in range(repeat):
        for name in names:
            X, times = SOLVER_FUNCTIONS[name](system)
            out[name]["times"].append(times)
            if name == "igl" and X_ref is None:
                X_ref = X
            out[name]["X"] = X
    if X_ref is None:       # igl skipped: compare with the first solver
        X_ref = out[names[0]]["X"]
    for name in names:
        out[name]["diff"] = float(np.abs(out[name].pop("X") - X_ref).max())
    return out


def print_solvers(n, system, results):
    """One table per size."""
    A = system["A"]
    print(f"\n### {n:,d}: Q_uu {A.shape[0]:,d} unknowns, nnz {A.nnz:,d}, "
          f"k = {len(system['active'])} active of {system['W_closest'].shape[1]} joints")
    print("| solver | convert s | analyse s | factor s | solve k cols s | total s | vs igl | max abs diff |")
    print("|---|---|---|---|---|---|---|---|")
    igl_total = statistics.median(t["total"] for t in results["igl"]["times"]) if "igl" in results else None
    for name, res in results.items():
        med = {k: statistics.median(t.get(k, float("nan")) for t in res["times"])
               for k in ("convert", "analyse", "factor", "solve", "total")}
        cells = ["-" if np.isnan(med[k]) else f"{med[k]:.3f}" for k in ("convert", "analyse", "factor", "solve")]
        ratio = f"{igl_total / med['total']:.1f}x" if igl_total else "-"
        print(f"| {name} | " + " | ".join(cells) + f" | {med['total']:.3f} | {ratio} | {res['diff']:.1e} |")


# ----------------------------------------------------------------- smoothing


def _numba_kernel():
    import numba

    @numba.njit(nogil=True, cache=False)
    def sweeps(W, order, indptr, indices, steps, alpha):
        k = W.shape[1]
        acc = np.empty(k)
        for _ in range(steps):
            for i in order:
                start, end = indptr[i], indptr[i + 1]
                if end == start:
                    for c in range(k):
                        W[i, c] *= 1.0 - alpha
                    continue
                acc[:] = 0.0
                for p in range(start, end):
                    j = indices[p]
                    for c in range(k):
                        acc[c] += W[j, c]
                inv = alpha / (end - start)
                for c in range(k):
                    W[i, c] = (1.0 - alpha) * W[i, c] + inv * acc[c]
    return sweeps


def _adjacency(F, n):
    """(n,n) csr 0/1 vertex adjacency, sorted indices."""
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    A = sp.coo_matrix((np.ones(i.size), (i, j)), shape=(n, n)).tocsr()
    A = ((A + A.T) > 0).astype(np.float64).tocsr()
    A.setdiag(0)
    A.eliminate_zeros()
    A.sort_indices()
    return A


def smooth_python(W, F, region, steps=10, alpha=0.2):
    return reference.reference_smooth(F, W, region, steps, alpha)


def smooth_numba(W, F, region, steps=10, alpha=0.2, _kernel=[]):
    if not _kernel:
        _kernel.append(_numba_kernel())
    A = _adjacency(F, len(W))
    out = np.ascontiguousarray(W, dtype=np.float64).copy()
    _kernel[0](out, np.flatnonzero(region), A.indptr, A.indices, steps, alpha)
    return out


def smooth_triangular(W, F, region, steps=10, alpha=0.2):
    """Exact Gauss-Seidel: each sweep is a unit lower-triangular solve on the region rows."""
    n = len(W)
    A = _adjacency(F, n)
    R = np.flatnonzero(region)
    outside = np.flatnonzero(~region)
    deg = np.asarray(A.sum(axis=1)).ravel()[R]
    scale = np.where(deg > 0, alpha / np.maximum(deg, 1), 0.0)
    S = sp.diags(scale) @ A[R]                       # (r,n): alpha * mean over the ring
    S_rr = sp.csr_matrix(S[:, R])
    lower = sp.eye(len(R), format="csr") - sp.tril(S_rr, k=-1, format="csr")
    upper = sp.triu(S_rr, k=1, format="csr")
    S_out = sp.csr_matrix(S[:, outside])
    out = np.array(W, dtype=np.float64)
    fixed = S_out @ out[outside]
    w = out[R]
    for _ in range(steps):
        b = (1.0 - alpha) * w + upper @ w + fixed
        w = spla.spsolve_triangular(lower, b, lower=True, unit_diagonal=True)
    out[R] = w
    return out


SMOOTHER_FUNCTIONS = {"python": smooth_python, "numba": smooth_numba, "triangular": smooth_triangular}


def bench_smoothing(system, names, repeat):
    """Alternate the smoothers on the reference's region; returns {name: (times, diff)}."""
    V, F, matched = system["V"], system["F"], system["matched"]
    W = reference.reference_inpaint(V, F, system["W_closest"], matched)
    region = reference.reference_smoothing_region(V, F, matched, system["D"])
    if "numba" in names:
        smooth_numba(W[:50], np.array([[0, 1, 2]]), np.ones(50, bool))       # compile
    times = {name: [] for name in names}
    results = {}
    for _ in range(repeat):
        for name in names:
            started = time.perf_counter()
            results[name] = SMOOTHER_FUNCTIONS[name](W, F, region)
            times[name].append(time.perf_counter() - started)
    base = results.get("python", results[names[0]])
    return {name: (times[name], float(np.abs(results[name] - base).max())) for name in names}, int(region.sum())


def print_smoothing(n, results, region_size):
    print(f"\n### smoothing {n:,d}: region {region_size:,d} vertices, 10 sweeps")
    print("| method | median s | vs python | max abs diff vs python |")
    print("|---|---|---|---|")
    base = statistics.median(results["python"][0]) if "python" in results else None
    for name, (times, diff) in results.items():
        med = statistics.median(times)
        ratio = f"{base / med:.1f}x" if base else "-"
        print(f"| {name} | {med:.3f} | {ratio} | {diff:.1e} |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="50k,200k")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--skip", default="", help="comma-separated solvers / smoothers to leave out")
    parser.add_argument("--no-smoothing", action="store_true")
    args = parser.parse_args(argv)
    skip = set(filter(None, args.skip.split(",")))
    solvers = [s for s in SOLVERS if s not in skip]
    smoothers = [s for s in SMOOTHERS if s not in skip]
    for n in (synthetic.parse_size(s) for s in args.sizes.split(",") if s.strip()):
        system = build_system(n)
        print_solvers(n, system, bench_solvers(system, solvers, args.repeat))
        if not args.no_smoothing and smoothers:
            print_smoothing(n, *bench_smoothing(system, smoothers, args.repeat))
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
