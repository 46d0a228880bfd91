#!/usr/bin/env bash
# Installs the dependencies (idempotent) and builds flatfit in build/ (Release): the library, the
# `flatfit` CLI, the tests, the benchmarks and the Python module inside addon/flatfit/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DPython3_EXECUTABLE=/usr/bin/python3.11 >/dev/null
cmake --build build -j"$(nproc)"
