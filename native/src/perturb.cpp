#include "flatfit/perturb.h"

#include <Eigen/SparseCholesky>
#include <cmath>
#include <limits>
#include <memory>
#include <queue>
#include <random>
#include <stdexcept>

namespace flatfit {
namespace {

// Graph distances from `sources` along P's edges (multi-source Dijkstra), updating `dist` in place.
void relaxDistances(const Patch& P, const std::vector<int>& sources, std::vector<double>& dist) {
  const Topology& t = P.topology;
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  for (int s : sources) {
    dist[s] = 0;
    queue.emplace(0.0, s);
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > dist[v]) continue;
    for (int k = t.adjacencyStart[v]; k < t.adjacencyStart[v + 1]; ++k) {
      const int w = t.adjacency[k];
      const double nd = d + (P.V.row(v) - P.V.row(w)).norm();
      if (nd < dist[w]) {
        dist[w] = nd;
        queue.emplace(nd, w);
      }
    }
  }
}

int farthestInterior(const Patch& P, const std::vector<double>& dist) {
  int best = -1;
  for (int v : P.topology.interiorVertices)
    if (best < 0 || dist[v] > dist[best]) best = v;
  return best;
}

}  // namespace

std::vector<int> farthestPointAnchors(const Patch& P, int count) {
  const auto& interior = P.topology.interiorVertices;
  count = std::min<int>(count, static_cast<int>(interior.size()));
  std::vector<int> anchors;
  if (count <= 0) return anchors;
  // Distances to the boundary first, so the first anchor is the most interior vertex and later
  // ones stay away from the (fixed) boundary as well as from each other.
  std::vector<double> dist(P.numVertices(), std::numeric_limits<double>::infinity());
  relaxDistances(P, P.topology.boundaryLoop, dist);
  while (static_cast<int>(anchors.size()) < count) {
    const int next = farthestInterior(P, dist);
    anchors.push_back(next);
    relaxDistances(P, {next}, dist);
  }
  return anchors;
}

struct ShapePerturbation::Impl {
  const Patch* P = nullptr;
  PerturbOptions options;
  std::vector<int> anchors;
  std::vector<int> column;  // vertex -> unknown index, -1 on the boundary
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>> solver;
};

ShapePerturbation::ShapePerturbation(const Patch& P, const PerturbOptions& options)
    : impl_(std::make_unique<Impl>()) {
  const auto& interior = P.topology.interiorVertices;
  if (interior.empty())
    throw std::invalid_argument("shape perturbation needs a patch with interior vertices");
  Impl& d = *impl_;
  d.P = &P;
  d.options = options;
  const int count = options.anchors > 0
                        ? options.anchors
                        : std::max(4, static_cast<int>(std::lround(std::sqrt(double(interior.size())))));
  d.anchors = farthestPointAnchors(P, count);

  const int n = static_cast<int>(interior.size());
  d.column.assign(P.numVertices(), -1);
  for (int i = 0; i < n; ++i) d.column[interior[i]] = i;

  // Rows of the uniform Laplacian over all vertices (boundary rows too: they tie the interior
  // to the fixed boundary), restricted to the interior unknowns; then L^T L + w^2 S^T S.
  const Topology& t = P.topology;
  std::vector<Eigen::Triplet<double>> trip;
  for (int v = 0; v < P.numVertices(); ++v) {
    const int deg = t.adjacencyStart[v + 1] - t.adjacencyStart[v];
    if (d.column[v] >= 0) trip.emplace_back(v, d.column[v], 1.0);
    for (int k = t.adjacencyStart[v]; k < t.adjacencyStart[v + 1]; ++k)
      if (d.column[t.adjacency[k]] >= 0) trip.emplace_back(v, d.column[t.adjacency[k]], -1.0 / deg);
  }
  Eigen::SparseMatrix<double> L(P.numVertices(), n);
  L.setFromTriplets(trip.begin(), trip.end());
  Eigen::SparseMatrix<double> A = L.transpose() * L;
  const double w2 = options.anchorWeight * options.anchorWeight;
  for (int a : d.anchors) A.coeffRef(d.column[a], d.column[a]) += w2;
  d.solver.compute(A);
  if (d.solver.info() != Eigen::Success)
    throw std::runtime_error("shape perturbation: the least-squares mesh system is singular");
}

ShapePerturbation::~ShapePerturbation() = default;

const std::vector<int>& ShapePerturbation::anchors() const { return impl_->anchors; }

MatrixX3d ShapePerturbation::copy(int k) const {
  const Impl& d = *impl_;
  const Patch& P = *d.P;
  MatrixX3d V = P.V;
  if (k <= 0) return V;
  // Copy k draws from its own generator, so copies do not depend on each other.
  std::mt19937_64 rng(d.options.seed * 0x9E3779B97F4A7C15ull + static_cast<std::uint64_t>(k));
  const double maxLength = d.options.magnitude * P.diagonal();
  const int n = static_cast<int>(P.topology.interiorVertices.size());
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n, 3);
  const double w2 = d.options.anchorWeight * d.options.anchorWeight;
  auto uniform = [&rng] { return std::ldexp(static_cast<double>(rng() >> 11), -53); };  // [0, 1)
  for (int a : d.anchors) {
    // Uniform direction on the sphere, uniform length in [0, maxLength).
    const double z = 2 * uniform() - 1, phi = 2 * M_PI * uniform(), s = std::sqrt(1 - z * z);
    const Eigen::RowVector3d dir(s * std::cos(phi), s * std::sin(phi), z);
    rhs.row(d.column[a]) = w2 * maxLength * uniform() * dir;
  }
  const Eigen::MatrixXd disp = d.solver.solve(rhs);
  for (int i = 0; i < n; ++i) V.row(P.topology.interiorVertices[i]) += disp.row(i);
  return V;
}

}  // namespace flatfit
