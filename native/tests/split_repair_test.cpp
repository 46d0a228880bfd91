// repairSplitStrain (split_repair.h): where an edge's strain cannot be fixed by moving M (both
// ends fixed), it moves D; M's fixed vertices keep their places, D keeps its orientations.
#include "flatfit/split_repair.h"

#include <gtest/gtest.h>

#include "flatfit/closest_point.h"
#include "flatfit/metrics.h"
#include "flatfit/refinement.h"
#include "test_meshes.h"

using namespace flatfit;

namespace {

// A flat 6 x 6 grid in M and D, boundary fixed, with boundary vertex 3 (the middle of the
// bottom side) moved along that side in D: its two boundary edges, rigid in M, strained by
// about +-1.5 %, above a 1 % limit.
PatternMesh strainedAtTheBoundary() {
  const test::TriMesh g = test::grid(6, 6);
  PatternMesh m;
  m.F = g.F;
  m.V = g.V;
  m.U = g.V.leftCols(2);
  m.fixed = buildTopology(static_cast<int>(m.V.rows()), m.F).isBoundaryVertex;
  m.U(3, 0) += 0.015 / 6;
  return m;
}

double signedArea(const MatrixX2d& U, const MatrixX3i& F, int f) {
  const Eigen::Vector2d a = U.row(F(f, 1)) - U.row(F(f, 0)), b = U.row(F(f, 2)) - U.row(F(f, 0));
  return a.x() * b.y() - a.y() * b.x();
}

}  // namespace

TEST(SplitRepair, MovesThePatternWhereTheMeshCannotMove) {
  PatternMesh m = strainedAtTheBoundary();
  const PatternMesh before = m;
  ASSERT_GT(patternMeshMaxStrain(m), 0.014);
  SplitRepairOptions o;
  o.target = 0.0097;
  o.goal = 0.009;
  const SplitRepairResult r = repairSplitStrain(m, o);
  EXPECT_GT(r.regions, 0);
  EXPECT_GT(r.maxBefore, 0.014);
  EXPECT_LE(r.maxAfter, o.target);
  EXPECT_LE(patternMeshMaxStrain(m), o.target);
  for (int v = 0; v < m.V.rows(); ++v)
    if (m.fixed[v]) EXPECT_EQ(m.V.row(v), before.V.row(v)) << "fixed vertex " << v << " moved in M";
  for (int f = 0; f < m.F.rows(); ++f) EXPECT_GT(signedArea(m.U, m.F, f), 0) << "face " << f;
  EXPECT_TRUE(checkPattern(m.U, m.F).valid());
}

TEST(SplitRepair, LeavesAPairWithinTheTargetAlone) {
  PatternMesh m = strainedAtTheBoundary();
  m.U(3, 0) = 0.5;  // back on the grid: no strain at all
  const PatternMesh before = m;
  const SplitRepairResult r = repairSplitStrain(m);
  EXPECT_EQ(r.regions, 0);
  EXPECT_EQ(m.V, before.V);
  EXPECT_EQ(m.U, before.U);
}

// In a level, the repair runs where the split's relaxation cannot get back within the limit;
// without it (sweeps = 0) this level fails.
TEST(SplitRepair, RefinementLevelKeepsTheLimitWhereOnlyThePatternCanMove) {
  const test::TriMesh dense = test::grid(24, 24);
  const ClosestPointQuery onP(dense.V, dense.F);
  for (int sweeps : {0, 4}) {
    PatternMesh m = strainedAtTheBoundary();
    RefinementOptions o;
    o.relax.maxStrain = 0.01;
    o.threads = 1;
    o.repair.sweeps = sweeps;
    const RefinementLevelResult r = refineLevel(m, onP, 1, o);
    if (sweeps == 0) {
      EXPECT_FALSE(r.converged);
      continue;
    }
    EXPECT_TRUE(r.converged);
    EXPECT_GT(r.repair.regions, 0);
    EXPECT_LE(patternMeshMaxStrain(m), 0.01);
    EXPECT_TRUE(checkPattern(m.U, m.F).valid());
  }
}
