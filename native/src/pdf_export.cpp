// PDF export of pattern pieces through cairo: 1:1 on one page, or tiled onto A4 / Letter.
#include <cairo-pdf.h>
#include <cairo.h>

#include <cmath>
#include <stdexcept>

#include "flatfit/pattern_export.h"

namespace flatfit {
namespace {

constexpr double kPointsPerMm = 72.0 / 25.4;

// Draws in cairo user space = sheet millimetres with y down (Y = sheetHeight - y).
struct PdfPainter {
  cairo_t* cr;
  double height;  // sheet height, mm

  void moveTo(double x, double y) { cairo_move_to(cr, x, height - y); }
  void lineTo(double x, double y) { cairo_line_to(cr, x, height - y); }
  void path(const MatrixX2d& p, bool closed) {
    for (Eigen::Index i = 0; i < p.rows(); ++i)
      (i ? lineTo(p(i, 0), p(i, 1)) : moveTo(p(i, 0), p(i, 1)));
    if (closed) cairo_close_path(cr);
  }
  void stroke(double width, double r, double g, double b, bool dashed = false) {
    cairo_set_line_width(cr, width);
    cairo_set_source_rgb(cr, r, g, b);
    const double dash[2] = {3.0, 1.5};
    cairo_set_dash(cr, dash, dashed ? 2 : 0, 0);
    cairo_stroke(cr);
  }
  void centredText(const std::string& s, double x, double y, double size) {
    cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, size);
    cairo_text_extents_t e;
    cairo_text_extents(cr, s.c_str(), &e);
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_move_to(cr, x - (e.width / 2 + e.x_bearing), height - y);
    cairo_show_text(cr, s.c_str());
  }

  void sheet(const PatternPiecesResult& layout, const ExportOptions& o) {
    for (const PatternPiece& p : layout.pieces) {
      if (o.strainColours && p.faceStrain.size() == p.faces.rows()) {
        MatrixX2d tri(3, 2);
        for (Eigen::Index f = 0; f < p.faces.rows(); ++f) {
          for (int k = 0; k < 3; ++k) tri.row(k) = p.points.row(p.faces(f, k));
          path(tri, true);
          const Eigen::Vector3d c = strainColour(p.faceStrain[f], o.strainColourMax);
          cairo_set_source_rgb(cr, c[0], c[1], c[2]);
          cairo_fill_preserve(cr);
          cairo_set_line_width(cr, 0.05);  // hides hairline seams between fills
          cairo_stroke(cr);
        }
      }
      for (const auto& l : p.cutLine) path(l, true);
      stroke(0.5, 0, 0, 0);
      if (o.seamLine && layout.seamAllowance > 0) {
        for (const auto& l : p.seamLine) path(l, true);
        stroke(0.3, 0.75, 0, 0, true);
      }
      for (const auto& l : grainArrowLines(p)) path(l, false);
      stroke(0.3, 0, 0.19, 0.63);
      centredText(p.name, p.labelPosition.x(), p.labelPosition.y(), o.textHeight);
    }
    if (layout.hasTestRectangle) {
      const Eigen::Vector2d lo = layout.testRectangleMin, s = layout.testRectangleSize;
      cairo_rectangle(cr, lo.x(), height - lo.y() - s.y(), s.x(), s.y());
      stroke(0.5, 0, 0, 0);
      centredText("10 cm x 5 cm", lo.x() + s.x() / 2, lo.y() + s.y() / 2 - 2, 5.0);
    }
  }
};

void registrationMark(cairo_t* cr, double x, double y) {
  cairo_new_sub_path(cr);
  cairo_arc(cr, x, y, 3.0, 0, 2 * M_PI);
  cairo_move_to(cr, x - 5, y);
  cairo_line_to(cr, x + 5, y);
  cairo_move_to(cr, x, y - 5);
  cairo_line_to(cr, x, y + 5);
}

void finish(cairo_surface_t* surface, cairo_t* cr, const std::string& path) {
  const cairo_status_t drawing = cairo_status(cr);
  cairo_destroy(cr);
  cairo_surface_finish(surface);
  const cairo_status_t status = cairo_surface_status(surface);
  cairo_surface_destroy(surface);
  if (drawing != CAIRO_STATUS_SUCCESS || status != CAIRO_STATUS_SUCCESS)
    throw std::runtime_error(
        "cannot write '" + path +
        "': " + cairo_status_to_string(status != CAIRO_STATUS_SUCCESS ? status : drawing));
}

}  // namespace

int exportPdf(const PatternPiecesResult& layout, const std::string& path, const ExportOptions& o,
              double* pageWidth, double* pageHeight) {
  const double W = layout.sheetWidth, H = layout.sheetHeight;
  if (o.tile == TilePaper::None) {
    cairo_surface_t* surface =
        cairo_pdf_surface_create(path.c_str(), W * kPointsPerMm, H * kPointsPerMm);
    cairo_t* cr = cairo_create(surface);
    cairo_scale(cr, kPointsPerMm, kPointsPerMm);
    PdfPainter{cr, H}.sheet(layout, o);
    cairo_show_page(cr);
    finish(surface, cr, path);
    if (pageWidth) *pageWidth = W * kPointsPerMm;
    if (pageHeight) *pageHeight = H * kPointsPerMm;
    return 1;
  }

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
  cairo_surface_t* surface =
      cairo_pdf_surface_create(path.c_str(), paperW * kPointsPerMm, paperH * kPointsPerMm);
  cairo_t* cr = cairo_create(surface);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      cairo_save(cr);
      cairo_scale(cr, kPointsPerMm, kPointsPerMm);
      // Frame of the printable area and the tile's name, outside the clip.
      cairo_rectangle(cr, m, m, useW, useH);
      cairo_set_line_width(cr, 0.2);
      cairo_set_source_rgb(cr, 0.5, 0.5, 0.5);
      cairo_stroke(cr);
      char label[160];
      std::snprintf(
          label, sizeof label,
          "row %d of %d, column %d of %d; overlap %.0f mm; 1:1 (check the 10 cm x 5 cm rectangle)",
          r + 1, rows, c + 1, cols, o.overlap);
      cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
      cairo_set_font_size(cr, 3.0);
      cairo_set_source_rgb(cr, 0, 0, 0);
      cairo_move_to(cr, m, m - 2);
      cairo_show_text(cr, label);

      // The sheet, shifted so that this tile's region fills the printable area.
      cairo_rectangle(cr, m, m, useW, useH);
      cairo_clip(cr);
      cairo_translate(cr, m - c * stepW, m - r * stepH);
      PdfPainter{cr, H}.sheet(layout, o);
      // Registration marks in the middle of every overlap band, at sheet positions, so each
      // appears on both neighbouring tiles: lay one print over the other until they match.
      for (int k = 1; k < cols; ++k)
        for (int rr = 0; rr < rows; ++rr)
          registrationMark(cr, k * stepW + o.overlap / 2, rr * stepH + useH / 2);
      for (int k = 1; k < rows; ++k)
        for (int cc = 0; cc < cols; ++cc)
          registrationMark(cr, cc * stepW + useW / 2, k * stepH + o.overlap / 2);
      cairo_set_line_width(cr, 0.25);
      cairo_set_source_rgb(cr, 0, 0, 0);
      cairo_set_dash(cr, nullptr, 0, 0);
      cairo_stroke(cr);
      cairo_restore(cr);
      cairo_show_page(cr);
    }
  finish(surface, cr, path);
  if (pageWidth) *pageWidth = paperW * kPointsPerMm;
  if (pageHeight) *pageHeight = paperH * kPointsPerMm;
  return rows * cols;
}

}  // namespace flatfit
