"""Compiled closest-point queries on a triangle mesh: a bounding-volume tree.

libigl's AABB query holds the GIL and keeps about 1.3 cores busy; these loops
release it (numba ``nogil``), so chunks of queries run on every core, and each
query starts from the triangle its predecessor found (garment points arrive in
mesh order, so neighbours share their closest triangle), which prunes most of
the tree at once.

The tree: each node's triangles split in two at the median centroid along the
node's longest axis, leaves of at most ``LEAF_SIZE`` triangles. The
point-triangle distance is Ericson's region test (Real-Time Collision
Detection, 5.1.5), the one libigl uses; tests check every query against libigl.

Plain Python over numpy arrays; :func:`jit.compiled` compiles them.
"""

import numpy as np

LEAF_SIZE = 4
# Called from the compiled loops, so compiled with them (see jit.compiled).
JIT_HELPERS = ("_longest_axis", "_on_segment", "_on_edges", "_on_triangle", "_box_distance", "_candidate")
# Deep enough for any tree of halved ranges (depth ≤ log2 of the triangle count).
_STACK = 256


def bvh_nodes(V, F, leaf_size):  # pragma: no cover - compiled
    """A tree over the triangles: each node's range split at the median of its longest axis.

    Parameters
    ----------
    V : (n,3) float64 array
    F : (m,3) int64 array, m ≥ 1
    leaf_size : int

    Returns
    -------
    order : (m,) int64 array
        Triangles in leaf order.
    lo, hi : (k,3) float64 arrays
        Node boxes.
    child : (k,) int64 array
        Index of the first child (the second follows it), −1 for a leaf.
    start, count : (k,) int64 arrays
        The node's range in ``order``.
    """
    m = F.shape[0]
    centroid = np.empty((m, 3))
    for f in range(m):
        for d in range(3):
            centroid[f, d] = (V[F[f, 0], d] + V[F[f, 1], d] + V[F[f, 2], d]) / 3.0
    order = np.arange(m)
    # Halving leaves hold more than leaf_size / 2 triangles: at most 2m / leaf_size of them.
    capacity = 2 * (2 * m // leaf_size + 1) + 1
    child = np.full(capacity, -1, dtype=np.int64)
    start = np.zeros(capacity, dtype=np.int64)
    count = np.zeros(capacity, dtype=np.int64)
    count[0] = m
    k = 1
    for node in range(capacity):  # children are created after their parent: one pass
        if node >= k:
            break
        s, c = start[node], count[node]
        if c <= leaf_size:
            continue
        axis = _longest_axis(centroid, order, s, c)
        segment = order[s:s + c].copy()
        keys = np.empty(c)
        for t in range(c):
            keys[t] = centroid[segment[t], axis]
        ranked = np.argsort(keys, kind="mergesort")
        for t in range(c):
            order[s + t] = segment[ranked[t]]
        child[node] = k
        start[k], count[k] = s, c // 2
        start[k + 1], count[k + 1] = s + c // 2, c - c // 2
        k += 2
    lo = np.full((k, 3), np.inf)
    hi = np.full((k, 3), -np.inf)
    for node in range(k - 1, -1, -1):  # children first
        c = child[node]
        if c < 0:
            for t in range(start[node], start[node] + count[node]):
                for corner in range(3):
                    v = F[order[t], corner]
                    for d in range(3):
                        lo[node, d] = min(lo[node, d], V[v, d])
                        hi[node, d] = max(hi[node, d], V[v, d])
        else:
            for d in range(3):
                lo[node, d] = min(lo[c, d], lo[c + 1, d])
                hi[node, d] = max(hi[c, d], hi[c + 1, d])
    return order, lo, hi, child[:k].copy(), start[:k].copy(), count[:k].copy()


def _longest_axis(centroid, order, s, c):  # pragma: no cover - compiled
    best, axis = -1.0, 0
    for d in range(3):
        low, high = np.inf, -np.inf
        for t in range(s, s + c):
            x = centroid[order[t], d]
            low, high = min(low, x), max(high, x)
        if high - low > best:
            best, axis = high - low, d
    return axis


def _on_segment(px, py, pz, ax, ay, az, bx, by, bz):  # pragma: no cover - compiled
    ex, ey, ez = bx - ax, by - ay, bz - az
    length = ex * ex + ey * ey + ez * ez
    t = 0.0
    if length > 0.0:
        t = min(1.0, max(0.0, ((px - ax) * ex + (py - ay) * ey + (pz - az) * ez) / length))
    return ax + t * ex, ay + t * ey, az + t * ez


def _on_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):  # pragma: no cover - compiled
    """Closest point of triangle abc to p (Ericson's regions; without an interior: its edges)."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    nx, ny, nz = aby * acz - abz * acy, abz * acx - abx * acz, abx * acy - aby * acx
    if nx * nx + ny * ny + nz * nz == 0.0:  # collinear or repeated corners: no interior, no zero divisions
        return _on_edges(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz)
    total = va + vb + vc
    if total > 0.0:
        v, w = vb / total, vc / total
        return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w
    return _on_edges(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)  # rounding at a near-degenerate one


def _on_edges(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):  # pragma: no cover - compiled
    """The nearest point of the three edges (for triangles without an interior)."""
    best, qx, qy, qz = np.inf, ax, ay, az
    for e in range(3):
        if e == 0:
            sx, sy, sz = _on_segment(px, py, pz, ax, ay, az, bx, by, bz)
        elif e == 1:
            sx, sy, sz = _on_segment(px, py, pz, bx, by, bz, cx, cy, cz)
        else:
            sx, sy, sz = _on_segment(px, py, pz, cx, cy, cz, ax, ay, az)
        dist = (px - sx) ** 2 + (py - sy) ** 2 + (pz - sz) ** 2
        if dist < best:
            best, qx, qy, qz = dist, sx, sy, sz
    return qx, qy, qz


def _box_distance(lo, hi, node, px, py, pz):  # pragma: no cover - compiled
    dx = max(lo[node, 0] - px, 0.0, px - hi[node, 0])
    dy = max(lo[node, 1] - py, 0.0, py - hi[node, 1])
    dz = max(lo[node, 2] - pz, 0.0, pz - hi[node, 2])
    return dx * dx + dy * dy + dz * dz


def _candidate(V, F, f, px, py, pz):  # pragma: no cover - compiled
    i, j, k = F[f, 0], F[f, 1], F[f, 2]
    qx, qy, qz = _on_triangle(px, py, pz, V[i, 0], V[i, 1], V[i, 2], V[j, 0], V[j, 1], V[j, 2],
                              V[k, 0], V[k, 1], V[k, 2])
    return (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2, qx, qy, qz


def closest_on_mesh(V, F, order, lo, hi, child, start, count, P, begin, end):  # pragma: no cover - compiled
    """Closest triangle and point for the queries ``P[begin:end]``.

    Parameters
    ----------
    V, F : the mesh, (n,3) float64 and (m,3) int64 arrays, m ≥ 1
    order, lo, hi, child, start, count : the tree (:func:`bvh_nodes`)
    P : (q,3) float64 array
    begin, end : int

    Returns
    -------
    sq_dist : (end-begin,) float64 array
    face : (end-begin,) int64 array
    point : (end-begin,3) float64 array
    """
    size = end - begin
    sq_dist = np.empty(size)
    face = np.empty(size, dtype=np.int64)
    point = np.empty((size, 3))
    stack = np.empty(_STACK, dtype=np.int64)
    previous = order[0]
    for q in range(size):
        px, py, pz = P[begin + q, 0], P[begin + q, 1], P[begin + q, 2]
        best, qx, qy, qz = _candidate(V, F, previous, px, py, pz)  # the neighbour's triangle: a tight bound
        best_face = previous
        top = 0
        stack[top] = 0
        top += 1
        while top > 0:
            top -= 1
            node = stack[top]
            if _box_distance(lo, hi, node, px, py, pz) > best:  # ties are all looked at
                continue
            c = child[node]
            if c < 0:
                for t in range(start[node], start[node] + count[node]):
                    f = order[t]
                    dist, sx, sy, sz = _candidate(V, F, f, px, py, pz)
                    if dist < best or (dist == best and f < best_face):  # ties: the lowest face
                        best, best_face, qx, qy, qz = dist, f, sx, sy, sz
                continue
            near, far = c, c + 1
            d_near, d_far = _box_distance(lo, hi, near, px, py, pz), _box_distance(lo, hi, far, px, py, pz)
            if d_far < d_near:
                near, far, d_near, d_far = far, near, d_far, d_near
            if d_far <= best:
                stack[top] = far
                top += 1
            if d_near <= best:
                stack[top] = near
                top += 1
        sq_dist[q], face[q] = best, best_face
        point[q, 0], point[q, 1], point[q, 2] = qx, qy, qz
        previous = best_face
    return sq_dist, face, point
