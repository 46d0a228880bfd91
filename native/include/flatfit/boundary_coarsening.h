// Optimal boundary coarsening (paper Sec. 3.2.1, Eq. 9): a coarse boundary B whose vertices are
// vertices of P's boundary loop, whose segments are close to a target length and each of whose
// segments deviates little from the boundary chain it replaces.
//
// Starting at the longer end b_s of the longest boundary edge, each segment b_s b_e is chosen so
// that |b_s b_e| is as close as possible to the target length while the fan area
//     A_{s:e} = sum_{s < i < e} Area(b_s, b_i, b_{i+1})                          (Eq. 9)
// stays below epsilon; the search then restarts from b_e until the loop is closed. A last
// segment shorter than a third of the target is merged into the one before it when the merged
// segment still satisfies Eq. 9.
// The paper sets the target to |dP| / n with n "the number of vertices expected on the coarsened
// mesh"; read literally (n = all coarse vertices) that gives boundary segments far shorter than
// the coarse mesh's edges, so here the target is a length (the coarse mesh's mean edge length,
// chosen by the caller), i.e. n = the expected number of coarse BOUNDARY vertices.
// epsilon = areaFactor * (mean triangle area of P) unless given (the paper's 100 * A-bar).
// Fillable gaps (not in the paper): a segment is shortened, one boundary vertex at a time, until
// the gap between it and its chain is filled by a minimal-area strip whose unfolding has no fold
// (gap_filling.h, gapFillable). On jagged boundaries the strips of longer segments fold in 3D and
// their unfoldings cross themselves. Measured on the dress front subdivided twice (5 %): B 104 ->
// 107 vertices, gaps left to the fan fallback 10 -> 2 (with gap_filling.h's second candidate and
// overlap check); the shirt front, half cylinder and face dense samples keep their B and figures.
// Reflex corners (not in the paper): a boundary vertex whose face-angle sum exceeds 180 degrees by
// more than cornerDegrees (the tip of a slit or of a closed dart, where P's faces go round it) is a
// vertex of B: no segment passes over it, and one that reaches it within 4/3 of the target length
// ends there (so no tiny segment is left before it). A segment over a slit tip leaves a gap whose
// chain runs up one side of the slit and back down the other, which gap filling can only fan:
// the skirt panel 3D subdivided twice ended at 190 % at a 5 % limit, with the tip in B it keeps
// 4.6 % (x4: 31 % -> 4.8 % at 5 %; at 1 % 75 % -> 1.37 %, and 0.97 % with the lift of flat gap
// triangles of gap_filling.h). Convex corners (angle sums far
// below 180 degrees) are left to Eq. 9: at 120 degrees for both kinds the vest front x3's
// clustering failed at a sharp convex corner.
// Preconditions: P a valid patch. Cost: O(|dP|) (each segment scans its own chain once), plus
// one O(m^3) triangulation per fillable-gap test (m = chain length, ~30 on the samples).
#pragma once

#include <vector>

#include "flatfit/mesh.h"

namespace flatfit {

struct BoundaryCoarseningOptions {
  double segmentLength = 0;  // target |b_s b_e| (mesh units); 0 = |dP| / targetSegments
  int targetSegments = 32;   // n of Eq. 9 when segmentLength = 0 (expected boundary vertices of B)
  double areaThreshold = 0;  // epsilon of Eq. 9 (mesh units^2); 0 = areaFactor * mean triangle area
  double areaFactor = 100;   // epsilon / mean triangle area of P when areaThreshold = 0
  int minSegments = 3;       // B has at least this many vertices
  // A boundary vertex whose face-angle sum exceeds 180 degrees by more than this is a reflex
  // corner (the tip of a slit or a closed dart: about 360 degrees), a vertex of B (0 = none).
  double cornerDegrees = 150;
  bool fillableGaps = true;  // shorten a segment until its gap unfolds without a fold (gapFillable)
};

struct BoundaryCoarseningResult {
  std::vector<int> vertices;       // B: vertex indices of P, in P's boundary-loop order
  std::vector<int> loopPositions;  // position of each in P.topology.boundaryLoop (increasing mod l)
  double segmentLength = 0;        // target length used
  double areaThreshold = 0;        // epsilon used
  double maxDeviationArea = 0;     // max over segments of A_{s:e}
  double minSegment = 0, maxSegment = 0;  // shortest / longest |b_s b_e|
};

BoundaryCoarseningResult coarsenBoundary(const Patch& P, const BoundaryCoarseningOptions& options = {});

}  // namespace flatfit
