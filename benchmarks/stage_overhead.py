"""What USD reading and writing add to the array pipeline.

Builds a stage from a synthetic case (``synthetic.make_case``: a 50k-vertex body
with 50 joints bound by UsdSkel, and one garment of N vertices), then runs, side
by side and alternating in one process:

* arrays: ``transfer_weights`` on the same arrays the stage holds;
* stage:  ``transfer_stage(stage, output=overlay)``: discovery, reading, the same
  transfer, authoring, UsdSkel/UsdValidation verification and the atomic save.

Prints both medians and the overhead ratio (target: stage ≤ 1.2 × arrays), and
what USD alone takes to open the input and save the overlay, so the rest (our
discovery, reading, authoring, verification) shows on its own.

    python benchmarks/stage_overhead.py --sizes 50k,200k --repeat 3 --formats usdc usda
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt  # noqa: E402

import synthetic  # noqa: E402
from usd_skin_transfer import transfer_stage, transfer_weights  # noqa: E402


def _mesh(stage, path, V, F):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(V.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(F), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(F.astype(np.int32).ravel()))
    return mesh


def write_stage(path, V_body, F_body, W_body, V_garment, F_garment):
    """A SkelRoot with a flat 50-joint skeleton, the bound body and one unbound garment."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdSkel.Root.Define(stage, "/Char")
    stage.SetDefaultPrim(root.GetPrim())
    joints = [f"j{k}" for k in range(W_body.shape[1])]
    skel = UsdSkel.Skeleton.Define(stage, "/Char/Skel")
    skel.CreateJointsAttr(joints)
    bind = np.tile(np.eye(4), (len(joints), 1, 1))
    bind[:, 3, :3] = synthetic.make_joints(len(joints))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray.FromNumpy(bind))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray.FromNumpy(bind))
    body = _mesh(stage, "/Char/Body", V_body, F_body)
    K = int((W_body > 0).sum(axis=1).max())
    order = np.argsort(-W_body, axis=1)[:, :K]
    weights = np.take_along_axis(W_body, order, axis=1)
    api = UsdSkel.BindingAPI.Apply(body.GetPrim())
    api.CreateSkeletonRel().SetTargets([skel.GetPath()])
    api.CreateJointIndicesPrimvar(False, K).Set(Vt.IntArray.FromNumpy(order.astype(np.int32).ravel()))
    api.CreateJointWeightsPrimvar(False, K).Set(Vt.FloatArray.FromNumpy(weights.astype(np.float32).ravel()))
    api.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    UsdGeom.Xform.Define(stage, "/Char/Garments")
    _mesh(stage, "/Char/Garments/Garment", V_garment, F_garment)
    stage.GetRootLayer().Save()
    # What the stage holds is float32: time the arrays path on exactly that.
    return (V_body.astype(np.float32).astype(float), W_body, V_garment.astype(np.float32).astype(float))


def run(size, repeat, directory, fmt):
    V_body, F_body, W_body, V_garment, F_garment = synthetic.make_case(size)
    path = Path(directory) / f"case{size}.{fmt}"
    Vb, Wb, Vg = write_stage(path, V_body, F_body, W_body, V_garment, F_garment)
    transfer_weights(Vb, F_body, Wb, Vg, F_garment)  # warm-up: numba load, caches
    arrays, stage = [], []
    for k in range(repeat):
        t = time.perf_counter()
        transfer_weights(Vb, F_body, Wb, Vg, F_garment)
        arrays.append(time.perf_counter() - t)
        out = Path(directory) / f"out{size}_{k}.{fmt}"
        t = time.perf_counter()
        transfer_stage(path, out)
        stage.append(time.perf_counter() - t)
    a, s = statistics.median(arrays), statistics.median(stage)
    opened, written = usd_own_costs(path, out, repeat)
    verdict = "ok" if s <= 1.2 * a else "FAIL (> 1.2x)"
    ours = (s - a - opened - written) / a
    print(f"{fmt}  {len(V_garment):>9d}  arrays {a:7.2f} s  stage {s:7.2f} s  stage/arrays {s / a:5.2f}  {verdict}"
          f"   USD's own: open {opened:.2f} s, save {written:.2f} s; the rest {ours:+.0%} of arrays", flush=True)


def usd_own_costs(path, overlay, repeat):
    """Medians of USD alone opening the input stage and saving the overlay layer (s)."""
    opened, written = [], []
    for k in range(repeat):
        t = time.perf_counter()
        stage = Usd.Stage.Open(str(path))
        opened.append(time.perf_counter() - t)
        del stage
        layer = Sdf.Layer.OpenAsAnonymous(str(overlay))
        copy = overlay.with_name(f"copy{k}{overlay.suffix}")
        t = time.perf_counter()
        layer.Export(str(copy))
        written.append(time.perf_counter() - t)
    return statistics.median(opened), statistics.median(written)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="50k,200k",
                        help="comma-separated garment sizes (as benchmarks/speed.py)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--formats", nargs="*", default=["usdc", "usda"], choices=["usdc", "usda"])
    args = parser.parse_args(argv)
    print("file   garment v  median of arrays-only and whole-stage runs (body 50k vertices, 50 joints)")
    with tempfile.TemporaryDirectory() as directory:
        sizes = [synthetic.parse_size(s) for s in args.sizes.split(",") if s.strip()]
        for fmt in args.formats:
            for size in sizes:
                run(size, args.repeat, directory, fmt)
    return 0


if __name__ == "__main__":
    sys.exit(main())
