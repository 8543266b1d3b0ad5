"""Compiled weight loops: Jacobi smoothing sweeps, dense row blocks and their
replacement, the body-weight blend and the lower triangle handed to CHOLMOD.

Plain Python over numpy arrays; :func:`jit.compiled` compiles them with numba.
Each has a numpy twin in the module that uses it, and the tests check one against
the other, compiled and not.
"""

import numpy as np


def jacobi_sweep(read, write, rows, indptr, indices, strength):  # pragma: no cover - compiled
    """One sweep ``w_i ← (1 − s)·w_i + s·mean(w_j)`` over ``rows``: from ``read`` into ``write``.

    ``read`` is never written, so chunks of ``rows`` can run on several
    threads at once (the compiled loop releases the GIL).

    Parameters
    ----------
    read, write : (r,k) float64 arrays, distinct; ``write`` modified in place
    rows : (s,) int array, rows to update
    indptr, indices : CSR arrays of the (r,r) row adjacency
    strength : (r,) float64 array, the blend factor of each row
    """
    k = read.shape[1]
    acc = np.empty(k)
    for row in rows:
        start = indptr[row]
        end = indptr[row + 1]
        if end == start:
            continue
        acc[:] = 0.0
        for p in range(start, end):
            nb = indices[p]
            for c in range(k):
                acc[c] += read[nb, c]
        inv = strength[row] / (end - start)
        keep = 1.0 - strength[row]
        for c in range(k):
            write[row, c] = keep * read[row, c] + inv * acc[c]


def replace_rows(indptr, indices, data, region, values, value_rows, columns):  # pragma: no cover - compiled
    """CSR arrays of a matrix whose ``region`` rows are replaced by dense ``values``.

    Parameters
    ----------
    indptr, indices, data : canonical CSR arrays of the (n,J) input
    region : (n,) bool array
    values : (s,a) float64 array
    value_rows : (r,) int array
        Row of ``values`` for each region row, in ascending order (read in
        place: no (r,a) copy).
    columns : (a,) int array, ascending, the columns of ``values``

    Returns
    -------
    new_indptr, new_indices, new_data : CSR arrays, explicit zeros dropped
    """
    n = region.size
    new_indptr = np.zeros(n + 1, dtype=np.int64)
    k = 0
    for row in range(n):
        count = 0
        if region[row]:
            v = value_rows[k]
            for c in range(values.shape[1]):
                if values[v, c] != 0.0:
                    count += 1
            k += 1
        else:
            for p in range(indptr[row], indptr[row + 1]):
                if data[p] != 0.0:
                    count += 1
        new_indptr[row + 1] = new_indptr[row] + count
    new_indices = np.empty(new_indptr[n], dtype=indices.dtype)
    new_data = np.empty(new_indptr[n], dtype=np.float64)
    k = 0
    for row in range(n):
        q = new_indptr[row]
        if region[row]:
            v = value_rows[k]
            for c in range(values.shape[1]):
                if values[v, c] != 0.0:
                    new_indices[q] = columns[c]
                    new_data[q] = values[v, c]
                    q += 1
            k += 1
        else:
            for p in range(indptr[row], indptr[row + 1]):
                if data[p] != 0.0:
                    new_indices[q] = indices[p]
                    new_data[q] = data[p]
                    q += 1
    return new_indptr, new_indices, new_data


def gather_rows(indptr, indices, data, rows, slot, width):  # pragma: no cover - compiled
    """Dense block of CSR ``rows``; column j of the input goes to ``slot[j]``.

    Parameters
    ----------
    indptr, indices, data : CSR arrays of the (n,J) input
    rows : (r,) int array
    slot : (J,) int array
    width : int

    Returns
    -------
    dense : (r,width) float64 array
    """
    dense = np.zeros((rows.size, width))
    for i in range(rows.size):
        row = rows[i]
        for p in range(indptr[row], indptr[row + 1]):
            dense[i, slot[indices[p]]] += data[p]
    return dense


def blend_rows(corners, bary, indptr, indices, data, n_columns):  # pragma: no cover - compiled
    """CSR arrays of ``pick @ W``: each row the ``bary``-weighted sum of three CSR rows.

    The same products and sums, in the same order, as scipy's product of the
    canonical (q,nb) barycentric matrix with ``W``: corners by ascending point,
    repeated corners merged first. Columns come out sorted.

    Parameters
    ----------
    corners : (q,3) int64 array, body points of each query's triangle
    bary : (q,3) float64 array
    indptr, indices, data : canonical CSR arrays of the (nb,J) body weights
    n_columns : int, J
    """
    q = corners.shape[0]
    widest = 0
    for v in range(indptr.size - 1):
        widest = max(widest, indptr[v + 1] - indptr[v])
    out_indptr = np.zeros(q + 1, dtype=np.int64)
    out_indices = np.empty(q * 3 * widest, dtype=indices.dtype)
    out_data = np.empty(q * 3 * widest)
    acc = np.zeros(n_columns)
    seen = np.full(n_columns, -1, dtype=np.int64)
    touched = np.empty(3 * widest, dtype=np.int64)
    points = np.empty(3, dtype=np.int64)
    weights = np.empty(3)
    nnz = 0
    for row in range(q):
        used = 0
        for k in range(3):  # insertion by point; a repeated point adds its coordinate
            v, b = corners[row, k], bary[row, k]
            slot = used
            for s in range(used):
                if points[s] == v:
                    slot = -1
                    weights[s] += b
                    break
            if slot < 0:
                continue
            while slot > 0 and points[slot - 1] > v:
                points[slot], weights[slot] = points[slot - 1], weights[slot - 1]
                slot -= 1
            points[slot], weights[slot] = v, b
            used += 1
        count = 0
        for s in range(used):
            v, b = points[s], weights[s]
            for p in range(indptr[v], indptr[v + 1]):
                j = indices[p]
                if seen[j] != row:
                    seen[j] = row
                    acc[j] = 0.0
                    touched[count] = j
                    count += 1
                acc[j] += b * data[p]
        for a in range(1, count):
            b = a
            while b > 0 and touched[b - 1] > touched[b]:
                touched[b - 1], touched[b] = touched[b], touched[b - 1]
                b -= 1
        for a in range(count):
            j = touched[a]
            if acc[j] != 0.0:
                out_indices[nnz], out_data[nnz] = j, acc[j]
                nnz += 1
        out_indptr[row + 1] = nnz
    return out_indptr, out_indices[:nnz], out_data[:nnz]


def lower_triangle(indptr, indices, data):  # pragma: no cover - compiled
    """Row, column and value of every stored entry on or below the diagonal of a CSR matrix.

    Returns
    -------
    rows, cols : (k,) int64 arrays
    vals : (k,) float64 array
    """
    n = indptr.size - 1
    count = 0
    for row in range(n):
        for p in range(indptr[row], indptr[row + 1]):
            if indices[p] <= row:
                count += 1
    rows = np.empty(count, dtype=np.int64)
    cols = np.empty(count, dtype=np.int64)
    vals = np.empty(count)
    k = 0
    for row in range(n):
        for p in range(indptr[row], indptr[row + 1]):
            if indices[p] <= row:
                rows[k], cols[k], vals[k] = row, indices[p], data[p]
                k += 1
    return rows, cols, vals
