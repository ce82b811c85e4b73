#!/usr/bin/env bash
# Regenerates the pictures in docs/images/ (shown in the README) from the sample configs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
mkdir -p docs/images
for s in default exploded overlapped two_cubes three_cubes two_cubes_overlap real_mr_kmeans; do
  ./build/mvr render "sample_configs/$s.json" -o "docs/images/$s.png" --stats
done
# The one-command path on a TotalSegmentator-style folder (the phantom's masks).
ts=$(mktemp -d)
./build/mvr phantom -o "$ts/ct.nii.gz" --masks >/dev/null
./build/mvr render --ct "$ts/ct.nii.gz" --labels "$ts/ct_segmentations" -o docs/images/totalseg_folder.png --stats
rm -rf "$ts"
