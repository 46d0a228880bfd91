// Small meshes and sample loading shared by the tests.
#pragma once

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <set>
#include <string>
#include <utility>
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

// A mesh of the repository's samples/ folder (the tests read nothing outside the repository).
inline std::string samplePath(const std::string& name) {
  return std::string(FLATFIT_SAMPLES_DIR) + "/" + name;
}

inline Patch loadSample(const std::string& name) {
  const MeshData d = readMesh(samplePath(name));
  return makePatch(d.V, d.F);
}

inline TriMesh loadMesh(const std::string& name) {
  const MeshData d = readMesh(samplePath(name));
  return {d.V, d.F};
}

// Midpoint 1-to-4 subdivision of every triangle (boundary edges included), `times` times.
inline TriMesh subdivide(TriMesh m, int times) {
  for (int k = 0; k < times; ++k) {
    std::map<std::pair<int, int>, int> mid;
    std::vector<Eigen::RowVector3d> extra;
    const int nv = static_cast<int>(m.V.rows());
    auto at = [&](int a, int b) {
      const auto key = std::make_pair(std::min(a, b), std::max(a, b));
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      extra.push_back(0.5 * (m.V.row(a) + m.V.row(b)));
      return mid[key] = nv + static_cast<int>(extra.size()) - 1;
    };
    MatrixX3i G(4 * m.F.rows(), 3);
    for (int f = 0; f < m.F.rows(); ++f) {
      const int a = m.F(f, 0), b = m.F(f, 1), c = m.F(f, 2);
      const int ab = at(a, b), bc = at(b, c), ca = at(c, a);
      G.row(4 * f) << a, ab, ca;
      G.row(4 * f + 1) << ab, b, bc;
      G.row(4 * f + 2) << ca, bc, c;
      G.row(4 * f + 3) << ab, bc, ca;
    }
    m.V.conservativeResize(nv + static_cast<int>(extra.size()), 3);
    for (std::size_t i = 0; i < extra.size(); ++i) m.V.row(nv + static_cast<int>(i)) = extra[i];
    m.F = G;
  }
  return m;
}

// A slit (a closed dart) cut into disk mesh m: a path of `steps` edges runs from the boundary
// vertex nearest the centroid straight into the interior, one ring deeper at each step, and
// every vertex of it but the last (the tip) is split in two, so the slit's sides coincide in 3D
// and the tip's faces go all round it (angle sum 360 degrees), as in a sewn-up dart.
inline TriMesh cutSlit(const TriMesh& m, int steps) {
  const Patch P = makePatch(m.V, m.F);
  const Topology& t = P.topology;
  const int n = P.numVertices();
  std::vector<int> depth(n, -1), queue;  // rings from the boundary
  for (int v : t.boundaryLoop) depth[v] = 0, queue.push_back(v);
  for (std::size_t q = 0; q < queue.size(); ++q)
    for (int k = t.adjacencyStart[queue[q]]; k < t.adjacencyStart[queue[q] + 1]; ++k)
      if (depth[t.adjacency[k]] < 0) depth[t.adjacency[k]] = depth[queue[q]] + 1, queue.push_back(t.adjacency[k]);
  const Eigen::RowVector3d centroid = P.V.colwise().mean();
  std::vector<int> path = {*std::min_element(t.boundaryLoop.begin(), t.boundaryLoop.end(), [&](int a, int b) {
    return (P.V.row(a) - centroid).squaredNorm() < (P.V.row(b) - centroid).squaredNorm();
  })};
  Eigen::RowVector3d heading = centroid - P.V.row(path[0]);
  for (int s = 0; s < steps; ++s) {
    const int v = path.back();
    int best = -1;
    double straightest = -HUGE_VAL;
    for (int k = t.adjacencyStart[v]; k < t.adjacencyStart[v + 1]; ++k) {
      const int w = t.adjacency[k];
      if (depth[w] != depth[v] + 1) continue;
      const double c = heading.normalized().dot((P.V.row(w) - P.V.row(v)).normalized());
      if (c > straightest) straightest = c, best = w;
    }
    if (best < 0) break;  // no deeper ring
    heading = P.V.row(best) - P.V.row(v);
    path.push_back(best);
  }
  std::set<std::pair<int, int>> cut;
  for (std::size_t k = 0; k + 1 < path.size(); ++k) cut.insert(std::minmax(path[k], path[k + 1]));
  TriMesh out{P.V, P.F};
  for (std::size_t k = 0; k + 1 < path.size(); ++k) {
    // The faces round path[k] in groups joined across its uncut edges; the second group gets a copy.
    const int v = path[k];
    std::vector<int> faces;
    for (int f = 0; f < P.F.rows(); ++f)
      if ((P.F.row(f).array() == v).any()) faces.push_back(f);
    std::vector<int> group(faces.size());
    std::iota(group.begin(), group.end(), 0);
    const auto root = [&](int i) {
      while (group[i] != i) i = group[i];
      return i;
    };
    for (std::size_t i = 0; i < faces.size(); ++i)
      for (std::size_t j = i + 1; j < faces.size(); ++j)
        for (int a = 0; a < 3; ++a) {
          const int w = P.F(faces[i], a);
          if (w != v && (P.F.row(faces[j]).array() == w).any() && !cut.count(std::minmax(v, w)))
            group[root(static_cast<int>(j))] = root(static_cast<int>(i));
        }
    const int copy = static_cast<int>(out.V.rows());
    out.V.conservativeResize(copy + 1, 3);
    out.V.row(copy) = P.V.row(v);
    for (std::size_t i = 0; i < faces.size(); ++i)
      if (root(static_cast<int>(i)) != root(0))
        for (int a = 0; a < 3; ++a)
          if (out.F(faces[i], a) == v) out.F(faces[i], a) = copy;
  }
  return out;
}

}  // namespace flatfit::test
