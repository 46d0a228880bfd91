// CVD coarsening (paper Sec. 3.1, after Valette, Chassery and Prost 2008): a centroidal Voronoi
// clustering of P's triangles, whose dual triangulation is the coarse patch P_s.
//
// Clusters are sets of P's faces. Each cluster c has the energy
//     free site (interior):  E_c = sum_f A_f |g_f - m_c|^2,  m_c the area-weighted centroid,
//     fixed site (boundary): E_c = sum_f A_f |g_f - b_c|^2,  b_c a vertex of the coarse boundary B,
// (A_f, g_f: area and centroid of face f), and the clustering minimises sum_c E_c by Valette's
// local scheme: for every edge between two faces of different clusters, moving either face to
// the other cluster is tested in O(1) from the clusters' running sums, and the best move is
// taken. After the first pass only faces next to a face that moved are re-tested (the local
// update). A move is refused when it could disconnect the cluster the face leaves.
// Boundary: every face touching a boundary vertex of P is locked to the boundary cluster of the
// nearest B vertex along the boundary (by arc length), so only B's vertices become sites on the
// boundary and the coarse boundary is exactly B, in order (the paper's "only boundary vertices
// are selected as sites in the regions containing boundary edges").
// Dual: every vertex of P where three or more clusters meet gives one coarse triangle (a fan
// for four or more), oriented as P. Coarse vertices: B's vertices at their exact positions on P,
// then one vertex per interior cluster at the point of P closest to its centroid.
// When the dual is not a valid disk (a cluster touching itself around a vertex, two clusters
// meeting twice, ...) the interior clusters named by the check are dissolved into their
// neighbours, a few passes are run again and the dual is rebuilt (at most maxRepairs times).
// Preconditions: P a valid patch, B (boundary_coarsening.h) with at least 3 vertices, P's
// faces touching its boundary must not reach across the patch (a neck one triangle wide).
// Cost: O(F) per pass, ~10-40 passes; O(F) memory.
#pragma once

#include <vector>

#include "flatfit/mesh.h"
#include "flatfit/progress.h"

namespace flatfit {

class ClosestPointQuery;

struct CvdOptions {
  int sites = 1000;               // total number of coarse vertices wanted (B's included)
  int maxPasses = 60;             // local-update passes at most
  double minMovedFraction = 2e-4;  // stop when a pass moves fewer faces than this fraction of F
  unsigned seed = 1;              // initial interior sites (deterministic)
  int maxRepairs = 30;            // dual repairs at most
  int repairPasses = 5;           // passes after each repair
};

struct CvdResult {
  Patch coarse;                 // P_s: valid disk, boundary loop = B's vertices in B's order
  std::vector<int> pVertex;     // #V(P_s): P's vertex for a boundary site, -1 for interior ones
  Eigen::VectorXi faceCluster;  // #F(P): cluster of each face of P
  int passes = 0;               // passes done (repairs included)
  long long moves = 0;          // faces moved
  int repairs = 0;              // dual repairs done
  int dissolved = 0;            // clusters dissolved by the repairs
  double initialEnergy = 0;     // sum_c E_c after the initial region growing
  double energy = 0;            // at the end
};

// `boundarySites`: B's vertices (indices into P.V) in P's boundary-loop order. `onP` is P's
// closest-point structure (interior coarse vertices are projected onto P). Throws
// std::runtime_error when no valid dual is found.
CvdResult coarsenCvd(const Patch& P, const ClosestPointQuery& onP, const std::vector<int>& boundarySites,
                     const CvdOptions& options = {}, const Progress& progress = {});

}  // namespace flatfit
