#!/usr/bin/env bash
# The test suite under AddressSanitizer + UndefinedBehaviorSanitizer (gcc, Debian's libasan and
# libubsan): builds every target of mvr with -DMVR_SANITIZE=address,undefined in ./build-asan
# (-O1, the viewer left out: no test runs it) and runs all tests (ctest, under xvfb-run). Any
# report fails the run: UBSan aborts the test at the first report (-fno-sanitize-recover),
# ASan at the first error, LeakSanitizer at exit with a leak. Leaks inside the system's
# libraries, if any show, are listed by module in tests/sanitizers/lsan.supp. CI runs this after scripts/test.sh (.ci/run).
# Usage: scripts/test_sanitizers.sh [extra ctest args]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
root=$(pwd)
start=$(date +%s)
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="-O1 -DNDEBUG" \
  -DCMAKE_C_FLAGS_RELEASE="-O1 -DNDEBUG" -DMVR_SANITIZE=address,undefined \
  -DMVR_BUILD_VIEWER=OFF >/dev/null
cmake --build build-asan -j"$(nproc)"
built=$(date +%s)
# dlclose as a no-op (tests/sanitizers/no_dlclose.c): Mesa's driver stays mapped, so what it
# keeps allocated is reachable and named instead of an "<unknown module>" leak in every GL test.
gcc -shared -fPIC -O2 -o build-asan/libno_dlclose.so tests/sanitizers/no_dlclose.c
export LD_PRELOAD="$root/build-asan/libno_dlclose.so"
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:verify_asan_link_order=0:strict_string_checks=1:check_initialization_order=1"
export LSAN_OPTIONS="suppressions=$root/tests/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
# xvfb-run breaks when TMPDIR holds a space (it splits the path of its auth file, then no
# client can open the display): give it one in /tmp.
xauth_file=$(mktemp -p /tmp mvr-xauth.XXXXXX)
trap 'rm -f "$xauth_file"' EXIT
cd build-asan
status=0
# Two passes. The tests that open an OpenGL context (labels gl, vtk, bench: Mesa llvmpipe's
# threads) run with LeakSanitizer off: its tracer crashed at exit in passing GL tests ("Tracer
# caught signal 11", 2 of 161 GL tests in one run, docs/reliability.md), which is LSan's fault,
# not a report; ASan and UBSan still check them. Everything else runs with leaks checked. A
# failed test runs once more either way; a real report repeats.
gl_labels='^(gl|vtk|bench)$'
xvfb-run -a -f "$xauth_file" -s "-screen 0 1280x1024x24" ctest -j"$(nproc)" --output-on-failure \
  --repeat until-pass:2 -LE "$gl_labels" "$@" || status=$?
ASAN_OPTIONS="$ASAN_OPTIONS:detect_leaks=0" \
  xvfb-run -a -f "$xauth_file" -s "-screen 0 1280x1024x24" ctest -j"$(nproc)" --output-on-failure \
  --repeat until-pass:2 -L "$gl_labels" "$@" || status=$?
end=$(date +%s)
echo "test_sanitizers: build $((built - start)) s, tests $((end - built)) s"
exit $status
