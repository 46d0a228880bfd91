"""bpy <-> numpy for the flatfit add-on: reads triangles in world space, writes positions,
UV maps, colour / scalar attributes and selections. Only foreach_get / foreach_set and numpy:
no per-vertex Python loops. The user's mesh data is never changed by the readers.
"""

from __future__ import annotations

import bmesh
import bpy
import numpy as np

from . import compat


# --- reading ----------------------------------------------------------------------------------

def sync_edit_mesh(obj: bpy.types.Object) -> None:
    """In Edit mode, copies the edit-mesh into obj.data so that the readers see the user's edits
    (geometry is not changed, only brought up to date)."""
    if obj.mode == 'EDIT':
        obj.update_from_editmode()


def world_matrix(obj: bpy.types.Object) -> np.ndarray:
    return np.array(obj.matrix_world, dtype=np.float64)


def read_positions(me: bpy.types.Mesh, matrix: np.ndarray | None = None) -> np.ndarray:
    """#V by 3 float64 vertex positions, transformed by the 4x4 `matrix` when given."""
    n = len(me.vertices)
    co = np.empty(3 * n, dtype=np.float64)
    me.vertices.foreach_get("co", co)
    co = co.reshape(n, 3)
    if matrix is not None:
        co = co @ matrix[:3, :3].T + matrix[:3, 3]
    return co


def read_loop_triangles(me: bpy.types.Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Triangulation of every polygon (quads and n-gons included) without touching the mesh:
    (#T by 3 int32 vertex indices, #T int32 polygon index of each triangle)."""
    me.calc_loop_triangles()
    n = len(me.loop_triangles)
    tris = np.empty(3 * n, dtype=np.int32)
    polys = np.empty(n, dtype=np.int32)
    me.loop_triangles.foreach_get("vertices", tris)
    me.loop_triangles.foreach_get("polygon_index", polys)
    return tris.reshape(n, 3), polys


def read_object_triangles(obj: bpy.types.Object):
    """(V world #V by 3 float64, F #T by 3 int32, triangle -> polygon #T int32) of a mesh object.
    V holds every mesh vertex (loose ones too), so vertex indices are the mesh's own."""
    sync_edit_mesh(obj)
    me = obj.data
    V = read_positions(me, world_matrix(obj))
    F, tri_poly = read_loop_triangles(me)
    return V, F, tri_poly


# --- selection --------------------------------------------------------------------------------

def _polygon_vertices_edges(me: bpy.types.Mesh, polys: np.ndarray):
    """Vertex and edge indices used by the given polygons (numpy over the loop arrays)."""
    npoly, nloop = len(me.polygons), len(me.loops)
    start = np.empty(npoly, dtype=np.int64)
    total = np.empty(npoly, dtype=np.int64)
    me.polygons.foreach_get("loop_start", start)
    me.polygons.foreach_get("loop_total", total)
    loop_vert = np.empty(nloop, dtype=np.int64)
    loop_edge = np.empty(nloop, dtype=np.int64)
    me.loops.foreach_get("vertex_index", loop_vert)
    me.loops.foreach_get("edge_index", loop_edge)
    # Mark the loop ranges [start, start + total) of the chosen polygons with a difference array.
    marks = np.zeros(nloop + 1, dtype=np.int64)
    np.add.at(marks, start[polys], 1)
    np.add.at(marks, start[polys] + total[polys], -1)
    in_chosen = np.cumsum(marks[:-1]) > 0
    return np.unique(loop_vert[in_chosen]), np.unique(loop_edge[in_chosen])


def select_elements(obj: bpy.types.Object, vertices, polygons) -> None:
    """Deselects everything, then selects the given vertices and polygons (with the polygons'
    vertices and edges, so they show in every select mode). Works in Object and Edit mode."""
    me = obj.data
    vertices = np.unique(np.asarray(vertices, dtype=np.int64).reshape(-1))
    polygons = np.unique(np.asarray(polygons, dtype=np.int64).reshape(-1))
    nv, ne, npoly = len(me.vertices), len(me.edges), len(me.polygons)
    vertices = vertices[(vertices >= 0) & (vertices < nv)]
    polygons = polygons[(polygons >= 0) & (polygons < npoly)]

    if obj.mode == 'EDIT':
        _select_in_edit_mode(obj, vertices, polygons)
        return

    vsel = np.zeros(nv, dtype=bool)
    esel = np.zeros(ne, dtype=bool)
    psel = np.zeros(npoly, dtype=bool)
    vsel[vertices] = True
    if polygons.size:
        pv, pe = _polygon_vertices_edges(me, polygons)
        vsel[pv] = True
        esel[pe] = True
        psel[polygons] = True
    me.vertices.foreach_set("select", vsel)
    me.edges.foreach_set("select", esel)
    me.polygons.foreach_set("select", psel)
    me.update()


def _select_in_edit_mode(obj, vertices: np.ndarray, polygons: np.ndarray) -> None:
    # BMesh has no bulk selection setter: clear with the operator, then touch only the
    # offending elements (their number is what the check reports, not the mesh size).
    bpy.ops.mesh.select_all(action='DESELECT')
    bm = bmesh.from_edit_mesh(obj.data)
    bm.verts.ensure_lookup_table()
    bm.faces.ensure_lookup_table()
    for i in vertices.tolist():
        bm.verts[i].select = True
    for i in polygons.tolist():
        bm.faces[i].select_set(True)
    bmesh.update_edit_mesh(obj.data, loop_triangles=False, destructive=False)


def read_selection(me: bpy.types.Mesh) -> tuple[np.ndarray, np.ndarray]:
    """(selected vertex indices, selected polygon indices) of mesh data (Object mode)."""
    vsel = np.empty(len(me.vertices), dtype=bool)
    psel = np.empty(len(me.polygons), dtype=bool)
    me.vertices.foreach_get("select", vsel)
    me.polygons.foreach_get("select", psel)
    return np.flatnonzero(vsel), np.flatnonzero(psel)


# --- writing (used by the fitting operators) --------------------------------------------------

def write_positions(me: bpy.types.Mesh, V: np.ndarray, matrix: np.ndarray | None = None) -> None:
    """Sets all vertex positions from #V by 3 world coordinates (inverse of `matrix` applied)."""
    V = np.asarray(V, dtype=np.float64)
    if V.shape != (len(me.vertices), 3):
        raise ValueError(f"positions must be ({len(me.vertices)}, 3), got {V.shape}")
    if matrix is not None:
        inv = np.linalg.inv(matrix)
        V = V @ inv[:3, :3].T + inv[:3, 3]
    me.vertices.foreach_set("co", np.ascontiguousarray(V, dtype=np.float32).reshape(-1))
    me.update()


def mesh_from_arrays(name: str, V: np.ndarray, F: np.ndarray) -> bpy.types.Mesh:
    """A new triangle mesh datablock from #V by 3 positions and #F by 3 indices."""
    V = np.asarray(V, dtype=np.float32)
    F = np.asarray(F, dtype=np.int32)
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(V))
    me.loops.add(3 * len(F))
    me.polygons.add(len(F))
    me.vertices.foreach_set("co", V.reshape(-1))
    me.loops.foreach_set("vertex_index", F.reshape(-1))
    compat.set_polygon_loops(me, np.arange(0, 3 * len(F), 3, dtype=np.int32),
                             np.full(len(F), 3, dtype=np.int32))
    me.update(calc_edges=True)
    me.validate(verbose=False)
    return me


def loop_vertex_indices(me: bpy.types.Mesh) -> np.ndarray:
    idx = np.empty(len(me.loops), dtype=np.int64)
    me.loops.foreach_get("vertex_index", idx)
    return idx


def write_uv_per_vertex(me: bpy.types.Mesh, name: str, U: np.ndarray, make_active: bool = True):
    """Writes one 2D point per vertex (#V by 2) into UV map `name` (created or overwritten).
    Returns the layer; raises RuntimeError at Blender's UV-map limit."""
    U = np.asarray(U, dtype=np.float64)
    if U.shape != (len(me.vertices), 2):
        raise ValueError(f"UV must be ({len(me.vertices)}, 2), got {U.shape}")
    layer = me.uv_layers.get(name) or me.uv_layers.new(name=name)
    if layer is None:
        raise RuntimeError("The mesh already has the maximum number of UV maps: delete one.")
    per_loop = U[loop_vertex_indices(me)].astype(np.float32)
    layer.data.foreach_set("uv", per_loop.reshape(-1))
    if make_active:
        me.uv_layers.active = layer
    me.update()
    return layer


def write_point_colors(me: bpy.types.Mesh, name: str, rgba: np.ndarray, make_active: bool = True):
    """Writes #V by 4 float RGBA (0..1, linear) into a POINT colour attribute `name`."""
    rgba = np.asarray(rgba, dtype=np.float32)
    if rgba.shape != (len(me.vertices), 4):
        raise ValueError(f"colours must be ({len(me.vertices)}, 4), got {rgba.shape}")
    attr = me.color_attributes.get(name)
    if attr is not None and (attr.domain != 'POINT' or attr.data_type != 'FLOAT_COLOR'):
        me.color_attributes.remove(attr)
        attr = None
    if attr is None:
        attr = me.color_attributes.new(name, 'FLOAT_COLOR', 'POINT')
    attr.data.foreach_set("color", rgba.reshape(-1))
    if make_active:
        me.color_attributes.active_color = attr
    me.update()
    return attr


def write_point_scalars(me: bpy.types.Mesh, name: str, values: np.ndarray):
    """Writes #V floats into a POINT FLOAT attribute `name` (e.g. per-vertex strain)."""
    values = np.asarray(values, dtype=np.float32).reshape(-1)
    if values.shape != (len(me.vertices),):
        raise ValueError(f"values must have {len(me.vertices)} entries, got {values.shape}")
    attr = me.attributes.get(name)
    if attr is not None and (attr.domain != 'POINT' or attr.data_type != 'FLOAT'):
        me.attributes.remove(attr)
        attr = None
    if attr is None:
        attr = me.attributes.new(name, 'FLOAT', 'POINT')
    attr.data.foreach_set("value", values)
    me.update()
    return attr


def write_local_positions(me: bpy.types.Mesh, local: np.ndarray) -> None:
    """Sets all vertex positions from #V by 3 local (object-space) coordinates as given."""
    local = np.asarray(local, dtype=np.float32)
    if local.shape != (len(me.vertices), 3):
        raise ValueError(f"positions must be ({len(me.vertices)}, 3), got {local.shape}")
    me.vertices.foreach_set("co", np.ascontiguousarray(local).reshape(-1))
    me.update()


MAX_UV_LAYERS = 8  # Blender's limit per mesh


def uv_layer_problem(me: bpy.types.Mesh, name: str) -> str:
    """Why UV map `name` cannot be written ('' when it can): a new map needs a free slot."""
    if me.uv_layers.get(name) is not None or len(me.uv_layers) < MAX_UV_LAYERS:
        return ""
    return (f"{me.name} already has the maximum of {MAX_UV_LAYERS} UV maps and none is named "
            f'"{name}": delete one (Object Data properties > UV Maps) and run again')


def topology_signature(me: bpy.types.Mesh) -> tuple:
    """Counts that change when the mesh is edited (to notice edits during a background fit)."""
    return (len(me.vertices), len(me.edges), len(me.loops), len(me.polygons))


# --- several patches, per-corner UVs, transactional write-back ---------------------------------

def read_triangle_loops(me: bpy.types.Mesh) -> np.ndarray:
    """#T by 3 loop (corner) index of each loop-triangle corner (after calc_loop_triangles)."""
    n = len(me.loop_triangles)
    loops = np.empty(3 * n, dtype=np.int64)
    me.loop_triangles.foreach_get("loops", loops)
    return loops.reshape(n, 3)


def _loop_polygons_and_edges(me: bpy.types.Mesh):
    """(#L polygon of each loop, #L edge of each loop)."""
    npoly, nloop = len(me.polygons), len(me.loops)
    start = np.empty(npoly, dtype=np.int64)
    total = np.empty(npoly, dtype=np.int64)
    me.polygons.foreach_get("loop_start", start)
    me.polygons.foreach_get("loop_total", total)
    # The polygons' loop ranges [start, start + total) partition the loops: in order of their
    # starts they are consecutive, so the polygon of each loop is a repeat.
    order = np.argsort(start, kind="stable")
    loop_poly = np.repeat(order, total[order])
    if len(loop_poly) != nloop:
        raise ValueError(f"{me.name}: polygon loop ranges do not cover the loops (run Mesh > Clean Up)")
    loop_edge = np.empty(nloop, dtype=np.int64)
    me.loops.foreach_get("edge_index", loop_edge)
    return loop_poly, loop_edge


def polygon_patch_labels(me: bpy.types.Mesh) -> np.ndarray:
    """#polygons patch label: polygons joined across edges not marked as seams and vertices no
    seam touches (loose parts apart). See patches.polygon_patches."""
    from . import patches

    npoly = len(me.polygons)
    loop_poly, loop_edge = _loop_polygons_and_edges(me)
    seam = np.empty(len(me.edges), dtype=bool)
    me.edges.foreach_get("use_seam", seam)
    edge_vertices = np.empty(2 * len(me.edges), dtype=np.int64)
    me.edges.foreach_get("vertices", edge_vertices)
    return patches.polygon_patches(npoly, loop_poly, loop_edge, seam, loop_vertex_indices(me),
                                   edge_vertices)


def dart_edges(me: bpy.types.Mesh, poly_label) -> np.ndarray:
    """(k, 2) vertex pairs of the edges marked as seams whose two polygons are in one patch
    (poly_label, polygon_patch_labels): seams that end inside a patch, its darts."""
    seam = np.empty(len(me.edges), dtype=bool)
    me.edges.foreach_get("use_seam", seam)
    if not seam.any():
        return np.empty((0, 2), dtype=np.int64)
    loop_poly, loop_edge = _loop_polygons_and_edges(me)
    on_seam = seam[loop_edge]
    edge, label = loop_edge[on_seam], np.asarray(poly_label)[loop_poly[on_seam]]
    uses = np.bincount(edge, minlength=len(me.edges))
    lo = np.full(len(me.edges), np.iinfo(np.int64).max)
    hi = np.full(len(me.edges), -1)
    np.minimum.at(lo, edge, label)
    np.maximum.at(hi, edge, label)
    darts = np.flatnonzero(seam & (uses == 2) & (lo == hi))
    edge_vertices = np.empty(2 * len(me.edges), dtype=np.int64)
    me.edges.foreach_get("vertices", edge_vertices)
    return edge_vertices.reshape(-1, 2)[darts]


def mark_seams(me: bpy.types.Mesh, vertex_pairs) -> None:
    """Marks as seams the edges between the given vertex pairs (a list of (k, 2) arrays)."""
    pairs = np.vstack([np.asarray(p, dtype=np.int64).reshape(-1, 2) for p in vertex_pairs])
    ev = np.empty(2 * len(me.edges), dtype=np.int64)
    me.edges.foreach_get("vertices", ev)
    ev = np.sort(ev.reshape(-1, 2), axis=1)
    pairs = np.sort(pairs, axis=1)
    n = max(len(me.vertices), 1)
    me.edges.foreach_set("use_seam", np.isin(ev[:, 0] * n + ev[:, 1], pairs[:, 0] * n + pairs[:, 1]))


def polygon_materials(me: bpy.types.Mesh) -> np.ndarray:
    idx = np.empty(len(me.polygons), dtype=np.int64)
    me.polygons.foreach_get("material_index", idx)
    return idx


def write_uv_per_loop(me: bpy.types.Mesh, name: str, uv: np.ndarray, make_active: bool = True):
    """Writes #loops by 2 UVs into UV map `name` (created or overwritten)."""
    uv = np.asarray(uv, dtype=np.float32)
    if uv.shape != (len(me.loops), 2):
        raise ValueError(f"UV must be ({len(me.loops)}, 2), got {uv.shape}")
    layer = me.uv_layers.get(name) or me.uv_layers.new(name=name)
    if layer is None:
        raise RuntimeError("The mesh already has the maximum number of UV maps: delete one.")
    layer.data.foreach_set("uv", uv.reshape(-1))
    if make_active:
        me.uv_layers.active = layer
    return layer


def read_uv_per_loop(me: bpy.types.Mesh, name: str) -> np.ndarray:
    layer = me.uv_layers[name]
    uv = np.empty(2 * len(me.loops), dtype=np.float32)
    layer.data.foreach_get("uv", uv)
    return uv.reshape(-1, 2)


class MeshState:
    """What a write-back may touch, saved so that a failure half-way restores it exactly:
    positions, the named UV maps and attributes (or their absence), the active UV map and
    colour attribute, and the named ID properties."""

    def __init__(self, me: bpy.types.Mesh, uv_names=(), attribute_names=(), id_props=()):
        self.co = np.empty(3 * len(me.vertices), dtype=np.float32)
        me.vertices.foreach_get("co", self.co)
        self.uv = {n: (read_uv_per_loop(me, n) if n in me.uv_layers else None) for n in uv_names}
        self.attributes = {}
        for n in attribute_names:
            a = me.attributes.get(n)
            if a is None:
                self.attributes[n] = None
            else:
                self.attributes[n] = (a.domain, a.data_type, compat.attribute_array(a))
        self.active_uv = me.uv_layers.active.name if me.uv_layers.active else None
        active = me.color_attributes.active_color
        self.active_color = active.name if active is not None else None
        self.id_props = {n: (me[n] if n in me else None) for n in id_props}

    def restore(self, me: bpy.types.Mesh) -> None:
        me.vertices.foreach_set("co", self.co)
        for n, uv in self.uv.items():
            layer = me.uv_layers.get(n)
            if uv is None and layer is not None:
                me.uv_layers.remove(layer)
            elif uv is not None:
                (layer or me.uv_layers.new(name=n)).data.foreach_set("uv", uv.reshape(-1))
        for n, saved in self.attributes.items():
            a = me.attributes.get(n)
            if a is not None and (saved is None or (a.domain, a.data_type) != saved[:2]):
                me.attributes.remove(a)
                a = None
            if saved is not None:
                domain, dtype, values = saved
                a = a or me.attributes.new(n, dtype, domain)
                if values is not None:
                    compat.set_attribute_array(a, values)
        if self.active_uv is not None and self.active_uv in me.uv_layers:
            me.uv_layers.active = me.uv_layers[self.active_uv]
        if self.active_color is not None and self.active_color in me.color_attributes:
            me.color_attributes.active_color = me.color_attributes[self.active_color]
        for n, value in self.id_props.items():
            if value is None:
                me.pop(n, None)
            else:
                me[n] = value
        me.update()


def pattern_mesh(name: str, pieces) -> tuple:
    """A flat mesh in the XY plane from pieces [(points #n by 2, F #m by 3)], one island per
    piece. Returns (mesh, vertex offset of each piece)."""
    points = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p, _ in pieces]
    offsets = np.cumsum([0] + [len(p) for p in points])
    V = np.zeros((offsets[-1], 3))
    if len(points):
        V[:, :2] = np.vstack(points)
    F = np.vstack([np.asarray(f, dtype=np.int64).reshape(-1, 3) + o
                   for (_, f), o in zip(pieces, offsets[:-1])]) if pieces else np.empty((0, 3))
    return mesh_from_arrays(name, V, F), offsets
