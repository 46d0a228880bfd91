// Reads a PLY file (Turk's polygon file format) into a polygon soup: flatfit's own parser,
// used by readMesh (mesh_io.h) instead of OpenMesh's, which hangs or crashes on malformed headers.
//
// Supported: `format ascii`, `binary_little_endian` and `binary_big_endian` (version 1.0);
// `comment` and `obj_info` lines; the `vertex` element's x, y, z properties of any scalar type
// (char/int8, uchar/uint8, short/int16, ushort/uint16, int/int32, uint/uint32, float/float32,
// double/float64; double values are kept exactly, float ones widened); the `face` element's list
// property `vertex_indices` (or `vertex_index`) with any integer count and index type. Every other
// property and element (normals, colours, edges, materials, other lists) is skipped. Polygons stay
// polygons: readMesh decides what to do with them. ASCII bodies hold one element per line.
//
// Never trusts the header: element counts are checked against the bytes after the header before
// anything is allocated, every read is bounds-checked, and every malformed input throws
// std::runtime_error "cannot read 'NAME': line L: ..." (header, ASCII body) or
// "cannot read 'NAME': byte B: ..." (binary body) saying what is wrong: missing end_header, NUL or
// control bytes in the header, unknown keywords or types, negative / non-numeric counts, counts
// the file cannot hold, truncated bodies, non-numeric or out-of-range values, faces with fewer
// than three corners, vertex indices outside 0..#V-1. NaN / Inf coordinates are returned as read.
//
// Cost: one pass over the bytes; O(file size) time and memory.
#pragma once

#include <string>
#include <string_view>

#include "flatfit/mesh_io.h"

namespace flatfit {

// `bytes`: the whole file; `name`: how error messages call it (usually its path).
PolygonSoup readPly(std::string_view bytes, const std::string& name);

}  // namespace flatfit
