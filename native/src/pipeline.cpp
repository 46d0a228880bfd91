#include "flatfit/pipeline.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "flatfit/closest_point.h"
#include "flatfit/finite.h"
#include "flatfit/metrics.h"
#include "flatfit/piece_orientation.h"
#include "flatfit/thread_share.h"
#include "flatfit/woven_fit.h"
#include "stage_report.h"

namespace flatfit {
namespace {

// Strain over all edges below which a stalled FL result, relaxed together with its pattern,
// counts as flattenable (issue contract: an FL result has max strain <= 1e-6).
constexpr double kFlStrain = 0.98e-6;
constexpr double kTwoPi = 6.283185307179586476925286766559;
// Step-metric position weight of the first FL attempt (fl_mesh.h: stepPositionWeight).
constexpr double kCloseStepPositionWeight = 1.0;

// The constrained fitting's options for the triangle measure (principal barrier at the limit).
ConstrainedFitOptions principalFitOptions(const FitOptions& options, int threads) {
  ConstrainedFitOptions co = options.constrainedFit;
  co.maxStrain = options.maxStrain;
  co.principal = true;
  co.threads = threads;
  co.heldEdges = options.seamEdges;
  co.heldStrain = options.seamStrain;
  return co;
}

// The principal-strain projection's options: its margin strictly inside the constrained
// fitting's band, so that the projected pair can start it.
PrincipalStrainOptions projectionOptions(const FitOptions& options) {
  PrincipalStrainOptions po = options.principal;
  po.maxStrain = options.maxStrain;
  po.margin = std::max(po.margin, 2 * options.constrainedFit.margin);
  po.heldEdges = options.seamEdges;
  po.heldStrain = options.seamStrain;
  return po;
}

// The largest |l_D / l_M - 1| over the seam edges (0 without any).
double maxSeamStrain(const MatrixX3d& V, const MatrixX2d& U, const FitOptions& options) {
  double worst = 0;
  for (const auto& e : options.seamEdges)
    worst = std::max(worst, std::abs((U.row(e[0]) - U.row(e[1])).norm() / (V.row(e[0]) - V.row(e[1])).norm() - 1));
  return worst;
}

// Whether every seam edge is within the projection's margin of seamStrain (the band the
// constrained fitting can start from).
bool seamsWithinBand(const MatrixX3d& V, const MatrixX2d& U, const FitOptions& options) {
  return maxSeamStrain(V, U, options) <= (1 - projectionOptions(options).margin) * options.seamStrain;
}

// Guard rail for seams: every seam edge of the result within seamStrain; throws FitError otherwise.
FitResult requireSeams(FitResult r, const FitOptions& options) {
  const double worst = maxSeamStrain(r.V, r.U, options);
  if (!(worst <= options.seamStrain * (1 + 1e-9))) {
    std::ostringstream s;
    s << "could not hold the seams' pattern lengths within " << 100 * options.seamStrain << " % of their 3D lengths "
      << "(a seam edge is off by " << 100 * worst << " %): allow a larger strain or fit without seams";
    throw FitError(s.str());
  }
  return r;
}

// P's boundary edges as seams: valid indices, each pair an edge of P's boundary loop.
void checkSeamEdges(const Patch& P, const FitOptions& options) {
  const std::vector<int>& loop = P.topology.boundaryLoop;
  std::set<std::pair<int, int>> boundary;
  for (std::size_t k = 0; k < loop.size(); ++k) boundary.insert(std::minmax(loop[k], loop[(k + 1) % loop.size()]));
  for (const auto& e : options.seamEdges)
    if (!boundary.count(std::minmax(e[0], e[1])))
      throw std::invalid_argument("seam edge (" + std::to_string(e[0]) + ", " + std::to_string(e[1]) +
                                  ") is not an edge of the patch's boundary");
}

// Guard rail: no NaN or Inf leaves fit() (finite.h names the field).
FitResult requireFinite(FitResult r) {
  const std::string bad = firstNonFinite(r);
  if (!bad.empty())
    throw FitError("the result contains a non-finite number (" + bad +
                   "); this is a bug, please report it with the input patch");
  return r;
}

void requireValidPattern(const MatrixX2d& U, const MatrixX3i& F, const char* stage) {
  const PatternValidity v = checkPattern(U, F);
  if (v.valid()) return;
  std::ostringstream s;
  s << "the pattern after " << stage << " is not a valid cutting pattern (" << v.flipped
    << " flipped, " << v.degenerate << " zero-area triangles" << (v.overlaps ? ", overlaps itself" : "")
    << "). The patch is probably too curved to unfold in one piece: cut it into smaller panels.";
  throw FitError(s.str());
}

// One candidate's full run: FL processing of `start` (P or a perturbed copy), layout, fitting onto
// the original P, relaxation. Throws FitError when its result breaks a promise.
struct Candidate {
  MatrixX3d V;
  MatrixX2d U;
  std::vector<StageReport> stages;
  double angleResidual = 0;
  bool flConverged = false;
  std::string overLimit;         // set when V, U are valid but over the strain limit: why
  std::exception_ptr fitFailed;  // method direct: fitting or relaxation threw (V, U empty)
  // Method direct: the candidate's FL mesh and pattern when they are a valid result (FL
  // converged, pattern valid, boundary on P): strain <= 1e-6, within any limit.
  bool hasFl = false;
  MatrixX3d flV;
  MatrixX2d flU;
  std::size_t flStages = 0;  // stages[0 .. flStages) produced it; stages[flStages - 1] measures it
};

// Method "direct" after the FL stage: fitting of (M0, D0) onto P, relaxation to the limit; sets
// c.V, c.U (and c.overLimit when the limit was missed) or throws FitError.
void fitAndRelax(const Patch& P, const ClosestPointQuery& onP, const MatrixX3d& V0,
                 const MatrixX2d& U0, const FitOptions& options, const Progress& progress,
                 Candidate& c) {
  // Method "direct" uses D0 for its edge lengths and re-lays the pattern during relaxation, so
  // only its final pattern has to be a valid cutting pattern.
  // Fitting lets edges well inside the strain band change length freely (the active-set
  // projection, fast_projection.h): much closer fits, but a fit that uses the whole band can
  // leave a state the relaxation cannot bring to the limit (measured: the saddle at 1 % and 5 %).
  // Then the fit is run again with every edge held inside the band, which
  // stays nearer the pattern's shape and relaxes more easily.
  IsometricFitOptions fitOptions = options.fit;
  PairRelaxOptions relaxOptions = options.relax;
  relaxOptions.maxStrain = options.maxStrain;
  PairRelaxResult relaxed;
  for (;;) {
    auto t0 = Clock::now();
    const IsometricFitResult fitted = fitIsometric(P, onP, V0, U0, fitOptions, progress);
    // The fit measured E of the state it returns, from the same exact closest points.
    c.stages.push_back(measured("fit", fitted.steps, secondsSince(t0), P, fitted.error, fitted.V, U0));
    t0 = Clock::now();
    relaxed = relaxPair(fitted.V, U0, P.F, P.V, P.topology.isBoundaryVertex, relaxOptions, progress);
    c.stages.push_back(measure("relax", relaxed.iterations3d + relaxed.iterations2d,
                               secondsSince(t0), P, onP, relaxed.V, relaxed.U,
                               options.fit.queryThreads()));
    const bool ok = relaxed.converged && checkPattern(relaxed.U, P.F).valid();
    if (ok || !options.refitHeld || !(fitOptions.freeStrainFraction > 0)) break;
    fitOptions.freeStrainFraction = 0;
  }
  requireValidPattern(relaxed.U, P.F, "relaxation");
  if (!relaxed.converged) {
    std::ostringstream s;
    s << "could not reach the strain limit of " << 100 * options.maxStrain << " % (best "
      << 100 * relaxed.maxStrain << " %). Allow a larger strain, or cut the patch into smaller panels.";
    c.overLimit = s.str();
  }
  c.V = relaxed.V;
  c.U = relaxed.U;
}

Candidate runCandidate(const Patch& P, const ClosestPointQuery& onP, const MatrixX3d& start,
                       const FitOptions& options, const Progress& progress) {
  Candidate c;
  Patch Pk = P;  // same connectivity and boundary, the candidate's interior positions
  Pk.V = start;

  auto t0 = Clock::now();
  // FL processing first with a step metric that keeps M0 close to P (a closer start for the fit:
  // measured at 5 %, N* = 0, E/diagonal with weight 1 against 0.1: t-shirt front 0.00015 vs
  // 0.00025, back 0.00012 vs 0.00019, sleeve 0.00021 vs 0.00043, shoe 0.0092 vs 0.016); where
  // that stalls (the dress front), again with the smoother metric of options.flMesh.
  FlMeshOptions closeFl = options.flMesh;
  closeFl.stepPositionWeight = std::max(options.flMesh.stepPositionWeight, kCloseStepPositionWeight);
  FlMeshResult fl = makeFlattenable(Pk, closeFl, progress);
  if (!fl.converged && closeFl.stepPositionWeight > options.flMesh.stepPositionWeight)
    fl = makeFlattenable(Pk, options.flMesh, progress);
  c.angleResidual = fl.maxAngleResidual;
  const double flSeconds = secondsSince(t0);

  t0 = Clock::now();
  LayoutResult layout = layoutPattern(fl.V, P.F, options.layout, progress);
  const double layoutSeconds = secondsSince(t0);
  // Both stages end in the pair (M0, D0): measured once.
  c.stages.push_back(measure("fl_mesh", fl.iterations, flSeconds, P, onP, fl.V, layout.U,
                             options.fit.queryThreads()));
  c.stages.push_back(c.stages.back());
  c.stages.back().name = "layout";
  c.stages.back().iterations = layout.iterations;
  c.stages.back().seconds = layoutSeconds;
  MatrixX3d V0 = fl.V;
  // Angle sums at 2*pi make M0 flattenable, but D0 is only as isometric as the layout got: on
  // near-degenerate input (fuzzing) it can stall far from M0, so FL counts as done only where the
  // measured strain of (M0, D0) is at most kFlStrain (on every sample it is below 4e-10).
  const double layoutStrain = c.stages.back().maxStrain;
  c.flConverged = fl.converged && layoutStrain <= kFlStrain;
  // When the angle-sum solver stalls short of its tolerance (measured floors 3.6e-4 .. 2.3e-2
  // rad on some caps and covers), or the layout does, the pair (M0, D0) is relaxed to a strain of
  // kFlStrain over all edges with the boundary fixed (relax.h). Where that succeeds, M0 is
  // isometric to a valid pattern to that accuracy, i.e. flattenable, and its angle residual is
  // re-measured.
  if (!c.flConverged && options.flFinishIterations > 0) {
    t0 = Clock::now();
    PairRelaxOptions finish;
    finish.maxStrain = kFlStrain;
    finish.maxIterations = options.flFinishIterations;
    const PairRelaxResult r =
        relaxPair(fl.V, layout.U, P.F, P.V, P.topology.isBoundaryVertex, finish, progress);
    if (r.converged && checkPattern(r.U, P.F).valid()) {
      V0 = r.V;
      layout.U = r.U;
      c.flConverged = true;
      const Eigen::VectorXd theta = angleSums(V0, P.F);
      c.angleResidual = 0;
      for (int v : P.topology.interiorVertices)
        c.angleResidual = std::max(c.angleResidual, std::abs(kTwoPi - theta[v]));
    }
    c.stages.push_back(measure("fl_finish", r.iterations, secondsSince(t0), P, onP, r.V, r.U,
                               options.fit.queryThreads()));
  }
  if (options.method == "fl") {
    if (!c.flConverged) {
      const std::string why =
          fl.converged
              ? "the layout of the FL mesh stalled at a strain of " + std::to_string(layoutStrain)
              : "FL-mesh processing did not converge (angle residual " +
                    std::to_string(fl.maxAngleResidual) + " rad): " + fl.message;
      throw FitError(
          why +
          "; relaxing it to a flat pattern did not succeed either. The patch is too "
          "curved for one flattenable piece with this boundary: cut it into smaller panels.");
    }
    requireValidPattern(layout.U, P.F, "the FL-mesh layout");
    c.V = V0;
    c.U = layout.U;
    return c;
  }
  bool boundaryOnP = true;
  for (int b : P.topology.boundaryLoop) boundaryOnP = boundaryOnP && V0.row(b) == P.V.row(b);
  if (c.flConverged && boundaryOnP && checkPattern(layout.U, P.F).valid()) {
    c.hasFl = true;
    c.flV = V0;
    c.flU = layout.U;
    c.flStages = c.stages.size();
  }
  try {
    fitAndRelax(P, onP, V0, layout.U, options, progress, c);
  } catch (...) {
    c.fitFailed = std::current_exception();
  }
  return c;
}


// Why a candidate failed, from what it threw. A numerical failure inside a solver (a singular
// system, a diverging projection) fails that candidate only; cancellation, invalid input, logic
// errors, bad_alloc, ... propagate.
std::string failureOf(const std::exception_ptr& error) {
  try {
    std::rethrow_exception(error);
  } catch (const FitError& e) {
    return e.what();
  } catch (const Cancelled&) {
    throw;
  } catch (const MeshError&) {
    throw;
  } catch (const std::runtime_error& e) {
    return std::string("a solver failed: ") + e.what();
  }
}

// Candidate c's M, D and the stages that produced them (its FL mesh when `isFl`), into r.
void takeState(const Candidate& c, bool isFl, FitResult& r) {
  r.V = isFl ? c.flV : c.V;
  r.U = isFl ? c.flU : c.U;
  r.stages.assign(c.stages.begin(), c.stages.begin() + (isFl ? c.flStages : c.stages.size()));
}

// The result of candidate k (its FL mesh when `isFl`), with the run's candidate reports.

FitResult winnerResult(const FitResult& reports, const Candidate& winner, int k, bool isFl,
                       Clock::time_point start) {
  FitResult r = reports;
  r.bestCandidate = k;
  r.flMeshWon = isFl;
  takeState(winner, isFl, r);
  r.angleResidual = winner.angleResidual;
  r.flConverged = winner.flConverged;
  r.seconds = secondsSince(start);
  return r;
}

FitResult fitEdges(const Patch& P, const FitOptions& options, const ProgressCallback& callback,
                   const ClosestPointQuery* target);
void keepPrincipalStrain(const Patch& P, const FitOptions& options, const ProgressCallback& callback,
                         const ClosestPointQuery* target, FitResult& r);
void polishWithinPrincipal(const Patch& P, const ClosestPointQuery& onP, const ConstrainedFitOptions& co,
                           const Progress& progress, FitResult& r);

}  // namespace

std::string strainLimitRange() {
  return "a fraction between 0.0001 and 0.5, e.g. 0.05 for 5 %";
}

double parseStrainLimit(const std::string& text) {
  std::string number = text;
  while (!number.empty() && std::isspace(static_cast<unsigned char>(number.back()))) number.pop_back();
  const bool percent = !number.empty() && number.back() == '%';
  if (percent) number.pop_back();
  double value = 0;
  std::size_t used = 0;
  try {
    value = std::stod(number, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  while (used < number.size() && std::isspace(static_cast<unsigned char>(number[used]))) ++used;
  if (used == 0 || used != number.size() || !std::isfinite(value))
    throw std::invalid_argument("'" + text + "' is not a strain limit: give " + strainLimitRange() +
                                ", or a percentage such as 5%");
  if (percent) value /= 100;
  if (value >= kMinStrainLimit && value <= kMaxStrainLimit) return value;
  std::string message = "'" + text + "' is out of range: the strain limit is " + strainLimitRange();
  if (!percent && value > kMaxStrainLimit && value <= 100 * kMaxStrainLimit)
    message += " (for " + number + " % write " + number + "%)";
  throw std::invalid_argument(message);
}

namespace {

// FitOptions::woven: the local/global fit within the woven band on P's own mesh, else the fit
// within the largest isotropic limit inside the woven ones (which keeps them by construction),
// turned upright; either result is checked against every limit.
FitResult fitWithinWoven(const Patch& P, const FitOptions& options, const ProgressCallback& callback,
                         const ClosestPointQuery* target) {
  options.woven.validate();
  if (options.method == "fl") throw std::invalid_argument("method fl has no strain limit: woven limits need another method");
  if (runsMultiscale(P.numFaces(), options))
    throw FitError("woven limits need every triangle's strain, which the coarse-to-fine method for patches of more "
                   "than " + std::to_string(options.multiscaleAboveFaces) + " faces (this one: " +
                   std::to_string(P.numFaces()) + ") does not keep yet: simplify the patch below that, or fit it "
                   "with one limit (--max-strain)");
  FitResult tried;
  if (options.method == "auto") {
    tried = fitWovenOwnMesh(P, options, callback, target);
    if (tried.ownMeshTry == "reached") return requireFinite(std::move(tried));
  }
  FitOptions isotropic = options;
  isotropic.woven = WovenLimits{};
  isotropic.maxStrain = std::min(options.maxStrain, options.woven.isotropicEquivalent());
  isotropic.strainMeasure = "triangle";  // woven limits are kept per triangle, whatever was asked
  FitResult r = fit(P, isotropic, callback, target);
  if (options.woven.up.norm() > 0) r.U = orientUpright(r.U, r.V, r.F, options.woven.up);
  {
    // The isotropic result keeps the woven limits with room to spare: the constrained fitting
    // within the woven band takes it closer to P.
    std::unique_ptr<ClosestPointQuery> own;
    polishWithinWoven(P, queryOn(P, target, own), options, Progress(callback), r);
  }
  if (!keepsWovenLimits(r.V, r.U, r.F, options.woven, options.maxStrain, 1e-9)) {
    std::ostringstream s;
    s << "the fit within " << 100 * isotropic.maxStrain << " % in every direction does not keep the woven limits "
      << "(please report this)";
    throw FitError(s.str());
  }
  r.strainMeasure = "woven";
  r.ownMeshTry = tried.ownMeshTry;
  r.stages.insert(r.stages.begin(), tried.stages.begin(), tried.stages.end());
  r.seconds += tried.seconds;
  return r;
}

}  // namespace

FitResult fit(const Patch& P, const FitOptions& options, const ProgressCallback& callback,
              const ClosestPointQuery* target) {
  if (!(options.maxStrain >= kMinStrainLimit && options.maxStrain <= kMaxStrainLimit)) {
    std::ostringstream s;
    s << "the strain limit " << options.maxStrain << " is out of range: it must be " << strainLimitRange();
    throw std::invalid_argument(s.str());
  }
  if (options.strainMeasure != "triangle" && options.strainMeasure != "edge")
    throw std::invalid_argument("unknown strain measure '" + options.strainMeasure + "' (use 'triangle' or 'edge')");
  checkSeamEdges(P, options);
  if (!options.seamEdges.empty() && !keepsSeams(P.numFaces(), options))
    throw std::invalid_argument("seams are kept by method direct or auto below the coarse-to-fine size, with "
                                "the triangle measure and one strain limit (not woven limits) for now");
  if (options.woven.enabled()) return fitWithinWoven(P, options, callback, target);
  FitOptions edges = options;
  edges.strainMeasure = "edge";
  const bool multiscale = runsMultiscale(P.numFaces(), options);
  FitResult tried;
  if (options.method == "auto" && options.strainMeasure == "triangle" && !multiscale) {
    try {
      tried = fitOwnMesh(P, options, callback, target);
    } catch (const Cancelled&) {
      throw;
    } catch (const std::exception&) {
      tried = FitResult{};  // the try is an extra: a patch it cannot handle goes to method direct
      tried.ownMeshTry = "not reached";
    }
    if (tried.ownMeshTry == "reached") return requireSeams(requireFinite(std::move(tried)), options);
  }
  FitResult r = fitEdges(P, edges, callback, target);
  r.strainMeasure = "edge";
  if (options.method != "fl" && options.strainMeasure == "triangle" && !multiscale) {
    keepPrincipalStrain(P, options, callback, target, r);
    r.strainMeasure = "triangle";
  }
  r.ownMeshTry = tried.ownMeshTry;
  r.stages.insert(r.stages.begin(), tried.stages.begin(), tried.stages.end());
  r.seconds += tried.seconds;
  return requireSeams(requireFinite(std::move(r)), options);
}

namespace {

// The paper's pipeline: every edge within the limit.
FitResult fitEdges(const Patch& P, const FitOptions& options, const ProgressCallback& callback,
                   const ClosestPointQuery* target) {
  if (runsMultiscale(P.numFaces(), options)) return requireFinite(fitMultiscale(P, options, callback, target));
  if (options.method == "auto") {
    FitOptions direct = options;
    direct.method = "direct";
    return fitEdges(P, direct, callback, target);
  }
  if (options.method != "fl" && options.method != "direct")
    throw std::invalid_argument("unknown method '" + options.method +
                                "' (use 'fl', 'direct', 'multiscale' or 'auto')");
  if (options.perturbations < 0) throw std::invalid_argument("the number of perturbations must be >= 0");

  // The user's callback is serialised (candidates report from several threads), and once it
  // asks to stop every candidate stops at its next report.
  std::mutex mutex;
  std::atomic<bool> stop{false};
  const auto serialised = [&](const ProgressInfo& info) {
    if (stop) return false;
    if (!callback) return true;
    std::lock_guard<std::mutex> lock(mutex);
    if (!callback(info)) stop = true;
    return !stop.load();
  };
  const Progress progress(serialised);

  const auto start = Clock::now();
  std::unique_ptr<ClosestPointQuery> ownQuery;
  const ClosestPointQuery& onP = queryOn(P, target, ownQuery);
  const bool direct = options.method == "direct";
  const bool perturb = direct && options.perturbations > 0 && !P.topology.interiorVertices.empty();
  const int count = perturb ? options.perturbations + 1 : 1;
  std::unique_ptr<ShapePerturbation> perturbation;
  if (perturb) perturbation = std::make_unique<ShapePerturbation>(P, options.perturb);

  int threads = runThreads(options);
  // The candidates run in parallel, each serial but for its closest-point passes, which take
  // its share of the threads: all of them where it runs alone.
  ThreadShare share(threads);
  FitOptions candidateOptions = options;
  candidateOptions.fit.share = &share;
  std::vector<Candidate> results(count);
  std::vector<std::exception_ptr> errors(count);
  // The best result among the candidates marked in `done`: each one's fitted result within the
  // limit, and its FL mesh where that is a valid result (ties: the fitted one, then the lowest
  // index).
  struct Choice {
    int k = -1;
    bool isFl = false;
    double error = 0;
  };
  auto choose = [&](const std::vector<char>& done) {
    Choice best;
    auto consider = [&](int k, double error, bool isFl) {
      if (best.k < 0 || error < best.error) best = {k, isFl, error};
    };
    for (int k = 0; k < count; ++k) {
      if (!done[k] || errors[k]) continue;
      const Candidate& c = results[k];
      if (!c.fitFailed && c.overLimit.empty()) consider(k, c.stages.back().error, false);
      if (c.hasFl) consider(k, c.stages[c.flStages - 1].error, true);
    }
    return best;
  };
  // Tightening ahead: the winner's constrained fitting runs after every candidate, so the first
  // worker left without a candidate runs it on the best one finished so far (where
  // tightenAheadIf accepts it), on a core that would wait otherwise; where that one wins, the
  // result is the same, bitwise. Where the last candidate to finish wins instead, the run ahead
  // is cancelled at its next progress report.
  const FitOptions* aheadOptions = options.tightenAhead ? options.tightenAhead : &options;
  if (!direct || aheadOptions->constrainedFit.stages <= 0) aheadOptions = nullptr;
  std::mutex doneMutex;  // guards done, picked
  std::vector<char> done(count, 0);
  Choice picked;  // the candidate tightened ahead
  std::atomic<bool> aheadTaken{false}, aheadCancelled{false};
  const Progress aheadProgress(
      [&](const ProgressInfo& info) { return !aheadCancelled && serialised(info); });
  Choice aheadChoice;  // set where the run ahead completed
  FitResult ahead;     // its V, U and stages
  // Under doneMutex: whether every candidate is done and c is not the winner.
  auto beaten = [&](const Choice& c) {
    if (std::count(done.begin(), done.end(), 1) < count) return false;
    const Choice winner = choose(done);
    return winner.k != c.k || winner.isFl != c.isFl;
  };
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int k = next++; k < count && !stop; k = next++) {
      try {
        const ThreadShare::Job job(share);
        const MatrixX3d startV = perturbation ? perturbation->copy(k) : P.V;
        results[k] =
            runCandidate(P, onP, startV, candidateOptions, progress.forCandidate(k, count));
      } catch (...) {
        errors[k] = std::current_exception();
      }
      const std::lock_guard<std::mutex> lock(doneMutex);
      done[k] = 1;
      if (picked.k >= 0 && beaten(picked)) aheadCancelled = true;
    }
    if (!aheadOptions || stop || aheadTaken.exchange(true)) return;
    Choice c;
    {
      const std::lock_guard<std::mutex> lock(doneMutex);
      c = choose(done);
    }
    if (c.k < 0) return;
    FitResult s;
    takeState(results[c.k], c.isFl, s);
    if (options.tightenAheadIf && !options.tightenAheadIf(s)) return;
    {
      const std::lock_guard<std::mutex> lock(doneMutex);
      if (beaten(c)) return;
      picked = c;
    }
    try {
      const ThreadShare::Job job(share);
      tightenFit(P, onP, *aheadOptions, aheadProgress, s);
    } catch (...) {
      return;  // cancelled, or run again after the candidates (where it throws to the caller)
    }
    aheadChoice = c;
    ahead = std::move(s);
  };
  threads = std::max(1, std::min(threads, count));
  if (threads == 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
  }
  if (stop) throw Cancelled();

  // Pick the result with the smallest E (choose, above) and report every candidate.
  FitResult r;
  r.F = P.F;
  r.candidates.resize(count);
  const Choice winner = choose(std::vector<char>(count, 1));
  const int best = winner.k;
  for (int k = 0; k < count; ++k) {
    CandidateReport& cr = r.candidates[k];
    cr.index = k;
    if (errors[k]) {
      cr.failure = failureOf(errors[k]);
      continue;
    }
    const Candidate& c = results[k];
    if (c.hasFl) cr.flError = c.stages[c.flStages - 1].error;
    if (c.fitFailed) {
      cr.failure = failureOf(c.fitFailed);
    } else {
      cr.error = c.stages.back().error;
      cr.maxStrain = c.stages.back().maxStrain;
      cr.failure = c.overLimit;
      cr.ok = c.overLimit.empty();
    }
  }
  if (best < 0) {
    std::string why = r.candidates[0].failure;
    if (count > 1) why += " (all " + std::to_string(count) + " candidates failed)";
    // Only the limit missed: the valid candidate with the smallest max strain is offered.
    int closest = -1;
    for (int k = 0; k < count; ++k) {
      if (errors[k] || results[k].fitFailed || results[k].overLimit.empty()) continue;
      const CandidateReport& c = r.candidates[k];
      if (closest < 0 || c.maxStrain < r.candidates[closest].maxStrain ||
          (c.maxStrain == r.candidates[closest].maxStrain && c.error < r.candidates[closest].error))
        closest = k;
    }
    if (closest < 0) throw FitError(why);
    throw FitError(why, std::make_shared<const FitResult>(
                            requireFinite(winnerResult(r, results[closest], closest, false, start))));
  }
  FitResult result = winnerResult(r, results[best], best, winner.isFl, start);
  const bool aheadWon = aheadChoice.k == best && aheadChoice.isFl == winner.isFl;
  if (options.tightenAhead && aheadWon) {
    auto tightened = std::make_shared<FitResult>(result);
    tightened->V = std::move(ahead.V);
    tightened->U = std::move(ahead.U);
    tightened->stages = std::move(ahead.stages);
    result.tightened = std::move(tightened);
  } else if (direct && !options.tightenAhead) {
    if (aheadWon) {
      result.V = std::move(ahead.V);
      result.U = std::move(ahead.U);
      result.stages = std::move(ahead.stages);
    } else {
      tightenFit(P, onP, options, progress, result);
    }
  }
  result.seconds = secondsSince(start);
  return requireFinite(std::move(result));
}

// The triangle measure's last steps on the result r of the edge pipeline's method direct
// (FitOptions::strainMeasure): where a triangle is past the band of the constrained fitting, r
// is projected onto it (principal_strain.h); where the projection cannot reach it, the FL mesh
// (zero strain in every triangle) is the start instead. From there the constrained fitting with
// the principal barrier moves M toward P within the limit. Throws FitError (with the valid pair
// closest to the limit) where no start is within the limit.
void keepPrincipalStrain(const Patch& P, const FitOptions& options, const ProgressCallback& callback,
                         const ClosestPointQuery* target, FitResult& r) {
  const auto start = Clock::now();
  const Progress progress(callback);
  const int threads = runThreads(options);
  std::unique_ptr<ClosestPointQuery> own;
  const ClosestPointQuery& onP = queryOn(P, target, own);
  const ConstrainedFitOptions co = principalFitOptions(options, threads);
  const double band = (1 - co.margin) * options.maxStrain;
  MatrixX3d V = r.V;
  MatrixX2d U = r.U;
  if (!(maxPrincipalStrain(V, U, P.F) < band) || !seamsWithinBand(V, U, options)) {
    const PrincipalStrainResult p =
        projectPrincipalStrain(V, U, P.F, P.topology.isBoundaryVertex, projectionOptions(options), progress);
    if (p.converged && checkPattern(p.U, P.F).valid()) {
      V = p.V;
      U = p.U;
    } else {
      FitOptions fl = options;
      fl.method = "fl";
      fl.strainMeasure = "edge";
      try {
        const FitResult flat = fitEdges(P, fl, callback, target);
        V = flat.V;
        U = flat.U;
      } catch (const FitError&) {
        V = p.V;  // no FL mesh either: the projection's state is the closest to the limit
        U = p.U;
      }
    }
    r.stages.push_back(measure("principal_strain", p.iterations, secondsSince(start), P, onP, V, U, threads));
    r.stages.back().maxStrain = maxPrincipalStrain(V, U, P.F);
    if (!(r.stages.back().maxStrain < band) || !seamsWithinBand(V, U, options)) {
      std::ostringstream s;
      s << "could not bring every triangle within the strain limit of " << 100 * options.maxStrain
        << " % in every direction (best " << 100 * r.stages.back().maxStrain
        << " %). Allow a larger strain, or cut the patch into smaller panels.";
      FitResult best = r;
      best.V = V;
      best.U = U;
      best.strainMeasure = "triangle";
      throw FitError(s.str(), std::make_shared<const FitResult>(std::move(best)));
    }
  }
  r.V = V;
  r.U = U;
  polishWithinPrincipal(P, onP, co, progress, r);
  r.seconds += secondsSince(start);
}

// The constrained fitting with the principal barrier (co.principal) of r, a pair strictly within
// its band, kept where it keeps every promise; adds its stage to r.stages.
void polishWithinPrincipal(const Patch& P, const ClosestPointQuery& onP, const ConstrainedFitOptions& co,
                           const Progress& progress, FitResult& r) {
  if (co.stages <= 0) return;
  const auto t0 = Clock::now();
  const ConstrainedFitResult c = fitWithinStrain(P, onP, r.V, r.U, co, progress.forCandidate(0, 1));
  if (checkPattern(c.U, P.F).valid() && c.maxPrincipalStrain <= co.maxStrain) {
    r.V = c.V;
    r.U = c.U;
  }
  r.stages.push_back(measure("constrained_fit_principal", c.iterations, secondsSince(t0), P, onP, r.V, r.U, co.threads));
  r.stages.back().maxStrain = maxPrincipalStrain(r.V, r.U, P.F);
}

}  // namespace

void tightenFit(const Patch& P, const ClosestPointQuery& onP, const FitOptions& options, const Progress& progress,
                FitResult& r) {
  ConstrainedFitOptions o = options.constrainedFit;
  o.maxStrain = options.maxStrain;
  o.threads = runThreads(options);
  // It needs a start strictly inside its limit (a relaxation margin set below its own leaves none).
  if (o.stages <= 0 || !(r.stages.back().maxStrain < (1 - o.margin) * o.maxStrain)) return;
  const auto t0 = Clock::now();
  const ConstrainedFitResult c = fitWithinStrain(P, onP, r.V, r.U, o, progress.forCandidate(0, 1));
  const StageReport s =
      measure("constrained_fit", c.iterations, secondsSince(t0), P, onP, c.V, c.U, o.threads);
  if (!(s.error < r.stages.back().error && s.maxStrain <= options.maxStrain &&
        checkPattern(c.U, P.F).valid()))
    return;
  r.stages.push_back(s);
  r.V = c.V;
  r.U = c.U;
}

namespace {

// The try on P's own mesh from the pattern U0 of P (M = P): the strain-limited local/global fit,
// the projection where a few triangles are left past the limit, and where every triangle is then
// strictly within the constrained fitting's band with a valid pattern, that fitting. Appends its
// stages to r and leaves its last state in r.V, r.U; returns whether it reached the limit.
bool fitOwnMeshFrom(const Patch& P, const ClosestPointQuery& onP, const MatrixX2d& U0, const FitOptions& options,
                    const Progress& progress, FitResult& r) {
  const int threads = runThreads(options);
  StrainLimitOptions so = options.strainLimit;
  so.maxStrain = options.maxStrain;
  so.threads = threads;
  auto t0 = Clock::now();
  const StrainLimitResult sl = fitStrainLimited(P, onP, P.V, U0, so, progress);
  r.stages.push_back(measure("strain_limit", sl.iterations, secondsSince(t0), P, onP, sl.V, sl.U, threads));
  r.stages.back().maxStrain = sl.maxStrain;
  const double band = (1 - options.constrainedFit.margin) * options.maxStrain;
  const bool valid = checkPattern(sl.U, P.F).valid();
  bool reached = sl.maxStrain < band && valid && seamsWithinBand(sl.V, sl.U, options);
  r.V = sl.V;
  r.U = sl.U;
  const double areaOver =
      areaFractionOver(trianglePrincipalStrains(sl.V, sl.U, P.F), patternAreas(sl.U, P.F), options.maxStrain);
  if (!reached && valid && options.ownMeshProjectIterations > 0 && areaOver <= options.ownMeshProjectAreaOver) {
    // A few triangles past the limit: the projection's Newton steps finish what the
    // local/global iteration converges to slowly.
    PrincipalStrainOptions po = projectionOptions(options);
    po.maxIterations = options.ownMeshProjectIterations;
    t0 = Clock::now();
    const PrincipalStrainResult p = projectPrincipalStrain(sl.V, sl.U, P.F, P.topology.isBoundaryVertex, po, progress);
    r.stages.push_back(measure("principal_strain", p.iterations, secondsSince(t0), P, onP, p.V, p.U, threads));
    r.stages.back().maxStrain = p.maxStrain;
    reached = p.converged && p.maxStrain < band && checkPattern(p.U, P.F).valid();
    r.V = p.V;
    r.U = p.U;
  }
  if (reached) polishWithinPrincipal(P, onP, principalFitOptions(options, threads), progress, r);
  return reached;
}

}  // namespace

FitResult fitOwnMesh(const Patch& P, const FitOptions& options, const ProgressCallback& callback,
                     const ClosestPointQuery* target) {
  const auto start = Clock::now();
  const Progress progress(callback);
  std::unique_ptr<ClosestPointQuery> own;
  const ClosestPointQuery& onP = queryOn(P, target, own);
  bool reached = false;
  FitResult r;
  r.F = P.F;
  r.strainMeasure = "triangle";
  auto t0 = Clock::now();
  const LayoutResult layout = layoutPattern(P.V, P.F, options.layout, progress);
  r.stages.push_back(measured("layout", layout.iterations, secondsSince(t0), P, 0, P.V, layout.U));
  r.stages.back().maxStrain = maxPrincipalStrain(P.V, layout.U, P.F);
  if (layout.flippedTriangles == 0) reached = fitOwnMeshFrom(P, onP, layout.U, options, progress, r);
  if (!reached) {
    // P's layout turns triangles over, or its local/global fit does (or lets the pattern
    // overlap itself): the FL mesh's layout, a valid pattern of P's faces (isometric to the FL
    // mesh, which is near P), is the second start.
    FitOptions fl = options;
    fl.method = "fl";
    fl.strainMeasure = "edge";
    try {
      const FitResult flat = fitEdges(P, fl, callback, &onP);
      r.stages.insert(r.stages.end(), flat.stages.begin(), flat.stages.end());
      if (checkPattern(flat.U, P.F).valid()) reached = fitOwnMeshFrom(P, onP, flat.U, options, progress, r);
    } catch (const FitError&) {
      // No valid FL mesh: method direct has no FL start either, and fit() goes on to it.
    }
  }
  r.ownMeshTry = reached ? "reached" : "not reached";
  r.seconds = secondsSince(start);
  return r;
}

bool runsMultiscale(int numFaces, const FitOptions& options) {
  return options.method == "multiscale" || (options.method == "auto" && numFaces > options.multiscaleAboveFaces);
}

bool keepsSeams(int numFaces, const FitOptions& options) {
  return !options.woven.enabled() && !runsMultiscale(numFaces, options) && options.method != "fl" &&
         options.strainMeasure == "triangle";
}

int runThreads(const FitOptions& options) {
  return options.threads > 0 ? options.threads
                             : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

}  // namespace flatfit
