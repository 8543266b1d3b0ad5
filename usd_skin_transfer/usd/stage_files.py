"""Which USD files a layer file composes: its sublayers, references and payloads.

Used to tell a folder's stages (root layers) from the layers they are made of
(a referenced garment asset, a body sublayer), without composing any stage:
each layer is parsed once with ``Sdf`` and its composition asset paths are
anchored to it the way the resolver anchors them.
"""

import logging
import os

from pxr import Sdf, Tf

log = logging.getLogger(__name__)

#: Extensions of the files that can be stages.
STAGE_EXTENSIONS = (".usda", ".usdc", ".usd", ".usdz")
#: First bytes of a binary (crate) layer; text layers write asset paths as ``@path@``.
_CRATE_MAGIC = b"PXR-USDC"


def _may_name_assets(path):
    """False for a text layer with no ``@`` at all: it names no asset, so parsing it can be skipped."""
    try:
        with open(path, "rb") as handle:
            data = handle.read()
    except OSError:
        return False
    return data.startswith(_CRATE_MAGIC) or b"@" in data


def composed_files(path):
    """Absolute paths of the USD files the layer file at ``path`` composes directly.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    set of str
        Existing files named by its sublayers, references and payloads (variant
        sets included); empty when ``path`` cannot be read as a layer.
    """
    path = os.fspath(path)
    if not _may_name_assets(path):
        return set()
    try:
        layer = Sdf.Layer.FindOrOpen(path)
    except Tf.ErrorException as exc:
        log.debug("cannot read %s: %s", path, exc)
        return set()
    if layer is None:
        return set()
    found = set()
    for asset in layer.GetCompositionAssetDependencies():
        anchored = Sdf.ComputeAssetPathRelativeToLayer(layer, asset)
        if anchored and os.path.isfile(anchored):
            found.add(os.path.abspath(anchored))
    return found
