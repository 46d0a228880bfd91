#include "flatfit/boundary_contact.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace flatfit {
namespace {
constexpr double kDhatOverSegment = 0.1;
}  // namespace

BoundaryContact::BoundaryContact(std::vector<int> loop, const MatrixX2d& U0, double kappa)
    : loop_(std::move(loop)), kappa_(kappa) {
  const int n = static_cast<int>(loop_.size());
  for (int i = 0; i < n; ++i) dhat_ += (U0.row(loop_[(i + 1) % n]) - U0.row(loop_[i])).norm();
  dhat_ *= kDhatOverSegment / std::max(n, 1);
  nearAtStart_.resize(n);
  for (const Pair& p : closePairs(U0)) nearAtStart_[p.vertex].emplace_back(p.segment, 0.5 * p.d);
}

double BoundaryContact::pairDhat(int vertex, int segment) const {
  for (const auto& [s, dhat] : nearAtStart_[vertex])
    if (s == segment) return dhat;
  return dhat_;
}

std::vector<BoundaryContact::Pair> BoundaryContact::closePairs(const MatrixX2d& U) const {
  std::vector<Pair> pairs;
  const int n = static_cast<int>(loop_.size());
  if (n < 3 || !(dhat_ > 0)) return pairs;
  const auto cellOf = [&](double x) { return static_cast<long long>(std::floor(x / dhat_)); };
  const auto key = [](long long x, long long y) { return x * 73856093LL ^ y * 19349663LL; };
  // Each segment goes into every cell its box, grown by dhat, touches; each vertex looks in its
  // own cell only, so every pair within dhat is seen exactly once.
  std::unordered_map<long long, std::vector<int>> grid;
  for (int s = 0; s < n; ++s) {
    const Eigen::Vector2d a = U.row(loop_[s]), b = U.row(loop_[(s + 1) % n]);
    const Eigen::Vector2d lo = a.cwiseMin(b).array() - dhat_, hi = a.cwiseMax(b).array() + dhat_;
    for (long long y = cellOf(lo.y()); y <= cellOf(hi.y()); ++y)
      for (long long x = cellOf(lo.x()); x <= cellOf(hi.x()); ++x) grid[key(x, y)].push_back(s);
  }
  for (int v = 0; v < n; ++v) {
    const Eigen::Vector2d p = U.row(loop_[v]);
    const auto it = grid.find(key(cellOf(p.x()), cellOf(p.y())));
    if (it == grid.end()) continue;
    for (int s : it->second) {
      if (s == v || (s + 1) % n == v) continue;  // incident
      const Eigen::Vector2d a = U.row(loop_[s]), b = U.row(loop_[(s + 1) % n]);
      const Eigen::Vector2d ab = b - a;
      const double len2 = ab.squaredNorm();
      const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
      const double d = (p - (a + t * ab)).norm();
      const double dhat = pairDhat(v, s);
      if (d < dhat) pairs.push_back({v, s, d, t, dhat});
    }
  }
  return pairs;
}

double BoundaryContact::value(const MatrixX2d& U) const {
  double e = 0;
  for (const Pair& p : closePairs(U)) {
    if (!(p.d > 0)) return std::numeric_limits<double>::infinity();
    const double r = p.d / p.dhat;
    e -= kappa_ * (r - 1) * (r - 1) * std::log(r);
  }
  return e;
}

void BoundaryContact::addDerivatives(const MatrixX2d& U, Eigen::VectorXd& g, int offset,
                                     std::vector<Eigen::Matrix2d>& block) const {
  const int n = static_cast<int>(loop_.size());
  for (const Pair& p : closePairs(U)) {
    if (!(p.d > 0)) continue;
    const double r = p.d / p.dhat, lr = std::log(r);
    // db/dd and d2b/dd2 of -kappa (r - 1)^2 log r, r = d / dhat.
    const double d1 = -kappa_ * (2 * (r - 1) * lr + (r - 1) * (r - 1) / r) / p.dhat;
    const double d2 = -kappa_ * (2 * lr + 4 * (r - 1) / r - (r - 1) * (r - 1) / (r * r)) / (p.dhat * p.dhat);
    const int v = loop_[p.vertex], a = loop_[p.segment], b = loop_[(p.segment + 1) % n];
    const Eigen::Vector2d q = (1 - p.t) * U.row(a).transpose() + p.t * U.row(b).transpose();
    const Eigen::Vector2d dir = (U.row(v).transpose() - q) / p.d;  // grad of d at the vertex
    const Eigen::Matrix2d nn = std::max(d2, 0.0) * dir * dir.transpose();
    const int corner[3] = {v, a, b};
    const double weight[3] = {1, -(1 - p.t), -p.t};  // grad d = weight * dir at each corner
    for (int k = 0; k < 3; ++k) {
      g.segment<2>(offset + 2 * corner[k]) += d1 * weight[k] * dir;
      block[corner[k]] += weight[k] * weight[k] * nn;
    }
  }
}

}  // namespace flatfit
