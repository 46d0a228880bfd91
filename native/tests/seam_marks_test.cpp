#include "flatfit/seam_marks.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "flatfit/pattern_export.h"
#include "flatfit/pattern_pieces.h"
#include "cli_run.h"

namespace flatfit {
namespace {

// Two pieces cut from one gently curved sheet 50 cm x 40 cm along x = 25 cm: the left one's
// pattern 1 % longer than its 3D shape, the right one's 1 % shorter, so the seam's two sides
// differ as two separately fitted pieces do. Seam vertices are written once per piece, at
// bitwise the same 3D point. Units: cm.
struct TwoPieces {
  MatrixX3d V;
  MatrixX2d U;
  MatrixX3i F;
};

TwoPieces twoPieces() {
  const int nx = 5, ny = 8;  // quads per piece
  TwoPieces t;
  t.V.resize(2 * (nx + 1) * (ny + 1), 3);
  t.U.resize(t.V.rows(), 2);
  t.F.resize(2 * 2 * nx * ny, 3);
  int f = 0;
  for (int piece = 0; piece < 2; ++piece) {
    const int base = piece * (nx + 1) * (ny + 1);
    const double scale = piece == 0 ? 1.01 : 0.99;
    for (int i = 0; i <= nx; ++i)
      for (int j = 0; j <= ny; ++j) {
        const double x = 25.0 * piece + 5.0 * i, y = 5.0 * j;
        const int v = base + i * (ny + 1) + j;
        t.V.row(v) << x, y, 0.002 * (x - 25) * (x - 25);
        t.U.row(v) << scale * x + 20.0 * piece, scale * y;
      }
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j) {
        const int a = base + i * (ny + 1) + j, b = a + ny + 1;
        t.F.row(f++) << a, b, b + 1;
        t.F.row(f++) << a, b + 1, a + 1;
      }
  }
  return t;
}

TEST(SeamMarks, LabelsAreLettersThenPairs) {
  EXPECT_EQ(seamLabel(0), "A");
  EXPECT_EQ(seamLabel(25), "Z");
  EXPECT_EQ(seamLabel(26), "AA");
  EXPECT_EQ(seamLabel(27), "AB");
}

// One seam of 400 mm between the pieces: notches at 0, 100, ..., 400 mm of 3D length on both
// sides, each at that arc length of its own side (1.01 and 0.99 times it in the patterns), the
// tick pointing out of its piece, and the same label on both.
TEST(SeamMarks, NotchesSitAtTheSameThreeDArcLengthOnBothSides) {
  const TwoPieces t = twoPieces();
  PatternPiecesOptions o;
  o.unitScale = 0.01;
  o.testRectangle = false;
  const PatternPiecesResult r = buildPatternPieces(t.U, t.F, o, t.V);
  ASSERT_EQ(r.pieces.size(), 2u);
  ASSERT_EQ(r.seams.size(), 1u);
  const Seam& seam = r.seams[0];
  EXPECT_EQ(seam.label, "A");
  EXPECT_NEAR(seam.length, 400.0, 1e-9);
  ASSERT_EQ(seam.notchArc.size(), 5u);
  EXPECT_NE(seam.sides[0].piece, seam.sides[1].piece);
  for (const SeamSide& side : seam.sides) {
    const double scale = side.piece == 0 ? 1.01 : 0.99;
    EXPECT_NEAR(side.patternLength, 400.0 * scale, 1e-9);
    ASSERT_EQ(side.notches.size(), 5u);
    // Left piece: the seam is its right edge (outward +x); right piece: its left edge.
    const double out = side.piece == 0 ? 1.0 : -1.0;
    for (std::size_t k = 0; k < side.notches.size(); ++k) {
      EXPECT_NEAR((side.notches[k] - side.notches[0]).norm(), scale * seam.notchArc[k], 1e-9) << k;
      EXPECT_NEAR(side.notchPatternArc[k], scale * seam.notchArc[k], 1e-9) << k;
      EXPECT_NEAR(side.outward[k].x(), out, 1e-12);
    }
    const PatternPiece& p = r.pieces[side.piece];
    EXPECT_GT(out * (side.notches[0].x() - side.labelPosition.x()), 7.9);  // inside the piece
    EXPECT_GT(side.labelPosition.y(), p.boxMin.y());
    EXPECT_LT(side.labelPosition.y(), p.boxMax.y());
  }
  // The start is the same 3D point on both sides.
  EXPECT_NEAR(seam.sides[0].notches[0].y() - r.pieces[seam.sides[0].piece].seamLine[0].col(1).minCoeff(),
              seam.sides[1].notches[0].y() - r.pieces[seam.sides[1].piece].seamLine[0].col(1).minCoeff(), 1e-9);
}

// A piece whose pattern is mirrored (all its triangles clockwise) runs round its seam the same
// way as its neighbour: still one seam, its notches at the same 3D arc lengths, ticks outward.
TEST(SeamMarks, AMirroredPieceStillSharesOneSeam) {
  TwoPieces t = twoPieces();
  const Eigen::Index half = t.V.rows() / 2;
  t.U.bottomRows(half).col(0) *= -1;
  PatternPiecesOptions o;
  o.unitScale = 0.01;
  const PatternPiecesResult r = buildPatternPieces(t.U, t.F, o, t.V);
  ASSERT_EQ(r.seams.size(), 1u);
  const Seam& seam = r.seams[0];
  ASSERT_EQ(seam.notchArc.size(), 5u);
  for (const SeamSide& side : seam.sides) {
    const double scale = side.piece == 0 ? 1.01 : 0.99;
    EXPECT_NEAR(side.patternLength, 400.0 * scale, 1e-9);
    const Eigen::Vector2d centroid = r.pieces[side.piece].centroid;
    for (std::size_t k = 0; k < side.notches.size(); ++k) {
      EXPECT_NEAR((side.notches[k] - side.notches[0]).norm(), scale * seam.notchArc[k], 1e-9) << k;
      EXPECT_GT((side.notches[k] - centroid).dot(side.outward[k]), 0) << k;
    }
  }
  // Both sides start at the same 3D end (the patterns keep y up to the scale).
  auto startHeight = [&](const SeamSide& side) {
    const PatternPiece& p = r.pieces[side.piece];
    return (side.notches[0].y() - p.seamLine[0].col(1).minCoeff()) / (side.piece == 0 ? 1.01 : 0.99);
  };
  EXPECT_NEAR(startHeight(seam.sides[0]), startHeight(seam.sides[1]), 1e-9);
}

TEST(SeamMarks, SpacingZeroMarksTheEndsOnlyAndOnePieceHasNone) {
  const TwoPieces t = twoPieces();
  PatternPiecesOptions o;
  o.unitScale = 0.01;
  o.notchSpacing = 0;
  EXPECT_EQ(buildPatternPieces(t.U, t.F, o, t.V).seams.at(0).notchArc, (std::vector<double>{0.0, 400.0}));
  // Without V nothing is known about 3D; a single piece shares nothing.
  EXPECT_TRUE(buildPatternPieces(t.U, t.F, o).seams.empty());
  const MatrixX3i left = t.F.topRows(t.F.rows() / 2);
  EXPECT_TRUE(buildPatternPieces(t.U, left, o, t.V).seams.empty());
  o.notchSpacing = -1;
  EXPECT_THROW(buildPatternPieces(t.U, t.F, o, t.V), std::invalid_argument);
}

// The files carry them: SVG groups notches and labels, DXF layers NOTCHES and LABELS.
TEST(SeamMarks, FilesCarryNotchesAndLabels) {
  const TwoPieces t = twoPieces();
  ExportOptions o;
  o.pieces.unitScale = 0.01;
  const std::string svg = ::testing::TempDir() + "seams.svg", dxf = ::testing::TempDir() + "seams.dxf",
                    pdf = ::testing::TempDir() + "seams.pdf";
  const ExportResult r = exportPattern(t.U, t.F, t.V, o, svg, dxf, pdf);
  ASSERT_EQ(r.layout.seams.size(), 1u);
  const std::string s = test::readText(svg);
  EXPECT_NE(s.find("<g id=\"notches\""), std::string::npos);
  EXPECT_NE(s.find("<g id=\"labels\""), std::string::npos);
  std::size_t ticks = 0;
  for (std::size_t at = s.find("<g id=\"notches\""); (at = s.find("<polyline", at + 1)) != std::string::npos &&
                                                     at < s.find("</g>", s.find("<g id=\"notches\""));)
    ++ticks;
  EXPECT_EQ(ticks, 10u);
  const std::string d = test::readText(dxf);
  EXPECT_NE(d.find("NOTCHES"), std::string::npos);
  EXPECT_NE(d.find("LABELS"), std::string::npos);
  std::remove(svg.c_str());
  std::remove(dxf.c_str());
  std::remove(pdf.c_str());
}

}  // namespace
}  // namespace flatfit
