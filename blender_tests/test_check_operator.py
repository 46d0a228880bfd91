"""mesh.flatfit_check on a good sample, on every bad-input class a Blender mesh can hold, in
Object and Edit mode. Each bad input: {'CANCELLED'}, the right problem name, the offending
elements selected, and the mesh geometry unchanged."""

import math

import numpy as np
import pytest

import helpers

pytestmark = pytest.mark.blender

try:
    import bmesh
    import bpy
except ImportError:
    bpy = None


class ReportRecorder:
    """Stands in for the operator instance when execute() is called directly."""

    def __init__(self):
        self.reports = []

    def report(self, kind, message):
        self.reports.append((set(kind), message))


def run_check():
    """Runs mesh.flatfit_check and returns its result set.

    bpy.ops turns an ERROR report into RuntimeError and drops the returned set, so a failed
    check is seen twice: through bpy.ops (it must raise, carrying the message) and through a
    direct execute() call (it must return {'CANCELLED'} with one ERROR report)."""
    try:
        return bpy.ops.mesh.flatfit_check()
    except RuntimeError as err:
        ops_message = str(err)
    recorder = ReportRecorder()
    result = bpy.types.MESH_OT_flatfit_check.execute(recorder, bpy.context)
    assert [kind for kind, _ in recorder.reports] == [{'ERROR'}], recorder.reports
    assert recorder.reports[0][1] in ops_message
    return result


def verdict():
    return bpy.context.scene.flatfit.last_check


# --- bad inputs: (vertices, faces, problem, selected vertices, selected polygons) -------------
# Everything is selected before the check; None means "selection left unchanged" (problems that
# name no element: empty, closed).

def _hole():
    V, quads = helpers.grid(3, 3)
    del quads[4]  # the centre quad: inner loop 5-6-10-9
    return V, quads


def _two_components():
    V, quads = helpers.grid(2, 2)
    extra = np.array([[5, 0, 0], [6, 0, 0], [5, 1, 0]], dtype=float)
    return np.vstack([V, extra]), quads + [(9, 10, 11)]


def _nan():
    V, quads = helpers.grid(2, 2)
    V[4, 2] = math.nan
    return V, quads


def _cube():
    V = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], dtype=float)
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    return V, quads


BAD = {
    # vertices, faces, problem, expected selected vertices, expected selected polygons
    "no_geometry": (np.zeros((0, 3)), [], "empty", None, None),
    "vertices_only": (np.eye(3), [], "empty", None, None),
    "nan_coordinate": (*_nan(), "non_finite_coordinate", {4}, set()),
    "non_manifold_edge": (
        [(0, 0, 0), (1, 0, 0), (0.5, 1, 0), (0.5, -1, 0), (0.5, 0, 1)],
        [(0, 1, 2), (1, 0, 3), (0, 1, 4)], "non_manifold_edge", {0, 1, 2, 3, 4}, {0, 1, 2}),
    "non_manifold_vertex": (
        [(0, 0, 0), (1, 0, 0), (1, 1, 0), (-1, 0, 0), (-1, -1, 0)],
        [(0, 1, 2), (0, 3, 4)], "non_manifold_vertex", {0}, set()),
    "inconsistent_orientation": (
        [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)],
        [(0, 1, 2), (0, 3, 2)], "inconsistent_orientation", {0, 1, 2, 3}, {0, 1}),
    "closed_cube": (*_cube(), "closed", None, None),
    "hole": (*_hole(), "several_boundary_loops", {5, 6, 9, 10}, set()),
    "zero_area_face": (
        [(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, 0, 0)],
        [(0, 1, 2), (0, 3, 1)], "degenerate_face", {0, 1, 3}, {1}),
    "duplicate_face": (
        [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)],
        [(0, 1, 2), (1, 3, 2), (1, 3, 2)], "duplicate_face", {1, 2, 3}, {1, 2}),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_object_mode(addon, case):
    V, faces, problem, want_verts, want_polys = BAD[case]
    obj = helpers.make_object(case, V, faces)
    me = obj.data
    helpers.select_all(me)
    before = helpers.snapshot(me)
    n_polys = len(me.polygons)

    assert run_check() == {'CANCELLED'}
    v = verdict()
    assert v.checked and not v.valid
    assert v.problem == problem, v.message
    assert v.message and v.object_name == case
    assert helpers.same_geometry(before, helpers.snapshot(me))
    assert len(me.polygons) == n_polys
    sel_verts, sel_polys = helpers.selection(me)
    if want_verts is None:
        assert (sel_verts, sel_polys) == (set(range(len(me.vertices))), set(range(n_polys)))
    else:
        assert sel_verts == want_verts
        assert sel_polys == want_polys


@pytest.mark.parametrize("case", ["non_manifold_vertex", "duplicate_face", "hole"])
def test_bad_input_edit_mode(addon, case):
    V, faces, problem, want_verts, want_polys = BAD[case]
    obj = helpers.make_object(case, V, faces)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')  # the check must replace the user's selection
    assert run_check() == {'CANCELLED'}
    assert verdict().problem == problem
    bm = bmesh.from_edit_mesh(obj.data)
    assert {v.index for v in bm.verts if v.select} == want_verts
    assert {f.index for f in bm.faces if f.select} == want_polys
    if not want_polys:
        assert bpy.context.tool_settings.mesh_select_mode[0]
    bpy.ops.object.mode_set(mode='OBJECT')
    assert len(obj.data.polygons) == len(faces)


def test_good_sample(addon):
    V, faces = helpers.read_obj(helpers.sample_path("garment_tshirt_front_diffavatar.obj"))
    obj = helpers.make_object("tshirt", V, faces)
    before = helpers.snapshot(obj.data)
    assert run_check() == {'FINISHED'}
    v = verdict()
    assert v.valid and v.problem == "ok" and v.message == ""
    assert (v.num_vertices, v.num_faces) == (1047, 1972)
    assert v.num_edges == v.num_vertices + v.num_faces - 1  # disk: V - E + F = 1
    assert v.num_boundary_vertices > 0
    assert v.area == pytest.approx(helpers.mesh_triangle_area(V, faces), rel=1e-5)
    assert helpers.same_geometry(before, helpers.snapshot(obj.data))


def test_closed_sample(addon):
    V, faces = helpers.read_obj(helpers.sample_path("closed_shoe_bootie.obj"))
    helpers.make_object("bootie", V, faces)
    assert run_check() == {'CANCELLED'}
    assert verdict().problem == "closed"


def _bundled_samples():
    import os
    return sorted(f for f in os.listdir(helpers.SAMPLES_DIR) if f.endswith(".obj"))


@pytest.mark.parametrize("name", _bundled_samples())
def test_bundled_samples(addon, name):
    V, faces = helpers.read_obj(helpers.sample_path(name))
    helpers.make_object(name, V, faces)
    result = run_check()
    want = 'CANCELLED' if name.startswith("closed_") else 'FINISHED'
    assert result == {want}, verdict().message


def test_quad_mesh_is_triangulated(addon):
    V, quads = helpers.grid(4, 3)
    obj = helpers.make_object("quads", V, quads)
    before = helpers.snapshot(obj.data)
    assert run_check() == {'FINISHED'}
    v = verdict()
    assert v.valid
    assert (v.num_vertices, v.num_faces) == (20, 24)
    assert v.num_boundary_vertices == 14
    assert v.area == pytest.approx(1.0)
    assert len(obj.data.polygons) == 12  # the user's quads stay quads
    assert helpers.same_geometry(before, helpers.snapshot(obj.data))


def test_ngon_is_triangulated(addon):
    angles = np.linspace(0, 2 * np.pi, 7)[:-1]
    V = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(6)])
    helpers.make_object("hexagon", V, [tuple(range(6))])
    assert run_check() == {'FINISHED'}
    assert verdict().num_faces == 4


def test_world_coordinates(addon):
    V, quads = helpers.grid(2, 2)
    obj = helpers.make_object("scaled", V, quads)
    obj.scale = (2.0, 3.0, 1.0)
    obj.rotation_euler = (0.3, 0.2, 0.1)
    obj.location = (5.0, -1.0, 2.0)
    bpy.context.view_layer.update()
    assert run_check() == {'FINISHED'}
    v = verdict()
    assert v.area == pytest.approx(6.0)
    assert v.boundary_length == pytest.approx(2 * (2.0 + 3.0))
    M = np.array(obj.matrix_world)
    W = V @ M[:3, :3].T + M[:3, 3]
    assert v.diagonal == pytest.approx(np.linalg.norm(W.max(axis=0) - W.min(axis=0)))
    assert v.diagonal != pytest.approx(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def test_edit_mode_sees_unsaved_edits(addon):
    V, quads = helpers.grid(2, 2)
    obj = helpers.make_object("edited", V, quads)
    bpy.ops.object.mode_set(mode='EDIT')
    bm = bmesh.from_edit_mesh(obj.data)
    bm.verts.ensure_lookup_table()
    for v in bm.verts:
        v.co.x *= 2.0  # doubles the area, only in the edit-mesh
    bmesh.update_edit_mesh(obj.data)
    assert run_check() == {'FINISHED'}
    assert verdict().area == pytest.approx(2.0)
    assert obj.mode == 'EDIT'
    bpy.ops.object.mode_set(mode='OBJECT')
    assert len(obj.data.polygons) == 4


def test_edit_mode_nan_then_fix(addon):
    """The verdict follows the edit-mesh: a NaN in Edit mode fails, restoring it passes."""
    V, quads = helpers.grid(2, 2)
    obj = helpers.make_object("nan_edit", V, quads)
    bpy.ops.object.mode_set(mode='EDIT')
    bm = bmesh.from_edit_mesh(obj.data)
    bm.verts.ensure_lookup_table()
    bm.verts[4].co.z = math.nan
    bmesh.update_edit_mesh(obj.data)
    assert run_check() == {'CANCELLED'}
    assert verdict().problem == "non_finite_coordinate"
    bm = bmesh.from_edit_mesh(obj.data)
    assert [v.index for v in bm.verts if v.select] == [4]
    bm.verts.ensure_lookup_table()
    bm.verts[4].co.z = 0.0
    bmesh.update_edit_mesh(obj.data)
    assert run_check() == {'FINISHED'}


def test_native_module_missing(addon, monkeypatch):
    """Without the compiled module the check cancels with the fix, and the panel warns."""
    def missing():
        raise addon.core.NativeModuleMissing("flatfit's compiled module _flatfit_native is missing")

    monkeypatch.setattr(addon.core, "native", missing)
    V, quads = helpers.grid(1, 1)
    obj = helpers.make_object("no_native", V, quads)
    before = helpers.snapshot(obj.data)
    assert run_check() == {'CANCELLED'}
    assert verdict().problem == "error" and "_flatfit_native" in verdict().message
    assert helpers.same_geometry(before, helpers.snapshot(obj.data))
    panel = FakePanel()
    bpy.types.VIEW3D_PT_flatfit_main.draw(panel, bpy.context)
    assert any("Native module missing" in t for t in panel.texts())


def test_poll_needs_mesh_object(addon):
    bpy.context.view_layer.objects.active = None
    assert not bpy.ops.mesh.flatfit_check.poll()
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    bpy.context.scene.collection.objects.link(cam)
    bpy.context.view_layer.objects.active = cam
    assert not bpy.ops.mesh.flatfit_check.poll()


def test_max_strain_property(addon):
    settings = bpy.context.scene.flatfit
    prop = settings.bl_rna.properties["max_strain"]
    assert prop.subtype == 'PERCENTAGE'
    assert settings.max_strain == pytest.approx(5.0)
    settings.max_strain = 100.0
    assert settings.max_strain == pytest.approx(50.0)  # clamped to the range of every interface
    settings.max_strain = 5.0
    assert addon.core.strain_fraction(settings.max_strain) == pytest.approx(0.05)


class FakeLayout:
    """Stands in for bpy.types.UILayout (none exists headless): records every call."""

    def __init__(self, log):
        self.__dict__["log"] = log

    def __getattr__(self, name):
        def call(*args, **kwargs):
            self.log.append((name, args, kwargs))
            return FakeLayout(self.log)
        return call

    def __setattr__(self, name, value):
        self.log.append(("set " + name, (value,), {}))


class FakePanel:
    def __init__(self):
        self.log = []
        self.layout = FakeLayout(self.log)

    def texts(self):
        return [kw.get("text", "") for name, args, kw in self.log if name == "label"]


def test_loose_parts_are_separate_patches(addon):
    """Two loose parts (no seam needed) are two patches, each checked on its own."""
    obj = helpers.make_object("two_parts", *_two_components())
    assert bpy.ops.mesh.flatfit_check() == {'FINISHED'}
    v = verdict()
    assert v.valid and v.num_patches == 2 and v.num_faces == 8 + 1


def test_bad_patch_among_several_names_it(addon):
    """A hole in one of two loose parts: the message names the patch, its vertices are selected."""
    V, quads = _hole()
    extra = np.array([[5, 0, 0], [6, 0, 0], [5, 1, 0]], dtype=float)
    obj = helpers.make_object("parts", np.vstack([V, extra]), quads + [(16, 17, 18)])
    helpers.select_all(obj.data)
    before = helpers.snapshot(obj.data)
    assert run_check() == {'CANCELLED'}
    assert verdict().problem == "several_boundary_loops"
    assert verdict().message.startswith("parts piece 1:"), verdict().message
    assert helpers.selection(obj.data)[0] == {5, 6, 9, 10}
    assert helpers.same_geometry(before, helpers.snapshot(obj.data))


@pytest.mark.parametrize("case", ["good", "hole"])
def test_panel_draws(addon, case):
    if case == "good":
        V, faces = helpers.grid(2, 2)
    else:
        V, faces = BAD[case][:2]
    helpers.make_object(case, V, faces)
    panel_cls = bpy.types.VIEW3D_PT_flatfit_main
    assert panel_cls.bl_category == "Flatfit"
    assert (panel_cls.bl_space_type, panel_cls.bl_region_type) == ('VIEW_3D', 'UI')

    before = FakePanel()
    panel_cls.draw(before, bpy.context)
    assert "Not checked yet" in before.texts()
    assert any(name == "operator" and args[0] == "mesh.flatfit_check" for name, args, _ in before.log)
    fit_panel = FakePanel()
    bpy.types.VIEW3D_PT_flatfit_fit.draw(fit_panel, bpy.context)
    assert any(name == "prop" and args[1] == "max_strain" for name, args, _ in fit_panel.log)

    run_check()
    after = FakePanel()
    panel_cls.draw(after, bpy.context)
    texts = after.texts()
    if case == "good":
        assert "Valid patch" in texts and "8" in texts  # 8 triangles
    else:
        assert "Several boundary loops" in texts
