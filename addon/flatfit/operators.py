"""Operators of the flatfit add-on. All geometry work goes through the bpy-free `core`."""

import bpy
import numpy as np

from . import core, mesh_io


def _mesh_object_poll(context) -> bool:
    obj = context.active_object
    return obj is not None and obj.type == 'MESH' and context.mode in {'OBJECT', 'EDIT_MESH'}


def store_verdict(verdict, obj, result, offending_vertices=(), offending_polygons=()):
    """Writes a core.CheckResult into Scene.flatfit.last_check for the panel."""
    verdict.clear()
    verdict.checked = True
    verdict.object_name = obj.name
    verdict.valid = result.ok
    verdict.problem = result.problem
    verdict.message = result.message
    verdict.num_offending_vertices = len(offending_vertices)
    verdict.num_offending_faces = len(offending_polygons)
    for key, value in result.stats.items():
        setattr(verdict, key, value)


class MESH_OT_flatfit_check(bpy.types.Operator):
    """Check that the active mesh is a patch flatfit can flatten (one disk-shaped, manifold,
    consistently oriented surface); select the offending elements when it is not"""

    bl_idname = "mesh.flatfit_check"
    bl_label = "Check Patch"
    bl_options = {'REGISTER', 'UNDO'}  # selection changes are undoable

    @classmethod
    def poll(cls, context):
        return _mesh_object_poll(context)

    def execute(self, context):
        obj = context.active_object
        verdict = context.scene.flatfit.last_check
        V, F, tri_poly = mesh_io.read_object_triangles(obj)
        try:
            result = core.check_patch(V, F)
        except (ValueError, core.NativeModuleMissing) as err:
            verdict.clear()
            verdict.checked = True
            verdict.object_name = obj.name
            verdict.problem = "error"
            verdict.message = str(err)
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}

        if result.ok:
            store_verdict(verdict, obj, result)
            self.report({'INFO'}, f"{obj.name}: {result.summary()}")
            return {'FINISHED'}

        # Faces come back as loop-triangle indices: map them to the user's polygons.
        polygons = np.unique(tri_poly[result.faces]) if result.faces.size else np.empty(0, np.int64)
        vertices = result.vertices
        store_verdict(verdict, obj, result, vertices, polygons)
        if vertices.size or polygons.size:
            mesh_io.select_elements(obj, vertices, polygons)
            if obj.mode == 'EDIT' and not polygons.size:
                # Lone vertices only show in vertex select mode.
                mode = context.tool_settings.mesh_select_mode
                context.tool_settings.mesh_select_mode = (True, mode[1], mode[2])
        self.report({'ERROR'}, f"{obj.name}: {result.message}")
        return {'CANCELLED'}


classes = (MESH_OT_flatfit_check,)
