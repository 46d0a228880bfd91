#include "flatfit/pipeline.h"

#include <atomic>
#include <chrono>
#include <exception>
#include <mutex>
#include <sstream>
#include <thread>

#include "flatfit/closest_point.h"
#include "flatfit/metrics.h"

namespace flatfit {
namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Measures a stage's output state with the shared metric definitions.
StageReport measure(const char* name, int iterations, double seconds, const Patch& P,
                    const ClosestPointQuery& onP, const MatrixX3d& V, const MatrixX2d& U) {
  StageReport s;
  s.name = name;
  s.iterations = iterations;
  s.seconds = seconds;
  s.error = areaWeightedMeanDistance(V, P.F, onP.queryAll(V, 1)) / P.diagonal();
  const Eigen::VectorXd strain = edgeStrains(V, U, P.topology.edges);
  s.maxStrain = strain.maxCoeff();
  s.meanStrain = strain.mean();
  for (int b : P.topology.boundaryLoop) s.boundaryGap = std::max(s.boundaryGap, (V.row(b) - P.V.row(b)).norm());
  s.boundaryGap /= P.diagonal();
  return s;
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
};

Candidate runCandidate(const Patch& P, const ClosestPointQuery& onP, const MatrixX3d& start,
                       const FitOptions& options, const Progress& progress) {
  Candidate c;
  Patch Pk = P;  // same connectivity and boundary, the candidate's interior positions
  Pk.V = start;

  auto t0 = Clock::now();
  const FlMeshResult fl = makeFlattenable(Pk, options.flMesh, progress);
  c.angleResidual = fl.maxAngleResidual;
  c.flConverged = fl.converged;
  const double flSeconds = secondsSince(t0);

  t0 = Clock::now();
  const LayoutResult layout = layoutPattern(fl.V, P.F, options.layout, progress);
  const double layoutSeconds = secondsSince(t0);
  c.stages.push_back(measure("fl_mesh", fl.iterations, flSeconds, P, onP, fl.V, layout.U));
  c.stages.push_back(measure("layout", layout.iterations, layoutSeconds, P, onP, fl.V, layout.U));
  if (options.method == "fl") {
    if (!fl.converged)
      throw FitError("FL-mesh processing did not converge (angle residual " +
                     std::to_string(fl.maxAngleResidual) + " rad): " + fl.message);
    requireValidPattern(layout.U, P.F, "the FL-mesh layout");
    c.V = fl.V;
    c.U = layout.U;
    return c;
  }
  // Method "direct" uses D0 for its edge lengths and re-lays the pattern during relaxation, so
  // only its final pattern has to be a valid cutting pattern.
  t0 = Clock::now();
  const IsometricFitResult fitted = fitIsometric(P, onP, fl.V, layout.U, options.fit, progress);
  c.stages.push_back(measure("fit", fitted.steps, secondsSince(t0), P, onP, fitted.V, layout.U));

  t0 = Clock::now();
  PairRelaxOptions relaxOptions = options.relax;
  relaxOptions.maxStrain = options.maxStrain;
  const PairRelaxResult relaxed = relaxPair(fitted.V, layout.U, P.F, P.V, P.topology.isBoundaryVertex,
                                            relaxOptions, progress);
  c.stages.push_back(measure("relax", relaxed.iterations3d + relaxed.iterations2d, secondsSince(t0),
                             P, onP, relaxed.V, relaxed.U));
  requireValidPattern(relaxed.U, P.F, "relaxation");
  if (!relaxed.converged) {
    std::ostringstream s;
    s << "could not reach the strain limit of " << 100 * options.maxStrain << " % (best "
      << 100 * relaxed.maxStrain << " %). Allow a larger strain, or cut the patch into smaller panels.";
    throw FitError(s.str());
  }
  c.V = relaxed.V;
  c.U = relaxed.U;
  return c;
}

}  // namespace

FitResult fit(const Patch& P, const FitOptions& options, const ProgressCallback& callback) {
  if (options.method != "fl" && options.method != "direct")
    throw std::invalid_argument("unknown method '" + options.method + "' (use 'fl' or 'direct')");
  if (!(options.maxStrain > 0 && options.maxStrain < 1))
    throw std::invalid_argument("the strain limit must be between 0 and 1 (e.g. 0.05 for 5 %)");
  if (options.perturbations < 0) throw std::invalid_argument("the number of perturbations must be >= 0");

  // The user's callback is serialised (candidates report from several threads), and once it
  // asks to stop every candidate stops at its next report.
  std::mutex mutex;
  std::atomic<bool> stop{false};
  const Progress progress([&](const ProgressInfo& info) {
    if (stop) return false;
    if (!callback) return true;
    std::lock_guard<std::mutex> lock(mutex);
    if (!callback(info)) stop = true;
    return !stop.load();
  });

  const auto start = Clock::now();
  const ClosestPointQuery onP(P.V, P.F);
  const bool direct = options.method == "direct";
  const bool perturb = direct && options.perturbations > 0 && !P.topology.interiorVertices.empty();
  const int count = perturb ? options.perturbations + 1 : 1;
  std::unique_ptr<ShapePerturbation> perturbation;
  if (perturb) perturbation = std::make_unique<ShapePerturbation>(P, options.perturb);

  std::vector<Candidate> results(count);
  std::vector<std::exception_ptr> errors(count);
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int k = next++; k < count && !stop; k = next++) {
      try {
        const MatrixX3d startV = perturbation ? perturbation->copy(k) : P.V;
        results[k] = runCandidate(P, onP, startV, options, progress.forCandidate(k, count));
      } catch (...) {
        errors[k] = std::current_exception();
      }
    }
  };
  int threads = options.threads > 0 ? options.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::max(1, std::min(threads, count));
  if (threads == 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
  }
  if (stop) throw Cancelled();

  // Pick the candidate with the smallest E (ties: lowest index).
  FitResult r;
  r.F = P.F;
  r.candidates.resize(count);
  int best = -1;
  for (int k = 0; k < count; ++k) {
    CandidateReport& cr = r.candidates[k];
    cr.index = k;
    if (errors[k]) {
      try {
        std::rethrow_exception(errors[k]);
      } catch (const FitError& e) {
        cr.failure = e.what();
      }  // anything else (a bug, bad_alloc, ...) propagates to the caller
      continue;
    }
    cr.ok = true;
    cr.error = results[k].stages.back().error;
    cr.maxStrain = results[k].stages.back().maxStrain;
    if (best < 0 || cr.error < r.candidates[best].error) best = k;
  }
  if (best < 0) {
    std::string why = r.candidates[0].failure;
    if (count > 1) why += " (all " + std::to_string(count) + " candidates failed)";
    throw FitError(why);
  }
  Candidate& winner = results[best];
  r.bestCandidate = best;
  r.V = std::move(winner.V);
  r.U = std::move(winner.U);
  r.stages = std::move(winner.stages);
  r.angleResidual = winner.angleResidual;
  r.flConverged = winner.flConverged;
  r.seconds = secondsSince(start);
  return r;
}

}  // namespace flatfit
