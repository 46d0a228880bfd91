"""Sidebar panels of the flatfit add-on (3D View > Sidebar > Flatfit)."""

import bpy

from . import core


class FlatfitPanelMixin:
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Flatfit"


class VIEW3D_PT_flatfit_main(FlatfitPanelMixin, bpy.types.Panel):
    bl_label = "Flatfit"
    bl_idname = "VIEW3D_PT_flatfit_main"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.flatfit
        obj = context.active_object

        if not core.native_available():
            box = layout.box()
            box.alert = True
            box.label(text="Native module missing: rebuild or reinstall", icon='ERROR')

        col = layout.column(align=True)
        if obj is None or obj.type != 'MESH':
            col.label(text="Select a mesh object", icon='INFO')
        else:
            me = obj.data
            col.label(text=obj.name, icon='OUTLINER_OB_MESH')
            col.label(text=f"{len(me.vertices)} vertices, {len(me.polygons)} faces")
            if obj.mode == 'EDIT':
                col.label(text="(counts as of entering Edit mode)")

        layout.prop(settings, "max_strain")
        col = layout.column(align=True)
        col.operator("mesh.flatfit_check", icon='CHECKMARK')
        col.operator("mesh.flatfit_fl_mesh", icon='MOD_UVPROJECT')
        col.operator("mesh.flatfit_fit", icon='MOD_SHRINKWRAP')

        _draw_verdict(context, layout, settings.last_check, obj)
        _draw_fit_result(context, layout, settings.last_fit, obj)


def _draw_verdict(context, layout, verdict, obj):
    if not verdict.checked or obj is None or verdict.object_name != obj.name:
        layout.label(text="Not checked yet")
        return
    box = layout.box()
    if verdict.valid:
        box.label(text="Valid patch", icon='CHECKMARK')
        grid = box.grid_flow(columns=2, even_columns=True, align=True)
        grid.label(text="Triangles")
        grid.label(text=str(verdict.num_faces))
        grid.label(text="Vertices")
        grid.label(text=str(verdict.num_vertices))
        grid.label(text="Boundary vertices")
        grid.label(text=str(verdict.num_boundary_vertices))
        units = context.scene.unit_settings
        grid.label(text="Area")
        grid.label(text=bpy.utils.units.to_string(
            units.system, 'AREA', verdict.area * units.scale_length ** 2))
        grid.label(text="Boundary length")
        grid.label(text=bpy.utils.units.to_string(
            units.system, 'LENGTH', verdict.boundary_length * units.scale_length))
    else:
        box.alert = True
        box.label(text=verdict.problem.replace("_", " ").capitalize(), icon='ERROR')
        _wrapped_label(box, verdict.message, context)
        if verdict.num_offending_vertices or verdict.num_offending_faces:
            box.label(text=(f"Selected {verdict.num_offending_vertices} vertices, "
                            f"{verdict.num_offending_faces} faces"))


def _draw_fit_result(context, layout, fit, obj):
    if not fit.done or obj is None or fit.object_name != obj.name:
        return
    box = layout.box()
    title = "Fit Flattenable" if fit.method == "direct" else "Make Flattenable"
    over = fit.max_strain > fit.strain_limit + 1e-6 and fit.method == "direct"
    box.label(text=f"Result: {title}", icon='ERROR' if over else 'CHECKMARK')
    grid = box.grid_flow(columns=2, even_columns=True, align=True)
    grid.label(text="Max strain")
    row = grid.row()
    row.alert = over
    row.label(text=f"{100 * fit.max_strain:.3g} % (limit {100 * fit.strain_limit:.3g} %)")
    grid.label(text="Mean strain")
    grid.label(text=f"{100 * fit.mean_strain:.3g} %")
    grid.label(text="Shape error / diagonal")
    grid.label(text=f"{fit.shape_error_over_diagonal:.3g}")
    units = context.scene.unit_settings
    grid.label(text="Max distance")
    grid.label(text=bpy.utils.units.to_string(
        units.system, 'LENGTH', fit.max_distance * units.scale_length))
    grid.label(text="Time")
    grid.label(text=f"{fit.seconds:.2f} s")
    grid.label(text="Triangles")
    grid.label(text=str(fit.num_faces))
    box.label(text='UV map "Pattern", colours "Strain" / "Fit Error"', icon='INFO')


class VIEW3D_PT_flatfit_advanced(FlatfitPanelMixin, bpy.types.Panel):
    bl_label = "Advanced"
    bl_idname = "VIEW3D_PT_flatfit_advanced"
    bl_parent_id = "VIEW3D_PT_flatfit_main"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.flatfit
        for name in ("fit_tolerance", "w1", "w2", "bending", "perturbations", "seed",
                     "perturb_magnitude", "anchors"):
            layout.prop(settings, name)


def _wrapped_label(layout, text, context, width_chars=None):
    """Long messages as several labels, wrapped to the sidebar's width."""
    import textwrap
    if width_chars is None:
        width = context.region.width if context.region else 300
        width_chars = max(20, int(width / 7))
    col = layout.column(align=True)
    for line in textwrap.wrap(text, width_chars):
        col.label(text=line)


classes = (VIEW3D_PT_flatfit_main, VIEW3D_PT_flatfit_advanced)
