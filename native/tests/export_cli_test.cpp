// End-to-end checks of `flatfit export`: files written, units, exit codes and messages.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>

#include "flatfit/mesh_io.h"
#include "cli_run.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

using test::CliRun;
using test::runCli;

std::string tempPath(const std::string& name) { return test::tempPath("flatfit_export_cli_", name); }

using test::readText;

// A 40 x 25 cm flat sheet as a result file in centimetres (M = D).
std::string sheetResult() {
  auto sheet = test::grid(8, 5, 40.0);
  sheet.V.col(1) *= 25.0 / 40.0;
  const std::string path = tempPath("sheet.obj");
  writeResultObj(path, sheet.V, sheet.V.leftCols<2>(), sheet.F);
  return path;
}

TEST(ExportCli, WritesSvgDxfPdfAtTrueScale) {
  const std::string obj = sheetResult(), svg = tempPath("a.svg"), dxf = tempPath("a.dxf"),
                    pdf = tempPath("a.pdf");
  const CliRun r = runCli("export " + obj + " --unit-scale 0.01 --svg " + svg + " --dxf " + dxf +
                             " --pdf " + pdf + " --strain-colours --name front");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("seam line 1300.00 mm"), std::string::npos) << r.output;
  const std::string s = readText(svg);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(s, m, std::regex("width=\"([0-9.]+)mm\" height=\"([0-9.]+)mm\"")));
  // 400 x 250 mm + 10 mm allowance on each side + 10 mm margins; the test rectangle beside it.
  EXPECT_GE(std::stod(m[1]), 400 + 2 * 10 + 2 * 10 - 1e-6);
  EXPECT_NE(s.find("<g id=\"front_seam\""), std::string::npos);
  EXPECT_NE(readText(dxf).find("$INSUNITS"), std::string::npos);
  EXPECT_EQ(readText(pdf).substr(0, 5), "%PDF-");
}

// Two pieces written together (a vt per side on the cut, `f v/vt`, as core.write_result_obj writes
// several pieces): two pieces on the sheet, and their 25 cm seam notched at 0, 10, 20, 25 cm.
TEST(ExportCli, PiecesSharingASeamComeOutApartWithNotches) {
  const std::string obj = tempPath("two.obj"), svg = tempPath("two.svg");
  {
    std::ofstream out(obj);
    // A 40 x 25 cm sheet of two quads per row cut at x = 20: vertices 1-9 (3 x 3), the middle
    // column 2, 5, 8 on the cut; the right piece's pattern 5 cm to the right.
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) out << "v " << 20 * i << " " << 12.5 * j << " 0\n";
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) out << "vt " << 20 * i << " " << 12.5 * j << "\n";
    for (int j = 0; j < 3; ++j) out << "vt " << 25 << " " << 12.5 * j << "\n";  // 10-12: the cut, right side
    for (int j = 0; j < 3; ++j) out << "vt " << 45 << " " << 12.5 * j << "\n";  // 13-15: the right edge
    out << "g left\nf 1/1 2/2 5/5\nf 1/1 5/5 4/4\nf 4/4 5/5 8/8\nf 4/4 8/8 7/7\n";
    out << "g right\nf 2/10 3/13 6/14\nf 2/10 6/14 5/11\nf 5/11 6/14 9/15\nf 5/11 9/15 8/12\n";
  }
  const CliRun r = runCli("export " + obj + " --unit-scale 0.01 --svg " + svg + " --notch-spacing 100");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("2 piece(s)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("seam A    250.00 mm in 3D"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("4 notches a side"), std::string::npos) << r.output;
  EXPECT_NE(readText(svg).find("<g id=\"notches\""), std::string::npos);
}

// --note writes one line under every piece's name in each format.
TEST(ExportCli, NoteGoesUnderEveryPiecesName) {
  const std::string obj = sheetResult(), svg = tempPath("n.svg"), dxf = tempPath("n.dxf"), pdf = tempPath("n.pdf");
  const std::string note = "woven: warp 1 %, weft 3 %, shear 8 deg along the grain line";
  const CliRun r = runCli("export " + obj + " --unit-scale 0.01 --svg " + svg + " --dxf " + dxf + " --pdf " + pdf +
                          " --note '" + note + "'");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(readText(svg).find("class=\"note\""), std::string::npos);
  EXPECT_NE(readText(svg).find(note), std::string::npos);
  EXPECT_NE(readText(dxf).find(note), std::string::npos);
  EXPECT_NE(readText(pdf).find("(" + note + ") Tj"), std::string::npos);
}

// A piece laid at an angle comes out upright for the model's up (--up, default y), with the
// grain along it; --up none keeps it as in the file.
TEST(ExportCli, PiecesAreUprightWithTheGrainAlongTheModelsUp) {
  auto sheet = test::grid(8, 5, 40.0);
  sheet.V.col(1) *= 25.0 / 40.0;  // 40 x 25 cm, y up, facing +z
  const MatrixX2d turned = sheet.V.leftCols<2>() * Eigen::Rotation2Dd(1.0).toRotationMatrix().transpose();
  const std::string obj = tempPath("turned.obj");
  writeResultObj(obj, sheet.V, turned, sheet.F);
  CliRun r = runCli("export " + obj + " --unit-scale 0.01 --no-test-rectangle --svg " + tempPath("up.svg"));
  ASSERT_EQ(r.status, 0) << r.output;
  // 400 x 250 mm, 10 mm allowance and 10 mm margin on each side.
  EXPECT_NE(r.output.find("on a 440.00 x 290.00 mm sheet"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("grain 90.0 deg"), std::string::npos) << r.output;
  r = runCli("export " + obj + " --unit-scale 0.01 --no-test-rectangle --up none --svg " + tempPath("none.svg"));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output.find("on a 440.00 x 290.00 mm sheet"), std::string::npos) << r.output;
}

TEST(ExportCli, InchesAndTiles) {
  const std::string obj = sheetResult(), svg = tempPath("b.svg"), pdf = tempPath("b.pdf");
  const CliRun r =
      runCli("export " + obj + " --unit-scale 0.01 --unit in --seam-allowance 0.5 --svg " + svg +
             " --pdf " + pdf + " --tile letter --grain 90");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("seam allowance 0.5 in"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("grain 90.0 deg"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("x 792.0 pt"), std::string::npos) << r.output;
  EXPECT_NE(readText(svg).find("in\" height="), std::string::npos);
}

TEST(ExportCli, RefusesBadInputWithAMessage) {
  const std::string obj = sheetResult();
  CliRun r = runCli("export " + obj);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("nothing to write"), std::string::npos) << r.output;
  const auto sheet = test::grid(2, 2);
  const std::string bare = tempPath("bare.obj");
  writeResultObj(bare, sheet.V, MatrixX2d(), sheet.F);
  r = runCli("export " + bare + " --svg " + tempPath("bare.svg"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("has no pattern"), std::string::npos) << r.output;
  r = runCli("export " + obj + " --svg " + tempPath("c.svg") + " --grain sideways");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--grain"), std::string::npos) << r.output;
  r = runCli("export " + obj + " --svg /nonexistent/dir/x.svg");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("cannot write"), std::string::npos) << r.output;
  r = runCli("export " + obj + " --svg " + tempPath("d.svg") + " --unit cm");
  EXPECT_NE(r.status, 0);
}

}  // namespace
}  // namespace flatfit
