// Tests of the boundary contact barrier (boundary_contact.h): zero on the input, also around
// sharp corners; growing without bound as two parts of the outline meet; its gradient matches
// finite differences.
#include "flatfit/boundary_contact.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <numeric>

namespace flatfit {
namespace {

// A "U": two arms of width 1 and height 4 joined at the bottom, the gap between them `gap`
// wide; 3 vertices per unit length along the outline (counter-clockwise).
MatrixX2d horseshoe(double gap, std::vector<int>& loop) {
  const std::vector<Eigen::Vector2d> corners = {
      {0, 0}, {2 + gap, 0}, {2 + gap, 4}, {1 + gap, 4}, {1 + gap, 1}, {1, 1}, {1, 4}, {0, 4}};
  std::vector<Eigen::Vector2d> points;
  for (std::size_t c = 0; c < corners.size(); ++c) {
    const Eigen::Vector2d a = corners[c], b = corners[(c + 1) % corners.size()];
    const int steps = std::max(1, static_cast<int>(std::lround(3 * (b - a).norm())));
    for (int k = 0; k < steps; ++k) points.push_back(a + (b - a) * k / steps);
  }
  MatrixX2d U(points.size(), 2);
  for (std::size_t i = 0; i < points.size(); ++i) U.row(i) = points[i];
  loop.resize(points.size());
  std::iota(loop.begin(), loop.end(), 0);
  return U;
}

// The inner vertices of the right arm (x = 1 + gap, 1 < y < 4).
std::vector<int> rightArmInside(const MatrixX2d& U, double gap) {
  std::vector<int> arm;
  for (int v = 0; v < U.rows(); ++v)
    if (std::abs(U(v, 0) - (1 + gap)) < 1e-12 && U(v, 1) > 1 + 1e-9 && U(v, 1) < 4 - 1e-9) arm.push_back(v);
  return arm;
}

TEST(BoundaryContact, CostsNothingOnTheInputAndRisesAsTheArmsMeet) {
  std::vector<int> loop;
  const double gap = 1;
  const MatrixX2d U0 = horseshoe(gap, loop);
  const BoundaryContact contact(loop, U0);
  EXPECT_EQ(contact.value(U0), 0.0);  // corners included: neighbours there start inside dhat
  const std::vector<int> arm = rightArmInside(U0, gap);
  ASSERT_FALSE(arm.empty());
  double last = 0;
  for (double closed : {0.97, 0.98, 0.99, 0.999}) {  // dhat: 0.1 / 3
    MatrixX2d U = U0;
    for (int v : arm) U(v, 0) -= closed * gap;  // the right arm's inner side toward the left arm
    const double value = contact.value(U);
    EXPECT_GT(value, last) << closed;
    last = value;
  }
  MatrixX2d touching = U0;
  for (int v : arm) touching(v, 0) -= gap;
  EXPECT_EQ(contact.value(touching), std::numeric_limits<double>::infinity());
}

TEST(BoundaryContact, GradientMatchesFiniteDifferences) {
  std::vector<int> loop;
  const double gap = 1;
  const MatrixX2d U0 = horseshoe(gap, loop);
  const BoundaryContact contact(loop, U0);
  MatrixX2d U = U0;
  const std::vector<int> arm = rightArmInside(U0, gap);
  for (std::size_t k = 0; k < arm.size(); ++k) U(arm[k], 0) -= (0.975 + 0.001 * k) * gap;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(2 * U.rows());
  std::vector<Eigen::Matrix2d> block(U.rows(), Eigen::Matrix2d::Zero());
  contact.addDerivatives(U, g, 0, block);
  ASSERT_GT(g.norm(), 0);
  const double h = 1e-7;
  for (int v = 0; v < U.rows(); ++v)
    for (int c = 0; c < 2; ++c) {
      MatrixX2d plus = U, minus = U;
      plus(v, c) += h;
      minus(v, c) -= h;
      const double fd = (contact.value(plus) - contact.value(minus)) / (2 * h);
      EXPECT_NEAR(g[2 * v + c], fd, 1e-5 * (1 + std::abs(fd))) << v << " " << c;
    }
  for (const Eigen::Matrix2d& b : block) EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(b).eigenvalues().minCoeff(), -1e-12);
}

}  // namespace
}  // namespace flatfit
