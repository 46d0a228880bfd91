// Seams between pattern pieces, their notches and labels: what a sewer matches on the table.
//
// A seam is a run of boundary edges that two pieces share in 3D (their pattern vertices sit at
// bitwise the same point of M: one mesh cut into pieces, each vertex on a cut written once per
// side), or that one piece shares with itself (the two legs of a dart). Each seam gets a label
// (A, B, ..., Z, AA, ...) and notches at both ends and every `spacing` mm of its 3D length from
// its start, placed on each side at the same 3D arc length (each edge's pattern image is
// interpolated by the fraction of its 3D length), so matching notches come together when the
// pieces are sewn, whatever the pattern's strain between them.
// Cost: O(B log B) for B boundary edges of all pieces.
#pragma once

#include <string>
#include <vector>

#include "flatfit/mesh.h"

namespace flatfit {

struct PatternPiece;

struct SeamSide {
  int piece = -1;                // index into the pieces
  std::vector<Eigen::Vector2d> notches;   // on the seam line (mm on the sheet), start to end
  std::vector<Eigen::Vector2d> outward;   // unit outward normal of the seam line at each notch
  std::vector<double> notchPatternArc;    // mm along this side's seam line from the seam's start
  Eigen::Vector2d labelPosition{0, 0};    // inside the piece next to the seam's middle
  bool labelled = true;                   // draw the label here (a dart is labelled once)
  double patternLength = 0;      // mm, length of this side in the pattern
};

struct Seam {
  std::string label;             // "A", "B", ...
  bool dart = false;             // both sides on one piece: the legs of a dart
  double length = 0;             // mm, 3D length (M, times the unit scale)
  std::vector<double> notchArc;  // mm of 3D arc length from the start of each notch
  SeamSide sides[2];
};

// The seams of `pieces` (their `seamLoopVertices` rows of `points`, in mm on the sheet) with
// V the 3D position of each input pattern vertex (vertexIndex into V) and `mmPerUnit` the
// millimetres of one unit of V. Notches every `spacing` mm (0: at the ends only); a regular
// notch closer than spacing / 4 to the end is left out. `labelInset`: mm between the seam line
// and a label's position.
std::vector<Seam> findSeams(const std::vector<PatternPiece>& pieces, const MatrixX3d& V, double mmPerUnit,
                            double spacing, double labelInset);

// "A" ... "Z", "AA", "AB", ...: the label of seam k (0-based).
std::string seamLabel(int k);

}  // namespace flatfit
