// The one entry point: fit(P, options, progress) -> FitResult (docs/algorithm.md).
//
// method "fl":     FL-mesh processing ([6], Eq. 1) -> M0, global layout -> D0. The baseline:
//                  fully flattenable (strain ~0) but far from P on curved patches.
// method "direct": for P and each of N* perturbed copies (Sec. 2.2, perturb.h), in parallel:
//                  FL mesh and layout as above, isometric fitting (Sec. 2.1) toward the ORIGINAL P,
//                  relaxation (Sec. 2.3) of the pair (M, D) to the strain limit with M's boundary
//                  vertices on P's; the candidate with the smallest E(M, P) wins. Candidate 0 is
//                  the unperturbed P, so perturbation never makes the result worse. For patches up
//                  to a few thousand faces. A candidate's FL mesh, where it converged to a valid
//                  pattern, competes too (its strain is <= 1e-6, within any limit), so the
//                  result is never farther from P than the FL baseline, and a patch whose fits
//                  all miss the limit still gets its FL mesh (FitResult::flMeshWon says so).
//                  Finally the winner (fit or FL mesh) goes through the strain-constrained
//                  fitting (constrained_fit.h), kept where it lowers E with a valid pattern.
// method "auto":   "multiscale" above FitOptions::multiscaleAboveFaces; below, with the triangle
//                  measure, first the strain-limited local/global fit on P's own mesh
//                  (strain_limiting.h) from P's layout, and where that does not reach the limit
//                  from the FL mesh's layout, polished by the strain-constrained fitting
//                  (principal). Where it cannot bring every triangle within the limit, "direct"
//                  runs as if asked for, its stages reported after the try's "layout" and
//                  "strain_limit".
// Determinism: each candidate is computed on one thread from its own seed, and the winner is
// the smallest E (ties: lowest index), so the same seed gives bitwise the same result whatever
// the thread count.
//
// Every result is checked before it is returned: the pattern must have no flipped or zero-area
// triangle and no overlap, and (method "direct") the max strain over all edges must be within
// the limit; otherwise FitError says what failed and no result is returned (FitError::bestEffort
// may carry the closest valid one when only the limit was missed). A cancelled run throws
// Cancelled. The caller's data is never modified.
#pragma once

#include <array>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "flatfit/constrained_fit.h"
#include "flatfit/fl_mesh.h"
#include "flatfit/isometric_fit.h"
#include "flatfit/layout.h"
#include "flatfit/mesh.h"
#include "flatfit/multiscale.h"
#include "flatfit/perturb.h"
#include "flatfit/principal_strain.h"
#include "flatfit/progress.h"
#include "flatfit/relax.h"
#include "flatfit/strain_limiting.h"

namespace flatfit {

struct FitResult;

// The strain limits a fit accepts, the same in every interface (CLI, Python, add-on, batch
// script): fractions from 0.0001 (0.01 %) to 0.5 (50 %).
inline constexpr double kMinStrainLimit = 1e-4;
inline constexpr double kMaxStrainLimit = 0.5;

// "a fraction between 0.0001 and 0.5, e.g. 0.05 for 5 %": the allowed range, for messages.
std::string strainLimitRange();

// A strain limit written as a fraction ("0.05") or a percentage ("5%", "5 %"); throws
// std::invalid_argument, whose message says what is allowed, where `text` is neither or the
// value is outside [kMinStrainLimit, kMaxStrainLimit].
double parseStrainLimit(const std::string& text);

struct FitOptions {
  std::string method = "auto";  // "fl", "direct", "multiscale" (Sec. 3, multiscale.h) or "auto"
  // Method "auto": multiscale above this many faces of P (else see `strainLimit`). Direct takes about a second
  // per 2k faces and grows faster than linearly; the CVD coarsening to ~1000 sites needs clusters
  // of several faces each, and failed to give a valid dual on 7k-face samples (measured).
  int multiscaleAboveFaces = 20000;
  MultiscaleOptions multiscale;   // method "multiscale": coarsening, levels, gap filling
  double maxStrain = 0.05;        // s: the strain limit (0.05 = 5 %)
  // What the limit bounds: "triangle" (the default), every triangle's principal strains
  // (metrics.h), so the cloth is within s in every direction; "edge", every edge's strain (the
  // paper's measure, which a sliver triangle can keep while stretched far more inside). With
  // "triangle" the result of the paper's pipeline is then projected onto the limit
  // (principal_strain.h) and fitted toward P again within it (constrained_fit.h, principal).
  // Method multiscale keeps the edge measure (FitResult::strainMeasure says which was kept):
  // its refinement levels relax edges, and projecting a 100k-face result afterwards took
  // minutes without reaching the limit.
  std::string strainMeasure = "triangle";
  PrincipalStrainOptions principal;  // the projection; its maxStrain is set from `maxStrain`
  // Method "auto" (up to multiscaleAboveFaces, triangle measure) first fits on P's own mesh: P's
  // layout (and where that does not reach the limit, the FL mesh's), the strain-limited
  // local/global fit from P (strain_limiting.h; its maxStrain is set from `maxStrain`), then the
  // constrained fitting. Where the local/global fit does not bring
  // every triangle within the limit, the paper's pipeline (method direct) runs as before.
  StrainLimitOptions strainLimit;
  // ... and where that ends with triangles past the limit, this many steps at most of the
  // principal-strain projection (principal_strain.h) before the constrained fitting (0: none).
  // Only where at most this fraction of the pattern's area is past the limit: measured, the
  // projection reached the limit from 0.1-8 % (vest front and shirt front at 5 %, t-shirt front
  // at 1 %) and not from 23-65 % (five panels at 1 %, 13-17 s each before method direct).
  int ownMeshProjectIterations = 60;
  double ownMeshProjectAreaOver = 0.1;
  // Woven fabric (woven_strain.h): where any of warp, weft, shear is set, the result keeps those
  // limits along its grain (and maxStrain in every direction: set it to kMaxStrainLimit to leave
  // only the woven ones), with the pattern turned upright about `woven.up` where that is not zero
  // (piece_orientation.h), so that the grain lies along the model's up. fit() then tries the
  // local/global fit on P's own mesh within the woven band (woven_fit.h); where that does not
  // reach the limits, the fit within the largest isotropic limit inside them
  // (WovenLimits::isotropicEquivalent) gives the result.
  WovenLimits woven;
  // Seams (P's boundary edges that another piece, or another part of P's boundary, is sewn to;
  // vertex pairs in P's numbering): where given, every one's pattern length stays within
  // seamStrain of its 3D length (|l_D / l_M - 1|), so that both sides of a seam, fitted apart,
  // agree within twice that over any stretch of it. Kept by the projection's and the
  // constrained fitting's held edges (principal_strain.h, constrained_fit.h) and checked on the
  // result; the coarse-to-fine method and woven limits do not keep them yet and refuse them.
  std::vector<std::array<int, 2>> seamEdges;
  double seamStrain = 4e-4;
  FlMeshOptions flMesh;           // FL-mesh processing
  int flFinishIterations = 100;   // relaxation steps that finish a stalled FL mesh (0: none)
  LayoutOptions layout;           // planar layout of the FL mesh
  IsometricFitOptions fit;        // isometric fitting (fit.strainTolerance: the 10 % of Sec. 2.1)
  PairRelaxOptions relax;         // relaxation; its maxStrain is set from `maxStrain`
  // Where a fit with free edges (fit.freeStrainFraction > 0) relaxes short of the limit, the
  // candidate fits again with every edge held in the band (pipeline.cpp: fitAndRelax).
  bool refitHeld = true;
  // The winner's strain-constrained fitting (constrained_fit.h; stages = 0: none); its maxStrain
  // is set from `maxStrain`.
  ConstrainedFitOptions constrainedFit;
  // Method direct: the options of a tightenFit the caller runs on the result (the multiscale
  // driver, which fits with constrainedFit.stages = 0 and keeps both states). A worker left
  // without a candidate while others run tightens the best one finished so far with them; where
  // that one wins, FitResult::tightened holds what tightenFit(P, target, *tightenAhead, ...) on
  // the result gives, bitwise. (fit() does the same for its own constrained fitting.)
  const FitOptions* tightenAhead = nullptr;
  // Where set, a candidate is tightened ahead only where this accepts its result (V, U, stages);
  // the multiscale driver declines coarse fits whose gap filling foretells a retry.
  std::function<bool(const FitResult&)> tightenAheadIf;
  int perturbations = 10;         // N*: perturbed copies besides P itself (0 = P only)
  PerturbOptions perturb;         // anchors, magnitude, seed of the perturbation
  int threads = 0;                // worker threads over candidates (0 = hardware concurrency)
};

// What one stage did, measured on its output state (E over P's diagonal, strains against the
// pattern current at that stage).
struct StageReport {
  std::string name;       // "fl_mesh", "layout", "fit", "relax"
  int iterations = 0;     // the stage's own iteration count
  double seconds = 0;     // wall time
  double error = 0;       // E(M, P) / diagonal after the stage
  double maxStrain = 0;   // max edge strain after the stage (principal_strain and
                          // constrained_fit_principal: max principal strain, metrics.h)
  double meanStrain = 0;  // mean edge strain after the stage
  double boundaryGap = 0;  // max distance of a boundary vertex of M from its place on P / diagonal
  double peakMemoryMiB = 0;  // process peak resident memory after the stage (multiscale only)
};

// One perturbation candidate of method "direct".
struct CandidateReport {
  int index = 0;             // 0 = unperturbed P
  bool ok = false;           // produced a valid result within the strain limit
  double error = 0;          // E(M, P) / diagonal of its result (when ok)
  double maxStrain = 0;      // of its result (when ok)
  std::string failure;       // why not ok
  double flError = -1;       // E / diagonal of its FL mesh where that is a valid result, else -1
};

struct FitResult {
  MatrixX3d V;                      // M, #V by 3 (rows follow P.V)
  MatrixX2d U;                      // D, #V by 2, true scale
  MatrixX3i F;                      // P.F
  std::string strainMeasure;        // what the limit was kept on: "triangle" or "edge"
  std::vector<StageReport> stages;  // of the winning candidate, in execution order
  std::vector<CandidateReport> candidates;  // method "direct": every candidate, by index
  int bestCandidate = 0;            // index of the winner
  bool flMeshWon = false;           // direct: the winner was that candidate's FL mesh (see fit())
  // Method auto's try on P's own mesh: "reached" (the result; no FL mesh or candidates ran, so
  // angleResidual and flConverged say nothing), "not reached" (method direct gave the result),
  // empty where it did not run.
  std::string ownMeshTry;
  double angleResidual = 0;         // final max |2 pi - theta| of the FL stage (rad)
  bool flConverged = false;         // FL stage met its tolerance
  double seconds = 0;               // total wall time
  // With FitOptions::tightenAhead, where the candidate tightened ahead won: this result after
  // that tightenFit; null otherwise.
  std::shared_ptr<const FitResult> tightened;
};

// A fit that cannot keep its promises. Where the only promise broken is the strain limit (every
// candidate reached a valid pattern with M's boundary on P's, but none got under the limit),
// `bestEffort` holds the candidate with the smallest max strain (ties: smaller E), finite and
// checked like any result except for the limit; null otherwise. Callers may offer it to the
// user, clearly marked as over the limit.
class FitError : public std::runtime_error {
 public:
  explicit FitError(const std::string& what, std::shared_ptr<const FitResult> best = nullptr)
      : std::runtime_error(what), bestEffort(std::move(best)) {}
  std::shared_ptr<const FitResult> bestEffort;
};

// `target` (optional): fit onto this surface instead of P (the multiscale driver passes the dense
// input while P is its coarse patch); E and the stage reports then measure against `target`.
// Method multiscale fits onto P itself: there `target` must be built on P (the CLI shares one
// with its metrics).
FitResult fit(const Patch& P, const FitOptions& options = {}, const ProgressCallback& progress = {},
              const ClosestPointQuery* target = nullptr);

// The last stage of method "direct" on its own: strain-constrained fitting (constrained_fit.h)
// of `result` onto `onP`, kept where it lowers E and the result keeps every promise (the stage
// itself never leaves the limit or lets D flip or overlap; the check here is the guard rail
// every result passes); a "constrained_fit" stage is then added to result.stages. fit() with
// options.constrainedFit.stages > 0 ends with it; on a result of fit() with stages = 0 it gives
// the same, and the caller keeps both (the multiscale driver falls back on the relaxed one).
void tightenFit(const Patch& P, const ClosestPointQuery& onP, const FitOptions& options, const Progress& progress,
                FitResult& result);

// Method auto's first try on its own: P's layout, the strain-limited local/global fit from P
// (strain_limiting.h; FitOptions::strainLimit), where that ends with triangles past the limit
// the principal-strain projection (ownMeshProjectIterations steps at most), and where every
// triangle is then strictly within the constrained fitting's band with a valid pattern, the
// constrained fitting (principal barrier). Where that start does not reach the limit (or P's
// layout turns a triangle over), the same from the FL mesh's layout (method fl's pattern, a
// valid pattern of P's faces). ownMeshTry says "reached" (V, U: the result, checked)
// or "not reached" (only the stages are meaningful). Never throws FitError.
FitResult fitOwnMesh(const Patch& P, const FitOptions& options = {}, const ProgressCallback& progress = {},
                     const ClosestPointQuery* target = nullptr);

// Whether fit() runs method multiscale on a patch of `numFaces` faces: asked for, or method auto
// above FitOptions::multiscaleAboveFaces.
bool runsMultiscale(int numFaces, const FitOptions& options);

// Whether fit() keeps FitOptions::seamEdges with these options on a patch of `numFaces` faces:
// one limit in triangles (no woven limits), method direct or auto below the coarse-to-fine
// size. Elsewhere it refuses them.
bool keepsSeams(int numFaces, const FitOptions& options);

// The threads a fit with these options runs on: options.threads, or all cores where it is 0.
int runThreads(const FitOptions& options);

}  // namespace flatfit
