// The `flatfit` command-line tool: batch work without Blender. Thin: reads files, calls the
// library, prints or writes results. Every failure is a message on stderr and a non-zero exit.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "flatfit/mesh.h"
#include "flatfit/mesh_io.h"

namespace {

using nlohmann::json;
using namespace flatfit;

// Exit codes: 0 ok, 1 invalid input mesh or failed fit, 2 usage / file errors.
constexpr int kExitInvalid = 1;
constexpr int kExitFile = 2;

int runCheck(const std::string& path) {
  const MeshData data = readMesh(path);
  const MeshCheck check = checkPatch(data.V, data.F);
  if (!check.ok()) {
    std::cerr << "flatfit check: " << path << ": invalid patch (" << problemName(check.problem)
              << "): " << check.message << "\n";
    return kExitInvalid;
  }
  const Patch p = makePatch(data.V, data.F);
  const Eigen::RowVector3d lo = p.V.colwise().minCoeff(), hi = p.V.colwise().maxCoeff();
  std::printf("%s: valid disk patch\n", path.c_str());
  std::printf("  vertices        %d (%d interior, %d boundary)\n", p.numVertices(),
              static_cast<int>(p.topology.interiorVertices.size()),
              static_cast<int>(p.topology.boundaryLoop.size()));
  std::printf("  faces           %d\n", p.numFaces());
  std::printf("  edges           %d\n", p.topology.numEdges());
  if (p.numVertices() != data.V.rows())
    std::printf("  unreferenced    %d vertices ignored\n",
                static_cast<int>(data.V.rows()) - p.numVertices());
  std::printf("  boundary loops  1, length %.9g\n", boundaryLength(p.V, p.topology.boundaryLoop));
  std::printf("  area            %.9g\n", surfaceArea(p.V, p.F));
  std::printf("  bounding box    [%.6g %.6g %.6g] .. [%.6g %.6g %.6g], diagonal %.9g\n", lo[0],
              lo[1], lo[2], hi[0], hi[1], hi[2], p.diagonal());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"flatfit: strain-controlled flattenable surface fitting"};
  app.require_subcommand(1);

  std::string checkPath;
  auto* check = app.add_subcommand("check", "validate a patch: disk topology, no degenerate faces");
  check->add_option("input", checkPath, "mesh file (.obj .ply .off .stl)")->required();

  CLI11_PARSE(app, argc, argv);
  try {
    if (*check) return runCheck(checkPath);
  } catch (const MeshError& e) {
    std::cerr << "flatfit: invalid patch: " << e.what() << "\n";
    return kExitInvalid;
  } catch (const std::exception& e) {
    std::cerr << "flatfit: " << e.what() << "\n";
    return kExitFile;
  }
  return 0;
}
