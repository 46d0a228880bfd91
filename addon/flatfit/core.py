"""bpy-free core of the flatfit add-on: input validation and calls into the native module.

Batch scripts import this module directly (``sys.path.insert(0, "addon"); from flatfit import
core``); it must never import bpy. It holds no numerical algorithm: shapes and dtypes are
checked here (``ValueError``), the geometry work happens in ``_flatfit_native``.

Shape conventions (same as the C++ library):
    V  #V by 3 float64 positions
    F  #F by 3 int32 triangle corner indices into V
    U  #V by 2 float64 pattern coordinates (true scale)
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import importlib
import os

import numpy as np

try:  # part of the add-on package, or imported as a loose module next to patches.py
    from . import patches as _patches
except ImportError:  # pragma: no cover - `import core` with addon/flatfit on sys.path
    import patches as _patches

_INT32 = np.iinfo(np.int32)



class NativeModuleMissing(ImportError):
    """The compiled module ``_flatfit_native`` is not next to this file."""


def native():
    """Returns the compiled module, or raises NativeModuleMissing with the fix."""
    name = f"{__package__}._flatfit_native" if __package__ else "_flatfit_native"
    try:
        return importlib.import_module(name)
    except ImportError as err:
        raise NativeModuleMissing(
            "flatfit's compiled module _flatfit_native is missing or does not load "
            f"({err}). Build it (cmake --build BUILD --target _flatfit_native) or reinstall the "
            "add-on from a zip made by scripts/pack_addon.py."
        ) from err


def native_available() -> bool:
    try:
        native()
    except NativeModuleMissing:
        return False
    return True


def has_native(name: str) -> bool:
    """Whether the native module offers function `name` (e.g. "fit", added by later stages)."""
    try:
        return hasattr(native(), name)
    except NativeModuleMissing:
        return False


# --- validators -------------------------------------------------------------------------------

def as_vertices(V, name: str = "V") -> np.ndarray:
    """V as a C-contiguous float64 (n, 3) array. Raises ValueError for any other shape or a
    non-floating dtype (integers are accepted: they convert exactly)."""
    a = np.asarray(V)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must be an (n, 3) array of positions, got shape {a.shape}")
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)) or a.dtype == np.bool_:
        raise ValueError(f"{name} must hold real numbers (float64), got dtype {a.dtype}")
    return np.ascontiguousarray(a, dtype=np.float64)


def as_faces(F, name: str = "F") -> np.ndarray:
    """F as a C-contiguous int32 (m, 3) array. Raises ValueError for another shape, a
    non-integer dtype, or values that do not fit in int32. Range against #V is checked natively
    (problem "index_out_of_range")."""
    a = np.asarray(F)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must be an (m, 3) array of triangle indices, got shape {a.shape}")
    if not np.issubdtype(a.dtype, np.integer) or a.dtype == np.bool_:
        raise ValueError(f"{name} must hold integer vertex indices (int32), got dtype {a.dtype}")
    if a.size and (a.min() < _INT32.min or a.max() > _INT32.max):
        raise ValueError(f"{name} holds indices that do not fit in int32 ({a.min()}..{a.max()})")
    return np.ascontiguousarray(a, dtype=np.int32)


def as_pattern(U, num_vertices: int, name: str = "U") -> np.ndarray:
    """U as a C-contiguous float64 (num_vertices, 2) array (for later stages)."""
    a = np.asarray(U)
    if a.ndim != 2 or a.shape != (num_vertices, 2):
        raise ValueError(f"{name} must be a ({num_vertices}, 2) array, got shape {a.shape}")
    if not np.issubdtype(a.dtype, np.floating):
        raise ValueError(f"{name} must hold floats (float64), got dtype {a.dtype}")
    return np.ascontiguousarray(a, dtype=np.float64)


def strain_limit(value, name: str = "max_strain") -> float:
    """`value` as a strain limit (fraction): a number, or a string holding a fraction ('0.05') or a
    percentage ('5%'), in the range every interface shares (the native parse_strain_limit:
    0.0001 to 0.5). ValueError says what is allowed."""
    try:
        text = value if isinstance(value, str) else repr(float(value))
    except (TypeError, ValueError):
        text = repr(value)
    try:
        return native().parse_strain_limit(text)
    except ValueError as err:
        raise ValueError(f"{name}: {err}") from None


def strain_fraction(percent: float) -> float:
    """Converts the panel's percentage (5.0 means 5 %) into the library's fraction (0.05). Blender
    keeps float properties in single precision: the value is first rounded to the 7 digits that
    holds, so 0.01 % gives 0.0001, not 9.99999978e-05."""
    value = float(f"{float(percent):.7g}")
    if not np.isfinite(value) or value <= 0.0:
        raise ValueError(f"the strain limit must be a positive percentage, got {percent}")
    return value / 100.0


# --- patch check ------------------------------------------------------------------------------

@dataclasses.dataclass
class CheckResult:
    """Verdict of `check_patch`. Indices are in the caller's numbering (faces: rows of F)."""

    ok: bool
    problem: str  # machine name: "ok", "non_manifold_edge", "closed", ...
    message: str  # what is wrong and how to fix it; empty when ok
    vertices: np.ndarray  # offending vertex indices (int64)
    faces: np.ndarray  # offending face indices (int64)
    stats: dict  # when ok: num_vertices, num_faces, num_edges, num_boundary_vertices,
    #              boundary_length, area, diagonal

    def summary(self) -> str:
        if not self.ok:
            return self.message
        s = self.stats
        return (
            f"Valid patch: {s['num_vertices']} vertices, {s['num_faces']} triangles, "
            f"{s['num_boundary_vertices']} boundary vertices, area {s['area']:.6g}, "
            f"boundary length {s['boundary_length']:.6g}"
        )


class PatchError(ValueError):
    """The mesh is not a valid patch; `.result` holds the CheckResult."""

    def __init__(self, result: CheckResult):
        super().__init__(result.message)
        self.result = result


_STAT_KEYS = ("num_vertices", "num_faces", "num_edges", "num_boundary_vertices",
              "boundary_length", "area", "diagonal")


def check_patch(V, F) -> CheckResult:
    """Validates a triangle patch: disk topology, manifold, consistently oriented, finite,
    no zero-area or duplicate faces (see native/include/flatfit/mesh.h for the order of checks).
    Raises ValueError for wrong shapes/dtypes; mesh problems come back in the result."""
    V = as_vertices(V)
    F = as_faces(F)
    out = native().check_patch(V, F)
    stats = {k: out[k] for k in _STAT_KEYS if k in out}
    return CheckResult(
        ok=bool(out["ok"]),
        problem=str(out["problem"]),
        message=str(out["message"]),
        vertices=np.asarray(out["vertices"], dtype=np.int64).reshape(-1),
        faces=np.asarray(out["faces"], dtype=np.int64).reshape(-1),
        stats=stats,
    )


def require_patch(V, F) -> CheckResult:
    """Like check_patch, but raises PatchError when the mesh is not a valid patch."""
    result = check_patch(V, F)
    if not result.ok:
        raise PatchError(result)
    return result


# --- fitting ----------------------------------------------------------------------------------

def piece_size_warning(named_metres, scale_length: float):
    """A warning where a piece, given as (name, longest extent in metres), would be cut longer
    than 3 m or shorter than 1 cm: most likely the scene's Unit Scale (`scale_length` metres per
    scene unit) is not the model's unit (a model in centimetres in a default scene comes out 100
    times too large). None otherwise."""
    lo, hi = native().SMALLEST_PLAUSIBLE_PIECE_METRES, native().LARGEST_PLAUSIBLE_PIECE_METRES
    for name, metres in named_metres:
        if not lo <= metres <= hi:
            return (f'Piece "{name}" is {metres:.4g} m long at Unit Scale {scale_length:g} '
                    "(metres per scene unit): for a model in centimetres set Scene > Units > Unit "
                    "Scale to 0.01, in millimetres 0.001")
    return None


def orient_upright(U, V, F, up=(0.0, 0.0, 1.0)):
    """U (#n by 2) with every piece turned, never mirrored, as a pattern maker lays it: the
    model's `up` (Blender: the scene's Z), in the piece's plane, along +v, the piece seen from
    the front of the fabric (native piece_orientation.h, the same as the CLI's --up)."""
    return np.asarray(native().orient_upright(
        np.asarray(U, dtype=np.float64), np.asarray(V, dtype=np.float64),
        np.asarray(F, dtype=np.int32).reshape(-1, 3), np.asarray(up, dtype=np.float64)))


FIT_METHODS = ("fl", "direct", "multiscale", "auto")
# "fl": FL-mesh processing + layout only (strain ~0, larger shape error); "direct": fit + relax
# to the strain limit; "multiscale": coarse-to-fine for dense patches (paper Sec. 3); "auto":
# multiscale above 20,000 faces; below, a strain-limited fit on P's own mesh first (from P's
# layout, then from the FL mesh's), and direct where that cannot reach the limit. A native module
# built before multiscale existed knows only "fl" and "direct": there "auto" runs as "direct"
# (see _native_fit).


class FitError(RuntimeError):
    """The fit ran but its result cannot meet its promises (strain limit unreachable, pattern
    overlap, FL processing did not converge). The message says what to change. `best_effort`:
    where only the strain limit was missed, the closest valid result reached (a FitResult whose
    max strain is OVER the limit); None otherwise."""

    def __init__(self, message, best_effort=None):
        super().__init__(message)
        self.best_effort = best_effort


class Cancelled(RuntimeError):
    """The progress callback asked to stop; nothing was produced."""


@dataclasses.dataclass
class FitResult:
    """Result of `fit_patch`. Rows of V and U are the caller's vertices ``input_index``
    (vertices no triangle uses are dropped); F indexes those rows."""

    V: np.ndarray  # #R by 3 float64, the fitted 3D mesh M
    U: np.ndarray  # #R by 2 float64, the flat pattern D at true scale (same units as V)
    F: np.ndarray  # #T by 3 int32, same triangles as the input (renumbered)
    input_index: np.ndarray  # #R int64: row i is the caller's vertex input_index[i]
    metrics: dict  # see native metrics(): max_strain, mean_strain, shape_error_over_diagonal,
    #                boundary_gap, vertex_strain (#R), vertex_distance (#R), ...
    stages: list  # per stage: name, iterations, seconds, shape_error_over_diagonal, max/mean strain
    seconds: float  # wall time of the native fit
    angle_residual: float  # max |2 pi - angle sum| of the FL stage (rad)
    method: str
    max_strain: float  # the strain limit asked for (fraction)
    strain_measure: str = "triangle"  # what the limit was kept on: "triangle" or "edge"
    # method auto's try on the patch's own mesh: "reached" (it gave the result), "not reached"
    # (method direct did), "" (not run)
    own_mesh_try: str = ""

    @property
    def vertex_strain(self) -> np.ndarray:
        """#R per-vertex max strain of the vertex's edges."""
        return np.asarray(self.metrics["vertex_strain"], dtype=np.float64).reshape(-1)

    @property
    def vertex_distance(self) -> np.ndarray:
        """#R per-vertex distance to the input patch."""
        return np.asarray(self.metrics["vertex_distance"], dtype=np.float64).reshape(-1)

    def summary(self) -> str:
        m = self.metrics
        return (f"max strain {100 * m['max_strain']:.3g} %, mean {100 * m['mean_strain']:.3g} %, "
                f"E/diagonal {m['shape_error_over_diagonal']:.3g}, {self.seconds:.2f} s")


def _positive(name: str, value, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
        bound = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a finite {bound} number, got {value!r}")
    return v


def fit_options(method: str = "direct", max_strain: float | None = None, fit_tolerance: float = 0.10,
                w1: float = 0.01, w2: float = 1.0, bending: float = 0.0,
                fit_max_steps: int | None = None, perturbations: int = 10, seed: int = 1,
                perturb_magnitude: float = 0.03, anchors: int = 0, threads: int = 0,
                constrained_stages: int = 4, remesh_levels: int = 0,
                inflation_levels: int = 0, strain_measure: str = "triangle",
                warp: float = 0.0, weft: float = 0.0, shear: float = 0.0,
                grain_angle: float = 90.0, up=(0.0, 0.0, 1.0), seam_edges=None) -> dict:
    """The native options dict, validated (ValueError with the allowed range). Strains are
    fractions (0.05 = 5 %). max_strain: the limit in every direction (default 5 %, or none
    beyond the woven limits where those are given). constrained_stages: barrier stages of the
    final strain-constrained fitting (0 = none); remesh_levels / inflation_levels: the optional
    multiscale refinement steps at levels 1..N (0 = off); strain_measure: what the limit bounds,
    "triangle" (every triangle's principal strains) or "edge" (every edge, the paper's measure).
    Woven fabric: warp / weft (fractions, 0 = none) bound the strain along and across the grain,
    shear (degrees, 0 = none) the change of the angle between them; the grain runs at
    grain_angle degrees from the pattern's u axis (90: +v), and the fit turns each piece so that
    `up` (the model's up, Blender's Z) runs along +v. seam_edges: (k, 2) vertex pairs of the
    patch's boundary edges that are sewn to another piece (or to another part of this one's
    boundary, a dart): each keeps its pattern length within 0.04 % of its 3D length, so both
    sides of a seam agree within 0.1 % over any stretch of it (method direct or auto, one limit,
    below the coarse-to-fine size)."""
    if method not in FIT_METHODS:
        raise ValueError(f"method must be one of {FIT_METHODS}, got {method!r}")
    if strain_measure not in ("triangle", "edge"):
        raise ValueError(f"strain_measure must be 'triangle' or 'edge', got {strain_measure!r}")
    woven = {}
    for name, value in (("warp", warp), ("weft", weft)):
        if value:
            woven[name] = strain_limit(value, name)
    if shear:
        shear = float(shear)
        if not 0 < shear <= 45:
            raise ValueError(f"shear must be above 0 and at most 45 degrees (0 for none), got {shear!r}")
        woven["shear_degrees"] = shear
    if woven:
        if method == "fl":
            raise ValueError("method 'fl' has no strain limit: woven limits need another method")
        woven["grain_degrees"] = _positive("grain_angle", grain_angle, allow_zero=True) % 360.0
        up = np.asarray(up, dtype=np.float64).reshape(-1)
        if up.shape != (3,) or not np.all(np.isfinite(up)):
            raise ValueError(f"up must be 3 finite numbers, got {up!r}")
        woven["up"] = [float(c) for c in up]
    if max_strain is None:
        max_strain = native().MAX_STRAIN_LIMIT if woven else 0.05
    options = {
        "method": method,
        "max_strain": strain_limit(max_strain),
        **woven,
        "fit_tolerance": _positive("fit_tolerance", fit_tolerance),
        "w1": _positive("w1", w1, allow_zero=True),
        "w2": _positive("w2", w2, allow_zero=True),
        "bending": _positive("bending", bending, allow_zero=True),
    }
    if fit_max_steps is not None:
        options["fit_max_steps"] = _whole("fit_max_steps", fit_max_steps, minimum=1)
    options["perturbations"] = _whole("perturbations", perturbations, minimum=0)
    options["seed"] = _whole("seed", seed, minimum=0)
    options["perturb_magnitude"] = _positive("perturb_magnitude", perturb_magnitude, allow_zero=True)
    options["anchors"] = _whole("anchors", anchors, minimum=0)
    options["threads"] = _whole("threads", threads, minimum=0)
    options["constrained_stages"] = _whole("constrained_stages", constrained_stages, minimum=0)
    options["remesh_levels"] = _whole("remesh_levels", remesh_levels, minimum=0)
    options["inflation_levels"] = _whole("inflation_levels", inflation_levels, minimum=0)
    options["strain_measure"] = strain_measure
    if seam_edges is not None and len(seam_edges):
        seams = np.asarray(seam_edges, dtype=np.int64).reshape(-1, 2)
        if seams.min() < 0:
            raise ValueError("seam_edges must be vertex indices (>= 0)")
        options["seam_edges"] = seams.tolist()
    return options


def _whole(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _native_fit(V, F, options, progress):
    """The one call into the native pipeline (a seam for tests)."""
    try:
        return native().fit(V, F, options, progress)
    except ValueError as err:
        # An older native module without multiscale: "auto" means "direct" there. The options
        # are checked before any work, so retrying costs nothing.
        if options.get("method") == "auto" and "unknown method" in str(err):
            return native().fit(V, F, dict(options, method="direct"), progress)
        if options.get("method") == "multiscale" and "unknown method" in str(err):
            raise ValueError("this build of flatfit has no multiscale method: rebuild the native "
                             "module, or choose Auto or Direct") from err
        raise


def fit_patch(V, F, progress=None, **options) -> FitResult:
    """Fits a strain-limited flattenable mesh and its pattern to the patch (V, F).

    `options` are those of fit_options (method, max_strain, fit_tolerance, w1, w2, bending,
    fit_max_steps, perturbations, seed, perturb_magnitude, anchors, threads, constrained_stages,
    remesh_levels, inflation_levels).

    progress(stage: str, fraction: float, candidate: int, candidates: int) -> bool is called
    from the worker (with the GIL held); returning False cancels. It may run in a background
    thread: the native work releases the GIL.

    Raises ValueError (bad arguments), PatchError (not a valid patch; `.result` names the
    offending vertices / faces, in the caller's numbering), FitError, Cancelled. An exception
    raised by `progress` cancels the fit and is re-raised unchanged."""
    V = as_vertices(V)
    F = as_faces(F)
    options = fit_options(**options)
    if progress is not None and not callable(progress):
        raise ValueError("progress must be callable(stage, fraction, candidate, candidates)")
    nat = native()

    callback_error = []

    def report(stage, fraction, candidate, candidates):
        if callback_error:
            return False
        try:
            return progress(stage, fraction, candidate, candidates) is not False
        except BaseException as err:  # noqa: BLE001 - handed back to the caller below
            callback_error.append(err)
            return False

    try:
        out = _native_fit(V, F, options, report if progress is not None else None)
    except nat.Cancelled as err:
        if callback_error:
            raise callback_error[0] from None
        raise Cancelled(str(err) or "cancelled") from err
    except nat.MeshError as err:
        message, problem, vertices, faces = (tuple(err.args) + ("", "", (), ()))[:4]
        raise PatchError(CheckResult(
            ok=False, problem=str(problem or "invalid_patch"), message=str(message),
            vertices=np.asarray(vertices, dtype=np.int64).reshape(-1),
            faces=np.asarray(faces, dtype=np.int64).reshape(-1), stats={})) from err
    except nat.FitError as err:
        best = getattr(err, "best_effort", None)
        raise FitError(str(err), _fit_result(best, options) if best else None) from err
    if callback_error:  # raised on the very last report, after the work was done
        raise callback_error[0]
    return _fit_result(out, options)


def _fit_result(out, options) -> "FitResult":
    """The native fit's dict as a FitResult."""
    return FitResult(
        V=np.asarray(out["V"], dtype=np.float64),
        U=np.asarray(out["U"], dtype=np.float64),
        F=np.asarray(out["F"], dtype=np.int32),
        input_index=np.asarray(out["input_index"], dtype=np.int64).reshape(-1),
        metrics=dict(out["metrics"]),
        stages=[dict(s) for s in out["stages"]],
        seconds=float(out["seconds"]),
        angle_residual=float(out["angle_residual"]),
        method=options["method"],
        max_strain=options["max_strain"],
        strain_measure=str(out.get("strain_measure", "edge")),
        own_mesh_try=str(out.get("own_mesh_try", "")),
    )


def result_metrics(P_V, P_F, V, U, F) -> dict:
    """All metrics (docs/metrics.md) of a result (V, U, F) against the patch
    (P_V, P_F): strains between V and U, shape error against P. Raises ValueError on bad shapes."""
    P_V = as_vertices(P_V, "P_V")
    P_F = as_faces(P_F, "P_F")
    V = as_vertices(V)
    U = as_pattern(U, len(V))
    F = as_faces(F)
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise ValueError(f"F holds indices outside 0..{len(V) - 1}")
    return native().metrics(P_V, P_F, V, U, F)


# --- placing a result into the caller's vertex numbering --------------------------------------

def scatter_rows(values, index, num_rows: int, fill) -> np.ndarray:
    """A (num_rows, ...) array holding `fill` (broadcast) with rows `index` set to `values`."""
    values = np.asarray(values)
    index = np.asarray(index, dtype=np.int64).reshape(-1)
    if len(values) != len(index):
        raise ValueError(f"{len(values)} rows for {len(index)} indices")
    if index.size and (index.min() < 0 or index.max() >= num_rows):
        raise ValueError(f"row indices outside 0..{num_rows - 1}")
    fill = np.asarray(fill, dtype=values.dtype)
    out = np.broadcast_to(fill, (num_rows,) + values.shape[1:]).copy()
    out[index] = values
    return out


def local_float32(world, matrix, old_world=None, old_local=None) -> np.ndarray:
    """The float32 local coordinates a Blender mesh stores for world positions `world` (#V by 3)
    under the 4x4 object `matrix`. Rows equal to `old_world` keep `old_local` bit for bit, so
    vertices the fit did not move (the boundary) do not pick up round-off."""
    world = as_vertices(world, "world")
    matrix = np.asarray(matrix, dtype=np.float64)
    inv = np.linalg.inv(matrix)
    local = (world @ inv[:3, :3].T + inv[:3, 3]).astype(np.float32)
    if old_world is not None and old_local is not None:
        same = np.all(world == np.asarray(old_world, dtype=np.float64), axis=1)
        local[same] = np.asarray(old_local, dtype=np.float32)[same]
    return local


def world_from_local(local, matrix) -> np.ndarray:
    """World positions (float64) of local coordinates under the 4x4 `matrix`, computed the way
    mesh_io.read_positions does, so metrics of stored data match what a reader sees."""
    local = np.asarray(local, dtype=np.float64)
    matrix = np.asarray(matrix, dtype=np.float64)
    return local @ matrix[:3, :3].T + matrix[:3, 3]


# --- several patches in one mesh ----------------------------------------------------------------

@dataclasses.dataclass
class PatchFit:
    """One patch of a `fit_mesh` result."""

    patch: "_patches.Patch"  # name, triangles (rows of the mesh's F), vertices, local F
    fit: FitResult  # in the patch's local numbering
    U: np.ndarray  # #local vertices by 2: fit.U with the piece upright (orient_upright)
    offset: np.ndarray  # (2,) translation of this piece in the packed layout

    @property
    def name(self) -> str:
        return self.patch.name

    def pattern(self) -> np.ndarray:
        """#local vertices by 2: the piece's pattern points in the packed layout (true scale)."""
        return self.U + self.offset


@dataclasses.dataclass
class MeshFitResult:
    """Result of `fit_mesh`: one mesh, one or more patches fitted separately, one layout."""

    V: np.ndarray  # #V by 3 float64: the result's vertices (same topology: every vertex of the
    #                input, those of no triangle unchanged)
    corner_U: np.ndarray  # #T by 3 by 2: pattern point of each triangle corner, packed, true scale
    patches: list  # PatchFit per patch, in label order (patch: the result's patch)
    metrics: dict  # combined over patches, see combine_metrics
    seconds: float  # wall time of the whole call
    method: str
    max_strain: float  # the limit asked for (fraction)
    F: np.ndarray = None  # #T by 3: the result's triangles (the input's unless remeshed)
    remeshed: bool = False  # the fit changed the connectivity (method "multiscale")
    input_patches: list = None  # the input's patches.Patch, in the same order
    source_vertex: np.ndarray = None  # remeshed: #V input vertex at the same position, or -1

    def summary(self) -> str:
        m = self.metrics
        pieces = f"{len(self.patches)} patches, " if len(self.patches) > 1 else ""
        return (f"{pieces}max strain {100 * m['max_strain']:.3g} %, mean {100 * m['mean_strain']:.3g} %, "
                f"E/diagonal {m['shape_error_over_diagonal']:.3g}, {self.seconds:.2f} s")


def _area(V, F) -> float:
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if not len(F):
        return 0.0
    return 0.5 * float(np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]),
                                      axis=1).sum())


def combine_metrics(parts, num_vertices: int, diagonal: float) -> dict:
    """Metrics of a whole mesh from its patches' metrics. parts: (rows, metrics dict, area of
    the patch's M) per patch, rows: the whole mesh's vertex of each vertex of the patch's M. Max values are maxima; the mean strain is the mean over all
    patches' edges (a seam edge counts once per side); E is area-weighted (E's weights, the
    Voronoi areas of M, sum to M's area, so this is E over the whole M) and divided by the
    whole input's bounding-box diagonal. vertex_strain / vertex_distance / vertex_warp /
    vertex_weft / vertex_shear_degrees: #V, the max over the patches a vertex belongs to (0 for
    vertices of no triangle); max_warp / max_weft / max_shear_degrees: woven strains with the
    grain along each piece's +v."""
    out = {"max_strain": 0.0, "mean_strain": 0.0, "shape_error": 0.0,
           "shape_error_over_diagonal": 0.0, "max_distance_m_to_p": 0.0,
           "max_distance_p_to_m": 0.0, "boundary_gap": 0.0, "flipped": 0, "degenerate": 0,
           "overlaps": False, "max_principal_strain": 0.0, "max_warp": 0.0, "max_weft": 0.0,
           "max_shear_degrees": 0.0}
    woven_keys = ("vertex_warp", "vertex_weft", "vertex_shear_degrees")
    woven = {key: np.zeros(num_vertices) for key in woven_keys}
    face_woven = {"warp_strain": [], "weft_strain": [], "shear_degrees": []}
    strain = np.zeros(num_vertices)
    principal = np.zeros(num_vertices)
    face_strain, face_area = [], []
    distance = np.zeros(num_vertices)
    edges = area = 0.0
    for rows, m, a in parts:
        ne = len(m["edge_strain"])
        out["mean_strain"] += m["mean_strain"] * ne
        edges += ne
        out["shape_error"] += m["shape_error"] * a
        area += a
        for key in ("max_strain", "max_distance_m_to_p", "max_distance_p_to_m", "boundary_gap",
                    "max_principal_strain", "max_warp", "max_weft", "max_shear_degrees"):
            out[key] = max(out[key], float(m[key]))
        for key in woven_keys:
            np.maximum.at(woven[key], rows, np.asarray(m[key], dtype=np.float64).reshape(-1))
        face_strain.append(np.asarray(m["principal_strain"], dtype=np.float64).reshape(-1))
        for key in face_woven:
            face_woven[key].append(np.abs(np.asarray(m[key], dtype=np.float64).reshape(-1)))
        face_area.append(np.asarray(m["pattern_area"], dtype=np.float64).reshape(-1))
        np.maximum.at(principal, rows, np.asarray(m["vertex_principal_strain"], dtype=np.float64).reshape(-1))
        out["flipped"] += int(m["flipped"])
        out["degenerate"] += int(m["degenerate"])
        out["overlaps"] = bool(out["overlaps"] or m["overlaps"])
        np.maximum.at(strain, rows, np.asarray(m["vertex_strain"], dtype=np.float64).reshape(-1))
        np.maximum.at(distance, rows, np.asarray(m["vertex_distance"], dtype=np.float64).reshape(-1))
    out["mean_strain"] = out["mean_strain"] / edges if edges else 0.0
    out["shape_error"] = out["shape_error"] / area if area else 0.0
    out["shape_error_over_diagonal"] = out["shape_error"] / diagonal if diagonal > 0 else 0.0
    out["vertex_strain"] = strain
    out["vertex_principal_strain"] = principal
    out["principal_strain"] = np.concatenate(face_strain) if face_strain else np.zeros(0)
    out["pattern_area"] = np.concatenate(face_area) if face_area else np.zeros(0)
    out["vertex_distance"] = distance
    out.update(woven)
    for key, values in face_woven.items():  # magnitudes per face
        out[key] = np.concatenate(values) if values else np.zeros(0)
    out["num_patches"] = len(parts)
    return out


def woven_vertex_ratio(metrics: dict, warp: float, weft: float, shear: float) -> np.ndarray:
    """#V: per vertex, the largest of its warp, weft and shear over their limits (fractions and
    degrees; 0 = no limit), from metrics of result_metrics, a fit or combine_metrics: 1 is at a
    limit, above 1 past it."""
    ratio = np.zeros(len(np.asarray(metrics["vertex_warp"]).reshape(-1)))
    for key, limit in (("vertex_warp", warp), ("vertex_weft", weft), ("vertex_shear_degrees", shear)):
        if limit > 0:
            ratio = np.maximum(ratio, np.asarray(metrics[key], dtype=np.float64).reshape(-1) / limit)
    return ratio


def woven_area_fraction_over(metrics: dict, warp: float, weft: float, shear: float) -> float:
    """The fraction of the pattern's area whose triangles are past a woven limit (0 = none)."""
    over = np.zeros(len(np.asarray(metrics["pattern_area"]).reshape(-1)), dtype=bool)
    for key, limit in (("warp_strain", warp), ("weft_strain", weft), ("shear_degrees", shear)):
        if limit > 0:
            over |= np.abs(np.asarray(metrics[key], dtype=np.float64).reshape(-1)) > limit
    area = np.asarray(metrics["pattern_area"], dtype=np.float64).reshape(-1)
    total = float(area.sum())
    return float(area[over].sum()) / total if total > 0 else 1.0


def area_fraction_over(metrics: dict, limit: float) -> float:
    """The fraction of the pattern's area whose triangles' principal strain exceeds `limit`
    (metrics: of result_metrics, a fit or combine_metrics)."""
    strain = np.asarray(metrics["principal_strain"], dtype=np.float64).reshape(-1)
    area = np.asarray(metrics["pattern_area"], dtype=np.float64).reshape(-1)
    total = float(area.sum())
    return float(area[strain > limit].sum()) / total if total > 0 else 1.0


def _diagonal(V, F) -> float:
    used = np.unique(np.asarray(F).reshape(-1))
    if not used.size:
        return 0.0
    P = np.asarray(V)[used]
    return float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))


def corner_pattern(patch_fits, num_triangles: int) -> np.ndarray:
    """#T by 3 by 2 corner pattern points of the packed layout."""
    out = np.zeros((num_triangles, 3, 2))
    for pf in patch_fits:
        out[pf.patch.triangles] = pf.pattern()[pf.patch.F]
    return out


def mesh_metrics(P_V, P_F, patch_list, V, corner_U, out_patches=None) -> dict:
    """Combined metrics of a result (V #V by 3, corner_U #T by 3 by 2 over the result's
    triangles) against the input (P_V, P_F), patch by patch (patch_list: the input's
    patches.Patch; out_patches: the result's, when the fit changed the topology). The operators
    call it on the data as Blender stores it (float32) so that the figures match what any
    reader recomputes."""
    P_V = as_vertices(P_V, "P_V")
    P_F = as_faces(P_F, "P_F")
    V = as_vertices(V)
    corner_U = np.asarray(corner_U, dtype=np.float64).reshape(-1, 3, 2)
    parts = []
    for pin, pout in zip(patch_list, out_patches or patch_list):
        U = np.zeros((len(pout.vertices), 2))
        U[pout.F.reshape(-1)] = corner_U[pout.triangles].reshape(-1, 2)
        Vp = V[pout.vertices]
        m = result_metrics(P_V[pin.vertices], pin.F, Vp, U, pout.F)
        parts.append((pout.vertices, m, _area(Vp, pout.F)))
    return combine_metrics(parts, len(V), _diagonal(P_V, P_F))


def default_workers(num_patches: int) -> int:
    """Patches fitted at once: one per core, at most one per patch."""
    return max(1, min(num_patches, os.cpu_count() or 1))


def fit_mesh(V, F, triangle_patch=None, names=None, progress=None, gap=None, workers=None, darts=None,
             sew=True, **options) -> MeshFitResult:
    """Fits every patch of a mesh and lays the pieces out in one pattern.

    V #V by 3, F #T by 3 (triangles). triangle_patch: #T patch label of each triangle (0..k-1;
    default: one patch, or use patches.polygon_patches to split along seams / loose parts).
    names: k patch names. gap: space between pieces in the layout (length; default 5 % of
    the largest piece). workers: patches fitted at once (default one per core; each fit then
    uses cpu_count // workers threads for its candidates unless `threads` is given; the result
    does not depend on either). darts: #D by 2 mesh vertex pairs, edges along which a patch is
    cut open (patches.cut_open: seams that start on its boundary and end inside it); each side
    of a dart is then boundary, kept where it is in 3D, and the pattern opens the dart (its two
    sides are one seam of the piece for the export). sew: where patches share boundary edges (a
    seam between them, or a dart's two sides), hold each such edge's pattern length to its 3D
    length (fit_options' seam_edges), so that both sides of every seam agree within 0.1 % over
    any stretch of it. options: as fit_patch.

    progress(stage, fraction, candidate, candidates, patch, patches) -> bool; False cancels.

    Every patch interpolates its boundary, so vertices shared by neighbouring patches along a
    seam stay where they are and the patches still meet. Raises like fit_patch; an error in one
    patch stops the others and names the patch (PatchError indices are the mesh's own)."""
    start = _now()
    V = as_vertices(V)
    F = as_faces(F)
    checked = fit_options(**options)  # validate before any work
    if triangle_patch is None:
        triangle_patch = np.zeros(len(F), dtype=np.int64)
    patch_list = _patches.split_triangles(F, triangle_patch, names)
    if darts is not None and len(darts):
        patch_list = [_patches.cut_open(p, darts) for p in patch_list]
    if not patch_list:
        raise PatchError(CheckResult(ok=False, problem="empty", message="The mesh has no faces.",
                                     vertices=np.empty(0, np.int64), faces=np.empty(0, np.int64),
                                     stats={}))
    if workers is None:
        workers = default_workers(len(patch_list))
    workers = _whole("workers", workers, minimum=1)
    if "threads" not in options and workers > 1:
        options = dict(options, threads=max(1, (os.cpu_count() or 1) // workers))
    if progress is not None and not callable(progress):
        raise ValueError("progress must be callable")

    # Each patch's boundary edges that another patch (or its own other side, along a dart) shares:
    # the fit holds their pattern lengths to their 3D lengths, so the seams match.
    seams_of = _patches.shared_boundary_edges(patch_list) if sew else [[] for _ in patch_list]
    stop = []  # set once any patch fails or cancels: the others stop at their next report

    def run(k, patch):
        def report(stage, fraction, candidate, candidates):
            if stop:
                return False
            if progress is None:
                return True
            return progress(stage, fraction, candidate, candidates, k, len(patch_list))
        try:
            seams = seams_of[k]
            # Where the fit cannot keep them (pipeline.h: keepsSeams) the patch is fitted unsewn.
            sewn = len(seams) and native().keeps_seams(len(patch.F), checked)
            extra = {"seam_edges": seams} if sewn else {}
            return fit_patch(V[patch.vertices], patch.F, progress=report, **options, **extra)
        except BaseException:
            stop.append(k)
            raise

    results = [None] * len(patch_list)
    errors = {}
    if workers == 1 or len(patch_list) == 1:
        for k, patch in enumerate(patch_list):
            try:
                results[k] = run(k, patch)
            except BaseException as err:  # noqa: BLE001 - re-raised below
                errors[k] = err
                break
    else:
        with concurrent.futures.ThreadPoolExecutor(max_workers=workers,
                                                   thread_name_prefix="flatfit-patch") as pool:
            futures = [pool.submit(run, k, p) for k, p in enumerate(patch_list)]
            for k, fut in enumerate(futures):
                try:
                    results[k] = fut.result()
                except BaseException as err:  # noqa: BLE001 - re-raised below
                    errors[k] = err
    if errors:
        _raise_patch_error(errors, stop, patch_list)

    if any(not _same_topology(p, r) for p, r in zip(patch_list, results)):
        if any(len(p.vertices) != len(np.unique(p.vertices)) for p in patch_list):
            raise FitError("a patch with darts was fitted by the coarse-to-fine method, whose result has "
                           "its own mesh: fit patches with darts with method direct, or below 20,000 "
                           "faces with method auto")
        return _assemble_remeshed(V, F, patch_list, results, gap, checked, start)

    out_V = V.copy()
    assigned = np.zeros(len(V), dtype=bool)
    for patch, r in zip(patch_list, results):
        rows = patch.vertices[r.input_index]
        shared = assigned[rows]
        if not np.array_equal(out_V[rows[shared]], r.V[shared]):
            raise FitError(f"{patch.name}: vertices it shares with another patch moved, so the "
                           "patches would no longer meet (please report this)")
        out_V[rows] = r.V
        assigned[rows] = True

    oriented = []  # each piece turned (never mirrored) as its 3D shape faces the viewer
    for patch, r in zip(patch_list, results):
        U = np.zeros((len(patch.vertices), 2))
        # A woven fit turned its pattern already: its grain must stay where the fit put it.
        U[r.input_index] = r.U if r.strain_measure == "woven" else orient_upright(r.U, r.V, r.F)
        oriented.append(U)
    pieces = [U[np.unique(p.F)] for U, p in zip(oriented, patch_list)]
    if gap is None:
        extent = max(float(np.max(p.max(axis=0) - p.min(axis=0))) for p in pieces)
        gap = 0.05 * extent
    offsets = _patches.pack_offsets(pieces, gap)
    patch_fits = [PatchFit(patch=p, fit=r, U=U, offset=o)
                  for p, r, U, o in zip(patch_list, results, oriented, offsets)]
    parts = [(p.vertices[r.input_index], r.metrics, _area(r.V, r.F))
             for p, r in zip(patch_list, results)]
    return MeshFitResult(
        V=out_V, corner_U=corner_pattern(patch_fits, len(F)), patches=patch_fits,
        metrics=combine_metrics(parts, len(V), _diagonal(V, F)), seconds=_now() - start,
        method=checked["method"], max_strain=checked["max_strain"], F=F, remeshed=False,
        input_patches=patch_list)


def _same_topology(patch, r) -> bool:
    """Whether fit result r has the patch's own triangles (rows follow input_index)."""
    return (len(r.V) == len(r.input_index) and r.F.shape == patch.F.shape
            and np.array_equal(r.input_index[r.F], patch.F))


def _boundary_vertices(F) -> np.ndarray:
    return np.unique(_patches.boundary_edges(F))


def _place_pieces(patch_list, oriented, gap):
    pieces = [U[np.unique(p.F)] for U, p in zip(oriented, patch_list)]
    if gap is None:
        gap = 0.05 * max(float(np.max(p.max(axis=0) - p.min(axis=0))) for p in pieces)
    return _patches.pack_offsets(pieces, gap)


def _assemble_remeshed(V, F, patch_list, results, gap, checked, start) -> MeshFitResult:
    """One mesh from patch results with their own connectivity (multiscale). A boundary vertex
    of a patch's M sits at an exact position of its patch's boundary (the fit's promise), so
    patches that shared a seam share those vertices again: boundary vertices at the same
    position become one vertex. Interior vertices are each patch's own."""
    rows_of, source = [], []  # source[row]: input vertex at that position, or -1
    key_to_row = {}
    n = 0  # rows are created in order
    for patch, r in zip(patch_list, results):
        rows = np.full(len(r.V), -1, dtype=np.int64)
        input_at = {V[v].tobytes(): v for v in patch.vertices[_boundary_vertices(patch.F)]}
        for i in _boundary_vertices(r.F):
            key = r.V[i].tobytes()
            if key not in key_to_row:
                key_to_row[key] = n
                source.append(input_at.get(key, -1))
                n += 1
            rows[i] = key_to_row[key]
        inner = rows < 0
        rows[inner] = n + np.arange(int(inner.sum()))
        n += int(inner.sum())
        source += [-1] * int(inner.sum())
        rows_of.append(rows)
    out = np.empty((n, 3))
    for rows, r in zip(rows_of, results):
        out[rows] = r.V  # shared rows get the same position from each side
    F_out = np.vstack([rows[r.F] for rows, r in zip(rows_of, results)]).astype(np.int32)
    label = np.repeat(np.arange(len(results)), [len(r.F) for r in results])
    out_patches = _patches.split_triangles(F_out, label, [p.name for p in patch_list])
    oriented = []
    for pout, rows, r in zip(out_patches, rows_of, results):
        U = np.zeros((len(pout.vertices), 2))
        U[np.searchsorted(pout.vertices, rows)] = (r.U if r.strain_measure == "woven"
                                                   else orient_upright(r.U, r.V, r.F))
        oriented.append(U)
    offsets = _place_pieces(out_patches, oriented, gap)
    patch_fits = [PatchFit(patch=p, fit=r, U=U, offset=o)
                  for p, r, U, o in zip(out_patches, results, oriented, offsets)]
    parts = [(rows, r.metrics, _area(r.V, r.F)) for rows, r in zip(rows_of, results)]
    return MeshFitResult(
        V=out, corner_U=corner_pattern(patch_fits, len(F_out)), patches=patch_fits,
        metrics=combine_metrics(parts, n, _diagonal(V, F)), seconds=_now() - start,
        method=checked["method"], max_strain=checked["max_strain"], F=F_out, remeshed=True,
        input_patches=patch_list, source_vertex=np.asarray(source, dtype=np.int64))


def _raise_patch_error(errors, stop, patch_list):
    """Re-raises the error of the patch that failed first (not a Cancelled it caused)."""
    first = stop[0] if stop and stop[0] in errors else min(errors)
    err = errors[first]
    if isinstance(err, Cancelled) or not isinstance(err, Exception):
        raise err
    patch = patch_list[first]
    prefix = f"{patch.name}: " if len(patch_list) > 1 else ""
    if isinstance(err, PatchError):
        r = err.result
        verts = r.vertices[(r.vertices >= 0) & (r.vertices < len(patch.vertices))]
        faces = r.faces[(r.faces >= 0) & (r.faces < len(patch.triangles))]
        raise PatchError(dataclasses.replace(
            r, message=prefix + r.message, vertices=patch.vertices[verts],
            faces=patch.triangles[faces])) from err
    darted = len(patch.vertices) != len(np.unique(patch.vertices))
    if darted and isinstance(err, FitError) and "overlaps itself" in str(err):
        # A dart only opens where the cloth bulges; where the surface is saddle-shaped its legs
        # would have to cross.
        raise FitError(prefix + str(err) + " With darts: a dart whose legs cross in the pattern lies where the "
                       "surface is saddle-shaped; remove that dart or move it to where the piece bulges.") from err
    if prefix:
        if isinstance(err, (FitError, ValueError)):
            raise type(err)(prefix + str(err)) from err
    raise err


def _now() -> float:
    import time
    return time.perf_counter()


def normalised_layout(corner_U):
    """(corner_U moved and scaled uniformly into the unit square, scale) where scale is the
    length of one UV unit (true-scale lengths = normalised lengths * scale)."""
    corner_U = np.asarray(corner_U, dtype=np.float64)
    flat = corner_U.reshape(-1, 2)
    if not len(flat):
        return corner_U.copy(), 1.0
    lo = flat.min(axis=0)
    scale = float(np.max(flat.max(axis=0) - lo))
    if not scale > 0:
        scale = 1.0
    return (corner_U - lo) / scale, scale


def obj_axes(V_blender) -> np.ndarray:
    """Blender world coordinates (Z up) in the OBJ convention (Y up, -Z forward): (x, z, -y), the
    inverse of what Blender's OBJ importer does with its default axes."""
    V = np.asarray(V_blender, dtype=np.float64)
    return np.column_stack([V[:, 0], V[:, 2], -V[:, 1]])


def write_result_obj(path, V, F, corner_U, patch_list=None, position_digits=9) -> None:
    """Writes the file contract (docs/cli.md): `v` (M), `vt` (pattern), `f a/ta b/tb c/tc`.
    With one patch there is one vt per vertex, in vertex order (vertices of no triangle get
    0 0); with several, one vt per (vertex, piece) and a `g NAME` line before each piece.
    position_digits: significant digits of the `v` lines (7 for Blender's single-precision
    positions: the digits they hold, so numbers read from a file come back as written)."""
    V = as_vertices(V)
    F = as_faces(F)
    corner_U = np.asarray(corner_U, dtype=np.float64).reshape(len(F), 3, 2)
    if patch_list is None:
        patch_list = _patches.split_triangles(F, np.zeros(len(F), dtype=np.int64))
    d = int(position_digits)
    lines = [f"v {x:.{d}g} {y:.{d}g} {z:.{d}g}\n" for x, y, z in V]
    if len(patch_list) == 1:
        T = np.zeros((len(V), 2))
        T[F.reshape(-1)] = corner_U.reshape(-1, 2)
        corner_t = F.astype(np.int64)
        groups = [(None, np.arange(len(F)))]
    else:
        rows, corner_t, base = [], np.zeros((len(F), 3), dtype=np.int64), 0
        groups = []
        for patch in patch_list:
            U = np.zeros((len(patch.vertices), 2))
            U[patch.F.reshape(-1)] = corner_U[patch.triangles].reshape(-1, 2)
            rows.append(U)
            corner_t[patch.triangles] = patch.F + base
            base += len(U)
            groups.append((patch.name, patch.triangles))
        T = np.vstack(rows)
    lines += [f"vt {u:.9g} {v:.9g}\n" for u, v in T]
    for name, tris in groups:
        if name is not None:
            lines.append(f"g {name.replace(' ', '_')}\n")
        for (a, b, c), (ta, tb, tc) in zip(F[tris] + 1, corner_t[tris] + 1):
            lines.append(f"f {a}/{ta} {b}/{tb} {c}/{tc}\n")
    with open(path, "w", encoding="utf-8") as fh:
        fh.writelines(lines)
