#include "flatfit/isometric_fit.h"

#include <gtest/gtest.h>

#include "flatfit/closest_point.h"
#include "flatfit/fast_projection.h"
#include "flatfit/fl_mesh.h"
#include "flatfit/layout.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

Eigen::VectorXd patternLengths(const MatrixX2d& U, const MatrixX2i& E) {
  Eigen::VectorXd l(E.rows());
  for (int e = 0; e < E.rows(); ++e) l[e] = (U.row(E(e, 0)) - U.row(E(e, 1))).norm();
  return l;
}

TEST(IsometricFit, DevelopableInputIsReproduced) {
  // A cylinder piece is its own flattenable mesh: fitting must leave it (almost) where it is.
  const auto m = test::cylinderPiece(16, 10, 1.0, 2.0);
  const Patch P = makePatch(m.V, m.F);
  const ClosestPointQuery onP(P.V, P.F);
  const MatrixX2d U = layoutPattern(P.V, P.F).U;
  const IsometricFitResult r = fitIsometric(P, onP, P.V, U);
  EXPECT_LT(r.error, 1e-9);
  EXPECT_LT(maxEdgeStrain(r.V, P.topology.edges, patternLengths(U, P.topology.edges)), 1e-6);
}

TEST(IsometricFit, BringsTheFlMeshCloserToPWithinTheTolerance) {
  const Patch P = test::loadSample("garment_tshirt_front_diffavatar.obj");
  const ClosestPointQuery onP(P.V, P.F);
  const FlMeshResult fl = makeFlattenable(P);
  const MatrixX2d U = layoutPattern(fl.V, P.F).U;
  IsometricFitOptions o;
  const IsometricFitResult r = fitIsometric(P, onP, fl.V, U, o);
  EXPECT_LT(r.error, 0.5 * r.initialError);  // clearly closer (measured: about 10x)
  EXPECT_LE(r.maxStrain, o.strainTolerance);
  EXPECT_LE(maxEdgeStrain(r.V, P.topology.edges, patternLengths(U, P.topology.edges)), o.strainTolerance);
  // The returned state is the best one seen.
  for (double e : r.errorHistory) EXPECT_GE(e, r.error - 1e-15);
}

TEST(IsometricFit, ForceDrivesTowardTheTangentPlane) {
  // A flat sheet lifted by 0.05 with no constraint violation: the fitting force alone must pull
  // it down onto P (the sign of Eq. 4), keeping its edge lengths.
  const auto m = test::grid(10, 10);
  const Patch P = makePatch(m.V, m.F);
  const ClosestPointQuery onP(P.V, P.F);
  MatrixX3d V0 = P.V;
  V0.col(2).array() += 0.05;
  IsometricFitOptions o;
  o.boundaryWeight = 0;  // only Eq. 4 acts (on interior vertices)
  o.fitWeight = 0.05;
  const IsometricFitResult r = fitIsometric(P, onP, V0, P.V.leftCols<2>(), o);
  EXPECT_LT(r.error, 0.5 * r.initialError);
}

}  // namespace
}  // namespace flatfit
