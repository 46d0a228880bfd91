#include "flatfit/angle_sum.h"

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>
#include <string>

namespace flatfit {

namespace {

using Vec3 = Eigen::Vector3d;

double cornerAngle(const Vec3& e1, const Vec3& e2) {
  return std::atan2(e1.cross(e2).norm(), e1.dot(e2));
}

void checkFaces(const MatrixX3d& V, const MatrixX3i& F) {
  const int nv = static_cast<int>(V.rows());
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (F(f, k) < 0 || F(f, k) >= nv)
        throw std::invalid_argument("angle sums: face " + std::to_string(f) + " refers to vertex " +
                                    std::to_string(F(f, k)) + ", out of range for " +
                                    std::to_string(nv) + " vertices");
}

}  // namespace

Eigen::VectorXd angleSums(const MatrixX3d& V, const MatrixX3i& F) {
  checkFaces(V, F);
  Eigen::VectorXd theta = Eigen::VectorXd::Zero(V.rows());
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int i = F(f, k), j = F(f, (k + 1) % 3), l = F(f, (k + 2) % 3);
      const Vec3 xi = V.row(i).transpose();
      theta[i] += cornerAngle(V.row(j).transpose() - xi, V.row(l).transpose() - xi);
    }
  return theta;
}

Eigen::SparseMatrix<double> angleSumJacobian(const MatrixX3d& V, const MatrixX3i& F,
                                             const std::vector<int>& rows,
                                             const std::vector<int>& columnOf,
                                             int numColumnVertices) {
  checkFaces(V, F);
  const int nv = static_cast<int>(V.rows());
  if (static_cast<int>(columnOf.size()) != nv)
    throw std::invalid_argument("angleSumJacobian: columnOf needs one entry per vertex");
  std::vector<int> rowOf(nv, -1);
  for (std::size_t r = 0; r < rows.size(); ++r) {
    if (rows[r] < 0 || rows[r] >= nv)
      throw std::invalid_argument("angleSumJacobian: row vertex " + std::to_string(rows[r]) +
                                  " out of range for " + std::to_string(nv) + " vertices");
    rowOf[rows[r]] = static_cast<int>(r);
  }
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(27 * static_cast<std::size_t>(F.rows()));
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int i = F(f, k), j = F(f, (k + 1) % 3), l = F(f, (k + 2) % 3);
      const int r = rowOf[i];
      if (r < 0) continue;
      const Vec3 xi = V.row(i).transpose();
      const Vec3 e1 = V.row(j).transpose() - xi, e2 = V.row(l).transpose() - xi;
      const Vec3 c = e1.cross(e2);
      const double cn = c.norm();
      Vec3 gj = Vec3::Zero(), gl = Vec3::Zero();
      if (cn > 0) {
        const Vec3 n = c / cn;
        gj = -n.cross(e1) / e1.squaredNorm();
        gl = n.cross(e2) / e2.squaredNorm();
      }
      const Vec3 gi = -(gj + gl);
      const int verts[3] = {i, j, l};
      const Vec3* grads[3] = {&gi, &gj, &gl};
      for (int a = 0; a < 3; ++a) {
        const int col = columnOf[verts[a]];
        if (col < 0) continue;
        for (int d = 0; d < 3; ++d) triplets.emplace_back(r, 3 * col + d, (*grads[a])[d]);
      }
    }
  Eigen::SparseMatrix<double> J(static_cast<Eigen::Index>(rows.size()), 3 * numColumnVertices);
  J.setFromTriplets(triplets.begin(), triplets.end());
  return J;
}

Eigen::SparseMatrix<double> angleSumJacobian(const MatrixX3d& V, const MatrixX3i& F,
                                             const std::vector<int>& rows) {
  std::vector<int> columnOf(V.rows());
  for (int j = 0; j < V.rows(); ++j) columnOf[j] = j;
  return angleSumJacobian(V, F, rows, columnOf, static_cast<int>(V.rows()));
}

}  // namespace flatfit
