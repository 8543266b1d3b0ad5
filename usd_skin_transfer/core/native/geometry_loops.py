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


def edge_squares(V, F):  # pragma: no cover - compiled
    """``laplacian._edge_squares``: squared length of the edge opposite each corner.

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int64 array

    Returns
    -------
    sq : (3,m) float64 array, ``sq[i, f]`` for the edge opposite corner i of face f
    """
    m = F.shape[0]
    sq = np.empty((3, m))
    for f in range(m):
        for i in range(3):
            p, q = F[f, (i + 2) % 3], F[f, (i + 1) % 3]
            e0, e1, e2 = V[p, 0] - V[q, 0], V[p, 1] - V[q, 1], V[p, 2] - V[q, 2]
            sq[i, f] = e0 * e0 + e1 * e1 + e2 * e2
    return sq


def intrinsic_terms(sq, epsilon):  # pragma: no cover - compiled
    """``laplacian._intrinsic_terms``: cotangents and areas of the lengthened edges.

    Parameters
    ----------
    sq : (3,m) float64 array, squared edge lengths
    epsilon : float, added to every edge length (0: lengths kept)

    Returns
    -------
    cot : (3,m) float64 array, corner cotangents
    double_area : (m,) float64 array
    sq : (3,m) float64 array, squared lengthened edges
    """
    m = sq.shape[1]
    cot = np.empty((3, m))
    double_area = np.empty(m)
    out = np.empty((3, m))
    for f in range(m):
        if epsilon > 0:
            for i in range(3):
                length = np.sqrt(sq[i, f]) + epsilon
                out[i, f] = length * length
        else:
            for i in range(3):
                out[i, f] = sq[i, f]
        a, b, c = np.sqrt(out[0, f]), np.sqrt(out[1, f]), np.sqrt(out[2, f])
        if a < b:
            a, b = b, a
        if b < c:
            b, c = c, b
        if a < b:
            a, b = b, a
        heron = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c))
        double_area[f] = 0.5 * np.sqrt(max(heron, 0.0))
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            cot[i, f] = (out[j, f] + out[k, f] - out[i, f]) / (2.0 * double_area[f])
    return cot, double_area, out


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
