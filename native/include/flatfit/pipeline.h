// The one entry point: fit(P, options, progress) -> FitResult (ARCHITECTURE.md data flow).
//
// method "fl":     FL-mesh processing ([6], Eq. 1) -> M0, global layout -> D0. The baseline:
//                  fully flattenable (strain ~0) but far from P on curved patches.
// method "direct": FL mesh and layout as above, then isometric fitting (Sec. 2.1) toward P, then
//                  relaxation (Sec. 2.3) of the pair (M, D) to the strain limit with M's boundary
//                  vertices on P's. For patches up to a few thousand faces.
//
// Every result is checked before it is returned: the pattern must have no flipped or zero-area
// triangle and no overlap, and (method "direct") the max strain over all edges must be within
// the limit; otherwise FitError says what failed and nothing is returned. A cancelled run throws
// Cancelled. The caller's data is never modified.
#pragma once

#include <string>
#include <vector>

#include "flatfit/fl_mesh.h"
#include "flatfit/isometric_fit.h"
#include "flatfit/layout.h"
#include "flatfit/mesh.h"
#include "flatfit/progress.h"
#include "flatfit/relax.h"

namespace flatfit {

struct FitOptions {
  std::string method = "direct";  // "fl" or "direct"
  double maxStrain = 0.05;        // s: strain limit over all edges (0.05 = 5 %), method "direct"
  FlMeshOptions flMesh;           // FL-mesh processing
  LayoutOptions layout;           // planar layout of the FL mesh
  IsometricFitOptions fit;        // isometric fitting (fit.strainTolerance: the 10 % of Sec. 2.1)
  PairRelaxOptions relax;         // relaxation; its maxStrain is set from `maxStrain`
};

// What one stage did, measured on its output state (E over P's diagonal, strains against the
// pattern current at that stage).
struct StageReport {
  std::string name;       // "fl_mesh", "layout", "fit", "relax"
  int iterations = 0;     // the stage's own iteration count
  double seconds = 0;     // wall time
  double error = 0;       // E(M, P) / diagonal after the stage
  double maxStrain = 0;   // max edge strain after the stage
  double meanStrain = 0;  // mean edge strain after the stage
};

struct FitResult {
  MatrixX3d V;                      // M, #V by 3 (rows follow P.V)
  MatrixX2d U;                      // D, #V by 2, true scale
  MatrixX3i F;                      // P.F
  std::vector<StageReport> stages;  // in execution order
  double angleResidual = 0;         // final max |2 pi - theta| of the FL stage (rad)
  bool flConverged = false;         // FL stage met its tolerance
  double seconds = 0;               // total wall time
};

class FitError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

FitResult fit(const Patch& P, const FitOptions& options = {}, const ProgressCallback& progress = {});

}  // namespace flatfit
