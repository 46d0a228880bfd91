"""mesh_io write-back helpers (used by the fitting operators of the next stages) and the
strain colour map."""

import numpy as np
import pytest

import helpers

helpers.add_addon_to_path()

try:
    import bpy
except ImportError:
    bpy = None

needs_blender = pytest.mark.blender


def test_strain_colors():
    from flatfit import display

    rgba = display.strain_colors([0.0, 0.025, 0.05, 0.05 * (1 + 1e-12), 0.2, np.nan], 0.05)
    assert rgba.shape == (6, 4) and rgba.dtype == np.float32
    assert np.all(rgba[:, 3] == 1.0)
    assert np.allclose(rgba[0, :3], display._COLOURS[0])
    assert np.allclose(rgba[1, :3], display._COLOURS[1])
    assert np.allclose(rgba[2, :3], display._COLOURS[3])
    assert np.allclose(rgba[3, :3], display._COLOURS[3])  # within round-off of the limit
    assert np.allclose(rgba[4, :3], display.OVER_LIMIT)
    assert np.allclose(rgba[5, :3], display.OVER_LIMIT)  # NaN strain is flagged, not hidden
    with pytest.raises(ValueError):
        display.strain_colors([0.1], 0.0)


@needs_blender
def test_read_object_triangles(addon):
    V, quads = helpers.grid(2, 1)
    obj = helpers.make_object("read", V, quads)
    obj.location = (1.0, 2.0, 3.0)
    bpy.context.view_layer.update()
    W, F, tri_poly = addon.mesh_io.read_object_triangles(obj)
    assert W.dtype == np.float64 and W.shape == (6, 3)
    assert np.allclose(W, V + [1.0, 2.0, 3.0])
    assert F.dtype == np.int32 and F.shape == (4, 3)
    assert sorted(tri_poly.tolist()) == [0, 0, 1, 1]


@needs_blender
def test_write_positions_roundtrip(addon):
    V, quads = helpers.grid(2, 2)
    obj = helpers.make_object("positions", V, quads)
    obj.scale = (2.0, 2.0, 2.0)
    bpy.context.view_layer.update()
    io = addon.mesh_io
    M = io.world_matrix(obj)
    W = io.read_positions(obj.data, M)
    W[:, 2] += 0.5
    io.write_positions(obj.data, W, M)
    assert np.allclose(io.read_positions(obj.data), V + [0, 0, 0.25], atol=1e-6)
    with pytest.raises(ValueError):
        io.write_positions(obj.data, W[:-1])


@needs_blender
def test_write_uv_per_vertex(addon):
    V, quads = helpers.grid(2, 2)
    obj = helpers.make_object("uv", V, quads)
    me = obj.data
    U = V[:, :2] * 3.0
    layer = addon.mesh_io.write_uv_per_vertex(me, "flatfit_pattern", U)
    assert me.uv_layers.active == layer
    uv = np.empty(2 * len(me.loops), dtype=np.float32)
    layer.data.foreach_get("uv", uv)
    assert np.allclose(uv.reshape(-1, 2), U[helpers.snapshot(me)["loops"]])
    # Writing again overwrites the same layer.
    addon.mesh_io.write_uv_per_vertex(me, "flatfit_pattern", U * 0.5)
    assert len(me.uv_layers) == 1


@needs_blender
def test_write_point_colors_and_scalars(addon):
    V, quads = helpers.grid(1, 1)
    obj = helpers.make_object("colours", V, quads)
    me = obj.data
    strain = np.array([0.0, 0.01, 0.05, 0.2])
    rgba = addon.display.strain_colors(strain, 0.05)
    attr = addon.mesh_io.write_point_colors(me, "flatfit_strain", rgba)
    assert me.color_attributes.active_color.name == "flatfit_strain"
    got = np.empty(4 * len(me.vertices), dtype=np.float32)
    attr.data.foreach_get("color", got)
    assert np.allclose(got.reshape(-1, 4), rgba)
    s = addon.mesh_io.write_point_scalars(me, "flatfit_strain_value", strain)
    vals = np.empty(len(me.vertices), dtype=np.float32)
    s.data.foreach_get("value", vals)
    assert np.allclose(vals, strain)


@needs_blender
def test_mesh_from_arrays(addon):
    V, quads = helpers.grid(3, 2)
    F = np.array(helpers.triangles_of(quads))
    me = addon.mesh_io.mesh_from_arrays("result", V, F)
    assert (len(me.vertices), len(me.polygons), len(me.edges)) == (12, 12, 23)
    tris, _ = addon.mesh_io.read_loop_triangles(me)
    assert np.array_equal(tris, F)
