// Where the benchmarks find their sample collection: $FLATFIT_BENCH_SAMPLES, else the team's
// collection beside the repository (as bench/collection.py). A benchmark whose collection is
// absent says so and exits 0: a user's clone has only samples/.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>

#include "flatfit/mesh_io.h"

inline std::string benchSamplesDir() {
  const char* dir = std::getenv("FLATFIT_BENCH_SAMPLES");
  return dir && *dir ? dir : std::string(FLATFIT_SOURCE_DIR) + "/../shared/samples";
}

// False (after a skip message naming `bench`) where the collection or one of `files` is absent.
inline bool benchSamplesPresent(const char* bench, std::initializer_list<const char*> files = {}) {
  const std::string dir = benchSamplesDir();
  std::string missing = std::filesystem::is_directory(dir) ? "" : dir;
  for (const char* f : files)
    if (missing.empty() && !std::filesystem::exists(dir + "/" + f)) missing = dir + "/" + f;
  if (missing.empty()) return true;
  std::printf("%s: skipped: %s is absent (set FLATFIT_BENCH_SAMPLES to the benchmark sample collection)\n",
              bench, missing.c_str());
  return false;
}

// The patch in `path`, or nothing (after a "skipped" line naming the file and why) where it is
// not a valid patch.
inline std::optional<flatfit::Patch> loadBenchPatch(const std::string& path) {
  try {
    const flatfit::MeshData d = flatfit::readMesh(path);
    return flatfit::makePatch(d.V, d.F);
  } catch (const std::exception& e) {
    std::printf("%-40s skipped: %s\n", std::filesystem::path(path).filename().string().c_str(), e.what());
    return std::nullopt;
  }
}
