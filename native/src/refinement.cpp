#include "flatfit/refinement.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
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

// Place in D a new boundary vertex Q (P's boundary vertex) on boundary edge ab of face f: both
// halves at the strain of ab (lengths scaled by rho = |u_a u_b| / |v_a v_b|), on the side of
// the chord where Q lies in 3D relative to f's third vertex c. False (edge left unsplit) when
// that place would leave one of the three children of f at the edge with less than a fifth of
// its area in D (Q bulging in by about half the face or more) or lies over the ends of ab.
bool placeBoundaryMidpoint(const PatternMesh& m, int f, int a, int b, const Eigen::Vector3d& Q, Eigen::Vector2d* u) {
  int c = -1;
  for (int k = 0; k < 3; ++k)
    if (m.F(f, k) != a && m.F(f, k) != b) c = m.F(f, k);
  const Eigen::Vector3d A = m.V.row(a), B = m.V.row(b), C = m.V.row(c);
  const Eigen::Vector3d axis = (B - A).normalized();
  const Eigen::Vector3d inward = (C - A) - (C - A).dot(axis) * axis;
  const bool inside = (Q - A).dot(inward) > 0;
  const Eigen::Vector2d ua = m.U.row(a), ub = m.U.row(b), uc = m.U.row(c);
  const double d = (ub - ua).norm(), rho = d / (B - A).norm();
  const double r1 = rho * (Q - A).norm(), r2 = rho * (Q - B).norm();
  const Eigen::Vector2d dir = (ub - ua) / d;
  Eigen::Vector2d side(-dir.y(), dir.x());
  if (side.dot(uc - ua) < 0) side = -side;
  const double along = (d * d + r1 * r1 - r2 * r2) / (2 * d);
  const double height = std::sqrt(std::max(r1 * r1 - along * along, 0.0));
  *u = ua + along * dir + (inside ? height : -height) * side;
  if (!std::isfinite(u->x()) || !std::isfinite(u->y())) return false;
  if (along < 0.15 * d || along > 0.85 * d) return false;  // it would reach over a or b
  auto cross = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& w) {
    return (q.x() - p.x()) * (w.y() - p.y()) - (q.y() - p.y()) * (w.x() - p.x());
  };
  const Eigen::Vector2d mac = 0.5 * (ua + uc), mbc = 0.5 * (ub + uc), mab = 0.5 * (ua + ub);
  const double children[3][2] = {{cross(ua, *u, mac), cross(ua, mab, mac)},
                                 {cross(*u, ub, mbc), cross(mab, ub, mbc)},
                                 {cross(*u, mbc, mac), cross(mab, mbc, mac)}};
  for (const auto& ch : children)
    if (!(ch[0] / ch[1] > 0.2)) return false;
  return true;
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

PatternMesh splitPatternMesh(const PatternMesh& m, const Patch* P) {
  const int nv = static_cast<int>(m.V.rows()), nf = static_cast<int>(m.F.rows());
  const bool track = P && static_cast<int>(m.source.size()) == nv;
  // P's boundary loop: position of each vertex and cumulative arc length.
  std::vector<int> position;
  std::vector<double> arc;
  int l = 0;
  if (track) {
    const std::vector<int>& loop = P->topology.boundaryLoop;
    l = static_cast<int>(loop.size());
    position.assign(P->numVertices(), -1);
    arc.assign(l + 1, 0.0);
    for (int i = 0; i < l; ++i) {
      position[loop[i]] = i;
      arc[i + 1] = arc[i] + (P->V.row(loop[(i + 1) % l]) - P->V.row(loop[i])).norm();
    }
  }
  // P's boundary vertex halfway (by arc length) along the shorter loop chain strictly between
  // the P vertices of a and b, or -1 when the chain is empty.
  auto chainMiddle = [&](int a, int b) -> int {
    if (!track || m.source[a] < 0 || m.source[b] < 0) return -1;
    int pa = position[m.source[a]], pb = position[m.source[b]];
    if (pa < 0 || pb < 0) return -1;
    if ((pb - pa + l) % l > (pa - pb + l) % l) std::swap(pa, pb);
    const int steps = (pb - pa + l) % l;
    if (steps < 2) return -1;
    auto along = [&](int i) { return arc[(pa + i) % l] - arc[pa] + ((pa + i) % l < pa ? arc[l] : 0.0); };
    const double half = 0.5 * along(steps);
    int best = 1;
    for (int i = 2; i < steps; ++i)
      if (std::abs(along(i) - half) < std::abs(along(best) - half)) best = i;
    return P->topology.boundaryLoop[(pa + best) % l];
  };
  // Half-edges sorted by undirected key: pairs are interior edges, singles boundary edges.
  std::vector<std::pair<long long, int>> half(3 * static_cast<std::size_t>(nf));
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const long long a = m.F(f, k), b = m.F(f, (k + 1) % 3);
      half[3 * f + k] = {std::min(a, b) * nv + std::max(a, b), 3 * f + k};
    }
  std::sort(half.begin(), half.end());
  std::vector<int> mid(3 * static_cast<std::size_t>(nf), -1);  // midpoint of edge (k, k+1) of f
  struct NewVertex {
    int a, b;           // the split edge
    int pv = -1;        // P's boundary vertex it sits on (boundary edges), else -1
    Eigen::Vector2d u;  // its place in D (boundary edges)
  };
  std::vector<NewVertex> added;
  for (std::size_t i = 0; i < half.size();) {
    std::size_t j = i + 1;
    while (j < half.size() && half[j].first == half[i].first) ++j;
    const int h = half[i].second;
    const int a = m.F(h / 3, h % 3), b = m.F(h / 3, (h % 3 + 1) % 3);
    if (j - i == 2) {
      mid[half[i].second] = mid[half[i + 1].second] = nv + static_cast<int>(added.size());
      added.push_back({a, b, -1, Eigen::Vector2d::Zero()});
    } else if (j - i == 1 && !m.fixed[m.F(h / 3, (h % 3 + 2) % 3)]) {
      // (Not when the face's third vertex is fixed too: the new edge to it would be rigid.)
      const int q = chainMiddle(a, b);
      Eigen::Vector2d u;
      if (q >= 0 && placeBoundaryMidpoint(m, h / 3, a, b, P->V.row(q).transpose(), &u)) {
        mid[h] = nv + static_cast<int>(added.size());
        added.push_back({a, b, q, u});
      }
    }
    i = j;
  }
  PatternMesh r;
  const int n = nv + static_cast<int>(added.size());
  r.V.resize(n, 3);
  r.U.resize(n, 2);
  r.V.topRows(nv) = m.V;
  r.U.topRows(nv) = m.U;
  r.fixed = m.fixed;
  r.fixed.resize(n, 0);
  if (!m.source.empty()) {
    r.source = m.source;
    r.source.resize(n, -1);
  }
  for (std::size_t e = 0; e < added.size(); ++e) {
    const NewVertex& x = added[e];
    const int id = nv + static_cast<int>(e);
    r.V.row(id) = 0.5 * (m.V.row(x.a) + m.V.row(x.b));
    r.U.row(id) = 0.5 * (m.U.row(x.a) + m.U.row(x.b));
    if (x.pv < 0) continue;
    r.fixed[id] = 1;
    r.source[id] = x.pv;
    r.V.row(id) = P->V.row(x.pv);
    r.U.row(id) = x.u.transpose();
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
  // Positions packed per vertex (m.V is column-major: a row is three strided loads).
  std::vector<Eigen::Vector3d> X(nv), next(nv);
  for (int v = 0; v < nv; ++v) X[v] = m.V.row(v).transpose();
  next = X;

  // An edge between two fixed vertices keeps its strain whatever the relaxation does: measured
  // once, reported, and left out of the stopping test.
  double fixedMax = 0;
  for (int v = 0; v < nv; ++v)
    if (m.fixed[v])
      for (int k = nb.start[v]; k < nb.start[v + 1]; ++k)
        if (m.fixed[nb.neighbour[k]])
          fixedMax = std::max(fixedMax, std::abs((X[v] - X[nb.neighbour[k]]).norm() / nb.rest[k] - 1));

  // One Jacobi step from X into next; returns the max strain of X over the edges with a free
  // endpoint, which the step measures anyway (every such edge is seen from its free end). So
  // the stopping test costs no pass of its own: when X is within the target, next is dropped.
  // An edge is tested on its squared length ratio |v_i v_k|^2 / l^2 (the max strain is
  // sqrt(max ratio) - 1 or 1 - sqrt(min ratio)); only the edges outside the band take a sqrt.
  std::vector<double> invRest2(nb.rest.size());
  for (std::size_t k = 0; k < nb.rest.size(); ++k) invRest2[k] = 1 / (nb.rest[k] * nb.rest[k]);
  const double lo2 = (1 - t) * (1 - t), hi2 = (1 + t) * (1 + t);
  std::vector<double> chunkMax(threads);
  auto step = [&]() {
    std::fill(chunkMax.begin(), chunkMax.end(), 0.0);
    std::atomic<int> chunk{0};
    parallelFor(nv, threads, [&](int b, int e) {
      const int id = chunk++;
      double lowest = 1, highest = 1;  // squared length ratios
      for (int v = b; v < e; ++v) {
        if (m.fixed[v]) continue;
        // Scalars, not Eigen 3-vectors: the compiler keeps them in registers (the vector sum
        // lived on the stack), with the same operations in the same order.
        double ax = 0, ay = 0, az = 0;
        int count = 0;
        const double x0 = X[v][0], x1 = X[v][1], x2 = X[v][2];
        for (int k = nb.start[v]; k < nb.start[v + 1]; ++k) {
          const int w = nb.neighbour[k];
          const double d0 = X[w][0] - x0, d1 = X[w][1] - x1, d2 = X[w][2] - x2;
          const double len2 = d0 * d0 + d1 * d1 + d2 * d2, ratio2 = len2 * invRest2[k];
          lowest = std::min(lowest, ratio2);
          highest = std::max(highest, ratio2);
          if (ratio2 >= lo2 && ratio2 <= hi2) continue;  // within the band: not pulled
          const double len = std::sqrt(len2);
          if (len == 0) continue;
          const double goal = (ratio2 < lo2 ? 1 - t : 1 + t) * nb.rest[k];
          const double pull = (m.fixed[w] ? 1.0 : 0.5) * (len - goal) / len;
          ax += pull * d0, ay += pull * d1, az += pull * d2;
          ++count;
        }
        if (count) {
          const double c = count, omega = o.overRelaxation;
          next[v] = Eigen::Vector3d(x0 + omega * ax / c, x1 + omega * ay / c, x2 + omega * az / c);
        } else {
          next[v] = X[v];
        }
      }
      chunkMax[id] = std::max(std::sqrt(highest) - 1, 1 - std::sqrt(lowest));
    });
    return *std::max_element(chunkMax.begin(), chunkMax.end());
  };

  SpringRelaxResult r;
  // An edge between two fixed vertices past the limit: no relaxation can keep the limit, so it
  // returns at once, not converged, m unchanged. (Measured after gap filling at 1 %: every
  // round that failed had one, 6.5-222 %, a fan of P's boundary vertices, and relaxed on for
  // 200-1000 steps, 12 s of the jumpsuit front x3's 62 s.)
  if (fixedMax > o.maxStrain) {
    r.maxStrain = r.initialMaxStrain = std::max(step(), fixedMax);
    return r;
  }
  double best = std::numeric_limits<double>::infinity(), checkpoint = best;
  int lastCheck = std::numeric_limits<int>::min() / 2;  // the first iteration is a checkpoint
  for (int it = 0;; ++it) {
    if (it % 16 == 0) progress.report("relax_springs", static_cast<double>(it) / std::max(o.maxIterations, 1));
    r.maxStrain = step();  // of X = the iterate after `it` steps
    if (it == 0) r.initialMaxStrain = std::max(r.maxStrain, fixedMax);
    r.iterations = it;
    r.converged = r.maxStrain <= target;
    if (r.converged || it == o.maxIterations) break;
    best = std::min(best, r.maxStrain);
    const int window = o.stallIterationsWithinLimit > 0 && best <= o.maxStrain
                           ? o.stallIterationsWithinLimit
                           : o.stallIterations;
    if (window > 0 && it >= lastCheck + window) {
      if (it > 0 && !(best < checkpoint - 0.05 * (checkpoint - target))) break;  // stalled
      checkpoint = best;
      lastCheck = it;
    }
    X.swap(next);
  }
  for (int v = 0; v < nv; ++v) m.V.row(v) = X[v].transpose();
  r.maxStrain = std::max(r.maxStrain, fixedMax);
  return r;
}

SpringRelaxResult relaxOrRepair(PatternMesh& m, const SpringRelaxOptions& relax,
                                const SplitRepairOptions& repair, const Progress& progress,
                                SplitRepairResult* repaired) {
  const MatrixX3d start = m.V;
  SpringRelaxResult rr = relaxSprings(m, relax, progress);
  // With a window of its own within the limit, a relaxation that stalled there is done too.
  const bool done = rr.converged || relax.stallIterationsWithinLimit > 0;
  if ((done && rr.maxStrain <= relax.maxStrain) || repair.sweeps <= 0) return rr;
  m.V = start;
  SplitRepairOptions so = repair;
  so.target = (1 - relax.margin) * relax.maxStrain;
  so.goal = relax.band * relax.maxStrain;
  const SplitRepairResult result = repairSplitStrain(m, so);
  if (repaired) *repaired = result;
  const int before = rr.iterations;
  rr = relaxSprings(m, relax, progress);
  rr.iterations += before;
  return rr;
}

RefinementLevelResult refineLevel(PatternMesh& m, const ClosestPointQuery& onP, int level,
                                  const RefinementOptions& o, const Progress& progress, const Patch* P) {
  RefinementLevelResult r;
  r.level = level;
  m = splitPatternMesh(m, P);
  SpringRelaxOptions ro = o.relax;
  // Remeshing changes the connectivity: done once, before the fit rounds, so that the
  // safeguard's saved positions below live on the level's final mesh.
  if (level <= o.remeshLevels) {
    RemeshOptions rm = o.remesh;
    rm.maxStrain = (1 - ro.margin) * ro.maxStrain;
    r.remesh = remeshPattern(m, rm);
  }
  const int nv = static_cast<int>(m.V.rows());
  r.vertices = nv;
  r.faces = static_cast<int>(m.F.rows());
  const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::thread::hardware_concurrency());
  if (ro.threads == 0) ro.threads = threads;
  // The split can put a quad diagonal past the limit: relax the split state first, and where
  // that does not get it back within the limit (or an edge between two fixed vertices is past
  // it), repair the split in M and D (split_repair.h) and relax again.
  SpringRelaxResult rr = relaxOrRepair(m, ro, o.repair, progress, &r.repair);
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
    if (level <= o.inflationLevels) r.inflation = inflateVSprings(m, o.inflation);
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
    // Undone whole: the next round would repeat this one exactly.
    if (m.V == saved) break;
    ++r.roundsKept;
  }
  r.maxStrain = patternMeshMaxStrain(m);
  r.converged = r.maxStrain <= limit;
  return r;
}

int insertBoundaryChains(PatternMesh& m, const Patch& P, int passes) {
  if (static_cast<int>(m.source.size()) != m.V.rows()) return 0;
  const std::vector<int>& loop = P.topology.boundaryLoop;
  const int l = static_cast<int>(loop.size());
  std::vector<int> position(P.numVertices(), -1);
  for (int i = 0; i < l; ++i) position[loop[i]] = i;
  auto cross = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& w) {
    return (q.x() - p.x()) * (w.y() - p.y()) - (q.y() - p.y()) * (w.x() - p.x());
  };
  int inserted = 0;
  for (int pass = 0; pass < passes; ++pass) {
    const Topology t = buildTopology(static_cast<int>(m.V.rows()), m.F);
    std::vector<Eigen::Vector3i> extra;
    std::vector<Eigen::RowVector3d> newV;
    std::vector<Eigen::RowVector2d> newU;
    std::vector<int> newSource;
    const int nv = static_cast<int>(m.V.rows());
    for (int f = 0, nf = static_cast<int>(m.F.rows()); f < nf; ++f) {
      for (int k = 0; k < 3; ++k) {
        const int e = t.faceEdges(f, k);  // opposite corner k
        if (t.edgeFaces(e, 1) >= 0) continue;
        const int x = m.F(f, k), a = m.F(f, (k + 1) % 3), b = m.F(f, (k + 2) % 3);
        if (m.fixed[x] || m.source[a] < 0 || m.source[b] < 0) continue;
        int pa = position[m.source[a]], pb = position[m.source[b]];
        if (pa < 0 || pb < 0) continue;
        if ((pb - pa + l) % l > (pa - pb + l) % l) std::swap(pa, pb);
        const int steps = (pb - pa + l) % l;
        if (steps < 2) continue;
        const int q = loop[(pa + steps / 2) % l];
        const Eigen::Vector3d A = m.V.row(a), B = m.V.row(b), X = m.V.row(x), Q = P.V.row(q);
        const Eigen::Vector3d axis = (B - A).normalized();
        const Eigen::Vector3d inward = (X - A) - (X - A).dot(axis) * axis;
        const bool inside = (Q - A).dot(inward) > 0;
        const Eigen::Vector2d ua = m.U.row(a), ub = m.U.row(b), ux = m.U.row(x);
        const double d = (ub - ua).norm(), rho = d / (B - A).norm();
        const double r1 = rho * (Q - A).norm(), r2 = rho * (Q - B).norm();
        const Eigen::Vector2d dir = (ub - ua) / d;
        Eigen::Vector2d side(-dir.y(), dir.x());
        if (side.dot(ux - ua) < 0) side = -side;
        const double along = (d * d + r1 * r1 - r2 * r2) / (2 * d);
        const double height = std::sqrt(std::max(r1 * r1 - along * along, 0.0));
        const Eigen::Vector2d u = ua + along * dir + (inside ? height : -height) * side;
        if (!std::isfinite(u.x()) || !std::isfinite(u.y()) || along < 0.05 * d || along > 0.95 * d) continue;
        const double whole = cross(ua, ub, ux);
        if (!(cross(ua, u, ux) / whole > 0.05 && cross(u, ub, ux) / whole > 0.05)) continue;
        const int id = nv + static_cast<int>(newV.size());
        newV.push_back(Q.transpose());
        newU.push_back(u.transpose());
        newSource.push_back(q);
        m.F.row(f) << a, id, x;  // (x, a, b) oriented as f -> (a, id, x) and (id, b, x)
        extra.emplace_back(id, b, x);
        break;  // one edge per face per pass
      }
    }
    if (newV.empty()) break;
    const int n = nv + static_cast<int>(newV.size());
    m.V.conservativeResize(n, 3);
    m.U.conservativeResize(n, 2);
    for (std::size_t i = 0; i < newV.size(); ++i) {
      m.V.row(nv + static_cast<int>(i)) = newV[i];
      m.U.row(nv + static_cast<int>(i)) = newU[i];
    }
    m.fixed.resize(n, 1);
    m.source.insert(m.source.end(), newSource.begin(), newSource.end());
    const int nf = static_cast<int>(m.F.rows());
    m.F.conservativeResize(nf + static_cast<int>(extra.size()), 3);
    for (std::size_t i = 0; i < extra.size(); ++i) m.F.row(nf + static_cast<int>(i)) = extra[i].transpose();
    inserted += static_cast<int>(newV.size());
  }
  return inserted;
}

}  // namespace flatfit
