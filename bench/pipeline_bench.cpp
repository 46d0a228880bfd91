// Pipeline benchmark: time of each stage of a direct fit (N* = 0) on ~1k- and ~3k-face patches,
// and the end-to-end time of a direct fit with N* = 10 perturbations on a ~1k-face patch with 1
// and with 2 threads (the speed-up). Prints figures; asserts nothing.
//   pipeline_bench [SAMPLE.obj ...]
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "bench_samples.h"
#include "flatfit/mesh_io.h"
#include "flatfit/pipeline.h"

using namespace flatfit;

namespace {

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void stages(const std::string& path, double limit) {
  const MeshData d = readMesh(path);
  const Patch P = makePatch(d.V, d.F);
  FitOptions o;
  o.maxStrain = limit;
  o.perturbations = 0;
  try {
    const FitResult r = fit(P, o);
    std::printf("%s (%d faces), limit %.0f %%, N* = 0: total %.3f s\n", path.c_str(), P.numFaces(),
                100 * limit, r.seconds);
    for (const auto& s : r.stages)
      std::printf("  %-8s %5d it  %7.3f s  E/diag %.5f  max strain %.4f  mean %.4f\n", s.name.c_str(),
                  s.iterations, s.seconds, s.error, s.maxStrain, s.meanStrain);
  } catch (const std::exception& e) {
    std::printf("%s: failed: %s\n", path.c_str(), e.what());
  }
}

double endToEnd(const Patch& P, int threads, FitResult* out) {
  FitOptions o;
  o.perturbations = 10;
  o.threads = threads;
  const double t0 = now();
  *out = fit(P, o);
  return now() - t0;
}

}  // namespace

int main(int argc, char** argv) {
  if (!benchSamplesPresent("pipeline_bench", {"garment_skirt_panel_3d_gf.obj"})) return 0;
  const std::string dir = benchSamplesDir();
  std::vector<std::string> samples;
  for (int i = 1; i < argc; ++i) samples.push_back(argv[i]);
  if (samples.empty())
    samples = {dir + "/garment_skirt_panel_3d_gf.obj", dir + "/body_torso_front_cgal_man.obj"};
  for (const auto& s : samples)
    for (double limit : {0.01, 0.05, 0.10}) stages(s, limit);

  const std::string small = dir + "/garment_skirt_panel_3d_gf.obj";
  const MeshData d = readMesh(small);
  const Patch P = makePatch(d.V, d.F);
  try {
    FitResult one, two;
    const double t1 = endToEnd(P, 1, &one);
    const double t2 = endToEnd(P, 2, &two);
    std::printf("\n%s (%d faces), direct, N* = 10, limit 5 %%:\n", small.c_str(), P.numFaces());
    std::printf("  1 thread  %.3f s   2 threads %.3f s   speed-up %.2fx   identical output: %s\n", t1, t2,
                t1 / t2, one.V == two.V && one.U == two.U ? "yes" : "NO");
    std::printf("  E/diag: candidate 0 %.5f, best (candidate %d) %.5f\n", one.candidates[0].error,
                one.bestCandidate, one.candidates[one.bestCandidate].error);
  } catch (const std::exception& e) {
    std::printf("%s: failed: %s\n", small.c_str(), e.what());
  }
}
