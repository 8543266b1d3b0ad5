"""Characters whose garments live in variant sets, for tests.

:func:`write_outfit_stage` writes the wardrobe of the tests (all files in one
directory):

* ``character.usda`` (root layer): SkelRoot ``/Character`` with the standard
  skeleton and torso body of :mod:`usdbuild` outside every variant, and a
  variantSet ``outfit`` {casual, formal}. Each variant defines
  ``/Character/Outfit/Top`` and ``/Character/Outfit/Bottom`` with different
  geometry (different point counts) under the same paths.
* ``formal`` also holds a nested variantSet ``coat`` {open, closed} on
  ``/Character/Outfit`` (each defines ``/Character/Outfit/Coat``) and a payload
  ``/Character/Scarf`` of ``scarf.usdc``, whose ``/Scarf`` has a variantSet
  ``length`` {short, long} swapping ``/Scarf/Mesh``.
* ``/Character/Accessories/Piece`` (outside the outfit) references
  ``piece.usda``, whose ``/Piece`` has a variantSet ``style`` {shirt, collar}
  swapping ``/Piece/Mesh`` between a shirt and a collar.

Every garment lines up with the body (skeleton and SkelRoot are identity), so
each one can be bound under every selection that holds it.
"""

import dataclasses
import itertools
import os

from pxr import Sdf, Usd, UsdGeom, UsdSkel

import usdbuild

#: Geometry of every variant's garment: tube(start, end, radius, n_around, n_rings).
GEOMETRY = {
    ("outfit", "casual", "Top"): ((0, 1.10, 0), (0, 1.45, 0), 0.170, 16, 5),
    ("outfit", "casual", "Bottom"): ((0, 0.92, 0), (0, 1.10, 0), 0.170, 12, 3),
    ("outfit", "formal", "Top"): ((0, 1.05, 0), (0, 1.45, 0), 0.175, 20, 6),
    ("outfit", "formal", "Bottom"): ((0, 0.90, 0), (0, 1.15, 0), 0.172, 14, 4),
    ("coat", "open", "Coat"): ((0, 1.00, 0), (0, 1.45, 0), 0.178, 18, 5),
    ("coat", "closed", "Coat"): ((0, 0.95, 0), (0, 1.48, 0), 0.180, 22, 7),
    ("style", "shirt", "Mesh"): ((0, 1.00, 0), (0, 1.40, 0), 0.172, 14, 5),
    ("style", "collar", "Mesh"): ((0, 1.40, 0), (0, 1.50, 0), 0.160, 10, 2),
    ("length", "short", "Mesh"): ((0, 1.38, 0), (0, 1.48, 0), 0.162, 12, 2),
    ("length", "long", "Mesh"): ((0, 1.10, 0), (0, 1.48, 0), 0.168, 12, 6),
}

TOP, BOTTOM, COAT = "/Character/Outfit/Top", "/Character/Outfit/Bottom", "/Character/Outfit/Coat"
PIECE, SCARF = "/Character/Accessories/Piece/Mesh", "/Character/Scarf/Mesh"


@dataclasses.dataclass
class OutfitCase:
    """What :func:`write_outfit_stage` wrote.

    ``root_layer`` is the file to open; ``files`` maps a short name to each file;
    ``selections`` lists every combination as ``(selection, garments)``, where
    ``selection`` maps ``(prim path, variant set)`` to a variant and ``garments``
    are the garment paths composed under it.
    """

    root_layer: str
    files: dict
    root: str
    skeleton: str
    body: str
    selections: list

    def pairs(self):
        """Every (selection, garment path) pair."""
        return [(sel, g) for sel, garments in self.selections for g in garments]


def _tube_mesh(stage, path, key):
    start, end, radius, around, rings = GEOMETRY[key]
    return usdbuild.add_mesh(stage, path, *usdbuild.tube(start, end, radius, around, rings))


def variant_target(layer, variant_path):
    """Edit target for the (possibly nested) variant at ``variant_path`` of ``layer``."""
    return Usd.EditTarget.ForLocalDirectVariant(layer, Sdf.Path(variant_path))


def _asset_with_set(path, top, set_name, default):
    """An asset ``top`` (Xform) whose variantSet ``set_name`` swaps ``<top>/Mesh``."""
    stage = usdbuild.new_stage()
    prim = UsdGeom.Xform.Define(stage, top).GetPrim()
    vset = prim.GetVariantSets().AddVariantSet(set_name)
    for variant in sorted({v for s, v, _ in GEOMETRY if s == set_name}):
        vset.AddVariant(variant)
        vset.SetVariantSelection(variant)
        with vset.GetVariantEditContext():
            _tube_mesh(stage, f"{top}/Mesh", (set_name, variant, "Mesh"))
    vset.SetVariantSelection(default)
    stage.SetDefaultPrim(prim)
    stage.GetRootLayer().Export(os.fspath(path))


def write_piece_asset(path):
    """Write ``piece.usda`` alone: ``/Piece`` with the variantSet ``style`` {shirt, collar}."""
    _asset_with_set(path, "/Piece", "style", "shirt")


def _outfit_variant(stage, character, outfit):
    """Define the outfit's Top and Bottom (and, for formal, the coat set and scarf payload)."""
    layer = stage.GetRootLayer()
    with Usd.EditContext(stage, variant_target(layer, f"/Character{{outfit={outfit}}}")):
        UsdGeom.Xform.Define(stage, "/Character/Outfit")
        for name in ("Top", "Bottom"):
            _tube_mesh(stage, f"/Character/Outfit/{name}", ("outfit", outfit, name))
        if outfit != "formal":
            return
        coat = stage.GetPrimAtPath("/Character/Outfit").GetVariantSets().AddVariantSet("coat")
        for variant in ("closed", "open"):
            coat.AddVariant(variant)
        scarf = UsdGeom.Xform.Define(stage, "/Character/Scarf").GetPrim()
        scarf.GetPayloads().AddPayload("./scarf.usdc")
    formal = variant_target(layer, "/Character{outfit=formal}")
    for variant in ("closed", "open"):
        # Selected inside formal, so the coat exists on the composed stage while it is built.
        with Usd.EditContext(stage, formal):
            stage.GetPrimAtPath("/Character/Outfit").GetVariantSet("coat").SetVariantSelection(variant)
        path = f"/Character{{outfit=formal}}Outfit{{coat={variant}}}"
        with Usd.EditContext(stage, variant_target(layer, path)):
            _tube_mesh(stage, COAT, ("coat", variant, "Coat"))
    with Usd.EditContext(stage, formal):
        stage.GetPrimAtPath("/Character/Outfit").GetVariantSet("coat").SetVariantSelection("open")


def write_outfit_stage(directory, *, inherit_skeleton=False):
    """Write the wardrobe described in the module docstring.

    Parameters
    ----------
    directory : path-like
    inherit_skeleton : bool
        Put SkelBindingAPI and ``skel:skeleton`` on the SkelRoot, so garments
        inherit it (DCC exports often do); by default every garment needs its own.

    Returns
    -------
    OutfitCase
    """
    d = os.fspath(directory)
    files = {k: os.path.join(d, f) for k, f in (
        ("character", "character.usda"), ("piece", "piece.usda"), ("scarf", "scarf.usdc"))}
    _asset_with_set(files["piece"], "/Piece", "style", "shirt")
    _asset_with_set(files["scarf"], "/Scarf", "length", "short")
    c = usdbuild.make_character(files["character"], root="/Character", garments=())
    stage = c.stage
    root = stage.GetPrimAtPath("/Character")
    if inherit_skeleton:
        UsdSkel.BindingAPI.Apply(root).CreateSkeletonRel().SetTargets([Sdf.Path(c.skeleton)])
    UsdGeom.Xform.Define(stage, "/Character/Accessories")
    stage.DefinePrim("/Character/Accessories/Piece").GetReferences().AddReference("./piece.usda")
    outfit = root.GetVariantSets().AddVariantSet("outfit")
    for name in ("casual", "formal"):
        outfit.AddVariant(name)
        outfit.SetVariantSelection(name)
        _outfit_variant(stage, c, name)
    outfit.SetVariantSelection("casual")
    stage.GetRootLayer().Save()
    return OutfitCase(files["character"], files, "/Character", c.skeleton, c.bodies[0],
                      expected_selections())


def expected_selections():
    """Every combination of the wardrobe and the garments it holds (see :class:`OutfitCase`)."""
    out = []
    styles = [("style", s) for s in ("collar", "shirt")]
    for (_, style), in itertools.product(styles):
        out.append(({("/Character", "outfit"): "casual",
                     ("/Character/Accessories/Piece", "style"): style}, (TOP, BOTTOM, PIECE)))
    for coat, style, length in itertools.product(("closed", "open"), ("collar", "shirt"),
                                                 ("long", "short")):
        out.append(({("/Character", "outfit"): "formal", ("/Character/Outfit", "coat"): coat,
                     ("/Character/Accessories/Piece", "style"): style,
                     ("/Character/Scarf", "length"): length}, (TOP, BOTTOM, COAT, PIECE, SCARF)))
    return out


def select(stage, selection):
    """Author ``selection`` ((prim path, set) -> variant) in the stage's session layer, in order."""
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        for (path, name), variant in sorted(selection.items(), key=lambda kv: len(kv[0][0])):
            stage.GetPrimAtPath(path).GetVariantSet(name).SetVariantSelection(variant)
    return stage
