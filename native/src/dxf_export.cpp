// DXF export of pattern pieces: ASCII R12 (AC1009) through dxflib, one layer per piece.
#include <dl_dxf.h>
#include <dl_writer_ascii.h>

#include <cstdio>
#include <memory>
#include <stdexcept>

#include "flatfit/pattern_export.h"

namespace flatfit {
namespace {

constexpr int kCutColour = 7;    // white / black
constexpr int kSeamColour = 1;   // red
constexpr int kGrainColour = 5;  // blue

struct DxfWriter {
  DL_Dxf dxf;
  std::unique_ptr<DL_WriterA> w;
  double perMm = 1;  // drawing units per mm

  void polyline(const MatrixX2d& p, bool closed, const DL_Attributes& a) {
    dxf.writePolyline(*w, DL_PolylineData(static_cast<int>(p.rows()), 0, 0, closed ? 1 : 0), a);
    for (Eigen::Index i = 0; i < p.rows(); ++i)
      dxf.writeVertex(*w, DL_VertexData(p(i, 0) * perMm, p(i, 1) * perMm, 0.0, 0.0));
    dxf.writePolylineEnd(*w);
  }
  void text(const Eigen::Vector2d& at, double heightMm, const std::string& s,
            const DL_Attributes& a) {
    const double x = at.x() * perMm, y = at.y() * perMm;
    // Centred on `at` (horizontal 1 = centre, vertical 0 = baseline): both points are `at`.
    dxf.writeText(
        *w, DL_TextData(x, y, 0, x, y, 0, heightMm * perMm, 1.0, 0, 1, 0, s, "STANDARD", 0.0), a);
  }
};

}  // namespace

void exportDxf(const PatternPiecesResult& layout, const std::string& path, const ExportOptions& o) {
  DxfWriter d;
  d.perMm = 1.0 / millimetresPer(o.unit);
  d.w.reset(d.dxf.out(path.c_str(), DL_Codes::AC1009));
  if (!d.w || d.w->openFailed()) throw std::runtime_error("cannot write '" + path + "'");
  DL_WriterA& w = *d.w;
  const bool inch = o.unit == LengthUnit::Inch;

  d.dxf.writeHeader(w);  // $ACADVER AC1009
  w.dxfString(9, "$INSUNITS");
  w.dxfInt(70, inch ? 1 : 4);  // 1 inches, 4 millimetres
  w.dxfString(9, "$MEASUREMENT");
  w.dxfInt(70, inch ? 0 : 1);  // 0 imperial, 1 metric
  w.dxfString(9, "$EXTMIN");
  w.dxfReal(10, 0.0);
  w.dxfReal(20, 0.0);
  w.dxfReal(30, 0.0);
  w.dxfString(9, "$EXTMAX");
  w.dxfReal(10, layout.sheetWidth * d.perMm);
  w.dxfReal(20, layout.sheetHeight * d.perMm);
  w.dxfReal(30, 0.0);
  w.sectionEnd();

  w.sectionTables();
  d.dxf.writeVPort(w);
  // dxflib writes no per-entity linetype in R12, so lines are told apart by colour.
  w.tableLinetypes(1);
  d.dxf.writeLinetype(w, DL_LinetypeData("CONTINUOUS", "Solid line", 0, 0, 0.0));
  w.tableEnd();

  std::vector<std::string> layers = {"0"};
  for (const auto& p : layout.pieces) layers.push_back(safeName(p.name));
  if (layout.hasTestRectangle) layers.push_back("TEST_RECTANGLE");
  if (!layout.seams.empty()) layers.insert(layers.end(), {"NOTCHES", "LABELS"});
  w.tableLayers(static_cast<int>(layers.size()));
  for (const auto& name : layers)
    d.dxf.writeLayer(w, DL_LayerData(name, 0), DL_Attributes("", kCutColour, 0, "CONTINUOUS", 1.0));
  w.tableEnd();
  w.tableStyle(1);
  d.dxf.writeStyle(w, DL_StyleData("STANDARD", 0, 0.0, 1.0, 0.0, 0, 2.5, "txt", ""));
  w.tableEnd();
  d.dxf.writeView(w);
  d.dxf.writeUcs(w);
  w.tableAppid(1);
  d.dxf.writeAppid(w, "ACAD");
  w.tableEnd();
  w.sectionEnd();

  w.sectionBlocks();
  w.sectionEnd();

  w.sectionEntities();
  for (const auto& p : layout.pieces) {
    const std::string layer = safeName(p.name);
    const DL_Attributes cut(layer, kCutColour, 0, "CONTINUOUS", 1.0);
    for (const auto& l : p.cutLine) d.polyline(l, true, cut);
    if (o.seamLine && layout.seamAllowance > 0) {
      const DL_Attributes seam(layer, kSeamColour, 0, "CONTINUOUS", 1.0);
      for (const auto& l : p.seamLine) d.polyline(l, true, seam);
    }
    const DL_Attributes grain(layer, kGrainColour, 0, "CONTINUOUS", 1.0);
    const auto arrow = grainArrowLines(p);
    d.dxf.writeLine(w,
                    DL_LineData(arrow[0](0, 0) * d.perMm, arrow[0](0, 1) * d.perMm, 0,
                                arrow[0](1, 0) * d.perMm, arrow[0](1, 1) * d.perMm, 0),
                    grain);
    for (std::size_t k = 1; k < arrow.size(); ++k) d.polyline(arrow[k], false, grain);
    d.text(p.labelPosition, o.textHeight, p.name, cut);
    if (!o.note.empty()) d.text(notePosition(p, o), 0.6 * o.textHeight, o.note, cut);
  }
  const DL_Attributes notch("NOTCHES", kCutColour, 0, "CONTINUOUS", 1.0);
  const DL_Attributes label("LABELS", kCutColour, 0, "CONTINUOUS", 1.0);
  for (const Seam& seam : layout.seams)
    for (const SeamSide& side : seam.sides) {
      for (std::size_t k = 0; k < side.notches.size(); ++k) {
        const MatrixX2d t = notchTick(layout, seam, side, k) * d.perMm;
        d.dxf.writeLine(w, DL_LineData(t(0, 0), t(0, 1), 0, t(1, 0), t(1, 1), 0), notch);
      }
      if (side.labelled) d.text(side.labelPosition, kSeamLabelScale * o.textHeight, seam.label, label);
    }
  if (layout.hasTestRectangle) {
    const Eigen::Vector2d lo = layout.testRectangleMin, size = layout.testRectangleSize;
    MatrixX2d r(4, 2);
    r << lo.x(), lo.y(), lo.x() + size.x(), lo.y(), lo.x() + size.x(), lo.y() + size.y(), lo.x(),
        lo.y() + size.y();
    const DL_Attributes a("TEST_RECTANGLE", kCutColour, 0, "CONTINUOUS", 1.0);
    d.polyline(r, true, a);
    d.text(lo + Eigen::Vector2d(size.x() / 2, size.y() / 2 - 2), 5.0, "10 cm x 5 cm", a);
  }
  w.sectionEnd();
  w.dxfEOF();
  w.close();
}

}  // namespace flatfit
