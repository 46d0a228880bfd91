"""Operators of the flatfit add-on. All geometry work goes through the bpy-free `core`.

Check Patch validates the active mesh. Make Flattenable (FL mesh) and Fit Flattenable run the
native pipeline on it and, only once that has succeeded, write the result back: vertex
positions, the UV map "Pattern" (the flat pattern at true scale) and the colour / scalar
attributes "Strain", "flatfit_strain", "Fit Error", "flatfit_distance".
"""

import threading
import time

import bpy
import numpy as np

from . import core, display, mesh_io

PATTERN_UV = "Pattern"
STRAIN_COLORS = "Strain"
STRAIN_VALUES = "flatfit_strain"
DISTANCE_COLORS = "Fit Error"
DISTANCE_VALUES = "flatfit_distance"

# Share of the whole run each stage takes (progress bar only), per method.
_STAGE_SPANS = {
    "fl": {"fl_mesh": (0.0, 0.9), "layout": (0.9, 1.0)},
    "direct": {"fl_mesh": (0.0, 0.35), "layout": (0.35, 0.4), "fit": (0.4, 0.7),
               "relax": (0.7, 1.0)},
}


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


def show_problem(context, obj, result, tri_poly):
    """Stores a failed CheckResult for the panel and selects its offending elements."""
    # Faces come back as loop-triangle indices: map them to the user's polygons.
    faces = result.faces[(result.faces >= 0) & (result.faces < len(tri_poly))]
    polygons = np.unique(tri_poly[faces]) if faces.size else np.empty(0, np.int64)
    vertices = result.vertices
    store_verdict(context.scene.flatfit.last_check, obj, result, vertices, polygons)
    if vertices.size or polygons.size:
        mesh_io.select_elements(obj, vertices, polygons)
        if obj.mode == 'EDIT' and not polygons.size:
            # Lone vertices only show in vertex select mode.
            mode = context.tool_settings.mesh_select_mode
            context.tool_settings.mesh_select_mode = (True, mode[1], mode[2])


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

        show_problem(context, obj, result, tri_poly)
        self.report({'ERROR'}, f"{obj.name}: {result.message}")
        return {'CANCELLED'}


# --- fitting ----------------------------------------------------------------------------------

class FitJob:
    """One native fit of a mesh read from Blender: run in the calling thread (`run`) or in a
    background thread (`start`, then poll `running`). The worker only touches this object's
    plain attributes, never bpy. `cancel()` makes the next progress report stop the fit."""

    def __init__(self, V, F, tri_poly, fit_kwargs, echo=False):
        self.V = V  # world positions of every mesh vertex (#V by 3)
        self.F = F  # loop triangles (#T by 3)
        self.tri_poly = tri_poly  # polygon of each loop triangle
        self.fit_kwargs = dict(fit_kwargs)
        self.method = self.fit_kwargs.get("method", "direct")
        self.echo = echo  # print progress lines (background mode)
        self.stage = "starting"
        self.fraction = 0.0  # within the stage
        self.overall = 0.0  # 0..1 over the whole run (progress bar)
        self.candidate = 0
        self.candidates = 1
        self.cancel_requested = False
        self.result = None
        self.error = None
        self._thread = None
        self._echoed = -1.0  # time of the last progress line

    def progress(self, stage, fraction, candidate, candidates) -> bool:
        self.stage, self.fraction = stage, float(fraction)
        self.candidate, self.candidates = int(candidate), int(candidates)
        lo, hi = _STAGE_SPANS.get(self.method, {}).get(stage, (self.overall, self.overall))
        if stage == "done":
            lo = hi = 1.0
        self.overall = max(self.overall, lo + (hi - lo) * min(max(self.fraction, 0.0), 1.0))
        if self.echo:  # at most two lines a second (candidates report in parallel)
            now = time.monotonic()
            if now - self._echoed >= 0.5 or stage == "done":
                self._echoed = now
                print(f"flatfit: {self.status_text()}", flush=True)
        return not self.cancel_requested

    def status_text(self) -> str:
        text = f"{self.stage.replace('_', ' ')} {100 * self.fraction:.0f} %"
        if self.candidates > 1:
            text += f" (candidate {self.candidate + 1} of {self.candidates})"
        return text

    def cancel(self):
        self.cancel_requested = True

    def run(self):
        try:
            self.result = core.fit_patch(self.V, self.F, progress=self.progress, **self.fit_kwargs)
            self.overall = 1.0
        except BaseException as err:  # noqa: BLE001 - the operator reports it
            self.error = err

    def start(self):
        self._thread = threading.Thread(target=self.run, name="flatfit-fit", daemon=True)
        self._thread.start()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def join(self, timeout=None):
        if self._thread is not None:
            self._thread.join(timeout)


class FitOperatorBase:
    """Shared body of the fitting operators: read, run (synchronously headless, in a background
    thread under a modal timer with a window), then write back. Subclasses set `method`."""

    bl_options = {'REGISTER', 'UNDO'}
    method = "direct"

    _job = None
    _timer = None

    @classmethod
    def poll(cls, context):
        return _mesh_object_poll(context)

    def fit_kwargs(self, settings) -> dict:
        return dict(method=self.method, max_strain=core.strain_fraction(settings.max_strain),
                    fit_tolerance=core.strain_fraction(settings.fit_tolerance),
                    w1=settings.w1, w2=settings.w2, bending=settings.bending,
                    perturbations=settings.perturbations, seed=settings.seed,
                    perturb_magnitude=core.strain_fraction(settings.perturb_magnitude),
                    anchors=settings.anchors)

    def prepare(self, context):
        """A FitJob for the active object, or None after reporting why not. Changes nothing."""
        obj = context.active_object
        problem = mesh_io.uv_layer_problem(obj.data, PATTERN_UV)
        if problem:
            self.report({'ERROR'}, problem)
            return None
        try:
            kwargs = self.fit_kwargs(context.scene.flatfit)
            core.fit_options(**kwargs)  # validate the settings before any work
            V, F, tri_poly = mesh_io.read_object_triangles(obj)
        except ValueError as err:
            self.report({'ERROR'}, str(err))
            return None
        job = FitJob(V, F, tri_poly, kwargs, echo=bool(bpy.app.background))
        job.object_name = obj.name
        job.mesh_name = obj.data.name
        job.signature = mesh_io.topology_signature(obj.data)
        job.matrix = mesh_io.world_matrix(obj)
        return job

    # -- synchronous (scripts, --background) --

    def execute(self, context):
        job = self.prepare(context)
        if job is None:
            return {'CANCELLED'}
        if job.echo:
            print(f"flatfit: {self.bl_label} on {job.object_name} "
                  f"({len(job.V)} vertices, {len(job.F)} triangles)", flush=True)
        job.run()
        return self.finish(context, job)

    # -- interactive: background thread + modal timer --

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        job = self.prepare(context)
        if job is None:
            return {'CANCELLED'}
        self._job = job
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        self._set_status(context, f"{self.bl_label}: starting (Esc to cancel)")
        job.start()
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        job = self._job
        if event.type == 'ESC' and event.value == 'PRESS':
            job.cancel()
            self._set_status(context, f"{self.bl_label}: cancelling...")
            return {'RUNNING_MODAL'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}  # keep the UI usable while the fit runs
        if job.running:
            context.window_manager.progress_update(int(100 * job.overall))
            if not job.cancel_requested:
                self._set_status(context, f"{self.bl_label}: {job.status_text()} (Esc to cancel)")
            return {'RUNNING_MODAL'}
        self._end_modal(context)
        return self.finish(context, job)

    def cancel(self, context):
        # Blender is closing the operator (e.g. the file is being reloaded): stop the worker.
        if self._job is not None:
            self._job.cancel()
            self._job.join()
        self._end_modal(context)

    def _set_status(self, context, text):
        workspace = getattr(context, "workspace", None)
        if workspace is not None:
            workspace.status_text_set(text)

    def _end_modal(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        self._set_status(context, None)

    # -- results --

    def finish(self, context, job):
        """Reports the outcome and writes a successful result back. Returns the operator set."""
        err = job.error
        if isinstance(err, core.Cancelled):
            self.report({'INFO'}, f"{self.bl_label} cancelled: the mesh is unchanged")
            return {'CANCELLED'}
        obj = bpy.data.objects.get(job.object_name)
        if isinstance(err, core.PatchError):
            if obj is not None:
                show_problem(context, obj, err.result, job.tri_poly)
            self.report({'ERROR'}, f"{job.object_name}: {err}")
            return {'CANCELLED'}
        if err is not None:
            expected = (core.FitError, ValueError, core.NativeModuleMissing)
            kind = "" if isinstance(err, expected) else f"{type(err).__name__}: "
            self.report({'ERROR'}, f"{self.bl_label} failed, the mesh is unchanged. {kind}{err}")
            return {'CANCELLED'}
        try:
            figures = self.write_back(context, obj, job)
        except Exception as err:  # noqa: BLE001 - any failure must be reported, not raised
            self.report({'ERROR'}, f"{self.bl_label}: {err}")
            return {'CANCELLED'}
        self.report({'INFO'}, f"{job.object_name}: {figures}")
        return {'FINISHED'}

    def write_back(self, context, obj, job) -> str:
        """Writes job.result into the object's mesh; everything that can fail is computed first."""
        r = job.result
        if obj is None or obj.type != 'MESH' or obj.data.name != job.mesh_name:
            raise RuntimeError(f"{job.object_name} was deleted or replaced while fitting: run again")
        me = obj.data
        mesh_io.sync_edit_mesh(obj)
        matrix = mesh_io.world_matrix(obj)
        if (mesh_io.topology_signature(me) != job.signature or not np.array_equal(matrix, job.matrix)
                or not np.array_equal(mesh_io.read_positions(me, matrix), job.V)):
            raise RuntimeError(f"{job.object_name} was edited while fitting; it is unchanged: run again")
        problem = mesh_io.uv_layer_problem(me, PATTERN_UV)
        if problem:
            raise RuntimeError(problem)

        n = len(me.vertices)
        idx = r.input_index
        world = job.V.copy()  # vertices no triangle uses stay where they are
        world[idx] = r.V
        local = core.local_float32(world, matrix, job.V, mesh_io.read_positions(me))
        U32 = r.U.astype(np.float32)
        # Figures of the data as the mesh will hold it (float32), so that they agree with what
        # any reader recomputes from the positions and the UV map.
        stored = core.result_metrics(job.V, job.F, core.world_from_local(local, matrix)[idx], U32, r.F)
        limit = job.fit_kwargs["max_strain"]  # Fit's limit; FL's colour scale
        strain = core.scatter_rows(np.asarray(stored["vertex_strain"], dtype=np.float64), idx, n, 0.0)
        distance = core.scatter_rows(
            np.asarray(stored["vertex_distance"], dtype=np.float64), idx, n, 0.0)
        strain_rgba = display.strain_colors(strain, limit)
        distance_rgba = display.distance_colors(distance)
        uv = core.scatter_rows(U32, idx, n, 0.0)

        was_edit = obj.mode == 'EDIT'
        if was_edit:
            bpy.ops.object.mode_set(mode='OBJECT')
        try:
            mesh_io.write_local_positions(me, local)
            mesh_io.write_uv_per_vertex(me, PATTERN_UV, uv)
            mesh_io.write_point_colors(me, DISTANCE_COLORS, distance_rgba, make_active=False)
            mesh_io.write_point_scalars(me, DISTANCE_VALUES, distance)
            mesh_io.write_point_colors(me, STRAIN_COLORS, strain_rgba, make_active=True)
            mesh_io.write_point_scalars(me, STRAIN_VALUES, strain)
        finally:
            if was_edit:
                bpy.ops.object.mode_set(mode='EDIT')
        display.show_color_attribute(context)

        out = context.scene.flatfit.last_fit
        out.clear()
        out.done = True
        out.object_name = obj.name
        out.method = self.method
        out.strain_limit = limit
        out.max_strain = stored["max_strain"]
        out.mean_strain = stored["mean_strain"]
        out.shape_error_over_diagonal = stored["shape_error_over_diagonal"]
        out.max_distance = stored["max_distance_m_to_p"]
        out.boundary_gap = stored["boundary_gap"]
        out.seconds = r.seconds
        out.num_vertices = len(r.V)
        out.num_faces = len(r.F)
        return (f"max strain {100 * out.max_strain:.3g} %, mean {100 * out.mean_strain:.3g} %, "
                f"E/diagonal {out.shape_error_over_diagonal:.3g}, {out.seconds:.2f} s")


class MESH_OT_flatfit_fl_mesh(FitOperatorBase, bpy.types.Operator):
    """Turn the active patch into a flattenable (FL) mesh: every interior vertex gets an angle
    sum of 360 degrees, so it unfolds without strain. Writes the "Pattern" UV map. Faster than
    Fit Flattenable, but departs further from the input shape"""

    bl_idname = "mesh.flatfit_fl_mesh"
    bl_label = "Make Flattenable (FL mesh)"
    bl_options = {'REGISTER', 'UNDO'}
    method = "fl"


class MESH_OT_flatfit_fit(FitOperatorBase, bpy.types.Operator):
    """Fit a flattenable mesh to the active patch: as close to its shape as possible, its
    boundary kept, every edge within Max Strain of the flat pattern (UV map "Pattern").
    Esc cancels"""

    bl_idname = "mesh.flatfit_fit"
    bl_label = "Fit Flattenable"
    bl_options = {'REGISTER', 'UNDO'}
    method = "direct"


classes = (MESH_OT_flatfit_check, MESH_OT_flatfit_fl_mesh, MESH_OT_flatfit_fit)
