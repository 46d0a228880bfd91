// Exporting cutting-pattern pieces (pattern_pieces.h) at true scale, 1:1.
//
// Three writers of the same sheet, each through a Debian-packaged library:
//   - SVG (svg_export.cpp, plain XML text): width/height in mm or in with a matching viewBox,
//     so one user unit is one mm (or inch); one <g id="NAME"> per piece holding the groups
//     NAME_cut (cut line), NAME_seam (seam line, dashed), NAME_grain (arrow), NAME_strain
//     (triangles coloured by strain, optional) and the name as <text>; a group test_rectangle;
//     where pieces share seams, the groups notches (lines) and labels (the seams' letters).
//   - DXF (dxf_export.cpp, dxflib, ASCII R12 / AC1009): one layer per piece named like the
//     piece, holding the cut line (closed POLYLINE, colour 7), the seam line (closed POLYLINE,
//     colour 1 = red; only with an allowance), the grain line (colour 5: a LINE plus two open
//     POLYLINE arrow heads) and the name (TEXT); layer TEST_RECTANGLE (closed POLYLINE + TEXT);
//     layers NOTCHES (a LINE per notch) and LABELS (a TEXT per seam side) where seams exist.
//     Lines are told apart by colour: dxflib writes no per-entity linetype in R12.
//     $INSUNITS (4 mm, 1 inch) and $MEASUREMENT (1 metric, 0 imperial) declare the units.
//   - PDF (pdf_export.cpp, written by pdf_document.cpp): one page of the sheet's size, or tiles
//     of A4 / Letter paper (10 mm printer margin) with `overlap` shared between neighbouring tiles, registration
//     marks (circle and cross) drawn at the same sheet positions on both tiles of each overlap,
//     a frame and a "row/column" label per tile.
// Lengths in the file: coordinates are sheet millimetres divided by millimetresPer(unit).
// Cost: linear in the number of boundary points (and triangles when strain colours are on).
#pragma once

#include <string>
#include <vector>

#include "flatfit/pattern_pieces.h"

namespace flatfit {

enum class TilePaper { None, A4, Letter };

// Parses "none", "a4" or "letter"; throws std::invalid_argument otherwise.
TilePaper parseTilePaper(const std::string& name);

struct ExportOptions {
  LengthUnit unit = LengthUnit::Millimetre;  // unit of SVG user units and DXF coordinates
  PatternPiecesOptions pieces;       // unitScale, seam allowance (mm), grain, names, placement
  bool strainColours = false;        // fill triangles by strain (SVG and PDF; needs M)
  double strainColourMax = 0.05;     // strain drawn full red (0 is green, half is yellow)
  bool seamLine = true;              // draw the seam line too (when the allowance is > 0)
  double textHeight = 6.0;           // mm, height of the piece names
  // A line written under every piece's name, at 0.6 of its height (e.g. the woven limits the
  // pieces were fitted to); empty: none.
  std::string note;
  TilePaper tile = TilePaper::None;  // PDF: one page (None) or tiles of A4 / Letter paper
  double overlap = 10.0;             // mm shared by neighbouring tiles (tiled PDF)
  double paperMargin = 10.0;         // mm of each tile the printer may not reach (tiled PDF)
};

struct ExportResult {
  PatternPiecesResult layout;            // the pieces as drawn (mm)
  std::vector<std::string> written;      // paths written
  int pdfPages = 0;                      // pages of the PDF (0 when none was written)
  double pageWidth = 0, pageHeight = 0;  // PDF page size, points (1/72 in)
};

// Each writer throws std::runtime_error when the file cannot be written.
void exportSvg(const PatternPiecesResult& layout, const std::string& path,
               const ExportOptions& o = {});
void exportDxf(const PatternPiecesResult& layout, const std::string& path,
               const ExportOptions& o = {});
// Returns the number of pages; pageWidth/Height (points) when not null.
int exportPdf(const PatternPiecesResult& layout, const std::string& path,
              const ExportOptions& o = {}, double* pageWidth = nullptr,
              double* pageHeight = nullptr);

// Builds the pieces of (U, F) (V optional, for strain colours) and writes each format whose
// path is not empty. Throws std::invalid_argument for bad input (see buildPatternPieces; also
// strain colours without V) and std::runtime_error for files that cannot be written.
ExportResult exportPattern(const MatrixX2d& U, const MatrixX3i& F, const MatrixX3d& V,
                           const ExportOptions& options, const std::string& svgPath,
                           const std::string& dxfPath, const std::string& pdfPath,
                           const Eigen::VectorXi& faceGroups = Eigen::VectorXi());

// Colour of a strain value (RGB in 0..1): green at 0, yellow at max/2, red at >= max.
Eigen::Vector3d strainColour(double strain, double max);

// Notch k of a seam side as drawn (seam_marks.h), 2 points (mm): a tick from the seam line
// along the outward normal to 3 mm past the cut line; where no cut line runs along the seam
// (no seam allowance, or a dart, whose legs the cut line bridges) 3 mm either side of it.
MatrixX2d notchTick(const PatternPiecesResult& layout, const Seam& seam, const SeamSide& side, std::size_t k);
// Height of the seam labels, times the piece names' (ExportOptions::textHeight).
inline constexpr double kSeamLabelScale = 0.8;

// The grain arrow of a piece as open polylines (mm on the sheet): [0] the shaft (2 points),
// [1] and [2] the heads at the end and the start (3 points each: barb, tip, barb).
std::vector<MatrixX2d> grainArrowLines(const PatternPiece& piece);

// Where a piece's note (ExportOptions::note) goes: centred under its name, sheet mm.
Eigen::Vector2d notePosition(const PatternPiece& piece, const ExportOptions& o);

// A name usable as an SVG id and a DXF layer name: letters, digits, '_' and '-' kept, anything
// else replaced by '_', a leading digit prefixed with 'p'.
std::string safeName(const std::string& name);

}  // namespace flatfit
