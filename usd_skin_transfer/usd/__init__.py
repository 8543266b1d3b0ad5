"""Everything that reads or writes USD: the only subpackage that imports ``pxr``.

In dependency order: ``schema_definition``, ``saving``, ``schema_authoring``,
``schema`` (the SkinTransferAPI schema); ``classification``, ``discovery``,
``body_weights``, ``meshdata`` (stage to arrays); ``authoring``,
``verification``, ``jobs``, ``pipeline`` (results back to layers).

This module itself imports no ``pxr``: it only tells USD where the schema
plug-in lives, before USD starts where it can.
"""

import importlib.resources
import os
import sys
from pathlib import Path


def plugin_dir():
    """Directory holding the schema's ``plugInfo.json``: package data, else ``<repo>/schemas``."""
    try:
        return Path(str(importlib.resources.files("usd_skin_transfer.schemas")))
    except ModuleNotFoundError:  # source checkout: the subpackage maps to <repo>/schemas
        return Path(__file__).resolve().parents[2] / "schemas"


def announce_schema():
    """Make SkinTransferAPI known to USD, without starting USD when it has not started.

    USD reads ``PXR_PLUGINPATH_NAME`` when ``pxr`` is first imported, so before
    that the plug-in folder is added there; once ``pxr`` is loaded, the schema
    is registered directly (:mod:`.schema_definition`).
    """
    if "pxr" not in sys.modules:
        known = os.environ.get("PXR_PLUGINPATH_NAME", "")
        folder = str(plugin_dir())
        if folder not in known.split(os.pathsep):
            os.environ["PXR_PLUGINPATH_NAME"] = os.pathsep.join(p for p in (folder, known) if p)
    elif sys.modules["pxr"] is not None:
        importlib.import_module("usd_skin_transfer.usd.schema_definition")
