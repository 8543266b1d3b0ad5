"""``usdskintransfer batch`` on an embedded Dask cluster: results, failures, resume, limits."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from pxr import Gf, Usd

import usdbuild
from test_pipeline import assert_verified, snapshot
from usd_skin_transfer.batch.limits import StageLimits
from usd_skin_transfer.batch.runner import run_batch
from usd_skin_transfer.batch.stages import StageOptions
from usd_skin_transfer.cli import main

GARMENTS = ("/Char/Garments/Shirt", "/Char/Garments/Coat")
SKELETON = "/Char/Skel"


def characters(root, count):
    """``count`` standard characters, each ``root/cK/char.usda``; returns their paths."""
    paths = []
    for k in range(count):
        folder = root / f"c{k}"
        folder.mkdir(parents=True)
        usdbuild.make_character(str(folder / "char.usda"), garments=("Shirt", "Coat"))
        paths.append(folder / "char.usda")
    return paths


def break_point(path, garment=GARMENTS[1]):
    """Make one point of ``garment`` NaN."""
    stage = Usd.Stage.Open(str(path))
    attr = stage.GetPrimAtPath(garment).GetAttribute("points")
    points = attr.Get()
    points[3] = Gf.Vec3f(float("nan"), 0, 0)
    attr.Set(points)
    stage.Save()


def move_garment(path, garment=GARMENTS[0], offset=0.002):
    """Move ``garment``'s points a little (a changed input)."""
    stage = Usd.Stage.Open(str(path))
    attr = stage.GetPrimAtPath(garment).GetAttribute("points")
    points = np.asarray(attr.Get()) + np.float32(offset)
    attr.Set(points.tolist())
    stage.Save()


def stamps(directory):
    """File -> (mtime_ns, bytes) of every file below ``directory``."""
    out = {}
    for name, data in snapshot(directory).items():
        out[name] = (os.stat(os.path.join(directory, name)).st_mtime_ns, data)
    return out


def report_of(path):
    with open(path, encoding="utf-8") as handle:
        return json.load(handle)


def test_local_cluster_binds_every_stage_into_overlays(tmp_path, capsys):
    stages = characters(tmp_path / "in", 3)
    before = snapshot(tmp_path / "in")
    out, report = tmp_path / "out", tmp_path / "report.json"
    code = main(["batch", str(tmp_path / "in"), "--workers", "2", "--output-dir", str(out),
                 "--report", str(report)])
    assert code == 0
    assert capsys.readouterr().err.strip().endswith("3 stages: 3 done, 0 up to date, 0 failed")
    data = report_of(report)
    assert data["counts"] == {"done": 3, "up-to-date": 0, "failed": 0}
    assert [set(s) for s in data["stages"]] == [{"stage", "status", "garments"}] * 3
    assert [s["stage"] for s in data["stages"]] == [
        os.path.join(str(tmp_path / "in"), f"c{k}", "char.usda") for k in range(3)]
    for stage, path in zip(data["stages"], stages):
        assert [g["status"] for g in stage["garments"]] == ["bound", "bound"]
        assert_verified(out / path.parent.name / "char.usda", GARMENTS, SKELETON)
    assert snapshot(tmp_path / "in") == before


def test_a_failing_stage_is_isolated_and_writes_nothing(tmp_path, capsys):
    stages = characters(tmp_path, 3)
    break_point(stages[1])
    broken = stages[1].read_bytes()
    report = tmp_path / "report.json"
    code = main(["batch", *map(str, stages), "--workers", "2", "--report", str(report), "--quiet"])
    assert code == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.splitlines() == [f"usdskintransfer: error: {stages[1]}: </Char/Garments/Coat>: "
                                "1 of 80 points are NaN or infinite (first: point 3)"]
    data = report_of(report)
    assert data["counts"] == {"done": 2, "up-to-date": 0, "failed": 1}
    failed = data["stages"][1]
    assert failed["status"] == "failed" and failed["error"].startswith("</Char/Garments/Coat>: ")
    assert stages[1].read_bytes() == broken
    for k in (0, 2):
        assert data["stages"][k]["status"] == "done"
        assert_verified(stages[k], GARMENTS, SKELETON)


@pytest.mark.parametrize("overlays", [False, True], ids=["in-place", "output-dir"])
def test_rerun_is_up_to_date_and_only_a_changed_stage_is_recomputed(tmp_path, overlays):
    stages = characters(tmp_path / "in", 3)
    argv = ["batch", str(tmp_path / "in"), "--workers", "2", "--quiet",
            "--report", str(tmp_path / "report.json")]
    if overlays:
        argv += ["--output-dir", str(tmp_path / "out")]
    assert main(argv) == 0
    first = stamps(tmp_path)
    assert main(argv) == 0
    data = report_of(tmp_path / "report.json")
    assert data["counts"] == {"done": 0, "up-to-date": 3, "failed": 0}
    assert {g["freshness"] for s in data["stages"] for g in s["garments"]} == {"up-to-date"}
    assert {k: v for k, v in stamps(tmp_path).items() if k != "report.json"} == \
        {k: v for k, v in first.items() if k != "report.json"}

    move_garment(stages[2])
    changed = stamps(tmp_path)
    assert main(argv) == 0
    data = report_of(tmp_path / "report.json")
    assert [s["status"] for s in data["stages"]] == ["up-to-date", "up-to-date", "done"]
    redone = data["stages"][2]["garments"]
    assert [(g["status"], g["freshness"]) for g in redone] == [("bound", "stale"), ("skipped", "up-to-date")]
    now = stamps(tmp_path)
    rewritten = sorted(k for k in now if k != "report.json" and now[k] != changed.get(k))
    assert rewritten == [os.path.join("out" if overlays else "in", "c2", "char.usda")]
    target = tmp_path / ("out" if overlays else "in") / "c2" / "char.usda"
    assert_verified(target, GARMENTS, SKELETON)


def test_a_stage_over_its_time_limit_is_reported_failed(tmp_path):
    from test_batch_cluster import heavy_character

    stages = []
    for k in range(3):       # long enough that a raise swallowed once is raised again in time
        (tmp_path / f"c{k}").mkdir()
        stages.append(tmp_path / f"c{k}" / "char.usda")
        heavy_character(stages[-1])
    before = snapshot(tmp_path)
    options = StageOptions(limits=StageLimits(seconds=0.001, grace=30), force=True)
    batch = run_batch([str(p) for p in stages], workers=1, options=options)
    assert [(s.status, s.error) for s in batch.stages] == [
        ("failed", "exceeded its time limit of 0.001 s; stopped")] * 3
    assert snapshot(tmp_path) == before
    # One worker ran all three: stopping a stage did not end it.
    assert len({s.where for s in batch.stages}) == 1


def test_installed_command_usage_errors_and_both_front_doors(tmp_path):
    stages = characters(tmp_path, 2)
    script = os.path.join(os.path.dirname(sys.executable), "usdskintransfer")
    command = [script] if os.path.isfile(script) else [sys.executable, "-m", "usd_skin_transfer"]

    def run(*argv):
        env = dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="2s")
        return subprocess.run(command + [str(a) for a in argv], capture_output=True, text=True,
                              timeout=300, env=env)

    for argv in (["batch"], ["batch", tmp_path, "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
                 ["batch", tmp_path, "--memory-limit", "plenty"], ["batch", tmp_path, "--time-limit", "-1"]):
        done = run(*argv)
        assert done.returncode == 2 and "usage:" in done.stderr, (argv, done.stderr)
    single = run(stages[0], "--quiet")
    assert single.returncode == 0 and single.stderr == ""
    done = run("batch", tmp_path, "--workers", "1")
    assert done.returncode == 0, done.stderr
    assert done.stderr.strip().endswith("2 stages: 1 done, 1 up to date, 0 failed")
    unreachable = run("batch", tmp_path, "--scheduler", "tcp://127.0.0.1:9", "--force", "--quiet")
    assert unreachable.returncode == 1 and "Traceback" not in unreachable.stderr
    assert unreachable.stderr.startswith("usdskintransfer: error: cannot reach the Dask scheduler")
    assert main([str(stages[1])]) == 0          # the single-stage front door, in-process


def test_variant_wardrobes_bind_every_selection_and_resume(tmp_path):
    import variantbuild

    for name in ("a", "b"):
        (tmp_path / "in" / name).mkdir(parents=True)
        variantbuild.write_outfit_stage(tmp_path / "in" / name)
    argv = ["batch", str(tmp_path / "in"), "--workers", "2", "--output-dir", str(tmp_path / "out"),
            "--report", str(tmp_path / "report.json"), "--quiet"]
    assert main(argv) == 0
    data = report_of(tmp_path / "report.json")
    assert [s["stage"].rsplit(os.sep, 2)[-2:] for s in data["stages"]] == [["a", "character.usda"],
                                                                          ["b", "character.usda"]]
    assert {g["status"] for s in data["stages"] for g in s["garments"]} == {"bound"}
    assert len(data["stages"][0]["garments"]) == 10          # every garment under every selection
    first = stamps(tmp_path / "out")
    assert main(argv) == 0
    assert report_of(tmp_path / "report.json")["counts"] == {"done": 0, "up-to-date": 2, "failed": 0}
    assert stamps(tmp_path / "out") == first
    assert main(argv + ["--variants", "selected", "--force"]) == 0


class _TrippingCluster:
    """Stands in for a LocalCluster whose close hits Dask's nanny race after the work."""

    def __init__(self, registered_after):
        self.polls, self.registered_after, self.closed = 0, registered_after, 0

    @property
    def scheduler_info(self):
        self.polls += 1
        return {"workers": dict.fromkeys(range(2 if self.polls > self.registered_after else 1))}

    def close(self):
        self.closed += 1
        raise AssertionError("can only join a started process")


def test_the_embedded_cluster_waits_for_restarted_workers_and_a_tripped_close_is_no_failure(caplog):
    from usd_skin_transfer.batch import engine

    cluster = _TrippingCluster(registered_after=3)
    with caplog.at_level("DEBUG", logger=engine.__name__):
        with engine._closed_after(cluster, 2) as inside:
            assert inside is cluster
    assert cluster.polls == 4 and cluster.closed == 1       # waited for the second worker, closed once
    assert "can only join a started process" in caplog.text
    with pytest.raises(KeyError):                            # the block's own error still propagates
        with engine._closed_after(_TrippingCluster(0), 2):
            raise KeyError("from the block")


def test_a_stage_whose_every_worker_dies_is_reported_failed(tmp_path):
    from usd_skin_transfer.batch.engine import engine
    from usd_skin_transfer.batch.stages import find_stages

    spec, = find_stages([str(characters(tmp_path, 1)[0])])
    with engine(1, retries=1) as running:
        future = running.client.submit(os._exit, 1, pure=False)   # the task ends its worker
        outcome = running._outcome(future, spec)
    assert outcome.status == "failed"
    assert outcome.error == ("every worker that ran it died (2 attempts) (killed, out of memory "
                             "or crashed)")
