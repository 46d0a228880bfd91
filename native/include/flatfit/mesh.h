// Patch model: a validated disk-topology triangle mesh, and the topology tables every stage uses.
//
// `makePatch(V, F)` checks the input and either returns a Patch or throws MeshError naming the
// problem and the offending vertex / face indices (in the caller's numbering). `checkPatch` does
// the same without throwing. Unreferenced vertices are dropped; `Patch::inputIndex` maps back.
//
// Checks, in order: empty mesh; face index out of range; NaN/Inf coordinate; zero-area face;
// duplicate face; non-manifold edge (3+ faces); inconsistent orientation (an edge used twice in
// the same direction); non-manifold vertex (faces around it form several fans); several connected
// components; closed surface (no boundary); several boundary loops; handles (V - E + F != 1).
// Cost: O(F log F) time, O(F) memory.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

namespace flatfit {

// Fixed-width column types used at every public boundary.
using MatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3>;  // #V by 3 positions
using MatrixX2d = Eigen::Matrix<double, Eigen::Dynamic, 2>;  // #V by 2 pattern
using MatrixX3i = Eigen::Matrix<int, Eigen::Dynamic, 3>;     // #F by 3 triangles
using MatrixX2i = Eigen::Matrix<int, Eigen::Dynamic, 2>;     // #E by 2 edges

enum class MeshProblem {
  None,
  Empty,
  IndexOutOfRange,
  NonFiniteCoordinate,
  DegenerateFace,
  DuplicateFace,
  NonManifoldEdge,
  InconsistentOrientation,
  NonManifoldVertex,
  SeveralComponents,
  Closed,
  SeveralBoundaryLoops,
  NotADisk,
};

// Stable machine-readable name, e.g. "non_manifold_edge".
const char* problemName(MeshProblem problem);

struct MeshCheck {
  MeshProblem problem = MeshProblem::None;
  std::string message;        // what is wrong and how to fix it; empty when valid
  std::vector<int> vertices;  // offending vertices (caller's indices)
  std::vector<int> faces;     // offending faces (caller's indices)
  bool ok() const { return problem == MeshProblem::None; }
};

class MeshError : public std::runtime_error {
 public:
  explicit MeshError(MeshCheck check) : std::runtime_error(check.message), check_(std::move(check)) {}
  const MeshCheck& check() const { return check_; }

 private:
  MeshCheck check_;
};

// Edge / boundary tables of a triangle mesh (valid disk assumed where noted).
struct Topology {
  MatrixX2i edges;                      // #E by 2, i < j, sorted lexicographically
  MatrixX3i faceEdges;                  // #F by 3, edge of face f opposite corner k
  MatrixX2i edgeFaces;                  // #E by 2, adjacent faces, -1 when missing (boundary)
  std::vector<int> boundaryLoop;        // boundary vertices in order (P's orientation)
  std::vector<char> isBoundaryVertex;   // #V
  std::vector<int> interiorVertices;    // indices of non-boundary vertices, increasing
  std::vector<int> adjacencyStart;      // CSR vertex -> neighbours: [start[v], start[v+1])
  std::vector<int> adjacency;           // neighbour vertex ids
  int numVertices() const { return static_cast<int>(isBoundaryVertex.size()); }
  int numEdges() const { return static_cast<int>(edges.rows()); }
  bool isBoundaryEdge(int e) const { return edgeFaces(e, 1) < 0; }
};

// The unique edges (i < j, sorted) of any triangle soup; a negative index throws
// std::invalid_argument.
MatrixX2i uniqueEdges(const MatrixX3i& F);

// Builds the tables for a manifold, consistently oriented mesh with one boundary loop.
Topology buildTopology(int numVertices, const MatrixX3i& F);

struct Patch {
  MatrixX3d V;                 // #V by 3, referenced vertices only
  MatrixX3i F;                 // #F by 3, indices into V, consistently oriented
  Eigen::VectorXi inputIndex;  // #V: index of V.row(i) in the caller's vertex array
  Topology topology;

  int numVertices() const { return static_cast<int>(V.rows()); }
  int numFaces() const { return static_cast<int>(F.rows()); }
  double diagonal() const;  // bounding-box diagonal of V
};

MeshCheck checkPatch(const MatrixX3d& V, const MatrixX3i& F);
Patch makePatch(const MatrixX3d& V, const MatrixX3i& F);  // throws MeshError

// Geometry helpers shared by several stages.
double boundingBoxDiagonal(const MatrixX3d& V);
double surfaceArea(const MatrixX3d& V, const MatrixX3i& F);
double boundaryLength(const MatrixX3d& V, const std::vector<int>& loop);
// Mean length of `edges` (rows of vertex pairs) with positions X (3D or a pattern); 0 for none.
template <class Positions>
double meanEdgeLength(const Positions& X, const MatrixX2i& edges) {
  double sum = 0;
  for (Eigen::Index e = 0; e < edges.rows(); ++e) sum += (X.row(edges(e, 0)) - X.row(edges(e, 1))).norm();
  return sum / static_cast<double>(std::max<Eigen::Index>(1, edges.rows()));
}
// Signed area of triangle f of the pattern U (> 0 counter-clockwise).
double patternSignedArea(const MatrixX2d& U, const MatrixX3i& F, int f);
// (x1 - x0) x (x2 - x0) of triangle f of V: its normal times twice its area.
Eigen::Vector3d triangleNormal(const MatrixX3d& V, const MatrixX3i& F, int f);

}  // namespace flatfit
