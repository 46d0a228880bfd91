#include "flatfit/metrics.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdlib>

#include "flatfit/closest_point.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

using test::grid;
using test::TriMesh;

MatrixX2d planarPattern(const MatrixX3d& V, double scale = 1.0) { return scale * V.leftCols<2>(); }

TEST(Metrics, FlatSheetWithItsOwnCoordinatesIsExact) {
  const TriMesh m = grid(8, 6, 2.0);
  const Patch P = makePatch(m.V, m.F);
  const ClosestPointQuery onP(P.V, P.F);
  const Metrics r = evaluateResult(P, onP, m.V, planarPattern(m.V), m.F);
  EXPECT_EQ(r.maxStrain, 0.0);
  EXPECT_EQ(r.meanStrain, 0.0);
  EXPECT_NEAR(r.shape.meanOverDiagonal, 0.0, 1e-15);
  EXPECT_NEAR(r.shape.maxPToM, 0.0, 1e-15);
  EXPECT_EQ(r.boundaryGap, 0.0);
  EXPECT_TRUE(r.pattern.valid());
}

TEST(Metrics, ScaledPatternGivesUniformStrain) {
  const TriMesh m = grid(8, 6, 2.0);
  const Patch P = makePatch(m.V, m.F);
  const ClosestPointQuery onP(P.V, P.F);
  const Metrics r = evaluateResult(P, onP, m.V, planarPattern(m.V, 1.0 / 1.02), m.F);
  EXPECT_NEAR(r.maxStrain, 0.02, 1e-12);
  for (int e = 0; e < r.edgeStrain.size(); ++e) EXPECT_NEAR(r.edgeStrain[e], 0.02, 1e-12);
}

TEST(Metrics, ShapeErrorOfAnOffsetSheetIsTheOffset) {
  const TriMesh m = grid(10, 10, 1.0);
  const Patch P = makePatch(m.V, m.F);
  const ClosestPointQuery onP(P.V, P.F);
  MatrixX3d V = m.V;
  V.col(2).array() += 0.01;
  const ShapeError s = shapeError(V, m.F, P, onP);
  EXPECT_NEAR(s.mean, 0.01, 1e-12);
  EXPECT_NEAR(s.meanOverDiagonal, 0.01 / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(s.maxMToP, 0.01, 1e-12);
  EXPECT_NEAR(s.maxPToM, 0.01, 1e-12);
}

TEST(Metrics, MixedVoronoiAreasSumToTheSurfaceArea) {
  const Patch P = test::loadSample("cap_hemisphere_bff.obj");
  const Eigen::VectorXd A = mixedVoronoiAreas(P.V, P.F);
  EXPECT_NEAR(A.sum(), surfaceArea(P.V, P.F), 1e-12 * surfaceArea(P.V, P.F));
  EXPECT_GT(A.minCoeff(), 0.0);
}

TEST(Metrics, BoundaryGapMeasuresMovedBoundaryVertex) {
  const TriMesh m = grid(4, 4);
  const Patch P = makePatch(m.V, m.F);
  MatrixX3d V = m.V;
  V.row(P.topology.boundaryLoop[3]) += Eigen::RowVector3d(0, 0, 0.1);
  EXPECT_NEAR(boundaryGap(P, V, m.F), 0.1, 1e-15);
}

TEST(Metrics, FlippedTriangleIsAFold) {
  const TriMesh m = grid(4, 4);
  MatrixX2d U = planarPattern(m.V);
  U.row(6) = Eigen::RowVector2d(0.6, 0.6);  // interior vertex pushed over its neighbours
  const PatternValidity v = checkPattern(U, m.F);
  EXPECT_GT(v.flipped, 0);
  EXPECT_TRUE(v.overlaps);
  EXPECT_FALSE(v.valid());
}

TEST(Metrics, MirroredPatternIsAllFlipped) {
  const TriMesh m = grid(3, 3);
  MatrixX2d U = planarPattern(m.V);
  U.col(0) *= -1;
  const PatternValidity v = checkPattern(U, m.F);
  EXPECT_EQ(v.flipped, m.F.rows());
  EXPECT_FALSE(v.overlaps);
}

TEST(Metrics, DegenerateTriangleIsCounted) {
  const TriMesh m = grid(2, 1);
  MatrixX2d U = planarPattern(m.V);
  U.row(1) = 0.5 * (U.row(0) + U.row(2));  // middle bottom vertex onto the bottom line: still fine
  U.row(4) = U.row(1);                     // top middle onto bottom middle: two triangles collapse
  EXPECT_GT(checkPattern(U, m.F).degenerate, 0);
}

TEST(Metrics, StripWoundPastAFullTurnOverlapsWithoutFlips) {
  // A strip of positive triangles along a spiral of 1.25 turns: locally fine, globally overlapping.
  TriMesh m = grid(60, 1);
  MatrixX2d U(m.V.rows(), 2);
  for (int v = 0; v < m.V.rows(); ++v) {
    const double t = m.V(v, 0) * 2.5 * M_PI, r = 1.0 - 0.2 * m.V(v, 1) + 0.02 * t;
    U.row(v) << r * std::cos(t), r * std::sin(t);
  }
  const PatternValidity v = checkPattern(U, m.F);
  EXPECT_EQ(v.flipped, 0);
  EXPECT_EQ(v.degenerate, 0);
  EXPECT_TRUE(v.overlaps);
  // The same strip over 0.9 turns does not overlap.
  for (int v = 0; v < m.V.rows(); ++v) {
    const double t = m.V(v, 0) * 1.8 * M_PI, r = 1.0 - 0.2 * m.V(v, 1);
    U.row(v) << r * std::cos(t), r * std::sin(t);
  }
  EXPECT_FALSE(checkPattern(U, m.F).overlaps);
}

TEST(Metrics, RejectsMismatchedPattern) {
  const TriMesh m = grid(2, 2);
  const Patch P = makePatch(m.V, m.F);
  const ClosestPointQuery onP(P.V, P.F);
  EXPECT_THROW(evaluateResult(P, onP, m.V, MatrixX2d::Zero(3, 2), m.F), std::invalid_argument);
}

}  // namespace
}  // namespace flatfit

namespace flatfit {
namespace {

// One triangle: pattern (0,0), (1,0), (0.3,0.8) mapped by the 3x2 map A into 3D.
struct MappedTriangle {
  MatrixX3d V;
  MatrixX2d U;
  MatrixX3i F;
};

MappedTriangle mapped(const Eigen::Matrix<double, 3, 2>& A) {
  MappedTriangle t;
  t.U.resize(3, 2);
  t.U << 0, 0, 1, 0, 0.3, 0.8;
  t.V = (t.U * A.transpose()).eval();
  t.F.resize(1, 3);
  t.F << 0, 1, 2;
  return t;
}

// A map with singular values 1.1 and 0.95 (a rotation after a diagonal stretch, then into 3D):
// the principal strain is 0.1 whatever the rotations and wherever the triangle sits.
TEST(PrincipalStrain, OfKnownMapsIsTheirLargestStretchOrCompression) {
  const double angles[][2] = {{0, 0}, {0.4, 1.1}, {2.0, -0.7}};
  for (const auto& a : angles) {
    Eigen::Matrix2d R, Q;
    R << std::cos(a[0]), -std::sin(a[0]), std::sin(a[0]), std::cos(a[0]);
    Q << std::cos(a[1]), -std::sin(a[1]), std::sin(a[1]), std::cos(a[1]);
    const Eigen::Matrix2d S = R * Eigen::Vector2d(1.1, 0.95).asDiagonal() * Q;
    const Eigen::Matrix<double, 3, 2> frame =
        (Eigen::Matrix<double, 3, 2>() << 0.6, 0, 0, 1, 0.8, 0).finished();  // orthonormal columns
    MappedTriangle t = mapped(frame * S);
    t.V.rowwise() += Eigen::RowVector3d(5, -2, 7);
    t.U.rowwise() += Eigen::RowVector2d(-3, 4);
    EXPECT_NEAR(trianglePrincipalStrains(t.V, t.U, t.F)[0], 0.1, 1e-12);
  }
  const Eigen::Matrix<double, 3, 2> compress = (Eigen::Matrix<double, 3, 2>() << 1, 0, 0, 0.9, 0, 0).finished();
  const MappedTriangle c = mapped(compress);
  EXPECT_NEAR(trianglePrincipalStrains(c.V, c.U, c.F)[0], 0.1, 1e-12);
  MappedTriangle flat = mapped(Eigen::Matrix<double, 3, 2>::Identity());
  EXPECT_NEAR(trianglePrincipalStrains(flat.V, flat.U, flat.F)[0], 0, 1e-15);
  flat.U.row(2) = flat.U.row(1);  // zero-area pattern triangle
  EXPECT_EQ(trianglePrincipalStrains(flat.V, flat.U, flat.F)[0], HUGE_VAL);
}

// The edge measure lets a sliver hide its stretch: a 3D triangle with edges 11.58, 5.52, 7.08
// cut from a pattern triangle with edges 12.05, 5.28, 6.77 (a pattern area of 0.34 for a 3D area
// of 14.3) has every edge within 5 %, and a principal strain many times that. The principal
// strain bounds every edge's strain.
TEST(PrincipalStrain, SeesTheSliverThatEdgesHide) {
  const auto place = [](double ab, double bc, double ca) {  // a triangle with these edge lengths
    const double x = (ab * ab + ca * ca - bc * bc) / (2 * ab);
    return std::array<Eigen::Vector2d, 3>{Eigen::Vector2d(0, 0), Eigen::Vector2d(ab, 0),
                                          Eigen::Vector2d(x, std::sqrt(std::max(0.0, ca * ca - x * x)))};
  };
  const auto p3 = place(11.58, 5.52, 7.08);
  MatrixX3d V(3, 3);
  for (int k = 0; k < 3; ++k) V.row(k) << p3[k].x(), p3[k].y(), 0;
  MatrixX2d U(3, 2);
  U << 0, 0, 12.05, 0, 6.77, 0.0564;  // edges 12.05, 5.28, 6.77: area 0.34
  MatrixX3i F(1, 3);
  F << 0, 1, 2;
  const Eigen::VectorXd edges = edgeStrains(V, U, uniqueEdges(F));
  EXPECT_LE(edges.maxCoeff(), 0.05);
  const double principal = trianglePrincipalStrains(V, U, F)[0];
  EXPECT_GT(principal, 10.0);
  EXPECT_NEAR(patternAreas(U, F)[0], 0.34, 0.05);
  // Random triangles: the principal strain is at least every edge's.
  std::srand(3);
  for (int trial = 0; trial < 200; ++trial) {
    for (int k = 0; k < 3; ++k) {
      V.row(k) = Eigen::RowVector3d::Random();
      U.row(k) = Eigen::RowVector2d::Random();
    }
    EXPECT_GE(trianglePrincipalStrains(V, U, F)[0] + 1e-12, edgeStrains(V, U, uniqueEdges(F)).maxCoeff());
  }
}

TEST(PrincipalStrain, MetricsReportTheMaxTheAreaMeanAndTheAreaOverALimit) {
  const test::TriMesh g = test::grid(4, 4);
  const Patch P = makePatch(g.V, g.F);
  const ClosestPointQuery onP(P.V, P.F);
  MatrixX2d U = g.V.leftCols<2>();
  U.col(0) /= 1.02;  // 2 % stretch along x everywhere: principal 2 %, edges at most 2 %
  const Metrics m = evaluateResult(P, onP, g.V, U, g.F);
  EXPECT_NEAR(m.maxPrincipalStrain, 0.02, 1e-12);
  EXPECT_NEAR(m.meanPrincipalStrain, 0.02, 1e-12);
  EXPECT_NEAR(m.areaFractionOver(0.01), 1.0, 1e-12);
  EXPECT_EQ(m.areaFractionOver(0.05), 0.0);
  EXPECT_NEAR(m.maxStrain, 0.02, 1e-12);
}

}  // namespace
}  // namespace flatfit
