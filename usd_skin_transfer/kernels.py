"""Loops compiled with numba, for the stages where numpy needs several passes.

Each kernel is plain Python over numpy arrays, so it also runs uncompiled
(tests cross-check it that way and against the numpy formulation it speeds
up). :func:`compiled` imports numba on first need only: its import and cache
load cost about 0.5 s and 50 MiB once per process, more than small garments
save, so callers choose the kernel by size.
"""

import functools
import sys

import numpy as np


def numba_loaded():
    """True when numba is already imported in this process (the load is paid)."""
    return "numba" in sys.modules


@functools.cache
def compiled(kernel):
    """``kernel`` compiled with numba (cached on disk); the Python function without numba."""
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a declared dependency
        return kernel
    return numba.njit(cache=True, nogil=True)(kernel)


def gauss_seidel_sweeps(W, order, indptr, indices, steps, strength):  # pragma: no cover - compiled
    """In-place sweeps ``w_i ← (1 − s)·w_i + s·mean(w_j)`` over ``order`` ((r,k) W)."""
    k = W.shape[1]
    acc = np.empty(k)
    for _ in range(steps):
        for row in order:
            start = indptr[row]
            end = indptr[row + 1]
            if end == start:
                continue
            acc[:] = 0.0
            for p in range(start, end):
                nb = indices[p]
                for c in range(k):
                    acc[c] += W[nb, c]
            inv = strength / (end - start)
            for c in range(k):
                W[row, c] = (1.0 - strength) * W[row, c] + inv * acc[c]


def winding_flips(F, n):  # pragma: no cover - compiled
    """Faces to reverse so each patch winds like its lowest face, by breadth-first search.

    A patch is faces joined across edges that have exactly two faces. The flip
    of a face relative to its patch's lowest face does not depend on the visiting
    order, so this equals the double-cover components of ``cleanup``.

    Parameters
    ----------
    F : (m,3) int64 array, no face with a repeated corner
    n : int, number of points

    Returns
    -------
    flip : (m,) int8 array
        1 to reverse the face, 0 to keep it; ``flip[0] == -1`` when parity is
        undefined (a non-orientable patch, or two faces on the same three points
        across an edge).
    """
    m = F.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    for f in range(m):
        for k in range(3):
            start[F[f, k] + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    # Half-edges by tail point: the face of each and the point it runs to, side
    # by side so the scans below read contiguous memory.
    out_face = np.empty(3 * m, dtype=np.int64)
    out_head = np.empty(3 * m, dtype=np.int64)
    for f in range(m):
        for k in range(3):
            a = F[f, k]
            out_face[fill[a]] = f
            out_head[fill[a]] = F[f, (k + 1) % 3]
            fill[a] += 1
    flip = np.full(m, -1, dtype=np.int8)
    queue = np.empty(m, dtype=np.int64)
    for seed in range(m):
        if flip[seed] >= 0:
            continue
        flip[seed] = 0
        queue[0] = seed
        first, last = 0, 1
        while first < last:
            f = queue[first]
            first += 1
            for k in range(3):
                a, b = F[f, k], F[f, (k + 1) % 3]
                faces, other, same_way = 0, -1, 0
                for p in range(start[a], start[a + 1]):
                    if out_head[p] == b:
                        faces += 1
                        if out_face[p] != f:
                            other, same_way = out_face[p], 1
                for p in range(start[b], start[b + 1]):
                    if out_head[p] == a:
                        faces += 1
                        other, same_way = out_face[p], 0
                if faces != 2 or other < 0:
                    continue
                c = F[f, (k + 2) % 3]
                if c == F[other, 0] or c == F[other, 1] or c == F[other, 2]:
                    flip[0] = -1  # the same three points: bfs_orient's visiting order decides
                    return flip
                want = flip[f] ^ same_way
                if flip[other] < 0:
                    flip[other] = want
                    queue[last] = other
                    last += 1
                elif flip[other] != want:
                    flip[0] = -1
                    return flip
    return flip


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


def face_normal_sums(V, F):  # pragma: no cover - compiled
    """Per-point sums of face normals (length 2·area) and of their lengths.

    Adds corner 0 of every face first, then corners 1 and 2, as ``np.bincount``
    over ``F.T.ravel()`` does, so the sums are the same bit for bit.

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int64 array

    Returns
    -------
    N : (n,3) float64 array
    magnitude : (n,) float64 array
    """
    m = F.shape[0]
    normals = np.empty((m, 3))
    lengths = np.empty(m)
    for f in range(m):
        i, j, k = F[f, 0], F[f, 1], F[f, 2]
        a0, a1, a2 = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
        b0, b1, b2 = V[k, 0] - V[i, 0], V[k, 1] - V[i, 1], V[k, 2] - V[i, 2]
        x, y, z = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        normals[f, 0], normals[f, 1], normals[f, 2] = x, y, z
        lengths[f] = np.sqrt(x * x + y * y + z * z)
    N = np.zeros((V.shape[0], 3))
    magnitude = np.zeros(V.shape[0])
    for c in range(3):
        for f in range(m):
            v = F[f, c]
            N[v, 0] += normals[f, 0]
            N[v, 1] += normals[f, 1]
            N[v, 2] += normals[f, 2]
            magnitude[v] += lengths[f]
    return N, magnitude


def triangle_terms(V, F, max_cotangent):  # pragma: no cover - compiled
    """``laplacian._triangle_terms`` in one pass: cotangents (3,m), 2·areas (m,), squared edges (3,m)."""
    m = F.shape[0]
    cot = np.empty((3, m))
    double_area = np.empty(m)
    sq = np.empty((3, m))
    tiny = np.finfo(np.float64).tiny
    P = np.empty((3, 3))
    for f in range(m):
        for i in range(3):
            for d in range(3):
                P[i, d] = V[F[f, i], d]
        a0, a1, a2 = P[1, 0] - P[0, 0], P[1, 1] - P[0, 1], P[1, 2] - P[0, 2]
        b0, b1, b2 = P[2, 0] - P[0, 0], P[2, 1] - P[0, 1], P[2, 2] - P[0, 2]
        x, y, z = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        double_area[f] = np.sqrt(x * x + y * y + z * z)
        for i in range(3):
            p, q = (i + 2) % 3, (i + 1) % 3
            e0, e1, e2 = P[p, 0] - P[q, 0], P[p, 1] - P[q, 1], P[p, 2] - P[q, 2]
            sq[i, f] = e0 * e0 + e1 * e1 + e2 * e2
        floor = max(max(sq[0, f], sq[1, f]), sq[2, f]) / max_cotangent
        safe_area = max(double_area[f], max(floor, tiny))
        for i in range(3):
            p, q = (i + 1) % 3, (i + 2) % 3
            a0, a1, a2 = P[p, 0] - P[i, 0], P[p, 1] - P[i, 1], P[p, 2] - P[i, 2]
            b0, b1, b2 = P[q, 0] - P[i, 0], P[q, 1] - P[i, 1], P[q, 2] - P[i, 2]
            value = ((a0 * b0 + a2 * b2) + a1 * b1) / safe_area
            cot[i, f] = min(max(value, -max_cotangent), max_cotangent)
    return cot, double_area, sq


def limit_rows(indptr, indices, data, max_influences, smooth, floor):  # pragma: no cover - compiled
    """``influences.limit_influences`` on canonical CSR arrays, one row at a time.

    Clamp negatives, normalise, keep the K largest (ties: lower column first),
    subtract the (K+1)-th largest when ``smooth``, drop weights below ``floor``
    and normalise again. Agrees with the numpy form to rounding (its row sums
    are pairwise, these sequential).

    Returns
    -------
    new_indptr, new_indices, new_data : CSR arrays, at most K entries per row
    """
    n = indptr.size - 1
    K = max_influences
    new_indptr = np.zeros(n + 1, dtype=np.int64)
    new_indices = np.empty(min(data.size, n * K), dtype=indices.dtype)
    new_data = np.empty(min(data.size, n * K))
    widest = 0
    for row in range(n):
        widest = max(widest, indptr[row + 1] - indptr[row])
    values = np.empty(widest)
    columns = np.empty(widest, dtype=indices.dtype)
    top = np.empty(K + 1, dtype=np.int64)
    q = 0
    for row in range(n):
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
        ranked = 0  # the K+1 largest, descending; an equal later value ranks after
        for i in range(kept):
            slot = ranked
            while slot > 0 and values[top[slot - 1]] < values[i]:
                slot -= 1
            if slot <= K:
                for s in range(min(ranked, K), slot, -1):
                    top[s] = top[s - 1]
                top[slot] = i
                ranked = min(ranked + 1, K + 1)
        cut = values[top[K]] if smooth and ranked == K + 1 else 0.0
        winners = min(ranked, K)
        for a in range(1, winners):  # back to column order
            b = a
            while b > 0 and top[b - 1] > top[b]:
                top[b - 1], top[b] = top[b], top[b - 1]
                b -= 1
        start, total = q, 0.0
        for s in range(winners):
            v = values[top[s]] - cut
            if not v < floor:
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


def gather_rows(indptr, indices, data, rows, slot, width):  # pragma: no cover - compiled
    """Dense (r, width) block of CSR ``rows``; column j of the input goes to ``slot[j]``."""
    dense = np.zeros((rows.size, width))
    for i in range(rows.size):
        row = rows[i]
        for p in range(indptr[row], indptr[row + 1]):
            dense[i, slot[indices[p]]] += data[p]
    return dense


def vertex_pieces(F, n):  # pragma: no cover - compiled
    """Vertex-connected pieces by union-find, numbered by their lowest point.

    Returns
    -------
    labels : (n,) int64 array, -1 for points in no face
    count : int
    """
    parent = np.arange(n)
    referenced = np.zeros(n, dtype=np.bool_)
    for f in range(F.shape[0]):
        for k in range(3):
            referenced[F[f, k]] = True
        for k in range(2):
            a, b = F[f, k], F[f, k + 1]
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            while parent[b] != b:
                parent[b] = parent[parent[b]]
                b = parent[b]
            if a != b:
                parent[max(a, b)] = min(a, b)
    labels = np.full(n, -1, dtype=np.int64)
    ids = np.full(n, -1, dtype=np.int64)
    count = 0
    for v in range(n):
        if referenced[v]:
            root = v
            while parent[root] != root:
                root = parent[root]
            if ids[root] < 0:
                ids[root] = count
                count += 1
            labels[v] = ids[root]
    return labels, count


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


def cotangent_laplacian(F, cot, n):  # pragma: no cover - compiled
    """CSR arrays of ``laplacian._laplacian``: S = ½(C + Cᵀ) by edges, L = S − diag(S·1).

    Entries are bucketed by row and merged by column in one pass; the numpy
    form sums each row pairwise, this one in column order (agrees to rounding).

    Parameters
    ----------
    F : (m,3) int64 array
    cot : (3,m) float64 array, corner i is opposite the edge (i+1, i+2)
    n : int

    Returns
    -------
    indptr, indices (int32), data : canonical CSR arrays, exact zeros dropped
    """
    m = F.shape[0]
    count = np.zeros(n + 1, dtype=np.int64)
    for f in range(m):
        for i in range(3):
            count[F[f, (i + 1) % 3] + 1] += 1
            count[F[f, (i + 2) % 3] + 1] += 1
    for v in range(n):
        count[v + 1] += count[v]
    fill = count[:-1].copy()
    cols = np.empty(6 * m, dtype=np.int64)
    vals = np.empty(6 * m)
    for f in range(m):
        for i in range(3):
            a, b, half = F[f, (i + 1) % 3], F[f, (i + 2) % 3], 0.5 * cot[i, f]
            cols[fill[a]], vals[fill[a]] = b, half
            fill[a] += 1
            cols[fill[b]], vals[fill[b]] = a, half
            fill[b] += 1
    indptr = np.zeros(n + 1, dtype=np.int64)
    indices = np.empty(6 * m + n, dtype=np.int32)
    data = np.empty(6 * m + n)
    q = 0
    for row in range(n):
        lo, hi = count[row], count[row + 1]
        for a in range(lo + 1, hi):  # insertion sort of the row by column
            b = a
            while b > lo and cols[b - 1] > cols[b]:
                cols[b - 1], cols[b] = cols[b], cols[b - 1]
                vals[b - 1], vals[b] = vals[b], vals[b - 1]
                b -= 1
        start, total, diagonal = q, 0.0, -1
        p = lo
        while p < hi:
            c, v = cols[p], vals[p]
            p += 1
            while p < hi and cols[p] == c:
                v += vals[p]
                p += 1
            if c > row and diagonal < 0:  # the diagonal goes before the first column past it
                diagonal = q
                indices[q], data[q] = row, 0.0
                q += 1
            if c == row:
                diagonal = q
            if v != 0.0 or c == row:
                indices[q], data[q] = c, v
                total += v
                q += 1
        if diagonal < 0:
            diagonal = q
            indices[q], data[q] = row, 0.0
            q += 1
        data[diagonal] -= total
        if data[diagonal] == 0.0:  # an isolated point: no entry, as the numpy form
            for r in range(diagonal, q - 1):
                indices[r], data[r] = indices[r + 1], data[r + 1]
            q -= 1
        indptr[row + 1] = q
    return indptr, indices[:q], data[:q]


def corner_mass_sums(F, cot, double_area, sq, n):  # pragma: no cover - compiled
    """Per-point sums of mixed-Voronoi corner areas, in ``np.bincount(F.ravel())`` order.

    Returns
    -------
    mass : (n,) float64 array, before the floor of ``laplacian._voronoi``
    """
    mass = np.zeros(n)
    for f in range(F.shape[0]):
        area = 0.5 * double_area[f]
        obtuse = cot[0, f] < 0 or cot[1, f] < 0 or cot[2, f] < 0
        for i in range(3):
            if obtuse:
                value = area / 2.0 if cot[i, f] < 0 else area / 4.0
            else:
                j, k = (i + 2) % 3, (i + 1) % 3
                value = (sq[j, f] * cot[j, f] + sq[k, f] * cot[k, f]) / 8.0
            mass[F[f, i]] += value
    return mass


def clipped_barycentric(P, V, corners):  # pragma: no cover - compiled
    """Barycentric coordinates of points in their triangles, clipped to [0,1] and renormalised.

    The formula of ``igl.barycentric_coordinates``; a degenerate triangle (no
    finite coordinates) gives its first corner.

    Parameters
    ----------
    P : (q,3) float64 array
    V : (n,3) float64 array
    corners : (q,3) int64 array

    Returns
    -------
    bary : (q,3) float64 array
    """
    q = P.shape[0]
    bary = np.empty((q, 3))
    for i in range(q):
        a, b, c = corners[i, 0], corners[i, 1], corners[i, 2]
        v0 = (V[b, 0] - V[a, 0], V[b, 1] - V[a, 1], V[b, 2] - V[a, 2])
        v1 = (V[c, 0] - V[a, 0], V[c, 1] - V[a, 1], V[c, 2] - V[a, 2])
        v2 = (P[i, 0] - V[a, 0], P[i, 1] - V[a, 1], P[i, 2] - V[a, 2])
        d00 = v0[0] * v0[0] + v0[1] * v0[1] + v0[2] * v0[2]
        d01 = v0[0] * v1[0] + v0[1] * v1[1] + v0[2] * v1[2]
        d11 = v1[0] * v1[0] + v1[1] * v1[1] + v1[2] * v1[2]
        d20 = v2[0] * v0[0] + v2[1] * v0[1] + v2[2] * v0[2]
        d21 = v2[0] * v1[0] + v2[1] * v1[1] + v2[2] * v1[2]
        denom = d00 * d11 - d01 * d01
        x, y, z = 1.0, 0.0, 0.0
        if denom != 0.0:
            y = (d11 * d20 - d01 * d21) / denom
            z = (d00 * d21 - d01 * d20) / denom
            x = 1.0 - y - z
            if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
                x, y, z = 1.0, 0.0, 0.0
        x, y, z = min(max(x, 0.0), 1.0), min(max(y, 0.0), 1.0), min(max(z, 0.0), 1.0)
        total = x + y + z
        bary[i, 0], bary[i, 1], bary[i, 2] = x / total, y / total, z / total
    return bary


def lower_triangle(indptr, indices, data):  # pragma: no cover - compiled
    """Row, column and value of every stored entry on or below the diagonal of a CSR matrix."""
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


def vertex_adjacency(F, n):  # pragma: no cover - compiled
    """CSR arrays of ``smoothing.adjacency``: sorted unique neighbours, no self loops."""
    m = F.shape[0]
    count = np.zeros(n + 1, dtype=np.int64)
    for f in range(m):
        for k in range(3):
            a, b = F[f, k], F[f, (k + 1) % 3]
            if a != b:
                count[a + 1] += 1
                count[b + 1] += 1
    for v in range(n):
        count[v + 1] += count[v]
    fill = count[:-1].copy()
    cols = np.empty(count[n], dtype=np.int64)
    for f in range(m):
        for k in range(3):
            a, b = F[f, k], F[f, (k + 1) % 3]
            if a != b:
                cols[fill[a]] = b
                fill[a] += 1
                cols[fill[b]] = a
                fill[b] += 1
    indptr = np.zeros(n + 1, dtype=np.int64)
    indices = np.empty(count[n], dtype=np.int32)
    q = 0
    for row in range(n):
        lo, hi = count[row], count[row + 1]
        for a in range(lo + 1, hi):
            b = a
            while b > lo and cols[b - 1] > cols[b]:
                cols[b - 1], cols[b] = cols[b], cols[b - 1]
                b -= 1
        for p in range(lo, hi):
            if p == lo or cols[p] != cols[p - 1]:
                indices[q] = cols[p]
                q += 1
        indptr[row + 1] = q
    return indptr, indices[:q]


def csr_edge_lengths(V, indptr, indices):  # pragma: no cover - compiled
    """Length of every stored edge of a CSR adjacency, summed x², y², z² in that order."""
    lengths = np.empty(indices.size)
    for row in range(indptr.size - 1):
        for p in range(indptr[row], indptr[row + 1]):
            j = indices[p]
            dx, dy, dz = V[row, 0] - V[j, 0], V[row, 1] - V[j, 1], V[row, 2] - V[j, 2]
            lengths[p] = np.sqrt(dx * dx + dy * dy + dz * dz)
    return lengths


def blend_normals(corners, bary, N):  # pragma: no cover - compiled
    """Unit normals blended from three corner normals each (zero where they cancel)."""
    q = corners.shape[0]
    out = np.zeros((q, 3))
    for i in range(q):
        x = y = z = 0.0
        for k in range(3):
            v, b = corners[i, k], bary[i, k]
            x += b * N[v, 0]
            y += b * N[v, 1]
            z += b * N[v, 2]
        length = np.sqrt(x * x + y * y + z * z)
        if length > 0:
            out[i, 0], out[i, 1], out[i, 2] = x / length, y / length, z / length
    return out
