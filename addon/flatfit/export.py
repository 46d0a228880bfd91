"""Export Pattern operator: the active mesh's UV map "Pattern" as cutting patterns at 1:1.

Writes SVG, DXF (ASCII R12) and/or PDF next to the chosen path, through the bpy-free
`export_core` (the geometry and the writers are native). The file unit follows the scene's unit
system (imperial: inches, otherwise millimetres) unless chosen; one scene unit is
`unit_settings.scale_length` metres. The mesh is never changed.
"""

import math
import os

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from . import core, export_core, mesh_io

PATTERN_UV = "Pattern"


def read_corner_uvs(me, uv_name):
    """(#T by 3 mesh vertex per loop-triangle corner, #T by 3 by 2 UVs) of UV map `uv_name`."""
    me.calc_loop_triangles()
    n = len(me.loop_triangles)
    loops = np.empty(3 * n, dtype=np.int32)
    me.loop_triangles.foreach_get("loops", loops)
    verts = np.empty(3 * n, dtype=np.int32)
    me.loop_triangles.foreach_get("vertices", verts)
    uv = np.empty(2 * len(me.loops), dtype=np.float32)
    me.uv_layers[uv_name].data.foreach_get("uv", uv)
    tri_uv = uv.reshape(-1, 2)[loops].reshape(n, 3, 2).astype(np.float64)
    return verts.reshape(n, 3), tri_uv


class MESH_OT_flatfit_export_pattern(bpy.types.Operator, ExportHelper):
    """Write the flat pattern (UV map "Pattern") as cutting patterns at true scale: SVG, DXF
    and/or PDF, with seam allowance, piece names, grain lines and a 10 cm x 5 cm test rectangle"""

    bl_idname = "mesh.flatfit_export_pattern"
    bl_label = "Export Pattern"
    bl_options = {'REGISTER'}

    filename_ext = ".svg"
    filter_glob: StringProperty(default="*.svg;*.dxf;*.pdf", options={'HIDDEN'})

    uv_map: StringProperty(name="UV Map", default=PATTERN_UV,
                           description="UV map holding the pattern at true scale (scene units)")
    write_svg: BoolProperty(name="SVG", default=True, description="Write PATH.svg")
    write_dxf: BoolProperty(name="DXF", default=True, description="Write PATH.dxf (ASCII R12)")
    write_pdf: BoolProperty(name="PDF", default=True, description="Write PATH.pdf")
    unit: EnumProperty(
        name="Unit", default='SCENE', description="Unit of the SVG and DXF coordinates",
        items=[('SCENE', "Scene", "Inches for an imperial scene, millimetres otherwise"),
               ('MM', "Millimetres", ""), ('IN', "Inches", "")])
    seam_allowance: FloatProperty(
        name="Seam Allowance", subtype='DISTANCE', unit='LENGTH', min=0.0, soft_max=0.05,
        default=0.01, description="Cut line offset from the seam line (unset: 10 mm)")
    grain: EnumProperty(
        name="Grain", default='UP', description="Direction of the grain line",
        items=[('UP', "Up", "Along the model's up (the scene's Z), as the pieces hang on it"),
               ('PRINCIPAL', "Principal Axis", "Along each piece's long axis"),
               ('ANGLE', "Angle", "At Grain Angle from the pattern's U axis")])
    grain_angle: FloatProperty(name="Grain Angle", subtype='ANGLE', default=math.pi / 2,
                               description="Grain direction, counter-clockwise from U")
    strain_colours: BoolProperty(name="Strain Colours", default=False,
                                 description="Fill the triangles by strain (SVG, PDF)")
    strain_colour_max: FloatProperty(name="Strain at Red", subtype='PERCENTAGE', default=5.0,
                                     min=0.01, max=100.0, description="Strain drawn full red")
    test_rectangle: BoolProperty(name="Test Rectangle", default=True,
                                 description="Add a 10 cm x 5 cm rectangle to check the print scale")
    tile: EnumProperty(
        name="PDF Paper", default='NONE', description="PDF on one large page, or tiled",
        items=[('NONE', "One Page", "The whole sheet on one page at 1:1"),
               ('A4', "A4 Tiles", "Tiles of A4 paper with overlap and alignment marks"),
               ('LETTER', "Letter Tiles", "Tiles of US Letter paper with overlap and alignment marks")])
    overlap_mm: FloatProperty(name="Tile Overlap (mm)", default=10.0, min=0.0, max=50.0,
                              description="Paper shared by neighbouring PDF tiles")
    notch_spacing: FloatProperty(
        name="Notch Spacing", subtype='DISTANCE', unit='LENGTH', min=0.0, soft_max=0.5, default=0.1,
        description="Pieces that share a seam get matching notches at its ends and every this much "
                    "of its length, and a letter on both sides (0: notches at the ends only; unset: 10 cm)")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == 'MESH' and context.mode in {'OBJECT', 'EDIT_MESH'}

    def execute(self, context):
        obj = context.active_object
        me = obj.data
        if obj.mode == 'EDIT':
            mesh_io.sync_edit_mesh(obj)
        if self.uv_map not in me.uv_layers:
            self.report({'ERROR'}, f'{obj.name} has no UV map "{self.uv_map}": run Fit Flattenable '
                                   '(or Make Flattenable) first, or name the UV map to export')
            return {'CANCELLED'}
        if not (self.write_svg or self.write_dxf or self.write_pdf):
            self.report({'ERROR'}, "Nothing to write: tick SVG, DXF and/or PDF")
            return {'CANCELLED'}
        units = context.scene.unit_settings
        try:
            scene_unit, unit_scale = export_core.unit_from_scene(units.system, units.scale_length)
            unit = {'SCENE': scene_unit, 'MM': "mm", 'IN': "in"}[self.unit]
            if self.properties.is_property_set("seam_allowance"):
                allowance_mm = self.seam_allowance * unit_scale * 1000.0
            else:
                allowance_mm = export_core.DEFAULT_SEAM_ALLOWANCE_MM
            if self.properties.is_property_set("notch_spacing"):
                notch_mm = self.notch_spacing * unit_scale * 1000.0
            else:
                notch_mm = export_core.DEFAULT_NOTCH_SPACING_MM
            V, _, _ = mesh_io.read_object_triangles(obj)
            tri_vertices, tri_uv = read_corner_uvs(me, self.uv_map)
            U, F, Vp = export_core.pattern_from_corners(V, tri_vertices, tri_uv)
            base = os.path.splitext(bpy.path.abspath(self.filepath))[0]
            woven = me.get("flatfit_woven_limits")  # written by a woven fit (operators.PROP_WOVEN)
            result = export_core.export_pattern(
                U, F, Vp,
                svg=base + ".svg" if self.write_svg else None,
                dxf=base + ".dxf" if self.write_dxf else None,
                pdf=base + ".pdf" if self.write_pdf else None,
                unit=unit, unit_scale=unit_scale, seam_allowance=allowance_mm,
                grain={'UP': 90.0, 'PRINCIPAL': "principal"}.get(self.grain, math.degrees(self.grain_angle)),
                name_prefix=obj.name, strain_colours=self.strain_colours,
                strain_colour_max=self.strain_colour_max / 100.0,
                test_rectangle=self.test_rectangle, tile=self.tile.lower(), overlap=self.overlap_mm,
                note=export_core.woven_note(*[float(x) for x in woven]) if woven is not None else "",
                notch_spacing=notch_mm)
        except (ValueError, RuntimeError, core.NativeModuleMissing) as err:
            self.report({'ERROR'}, f"Export Pattern: {err}")
            return {'CANCELLED'}
        names = ", ".join(p["name"] for p in result["pieces"])
        files = ", ".join(os.path.basename(p) for p in result["written"])
        seams = result.get("seams", [])
        sewn = f", {len(seams)} seam(s) notched and labelled" if seams else ""
        self.report({'INFO'}, f"Exported {len(result['pieces'])} piece(s) ({names}) at 1:1 in {unit}{sewn}: {files}")
        warning = export_core.size_warning(result["pieces"], unit_scale)
        if warning:
            self.report({'WARNING'}, warning)
        return {'FINISHED'}


classes = (MESH_OT_flatfit_export_pattern,)
