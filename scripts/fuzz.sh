#!/usr/bin/env bash
# Builds the libFuzzer targets (clang-14; tests/fuzz) in ./build-fuzz and runs each for a set
# time, one at a time on one core. Usage: scripts/fuzz.sh [SECONDS per target, default 60]
# [TARGET ...]. Inputs that crash land in build-fuzz/crashes/TARGET/; the corpus grown from
# tests/fuzz/corpus/TARGET/ in build-fuzz/corpus/TARGET/. Prints, per target, the CPU time
# used and the number of crashes: the figures of docs/reliability.md.
# Needs clang-14 and libfuzzer-14-dev (not installed by scripts/install_deps.sh: CI does not
# fuzz).
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
shift || true
targets=("$@")
if ((${#targets[@]} == 0)); then
  targets=(nifti nifti_gz nrrd seg_nrrd metaimage vti stack_png stack_tiff dicom dicom_seg labels tf scene)
fi
# The loaders never render: the SIMD kernel (linked through mvr_core) is built for the
# baseline target only (HWY_COMPILE_ONLY_STATIC), which saves most of the build.
cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="-O1 -DNDEBUG -DHWY_COMPILE_ONLY_STATIC=1" \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
  -DMVR_SANITIZE=fuzzer-no-link,address,undefined -DMVR_BUILD_FUZZERS=ON \
  -DMVR_BUILD_TESTS=OFF -DMVR_BUILD_VIEWER=OFF >/dev/null
cmake --build build-fuzz -j"$(nproc)" --target $(printf 'fuzz_%s ' "${targets[@]}")
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
summary=build-fuzz/fuzz_summary.txt
: >"$summary"
for t in "${targets[@]}"; do
  corpus=build-fuzz/corpus/$t crashes=build-fuzz/crashes/$t
  mkdir -p "$corpus" "$crashes"
  cp -n tests/fuzz/corpus/"$t"/* "$corpus"/ 2>/dev/null || true
  log=build-fuzz/fuzz_$t.log
  # -rss_limit_mb: an input that takes more is a finding (resource limits, issue 27).
  /usr/bin/time -f "%U %S" -o build-fuzz/time_$t.txt \
    ./build-fuzz/tests/fuzz/fuzz_"$t" -max_total_time="$secs" -timeout=20 -rss_limit_mb=2048 \
    -max_len=65536 -artifact_prefix="$crashes"/ -print_final_stats=1 "$corpus" >"$log" 2>&1 || true
  cpu=$(awk '{printf "%.0f", $1 + $2}' build-fuzz/time_$t.txt)
  runs=$(grep -m1 -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  found=$(find "$crashes" -type f | wc -l)
  line="$t: ${cpu} s CPU, ${runs:-0} runs, corpus $(ls "$corpus" | wc -l) files, $found crash/leak/timeout inputs"
  echo "$line" | tee -a "$summary"
done
