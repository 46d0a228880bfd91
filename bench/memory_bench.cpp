// Memory benchmark (ISSUE 9, item 6): peak resident memory per input face of each stage.
// Every measurement runs in a forked child, so each figure is that stage's own peak
// (getrusage(RUSAGE_SELF).ru_maxrss at the end minus the child's resident size when it
// started), not the running maximum of the whole benchmark. Prints a table; asserts nothing.
//   build/memory_bench            # samples + the 1M-face patch
//   build/memory_bench --quick    # samples only
//   build/memory_bench --million  # also the multiscale fit of the 1M-face patch (minutes)
// Target (ISSUE 9): <= 4 KB per input face on the multiscale path, so 1M faces fit in 4 GB.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>

#include "bench_samples.h"
#include "flatfit/closest_point.h"
#include "flatfit/mesh.h"
#include "flatfit/mesh_io.h"
#include "flatfit/pipeline.h"

using namespace flatfit;

namespace {

long peakKb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;  // KiB on Linux
}

long currentKb() {
  long pages = 0, resident = 0;
  if (FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
    std::fclose(f);
  }
  return resident * (sysconf(_SC_PAGESIZE) / 1024);
}

// Runs `work` in a child; prints the child's peak above its start, per face of `faces`.
void measure(const char* what, long faces, const std::function<std::string()>& work) {
  int fd[2];
  if (pipe(fd) != 0) return;
  const pid_t pid = fork();
  if (pid == 0) {
    close(fd[0]);
    const long base = currentKb();
    const auto t0 = std::chrono::steady_clock::now();
    std::string note;
    try {
      note = work();
    } catch (const std::exception& e) {
      note = std::string("threw: ") + e.what();
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    char line[512];
    const long peak = peakKb() - base;
    std::snprintf(line, sizeof line, "%-46s %9ld faces %9.1f MB peak %7.2f KB/face %7.2f s  %s\n", what, faces,
                  peak / 1024.0, double(peak) / faces, s, note.substr(0, 120).c_str());
    if (write(fd[1], line, std::strlen(line)) < 0) _exit(1);
    _exit(0);
  }
  close(fd[1]);
  char buf[1024];
  const ssize_t n = read(fd[0], buf, sizeof buf - 1);
  close(fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (n > 0) {
    buf[n] = 0;
    std::fputs(buf, stdout);
  } else {
    std::printf("%-46s %9ld faces: the child died (status %d)\n", what, faces, status);
  }
  std::fflush(stdout);
}

struct Grid {
  MatrixX3d V;
  MatrixX3i F;
};

Grid wavyGrid(int nx, int ny) {
  Grid g;
  g.V.resize((nx + 1) * (ny + 1), 3);
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i)
      g.V.row(j * (nx + 1) + i) << double(i) / nx, double(j) / ny, 0.05 * std::sin(3.0 * i / nx);
  g.F.resize(2 * nx * ny, 3);
  for (int j = 0, f = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
      g.F.row(f++) << a, b, d;
      g.F.row(f++) << a, d, c;
    }
  return g;
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::string(argv[1]) == "--quick";
  std::printf("peak resident memory per input face (each line: its own forked process)\n");

  const char* samples[] = {"garment_tshirt_front_diffavatar.obj", "cap_hemisphere_bff.obj",
                           "body_back_garmentcode.obj"};
  for (const char* name : samples) {
    const std::string path = benchSamplesDir() + "/" + name;
    MeshData d;
    try {
      d = readMesh(path);
    } catch (const std::exception& e) {
      std::printf("%s: %s\n", name, e.what());
      continue;
    }
    const long faces = d.F.rows();
    measure((std::string("direct fit 5 %, N*=10: ") + name).c_str(), faces, [&] {
      const Patch P = makePatch(d.V, d.F);
      FitOptions o;
      o.method = "direct";
      o.threads = 2;
      try {
        const FitResult r = fit(P, o);
        char s[96];
        std::snprintf(s, sizeof s, "max strain %.3g %%, E/diag %.3g", 100 * r.stages.back().maxStrain,
                      r.stages.back().error);
        return std::string(s);
      } catch (const FitError& e) {
        return std::string("FitError: ") + e.what();
      }
    });
  }
  if (quick) return 0;

  const Grid g = wavyGrid(708, 707);  // 1,001,112 faces
  const long faces = g.F.rows();
  const std::string path = "/tmp/flatfit_memory_bench_1m.obj";
  writeResultObj(path, g.V, MatrixX2d(), g.F);
  measure("1M faces: read OBJ (readMesh)", faces, [&] {
    const MeshData d = readMesh(path);
    return std::to_string(d.F.rows()) + " faces read";
  });
  // The input matrices already exist in the child (copied on write from the parent), so these
  // figures are what validation / the query add on top of P itself.
  measure("1M faces: checkPatch + makePatch", faces, [&] {
    const Patch P = makePatch(g.V, g.F);
    return std::to_string(P.topology.numEdges()) + " edges";
  });
  measure("1M faces: makePatch + closest-point query", faces, [&] {
    const Patch P = makePatch(g.V, g.F);
    const ClosestPointQuery onP(P.V, P.F);
    return std::string("built");
  });
  std::remove(path.c_str());
  // The multiscale path (paper Sec. 3) on the dense samples and, with --million, on the
  // 1M-face patch itself (minutes).
  auto multiscale = [&](const char* what, const MatrixX3d& V, const MatrixX3i& F) {
    measure(what, F.rows(), [&] {
      const Patch P = makePatch(V, F);
      FitOptions o;
      o.method = "multiscale";
      o.threads = 2;
      try {
        const FitResult r = fit(P, o);
        char s[128];
        std::snprintf(s, sizeof s, "%d faces out, max strain %.3g %%, E/diag %.3g", int(r.F.rows()),
                      100 * r.stages.back().maxStrain, r.stages.back().error);
        return std::string(s);
      } catch (const FitError& e) {
        return std::string("FitError: ") + e.what();
      }
    });
  };
  for (const char* name : {"dense_dev_half_cylinder_cgal_x64.obj", "dense_garment_shirt_front_gf_loop2.obj"}) {
    try {
      const MeshData d = readMesh(benchSamplesDir() + "/" + name);
      multiscale((std::string("multiscale fit 5 %: ") + name).c_str(), d.V, d.F);
    } catch (const std::exception& e) {
      std::printf("%s: %s\n", name, e.what());
    }
  }
  const Grid g250 = wavyGrid(354, 354);  // 250k faces
  multiscale("multiscale fit 5 %: wavy grid 250k", g250.V, g250.F);
  if (argc > 1 && std::string(argv[1]) == "--million") multiscale("multiscale fit 5 %: wavy grid 1M", g.V, g.F);
  return 0;
}
