// Tests of the strain-limited local/global fit (strain_limiting.h): where P is within reach of
// the limit it ends with every triangle inside it, M's boundary bitwise P's and M nearly P; the
// result does not depend on the frame or the unit; where the limit is out of reach it says so.
#include "flatfit/strain_limiting.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "flatfit/closest_point.h"
#include "flatfit/layout.h"
#include "flatfit/metrics.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

struct LimitedFit {
  StrainLimitResult r;
  Metrics metrics;
};

LimitedFit fitLimited(const Patch& P, double limit) {
  const ClosestPointQuery onP(P.V, P.F);
  StrainLimitOptions o;
  o.maxStrain = limit;
  const MatrixX2d U0 = layoutPattern(P.V, P.F).U;
  LimitedFit out{fitStrainLimited(P, onP, P.V, U0, o), {}};
  out.metrics = evaluateResult(P, onP, out.r.V, out.r.U, P.F);
  return out;
}

// P moved by a rotation, a uniform scale and a translation.
Patch moved(const Patch& P, double angle, double scale) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(angle, Eigen::Vector3d(0.3, 0.2, 1).normalized()).toRotationMatrix();
  MatrixX3d V = P.V * R.transpose() * scale;
  V.rowwise() += Eigen::RowVector3d(3.1, -2, 0.5) * scale;
  return makePatch(V, P.F);
}

TEST(StrainLimiting, BringsAPanelWithinReachInsideTheLimitOnItsOwnMesh) {
  const Patch P = test::loadSample("garment_tshirt_back_diffavatar.obj");
  ASSERT_GT(trianglePrincipalStrains(P.V, layoutPattern(P.V, P.F).U, P.F).maxCoeff(), 0.05);
  const LimitedFit a = fitLimited(P, 0.05);
  EXPECT_TRUE(a.r.converged);
  EXPECT_LT(a.metrics.maxPrincipalStrain, 0.98 * 0.05);
  EXPECT_NEAR(a.r.maxStrain, a.metrics.maxPrincipalStrain, 1e-12);
  EXPECT_TRUE(a.metrics.pattern.valid());
  EXPECT_LT(a.metrics.shape.meanOverDiagonal, 1e-6);
  for (int b : P.topology.boundaryLoop) EXPECT_EQ(a.r.V.row(b), P.V.row(b));  // bitwise
}

TEST(StrainLimiting, TheResultDoesNotDependOnTheFrameOrTheUnit) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  const LimitedFit a = fitLimited(P, 0.05);
  ASSERT_TRUE(a.r.converged);
  for (const auto& [angle, scale] : {std::pair{0.0, 1e-3}, std::pair{0.0, 1e3}, std::pair{0.7, 1.0}, std::pair{2.1, 7.3}}) {
    const LimitedFit b = fitLimited(moved(P, angle, scale), 0.05);
    EXPECT_TRUE(b.r.converged) << angle << " " << scale;
    const double ratio = b.metrics.shape.meanOverDiagonal / a.metrics.shape.meanOverDiagonal;
    EXPECT_LT(ratio, 1.5) << angle << " " << scale;
    EXPECT_GT(ratio, 1 / 1.5) << angle << " " << scale;
    EXPECT_LT(b.metrics.maxPrincipalStrain, 0.98 * 0.05);
  }
}

TEST(StrainLimiting, SaysSoWhereTheLimitIsOutOfReach) {
  // A hemisphere cannot be flattened within 1 % anywhere near itself.
  const LimitedFit a = fitLimited(test::loadSample("cap_hemisphere_bff.obj"), 0.01);
  EXPECT_FALSE(a.r.converged);
  EXPECT_GT(a.r.maxStrain, 0.01);
}

}  // namespace
}  // namespace flatfit
