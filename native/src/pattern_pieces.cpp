// Pattern pieces: components, boundary loops, Clipper seam allowance, grain line, placement.
#include "flatfit/pattern_pieces.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <clipper.hpp>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

#include "flatfit/metrics.h"

namespace flatfit {

// mm between a seam line and its seam label's position: inside the piece, clear of the line.
constexpr double kSeamLabelInset = 8.0;

double millimetresPer(LengthUnit unit) { return unit == LengthUnit::Inch ? 25.4 : 1.0; }

const char* unitName(LengthUnit unit) { return unit == LengthUnit::Inch ? "in" : "mm"; }

LengthUnit parseLengthUnit(const std::string& name) {
  if (name == "mm") return LengthUnit::Millimetre;
  if (name == "in" || name == "inch") return LengthUnit::Inch;
  throw std::invalid_argument("unknown length unit '" + name + "': use mm or in");
}

double closedPolylineLength(const MatrixX2d& loop) {
  double length = 0;
  const Eigen::Index n = loop.rows();
  for (Eigen::Index i = 0; i < n; ++i) length += (loop.row((i + 1) % n) - loop.row(i)).norm();
  return length;
}

double signedArea(const MatrixX2d& loop) {
  double twice = 0;
  const Eigen::Index n = loop.rows();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index j = (i + 1) % n;
    twice += loop(i, 0) * loop(j, 1) - loop(j, 0) * loop(i, 1);
  }
  return 0.5 * twice;
}

namespace {

// Clipper works on integers: one unit is 1e-4 mm, so a 10 m sheet is 1e8 units, inside
// Clipper's fast 32-bit-product range (about 1e9) and far finer than any cutter.
constexpr double kClipperPerMm = 1e4;

int findRoot(std::vector<int>& parent, int v) {
  while (parent[v] != v) v = parent[v] = parent[parent[v]];
  return v;
}

// Piece id of each face (0 .. n-1, in order of first face) and the number of pieces.
int pieceIdsOfFaces(const MatrixX3i& F, int numVertices, const Eigen::VectorXi& faceGroups,
                    std::vector<int>& pieceOf) {
  std::vector<int> key(F.rows());
  if (faceGroups.size() > 0) {
    for (Eigen::Index f = 0; f < F.rows(); ++f) key[f] = faceGroups[f];
  } else {
    std::vector<int> parent(numVertices);
    std::iota(parent.begin(), parent.end(), 0);
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      for (int k = 1; k < 3; ++k) {
        const int a = findRoot(parent, F(f, 0)), b = findRoot(parent, F(f, k));
        if (a != b) parent[b] = a;
      }
    for (Eigen::Index f = 0; f < F.rows(); ++f) key[f] = findRoot(parent, F(f, 0));
  }
  std::unordered_map<int, int> idOf;
  pieceOf.resize(F.rows());
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    auto it = idOf.emplace(key[f], static_cast<int>(idOf.size())).first;
    pieceOf[f] = it->second;
  }
  return static_cast<int>(idOf.size());
}

// Boundary loops of a triangle set, following the faces' orientation: an edge a->b is on the
// boundary when no face of the set holds it (in either direction) a second time.
std::vector<std::vector<int>> boundaryLoops(const MatrixX3i& faces) {
  auto keyOf = [](int a, int b) {
    const auto lo = static_cast<std::uint64_t>(std::min(a, b)),
               hi = static_cast<std::uint64_t>(std::max(a, b));
    return (lo << 32) | hi;
  };
  std::unordered_map<std::uint64_t, int> count;
  count.reserve(3 * faces.rows());
  for (Eigen::Index f = 0; f < faces.rows(); ++f)
    for (int k = 0; k < 3; ++k) ++count[keyOf(faces(f, k), faces(f, (k + 1) % 3))];
  std::unordered_map<int, std::vector<int>> next;  // boundary successors of a vertex
  int numBoundaryEdges = 0;
  for (Eigen::Index f = 0; f < faces.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = faces(f, k), b = faces(f, (k + 1) % 3);
      if (count[keyOf(a, b)] == 1) {
        next[a].push_back(b);
        ++numBoundaryEdges;
      }
    }
  std::vector<std::vector<int>> loops;
  int used = 0;
  while (used < numBoundaryEdges) {
    int start = -1;
    for (auto& kv : next)
      if (!kv.second.empty()) {
        start = kv.first;
        break;
      }
    std::vector<int> loop;
    int v = start;
    do {
      loop.push_back(v);
      auto& out = next[v];
      if (out.empty()) break;  // open chain (non-manifold input): close it as it is
      const int w = out.back();
      out.pop_back();
      ++used;
      v = w;
    } while (v != start);
    if (loop.size() >= 3) loops.push_back(std::move(loop));
  }
  return loops;
}

ClipperLib::Path toClipper(const MatrixX2d& loop) {
  ClipperLib::Path path;
  path.reserve(loop.rows());
  for (Eigen::Index i = 0; i < loop.rows(); ++i)
    path.emplace_back(static_cast<ClipperLib::cInt>(std::llround(loop(i, 0) * kClipperPerMm)),
                      static_cast<ClipperLib::cInt>(std::llround(loop(i, 1) * kClipperPerMm)));
  return path;
}

MatrixX2d fromClipper(const ClipperLib::Path& path) {
  MatrixX2d loop(path.size(), 2);
  for (std::size_t i = 0; i < path.size(); ++i)
    loop.row(i) << path[i].X / kClipperPerMm, path[i].Y / kClipperPerMm;
  return loop;
}

// The cut line: seam loops offset outward (holes shrink) by `allowance` mm.
std::vector<MatrixX2d> offsetLoops(const std::vector<MatrixX2d>& loops, double allowance,
                                   const PatternPiecesOptions& o, const std::string& name) {
  if (allowance <= 0) return loops;
  ClipperLib::ClipperOffset offset(o.miterLimit, o.arcTolerance * kClipperPerMm);
  ClipperLib::Paths in;
  for (const auto& l : loops) in.push_back(toClipper(l));
  offset.AddPaths(in, o.join == SeamJoin::Round ? ClipperLib::jtRound : ClipperLib::jtMiter,
                  ClipperLib::etClosedPolygon);
  ClipperLib::Paths out;
  offset.Execute(out, allowance * kClipperPerMm);
  if (out.empty())
    throw std::runtime_error("the seam allowance offset of piece '" + name + "' is empty");
  // Outer loops (positive area) first, largest first, then holes.
  std::sort(out.begin(), out.end(), [](const ClipperLib::Path& a, const ClipperLib::Path& b) {
    return ClipperLib::Area(a) > ClipperLib::Area(b);
  });
  std::vector<MatrixX2d> result;
  for (const auto& p : out) result.push_back(fromClipper(p));
  return result;
}

// Parameters t < 0 < t' of the nearest crossings of the line c + t d with the loops, or
// false when c is not enclosed along d.
bool chordThrough(const std::vector<MatrixX2d>& loops, const Eigen::Vector2d& c,
                  const Eigen::Vector2d& d, double& tMinus, double& tPlus) {
  tMinus = -std::numeric_limits<double>::infinity();
  tPlus = std::numeric_limits<double>::infinity();
  for (const auto& loop : loops)
    for (Eigen::Index i = 0; i < loop.rows(); ++i) {
      const Eigen::Vector2d a = loop.row(i).transpose(),
                            b = loop.row((i + 1) % loop.rows()).transpose();
      const Eigen::Vector2d e = b - a;
      const double den = d.x() * (-e.y()) - d.y() * (-e.x());
      if (std::abs(den) < 1e-300) continue;
      const Eigen::Vector2d r = a - c;
      // c + t d = a + s e  ->  t d - s e = r
      const double t = (r.x() * (-e.y()) - r.y() * (-e.x())) / den;
      const double s = (d.x() * r.y() - d.y() * r.x()) / den;
      if (s < 0 || s >= 1) continue;
      if (t < 0)
        tMinus = std::max(tMinus, t);
      else
        tPlus = std::min(tPlus, t);
    }
  return std::isfinite(tMinus) && std::isfinite(tPlus);
}

void checkInputs(const MatrixX2d& U, const MatrixX3i& F, const PatternPiecesOptions& o,
                 const MatrixX3d& V, const Eigen::VectorXi& faceGroups) {
  if (U.rows() == 0 || F.rows() == 0)
    throw std::invalid_argument("the pattern is empty: it needs pattern coordinates and triangles");
  if (!U.allFinite()) throw std::invalid_argument("the pattern has non-finite coordinates");
  if (F.minCoeff() < 0 || F.maxCoeff() >= U.rows())
    throw std::invalid_argument(
        "a triangle refers to a pattern vertex that does not exist (indices 0.." +
        std::to_string(U.rows() - 1) + ")");
  if (V.rows() != 0 && V.rows() != U.rows())
    throw std::invalid_argument("M has " + std::to_string(V.rows()) + " vertices but the pattern " +
                                std::to_string(U.rows()));
  if (faceGroups.size() != 0 && faceGroups.size() != F.rows())
    throw std::invalid_argument("faceGroups needs one piece id per triangle");
  if (!(o.unitScale > 0) || !std::isfinite(o.unitScale))
    throw std::invalid_argument("unitScale (metres per pattern unit) must be positive");
  if (!(o.seamAllowance >= 0) || !std::isfinite(o.seamAllowance))
    throw std::invalid_argument("the seam allowance must be zero or positive (mm)");
  if (!(o.arcTolerance > 0)) throw std::invalid_argument("arcTolerance must be positive (mm)");
  if (!(o.notchSpacing == 0 || o.notchSpacing >= 1) || !std::isfinite(o.notchSpacing))
    throw std::invalid_argument("the notch spacing must be zero (notches at seam ends only) or at least 1 mm");
  if (!(o.gap >= 0) || !(o.margin >= 0))
    throw std::invalid_argument("gap and margin must be >= 0 (mm)");
}

// Everything of one piece except its place on the sheet (pattern coordinates in mm).
PatternPiece makePiece(const MatrixX2d& Umm, const MatrixX3i& F, const std::vector<int>& faces,
                       const Eigen::VectorXd& edgeStrain, const PatternPiecesOptions& o,
                       const std::string& name) {
  PatternPiece p;
  p.name = name;
  p.faceIndex = faces;
  std::unordered_map<int, int> local;
  p.faces.resize(faces.size(), 3);
  for (std::size_t k = 0; k < faces.size(); ++k)
    for (int c = 0; c < 3; ++c) {
      const int v = F(faces[k], c);
      auto it = local.emplace(v, static_cast<int>(p.vertexIndex.size())).first;
      if (it->second == static_cast<int>(p.vertexIndex.size())) p.vertexIndex.push_back(v);
      p.faces(k, c) = it->second;
    }
  p.points.resize(p.vertexIndex.size(), 2);
  for (std::size_t i = 0; i < p.vertexIndex.size(); ++i)
    p.points.row(i) = Umm.row(p.vertexIndex[i]);
  if (edgeStrain.size() > 0) {
    p.faceStrain.resize(faces.size());
    for (std::size_t k = 0; k < faces.size(); ++k)
      p.faceStrain[k] = edgeStrain.segment<3>(3 * faces[k]).maxCoeff();
  }

  // Seam line: boundary loops, outer (largest |area|) first and counter-clockwise.
  const auto loops = boundaryLoops(p.faces);
  if (loops.empty())
    throw std::runtime_error(
        "piece '" + name +
        "' has no boundary in the pattern (a closed surface cannot be cut flat)");
  std::vector<std::pair<MatrixX2d, std::vector<int>>> sorted;
  for (const auto& l : loops) {
    MatrixX2d m(l.size(), 2);
    for (std::size_t i = 0; i < l.size(); ++i) m.row(i) = p.points.row(l[i]);
    sorted.emplace_back(m, l);
  }
  std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) {
    return std::abs(signedArea(a.first)) > std::abs(signedArea(b.first));
  });
  const bool mirrored = signedArea(sorted[0].first) < 0;
  for (auto& [m, l] : sorted) {
    if (mirrored) {
      m = m.colwise().reverse().eval();
      std::reverse(l.begin(), l.end());
    }
    p.seamLine.push_back(std::move(m));
    p.seamLoopVertices.push_back(std::move(l));
  }
  for (const auto& l : p.seamLine) p.seamLength += closedPolylineLength(l);
  p.longestExtent = (p.seamLine[0].colwise().maxCoeff() - p.seamLine[0].colwise().minCoeff()).maxCoeff();

  // Area centroid and second moment of area from the triangles (orientation-independent).
  Eigen::Matrix2d second = Eigen::Matrix2d::Zero();
  Eigen::Vector2d first = Eigen::Vector2d::Zero();
  for (Eigen::Index f = 0; f < p.faces.rows(); ++f) {
    const Eigen::Vector2d a = p.points.row(p.faces(f, 0)), b = p.points.row(p.faces(f, 1)),
                          c = p.points.row(p.faces(f, 2));
    const Eigen::Vector2d e1 = b - a, e2 = c - a;
    const double A = 0.5 * std::abs(e1.x() * e2.y() - e1.y() * e2.x());
    const Eigen::Vector2d s = a + b + c;
    p.area += A;
    first += A * s / 3.0;
    second +=
        A / 12.0 * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
  }
  if (!(p.area > 0)) throw std::runtime_error("piece '" + name + "' has zero area in the pattern");
  p.centroid = first / p.area;
  const Eigen::Matrix2d central = second / p.area - p.centroid * p.centroid.transpose();

  Eigen::Vector2d d;
  if (o.principalGrain) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(central);
    d = eig.eigenvectors().col(1);  // largest eigenvalue: the long axis
    if (d.y() < -1e-12 || (std::abs(d.y()) <= 1e-12 && d.x() < 0)) d = -d;
  } else {
    const double a = o.grainAngle * M_PI / 180.0;
    d = Eigen::Vector2d(std::cos(a), std::sin(a));
  }
  p.grainAngle = std::atan2(d.y(), d.x()) * 180.0 / M_PI;
  double tMinus, tPlus;
  if (!chordThrough(p.seamLine, p.centroid, d, tMinus, tPlus)) {
    // Centroid outside the piece (a C shape): span the projection instead.
    tMinus = tPlus = 0;
    for (Eigen::Index i = 0; i < p.seamLine[0].rows(); ++i) {
      const double t = (p.seamLine[0].row(i).transpose() - p.centroid).dot(d);
      tMinus = std::min(tMinus, t);
      tPlus = std::max(tPlus, t);
    }
  }
  p.grainStart = p.centroid + 0.8 * tMinus * d;
  p.grainEnd = p.centroid + 0.8 * tPlus * d;
  const Eigen::Vector2d n(-d.y(), d.x());
  const double extent = std::sqrt(p.area);
  p.labelPosition = p.centroid + n * std::min(12.0, 0.08 * extent);

  p.cutLine = offsetLoops(p.seamLine, o.seamAllowance, o, name);
  p.boxMin = p.cutLine[0].colwise().minCoeff().transpose();
  p.boxMax = p.cutLine[0].colwise().maxCoeff().transpose();
  for (const auto& l : p.seamLine) {
    p.boxMin = p.boxMin.cwiseMin(l.colwise().minCoeff().transpose());
    p.boxMax = p.boxMax.cwiseMax(l.colwise().maxCoeff().transpose());
  }
  return p;
}

void translatePiece(PatternPiece& p, const Eigen::Vector2d& t) {
  const Eigen::RowVector2d r = t.transpose();
  for (auto& l : p.seamLine) l.rowwise() += r;
  for (auto& l : p.cutLine) l.rowwise() += r;
  p.points.rowwise() += r;
  p.grainStart += t;
  p.grainEnd += t;
  p.centroid += t;
  p.labelPosition += t;
  p.boxMin += t;
  p.boxMax += t;
}

// Where every piece has the same grain direction, whether it runs along the sheet's y axis
// (+1), its x axis (0), or neither or not all the same (-1).
int commonGrainAxis(const std::vector<PatternPiece>& pieces) {
  int axis = -2;
  for (const PatternPiece& p : pieces) {
    const double a = std::fmod(std::abs(p.grainAngle), 180.0);
    const int k = std::abs(a - 90) < 1 ? 1 : (a < 1 || a > 179) ? 0 : -1;
    if (k < 0 || (axis != -2 && axis != k)) return -1;
    axis = k;
  }
  return axis == -2 ? -1 : axis;
}

struct Box {
  int piece;  // -1: the test rectangle
  Eigen::Vector2d size;
};

// Shelf packing of `boxes` (tallest first) into `width`: each box's (left, distance of its
// bottom from the top), and the width and height used.
struct Shelves {
  std::vector<Eigen::Vector2d> place;
  double width = 0, height = 0;
};

Shelves shelve(const std::vector<Box>& boxes, double width, double gap) {
  Shelves s;
  double x = 0, shelfTop = 0, shelfHeight = 0;
  for (const Box& b : boxes) {
    if (x > 0 && x + b.size.x() > width + 1e-9) {
      shelfTop += shelfHeight + gap;
      x = 0;
      shelfHeight = 0;
    }
    s.place.emplace_back(x, shelfTop + b.size.y());
    x += b.size.x() + gap;
    s.width = std::max(s.width, x - gap);
    shelfHeight = std::max(shelfHeight, b.size.y());
  }
  s.height = shelfTop + shelfHeight;
  return s;
}

// Shelf packing of the pieces' bounding boxes (tallest first; the test rectangle is one more
// box) into options.sheetWidth, or where that is 0 into the width, among those that start a
// new shelf after 1, 2, ... boxes, whose sheet is closest to `aspect` times as tall as wide
// (ties: the smaller sheet). Sets the sheet's size and moves the pieces there.
void packPieces(PatternPiecesResult& r, const PatternPiecesOptions& o, double aspect) {
  const int numPieces = static_cast<int>(r.pieces.size());
  std::vector<Box> boxes;
  for (int k = 0; k < numPieces; ++k) boxes.push_back({k, r.pieces[k].boxMax - r.pieces[k].boxMin});
  if (o.testRectangle) boxes.push_back({-1, r.testRectangleSize});
  std::stable_sort(boxes.begin(), boxes.end(),
                   [](const Box& a, const Box& b) { return a.size.y() > b.size.y(); });
  Shelves best;
  if (o.sheetWidth > 0) {
    best = shelve(boxes, o.sheetWidth - 2 * o.margin, o.gap);
  } else {
    double widest = 0, row = 0, bestScore = HUGE_VAL;
    for (const Box& b : boxes) widest = std::max(widest, b.size.x());
    for (std::size_t k = 0; k < boxes.size(); ++k) {
      row += boxes[k].size.x() + (k ? o.gap : 0);
      Shelves s = shelve(boxes, std::max(widest, row), o.gap);
      const double w = s.width + 2 * o.margin, h = s.height + 2 * o.margin;
      const double score = std::abs(std::log(h / w / aspect)) + 1e-9 * w * h;
      if (score < bestScore) bestScore = score, best = std::move(s);
    }
  }
  r.sheetWidth = best.width + 2 * o.margin;
  r.sheetHeight = best.height + 2 * o.margin;
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const Eigen::Vector2d lowerLeft(o.margin + best.place[i].x(), o.margin + best.height - best.place[i].y());
    if (boxes[i].piece < 0) {
      r.hasTestRectangle = true;
      r.testRectangleMin = lowerLeft;
    } else {
      PatternPiece& p = r.pieces[boxes[i].piece];
      translatePiece(p, lowerLeft - p.boxMin);
    }
  }
}

}  // namespace

PatternPiecesResult buildPatternPieces(const MatrixX2d& U, const MatrixX3i& F,
                                       const PatternPiecesOptions& o, const MatrixX3d& V,
                                       const Eigen::VectorXi& faceGroups) {
  checkInputs(U, F, o, V, faceGroups);
  const MatrixX2d Umm = U * (o.unitScale * 1000.0);

  Eigen::VectorXd edgeStrain;  // three per face: edges (0,1), (1,2), (2,0)
  if (V.rows() == U.rows()) {
    MatrixX2i edges(3 * F.rows(), 2);
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      for (int k = 0; k < 3; ++k) edges.row(3 * f + k) << F(f, k), F(f, (k + 1) % 3);
    edgeStrain = edgeStrains(V, U, edges);
  }

  std::vector<int> pieceOf;
  const int numPieces = pieceIdsOfFaces(F, static_cast<int>(U.rows()), faceGroups, pieceOf);
  std::vector<std::vector<int>> facesOf(numPieces);
  for (Eigen::Index f = 0; f < F.rows(); ++f) facesOf[pieceOf[f]].push_back(static_cast<int>(f));

  PatternPiecesResult r;
  r.seamAllowance = o.seamAllowance;
  for (int k = 0; k < numPieces; ++k) {
    std::string name;
    if (k < static_cast<int>(o.names.size()))
      name = o.names[k];
    else
      name = numPieces == 1 ? o.namePrefix : o.namePrefix + "_" + std::to_string(k + 1);
    r.pieces.push_back(makePiece(Umm, F, facesOf[k], edgeStrain, o, name));
  }

  // Fabric comes off a roll with the grain along its length: where every piece has the same
  // grain, the sheet is packed long along it (pieces whose grain runs across their own length
  // can still make it come out the other way; turning them all would only transpose it).
  const int grain = o.grainAlongLongEdge && o.sheetWidth <= 0 ? commonGrainAxis(r.pieces) : -1;
  packPieces(r, o, grain == 1 ? 2.0 : grain == 0 ? 0.5 : 1.0);
  if (o.seamMarks && V.rows() == U.rows())
    r.seams = findSeams(r.pieces, V, o.unitScale * 1000.0, o.notchSpacing, kSeamLabelInset);
  return r;
}

}  // namespace flatfit
