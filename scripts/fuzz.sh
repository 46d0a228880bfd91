#!/usr/bin/env bash
# Builds the libFuzzer targets of native/fuzz/ with clang (ASan + UBSan + libFuzzer) in
# build-fuzz/ and runs each one for a bounded time from a small seed corpus, then prints how many
# inputs each target executed. Exit status non-zero on any crash, sanitizer report, leak, input
# slower than 10 s or memory above 2 GB (libFuzzer saves the input in build-fuzz/artifacts/).
#   scripts/fuzz.sh                      # 30 s per target
#   FUZZ_SECONDS=300 scripts/fuzz.sh     # longer
#   FUZZ_SEED=7 scripts/fuzz.sh          # another exploration (default 1: CI is repeatable)
#   FUZZ_TARGETS="read_mesh_fuzz" FUZZ_BUILD=build-mine scripts/fuzz.sh   # some targets, own folder
# Reproduce a finding: build-fuzz/native/fuzz/<target> build-fuzz/artifacts/<target>-crash-...
# read_mesh_fuzz covers STL (OpenMesh's reader) and PLY and OFF (flatfit's own readers).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${FUZZ_SECONDS:-30}"
seed="${FUZZ_SEED:-1}"
build="${FUZZ_BUILD:-build-fuzz}"
read -ra targets <<<"${FUZZ_TARGETS:-read_obj_fuzz read_mesh_fuzz fit_fuzz}"
command -v clang++ >/dev/null || { echo "fuzz: clang++ not found (scripts/setup.sh installs it)" >&2; exit 2; }

cmake -S . -B "$build" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -DFLATFIT_BUILD_FUZZ=ON -DFLATFIT_BUILD_TESTS=OFF -DFLATFIT_BUILD_PYTHON=OFF \
  -DFLATFIT_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" -j"$(nproc)" --target "${targets[@]}"

# Seed corpora: one small valid file per format, written here so CI needs nothing else.
seeds="$build/seeds"
rm -rf "$seeds"
mkdir -p "$seeds/read_obj_fuzz" "$seeds/read_mesh_fuzz" "$seeds/fit_fuzz" "$build/artifacts" "$build/tmp"
printf 'v 0 0 0\nv 1 0 0\nv 1 1 0.2\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n' \
  >"$seeds/read_obj_fuzz/square.obj"
printf 'v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf -1 -2 -3\n# c\n' >"$seeds/read_obj_fuzz/quad.obj"
{ printf '\x01'; printf 'ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0.2\n0 1 0\n3 0 1 2\n3 0 2 3\n'; } \
  >"$seeds/read_mesh_fuzz/square.ply"
{ printf '\x02'; printf 'OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0.2\n0 1 0\n3 0 1 2\n3 0 2 3\n'; } >"$seeds/read_mesh_fuzz/square.off"
# Binary PLY both byte orders (float / short coordinates, int / ushort indices), extra properties
# and elements to skip; OFF variants with comments and colours.
ply_head() {  # FORMAT COORD_TYPE INDEX_TYPE
  printf 'ply\nformat %s 1.0\ncomment seed\nelement vertex 4\nproperty %s x\nproperty %s y\nproperty %s z\n' "$1" "$2" "$2" "$2"
  printf 'property uchar red\nelement face 2\nproperty list uchar %s vertex_indices\nproperty list uchar float uv\nend_header\n' "$3"
}
{ printf '\x01'; ply_head binary_little_endian float int
  printf '\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x07\x00\x00\x80\x3f\x00\x00\x00\x00\x00\x00\x00\x00\x07'
  printf '\x00\x00\x80\x3f\x00\x00\x80\x3f\xcd\xcc\x4c\x3e\x07\x00\x00\x00\x00\x00\x00\x80\x3f\x00\x00\x00\x00\x07'
  printf '\x03\x00\x00\x00\x00\x01\x00\x00\x00\x02\x00\x00\x00\x01\x00\x00\x80\x3f'
  printf '\x03\x00\x00\x00\x00\x02\x00\x00\x00\x03\x00\x00\x00\x00'; } >"$seeds/read_mesh_fuzz/square_le.ply"
{ printf '\x01'; ply_head binary_big_endian short ushort
  printf '\x00\x00\x00\x00\x00\x00\x07\x00\x01\x00\x00\x00\x00\x07\x00\x01\x00\x01\x00\x01\x07\x00\x00\x00\x01\x00\x00\x07'
  printf '\x03\x00\x00\x00\x01\x00\x02\x00\x03\x00\x00\x00\x03\x00\x02\x00\x03\x01\x3f\x80\x00\x00'; } >"$seeds/read_mesh_fuzz/square_be.ply"
{ printf '\x02'; printf '# seed\nCOFF\n4 2 0\n0 0 0 255 0 0\n1 0 0 0 255 0 255\n1 1 0.2 0 0 1\n0 1 0 1 1 1 1\n3 0 1 2 7\n4 0 1 2 3 0.1 0.2 0.3\n'; } \
  >"$seeds/read_mesh_fuzz/square.coff"
{ printf '\x00'; printf 'solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0.2\nendloop\nendfacet\nendsolid s\n'; } \
  >"$seeds/read_mesh_fuzz/tri.stl"
{ printf '\x00'; head -c 80 /dev/zero; printf '\x01\x00\x00\x00'; head -c 12 /dev/zero; printf '\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x80\x3f\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x80\x3f\x00\x00\x00\x00\x00\x00'; } \
  >"$seeds/read_mesh_fuzz/tri_binary.stl"
printf '\x00\x06\x02\x02\x10\x20\x30\x40\x50\x60\x70\x01\x02\x03\x04\x05\x06\x07\x08\x09' >"$seeds/fit_fuzz/grid"
printf '\x01\x06\x02\x02\x10\x20\x30\x40\x50\x60\x70\x01\x02\x03\x04\x05\x06\x07\x08\x09' >"$seeds/fit_fuzz/grid_fl"
printf '\x00\x03\x05\x05\x04\x10\x20\x30\x40\x50\x60\x70\x01\x02\x03\x04\x05\x06\x07\x08\x09\x00\x01\x02\x03' >"$seeds/fit_fuzz/soup"

export TMPDIR="$PWD/$build/tmp"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:symbolize=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
status=0
summary=()
for t in "${targets[@]}"; do
  corpus="$build/corpus/$t"
  mkdir -p "$corpus"
  maxlen=4096
  [ "$t" = fit_fuzz ] && maxlen=512
  log="$build/$t.log"
  echo "fuzz: $t for ${seconds} s (seed $seed, log $log)"
  rc=0
  "$build/native/fuzz/$t" "$corpus" "$seeds/$t" -max_total_time="$seconds" -seed="$seed" \
    -timeout=10 -rss_limit_mb=2048 -max_len="$maxlen" -print_final_stats=1 \
    -artifact_prefix="$build/artifacts/$t-" >"$log" 2>&1 || rc=$?
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  secs=$(grep -o 'Done [0-9]* runs in [0-9]* second' "$log" | grep -o 'in [0-9]*' | grep -o '[0-9]*' || echo "$seconds")
  if [ "$rc" -ne 0 ]; then
    status=1
    summary+=("$t: FAILED (exit $rc) after $runs runs; see $log and $build/artifacts/")
    grep -E 'ERROR|flatfit fuzz|SUMMARY|runtime error|Test unit written' "$log" | head -20 >&2 || true
    # The input itself, so that a CI log alone can replay it (artifacts stay on that machine).
    for a in "$build/artifacts/$t-"*; do
      [ -f "$a" ] && [ "$(stat -c %s "$a")" -le 1024 ] || continue
      echo "fuzz: replay with: printf '$(od -An -tx1 -v "$a" | tr -d ' \n' | sed 's/../\\x&/g')' >in && $build/native/fuzz/$t in" >&2
    done
  else
    summary+=("$t: $runs runs in ${secs} s, no crash ($(ls "$corpus" | wc -l) corpus inputs)")
  fi
done
rm -rf "$build/tmp"
echo "fuzz: summary"
for s in "${summary[@]}"; do echo "  $s"; done
exit "$status"
