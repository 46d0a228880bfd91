#include "flatfit/mesh_io.h"

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <algorithm>
#include <array>
#include <charconv>
#include <cstdlib>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <tuple>
#include <sstream>
#include <string_view>
#include <sys/stat.h>

#include "flatfit/off_reader.h"
#include "flatfit/ply_reader.h"
#include "text_tokens.h"

namespace flatfit {
namespace {

using OpenMesh::EdgeHandle;
using OpenMesh::FaceHandle;
using OpenMesh::HalfedgeHandle;
using OpenMesh::VertexHandle;

// An OpenMesh importer (STL only) that records the polygon soup as it is in the file, instead of building
// a half-edge mesh (which would silently drop non-manifold faces before we can report them).
class SoupImporter : public OpenMesh::IO::BaseImporter {
 public:
  std::vector<Eigen::Vector3d> points;
  std::vector<int> corners;
  std::vector<int> faceStart{0};

  VertexHandle add_vertex(const OpenMesh::Vec3f& p) override { return add_vertex(OpenMesh::Vec3d(p)); }
  VertexHandle add_vertex(const OpenMesh::Vec3d& p) override {
    points.emplace_back(p[0], p[1], p[2]);
    return VertexHandle(static_cast<int>(points.size()) - 1);
  }
  VertexHandle add_vertex() override { return add_vertex(OpenMesh::Vec3d(0, 0, 0)); }
  HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return HalfedgeHandle(); }
  FaceHandle add_face(const VHandles& idx) override {
    for (const auto& vh : idx) corners.push_back(vh.idx());
    faceStart.push_back(static_cast<int>(corners.size()));
    return FaceHandle(static_cast<int>(faceStart.size()) - 2);
  }
  FaceHandle add_face(HalfedgeHandle) override { return FaceHandle(); }
  void set_point(VertexHandle vh, const OpenMesh::Vec3f& p) override {
    if (vh.idx() >= 0 && vh.idx() < static_cast<int>(points.size())) points[vh.idx()] = {p[0], p[1], p[2]};
  }
  // Attributes flatfit does not use.
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<OpenMesh::Vec2f>&) override {}
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<OpenMesh::Vec3f>&) override {}
  void set_texcoord(VertexHandle, const OpenMesh::Vec2f&) override {}
  void set_texcoord(VertexHandle, const OpenMesh::Vec3f&) override {}
  void set_face_texindex(FaceHandle, int) override {}
  void set_halfedge(VertexHandle, HalfedgeHandle) override {}
  void set_normal(VertexHandle, const OpenMesh::Vec3f&) override {}
  void set_normal(VertexHandle, const OpenMesh::Vec3d&) override {}
  void set_color(VertexHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(VertexHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(VertexHandle, const OpenMesh::Vec3f&) override {}
  void set_color(VertexHandle, const OpenMesh::Vec4f&) override {}
  void set_status(VertexHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_next(HalfedgeHandle, HalfedgeHandle) override {}
  void set_face(HalfedgeHandle, FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(HalfedgeHandle, const OpenMesh::Vec2f&) override {}
  void set_texcoord(HalfedgeHandle, const OpenMesh::Vec3f&) override {}
  void set_status(HalfedgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec3f&) override {}
  void set_color(EdgeHandle, const OpenMesh::Vec4f&) override {}
  void set_status(EdgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_normal(FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_normal(FaceHandle, const OpenMesh::Vec3d&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec4f&) override {}
  void set_status(FaceHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void add_texture_information(int, std::string) override {}
  size_t n_vertices() const override { return points.size(); }
  size_t n_faces() const override { return faceStart.size() - 1; }
  size_t n_edges() const override { return 0; }

};

std::string extensionOf(const std::string& path) {
  const auto dot = path.find_last_of('.');
  if (dot == std::string::npos) return "";
  std::string ext = path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext;
}

// OBJ is parsed here rather than by OpenMesh, whose OBJ reader hands texture coordinates over
// as float: patterns must keep double precision, or strains recomputed from a result file
// would carry ~1e-6 of round-off. Handles v, vt and f (v, v/t, v//n, v/t/n, negative indices).
struct Soup {
  PolygonSoup mesh;
  std::vector<Eigen::Vector2d> vertexUV;
  std::vector<char> hasVertexUV;
  std::vector<Eigen::Vector2d> texcoords;  // the vt lines
  std::vector<int> cornerTex;              // vt of each corner (-1: none), parallel to mesh.corners
};

// Whole file in memory, lines as views, numbers by std::from_chars (text_tokens.h): a line-wise
// istringstream took 0.9 s for the 8.7 MB saddle x3 (221k faces), more than its CVD coarsening.
Soup parseObj(const std::string& bytes, const std::string& path) {
  Soup s;
  std::vector<Eigen::Vector3d>& points = s.mesh.points;
  std::vector<Eigen::Vector2d>& texcoords = s.texcoords;
  std::vector<int>& cornerTex = s.cornerTex;
  int lineNo = 0;
  auto bad = [&](const std::string& what) {
    return std::runtime_error("cannot read '" + path + "': line " + std::to_string(lineNo) + ": " + what);
  };
  std::vector<std::string_view> words;
  const std::string_view text(bytes);
  for (std::size_t begin = 0; begin < text.size();) {
    std::size_t end = text.find('\n', begin);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view line = text.substr(begin, end - begin);
    begin = end + 1;
    ++lineNo;
    // A text OBJ holds no control characters but tabs, form feeds and line ends: anything else
    // is another kind of file under an .obj name (an image, an archive, a binary mesh).
    for (std::size_t k = 0; k < line.size(); ++k) {
      const unsigned char c = static_cast<unsigned char>(line[k]);
      if (c < 0x20 && c != '\t' && c != '\r' && c != '\f' && c != '\v') {
        char what[64];
        std::snprintf(what, sizeof what, "binary data (byte 0x%02x at offset %zu)", c,
                      static_cast<std::size_t>(line.data() - text.data()) + k);
        throw bad(std::string(what) + ": this is not an OBJ text file");
      }
    }
    words.clear();
    tokens::splitWords(line, words);
    if (words.empty() || words[0][0] == '#') continue;
    const std::string_view tag = words[0];
    if (tag == "v") {
      if (words.size() < 4) throw bad("a vertex needs three coordinates");
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k)
        if (!tokens::parseReal(words[k + 1], p[k])) throw bad("'" + std::string(words[k + 1]) + "' is not a number");
      points.push_back(p);
    } else if (tag == "vt") {
      Eigen::Vector2d t(0, 0);
      if (words.size() < 2 || !tokens::parseReal(words[1], t[0])) throw bad("a texture coordinate needs a number");
      if (words.size() > 2 && !tokens::parseReal(words[2], t[1])) t[1] = 0;
      texcoords.push_back(t);
    } else if (tag == "f") {
      for (std::size_t w = 1; w < words.size(); ++w) {
        const std::string_view corner = words[w];
        auto resolve = [&](std::string_view tok, std::size_t n) -> int {
          long long i = 0;
          if (!tokens::parseInteger(tok, i)) throw bad("'" + std::string(corner) + "' is not a face corner");
          if (i > 0) return i > std::numeric_limits<int>::max() ? -1 : static_cast<int>(i - 1);
          if (i < 0) return i < -static_cast<long long>(n) ? -1 : static_cast<int>(static_cast<long long>(n) + i);
          return -1;  // index 0 is invalid in OBJ: left for validation to report
        };
        const auto slash = corner.find('/');
        s.mesh.corners.push_back(resolve(corner.substr(0, slash), points.size()));
        int t = -1;
        if (slash != std::string_view::npos) {
          const auto slash2 = corner.find('/', slash + 1);
          const std::string_view tt =
              corner.substr(slash + 1, slash2 == std::string_view::npos ? std::string_view::npos : slash2 - slash - 1);
          if (!tt.empty()) t = resolve(tt, texcoords.size());
        }
        cornerTex.push_back(t);
      }
      if (words.size() < 4) throw bad("a face needs at least three corners");
      s.mesh.faceStart.push_back(static_cast<int>(s.mesh.corners.size()));
    }
  }
  if (points.empty() && s.mesh.numFaces() == 0)
    throw std::runtime_error("cannot read '" + path + "': " +
                             (lineNo == 0 ? std::string("the file is empty")
                                          : "no 'v' or 'f' line in its " + std::to_string(lineNo) + " lines") +
                             ": an OBJ mesh lists its vertices as 'v x y z' and its triangles as 'f a b c'");
  s.vertexUV.assign(points.size(), Eigen::Vector2d(0, 0));
  s.hasVertexUV.assign(points.size(), 0);
  for (std::size_t c = 0; c < s.mesh.corners.size(); ++c) {
    const int v = s.mesh.corners[c], t = cornerTex[c];
    if (v >= 0 && v < static_cast<int>(points.size()) && t >= 0 && t < static_cast<int>(texcoords.size())) {
      s.vertexUV[v] = texcoords[t];
      s.hasVertexUV[v] = 1;
    }
  }
  return s;
}

// STL stays with OpenMesh: its reader merges the per-facet corners into shared vertices, and it
// neither hung nor crashed on truncated / garbage ASCII and binary files (fuzzed by read_mesh_fuzz).
Soup readStlWithOpenMesh(const std::string& path) {
  SoupImporter importer;
  OpenMesh::IO::Options opt;
  if (!OpenMesh::IO::IOManager().read(path, importer, opt))
    throw std::runtime_error("cannot read '" + path + "': the file is not a valid .stl mesh");
  Soup s;
  s.mesh.points = std::move(importer.points);
  s.mesh.corners = std::move(importer.corners);
  s.mesh.faceStart = std::move(importer.faceStart);
  return s;
}

// The whole file, for the PLY and OFF readers (they check every count against its size).
std::string readFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (!in || size < 0) throw std::runtime_error("cannot read '" + path + "': I/O error");
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.seekg(0, std::ios::beg);
  if (size > 0 && !in.read(&bytes[0], size)) throw std::runtime_error("cannot read '" + path + "': I/O error");
  return bytes;
}

}  // namespace

MeshData readMesh(const std::string& path, bool allowPolygons) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0)
    throw std::runtime_error("cannot open '" + path + "': no such file");
  if (!S_ISREG(st.st_mode)) throw std::runtime_error("cannot open '" + path + "': not a file");
  if (!std::ifstream(path).good())
    throw std::runtime_error("cannot open '" + path + "': permission denied or unreadable");
  const std::string ext = extensionOf(path);
  if (ext != "obj" && ext != "ply" && ext != "off" && ext != "stl")
    throw std::runtime_error("cannot read '" + path + "': unknown format '." + ext +
                             "' (flatfit reads .obj, .ply, .off and .stl)");

  Soup soup;
  if (ext == "obj") soup = parseObj(readFileBytes(path), path);
  else if (ext == "stl") soup = readStlWithOpenMesh(path);
  else if (ext == "ply") soup.mesh = readPly(readFileBytes(path), path);
  else soup.mesh = readOff(readFileBytes(path), path);
  const PolygonSoup& mesh = soup.mesh;

  MeshData m;
  m.numFileFaces = mesh.numFaces();
  m.V.resize(static_cast<Eigen::Index>(mesh.points.size()), 3);
  for (std::size_t i = 0; i < mesh.points.size(); ++i) m.V.row(i) = mesh.points[i].transpose();
  std::vector<std::array<int, 3>> tris, trisTex;
  tris.reserve(static_cast<std::size_t>(mesh.numFaces()));
  const bool cornerTex = soup.cornerTex.size() == mesh.corners.size() &&
                         std::all_of(soup.cornerTex.begin(), soup.cornerTex.end(), [&](int t) {
                           return t >= 0 && t < static_cast<int>(soup.texcoords.size());
                         });
  for (int f = 0; f < mesh.numFaces(); ++f) {
    const int* poly = mesh.corners.data() + mesh.faceStart[f];
    const int n = mesh.faceSize(f);
    if (n == 3) {
      tris.push_back({poly[0], poly[1], poly[2]});
      if (cornerTex) {
        const int* t = soup.cornerTex.data() + mesh.faceStart[f];
        trisTex.push_back({t[0], t[1], t[2]});
      }
    } else {
      m.polygonFaces.push_back(f);
      if (allowPolygons && n > 3)  // fan triangulation, for callers that asked for it
        for (int k = 1; k + 1 < n; ++k) tris.push_back({poly[0], poly[k], poly[k + 1]});
    }
  }
  if (!m.polygonFaces.empty() && !allowPolygons) {
    std::ostringstream s;
    s << "'" << path << "' has " << m.polygonFaces.size()
      << " faces that are not triangles (first: face " << m.polygonFaces[0] << " with "
      << mesh.faceSize(m.polygonFaces[0])
      << " corners). flatfit needs a triangle mesh: triangulate it first (Blender: Face > "
         "Triangulate Faces, Ctrl+T).";
    throw std::runtime_error(s.str());
  }
  m.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (std::size_t f = 0; f < tris.size(); ++f) m.F.row(f) << tris[f][0], tris[f][1], tris[f][2];
  if (cornerTex && m.polygonFaces.empty()) {
    m.texcoords.resize(static_cast<Eigen::Index>(soup.texcoords.size()), 2);
    for (std::size_t i = 0; i < soup.texcoords.size(); ++i) m.texcoords.row(i) = soup.texcoords[i].transpose();
    m.FT.resize(m.F.rows(), 3);
    for (std::size_t f = 0; f < trisTex.size(); ++f) m.FT.row(f) << trisTex[f][0], trisTex[f][1], trisTex[f][2];
  }
  if (!mesh.points.empty() && !soup.hasVertexUV.empty() &&
      std::all_of(soup.hasVertexUV.begin(), soup.hasVertexUV.end(), [](char c) { return c; })) {
    m.U.resize(static_cast<Eigen::Index>(mesh.points.size()), 2);
    for (std::size_t i = 0; i < mesh.points.size(); ++i) m.U.row(i) = soup.vertexUV[i].transpose();
  }
  return m;
}

MeshData splitAtTexcoordSeams(const MeshData& m) {
  if (m.FT.rows() != m.F.rows() || m.F.rows() == 0) return m;
  // The vt of each vertex's first corner keeps the vertex; each other pattern point it meets
  // (vt lines with other coordinates) makes a copy.
  std::vector<int> first(m.V.rows(), -1);
  std::map<std::tuple<int, double, double>, int> copies;
  std::vector<int> copyOf;  // the vertex each copy repeats
  std::vector<int> copyTex;
  MeshData out = m;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int v = m.F(f, k), t = m.FT(f, k);
      if (first[v] < 0) first[v] = t;
      if (m.texcoords.row(first[v]) == m.texcoords.row(t)) continue;
      auto [it, added] = copies.emplace(std::make_tuple(v, m.texcoords(t, 0), m.texcoords(t, 1)),
                                        static_cast<int>(m.V.rows() + copyOf.size()));
      if (added) {
        copyOf.push_back(v);
        copyTex.push_back(t);
      }
      out.F(f, k) = it->second;
    }
  out.V.conservativeResize(m.V.rows() + static_cast<Eigen::Index>(copyOf.size()), 3);
  out.U.resize(out.V.rows(), 2);
  for (Eigen::Index v = 0; v < m.V.rows(); ++v)
    out.U.row(v) = first[v] >= 0 ? Eigen::RowVector2d(m.texcoords.row(first[v])) : Eigen::RowVector2d::Zero();
  for (std::size_t c = 0; c < copyOf.size(); ++c) {
    out.V.row(m.V.rows() + static_cast<Eigen::Index>(c)) = m.V.row(copyOf[c]);
    out.U.row(m.V.rows() + static_cast<Eigen::Index>(c)) = m.texcoords.row(copyTex[c]);
  }
  return out;
}

void writeResultObj(const std::string& path, const MatrixX3d& V, const MatrixX2d& U,
                    const MatrixX3i& F, const std::string& header) {
  std::unique_ptr<FILE, int (*)(FILE*)> file(std::fopen(path.c_str(), "w"), &std::fclose);
  if (!file) throw std::runtime_error("cannot write '" + path + "': check the folder exists and is writable");
  FILE* out = file.get();
  std::istringstream lines(header);
  for (std::string line; std::getline(lines, line);) std::fprintf(out, "# %s\n", line.c_str());
  // Lines are formatted with std::to_chars into a buffer written in blocks: the same text as
  // printf's "%.17g" / "%d" (to_chars with a precision is specified as printf in the C locale),
  // about 4x faster than one fprintf per line at 500k faces.
  std::string buffer;
  buffer.reserve(1 << 20);
  char number[32];
  const auto put = [&](auto value, auto... format) {
    const auto end = std::to_chars(number, number + sizeof number, value, format...).ptr;
    buffer.append(number, end);
  };
  const auto flush = [&](bool always) {
    if (!always && buffer.size() < (1 << 20) - 256) return;
    std::fwrite(buffer.data(), 1, buffer.size(), out);
    buffer.clear();
  };
  for (int i = 0; i < V.rows(); ++i) {
    buffer += "v ";
    for (int k = 0; k < 3; ++k) {
      if (k) buffer += ' ';
      put(V(i, k), std::chars_format::general, 17);
    }
    buffer += '\n';
    flush(false);
  }
  for (int i = 0; i < U.rows(); ++i) {
    buffer += "vt ";
    put(U(i, 0), std::chars_format::general, 17);
    buffer += ' ';
    put(U(i, 1), std::chars_format::general, 17);
    buffer += '\n';
    flush(false);
  }
  const bool uv = U.rows() == V.rows();
  for (int f = 0; f < F.rows(); ++f) {
    buffer += 'f';
    for (int k = 0; k < 3; ++k) {
      buffer += ' ';
      put(F(f, k) + 1);
      if (uv) {
        buffer += '/';
        put(F(f, k) + 1);
      }
    }
    buffer += '\n';
    flush(false);
  }
  flush(true);
  if (std::ferror(out)) throw std::runtime_error("error while writing '" + path + "' (disk full?)");
}

void writePatternSvg(const std::string& path, const MatrixX2d& U, const MatrixX3i& F,
                     const std::vector<int>& loop, bool withTriangles, const std::string& unit) {
  std::unique_ptr<FILE, int (*)(FILE*)> file(std::fopen(path.c_str(), "w"), &std::fclose);
  if (!file) throw std::runtime_error("cannot write '" + path + "': check the folder exists and is writable");
  FILE* out = file.get();
  const Eigen::RowVector2d lo = U.colwise().minCoeff(), hi = U.colwise().maxCoeff();
  const Eigen::RowVector2d size = hi - lo;
  const double pad = 0.02 * size.maxCoeff();
  const double w = size.x() + 2 * pad, h = size.y() + 2 * pad;
  // SVG's y axis points down: flip y so the pattern reads as seen from the front.
  auto X = [&](int v) { return U(v, 0) - lo.x() + pad; };
  auto Y = [&](int v) { return hi.y() - U(v, 1) + pad; };
  std::fprintf(out, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.6g%s\" height=\"%.6g%s\" viewBox=\"0 0 %.9g %.9g\">\n",
               w, unit.c_str(), h, unit.c_str(), w, h);
  const double stroke = 0.002 * size.maxCoeff();
  if (withTriangles) {
    std::fprintf(out, "<g stroke=\"#9aa7b8\" stroke-width=\"%.6g\" fill=\"none\">\n", 0.4 * stroke);
    for (int f = 0; f < F.rows(); ++f)
      std::fprintf(out, "<path d=\"M%.9g %.9gL%.9g %.9gL%.9g %.9gZ\"/>\n", X(F(f, 0)), Y(F(f, 0)),
                   X(F(f, 1)), Y(F(f, 1)), X(F(f, 2)), Y(F(f, 2)));
    std::fprintf(out, "</g>\n");
  }
  std::fprintf(out, "<path fill=\"none\" stroke=\"#000\" stroke-width=\"%.6g\" d=\"", stroke);
  for (std::size_t i = 0; i < loop.size(); ++i)
    std::fprintf(out, "%s%.9g %.9g", i ? "L" : "M", X(loop[i]), Y(loop[i]));
  std::fprintf(out, "Z\"/>\n</svg>\n");
  if (std::ferror(out)) throw std::runtime_error("error while writing '" + path + "' (disk full?)");
}

}  // namespace flatfit
