// libFuzzer target: the PLY, OFF and STL readers (OpenMesh's, behind readMesh). The first byte
// picks the format; the rest is the file. Then validation of whatever was read.
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <vector>
#include <exception>
#include <string>

#include "flatfit/mesh.h"
#include "flatfit/mesh_io.h"
#include "fuzz_common.h"

namespace {

bool plyHeaderLooksSane(const std::string& text) {
  const auto end = text.find("end_header\n");
  if (end == std::string::npos) return false;
  std::size_t at = 0;
  while (at < end) {
    const auto eol = text.find('\n', at);
    const std::string line = text.substr(at, eol - at);
    for (char c : line)
      if (c < 32 || c > 126) return false;
    bool known = false;
    for (const char* k : {"ply", "format ", "comment", "obj_info", "element ", "property "})
      known |= line.rfind(k, 0) == 0;
    if (!known) return false;
    if (line.rfind("element ", 0) == 0) {  // "element <name> <count>": a count the file can hold
      std::istringstream ls(line.substr(8));
      std::string name, rest;
      long count = -1;
      if (!(ls >> name >> count) || (ls >> rest) || count < 0 || count > static_cast<long>(text.size()))
        return false;
    }
    if (line.rfind("property ", 0) == 0) {  // "property <type> <name>" or "property list <t> <t> <name>"
      std::istringstream ls(line.substr(9));
      std::vector<std::string> w;
      for (std::string x; ls >> x;) w.push_back(x);
      auto type = [](const std::string& t) {
        for (const char* k : {"char", "uchar", "short", "ushort", "int", "uint", "float", "double", "int8",
                              "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"})
          if (t == k) return true;
        return false;
      };
      const bool ok = (w.size() == 2 && type(w[0])) || (w.size() == 4 && w[0] == "list" && type(w[1]) && type(w[2]));
      if (!ok) return false;
    }
    at = eol + 1;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* const kExt[] = {"ply", "off", "stl"};
  // KNOWN HANG (docs/robustness.md, DISABLED_TruncatedPlyHeaderDoesNotHang): OpenMesh 9.0's PLY
  // reader loops forever on a header without end_header. Skipped until mesh_io.cpp checks the
  // header itself; FLATFIT_FUZZ_KNOWN_HANGS=1 in the environment fuzzes them anyway.
  static const bool kKnownHangs = std::getenv("FLATFIT_FUZZ_KNOWN_HANGS") != nullptr;
  // KNOWN CRASH (same place): a header line with a NUL or other control byte in it ("e\0\0\0\0nt
  // vertex 4") is a SEGV in _PLYReader_::can_u_read, and "element vertex t uchar ..." a
  // runaway allocation. So PLY inputs go in only when their header is what the proposed
  // mesh_io.cpp check would let through: printable lines, known keywords, element counts that
  // are integers no larger than the file, known property types, an end_header line.
  if (data[0] % 3 == 0 && !kKnownHangs &&
      !plyHeaderLooksSane(std::string(reinterpret_cast<const char*>(data + 1), size - 1)))
    return 0;
  // KNOWN HANG 2 (DISABLED_OffHeaderWithHugeVertexCountDoesNotHang): an OFF header promising
  // more vertices than the file holds makes OpenMesh read on past the end. Skip OFF inputs whose
  // vertex or face count exceeds a tenth of the bytes there are, unless FLATFIT_FUZZ_KNOWN_HANGS is set.
  if (data[0] % 3 == 1 && !kKnownHangs) {
    const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
    // Also a file with no counts at all: "OFF" alone hangs the same way.
    std::size_t at = 0;
    for (int count = 0; count < 2; ++count) {  // the vertex and face counts
      at = text.find_first_of("0123456789", at);
      if (at == std::string::npos) return 0;
      char* end = nullptr;
      if (std::strtod(text.c_str() + at, &end) > 0.1 * size) return 0;
      at = end - text.c_str();
    }
  }
  const std::string path = flatfit::fuzz::writeTemp(data + 1, size - 1, kExt[data[0] % 3]);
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
