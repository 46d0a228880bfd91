#include "flatfit/fast_projection.h"

#include <gtest/gtest.h>

#include <random>

#include "test_meshes.h"

namespace flatfit {
namespace {

Eigen::VectorXd restLengthsOf(const MatrixX3d& V, const MatrixX2i& E) {
  Eigen::VectorXd l(E.rows());
  for (int e = 0; e < E.rows(); ++e) l[e] = (V.row(E(e, 0)) - V.row(E(e, 1))).norm();
  return l;
}

MatrixX3d jitter(MatrixX3d V, double amount, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> d(-amount, amount);
  for (int i = 0; i < V.rows(); ++i)
    for (int k = 0; k < 3; ++k) V(i, k) += d(rng);
  return V;
}

TEST(FastProjection, JacobianMatchesFiniteDifferences) {
  const Patch P = test::loadSample("garment_tshirt_front_diffavatar.obj");
  const MatrixX2i& E = P.topology.edges;
  const Eigen::VectorXd l = restLengthsOf(P.V, E) * 1.03;
  const MatrixX3d X = jitter(P.V, 0.01 * P.diagonal() / 100, 1);
  const Eigen::SparseMatrix<double> G = edgeLengthConstraintJacobian(X, E, l);
  const Eigen::MatrixXd Gd = Eigen::MatrixXd(G);
  const double h = 1e-6 * P.diagonal();
  double worst = 0;
  for (int v = 0; v < X.rows(); v += 37)
    for (int k = 0; k < 3; ++k) {
      MatrixX3d Xp = X, Xm = X;
      Xp(v, k) += h;
      Xm(v, k) -= h;
      const Eigen::VectorXd fd = (edgeLengthConstraints(Xp, E, l) - edgeLengthConstraints(Xm, E, l)) / (2 * h);
      worst = std::max(worst, (fd - Gd.col(3 * v + k)).cwiseAbs().maxCoeff() / (1 + Gd.col(3 * v + k).cwiseAbs().maxCoeff()));
    }
  EXPECT_LT(worst, 1e-6);
}

TEST(FastProjection, ProjectsAPerturbedMeshBackUnderTheTolerance) {
  const Patch P = test::loadSample("cap_hemisphere_bff.obj");
  const MatrixX2i& E = P.topology.edges;
  const Eigen::VectorXd l = restLengthsOf(P.V, E);
  MatrixX3d X = jitter(P.V, 0.05 * l.mean(), 7);
  ASSERT_GT(maxEdgeStrain(X, E, l), 0.05);
  FastProjection proj(P.numVertices(), E, l);
  const auto out = proj.project(X, 1e-3, 50);
  EXPECT_TRUE(out.converged);
  EXPECT_LE(out.maxStrain, 1e-3);
  EXPECT_LE(out.iterations, 30);
  // A second call reuses the factorisation pattern and is a no-op within tolerance.
  EXPECT_EQ(proj.project(X, 1e-3).iterations, 0);
}

TEST(FastProjection, OnlyPullsEdgesBackIntoTheBand) {
  // With a 10 % band, a mesh whose strains are within 10 % is left alone, and a mesh stretched by
  // 15 % comes back to at most 10 % without being squeezed to zero strain.
  const Patch P = test::loadSample("garment_tshirt_front_diffavatar.obj");
  const MatrixX2i& E = P.topology.edges;
  const Eigen::VectorXd l = restLengthsOf(P.V, E);
  FastProjection proj(P.numVertices(), E, l);
  MatrixX3d X = 1.08 * P.V;
  EXPECT_EQ(proj.project(X, 0.10).iterations, 0);
  X = 1.15 * P.V;
  const auto out = proj.project(X, 0.10);
  EXPECT_TRUE(out.converged);
  EXPECT_GT(out.maxStrain, 0.05);
}

TEST(FastProjection, ActiveSetProjectsUnderTheToleranceAndMatchesTheFullSystemWhenAllAreActive) {
  const Patch P = test::loadSample("cap_hemisphere_bff.obj");
  const MatrixX2i& E = P.topology.edges;
  const Eigen::VectorXd l = restLengthsOf(P.V, E);
  const MatrixX3d X0 = jitter(P.V, 0.05 * l.mean(), 11);
  // Active set: converges under the band; edges that started well inside it were free to move.
  MatrixX3d X = X0;
  FastProjection active(P.numVertices(), E, l);
  const auto out = active.project(X, 0.02, 50, 0.5);
  EXPECT_TRUE(out.converged);
  EXPECT_LE(out.maxStrain, 0.02);
  // A free fraction so small that every stretched edge is active gives the full system's step.
  MatrixX3d A = X0, B = X0;
  FastProjection all(P.numVertices(), E, l), tiny(P.numVertices(), E, l);
  all.project(A, 0.02, 1, 0);
  tiny.project(B, 0.02, 1, 1e-12);
  EXPECT_LT((A - B).cwiseAbs().maxCoeff(), 1e-9 * l.mean());
}

TEST(FastProjection, RejectsZeroRestLength) {
  const auto m = test::grid(2, 2);
  const Patch P = makePatch(m.V, m.F);
  Eigen::VectorXd l = Eigen::VectorXd::Ones(P.topology.numEdges());
  l[3] = 0;
  EXPECT_THROW(FastProjection(P.numVertices(), P.topology.edges, l), std::invalid_argument);
}

}  // namespace
}  // namespace flatfit
