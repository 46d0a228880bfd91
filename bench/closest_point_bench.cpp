// Closest-point benchmark: build time and queries per second, 1 thread vs all hardware threads.
// Usage: closest_point_bench [mesh.obj] [queries]
// Default mesh: the dense shirt front (114k faces); ~200k queries = vertices displaced by random
// offsets up to 1 % of the bounding-box diagonal (cycling through the vertices).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <random>
#include <string>
#include <thread>

#include "bench_samples.h"
#include "flatfit/closest_point.h"
#include "flatfit/mesh_io.h"

using flatfit::ClosestPointQuery;
using flatfit::MatrixX3d;
using Clock = std::chrono::steady_clock;

static double seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

int main(int argc, char** argv) {
  if (argc <= 1 && !benchSamplesPresent("closest_point_bench", {"dense_garment_shirt_front_gf_loop2.obj"})) return 0;
  const std::string path = argc > 1 ? argv[1] : benchSamplesDir() + "/dense_garment_shirt_front_gf_loop2.obj";
  const int count = argc > 2 ? std::stoi(argv[2]) : 200000;
  const flatfit::MeshData mesh = flatfit::readMesh(path);
  std::printf("mesh %s: %d vertices, %d faces\n", path.c_str(), int(mesh.V.rows()),
              int(mesh.F.rows()));

  // Build (best of 3, each a fresh device + BVH).
  double build = 1e30;
  for (int rep = 0; rep < 3; ++rep) {
    const auto t0 = Clock::now();
    ClosestPointQuery q(mesh.V, mesh.F);
    build = std::min(build, seconds(t0, Clock::now()));
  }
  const ClosestPointQuery q(mesh.V, mesh.F);
  const double diag = q.diagonal();
  std::printf("build (device + BVH + normals): %.1f ms\n", 1e3 * build);

  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  MatrixX3d P(count, 3);
  for (int i = 0; i < count; ++i) {
    Eigen::Vector3d d;
    do d = Eigen::Vector3d(u(rng), u(rng), u(rng));
    while (d.squaredNorm() > 1);
    P.row(i) = mesh.V.row(i % mesh.V.rows()) + 0.01 * diag * d.transpose();
  }

  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  // Wall time is what a caller waits; process CPU time shows how much work a query costs even
  // when other jobs share the cores (then wall-clock speed-ups understate the scaling).
  auto run = [&](int threads) {
    double best = 1e30, bestCpu = 1e30, sum = 0;
    for (int rep = 0; rep < 3; ++rep) {
      const auto t0 = Clock::now();
      const std::clock_t c0 = std::clock();
      const auto r = q.queryAll(P, threads);
      const double wall = seconds(t0, Clock::now());
      const double cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
      if (wall < best) best = wall, bestCpu = cpu;
      sum += r[rep].distance;  // keep the result alive
    }
    std::printf(
        "  %2d thread(s): %.3f s wall for %d queries = %.0f queries/s; CPU %.3f s ="
        " %.2f us per query (check %.3g)\n",
        threads, best, count, count / best, bestCpu, 1e6 * bestCpu / count, sum);
    return count / best;
  };
  std::printf("queries (best of 3):\n");
  const double q1 = run(1);
  const double qn = run(int(hw));
  std::printf("speed-up with %u hardware threads: %.2fx\n", hw, qn / q1);

  // Hinted: each point's previous closest face, the point having moved by up to 1e-4 of the
  // diagonal since (the fits query the same vertices again after small moves).
  MatrixX3d moved = P;
  for (int i = 0; i < count; ++i) moved.row(i) += 1e-4 * diag * Eigen::RowVector3d(u(rng), u(rng), u(rng));
  const auto hints = q.queryAll(P, 1);
  double hinted = 1e30;
  for (int rep = 0; rep < 3; ++rep) {
    const std::clock_t c0 = std::clock();
    const auto r = q.queryAll(moved, 1, hints);
    hinted = std::min(hinted, double(std::clock() - c0) / CLOCKS_PER_SEC);
  }
  double plain = 1e30;
  for (int rep = 0; rep < 3; ++rep) {
    const std::clock_t c0 = std::clock();
    const auto r = q.queryAll(moved, 1);
    plain = std::min(plain, double(std::clock() - c0) / CLOCKS_PER_SEC);
  }
  std::printf("after moves of 1e-4 diagonal, 1 thread: %.2f us per query hinted, %.2f us without\n",
              1e6 * hinted / count, 1e6 * plain / count);

  // Mean distance as a sanity figure (should be ~0.5 % of the diagonal or less).
  const auto r = q.queryAll(P);
  double mean = 0;
  for (const auto& c : r) mean += c.distance;
  std::printf("mean distance / diagonal: %.3g\n", mean / count / diag);
  return 0;
}
