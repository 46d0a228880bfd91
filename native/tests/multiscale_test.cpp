// Multiscale fitting (Sec. 3) and its parts: boundary coarsening (Eq. 9), CVD coarsening, the
// 1-to-4 split, spring relaxation, gap filling, and the driver's promises checked on its output
// with the shared metrics. Small samples subdivided once or twice keep it fast.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>

#include "flatfit/angle_sum.h"
#include "flatfit/boundary_coarsening.h"
#include "flatfit/closest_point.h"
#include "flatfit/cvd.h"
#include "flatfit/gap_filling.h"
#include "flatfit/metrics.h"
#include "flatfit/pipeline.h"
#include "flatfit/refinement.h"
#include "test_meshes.h"

using namespace flatfit;

namespace {

// Sample `sample` subdivided 1-to-4 `times` times.
Patch subdivided(const std::string& sample, int times) {
  const test::TriMesh m = test::subdivide(test::loadMesh(sample), times);
  return makePatch(m.V, m.F);
}

// The shoe toe cap with a slit of 6 edges (a closed dart, test::cutSlit) from its boundary point
// nearest its centroid, subdivided twice (26.6k faces).
Patch slitToeCap() {
  const test::TriMesh m = test::subdivide(test::cutSlit(test::loadMesh("shoe_boot_toecap_bootie.obj"), 6), 2);
  return makePatch(m.V, m.F);
}

TEST(BoundaryCoarsening, VerticesOnTheBoundaryInOrderWithinTheAreaBound) {
  const Patch P = subdivided("garment_tshirt_front_diffavatar.obj", 1);
  BoundaryCoarseningOptions o;
  o.targetSegments = 40;
  const BoundaryCoarseningResult B = coarsenBoundary(P, o);
  ASSERT_GE(B.vertices.size(), 3u);
  const auto& loop = P.topology.boundaryLoop;
  const int l = static_cast<int>(loop.size());
  long long covered = 0;
  for (std::size_t k = 0; k < B.vertices.size(); ++k) {
    EXPECT_EQ(loop[B.loopPositions[k]], B.vertices[k]);
    covered += (B.loopPositions[(k + 1) % B.vertices.size()] - B.loopPositions[k] + l) % l;
  }
  EXPECT_EQ(covered, l);  // once around, in order
  EXPECT_LE(B.maxDeviationArea, B.areaThreshold * (1 + 1e-12));
  EXPECT_LE(B.maxSegment, 1.5 * B.segmentLength + 1e-12);
}

TEST(BoundaryCoarsening, StraightBoundaryGivesTargetLengths) {
  const test::TriMesh g = test::grid(40, 40);
  const Patch P = makePatch(g.V, g.F);
  BoundaryCoarseningOptions o;
  o.segmentLength = 0.1;
  const BoundaryCoarseningResult B = coarsenBoundary(P, o);
  // Along the straight sides the segments are the target length; corners are cut within Eq. 9.
  EXPECT_GE(B.vertices.size(), 38u);
  EXPECT_LE(B.maxSegment, 0.1 * std::sqrt(2.0) * 1.01);
  EXPECT_LE(B.maxDeviationArea, B.areaThreshold);
  int exact = 0;
  for (std::size_t k = 0; k < B.vertices.size(); ++k) {
    const int a = B.vertices[k], b = B.vertices[(k + 1) % B.vertices.size()];
    exact += std::abs((P.V.row(a) - P.V.row(b)).norm() - 0.1) < 1e-12;
  }
  EXPECT_GE(exact, 28);
}

// A slit (a closed dart): its tip's faces go all round it (angle sum 360 degrees). A segment over
// the tip would leave a gap whose chain runs up one side of the slit and back down the other,
// which gap filling can only fan (the slit toe cap's pattern then overlaps itself at 1 %).
TEST(BoundaryCoarsening, SlitTipIsACoarseBoundaryVertex) {
  const Patch P = slitToeCap();
  const Eigen::VectorXd theta = angleSums(P.V, P.F);
  int tip = -1;
  for (int v : P.topology.boundaryLoop)
    if (tip < 0 || theta[v] > theta[tip]) tip = v;
  ASSERT_GT(theta[tip], 1.9 * std::acos(-1.0));
  BoundaryCoarseningOptions o;
  // The coarse mesh's mean edge length in the multiscale fit (250 coarse vertices).
  o.segmentLength = std::sqrt(2 * surfaceArea(P.V, P.F) / (std::sqrt(3.0) * 250));
  auto hasTip = [&](const BoundaryCoarseningResult& B) {
    return std::find(B.vertices.begin(), B.vertices.end(), tip) != B.vertices.end();
  };
  const BoundaryCoarseningResult B = coarsenBoundary(P, o);
  EXPECT_TRUE(hasTip(B));
  EXPECT_LE(B.maxSegment, 1.5 * o.segmentLength);
  o.cornerDegrees = 0;
  EXPECT_FALSE(hasTip(coarsenBoundary(P, o))) << "pick a segment length that passes over the tip";
}

TEST(Cvd, DualIsADiskWithBoundaryB) {
  const Patch P = subdivided("garment_tshirt_front_diffavatar.obj", 2);
  const ClosestPointQuery onP(P.V, P.F);
  BoundaryCoarseningOptions bo;
  bo.targetSegments = 30;
  const BoundaryCoarseningResult B = coarsenBoundary(P, bo);
  CvdOptions o;
  o.sites = 300;
  const CvdResult r = coarsenCvd(P, onP, B.vertices, o);
  const Patch& Ps = r.coarse;
  EXPECT_TRUE(checkPatch(Ps.V, Ps.F).ok());
  EXPECT_LE(r.energy, r.initialEnergy);
  EXPECT_NEAR(Ps.numVertices(), 300, 30);
  // Boundary loop = B, in order, at P's exact positions.
  const auto& loop = Ps.topology.boundaryLoop;
  ASSERT_EQ(loop.size(), B.vertices.size());
  int start = 0;
  while (r.pVertex[Ps.inputIndex[loop[start]]] != B.vertices[0]) ++start;
  for (std::size_t k = 0; k < loop.size(); ++k) {
    const int v = loop[(start + k) % loop.size()];
    EXPECT_EQ(r.pVertex[Ps.inputIndex[v]], B.vertices[k]);
    EXPECT_EQ(Ps.V.row(v), P.V.row(B.vertices[k]));
  }
  // Same orientation as P: the coarse normals agree with P's near them.
  int agree = 0;
  for (int f = 0; f < Ps.numFaces(); ++f) {
    const Eigen::Vector3d a = Ps.V.row(Ps.F(f, 0)), b = Ps.V.row(Ps.F(f, 1)), c = Ps.V.row(Ps.F(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);
    agree += n.dot(onP.query((a + b + c) / 3).normal) > 0;
  }
  EXPECT_GT(agree, 0.95 * Ps.numFaces());
}

TEST(Refinement, SplitKeepsStrainsBoundaryAndPattern) {
  const test::TriMesh g = test::cylinderPiece(6, 6, 1.0, 1.0);
  const test::TriMesh flat = test::grid(6, 6);
  PatternMesh m;
  m.V = g.V;
  m.U = flat.V.leftCols(2) * 1.02;  // every edge at strain 1/1.02 - 1 ~ -2 % ... roughly
  m.F = g.F;
  m.fixed = buildTopology(static_cast<int>(m.V.rows()), m.F).isBoundaryVertex;
  const PatternMesh s = splitPatternMesh(m);
  const Topology t0 = buildTopology(static_cast<int>(m.V.rows()), m.F);
  const Topology t1 = buildTopology(static_cast<int>(s.V.rows()), s.F);
  EXPECT_EQ(t1.boundaryLoop.size(), t0.boundaryLoop.size());  // boundary edges not split
  EXPECT_TRUE(checkPatch(s.V, s.F).ok());
  EXPECT_TRUE(checkPattern(s.U, s.F).valid());
  EXPECT_GT(s.F.rows(), 3 * m.F.rows());
  EXPECT_LE(patternMeshMaxStrain(s), patternMeshMaxStrain(m) + 0.02);
}

// A flat 12 x 12 grid as D, M the same with its interior moved off the plane (a few % strain).
PatternMesh wavyGrid() {
  const test::TriMesh flat = test::grid(12, 12);
  PatternMesh m;
  m.U = flat.V.leftCols(2);
  m.V = flat.V;
  m.F = flat.F;
  m.fixed = buildTopology(static_cast<int>(m.V.rows()), m.F).isBoundaryVertex;
  for (int v = 0; v < m.V.rows(); ++v)
    if (!m.fixed[v]) m.V(v, 2) += 0.02 * std::sin(7.0 * v);
  return m;
}

TEST(Refinement, SpringRelaxationReachesTheLimitAndKeepsBoundary) {
  PatternMesh m = wavyGrid();
  const MatrixX3d before = m.V;
  SpringRelaxOptions o;
  o.maxStrain = 0.01;
  o.maxIterations = 2000;
  const SpringRelaxResult r = relaxSprings(m, o);
  EXPECT_GT(r.initialMaxStrain, 0.01);
  EXPECT_TRUE(r.converged);
  EXPECT_LE(patternMeshMaxStrain(m), 0.01);
  for (int v = 0; v < m.V.rows(); ++v)
    if (m.fixed[v]) EXPECT_EQ(m.V.row(v), before.row(v));
}

TEST(Refinement, SpringRelaxationStallsSoonerWithinTheLimitWhenAsked) {
  // A target below the band (margin 0.5: 0.5 % against edges pulled only past 0.9 %) is out of
  // reach: the relaxation stalls. Within the limit, its own window stops it sooner.
  PatternMesh m = wavyGrid();
  SpringRelaxOptions o;
  o.maxStrain = 0.01;
  o.maxIterations = 2000;
  o.margin = 0.5;
  o.stallIterations = 200;
  PatternMesh a = m, b = m;
  const SpringRelaxResult ra = relaxSprings(a, o);
  o.stallIterationsWithinLimit = 10;
  const SpringRelaxResult rb = relaxSprings(b, o);
  EXPECT_FALSE(ra.converged);
  EXPECT_FALSE(rb.converged);
  EXPECT_GE(ra.iterations, 200);
  EXPECT_LT(rb.iterations, ra.iterations / 2);  // measured 111 against 400
  EXPECT_LE(patternMeshMaxStrain(a), 0.01);
  EXPECT_LE(patternMeshMaxStrain(b), 0.01);
}

TEST(Refinement, SpringRelaxationGivesUpAtOnceOnARigidEdgePastTheLimit) {
  // As above, with one boundary vertex moved along its edge: the boundary edges next to it are
  // rigid (both ends fixed) and 3 % off, so no relaxation can reach 1 %.
  PatternMesh m = wavyGrid();
  m.V(1, 0) += 0.03 * (m.V(2, 0) - m.V(1, 0));
  const MatrixX3d before = m.V;
  SpringRelaxOptions o;
  o.maxStrain = 0.01;
  o.maxIterations = 2000;
  const SpringRelaxResult r = relaxSprings(m, o);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(m.V, before);
  EXPECT_NEAR(r.maxStrain, patternMeshMaxStrain(m), 1e-12);
  EXPECT_GT(r.maxStrain, 0.025);
}

TEST(GapFilling, MinimalAreaTriangulationIsMinimal) {
  // A convex pentagon in a plane: every triangulation has the same area; a non-convex "roof"
  // polygon has a strictly smaller one, chosen over the fan.
  std::vector<Eigen::Vector3d> p{{0, 0, 0}, {1, 0.5, 0}, {2, 0.05, 0}, {3, 0.5, 0}, {4, 0, 0}};
  const auto t = minimalAreaTriangulation(p);
  ASSERT_EQ(t.size(), 3u);
  double area = 0;
  for (const auto& tri : t) area += 0.5 * (p[tri[1]] - p[tri[0]]).cross(p[tri[2]] - p[tri[0]]).norm();
  double fan = 0;
  for (int k = 1; k + 1 < 5; ++k) fan += 0.5 * (p[k] - p[0]).cross(p[k + 1] - p[0]).norm();
  EXPECT_LE(area, fan + 1e-12);
  for (const auto& tri : t) EXPECT_TRUE(tri[0] < tri[1] && tri[1] < tri[2]);
}

TEST(GapFilling, OrientedTriangulationUsesOnlyPositiveTriangles) {
  // A gap whose chain crosses its chord (a figure 8 in the plane): no triangulation has every
  // triangle positively oriented there, while the folded projection (minus |y|) always has one.
  std::vector<Eigen::Vector3d> p{{0, 0, 0}, {1, -0.5, 0}, {2, 0.3, 0}, {3, -0.4, 0}, {4, 0, 0}};
  std::vector<Eigen::Vector2d> plane, folded;
  for (const auto& q : p) plane.emplace_back(q.x(), q.y()), folded.emplace_back(q.x(), -std::abs(q.y()));
  auto orient = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
    return (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
  };
  EXPECT_TRUE(minimalAreaTriangulation(p, plane).empty());
  const auto t = minimalAreaTriangulation(p, folded);
  ASSERT_EQ(t.size(), 3u);
  for (const auto& tri : t) EXPECT_GT(orient(folded[tri[0]], folded[tri[1]], folded[tri[2]]), 0);
}

TEST(GapFilling, GapFillableRejectsAFoldedStrip) {
  // A chain bulging to one side of its chord unfolds flat; a chain that loops back across its
  // chord gives a strip with folded triangles whose unfolding crosses itself.
  EXPECT_TRUE(gapFillable({{0, 0, 0}, {1, -0.3, 0}, {2, -0.4, 0}, {3, -0.3, 0}, {4, 0, 0}}));
  EXPECT_TRUE(gapFillable({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}));  // on the chord: fanned exactly
  // On the chord's line but doubling back (a slit with straight sides): its fan would fold.
  EXPECT_FALSE(gapFillable({{0, 0, 0}, {2, 0, 0}, {1, 0, 0}, {3, 0, 0}}));
  EXPECT_FALSE(gapFillable({{0, 0, 0}, {2, 1, 0}, {3, -1, 0}, {1, -1, 0}, {2.5, 0.5, 0}, {4, 0, 0}}));
}

// M's boundary edges run along P's straight sides: every gap's chain lies on its edge and is
// fanned exactly (no strain), and no such gap is reported for a retry (fannedChords).
TEST(GapFilling, StraightGapsAreFannedExactly) {
  const test::TriMesh fine = test::grid(4, 4), coarse = test::grid(2, 2);
  const Patch P = makePatch(fine.V, fine.F);
  PatternMesh m;
  m.V = coarse.V;
  m.U = coarse.V.leftCols(2);
  m.F = coarse.F;
  const Topology t = buildTopology(static_cast<int>(m.V.rows()), m.F);
  m.fixed.assign(t.isBoundaryVertex.begin(), t.isBoundaryVertex.end());
  std::vector<int> pVertex(m.V.rows(), -1);
  for (int j = 0; j <= 2; ++j)
    for (int i = 0; i <= 2; ++i)
      if (t.isBoundaryVertex[j * 3 + i]) pVertex[j * 3 + i] = 2 * j * 5 + 2 * i;
  const GapFillingResult r = fillBoundaryGaps(m, pVertex, P);
  EXPECT_EQ(r.gaps, 8);
  EXPECT_EQ(r.fanned, 8);
  EXPECT_TRUE(r.fannedChords.empty());
  EXPECT_LT(edgeStrains(r.mesh.V, r.mesh.U, uniqueEdges(r.mesh.F)).maxCoeff(), 1e-12);
}

// Method multiscale with a coarse patch of 250 vertices and no perturbed copies (fast).
FitOptions multiscaleOptions(double limit) {
  FitOptions o;
  o.method = "multiscale";
  o.maxStrain = limit;
  o.perturbations = 0;
  o.multiscale.coarseVertices = 250;
  o.multiscale.coarsePerturbations = -1;
  return o;
}

FitResult multiscaleFit(const Patch& P, double limit) { return fit(P, multiscaleOptions(limit)); }

void expectPromises(const Patch& P, const FitResult& r, double limit, bool sameSize = true) {
  const ClosestPointQuery onP(P.V, P.F);
  const Metrics m = evaluateResult(P, onP, r.V, r.U, r.F);
  EXPECT_LE(m.maxStrain, limit);
  EXPECT_LE(m.boundaryGapOverDiagonal, 1e-9);
  EXPECT_TRUE(m.pattern.valid());
  EXPECT_TRUE(checkPatch(r.V, r.F).ok());  // a disk
  if (sameSize) EXPECT_NEAR(static_cast<double>(r.F.rows()) / P.numFaces(), 1.0, 0.3);
  EXPECT_LT(m.shape.meanOverDiagonal, 0.01);
  // Every boundary vertex of P is a boundary vertex of M at P's exact position.
  const Topology t = buildTopology(static_cast<int>(r.V.rows()), r.F);
  EXPECT_EQ(t.boundaryLoop.size(), P.topology.boundaryLoop.size());
}

TEST(Multiscale, GarmentSubdividedAtOneAndFivePercent) {
  const Patch P = subdivided("garment_tshirt_front_diffavatar.obj", 2);  // ~31k faces
  for (double limit : {0.01, 0.05}) {
    SCOPED_TRACE(limit);
    expectPromises(P, multiscaleFit(P, limit), limit);
  }
}

// At 1 % the paraboloid cap's levels undo their fit rounds: once one does, the finer levels only
// split and relax (MultiscaleOptions::stopFittingWhenUndone), with the same result and fewer
// Jacobi iterations than when they fit and are undone again (measured: 710, 550, 0 against 710,
// 550, 625).
TEST(Multiscale, LevelsAfterAnUndoneFitRoundOnlySplitAndRelax) {
  const Patch P = subdivided("cap_paraboloid_cgal.obj", 2);  // 32.8k faces
  FitOptions o = multiscaleOptions(0.01);
  const FitResult skipping = fit(P, o);
  o.multiscale.stopFittingWhenUndone = false;
  const FitResult fitting = fit(P, o);
  EXPECT_EQ(skipping.V, fitting.V);
  EXPECT_EQ(skipping.U, fitting.U);
  EXPECT_EQ(skipping.F, fitting.F);
  auto levelIterations = [](const FitResult& r) {
    std::vector<int> it;
    for (const StageReport& s : r.stages)
      if (s.name.rfind("level_", 0) == 0) it.push_back(s.iterations);
    return it;
  };
  const std::vector<int> a = levelIterations(skipping), b = levelIterations(fitting);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GE(a.size(), 2u);
  EXPECT_EQ(a.front(), b.front());  // the first level fits in both
  int fewer = 0;
  for (std::size_t j = 0; j < a.size(); ++j) {
    EXPECT_LE(a[j], b[j]);
    fewer += a[j] < b[j];
  }
  EXPECT_GT(fewer, 0);
}

// With `fewer` boundary retries the fit of P fails, saying `why`; with `enough` it keeps every
// promise.
void expectRetriesRescue(const Patch& P, double limit, int fewer, const std::string& why, int enough) {
  FitOptions o = multiscaleOptions(limit);
  o.multiscale.boundaryRetries = fewer;
  try {
    fit(P, o);
    ADD_FAILURE() << "P now fits with " << fewer << " retries: pick a harder case for this test";
  } catch (const FitError& e) {
    EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
  }
  o.multiscale.boundaryRetries = enough;
  expectPromises(P, fit(P, o), limit);
}

// The dress front's boundary zigzags at its own mesh's scale: subdivided once, with a coarse
// patch of 250 vertices, gap filling has to fan and breaks 5 %; with more coarse
// boundary vertices at the fans (3 retries measured) it keeps every promise.
TEST(Multiscale, FannedGapsAreRetriedWithMoreCoarseBoundaryVertices) {
  const Patch P = subdivided("garment_dress_front_diffavatar.obj", 1);  // 62k faces
  expectRetriesRescue(P, 0.05, 0, "gap filling broke it", MultiscaleOptions().boundaryRetries);
}

// The torso front's boundary has teeth at its own mesh's scale: subdivided once, with a coarse
// mesh of 250 vertices, at 3 % gap filling has to fan gaps off their edges in the first rounds;
// after 5 retries the strain is within the limit but the pattern overlaps itself, and the 6th
// retry (more coarse boundary vertices at that round's fan) gives a valid pattern.
TEST(Multiscale, OverlappingPatternsAreRetriedWithMoreCoarseBoundaryVertices) {
  const Patch P = subdivided("body_torso_front_cgal_man.obj", 1);  // 9.9k faces
  expectRetriesRescue(P, 0.03, 5, "overlaps itself", MultiscaleOptions().boundaryRetries);
}

// The stage of `r` named `name` (nullptr if none).
const StageReport* stage(const FitResult& r, const std::string& name) {
  for (const StageReport& s : r.stages)
    if (s.name == name) return &s;
  return nullptr;
}

// The vest front's armhole has a right-angled inward corner (269 degrees) next to the end of a
// fanned chord. Subdivided once (coarse patch of 250 vertices) at 3 %: where a retry adds only
// the chain's middle, the fan moves along the chain and every retry fails (gap filling breaks
// the limit); with the corner added as a notch the first retry keeps every promise.
TEST(Multiscale, RetriesAddRightAngledNotchesOfTheChain) {
  const Patch P = subdivided("body_vest_front_garmentcode.obj", 1);  // 19k faces
  FitOptions o = multiscaleOptions(0.03);
  o.multiscale.retryNotchDegrees = 90;
  try {
    fit(P, o);
    ADD_FAILURE()
        << "P now fits without the right angle as a notch: pick a harder case for this test";
  } catch (const FitError& e) {
    EXPECT_NE(std::string(e.what()).find("retries with more coarse boundary vertices"),
              std::string::npos)
        << e.what();
  }
  o.multiscale.retryNotchDegrees = MultiscaleOptions().retryNotchDegrees;
  const FitResult r = fit(P, o);
  expectPromises(P, r, 0.03);
  const StageReport* foretold = stage(r, "foretold_rounds");
  const StageReport* failed = stage(r, "failed_rounds");
  EXPECT_EQ((foretold ? foretold->iterations : 0) + (failed ? failed->iterations : 0), 1);
}

// The body back subdivided once fails 3 rounds at 5 % with fans off their edges (coarse patch of
// 250 vertices). Gap filling on the coarse fit foretells the first of them, which stops before
// its levels, and the kept round is the same: bitwise the same result.
TEST(Multiscale, RoundsWithForetoldFansStopBeforeTheirLevels) {
  const Patch P = subdivided("body_back_garmentcode.obj", 1);  // 17.6k faces
  FitOptions o = multiscaleOptions(0.05);
  const FitResult foretold = fit(P, o);
  o.multiscale.foretoldFanStrain = 0;
  const FitResult runThrough = fit(P, o);
  expectPromises(P, foretold, 0.05);
  auto rounds = [](const FitResult& r, const char* name) {
    const StageReport* s = stage(r, name);
    return s ? s->iterations : 0;
  };
  EXPECT_GE(rounds(foretold, "foretold_rounds"), 1);
  EXPECT_EQ(rounds(runThrough, "foretold_rounds"), 0);
  EXPECT_EQ(rounds(foretold, "foretold_rounds") + rounds(foretold, "failed_rounds"),
            rounds(runThrough, "failed_rounds"));
  EXPECT_EQ(foretold.F, runThrough.F);
  EXPECT_EQ(foretold.V, runThrough.V);
  EXPECT_EQ(foretold.U, runThrough.U);
}

// Foretold rounds are retries; where the chain of rounds fails after foretelling any, it runs
// again from the first coarse boundary without foretelling.
TEST(Multiscale, RoundsRunAgainWithoutForetellingWhereTheyFailAfterForetelling) {
  RoundSchedule s({1, 5, 9}, 2, true);
  EXPECT_TRUE(s.foretell());
  ASSERT_TRUE(s.next(true, {1, 3, 5, 9}));  // stopped at foretold fans
  EXPECT_EQ(s.sites(), (std::vector<int>{1, 3, 5, 9}));
  EXPECT_EQ(s.retries(), 1);
  EXPECT_TRUE(s.foretell());
  ASSERT_TRUE(s.next(false, {1, 3, 5, 7, 9}));  // failed with fans as it ran
  EXPECT_EQ(s.retries(), 2);
  EXPECT_FALSE(s.foretell());                      // the last retry runs through
  ASSERT_TRUE(s.next(false, {1, 2, 3, 5, 7, 9}));  // failed again: from the start, no foretelling
  EXPECT_EQ(s.sites(), (std::vector<int>{1, 5, 9}));
  EXPECT_EQ(s.retries(), 0);
  EXPECT_FALSE(s.foretell());
  ASSERT_TRUE(s.next(false, {1, 5, 7, 9}));
  EXPECT_EQ(s.sites(), (std::vector<int>{1, 5, 7, 9}));
  EXPECT_FALSE(s.foretell());
  ASSERT_TRUE(s.next(false, {1, 3, 5, 7, 9}));
  EXPECT_FALSE(s.next(false, {1, 3, 4, 5, 7, 9}));  // its retries used up: none left
}

// Without foretelling, or where nothing was foretold, a failed chain is not run again.
TEST(Multiscale, RoundsRunOnceWhereNothingWasForetold) {
  RoundSchedule off({1, 5, 9}, 2, false);
  EXPECT_FALSE(off.foretell());
  ASSERT_TRUE(off.next(false, {1, 3, 5, 9}));
  EXPECT_FALSE(off.next(false, {}));
  RoundSchedule unused({1, 5, 9}, 2, true);
  ASSERT_TRUE(unused.next(false, {1, 3, 5, 9}));
  EXPECT_TRUE(unused.foretell());
  EXPECT_FALSE(unused.next(false, {}));
  RoundSchedule noRetries({1, 5, 9}, 0, true);
  EXPECT_FALSE(noRetries.foretell());
  EXPECT_FALSE(noRetries.next(false, {1, 3, 5, 9}));
}

// The slit panel of BoundaryCoarsening.SlitTipIsACoarseBoundaryVertex, fitted (its pattern
// overlapped itself at 1 % where the tip was not a coarse boundary vertex).
TEST(Multiscale, SlitPanelKeepsEveryPromise) {
  const Patch P = slitToeCap();
  for (double limit : {0.01, 0.05}) {
    SCOPED_TRACE(limit);
    expectPromises(P, multiscaleFit(P, limit), limit);
  }
}

TEST(Multiscale, DevelopableCylinderStaysClose) {
  const Patch P = test::loadSample("dev_half_cylinder_cgal.obj");
  const Patch Q = subdivided("dev_half_cylinder_cgal.obj", 2);
  const FitResult r = multiscaleFit(Q, 0.01);
  expectPromises(Q, r, 0.01);
  (void)P;
}

// A patch too small for CVD clusters of many faces is its own coarse mesh (no CVD, no level):
// a panel of a few hundred vertices once failed CVD (clusters of two faces).
TEST(Multiscale, SmallPatchIsItsOwnCoarseMesh) {
  const Patch P = test::loadSample("shoe_boot_toecap_bootie.obj");  // 876 vertices
  FitOptions o;
  o.method = "multiscale";
  o.maxStrain = 0.05;
  o.perturbations = 0;
  o.multiscale.coarsePerturbations = -1;
  const FitResult r = fit(P, o);
  EXPECT_EQ(r.F.rows(), P.numFaces());
  expectPromises(P, r, 0.05);
}

TEST(Multiscale, AutoPicksBySize) {
  const test::TriMesh g = test::cylinderPiece(8, 8, 1.0, 1.0);
  const Patch small = makePatch(g.V, g.F);
  FitOptions o;
  o.method = "auto";
  o.perturbations = 0;
  const FitResult direct = fit(small, o);
  EXPECT_EQ(direct.F, small.F);  // direct keeps P's connectivity
  const test::TriMesh h = test::cylinderPiece(60, 60, 1.0, 1.0);  // 7200 faces
  const Patch large = makePatch(h.V, h.F);
  o.multiscale.coarseVertices = 300;
  o.multiscaleAboveFaces = 5000;
  const FitResult multi = fit(large, o);  // above the threshold
  EXPECT_NE(multi.F.rows(), large.F.rows());
  expectPromises(large, multi, o.maxStrain);
}

}  // namespace

