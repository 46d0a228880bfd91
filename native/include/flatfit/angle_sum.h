// Angle sums of a triangle mesh and their Jacobian: the flattenability measure of FL-mesh
// processing.
//
// theta(v) = sum of the corner angles of the faces around v. An interior vertex is flattenable
// (its one-ring unfolds into the plane without stretching) when theta(v) = 2*pi; the angle defect
// is 2*pi - theta(v). Paper Eq. 1 (hard constraint), following Wang 2008 ("A least-norm approach
// to flattenable mesh surface processing").
//
// Corner angles use atan2(|e1 x e2|, e1 . e2) (accurate near 0 and pi). The gradient of the corner
// angle alpha at corner i of (i, j, k), with e1 = x_j - x_i, e2 = x_k - x_i, n the unit normal of
// e1 x e2:  d alpha / d x_j = -(n x e1) / |e1|^2,  d alpha / d x_k = (n x e2) / |e2|^2,
//           d alpha / d x_i = -(both).
// Preconditions: no zero-area face (a degenerate face contributes its angles but no derivative).
// Cost: O(F) time and memory.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "flatfit/mesh.h"

namespace flatfit {

// #V: sum of the corner angles at each vertex (radians); 0 for an unreferenced vertex.
Eigen::VectorXd angleSums(const MatrixX3d& V, const MatrixX3i& F);

// rows.size() by 3*#V: entry (i, 3*j+k) = d theta(rows[i]) / d V(j, k). Every vertex of the
// one-ring of rows[i] (itself included) gets its three columns stored, even where the value is 0,
// so the sparsity pattern depends only on F and rows (a symbolic factorisation can be reused).
// Throws std::invalid_argument when a row index is out of range.
Eigen::SparseMatrix<double> angleSumJacobian(const MatrixX3d& V, const MatrixX3i& F,
                                             const std::vector<int>& rows);

// The same restricted to some columns: vertex j owns columns 3*columnOf[j] .. +2 when
// columnOf[j] >= 0 and is left out when -1 (e.g. fixed boundary vertices). The result is
// rows.size() by 3*numColumnVertices. columnOf has #V entries.
Eigen::SparseMatrix<double> angleSumJacobian(const MatrixX3d& V, const MatrixX3i& F,
                                             const std::vector<int>& rows,
                                             const std::vector<int>& columnOf,
                                             int numColumnVertices);

}  // namespace flatfit
