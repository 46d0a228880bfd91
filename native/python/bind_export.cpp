// Python bindings: pattern export for cutting (SVG, DXF, PDF at 1:1), see pattern_export.h.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <set>

#include "flatfit/pattern_export.h"
#include "flatfit/piece_orientation.h"

namespace py = pybind11;
using namespace flatfit;

namespace {

// Reads the options dict (lengths in millimetres); unknown keys are an error.
ExportOptions exportOptionsFrom(const py::dict& d) {
  static const std::set<std::string> known = {"unit",
                                              "unit_scale",
                                              "seam_allowance",
                                              "join",
                                              "grain",
                                              "names",
                                              "name_prefix",
                                              "gap",
                                              "margin",
                                              "sheet_width",
                                              "test_rectangle",
                                              "strain_colours",
                                              "strain_colour_max",
                                              "seam_line",
                                              "text_height", "note",
                                              "tile",
                                              "overlap",
                                              "paper_margin",
                                              "seam_marks",
                                              "notch_spacing"};
  for (const auto& kv : d) {
    const auto key = kv.first.cast<std::string>();
    if (!known.count(key)) throw py::value_error("unknown export option '" + key + "'");
  }
  ExportOptions o;
  auto& p = o.pieces;
  if (d.contains("unit")) o.unit = parseLengthUnit(d["unit"].cast<std::string>());
  if (d.contains("unit_scale")) p.unitScale = d["unit_scale"].cast<double>();
  if (d.contains("seam_allowance")) p.seamAllowance = d["seam_allowance"].cast<double>();
  if (d.contains("join")) {
    const auto join = d["join"].cast<std::string>();
    if (join != "round" && join != "miter")
      throw py::value_error("join must be 'round' or 'miter'");
    p.join = join == "round" ? SeamJoin::Round : SeamJoin::Miter;
  }
  if (d.contains("grain")) {
    const py::object g = d["grain"];
    if (py::isinstance<py::str>(g)) {
      if (g.cast<std::string>() != "principal")
        throw py::value_error("grain must be 'principal' or an angle in degrees");
      p.principalGrain = true;
    } else {
      p.principalGrain = false;
      p.grainAngle = g.cast<double>();
    }
  }
  if (d.contains("names")) p.names = d["names"].cast<std::vector<std::string>>();
  if (d.contains("name_prefix")) p.namePrefix = d["name_prefix"].cast<std::string>();
  if (d.contains("gap")) p.gap = d["gap"].cast<double>();
  if (d.contains("margin")) p.margin = d["margin"].cast<double>();
  if (d.contains("sheet_width")) p.sheetWidth = d["sheet_width"].cast<double>();
  if (d.contains("test_rectangle")) p.testRectangle = d["test_rectangle"].cast<bool>();
  if (d.contains("seam_marks")) p.seamMarks = d["seam_marks"].cast<bool>();
  if (d.contains("notch_spacing")) p.notchSpacing = d["notch_spacing"].cast<double>();
  if (d.contains("strain_colours")) o.strainColours = d["strain_colours"].cast<bool>();
  if (d.contains("strain_colour_max")) o.strainColourMax = d["strain_colour_max"].cast<double>();
  if (d.contains("seam_line")) o.seamLine = d["seam_line"].cast<bool>();
  if (d.contains("text_height")) o.textHeight = d["text_height"].cast<double>();
  if (d.contains("note")) o.note = d["note"].cast<std::string>();
  if (d.contains("tile")) o.tile = parseTilePaper(d["tile"].cast<std::string>());
  if (d.contains("overlap")) o.overlap = d["overlap"].cast<double>();
  if (d.contains("paper_margin")) o.paperMargin = d["paper_margin"].cast<double>();
  return o;
}

}  // namespace

void bind_export(py::module_& m) {
  m.attr("LARGEST_PLAUSIBLE_PIECE_METRES") = kLargestPlausiblePieceMetres;
  m.attr("SMALLEST_PLAUSIBLE_PIECE_METRES") = kSmallestPlausiblePieceMetres;
  m.def(
      "orient_upright",
      [](const MatrixX2d& U, const MatrixX3d& V, const MatrixX3i& F, const Eigen::Vector3d& up) {
        py::gil_scoped_release release;
        return orientUpright(U, V, F, up);  // std::invalid_argument: ValueError
      },
      py::arg("U"), py::arg("V"), py::arg("F"), py::arg("up"),
      "U with every piece turned (never mirrored) so that `up`, in the piece's plane, is +v "
      "(piece_orientation.h)");
  m.def(
      "export_pattern",
      [](const MatrixX2d& U, const MatrixX3i& F, const MatrixX3d& V, const std::string& svg,
         const std::string& dxf, const std::string& pdf, const py::dict& options) {
        const ExportOptions o = exportOptionsFrom(options);
        ExportResult r;
        {
          py::gil_scoped_release release;
          r = exportPattern(U, F, V, o, svg, dxf, pdf);
        }
        py::list pieces;
        for (const auto& p : r.layout.pieces) {
          py::dict d;
          d["name"] = p.name;
          d["seam_length"] = p.seamLength;
          d["longest_extent"] = p.longestExtent;
          d["area"] = p.area;
          d["grain_angle"] = p.grainAngle;
          d["num_faces"] = static_cast<int>(p.faces.rows());
          d["cut_loops"] = static_cast<int>(p.cutLine.size());
          d["seam_loops"] = static_cast<int>(p.seamLine.size());
          pieces.append(d);
        }
        py::list seams;
        for (const Seam& seam : r.layout.seams) {
          py::dict d;
          d["label"] = seam.label;
          d["dart"] = seam.dart;
          d["length"] = seam.length;
          d["notch_arc"] = seam.notchArc;
          py::list sides;
          for (const SeamSide& side : seam.sides) {
            py::dict e;
            e["piece"] = r.layout.pieces[side.piece].name;
            e["pattern_length"] = side.patternLength;
            py::list notches;
            for (const Eigen::Vector2d& n : side.notches) notches.append(py::make_tuple(n.x(), n.y()));
            e["notches"] = notches;
            e["notch_pattern_arc"] = side.notchPatternArc;
            sides.append(e);
          }
          d["sides"] = sides;
          seams.append(d);
        }
        py::dict out;
        out["pieces"] = pieces;
        out["seams"] = seams;
        out["sheet_width"] = r.layout.sheetWidth;
        out["sheet_height"] = r.layout.sheetHeight;
        out["seam_allowance"] = r.layout.seamAllowance;
        out["test_rectangle"] = r.layout.hasTestRectangle;
        out["written"] = r.written;
        out["pdf_pages"] = r.pdfPages;
        out["page_width"] = r.pageWidth;
        out["page_height"] = r.pageHeight;
        return out;
      },
      py::arg("U"), py::arg("F"), py::arg("V") = MatrixX3d(), py::arg("svg") = "",
      py::arg("dxf") = "", py::arg("pdf") = "", py::arg("options") = py::dict(),
      "Writes the pattern (U #V by 2, F #F by 3; V #V by 3 optional, for strain colours) for "
      "cutting at 1:1 to each non-empty path among svg, dxf, pdf. options (lengths in mm): unit "
      "('mm' or 'in'), unit_scale (metres per pattern unit), seam_allowance, join ('round' or "
      "'miter'), grain ('principal' or degrees), names, name_prefix, gap, margin, sheet_width, "
      "test_rectangle, strain_colours, strain_colour_max, seam_line, text_height, tile ('none', "
      "'a4', 'letter'), overlap, paper_margin, seam_marks, notch_spacing. Returns pieces (name, "
      "seam_length mm, area mm^2, grain_angle, ...), seams where pieces share 3D points of V "
      "(label, length mm in 3D, notch_arc, sides: piece, pattern_length mm, notches on the sheet), "
      "sheet_width/height (mm), written, pdf_pages, page_width/height (pt). "
      "Raises ValueError for bad input, RuntimeError when a file cannot be written.");
}
