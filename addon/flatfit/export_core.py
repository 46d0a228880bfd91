"""bpy-free pattern export: cutting patterns (SVG, DXF, PDF at 1:1) from a flat pattern.

Batch scripts import this module directly (``sys.path.insert(0, "addon"); from flatfit import
export_core``); it never imports bpy. The geometry (pieces, seam allowance, grain line,
placement) and the writers are native (``_flatfit_native.export_pattern``, see
native/include/flatfit/pattern_export.h); here shapes are checked (``ValueError``) and Blender's
per-corner UVs become one pattern vertex per distinct (vertex, UV) pair.

Units: the pattern's coordinates are in scene units; ``unit_scale`` says how many metres one is
(Blender's ``scene.unit_settings.scale_length``). Lengths in the options are millimetres.
"""

from __future__ import annotations

import numpy as np

from . import core

DEFAULT_SEAM_ALLOWANCE_MM = 10.0
DEFAULT_NOTCH_SPACING_MM = 100.0  # notches every 10 cm along shared seams


def unit_from_scene(system: str, scale_length: float) -> tuple[str, float]:
    """(file unit "mm" or "in", metres per scene unit) from Blender's unit settings
    (``unit_settings.system`` 'NONE' | 'METRIC' | 'IMPERIAL', ``unit_settings.scale_length``).
    Imperial scenes export in inches, the others in millimetres; without a unit system one
    scene unit is still taken as ``scale_length`` metres (1 m by default)."""
    if not (scale_length > 0) or not np.isfinite(scale_length):
        raise ValueError(f"the scene's unit scale must be positive, got {scale_length}")
    return ("in" if system == 'IMPERIAL' else "mm"), float(scale_length)


def size_warning(pieces, scale_length: float):
    """core.piece_size_warning for export_pattern's summary (`pieces`, lengths in mm)."""
    return core.piece_size_warning([(p["name"], p["longest_extent"] / 1000.0) for p in pieces], scale_length)


def pattern_from_corners(V, tri_vertices, tri_uv):
    """One pattern vertex per distinct (mesh vertex, UV) pair of the triangle corners.

    V #V by 3 (positions), tri_vertices #T by 3 (mesh vertex of each corner), tri_uv #T by 3 by 2
    (UV of each corner). Returns (U #P by 2 float64, F #T by 3 int32, V_pattern #P by 3 float64):
    a UV seam splits a vertex into one pattern vertex per side, so several UV islands come out
    as several pieces and each pattern vertex keeps its 3D position (for strain)."""
    V = core.as_vertices(V)
    tri_vertices = np.asarray(tri_vertices)
    tri_uv = np.asarray(tri_uv, dtype=np.float64)
    if tri_vertices.ndim != 2 or tri_vertices.shape[1] != 3:
        raise ValueError(f"tri_vertices must be (T, 3), got shape {tri_vertices.shape}")
    if tri_uv.shape != tri_vertices.shape + (2,):
        raise ValueError(f"tri_uv must be (T, 3, 2) matching tri_vertices, got shape {tri_uv.shape}")
    if tri_vertices.size and (tri_vertices.min() < 0 or tri_vertices.max() >= len(V)):
        raise ValueError("tri_vertices refers to vertices that do not exist")
    if not np.all(np.isfinite(tri_uv)):
        raise ValueError("the UV map has non-finite coordinates")
    corners = np.column_stack([tri_vertices.reshape(-1).astype(np.float64), tri_uv.reshape(-1, 2)])
    unique, inverse = np.unique(corners, axis=0, return_inverse=True)
    U = np.ascontiguousarray(unique[:, 1:])
    F = inverse.reshape(-1, 3).astype(np.int32)
    Vp = np.ascontiguousarray(V[unique[:, 0].astype(np.int64)])
    return U, F, Vp


def woven_note(warp: float, weft: float, shear: float) -> str:
    """The line an export writes under each piece fitted to woven limits (fractions, degrees;
    0 = none), e.g. "woven: warp 1 %, weft 3 %, shear 8 deg along the grain line"."""
    parts = [f"{name} {value:g}{unit}" for name, value, unit in
             (("warp", 100 * warp, " %"), ("weft", 100 * weft, " %"), ("shear", shear, " deg")) if value > 0]
    return "woven: " + ", ".join(parts) + " along the grain line" if parts else ""


def export_pattern(U, F, V=None, svg=None, dxf=None, pdf=None, *, unit="mm", unit_scale=1.0,
                   seam_allowance=DEFAULT_SEAM_ALLOWANCE_MM, grain=90.0, names=None,
                   name_prefix="piece", strain_colours=False, strain_colour_max=0.05,
                   test_rectangle=True, tile="none", overlap=10.0, **more):
    """Writes the pattern (U #P by 2 in scene units, F #T by 3; V #P by 3 for strain colours)
    to each given path: svg, dxf (ASCII R12), pdf. Lengths (seam_allowance, overlap, and gap,
    margin, sheet_width, text_height, paper_margin in `more`) are millimetres; unit is the unit
    of the files ("mm" or "in"). grain: "principal" or an angle in degrees from the u axis (90,
    the default: along +v, the model's up for a pattern the add-on laid upright).
    tile: "none", "a4" or "letter" (PDF). `more` may also hold note, a line written under every
    piece's name (woven_note), notch_spacing (mm, 0: at seam ends only) and seam_marks (False:
    none). Where pieces share seams (pattern vertices at the same point of V, as a UV seam
    writes them), each seam gets a letter on both sides and notches at its ends and every
    notch_spacing of its 3D length (default 100 mm). Returns the native summary dict (pieces
    with seam_length in mm, seams with label, 3D length and each side's pattern_length in mm,
    sheet_width/height in mm, written paths, pdf_pages)."""
    U = np.asarray(U)
    if U.ndim != 2 or U.shape[1] != 2:
        raise ValueError(f"U must be an (n, 2) array of pattern coordinates, got shape {U.shape}")
    U = np.ascontiguousarray(U, dtype=np.float64)
    F = core.as_faces(F)
    V = np.zeros((0, 3)) if V is None else core.as_vertices(V)
    if V.shape[0] not in (0, U.shape[0]):
        raise ValueError(f"V has {V.shape[0]} rows, U has {U.shape[0]}: one 3D point per pattern vertex")
    if strain_colours and V.shape[0] == 0:
        raise ValueError("strain colours need V, the 3D position of each pattern vertex")
    if unit not in ("mm", "in"):
        raise ValueError(f"unit must be 'mm' or 'in', got {unit!r}")
    if tile not in ("none", "a4", "letter"):
        raise ValueError(f"tile must be 'none', 'a4' or 'letter', got {tile!r}")
    if not (svg or dxf or pdf):
        raise ValueError("nothing to write: give svg, dxf and/or pdf paths")
    options = dict(unit=unit, unit_scale=float(unit_scale), seam_allowance=float(seam_allowance),
                   grain=grain if grain == "principal" else float(grain), name_prefix=name_prefix,
                   strain_colours=bool(strain_colours), strain_colour_max=float(strain_colour_max),
                   test_rectangle=bool(test_rectangle), tile=tile, overlap=float(overlap), **more)
    if names:
        options["names"] = list(names)
    return core.native().export_pattern(U, F, V, svg or "", dxf or "", pdf or "", options)
