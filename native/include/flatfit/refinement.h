// Refinement of a flattenable pair (M, D) by one level (paper Sec. 3.1): topological split in
// 3D and 2D together, local fitting and smoothing (Eqs. 7 and 8), and spring relaxation of
// M's interior vertices back to D's edge lengths.
//
// - Split: every edge NOT on the boundary gets its midpoint (in 3D and in 2D); a triangle with
//   three split edges becomes four, one with a boundary edge three (the quad next to the
//   boundary edge is cut by the diagonal with the smaller strain), one with two boundary edges
//   two. Boundary edges are never split, so M's boundary vertices stay the coarse boundary B and
//   the gap to P's boundary is filled at the end (gap_filling.h). D's triangles are split into
//   similar / convex pieces, so D stays free of flips and overlaps. The split state is relaxed
//   (below); where that does not bring it within the limit (a quad diagonal of a thin boundary
//   triangle, or an edge between two fixed vertices), the split is repaired in M and D
//   together (split_repair.h) and relaxed again.
// - Local fit (Eqs. 7, 8): h_i = c_i - v_i with c_i the closest point on the dense P, filtered
//   `filterIterations` times by h_i <- mean of the neighbours' h (Eq. 7), then
//     v_i += w / |N_i| ( h_i / |h_i| sum_k |v_i v_k| + sum_k (v_k - v_i) ),  w = w_fit (Eq. 8),
//   w_fit = fitWeight * e^-j at level j. The fitting part is clamped to |h_i| so a vertex never
//   overshoots the surface (Eq. 8 alone moves by w times the mean edge length whatever |h_i|).
// - Spring relaxation: the energy sum (|v_i v_k| - l_ik)^2 with l_ik = |u_i u_k| minimised by a
//   Jacobi (parallel, position-based) strain-limiting iteration: an edge is only pulled when its
//   strain leaves the band `band * maxStrain`, so the fit keeps the strain budget it may use.
//   The paper runs this on a GPU; here every iteration is a parallel gather over vertices on
//   `threads` CPU threads (no write conflicts, deterministic whatever the thread count).
//   Over-relaxed (omega = 1.8, as position-based solvers do with Jacobi constraint averaging):
//   the saddle x3 (221k faces) at 1 % needed 1500 iterations at its finest level with omega = 1
//   (the cap: 20 s), 275 with 1.8 (5.5 s), the same E / diagonal (0.00224); at 5 % 57 -> 12.
//   A relaxation that stalls (the max strain's excess over the target shrinks by less than 5 %
//   in `stallIterations`) stops early and leaves it to the safeguard: the dense shirt at 1 %
//   spent 16 s at its finest level, every relaxation there running to the cap; with the stall
//   test 6 s, at the same E / diagonal (0.00225).
//   It stops when the max strain over the edges with a free endpoint (| |v|/|u| - 1 |) is
//   <= (1 - margin) s. An edge between two fixed vertices cannot change: its strain is only
//   reported, and where it is past the limit the relaxation returns at once, not converged, m
//   unchanged.
// - Safeguard: when the relaxation does not get there, the endpoints of the violating edges
//   (and a growing ring around them) go back to their positions before the fit, up to
//   `maxReverts` times, finally the whole round is undone; so a level never leaves the strain
//   limit when its split state was within it. A round undone whole ends the level's rounds:
//   the next one would start from the same state and repeat it exactly (the dense shirt front
//   at 1 %: every round of every level is undone; its fit 4.6 -> 3.0-3.4 s, the same output).
// - Optional (paper: "only applied to the first two to three levels"), both off by default:
//   remeshLevels > 0: area-equalising remeshing in D (remesh.h) at levels 1 .. remeshLevels,
//   once, right after the split (so the safeguard's saved positions live on the final mesh);
//   inflationLevels > 0: V-spring inflation (inflation.h) in every round of levels
//   1 .. inflationLevels, between the fit and the relaxation. Both leave the promises to the
//   relaxation and the safeguard, as the fit does.
//   Measured with levels 1-2 (method multiscale, `flatfit metrics` on the output; E/diag, off ->
//   on; max strain 4.85 % / 0.97 %, D valid, gap 0 in every run):
//                              remeshing            inflation
//     shirt front 115k, 5 %    0.00163 -> 0.00164   0.00163 -> 0.00155
//     shirt front 115k, 1 %    0.00221 -> 0.00223   0.00221 -> 0.00253
//     saddle x3 221k, 5 %      0.00012 -> 0.000086  0.00012 -> 0.000042
//     saddle x3 221k, 1 %      0.00196 -> 0.00201   0.00196 -> 0.00252
//   Remeshing also adds 9-14 % faces (more long edges split than short ones collapsed) and
//   costs 25-70 % more time; inflation 30-70 % more time at 5 %. Inflation pays off at 5 % (and
//   remeshing on the saddle's uneven triangles) but both make every 1 % result worse (the
//   safeguard sends more of the moved vertices back), hence off by default.
// Cost per level: one closest-point query per vertex per round, O(E) per relaxation iteration:
// one gather over positions packed per vertex, which also measures the max strain of the
// iterate (no separate stopping pass) and takes a sqrt only for the edges outside the band.
// Measured against the former two-pass version on a 58k-vertex grid, 150 iterations, 2 threads:
// 0.96 s -> 0.61 s with the same iterates.
#pragma once

#include <string>
#include <vector>

#include "flatfit/inflation.h"
#include "flatfit/mesh.h"
#include "flatfit/progress.h"
#include "flatfit/remesh.h"
#include "flatfit/split_repair.h"

namespace flatfit {

class ClosestPointQuery;

// M (V) and D (U) on one connectivity F; `fixed` vertices never move in 3D (M's boundary).
struct PatternMesh {
  MatrixX3d V;              // #V by 3
  MatrixX2d U;              // #V by 2
  MatrixX3i F;              // #F by 3
  std::vector<char> fixed;  // #V
  std::vector<int> source;  // #V or empty: P's vertex a boundary vertex of M sits on (-1 elsewhere)
};

// One topological split level. New vertices are appended after the old. Without P (or with
// m.source empty) boundary edges are kept. With P, a boundary edge ab whose P boundary chain
// (between source[a] and source[b]) is not empty is split at the chain's vertex nearest its
// arc-length middle: that vertex is new, fixed, at P's exact position, and unfolded in D from
// u_a u_b with both halves at the strain of ab, on the side of the chord where it lies in 3D
// (mirrored outside where the inside placement would flip a face). Not when the edge's face has
// its third vertex fixed as well (the new edge to it would be rigid in 3D).
PatternMesh splitPatternMesh(const PatternMesh& m, const Patch* P = nullptr);

struct SpringRelaxOptions {
  double maxStrain = 0.05;  // strain limit s over all edges
  double margin = 0.03;     // stop at (1 - margin) s
  double band = 0.9;        // an edge is pulled back only when its strain exceeds band * s
  int maxIterations = 150;  // Jacobi iterations at most (the safeguard takes over after)
  double overRelaxation = 1.8;  // omega: each free vertex moves omega times its mean correction
  int stallIterations = 25;     // stop when the max strain's excess over the target shrank by
                                // less than 5 % in this many iterations (0 = run to the cap)
  int stallIterationsWithinLimit = 0;  // the same window while the best max strain so far is
                                       // within maxStrain (0 = stallIterations)
  int threads = 0;          // 0 = hardware concurrency (meshes under 20k vertices run on one)
};

struct SpringRelaxResult {
  int iterations = 0;
  double initialMaxStrain = 0;
  double maxStrain = 0;  // over all edges after relaxing
  bool converged = false;
};

SpringRelaxResult relaxSprings(PatternMesh& m, const SpringRelaxOptions& options = {},
                               const Progress& progress = {});

// relaxSprings on m; where that does not get m within the limit (below its target, or only
// within the limit where relax.stallIterationsWithinLimit > 0; nor where an edge between two
// fixed vertices is past it) and repair.sweeps > 0, M goes back to where it was, the state is
// repaired in M and D together (split_repair.h, its target and goal set from `relax`: (1 - margin)
// and band times the limit) and relaxed again. Used after a level's split and after gap filling.
// The result counts the iterations of both relaxations; `repaired` (if given) gets the repair's.
SpringRelaxResult relaxOrRepair(PatternMesh& m, const SpringRelaxOptions& relax,
                                const SplitRepairOptions& repair, const Progress& progress = {},
                                SplitRepairResult* repaired = nullptr);

struct RefinementOptions {
  double fitWeight = 0.1;    // w_fit at level 0 (Eq. 8); level j uses fitWeight * e^-j
  int filterIterations = 3;  // Laplacian filtering passes of h (Eq. 7), the paper's 3 to 5
  int rounds = 2;            // local fit + relaxation rounds per level
  int maxReverts = 4;        // safeguard rounds (see above)
  SplitRepairOptions repair;  // after the split (sweeps 0 = off); target and goal are set from
                              // relax: (1 - margin) maxStrain and band maxStrain
  SpringRelaxOptions relax;  // its maxStrain is the limit
  int threads = 0;           // closest-point queries and relaxation (0 = hardware concurrency)
  // The optional steps of Sec. 3.1, applied at levels 1 .. remeshLevels / inflationLevels (the
  // paper: the first two to three levels); 0 = off. See the header comment for the measurements
  // behind the defaults.
  int remeshLevels = 0;
  RemeshOptions remesh;        // its maxStrain is set to (1 - relax.margin) * relax.maxStrain
  int inflationLevels = 0;
  InflationOptions inflation;  // every fit round, between the fit (Eq. 8) and the relaxation
};

struct RefinementLevelResult {
  int level = 0;
  int vertices = 0, faces = 0;
  int relaxIterations = 0;   // over all rounds
  int revertedVertices = 0;  // moved back by the safeguard
  int roundsKept = 0;        // fit rounds not undone whole by the safeguard
  double meanDistance = 0;   // mean |v - c| over vertices before the last fit round
  double maxStrain = 0;      // after the level
  bool converged = false;    // max strain <= limit
  SplitRepairResult repair;  // of the split state
  RemeshResult remesh;       // when remeshed at this level
  InflationResult inflation; // of the last round, when inflated at this level
};

// Splits m, fits it toward `onP` and relaxes it; `level` = j >= 1.
// With P (and m.source filled) boundary edges are split too (see splitPatternMesh), so the
// chains left for gap filling shrink by half per level.
RefinementLevelResult refineLevel(PatternMesh& m, const ClosestPointQuery& onP, int level,
                                  const RefinementOptions& options = {}, const Progress& progress = {},
                                  const Patch* P = nullptr);

// Before gap filling: inserts P's boundary vertices into M's boundary edges (up to `passes`
// rounds, one chain vertex per edge per round, the chain's middle), each fixed at P's position
// and unfolded in D as in splitPatternMesh, splitting the edge's face (a, b, x) into (a, q, x),
// (q, b, x); only where x is free and both new faces keep 5 % of the face's area in D. The
// edges to x are left to the spring relaxation. Needs m.source. Returns the vertices inserted.
int insertBoundaryChains(PatternMesh& m, const Patch& P, int passes = 4);

// Max strain over all edges of (V, U) with F's edges (helper shared with the driver).
double patternMeshMaxStrain(const PatternMesh& m);

}  // namespace flatfit
