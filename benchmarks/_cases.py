"""Loading helpers for the benchmarks: evaluation cases and sample stages as numpy arrays.

Benchmarks are not library code, so this module reads USD directly (pxr)
instead of going through the pipeline; it stays independent of the code it
measures.  Everything is returned in skeleton space.
"""

import dataclasses
import logging
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from pxr import Usd, UsdGeom, UsdSkel

log = logging.getLogger(__name__)

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
CASES_DIR = SHARED / "cases"
SAMPLE_STAGE = REPO / "sample_stages" / "character" / "character.usda"


@dataclasses.dataclass
class Skeleton:
    """Skeleton arrays: ``joints`` (J,) paths, ``parents`` (J,) int, ``bind`` (J,4,4) row-vector."""

    path: str
    joints: tuple
    parents: np.ndarray
    bind: np.ndarray
    up_axis: str


@dataclasses.dataclass
class Mesh:
    """A mesh in skeleton space: ``points`` (n,3), ``faces`` (m,3) int64, ``weights`` (n,J) or None."""

    path: str
    points: np.ndarray
    faces: np.ndarray
    weights: object = None


@dataclasses.dataclass
class Case:
    """One character: skeleton, merged body, garments and optional author weights per garment."""

    name: str
    skeleton: Skeleton
    body: Mesh
    garments: list
    truth: dict


def triangulate(counts, indices):
    """Fan-triangulate polygons; (m,3) int64 array (faces with < 3 vertices skipped)."""
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    if np.all(counts == 3):
        return indices.reshape(-1, 3)
    tris = [(indices[s], indices[s + k], indices[s + k + 1])
            for s, c in zip(starts, counts) for k in range(1, c - 1)]
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def _mesh_arrays(prim, to_skel, time):
    """Points (in skeleton space via ``to_skel`` 4×4) and triangles of a Mesh prim."""
    mesh = UsdGeom.Mesh(prim)
    pts = mesh.GetPointsAttr().Get(time) or mesh.GetPointsAttr().Get(Usd.TimeCode.EarliestTime())
    P = np.asarray(pts, dtype=np.float64)
    P = P @ to_skel[:3, :3] + to_skel[3, :3]
    F = triangulate(mesh.GetFaceVertexCountsAttr().Get(time), mesh.GetFaceVertexIndicesAttr().Get(time))
    return P, F


def _skeleton(stage, skel_query):
    """Skeleton arrays from a ``UsdSkel.SkeletonQuery``."""
    joints = tuple(str(j) for j in skel_query.GetJointOrder())
    parents = np.asarray(skel_query.GetTopology().GetParentIndices(), dtype=np.int64)
    bind = np.asarray(skel_query.GetSkeleton().GetBindTransformsAttr().Get(), dtype=np.float64)
    return Skeleton(str(skel_query.GetPrim().GetPath()), joints, parents, bind,
                    str(UsdGeom.GetStageUpAxis(stage)))


def _body_weights(query, n_points, joints):
    """Sparse (n, J) weights of a skinning query, remapped to skeleton joint order."""
    ji, jw = query.ComputeVaryingJointInfluences(n_points, Usd.TimeCode.Default())
    k = query.GetNumInfluencesPerComponent()
    ji = np.asarray(ji, dtype=np.int64).reshape(n_points, k)
    jw = np.asarray(jw, dtype=np.float64).reshape(n_points, k)
    order = query.GetJointOrder()
    if order:
        ji = np.array([joints.index(str(j)) for j in order])[ji]
    rows = np.repeat(np.arange(n_points), k)
    W = sp.csr_matrix((jw.ravel(), (rows, ji.ravel())), shape=(n_points, len(joints)))
    W.sum_duplicates()
    return W


def _merge(meshes, path):
    """Concatenate meshes (offsetting faces) into one Mesh."""
    offsets = np.cumsum([0] + [len(m.points) for m in meshes])
    weights = [m.weights for m in meshes]
    return Mesh(path, np.vstack([m.points for m in meshes]),
                np.vstack([m.faces + o for m, o in zip(meshes, offsets)]),
                sp.vstack(weights).tocsr() if all(w is not None for w in weights) else None)


def load_stage(stage_path, name=None, truth_path=None):
    """Read the first skinned character of a stage.

    Bodies are the skinned meshes (with joint influences) bound to the first
    skeleton found; garments are the other Mesh prims under the same SkelRoot
    without influences.

    Parameters
    ----------
    stage_path : path-like
    name : str, optional
        Case name (default: the stage's parent folder name).
    truth_path : path-like, optional
        ``truth.npz`` with one (n, J) array per garment path.

    Returns
    -------
    Case or None
        None when the stage has no skinned body.
    """
    stage = Usd.Stage.Open(str(stage_path))
    t = Usd.TimeCode.Default()
    xcache = UsdGeom.XformCache(t)
    for root in (p for p in stage.Traverse() if p.IsA(UsdSkel.Root)):
        case = _load_root(stage, root, xcache)
        if case is not None:
            case.name = name or Path(stage_path).parent.name
            case.truth = _load_truth(truth_path, case) if truth_path else {}
            return case
    return None


def _load_root(stage, root, xcache):
    """Case arrays for one SkelRoot, or None when it has no skinned mesh."""
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(root), Usd.TraverseInstanceProxies())
    bindings = cache.ComputeSkelBindings(UsdSkel.Root(root), Usd.TraverseInstanceProxies())
    for binding in bindings:
        skel_query = cache.GetSkelQuery(binding.GetSkeleton())
        skeleton = _skeleton(stage, skel_query)
        skel_inv = np.linalg.inv(np.asarray(xcache.GetLocalToWorldTransform(skel_query.GetPrim())))
        bodies, skinned = [], set()
        for q in binding.GetSkinningTargets():
            prim = q.GetPrim()
            if not prim.IsA(UsdGeom.Mesh) or not q.HasJointInfluences():
                continue
            skinned.add(prim.GetPath())
            G = np.asarray(q.GetGeomBindTransform(Usd.TimeCode.Default()), dtype=np.float64)
            P, F = _mesh_arrays(prim, G, Usd.TimeCode.Default())
            bodies.append(Mesh(str(prim.GetPath()), P, F, _body_weights(q, len(P), skeleton.joints)))
        if not bodies:
            continue
        garments = [_garment(p, xcache, skel_inv) for p in Usd.PrimRange(root)
                    if p.IsA(UsdGeom.Mesh) and p.GetPath() not in skinned]
        body = bodies[0] if len(bodies) == 1 else _merge(bodies, "+".join(b.path for b in bodies))
        return Case("", skeleton, body, garments, {})
    return None


def _garment(prim, xcache, skel_inv):
    """A garment Mesh in skeleton space (its local-to-world times the skeleton's inverse)."""
    to_skel = np.asarray(xcache.GetLocalToWorldTransform(prim), dtype=np.float64) @ skel_inv
    P, F = _mesh_arrays(prim, to_skel, Usd.TimeCode.Default())
    return Mesh(str(prim.GetPath()), P, F)


def _load_truth(truth_path, case):
    """Author weights per garment path, columns reordered to the skeleton's joint order."""
    data = np.load(truth_path)
    cols = [str(j) for j in data["joints"]]
    if tuple(cols) == case.skeleton.joints:
        order = None
    else:
        order = [cols.index(j) for j in case.skeleton.joints]
    truth = {}
    for g in case.garments:
        if g.path in data.files:
            W = np.asarray(data[g.path], dtype=np.float64)
            truth[g.path] = W if order is None else W[:, order]
    return truth


def iter_cases(cases_dir=CASES_DIR, sample_stage=SAMPLE_STAGE):
    """Yield every available Case: the shared cases, then the sample stage.

    Parameters
    ----------
    cases_dir : Path
        Folder of case folders (``stage.usda`` + ``truth.npz``).
    sample_stage : Path
        The repository's sample character stage.

    Yields
    ------
    Case
    """
    if cases_dir.is_dir():
        for folder in sorted(p for p in cases_dir.iterdir() if (p / "stage.usda").is_file()):
            truth = folder / "truth.npz"
            case = load_stage(folder / "stage.usda", folder.name, truth if truth.is_file() else None)
            if case is not None:
                yield case
    else:
        print(f"shared cases not found ({cases_dir.name} next to the repository); skipping them")
    if sample_stage.is_file():
        case = load_stage(sample_stage, "sample_character")
        if case is not None:
            yield case
    else:
        print(f"sample stage not found ({sample_stage.relative_to(REPO)}); skipping it")
