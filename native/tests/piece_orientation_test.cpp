// Tests of piece orientation (piece_orientation.h): the model's up runs along the pattern's +v
// for a piece seen from the front or from behind, every piece turns on its own, lengths and
// orientation stay, and a piece that faces up gets the direction away from the front view.
#include "flatfit/piece_orientation.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "test_meshes.h"

namespace flatfit {
namespace {

double correlation(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  const Eigen::VectorXd x = a.array() - a.mean(), y = b.array() - b.mean();
  return x.dot(y) / (x.norm() * y.norm());
}

MatrixX2d turned(const MatrixX2d& U, double angle) {
  return (U * Eigen::Rotation2Dd(angle).toRotationMatrix().transpose()).rowwise() + Eigen::RowVector2d(3, -1);
}

TEST(PieceOrientation, TheModelsUpIsThePatternsUpSeenFromTheFrontOrFromBehind) {
  const test::TriMesh bent = test::cylinderPiece(10, 14, 1.0, 1.0);  // y is the model's up
  const MatrixX2d flat = test::grid(10, 14).V.leftCols<2>();         // its isometric pattern
  for (bool back : {false, true})
    for (double angle : {0.0, 0.8, 2.5, -2.0}) {
      MatrixX3d V = bent.V;
      if (back) V.col(0) *= -1, V.col(2) *= -1;  // turned 180 degrees about y: its back faces us
      const MatrixX2d U0 = turned(flat, angle);
      const MatrixX2d U = orientUpright(U0, V, bent.F, Eigen::Vector3d::UnitY());
      EXPECT_GT(correlation(V.col(1), U.col(1)), 0.999) << back << " " << angle;
      // Seen from the front of the fabric: x to the right on the front, to the left on the back.
      EXPECT_GT((back ? -1 : 1) * correlation(V.col(0), U.col(0)), 0.9) << back << " " << angle;
      for (int f = 0; f < bent.F.rows(); ++f)
        EXPECT_NEAR(patternSignedArea(U, bent.F, f), patternSignedArea(U0, bent.F, f), 1e-12);
      EXPECT_NEAR((U.row(0) - U.row(150)).norm(), (U0.row(0) - U0.row(150)).norm(), 1e-12);
      EXPECT_LT((U.colwise().mean() - U0.colwise().mean()).norm(), 1e-12);  // about the centroid
    }
}

TEST(PieceOrientation, EveryPieceTurnsOnItsOwn) {
  const test::TriMesh a = test::cylinderPiece(6, 8, 1.0, 1.0);
  const int n = static_cast<int>(a.V.rows());
  MatrixX3d V(2 * n, 3);
  V << a.V, a.V.rowwise() + Eigen::RowVector3d(5, 0, 0);
  MatrixX3i F(2 * a.F.rows(), 3);
  F << a.F, a.F.array() + n;
  const MatrixX2d flat = test::grid(6, 8).V.leftCols<2>();
  MatrixX2d U(2 * n, 2);
  U << turned(flat, 1.0), turned(flat, -2.0).rowwise() + Eigen::RowVector2d(10, 0);
  const MatrixX2d out = orientUpright(U, V, F, Eigen::Vector3d::UnitY());
  for (int p = 0; p < 2; ++p)
    EXPECT_GT(correlation(V.col(1).segment(p * n, n), out.col(1).segment(p * n, n)), 0.999) << p;
}

TEST(PieceOrientation, APieceFacingUpHasTheDirectionAwayFromTheFrontViewUp) {
  test::TriMesh seat = test::grid(6, 6);  // in z = 0, facing +z
  const MatrixX2d flat = seat.V.leftCols<2>();
  // Blender (z up): away from the front view is +y.
  EXPECT_GT(correlation(seat.V.col(1), orientUpright(turned(flat, 2.0), seat.V, seat.F, Eigen::Vector3d::UnitZ()).col(1)), 0.999);
  // An OBJ (y up): the seat in y = 0 facing +y, away from the front view is -z.
  MatrixX3d V(seat.V.rows(), 3);
  V << seat.V.col(0), Eigen::VectorXd::Zero(seat.V.rows()), -seat.V.col(1);
  EXPECT_GT(correlation(-V.col(2), orientUpright(turned(flat, 2.0), V, seat.F, Eigen::Vector3d::UnitY()).col(1)), 0.999);
}

TEST(PieceOrientation, UpAxisNames) {
  EXPECT_EQ(parseUpAxis("x"), Eigen::Vector3d::UnitX());
  EXPECT_EQ(parseUpAxis("+y"), Eigen::Vector3d::UnitY());
  EXPECT_EQ(parseUpAxis("z"), Eigen::Vector3d::UnitZ());
  EXPECT_THROW(parseUpAxis("w"), std::invalid_argument);
  const test::TriMesh m = test::grid(2, 2);
  EXPECT_THROW(orientUpright(MatrixX2d::Zero(2, 2), m.V, m.F, Eigen::Vector3d::UnitY()), std::invalid_argument);
}

}  // namespace
}  // namespace flatfit
