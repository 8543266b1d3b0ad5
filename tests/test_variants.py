"""Garments in variant sets: every variant bound inside itself, in place and with -o.

The wardrobe of :mod:`variantbuild`: outfits {casual, formal} under one path, a
referenced asset with its own set, a set nested in a variant, a payload with a set.
"""

import json
import shutil
import subprocess

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

import usdbuild
import variantbuild
from test_pipeline import snapshot
from usd_skin_transfer import transfer_stage
from usd_skin_transfer.cli import main
from usd_skin_transfer.errors import AuthoringError, DiscoveryError, MeshError
from usd_skin_transfer.usd import combinations, variants, verification
from variantbuild import COAT, PIECE, SCARF, TOP

MODES = pytest.mark.parametrize("overlay", [False, True], ids=["in-place", "overlay"])


def _key(selection):
    return sorted(selection.items())


def _run(case, tmp_path, overlay, **kwargs):
    out = tmp_path / "out.usda" if overlay else None
    report = transfer_stage(case.root_layer, out, **kwargs)
    return report, str(out) if overlay else case.root_layer


def invalid_pairs(case, stage_file):
    """(selection, garment, first finding) for every pair that fails verification."""
    bad = []
    for selection, garments in case.selections:
        stage = Usd.Stage.Open(stage_file)
        variants.apply_selection(stage, selection)
        for garment in garments:
            found = verification.verify_garments(stage, {garment: case.skeleton})
            if not found.ok:
                bad.append((selection, garment, found.findings[0].message))
    return bad


@pytest.fixture
def wardrobe(tmp_path):
    return variantbuild.write_outfit_stage(tmp_path / "in")


def test_every_combination_of_the_sets_holding_garments(wardrobe):
    stage = Usd.Stage.Open(wardrobe.root_layer)
    found = combinations.combinations(stage)
    assert sorted(map(_key, found)) == sorted(_key(s) for s, _ in wardrobe.selections)
    assert len(found) == 10
    # The stage is left as it selects itself.
    assert len(stage.GetSessionLayer().rootPrims) == 0
    assert stage.GetPrimAtPath("/Character").GetVariantSet("outfit").GetVariantSelection() == "casual"
    assert combinations.combinations(stage, "selected") == [{}]


def test_chains_and_variant_paths(wardrobe):
    stage = Usd.Stage.Open(wardrobe.root_layer)
    selection = {("/Character", "outfit"): "formal", ("/Character/Outfit", "coat"): "closed",
                 ("/Character/Scarf", "length"): "long",
                 ("/Character/Accessories/Piece", "style"): "collar"}
    variants.apply_selection(stage, selection)
    expected = {
        TOP: "/Character{outfit=formal}",
        COAT: "/Character{outfit=formal}Outfit{coat=closed}",
        SCARF: "/Character{outfit=formal}Scarf{length=long}",
        PIECE: "/Character/Accessories/Piece{style=collar}",
    }
    for path, where in expected.items():
        chain = variants.variant_chain(stage.GetPrimAtPath(path))
        assert str(variants.selection_path(path, chain)) == where
    assert variants.variant_chain(stage.GetPrimAtPath(wardrobe.body)) == ()


@MODES
@pytest.mark.parametrize("inherit", [False, True], ids=["own-skeleton", "inherited-skeleton"])
def test_every_garment_valid_under_every_selection(tmp_path, overlay, inherit):
    case = variantbuild.write_outfit_stage(tmp_path / "in", inherit_skeleton=inherit)
    assert len(case.pairs()) == 46
    report, result_file = _run(case, tmp_path, overlay)
    assert all(g.status == "bound" for g in report.garments)
    # Once per garment and the variants defining it: 2 + 2 (outfits) + 2 coats + 2 styles + 2 scarves.
    assert len(report.garments) == 10
    assert invalid_pairs(case, result_file) == []


def test_in_place_bindings_live_inside_their_variants(wardrobe, tmp_path):
    transfer_stage(wardrobe.root_layer)
    piece = Sdf.Layer.FindOrOpen(wardrobe.files["piece"])
    scarf = Sdf.Layer.FindOrOpen(wardrobe.files["scarf"])
    character = Sdf.Layer.FindOrOpen(wardrobe.root_layer)
    for layer, path in ((piece, "/Piece{style=shirt}Mesh"), (piece, "/Piece{style=collar}Mesh"),
                        (scarf, "/Scarf{length=short}Mesh"), (scarf, "/Scarf{length=long}Mesh"),
                        (character, "/Character{outfit=casual}Outfit/Top"),
                        (character, "/Character{outfit=formal}Outfit{coat=open}Coat")):
        spec = layer.GetPrimAtPath(path)
        assert "primvars:skel:jointIndices" in spec.properties, path
        n = len(spec.properties["points"].default)
        assert len(spec.properties["primvars:skel:jointWeights"].default) == 4 * n
    # Nothing outside the variants but what every variant shares.
    assert piece.GetPrimAtPath("/Piece/Mesh") is None
    assert character.GetPrimAtPath("/Character/Outfit") is None


def test_overlay_overs_inside_the_matching_variants(wardrobe, tmp_path):
    out = tmp_path / "out.usda"
    before = snapshot(tmp_path / "in")
    transfer_stage(wardrobe.root_layer, out)
    assert snapshot(tmp_path / "in") == before
    layer = Sdf.Layer.FindOrOpen(str(out))
    for path in ("/Character{outfit=casual}Outfit/Top", "/Character{outfit=formal}Outfit/Bottom",
                 "/Character{outfit=formal}Outfit{coat=closed}Coat",
                 "/Character/Accessories/Piece{style=collar}Mesh",
                 "/Character{outfit=formal}Scarf{length=long}Mesh"):
        spec = layer.GetPrimAtPath(path)
        assert spec.specifier == Sdf.SpecifierOver, path
        assert "primvars:skel:jointIndices" in spec.properties, path
    assert layer.GetPrimAtPath("/Character/Outfit") is None


def test_report_and_summary_lines_name_the_selection(wardrobe, tmp_path, capsys):
    report_file = tmp_path / "report.json"
    assert main([wardrobe.root_layer, "-o", str(tmp_path / "out.usda"), "--report",
                 str(report_file)]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert any(line.startswith("usdskintransfer: bound    </Character/Outfit/Top> {outfit=formal}: ")
               for line in lines), lines
    assert any(f"<{COAT}> {{outfit=formal, coat=open}}: " in line for line in lines)
    assert any(f"<{PIECE}> {{style=collar}}: " in line for line in lines)
    data = json.loads(report_file.read_text())
    top = [g for g in data["garments"] if g["path"] == TOP]
    assert sorted(g["variants"][0]["variant"] for g in top) == ["casual", "formal"]
    assert top[0]["variants"] == [{"prim": "/Character", "set": "outfit", "variant": "casual"}]
    assert len(data["selections"]) == 10


def test_selected_variants_only(wardrobe, tmp_path, capsys):
    out = tmp_path / "out.usda"
    assert main([wardrobe.root_layer, "-o", str(out), "--variants", "selected"]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if "bound" in line]
    assert len(lines) == 3 and all("{" in line for line in lines)
    bad = {(_key(s)[0][1], g) for s, g, _ in invalid_pairs(wardrobe, str(out))}
    # The casual outfit and the shirt style are bound; formal garments are not, and carry no
    # weights of the casual ones (the binding stayed inside casual).
    stage = Usd.Stage.Open(str(out))
    variants.apply_selection(stage, {("/Character", "outfit"): "formal"})
    assert not stage.GetPrimAtPath(TOP).GetAttribute("primvars:skel:jointIndices").HasAuthoredValue()
    assert ("formal", TOP) in bad and ("casual", TOP) not in bad


def test_combination_bound(wardrobe, tmp_path, capsys):
    before = snapshot(tmp_path)
    with pytest.raises(DiscoveryError, match="more than 4 combinations"):
        transfer_stage(wardrobe.root_layer, max_combinations=4)
    assert main([wardrobe.root_layer, "--max-combinations", "4", "--quiet"]) == 1
    line = capsys.readouterr().err.strip()
    assert line.startswith("usdskintransfer: error: the variant sets holding garments (")
    assert "outfit on </Character>" in line and "--variants selected" in line
    assert snapshot(tmp_path) == before
    assert main([wardrobe.root_layer, "--max-combinations", "0"]) == 2


@MODES
def test_a_failing_variant_writes_nothing(wardrobe, tmp_path, overlay):
    layer = Sdf.Layer.FindOrOpen(wardrobe.root_layer)
    attr = layer.GetAttributeAtPath("/Character{outfit=formal}Outfit{coat=closed}Coat.points")
    points = np.array(attr.default)
    points[3] = np.nan
    attr.default = points.tolist()
    layer.Save()
    before = snapshot(tmp_path)
    out = tmp_path / "out.usda" if overlay else None
    with pytest.raises(MeshError, match=r"^<%s> \{outfit=formal, coat=closed\}: " % COAT) as info:
        transfer_stage(wardrobe.root_layer, out)
    assert snapshot(tmp_path) == before
    failed = [g for g in info.value.report.garments if g.status == "failed"]
    assert len(failed) == len(info.value.report.garments)
    assert all(not Sdf.Layer.FindOrOpen(f).dirty for f in wardrobe.files.values())


def test_second_run_changes_nothing(wardrobe, tmp_path):
    transfer_stage(wardrobe.root_layer)
    before = snapshot(tmp_path)
    report = transfer_stage(wardrobe.root_layer)
    assert {g.status for g in report.garments} == {"skipped"}
    assert len(report.garments) == 10
    assert report.written == []
    assert snapshot(tmp_path) == before


def test_named_garment_in_one_variant_only(wardrobe, tmp_path):
    report = transfer_stage(wardrobe.root_layer, tmp_path / "out.usda", garments=[COAT])
    assert [(g.path, g.variants[-1]["variant"]) for g in report.garments] == [
        (COAT, "closed"), (COAT, "open")]
    with pytest.raises(DiscoveryError, match="does not exist under any variant selection"):
        transfer_stage(wardrobe.root_layer, tmp_path / "out.usda", garments=["/Character/Nope"])


def _sized_shirt_stage(path, sampled=False):
    """A shirt defined outside any variant whose points come from a set ``size`` (as a time
    sample with ``sampled``, as an exported cache brings them)."""
    c = usdbuild.make_character(str(path))
    stage = c.stage
    shirt = c.garments[0]
    group = stage.GetPrimAtPath("/Char/Garments")
    size = group.GetVariantSets().AddVariantSet("size")
    points = np.array(stage.GetPrimAtPath(shirt).GetAttribute("points").Get())
    for name, scale in (("m", 1.0), ("l", 1.05)):
        size.AddVariant(name)
        size.SetVariantSelection(name)
        with size.GetVariantEditContext():
            scaled = points * (scale, 1.0, scale)
            time = Usd.TimeCode(1.0) if sampled else Usd.TimeCode.Default()
            UsdGeom.Mesh(stage.GetPrimAtPath(shirt)).GetPointsAttr().Set(scaled.astype(np.float32), time)
    size.SetVariantSelection("m")
    spec = stage.GetRootLayer().GetPrimAtPath(shirt)
    spec.RemoveProperty(spec.properties["points"])     # else the local opinion wins over both
    stage.GetRootLayer().Save()
    return c


@MODES
@pytest.mark.parametrize("sampled", [False, True], ids=["default", "time-sampled"])
def test_a_set_that_swaps_the_points_of_a_garment_defined_outside_it(tmp_path, overlay, sampled):
    """A LOD-like set: the Mesh is defined once, its points come from each variant."""
    c = _sized_shirt_stage(tmp_path / "char.usda", sampled)
    out = tmp_path / "out.usda" if overlay else None
    report = transfer_stage(tmp_path / "char.usda", out)
    assert [(g.status, g.variants[0]["variant"]) for g in report.garments] == [
        ("bound", "l"), ("bound", "m")]
    layer = Sdf.Layer.FindOrOpen(str(out or tmp_path / "char.usda"))
    for size in ("l", "m"):
        spec = layer.GetPrimAtPath(f"/Char/Garments{{size={size}}}Shirt")
        assert "primvars:skel:jointWeights" in spec.properties
        stage = Usd.Stage.Open(layer)
        variants.apply_selection(stage, {("/Char/Garments", "size"): size})
        found = verification.verify_garments(stage, {c.garments[0]: c.skeleton})
        assert found.ok, found.findings


def test_a_garment_moved_by_a_set_that_does_not_define_it_is_an_error(tmp_path):
    """Its binding has one place but two placements: refused, nothing written."""
    c = usdbuild.make_character(str(tmp_path / "char.usda"))
    stage = c.stage
    place = stage.GetPrimAtPath("/Char/Garments").GetVariantSets().AddVariantSet("place")
    for name, dy in (("high", 0.02), ("low", -0.02)):
        place.AddVariant(name)
        place.SetVariantSelection(name)
        with place.GetVariantEditContext():
            UsdGeom.Xformable(stage.GetPrimAtPath("/Char/Garments")).AddTranslateOp().Set((0, dy, 0))
    stage.GetRootLayer().Save()
    before = snapshot(tmp_path)
    with pytest.raises(AuthoringError, match=r"^<%s>: composes differently under \{place=high\} "
                                             r"and under \{place=low\}.*outside every variant"
                                             % c.garments[0]):
        transfer_stage(tmp_path / "char.usda")
    assert snapshot(tmp_path) == before
    # Bound for the stage's own selection only, it is fine.
    report = transfer_stage(tmp_path / "char.usda", variants="selected")
    assert [g.status for g in report.garments] == ["bound"]


def test_a_body_variant_set_is_left_at_its_selection(tmp_path):
    """Bodies in a set that holds no garment are read as the stage selects them."""
    c = usdbuild.make_character(str(tmp_path / "char.usda"))
    stage = c.stage
    body = stage.GetPrimAtPath("/Char/Body")
    shape = body.GetVariantSets().AddVariantSet("build")
    for name in ("slim", "broad"):
        shape.AddVariant(name)
    shape.SetVariantSelection("broad")
    with shape.GetVariantEditContext():
        stage.GetPrimAtPath(c.bodies[0]).CreateAttribute(
            "userProperties:build", Sdf.ValueTypeNames.String).Set("broad")
    stage.GetRootLayer().Save()
    report = transfer_stage(str(tmp_path / "char.usda"), tmp_path / "out.usda")
    assert report.selections == [[]]
    assert [(g.status, g.variants) for g in report.garments] == [("bound", [])]


@pytest.mark.skipif(shutil.which("usdskintransfer") is None,
                    reason="usdskintransfer script not installed (pip install -e .)")
def test_installed_command_binds_every_variant(wardrobe, tmp_path):
    out = tmp_path / "out.usda"
    run = subprocess.run(["usdskintransfer", wardrobe.root_layer, "-o", str(out)],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    assert f"bound    <{TOP}> {{outfit=formal}}: " in run.stderr
    assert f"bound    <{SCARF}> {{outfit=formal, length=long}}: " in run.stderr
    assert invalid_pairs(wardrobe, str(out)) == []
    run = subprocess.run(["usdskintransfer", wardrobe.root_layer, "--max-combinations", "2"],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 1 and "more than 2 combinations" in run.stderr


def test_pictures_are_named_by_their_selection(wardrobe, tmp_path):
    pytest.importorskip("matplotlib")
    report_dir = tmp_path / "pictures"
    transfer_stage(wardrobe.root_layer, tmp_path / "out.usda", garments=[TOP], report_dir=report_dir)
    assert sorted(p.name for p in report_dir.glob("*.png")) == [
        "Character_Outfit_Top.outfit-casual.png", "Character_Outfit_Top.outfit-formal.png"]


def _asset_in_both_outfits(directory, formal_offset):
    """``piece.usda`` referenced inside both outfits, the formal one moved by ``formal_offset``."""
    variantbuild.write_piece_asset(directory / "piece.usda")
    c = usdbuild.make_character(str(directory / "char.usda"), root="/Character", garments=())
    stage = c.stage
    outfit = stage.GetPrimAtPath("/Character").GetVariantSets().AddVariantSet("outfit")
    for name in ("casual", "formal"):
        outfit.AddVariant(name)
        outfit.SetVariantSelection(name)
        with outfit.GetVariantEditContext():
            UsdGeom.Xform.Define(stage, "/Character/Outfit")
            shirt = stage.DefinePrim("/Character/Outfit/Shirt")
            shirt.GetReferences().AddReference("./piece.usda")
            if name == "formal":
                usdbuild.set_xform(shirt, formal_offset)
    outfit.SetVariantSelection("casual")
    stage.GetRootLayer().Save()
    return c


@pytest.mark.parametrize("moved", [False, True], ids=["same-place", "moved"])
def test_one_asset_variant_used_by_two_outfits(tmp_path, moved):
    c = _asset_in_both_outfits(tmp_path, (0, 0.02, 0) if moved else (0, 0, 0))
    mesh = "/Character/Outfit/Shirt/Mesh"

    def all_valid(stage_file):
        stage = Usd.Stage.Open(str(stage_file))
        for outfit in ("casual", "formal"):
            for style in ("collar", "shirt"):
                variants.apply_selection(stage, {("/Character", "outfit"): outfit,
                                                 ("/Character/Outfit/Shirt", "style"): style})
                if not verification.verify_garments(stage, {mesh: c.skeleton}).ok:
                    return False
        return True

    report = transfer_stage(tmp_path / "char.usda", tmp_path / "out.usda")
    assert len(report.garments) == 4            # 2 outfits x 2 styles, each inside its variants
    assert all_valid(tmp_path / "out.usda")
    if not moved:       # in place, the asset's variant holds one binding good for both uses
        transfer_stage(tmp_path / "char.usda")
        assert all_valid(tmp_path / "char.usda")
        return
    before = snapshot(tmp_path)
    with pytest.raises(AuthoringError, match=r"goes to </Piece\{style=collar\}Mesh> in piece.usda.*-o"):
        transfer_stage(tmp_path / "char.usda")
    assert snapshot(tmp_path) == before
