// Pieces laid as a pattern maker lays them: each connected piece of a pattern D turned (a
// rotation about its centroid, never a mirror) so that the model's up direction, as it lies in
// the piece's plane, runs along the pattern's +v, the piece seen from the front of the fabric.
//
// Per piece (faces sharing a vertex): n = the area-weighted mean normal of its 3D triangles M;
// e2 = `up` projected into the plane normal to n (where the piece faces along `up`, a seat or a
// cap's top: the direction away from the front view, +y for z up, -z for y up), e1 = e2 x n;
// the rotation of D
// that best matches (M - centroid) . (e1, e2) in least squares (2D Kabsch). Lengths, strains and
// the triangles' orientation are unchanged; the CLI (`--up`) and the add-on (the scene's Z) use
// the same function, so the UV map, the pattern object and every export agree.
// Cost: O(V + F).
#pragma once

#include <string>

#include <Eigen/Core>

#include "flatfit/mesh.h"

namespace flatfit {

// "x", "y" or "z" (also "+x", ...) as a unit axis; throws std::invalid_argument otherwise.
Eigen::Vector3d parseUpAxis(const std::string& name);

// U (#V by 2, the pattern), V (#V by 3, M), F: U with every piece turned upright. Rows that no
// face uses stay. Throws std::invalid_argument for mismatched shapes or indices.
MatrixX2d orientUpright(const MatrixX2d& U, const MatrixX3d& V, const MatrixX3i& F, const Eigen::Vector3d& up);

}  // namespace flatfit
