// Closest-point queries on P: Embree proposes candidate triangles, double precision decides.
#include "flatfit/closest_point.h"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cfloat>
#include <cmath>
#include <exception>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>

namespace flatfit {
namespace {

using Eigen::Vector3d;

// ---- exact point-triangle distance ------------------------------------------------------------

// Closest point on segment [a, b]; t is the weight of b.
double closestOnSegment(const Vector3d& p, const Vector3d& a, const Vector3d& b, double& t) {
  const Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).squaredNorm();
}

// Flat (or collapsed) triangle: it lies within sin(angle) * size of its edges, so the best of
// the three edges is the answer up to that width (<= 1e-8 of the triangle's size, see below).
Vector3d flatBarycentric(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                         const Vector3d& c) {
  double t;
  double best = closestOnSegment(p, a, b, t);
  Vector3d bary(1 - t, t, 0);
  double d = closestOnSegment(p, b, c, t);
  if (d < best) best = d, bary = Vector3d(0, 1 - t, t);
  d = closestOnSegment(p, c, a, t);
  if (d < best) bary = Vector3d(t, 0, 1 - t);
  return bary;
}

// Ericson's region test on (a, b, c) ("Real-Time Collision Detection" 5.1.5); returns the
// barycentric weights of (a, b, c). It classifies p into one of the seven Voronoi regions of
// the triangle (3 vertices, 3 edges, interior) with dot products only. The caller puts the
// largest angle at `a`, so sin^2(a) = |ab x ac|^2 / (|ab|^2 |ac|^2) measures how flat the
// triangle is. Round-off of the region tests moves the answer by ~ eps / sin(a) * size, the
// flat fallback by <= sin(a) * size; switching at sin^2(a) = 1e-16 bounds both by 1e-8 * size,
// and for any triangle with sin(a) > 1e-4 the answer is exact to ~1e-12 of its size.
Vector3d regionBarycentric(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                           const Vector3d& c) {
  const Vector3d ab = b - a, ac = c - a, ap = p - a;
  const Vector3d n = ab.cross(ac);
  const double n2 = n.squaredNorm();
  if (!(n2 > 1e-16 * ab.squaredNorm() * ac.squaredNorm())) return flatBarycentric(p, a, b, c);

  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};  // vertex a

  const Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};  // vertex b

  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {  // edge ab; d1 - d3 = |ab|^2 > 0
    const double v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }

  const Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};  // vertex c

  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {  // edge ac; d2 - d6 = |ac|^2 > 0
    const double w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }

  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {  // edge bc; the sum is |bc|^2 > 0
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }

  // Interior: weights from signed sub-triangle areas (Ericson's va, vb, vc are the same
  // quantities, but their products of dot products lose accuracy as 1 / sin^2 on thin triangles;
  // the cross products lose only 1 / sin). Clamped against round-off at the region borders.
  double v = ap.cross(ac).dot(n) / n2, w = ab.cross(ap).dot(n) / n2;
  v = std::clamp(v, 0.0, 1.0);
  w = std::clamp(w, 0.0, 1.0 - v);
  return {1 - v - w, v, w};
}

// ---- Embree error reporting -------------------------------------------------------------------

// Errors are recorded per thread: Embree calls the error function on the thread that made the
// failing API call, so concurrent queries never share this state.
thread_local RTCError tlsError = RTC_ERROR_NONE;
thread_local std::string tlsMessage;

void embreeErrorCallback(void*, RTCError code, const char* message) {
  if (tlsError != RTC_ERROR_NONE) return;  // keep the first error
  tlsError = code;
  tlsMessage = message ? message : "";
}

const char* embreeErrorName(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE:
      return "no error";
    case RTC_ERROR_UNKNOWN:
      return "unknown error";
    case RTC_ERROR_INVALID_ARGUMENT:
      return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION:
      return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY:
      return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU:
      return "unsupported CPU";
    case RTC_ERROR_CANCELLED:
      return "cancelled";
  }
  return "unrecognised error code";
}

// Throws if the device (or, for a null device, device creation) reported an error.
void throwOnEmbreeError(RTCDevice device, const char* step) {
  RTCError code = rtcGetDeviceError(device);
  if (code == RTC_ERROR_NONE) code = tlsError;
  if (code == RTC_ERROR_NONE) return;
  std::string message = "Embree failed in " + std::string(step) + ": " + embreeErrorName(code);
  if (!tlsMessage.empty()) message += " (" + tlsMessage + ")";
  message +=
      ". The closest-point structure on the input mesh could not be built; check that the"
      " mesh fits in memory and that the CPU supports SSE2.";
  tlsError = RTC_ERROR_NONE;
  tlsMessage.clear();
  throw std::runtime_error(message);
}

}  // namespace

TrianglePoint closestPointOnTriangle(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                                     const Vector3d& c) {
  // Relabel (cyclically) so that the first corner is opposite the longest edge: it has the
  // largest angle, which keeps the region test well conditioned on needle-shaped triangles.
  const double lbc = (c - b).squaredNorm(), lca = (a - c).squaredNorm(),
               lab = (b - a).squaredNorm();
  TrianglePoint r;
  if (lbc >= lca && lbc >= lab) {
    r.barycentric = regionBarycentric(p, a, b, c);
  } else if (lca >= lab) {
    const Vector3d w = regionBarycentric(p, b, c, a);
    r.barycentric = Vector3d(w[2], w[0], w[1]);
  } else {
    const Vector3d w = regionBarycentric(p, c, a, b);
    r.barycentric = Vector3d(w[1], w[2], w[0]);
  }
  r.point = r.barycentric[0] * a + r.barycentric[1] * b + r.barycentric[2] * c;
  r.squaredDistance = (p - r.point).squaredNorm();
  return r;
}

// ---- clusters of faces ------------------------------------------------------------------------

namespace {

// A few nearby faces of P, with two bounds of their distance to a point: the box (in double)
// and a slab, the range [lo, hi] of n . (x - center) over the cluster's vertices for a unit
// normal n. Where P curves away from a far query point (inside a cap) the search sphere meets
// thousands of faces' boxes near the closest point while their planes stay outside it; on a
// cluster of nearly coplanar faces the slab is thin and tells that for all of them at once.
struct Cluster {
  Vector3d lo, hi;                     // box of the faces' vertices
  Vector3d center;                     // of the box
  Vector3d normal = Vector3d::Zero();  // unit, or zero where the faces' normals cancel
  double slabLo = 0, slabHi = 0;       // n . (x - center) over the vertices x
  double radius = 0;                   // half the box's diagonal
  int begin = 0, end = 0;              // range in clusterFaces
};

constexpr int kClusterSize = 12;

// Splits the faces (by their centroids, at the median along the longest axis of the centroids'
// box) until each part has at most kClusterSize of them; returns the parts as clusters and
// writes their faces, part after part, to `order`.
std::vector<Cluster> buildClusters(const MatrixX3d& V, const MatrixX3i& F,
                                   std::vector<int>& order) {
  const int n = static_cast<int>(F.rows());
  MatrixX3d centroid(n, 3);
  for (int f = 0; f < n; ++f)
    centroid.row(f) = (V.row(F(f, 0)) + V.row(F(f, 1)) + V.row(F(f, 2))) / 3.0;
  order.resize(static_cast<size_t>(n));
  for (int f = 0; f < n; ++f) order[static_cast<size_t>(f)] = f;

  std::vector<Cluster> clusters;
  clusters.reserve(static_cast<size_t>(n / (kClusterSize / 2) + 1));
  std::vector<std::pair<int, int>> stack{{0, n}};
  while (!stack.empty()) {
    const auto [begin, end] = stack.back();
    stack.pop_back();
    if (end - begin > kClusterSize) {
      Vector3d lo = Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
      for (int i = begin; i < end; ++i) {
        const Vector3d c = centroid.row(order[static_cast<size_t>(i)]).transpose();
        lo = lo.cwiseMin(c), hi = hi.cwiseMax(c);
      }
      int axis;
      (hi - lo).maxCoeff(&axis);
      const int mid = begin + (end - begin) / 2;
      std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                       [&](int a, int b) { return centroid(a, axis) < centroid(b, axis); });
      stack.push_back({begin, mid});
      stack.push_back({mid, end});
      continue;
    }
    Cluster c;
    c.begin = begin, c.end = end;
    c.lo = Vector3d::Constant(std::numeric_limits<double>::infinity()), c.hi = -c.lo;
    Vector3d areaNormal = Vector3d::Zero();
    for (int i = begin; i < end; ++i) {
      const int f = order[static_cast<size_t>(i)];
      const Vector3d a = V.row(F(f, 0)).transpose(), b = V.row(F(f, 1)).transpose(),
                     d = V.row(F(f, 2)).transpose();
      c.lo = c.lo.cwiseMin(a).cwiseMin(b).cwiseMin(d);
      c.hi = c.hi.cwiseMax(a).cwiseMax(b).cwiseMax(d);
      areaNormal += (b - a).cross(d - a);
    }
    c.center = 0.5 * (c.lo + c.hi);
    c.radius = 0.5 * (c.hi - c.lo).norm();
    const double len = areaNormal.norm();
    if (len > 0) {
      c.normal = areaNormal / len;
      c.slabLo = std::numeric_limits<double>::infinity(), c.slabHi = -c.slabLo;
      for (int i = begin; i < end; ++i)
        for (int k = 0; k < 3; ++k) {
          const double h =
              c.normal.dot(V.row(F(order[static_cast<size_t>(i)], k)).transpose() - c.center);
          c.slabLo = std::min(c.slabLo, h), c.slabHi = std::max(c.slabHi, h);
        }
    }
    clusters.push_back(c);
  }
  return clusters;
}

// Whether the cluster lies farther from p than `distance`, told by its box or its slab. The
// margin covers the round-off of n . (p - center) and of the stored slab (a few ulps of
// |p - center| + radius) and |n| = 1 +- 1e-15.
bool clusterFartherThan(const Cluster& c, const Vector3d& p, double distance, double distance2) {
  if ((c.lo - p).cwiseMax(p - c.hi).cwiseMax(0.0).squaredNorm() >= distance2) return true;
  if (c.normal.isZero()) return false;
  const Vector3d pc = p - c.center;
  const double h = c.normal.dot(pc);
  const double gap = std::max(c.slabLo - h, h - c.slabHi);
  return gap > distance * (1 + 1e-9) + 1e-10 * (pc.norm() + c.radius);
}

}  // namespace

// ---- the query structure ----------------------------------------------------------------------

struct ClosestPointQuery::Impl {
  MatrixX3d V;
  MatrixX3i F;
  MatrixX3d normals;
  double diagonal = 0;
  // Embree sees (V - center) / scale in float: coordinates within [-1, 1], so neither the size
  // nor the position of P (e.g. millimetres far from the origin) costs float precision.
  Vector3d center = Vector3d::Zero();
  double scale = 1;
  // Embree's primitives are clusters of up to kClusterSize nearby faces (see buildClusters).
  std::vector<Cluster> clusters;
  std::vector<int> clusterFaces;  // the faces of cluster k: [clusters[k].begin, clusters[k].end)
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  Vector3d corner(int f, int k) const { return V.row(F(f, k)).transpose(); }
  ClosestPoint finish(const Vector3d& p, int face, const Vector3d& bary) const;
  ClosestPoint bruteForce(const Vector3d& p) const;
};

namespace {

// Per-query state, reached through the user pointer of rtcPointQuery: nothing shared is written.
struct QueryState {
  const MatrixX3d* V;  // P (read only)
  const MatrixX3i* F;
  const std::vector<Cluster>* clusters;
  const std::vector<int>* clusterFaces;
  double scale;      // Embree frame = (P - center) / scale
  Vector3d p;        // query in P's coordinates (double)
  double padScaled;  // radius pad in Embree's (scaled) units, see query()
  double best2 = std::numeric_limits<double>::infinity();
  double best = std::numeric_limits<double>::infinity();  // sqrt(best2), for the plane test
  int face = -1;
  Vector3d barycentric = Vector3d::Zero();

  // Takes face f's closest point t as the best so far; returns the search radius for it: the
  // exact distance plus the pad, in Embree's units, rounded up to a float.
  float take(int f, const TrianglePoint& t) {
    best2 = t.squaredDistance;
    best = std::sqrt(t.squaredDistance);
    face = f;
    barycentric = t.barycentric;
    const double r = best / scale + padScaled;
    return std::nextafter(static_cast<float>(r), std::numeric_limits<float>::infinity());
  }
};

// Whether triangle (a, b, c) lies farther from p than `distance`, told by its plane alone (a
// lower bound of the distance to the triangle). Far from a curved P (inside a cap) hundreds of
// candidates meet the search sphere, nearly tangent to it: their boxes reach into it, their
// planes do not (the hemisphere x3 at 1 %: 1544 candidates per query of its coarse fit; the
// whole fit 16.1 -> 11.7 s, the same result). Only where the sine of the angle at a exceeds
// 1e-4, so that the computed normal's direction is off by < 1e-11: the margins cover that and
// the round-off of the dot product, so a triangle that could be the closest is never skipped.
bool planeFartherThan(const Vector3d& p, const Vector3d& a, const Vector3d& b, const Vector3d& c,
                      double distance) {
  const Vector3d ab = b - a, ac = c - a, ap = p - a;
  const Vector3d n = ab.cross(ac);
  const double n2 = n.squaredNorm();
  if (!(n2 > 1e-8 * ab.squaredNorm() * ac.squaredNorm())) return false;
  return std::abs(n.dot(ap)) > std::sqrt(n2) * (distance * (1 + 1e-9) + 1e-10 * ap.norm());
}

// Embree proposes a cluster whose box meets the search sphere; its faces are tried one by one.
bool pointQueryCallback(RTCPointQueryFunctionArguments* args) {
  auto* s = static_cast<QueryState*>(args->userPtr);
  const Cluster& cluster = (*s->clusters)[args->primID];
  if (clusterFartherThan(cluster, s->p, s->best, s->best2)) return false;
  const MatrixX3d& V = *s->V;
  const MatrixX3i& F = *s->F;
  bool closer = false;
  for (int i = cluster.begin; i < cluster.end; ++i) {
    const int f = (*s->clusterFaces)[static_cast<size_t>(i)];
    const Vector3d a = V.row(F(f, 0)).transpose(), b = V.row(F(f, 1)).transpose(),
                   c = V.row(F(f, 2)).transpose();
    // The triangle's own box in double rejects most of the cluster's faces cheaply.
    const Vector3d lo = a.cwiseMin(b).cwiseMin(c), hi = a.cwiseMax(b).cwiseMax(c);
    if ((lo - s->p).cwiseMax(s->p - hi).cwiseMax(0.0).squaredNorm() >= s->best2) continue;
    if (planeFartherThan(s->p, a, b, c, s->best)) continue;
    const TrianglePoint t = closestPointOnTriangle(s->p, a, b, c);
    if (!(t.squaredDistance < s->best2)) continue;
    const float rf = s->take(f, t);  // shrink the search sphere to it
    if (rf < args->query->radius) {
      args->query->radius = rf;
      closer = true;
    }
  }
  return closer;
}

// Embree's box of cluster primID, in its frame (x - center) / scale, rounded outward so that it
// holds the exact (double) box.
struct BoundsData {
  const std::vector<Cluster>* clusters;
  Vector3d center;
  double scale;
};

void clusterBounds(const RTCBoundsFunctionArguments* args) {
  const auto* d = static_cast<const BoundsData*>(args->geometryUserPtr);
  const Cluster& c = (*d->clusters)[args->primID];
  const Vector3d lo = (c.lo - d->center) / d->scale, hi = (c.hi - d->center) / d->scale;
  constexpr float inf = std::numeric_limits<float>::infinity();
  auto down = [](double x) { return std::nextafter(static_cast<float>(x), -inf); };
  auto up = [](double x) { return std::nextafter(static_cast<float>(x), inf); };
  RTCBounds* b = args->bounds_o;
  b->lower_x = down(lo[0]), b->lower_y = down(lo[1]), b->lower_z = down(lo[2]);
  b->upper_x = up(hi[0]), b->upper_y = up(hi[1]), b->upper_z = up(hi[2]);
}

}  // namespace

ClosestPoint ClosestPointQuery::Impl::finish(const Vector3d& p, int f, const Vector3d& bary) const {
  ClosestPoint r;
  r.face = f;
  r.barycentric = bary;
  const Vector3d a = corner(f, 0), b = corner(f, 1), c = corner(f, 2);
  r.point = bary[0] * a + bary[1] * b + bary[2] * c;
  r.distance = (p - r.point).norm();
  const Vector3d blend = bary[0] * normals.row(F(f, 0)).transpose() +
                         bary[1] * normals.row(F(f, 1)).transpose() +
                         bary[2] * normals.row(F(f, 2)).transpose();
  const double len = blend.norm();
  if (len > 1e-12) {
    r.normal = blend / len;
  } else {
    const Vector3d n = (b - a).cross(c - a);
    const double nl = n.norm();
    r.normal = nl > 0 ? Vector3d(n / nl) : Vector3d::Zero();
  }
  return r;
}

ClosestPoint ClosestPointQuery::Impl::bruteForce(const Vector3d& p) const {
  double best = std::numeric_limits<double>::infinity();
  int face = 0;
  Vector3d bary(1, 0, 0);
  for (int f = 0; f < F.rows(); ++f) {
    const TrianglePoint t = closestPointOnTriangle(p, corner(f, 0), corner(f, 1), corner(f, 2));
    if (t.squaredDistance < best) best = t.squaredDistance, face = f, bary = t.barycentric;
  }
  return finish(p, face, bary);
}

ClosestPointQuery::ClosestPointQuery(const MatrixX3d& V, const MatrixX3i& F)
    : impl_(std::make_unique<Impl>()) {
  if (V.rows() == 0 || F.rows() == 0)
    throw std::runtime_error("ClosestPointQuery: the mesh is empty (" + std::to_string(V.rows()) +
                             " vertices, " + std::to_string(F.rows()) +
                             " faces); it needs at least one triangle.");
  if (!V.allFinite()) {
    for (int i = 0; i < V.rows(); ++i)
      if (!V.row(i).allFinite())
        throw std::runtime_error("ClosestPointQuery: vertex " + std::to_string(i) +
                                 " has a NaN or infinite coordinate; fix or delete it.");
  }
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (F(f, k) < 0 || F(f, k) >= V.rows())
        throw std::runtime_error("ClosestPointQuery: face " + std::to_string(f) +
                                 " refers to vertex " + std::to_string(F(f, k)) +
                                 ", out of range [0, " + std::to_string(V.rows()) + ").");
  Impl& m = *impl_;
  m.V = V;
  m.F = F;
  m.diagonal = boundingBoxDiagonal(V);

  // Angle-weighted vertex normals (Thuermer & Wuethrich): sum of corner angle * unit face normal.
  m.normals = MatrixX3d::Zero(V.rows(), 3);
  for (int f = 0; f < F.rows(); ++f) {
    const Vector3d n = (m.corner(f, 1) - m.corner(f, 0)).cross(m.corner(f, 2) - m.corner(f, 0));
    const double nl = n.norm();
    if (!(nl > 0)) continue;
    for (int k = 0; k < 3; ++k) {
      const Vector3d e1 = m.corner(f, (k + 1) % 3) - m.corner(f, k);
      const Vector3d e2 = m.corner(f, (k + 2) % 3) - m.corner(f, k);
      const double angle = std::atan2(e1.cross(e2).norm(), e1.dot(e2));
      m.normals.row(F(f, k)) += (angle / nl) * n.transpose();
    }
  }
  for (int i = 0; i < V.rows(); ++i) {
    const double l = m.normals.row(i).norm();
    if (l > 0) m.normals.row(i) /= l;
  }

  const Vector3d lo = V.colwise().minCoeff().transpose(), hi = V.colwise().maxCoeff().transpose();
  m.center = 0.5 * (lo + hi);
  m.scale = 0.5 * (hi - lo).maxCoeff();
  if (!(m.scale > 0)) m.scale = 1;  // all vertices coincide

  m.device = rtcNewDevice("verbose=0");
  if (!m.device) throwOnEmbreeError(nullptr, "rtcNewDevice");
  rtcSetDeviceErrorFunction(m.device, embreeErrorCallback, nullptr);

  m.clusters = buildClusters(V, F, m.clusterFaces);
  RTCGeometry geom = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_USER);
  throwOnEmbreeError(m.device, "rtcNewGeometry");
  BoundsData bounds{&m.clusters, m.center, m.scale};  // read while the scene is built below
  rtcSetGeometryUserPrimitiveCount(geom, static_cast<unsigned>(m.clusters.size()));
  rtcSetGeometryUserData(geom, &bounds);
  rtcSetGeometryBoundsFunction(geom, clusterBounds, nullptr);
  rtcCommitGeometry(geom);

  m.scene = rtcNewScene(m.device);
  // MEDIUM (Embree's default, no spatial splits): measured 3x faster to build than HIGH on the
  // 114k-face shirt with the same query speed.
  rtcSetSceneBuildQuality(m.scene, RTC_BUILD_QUALITY_MEDIUM);
  rtcAttachGeometry(m.scene, geom);
  rtcReleaseGeometry(geom);  // the scene holds it now
  rtcCommitScene(m.scene);
  throwOnEmbreeError(m.device, "building the BVH (rtcCommitScene)");
}

ClosestPointQuery::~ClosestPointQuery() = default;

ClosestPoint ClosestPointQuery::query(const Vector3d& p) const { return query(p, -1); }

ClosestPoint ClosestPointQuery::query(const Vector3d& p, int hint) const {
  const Impl& m = *impl_;
  if (!p.allFinite())
    throw std::runtime_error(
        "ClosestPointQuery::query: the query point has a NaN or infinite"
        " coordinate.");
  const Vector3d q = (p - m.center) / m.scale;  // Embree's frame: P inside [-1, 1]^3
  const double qmax = q.cwiseAbs().maxCoeff();
  // Beyond ~1e5 times P's size the pad below covers all of P anyway; beyond float range Embree
  // cannot even represent the point. Loop over the triangles instead.
  if (qmax > 1e5) return m.bruteForce(p);

  QueryState s{&m.V, &m.F, &m.clusters, &m.clusterFaces, m.scale, p, 0.0};
  // The pad. Embree prunes a BVH node when, in float, |clamp(q, lo, hi) - q|^2 > radius^2, with
  // q the float query point and [lo, hi] the float node box (which encloses the clusters' boxes,
  // rounded outward from double, see clusterBounds). Compared with the exact double geometry
  // this test is off by at most: the rounding of the boxes (outward, so none; a rounding to
  // nearest would be <= 2^-24 per axis, coordinates being within [-1, 1]), the rounding of the
  // query point (<= 2^-24 * qmax per axis), and the float arithmetic of the
  // test itself (a subtraction per axis and the sum of squares: a few ulps of the distance,
  // which is <= 2 sqrt(3) max(1, qmax) for any radius we set). In all that is below
  // 8 * FLT_EPSILON * max(1, qmax) in distance. We pad the exact double radius by
  // 64 * FLT_EPSILON * max(1, qmax) (~7.6e-6 of P's half-size), eight times that bound, and round
  // the float radius up, so a node holding the true closest triangle can never be pruned. The
  // cost is a few extra candidate triangles within that thin shell.
  s.padScaled = 64.0 * FLT_EPSILON * std::max(1.0, qmax);

  RTC_ALIGN(16) RTCPointQuery pq;
  pq.x = static_cast<float>(q[0]);
  pq.y = static_cast<float>(q[1]);
  pq.z = static_cast<float>(q[2]);
  pq.time = 0.f;
  pq.radius = std::numeric_limits<float>::infinity();
  // A hint starts the search at its face's distance, padded and rounded up as the callback
  // shrinks it: the same answer without first descending toward far faces.
  if (hint >= 0 && hint < m.F.rows()) {
    pq.radius = s.take(
        hint, closestPointOnTriangle(p, m.corner(hint, 0), m.corner(hint, 1), m.corner(hint, 2)));
  }
  RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  rtcPointQuery(m.scene, &pq, &context, pointQueryCallback, &s);
  if (tlsError != RTC_ERROR_NONE) throwOnEmbreeError(m.device, "rtcPointQuery");
  if (s.face < 0) return m.bruteForce(p);  // cannot happen with a non-empty scene; stay correct
  return m.finish(p, s.face, s.barycentric);
}

std::vector<ClosestPoint> ClosestPointQuery::queryAll(const MatrixX3d& points, int threads) const {
  return queryAll(points, threads, {});
}

std::vector<ClosestPoint> ClosestPointQuery::queryAll(
    const MatrixX3d& points, int threads, const std::vector<ClosestPoint>& hints) const {
  const Eigen::Index n = points.rows();
  const bool hinted = static_cast<Eigen::Index>(hints.size()) == n;
  std::vector<ClosestPoint> result(static_cast<size_t>(n));
  if (n == 0) return result;
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  constexpr Eigen::Index kBlock = 512;  // points taken at a time by a thread
  const Eigen::Index blocks = (n + kBlock - 1) / kBlock;
  threads = static_cast<int>(std::min<Eigen::Index>(threads, blocks));

  std::atomic<Eigen::Index> next{0};
  std::atomic<bool> failed{false};
  auto work = [&]() {
    for (;;) {
      const Eigen::Index start = next.fetch_add(kBlock);
      if (start >= n || failed.load(std::memory_order_relaxed)) return;
      const Eigen::Index end = std::min(n, start + kBlock);
      for (Eigen::Index i = start; i < end; ++i)
        result[static_cast<size_t>(i)] =
            query(points.row(i).transpose(), hinted ? hints[static_cast<size_t>(i)].face : -1);
    }
  };
  if (threads == 1) {
    work();
    return result;
  }
  std::vector<std::exception_ptr> errors(static_cast<size_t>(threads));
  std::vector<std::thread> pool;
  pool.reserve(static_cast<size_t>(threads));
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t]() {
      try {
        work();
      } catch (...) {
        errors[static_cast<size_t>(t)] = std::current_exception();
        failed = true;
      }
    });
  for (auto& th : pool) th.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
  return result;
}

const MatrixX3d& ClosestPointQuery::vertexNormals() const { return impl_->normals; }
double ClosestPointQuery::diagonal() const { return impl_->diagonal; }
const MatrixX3d& ClosestPointQuery::vertices() const { return impl_->V; }
const MatrixX3i& ClosestPointQuery::faces() const { return impl_->F; }

}  // namespace flatfit
