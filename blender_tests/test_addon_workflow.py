"""The add-on as designers use it (issue 7) and its safety under failure (issue 9 item 5):
several patches along seams, output options (Keep Original, normalised UV, pattern object),
presets, the display switch, units, modifiers, kept custom data, the batch script, and every
way a run can end early without leaving a mesh half-written."""

import json
import os
import re
import subprocess

import numpy as np
import pytest

import helpers
from test_check_operator import BAD, FakePanel
from test_fit_operators import (_with_old_results, assert_same_state, full_state, paraboloid,
                                run_op, world_positions)

pytestmark = pytest.mark.blender

try:
    import bpy
except ImportError:
    bpy = None


# --- helpers ------------------------------------------------------------------------------------

def loop_triangles(me):
    me.calc_loop_triangles()
    n = len(me.loop_triangles)
    verts = np.empty(3 * n, dtype=np.int64)
    loops = np.empty(3 * n, dtype=np.int64)
    me.loop_triangles.foreach_get("vertices", verts)
    me.loop_triangles.foreach_get("loops", loops)
    return verts.reshape(n, 3), loops.reshape(n, 3)


def loop_uv(me, name="Pattern"):
    uv = np.empty(2 * len(me.loops), dtype=np.float32)
    me.uv_layers[name].data.foreach_get("uv", uv)
    return uv.reshape(-1, 2).astype(np.float64)


def corner_strain(obj, scale=1.0):
    """Strain of every triangle edge, recomputed from the world positions and the per-corner
    UVs of "Pattern" (times `scale`): works for one patch and for several."""
    V = world_positions(obj)
    tv, tl = loop_triangles(obj.data)
    uv = loop_uv(obj.data) * scale
    out = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        lv = np.linalg.norm(V[tv[:, a]] - V[tv[:, b]], axis=1)
        lu = np.linalg.norm(uv[tl[:, a]] - uv[tl[:, b]], axis=1)
        out.append(np.abs(lv / lu - 1.0))
    return np.concatenate(out)


def two_patch_object(name="panels", n=8):
    """A gently curved n x n/2 quad grid with a seam down the middle (x = 0.5): two patches."""
    V, quads = helpers.grid(n, n // 2, 1.0)
    V[:, 2] = 0.2 * (V[:, 0] - 0.5) ** 2 + 0.1 * V[:, 1] ** 2
    obj = helpers.make_object(name, V, quads)
    me = obj.data
    ev = np.empty(2 * len(me.edges), dtype=np.int64)
    me.edges.foreach_get("vertices", ev)
    ev = ev.reshape(-1, 2)
    seam = np.all(np.isclose(V[ev][:, :, 0], 0.5), axis=1)
    me.edges.foreach_set("use_seam", seam)
    seam_vertices = np.flatnonzero(np.isclose(V[:, 0], 0.5))
    return obj, seam_vertices


def piece_uv_sets(obj):
    """Per patch (by the triangles' x side), the set of UV points of its corners."""
    tv, tl = loop_triangles(obj.data)
    uv = loop_uv(obj.data)
    V = world_positions(obj)
    right = V[tv].mean(axis=1)[:, 0] > 0.5
    return [uv[tl[~right]].reshape(-1, 2), uv[tl[right]].reshape(-1, 2)]


def boxes_disjoint(a, b):
    return (a.max(axis=0) < b.min(axis=0)).any() or (b.max(axis=0) < a.min(axis=0)).any()


# --- several patches ----------------------------------------------------------------------------

def test_two_patches_along_a_seam(addon):
    obj, seam = two_patch_object()
    before_world = world_positions(obj)
    settings = bpy.context.scene.flatfit
    settings.create_pattern = True
    result, message = run_op("flatfit_fit")
    assert result == {'FINISHED'}, message
    fit = settings.last_fit
    assert fit.num_patches == 2

    # The seam vertices are still shared (one vertex each, the mesh is unchanged in topology)
    # and have not moved.
    assert len(obj.data.vertices) == len(before_world)
    assert np.array_equal(world_positions(obj)[seam], before_world[seam])
    # Strain from the written UV map and positions, every edge of both pieces.
    strain = corner_strain(obj)
    assert strain.max() <= 0.05 + 1e-6 and abs(strain.max() - fit.max_strain) <= 1e-6
    # Two pieces laid out without overlap.
    left, right = piece_uv_sets(obj)
    assert boxes_disjoint(left, right)
    assert list(obj.data["flatfit_patches"]) == ["panels piece 1", "panels piece 2"]

    # The pattern object: one piece per patch, named after it, flat, coloured, beside the model.
    pattern = bpy.data.objects["panels Pattern"]
    assert [g.name for g in pattern.vertex_groups] == ["panels piece 1", "panels piece 2"]
    assert list(pattern.data["flatfit_pieces"]) == ["panels piece 1", "panels piece 2"]
    pv = helpers.snapshot(pattern.data)["co"].reshape(-1, 3)
    assert np.all(pv[:, 2] == 0.0)
    assert len(pv) == len(obj.data.vertices) + len(seam)  # seam vertices once per piece
    assert pattern.data.color_attributes.active_color.name == "Strain"
    piece = np.empty(len(pattern.data.polygons), dtype=np.int32)
    pattern.data.attributes["flatfit_piece"].data.foreach_get("value", piece)
    assert sorted(set(piece.tolist())) == [0, 1]
    assert pattern.matrix_world.translation.x > before_world[:, 0].max()


def test_darts_marked_as_seams_open_in_the_pattern(addon, tmp_path):
    """Seams that start on the boundary and end inside a patch are darts: the fit cuts the patch
    open along them, keeps them sewn in 3D and lets them open in the UV map; a doubly curved
    cap then fits far closer (measured on this cap at 5 %: E / diagonal 1.7e-5 against 1.3e-3
    without). The export labels and notches each dart."""
    import test_patches
    V, F, darts = test_patches._cap_with_darts()
    quads = [(int(a), int(b), int(c), int(d)) for a, b, c, d in helpers.grid(12, 12, 2.0)[1]]
    settings = bpy.context.scene.flatfit
    errors = {}
    for name, marked in (("cap", []), ("cap darts", darts)):
        obj = helpers.make_object(name, V, quads)
        if len(marked):
            addon.mesh_io.mark_seams(obj.data, [marked])
        before_world = world_positions(obj)
        result, message = run_op("flatfit_fit")
        assert result == {'FINISHED'}, message
        fit = settings.last_fit
        assert fit.num_patches == 1
        assert len(obj.data.vertices) == len(V)  # the mesh keeps its vertices: the cut is in the UV map
        if len(marked):  # sewn in 3D: the darts' vertices are boundary, they stay
            assert np.array_equal(world_positions(obj)[np.unique(darts)], before_world[np.unique(darts)])
        assert fit.max_principal_strain <= 0.05
        errors[name] = fit.shape_error_over_diagonal
        if len(marked):  # the export: one label per dart, notches on both legs
            svg = str(tmp_path / "cap.svg")
            assert bpy.ops.mesh.flatfit_export_pattern(filepath=svg, write_dxf=False, write_pdf=False) == {'FINISHED'}
            text = open(svg, encoding="utf-8").read()
            labels = text[text.index('<g id="labels"'):]
            assert [m for m in re.findall(r">([A-Z]+)</text>", labels[:labels.index("</g>")])] == ["A", "B", "C", "D"]
    assert errors["cap darts"] < 0.1 * errors["cap"]


def test_pieces_named_after_materials(addon):
    obj, _ = two_patch_object("named")
    me = obj.data
    for name in ("Front", "Back"):
        me.materials.append(bpy.data.materials.new(name))
    centre_x = np.array([p.center.x for p in me.polygons])
    me.polygons.foreach_set("material_index", (centre_x > 0.5).astype(np.int32))
    assert run_op("flatfit_fl_mesh")[0] == {'FINISHED'}
    assert list(me["flatfit_patches"]) == ["Front", "Back"]
    assert bpy.ops.mesh.flatfit_pattern_object() == {'FINISHED'}
    assert [g.name for g in bpy.data.objects["named Pattern"].vertex_groups] == ["Front", "Back"]


def test_two_patch_fit_and_undo(addon):
    obj, _ = two_patch_object("undo2")
    bpy.context.scene.flatfit.max_strain = 0.1  # both patches are within 0.2 % as they are
    before = full_state(obj.data)
    bpy.ops.ed.undo_push(message="before flatfit")
    assert run_op("flatfit_fit", undo=True)[0] == {'FINISHED'}
    assert not helpers.same_geometry(before, helpers.snapshot(obj.data))
    bpy.ops.ed.undo()
    assert_same_state(before, full_state(bpy.data.objects["undo2"].data))


# --- output options -----------------------------------------------------------------------------

def test_keep_original_writes_a_new_object(addon):
    V, quads = paraboloid(6)
    obj = helpers.make_object("orig", V, quads)
    before = full_state(obj.data)
    bpy.context.scene.flatfit.keep_original = True
    result, message = run_op("flatfit_fit")
    assert result == {'FINISHED'}, message
    assert_same_state(before, full_state(obj.data))
    new = bpy.data.objects["orig Fitted"]
    assert new.data != obj.data and bpy.context.active_object == new
    assert bpy.context.scene.flatfit.last_fit.object_name == "orig Fitted"
    assert corner_strain(new).max() <= 0.05 + 1e-6
    assert world_positions(new)[:, 0].min() > world_positions(obj)[:, 0].max()  # beside it


def test_normalised_uv(addon):
    V, quads = paraboloid(6)
    obj = helpers.make_object("norm", V, quads)
    bpy.context.scene.flatfit.uv_mode = 'NORMALISED'
    assert run_op("flatfit_fit")[0] == {'FINISHED'}
    uv = loop_uv(obj.data)
    assert uv.min() >= 0.0 and uv.max() <= 1.0 + 1e-6 and uv.max() == pytest.approx(1.0, abs=1e-6)
    scale = obj.data["flatfit_uv_scale"]
    assert scale > 1.0  # the patch is 2 units wide
    assert corner_strain(obj, scale).max() <= 0.05 + 1e-6
    # The pattern object is at true scale even so.
    assert bpy.ops.mesh.flatfit_pattern_object() == {'FINISHED'}
    pv = helpers.snapshot(bpy.data.objects["norm Pattern"].data)["co"].reshape(-1, 3)
    assert np.ptp(pv[:, :2], axis=0).max() == pytest.approx(scale, rel=1e-5)


def test_pattern_object_needs_a_fit(addon):
    V, quads = paraboloid(4)
    obj = helpers.make_object("unfitted", V, quads)
    before = full_state(obj.data)
    with pytest.raises(RuntimeError, match="no UV map \"Pattern\""):
        bpy.ops.mesh.flatfit_pattern_object()
    assert_same_state(before, full_state(obj.data))
    assert len(bpy.data.objects) == 1


def test_existing_data_is_kept(addon):
    V, quads = paraboloid(6)
    obj = helpers.make_object("data", V, quads)
    me = obj.data
    uv = me.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", np.linspace(0, 1, 2 * len(me.loops), dtype=np.float32))
    col = me.color_attributes.new("Paint", 'BYTE_COLOR', 'CORNER')
    col.data.foreach_set("color", np.full(4 * len(me.loops), 0.5, dtype=np.float32))
    w = me.attributes.new("weight", 'FLOAT', 'POINT')
    w.data.foreach_set("value", np.arange(len(me.vertices), dtype=np.float32))
    before = full_state(me)
    result, message = run_op("flatfit_fit")
    assert result == {'FINISHED'}, message
    after = full_state(me)
    assert np.array_equal(before["uv"]["UVMap"], after["uv"]["UVMap"])
    for name in ("Paint", "weight"):
        assert np.array_equal(before["attributes"][name][2], after["attributes"][name][2])
    assert "nothing dropped" in bpy.context.scene.flatfit.last_fit.notes


def test_material_presets_and_method(addon):
    s = bpy.context.scene.flatfit
    assert s.material == 'COTTON' and s.max_strain == pytest.approx(5.0)
    s.material = 'LEATHER'
    assert s.max_strain == pytest.approx(1.0)
    s.material = 'NEOPRENE'
    assert s.max_strain == pytest.approx(10.0)
    s.max_strain = 7.0
    assert s.material == 'CUSTOM'
    s.max_strain = 5.0
    assert s.material == 'COTTON'
    op = bpy.types.MESH_OT_flatfit_fit
    for method, native_name in (('AUTO', "auto"), ('DIRECT', "direct"), ('MULTISCALE', "multiscale")):
        s.method = method
        assert op.fit_kwargs(op, s)["method"] == native_name
    s.method = 'AUTO'


def test_display_switch(addon):
    V, quads = paraboloid(4)
    obj = helpers.make_object("show", V, quads)
    assert run_op("flatfit_fit")[0] == {'FINISHED'}
    s = bpy.context.scene.flatfit
    s.display = 'FIT_ERROR'
    assert obj.data.color_attributes.active_color.name == "Fit Error"
    s.display = 'STRAIN'
    assert obj.data.color_attributes.active_color.name == "Strain"


def test_lengths_in_scene_units(addon):
    V, quads = paraboloid(4)
    helpers.make_object("units", V, quads)
    assert run_op("flatfit_fit")[0] == {'FINISHED'}
    units = bpy.context.scene.unit_settings
    s = bpy.context.scene.flatfit
    assert s.bl_rna.properties["piece_spacing"].unit == 'LENGTH'
    saved = (units.system, units.scale_length, units.length_unit)
    try:
        units.system, units.scale_length, units.length_unit = 'METRIC', 0.001, 'MILLIMETERS'
        panel = FakePanel()
        bpy.types.VIEW3D_PT_flatfit_results.draw(panel, bpy.context)
        texts = panel.texts()
        fit = s.last_fit
        to_metres = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "µm": 1e-6}

        def shown_metres(text):
            number, unit = text.split()
            return float(number) * to_metres[unit]

        # 1 Blender unit = 1 mm here; shown in mm, or a smaller unit where mm would read 0.0x.
        i = texts.index("Mean dist. E")
        assert shown_metres(texts[i + 1]) == pytest.approx(fit.shape_error * 0.001, rel=1e-3)
        i = texts.index("Max dist.")
        assert shown_metres(texts[i + 1]) == pytest.approx(fit.max_distance * 0.001, rel=1e-3)
        assert texts[i + 1].endswith(" mm") == (fit.max_distance >= 0.1)
        units.length_unit = 'CENTIMETERS'
        panel = FakePanel()
        bpy.types.VIEW3D_PT_flatfit_results.draw(panel, bpy.context)
        assert shown_metres(panel.texts()[i + 1]) == pytest.approx(fit.max_distance * 0.001, rel=1e-3)
    finally:
        units.system, units.scale_length = saved[:2]
        units.length_unit = saved[2]


# --- modifiers ----------------------------------------------------------------------------------

def test_modifiers_in_place_refused_keep_original_uses_evaluated(addon):
    V, quads = paraboloid(4)
    obj = helpers.make_object("modded", V, quads)
    obj.modifiers.new("Subdivision", 'SUBSURF').levels = 1
    before = full_state(obj.data)
    result, message = run_op("flatfit_fit")
    assert result == {'CANCELLED'} and "modifiers (Subdivision)" in message and "Keep Original" in message
    assert_same_state(before, full_state(obj.data))

    bpy.context.scene.flatfit.keep_original = True
    result, message = run_op("flatfit_fit")
    assert result == {'FINISHED'}, message
    assert_same_state(before, full_state(obj.data))
    new = bpy.data.objects["modded Fitted"]
    assert len(new.modifiers) == 0 and len(new.data.polygons) == 4 * len(obj.data.polygons)
    assert "modifiers (Subdivision) applied" in bpy.context.scene.flatfit.last_fit.notes
    assert corner_strain(new).max() <= 0.05 + 1e-6


def test_shape_keys_in_place_refused(addon):
    V, quads = paraboloid(4)
    obj = helpers.make_object("keys", V, quads)
    obj.shape_key_add(name="Basis")
    before = full_state(obj.data)
    result, message = run_op("flatfit_fit")
    assert result == {'CANCELLED'} and "shape keys" in message
    assert_same_state(before, full_state(obj.data))


# --- bad input for every data-changing operator -------------------------------------------------

@pytest.mark.parametrize("op", ["flatfit_fl_mesh", "flatfit_fit", "flatfit_pattern_object"])
@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_cancels_and_keeps_mesh(addon, op, case):
    V, faces, *_ = BAD[case]
    obj = helpers.make_object(case, V, faces)
    before = full_state(obj.data)
    result, message = run_op(op)
    assert result == {'CANCELLED'} and message, message
    # Unchanged but for the selection (the offending elements are selected).
    assert_same_state(without_selection(before), without_selection(full_state(obj.data)))
    assert not bpy.context.scene.flatfit.last_fit.done


def without_selection(state):
    state["attributes"] = {k: v for k, v in state["attributes"].items() if not k.startswith(".select")}
    return state


def test_bad_patch_among_several_cancels_fit_and_names_it(addon):
    V, quads = helpers.grid(3, 3)
    del quads[4]  # a hole in the first part
    extra = np.array([[5, 0, 0], [6, 0, 0], [5, 1, 0]], dtype=float)
    obj = helpers.make_object("parts", np.vstack([V, extra]), quads + [(16, 17, 18)])
    before = full_state(obj.data)
    result, message = run_op("flatfit_fit")
    assert result == {'CANCELLED'} and "parts piece 1:" in message, message
    assert bpy.context.scene.flatfit.last_check.problem == "several_boundary_loops"
    assert helpers.selection(obj.data)[0] == {5, 6, 9, 10}
    assert_same_state(without_selection(before), without_selection(full_state(obj.data)))


def test_keep_original_in_edit_mode(addon):
    V, quads = paraboloid(4)
    obj = helpers.make_object("editing", V, quads)
    before = full_state(obj.data)
    bpy.context.scene.flatfit.keep_original = True
    bpy.ops.object.mode_set(mode='EDIT')
    result, message = run_op("flatfit_fit")
    assert result == {'FINISHED'}, message
    assert obj.mode == 'EDIT' and bpy.context.active_object == obj
    bpy.ops.object.mode_set(mode='OBJECT')
    assert_same_state(without_selection(before), without_selection(full_state(obj.data)))
    assert corner_strain(bpy.data.objects["editing Fitted"]).max() <= 0.05 + 1e-6


# --- a run that ends early never leaves a mesh half-written -------------------------------------

def test_failure_while_writing_restores_everything(addon, monkeypatch):
    mesh_io = addon.mesh_io
    real = mesh_io.write_point_scalars
    calls = []

    def fails_second_time(me, name, values):
        calls.append(name)
        if len(calls) == 2:
            raise RuntimeError("disk on fire")
        return real(me, name, values)

    monkeypatch.setattr(mesh_io, "write_point_scalars", fails_second_time)
    V, quads = paraboloid(6)
    obj = helpers.make_object("halfway", V, quads)
    _with_old_results(obj)
    before = full_state(obj.data)
    result, message = run_op("flatfit_fit")
    assert result == {'CANCELLED'} and "disk on fire" in message
    assert len(calls) == 2  # positions, UV and one attribute were written, then undone
    assert_same_state(before, full_state(obj.data))


def test_native_exception_leaves_mesh_unchanged(addon, monkeypatch):
    def out_of_memory(V, F, options, progress):
        progress("fit", 0.5, 0, 1)
        raise MemoryError("std::bad_alloc")

    monkeypatch.setattr(addon.core, "_native_fit", out_of_memory)
    obj, _ = two_patch_object("oom")
    _with_old_results(obj)
    before = full_state(obj.data)
    result, message = run_op("flatfit_fit")
    assert result == {'CANCELLED'} and "MemoryError" in message and "unchanged" in message
    assert_same_state(before, full_state(obj.data))


class FakeEvent:
    def __init__(self, type, value='NOTHING'):
        self.type, self.value = type, value


def modal_op(addon, method="direct"):
    class Op(addon.operators.FitOperatorBase):
        bl_label = "Fit Flattenable"

        def __init__(self):
            self.method = method
            self.reports = []

        def report(self, kind, message):
            self.reports.append((set(kind), message))

    return Op()


def start_modal(addon, op, slow=0.0):
    """Starts the background job the way invoke() does (registered as running)."""
    op._job = op.prepare(bpy.context)
    assert op._job is not None, op.reports
    op._timer = None
    if slow:
        real = op._job.progress

        def progress(*args):
            import time
            time.sleep(slow)
            return real(*args)

        op._job.progress = progress
    op.start_job(op._job)
    return op._job


def finish_modal(op):
    op._job.join(120)
    return op.modal(bpy.context, FakeEvent('TIMER'))


def test_cancel_in_background_leaves_mesh_unchanged(addon):
    obj, _ = two_patch_object("esc")
    _with_old_results(obj)
    before = full_state(obj.data)
    op = modal_op(addon)
    start_modal(addon, op, slow=0.01)
    assert op.modal(bpy.context, FakeEvent('ESC', 'PRESS')) == {'RUNNING_MODAL'}
    assert finish_modal(op) == {'CANCELLED'}
    assert op.reports == [({'INFO'}, "Fit Flattenable cancelled: the mesh is unchanged")]
    assert_same_state(before, full_state(obj.data))


def test_object_deleted_while_fitting(addon):
    V, quads = paraboloid(6)
    obj = helpers.make_object("doomed", V, quads)
    keep = helpers.make_object("bystander", V, quads)
    keep_before = full_state(keep.data)
    bpy.context.view_layer.objects.active = obj
    op = modal_op(addon)
    start_modal(addon, op)
    bpy.data.objects.remove(obj)
    assert finish_modal(op) == {'CANCELLED'}
    assert "deleted" in op.reports[-1][1]
    assert_same_state(keep_before, full_state(keep.data))
    assert not bpy.context.scene.flatfit.last_fit.done


def test_object_renamed_while_fitting(addon):
    V, quads = paraboloid(6)
    obj = helpers.make_object("before_name", V, quads)
    op = modal_op(addon)
    start_modal(addon, op)
    obj.name = "after_name"
    assert finish_modal(op) == {'FINISHED'}, op.reports
    assert bpy.context.scene.flatfit.last_fit.object_name == "after_name"
    assert corner_strain(obj).max() <= 0.05 + 1e-6


def test_two_fits_at_once(addon):
    V, quads = paraboloid(6)
    first = helpers.make_object("first", V, quads)
    op = modal_op(addon)
    job = start_modal(addon, op, slow=0.01)
    second = helpers.make_object("second", V, quads)
    before = full_state(second.data)
    result, message = run_op("flatfit_fit")
    assert result == {'CANCELLED'} and "already fitting first" in message
    assert_same_state(before, full_state(second.data))
    assert job.running or job.result is not None
    assert finish_modal(op) == {'FINISHED'}, op.reports
    assert bpy.context.scene.flatfit.last_fit.object_name == "first"
    assert corner_strain(first).max() <= 0.05 + 1e-6
    bpy.context.view_layer.objects.active = second
    assert run_op("flatfit_fit")[0] == {'FINISHED'}  # free again once the first is done


def test_loading_another_file_mid_run(addon, tmp_path):
    V, quads = paraboloid(6)
    helpers.make_object("loaded", V, quads)
    path = str(tmp_path / "other.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    obj = bpy.context.active_object
    op = modal_op(addon)
    job = start_modal(addon, op, slow=0.01)
    bpy.ops.wm.open_mainfile(filepath=path)
    assert job.stale and not job.running  # the load_pre handler cancelled it
    assert op.modal(bpy.context, FakeEvent('TIMER')) == {'CANCELLED'}
    assert "another file was loaded" in op.reports[-1][1]
    reopened = bpy.data.objects["loaded"]
    assert "Pattern" not in reopened.data.uv_layers
    assert not addon.operators._RUNNING
    del obj


# --- batch --------------------------------------------------------------------------------------

def _run_batch(tmp_path, *args):
    env = dict(os.environ)
    for key in ("BLENDER_USER_CONFIG", "BLENDER_USER_SCRIPTS", "BLENDER_USER_DATAFILES"):
        env.setdefault(key, str(tmp_path / key.lower()))
    script = os.path.join(helpers.REPO_ROOT, "samples", "batch_fit.py")
    cmd = [bpy.app.binary_path, "--background", "--factory-startup", str(tmp_path / "in.blend"),
           "--python-exit-code", "1", "--python", script, "--", *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)


def test_batch_script(addon, tmp_path):
    obj, seam = two_patch_object("Panels")
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "in.blend"), copy=True)
    out, obj_path, report = tmp_path / "out.blend", tmp_path / "out.obj", tmp_path / "r.json"
    run = _run_batch(tmp_path, "--object", "Panels", "--max-strain", "0.05", "--out", str(out),
                     "--obj", str(obj_path), "--report", str(report), "--pattern-object")
    assert run.returncode == 0, run.stdout + run.stderr
    assert re.search(r"flatfit: \d+ % \(.*\), patch [12] of 2", run.stdout), run.stdout  # progress lines
    assert out.is_file() and obj_path.is_file() and report.is_file()
    figures = json.loads(report.read_text())
    assert figures["max_strain"] <= 0.05 + 1e-6 and figures["patches"] == ["Panels piece 1",
                                                                           "Panels piece 2"]
    text = obj_path.read_text()
    assert text.count("\ng ") == 2 and text.count("\nv ") + text.startswith("v ") == len(obj.data.vertices)

    bad = _run_batch(tmp_path, "--object", "Nope", "--out", str(tmp_path / "x.blend"))
    assert bad.returncode == 2
    assert "no object named 'Nope'" in bad.stderr and "Panels" in bad.stderr
    assert not (tmp_path / "x.blend").exists()

    woven = _run_batch(tmp_path, "--object", "Panels", "--warp", "1%", "--weft", "0.03", "--shear", "8",
                       "--out", str(out), "--report", str(report))
    assert woven.returncode == 0, woven.stdout + woven.stderr
    figures = json.loads(report.read_text())["woven"]
    assert figures["max_warp"] <= 0.01 + 1e-5 and figures["max_weft"] <= 0.03 + 1e-5
    assert figures["max_shear_degrees"] <= 8 + 1e-3
    bad = _run_batch(tmp_path, "--object", "Panels", "--shear", "60", "--out", str(tmp_path / "x.blend"))
    assert bad.returncode == 2 and "--shear" in bad.stderr


def upright_panel(name, facing, size=0.6):
    """A garment-like panel in the x-z plane of a default scene (Z up), curved around Z, its
    front facing -Y (facing=-1, a front panel) or +Y (facing=+1, a back panel); centimetres of
    a body in metres. Wider at the bottom, so that up and down differ."""
    V, quads = helpers.grid(10, 14, 1.0)
    x = (V[:, 0] - 0.5) * size * (1.2 - 0.4 * V[:, 1])  # tapers toward the top
    z = 1.0 + V[:, 1] * size
    y = facing * (0.12 - 0.3 * x ** 2)  # bulges toward the side it faces
    if facing > 0:  # seen from behind the winding turns: keep the normals outward
        quads = [q[::-1] for q in quads]
    return helpers.make_object(name, np.column_stack([x, y, z]), quads)


def test_pattern_pieces_are_upright_as_they_hang_on_the_model(addon):
    """The Pattern UV map's +v is the model's up (the scene's Z, in each piece's plane) within
    10 degrees, for a front and a back panel: a back panel is not laid upside down."""
    for name, facing in (("Front", -1), ("Back", 1)):
        obj = upright_panel(name, facing)
        result, message = run_op("flatfit_fit")
        assert result == {'FINISHED'}, message
        V = world_positions(obj)
        tv, tl = loop_triangles(obj.data)
        uv = np.zeros((len(V), 2))
        uv[tv.reshape(-1)] = loop_uv(obj.data)[tl.reshape(-1)]
        # The direction in the pattern along which the model's height grows (least squares).
        A = np.column_stack([uv, np.ones(len(uv))])
        g = np.linalg.lstsq(A, V[:, 2], rcond=None)[0][:2]
        angle = np.degrees(np.arctan2(g[0], g[1]))  # 0: height grows along +v
        assert abs(angle) < 10, (name, angle)
        # Seen from the front of the fabric: the model's right (+x for the front, -x for the
        # back) is the pattern's +u.
        gx = np.linalg.lstsq(A, V[:, 0], rcond=None)[0][:2]
        assert np.sign(gx[0]) == -facing, (name, gx)


def test_batch_obj_overlays_the_obj_it_was_imported_from(addon, tmp_path):
    """An OBJ (Y up) imported with Blender's defaults, fitted by the batch script: its --obj has
    the input's boundary vertices where the input has them, to the single precision Blender
    keeps (its importer's float rotation moves a coordinate by up to 4.4e-8 times the others),
    so the two files overlay (before: the output lay in Blender's Z-up frame, a gap of twice the
    diagonal)."""
    V, quads = helpers.grid(8, 6, 40.0)  # a panel of 40 x 40 units, curved, Y up
    V = np.column_stack([V[:, 0] - 20.0, 120.0 + V[:, 1], 0.002 * (V[:, 0] - 20.0) ** 2])
    patch = tmp_path / "panel.obj"
    tris = helpers.triangles_of(quads)
    patch.write_text("".join(f"v {x:.6g} {y:.6g} {z:.6g}\n" for x, y, z in V)
                     + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in tris))
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    obj = helpers.import_obj(str(patch))
    obj.name = "Panel"
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "in.blend"), copy=True)
    out = tmp_path / "out.obj"
    run = _run_batch(tmp_path, "--object", "Panel", "--max-strain", "0.05", "--out",
                     str(tmp_path / "out.blend"), "--obj", str(out))
    assert run.returncode == 0, run.stdout + run.stderr
    V_in, faces_in = helpers.read_obj(str(patch))
    V_out, _ = helpers.read_obj(str(out))
    edges = {}
    for f in faces_in:
        for a, b in zip(f, f[1:] + f[:1]):
            edges[tuple(sorted((a, b)))] = edges.get(tuple(sorted((a, b))), 0) + 1
    boundary = sorted({v for e, n in edges.items() if n == 1 for v in e})
    diagonal = float(np.linalg.norm(V_in.max(axis=0) - V_in.min(axis=0)))
    for b in boundary:
        assert np.min(np.linalg.norm(V_out - V_in[b], axis=1)) <= 1e-6 * diagonal
    flatfit = os.path.join(helpers.REPO_ROOT, "build", "flatfit")
    metrics = subprocess.run([flatfit, "metrics", str(patch), str(out)], capture_output=True, text=True)
    assert metrics.returncode == 0, metrics.stderr
    figures = json.loads(metrics.stdout)
    assert figures["boundary_gap_over_diagonal"] <= 1e-6
    assert figures["shape_error_over_diagonal"] < 0.01


def test_batch_script_options(addon, tmp_path):
    two_patch_object("Panels")
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "in.blend"), copy=True)
    report = tmp_path / "r.json"
    run = _run_batch(tmp_path, "--object", "Panels", "--max-strain", "5%", "--out",
                     str(tmp_path / "out.blend"), "--report", str(report), "--method", "direct",
                     "--perturbations", "0", "--constrained-stages", "0", "--remesh-levels", "2",
                     "--inflation-levels", "1")
    assert run.returncode == 0, run.stdout + run.stderr
    figures = json.loads(report.read_text())
    assert figures["settings"] == {"perturbations": 0, "seed": 1, "constrained_stages": 0,
                                   "remesh_levels": 2, "inflation_levels": 1}
    assert figures["max_strain"] <= 0.05 + 1e-6
    assert figures["strain_limit"] == pytest.approx(0.05)  # "5%"

    bad = _run_batch(tmp_path, "--object", "Panels", "--out", str(tmp_path / "x.blend"),
                     "--constrained-stages", "-1")
    assert bad.returncode == 2 and "--constrained-stages must be 0 or more" in bad.stderr
    assert not (tmp_path / "x.blend").exists()
    bad = _run_batch(tmp_path, "--object", "Panels", "--out", str(tmp_path / "x.blend"),
                     "--max-strain", "5")
    assert bad.returncode == 2, bad.stdout + bad.stderr
    assert "--max-strain: '5' is out of range" in bad.stderr
    assert "a fraction between 0.0001 and 0.5, e.g. 0.05 for 5 %" in bad.stderr
    assert not (tmp_path / "x.blend").exists()


def test_batch_script_fit_failure(addon, tmp_path):
    V = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], dtype=float)
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    helpers.make_object("Box", V, quads)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "in.blend"), copy=True)
    run = _run_batch(tmp_path, "--object", "Box", "--out", str(tmp_path / "x.blend"))
    assert run.returncode == 1
    assert "fitting Box failed" in run.stderr and "closed" in run.stderr.lower()
    assert not (tmp_path / "x.blend").exists()


# --- a fit that changes the connectivity (method "multiscale") ----------------------------------

def test_remeshed_result_replaces_the_mesh(addon, monkeypatch):
    from test_patches import remeshing_fit

    monkeypatch.setattr(addon.core, "_native_fit", remeshing_fit(addon.core._native_fit))
    obj, seam = two_patch_object("remesh")
    obj.data.uv_layers.new(name="UVMap")
    before = full_state(obj.data)
    before_world = world_positions(obj)
    mesh_name = obj.data.name
    n_tris = 2 * len(obj.data.polygons)
    bpy.ops.ed.undo_push(message="before flatfit")
    result, message = run_op("flatfit_fit", undo=True)
    assert result == {'FINISHED'}, message
    me = obj.data
    fit = bpy.context.scene.flatfit.last_fit
    assert me.name == mesh_name and len(me.polygons) == 4 * n_tris and fit.num_faces == 4 * n_tris
    assert 'dropped (they belong to the old topology): UV map "UVMap"' in fit.notes
    assert [layer.name for layer in me.uv_layers] == ["Pattern"]
    strain = corner_strain(obj)
    assert strain.max() <= 0.05 + 1e-6 and abs(strain.max() - fit.max_strain) <= 1e-6
    # The input's seam vertices are still there, unmoved, each shared by both patches' faces.
    V = world_positions(obj)
    for v in seam:
        hits = np.flatnonzero(np.all(V == before_world[v], axis=1))
        assert len(hits) == 1
    seams = np.empty(len(me.edges), dtype=bool)
    me.edges.foreach_get("use_seam", seams)
    assert seams.any()

    bpy.ops.ed.undo()
    restored = bpy.data.objects["remesh"]
    assert_same_state(before, full_state(restored.data))

    # The remeshed result still splits into the same two patches, and has a pattern object.
    assert run_op("flatfit_fit")[0] == {'FINISHED'}
    assert bpy.ops.mesh.flatfit_check() == {'FINISHED'}
    assert bpy.context.scene.flatfit.last_check.num_patches == 2
    assert bpy.ops.mesh.flatfit_pattern_object() == {'FINISHED'}
    assert len(bpy.data.objects["remesh Pattern"].vertex_groups) == 2


def test_remeshed_result_keep_original(addon, monkeypatch):
    from test_patches import remeshing_fit

    monkeypatch.setattr(addon.core, "_native_fit", remeshing_fit(addon.core._native_fit))
    obj, _ = two_patch_object("remesh_keep")
    before = full_state(obj.data)
    bpy.context.scene.flatfit.keep_original = True
    assert run_op("flatfit_fit")[0] == {'FINISHED'}
    assert_same_state(before, full_state(obj.data))
    new = bpy.data.objects["remesh_keep Fitted"]
    assert len(new.data.polygons) == 8 * len(obj.data.polygons)
    assert corner_strain(new).max() <= 0.05 + 1e-6
