// Shape perturbation for optimal fitting (paper Sec. 2.2): N* smooth random variations of P that
// all keep P's boundary, as starting shapes for FL processing and fitting.
//
// 1. Anchors: farthest-point sampling (Moenning and Dodgson 2003) on P's interior vertices, with
//    graph-geodesic distances (Dijkstra over the edges), started from the interior vertex
//    farthest from the boundary; deterministic.
// 2. Each copy moves the anchors by random displacements of length up to `magnitude` (uniform
//    direction, uniform length) and solves the least-squares mesh (LS-mesh, Sorkine and Cohen-Or
//    2004) for all other vertices: Laplacian rows L (P + d) = L P, i.e. L d = 0 (uniform graph
//    Laplacian, keeps the detail of P), plus soft anchor rows w (d_a - r_a) = 0, with the boundary
//    fixed (d = 0). The normal equations (L^T L + w^2 S^T S) d = w^2 S^T r have one matrix for all
//    copies: factorised once, one back-substitution per copy.
// Randomness comes from std::mt19937_64 seeded with (seed, copy index), so copy k is the same
// whatever order or thread it is made in.
// Preconditions: P a valid patch with at least one interior vertex. Cost: one sparse Cholesky of
// an #interior-square matrix, then O(V) per copy.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "flatfit/mesh.h"

namespace flatfit {

// `count` interior vertices by farthest-point sampling (fewer when P has fewer interior vertices).
std::vector<int> farthestPointAnchors(const Patch& P, int count);

struct PerturbOptions {
  int anchors = 0;            // anchor count; 0 = default, about sqrt(#interior), at least 4
  double magnitude = 0.03;    // max anchor displacement, as a fraction of P's bbox diagonal
  double anchorWeight = 1.0;  // w of the soft anchor rows, relative to the Laplacian rows
  std::uint64_t seed = 1;     // random seed
};

class ShapePerturbation {
 public:
  // Chooses the anchors and factorises the LS-mesh system; throws std::invalid_argument when P
  // has no interior vertex.
  ShapePerturbation(const Patch& P, const PerturbOptions& options = {});
  ~ShapePerturbation();
  ShapePerturbation(const ShapePerturbation&) = delete;
  ShapePerturbation& operator=(const ShapePerturbation&) = delete;

  // The k-th perturbed copy of P's positions (k >= 1; k = 0 returns P.V unchanged). Boundary
  // rows are bitwise equal to P.V. Thread safe.
  MatrixX3d copy(int k) const;
  const std::vector<int>& anchors() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flatfit
