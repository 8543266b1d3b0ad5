"""The overlay layer: one new layer that sublayers the input and receives every binding.

``usdskintransfer stage.usda -o out.usda`` writes nothing into the input's layers. The
overlay is created in memory here, carries the stage metadata a reader of the output
needs, and is saved (atomically) by :mod:`.saving` only when every garment succeeded.
"""

import os
import uuid

from pxr import Sdf

from ..errors import AuthoringError

# Stage metadata the overlay must carry, since a stage reads it from its root layer
# only: the time ones also keep Pcp from scaling the sublayer's time samples by a
# fps mismatch, and without the expression variables an asset path such as
# `"./shirt_${VER}.usda"` no longer resolves, and its garment is gone.
_OVERLAY_METADATA = ("defaultPrim", "upAxis", "metersPerUnit", "kilogramsPerUnit",
                     "timeCodesPerSecond", "framesPerSecond", "framePrecision",
                     "startTimeCode", "endTimeCode", "startFrame", "endFrame",
                     "expressionVariables", "colorConfiguration", "colorManagementSystem",
                     "fallbackPrimTypes", "renderSettingsPrimPath")


def create_overlay(input_path, output_path):
    """A new in-memory layer for ``output_path`` that sublayers ``input_path``.

    The layer's identifier is a hidden sibling of ``output_path`` (never written
    under that name) so it cannot clash with an open layer and relative asset
    paths anchor in the output's directory.

    Parameters
    ----------
    input_path, output_path : str

    Returns
    -------
    Sdf.Layer
    """
    out_dir = os.path.dirname(os.path.abspath(output_path))
    stem, ext = os.path.splitext(os.path.basename(output_path))
    identifier = os.path.join(out_dir, f".{stem}.{uuid.uuid4().hex[:12]}.overlay{ext}")
    fmt = Sdf.FileFormat.FindByExtension(ext.lstrip(".") or "usda")
    layer = Sdf.Layer.New(fmt, identifier)
    if layer is None:
        raise AuthoringError(f"{output_path}: cannot create the overlay layer")
    source = Sdf.Layer.FindOrOpen(input_path)
    relative = os.path.relpath(os.path.abspath(input_path), out_dir).replace(os.sep, "/")
    layer.subLayerPaths.append(relative if relative.startswith(".") else "./" + relative)
    _copy_metadata(source, layer)
    return layer


def _copy_metadata(source, layer):
    for key in _OVERLAY_METADATA:
        if source is not None and source.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    layer.documentation = "usd_skin_transfer overlay: garment skin bindings"
