#include "flatfit/cvd.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <set>
#include <string>
#include <stdexcept>

#include "flatfit/closest_point.h"

namespace flatfit {
namespace {

struct Sums {
  double m = 0;                          // sum A_f
  Eigen::Vector3d s = Eigen::Vector3d::Zero();  // sum A_f g_f
  double q = 0;                          // sum A_f |g_f|^2
};

class Clustering {
 public:
  Clustering(const Patch& P, const std::vector<int>& boundarySites) : P_(P), nB_(static_cast<int>(boundarySites.size())) {
    const int nf = P.numFaces(), nv = P.numVertices();
    const Topology& t = P.topology;
    area_.resize(nf);
    centroid_.resize(nf, 3);
    for (int f = 0; f < nf; ++f) {
      const Eigen::Vector3d a = P.V.row(P.F(f, 0)), b = P.V.row(P.F(f, 1)), c = P.V.row(P.F(f, 2));
      area_[f] = 0.5 * (b - a).cross(c - a).norm();
      centroid_.row(f) = (a + b + c) / 3;
    }
    neighbour_.resize(nf, 3);
    for (int f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) {
        const int e = t.faceEdges(f, k);
        neighbour_(f, k) = t.edgeFaces(e, 0) == f ? t.edgeFaces(e, 1) : t.edgeFaces(e, 0);
      }
    // Faces around each vertex (unordered CSR) and in counter-clockwise order.
    faceStart_.assign(nv + 1, 0);
    for (int f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) ++faceStart_[P.F(f, k) + 1];
    for (int v = 0; v < nv; ++v) faceStart_[v + 1] += faceStart_[v];
    vertexFaces_.resize(faceStart_[nv]);
    std::vector<int> fill(faceStart_.begin(), faceStart_.end() - 1);
    std::vector<int> anyFace(nv, -1);
    for (int f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) anyFace[P.F(f, k)] = f;
    // Ordered fans: start an interior vertex anywhere, a boundary vertex at its first face.
    for (int v = 0; v < nv; ++v) {
      int f = anyFace[v];
      if (t.isBoundaryVertex[v]) {
        // Walk clockwise until the previous face is missing.
        for (int guard = 0; guard < 1000; ++guard) {
          const int p = previousAround(f, v);
          if (p < 0) break;
          f = p;
        }
      }
      const int first = f;
      do {
        vertexFaces_[fill[v]++] = f;
        f = nextAround(f, v);
      } while (f >= 0 && f != first && fill[v] < faceStart_[v + 1]);
    }
    // Boundary labels by arc length: each boundary vertex goes to the nearer B site.
    const std::vector<int>& loop = t.boundaryLoop;
    const int l = static_cast<int>(loop.size());
    std::vector<int> loopPosition(nv, -1);
    for (int i = 0; i < l; ++i) loopPosition[loop[i]] = i;
    std::vector<double> arc(l + 1, 0);
    for (int i = 0; i < l; ++i) arc[i + 1] = arc[i] + (P.V.row(loop[(i + 1) % l]) - P.V.row(loop[i])).norm();
    std::vector<int> vertexLabel(nv, -1);
    sitePosition_.resize(nB_, 3);
    for (int k = 0; k < nB_; ++k) {
      const int a = loopPosition[boundarySites[k]], b = loopPosition[boundarySites[(k + 1) % nB_]];
      if (a < 0 || b < 0) throw std::invalid_argument("CVD: a boundary site is not a boundary vertex of P");
      sitePosition_.row(k) = P.V.row(boundarySites[k]);
      const double total = arc[b] - arc[a] + (b <= a ? arc[l] : 0);
      for (int i = a, steps = 0; steps == 0 || i != b; i = (i + 1) % l, ++steps) {
        const double along = arc[i] - arc[a] + (i < a ? arc[l] : 0);
        vertexLabel[loop[i]] = along <= 0.5 * total ? k : (k + 1) % nB_;
      }
    }
    // Chords: an interior edge between two boundary vertices (the inner edge of an "ear", a
    // corner triangle with all three vertices on the boundary, survives any subdivision) has
    // faces in the middle of both endpoints' fans, so its endpoints must share a label or the
    // boundary cluster would touch itself there. The shorter loop arc between them takes one
    // label: that of the B site on it, else that of its first vertex.
    std::vector<char> isSite(l, 0);
    for (int k = 0; k < nB_; ++k) isSite[loopPosition[boundarySites[k]]] = 1;
    for (int e = 0; e < t.edges.rows(); ++e) {
      const int a = t.edges(e, 0), b = t.edges(e, 1);
      if (t.edgeFaces(e, 1) < 0 || !t.isBoundaryVertex[a] || !t.isBoundaryVertex[b]) continue;
      if (vertexLabel[a] == vertexLabel[b]) continue;
      const int forward = (loopPosition[b] - loopPosition[a] + l) % l;
      const int first = forward <= l - forward ? loopPosition[a] : loopPosition[b];
      const int length = std::min(forward, l - forward);
      int label = vertexLabel[loop[first]], sites = 0;
      for (int i = 0; i <= length; ++i)
        if (isSite[(first + i) % l]) label = vertexLabel[loop[(first + i) % l]], ++sites;
      if (sites > 1) continue;  // B finer than the chord: left to the dual check to report
      for (int i = 0; i <= length; ++i) vertexLabel[loop[(first + i) % l]] = label;
    }
    label_.assign(nf, -1);
    locked_.assign(nf, 0);
    for (int f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k)
        if (vertexLabel[P.F(f, k)] >= 0) {
          label_[f] = vertexLabel[P.F(f, k)];
          locked_[f] = 1;
          break;
        }
  }

  int numBoundary() const { return nB_; }
  int numClusters() const { return static_cast<int>(sums_.size()); }
  const std::vector<int>& labels() const { return label_; }

  // Counter-clockwise next / previous face around v (-1 across the boundary).
  int nextAround(int f, int v) const {
    const int k = corner(f, v);
    return neighbour_(f, (k + 1) % 3);  // across edge (v, F(f, k+2))
  }
  int previousAround(int f, int v) const {
    const int k = corner(f, v);
    return neighbour_(f, (k + 2) % 3);  // across edge (v, F(f, k+1))
  }
  int corner(int f, int v) const { return P_.F(f, 0) == v ? 0 : P_.F(f, 1) == v ? 1 : 2; }

  void seedInterior(int count, unsigned seed) {
    std::vector<int> freeFaces;
    for (int f = 0; f < P_.numFaces(); ++f)
      if (!locked_[f]) freeFaces.push_back(f);
    std::mt19937 rng(seed);
    std::shuffle(freeFaces.begin(), freeFaces.end(), rng);
    count = std::min<int>(count, static_cast<int>(freeFaces.size()));
    for (int i = 0; i < count; ++i) label_[freeFaces[i]] = nB_ + i;
    sums_.assign(nB_ + count, Sums{});
    growUnassigned();
  }

  // Multi-source breadth-first growth of the labelled faces into the unlabelled ones.
  void growUnassigned() {
    std::vector<int> queue;
    for (int f = 0; f < P_.numFaces(); ++f)
      if (label_[f] >= 0) queue.push_back(f);
    for (std::size_t i = 0; i < queue.size(); ++i) {
      const int f = queue[i];
      for (int k = 0; k < 3; ++k) {
        const int g = neighbour_(f, k);
        if (g >= 0 && label_[g] < 0) label_[g] = label_[f], queue.push_back(g);
      }
    }
    recomputeSums();
  }

  void recomputeSums() {
    for (auto& s : sums_) s = Sums{};
    for (int f = 0; f < P_.numFaces(); ++f) add(label_[f], f, 1.0);
  }

  void add(int c, int f, double sign) {
    Sums& s = sums_[c];
    const Eigen::Vector3d g = centroid_.row(f);
    s.m += sign * area_[f];
    s.s += sign * area_[f] * g;
    s.q += sign * area_[f] * g.squaredNorm();
  }

  double energyOf(int c, const Sums& s) const {
    if (c < nB_) {
      const Eigen::Vector3d b = sitePosition_.row(c);
      return s.q - 2 * b.dot(s.s) + s.m * b.squaredNorm();
    }
    return s.m > 0 ? s.q - s.s.squaredNorm() / s.m : 0.0;
  }

  double energy() const {
    double e = 0;
    for (int c = 0; c < numClusters(); ++c) e += energyOf(c, sums_[c]);
    return e;
  }

  // Change of the total energy when face f moves from its cluster to c.
  double moveDelta(int f, int c) const {
    const int a = label_[f];
    Sums sa = sums_[a], sc = sums_[c];
    const double before = energyOf(a, sa) + energyOf(c, sc);
    const Eigen::Vector3d g = centroid_.row(f);
    const double w = area_[f];
    sa.m -= w, sa.s -= w * g, sa.q -= w * g.squaredNorm();
    sc.m += w, sc.s += w * g, sc.q += w * g.squaredNorm();
    return energyOf(a, sa) + energyOf(c, sc) - before;
  }

  bool allAround(int v, int except, int c) const {
    for (int i = faceStart_[v]; i < faceStart_[v + 1]; ++i)
      if (vertexFaces_[i] != except && label_[vertexFaces_[i]] != c) return false;
    return true;
  }

  // Vertex shared by edges k1 and k2 of f (edge k is opposite corner k).
  int sharedVertex(int f, int k1, int k2) const { return P_.F(f, 3 - k1 - k2); }

  // Moving f out of its cluster keeps it connected (conservative local test), and moving it
  // into c keeps c free of new holes around f's vertices.
  bool canMove(int f, int c) const {
    if (locked_[f]) return false;
    const int a = label_[f];
    int inA[3], nA = 0, inC[3], nC = 0;
    for (int k = 0; k < 3; ++k) {
      const int g = neighbour_(f, k);
      if (g >= 0 && label_[g] == a) inA[nA++] = k;
      if (g >= 0 && label_[g] == c) inC[nC++] = k;
    }
    if (nA == 0 || nC == 0) return false;
    if (nA == 2 && !allAround(sharedVertex(f, inA[0], inA[1]), f, a)) return false;
    if (nC == 2 && !allAround(sharedVertex(f, inC[0], inC[1]), f, c)) return false;
    if (nC == 1) {
      // c must not touch the vertex opposite the shared edge except through f's neighbours.
      const int w = P_.F(f, inC[0]);
      for (int i = faceStart_[w]; i < faceStart_[w + 1]; ++i) {
        const int g = vertexFaces_[i];
        if (g == f || label_[g] != c) continue;
        if (g != neighbour_(f, 0) && g != neighbour_(f, 1) && g != neighbour_(f, 2)) return false;
      }
    }
    return true;
  }

  void move(int f, int c) {
    add(label_[f], f, -1.0);
    add(c, f, 1.0);
    label_[f] = c;
  }

  // One local-update pass over `active` faces; returns the faces to test next time.
  std::vector<int> pass(const std::vector<int>& active, long long* moves) {
    std::vector<char> mark(P_.numFaces(), 0);
    std::vector<int> next;
    auto touch = [&](int f) {
      if (f >= 0 && !mark[f]) mark[f] = 1, next.push_back(f);
    };
    const double tiny = 1e-14 * std::max(1.0, std::abs(energy()) / std::max(1, numClusters()));
    for (int f : active) {
      for (int k = 0; k < 3; ++k) {
        const int g = neighbour_(f, k);
        if (g < 0 || label_[g] == label_[f]) continue;
        double best = -tiny;
        int moved = -1, to = -1;
        if (canMove(f, label_[g])) {
          const double d = moveDelta(f, label_[g]);
          if (d < best) best = d, moved = f, to = label_[g];
        }
        if (canMove(g, label_[f])) {
          const double d = moveDelta(g, label_[f]);
          if (d < best) best = d, moved = g, to = label_[f];
        }
        if (moved < 0) continue;
        move(moved, to);
        ++*moves;
        touch(moved);
        for (int j = 0; j < 3; ++j) touch(neighbour_(moved, j));
      }
    }
    return next;
  }

  std::vector<int> allFaces() const {
    std::vector<int> all(P_.numFaces());
    std::iota(all.begin(), all.end(), 0);
    return all;
  }

  // Relabels the faces of the clusters in `dissolve` by growth from their neighbours.
  void dissolveClusters(const std::set<int>& dissolve) {
    for (int f = 0; f < P_.numFaces(); ++f)
      if (dissolve.count(label_[f])) label_[f] = -1;
    growUnassigned();
  }

  // The dual triangulation. Coarse vertex of cluster c: index[c] (-1: empty cluster).
  struct Dual {
    MatrixX3i F;
    std::vector<int> index;
    std::set<int> defects;  // clusters that touch themselves around a vertex
  };
  Dual dual() const {
    Dual d;
    d.index.assign(numClusters(), -1);
    int n = 0;
    for (int c = 0; c < numClusters(); ++c)
      if (c < nB_ || sums_[c].m > 0) d.index[c] = n++;
    std::vector<Eigen::Vector3i> faces;
    std::vector<int> seq;
    for (int v = 0; v < P_.numVertices(); ++v) {
      seq.clear();
      for (int i = faceStart_[v]; i < faceStart_[v + 1]; ++i) {
        const int c = label_[vertexFaces_[i]];
        if (seq.empty() || seq.back() != c) seq.push_back(c);
      }
      const bool closed = !P_.topology.isBoundaryVertex[v];
      if (closed && seq.size() > 1 && seq.front() == seq.back()) seq.pop_back();
      if (seq.size() < 3) continue;
      std::vector<int> sorted = seq;
      std::sort(sorted.begin(), sorted.end());
      if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) {
        for (std::size_t i = 0; i + 1 < sorted.size(); ++i)
          if (sorted[i] == sorted[i + 1]) d.defects.insert(sorted[i]);
        continue;
      }
      for (std::size_t i = 1; i + 1 < seq.size(); ++i)
        faces.emplace_back(d.index[seq[0]], d.index[seq[i]], d.index[seq[i + 1]]);
    }
    d.F.resize(static_cast<int>(faces.size()), 3);
    for (std::size_t i = 0; i < faces.size(); ++i) d.F.row(static_cast<int>(i)) = faces[i].transpose();
    return d;
  }

  Eigen::Vector3d centroid(int c) const { return sums_[c].s / sums_[c].m; }
  const Eigen::RowVector3d site(int c) const { return sitePosition_.row(c); }

  // Neighbouring clusters of c (sharing an edge).
  std::set<int> neighboursOf(int c) const {
    std::set<int> out;
    for (int f = 0; f < P_.numFaces(); ++f)
      if (label_[f] == c)
        for (int k = 0; k < 3; ++k) {
          const int g = neighbour_(f, k);
          if (g >= 0 && label_[g] != c) out.insert(label_[g]);
        }
    return out;
  }

 private:
  const Patch& P_;
  int nB_;
  Eigen::VectorXd area_;
  MatrixX3d centroid_;
  MatrixX3i neighbour_;
  std::vector<int> faceStart_, vertexFaces_;
  std::vector<int> label_;
  std::vector<char> locked_;
  std::vector<Sums> sums_;
  MatrixX3d sitePosition_;
};

}  // namespace

CvdResult coarsenCvd(const Patch& P, const ClosestPointQuery& onP, const std::vector<int>& boundarySites,
                     const CvdOptions& o, const Progress& progress) {
  const int nB = static_cast<int>(boundarySites.size());
  if (nB < 3) throw std::invalid_argument("CVD: the coarse boundary needs at least 3 vertices");
  Clustering cl(P, boundarySites);
  cl.seedInterior(std::max(1, o.sites - nB), o.seed);

  CvdResult r;
  r.initialEnergy = cl.energy();
  const long long minMoves = std::max<long long>(1, static_cast<long long>(o.minMovedFraction * P.numFaces()));
  auto run = [&](int passes) {
    std::vector<int> active = cl.allFaces();
    for (int p = 0; p < passes && !active.empty(); ++p) {
      progress.report("cvd", static_cast<double>(p) / passes);
      long long moves = 0;
      active = cl.pass(active, &moves);
      r.moves += moves;
      ++r.passes;
      if (moves < minMoves) break;
    }
  };
  run(o.maxPasses);

  for (int attempt = 0;; ++attempt) {
    const auto d = cl.dual();
    const int nc = cl.numClusters();
    int n = 0;
    for (int c = 0; c < nc; ++c) n = std::max(n, d.index[c] + 1);
    MatrixX3d Vs(n, 3);
    std::vector<int> pVertex(n, -1);
    for (int c = 0; c < nc; ++c) {
      if (d.index[c] < 0) continue;
      if (c < nB) {
        Vs.row(d.index[c]) = cl.site(c);
        pVertex[d.index[c]] = boundarySites[c];
      } else {
        Vs.row(d.index[c]) = onP.query(cl.centroid(c)).point.transpose();
      }
    }
    std::set<int> bad = d.defects;
    const MeshCheck check = checkPatch(Vs, d.F);
    std::string why = check.message;
    if (bad.empty() && check.ok()) {
      Patch coarse = makePatch(Vs, d.F);
      // The boundary must be B, in order, and nothing else.
      const auto& loop = coarse.topology.boundaryLoop;
      bool same = static_cast<int>(loop.size()) == nB && coarse.numVertices() == n;
      if (same) {
        int start = -1;
        for (int i = 0; i < nB; ++i)
          if (loop[i] == d.index[0]) start = i;
        for (int i = 0; same && i < nB; ++i) same = start >= 0 && loop[(start + i) % nB] == d.index[i];
      }
      if (same) {
        r.coarse = std::move(coarse);
        r.pVertex = std::move(pVertex);
        break;
      }
      why = "its boundary is not the coarse boundary B";
      if (coarse.numVertices() != n) {
        std::vector<char> used(n, 0);
        for (int i = 0; i < coarse.numVertices(); ++i) used[coarse.inputIndex[i]] = 1;
        for (int c = nB; c < nc; ++c)
          if (d.index[c] >= 0 && !used[d.index[c]]) bad.insert(c);
      }
      // Interior clusters touching a boundary cluster that is not on the coarse boundary.
      std::vector<char> onLoop(n, 0);
      for (int v : loop) onLoop[coarse.inputIndex[v]] = 1;
      for (int c = 0; c < nc; ++c)
        if (d.index[c] >= 0 && ((c < nB) != static_cast<bool>(onLoop[d.index[c]]))) {
          if (c >= nB) bad.insert(c);
          else for (int x : cl.neighboursOf(c)) if (x >= nB) bad.insert(x);
        }
    }
    std::vector<int> clusterOf(n, -1);
    for (int c = 0; c < nc; ++c)
      if (d.index[c] >= 0) clusterOf[d.index[c]] = c;
    for (int v : check.vertices)
      if (v >= 0 && v < n) {
        const int c = clusterOf[v];
        if (c >= nB) bad.insert(c);
        else for (int x : cl.neighboursOf(c)) if (x >= nB) bad.insert(x);
      }
    for (int f : check.faces)
      if (f >= 0 && f < d.F.rows())
        for (int k = 0; k < 3; ++k) {
          const int c = clusterOf[d.F(f, k)];
          if (c >= nB) bad.insert(c);
        }
    int boundaryDefects = 0;
    for (int c : d.defects) boundaryDefects += c < nB;
    for (auto it = bad.begin(); it != bad.end();) it = *it < nB ? bad.erase(it) : std::next(it);
    if (attempt >= o.maxRepairs || bad.empty())
      throw std::runtime_error(
          "CVD coarsening: the dual of the clustering is not a valid disk (" +
          (why.empty() ? std::string() : why + "; ") + std::to_string(d.defects.size()) +
          " clusters touch themselves around a vertex, " + std::to_string(boundaryDefects) +
          " of them boundary clusters, which repairs cannot dissolve; " + std::to_string(nc) + " clusters, " +
          std::to_string(d.F.rows()) + " dual faces). Try another number of coarse vertices.");
    ++r.repairs;
    r.dissolved += static_cast<int>(bad.size());
    cl.dissolveClusters(bad);
    run(o.repairPasses);
  }
  r.energy = cl.energy();
  r.faceCluster = Eigen::Map<const Eigen::VectorXi>(cl.labels().data(), P.numFaces());
  return r;
}

}  // namespace flatfit
