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
// the tolerance, in place of l_e; with a zero tolerance this is Goldenthal's equality projection.
// Which edges enter an iteration's system (`freeFraction`):
//   - all of them (freeFraction <= 0): edges inside the band have C_e = 0, so they keep their
//     length to first order. E is about 3V, so the system leaves the step almost no freedom: it
//     is stiff, needs ~5 iterations per fitting step and holds the band edges where they are.
//   - only the edges whose strain exceeds freeFraction * tolerance (an active set, the default
//     of the fit): edges well inside the band are free to change length, edges near its ends are
//     held, edges outside are pulled in. Measured on the skirt panel (1472 faces, 5 %): 1.7
//     instead of 5.3 projection iterations per fitting step, and E(M, P) after relaxation 0.0037
//     instead of 0.0097 of the diagonal, because the fit may use the whole band.
// Remark 1 of the paper (3V > E for a disk) keeps G M^-1 G^T non-singular as long as no vertex
// is pinned, which is why the boundary is not pinned here; a principal submatrix (active set)
// stays positive definite.
//
// The edges are put once in a fill-reducing (AMD) order of the whole system. All edges: the
// sparsity pattern of G M^-1 G^T (edges that share a vertex) never changes; it is analysed once
// and only re-factorised per iteration. Active set: the (smaller) system is numbered in the
// order the whole one induces (no ordering of its own) and symbolically analysed where it differs
// from the last iteration's. Both are assembled straight from the edge pairs. Cost
// per iteration: one sparse LDL^T of at most #E by #E with ~11 non-zeros per row.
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
  // freeFraction > 0: edges whose strain is below freeFraction * tolerance are left out of the
  // iteration's system (free to change length inside the band); <= 0: every edge is constrained.
  Outcome project(MatrixX3d& X, double tolerance, int maxIterations = 20, double freeFraction = 0);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flatfit
