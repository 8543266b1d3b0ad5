"""What a garment's binding was computed from: a digest kept in its provenance.

Every binding we author carries ``customData["usdSkinTransfer"]`` (see
:data:`.schema_definition.CUSTOM_DATA_KEY`) with the tool version, the settings
used and :func:`garment_digest`: a hash of everything the authored result
depends on. A later run computes the digest again from the current inputs; when
it matches, the garment is up to date and nothing is recomputed or written.

What the digest covers:

* the body, as one source surface (:func:`body_digest`): its points in
  skeleton space, triangles, joint weights, influences per point and skinning
  method, plus the skeleton's joint names;
* the garment: its local points, and in skeleton space on a grid of 2⁻²⁰ of its
  extent (so its ``geomBindTransform`` as far as a binding can tell), its triangles,
  the artist's inpaint mask, and where its skeleton is *from the garment*
  (``../../Skel``), so two uses of one asset (a crowd, a shot holding the character
  twice) agree on the binding that asset holds;
* the resolved settings (defaults, CLI flags and schema values merged);
* the tool version, so an upgrade recomputes everything once.

Pictures, quality figures and the report are not part of it: they describe a
run, not the binding.
"""

import dataclasses
import hashlib
import json

import numpy as np
from pxr import Sdf

from .. import __version__
from ..core.surface_cache import surface_key
from .schema_definition import CUSTOM_DATA_KEY

#: Key of the digest inside the provenance dict.
DIGEST_KEY = "digest"
#: Bytes of the blake2b digests (128 bits, written as 32 hex digits).
_DIGEST_SIZE = 16


def _hasher():
    return hashlib.blake2b(digest_size=_DIGEST_SIZE)


def _add_array(hasher, array, dtype):
    """Feed shape, dtype and the C-ordered bytes, so reshaped arrays never collide."""
    array = np.ascontiguousarray(array, dtype=dtype)
    hasher.update(f"{array.dtype.str}{array.shape}".encode())
    hasher.update(array.tobytes())


def _add_text(hasher, text):
    data = str(text).encode()
    hasher.update(len(data).to_bytes(8, "little"))
    hasher.update(data)


def body_digest(skeleton, body, key=None):
    """Hash of one source body and the skeleton it is bound to.

    Parameters
    ----------
    skeleton : SkeletonInfo
        Its ``joints`` are hashed (its path goes into :func:`garment_digest`).
    body : BodyArrays
        ``points`` (n,3), ``triangles`` (m,3), ``weights`` (n,J), ``max_influences``,
        ``skinning_method``.
    key : str, optional
        :func:`~usd_skin_transfer.core.surface_cache.surface_key` of the body, when
        already computed.

    Returns
    -------
    str
        32 hex digits.
    """
    hasher = _hasher()
    _add_text(hasher, key or surface_key(body.points, body.triangles, body.weights))
    _add_text(hasher, "\n".join(skeleton.joints))
    _add_text(hasher, f"{int(body.max_influences)} {body.skinning_method}")
    return hasher.hexdigest()


def _placed(points):
    """Skeleton-space points on a grid of about 2⁻²⁰ of their extent.

    They hold the placement (``geomBindTransform``) at a precision no binding can
    tell apart: two uses of one asset compose its transforms with different rounding,
    and must not take each other's binding for stale, while a garment moved by a
    millimetre (even 10⁵ units from the origin) is. The step is a power of two (the
    extent's own rounding does not move it) times √2, so float32 points, which sit
    on dyadic values, never fall exactly halfway between two steps.
    """
    extent = float(np.ptp(points, axis=0).max(initial=0.0)) if len(points) else 0.0
    step = 2.0 ** np.floor(np.log2(extent * 2.0**-20)) * np.sqrt(2.0) if extent > 0 else 1.0
    return np.round(np.asarray(points, np.float64) / step)


def garment_digest(body, garment, settings, inpaint_mask=None, *, skeleton):
    """Hash of everything one garment's binding depends on.

    Parameters
    ----------
    body : str
        :func:`body_digest` of its source.
    garment : GarmentArrays
        ``points_local`` (n,3), ``points`` (n,3) in skeleton space, ``triangles`` (m,3).
    settings : TransferSettings
        The resolved settings.
    inpaint_mask : (n,) bool array, optional
    skeleton : str
        Path of the skeleton it is bound to; hashed relative to ``garment.path``.

    Returns
    -------
    str
        32 hex digits.
    """
    hasher = _hasher()
    _add_text(hasher, __version__)
    _add_text(hasher, body)
    _add_array(hasher, garment.points_local, np.float64)
    _add_array(hasher, _placed(garment.points), np.int64)
    _add_array(hasher, garment.triangles, np.int64)
    _add_text(hasher, Sdf.Path(skeleton).MakeRelativePath(Sdf.Path(garment.path)))
    _add_text(hasher, json.dumps(dataclasses.asdict(settings), sort_keys=True))
    if inpaint_mask is not None:
        _add_array(hasher, inpaint_mask, np.bool_)
    return hasher.hexdigest()


def provenance(settings, digest):
    """The ``customData["usdSkinTransfer"]`` dict recorded with a binding."""
    return {"version": __version__, "settings": dataclasses.asdict(settings), DIGEST_KEY: digest}


def recorded(prim):
    """Our provenance on ``prim``: the dict, or None when we did not bind it.

    Parameters
    ----------
    prim : Usd.Prim

    Returns
    -------
    dict or None
    """
    data = prim.GetCustomDataByKey(CUSTOM_DATA_KEY)
    return dict(data) if data is not None else None


def recorded_digest(prim):
    """The digest in ``prim``'s provenance, or None (not ours, or bound before digests)."""
    data = recorded(prim)
    digest = data.get(DIGEST_KEY) if data else None
    return str(digest) if digest else None
