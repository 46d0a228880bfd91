#include "flatfit/perturb.h"

#include <gtest/gtest.h>

#include <set>

#include "test_meshes.h"

namespace flatfit {
namespace {

TEST(Perturb, FarthestPointAnchorsAreDistinctInteriorVertices) {
  const Patch P = test::loadSample("garment_tshirt_front_diffavatar.obj");
  const auto anchors = farthestPointAnchors(P, 30);
  ASSERT_EQ(anchors.size(), 30u);
  EXPECT_EQ(std::set<int>(anchors.begin(), anchors.end()).size(), 30u);
  for (int a : anchors) EXPECT_FALSE(P.topology.isBoundaryVertex[a]);
  // Spread out: the closest pair of anchors is far apart compared with the mean edge length.
  double closest = 1e300, meanEdge = 0;
  for (int e = 0; e < P.topology.numEdges(); ++e)
    meanEdge += (P.V.row(P.topology.edges(e, 0)) - P.V.row(P.topology.edges(e, 1))).norm();
  meanEdge /= P.topology.numEdges();
  for (std::size_t i = 0; i < anchors.size(); ++i)
    for (std::size_t j = i + 1; j < anchors.size(); ++j)
      closest = std::min(closest, (P.V.row(anchors[i]) - P.V.row(anchors[j])).norm());
  EXPECT_GT(closest, 2 * meanEdge);
}

TEST(Perturb, CopiesKeepTheBoundaryAndAreSmoothAndBounded) {
  const Patch P = test::loadSample("garment_tshirt_front_diffavatar.obj");
  PerturbOptions o;
  o.magnitude = 0.03;
  const ShapePerturbation perturb(P, o);
  EXPECT_EQ(perturb.copy(0), P.V);
  for (int k = 1; k <= 3; ++k) {
    const MatrixX3d V = perturb.copy(k);
    for (int b : P.topology.boundaryLoop) EXPECT_EQ(V.row(b), P.V.row(b));
    const double maxMove = (V - P.V).rowwise().norm().maxCoeff();
    EXPECT_GT(maxMove, 0.002 * P.diagonal());
    EXPECT_LE(maxMove, o.magnitude * P.diagonal());
    EXPECT_TRUE(checkPatch(V, P.F).ok());
  }
  EXPECT_NE(perturb.copy(1), perturb.copy(2));
}

TEST(Perturb, SameSeedSameCopyDifferentSeedDifferentCopy) {
  const Patch P = test::loadSample("shoe_boot_toecap_bootie.obj");
  PerturbOptions a, b;
  a.seed = b.seed = 7;
  EXPECT_EQ(ShapePerturbation(P, a).copy(3), ShapePerturbation(P, b).copy(3));
  b.seed = 8;
  EXPECT_NE(ShapePerturbation(P, a).copy(3), ShapePerturbation(P, b).copy(3));
}

}  // namespace
}  // namespace flatfit
