#include "flatfit/mesh.h"

#include <gtest/gtest.h>

#include <limits>
#include <set>
#include <utility>

#include "test_meshes.h"

namespace flatfit {
namespace {

using test::grid;
using test::TriMesh;

MeshProblem problemOf(const TriMesh& m) { return checkPatch(m.V, m.F).problem; }

TEST(MeshCheck, AcceptsGridDisk) {
  const TriMesh m = grid(4, 3);
  const MeshCheck c = checkPatch(m.V, m.F);
  EXPECT_TRUE(c.ok()) << c.message;
  const Patch p = makePatch(m.V, m.F);
  EXPECT_EQ(p.topology.boundaryLoop.size(), 14u);
  EXPECT_EQ(p.topology.interiorVertices.size(), 6u);
  EXPECT_EQ(p.topology.numEdges(), 43);  // V + F - 1 for a disk
}

TEST(MeshCheck, TopologyTablesAreConsistent) {
  const TriMesh m = grid(5, 5);
  const Patch p = makePatch(m.V, m.F);
  const Topology& t = p.topology;
  EXPECT_EQ(p.numVertices() - t.numEdges() + p.numFaces(), 1);
  for (int f = 0; f < p.numFaces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int e = t.faceEdges(f, k);
      const int a = std::min(p.F(f, (k + 1) % 3), p.F(f, (k + 2) % 3));
      const int b = std::max(p.F(f, (k + 1) % 3), p.F(f, (k + 2) % 3));
      EXPECT_EQ(t.edges(e, 0), a);
      EXPECT_EQ(t.edges(e, 1), b);
      EXPECT_TRUE(t.edgeFaces(e, 0) == f || t.edgeFaces(e, 1) == f);
    }
  // Boundary loop follows the face orientation: each consecutive pair is a half-edge of a face.
  const auto& loop = t.boundaryLoop;
  for (std::size_t i = 0; i < loop.size(); ++i) {
    const int a = loop[i], b = loop[(i + 1) % loop.size()];
    bool found = false;
    for (int f = 0; f < p.numFaces(); ++f)
      for (int k = 0; k < 3; ++k) found |= p.F(f, k) == a && p.F(f, (k + 1) % 3) == b;
    EXPECT_TRUE(found) << a << "->" << b;
  }
}

TEST(MeshCheck, UniqueEdgesAreSortedAndMatchTheTopology) {
  const TriMesh m = grid(7, 4);
  const Patch p = makePatch(m.V, m.F);
  const MatrixX2i E = uniqueEdges(p.F);
  std::set<std::pair<int, int>> expected;
  for (int f = 0; f < p.numFaces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = p.F(f, k), b = p.F(f, (k + 1) % 3);
      expected.insert({std::min(a, b), std::max(a, b)});
    }
  ASSERT_EQ(E.rows(), static_cast<int>(expected.size()));
  int row = 0;
  for (const auto& [a, b] : expected) {  // lexicographic, as the set iterates
    EXPECT_EQ(E(row, 0), a);
    EXPECT_EQ(E(row, 1), b);
    ++row;
  }
  EXPECT_EQ(E, p.topology.edges);
  EXPECT_EQ(uniqueEdges(MatrixX3i(0, 3)).rows(), 0);
}

TEST(MeshCheck, EmptyMesh) {
  TriMesh m;
  EXPECT_EQ(problemOf(m), MeshProblem::Empty);
  m.V.resize(3, 3);
  m.V.setZero();
  EXPECT_EQ(problemOf(m), MeshProblem::Empty);
}

TEST(MeshCheck, IndexOutOfRange) {
  TriMesh m = grid(2, 2);
  m.F(3, 1) = 100;
  m.F(5, 0) = -1;
  const MeshCheck c = checkPatch(m.V, m.F);
  EXPECT_EQ(c.problem, MeshProblem::IndexOutOfRange);
  EXPECT_EQ(c.faces, (std::vector<int>{3, 5}));
}

TEST(MeshCheck, NonFiniteCoordinate) {
  TriMesh m = grid(2, 2);
  m.V(4, 2) = std::numeric_limits<double>::quiet_NaN();
  m.V(7, 0) = std::numeric_limits<double>::infinity();
  const MeshCheck c = checkPatch(m.V, m.F);
  EXPECT_EQ(c.problem, MeshProblem::NonFiniteCoordinate);
  EXPECT_EQ(c.vertices, (std::vector<int>{4, 7}));
}

TEST(MeshCheck, NonFiniteUnreferencedVertexIsDropped) {
  TriMesh m = grid(2, 2);
  m.V.conservativeResize(m.V.rows() + 1, 3);
  m.V.row(m.V.rows() - 1).setConstant(std::numeric_limits<double>::quiet_NaN());
  EXPECT_TRUE(checkPatch(m.V, m.F).ok());
}

TEST(MeshCheck, DegenerateFace) {
  TriMesh m = grid(2, 2);
  m.V.row(4) = 0.5 * (m.V.row(3) + m.V.row(5));  // centre vertex onto a line: no change
  m.V.row(4) = m.V.row(0);                        // coincident with a corner: faces collapse
  const MeshCheck c = checkPatch(m.V, m.F);
  EXPECT_EQ(c.problem, MeshProblem::DegenerateFace);
  EXPECT_FALSE(c.faces.empty());
}

TEST(MeshCheck, DuplicateFace) {
  TriMesh m = grid(2, 2);
  m.F.conservativeResize(m.F.rows() + 1, 3);
  m.F.row(m.F.rows() - 1) << m.F(2, 1), m.F(2, 2), m.F(2, 0);
  const MeshCheck c = checkPatch(m.V, m.F);
  EXPECT_EQ(c.problem, MeshProblem::DuplicateFace);
  EXPECT_EQ(c.faces, (std::vector<int>{2, static_cast<int>(m.F.rows()) - 1}));
}

TEST(MeshCheck, NonManifoldEdge) {
  TriMesh m = grid(1, 1);  // vertices 0 1 2 3, faces (0 1 3), (0 3 2)
  m.V.conservativeResize(5, 3);
  m.V.row(4) << 0.5, 0.5, 1.0;
  m.F.conservativeResize(3, 3);
  m.F.row(2) << 0, 4, 3;  // a third face on edge 0-3
  const MeshCheck c = checkPatch(m.V, m.F);
  EXPECT_EQ(c.problem, MeshProblem::NonManifoldEdge);
  EXPECT_EQ(c.vertices, (std::vector<int>{0, 3}));
  EXPECT_EQ(c.faces, (std::vector<int>{0, 1, 2}));
}

TEST(MeshCheck, InconsistentOrientation) {
  TriMesh m = grid(3, 3);
  std::swap(m.F(4, 1), m.F(4, 2));
  const MeshCheck c = checkPatch(m.V, m.F);
  EXPECT_EQ(c.problem, MeshProblem::InconsistentOrientation);
  EXPECT_NE(std::find(c.faces.begin(), c.faces.end(), 4), c.faces.end());
}

TEST(MeshCheck, NonManifoldVertex) {
  // Two triangles touching at vertex 0 only: a bow tie.
  TriMesh m;
  m.V.resize(5, 3);
  m.V << 0, 0, 0, 1, 0, 0, 1, 1, 0, -1, 0, 0, -1, -1, 0;
  m.F.resize(2, 3);
  m.F << 0, 1, 2, 0, 3, 4;
  const MeshCheck c = checkPatch(m.V, m.F);
  EXPECT_EQ(c.problem, MeshProblem::NonManifoldVertex);
  EXPECT_EQ(c.vertices, (std::vector<int>{0}));
}

TEST(MeshCheck, SeveralComponents) {
  TriMesh a = grid(2, 2), m;
  const int n = static_cast<int>(a.V.rows());
  m.V.resize(2 * n, 3);
  m.V << a.V, (a.V.rowwise() + Eigen::RowVector3d(5, 0, 0));
  m.F.resize(a.F.rows() + 1, 3);
  m.F << a.F, Eigen::RowVector3i(n, n + 1, n + 4);
  const MeshCheck c = checkPatch(m.V, m.F);
  EXPECT_EQ(c.problem, MeshProblem::SeveralComponents);
  EXPECT_EQ(c.faces, (std::vector<int>{static_cast<int>(a.F.rows())}));
}

TEST(MeshCheck, ClosedSurface) {
  TriMesh m;
  m.V.resize(4, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  m.F.resize(4, 3);
  m.F << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  EXPECT_EQ(problemOf(m), MeshProblem::Closed);
}

TEST(MeshCheck, Hole) {
  TriMesh m = grid(4, 4);
  // Remove the two triangles of an interior cell (cell (1,1) -> faces 2*(1*4+1) and +1).
  MatrixX3i F(m.F.rows() - 2, 3);
  for (int f = 0, g = 0; f < m.F.rows(); ++f)
    if (f != 10 && f != 11) F.row(g++) = m.F.row(f);
  m.F = F;
  const MeshCheck c = checkPatch(m.V, m.F);
  EXPECT_EQ(c.problem, MeshProblem::SeveralBoundaryLoops);
  EXPECT_EQ(c.vertices.size(), 4u);  // the hole's loop
}

TEST(MeshCheck, Handle) {
  // A torus grid with one face removed: one boundary loop, but V - E + F = -1.
  const int n = 6, k = 5;
  TriMesh m;
  m.V.resize(n * k, 3);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < k; ++j) {
      const double u = 2 * M_PI * i / n, v = 2 * M_PI * j / k;
      m.V.row(i * k + j) << (2 + std::cos(v)) * std::cos(u), (2 + std::cos(v)) * std::sin(u), std::sin(v);
    }
  std::vector<Eigen::RowVector3i> faces;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < k; ++j) {
      const int a = i * k + j, b = ((i + 1) % n) * k + j, c = i * k + (j + 1) % k, d = ((i + 1) % n) * k + (j + 1) % k;
      faces.emplace_back(a, b, d);
      faces.emplace_back(a, d, c);
    }
  m.F.resize(faces.size() - 1, 3);
  for (std::size_t f = 1; f < faces.size(); ++f) m.F.row(f - 1) = faces[f];
  EXPECT_EQ(problemOf(m), MeshProblem::NotADisk);
}

TEST(MeshCheck, UnreferencedVerticesAreDroppedWithMapping) {
  TriMesh m = grid(2, 2);  // 9 vertices
  MatrixX3d V(11, 3);
  V << Eigen::RowVector3d(9, 9, 9), m.V, Eigen::RowVector3d(8, 8, 8);
  MatrixX3i F = m.F.array() + 1;
  const Patch p = makePatch(V, F);
  ASSERT_EQ(p.numVertices(), 9);
  for (int i = 0; i < 9; ++i) {
    EXPECT_EQ(p.inputIndex[i], i + 1);
    EXPECT_EQ(p.V.row(i), V.row(i + 1));
  }
  EXPECT_EQ(p.F, m.F);
}

TEST(MeshCheck, MakePatchThrowsWithMessage) {
  TriMesh m = grid(2, 2);
  std::swap(m.F(0, 1), m.F(0, 2));
  try {
    makePatch(m.V, m.F);
    FAIL() << "expected MeshError";
  } catch (const MeshError& e) {
    EXPECT_EQ(e.check().problem, MeshProblem::InconsistentOrientation);
    EXPECT_NE(std::string(e.what()).find("Recalculate"), std::string::npos);
  }
}

TEST(MeshCheck, AllDiskSamplesAreAccepted) {
  for (const char* name : {"garment_tshirt_front_diffavatar.obj", "cap_hemisphere_bff.obj",
                           "dev_half_cylinder_cgal.obj", "shoe_boot_toecap_bootie.obj"}) {
    const MeshData d = readMesh(test::samplePath(name));
    const MeshCheck c = checkPatch(d.V, d.F);
    EXPECT_TRUE(c.ok()) << name << ": " << c.message;
  }
  const MeshData closed = readMesh(test::samplePath("closed_shoe_bootie.obj"));
  EXPECT_EQ(checkPatch(closed.V, closed.F).problem, MeshProblem::Closed);
}

}  // namespace
}  // namespace flatfit
