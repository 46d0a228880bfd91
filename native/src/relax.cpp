#include "flatfit/relax.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "flatfit/metrics.h"

namespace flatfit {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("relax: " + what);
}

void checkFinite(const Eigen::MatrixXd& X, const char* name) {
  for (Eigen::Index i = 0; i < X.rows(); ++i)
    if (!X.row(i).allFinite()) {
      std::ostringstream s;
      s << name << " row " << i << " is not finite";
      throw std::invalid_argument("relax: " + s.str());
    }
}

void checkEdges(const MatrixX2i& edges, Eigen::Index numVertices) {
  for (Eigen::Index e = 0; e < edges.rows(); ++e) {
    const int a = edges(e, 0), b = edges(e, 1);
    if (a < 0 || b < 0 || a >= numVertices || b >= numVertices || a == b) {
      std::ostringstream s;
      s << "edge " << e << " = (" << a << ", " << b << ") is out of range or a loop (#V = "
        << numVertices << ")";
      throw std::invalid_argument("relax: " + s.str());
    }
  }
}

void checkFaces(const MatrixX3i& F, Eigen::Index numVertices) {
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      require(F(f, k) >= 0 && F(f, k) < numVertices,
              "face " + std::to_string(f) + " has a vertex index out of range");
}

// Hessian block of one edge term (|e| - l)^2 with respect to its first end, so that the
// edge's Hessian is [[H, -H], [-H, H]]: H = 2 [n n^T + c (I - n n^T)], c = 1 - l/|e|, with c
// clamped at 0 when `projected` (c < 0 exactly when the edge is compressed).
template <int D>
Eigen::Matrix<double, D, D> edgeHessianBlock(const Eigen::Matrix<double, D, 1>& e, double l,
                                             bool projected) {
  const double r = e.norm();
  if (!(r > 0)) return Eigen::Matrix<double, D, D>::Zero();  // a cone point: no curvature info
  const Eigen::Matrix<double, D, 1> n = e / r;
  double c = 1 - l / r;
  if (projected && c < 0) c = 0;
  return (2 * c) * Eigen::Matrix<double, D, D>::Identity() + (2 * (1 - c)) * (n * n.transpose());
}

// Keeps every triangle of a 2D point set (stored in `state` from `offset`, two coordinates per
// vertex) on the side of its initial signed area. Triangles of zero initial area are ignored.
class FlipGuard {
 public:
  FlipGuard() = default;
  FlipGuard(const MatrixX3i& F, const Eigen::VectorXd& state, int offset) : F_(&F), offset_(offset) {
    sign_.resize(F.rows());
    for (int f = 0; f < F.rows(); ++f) {
      const double a = area(state, f);
      sign_[f] = a > 0 ? 1 : (a < 0 ? -1 : 0);
    }
  }
  bool flips(const Eigen::VectorXd& state) const {
    if (!F_) return false;
    for (int f = 0; f < F_->rows(); ++f)
      if (sign_[f] != 0 && !(sign_[f] * area(state, f) > 0)) return true;
    return false;
  }

 private:
  double area(const Eigen::VectorXd& s, int f) const {
    const int a = offset_ + 2 * (*F_)(f, 0), b = offset_ + 2 * (*F_)(f, 1),
              c = offset_ + 2 * (*F_)(f, 2);
    return (s(b) - s(a)) * (s(c + 1) - s(a + 1)) - (s(b + 1) - s(a + 1)) * (s(c) - s(a));
  }
  const MatrixX3i* F_ = nullptr;
  int offset_ = 0;
  std::vector<int> sign_;
};

// Eq. 6 in one space: term e is (|x_i - x_j| - l_e)^2, state = X row by row.
template <int D>
struct EdgeLengthProblem {
  static constexpr int kTermSize = 2 * D;
  using Local = Eigen::Matrix<double, kTermSize, 1>;
  using LocalHessian = Eigen::Matrix<double, kTermSize, kTermSize>;

  const MatrixX2i& edges;
  const Eigen::VectorXd& rest;
  StrainMeasure measure;
  FlipGuard guard;

  int numTerms() const { return static_cast<int>(edges.rows()); }
  void termState(int e, int* idx) const {
    for (int c = 0; c < D; ++c) {
      idx[c] = D * edges(e, 0) + c;
      idx[D + c] = D * edges(e, 1) + c;
    }
  }
  // Energy of term e; its gradient and PSD Hessian with respect to the local state when asked.
  double term(int e, const Local& x, Local* g, LocalHessian* h) const {
    const Eigen::Matrix<double, D, 1> d = x.template head<D>() - x.template tail<D>();
    const double r = d.norm(), f = r - rest(e);
    if (g) {
      const Eigen::Matrix<double, D, 1> gi =
          r > 0 ? Eigen::Matrix<double, D, 1>((2 * f / r) * d) : Eigen::Matrix<double, D, 1>::Zero();
      *g << gi, -gi;
    }
    if (h) {
      const Eigen::Matrix<double, D, D> b = edgeHessianBlock<D>(d, rest(e), true);
      *h << b, -b, -b, b;
    }
    return f * f;
  }
  double maxStrain(const Eigen::VectorXd& s) const {
    double worst = 0;
    for (int e = 0; e < edges.rows(); ++e) {
      const double r = (s.template segment<D>(D * edges(e, 0)) - s.template segment<D>(D * edges(e, 1))).norm();
      const double v = measure == StrainMeasure::CurrentOverRest ? std::abs(r / rest(e) - 1)
                                                                 : std::abs(rest(e) / r - 1);
      worst = std::max(worst, std::isnan(v) ? kInf : v);
    }
    return worst;
  }
  bool flips(const Eigen::VectorXd& s) const { return guard.flips(s); }
};

// The pair: term e is the squared strain (|v_i - v_j| / |u_i - u_j| - 1)^2, state = [V row by
// row, U row by row]. With d3 = v_i - v_j, d2 = u_i - u_j, a = |d3|, b = |d2|, r = a/b - 1,
// n3 = d3/a, n2 = d2/b, P3 = I - n3 n3^T, P2 = I - n2 n2^T:
//   grad r  = [n3 / b ; -(a / b^2) n2]
//   Hess r  = [[P3 / (a b), -n3 n2^T / b^2], [-n2 n3^T / b^2, a (2 n2 n2^T - P2) / b^3]]
//   Hess r^2 = 2 grad r grad r^T + 2 r Hess r   (5 by 5 in (d3, d2)),
// projected to PSD by clamping its negative eigenvalues at 0; the term's 10 by 10 Hessian on
// (v_i, v_j, u_i, u_j) is that block times [[1, -1], [-1, 1]]. The energy is +inf when a
// pattern edge has zero length, which the line search rejects.
// Why not (|v| - |u|)^2 (Eq. 6 with D free too): it is minimised by collapsing a region of M and
// D together (both lengths -> 0), and the solver does exactly that on finer meshes (measured on
// the skirt split 1-to-4: edges shrank from 1.1 to 0.01, strain 171 %). The squared strain is
// unchanged by such a collapse, grows without bound as a pattern edge shrinks alone, and is the
// quantity the limit is put on.
struct PairProblem {
  static constexpr int kTermSize = 10;
  using Local = Eigen::Matrix<double, kTermSize, 1>;
  using LocalHessian = Eigen::Matrix<double, kTermSize, kTermSize>;

  const MatrixX2i& edges;
  int numVertices;
  FlipGuard guard;

  int numTerms() const { return static_cast<int>(edges.rows()); }
  void termState(int e, int* idx) const {
    const int i = edges(e, 0), j = edges(e, 1), u = 3 * numVertices;
    for (int c = 0; c < 3; ++c) {
      idx[c] = 3 * i + c;
      idx[3 + c] = 3 * j + c;
    }
    for (int c = 0; c < 2; ++c) {
      idx[6 + c] = u + 2 * i + c;
      idx[8 + c] = u + 2 * j + c;
    }
  }
  double term(int, const Local& x, Local* g, LocalHessian* h) const {
    const Eigen::Vector3d d3 = x.segment<3>(0) - x.segment<3>(3);
    const Eigen::Vector2d d2 = x.segment<2>(6) - x.segment<2>(8);
    const double a = d3.norm(), b = d2.norm();
    if (!(b > 0)) return kInf;
    const double r = a / b - 1;
    if (!g && !h) return r * r;
    if (!(a > 0)) {  // collapsed 3D edge: no derivative (regulariser only)
      if (g) g->setZero();
      if (h) h->setZero();
      return r * r;
    }
    const Eigen::Vector3d n3 = d3 / a;
    const Eigen::Vector2d n2 = d2 / b;
    Eigen::Matrix<double, 5, 1> dr;
    dr << n3 / b, -(a / (b * b)) * n2;
    if (g) *g << 2 * r * dr.head<3>(), -2 * r * dr.head<3>(), 2 * r * dr.tail<2>(), -2 * r * dr.tail<2>();
    if (h) {
      Eigen::Matrix<double, 5, 5> hr;
      hr.topLeftCorner<3, 3>() = (Eigen::Matrix3d::Identity() - n3 * n3.transpose()) / (a * b);
      hr.topRightCorner<3, 2>() = -n3 * n2.transpose() / (b * b);
      hr.bottomLeftCorner<2, 3>() = hr.topRightCorner<3, 2>().transpose();
      hr.bottomRightCorner<2, 2>() =
          (a / (b * b * b)) * (3 * n2 * n2.transpose() - Eigen::Matrix2d::Identity());
      Eigen::Matrix<double, 5, 5> h5 = 2 * dr * dr.transpose() + 2 * r * hr;
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 5, 5>> eig(h5);
      const Eigen::Matrix<double, 5, 1> lambda = eig.eigenvalues().cwiseMax(0.0);
      h5 = eig.eigenvectors() * lambda.asDiagonal() * eig.eigenvectors().transpose();
      // Local order (v_i, v_j, u_i, u_j); d3 = v_i - v_j, d2 = u_i - u_j.
      const int start[2][2] = {{0, 3}, {6, 8}};  // [space][end]
      const int size[2] = {3, 2}, off[2] = {0, 3};
      for (int sp = 0; sp < 2; ++sp)
        for (int sq = 0; sq < 2; ++sq)
          for (int ep = 0; ep < 2; ++ep)
            for (int eq = 0; eq < 2; ++eq)
              h->block(start[sp][ep], start[sq][eq], size[sp], size[sq]) =
                  (ep == eq ? 1.0 : -1.0) * h5.block(off[sp], off[sq], size[sp], size[sq]);
    }
    return r * r;
  }
  double maxStrain(const Eigen::VectorXd& s) const {
    double worst = 0;
    const int u = 3 * numVertices;
    for (int e = 0; e < edges.rows(); ++e) {
      const int i = edges(e, 0), j = edges(e, 1);
      const double a = (s.segment<3>(3 * i) - s.segment<3>(3 * j)).norm();
      const double b = (s.segment<2>(u + 2 * i) - s.segment<2>(u + 2 * j)).norm();
      const double v = std::abs(a / b - 1);
      worst = std::max(worst, std::isnan(v) ? kInf : v);
    }
    return worst;
  }
  bool flips(const Eigen::VectorXd& s) const { return guard.flips(s); }
};

// Newton with a PSD Hessian, a relative diagonal regulariser and an Armijo backtracking line
// search, for a sum of local terms. `state` holds every coordinate; `unknown[k]` is the index
// of state entry k among the unknowns, -1 where it is fixed (fixed entries are never written).
template <class Problem>
class NewtonSolver {
  static constexpr int K = Problem::kTermSize;

 public:
  NewtonSolver(const Problem& problem, Eigen::VectorXd state, std::vector<int> unknown,
               const RelaxOptions& options)
      : p_(problem), state_(std::move(state)), unknown_(std::move(unknown)), options_(options) {
    for (int k : unknown_) numUnknowns_ = std::max(numUnknowns_, k + 1);
    if (numUnknowns_ > 0) buildPattern();
  }

  RelaxResult run(double aim, const Progress& progress) {
    RelaxResult res;
    double energy = energyAt(state_);
    res.initialEnergy = energy;
    res.energyHistory.push_back(energy);
    Eigen::VectorXd grad(numUnknowns_), step(numUnknowns_), trial = state_;
    for (;;) {
      if (p_.maxStrain(state_) <= aim) {
        res.stopReason = "target";
        break;
      }
      if (numUnknowns_ == 0) {
        res.stopReason = "no_free_vertex";
        break;
      }
      if (res.iterations >= options_.maxIterations) {
        res.stopReason = "max_iterations";
        break;
      }
      progress.report("relax", static_cast<double>(res.iterations) / options_.maxIterations);
      assemble(grad);
      if (!factorizeRegularised()) {
        res.stopReason = "stalled";
        break;
      }
      step = solver_.solve(-grad);
      const double slope = grad.dot(step);
      if (!(slope < 0) || !step.allFinite()) {
        res.stopReason = "stalled";
        break;
      }
      // Halve until no guarded triangle flips and E(x + a p) <= E(x) + c a g.p (Armijo).
      double alpha = 1, trialEnergy = energy;
      bool accepted = false;
      for (int k = 0; k < options_.maxLineSearchSteps; ++k, alpha *= 0.5) {
        for (int s = 0; s < state_.size(); ++s)
          if (unknown_[s] >= 0) trial(s) = state_(s) + alpha * step(unknown_[s]);
        if (p_.flips(trial)) {
          ++res.flipRejections;
          continue;
        }
        trialEnergy = energyAt(trial);
        if (trialEnergy <= energy + options_.armijo * alpha * slope) {
          accepted = true;
          break;
        }
      }
      if (!accepted) {
        res.stopReason = "stalled";
        break;
      }
      state_.swap(trial);
      trial = state_;
      const double decrease = energy - trialEnergy;
      energy = trialEnergy;
      ++res.iterations;
      res.energyHistory.push_back(energy);
      if (decrease <= options_.relativeTolerance * (energy + decrease)) {
        res.stopReason = p_.maxStrain(state_) <= aim ? "target" : "stalled";
        break;
      }
    }
    res.energy = energy;
    res.maxStrain = p_.maxStrain(state_);
    res.converged = res.maxStrain <= options_.maxStrain;
    return res;
  }

  const Eigen::VectorXd& state() const { return state_; }

 private:
  typename Problem::Local gather(const Eigen::VectorXd& s, const int* idx) const {
    typename Problem::Local x;
    for (int k = 0; k < K; ++k) x(k) = s(idx[k]);
    return x;
  }

  double energyAt(const Eigen::VectorXd& s) const {
    double sum = 0;
    int idx[K];
    for (int t = 0; t < p_.numTerms(); ++t) {
      p_.termState(t, idx);
      sum += p_.term(t, gather(s, idx), nullptr, nullptr);
    }
    return sum;
  }

  int slot(int row, int col) const {
    const int* inner = H_.innerIndexPtr();
    const int begin = H_.outerIndexPtr()[col], end = H_.outerIndexPtr()[col + 1];
    return static_cast<int>(std::lower_bound(inner + begin, inner + end, row) - inner);
  }

  // Lower triangle of the Hessian over the unknowns (pattern analysed once), and for each term
  // the value slot of each local pair (p, q) with unknowns row >= col (-1 otherwise).
  void buildPattern() {
    std::vector<Eigen::Triplet<double>> trips;
    for (int i = 0; i < numUnknowns_; ++i) trips.emplace_back(i, i, 0.0);
    int idx[K];
    for (int t = 0; t < p_.numTerms(); ++t) {
      p_.termState(t, idx);
      for (int p = 0; p < K; ++p)
        for (int q = 0; q < K; ++q) {
          const int r = unknown_[idx[p]], c = unknown_[idx[q]];
          if (r >= 0 && c >= 0 && r >= c) trips.emplace_back(r, c, 0.0);
        }
    }
    H_.resize(numUnknowns_, numUnknowns_);
    H_.setFromTriplets(trips.begin(), trips.end());
    H_.makeCompressed();
    diagSlots_.resize(numUnknowns_);
    for (int i = 0; i < numUnknowns_; ++i) diagSlots_[i] = slot(i, i);
    slots_.assign(static_cast<size_t>(p_.numTerms()) * K * K, -1);
    for (int t = 0; t < p_.numTerms(); ++t) {
      p_.termState(t, idx);
      int* s = &slots_[static_cast<size_t>(t) * K * K];
      for (int p = 0; p < K; ++p)
        for (int q = 0; q < K; ++q) {
          const int r = unknown_[idx[p]], c = unknown_[idx[q]];
          if (r >= 0 && c >= 0 && r >= c) s[p * K + q] = slot(r, c);
        }
    }
    solver_.analyzePattern(H_);
  }

  void assemble(Eigen::VectorXd& grad) {
    grad.setZero();
    double* values = H_.valuePtr();
    std::fill(values, values + H_.nonZeros(), 0.0);
    int idx[K];
    typename Problem::Local g;
    typename Problem::LocalHessian h;
    for (int t = 0; t < p_.numTerms(); ++t) {
      p_.termState(t, idx);
      p_.term(t, gather(state_, idx), &g, &h);
      for (int p = 0; p < K; ++p)
        if (unknown_[idx[p]] >= 0) grad(unknown_[idx[p]]) += g(p);
      const int* s = &slots_[static_cast<size_t>(t) * K * K];
      for (int p = 0; p < K; ++p)
        for (int q = 0; q < K; ++q)
          if (s[p * K + q] >= 0) values[s[p * K + q]] += h(p, q);
    }
  }

  // Adds lambda = regularization * mean diagonal and factorises; raises lambda a hundredfold
  // (at most 6 times) if the factorisation fails.
  bool factorizeRegularised() {
    double* values = H_.valuePtr();
    double meanDiag = 0;
    for (int s : diagSlots_) meanDiag += values[s];
    meanDiag /= std::max<size_t>(1, diagSlots_.size());
    if (!(meanDiag > 0)) meanDiag = 1;
    double lambda = options_.regularization * meanDiag, added = 0;
    for (int attempt = 0; attempt < 7; ++attempt, lambda *= 100) {
      for (int s : diagSlots_) values[s] += lambda - added;
      added = lambda;
      solver_.factorize(H_);
      if (solver_.info() == Eigen::Success) return true;
    }
    return false;
  }

  const Problem& p_;
  Eigen::VectorXd state_;
  std::vector<int> unknown_;
  RelaxOptions options_;
  int numUnknowns_ = 0;
  Eigen::SparseMatrix<double> H_;
  std::vector<int> diagSlots_, slots_;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower> solver_;
};

Eigen::VectorXd rowsToState(const Eigen::MatrixXd& X) {
  Eigen::VectorXd s(X.size());
  for (Eigen::Index v = 0; v < X.rows(); ++v)
    for (Eigen::Index c = 0; c < X.cols(); ++c) s(v * X.cols() + c) = X(v, c);
  return s;
}

template <int D>
RelaxResult relaxIn(const Eigen::MatrixXd& X0, const MatrixX2i& edges, const Eigen::VectorXd& rest,
                    const std::vector<char>& fixed, const MatrixX3i* faces,
                    const RelaxOptions& options, const Progress& progress) {
  const Eigen::VectorXd state = rowsToState(X0);
  EdgeLengthProblem<D> problem{edges, rest, options.strainMeasure, {}};
  if (D == 2 && faces && options.flipGuard) problem.guard = FlipGuard(*faces, state, 0);
  std::vector<int> unknown(state.size(), -1);
  int n = 0;
  for (Eigen::Index v = 0; v < X0.rows(); ++v)
    if (!fixed[v])
      for (int c = 0; c < D; ++c) unknown[D * v + c] = n++;
  NewtonSolver<EdgeLengthProblem<D>> solver(problem, state, std::move(unknown), options);
  RelaxResult res = solver.run((1 - options.margin) * options.maxStrain, progress);
  res.X = X0;  // fixed rows stay bitwise as given
  for (Eigen::Index v = 0; v < X0.rows(); ++v)
    if (!fixed[v])
      for (int c = 0; c < D; ++c) res.X(v, c) = solver.state()(D * v + c);
  return res;
}

MatrixX2i uniqueEdges(const MatrixX3i& F) {
  std::vector<std::pair<int, int>> all;
  all.reserve(3 * F.rows());
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      all.emplace_back(std::min(a, b), std::max(a, b));
    }
  std::sort(all.begin(), all.end());
  all.erase(std::unique(all.begin(), all.end()), all.end());
  MatrixX2i E(all.size(), 2);
  for (size_t e = 0; e < all.size(); ++e) E.row(e) << all[e].first, all[e].second;
  return E;
}

}  // namespace

RelaxResult relaxEdgeLengths(const Eigen::MatrixXd& X0, const MatrixX2i& edges,
                             const Eigen::VectorXd& restLengths, const std::vector<char>& fixed,
                             const MatrixX3i* faces, const RelaxOptions& options,
                             const Progress& progress) {
  require(X0.cols() == 2 || X0.cols() == 3, "positions must be #V by 2 or #V by 3");
  require(restLengths.size() == edges.rows(), "one rest length per edge is needed");
  require(fixed.size() == static_cast<size_t>(X0.rows()), "`fixed` needs one flag per vertex");
  require(options.maxStrain > 0 && options.margin >= 0 && options.margin < 1,
          "maxStrain must be > 0 and margin in [0, 1)");
  require(options.maxIterations >= 0 && options.regularization > 0,
          "maxIterations must be >= 0 and regularization > 0");
  checkFinite(X0, "positions");
  checkEdges(edges, X0.rows());
  for (int e = 0; e < restLengths.size(); ++e)
    if (!(restLengths(e) > 0) || !std::isfinite(restLengths(e))) {
      std::ostringstream s;
      s << "rest length of edge " << e << " (" << edges(e, 0) << ", " << edges(e, 1) << ") is "
        << restLengths(e) << "; it must be positive and finite";
      throw std::invalid_argument("relax: " + s.str());
    }
  if (faces) checkFaces(*faces, X0.rows());
  if (X0.cols() == 2) return relaxIn<2>(X0, edges, restLengths, fixed, faces, options, progress);
  return relaxIn<3>(X0, edges, restLengths, fixed, nullptr, options, progress);
}

double edgeLengthEnergy(const Eigen::MatrixXd& X, const MatrixX2i& edges,
                        const Eigen::VectorXd& restLengths) {
  double sum = 0;
  for (int e = 0; e < edges.rows(); ++e) {
    const double f = (X.row(edges(e, 0)) - X.row(edges(e, 1))).norm() - restLengths(e);
    sum += f * f;
  }
  return sum;
}

Eigen::MatrixXd edgeLengthGradient(const Eigen::MatrixXd& X, const MatrixX2i& edges,
                                   const Eigen::VectorXd& restLengths) {
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(X.rows(), X.cols());
  for (int e = 0; e < edges.rows(); ++e) {
    const int a = edges(e, 0), b = edges(e, 1);
    const Eigen::RowVectorXd d = X.row(a) - X.row(b);
    const double r = d.norm();
    if (!(r > 0)) continue;
    const Eigen::RowVectorXd g = (2 * (r - restLengths(e)) / r) * d;
    G.row(a) += g;
    G.row(b) -= g;
  }
  return G;
}

Eigen::SparseMatrix<double> edgeLengthHessian(const Eigen::MatrixXd& X, const MatrixX2i& edges,
                                              const Eigen::VectorXd& restLengths,
                                              bool projected) {
  const int d = static_cast<int>(X.cols());
  std::vector<Eigen::Triplet<double>> trips;
  for (int e = 0; e < edges.rows(); ++e) {
    const int a = edges(e, 0), b = edges(e, 1);
    Eigen::MatrixXd h;
    if (d == 2)
      h = edgeHessianBlock<2>((X.row(a) - X.row(b)).transpose(), restLengths(e), projected);
    else
      h = edgeHessianBlock<3>((X.row(a) - X.row(b)).transpose(), restLengths(e), projected);
    for (int p = 0; p < d; ++p)
      for (int q = 0; q < d; ++q) {
        trips.emplace_back(d * a + p, d * a + q, h(p, q));
        trips.emplace_back(d * b + p, d * b + q, h(p, q));
        trips.emplace_back(d * a + p, d * b + q, -h(p, q));
        trips.emplace_back(d * b + p, d * a + q, -h(p, q));
      }
  }
  Eigen::SparseMatrix<double> H(d * X.rows(), d * X.rows());
  H.setFromTriplets(trips.begin(), trips.end());
  return H;
}

PairRelaxResult relaxPair(const MatrixX3d& V, const MatrixX2d& U, const MatrixX3i& F,
                          const MatrixX3d& boundaryTarget, const std::vector<char>& isBoundary,
                          const PairRelaxOptions& options, const Progress& progress) {
  const Eigen::Index nv = V.rows();
  require(nv > 0 && F.rows() > 0, "empty mesh");
  require(U.rows() == nv, "U must have one row per vertex of V");
  require(boundaryTarget.rows() == nv, "boundaryTarget must have one row per vertex of V");
  require(isBoundary.size() == static_cast<size_t>(nv), "isBoundary needs one flag per vertex");
  require(options.maxStrain > 0 && options.margin >= 0 && options.margin < 1,
          "maxStrain must be > 0 and margin in [0, 1)");
  require(options.maxIterations >= 0 && options.regularization > 0,
          "maxIterations must be >= 0 and regularization > 0");
  checkFaces(F, nv);
  checkFinite(V, "V");
  checkFinite(U, "U");

  const MatrixX2i E = uniqueEdges(F);
  PairRelaxResult res;
  res.V = V;
  for (Eigen::Index v = 0; v < nv; ++v)
    if (isBoundary[v]) {
      require(boundaryTarget.row(v).allFinite(),
              "boundaryTarget row " + std::to_string(v) + " is not finite");
      res.V.row(v) = boundaryTarget.row(v);
    }
  for (int e = 0; e < E.rows(); ++e)
    require((U.row(E(e, 0)) - U.row(E(e, 1))).norm() > 0,
            "pattern edge (" + std::to_string(E(e, 0)) + ", " + std::to_string(E(e, 1)) +
                ") has zero length in U; the strain is undefined there");

  // State [V row by row, U row by row]; M's boundary rows are fixed, everything else moves.
  Eigen::VectorXd state(5 * nv);
  state << rowsToState(res.V), rowsToState(U);
  std::vector<int> unknown(state.size(), -1);
  int n = 0;
  for (Eigen::Index v = 0; v < nv; ++v)
    if (!isBoundary[v])
      for (int c = 0; c < 3; ++c) unknown[3 * v + c] = n++;
  for (Eigen::Index k = 3 * nv; k < state.size(); ++k) unknown[k] = n++;
  PairProblem problem{E, static_cast<int>(nv),
                      FlipGuard(F, state, static_cast<int>(3 * nv))};

  RelaxOptions o;
  o.maxStrain = options.maxStrain;
  o.margin = options.margin;
  o.maxIterations = options.maxIterations;
  o.regularization = options.regularization;
  NewtonSolver<PairProblem> solver(problem, state, std::move(unknown), o);
  const RelaxResult r = solver.run((1 - options.margin) * options.maxStrain, progress);

  res.U = U;
  for (Eigen::Index v = 0; v < nv; ++v) {
    if (!isBoundary[v])
      for (int c = 0; c < 3; ++c) res.V(v, c) = solver.state()(3 * v + c);
    for (int c = 0; c < 2; ++c) res.U(v, c) = solver.state()(3 * nv + 2 * v + c);
  }
  res.iterations = r.iterations;
  res.iterations3d = r.iterations;
  res.initialEnergy = r.initialEnergy;
  res.energy = r.energy;
  res.flipRejections = r.flipRejections;
  res.stopReason = r.stopReason;
  const Eigen::VectorXd strains = edgeStrains(res.V, res.U, E);  // the project's definition
  res.initialMaxStrain = problem.maxStrain(state);
  res.maxStrain = strains.size() ? strains.maxCoeff() : 0;
  res.meanStrain = strains.size() ? strains.mean() : 0;
  res.converged = res.maxStrain <= options.maxStrain;
  return res;
}

}  // namespace flatfit
