#include "flatfit/pipeline.h"

#include <chrono>
#include <mutex>
#include <sstream>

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
  const Eigen::VectorXd A = mixedVoronoiAreas(V, P.F);
  const auto cp = onP.queryAll(V, 1);
  double weighted = 0;
  for (int i = 0; i < V.rows(); ++i) weighted += A[i] * cp[i].distance;
  s.error = weighted / A.sum() / P.diagonal();
  const Eigen::VectorXd strain = edgeStrains(V, U, P.topology.edges);
  s.maxStrain = strain.maxCoeff();
  s.meanStrain = strain.mean();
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

}  // namespace

FitResult fit(const Patch& P, const FitOptions& options, const ProgressCallback& callback) {
  if (options.method != "fl" && options.method != "direct")
    throw std::invalid_argument("unknown method '" + options.method + "' (use 'fl' or 'direct')");
  if (!(options.maxStrain > 0 && options.maxStrain < 1))
    throw std::invalid_argument("the strain limit must be between 0 and 1 (e.g. 0.05 for 5 %)");

  // The user's callback may be called from several threads: serialise it.
  std::mutex mutex;
  const Progress progress(callback ? ProgressCallback([&](const ProgressInfo& info) {
    std::lock_guard<std::mutex> lock(mutex);
    return callback(info);
  })
                                   : ProgressCallback());

  const auto start = Clock::now();
  const ClosestPointQuery onP(P.V, P.F);
  FitResult r;
  r.F = P.F;

  auto t0 = Clock::now();
  const FlMeshResult fl = makeFlattenable(P, options.flMesh, progress);
  r.angleResidual = fl.maxAngleResidual;
  r.flConverged = fl.converged;
  const double flSeconds = secondsSince(t0);

  t0 = Clock::now();
  const LayoutResult layout = layoutPattern(fl.V, P.F, options.layout, progress);
  const double layoutSeconds = secondsSince(t0);
  r.stages.push_back(measure("fl_mesh", fl.iterations, flSeconds, P, onP, fl.V, layout.U));
  r.stages.push_back(measure("layout", layout.iterations, layoutSeconds, P, onP, fl.V, layout.U));
  // The FL layout is the final pattern of method "fl" only; "direct" uses D0 for its edge lengths
  // and re-lays the pattern during relaxation, so only its final pattern is checked.
  if (options.method == "fl") requireValidPattern(layout.U, P.F, "the FL-mesh layout");
  r.V = fl.V;
  r.U = layout.U;

  if (options.method == "direct") {
    t0 = Clock::now();
    const IsometricFitResult fitted = fitIsometric(P, onP, fl.V, layout.U, options.fit, progress);
    r.stages.push_back(measure("fit", fitted.steps, secondsSince(t0), P, onP, fitted.V, layout.U));

    t0 = Clock::now();
    PairRelaxOptions relaxOptions = options.relax;
    relaxOptions.maxStrain = options.maxStrain;
    const PairRelaxResult relaxed = relaxPair(fitted.V, layout.U, P.F, P.V, P.topology.isBoundaryVertex,
                                              relaxOptions, progress);
    r.stages.push_back(measure("relax", relaxed.iterations3d + relaxed.iterations2d, secondsSince(t0),
                               P, onP, relaxed.V, relaxed.U));
    requireValidPattern(relaxed.U, P.F, "relaxation");
    if (!relaxed.converged) {
      std::ostringstream s;
      s << "could not reach the strain limit of " << 100 * options.maxStrain << " % (best "
        << 100 * relaxed.maxStrain << " %). Allow a larger strain, or cut the patch into smaller panels.";
      throw FitError(s.str());
    }
    r.V = relaxed.V;
    r.U = relaxed.U;
  } else if (!fl.converged) {
    throw FitError("FL-mesh processing did not converge (angle residual " +
                   std::to_string(fl.maxAngleResidual) + " rad): " + fl.message);
  }
  progress.report("done", 1.0);
  r.seconds = secondsSince(start);
  return r;
}

}  // namespace flatfit
