#!/usr/bin/env bash
# Regenerates docs/bench/: the cube experiments against VTK (bench.txt, bench.csv, plots) and
# the error-against-time sweeps of the sample configs. Run on an otherwise idle machine;
# takes 10-20 minutes (VTK's multi-volume mapper is slow at large gaps).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
out=docs/bench
mkdir -p "$out"
xvfb-run -a -s "-screen 0 1280x1024x24" ./build/mvr bench --out "$out" --frames "${FRAMES:-5}" | tee "$out/bench_stdout.txt"
for s in default overlapped two_cubes atlas; do
  ./build/mvr bench --error-vs-time "sample_configs/$s.json" --out "$out" --size 256x256 \
    | tee "$out/error_vs_time_$s.txt"
done
