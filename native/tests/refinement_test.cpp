// refineLevel (refinement.h) with its optional steps on: remeshing in D and V-spring inflation
// keep the level's promises (strain limit over all edges, boundary vertices fixed where they
// were, D valid) on a curved patch fitted toward a dense copy of itself.
#include "flatfit/refinement.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <vector>

#include "flatfit/closest_point.h"
#include "flatfit/metrics.h"
#include "test_meshes.h"

using namespace flatfit;

namespace {

// Coarse (M, D): a saddle-like bend of grid(n, n) in M, the grid in D scaled so that the
// strains are small; P: the same surface sampled densely.
double height(double x, double y) {
  return 0.3 * (x - 0.5) * (x - 0.5) - 0.3 * (y - 0.5) * (y - 0.5);
}

PatternMesh coarse(int n) {
  const test::TriMesh g = test::grid(n, n);
  PatternMesh m;
  m.F = g.F;
  m.U = 1.005 * g.V.leftCols(2);  // strains between -0.5 % (flat) and +0.6 % (steepest)
  m.V = g.V;
  for (int v = 0; v < m.V.rows(); ++v) m.V(v, 2) = 0.5 * height(g.V(v, 0), g.V(v, 1));
  m.fixed = buildTopology(static_cast<int>(m.V.rows()), m.F).isBoundaryVertex;
  return m;
}

void expectLevelPromises(const PatternMesh& before, const PatternMesh& m,
                         const RefinementLevelResult& r, double limit) {
  EXPECT_TRUE(r.converged);
  EXPECT_LE(patternMeshMaxStrain(m), limit);
  EXPECT_TRUE(checkPatch(m.V, m.F).ok());
  EXPECT_TRUE(checkPattern(m.U, m.F).valid());
  // The boundary is the coarse boundary: the same vertices (boundary edges are not split
  // without P), fixed, at the same places in M and D (remeshing may renumber them).
  const Topology t0 = buildTopology(static_cast<int>(before.V.rows()), before.F);
  const Topology t = buildTopology(static_cast<int>(m.V.rows()), m.F);
  std::set<std::vector<double>> expected, found;
  for (int v : t0.boundaryLoop)
    expected.insert(
        {before.V(v, 0), before.V(v, 1), before.V(v, 2), before.U(v, 0), before.U(v, 1)});
  for (int v : t.boundaryLoop) {
    EXPECT_TRUE(m.fixed[v]);
    found.insert({m.V(v, 0), m.V(v, 1), m.V(v, 2), m.U(v, 0), m.U(v, 1)});
  }
  EXPECT_EQ(t.boundaryLoop.size(), t0.boundaryLoop.size());
  EXPECT_EQ(found, expected);
}

}  // namespace

TEST(Refinement, RemeshingAndInflationKeepTheLevelPromises) {
  const test::TriMesh dense = test::grid(48, 48);
  MatrixX3d PV = dense.V;
  for (int v = 0; v < PV.rows(); ++v) PV(v, 2) = height(PV(v, 0), PV(v, 1));
  const ClosestPointQuery onP(PV, dense.F);
  for (double limit : {0.01, 0.05}) {
    PatternMesh m = coarse(6);
    const PatternMesh before = m;
    RefinementOptions o;
    o.relax.maxStrain = limit;
    o.threads = 1;
    o.remeshLevels = 1;
    o.inflationLevels = 1;
    const RefinementLevelResult r = refineLevel(m, onP, 1, o);
    EXPECT_GT(r.remesh.smoothed, 0);
    EXPECT_GT(r.inflation.iterations, 0);
    expectLevelPromises(before, m, r, limit);
  }
}

TEST(Refinement, OptionsOffBeyondTheirLevels) {
  const test::TriMesh dense = test::grid(32, 32);
  const ClosestPointQuery onP(dense.V, dense.F);
  PatternMesh m = coarse(4);
  RefinementOptions o;
  o.remeshLevels = 1;
  o.inflationLevels = 1;
  const RefinementLevelResult r = refineLevel(m, onP, 2, o);
  EXPECT_EQ(r.remesh.smoothed + r.remesh.splits + r.remesh.collapses + r.remesh.flips, 0);
  EXPECT_EQ(r.inflation.iterations, 0);
}

// roundsKept counts the fit rounds the safeguard did not undo whole; with no rounds a level
// only splits and relaxes, and reports none kept.
TEST(Refinement, RoundsKeptAreCountedAndNoRoundsOnlySplitAndRelax) {
  const test::TriMesh dense = test::grid(48, 48);
  MatrixX3d PV = dense.V;
  for (int v = 0; v < PV.rows(); ++v) PV(v, 2) = height(PV(v, 0), PV(v, 1));
  const ClosestPointQuery onP(PV, dense.F);
  RefinementOptions o;
  o.relax.maxStrain = 0.05;
  o.threads = 1;
  PatternMesh fitted = coarse(6);
  const PatternMesh before = fitted;
  const RefinementLevelResult r = refineLevel(fitted, onP, 1, o);
  EXPECT_EQ(r.roundsKept, o.rounds);  // 5 % leaves the fit room on this gentle saddle
  expectLevelPromises(before, fitted, r, 0.05);

  o.rounds = 0;
  PatternMesh split = coarse(6);
  const RefinementLevelResult s = refineLevel(split, onP, 1, o);
  EXPECT_EQ(s.roundsKept, 0);
  expectLevelPromises(before, split, s, 0.05);
  PatternMesh expected = splitPatternMesh(coarse(6));
  relaxSprings(expected, o.relax);
  EXPECT_EQ(split.V, expected.V);
  EXPECT_EQ(split.U, expected.U);
  EXPECT_EQ(split.F, expected.F);
}
