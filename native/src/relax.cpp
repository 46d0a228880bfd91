#include "flatfit/relax.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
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
      s << "edge " << e << " = (" << a << ", " << b
        << ") is out of range or a loop (#V = " << numVertices << ")";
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
// Rejects 2-D states that are not a valid cutting pattern locally: a triangle that flips or
// collapses (signed area no longer clearly of its input sign), or a boundary vertex whose corner
// angles add up to 2 pi or more (its fan folds over itself: the pattern overlaps there even
// though no triangle flips; this happens at darts, where P's boundary angle is close to 2 pi).
class FlipGuard {
 public:
  FlipGuard() = default;
  FlipGuard(const MatrixX3i& F, const Eigen::VectorXd& state, int offset)
      : F_(&F), offset_(offset) {
    sign_.resize(F.rows());
    for (int f = 0; f < F.rows(); ++f) {
      const double a = area(state, f);
      sign_[f] = a > 0 ? 1 : (a < 0 ? -1 : 0);
      // A triangle that is already (nearly) flat in the input only has to keep its sign.
      if (!(std::abs(a) > kCollapse * longestSquared(state, f))) sign_[f] *= 2;
    }
    // Boundary corners: corners whose vertex lies on an edge used by one face only.
    std::map<std::pair<int, int>, int> count;
    for (int f = 0; f < F.rows(); ++f)
      for (int k = 0; k < 3; ++k) {
        const int a = F(f, k), b = F(f, (k + 1) % 3);
        ++count[{std::min(a, b), std::max(a, b)}];
      }
    int nv = 0;
    for (int f = 0; f < F.rows(); ++f) nv = std::max(nv, F.row(f).maxCoeff() + 1);
    std::vector<char> boundary(nv, 0);
    for (const auto& kv : count)
      if (kv.second == 1) boundary[kv.first.first] = boundary[kv.first.second] = 1;
    boundaryVertex_.assign(nv, -1);
    for (int v = 0; v < nv; ++v)
      if (boundary[v]) boundaryVertex_[v] = numBoundary_++;
    for (int f = 0; f < F.rows(); ++f)
      for (int k = 0; k < 3; ++k)
        if (boundary[F(f, k)]) boundaryCorners_.push_back(3 * f + k);
    // Only fans that are fine in the input are guarded (a fan that already folds must be able to
    // move at all).
    guardedFan_.assign(numBoundary_, 1);
    const std::vector<double> sums = boundaryAngleSums(state);
    for (int b = 0; b < numBoundary_; ++b) guardedFan_[b] = sums[b] < kFullTurn;
  }
  bool flips(const Eigen::VectorXd& state) const {
    if (!F_) return false;
    for (int f = 0; f < F_->rows(); ++f)
      if (sign_[f] != 0) {
        const double a = (sign_[f] > 0 ? 1 : -1) * area(state, f);
        const double floor = std::abs(sign_[f]) == 1 ? kCollapse * longestSquared(state, f) : 0.0;
        if (!(a > floor)) return true;
      }
    const std::vector<double> sums = boundaryAngleSums(state);
    for (int b = 0; b < numBoundary_; ++b)
      if (guardedFan_[b] && sums[b] >= kFullTurn) return true;
    return false;
  }

 private:
  static constexpr double kFullTurn = 2 * M_PI - 1e-9;
  static constexpr double kCollapse = 1e-12;  // twice the area over the longest edge squared
  std::vector<double> boundaryAngleSums(const Eigen::VectorXd& state) const {
    std::vector<double> sum(numBoundary_, 0.0);
    for (int c : boundaryCorners_) {
      const int f = c / 3, k = c % 3;
      const int a = point((*F_)(f, k)), b = point((*F_)(f, (k + 1) % 3)), d = point((*F_)(f, (k + 2) % 3));
      const double ux = state(b) - state(a), uy = state(b + 1) - state(a + 1);
      const double wx = state(d) - state(a), wy = state(d + 1) - state(a + 1);
      sum[boundaryVertex_[(*F_)(f, k)]] += std::atan2(std::abs(ux * wy - uy * wx), ux * wx + uy * wy);
    }
    return sum;
  }
  int point(int v) const { return offset_ + 2 * v; }
  double area(const Eigen::VectorXd& s, int f) const {
    const int a = point((*F_)(f, 0)), b = point((*F_)(f, 1)), c = point((*F_)(f, 2));
    return (s(b) - s(a)) * (s(c + 1) - s(a + 1)) - (s(b + 1) - s(a + 1)) * (s(c) - s(a));
  }
  double longestSquared(const Eigen::VectorXd& s, int f) const {
    double m = 0;
    for (int k = 0; k < 3; ++k) {
      const int a = point((*F_)(f, k)), b = point((*F_)(f, (k + 1) % 3));
      m = std::max(m, (s(b) - s(a)) * (s(b) - s(a)) + (s(b + 1) - s(a + 1)) * (s(b + 1) - s(a + 1)));
    }
    return m;
  }
  const MatrixX3i* F_ = nullptr;
  int offset_ = 0;
  std::vector<int> sign_;  // input orientation, +-1; +-2 when already nearly flat (sign only)
  std::vector<int> boundaryVertex_;   // vertex -> boundary slot, -1 inside
  std::vector<int> boundaryCorners_;  // 3 f + k of corners at boundary vertices
  std::vector<char> guardedFan_;      // per boundary slot: fan unfolded in the input
  int numBoundary_ = 0;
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
  bool damped(int) const { return true; }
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
      const Eigen::Matrix<double, D, 1> gi = r > 0 ? Eigen::Matrix<double, D, 1>((2 * f / r) * d)
                                                   : Eigen::Matrix<double, D, 1>::Zero();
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
      const double r =
          (s.template segment<D>(D * edges(e, 0)) - s.template segment<D>(D * edges(e, 1))).norm();
      const double v = measure == StrainMeasure::CurrentOverRest ? std::abs(r / rest(e) - 1)
                                                                 : std::abs(rest(e) / r - 1);
      worst = std::max(worst, std::isnan(v) ? kInf : v);
    }
    return worst;
  }
  bool flips(const Eigen::VectorXd& s) const { return guard.flips(s); }
};

// The pair: term e is w_e (|v_i - v_j| - |u_i - u_j|)^2 + mu w_e (|u_i - u_j| - l_e)^2, with
// l_e the input pattern length and w_e = 1 / l_e^2 (so the first part is about the squared
// strain), state = [V row by row, U row by row].
// First part: with r = a - b (a, b the 3D and 2D lengths) the gradient of r is
// g = [n3, -n3, -n2, n2] on (v_i, v_j, u_i, u_j) and the Hessian of r^2 is
// 2 g g^T + 2 r (Hess a - Hess b), where Hess a = (I - n3 n3^T) / a and Hess b = (I - n2 n2^T) / b
// are PSD; keeping only the part whose sign makes it PSD (r Hess a when r > 0, -r Hess b when
// r < 0) gives a PSD edge Hessian; with D fixed it is the projection of EdgeLengthProblem<3>.
// Second part (the anchor, small mu): the first part alone is minimised by collapsing a region
// of M and D together (both lengths -> 0); measured on the skirt split 1-to-4, edges shrank
// from 1.1 to 0.01 with 171 % strain. The anchor makes that cost about mu per edge, while
// biasing D toward its input lengths by a strain of about mu times D's change. Its Hessian is
// projected as in EdgeLengthProblem<2>.
struct PairProblem {
  static constexpr int kTermSize = 10;
  using Local = Eigen::Matrix<double, kTermSize, 1>;
  using LocalHessian = Eigen::Matrix<double, kTermSize, kTermSize>;

  const MatrixX2i& edges;
  const Eigen::VectorXd& rest;  // l_e: input pattern lengths
  double anchor;                // mu
  int numVertices;
  FlipGuard guard;

  int numTerms() const { return static_cast<int>(edges.rows()); }
  // Levenberg-Marquardt damping applies to M's coordinates only: D is free to follow M, M stays
  // near its fitted shape unless the strain limit needs it to move.
  bool damped(int stateIndex) const { return stateIndex < 3 * numVertices; }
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
  double term(int e, const Local& x, Local* g, LocalHessian* h) const {
    const Eigen::Vector3d d3 = x.segment<3>(0) - x.segment<3>(3);
    const Eigen::Vector2d d2 = x.segment<2>(6) - x.segment<2>(8);
    const double a = d3.norm(), b = d2.norm(), r = a - b, l = rest(e), w = 1 / (l * l);
    const double q = b - l;
    const double energy = w * (r * r + anchor * q * q);
    if (!g && !h) return energy;
    if (!(a > 0) || !(b > 0)) {  // degenerate edge: no derivative (regulariser only)
      if (g) g->setZero();
      if (h) h->setZero();
      return energy;
    }
    const Eigen::Vector3d n3 = d3 / a;
    const Eigen::Vector2d n2 = d2 / b;
    Local dr;
    dr << n3, -n3, -n2, n2;
    if (g) {
      *g = (2 * w * r) * dr;
      g->segment<2>(6) += (2 * w * anchor * q) * n2;
      g->segment<2>(8) -= (2 * w * anchor * q) * n2;
    }
    if (h) {
      *h = (2 * w) * dr * dr.transpose();
      const Eigen::Matrix3d p3 = Eigen::Matrix3d::Identity() - n3 * n3.transpose();
      const Eigen::Matrix2d p2 = Eigen::Matrix2d::Identity() - n2 * n2.transpose();
      Eigen::Matrix2d c2 = (2 * w * anchor) * (n2 * n2.transpose() + std::max(0.0, q / b) * p2);
      if (r > 0) {
        const Eigen::Matrix3d c = (2 * w * r / a) * p3;
        h->block<3, 3>(0, 0) += c;
        h->block<3, 3>(3, 3) += c;
        h->block<3, 3>(0, 3) -= c;
        h->block<3, 3>(3, 0) -= c;
      } else if (r < 0) {
        c2 += (-2 * w * r / b) * p2;
      }
      h->block<2, 2>(6, 6) += c2;
      h->block<2, 2>(8, 8) += c2;
      h->block<2, 2>(6, 8) -= c2;
      h->block<2, 2>(8, 6) -= c2;
    }
    return energy;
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
    damped_.assign(numUnknowns_, 0);
    for (int s = 0; s < static_cast<int>(unknown_.size()); ++s)
      if (unknown_[s] >= 0) damped_[unknown_[s]] = p_.damped(s);
    if (numUnknowns_ > 0) buildPattern();
  }

  RelaxResult run(double aim, const Progress& progress) {
    RelaxResult res;
    factorized_ = false;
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
      // Modified Newton: a damped Hessian changes little from one step to the next, so the last
      // factorisation is reused for up to `factorizationReuse` steps; it is positive definite,
      // so its step is still a descent direction. A reused step that fails the line search is
      // retried with a fresh factorisation.
      const bool reuse = factorized_ && sinceFactor_ < options_.factorizationReuse;
      if (reuse) {
        ++sinceFactor_;
      } else {
        sinceFactor_ = 0;
        factorized_ = true;
        if (!factorizeRegularised()) {
          res.stopReason = "stalled";
          break;
        }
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
      if (!accepted && reuse) {
        sinceFactor_ = options_.factorizationReuse;
        continue;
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
  // For a continuation: later runs start from the current state and reuse the pattern analysis.
  void setOptions(const RelaxOptions& options) { options_ = options; }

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

  // Numbers the unknowns in a fill-reducing (AMD) order, once, so that the factorisation needs no
  // permutation per iteration and later runs (continuation stages) reuse the analysis; then
  // builds the upper triangle of the Hessian's pattern and, for each term, the value slot of each
  // local pair (p, q) with unknowns row <= col (-1 otherwise).
  void buildPattern() {
    std::vector<Eigen::Triplet<double>> trips;
    const auto collect = [&](bool upper) {
      trips.clear();
      for (int i = 0; i < numUnknowns_; ++i) trips.emplace_back(i, i, 0.0);
      int idx[K];
      for (int t = 0; t < p_.numTerms(); ++t) {
        p_.termState(t, idx);
        for (int p = 0; p < K; ++p)
          for (int q = 0; q < K; ++q) {
            const int r = unknown_[idx[p]], c = unknown_[idx[q]];
            if (r >= 0 && c >= 0 && (upper ? r <= c : r >= c)) trips.emplace_back(r, c, 0.0);
          }
      }
      H_.resize(numUnknowns_, numUnknowns_);
      H_.setFromTriplets(trips.begin(), trips.end());
      H_.makeCompressed();
    };
    collect(false);
    Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> order;  // new index -> old
    Eigen::AMDOrdering<int>()(H_, order);
    std::vector<int> renumber(numUnknowns_);
    for (int k = 0; k < numUnknowns_; ++k) renumber[order.indices()[k]] = k;
    std::vector<char> damped(numUnknowns_);
    for (int i = 0; i < numUnknowns_; ++i) damped[renumber[i]] = damped_[i];
    damped_.swap(damped);
    for (int& u : unknown_)
      if (u >= 0) u = renumber[u];
    collect(true);
    diagSlots_.resize(numUnknowns_);
    for (int i = 0; i < numUnknowns_; ++i) diagSlots_[i] = slot(i, i);
    slots_.assign(static_cast<size_t>(p_.numTerms()) * K * K, -1);
    int idx[K];
    for (int t = 0; t < p_.numTerms(); ++t) {
      p_.termState(t, idx);
      int* s = &slots_[static_cast<size_t>(t) * K * K];
      for (int p = 0; p < K; ++p)
        for (int q = 0; q < K; ++q) {
          const int r = unknown_[idx[p]], c = unknown_[idx[q]];
          if (r >= 0 && c >= 0 && r <= c) s[p * K + q] = slot(r, c);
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
    // Damped unknowns get `regularization`, the others only the floor that fixes rigid motions.
    const double floor = std::min(options_.regularization, kRegularizationFloor);
    double scale = meanDiag, added = 0;
    for (int attempt = 0; attempt < 7; ++attempt, scale *= 100) {
      for (int i = 0; i < numUnknowns_; ++i)
        values[diagSlots_[i]] += scale * (damped_[i] ? options_.regularization : floor) -
                                 (attempt ? added * (damped_[i] ? options_.regularization : floor) : 0);
      added = scale;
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
  std::vector<char> damped_;  // per unknown: gets the full regularization
  int sinceFactor_ = 0;  // iterations since the last factorisation
  bool factorized_ = false;  // the solver holds a factorisation from this run
  static constexpr double kRegularizationFloor = 1e-9;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Upper, Eigen::NaturalOrdering<int>> solver_;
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
                                              const Eigen::VectorXd& restLengths, bool projected) {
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
  const double initialMaxStrain = edgeStrains(res.V, U, E).maxCoeff();
  Eigen::VectorXd rest(E.rows());
  for (int e = 0; e < E.rows(); ++e) rest(e) = (U.row(E(e, 0)) - U.row(E(e, 1))).norm();
  RelaxOptions o;
  o.maxStrain = options.maxStrain;
  o.margin = options.margin;
  o.regularization = options.regularization;
  o.factorizationReuse = options.factorizationReuse;
  const FlipGuard guard(F, state, static_cast<int>(3 * nv));
  // Continuation on the anchor and on the damping. The anchor mu matters during the large early
  // moves (where regions would collapse); the damping lambda (Levenberg-Marquardt) keeps steps
  // local: the edge-length energy is flat along every isometric deformation of the pair, and an
  // undamped Newton step wanders along those directions, undoing the fit (t-shirt front at 5 %:
  // E/diagonal 0.0056 undamped, 0.00047 with lambda = 0.1). Each stage starts from the last
  // one's state; when a stage stalls above the target or uses up its iterationsPerStage, mu and
  // lambda drop tenfold (mu to 0 after
  // three stages, lambda down to options.minRegularization), so the limit is still reached when
  // it needs large moves.
  RelaxResult r;
  r.initialEnergy = -1;
  double lambda = options.regularization;
  PairProblem problem{E, rest, options.patternAnchor, static_cast<int>(nv), guard};
  NewtonSolver<PairProblem> solver(problem, state, unknown, o);  // sees `problem.anchor` change
  for (int stage = 0;; ++stage) {
    o.regularization = lambda;
    const bool last = problem.anchor == 0 && lambda <= options.minRegularization;
    const int remaining = options.maxIterations - r.iterations;
    o.maxIterations = last ? remaining : std::min(remaining, options.iterationsPerStage);
    o.relativeTolerance = last ? 1e-13 : 1e-3;  // earlier stages: move on once progress slows
    solver.setOptions(o);
    RelaxResult stageResult = solver.run((1 - options.margin) * options.maxStrain, progress);
    stageResult.iterations += r.iterations;
    stageResult.flipRejections += r.flipRejections;
    if (r.initialEnergy >= 0) stageResult.initialEnergy = r.initialEnergy;
    r = std::move(stageResult);
    const bool slow = r.stopReason == "stalled" || r.stopReason == "max_iterations";
    if (!slow || last || r.iterations >= options.maxIterations) break;
    problem.anchor = stage >= 2 ? 0.0 : problem.anchor * 0.1;
    lambda = std::max(options.minRegularization, lambda * 0.1);
  }
  state = solver.state();

  res.U = U;
  for (Eigen::Index v = 0; v < nv; ++v) {
    if (!isBoundary[v])
      for (int c = 0; c < 3; ++c) res.V(v, c) = state(3 * v + c);
    for (int c = 0; c < 2; ++c) res.U(v, c) = state(3 * nv + 2 * v + c);
  }
  res.iterations = r.iterations;
  res.iterations3d = r.iterations;
  res.initialEnergy = r.initialEnergy;
  res.energy = r.energy;
  res.flipRejections = r.flipRejections;
  res.stopReason = r.stopReason;
  const Eigen::VectorXd strains = edgeStrains(res.V, res.U, E);  // the project's definition
  res.initialMaxStrain = initialMaxStrain;
  res.maxStrain = strains.size() ? strains.maxCoeff() : 0;
  res.meanStrain = strains.size() ? strains.mean() : 0;
  res.converged = res.maxStrain <= options.maxStrain;
  return res;
}

}  // namespace flatfit
