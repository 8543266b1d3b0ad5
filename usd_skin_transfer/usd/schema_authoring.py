"""``apply_api``: apply ``SkinTransferAPI`` to prims and author settings typed as text.

Values arrive as strings (``--set maxAngle=45`` on the command line) and are
converted to the property's kind and range-checked for every prim before
anything is authored. :func:`apply_api_to_file` does the same on a file and
saves its root layer through :mod:`.saving`.
"""

import logging

from pxr import Sdf, Usd

from ..errors import SaveError, SchemaError, prim_message
from . import saving
from .classification import has_authored_influences
from .provenance import recorded
from .save_checks import layer_problem
from .schema_definition import (
    API_NAME,
    NAMESPACE,
    PROPERTIES,
    SCHEMA_REGISTERED,
    SOURCE_REL,
    normalise,
)

log = logging.getLogger(__name__)

_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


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
        return normalise(prop, word in _TRUE, "bool")
    try:
        value = int(word) if prop.kind == "int" else float(word)
    except ValueError:
        raise ValueError(f"must be a{'n' if prop.kind == 'int' else ''} {prop.kind}") from None
    # As it will be stored: 1e39 is a float attribute's infinity, and out of range.
    return normalise(prop, value, str(prop.type_name))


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
    if has_authored_influences(prim) and recorded(prim) is None:
        # The schema marks a garment: on a body, the character would have none left.
        raise SchemaError(prim_message(path, "has joint influences we did not write (a body, or a "
                                             "mesh bound by another tool); the SkinTransferAPI "
                                             "steers garments and the prims above them"))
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
        log.info("%s", prim_message(prim.GetPath(), f"applied {API_NAME} {sorted(parsed)}"))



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
    stage = Usd.Stage.Open(saving.open_layer(stage_path))
    stage.SetEditTarget(stage.GetRootLayer())
    apply_api(stage, prim_paths, values)
    layer = stage.GetRootLayer()
    if not layer.dirty:
        return []
    problem = layer_problem(layer)
    if problem:
        raise SaveError(f"{layer.identifier}: cannot be saved in place ({problem}); nothing was written")
    return saving.replace_layers([layer])
