#include "flatfit/triangle_map.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace flatfit {

TriangleMap triangleMap(const MatrixX3d& V, const MatrixX2d& U, int a, int b, int c) {
  TriangleMap m;
  Eigen::Matrix2d W;
  W.col(0) = (U.row(b) - U.row(a)).transpose();
  W.col(1) = (U.row(c) - U.row(a)).transpose();
  const double det = W.determinant();
  if (!(std::abs(det) > 0)) return m;
  m.valid = true;
  m.Winv << W(1, 1), -W(0, 1), -W(1, 0), W(0, 0);
  m.Winv /= det;
  Eigen::Matrix<double, 3, 2> X;
  X.col(0) = (V.row(b) - V.row(a)).transpose();
  X.col(1) = (V.row(c) - V.row(a)).transpose();
  m.J = X * m.Winv;
  // Eigenvalues of C = J^T J: the smaller one as det C / the larger (no cancellation).
  const double aa = m.J.col(0).squaredNorm(), bb = m.J.col(1).squaredNorm(), ab = m.J.col(0).dot(m.J.col(1));
  const double half = 0.5 * std::hypot(aa - bb, 2 * ab);
  m.lambda[0] = 0.5 * (aa + bb) + half;
  m.lambda[1] = m.lambda[0] > 0 ? m.J.col(0).cross(m.J.col(1)).squaredNorm() / m.lambda[0] : 0;
  if (half > 1e-14 * std::max(1.0, m.lambda[0])) {
    const Eigen::Vector2d u(ab, m.lambda[0] - aa), v(m.lambda[0] - bb, ab);
    m.q[0] = (u.squaredNorm() > v.squaredNorm() ? u : v).normalized();
  } else {
    m.q[0] = Eigen::Vector2d(1, 0);  // isotropic: any basis
  }
  m.q[1] = Eigen::Vector2d(-m.q[0].y(), m.q[0].x());
  return m;
}

double TriangleMap::stretch(int k) const { return std::sqrt(std::max(lambda[k], 0.0)); }

Eigen::Matrix<double, 3, 2> TriangleMap::dLambda(int k) const { return 2 * (J * q[k]) * q[k].transpose(); }

Vector15d TriangleMap::chain(const Eigen::Matrix<double, 3, 2>& dJ) const {
  const Eigen::Matrix<double, 3, 2> dX = dJ * Winv.transpose();
  const Eigen::Matrix2d dW = -J.transpose() * dJ * Winv.transpose();
  Vector15d g;
  g.segment<3>(3) = dX.col(0);
  g.segment<3>(6) = dX.col(1);
  g.segment<3>(0) = -dX.col(0) - dX.col(1);
  g.segment<2>(11) = dW.col(0);
  g.segment<2>(13) = dW.col(1);
  g.segment<2>(9) = -dW.col(0) - dW.col(1);
  return g;
}

}  // namespace flatfit
