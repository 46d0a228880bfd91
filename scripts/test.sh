#!/usr/bin/env bash
# The README's test command: set up, build, run the GoogleTest suite through ctest, then the
# Blender add-on tests under `blender --background`.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build.sh
ctest --test-dir build --output-on-failure -j"$(nproc)"
python3 scripts/test_docs_commands.py  # every CLI command shown in README.md and docs/*.md
scripts/blender_tests.sh
