#include "flatfit/constrained_fit.h"

#include <Eigen/Geometry>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <vector>

#include "flatfit/boundary_contact.h"
#include "flatfit/closest_point.h"
#include "flatfit/metrics.h"
#include "flatfit/triangle_map.h"
#include "flatfit/woven_strain.h"

namespace flatfit {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kEdgeDofs = 10;  // v_i (3), v_j (3), u_i (2), u_j (2)
// f below which the solve does not start or stops: M within 1e-3 mean edge lengths of P (RMS),
// far below anything a cutter or a renderer shows (the sleeve at 5 %: E / diagonal 6e-6).
constexpr double kNegligibleFit = 1e-6;

class Solver {
 public:
  Solver(const Patch& P, const ClosestPointQuery& onP, const MatrixX3d& V, const MatrixX2d& U,
         const ConstrainedFitOptions& options)
      : P_(P),
        onP_(onP),
        o_(options),
        V_(V),
        U_(U),
        limit_((1 - options.margin) * options.maxStrain),
        contact_(P.topology.boundaryLoop, U, options.contactWeight) {
    const int n = P.numVertices();
    const auto& interior = P.topology.interiorVertices;
    mIndex_.assign(n, -1);
    for (std::size_t k = 0; k < interior.size(); ++k) mIndex_[interior[k]] = static_cast<int>(k);
    numDofs_ = 3 * static_cast<int>(interior.size()) + 2 * n;

    // Fit weights: vertex areas of M0 over (total area * l^2), l the mean edge length in D.
    const double meanLength = meanEdgeLength(U, P.topology.edges);
    weight_ = Eigen::VectorXd::Zero(n);
    double total = 0;
    for (int f = 0; f < P.numFaces(); ++f) {
      const Eigen::Vector3d a = V.row(P.F(f, 1)) - V.row(P.F(f, 0));
      const Eigen::Vector3d b = V.row(P.F(f, 2)) - V.row(P.F(f, 0));
      const double area = 0.5 * a.cross(b).norm();
      total += area;
      for (int k = 0; k < 3; ++k) weight_[P.F(f, k)] += area / 3;
    }
    weight_ /= std::max(total * meanLength * meanLength, std::numeric_limits<double>::min());

    sign_.resize(P.numFaces());
    minArea_.resize(P.numFaces());
    for (int f = 0; f < P.numFaces(); ++f) {
      const double a = patternSignedArea(U, P.F, f);
      sign_[f] = a < 0 ? -1 : 1;
      minArea_[f] = 1e-3 * std::abs(a);
      area0_.push_back(std::abs(a));
    }
    buildPattern();
    edgeLimit_.assign(P.topology.numEdges(), limit_);
    if (!options.heldEdges.empty()) {
      std::map<std::pair<int, int>, int> edgeOf;
      const MatrixX2i& E = P.topology.edges;
      for (int e = 0; e < E.rows(); ++e) edgeOf[std::minmax(E(e, 0), E(e, 1))] = e;
      for (const auto& h : options.heldEdges) {
        const auto it = edgeOf.find(std::minmax(h[0], h[1]));
        if (it == edgeOf.end() || mIndex_[h[0]] >= 0 || mIndex_[h[1]] >= 0)
          throw std::invalid_argument("fitWithinStrain: a held edge must be an edge between two boundary vertices");
        edgeLimit_[it->second] = std::min(limit_, (1 - options.margin) * options.heldStrain);
      }
    }
  }

  ConstrainedFitResult run(const Progress& progress) {
    ConstrainedFitResult r;
    const Eigen::VectorXd strain0 = edgeStrains(V_, U_, P_.topology.edges);
    if (strain0.size() && !(strain0.maxCoeff() < limit_))
      throw std::invalid_argument("fitWithinStrain: the input's max strain is not below the margin");
    for (int e = 0; e < P_.topology.numEdges(); ++e)
      if (!(std::abs(edgeSigma(V_, U_, e)) < edgeLimit_[e]))
        throw std::invalid_argument("fitWithinStrain: a held edge of the input is not below its margin");
    if (o_.principal && !(trianglePrincipalStrains(V_, U_, P_.F).maxCoeff() < limit_))
      throw std::invalid_argument("fitWithinStrain: the input's max principal strain is not below the margin");
    if (o_.woven.enabled() && !(wovenBarrier(V_, U_) < kInf))
      throw std::invalid_argument("fitWithinStrain: the input is not within the woven limits' margin");
    updateClosestPoints();
    r.initialFit = fitEnergy(V_);
    r.stopReason = "done";
    if (P_.topology.interiorVertices.empty() || !(r.initialFit > kNegligibleFit)) {
      r.stopReason = "no_freedom";
      return finish(r);
    }
    const double edges = static_cast<double>(P_.topology.numEdges());
    double t = 2 * edges / r.initialFit;
    const int total = o_.stages * o_.iterationsPerStage;
    for (int stage = 0; stage < o_.stages; ++stage, t *= o_.tGrowth) {
      for (int it = 0; it < o_.iterationsPerStage; ++it) {
        progress.report("constrained_fit", static_cast<double>(stage * o_.iterationsPerStage + it) / total);
        if (r.iterations > 0) updateClosestPoints();
        const double before = objective(V_, U_, t);
        if (fitEnergy(V_) < kNegligibleFit) return finish(r);
        const double after = step(t, before);
        if (!(after < before)) {
          if (stage == o_.stages - 1) r.stopReason = "stalled";
          break;
        }
        ++r.iterations;
        if (before - after < o_.relativeTolerance * std::abs(before)) break;
      }
    }
    return finish(r);
  }

 private:
  ConstrainedFitResult finish(ConstrainedFitResult& r) {
    r.fit = fitEnergy(V_);
    r.V = V_;
    r.U = U_;
    const Eigen::VectorXd strain = edgeStrains(V_, U_, P_.topology.edges);
    r.maxStrain = strain.size() ? strain.maxCoeff() : 0;
    r.maxPrincipalStrain = P_.numFaces() ? trianglePrincipalStrains(V_, U_, P_.F).maxCoeff() : 0;
    return r;
  }

  void updateClosestPoints() {
    closest_ = onP_.queryAll(V_, o_.threads, closest_);
    const std::vector<ClosestPoint>& cp = closest_;
    target_.resize(cp.size());
    normal_.resize(cp.size());
    for (std::size_t p = 0; p < cp.size(); ++p) {
      target_[p] = cp[p].point;
      normal_[p] = cp[p].normal;
    }
    reference_.resize(P_.numFaces());
    for (int f = 0; f < P_.numFaces(); ++f)
      reference_[f] = (normal_[P_.F(f, 0)] + normal_[P_.F(f, 1)] + normal_[P_.F(f, 2)]).normalized();
    // The guarded triangles: those facing like P now (the reference moves with the closest
    // points, so the current state always passes the guard).
    upright_.resize(P_.numFaces());
    for (int f = 0; f < P_.numFaces(); ++f) upright_[f] = triangleNormal(V_, P_.F, f).dot(reference_[f]) > 0;
  }

  double fitEnergy(const MatrixX3d& V) const {
    double f = 0;
    for (int p : P_.topology.interiorVertices) {
      const double d = (V.row(p).transpose() - target_[p]).dot(normal_[p]);
      f += weight_[p] * d * d;
    }
    return f;
  }

  // The barrier's strain of edge e: its 3D length over its pattern length, minus 1.
  double edgeSigma(const MatrixX3d& V, const MatrixX2d& U, int e) const {
    const MatrixX2i& E = P_.topology.edges;
    return (V.row(E(e, 0)) - V.row(E(e, 1))).norm() / (U.row(E(e, 0)) - U.row(E(e, 1))).norm() - 1;
  }

  // t f + barrier; +inf outside the limit or with a flipped (or collapsing) triangle of D.
  double objective(const MatrixX3d& V, const MatrixX2d& U, double t) const {
    for (int f = 0; f < P_.numFaces(); ++f)
      if (!(sign_[f] * patternSignedArea(U, P_.F, f) > minArea_[f])) return kInf;
    for (int f = 0; f < P_.numFaces(); ++f)
      if (upright_[f] && !(triangleNormal(V, P_.F, f).dot(reference_[f]) > 0)) return kInf;
    const MatrixX2i& E = P_.topology.edges;
    double barrier = 0;
    for (int e = 0; e < E.rows(); ++e) {
      const double sigma = edgeSigma(V, U, e);
      if (!(std::abs(sigma) < edgeLimit_[e])) return kInf;
      barrier -= std::log1p(-sigma * sigma / (edgeLimit_[e] * edgeLimit_[e]));
    }
    if (o_.principal) {
      const double hi2 = (1 + limit_) * (1 + limit_), lo2 = (1 - limit_) * (1 - limit_);
      for (int f = 0; f < P_.numFaces(); ++f) {
        const TriangleMap m = triangleMap(V, U, P_.F(f, 0), P_.F(f, 1), P_.F(f, 2));
        for (double lambda : m.lambda) {
          if (!(lambda > lo2 && lambda < hi2)) return kInf;
          barrier -= std::log((hi2 - lambda) * (lambda - lo2) / (hi2 - 1) / (1 - lo2));
        }
      }
    }
    if (o_.woven.enabled()) barrier += wovenBarrier(V, U);
    return t * fitEnergy(V) + barrier + shapeEnergy(U) + foldEnergy(V) + contact_.value(U);
  }

  // The woven limits' bounds: (1 - margin) times each limit (shear in radians; 0: none).
  std::array<double, 3> wovenBand() const {
    std::array<double, 3> b = wovenBounds(o_.woven);
    for (double& x : b) x *= 1 - o_.margin;
    return b;
  }

  // sum over triangles and set limits of -log(1 - x^2 / b^2); +inf outside a bound.
  double wovenBarrier(const MatrixX3d& V, const MatrixX2d& U) const {
    const std::array<double, 3> band = wovenBand();
    double barrier = 0;
    for (int f = 0; f < P_.numFaces(); ++f) {
      const WovenValues w = wovenValues(triangleMap(V, U, P_.F(f, 0), P_.F(f, 1), P_.F(f, 2)), o_.woven.grainDegrees, false);
      if (!w.valid) return kInf;
      for (int k = 0; k < 3; ++k) {
        if (!(band[k] > 0)) continue;
        if (!(std::abs(w.x[k]) < band[k])) return kInf;
        barrier -= std::log1p(-w.x[k] * w.x[k] / (band[k] * band[k]));
      }
    }
    return barrier;
  }

  // The woven barrier's gradient and Gauss-Newton Hessian phi''(x) grad x grad x^T, into g and H.
  void addWovenBarrier(Eigen::VectorXd& g) {
    const std::array<double, 3> band = wovenBand();
    for (int f = 0; f < P_.numFaces(); ++f) {
      const std::array<int, 15> dofs = faceDofs(f);
      const WovenValues w = wovenValues(triangleMap(V_, U_, P_.F(f, 0), P_.F(f, 1), P_.F(f, 2)), o_.woven.grainDegrees, true);
      for (int k = 0; k < 3; ++k) {
        if (!(band[k] > 0)) continue;
        // phi(x) = -log(1 - x^2 / b^2): phi' = 2 x / (b^2 - x^2), phi'' = 2 (b^2 + x^2) / (b^2 - x^2)^2.
        const double b2 = band[k] * band[k], x = w.x[k], gap = b2 - x * x;
        addFaceTerm(dofs, 2 * x / gap, 2 * (b2 + x * x) / (gap * gap), w.g[k], g);
      }
    }
  }

  // The 15 unknowns of triangle f: M's corners (-1 where fixed: the boundary), then D's.
  std::array<int, 15> faceDofs(int f) const {
    const int nInt3 = 3 * static_cast<int>(P_.topology.interiorVertices.size());
    std::array<int, 15> dofs{};
    for (int k = 0; k < 3; ++k) {
      const int v = P_.F(f, k);
      for (int i = 0; i < 3; ++i) dofs[3 * k + i] = mIndex_[v] < 0 ? -1 : 3 * mIndex_[v] + i;
      for (int i = 0; i < 2; ++i) dofs[9 + 2 * k + i] = nInt3 + 2 * v + i;
    }
    return dofs;
  }

  // A triangle's term d1 grad into g and d2 grad grad^T into H, at its unknowns.
  void addFaceTerm(const std::array<int, 15>& dofs, double d1, double d2, const Vector15d& grad, Eigen::VectorXd& g) {
    for (int a = 0; a < 15; ++a) {
      if (dofs[a] < 0) continue;
      g[dofs[a]] += d1 * grad[a];
      for (int b = 0; b < 15; ++b)
        if (dofs[b] >= 0 && dofs[a] >= dofs[b]) entry(dofs[a], dofs[b]) += d2 * grad[a] * grad[b];
    }
  }

  // The principal-strain barrier's gradient and Gauss-Newton Hessian, psi''(lambda) grad
  // lambda grad lambda^T per eigenvalue (positive semi-definite), into g and H.
  void addPrincipalBarrier(Eigen::VectorXd& g) {
    const double hi2 = (1 + limit_) * (1 + limit_), lo2 = (1 - limit_) * (1 - limit_);
    for (int f = 0; f < P_.numFaces(); ++f) {
      const std::array<int, 15> dofs = faceDofs(f);
      const TriangleMap m = triangleMap(V_, U_, P_.F(f, 0), P_.F(f, 1), P_.F(f, 2));
      for (int k = 0; k < 2; ++k) {
        const double up = hi2 - m.lambda[k], down = m.lambda[k] - lo2;
        addFaceTerm(dofs, 1 / up - 1 / down, 1 / (up * up) + 1 / (down * down), m.chain(m.dLambda(k)), g);
      }
    }
  }

  // sum_f mu (log(A_f / A_f0))^2 over D's triangles: keeps triangles from collapsing in M and D
  // together, a motion the strain cannot see.
  double shapeEnergy(const MatrixX2d& U) const {
    double e = 0;
    for (int f = 0; f < P_.numFaces(); ++f) {
      const double l = std::log(sign_[f] * patternSignedArea(U, P_.F, f) / area0_[f]);
      e += o_.shapeWeight * l * l;
    }
    return e;
  }

  // cos of the angle between triangle f of M and its reference normal.
  double facing(const MatrixX3d& V, int f) const {
    const Eigen::Vector3d n = triangleNormal(V, P_.F, f);
    return n.dot(reference_[f]) / n.norm();
  }

  // -nu sum_f log(facing) over the guarded triangles: a barrier against folding M.
  double foldEnergy(const MatrixX3d& V) const {
    double e = 0;
    for (int f = 0; f < P_.numFaces(); ++f)
      if (upright_[f]) e -= o_.foldWeight * std::log(facing(V, f));
    return e;
  }

  // Dofs of edge e's 10 variables (-1: M's boundary, fixed).
  std::array<int, kEdgeDofs> edgeDofs(int e) const {
    std::array<int, kEdgeDofs> d{};
    const int nInt3 = 3 * static_cast<int>(P_.topology.interiorVertices.size());
    for (int end = 0; end < 2; ++end) {
      const int v = P_.topology.edges(e, end);
      for (int k = 0; k < 3; ++k) d[3 * end + k] = mIndex_[v] < 0 ? -1 : 3 * mIndex_[v] + k;
      for (int k = 0; k < 2; ++k) d[6 + 2 * end + k] = nInt3 + 2 * v + k;
    }
    return d;
  }

  // The lower triangle of every edge block, plus the diagonal; slots_ maps each edge's
  // (a, b) entry (a >= b by dof) to its place in H's value array.
  void buildPattern() {
    const int numEdges = P_.topology.numEdges();
    std::vector<Eigen::Triplet<double>> triplets;
    triplets.reserve(static_cast<std::size_t>(numEdges) * 55 + numDofs_);
    for (int i = 0; i < numDofs_; ++i) triplets.emplace_back(i, i, 0.0);
    for (int e = 0; e < numEdges; ++e) {
      const auto d = edgeDofs(e);
      for (int a = 0; a < kEdgeDofs; ++a)
        for (int b = 0; b < kEdgeDofs; ++b)
          if (d[a] >= 0 && d[b] >= 0 && d[a] > d[b]) triplets.emplace_back(d[a], d[b], 0.0);
    }
    H_.resize(numDofs_, numDofs_);
    H_.setFromTriplets(triplets.begin(), triplets.end());
    H_.makeCompressed();
    diagSlot_.resize(numDofs_);
    for (int i = 0; i < numDofs_; ++i) diagSlot_[i] = slotOf(i, i);
    slots_.assign(static_cast<std::size_t>(numEdges) * kEdgeDofs * kEdgeDofs, -1);
    for (int e = 0; e < numEdges; ++e) {
      const auto d = edgeDofs(e);
      for (int a = 0; a < kEdgeDofs; ++a)
        for (int b = 0; b < kEdgeDofs; ++b)
          if (d[a] >= 0 && d[b] >= 0 && d[a] >= d[b])
            slots_[(static_cast<std::size_t>(e) * kEdgeDofs + a) * kEdgeDofs + b] = slotOf(d[a], d[b]);
    }
    ldlt_.analyzePattern(H_);
  }

  // Position of H's entry (row, col), row >= col, in its value array.
  int slotOf(int row, int col) const {
    const int* begin = H_.innerIndexPtr() + H_.outerIndexPtr()[col];
    const int* end = H_.innerIndexPtr() + H_.outerIndexPtr()[col + 1];
    return static_cast<int>(std::lower_bound(begin, end, row) - H_.innerIndexPtr());
  }
  double& entry(int row, int col) { return H_.valuePtr()[slotOf(row, col)]; }

  // One damped Gauss-Newton step with line search; returns the new objective (>= `before` when
  // no step was accepted, and then nothing moved).
  double step(double t, double before) {
    const auto& interior = P_.topology.interiorVertices;
    const MatrixX2i& E = P_.topology.edges;
    Eigen::VectorXd g = Eigen::VectorXd::Zero(numDofs_);
    std::fill(H_.valuePtr(), H_.valuePtr() + H_.nonZeros(), 0.0);
    double* h = H_.valuePtr();
    for (int p : interior) {
      const int base = 3 * mIndex_[p];
      const Eigen::Vector3d& n = normal_[p];
      const double w = 2 * t * weight_[p];
      const double d = (V_.row(p).transpose() - target_[p]).dot(n);
      for (int a = 0; a < 3; ++a) {
        g[base + a] += w * d * n[a];
        for (int b = 0; b <= a; ++b) entry(base + a, base + b) += w * n[a] * n[b];
      }
    }
    for (int e = 0; e < E.rows(); ++e) {
      const int i = E(e, 0), j = E(e, 1);
      const Eigen::Vector3d e3 = V_.row(i) - V_.row(j);
      const Eigen::Vector2d e2 = U_.row(i) - U_.row(j);
      const double l3 = e3.norm(), l2 = e2.norm();
      const double sigma = l3 / l2 - 1;
      const double s2 = edgeLimit_[e] * edgeLimit_[e];
      const double gap = s2 - sigma * sigma;
      const double d1 = 2 * sigma / gap;                              // phi'(sigma)
      const double d2 = 2 * (s2 + sigma * sigma) / (gap * gap);       // phi''(sigma)
      Eigen::Matrix<double, kEdgeDofs, 1> grad;                       // grad sigma
      const Eigen::Vector3d dv = e3 / (l3 * l2);
      const Eigen::Vector2d du = -(l3 / (l2 * l2 * l2)) * e2;
      grad << dv, -dv, du, -du;
      // phi'' g g^T plus the positive semi-definite parts of phi' grad^2 sigma: the 3D length's
      // curvature where the edge is stretched (phi' > 0), the 2D length's where it is
      // compressed, and the 1 / |u| term along the 2D edge where stretched.
      Eigen::Matrix<double, kEdgeDofs, kEdgeDofs> K = d2 * grad * grad.transpose();
      const Eigen::Vector3d n3 = e3 / l3;
      const Eigen::Vector2d n2 = e2 / l2;
      const Eigen::Matrix3d A =
          d1 > 0 ? Eigen::Matrix3d(d1 / (l3 * l2) * (Eigen::Matrix3d::Identity() - n3 * n3.transpose()))
                 : Eigen::Matrix3d::Zero();
      const double c = l3 / (l2 * l2 * l2);
      const Eigen::Matrix2d B = d1 < 0 ? Eigen::Matrix2d(-d1 * c * (Eigen::Matrix2d::Identity() - n2 * n2.transpose()))
                                       : Eigen::Matrix2d(2 * d1 * c * n2 * n2.transpose());
      K.block<3, 3>(0, 0) += A;
      K.block<3, 3>(3, 3) += A;
      K.block<3, 3>(0, 3) -= A;
      K.block<3, 3>(3, 0) -= A;
      K.block<2, 2>(6, 6) += B;
      K.block<2, 2>(8, 8) += B;
      K.block<2, 2>(6, 8) -= B;
      K.block<2, 2>(8, 6) -= B;
      const auto dofs = edgeDofs(e);
      const int* slot = &slots_[static_cast<std::size_t>(e) * kEdgeDofs * kEdgeDofs];
      for (int a = 0; a < kEdgeDofs; ++a) {
        if (dofs[a] < 0) continue;
        g[dofs[a]] += d1 * grad[a];
        for (int b = 0; b < kEdgeDofs; ++b)
          if (slot[a * kEdgeDofs + b] >= 0) h[slot[a * kEdgeDofs + b]] += K(a, b);
      }
    }
    if (o_.principal) addPrincipalBarrier(g);
    if (o_.woven.enabled()) addWovenBarrier(g);
    if (o_.foldWeight > 0) {
      for (int f = 0; f < P_.numFaces(); ++f) {
        if (!upright_[f]) continue;
        const int a = P_.F(f, 0), b = P_.F(f, 1), c = P_.F(f, 2);
        const Eigen::Vector3d ab = V_.row(b) - V_.row(a), ac = V_.row(c) - V_.row(a);
        const Eigen::Vector3d n = ab.cross(ac);
        const double len = n.norm();
        const Eigen::Vector3d nh = n / len, r = reference_[f];
        const double cosine = nh.dot(r);
        // d(n . r) and d|n| with respect to b and c (a: minus their sum).
        const Eigen::Vector3d dNrB = ac.cross(r), dNrC = r.cross(ab);
        const Eigen::Vector3d dLenB = ac.cross(nh), dLenC = nh.cross(ab);
        Eigen::Matrix<double, 9, 1> grad;
        grad.segment<3>(3) = (dNrB - cosine * dLenB) / len;
        grad.segment<3>(6) = (dNrC - cosine * dLenC) / len;
        grad.segment<3>(0) = -grad.segment<3>(3) - grad.segment<3>(6);
        const double d1 = -o_.foldWeight / cosine, d2 = o_.foldWeight / (cosine * cosine);
        const int corner[3] = {a, b, c};
        for (int i = 0; i < 9; ++i) {
          if (mIndex_[corner[i / 3]] < 0) continue;
          const int ri = 3 * mIndex_[corner[i / 3]] + i % 3;
          g[ri] += d1 * grad[i];
          for (int j = 0; j < 9; ++j) {
            if (mIndex_[corner[j / 3]] < 0) continue;
            const int rj = 3 * mIndex_[corner[j / 3]] + j % 3;
            if (ri >= rj) entry(ri, rj) += d2 * grad[i] * grad[j];
          }
        }
      }
    }
    if (o_.shapeWeight > 0) {
      const int nInt3 = 3 * static_cast<int>(interior.size());
      for (int f = 0; f < P_.numFaces(); ++f) {
        const double area = sign_[f] * patternSignedArea(U_, P_.F, f);
        const double l = std::log(area / area0_[f]);
        // d area / d u_k = sign/2 * perp(u_{k+2} - u_{k+1}) (counter-clockwise corners)
        Eigen::Matrix<double, 6, 1> dA;
        for (int k = 0; k < 3; ++k) {
          const Eigen::Vector2d d = U_.row(P_.F(f, (k + 2) % 3)) - U_.row(P_.F(f, (k + 1) % 3));
          dA[2 * k] = -0.5 * sign_[f] * d.y();
          dA[2 * k + 1] = 0.5 * sign_[f] * d.x();
        }
        const Eigen::Matrix<double, 6, 1> dl = dA / area;
        for (int a = 0; a < 6; ++a) {
          const int ra = nInt3 + 2 * P_.F(f, a / 2) + a % 2;
          g[ra] += 2 * o_.shapeWeight * l * dl[a];
          for (int b = 0; b < 6; ++b) {
            const int rb = nInt3 + 2 * P_.F(f, b / 2) + b % 2;
            if (ra >= rb) entry(ra, rb) += 2 * o_.shapeWeight * dl[a] * dl[b];
          }
        }
      }
    }
    if (o_.contactWeight > 0) {
      const int nInt3 = 3 * static_cast<int>(interior.size());
      std::vector<Eigen::Matrix2d> block(U_.rows(), Eigen::Matrix2d::Zero());
      contact_.addDerivatives(U_, g, nInt3, block);
      for (int v = 0; v < U_.rows(); ++v) {
        const int r = nInt3 + 2 * v;
        entry(r, r) += block[v](0, 0);
        entry(r + 1, r) += block[v](1, 0);
        entry(r + 1, r + 1) += block[v](1, 1);
      }
    }
    double meanDiag = 0;
    for (int i = 0; i < numDofs_; ++i) meanDiag += h[diagSlot_[i]];
    meanDiag /= numDofs_;
    std::vector<double> diag(numDofs_);
    for (int i = 0; i < numDofs_; ++i) diag[i] = h[diagSlot_[i]];
    // Damping grows until a step is accepted (at most a few times), and shrinks after a full step.
    // (Reusing a factorisation for a second step, as relax.cpp does, halved the cost but left
    // worse results within the same step budget: the hemisphere at 1 % 0.079 -> 0.099, the
    // torso at 5 % 0.0019 -> 0.0065 E / diagonal.)
    for (int attempt = 0; attempt < 4; ++attempt) {
      for (int i = 0; i < numDofs_; ++i) h[diagSlot_[i]] = diag[i] + damping_ * meanDiag;
      ldlt_.factorize(H_);
      if (ldlt_.info() != Eigen::Success) {
        damping_ *= 10;
        continue;
      }
      const Eigen::VectorXd dx = -ldlt_.solve(g);
      const double value = lineSearch(dx, g.dot(dx), t, before);
      if (value < before) return value;
      damping_ *= 10;
    }
    return before;
  }

  // Backtracking from the full step dx (slope = g . dx); moves (V_, U_) and returns the new
  // objective, or returns `before` with nothing moved.
  double lineSearch(const Eigen::VectorXd& dx, double slope, double t, double before) {
    if (!(slope < 0)) return before;
    double alpha = 1;
    for (int k = 0; k < o_.maxLineSearchSteps; ++k, alpha *= 0.5) {
      MatrixX3d V = V_;
      MatrixX2d U = U_;
      apply(dx, alpha, V, U);
      const double value = objective(V, U, t);
      // The barrier sees the outline at the step's ends only; a step that carries a vertex
      // across a segment is rejected like one leaving the limit.
      if (value < kInf && value <= before + o_.armijo * alpha * slope &&
          !polygonSelfIntersects(U, P_.topology.boundaryLoop)) {
        V_ = std::move(V);
        U_ = std::move(U);
        damping_ = alpha == 1 ? std::max(damping_ / 3, 1e-9) : std::min(damping_ * 3, 1e3);
        return value;
      }
    }
    return before;
  }

  void apply(const Eigen::VectorXd& dx, double alpha, MatrixX3d& V, MatrixX2d& U) const {
    for (int p : P_.topology.interiorVertices)
      for (int k = 0; k < 3; ++k) V(p, k) += alpha * dx[3 * mIndex_[p] + k];
    const int nInt3 = 3 * static_cast<int>(P_.topology.interiorVertices.size());
    for (int v = 0; v < U.rows(); ++v)
      for (int k = 0; k < 2; ++k) U(v, k) += alpha * dx[nInt3 + 2 * v + k];
  }

  const Patch& P_;
  const ClosestPointQuery& onP_;
  ConstrainedFitOptions o_;
  MatrixX3d V_;
  MatrixX2d U_;
  double limit_;
  std::vector<double> edgeLimit_;  // the edge barrier's bound per edge (lower on held edges)
  BoundaryContact contact_;
  std::vector<int> mIndex_;
  int numDofs_ = 0;
  Eigen::VectorXd weight_;
  std::vector<int> sign_;
  std::vector<double> minArea_;
  std::vector<double> area0_;
  std::vector<ClosestPoint> closest_;  // of V_ at the last update (the next one's hints)
  std::vector<Eigen::Vector3d> target_, normal_, reference_;
  std::vector<char> upright_;
  Eigen::SparseMatrix<double> H_;
  std::vector<int> diagSlot_;
  std::vector<int> slots_;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt_;
  double damping_ = 1e-4;
};

}  // namespace

ConstrainedFitResult fitWithinStrain(const Patch& P, const ClosestPointQuery& onP,
                                     const MatrixX3d& V, const MatrixX2d& U,
                                     const ConstrainedFitOptions& options, const Progress& progress) {
  if (V.rows() != P.numVertices() || U.rows() != P.numVertices())
    throw std::invalid_argument("fitWithinStrain: V and U need one row per vertex of P");
  if (!(options.maxStrain > 0) || !(options.margin >= 0 && options.margin < 1))
    throw std::invalid_argument("fitWithinStrain: the strain limit must be > 0 and the margin in [0, 1)");
  for (int b : P.topology.boundaryLoop)
    if (V.row(b) != P.V.row(b))
      throw std::invalid_argument("fitWithinStrain: M's boundary must lie on P's boundary vertices");
  Solver solver(P, onP, V, U, options);
  return solver.run(progress);
}

}  // namespace flatfit
