"""Where a garment's binding goes in place: the layer, and the node, that define it.

The defining spec is found on the prim stack and its arc with
``Usd.PrimCompositionQuery``; edit targets are built while the query is alive,
since its nodes dangle once it is freed.
"""

from pxr import Pcp, Sdf, Usd


def defining_spec(prim):
    """The spec that defines ``prim``: the weakest ``def`` with a type name (note 4.1),
    or ``class``, since a class a garment inherits or references defines it as a def would.

    Parameters
    ----------
    prim : Usd.Prim

    Returns
    -------
    Sdf.PrimSpec or None
    """
    specs = [s for s in prim.GetPrimStack()
             if s.specifier in (Sdf.SpecifierDef, Sdf.SpecifierClass) and s.typeName]
    return specs[-1] if specs else None


def composition_targets(prim):
    """Edit targets: the defining layer first, then each introducing layer up to the root.

    The defining spec is the weakest ``def`` (or ``class``) with a type name (note 4.1). Targets
    are built while the composition query is alive: its nodes dangle once it is
    freed.

    Returns
    -------
    list of Usd.EditTarget
        Empty when no composition node holds the defining spec.
    """
    spec = defining_spec(prim)
    if spec is None:
        return []
    query = Usd.PrimCompositionQuery(prim)
    arcs = query.GetCompositionArcs()
    arc = next((a for a in arcs if a.GetTargetNode().path == spec.path
                and spec.layer in a.GetTargetNode().layerStack.layers), None)
    if arc is None:
        return []
    arc, layer = _outside_internal_arcs(arc, arcs, spec.layer)
    if arc is None:
        return []
    targets = [_edit_target(layer, arc)]
    while arc.GetArcType() != Pcp.ArcTypeRoot:
        node = arc.GetIntroducingNode()
        layer = arc.GetIntroducingLayer()
        arc = next((a for a in arcs if a.GetTargetNode() == node), None)
        if arc is None:
            break
        targets.append(_edit_target(layer, arc))
    return targets


#: Arcs to another prim of the same layer stack that the binding does not follow.
_INTERNAL_ARCS = (Pcp.ArcTypeReference, Pcp.ArcTypePayload, Pcp.ArcTypeInherit, Pcp.ArcTypeSpecialize)


def _outside_internal_arcs(arc, arcs, layer):
    """The arc of the garment's own path in the defining layer stack, and the layer to
    write there.

    An internal reference (or inherit, or specialize) leads to a prim elsewhere in the
    same files, often a library outside any SkelRoot: the binding goes on the garment's
    own path, not on that prim, which every use shares and where a binding outside a
    SkelRoot is invalid; and into the layer that holds the arc, not the library's
    (a sublayer other shots share).
    """
    while (arc is not None and arc.GetArcType() in _INTERNAL_ARCS
           and arc.GetIntroducingNode().layerStack == arc.GetTargetNode().layerStack):
        layer = arc.GetIntroducingLayer()
        node = arc.GetIntroducingNode()
        arc = next((a for a in arcs if a.GetTargetNode() == node), None)
    return arc, layer


def _edit_target(layer, arc):
    # Python's EditTarget refuses a non-local layer without its node.
    if arc.GetArcType() == Pcp.ArcTypeRoot:
        return Usd.EditTarget(layer)
    return Usd.EditTarget(layer, arc.GetTargetNode())


def defining_edit_target(prim):
    """Edit target for the layer that defines ``prim``.

    Parameters
    ----------
    prim : Usd.Prim

    Returns
    -------
    Usd.EditTarget or None
        None when no ``def`` spec with a type name maps to a composition node.
    """
    targets = composition_targets(prim)
    return targets[0] if targets else None
