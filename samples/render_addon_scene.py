"""Renders the add-on at work: a sample cut in two by a seam, fitted (Fit Flattenable, several
patches), beside its pattern object, both coloured by strain. Workbench, front view: the sample
stands upright as Blender's OBJ importer puts a Y-up OBJ (x, -z, y), so its pattern pieces come
out upright too, and the pattern object (which lies in the XY plane) is stood up beside it for
the picture.

    blender --background --factory-startup --python-exit-code 1 \
        --python samples/render_addon_scene.py -- OUT.png [--sample garment_tshirt_front_diffavatar.obj] \
        [--max-strain 0.05] [--width 1600] [--height 900]

The seam is the shortest edge path (boundary edges avoided) between the boundary vertices at the
top and the bottom of the sample nearest its vertical centre line. This is what a designer does
by hand: mark a seam (Edge > Mark Seam), press Fit Flattenable with Create Pattern Object on.
"""

import argparse
import heapq
import os
import sys

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)


def parse(argv):
    p = argparse.ArgumentParser(prog="render_addon_scene.py")
    p.add_argument("out")
    p.add_argument("--sample", default="garment_tshirt_front_diffavatar.obj")
    p.add_argument("--max-strain", type=float, default=0.05)
    p.add_argument("--width", type=int, default=1600)
    p.add_argument("--height", type=int, default=900)
    return p.parse_args(argv)


def seam_path(V, edges, boundary):
    """Vertex path of the seam: Dijkstra over edge lengths, boundary edges 20 times dearer."""
    bverts = np.flatnonzero(boundary)
    cx = np.median(V[:, 0])
    near = bverts[np.argsort(np.abs(V[bverts, 0] - cx))[:max(3, len(bverts) // 12)]]
    start, goal = near[np.argmax(V[near, 1])], near[np.argmin(V[near, 1])]
    nbrs = [[] for _ in range(len(V))]
    for a, b in edges:
        w = np.linalg.norm(V[a] - V[b]) * (20.0 if boundary[a] and boundary[b] else 1.0)
        nbrs[a].append((b, w))
        nbrs[b].append((a, w))
    dist, prev, heap = {start: 0.0}, {}, [(0.0, start)]
    while heap:
        d, v = heapq.heappop(heap)
        if v == goal:
            break
        if d > dist.get(v, np.inf):
            continue
        for u, w in nbrs[v]:
            if d + w < dist.get(u, np.inf):
                dist[u], prev[u] = d + w, v
                heapq.heappush(heap, (d + w, u))
    path = [goal]
    while path[-1] != start:
        path.append(prev[path[-1]])
    return path


def main(argv):
    args = parse(argv)
    sys.path.insert(0, os.path.join(REPO, "addon"))
    import addon_utils
    addon_utils.enable("flatfit", default_set=False)

    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    sample = args.sample if os.path.isfile(args.sample) else os.path.join(REPO, "samples", args.sample)
    sys.path.insert(0, os.path.join(REPO, "scripts"))
    import render  # scripts/render.py
    V, faces = render.read_patch_obj(sample)
    name = os.path.splitext(args.sample)[0].split("_")[1]
    me = bpy.data.meshes.new(name)
    upright = np.column_stack([V[:, 0], -V[:, 2], V[:, 1]])  # the OBJ importer's axes
    me.from_pydata(upright.tolist(), [], faces.tolist())
    me.update()
    obj = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)

    # Mark the seam.
    ev = np.empty(2 * len(me.edges), dtype=np.int64)
    me.edges.foreach_get("vertices", ev)
    ev = ev.reshape(-1, 2)
    tri = faces
    e_all = np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(e_all, axis=0, return_counts=True)
    boundary = np.zeros(len(V), dtype=bool)
    boundary[uniq[count == 1].ravel()] = True
    path = seam_path(V, ev, boundary)
    on_path = {tuple(sorted(p)) for p in zip(path[:-1], path[1:])}
    me.edges.foreach_set("use_seam", np.array([tuple(sorted(e)) in on_path for e in ev.tolist()]))

    settings = bpy.context.scene.flatfit
    settings.material = 'CUSTOM'
    settings.max_strain = 100 * args.max_strain
    settings.create_pattern = True
    assert bpy.ops.mesh.flatfit_fit() == {'FINISHED'}
    fit = settings.last_fit
    print(f"render_addon_scene: {fit.num_patches} patches, max strain {100 * fit.max_principal_strain:.2f} % "
          f"in triangles, E/diagonal {fit.shape_error_over_diagonal:.2g}")

    # The pattern object stood up beside the model, facing the camera (for the picture only).
    pattern = bpy.data.objects[f"{obj.name} Pattern"]
    model_co = np.array([obj.matrix_world @ v.co for v in obj.data.vertices])
    flat = np.array([v.co for v in pattern.data.vertices])
    gap = 0.1 * float(np.ptp(model_co[:, 0]))
    pattern.rotation_euler = (np.pi / 2, 0.0, 0.0)
    pattern.location = (model_co[:, 0].max() + gap - flat[:, 0].min(), model_co[:, 1].min(),
                        model_co[:, 2].min() - flat[:, 1].min())

    # Front view of everything, orthographic, with a caption.
    bpy.context.view_layer.update()
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for o in bpy.context.scene.objects:
        if o.type == 'MESH':
            co = np.array([o.matrix_world @ v.co for v in o.data.vertices])
            lo, hi = np.minimum(lo, co.min(axis=0)), np.maximum(hi, co.max(axis=0))
    size = hi - lo
    lines = [f"Fit Flattenable on {fit.num_patches} patches split by a seam: max strain "
             f"{100 * fit.max_principal_strain:.2f} % in triangles (limit {100 * args.max_strain:.3g} %), "
             f"{100 * fit.area_over_limit:.2g} % of the pattern's area over it",
             "left: the fitted model; right: its pattern object (true scale); "
             "colour: strain, blue 0 to red at the limit"]
    caption_size = 0.9 * size[0] / (0.5 * max(len(t) for t in lines))
    curve = bpy.data.curves.new("caption", 'FONT')
    curve.body = "\n".join(lines)
    curve.size = caption_size
    curve.align_x = 'CENTER'
    text = bpy.data.objects.new("caption", curve)
    text.location = ((lo[0] + hi[0]) / 2, lo[1] - size[1], lo[2] - 1.3 * caption_size)
    text.rotation_euler = (np.pi / 2, 0.0, 0.0)
    text.color = (0.1, 0.1, 0.1, 1.0)
    bpy.context.scene.collection.objects.link(text)
    lo[2] -= 3.0 * caption_size

    scene = bpy.context.scene
    cam_data = bpy.data.cameras.new("camera")
    cam_data.type = 'ORTHO'
    margin = 0.04 * size[0]
    cam_data.ortho_scale = max(hi[0] - lo[0], (hi[2] - lo[2]) * args.width / args.height) + 2 * margin
    cam_data.clip_end = 10 * (size.max() + 1)
    cam = bpy.data.objects.new("camera", cam_data)
    cam.location = ((lo[0] + hi[0]) / 2, lo[1] - 2 * size.max() - 1, (lo[2] + hi[2]) / 2)
    cam.rotation_euler = (np.pi / 2, 0.0, 0.0)  # looking along +Y, Z up: Blender's front view
    scene.collection.objects.link(cam)
    scene.camera = cam
    text.data.materials.append(bpy.data.materials.new("caption"))
    text.data.materials[0].diffuse_color = (0.1, 0.1, 0.1, 1.0)
    sys.path.insert(0, os.path.join(REPO, "scripts"))
    import render  # scripts/render.py

    render.render_workbench(bpy, args.width, args.height, args.out)
    print(f"render_addon_scene: wrote {args.out}")


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [])
