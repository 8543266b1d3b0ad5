"""Speed and peak memory of ``transfer_weights`` against the plain reference.

For every size the two variants run ALTERNATELY (ours, plain, ours, plain, ...),
each run in a fresh child process (multiprocessing "spawn") on the same case
saved once to a temporary file, so that

* both see the same machine state (this machine is noisy: compare ratios), and
* the child's peak RSS (``ru_maxrss``) is the peak of that variant alone.

Each child first runs its variant on a tiny case (library start-up; for ours
at sizes that use them, also numba and its cached loops) unless ``--cold`` is given, then times one
call; the warm-up time is printed too.  Peak RSS includes the
interpreter, the libraries and the loaded case, the same for both variants.

Usage::

    python benchmarks/speed.py                      # 10k 50k 200k 1M
    python benchmarks/speed.py --sizes 10k,50k --repeat 5
    python benchmarks/speed.py --sizes 50k,200k,1M --robust-laplacian   # and ours on that package's Laplacian

Targets: >= 3x at 50k, >= 4x at 200k, >= 6x at 1M, 1M under 10 s, peak
memory below the plain method's.
"""

import argparse
import concurrent.futures
import multiprocessing
import os
import resource
import statistics
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.dirname(HERE)]     # synthetic, and the package when not installed
import synthetic  # noqa: E402

VARIANTS = ("ours", "plain")
#: Ours with the ``robust-laplacian`` package's operators in place of our own (``--robust-laplacian``).
ROBUST = "robust"
#: Minimum speed-up per size (None: reported only) and the 1M time limit (s).
TARGET_RATIO = {50_000: 3.0, 200_000: 4.0, 1_000_000: 6.0}
TARGET_SECONDS = {1_000_000: 10.0}
STAGES = ("closest_point", "inner_layers", "laplacian", "factorization", "solve", "smoothing", "influences")
WARMUP_SIZE = 2_000
#: Garment size from which ours loads numba itself (orientation, smoothing);
#: its children load it in the warm-up, the others never load it.
NUMBA_WARM_SIZE = 200_000


def _run(variant, V_body, F_body, W_body, V_garment, F_garment):
    """Run one variant; returns ``(W (n,J) float array, matched (n,) bool, timings dict)``."""
    if variant in ("ours", ROBUST):
        from usd_skin_transfer import transfer_weights
        if variant == ROBUST:
            from _robust_laplacian import use_robust_laplacian
            use_robust_laplacian()
        result = transfer_weights(V_body, F_body, W_body, V_garment, F_garment)
        return result.weights, result.matched, dict(result.timings)
    from usd_skin_transfer.quality.reference import reference_transfer
    W, matched = reference_transfer(V_body, F_body, W_body, V_garment, F_garment)
    return W, matched, {}


def child(variant, case_path, warmup, save_path):
    """Child-process body: optional warm-up, one timed run, peak RSS.

    Returns
    -------
    dict
        ``seconds``, ``peak_mib``, ``timings`` and ``matched`` (packed bits).
    """
    with np.load(case_path) as data:
        case = [data[k] for k in ("V_body", "F_body", "W_body", "V_garment", "F_garment")]
    started = time.perf_counter()
    if warmup:
        small = synthetic.make_case(WARMUP_SIZE, n_body=5_000)
        if variant in ("ours", ROBUST) and len(case[3]) >= NUMBA_WARM_SIZE:
            # Garments this large run compiled loops; loading numba and their cached
            # machine code (compiling it, on the first run after an install) is a
            # once-per-process cost, paid here as a pipeline pays it on its first
            # large garment.
            from usd_skin_transfer.core.native import jit
            with jit.compiled_everywhere():
                _run(variant, *small)
        else:
            _run(variant, *small)
    warmup_seconds = time.perf_counter() - started
    started = time.perf_counter()
    W, matched, timings = _run(variant, *case)
    seconds = time.perf_counter() - started
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    if save_path:
        np.save(save_path, W.astype(np.float32))
    return {"seconds": seconds, "peak_mib": peak_mib, "timings": timings, "warmup_seconds": warmup_seconds,
            "numba": "numba" in sys.modules,
            "matched": np.packbits(matched), "n": len(matched)}


def run_in_child(variant, case_path, warmup, save_path=None):
    """Run :func:`child` in a fresh spawned process and return its dict."""
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        return pool.submit(child, variant, case_path, warmup, save_path).result()


def measure_size(n, repeat, warmup, compare, workdir, variants=VARIANTS):
    """Alternate the variants ``repeat`` times on the case of size ``n``.

    Returns
    -------
    dict
        ``runs`` (variant -> list of child dicts), ``n_vertices``, ``max_diff``,
        ``mask_agreement``.
    """
    case = synthetic.make_case(n)
    case_path = os.path.join(workdir, f"case_{n}.npz")
    np.savez(case_path, **dict(zip(("V_body", "F_body", "W_body", "V_garment", "F_garment"), case)))
    del case
    runs = {v: [] for v in variants}
    saved = {}
    for r in range(repeat):
        for variant in variants:
            save = os.path.join(workdir, f"W_{variant}_{n}.npy") if compare and r == 0 else None
            out = run_in_child(variant, case_path, warmup, save)
            runs[variant].append(out)
            if save:
                saved[variant] = save
            print(f"  {n:>9,d} {variant:6s} run {r + 1}: {out['seconds']:8.2f} s  "
                  f"peak {out['peak_mib']:7.0f} MiB", flush=True)
    robust_diff = None
    masks = [np.unpackbits(runs[v][0]["matched"])[:runs[v][0]["n"]].astype(bool) for v in VARIANTS]
    max_diff = None
    if compare:
        max_diff = float(np.abs(np.load(saved["ours"]) - np.load(saved["plain"])).max())
        if ROBUST in saved:
            robust_diff = float(np.abs(np.load(saved["ours"]) - np.load(saved[ROBUST])).max())
        for path in saved.values():
            os.remove(path)
    os.remove(case_path)
    return {"runs": runs, "n_vertices": runs["ours"][0]["n"], "max_diff": max_diff, "robust_diff": robust_diff,
            "mask_agreement": float((masks[0] == masks[1]).mean())}


def verdict(n, t_ours, t_plain, mem_ours, mem_plain):
    """Pass/fail text of one size against the targets."""
    notes = []
    ratio = t_plain / t_ours
    if n in TARGET_RATIO:
        notes.append(f"{'ok' if ratio >= TARGET_RATIO[n] else 'FAIL'} >={TARGET_RATIO[n]:g}x")
    if n in TARGET_SECONDS:
        notes.append(f"{'ok' if t_ours < TARGET_SECONDS[n] else 'FAIL'} <{TARGET_SECONDS[n]:g}s")
    # A tie is no failure: at 10k both peaks are the child's baseline (imports and the body).
    notes.append(f"{'ok' if mem_ours <= mem_plain else 'FAIL'} mem")
    return ", ".join(notes)


def report(results):
    """Print the summary table and the per-stage times of ours."""
    print("\n| size | garment v | ours s | plain s | ratio | ours peak MiB | plain peak MiB "
          "| matched agree | max |dW| | verdict |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n, res in results.items():
        t = {v: statistics.median(r["seconds"] for r in res["runs"][v]) for v in VARIANTS}
        m = {v: max(r["peak_mib"] for r in res["runs"][v]) for v in VARIANTS}
        diff = "-" if res["max_diff"] is None else f"{res['max_diff']:.2g}"
        print(f"| {n:,d} | {res['n_vertices']:,d} | {t['ours']:.2f} | {t['plain']:.2f} "
              f"| {t['plain'] / t['ours']:.1f}x | {m['ours']:.0f} | {m['plain']:.0f} "
              f"| {100 * res['mask_agreement']:.2f} % | {diff} "
              f"| {verdict(n, t['ours'], t['plain'], m['ours'], m['plain'])} |")
    for n, res in results.items():
        warm = {v: statistics.median(r["warmup_seconds"] for r in res["runs"][v]) for v in VARIANTS}
        numba = "loads numba" if all(r["numba"] for r in res["runs"]["ours"]) else "never loads numba"
        print(f"\n{n:,d}: one-off warm-up in each child, not timed above (imports, a 2k-vertex run): "
              f"ours {warm['ours']:.2f} s, plain {warm['plain']:.2f} s; ours {numba}")
    robust_report(results)
    print("\nStages of ours (median s; result.timings):")
    keys = list(STAGES)
    for res in results.values():
        for r in res["runs"]["ours"]:
            keys += [k for k in r["timings"] if k not in keys and k != "total"]
    print("| size | " + " | ".join(keys) + " | total (timings) |")
    print("|---|" + "---|" * (len(keys) + 1))
    for n, res in results.items():
        cells = []
        for k in keys + ["total"]:
            vals = [r["timings"][k] for r in res["runs"]["ours"] if k in r["timings"]]
            cells.append(f"{statistics.median(vals):.3f}" if vals else "-")
        print(f"| {n:,d} | " + " | ".join(cells) + " |")


def robust_report(results):
    """Ours on our Laplacian against ours on the robust-laplacian package's, where both ran."""
    rows = {n: res for n, res in results.items() if ROBUST in res["runs"]}
    if not rows:
        return
    print("\nOur Laplacian against the robust-laplacian package's (same transfer otherwise):")
    print("| size | ours s | on robust-laplacian s | ratio | Laplacian stage, ours / package s "
          "| peak MiB ours / package | max |dW| |")
    print("|---|---|---|---|---|---|---|")
    for n, res in rows.items():
        t = {v: statistics.median(r["seconds"] for r in res["runs"][v]) for v in ("ours", ROBUST)}
        lap = {v: statistics.median(r["timings"].get("laplacian", 0.0) for r in res["runs"][v])
               for v in ("ours", ROBUST)}
        m = {v: max(r["peak_mib"] for r in res["runs"][v]) for v in ("ours", ROBUST)}
        diff = "-" if res["robust_diff"] is None else f"{res['robust_diff']:.2g}"
        print(f"| {n:,d} | {t['ours']:.2f} | {t[ROBUST]:.2f} | {t[ROBUST] / t['ours']:.2f}x "
              f"| {lap['ours']:.2f} / {lap[ROBUST]:.2f} | {m['ours']:.0f} / {m[ROBUST]:.0f} | {diff} |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="10k,50k,200k,1M",
                        help="comma-separated garment sizes (10k, 50k, 200k, 1M or numbers)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="alternating runs per size below 1M (1M runs --repeat-1m times)")
    parser.add_argument("--repeat-1m", type=int, default=1, help="runs at 1M and above")
    parser.add_argument("--cold", action="store_true", help="no warm-up run in the child")
    parser.add_argument("--robust-laplacian", action="store_true",
                        help="also run ours on the robust-laplacian package's operators (pip install robust-laplacian)")
    parser.add_argument("--no-compare", action="store_true",
                        help="skip the max |W_ours - W_plain| comparison")
    args = parser.parse_args(argv)
    sizes = [synthetic.parse_size(s) for s in args.sizes.split(",") if s.strip()]
    results = {}
    with tempfile.TemporaryDirectory(prefix="skin_speed_") as workdir:
        for n in sizes:
            repeat = args.repeat if n < 1_000_000 else args.repeat_1m
            variants = VARIANTS + ((ROBUST,) if args.robust_laplacian else ())
            results[n] = measure_size(n, repeat, not args.cold, not args.no_compare, workdir, variants)
    report(results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
