#include "flatfit/fast_projection.h"

#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace flatfit {

Eigen::VectorXd edgeLengthConstraints(const MatrixX3d& X, const MatrixX2i& edges,
                                      const Eigen::VectorXd& l) {
  Eigen::VectorXd C(edges.rows());
  for (int e = 0; e < edges.rows(); ++e)
    C[e] = (X.row(edges(e, 0)) - X.row(edges(e, 1))).squaredNorm() / l[e] - l[e];
  return C;
}

Eigen::SparseMatrix<double> edgeLengthConstraintJacobian(const MatrixX3d& X, const MatrixX2i& edges,
                                                         const Eigen::VectorXd& l) {
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(6 * edges.rows());
  for (int e = 0; e < edges.rows(); ++e) {
    const int i = edges(e, 0), j = edges(e, 1);
    const Eigen::RowVector3d g = 2.0 * (X.row(i) - X.row(j)) / l[e];
    for (int k = 0; k < 3; ++k) {
      t.emplace_back(e, 3 * i + k, g[k]);
      t.emplace_back(e, 3 * j + k, -g[k]);
    }
  }
  Eigen::SparseMatrix<double> G(edges.rows(), 3 * X.rows());
  G.setFromTriplets(t.begin(), t.end());
  return G;
}

double maxEdgeStrain(const MatrixX3d& X, const MatrixX2i& edges, const Eigen::VectorXd& l) {
  double m = 0;
  for (int e = 0; e < edges.rows(); ++e)
    m = std::max(m, std::abs((X.row(edges(e, 0)) - X.row(edges(e, 1))).norm() / l[e] - 1.0));
  return m;
}

struct FastProjection::Impl {
  int numVertices;
  MatrixX2i edges;
  Eigen::VectorXd rest;
  Eigen::VectorXd inverseMass;  // per coordinate (3 #V)
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  bool analysed = false;
};

FastProjection::FastProjection(int numVertices, MatrixX2i edges, Eigen::VectorXd restLengths,
                               Eigen::VectorXd inverseMass)
    : impl_(std::make_unique<Impl>()) {
  if (inverseMass.size() == 0) inverseMass = Eigen::VectorXd::Ones(numVertices);
  if (inverseMass.size() != numVertices || !(inverseMass.minCoeff() > 0))
    throw std::invalid_argument("fast projection: one positive inverse mass per vertex is needed");
  impl_->inverseMass = inverseMass.replicate(1, 3).transpose().reshaped();
  if (restLengths.size() != edges.rows())
    throw std::invalid_argument("fast projection: one rest length per edge is needed");
  if (restLengths.size() > 0 && !(restLengths.minCoeff() > 0))
    throw std::invalid_argument("fast projection: rest lengths must be positive (a pattern edge has zero length)");
  impl_->numVertices = numVertices;
  impl_->edges = std::move(edges);
  impl_->rest = std::move(restLengths);
}

FastProjection::~FastProjection() = default;

FastProjection::Outcome FastProjection::project(MatrixX3d& X, double tolerance, int maxIterations) {
  Impl& d = *impl_;
  Outcome out;
  out.maxStrain = maxEdgeStrain(X, d.edges, d.rest);
  // Targets inside the band: edges within it keep their current length (C_e = 0), edges outside
  // are pulled to the nearest band end, a little inside so one iteration usually suffices.
  const double inner = 0.9 * tolerance;
  Eigen::VectorXd target(d.rest.size());
  while (out.maxStrain > tolerance && out.iterations < maxIterations) {
    for (int e = 0; e < d.edges.rows(); ++e) {
      const double len = (X.row(d.edges(e, 0)) - X.row(d.edges(e, 1))).norm();
      target[e] = std::clamp(len, d.rest[e] * (1 - inner), d.rest[e] * (1 + inner));
    }
    const Eigen::SparseMatrix<double> G = edgeLengthConstraintJacobian(X, d.edges, target);
    const Eigen::SparseMatrix<double> GW = G * d.inverseMass.asDiagonal();
    const Eigen::SparseMatrix<double> A = GW * G.transpose();
    if (!d.analysed) {
      d.solver.analyzePattern(A);
      d.analysed = true;
    }
    d.solver.factorize(A);
    if (d.solver.info() != Eigen::Success)
      throw std::runtime_error("fast projection: the constraint system is singular (degenerate mesh)");
    const Eigen::VectorXd C = edgeLengthConstraints(X, d.edges, target);
    const Eigen::VectorXd dx = GW.transpose() * d.solver.solve(C);
    // The full step zeroes the linearised constraints; far from the constraint manifold it can
    // overshoot, so halve it until the constraint residual decreases (at most a few times).
    const double before = C.squaredNorm();
    MatrixX3d trial = X;
    for (double t = 1.0; t > 1e-3; t *= 0.5) {
      for (int v = 0; v < X.rows(); ++v) trial.row(v) = X.row(v) - t * dx.segment<3>(3 * v).transpose();
      if (edgeLengthConstraints(trial, d.edges, target).squaredNorm() < before) break;
    }
    X = trial;
    ++out.iterations;
    out.maxStrain = maxEdgeStrain(X, d.edges, d.rest);
  }
  out.converged = out.maxStrain <= tolerance;
  return out;
}

}  // namespace flatfit
