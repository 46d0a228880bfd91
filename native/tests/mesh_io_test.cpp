#include "flatfit/mesh_io.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <vector>

#include "flatfit/off_reader.h"
#include "flatfit/ply_reader.h"

#include "test_meshes.h"

namespace flatfit {
namespace {

std::string writeText(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "flatfit_io_" + name;
  std::ofstream(path, std::ios::binary) << text;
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

// Several pieces written together give a vertex on a cut one vt per side: splitting makes one
// vertex per side (the copy at the same 3D point), while vt lines that repeat the same pattern
// point split nothing.
TEST(MeshIo, SplitAtTexcoordSeamsMakesOneVertexPerPatternPoint) {
  const MeshData d = readMesh(writeText("pieces.obj",
                                        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 5 0\nvt 5 1\nvt 1 1\n"
                                        "f 1/1 2/2 3/3\nf 1/5 3/6 4/4\nf 2/2 3/7 1/1\n"));
  ASSERT_EQ(d.FT.rows(), 3);
  const MeshData s = splitAtTexcoordSeams(d);
  // Vertices 1 and 3 meet the pattern points (0,0)/(5,0) and (1,1)/(5,1): one copy each; vt 7
  // repeats vt 3's point.
  ASSERT_EQ(s.V.rows(), 6);
  EXPECT_EQ(s.V.row(4), d.V.row(0));
  EXPECT_EQ(s.V.row(5), d.V.row(2));
  EXPECT_EQ(s.F.row(0), Eigen::RowVector3i(0, 1, 2));
  EXPECT_EQ(s.F.row(1), Eigen::RowVector3i(4, 5, 3));
  EXPECT_EQ(s.F.row(2), Eigen::RowVector3i(1, 2, 0));
  EXPECT_EQ(s.U.row(4), Eigen::RowVector2d(5, 0));
  EXPECT_EQ(s.U.row(3), Eigen::RowVector2d(0, 1));
  // A file with one vt per vertex comes back as it is.
  const auto m = test::grid(3, 2);
  const std::string path = ::testing::TempDir() + "flatfit_io_single.obj";
  writeResultObj(path, m.V, m.V.leftCols<2>(), m.F);
  const MeshData one = readMesh(path), same = splitAtTexcoordSeams(one);
  EXPECT_EQ(same.V, one.V);
  EXPECT_EQ(same.F, one.F);
  EXPECT_EQ(same.U, one.U);
}

TEST(MeshIo, ObjNegativeIndicesAndSlashForms) {
  const MeshData d = readMesh(writeText("forms.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
                                                      "f -3//1 -2//1 -1//1\nf 1/1/1 2/1/1 3/1/1\n"));
  ASSERT_EQ(d.F.rows(), 2);
  EXPECT_EQ(d.F.row(0), d.F.row(1));
  EXPECT_EQ(d.F.row(0), Eigen::RowVector3i(0, 1, 2));
}

TEST(MeshIo, ReadsOffAndAsciiStl) {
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

// --- PLY and OFF (flatfit's own readers) ------------------------------------------------------

// One PLY scalar of type `type` ("uchar", "float64", ...) holding `value`, in the given encoding.
void putPly(std::string& out, const std::string& type, double value, const std::string& format) {
  if (format == "ascii") {
    char buf[40];
    if (type == "float" || type == "float32")
      std::snprintf(buf, sizeof buf, "%.9g ", static_cast<double>(static_cast<float>(value)));
    else if (type == "double" || type == "float64")
      std::snprintf(buf, sizeof buf, "%.17g ", value);
    else
      std::snprintf(buf, sizeof buf, "%lld ", static_cast<long long>(value));
    out += buf;
    return;
  }
  unsigned char b[8];
  std::size_t n = 0;
  auto as = [&](auto x) {
    n = sizeof x;
    std::memcpy(b, &x, n);
  };
  if (type == "char" || type == "int8") as(static_cast<std::int8_t>(value));
  else if (type == "uchar" || type == "uint8") as(static_cast<std::uint8_t>(value));
  else if (type == "short" || type == "int16") as(static_cast<std::int16_t>(value));
  else if (type == "ushort" || type == "uint16") as(static_cast<std::uint16_t>(value));
  else if (type == "int" || type == "int32") as(static_cast<std::int32_t>(value));
  else if (type == "uint" || type == "uint32") as(static_cast<std::uint32_t>(value));
  else if (type == "float" || type == "float32") as(static_cast<float>(value));
  else as(value);
  if (format == "binary_big_endian") std::reverse(b, b + n);  // the test machine is little-endian
  out.append(reinterpret_cast<const char*>(b), n);
}

struct PlySpec {
  std::string format = "ascii";
  std::string coord = "double", count = "uchar", index = "int";
  std::string listName = "vertex_indices";
};

// A PLY of V (#V by 3) and polygon faces, with the given types.
std::string plyOf(const MatrixX3d& V, const std::vector<std::vector<int>>& faces, const PlySpec& s) {
  std::string out = "ply\nformat " + s.format + " 1.0\ncomment made by mesh_io_test\nelement vertex " +
                    std::to_string(V.rows()) + "\nproperty " + s.coord + " x\nproperty " + s.coord + " y\nproperty " +
                    s.coord + " z\nelement face " + std::to_string(faces.size()) + "\nproperty list " + s.count + " " +
                    s.index + " " + s.listName + "\nend_header\n";
  const bool ascii = s.format == "ascii";
  for (int v = 0; v < V.rows(); ++v) {
    for (int k = 0; k < 3; ++k) putPly(out, s.coord, V(v, k), s.format);
    if (ascii) out.back() = '\n';
  }
  for (const auto& f : faces) {
    putPly(out, s.count, static_cast<double>(f.size()), s.format);
    for (int i : f) putPly(out, s.index, i, s.format);
    if (ascii) out.back() = '\n';
  }
  return out;
}

std::vector<std::vector<int>> facesOf(const MatrixX3i& F) {
  std::vector<std::vector<int>> faces;
  for (int f = 0; f < F.rows(); ++f) faces.push_back({F(f, 0), F(f, 1), F(f, 2)});
  return faces;
}

std::string offOf(const MatrixX3d& V, const MatrixX3i& F) {
  std::string out = "OFF\n" + std::to_string(V.rows()) + " " + std::to_string(F.rows()) + " 0\n";
  char buf[100];
  for (int v = 0; v < V.rows(); ++v) {
    std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g\n", V(v, 0), V(v, 1), V(v, 2));
    out += buf;
  }
  for (int f = 0; f < F.rows(); ++f) out += "3 " + std::to_string(F(f, 0)) + " " + std::to_string(F(f, 1)) + " " +
                                            std::to_string(F(f, 2)) + "\n";
  return out;
}

// The message of the std::runtime_error that reading `bytes` as a file `name` throws ("" if none).
std::string readError(const std::string& name, const std::string& bytes) {
  try {
    readMesh(writeText(name, bytes));
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(MeshIo, SampleRoundTripsThroughPlyAndOffExactly) {
  const MeshData obj = readMesh(test::samplePath("garment_tshirt_back_diffavatar.obj"));
  ASSERT_EQ(obj.F.rows(), 2123);
  const auto faces = facesOf(obj.F);
  for (const char* format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    PlySpec s;
    s.format = format;
    const MeshData ply = readMesh(writeText(std::string("panel_") + format + ".ply", plyOf(obj.V, faces, s)));
    EXPECT_EQ(ply.V, obj.V) << format;  // bit for bit: doubles are not rounded through float
    EXPECT_EQ(ply.F, obj.F) << format;
    EXPECT_EQ(ply.numFileFaces, obj.numFileFaces);
  }
  const MeshData off = readMesh(writeText("panel.off", offOf(obj.V, obj.F)));
  EXPECT_EQ(off.V, obj.V);
  EXPECT_EQ(off.F, obj.F);
  EXPECT_TRUE(checkPatch(off.V, off.F).ok());
}

TEST(MeshIo, PlyEveryScalarTypeForCoordinatesCountsAndIndices) {
  // Coordinates that every type holds exactly (char: -128..127, uchar: 0..255).
  MatrixX3d V(4, 3);
  V << 0, 0, 0, 100, 0, 1, 100, 100, 2, 0, 100, 3;
  const std::vector<std::vector<int>> faces = {{0, 1, 2}, {0, 2, 3}};
  const MatrixX3i F = (MatrixX3i(2, 3) << 0, 1, 2, 0, 2, 3).finished();
  const char* types[] = {"char", "uchar", "short", "ushort", "int", "uint", "float", "double",
                         "int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"};
  int files = 0;
  for (const char* format : {"ascii", "binary_little_endian", "binary_big_endian"})
    for (const char* type : types) {
      PlySpec s;
      s.format = format;
      s.coord = type;
      const bool integer = std::string(type).find("float") == std::string::npos && std::string(type) != "double";
      if (integer) {  // integer types also as list length and index types
        s.count = type;
        s.index = type;
      }
      s.listName = files % 2 ? "vertex_indices" : "vertex_index";
      const MeshData d = readMesh(writeText("types.ply", plyOf(V, faces, s)));
      EXPECT_EQ(d.V, V) << format << " " << type;
      EXPECT_EQ(d.F, F) << format << " " << type;
      ++files;
    }
  EXPECT_EQ(files, 48);
}

TEST(MeshIo, PlyFloatIsWidenedDoubleIsExact) {
  MatrixX3d V(3, 3);
  V << 0.1, 1.0 / 3.0, 1e-13, 1 + 1e-15, 0, 0, 0, 1, 0;
  for (const char* format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    PlySpec s;
    s.format = format;
    s.coord = "float";
    const MeshData f = readMesh(writeText("float.ply", plyOf(V, {{0, 1, 2}}, s)));
    EXPECT_EQ(f.V, V.cast<float>().cast<double>()) << format;
    s.coord = "double";
    const MeshData d = readMesh(writeText("double.ply", plyOf(V, {{0, 1, 2}}, s)));
    EXPECT_EQ(d.V, V) << format;
  }
}

TEST(MeshIo, PlySkipsOtherPropertiesAndElements) {
  // Extra vertex properties before, between and after x, y, z (scalars and a list), a face element
  // with more lists, an edge element with a list, a material element, comments and obj_info,
  // and the face element before the vertex element.
  const std::string header =
      "ply\nformat FORMAT 1.0\ncomment hello\nobj_info generated by hand\n"
      "element material 2\nproperty uchar red\nproperty list uchar float weights\n"
      "element face 2\nproperty uchar flags\nproperty list int uint vertex_indices\n"
      "property list uchar float texcoord\nproperty int id\n"
      "element vertex 4\nproperty double nx\nproperty float x\nproperty list ushort short tags\n"
      "property double y\nproperty uchar green\nproperty double z\nproperty float confidence\n"
      "element edge 1\nproperty int vertex1\nproperty list uchar int path\n"
      "comment a comment between elements is fine too\nend_header\n";
  const double xyz[4][3] = {{0, 0, 0}, {1, 0, 0.5}, {1, 1, 0.25}, {0, 1, 0.125}};
  for (const std::string format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    std::string out = header;
    out.replace(out.find("FORMAT"), 6, format);
    const bool ascii = format == "ascii";
    auto put = [&](const char* type, double v) { putPly(out, type, v, format); };
    auto endLine = [&] {
      if (ascii) out.back() = '\n';
    };
    for (int m = 0; m < 2; ++m) {
      put("uchar", 200);
      put("uchar", 2);
      put("float", 0.5);
      put("float", 0.25);
      endLine();
    }
    const int faces[2][3] = {{0, 1, 2}, {0, 2, 3}};
    for (const auto& f : faces) {
      put("uchar", 7);
      put("int", 3);
      for (int v : f) put("uint", v);
      put("uchar", 6);
      for (int k = 0; k < 6; ++k) put("float", 0.5 * k);
      put("int", -42);
      endLine();
    }
    for (const auto& p : xyz) {
      put("double", -1);
      put("float", p[0]);
      put("ushort", 3);
      for (int k = 0; k < 3; ++k) put("short", -k);
      put("double", p[1]);
      put("uchar", 255);
      put("double", p[2]);
      put("float", 0.75);
      endLine();
    }
    put("int", 1);
    put("uchar", 2);
    put("int", 0);
    put("int", 3);
    endLine();
    const MeshData d = readMesh(writeText("extras.ply", out));
    ASSERT_EQ(d.V.rows(), 4) << format;
    for (int v = 0; v < 4; ++v)
      for (int k = 0; k < 3; ++k) EXPECT_EQ(d.V(v, k), xyz[v][k]) << format;
    EXPECT_EQ(d.F, (MatrixX3i(2, 3) << 0, 1, 2, 0, 2, 3).finished()) << format;
  }
}

TEST(MeshIo, PlyAndOffPolygonsReachTheTriangulateMessage) {
  MatrixX3d V(5, 3);
  V << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 2, 0.5, 0;
  const std::vector<std::vector<int>> faces = {{0, 1, 2, 3}, {1, 4, 2}};
  const std::string off = "OFF\n5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0.5 0\n4 0 1 2 3\n3 1 4 2\n";
  for (const auto& [name, bytes] : {std::pair<std::string, std::string>{"quad.ply", plyOf(V, faces, PlySpec())},
                                    {"quad_binary.ply", plyOf(V, faces, PlySpec{"binary_little_endian"})},
                                    {"quad.off", off}}) {
    const std::string msg = readError(name, bytes);
    EXPECT_NE(msg.find("triangulate"), std::string::npos) << name << ": " << msg;
    EXPECT_NE(msg.find("face 0 with 4 corners"), std::string::npos) << msg;
    const MeshData d = readMesh(writeText(name, bytes), /*allowPolygons=*/true);
    EXPECT_EQ(d.numFileFaces, 2);
    EXPECT_EQ(d.polygonFaces, std::vector<int>{0});
    EXPECT_EQ(d.F.rows(), 3);  // the quad fanned into two triangles, then the triangle
  }
}

TEST(MeshIo, OffVariantsCommentsAndColours) {
  const MatrixX3d V = (MatrixX3d(4, 3) << 0, 0, 0, 1, 0, 0, 1, 1, 0.5, 0, 1, 0.25).finished();
  const MatrixX3i F = (MatrixX3i(2, 3) << 0, 1, 2, 0, 2, 3).finished();
  const std::pair<const char*, const char*> files[] = {
      {"plain, comments, blank lines, CRLF",
       "# made by hand\r\nOFF\r\n\r\n# counts\r\n4 2 0\r\n0 0 0\r\n1 0 0 # a comment\r\n1 1 0.5\r\n0 1 0.25\r\n"
       "3 0 1 2\r\n3 0 2 3\r\n"},
      {"counts on the header line", "OFF 4 2 0\n0 0 0\n1 0 0\n1 1 0.5\n0 1 0.25\n3 0 1 2\n3 0 2 3"},
      {"counts glued to the keyword", "OFF4 2 0\n0 0 0\n1 0 0\n1 1 0.5\n0 1 0.25\n3 0 1 2\n3 0 2 3\n"},
      {"two counts, face colours (1, 3, 4 values)",
       "OFF\n4 2\n0 0 0\n1 0 0\n1 1 0.5\n0 1 0.25\n3 0 1 2 255 0 0\n3 0 2 3 0.1 0.2 0.3 1\n"},
      {"COFF, rgb and rgba", "COFF\n4 2 0\n0 0 0 255 0 0\n1 0 0 0 255 0 255\n1 1 0.5 0 0 1\n0 1 0.25 1 1 1 1\n"
                             "3 0 1 2 7\n3 0 2 3\n"},
      {"NOFF", "NOFF\n4 2 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n1 1 0.5 0 0 1\n0 1 0.25 0 0 1\n3 0 1 2\n3 0 2 3\n"},
      {"STOFF", "STOFF\n4 2 0\n0 0 0 0 0\n1 0 0 1 0\n1 1 0.5 1 1\n0 1 0.25 0 1\n3 0 1 2\n3 0 2 3\n"},
      {"STCNOFF",
       "STCNOFF\n4 2 0\n0 0 0 0 0 1 1 0 0 0 0\n1 0 0 0 0 1 1 0 0 1 0 0\n1 1 0.5 0 0 1 1 0 0 1 1 1\n"
       "0 1 0.25 0 0 1 1 0 0 1 0 1\n3 0 1 2\n3 0 2 3\n"},
  };
  for (const auto& [what, text] : files) {
    const MeshData d = readMesh(writeText("variant.off", text));
    EXPECT_EQ(d.V, V) << what;
    EXPECT_EQ(d.F, F) << what;
  }
}

TEST(MeshIo, NonFiniteCoordinatesReachValidation) {
  MatrixX3d V = (MatrixX3d(3, 3) << 0, 0, 0, 1, 0, 0, 0, 1, 0).finished();
  V(1, 0) = std::numeric_limits<double>::quiet_NaN();
  V(2, 1) = std::numeric_limits<double>::infinity();
  const std::string files[][2] = {
      {"nan.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
                  "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\nnan 0 0\n0 inf 0\n3 0 1 2\n"},
      {"nan_binary.ply", plyOf(V, {{0, 1, 2}}, PlySpec{"binary_big_endian"})},
      {"nan_float.ply", plyOf(V, {{0, 1, 2}}, PlySpec{"binary_little_endian", "float"})},
      {"nan.off", "OFF\n3 1 0\n0 0 0\nNaN 0 0\n0 1e400 0\n3 0 1 2\n"},
  };
  for (const auto& [name, bytes] : files) {
    const MeshData d = readMesh(writeText(name, bytes));
    ASSERT_EQ(d.V.rows(), 3) << name;
    EXPECT_TRUE(std::isnan(d.V(1, 0))) << name;
    EXPECT_TRUE(std::isinf(d.V(2, 1))) << name;
    const MeshCheck c = checkPatch(d.V, d.F);
    EXPECT_EQ(c.problem, MeshProblem::NonFiniteCoordinate) << name << ": " << c.message;
  }
}

// Every malformed PLY / OFF is refused with a message that says what is wrong and where.
TEST(MeshIo, MalformedPlyAndOffSayWhatAndWhere) {
  const std::string h = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                        "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::string hb = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                         "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  std::string binaryBody(36, '\0');
  binaryBody += std::string("\x03\x00\x00\x00\x00\x01\x00\x00\x00\x07\x00\x00\x00", 13);  // index 7
  struct Case {
    const char* name;
    std::string bytes;
    std::vector<std::string> expect;  // substrings of the message
  };
  const std::vector<Case> cases = {
      {"empty.ply", "", {"not a PLY file", "line 1"}},
      {"magic.ply", "plx\nformat ascii 1.0\n", {"not a PLY file"}},
      {"noend.ply", "ply\nformat ascii 1.0", {"no end_header", "line 2"}},
      {"noend2.ply", h.substr(0, h.size() - 11), {"no end_header"}},
      {"nul.ply", std::string("ply\nformat ascii 1.0\ne\0ement vertex 3\n", 37), {"line 3", "NUL byte", "byte 22"}},
      {"keyword.ply", "ply\nformat ascii 1.0\nelemnt vertex 3\nend_header\n", {"line 3", "unknown header keyword 'elemnt'"}},
      {"format.ply", "ply\nformat binary 1.0\nend_header\n", {"line 2", "unknown format 'binary'"}},
      {"noformat.ply", "ply\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
       {"no format line"}},
      {"type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float96 x\nend_header\n",
       {"line 4", "unknown property type 'float96'"}},
      {"negative.ply", "ply\nformat ascii 1.0\nelement vertex -3\nend_header\n", {"line 3", "negative"}},
      {"count.ply", "ply\nformat ascii 1.0\nelement vertex t\nend_header\n", {"line 3", "'t' is not a whole number"}},
      {"nox.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float y\nproperty float z\nend_header\n0 0\n",
       {"no 'x' property"}},
      {"nolist.ply", "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
                     "element face 1\nproperty int id\nend_header\n1\n",
       {"no 'vertex_indices'"}},
      {"floatindex.ply", "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
                         "element face 0\nproperty list uchar float vertex_indices\nend_header\n",
       {"must be integers"}},
      {"huge.ply", "ply\nformat ascii 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\n"
                   "property float z\nend_header\n0 0 0\n",
       {"line 3", "promises 1000000000000 'vertex' elements", "can hold at most 1"}},
      {"hugeface.ply", hb + std::string(36, '\0') + "\x03", {"byte", "truncated"}},
      {"hugebinary.ply",
       "ply\nformat binary_big_endian 1.0\nelement vertex 4294967295\nproperty double x\nproperty double y\n"
       "property double z\nend_header\n" + std::string(48, '\0'),
       {"can hold at most 2"}},
      {"truncated.ply", h + "0 0 0\n1 0 0\n", {"line 3", "promises 3 'vertex' elements", "at most 2"}},
      {"truncated2.ply", h + "0.000000 0.000000 0.000000\n1.000000 0.000000 0.000000\n",
       {"line 12", "ends before 'vertex' element 2 of 3"}},
      {"short.ply", h + "0 0 0\n1 0\n0 1 0\n3 0 1 2\n", {"line 11", "the line ends early"}},
      {"long.ply", h + "0 0 0\n1 0 0 9\n0 1 0\n3 0 1 2\n", {"line 11", "more values", "'9'"}},
      {"text.ply", h + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n", {"line 11", "'zero' is not a number"}},
      {"nulbody.ply", h + std::string("0 0 0\n1 \0 0\n0 1 0\n3 0 1 2\n", 27), {"line 11", "a NUL byte"}},
      {"range.ply", h + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", {"line 13", "vertex index 3 is outside 0..2"}},
      {"negindex.ply", h + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", {"line 13", "vertex index -1"}},
      {"twocorners.ply", h + "0 0 0\n1 0 0\n0 1 0\n2 0 1\n", {"line 13", "2 corners"}},
      {"uchar.ply", h + "0 0 0\n1 0 0\n0 1 0\n300 0 1 2\n", {"line 13", "outside the range of its type uchar"}},
      {"binrange.ply", hb + binaryBody, {"byte " + std::to_string(hb.size() + 36), "vertex index 7 is outside 0..2"}},
      {"bintrunc.ply", hb + std::string(20, '\0'), {"line 3", "at most 1"}},
      {"bintrunc2.ply", hb + std::string(36, '\0') + std::string("\x03\0\0\0\0", 5),
       {"byte " + std::to_string(hb.size() + 37), "ends inside 'face' element 0 of 1", "4 bytes left, 12 needed"}},
      {"empty.off", "", {"line 1", "empty"}},
      {"magic.off", "OF\n3 1 0\n", {"line 1", "not an OFF file"}},
      {"only.off", "OFF", {"the file ends before the counts line"}},
      {"4off.off", "4OFF\n1 0 0\n0 0 0 1\n", {"line 1", "4D"}},
      {"binary.off", "OFF BINARY\n", {"binary OFF"}},
      {"huge.off", "OFF\n2000000000 2000000000 0\n0 0 0\n", {"line 2", "promises 2000000000 vertices", "truncated"}},
      {"toolarge.off", "OFF\n99999999999 0 0\n", {"line 2", "too large"}},
      {"negative.off", "OFF\n-3 1 0\n", {"line 2", "vertex count -3 is negative"}},
      {"counts.off", "OFF\n3 x 0\n", {"line 2", "'x' is not a whole number"}},
      {"truncv.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n3 0 1 2\n", {"line 2", "at least 25 bytes, but only 20"}},
      {"truncv2.off", "OFF\n3 1 0\n0.0000 0.0000 0.0000\n1.0000 0.0000 0.0000\n3 0 1 2\n", {"line 5", "vertex 2 has 4 values"}},
      {"truncf.off", "OFF\n3 2 0\n0.0 0.0 0.0\n1.0 0.0 0.0\n0.0 1.0 0.0\n3 0 1 2\n", {"line 6", "ends after 1 of 2 faces"}},
      {"text.off", "OFF\n3 1 0\n0 0 0\n1 O 0\n0 1 0\n3 0 1 2\n", {"line 4", "'O' is not a number"}},
      {"nul.off", std::string("OFF\n3 1 0\n0 0 0\n1 \0 0\n0 1 0\n3 0 1 2\n", 36), {"line 4", "NUL byte"}},
      {"range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", {"line 6", "vertex index 3 is outside 0..2"}},
      {"corners.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", {"line 6", "lists 3 vertex indices"}},
      {"twocorners.off", "OFF\n3 1 0\n0 0 0\n1.0 0 0\n0 1 0\n2 0 1\n", {"line 6", "2 corners"}},
      {"colour.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 red\n", {"line 6", "'red' is not a colour value"}},
      {"noff.off", "NOFF\n1 0 0\n0 0 0\n", {"line 3", "'x y z nx ny nz'"}},
  };
  for (const Case& c : cases) {
    const std::string msg = readError(c.name, c.bytes);
    ASSERT_FALSE(msg.empty()) << c.name << " was read without complaint";
    EXPECT_NE(msg.find(std::string("cannot read '")), std::string::npos) << msg;
    for (const std::string& e : c.expect) EXPECT_NE(msg.find(e), std::string::npos) << c.name << ": " << msg;
  }
}

// The counts of a header are checked against the file size before anything is allocated: even
// 1e12 vertices in a 200-byte file is a prompt refusal.
TEST(MeshIo, HugeHeaderCountsAreRefusedPromptly) {
  const auto t0 = std::chrono::steady_clock::now();
  for (const char* count : {"2147483647", "4294967295", "1000000000000", "18446744073709551615"}) {
    const std::string ply = std::string("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                                        "property float y\nproperty float z\nelement face ") +
                            count + "\nproperty list uint int vertex_indices\nend_header\n" + std::string(40, '\0');
    EXPECT_NE(readError("hugecount.ply", ply).find("can hold at most"), std::string::npos) << count;
    const std::string off = std::string("OFF\n3 ") + count + " 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    EXPECT_FALSE(readError("hugecount.off", off).empty()) << count;
  }
  // An element the reader skips, with no properties at all, costs nothing whatever its count.
  const MeshData d = readMesh(writeText(
      "empty_element.ply", "ply\nformat ascii 1.0\nelement nothing 1000000000000\nelement vertex 3\nproperty float x\n"
                           "property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                           "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"));
  EXPECT_EQ(d.F.rows(), 1);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
}

// The readers work on bytes in memory too (what read_mesh_fuzz and readMesh hand them).
TEST(MeshIo, PlyAndOffReadersOnBytes) {
  const PolygonSoup ply = readPly("ply\nformat ascii 1.0\nelement vertex 3\nproperty int x\nproperty int y\n"
                                  "property int z\nelement face 1\nproperty list uchar uchar vertex_indices\n"
                                  "end_header\n0 0 0\n1 0 0\n0 1 0\n3 2 1 0\n",
                                  "memory");
  ASSERT_EQ(ply.numFaces(), 1);
  EXPECT_EQ(ply.corners, (std::vector<int>{2, 1, 0}));
  EXPECT_EQ(ply.points[1], Eigen::Vector3d(1, 0, 0));
  const PolygonSoup off = readOff("OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n", "memory");
  ASSERT_EQ(off.numFaces(), 1);
  EXPECT_EQ(off.faceSize(0), 4);
  try {
    readOff("OFF\n1 0 0\n", "memory");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot read 'memory': line 2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace flatfit
