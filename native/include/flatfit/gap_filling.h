// Boundary gap filling (paper Sec. 3.2, Fig. 11, Remark 2): makes the refined M interpolate
// every boundary vertex of P.
//
// M's boundary vertices are vertices of P's boundary (the coarse boundary B). For every boundary
// edge v_i v_{i+1} of M, the chain b_1..b_m of P's boundary vertices between them and the edge
// close a polygon {v_i, b_1, ..., b_m, v_{i+1}}; it is triangulated with minimal total area
// (Barequet and Sharir's O(m^3) dynamic programme over sub-polygons) and the new triangles are
// appended to M with the b_j at P's exact positions. Remark 2: all their vertices are boundary
// vertices, so flattenability is untouched; their pattern is obtained by unfolding them onto the
// plane one by one from the edge u_i u_{i+1} of D, scaled by rho = |u_i u_{i+1}| / |v_i v_{i+1}|,
// which makes every new edge's strain equal to the strain of v_i v_{i+1} (within the limit).
// A (nearly) degenerate gap triangle (b_j on the chord, e.g. a straight piece of boundary) is
// unfolded with a height of at least minShape times its shorter new edge: their lengths change by
// at most about minShape^2 / 2 (relative), and D gets no zero-area triangle.
// Overlap-aware placement: on jagged boundaries (the dress front: 93 of its 104 chains cross
// their chord in the plane of M's face) the minimal-area strip is folded in 3D and its unfolding
// can cross itself or a neighbouring strip. A strip is accepted only when its unfolded chain
// crosses neither itself, its chord, nor any of D's boundary segments so far (M's other boundary
// edges and the strips already placed, kept in a uniform grid). Otherwise the second candidate is
// the minimal-area triangulation restricted to triangles positively oriented in the gap's folded
// projection (along the chord, minus |distance| across it), which always exists and unfolds
// without folds more often. Measured on the dress front subdivided twice (5 %, same B): fans
// 10 -> 8 and the overlap between neighbouring strips gone; with B's fillable segments
// (boundary_coarsening.h) 2 fans are left, both strips rejected for crossing their neighbour.
// Fallback ("fan"): when the gap can only be triangulated with zero-area 3D triangles (the
// chain lies on the chord: a straight boundary) or no candidate strip is valid, the b_j are inserted
// into the edge v_i v_{i+1} itself: M's triangle (v_i, v_{i+1}, x) becomes the fan
// (v_i, b_1, x), ..., (b_m, v_{i+1}, x), and each u(b_j) is the image of b_j under the affine map
// of that triangle from 3D (projected onto its plane) to D. Its apex x is interior, so the final
// relaxation can repair the fan edges.
// Preconditions: `pVertex[v]` is P's vertex for each boundary vertex v of M (-1 elsewhere), M's
// boundary loop runs in P's boundary-loop direction and visits P's boundary vertices in order.
// Cost: O(sum m^3) for the triangulations, O(V + F) otherwise.
#pragma once

#include <utility>
#include <vector>

#include "flatfit/mesh.h"
#include "flatfit/refinement.h"

namespace flatfit {

struct GapFillingOptions {
  double minShape = 1e-3;  // least height / shorter new edge of a flat unfolded gap triangle
  int maxChain = 400;      // a longer chain is not triangulated by the O(m^3) programme -> fan
};

struct GapFillingResult {
  PatternMesh mesh;             // M and D with the gaps filled; `fixed` = P's boundary vertices
  std::vector<int> pVertex;     // #V: P's vertex for boundary vertices of the result, else -1
  int gaps = 0;                 // M boundary edges with at least one P vertex between their ends
  int triangulated = 0;         // gaps filled by the minimal-area triangulation
  int fanned = 0;               // gaps filled by the fan fallback
  // P's vertices at the ends of each fanned gap's edge, but for gaps whose chain lies on the
  // edge in order (a straight piece of boundary), whose fans are exact.
  std::vector<std::pair<int, int>> fannedChords;
  int newVertices = 0, newFaces = 0;
  double filledArea = 0;        // total 3D area of the triangulated gaps
};

GapFillingResult fillBoundaryGaps(const PatternMesh& m, const std::vector<int>& pVertex, const Patch& P,
                                  const GapFillingOptions& options = {});

// Whether the gap between the chord points.front() points.back() and the chain between them
// (P's boundary, in order) is filled by its minimal-area strip with an unfolding that neither
// flips nor crosses itself (the first candidate above; the test is scale-free, so it holds for
// any strain of the chord), or lies on the chord in order. Used by the boundary coarsening.
bool gapFillable(const std::vector<Eigen::Vector3d>& points, double minShape = 1e-3);
// Minimal-area triangulation of the polygon `points` (in order): triangles as index triples
// (i < k < j, oriented as the polygon), with as few degenerate triangles (degenerate3) as
// possible first. With `plane` (one 2D point per polygon point) only triangles with positive
// orientation there are used; empty when no such triangulation exists. Exposed for tests.
bool degenerate3(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c);
std::vector<Eigen::Vector3i> minimalAreaTriangulation(const std::vector<Eigen::Vector3d>& points);
std::vector<Eigen::Vector3i> minimalAreaTriangulation(const std::vector<Eigen::Vector3d>& points,
                                                      const std::vector<Eigen::Vector2d>& plane);

}  // namespace flatfit
