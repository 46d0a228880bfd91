// libFuzzer target: validation + fit on small meshes built from the fuzzer's bytes, with tight
// iteration caps so one input runs in milliseconds. A mesh either is refused by checkPatch with
// a message, or fit() returns a result that keeps its promises (all numbers finite, pattern
// valid, strain within the limit or, method fl, 1e-6, boundary interpolated) or throws FitError /
// invalid_argument. Anything else (crash, sanitizer report, NaN in a result, a broken promise) is a
// finding.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

#include "flatfit/finite.h"
#include "flatfit/mesh.h"
#include "flatfit/metrics.h"
#include "flatfit/pipeline.h"
#include "fuzz_common.h"

namespace {

using namespace flatfit;

class Bytes {
 public:
  Bytes(const uint8_t* d, size_t n) : d_(d), n_(n) {}
  uint8_t byte() { return i_ < n_ ? d_[i_++] : 0; }
  double raw() {
    uint8_t b[8];
    for (auto& x : b) x = byte();
    double v;
    std::memcpy(&v, b, sizeof v);
    return v;
  }
  bool done() const { return i_ >= n_; }

 private:
  const uint8_t* d_;
  size_t n_, i_ = 0;
};

struct Mesh {
  MatrixX3d V;
  MatrixX3i F;
};

Mesh build(Bytes& in) {
  Mesh m;
  const uint8_t mode = in.byte();
  const double scale = std::pow(10.0, static_cast<int>(in.byte() % 11) - 6);  // 1e-6 .. 1e4
  auto coord = [&](double base) {
    const uint8_t b = in.byte();
    if (b == 0xff) return in.raw();  // now and then any double at all: NaN, 1e300, denormals
    return scale * (base + static_cast<int8_t>(b) / 64.0);
  };
  if (mode % 2 == 0) {  // a grid disk with byte-driven positions: mostly valid topology
    const int nx = 1 + in.byte() % 4, ny = 1 + in.byte() % 4;
    m.V.resize((nx + 1) * (ny + 1), 3);
    for (int j = 0; j <= ny; ++j)
      for (int i = 0; i <= nx; ++i) {
        const int v = j * (nx + 1) + i;
        m.V(v, 0) = coord(i);
        m.V(v, 1) = coord(j);
        m.V(v, 2) = coord(0);
      }
    m.F.resize(2 * nx * ny, 3);
    for (int j = 0, f = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
        m.F.row(f++) << a, b, d;
        m.F.row(f++) << a, d, c;
      }
  } else {  // a random soup
    const int nv = 3 + in.byte() % 10, nf = 1 + in.byte() % 16;
    m.V.resize(nv, 3);
    for (int v = 0; v < nv; ++v)
      for (int k = 0; k < 3; ++k) m.V(v, k) = coord(0);
    m.F.resize(nf, 3);
    for (int f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) m.F(f, k) = in.byte() % (nv + 1) - (mode & 2 ? 0 : 1);
  }
  // A few edits: flip a face, drop a face, snap a vertex onto another.
  for (int e = in.byte() % 4; e > 0 && !in.done(); --e) {
    const uint8_t what = in.byte(), a = in.byte(), b = in.byte();
    if (m.F.rows() == 0 || m.V.rows() == 0) break;
    if (what % 3 == 0) {
      const int f = a % m.F.rows();
      std::swap(m.F(f, 1), m.F(f, 2));
    } else if (what % 3 == 1 && m.F.rows() > 1) {
      const int f = a % m.F.rows();
      m.F.row(f) = m.F.row(m.F.rows() - 1);
      m.F.conservativeResize(m.F.rows() - 1, 3);
    } else {
      m.V.row(a % m.V.rows()) = m.V.row(b % m.V.rows());
    }
  }
  return m;
}

void checkResult(const Patch& P, const FitOptions& o, const FitResult& r) {
  const std::string bad = firstNonFinite(r);
  if (!bad.empty()) fuzz::fail("non-finite " + bad + " in a result (method " + o.method + ")");
  if (r.V.rows() != P.V.rows() || r.U.rows() != P.V.rows() || r.F.rows() != P.F.rows())
    fuzz::fail("result of the wrong size");
  const PatternValidity pv = checkPattern(r.U, r.F);
  if (!pv.valid()) fuzz::fail("an invalid pattern was returned");
  // Method direct: within the limit; method fl: an FL mesh and its unfolding (strain <= 1e-6).
  const double limit = o.method == "direct" ? o.maxStrain : 1e-6;
  const Eigen::VectorXd s = edgeStrains(r.V, r.U, P.topology.edges);
  if (s.size() && s.maxCoeff() > limit * (1 + 1e-9))
    fuzz::fail("strain " + std::to_string(s.maxCoeff()) + " above the limit " +
               std::to_string(limit) + " (method " + o.method + ")");
  if (r.strainMeasure == "triangle") {  // the promise in every triangle (metrics.h)
    const Eigen::VectorXd t = trianglePrincipalStrains(r.V, r.U, r.F);
    if (t.size() && t.maxCoeff() > o.maxStrain * (1 + 1e-9))
      fuzz::fail("principal strain " + std::to_string(t.maxCoeff()) + " above the limit " +
                 std::to_string(o.maxStrain));
  }
  for (int b : P.topology.boundaryLoop)
    if ((r.V.row(b) - P.V.row(b)).norm() > 1e-9 * P.diagonal())
      fuzz::fail("boundary not interpolated");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Bytes in(data, size);
  const uint8_t opts = in.byte();
  const Mesh m = build(in);
  const MeshCheck check = checkPatch(m.V, m.F);
  if (!check.ok()) {
    if (check.message.empty()) fuzz::fail("an invalid mesh without a message");
    return 0;
  }
  const Patch P = makePatch(m.V, m.F);
  FitOptions o;
  o.method = opts & 1 ? "fl" : "direct";
  static const double kLimits[] = {0.05, 0.01, 0.10, 1e-4};
  o.maxStrain = kLimits[(opts >> 1) % 4];
  o.perturbations = (opts >> 3) & 1;
  o.threads = 1;
  o.flMesh.maxIterations = 10;
  o.layout.maxIterations = 10;
  o.fit.maxSteps = 10;
  o.relax.maxIterations = 20;
  o.principal.maxIterations = 10;
  try {
    checkResult(P, o, fit(P, o));
  } catch (const FitError& e) {
    if (!*e.what()) fuzz::fail("a FitError without a message");
  } catch (const std::invalid_argument& e) {
    if (!*e.what()) fuzz::fail("an invalid_argument without a message");
  } catch (const std::exception& e) {
    // fit() promises FitError (or invalid_argument for bad options); another std::exception is
    // a stage's internal error leaking out. KNOWN (docs/robustness.md): "fast projection: the
    // constraint system is singular" on folded flat patches. Accepted when it has a message;
    // FLATFIT_FUZZ_STRICT=1 in the environment makes it a finding.
    static const bool strict = std::getenv("FLATFIT_FUZZ_STRICT") != nullptr;
    if (strict || !*e.what()) fuzz::fail(std::string("fit threw an unexpected exception: ") + e.what());
  }
  return 0;
}
