// Relaxation for accurate strain control (paper Section 2.3, Eq. 6).
//
// Two layers:
//
// 1. `relaxEdgeLengths`: a generic Newton solver with a backtracking (Armijo) line search for
//        E(X) = sum_e (|x_i - x_j| - l_e)^2                                        (Eq. 6)
//    over the free rows of X (#V by d, d = 3 for the surface M, d = 2 for the pattern D).
//    Fixed rows are copied bitwise and never move. The exact per-edge Hessian,
//        2 [ n n^T + (1 - l/|e|) (I - n n^T) ],   n = e / |e|,
//    is indefinite where an edge is compressed (|e| < l); the solver clamps the factor
//    (1 - l/|e|) at 0, which makes every edge block positive semi-definite (a Gauss-Newton-like
//    projection; it equals the true Hessian on stretched edges), and adds a tiny diagonal
//    regulariser (relative to the mean diagonal) so the sparse Cholesky always succeeds, also
//    along null directions such as rigid motions of a free pattern. Each accepted step satisfies
//    the Armijo condition, so E strictly decreases. With d = 2 and faces given, a step that
//    would flip a triangle (change the sign of its signed area relative to X0) is shortened
//    until none flips.
//    Stops when the max strain over the given edges is <= (1 - margin) * maxStrain, when E no
//    longer decreases, or after maxIterations.
//    Cost per iteration: one numeric sparse LDL^T factorisation (the pattern is analysed once),
//    O(E) assembly, a few O(E + F) energy evaluations in the line search; O(V + E) memory.
//
// 2. `relaxPair`: the strain-controlled relaxation of the pair (M, D) the pipeline calls.
//    M's boundary vertices are placed exactly (bitwise) at `boundaryTarget` (P's boundary) and
//    fixed. Then Newton solves (same projection / regulariser / Armijo line search as above) of
//        J(M, D) = sum_e w_e [ (|v_i - v_j| - |u_i - u_j|)^2 + mu (|u_i - u_j| - l_e)^2 ]
//    over ALL edges, jointly over M's interior vertices and all of D's vertices, with the flip
//    guard on D; l_e is the input pattern length and w_e = 1 / l_e^2, so the first part is about
//    the sum of squared strains. Stops when the strain | |v_i - v_j| / |u_i - u_j| - 1 | over
//    ALL edges (boundary edges included, docs/metrics.md) is <= (1 - margin) * maxStrain.
//    Why D moves: an edge between two boundary vertices has its 3D length fixed by P, so only D
//    can change its strain. With D fixed and mu = 0 the first part is Eq. 6 (edge-weighted).
//    Why one joint solve and not alternating 3D (Eq. 6, D fixed) and 2D (M fixed) steps: the
//    alternation is a block-coordinate descent on the same J and zig-zags. Measured on the
//    skirt pair (817 vertices): alternating 3 + 3 Newton iterations per round needed 15 rounds
//    for 5 % and did not reach 1 % in 30 rounds (stuck near 3.5 %); the joint solve reaches
//    1 % in 7 to 40 iterations. Each step moves both shapes, so M also moves less than it
//    would with a 3D-only relaxation.
//    Why w_e: unweighted, short edges (small absolute error, large strain) were neglected and
//    the solve stalled at 17 % strain on the skirt, its line search blocked by near-flips.
//    Why the anchor mu: without it J is lowered by collapsing a region of M and D together
//    (both lengths -> 0): on the skirt split 1-to-4, edges shrank from 1.1 to 0.01 and the strain
//    rose to 171 %. The anchor biases D toward its input lengths, so it is used as a
//    continuation: mu, mu/10, mu/100, then 0, each stage starting where the last one stalled.
//    (Minimising the squared strain (|v|/|u| - 1)^2 directly, with an eigenvalue-clamped 5 by 5
//    edge Hessian, was tried too: it stalls at 10 % on the skirt.)
//    Gauge of D: nothing is pinned. J's first part is invariant under rigid motions of D; the
//    regulariser and the anchor keep the system definite and the gradient has no component
//    along translations, so D does not drift; pinning a vertex and an edge direction would add
//    artificial stiffness there.
//    D keeps the orientation of every triangle of the input U (the guard checks each trial).
//    Deterministic: sequential, fixed orderings, so identical inputs give bitwise-identical
//    outputs.
//    Cost per iteration: one numeric sparse LDL^T of size 3 V_int + 2 V every
//    factorizationReuse + 1 iterations (unknowns numbered once in AMD order, pattern analysed
//    once for all stages), O(E) assembly; memory O(E) (a 10 by 10 slot table per edge, 400 bytes).
//    Measured (bench/relax_bench): ~20 ms per iteration at 817 vertices, ~0.17 s at 3.1k.
//
// Strain measures. The strain of an edge is the project's definition |v|/|u| - 1 (3D over 2D).
// Relaxing M toward D (rest lengths from D): |x|/l - 1. Relaxing D toward M (rest lengths
// from M): l/|x| - 1. `RelaxOptions::strainMeasure` selects which, so a solve stops on exactly
// the project's strain.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <string>
#include <vector>

#include "flatfit/mesh.h"
#include "flatfit/progress.h"

namespace flatfit {

enum class StrainMeasure {
  CurrentOverRest,  // | |x_i - x_j| / l_e - 1 |  (X is M in 3D, l from D)
  RestOverCurrent,  // | l_e / |x_i - x_j| - 1 |  (X is D in 2D, l from M)
};

struct RelaxOptions {
  double maxStrain = 0.05;  // strain limit s (fraction, 0.05 = 5 %), over the given edges
  double margin = 0.02;     // stop at (1 - margin) * maxStrain, clear of round-off
  int maxIterations = 100;  // Newton iterations at most
  StrainMeasure strainMeasure = StrainMeasure::CurrentOverRest;  // how strain is measured
  double regularization = 1e-9;      // diagonal added to the Hessian, times its mean diagonal
  double armijo = 1e-4;              // sufficient-decrease constant c of the line search
  int maxLineSearchSteps = 40;       // step halvings at most before giving up
  double relativeTolerance = 1e-13;  // stop when an iteration lowers E by less than this * E
  bool flipGuard = true;             // d = 2 with faces: reject steps that flip a triangle
  int factorizationReuse = 0;        // steps that reuse the last factorisation (modified Newton)
};

struct RelaxResult {
  Eigen::MatrixXd X;                  // #V by d, relaxed positions (fixed rows bitwise from X0)
  int iterations = 0;                 // accepted Newton steps
  double initialEnergy = 0;           // E(X0)
  double energy = 0;                  // E(X)
  double maxStrain = 0;               // max strain over the given edges (options.strainMeasure)
  bool converged = false;             // maxStrain <= options.maxStrain
  int flipRejections = 0;             // trial steps shortened because a triangle would flip
  std::string stopReason;             // "target", "stalled", "max_iterations", "no_free_vertex"
  std::vector<double> energyHistory;  // E before the first and after each accepted step
};

// Relaxes the free rows of X0 (#V by 2 or 3) toward the rest lengths (#E, > 0) of `edges`
// (#E by 2). `fixed` (#V, nonzero = fixed). `faces` (#F by 3, nullable) enables the flip guard
// when d = 2 (ignored when d = 3). Throws std::invalid_argument on inconsistent shapes,
// out-of-range indices, non-finite input or non-positive rest lengths.
RelaxResult relaxEdgeLengths(const Eigen::MatrixXd& X0, const MatrixX2i& edges,
                             const Eigen::VectorXd& restLengths, const std::vector<char>& fixed,
                             const MatrixX3i* faces = nullptr, const RelaxOptions& options = {},
                             const Progress& progress = {});

// The energy of Eq. 6, its gradient (#V by d) and Hessian ((d #V) square, dofs ordered
// x_0, y_0, (z_0), x_1, ...; all vertices, none fixed). `projected` clamps the compressed part as
// the solver does; false gives the exact (possibly indefinite) Hessian. For tests and reuse.
double edgeLengthEnergy(const Eigen::MatrixXd& X, const MatrixX2i& edges,
                        const Eigen::VectorXd& restLengths);
Eigen::MatrixXd edgeLengthGradient(const Eigen::MatrixXd& X, const MatrixX2i& edges,
                                   const Eigen::VectorXd& restLengths);
Eigen::SparseMatrix<double> edgeLengthHessian(const Eigen::MatrixXd& X, const MatrixX2i& edges,
                                              const Eigen::VectorXd& restLengths, bool projected);

struct PairRelaxOptions {
  double maxStrain = 0.05;       // strain limit s over ALL edges (fraction, 0.05 = 5 %)
  double margin = 0.02;          // stop at (1 - margin) * maxStrain, clear of round-off
  int maxIterations = 300;       // joint Newton iterations at most
  int iterationsPerStage = 15;   // before the damping continuation moves to the next stage
  double patternAnchor = 0.01;   // mu: weight pulling D's edges toward their input lengths
  double regularization = 0.1;  // initial Levenberg-Marquardt damping, times the mean Hessian diagonal
  double minRegularization = 1e-9;  // damping floor of the continuation
  int factorizationReuse = 1;       // Newton steps per factorisation minus one (modified Newton)
};

struct PairRelaxResult {
  MatrixX3d V;                  // #V by 3, M; boundary rows bitwise equal to boundaryTarget
  MatrixX2d U;                  // #V by 2, D; every triangle oriented as in the input U
  int iterations = 0;           // joint Newton iterations (each moves M and D together)
  int rounds = 1;               // kept for callers of the alternating design: always 1
  int iterations3d = 0;         // = iterations (M moves in every joint iteration)
  int iterations2d = 0;         // = 0 (no separate 2D step), so 3d + 2d = iterations
  double initialMaxStrain = 0;  // max strain of (V with its boundary placed, U) before relaxing
  double maxStrain = 0;         // max strain over all edges (docs/metrics.md)
  double meanStrain = 0;        // mean strain over all edges
  bool converged = false;       // maxStrain <= options.maxStrain
  double initialEnergy = 0;     // J before relaxing (boundary placed)
  double energy = 0;            // J after
  int flipRejections = 0;       // trial steps shortened because a triangle of D would flip
  std::string stopReason;       // "target", "stalled", "max_iterations"
};

// V (#V by 3, M), U (#V by 2, D), F (#F by 3), boundaryTarget (#V by 3, rows read where
// isBoundary), isBoundary (#V). Preconditions: no zero-length pattern edge, no degenerate
// triangle in U. Throws std::invalid_argument on inconsistent shapes or bad input.
PairRelaxResult relaxPair(const MatrixX3d& V, const MatrixX2d& U, const MatrixX3i& F,
                          const MatrixX3d& boundaryTarget, const std::vector<char>& isBoundary,
                          const PairRelaxOptions& options = {}, const Progress& progress = {});

}  // namespace flatfit
