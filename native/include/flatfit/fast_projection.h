// Fast projection onto edge-length constraints (Goldenthal et al. 2007, "Efficient simulation of
// inextensible cloth"), on triangle meshes as the paper does (Sec. 2.1, Eq. 3).
//
// Constraint per edge e = (i, j) with rest length l_e (taken from the pattern D):
//     C_e(x) = |x_i - x_j|^2 / l_e - l_e = 0.
// One projection iteration solves  (G M^-1 G^T) dl = C(x)  and moves  x -= M^-1 G^T dl,  with
// G = dC/dx (#E by 3#V) and the diagonal mass matrix M: the smallest (mass-weighted) step that
// zeroes the linearised constraints. Iterations repeat until every edge strain | |x_i - x_j| / l_e - 1 | is
// below the tolerance.
// The paper releases the constraints to a strain band ("slightly released ... to mimic slightly
// extensible materials", Sec. 2.1.1), so an edge is only projected when it leaves the band: each
// iteration uses the target length clamp(|x_i - x_j|, (1 - t) l_e, (1 + t) l_e), t = 0.9 times
// the tolerance, in place of l_e. Edges inside the band then have C_e = 0 (they keep their length
// to first order) and edges outside are pulled just inside it; with a zero tolerance this is
// Goldenthal's equality projection. Remark 1 of the paper (3V > E for a disk) keeps G G^T non-singular as long
// as no vertex is pinned, which is why the boundary is not pinned here.
//
// The sparsity pattern of G G^T (edges that share a vertex) never changes: it is analysed once in
// the constructor and only re-factorised per iteration. Cost per iteration: one sparse LDL^T of an
// #E by #E matrix with ~11 non-zeros per row.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>

#include "flatfit/mesh.h"

namespace flatfit {

// C_e(x) for every edge.
Eigen::VectorXd edgeLengthConstraints(const MatrixX3d& X, const MatrixX2i& edges,
                                      const Eigen::VectorXd& restLengths);

// G = dC/dx, #E by 3#V, column 3*v+k is coordinate k of vertex v.
Eigen::SparseMatrix<double> edgeLengthConstraintJacobian(const MatrixX3d& X, const MatrixX2i& edges,
                                                         const Eigen::VectorXd& restLengths);

// Max over edges of | |x_i - x_j| / l_e - 1 |.
double maxEdgeStrain(const MatrixX3d& X, const MatrixX2i& edges, const Eigen::VectorXd& restLengths);

class FastProjection {
 public:
  // `edges` and `restLengths` (#E, all > 0) stay fixed for the lifetime of the object.
  // `inverseMass` (#V, > 0; empty = all 1) is M^-1: a heavy vertex (small inverse mass) is
  // moved less by the projection.
  FastProjection(int numVertices, MatrixX2i edges, Eigen::VectorXd restLengths,
                 Eigen::VectorXd inverseMass = {});
  ~FastProjection();
  FastProjection(const FastProjection&) = delete;
  FastProjection& operator=(const FastProjection&) = delete;

  struct Outcome {
    int iterations = 0;      // projection iterations taken (0 when X was already within tolerance)
    double maxStrain = 0;    // after the last iteration
    bool converged = false;  // maxStrain <= tolerance
  };
  // Projects X in place until every edge strain is <= tolerance, or maxIterations. A step is
  // halved while it fails to reduce the constraint residual (robust far from the constraints).
  Outcome project(MatrixX3d& X, double tolerance, int maxIterations = 20);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flatfit
