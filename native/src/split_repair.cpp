#include "flatfit/split_repair.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "flatfit/refinement.h"

namespace flatfit {
namespace {

constexpr double kNoCap = std::numeric_limits<double>::infinity();

class Repair {
 public:
  Repair(PatternMesh& m, const SplitRepairOptions& o) : m_(m), o_(o) {
    const int nv = static_cast<int>(m.V.rows()), nf = static_cast<int>(m.F.rows());
    faceStart_.assign(nv + 1, 0);
    for (int f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) ++faceStart_[m.F(f, k) + 1];
    for (int v = 0; v < nv; ++v) faceStart_[v + 1] += faceStart_[v];
    faceOf_.resize(faceStart_[nv]);
    std::vector<int> fill(faceStart_.begin(), faceStart_.end() - 1);
    for (int f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) faceOf_[fill[m.F(f, k)]++] = f;
    slot_.assign(nv, -1);
  }

  // Endpoints of the edges above target, and the max strain over all edges.
  std::vector<int> overTarget(double* maxStrain) const {
    std::vector<int> out;
    *maxStrain = 0;
    for (int f = 0; f < m_.F.rows(); ++f)
      for (int k = 0; k < 3; ++k) {
        const int a = m_.F(f, k), b = m_.F(f, (k + 1) % 3);
        const double s = std::abs(strain(a, b));
        *maxStrain = std::max(*maxStrain, s);
        if (s <= o_.target) continue;
        out.push_back(a);
        out.push_back(b);
      }
    sortUnique(out);
    return out;
  }

  // `seeds` and their neighbours, `rings` times, split into connected groups.
  std::vector<std::vector<int>> regions(std::vector<int> seeds, int rings) const {
    for (int ring = 0; ring < rings; ++ring) {
      std::vector<int> grown = seeds;
      for (int x : seeds)
        for (int k : neighbours(x)) grown.push_back(k);
      sortUnique(grown);
      seeds.swap(grown);
    }
    std::vector<char> in(m_.V.rows(), 0), seen(m_.V.rows(), 0);
    for (int x : seeds) in[x] = 1;
    std::vector<std::vector<int>> out;
    for (int s : seeds) {
      if (seen[s]) continue;
      std::vector<int> group{s};
      seen[s] = 1;
      for (std::size_t i = 0; i < group.size(); ++i)
        for (int k : neighbours(group[i]))
          if (in[k] && !seen[k]) seen[k] = 1, group.push_back(k);
      std::sort(group.begin(), group.end());
      out.push_back(std::move(group));
    }
    return out;
  }

  // Damped Gauss-Newton on the region's (v, u) (see the header); returns whether the region's
  // max strain went down (else nothing moved).
  bool solve(const std::vector<int>& region) {
    const int n = static_cast<int>(region.size());
    for (int i = 0; i < n; ++i) slot_[region[i]] = i;
    std::vector<char> movesIn3D(n);
    for (int i = 0; i < n; ++i) movesIn3D[i] = !m_.fixed[region[i]];
    // The region's faces (each once) and edges (a < b or b outside the region).
    std::vector<int> faces;
    std::vector<std::pair<int, int>> edges;
    for (int x : region)
      for (int i = faceStart_[x]; i < faceStart_[x + 1]; ++i) faces.push_back(faceOf_[i]);
    sortUnique(faces);
    for (int f : faces)
      for (int k = 0; k < 3; ++k) {
        int a = m_.F(f, k), b = m_.F(f, (k + 1) % 3);
        if (slot_[a] < 0) std::swap(a, b);
        if (slot_[a] < 0) continue;
        if (slot_[b] >= 0 && b < a) std::swap(a, b);
        edges.emplace_back(a, b);
      }
    sortUnique(edges);
    std::vector<double> area0;
    for (int f : faces) area0.push_back(signedArea(f));
    // An edge between two fixed vertices (rigid in M, left alone by the relaxation) may not end
    // above the target unless it started there, and then not above its start.
    std::vector<double> cap;
    for (const auto& [a, b] : edges)
      cap.push_back(m_.fixed[a] && m_.fixed[b] ? std::max(o_.target, std::abs(strain(a, b)))
                                               : kNoCap);
    auto admissible = [&]() {
      for (std::size_t i = 0; i < faces.size(); ++i)
        if (!(signedArea(faces[i]) / area0[i] > 1e-3)) return false;
      for (std::size_t i = 0; i < edges.size(); ++i)
        if (!(std::abs(strain(edges[i].first, edges[i].second)) <= cap[i])) return false;
      return true;
    };
    const MatrixX3d v0 = gather3(region);
    const MatrixX2d u0 = gather2(region);
    double meanLength = 0;
    for (const auto& [a, b] : edges) meanLength += (m_.U.row(a) - m_.U.row(b)).norm();
    const double stay = o_.stay / std::pow(meanLength / edges.size(), 2);
    auto energy = [&]() {
      double e = 0;
      for (int i = 0; i < n; ++i)
        e += stay * ((m_.V.row(region[i]) - v0.row(i)).squaredNorm() +
                     (m_.U.row(region[i]) - u0.row(i)).squaredNorm());
      for (const auto& [a, b] : edges) {
        const double sigma = strain(a, b), excess = std::abs(sigma) - o_.goal;
        e += o_.spring * sigma * sigma;
        if (excess > 0) e += excess * excess;
      }
      return e;
    };
    auto worst = [&]() {
      double w = 0;
      for (const auto& [a, b] : edges) w = std::max(w, std::abs(strain(a, b)));
      return w;
    };
    const int unknowns = 5 * n;
    const double worst0 = worst();
    double e = energy(), damping = 1e-3;
    for (int step = 0; step < o_.steps && worst() > o_.goal; ++step) {
      // Gauss-Newton on the residuals stay^1/2 (y - y0), hinge(sigma) and spring^1/2 sigma.
      Eigen::MatrixXd H = Eigen::MatrixXd::Zero(unknowns, unknowns);
      Eigen::VectorXd g = Eigen::VectorXd::Zero(unknowns);
      for (int i = 0; i < n; ++i) {
        g.segment<3>(5 * i) += stay * (m_.V.row(region[i]) - v0.row(i)).transpose();
        g.segment<2>(5 * i + 3) += stay * (m_.U.row(region[i]) - u0.row(i)).transpose();
        H.block<5, 5>(5 * i, 5 * i).diagonal().array() += stay;
      }
      for (const auto& [a, b] : edges) {
        const Eigen::Vector3d d3 = m_.V.row(a) - m_.V.row(b);
        const Eigen::Vector2d d2 = m_.U.row(a) - m_.U.row(b);
        const double l3 = d3.norm(), l2 = d2.norm(), sigma = l3 / l2 - 1;
        const double excess = std::abs(sigma) - o_.goal;
        const double hinge = excess <= 0 ? 0 : sigma > 0 ? excess : -excess;
        const double r = hinge + o_.spring * sigma, weight = (excess > 0 ? 1 : 0) + o_.spring;
        // d sigma / d(v_a, u_a); (v_b, u_b) get the negatives.
        Eigen::Matrix<double, 5, 1> j;
        j << d3 / (l3 * l2), -(l3 / (l2 * l2 * l2)) * d2;
        // Where the edge is stretched, r times the 3D length's curvature (positive semi-definite):
        // without it a move across the edge looks free to the model, and full steps overshot.
        const Eigen::Matrix3d bend =
            r > 0 ? Eigen::Matrix3d(r / (l3 * l2) *
                                    (Eigen::Matrix3d::Identity() - d3 * d3.transpose() / (l3 * l3)))
                  : Eigen::Matrix3d::Zero();
        const int index[2] = {slot_[a], slot_[b]};
        const double sign[2] = {1, -1};
        for (int p = 0; p < 2; ++p) {
          if (index[p] < 0) continue;
          const Eigen::Matrix<double, 5, 1> jp = sign[p] * masked(j, movesIn3D[index[p]]);
          g.segment<5>(5 * index[p]) += r * jp;
          for (int q = 0; q < 2; ++q) {
            if (index[q] < 0) continue;
            const Eigen::Matrix<double, 5, 1> jq = sign[q] * masked(j, movesIn3D[index[q]]);
            H.block<5, 5>(5 * index[p], 5 * index[q]) += weight * jp * jq.transpose();
            if (movesIn3D[index[p]] && movesIn3D[index[q]])
              H.block<3, 3>(5 * index[p], 5 * index[q]) += sign[p] * sign[q] * bend;
          }
        }
      }
      const Eigen::VectorXd diagonal = H.diagonal();
      const double meanDiagonal = diagonal.sum() / unknowns;
      const MatrixX3d v = gather3(region);
      const MatrixX2d u = gather2(region);
      // Levenberg-Marquardt: more damping (shorter, more gradient-like steps) until one lowers E.
      bool accepted = false;
      for (int attempt = 0; attempt < 6 && !accepted; ++attempt, damping *= 10) {
        for (int i = 0; i < unknowns; ++i)
          H(i, i) = diagonal[i] + (movesIn3D[i / 5] || i % 5 >= 3 ? damping * meanDiagonal : 1);
        const Eigen::VectorXd dy = -H.ldlt().solve(g);
        for (double alpha = 1; alpha > 0.1 && !accepted; alpha *= 0.5) {
          for (int i = 0; i < n; ++i) {
            m_.V.row(region[i]) = v.row(i) + alpha * dy.segment<3>(5 * i).transpose();
            m_.U.row(region[i]) = u.row(i) + alpha * dy.segment<2>(5 * i + 3).transpose();
          }
          const double trial = admissible() ? energy() : kNoCap;
          if (trial < e) e = trial, accepted = true;
        }
      }
      if (!accepted) {
        scatter(region, v, u);
        break;
      }
      damping = std::max(damping / 100, 1e-6);  // the loop multiplied it once more
    }
    const bool improved = worst() < worst0;
    if (!improved) scatter(region, v0, u0);
    for (int x : region) slot_[x] = -1;
    return improved;
  }

 private:
  double strain(int a, int b) const {
    return (m_.V.row(a) - m_.V.row(b)).norm() / (m_.U.row(a) - m_.U.row(b)).norm() - 1;
  }

  double signedArea(int f) const {
    const Eigen::Vector2d a = m_.U.row(m_.F(f, 0)), b = m_.U.row(m_.F(f, 1)),
                          c = m_.U.row(m_.F(f, 2));
    return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
  }

  // Neighbours of x (from its faces), each once.
  std::vector<int> neighbours(int x) const {
    std::vector<int> n;
    for (int i = faceStart_[x]; i < faceStart_[x + 1]; ++i)
      for (int k = 0; k < 3; ++k)
        if (m_.F(faceOf_[i], k) != x) n.push_back(m_.F(faceOf_[i], k));
    sortUnique(n);
    return n;
  }

  // v's derivatives dropped for a fixed vertex (it keeps its place in M, moving in D only).
  static Eigen::Matrix<double, 5, 1> masked(Eigen::Matrix<double, 5, 1> j, bool movesIn3D) {
    if (!movesIn3D) j.head<3>().setZero();
    return j;
  }

  MatrixX3d gather3(const std::vector<int>& region) const {
    MatrixX3d out(region.size(), 3);
    for (std::size_t i = 0; i < region.size(); ++i) out.row(i) = m_.V.row(region[i]);
    return out;
  }
  MatrixX2d gather2(const std::vector<int>& region) const {
    MatrixX2d out(region.size(), 2);
    for (std::size_t i = 0; i < region.size(); ++i) out.row(i) = m_.U.row(region[i]);
    return out;
  }
  void scatter(const std::vector<int>& region, const MatrixX3d& v, const MatrixX2d& u) {
    for (std::size_t i = 0; i < region.size(); ++i)
      m_.V.row(region[i]) = v.row(i), m_.U.row(region[i]) = u.row(i);
  }

  template <class T>
  static void sortUnique(std::vector<T>& x) {
    std::sort(x.begin(), x.end());
    x.erase(std::unique(x.begin(), x.end()), x.end());
  }

  PatternMesh& m_;
  SplitRepairOptions o_;
  std::vector<int> faceStart_, faceOf_;
  std::vector<int> slot_;  // vertex -> index in the region being solved, -1 outside
};

}  // namespace

SplitRepairResult repairSplitStrain(PatternMesh& m, const SplitRepairOptions& options) {
  SplitRepairResult r;
  Repair repair(m, options);
  std::vector<int> todo = repair.overTarget(&r.maxBefore);
  r.maxAfter = r.maxBefore;
  for (int sweep = 0; sweep < options.sweeps && !todo.empty(); ++sweep) {
    int lowered = 0;
    for (const std::vector<int>& region : repair.regions(todo, sweep + 1))
      if (static_cast<int>(region.size()) <= options.maxRegion) lowered += repair.solve(region);
    if (lowered == 0) break;  // a wider ring would not do better than this one did
    r.regions += lowered;
    todo = repair.overTarget(&r.maxAfter);
  }
  return r;
}

}  // namespace flatfit
