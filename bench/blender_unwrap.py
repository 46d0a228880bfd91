"""Blender's own UV unwrap of a patch, as a baseline for flatfit's benchmark (bench/suite.py).

    blender --background --factory-startup --python bench/blender_unwrap.py -- IN.obj OUT.json

Imports IN.obj (wm.obj_import; the y-up -> z-up axis change is a rotation and keeps lengths),
selects everything and runs bpy.ops.uv.unwrap with method 'ANGLE_BASED' and then 'CONFORMAL'
(margin 0, no seams: the patch is one disk). The unwrap returns the UV map scaled into the 0-1
square, so the lengths are first brought to the best-fit true scale: one factor t for the whole
map, the least-squares solution of min_t sum_e (t * l3_e / l2_e - 1)^2 over the edges, i.e.
t = sum a_e / sum a_e^2 with a_e = l3_e / l2_e (the 3D over the UV length). The strain of edge e
is then |l3_e / (l2_e / t) - 1|, flatfit's definition on a map at the best scale. Writes, per
method: seconds of the unwrap operator alone, max and mean edge strain, flipped UV triangles
(against the majority orientation) and the scale used. The 3D mesh is the input P itself, so
its shape error is 0: Blender's unwrap keeps the shape and gives up the strain.
"""

import json
import sys
import time

import bpy
import numpy as np


def edge_strain(me):
    """Max and mean strain over the unique edges, the least-squares scale, flipped triangles."""
    nv = len(me.vertices)
    co = np.empty(3 * nv)
    me.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    nl = len(me.loops)
    lv = np.empty(nl, dtype=np.int64)
    me.loops.foreach_get("vertex_index", lv)
    uv = np.empty(2 * nl)
    me.uv_layers.active.data.foreach_get("uv", uv)
    uv = uv.reshape(-1, 2)
    starts = np.empty(len(me.polygons), dtype=np.int64)
    totals = np.empty(len(me.polygons), dtype=np.int64)
    me.polygons.foreach_get("loop_start", starts)
    me.polygons.foreach_get("loop_total", totals)
    if (totals != 3).any():
        raise SystemExit("blender_unwrap: the patch must be a triangle mesh")
    corners = starts[:, None] + np.arange(3)[None, :]  # loops of each triangle
    a = corners.ravel()
    b = corners[:, [1, 2, 0]].ravel()
    va, vb = lv[a], lv[b]
    key = np.minimum(va, vb) * nv + np.maximum(va, vb)
    _, first = np.unique(key, return_index=True)  # one face-corner pair per edge
    a, b, va, vb = a[first], b[first], va[first], vb[first]
    l3 = np.linalg.norm(co[va] - co[vb], axis=1)
    l2 = np.linalg.norm(uv[a] - uv[b], axis=1)
    ok = l2 > 0
    ratio = l3[ok] / l2[ok]
    t = ratio.sum() / (ratio ** 2).sum()
    strain = np.abs(t * ratio - 1.0)
    collapsed = int((~ok).sum())
    p = uv[corners]
    signed = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
              - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    flipped = int(min((signed > 0).sum(), (signed < 0).sum()))
    return {
        "max_strain": float(strain.max()) if collapsed == 0 else float("inf"),
        "mean_strain": float(strain.mean()),
        "collapsed_edges": collapsed,
        "flipped": flipped,
        "uv_scale": float(1.0 / t),  # one UV unit in scene units after the fit
        "edges": int(len(l3)),
    }


def main(argv):
    if len(argv) != 2:
        raise SystemExit("usage: blender --background --factory-startup --python "
                         "bench/blender_unwrap.py -- IN.obj OUT.json")
    src, out = argv
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    bpy.ops.wm.obj_import(filepath=src)
    meshes = [o for o in bpy.context.scene.objects if o.type == 'MESH']
    if len(meshes) != 1:
        raise SystemExit(f"blender_unwrap: {src} imported as {len(meshes)} mesh objects, expected 1")
    obj = meshes[0]
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    report = {"input": src, "faces": len(obj.data.polygons), "blender": bpy.app.version_string,
              "scale_fit": "least squares over edges: min_t sum (t l3/l2 - 1)^2", "methods": {}}
    for method in ('ANGLE_BASED', 'CONFORMAL'):
        bpy.ops.object.mode_set(mode='EDIT')
        bpy.ops.mesh.select_all(action='SELECT')
        t0 = time.perf_counter()
        bpy.ops.uv.unwrap(method=method, margin=0.0)
        seconds = time.perf_counter() - t0
        bpy.ops.object.mode_set(mode='OBJECT')  # flushes the UVs into the mesh
        entry = edge_strain(obj.data)
        entry["seconds"] = seconds
        report["methods"][method.lower()] = entry
        print(f"blender_unwrap: {method}: {seconds:.3f} s, max strain {100 * entry['max_strain']:.2f} %, "
              f"mean {100 * entry['mean_strain']:.2f} %, flipped {entry['flipped']}")
    with open(out, "w", encoding="utf-8") as fh:
        json.dump(report, fh, indent=1)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [])
