#!/usr/bin/env bash
# Builds the whole native test suite with AddressSanitizer + UndefinedBehaviorSanitizer in
# build-asan/ (Python module and benchmarks off) and runs it through ctest. Any sanitizer report
# fails the test that triggered it (halt_on_error), so a clean run means a clean suite.
# Bounded runtime: each test has a 300 s cap, and the tests listed in SLOW_UNDER_ASAN are left
# out (they repeat, at a larger size, what the rest already covers; see docs/robustness.md).
#   scripts/sanitize.sh              # everything but the slow list
#   scripts/sanitize.sh -R Robust    # extra arguments go to ctest
set -euo pipefail
cd "$(dirname "$0")/.."
build=build-asan
flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DFLATFIT_BUILD_PYTHON=OFF -DFLATFIT_BUILD_BENCH=OFF \
  -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
  -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
cmake --build "$build" -j"$(nproc)"

# Left out under ASan (10-100x slower there; measured on 2 cores): the 1M-face validation/read
# (its code paths run in the small cases too) and the 1 % + 5 % multiscale garment (72 s; the
# other multiscale tests cover the same code).
SLOW_UNDER_ASAN='Robustness\.MillionFacePatchValidatesAndReads|Multiscale\.GarmentSubdividedAtOneAndFivePercent|Multiscale\.FannedGapsAreRetried|Multiscale\.OverlappingPatternsAreRetried'
# Third-party leaks only: fontconfig keeps its caches to the end of the process (PDF export).
printf 'leak:libfontconfig.so\n' >"$build/lsan.supp"
export LSAN_OPTIONS="suppressions=$PWD/$build/lsan.supp:print_suppressions=0"
# libstdc++'s std::regex recurses once per matched character: on the long SVG attributes that
# pattern_export_test.cpp matches, ASan's bigger frames overflow the default 8 MB stack. 256 MB.
ulimit -s 262144 2>/dev/null || true
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:abort_on_error=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
start=$(date +%s)
ctest --test-dir "$build" --output-on-failure -j"$(nproc)" --timeout 300 -E "$SLOW_UNDER_ASAN" "$@"
echo "sanitize: ASan + UBSan suite clean in $(( $(date +%s) - start )) s (left out: $SLOW_UNDER_ASAN)"
