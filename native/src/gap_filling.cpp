#include "flatfit/gap_filling.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <unordered_map>

namespace flatfit {
namespace {

double area3(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return 0.5 * (b - a).cross(c - a).norm();
}

double orient2(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
}

// 2 area / longest^2 of a 2D triangle (0 for degenerate, < 0 when flipped).
double shape2(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  const double l = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  return l > 0 ? orient2(a, b, c) / l : 0.0;
}

bool segmentsCross(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                   const Eigen::Vector2d& d) {
  const double d1 = orient2(a, b, c), d2 = orient2(a, b, d), d3 = orient2(c, d, a), d4 = orient2(c, d, b);
  return ((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0)) && d1 != 0 && d2 != 0 && d3 != 0 && d4 != 0;
}

// Unfolds the strip triangles `tris` (parents first, as minimalAreaTriangulation returns them)
// onto the plane from the chord ua ub, every length scaled by rho: each new vertex is placed on
// the right of its parent edge. u2 gets every position; false when a triangle flips or the
// unfolded chain crosses itself or the chord.
bool unfoldStrip(const std::vector<Eigen::Vector3d>& pts, const std::vector<Eigen::Vector3i>& tris,
                 const Eigen::Vector2d& ua, const Eigen::Vector2d& ub, double rho, double minShape,
                 std::vector<Eigen::Vector2d>& u2) {
  const int np = static_cast<int>(pts.size());
  u2[0] = ua;
  u2[np - 1] = ub;
  bool ok = true;
  for (const auto& tri : tris) {
    const int ti = tri[0], tk = tri[1], tj = tri[2];
    const Eigen::Vector2d ui = u2[ti], uj = u2[tj];
    const double d = (uj - ui).norm();
    const double r1 = rho * (pts[tk] - pts[ti]).norm(), r2 = rho * (pts[tj] - pts[tk]).norm();
    const Eigen::Vector2d e = (uj - ui) / d, right(e.y(), -e.x());
    const double x = (d * d + r1 * r1 - r2 * r2) / (2 * d);
    // A (nearly) degenerate 3D triangle (b_j on the chord) gets a minimal height, a fraction of
    // its shorter new edge: their lengths then change by at most ~ (minShape)^2 / 2 relative,
    // far below any strain limit. (A fraction of the base d, as before, stretched the short
    // edges of nearly straight chains: the skirt panel 3D x4 at 1 % kept 1.37 % there.)
    const double y =
        std::max(std::sqrt(std::max(r1 * r1 - x * x, 0.0)), minShape * std::min(r1, r2));
    u2[tk] = ui + x * e + y * right;
    if (!(shape2(u2[ti], u2[tk], u2[tj]) > 0)) ok = false;
  }
  for (int p = 0; ok && p + 1 < np; ++p)
    for (int q = p + 2; ok && q + 1 < np + (p > 0 ? 1 : 0); ++q)
      if (segmentsCross(u2[p], u2[p + 1], u2[q], u2[(q + 1) % np])) ok = false;
  return ok;
}

// Whether the chain (all points but the ends) lies on the chord, in order: a fan of it is exact
// (every chain point maps to its own place on the chord).
bool chainOnChord(const std::vector<Eigen::Vector3d>& points) {
  const Eigen::Vector3d a = points.front(), chord = points.back() - a;
  double last = 0;
  for (std::size_t k = 1; k + 1 < points.size(); ++k) {
    const Eigen::Vector3d p = points[k] - a;
    const double t = p.dot(chord) / chord.squaredNorm();
    if (p.cross(chord).norm() > 1e-6 * chord.squaredNorm() || t < last || t > 1) return false;
    last = t;
  }
  return true;
}

// D's boundary segments in a uniform grid: M's boundary edges (id = their gap) and the chains
// of the gaps filled so far, so that a strip is only accepted when it overlaps nothing.
class SegmentGrid {
 public:
  SegmentGrid(const Eigen::Vector2d& lo, double cell) : lo_(lo), cell_(cell) {}
  void add(const Eigen::Vector2d& p, const Eigen::Vector2d& q, int id) {
    const int k = static_cast<int>(segments_.size());
    segments_.push_back({p, q, id});
    forCells(p, q, [&](long long c) { cells_[c].push_back(k); });
  }
  bool crosses(const Eigen::Vector2d& p, const Eigen::Vector2d& q, int skip) const {
    bool hit = false;
    forCells(p, q, [&](long long c) {
      const auto it = cells_.find(c);
      if (hit || it == cells_.end()) return;
      for (int k : it->second)
        if (segments_[k].id != skip && segmentsCross(p, q, segments_[k].p, segments_[k].q)) hit = true;
    });
    return hit;
  }

 private:
  struct Segment {
    Eigen::Vector2d p, q;
    int id;
  };
  template <class Visit>
  void forCells(const Eigen::Vector2d& p, const Eigen::Vector2d& q, Visit visit) const {
    const Eigen::Vector2d a = (p.cwiseMin(q) - lo_) / cell_, b = (p.cwiseMax(q) - lo_) / cell_;
    for (long long i = static_cast<long long>(std::floor(a.x())); i <= static_cast<long long>(std::floor(b.x())); ++i)
      for (long long j = static_cast<long long>(std::floor(a.y())); j <= static_cast<long long>(std::floor(b.y())); ++j)
        visit(i * 4000037LL + j);
  }
  Eigen::Vector2d lo_;
  double cell_;
  std::vector<Segment> segments_;
  std::unordered_map<long long, std::vector<int>> cells_;
};

}  // namespace

bool degenerate3(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double l = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  return !(2 * area3(a, b, c) > 1e-6 * l);
}

std::vector<Eigen::Vector3i> minimalAreaTriangulation(const std::vector<Eigen::Vector3d>& p) {
  return minimalAreaTriangulation(p, {});
}

bool gapFillable(const std::vector<Eigen::Vector3d>& points, double minShape) {
  const int np = static_cast<int>(points.size());
  if (np < 3) return true;
  if (chainOnChord(points)) return true;
  const double chord = (points[np - 1] - points[0]).norm();
  const std::vector<Eigen::Vector3i> tris = minimalAreaTriangulation(points);
  for (const auto& tri : tris)
    if (degenerate3(points[tri[0]], points[tri[1]], points[tri[2]])) return false;
  std::vector<Eigen::Vector2d> u2(np);
  return unfoldStrip(points, tris, Eigen::Vector2d(0, 0), Eigen::Vector2d(chord, 0), 1.0, minShape,
                     u2);
}

std::vector<Eigen::Vector3i> minimalAreaTriangulation(const std::vector<Eigen::Vector3d>& p,
                                                      const std::vector<Eigen::Vector2d>& plane) {
  const int n = static_cast<int>(p.size());
  const bool oriented = static_cast<int>(plane.size()) == n;
  std::vector<Eigen::Vector3i> out;
  if (n < 3) return out;
  double penalty = 0;
  for (int k = 1; k + 1 < n; ++k) penalty += area3(p[0], p[k], p[k + 1]) + (p[k] - p[0]).squaredNorm();
  penalty = 1e3 * (penalty + 1e-300);
  std::vector<double> cost(static_cast<std::size_t>(n) * n, 0.0);
  std::vector<int> split(static_cast<std::size_t>(n) * n, -1);
  for (int len = 2; len < n; ++len)
    for (int i = 0; i + len < n; ++i) {
      const int j = i + len;
      double best = std::numeric_limits<double>::infinity();
      int arg = -1;
      for (int k = i + 1; k < j; ++k) {
        if (oriented && !(orient2(plane[i], plane[k], plane[j]) > 0)) continue;
        if (!std::isfinite(cost[i * n + k]) || !std::isfinite(cost[k * n + j])) continue;
        // Lexicographic: fewest degenerate triangles first (weight far above any area), then area.
        const double c = cost[i * n + k] + cost[k * n + j] + area3(p[i], p[k], p[j]) +
                         (degenerate3(p[i], p[k], p[j]) ? penalty : 0.0);
        if (c < best) best = c, arg = k;
      }
      cost[i * n + j] = best;
      split[i * n + j] = arg;
    }
  if (split[n - 1] < 0) return out;  // no admissible triangulation
  std::vector<std::pair<int, int>> stack{{0, n - 1}};
  while (!stack.empty()) {
    const auto [i, j] = stack.back();
    stack.pop_back();
    if (j - i < 2) continue;
    const int k = split[i * n + j];
    out.emplace_back(i, k, j);
    stack.emplace_back(i, k);
    stack.emplace_back(k, j);
  }
  return out;  // parents before children (the unfolding order)
}

GapFillingResult fillBoundaryGaps(const PatternMesh& m, const std::vector<int>& pVertex, const Patch& P,
                                  const GapFillingOptions& o) {
  const int nv = static_cast<int>(m.V.rows());
  const Topology t = buildTopology(nv, m.F);
  const std::vector<int>& loopP = P.topology.boundaryLoop;
  const int l = static_cast<int>(loopP.size());
  std::vector<int> positionP(P.numVertices(), -1);
  for (int i = 0; i < l; ++i) positionP[loopP[i]] = i;
  const std::vector<int>& loopM = t.boundaryLoop;
  const int nb = static_cast<int>(loopM.size());
  for (int v : loopM)
    if (pVertex[v] < 0 || positionP[pVertex[v]] < 0)
      throw std::invalid_argument("gap filling: a boundary vertex of M is not a boundary vertex of P");
  long long covered = 0;
  for (int i = 0; i < nb; ++i) {
    const int a = positionP[pVertex[loopM[i]]], b = positionP[pVertex[loopM[(i + 1) % nb]]];
    covered += (b - a + l) % l;
  }
  if (covered != l)
    throw std::invalid_argument("gap filling: M's boundary does not follow P's boundary loop in order");

  GapFillingResult r;
  // New vertices: P's boundary vertices not yet in M, in P's loop order.
  std::vector<int> mOfP(P.numVertices(), -1);
  for (int v : loopM) mOfP[pVertex[v]] = v;
  int n = nv;
  for (int q : loopP)
    if (mOfP[q] < 0) mOfP[q] = n++;
  PatternMesh& out = r.mesh;
  out.V.resize(n, 3);
  out.U.resize(n, 2);
  out.V.topRows(nv) = m.V;
  out.U.topRows(nv) = m.U;
  out.fixed = m.fixed;
  out.fixed.resize(n, 1);
  r.pVertex = pVertex;
  r.pVertex.resize(n, -1);
  for (int q : loopP) {
    out.V.row(mOfP[q]) = P.V.row(q);
    r.pVertex[mOfP[q]] = q;
  }
  r.newVertices = n - nv;

  // Face of M on each boundary edge a -> b.
  auto boundaryFace = [&](int a, int b) {
    const int lo = std::min(a, b), hi = std::max(a, b);
    int first = 0, last = t.numEdges();
    while (first < last) {
      const int mid = (first + last) / 2;
      if (t.edges(mid, 0) < lo || (t.edges(mid, 0) == lo && t.edges(mid, 1) < hi)) first = mid + 1;
      else last = mid;
    }
    return t.edgeFaces(first, 0);
  };

  double chords = 0;
  for (int i = 0; i < nb; ++i) chords += (m.U.row(loopM[i]) - m.U.row(loopM[(i + 1) % nb])).norm();
  SegmentGrid placedSegments(m.U.colwise().minCoeff().transpose(), std::max(chords / nb, 1e-300));
  for (int i = 0; i < nb; ++i)
    placedSegments.add(m.U.row(loopM[i]).transpose(), m.U.row(loopM[(i + 1) % nb]).transpose(), i);

  std::vector<char> removed(m.F.rows(), 0);
  std::vector<Eigen::Vector3i> added;
  for (int i = 0; i < nb; ++i) {
    const int a = loopM[i], b = loopM[(i + 1) % nb];
    std::vector<int> chain;  // vertices of the result, in order
    for (int q = (positionP[pVertex[a]] + 1) % l; q != positionP[pVertex[b]]; q = (q + 1) % l)
      chain.push_back(mOfP[loopP[q]]);
    if (chain.empty()) continue;
    ++r.gaps;
    std::vector<int> poly{a};
    poly.insert(poly.end(), chain.begin(), chain.end());
    poly.push_back(b);
    const int np = static_cast<int>(poly.size());

    const int f = boundaryFace(a, b);
    bool ok = false;
    std::vector<Eigen::Vector3i> tris;
    std::vector<Eigen::Vector2d> u2(np);
    std::vector<Eigen::Vector3d> pts(np);
    for (int k = 0; k < np; ++k) pts[k] = out.V.row(poly[k]).transpose();
    if (static_cast<int>(chain.size()) <= o.maxChain) {
      // The gap in the plane of M's face (a, b, x): along the chord, and across it toward x.
      int x = -1;
      for (int k = 0; k < 3; ++k)
        if (m.F(f, k) != a && m.F(f, k) != b) x = m.F(f, k);
      const Eigen::Vector3d A = pts[0], e = (pts[np - 1] - A).normalized();
      const Eigen::Vector3d X = m.V.row(x).transpose() - A, w = (X - X.dot(e) * e).normalized();
      std::vector<Eigen::Vector2d> folded(np);
      for (int k = 0; k < np; ++k) folded[k] = Eigen::Vector2d((pts[k] - A).dot(e), -std::abs((pts[k] - A).dot(w)));
      const double rho = (m.U.row(a) - m.U.row(b)).norm() / (m.V.row(a) - m.V.row(b)).norm();
      const Eigen::Vector2d ua = m.U.row(a).transpose(), ub = m.U.row(b).transpose();
      for (int candidate = 0; candidate < 2 && !ok; ++candidate) {
        tris = candidate == 0 ? minimalAreaTriangulation(pts) : minimalAreaTriangulation(pts, folded);
        ok = !tris.empty();
        for (const auto& tri : tris)  // M must have no zero-area triangle: a straight chain fans
          if (degenerate3(pts[tri[0]], pts[tri[1]], pts[tri[2]])) ok = false;
        if (ok) ok = unfoldStrip(pts, tris, ua, ub, rho, o.minShape, u2);
        // Nor may it cross D's boundary elsewhere (other chords, the strips placed so far).
        for (int k = 0; ok && k + 1 < np; ++k) ok = !placedSegments.crosses(u2[k], u2[k + 1], i);
      }
    }
    if (!ok && removed[f]) ok = !tris.empty();  // this face already hosts a fan: keep the strip
    if (ok) {
      for (int k = 1; k + 1 < np; ++k) out.U.row(poly[k]) = u2[k].transpose();
      for (int k = 0; k + 1 < np; ++k) placedSegments.add(u2[k], u2[k + 1], nb + i);
      for (const auto& tri : tris) added.emplace_back(poly[tri[0]], poly[tri[1]], poly[tri[2]]);
      ++r.triangulated;
      for (const auto& tri : tris)
        r.filledArea += area3(out.V.row(poly[tri[0]]), out.V.row(poly[tri[1]]), out.V.row(poly[tri[2]]));
      continue;
    }
    // Fan fallback in M's triangle (a, b, x).
    int x = -1;
    for (int k = 0; k < 3; ++k)
      if (m.F(f, k) != a && m.F(f, k) != b) x = m.F(f, k);
    const Eigen::Vector3d A = m.V.row(a), B = m.V.row(b), X = m.V.row(x);
    const Eigen::Vector2d Ua = m.U.row(a), Ub = m.U.row(b), Ux = m.U.row(x);
    const Eigen::Vector3d e1 = B - A, e2 = X - A;
    const double d11 = e1.dot(e1), d12 = e1.dot(e2), d22 = e2.dot(e2), det = d11 * d22 - d12 * d12;
    bool good = true;
    for (int k = 1; k + 1 < np; ++k) {
      const Eigen::Vector3d p = out.V.row(poly[k]).transpose() - A;
      const double s = (d22 * p.dot(e1) - d12 * p.dot(e2)) / det, w = (d11 * p.dot(e2) - d12 * p.dot(e1)) / det;
      u2[k] = Ua + s * (Ub - Ua) + w * (Ux - Ua);
    }
    u2[0] = Ua;
    u2[np - 1] = Ub;
    for (int k = 0; k + 1 < np && good; ++k) good = shape2(u2[k], u2[k + 1], Ux) > 1e-9;
    if (!good) {  // on the 2D chord at the chain's arc-length parameters
      std::vector<double> arc(np, 0);
      for (int k = 1; k < np; ++k) arc[k] = arc[k - 1] + (out.V.row(poly[k]) - out.V.row(poly[k - 1])).norm();
      for (int k = 1; k + 1 < np; ++k) u2[k] = Ua + arc[k] / arc[np - 1] * (Ub - Ua);
    }
    for (int k = 1; k + 1 < np; ++k) out.U.row(poly[k]) = u2[k].transpose();
    for (int k = 0; k + 1 < np; ++k) placedSegments.add(u2[k], u2[k + 1], nb + i);
    removed[f] = 1;
    for (int k = 0; k + 1 < np; ++k) added.emplace_back(poly[k], poly[k + 1], x);
    ++r.fanned;
    if (!chainOnChord(pts)) r.fannedChords.emplace_back(pVertex[a], pVertex[b]);
  }
  int kept = 0;
  for (int f = 0; f < m.F.rows(); ++f) kept += !removed[f];
  out.F.resize(kept + static_cast<int>(added.size()), 3);
  int row = 0;
  for (int f = 0; f < m.F.rows(); ++f)
    if (!removed[f]) out.F.row(row++) = m.F.row(f);
  for (const auto& tri : added) out.F.row(row++) = tri.transpose();
  r.newFaces = static_cast<int>(out.F.rows()) - static_cast<int>(m.F.rows());
  return r;
}

}  // namespace flatfit
