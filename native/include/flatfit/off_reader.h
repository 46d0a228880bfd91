// Reads an OFF file (Geomview's Object File Format, ASCII) into a polygon soup: flatfit's own
// parser, used by readMesh (mesh_io.h) instead of OpenMesh's, which loops for ever on a header
// that promises more than the file holds.
//
// Supported: the header keyword `OFF` and its variants with extra per-vertex values, any of
// `ST` (texture s t), `C` (colour r g b [a]) and `N` (normal) in Geomview's order, e.g. COFF,
// NOFF, CNOFF, STOFF, STCNOFF (the extra values are checked to be numbers and skipped); counts
// on the header line itself ("OFF 8 6 0", also the "OFF8 6 0" some exporters write); `#`
// comments and blank lines anywhere; the counts line "vertices faces [edges]"; one vertex
// "x y z ..." per line (kept exactly as double); one face "n i0 ... i(n-1)" per line with an
// optional colour (1, 3 or 4 values) after it, ignored. Polygons stay polygons.
// Refused with a message: 4OFF / nOFF (4D, n-dimensional), "OFF BINARY".
//
// Never trusts the header: the counts are checked against the bytes after them before anything
// is allocated, and every malformed input throws std::runtime_error "cannot read 'NAME': line L:
// ..." saying what is wrong: no OFF keyword, missing / negative / non-numeric counts, counts the
// file cannot hold, truncated vertex or face lists, wrong number of values on a line, non-numeric
// values, NUL or control bytes, faces with fewer than three corners, vertex indices outside
// 0..#V-1. NaN / Inf coordinates are returned as read.
//
// Cost: one pass over the bytes; O(file size) time and memory.
#pragma once

#include <string>
#include <string_view>

#include "flatfit/mesh_io.h"

namespace flatfit {

// `bytes`: the whole file; `name`: how error messages call it (usually its path).
PolygonSoup readOff(std::string_view bytes, const std::string& name);

}  // namespace flatfit
