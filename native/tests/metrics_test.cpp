#include "flatfit/metrics.h"

#include <gtest/gtest.h>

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
