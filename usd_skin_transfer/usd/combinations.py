"""Every combination of the variant sets that hold garments, up to a bound.

A variant set *holds garments* when, under one of its variants, a garment (a mesh
under a SkelRoot that is neither a body nor rigid, see :mod:`.classification`) or
one of its ancestors below the SkelRoot has an opinion inside it. Sets that hold
none (a body's LOD, a look) stay at the stage's own selection, so bodies are read
as the stage selects them unless a set holding garments also changes them.

Sets nested inside variants, or inside referenced and payloaded assets, appear as
the search composes the stage (:func:`.variants.apply_selection`) under each
selection:

1. compose under the selections fixed so far (the stage's own for every other set);
2. a set the composed garments draw on that is not fixed yet is branched on, each
   of its variants in turn (sets sorted by prim path, then name);
3. else every other variant of each remaining candidate set (sets on prims at,
   above or below a SkelRoot) is tried; the first that brings garments with it is
   branched on;
4. else the selection is complete: one combination.
"""

import contextlib
import logging

from pxr import Usd

from ..errors import DiscoveryError
from . import classification, variants

log = logging.getLogger(__name__)

#: Default bound on the number of combinations (``--max-combinations``).
MAX_COMBINATIONS = 64
#: ``all``: every combination of the sets holding garments; ``selected``: the stage's own.
SCOPES = ("all", "selected")


@contextlib.contextmanager
def _quiet(logger):
    """Drop ``logger``'s records: trial compositions would repeat the real run's warnings."""
    def drop(record):
        return False
    logger.addFilter(drop)
    try:
        yield
    finally:
        logger.removeFilter(drop)


def _drawn_sets(stage):
    """(sets the composed garments draw on, SkelRoot paths) under the current composition."""
    with _quiet(classification.logger):
        roots = classification.scan(stage)
    drawn = set()
    for root in roots.values():
        for path in root.garments:
            drawn |= variants.contributing_sets(stage.GetPrimAtPath(path), root.path)
    return drawn, list(roots)


def _candidate_sets(stage, skel_roots):
    """Every (prim path, set) on prims at, above or below the SkelRoots, sorted."""
    prims = []
    for path in skel_roots:
        root = stage.GetPrimAtPath(path)
        parent = root.GetParent()
        while parent and not parent.IsPseudoRoot():
            prims.append(parent)
            parent = parent.GetParent()
        prims.extend(Usd.PrimRange(root))
    return sorted({(str(p.GetPath()), name) for p in prims for name in p.GetVariantSets().GetNames()})


def _variant_names(stage, key):
    path, name = key
    return list(stage.GetPrimAtPath(path).GetVariantSet(name).GetVariantNames())


def _hidden_holder(stage, fixed, skel_roots):
    """A candidate set whose *other* variants hold garments, or None (composition restored)."""
    try:
        for key in _candidate_sets(stage, skel_roots):
            if key in fixed:
                continue
            current = variants.current_variant(stage, *key)
            for variant in _variant_names(stage, key):
                if variant == current:
                    continue
                variants.apply_selection(stage, {**fixed, key: variant})
                if key in _drawn_sets(stage)[0]:
                    return key
                variants.apply_selection(stage, fixed)
        return None
    finally:
        variants.apply_selection(stage, fixed)


def _too_many(limit, sets):
    names = ", ".join(f"{name} on <{path}>" for path, name in sorted(sets))
    return DiscoveryError(
        f"the variant sets holding garments ({names}) make more than {limit} combinations; "
        "raise --max-combinations, or bind the selected variants only (--variants selected)")


def combinations(stage, scope="all", limit=MAX_COMBINATIONS):
    """Every selection of the variant sets holding garments (module docstring).

    Parameters
    ----------
    stage : Usd.Stage
        Opened by the pipeline; its session layer is used and left empty.
    scope : {"all", "selected"}
        ``selected``: only the stage's own selection.
    limit : int
        Largest number of combinations accepted.

    Returns
    -------
    list of dict
        ``(prim path, set name) -> variant`` per combination, outer sets first, in
        search order; ``[{}]`` when no set holds garments or with ``selected``.

    Raises
    ------
    DiscoveryError
        More than ``limit`` combinations.
    ValueError
        Unknown ``scope`` or a ``limit`` below 1.
    """
    if scope not in SCOPES:
        raise ValueError(f"scope must be one of {SCOPES}")
    if limit < 1:
        raise ValueError("limit must be >= 1")
    if scope == "selected":
        return [{}]
    found, seen_sets = [], set()

    def visit(fixed):
        variants.apply_selection(stage, fixed)
        drawn, skel_roots = _drawn_sets(stage)
        key = next((s for s in sorted(drawn) if s not in fixed), None)
        if key is None:
            key = _hidden_holder(stage, fixed, skel_roots)
        if key is None:
            if len(found) == limit:
                raise _too_many(limit, seen_sets | set(fixed))
            found.append(dict(fixed))
            return
        seen_sets.add(key)
        for variant in _variant_names(stage, key):
            visit({**fixed, key: variant})

    try:
        visit({})
    finally:
        variants.apply_selection(stage, {})
    log.debug("%d variant combination(s) over %d set(s)", len(found), len(seen_sets))
    return found
