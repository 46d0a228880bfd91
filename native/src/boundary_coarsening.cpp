#include "flatfit/boundary_coarsening.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "flatfit/angle_sum.h"
#include "flatfit/gap_filling.h"

namespace flatfit {
namespace {

double triangleArea(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return 0.5 * (b - a).cross(c - a).norm();
}

// How far past the target length a segment may reach to end at a corner.
constexpr double kCornerReach = 4.0 / 3.0;

}  // namespace

BoundaryCoarseningResult coarsenBoundary(const Patch& P, const BoundaryCoarseningOptions& o) {
  const std::vector<int>& loop = P.topology.boundaryLoop;
  const int l = static_cast<int>(loop.size());
  if (l < 3) throw std::invalid_argument("boundary coarsening: the patch has no boundary loop");
  auto point = [&](int position) -> Eigen::Vector3d { return P.V.row(loop[position % l]).transpose(); };

  BoundaryCoarseningResult r;
  const double perimeter = boundaryLength(P.V, loop);
  r.segmentLength = o.segmentLength > 0 ? o.segmentLength : perimeter / std::max(o.targetSegments, 1);
  r.areaThreshold = o.areaThreshold > 0 ? o.areaThreshold
                                        : o.areaFactor * surfaceArea(P.V, P.F) / P.numFaces();
  const int minSegments = std::max(3, o.minSegments);
  // Never longer than a fraction of the perimeter, so that B has at least minSegments vertices.
  const double target = std::min(r.segmentLength, perimeter / minSegments);

  int start = 0;  // longest edge b_s b_{s+1}
  double longest = -1;
  for (int i = 0; i < l; ++i) {
    const double d = (point(i + 1) - point(i)).norm();
    if (d > longest) longest = d, start = i;
  }

  // Reflex corners (offsets from `start`): a segment may end at one but not pass over it.
  std::vector<char> corner(l, 0);
  const bool corners = o.cornerDegrees > 0;
  if (corners) {
    const Eigen::VectorXd theta = angleSums(P.V, P.F);
    const double limit = o.cornerDegrees * std::acos(-1.0) / 180;
    for (int i = 0; i < l; ++i) corner[i] = theta[loop[(start + i) % l]] - std::acos(-1.0) > limit;
  }
  auto segmentArea = [&](int a, int b) {
    double area = 0;
    for (int i = a + 1; i < b; ++i) area += triangleArea(point(start + a), point(start + i), point(start + i + 1));
    return area;
  };
  // Positions are offsets from `start`; the walk ends when it reaches offset l again.
  std::vector<int> offsets{0};
  std::vector<double> areas;
  int s = 0;
  while (s < l) {
    const Eigen::Vector3d bs = point(start + s);
    int best = s + 1;
    double bestMiss = std::abs((point(start + s + 1) - bs).norm() - target);
    double area = 0, bestArea = 0;
    bool pastTarget = false;
    for (int e = s + 2; e <= l; ++e) {
      if (corner[(e - 1) % l]) {  // the segment ends at the corner
        best = e - 1, bestArea = area;
        break;
      }
      area += triangleArea(bs, point(start + e - 1), point(start + e));
      if (area > r.areaThreshold) break;
      const double d = (point(start + e) - bs).norm();
      const double miss = std::abs(d - target);
      if (!pastTarget) {
        if (miss <= bestMiss) best = e, bestMiss = miss, bestArea = area;
        pastTarget = d > target;
      }
      // Up to a little past the target a corner still ends the segment (no tiny one before it).
      if (d > (corners ? kCornerReach : 1.0) * target) break;
    }
    // Shorter while the gap left for gap filling would unfold folded (gap_filling.h).
    if (o.fillableGaps)
      while (best > s + 1) {
        std::vector<Eigen::Vector3d> chain;
        for (int i = s; i <= best; ++i) chain.push_back(point(start + i));
        if (gapFillable(chain)) break;
        --best;
        bestArea = segmentArea(s, best);
      }
    offsets.push_back(best);
    areas.push_back(bestArea);
    s = best;
  }
  // offsets ends with l (the start again). Merge a too short last segment when Eq. 9 allows.
  if (offsets.size() > static_cast<std::size_t>(minSegments) + 1) {
    const int n = static_cast<int>(offsets.size());
    const double last = (point(start + offsets[n - 1]) - point(start + offsets[n - 2])).norm();
    if (last < target / 3 && !corner[offsets[n - 2] % l]) {
      const double merged = segmentArea(offsets[n - 3], offsets[n - 1]);
      std::vector<Eigen::Vector3d> chain;
      for (int i = offsets[n - 3]; i <= offsets[n - 1]; ++i) chain.push_back(point(start + i));
      if (merged <= r.areaThreshold && (!o.fillableGaps || gapFillable(chain))) {
        offsets.erase(offsets.end() - 2);
        areas.pop_back();
        areas.back() = merged;
      }
    }
  }
  offsets.pop_back();  // the start, closing the loop
  // Too few vertices (tiny loop or huge target): split evenly by count.
  if (static_cast<int>(offsets.size()) < minSegments) {
    offsets.clear();
    for (int k = 0; k < minSegments; ++k) offsets.push_back(static_cast<int>(static_cast<long long>(k) * l / minSegments));
  }
  const int n = static_cast<int>(offsets.size());
  r.minSegment = 1e300;
  for (int k = 0; k < n; ++k) {
    const int position = (start + offsets[k]) % l;
    r.loopPositions.push_back(position);
    r.vertices.push_back(loop[position]);
    const int next = k + 1 < n ? offsets[k + 1] : l;
    const double d = (point(start + next) - point(start + offsets[k])).norm();
    r.minSegment = std::min(r.minSegment, d);
    r.maxSegment = std::max(r.maxSegment, d);
    r.maxDeviationArea = std::max(r.maxDeviationArea, segmentArea(offsets[k], next));
  }
  return r;
}

}  // namespace flatfit
