// FL-mesh processing and planar layout timings on sample patches.
//
//   fl_mesh_bench                 # the default set (2k..9k faces; body_face_bff only by name)
//   fl_mesh_bench all             # every disk sample in the samples folder
//   fl_mesh_bench NAME.obj ...    # chosen samples (file names in the samples folder, or paths)
//
// Per sample: faces, FL iterations, final max angle residual (rad), converged, max displacement /
// bounding-box diagonal, FL seconds, then the layout of the FL result: ARAP iterations, max
// strain, flipped triangles, whether the pattern overlaps itself, seconds; then the FL result's
// smallest face area relative to P and the number of faces turned by > 90 degrees against P
// (folds of M; allowed, the pattern must be valid).
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "bench_samples.h"
#include "flatfit/fl_mesh.h"
#include "flatfit/layout.h"
#include "flatfit/mesh_io.h"
#include "flatfit/metrics.h"

using namespace flatfit;

namespace {

double seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

void run(const std::string& path) {
  const std::string name = std::filesystem::path(path).filename().string();
  const std::optional<Patch> loaded = loadBenchPatch(path);
  if (!loaded) return;
  const Patch& P = *loaded;
  auto t0 = std::chrono::steady_clock::now();
  const FlMeshResult fl = makeFlattenable(P);
  const double flSeconds = seconds(t0);
  double bitwise = 0;  // boundary check
  for (int v = 0; v < P.numVertices(); ++v)
    if (P.topology.isBoundaryVertex[v] && (fl.V.row(v).array() != P.V.row(v).array()).any())
      ++bitwise;
  t0 = std::chrono::steady_clock::now();
  const LayoutResult lay = layoutPattern(fl.V, P.F);
  const double laySeconds = seconds(t0);
  // Face shapes of the FL result against P: smallest area ratio, faces turned by > 90 degrees.
  double minAreaRatio = std::numeric_limits<double>::infinity();
  int turned = 0;
  for (int f = 0; f < P.numFaces(); ++f) {
    auto cross = [&](const MatrixX3d& X) {
      const Eigen::Vector3d a = X.row(P.F(f, 0)), b = X.row(P.F(f, 1)), c = X.row(P.F(f, 2));
      return Eigen::Vector3d((b - a).cross(c - a));
    };
    const Eigen::Vector3d cp = cross(P.V), cx = cross(fl.V);
    minAreaRatio = std::min(minAreaRatio, cx.norm() / cp.norm());
    if (cp.dot(cx) <= 0) ++turned;
  }
  const PatternValidity valid = checkPattern(lay.U, P.F);
  std::printf(
      "%-40s F=%6d  FL: it=%3d res=%.2e %s disp/diag=%.2e t=%.3fs | layout: it=%3d "
      "maxStrain=%.2e flips=%d overlap=%d t=%.3fs | minArea/P=%.3f turned=%d%s %s\n",
      name.c_str(), P.numFaces(), fl.iterations, fl.maxAngleResidual,
      fl.converged ? "conv" : "NOT ", fl.maxDisplacement / P.diagonal(), flSeconds, lay.iterations,
      lay.maxStrain, lay.flippedTriangles, static_cast<int>(valid.overlaps), laySeconds,
      minAreaRatio, turned, bitwise ? " BOUNDARY MOVED" : "", fl.message.c_str());
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  if (!benchSamplesPresent("fl_mesh_bench")) return 0;
  const std::string dir = benchSamplesDir();
  std::vector<std::string> paths;
  if (argc > 1 && std::string(argv[1]) == "all") {
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      const std::string n = entry.path().filename().string();
      if (entry.path().extension() == ".obj" && n.rfind("closed_", 0) != 0 &&
          (n.rfind("dense_", 0) != 0 || (argc > 2 && std::string(argv[2]) == "dense")))
        paths.push_back(entry.path().string());
    }
    std::sort(paths.begin(), paths.end());
  } else if (argc > 1) {
    for (int i = 1; i < argc; ++i)
      paths.push_back(std::filesystem::exists(argv[i]) ? argv[i] : dir + "/" + argv[i]);
  } else {
    for (const char* n :
         {"garment_tshirt_front_diffavatar.obj", "cap_paraboloid_cgal.obj",
          "shoe_boot_toecap_bootie.obj", "body_back_garmentcode.obj", "cap_kitten_head_back.obj"})
      paths.push_back(dir + "/" + n);
  }
  for (const std::string& p : paths) run(p);
  return 0;
}
