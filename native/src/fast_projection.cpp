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

// A = G M^-1 G^T has one row and column per edge; A_ef != 0 where e and f share a vertex:
//     A_ee = (w_i + w_j) |g_e|^2,   A_ef = s_e(v) s_f(v) w_v g_e . g_f   (v shared),
// with g_e = 2 (x_i - x_j) / t_e and s_e(v) = +1 at e's first vertex, -1 at its second. It is
// assembled straight from the edge pairs (no sparse-sparse products).
struct FastProjection::Impl {
  int numVertices;
  MatrixX2i edges;
  Eigen::VectorXd rest;
  Eigen::VectorXd inverseMass;  // w_v per vertex
  struct Pair {
    int e, f;
    double sign;  // s_e(v) s_f(v) w_v
  };
  std::vector<Pair> pairs;  // edge pairs sharing a vertex, e > f
  // All edges constrained: the pattern of A never changes, so its slots are found once.
  using Solver = Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Upper, Eigen::NaturalOrdering<int>>;
  Eigen::SparseMatrix<double> A;  // upper triangle, in elimination order
  std::vector<int> diagonalSlot, pairSlot;
  Solver solver;
  bool analysed = false;
  // A fill-reducing (AMD) order of all edges, computed once; an active subset is numbered in the
  // order it induces, so its systems need no ordering of their own (the fill of an induced order
  // on a subgraph is at most that of the whole graph's order).
  std::vector<int> elimination;  // position -> edge
  std::vector<int> position;     // edge -> position

  void buildOrder() {
    const int ne = static_cast<int>(edges.rows());
    std::vector<Eigen::Triplet<double>> t;
    for (int e = 0; e < ne; ++e) t.emplace_back(e, e, 1.0);
    for (const Pair& p : pairs) t.emplace_back(p.e, p.f, 1.0);
    Eigen::SparseMatrix<double> pattern(ne, ne);
    pattern.setFromTriplets(t.begin(), t.end());
    Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> order;  // position -> edge
    Eigen::AMDOrdering<int>()(pattern, order);
    elimination.assign(order.indices().data(), order.indices().data() + ne);
    position.resize(ne);
    for (int k = 0; k < ne; ++k) position[elimination[k]] = k;
  }

  void buildPairs() {
    std::vector<std::vector<std::pair<int, double>>> incident(numVertices);  // (edge, s_e(v))
    for (int e = 0; e < edges.rows(); ++e) {
      incident[edges(e, 0)].push_back({e, 1.0});
      incident[edges(e, 1)].push_back({e, -1.0});
    }
    for (int v = 0; v < numVertices; ++v)
      for (const auto& [e, se] : incident[v])
        for (const auto& [f, sf] : incident[v])
          if (e > f) pairs.push_back({e, f, se * sf * inverseMass[v]});
  }

  double diagonal(const Eigen::MatrixX3d& g, int e) const {
    return (inverseMass[edges(e, 0)] + inverseMass[edges(e, 1)]) * g.row(e).squaredNorm();
  }

  // lambda = A^-1 C over all edges (numbered in the order of `elimination`); the factorisation
  // reuses the pattern analysed once.
  Eigen::VectorXd solveAll(const Eigen::MatrixX3d& g, const Eigen::VectorXd& C) {
    const int ne = static_cast<int>(edges.rows());
    if (!analysed) {
      std::vector<Eigen::Triplet<double>> t;
      for (int e = 0; e < ne; ++e) t.emplace_back(e, e, 1.0);
      for (const Pair& p : pairs) {
        const int a = position[p.e], b = position[p.f];
        t.emplace_back(std::min(a, b), std::max(a, b), 1.0);
      }
      A.resize(ne, ne);
      A.setFromTriplets(t.begin(), t.end());
      A.makeCompressed();
      auto slot = [&](int row, int col) {
        const int* inner = A.innerIndexPtr();
        return static_cast<int>(std::lower_bound(inner + A.outerIndexPtr()[col],
                                                 inner + A.outerIndexPtr()[col + 1], row) - inner);
      };
      diagonalSlot.resize(ne);
      for (int e = 0; e < ne; ++e) diagonalSlot[e] = slot(position[e], position[e]);
      pairSlot.resize(pairs.size());
      for (std::size_t k = 0; k < pairs.size(); ++k) {
        const int a = position[pairs[k].e], b = position[pairs[k].f];
        pairSlot[k] = slot(std::min(a, b), std::max(a, b));
      }
      solver.analyzePattern(A);
      analysed = true;
    }
    double* value = A.valuePtr();
    for (int e = 0; e < ne; ++e) value[diagonalSlot[e]] = diagonal(g, e);
    for (std::size_t k = 0; k < pairs.size(); ++k)
      value[pairSlot[k]] = pairs[k].sign * g.row(pairs[k].e).dot(g.row(pairs[k].f));
    solver.factorize(A);
    if (solver.info() != Eigen::Success)
      throw std::runtime_error("fast projection: the constraint system is singular (degenerate mesh)");
    Eigen::VectorXd CS(ne);
    for (int e = 0; e < ne; ++e) CS[position[e]] = C[e];
    const Eigen::VectorXd lambdaS = solver.solve(CS);
    Eigen::VectorXd lambda(ne);
    for (int e = 0; e < ne; ++e) lambda[e] = lambdaS[position[e]];
    return lambda;
  }

  // lambda = A_SS^-1 C_S over the active edges S (column[e] >= 0, numbered in the order of
  // `elimination`), zero elsewhere. A_SS is assembled column by column (upper triangle, rows
  // ascending) straight from each edge's pairs. S changes in most iterations (measured: 63 % on
  // the bunny back's coarse fit), so its (cheap) symbolic analysis is redone then, and reused
  // where S is the one of the last call; the ordering is never redone.
  Eigen::VectorXd solveActive(const Eigen::MatrixX3d& g, const Eigen::VectorXd& C,
                              const std::vector<int>& column, int na) {
    const int ne = static_cast<int>(edges.rows());
    Eigen::VectorXd lambda = Eigen::VectorXd::Zero(ne);
    if (na == 0) return lambda;
    Eigen::VectorXd CS(na);
    Eigen::VectorXi room(na);  // per column: the edge's pairs and its diagonal
    for (int e = 0; e < ne; ++e)
      if (column[e] >= 0) room[column[e]] = pairStart[e + 1] - pairStart[e] + 1;
    Eigen::SparseMatrix<double> AS(na, na);
    AS.reserve(room);
    std::vector<std::pair<int, double>> entries;
    for (int e : elimination) {
      const int c = column[e];
      if (c < 0) continue;
      CS[c] = C[e];
      entries.clear();
      for (int k = pairStart[e]; k < pairStart[e + 1]; ++k) {
        const Pair& p = pairs[pairOf[k]];
        const int r = column[p.e == e ? p.f : p.e];
        if (r >= 0 && r < c) entries.emplace_back(r, p.sign * g.row(p.e).dot(g.row(p.f)));
      }
      std::sort(entries.begin(), entries.end());
      for (const auto& [r, v] : entries) AS.insert(r, c) = v;
      AS.insert(c, c) = diagonal(g, e);
    }
    AS.makeCompressed();
    if (column != activeColumn) {
      activeSolver.analyzePattern(AS);
      activeColumn = column;
    }
    activeSolver.factorize(AS);
    if (activeSolver.info() != Eigen::Success)
      throw std::runtime_error("fast projection: the constraint system is singular (degenerate mesh)");
    const Eigen::VectorXd lambdaS = activeSolver.solve(CS);
    for (int e = 0; e < ne; ++e)
      if (column[e] >= 0) lambda[e] = lambdaS[column[e]];
    return lambda;
  }
  // Per edge, its pairs (indices into `pairs`): pairOf[pairStart[e] .. pairStart[e + 1]).
  std::vector<int> pairStart, pairOf;
  // The last active set, whose analysis `activeSolver` holds.
  std::vector<int> activeColumn;
  Solver activeSolver;

  void buildPairIndex() {
    const int ne = static_cast<int>(edges.rows());
    pairStart.assign(ne + 1, 0);
    for (const Pair& p : pairs) ++pairStart[p.e + 1], ++pairStart[p.f + 1];
    for (int e = 0; e < ne; ++e) pairStart[e + 1] += pairStart[e];
    pairOf.resize(pairStart[ne]);
    std::vector<int> fill(pairStart.begin(), pairStart.end() - 1);
    for (int k = 0; k < static_cast<int>(pairs.size()); ++k) {
      pairOf[fill[pairs[k].e]++] = k;
      pairOf[fill[pairs[k].f]++] = k;
    }
  }
};

FastProjection::FastProjection(int numVertices, MatrixX2i edges, Eigen::VectorXd restLengths,
                               Eigen::VectorXd inverseMass)
    : impl_(std::make_unique<Impl>()) {
  if (inverseMass.size() == 0) inverseMass = Eigen::VectorXd::Ones(numVertices);
  if (inverseMass.size() != numVertices || !(inverseMass.minCoeff() > 0))
    throw std::invalid_argument("fast projection: one positive inverse mass per vertex is needed");
  if (restLengths.size() != edges.rows())
    throw std::invalid_argument("fast projection: one rest length per edge is needed");
  if (restLengths.size() > 0 && !(restLengths.minCoeff() > 0))
    throw std::invalid_argument("fast projection: rest lengths must be positive (a pattern edge has zero length)");
  impl_->numVertices = numVertices;
  impl_->edges = std::move(edges);
  impl_->rest = std::move(restLengths);
  impl_->inverseMass = std::move(inverseMass);
  impl_->buildPairs();
  impl_->buildOrder();
  impl_->buildPairIndex();
}

FastProjection::~FastProjection() = default;

FastProjection::Outcome FastProjection::project(MatrixX3d& X, double tolerance, int maxIterations,
                                                double freeFraction) {
  Impl& d = *impl_;
  const MatrixX2i& E = d.edges;
  const int ne = static_cast<int>(E.rows());
  Outcome out;
  out.maxStrain = maxEdgeStrain(X, E, d.rest);
  // Targets inside the band: constrained edges within it keep their current length (C_e = 0),
  // edges outside are pulled to the nearest band end, a little inside so one iteration usually
  // suffices. Edges whose strain is below freeFraction * tolerance are not constrained at all.
  const double inner = 0.9 * tolerance;
  const bool allEdges = !(freeFraction > 0);
  Eigen::VectorXd target(ne), C(ne);
  Eigen::MatrixX3d g(ne, 3);
  std::vector<int> column(ne, -1);
  MatrixX3d step(X.rows(), 3);
  while (out.maxStrain > tolerance && out.iterations < maxIterations) {
    int na = 0;
    for (int e : d.elimination) {
      const Eigen::RowVector3d edge = X.row(E(e, 0)) - X.row(E(e, 1));
      const double len = edge.norm();
      const bool active = allEdges || std::abs(len / d.rest[e] - 1) > freeFraction * tolerance;
      column[e] = active ? na++ : -1;
      target[e] = active ? std::clamp(len, d.rest[e] * (1 - inner), d.rest[e] * (1 + inner)) : len;
      g.row(e) = 2.0 * edge / target[e];
      C[e] = len * len / target[e] - target[e];
    }
    const Eigen::VectorXd lambda = allEdges ? d.solveAll(g, C) : d.solveActive(g, C, column, na);
    // step = M^-1 G^T lambda
    step.setZero();
    for (int e = 0; e < ne; ++e) {
      step.row(E(e, 0)) += lambda[e] * g.row(e);
      step.row(E(e, 1)) -= lambda[e] * g.row(e);
    }
    step.array().colwise() *= d.inverseMass.array();
    // The full step zeroes the linearised constraints; far from the constraint manifold it can
    // overshoot, so halve it until the constraint residual (all edges, free ones measured against
    // their current length) decreases.
    const double before = C.squaredNorm();
    MatrixX3d trial = X;
    for (double t = 1.0; t > 1e-3; t *= 0.5) {
      trial = X - t * step;
      if (edgeLengthConstraints(trial, E, target).squaredNorm() < before) break;
    }
    if (!trial.allFinite())
      throw std::runtime_error("fast projection: the projection diverged (non-finite positions)");
    X = trial;
    ++out.iterations;
    out.maxStrain = maxEdgeStrain(X, E, d.rest);
  }
  out.converged = out.maxStrain <= tolerance;
  return out;
}

}  // namespace flatfit
