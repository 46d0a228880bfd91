// FL-mesh processing: move the interior vertices of a disk patch until every interior vertex is
// flattenable (angle sum theta(v) = 2*pi), staying close to the input and fair. Paper Eq. 1:
//
//   argmin_{interior x}  w_pos J_pos + w_fair J_fair   s.t.  theta(v) = 2*pi  for interior v,
//
// solved as in Wang 2008 ("A least-norm approach to flattenable mesh surface processing") by
// least-norm Gauss-Newton steps on the angle-sum constraints, J dx = 2*pi - theta(x) = r
// (J: #interior by 3*#interior): dx = H^-1 J^T (J H^-1 J^T + mu I)^-1 r, in the metric
//   |dx|_H^2 = sum_v w_p |dx_v|^2 / h_v^2 + w_f sum_edges q_e^2 |dx_i - dx_j|^2 / l_ij^2
// (h_v mean edge length of P at v, l_ij edge lengths of P, q_e = max(1, l_P^2 / l_X^2, area
// ratio P / X of the edge's faces): edges and faces that have shrunk get stiffer, so the step
// bends the patch instead of crushing triangles. H is refactorised each iteration (fixed
// pattern); the dual system is solved by conjugate gradients preconditioned with a sparse LDLT of
// J diag(H)^-1 J^T + mu I (symbolic factorisation again only when the active rows change).
// Globalisation: a trust region on the true residual. The Gauss-Newton direction is scaled so no
// vertex moves more than `radius` times its shortest edge; the step is accepted when the actual
// decrease of |r|^2 is at least 10 % of the linear prediction and no face flips or collapses in
// the step (turns > 90 degrees or loses 95 % of its area) or shrinks below `minAreaRatio` of its
// area in P; the radius doubles after a good step (> 75 % of the prediction) and shrinks 4x
// (same direction, no new solve) after a bad one; after 3 bad tries mu rises 10x. mu stays at
// `damping` while steps are good, so the end is quadratic (~1e-12 rad).
// Why the metric is mostly fairness (w_pos = 0.1 against w_fair = 1, lowered 10x to 0.01 when
// |r| has not halved over 10 steps): the steps are then smooth over several edges instead of
// ~1, the linear model of theta holds over larger moves and the trust region grows. With equal
// weights (the previous default) the direction concentrated on a few faces, which hit the
// collapse guard, and the steps shrank to nothing. Measured with the previous default: the
// kitten cap stalled at 4e-4 rad, the bunny cap needed 132 steps; now 54 and 31. Starting at
// 0.01 converges too but moves the result further from P (t-shirt front: E/diagonal 0.0104
// against 0.0070); starting at 1 made the dress front stall.
// Faces may turn against P (no normal test against P): with the boundary fixed, a flattenable
// surface sometimes has to fold (the corners of the sofa cushion cover turn 250 faces); only
// the pattern must be free of flips, and the layout checks that.
// Boundary angle caps: a boundary vertex with theta_b >= 2*pi makes the pattern overlap itself
// at that notch whatever the layout (measured: the torso front, theta_b 346 -> 366 degrees).
// theta_b <= 2*pi - min(boundaryAngleMargin, (2*pi - theta_b(P)) / 2) is kept by an active set:
// boundary vertices at or over their cap join the least-norm system as extra rows, target
// cap - theta_b.
// Shape update (the first `shapeIterations` accepted steps): the displacement d = x - P becomes
// argmin |d - d_est|^2 + w_pos |d|^2 + w_fair |L d|^2 (L uniform graph Laplacian; a fixed matrix,
// factorised once), skipped when it would flip or collapse a face.
// Stall rule and fallback (`fallback`): when |r| drops less than 10 % over `stallWindow` steps,
// the first solver of this file (Levenberg-Marquardt with an Armijo line search, a per-vertex
// step cap and P's fixed metric) is run from P and the result with the smaller residual is
// returned.
//
// Boundary vertices are never written: they are bitwise equal to the input. Deterministic (no
// threads, no randomness): the same input gives bitwise the same output.
// Preconditions: P is a valid patch (makePatch); any positions may be used (e.g. a perturbed
// copy of the input patch). Shapes: P.V #V by 3, result V #V by 3 in P's vertex order.
// Measured (bench/fl_mesh_bench.cpp): converges to <= 1e-9 rad on every disk sample up to 34k
// faces, in 19 to 63 steps. The results can be far from P (caps: 0.1 .. 0.3 of the diagonal;
// with the boundary fixed the nearest discrete-developable surface is far) and on the face mask
// and the sofa cover M folds (faces turned against P; the pattern is still valid).
// `converged` and `message` say what happened.
// Cost per iteration: one angle-sum Jacobian (O(F)), one LLT of the metric and one LDLT of the
// #rows-square preconditioner (two-ring pattern), 20 to 80 back-substitutions in the CG solve
// (relative tolerance 0.1: linear convergence of the outer steps, rate ~0.1 at full steps, is
// enough and 3x cheaper than a tight solve); O(F) memory.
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
  double stepPositionWeight = 0.1;      // metric of step (a): weight of sum_v |dx_v|^2 / h_v^2
  double minStepPositionWeight = 0.01;  // slow progress lowers the weight above (/10) to this
  double stepFairnessWeight = 1.0;  // metric of step (a): weight of sum_e |dx_i - dx_j|^2 / l_e^2
  double maxStepFraction = 0.3;     // a vertex moves at most this times its shortest edge per step
  double damping = 1e-10;           // smallest mu of (J H^-1 J^T + mu I), rel. to its mean diagonal
  double maxDamping = 1e8;          // give up when mu would exceed this (relative, as above)
  double linearTolerance = 1e-10;   // fallback solver: smallest relative residual of its CG
  double linearRelativeTolerance = 0.1;  // CG of step (a) stops at this times |r| (forcing term)
  int maxLinearIterations = 200;         // conjugate-gradient iterations per solve in (a)
  double minAreaRatio = 1e-3;        // a step may not shrink a face below this times its area in P
  double boundaryAngleMargin = 0.1;  // rad: boundary angle sums stay <= 2*pi - this (or half the
                                     // gap P leaves), so the pattern does not overlap at a notch
  int stallWindow = 30;              // stop (stalled) when |r| drops < 10 % over this many steps
  int lineSearchHalvings = 3;        // fallback solver: step halvings tried per mu before mu rises
  bool fallback = true;  // when the trust-region solver fails, rerun the first (LM) solver from P
};

struct FlMeshResult {
  MatrixX3d V;                          // #V by 3, boundary rows bitwise equal to P.V
  int iterations = 0;                   // least-norm steps taken
  double maxAngleResidual = 0;          // rad, max over interior vertices of |2*pi - theta(v)|
  double maxDisplacement = 0;           // max |V - P.V| over vertices (same units as P)
  bool converged = false;               // maxAngleResidual <= tolerance
  std::vector<double> residualHistory;  // max residual before each step, and the final one
                                        // (rows: interior defects, boundary cap violations)
  std::string message;                  // why it stopped when not converged; empty otherwise
};

// Throws std::invalid_argument for an inconsistent Patch; Cancelled when progress asks to stop.
FlMeshResult makeFlattenable(const Patch& P, const FlMeshOptions& options = {},
                             const Progress& progress = {});

}  // namespace flatfit
