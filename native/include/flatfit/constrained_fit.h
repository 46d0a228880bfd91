// Strain-constrained fitting: the last stage of method "direct" (an addition to the paper).
//
// Isometric fitting (Sec. 2.1) uses a loose strain tolerance, and the relaxation (Sec. 2.3) then
// brings the strain to the limit without looking at P: the relaxed M ends wherever the strain
// energy stopped. An FL mesh (strain ~0) does not use the limit at all. This stage starts from
// such a pair (M, D), strictly within the limit, and moves both toward P while every edge stays
// inside the limit:
//
//   minimise  t f(M) + sum_e -log(1 - sigma_e^2 / s_b^2) + mu sum_f log(A_f / A_f0)^2
//             - nu sum_f log(cos theta_f) + kappa B(D)          (B: boundary_contact.h)
//   f(M)    = sum_p a_p ((v_p - c_p) . n_p)^2 / (sum_p a_p l^2)   point-to-plane distance to P
//   sigma_e = |v_i - v_j| / |u_i - u_j| - 1                       the project's strain, signed
//
// over M's interior vertices and all of D; M's boundary stays on P's (bitwise), so D alone takes
// up the strain of edges between two boundary vertices. s_b = (1 - margin) s; a_p are the
// vertex areas of the input M, l its mean edge length in D, c_p the closest point on P with the
// interpolated normal n_p (closest_point.h), recomputed before every Newton step; A_f is the area
// of triangle f in D (A_f0 in the input).
//
// Why a log barrier (an interior-point method, Boyd and Vandenberghe, Convex Optimization,
// ch. 11): every iterate is strictly inside the limit, so wherever the solve stops (iteration
// cap, stall) the pair is a valid answer, and each accepted step lowers the objective. Near
// sigma = 0 the barrier is the spring energy sigma^2 / s_b^2, so it also keeps the mesh's
// tangential shape. t starts at 2 #E / f(M0), where the barrier's bound on the gap to the
// constrained optimum (2 #E / t) equals the starting error, and grows by `tGrowth` per stage.
// The solve does not start, or ends, once f < 1e-6 (M within 1e-3 mean edge lengths of P, RMS):
// the sleeve at 5 % took all 48 steps before (E / diagonal 6.1e-6), 13 with this rule (7.0e-6).
// Why the area term: edge strains cannot see a triangle collapsing in M and D together; without
// it such triangles blocked the line search (spot at 1 %: E / diagonal stuck at 0.0036 with the
// term's weight 0, 0.0019 with 1, 0.0027 with 10; measured before the fold barrier existed).
// Why the fold barrier -nu sum_f log(cos theta_f) (theta_f: the angle between triangle f of M
// and its reference normal, the normalised sum of its vertices' n_p; over the triangles facing
// like P at the current step), with the line search rejecting any step that turns one of them
// against P: with only edge lengths constrained, M can fold onto P (pleats) and get arbitrarily
// close at any strain; without a guard the spot at 1 % ended at E / diagonal 1.5e-5 with 7
// triangles turned against P. As a hard guard alone it stalled the solve (the body back at 5 %:
// 113 rejected trials, E / diagonal 0.0030 -> 0.0024); with the barrier (nu = 1) 0.00016, and the
// result shows fewer creases than the relaxed input.
// Newton: Gauss-Newton-like Hessian (the fit term's 2 t a_p n_p n_p^T; the barrier's
// phi''(sigma) g g^T with g = grad sigma plus the positive semi-definite parts of
// phi'(sigma) grad^2 sigma; the area term's 2 mu grad log A grad log A^T; the fold barrier's
// nu grad cos grad cos^T / cos^2), Levenberg-Marquardt
// damping (times the mean diagonal, adapted per step), sparse LDL^T (pattern analysed once),
// backtracking line search that rejects steps leaving the limit, flipping (or shrinking below
// 1e-3 of its area) a triangle of D or folding M, and requires Armijo decrease.
// D's outline must not run into itself (the jumpsuit's legs at 5 %: without a guard the result
// overlapped; undoing the first overlapping step and stopping there left E / diagonal at 0.0057,
// 1.2x below the FL mesh's): a contact barrier between its boundary vertices and segments
// (boundary_contact.h, weight kappa) joins the objective, and the line search rejects any step
// after which the outline intersects itself. The caller compares E with the input's.
// Cost per iteration: one closest-point query per vertex, O(E) assembly, one sparse LDL^T of
// size 3 V_int + 2 V, O(B) contact and outline tests per trial step. Deterministic (sequential, fixed orderings).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "flatfit/mesh.h"
#include "flatfit/progress.h"
#include "flatfit/woven_strain.h"

namespace flatfit {

class ClosestPointQuery;

struct ConstrainedFitOptions {
  double maxStrain = 0.05;  // s, over all edges
  double margin = 0.01;     // every edge stays below (1 - margin) s
  int stages = 4;           // barrier stages (t, t tGrowth, ...)
  double tGrowth = 10;      // t multiplier per stage
  int iterationsPerStage = 12;  // Newton steps at most per stage
  double relativeTolerance = 1e-4;  // a stage ends when a step lowers the objective by less
  int maxLineSearchSteps = 30;      // step halvings at most
  double armijo = 1e-4;             // sufficient-decrease constant
  double shapeWeight = 1;           // mu of the area term
  double foldWeight = 1;            // nu of the fold barrier
  double contactWeight = 1;         // kappa of D's boundary contact barrier (boundary_contact.h)
  int threads = 1;                  // threads for the closest-point queries
  // Also keep every triangle's principal strains (metrics.h) below (1 - margin) s, by the
  // barrier sum_f sum_k -log(hi^2 - lambda_fk) - log(lambda_fk - lo^2) on the eigenvalues
  // lambda_fk of J_f^T J_f (triangle_map.h; hi, lo = 1 +- (1 - margin) s): a symmetric function
  // of the eigenvalues, hence smooth where they meet, and (lambda - 1)^2 / (4 s_b^2) near 1 like
  // the edges' barrier. The input must then be within that band too.
  bool principal = false;
  // Woven limits (woven_strain.h), where set: also keep every triangle's warp, weft and shear
  // below (1 - margin) times their limits, by the barrier sum -log(1 - x^2 / b^2) on each (x the
  // warp or weft strain or the shear angle, b its bound; wovenValues gives the gradients). The
  // input must be within those bounds too.
  WovenLimits woven;
  // Held edges (pairs of M's boundary vertices, e.g. a seam's): the edge barrier keeps each
  // below (1 - margin) heldStrain instead of (1 - margin) s, so its pattern length stays within
  // heldStrain of its 3D length. The input must be within that bound too.
  std::vector<std::array<int, 2>> heldEdges;
  double heldStrain = 4e-4;
};

struct ConstrainedFitResult {
  MatrixX3d V;                // M; boundary rows bitwise equal to the input's
  MatrixX2d U;                // D; every triangle oriented as in the input
  int iterations = 0;         // accepted Newton steps over all stages
  double initialFit = 0;      // f(M0)
  double fit = 0;             // f(M) with the last closest points
  double maxStrain = 0;       // over all edges, < (1 - margin) s
  double maxPrincipalStrain = 0;  // over all triangles (< (1 - margin) s with `principal`)
  std::string stopReason;     // "done", "no_freedom", "stalled"
};

// V, U: a pair with max strain below (1 - margin) s over P's edges and M's boundary on P's.
// Throws std::invalid_argument when the input breaks that precondition.
ConstrainedFitResult fitWithinStrain(const Patch& P, const ClosestPointQuery& onP,
                                     const MatrixX3d& V, const MatrixX2d& U,
                                     const ConstrainedFitOptions& options = {},
                                     const Progress& progress = {});

}  // namespace flatfit
