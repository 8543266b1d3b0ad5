"""A skinned mesh's joint influences as an (n, J) sparse matrix in skeleton joint order.

UsdSkel returns influences per prim, indexed into the prim's own ``skel:joints``
(or the skeleton's order when none is authored) and says only None when the
arrays do not fit; everything is checked here so the error names the prim and
what is wrong.
"""

import logging

import numpy as np
import scipy.sparse

from ..errors import BindingError, prim_message

logger = logging.getLogger(__name__)


def _size_mismatch(prim, n_points, k, t):
    """Explain why UsdSkel could not read the influences (it only says None)."""
    sizes = []
    for name in ("jointIndices", "jointWeights"):
        attr = prim.GetAttribute(f"primvars:skel:{name}")
        value = attr.Get(t) if attr else None
        sizes.append(f"{name} has {0 if value is None else len(value)} values")
    return (f"primvars:skel:{sizes[0]}, {sizes[1]}; expected {n_points * k} each "
            f"({n_points} points x {k} influences)")


def _influences(query, path, n_points, t):
    """Raw prim-local joint indices / weights as (n, k) arrays, sizes checked."""
    k = query.GetNumInfluencesPerComponent()
    raw = query.ComputeJointInfluences(t)
    if raw is None:
        raise BindingError(prim_message(path, _size_mismatch(query.GetPrim(), n_points, k, t)))
    ji, jw = np.array(raw[0], dtype=np.int64), np.array(raw[1], dtype=np.float64)
    expected = k if query.IsRigidlyDeformed() else n_points * k
    for name, arr in (("jointIndices", ji), ("jointWeights", jw)):
        if arr.size != expected:
            raise BindingError(prim_message(path, (
                f"primvars:skel:{name} has {arr.size} values, expected {expected} "
                f"({n_points} points x {k} influences)")))
    if not np.isfinite(jw).all():
        raise BindingError(prim_message(path, "jointWeights contain NaN or infinite values"))
    if query.IsRigidlyDeformed():
        ji, jw = np.tile(ji, n_points), np.tile(jw, n_points)
    return ji.reshape(n_points, k), jw.reshape(n_points, k)


def _to_skeleton_order(query, path, ji, skeleton):
    """Map prim-local joint indices (``skel:joints``) to skeleton indices."""
    order = query.GetJointOrder()
    names = list(order) if order else list(skeleton.joints)
    if ji.size and (ji.min() < 0 or ji.max() >= len(names)):
        bad = ji[(ji < 0) | (ji >= len(names))]
        raise BindingError(prim_message(path, (
            f"{bad.size} jointIndices outside [0, {len(names)}) (first: {bad[0]})")))
    if not order:
        return ji
    lookup = {j: i for i, j in enumerate(skeleton.joints)}
    missing = [str(j) for j in names if j not in lookup]
    if missing:
        # UsdSkel would silently bind these to whatever joint sits at the same index.
        raise BindingError(prim_message(path, (
            f"skel:joints names {len(missing)} joint(s) not in <{skeleton.path}>: "
            f"{', '.join(missing[:5])}")))
    lut = np.array([lookup[j] for j in names], dtype=np.int64)
    return lut[ji]


def read_weights(query, path, n_points, skeleton, t):
    """Joint weights of one skinned mesh, columns in skeleton joint order.

    Parameters
    ----------
    query : UsdSkel.SkinningQuery
    path : str
        Prim path used in error messages.
    n_points : int
        Number of points of the mesh.
    skeleton : bind_pose.SkeletonInfo
        ``joints`` (J,) and ``path`` of the skeleton the mesh is bound to.
    t : Usd.TimeCode
        Bind time.

    Returns
    -------
    scipy.sparse.csr_matrix
        (n_points, J) float64, explicit zeros removed; rigid (constant)
        influences are repeated for every point.

    Raises
    ------
    BindingError
        Wrong array sizes, non-finite weights, joint indices out of range, or
        ``skel:joints`` naming joints not in the skeleton.
    """
    ji, jw = _influences(query, path, n_points, t)
    ji = _to_skeleton_order(query, path, ji, skeleton)
    rows = np.repeat(np.arange(n_points), ji.shape[1])
    weights = scipy.sparse.csr_matrix((jw.ravel(), (rows, ji.ravel())),
                                      shape=(n_points, len(skeleton.joints)))
    weights.eliminate_zeros()
    return weights


def warn_unnormalised(path, weights):
    """Log a warning when rows of ``weights`` do not sum to 1 (UsdSkel uses them as they are).

    Points with no positive weight are named apart: the garments get weights inpainted
    there from the painted ones (``core.source_weights.filled_unweighted``).

    Parameters
    ----------
    path : str
        Prim path named in the warning.
    weights : (n, J) scipy sparse matrix
    """
    sums = np.asarray(weights.sum(axis=1)).ravel()
    unweighted = np.diff((weights > 0).tocsr().indptr) == 0
    off = (np.abs(sums - 1.0) > 1e-3) & ~unweighted
    if unweighted.any():
        logger.warning("%s", prim_message(path, (
            f"{int(unweighted.sum())} of {len(sums)} body points have no weight (UsdSkel poses them at the "
            f"origin); they are inpainted from the painted ones for the garments")))
    if off.any():
        logger.warning("%s", prim_message(path, (
            f"{int(off.sum())} of {len(sums)} body points have weights not summing to 1 "
            f"(range {sums[off].min():.3g}..{sums[off].max():.3g}); UsdSkel does not normalise them")))


def stacked_weights(paths, weights, skeleton_path):
    """The weights of every body mesh on one skeleton, one row per point, each mesh checked.

    Parameters
    ----------
    paths : sequence of str
        The body prims, in the order of ``weights``.
    weights : sequence of (n_i, J) scipy sparse matrices
    skeleton_path : str

    Returns
    -------
    (sum n_i, J) scipy.sparse.csr_matrix

    Raises
    ------
    BindingError
        No point of any body has a positive weight.
    """
    for path, part in zip(paths, weights):
        warn_unnormalised(path, part)
    stacked = scipy.sparse.vstack(weights, format="csr")
    if not (stacked.data > 0).any():
        raise BindingError(prim_message(paths[0], f"no body point bound to <{skeleton_path}> has a positive weight"))
    return stacked
