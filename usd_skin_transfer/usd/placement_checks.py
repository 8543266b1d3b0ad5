"""Garments that bind validly but are probably not where they belong.

Neither stops a build (the binding is valid, and the tool never refuses a valid
mesh); each is a warning naming the garment, since the weights then come from
whatever body part happens to be nearest.
"""

import math

from ..core.islands import POLICY_DETACHED
from .edit_targets import defining_spec


def layer_units(prim):
    """``metersPerUnit`` authored on the layer defining ``prim``, or None.

    Parameters
    ----------
    prim : Usd.Prim

    Returns
    -------
    float or None
    """
    spec = defining_spec(prim)
    if spec is None or not spec.layer.pseudoRoot.HasInfo("metersPerUnit"):
        return None
    return float(spec.layer.pseudoRoot.GetInfo("metersPerUnit"))


def units_mismatch(garment, bodies):
    """Why ``garment`` is likely in other units than its body, or None.

    USD does not convert units across layers: a centimetre garment asset in a metre
    character lies a hundred times too large.

    Parameters
    ----------
    garment : Usd.Prim
    bodies : sequence of Usd.Prim

    Returns
    -------
    str or None
    """
    own = layer_units(garment)
    theirs = {units for units in map(layer_units, bodies) if units is not None}
    if own is None or len(theirs) != 1 or math.isclose(own, next(iter(theirs)), rel_tol=1e-6):
        return None
    body = next(iter(theirs))
    return (f"its layer is in {own:g} m per unit and its body's in {body:g}: USD does not convert "
            "units across layers, so it may lie scaled off the body")


def far_from_body(result):
    """Why every piece of a transfer was bound rigidly for lying far off the body, or None.

    Parameters
    ----------
    result : TransferResult

    Returns
    -------
    str or None
    """
    islands = result.islands
    if not islands or any(island.policy != POLICY_DETACHED for island in islands):
        return None
    gap = min(island.gap for island in islands) / result.max_distance
    return (f"lies {gap:.0f} D or more from its body: bound rigidly to the body part nearest it "
            "(is it on this character, and does the body reach under it?)")
