// Shared parts of the pattern exports: option parsing, colours, names, and the one-call export.
#include "flatfit/pattern_export.h"

#include <algorithm>
#include <cctype>
#include <stdexcept>

namespace flatfit {

TilePaper parseTilePaper(const std::string& name) {
  std::string s = name;
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  if (s == "none" || s.empty()) return TilePaper::None;
  if (s == "a4") return TilePaper::A4;
  if (s == "letter") return TilePaper::Letter;
  throw std::invalid_argument("unknown paper '" + name + "': use none, a4 or letter");
}

Eigen::Vector3d strainColour(double strain, double max) {
  const double t = max > 0 ? std::clamp(strain / max, 0.0, 1.0) : 1.0;
  // green (0.1, 0.7, 0.2) -> yellow (0.95, 0.85, 0.1) -> red (0.85, 0.1, 0.1)
  const Eigen::Vector3d g(0.1, 0.7, 0.2), y(0.95, 0.85, 0.1), r(0.85, 0.1, 0.1);
  return t < 0.5 ? Eigen::Vector3d(g + (y - g) * (2 * t))
                 : Eigen::Vector3d(y + (r - y) * (2 * t - 1));
}

std::string safeName(const std::string& name) {
  std::string s;
  for (unsigned char c : name)
    s += (std::isalnum(c) || c == '_' || c == '-') ? static_cast<char>(c) : '_';
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0])) || s[0] == '-') s = "p" + s;
  return s;
}

Eigen::Vector2d notePosition(const PatternPiece& p, const ExportOptions& o) {
  return p.labelPosition - Eigen::Vector2d(0, 1.2 * o.textHeight);
}

MatrixX2d notchTick(const PatternPiecesResult& layout, const Seam& seam, const SeamSide& side, std::size_t k) {
  const double allowance = seam.dart ? 0.0 : layout.seamAllowance;
  const Eigen::Vector2d at = side.notches[k], out = side.outward[k];
  MatrixX2d t(2, 2);
  t.row(0) = (at - (allowance > 0 ? 0.0 : 3.0) * out).transpose();
  t.row(1) = (at + (allowance + 3.0) * out).transpose();
  return t;
}

std::vector<MatrixX2d> grainArrowLines(const PatternPiece& p) {
  const Eigen::Vector2d a = p.grainStart, b = p.grainEnd;
  const double length = (b - a).norm();
  std::vector<MatrixX2d> lines;
  MatrixX2d shaft(2, 2);
  shaft << a.x(), a.y(), b.x(), b.y();
  lines.push_back(shaft);
  if (!(length > 0)) return lines;
  const Eigen::Vector2d d = (b - a) / length, n(-d.y(), d.x());
  const double head = std::min(10.0, 0.15 * length), half = 0.4 * head;
  for (int end = 0; end < 2; ++end) {
    const Eigen::Vector2d tip = end == 0 ? b : a, back = end == 0 ? Eigen::Vector2d(-d) : d;
    const Eigen::Vector2d base = tip + head * back;
    MatrixX2d h(3, 2);
    h.row(0) = (base + half * n).transpose();
    h.row(1) = tip.transpose();
    h.row(2) = (base - half * n).transpose();
    lines.push_back(h);
  }
  return lines;
}

ExportResult exportPattern(const MatrixX2d& U, const MatrixX3i& F, const MatrixX3d& V,
                           const ExportOptions& options, const std::string& svgPath,
                           const std::string& dxfPath, const std::string& pdfPath,
                           const Eigen::VectorXi& faceGroups) {
  if (options.strainColours && V.rows() != U.rows())
    throw std::invalid_argument(
        "strain colours need the fitted mesh M (one 3D vertex per pattern vertex)");
  ExportResult r;
  r.layout = buildPatternPieces(U, F, options.pieces, V, faceGroups);
  if (!svgPath.empty()) {
    exportSvg(r.layout, svgPath, options);
    r.written.push_back(svgPath);
  }
  if (!dxfPath.empty()) {
    exportDxf(r.layout, dxfPath, options);
    r.written.push_back(dxfPath);
  }
  if (!pdfPath.empty()) {
    r.pdfPages = exportPdf(r.layout, pdfPath, options, &r.pageWidth, &r.pageHeight);
    r.written.push_back(pdfPath);
  }
  return r;
}

}  // namespace flatfit
