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
