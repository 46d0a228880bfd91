// Reading meshes (OBJ, PLY, OFF with flatfit's own parsers; STL through OpenMesh's reader) and
// writing results (OBJ).
//
// Reading keeps the raw polygon soup: no face is dropped or repaired, so that validation
// (mesh.h) sees exactly what is in the file. Polygons with more than three corners are kept in
// `polygonSizes` so the caller can refuse them with a clear message.
//
// The result file contract (docs/cli.md): `v x y z` (M), `vt u v` (D, one per vertex, same
// order) and `f a/a b/b c/c`, 1-based, written with 17 significant digits.
#pragma once

#include <string>
#include <vector>

#include "flatfit/mesh.h"

namespace flatfit {

// A polygon soup as it is in a file: what the format readers (ply_reader.h, off_reader.h) return
// and readMesh turns into MeshData. Face f is corners[faceStart[f] .. faceStart[f + 1]).
struct PolygonSoup {
  std::vector<Eigen::Vector3d> points;  // #V, file order
  std::vector<int> corners;             // vertex indices of all faces, face after face
  std::vector<int> faceStart{0};        // #F + 1 offsets into corners
  int numFaces() const { return static_cast<int>(faceStart.size()) - 1; }
  int faceSize(int f) const { return faceStart[f + 1] - faceStart[f]; }
};

struct MeshData {
  MatrixX3d V;                    // #V by 3
  MatrixX3i F;                    // #F by 3 (triangles only; see polygonSizes)
  MatrixX2d U;                    // #V by 2 when the file has one texture coordinate per vertex
  std::vector<int> polygonFaces;  // indices (in file order) of faces with more than 3 corners
  int numFileFaces = 0;           // faces in the file, triangles and polygons
  // OBJ files whose every triangle corner names a vt: those coordinates and each corner's
  // (#F by 3); else empty.
  MatrixX2d texcoords;
  MatrixX3i FT;
  bool hasTexcoords() const { return U.rows() == V.rows() && V.rows() > 0; }
};

// Throws std::runtime_error with a clear message when the file is missing, unreadable, of an
// unknown format, malformed (the message says what and where: line or byte offset), or holds
// polygons with more than three corners (unless allowPolygons). NaN / Inf coordinates are passed
// on as they are: validation (checkPatch) names them.
MeshData readMesh(const std::string& path, bool allowPolygons = false);

// A pattern whose pieces share 3D vertices (an OBJ that gives a vertex different vt on
// different sides of a seam, as one of several pieces is written): one vertex per distinct
// (v, pattern point) pair of the triangle corners, the copies appended after the file's
// vertices at the same positions, and U their pattern points. Vertices with one pattern point
// (however many vt lines give it) keep their index. Without FT: `m`.
MeshData splitAtTexcoordSeams(const MeshData& m);

// Writes M and D per the file contract; throws std::runtime_error when the file can't be written.
void writeResultObj(const std::string& path, const MatrixX3d& V, const MatrixX2d& U,
                    const MatrixX3i& F, const std::string& header = "");

// Writes the pattern D as an SVG cutting pattern at true scale: the outline (P's boundary loop)
// as one closed path and, when `withTriangles`, the triangle edges as thin lines. One SVG user
// unit is one mesh unit; `unitName` (e.g. "mm", "cm") sets the physical size of the document.
void writePatternSvg(const std::string& path, const MatrixX2d& U, const MatrixX3i& F,
                     const std::vector<int>& boundaryLoop, bool withTriangles = true,
                     const std::string& unitName = "");

}  // namespace flatfit
