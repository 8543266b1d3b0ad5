"""Compiled influence pruning: the cut of every row.

Plain Python over canonical CSR arrays; :func:`jit.compiled` compiles them.
``influences`` holds the numpy twin they are tested against.
"""

import numpy as np

# Called from the compiled loops, so compiled with them (see jit.compiled).
JIT_HELPERS = ("_normalised_row", "_rank_largest", "_row_buffers")


def _normalised_row(indptr, indices, data, row, values, columns):  # pragma: no cover - compiled
    """Clamp row ``row`` at zero and normalise it into ``values`` / ``columns``; returns its entry count."""
    count, total = 0, 0.0
    for p in range(indptr[row], indptr[row + 1]):
        v = max(data[p], 0.0) if data[p] == data[p] else data[p]
        if v != 0.0:
            values[count], columns[count] = v, indices[p]
            total += v
            count += 1
    scale = 1.0 / total if total > 0 else 0.0
    kept = 0
    for i in range(count):
        v = values[i] * scale
        if v != 0.0:
            values[kept], columns[kept] = v, columns[i]
            kept += 1
    return kept


def _rank_largest(values, kept, K, top):  # pragma: no cover - compiled
    """Positions of the K+1 largest of ``values[:kept]`` into ``top``, descending; returns how many.

    An equal later value ranks after, so ties go to the lower column.
    """
    ranked = 0
    for i in range(kept):
        slot = ranked
        while slot > 0 and values[top[slot - 1]] < values[i]:
            slot -= 1
        if slot <= K:
            for s in range(min(ranked, K), slot, -1):
                top[s] = top[s - 1]
            top[slot] = i
            ranked = min(ranked + 1, K + 1)
    return ranked


def _row_buffers(indptr, indices, K):  # pragma: no cover - compiled
    widest = 0
    for row in range(indptr.size - 1):
        widest = max(widest, indptr[row + 1] - indptr[row])
    return np.empty(widest), np.empty(widest, dtype=indices.dtype), np.empty(K + 1, dtype=np.int64)


def limit_rows(indptr, indices, data, max_influences, smooth, floor):  # pragma: no cover - compiled
    """``influences.limit_influences`` on canonical CSR arrays, one row at a time.

    Clamp negatives, normalise, keep the K largest (ties: lower column first),
    subtract the (K+1)-th largest when ``smooth``, fade weights below ``2·floor`` and
    normalise again. Agrees with the numpy form to rounding (its row sums are
    pairwise, these sequential).

    Returns
    -------
    new_indptr, new_indices, new_data : CSR arrays, at most K entries per row
    """
    n = indptr.size - 1
    K = max_influences
    new_indptr = np.zeros(n + 1, dtype=np.int64)
    new_indices = np.empty(min(data.size, n * K), dtype=indices.dtype)
    new_data = np.empty(min(data.size, n * K))
    values, columns, top = _row_buffers(indptr, indices, K)
    q = 0
    for row in range(n):
        kept = _normalised_row(indptr, indices, data, row, values, columns)
        ranked = _rank_largest(values, kept, K, top)
        cut = values[top[K]] if smooth and ranked == K + 1 else 0.0
        winners = min(ranked, K)
        for a in range(1, winners):  # back to column order
            b = a
            while b > 0 and top[b - 1] > top[b]:
                top[b - 1], top[b] = top[b], top[b - 1]
                b -= 1
        start, total = q, 0.0
        for s in range(winners):
            v = max(values[top[s]] - cut, 0.0)
            if v < 2.0 * floor:  # the floor ramp of influences.fade_small
                v = 2.0 * (v - floor) if v > floor else 0.0
            if v > 0.0:
                new_indices[q], new_data[q] = columns[top[s]], v
                total += v
                q += 1
        scale = 1.0 / total if total > 0 else 0.0
        end = start
        for p in range(start, q):
            v = new_data[p] * scale
            if v != 0.0:
                new_indices[end], new_data[end] = new_indices[p], v
                end += 1
        q = end
        new_indptr[row + 1] = q
    return new_indptr, new_indices[:q], new_data[:q]
