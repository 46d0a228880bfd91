// FL-mesh processing: move the interior vertices of a disk patch until every interior vertex is
// flattenable (angle sum theta(v) = 2*pi), staying close to the input and fair. Paper Eq. 1:
//
//   argmin_{interior x}  w_pos J_pos + w_fair J_fair   s.t.  theta(v) = 2*pi  for interior v,
//
// solved as in Wang 2008 ("A least-norm approach to flattenable mesh surface processing") by
// alternating
//  (a) least-norm position estimation: linearise theta at the current positions,
//      J dx = 2*pi - theta(x) = r (J: #interior by 3*#interior), and take the minimum-norm step
//      dx = H^-1 J^T (J H^-1 J^T + mu I)^-1 r in the fixed metric
//      |dx|_H^2 = sum_v w_p |dx_v|^2 / h_v^2 + w_f sum_edges |dx_i - dx_j|^2 / l_ij^2
//      (h_v mean edge length at v, l_ij edge lengths of P: scale-free, and the edge term keeps
//      neighbouring vertices moving together so short edges do not collapse). H is factorised
//      once; the dual system is solved by conjugate gradients preconditioned with a sparse LDLT of
//      J diag(H)^-1 J^T + mu I (fixed pattern: symbolic factorisation once). mu is
//      Levenberg-Marquardt damping (lowered after
//      an accepted full step, raised after a rejected one); each vertex moves at most
//      maxStepFraction of its shortest edge; a backtracking line search demands an Armijo decrease
//      of |r|^2 and refuses steps that flip or collapse a face;
//  (b) least-squares shape update (the first `shapeIterations` iterations only): the displacement
//      d = x - P becomes argmin |d - d_est|^2 + w_pos |d|^2 + w_fair |L d|^2, L the uniform graph
//      Laplacian (J_fair smooths the displacement, which removes the zig-zag of least-norm steps
//      without shrinking P's own curvature); a fixed matrix, factorised once.
// The remaining iterations are pure (a) steps (damped Gauss-Newton on the constraints): mu falls
// to `damping` and the convergence is quadratic, so the hard constraint ends at ~1e-12 rad.
//
// Boundary vertices are never written: they are bitwise equal to the input. Deterministic (no
// threads, no randomness): the same input gives bitwise the same output.
// Preconditions: P is a valid patch (makePatch); any positions may be used (e.g. a perturbed
// copy of the input patch). Shapes: P.V #V by 3, result V #V by 3 in P's vertex order.
// Known limits: patches that are far from developable with the boundary held fixed (a whole
// hemisphere cap, a shoe toe cap) need large motions and may stop at maxIterations with a
// residual of ~1e-3 rad; `converged` and `message` say so.
// Cost per iteration: one angle-sum Jacobian (O(F)), one or more sparse LDLT factorisations of
// the #interior-square preconditioner (two-ring pattern), some tens of back-substitutions;
// O(F) memory.
#pragma once

#include <string>
#include <vector>

#include "flatfit/angle_sum.h"
#include "flatfit/mesh.h"
#include "flatfit/progress.h"

namespace flatfit {

struct FlMeshOptions {
  int maxIterations = 200;      // cap on least-norm steps (a), each one linearisation
  double tolerance = 1e-9;      // rad: converged when max |2*pi - theta(v)| <= tolerance
  int shapeIterations = 10;     // first iterations that also run the shape update (b)
  double positionWeight = 0.1;  // w_pos of J_pos = |x - P|^2, relative to the estimate's weight 1
  double fairnessWeight = 1.0;  // w_fair of J_fair = |L (x - P)|^2 (uniform Laplacian)
  double stepPositionWeight = 1.0;  // metric of step (a): weight of sum_v |dx_v|^2 / h_v^2
  double stepFairnessWeight = 1.0;  // metric of step (a): weight of sum_e |dx_i - dx_j|^2 / l_e^2
  double maxStepFraction = 0.3;     // a vertex moves at most this times its shortest edge per step
  double damping = 1e-10;           // smallest mu of (J H^-1 J^T + mu I), rel. to its mean diagonal
  double maxDamping = 1e8;          // give up when mu would exceed this (relative, as above)
  double linearTolerance = 1e-10;   // relative residual of the conjugate-gradient solve in (a)
  int maxLinearIterations = 200;    // conjugate-gradient iterations per solve in (a)
  int lineSearchHalvings = 3;       // step halvings tried per mu before mu is raised
};

struct FlMeshResult {
  MatrixX3d V;                          // #V by 3, boundary rows bitwise equal to P.V
  int iterations = 0;                   // least-norm steps taken
  double maxAngleResidual = 0;          // rad, max over interior vertices of |2*pi - theta(v)|
  double maxDisplacement = 0;           // max |V - P.V| over vertices (same units as P)
  bool converged = false;               // maxAngleResidual <= tolerance
  std::vector<double> residualHistory;  // max residual before each step, and the final one
  std::string message;                  // why it stopped when not converged; empty otherwise
};

// Throws std::invalid_argument for an inconsistent Patch; Cancelled when progress asks to stop.
FlMeshResult makeFlattenable(const Patch& P, const FlMeshOptions& options = {},
                             const Progress& progress = {});

}  // namespace flatfit
