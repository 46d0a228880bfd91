"""The Advanced settings Constrained Stages, Remesh Levels and Inflation Levels: their ranges,
that Fit Flattenable hands them to the native fit, that they change the fit (checked on the
data written into the mesh: strain recomputed from the UV map "Pattern" and the world
positions), and that they stay in the scene (after a fit, and through save and reload)."""

import numpy as np
import pytest

import helpers
from test_fit_operators import (edge_strain, paraboloid, run_op, triangulation_edges,
                                uv_per_vertex, world_positions)

pytestmark = pytest.mark.blender

try:
    import bpy
except ImportError:
    bpy = None

OPTIONS = ("constrained_stages", "remesh_levels", "inflation_levels")


def spy_native_fit(addon, monkeypatch):
    """Wraps core._native_fit: every call's options dict and the stage names it returned."""
    real = addon.core._native_fit
    calls = []

    def spy(V, F, options, progress):
        out = real(V, F, options, progress)
        calls.append((dict(options), [s["name"] for s in out["stages"]]))
        return out

    monkeypatch.setattr(addon.core, "_native_fit", spy)
    return calls


def written_figures(obj):
    """(max strain over the triangulation's edges, #triangles) recomputed from the mesh."""
    edges = triangulation_edges(obj.data)
    strain = edge_strain(world_positions(obj), uv_per_vertex(obj.data), edges)
    return float(strain.max()), len(obj.data.loop_triangles)


def test_properties_defaults_ranges_and_texts(addon):
    s = bpy.context.scene.flatfit
    props = s.bl_rna.properties
    expected = {"constrained_stages": (4, 0, 10), "remesh_levels": (0, 0, 8),
                "inflation_levels": (0, 0, 8)}
    for name, (default, lo, hi) in expected.items():
        p = props[name]
        assert (p.default, p.hard_min, p.hard_max) == (default, lo, hi), name
        assert getattr(s, name) == default
        assert p.name and "0 = off" in p.description, name
        setattr(s, name, hi + 5)  # the panel cannot go past the range: RNA clamps
        assert getattr(s, name) == hi
        setattr(s, name, -3)
        assert getattr(s, name) == 0
    assert "Multiscale only" in props["remesh_levels"].description
    assert "Multiscale only" in props["inflation_levels"].description
    with pytest.raises(ValueError):  # core rejects what RNA cannot hold back (scripts)
        addon.core.fit_options(remesh_levels=-1)


def test_max_strain_has_the_range_of_every_interface(addon):
    """Max Strain (percent) spans the native library's strain limits, the CLI's and core's."""
    native = addon.core.native()
    p = bpy.context.scene.flatfit.bl_rna.properties["max_strain"]
    assert p.hard_min == pytest.approx(100 * native.MIN_STRAIN_LIMIT)
    assert p.hard_max == pytest.approx(100 * native.MAX_STRAIN_LIMIT)
    for percent in (p.hard_min, p.hard_max):
        limit = addon.core.strain_fraction(percent)
        assert addon.core.fit_options(max_strain=limit)["max_strain"] == pytest.approx(limit)


def test_options_reach_the_native_fit(addon, monkeypatch):
    calls = spy_native_fit(addon, monkeypatch)
    V, quads = paraboloid(4)
    helpers.make_object("options", V, quads)
    s = bpy.context.scene.flatfit
    s.perturbations = 0
    s.constrained_stages, s.remesh_levels, s.inflation_levels = 2, 1, 3
    result, message = run_op("flatfit_fit")
    assert result == {'FINISHED'}, message
    assert len(calls) == 1
    options = calls[0][0]
    assert (options["constrained_stages"], options["remesh_levels"],
            options["inflation_levels"]) == (2, 1, 3)
    # The settings are still there after the fit (the operator reads, never resets them).
    assert (s.constrained_stages, s.remesh_levels, s.inflation_levels) == (2, 1, 3)


def test_constrained_stages_off_gives_another_valid_result(addon, monkeypatch):
    """Default (4 stages) against 0 on the same patch: the stage runs or not, the results differ,
    both keep the limit, and the constrained fitting lands closer to the input."""
    calls = spy_native_fit(addon, monkeypatch)
    s = bpy.context.scene.flatfit
    s.max_strain, s.perturbations, s.method = 3.0, 0, 'DIRECT'
    V, quads = paraboloid(8)
    figures, positions = {}, {}
    for stages in (4, 0):
        obj = helpers.make_object(f"stages{stages}", V, quads)
        s.constrained_stages = stages
        result, message = run_op("flatfit_fit")
        assert result == {'FINISHED'}, message
        assert calls[-1][0]["constrained_stages"] == stages
        fit = s.last_fit
        max_strain, _ = written_figures(obj)
        assert fit.strain_limit == pytest.approx(0.03)
        assert max_strain <= 0.03 + 1e-6 and fit.max_strain <= 0.03 + 1e-6
        assert fit.boundary_gap == 0.0
        figures[stages] = fit.shape_error_over_diagonal
        positions[stages] = world_positions(obj)
    assert "constrained_fit" in calls[0][1]
    assert "constrained_fit" not in calls[1][1]
    assert not np.array_equal(positions[4], positions[0])
    assert figures[4] < figures[0]
    print(f"\nConstrained stages 4 / 0: E/diag {figures[4]:.3e} / {figures[0]:.3e}")


def _multiscale_run(name, V, quads, **settings):
    s = bpy.context.scene.flatfit
    for key, value in settings.items():
        setattr(s, key, value)
    obj = helpers.make_object(name, V, quads)
    result, message = run_op("flatfit_fit")
    assert result == {'FINISHED'}, message
    max_strain, triangles = written_figures(obj)
    assert max_strain <= 0.05 + 1e-6
    assert s.last_fit.num_faces == triangles
    return obj, triangles, s.last_fit.shape_error_over_diagonal


def test_remesh_and_inflation_levels_change_the_multiscale_fit(addon, monkeypatch):
    """Method Multiscale on a patch dense enough for refinement levels: remeshing changes the
    triangle count, inflation moves the vertices; both results keep the limit."""
    calls = spy_native_fit(addon, monkeypatch)
    s = bpy.context.scene.flatfit
    s.method, s.max_strain = 'MULTISCALE', 5.0
    V, quads = paraboloid(40, curvature=0.25)
    _, base_tris, base_e = _multiscale_run("base", V, quads)
    levels = [n for n in calls[-1][1] if n.startswith("level_")]
    assert levels, "the patch got no refinement level: the options would have nothing to do"
    remeshed, remesh_tris, remesh_e = _multiscale_run("remeshed", V, quads, remesh_levels=2)
    assert calls[-1][0]["remesh_levels"] == 2
    assert remesh_tris != base_tris
    inflated, inflate_tris, inflate_e = _multiscale_run("inflated", V, quads, remesh_levels=0,
                                                        inflation_levels=2)
    assert calls[-1][0]["inflation_levels"] == 2
    base = bpy.data.objects["base"]
    assert (inflate_tris != base_tris
            or not np.array_equal(world_positions(inflated), world_positions(base)))
    print(f"\nMultiscale {len(levels)} levels: triangles / E/diag base {base_tris} / {base_e:.3e}, "
          f"remesh 2 {remesh_tris} / {remesh_e:.3e}, inflation 2 {inflate_tris} / {inflate_e:.3e}")


def test_settings_survive_save_and_reload(addon, tmp_path):
    s = bpy.context.scene.flatfit
    s.constrained_stages, s.remesh_levels, s.inflation_levels = 0, 2, 1
    path = str(tmp_path / "settings.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    for name in OPTIONS:
        bpy.context.scene.flatfit.property_unset(name)
    assert bpy.context.scene.flatfit.remesh_levels == 0
    bpy.ops.wm.open_mainfile(filepath=path)
    s = bpy.context.scene.flatfit
    assert (s.constrained_stages, s.remesh_levels, s.inflation_levels) == (0, 2, 1)


def test_editing_max_strain_under_a_preset_switches_to_custom(addon):
    """The panel never locks Max Strain: a value no preset has selects Custom and stays; a
    preset's own value selects that preset."""
    s = bpy.context.scene.flatfit
    s.material = 'COTTON'
    assert s.max_strain == pytest.approx(5.0)
    s.max_strain = 7.5
    assert s.material == 'CUSTOM' and s.max_strain == pytest.approx(7.5)
    s.max_strain = 1.0
    assert s.material == 'LEATHER' and s.max_strain == pytest.approx(1.0)
    s.material = 'NEOPRENE'
    assert s.max_strain == pytest.approx(10.0)
