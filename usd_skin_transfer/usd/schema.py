"""The ``SkinTransferAPI`` schema: per-garment settings, exclusion, sources, masks.

Importing this module registers the schema with USD (see
:mod:`.schema_definition`, which also holds the property table); authoring it
from text values is :mod:`.schema_authoring`.

Settings resolve per garment with this precedence (see
``docs/architecture.md``): value authored on the garment prim > value on the
nearest ancestor that authors one > command-line flag > built-in default. An
attribute counts as authored when it has an authored, unblocked value, whether
or not the API is applied to the prim. Values are read at the default time,
else at the earliest time sample.
"""

import dataclasses

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import SchemaError, SettingsError, prim_message
from ..settings import DEFAULT_SETTINGS, TransferSettings
from .schema_definition import FALLBACKS, INPAINT_MASK_PRIMVAR, PROPERTIES, PROPERTY_BY_FIELD, SOURCE_REL, normalise

_UNSET = object()


def _authored(prim, prop):
    """Validated value of ``prop`` authored on ``prim``, or ``_UNSET``."""
    attr = prim.GetAttribute(prop.name)
    if not attr or not attr.HasAuthoredValue():
        return _UNSET
    value = attr.Get()
    if value is None:
        value = attr.Get(Usd.TimeCode.EarliestTime())
    try:
        return normalise(prop, value, str(attr.GetTypeName()))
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

