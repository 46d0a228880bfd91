"""Operators of the flatfit add-on. All geometry work goes through the bpy-free `core`.

Check Patch validates the active mesh. Make Flattenable (FL mesh) and Fit Flattenable run the
native pipeline on it (each patch between seams / each loose part separately) and, only once
that has succeeded, write the result back in one step: vertex positions, the UV map "Pattern"
(all pieces laid out without overlap, at true scale or normalised), the colour / scalar
attributes "Strain", "flatfit_strain", "Fit Error", "flatfit_distance" - in place (undoable) or
into a new object beside the original (Keep Original). Create Pattern Object makes the flat
pieces an object of their own.

Safety of a background fit: one fit at a time; the object is found again by its RNA pointer
(renames are fine, a deleted object gets nothing); the mesh must be exactly as it was read;
loading another file cancels the fit (load_pre handler) and nothing is written.
"""

import threading
import time

import bpy
import mathutils
import numpy as np
from bpy.app.handlers import persistent

from . import compat, core, display, mesh_io, patches

PATTERN_UV = "Pattern"
STRAIN_COLORS = "Strain"
STRAIN_VALUES = "flatfit_strain"
DISTANCE_COLORS = "Fit Error"
DISTANCE_VALUES = "flatfit_distance"
# A woven fit's colour layers: each strain over its own limit (display.LAYER_OF_DISPLAY).
WOVEN_COLORS = {"Warp": "vertex_warp", "Weft": "vertex_weft", "Shear": "vertex_shear_degrees"}
RESULT_LAYERS = [STRAIN_COLORS, DISTANCE_COLORS, STRAIN_VALUES, DISTANCE_VALUES, *WOVEN_COLORS]

# Share of the whole run each stage takes (progress bar only), per method.


def _woven_limits(fit_kwargs):
    """(warp, weft, shear degrees) of a woven fit's options, or None."""
    if not any(fit_kwargs.get(k) for k in ("warp", "weft", "shear")):
        return None
    return tuple(float(fit_kwargs.get(k) or 0.0) for k in ("warp", "weft", "shear"))


def _strain_colour_scale(fit_kwargs, stored):
    """(limit, per-vertex strain) the Strain layer shows: the principal strain against Max
    Strain, or for a woven fit the largest of warp, weft and shear over its limit, against 1."""
    woven = _woven_limits(fit_kwargs)
    if woven is None:
        return fit_kwargs["max_strain"], stored["vertex_principal_strain"]
    return 1.0, core.woven_vertex_ratio(stored, *woven)


def _write_result_layers(me, fit_kwargs, stored, limit, strain, show) -> None:
    """The result's colour layers and values: Fit Error, Strain and, for a woven fit, Warp,
    Weft and Shear (each against its own limit); `show` picks the active one."""
    wanted = display.LAYER_OF_DISPLAY.get(show, STRAIN_COLORS)
    mesh_io.write_point_colors(me, DISTANCE_COLORS, display.distance_colors(stored["vertex_distance"]),
                               make_active=wanted == DISTANCE_COLORS)
    mesh_io.write_point_scalars(me, DISTANCE_VALUES, stored["vertex_distance"])
    woven = _woven_limits(fit_kwargs)
    for (name, key), bound in zip(WOVEN_COLORS.items(), woven or ()):
        values = np.asarray(stored[key], dtype=np.float64)
        scale = bound if bound > 0 else max(float(values.max(initial=0.0)), 1e-12)
        mesh_io.write_point_colors(me, name, display.strain_colors(values, scale), make_active=wanted == name)
    if woven is None:
        for name in WOVEN_COLORS:  # a woven fit's layers do not describe this one
            attr = me.color_attributes.get(name)
            if attr is not None:
                me.color_attributes.remove(attr)
    # Strain is shown where asked, and where the layer asked for is not there (Warp after an
    # isotropic fit).
    mesh_io.write_point_colors(me, STRAIN_COLORS, display.strain_colors(strain, limit),
                               make_active=wanted == STRAIN_COLORS or me.color_attributes.get(wanted) is None)
    mesh_io.write_point_scalars(me, STRAIN_VALUES, strain)
    me[PROP_LIMIT] = limit
    if woven is not None:
        me[PROP_WOVEN] = list(woven)
    elif PROP_WOVEN in me:
        del me[PROP_WOVEN]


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


# --- reading the active object ------------------------------------------------------------------

PROP_UV_SCALE = "flatfit_uv_scale"  # length of one UV unit of "Pattern" (1: true scale)
PROP_PATCHES = "flatfit_patches"  # names of the patches, in label order
PROP_LIMIT = "flatfit_strain_limit"  # strain limit of the fit (fraction): colour scale
PROP_WOVEN = "flatfit_woven_limits"  # a woven fit's (warp, weft, shear degrees); Strain is then
#                                      the largest of the three over its limit (limit 1)
PATTERN_OF = "flatfit_pattern_of"  # on a pattern object: the name of its model


def active_modifiers(obj):
    return [m.name for m in obj.modifiers if m.show_viewport]


def patch_names(obj, me, poly_label) -> list:
    """One name per patch: the object's name for a single patch; else the material's name when
    every patch has its own single material, else "<object> piece <k>"."""
    count = int(poly_label.max()) + 1 if len(poly_label) else 0
    if count <= 1:
        return [obj.name]
    mats = mesh_io.polygon_materials(me)
    pairs = np.unique(np.column_stack([poly_label, mats]), axis=0)
    if len(pairs) == count:  # one material per patch
        slots = [me.materials[m] if 0 <= m < len(me.materials) else None for m in pairs[:, 1]]
        names = [m.name if m is not None else None for m in slots]
        if None not in names and len(set(names)) == count:
            return names
    return [f"{obj.name} piece {k + 1}" for k in range(count)]


class MeshData:
    """Triangles and patches of a mesh in world space (read once, never written)."""

    def __init__(self, obj, me):
        self.matrix = mesh_io.world_matrix(obj)
        self.V = mesh_io.read_positions(me, self.matrix)
        self.F, self.tri_poly = mesh_io.read_loop_triangles(me)
        self.tri_loops = mesh_io.read_triangle_loops(me)
        self.poly_label = mesh_io.polygon_patch_labels(me)
        self.darts = mesh_io.dart_edges(me, self.poly_label)  # seams that end inside a patch
        self.tri_label = self.poly_label[self.tri_poly] if len(self.tri_poly) else self.tri_poly
        self.names = patch_names(obj, me, self.poly_label)
        first = np.unique(self.poly_label, return_index=True)[1]
        self.patch_material = mesh_io.polygon_materials(me)[first].astype(np.int32)
        self.signature = mesh_io.topology_signature(me)

    @property
    def num_patches(self) -> int:
        return len(self.names)

    def patch_list(self, names=None):
        """The patches as the fit sees them: cut open along their darts."""
        return [patches.cut_open(p, self.darts)
                for p in patches.split_triangles(self.F, self.tri_label, names or self.names)]


def find_object(pointer):
    """The object whose RNA pointer is `pointer` (survives renames; None once deleted)."""
    return next((o for o in bpy.data.objects if o.as_pointer() == pointer), None)


def check_patches(data):
    """core.CheckResult of the whole mesh: each patch checked; the first failure (indices in
    the mesh's numbering), or the summed figures of all patches."""
    if data.num_patches <= 1 or not len(data.F):
        return core.check_patch(data.V, data.F)  # the mesh's own numbering, as the fit sees it
    stats = {}
    for patch in data.patch_list():
        result = core.check_patch(data.V[patch.vertices], patch.F)
        if not result.ok:
            if data.num_patches > 1:
                result.message = f"{patch.name}: {result.message}"
            result.vertices = patch.vertices[result.vertices[result.vertices < len(patch.vertices)]]
            result.faces = patch.triangles[result.faces[result.faces < len(patch.triangles)]]
            return result
        for key, value in result.stats.items():
            stats[key] = max(stats.get(key, 0), value) if key == "diagonal" else stats.get(key, 0) + value
    return core.CheckResult(ok=True, problem="ok", message="", vertices=np.empty(0, np.int64),
                            faces=np.empty(0, np.int64), stats=stats)


class MESH_OT_flatfit_check(bpy.types.Operator):
    """Check that the active mesh is made of patches flatfit can flatten (each one disk-shaped,
    manifold, consistently oriented; seams and loose parts separate patches); select the
    offending elements when it is not"""

    bl_idname = "mesh.flatfit_check"
    bl_label = "Check Patch"
    bl_options = {'REGISTER', 'UNDO'}  # selection changes are undoable

    @classmethod
    def poll(cls, context):
        return _mesh_object_poll(context)

    def execute(self, context):
        obj = context.active_object
        verdict = context.scene.flatfit.last_check
        try:
            mesh_io.sync_edit_mesh(obj)
            data = MeshData(obj, obj.data)
            result = check_patches(data)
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
            verdict.num_patches = data.num_patches
            pieces = f"{data.num_patches} patches, " if data.num_patches > 1 else ""
            self.report({'INFO'}, f"{obj.name}: {pieces}{result.summary()}")
            return {'FINISHED'}

        show_problem(context, obj, result, data.tri_poly)
        self.report({'ERROR'}, f"{obj.name}: {result.message}")
        return {'CANCELLED'}


# --- fitting ----------------------------------------------------------------------------------

_RUNNING = []  # FitJobs running in a background thread (at most one: see prepare)


def running_job():
    """The fit running in the background now, or None."""
    for job in list(_RUNNING):
        if not job.running:
            _RUNNING.remove(job)
    return _RUNNING[0] if _RUNNING else None


@persistent
def cancel_jobs_on_load(*_args):
    """load_pre handler: another file is being loaded, so a running fit has nowhere to write."""
    for job in list(_RUNNING):
        job.stale = True
        job.cancel()
    for job in list(_RUNNING):
        job.join()
    _RUNNING.clear()


def register_handlers():
    if cancel_jobs_on_load not in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.append(cancel_jobs_on_load)


def unregister_handlers():
    cancel_jobs_on_load()
    while cancel_jobs_on_load in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(cancel_jobs_on_load)


class FitJob:
    """One native fit of a mesh read from Blender: run in the calling thread (`run`) or in a
    background thread (`start`, then poll `running`). The worker only touches this object's
    plain attributes, never bpy. `cancel()` makes the next progress report stop the fit."""

    def __init__(self, V, F, tri_poly, fit_kwargs, echo=False, triangle_patch=None, names=None,
                 gap=None, darts=None):
        self.V = V  # world positions of every mesh vertex (#V by 3)
        self.F = F  # loop triangles (#T by 3)
        self.tri_poly = tri_poly  # polygon of each loop triangle
        self.triangle_patch = triangle_patch  # patch of each triangle (None: one patch)
        self.names = names
        self.gap = gap
        self.darts = darts  # (k, 2) vertex pairs the patches are cut open along (core.fit_mesh)
        self.fit_kwargs = dict(fit_kwargs)
        self.method = self.fit_kwargs.get("method", "direct")
        self.echo = echo  # print progress lines (background mode)
        self.stage = "starting"
        self.fraction = 0.0  # within the stage
        self.overall = 0.0  # 0..1 over the whole run (progress bar)
        self.candidate = 0
        self.candidates = 1
        self.patch = 0
        self.patches = 1 if names is None else len(names)
        self._patch_progress = {}  # patch -> native RunProgress (progress.h)
        self.cancel_requested = False
        self.stale = False  # set when another file was loaded: nothing may be written
        self.result = None
        self.error = None
        self._thread = None
        self._echoed = -1.0  # time of the last progress line

    def progress(self, stage, fraction, candidate, candidates, patch=0, patches=1) -> bool:
        self.stage, self.fraction = stage, float(fraction)
        self.candidate, self.candidates = int(candidate), int(candidates)
        self.patch, self.patches = int(patch), int(patches)
        run = self._patch_progress.get(self.patch)
        if run is None:  # the bar's stages: method Auto's choice as the native fit makes it
            native = core.native()
            kind = "fl" if self.method == "fl" else (
                "multiscale" if native.runs_multiscale(len(self.F), self.method) else "direct")
            run = self._patch_progress[self.patch] = native.RunProgress(kind)
        run.update(stage, self.fraction)
        self.overall = sum(r.fraction for r in self._patch_progress.values()) / max(self.patches, 1)
        if self.echo:  # at most two lines a second (candidates report in parallel)
            now = time.monotonic()
            if now - self._echoed >= 0.5 or stage == "done":
                self._echoed = now
                print(f"flatfit: {self.status_text()}", flush=True)
        return not self.cancel_requested

    def status_text(self) -> str:
        """The whole run's percentage (never going back), then the stage now running."""
        stage = self.stage.replace('_', ' ')
        if self.candidates > 1:
            stage += f", candidate {self.candidate + 1} of {self.candidates}"
        text = f"{100 * self.overall:.0f} % ({stage})"
        if self.patches > 1:
            name = self.names[self.patch] if self.names and self.patch < len(self.names) else ""
            text = f"{text}, patch {self.patch + 1} of {self.patches} {name}".rstrip()
        return text

    def cancel(self):
        self.cancel_requested = True

    def run(self):
        try:
            self.result = core.fit_mesh(self.V, self.F, self.triangle_patch, names=self.names,
                                        progress=self.progress, gap=self.gap, darts=self.darts,
                                        **self.fit_kwargs)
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


METHOD_OF = {'AUTO': "auto", 'DIRECT': "direct", 'MULTISCALE': "multiscale"}


class FitOperatorBase:
    """Shared body of the fitting operators: read, run (synchronously headless, in a background
    thread under a modal timer with a window), then write back in one step. Subclasses set
    `method` ("fl" for Make Flattenable; otherwise Scene.flatfit.method decides)."""

    bl_options = {'REGISTER', 'UNDO'}
    method = "direct"

    _job = None
    _timer = None

    @classmethod
    def poll(cls, context):
        return _mesh_object_poll(context)

    def fit_kwargs(self, settings) -> dict:
        method = "fl" if self.method == "fl" else METHOD_OF.get(settings.method, "auto")
        if settings.woven and method != "fl" and (settings.warp or settings.weft or settings.shear):
            limits = dict(warp=core.strain_fraction(settings.warp), weft=core.strain_fraction(settings.weft),
                          shear=settings.shear)
        else:
            limits = dict(max_strain=core.strain_fraction(settings.max_strain))
        return dict(method=method, **limits,
                    fit_tolerance=core.strain_fraction(settings.fit_tolerance),
                    w1=settings.w1, w2=settings.w2, bending=settings.bending,
                    perturbations=settings.perturbations, seed=settings.seed,
                    perturb_magnitude=settings.perturb_magnitude / 100.0,
                    anchors=settings.anchors, constrained_stages=settings.constrained_stages,
                    remesh_levels=settings.remesh_levels,
                    inflation_levels=settings.inflation_levels)

    def prepare(self, context):
        """A FitJob for the active object, or None after reporting why not. Changes nothing."""
        obj = context.active_object
        settings = context.scene.flatfit
        busy = running_job()
        if busy is not None:
            self.report({'ERROR'}, f"Flatfit is already fitting {busy.object_name}: wait for it to "
                                   "finish, or press Esc to cancel it, then run again")
            return None
        keep = settings.keep_original
        modifiers = active_modifiers(obj)
        keys = obj.data.shape_keys is not None
        if not keep and (modifiers or keys):
            what = (f"modifiers ({', '.join(modifiers)})" if modifiers else "") + \
                (" and " if modifiers and keys else "") + ("shape keys" if keys else "")
            self.report({'ERROR'}, f"{obj.name} has {what}: the fit cannot be written back into "
                                   "its base mesh. Apply them (Object > Apply / Shape Keys > New "
                                   "Shape from Mix), or turn on Keep Original to fit the object as "
                                   "it looks into a new object")
            return None
        if not keep:
            problem = mesh_io.uv_layer_problem(obj.data, PATTERN_UV)
            if problem:
                self.report({'ERROR'}, problem)
                return None
        try:
            kwargs = self.fit_kwargs(settings)
            core.fit_options(**kwargs)  # validate the settings before any work
            mesh_io.sync_edit_mesh(obj)
            evaluated = keep and bool(modifiers or keys)
            if evaluated:
                ev = obj.evaluated_get(context.evaluated_depsgraph_get())
                me = ev.to_mesh()
                try:
                    data = MeshData(obj, me)
                finally:
                    ev.to_mesh_clear()
            else:
                data = MeshData(obj, obj.data)
        except ValueError as err:
            self.report({'ERROR'}, str(err))
            return None
        gap = settings.piece_spacing if settings.piece_spacing > 0 else None
        job = FitJob(data.V, data.F, data.tri_poly, kwargs, echo=bool(bpy.app.background),
                     triangle_patch=data.tri_label, names=data.names, gap=gap, darts=data.darts)
        job.data = data
        job.evaluated = evaluated
        job.modifiers = modifiers
        job.shape_keys = keys
        job.keep_original = keep
        job.object_name = obj.name
        job.object_pointer = obj.as_pointer()
        job.mesh_pointer = obj.data.as_pointer()
        job.uv_mode = settings.uv_mode
        job.create_pattern = settings.create_pattern
        return job

    # -- synchronous (scripts, --background) --

    def execute(self, context):
        job = self.prepare(context)
        if job is None:
            return {'CANCELLED'}
        if job.echo:
            pieces = f", {job.patches} patches" if job.patches > 1 else ""
            print(f"flatfit: {self.bl_label} on {job.object_name} "
                  f"({len(job.V)} vertices, {len(job.F)} triangles{pieces})", flush=True)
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
        self.start_job(job)
        return {'RUNNING_MODAL'}

    @staticmethod
    def start_job(job):
        _RUNNING.append(job)
        job.start()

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
            self._job.stale = True
            self._job.cancel()
            self._job.join()
        self._end_modal(context)

    def _set_status(self, context, text):
        workspace = getattr(context, "workspace", None)
        if workspace is not None:
            workspace.status_text_set(text)

    def _end_modal(self, context):
        if self._job in _RUNNING:
            _RUNNING.remove(self._job)
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        self._set_status(context, None)

    # -- results --

    def finish(self, context, job):
        """Reports the outcome and writes a successful result back. Returns the operator set."""
        if job in _RUNNING:
            _RUNNING.remove(job)
        err = job.error
        if job.stale:
            self.report({'WARNING'}, f"{self.bl_label}: another file was loaded while fitting "
                                     f"{job.object_name}; nothing was written")
            return {'CANCELLED'}
        if isinstance(err, core.Cancelled) or job.cancel_requested:
            # Esc pressed: nothing is written, even where the fit finished before it could stop.
            self.report({'INFO'}, f"{self.bl_label} cancelled: the mesh is unchanged")
            return {'CANCELLED'}
        obj = find_object(job.object_pointer)
        if isinstance(err, core.PatchError):
            if obj is not None and not job.evaluated:
                show_problem(context, obj, err.result, job.tri_poly)
            elif obj is not None:  # indices of the evaluated mesh: nothing to select
                store_verdict(context.scene.flatfit.last_check, obj, err.result)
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
        self.report({'INFO'}, figures)
        units = context.scene.unit_settings
        warning = core.piece_size_warning(
            [(pf.patch.name or obj.name, float(np.ptp(pf.U, axis=0).max()) * units.scale_length)
             for pf in job.result.patches], units.scale_length)
        if warning:
            self.report({'WARNING'}, warning)
        return {'FINISHED'}

    def write_back(self, context, obj, job) -> str:
        """Writes job.result in one step: everything that can fail is computed and checked
        first; if a write still fails, what was written is restored (MeshState). In place, or
        (Keep Original) into a new object beside the original."""
        if obj is None or obj.type != 'MESH' or obj.data.as_pointer() != job.mesh_pointer:
            raise RuntimeError(f"{job.object_name} was deleted or replaced while fitting: nothing "
                               "was written; run again")
        mesh_io.sync_edit_mesh(obj)
        matrix = mesh_io.world_matrix(obj)
        new_mesh = None
        if job.evaluated:
            ev = obj.evaluated_get(context.evaluated_depsgraph_get())
            new_mesh = bpy.data.meshes.new_from_object(ev, preserve_all_data_layers=True,
                                                       depsgraph=context.evaluated_depsgraph_get())
            source = new_mesh
        else:
            source = obj.data
        try:
            if (mesh_io.topology_signature(source) != job.data.signature
                    or not np.array_equal(matrix, job.data.matrix)
                    or not np.array_equal(mesh_io.read_positions(source, matrix), job.V)):
                raise RuntimeError(f"{obj.name} was edited while fitting; it is unchanged: run again")
            if job.result.remeshed:
                if new_mesh is not None:
                    bpy.data.meshes.remove(new_mesh)
                    new_mesh = None
                return self._write_remeshed(context, obj, job, matrix)
            if job.keep_original and new_mesh is None:
                new_mesh = obj.data.copy()
            return self._write(context, obj, new_mesh or obj.data, job, matrix)
        except BaseException:
            if new_mesh is not None:
                bpy.data.meshes.remove(new_mesh)
            raise

    def _write(self, context, obj, me, job, matrix) -> str:
        r = job.result
        data = job.data
        patch_list = [pf.patch for pf in r.patches]
        in_place = me == obj.data
        if in_place:
            problem = mesh_io.uv_layer_problem(me, PATTERN_UV)
            if problem:
                raise RuntimeError(problem)
        local = core.local_float32(r.V, matrix, job.V, mesh_io.read_positions(me))
        corner = r.corner_U
        scale = 1.0
        if job.uv_mode == 'NORMALISED':
            corner, scale = core.normalised_layout(corner)
        loop_uv = np.zeros((len(me.loops), 2), dtype=np.float32)
        loop_uv[data.tri_loops.reshape(-1)] = corner.reshape(-1, 2).astype(np.float32)
        # Figures of the data as the mesh will hold it (float32), so that they agree with what
        # any reader recomputes from the positions and the UV map.
        stored_uv = loop_uv[data.tri_loops].astype(np.float64) * scale
        stored = core.mesh_metrics(job.V, job.F, patch_list, core.world_from_local(local, matrix),
                                   stored_uv)
        limit, strain = _strain_colour_scale(job.fit_kwargs, stored)
        distance = stored["vertex_distance"]
        show = context.scene.flatfit.display
        notes = self._notes(me, job)

        target = obj
        was_edit = in_place and obj.mode == 'EDIT'
        state = mesh_io.MeshState(me, [PATTERN_UV], RESULT_LAYERS,
                                  [PROP_UV_SCALE, PROP_PATCHES, PROP_LIMIT, PROP_WOVEN]) if in_place else None
        if was_edit:
            bpy.ops.object.mode_set(mode='OBJECT')
        try:
            mesh_io.write_local_positions(me, local)
            mesh_io.write_uv_per_loop(me, PATTERN_UV, loop_uv)
            _write_result_layers(me, job.fit_kwargs, stored, limit, strain, show)
            me[PROP_UV_SCALE] = scale
            me[PROP_PATCHES] = [p.name for p in patch_list]
            me.update()
            if not in_place:
                target = self._new_object_beside(context, obj, me, matrix)
        except BaseException:
            if state is not None:
                state.restore(me)
            raise
        finally:
            if was_edit:
                bpy.ops.object.mode_set(mode='EDIT')
        display.show_color_attribute(context)
        return self._figures(context, obj, target, job, stored, limit, notes)

    def _figures(self, context, obj, target, job, stored, limit, notes) -> str:
        """Stores the figures for the panel and returns the report line."""
        r = job.result
        out = context.scene.flatfit.last_fit
        out.clear()
        out.done = True
        out.object_name = target.name
        out.source_name = obj.name
        out.method = "fl" if self.method == "fl" else "direct"
        out.strain_limit = limit
        out.max_strain = stored["max_strain"]
        out.mean_strain = stored["mean_strain"]
        out.max_principal_strain = stored["max_principal_strain"]
        out.area_over_limit = core.area_fraction_over(stored, limit)
        out.strain_measure = ("edge" if any(pf.fit.strain_measure == "edge" for pf in r.patches)
                              and self.method != "fl" else "triangle")
        out.own_mesh_patches = sum(pf.fit.own_mesh_try == "reached" for pf in r.patches)
        woven = _woven_limits(job.fit_kwargs)
        if woven is not None:
            out.woven = True
            out.strain_measure = "woven"
            out.warp_limit, out.weft_limit, out.shear_limit = woven
            out.max_warp, out.max_weft = stored["max_warp"], stored["max_weft"]
            out.max_shear = stored["max_shear_degrees"]
            out.area_over_limit = core.woven_area_fraction_over(stored, *woven)
        out.shape_error = stored["shape_error"]
        out.shape_error_over_diagonal = stored["shape_error_over_diagonal"]
        out.max_distance = stored["max_distance_m_to_p"]
        out.boundary_gap = stored["boundary_gap"]
        out.seconds = r.seconds
        out.num_vertices = len(r.V)
        out.num_faces = len(r.F) if r.F is not None else len(job.F)
        out.num_patches = len(r.patches)
        out.notes = notes
        strain_text = (f"max warp {100 * out.max_warp:.3g} %, weft {100 * out.max_weft:.3g} %, shear "
                       f"{out.max_shear:.3g} degrees" if out.woven else
                       f"max strain {100 * out.max_principal_strain:.3g} % in triangles "
                       f"({100 * out.max_strain:.3g} % on edges)")
        text = (f"{target.name}: "
                + (f"{len(r.patches)} patches, " if len(r.patches) > 1 else "")
                + f"{strain_text}, E/diagonal {out.shape_error_over_diagonal:.3g}, {out.seconds:.2f} s. {notes}")
        if job.create_pattern:
            pattern = make_pattern_object(context, target)
            text += f" Pattern object {pattern.name}."
        return text

    def _write_remeshed(self, context, obj, job, matrix) -> str:
        """The fit changed the connectivity (multiscale): a new mesh datablock replaces the
        object's (in place; undoable) or goes into a new object (Keep Original). Data tied to
        the old topology cannot follow; the report lists what was dropped."""
        r = job.result
        old = obj.data
        local = core.local_float32(r.V, matrix)
        src = r.source_vertex
        if not job.evaluated and src is not None and (src >= 0).any():
            # Result vertices at input vertices (the boundary) keep their stored bits.
            local[src >= 0] = mesh_io.read_positions(old)[src[src >= 0]].astype(np.float32)
        corner, scale = r.corner_U, 1.0
        if job.uv_mode == 'NORMALISED':
            corner, scale = core.normalised_layout(corner)
        corner32 = corner.astype(np.float32)
        out_patches = [pf.patch for pf in r.patches]
        stored = core.mesh_metrics(job.V, job.F, r.input_patches, core.world_from_local(local, matrix),
                                   corner32.astype(np.float64) * scale, out_patches)
        limit, strain = _strain_colour_scale(job.fit_kwargs, stored)
        show = context.scene.flatfit.display
        notes = self._dropped_notes(old, job, len(r.V))

        me = mesh_io.mesh_from_arrays(old.name, local, r.F)
        try:
            if (len(me.polygons) != len(r.F)
                    or not np.array_equal(mesh_io.loop_vertex_indices(me), r.F.reshape(-1))):
                raise RuntimeError("the fitted mesh did not survive Blender's mesh validation")
            mesh_io.write_uv_per_loop(me, PATTERN_UV, corner32.reshape(-1, 2))
            _write_result_layers(me, job.fit_kwargs, stored, limit, strain, show)
            mesh_io.mark_seams(me, [p.vertices[patches.boundary_edges(p.F)] for p in out_patches])
            for material in old.materials:
                me.materials.append(material)
            label = np.repeat(np.arange(len(out_patches)), [len(p.triangles) for p in out_patches])
            order = np.concatenate([p.triangles for p in out_patches])
            face_material = np.zeros(len(r.F), dtype=np.int32)
            face_material[order] = job.data.patch_material[label]
            me.polygons.foreach_set("material_index", face_material)
            me[PROP_UV_SCALE] = scale
            me[PROP_PATCHES] = [p.name for p in out_patches]
            me.update()
            if job.keep_original:
                target = self._new_object_beside(context, obj, me, matrix)
            else:
                target = obj
                was_edit = obj.mode == 'EDIT'
                if was_edit:
                    bpy.ops.object.mode_set(mode='OBJECT')
                obj.data = me
                if was_edit:
                    bpy.ops.object.mode_set(mode='EDIT')
        except BaseException:
            bpy.data.meshes.remove(me)
            raise
        if not job.keep_original and old.users == 0:
            name = old.name
            bpy.data.meshes.remove(old)
            me.name = name
        display.show_color_attribute(context)
        return self._figures(context, obj, target, job, stored, limit, notes)

    @staticmethod
    def _dropped_notes(me, job, num_vertices) -> str:
        ours = set(RESULT_LAYERS)
        dropped = [f'UV map "{layer.name}"' for layer in me.uv_layers if layer.name != PATTERN_UV]
        dropped += [f'attribute "{a.name}"' for a in compat.user_attributes(me, exclude=ours)]
        if me.shape_keys is not None and not job.evaluated:
            dropped.append("shape keys")
        text = (f"Remeshed by the fit ({len(job.V)} -> {num_vertices} vertices): "
                "seams re-marked between the patches, materials kept per patch")
        if dropped:
            text += "; dropped (they belong to the old topology): " + ", ".join(dropped)
        return text + "."

    @staticmethod
    def _notes(me, job) -> str:
        others_uv = [layer.name for layer in me.uv_layers if layer.name != PATTERN_UV]
        ours = {STRAIN_COLORS, DISTANCE_COLORS, STRAIN_VALUES, DISTANCE_VALUES}
        others = [a.name for a in compat.user_attributes(me, exclude=ours)]
        kept = f"Kept {len(others_uv)} other UV maps and {len(others)} other attributes"
        if job.evaluated:
            baked = " and ".join(filter(None, [
                f"modifiers ({', '.join(job.modifiers)})" if job.modifiers else "",
                "shape keys" if job.shape_keys else ""]))
            return (f"New object from the evaluated mesh: {baked} applied, so the copy has none "
                    f"(the original keeps them). {kept} of the evaluated mesh.")
        return f"Topology unchanged: nothing dropped. {kept}."

    @staticmethod
    def _new_object_beside(context, obj, me, matrix):
        """A new object for mesh `me` with obj's transform, moved along world X to stand
        beside obj (its bounding box plus a tenth of its width)."""
        V = mesh_io.read_positions(me, matrix)
        width = float(np.ptp(V[:, 0])) if len(V) else 1.0
        shift = np.eye(4)
        shift[0, 3] = 1.1 * width if width > 0 else 1.0
        new = bpy.data.objects.new(f"{obj.name} Fitted", me)
        for collection in obj.users_collection:
            collection.objects.link(new)
        new.matrix_world = mathutils.Matrix((shift @ matrix).tolist())
        if obj.mode != 'OBJECT':
            return new  # the user is editing the original: leave the selection alone
        for other in context.view_layer.objects:
            other.select_set(False)
        context.view_layer.objects.active = new
        new.select_set(True)
        return new


class MESH_OT_flatfit_fl_mesh(FitOperatorBase, bpy.types.Operator):
    """Turn the active patch into a flattenable (FL) mesh: every interior vertex gets an angle
    sum of 360 degrees, so it unfolds without strain. Writes the "Pattern" UV map. Faster than
    Fit Flattenable, but departs further from the input shape"""

    bl_idname = "mesh.flatfit_fl_mesh"
    bl_label = "Make Flattenable (FL mesh)"
    bl_options = {'REGISTER', 'UNDO'}
    method = "fl"


class MESH_OT_flatfit_fit(FitOperatorBase, bpy.types.Operator):
    """Fit a flattenable mesh to the active patch (or each patch between seams): as close to
    its shape as possible, its boundary kept, every edge within Max Strain of the flat pattern
    (UV map "Pattern"). Esc cancels"""

    bl_idname = "mesh.flatfit_fit"
    bl_label = "Fit Flattenable"
    bl_options = {'REGISTER', 'UNDO'}
    method = "direct"


# --- the pattern object ------------------------------------------------------------------------

def pattern_pieces_of(obj):
    """[(name, points #n by 2 true scale, F #m by 3, vertex strain #n)] of a fitted object, read
    from its UV map "Pattern" (scaled back by flatfit_uv_scale) and its world positions."""
    me = obj.data
    if PATTERN_UV not in me.uv_layers:
        raise ValueError(f'{obj.name} has no UV map "{PATTERN_UV}": run Fit Flattenable first')
    mesh_io.sync_edit_mesh(obj)
    data = MeshData(obj, me)
    stored = me.get(PROP_PATCHES)
    names = list(stored) if stored is not None and len(stored) == data.num_patches else data.names
    scale = float(me.get(PROP_UV_SCALE, 1.0))
    uv = mesh_io.read_uv_per_loop(me, PATTERN_UV).astype(np.float64) * scale
    corner = uv[data.tri_loops]
    pieces = []
    for patch in data.patch_list(names):
        U = np.zeros((len(patch.vertices), 2))
        U[patch.F.reshape(-1)] = corner[patch.triangles].reshape(-1, 2)
        if not np.array_equal(U[patch.F], corner[patch.triangles]):
            raise ValueError(f'the UV map "{PATTERN_UV}" of {obj.name} is cut inside {patch.name}: '
                             "run Fit Flattenable again")
        V = data.V[patch.vertices]
        m = core.result_metrics(V, patch.F, V, U, patch.F)
        woven = me.get(PROP_WOVEN)
        strain = (core.woven_vertex_ratio(m, *[float(x) for x in woven]) if woven is not None
                  else m["vertex_principal_strain"])
        pieces.append((patch.name, U, patch.F, np.asarray(strain, dtype=np.float64).reshape(-1)))
    return pieces, data


def make_pattern_object(context, obj):
    """Creates (or replaces) "<obj> Pattern": the pattern pieces as one flat mesh in the XY
    plane at true scale, coloured by strain, beside obj. One island per piece, with a vertex
    group and a "flatfit_piece" face index per piece, the piece names in ["flatfit_pieces"],
    and a "Pattern" UV map of its own flat coordinates."""
    pieces, data = pattern_pieces_of(obj)
    limit = float(obj.data.get(PROP_LIMIT, core.strain_fraction(context.scene.flatfit.max_strain)))
    name = f"{obj.name} Pattern"
    me, offsets = mesh_io.pattern_mesh(name, [(U, F) for _, U, F, _ in pieces])
    try:
        strain = np.concatenate([s for *_, s in pieces]) if pieces else np.empty(0)
        mesh_io.write_point_colors(me, STRAIN_COLORS, display.strain_colors(strain, limit))
        mesh_io.write_point_scalars(me, STRAIN_VALUES, strain)
        piece_of_face = np.repeat(np.arange(len(pieces)), [len(F) for _, _, F, _ in pieces])
        attr = me.attributes.new("flatfit_piece", 'INT', 'FACE')
        attr.data.foreach_set("value", piece_of_face.astype(np.int32))
        me["flatfit_pieces"] = [n for n, *_ in pieces]
        me[PROP_LIMIT] = limit
        # Its own "Pattern" UV map (the flat coordinates, true scale), so that Export Pattern
        # works with the pattern object selected too.
        flat = mesh_io.read_positions(me)[:, :2]
        mesh_io.write_uv_per_vertex(me, PATTERN_UV, flat)
        me[PROP_UV_SCALE] = 1.0
        me[PROP_PATCHES] = [n for n, *_ in pieces]
    except BaseException:
        bpy.data.meshes.remove(me)
        raise
    old = next((o for o in bpy.data.objects if o.get(PATTERN_OF) == obj.name), None)
    if old is not None and old.type == 'MESH':
        previous = old.data
        old.data = me
        old.vertex_groups.clear()
        if previous.users == 0:
            bpy.data.meshes.remove(previous)
        pattern = old
        pattern.name = name
    else:
        pattern = bpy.data.objects.new(name, me)
        for collection in obj.users_collection:
            collection.objects.link(pattern)
    pattern[PATTERN_OF] = obj.name
    for k, (piece_name, *_rest) in enumerate(pieces):
        group = pattern.vertex_groups.new(name=piece_name)
        group.add(list(range(int(offsets[k]), int(offsets[k + 1]))), 1.0, 'REPLACE')
    # Beside the model: to the right of its world bounding box, bottoms and fronts aligned.
    lo, hi = data.V.min(axis=0), data.V.max(axis=0)
    layout_lo = np.vstack([U for _, U, _, _ in pieces]).min(axis=0)
    gap = context.scene.flatfit.piece_spacing or 0.1 * float(np.max(hi - lo))
    pattern.matrix_world = mathutils.Matrix.Translation(
        (hi[0] + gap - layout_lo[0], lo[1] - layout_lo[1], lo[2]))
    display.show_color_attribute(context)
    return pattern


class MESH_OT_flatfit_pattern_object(bpy.types.Operator):
    """Create the flat pattern object of the active fitted mesh: its pieces in the XY plane at
    true scale, coloured by strain, beside the model (replaces an earlier one)"""

    bl_idname = "mesh.flatfit_pattern_object"
    bl_label = "Create Pattern Object"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return _mesh_object_poll(context)

    def execute(self, context):
        obj = context.active_object
        try:
            pattern = make_pattern_object(context, obj)
        except (ValueError, RuntimeError, core.NativeModuleMissing) as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}
        self.report({'INFO'}, f"{pattern.name}: {len(pattern.vertex_groups)} pieces")
        return {'FINISHED'}


classes = (MESH_OT_flatfit_check, MESH_OT_flatfit_fl_mesh, MESH_OT_flatfit_fit,
           MESH_OT_flatfit_pattern_object)
