"""Settings of the flatfit add-on, stored per scene at ``Scene.flatfit``."""

import bpy
from bpy.props import BoolProperty, FloatProperty, IntProperty, PointerProperty, StringProperty


class FLATFIT_PG_check_result(bpy.types.PropertyGroup):
    """Verdict of the last "Check Patch" run (written by the operator, shown by the panel)."""

    checked: BoolProperty(name="Checked", description="A check has run in this scene", default=False)
    valid: BoolProperty(name="Valid", description="The last checked mesh is a valid patch", default=False)
    object_name: StringProperty(name="Object", description="Object the verdict belongs to")
    problem: StringProperty(
        name="Problem", description='Machine name of the problem ("ok", "non_manifold_edge", ...)')
    message: StringProperty(name="Message", description="What is wrong and how to fix it")
    num_vertices: IntProperty(name="Vertices", description="Vertices used by the triangles", min=0)
    num_faces: IntProperty(name="Triangles", description="Triangles after triangulating the faces", min=0)
    num_edges: IntProperty(name="Edges", description="Edges of the triangulated patch", min=0)
    num_boundary_vertices: IntProperty(
        name="Boundary Vertices", description="Vertices on the boundary loop", min=0)
    num_offending_vertices: IntProperty(
        name="Offending Vertices", description="Vertices selected to show the problem", min=0)
    num_offending_faces: IntProperty(
        name="Offending Faces", description="Faces selected to show the problem", min=0)
    boundary_length: FloatProperty(
        name="Boundary Length", description="Length of the boundary loop (world space)",
        subtype='DISTANCE', unit='LENGTH', min=0.0)
    area: FloatProperty(
        name="Area", description="Surface area (world space)", unit='AREA', min=0.0)
    diagonal: FloatProperty(
        name="Diagonal", description="Bounding-box diagonal (world space)",
        subtype='DISTANCE', unit='LENGTH', min=0.0)

    def clear(self):
        for key in self.bl_rna.properties.keys():
            if key != "rna_type":
                self.property_unset(key)


class FLATFIT_PG_settings(bpy.types.PropertyGroup):
    """Per-scene settings of flatfit."""

    max_strain: FloatProperty(
        name="Max Strain",
        description=("Largest stretch or compression allowed on any edge between the 3D result and "
                     "the flat pattern (1 % leather, 5 % cotton, 10 % neoprene)"),
        subtype='PERCENTAGE', default=5.0, min=0.1, max=30.0, soft_min=0.5, soft_max=15.0,
        precision=1, step=10)
    last_check: PointerProperty(
        type=FLATFIT_PG_check_result, name="Last Check",
        description="Verdict of the last Check Patch (read only: written by the operator)")


classes = (FLATFIT_PG_check_result, FLATFIT_PG_settings)


def register_properties():
    bpy.types.Scene.flatfit = PointerProperty(type=FLATFIT_PG_settings, name="Flatfit",
                                              description="Flatfit settings")


def unregister_properties():
    del bpy.types.Scene.flatfit
