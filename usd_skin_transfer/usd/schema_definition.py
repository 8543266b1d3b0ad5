"""The ``SkinTransferAPI`` definition: names, property table, value checks, registration.

Importing this module registers the codeless schema shipped in
``usd_skin_transfer.schemas`` (``plugInfo.json`` + ``generatedSchema.usda``)
with USD's plugin registry. That only takes effect if it happens before USD
builds its schema registry (any ``Usd.SchemaRegistry()`` call, defining a typed
prim, opening a stage with typed prims), so import ``usd_skin_transfer`` before
opening stages. When USD was initialised earlier (e.g. inside a DCC),
:data:`SCHEMA_REGISTERED` is False, one warning is logged, and everything keeps
working: settings are read as raw authored attributes and unauthored ones get
the Python-side defaults in :data:`FALLBACKS`. Setting ``PXR_PLUGINPATH_NAME``
to :data:`PLUGIN_DIR` before USD starts registers the schema in such processes.
"""

import dataclasses
import logging
import math

import numpy as np
from pxr import Plug, Sdf, Usd

from ..settings import DEFAULT_SETTINGS
from . import plugin_dir

_LOG = logging.getLogger(__name__)

#: Schema identifier (the token in a prim's ``apiSchemas``).
API_NAME = "SkinTransferAPI"
#: Namespace of every schema property.
NAMESPACE = "skinTransfer:"
#: The relationship naming the body meshes to transfer from.
SOURCE_REL = "skinTransfer:source"
#: Per-point primvar (without the ``primvars:`` prefix); > 0.5 = always inpainted.
INPAINT_MASK_PRIMVAR = "skinTransfer:inpaintMask"
#: customData key recording that (and how) our tool bound a garment.
CUSTOM_DATA_KEY = "usdSkinTransfer"


@dataclasses.dataclass(frozen=True)
class SchemaProperty:
    """One attribute of ``SkinTransferAPI``.

    Attributes
    ----------
    name : str
        Full property name, e.g. ``"skinTransfer:maxAngle"``.
    kind : str
        Python-side value kind: ``"bool"``, ``"int"`` or ``"float"``.
    field : str or None
        :class:`~usd_skin_transfer.settings.TransferSettings` field it sets.
    fallback : bool, int or float
        Value when nothing is authored (the schema's fallback).
    """

    name: str
    kind: str
    field: str | None
    fallback: object

    @property
    def short_name(self):
        """Name without the ``skinTransfer:`` namespace."""
        return self.name[len(NAMESPACE):]

    @property
    def type_name(self):
        """The property's ``Sdf.ValueTypeName``."""
        return getattr(Sdf.ValueTypeNames, self.kind.capitalize())


def _prop(short, kind, field, fallback=None):
    """Build a :class:`SchemaProperty`; the fallback defaults to the settings default."""
    if fallback is None:
        fallback = getattr(DEFAULT_SETTINGS, field)
    return SchemaProperty(NAMESPACE + short, kind, field, fallback)


#: Attributes of the schema, by full name (must match ``schemas/schema.usda``).
PROPERTIES = {p.name: p for p in (
    _prop("exclude", "bool", None, False),
    _prop("maxDistanceRatio", "float", "max_distance_ratio"),
    _prop("maxAngle", "float", "max_angle"),
    _prop("maxInfluences", "int", "max_influences"),
    _prop("allowFlippedNormals", "bool", "allow_flipped_normals"),
    _prop("innerLayers", "bool", "inner_layers"),
    _prop("smoothSteps", "int", "smooth_steps"),
)}
#: Python-side fallbacks of the attributes, used whether or not USD knows the schema.
FALLBACKS = {name: p.fallback for name, p in PROPERTIES.items()}
#: Schema property setting each TransferSettings field.
PROPERTY_BY_FIELD = {p.field: p for p in PROPERTIES.values() if p.field}

# Range checks shared by reading and authoring: name -> (predicate, why).
_RANGES = {
    "skinTransfer:maxDistanceRatio": (lambda v: v > 0 and math.isfinite(v),
                                      "must be a positive finite number"),
    "skinTransfer:maxAngle": (lambda v: 0 <= v <= 180, "must be within [0, 180] degrees"),
    "skinTransfer:maxInfluences": (lambda v: v >= 0, "must be >= 0"),
    "skinTransfer:smoothSteps": (lambda v: v >= 0, "must be >= 0"),
}


# --------------------------------------------------------------------------- registration

def _register(plugin_dir):
    """Register ``plugin_dir`` with USD; return whether the schema is now known."""
    Plug.Registry().RegisterPlugins(str(plugin_dir))
    registered = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(API_NAME) is not None
    if not registered:
        _LOG.warning(
            "%s is not registered: USD's schema registry was built before "
            "usd_skin_transfer.usd.schema was imported. Settings are still read from authored "
            "attributes with built-in defaults. Import usd_skin_transfer before opening "
            "stages, or set PXR_PLUGINPATH_NAME=%s before USD starts.", API_NAME, plugin_dir)
    return registered


#: Directory of the schema plugin (``plugInfo.json``, ``generatedSchema.usda``).
PLUGIN_DIR = plugin_dir()
#: False when USD's schema registry was built before this module was imported.
SCHEMA_REGISTERED = _register(PLUGIN_DIR)


# --------------------------------------------------------------------------- values

def normalise(prop, value, type_name):
    """Return ``value`` as ``prop``'s Python kind, or raise ``ValueError``.

    Parameters
    ----------
    prop : SchemaProperty
    value : bool, int or float
        As read from USD or parsed from text.
    type_name : str
        The attribute's USD type (``"float"``, ``"double"`` ...); float and half
        values are rounded back to what was typed.

    Returns
    -------
    bool, int or float

    Raises
    ------
    ValueError
        Wrong kind or out of range; the message says what is expected.
    """
    if isinstance(value, bool) != (prop.kind == "bool"):
        raise ValueError(f"must be a {prop.kind}")
    if prop.kind == "int" and not isinstance(value, int):
        raise ValueError("must be an int")
    if prop.kind == "int" and not -2**31 <= value < 2**31:
        raise ValueError("must fit in a 32-bit int")
    if prop.kind == "float":
        if not isinstance(value, (int, float)):
            raise ValueError("must be a float")
        if type_name in ("float", "half"):  # 0.05f reads 0.0500000007; keep what was typed
            with np.errstate(over="ignore"):  # beyond float's range it is inf, refused below
                value = float(str(np.float32(value)))
        value = float(value)
    ok, why = _RANGES.get(prop.name, (lambda v: True, ""))
    if not ok(value):
        raise ValueError(why)
    return value
