#include "flatfit/principal_strain.h"

#include <Eigen/Geometry>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "flatfit/metrics.h"
#include "flatfit/triangle_map.h"
#include "flatfit/woven_strain.h"

namespace flatfit {
namespace {

// The residuals of triangle f and, where `grad`, their gradients with respect to its 15
// coordinates: r_k = s_k - clamp(s_k, lo, hi) of its principal stretches s_k (k = 0, 1) and,
// with woven limits, those of its warp, weft and shear over their limits (k = 2, 3, 4).
struct FaceResidual {
  static constexpr int kMax = 5;
  int count = 2;
  double r[kMax] = {0, 0, 0, 0, 0};
  Vector15d g[kMax];
};

// (x - clamp(x, -t b, t b)) / b, the excess of x over its band scaled by its bound b.
double bandExcess(double x, double bound, double target) {
  return (x - std::clamp(x, -target * bound, target * bound)) / bound;
}

FaceResidual faceResidual(const MatrixX3d& V, const MatrixX2d& U, const MatrixX3i& F, int f, double lo,
                          double hi, const WovenLimits& woven, double target, bool grad) {
  FaceResidual out;
  const TriangleMap m = triangleMap(V, U, F(f, 0), F(f, 1), F(f, 2));
  for (int k = 0; k < 2; ++k) {
    const double s = m.stretch(k);
    out.r[k] = s - std::clamp(s, lo, hi);
    out.g[k].setZero();
    if (grad && out.r[k] != 0 && s > 1e-12) out.g[k] = m.chain(m.dLambda(k) / (2 * s));  // d s = d lambda / 2 s
  }
  if (!woven.enabled()) return out;
  out.count = 5;
  const WovenValues w = wovenValues(m, woven.grainDegrees, grad);
  const std::array<double, 3> bound = wovenBounds(woven);
  for (int k = 0; k < 3; ++k) {
    out.g[2 + k].setZero();
    if (!w.valid || !(bound[k] > 0)) continue;
    out.r[2 + k] = bandExcess(w.x[k], bound[k], target);
    if (grad && out.r[2 + k] != 0) out.g[2 + k] = w.g[k] / bound[k];
  }
  return out;
}

class Projector {
 public:
  Projector(const MatrixX3d& V, const MatrixX2d& U, const MatrixX3i& F, const std::vector<char>& fixed,
            const PrincipalStrainOptions& o)
      : V_(V), U_(U), F_(F), o_(o) {
    const double band = o.target * o.maxStrain;
    lo_ = 1 - band;
    hi_ = 1 + band;
    accept_ = (1 - o.margin) * o.maxStrain;
    weight_.assign(F.rows(), 1.0);
    free3_.assign(V.rows(), -1);
    int n3 = 0;
    for (Eigen::Index v = 0; v < V.rows(); ++v)
      if (!fixed[v]) free3_[v] = 3 * n3++;
    base2_ = 3 * n3;
    numDofs_ = base2_ + 2 * static_cast<int>(U.rows());
    loop_ = buildTopology(static_cast<int>(V.rows()), F).boundaryLoop;
    for (const auto& e : o.heldEdges) {
      if (e[0] < 0 || e[1] < 0 || e[0] >= V.rows() || e[1] >= V.rows() || !fixed[e[0]] || !fixed[e[1]])
        throw std::invalid_argument("projectPrincipalStrain: a held edge must join two fixed vertices");
      heldLength_.push_back((V.row(e[0]) - V.row(e[1])).norm());
    }
    heldWeight_.assign(o.heldEdges.size(), 1.0);
    sign_.resize(F.rows());
    minArea_.resize(F.rows());
    for (int f = 0; f < F.rows(); ++f) {
      const double a = patternSignedArea(U, F, f);
      if (!(std::abs(a) > 0))
        throw std::invalid_argument("projectPrincipalStrain: pattern triangle " + std::to_string(f) +
                                    " has zero area");
      sign_[f] = a < 0 ? -1 : 1;
      minArea_[f] = 1e-3 * std::abs(a);
    }
  }

  PrincipalStrainResult run(const Progress& progress) {
    PrincipalStrainResult r;
    r.initialMaxStrain = maxStrain(V_, U_);
    double value = objective(V_, U_);
    r.stopReason = "iterations";
    for (int it = 0; it < o_.maxIterations; ++it) {
      if (maxStrain(V_, U_) <= accept_) {
        r.converged = true;
        r.stopReason = "within";
        break;
      }
      progress.report("principal_strain", static_cast<double>(it) / o_.maxIterations);
      // Triangles still past the limit weigh twice as much in the next step: where the residuals
      // of a tight limit conflict, the least-squares compromise moves off the hard bound.
      const Eigen::VectorXd strain = faceStrains(V_, U_);
      bool reweighted = false;
      for (int f = 0; f < F_.rows(); ++f)
        if (strain[f] > accept_ && weight_[f] < 1e6) weight_[f] *= 2, reweighted = true;
      for (std::size_t k = 0; k < heldWeight_.size(); ++k)
        if (heldScaled(U_, k) > accept_ && heldWeight_[k] < 1e6) heldWeight_[k] *= 2, reweighted = true;
      if (reweighted) value = objective(V_, U_);
      const double next = step(value);
      if (!(next < value)) {
        r.stopReason = "stalled";
        break;
      }
      value = next;
      ++r.iterations;
    }
    r.maxStrain = maxStrain(V_, U_);
    r.converged = r.maxStrain <= accept_;
    if (r.converged) r.stopReason = "within";
    r.V = V_;
    r.U = U_;
    return r;
  }

 private:
  // Per triangle: its principal strain, or with woven limits the larger of that and its woven
  // ratio times maxStrain (so that one threshold, accept_, serves both).
  Eigen::VectorXd faceStrains(const MatrixX3d& V, const MatrixX2d& U) const {
    Eigen::VectorXd s = trianglePrincipalStrains(V, U, F_);
    if (o_.woven.enabled())
      s = s.cwiseMax(o_.maxStrain * wovenRatios(wovenStrains(V, U, F_, o_.woven.grainDegrees), o_.woven));
    return s;
  }

  // Held edge k's strain |l_D / l_M - 1| in the triangles' scale (maxStrain at its bound).
  double heldScaled(const MatrixX2d& U, std::size_t k) const {
    const auto& e = o_.heldEdges[k];
    return std::abs((U.row(e[0]) - U.row(e[1])).norm() / heldLength_[k] - 1) * o_.maxStrain / o_.heldStrain;
  }

  double maxStrain(const MatrixX3d& V, const MatrixX2d& U) const {
    const Eigen::VectorXd s = faceStrains(V, U);
    double worst = s.size() ? s.maxCoeff() : 0;
    for (std::size_t k = 0; k < heldLength_.size(); ++k) worst = std::max(worst, heldScaled(U, k));
    return worst;
  }

  // Held edge k's residual and its gradient with respect to U of its first vertex (the second's
  // is the negative).
  std::pair<double, Eigen::Vector2d> heldResidual(const MatrixX2d& U, std::size_t k) const {
    const auto& e = o_.heldEdges[k];
    const Eigen::Vector2d d = U.row(e[0]) - U.row(e[1]);
    const double length = d.norm(), x = length / heldLength_[k] - 1, band = o_.target * o_.heldStrain;
    const double scale = o_.maxStrain / o_.heldStrain;
    const double r = (x - std::clamp(x, -band, band)) * scale;
    if (r == 0 || !(length > 0)) return {0.0, Eigen::Vector2d::Zero()};
    return {r, d * (scale / (length * heldLength_[k]))};
  }

  // Half the sum of squared residuals; +inf where a guard fails.
  double objective(const MatrixX3d& V, const MatrixX2d& U) const {
    double sum = 0;
    for (int f = 0; f < F_.rows(); ++f) {
      if (!(sign_[f] * patternSignedArea(U, F_, f) > minArea_[f])) return HUGE_VAL;
      const FaceResidual fr = faceResidual(V, U, F_, f, lo_, hi_, o_.woven, o_.target, false);
      double squares = 0;
      for (int k = 0; k < fr.count; ++k) squares += fr.r[k] * fr.r[k];
      sum += 0.5 * weight_[f] * squares;
    }
    for (std::size_t k = 0; k < heldLength_.size(); ++k) {
      const double r = heldResidual(U, k).first;
      sum += 0.5 * heldWeight_[k] * r * r;
    }
    return sum;
  }

  std::array<int, 15> faceDofs(int f) const {
    std::array<int, 15> d{};
    for (int k = 0; k < 3; ++k) {
      const int v = F_(f, k);
      for (int i = 0; i < 3; ++i) d[3 * k + i] = free3_[v] < 0 ? -1 : free3_[v] + i;
      for (int i = 0; i < 2; ++i) d[9 + 2 * k + i] = base2_ + 2 * v + i;
    }
    return d;
  }

  // One damped Gauss-Newton step with line search; returns the new objective (>= `before` when
  // no step was accepted, and then nothing moved).
  double step(double before) {
    Eigen::VectorXd g = Eigen::VectorXd::Zero(numDofs_);
    std::vector<Eigen::Triplet<double>> triplets;
    Eigen::VectorXd diag = Eigen::VectorXd::Zero(numDofs_);
    for (int f = 0; f < F_.rows(); ++f) {
      const FaceResidual fr = faceResidual(V_, U_, F_, f, lo_, hi_, o_.woven, o_.target, true);
      if (std::all_of(fr.r, fr.r + fr.count, [](double r) { return r == 0; })) continue;
      const auto dofs = faceDofs(f);
      for (int k = 0; k < fr.count; ++k) {
        if (fr.r[k] == 0) continue;
        for (int a = 0; a < 15; ++a) {
          if (dofs[a] < 0) continue;
          g[dofs[a]] += weight_[f] * fr.r[k] * fr.g[k][a];
          for (int b = 0; b < 15; ++b)
            if (dofs[b] >= 0 && dofs[b] <= dofs[a]) {
              const double h = weight_[f] * fr.g[k][a] * fr.g[k][b];
              if (dofs[a] == dofs[b]) diag[dofs[a]] += h;
              else triplets.emplace_back(dofs[a], dofs[b], h);
            }
        }
      }
    }
    for (std::size_t k = 0; k < heldLength_.size(); ++k) {
      const auto [r, grad] = heldResidual(U_, k);
      if (r == 0) continue;
      const auto& e = o_.heldEdges[k];
      const int dofs[4] = {base2_ + 2 * e[0], base2_ + 2 * e[0] + 1, base2_ + 2 * e[1], base2_ + 2 * e[1] + 1};
      const double gr[4] = {grad.x(), grad.y(), -grad.x(), -grad.y()};
      for (int a = 0; a < 4; ++a) {
        g[dofs[a]] += heldWeight_[k] * r * gr[a];
        for (int b = 0; b < 4; ++b)
          if (dofs[b] <= dofs[a]) {
            const double h = heldWeight_[k] * gr[a] * gr[b];
            if (dofs[a] == dofs[b]) diag[dofs[a]] += h;
            else triplets.emplace_back(dofs[a], dofs[b], h);
          }
      }
    }
    double meanDiag = 0;
    int active = 0;
    for (int i = 0; i < numDofs_; ++i)
      if (diag[i] > 0) meanDiag += diag[i], ++active;
    if (active == 0) return before;
    meanDiag /= active;
    const std::size_t offDiagonal = triplets.size();
    for (int attempt = 0; attempt < 6; ++attempt) {
      triplets.resize(offDiagonal);
      for (int i = 0; i < numDofs_; ++i) triplets.emplace_back(i, i, diag[i] * (1 + damping_) + 1e-6 * damping_ * meanDiag);
      Eigen::SparseMatrix<double> H(numDofs_, numDofs_);
      H.setFromTriplets(triplets.begin(), triplets.end());
      Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower> ldlt(H);
      if (ldlt.info() == Eigen::Success) {
        const Eigen::VectorXd dx = -ldlt.solve(g);
        const double value = lineSearch(dx, g.dot(dx), before);
        if (value < before) return value;
      }
      damping_ *= 10;
    }
    return before;
  }

  double lineSearch(const Eigen::VectorXd& dx, double slope, double before) {
    if (!(slope < 0)) return before;
    double alpha = 1;
    for (int k = 0; k < 30; ++k, alpha *= 0.5) {
      MatrixX3d V = V_;
      MatrixX2d U = U_;
      for (Eigen::Index v = 0; v < V.rows(); ++v) {
        if (free3_[v] >= 0)
          for (int i = 0; i < 3; ++i) V(v, i) += alpha * dx[free3_[v] + i];
        for (int i = 0; i < 2; ++i) U(v, i) += alpha * dx[base2_ + 2 * v + i];
      }
      const double value = objective(V, U);
      if (!(value < before + 1e-4 * alpha * slope) || !keepsFacing(V) || polygonSelfIntersects(U, loop_))
        continue;
      V_ = std::move(V);
      U_ = std::move(U);
      damping_ = alpha == 1 ? std::max(damping_ / 3, 1e-9) : std::min(damping_ * 3, 1e6);
      return value;
    }
    return before;
  }

  // No triangle of M turns over within the step.
  bool keepsFacing(const MatrixX3d& V) const {
    for (int f = 0; f < F_.rows(); ++f)
      if (!(triangleNormal(V, F_, f).dot(triangleNormal(V_, F_, f)) > 0)) return false;
    return true;
  }

  MatrixX3d V_;
  MatrixX2d U_;
  const MatrixX3i& F_;
  PrincipalStrainOptions o_;
  double lo_ = 0, hi_ = 0, accept_ = 0;
  std::vector<int> free3_;
  int base2_ = 0, numDofs_ = 0;
  std::vector<int> loop_;
  std::vector<int> sign_;
  std::vector<double> minArea_;
  std::vector<double> weight_;  // per triangle
  std::vector<double> heldLength_, heldWeight_;  // per held edge: its 3D length, its weight
  double damping_ = 1e-3;
};

}  // namespace

PrincipalStrainResult projectPrincipalStrain(const MatrixX3d& V, const MatrixX2d& U, const MatrixX3i& F,
                                             const std::vector<char>& fixed,
                                             const PrincipalStrainOptions& options,
                                             const Progress& progress) {
  if (U.rows() != V.rows() || static_cast<Eigen::Index>(fixed.size()) != V.rows())
    throw std::invalid_argument("projectPrincipalStrain: V, U and fixed need one row per vertex");
  if (!(options.maxStrain > 0) || !(options.margin > 0 && options.margin < 1))
    throw std::invalid_argument("projectPrincipalStrain: the strain limit must be > 0 and the margin in (0, 1)");
  Projector projector(V, U, F, fixed, options);
  return projector.run(progress);
}

}  // namespace flatfit
