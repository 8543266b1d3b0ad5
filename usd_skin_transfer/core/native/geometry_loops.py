"""Compiled geometry loops: normals, cotangent terms, the Laplacian, the Voronoi
mass, edge lengths and barycentric coordinates.

Plain Python over numpy arrays; :func:`jit.compiled` compiles them with numba.
Each has a numpy (or libigl) twin in the module that uses it, and the tests check
one against the other, compiled and not.
"""

import numpy as np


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
    """``laplacian._triangle_terms`` in one pass.

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int64 array
    max_cotangent : float

    Returns
    -------
    cot : (3,m) float64 array, clamped corner cotangents
    double_area : (m,) float64 array
    sq : (3,m) float64 array, squared edge opposite each corner
    """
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
        total, diagonal = 0.0, -1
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


def csr_edge_lengths(V, indptr, indices):  # pragma: no cover - compiled
    """Length of every stored edge of a CSR adjacency, summed x², y², z² in that order.

    Parameters
    ----------
    V : (n,3) float64 array
    indptr, indices : CSR arrays of the (n,n) adjacency

    Returns
    -------
    lengths : (nnz,) float64 array, in CSR order
    """
    lengths = np.empty(indices.size)
    for row in range(indptr.size - 1):
        for p in range(indptr[row], indptr[row + 1]):
            j = indices[p]
            dx, dy, dz = V[row, 0] - V[j, 0], V[row, 1] - V[j, 1], V[row, 2] - V[j, 2]
            lengths[p] = np.sqrt(dx * dx + dy * dy + dz * dz)
    return lengths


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


def blend_normals(corners, bary, N):  # pragma: no cover - compiled
    """Unit normals blended from three corner normals each (zero where they cancel).

    Parameters
    ----------
    corners : (q,3) int64 array
    bary : (q,3) float64 array
    N : (n,3) float64 array, per-point normals

    Returns
    -------
    normals : (q,3) float64 array
    """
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
