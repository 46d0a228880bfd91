#include "flatfit/mesh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

namespace flatfit {
namespace {

std::string listIndices(const std::vector<int>& idx, std::size_t shown = 8) {
  std::ostringstream s;
  for (std::size_t i = 0; i < idx.size() && i < shown; ++i) s << (i ? ", " : "") << idx[i];
  if (idx.size() > shown) s << ", ... (" << idx.size() << " in all)";
  return s.str();
}

MeshCheck fail(MeshProblem p, std::string msg, std::vector<int> vertices, std::vector<int> faces) {
  MeshCheck c;
  c.problem = p;
  c.message = std::move(msg);
  c.vertices = std::move(vertices);
  c.faces = std::move(faces);
  return c;
}

// Union-find over faces, for connected components.
struct DisjointSets {
  std::vector<int> parent;
  explicit DisjointSets(int n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void unite(int a, int b) { parent[find(a)] = find(b); }
};

// Boundary loops from the boundary half-edges (those without a twin). Assumes a manifold,
// oriented mesh whose boundary vertices have one outgoing boundary half-edge each.
std::vector<std::vector<int>> boundaryLoops(const std::unordered_map<int, int>& nextOnBoundary) {
  std::vector<std::vector<int>> loops;
  std::unordered_map<int, char> seen;
  std::vector<int> starts;
  for (const auto& kv : nextOnBoundary) starts.push_back(kv.first);
  std::sort(starts.begin(), starts.end());
  for (int s : starts) {
    if (seen.count(s)) continue;
    std::vector<int> loop;
    int v = s;
    while (!seen.count(v)) {
      seen[v] = 1;
      loop.push_back(v);
      v = nextOnBoundary.at(v);
    }
    loops.push_back(std::move(loop));
  }
  return loops;
}

// Sorts index tuples (std::array, first entry a vertex in [0, nv)) lexicographically: a counting
// sort on the first entry, then std::sort within each short bucket. O(n) on meshes instead of
// O(n log n): the edge and topology tables are rebuilt after every multiscale stage and for every
// metric, and one full sort of the half-edges was 18 % of the saddle x3's fit (221k faces).
template <std::size_t N>
void sortByFirstVertex(std::vector<std::array<int, N>>& items, int nv) {
  std::vector<int> start(nv + 1, 0);
  for (const auto& x : items) ++start[x[0] + 1];
  for (int v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<std::array<int, N>> sorted(items.size());
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (const auto& x : items) sorted[fill[x[0]]++] = x;
  for (int v = 0; v < nv; ++v) std::sort(sorted.begin() + start[v], sorted.begin() + start[v + 1]);
  items.swap(sorted);
}

}  // namespace

const char* problemName(MeshProblem p) {
  switch (p) {
    case MeshProblem::None: return "ok";
    case MeshProblem::Empty: return "empty";
    case MeshProblem::IndexOutOfRange: return "index_out_of_range";
    case MeshProblem::NonFiniteCoordinate: return "non_finite_coordinate";
    case MeshProblem::DegenerateFace: return "degenerate_face";
    case MeshProblem::DuplicateFace: return "duplicate_face";
    case MeshProblem::NonManifoldEdge: return "non_manifold_edge";
    case MeshProblem::InconsistentOrientation: return "inconsistent_orientation";
    case MeshProblem::NonManifoldVertex: return "non_manifold_vertex";
    case MeshProblem::SeveralComponents: return "several_components";
    case MeshProblem::Closed: return "closed";
    case MeshProblem::SeveralBoundaryLoops: return "several_boundary_loops";
    case MeshProblem::NotADisk: return "not_a_disk";
  }
  return "unknown";
}

double boundingBoxDiagonal(const MatrixX3d& V) {
  if (V.rows() == 0) return 0.0;
  return (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm();
}

double surfaceArea(const MatrixX3d& V, const MatrixX3i& F) {
  double a = 0;
  for (int f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d e1 = V.row(F(f, 1)) - V.row(F(f, 0));
    const Eigen::Vector3d e2 = V.row(F(f, 2)) - V.row(F(f, 0));
    a += 0.5 * e1.cross(e2).norm();
  }
  return a;
}

double patternSignedArea(const MatrixX2d& U, const MatrixX3i& F, int f) {
  const Eigen::Vector2d a = U.row(F(f, 1)) - U.row(F(f, 0));
  const Eigen::Vector2d b = U.row(F(f, 2)) - U.row(F(f, 0));
  return 0.5 * (a.x() * b.y() - a.y() * b.x());
}

Eigen::Vector3d triangleNormal(const MatrixX3d& V, const MatrixX3i& F, int f) {
  const Eigen::Vector3d a = V.row(F(f, 1)) - V.row(F(f, 0));
  const Eigen::Vector3d b = V.row(F(f, 2)) - V.row(F(f, 0));
  return a.cross(b);
}

double boundaryLength(const MatrixX3d& V, const std::vector<int>& loop) {
  double l = 0;
  for (std::size_t i = 0; i < loop.size(); ++i)
    l += (V.row(loop[(i + 1) % loop.size()]) - V.row(loop[i])).norm();
  return l;
}

double Patch::diagonal() const { return boundingBoxDiagonal(V); }

MeshCheck checkPatch(const MatrixX3d& V, const MatrixX3i& F) {
  const int nv = static_cast<int>(V.rows());
  const int nf = static_cast<int>(F.rows());
  if (nv == 0 || nf == 0)
    return fail(MeshProblem::Empty,
                "The mesh is empty (" + std::to_string(nv) + " vertices, " + std::to_string(nf) +
                    " faces): a patch needs at least one triangle.",
                {}, {});

  // Index range.
  std::vector<int> badFaces;
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (F(f, k) < 0 || F(f, k) >= nv) {
        badFaces.push_back(f);
        break;
      }
  if (!badFaces.empty())
    return fail(MeshProblem::IndexOutOfRange,
                "Faces " + listIndices(badFaces) + " refer to vertices outside 0.." +
                    std::to_string(nv - 1) + ". The file is corrupt: re-export it.",
                {}, badFaces);

  std::vector<char> referenced(nv, 0);
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) referenced[F(f, k)] = 1;

  // Coordinates of referenced vertices must be finite.
  std::vector<int> badVerts;
  for (int v = 0; v < nv; ++v)
    if (referenced[v] && !V.row(v).allFinite()) badVerts.push_back(v);
  if (!badVerts.empty())
    return fail(MeshProblem::NonFiniteCoordinate,
                "Vertices " + listIndices(badVerts) +
                    " have NaN or infinite coordinates. Delete or move them.",
                badVerts, {});

  // Zero-area faces: the cross product is negligible against the longest edge (covers repeated
  // vertices, coincident positions and needles whose angles vanish in double precision).
  for (int f = 0; f < nf; ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    const double longest = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    const double twiceArea = (b - a).cross(c - a).norm();
    if (F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 0) == F(f, 2) || longest == 0.0 ||
        twiceArea <= 1e-12 * longest)
      badFaces.push_back(f);
  }
  if (!badFaces.empty()) {
    std::vector<int> vs;
    for (int f : badFaces)
      for (int k = 0; k < 3; ++k) vs.push_back(F(f, k));
    std::sort(vs.begin(), vs.end());
    vs.erase(std::unique(vs.begin(), vs.end()), vs.end());
    return fail(MeshProblem::DegenerateFace,
                std::to_string(badFaces.size()) + " faces have zero area (faces " +
                    listIndices(badFaces) +
                    "). Merge by distance or dissolve degenerate faces, then try again.",
                vs, badFaces);
  }

  // Duplicate faces (same vertex set).
  {
    std::vector<std::array<int, 4>> sorted(nf);  // (sorted vertices, face)
    for (int f = 0; f < nf; ++f) {
      sorted[f] = {F(f, 0), F(f, 1), F(f, 2), f};
      std::sort(sorted[f].begin(), sorted[f].begin() + 3);
    }
    sortByFirstVertex(sorted, nv);
    for (int i = 1; i < nf; ++i)
      if (std::equal(sorted[i].begin(), sorted[i].begin() + 3, sorted[i - 1].begin())) {
        badFaces.push_back(sorted[i - 1][3]);
        badFaces.push_back(sorted[i][3]);
      }
    if (!badFaces.empty()) {
      std::sort(badFaces.begin(), badFaces.end());
      badFaces.erase(std::unique(badFaces.begin(), badFaces.end()), badFaces.end());
      return fail(MeshProblem::DuplicateFace,
                  "Faces " + listIndices(badFaces) +
                      " are duplicates (same three vertices). Delete the duplicates.",
                  {}, badFaces);
    }
  }

  // Edges: non-manifold (3+ faces) and orientation (a directed half-edge used twice). The
  // half-edges h = 3 f + k (corner k to corner k + 1 of face f) sorted by undirected edge, then
  // by h: each edge is one run, its faces in increasing order.
  std::vector<std::array<int, 3>> half(3 * static_cast<std::size_t>(nf));  // (min, max, h)
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      half[3 * f + k] = {std::min(a, b), std::max(a, b), 3 * f + k};
    }
  sortByFirstVertex(half, nv);
  const auto sameEdge = [&](std::size_t i, std::size_t j) {
    return half[i][0] == half[j][0] && half[i][1] == half[j][1];
  };
  const auto from = [&](int h) { return F(h / 3, h % 3); };
  const auto to = [&](int h) { return F(h / 3, (h % 3 + 1) % 3); };
  std::vector<int> opposite(3 * static_cast<std::size_t>(nf), -1);  // twin half-edge, -1 on the boundary
  int numEdges = 0;
  std::vector<int> orientFaces, orientVerts, nmVerts, nmFaces;
  for (std::size_t i = 0; i < half.size();) {
    std::size_t j = i + 1;
    while (j < half.size() && sameEdge(i, j)) ++j;
    ++numEdges;
    if (j - i > 2) {
      nmVerts.push_back(half[i][0]);
      nmVerts.push_back(half[i][1]);
      for (std::size_t s = i; s < j; ++s) nmFaces.push_back(half[s][2] / 3);
    }
    // A half-edge repeated in the same direction: paired with the first face that has it.
    for (std::size_t t = i + 1; t < j; ++t)
      for (std::size_t s = i; s < t; ++s) {
        const int hs = half[s][2], ht = half[t][2];
        if (from(hs) != from(ht)) continue;
        const bool firstOfDirection = [&] {
          for (std::size_t r = i; r < s; ++r)
            if (from(half[r][2]) == from(hs)) return false;
          return true;
        }();
        if (!firstOfDirection) continue;
        orientFaces.push_back(hs / 3);
        orientFaces.push_back(ht / 3);
        orientVerts.push_back(from(ht));
        orientVerts.push_back(to(ht));
      }
    if (j - i == 2) {
      opposite[half[i][2]] = half[i + 1][2];
      opposite[half[i + 1][2]] = half[i][2];
    }
    i = j;
  }
  auto sortUnique = [](std::vector<int>& v) {
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end()), v.end());
  };
  if (!nmFaces.empty()) {
    sortUnique(nmVerts);
    sortUnique(nmFaces);
    return fail(MeshProblem::NonManifoldEdge,
                "Non-manifold edges: faces " + listIndices(nmFaces) +
                    " share edges with two other faces (edge vertices " + listIndices(nmVerts) +
                    "). Separate or delete the extra faces (Select > Select All by Trait > Non "
                    "Manifold).",
                nmVerts, nmFaces);
  }
  if (!orientFaces.empty()) {
    sortUnique(orientFaces);
    sortUnique(orientVerts);
    return fail(MeshProblem::InconsistentOrientation,
                "Faces " + listIndices(orientFaces) +
                    " are oriented inconsistently with their neighbours (flipped normals). "
                    "Recalculate normals (Mesh > Normals > Recalculate Outside).",
                orientVerts, orientFaces);
  }
  // From here every edge has one or two faces, and two faces have opposite half-edges.

  // Non-manifold vertices: the faces around a vertex must form a single fan. Walk the fan
  // through the twins: around v, face f with corner k (v -> next, prev -> v) continues into the
  // faces of the twins of those two half-edges.
  {
    std::vector<int> faceCount(nv, 0);
    for (int f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) ++faceCount[F(f, k)];
    std::vector<int> firstFace(nv, -1);
    for (int f = nf - 1; f >= 0; --f)
      for (int k = 0; k < 3; ++k) firstFace[F(f, k)] = f;
    std::vector<int> visitedFor(nf, -1);  // face -> the vertex whose fan reached it
    std::vector<int> stack;
    for (int v = 0; v < nv; ++v) {
      if (faceCount[v] == 0) continue;
      stack.assign(1, firstFace[v]);
      visitedFor[firstFace[v]] = v;
      int reached = 1;
      while (!stack.empty()) {
        const int f = stack.back();
        stack.pop_back();
        for (int k = 0; k < 3; ++k) {
          if (F(f, k) != v) continue;
          for (int h : {3 * f + k, 3 * f + (k + 2) % 3}) {
            const int o = opposite[h];
            if (o < 0 || visitedFor[o / 3] == v) continue;
            visitedFor[o / 3] = v;
            ++reached;
            stack.push_back(o / 3);
          }
        }
      }
      if (reached != faceCount[v]) badVerts.push_back(v);
    }
    if (!badVerts.empty())
      return fail(MeshProblem::NonManifoldVertex,
                  "Non-manifold vertices " + listIndices(badVerts) +
                      ": the faces around each form several separate fans (surfaces touching at a "
                      "point). Rip the vertex apart or delete one of the fans.",
                  badVerts, {});
  }

  // Connected components (through shared edges).
  DisjointSets sets(nf);
  for (int h = 0; h < 3 * nf; ++h)
    if (opposite[h] > h) sets.unite(h / 3, opposite[h] / 3);
  int components = 0;
  for (int f = 0; f < nf; ++f) components += sets.find(f) == f;
  if (components > 1) {
    std::unordered_map<int, int> sizes;
    for (int f = 0; f < nf; ++f) ++sizes[sets.find(f)];
    int largest = std::max_element(sizes.begin(), sizes.end(), [](auto& a, auto& b) {
                    return a.second < b.second;
                  })->first;
    for (int f = 0; f < nf; ++f)
      if (sets.find(f) != largest) badFaces.push_back(f);
    return fail(MeshProblem::SeveralComponents,
                "The mesh has " + std::to_string(sizes.size()) +
                    " separate parts; flatfit works on one connected patch. " +
                    std::to_string(badFaces.size()) +
                    " faces lie outside the largest part: separate them (Mesh > Separate > By "
                    "Loose Parts) and fit each part on its own.",
                {}, badFaces);
  }

  // Boundary loops.
  std::unordered_map<int, int> nextOnBoundary;
  for (int h = 0; h < 3 * nf; ++h)
    if (opposite[h] < 0) nextOnBoundary[from(h)] = to(h);
  if (nextOnBoundary.empty())
    return fail(MeshProblem::Closed,
                "The mesh is closed (it has no boundary). flatfit needs an open, disk-shaped "
                "patch: cut the surface along a seam or delete some faces to open it.",
                {}, {});
  const auto loops = boundaryLoops(nextOnBoundary);
  if (loops.size() > 1) {
    // Report the vertices of every loop except the longest (the holes).
    std::size_t outer = 0;
    for (std::size_t i = 1; i < loops.size(); ++i)
      if (loops[i].size() > loops[outer].size()) outer = i;
    for (std::size_t i = 0; i < loops.size(); ++i)
      if (i != outer) badVerts.insert(badVerts.end(), loops[i].begin(), loops[i].end());
    return fail(MeshProblem::SeveralBoundaryLoops,
                "The patch has " + std::to_string(loops.size()) +
                    " boundary loops (holes); it must have exactly one. Fill the holes (select "
                    "their edges, press F) or cut the patch so that it becomes a disk.",
                badVerts, {});
  }

  // Euler characteristic of a disk is 1; anything else means handles.
  const int usedVerts = static_cast<int>(std::count(referenced.begin(), referenced.end(), 1));
  const int chi = usedVerts - numEdges + nf;
  if (chi != 1)
    return fail(MeshProblem::NotADisk,
                "The patch is not a topological disk (V - E + F = " + std::to_string(chi) +
                    ", a disk has 1): it has " + std::to_string((1 - chi) / 2) +
                    " handle(s). Cut through each handle so that the patch becomes a disk.",
                {}, {});
  return {};
}

MatrixX2i uniqueEdges(const MatrixX3i& F) {
  if (F.size() > 0 && F.minCoeff() < 0) throw std::invalid_argument("uniqueEdges: negative vertex index");
  std::vector<std::array<int, 2>> e;
  e.reserve(3 * F.rows());
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      e.push_back({std::min(a, b), std::max(a, b)});
    }
  sortByFirstVertex(e, F.size() > 0 ? F.maxCoeff() + 1 : 0);
  e.erase(std::unique(e.begin(), e.end()), e.end());
  MatrixX2i E(e.size(), 2);
  for (std::size_t i = 0; i < e.size(); ++i) E.row(i) << e[i][0], e[i][1];
  return E;
}

Topology buildTopology(int nv, const MatrixX3i& F) {
  const int nf = static_cast<int>(F.rows());
  Topology t;
  std::vector<std::array<int, 4>> half(3 * nf);  // (min, max, face, corner)
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, (k + 1) % 3), b = F(f, (k + 2) % 3);  // edge opposite corner k
      half[3 * f + k] = {std::min(a, b), std::max(a, b), f, k};
    }
  sortByFirstVertex(half, nv);
  std::vector<std::array<int, 2>> edges;
  std::vector<std::array<int, 2>> edgeFaces;
  t.faceEdges.resize(nf, 3);
  for (std::size_t i = 0; i < half.size(); ++i) {
    if (i == 0 || half[i][0] != half[i - 1][0] || half[i][1] != half[i - 1][1]) {
      edges.push_back({half[i][0], half[i][1]});
      edgeFaces.push_back({half[i][2], -1});
    } else {
      edgeFaces.back()[1] = half[i][2];
    }
    t.faceEdges(half[i][2], half[i][3]) = static_cast<int>(edges.size()) - 1;
  }
  const int ne = static_cast<int>(edges.size());
  t.edges.resize(ne, 2);
  t.edgeFaces.resize(ne, 2);
  for (int e = 0; e < ne; ++e) {
    t.edges.row(e) << edges[e][0], edges[e][1];
    t.edgeFaces.row(e) << edgeFaces[e][0], edgeFaces[e][1];
  }

  // Vertex adjacency (CSR).
  t.adjacencyStart.assign(nv + 1, 0);
  for (int e = 0; e < ne; ++e) {
    ++t.adjacencyStart[edges[e][0] + 1];
    ++t.adjacencyStart[edges[e][1] + 1];
  }
  for (int v = 0; v < nv; ++v) t.adjacencyStart[v + 1] += t.adjacencyStart[v];
  t.adjacency.resize(2 * ne);
  std::vector<int> fill(t.adjacencyStart.begin(), t.adjacencyStart.end() - 1);
  for (int e = 0; e < ne; ++e) {
    t.adjacency[fill[edges[e][0]]++] = edges[e][1];
    t.adjacency[fill[edges[e][1]]++] = edges[e][0];
  }

  // Boundary: boundary half-edges in face orientation, chained into the loop.
  t.isBoundaryVertex.assign(nv, 0);
  std::unordered_map<int, int> next;
  for (int e = 0; e < ne; ++e) {
    if (edgeFaces[e][1] >= 0) continue;
    const int f = edgeFaces[e][0];
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      if (std::min(a, b) == edges[e][0] && std::max(a, b) == edges[e][1]) next[a] = b;
    }
    t.isBoundaryVertex[edges[e][0]] = t.isBoundaryVertex[edges[e][1]] = 1;
  }
  if (!next.empty()) {
    auto loops = boundaryLoops(next);
    std::size_t outer = 0;
    for (std::size_t i = 1; i < loops.size(); ++i)
      if (loops[i].size() > loops[outer].size()) outer = i;
    t.boundaryLoop = std::move(loops[outer]);
  }
  for (int v = 0; v < nv; ++v)
    if (!t.isBoundaryVertex[v]) t.interiorVertices.push_back(v);
  return t;
}

Patch makePatch(const MatrixX3d& V, const MatrixX3i& F) {
  MeshCheck check = checkPatch(V, F);
  if (!check.ok()) throw MeshError(std::move(check));
  const int nv = static_cast<int>(V.rows());
  std::vector<int> newIndex(nv, -1);
  std::vector<int> kept;
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) newIndex[F(f, k)] = 0;
  for (int v = 0; v < nv; ++v)
    if (newIndex[v] == 0) {
      newIndex[v] = static_cast<int>(kept.size());
      kept.push_back(v);
    }
  Patch p;
  p.V.resize(kept.size(), 3);
  p.inputIndex.resize(kept.size());
  for (std::size_t i = 0; i < kept.size(); ++i) {
    p.V.row(i) = V.row(kept[i]);
    p.inputIndex[i] = kept[i];
  }
  p.F.resize(F.rows(), 3);
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) p.F(f, k) = newIndex[F(f, k)];
  p.topology = buildTopology(p.numVertices(), p.F);
  return p;
}

}  // namespace flatfit
