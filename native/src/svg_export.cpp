// SVG export of pattern pieces at true scale (width/height in mm or in, matching viewBox).
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "flatfit/pattern_export.h"

namespace flatfit {
namespace {

std::string xmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// Sheet millimetres (y up) -> SVG user units (y down), 6 decimals.
struct SvgCoords {
  double perMm, height;  // user units per mm, sheet height in mm
  std::string x(double mm) const { return num(mm * perMm); }
  std::string y(double mm) const { return num((height - mm) * perMm); }
  std::string len(double mm) const { return num(mm * perMm); }
  std::string points(const MatrixX2d& p) const {
    std::string s;
    for (Eigen::Index i = 0; i < p.rows(); ++i) {
      if (i) s += ' ';
      s += x(p(i, 0)) + "," + y(p(i, 1));
    }
    return s;
  }
  static std::string num(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6f", v);
    return buf;
  }
};

std::string hexColour(const Eigen::Vector3d& c) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", static_cast<int>(255 * c[0] + 0.5),
                static_cast<int>(255 * c[1] + 0.5), static_cast<int>(255 * c[2] + 0.5));
  return buf;
}

}  // namespace

void exportSvg(const PatternPiecesResult& layout, const std::string& path, const ExportOptions& o) {
  const double mmPer = millimetresPer(o.unit);
  const SvgCoords c{1.0 / mmPer, layout.sheetHeight};
  const std::string unit = unitName(o.unit);
  std::ostringstream s;
  s << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\""
    << c.len(layout.sheetWidth) << unit << "\" height=\"" << c.len(layout.sheetHeight) << unit
    << "\" viewBox=\"0 0 " << c.len(layout.sheetWidth) << " " << c.len(layout.sheetHeight)
    << "\">\n"
    << "<title>flatfit cutting pattern, 1:1, 1 user unit = 1 " << unit << ", seam allowance "
    << layout.seamAllowance << " mm</title>\n";
  const std::string cutWidth = c.len(0.5), seamWidth = c.len(0.3),
                    dash = c.len(3) + " " + c.len(1.5);
  for (const PatternPiece& p : layout.pieces) {
    const std::string id = safeName(p.name);
    s << "<g id=\"" << id << "\">\n<title>" << xmlEscape(p.name) << "</title>\n";
    if (o.strainColours && p.faceStrain.size() == p.faces.rows()) {
      s << "<g id=\"" << id << "_strain\">\n";
      MatrixX2d tri(3, 2);
      for (Eigen::Index f = 0; f < p.faces.rows(); ++f) {
        for (int k = 0; k < 3; ++k) tri.row(k) = p.points.row(p.faces(f, k));
        const std::string colour = hexColour(strainColour(p.faceStrain[f], o.strainColourMax));
        // A thin stroke of the same colour hides the hairline gaps renderers leave between fills.
        s << "<polygon points=\"" << c.points(tri) << "\" fill=\"" << colour << "\" stroke=\""
          << colour << "\" stroke-width=\"" << c.len(0.1) << "\"/>\n";
      }
      s << "</g>\n";
    }
    s << "<g id=\"" << id
      << "_cut\" class=\"cut-line\" fill=\"none\" stroke=\"#000000\" stroke-width=\"" << cutWidth
      << "\">\n";
    for (const auto& l : p.cutLine) s << "<polygon points=\"" << c.points(l) << "\"/>\n";
    s << "</g>\n";
    if (o.seamLine && layout.seamAllowance > 0) {
      s << "<g id=\"" << id
        << "_seam\" class=\"seam-line\" fill=\"none\" stroke=\"#c00000\" stroke-width=\""
        << seamWidth << "\" stroke-dasharray=\"" << dash << "\">\n";
      for (const auto& l : p.seamLine) s << "<polygon points=\"" << c.points(l) << "\"/>\n";
      s << "</g>\n";
    }
    s << "<g id=\"" << id
      << "_grain\" class=\"grain-line\" fill=\"none\" stroke=\"#0030a0\" stroke-width=\""
      << seamWidth << "\">\n";
    for (const auto& l : grainArrowLines(p)) s << "<polyline points=\"" << c.points(l) << "\"/>\n";
    s << "</g>\n";
    s << "<text x=\"" << c.x(p.labelPosition.x()) << "\" y=\"" << c.y(p.labelPosition.y())
      << "\" font-family=\"sans-serif\" font-size=\"" << c.len(o.textHeight)
      << "\" text-anchor=\"middle\" fill=\"#000000\">" << xmlEscape(p.name) << "</text>\n";
    if (!o.note.empty()) {
      const Eigen::Vector2d at = notePosition(p, o);
      s << "<text class=\"note\" x=\"" << c.x(at.x()) << "\" y=\"" << c.y(at.y())
        << "\" font-family=\"sans-serif\" font-size=\"" << c.len(0.6 * o.textHeight)
        << "\" text-anchor=\"middle\" fill=\"#000000\">" << xmlEscape(o.note) << "</text>\n";
    }
    s << "</g>\n";
  }
  if (!layout.seams.empty()) {
    s << "<g id=\"notches\" class=\"notches\" fill=\"none\" stroke=\"#000000\" stroke-width=\"" << cutWidth
      << "\">\n";
    for (const Seam& seam : layout.seams)
      for (const SeamSide& side : seam.sides)
        for (std::size_t k = 0; k < side.notches.size(); ++k)
          s << "<polyline points=\"" << c.points(notchTick(layout, seam, side, k))
            << "\"/>\n";
    s << "</g>\n<g id=\"labels\" class=\"seam-labels\" font-family=\"sans-serif\" font-size=\""
      << c.len(kSeamLabelScale * o.textHeight) << "\" text-anchor=\"middle\" fill=\"#000000\">\n";
    for (const Seam& seam : layout.seams)
      for (const SeamSide& side : seam.sides)
        if (side.labelled)
          s << "<text x=\"" << c.x(side.labelPosition.x()) << "\" y=\"" << c.y(side.labelPosition.y()) << "\">"
            << xmlEscape(seam.label) << "</text>\n";
    s << "</g>\n";
  }
  if (layout.hasTestRectangle) {
    const Eigen::Vector2d lo = layout.testRectangleMin, size = layout.testRectangleSize;
    s << "<g id=\"test_rectangle\">\n<title>test rectangle 100 mm x 50 mm: measure it on the "
         "print</title>\n"
      << "<rect x=\"" << c.x(lo.x()) << "\" y=\"" << c.y(lo.y() + size.y()) << "\" width=\""
      << c.len(size.x()) << "\" height=\"" << c.len(size.y())
      << "\" fill=\"none\" stroke=\"#000000\" stroke-width=\"" << cutWidth << "\"/>\n"
      << "<text x=\"" << c.x(lo.x() + size.x() / 2) << "\" y=\"" << c.y(lo.y() + size.y() / 2 - 2)
      << "\" font-family=\"sans-serif\" font-size=\"" << c.len(5) << "\" text-anchor=\"middle\">"
      << "10 cm x 5 cm</text>\n</g>\n";
  }
  s << "</svg>\n";
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error("cannot write '" + path + "'");
  out << s.str();
  if (!out) throw std::runtime_error("writing '" + path + "' failed");
}

}  // namespace flatfit
