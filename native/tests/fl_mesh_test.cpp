// Angle sums, their Jacobian and FL-mesh processing (paper Eq. 1; the FL result must unfold
// isometrically with layoutPattern).
#include "flatfit/fl_mesh.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "flatfit/angle_sum.h"
#include "flatfit/layout.h"
#include "flatfit/metrics.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

constexpr double kTwoPi = 6.283185307179586;

double maxInteriorDefect(const Patch& P, const MatrixX3d& V) {
  const Eigen::VectorXd theta = angleSums(V, P.F);
  double m = 0;
  for (int v : P.topology.interiorVertices) m = std::max(m, std::abs(kTwoPi - theta[v]));
  return m;
}

TEST(AngleSum, PlanarGridInteriorIsTwoPi) {
  const test::TriMesh m = test::grid(6, 5);
  const Patch P = makePatch(m.V, m.F);
  EXPECT_LT(maxInteriorDefect(P, P.V), 1e-14);
  const Eigen::VectorXd theta = angleSums(P.V, P.F);
  EXPECT_NEAR(theta.sum(), M_PI * P.numFaces(), 1e-11);  // each triangle's angles sum to pi
}

// Directional derivatives J d against central differences, on sample meshes and random d.
TEST(AngleSum, JacobianMatchesCentralDifferences) {
  for (const char* name : {"animal_spot_side.obj", "garment_tshirt_front_diffavatar.obj",
                           "body_torso_front_cgal_man.obj"}) {
    const Patch P = test::loadSample(name);
    const std::vector<int>& rows = P.topology.interiorVertices;
    const Eigen::SparseMatrix<double> J = angleSumJacobian(P.V, P.F, rows);
    ASSERT_EQ(J.rows(), static_cast<int>(rows.size()));
    ASSERT_EQ(J.cols(), 3 * P.numVertices());
    std::mt19937 rng(7);
    std::normal_distribution<double> normal;
    for (int trial = 0; trial < 3; ++trial) {
      MatrixX3d D(P.numVertices(), 3);
      for (int i = 0; i < D.size(); ++i) D.data()[i] = normal(rng);
      const double eps = 1e-7 * P.diagonal();
      const Eigen::VectorXd tp = angleSums(P.V + eps * D, P.F), tm = angleSums(P.V - eps * D, P.F);
      Eigen::VectorXd d(3 * P.numVertices());
      for (int v = 0; v < P.numVertices(); ++v) d.segment<3>(3 * v) = D.row(v).transpose();
      const Eigen::VectorXd analytic = J * d;
      Eigen::VectorXd numeric(rows.size());
      for (std::size_t i = 0; i < rows.size(); ++i)
        numeric[i] = (tp[rows[i]] - tm[rows[i]]) / (2 * eps);
      EXPECT_LT((analytic - numeric).norm() / analytic.norm(), 1e-5) << name;
    }
  }
}

// theta is invariant under translation, rotation and uniform scaling: J kills those motions.
TEST(AngleSum, JacobianAnnihilatesSimilarities) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  const std::vector<int>& rows = P.topology.interiorVertices;
  const Eigen::SparseMatrix<double> J = angleSumJacobian(P.V, P.F, rows);
  const int n = P.numVertices();
  Eigen::VectorXd tx(3 * n), scale(3 * n), rotz(3 * n);
  for (int v = 0; v < n; ++v) {
    tx.segment<3>(3 * v) << 1, 0, 0;
    scale.segment<3>(3 * v) = P.V.row(v).transpose();
    rotz.segment<3>(3 * v) << -P.V(v, 1), P.V(v, 0), 0;
  }
  const double typical = J.norm() / std::sqrt(static_cast<double>(rows.size()));
  EXPECT_LT((J * tx).cwiseAbs().maxCoeff(), 1e-9 * typical);
  EXPECT_LT((J * scale).cwiseAbs().maxCoeff(), 1e-9 * typical * P.diagonal());
  EXPECT_LT((J * rotz).cwiseAbs().maxCoeff(), 1e-9 * typical * P.diagonal());
}

TEST(AngleSum, RejectsBadRows) {
  const test::TriMesh m = test::grid(2, 2);
  EXPECT_THROW(angleSumJacobian(m.V, m.F, {0, 99}), std::invalid_argument);
}

void expectBoundaryBitwise(const Patch& P, const MatrixX3d& V) {
  for (int v : P.topology.boundaryLoop)
    for (int k = 0; k < 3; ++k) ASSERT_EQ(V(v, k), P.V(v, k)) << "boundary vertex " << v;
}

// FL processing converges on curved patches, leaves the boundary bitwise alone, and its result
// unfolds isometrically.
TEST(FlMesh, ConvergesAndUnfoldsIsometrically) {
  for (const char* name : {"animal_spot_side.obj", "garment_tshirt_front_diffavatar.obj",
                           "garment_tshirt_back_diffavatar.obj", "body_torso_front_cgal_man.obj"}) {
    const Patch P = test::loadSample(name);
    const FlMeshResult r = makeFlattenable(P);
    EXPECT_TRUE(r.converged) << name << ": " << r.message;
    EXPECT_LE(r.maxAngleResidual, 1e-9) << name;
    EXPECT_LE(maxInteriorDefect(P, r.V), 1e-9) << name;
    EXPECT_EQ(r.residualHistory.back(), r.maxAngleResidual);
    expectBoundaryBitwise(P, r.V);
    const LayoutResult D = layoutPattern(r.V, P.F);
    EXPECT_LE(D.maxStrain, 1e-6) << name;
    EXPECT_EQ(D.flippedTriangles, 0) << name;
    EXPECT_TRUE(checkPattern(D.U, P.F).valid()) << name;  // the torso's notch used to overlap
  }
}

// Patches where the solver used to stall (a face at the collapse guard, steps shrinking to
// nothing): a saddle and a sofa cushion cover whose corners have to fold. Both converge now and
// unfold into a valid pattern.
TEST(FlMesh, ConvergesOnSaddleAndFoldingCover) {
  for (const char* name :
       {"saddle_waist_garmentcode.obj", "furniture_sofa_cushion_cover_sofa3.obj"}) {
    const Patch P = test::loadSample(name);
    const FlMeshResult r = makeFlattenable(P);
    EXPECT_TRUE(r.converged) << name << ": " << r.message;
    EXPECT_LE(maxInteriorDefect(P, r.V), 1e-9) << name;
    expectBoundaryBitwise(P, r.V);
    const LayoutResult D = layoutPattern(r.V, P.F);
    EXPECT_LE(D.maxStrain, 1e-6) << name;
    EXPECT_TRUE(checkPattern(D.U, P.F).valid()) << name;
  }
}

// The boundary caps: no boundary angle sum reaches 2*pi (the torso front has a notch at
// 346 degrees in P, which the unconstrained solver pushed past 360).
TEST(FlMesh, BoundaryAngleSumsStayBelowTwoPi) {
  const Patch P = test::loadSample("body_torso_front_cgal_man.obj");
  const FlMeshResult r = makeFlattenable(P);
  ASSERT_TRUE(r.converged) << r.message;
  const Eigen::VectorXd theta = angleSums(r.V, P.F), theta0 = angleSums(P.V, P.F);
  const double margin = FlMeshOptions{}.boundaryAngleMargin;
  for (int b : P.topology.boundaryLoop) {
    const double cap = kTwoPi - std::min(margin, 0.5 * (kTwoPi - theta0[b]));
    EXPECT_LE(theta[b], cap + 1e-9) << "boundary vertex " << b;
  }
}

// A doubly curved cap with its boundary fixed: all its curvature must be pushed to the boundary.
// Converges, no face flips or collapses against P, and the boundary stays bitwise.
TEST(FlMesh, ConvergesOnDoublyCurvedCap) {
  const Patch P = test::loadSample("cap_paraboloid_cgal.obj");
  const FlMeshResult r = makeFlattenable(P);
  EXPECT_TRUE(r.converged) << r.message;
  EXPECT_LE(maxInteriorDefect(P, r.V), 1e-9);
  expectBoundaryBitwise(P, r.V);
  for (int f = 0; f < P.numFaces(); ++f) {
    auto cross = [&](const MatrixX3d& X) {
      const Eigen::Vector3d a = X.row(P.F(f, 0)), b = X.row(P.F(f, 1)), c = X.row(P.F(f, 2));
      return Eigen::Vector3d((b - a).cross(c - a));
    };
    const Eigen::Vector3d before = cross(P.V), after = cross(r.V);
    EXPECT_GT(before.dot(after), 0) << "face " << f << " flipped";
    EXPECT_GE(after.norm(), 0.05 * before.norm()) << "face " << f << " collapsed";
  }
  EXPECT_LE(r.maxDisplacement / P.diagonal(), 0.3);
}

TEST(FlMesh, IsDeterministic) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  const FlMeshResult a = makeFlattenable(P), b = makeFlattenable(P);
  ASSERT_EQ(a.iterations, b.iterations);
  EXPECT_TRUE((a.V.array() == b.V.array()).all());
  const LayoutResult da = layoutPattern(a.V, P.F), db = layoutPattern(b.V, P.F);
  EXPECT_TRUE((da.U.array() == db.U.array()).all());
}

// A perturbed copy of the patch (as in the shape-perturbation stage) is just another input.
TEST(FlMesh, AcceptsPerturbedPositions) {
  Patch P = test::loadSample("garment_tshirt_front_diffavatar.obj");
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 1e-3 * P.diagonal());
  for (int v : P.topology.interiorVertices)
    for (int k = 0; k < 3; ++k) P.V(v, k) += normal(rng);
  const FlMeshResult r = makeFlattenable(P);
  EXPECT_TRUE(r.converged) << r.message;
  expectBoundaryBitwise(P, r.V);
}

TEST(FlMesh, DevelopableInputsBarelyMove) {
  // Exactly developable: nothing to do.
  const Patch cyl = test::loadSample("dev_half_cylinder_cgal.obj");
  const FlMeshResult a = makeFlattenable(cyl);
  EXPECT_TRUE(a.converged);
  EXPECT_LE(a.maxDisplacement / cyl.diagonal(), 1e-6);
  // Wrapped on a cylinder: the chord error leaves defects up to 1.8e-4 rad; removing them moves
  // the interior by ~1.6e-4 of the diagonal (measured), not 1e-6.
  const Patch shirt = test::loadSample("dev_tshirt_front_on_cylinder.obj");
  const FlMeshResult b = makeFlattenable(shirt);
  EXPECT_TRUE(b.converged) << b.message;
  EXPECT_LE(b.maxDisplacement / shirt.diagonal(), 5e-4);
  expectBoundaryBitwise(shirt, b.V);
}

TEST(FlMesh, ProgressCanCancel) {
  const Patch P = test::loadSample("garment_tshirt_front_diffavatar.obj");
  const Progress stop([](const ProgressInfo&) { return false; });
  EXPECT_THROW(makeFlattenable(P, {}, stop), Cancelled);
}

}  // namespace
}  // namespace flatfit
