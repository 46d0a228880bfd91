#include "flatfit/fl_mesh.h"

#include <Eigen/Geometry>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace flatfit {

namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;
using SpMat = Eigen::SparseMatrix<double>;
using Triplets = std::vector<Eigen::Triplet<double>>;

// Residuals r = 2*pi - theta(v) at the interior vertices.
Eigen::VectorXd angleResiduals(const MatrixX3d& X, const MatrixX3i& F,
                               const std::vector<int>& interior) {
  const Eigen::VectorXd theta = angleSums(X, F);
  Eigen::VectorXd r(interior.size());
  for (std::size_t i = 0; i < interior.size(); ++i) r[i] = kTwoPi - theta[interior[i]];
  return r;
}

// Face normals times twice the area.
MatrixX3d faceCross(const MatrixX3d& X, const MatrixX3i& F) {
  MatrixX3d C(F.rows(), 3);
  for (int f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = X.row(F(f, 0)), b = X.row(F(f, 1)), c = X.row(F(f, 2));
    C.row(f) = (b - a).cross(c - a).transpose();
  }
  return C;
}

// A face is valid against a reference when it has turned by less than 90 degrees and kept more
// than 5 % of its area.
bool faceValid(const MatrixX3d& reference, const MatrixX3d& C, int f) {
  return reference.row(f).dot(C.row(f)) > 0 &&
         C.row(f).squaredNorm() >= 0.0025 * reference.row(f).squaredNorm();
}

// A trial step is refused when a face turns by more than 90 degrees or loses 95 % of its area
// in the step, or when a face that still has `minAreaRatio` of its area in P drops below it.
// (Turning against P is allowed: a flattenable surface with a fixed boundary may have to fold,
// e.g. the corners of a cushion cover; the pattern, not M, has to stay free of flips.)
bool facesStayValid(const MatrixX3d& CP, const MatrixX3d& before, const MatrixX3d& after,
                    double minAreaRatio) {
  const double a2 = minAreaRatio * minAreaRatio;
  for (int f = 0; f < before.rows(); ++f) {
    if (!faceValid(before, after, f)) return false;
    const double p2 = CP.row(f).squaredNorm();
    if (after.row(f).squaredNorm() < a2 * p2 && before.row(f).squaredNorm() >= a2 * p2)
      return false;
  }
  return true;
}

// The step metric on one coordinate of the interior displacement d (#interior square):
//   |d|_H^2 = sum_v w_pos |d_v|^2 / h_v^2 + w_fair sum_edges |d_i - d_j|^2 / l_ij^2,
// h_v the mean edge length at v and l_ij the edge lengths of P (d = 0 at the boundary).
SpMat stepMetric(const Patch& P, const MatrixX3d& X, const std::vector<int>& columnOf, int ni,
                 double wPos, double wFair) {
  const Topology& t = P.topology;
  Triplets trip;
  for (int v = 0; v < P.numVertices(); ++v) {
    const int i = columnOf[v];
    if (i < 0) continue;
    double sum = 0;
    for (int a = t.adjacencyStart[v]; a < t.adjacencyStart[v + 1]; ++a)
      sum += (P.V.row(t.adjacency[a]) - P.V.row(v)).norm();
    const double h = sum / std::max(1, t.adjacencyStart[v + 1] - t.adjacencyStart[v]);
    trip.emplace_back(i, i, wPos / (h * h));
  }
  for (int e = 0; e < t.numEdges(); ++e) {
    const int a = columnOf[t.edges(e, 0)], b = columnOf[t.edges(e, 1)];
    const double lp2 = (P.V.row(t.edges(e, 0)) - P.V.row(t.edges(e, 1))).squaredNorm();
    const double lx2 = (X.row(t.edges(e, 0)) - X.row(t.edges(e, 1))).squaredNorm();
    double q = std::max(1.0, lp2 / lx2);
    for (int s = 0; s < 2; ++s) {
      const int f = t.edgeFaces(e, s);
      if (f < 0) continue;
      auto area = [&](const MatrixX3d& Y) {
        return (Y.row(P.F(f, 1)) - Y.row(P.F(f, 0)))
            .cross(Y.row(P.F(f, 2)) - Y.row(P.F(f, 0)))
            .norm();
      };
      q = std::max(q, area(P.V) / area(X));
    }
    const double w = wFair / lp2 * q * q;
    if (a >= 0) trip.emplace_back(a, a, w);
    if (b >= 0) trip.emplace_back(b, b, w);
    if (a >= 0 && b >= 0) {
      trip.emplace_back(a, b, -w);
      trip.emplace_back(b, a, -w);
    }
  }
  SpMat H(ni, ni);
  H.setFromTriplets(trip.begin(), trip.end());
  return H;
}

// The fixed matrix of the shape update (b) on the interior unknowns:
// (1 + w_pos) I + w_fair L_I^T L_I, with L the uniform graph Laplacian (all rows).
SpMat shapeMatrix(const Patch& P, const std::vector<int>& columnOf, int ni, double wPos,
                  double wFair) {
  const Topology& t = P.topology;
  const int nv = P.numVertices();
  Triplets lt;
  for (int v = 0; v < nv; ++v) {
    const int begin = t.adjacencyStart[v], end = t.adjacencyStart[v + 1];
    const double w = 1.0 / std::max(1, end - begin);
    if (columnOf[v] >= 0) lt.emplace_back(v, columnOf[v], 1.0);
    for (int a = begin; a < end; ++a)
      if (columnOf[t.adjacency[a]] >= 0) lt.emplace_back(v, columnOf[t.adjacency[a]], -w);
  }
  SpMat L(nv, ni);
  L.setFromTriplets(lt.begin(), lt.end());
  SpMat I(ni, ni);
  I.setIdentity();
  SpMat A = (1.0 + wPos) * I;
  A += wFair * SpMat(L.transpose() * L);
  return A;
}

// Vertex -> column among the interior unknowns, -1 on the boundary.
std::vector<int> interiorColumns(const Patch& P) {
  std::vector<int> columnOf(P.numVertices(), -1);
  const auto& interior = P.topology.interiorVertices;
  for (std::size_t i = 0; i < interior.size(); ++i) columnOf[interior[i]] = static_cast<int>(i);
  return columnOf;
}

// Factorises the shape update (b) once, when it is used at all.
void factorShapeUpdate(Eigen::SimplicialLLT<SpMat>& solver, const Patch& P,
                       const std::vector<int>& columnOf, int ni, const FlMeshOptions& o) {
  if (o.shapeIterations <= 0 || ni == 0) return;
  solver.compute(shapeMatrix(P, columnOf, ni, o.positionWeight, o.fairnessWeight));
  if (solver.info() != Eigen::Success)
    throw std::runtime_error("makeFlattenable: the shape-update matrix is not positive definite");
}

// The first solver (kept as the fallback): Levenberg-Marquardt on the least-norm step with a
// per-vertex step cap, an Armijo line search and the fixed metric of P.
FlMeshResult legacyLeastNorm(const Patch& P, const FlMeshOptions& o, const Progress& progress) {
  const int nv = P.numVertices();
  const MatrixX3i& F = P.F;
  const Topology& t = P.topology;
  const std::vector<int>& interior = t.interiorVertices;
  const int ni = static_cast<int>(interior.size());
  const std::vector<int> columnOf = interiorColumns(P);

  FlMeshResult result;
  MatrixX3d X = P.V;
  Eigen::VectorXd r = angleResiduals(X, F, interior);
  auto maxAbs = [](const Eigen::VectorXd& v) { return v.size() ? v.cwiseAbs().maxCoeff() : 0.0; };

  // Shape update (b): factorised once.
  Eigen::SimplicialLLT<SpMat> shapeSolver;
  factorShapeUpdate(shapeSolver, P, columnOf, ni, o);

  // Step (a): dx = H^-1 J^T lambda with (J H^-1 J^T + mu I) lambda = r, H the step metric (the
  // same on x, y and z). H is fixed: factorised once. The dual system is solved by conjugate
  // gradients preconditioned with (J D^-1 J^T + mu I), D = diag(H), whose pattern is fixed
  // (symbolic factorisation once); since D^-1 >= H^-1 >= D^-1 / (1 + max eig D^-1 (H - D)),
  // a few tens of iterations suffice.
  const SpMat H1 = stepMetric(P, P.V, columnOf, ni, o.stepPositionWeight, o.stepFairnessWeight);
  Eigen::SimplicialLLT<SpMat> metricSolver;
  if (ni > 0) {
    metricSolver.compute(H1);
    if (metricSolver.info() != Eigen::Success)
      throw std::runtime_error("makeFlattenable: the step metric is not positive definite");
  }
  Eigen::VectorXd dInvSqrt(3 * ni);  // D^-1/2 on the 3*#interior columns
  for (int i = 0; i < ni; ++i)
    dInvSqrt.segment<3>(3 * i).setConstant(1.0 / std::sqrt(H1.coeff(i, i)));
  // H^-1 applied to a 3*#interior vector (vertex-major, coordinates interleaved).
  auto applyMetricInverse = [&](const Eigen::VectorXd& v) {
    const Eigen::MatrixXd byCoordinate =
        Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(v.data(), ni,
                                                                                    3);
    Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> w = metricSolver.solve(byCoordinate);
    return Eigen::VectorXd(Eigen::Map<Eigen::VectorXd>(w.data(), 3 * ni));
  };
  Eigen::SimplicialLDLT<SpMat> preconditioner;
  bool analysed = false;
  double damping = o.damping;  // Levenberg-Marquardt mu, relative to mean diag(J D^-1 J^T)

  for (int it = 0;; ++it) {
    const double res = maxAbs(r);
    result.residualHistory.push_back(res);
    if (res <= o.tolerance) {
      result.converged = true;
      break;
    }
    if (it >= o.maxIterations) {
      result.message = "no convergence in " + std::to_string(o.maxIterations) + " iterations";
      break;
    }
    progress.report("fl_mesh", std::min(1.0, static_cast<double>(it) / o.maxIterations));

    // (a) least-norm position estimate, Levenberg-Marquardt damped: mu is lowered after an
    // accepted full step and raised (shorter steps) after a rejected one.
    const SpMat J = angleSumJacobian(X, F, interior, columnOf, ni);
    const SpMat JD = J * dInvSqrt.asDiagonal();
    const SpMat S0 = JD * JD.transpose();
    const double scale = std::max(S0.diagonal().mean(), 1e-300);
    std::vector<double> shortest(ni, std::numeric_limits<double>::infinity());
    for (int i = 0; i < ni; ++i)
      for (int a = t.adjacencyStart[interior[i]]; a < t.adjacencyStart[interior[i] + 1]; ++a)
        shortest[i] = std::min(shortest[i], (X.row(t.adjacency[a]) - X.row(interior[i])).norm());

    const double f0 = r.squaredNorm();
    const MatrixX3d C0 = faceCross(X, F);
    MatrixX3d Y = X;
    Eigen::VectorXd rY;
    bool accepted = false;
    while (!accepted && damping <= o.maxDamping) {
      const double mu = damping * scale;
      SpMat S = S0;
      for (int i = 0; i < ni; ++i) S.coeffRef(i, i) += mu;
      if (!analysed) {
        preconditioner.analyzePattern(S);
        analysed = true;
      }
      preconditioner.factorize(S);
      if (preconditioner.info() != Eigen::Success) {
        damping *= 10;
        continue;
      }
      // Preconditioned conjugate gradients on (J H^-1 J^T + mu I) lambda = r.
      Eigen::VectorXd lambda = preconditioner.solve(r);  // exact when H is diagonal
      Eigen::VectorXd res = r - (J * applyMetricInverse(J.transpose() * lambda) + mu * lambda);
      Eigen::VectorXd z = preconditioner.solve(res), p = z;
      double rz = res.dot(z);
      // Inexact Newton: a loose solve while far away, a tight one near convergence.
      const double stop = std::clamp(r.norm(), o.linearTolerance, 1e-4) * r.norm();
      for (int k = 0; k < o.maxLinearIterations && res.norm() > stop; ++k) {
        const Eigen::VectorXd Ap = J * applyMetricInverse(J.transpose() * p) + mu * p;
        const double alpha = rz / p.dot(Ap);
        lambda += alpha * p;
        res -= alpha * Ap;
        z = preconditioner.solve(res);
        const double rzNew = res.dot(z);
        p = z + (rzNew / rz) * p;
        rz = rzNew;
      }
      Eigen::VectorXd dx = applyMetricInverse(J.transpose() * lambda);
      // Per-vertex cap: no vertex moves more than maxStepFraction of its shortest edge.
      for (int i = 0; i < ni; ++i) {
        const double move = dx.segment<3>(3 * i).norm();
        if (move > o.maxStepFraction * shortest[i])
          dx.segment<3>(3 * i) *= o.maxStepFraction * shortest[i] / move;
      }
      // Predicted first-order decrease of |r|^2 along dx, then a few halvings accepting an
      // Armijo decrease with no flipped or collapsed face.
      const double slope = 2.0 * r.dot(J * dx);
      double step = 1.0;
      for (int k = 0; k <= o.lineSearchHalvings && slope > 0; ++k, step *= 0.5) {
        for (int i = 0; i < ni; ++i)
          Y.row(interior[i]) = X.row(interior[i]) + step * dx.segment<3>(3 * i).transpose();
        if (!facesStayValid(C0, C0, faceCross(Y, F), 0.05)) continue;
        rY = angleResiduals(Y, F, interior);
        if (rY.squaredNorm() <= f0 - 1e-4 * step * slope) {
          accepted = true;
          break;
        }
      }
      if (accepted && step == 1.0)
        damping = std::max(o.damping, 0.1 * damping);
      else if (!accepted)
        damping *= 10;
    }
    if (!accepted) {
      result.message =
          "no step lowers the angle residual any more (a local minimum of |2*pi - theta|^2, or a "
          "triangle about to collapse)";
      break;
    }
    ++result.iterations;

    // (b) shape update: smooth the displacement and pull it towards P.
    if (it < o.shapeIterations) {
      Eigen::MatrixXd d(ni, 3);
      for (int i = 0; i < ni; ++i) d.row(i) = Y.row(interior[i]) - P.V.row(interior[i]);
      const Eigen::MatrixXd dNew = shapeSolver.solve(d);
      for (int i = 0; i < ni; ++i) Y.row(interior[i]) = P.V.row(interior[i]) + dNew.row(i);
      rY = angleResiduals(Y, F, interior);
    }
    X.swap(Y);
    r.swap(rY);
  }

  result.maxAngleResidual = maxAbs(r);
  result.maxDisplacement = nv ? (X - P.V).rowwise().norm().maxCoeff() : 0.0;
  result.V = std::move(X);
  return result;
}

}  // namespace

FlMeshResult makeFlattenable(const Patch& P, const FlMeshOptions& o, const Progress& progress) {
  const int nv = P.numVertices();
  if (nv == 0 || P.F.rows() == 0 || P.topology.numVertices() != nv)
    throw std::invalid_argument(
        "makeFlattenable: the patch is empty or its topology does not match its vertices; build "
        "it with makePatch");
  if (!P.V.allFinite())
    throw std::invalid_argument("makeFlattenable: the positions contain NaN or Inf");
  if (!(o.positionWeight > 0) || !(o.fairnessWeight >= 0))
    throw std::invalid_argument(
        "makeFlattenable: positionWeight must be > 0 and fairnessWeight >= 0");

  const MatrixX3i& F = P.F;
  const Topology& t = P.topology;
  const std::vector<int>& interior = t.interiorVertices;
  const int ni = static_cast<int>(interior.size());
  const std::vector<int> columnOf = interiorColumns(P);

  FlMeshResult result;
  MatrixX3d X = P.V;
  Eigen::VectorXd r = angleResiduals(X, F, interior);
  auto maxAbs = [](const Eigen::VectorXd& v) { return v.size() ? v.cwiseAbs().maxCoeff() : 0.0; };

  // Shape update (b): factorised once.
  Eigen::SimplicialLLT<SpMat> shapeSolver;
  factorShapeUpdate(shapeSolver, P, columnOf, ni, o);

  // Step (a): dx = H^-1 J^T lambda with (J H^-1 J^T + mu I) lambda = r, H the step metric (the
  // same on x, y and z). H is fixed: factorised once. The dual system is solved by conjugate
  // gradients preconditioned with (J D^-1 J^T + mu I), D = diag(H), whose pattern is fixed
  // (symbolic factorisation once); since D^-1 >= H^-1 >= D^-1 / (1 + max eig D^-1 (H - D)),
  // a few tens of iterations suffice.
  Eigen::SimplicialLLT<SpMat> metricSolver;
  Eigen::VectorXd dInvSqrt(3 * ni);  // D^-1/2 on the 3*#interior columns
  bool metricAnalysed = false;
  double positionWeight = o.stepPositionWeight;  // lowered when progress is slow (see below)
  auto updateMetric = [&](const MatrixX3d& Xc) {
    const SpMat H1 = stepMetric(P, Xc, columnOf, ni, positionWeight, o.stepFairnessWeight);
    if (!metricAnalysed) {
      metricSolver.analyzePattern(H1);
      metricAnalysed = true;
    }
    metricSolver.factorize(H1);
    if (metricSolver.info() != Eigen::Success)
      throw std::runtime_error("makeFlattenable: the step metric is not positive definite");
    for (int i = 0; i < ni; ++i)
      dInvSqrt.segment<3>(3 * i).setConstant(1.0 / std::sqrt(H1.coeff(i, i)));
  };
  // H^-1 applied to a 3*#interior vector (vertex-major, coordinates interleaved).
  auto applyMetricInverse = [&](const Eigen::VectorXd& v) {
    const Eigen::MatrixXd byCoordinate =
        Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(v.data(), ni,
                                                                                    3);
    Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> w = metricSolver.solve(byCoordinate);
    return Eigen::VectorXd(Eigen::Map<Eigen::VectorXd>(w.data(), 3 * ni));
  };
  Eigen::SimplicialLDLT<SpMat> preconditioner;
  bool analysed = false;
  // Least-norm Gauss-Newton direction dx = H^-1 J^T lambda, (J H^-1 J^T + mu I) lambda = r.
  // Returns false when the preconditioner cannot be factorised (mu too small).
  auto leastNormStep = [&](const SpMat& J, const SpMat& S0, double mu, Eigen::VectorXd& dx) {
    SpMat S = S0;
    for (int i = 0; i < S.rows(); ++i) S.coeffRef(i, i) += mu;
    if (!analysed) {
      preconditioner.analyzePattern(S);
      analysed = true;
    }
    preconditioner.factorize(S);
    if (preconditioner.info() != Eigen::Success) return false;
    Eigen::VectorXd lambda = preconditioner.solve(r);  // exact when H is diagonal
    Eigen::VectorXd res = r - (J * applyMetricInverse(J.transpose() * lambda) + mu * lambda);
    Eigen::VectorXd z = preconditioner.solve(res), p = z;
    double rz = res.dot(z);
    // Inexact Newton with a fixed forcing term: each step removes about 90 % of the linearised
    // residual. A tight solve near convergence (forcing term |r|, quadratic) took 3x the CG
    // iterations for the same number of steps (measured on the dress front and the face).
    const double stop = std::max(o.linearRelativeTolerance, o.linearTolerance) * r.norm();
    for (int k = 0; k < o.maxLinearIterations && res.norm() > stop; ++k) {
      const Eigen::VectorXd Ap = J * applyMetricInverse(J.transpose() * p) + mu * p;
      const double alpha = rz / p.dot(Ap);
      lambda += alpha * p;
      res -= alpha * Ap;
      z = preconditioner.solve(res);
      const double rzNew = res.dot(z);
      p = z + (rzNew / rz) * p;
      rz = rzNew;
    }
    dx = applyMetricInverse(J.transpose() * lambda);
    return dx.allFinite();
  };

  const MatrixX3d CP = faceCross(P.V, F);
  // Boundary caps: a boundary vertex whose angle sum reaches 2*pi unfolds onto itself (its fan
  // overlaps in the pattern). theta_b <= cap_b is kept as an inequality by an active set: the
  // boundary vertices at or over their cap join the least-norm system as extra rows (target
  // cap_b - theta_b <= 0: pushed back when over, held when on it), chosen anew each iteration.
  const Eigen::VectorXd thetaP = angleSums(P.V, F);
  std::vector<double> cap(nv, std::numeric_limits<double>::infinity());
  for (int b : t.boundaryLoop)
    cap[b] = thetaP[b] < kTwoPi
                 ? kTwoPi - std::min(o.boundaryAngleMargin, 0.5 * (kTwoPi - thetaP[b]))
                 : thetaP[b];
  std::vector<int> rows = interior;  // interior rows, then the active boundary rows
  // Row residuals at Y for the current rows; `merit` is |r_interior|^2 plus the squared cap
  // violations of ALL boundary vertices (equal to |r|^2 when every violator is a row).
  auto rowResiduals = [&](const MatrixX3d& Y, double& merit) {
    const Eigen::VectorXd theta = angleSums(Y, F);
    Eigen::VectorXd rr(rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i)
      rr[i] = static_cast<int>(i) < ni ? kTwoPi - theta[rows[i]]
                                       : std::min(0.0, cap[rows[i]] - theta[rows[i]]);
    merit = rr.head(ni).squaredNorm();
    for (int b : t.boundaryLoop) merit += std::pow(std::max(0.0, theta[b] - cap[b]), 2);
    return rr;
  };
  auto chooseRows = [&](const MatrixX3d& Y) {
    const Eigen::VectorXd theta = angleSums(Y, F);
    std::vector<int> next = interior;
    for (int b : t.boundaryLoop)
      if (theta[b] > cap[b] - 1e-6) next.push_back(b);
    if (next != rows) {
      rows.swap(next);
      analysed = false;  // the dual system's pattern changed
    }
  };
  double merit = 0;
  std::vector<double> normHistory;    // |r| before each accepted step
  int lastSwitch = 0;                 // step at which the metric was last made smoother
  double damping = o.damping;         // mu, relative to mean diag(J D^-1 J^T)
  double radius = o.maxStepFraction;  // trust radius: max_v |step_v| / shortest edge at v
  for (int it = 0;;) {
    chooseRows(X);  // every boundary vertex over its cap is a row: res covers the violations
    r = rowResiduals(X, merit);
    const double res = maxAbs(r);
    if (static_cast<int>(result.residualHistory.size()) == it) {
      result.residualHistory.push_back(res);
      normHistory.push_back(std::sqrt(merit));
    }
    if (res <= o.tolerance) {
      result.converged = true;
      break;
    }
    // Slow progress (|r| not halved over the last 10 steps): make the metric smoother (w_pos /10,
    // down to minStepPositionWeight), so the steps spread over more edges and the trust region
    // can grow. Patches that converge quickly keep the metric closest to P.
    if (it - lastSwitch >= 10 && positionWeight > o.minStepPositionWeight &&
        normHistory[it] > 0.5 * normHistory[it - 10]) {
      positionWeight = std::max(o.minStepPositionWeight, 0.1 * positionWeight);
      lastSwitch = it;
    }
    // Stalled: |r| has not dropped by 10 % over the last `stallWindow` steps with this metric.
    if (it - lastSwitch >= o.stallWindow &&
        normHistory[it] > 0.9 * normHistory[it - o.stallWindow]) {
      result.message = "the trust-region solver stalled";
      break;
    }
    if (it >= o.maxIterations) {
      result.message = "no convergence in " + std::to_string(o.maxIterations) + " iterations";
      break;
    }
    progress.report("fl_mesh", std::min(1.0, static_cast<double>(it) / o.maxIterations));

    updateMetric(X);
    const SpMat J = angleSumJacobian(X, F, rows, columnOf, ni);
    const SpMat JD = J * dInvSqrt.asDiagonal();
    const SpMat S0 = JD * JD.transpose();
    const double scale = std::max(S0.diagonal().mean(), 1e-300);
    Eigen::VectorXd dx;
    if (!leastNormStep(J, S0, damping * scale, dx)) {
      damping *= 100;
      if (damping > o.maxDamping) {
        result.message = "the least-norm system cannot be solved (degenerate triangles?)";
        break;
      }
      continue;
    }
    double m = 0;  // largest move relative to the vertex's shortest edge
    for (int i = 0; i < ni; ++i) {
      double shortest = std::numeric_limits<double>::infinity();
      for (int a = t.adjacencyStart[interior[i]]; a < t.adjacencyStart[interior[i] + 1]; ++a)
        shortest = std::min(shortest, (X.row(t.adjacency[a]) - X.row(interior[i])).norm());
      m = std::max(m, dx.segment<3>(3 * i).norm() / shortest);
    }
    const Eigen::VectorXd Jdx = J * dx;
    const double f0 = merit;
    const MatrixX3d C0 = faceCross(X, F);
    MatrixX3d Y = X;
    Eigen::VectorXd rY;
    double meritY = 0;
    bool accepted = false;
    for (int k = 0; k < 3 && !accepted; ++k) {
      const double step = std::min(1.0, radius / m);
      for (int i = 0; i < ni; ++i)
        Y.row(interior[i]) = X.row(interior[i]) + step * dx.segment<3>(3 * i).transpose();
      const bool valid = facesStayValid(CP, C0, faceCross(Y, F), o.minAreaRatio);
      double predicted = 0, actual = 0;
      if (valid) {
        rY = rowResiduals(Y, meritY);
        predicted = f0 - (r - step * Jdx).squaredNorm();
        actual = f0 - meritY;
      }
      if (valid && predicted > 0 && actual > 0.1 * predicted) {
        accepted = true;
        if (actual > 0.75 * predicted) {
          if (step < 1) radius = std::max(radius, 2 * step * m);
          damping = std::max(o.damping, damping / 10);
        }
        break;
      }
      radius = 0.25 * step * m;
    }
    if (!accepted) {
      damping *= 10;
      radius = o.maxStepFraction;
      if (damping > o.maxDamping) {
        result.message =
            "no step lowers the angle residual any more (a local minimum of |2*pi - theta|^2, or a "
            "triangle about to collapse)";
        break;
      }
      continue;
    }
    ++it;
    ++result.iterations;

    // (b) shape update: smooth the displacement and pull it towards P.
    if (it <= o.shapeIterations) {
      Eigen::MatrixXd d(ni, 3);
      for (int i = 0; i < ni; ++i) d.row(i) = Y.row(interior[i]) - P.V.row(interior[i]);
      const Eigen::MatrixXd dNew = shapeSolver.solve(d);
      MatrixX3d Z = Y;
      for (int i = 0; i < ni; ++i) Z.row(interior[i]) = P.V.row(interior[i]) + dNew.row(i);
      if (facesStayValid(CP, faceCross(Y, F), faceCross(Z, F), o.minAreaRatio)) {
        Y.swap(Z);
        rY = rowResiduals(Y, meritY);
      }
    }
    X.swap(Y);
    r.swap(rY);
    merit = meritY;
  }

  r = angleResiduals(X, F, interior);
  result.maxAngleResidual = maxAbs(r);
  result.maxDisplacement = nv ? (X - P.V).rowwise().norm().maxCoeff() : 0.0;
  result.V = std::move(X);
  if (result.converged || !o.fallback) return result;
  // The trust-region path ran into a face at its validity limit or stalled: the first solver,
  // from P, sometimes gets through such cases; keep whichever result has the smaller residual.
  FlMeshResult legacy = legacyLeastNorm(P, o, progress);
  legacy.iterations += result.iterations;
  if (legacy.maxAngleResidual < result.maxAngleResidual) return legacy;
  return result;
}

}  // namespace flatfit
