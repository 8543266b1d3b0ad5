"""Which files a batch takes as stages, and where their outputs and reports go (no cluster)."""

import os

import usdbuild
from usd_skin_transfer.batch.stages import find_stages
from usd_skin_transfer.usd.stage_files import composed_files


def test_a_folder_means_its_root_layers_not_their_parts(tmp_path):
    case = usdbuild.write_layer_composition(tmp_path / "shot")
    usdbuild.make_character(str(tmp_path / "other" / "char.usda"))
    (tmp_path / "other" / ".char.tmp1234.usda").write_text("#usda 1.0\n")   # hidden: skipped
    (tmp_path / "notes.txt").write_text("not a stage")
    found = find_stages([str(tmp_path)])
    assert [s.path for s in found] == [str(tmp_path / "other" / "char.usda"), case.root_layer]
    assert [s.given for s in found] == [os.path.join(str(tmp_path), "other", "char.usda"),
                                        os.path.join(str(tmp_path), "shot", "shot.usda")]
    assert composed_files(case.root_layer) == {case.files[k] for k in
                                               ("body", "pants", "shirt", "hat", "jacket")}


def test_files_named_are_stages_once_in_the_order_given(tmp_path):
    case = usdbuild.write_layer_composition(tmp_path)
    given = [case.files["shirt"], case.root_layer, os.path.join(str(tmp_path), ".", "shot.usda")]
    found = find_stages(given)
    assert [s.path for s in found] == [case.files["shirt"], case.root_layer]
    assert [s.given for s in found] == given[:2]
    missing = find_stages([str(tmp_path / "nope.usda")])
    assert [s.path for s in missing] == [str(tmp_path / "nope.usda")]


def test_outputs_and_reports_mirror_the_common_folder(tmp_path):
    for name in ("a", "b/c"):
        usdbuild.make_character(str(tmp_path / "in" / name / "char.usda"))
    out, review = tmp_path / "in" / "out", tmp_path / "review"
    found = find_stages([str(tmp_path / "in" / "a" / "char.usda"), str(tmp_path / "in" / "b")],
                        output_dir=str(out), report_dir=str(review))
    assert [s.relative for s in found] == ["a/char.usda", "b/c/char.usda"]
    assert [s.output for s in found] == [str(out / "a" / "char.usda"), str(out / "b" / "c" / "char.usda")]
    assert [s.report_dir for s in found] == [str(review / "a" / "char_usda"),
                                            str(review / "b" / "c" / "char_usda")]
    # The output folder inside the input folder is never taken for stages on a rerun.
    usdbuild.make_character(str(out / "a" / "char.usda"))
    again = find_stages([str(tmp_path / "in")], output_dir=str(out))
    assert [s.relative for s in again] == ["a/char.usda", "b/c/char.usda"]
    single = find_stages([str(tmp_path / "in" / "a" / "char.usda")], output_dir=str(out))
    assert single[0].output == str(out / "char.usda")


def test_a_link_and_its_target_are_one_stage_and_a_package_gets_a_crate_overlay(tmp_path):
    usdbuild.make_character(str(tmp_path / "hero_v003.usda"))
    os.symlink("hero_v003.usda", tmp_path / "hero_latest.usda")
    found = find_stages([str(tmp_path / "hero_latest.usda"), str(tmp_path)])
    assert [s.path for s in found] == [str(tmp_path / "hero_latest.usda")]
    (tmp_path / "char.usdz").write_bytes(b"")  # named: a package is a stage
    package = find_stages([str(tmp_path / "char.usdz")], output_dir=str(tmp_path / "bound"))
    assert package[0].output == str(tmp_path / "bound" / "char.usdc")
