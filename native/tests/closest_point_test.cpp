// ClosestPointQuery against an independent brute force over all triangles.
#include "flatfit/closest_point.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>

#include "flatfit/mesh_io.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

using Eigen::Vector3d;

// ---- reference: a different algorithm from the library's region test -------------------------
// Project onto the plane; if the projection is inside (signed sub-triangle areas), that is the
// answer; otherwise the closest point lies on the boundary: best of the three segments. Computed
// in long double so that it is also a fair reference on thin triangles.
using Vec3L = Eigen::Matrix<long double, 3, 1>;

struct Ref {
  Vector3d point;
  double d2;
};

Vec3L refSegment(const Vec3L& p, const Vec3L& a, const Vec3L& b) {
  const Vec3L e = b - a;
  long double t = e.squaredNorm() > 0 ? (p - a).dot(e) / e.squaredNorm() : 0.0L;
  t = std::min(1.0L, std::max(0.0L, t));
  return a + t * e;
}

Ref refTriangle(const Vector3d& pd, const Vector3d& ad, const Vector3d& bd, const Vector3d& cd) {
  const Vec3L p = pd.cast<long double>(), a = ad.cast<long double>(), b = bd.cast<long double>(),
              c = cd.cast<long double>();
  const Vec3L n = (b - a).cross(c - a);
  const long double n2 = n.squaredNorm();
  Vec3L best;
  bool found = false;
  if (n2 > 0) {
    const Vec3L q = p - (n.dot(p - a) / n2) * n;  // projection onto the plane
    const long double wa = (b - q).cross(c - q).dot(n), wb = (c - q).cross(a - q).dot(n),
                      wc = (a - q).cross(b - q).dot(n);
    if (wa >= 0 && wb >= 0 && wc >= 0) best = q, found = true;
  }
  if (!found) {
    best = refSegment(p, a, b);
    for (const Vec3L& x : {refSegment(p, b, c), refSegment(p, c, a)})
      if ((p - x).squaredNorm() < (p - best).squaredNorm()) best = x;
  }
  return {best.cast<double>(), double((p - best).squaredNorm())};
}

Ref bruteForce(const MatrixX3d& V, const MatrixX3i& F, const Vector3d& p) {
  Ref best{Vector3d::Zero(), std::numeric_limits<double>::infinity()};
  for (int f = 0; f < F.rows(); ++f) {
    const Ref r = refTriangle(p, V.row(F(f, 0)), V.row(F(f, 1)), V.row(F(f, 2)));
    if (r.d2 < best.d2) best = r;
  }
  return best;
}

// ---- meshes -----------------------------------------------------------------------------------

struct TestMesh {
  std::string name;
  MatrixX3d V;
  MatrixX3i F;
};

// n x n grid on [0,1]^2 with in-plane jitter and a random height field.
TestMesh perturbedGrid(int n, double jitter, double height, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  TestMesh m{"grid" + std::to_string(seed), MatrixX3d(n * n, 3),
             MatrixX3i(2 * (n - 1) * (n - 1), 3)};
  const double h = 1.0 / (n - 1);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      m.V.row(j * n + i) << i * h + jitter * h * u(rng), j * h + jitter * h * u(rng),
          height * (std::sin(3 * i * h) * std::cos(2 * j * h) + 0.3 * u(rng));
  int f = 0;
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const int a = j * n + i, b = a + 1, c = a + n, d = c + 1;
      m.F.row(f++) << a, b, d;
      m.F.row(f++) << a, d, c;
    }
  return m;
}

// Random triangles in the unit cube: slivers, intersections, no connectivity.
TestMesh randomSoup(int faces, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  TestMesh m{"soup" + std::to_string(seed), MatrixX3d(3 * faces, 3), MatrixX3i(faces, 3)};
  for (int f = 0; f < faces; ++f) {
    const Vector3d c(u(rng), u(rng), u(rng));
    for (int k = 0; k < 3; ++k)
      m.V.row(3 * f + k) =
          (c + 0.1 * Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5)).transpose();
    m.F.row(f) << 3 * f, 3 * f + 1, 3 * f + 2;
  }
  return m;
}

TestMesh sample(const std::string& file) {
  MeshData d = readMesh(test::samplePath(file));
  return {file, d.V, d.F};
}

std::vector<TestMesh> testMeshes() {
  std::vector<TestMesh> ms;
  ms.push_back(perturbedGrid(30, 0.3, 0.1, 1));
  ms.push_back(perturbedGrid(25, 0.45, 0.5, 2));
  TestMesh far = perturbedGrid(20, 0.3, 0.2, 3);  // small patch far from the origin
  far.V = (far.V * 1e-2).rowwise() + Eigen::RowVector3d(300, -200, 100);
  far.name = "far_grid";
  ms.push_back(far);
  ms.push_back(randomSoup(400, 4));
  ms.push_back(sample("garment_tshirt_front_diffavatar.obj"));
  ms.push_back(sample("cap_hemisphere_bff.obj"));
  ms.push_back(sample("furniture_sofa_cushion_cover_sofa3.obj"));  // creased: a box lid
  return ms;
}

// Random points: in the (enlarged) bounding box, and close to the surface (both sides).
MatrixX3d randomPoints(const TestMesh& m, int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const Vector3d lo = m.V.colwise().minCoeff(), hi = m.V.colwise().maxCoeff();
  const double diag = (hi - lo).norm();
  MatrixX3d P(count, 3);
  for (int i = 0; i < count; ++i) {
    if (i % 2 == 0) {
      const Vector3d t(u(rng), u(rng), u(rng));
      P.row(i) = (lo - 0.2 * (hi - lo) + t.cwiseProduct(1.4 * (hi - lo))).transpose();
    } else {
      const int f = std::uniform_int_distribution<int>(0, int(m.F.rows()) - 1)(rng);
      double s = u(rng), t = u(rng);
      if (s + t > 1) s = 1 - s, t = 1 - t;
      const Vector3d on =
          (1 - s - t) * m.V.row(m.F(f, 0)) + s * m.V.row(m.F(f, 1)) + t * m.V.row(m.F(f, 2));
      const Vector3d dir = Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5).normalized();
      P.row(i) = (on + 0.01 * diag * u(rng) * dir).transpose();
    }
  }
  return P;
}

void expectConsistent(const ClosestPointQuery& q, const Vector3d& p, const ClosestPoint& r,
                      const std::string& what) {
  const double diag = q.diagonal();
  const MatrixX3d& V = q.vertices();
  const MatrixX3i& F = q.faces();
  ASSERT_GE(r.face, 0) << what;
  ASSERT_LT(r.face, F.rows()) << what;
  EXPECT_NEAR(r.barycentric.sum(), 1.0, 1e-12) << what;
  EXPECT_GE(r.barycentric.minCoeff(), -1e-12) << what;
  const Vector3d rebuilt = r.barycentric[0] * V.row(F(r.face, 0)) +
                           r.barycentric[1] * V.row(F(r.face, 1)) +
                           r.barycentric[2] * V.row(F(r.face, 2));
  EXPECT_LE((rebuilt - r.point).norm(), 1e-12 * diag) << what;
  EXPECT_NEAR(r.distance, (p - r.point).norm(), 1e-12 * diag) << what;
  EXPECT_NEAR(r.normal.norm(), 1.0, 1e-12) << what;
}

// ---- tests ------------------------------------------------------------------------------------

TEST(ClosestPoint, TriangleRoutineMatchesReference) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  // Kind 0: random triangles; 1-4: slivers whose third corner is 1e-4 ... 1e-13 off the line
  // through the other two; 5: exactly collinear up to rounding; 6: two corners coincide.
  const double offsets[] = {0, 1e-4, 1e-7, 1e-10, 1e-13};
  double worst[7] = {0, 0, 0, 0, 0, 0, 0};
  for (int i = 0; i < 21000; ++i) {
    const int kind = i % 7;
    Vector3d a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng)), c(u(rng), u(rng), u(rng));
    if (kind >= 1 && kind <= 4) c = a + 0.37 * (b - a) + offsets[kind] * c;
    if (kind == 5) c = 0.3 * a + 0.7 * b;
    if (kind == 6) b = a;
    const Vector3d p = 2 * Vector3d(u(rng), u(rng), u(rng));
    const TrianglePoint t = closestPointOnTriangle(p, a, b, c);
    const Ref r = refTriangle(p, a, b, c);
    worst[kind] = std::max(worst[kind], std::abs(std::sqrt(t.squaredDistance) - std::sqrt(r.d2)));
    ASSERT_NEAR(t.barycentric.sum(), 1.0, 1e-12);
    ASSERT_GE(t.barycentric.minCoeff(), -1e-12);
    ASSERT_LE((t.barycentric[0] * a + t.barycentric[1] * b + t.barycentric[2] * c - t.point).norm(),
              1e-12);
  }
  std::printf("worst |distance - reference| by kind (triangles of size ~1):");
  for (double w : worst) std::printf(" %.2g", w);
  std::printf("\n");
  EXPECT_LE(worst[0], 1e-13);  // well-shaped: round-off
  for (int k = 1; k <= 4; ++k) EXPECT_LE(worst[k], 1e-8) << "sliver offset " << offsets[k];
  EXPECT_LE(worst[5], 1e-13);
  EXPECT_LE(worst[6], 1e-13);
}

TEST(ClosestPoint, MatchesBruteForceOnRandomAndSampleMeshes) {
  unsigned seed = 100;
  for (const TestMesh& m : testMeshes()) {
    SCOPED_TRACE(m.name);
    const ClosestPointQuery q(m.V, m.F);
    const double diag = q.diagonal();
    const int count = m.F.rows() > 5000 ? 300 : 600;
    const MatrixX3d P = randomPoints(m, count, seed++);
    for (int i = 0; i < P.rows(); ++i) {
      const Vector3d p = P.row(i);
      const ClosestPoint r = q.query(p);
      const Ref b = bruteForce(m.V, m.F, p);
      ASSERT_NEAR(r.distance, std::sqrt(b.d2), 1e-9 * diag) << "point " << i;
      ASSERT_LE((r.point - b.point).norm(), 1e-9 * diag) << "point " << i;
      expectConsistent(q, p, r, m.name + " point " + std::to_string(i));
    }
  }
}

// Queries 1e-7 of the diagonal from the surface, next to edges and vertices, where many triangles
// are nearly equidistant: float rounding of the BVH would prune the true closest triangle here
// now and then without the radius pad (measured: 0.2-1.5 % of such queries miss it by up to
// 1e-8 of the diagonal). Against the library's own triangle routine the answer must be exact.
TEST(ClosestPoint, NearSurfaceQueriesAreNeverPruned) {
  for (const std::string file :
       {"garment_tshirt_front_diffavatar.obj", "dev_half_cylinder_cgal.obj"}) {
    SCOPED_TRACE(file);
    const TestMesh m = sample(file);
    const ClosestPointQuery q(m.V, m.F);
    const double diag = q.diagonal();
    std::mt19937 rng(21);
    std::uniform_real_distribution<double> u(0, 1);
    int missed = 0;
    for (int i = 0; i < 4000; ++i) {
      const int f = std::uniform_int_distribution<int>(0, int(m.F.rows()) - 1)(rng);
      double s = 1e-3 * u(rng), t = u(rng);  // next to edge (0, 2)
      if (i % 2) s = t = 0;                  // at vertex 0
      Vector3d p =
          (1 - s - t) * m.V.row(m.F(f, 0)) + s * m.V.row(m.F(f, 1)) + t * m.V.row(m.F(f, 2));
      p += 1e-7 * diag * Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
      double best = std::numeric_limits<double>::infinity();
      for (int g = 0; g < m.F.rows(); ++g)
        best = std::min(best, closestPointOnTriangle(p, m.V.row(m.F(g, 0)), m.V.row(m.F(g, 1)),
                                                     m.V.row(m.F(g, 2)))
                                  .squaredDistance);
      if (q.query(p).distance > std::sqrt(best) + 1e-15 * diag) ++missed;
    }
    EXPECT_EQ(missed, 0);
  }
}

// Inside a cap, near its centre, most triangles are about equally far: the plane and slab tests
// (closest_point.cpp) skip the near-tangent faces and clusters, and must never skip the closest.
TEST(ClosestPoint, QueriesInsideACapAreExact) {
  const TestMesh m = sample("cap_hemisphere_bff.obj");
  const ClosestPointQuery q(m.V, m.F);
  const double diag = q.diagonal();
  const Vector3d lo = m.V.colwise().minCoeff(), hi = m.V.colwise().maxCoeff();
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (int i = 0; i < 400; ++i) {
    const Vector3d p =
        0.5 * (lo + hi) + 0.6 * (hi - lo).cwiseProduct(Vector3d(u(rng), u(rng), u(rng)));
    double best = std::numeric_limits<double>::infinity();
    for (int g = 0; g < m.F.rows(); ++g)
      best = std::min(best, closestPointOnTriangle(p, m.V.row(m.F(g, 0)), m.V.row(m.F(g, 1)),
                                                   m.V.row(m.F(g, 2)))
                                .squaredDistance);
    ASSERT_LE(q.query(p).distance, std::sqrt(best) + 1e-15 * diag) << "point " << i;
  }
}

// A sheet folded flat onto itself (the two layers 1e-6 of the diagonal apart, facing opposite
// ways) and crumpled: clusters take faces of both layers, whose normals cancel or spread, so
// their slabs are thick or absent. Queries between, beside and near the layers stay exact.
TEST(ClosestPoint, FoldedAndCrumpledSheetsAreExact) {
  const TestMesh grid = perturbedGrid(24, 0.3, 0.0, 41);
  const int nv = int(grid.V.rows()), nf = int(grid.F.rows());
  MatrixX3d V(2 * nv, 3);
  MatrixX3i F(2 * nf, 3);
  V << grid.V, grid.V;
  V.bottomRows(nv).col(2).array() += 1e-6 * std::sqrt(2.0);
  F << grid.F, grid.F.col(0), grid.F.col(2), grid.F.col(1);  // the upper layer reversed
  F.bottomRows(nf).array() += nv;
  std::mt19937 rng(43);
  std::uniform_real_distribution<double> u(0, 1);
  MatrixX3d crumpled = V;
  for (int i = 0; i < crumpled.rows(); ++i) crumpled(i, 2) += 0.05 * u(rng);
  for (const MatrixX3d* W : {&V, &crumpled}) {
    const ClosestPointQuery q(*W, F);
    const double diag = q.diagonal();
    for (int i = 0; i < 500; ++i) {
      const Vector3d p(1.2 * u(rng) - 0.1, 1.2 * u(rng) - 0.1,
                       (i % 2 ? 2e-6 : 0.2) * (u(rng) - 0.25));
      const Ref b = bruteForce(*W, F, p);
      ASSERT_NEAR(q.query(p).distance, std::sqrt(b.d2), 1e-10 * diag) << "point " << i;
    }
  }
}

TEST(ClosestPoint, PointsOnTheSurfaceHaveZeroDistance) {
  for (const TestMesh& m : testMeshes()) {
    SCOPED_TRACE(m.name);
    const ClosestPointQuery q(m.V, m.F);
    // A point built from a face's corners carries the round-off of its coordinates.
    const double tol = 1e-12 * q.diagonal() + 4e-16 * m.V.cwiseAbs().maxCoeff();
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(0, 1);
    for (int i = 0; i < 200; ++i) {
      const int f = std::uniform_int_distribution<int>(0, int(m.F.rows()) - 1)(rng);
      double s = u(rng), t = u(rng);
      if (s + t > 1) s = 1 - s, t = 1 - t;
      const Vector3d p =
          (1 - s - t) * m.V.row(m.F(f, 0)) + s * m.V.row(m.F(f, 1)) + t * m.V.row(m.F(f, 2));
      EXPECT_LE(q.query(p).distance, tol);
      const Vector3d v = m.V.row(m.F(f, i % 3));  // a vertex exactly
      const ClosestPoint r = q.query(v);
      EXPECT_EQ(r.distance, 0.0);  // a vertex is exactly representable
      expectConsistent(q, v, r, m.name + " vertex");
    }
  }
}

TEST(ClosestPoint, FarPoints) {
  const TestMesh m = perturbedGrid(20, 0.3, 0.2, 5);
  const ClosestPointQuery q(m.V, m.F);
  const double diag = q.diagonal();
  std::mt19937 rng(13);
  std::normal_distribution<double> g;
  for (double range : {10.0, 1e3, 1e6, 1e12}) {  // the last two take the brute-force branch
    for (int i = 0; i < 50; ++i) {
      const Vector3d p = Vector3d(0.5, 0.5, 0) + range * diag * Vector3d(g(rng), g(rng), g(rng));
      const ClosestPoint r = q.query(p);
      const Ref b = bruteForce(m.V, m.F, p);
      // Far away, the distance itself carries the round-off of |p| (one ulp of range * diag).
      const double tol = 1e-9 * diag + 1e-15 * range * diag;
      ASSERT_NEAR(r.distance, std::sqrt(b.d2), tol) << "range " << range;
      expectConsistent(q, p, r, "far");
    }
  }
}

TEST(ClosestPoint, QueryAllEqualsQuery) {
  const TestMesh m = sample("garment_tshirt_front_diffavatar.obj");
  const ClosestPointQuery q(m.V, m.F);
  const MatrixX3d P = randomPoints(m, 3001, 17);
  for (int threads : {1, 4, 0}) {
    const std::vector<ClosestPoint> all = q.queryAll(P, threads);
    ASSERT_EQ(all.size(), size_t(P.rows()));
    for (int i = 0; i < P.rows(); ++i) {
      const ClosestPoint r = q.query(P.row(i).transpose());
      ASSERT_EQ(all[i].face, r.face) << "threads " << threads << " point " << i;
      ASSERT_EQ(all[i].point, r.point);
      ASSERT_EQ(all[i].barycentric, r.barycentric);
      ASSERT_EQ(all[i].normal, r.normal);
      ASSERT_EQ(all[i].distance, r.distance);
    }
  }
  EXPECT_TRUE(q.queryAll(MatrixX3d(0, 3), 4).empty());
}

// A hint only bounds the search: any face, near or far, gives the exact distance (and the
// point, but where several faces are equally close); none (-1, out of range) is a plain query.
TEST(ClosestPoint, HintsNeverChangeTheDistance) {
  for (const TestMesh& m : testMeshes()) {
    SCOPED_TRACE(m.name);
    const ClosestPointQuery q(m.V, m.F);
    const double diag = q.diagonal();
    const MatrixX3d P = randomPoints(m, 400, 23);
    std::mt19937 rng(29);
    std::uniform_int_distribution<int> face(0, int(m.F.rows()) - 1);
    std::vector<ClosestPoint> hints(P.rows());
    for (int i = 0; i < P.rows(); ++i) {
      const Vector3d p = P.row(i);
      const ClosestPoint plain = q.query(p);
      const int kinds[] = {plain.face, face(rng), -1, int(m.F.rows())};
      for (int hint : kinds) {
        const ClosestPoint r = q.query(p, hint);
        ASSERT_NEAR(r.distance, plain.distance, 1e-12 * diag) << "point " << i << " hint " << hint;
        expectConsistent(q, p, r, m.name + " hinted point " + std::to_string(i));
      }
      hints[i].face = face(rng);
    }
    const std::vector<ClosestPoint> all = q.queryAll(P, 2, hints);
    for (int i = 0; i < P.rows(); ++i)
      ASSERT_NEAR(all[i].distance, q.query(P.row(i).transpose()).distance, 1e-12 * diag);
  }
}

TEST(ClosestPoint, VertexNormalsOfAFlatGridPointUp) {
  const TestMesh m = perturbedGrid(10, 0.3, 0.0, 6);  // planar, counter-clockwise faces
  const ClosestPointQuery q(m.V, m.F);
  for (int i = 0; i < q.vertexNormals().rows(); ++i)
    EXPECT_NEAR((q.vertexNormals().row(i) - Eigen::RowVector3d(0, 0, 1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((q.query(Vector3d(0.5, 0.5, -3)).normal - Vector3d(0, 0, 1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(q.diagonal(), boundingBoxDiagonal(m.V), 0.0);
}

TEST(ClosestPoint, RejectsBadInput) {
  const TestMesh m = perturbedGrid(5, 0.0, 0.0, 8);
  EXPECT_THROW(ClosestPointQuery(MatrixX3d(0, 3), MatrixX3i(0, 3)), std::runtime_error);
  EXPECT_THROW(ClosestPointQuery(m.V, MatrixX3i(0, 3)), std::runtime_error);
  MatrixX3i badF = m.F;
  badF(3, 1) = int(m.V.rows());
  EXPECT_THROW(ClosestPointQuery(m.V, badF), std::runtime_error);
  MatrixX3d badV = m.V;
  badV(2, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(ClosestPointQuery(badV, m.F), std::runtime_error);
  const ClosestPointQuery q(m.V, m.F);
  EXPECT_THROW(q.query(Vector3d(std::numeric_limits<double>::infinity(), 0, 0)),
               std::runtime_error);
}

}  // namespace
}  // namespace flatfit
