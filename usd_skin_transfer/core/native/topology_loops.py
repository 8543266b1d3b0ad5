"""Compiled topology loops: consistent orientation, vertex-connected pieces and the
vertex adjacency.

Plain Python over numpy arrays; :func:`jit.compiled` compiles them with numba.
Each has a numpy (or libigl) twin in the module that uses it, and the tests check
one against the other, compiled and not.
"""

import numpy as np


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


def vertex_adjacency(F, n):  # pragma: no cover - compiled
    """CSR arrays of ``neighbourhood.adjacency``: sorted unique neighbours, no self loops.

    Parameters
    ----------
    F : (m,3) int64 array
    n : int

    Returns
    -------
    indptr : (n+1,) int64 array
    indices : (nnz,) int32 array
    """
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
