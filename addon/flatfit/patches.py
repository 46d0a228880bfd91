"""Several patches in one mesh: splitting along seams and loose parts, and laying the flat pieces
out side by side. bpy-free (numpy only), so batch scripts and tests use it directly.

Splitting is topology bookkeeping: two polygons belong to the same patch when they share an
edge that is not marked as a seam. Loose parts are separate patches by construction. A seam
edge inside one patch (a dart that does not cut the patch in two) is simply an interior edge.

Packing is plain geometry on bounding boxes: pieces are translated (never rotated or mirrored,
so that a pattern's orientation stays as fitted) onto shelves, `gap` apart; disjoint boxes mean
that no two pieces overlap (each piece is overlap-free by itself: the native fit checks that).
"""

from __future__ import annotations

import dataclasses

import numpy as np


def connected_labels(num_items: int, pairs) -> np.ndarray:
    """Component label of each of `num_items` items joined by the (k, 2) index pairs; labels are
    0, 1, ... in order of each component's smallest item. Vectorised union-find (hook roots onto
    smaller roots, then compress paths), O((items + pairs) log items)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    parent = np.arange(num_items, dtype=np.int64)
    a, b = pairs[:, 0], pairs[:, 1]
    while pairs.size:
        pa, pb = parent[a], parent[b]
        differ = pa != pb
        if not differ.any():
            break
        lo = np.minimum(pa[differ], pb[differ])
        hi = np.maximum(pa[differ], pb[differ])
        np.minimum.at(parent, hi, lo)  # hi is a root: it hooks onto a smaller root
        while True:  # path compression: every item points at its root
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand
    _, labels = np.unique(parent, return_inverse=True)  # roots are the smallest items
    return labels.astype(np.int64)


def polygon_patches(num_polygons: int, loop_polygon, loop_edge, seam, loop_vertex=None,
                    edge_vertices=None) -> np.ndarray:
    """Patch label (0, 1, ...) of each polygon. Two polygons are in one patch when they share an
    edge that is not a seam, or a vertex that no seam touches (so that, as in Blender's loose
    parts, faces meeting at a lone vertex stay together and the patch check can name that
    vertex; patches meeting at the end of a seam are apart).

    loop_polygon, loop_edge, loop_vertex: polygon / edge / vertex of each loop (#L);
    seam: #E booleans (True: the edge separates patches); edge_vertices: #E by 2.
    Without loop_vertex / edge_vertices only edges join polygons."""
    loop_polygon = np.asarray(loop_polygon, dtype=np.int64).reshape(-1)
    loop_edge = np.asarray(loop_edge, dtype=np.int64).reshape(-1)
    seam = np.asarray(seam, dtype=bool).reshape(-1)
    pairs = [_consecutive_pairs(loop_edge, loop_polygon, ~seam[loop_edge])]
    if loop_vertex is not None and edge_vertices is not None:
        loop_vertex = np.asarray(loop_vertex, dtype=np.int64).reshape(-1)
        edge_vertices = np.asarray(edge_vertices, dtype=np.int64).reshape(-1, 2)
        on_seam = np.zeros(int(max(loop_vertex.max(initial=-1), edge_vertices.max(initial=-1))) + 1,
                           dtype=bool)
        on_seam[edge_vertices[seam].reshape(-1)] = True
        pairs.append(_consecutive_pairs(loop_vertex, loop_polygon, ~on_seam[loop_vertex]))
    return connected_labels(num_polygons, np.vstack(pairs))


def _consecutive_pairs(key, polygon, keep):
    """(polygon, polygon) pairs of incidences that share a key (an edge or a vertex)."""
    order = np.lexsort((polygon[keep], key[keep]))
    k = key[keep][order]
    p = polygon[keep][order]
    same = k[1:] == k[:-1]
    return np.column_stack([p[:-1][same], p[1:][same]])


@dataclasses.dataclass
class Patch:
    """One patch of a mesh, in the mesh's numbering and its own."""

    name: str
    triangles: np.ndarray  # rows of the mesh's triangle array F that belong to this patch
    # Mesh vertex of each local vertex: sorted and unique, except that a patch cut open along
    # darts (cut_open) has one local vertex per side of the cut, appended after the others.
    vertices: np.ndarray
    F: np.ndarray  # #T_patch by 3 int32, local vertex indices (rows of `vertices`)


def split_triangles(F, triangle_label, names=None) -> list:
    """Patches from a per-triangle label (#T ints, 0..k-1): one Patch per label, in label order.
    names: optional list of k names (default "patch 1", "patch 2", ...)."""
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    triangle_label = np.asarray(triangle_label, dtype=np.int64).reshape(-1)
    if len(triangle_label) != len(F):
        raise ValueError(f"{len(triangle_label)} labels for {len(F)} triangles")
    count = int(triangle_label.max()) + 1 if len(F) else 0
    if names is not None and len(names) < count:
        raise ValueError(f"{len(names)} names for {count} patches")
    order = np.argsort(triangle_label, kind="stable")
    bounds = np.searchsorted(triangle_label[order], np.arange(count + 1))
    patches = []
    for k in range(count):
        tris = order[bounds[k]:bounds[k + 1]]
        if tris.size == 0:
            continue
        vertices, local = np.unique(F[tris].reshape(-1), return_inverse=True)
        name = names[k] if names is not None else f"patch {k + 1}"
        patches.append(Patch(name=str(name), triangles=tris, vertices=vertices,
                             F=local.reshape(-1, 3).astype(np.int32)))
    return patches


def edge_uses(F):
    """(unique edges #E by 2 sorted vertex pairs, how many triangles of F use each)."""
    F = np.asarray(F)
    e = np.sort(np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def boundary_edges(F) -> np.ndarray:
    """(k, 2) sorted vertex pairs of the edges one triangle of F uses (its boundary)."""
    edges, uses = edge_uses(F)
    return edges[uses == 1]


def cut_open(patch: Patch, cut_edges) -> Patch:
    """The patch cut open along darts: `cut_edges` (#E by 2 mesh vertex pairs, any order) that
    are inner edges of the patch. Around each vertex on a cut, its triangles fall into groups
    joined across edges that are not cut; each group beyond the first gets a local vertex of its
    own (the same mesh vertex), so a dart from the boundary to a tip inside becomes a slit whose
    two sides the fit keeps together in 3D (they are boundary) and lets open in the pattern. A
    tip, touched by one cut edge, stays one vertex. Edges that are not inner edges of the patch
    are ignored; no cut edge in the patch: the patch itself. `patch` as split_triangles makes it
    (sorted vertices)."""
    cut_edges = np.asarray(cut_edges, dtype=np.int64).reshape(-1, 2)
    F = patch.F.astype(np.int64)
    nv = len(patch.vertices)
    # Local pairs of the cut edges that join two triangles of the patch.
    pos = np.searchsorted(patch.vertices, cut_edges)
    pos = np.minimum(pos, nv - 1)
    inside = (patch.vertices[pos] == cut_edges).all(axis=1)
    local = np.sort(pos[inside], axis=1)
    edges, uses = edge_uses(F)
    inner = edges[uses == 2]
    cut = set((local[:, 0] * nv + local[:, 1]).tolist()) & set((inner[:, 0] * nv + inner[:, 1]).tolist())
    if not cut:
        return patch
    corner_face = np.repeat(np.arange(len(F)), 3)
    on_cut = {int(v) for k in cut for v in (k // nv, k % nv)}
    order = np.argsort(F.reshape(-1), kind="stable")
    bounds = np.searchsorted(F.reshape(-1)[order], np.arange(nv + 1))
    newF = F.copy()
    vertices = list(patch.vertices)
    for v in sorted(on_cut):
        faces = corner_face[order[bounds[v]:bounds[v + 1]]]
        parent = {int(f): int(f) for f in faces}

        def find(x):
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x
        by_neighbour = {}
        for f in faces:
            for w in F[f]:
                if w != v:
                    by_neighbour.setdefault(int(w), []).append(int(f))
        for w, fs in by_neighbour.items():
            if len(fs) == 2 and min(v, w) * nv + max(v, w) not in cut:
                parent[find(fs[0])] = find(fs[1])
        groups = sorted({find(int(f)) for f in faces})
        for g in groups[1:]:
            copy = len(vertices)
            vertices.append(patch.vertices[v])
            for f in faces:
                if find(int(f)) == g:
                    newF[f][F[f] == v] = copy
    return Patch(name=patch.name, triangles=patch.triangles, vertices=np.asarray(vertices, dtype=np.int64),
                 F=newF.astype(np.int32))


def shared_boundary_edges(patch_list) -> list:
    """Per patch, (k, 2) local vertex pairs of its boundary edges whose mesh vertex pair is a
    boundary edge of another patch, or a second time of the same one (the two sides of a dart):
    the seams, side by side."""
    boundary = [boundary_edges(p.F) for p in patch_list]
    keys = [np.sort(p.vertices[b], axis=1) for p, b in zip(patch_list, boundary)]
    everything = np.vstack(keys) if keys else np.empty((0, 2), dtype=np.int64)
    uniq, count = np.unique(everything, axis=0, return_counts=True)
    shared = {tuple(k) for k in uniq[count >= 2].tolist()}
    return [b[[tuple(k) in shared for k in key.tolist()]] if len(b) else b for b, key in zip(boundary, keys)]


def pack_offsets(pieces, gap: float, width: float | None = None) -> np.ndarray:
    """Translations (#pieces by 2) that lay 2D point sets out without overlap: shelf packing of
    their bounding boxes, tallest first, `gap` apart, each box's lower-left corner moved to its
    slot. `width`: shelf length (default: about square, and never narrower than the widest
    piece). The layout starts at the origin."""
    gap = float(gap)
    if not np.isfinite(gap) or gap < 0:
        raise ValueError(f"gap must be a non-negative length, got {gap}")
    lo = np.array([np.min(p, axis=0) if len(p) else (0.0, 0.0) for p in pieces], dtype=np.float64)
    hi = np.array([np.max(p, axis=0) if len(p) else (0.0, 0.0) for p in pieces], dtype=np.float64)
    size = (hi - lo).reshape(-1, 2)
    offsets = np.zeros((len(size), 2))
    if not len(size):
        return offsets
    if width is None:
        width = max(float(np.sqrt(np.sum((size[:, 0] + gap) * (size[:, 1] + gap)))),
                    float(size[:, 0].max()))
    x = y = shelf_height = 0.0
    for i in np.argsort(-size[:, 1], kind="stable"):
        if x > 0.0 and x + size[i, 0] > width:
            x, y = 0.0, y + shelf_height + gap
            shelf_height = 0.0
        offsets[i] = (x, y) - lo[i]
        x += size[i, 0] + gap
        shelf_height = max(shelf_height, size[i, 1])
    return offsets


def boxes_overlap(pieces) -> bool:
    """Whether any two pieces' bounding boxes overlap (touching is not overlap)."""
    lo = np.array([np.min(p, axis=0) for p in pieces]).reshape(-1, 2)
    hi = np.array([np.max(p, axis=0) for p in pieces]).reshape(-1, 2)
    for i in range(len(lo)):
        inside = np.all((lo[i] < hi[i + 1:]) & (lo[i + 1:] < hi[i]), axis=1)
        if inside.any():
            return True
    return False


