// Multiscale benchmark (paper Sec. 3): method "multiscale" end to end on dense patches, as
// `flatfit fit` runs it (read, makePatch, fit, closest-point build, evaluateResult, OBJ write),
// each phase and each fit stage with its time and the process peak memory (getrusage
// ru_maxrss), evaluateResult also split into its parts, and the quality metrics recomputed from
// the result (metrics.h). Prints figures; asserts nothing.
//   multiscale_bench                       the two dense samples and 200k / 500k-face subdivisions
//   multiscale_bench FILE.obj [LIMIT ...]  one file (limits as fractions, default 0.01 0.05)
// Peak memory is per process: run one mesh per process for clean figures (the default list
// runs each case in a child process for that reason).
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "bench_samples.h"
#include "flatfit/closest_point.h"
#include "flatfit/mesh_io.h"
#include "flatfit/metrics.h"
#include "flatfit/multiscale.h"
#include "flatfit/pipeline.h"

using namespace flatfit;

namespace {

// Midpoint 1-to-4 subdivision of every triangle (boundary edges included).
void subdivide(MatrixX3d& V, MatrixX3i& F) {
  std::map<std::pair<int, int>, int> mid;
  std::vector<Eigen::RowVector3d> extra;
  const int nv = static_cast<int>(V.rows());
  auto at = [&](int a, int b) {
    const auto key = std::make_pair(std::min(a, b), std::max(a, b));
    auto it = mid.find(key);
    if (it != mid.end()) return it->second;
    const int id = nv + static_cast<int>(extra.size());
    extra.push_back(0.5 * (V.row(a) + V.row(b)));
    mid[key] = id;
    return id;
  };
  MatrixX3i G(4 * F.rows(), 3);
  for (int f = 0; f < F.rows(); ++f) {
    const int a = F(f, 0), b = F(f, 1), c = F(f, 2);
    const int ab = at(a, b), bc = at(b, c), ca = at(c, a);
    G.row(4 * f) << a, ab, ca;
    G.row(4 * f + 1) << ab, b, bc;
    G.row(4 * f + 2) << ca, bc, c;
    G.row(4 * f + 3) << ab, bc, ca;
  }
  V.conservativeResize(nv + static_cast<int>(extra.size()), 3);
  for (std::size_t i = 0; i < extra.size(); ++i) V.row(nv + static_cast<int>(i)) = extra[i];
  F = G;
}

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// One end-to-end phase: wall seconds and the process peak memory after it.
void phase(const char* name, Clock::time_point t0) {
  std::printf("  %-24s %7.3f s  peak %7.1f MiB\n", name, since(t0), peakMemoryMiB());
}

MeshData load(const std::string& path, int subdivisions) {
  const auto t0 = Clock::now();
  MeshData d = readMesh(path);
  phase("read", t0);
  for (int k = 0; k < subdivisions; ++k) subdivide(d.V, d.F);
  return d;
}

// What `flatfit fit --method multiscale -o OUT` does, phase by phase: makePatch (validation),
// fit, then the CLI's writeFit: closest-point build on P, evaluateResult (here split into its
// parts, each timed; the sum is what evaluateResult costs), writeResultObj.
void run(const std::string& name, const MeshData& d, double limit) {
  std::printf("\n%s: %d faces, limit %.0f %%\n", name.c_str(), static_cast<int>(d.F.rows()), 100 * limit);
  const auto all = Clock::now();
  auto t0 = Clock::now();
  const Patch P = makePatch(d.V, d.F);
  phase("makePatch", t0);
  FitOptions o;
  o.method = "multiscale";
  o.maxStrain = limit;
  try {
    t0 = Clock::now();
    const FitResult r = fit(P, o);
    const double fitSeconds = since(t0);
    double stageSum = 0;
    for (const auto& s : r.stages) {
      stageSum += s.seconds;
      std::printf("    %-20s %6d it %7.3f s  peak %7.1f MiB  E/diag %.5f  max strain %.4f  mean %.5f\n",
                  s.name.c_str(), s.iterations, s.seconds, s.peakMemoryMiB, s.error, s.maxStrain, s.meanStrain);
    }
    std::printf("  %-24s %7.3f s  peak %7.1f MiB  (stages %.3f s, FitResult::seconds %.3f s)\n", "fit", fitSeconds,
                peakMemoryMiB(), stageSum, r.seconds);
    // evaluateResult's parts, in its order.
    t0 = Clock::now();
    const ClosestPointQuery onP(P.V, P.F);
    phase("closest-point build", t0);
    const auto parts = Clock::now();
    t0 = Clock::now();
    const MeshCheck check = checkPatch(r.V, r.F);
    phase("  checkPatch(result)", t0);
    t0 = Clock::now();
    const Topology t = buildTopology(static_cast<int>(r.V.rows()), r.F);
    const Eigen::VectorXd strain = edgeStrains(r.V, r.U, t.edges);
    phase("  topology + strains", t0);
    t0 = Clock::now();
    const ShapeError shape = shapeError(r.V, r.F, P, onP);
    phase("  shapeError", t0);
    t0 = Clock::now();
    const double gap = boundaryGap(P, r.V, r.F);
    phase("  boundaryGap", t0);
    t0 = Clock::now();
    const PatternValidity valid = checkPattern(r.U, r.F);
    phase("  checkPattern", t0);
    const double partsSeconds = since(parts);
    t0 = Clock::now();
    const Metrics m = evaluateResult(P, onP, r.V, r.U, r.F);
    phase("evaluateResult (whole)", t0);
    t0 = Clock::now();
    const std::string out = "/tmp/multiscale_bench_" + std::to_string(getpid()) + ".obj";
    writeResultObj(out, r.V, r.U, r.F, "multiscale_bench");
    phase("writeResultObj", t0);
    std::remove(out.c_str());
    std::printf("  END TO END (as the CLI: makePatch .. write, parts not counted) %.2f s, peak %.1f MiB | result %d faces (%.2f of input), %d vertices, "
                "disk %s\n",
                since(all) - partsSeconds, peakMemoryMiB(), m.numFaces, static_cast<double>(m.numFaces) / P.numFaces(),
                m.numVertices, check.ok() ? "yes" : "NO");
    std::printf("  recomputed: max strain %.5f (limit %.3f) mean %.5f | E/diag %.6f  max M->P/diag %.5f  "
                "max P->M/diag %.5f | boundary gap/diag %.2e | pattern flipped %d degenerate %d overlap %s\n",
                strain.maxCoeff(), limit, m.meanStrain, shape.meanOverDiagonal, shape.maxMToP / P.diagonal(),
                shape.maxPToM / P.diagonal(), gap / P.diagonal(), valid.flipped, valid.degenerate,
                valid.overlaps ? "YES" : "no");
  } catch (const std::exception& e) {
    std::printf("  FAILED after %.2f s: %s\n", since(all), e.what());
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2) {
    std::string path = argv[1];
    int sub = 0;
    if (const char* s = std::getenv("SUBDIVIDE")) sub = std::atoi(s);
    std::vector<double> limits;
    for (int i = 2; i < argc; ++i) limits.push_back(std::atof(argv[i]));
    if (limits.empty()) limits = {0.01, 0.05};
    const MeshData d = load(path, sub);
    for (double l : limits) run(path + (sub ? " x" + std::to_string(sub) : ""), d, l);
    return 0;
  }
  if (!benchSamplesPresent("multiscale_bench")) return 0;
  const std::string dir = benchSamplesDir();
  struct Case { std::string file; int sub; };
  const std::vector<Case> cases = {{dir + "/dense_garment_shirt_front_gf_loop2.obj", 0},
                                   {dir + "/dense_dev_half_cylinder_cgal_x64.obj", 0},
                                   {dir + "/garment_dress_front_diffavatar.obj", 2},    // ~250k
                                   {dir + "/body_face_bff.obj", 2}};                    // ~546k
  for (const auto& c : cases)
    for (double limit : {0.01, 0.05}) {
      std::fflush(stdout);
      const pid_t pid = fork();
      if (pid == 0) {
        run(c.file + (c.sub ? " subdivided x" + std::to_string(c.sub) : ""), load(c.file, c.sub), limit);
        std::fflush(stdout);
        _exit(0);
      }
      int status = 0;
      waitpid(pid, &status, 0);
    }
}
