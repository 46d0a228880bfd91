#include "flatfit/piece_orientation.h"

#include <Eigen/Geometry>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <vector>

namespace flatfit {
namespace {

int findRoot(std::vector<int>& parent, int v) {
  while (parent[v] != v) v = parent[v] = parent[parent[v]];
  return v;
}

// The piece of every vertex (-1: no face) and the number of pieces.
std::vector<int> pieceOfVertex(int numVertices, const MatrixX3i& F, int& count) {
  std::vector<int> parent(numVertices);
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<char> used(numVertices, 0);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      used[F(f, k)] = 1;
      parent[findRoot(parent, F(f, k))] = findRoot(parent, F(f, (k + 1) % 3));
    }
  std::vector<int> id(numVertices, -1), piece(numVertices, -1);
  count = 0;
  for (int v = 0; v < numVertices; ++v) {
    if (!used[v]) continue;
    const int r = findRoot(parent, v);
    if (id[r] < 0) id[r] = count++;
    piece[v] = id[r];
  }
  return piece;
}

// For a piece that faces along `up` (a seat, a cap's top): the pattern's +v is the direction
// away from the front view of that convention. z up (Blender): +y; y up (OBJ): -z; x up: +y.
Eigen::Vector3d awayFromFront(const Eigen::Vector3d& up) {
  Eigen::Index axis = 0;
  up.cwiseAbs().maxCoeff(&axis);
  if (axis == 1) return Eigen::Vector3d(0, 0, up[1] > 0 ? -1 : 1);
  return Eigen::Vector3d::UnitY();
}

}  // namespace

Eigen::Vector3d parseUpAxis(const std::string& name) {
  const std::string axis = !name.empty() && name[0] == '+' ? name.substr(1) : name;
  if (axis == "x") return Eigen::Vector3d::UnitX();
  if (axis == "y") return Eigen::Vector3d::UnitY();
  if (axis == "z") return Eigen::Vector3d::UnitZ();
  throw std::invalid_argument("'" + name + "' is not an axis: the up direction is x, y or z");
}

MatrixX2d orientUpright(const MatrixX2d& U, const MatrixX3d& V, const MatrixX3i& F, const Eigen::Vector3d& up) {
  if (U.rows() != V.rows()) throw std::invalid_argument("orientUpright: U and V need one row per vertex");
  if (F.size() && (F.minCoeff() < 0 || F.maxCoeff() >= V.rows()))
    throw std::invalid_argument("orientUpright: a face index is out of range");
  if (!(up.norm() > 0)) throw std::invalid_argument("orientUpright: the up direction is zero");
  const int n = static_cast<int>(V.rows());
  int pieces = 0;
  const std::vector<int> piece = pieceOfVertex(n, F, pieces);
  std::vector<Eigen::Vector3d> normal(pieces, Eigen::Vector3d::Zero()), centre3(pieces, Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector2d> centre2(pieces, Eigen::Vector2d::Zero());
  std::vector<int> size(pieces, 0);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    normal[piece[F(f, 0)]] += (V.row(F(f, 1)) - V.row(F(f, 0))).cross(V.row(F(f, 2)) - V.row(F(f, 0))).transpose();
  for (int v = 0; v < n; ++v)
    if (piece[v] >= 0) {
      centre3[piece[v]] += V.row(v).transpose();
      centre2[piece[v]] += U.row(v).transpose();
      ++size[piece[v]];
    }
  // Per piece, the in-plane frame (e1 right, e2 up) and then H = sum (u - c) (target)^T.
  const Eigen::Vector3d upAxis = up.normalized();
  std::vector<Eigen::Vector3d> e1(pieces), e2(pieces);
  std::vector<bool> turn(pieces, false);
  for (int p = 0; p < pieces; ++p) {
    centre3[p] /= size[p];
    centre2[p] /= size[p];
    if (!(normal[p].norm() > 0)) continue;
    const Eigen::Vector3d nrm = normal[p].normalized();
    Eigen::Vector3d y = upAxis - upAxis.dot(nrm) * nrm;
    if (y.norm() < 0.3) {  // the piece faces along `up`: the direction away from the front view
      const Eigen::Vector3d other = awayFromFront(upAxis);
      y = other - other.dot(nrm) * nrm;
    }
    e2[p] = y.normalized();
    e1[p] = e2[p].cross(nrm);
    turn[p] = size[p] >= 2;
  }
  std::vector<Eigen::Matrix2d> H(pieces, Eigen::Matrix2d::Zero());
  for (int v = 0; v < n; ++v) {
    const int p = piece[v];
    if (p < 0 || !turn[p]) continue;
    const Eigen::Vector3d d = V.row(v).transpose() - centre3[p];
    H[p] += (U.row(v).transpose() - centre2[p]) * Eigen::RowVector2d(d.dot(e1[p]), d.dot(e2[p]));
  }
  MatrixX2d out = U;
  for (int v = 0; v < n; ++v) {
    const int p = piece[v];
    if (p < 0 || !turn[p]) continue;
    const double angle = std::atan2(H[p](0, 1) - H[p](1, 0), H[p](0, 0) + H[p](1, 1));
    out.row(v) = (Eigen::Rotation2Dd(angle) * (U.row(v).transpose() - centre2[p]) + centre2[p]).transpose();
  }
  return out;
}

}  // namespace flatfit
