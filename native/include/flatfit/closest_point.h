// Closest-point queries on a triangle mesh P (Embree 3 BVH, exact answer in double precision).
//
// Every stage that measures how far something is from the input patch goes through this class:
// the shape error E(M, P) (paper Eq. 2), the closest-point targets c_p of the isometric fitting
// (Sec. 2.1, Eq. 4) and the local fit of the refinement (Sec. 3.1, Eq. 8). Build it once per P and
// share it: queries are const and safe to run from any number of threads at the same time.
//
// How it works: P's faces are grouped into clusters of up to 12 nearby ones (median splits of
// their centroids), and Embree's BVH over the clusters' boxes (rounded outward to float) only
// proposes candidate clusters (rtcPointQuery with a user callback). The callback rejects a
// cluster by its box or by its slab (the range of its vertices along its mean normal), then
// tries its faces: their boxes and planes reject most, and the exact closest point is computed
// in double (region-based, Ericson, "Real-Time Collision Detection" 5.1.5) on the rest. Each
// closer face shrinks the search radius, padded so that float rounding can never prune the true
// closest face. The answer therefore equals a brute-force loop over all triangles up to double
// round-off.
//
// Preconditions: at least one vertex and one face, indices in range, finite coordinates (else the
// constructor throws std::runtime_error). Any triangle soup is accepted: P need not be a disk,
// manifold or oriented; zero-area triangles are handled (closest point on their edges).
// Shapes: V #V by 3, F #F by 3 (0-based rows of V).
// Accuracy: equal to a brute-force loop over all triangles up to double round-off (tested to
// 1e-9 of the diagonal; the pad is tested by queries 1e-7 of the diagonal off the surface).
// Cost: build O(F log F) time (Embree, multi-threaded), O(V + F) memory; a query visits
// O(log F) BVH nodes and a few clusters. Measured on the 114k-face shirt (2 shared cores): build
// ~45 ms, ~2.3 us CPU per query. queryAll scales with the number of threads.
// Far from a curved P a query meets many more candidates: the coarse fit of the hemisphere
// subdivided to 256k faces at 1 % queries from 0.19 (12 % of the diagonal) inside the cap, where
// the search sphere meets ~1500 faces' boxes, nearly tangent to it. A hint (the point's previous
// answer) starts the search at its distance (that whole fit 33.8 -> 24.6 s), a test of each
// face's plane skips most faces before the exact distance (16.1 -> 11.7 s), and the slabs skip
// whole clusters (12.4 -> 7.8 s), each time with the same result.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "flatfit/mesh.h"

namespace flatfit {

struct ClosestPoint {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();        // closest point on P (double precision)
  int face = -1;                                          // triangle of P containing it
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();  // weights of F(face, 0..2), sum 1
  // Interpolated unit normal at `point`: barycentric blend of the angle-weighted vertex normals,
  // normalised; the face normal where the blend vanishes; zero only if both vanish.
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  double distance = 0;  // |query - point|, same unit as P
};

// Exact closest point of p on triangle (a, b, c) in double. Region-based (Ericson); falls back to
// the best of the three edges and the plane projection for (near-)degenerate triangles.
// Returns the point, its barycentric weights of (a, b, c) and the squared distance.
struct TrianglePoint {
  Eigen::Vector3d point;
  Eigen::Vector3d barycentric;
  double squaredDistance = 0;
};
TrianglePoint closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                     const Eigen::Vector3d& b, const Eigen::Vector3d& c);

// Non-copyable owner of an Embree device + scene built on (V, F).
class ClosestPointQuery {
 public:
  // Throws std::runtime_error on empty input, out-of-range indices, non-finite coordinates, or
  // when Embree fails (the message names the Embree error).
  ClosestPointQuery(const MatrixX3d& V, const MatrixX3i& F);
  ~ClosestPointQuery();
  ClosestPointQuery(const ClosestPointQuery&) = delete;
  ClosestPointQuery& operator=(const ClosestPointQuery&) = delete;

  // Closest point on P to p. Thread safe. Throws std::runtime_error when p is not finite.
  ClosestPoint query(const Eigen::Vector3d& p) const;
  // The same with `hint`, a face of P near p (e.g. the answer for p's previous position; -1 or
  // out of range: none): the search starts at that face's distance instead of everywhere. The
  // same distance as query(p); the face may differ where several are equally close.
  ClosestPoint query(const Eigen::Vector3d& p, int hint) const;

  // Queries every row of `points` (#Q by 3) in parallel over `threads` std::threads
  // (0 = hardware concurrency); result[i] answers row i. Equal to calling query() per row.
  std::vector<ClosestPoint> queryAll(const MatrixX3d& points, int threads = 0) const;
  // The same with hints[i].face as the hint of row i (ignored unless hints has #Q entries):
  // for points that moved a little since `hints` was computed for them.
  std::vector<ClosestPoint> queryAll(const MatrixX3d& points, int threads,
                                     const std::vector<ClosestPoint>& hints) const;

  const MatrixX3d& vertexNormals() const;  // #V by 3 angle-weighted unit normals (0 if unused)
  double diagonal() const;                 // bounding-box diagonal of V
  const MatrixX3d& vertices() const;       // V as given
  const MatrixX3i& faces() const;          // F as given

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flatfit
