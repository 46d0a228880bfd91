// Coarse-to-fine fitting for dense patches (paper Sec. 3): the driver of method "multiscale".
//
//   P --(3.2.1) coarse boundary B--(3.1) CVD--> P_s (about coarseVertices vertices)
//     --direct pipeline on P_s, fitted onto the dense P (perturbation included)--> (M^0, D^0)
//     --L refinement levels (refinement.h): split 1-to-4 in M and D, local fit + smoothing
//       (Eqs. 7, 8), parallel spring relaxation--> (M^L, D^L)
//     --(3.2) gap filling (gap_filling.h) + a last spring relaxation (and where that does not
//       get within the limit, a split repair, split_repair.h, and another)--> (M, D)
// The number of levels L and the coarse size are chosen together so that the result has about
// targetVertices vertices (P's count by default): L is the smallest level count with
// (target - |dP|) / 4^L <= coarseVertices, and the coarse size is what 4^L splits (plus the
// gap vertices) turn into the target. The coarse boundary spacing is the coarse mesh's mean edge
// length.
// The result has its own connectivity: FitResult::F is M's (not P's), V and U have one row per
// vertex of M; M's boundary is P's boundary loop, every vertex at P's exact position.
// Every promise is checked on the output (strain over all edges from V and U, pattern validity,
// boundary gap); a broken one throws FitError, except that where gap filling had to fan a gap
// whose chain leaves its edge and the limit broke or the pattern overlaps, everything from the
// CVD on is redone with more coarse boundary vertices at those fans (boundaryRetries), already
// before the levels where gap filling on the coarse fit foretells them (foretoldFanStrain). Stages
// are reported in FitResult::stages ("boundary"; "foretold_rounds" and "failed_rounds" where
// rounds were retried: how many and their time; then the kept round's "cvd", "coarse_other"
// where coarse fits ran that the kept start does not use (the other candidates, the constrained
// fits of other starts: how many and their time beyond the kept one's), "coarse_<stage>" of the
// kept start's coarse fit, "failed_starts" where starts failed before it in the levels or after
// gap filling, "level_j", "gap_filling"). Each stage's time includes its own measurements, so
// the stages add up to the fit's time.
// Preconditions: P a valid patch. Cost: the coarse fit (seconds) plus O(V) per level per
// iteration; memory O(V + F).
#pragma once

#include <utility>
#include <vector>

#include "flatfit/boundary_coarsening.h"
#include "flatfit/cvd.h"
#include "flatfit/gap_filling.h"
#include "flatfit/mesh.h"
#include "flatfit/progress.h"
#include "flatfit/refinement.h"

namespace flatfit {

struct MultiscaleOptions {
  int coarseVertices = 1000;    // most vertices of the coarse patch P_s
  int minCoarseVertices = 150;  // fewest vertices of P_s
  double minClusterVertices = 12;  // P's vertices per CVD cluster at least (else more levels,
                                   // or P itself as the coarse mesh when it is that small)
  int targetVertices = 0;       // vertices wanted in the result (0 = P's count)
  int levels = -1;              // refinement levels (-1 = chosen from the sizes above)
  // Perturbed copies of the coarse fit (N*; -1 = FitOptions::perturbations at every limit),
  // used at strain limits below `coarsePerturbationsBelow` only. Measured: at 5 % four copies
  // doubled the dense shirt front's CPU time (6.3 -> 14.4 s) for the same E/diagonal (the
  // unperturbed candidate won; saddle x3 the same), at 1 % they lowered it (shirt 0.00239 ->
  // 0.00225, saddle x3 0.00248 -> 0.00223).
  int coarsePerturbations = 4;
  double coarsePerturbationsBelow = 0.02;
  bool measureStages = true;  // E(M, P) after every stage (one closest-point pass each; the
                              // sleeve x3 at 1 %: 0.3-0.5 s of 4 s)
  BoundaryCoarseningOptions boundary;  // segmentLength 0 = coarse mean edge length
  CvdOptions cvd;                      // sites is set by the driver
  RefinementOptions refinement;        // relax.maxStrain is set from FitOptions::maxStrain
  // Once a level's safeguard undoes its first fit round whole (refineLevel: roundsKept 0), the
  // finer levels of that start only split and relax. In the dense sweep (25 patches x 1 % and
  // 5 %) no start that got through its levels kept a round after such a level; at 1 % the finer
  // levels' undone rounds were most of their time (the sofa cover x4's level 4: 475 Jacobi
  // iterations, the split's relaxation 125 of them).
  bool stopFittingWhenUndone = true;
  GapFillingOptions gaps;
  int finalRelaxIterations = 2000;     // spring relaxation after gap filling
  // Its stall window (SpringRelaxOptions::stallIterations). The levels' 25 stopped it too early:
  // the skirt panel 3D subdivided twice at 1 % stalled at 1.00055 % after 100 iterations, and
  // with 200 it converges (0.97 %).
  int finalStallIterations = 200;
  // ... and once it is within the limit, the levels' window: the last relaxation is there to get
  // the gap filling's triangles within the limit, not to reach the target under it (the
  // jumpsuit front x3 at 1 % spent 400 iterations, 1.5 s, going from 0.97002 % to 0.96999 %).
  int finalStallIterationsWithinLimit = 25;
  // Where gap filling had to fan gaps whose chains leave their edges (GapFillingResult::
  // fannedChords; a straight piece of boundary fans exactly) and the result broke the limit or
  // its pattern overlaps, steps 2-5 are redone with the middle vertex (or the notches, below)
  // of each such gap's chain added to the coarse boundary (the chains there get shorter, and
  // the clustering and the fit change around them), up to this many times. Measured at 5 %, with
  // middles only: the body back x3 passes after 1 retry, the jumpsuit front x3 and the dress front
  // x2 after 3 (fans per round 2, 3, 5, 5 and 2, 1, 1, 1: the fans move, but the gaps get
  // fillable). The torso front x3 first failed: its 12 straight fans were retried too, the added
  // vertices on straight pieces of boundary made the clustering fail; with only the fans off their
  // edges it passes after 3 retries at 5 % and 1 % (fans off their edges per round 1, 2, 1, 0 and
  // 2, 2, 1, 0). With the notches below, the torso front subdivided once needs 6 at 3 % with a
  // coarse patch of 250 vertices
  // (Multiscale.OverlappingPatternsAreRetriedWithMoreCoarseBoundaryVertices; 4 without them).
  int boundaryRetries = 6;
  // A round is retried before its levels where gap filling on its relaxed coarse fit fans gaps
  // off their edges and leaves an edge between two of P's boundary vertices (rigid: no
  // relaxation changes it) strained past this many times the limit (0 = never; see
  // fitMultiscale). Measured on the rounds of the retrying dense patches: rounds that then failed
  // had 4.9-220 times the limit there, rounds that passed with such fans at most 1.1 times.
  double foretoldFanStrain = 2;
  // A retry adds a fanned chain's notches instead of its middle where it has any: its vertices
  // whose face-angle sum exceeds 180 degrees by more than this (a sharp inward corner of P's
  // outline). M's edge across a notch's mouth covers the notch, so the chain runs into M's
  // boundary face, and a middle vertex on one side of the notch leaves the tip inside M again
  // (the dress front x2 at 1 %: a tip of 313 degrees; its fan moved over 4 retries and stayed at
  // 75 %; with the tip added it passes after 1 retry, 13.5 s). A right angle is a notch too:
  // with 90 degrees the body vest front subdivided once (forced to multiscale) missed its
  // armhole corner of 269 degrees, next to the fanned chord's end, and failed at 1 % and 3 %
  // (the middles moved the fan along, the pattern overlapped; at 5 % it took 7 rounds); with 45
  // it passes after at most one retry at every limit from 1 to 10 %. 45 also catches a
  // corner of the dress front x2 (E / diagonal at 1 % 0.0046 -> 0.0029); 30 measured the same,
  // 60 worse (the dress front x2 at 5 % then failed 2 rounds). As a reflex corner of every
  // coarse boundary (BoundaryCoarseningOptions::cornerDegrees 90 instead of 150) it made other
  // fits worse (body back x3 at 5 %: E / diagonal 0.00048 -> 0.0038) or fail (torso front x3
  // at 1 %).
  double retryNotchDegrees = 45;
  // Experimental, off: split M's boundary edges at P's boundary vertices while refining (false:
  // the paper's scheme, boundary edges kept until gap filling). Measured: it gets the dress
  // subdivided twice (249k faces) through refinement with shorter gap chains, but leaves 2-6 %
  // strain at 1 % limits that the relaxation cannot remove, and the dress still overlaps.
  bool splitBoundary = false;
  int insertPasses = 4;       // rounds of insertBoundaryChains before gap filling (splitBoundary)
};

// The order of fitMultiscale's rounds, each given by its coarse boundary (P's boundary vertices
// in loop order). A round that fails with more coarse boundary vertices to try at its fans is
// followed by a round with those, up to maxRetries times; a round stopped at foretold fans is
// such a retry too. Foretelling can be wrong (a foretold round might have passed, a wrong fan
// adds other vertices), so where that chain of rounds fails after foretelling any, a second one
// runs from the first coarse boundary without foretelling: a fit never fails where it would pass
// without it.
class RoundSchedule {
 public:
  RoundSchedule(std::vector<int> sites, int maxRetries, bool foretell)
      : first_(sites), sites_(std::move(sites)), maxRetries_(maxRetries), foretelling_(foretell) {}
  const std::vector<int>& sites() const { return sites_; }  // the current round's
  int retries() const { return retries_; }  // rounds before the current one in its chain
  bool foretell() const { return foretelling_ && retries_ < maxRetries_; }
  // Moves on after the current round failed (`foretold`: stopped at foretold fans; `retrySites`:
  // the coarse boundary with more vertices at its fans, empty if none). False when none is left.
  bool next(bool foretold, const std::vector<int>& retrySites);

 private:
  std::vector<int> first_, sites_;
  int maxRetries_, retries_ = 0;
  bool foretelling_, foretoldAny_ = false;
};

struct FitOptions;
struct FitResult;

class ClosestPointQuery;

// Called by fit() for method "multiscale" (and "auto" above FitOptions::multiscaleAboveFaces).
// `onInput`: closest points on P built by the caller (nullptr: built here).
FitResult fitMultiscale(const Patch& P, const FitOptions& options, const ProgressCallback& progress,
                        const ClosestPointQuery* onInput = nullptr);

// Process peak resident memory so far (MiB, getrusage), 0 where unsupported.
double peakMemoryMiB();

}  // namespace flatfit
