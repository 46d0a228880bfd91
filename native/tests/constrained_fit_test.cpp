// Tests of the strain-constrained fitting (constrained_fit.h): from a feasible pair it moves M
// toward P without ever leaving the strain limit, keeps M's boundary and D's orientation, is
// deterministic, and leaves a developable input where it is.
#include "flatfit/constrained_fit.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "flatfit/closest_point.h"
#include "flatfit/metrics.h"
#include "flatfit/pipeline.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

FitResult flMesh(const Patch& P) {
  FitOptions o;
  o.method = "fl";
  return fit(P, o);
}

TEST(ConstrainedFit, MovesTheFlMeshTowardPWithinTheLimit) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  const ClosestPointQuery onP(P.V, P.F);
  const FitResult fl = flMesh(P);
  ConstrainedFitOptions o;
  o.maxStrain = 0.01;
  const ConstrainedFitResult r = fitWithinStrain(P, onP, fl.V, fl.U, o);
  const Metrics before = evaluateResult(P, onP, fl.V, fl.U, P.F);
  const Metrics after = evaluateResult(P, onP, r.V, r.U, P.F);
  EXPECT_LT(after.maxStrain, (1 - o.margin) * o.maxStrain);
  EXPECT_NEAR(after.maxStrain, r.maxStrain, 1e-12);
  EXPECT_LT(r.fit, r.initialFit);
  // Measured: E / diagonal 0.0126 (FL mesh) -> 0.00041.
  EXPECT_LT(after.shape.meanOverDiagonal, 0.2 * before.shape.meanOverDiagonal);
  EXPECT_TRUE(after.pattern.valid());
  EXPECT_GT(r.iterations, 0);
  for (int b : P.topology.boundaryLoop) EXPECT_EQ(r.V.row(b), P.V.row(b));
  for (int f = 0; f < P.numFaces(); ++f) {
    const auto area = [&](const MatrixX2d& U) {
      const Eigen::Vector2d a = U.row(P.F(f, 1)) - U.row(P.F(f, 0));
      const Eigen::Vector2d b = U.row(P.F(f, 2)) - U.row(P.F(f, 0));
      return a.x() * b.y() - a.y() * b.x();
    };
    ASSERT_GT(area(fl.U) * area(r.U), 0) << "triangle " << f << " of D flipped";
  }
  // No pleats: a triangle of M that faced like P's is not turned against it (the fold guard
  // measures against the closest points' normals, so allow it to stand on edge).
  const auto normal = [&](const MatrixX3d& V, int f) {
    const Eigen::Vector3d a = V.row(P.F(f, 1)) - V.row(P.F(f, 0));
    const Eigen::Vector3d b = V.row(P.F(f, 2)) - V.row(P.F(f, 0));
    return a.cross(b).normalized();
  };
  for (int f = 0; f < P.numFaces(); ++f)
    if (normal(fl.V, f).dot(normal(P.V, f)) > 0)
      EXPECT_GT(normal(r.V, f).dot(normal(P.V, f)), -0.1) << "triangle " << f << " of M folded";
  const ConstrainedFitResult again = fitWithinStrain(P, onP, fl.V, fl.U, o);
  EXPECT_EQ(again.V, r.V);  // bitwise
  EXPECT_EQ(again.U, r.U);
}

TEST(ConstrainedFit, LeavesADevelopableInputOnP) {
  const Patch P = test::loadSample("dev_half_cylinder_cgal.obj");
  const ClosestPointQuery onP(P.V, P.F);
  const FitResult fl = flMesh(P);
  ConstrainedFitOptions o;
  const ConstrainedFitResult r = fitWithinStrain(P, onP, fl.V, fl.U, o);
  const Metrics m = evaluateResult(P, onP, r.V, r.U, P.F);
  EXPECT_LT(m.shape.meanOverDiagonal, 1e-6);
  EXPECT_LT(m.maxStrain, 1e-6);
  EXPECT_TRUE(m.pattern.valid());
}

// With the principal barrier every triangle, not only every edge, stays inside the limit all the
// way, and the fit still moves toward P (from the FL mesh: zero strain in every triangle).
TEST(ConstrainedFit, PrincipalBarrierKeepsEveryTriangleWithinTheLimit) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  const ClosestPointQuery onP(P.V, P.F);
  const FitResult fl = flMesh(P);
  ConstrainedFitOptions o;
  o.maxStrain = 0.01;
  const ConstrainedFitResult edges = fitWithinStrain(P, onP, fl.V, fl.U, o);
  o.principal = true;
  const ConstrainedFitResult r = fitWithinStrain(P, onP, fl.V, fl.U, o);
  const Metrics before = evaluateResult(P, onP, fl.V, fl.U, P.F);
  const Metrics after = evaluateResult(P, onP, r.V, r.U, P.F);
  const Metrics edgesOnly = evaluateResult(P, onP, edges.V, edges.U, P.F);
  EXPECT_LT(after.maxPrincipalStrain, (1 - o.margin) * o.maxStrain);
  EXPECT_EQ(after.maxPrincipalStrain, r.maxPrincipalStrain);
  EXPECT_LT(after.shape.meanOverDiagonal, 0.5 * before.shape.meanOverDiagonal);
  EXPECT_TRUE(after.pattern.valid());
  for (int b : P.topology.boundaryLoop) EXPECT_EQ(r.V.row(b), P.V.row(b));
  // The edge barrier alone lets triangles past the limit that the principal one keeps within.
  EXPECT_GT(edgesOnly.maxPrincipalStrain, o.maxStrain);
}

TEST(ConstrainedFit, RefusesAStartOutsideTheLimit) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  const ClosestPointQuery onP(P.V, P.F);
  const FitResult fl = flMesh(P);
  ConstrainedFitOptions o;
  o.maxStrain = 0.01;
  MatrixX2d U = fl.U * 1.05;  // every edge 4.8 % short in 3D
  EXPECT_THROW(fitWithinStrain(P, onP, fl.V, U, o), std::invalid_argument);
  MatrixX3d V = fl.V;
  V.row(P.topology.boundaryLoop[0]).array() += 1e-3;
  EXPECT_THROW(fitWithinStrain(P, onP, V, fl.U, o), std::invalid_argument);
}

}  // namespace
}  // namespace flatfit
