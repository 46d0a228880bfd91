#include "flatfit/pipeline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>

#include "flatfit/closest_point.h"
#include "flatfit/metrics.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

// The promises of a result, checked from the output alone.
void expectPromisesKept(const Patch& P, const FitResult& r, double limit) {
  const ClosestPointQuery onP(P.V, P.F);
  const Metrics m = evaluateResult(P, onP, r.V, r.U, r.F);
  EXPECT_LE(m.maxStrain, limit + 1e-6);
  if (r.strainMeasure == "triangle") EXPECT_LE(m.maxPrincipalStrain, limit + 1e-6);
  EXPECT_LE(m.boundaryGapOverDiagonal, 1e-9);
  for (int b : P.topology.boundaryLoop) EXPECT_EQ(r.V.row(b), P.V.row(b));
  EXPECT_TRUE(m.pattern.valid()) << m.pattern.flipped << " flipped, overlaps " << m.pattern.overlaps;
  EXPECT_TRUE(checkPatch(r.V, r.F).ok());
}

class PipelineLimits : public ::testing::TestWithParam<double> {};

TEST_P(PipelineLimits, DirectFitKeepsItsPromisesAndBeatsTheFlBaseline) {
  const double limit = GetParam();
  const Patch P = test::loadSample("garment_tshirt_front_diffavatar.obj");
  FitOptions o;
  o.method = "direct";
  o.maxStrain = limit;
  o.perturbations = 0;
  const FitResult r = fit(P, o);
  expectPromisesKept(P, r, limit);
  FitOptions fl;
  fl.method = "fl";
  const FitResult base = fit(P, fl);
  EXPECT_LE(evaluateResult(P, ClosestPointQuery(P.V, P.F), base.V, base.U, base.F).maxStrain, 1e-6);
  // E after fitting and relaxation vs the FL baseline (measured 3x at 1 %, 15x at 5-10 %).
  EXPECT_LT(r.stages.back().error, 0.5 * base.stages.back().error);
}

INSTANTIATE_TEST_SUITE_P(Limits, PipelineLimits, ::testing::Values(0.01, 0.05, 0.10));

std::vector<std::string> stageNames(const FitResult& r) {
  std::vector<std::string> names;
  for (const StageReport& s : r.stages) names.push_back(s.name);
  return names;
}

double errorOverDiagonal(const Patch& P, const FitResult& r) {
  return evaluateResult(P, ClosestPointQuery(P.V, P.F), r.V, r.U, r.F).shape.meanOverDiagonal;
}

// A panel whose own mesh can be brought within the limit (strain_limiting.h) is fitted there,
// without the paper's candidates, and ends nearly on P.
TEST(Pipeline, AutoFitsAPanelWithinReachOnItsOwnMesh) {
  const Patch P = test::loadSample("garment_tshirt_back_diffavatar.obj");
  FitOptions o;
  const FitResult r = fit(P, o);
  EXPECT_EQ(stageNames(r), (std::vector<std::string>{"layout", "strain_limit", "constrained_fit_principal"}));
  EXPECT_EQ(r.ownMeshTry, "reached");
  EXPECT_EQ(r.F, P.F);
  EXPECT_EQ(r.strainMeasure, "triangle");
  expectPromisesKept(P, r, o.maxStrain);
  FitOptions fl;
  fl.method = "fl";
  EXPECT_LT(errorOverDiagonal(P, r), 1e-3 * errorOverDiagonal(P, fit(P, fl)));  // measured 7e-6
}

// Where the try from P's layout stops past the limit, the FL mesh's layout is the second start:
// the spot side at 1 % is reached from there, on P's own mesh, closer to P than method direct.
TEST(Pipeline, AutoTriesTheFlMeshsLayoutSecond) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  FitOptions o;
  o.maxStrain = 0.01;
  const FitResult r = fit(P, o);
  EXPECT_EQ(r.ownMeshTry, "reached");
  const std::vector<std::string> names = stageNames(r);
  ASSERT_GE(names.size(), 5u);
  EXPECT_EQ(names[1], "strain_limit");
  EXPECT_EQ(names[2], "fl_mesh");
  EXPECT_EQ(names.back(), "constrained_fit_principal");
  EXPECT_EQ(r.F, P.F);
  expectPromisesKept(P, r, o.maxStrain);
  o.method = "direct";
  o.perturbations = 2;
  EXPECT_LT(errorOverDiagonal(P, r), errorOverDiagonal(P, fit(P, o)));
}

// Where the limit is out of reach of P's own mesh, auto is method direct, bitwise, after
// reporting the try (the local/global fit, and the projection where it ran).
TEST(Pipeline, AutoIsTheDirectMethodWhereTheLimitIsOutOfReach) {
  const Patch P = test::loadSample("furniture_sofa_cushion_cover_sofa3.obj");  // a box lid
  FitOptions o;
  o.perturbations = 2;
  const FitResult r = fit(P, o);
  o.method = "direct";
  const FitResult direct = fit(P, o);
  EXPECT_EQ(r.V, direct.V);
  EXPECT_EQ(r.U, direct.U);
  EXPECT_EQ(r.ownMeshTry, "not reached");
  EXPECT_EQ(direct.ownMeshTry, "");
  const std::vector<std::string> names = stageNames(r);
  ASSERT_GE(names.size(), direct.stages.size() + 2);
  // Two starts: P's layout, then the FL mesh's (each: its layout, the local/global fit and at
  // most a projection).
  const size_t tried = names.size() - direct.stages.size();
  EXPECT_LE(tried, 7u);
  EXPECT_EQ(names[0], "layout");
  EXPECT_EQ(names[1], "strain_limit");
  EXPECT_NE(std::find(names.begin(), names.begin() + static_cast<std::ptrdiff_t>(tried), "fl_mesh"),
            names.begin() + static_cast<std::ptrdiff_t>(tried));
  for (size_t k = 0; k < direct.stages.size(); ++k) EXPECT_EQ(names[tried + k], direct.stages[k].name);
}

// Seam edges keep their pattern length within seamStrain of their 3D length, on P's own mesh
// and through method direct; the coarse-to-fine method and woven limits refuse them.
TEST(Pipeline, SeamEdgesKeepTheirLength) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  const std::vector<int>& loop = P.topology.boundaryLoop;
  FitOptions o;
  for (std::size_t k = 0; k < loop.size() / 2; ++k) o.seamEdges.push_back({loop[k], loop[k + 1]});
  for (const char* method : {"auto", "direct"}) {
    o.method = method;
    o.perturbations = 2;
    const FitResult r = fit(P, o);
    expectPromisesKept(P, r, o.maxStrain);
    for (const auto& e : o.seamEdges) {
      const double strain = (r.U.row(e[0]) - r.U.row(e[1])).norm() / (r.V.row(e[0]) - r.V.row(e[1])).norm() - 1;
      EXPECT_LE(std::abs(strain), o.seamStrain) << method;
    }
  }
  FitOptions multiscale = o;
  multiscale.method = "multiscale";
  EXPECT_THROW(fit(P, multiscale), std::invalid_argument);
  FitOptions inner = o;
  inner.seamEdges = {{P.topology.interiorVertices[0], P.topology.interiorVertices[1]}};
  EXPECT_THROW(fit(P, inner), std::invalid_argument);
}

// A looser limit never fits worse: E / diagonal at 10 % <= at 5 % <= at 1 %.
TEST(Pipeline, ALooserLimitNeverFitsWorse) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  double previous = 1;
  for (double limit : {0.01, 0.05, 0.10}) {
    FitOptions o;
    o.maxStrain = limit;
    o.perturbations = 2;
    const FitResult r = fit(P, o);
    expectPromisesKept(P, r, limit);
    const double e = errorOverDiagonal(P, r);
    EXPECT_LE(e, previous) << limit;
    previous = e;
  }
}

// The default promise is per triangle, in every direction, recomputed from the output: on a
// doubly curved patch at 1 % the paper's edge measure leaves triangles past the limit that the
// default keeps within it, on P's own vertices and faces, with E still below the FL mesh's.
TEST(Pipeline, TheLimitHoldsInEveryTriangleByDefault) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  const ClosestPointQuery onP(P.V, P.F);
  FitOptions o;
  o.maxStrain = 0.01;
  o.perturbations = 2;
  const FitResult r = fit(P, o);
  EXPECT_EQ(r.strainMeasure, "triangle");
  EXPECT_EQ(r.F, P.F);
  expectPromisesKept(P, r, o.maxStrain);
  const Metrics m = evaluateResult(P, onP, r.V, r.U, r.F);
  EXPECT_LE(m.maxPrincipalStrain, o.maxStrain);
  EXPECT_EQ(m.areaFractionOver(o.maxStrain), 0.0);
  o.strainMeasure = "edge";
  const FitResult edges = fit(P, o);
  EXPECT_EQ(edges.strainMeasure, "edge");
  const Metrics e = evaluateResult(P, onP, edges.V, edges.U, edges.F);
  EXPECT_LE(e.maxStrain, o.maxStrain);
  EXPECT_GT(e.maxPrincipalStrain, o.maxStrain);
  FitOptions fl;
  fl.method = "fl";
  const FitResult base = fit(P, fl);
  EXPECT_LT(m.shape.meanOverDiagonal, evaluateResult(P, onP, base.V, base.U, base.F).shape.meanOverDiagonal);
  o.strainMeasure = "cloth";
  EXPECT_THROW(fit(P, o), std::invalid_argument);
}

TEST(Pipeline, DevelopableInputComesBackUnchanged) {
  const Patch P = test::loadSample("dev_half_cylinder_cgal.obj");
  FitOptions o;
  o.perturbations = 0;
  const FitResult r = fit(P, o);
  expectPromisesKept(P, r, o.maxStrain);
  EXPECT_LT(r.stages.back().error, 1e-6);
}

// The multiscale driver keeps the relaxed coarse fit by running the constrained stage itself.
TEST(Pipeline, TightenFitOnARelaxedFitIsTheFullFit) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  FitOptions o;
  o.strainMeasure = "edge";  // the paper's pipeline, as it is
  o.perturbations = 2;
  const FitResult full = fit(P, o);
  ASSERT_EQ(full.stages.back().name, "constrained_fit");
  FitOptions relaxedOnly = o;
  relaxedOnly.constrainedFit.stages = 0;
  FitResult r = fit(P, relaxedOnly);
  const MatrixX3d relaxedV = r.V;
  const ClosestPointQuery onP(P.V, P.F);
  tightenFit(P, onP, o, Progress(), r);
  EXPECT_EQ(r.V, full.V);
  EXPECT_EQ(r.U, full.U);
  EXPECT_EQ(r.stages.size(), full.stages.size());
  EXPECT_NE(r.V, relaxedV);
}

// FitOptions::tightenAhead: a worker without a candidate tightens the best one finished so far;
// where that one wins, FitResult::tightened is what the caller's tightenFit would give, and the
// result itself stays the relaxed fit. With one thread the last candidate is done by then, so it
// always wins.
TEST(Pipeline, TighteningAheadIsTheCallersTightenFit) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  const ClosestPointQuery onP(P.V, P.F);
  FitOptions o;
  o.strainMeasure = "edge";  // the paper's pipeline, as it is
  o.perturbations = 2;
  FitOptions relaxedOnly = o;
  relaxedOnly.constrainedFit.stages = 0;
  const FitResult relaxed = fit(P, relaxedOnly);
  EXPECT_FALSE(relaxed.tightened);
  FitResult expected = relaxed;
  tightenFit(P, onP, o, Progress(), expected);
  ASSERT_EQ(expected.stages.back().name, "constrained_fit");
  relaxedOnly.tightenAhead = &o;
  for (int threads : {1, 2}) {
    SCOPED_TRACE(threads);
    relaxedOnly.threads = threads;
    const FitResult r = fit(P, relaxedOnly);
    EXPECT_EQ(r.V, relaxed.V);
    EXPECT_EQ(r.U, relaxed.U);
    EXPECT_EQ(r.stages.size(), relaxed.stages.size());
    if (threads == 1) ASSERT_TRUE(r.tightened);
    if (!r.tightened) continue;
    EXPECT_EQ(r.tightened->V, expected.V);
    EXPECT_EQ(r.tightened->U, expected.U);
    ASSERT_EQ(r.tightened->stages.size(), expected.stages.size());
    EXPECT_EQ(r.tightened->stages.back().error, expected.stages.back().error);
    EXPECT_EQ(r.tightened->bestCandidate, expected.bestCandidate);
  }
}

TEST(Pipeline, PerturbationNeverLosesAndIsDeterministicAcrossThreadCounts) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  FitOptions o;
  o.method = "direct";
  o.perturbations = 3;
  o.threads = 1;
  const FitResult one = fit(P, o);
  o.threads = 2;
  const FitResult two = fit(P, o);
  EXPECT_EQ(one.V, two.V);  // bitwise
  EXPECT_EQ(one.U, two.U);
  EXPECT_EQ(one.bestCandidate, two.bestCandidate);
  ASSERT_EQ(one.candidates.size(), 4u);
  ASSERT_TRUE(one.candidates[0].ok);
  EXPECT_LE(one.candidates[one.bestCandidate].error, one.candidates[0].error);
  expectPromisesKept(P, one, o.maxStrain);
}

TEST(Pipeline, CancelStopsPromptlyAndReturnsNothing) {
  const Patch P = test::loadSample("garment_tshirt_front_diffavatar.obj");
  const MatrixX3d before = P.V;
  FitOptions o;
  o.perturbations = 4;
  std::atomic<int> calls{0};
  std::chrono::steady_clock::time_point cancelledAt;
  auto progress = [&](const ProgressInfo&) {
    if (++calls == 20) cancelledAt = std::chrono::steady_clock::now();
    return calls < 20;
  };
  EXPECT_THROW(fit(P, o, progress), Cancelled);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - cancelledAt).count();
  EXPECT_LT(seconds, 0.5);  // the promise; measured far below
  EXPECT_EQ(P.V, before);
}

TEST(Pipeline, WhereEveryFitMissesTheLimitTheFlMeshIsTheResult) {
  // Without relaxation steps no candidate can get from the fit's band (10 %) down to 1 %; the
  // FL meshes are valid results within any limit, and the closest of them wins. Without the
  // constrained fitting it is returned as it is; with it, it moves toward P within the limit.
  const Patch P = test::loadSample("animal_spot_side.obj");
  FitOptions o;
  o.maxStrain = 0.01;
  o.perturbations = 2;
  o.strainMeasure = "edge";  // the paper's pipeline, as it is
  o.relax.maxIterations = 0;
  o.constrainedFit.stages = 0;
  const FitResult r = fit(P, o);
  EXPECT_TRUE(r.flMeshWon);
  expectPromisesKept(P, r, 1e-6);
  EXPECT_EQ(r.stages.back().error, r.candidates[r.bestCandidate].flError);
  for (const CandidateReport& c : r.candidates) {
    EXPECT_FALSE(c.ok);
    EXPECT_GE(c.flError, r.candidates[r.bestCandidate].flError);
  }
  o.constrainedFit = ConstrainedFitOptions{};
  const FitResult tightened = fit(P, o);
  EXPECT_TRUE(tightened.flMeshWon);
  expectPromisesKept(P, tightened, o.maxStrain);
  EXPECT_EQ(tightened.stages.back().name, "constrained_fit");
  EXPECT_LT(tightened.stages.back().error, 0.8 * r.stages.back().error);
}

// A fit with free edges whose relaxation misses the limit is fitted again with every edge held
// in the band, unless refitHeld is off (the multiscale coarse fit with perturbed candidates).
TEST(Pipeline, RefitHeldRunsASecondFitOnlyWhenAsked) {
  const Patch P = test::loadSample("animal_spot_side.obj");
  FitOptions o;
  o.method = "direct";
  o.maxStrain = 0.01;
  o.perturbations = 0;
  o.relax.maxIterations = 0;  // every relaxation misses the limit
  o.constrainedFit.stages = 0;
  const auto fitsStarted = [&](const FitOptions& options) {
    int starts = 0;
    const FitResult r = fit(P, options, [&](const ProgressInfo& info) {
      starts += info.stage == "fit" && info.fraction == 1.0 / options.fit.maxSteps;
      return true;
    });
    EXPECT_TRUE(r.flMeshWon);
    return starts;
  };
  EXPECT_EQ(fitsStarted(o), 2);
  o.refitHeld = false;
  EXPECT_EQ(fitsStarted(o), 1);
}

TEST(Pipeline, AMissedLimitOffersTheClosestValidResult) {
  // As above, with FL processing stopped after one step (not flattenable): the fit fails, and
  // the candidate with the smallest max strain comes with the error, valid in every other
  // respect.
  const Patch P = test::loadSample("animal_spot_side.obj");
  FitOptions o;
  o.method = "direct";
  o.maxStrain = 0.01;
  o.perturbations = 2;
  o.relax.maxIterations = 0;
  o.flMesh.maxIterations = 1;
  o.flMesh.fallback = false;
  o.flFinishIterations = 0;
  try {
    fit(P, o);
    FAIL() << "the fit should have missed the limit";
  } catch (const FitError& e) {
    ASSERT_TRUE(e.bestEffort);
    const FitResult& r = *e.bestEffort;
    const Metrics m = evaluateResult(P, ClosestPointQuery(P.V, P.F), r.V, r.U, r.F);
    EXPECT_GT(m.maxStrain, o.maxStrain);
    EXPECT_NEAR(m.maxStrain, r.stages.back().maxStrain, 1e-12);
    EXPECT_TRUE(m.pattern.valid());
    EXPECT_TRUE(r.V.allFinite() && r.U.allFinite());
    for (int b : P.topology.boundaryLoop) EXPECT_EQ(r.V.row(b), P.V.row(b));
    ASSERT_EQ(r.candidates.size(), 3u);
    for (const CandidateReport& c : r.candidates) {
      EXPECT_FALSE(c.ok);
      EXPECT_GE(c.maxStrain, r.candidates[r.bestCandidate].maxStrain);
    }
  }
}

TEST(Pipeline, AnFlMeshCountsOnlyWhereItsPatternIsIsometric) {
  // A loose angle tolerance lets FL processing stop on a mesh that is not flattenable, so its
  // layout is far from isometric. That pair is neither a result (method direct: the closest-E
  // result, were it counted) nor an FL mesh (method fl). Found by fit_fuzz (strain 1.5e6).
  const Patch P = test::loadSample("animal_spot_side.obj");
  FitOptions o;
  o.method = "direct";
  o.maxStrain = 0.01;
  o.perturbations = 0;
  o.relax.maxIterations = 0;
  o.constrainedFit.stages = 0;
  o.flMesh.tolerance = 0.05;
  o.flFinishIterations = 0;
  try {
    const FitResult r = fit(P, o);
    ADD_FAILURE()
        << "no candidate can reach the limit without relaxation, yet a result came back (flMeshWon "
        << r.flMeshWon << ", max strain " << r.stages.back().maxStrain << ")";
  } catch (const FitError& e) {
    ASSERT_TRUE(e.bestEffort);
    EXPECT_FALSE(e.bestEffort->flMeshWon);
  }
  o.method = "fl";
  try {
    fit(P, o);
    FAIL() << "an FL mesh whose layout is not isometric came back";
  } catch (const FitError& e) {
    EXPECT_NE(std::string(e.what()).find("layout of the FL mesh stalled"), std::string::npos)
        << e.what();
  }
}

TEST(Pipeline, RejectsBadOptions) {
  const auto m = test::grid(3, 3);
  const Patch P = makePatch(m.V, m.F);
  FitOptions o;
  o.method = "magic";
  EXPECT_THROW(fit(P, o), std::invalid_argument);
  o.method = "direct";
  for (double s : {0.0, -1.0, 0.6, 5.0, 0.99e-4, std::nan("")}) {
    o.maxStrain = s;
    EXPECT_THROW(fit(P, o), std::invalid_argument) << s;
    o.method = "multiscale";
    EXPECT_THROW(fit(P, o), std::invalid_argument) << s;
    o.method = "direct";
  }
}

// One range in every interface: fractions 0.0001 to 0.5, or percentages.
TEST(Pipeline, StrainLimitsAreFractionsOrPercentagesInOneRange) {
  EXPECT_EQ(parseStrainLimit("0.05"), 0.05);
  EXPECT_EQ(parseStrainLimit("5%"), 0.05);
  EXPECT_EQ(parseStrainLimit("5 %"), 0.05);
  EXPECT_EQ(parseStrainLimit("0.0001"), kMinStrainLimit);
  EXPECT_EQ(parseStrainLimit("50%"), kMaxStrainLimit);
  for (const char* bad : {"0", "-1", "5", "0.51", "1e-5", "60%", "", "%", "five", "0.05x", "nan", "inf"}) {
    try {
      parseStrainLimit(bad);
      ADD_FAILURE() << "'" << bad << "' was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("a fraction between 0.0001 and 0.5, e.g. 0.05 for 5 %"), std::string::npos)
          << e.what();
    }
  }
}

}  // namespace
}  // namespace flatfit
