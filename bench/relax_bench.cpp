// Timing of relaxPair (paper Section 2.3) at 1 %, 5 % and 10 % max strain on
//  - the skirt panel: garment_skirt_panel_3d_gf.obj (M = P) with its flat pattern
//    dev_skirt_panel_flat_gf.obj (same connectivity, rescaled to the same total edge length);
//  - the same pair split 1-to-4 at edge midpoints in 3D and 2D (3.1k vertices, 5.9k faces).
//    (body_back_garmentcode.obj with U from a planar projection was tried and dropped: the
//    projection folds the curved back, flipping triangles and giving 3300 % strain, which
//    is not a start this stage ever gets.)
// Prints iterations, seconds, final max / mean strain. Run from any folder.
#include <chrono>
#include <cstdio>
#include <string>

#include "bench_samples.h"
#include "flatfit/mesh.h"
#include "flatfit/mesh_io.h"
#include "flatfit/relax.h"

using namespace flatfit;

namespace {

void rescaleToEdgeLength(const MatrixX3d& V, MatrixX2d& U, const MatrixX2i& E) {
  double l3 = 0, l2 = 0;
  for (int e = 0; e < E.rows(); ++e) {
    l3 += (V.row(E(e, 0)) - V.row(E(e, 1))).norm();
    l2 += (U.row(E(e, 0)) - U.row(E(e, 1))).norm();
  }
  U *= l3 / l2;
}

void run(const char* name, const MatrixX3d& V, const MatrixX2d& U, const MatrixX3i& F,
         const Topology& topo) {
  for (double s : {0.01, 0.05, 0.10}) {
    PairRelaxOptions o;
    o.maxStrain = s;
    const auto t0 = std::chrono::steady_clock::now();
    const PairRelaxResult r = relaxPair(V, U, F, V, topo.isBoundaryVertex, o);
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf(
        "%-28s V=%5d F=%5d limit %4.1f %%: %3d iterations %7.3f s  max strain %.4f %%"
        " (from %.2f %%) mean %.4f %%  %s%s\n",
        name, static_cast<int>(V.rows()), static_cast<int>(F.rows()), 100 * s, r.iterations, sec,
        100 * r.maxStrain, 100 * r.initialMaxStrain, 100 * r.meanStrain,
        r.converged ? "converged" : "NOT converged: ", r.converged ? "" : r.stopReason.c_str());
  }
}

}  // namespace

int main() {
  if (!benchSamplesPresent("relax_bench", {"garment_skirt_panel_3d_gf.obj", "dev_skirt_panel_flat_gf.obj"})) return 0;
  const std::string dir = benchSamplesDir();
  {
    const MeshData m3 = readMesh(dir + "/garment_skirt_panel_3d_gf.obj");
    const MeshData m2 = readMesh(dir + "/dev_skirt_panel_flat_gf.obj");
    const Topology topo = buildTopology(static_cast<int>(m3.V.rows()), m3.F);
    MatrixX2d U = m2.V.leftCols<2>();
    rescaleToEdgeLength(m3.V, U, topo.edges);
    run("skirt (flat pattern)", m3.V, U, m3.F, topo);
  }
  {  // the same pair, each triangle split 1-to-4 at edge midpoints in 3D and in 2D
    const MeshData m3 = readMesh(dir + "/garment_skirt_panel_3d_gf.obj");
    const MeshData m2 = readMesh(dir + "/dev_skirt_panel_flat_gf.obj");
    const Topology topo = buildTopology(static_cast<int>(m3.V.rows()), m3.F);
    const int nv = static_cast<int>(m3.V.rows()), ne = topo.numEdges();
    MatrixX3d V(nv + ne, 3);
    MatrixX2d U(nv + ne, 2);
    V.topRows(nv) = m3.V;
    U.topRows(nv) = m2.V.leftCols<2>();
    for (int e = 0; e < ne; ++e) {
      V.row(nv + e) = 0.5 * (m3.V.row(topo.edges(e, 0)) + m3.V.row(topo.edges(e, 1)));
      U.row(nv + e) = 0.5 * (m2.V.row(topo.edges(e, 0)).leftCols<2>() +
                             m2.V.row(topo.edges(e, 1)).leftCols<2>());
    }
    MatrixX3i F(4 * m3.F.rows(), 3);
    for (int f = 0; f < m3.F.rows(); ++f) {
      // faceEdges(f, k) is the edge opposite corner k.
      const int a = m3.F(f, 0), b = m3.F(f, 1), c = m3.F(f, 2);
      const int ab = nv + topo.faceEdges(f, 2), bc = nv + topo.faceEdges(f, 0),
                ca = nv + topo.faceEdges(f, 1);
      F.row(4 * f) << a, ab, ca;
      F.row(4 * f + 1) << ab, b, bc;
      F.row(4 * f + 2) << ca, bc, c;
      F.row(4 * f + 3) << ab, bc, ca;
    }
    const Topology fine = buildTopology(nv + ne, F);
    rescaleToEdgeLength(V, U, fine.edges);
    run("skirt 1-to-4 (same pair)", V, U, F, fine);
  }
  return 0;
}
