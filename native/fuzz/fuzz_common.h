// Helpers shared by the libFuzzer targets (ISSUE 9): a per-process temp file for the readers,
// and a hard stop that libFuzzer records as a crash when a promise is broken.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace flatfit::fuzz {

// Writes the fuzzer's bytes to <TMPDIR>/flatfit_fuzz_<pid>.<ext> and returns the path. The
// readers take a path, so this is the closest to "reading the user's file".
inline std::string writeTemp(const uint8_t* data, size_t size, const std::string& ext) {
  const char* dir = std::getenv("TMPDIR");
  const std::string path = std::string(dir && *dir ? dir : "/tmp") + "/flatfit_fuzz_" +
                           std::to_string(getpid()) + "." + ext;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size) std::fwrite(data, 1, size, f);
  std::fclose(f);
  return path;
}

// A broken promise is a finding: print what and stop (libFuzzer saves the input).
[[noreturn]] inline void fail(const std::string& what) {
  std::fprintf(stderr, "flatfit fuzz: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

}  // namespace flatfit::fuzz
