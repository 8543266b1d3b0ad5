"""The ``usdskintransfer`` command: in-process ``main`` and the installed script."""

import json
import os
import shutil
import subprocess
import sys

import pytest
from pxr import Sdf, Usd, UsdSkel

import usdbuild
from test_pipeline import assert_verified, snapshot
from usd_skin_transfer import __version__
from usd_skin_transfer.cli import main

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture
def char(tmp_path):
    path = tmp_path / "char.usda"
    c = usdbuild.make_character(str(path), garments=("Shirt", "Coat"))
    return path, c


def test_overlay_and_summary_lines(char, tmp_path, capsys):
    path, c = char
    out = tmp_path / "out.usda"
    assert main([str(path), "-o", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2
    assert err[0].startswith("usdskintransfer: bound    </Char/Garments/Shirt>: 80 points")
    assert_verified(out, c.garments, c.skeleton)


def test_in_place_quiet_then_skip(char, capsys):
    path, c = char
    assert main([str(path), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert_verified(path, c.garments, c.skeleton)
    before = path.read_bytes()
    assert main([str(path)]) == 0
    assert "skipped  </Char/Garments/Shirt>: already bound" in capsys.readouterr().err
    assert path.read_bytes() == before


def test_overwrite_alias_settings_flags_and_report(char, tmp_path, capsys):
    path, c = char
    main([str(path), "--quiet"])
    report = tmp_path / "r.json"
    argv = [str(path), "--overwrite", "--garment", c.garments[1], "--report", str(report),
            "--report-dir", str(tmp_path / "rd"), "--max-influences", "3", "--max-angle", "45",
            "--no-allow-flipped-normals", "--no-inner-layers", "--smooth-steps", "2", "--prune", "hard",
            "--island-policy", "auto", "--solver", "scipy", "--dirichlet-weight", "0.01",
            "--smooth-strength", "0.3", "--max-distance-ratio", "0.1", "--quiet"]
    assert main(argv) == 0
    data = json.loads(report.read_text())
    assert [g["path"] for g in data["garments"]] == [c.garments[1]]
    g = data["garments"][0]
    assert g["status"] == "bound" and g["influences"] == 3
    assert g["settings"]["solver"] == "scipy" and g["sources"]["max_angle"] == "cli"
    assert g["settings"]["inner_layers"] is False and g["sources"]["inner_layers"] == "cli"
    assert g["inner_layer"] == 0
    assert json.loads((tmp_path / "rd" / "report.json").read_text()) == data


def test_the_relaxation_flag_binds_a_valid_garment(char, tmp_path):
    path, c = char
    out = tmp_path / "relaxed.usda"
    report = tmp_path / "r.json"
    assert main([str(path), "-o", str(out), "--relax-reach", "1", "--relax-contact-reach", "0.1",
                 "--report", str(report), "--quiet"]) == 0
    assert_verified(out, c.garments, c.skeleton)
    g = json.loads(report.read_text())["garments"][0]
    assert g["settings"]["relax_reach"] == 1.0 and g["sources"]["relax_reach"] == "cli"


def test_dry_run_writes_nothing(char, tmp_path):
    path, _ = char
    before = snapshot(tmp_path)
    assert main([str(path), "-o", str(tmp_path / "o.usda"), "--dry-run", "--quiet"]) == 0
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("argv", [["--bogus"], ["--max-angle", "400"], ["--on-existing", "maybe"],
                                  ["--smooth-steps", "x"], []])
def test_usage_errors_exit_2(char, argv, capsys):
    path, _ = char
    args = ([str(path)] if argv else []) + argv
    assert main(args) == 2
    assert "usage:" in capsys.readouterr().err


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"usdskintransfer {__version__}"


def test_apply_api_then_transfer_uses_prim_value(char, tmp_path, capsys):
    path, c = char
    shirt = c.garments[0]
    assert main(["apply-api", str(path), shirt, "--set", "maxAngle=45", "--quiet"]) == 0
    assert Usd.Stage.Open(str(path)).GetPrimAtPath(shirt).GetAttribute(
        "skinTransfer:maxAngle").Get() == pytest.approx(45)
    report = tmp_path / "r.json"
    assert main([str(path), "-o", str(tmp_path / "o.usda"), "--report", str(report),
                 "--max-angle", "20", "--quiet"]) == 0
    by_path = {g["path"]: g for g in json.loads(report.read_text())["garments"]}
    assert by_path[shirt]["settings"]["max_angle"] == pytest.approx(45)
    assert by_path[shirt]["sources"]["max_angle"] == "prim"
    assert by_path[c.garments[1]]["sources"]["max_angle"] == "cli"


def test_apply_api_errors(char, capsys):
    path, _ = char
    assert main(["apply-api", str(path), "/Char/Nope", "--quiet"]) == 1
    assert capsys.readouterr().err.startswith("usdskintransfer: error: ")
    assert main(["apply-api", str(path), "/Char/Garments/Shirt", "--set", "oops"]) == 2


def test_exclude_is_reported_and_exit_0(char, tmp_path, capsys):
    path, c = char
    assert main(["apply-api", str(path), c.garments[0], "--set", "exclude=true", "--quiet"]) == 0
    assert main([str(path)]) == 0
    err = capsys.readouterr().err
    assert "excluded </Char/Garments/Shirt>" in err
    stage = Usd.Stage.Open(str(path))
    assert not stage.GetPrimAtPath(c.garments[0]).HasAPI(UsdSkel.BindingAPI)


def test_debug_shows_traceback(tmp_path, capsys):
    missing = str(tmp_path / "missing.usda")
    assert main([missing, "--debug"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and err.rstrip().endswith(f"usdskintransfer: error: {missing}: no such file")


class _Tty:
    """A stderr stand-in that claims to be a terminal."""

    def __init__(self):
        self.text = ""

    def isatty(self):
        return True

    def write(self, text):
        self.text += text

    def flush(self):
        pass


def test_progress_only_on_tty(char, monkeypatch):
    path, _ = char
    tty = _Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    assert main([str(path), "--dry-run"]) == 0
    assert "[1/2] /Char/Garments/Shirt" in tty.text and "[2/2]" in tty.text
    for stage in ("closest point", "smoothing", "influences"):  # this shirt matches everywhere
        assert f"[1/2] /Char/Garments/Shirt: {stage}" in tty.text
    tty.text = ""
    assert main([str(path), "--dry-run", "--quiet"]) == 0
    assert tty.text == ""


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = REPO + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_python_dash_m(char, tmp_path):
    path, c = char
    out = tmp_path / "out.usda"
    run = subprocess.run([sys.executable, "-m", "usd_skin_transfer", str(path), "-o", str(out)],
                         capture_output=True, text=True, env=_env(), check=False)
    assert run.returncode == 0, run.stderr
    assert "bound    </Char/Garments/Coat>" in run.stderr
    assert_verified(out, c.garments, c.skeleton)


@pytest.mark.skipif(shutil.which("usdskintransfer") is None,
                    reason="usdskintransfer script not installed (pip install -e .)")
def test_installed_command(char, tmp_path):
    path, c = char
    missing = tmp_path / "missing.usda"
    run = subprocess.run(["usdskintransfer", str(missing)], capture_output=True, text=True,
                         check=False)
    assert run.returncode == 1
    assert run.stderr == f"usdskintransfer: error: {missing}: no such file\n"
    run = subprocess.run(["usdskintransfer", str(path), "--quiet"], capture_output=True,
                         text=True, check=False)
    assert run.returncode == 0 and run.stderr == ""
    # The fixture's stage keeps the layer open in this process: reread what the command wrote.
    Sdf.Layer.Find(str(path)).Reload(force=True)
    assert_verified(path, c.garments, c.skeleton)


def test_summary_line_shows_the_total_time_once_and_inner_layers():
    from usd_skin_transfer.quality.report import GarmentReport, summary_line

    g = GarmentReport("/Char/Garments/Dress", "bound", points=10, matched=6, inpainted=4,
                      inner_layer=3, influences=4, timings={"closest_point": 0.1, "solve": 0.05, "total": 0.25})
    line = summary_line(g)
    assert line.endswith("K=4, 0.25s") and "6 matched (3 as inner layers), 4 inpainted" in line
    plain = GarmentReport("/Char/Garments/Shirt", "bound", points=10, matched=10, timings={"solve": 0.5})
    assert "as inner layers" not in summary_line(plain) and summary_line(plain).endswith("0.50s")


def test_every_transfer_setting_has_a_flag_and_a_bad_value_is_a_usage_error(capsys):
    import dataclasses

    from usd_skin_transfer import TransferSettings
    from usd_skin_transfer.cli import _SETTING_FLAGS

    flagged = sorted(field for _, field, _ in _SETTING_FLAGS)
    assert flagged == sorted(f.name for f in dataclasses.fields(TransferSettings))
    assert main(["stage.usda", "--pull-reach", "0.5"]) == 2
    assert "pull_reach" in capsys.readouterr().err
