"""Probes for the benchmarks: each returns a case changed the way characters nobody tuned for differ.

Denser meshes of the same surface (:func:`subdivided`) and coarser ones, as a
garment's LODs are (:func:`coarsened`), cloth seen from both sides
(:func:`double_sided`, :func:`back_shelled`), garments exported inside out
(:func:`inside_out`), a looser fit or one sunk into a fuller body (:func:`inflated`)
and a flared one (:func:`flared`, at the bottom or the top). The authors' weights still fit every point, so the same bar
applies. A hood cut from the body (:mod:`_hoods`) stands in for the garment the cases lack.
"""

import dataclasses

import igl
import numpy as np

import _hoods
from _cases import Mesh
from usd_skin_transfer.core import BodySurface
from usd_skin_transfer.core.geometry import split_in_four
from usd_skin_transfer.quality.metrics import matching_distance


def subdivide(points, faces, values=()):
    """Split every triangle into four at its edge midpoints (the surface does not move).

    Parameters
    ----------
    points : (n,3) float array
    faces : (m,3) int array
    values : sequence of (n,k) arrays
        Per-point values (weights), interpolated linearly to the midpoints.

    Returns
    -------
    points : (n+e,3) float array, the originals first
    faces : (4m,3) int64 array
    values : list of (n+e,k) arrays
    """
    new_points, new_faces, halved = split_in_four(points, faces)
    new_values = [np.vstack([v, 0.5 * (v[halved[:, 0]] + v[halved[:, 1]])]) for v in values]
    return new_points, new_faces, new_values


def subdivided(case, times):
    """The case with every garment (and its author weights) subdivided ``times`` times."""
    if times <= 0:
        return case
    garments, truth = [], {}
    for g in case.garments:
        P, F = g.points, g.faces
        T = [case.truth[g.path]] if g.path in case.truth else []
        for _ in range(times):
            P, F, T = subdivide(P, F, T)
        garments.append(Mesh(g.path, P, F))
        if T:
            truth[g.path] = T[0]
    return dataclasses.replace(case, name=f"{case.name}", garments=garments, truth=truth)


def coarsened(case, fraction):
    """The case with every garment simplified to about ``fraction`` of its faces: a coarser LOD.

    Quadric edge collapse (fast-simplification), as LODs are made; it keeps the
    shape and moves the points it keeps. The authors' weights of each new point are
    theirs interpolated at its closest point on the garment it came from.
    """
    if fraction >= 1:
        return case
    import fast_simplification  # the test extra's; only this probe needs it

    garments, truth = [], {}
    for g in case.garments:
        P, F = fast_simplification.simplify(np.asarray(g.points, np.float64), np.asarray(g.faces, np.int64),
                                            target_reduction=1.0 - float(fraction))
        if len(F) == 0:  # too few faces to simplify (a single triangle collapses to nothing): kept as it is
            garments.append(g)
            if g.path in case.truth:
                truth[g.path] = case.truth[g.path]
            continue
        used, F = np.unique(F, return_inverse=True)
        P, F = np.ascontiguousarray(P[used]), np.ascontiguousarray(F.reshape(-1, 3))
        garments.append(Mesh(g.path, P, F))
        if g.path in case.truth:
            truth[g.path] = _interpolated_at_closest(P, g.points, g.faces, case.truth[g.path])
    return dataclasses.replace(case, garments=garments, truth=truth)


def _interpolated_at_closest(points, mesh_points, mesh_faces, values):
    """(q,k) ``values`` (per mesh point) at each of ``points``' closest point on the mesh, as the
    transfer's match interpolates a body's weights (:class:`usd_skin_transfer.core.BodySurface`)."""
    surface = BodySurface(mesh_points, mesh_faces, values)
    _, face, closest = surface.closest_points(points)
    return surface.interpolate(face, surface.barycentric(face, closest))[0].toarray()


def double_sided(case):
    """The case with every garment face doubled by its reverse, on the same points.

    Real-time assets often model cloth seen from both sides this way; the
    surface, its points and the authors' weights are unchanged.
    """
    garments = [Mesh(g.path, g.points, np.vstack([g.faces, g.faces[:, ::-1]])) for g in case.garments]
    return dataclasses.replace(case, garments=garments)


def back_shelled(case, amount):
    """The case with every garment given a back shell ``amount`` × its D behind it.

    The back shell is the surface again, wound the other way, on points of its own,
    each moved ``amount`` × D (5 % of the garment's diagonal) against its normal:
    cloth modelled to render from both sides with its back a separate piece. The
    authors' weights of each point are those of its twin.
    """
    if amount == 0:
        return case
    garments, truth = [], {}
    for g in case.garments:
        D = matching_distance(g.points)
        back = g.points - (float(amount) * D) * _vertex_normals(g.points, g.faces)
        garments.append(Mesh(g.path, np.vstack([g.points, back]),
                             np.vstack([g.faces, g.faces[:, ::-1] + len(g.points)])))
        if g.path in case.truth:
            truth[g.path] = np.vstack([case.truth[g.path], case.truth[g.path]])
    return dataclasses.replace(case, garments=garments, truth=truth)


def inside_out(case):
    """The case with every garment face wound the other way (an export that flips the winding).

    The surface, its points and the authors' weights are unchanged.
    """
    garments = [Mesh(g.path, g.points, np.ascontiguousarray(g.faces[:, ::-1])) for g in case.garments]
    return dataclasses.replace(case, garments=garments)


def _vertex_normals(points, faces):
    """Area-weighted unit vertex normals (zero where they cancel)."""
    P = points[faces]
    face_normals = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    N = np.zeros_like(points)
    for k in range(3):
        np.add.at(N, faces[:, k], face_normals)
    length = np.linalg.norm(N, axis=1, keepdims=True)
    return np.divide(N, length, out=np.zeros_like(N), where=length > 0)


def _moved_off_the_body(case, amount_of, only):
    """The case with each garment point moved ``amount_of(garment)`` (n,) × its D off the body.

    Each point moves along its normal, turned to face away from the body where it faces
    it, so an inner layer (its normals face the body) moves out with its outer layer
    instead of sinking into the body: the garment keeps its thickness. With ``only``
    (names), just the garments whose path contains one of them move.
    """
    body = case.body
    body_normals = igl.per_face_normals(body.points, body.faces.astype(np.int64), np.zeros(3))
    garments = []
    for g in case.garments:
        if only and not any(name in g.path for name in only):
            garments.append(g)
            continue
        D = matching_distance(g.points)
        normals = _vertex_normals(g.points, g.faces)
        _, face, _ = igl.point_mesh_squared_distance(g.points, body.points, body.faces.astype(np.int64))
        facing_body = np.einsum("ij,ij->i", normals, body_normals[face]) < 0
        normals[facing_body] *= -1
        garments.append(Mesh(g.path, g.points + (amount_of(g) * D)[:, None] * normals, g.faces))
    return dataclasses.replace(case, garments=garments)


def inflated(case, amount, only=None):
    """The case with every garment moved ``amount`` × its D (5 % of its diagonal) off the body.

    A looser fit of the same garment: fewer points match and more are inpainted,
    while the authors' weights still fit its points. With ``only`` (names), just the
    garments whose path contains one of them move: a looser shoe on a fitted outfit.
    """
    if amount == 0:
        return case
    return _moved_off_the_body(case, lambda g: np.full(len(g.points), float(amount)), only)


def flared(case, amount, only=None, upwards=False):
    """The case with every garment flared: ``amount`` × its D off the body at its bottom.

    A point moves ``amount`` × D × t off the body (as :func:`inflated` moves it), t
    going from 0 at the garment's top to 1 at its bottom along the skeleton's up axis:
    the waist of a pair of trousers stays where it is and the hem stands off the legs,
    like flared trousers or a loose shirt hanging from the shoulders. ``upwards``
    flares the top instead (t from 0 at the bottom): a tall boot whose shaft stands
    off the calf, its sole where it was.
    """
    if amount == 0:
        return case
    up = "XYZ".index((case.skeleton.up_axis or "Y").upper())

    def amount_of(g):
        height = g.points[:, up]
        rise = (height - height.min()) if upwards else (height.max() - height)
        return float(amount) * rise / max(float(np.ptp(height)), 1e-300)
    return _moved_off_the_body(case, amount_of, only)


def add_arguments(parser):
    """The probes' flags on an ``argparse`` parser (each off by default)."""
    parser.add_argument("--subdivide", type=int, default=0, metavar="N",
                        help="split every garment triangle into four N times first (a denser mesh of the same surface)")
    parser.add_argument("--coarsen", type=float, default=1.0, metavar="F",
                        help="simplify every garment to about F of its faces first (a coarser LOD, 0 < F < 1)")
    parser.add_argument("--inflate", type=float, default=0.0, metavar="K",
                        help="move every garment K × its D off the body first (a looser fit; a negative K sinks it "
                             "into the body: a fuller body, or a garment modelled partly inside it)")
    parser.add_argument("--inflate-only", nargs="+", metavar="NAME",
                        help="with --inflate, --flare or --flare-up, move only the garments whose path contains "
                             "a NAME (e.g. Footwear Feet)")
    parser.add_argument("--flare", type=float, default=0.0, metavar="K",
                        help="flare every garment first: K × its D off the body at its bottom, none at its top")
    parser.add_argument("--flare-up", type=float, default=0.0, metavar="K",
                        help="flare every garment's top instead: K × its D off the body there, none at its bottom "
                             "(a tall boot's shaft)")
    parser.add_argument("--inside-out", action="store_true",
                        help="wind every garment face the other way first (an export that flips the winding)")
    parser.add_argument("--back-shell", type=float, default=0.0, metavar="K",
                        help="give every garment a back shell K × its D behind it, on points of its own "
                             "(cloth seen from both sides, its back a separate piece)")
    parser.add_argument("--double-sided", action="store_true",
                        help="give every garment face a twin wound the other way (cloth seen from both sides)")
    parser.add_argument("--hood", type=float, default=0.0, metavar="K",
                        help="score a hood cut from each body instead of its garments, K × its D off the crown "
                             "(the shared cases have none; _hoods.py)")


def probed(case, args):
    """The case as the probes of ``args`` change it (each is off unless asked for)."""
    only = getattr(args, "inflate_only", None)
    case = _hoods.hooded(case, getattr(args, "hood", 0.0))
    case = subdivided(case, getattr(args, "subdivide", 0))
    case = coarsened(case, getattr(args, "coarsen", 1.0))
    case = inflated(case, getattr(args, "inflate", 0.0), only)
    case = flared(case, getattr(args, "flare", 0.0), only)
    case = flared(case, getattr(args, "flare_up", 0.0), only, upwards=True)
    case = inside_out(case) if getattr(args, "inside_out", False) else case
    case = back_shelled(case, getattr(args, "back_shell", 0.0))
    return double_sided(case) if getattr(args, "double_sided", False) else case
