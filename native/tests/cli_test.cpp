// End-to-end checks of the `flatfit` command-line tool: exit codes, messages, the file contract.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <sys/wait.h>

#include "flatfit/mesh_io.h"
#include "cli_run.h"
#include "test_meshes.h"

namespace flatfit {
namespace {

using test::CliRun;
using test::runCli;

std::string tempPath(const std::string& name) { return test::tempPath("flatfit_cli_", name); }

TEST(Cli, CheckAcceptsASample) {
  const CliRun r = runCli("check " + test::samplePath("garment_tshirt_front_diffavatar.obj"));
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("valid disk patch"), std::string::npos);
  EXPECT_NE(r.output.find("faces           1972"), std::string::npos);
}

TEST(Cli, CheckRejectsEveryBadInputClassWithItsOwnMessage) {
  for (const auto& bad : test::badInputs()) {
    const std::string path = tempPath(bad.problem + ".obj");
    writeResultObj(path, bad.mesh.V, MatrixX2d(), bad.mesh.F);
    const CliRun r = runCli("check " + path);
    EXPECT_EQ(r.status, 1) << bad.problem << ": " << r.output;
    EXPECT_NE(r.output.find("(" + bad.problem + ")"), std::string::npos) << r.output;
  }
  const std::string empty = tempPath("empty.obj");
  std::ofstream(empty) << "# nothing\n";
  const CliRun r = runCli("check " + empty);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("(empty)"), std::string::npos) << r.output;
}

TEST(Cli, CheckRefusesQuadsMissingFilesAndUnknownFormats) {
  const std::string quads = tempPath("quads.obj");
  std::ofstream(quads) << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
  CliRun r = runCli("check " + quads);
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("triangulate"), std::string::npos) << r.output;
  r = runCli("check /nonexistent/patch.obj");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("no such file"), std::string::npos) << r.output;
  const std::string txt = tempPath("patch.txt");
  std::ofstream(txt) << "hello\n";
  r = runCli("check " + txt);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("unknown format"), std::string::npos) << r.output;
}

TEST(Cli, MetricsOfAFlatSheetAndOfAScaledPattern) {
  const auto sheet = test::grid(6, 4, 2.0);
  const std::string patch = tempPath("sheet.obj"), same = tempPath("sheet_same.obj"),
                    scaled = tempPath("sheet_scaled.obj");
  writeResultObj(patch, sheet.V, MatrixX2d(), sheet.F);
  writeResultObj(same, sheet.V, sheet.V.leftCols<2>(), sheet.F);
  writeResultObj(scaled, sheet.V, sheet.V.leftCols<2>() / 1.02, sheet.F);
  CliRun r = runCli("metrics " + patch + " " + same);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("\"max_strain\": 0.0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\"shape_error_over_diagonal\": 0.0"), std::string::npos) << r.output;
  r = runCli("metrics " + patch + " " + scaled);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("\"max_strain\": 0.0200000000000"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\"mean_strain\": 0.0200000000000"), std::string::npos) << r.output;
}

TEST(Cli, FitWritesTheFileContractAndItsMetricsAgree) {
  const std::string out = tempPath("fit.obj"), report = tempPath("fit.json");
  const CliRun r = runCli("fit " + test::samplePath("garment_tshirt_front_diffavatar.obj") + " -o " + out +
                       " --max-strain 0.05 --perturbations 0 -q --report " + report);
  ASSERT_EQ(r.status, 0) << r.output;
  const MeshData d = readMesh(out);
  ASSERT_TRUE(d.hasTexcoords());
  const CliRun m = runCli("metrics " + test::samplePath("garment_tshirt_front_diffavatar.obj") + " " + out);
  ASSERT_EQ(m.status, 0) << m.output;
  const auto at = m.output.find("\"max_strain\": ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_LE(std::stod(m.output.substr(at + 14)), 0.05 + 1e-6);
}

}  // namespace
}  // namespace flatfit
