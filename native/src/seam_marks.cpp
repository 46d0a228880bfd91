// Seams shared by pattern pieces (or by one piece with itself), their notches and labels.
#include "flatfit/seam_marks.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <unordered_map>
#include <unordered_set>

#include "flatfit/pattern_pieces.h"

namespace flatfit {
namespace {

// One boundary edge of a piece's seam line: loop `loop` of piece `piece`, from position `at` to
// the next.
struct EdgeRef {
  int piece, loop, at;
};

std::uint64_t pairKey(int a, int b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b)), hi = static_cast<std::uint64_t>(std::max(a, b));
  return lo << 32 | hi;
}

// The length along the polyline through `points` up to `arc` mm of 3D arc (cumulative 3D
// lengths `cum`), each segment's pattern length taken in proportion.
double patternArcAt(const std::vector<Eigen::Vector2d>& points, const std::vector<double>& cum, double arc) {
  double length = 0;
  for (std::size_t j = 0; j + 1 < points.size(); ++j) {
    const double piece = (points[j + 1] - points[j]).norm(), span = cum[j + 1] - cum[j];
    if (arc >= cum[j + 1]) {
      length += piece;
    } else {
      if (span > 0 && arc > cum[j]) length += piece * (arc - cum[j]) / span;
      break;
    }
  }
  return length;
}

// The point at `arc` mm along the polyline through `points` (cumulative 3D lengths `cum`).
Eigen::Vector2d pointAt(const std::vector<Eigen::Vector2d>& points, const std::vector<double>& cum, double arc) {
  const std::size_t last = points.size() - 2;
  std::size_t j = std::upper_bound(cum.begin(), cum.end(), arc) - cum.begin();
  j = std::min(last, j == 0 ? 0 : j - 1);
  const double length = cum[j + 1] - cum[j];
  const double t = length > 0 ? std::clamp((arc - cum[j]) / length, 0.0, 1.0) : 0.0;
  return points[j] + t * (points[j + 1] - points[j]);
}

// The point at `arc` and the unit right-hand normal (outward where the material is on the left)
// of the chord from kNormalReach mm of 3D arc before it to as far after: a jagged seam line's
// notches then stand across its course, not across its last zigzag.
constexpr double kNormalReach = 10.0;
std::pair<Eigen::Vector2d, Eigen::Vector2d> along(const std::vector<Eigen::Vector2d>& points,
                                                  const std::vector<double>& cum, double arc) {
  const double end = cum.back();
  const Eigen::Vector2d d = pointAt(points, cum, std::min(end, arc + kNormalReach)) -
                            pointAt(points, cum, std::max(0.0, arc - kNormalReach));
  Eigen::Vector2d n(d.y(), -d.x());
  if (n.norm() > 0) n.normalize();
  return {pointAt(points, cum, arc), n};
}

}  // namespace

std::string seamLabel(int k) {
  std::string s;
  for (++k; k > 0; k = (k - 1) / 26) s.insert(s.begin(), static_cast<char>('A' + (k - 1) % 26));
  return s;
}

std::vector<Seam> findSeams(const std::vector<PatternPiece>& pieces, const MatrixX3d& V, double mmPerUnit,
                            double spacing, double labelInset) {
  // The 3D point of every boundary vertex, as an id shared by the pieces' copies of it.
  std::map<std::array<double, 3>, int> ids;
  auto idOf = [&](int piece, int local) {
    const int v = pieces[piece].vertexIndex[local];
    const std::array<double, 3> p{V(v, 0), V(v, 1), V(v, 2)};
    return ids.emplace(p, static_cast<int>(ids.size())).first->second;
  };
  std::vector<std::vector<std::vector<int>>> loopIds(pieces.size());
  std::unordered_map<std::uint64_t, std::vector<EdgeRef>> edges;
  for (std::size_t p = 0; p < pieces.size(); ++p)
    for (std::size_t l = 0; l < pieces[p].seamLoopVertices.size(); ++l) {
      const std::vector<int>& loop = pieces[p].seamLoopVertices[l];
      std::vector<int> id(loop.size());
      for (std::size_t i = 0; i < loop.size(); ++i) id[i] = idOf(static_cast<int>(p), loop[i]);
      for (std::size_t i = 0; i < loop.size(); ++i)
        edges[pairKey(id[i], id[(i + 1) % loop.size()])].push_back(
            {static_cast<int>(p), static_cast<int>(l), static_cast<int>(i)});
      loopIds[p].push_back(std::move(id));
    }
  // The other side of each boundary edge shared by exactly two (a seam edge).
  auto partner = [&](const EdgeRef& e) -> const EdgeRef* {
    const std::vector<int>& id = loopIds[e.piece][e.loop];
    const auto it = edges.find(pairKey(id[e.at], id[(e.at + 1) % id.size()]));
    if (it->second.size() != 2) return nullptr;
    const EdgeRef& a = it->second[0];
    return a.piece == e.piece && a.loop == e.loop && a.at == e.at ? &it->second[1] : &a;
  };

  std::vector<Seam> seams;
  std::unordered_set<std::uint64_t> taken;  // seam edges already in a seam
  for (std::size_t p = 0; p < pieces.size(); ++p)
    for (std::size_t l = 0; l < loopIds[p].size(); ++l) {
      const std::vector<int>& id = loopIds[p][l];
      const int n = static_cast<int>(id.size());
      // Whether edge i's partner runs the same way round its loop as edge i (the two pieces'
      // patterns are oriented alike, one of them mirrored) rather than against it (the usual).
      auto sameWay = [&](int i, const EdgeRef& e) { return loopIds[e.piece][e.loop][e.at] == id[i]; };
      // Runs of consecutive seam edges whose partners are consecutive edges of one loop.
      auto continues = [&](int i) {  // edge i continues the run of edge i - 1
        const int h = (i + n - 1) % n;
        const EdgeRef* a = partner({static_cast<int>(p), static_cast<int>(l), h});
        const EdgeRef* b = partner({static_cast<int>(p), static_cast<int>(l), i});
        if (!a || !b || a->piece != b->piece || a->loop != b->loop || sameWay(h, *a) != sameWay(i, *b)) return false;
        const int m = static_cast<int>(loopIds[a->piece][a->loop].size());
        return (a->at + (sameWay(i, *b) ? 1 : m - 1)) % m == b->at;
      };
      int first = 0;
      while (first < n && continues(first)) ++first;
      const bool closed = first == n;  // the whole loop is one seam
      if (closed) first = 0;
      for (int k = 0; k < n;) {
        const int start = (first + k) % n;
        const EdgeRef* other = partner({static_cast<int>(p), static_cast<int>(l), start});
        int count = 1;
        while (k + count < n && continues((start + count) % n)) ++count;
        k += count;
        if (!other || taken.count(pairKey(id[start], id[(start + 1) % n]))) continue;
        // Both sides in the seam's order (this loop's from `start`): side 1's partner edges run
        // against their own loop unless `same`.
        Seam seam;
        seam.label = seamLabel(static_cast<int>(seams.size()));
        seam.dart = other->piece == static_cast<int>(p);
        std::vector<Eigen::Vector2d> side[2];
        std::vector<Eigen::Vector3d> xyz;
        const PatternPiece& a = pieces[p];
        const PatternPiece& b = pieces[other->piece];
        const std::vector<int>& loopB = b.seamLoopVertices[other->loop];
        for (int j = 0; j <= count; ++j) {
          const int local = a.seamLoopVertices[l][(start + j) % n];
          side[0].push_back(a.points.row(local).transpose());
          xyz.push_back(V.row(a.vertexIndex[local]).transpose());
        }
        const int m = static_cast<int>(loopB.size());
        const bool same = sameWay(start, *other);
        for (int j = 0; j <= count; ++j)
          side[1].push_back(b.points.row(loopB[((other->at + (same ? j : 1 - j)) % m + m) % m]).transpose());
        for (int j = 0; j < count; ++j) taken.insert(pairKey(id[(start + j) % n], id[(start + j + 1) % n]));
        std::vector<double> cum{0};
        for (int j = 0; j < count; ++j) cum.push_back(cum.back() + (xyz[j + 1] - xyz[j]).norm() * mmPerUnit);
        seam.length = cum.back();
        seam.notchArc.push_back(0);
        for (int j = 1; spacing > 0 && j * spacing < seam.length - spacing / 4; ++j) seam.notchArc.push_back(j * spacing);
        if (!closed) seam.notchArc.push_back(seam.length);
        for (int s = 0; s < 2; ++s) {
          SeamSide& out = seam.sides[s];
          out.piece = s == 0 ? static_cast<int>(p) : other->piece;
          // The material is on the left of each loop: a side run against its loop has it right.
          const double outwardSign = s == 1 && !same ? -1.0 : 1.0;
          for (std::size_t j = 0; j + 1 < side[s].size(); ++j) out.patternLength += (side[s][j + 1] - side[s][j]).norm();
          for (double t : seam.notchArc) {
            const auto [at, normal] = along(side[s], cum, t);
            out.notches.push_back(at);
            out.outward.push_back(outwardSign * normal);
            out.notchPatternArc.push_back(patternArcAt(side[s], cum, t));
          }
          const auto [mid, normal] = along(side[s], cum, seam.length / 2);
          out.labelPosition = mid - labelInset * outwardSign * normal;
          out.labelled = s == 0 || !seam.dart;
        }
        seams.push_back(std::move(seam));
      }
    }
  return seams;
}

}  // namespace flatfit
