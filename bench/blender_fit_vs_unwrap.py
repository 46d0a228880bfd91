"""flatfit's whole fit against Blender's own LSCM unwrap of the same mesh, in ONE Blender run.

    blender --background --factory-startup --python bench/blender_fit_vs_unwrap.py -- \
        IN.obj [--max-strain 0.05] [--method multiscale] [--json OUT.json]

Imports IN.obj (wm.obj_import), reads its vertices and triangles out of the Blender mesh and
runs the add-on's core.fit_patch on them (the native module addon/flatfit/_flatfit_native*.so,
built by cmake into that folder; the add-on's folder is put on sys.path the way the batch
scripts do, core never imports bpy). The fit's time is the wall time of fit_patch as the
add-on calls it: validation, the fit and the result's metrics (evaluateResult), not the
drawing of the result into the scene. Then, on the same object, bpy.ops.uv.unwrap with method
'CONFORMAL' (Blender's LSCM, margin 0, no seams), timed around the operator alone, as
bench/blender_unwrap.py does. Prints both times, the ratio fit / unwrap and the fit's stages
and metrics; the LSCM map's strain is that of blender_unwrap.py (best-fit scale).
"""

import json
import os
import sys
import time

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "addon", "flatfit"))
sys.path.insert(0, HERE)
import core  # noqa: E402  (addon/flatfit/core.py, bpy-free)
from blender_unwrap import edge_strain  # noqa: E402


def mesh_arrays(me):
    """(V #V by 3 float64, F #F by 3 int32) of a triangle mesh."""
    V = np.empty(3 * len(me.vertices))
    me.vertices.foreach_get("co", V)
    totals = np.empty(len(me.polygons), dtype=np.int64)
    me.polygons.foreach_get("loop_total", totals)
    if (totals != 3).any():
        raise SystemExit("blender_fit_vs_unwrap: the patch must be a triangle mesh")
    F = np.empty(3 * len(me.polygons), dtype=np.int32)
    me.polygons.foreach_get("vertices", F)
    return V.reshape(-1, 3), F.reshape(-1, 3)


def parse(argv):
    args = {"max_strain": 0.05, "method": "multiscale", "json": None}
    rest = []
    it = iter(argv)
    for a in it:
        if a in ("--max-strain", "--method", "--json"):
            args[a[2:].replace("-", "_")] = next(it)
        else:
            rest.append(a)
    if len(rest) != 1:
        raise SystemExit("usage: blender --background --factory-startup --python "
                         "bench/blender_fit_vs_unwrap.py -- IN.obj [--max-strain 0.05] "
                         "[--method multiscale] [--json OUT.json]")
    args["max_strain"] = float(args["max_strain"])
    return rest[0], args


def main(argv):
    src, args = parse(argv)
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    t0 = time.perf_counter()
    bpy.ops.wm.obj_import(filepath=src)
    import_seconds = time.perf_counter() - t0
    meshes = [o for o in bpy.context.scene.objects if o.type == 'MESH']
    if len(meshes) != 1:
        raise SystemExit(f"blender_fit_vs_unwrap: {src} imported as {len(meshes)} mesh objects, expected 1")
    obj = meshes[0]
    V, F = mesh_arrays(obj.data)
    print(f"blender_fit_vs_unwrap: {src}: {len(F)} faces, {len(V)} vertices, Blender {bpy.app.version_string}, "
          f"import {import_seconds:.2f} s")

    # 1. flatfit, as the add-on calls it.
    t0 = time.perf_counter()
    r = core.fit_patch(V, F, method=args["method"], max_strain=args["max_strain"])
    fit_seconds = time.perf_counter() - t0
    m = r.metrics
    for s in r.stages:
        print(f"  {s['name']:<20} {s['seconds']:8.3f} s  max strain {s['max_strain']:.4f}")
    print(f"flatfit fit ({args['method']}, {100 * args['max_strain']:g} %): {fit_seconds:.2f} s wall "
          f"(native {r.seconds:.2f} s), {len(r.F)} faces, max strain {100 * m['max_strain']:.3f} %, "
          f"E/diagonal {m['shape_error_over_diagonal']:.3g}")

    # 2. Blender's LSCM on the same object.
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    t0 = time.perf_counter()
    bpy.ops.uv.unwrap(method='CONFORMAL', margin=0.0)
    lscm_seconds = time.perf_counter() - t0
    bpy.ops.object.mode_set(mode='OBJECT')
    lscm = edge_strain(obj.data)
    print(f"blender LSCM (uv.unwrap CONFORMAL): {lscm_seconds:.2f} s, max strain "
          f"{100 * lscm['max_strain']:.2f} %, mean {100 * lscm['mean_strain']:.2f} % (best-fit scale)")
    ratio = fit_seconds / lscm_seconds
    print(f"RATIO flatfit fit / Blender LSCM = {fit_seconds:.2f} s / {lscm_seconds:.2f} s = {ratio:.2f}")

    if args["json"]:
        with open(args["json"], "w", encoding="utf-8") as fh:
            json.dump({"input": src, "faces": int(len(F)), "blender": bpy.app.version_string,
                       "method": args["method"], "max_strain_limit": args["max_strain"],
                       "fit_seconds": fit_seconds, "fit_native_seconds": r.seconds,
                       "fit_stages": r.stages, "fit_max_strain": m["max_strain"],
                       "fit_shape_error_over_diagonal": m["shape_error_over_diagonal"],
                       "lscm_seconds": lscm_seconds, "lscm": lscm, "ratio": ratio}, fh, indent=1,
                      default=float)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [])
