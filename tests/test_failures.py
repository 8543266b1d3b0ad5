"""Failures leave every file as it was and say what is wrong in one line."""

import os
import stat

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdUtils

import usdbuild
import variantbuild
from test_pipeline import snapshot
from usd_skin_transfer import transfer_stage
from usd_skin_transfer.cli import main
from usd_skin_transfer.errors import InputError, SaveError, SkinTransferError

MODES = pytest.mark.parametrize("overlay", [False, True], ids=["in-place", "overlay"])


def _error_line(capsys, argv):
    """Run the CLI in-process; returns (exit code, the single stderr line)."""
    code = main(argv + ["--quiet"])
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1, lines
    return code, lines[0]


def test_missing_stage(tmp_path, capsys):
    path = str(tmp_path / "nope.usda")
    with pytest.raises(InputError, match="no such file"):
        transfer_stage(path)
    assert _error_line(capsys, [path]) == (1, f"usdskintransfer: error: {path}: no such file")


@pytest.mark.parametrize("name, text", [("junk.usda", "hello\n"), ("notes.txt", "#usda 1.0\n")])
def test_not_usd(tmp_path, capsys, name, text):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(InputError):
        transfer_stage(path)
    code, line = _error_line(capsys, [str(path)])
    assert code == 1 and line.startswith(f"usdskintransfer: error: {path}: not a USD file")
    assert path.read_text() == text


def test_output_directory_not_writable(tmp_path, capsys):
    src = tmp_path / "char.usda"
    usdbuild.make_character(str(src))
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    before = snapshot(tmp_path)
    try:
        with pytest.raises(SaveError, match="not writable"):
            transfer_stage(src, locked / "out.usda")
        code, line = _error_line(capsys, [str(src), "-o", str(locked / "out.usda")])
    finally:
        locked.chmod(0o755)
    assert code == 1
    assert line == f"usdskintransfer: error: {locked / 'out.usda'}: cannot write (directory is not writable)"
    assert snapshot(tmp_path) == before
    with pytest.raises(SaveError, match="does not exist"):
        transfer_stage(src, tmp_path / "missing" / "out.usda")


def _usdz_garment_stage(directory):
    asset = usdbuild.new_stage(str(directory / "vest.usdc"))
    usdbuild.add_mesh(asset, "/Vest", *usdbuild.garment_geometry(2))
    asset.SetDefaultPrim(asset.GetPrimAtPath("/Vest"))
    asset.GetRootLayer().Save()
    assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(directory / "vest.usdc")),
                                         str(directory / "vest.usdz"))
    os.remove(directory / "vest.usdc")
    path = directory / "char.usda"
    c = usdbuild.make_character(str(path), garments=("Shirt",))
    UsdGeom.Xform.Define(c.stage, "/Char/Extra")
    c.stage.DefinePrim("/Char/Extra/Vest").GetReferences().AddReference("./vest.usdz")
    c.stage.GetRootLayer().Save()
    return path, c


@pytest.mark.parametrize("name", ["shot", "pants", "body", "shirt"])
def test_an_output_naming_a_layer_the_stage_reads_is_refused(tmp_path, capsys, name):
    """``-o`` onto the input itself, a sublayer or a referenced asset would overwrite an input."""
    case = usdbuild.write_layer_composition(tmp_path)
    target = case.files[name]
    before = snapshot(tmp_path)
    with pytest.raises(SaveError, match="choose another output"):
        transfer_stage(case.root_layer, target)
    code, line = _error_line(capsys, [case.root_layer, "-o", target])
    assert code == 1 and line.startswith(f"usdskintransfer: error: {target}: ")
    assert snapshot(tmp_path) == before


def test_a_report_goes_into_new_folders_and_an_unwritable_one_fails_first(tmp_path, capsys):
    """The report is written after the layers, so where it cannot go is found before."""
    case = usdbuild.write_layer_composition(tmp_path / "stage")
    report = tmp_path / "reports" / "today" / "r.json"
    assert transfer_stage(case.root_layer, report=report).written
    assert report.is_file()
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    before = snapshot(tmp_path)
    try:
        with pytest.raises(SaveError, match="cannot write the report"):
            transfer_stage(case.root_layer, force=True, report=locked / "new" / "r.json")
        code, line = _error_line(capsys, [case.root_layer, "--force", "--report-dir", str(locked / "pictures")])
    finally:
        locked.chmod(0o755)
    assert code == 1 and "cannot write the report (directory is not writable)" in line
    assert snapshot(tmp_path) == before


@MODES
@pytest.mark.parametrize("missing, site", [("shirt", "</Char/Garments/Shirt>"), ("body", "</>")])
def test_an_asset_that_does_not_resolve_fails_the_run(tmp_path, capsys, overlay, missing, site):
    """A garment's reference or the body's sublayer gone (a typo, a file not synced): USD
    composes without it, and binding the rest would ship the character without it."""
    case = usdbuild.write_layer_composition(tmp_path)
    os.remove(case.files[missing])
    argv = [case.root_layer] + (["-o", str(tmp_path / "out.usda")] if overlay else [])
    before = snapshot(tmp_path)
    code, line = _error_line(capsys, argv)
    assert code == 1 and line.startswith(f"usdskintransfer: error: {site}: composition failed: ")
    assert os.path.basename(case.files[missing]) in line and line.endswith("; nothing was written")
    assert snapshot(tmp_path) == before


def test_one_file_edited_under_two_names_is_refused(tmp_path, capsys):
    """A garment asset referenced as itself and through a link to it: USD opens two layers,
    and one file cannot hold both edits."""
    case = usdbuild.write_layer_composition(tmp_path)
    os.symlink("shirt.usda", tmp_path / "shirt_latest.usda")
    stage = Usd.Stage.Open(case.root_layer)
    second = stage.DefinePrim("/Char/Garments/ShirtB")
    second.GetReferences().AddReference("./shirt_latest.usda")
    usdbuild.set_xform(second, usdbuild.matrix((0, 0.05, 0)))
    stage.GetRootLayer().Save()
    before = snapshot(tmp_path)
    code, line = _error_line(capsys, [case.root_layer])
    assert code == 1 and "are one file under two names" in line and line.endswith("nothing was written")
    assert snapshot(tmp_path) == before


def test_a_report_through_a_dangling_link_is_written_where_it_points(tmp_path, capsys):
    path = tmp_path / "char.usda"
    usdbuild.make_character(str(path))
    os.symlink(tmp_path / "reports" / "today.json", tmp_path / "latest.json")
    transfer_stage(path, tmp_path / "out.usda", report=tmp_path / "latest.json")
    assert (tmp_path / "reports" / "today.json").is_file()
    (tmp_path / "pictures" / "report.json").mkdir(parents=True)  # where --report-dir writes
    before = snapshot(tmp_path)
    code, line = _error_line(capsys, [str(path), "--force", "--report-dir", str(tmp_path / "pictures")])
    assert code == 1 and "cannot write the report (is a directory)" in line
    assert snapshot(tmp_path) == before


def test_a_missing_asset_outside_every_character_is_a_warning(tmp_path, caplog):
    """A set's prop that does not resolve leaves the character whole: it is bound."""
    path = tmp_path / "shot.usda"
    c = usdbuild.make_character(str(path))
    c.stage.DefinePrim("/Set/Lamp").GetReferences().AddReference("./props/lamp_missing.usda")
    c.stage.GetRootLayer().Save()
    with caplog.at_level("WARNING", logger="usd_skin_transfer"):
        report = transfer_stage(path, tmp_path / "out.usda")
    assert [g.status for g in report.garments] == ["bound"]
    assert "</Set/Lamp>: composition failed: " in caplog.text


def test_an_asset_only_a_variant_composes_fails_the_run_naming_the_variant(tmp_path):
    case = variantbuild.write_outfit_stage(tmp_path)
    os.remove(case.files["scarf"])  # the formal outfit's payload
    before = snapshot(tmp_path)
    with pytest.raises(InputError, match=r"Scarf>.*composition failed") as failed:
        transfer_stage(case.root_layer, tmp_path / "out.usda")
    assert "outfit=formal" in str(failed.value)
    assert snapshot(tmp_path) == before


@MODES
def test_read_only_filesystem(tmp_path, capsys, monkeypatch, overlay):
    src = tmp_path / "char.usda"
    usdbuild.make_character(str(src))
    before = snapshot(tmp_path)
    real_statvfs = os.statvfs

    def mounted_read_only(path):  # what a read-only mount reports, without needing one
        result = real_statvfs(path)
        return os.statvfs_result((*result[:8], result.f_flag | os.ST_RDONLY, *result[9:]))

    monkeypatch.setattr(os, "statvfs", mounted_read_only)
    argv = [str(src)] + (["-o", str(tmp_path / "out.usda")] if overlay else [])
    code, line = _error_line(capsys, argv)
    assert code == 1 and "read-only filesystem" in line
    assert (str(tmp_path / "out.usda") if overlay else "char.usda") in line  # it names the file
    assert snapshot(tmp_path) == before


@MODES
def test_garment_inside_usdz(tmp_path, capsys, overlay):
    path, c = _usdz_garment_stage(tmp_path)
    before = snapshot(tmp_path)
    out = tmp_path / "out.usda"
    if overlay:
        report = transfer_stage(path, out)
        assert {g.status for g in report.garments} == {"bound"}
        return
    with pytest.raises(SaveError) as info:
        transfer_stage(path)
    message = str(info.value)
    assert message.startswith("</Char/Extra/Vest>: cannot save layer ")
    assert "vest.usdz" in message and "usdz package" in message
    assert snapshot(tmp_path) == before
    assert _error_line(capsys, [str(path)]) == (1, f"usdskintransfer: error: {message}")
    assert snapshot(tmp_path) == before


@MODES
def test_read_only_layer(tmp_path, capsys, overlay):
    case = usdbuild.write_layer_composition(tmp_path)
    pants = case.files["pants"]
    os.chmod(pants, 0o444)
    before = snapshot(tmp_path)
    if overlay:
        transfer_stage(case.root_layer, tmp_path / "out.usda")
        assert snapshot(tmp_path)["pants_sub.usda"] == before["pants_sub.usda"]
        return
    with pytest.raises(SaveError) as info:
        transfer_stage(case.root_layer)
    message = str(info.value)
    assert message.startswith("</Char/Garments/Pants>: cannot save layer ")
    assert "pants_sub.usda" in message and "read-only file" in message
    assert snapshot(tmp_path) == before
    code, line = _error_line(capsys, [case.root_layer])
    assert (code, line) == (1, f"usdskintransfer: error: {message}")
    assert snapshot(tmp_path) == before
    assert stat.S_IMODE(os.stat(pants).st_mode) == 0o444


def _with_bad_garment(directory):
    path = directory / "char.usda"
    c = usdbuild.make_character(str(path), garments=("Shirt", "Coat"))
    points, counts, indices = usdbuild.garment_geometry(3)
    points[5] = np.nan
    usdbuild.add_garment(c.stage, "/Char/Garments/Bad", points, counts, indices)
    c.stage.GetRootLayer().Save()
    return path


@MODES
def test_one_bad_garment_saves_nothing(tmp_path, capsys, overlay):
    path = _with_bad_garment(tmp_path)
    before = snapshot(tmp_path)
    out = ["-o", str(tmp_path / "out.usda")] if overlay else []
    with pytest.raises(SkinTransferError, match="^</Char/Garments/Bad>: ") as info:
        transfer_stage(path, tmp_path / "out.usda" if overlay else None,
                       report=tmp_path / "r.json")
    statuses = {g.path: g.status for g in info.value.report.garments}
    assert statuses == {"/Char/Garments/Shirt": "failed", "/Char/Garments/Coat": "failed",
                        "/Char/Garments/Bad": "failed"}
    os.remove(tmp_path / "r.json")
    assert snapshot(tmp_path) == before
    code, line = _error_line(capsys, [str(path)] + out)
    assert code == 1 and line == f"usdskintransfer: error: {info.value}"
    assert snapshot(tmp_path) == before
    # The in-process registry holds no leftover edits either.
    assert not Usd.Stage.Open(str(path)).GetRootLayer().dirty


@MODES
def test_shadowed_binding(tmp_path, capsys, overlay):
    case = usdbuild.write_layer_composition(tmp_path)
    shot = Sdf.Layer.FindOrOpen(case.root_layer)
    over = Sdf.CreatePrimInLayer(shot, "/Char/Garments/Pants")
    over.SetInfo("apiSchemas", Sdf.TokenListOp.CreateExplicit(["MaterialBindingAPI"]))
    shot.Save()
    before = snapshot(tmp_path)
    if overlay:
        transfer_stage(case.root_layer, tmp_path / "out.usda")
        return
    with pytest.raises(SkinTransferError, match=r"^</Char/Garments/Pants>: SkelBindingAPI removed.*-o"):
        transfer_stage(case.root_layer)
    assert snapshot(tmp_path) == before
    assert _error_line(capsys, [case.root_layer])[0] == 1
    assert snapshot(tmp_path) == before


def test_on_existing_error(tmp_path, capsys):
    path = tmp_path / "char.usda"
    usdbuild.make_character(str(path))
    transfer_stage(path)
    before = snapshot(tmp_path)
    code, line = _error_line(capsys, [str(path), "--on-existing", "error"])
    assert code == 1 and line.startswith("usdskintransfer: error: </Char/Garments/Shirt>: is already bound")
    assert snapshot(tmp_path) == before


def test_layer_without_permission_to_save(tmp_path):
    case = usdbuild.write_layer_composition(tmp_path)
    # The registry shares open layers, so the pipeline sees this flag.
    shirt = Sdf.Layer.FindOrOpen(case.files["shirt"])
    shirt.SetPermissionToSave(False)
    before = snapshot(tmp_path)
    with pytest.raises(SaveError, match=r"^</Char/Garments/Shirt>: cannot save layer .*shirt\.usda: "
                                        r"permission to save is off"):
        transfer_stage(case.root_layer)
    assert snapshot(tmp_path) == before
    assert not shirt.dirty


def _instanced_garment(path):
    """A character whose only garment lies inside an instance (an instance proxy)."""
    stage = usdbuild.make_character(garments=()).stage
    instance = usdbuild.add_instanced_garment(stage)
    assert stage.GetPrimAtPath("/Char/Garments/Inst/Belt").IsInstanceProxy()
    stage.GetRootLayer().Export(str(path))
    return instance


@MODES
def test_garment_inside_an_instance(tmp_path, capsys, overlay):
    src = tmp_path / "char.usda"
    _instanced_garment(src)
    before = snapshot(tmp_path)
    output = tmp_path / "out.usda"
    with pytest.raises(SkinTransferError, match="inside the instance </Char/Garments/Inst>"):
        transfer_stage(src, output if overlay else None)
    code, line = _error_line(capsys, [str(src)] + (["-o", str(output)] if overlay else []))
    assert code == 1 and line.startswith("usdskintransfer: error: </Char/Garments/Inst/Belt>: is inside")
    assert snapshot(tmp_path) == before


def test_garment_inside_an_excluded_instance_is_left_alone(tmp_path):
    src = tmp_path / "char.usda"
    instance = _instanced_garment(src)
    stage = Usd.Stage.Open(str(src))
    stage.GetPrimAtPath(instance.GetPath()).CreateAttribute("skinTransfer:exclude", Sdf.ValueTypeNames.Bool).Set(True)
    stage.Save()
    report = transfer_stage(src, tmp_path / "out.usda")
    assert [(g.path, g.status) for g in report.garments] == [("/Char/Garments/Inst/Belt", "excluded")]


def _shirt_with_inpainted_points(path):
    """The sample character with every third shirt point marked to be inpainted, saved to ``path``."""
    stage = usdbuild.make_character().stage
    shirt = UsdGeom.Mesh(stage.GetPrimAtPath("/Char/Garments/Shirt"))
    n = len(shirt.GetPointsAttr().Get())
    mask = UsdGeom.PrimvarsAPI(shirt).CreatePrimvar("skinTransfer:inpaintMask", Sdf.ValueTypeNames.FloatArray,
                                                    UsdGeom.Tokens.vertex)
    mask.Set([1.0 if i % 3 == 0 else 0.0 for i in range(n)])
    stage.GetRootLayer().Export(str(path))


def test_singular_inpainting_system_is_a_clear_error_naming_the_prim(tmp_path, capsys, monkeypatch):
    from usd_skin_transfer.core import cholesky
    from usd_skin_transfer.errors import MeshError

    def singular(A, solver="auto"):
        raise ArithmeticError("matrix is not positive definite")

    src = tmp_path / "char.usda"
    _shirt_with_inpainted_points(src)
    before = snapshot(tmp_path)
    monkeypatch.setattr(cholesky, "factorize", singular)
    with pytest.raises(MeshError, match="^</Char/Garments/Shirt>: the inpainting system of .* cannot be solved"):
        transfer_stage(src)
    code, line = _error_line(capsys, [str(src)])
    assert code == 1 and "</Char/Garments/Shirt>: the inpainting system" in line
    assert snapshot(tmp_path) == before



def test_a_region_factored_with_the_spring_is_a_warning_naming_the_prim(tmp_path, capsys, monkeypatch, caplog):
    from usd_skin_transfer.core import cholesky

    factorize, calls = cholesky.factorize, []

    def first_fails(A, solver="auto"):  # as a fan of needles makes CHOLMOD meet a negative pivot
        calls.append(A.shape)
        if len(calls) == 1:
            raise ArithmeticError("matrix is not positive definite")
        return factorize(A, solver)

    src = tmp_path / "char.usda"
    _shirt_with_inpainted_points(src)
    monkeypatch.setattr(cholesky, "factorize", first_fails)
    with caplog.at_level("WARNING", logger="usd_skin_transfer"):
        report = transfer_stage(src, tmp_path / "out.usda")
    assert [g.status for g in report.garments if g.path == "/Char/Garments/Shirt"] == ["bound"]
    spring = [r.getMessage() for r in caplog.records if "could not be factored" in r.getMessage()]
    assert len(spring) == 1 and spring[0].startswith("</Char/Garments/Shirt>: a region of ")
    calls.clear()
    assert main([str(src), "-o", str(tmp_path / "out2.usda")]) == 0
    assert "usdskintransfer: WARNING: </Char/Garments/Shirt>: a region of " in capsys.readouterr().err


def test_garments_transferred_in_threads_each_name_their_own(caplog):
    import threading

    from usd_skin_transfer.core import inpainting
    from usd_skin_transfer.usd.garment_logging import naming_garment

    both_inside = threading.Barrier(2)

    def transfer(path):
        with naming_garment(path):
            both_inside.wait()
            inpainting.log.warning("a warning about %s", path.rsplit("/", 1)[-1])

    with caplog.at_level("WARNING", logger="usd_skin_transfer"):
        threads = [threading.Thread(target=transfer, args=(p,)) for p in ("/A/Shirt", "/B/Hat")]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        inpainting.log.warning("outside any garment")
    assert sorted(r.getMessage() for r in caplog.records) == [
        "</A/Shirt>: a warning about Shirt", "</B/Hat>: a warning about Hat", "outside any garment"]


def test_core_modules_not_imported_yet_name_the_garment_too():
    import logging
    from pathlib import Path

    import usd_skin_transfer
    from usd_skin_transfer.usd.garment_logging import naming_garment

    core = Path(usd_skin_transfer.__file__).parent / "core"
    modules = {".".join(("usd_skin_transfer",) + p.relative_to(core.parent).with_suffix("").parts)
               for p in core.rglob("*.py") if p.name != "__init__.py"}
    with naming_garment("/A/Shirt"):
        for name in modules:  # what a module imported later gets from logging.getLogger(__name__)
            assert any(type(f).__name__ == "_NamingFilter" for f in logging.getLogger(name).filters), name
