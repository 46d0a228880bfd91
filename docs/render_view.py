"""One picture of a patch or a flatfit result for the docs (headless Workbench), used by
docs/make_pictures.sh:

    blender --background --factory-startup --python-exit-code 1 --python docs/render_view.py -- \
        MODE OUT.png --patch P.obj [--result R.obj] [--max-strain 0.05] [--caption TEXT]

MODE:
  input       the patch P, plain grey;
  fl          R (the FL-mesh baseline) coloured by its distance to P (fit error);
  fit_strain  R (the flatfit result M) coloured by strain, blue 0 -> red at --max-strain;
  fit_error   R coloured by its distance to P, blue 0 -> red at R's largest distance;
  pattern     R's flat pattern D at true scale, coloured by strain.
Every 3D view of one patch uses the same camera direction (against P's mean normal, OBJ y up), so
the pictures of one sample can be compared side by side. Per-vertex strain (max over the vertex's
edges) and distance to P come from the native metrics (addon/flatfit/core.result_metrics), the
colour map from addon/flatfit/display.py; the scene helpers are scripts/render.py's.
"""

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "addon"))
sys.path.insert(0, os.path.join(ROOT, "scripts"))

import render as R  # noqa: E402  (scripts/render.py)


def to_blender(V):
    """OBJ y-up -> Blender z-up."""
    return np.column_stack([V[:, 0], -V[:, 2], V[:, 1]])


def draw(args):
    import bpy

    from flatfit import core, display, mesh_io

    PV, PF = R.read_patch_obj(args.patch)
    Pb = to_blender(PV)
    frame = R.view_frame(Pb, PF)
    centre = Pb.mean(axis=0)

    def view(Vb):  # into the camera frame: x right, z up, facing -Y
        s = (Vb - centre) @ frame.T
        return np.column_stack([s[:, 0], -s[:, 2], s[:, 1]])

    diag = float(np.linalg.norm(PV.max(axis=0) - PV.min(axis=0)))
    bar = None  # (limit for the colour map, label of its red end)
    if args.mode == "input":
        V, F = view(Pb), PF
        rgba = np.tile(np.array([0.75, 0.75, 0.72, 1.0], dtype=np.float32), (len(V), 1))
        caption = f"input P: {len(PF)} triangles"
    else:
        if not args.result:
            raise SystemExit("render_view: this mode needs --result R.obj")
        RV, RU, RF = R.read_result_obj(args.result)
        m = core.result_metrics(PV, PF, RV, RU, RF)
        strain = np.asarray(m["vertex_principal_strain"], dtype=np.float64)
        dist = np.asarray(m["vertex_distance"], dtype=np.float64)
        figures = (f"max strain {100 * m['max_principal_strain']:.2f} % in triangles, "
                   f"mean {100 * m['mean_principal_strain']:.2f} %, "
                   f"E/diagonal {m['shape_error_over_diagonal']:.2g}")
        F = RF
        if args.mode in ("fl", "fit_error"):
            V = view(to_blender(RV))
            scale = float(dist.max())
            if scale > 1e-9 * diag:
                rgba = display.strain_colors(np.clip(dist, 0, scale), scale)
                bar = (scale, f"{100 * scale / diag:.2g} % of diag")
            else:  # M lies on P (a developable patch): all blue, the bar says so
                scale = 1e-9 * diag
                rgba = display.strain_colors(np.zeros(len(dist)), scale)
                bar = (scale, "1e-7 % of diag")
            what = "FL-mesh baseline" if args.mode == "fl" else "flatfit result"
            caption = f"{what}, coloured by distance to P\n{figures}"
        elif args.mode == "fit_strain":
            V = view(to_blender(RV))
            rgba = display.strain_colors(strain, args.max_strain)
            bar = (args.max_strain, f"{100 * args.max_strain:.3g} %")
            caption = f"flatfit result, coloured by strain\n{figures}"
        else:  # pattern: D turned to best match M's outline as seen by the camera
            M = view(to_blender(RV))
            rot = R.best_rotation_2d(RU, M[:, [0, 2]])
            Ud = (RU - RU.mean(axis=0)) @ rot.T
            V = np.column_stack([Ud[:, 0], np.zeros(len(Ud)), Ud[:, 1]])
            rgba = display.strain_colors(strain, args.max_strain)
            bar = (args.max_strain, f"{100 * args.max_strain:.3g} %")
            caption = f"flat pattern D (true scale), coloured by strain\n{figures}"
    if args.caption:
        caption = args.caption

    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    R.colored_object(bpy, mesh_io, "view", V, F, rgba)
    lo, hi = V.min(axis=0), V.max(axis=0)
    height = hi[2] - lo[2]
    size = max(hi[0] - lo[0], height) / 30
    R.text_object(bpy, mesh_io, caption, ((lo[0] + hi[0]) / 2, lo[1] - 0.1 * size, hi[2] + (2.2 if "\n" in caption else 0.9) * size), size)
    if bar is not None:
        limit, label = bar
        bx, bw = hi[0] + 0.6 * size, 0.6 * size
        R._colour_bar(bpy, mesh_io, display, limit, x=bx, z0=lo[2], z1=hi[2], width=bw)
        for text, z in (("0", lo[2]), (label, hi[2] - 0.7 * size)):
            R.text_object(bpy, mesh_io, text, (bx + bw + 0.3 * size, lo[1] - 0.1 * size, z),
                          0.8 * size, align='LEFT')

    bpy.context.view_layer.update()
    lo, hi = R._world_bounds(bpy)
    margin = 0.6 * size
    lo, hi = lo - margin, hi + margin
    scene = bpy.context.scene
    cam_data = bpy.data.cameras.new("camera")
    cam_data.type = 'ORTHO'
    cam_data.ortho_scale = max(hi[0] - lo[0], (hi[2] - lo[2]) * args.width / args.height)
    depth = hi[1] - lo[1] + (hi[2] - lo[2]) + 1.0
    cam = bpy.data.objects.new("camera", cam_data)
    cam.location = ((lo[0] + hi[0]) / 2, lo[1] - 10 * depth, (lo[2] + hi[2]) / 2)
    cam.rotation_euler = (np.pi / 2, 0.0, 0.0)
    cam_data.clip_end = 40 * depth + 100.0
    scene.collection.objects.link(cam)
    scene.camera = cam
    R.render_workbench(bpy, args.width, args.height, args.out)
    print(f"render_view: {args.mode}: wrote {args.out} ({caption})")


def parse(argv):
    p = argparse.ArgumentParser(prog="render_view.py", description=__doc__.split("\n\n")[0])
    p.add_argument("mode", choices=["input", "fl", "fit_strain", "fit_error", "pattern"])
    p.add_argument("out")
    p.add_argument("--patch", required=True)
    p.add_argument("--result")
    p.add_argument("--max-strain", type=float, default=0.05)
    p.add_argument("--caption")
    p.add_argument("--width", type=int, default=1000)
    p.add_argument("--height", type=int, default=800)
    return p.parse_args(argv)


if __name__ == "__main__":
    draw(parse(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []))
