// Tests of the principal-strain projection (principal_strain.h): from a result whose triangles
// are past the limit it reaches one whose every triangle is within it, without moving M's
// boundary or flipping D, and leaves a result already within the limit where it is.
#include "flatfit/principal_strain.h"

#include <gtest/gtest.h>

#include "flatfit/metrics.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

// A curved sheet (a cylinder piece) with its exact flat pattern squeezed by `squeeze` along u:
// every triangle is stretched by about 1 / squeeze - 1 along that direction.
struct Pair {
  MatrixX3d V;
  MatrixX2d U;
  MatrixX3i F;
  std::vector<char> fixed;
};

Pair squeezed(double squeeze) {
  const test::TriMesh flat = test::grid(12, 8, 1.0);
  const test::TriMesh bent = test::cylinderPiece(12, 8, 1.0, 1.0);
  Pair p{bent.V, flat.V.leftCols<2>(), bent.F, {}};
  p.U.col(0) *= squeeze;
  p.fixed = buildTopology(static_cast<int>(p.V.rows()), p.F).isBoundaryVertex;
  return p;
}

TEST(PrincipalStrainProjection, BringsEveryTriangleWithinTheLimit) {
  const Pair p = squeezed(0.97);  // 3 % stretch, against a 2 % limit
  ASSERT_GT(trianglePrincipalStrains(p.V, p.U, p.F).maxCoeff(), 0.025);
  PrincipalStrainOptions o;
  o.maxStrain = 0.02;
  const PrincipalStrainResult r = projectPrincipalStrain(p.V, p.U, p.F, p.fixed, o);
  EXPECT_TRUE(r.converged) << r.stopReason;
  const double worst = trianglePrincipalStrains(r.V, r.U, p.F).maxCoeff();
  EXPECT_LE(worst, (1 - o.margin) * o.maxStrain);
  EXPECT_EQ(worst, r.maxStrain);
  EXPECT_GT(r.initialMaxStrain, o.maxStrain);
  EXPECT_TRUE(checkPattern(r.U, p.F).valid());
  for (Eigen::Index v = 0; v < p.V.rows(); ++v)
    if (p.fixed[v]) EXPECT_EQ(r.V.row(v), p.V.row(v)) << "boundary vertex " << v << " moved";
}

TEST(PrincipalStrainProjection, LeavesAPairWithinTheLimitAlone) {
  const Pair p = squeezed(0.99);  // 1 % against 5 %
  PrincipalStrainOptions o;
  o.maxStrain = 0.05;
  const PrincipalStrainResult r = projectPrincipalStrain(p.V, p.U, p.F, p.fixed, o);
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(r.V, p.V);
  EXPECT_EQ(r.U, p.U);
}

TEST(PrincipalStrainProjection, RejectsBadInput) {
  Pair p = squeezed(1.0);
  EXPECT_THROW(projectPrincipalStrain(p.V, p.U, p.F, {}), std::invalid_argument);
  p.U.row(p.F(0, 1)) = p.U.row(p.F(0, 0));  // a zero-area pattern triangle
  EXPECT_THROW(projectPrincipalStrain(p.V, p.U, p.F, p.fixed), std::invalid_argument);
}

}  // namespace
}  // namespace flatfit
