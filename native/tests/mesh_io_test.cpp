#include "flatfit/mesh_io.h"

#include <gtest/gtest.h>

#include <fstream>

#include "test_meshes.h"

namespace flatfit {
namespace {

std::string writeText(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "flatfit_io_" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(MeshIo, ObjRoundTripKeepsDoublePrecisionAndThePattern) {
  const auto m = test::grid(3, 2);
  MatrixX3d V = m.V.array() + 1e-13;  // digits a float would lose
  const MatrixX2d U = 0.1 * V.leftCols<2>().array() + 1.0 / 3.0;
  const std::string path = ::testing::TempDir() + "flatfit_io_roundtrip.obj";
  writeResultObj(path, V, U, m.F, "a header\nof two lines");
  const MeshData d = readMesh(path);
  EXPECT_EQ(d.V, V);
  EXPECT_EQ(d.F, m.F);
  ASSERT_TRUE(d.hasTexcoords());
  EXPECT_EQ(d.U, U);
}

TEST(MeshIo, ObjNegativeIndicesAndSlashForms) {
  const MeshData d = readMesh(writeText("forms.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
                                                      "f -3//1 -2//1 -1//1\nf 1/1/1 2/1/1 3/1/1\n"));
  ASSERT_EQ(d.F.rows(), 2);
  EXPECT_EQ(d.F.row(0), d.F.row(1));
  EXPECT_EQ(d.F.row(0), Eigen::RowVector3i(0, 1, 2));
}

TEST(MeshIo, ReadsOffAndAsciiStlThroughOpenMesh) {
  const MeshData off = readMesh(writeText("quad.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n"));
  EXPECT_EQ(off.V.rows(), 4);
  EXPECT_EQ(off.F.rows(), 2);
  EXPECT_TRUE(checkPatch(off.V, off.F).ok());
  const MeshData stl = readMesh(writeText(
      "quad.stl",
      "solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nendloop\nendfacet\n"
      "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid q\n"));
  EXPECT_EQ(stl.F.rows(), 2);
  EXPECT_TRUE(checkPatch(stl.V, stl.F).ok()) << checkPatch(stl.V, stl.F).message;  // vertices merged
}

TEST(MeshIo, ClearErrors) {
  EXPECT_THROW(readMesh("/nonexistent/x.obj"), std::runtime_error);
  EXPECT_THROW(readMesh(writeText("bad.obj", "v 0 zero 0\n")), std::runtime_error);
  try {
    readMesh(writeText("quads.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"));
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("triangulate"), std::string::npos);
  }
}

}  // namespace
}  // namespace flatfit
