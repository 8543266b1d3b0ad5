"""Per-stage limits in a worker thread, and the worker's body-surface cache (no cluster)."""

import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import usdbuild
from usd_skin_transfer.batch.limits import StageLimitExceeded, StageLimits, limited
from usd_skin_transfer.batch.stages import StageOptions, find_stages
from usd_skin_transfer.batch.worker import run_stage
from usd_skin_transfer.core.surface_cache import SURFACES, SurfaceCache
from usd_skin_transfer.usd import saving


def _spin(seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def test_a_stage_past_its_time_limit_is_stopped_and_one_within_it_is_not():
    reasons = []
    start = time.monotonic()
    with pytest.raises(StageLimitExceeded):
        with limited(StageLimits(seconds=0.2), reasons.append):
            _spin(10)
    assert time.monotonic() - start < 2
    assert reasons == ["exceeded its time limit of 0.2 s"]
    watch = limited(StageLimits(seconds=5))
    with watch:
        _spin(0.1)
    assert watch.reason is None
    _spin(0.3)                                  # nothing pending once the block is over


def test_a_stage_past_its_memory_limit_is_stopped():
    import psutil

    limit = psutil.Process().memory_info().rss + 200 * 2**20
    held = []
    with pytest.raises(StageLimitExceeded):
        with limited(StageLimits(memory=limit)):
            for _ in range(200):
                held.append(np.ones(2**20 // 8 * 8))    # 8 MiB each, touched
                time.sleep(0.01)
    assert sum(a.nbytes for a in held) < 1000 * 2**20


def test_a_stage_stuck_in_one_long_call_ends_its_process_after_the_grace():
    code = ("import time\n"
            "from usd_skin_transfer.batch.limits import StageLimits, limited\n"
            "with limited(StageLimits(seconds=0.2, grace=0.5)):\n"
            "    time.sleep(30)\n")      # one C call: no Python instruction to stop at
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert done.returncode != 0 and time.monotonic() - start < 15


def test_a_thread_replacing_files_is_never_cut_off():
    entered, inside = threading.Event(), []
    start = time.monotonic()
    with pytest.raises(StageLimitExceeded):
        with limited(StageLimits(seconds=0.1)):
            with saving._save_section():
                entered.set()
                _spin(0.5)                       # past the limit, but saving
                inside.append(time.monotonic() - start)
            _spin(5)
    assert inside and inside[0] >= 0.5
    assert not saving.in_save_section(threading.get_ident())


def test_the_surface_cache_keeps_one_surface_per_body():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.]])
    F = np.array([[0, 1, 2], [1, 3, 2]])
    W = np.eye(4)[:, :2] + 0.5
    cache = SurfaceCache(2)
    first = cache.surface(V, F, W)
    assert cache.surface(V.copy(), F.copy(), W.copy()) is first
    assert cache.surface(V * 2, F, W) is not first
    cache.surface(V * 3, F, W)
    assert cache.surface(V, F, W) is not first and len(cache) == 2       # least recently used went
    cache.resize(0)
    assert len(cache) == 0 and cache.surface(V, F, W) is not cache.surface(V, F, W)


def test_stages_on_one_body_build_its_search_tree_once_per_worker(tmp_path, monkeypatch):
    for k in range(3):
        usdbuild.make_character(str(tmp_path / f"c{k}" / "char.usda"), garments=("Shirt",))
    monkeypatch.setattr(SURFACES, "max_entries", 8)
    monkeypatch.setattr(SURFACES, "hits", 0)
    monkeypatch.setattr(SURFACES, "misses", 0)
    SURFACES.clear()
    built = []
    from usd_skin_transfer.core import matching

    original = matching.BodySurface.igl_tree

    def counting(surface):
        if surface._tree is None:
            built.append(surface)
        return original(surface)

    monkeypatch.setattr(matching.BodySurface, "igl_tree", counting)
    outcomes = [run_stage(spec, StageOptions()) for spec in find_stages([str(tmp_path)])]
    assert [o.status for o in outcomes] == ["done"] * 3
    assert len(built) == 1 and (SURFACES.misses, SURFACES.hits) == (1, 2)
    SURFACES.clear()


def test_a_layer_written_by_several_stages_is_reported(caplog):
    from usd_skin_transfer.batch import outcomes, runner

    batch = outcomes.BatchReport([
        outcomes.StageOutcome("a.usda", "done", written=["/w/shirt.usda", "/w/a.usda"]),
        outcomes.StageOutcome("b.usda", "done", written=["/w/shirt.usda"]),
        outcomes.StageOutcome("c.usda", "up-to-date")])
    with caplog.at_level("WARNING", logger="usd_skin_transfer"):
        runner._warn_shared_writes(batch)
    assert [r.getMessage().split(":")[0] for r in caplog.records] == [
        "/w/shirt.usda was written by 2 stages (a.usda, b.usda)"]
