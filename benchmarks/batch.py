"""Throughput of ``usdskintransfer batch --workers 2`` against a loop of single-stage runs.

Generates two sets of stages, each character in a folder of its own:

* small: ``--small`` characters (default 24), each the sample character's body
  (8,914 vertices, 22 joints) with two of its garments (the loose top and the
  skirt, 5,256 points), every character scaled differently so no two bodies
  share a surface;
* large: ``--large`` characters (default 6), each a synthetic 50k-vertex,
  50-joint body (``synthetic.make_case``) with one garment of ``--large-size``
  vertices (default 200k, past the size where the compiled loops and numba load).

Then, side by side in this one run, alternating ``--repeat`` times on fresh
output folders (every run writes one overlay per stage with ``-o`` /
``--output-dir``, so the inputs never change):

* loop:  ``usdskintransfer STAGE -o OUT --quiet`` once per stage;
* batch: ``usdskintransfer batch FOLDER --workers 2 --output-dir OUT --quiet``;
* rerun: the same batch again, everything up to date.

It prints the medians and the ratios (target: loop / batch >= 3 on the small
set, on 2 cores), the load average next to every number, then what a stage
costs inside a warm worker (the transfer itself, and the overhead left: USD
reading, discovery, authoring, verification, saving), the scheduler's
per-task overhead (no-op tasks on the same kind of cluster), the cluster's
start-up, and from those a table of the expected wall time of 10k stages on
1, 8 and 64 workers.

    python benchmarks/batch.py [--small 24] [--large 6] [--large-size 200k] [--repeat 2]
"""

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "sample_stages"))
sys.path.insert(0, str(HERE.parent))

import make_sample_stages as sample  # noqa: E402

import synthetic  # noqa: E402
from stage_overhead import write_stage  # noqa: E402

#: The installed command next to this interpreter, else the module.
_SCRIPT = Path(sys.executable).with_name("usdskintransfer")
COMMAND = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "usd_skin_transfer"]
#: Stage counts of the table on paper.
TABLE_STAGES = 10_000
TABLE_WORKERS = (1, 8, 64)


def load():
    """The 1-minute load average, as text."""
    return f"load {os.getloadavg()[0]:.2f}"


# --------------------------------------------------------------------------- stages


def write_small(folder, count):
    """``count`` sample-body characters with two garments, each scaled by 1 + 0.01 k."""
    from pxr import UsdSkel

    character = sample.build_character()
    paths = []
    for k in range(count):
        scale = 1.0 + 0.01 * k
        directory = Path(folder) / f"small{k:02d}"
        directory.mkdir(parents=True)
        stage = sample._new_stage(directory / "character.usda", default_prim=sample.ROOT[1:])
        UsdSkel.Root.Define(stage, sample.ROOT)
        sample.define_skeleton(stage, character.skeleton)
        body = sample.Mesh(character.body.points * scale, character.body.counts,
                           character.body.indices)
        prim = sample.define_mesh(stage, sample.BODY, body, (0.8, 0.6, 0.5))
        sample.bind_to_skeleton(prim, character.joint_indices, character.joint_weights)
        stage.DefinePrim(sample.GARMENTS, "Xform")
        for name in ("LooseTop", "Skirt"):
            mesh = character.garments[name]
            sample.define_mesh(stage, f"{sample.GARMENTS}/{name}",
                               sample.Mesh(mesh.points * scale, mesh.counts, mesh.indices),
                               (0.3, 0.3, 0.7))
        stage.GetRootLayer().Save()
        paths.append(directory / "character.usda")
    return paths


def write_large(folder, count, size):
    """``count`` synthetic characters: a 50k body and one garment of ``size`` vertices."""
    paths = []
    for k in range(count):
        directory = Path(folder) / f"large{k:02d}"
        directory.mkdir(parents=True)
        V_body, F_body, W_body, V_garment, F_garment = synthetic.make_case(size, seed=k)
        path = directory / "character.usdc"
        write_stage(path, V_body, F_body, W_body, V_garment, F_garment)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------- timed runs


def _run(argv):
    start = time.perf_counter()
    done = subprocess.run(COMMAND + [str(a) for a in argv], capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, argv))} failed ({done.returncode}):\n{done.stderr}")
    return seconds


def loop(stages, out):
    """A loop of single-stage runs, one overlay each; returns the wall time."""
    start = time.perf_counter()
    for k, stage in enumerate(stages):
        target = Path(out) / f"{k:02d}"
        target.mkdir(parents=True)
        _run([stage, "-o", target / stage.name, "--quiet"])
    return time.perf_counter() - start


def batch(folder, out, workers):
    """One ``usdskintransfer batch`` over ``folder``; returns the wall time."""
    return _run(["batch", folder, "--workers", workers, "--output-dir", out, "--quiet"])


def compare(name, folder, stages, workers, repeat, scratch):
    """Alternate loop / batch / rerun ``repeat`` times; returns the medians."""
    times = {"loop": [], "batch": [], "rerun": []}
    for r in range(repeat):
        times["loop"].append((loop(stages, scratch / f"{name}-loop{r}"), load()))
        out = scratch / f"{name}-batch{r}"
        times["batch"].append((batch(folder, out, workers), load()))
        times["rerun"].append((batch(folder, out, workers), load()))
        for key in times:
            print(f"  {name} run {r + 1}: {key:5s} {times[key][-1][0]:7.2f} s  ({times[key][-1][1]})",
                  flush=True)
    medians = {k: statistics.median(t for t, _ in v) for k, v in times.items()}
    print(f"{name}: {len(stages)} stages, median of {repeat}: loop {medians['loop']:.2f} s, "
          f"batch {medians['batch']:.2f} s, rerun {medians['rerun']:.2f} s;  "
          f"loop / batch = {medians['loop'] / medians['batch']:.2f}x, "
          f"rerun / batch = {medians['rerun'] / medians['batch']:.2f}  ({load()})", flush=True)
    return medians


# --------------------------------------------------------------------------- inside the workers


def _noop(i):
    return i


def scheduler_overhead(workers, tasks=2000):
    """(cluster start-up s, per-task ms with no-op tasks, close s) on an embedded cluster."""
    from usd_skin_transfer.batch.engine import engine

    start = time.perf_counter()
    with engine(workers) as running:
        started = time.perf_counter() - start
        client = running.client
        client.gather(client.map(_noop, range(50), pure=False))  # warm the comms
        t = time.perf_counter()
        client.gather(client.map(_noop, range(tasks), pure=False))
        per_task = (time.perf_counter() - t) / tasks
        t = time.perf_counter()
    closed = time.perf_counter() - t
    return started, per_task * 1000, closed


def stage_costs(folder, scratch):
    """Median per-stage seconds inside a warm worker, one stage at a time (the machine's
    cores all its own, as each worker of a cluster has): (whole stage, transfer, the rest)."""
    from usd_skin_transfer.batch.runner import run_batch

    result = run_batch([str(folder)], output_dir=str(scratch), workers=1)
    whole, transfer = [], []
    for stage in result.stages:
        whole.append(stage.seconds)
        transfer.append(sum(g["timings"].get("total", 0.0) for g in stage.garments))
    rest = [w - t for w, t in zip(whole, transfer)]
    return statistics.median(whole), statistics.median(transfer), statistics.median(rest)


def table(startup, per_task_ms, costs, client_fixed):
    """Expected wall time of TABLE_STAGES stages per worker count, on paper."""
    lines = ["| stages of this kind | " + " | ".join(f"{w} worker{'s' * (w > 1)}" for w in TABLE_WORKERS)
             + " |", "|---|" + "---|" * len(TABLE_WORKERS)]
    for name, (whole, _, _) in costs.items():
        cells = []
        for w in TABLE_WORKERS:
            # Workers run stages side by side; the scheduler hands out tasks one at a time.
            work = max(TABLE_STAGES * whole / w, TABLE_STAGES * per_task_ms / 1000)
            cells.append(_duration(client_fixed + startup + work))
        lines.append(f"| {name} ({whole * 1000:.0f} ms per stage in a worker) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _duration(seconds):
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--small", type=int, default=24)
    parser.add_argument("--large", type=int, default=6)
    parser.add_argument("--large-size", default="200k")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    scratch = Path(tempfile.mkdtemp(prefix="batch-bench-"))
    try:
        small_dir, large_dir = scratch / "small", scratch / "large"
        print(f"writing {args.small} small and {args.large} large stages ({load()})", flush=True)
        small = write_small(small_dir, args.small)
        large = write_large(large_dir, args.large, synthetic.parse_size(args.large_size))
        medians = {"small": compare("small", small_dir, small, args.workers, args.repeat, scratch)}
        if large:
            medians["large"] = compare("large", large_dir, large, args.workers, args.repeat, scratch)
        startup, per_task, closed = scheduler_overhead(args.workers)
        print(f"embedded cluster of {args.workers}: start-up {startup:.2f} s, close {closed:.2f} s, "
              f"scheduler per-task overhead {per_task:.2f} ms (no-op tasks)  ({load()})", flush=True)
        costs = {"small": stage_costs(small_dir, scratch / "costs-small")}
        if large:
            costs["large"] = stage_costs(large_dir, scratch / "costs-large")
        for name, (whole, transfer, rest) in costs.items():
            n = len(small if name == "small" else large)
            loop_each = medians[name]["loop"] / n
            print(f"{name}: a stage in a warm worker (one at a time) {whole * 1000:.0f} ms = transfer "
                  f"{transfer * 1000:.0f} ms + overhead left {rest * 1000:.0f} ms (USD I/O, discovery, "
                  f"authoring, verification, save); a single-stage run costs {loop_each * 1000:.0f} ms, "
                  f"so {loop_each * 1000 - whole * 1000:.0f} ms of it is start-up  ({load()})", flush=True)
        # What the client pays whatever the cluster: interpreter, imports, a look at the stages
        # (the small rerun's time, an upper bound).
        client_fixed = medians["small"]["rerun"]
        print(f"client's own cost (the small rerun): {client_fixed:.2f} s")
        print(f"\nexpected wall time of {TABLE_STAGES} stages, one core per worker (start-up "
              f"{startup:.1f} s, {per_task:.2f} ms per task in the scheduler, client "
              f"{client_fixed:.1f} s; {load()}):")
        print(table(startup + closed, per_task, costs, client_fixed))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
