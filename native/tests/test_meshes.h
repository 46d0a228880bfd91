// Small meshes and sample loading shared by the tests.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "flatfit/mesh.h"
#include "flatfit/mesh_io.h"

namespace flatfit::test {

struct TriMesh {
  MatrixX3d V;
  MatrixX3i F;
};

// A planar (nx by ny) grid of unit cells in z = 0, two triangles per cell, counter-clockwise.
inline TriMesh grid(int nx, int ny, double size = 1.0) {
  TriMesh m;
  m.V.resize((nx + 1) * (ny + 1), 3);
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) m.V.row(j * (nx + 1) + i) << size * i / nx, size * j / ny, 0.0;
  m.F.resize(2 * nx * ny, 3);
  int f = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
      m.F.row(f++) << a, b, d;
      m.F.row(f++) << a, d, c;
    }
  return m;
}

// Maps grid(nx, ny) onto a cylinder piece of radius r (developable: isometric to the grid).
inline TriMesh cylinderPiece(int nx, int ny, double r, double angle) {
  TriMesh m = grid(nx, ny);
  for (int v = 0; v < m.V.rows(); ++v) {
    const double t = m.V(v, 0) * angle;
    m.V.row(v) << r * std::sin(t), m.V(v, 1), r * (1 - std::cos(t));
  }
  return m;
}

// One mesh per bad-input class of checkPatch, named by problemName(): what `flatfit check` and
// the add-on must refuse.
struct BadInput {
  std::string problem;
  TriMesh mesh;
};

inline std::vector<BadInput> badInputs() {
  std::vector<BadInput> out;
  auto add = [&](const char* name, TriMesh m) { out.push_back({name, std::move(m)}); };
  TriMesh m = grid(3, 3);
  m.F(2, 1) = 99;
  add("index_out_of_range", m);
  m = grid(3, 3);
  m.V(5, 1) = std::nan("");
  add("non_finite_coordinate", m);
  m = grid(3, 3);
  m.V.row(5) = m.V.row(0);
  add("degenerate_face", m);
  m = grid(3, 3);
  m.F.conservativeResize(m.F.rows() + 1, 3);
  m.F.row(m.F.rows() - 1) = m.F.row(4);
  add("duplicate_face", m);
  m = grid(1, 1);
  m.V.conservativeResize(5, 3);
  m.V.row(4) << 0.5, 0.5, 1.0;
  m.F.conservativeResize(3, 3);
  m.F.row(2) << 0, 4, 3;
  add("non_manifold_edge", m);
  m = grid(3, 3);
  std::swap(m.F(4, 1), m.F(4, 2));
  add("inconsistent_orientation", m);
  m.V.resize(5, 3);
  m.V << 0, 0, 0, 1, 0, 0, 1, 1, 0, -1, 0, 0, -1, -1, 0;
  m.F.resize(2, 3);
  m.F << 0, 1, 2, 0, 3, 4;
  add("non_manifold_vertex", m);
  m.V.resize(6, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 5, 0, 0, 6, 0, 0, 5, 1, 0;
  m.F.resize(2, 3);
  m.F << 0, 1, 2, 3, 4, 5;
  add("several_components", m);
  m.V.resize(4, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  m.F.resize(4, 3);
  m.F << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  add("closed", m);
  m = grid(4, 4);
  {
    MatrixX3i F(m.F.rows() - 2, 3);
    for (int f = 0, g = 0; f < m.F.rows(); ++f)
      if (f != 10 && f != 11) F.row(g++) = m.F.row(f);
    m.F = F;
  }
  add("several_boundary_loops", m);
  return out;
}

inline std::string samplePath(const std::string& name) {
  return std::string(FLATFIT_SAMPLES_DIR) + "/" + name;
}

inline Patch loadSample(const std::string& name) {
  const MeshData d = readMesh(samplePath(name));
  return makePatch(d.V, d.F);
}

}  // namespace flatfit::test
