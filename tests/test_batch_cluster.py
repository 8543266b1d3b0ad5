"""``usdskintransfer batch --scheduler`` on an external Dask cluster that loses a worker mid-run."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from distributed import Client

import usdbuild
from test_pipeline import assert_verified

DASK = shutil.which("dask", path=os.path.dirname(sys.executable)) or shutil.which("dask")
pytestmark = pytest.mark.skipif(DASK is None, reason="the dask command is not installed")


def heavy_character(path):
    """The standard body with one 28,800-point robe: a stage that takes a noticeable moment."""
    character = usdbuild.make_character(None, garments=())
    points, counts, indices = usdbuild.tube((0, 0.95, 0), (0, 1.48, 0), 0.17, n_around=240,
                                            n_rings=120)
    usdbuild.add_garment(character.stage, "/Char/Garments/Robe", points, counts, indices,
                         skeleton=character.skeleton)
    character.stage.GetRootLayer().Export(str(path))


def _start(argv, log):
    return subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(process):
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)


@pytest.fixture
def cluster(tmp_path):
    """A ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1 (1 and 2 threads)."""
    scheduler_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "cluster.log", "wb")  # noqa: SIM115 - closed below
    processes = [_start([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                         "--scheduler-file", str(scheduler_file)], log)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        for name, threads in (("a", "1"), ("b", "2")):   # b as started without --nthreads 1
            processes.append(_start([DASK, "worker", "--scheduler-file", str(scheduler_file),
                                     "--nthreads", threads, "--name", name, "--host", "127.0.0.1",
                                     "--no-dashboard"], log))
        client = Client(scheduler_file=str(scheduler_file), timeout=60)
        client.wait_for_workers(2, timeout=60)
        yield client
        client.close()
    finally:
        for process in reversed(processes):
            _stop(process)
        log.close()


def _kill_a_busy_worker(client, batch, timeout=120):
    """SIGKILL the process of a worker while it holds a stage; returns its address."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and batch.poll() is None:
        busy = [address for address, keys in client.processing().items()
                if any(str(k).startswith("stage-") for k in keys)]
        if busy:
            pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(pid, signal.SIGKILL)
            return busy[0]
        time.sleep(0.02)
    return None


def test_external_scheduler_survives_a_killed_worker(tmp_path, cluster):
    stages = []
    for k in range(8):
        (tmp_path / "in" / f"c{k}").mkdir(parents=True)
        stages.append(tmp_path / "in" / f"c{k}" / "char.usda")
        heavy_character(stages[-1])
    report = tmp_path / "report.json"
    script = os.path.join(os.path.dirname(sys.executable), "usdskintransfer")
    command = [script] if os.path.isfile(script) else [sys.executable, "-m", "usd_skin_transfer"]
    address = cluster.scheduler.address
    batch = subprocess.Popen(command + ["batch", str(tmp_path / "in"), "--scheduler", address,
                                        "--output-dir", str(tmp_path / "out"), "--report",
                                        str(report), "--quiet"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = _kill_a_busy_worker(cluster, batch)
    out, err = batch.communicate(timeout=600)
    assert killed is not None, "no worker was seen holding a stage"
    assert batch.returncode == 0, err
    assert "Traceback" not in err
    data = json.loads(report.read_text())
    assert data["counts"] == {"done": 8, "up-to-date": 0, "failed": 0}
    for stage in stages:
        assert_verified(tmp_path / "out" / stage.parent.name / "char.usda", ["/Char/Garments/Robe"],
                        "/Char/Skel")
    cluster.wait_for_workers(2, timeout=60)  # the nanny replaced the killed worker
    assert killed not in cluster.scheduler_info()["workers"]
