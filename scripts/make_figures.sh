#!/usr/bin/env bash
# Regenerates the pictures in docs/images/ (shown in the README) from the sample configs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
mkdir -p docs/images
for s in default exploded overlapped two_cubes three_cubes two_cubes_overlap real_mr_kmeans; do
  ./build/mvr render "sample_configs/$s.json" -o "docs/images/$s.png" --stats
done
