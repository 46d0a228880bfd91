// Global planar layout (LSCM + scale + ARAP): exact on planar input, valid on curved input.
#include "flatfit/layout.h"

#include <gtest/gtest.h>

#include <cmath>

#include "test_meshes.h"

namespace flatfit {
namespace {

// A planar sample (z = 0) comes back up to a rigid motion. The layout is counter-clockwise for
// the face orientation, so where the sample's faces are clockwise seen from +z it is the mirror
// image: compare with y flipped then.
TEST(Layout, ReproducesAPlanarPatternUpToARigidMotion) {
  const Patch P = test::loadSample("dev_tshirt_front_pattern_flat.obj");
  const LayoutResult D = layoutPattern(P.V, P.F);
  EXPECT_EQ(D.flippedTriangles, 0);
  EXPECT_LE(D.maxStrain, 1e-9);
  MatrixX2d A = P.V.leftCols<2>();
  const PatternStrain asGiven = patternStrain(P.V, A, P.F);
  if (asGiven.flippedTriangles == P.numFaces()) A.col(1) *= -1;
  ASSERT_EQ(patternStrain(P.V, A, P.F).flippedTriangles, 0);
  const Eigen::RowVector2d ca = A.colwise().mean(), cu = D.U.colwise().mean();
  const Eigen::Matrix2d M = (A.rowwise() - ca).transpose() * (D.U.rowwise() - cu);
  const double phi = std::atan2(M(1, 0) - M(0, 1), M(0, 0) + M(1, 1));
  Eigen::Matrix2d R;
  R << std::cos(phi), -std::sin(phi), std::sin(phi), std::cos(phi);
  const MatrixX2d moved = ((D.U.rowwise() - cu) * R.transpose()).rowwise() + ca;
  EXPECT_LE((moved - A).rowwise().norm().maxCoeff() / P.diagonal(), 1e-9);
}

// A non-flattenable patch still gets a valid, roughly isometric pattern.
TEST(Layout, GeneralFlatteningHasNoFlips) {
  const Patch P = test::loadSample("garment_dress_front_diffavatar.obj");
  const LayoutResult D = layoutPattern(P.V, P.F);
  EXPECT_EQ(D.flippedTriangles, 0);
  EXPECT_GT(D.iterations, 0);
  EXPECT_LT(D.meanStrain, 0.05);
  const PatternStrain s = patternStrain(P.V, D.U, P.F);
  EXPECT_EQ(s.maxStrain, D.maxStrain);
}

TEST(Layout, RejectsBadInput) {
  const test::TriMesh m = test::grid(2, 2);
  MatrixX3i F = m.F;
  F(0, 0) = 42;
  EXPECT_THROW(layoutPattern(m.V, F), std::invalid_argument);
  MatrixX3d V = m.V;
  V.row(1) = V.row(0);  // zero-area face
  EXPECT_THROW(layoutPattern(V, m.F), std::invalid_argument);
}

}  // namespace
}  // namespace flatfit
