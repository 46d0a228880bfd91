// The linear map of one triangle from its pattern triangle to its 3D triangle,
//   J = [x1 - x0, x2 - x0] [u1 - u0, u2 - u0]^-1   (3 by 2),
// its principal stretches (the singular values of J, the square roots of the eigenvalues of
// J^T J) and the chain rule from derivatives with respect to J to derivatives with respect to
// the triangle's coordinates. The strain measure of metrics.h and the solvers that keep it
// (principal_strain.h, constrained_fit.h) share it.
#pragma once

#include <Eigen/Core>

#include "flatfit/mesh.h"

namespace flatfit {

using Vector15d = Eigen::Matrix<double, 15, 1>;  // x0, x1, x2 (3 each), then u0, u1, u2 (2 each)

struct TriangleMap {
  Eigen::Matrix<double, 3, 2> J;
  Eigen::Matrix2d Winv;          // [u1 - u0, u2 - u0]^-1
  double lambda[2] = {0, 0};     // eigenvalues of J^T J, the larger first
  Eigen::Vector2d q[2];          // their unit eigenvectors
  bool valid = false;            // false: the pattern triangle has zero area (J is undefined)

  double stretch(int k) const;   // the principal stretch s_k = sqrt(lambda_k)
  // d lambda_k / d J = 2 J q_k q_k^T
  Eigen::Matrix<double, 3, 2> dLambda(int k) const;
  // The gradient with respect to the 15 coordinates of a function whose gradient with
  // respect to J is dJ (from dJ = dX W^-1 - J dW W^-1).
  Vector15d chain(const Eigen::Matrix<double, 3, 2>& dJ) const;
};

// The map of the triangle (a, b, c): positions V, pattern U.
TriangleMap triangleMap(const MatrixX3d& V, const MatrixX2d& U, int a, int b, int c);

}  // namespace flatfit
