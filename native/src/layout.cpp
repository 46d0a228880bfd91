#include "flatfit/layout.h"

#include "flatfit/metrics.h"

#include <Eigen/Geometry>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "flatfit/metrics.h"

namespace flatfit {

namespace {

using Mat23 = Eigen::Matrix<double, 2, 3>;

// One triangle's intrinsic shape: gradients of its three hat functions in a local 2-D frame.
struct LocalTriangle {
  Mat23 G;          // column i: gradient of the barycentric coordinate of corner i
  double area = 0;  // 3-D area
};

std::vector<LocalTriangle> localTriangles(const MatrixX3d& V, const MatrixX3i& F) {
  std::vector<LocalTriangle> tris(F.rows());
  for (int f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d x0 = V.row(F(f, 0)), x1 = V.row(F(f, 1)), x2 = V.row(F(f, 2));
    const Eigen::Vector3d e1 = x1 - x0, e2 = x2 - x0;
    const double l1 = e1.norm(), twiceArea = e1.cross(e2).norm();
    if (!(twiceArea > 0) || !(l1 > 0))
      throw std::invalid_argument("layoutPattern: face " + std::to_string(f) +
                                  " has zero area; remove degenerate faces first");
    Mat23 p;  // corners in the local frame: (0,0), (l1,0), counter-clockwise third corner
    p << 0, l1, e1.dot(e2) / l1, 0, 0, twiceArea / l1;
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector2d d = p.col((i + 2) % 3) - p.col((i + 1) % 3);
      tris[f].G.col(i) = Eigen::Vector2d(-d.y(), d.x()) / twiceArea;
    }
    tris[f].area = 0.5 * twiceArea;
  }
  return tris;
}

int farthestFrom(const MatrixX3d& V, const std::vector<char>& used, int from) {
  int best = from;
  double bestD = -1;
  for (int v = 0; v < V.rows(); ++v) {
    if (!used[v]) continue;
    const double d = (V.row(v) - V.row(from)).squaredNorm();
    if (d > bestD) bestD = d, best = v;
  }
  return best;
}

// Least-squares conformal map with vertices a -> (0,0) and b -> (|x_a - x_b|, 0).
MatrixX2d lscm(const MatrixX3d& V, const MatrixX3i& F, const std::vector<LocalTriangle>& tris,
               int a, int b) {
  const int nv = static_cast<int>(V.rows());
  // Unknown 2v: u of vertex v, 2v+1: its v coordinate. Pinned entries are dropped.
  std::vector<int> freeIndex(2 * nv);
  int nFree = 0;
  for (int k = 0; k < 2 * nv; ++k) freeIndex[k] = (k / 2 == a || k / 2 == b) ? -1 : nFree++;
  Eigen::VectorXd pinned = Eigen::VectorXd::Zero(2 * nv);
  pinned[2 * b] = (V.row(a) - V.row(b)).norm();

  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(36 * F.rows());
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(nFree);
  for (int f = 0; f < F.rows(); ++f) {
    const Mat23& G = tris[f].G;
    // Two residual rows (Cauchy-Riemann): u_x - v_y and u_y + v_x, weighted by sqrt(area).
    Eigen::Matrix<double, 2, 6> R;
    std::array<int, 6> idx;
    for (int i = 0; i < 3; ++i) {
      idx[2 * i] = 2 * F(f, i);
      idx[2 * i + 1] = 2 * F(f, i) + 1;
      R(0, 2 * i) = G(0, i);
      R(0, 2 * i + 1) = -G(1, i);
      R(1, 2 * i) = G(1, i);
      R(1, 2 * i + 1) = G(0, i);
    }
    const Eigen::Matrix<double, 6, 6> Q = tris[f].area * R.transpose() * R;
    for (int r = 0; r < 6; ++r) {
      const int fr = freeIndex[idx[r]];
      if (fr < 0) continue;
      for (int c = 0; c < 6; ++c) {
        const int fc = freeIndex[idx[c]];
        if (fc >= 0)
          trip.emplace_back(fr, fc, Q(r, c));
        else
          rhs[fr] -= Q(r, c) * pinned[idx[c]];
      }
    }
  }
  Eigen::SparseMatrix<double> A(nFree, nFree);
  A.setFromTriplets(trip.begin(), trip.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
  if (solver.info() != Eigen::Success)
    throw std::runtime_error("layoutPattern: the LSCM system is singular (is the mesh connected?)");
  const Eigen::VectorXd z = solver.solve(rhs);
  MatrixX2d U(nv, 2);
  for (int k = 0; k < 2 * nv; ++k)
    U(k / 2, k % 2) = freeIndex[k] >= 0 ? z[freeIndex[k]] : pinned[k];
  return U;
}

// Closest rotation to a 2x2 matrix.
Eigen::Matrix2d closestRotation(const Eigen::Matrix2d& J) {
  const double phi = std::atan2(J(1, 0) - J(0, 1), J(0, 0) + J(1, 1));
  const double c = std::cos(phi), s = std::sin(phi);
  Eigen::Matrix2d R;
  R << c, -s, s, c;
  return R;
}

}  // namespace

PatternStrain patternStrain(const MatrixX3d& V, const MatrixX2d& U, const MatrixX3i& F) {
  if (U.rows() != V.rows())
    throw std::invalid_argument("patternStrain: U and V need the same number of rows");
  PatternStrain s;
  const Eigen::VectorXd strain = edgeStrains(V, U, uniqueEdges(F));
  if (strain.size()) {
    s.maxStrain = strain.maxCoeff();
    s.meanStrain = strain.mean();
  }
  for (int f = 0; f < F.rows(); ++f) {
    const Eigen::Vector2d a = U.row(F(f, 0)), b = U.row(F(f, 1)), c = U.row(F(f, 2));
    const double signedArea = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (!(signedArea > 0)) ++s.flippedTriangles;
  }
  return s;
}

LayoutResult layoutPattern(const MatrixX3d& V, const MatrixX3i& F, const LayoutOptions& o,
                           const Progress& progress) {
  const int nv = static_cast<int>(V.rows());
  if (nv < 3 || F.rows() == 0)
    throw std::invalid_argument("layoutPattern: the mesh needs at least one triangle");
  if (!V.allFinite()) throw std::invalid_argument("layoutPattern: V contains NaN or Inf");
  std::vector<char> used(nv, 0);
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      if (F(f, k) < 0 || F(f, k) >= nv)
        throw std::invalid_argument("layoutPattern: face " + std::to_string(f) +
                                    " refers to vertex " + std::to_string(F(f, k)) +
                                    ", out of range for " + std::to_string(nv) + " vertices");
      used[F(f, k)] = 1;
    }
  for (int v = 0; v < nv; ++v)
    if (!used[v])
      throw std::invalid_argument("layoutPattern: vertex " + std::to_string(v) +
                                  " is not used by any face; drop unreferenced vertices first");

  const std::vector<LocalTriangle> tris = localTriangles(V, F);
  double totalArea = 0;
  for (const LocalTriangle& t : tris) totalArea += t.area;

  // (1) LSCM between two far-apart vertices, (2) global scale fit of the edge lengths.
  const int a = farthestFrom(V, used, F(0, 0));
  const int b = farthestFrom(V, used, a);
  MatrixX2d U = lscm(V, F, tris, a, b);
  progress.report("layout", 0.1);
  {
    const MatrixX2i E = uniqueEdges(F);
    double num = 0, den = 0;  // minimises sum_e ((s d_e - l_e) / l_e)^2
    for (int e = 0; e < E.rows(); ++e) {
      const double l = (V.row(E(e, 0)) - V.row(E(e, 1))).norm();
      const double d = (U.row(E(e, 0)) - U.row(E(e, 1))).norm();
      num += d / l;
      den += (d / l) * (d / l);
    }
    if (!(den > 0)) throw std::runtime_error("layoutPattern: LSCM collapsed the mesh to a point");
    U *= num / den;
  }

  // (3) ARAP: fixed cotangent matrix, vertex a fixed.
  std::vector<int> freeIndex(nv);
  int nFree = 0;
  for (int v = 0; v < nv; ++v) freeIndex[v] = v == a ? -1 : nFree++;
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(9 * F.rows());
  for (int f = 0; f < F.rows(); ++f) {
    const Eigen::Matrix3d K = tris[f].area * tris[f].G.transpose() * tris[f].G;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (freeIndex[F(f, i)] >= 0 && freeIndex[F(f, j)] >= 0)
          trip.emplace_back(freeIndex[F(f, i)], freeIndex[F(f, j)], K(i, j));
  }
  Eigen::SparseMatrix<double> K(nFree, nFree);
  K.setFromTriplets(trip.begin(), trip.end());
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>> solver(K);
  if (solver.info() != Eigen::Success)
    throw std::runtime_error("layoutPattern: the ARAP system is singular (is the mesh connected?)");

  LayoutResult result;
  std::vector<Eigen::Matrix2d> R(F.rows());
  double previous = std::numeric_limits<double>::infinity();
  for (int it = 0;; ++it) {
    // Local step: closest rotations, and the energy of the current U.
    double energy = 0;
    for (int f = 0; f < F.rows(); ++f) {
      Eigen::Matrix2d Jt = Eigen::Matrix2d::Zero();
      for (int i = 0; i < 3; ++i) Jt += U.row(F(f, i)).transpose() * tris[f].G.col(i).transpose();
      R[f] = closestRotation(Jt);
      energy += tris[f].area * (Jt - R[f]).squaredNorm();
    }
    result.energy = energy / totalArea;
    if (result.energy <= o.energyFloor || it >= o.maxIterations) break;
    if (it > 0 && previous - energy <= o.tolerance * previous) break;
    previous = energy;
    progress.report("layout", 0.1 + 0.9 * it / std::max(1, o.maxIterations));

    // Global step.
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(nFree, 2);
    for (int f = 0; f < F.rows(); ++f) {
      for (int j = 0; j < 3; ++j) {
        const int fj = freeIndex[F(f, j)];
        if (fj < 0) continue;
        rhs.row(fj) += tris[f].area * (R[f] * tris[f].G.col(j)).transpose();
        for (int i = 0; i < 3; ++i)  // the fixed vertex moves to the right-hand side
          if (freeIndex[F(f, i)] < 0)
            rhs.row(fj) -= tris[f].area * tris[f].G.col(i).dot(tris[f].G.col(j)) * U.row(F(f, i));
      }
    }
    const Eigen::MatrixXd z = solver.solve(rhs);
    for (int v = 0; v < nv; ++v)
      if (freeIndex[v] >= 0) U.row(v) = z.row(freeIndex[v]);
    ++result.iterations;
  }

  const PatternStrain s = patternStrain(V, U, F);
  result.maxStrain = s.maxStrain;
  result.meanStrain = s.meanStrain;
  result.flippedTriangles = s.flippedTriangles;
  result.U = std::move(U);
  return result;
}

}  // namespace flatfit
