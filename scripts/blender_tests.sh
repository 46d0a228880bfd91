#!/usr/bin/env bash
# Runs the Blender add-on tests (blender_tests/) with pytest inside headless Blender, isolated
# from the user's Blender configuration. Extra arguments go to pytest:
#   scripts/blender_tests.sh                 # all tests
#   scripts/blender_tests.sh -k edit_mode -x # a subset
# BLENDER=/path/to/blender picks another Blender (3.4+). Exit status: pytest's (0 = all passed).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
blender="${BLENDER:-blender}"
command -v "$blender" >/dev/null || { echo "blender_tests: '$blender' not found (set BLENDER=...)" >&2; exit 2; }
if ! compgen -G "$repo/addon/flatfit/_flatfit_native*.so" >/dev/null; then
  echo "blender_tests: addon/flatfit/_flatfit_native*.so is missing: build it first:" >&2
  echo "  cmake -S . -B build -DPython3_EXECUTABLE=/usr/bin/python3.11 && cmake --build build -j2" >&2
  exit 2
fi
tmp="$(mktemp -d "${TMPDIR:-/tmp}/flatfit-blender-tests.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/config" "$tmp/scripts" "$tmp/datafiles"
export BLENDER_USER_CONFIG="$tmp/config"
export BLENDER_USER_SCRIPTS="$tmp/scripts"
export BLENDER_USER_DATAFILES="$tmp/datafiles"
export PYTHONDONTWRITEBYTECODE=1
cd "$repo"
status=0
"$blender" --background --factory-startup --python-exit-code 1 \
  --python "$repo/blender_tests/run_tests.py" -- "$@" || status=$?
if [ "$status" -ne 0 ]; then
  echo "blender_tests: FAILED (exit status $status)" >&2
fi
exit "$status"
