// Planar pattern by a global layout: 2-D positions U (true scale, same units as V) that match
// every triangle's own isometric 2-D shape in least squares. Used to unfold the FL mesh M0 into
// D0 (paper Sec. 2, after Eq. 1) and to re-layout a nearly flattenable mesh.
//
// Steps: (1) LSCM (least-squares conformal map, Levy et al. 2002) on the intrinsic triangle
// shapes, two far-apart vertices pinned; (2) one global scale, the least-squares fit of the edge
// lengths; (3) ARAP local/global iterations (Liu et al. 2008): per triangle the closest rotation
// (local), then one solve with the area-weighted cotangent Laplacian (global; the matrix is
// fixed, factorised once; one vertex fixed for the translation gauge), until the relative energy
// drop is below `tolerance`.
// For a flattenable mesh (angle sums 2*pi at interior vertices) LSCM is already exact up to a
// similarity, so U is an isometric unfolding up to round-off. Triangles come out counter-clockwise
// (positive signed area) for V's face orientation. Deterministic.
// Preconditions: a connected, consistently oriented triangle mesh with no zero-area face (e.g. a
// Patch). Shapes: V #V by 3, F #F by 3, U #V by 2.
// Cost: one sparse LDLT for LSCM (2#V unknowns), one sparse LLT for ARAP, then per iteration O(F)
// plus two back-substitutions; O(F) memory.
#pragma once

#include "flatfit/mesh.h"
#include "flatfit/progress.h"

namespace flatfit {

struct LayoutOptions {
  int maxIterations = 100;  // ARAP local/global iterations after the LSCM start (0: LSCM + scale)
  double tolerance = 1e-8;  // stop when (E_prev - E) <= tolerance * E_prev (ARAP energy E)
  double energyFloor = 1e-24;  // stop when E / area <= energyFloor (already isometric)
};

struct LayoutResult {
  MatrixX2d U;               // #V by 2, true scale
  int iterations = 0;        // ARAP iterations done
  double energy = 0;         // final ARAP energy sum_t A_t |J_t - R_t|^2 / sum_t A_t
  double maxStrain = 0;      // max over edges of | |v_i - v_j| / |u_i - u_j| - 1 |
  double meanStrain = 0;     // plain mean over edges
  int flippedTriangles = 0;  // triangles with signed area <= 0 in U
};

// Throws std::invalid_argument for bad shapes / indices or a zero-area face; Cancelled when
// progress asks to stop.
LayoutResult layoutPattern(const MatrixX3d& V, const MatrixX3i& F,
                           const LayoutOptions& options = {}, const Progress& progress = {});

// Per-edge strain | |v_i - v_j| / |u_i - u_j| - 1 | and flipped-triangle count of a pattern.
struct PatternStrain {
  double maxStrain = 0;
  double meanStrain = 0;
  int flippedTriangles = 0;
};
PatternStrain patternStrain(const MatrixX3d& V, const MatrixX2d& U, const MatrixX3i& F);

}  // namespace flatfit
