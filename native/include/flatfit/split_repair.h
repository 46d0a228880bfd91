// Local repair of the strain a refinement split adds (an addition to the paper's Sec. 3.1).
//
// Splitting a triangle 1-to-4 keeps every edge's strain: the new edges are halves of old edges
// or parallel to them. A triangle next to the boundary keeps its boundary edge whole (gap
// filling meets P's boundary there at the end), and the quad it leaves is cut by a diagonal from
// a boundary vertex to a midpoint, a direction no edge of the pair had. In a thin triangle,
// edges strained by +-s bound the strain in other directions by much more than s (the dress
// front x2 at 1 %: coarse boundary triangles with a short boundary edge, angles down to 2
// degrees, edges at +-0.95 %, both diagonals at 2-4 %). The level's spring relaxation moves M
// only, and the diagonal's boundary end is fixed, so where the neighbouring edges are at the
// limit too it stalled at 1.05-3 % and the level failed.
//
// This step moves M and D together around such edges. The vertices of every edge above
// `target` and `sweep + 1` rings around them form regions; on each, a damped Gauss-Newton
// (Levenberg-Marquardt) solve over the free vertices' (v, u) and the fixed vertices' u (their
// place in M stays) minimises
//   sum_e max(0, |sigma_e| - goal)^2 + spring sigma_e^2     over the region's edges
//   + stay sum_i (|v_i - v_i0|^2 + |u_i - u_i0|^2) / l^2     (l: the region's mean edge length)
// with sigma_e = |v_a v_b| / |u_a u_b| - 1, the positive semi-definite part of the stretched
// edges' curvature in M, and a line search that keeps every triangle of D around the region
// oriented as before with at least 1e-3 of its area, and every edge between two fixed vertices
// (which no relaxation can change) below target (or its start). A region whose max strain does
// not go down is put back; the sweeps end when no edge is above target, when a sweep lowered no
// region, or after `sweeps`; a region of more than `maxRegion` vertices is skipped. A vertex
// moving in D keeps its star oriented, so D stays free of flips; a boundary vertex of D moves by
// about the strain times its edges' lengths, so the outline does not run into itself unless it
// nearly touched (the driver checks the final pattern).
// Cost: nothing when no edge is above target (one pass over the faces); else a dense solve of
// 5 unknowns per region vertex per step, on a few small regions per level.
#pragma once

namespace flatfit {

struct PatternMesh;  // refinement.h

struct SplitRepairOptions {
  double target = 0.0097;  // an edge above this strain is repaired
  double goal = 0.009;     // the solve pulls every strain of the region below this
  double spring = 0.001;   // weight of sum sigma_e^2 (keeps the other edges from straining)
  double stay = 0.001;     // weight of the moves (keeps M near where the fit put it)
  int sweeps = 8;          // passes, each with one ring more around the edges left above target
  int maxRegion = 120;     // vertices; a larger region is left as it is
  int steps = 40;          // Gauss-Newton steps per region and sweep
};

struct SplitRepairResult {
  int regions = 0;       // region solves that lowered their max strain
  double maxBefore = 0;  // max strain over all edges, before
  double maxAfter = 0;   // and after
};

SplitRepairResult repairSplitStrain(PatternMesh& m, const SplitRepairOptions& options = {});

}  // namespace flatfit
