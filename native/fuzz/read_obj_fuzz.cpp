// libFuzzer target: the OBJ reader (flatfit's own parser), then validation of what it returns.
// Any outcome is fine except a crash, a hang, a sanitizer report or an exception that is not a
// std::exception with a message.
#include <cstdint>
#include <exception>
#include <string>

#include "flatfit/mesh.h"
#include "flatfit/mesh_io.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = flatfit::fuzz::writeTemp(data, size, "obj");
  try {
    const flatfit::MeshData m = flatfit::readMesh(path, /*allowPolygons=*/size % 2 == 0);
    const flatfit::MeshCheck c = flatfit::checkPatch(m.V, m.F);
    if (c.ok()) {
      const flatfit::Patch p = flatfit::makePatch(m.V, m.F);
      if (p.numVertices() - p.topology.numEdges() + p.numFaces() != 1) flatfit::fuzz::fail("a valid patch that is no disk");
    } else if (c.message.empty()) {
      flatfit::fuzz::fail("an invalid mesh without a message");
    }
  } catch (const std::exception& e) {
    if (!*e.what()) flatfit::fuzz::fail("an exception without a message");
  }
  return 0;
}
