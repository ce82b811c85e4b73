#!/usr/bin/env bash
# Regenerates docs/bench/: the cube experiments against VTK (bench.txt, bench.csv, plots), the
# error-against-time sweeps of the sample configs, and the integrators' work-precision
# diagrams (docs/integrators.md: data in docs/bench/integrators/, figures docs/images/wp_*.png).
# Run on an otherwise idle machine; takes 15-25 minutes (VTK's multi-volume mapper is slow at
# large gaps). INTEGRATORS_ONLY=1 runs only the integrator part (about 3 minutes); BENCH_ONLY=1
# only the cube experiments and the error-against-time sweeps (docs/benchmarks.md).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
out=docs/bench
mkdir -p "$out" "$out/integrators"
integrators() {
  ./build/mvr bench --work-precision --out "$out/integrators" --figures docs/images \
    | tee "$out/integrators/work_precision_stdout.txt"
  ./build/mvr check | tee "$out/integrators/check.txt" || echo "mvr check: a case failed (see $out/integrators/check.txt)"
}
if [ -n "${INTEGRATORS_ONLY:-}" ]; then integrators; exit 0; fi
xvfb-run -a -s "-screen 0 1280x1024x24" ./build/mvr bench --out "$out" --frames "${FRAMES:-5}" | tee "$out/bench_stdout.txt"
for s in default overlapped two_cubes atlas; do
  ./build/mvr bench --error-vs-time "sample_configs/$s.json" --out "$out" --size 256x256 \
    | tee "$out/error_vs_time_$s.txt"
done
if [ -n "${BENCH_ONLY:-}" ]; then exit 0; fi
integrators
