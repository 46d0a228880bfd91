// Boundary contact barrier: keeps a planar pattern D's outline from running into itself while a
// solver moves D (constrained_fit.cpp).
//
// Strains and triangle orientations are local; the one global condition on D, that it covers
// no part of the plane twice, fails where two distant parts of the outline meet (the
// jumpsuit's legs at 5 %). Following Incremental Potential Contact (Li et al. 2020, Sec. 4),
// every pair of a boundary vertex p and a boundary segment s not incident to it adds
//
//   b(d) = -kappa (d / dhat - 1)^2 log(d / dhat)   for d < dhat, 0 beyond,
//
// d the distance from p to s: C2 at dhat, +inf at contact, so an interior-point solver never
// lets the outline touch itself. dhat is 0.1 of the mean boundary segment length of the input
// D: with the whole mean length the barrier held parts of the outline apart that never cross
// (the body back at 5 %: E / diagonal 0.00016 -> 0.00034 with any kappa from 0.01 to 1); with
// 0.1 the body back keeps 0.00016 and the jumpsuit at 5 % reaches 0.00012 (FL mesh: 0.0068).
// Pairs that start closer than dhat (around a sharp corner, neighbours along the loop are near
// in the plane) get half their starting distance as their own dhat: the input then costs
// nothing, and the barrier only resists pairs that come closer than they were.
// The Hessian given is the Gauss-Newton one, b'' grad d grad d^T, kept to its 2 by 2 blocks on
// each vertex (positive semi-definite, and inside the sparsity pattern of any mesh solver);
// a line search makes up for the coupling it drops. A step can still carry a vertex across a
// segment without ever being close at the two ends: callers check the polygon after the step
// (polygonSelfIntersects).
// Cost per evaluation: O(B) expected with a uniform grid of cell dhat over the B segments.
#pragma once

#include <vector>

#include "flatfit/mesh.h"

namespace flatfit {

class BoundaryContact {
 public:
  // `loop`: the boundary vertices in order (indices into U); `U0`: the starting pattern, whose
  // outline must be simple.
  BoundaryContact(std::vector<int> loop, const MatrixX2d& U0, double kappa = 1);

  // sum of b over all close pairs; +inf when a vertex touches a segment.
  double value(const MatrixX2d& U) const;

  // Adds the barrier's gradient to g[offset + 2 v + k] and its 2 by 2 per-vertex Hessian blocks
  // to block[v] (one per vertex of U).
  void addDerivatives(const MatrixX2d& U, Eigen::VectorXd& g, int offset,
                      std::vector<Eigen::Matrix2d>& block) const;

 private:
  struct Pair {
    int vertex;   // position in loop_
    int segment;  // loop_[segment] -> loop_[segment + 1]
    double d;     // current distance
    double t;     // closest point's parameter along the segment, in [0, 1]
    double dhat;
  };
  std::vector<Pair> closePairs(const MatrixX2d& U) const;
  double pairDhat(int vertex, int segment) const;

  std::vector<int> loop_;
  double kappa_;
  double dhat_ = 0;
  std::vector<std::vector<std::pair<int, double>>> nearAtStart_;  // per loop vertex: (segment, dhat)
};

}  // namespace flatfit
