// libFuzzer target: the PLY, OFF and STL readers (OpenMesh 9.0's, behind readMesh). The first
// byte picks the format; the rest is the file. Then validation of whatever was read.
//
// KNOWN (docs/robustness.md, the DISABLED_ tests of robustness_test.cpp): OpenMesh's PLY and
// OFF readers hang, run out of memory or crash on malformed headers, within seconds of fuzzing
// ("ply\nformat ascii 1.0" with no end_header; "OFF" alone; a NUL byte in a PLY element line;
// unknown property types; counts larger than the file). Until mesh_io.cpp checks headers itself
// (or parses PLY/OFF like OBJ), only STL is fuzzed by default, so that this CI step reports new
// problems rather than these. FLATFIT_FUZZ_KNOWN_HANGS=1 in the environment fuzzes PLY and OFF.
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <string>

#include "flatfit/mesh.h"
#include "flatfit/mesh_io.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* const kExt[] = {"stl", "ply", "off"};
  static const bool kAllFormats = std::getenv("FLATFIT_FUZZ_KNOWN_HANGS") != nullptr;
  const int format = data[0] % 3;
  if (format != 0 && !kAllFormats) return 0;
  const std::string path = flatfit::fuzz::writeTemp(data + 1, size - 1, kExt[format]);
  try {
    const flatfit::MeshData m = flatfit::readMesh(path);
    const flatfit::MeshCheck c = flatfit::checkPatch(m.V, m.F);
    if (c.ok()) (void)flatfit::makePatch(m.V, m.F);
    else if (c.message.empty()) flatfit::fuzz::fail("an invalid mesh without a message");
  } catch (const std::exception& e) {
    if (!*e.what()) flatfit::fuzz::fail("an exception without a message");
  }
  return 0;
}
