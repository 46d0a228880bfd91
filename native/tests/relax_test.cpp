// Tests of the relaxation for strain control (paper Section 2.3, Eq. 6): derivatives against
// finite differences, monotone energy, fixed vertices, compressed edges, and the pair relaxation
// on a shoe panel (3D + a flat pattern of it) and on a perturbed developable case.
#include "flatfit/relax.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstring>
#include <random>
#include <string>

#include "flatfit/mesh.h"
#include "flatfit/mesh_io.h"
#include "flatfit/layout.h"
#include "flatfit/metrics.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

// A 3D panel (P, and the initial M) and a flat pattern of it with the same connectivity that
// disagrees with it smoothly: the t-shirt front's least-distortion flattening (layoutPattern,
// 3.5 % at most), drafted 12 % too wide.
struct PanelPair {
  MatrixX3d V;
  MatrixX2d U;
  MatrixX3i F;
  Topology topo;
};

const PanelPair& panel() {
  static const PanelPair pair = [] {
    PanelPair p;
    const Patch P = test::loadSample("garment_tshirt_front_diffavatar.obj");
    p.V = P.V;
    p.F = P.F;
    p.U = layoutPattern(P.V, P.F).U;
    p.U.col(0) *= 1.12;
    p.topo = P.topology;
    return p;
  }();
  return pair;
}

Eigen::VectorXd lengths(const Eigen::MatrixXd& X, const MatrixX2i& E) {
  Eigen::VectorXd l(E.rows());
  for (int e = 0; e < E.rows(); ++e) l(e) = (X.row(E(e, 0)) - X.row(E(e, 1))).norm();
  return l;
}

// Shortest edge at each vertex: random perturbations are scaled by it so that no triangle of
// the pattern flips before the test starts.
Eigen::VectorXd shortestEdge(const Eigen::MatrixXd& X, const MatrixX2i& E) {
  Eigen::VectorXd m = Eigen::VectorXd::Constant(X.rows(), HUGE_VAL);
  for (int e = 0; e < E.rows(); ++e) {
    const double l = (X.row(E(e, 0)) - X.row(E(e, 1))).norm();
    m(E(e, 0)) = std::min(m(E(e, 0)), l);
    m(E(e, 1)) = std::min(m(E(e, 1)), l);
  }
  return m;
}

Eigen::VectorXd faceSigns(const MatrixX2d& U, const MatrixX3i& F) {
  Eigen::VectorXd s(F.rows());
  for (int f = 0; f < F.rows(); ++f) {
    const Eigen::RowVector2d a = U.row(F(f, 1)) - U.row(F(f, 0));
    const Eigen::RowVector2d b = U.row(F(f, 2)) - U.row(F(f, 0));
    const double area = a(0) * b(1) - a(1) * b(0);
    s(f) = area > 0 ? 1 : (area < 0 ? -1 : 0);
  }
  return s;
}

int countFlips(const MatrixX2d& before, const MatrixX2d& after, const MatrixX3i& F) {
  const Eigen::VectorXd s0 = faceSigns(before, F), s1 = faceSigns(after, F);
  int n = 0;
  for (int f = 0; f < F.rows(); ++f) n += (s0(f) != s1(f));
  return n;
}

// base + noise, noise per vertex uniform in [-amount, amount] * its shortest edge, halved until no
// triangle is flipped relative to base.
MatrixX2d perturbPattern(const MatrixX2d& base, const MatrixX3i& F, const MatrixX2i& E,
                         double amount, unsigned seed) {
  const Eigen::VectorXd h = shortestEdge(base, E);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1, 1);
  MatrixX2d noise(base.rows(), 2);
  for (int v = 0; v < base.rows(); ++v) noise.row(v) << unit(rng) * h(v), unit(rng) * h(v);
  for (;; amount *= 0.5) {
    const MatrixX2d X = base + amount * noise;
    if (countFlips(base, X, F) == 0) return X;
  }
}

bool rowsBitwiseEqual(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, int row) {
  for (int c = 0; c < A.cols(); ++c) {
    const double a = A(row, c), b = B(row, c);
    if (std::memcmp(&a, &b, sizeof(double)) != 0) return false;
  }
  return true;
}

// A small piece of the panel (first faces) to keep dense checks cheap.
struct Piece {
  Eigen::MatrixXd X;
  MatrixX2i E;
};

Piece panelPiece(int dim, int numFaces) {
  const PanelPair& s = panel();
  MatrixX3i F = s.F.topRows(numFaces);
  // Renumber the used vertices compactly.
  std::vector<int> map(s.V.rows(), -1);
  int n = 0;
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      int& m = map[F(f, k)];
      if (m < 0) m = n++;
      F(f, k) = m;
    }
  Piece p;
  p.X.resize(n, dim);
  for (int v = 0; v < s.V.rows(); ++v)
    if (map[v] >= 0) {
      if (dim == 3)
        p.X.row(map[v]) = s.V.row(v);
      else
        p.X.row(map[v]) = s.U.row(v);
    }
  std::vector<std::pair<int, int>> all;
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      all.emplace_back(std::min(a, b), std::max(a, b));
    }
  std::sort(all.begin(), all.end());
  all.erase(std::unique(all.begin(), all.end()), all.end());
  p.E.resize(all.size(), 2);
  for (size_t e = 0; e < all.size(); ++e) p.E.row(e) << all[e].first, all[e].second;
  return p;
}

Eigen::VectorXd flat(const Eigen::MatrixXd& G) {  // #V by d -> dofs x0 y0 (z0) x1 ...
  Eigen::VectorXd g(G.size());
  for (int v = 0; v < G.rows(); ++v)
    for (int c = 0; c < G.cols(); ++c) g(G.cols() * v + c) = G(v, c);
  return g;
}

Eigen::MatrixXd unflat(const Eigen::VectorXd& g, int dim) {
  Eigen::MatrixXd G(g.size() / dim, dim);
  for (int v = 0; v < G.rows(); ++v)
    for (int c = 0; c < dim; ++c) G(v, c) = g(dim * v + c);
  return G;
}

class RelaxDerivatives : public ::testing::TestWithParam<int> {};

TEST_P(RelaxDerivatives, GradientMatchesFiniteDifferences) {
  const int dim = GetParam();
  Piece p = panelPiece(dim, 60);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> scale(0.7, 1.3);
  Eigen::VectorXd rest = lengths(p.X, p.E);
  for (int e = 0; e < rest.size(); ++e) rest(e) *= scale(rng);  // stretched and compressed
  const Eigen::VectorXd g = flat(edgeLengthGradient(p.X, p.E, rest));
  const double h = 1e-6;
  double worst = 0;
  for (int i = 0; i < g.size(); ++i) {
    Eigen::MatrixXd Xp = p.X, Xm = p.X;
    Xp(i / dim, i % dim) += h;
    Xm(i / dim, i % dim) -= h;
    const double fd = (edgeLengthEnergy(Xp, p.E, rest) - edgeLengthEnergy(Xm, p.E, rest)) / (2 * h);
    worst = std::max(worst, std::abs(fd - g(i)));
  }
  EXPECT_LT(worst, 1e-6 * std::max(1.0, g.cwiseAbs().maxCoeff()));
}

TEST_P(RelaxDerivatives, HessianVectorMatchesFiniteDifferencesWhereStretched) {
  const int dim = GetParam();
  Piece p = panelPiece(dim, 60);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> scale(0.6, 0.95), unit(-1, 1);
  Eigen::VectorXd rest = lengths(p.X, p.E);
  for (int e = 0; e < rest.size(); ++e) rest(e) *= scale(rng);  // every edge stretched
  Eigen::VectorXd w(p.X.size());
  for (int i = 0; i < w.size(); ++i) w(i) = unit(rng);
  const double h = 1e-6;
  const Eigen::VectorXd fd = (flat(edgeLengthGradient(p.X + h * unflat(w, dim), p.E, rest)) -
                              flat(edgeLengthGradient(p.X - h * unflat(w, dim), p.E, rest))) /
                             (2 * h);
  const Eigen::VectorXd exact = edgeLengthHessian(p.X, p.E, rest, false) * w;
  const Eigen::VectorXd projected = edgeLengthHessian(p.X, p.E, rest, true) * w;
  EXPECT_LT((fd - exact).cwiseAbs().maxCoeff(), 1e-6 * std::max(1.0, fd.cwiseAbs().maxCoeff()));
  // Where every edge is stretched the projection changes nothing.
  EXPECT_LT((projected - exact).cwiseAbs().maxCoeff(), 1e-12 * fd.cwiseAbs().maxCoeff());
}

TEST_P(RelaxDerivatives, ExactHessianMatchesFiniteDifferencesAndProjectionIsPsd) {
  const int dim = GetParam();
  Piece p = panelPiece(dim, 30);
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> scale(0.7, 1.4), unit(-1, 1);
  Eigen::VectorXd rest = lengths(p.X, p.E);
  for (int e = 0; e < rest.size(); ++e) rest(e) *= scale(rng);
  Eigen::VectorXd w(p.X.size());
  for (int i = 0; i < w.size(); ++i) w(i) = unit(rng);
  const double h = 1e-6;
  const Eigen::VectorXd fd = (flat(edgeLengthGradient(p.X + h * unflat(w, dim), p.E, rest)) -
                              flat(edgeLengthGradient(p.X - h * unflat(w, dim), p.E, rest))) /
                             (2 * h);
  const Eigen::VectorXd exact = edgeLengthHessian(p.X, p.E, rest, false) * w;
  EXPECT_LT((fd - exact).cwiseAbs().maxCoeff(), 1e-6 * std::max(1.0, fd.cwiseAbs().maxCoeff()));

  const Eigen::MatrixXd Hx = Eigen::MatrixXd(edgeLengthHessian(p.X, p.E, rest, false));
  const Eigen::MatrixXd Hp = Eigen::MatrixXd(edgeLengthHessian(p.X, p.E, rest, true));
  const double scaleH = Hp.cwiseAbs().maxCoeff();
  EXPECT_LT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Hx).eigenvalues().minCoeff(),
            -1e-3 * scaleH);  // compressed edges make the exact Hessian indefinite
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Hp).eigenvalues().minCoeff(),
            -1e-10 * scaleH);
}

INSTANTIATE_TEST_SUITE_P(Dims, RelaxDerivatives, ::testing::Values(2, 3));

// M's interior toward D's lengths with the boundary fixed: energy never goes up, fixed rows
// stay bitwise.
TEST(RelaxEdgeLengths, EnergyNeverIncreasesAndFixedVerticesStay) {
  const PanelPair& s = panel();
  const Eigen::VectorXd rest = lengths(s.U, s.topo.edges);
  RelaxOptions o;
  o.maxStrain = 0.001;  // tight so that it takes several steps
  o.maxIterations = 30;
  const Eigen::MatrixXd X0 = s.V;
  const RelaxResult r =
      relaxEdgeLengths(X0, s.topo.edges, rest, s.topo.isBoundaryVertex, nullptr, o);
  ASSERT_GE(r.iterations, 2);
  ASSERT_EQ(static_cast<int>(r.energyHistory.size()), r.iterations + 1);
  for (size_t k = 1; k < r.energyHistory.size(); ++k)
    EXPECT_LT(r.energyHistory[k], r.energyHistory[k - 1]) << "step " << k;
  EXPECT_LT(r.energy, r.initialEnergy);
  for (int v = 0; v < X0.rows(); ++v)
    if (s.topo.isBoundaryVertex[v]) EXPECT_TRUE(rowsBitwiseEqual(X0, r.X, v)) << "vertex " << v;
  EXPECT_DOUBLE_EQ(r.energy, edgeLengthEnergy(r.X, s.topo.edges, rest));
}

// Interior shrunk toward the centroid compresses most edges; the rest lengths are reachable
// (the unperturbed mesh), so the solver must get there without an uphill step.
TEST(RelaxEdgeLengths, CompressedEdgesConverge3d) {
  const PanelPair& s = panel();
  const Eigen::VectorXd rest = lengths(s.V, s.topo.edges);
  Eigen::MatrixXd X0 = s.V;
  const Eigen::RowVector3d c = s.V.colwise().mean();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(-1, 1);
  const double h = rest.mean();
  for (int v : s.topo.interiorVertices)
    X0.row(v) =
        c + 0.97 * (s.V.row(v) - c) + 0.1 * h * Eigen::RowVector3d(unit(rng), unit(rng), unit(rng));
  int compressed = 0;
  const Eigen::VectorXd l0 = lengths(X0, s.topo.edges);
  for (int e = 0; e < rest.size(); ++e) compressed += l0(e) < rest(e);
  ASSERT_GT(compressed, rest.size() / 3);
  RelaxOptions o;
  o.maxStrain = 0.01;
  const RelaxResult r =
      relaxEdgeLengths(X0, s.topo.edges, rest, s.topo.isBoundaryVertex, nullptr, o);
  EXPECT_TRUE(r.converged) << r.stopReason << " strain " << r.maxStrain;
  EXPECT_EQ(r.stopReason, "target");
  for (size_t k = 1; k < r.energyHistory.size(); ++k)
    EXPECT_LT(r.energyHistory[k], r.energyHistory[k - 1]) << "step " << k;
}

// A shrunk pattern with every vertex free: all edges compressed; must re-expand to the rest
// lengths without flipping a triangle.
TEST(RelaxEdgeLengths, CompressedPatternConverges2dWithoutFlips) {
  const PanelPair& s = panel();
  const Eigen::VectorXd rest = lengths(s.U, s.topo.edges);
  const Eigen::MatrixXd X0 = perturbPattern(0.8 * s.U, s.F, s.topo.edges, 0.2, 5);
  ASSERT_EQ(countFlips(s.U, X0, s.F), 0);
  RelaxOptions o;
  o.maxStrain = 0.005;
  o.strainMeasure = StrainMeasure::RestOverCurrent;
  const std::vector<char> none(X0.rows(), 0);
  const RelaxResult r = relaxEdgeLengths(X0, s.topo.edges, rest, none, &s.F, o);
  EXPECT_TRUE(r.converged) << r.stopReason << " strain " << r.maxStrain;
  for (size_t k = 1; k < r.energyHistory.size(); ++k)
    EXPECT_LT(r.energyHistory[k], r.energyHistory[k - 1]) << "step " << k;
  EXPECT_EQ(countFlips(s.U, r.X, s.F), 0);
}

TEST(RelaxEdgeLengths, RejectsBadInput) {
  const PanelPair& s = panel();
  Eigen::VectorXd rest = lengths(s.U, s.topo.edges);
  const Eigen::MatrixXd X0 = s.V;
  EXPECT_THROW(relaxEdgeLengths(X0, s.topo.edges, rest.head(3), s.topo.isBoundaryVertex),
               std::invalid_argument);
  rest(5) = 0;
  EXPECT_THROW(relaxEdgeLengths(X0, s.topo.edges, rest, s.topo.isBoundaryVertex),
               std::invalid_argument);
  EXPECT_THROW(relaxEdgeLengths(X0, s.topo.edges, lengths(s.U, s.topo.edges), {}),
               std::invalid_argument);
}

void expectValidPair(const PairRelaxResult& r, const MatrixX3d& boundaryTarget,
                     const std::vector<char>& isBoundary, const MatrixX2d& U0, const MatrixX3i& F,
                     const MatrixX2i& E, double s) {
  const Eigen::VectorXd strains = edgeStrains(r.V, r.U, E);
  EXPECT_LE(strains.maxCoeff(), s + 1e-9)
      << r.stopReason << " after " << r.iterations << " iterations, initial strain "
      << r.initialMaxStrain << ", " << r.flipRejections << " flip rejections";
  EXPECT_NEAR(strains.maxCoeff(), r.maxStrain, 1e-15);
  EXPECT_TRUE(r.converged);
  for (int v = 0; v < r.V.rows(); ++v)
    if (isBoundary[v]) ASSERT_TRUE(rowsBitwiseEqual(boundaryTarget, r.V, v)) << "vertex " << v;
  EXPECT_EQ(countFlips(U0, r.U, F), 0);
}

class RelaxPairPanel : public ::testing::TestWithParam<double> {};

TEST_P(RelaxPairPanel, ReachesTheStrainLimitOnAllEdges) {
  const PanelPair& s = panel();
  const double limit = GetParam();
  PairRelaxOptions o;
  o.maxStrain = limit;
  const PairRelaxResult r = relaxPair(s.V, s.U, s.F, s.V, s.topo.isBoundaryVertex, o);
  expectValidPair(r, s.V, s.topo.isBoundaryVertex, s.U, s.F, s.topo.edges, limit);
  EXPECT_GT(r.initialMaxStrain, limit);
  EXPECT_LE(r.energy, r.initialEnergy);
}

INSTANTIATE_TEST_SUITE_P(Limits, RelaxPairPanel, ::testing::Values(0.01, 0.05, 0.10));

TEST(RelaxPair, Deterministic) {
  const PanelPair& s = panel();
  PairRelaxOptions o;
  o.maxStrain = 0.02;
  const PairRelaxResult a = relaxPair(s.V, s.U, s.F, s.V, s.topo.isBoundaryVertex, o);
  const PairRelaxResult b = relaxPair(s.V, s.U, s.F, s.V, s.topo.isBoundaryVertex, o);
  ASSERT_EQ(a.V.rows(), b.V.rows());
  EXPECT_EQ(std::memcmp(a.V.data(), b.V.data(), sizeof(double) * a.V.size()), 0);
  EXPECT_EQ(std::memcmp(a.U.data(), b.U.data(), sizeof(double) * a.U.size()), 0);
  EXPECT_EQ(a.iterations, b.iterations);
}

// The panel's pattern wrapped isometrically on a cylinder is developable (up to chord error);
// perturb M's interior and D at random, keep the wrapped boundary as P's boundary.
TEST(RelaxPair, PerturbedDevelopableCase) {
  const PanelPair& s = panel();
  const Eigen::RowVector2d lo = s.U.colwise().minCoeff(), hi = s.U.colwise().maxCoeff();
  const double R = 0.5 * (hi(0) - lo(0));
  MatrixX3d wrapped(s.U.rows(), 3);
  for (int v = 0; v < s.U.rows(); ++v) {
    const double t = (s.U(v, 0) - lo(0)) / R;
    wrapped.row(v) << R * std::sin(t), s.U(v, 1), R * (1 - std::cos(t));
  }
  const Eigen::VectorXd h = shortestEdge(s.U, s.topo.edges);
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> unit(-1, 1);
  MatrixX3d V = wrapped;
  for (int v : s.topo.interiorVertices)
    V.row(v) += 0.2 * h(v) * Eigen::RowVector3d(unit(rng), unit(rng), unit(rng));
  const MatrixX2d U = perturbPattern(s.U, s.F, s.topo.edges, 0.1, 19);
  ASSERT_EQ(countFlips(s.U, U, s.F), 0);
  for (double limit : {0.01, 0.05}) {
    PairRelaxOptions o;
    o.maxStrain = limit;
    const PairRelaxResult r = relaxPair(V, U, s.F, wrapped, s.topo.isBoundaryVertex, o);
    EXPECT_GT(r.initialMaxStrain, limit);
    expectValidPair(r, wrapped, s.topo.isBoundaryVertex, U, s.F, s.topo.edges, limit);
  }
}

}  // namespace
}  // namespace flatfit
