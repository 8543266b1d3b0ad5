"""Resuming an overlay: a rerun with ``-o`` starts from the overlay the last run wrote.

In place, a garment's binding and its provenance live in the garment's own
layer, so a rerun finds them on the stage. With ``-o`` they live in the output
overlay, which a fresh run would not see. So when the output already is our
overlay of the same input (same documentation string, same single sublayer),
its prim specs are copied into the new in-memory overlay before discovery:
garments it bound show up as bound, with their digests, and the up-to-date
ones are left alone. When nothing has to be recomputed and the layer metadata
the overlay copies from its input is unchanged, the file is not rewritten.
"""

import dataclasses
import logging
import os

from pxr import Sdf, Tf

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class CarriedOver:
    """What was taken from the previous overlay.

    Attributes
    ----------
    prims : tuple of str
        Root prim paths copied.
    metadata_same : bool
        The previous file's layer metadata equals the new overlay's.
    """

    prims: tuple
    metadata_same: bool


def _previous(output):
    """The overlay file at ``output`` as an anonymous layer, or None."""
    if not os.path.isfile(output):
        return None
    try:
        return Sdf.Layer.OpenAsAnonymous(os.fspath(output))
    except Tf.ErrorException as exc:
        log.debug("previous output %s unreadable: %s", output, exc)
        return None


def _metadata(layer):
    root = layer.pseudoRoot
    # Sublayers (compared on their own) and their offsets have no Python converter.
    return {key: root.GetInfo(key) for key in root.ListInfoKeys()
            if key not in ("subLayers", "subLayerOffsets")}


def carry_over(overlay, output):
    """Copy the previous run's bindings from the file ``output`` into ``overlay``.

    Parameters
    ----------
    overlay : Sdf.Layer
        The new, still empty overlay (``overlay.create_overlay``).
    output : str
        Its file path.

    Returns
    -------
    CarriedOver or None
        None when ``output`` does not exist or is not our overlay of the same input.
    """
    previous = _previous(output)
    if (previous is None or previous.documentation != overlay.documentation
            or list(previous.subLayerPaths) != list(overlay.subLayerPaths)):
        return None
    prims = tuple(str(spec.path) for spec in previous.rootPrims)
    for path in prims:
        Sdf.CopySpec(previous, path, overlay, path)
    log.debug("carried %d root prim(s) over from %s", len(prims), output)
    return CarriedOver(prims, _metadata(previous) == _metadata(overlay))
