"""The ``SkinTransferAPI`` schema: registration, per-garment settings, authoring.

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

Settings resolve per garment with this precedence (see
``docs/architecture.md``): value authored on the garment prim > value on the
nearest ancestor that authors one > command-line flag > built-in default. An
attribute counts as authored when it has an authored, unblocked value, whether
or not the API is applied to the prim. Values are read at the default time,
else at the earliest time sample.
"""

import dataclasses
import importlib.resources
import logging
import math
import os
import stat
import tempfile
from pathlib import Path

import numpy as np
from pxr import Plug, Sdf, Tf, Usd, UsdGeom

from .errors import InputError, SaveError, SchemaError, SettingsError, prim_message
from .settings import DEFAULT_SETTINGS, TransferSettings

_LOG = logging.getLogger(__name__)

#: Schema identifier (the token in a prim's ``apiSchemas``).
API_NAME = "SkinTransferAPI"
#: Namespace of every schema property.
NAMESPACE = "skinTransfer:"
#: The relationship naming the body meshes to transfer from.
SOURCE_REL = "skinTransfer:source"
#: Per-point primvar (without the ``primvars:`` prefix); > 0.5 = always inpainted.
INPAINT_MASK_PRIMVAR = "skinTransfer:inpaintMask"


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
_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")
_UNSET = object()


# --------------------------------------------------------------------------- registration

def _plugin_dir():
    """Directory holding ``plugInfo.json``: package data, else ``<repo>/schemas``."""
    try:
        return Path(str(importlib.resources.files("usd_skin_transfer.schemas")))
    except ModuleNotFoundError:  # source checkout: the subpackage maps to <repo>/schemas
        return Path(__file__).resolve().parent.parent / "schemas"


def _register(plugin_dir):
    """Register ``plugin_dir`` with USD; return whether the schema is now known."""
    Plug.Registry().RegisterPlugins(str(plugin_dir))
    registered = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(API_NAME) is not None
    if not registered:
        _LOG.warning(
            "%s is not registered: USD's schema registry was built before "
            "usd_skin_transfer.schema was imported. Settings are still read from authored "
            "attributes with built-in defaults. Import usd_skin_transfer before opening "
            "stages, or set PXR_PLUGINPATH_NAME=%s before USD starts.", API_NAME, plugin_dir)
    return registered


#: Directory of the schema plugin (``plugInfo.json``, ``generatedSchema.usda``).
PLUGIN_DIR = _plugin_dir()
#: False when USD's schema registry was built before this module was imported.
SCHEMA_REGISTERED = _register(PLUGIN_DIR)


# --------------------------------------------------------------------------- reading

def _normalise(prop, value, type_name):
    """Return ``value`` as ``prop``'s Python kind, or raise ``ValueError``."""
    if isinstance(value, bool) != (prop.kind == "bool"):
        raise ValueError(f"must be a {prop.kind}")
    if prop.kind == "int" and not isinstance(value, int):
        raise ValueError("must be an int")
    if prop.kind == "float":
        if not isinstance(value, (int, float)):
            raise ValueError("must be a float")
        if type_name in ("float", "half"):  # 0.05f reads 0.0500000007; keep what was typed
            value = float(str(np.float32(value)))
        value = float(value)
    ok, why = _RANGES.get(prop.name, (lambda v: True, ""))
    if not ok(value):
        raise ValueError(why)
    return value


def _authored(prim, prop):
    """Validated value of ``prop`` authored on ``prim``, or ``_UNSET``."""
    attr = prim.GetAttribute(prop.name)
    if not attr or not attr.HasAuthoredValue():
        return _UNSET
    value = attr.Get()
    if value is None:
        value = attr.Get(Usd.TimeCode.EarliestTime())
    try:
        return _normalise(prop, value, str(attr.GetTypeName()))
    except ValueError as exc:
        raise SchemaError(prim_message(prim.GetPath(), f"{prop.name} = {value!r} {exc}")) from None


def _source_label(prim, owner):
    """``"prim"`` when ``owner`` is ``prim``, else ``"inherited:<owner path>"``."""
    return "prim" if owner.GetPath() == prim.GetPath() else f"inherited:{owner.GetPath()}"


def _ancestry(prim):
    """``prim`` and its ancestors, nearest first, without the pseudo-root."""
    while prim and not prim.IsPseudoRoot():
        yield prim
        prim = prim.GetParent()


def _lookup(prim, prop):
    """``(value, source)`` of ``prop`` from ``prim`` or its nearest authoring ancestor.

    Returns ``(_UNSET, None)`` when no prim in the ancestry authors it.
    """
    for owner in _ancestry(prim):
        value = _authored(owner, prop)
        if value is not _UNSET:
            return value, _source_label(prim, owner)
    return _UNSET, None


def resolve_settings(prim, base=None, cli_overrides=None):
    """Settings for one garment and where each value came from.

    Parameters
    ----------
    prim : Usd.Prim
        The garment prim.
    base : TransferSettings, optional
        Built-in defaults (``DEFAULT_SETTINGS`` when None).
    cli_overrides : dict, optional
        ``TransferSettings`` field name -> value, only for flags the user gave
        (entries whose value is None count as not given).

    Returns
    -------
    settings : TransferSettings
    sources : dict
        Field name -> ``"default"``, ``"cli"``, ``"inherited:<path>"`` or ``"prim"``,
        for every field of ``TransferSettings``.

    Raises
    ------
    SchemaError
        An authored value has the wrong type or is out of range.
    SettingsError
        A CLI override names no field or is out of range.
    """
    base = DEFAULT_SETTINGS if base is None else base
    cli = {k: v for k, v in (cli_overrides or {}).items() if v is not None}
    fields = [f.name for f in dataclasses.fields(TransferSettings)]
    unknown = sorted(set(cli) - set(fields))
    if unknown:
        raise SettingsError(f"unknown setting(s) {unknown}; valid: {fields}")
    changes, sources = {}, dict.fromkeys(fields, "default")
    for field in fields:
        if field in cli:
            changes[field], sources[field] = cli[field], "cli"
        if field in PROPERTY_BY_FIELD:
            value, source = _lookup(prim, PROPERTY_BY_FIELD[field])
            if source:
                changes[field], sources[field] = value, source
    return base.replace(**changes), sources


def is_excluded(prim):
    """Whether ``skinTransfer:exclude`` is set on ``prim`` or inherited.

    Parameters
    ----------
    prim : Usd.Prim

    Returns
    -------
    excluded : bool
    source : str
        ``"prim"``, ``"inherited:<path>"`` or ``"default"``.
    """
    value, source = _lookup(prim, PROPERTIES["skinTransfer:exclude"])
    if source is None:
        return FALLBACKS["skinTransfer:exclude"], "default"
    return value, source


def source_bodies(prim):
    """Body mesh paths named by ``skinTransfer:source`` on ``prim`` or an ancestor.

    The nearest prim with authored targets wins; an explicitly empty target
    list (``rel skinTransfer:source = None``) stops the search and means
    "discover the body".

    Parameters
    ----------
    prim : Usd.Prim

    Returns
    -------
    paths : list of str or None
        None when no prim authors targets (use body discovery).
    """
    for owner in _ancestry(prim):
        rel = owner.GetRelationship(SOURCE_REL)
        if rel and rel.HasAuthoredTargets():
            return [str(path) for path in rel.GetTargets()] or None
    return None


def _mask_values(primvar):
    """Flattened values of ``primvar`` as a 1-d numpy array, or None."""
    values = primvar.ComputeFlattened()
    if values is None:
        values = primvar.ComputeFlattened(Usd.TimeCode.EarliestTime())
    return None if values is None else np.atleast_1d(np.asarray(values))


def inpaint_mask(prim, n_points):
    """Points of ``prim`` that must be inpainted (``primvars:skinTransfer:inpaintMask``).

    The primvar is float with vertex (or varying) interpolation, one value per
    point; values > 0.5 mark points that are always inpainted. A constant
    primvar covers every point and, like any constant primvar, is inherited
    from ancestors.

    Parameters
    ----------
    prim : Usd.Prim
        The garment mesh.
    n_points : int
        Number of points of the mesh.

    Returns
    -------
    mask : np.ndarray of bool, shape (n_points,), or None
        None when no mask is authored.

    Raises
    ------
    SchemaError
        Wrong size, interpolation or value type.
    """
    primvar = UsdGeom.PrimvarsAPI(prim).FindPrimvarWithInheritance(INPAINT_MASK_PRIMVAR)
    values = _mask_values(primvar) if primvar and primvar.HasAuthoredValue() else None
    if values is None:
        return None
    where = primvar.GetAttr().GetPrim().GetPath()
    name, interpolation = primvar.GetName(), primvar.GetInterpolation()
    if values.ndim != 1 or values.dtype.kind not in "biuf":
        raise SchemaError(prim_message(where, f"{name} must be a float array"))
    if interpolation == UsdGeom.Tokens.constant and values.size == 1:
        return np.full(n_points, bool(values[0] > 0.5))
    if interpolation not in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        raise SchemaError(prim_message(
            where, f"{name} has {interpolation} interpolation; use vertex (one value per point)"))
    if values.size != n_points:
        raise SchemaError(prim_message(
            where, f"{name} has {values.size} values for {n_points} points"))
    return values > 0.5


# --------------------------------------------------------------------------- authoring

def _valid_names():
    """Names accepted by :func:`apply_api` (short forms)."""
    return [p.short_name for p in PROPERTIES.values()] + [SOURCE_REL[len(NAMESPACE):]]


def _full_name(name):
    """Full property name for a short or full ``name``; None when it is not in the schema."""
    full = name if name.startswith(NAMESPACE) else NAMESPACE + name
    return full if full in PROPERTIES or full == SOURCE_REL else None


def _parse_scalar(prop, text):
    """Convert ``text`` to ``prop``'s kind and check its range, or raise ``ValueError``."""
    word = text.strip().lower()
    if prop.kind == "bool":
        if word not in _TRUE + _FALSE:
            raise ValueError(f"must be one of {'/'.join(_TRUE + _FALSE)}")
        return _normalise(prop, word in _TRUE, "bool")
    try:
        value = int(word) if prop.kind == "int" else float(word)
    except ValueError:
        raise ValueError(f"must be a{'n' if prop.kind == 'int' else ''} {prop.kind}") from None
    return _normalise(prop, value, "double")


def _parse_targets(stage, text):
    """Prim paths of a comma-separated ``text``, or raise ``ValueError``."""
    paths = [part.strip() for part in text.split(",") if part.strip()]
    for path in paths:
        if not Sdf.Path.IsValidPathString(path) or not Sdf.Path(path).IsAbsolutePath():
            raise ValueError(f"{path!r} is not an absolute prim path")
        if not stage.GetPrimAtPath(path):
            raise ValueError(f"target <{path}> does not exist")
    return [Sdf.Path(path) for path in paths]


def _parse_values(stage, prim_path, values):
    """``{full name: typed value}`` from ``{name: text}``; errors name ``prim_path``."""
    parsed = {}
    for name, text in values.items():
        full = _full_name(name)
        if full is None:
            raise SchemaError(prim_message(prim_path, f"unknown {API_NAME} property {name!r}; "
                                                      f"valid: {', '.join(_valid_names())}"))
        try:
            if full == SOURCE_REL:
                parsed[full] = _parse_targets(stage, str(text))
            else:
                parsed[full] = _parse_scalar(PROPERTIES[full], str(text))
        except ValueError as exc:
            raise SchemaError(prim_message(prim_path, f"{full} = {text!r} {exc}")) from None
    return parsed


def _prim(stage, path):
    """The prim at ``path`` or raise ``SchemaError``."""
    path = str(path)
    prim = stage.GetPrimAtPath(path) if Sdf.Path.IsValidPathString(path) else None
    if not prim:
        raise SchemaError(prim_message(path, "no such prim on the stage"))
    if prim.IsInstanceProxy():
        raise SchemaError(prim_message(path, "is inside an instance and cannot be edited; "
                                             "author on the instanced asset instead"))
    return prim


def _append_api(prim):
    """Add ``SkinTransferAPI`` to the edit target's ``apiSchemas`` listOp (unregistered case)."""
    spec = prim.GetStage().GetEditTarget().GetPrimSpecForScenePath(prim.GetPath())
    old = spec.GetInfo("apiSchemas") if spec and spec.HasInfo("apiSchemas") else Sdf.TokenListOp()
    new = Sdf.TokenListOp()
    if old.isExplicit:
        new.explicitItems = list(old.explicitItems) + [API_NAME]
    else:
        new.prependedItems = list(old.prependedItems) + [API_NAME]
        new.appendedItems = list(old.appendedItems)
        new.deletedItems = [item for item in old.deletedItems if item != API_NAME]
    prim.SetMetadata("apiSchemas", new)


def _apply_schema(prim):
    """Apply ``SkinTransferAPI`` to ``prim`` at the edit target unless already applied."""
    if API_NAME in prim.GetPrimTypeInfo().GetAppliedAPISchemas():
        return
    if SCHEMA_REGISTERED:
        prim.ApplyAPI(API_NAME)
    else:
        _append_api(prim)


def _author(prim, name, value):
    """Author one parsed value on ``prim`` at the stage's edit target."""
    if name == SOURCE_REL:
        prim.CreateRelationship(name, custom=False).SetTargets(value)
    else:
        prim.CreateAttribute(name, PROPERTIES[name].type_name, custom=False).Set(value)


def apply_api(stage, prim_paths, values=None):
    """Apply ``SkinTransferAPI`` to prims and author settings on them.

    Everything is validated before anything is authored. Edits go to the
    stage's current edit target; nothing is saved.

    Parameters
    ----------
    stage : Usd.Stage
    prim_paths : iterable of str or Sdf.Path
    values : dict, optional
        Property name (short, e.g. ``"maxAngle"``, or full,
        ``"skinTransfer:maxAngle"``) -> string value, converted to the
        property's type. ``source`` takes comma-separated prim paths (an empty
        string authors an empty target list, restoring body discovery).

    Raises
    ------
    SchemaError
        A prim is missing, a name is unknown (the message lists valid names)
        or a value does not convert or is out of range.
    """
    prims = [_prim(stage, path) for path in prim_paths]
    if not prims:
        raise SchemaError("no prim given to apply SkinTransferAPI to")
    edits = [_parse_values(stage, prim.GetPath(), values or {}) for prim in prims]
    for prim, parsed in zip(prims, edits):
        _apply_schema(prim)
        for name, value in parsed.items():
            _author(prim, name, value)
        _LOG.info("%s", prim_message(prim.GetPath(), f"applied {API_NAME} {sorted(parsed)}"))


def _export_args(layer, path):
    """Export arguments that keep a ``.usd`` file in its current encoding."""
    if os.path.splitext(path)[1].lower() != ".usd":
        return {}
    crate = Sdf.FileFormat.FindById("usdc").CanRead(path)
    return {"format": "usdc" if crate else "usda"}


def save_layer_atomically(layer):
    """Save ``layer`` via export to a sibling temp file and ``os.replace``.

    Parameters
    ----------
    layer : Sdf.Layer
        A file-backed layer (``.usda``, ``.usdc`` or ``.usd``).

    Returns
    -------
    path : str
        The file written.

    Raises
    ------
    SaveError
        The layer cannot be written; the file is left as it was.
    """
    path = layer.realPath
    if not path or path.lower().endswith(".usdz"):
        raise SaveError(f"{layer.identifier}: cannot be saved in place (use an overlay layer)")
    directory, name = os.path.split(path)
    stem, ext = os.path.splitext(name)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{stem}.", suffix=ext, dir=directory)
        os.close(fd)
    except OSError as exc:
        raise SaveError(f"{path}: cannot write next to it ({exc.strerror})") from None
    try:
        if not layer.Export(tmp, args=_export_args(layer, path)):
            raise SaveError(f"{path}: export failed")
        os.chmod(tmp, stat.S_IMODE(os.stat(path).st_mode))
        os.replace(tmp, path)
    except (OSError, Tf.ErrorException) as exc:
        raise SaveError(f"{path}: cannot be saved ({exc})") from None
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    layer.Reload(force=True)
    return path


def _open_stage(stage_path):
    """Open ``stage_path`` with the root layer as edit target, or raise ``InputError``."""
    path = os.fspath(stage_path)
    if not os.path.isfile(path):
        raise InputError(f"{path}: no such file")
    try:
        stage = Usd.Stage.Open(path)
    except Tf.ErrorException as exc:
        raise InputError(f"{path}: cannot be opened as USD ({exc})") from None
    if stage is None:
        raise InputError(f"{path}: cannot be opened as USD")
    stage.SetEditTarget(stage.GetRootLayer())
    return stage


def apply_api_to_file(stage_path, prim_paths, values=None):
    """:func:`apply_api` on a file, saving its root layer atomically.

    Parameters
    ----------
    stage_path : str or os.PathLike
    prim_paths : iterable of str
    values : dict, optional
        As for :func:`apply_api`.

    Returns
    -------
    saved : list of str
        Paths of the layers written (the root layer, or nothing if unchanged).

    Raises
    ------
    InputError, SchemaError, SaveError
    """
    stage = _open_stage(stage_path)
    apply_api(stage, prim_paths, values)
    layer = stage.GetRootLayer()
    return [save_layer_atomically(layer)] if layer.dirty else []
