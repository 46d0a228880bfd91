// PDF export of pattern pieces: 1:1 on one page, or tiled onto A4 / Letter.
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "flatfit/pattern_export.h"
#include "pdf_document.h"

namespace flatfit {
namespace {

// Draws sheet millimetres (y up) on a page whose frame is y down: Y = sheetHeight - y.
struct PdfPainter {
  pdf::Canvas& page;
  double height;  // sheet height, mm

  void path(const MatrixX2d& p, bool closed) {
    for (Eigen::Index i = 0; i < p.rows(); ++i)
      (i ? page.lineTo(p(i, 0), height - p(i, 1)) : page.moveTo(p(i, 0), height - p(i, 1)));
    if (closed) page.closePath();
  }
  void centredText(const std::string& s, double x, double y, double size) {
    page.text(s, x, height - y, size, true);
  }

  void sheet(const PatternPiecesResult& layout, const ExportOptions& o) {
    for (const PatternPiece& p : layout.pieces) {
      if (o.strainColours && p.faceStrain.size() == p.faces.rows()) {
        MatrixX2d tri(3, 2);
        for (Eigen::Index f = 0; f < p.faces.rows(); ++f) {
          for (int k = 0; k < 3; ++k) tri.row(k) = p.points.row(p.faces(f, k));
          path(tri, true);
          const Eigen::Vector3d c = strainColour(p.faceStrain[f], o.strainColourMax);
          page.fillAndStroke(c[0], c[1], c[2], 0.05);  // the stroke hides hairlines between fills
        }
      }
      for (const auto& l : p.cutLine) path(l, true);
      page.stroke(0.5, 0, 0, 0);
      if (o.seamLine && layout.seamAllowance > 0) {
        for (const auto& l : p.seamLine) path(l, true);
        page.stroke(0.3, 0.75, 0, 0, true);
      }
      for (const auto& l : grainArrowLines(p)) path(l, false);
      page.stroke(0.3, 0, 0.19, 0.63);
      centredText(p.name, p.labelPosition.x(), p.labelPosition.y(), o.textHeight);
      if (!o.note.empty()) {
        const Eigen::Vector2d at = notePosition(p, o);
        centredText(o.note, at.x(), at.y(), 0.6 * o.textHeight);
      }
    }
    for (const Seam& seam : layout.seams)
      for (const SeamSide& side : seam.sides) {
        for (std::size_t k = 0; k < side.notches.size(); ++k)
          path(notchTick(layout, seam, side, k), false);
        page.stroke(0.5, 0, 0, 0);
        if (side.labelled)
          centredText(seam.label, side.labelPosition.x(), side.labelPosition.y(), kSeamLabelScale * o.textHeight);
      }
    if (layout.hasTestRectangle) {
      const Eigen::Vector2d lo = layout.testRectangleMin, s = layout.testRectangleSize;
      page.rectangle(lo.x(), height - lo.y() - s.y(), s.x(), s.y());
      page.stroke(0.5, 0, 0, 0);
      centredText("10 cm x 5 cm", lo.x() + s.x() / 2, lo.y() + s.y() / 2 - 2, 5.0);
    }
  }
};

void registrationMark(pdf::Canvas& page, double x, double y) {
  page.circle(x, y, 3.0);
  page.moveTo(x - 5, y);
  page.lineTo(x + 5, y);
  page.moveTo(x, y - 5);
  page.lineTo(x, y + 5);
}

}  // namespace

int exportPdf(const PatternPiecesResult& layout, const std::string& path, const ExportOptions& o,
              double* pageWidth, double* pageHeight) {
  const double W = layout.sheetWidth, H = layout.sheetHeight;
  std::vector<pdf::Page> pages;
  if (o.tile == TilePaper::None) {
    pages.emplace_back(W, H);
    PdfPainter{pages.back(), H}.sheet(layout, o);
    pdf::write(pages, path);
  } else {
    const double paperW = o.tile == TilePaper::A4 ? 210.0 : 215.9;
    const double paperH = o.tile == TilePaper::A4 ? 297.0 : 279.4;
    const double m = o.paperMargin;
    const double useW = paperW - 2 * m, useH = paperH - 2 * m;
    if (!(o.overlap >= 0) || o.overlap > 0.5 * std::min(useW, useH) || useW <= 0 || useH <= 0)
      throw std::invalid_argument("tile overlap and paper margin leave no room on the paper");
    const double stepW = useW - o.overlap, stepH = useH - o.overlap;
    const int cols = std::max(1, static_cast<int>(std::ceil((W - o.overlap) / stepW - 1e-9)));
    const int rows = std::max(1, static_cast<int>(std::ceil((H - o.overlap) / stepH - 1e-9)));
    if (static_cast<double>(rows) * cols > 2000)
      throw std::invalid_argument(
          "the sheet is " + std::to_string(static_cast<long>(W)) + " x " +
          std::to_string(static_cast<long>(H)) + " mm: " + std::to_string(rows * cols) +
          " tiles is too many; is the pattern's unit scale (metres per unit) right?");
    pdf::Form sheet(W, H);
    PdfPainter{sheet, H}.sheet(layout, o);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) {
        pdf::Page& page = pages.emplace_back(paperW, paperH);
        // Frame of the printable area and the tile's name, outside the clip.
        page.rectangle(m, m, useW, useH);
        page.stroke(0.2, 0.5, 0.5, 0.5);
        char label[160];
        std::snprintf(label, sizeof label,
                      "row %d of %d, column %d of %d; overlap %.0f mm; 1:1 (check the 10 cm x 5 cm "
                      "rectangle)",
                      r + 1, rows, c + 1, cols, o.overlap);
        page.text(label, m, m - 2, 3.0);

        // The sheet, shifted so that this tile's region fills the printable area.
        page.save();
        page.rectangle(m, m, useW, useH);
        page.clip();
        page.translate(m - c * stepW, m - r * stepH);
        page.drawForm();
        // Registration marks in the middle of every overlap band, at sheet positions, so each
        // appears on both neighbouring tiles: lay one print over the other until they match.
        for (int k = 1; k < cols; ++k)
          for (int rr = 0; rr < rows; ++rr)
            registrationMark(page, k * stepW + o.overlap / 2, rr * stepH + useH / 2);
        for (int k = 1; k < rows; ++k)
          for (int cc = 0; cc < cols; ++cc)
            registrationMark(page, cc * stepW + useW / 2, k * stepH + o.overlap / 2);
        page.stroke(0.25, 0, 0, 0);
        page.restore();
      }
    pdf::write(pages, path, &sheet);
  }
  if (pageWidth) *pageWidth = pages.front().widthPoints();
  if (pageHeight) *pageHeight = pages.front().heightPoints();
  return static_cast<int>(pages.size());
}

}  // namespace flatfit
