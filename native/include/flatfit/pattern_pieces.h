// Cutting-pattern pieces from a flat pattern D: what the SVG, DXF and PDF exports draw.
//
// From the pattern (U, F) at true scale, `buildPatternPieces` computes, per piece:
//   - the seam line: the boundary of the piece in D as closed polylines (the outer loop
//     counter-clockwise, holes clockwise), in millimetres;
//   - the cut line: the seam line offset outward by the seam allowance, computed by Clipper
//     (libpolyclipping, ClipperOffset) on integer coordinates of 1e-4 mm, with ROUND joins by
//     default: every point of a round-joined offset lies at exactly the allowance from the seam
//     line (arcs are chords within `arcTolerance`), which is what "10 mm seam allowance" means.
//     MITER joins (sharp corners, up to miterLimit * allowance away) are an option;
//   - a grain line: a segment through the piece's area centroid along the principal axis of its
//     area (largest eigenvector of the second moment of area) or along a given angle, trimmed
//     to the piece;
//   - a name and a label position.
// Then the pieces are placed on one sheet without overlap: shelf packing of the cut lines'
// bounding boxes (tallest first, `gap` apart, a `margin` around), with a 100 mm x 50 mm test
// rectangle for checking the print scale placed like one more piece; where the pieces share a
// grain direction the sheet is long along it (grainAlongLongEdge). Pieces are translated,
// never rotated or mirrored, so the grain and the fabric side stay as designed.
//
// With V, the seams the pieces share in 3D get labels and notches (seam_marks.h).
//
// Pieces: the connected components of (U, F) (faces sharing a vertex), or the distinct values
// of `faceGroups` when given (#F ids). Coordinates: the pattern unit times `unitScale` metres;
// everything in the result is in millimetres, y up, origin at the sheet's lower-left corner.
//
// Preconditions: U #V by 2 finite, F #F by 3 valid indices; each piece is a 2-manifold with
// boundary in D (a disk, or a disk with holes); a piece whose triangles are all clockwise is
// read as if mirrored back (its loops are reversed). Strain per triangle (for colours) needs V.
// Cost: O(F) for pieces and boundaries, Clipper's offset O(B log B) per piece (B boundary
// vertices), O(P log P) placement.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "flatfit/mesh.h"
#include "flatfit/seam_marks.h"

namespace flatfit {

enum class LengthUnit { Millimetre, Inch };

// A piece longer than this or shorter than that (metres, its longest extent) is most likely cut
// at the wrong unit (a model in cm read as metres): the CLI and the add-on warn.
inline constexpr double kLargestPlausiblePieceMetres = 3.0;
inline constexpr double kSmallestPlausiblePieceMetres = 0.01;

// Millimetres in one `unit` (1 or 25.4).
double millimetresPer(LengthUnit unit);
// "mm" or "in" (the SVG / CSS unit name).
const char* unitName(LengthUnit unit);
// Parses "mm" or "in" (also "inch"); throws std::invalid_argument otherwise.
LengthUnit parseLengthUnit(const std::string& name);

enum class SeamJoin { Round, Miter };

struct PatternPiecesOptions {
  double unitScale = 1.0;            // metres per pattern unit (1: the pattern is in metres)
  double seamAllowance = 10.0;       // mm, cut line offset outward from the seam line; 0 = none
  SeamJoin join = SeamJoin::Round;   // corners of the cut line: round (exact distance) or miter
  double miterLimit = 2.0;           // miter joins: max corner distance, times the allowance
  double arcTolerance = 0.01;        // mm, max distance of a round join's chords from the arc
  bool principalGrain = true;        // grain line along the principal axis of each piece
  double grainAngle = 90.0;          // degrees counter-clockwise from the pattern's u axis
                                     // (used when principalGrain is false)
  std::string namePrefix = "piece";  // pieces are named prefix_1, prefix_2, ... (one piece: prefix)
  std::vector<std::string> names;    // explicit piece names (in piece order), overriding the prefix
  double gap = 10.0;                 // mm between cut lines of neighbouring pieces on the sheet
  double margin = 10.0;              // mm between the sheet's edge and anything on it
  double sheetWidth = 0.0;           // mm, width to pack into; 0 = chosen (see below)
  // With sheetWidth 0 and every piece's grain the same way: packed for a sheet about twice as
  // long along the grain as across (a roll's length); otherwise about square.
  bool grainAlongLongEdge = true;
  bool testRectangle = true;         // place a 100 x 50 mm test rectangle on the sheet
  // Seams between pieces (seam_marks.h; needs V): a label on both sides and notches at their
  // ends and every notchSpacing mm of 3D length (0: at the ends only).
  bool seamMarks = true;
  double notchSpacing = 100.0;
};

struct PatternPiece {
  std::string name;
  std::vector<MatrixX2d> seamLine;  // closed polylines (first point not repeated), mm on the
                                    // sheet; [0] the outer loop (CCW), then holes (CW)
  std::vector<std::vector<int>> seamLoopVertices;  // each seamLine loop's rows of `points`
  std::vector<MatrixX2d> cutLine;   // the seam line offset by the allowance (= seamLine when 0)
  MatrixX2d points;                 // the piece's vertices on the sheet (mm), for triangles
  MatrixX3i faces;                  // the piece's triangles, indices into `points`
  std::vector<int> vertexIndex;     // input vertex of each row of `points`
  std::vector<int> faceIndex;       // input face of each row of `faces`
  Eigen::VectorXd faceStrain;       // per face: max strain of its edges (empty without V)
  Eigen::Vector2d grainStart{0, 0}, grainEnd{0, 0};  // grain line (mm on the sheet)
  double grainAngle = 0;                       // degrees counter-clockwise from the sheet's x axis
  Eigen::Vector2d centroid{0, 0};              // area centroid (mm on the sheet)
  Eigen::Vector2d labelPosition{0, 0};         // where the name goes (mm on the sheet)
  double seamLength = 0;                       // mm, total length of the seam line loops
  double longestExtent = 0;                    // mm, of the seam line along the sheet's x or y
  double area = 0;                             // mm^2, area of the piece in D
  Eigen::Vector2d boxMin{0, 0}, boxMax{0, 0};  // bounding box of the cut line on the sheet
};

struct PatternPiecesResult {
  std::vector<PatternPiece> pieces;
  double sheetWidth = 0, sheetHeight = 0;  // mm
  bool hasTestRectangle = false;
  Eigen::Vector2d testRectangleMin{0, 0};      // lower-left corner (mm on the sheet)
  Eigen::Vector2d testRectangleSize{100, 50};  // mm
  double seamAllowance = 0;                    // mm, as used
  std::vector<Seam> seams;                     // shared by pieces (with V and seamMarks)
};

// Throws std::invalid_argument for mismatched shapes, out-of-range indices, non-finite
// coordinates, a negative allowance or unitScale <= 0, and std::runtime_error for a piece
// without boundary (a closed surface cannot be cut) or whose offset fails.
// V (#V by 3, M) is optional: when it has as many rows as U, faceStrain is filled.
PatternPiecesResult buildPatternPieces(const MatrixX2d& U, const MatrixX3i& F,
                                       const PatternPiecesOptions& options = {},
                                       const MatrixX3d& V = MatrixX3d(),
                                       const Eigen::VectorXi& faceGroups = Eigen::VectorXi());

// Length of a closed polyline (first point not repeated).
double closedPolylineLength(const MatrixX2d& loop);
// Signed area of a closed polyline (positive when counter-clockwise).
double signedArea(const MatrixX2d& loop);

}  // namespace flatfit
