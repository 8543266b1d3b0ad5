"""Digests in each binding's provenance: what a rerun recomputes, skips, and says (one stage)."""

import dataclasses
import json
import os

import numpy as np
import pytest
from pxr import Usd

import usdbuild
from test_batch import move_garment, stamps
from test_pipeline import assert_verified
from usd_skin_transfer import TransferSettings, transfer_stage
from usd_skin_transfer.cli import main
from usd_skin_transfer.usd import bind_pose, discovery, meshdata, pipeline, provenance
from usd_skin_transfer.usd.schema_definition import CUSTOM_DATA_KEY

SHIRT, COAT = "/Char/Garments/Shirt", "/Char/Garments/Coat"


@pytest.fixture
def char(tmp_path):
    path = tmp_path / "char.usda"
    usdbuild.make_character(str(path), garments=("Shirt", "Coat"))
    return path


def _lines(capsys):
    return [line.removeprefix("usdskintransfer: ") for line in capsys.readouterr().err.splitlines()]


def test_a_rerun_in_place_is_up_to_date_touches_nothing_and_says_so(char, capsys):
    assert main([str(char), "--quiet"]) == 0
    before = stamps(char.parent)
    stage = Usd.Stage.Open(str(char))
    recorded = stage.GetPrimAtPath(SHIRT).GetCustomDataByKey(CUSTOM_DATA_KEY)
    assert len(recorded[provenance.DIGEST_KEY]) == 32
    report = char.parent / "r.json"
    assert main([str(char), "--report", str(report)]) == 0
    assert _lines(capsys) == [f"skipped  <{p}>: already bound and up to date (its usd_skin_transfer "
                              "digest matches its inputs)" for p in (SHIRT, COAT)]
    garments = json.loads(report.read_text())["garments"]
    assert [(g["status"], g["freshness"]) for g in garments] == [("skipped", "up-to-date")] * 2
    assert garments[0]["digest"] == recorded[provenance.DIGEST_KEY]
    assert {k: v for k, v in stamps(char.parent).items() if k != "r.json"} == before


def test_a_changed_garment_or_setting_makes_it_stale(char, capsys):
    transfer_stage(char)
    move_garment(char, SHIRT)
    assert main([str(char)]) == 0
    lines = _lines(capsys)
    assert lines[0].startswith(f"bound    <{SHIRT}>: ") and lines[0].endswith(
        "(was stale (its inputs changed since it was bound): recomputed)")
    assert lines[1].startswith(f"skipped  <{COAT}>: already bound and up to date")
    report = transfer_stage(char, cli_overrides={"max_angle": 40.0})
    assert [(g.status, g.freshness) for g in report.garments] == [("bound", "stale")] * 2
    assert_verified(char, (SHIRT, COAT), "/Char/Skel")
    forced = transfer_stage(char, cli_overrides={"max_angle": 40.0}, force=True)
    assert [(g.status, g.freshness) for g in forced.garments] == [("bound", "forced")] * 2


def test_a_binding_without_our_digest_is_stale_and_one_by_another_tool_is_skipped(char):
    transfer_stage(char)
    stage = Usd.Stage.Open(str(char))
    shirt = stage.GetPrimAtPath(SHIRT)
    older = dict(shirt.GetCustomDataByKey(CUSTOM_DATA_KEY))
    older.pop(provenance.DIGEST_KEY)                     # bound by a version before digests
    shirt.SetCustomDataByKey(CUSTOM_DATA_KEY, older)
    coat = stage.GetPrimAtPath(COAT)
    coat.ClearCustomDataByKey(CUSTOM_DATA_KEY)           # bound by another tool: its own binding,
    coat.ApplyAPI("SkinTransferAPI")                     # marked a garment by the artist
    stage.Save()
    coat_bytes = char.read_bytes()
    report = transfer_stage(char)
    assert [(g.status, g.freshness) for g in report.garments] == [("bound", "stale"),
                                                                   ("skipped", "foreign")]
    assert report.garments[1].reason == "already bound by another tool (no usd_skin_transfer provenance)"
    again = Usd.Stage.Open(str(char))
    assert again.GetPrimAtPath(COAT).GetCustomDataByKey(CUSTOM_DATA_KEY) is None
    assert coat_bytes != char.read_bytes()               # the shirt was rewritten
    overwritten = transfer_stage(char, on_existing="overwrite")
    assert [g.freshness for g in overwritten.garments] == ["forced", "overwrite"]


def test_an_overlay_rerun_carries_the_bindings_over_and_leaves_the_file_alone(char, tmp_path):
    out = tmp_path / "out.usda"
    transfer_stage(char, out)
    first = stamps(tmp_path)
    report = transfer_stage(char, out)
    assert report.written == [] and {g.freshness for g in report.garments} == {"up-to-date"}
    assert stamps(tmp_path) == first
    assert pipeline.pending(char, out)[1] == []
    move_garment(char, COAT)
    assert pipeline.pending(char, out)[1] == [(COAT, "stale")]
    report = transfer_stage(char, out)
    assert [g.freshness for g in report.garments] == ["up-to-date", "stale"]
    assert report.written == [os.path.abspath(out)]
    assert_verified(out, (SHIRT, COAT), "/Char/Skel")


def test_the_digest_covers_every_input_of_the_result(char):
    stage = Usd.Stage.Open(str(char))
    plan = discovery.discover(stage)[0]
    skeleton = bind_pose.read_skeleton(stage, plan.skeleton)
    body = meshdata.read_body(stage, plan, skeleton)
    garment = meshdata.read_garment(stage, SHIRT, skeleton)
    settings = TransferSettings()

    def digest(skeleton=skeleton, body=body, garment=garment, settings=settings, mask=None,
               skeleton_path=plan.skeleton):
        return provenance.garment_digest(provenance.body_digest(skeleton, body), garment, settings,
                                         mask, skeleton=skeleton_path)

    base = digest()
    assert base == digest()
    weights = body.weights.copy()
    weights.data[0] += 1e-6
    changed = {
        "body weights": digest(body=dataclasses.replace(body, weights=weights)),
        "joints": digest(skeleton=dataclasses.replace(skeleton, joints=skeleton.joints[::-1])),
        "body points": digest(body=dataclasses.replace(body, points=body.points * 1.001)),
        "garment points": digest(garment=dataclasses.replace(garment, points_local=garment.points_local + 1e-4)),
        "placement": digest(garment=dataclasses.replace(garment, points=garment.points + [0, 1e-3, 0])),
        "topology": digest(garment=dataclasses.replace(garment, triangles=garment.triangles[::-1])),
        "settings": digest(settings=settings.replace(max_angle=31.0)),
        "inpaint mask": digest(mask=np.zeros(len(garment.points), bool)),
        "skeleton": digest(skeleton_path="/Char/OtherSkel"),
    }
    assert all(d != base for d in changed.values()), changed
    assert len(set(changed.values())) == len(changed)
    # The whole character elsewhere in the namespace (a second use of its asset, its
    # transforms composed with other rounding): the same binding.
    moved = dataclasses.replace(garment, path="/World/B" + garment.path,
                                points=garment.points * (1 + 1e-15), geom_bind=garment.geom_bind * (1 + 1e-15))
    assert digest(garment=moved, skeleton_path="/World/B" + plan.skeleton) == base


def test_the_digest_covers_the_tool_version(char, monkeypatch):
    transfer_stage(char)
    monkeypatch.setattr(provenance, "__version__", "99.0")
    report = transfer_stage(char)
    assert [g.freshness for g in report.garments] == ["stale", "stale"]
