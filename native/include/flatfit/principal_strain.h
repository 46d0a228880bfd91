// Principal-strain projection: the step that turns a result whose edges keep the strain limit
// into one whose triangles do (an addition to the paper, whose measure is the edge's).
//
// An edge bound does not bound the cloth: a sliver of D can keep its three edge lengths within
// s while the linear map J_f from its pattern triangle to its 3D triangle stretches it many
// times over in one direction (metrics.h: trianglePrincipalStrains). This stage moves M's
// interior vertices and all of D until every triangle's singular values s1 >= s2 of J_f lie
// within (1 - margin) s of 1, by Gauss-Newton on the weighted residuals
//
//   r_fk = s_k(J_f) - clamp(s_k(J_f), 1 - t s, 1 + t s),   J_f = [x1-x0, x2-x0] [u1-u0, u2-u0]^-1,
//
// with t = `target` (0.9): they vanish inside a band a little tighter than the acceptance, so
// triangles near the limit resist too, and within it nothing moves (the fit's closeness to P is
// kept where it was already valid). After every step the weight of each triangle still past
// (1 - margin) s doubles: where the residuals of a tight limit conflict, the least-squares
// compromise then moves off the hard bound instead of settling just above it (triangle_map.h
// gives d s_k / d J = J q_k q_k^T / s_k and the chain rule to the coordinates).
// Levenberg-Marquardt damping, sparse LDL^T, and a backtracking line search that rejects any
// step that flips or collapses a triangle of D, turns a triangle of M over, or makes D's outline
// cross itself. M's boundary (the `fixed` vertices) does not move, so the boundary stays P's,
// bitwise.
// Cost per iteration: O(F) assembly, one sparse LDL^T of size 3 V_free + 2 V (a 115k-face
// result: about 1.7 s a step, which is why method multiscale does not use it yet).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "flatfit/mesh.h"
#include "flatfit/progress.h"
#include "flatfit/woven_strain.h"

namespace flatfit {

struct PrincipalStrainOptions {
  double maxStrain = 0.05;  // s
  double margin = 0.02;     // every triangle ends within (1 - margin) s
  int maxIterations = 100;  // Gauss-Newton steps at most
  double target = 0.9;      // the residuals aim at target * s: triangles near the limit resist too
  // Woven limits (woven_strain.h), where set: residuals on each triangle's warp, weft and shear
  // too, r = (x - clamp(x, -target * limit, target * limit)) / limit with x the warp or weft
  // strain or the shear angle, and a triangle's strain for the stopping rule and the weights is
  // the larger of its principal strain and its woven ratio times maxStrain.
  WovenLimits woven;
  // Held edges (edges between two fixed vertices of M, e.g. a seam's, as vertex pairs): each
  // one's pattern length within heldStrain of its 3D length too, |l_D / l_M - 1| <= heldStrain,
  // by the residual (x - clamp(x, -target h, target h)) s / h with x = l_D / l_M - 1; a held
  // edge at its bound counts like a triangle at the limit in the stopping rule and the weights.
  std::vector<std::array<int, 2>> heldEdges;
  double heldStrain = 4e-4;
};

struct PrincipalStrainResult {
  MatrixX3d V;                  // M; fixed rows bitwise equal to the input's
  MatrixX2d U;                  // D; every triangle oriented as in the input
  int iterations = 0;           // accepted steps
  double initialMaxStrain = 0;  // max principal strain of the input (with woven limits: see faceStrain)
  double maxStrain = 0;         // max principal strain of the output (with woven limits: see faceStrain)
  bool converged = false;       // every triangle within (1 - margin) s
  std::string stopReason;       // "within", "stalled", "iterations"
};

// V, U: a result with D's triangles consistently oriented (all counter-clockwise or all
// clockwise) and no zero-area triangle; `fixed`: #V flags of the vertices of M that stay.
// Throws std::invalid_argument when the shapes disagree or D has a zero-area triangle.
PrincipalStrainResult projectPrincipalStrain(const MatrixX3d& V, const MatrixX2d& U, const MatrixX3i& F,
                                             const std::vector<char>& fixed,
                                             const PrincipalStrainOptions& options = {},
                                             const Progress& progress = {});

}  // namespace flatfit
