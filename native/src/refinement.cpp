#include "flatfit/refinement.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <stdexcept>
#include <thread>

#include "flatfit/closest_point.h"

namespace flatfit {
namespace {

int threadCount(int requested, int work) {
  int t = requested > 0 ? requested : static_cast<int>(std::thread::hardware_concurrency());
  if (work < 20000) t = 1;
  return std::max(1, t);
}

// Runs fn(begin, end) over [0, n) in `threads` contiguous chunks.
template <class Fn>
void parallelFor(int n, int threads, const Fn& fn) {
  if (threads <= 1 || n < 2 * threads) {
    fn(0, n);
    return;
  }
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    const int b = static_cast<int>(static_cast<long long>(n) * t / threads);
    const int e = static_cast<int>(static_cast<long long>(n) * (t + 1) / threads);
    pool.emplace_back([&fn, b, e] { fn(b, e); });
  }
  for (auto& th : pool) th.join();
}

// Vertex -> neighbours CSR with the pattern length of each edge.
struct Neighbourhood {
  std::vector<int> start, neighbour;
  std::vector<double> rest;
};

Neighbourhood buildNeighbourhood(const PatternMesh& m) {
  const MatrixX2i edges = uniqueEdges(m.F);
  const int nv = static_cast<int>(m.V.rows());
  Neighbourhood n;
  n.start.assign(nv + 1, 0);
  for (int e = 0; e < edges.rows(); ++e) ++n.start[edges(e, 0) + 1], ++n.start[edges(e, 1) + 1];
  for (int v = 0; v < nv; ++v) n.start[v + 1] += n.start[v];
  n.neighbour.resize(n.start[nv]);
  n.rest.resize(n.start[nv]);
  std::vector<int> fill(n.start.begin(), n.start.end() - 1);
  for (int e = 0; e < edges.rows(); ++e) {
    const int a = edges(e, 0), b = edges(e, 1);
    const double l = (m.U.row(a) - m.U.row(b)).norm();
    n.neighbour[fill[a]] = b, n.rest[fill[a]++] = l;
    n.neighbour[fill[b]] = a, n.rest[fill[b]++] = l;
  }
  return n;
}

double strainOf(const MatrixX3d& V, const Neighbourhood& n, int v, int slot) {
  const double l3 = (V.row(v) - V.row(n.neighbour[slot])).norm();
  return std::abs(l3 / n.rest[slot] - 1);
}

}  // namespace

double patternMeshMaxStrain(const PatternMesh& m) {
  const MatrixX2i edges = uniqueEdges(m.F);
  double s = 0;
  for (int e = 0; e < edges.rows(); ++e) {
    const int a = edges(e, 0), b = edges(e, 1);
    s = std::max(s, std::abs((m.V.row(a) - m.V.row(b)).norm() / (m.U.row(a) - m.U.row(b)).norm() - 1));
  }
  return s;
}

PatternMesh splitPatternMesh(const PatternMesh& m) {
  const int nv = static_cast<int>(m.V.rows()), nf = static_cast<int>(m.F.rows());
  // Half-edges sorted by undirected key: pairs are interior edges, singles boundary edges.
  std::vector<std::pair<long long, int>> half(3 * static_cast<std::size_t>(nf));
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const long long a = m.F(f, k), b = m.F(f, (k + 1) % 3);
      half[3 * f + k] = {std::min(a, b) * nv + std::max(a, b), 3 * f + k};
    }
  std::sort(half.begin(), half.end());
  std::vector<int> mid(3 * static_cast<std::size_t>(nf), -1);  // midpoint of edge (k, k+1) of f
  std::vector<std::pair<int, int>> newEdges;
  for (std::size_t i = 0; i < half.size();) {
    std::size_t j = i + 1;
    while (j < half.size() && half[j].first == half[i].first) ++j;
    if (j - i == 2) {
      const int id = nv + static_cast<int>(newEdges.size());
      const int h = half[i].second;
      newEdges.emplace_back(m.F(h / 3, h % 3), m.F(h / 3, (h % 3 + 1) % 3));
      mid[half[i].second] = mid[half[i + 1].second] = id;
    }
    i = j;
  }
  PatternMesh r;
  const int n = nv + static_cast<int>(newEdges.size());
  r.V.resize(n, 3);
  r.U.resize(n, 2);
  r.V.topRows(nv) = m.V;
  r.U.topRows(nv) = m.U;
  r.fixed = m.fixed;
  r.fixed.resize(n, 0);
  for (std::size_t e = 0; e < newEdges.size(); ++e) {
    const int a = newEdges[e].first, b = newEdges[e].second, id = nv + static_cast<int>(e);
    r.V.row(id) = 0.5 * (m.V.row(a) + m.V.row(b));
    r.U.row(id) = 0.5 * (m.U.row(a) + m.U.row(b));
  }
  auto strain = [&](int a, int b) {
    return std::abs((r.V.row(a) - r.V.row(b)).norm() / (r.U.row(a) - r.U.row(b)).norm() - 1);
  };
  std::vector<Eigen::Vector3i> faces;
  faces.reserve(4 * static_cast<std::size_t>(nf));
  for (int f = 0; f < nf; ++f) {
    int count = 0;
    for (int k = 0; k < 3; ++k) count += mid[3 * f + k] >= 0;
    if (count == 0) {
      faces.emplace_back(m.F(f, 0), m.F(f, 1), m.F(f, 2));
      continue;
    }
    // Rotate so that: count 3 any; count 2 -> edge 0 unsplit; count 1 -> edge 1 split.
    int rot = 0;
    for (int k = 0; k < 3; ++k) {
      const bool s0 = mid[3 * f + k] >= 0, s1 = mid[3 * f + (k + 1) % 3] >= 0;
      if ((count == 2 && !s0) || (count == 1 && s1) || count == 3) {
        rot = k;
        break;
      }
    }
    const int a = m.F(f, rot), b = m.F(f, (rot + 1) % 3), c = m.F(f, (rot + 2) % 3);
    const int m0 = mid[3 * f + rot], m1 = mid[3 * f + (rot + 1) % 3], m2 = mid[3 * f + (rot + 2) % 3];
    if (count == 3) {
      faces.emplace_back(a, m0, m2);
      faces.emplace_back(m0, b, m1);
      faces.emplace_back(m2, m1, c);
      faces.emplace_back(m0, m1, m2);
    } else if (count == 2) {
      faces.emplace_back(m2, m1, c);
      if (strain(a, m1) <= strain(b, m2)) {
        faces.emplace_back(a, b, m1);
        faces.emplace_back(a, m1, m2);
      } else {
        faces.emplace_back(a, b, m2);
        faces.emplace_back(b, m1, m2);
      }
    } else {
      faces.emplace_back(a, b, m1);
      faces.emplace_back(a, m1, c);
    }
  }
  r.F.resize(static_cast<int>(faces.size()), 3);
  for (std::size_t i = 0; i < faces.size(); ++i) r.F.row(static_cast<int>(i)) = faces[i].transpose();
  return r;
}

SpringRelaxResult relaxSprings(PatternMesh& m, const SpringRelaxOptions& o, const Progress& progress) {
  const int nv = static_cast<int>(m.V.rows());
  const Neighbourhood nb = buildNeighbourhood(m);
  const int threads = threadCount(o.threads, nv);
  const double target = (1 - o.margin) * o.maxStrain, t = o.band * o.maxStrain;
  MatrixX3d next = m.V;
  std::vector<double> chunkMax(std::max(threads, 1));

  auto maxStrain = [&](const MatrixX3d& X) {
    std::vector<double> best(threads, 0.0);
    std::atomic<int> chunk{0};
    parallelFor(nv, threads, [&](int b, int e) {
      const int id = chunk++;
      double s = 0;
      for (int v = b; v < e; ++v)
        for (int k = nb.start[v]; k < nb.start[v + 1]; ++k)
          if (nb.neighbour[k] > v) s = std::max(s, strainOf(X, nb, v, k));
      best[id] = s;
    });
    return *std::max_element(best.begin(), best.end());
  };

  SpringRelaxResult r;
  r.initialMaxStrain = r.maxStrain = maxStrain(m.V);
  r.converged = r.maxStrain <= target;
  for (int it = 0; it < o.maxIterations && !r.converged; ++it) {
    if (it % 16 == 0) progress.report("relax_springs", static_cast<double>(it) / o.maxIterations);
    parallelFor(nv, threads, [&](int b, int e) {
      for (int v = b; v < e; ++v) {
        if (m.fixed[v]) continue;
        Eigen::Vector3d acc = Eigen::Vector3d::Zero();
        int count = 0;
        const Eigen::Vector3d x = m.V.row(v).transpose();
        for (int k = nb.start[v]; k < nb.start[v + 1]; ++k) {
          const int w = nb.neighbour[k];
          const Eigen::Vector3d d = m.V.row(w).transpose() - x;
          const double len = d.norm(), l = nb.rest[k];
          const double goal = std::clamp(len, (1 - t) * l, (1 + t) * l);
          if (goal == len || len == 0) continue;
          acc += (m.fixed[w] ? 1.0 : 0.5) * (len - goal) / len * d;
          ++count;
        }
        const Eigen::Vector3d y = count ? Eigen::Vector3d(x + acc / count) : x;
        next.row(v) = y.transpose();
      }
    });
    m.V.swap(next);
    r.iterations = it + 1;
    r.maxStrain = maxStrain(m.V);
    r.converged = r.maxStrain <= target;
  }
  return r;
}

RefinementLevelResult refineLevel(PatternMesh& m, const ClosestPointQuery& onP, int level,
                                  const RefinementOptions& o, const Progress& progress) {
  RefinementLevelResult r;
  r.level = level;
  m = splitPatternMesh(m);
  const int nv = static_cast<int>(m.V.rows());
  r.vertices = nv;
  r.faces = static_cast<int>(m.F.rows());
  const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::thread::hardware_concurrency());
  SpringRelaxOptions ro = o.relax;
  if (ro.threads == 0) ro.threads = threads;
  // The split can put a quad diagonal slightly past the limit: relax the split state first.
  SpringRelaxResult rr = relaxSprings(m, ro, progress);
  r.relaxIterations += rr.iterations;
  const double limit = ro.maxStrain;
  const double w = o.fitWeight * std::exp(-static_cast<double>(level));

  for (int round = 0; round < o.rounds; ++round) {
    progress.report("refine", static_cast<double>(round) / o.rounds);
    const MatrixX3d saved = m.V;
    const Neighbourhood nb = buildNeighbourhood(m);
    const std::vector<ClosestPoint> cp = onP.queryAll(m.V, threads);
    MatrixX3d h(nv, 3);
    double sum = 0;
    for (int v = 0; v < nv; ++v) {
      if (m.fixed[v]) h.row(v).setZero();
      else h.row(v) = cp[v].point.transpose() - m.V.row(v);
      sum += cp[v].distance;
    }
    r.meanDistance = sum / nv;
    // Eq. 7: h_i <- mean of the neighbours' h, a few times (boundary h stays 0).
    MatrixX3d g(nv, 3);
    for (int pass = 0; pass < o.filterIterations; ++pass) {
      for (int v = 0; v < nv; ++v) {
        if (m.fixed[v]) {
          g.row(v).setZero();
          continue;
        }
        Eigen::RowVector3d s = Eigen::RowVector3d::Zero();
        for (int k = nb.start[v]; k < nb.start[v + 1]; ++k) s += h.row(nb.neighbour[k]);
        g.row(v) = s / (nb.start[v + 1] - nb.start[v]);
      }
      h.swap(g);
    }
    // Eq. 8, fitting part clamped to |h|.
    MatrixX3d moved = m.V;
    for (int v = 0; v < nv; ++v) {
      if (m.fixed[v]) continue;
      const int deg = nb.start[v + 1] - nb.start[v];
      Eigen::RowVector3d umbrella = Eigen::RowVector3d::Zero();
      double lengths = 0;
      for (int k = nb.start[v]; k < nb.start[v + 1]; ++k) {
        const Eigen::RowVector3d d = m.V.row(nb.neighbour[k]) - m.V.row(v);
        umbrella += d;
        lengths += d.norm();
      }
      const double hn = h.row(v).norm();
      const double step = std::min(w * lengths / deg, hn);
      if (hn > 0) moved.row(v) += step * h.row(v) / hn;
      moved.row(v) += w * umbrella / deg;
    }
    m.V = moved;
    rr = relaxSprings(m, ro, progress);
    r.relaxIterations += rr.iterations;
    // Safeguard: send the endpoints of violating edges (and a growing ring) back.
    for (int attempt = 0; !rr.converged && attempt <= o.maxReverts; ++attempt) {
      std::vector<char> back(nv, 0);
      for (int v = 0; v < nv; ++v)
        for (int k = nb.start[v]; k < nb.start[v + 1]; ++k)
          if (strainOf(m.V, nb, v, k) > (1 - ro.margin) * limit) back[v] = back[nb.neighbour[k]] = 1;
      for (int ring = 0; ring < attempt; ++ring) {
        std::vector<char> grown = back;
        for (int v = 0; v < nv; ++v)
          if (back[v])
            for (int k = nb.start[v]; k < nb.start[v + 1]; ++k) grown[nb.neighbour[k]] = 1;
        back.swap(grown);
      }
      if (attempt == o.maxReverts) back.assign(nv, 1);
      for (int v = 0; v < nv; ++v)
        if (back[v] && !m.fixed[v]) m.V.row(v) = saved.row(v), ++r.revertedVertices;
      rr = relaxSprings(m, ro, progress);
      r.relaxIterations += rr.iterations;
    }
  }
  r.maxStrain = patternMeshMaxStrain(m);
  r.converged = r.maxStrain <= limit;
  return r;
}

}  // namespace flatfit
