"""Variant sets as the garments see them: which selections a garment lives in, and where its
binding goes inside them.

A garment defined inside a variant (``/Character{outfit=formal}Outfit/Top``), or
inside a variant of an asset it is referenced or payloaded from
(``piece.usda </Piece{style=shirt}Mesh>``), exists with that geometry only under
that selection, so its binding must live inside the same variant. Everything here
reads the composed stage's Pcp prim indices:

* :func:`variant_chain` -- the variant arcs, outermost first, between the stage and the
  garment's *home*: the spec that defines it (the weakest ``def`` with a type name,
  the same spec in-place authoring writes to), or, when its points come from a
  variant below that spec (a set of its own asset swapping its shape) or from a
  stronger layer above it (a shot overriding a shared asset's shape), that variant or
  layer (:func:`in_place_target` then writes there, so the weights live with the
  points they fit). The chain names the
  garment's selection and, with ``-o``, the variant path of the overlay's ``over``
  (:func:`overlay_target`).
* :func:`contributing_sets` -- every variant set whose variants hold opinions on a garment
  or its ancestors below the SkelRoot; :mod:`.combinations` enumerates those.
* :func:`apply_selection` -- compose the stage under a selection (authored in the
  session layer, which is never saved).

A set is named by the stage prim that carries it: a set of a referenced asset's
root prim is carried by the referencing prim, exactly where a stronger layer
selects it (``/Character/Accessories/Piece`` for ``piece.usda``'s ``/Piece``).
"""

import dataclasses

from pxr import Pcp, Sdf, Usd

from .bind_pose import bind_time


@dataclasses.dataclass(frozen=True, order=True)
class Choice:
    """One variant selection.

    Attributes
    ----------
    prim : str
        Stage path of the prim carrying the variant set.
    set : str
        Variant set name.
    variant : str
        Selected variant.
    """

    prim: str
    set: str
    variant: str

    def to_dict(self):
        """``{"prim", "set", "variant"}`` (the report's form)."""
        return dataclasses.asdict(self)


def _selection_of(node):
    """The Choice a variant node stands for, with its prim mapped to stage namespace."""
    selections = [p for p in node.path.GetPrefixes() if p.IsPrimVariantSelectionPath()]
    # A variant node adds one selection to its parent's path, always the innermost one.
    site = selections[-1]
    name, variant = site.GetVariantSelection()
    prim = node.mapToRoot.Evaluate().MapSourceToTarget(site.StripAllVariantSelections())
    return Choice(str(prim), name, variant)


def _defining_spec(prim):
    specs = [s for s in prim.GetPrimStack() if s.specifier == Sdf.SpecifierDef and s.typeName]
    return specs[-1] if specs else None


def _below(node, ancestor):
    while node is not None:
        if node == ancestor:
            return True
        node = node.parent
    return False


def _home(prim):
    """(prim index, home node, its layer, whether the points moved it off the definition).

    The home is where the points the weights fit are authored, when that is not the
    defining spec: a variant below it (a set swapping the shape), or a stronger layer
    above it or beside it in its layer stack (a shot or assembly overriding a shared
    asset's shape, which must keep the weights that fit its own points). The index is
    returned so the nodes stay alive while the caller uses them.
    """
    index = prim.GetPrimIndex()
    spec = _defining_spec(prim)
    if spec is None:
        return index, None, None, False
    node = index.GetNodeProvidingSpec(spec)
    points = prim.GetAttribute("points")
    if points:
        # At the bind time the points are read at: points with only time samples resolve to
        # nothing at Default, and their node is then an invalid one.
        time = bind_time(points)
        stack = points.GetPropertyStack(time)
        source = points.GetResolveInfo(time).GetNode()
        related = source and (source == node or _below(source, node) or _below(node, source))
        if stack and related and (source != node or stack[0].layer != spec.layer):
            return index, source, stack[0].layer, True
    return index, node, spec.layer, False


def variant_chain(prim):
    """Variant selections between the stage and the garment's home, outermost first.

    Parameters
    ----------
    prim : Usd.Prim

    Returns
    -------
    tuple of Choice
        Empty when the prim is not defined (or shaped) inside any variant.
    """
    index, node, _, _ = _home(prim)
    chain = []
    while node is not None and not node.IsRootNode():
        if node.arcType == Pcp.ArcTypeVariant:
            chain.append(_selection_of(node))
        node = node.parent
    return tuple(reversed(chain))


def in_place_target(prim):
    """Edit target into the variant or layer holding ``prim``'s points when it is not its definition.

    Parameters
    ----------
    prim : Usd.Prim

    Returns
    -------
    Usd.EditTarget or None
        None when the garment's home is its defining spec (in-place authoring finds it).
    """
    index, node, layer, moved = _home(prim)
    return Usd.EditTarget(layer, node) if moved else None


def _variant_nodes_with_specs(node):
    """(Choices of variant nodes whose subtree holds specs, whether ``node``'s subtree does)."""
    found, has_specs = [], node.hasSpecs
    for child in node.children:
        below, child_has = _variant_nodes_with_specs(child)
        found += below
        has_specs = has_specs or child_has
    if node.arcType == Pcp.ArcTypeVariant and has_specs:
        found.append(_selection_of(node))
    return found, has_specs


def contributing_sets(prim, skel_root):
    """Variant sets holding opinions on ``prim`` or on its ancestors below ``skel_root``.

    Parameters
    ----------
    prim : Usd.Prim
    skel_root : str
        Path of the garment's SkelRoot (its own sets count through ``prim``'s index).

    Returns
    -------
    set of (str, str)
        ``(prim path, set name)`` pairs, as :class:`Choice` names them.
    """
    sets = set()
    while prim and not prim.IsPseudoRoot() and not prim.IsInstanceProxy():
        index = prim.GetPrimIndex()
        sets.update((c.prim, c.set) for c in _variant_nodes_with_specs(index.rootNode)[0])
        if str(prim.GetPath()) == skel_root:
            break
        prim = prim.GetParent()
    return sets


def selection_path(path, chain):
    """``path`` with the selections of ``chain`` inserted where their sets live.

    Parameters
    ----------
    path : str
        A prim path at or below every prim of ``chain``.
    chain : sequence of Choice
        Outermost first (as :func:`variant_chain` returns it).

    Returns
    -------
    Sdf.Path
        The innermost variant-selection path, e.g.
        ``/Character{outfit=formal}Scarf{length=long}`` for ``/Character/Scarf/Mesh``.
    """
    out, innermost = Sdf.Path.absoluteRootPath, None
    for prefix in Sdf.Path(path).GetPrefixes():
        out = out.AppendChild(prefix.name)
        for choice in chain:
            if choice.prim == str(prefix):
                out = innermost = out.AppendVariantSelection(choice.set, choice.variant)
    if innermost is None:
        raise ValueError(f"<{path}> is not below the prims of {chain}")
    return innermost


def overlay_target(layer, path, chain):
    """Edit target writing ``path`` into ``layer`` inside the variants of ``chain``.

    The overlay sublayers the input, so its ``over`` of a variant composes into the
    very variant the garment is defined in. Paths outside ``chain``'s prims (the
    skeleton a ``skel:skeleton`` targets) map unchanged.

    Parameters
    ----------
    layer : Sdf.Layer
    path : str
        Garment prim path.
    chain : sequence of Choice

    Returns
    -------
    Usd.EditTarget
    """
    if not chain:
        return Usd.EditTarget(layer)
    return Usd.EditTarget.ForLocalDirectVariant(layer, selection_path(path, chain))


def apply_selection(stage, selection):
    """Compose ``stage`` under ``selection``, authored in its session layer.

    The session layer is never saved and is stronger than every layer of the
    stage, so the input files are not touched. Selections authored earlier by
    this function are replaced; an empty selection restores the stage's own.

    Parameters
    ----------
    stage : Usd.Stage
        Opened by the pipeline (its session layer holds nothing else).
    selection : mapping (str, str) -> str
        ``(prim path, set name) -> variant``.
    """
    layer = stage.GetSessionLayer()
    with Sdf.ChangeBlock():
        for spec in list(layer.rootPrims):
            del layer.rootPrims[spec.name]
        for (path, name), variant in selection.items():
            Sdf.CreatePrimInLayer(layer, path).variantSelections[name] = variant


def current_variant(stage, prim_path, set_name):
    """The variant ``set_name`` on ``prim_path`` composes with now ("" when none)."""
    prim = stage.GetPrimAtPath(prim_path)
    return prim.GetVariantSet(set_name).GetVariantSelection() if prim else ""

