#include "flatfit/isometric_fit.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "flatfit/closest_point.h"
#include "flatfit/fast_projection.h"
#include "flatfit/metrics.h"

namespace flatfit {

IsometricFitResult fitIsometric(const Patch& P, const ClosestPointQuery& onP, const MatrixX3d& V0,
                                const MatrixX2d& U, const IsometricFitOptions& opt,
                                const Progress& progress) {
  const Topology& topo = P.topology;
  const int nv = P.numVertices();
  if (V0.rows() != nv || U.rows() != nv)
    throw std::invalid_argument("isometric fit: M and D must have one row per vertex of P");
  const MatrixX2i& edges = topo.edges;
  Eigen::VectorXd rest(edges.rows());
  for (int e = 0; e < edges.rows(); ++e) rest[e] = (U.row(edges(e, 0)) - U.row(edges(e, 1))).norm();
  // Boundary vertices are heavy in the projection, so it keeps them near P's boundary where the
  // boundary force puts them (still finite: Remark 1, pinning them would be singular).
  Eigen::VectorXd inverseMass = Eigen::VectorXd::Ones(nv);
  for (int b : topo.boundaryLoop) inverseMass[b] = opt.boundaryInverseMass;
  FastProjection projection(nv, edges, rest, inverseMass);

  const double diag = P.diagonal();
  const double h = opt.timeStep;
  IsometricFitResult r;
  MatrixX3d X = V0;
  MatrixX3d velocity = MatrixX3d::Zero(nv, 3);
  MatrixX3d force(nv, 3);

  std::vector<ClosestPoint> cp = onP.queryAll(X, opt.queryThreads());
  r.initialError = r.error = areaWeightedMeanDistance(X, P.F, cp) / diag;
  r.maxStrain = maxEdgeStrain(X, edges, rest);
  r.V = X;
  r.errorHistory.push_back(r.error);

  for (int step = 1; step <= opt.maxSteps; ++step) {
    progress.report("fit", static_cast<double>(step) / opt.maxSteps);
    // External forces at the current state.
    for (int v = 0; v < nv; ++v) {
      if (topo.isBoundaryVertex[v]) {
        force.row(v) = opt.boundaryWeight * (P.V.row(v) - X.row(v));
        continue;
      }
      const Eigen::Vector3d x = X.row(v).transpose();
      const Eigen::Vector3d& n = cp[v].normal;
      Eigen::Vector3d f = opt.fitWeight * (cp[v].point - x).dot(n) * n;
      if (opt.bendingStiffness > 0) {
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        const int b = topo.adjacencyStart[v], e = topo.adjacencyStart[v + 1];
        for (int k = b; k < e; ++k) mean += X.row(topo.adjacency[k]).transpose();
        f += opt.bendingStiffness * (mean / (e - b) - x);
      }
      force.row(v) = f.transpose();
    }
    velocity = opt.damping * velocity + h * force;
    MatrixX3d next = X + h * velocity;
    const auto outcome = projection.project(next, opt.strainTolerance, opt.maxProjectionIterations,
                                             opt.freeStrainFraction);
    r.projectionIterations += outcome.iterations;
    velocity = (next - X) / h;
    X = std::move(next);
    r.steps = step;

    cp = onP.queryAll(X, opt.queryThreads(), cp);
    const double E = areaWeightedMeanDistance(X, P.F, cp) / diag;
    r.errorHistory.push_back(E);
    if (outcome.converged && E < r.error) {
      r.error = E;
      r.maxStrain = outcome.maxStrain;
      r.V = X;
      r.bestStep = step;
    }
    // Stop when the best E of the last `stallWindow` steps is not clearly below the best E before.
    if (step >= opt.stallWindow) {
      const auto& h = r.errorHistory;
      const double bestBefore = *std::min_element(h.begin(), h.end() - opt.stallWindow);
      const double bestRecent = *std::min_element(h.end() - opt.stallWindow, h.end());
      if (bestRecent > bestBefore * (1.0 - opt.stallTolerance)) break;
    }
  }
  return r;
}

}  // namespace flatfit
