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

inline std::string samplePath(const std::string& name) {
  return std::string(FLATFIT_SAMPLES_DIR) + "/" + name;
}

inline Patch loadSample(const std::string& name) {
  const MeshData d = readMesh(samplePath(name));
  return makePatch(d.V, d.F);
}

}  // namespace flatfit::test
