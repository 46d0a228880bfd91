// Metrics benchmark: strain, pattern validity (flips + overlap) and the full evaluation of a
// result on a 500k-face sheet. Prints seconds; asserts nothing.
#include <chrono>
#include <cstdio>

#include "flatfit/closest_point.h"
#include "flatfit/metrics.h"

using namespace flatfit;

namespace {
double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

int main() {
  const int n = 500;  // n x n cells, 2 n^2 = 500k triangles
  MatrixX3d V((n + 1) * (n + 1), 3);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) V.row(j * (n + 1) + i) << double(i) / n, double(j) / n, 0.1 * std::sin(3.0 * i / n);
  MatrixX3i F(2 * n * n, 3);
  for (int j = 0, f = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      F.row(f++) << a, b, d;
      F.row(f++) << a, d, c;
    }
  const MatrixX2d U = V.leftCols<2>();
  double t = now();
  const Eigen::VectorXd s = edgeStrains(V, U, uniqueEdges(F));
  std::printf("%d faces: edge strains %.3f s (max %.4f)\n", int(F.rows()), now() - t, s.maxCoeff());
  t = now();
  const PatternValidity v = checkPattern(U, F);
  std::printf("  pattern validity (flips + overlap) %.3f s: flipped %d, overlaps %d\n", now() - t, v.flipped,
              int(v.overlaps));
  t = now();
  const Patch P = makePatch(V, F);
  const ClosestPointQuery onP(P.V, P.F);
  const Metrics m = evaluateResult(P, onP, V, U, F);
  std::printf("  validation + closest points + all metrics %.3f s (E/diag %.2g)\n", now() - t,
              m.shape.meanOverDiagonal);
}
