// Isometric surface fitting (paper Sec. 2.1): morph a flattenable mesh M (with its pattern D)
// toward the input patch P by nearly isometric deformations, treating M as inextensible cloth
// (Goldenthal et al. 2007) whose edge rest lengths come from D.
//
// Each step integrates the external forces and then runs the fast-projection loop
// (fast_projection.h) until every edge strain between M and D is below `strainTolerance`:
//   - fitting force on interior vertices (Eq. 4), toward the tangent plane of P at the closest
//     point c_p with unit normal n_c:   f = w1 ((c_p - v_p) . n_c) n_c.
//     Eq. 4 is printed as w1 ((v_p - c_p) . n_c) n_c, which pushes v away from the plane; the
//     sign is flipped here so that the force drives v toward it, as the text says it must.
//   - boundary force on boundary vertices (Eq. 5):  f = w2 (v_b^P - v_b), v_b^P the same vertex
//     on P. Boundary interpolation is NOT a hard constraint here (Remark 1: pinning the boundary
//     makes the projection singular); relaxation (relax.h) fixes the boundary afterwards.
//   - optional bending stiffness: an umbrella-Laplacian force k_b (mean of neighbours - v_p) on
//     interior vertices, for smoother results.
// Integration is damped symplectic Euler with unit masses: u <- damping * u + h f,
// x~ = x + h u, project x~, then u = (x_projected - x) / h (Goldenthal's velocity update).
//
// Stopping rule: E(M,P) (Eq. 2, area-weighted mean distance to P, over the diagonal) is measured
// after every step; the fit stops when the best E of the last `stallWindow` steps is not at
// least `stallTolerance` (relative) below the best E before them, or after `maxSteps`. The best state seen (smallest E with every
// strain within tolerance) is returned, so the result is never worse than M0.
//
// Preconditions: P a valid patch; V0 (#V by 3) and U (#V by 2) share P's connectivity (F) and
// boundary vertices, U has no zero-length edge. Cost per step: one closest-point query per vertex
// plus ~1 projection iteration (one sparse LDL^T of size #E).
#pragma once

#include <vector>

#include "flatfit/mesh.h"
#include "flatfit/progress.h"
#include "flatfit/thread_share.h"

namespace flatfit {

class ClosestPointQuery;

struct IsometricFitOptions {
  double fitWeight = 0.01;        // w1 (Eq. 4), per unit time step squared
  double boundaryWeight = 1.0;    // w2 (Eq. 5)
  double bendingStiffness = 0.0;  // k_b, umbrella smoothing force on interior vertices (0 = off)
  double strainTolerance = 0.10;  // epsilon: the projection loop stops when all strains are below
  double timeStep = 1.0;          // h
  double damping = 0.9;           // fraction of the velocity kept per step (0 = quasi-static)
  int maxSteps = 400;             // hard cap on integration steps
  int maxProjectionIterations = 20;  // per step
  double freeStrainFraction = 0.5;  // projection: edges below this times strainTolerance are
                                    // unconstrained (0 = every edge constrained; fast_projection.h)
  double boundaryInverseMass = 0.01;  // 1 / mass of boundary vertices in the projection (interior 1)
  int stallWindow = 15;           // steps over which E must improve ...
  double stallTolerance = 2e-3;   // ... by at least this fraction, or the fit stops
  int threads = 1;                // threads for the closest-point queries, unless `share` is set
  const ThreadShare* share = nullptr;  // the pipeline's: its candidates run in parallel and
                                       // each takes its current share (thread_share.h)
  // Threads for a closest-point pass now: the share where one is set, else `threads`.
  int queryThreads() const { return share ? share->threads() : threads; }
};

struct IsometricFitResult {
  MatrixX3d V;                 // fitted M (#V by 3); D is unchanged
  int steps = 0;               // integration steps taken
  int bestStep = 0;            // step whose state was returned (0 = M0)
  int projectionIterations = 0;  // total fast-projection iterations
  double initialError = 0;     // E(M0, P) / diagonal
  double error = 0;            // E(M, P) / diagonal of the returned state
  double maxStrain = 0;        // of the returned state, between M and D
  std::vector<double> errorHistory;  // E / diagonal after each step
};

IsometricFitResult fitIsometric(const Patch& P, const ClosestPointQuery& onP, const MatrixX3d& V0,
                                const MatrixX2d& U, const IsometricFitOptions& options = {},
                                const Progress& progress = {});

}  // namespace flatfit
