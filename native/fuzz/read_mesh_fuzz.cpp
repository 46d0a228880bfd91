// libFuzzer target: the STL, PLY and OFF readers behind readMesh (STL: OpenMesh 9.0's; PLY and
// OFF: flatfit's own, native/src/ply_reader.cpp and off_reader.cpp). The first byte picks the
// format; the rest is the file. Then validation of whatever was read.
//
// Any outcome is fine except a crash, a hang, a sanitizer report, an exception without a message,
// or (PLY, OFF) a returned mesh with a vertex index outside 0..#V-1: those readers promise to
// refuse such files themselves. OpenMesh's PLY and OFF readers hung or crashed here within
// seconds (docs/robustness.md, problems 1-3); they are no longer used.
#include <cstdint>
#include <exception>
#include <string>

#include "flatfit/mesh.h"
#include "flatfit/mesh_io.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* const kExt[] = {"stl", "ply", "off"};
  const int format = data[0] % 3;
  const std::string path = flatfit::fuzz::writeTemp(data + 1, size - 1, kExt[format]);
  try {
    const flatfit::MeshData m = flatfit::readMesh(path, /*allowPolygons=*/data[0] % 2 == 1);
    if (format != 0 && m.F.size() > 0 && (m.F.minCoeff() < 0 || m.F.maxCoeff() >= m.V.rows()))
      flatfit::fuzz::fail(std::string(kExt[format]) +
                          " reader returned a vertex index outside 0..#V-1");
    const flatfit::MeshCheck c = flatfit::checkPatch(m.V, m.F);
    if (c.ok())
      (void)flatfit::makePatch(m.V, m.F);
    else if (c.message.empty())
      flatfit::fuzz::fail("an invalid mesh without a message");
  } catch (const std::exception& e) {
    if (!*e.what()) flatfit::fuzz::fail("an exception without a message");
  }
  return 0;
}
