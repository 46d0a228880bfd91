// Reliability under bad and awkward input (ISSUE 9): a corpus generated in code, and the promise
// that the library never crashes or hangs on it: every call either returns a result whose numbers
// are all finite and keep the pipeline's promises, or throws an exception with a message.
//
// Each case prints one "[robustness] | class | outcome |" line: docs/robustness.md is that table.
// The 1M-face patch only goes through validation and the readers here (its fit is a benchmark:
// bench/memory_bench.cpp).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include "flatfit/finite.h"
#include "flatfit/mesh.h"
#include "flatfit/mesh_io.h"
#include "flatfit/metrics.h"
#include "flatfit/pipeline.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

using test::grid;
using test::TriMesh;

void row(const std::string& name, const std::string& outcome) {
  std::printf("[robustness] | %s | %s |\n", name.c_str(), outcome.c_str());
  std::fflush(stdout);
}

std::string fmt(const char* f, double a, double b = 0, double c = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c);
  return buf;
}

std::string tempFile(const std::string& name) {
  std::string dir = ::testing::TempDir();
  if (dir.empty()) dir = "/tmp/";
  return dir + "flatfit_robust_" + name;
}

// --- generators ----------------------------------------------------------------------------

TriMesh scaled(TriMesh m, double s) {
  m.V *= s;
  return m;
}

// A cap of the sphere of radius r from the pole down to polar angle `theta`: a pole vertex, then
// `rings` rings of `segments` vertices. theta = pi/2 is a hemisphere.
TriMesh sphereCap(int rings, int segments, double theta, double r = 1.0) {
  TriMesh m;
  m.V.resize(1 + rings * segments, 3);
  m.V.row(0) << 0, 0, r;
  for (int i = 1; i <= rings; ++i)
    for (int j = 0; j < segments; ++j) {
      const double t = theta * i / rings, p = 2 * M_PI * j / segments;
      m.V.row(1 + (i - 1) * segments + j) << r * std::sin(t) * std::cos(p), r * std::sin(t) * std::sin(p),
          r * std::cos(t);
    }
  std::vector<Eigen::Vector3i> f;
  for (int j = 0; j < segments; ++j) f.emplace_back(0, 1 + j, 1 + (j + 1) % segments);
  for (int i = 1; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      const int a = 1 + (i - 1) * segments + j, b = 1 + (i - 1) * segments + (j + 1) % segments;
      const int c = a + segments, d = b + segments;
      f.emplace_back(a, c, d);
      f.emplace_back(a, d, b);
    }
  m.F.resize(f.size(), 3);
  for (std::size_t k = 0; k < f.size(); ++k) m.F.row(k) = f[k].transpose();
  return m;
}

// A closed UV sphere with one triangle of the south-pole fan removed: nearly closed, a tiny hole.
TriMesh sphereWithTinyHole(int rings, int segments) {
  TriMesh m = sphereCap(rings, segments, M_PI * (rings - 1.0) / rings);
  const int south = static_cast<int>(m.V.rows());
  m.V.conservativeResize(south + 1, 3);
  m.V.row(south) << 0, 0, -1;
  const int last = 1 + (rings - 1) * segments;
  const int keep = static_cast<int>(m.F.rows());
  m.F.conservativeResize(keep + segments - 1, 3);
  for (int j = 1; j < segments; ++j)  // j = 0 left out: the hole
    m.F.row(keep + j - 1) << last + j, south, last + (j + 1) % segments;
  return m;
}

// A fan of `n` triangles around a vertex lifted by `height`: one interior vertex when closed.
TriMesh fan(int n, double height, bool closed) {
  TriMesh m;
  const int rim = closed ? n : n + 1;
  m.V.resize(1 + rim, 3);
  m.V.row(0) << 0, 0, height;
  const double sweep = closed ? 2 * M_PI : 0.75 * 2 * M_PI;
  for (int j = 0; j < rim; ++j) {
    const double a = sweep * j / n;
    m.V.row(1 + j) << std::cos(a), std::sin(a), 0.1 * std::sin(3 * a);
  }
  m.F.resize(n, 3);
  for (int j = 0; j < n; ++j) m.F.row(j) << 0, 1 + j, 1 + (j + 1) % rim;
  return m;
}

// grid(n, n) wrapped on a cylinder, with a slit from the bottom boundary to the middle: the
// vertices along the slit are duplicated at exactly the same positions (still a disk).
TriMesh slitCylinder(int n) {
  TriMesh m = test::cylinderPiece(n, n, 0.6, 1.5);
  const int cut = n / 2, stride = n + 1;
  std::vector<int> copyOf(m.V.rows(), -1);
  for (int j = 0; j < n / 2; ++j) {  // column `cut`, rows 0 .. n/2 - 1 (the tip row n/2 stays)
    const int v = j * stride + cut;
    copyOf[v] = static_cast<int>(m.V.rows());
    m.V.conservativeResize(m.V.rows() + 1, 3);
    m.V.row(m.V.rows() - 1) = m.V.row(v);
  }
  // Faces of the cells right of the slit (column index >= cut) in the rows below the tip.
  for (int f = 0; f < m.F.rows(); ++f) {
    const int cell = f / 2, i = cell % n, j = cell / n;
    if (i == cut && j < n / 2)
      for (int k = 0; k < 3; ++k)
        if (copyOf[m.F(f, k)] >= 0) m.F(f, k) = copyOf[m.F(f, k)];
  }
  return m;
}

// grid(4, 4) lifted into a bump, plus one sliver triangle glued onto the bottom boundary edge
// 0-1, its apex `offset` (relative to the edge length) outside.
TriMesh withBoundarySliver(double offset) {
  TriMesh m = grid(4, 4);
  for (int v = 0; v < m.V.rows(); ++v) m.V(v, 2) = 0.2 * std::sin(M_PI * m.V(v, 0)) * std::sin(M_PI * m.V(v, 1));
  const Eigen::RowVector3d a = m.V.row(0), b = m.V.row(1);
  const int s = static_cast<int>(m.V.rows());
  m.V.conservativeResize(s + 1, 3);
  m.V.row(s) = 0.5 * (a + b) - Eigen::RowVector3d(0, offset * (b - a).norm(), 0);
  m.F.conservativeResize(m.F.rows() + 1, 3);
  m.F.row(m.F.rows() - 1) << 1, 0, s;  // edge 0->1 is used by the grid face: 1->0 here
  return m;
}

// A bent strip: grid(nx, ny) with y scaled by `aspect` (cells `aspect` times thinner than wide),
// bent along x into an arc.
TriMesh thinStrip(int nx, int ny, double aspect) {
  TriMesh m = grid(nx, ny);
  for (int v = 0; v < m.V.rows(); ++v) {
    const double t = m.V(v, 0);
    m.V.row(v) << std::sin(t), aspect * m.V(v, 1) * ny / nx, 1 - std::cos(t);
  }
  return m;
}

// A handle: a torus with one face removed has one boundary loop but genus 1 (V - E + F = -1).
TriMesh torusMinusFace(int n) {
  TriMesh m;
  m.V.resize(n * n, 3);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double u = 2 * M_PI * i / n, v = 2 * M_PI * j / n;
      m.V.row(i * n + j) << (2 + std::cos(v)) * std::cos(u), (2 + std::cos(v)) * std::sin(u), std::sin(v);
    }
  std::vector<Eigen::Vector3i> f;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const int a = i * n + j, b = ((i + 1) % n) * n + j, c = i * n + (j + 1) % n, d = ((i + 1) % n) * n + (j + 1) % n;
      f.emplace_back(a, b, d);
      f.emplace_back(a, d, c);
    }
  f.erase(f.begin());
  m.F.resize(f.size(), 3);
  for (std::size_t k = 0; k < f.size(); ++k) m.F.row(k) = f[k].transpose();
  return m;
}

// --- the fit harness ------------------------------------------------------------------------

FitOptions quick(const std::string& method = "direct") {
  FitOptions o;
  o.method = method;
  o.perturbations = 2;
  o.threads = 2;
  return o;
}

// Fits and checks every promise of a returned result; a FitError (or std::invalid_argument) is
// an allowed outcome as long as it says something. Returns the table's outcome text.
std::string fitOutcome(const Patch& P, const FitOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  FitResult r;
  try {
    r = fit(P, o);
  } catch (const FitError& e) {
    EXPECT_GT(std::string(e.what()).size(), 10u);
    return std::string("FitError: ") + e.what();
  } catch (const std::invalid_argument& e) {
    EXPECT_GT(std::string(e.what()).size(), 10u);
    return std::string("invalid_argument: ") + e.what();
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(firstNonFinite(r), "") << "a non-finite number reached the result";
  EXPECT_EQ(r.V.rows(), P.V.rows());
  EXPECT_EQ(r.U.rows(), P.V.rows());
  const PatternValidity pv = checkPattern(r.U, r.F);
  EXPECT_TRUE(pv.valid()) << pv.flipped << " flipped, " << pv.degenerate << " degenerate";
  const Eigen::VectorXd strain = edgeStrains(r.V, r.U, P.topology.edges);
  EXPECT_TRUE(strain.allFinite());
  const double maxStrain = strain.size() ? strain.maxCoeff() : 0.0;
  if (o.method == "direct") {
    EXPECT_LE(maxStrain, o.maxStrain * (1 + 1e-9));
    for (int b : P.topology.boundaryLoop) EXPECT_LE((r.V.row(b) - P.V.row(b)).norm(), 1e-9 * P.diagonal());
  }
  const double error = r.stages.empty() ? 0.0 : r.stages.back().error;
  return fmt("result: max strain %.3g %%, E/diag %.3g, ", 100 * maxStrain, error) +
         fmt("%.2f s", seconds) + (r.flConverged ? "" : " (FL stage not converged)");
}

// --- 1. every validation class ---------------------------------------------------------------

TEST(Robustness, EveryValidationClassIsRefusedWithAMessage) {
  std::vector<test::BadInput> cases = test::badInputs();
  cases.push_back({"empty", TriMesh{}});
  cases.push_back({"not_a_disk", torusMinusFace(8)});
  {
    TriMesh needle = withBoundarySliver(1e-13);  // apex inside round-off of the edge
    cases.push_back({"degenerate_face", needle});
  }
  {
    TriMesh closed = sphereWithTinyHole(6, 8);  // close the hole: a sphere
    closed.F.conservativeResize(closed.F.rows() + 1, 3);
    const int last = 1 + 5 * 8, south = static_cast<int>(closed.V.rows()) - 1;
    closed.F.row(closed.F.rows() - 1) << last, south, last + 1;
    cases.push_back({"closed", closed});
  }
  for (const auto& c : cases) {
    const MeshCheck check = checkPatch(c.mesh.V, c.mesh.F);
    EXPECT_EQ(problemName(check.problem), c.problem);
    EXPECT_FALSE(check.message.empty()) << c.problem;
    EXPECT_THROW(makePatch(c.mesh.V, c.mesh.F), MeshError) << c.problem;
    row("invalid: " + c.problem, std::string("refused (") + problemName(check.problem) + "): " + check.message);
  }
}

// --- 2. awkward but valid patches: result or message, never NaN ------------------------------

struct Awkward {
  std::string name;
  TriMesh mesh;
};

std::vector<Awkward> awkwardCorpus() {
  std::vector<Awkward> c;
  c.push_back({"near-degenerate sliver (apex 1e-8 of the edge off it)", withBoundarySliver(1e-8)});
  c.push_back({"duplicate vertices at one position (slit cylinder)", slitCylinder(8)});
  c.push_back({"tiny scale (cylinder piece x 1e-6)", scaled(test::cylinderPiece(8, 8, 0.6, 1.5), 1e-6)});
  c.push_back({"huge scale (cylinder piece x 1e4)", scaled(test::cylinderPiece(8, 8, 0.6, 1.5), 1e4)});
  c.push_back({"tiny scale cap (spherical cap x 1e-6)", scaled(sphereCap(5, 16, 0.6), 1e-6)});
  c.push_back({"huge scale cap (spherical cap x 1e4)", scaled(sphereCap(5, 16, 0.6), 1e4)});
  c.push_back({"extreme aspect ratio 1:50 (bent strip)", thinStrip(40, 2, 1.0 / 50)});
  c.push_back({"extreme aspect ratio 1:1e6 (bent strip)", thinStrip(8, 2, 1e-6)});
  c.push_back({"already flat (10x10 grid)", grid(10, 10)});
  c.push_back({"nearly closed, tiny hole (sphere minus one face)", sphereWithTinyHole(8, 12)});
  c.push_back({"hemisphere (8 rings x 24)", sphereCap(8, 24, M_PI / 2)});
  c.push_back({"single interior vertex (6-face cone)", fan(6, 0.4, true)});
  c.push_back({"three faces, no interior vertex", fan(3, 0.3, false)});
  {
    TriMesh one;
    one.V.resize(3, 3);
    one.V << 0, 0, 0, 1, 0, 0, 0, 1, 0.5;
    one.F.resize(1, 3);
    one.F << 0, 1, 2;
    c.push_back({"single triangle", one});
  }
  return c;
}

TEST(Robustness, AwkwardPatchesGiveAResultOrAMessageNeverNaN) {
  for (const auto& a : awkwardCorpus()) {
    SCOPED_TRACE(a.name);
    const MeshCheck check = checkPatch(a.mesh.V, a.mesh.F);
    ASSERT_TRUE(check.ok()) << check.message;
    const Patch P = makePatch(a.mesh.V, a.mesh.F);
    const std::string direct = fitOutcome(P, quick("direct"));
    const std::string fl = fitOutcome(P, quick("fl"));
    row(a.name + fmt(" (%.0f faces), direct 5 %%", P.numFaces()), direct);
    row(a.name + ", fl", fl);
  }
}

// Tight iteration caps make every solver stop early: the result is then refused or valid,
// never a half-finished state with NaN or broken promises.
TEST(Robustness, IterationCapsGiveAResultOrAMessage) {
  const Patch P = makePatch(sphereCap(5, 16, 0.9).V, sphereCap(5, 16, 0.9).F);
  struct Cap {
    const char* name;
    void (*set)(FitOptions&);
  };
  const Cap caps[] = {
      {"FL-mesh capped at 1 iteration", [](FitOptions& o) { o.flMesh.maxIterations = 1; }},
      {"layout capped at 0 ARAP iterations", [](FitOptions& o) { o.layout.maxIterations = 0; }},
      {"isometric fit capped at 1 step", [](FitOptions& o) { o.fit.maxSteps = 1; }},
      {"relaxation capped at 1 iteration", [](FitOptions& o) { o.relax.maxIterations = 1; }},
      {"every solver capped at 1 iteration", [](FitOptions& o) {
         o.flMesh.maxIterations = 1;
         o.layout.maxIterations = 1;
         o.fit.maxSteps = 1;
         o.relax.maxIterations = 1;
       }},
      {"strain limit 0.01 %", [](FitOptions& o) { o.maxStrain = 1e-4; }},
  };
  for (const Cap& cap : caps) {
    SCOPED_TRACE(cap.name);
    FitOptions o = quick();
    cap.set(o);
    row(std::string("spherical cap 160 faces, ") + cap.name, fitOutcome(P, o));
  }
}

TEST(Robustness, NonsenseOptionsAreRefused) {
  const Patch P = makePatch(grid(3, 3).V, grid(3, 3).F);
  const double bad[] = {std::nan(""), INFINITY, -0.05, 0.0, 1.0};
  for (double s : bad) {
    FitOptions o = quick();
    o.maxStrain = s;
    EXPECT_THROW(fit(P, o), std::invalid_argument) << s;
  }
  FitOptions o = quick();
  o.method = "magic";
  EXPECT_THROW(fit(P, o), std::invalid_argument);
  o = quick();
  o.perturbations = -1;
  EXPECT_THROW(fit(P, o), std::invalid_argument);
  row("options: strain limit NaN / Inf / -0.05 / 0 / 1, unknown method, -1 perturbations",
      "refused (std::invalid_argument), e.g. \"the strain limit must be between 0 and 1 (e.g. 0.05 for 5 %)\"");
}

// --- 3. a 1M-face patch through validation and the reader ------------------------------------

TEST(Robustness, MillionFacePatchValidatesAndReads) {
  const TriMesh m = grid(708, 707);  // 1,001,112 faces
  ASSERT_GE(m.F.rows(), 1000000);
  auto t0 = std::chrono::steady_clock::now();
  const MeshCheck check = checkPatch(m.V, m.F);
  EXPECT_TRUE(check.ok()) << check.message;
  const Patch P = makePatch(m.V, m.F);
  const double validate = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(P.numFaces(), m.F.rows());
  EXPECT_EQ(P.numVertices() - P.topology.numEdges() + P.numFaces(), 1);

  const std::string path = tempFile("million.obj");
  writeResultObj(path, m.V, MatrixX2d(), m.F);
  t0 = std::chrono::steady_clock::now();
  const MeshData d = readMesh(path);
  const double read = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(d.F.rows(), m.F.rows());
  EXPECT_EQ(d.F, m.F);
  EXPECT_LE((d.V - m.V).cwiseAbs().maxCoeff(), 0.0);
  std::remove(path.c_str());
  row(fmt("1M-face patch (%.0f faces, flat grid)", static_cast<double>(m.F.rows())),
      fmt("valid; checkPatch + makePatch %.2f s, OBJ read %.2f s (this machine, Release)", validate, read));
}

// --- 4. random and truncated files for the readers --------------------------------------------

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void writeAll(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// Valid files of every format, made by hand (the readers' job is the other direction).
std::vector<std::pair<std::string, std::string>> validFiles() {
  const TriMesh m = test::cylinderPiece(3, 3, 0.6, 1.5);
  std::vector<std::pair<std::string, std::string>> out;
  const std::string obj = tempFile("valid.obj");
  writeResultObj(obj, m.V, m.V.leftCols(2), m.F);
  out.emplace_back("obj", readAll(obj));
  std::ostringstream off, plyA, stlA;
  off << "OFF\n" << m.V.rows() << " " << m.F.rows() << " 0\n";
  plyA << "ply\nformat ascii 1.0\nelement vertex " << m.V.rows()
       << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << m.F.rows()
       << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (int v = 0; v < m.V.rows(); ++v) {
    off << m.V(v, 0) << " " << m.V(v, 1) << " " << m.V(v, 2) << "\n";
    plyA << m.V(v, 0) << " " << m.V(v, 1) << " " << m.V(v, 2) << "\n";
  }
  stlA << "solid t\n";
  for (int f = 0; f < m.F.rows(); ++f) {
    off << "3 " << m.F(f, 0) << " " << m.F(f, 1) << " " << m.F(f, 2) << "\n";
    plyA << "3 " << m.F(f, 0) << " " << m.F(f, 1) << " " << m.F(f, 2) << "\n";
    stlA << "facet normal 0 0 1\nouter loop\n";
    for (int k = 0; k < 3; ++k) stlA << "vertex " << m.V(m.F(f, k), 0) << " " << m.V(m.F(f, k), 1) << " " << m.V(m.F(f, k), 2) << "\n";
    stlA << "endloop\nendfacet\n";
  }
  stlA << "endsolid t\n";
  out.emplace_back("off", off.str());
  out.emplace_back("ply", plyA.str());
  out.emplace_back("stl", stlA.str());
  // Binary PLY and STL.
  std::string plyB = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(m.V.rows()) +
                     "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                     std::to_string(m.F.rows()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  auto put = [](std::string& s, const auto& x) { s.append(reinterpret_cast<const char*>(&x), sizeof x); };
  for (int v = 0; v < m.V.rows(); ++v)
    for (int k = 0; k < 3; ++k) put(plyB, static_cast<float>(m.V(v, k)));
  for (int f = 0; f < m.F.rows(); ++f) {
    put(plyB, static_cast<unsigned char>(3));
    for (int k = 0; k < 3; ++k) put(plyB, static_cast<int>(m.F(f, k)));
  }
  out.emplace_back("ply", plyB);
  std::string stlB(80, ' ');
  put(stlB, static_cast<std::uint32_t>(m.F.rows()));
  for (int f = 0; f < m.F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) put(stlB, 0.0f);
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) put(stlB, static_cast<float>(m.V(m.F(f, c), k)));
    put(stlB, static_cast<std::uint16_t>(0));
  }
  out.emplace_back("stl", stlB);
  return out;
}

struct ReadTally {
  int files = 0, read = 0, validPatch = 0, refused = 0;
  std::string firstMessage;
};

// Reads one file: any outcome but a crash, a hang or a non-std exception is fine; a returned
// mesh then goes through validation, which must not crash on whatever the reader let through.
void readOne(const std::string& path, ReadTally& t) {
  ++t.files;
  try {
    const MeshData d = readMesh(path);
    ++t.read;
    const MeshCheck c = checkPatch(d.V, d.F);
    if (c.ok()) {
      ++t.validPatch;
      (void)makePatch(d.V, d.F);
    } else {
      EXPECT_FALSE(c.message.empty());
    }
  } catch (const std::exception& e) {
    ++t.refused;
    EXPECT_GT(std::string(e.what()).size(), 5u) << path;
    if (t.firstMessage.empty()) t.firstMessage = e.what();
  }
}

std::string tallyText(const ReadTally& t) {
  std::ostringstream s;
  s << t.files << " files: " << t.read << " read (" << t.validPatch << " valid patches, "
    << t.read - t.validPatch << " refused by validation), " << t.refused << " refused by the reader";
  if (!t.firstMessage.empty()) s << ", e.g. \"" << t.firstMessage << "\"";
  return s.str();
}

TEST(Robustness, TruncatedFilesNeverCrashTheReaders) {
  const auto files = validFiles();
  for (std::size_t i = 0; i < files.size(); ++i) {
    const auto& [ext, bytes] = files[i];
    const bool binary = bytes.find('\0') != std::string::npos || (ext == "stl" && bytes[0] == ' ');
    ReadTally t;
    const std::string path = tempFile("trunc." + ext);
    const std::size_t step = std::max<std::size_t>(1, bytes.size() / 60);
    // Every cut, the PLY header's too (OpenMesh's PLY reader hung on those: docs/robustness.md).
    for (std::size_t n = 0; n <= bytes.size(); n += step) {
      writeAll(path, bytes.substr(0, n));
      readOne(path, t);
    }
    writeAll(path, bytes);
    readOne(path, t);
    EXPECT_GE(t.validPatch, 1) << ext << ": the complete file must read as a valid patch";
    std::remove(path.c_str());
    row("truncated ." + ext + (binary ? " (binary)" : " (ascii)") + " at every " + std::to_string(step) +
            " bytes",
        tallyText(t));
  }
}

TEST(Robustness, RandomAndCorruptedFilesNeverCrashTheReaders) {
  std::mt19937 rng(7);
  const auto files = validFiles();
  for (const char* ext : {"obj", "ply", "off", "stl"}) {
    ReadTally t;
    const std::string path = tempFile(std::string("random.") + ext);
    for (int k = 0; k < 40; ++k) {
      std::string bytes(rng() % 600, '\0');
      for (auto& c : bytes) c = static_cast<char>(rng());
      if (k % 2 == 0) {  // a plausible header first, so the reader gets past its magic number
        const std::string head = std::string(ext) == "ply" ? "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                                             "property float y\nproperty float z\nend_header\n"
                                 : std::string(ext) == "off" ? "OFF\n"
                                 : std::string(ext) == "stl" ? "solid x\n" : "v ";
        bytes = head + bytes;
      }
      writeAll(path, bytes);
      readOne(path, t);
    }
    row(std::string("random bytes as .") + ext, tallyText(t));
    std::remove(path.c_str());
  }
  for (const auto& [ext, valid] : files) {
    ReadTally t;
    const std::string path = tempFile("flip." + ext);
    for (int k = 0; k < 40; ++k) {
      std::string bytes = valid;
      for (int j = 0; j < 4; ++j) bytes[rng() % bytes.size()] = static_cast<char>(rng());
      writeAll(path, bytes);
      readOne(path, t);
    }
    row("." + ext + " with 4 random bytes overwritten", tallyText(t));
    std::remove(path.c_str());
  }
  // Hand-made nasties: huge counts in headers, NaN text, index overflow.
  const std::pair<const char*, const char*> nasty[] = {
      {"off", "OFF\n2000000000 2000000000 0\n0 0 0\n"},
      {"off", "OFF\n3 2000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"},
      {"ply", "ply\nformat ascii 1.0\nelement vertex 2000000000\nproperty float x\nproperty float y\n"
              "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n"},
      {"ply", "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
              "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"},
      {"stl", "\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0"
              "\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\xff\xff\xff\x7f"},
      {"obj", "v nan 0 0\nv 0 inf 0\nv 1 1 1\nf 1 2 3\n"},
      {"obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n"},
      {"obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -9\n"},
      {"obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/99/2 2/-7 3//\n"},
      {"obj", "v 1e400 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"},
  };
  ReadTally t;
  int k = 0;
  for (const auto& [ext, text] : nasty) {
    const std::string path = tempFile("nasty" + std::to_string(k++) + "." + ext);
    std::string bytes = text;
    if (std::string(ext) == "stl") bytes.assign(text, 84);
    writeAll(path, bytes);
    readOne(path, t);
    std::remove(path.c_str());
  }
  row("hand-made nasties (PLY vertex count 2e9, OFF counts 2e9, missing binary body, NaN/Inf/1e400 "
      "text, index overflow, bad vt refs)",
      tallyText(t));
}

// Found by read_mesh_fuzz when PLY went through OpenMesh 9.0 (docs/robustness.md, problem 1): a
// .ply whose header has no end_header line, e.g. the 20 bytes "ply\nformat ascii 1.0" (any
// truncated PLY download), made _PLYReader_::can_u_read loop for ever. FIXED: PLY is read by
// flatfit's own reader (native/src/ply_reader.cpp), which says "no end_header line".
TEST(Robustness, TruncatedPlyHeaderDoesNotHang) {
  const std::string path = tempFile("hang.ply");
  writeAll(path, "ply\nformat ascii 1.0");
  try {
    readMesh(path);
    ADD_FAILURE() << "read without complaint";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no end_header line"), std::string::npos) << e.what();
  }
  std::remove(path.c_str());
}

// Problem 3: an OFF header that promises more vertices (or faces) than the file holds, e.g.
// "OFF\n2000000000 2000000000 0\n0 0 0\n", made OpenMesh 9.0's OFF reader add 2e9 vertices past
// the end of the file (1 GB after 20 s); the 3 bytes "OFF" ran for ever. FIXED: flatfit's OFF
// reader (native/src/off_reader.cpp) checks the counts against the file size before allocating.
TEST(Robustness, OffHeaderWithHugeVertexCountDoesNotHang) {
  for (const char* text : {"OFF\n2000000000 2000000000 0\n0 0 0\n", "OFF\n3 2000000000 0\n0 0 0\n1 0 0\n0 1 0\n",
                           "OFF"}) {
    const std::string path = tempFile("hang.off");
    writeAll(path, text);
    EXPECT_THROW(readMesh(path), std::runtime_error) << text;
    std::remove(path.c_str());
  }
}

// Problem 2: a PLY header line with NUL bytes in it was a SEGV in OpenMesh 9.0's
// _PLYReader_::can_u_read. FIXED: flatfit's PLY reader refuses control bytes in the header and
// says where ("line 3: the header has a NUL byte at byte 22").
TEST(Robustness, PlyHeaderWithNulBytesDoesNotCrash) {
  const std::string path = tempFile("crash.ply");
  writeAll(path, std::string("ply\nformat ascii 1.0\ne\0\0\0\0nt vertex 4\nproperty float x\n"
                             "property float y\nproperty float z\nelement face 2\n"
                             "property list uchar int vertex_indices\nend_header\n"
                             "0 0 0\n1 0 0\n1 1 0.2\n0 1 0\n3 0 1 2\n3 0 2 3\n",
                             180));
  try {
    readMesh(path);
    ADD_FAILURE() << "read without complaint";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("line 3: the header has a NUL byte"), std::string::npos) << e.what();
  }
  std::remove(path.c_str());
}

// Found by fit_fuzz: a flat 4 x 2 grid (scale 10) with two vertices moved in the plane so that
// triangles fold over (valid for checkPatch, which does not look at geometry) made a solver's
// std::runtime_error ("the constraint system is singular") escape fit(); a candidate's numerical
// failure is now a FitError with its message.
TEST(Robustness, FoldedFlatGridGivesAFitError) {
  TriMesh m = grid(4, 2, 1.0);
  for (int j = 0; j <= 2; ++j)
    for (int i = 0; i <= 4; ++i) m.V.row(j * 5 + i) << 10.0 * i, 10.0 * j, 0.0;
  m.V.row(0) << 10 * (112 / 64.0), 10 * (19 / 64.0), 0;
  m.V.row(1) << 10 * (1 + 5 / 64.0), 10 * (-6 / 64.0), 0;
  const Patch P = makePatch(m.V, m.F);
  FitOptions o;
  o.method = "direct";
  o.maxStrain = 1e-4;
  o.perturbations = 0;
  o.threads = 1;
  o.flMesh.maxIterations = 10;
  o.layout.maxIterations = 10;
  o.fit.maxSteps = 10;
  o.relax.maxIterations = 20;
  try {
    const FitResult r = fit(P, o);
    EXPECT_EQ(firstNonFinite(r), "");
  } catch (const FitError&) {
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not a FitError: " << e.what();
  }
}

}  // namespace
}  // namespace flatfit
