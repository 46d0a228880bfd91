// Method auto's first try on P's own mesh (strain_limiting.h, then the constrained fitting), on
// every disk sample of the benchmark collection below 20k faces, at 1, 5 and 10 %; then the same
// try on three samples moved by rotations and scalings (0.001 to 1000).
//
//   strain_limit_bench             # the collection ($FLATFIT_BENCH_SAMPLES or the team's folder)
//   strain_limit_bench NAME.obj    # chosen samples (file names in the collection, or paths)
//
// Per sample and limit: faces, whether the try (fitOwnMesh) reached the limit, whether the
// principal-strain projection ran, its seconds, and, recomputed from its state with the metric
// definitions: the max principal strain, E / diagonal and E over the FL mesh's. Where the try does not reach the limit, method
// auto runs method direct (not timed here; docs/algorithm.md has its figures).
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "bench_samples.h"
#include "flatfit/closest_point.h"
#include "flatfit/mesh_io.h"
#include "flatfit/metrics.h"
#include "flatfit/pipeline.h"

using namespace flatfit;

namespace {

double seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

struct Try {
  bool reached = false;
  double seconds = 0, maxPrincipal = 0, error = 0;
  bool projected = false;  // the principal-strain projection ran
};

Try tryOnOwnMesh(const Patch& P, double limit) {
  const auto t0 = std::chrono::steady_clock::now();
  FitOptions o;
  o.maxStrain = limit;
  const FitResult r = fitOwnMesh(P, o);
  Try t;
  t.seconds = seconds(t0);
  t.reached = r.ownMeshTry == "reached";
  for (const StageReport& st : r.stages) t.projected = t.projected || st.name == "principal_strain";
  if (r.V.rows() == 0) return t;  // the layout flipped a triangle: no state to measure
  const Metrics m = evaluateResult(P, ClosestPointQuery(P.V, P.F), r.V, r.U, P.F);
  t.maxPrincipal = m.maxPrincipalStrain;
  t.error = m.shape.meanOverDiagonal;
  return t;
}

double flError(const Patch& P) {
  FitOptions fl;
  fl.method = "fl";
  try {
    const FitResult r = fit(P, fl);
    return evaluateResult(P, ClosestPointQuery(P.V, P.F), r.V, r.U, r.F).shape.meanOverDiagonal;
  } catch (const std::exception&) {
    return -1;
  }
}

Patch moved(const Patch& P, double angle, double scale) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(angle, Eigen::Vector3d(0.3, 0.2, 1).normalized()).toRotationMatrix();
  MatrixX3d V = P.V * R.transpose() * scale;
  V.rowwise() += Eigen::RowVector3d(3.1, -2, 0.5) * scale;
  return makePatch(V, P.F);
}

}  // namespace

int main(int argc, char** argv) {
  if (!benchSamplesPresent("strain_limit_bench")) return 0;
  const std::string dir = benchSamplesDir();
  std::vector<std::string> paths;
  for (int i = 1; i < argc; ++i)
    paths.push_back(std::filesystem::exists(argv[i]) ? argv[i] : dir + "/" + argv[i]);
  if (paths.empty()) {
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
      const std::string name = e.path().filename().string();
      if (e.path().extension() == ".obj" && name.rfind("closed_", 0) != 0 && name.rfind("dense_", 0) != 0)
        paths.push_back(e.path().string());
    }
    std::sort(paths.begin(), paths.end());
  }
  std::printf("%-40s %6s %5s  %7s %5s %7s %9s %9s %7s\n", "sample", "faces", "limit", "reached", "proj", "s",
              "max_prin", "E/diag", "E/E_FL");
  std::vector<Patch> framed;
  for (const std::string& path : paths) {
    const std::string name = std::filesystem::path(path).filename().string();
    const std::optional<Patch> loaded = loadBenchPatch(path);
    if (!loaded) continue;
    const Patch& P = *loaded;
    if (P.numFaces() > 20000) continue;  // method auto's multiscale sizes
    const double fl = flError(P);
    for (double limit : {0.01, 0.05, 0.10}) {
      const Try t = tryOnOwnMesh(P, limit);
      std::printf("%-40s %6d %4.0f%%  %7s %5s %7.2f %8.3f%% %9.2e %7.3f\n", name.c_str(), P.numFaces(), 100 * limit,
                  t.reached ? "yes" : "no", t.projected ? "yes" : "", t.seconds, 100 * t.maxPrincipal, t.error,
                  fl > 0 ? t.error / fl : 0.0);
    }
    if (name == "animal_spot_side.obj" || name == "garment_tshirt_back_diffavatar.obj" ||
        name == "saddle_waist_garmentcode.obj")
      framed.push_back(P);
  }
  std::printf("\nframe: E/diag at 5 %% of the moved patch over the unmoved one's (reached: all)\n");
  for (const Patch& P : framed) {
    const Try base = tryOnOwnMesh(P, 0.05);
    std::printf("%6d faces:", P.numFaces());
    bool all = base.reached;
    for (const auto& [angle, scale] :
         {std::pair{0.0, 1e-3}, std::pair{0.0, 1e3}, std::pair{0.7, 1.0}, std::pair{2.1, 1.0}, std::pair{1.3, 7.3},
          std::pair{0.4, 0.02}}) {
      const Try t = tryOnOwnMesh(moved(P, angle, scale), 0.05);
      all = all && t.reached;
      std::printf("  %.2f", base.error > 0 ? t.error / base.error : 1.0);
    }
    std::printf("  (%s)\n", all ? "all reached" : "not all reached");
  }
  return 0;
}
