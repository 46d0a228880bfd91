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

import dataclasses
import importlib

import numpy as np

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


def strain_fraction(percent: float) -> float:
    """Converts the panel's percentage (5.0 means 5 %) into the library's fraction (0.05)."""
    value = float(percent)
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

FIT_METHODS = ("fl", "direct")  # "fl": FL-mesh processing + layout only (strain ~0, larger
#                                  shape error); "direct": fit + relax to the strain limit


class FitError(RuntimeError):
    """The fit ran but its result cannot meet its promises (strain limit unreachable, pattern
    overlap, FL processing did not converge). The message says what to change."""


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


def fit_options(method: str = "direct", max_strain: float = 0.05, fit_tolerance: float = 0.10,
                w1: float = 0.01, w2: float = 1.0, bending: float = 0.0,
                fit_max_steps: int | None = None, perturbations: int = 10, seed: int = 1,
                perturb_magnitude: float = 0.03, anchors: int = 0, threads: int = 0) -> dict:
    """The native options dict, validated (ValueError with the allowed range). Strains are
    fractions (0.05 = 5 %)."""
    if method not in FIT_METHODS:
        raise ValueError(f"method must be one of {FIT_METHODS}, got {method!r}")
    options = {
        "method": method,
        "max_strain": _positive("max_strain", max_strain),
        "fit_tolerance": _positive("fit_tolerance", fit_tolerance),
        "w1": _positive("w1", w1, allow_zero=True),
        "w2": _positive("w2", w2, allow_zero=True),
        "bending": _positive("bending", bending, allow_zero=True),
    }
    if options["max_strain"] >= 1.0:
        raise ValueError(f"max_strain is a fraction (0.05 = 5 %) below 1, got {max_strain!r}")
    if fit_max_steps is not None:
        options["fit_max_steps"] = _whole("fit_max_steps", fit_max_steps, minimum=1)
    options["perturbations"] = _whole("perturbations", perturbations, minimum=0)
    options["seed"] = _whole("seed", seed, minimum=0)
    options["perturb_magnitude"] = _positive("perturb_magnitude", perturb_magnitude, allow_zero=True)
    options["anchors"] = _whole("anchors", anchors, minimum=0)
    options["threads"] = _whole("threads", threads, minimum=0)
    return options


def _whole(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _native_fit(V, F, options, progress):
    """The one call into the native pipeline (a seam for tests)."""
    return native().fit(V, F, options, progress)


def fit_patch(V, F, progress=None, **options) -> FitResult:
    """Fits a strain-limited flattenable mesh and its pattern to the patch (V, F).

    `options` are those of fit_options (method, max_strain, fit_tolerance, w1, w2, bending,
    fit_max_steps, perturbations, seed, perturb_magnitude, anchors, threads).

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
        raise FitError(str(err)) from err
    if callback_error:  # raised on the very last report, after the work was done
        raise callback_error[0]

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
    )


def result_metrics(P_V, P_F, V, U, F) -> dict:
    """All metrics (ARCHITECTURE.md definitions) of a result (V, U, F) against the patch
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
